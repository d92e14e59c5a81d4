/*
 * isotp.h - ISO-TP (ISO 15765-2) over classic CAN, normal addressing:
 * single frame (SF, 1..7 bytes), first frame (FF, 12-bit length),
 * consecutive frames (CF, sequence 1..15,0,...), flow control (FC).
 * The receiver answers every FF with FC "clear to send", block size 0,
 * STmin 0 (send all), or "overflow" when the message would not fit the
 * buffer its application gave it (flight_ctrl 1024 bytes, robot_ctrl 4095).
 * Freestanding, no heap; time is handed in (now_us); errors are hal.h's
 * negative errno values.
 */
#ifndef ISOTP_H
#define ISOTP_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define ISOTP_MAX_LEN 4095u     /* longest classic-CAN message (12-bit FF length), bytes */
#define ISOTP_N_CR_US 1000000u  /* max gap between CFs before abort */

typedef struct isotp_rx {
    uint8_t *buf;      /* the application's buffer (isotp_rx_init) */
    uint16_t cap;      /* its size: longest message accepted */
    uint16_t len;      /* announced length */
    uint16_t got;      /* bytes received so far */
    uint8_t next_sn;   /* expected CF sequence number */
    bool active;       /* a multi-frame message is in progress */
    uint64_t last_us;  /* time of the last frame of the message */
} isotp_rx_t;

/** Start idle, receiving into buf[0..cap) (cap 8..ISOTP_MAX_LEN, clamped). */
void isotp_rx_init(isotp_rx_t *self, uint8_t *buf, uint16_t cap);
/**
 * Feed one received frame's data. May write a flow-control frame to fc
 * (8 bytes) and set *fc_len (0: nothing to send).
 * Returns 1 when a whole message is in self->buf (length self->got),
 * 0 when more frames are needed, or a negative error (message dropped):
 * -HAL_EBADMSG wrong/unexpected sequence, -HAL_EMSGSIZE too long (an FC
 * overflow is written), -HAL_EINVAL malformed PCI or DLC, -HAL_EBUSY a new
 * SF/FF aborted a message in progress (the new one is taken: call again
 * is not needed, check self->active / return of the next frame).
 */
int isotp_rx_frame(isotp_rx_t *self, const uint8_t *data, uint8_t dlc, uint64_t now_us,
                      uint8_t fc[8], uint8_t *fc_len);
/** -HAL_ETIMEDOUT once if a message in progress saw no CF for N_Cr; else 0. */
int isotp_rx_poll(isotp_rx_t *self, uint64_t now_us);

typedef struct isotp_tx {
    const uint8_t *msg;
    uint16_t len, sent;
    uint8_t sn;
    bool wait_fc;      /* FF sent, waiting for flow control */
    bool active;
    uint8_t block_left; /* CFs left in this block (0: unlimited) */
    uint8_t bs;
} isotp_tx_t;

/** Start sending msg (len 1..4095, must stay valid until done); writes the
 *  SF or FF into frame (8 bytes, *dlc). 0 or -HAL_EINVAL / -HAL_EBUSY. */
int isotp_tx_start(isotp_tx_t *self, const uint8_t *msg, uint16_t len, uint8_t frame[8],
                      uint8_t *dlc);
/** Handle a flow-control frame from the peer. 0, or -HAL_EMSGSIZE (peer
 *  overflow: aborted), -HAL_EPROTO (not an FC or unexpected). */
int isotp_tx_on_fc(isotp_tx_t *self, const uint8_t *data, uint8_t dlc);
/** Next CF to send: 1 with a frame, 0 if waiting for FC or done. */
int isotp_tx_next(isotp_tx_t *self, uint8_t frame[8], uint8_t *dlc);

#endif /* ISOTP_H */
