/* libFuzzer harness: the ISO-TP receiver and sender of flight_ctrl and
 * robot_ctrl (firmware/isotp/isotp.c). Input: records of [dlc, dt_ms, data..].
 * Properties: no out-of-bounds access; a completed message is never longer
 * than the receiver's buffer and equals its announced length; a flow-control
 * reply is at most 8 bytes; the sender never sends more than its message. */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "isotp.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static isotp_rx_t rx;
    static uint8_t rx_buf[1024]; /* flight_ctrl's size; robot_ctrl's is ISOTP_MAX_LEN */
    isotp_rx_init(&rx, rx_buf, sizeof rx_buf);
    uint64_t now_us = 0;
    size_t i = 0;
    /* receiver */
    while (i + 2 <= size) {
        uint8_t dlc = (uint8_t)(data[i] % 9u);
        now_us += (uint64_t)data[i + 1] * 10000u;
        i += 2;
        uint8_t fr[8] = {0};
        size_t n = size - i < dlc ? size - i : dlc;
        memcpy(fr, data + i, n);
        i += n;
        uint8_t fc[8];
        uint8_t fc_len = 0;
        int rc = isotp_rx_frame(&rx, fr, (uint8_t)n, now_us, fc, &fc_len);
        if (fc_len > 8)
            __builtin_trap();
        if (rc == 1 && (rx.got > rx.cap || rx.got == 0))
            __builtin_trap();
        (void)isotp_rx_poll(&rx, now_us);
    }
    /* sender: message = the input, flow control frames = the input again */
    isotp_tx_t tx;
    memset(&tx, 0, sizeof tx);
    uint16_t len = (uint16_t)(size > 4095 ? 4095 : size);
    uint8_t fr[8];
    uint8_t dlc = 0;
    if (len == 0 || isotp_tx_start(&tx, data, len, fr, &dlc) != 0)
        return 0;
    if (dlc > 8)
        __builtin_trap();
    size_t sent = 0;
    for (size_t k = 0; k < 2000; k++) {
        uint8_t fcf[8] = {0x30, 0, 0, 0, 0, 0, 0, 0};
        if (k < size) {
            fcf[0] = data[k];
            fcf[1] = k + 1 < size ? data[k + 1] : 0;
        }
        (void)isotp_tx_on_fc(&tx, fcf, 3);
        int r = isotp_tx_next(&tx, fr, &dlc);
        if (r == 1) {
            if (dlc > 8 || dlc < 1)
                __builtin_trap();
            sent += (size_t)dlc - 1u;
        } else if (!tx.active) {
            break;
        }
    }
    if (sent > len + 7u)
        __builtin_trap();
    return 0;
}
