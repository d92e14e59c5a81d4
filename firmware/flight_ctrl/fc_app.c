/* fc_app.c - mission sequencing, modes and supervision (see fc_app.h). */
#include "fc_app.h"

#include <string.h>

#include "hal.h"
#include "hil_dbc.h"

#define M(a, b) fx_mul_sat_q16_16((a), (b))
#define ADD(a, b) fx_add_sat_q16_16((a), (b))
#define SUB(a, b) fx_sub_sat_q16_16((a), (b))
#define CLAMP(v, lo, hi) fx_clamp_q16_16((v), (lo), (hi))

/* raw signal -> Q16.16 SI: raw * 65536 / scale_div, rounded */
static fx_q16_16_t raw_to_q16(int64_t raw, int64_t scale_div)
{
    int64_t n = raw * 65536;
    return fx_sat_q16_16((n >= 0 ? n + scale_div / 2 : n - scale_div / 2) / scale_div);
}

static int64_t q16_to_raw(fx_q16_16_t v, int64_t scale_mul)
{
    int64_t n = (int64_t)v * scale_mul;
    return (n >= 0 ? n + 32768 : n - 32768) / 65536;
}

static void send(fc_app_t *self, uint32_t id, const uint8_t *data, uint8_t dlc)
{
    hal_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = id;
    f.dlc = dlc;
    memcpy(f.data, data, dlc);
    (void)self->hal->can_send(self->hal_ctx, &f);
}

/* detail: the byte offset of the problem for a rejection, else the firmware's
 * time in 10 ms units (mod 65536) so a host that wakes rarely can still time events. */
static void event(fc_app_t *self, uint8_t ev, uint8_t code, uint16_t seq, uint16_t detail)
{
    if (ev != FC_EV_REJECTED) detail = (uint16_t)((self->now_us / 10000u) & 0xFFFFu);
    struct hil_dbc_fc_event_t m = {
        .event = ev, .code = code, .mode = self->mode, .seq = seq,
        .queue_free = (uint8_t)(FC_QUEUE_LEN - self->q_count), .detail = detail,
    };
    uint8_t d[8];
    hil_dbc_fc_event_pack(d, &m, sizeof d);
    send(self, FC_ID_EVENT, d, 8);
}

static void set_mode(fc_app_t *self, uint8_t mode)
{
    if (mode == self->mode) return;
    self->mode = mode;
    self->mode_since_us = self->now_us;
    self->touch_since_us = self->now_us;
    event(self, FC_EV_MODE, 0, self->has_cur ? self->cur.seq : 0, 0);
}

int fc_app_init(fc_app_t *self, const hal_ops_t *hal, void *hal_ctx)
{
    if (!hal || !hal->can_send) return -HAL_EINVAL;
    memset(self, 0, sizeof *self);
    self->hal = hal;
    self->hal_ctx = hal_ctx;
    fc_params_default(&self->prm);
    isotp_rx_init(&self->isotp, self->isotp_buf, FC_ISOTP_MAX_LEN);
    fc_ctrl_init(&self->ctrl);
    self->next_seq = 1;
    self->mode = FC_MODE_IDLE;
    return 0;
}

static bool fresh(const fc_app_t *self, const fc_sensor_t *s)
{
    return s->seen && self->now_us - s->t_us <= self->prm.sensor_timeout_us;
}

uint8_t fc_app_flags(const fc_app_t *self)
{
    uint8_t f = 0;
    if (!fresh(self, &self->s_pos)) f |= FC_FLAG_POS_LOST;
    if (!fresh(self, &self->s_vel)) f |= FC_FLAG_VEL_LOST;
    if (!fresh(self, &self->s_att)) f |= FC_FLAG_ATT_LOST;
    if (!fresh(self, &self->s_rate)) f |= FC_FLAG_RATE_LOST;
    if (self->link_lost) f |= FC_FLAG_LINK_LOST;
    return f;
}

static bool sensor_emergency(const fc_app_t *self)
{
    return self->mode == FC_MODE_SENSOR_HOVER || self->mode == FC_MODE_SENSOR_LAND;
}

/* A complete ISO-TP message: parse it whole; queue all or reject all. */
static void on_text(fc_app_t *self, const uint8_t *text, uint16_t len)
{
    fc_cmd_t cmds[FC_QUEUE_LEN];
    fc_fcl_error_t err;
    int n = fc_fcl_parse((const char *)text, len, &self->prm.env, cmds, FC_QUEUE_LEN, &err);
    /* err.offset (the event's detail) stays where the parser left it */
    if (n > 0 && sensor_emergency(self)) err.code = FC_FCL_BUSY;
    else if (n > 0 && n > FC_QUEUE_LEN - self->q_count) err.code = FC_FCL_QUEUE_FULL;
    if (err.code != FC_FCL_OK) {
        self->rejected++;
        self->last_reject_code = err.code;
        event(self, FC_EV_REJECTED, err.code, self->next_seq, (uint16_t)err.offset);
        return;
    }
    for (int i = 0; i < n; i++) {
        cmds[i].seq = self->next_seq++;
        self->queue[(self->q_head + self->q_count) % FC_QUEUE_LEN] = cmds[i];
        self->q_count++;
        self->accepted++;
        event(self, FC_EV_ACCEPTED, 0, cmds[i].seq, 0);
    }
}

static void transport_error(fc_app_t *self, int rc)
{
    uint8_t code = FC_FCL_ISOTP_MALFORMED;
    if (rc == -HAL_EBADMSG) code = FC_FCL_ISOTP_SEQ;
    else if (rc == -HAL_ETIMEDOUT) code = FC_FCL_ISOTP_TIMEOUT;
    else if (rc == -HAL_EMSGSIZE) code = FC_FCL_ISOTP_OVERFLOW;
    else if (rc == -HAL_EBUSY) code = FC_FCL_ISOTP_SEQ;
    self->rejected++;
    self->last_reject_code = code;
    event(self, FC_EV_REJECTED, code, self->next_seq, 0);
}

void fc_app_rx(fc_app_t *self, const hal_can_frame_t *fr, uint64_t now_us)
{
    self->now_us = now_us;
    const uint32_t id = fr->id;
    if (id & HAL_CAN_EFF_FLAG) {
        uint32_t eid = id & HAL_CAN_EFF_MASK;
        if (eid == HIL_DBC_HELI_POS_FRAME_ID) {
            struct hil_dbc_heli_pos_t m;
            if (hil_dbc_heli_pos_unpack(&m, fr->data, fr->dlc) || !m.valid) return;
            self->est.pos_m[0] = raw_to_q16(m.x, 100);
            self->est.pos_m[1] = raw_to_q16(m.y, 100);
            self->est.pos_m[2] = raw_to_q16(m.z, 100);
            self->s_pos.seen = true; self->s_pos.t_us = now_us;
        } else if (eid == HIL_DBC_HELI_VEL_FRAME_ID) {
            struct hil_dbc_heli_vel_t m;
            if (hil_dbc_heli_vel_unpack(&m, fr->data, fr->dlc) || !m.valid) return;
            self->est.vel_mps[0] = raw_to_q16(m.vx, 1000);
            self->est.vel_mps[1] = raw_to_q16(m.vy, 1000);
            self->est.vel_mps[2] = raw_to_q16(m.vz, 1000);
            self->s_vel.seen = true; self->s_vel.t_us = now_us;
        } else if (eid == HIL_DBC_HELI_ATT_FRAME_ID) {
            struct hil_dbc_heli_att_t m;
            if (hil_dbc_heli_att_unpack(&m, fr->data, fr->dlc) || !m.valid) return;
            self->est.att_rad[0] = raw_to_q16(m.roll, 10000);
            self->est.att_rad[1] = raw_to_q16(m.pitch, 10000);
            self->est.att_rad[2] = raw_to_q16(m.yaw, 10000);
            self->s_att.seen = true; self->s_att.t_us = now_us;
        } else if (eid == HIL_DBC_HELI_RATE_FRAME_ID) {
            struct hil_dbc_heli_rate_t m;
            if (hil_dbc_heli_rate_unpack(&m, fr->data, fr->dlc)) return;
            self->gear_contact = m.gear_contact != 0;
            if (!m.valid) return;
            self->est.rate_rps[0] = raw_to_q16(m.p, 1000);
            self->est.rate_rps[1] = raw_to_q16(m.q, 1000);
            self->est.rate_rps[2] = raw_to_q16(m.r, 1000);
            self->s_rate.seen = true; self->s_rate.t_us = now_us;
        } else if (eid == HIL_DBC_HELI_AGL_FRAME_ID) {
            struct hil_dbc_heli_agl_t m;
            if (hil_dbc_heli_agl_unpack(&m, fr->data, fr->dlc) || !m.valid) return;
            self->agl_m = raw_to_q16(m.agl, 100);
            self->s_agl.seen = true; self->s_agl.t_us = now_us;
        }
        return;
    }
    if (id & (HAL_CAN_RTR_FLAG | HAL_CAN_ERR_FLAG)) return;
    if (id == FC_ID_ISOTP_REQ) {
        uint8_t fc[8], fc_len = 0;
        int rc = isotp_rx_frame(&self->isotp, fr->data, fr->dlc, now_us, fc, &fc_len);
        if (fc_len) send(self, FC_ID_ISOTP_RSP, fc, fc_len);
        if (rc == -HAL_EBUSY) {
            transport_error(self, rc); /* the aborted message */
            /* the new SF was taken whole: deliver it */
            if ((fr->data[0] >> 4) == 0) on_text(self, self->isotp.buf, self->isotp.got);
            return;
        }
        if (rc < 0) transport_error(self, rc);
        else if (rc == 1) on_text(self, self->isotp.buf, self->isotp.got);
    } else if (id == FC_ID_HOST_HEARTBEAT) {
        self->link_seen = true;
        self->link_t_us = now_us;
        self->link_lost = false;
    }
}

/* ---- guidance ---------------------------------------------------------- */

static void hold_here(fc_app_t *self)
{
    memcpy(self->hold_m, self->est.pos_m, sizeof self->hold_m);
}

static void hold_guidance(const fc_app_t *self, fx_q16_16_t v[3], fx_q16_16_t vmax)
{
    for (int i = 0; i < 3; i++)
        v[i] = CLAMP(M(self->prm.k_pos_ps, SUB(self->hold_m[i], self->est.pos_m[i])), -vmax, vmax);
}

static fx_q16_16_t dist_to_cur(const fc_app_t *self)
{
    return fx_norm3_q16_16(SUB(self->cur.x_m, self->est.pos_m[0]), SUB(self->cur.y_m, self->est.pos_m[1]),
                           SUB(self->cur.z_m, self->est.pos_m[2]));
}

static void fly_guidance(fc_app_t *self, fx_q16_16_t v[3])
{
    const fc_params_t *p = &self->prm;
    fx_q16_16_t tgt[3] = { self->cur.x_m, self->cur.y_m, self->cur.z_m };
    fx_q16_16_t d[3], u[3], e[3];
    for (int i = 0; i < 3; i++) {
        d[i] = SUB(tgt[i], self->est.pos_m[i]);
        u[i] = SUB(tgt[i], self->leg_from_m[i]);
        e[i] = SUB(self->est.pos_m[i], self->leg_from_m[i]);
    }
    fx_q16_16_t dist = fx_norm3_q16_16(d[0], d[1], d[2]);
    fx_q16_16_t leg = fx_norm3_q16_16(u[0], u[1], u[2]);
    /* speed: requested, reduced so that braking at a_brake stops at the point */
    fx_q16_16_t vb = fx_sqrt_q16_16(M(M(FX_Q16(2.0), p->a_brake_mps2), CLAMP(dist, 0, FX_Q16(10000.0))));
    fx_q16_16_t vmag = self->cur.v_mps < vb ? self->cur.v_mps : vb;
    fx_q16_16_t along = 0;
    if (leg > FX_Q16(0.5)) {
        for (int i = 0; i < 3; i++) u[i] = fx_div_sat_q16_16(u[i], leg);
        along = ADD(ADD(M(e[0], u[0]), M(e[1], u[1])), M(e[2], u[2]));
    }
    for (int i = 0; i < 3; i++) {
        fx_q16_16_t dir = dist > FX_Q16(0.01) ? fx_div_sat_q16_16(d[i], dist) : 0;
        v[i] = M(vmag, dir);
        if (leg > FX_Q16(0.5)) {
            fx_q16_16_t perp = SUB(e[i], M(along, u[i]));
            v[i] = SUB(v[i], M(p->k_cross_ps, perp));
        }
    }
    /* vertical limits scale the whole vector so the path stays straight */
    fx_q16_16_t lim = v[2] > 0 ? p->climb_max_mps : p->descent_max_mps;
    fx_q16_16_t az = fx_abs_sat_q16_16(v[2]);
    if (az > lim) {
        fx_q16_16_t k = fx_div_sat_q16_16(lim, az);
        for (int i = 0; i < 3; i++) v[i] = M(v[i], k);
    }
    fx_q16_16_t vh = fx_norm3_q16_16(v[0], v[1], 0);
    if (vh > p->env.v_max_mps) {
        fx_q16_16_t k = fx_div_sat_q16_16(p->env.v_max_mps, vh);
        v[0] = M(v[0], k);
        v[1] = M(v[1], k);
    }
}

/* ---- sequencing -------------------------------------------------------- */

static void start_cmd(fc_app_t *self, const fc_cmd_t *c)
{
    self->cur = *c;
    self->has_cur = true;
    memcpy(self->leg_from_m, self->est.pos_m, sizeof self->leg_from_m);
    if (c->kind == FC_CMD_LAND) {
        hold_here(self);
        if (self->have_target) { self->hold_m[0] = self->last_target_m[0]; self->hold_m[1] = self->last_target_m[1]; }
        set_mode(self, self->mode == FC_MODE_LANDED || self->mode == FC_MODE_IDLE ? FC_MODE_LANDED
                                                                                 : FC_MODE_LAND);
        return;
    }
    self->have_target = true;
    self->last_target_m[0] = c->x_m;
    self->last_target_m[1] = c->y_m;
    fx_q16_16_t dx = SUB(c->x_m, self->est.pos_m[0]), dy = SUB(c->y_m, self->est.pos_m[1]);
    if (fx_norm3_q16_16(dx, dy, 0) >= self->prm.yaw_leg_min_m) self->yaw_target_rad = fx_atan2_q16_16(dy, dx);
    if (self->mode == FC_MODE_IDLE || self->mode == FC_MODE_LANDED) {
        hold_here(self);
        set_mode(self, FC_MODE_TAKEOFF);
    } else {
        set_mode(self, FC_MODE_FLY);
    }
}

static bool pop_cmd(fc_app_t *self, fc_cmd_t *c)
{
    if (self->q_count == 0) return false;
    *c = self->queue[self->q_head];
    self->q_head = (uint8_t)((self->q_head + 1) % FC_QUEUE_LEN);
    self->q_count--;
    return true;
}

/* The current command is finished: the next one, or hover and ask for it. */
static void cmd_done(fc_app_t *self)
{
    event(self, FC_EV_DONE, 0, self->cur.seq, 0);
    uint16_t done_seq = self->cur.seq;
    self->has_cur = false;
    if (self->link_lost) self->q_count = 0; /* link lost: finish this one, then hover and land */
    if (self->mode == FC_MODE_LANDED) { event(self, FC_EV_LANDED, 0, done_seq, 0); }
    fc_cmd_t c;
    if (!self->link_lost && self->mode != FC_MODE_LANDED && pop_cmd(self, &c)) {
        start_cmd(self, &c);
    } else if (self->mode != FC_MODE_LANDED) {
        self->hold_m[0] = self->cur.x_m; self->hold_m[1] = self->cur.y_m; self->hold_m[2] = self->cur.z_m;
        set_mode(self, self->link_lost ? FC_MODE_LINK_HOVER : FC_MODE_HOVER);
    }
    if (self->q_count == 0 && !self->link_lost) {
        event(self, FC_EV_REQUEST_NEXT, 0, done_seq, 0);
        self->last_req_us = self->now_us;
    }
}

static bool airborne_mode(uint8_t m)
{
    return m == FC_MODE_FLY || m == FC_MODE_HOVER || m == FC_MODE_LAND || m == FC_MODE_TAKEOFF ||
           m == FC_MODE_LINK_HOVER;
}

/* Touchdown: the gear switch closed for touchdown_us. */
static bool touched_down(fc_app_t *self)
{
    if (!self->gear_contact) { self->touching = false; return false; }
    if (!self->touching) { self->touching = true; self->touch_since_us = self->now_us; }
    return self->now_us - self->touch_since_us >= self->prm.touchdown_us;
}

static void send_act(fc_app_t *self)
{
    struct hil_dbc_heli_act_t m;
    int64_t fm = q16_to_raw(self->act.f_main_n, 10);
    m.main_force = (uint16_t)(fm < 0 ? 0 : (fm > 65535 ? 65535 : fm));
    m.tail_force = (int16_t)CLAMP((fx_q16_16_t)q16_to_raw(self->act.f_tail_n, 100), -32768, 32767);
    m.tilt_x = (int16_t)CLAMP((fx_q16_16_t)q16_to_raw(self->act.tilt_x_rad, 10000), -32768, 32767);
    m.tilt_y = (int16_t)CLAMP((fx_q16_16_t)q16_to_raw(self->act.tilt_y_rad, 10000), -32768, 32767);
    uint8_t d[8];
    hil_dbc_heli_act_pack(d, &m, sizeof d);
    send(self, HAL_CAN_EFF_FLAG | HIL_DBC_HELI_ACT_FRAME_ID, d, 8);
}

void fc_app_step(fc_app_t *self, uint64_t now_us)
{
    const fc_params_t *p = &self->prm;
    self->now_us = now_us;
    self->steps++;

    int rc = isotp_rx_poll(&self->isotp, now_us);
    if (rc < 0) transport_error(self, rc);

    if (self->link_seen && !self->link_lost && now_us - self->link_t_us > p->link_timeout_us)
        self->link_lost = true;

    uint8_t flags = fc_app_flags(self);
    bool sens_ok = (flags & 0x0Fu) == 0;

    /* events that switch modes */
    if (!sens_ok && airborne_mode(self->mode)) {
        /* sensor loss: abandon the mission, hover, then land */
        self->has_cur = false;
        self->q_count = 0;
        set_mode(self, FC_MODE_SENSOR_HOVER);
    }
    switch (self->mode) {
    case FC_MODE_IDLE: {
        fc_cmd_t c;
        if (sens_ok && pop_cmd(self, &c)) start_cmd(self, &c);
        break;
    }
    case FC_MODE_TAKEOFF:
        if (fresh(self, &self->s_agl) ? self->agl_m >= p->takeoff_agl_m
                                      : SUB(self->est.pos_m[2], self->hold_m[2]) >= p->takeoff_agl_m) {
            memcpy(self->leg_from_m, self->est.pos_m, sizeof self->leg_from_m);
            set_mode(self, FC_MODE_FLY);
        }
        break;
    case FC_MODE_FLY:
        if (dist_to_cur(self) < self->cur.p_m) cmd_done(self);
        break;
    case FC_MODE_HOVER: {
        fc_cmd_t c;
        if (self->link_lost) set_mode(self, FC_MODE_LINK_HOVER);
        else if (pop_cmd(self, &c)) start_cmd(self, &c);
        else if (now_us - self->last_req_us >= 1000000u) {
            event(self, FC_EV_REQUEST_NEXT, 0, (uint16_t)(self->next_seq - 1), 0);
            self->last_req_us = now_us;
        }
        break;
    }
    case FC_MODE_LINK_HOVER:
        if (!self->link_lost) set_mode(self, FC_MODE_HOVER);
        else if (now_us - self->mode_since_us >= p->link_hover_us) { hold_here(self); set_mode(self, FC_MODE_LAND); }
        break;
    case FC_MODE_LAND:
    case FC_MODE_SENSOR_LAND:
        if (touched_down(self)) {
            bool was_cmd = self->mode == FC_MODE_LAND && self->has_cur && self->cur.kind == FC_CMD_LAND;
            set_mode(self, FC_MODE_LANDED);
            if (was_cmd) cmd_done(self);
            else { self->has_cur = false; event(self, FC_EV_LANDED, 0, 0, 0); }
        }
        break;
    case FC_MODE_SENSOR_HOVER:
        if (now_us - self->mode_since_us >= p->sensor_hover_us) set_mode(self, FC_MODE_SENSOR_LAND);
        break;
    case FC_MODE_LANDED: {
        fc_cmd_t c;
        if (now_us - self->mode_since_us >= p->spool_down_us && sens_ok && !self->link_lost && pop_cmd(self, &c))
            start_cmd(self, &c);
        break;
    }
    default:
        break;
    }

    /* heading set-point slews toward the leg heading */
    fx_q16_16_t ystep = M(p->yaw_rate_max_rps, fx_div_sat_q16_16((fx_q16_16_t)p->step_us, 1000000));
    fx_q16_16_t ye = fx_wrap_pi_q16_16(SUB(self->yaw_target_rad, self->yaw_des_rad));
    self->yaw_des_rad = fx_wrap_pi_q16_16(ADD(self->yaw_des_rad, CLAMP(ye, -ystep, ystep)));

    /* set-points for the control law per mode */
    fc_ctrl_cmd_t cmd;
    memset(&cmd, 0, sizeof cmd);
    cmd.yaw_des_rad = self->yaw_des_rad;
    const uint32_t full = FC_CTRL_VEL_XY | FC_CTRL_VEL_Z | FC_CTRL_ATT | FC_CTRL_YAW;
    const fx_q16_16_t weight = M(p->mass_kg, p->g_mps2);
    switch (self->mode) {
    case FC_MODE_IDLE:
        cmd.flags = FC_CTRL_IDLE;
        self->yaw_des_rad = self->yaw_target_rad = self->est.att_rad[2];
        break;
    case FC_MODE_LANDED:
        /* spool down: thrust ramps to 0 through the slew limit, no feedback */
        cmd.flags = FC_CTRL_IDLE;
        self->yaw_des_rad = self->yaw_target_rad = self->est.att_rad[2];
        break;
    case FC_MODE_TAKEOFF:
        cmd.flags = full | (self->gear_contact ? FC_CTRL_HOLD_INT : 0u);
        hold_guidance(self, cmd.v_des_mps, FX_Q16(1.0));
        cmd.v_des_mps[2] = FX_Q16(1.5);
        break;
    case FC_MODE_FLY:
        cmd.flags = full;
        fly_guidance(self, cmd.v_des_mps);
        break;
    case FC_MODE_HOVER:
    case FC_MODE_LINK_HOVER:
        cmd.flags = full;
        hold_guidance(self, cmd.v_des_mps, FX_Q16(2.0));
        break;
    case FC_MODE_LAND: {
        cmd.flags = full | (self->gear_contact ? FC_CTRL_HOLD_INT : 0u);
        hold_guidance(self, cmd.v_des_mps, FX_Q16(1.0));
        bool low = fresh(self, &self->s_agl) ? self->agl_m < p->land_slow_agl_m : true;
        cmd.v_des_mps[2] = low ? -p->land_slow_mps : -p->land_fast_mps;
        break;
    }
    case FC_MODE_SENSOR_HOVER:
    case FC_MODE_SENSOR_LAND: {
        /* use what is still fresh: attitude and rates level the vehicle,
         * velocity holds it still; without them thrust is open loop */
        bool att = !(flags & (FC_FLAG_ATT_LOST | FC_FLAG_RATE_LOST));
        bool vel = !(flags & FC_FLAG_VEL_LOST);
        cmd.flags = (att ? FC_CTRL_ATT | FC_CTRL_YAW : 0u) | (vel && att ? FC_CTRL_VEL_XY | FC_CTRL_VEL_Z : 0u);
        if (self->mode == FC_MODE_SENSOR_LAND) {
            cmd.v_des_mps[2] = -p->land_slow_mps * 2;
            cmd.f_open_n = M(weight, p->f_open_descent);
        } else {
            cmd.f_open_n = weight;
        }
        if (self->mode == FC_MODE_SENSOR_LAND && self->gear_contact) {
            /* on the ground: unload the rotor so the gear does not bounce it back up */
            cmd.flags |= FC_CTRL_HOLD_INT;
            cmd.flags &= ~(uint32_t)FC_CTRL_VEL_Z;
            cmd.f_open_n = M(weight, FX_Q16(0.7));
        }
        break;
    }
    default:
        cmd.flags = FC_CTRL_IDLE;
        break;
    }
    fc_ctrl_step(&self->ctrl, p, &self->est, &cmd, &self->act);
    send_act(self);

    if (self->steps % 10 == 0) {
        struct hil_dbc_fc_status_t m;
        int64_t dd = self->has_cur ? q16_to_raw(dist_to_cur(self), 10) : 0;
        m.mode = self->mode;
        m.cmd_seq = self->has_cur ? self->cur.seq : 0;
        m.dist_to_target = (uint16_t)(dd > 65535 ? 65535 : dd);
        m.flags = flags;
        m.rejected = self->rejected;
        uint8_t d[8];
        hil_dbc_fc_status_pack(d, &m, sizeof d);
        send(self, FC_ID_STATUS, d, 8);
    }
    if (self->steps % 100 == 1) {
        uint8_t d[1] = { 5 }; /* operational */
        send(self, FC_ID_HEARTBEAT, d, 1);
    }
}
