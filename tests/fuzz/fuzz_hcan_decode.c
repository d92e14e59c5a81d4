/* libFuzzer harness: hcan's udp_multicast datagram decoder
 * (tools/lib/hcan/hcan_wire.c, python-can's msgpack wire format): every frame a
 * node receives on udp_multicast goes through it. Properties: no
 * out-of-bounds access or leak; an accepted frame is a valid classic frame;
 * re-encoding it and decoding again gives the same frame. The same input as a
 * batched datagram (hcan_decode_batch): every frame valid, at most one map
 * counted invalid (the first invalid one ends the datagram, issue 18). */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "hcan.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
static void check_valid(const hal_can_frame_t *f)
{
    if (f->dlc > 8)
        __builtin_trap();
    uint32_t idm = (f->id & HAL_CAN_EFF_FLAG) ? HAL_CAN_EFF_MASK : HAL_CAN_SFF_MASK;
    uint32_t flags = HAL_CAN_EFF_FLAG | HAL_CAN_RTR_FLAG | HAL_CAN_ERR_FLAG;
    if (f->id & ~(idm | flags))
        __builtin_trap();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    hal_can_frame_t f, g, batch[16];
    int bad = -1;
    int nb = hcan_decode_batch((const char *)data, size, batch, 16, &bad);
    if (nb < 0 || nb > 16 || bad < 0 || bad > 1)
        __builtin_trap();
    for (int i = 0; i < nb; i++)
        check_valid(&batch[i]);
    memset(&f, 0, sizeof f);
    if (hcan_decode_datagram((const char *)data, size, &f) != 0)
        return 0;
    check_valid(&f);
    char buf[256];
    int n = hcan_encode(&f, buf, sizeof buf);
    if (n < 0)
        return 0; /* e.g. an error frame python-can would not send */
    memset(&g, 0, sizeof g);
    if (hcan_decode_datagram(buf, (size_t)n, &g) != 0 || g.id != f.id || g.dlc != f.dlc ||
        memcmp(g.data, f.data, f.dlc) != 0)
        __builtin_trap();
    return 0;
}
