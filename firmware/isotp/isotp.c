/* isotp.c - ISO-TP receive and transmit state machines. */
#include "isotp.h"

#include <string.h>

#include "hal.h"

#define PCI_SF 0x0u
#define PCI_FF 0x1u
#define PCI_CF 0x2u
#define PCI_FC 0x3u

void isotp_rx_init(isotp_rx_t *self, uint8_t *buf, uint16_t cap)
{
    memset(self, 0, sizeof *self);
    self->buf = buf;
    self->cap = cap < 8u ? 8u : cap > ISOTP_MAX_LEN ? (uint16_t)ISOTP_MAX_LEN : cap;
}

static void fc_frame(uint8_t fc[8], uint8_t *fc_len, uint8_t flow_status)
{
    memset(fc, 0xCC, 8); /* padding byte as can-isotp's default */
    fc[0] = (uint8_t)(0x30u | flow_status);
    fc[1] = 0; /* block size: all */
    fc[2] = 0; /* STmin: 0 ms */
    *fc_len = 8;
}

int isotp_rx_frame(isotp_rx_t *self, const uint8_t *data, uint8_t dlc, uint64_t now_us,
                      uint8_t fc[8], uint8_t *fc_len)
{
    *fc_len = 0;
    if (dlc < 1 || dlc > 8) return -HAL_EINVAL;
    unsigned type = data[0] >> 4;
    int aborted = 0;
    switch (type) {
    case PCI_SF: {
        unsigned n = data[0] & 0x0Fu;
        if (self->active) { self->active = false; aborted = 1; }
        if (n == 0 || n > 7 || dlc < 1 + n) return -HAL_EINVAL;
        memcpy(self->buf, data + 1, n);
        self->len = self->got = (uint16_t)n;
        return aborted ? -HAL_EBUSY : 1;
    }
    case PCI_FF: {
        if (self->active) { self->active = false; aborted = 1; }
        if (dlc < 8) return -HAL_EINVAL;
        unsigned n = ((data[0] & 0x0Fu) << 8) | data[1];
        if (n < 8) return -HAL_EINVAL; /* would fit an SF; 0 = 32-bit escape (CAN FD) */
        if (n > self->cap) {
            fc_frame(fc, fc_len, 2); /* overflow */
            return -HAL_EMSGSIZE;
        }
        memcpy(self->buf, data + 2, 6);
        self->len = (uint16_t)n;
        self->got = 6;
        self->next_sn = 1;
        self->active = true;
        self->last_us = now_us;
        fc_frame(fc, fc_len, 0); /* clear to send */
        return aborted ? -HAL_EBUSY : 0;
    }
    case PCI_CF: {
        if (!self->active) return -HAL_EBADMSG; /* CF without FF */
        unsigned sn = data[0] & 0x0Fu;
        if (sn != self->next_sn) { self->active = false; return -HAL_EBADMSG; }
        unsigned left = (unsigned)(self->len - self->got);
        unsigned n = left < 7 ? left : 7;
        if (dlc < 1 + n) { self->active = false; return -HAL_EINVAL; }
        memcpy(self->buf + self->got, data + 1, n);
        self->got = (uint16_t)(self->got + n);
        self->next_sn = (uint8_t)((sn + 1) & 0x0Fu);
        self->last_us = now_us;
        if (self->got == self->len) { self->active = false; return 1; }
        return 0;
    }
    case PCI_FC:
        return 0; /* we never send multi-frame to this peer: ignore */
    default:
        if (self->active) self->active = false;
        return -HAL_EINVAL;
    }
}

int isotp_rx_poll(isotp_rx_t *self, uint64_t now_us)
{
    if (self->active && now_us - self->last_us > ISOTP_N_CR_US) {
        self->active = false;
        return -HAL_ETIMEDOUT;
    }
    return 0;
}

int isotp_tx_start(isotp_tx_t *self, const uint8_t *msg, uint16_t len, uint8_t frame[8],
                      uint8_t *dlc)
{
    if (self->active) return -HAL_EBUSY;
    if (len == 0 || len > 4095) return -HAL_EINVAL;
    memset(frame, 0xCC, 8);
    self->msg = msg;
    self->len = len;
    if (len <= 7) {
        frame[0] = (uint8_t)len;
        memcpy(frame + 1, msg, len);
        *dlc = (uint8_t)(1 + len);
        self->active = false;
        return 0;
    }
    frame[0] = (uint8_t)(0x10u | (len >> 8));
    frame[1] = (uint8_t)(len & 0xFFu);
    memcpy(frame + 2, msg, 6);
    *dlc = 8;
    self->sent = 6;
    self->sn = 1;
    self->wait_fc = true;
    self->active = true;
    return 0;
}

int isotp_tx_on_fc(isotp_tx_t *self, const uint8_t *data, uint8_t dlc)
{
    if (!self->active || !self->wait_fc || dlc < 3 || (data[0] >> 4) != PCI_FC) return -HAL_EPROTO;
    unsigned fs = data[0] & 0x0Fu;
    if (fs == 2) { self->active = false; return -HAL_EMSGSIZE; }
    if (fs == 1) return 0; /* wait: keep waiting */
    if (fs != 0) { self->active = false; return -HAL_EPROTO; }
    self->bs = data[1];
    self->block_left = data[1];
    self->wait_fc = false;
    return 0;
}

int isotp_tx_next(isotp_tx_t *self, uint8_t frame[8], uint8_t *dlc)
{
    if (!self->active || self->wait_fc) return 0;
    unsigned left = (unsigned)(self->len - self->sent);
    unsigned n = left < 7 ? left : 7;
    memset(frame, 0xCC, 8);
    frame[0] = (uint8_t)(0x20u | self->sn);
    memcpy(frame + 1, self->msg + self->sent, n);
    *dlc = 8;
    self->sent = (uint16_t)(self->sent + n);
    self->sn = (uint8_t)((self->sn + 1) & 0x0Fu);
    if (self->sent == self->len) {
        self->active = false;
    } else if (self->bs != 0 && --self->block_left == 0) {
        self->wait_fc = true;
    }
    return 1;
}
