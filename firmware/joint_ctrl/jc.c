/*
 * jc.c - youBot joint controller: modes, the position -> ramp -> velocity
 * -> current -> PWM cascade, safety, parameters and their store. What
 * frames do is jc_dispatch.c's, their bytes jc_tmcl.c's. Choices the
 * reference leaves open are listed in docs/joint_ctrl.md and noted where
 * they are made.
 */
#include "jc.h"

#include <string.h>

#include "fx.h"
#include "fx_pid.h"
#include "jc_params.h"

#define JC_PWM_FULL HAL_JOINT_PWM_FULL
#define JC_POS_E_LIM 65535 /* position loop input clip "e to +-65535" */
#define JC_VEL_K 65536
#define JC_POS_K 65536
/* Over-temperature threshold (ours): a flag only; the supply window (flags
 * only) is the profile's (jc_profile.h). */
#define JC_OVERTEMP_DC 1000
/* Supply and temperature until the platform reports them (24 V, 25 degC). */
#define JC_SUPPLY_DEFAULT_CV 2400
#define JC_TEMP_DEFAULT_DC 250
#define JC_TPR_DEFAULT 4000 /* encoder ticks per turn if AP 250 were 0 */
/* GP 73 codes (youBot). */
#define JC_EEPROM_LOCK_CODE 1234
#define JC_EEPROM_UNLOCK_CODE 4321
#define JC_DOUT_PORTS 8
/* GIO bank 1 (analog) ports with a signal. */
#define JC_AIN_SUPPLY 8
#define JC_AIN_TEMP 9

void jc_count(jc_t *s, uint8_t gp)
{
    if (s->gp[gp] < INT32_MAX) s->gp[gp]++;
}

bool jc_ap_factory(const jc_profile_t *p, uint8_t num, int32_t *value)
{
    const jc_param_desc_t *d = jc_ap_desc(num);
    if (!d || !p || p->set >= JC_NUM_SETS) return false;
    *value = d->factory[p->set];
    return true;
}

static int32_t act_pos(const jc_t *s)
{
    return fx_add_sat_i32(s->enc_raw, s->enc_offset);
}

static void reset_loops(jc_t *s)
{
    fx_pid_reset(&s->pid_pos);
    fx_pid_reset(&s->pid_vel);
    fx_pid_reset(&s->pid_cur);
    s->cur_init = true;
    s->i_set_mA = 0;
}

/* Enter a mode; restart the ramp from the present state so there is no jump. */
static void set_mode(jc_t *s, jc_mode_t m)
{
    s->hold_pending = false; /* a command ends the safe hold's braking phase */
    if (m != s->mode) {
        if (s->mode == JC_MODE_OFF || s->mode == JC_MODE_CUR || s->mode == JC_MODE_PWM ||
            s->mode == JC_MODE_BRAKE)
            reset_loops(s);
        if (m == JC_MODE_POS || m == JC_MODE_VEL) {
            int32_t v0 = (s->mode == JC_MODE_POS || s->mode == JC_MODE_VEL) ? fx_ramp_vel_rpm(&s->ramp) : s->ap[JC_AP_ACTUAL_VEL];
            fx_ramp_reset(&s->ramp, v0, act_pos(s));
        }
        if (m == JC_MODE_POS) fx_pid_reset(&s->pid_pos);
        s->mode = m;
    } else if (m == JC_MODE_POS) {
        /* New target while moving: the ramp continues from its own state. */
    }
}

static void motor_off(jc_t *s)
{
    s->hold_pending = false;
    s->mode = JC_MODE_OFF;
    reset_loops(s);
    s->pwm = 0;
    s->enable = false;
    s->ap[JC_AP_TARGET_VEL] = 0;
}

/* The safe state after a detected fault (AP 91): bridge off, brake, or hold
 * the present position. Hold needs the encoder: after a sensor fault it is
 * a brake. A joint that was off stays off (nothing was commanded). */
static void safe_stop(jc_t *s, bool sensor_fault)
{
    int32_t st = s->ap[JC_AP_SAFE_STATE];
    if (s->mode == JC_MODE_OFF || st == JC_SAFE_OFF) {
        motor_off(s);
    } else if (st == JC_SAFE_HOLD && !sensor_fault && s->sensor_ok) {
        /* brake at AP 6 with the velocity loop (no ramp), then hold where
         * the joint stopped (run_loops): no swing back to the onset point */
        set_mode(s, JC_MODE_VEL);
        s->ap[JC_AP_TARGET_VEL] = 0;
        s->hold_pending = true;
    } else {
        reset_loops(s);
        s->mode = JC_MODE_BRAKE;
        s->ap[JC_AP_TARGET_VEL] = 0;
    }
}

static void load_factory(jc_t *s)
{
    memset(s->ap, 0, sizeof s->ap);
    memset(s->gp, 0, sizeof s->gp);
    memset(s->uv, 0, sizeof s->uv);
    for (unsigned n = 0; n < JC_NUM_AP; n++) {
        const jc_param_desc_t *d = jc_ap_desc((uint8_t)n);
        if (d) s->ap[n] = d->factory[s->set];
    }
    for (unsigned n = 0; n < JC_NUM_GP; n++) {
        const jc_param_desc_t *d = jc_gp_desc((uint8_t)n);
        if (d) s->gp[n] = d->factory[s->set];
    }
}

/* Stored values override factory ones; entries out of range are skipped. */
static void apply_store(jc_t *s)
{
    const jc_store_img_t *im = &s->store.img;
    for (unsigned n = 0; n < JC_NUM_AP; n++) {
        const jc_param_desc_t *d = jc_ap_desc((uint8_t)n);
        if (d && (d->flags & JC_P_STORE) && jc_mask_get(im->ap_mask, n) && im->ap[n] >= d->min && im->ap[n] <= d->max)
            s->ap[n] = im->ap[n];
    }
    for (unsigned n = 0; n < JC_NUM_GP; n++) {
        const jc_param_desc_t *d = jc_gp_desc((uint8_t)n);
        if (d && (d->flags & JC_P_STORE) && jc_mask_get(im->gp_mask, n) && im->gp[n] >= d->min && im->gp[n] <= d->max)
            s->gp[n] = im->gp[n];
    }
    for (unsigned n = JC_UV_FIRST_FREE; n < JC_NUM_UV; n++)
        if (jc_mask_get(im->uv_mask, n)) s->uv[n] = im->uv[n];
}

int jc_init(jc_t *self, const hal_ops_t *ops, void *ctx, const jc_cfg_t *cfg)
{
    if (!self || !ops || !ops->can_send || !cfg) return -HAL_EINVAL;
    const jc_profile_t *p = cfg->profile ? cfg->profile : jc_profile_youbot(cfg->joint);
    if (!p || p->set >= JC_NUM_SETS || p->module_id < 1) return -HAL_EINVAL;
    memset(self, 0, sizeof *self);
    self->ops = ops;
    self->ctx = ctx;
    self->profile = p;
    self->joint = p->module_id;
    self->set = p->set;
    load_factory(self);
    jc_store_load(&self->store, ops, ctx, self->joint);
    apply_store(self);
    self->gp[JC_GP_STORE_STATUS] = (int32_t)self->store.status;
    fx_ramp_init(&self->ramp, self->ap[JC_AP_ENC_STEPS]);
    fx_disder_init(&self->vel_dd, JC_VEL_WINDOW_MS);
    fx_i2t_reset(&self->i2t);
    self->mode = JC_MODE_OFF;
    self->enable = false;
    return 0;
}

/* ---- parameters -------------------------------------------------------- */

static void update_flags(jc_t *s);

static int32_t ap_live(jc_t *s, uint8_t num)
{
    switch (num) {
    case JC_AP_ACTUAL_POS: return act_pos(s);
    case JC_AP_RAMP_VEL: return fx_ramp_vel_rpm(&s->ramp);
    case JC_AP_I2T_SUM: return fx_i2t_sum_A2ms(&s->i2t);
    case JC_AP_I2T_EXCEED_CNT: return (int32_t)(s->i2t.exceed_count > INT32_MAX ? INT32_MAX : s->i2t.exceed_count);
    case JC_AP_I2T_CLEAR: return s->i2t.flag ? 1 : 0;
    case JC_AP_STATUS_FLAGS: update_flags(s); return (int32_t)s->flags; /* fresh after a command */
    case JC_AP_CLEAR_TIMEOUT: return (s->flags & JC_F_TIMEOUT) ? 1 : 0;
    case JC_AP_CUR_ERR: return s->pid_cur.e;
    case JC_AP_CUR_ERR_SUM: return fx_pid_esum_i32(&s->pid_cur);
    case JC_AP_POS_ERR: return s->pid_pos.e;
    case JC_AP_POS_ERR_SUM: return fx_pid_esum_i32(&s->pid_pos);
    case JC_AP_VEL_ERR: return s->pid_vel.e;
    case JC_AP_VEL_ERR_SUM: return fx_pid_esum_i32(&s->pid_vel);
    case JC_AP_PASSWORD: return 0;
    default: return s->ap[num];
    }
}

uint8_t jc_get_ap(jc_t *self, uint8_t num, int32_t *value)
{
    const jc_param_desc_t *d = jc_ap_desc(num);
    if (!d) return JC_ST_TYPE;
    *value = ap_live(self, num);
    return JC_ST_OK;
}

uint8_t jc_set_ap(jc_t *s, uint8_t num, int32_t v)
{
    const jc_param_desc_t *d = jc_ap_desc(num);
    if (!d) return JC_ST_TYPE;
    if (!(d->flags & JC_P_W)) return JC_ST_TYPE; /* read-only: no such settable type */
    if (v < d->min || v > d->max) return JC_ST_VALUE;
    if ((d->flags & JC_P_PROT) && !s->protect_unlocked) return JC_ST_PROTECTED;
    switch (num) {
    case JC_AP_TARGET_POS:
        if (s->ap[JC_AP_SOFT_LIMIT_EN] && (v < s->ap[JC_AP_SOFT_LIMIT_MIN] || v > s->ap[JC_AP_SOFT_LIMIT_MAX])) return JC_ST_VALUE; /* outside the soft limits */
        s->ap[JC_AP_TARGET_POS] = v;
        set_mode(s, JC_MODE_POS);
        return JC_ST_OK;
    case JC_AP_ACTUAL_POS: /* set the actual position: re-zero the encoder */
        if (s->ap[JC_AP_SOFT_LIMIT_EN]) return JC_ST_VALUE; /* would move the soft-limit window: disable it first */
        s->enc_offset = fx_sub_sat_i32(v, s->enc_raw);
        fx_disder_reset(&s->vel_dd);
        s->vel_gap = true; /* AP 3 held, no jump across the re-zero */
        if (s->mode == JC_MODE_POS) {
            s->ap[JC_AP_TARGET_POS] = v; /* hold where we are instead of jumping */
            fx_ramp_reset(&s->ramp, 0, v);
        }
        return JC_ST_OK;
    case JC_AP_TARGET_VEL:
        s->ap[JC_AP_TARGET_VEL] = v;
        set_mode(s, JC_MODE_VEL);
        return JC_ST_OK;
    case JC_AP_SOFT_LIMIT_EN:
    case JC_AP_SOFT_LIMIT_MIN:
    case JC_AP_SOFT_LIMIT_MAX: {
        /* the window must stay ordered while enabled */
        int32_t en = num == JC_AP_SOFT_LIMIT_EN ? v : s->ap[JC_AP_SOFT_LIMIT_EN];
        int32_t lo = num == JC_AP_SOFT_LIMIT_MIN ? v : s->ap[JC_AP_SOFT_LIMIT_MIN], hi = num == JC_AP_SOFT_LIMIT_MAX ? v : s->ap[JC_AP_SOFT_LIMIT_MAX];
        if (en && lo > hi) return JC_ST_VALUE;
        s->ap[num] = v;
        return JC_ST_OK;
    }
    case JC_AP_INIT_JOINT:
        s->ap[JC_AP_INIT_JOINT] = v; /* commutation init: nothing to do in this model */
        return JC_ST_OK;
    case JC_AP_I2T_CLEAR:
        if (v == 1) (void)fx_i2t_clear(&s->i2t, s->ap[JC_AP_I2T_LIMIT]);
        return JC_ST_OK;
    case JC_AP_TARGET_PWM:
        s->ap[JC_AP_TARGET_PWM] = v;
        set_mode(s, JC_MODE_PWM);
        return JC_ST_OK;
    case JC_AP_TARGET_CURRENT:
        s->ap[JC_AP_TARGET_CURRENT] = v;
        set_mode(s, JC_MODE_CUR);
        return JC_ST_OK;
    case JC_AP_CLEAR_TIMEOUT:
        s->flags &= ~(JC_F_TIMEOUT | JC_F_HOST_HB_LOST);
        s->last_cmd_us = s->now_us;
        s->host_hb_us = s->now_us;
        return JC_ST_OK;
    case JC_AP_PASSWORD:
        s->protect_unlocked = (v == JC_PROTECT_PASSWORD);
        return JC_ST_OK;
    case JC_AP_ENC_STEPS:
        s->ap[JC_AP_ENC_STEPS] = v;
        fx_ramp_init(&s->ramp, v);
        fx_ramp_reset(&s->ramp, 0, act_pos(s));
        return JC_ST_OK;
    default:
        s->ap[num] = v;
        return JC_ST_OK;
    }
}

uint8_t jc_get_gp(jc_t *s, uint8_t bank, uint8_t num, int32_t *value)
{
    if (bank == JC_BANK_USER) {
        if (num >= JC_NUM_UV) return JC_ST_TYPE;
        *value = s->uv[num];
        return JC_ST_OK;
    }
    if (bank != JC_BANK_GLOBAL) return JC_ST_VALUE;
    if (!jc_gp_desc(num)) return JC_ST_TYPE;
    switch (num) {
    case JC_GP_EEPROM_LOCK: *value = s->eeprom_locked ? 1 : 0; break;
    case JC_GP_TICK_MS: *value = (int32_t)(uint32_t)(s->now_us / 1000u); break;
    case JC_GP_STORE_STATUS: *value = (int32_t)s->store.status; break;
    default: *value = s->gp[num]; break;
    }
    return JC_ST_OK;
}

uint8_t jc_set_gp(jc_t *s, uint8_t bank, uint8_t num, int32_t v)
{
    if (bank == JC_BANK_USER) {
        if (num >= JC_NUM_UV) return JC_ST_TYPE;
        if (num < JC_UV_FIRST_FREE) return JC_ST_PROTECTED; /* youBot: variables 0..15 protected */
        s->uv[num] = v;
        return JC_ST_OK;
    }
    if (bank != JC_BANK_GLOBAL) return JC_ST_VALUE;
    const jc_param_desc_t *d = jc_gp_desc(num);
    if (!d) return JC_ST_TYPE;
    if (!(d->flags & JC_P_W)) return JC_ST_TYPE;
    if (num >= JC_GP_CNT_FIRST && num <= JC_GP_CNT_LAST) {
        if (v != 0) return JC_ST_VALUE;
        s->gp[num] = 0;
        return JC_ST_OK;
    }
    if (num == JC_GP_EEPROM_LOCK) {
        if (v == JC_EEPROM_LOCK_CODE) s->eeprom_locked = true;
        else if (v == JC_EEPROM_UNLOCK_CODE) s->eeprom_locked = false;
        else return JC_ST_VALUE;
        return JC_ST_OK;
    }
    if (v < d->min || v > d->max) return JC_ST_VALUE;
    if (num == JC_GP_HOST_HB_MS) s->host_hb_us = s->now_us; /* (re)arm from now */
    s->gp[num] = v;
    return JC_ST_OK;
}

/* ---- store, I/O, events (TMCL's other parameter commands) ------------- */

uint8_t jc_store_ap(jc_t *s, uint8_t num)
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
        jc_count(s, JC_GP_CNT_NVM_ERR);
        return JC_ST_LOCKED;
    }
    return JC_ST_OK; /* REPLY_OK once durable (nvm_write returned), as Trinamic's modules answer */
}

uint8_t jc_restore_ap(jc_t *s, uint8_t num)
{
    const jc_param_desc_t *d = jc_ap_desc(num);
    if (!d) return JC_ST_TYPE;
    if (!(d->flags & JC_P_STORE)) return JC_ST_TYPE;
    const jc_store_img_t *im = &s->store.img;
    int32_t v = d->factory[s->set];
    if (jc_mask_get(im->ap_mask, num) && im->ap[num] >= d->min && im->ap[num] <= d->max) v = im->ap[num];
    s->ap[num] = v;
    return JC_ST_OK;
}

uint8_t jc_store_gp(jc_t *s, uint8_t bank, uint8_t num)
{
    jc_store_img_t *im = &s->store.img;
    int32_t *slot_v;
    uint32_t *mask;
    int32_t v;
    if (bank == JC_BANK_USER) {
        if (num >= JC_NUM_UV) return JC_ST_TYPE;
        if (num < JC_UV_FIRST_FREE) return JC_ST_PROTECTED;
        slot_v = &im->uv[num];
        mask = im->uv_mask;
        v = s->uv[num];
    } else if (bank == JC_BANK_GLOBAL) {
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
        jc_count(s, JC_GP_CNT_NVM_ERR);
        return JC_ST_LOCKED;
    }
    return JC_ST_OK;
}

uint8_t jc_restore_gp(jc_t *s, uint8_t bank, uint8_t num)
{
    const jc_store_img_t *im = &s->store.img;
    if (bank == JC_BANK_USER) {
        if (num >= JC_NUM_UV) return JC_ST_TYPE;
        if (num < JC_UV_FIRST_FREE) return JC_ST_PROTECTED;
        s->uv[num] = jc_mask_get(im->uv_mask, num) ? im->uv[num] : 0;
        return JC_ST_OK;
    }
    if (bank != JC_BANK_GLOBAL) return JC_ST_VALUE;
    const jc_param_desc_t *d = jc_gp_desc(num);
    if (!d) return JC_ST_TYPE;
    if (!(d->flags & JC_P_STORE)) return JC_ST_TYPE;
    int32_t v = d->factory[s->set];
    if (jc_mask_get(im->gp_mask, num) && im->gp[num] >= d->min && im->gp[num] <= d->max) v = im->gp[num];
    s->gp[num] = v;
    return JC_ST_OK;
}

uint8_t jc_stop(jc_t *s)
{
    if (s->mode == JC_MODE_OFF) {
        s->ap[JC_AP_TARGET_VEL] = 0; /* no velocity mode for a joint that is off */
        return JC_ST_OK;
    }
    return jc_set_ap(s, JC_AP_TARGET_VEL, 0);
}

uint8_t jc_set_output(jc_t *s, uint8_t port, int32_t value)
{
    if (port >= JC_DOUT_PORTS) return JC_ST_TYPE;
    if (value != 0 && value != 1) return JC_ST_VALUE;
    if (value) s->dout = (uint8_t)(s->dout | (1u << port));
    else s->dout = (uint8_t)(s->dout & ~(1u << port));
    return JC_ST_OK;
}

uint8_t jc_get_io(jc_t *s, uint8_t bank, uint8_t port, int32_t *out)
{
    switch (bank) {
    case 0: /* digital inputs: none wired */
        if (port >= JC_DOUT_PORTS) return JC_ST_TYPE;
        *out = 0;
        return JC_ST_OK;
    case 1: /* analog: 8 supply (0.01 V), 9 temperature (0.1 degC), 0..7 not wired */
        if (port == JC_AIN_SUPPLY) *out = s->ap[JC_AP_SUPPLY_CV];
        else if (port == JC_AIN_TEMP) *out = s->ap[JC_AP_TEMP_DC];
        else if (port < JC_AIN_SUPPLY) *out = 0;
        else return JC_ST_TYPE;
        return JC_ST_OK;
    case 2: /* outputs, as last set by SIO */
        if (port >= JC_DOUT_PORTS) return JC_ST_TYPE;
        *out = (s->dout >> port) & 1;
        return JC_ST_OK;
    default:
        return JC_ST_VALUE;
    }
}

void jc_note_command(jc_t *s, bool cyclic)
{
    /* AP 90 watches cyclic data (the EtherCAT watchdog): a PD_IN arms it */
    if (cyclic) s->cmd_armed = true;
    s->last_cmd_us = s->now_us;
}

void jc_note_host_heartbeat(jc_t *s)
{
    s->host_hb_us = s->now_us;
}

/* ---- control ----------------------------------------------------------- */

static void read_supply(jc_t *s)
{
    int32_t cv = JC_SUPPLY_DEFAULT_CV, dc = JC_TEMP_DEFAULT_DC;
    if (s->ops->joint_supply_read && s->ops->joint_supply_read(s->ctx, &cv, &dc) == 0) {
        s->ap[JC_AP_SUPPLY_CV] = cv;
        s->ap[JC_AP_TEMP_DC] = dc;
    } else if (s->ap[JC_AP_SUPPLY_CV] == 0) {
        s->ap[JC_AP_SUPPLY_CV] = cv;
        s->ap[JC_AP_TEMP_DC] = dc;
    }
}

/* Encoder plausibility: the back-EMF the bridge sees (V - R i averaged over
 * the last control period, so L di/dt cancels) says the motor turns faster
 * than JC_ENC_STUCK_RPM, but the count has not moved for JC_ENC_STUCK_MS:
 * the encoder is stuck. A joint held against gravity or pushing on a stop
 * has V = R i (no back-EMF) and is not flagged. Cleared when the count moves. */
static void check_plausible(jc_t *s, bool ok)
{
    int64_t emf_mV = s->emf_n > 0 ? s->emf_acc_mV / s->emf_n : 0;
    s->emf_acc_mV = 0;
    s->emf_n = 0;
    if (s->enc_stuck) {
        if (!ok || s->enc_raw != s->stuck_pos) {
            s->enc_stuck = false; /* moving again (or lost: the timeout handles it) */
            s->stuck_ms = 0;
            s->stuck_pos = s->enc_raw;
            fx_disder_reset(&s->vel_dd);
        }
        return;
    }
    int64_t ke = s->ap[JC_AP_KE];
    int64_t w_rpm = ke > 0 ? emf_mV * 1000 / ke : 0;
    if (ok && (w_rpm > JC_ENC_STUCK_RPM || w_rpm < -JC_ENC_STUCK_RPM) && s->enc_raw == s->stuck_pos) {
        s->stuck_ms++;
    } else {
        s->stuck_ms = 0;
        s->stuck_pos = s->enc_raw;
    }
    if (s->stuck_ms >= JC_ENC_STUCK_MS) {
        s->enc_stuck = true;
        jc_count(s, JC_GP_CNT_ENC_STUCK);
        s->sensor_ok = false;
        safe_stop(s, true);
    }
}

static void read_sensor(jc_t *s)
{
    int32_t pos = 0;
    uint8_t hall = 0;
    int rc = s->ops->joint_encoder_read ? s->ops->joint_encoder_read(s->ctx, &pos, &hall) : -HAL_EIO;
    if (rc == 0) {
        s->enc_new = true;
        if (s->sensor_lost) fx_disder_reset(&s->vel_dd); /* no velocity across the gap */
        s->enc_raw = pos;
        s->last_sense_us = s->now_us;
        if (!s->have_sensor) fx_disder_reset(&s->vel_dd);
        s->have_sensor = true;
    }
    bool ok = s->have_sensor && rc != -HAL_EIO && s->now_us - s->last_sense_us < JC_SENSOR_TIMEOUT_US;
    /* One timeout event per loss (also when no frame ever came within the
     * timeout after boot): count it and stop the motor. */
    if (!ok && !s->sensor_lost && (s->have_sensor || s->now_us >= JC_SENSOR_TIMEOUT_US)) {
        s->sensor_lost = true;
        jc_count(s, JC_GP_CNT_SENSOR_TIMEOUT);
        s->sensor_ok = false;
        safe_stop(s, true);
    }
    if (ok) s->sensor_lost = false;
    check_plausible(s, ok);
    s->sensor_ok = ok && !s->enc_stuck;
}

static void check_timeouts(jc_t *s)
{
    /* AP 90 command timeout: armed by the first PD_IN (the EtherCAT
     * watchdog watches cyclic data), fed by PD_IN and TMCL requests. */
    if (s->cmd_armed && s->ap[JC_AP_CMD_TIMEOUT_MS] > 0 && !(s->flags & JC_F_TIMEOUT) &&
        s->now_us - s->last_cmd_us >= (uint64_t)s->ap[JC_AP_CMD_TIMEOUT_MS] * 1000u) {
        s->flags |= JC_F_TIMEOUT;
        jc_count(s, JC_GP_CNT_CMD_TIMEOUT);
        safe_stop(s, false);
    }
    int32_t hb = s->gp[JC_GP_HOST_HB_MS];
    if (hb > 0 && !(s->flags & JC_F_HOST_HB_LOST) && s->now_us - s->host_hb_us >= (uint64_t)hb * 1500u) {
        s->flags |= JC_F_HOST_HB_LOST | JC_F_TIMEOUT;
        jc_count(s, JC_GP_CNT_HOST_HB_TIMEOUT);
        safe_stop(s, false);
    }
}

/* Actual velocity (AP 3): DisDer of the encoder, one sample per control
 * period: rpm = dticks * 60000 / (ticks_per_rev * period_ms * window). */
static int32_t vel_rpm(jc_t *s, int32_t pos)
{
    int32_t tpr = s->ap[JC_AP_ENC_STEPS] > 0 ? s->ap[JC_AP_ENC_STEPS] : JC_TPR_DEFAULT;
    int32_t period_ms = s->ap[JC_AP_PID_PERIOD_MS] < 1 ? 1 : s->ap[JC_AP_PID_PERIOD_MS];
    return fx_disder_step(&s->vel_dd, pos, 60000, tpr * period_ms);
}

/* AP 3 once per control period. A period without a new sample holds the
 * last estimate (a stale count would read as a stop: the velocity loop
 * would push and the back-EMF window would be wrong); the DisDer restarts
 * with the next sample. */
static int32_t update_vel(jc_t *s, int32_t pos)
{
    bool fresh = s->enc_new;
    s->enc_new = false;
    if (!fresh) {
        s->vel_gap = true;
        return s->ap[JC_AP_ACTUAL_VEL];
    }
    if (s->vel_gap) {
        s->vel_gap = false;
        fx_disder_reset(&s->vel_dd);
        (void)vel_rpm(s, pos);
        return s->ap[JC_AP_ACTUAL_VEL];
    }
    return vel_rpm(s, pos);
}

static void run_loops(jc_t *s, int32_t dt_us)
{
    int32_t pos = act_pos(s);
    int32_t v = update_vel(s, pos);
    s->ap[JC_AP_ACTUAL_VEL] = v;
    int32_t vmax = s->ap[JC_AP_MAX_POS_VEL];
    int32_t v_set = 0;
    fx_pid_gains_t g, g1, g2;

    if (s->mode == JC_MODE_POS) {
        g1 = (fx_pid_gains_t){s->ap[JC_AP_POS_P1], s->ap[JC_AP_POS_I1], s->ap[JC_AP_POS_D1], s->ap[JC_AP_POS_ICLIP1]};
        g2 = (fx_pid_gains_t){s->ap[JC_AP_POS_P2], s->ap[JC_AP_POS_I2], s->ap[JC_AP_POS_D2], s->ap[JC_AP_POS_ICLIP2]};
        fx_pid_gains_blend(&g, &g1, &g2, v, s->ap[JC_AP_POS_SWITCH_THR]);
        if (s->ap[JC_AP_RAMP_EN]) {
            /* v-ramp mode: trapezoid reference + position PID on its lag */
            int32_t v_ff = fx_ramp_pos_step(&s->ramp, s->ap[JC_AP_TARGET_POS], vmax, s->ap[JC_AP_ACCEL], dt_us);
            int32_t e = fx_clip_i32(fx_sub_sat_i32(fx_ramp_pos_ticks(&s->ramp), pos), -JC_POS_E_LIM, JC_POS_E_LIM);
            v_set = fx_clip_i32(fx_add_sat_i32(v_ff, fx_pid_step_i32(&s->pid_pos, &g, e, vmax, JC_POS_K)), -vmax, vmax);
        } else {
            /* PID mode: the position PID output is the velocity set point */
            int32_t e = fx_clip_i32(fx_sub_sat_i32(s->ap[JC_AP_TARGET_POS], pos), -JC_POS_E_LIM, JC_POS_E_LIM);
            v_set = fx_pid_step_i32(&s->pid_pos, &g, e, vmax, JC_POS_K);
            fx_ramp_reset(&s->ramp, v_set, pos);
        }
        s->ap[JC_AP_TARGET_VEL] = v_set; /* the position loop writes the target velocity (AP 2) */
    } else if (s->mode == JC_MODE_VEL && s->hold_pending) {
        v_set = 0;
        fx_ramp_reset(&s->ramp, 0, pos);
        if (fx_abs_sat_i32(v) <= JC_HOLD_RPM) {
            s->mode = JC_MODE_POS; /* the velocity PID keeps its state (the load) */
            s->hold_pending = false;
            s->ap[JC_AP_TARGET_POS] = pos;
            fx_pid_reset(&s->pid_pos);
        }
    } else if (s->mode == JC_MODE_VEL) {
        if (s->ap[JC_AP_RAMP_EN])
            v_set = fx_ramp_vel_step(&s->ramp, s->ap[JC_AP_TARGET_VEL], vmax, s->ap[JC_AP_ACCEL], dt_us);
        else {
            v_set = fx_clip_i32(s->ap[JC_AP_TARGET_VEL], -vmax, vmax);
            fx_ramp_reset(&s->ramp, v_set, pos);
        }
    }

    /* Soft limits (AP 60..62) in velocity, current and PWM mode: commanded
     * outward and the ramp's stopping distance at AP 11 from the present
     * speed (v^2 tpr / (120 a) ticks, plus two periods of travel) reaches a
     * limit, or already past it -> position mode targeting the limit; the
     * ramp starts at the present speed and stops there. With AP 60 on also
     * the speed guard: current or PWM mode faster than AP 4 ->
     * velocity mode at AP 4 (the real board has neither). */
    if (s->ap[JC_AP_SOFT_LIMIT_EN] && !s->hold_pending &&
        (s->mode == JC_MODE_VEL || s->mode == JC_MODE_CUR || s->mode == JC_MODE_PWM)) {
        int32_t dir = s->mode == JC_MODE_VEL ? v_set : (s->mode == JC_MODE_CUR ? s->ap[JC_AP_TARGET_CURRENT] : s->ap[JC_AP_TARGET_PWM]);
        int64_t tpr = s->ap[JC_AP_ENC_STEPS] > 0 ? s->ap[JC_AP_ENC_STEPS] : JC_TPR_DEFAULT, acc = s->ap[JC_AP_ACCEL] > 0 ? s->ap[JC_AP_ACCEL] : 1;
        int64_t per_ms = s->ap[JC_AP_PID_PERIOD_MS] < 1 ? 1 : s->ap[JC_AP_PID_PERIOD_MS];
        int64_t d = (int64_t)v * v * tpr / (120 * acc) + (v < 0 ? -(int64_t)v : v) * tpr * per_ms * 2 / 60000;
        bool out_hi = dir > 0 && (pos > s->ap[JC_AP_SOFT_LIMIT_MAX] || (v > 0 && pos + d >= s->ap[JC_AP_SOFT_LIMIT_MAX]));
        bool out_lo = dir < 0 && (pos < s->ap[JC_AP_SOFT_LIMIT_MIN] || (v < 0 && pos - d <= s->ap[JC_AP_SOFT_LIMIT_MIN]));
        if (out_hi || out_lo) {
            int32_t lim = out_hi ? s->ap[JC_AP_SOFT_LIMIT_MAX] : s->ap[JC_AP_SOFT_LIMIT_MIN];
            bool past = out_hi ? pos > lim : pos < lim;
            jc_count(s, JC_GP_CNT_SOFT_LIMIT);
            int32_t v0 = s->mode == JC_MODE_VEL ? fx_ramp_vel_rpm(&s->ramp) : v;
            set_mode(s, JC_MODE_POS);
            s->ap[JC_AP_TARGET_POS] = lim;
            /* past the limit: brake onto it with the position PID */
            fx_ramp_reset(&s->ramp, past ? 0 : v0, past ? lim : pos);
            fx_pid_reset(&s->pid_pos);
            v_set = past ? 0 : fx_clip_i32(v0, -vmax, vmax);
        } else if (s->mode != JC_MODE_VEL && fx_abs_sat_i32(v) > vmax) {
            jc_count(s, JC_GP_CNT_SOFT_LIMIT);
            int32_t vt = v > 0 ? vmax : -vmax;
            set_mode(s, JC_MODE_VEL);
            s->ap[JC_AP_TARGET_VEL] = vt;
            fx_ramp_reset(&s->ramp, vt, pos);
            v_set = vt;
        }
    }

    if (s->mode == JC_MODE_POS || s->mode == JC_MODE_VEL) {
        g1 = (fx_pid_gains_t){s->ap[JC_AP_VEL_P1], s->ap[JC_AP_VEL_I1], s->ap[JC_AP_VEL_D1], s->ap[JC_AP_VEL_ICLIP1]};
        g2 = (fx_pid_gains_t){s->ap[JC_AP_VEL_P2], s->ap[JC_AP_VEL_I2], s->ap[JC_AP_VEL_D2], s->ap[JC_AP_VEL_ICLIP2]};
        fx_pid_gains_blend(&g, &g1, &g2, v, s->ap[JC_AP_VEL_SWITCH_THR]); /* scheduled on |v actual| */
        int32_t e = fx_pid_error_i32(v_set, vmax, v);
        s->i_set_mA = fx_pid_step_i32(&s->pid_vel, &g, e, s->ap[JC_AP_MAX_CURRENT], JC_VEL_K);
    } else if (s->mode == JC_MODE_CUR) {
        s->i_set_mA = s->ap[JC_AP_TARGET_CURRENT];
    } else {
        s->i_set_mA = 0;
    }
    s->ap[JC_AP_TARGET_CURRENT] = s->mode == JC_MODE_CUR ? s->ap[JC_AP_TARGET_CURRENT] : s->i_set_mA;
}

static void update_flags(jc_t *s)
{
    uint32_t f = s->flags & (JC_F_TIMEOUT | JC_F_HOST_HB_LOST | JC_F_OVERCURRENT);
    if (s->i2t.flag) f |= JC_F_I2T;
    if (!s->sensor_ok) f |= JC_F_ENCODER_ERR;
    if (s->ap[JC_AP_SUPPLY_CV] < s->profile->supply_min_cV) f |= JC_F_UNDERVOLTAGE;
    if (s->ap[JC_AP_SUPPLY_CV] > s->profile->supply_max_cV) f |= JC_F_OVERVOLTAGE;
    if (s->ap[JC_AP_TEMP_DC] > JC_OVERTEMP_DC) f |= JC_F_OVERTEMP;
    if (fx_abs_sat_i32(s->ap[JC_AP_ACTUAL_VEL]) <= s->ap[JC_AP_HALTED_VEL]) f |= JC_F_HALTED;
    switch (s->mode) {
    case JC_MODE_PWM: f |= JC_F_PWM_MODE; break;
    case JC_MODE_VEL: f |= JC_F_VEL_MODE; break;
    case JC_MODE_POS: f |= JC_F_POS_MODE; break;
    case JC_MODE_CUR: f |= JC_F_CUR_MODE; break;
    default: break;
    }
    if (!s->enable) f |= JC_F_FREERUNNING;
    if (s->mode == JC_MODE_POS && fx_pos_end(act_pos(s), s->ap[JC_AP_TARGET_POS], s->ap[JC_AP_TARGET_REACHED_DIST], s->ap[JC_AP_ACTUAL_VEL], s->ap[JC_AP_MAX_VEL_SET_POS]))
        f |= JC_F_POS_END;
    /* No commutation to find in this model: initialized once sensed. */
    if (s->have_sensor) f |= JC_F_INITIALIZED;
    s->flags = f;
}

void jc_step_control(jc_t *s, uint64_t now_us)
{
    s->now_us = now_us;
    read_supply(s);
    read_sensor(s);
    check_timeouts(s);
    int32_t period_us = (s->ap[JC_AP_PID_PERIOD_MS] < 1 ? 1 : s->ap[JC_AP_PID_PERIOD_MS]) * 1000;
    if (!s->ctrl_started || now_us - s->last_ctrl_us >= (uint64_t)period_us) {
        uint64_t dt = s->ctrl_started ? now_us - s->last_ctrl_us : (uint64_t)period_us;
        s->ctrl_started = true;
        s->last_ctrl_us = now_us;
        /* Without a sensor the selected mode is kept (flags show it) but no
         * loop runs and the bridge stays off (jc_step_current). */
        if (!s->sensor_ok) reset_loops(s);
        if (s->mode != JC_MODE_OFF && s->sensor_ok) run_loops(s, (int32_t)(dt > 100000u ? 100000u : dt));
        else {
            s->ap[JC_AP_ACTUAL_VEL] = update_vel(s, act_pos(s));
            s->i_set_mA = 0;
        }
        fx_i2t_step(&s->i2t, s->ap[JC_AP_ACTUAL_CURRENT], period_us, s->ap[JC_AP_I2T_TAU_MS], s->ap[JC_AP_I2T_LIMIT]);
        if (s->i2t.flag && !(s->flags & JC_F_I2T)) jc_count(s, JC_GP_CNT_I2T);
    }
    update_flags(s);
    if (s->ops->watchdog_kick) s->ops->watchdog_kick(s->ctx);
    jc_send_cyclic(s);
}

/* Phase voltage (mV) -> PWM counts at the measured supply, saturated. */
static int32_t mv_to_pwm(const jc_t *s, int64_t mV)
{
    int64_t sup_cV = s->ap[JC_AP_SUPPLY_CV] > 100 ? s->ap[JC_AP_SUPPLY_CV] : 100;
    return fx_sat_i32(mV * JC_PWM_FULL / (sup_cV * 10));
}

static int64_t pwm_to_mv(const jc_t *s, int32_t pwm)
{
    return (int64_t)pwm * s->ap[JC_AP_SUPPLY_CV] * 10 / JC_PWM_FULL;
}

void jc_step_current(jc_t *s)
{
    int32_t i = 0;
    if (s->ops->joint_current_read && s->ops->joint_current_read(s->ctx, &i) == 0) s->ap[JC_AP_ACTUAL_CURRENT] = i;
    /* back-EMF seen by the bridge: the last applied voltage minus R i */
    if (s->enable) {
        s->emf_acc_mV += pwm_to_mv(s, s->pwm) - (int64_t)s->ap[JC_AP_COIL_R_MOHM] * s->ap[JC_AP_ACTUAL_CURRENT] / 1000;
        s->emf_n++;
    }
    int32_t div = s->ap[JC_AP_CUR_LOOP_DIV] < 1 ? 1 : s->ap[JC_AP_CUR_LOOP_DIV];
    if (++s->cur_div < div) return;
    s->cur_div = 0;

    int32_t pwm_lim = s->ap[JC_AP_PWM_LIMIT];
    int32_t i_lim = s->ap[JC_AP_MAX_CURRENT];
    int32_t i_abs = fx_abs_sat_i32(s->ap[JC_AP_ACTUAL_CURRENT]);
    int32_t pwm = 0;
    bool en = true;
    /* Fast overcurrent cut: above AP 6 + 1/16 the bridge opens for this step
     * (the current then decays through the diodes), status bit 0. */
    bool oc = i_abs > i_lim + i_lim / 16;
    if (oc && !(s->flags & JC_F_OVERCURRENT)) jc_count(s, JC_GP_CNT_OVERCURRENT);
    if (oc) s->flags |= JC_F_OVERCURRENT;
    else s->flags &= ~JC_F_OVERCURRENT;

    /* PWM window that keeps the predicted current (V - Ke w) / R within
     * AP 6, from the encoder velocity: a bridge enabled on a moving joint
     * cannot drive more than AP 6 against (or with) the back-EMF. */
    bool vel_ok = s->sensor_ok && s->ap[JC_AP_KE] > 0;
    int32_t emf_pwm = 0, lo = -pwm_lim, hi = pwm_lim;
    if (vel_ok) {
        emf_pwm = mv_to_pwm(s, (int64_t)s->ap[JC_AP_KE] * s->ap[JC_AP_ACTUAL_VEL] / 1000);
        int32_t band = mv_to_pwm(s, (int64_t)s->ap[JC_AP_COIL_R_MOHM] * i_lim / 1000);
        lo = fx_clip_i32(fx_sub_sat_i32(emf_pwm, band), -pwm_lim, pwm_lim);
        hi = fx_clip_i32(fx_add_sat_i32(emf_pwm, band), -pwm_lim, pwm_lim);
        if (emf_pwm - band > pwm_lim || emf_pwm + band < -pwm_lim) en = false; /* faster than the supply can hold */
    }

    jc_mode_t m = s->mode;
    if (m != JC_MODE_OFF && !s->sensor_ok)
        m = s->ap[JC_AP_SAFE_STATE] >= JC_SAFE_BRAKE && s->have_sensor ? JC_MODE_BRAKE : JC_MODE_OFF; /* never sensed: off */
    if (m == JC_MODE_OFF) {
        en = false;
        fx_pid_reset(&s->pid_cur);
        s->cur_init = true;
    } else if (m == JC_MODE_BRAKE || s->i2t.flag) {
        /* Windings shorted (V = 0), the PWM window bounds the current. With
         * no velocity: short while |I| <= AP 6 / 2, open above (a chopper:
         * the current rises up to ~1 A per 50 us step at 13 V back-EMF). */
        pwm = fx_clip_i32(0, lo, hi);
        if (!vel_ok && i_abs > i_lim / 2) en = false;
        fx_pid_reset(&s->pid_cur);
        s->cur_init = true;
    } else if (m == JC_MODE_PWM) {
        pwm = fx_clip_i32(s->ap[JC_AP_TARGET_PWM], lo, hi);
    } else {
        fx_pid_gains_t g = {s->ap[JC_AP_CUR_P], s->ap[JC_AP_CUR_I], s->ap[JC_AP_CUR_D], s->ap[JC_AP_CUR_ICLIP]};
        if (s->cur_init) {
            /* bumpless start: the I-term begins at the back-EMF */
            s->cur_init = false;
            if (g.i > 0) s->pid_cur.esum = (int64_t)fx_clip_i32(emf_pwm, lo, hi) * JC_CURRENT_I_DIV / g.i;
        }
        int32_t e = fx_pid_error_i32(s->i_set_mA, i_lim, s->ap[JC_AP_ACTUAL_CURRENT]);
        pwm = fx_clip_i32(fx_pid_step_i32(&s->pid_cur, &g, e, pwm_lim, JC_CURRENT_I_DIV), lo, hi);
    }
    if (oc) en = false;
    if (!en) pwm = 0;
    s->pwm = pwm;
    s->enable = en;
    /* AP 157 supply current: the winding current scaled by the duty (mA). */
    s->ap[JC_AP_SUPPLY_CURRENT] = fx_abs_sat_i32(fx_muldiv_trunc_i32(s->ap[JC_AP_ACTUAL_CURRENT], en ? pwm : 0, HAL_JOINT_PWM_FULL));
    if (s->ops->joint_pwm_write) (void)s->ops->joint_pwm_write(s->ctx, pwm, en);
}
