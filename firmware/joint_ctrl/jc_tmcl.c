/*
 * jc_tmcl.c - TMCL over CAN and the cyclic frames (PD_IN -> PD_OUT_A/B,
 * heartbeat 0x700+n, host heartbeat 0x77F).
 *
 * Every request is checked completely before anything changes; an error
 * reply carries the request's value and leaves the state as it was.
 */
#include "jc_tmcl.h"

#include <string.h>

#include "fx.h"
#include "jc.h"
#include "jc_params.h"

int jc_tmcl_decode(const hal_can_frame_t *f, jc_tmcl_req_t *r)
{
    if (f->dlc != 7 && f->dlc != 8) return -HAL_EINVAL;
    r->cmd = f->data[0];
    r->type = f->data[1];
    r->motor = f->data[2];
    r->value = (int32_t)(((uint32_t)f->data[3] << 24) | ((uint32_t)f->data[4] << 16) |
                         ((uint32_t)f->data[5] << 8) | (uint32_t)f->data[6]);
    r->has_checksum = f->dlc == 8;
    r->checksum = f->data[7];
    return 0;
}

uint8_t jc_tmcl_checksum(uint8_t module_addr, const uint8_t *d7)
{
    unsigned sum = module_addr;
    for (int k = 0; k < 7; k++) sum += d7[k];
    return (uint8_t)sum;
}

void jc_tmcl_encode_reply(hal_can_frame_t *f, uint32_t reply_id, uint8_t module_addr,
                          uint8_t status, uint8_t cmd, int32_t value)
{
    uint32_t u = (uint32_t)value;
    f->id = reply_id & HAL_CAN_SFF_MASK;
    f->dlc = 7;
    f->data[0] = module_addr;
    f->data[1] = status;
    f->data[2] = cmd;
    f->data[3] = (uint8_t)(u >> 24);
    f->data[4] = (uint8_t)(u >> 16);
    f->data[5] = (uint8_t)(u >> 8);
    f->data[6] = (uint8_t)u;
    f->data[7] = 0;
}

static void cnt(jc_t *s, uint8_t gp)
{
    if (s->gp[gp] < INT32_MAX) s->gp[gp]++;
}

static void count_status(jc_t *s, uint8_t st)
{
    switch (st) {
    case JC_ST_CHECKSUM: cnt(s, JC_GP_CNT_CHECKSUM); break;
    case JC_ST_CMD:
    case JC_ST_NA: cnt(s, JC_GP_CNT_CMD); break;
    case JC_ST_TYPE: cnt(s, JC_GP_CNT_TYPE); break;
    case JC_ST_VALUE: cnt(s, JC_GP_CNT_VALUE); break;
    case JC_ST_LOCKED:
    case JC_ST_PROTECTED: cnt(s, JC_GP_CNT_PROTECT); break;
    default: break;
    }
}

static uint8_t store_ap(jc_t *s, uint8_t num)
{
    const jc_param_desc_t *d = jc_ap_desc(num);
    if (!d) return JC_ST_TYPE;
    if (!(d->flags & JC_P_STORE)) return JC_ST_TYPE;
    if (s->eeprom_locked) return JC_ST_LOCKED;
    jc_store_img_t *im = &s->store.img;
    int32_t old_v = im->ap[num];
    uint32_t old_m = im->ap_mask[num >> 5];
    im->ap[num] = s->ap[num];
    jc_mask_set(im->ap_mask, num);
    if (jc_store_commit(&s->store) != 0) {
        im->ap[num] = old_v;
        im->ap_mask[num >> 5] = old_m;
        cnt(s, JC_GP_CNT_NVM_ERR);
        return JC_ST_LOCKED;
    }
    return JC_ST_LOADED; /* 101: stored in the non-volatile memory */
}

static uint8_t restore_ap(jc_t *s, uint8_t num)
{
    const jc_param_desc_t *d = jc_ap_desc(num);
    if (!d) return JC_ST_TYPE;
    if (!(d->flags & JC_P_STORE)) return JC_ST_TYPE;
    const jc_store_img_t *im = &s->store.img;
    int32_t v = d->factory[s->joint - 1];
    if (jc_mask_get(im->ap_mask, num) && im->ap[num] >= d->min && im->ap[num] <= d->max) v = im->ap[num];
    s->ap[num] = v;
    return JC_ST_OK;
}

static uint8_t store_gp(jc_t *s, uint8_t bank, uint8_t num)
{
    jc_store_img_t *im = &s->store.img;
    int32_t *slot_v;
    uint32_t *mask;
    int32_t v;
    if (bank == 2) {
        if (num >= JC_NUM_UV) return JC_ST_TYPE;
        if (num < 16) return JC_ST_PROTECTED;
        slot_v = &im->uv[num];
        mask = im->uv_mask;
        v = s->uv[num];
    } else if (bank == 0) {
        const jc_param_desc_t *d = jc_gp_desc(num);
        if (!d) return JC_ST_TYPE;
        if (!(d->flags & JC_P_STORE)) return JC_ST_TYPE;
        slot_v = &im->gp[num];
        mask = im->gp_mask;
        v = s->gp[num];
    } else {
        return JC_ST_VALUE;
    }
    if (s->eeprom_locked) return JC_ST_LOCKED;
    int32_t old_v = *slot_v;
    uint32_t old_m = mask[num >> 5];
    *slot_v = v;
    jc_mask_set(mask, num);
    if (jc_store_commit(&s->store) != 0) {
        *slot_v = old_v;
        mask[num >> 5] = old_m;
        cnt(s, JC_GP_CNT_NVM_ERR);
        return JC_ST_LOCKED;
    }
    return JC_ST_LOADED;
}

static uint8_t restore_gp(jc_t *s, uint8_t bank, uint8_t num)
{
    const jc_store_img_t *im = &s->store.img;
    if (bank == 2) {
        if (num >= JC_NUM_UV) return JC_ST_TYPE;
        if (num < 16) return JC_ST_PROTECTED;
        s->uv[num] = jc_mask_get(im->uv_mask, num) ? im->uv[num] : 0;
        return JC_ST_OK;
    }
    if (bank != 0) return JC_ST_VALUE;
    const jc_param_desc_t *d = jc_gp_desc(num);
    if (!d) return JC_ST_TYPE;
    if (!(d->flags & JC_P_STORE)) return JC_ST_TYPE;
    int32_t v = d->factory[s->joint - 1];
    if (jc_mask_get(im->gp_mask, num) && im->gp[num] >= d->min && im->gp[num] <= d->max) v = im->gp[num];
    s->gp[num] = v;
    return JC_ST_OK;
}

static uint8_t gio(jc_t *s, uint8_t port, uint8_t bank, int32_t *out)
{
    switch (bank) {
    case 0: /* digital inputs: none wired */
        if (port > 7) return JC_ST_TYPE;
        *out = 0;
        return JC_ST_OK;
    case 1: /* analog: 8 supply (0.01 V), 9 temperature (0.1 degC) */
        if (port == 8) *out = s->ap[151];
        else if (port == 9) *out = s->ap[152];
        else if (port <= 7) *out = 0;
        else return JC_ST_TYPE;
        return JC_ST_OK;
    case 2: /* outputs, as last set by SIO */
        if (port > 7) return JC_ST_TYPE;
        *out = (int32_t)((s->gp[255] >> port) & 1);
        return JC_ST_OK;
    default:
        return JC_ST_VALUE;
    }
}

/* Execute one request; returns the status, *reply_v the reply value. */
static uint8_t execute(jc_t *s, const jc_tmcl_req_t *r, int32_t *reply_v)
{
    *reply_v = r->value;
    switch (r->cmd) {
    case JC_TMCL_ROR:
    case JC_TMCL_ROL:
        if (r->motor != 0) return JC_ST_VALUE;
        if (r->value < -JC_VEL_RANGE_RPM || r->value > JC_VEL_RANGE_RPM) return JC_ST_VALUE;
        return jc_set_ap(s, 2, r->cmd == JC_TMCL_ROR ? r->value : -r->value);
    case JC_TMCL_MST:
        if (r->motor != 0) return JC_ST_VALUE;
        if (s->mode == JC_MODE_OFF) {
            s->ap[2] = 0;
            return JC_ST_OK;
        }
        return jc_set_ap(s, 2, 0);
    case JC_TMCL_MVP: {
        if (r->motor != 0) return JC_ST_VALUE;
        if (r->type == 0) return jc_set_ap(s, 0, r->value);
        if (r->type == 1) {
            int64_t t = (int64_t)s->ap[0] + r->value;
            if (t > INT32_MAX || t < INT32_MIN) return JC_ST_VALUE;
            *reply_v = (int32_t)t;
            return jc_set_ap(s, 0, (int32_t)t);
        }
        return JC_ST_TYPE; /* 2 = coordinate: no coordinates here */
    }
    case JC_TMCL_SAP:
        if (r->motor != 0) return JC_ST_VALUE;
        return jc_set_ap(s, r->type, r->value);
    case JC_TMCL_GAP:
        if (r->motor != 0) return JC_ST_VALUE;
        return jc_get_ap(s, r->type, reply_v);
    case JC_TMCL_STAP:
        if (r->motor != 0) return JC_ST_VALUE;
        return store_ap(s, r->type);
    case JC_TMCL_RSAP:
        if (r->motor != 0) return JC_ST_VALUE;
        return restore_ap(s, r->type);
    case JC_TMCL_SGP:
        return jc_set_gp(s, r->motor, r->type, r->value);
    case JC_TMCL_GGP:
        return jc_get_gp(s, r->motor, r->type, reply_v);
    case JC_TMCL_STGP:
        return store_gp(s, r->motor, r->type);
    case JC_TMCL_RSGP:
        return restore_gp(s, r->motor, r->type);
    case JC_TMCL_SIO:
        if (r->motor != 2) return JC_ST_VALUE;
        if (r->type > 7) return JC_ST_TYPE;
        if (r->value != 0 && r->value != 1) return JC_ST_VALUE;
        if (r->value) s->gp[255] |= (int32_t)(1u << r->type);
        else s->gp[255] &= ~(int32_t)(1u << r->type);
        return JC_ST_OK;
    case JC_TMCL_GIO:
        return gio(s, r->type, r->motor, reply_v);
    case JC_TMCL_VERSION:
        if (r->type == 1) {
            *reply_v = JC_VERSION_BINARY;
            return JC_ST_OK;
        }
        return r->type == 0 ? JC_ST_OK : JC_ST_TYPE;
    case 13: case 30: case 31: case 32: case 128: case 129: case 131: case 132: case 133:
        return JC_ST_NA; /* TMCL commands this module does not offer */
    default:
        return JC_ST_CMD;
    }
}

static void send(jc_t *s, const hal_can_frame_t *f)
{
    (void)s->ops->can_send(s->ctx, f);
}

static void on_tmcl(jc_t *s, const hal_can_frame_t *f)
{
    uint8_t maddr = (uint8_t)s->gp[JC_GP_MODULE_ID];
    uint32_t reply_id = (uint32_t)s->gp[JC_GP_REPLY_ID];
    hal_can_frame_t out;
    jc_tmcl_req_t r;
    int32_t v = 0;
    uint8_t st;
    cnt(s, JC_GP_CNT_RX);
    s->last_cmd_us = s->now_us;
    if (jc_tmcl_decode(f, &r) != 0) {
        /* No defined code for a short/long frame: answer "wrong checksum"
         * (the frame failed its integrity check), echo d0 if present. */
        cnt(s, JC_GP_CNT_DLC);
        jc_tmcl_encode_reply(&out, reply_id, maddr, JC_ST_CHECKSUM, f->dlc ? f->data[0] : 0, 0);
        send(s, &out);
        return;
    }
    if (r.has_checksum && jc_tmcl_checksum(maddr, f->data) != r.checksum) {
        st = JC_ST_CHECKSUM;
        v = r.value;
    } else {
        st = execute(s, &r, &v);
    }
    count_status(s, st);
    if (st == JC_ST_OK && r.cmd == JC_TMCL_VERSION && r.type == 0) {
        /* 8 ASCII characters, no address/status (TMCL reference). */
        out.id = reply_id & HAL_CAN_SFF_MASK;
        out.dlc = 8;
        memcpy(out.data, JC_VERSION_STRING, 8);
        send(s, &out);
        return;
    }
    jc_tmcl_encode_reply(&out, reply_id, maddr, st, r.cmd, v);
    send(s, &out);
}

static int32_t get_le32(const uint8_t *p)
{
    return (int32_t)((uint32_t)p[0] | ((uint32_t)p[1] << 8) | ((uint32_t)p[2] << 16) | ((uint32_t)p[3] << 24));
}

static void put_le32(uint8_t *p, int32_t v)
{
    uint32_t u = (uint32_t)v;
    p[0] = (uint8_t)u;
    p[1] = (uint8_t)(u >> 8);
    p[2] = (uint8_t)(u >> 16);
    p[3] = (uint8_t)(u >> 24);
}

static void put_le16(uint8_t *p, int32_t v)
{
    int32_t c = fx_clip_i32(v, -32768, 32767);
    uint16_t u = (uint16_t)(int16_t)c;
    p[0] = (uint8_t)u;
    p[1] = (uint8_t)(u >> 8);
}

/* Process data modes (youBot): 0 stop, 1 position, 2 velocity, 3 no more
 * action, 4 set position to reference, 5 PWM, 6 current, 7 initialize. */
static void on_pd_in(jc_t *s, const hal_can_frame_t *f)
{
    if (f->dlc != 5) {
        cnt(s, JC_GP_CNT_DLC);
        return;
    }
    cnt(s, JC_GP_CNT_PD_IN);
    s->cmd_armed = true;
    s->last_cmd_us = s->now_us;
    s->pd_pending = true;
    int32_t sp = get_le32(f->data);
    uint8_t st = JC_ST_OK;
    switch (f->data[4]) {
    case 0: st = s->mode == JC_MODE_OFF ? JC_ST_OK : jc_set_ap(s, 2, 0); break;
    case 1: st = jc_set_ap(s, 0, sp); break;
    case 2: st = jc_set_ap(s, 2, sp); break;
    case 3: break;
    case 4: st = jc_set_ap(s, 1, sp); break;
    case 5: st = jc_set_ap(s, 154, sp); break;
    case 6: st = jc_set_ap(s, 155, sp); break;
    case 7: s->ap[15] = 1; break;
    default: st = JC_ST_VALUE; break;
    }
    if (st != JC_ST_OK) cnt(s, JC_GP_CNT_VALUE);
}

void jc_on_frame(jc_t *s, const hal_can_frame_t *f)
{
    if (f->id & (HAL_CAN_EFF_FLAG | HAL_CAN_RTR_FLAG | HAL_CAN_ERR_FLAG)) return;
    uint32_t id = f->id & HAL_CAN_SFF_MASK;
    if (id == (uint32_t)s->gp[JC_GP_MODULE_ID]) {
        on_tmcl(s, f);
    } else if (id == JC_ID_PD_IN + s->joint) {
        on_pd_in(s, f);
    } else if (id == JC_ID_HOST_HB) {
        s->host_hb_us = s->now_us;
    }
}

void jc_tmcl_send_cyclic(jc_t *s);

void jc_tmcl_send_cyclic(jc_t *s)
{
    hal_can_frame_t f;
    memset(&f, 0, sizeof f);
    if (s->pd_pending) {
        s->pd_pending = false;
        f.id = JC_ID_PD_OUT_A + s->joint;
        f.dlc = 8;
        int32_t pos = 0;
        (void)jc_get_ap(s, 1, &pos);
        put_le32(f.data, pos);
        put_le32(f.data + 4, s->ap[3]);
        send(s, &f);
        f.id = JC_ID_PD_OUT_B + s->joint;
        put_le16(f.data, s->ap[150]);
        put_le32(f.data + 2, (int32_t)s->flags);
        put_le16(f.data + 6, s->pwm);
        send(s, &f);
    }
    int32_t hb = s->gp[JC_GP_HB_PERIOD_MS];
    if (!s->hb_boot_sent) {
        /* CANopen boot-up message once, then the periodic state */
        s->hb_boot_sent = true;
        f.id = JC_ID_HEARTBEAT + s->joint;
        f.dlc = 1;
        f.data[0] = 0;
        send(s, &f);
        s->next_hb_us = s->now_us + (uint64_t)(hb > 0 ? hb : 0) * 1000u;
    } else if (hb > 0 && s->now_us >= s->next_hb_us) {
        f.id = JC_ID_HEARTBEAT + s->joint;
        f.dlc = 1;
        f.data[0] = 5; /* operational */
        send(s, &f);
        s->next_hb_us = s->now_us + (uint64_t)hb * 1000u;
    }
}
