/*
 * jc_store.h - the non-volatile parameter store (STAP/STGP), platform
 * independent: two slots in the HAL's nvm area, each a complete image
 *
 *   header  u32 magic 'JCS1', u16 layout, u16 joint, u32 seq, u32 len
 *   payload u32 ap_mask[8], i32 ap[256], u32 gp_mask[8], i32 gp[256],
 *           u32 uv_mask[2], i32 uv[56]                (all little-endian)
 *   u32 CRC-32 of header + payload
 *
 * A store writes the whole image to the slot NOT holding the newest valid
 * image, with seq + 1; nvm_write is durable when it returns. A torn write
 * leaves that slot failing its CRC, so boot picks the other (old) one: a
 * kill at any instant leaves old or new. Boot takes the valid slot with the
 * higher seq (serial-number compare). Slot k lives at k * JC_STORE_SLOT_SIZE
 * (on the board: one flash sector each).
 */
#ifndef JC_STORE_H
#define JC_STORE_H

#include <stdbool.h>
#include <stdint.h>

#include "hal.h"
#include "jc_params.h"

#define JC_STORE_MAGIC 0x3153434Au /* "JCS1" */
#define JC_STORE_LAYOUT 1u
#define JC_STORE_SLOT_SIZE 4096u
#define JC_STORE_HDR_LEN 16u
#define JC_MASK_WORDS(n) (((n) + 31u) / 32u)
#define JC_STORE_PAYLOAD_LEN \
    (4u * (JC_MASK_WORDS(JC_NUM_AP) + JC_NUM_AP + JC_MASK_WORDS(JC_NUM_GP) + JC_NUM_GP + \
           JC_MASK_WORDS(JC_NUM_UV) + JC_NUM_UV))
#define JC_STORE_IMG_LEN (JC_STORE_HDR_LEN + JC_STORE_PAYLOAD_LEN + 4u)

/* GP 200 bits */
#define JC_STORE_ST_CORRUPT 1u   /* no valid slot but not blank: factory values */
#define JC_STORE_ST_RECOVERED 2u /* one slot invalid (torn write), other used */
#define JC_STORE_ST_WRITE_ERR 4u /* a write failed since boot */
#define JC_STORE_ST_NONE 8u      /* no nvm (ops missing or too small) */

typedef struct jc_store_img {
    uint32_t seq;
    uint32_t ap_mask[JC_MASK_WORDS(JC_NUM_AP)];
    int32_t ap[JC_NUM_AP];
    uint32_t gp_mask[JC_MASK_WORDS(JC_NUM_GP)];
    int32_t gp[JC_NUM_GP];
    uint32_t uv_mask[JC_MASK_WORDS(JC_NUM_UV)];
    int32_t uv[JC_NUM_UV];
} jc_store_img_t;

typedef struct jc_store {
    const hal_ops_t *ops;
    void *ctx;
    uint16_t joint;
    int cur_slot;      /* slot holding img, -1 none */
    uint32_t status;   /* JC_STORE_ST_* */
    jc_store_img_t img;
    uint8_t buf[JC_STORE_IMG_LEN];
} jc_store_t;

/** Load the newest valid slot (or an empty image). Always succeeds;
 *  st->status says what was found. */
void jc_store_load(jc_store_t *st, const hal_ops_t *ops, void *ctx, uint16_t joint);
/** Write st->img (seq incremented) to the other slot. 0 or negative errno. */
int jc_store_commit(jc_store_t *st);

/** Whether len bytes (the whole store: its slots one after another) are a
 *  joint_ctrl store: every slot blank, or at least one slot with the store's
 *  magic (JC_STORE_MAGIC) and layout version (JC_STORE_LAYOUT); a torn or
 *  damaged slot beside it is the store's own business (jc_store_load). 0, or
 *  -HAL_EINVAL for anything else (a user's file that must not be written). */
int jc_store_file_check(const uint8_t *img, uint32_t len);

/** Serialize / parse one slot image (used by tests and the board port). */
void jc_store_encode(const jc_store_img_t *img, uint16_t joint, uint8_t *buf);
/** 0 when buf holds a valid image (magic, layout, len, CRC), else -HAL_EIO. */
int jc_store_decode(const uint8_t *buf, jc_store_img_t *img);

static inline bool jc_mask_get(const uint32_t *m, unsigned n)
{
    return (m[n >> 5] >> (n & 31u)) & 1u;
}
static inline void jc_mask_set(uint32_t *m, unsigned n)
{
    m[n >> 5] |= 1u << (n & 31u);
}

_Static_assert(JC_STORE_PAYLOAD_LEN == 32u + 1024u + 32u + 1024u + 8u + 224u, "store layout 1");

#endif /* JC_STORE_H */
