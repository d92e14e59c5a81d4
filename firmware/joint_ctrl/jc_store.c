/* jc_store.c - double-buffered CRC-checked parameter store; see jc_store.h. */
#include "jc_store.h"

#include <string.h>

#include "fx_crc.h"

static void put_u32(uint8_t *p, uint32_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
    p[2] = (uint8_t)(v >> 16);
    p[3] = (uint8_t)(v >> 24);
}

static uint32_t get_u32(const uint8_t *p)
{
    return (uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24);
}

static uint8_t *put_arr(uint8_t *p, const uint32_t *a, unsigned n)
{
    for (unsigned k = 0; k < n; k++, p += 4) put_u32(p, a[k]);
    return p;
}

static const uint8_t *get_arr(const uint8_t *p, uint32_t *a, unsigned n)
{
    for (unsigned k = 0; k < n; k++, p += 4) a[k] = get_u32(p);
    return p;
}

void jc_store_encode(const jc_store_img_t *img, uint16_t joint, uint8_t *buf)
{
    uint8_t *p = buf;
    put_u32(p, JC_STORE_MAGIC);
    p[4] = (uint8_t)JC_STORE_LAYOUT;
    p[5] = (uint8_t)(JC_STORE_LAYOUT >> 8);
    p[6] = (uint8_t)joint;
    p[7] = (uint8_t)(joint >> 8);
    put_u32(p + 8, img->seq);
    put_u32(p + 12, JC_STORE_PAYLOAD_LEN);
    p += JC_STORE_HDR_LEN;
    p = put_arr(p, img->ap_mask, JC_MASK_WORDS(JC_NUM_AP));
    p = put_arr(p, (const uint32_t *)(const void *)img->ap, JC_NUM_AP);
    p = put_arr(p, img->gp_mask, JC_MASK_WORDS(JC_NUM_GP));
    p = put_arr(p, (const uint32_t *)(const void *)img->gp, JC_NUM_GP);
    p = put_arr(p, img->uv_mask, JC_MASK_WORDS(JC_NUM_UV));
    p = put_arr(p, (const uint32_t *)(const void *)img->uv, JC_NUM_UV);
    put_u32(p, fx_crc32(0, buf, (size_t)(p - buf)));
}

int jc_store_decode(const uint8_t *buf, jc_store_img_t *img)
{
    if (get_u32(buf) != JC_STORE_MAGIC) return -HAL_EIO;
    if ((uint32_t)(buf[4] | (buf[5] << 8)) != JC_STORE_LAYOUT) return -HAL_EIO;
    if (get_u32(buf + 12) != JC_STORE_PAYLOAD_LEN) return -HAL_EIO;
    size_t n = JC_STORE_HDR_LEN + JC_STORE_PAYLOAD_LEN;
    if (fx_crc32(0, buf, n) != get_u32(buf + n)) return -HAL_EIO;
    img->seq = get_u32(buf + 8);
    const uint8_t *p = buf + JC_STORE_HDR_LEN;
    p = get_arr(p, img->ap_mask, JC_MASK_WORDS(JC_NUM_AP));
    p = get_arr(p, (uint32_t *)(void *)img->ap, JC_NUM_AP);
    p = get_arr(p, img->gp_mask, JC_MASK_WORDS(JC_NUM_GP));
    p = get_arr(p, (uint32_t *)(void *)img->gp, JC_NUM_GP);
    p = get_arr(p, img->uv_mask, JC_MASK_WORDS(JC_NUM_UV));
    (void)get_arr(p, (uint32_t *)(void *)img->uv, JC_NUM_UV);
    return 0;
}

static bool blank(const uint8_t *b, size_t n)
{
    /* Erased flash reads 0xFF; a fresh sim file is 0xFF too; 0x00 tolerated. */
    bool ff = true, zero = true;
    for (size_t k = 0; k < n; k++) {
        ff = ff && b[k] == 0xFFu;
        zero = zero && b[k] == 0u;
    }
    return ff || zero;
}

int jc_store_file_check(const uint8_t *img, uint32_t len)
{
    bool all_blank = true, any_store = false;
    for (uint32_t off = 0; off + JC_STORE_SLOT_SIZE <= len; off += JC_STORE_SLOT_SIZE) {
        const uint8_t *slot = img + off;
        all_blank = all_blank && blank(slot, JC_STORE_SLOT_SIZE);
        any_store = any_store || (get_u32(slot) == JC_STORE_MAGIC &&
                                  (uint32_t)(slot[4] | (slot[5] << 8)) == JC_STORE_LAYOUT);
    }
    return (len >= JC_STORE_SLOT_SIZE && (all_blank || any_store)) ? 0 : -HAL_EINVAL;
}

void jc_store_load(jc_store_t *st, const hal_ops_t *ops, void *ctx, uint16_t joint)
{
    memset(&st->img, 0, sizeof st->img);
    st->ops = ops;
    st->ctx = ctx;
    st->joint = joint;
    st->cur_slot = -1;
    st->status = 0;
    if (!ops || !ops->nvm_read || !ops->nvm_write || !ops->nvm_size ||
        ops->nvm_size(ctx) < 2u * JC_STORE_SLOT_SIZE) {
        st->status = JC_STORE_ST_NONE;
        return;
    }
    jc_store_img_t cand;
    bool valid[2] = {false, false}, bad[2] = {false, false};
    uint32_t seq[2] = {0, 0};
    for (int k = 0; k < 2; k++) {
        if (ops->nvm_read(ctx, (uint32_t)k * JC_STORE_SLOT_SIZE, st->buf, JC_STORE_IMG_LEN) != 0) {
            bad[k] = true;
            continue;
        }
        if (jc_store_decode(st->buf, &cand) == 0) {
            valid[k] = true;
            seq[k] = cand.seq;
        } else if (!blank(st->buf, JC_STORE_IMG_LEN)) {
            bad[k] = true;
        }
    }
    int pick = -1;
    if (valid[0] && valid[1])
        pick = ((int32_t)(seq[1] - seq[0]) > 0) ? 1 : 0;
    else if (valid[0])
        pick = 0;
    else if (valid[1])
        pick = 1;
    if (pick >= 0) {
        (void)ops->nvm_read(ctx, (uint32_t)pick * JC_STORE_SLOT_SIZE, st->buf, JC_STORE_IMG_LEN);
        (void)jc_store_decode(st->buf, &st->img);
        st->cur_slot = pick;
        if (bad[0] || bad[1]) st->status |= JC_STORE_ST_RECOVERED;
    } else if (bad[0] || bad[1]) {
        st->status |= JC_STORE_ST_CORRUPT;
    }
}

int jc_store_commit(jc_store_t *st)
{
    if (st->status & JC_STORE_ST_NONE) return -HAL_ENOSPC;
    int slot = st->cur_slot == 0 ? 1 : 0;
    st->img.seq++;
    jc_store_encode(&st->img, st->joint, st->buf);
    int rc = st->ops->nvm_write(st->ctx, (uint32_t)slot * JC_STORE_SLOT_SIZE, st->buf, JC_STORE_IMG_LEN);
    if (rc != 0) {
        st->img.seq--;
        st->status |= JC_STORE_ST_WRITE_ERR;
        return rc < 0 ? rc : -HAL_EIO;
    }
    st->cur_slot = slot;
    return 0;
}
