/* libFuzzer harness: every generated DBC codec in firmware/proto (the I/O
 * frames JOINT_SENSE/SUPPLY/DRIVE, TICK/ACK/HELLO/STOP, TMCL, process data,
 * heartbeats, helicopter frames). Byte 0 picks the message, the rest is the
 * payload. Property: unpack never reads out of bounds, and a successful
 * unpack -> pack -> unpack gives the same signal values. */
#include <stddef.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "hil_dbc.h"

#define X(n)                                                                 \
    static void f_##n(const uint8_t *d, size_t len)                          \
    {                                                                        \
        struct hil_dbc_##n##_t a, b;                                         \
        memset(&a, 0, sizeof a);                                             \
        memset(&b, 0, sizeof b);                                             \
        if (hil_dbc_##n##_unpack(&a, d, len) != 0)                           \
            return;                                                          \
        uint8_t out[8];                                                      \
        int r = hil_dbc_##n##_pack(out, &a, sizeof out);                     \
        if (r < 0 || r > 8)                                                  \
            __builtin_trap();                                                \
        if (hil_dbc_##n##_unpack(&b, out, (size_t)r) != 0 ||                 \
            memcmp(&a, &b, sizeof a) != 0)                                   \
            __builtin_trap();                                                \
    }
#include "proto_msgs.def"
#undef X

typedef void (*fn_t)(const uint8_t *, size_t);
static const fn_t fns[] = {
#define X(n) f_##n,
#include "proto_msgs.def"
#undef X
};

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1)
        return 0;
    size_t n = sizeof fns / sizeof fns[0];
    size_t len = size - 1 > 8 ? 8 : size - 1;
    /* exact-size heap copy: ASan catches any read past the frame's bytes */
    uint8_t *heap = malloc(len ? len : 1);
    if (!heap)
        return 0;
    memcpy(heap, data + 1, len);
    fns[data[0] % n](heap, len);
    free(heap);
    return 0;
}
