// fuzz-opts: -max_len=160
/* libFuzzer harness: the hub's fault-rule loader and engine (plant/faults.c):
 * the input is a rule file; if it loads, a stream of frames derived from the
 * input runs through every hook. Properties: no out-of-bounds access, filter
 * output count within max_out, signal writes stay inside the frame. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "faults.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char path[64]; /* this process's rule file, removed at exit */

static void remove_rule_file(void)
{
    (void)unlink(path);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (!path[0]) {
        snprintf(path, sizeof path, "/dev/shm/fuzz_flt_%d.flt", (int)getpid());
        atexit(remove_rule_file);
    }
    FILE *f = fopen(path, "w");
    if (!f)
        return 0;
    fputs("HILFLT 1\n", f);
    fwrite(data, 1, size, f);
    fclose(f);
    flt_t *flt = NULL;
    char err[256];
    if (flt_load(&flt, path, err, sizeof err) != 0)
        return 0;
    hal_can_frame_t in, out[4];
    uint32_t d[4];
    int src[4];
    for (uint64_t t = 0; t < 64; t++) {
        memset(&in, 0, sizeof in);
        in.id = (uint32_t)(t * 0x9E3779B1u) & (t & 1 ? 0x9FFFFFFFu : 0x7FFu);
        in.dlc = (uint8_t)(t % 9);
        for (int i = 0; i < 8; i++)
            in.data[i] = size ? data[(t + (uint64_t)i) % size] : 0;
        int n = flt_filter(flt, t, (int)(t % 7), &in, out, d, 4);
        if (n < 0 || n > 4)
            __builtin_trap();
        for (int i = 0; i < n; i++)
            if (out[i].dlc > 8)
                __builtin_trap();
        n = flt_inject(flt, t, out, src, 4);
        if (n < 0 || n > 4)
            __builtin_trap();
        (void)flt_port_state(flt, t, (int)(t % 7));
        (void)flt_actuator_gain(flt, t, (int)(t % 6), 0);
    }
    FILE *null = fopen("/dev/null", "w");
    flt_report(flt, null);
    if (null)
        fclose(null);
    flt_free(flt);
    return 0;
}
