/*
 * wire_rules - hcan's decoder against the one corpus of python-can datagrams
 * the Python host is held to as well (tests/fuzz/corpus/wire_rules.txt, made
 * by tests/fuzz/gen_wire_rules.py; tests/unit/py/test_wire_rules.py checks
 * hil_bridge.lockstep against the same lines). One case per line:
 *   MODE EXPECT HEX
 * MODE plain (one datagram: hcan_decode_datagram) or batch (hcan_decode_batch);
 * EXPECT "-" (refused) or the frames, ";"-separated, each ID:EXT RTR ERR:DLC:DATA
 * (id hex without flags, data hex, empty for a remote frame).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hcan.h"

#define WR_LINE_MAX 300000
#define WR_FRAMES_MAX 64

static size_t wr_unhex(const char *hex, size_t n, char *out)
{
    size_t k = 0;
    for (size_t i = 0; i + 1 < n; i += 2) {
        unsigned b = 0;
        if (sscanf(hex + i, "%2x", &b) != 1) break;
        out[k++] = (char)b;
    }
    return k;
}

static void wr_put(char *s, size_t cap, const hal_can_frame_t *f)
{
    const int ext = (f->id & HAL_CAN_EFF_FLAG) != 0, rtr = (f->id & HAL_CAN_RTR_FLAG) != 0;
    const int err = (f->id & HAL_CAN_ERR_FLAG) != 0;
    size_t at = strlen(s);
    at += (size_t)snprintf(s + at, cap - at, "%s%x:%d%d%d:%u:", at ? ";" : "",
                           (unsigned)(f->id & (ext ? HAL_CAN_EFF_MASK : HAL_CAN_SFF_MASK)), ext,
                           rtr, err, (unsigned)f->dlc);
    for (unsigned i = 0; !rtr && i < f->dlc && at + 3 < cap; i++)
        at += (size_t)snprintf(s + at, cap - at, "%02x", f->data[i]);
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: wire_rules CORPUS\n");
        return 2;
    }
    FILE *in = fopen(argv[1], "r");
    if (!in) {
        perror(argv[1]);
        return 2;
    }
    static char line[WR_LINE_MAX], raw[WR_LINE_MAX / 2], got[4096];
    hal_can_frame_t fr[WR_FRAMES_MAX];
    int n_cases = 0, n_bad = 0;
    while (fgets(line, sizeof line, in)) {
        if (line[0] == '#' || line[0] == '\n') continue;
        char *mode = strtok(line, " \n"), *want = strtok(NULL, " \n"), *hex = strtok(NULL, " \n");
        if (!mode || !want) continue;
        size_t len = hex ? wr_unhex(hex, strlen(hex), raw) : 0;
        got[0] = '\0';
        if (!strcmp(mode, "plain")) {
            if (hcan_decode_datagram(raw, len, &fr[0]) == 0) wr_put(got, sizeof got, &fr[0]);
        } else {
            int n = hcan_decode_batch(raw, len, fr, WR_FRAMES_MAX, NULL);
            for (int i = 0; i < n; i++) wr_put(got, sizeof got, &fr[i]);
        }
        if (!got[0]) strcpy(got, "-");
        n_cases++;
        if (strcmp(got, want) != 0) {
            n_bad++;
            fprintf(stderr, "case %d (%s %.60s...): hcan says %s, the corpus %s\n", n_cases, mode,
                    hex ? hex : "", got, want);
        }
    }
    fclose(in);
    printf("wire_rules: %d cases, %d disagree\n", n_cases, n_bad);
    return n_bad ? 1 : (n_cases ? 0 : 1);
}
