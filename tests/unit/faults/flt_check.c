/* flt_check FILE [TICK:SRC:ID#HEX ...]: load a compiled fault rule file with
 * the hub's loader (plant/faults.c), pass each given frame through
 * flt_filter at that tick from that port and print what comes out
 * ("TICK +DELAY ID#HEX" per output, "TICK dropped" for none), then the
 * report; exit 2 with one line on a bad file or frame. Lets the Python and
 * vcan tests compare the engine with the compiler and with the kernel's can-gw. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "faults.h"

static int parse_frame(const char *s, unsigned long long *tick, int *src, hal_can_frame_t *f)
{
    char idtxt[16], hex[40];
    memset(f, 0, sizeof *f);
    hex[0] = '\0';
    if (sscanf(s, "%llu:%d:%15[0-9A-Fa-f]#%39[0-9A-Fa-f]", tick, src, idtxt, hex) < 3)
        return -1;
    unsigned long id = strtoul(idtxt, NULL, 16);
    f->id = (uint32_t)id | (strlen(idtxt) > 3 ? HAL_CAN_EFF_FLAG : 0u);
    size_t n = strlen(hex);
    if (n % 2 || n > 16)
        return -1;
    for (size_t i = 0; i < n / 2; i++) {
        unsigned b;
        if (sscanf(hex + 2 * i, "%2x", &b) != 1)
            return -1;
        f->data[i] = (uint8_t)b;
    }
    f->dlc = (uint8_t)(n / 2);
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 2) {
        fprintf(stderr, "usage: flt_check FILE [TICK:SRC:ID#HEX ...]\n");
        return 2;
    }
    flt_t *flt = NULL;
    char err[256];
    if (flt_load(&flt, argv[1], err, sizeof err) != 0) {
        fprintf(stderr, "flt_check: error: %s\n", err);
        return 2;
    }
    for (int a = 2; a < argc; a++) {
        unsigned long long tick;
        int src;
        hal_can_frame_t in, out[8];
        uint32_t d[8];
        if (parse_frame(argv[a], &tick, &src, &in) != 0) {
            fprintf(stderr, "flt_check: error: frame '%s': want TICK:SRC:ID#HEX\n", argv[a]);
            flt_free(flt);
            return 2;
        }
        int n = flt_filter(flt, tick, src, &in, out, d, 8);
        if (n == 0)
            printf("%llu dropped\n", tick);
        for (int i = 0; i < n; i++) {
            printf("%llu +%u %0*X#", tick, d[i], (out[i].id & HAL_CAN_EFF_FLAG) ? 8 : 3,
                   out[i].id & ((out[i].id & HAL_CAN_EFF_FLAG) ? HAL_CAN_EFF_MASK : HAL_CAN_SFF_MASK));
            for (int b = 0; b < out[i].dlc; b++)
                printf("%02X", out[i].data[b]);
            printf("\n");
        }
    }
    flt_report(flt, stdout);
    flt_free(flt);
    return 0;
}
