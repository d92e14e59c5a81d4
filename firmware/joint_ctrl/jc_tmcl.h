/* jc_tmcl.h - TMCL-over-CAN codec (TRINAMIC framing, PyTrinamic checksum)
 * and the cyclic frames. */
#ifndef JC_TMCL_H
#define JC_TMCL_H

#include <stdbool.h>
#include <stdint.h>

#include "hal.h"

#define JC_TMCL_ROR 1
#define JC_TMCL_ROL 2
#define JC_TMCL_MST 3
#define JC_TMCL_MVP 4
#define JC_TMCL_SAP 5
#define JC_TMCL_GAP 6
#define JC_TMCL_STAP 7
#define JC_TMCL_RSAP 8
#define JC_TMCL_SGP 9
#define JC_TMCL_GGP 10
#define JC_TMCL_STGP 11
#define JC_TMCL_RSGP 12
#define JC_TMCL_SIO 14
#define JC_TMCL_GIO 15
#define JC_TMCL_VERSION 136

#define JC_ID_PD_IN 0x100u
#define JC_ID_PD_OUT_A 0x180u
#define JC_ID_PD_OUT_B 0x1A0u
#define JC_ID_HEARTBEAT 0x700u
#define JC_ID_HOST_HB 0x77Fu

#define JC_VERSION_STRING "1610V200"
#define JC_VERSION_BINARY ((1610 << 16) | (2 << 8) | 0)

typedef struct jc_tmcl_req {
    uint8_t cmd, type, motor;
    int32_t value;
    bool has_checksum;
    uint8_t checksum;
} jc_tmcl_req_t;

/** Decode the data bytes of a request frame. 0, or -HAL_EINVAL on a dlc
 *  other than 7 or 8. */
int jc_tmcl_decode(const hal_can_frame_t *f, jc_tmcl_req_t *req);
/** PyTrinamic's checksum: 8-bit sum of module address and the 7 bytes. */
uint8_t jc_tmcl_checksum(uint8_t module_addr, const uint8_t *d7);
/** Build a 7-byte reply: d0 module address, d1 status, d2 command, d3..6 value BE. */
void jc_tmcl_encode_reply(hal_can_frame_t *f, uint32_t reply_id, uint8_t module_addr,
                          uint8_t status, uint8_t cmd, int32_t value);

#endif /* JC_TMCL_H */
