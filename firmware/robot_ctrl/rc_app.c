/* rc_app.c - missions, the Table 1 step machine, joint driving (see rc_app.h). */
#include "rc_app.h"

#include <string.h>

#include "hil_dbc.h"
#include "jc.h"
#include "jc_params.h"
#include "jc_tmcl.h"
#include "rc_math.h"

#define CODE(name) ((uint8_t)HIL_DBC_RC_EVENT_CODE_##name##_CHOICE)
#define EV(name) ((uint8_t)HIL_DBC_RC_EVENT_EVENT_##name##_CHOICE)
#define ARM_AXES 0x3Fu
#define PLATF_AXES 0xC0u
#define AX_X 6
#define AX_Y 7
#define SEG_JOINT 1
#define SEG_LINE 2
#define LINE_CHECKS 8   /* points of a straight descent/lift solved before anything moves */
#define LINE_MAX_STEP_RAD 0.2f /* a joint step between two of them: more means a singularity on the way */
/* Status bits after which the joint does not follow its set-point (no sensor,
 * emergency stop, the I2T current cut). Supply and temperature flags only warn
 * (joint_ctrl drives on), the command timeout the cyclic frames keep clear. */
#define FATAL_FLAGS (JC_F_HALL_ERR | JC_F_ENCODER_ERR | JC_F_SINE_INIT_ERR | JC_F_EMERGENCY | JC_F_I2T)

/* Table 1 steps */
enum { ST_ORIGIN = 0, ST_PLATF_SRC = 1, ST_MANIP_SRC = 2, ST_GRAB_ON = 3, ST_PLATF_DST = 4, ST_MANIP_DST = 5,
       ST_GRAB_OFF = 6, ST_PLATF_ORIGIN = 7 };
/* what ends a step */
enum { END_NOW = 0, END_PLATF = 1, END_MANIP = 2, END_GRAB = 3, END_PLATF_MANIP = 4 };

/* ---- output ------------------------------------------------------------ */

static void send(rc_app_t *self, uint32_t id, const uint8_t *data, uint8_t dlc)
{
    hal_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = id;
    f.dlc = dlc;
    memcpy(f.data, data, dlc);
    (void)self->hal->can_send(self->hal_ctx, &f);
}

static uint16_t time_10ms(const rc_app_t *self) { return (uint16_t)((self->now_us / 10000u) & 0xFFFFu); }

/* detail: the byte offset (rejected), joint or offset (error), else the time in 10 ms units */
static void event(rc_app_t *self, uint8_t ev, uint8_t code, uint16_t detail)
{
    if (ev != EV(REJECTED) && ev != EV(ERROR) && ev != EV(ACCEPTED)) detail = time_10ms(self);
    struct hil_dbc_rc_event_t m = {.event = ev, .code = code, .step = self->step, .move = self->cur,
                                   .seq = self->mission_seq, .detail = detail};
    uint8_t d[8];
    (void)hil_dbc_rc_event_pack(d, &m, sizeof d);
    send(self, HIL_DBC_RC_EVENT_FRAME_ID, d, 8);
}

static void error(rc_app_t *self, uint8_t code, uint16_t detail)
{
    self->state = RC_ST_ERROR;
    self->step_active = false;
    self->n_seg = 0;
    self->last_error = code;
    self->last_error_detail = (uint8_t)detail;
    /* stop: from the set-points' present rate down to rest at each axis's a_max
     * (brake()), then hold there; nothing jumps, nothing is left coasting */
    self->braking = true;
    memcpy(self->q_goal, self->q_sp, sizeof self->q_goal);
    event(self, EV(ERROR), code, detail);
}

/* One period of the error stop: every axis's set-point rate reduced by a_max dt. */
static void brake(rc_app_t *self)
{
    float dt = (float)self->cfg.period_us * 1e-6f;
    bool moving = false;
    for (int i = 0; i < RC_N_AXES; i++) {
        const rc_axis_t *a = &self->cfg.axis[i];
        float v = self->v_sp[i], dv = a->a_max * dt;
        v = v > dv ? v - dv : v < -dv ? v + dv : 0.0f;
        float q = self->q_sp[i] + v * dt;
        if (q > a->q_max) { q = a->q_max; v = 0.0f; }
        if (q < a->q_min) { q = a->q_min; v = 0.0f; }
        self->q_sp[i] = q;
        moving = moving || v != 0.0f;
    }
    if (!moving) self->braking = false;
    memcpy(self->q_goal, self->q_sp, sizeof self->q_goal);
}

static int32_t to_ticks(const rc_axis_t *a, float q)
{
    float t = q * a->ticks_per_unit;
    if (t > (float)JC_POS_RANGE_TICKS) t = (float)JC_POS_RANGE_TICKS;
    if (t < -(float)JC_POS_RANGE_TICKS) t = -(float)JC_POS_RANGE_TICKS;
    return (int32_t)(t < 0.0f ? t - 0.5f : t + 0.5f);
}

static float pos_of(const rc_app_t *self, int i) { return (float)self->fb[i].pos_ticks / self->cfg.axis[i].ticks_per_unit; }

static float vel_of(const rc_app_t *self, int i)
{
    const rc_axis_t *a = &self->cfg.axis[i];
    return (float)self->fb[i].vel_rpm * a->ticks_per_rev / (60.0f * a->ticks_per_unit);
}

static void send_cyclic(rc_app_t *self)
{
    for (int i = 0; i < RC_N_AXES; i++) {
        struct hil_dbc_pd_in_j1_t m = {.setpoint = to_ticks(&self->cfg.axis[i], self->q_sp[i]),
                                       .mode = JC_PD_POSITION};
        uint8_t d[8];
        int n = hil_dbc_pd_in_j1_pack(d, &m, sizeof d);
        send(self, JC_ID_PD_IN + (uint32_t)(i + 1), d, (uint8_t)n);
    }
    struct hil_dbc_robot_grip_cmd_t g = {.magnet_on = self->magnet_on ? 1u : 0u};
    uint8_t d[8];
    int n = hil_dbc_robot_grip_cmd_pack(d, &g, sizeof d);
    send(self, HAL_CAN_EFF_FLAG | HIL_DBC_ROBOT_GRIP_CMD_FRAME_ID, d, (uint8_t)n);
}

/* ---- configuration ----------------------------------------------------- */

void rc_config_defaults(rc_config_t *c)
{
    memset(c, 0, sizeof *c);
    c->arm.wrist_min_rad = 5.0f / RC_DEG_PER_RAD_F;
    c->arm.elbow_min_rad = 5.0f / RC_DEG_PER_RAD_F;
    c->arm.shoulder_min_m = 0.05f;
    c->approach_dz_m = 0.20f; /* the load 5 cm above the 0.15 m walls on the way in and out */
    c->cart_v_mps = 0.15f;
    c->cart_a_mps2 = 0.5f;
    c->platf_eps_m = 0.001f;
    c->platf_eps_mps = 0.002f;
    c->manip_eps_rad = 0.002f;
    c->manip_eps_rad_s = 0.01f;
    c->grab_eps_um = 1000.0f;
    c->grab_eps_um_s = 5000.0f;
    c->hold_periods = 10;
    c->drop_gap_um = 20000.0f;
    c->step_timeout_ms = 30000u;
    c->feedback_timeout_ms = 200u;
    c->tmcl_timeout_ms = 200u;
    c->v_margin = 1.5f;
    c->period_us = 10000u;
    for (int i = 0; i < RC_N_AXES; i++) {
        /* the PUMA's base joints about 1 rad/s loaded, its wrist twice that; the
         * platform 0.6 m/s at 1 m/s^2 (its 5 A, 105 N on 83 kg allow 1.3) */
        c->axis[i].v_max = i < 3 ? 1.0f : i < RC_N_ARM ? 2.0f : 0.6f;
        c->axis[i].a_max = i < 3 ? 2.0f : i < RC_N_ARM ? 4.0f : 1.0f;
        c->axis[i].ticks_per_rev = 4000.0f;
    }
}

int rc_config_check(const rc_config_t *c)
{
    if (rc_arm_check(&c->arm) != 0) return -HAL_EINVAL;
    if (c->n_containers < 1 || c->n_containers > RC_N_CONTAINERS || c->period_us == 0 || c->hold_periods == 0)
        return -HAL_EINVAL;
    for (int i = 0; i < RC_N_AXES; i++) {
        const rc_axis_t *a = &c->axis[i];
        if (!rc_isfinitef(a->ticks_per_unit) || rc_absf(a->ticks_per_unit) < 1.0f || !(a->ticks_per_rev > 0.0f) ||
            !(a->v_max > 0.0f) || !(a->a_max > 0.0f) || !(a->q_min < a->q_max))
            return -HAL_EINVAL;
        if (i < RC_N_ARM && (a->q_min > c->arm.q_home_rad[i] || a->q_max < c->arm.q_home_rad[i])) return -HAL_EINVAL;
    }
    if (!(c->platf_x_min_m <= 0.0f && c->platf_x_max_m >= 0.0f && c->platf_y_min_m <= 0.0f &&
          c->platf_y_max_m >= 0.0f))
        return -HAL_EINVAL; /* the origin (Table 1 step 0) must be inside the travel */
    for (int k = 0; k < c->n_containers; k++)
        if (c->cont[k].slot_count < 1 || c->cont[k].slot_count > RC_MAX_SLOTS || c->cont[k].tag > RC_TAG_HELI)
            return -HAL_EINVAL;
    if (c->start_container > c->n_containers ||
        (c->start_container && (c->start_slot < 1 || c->start_slot > c->cont[c->start_container - 1].slot_count)))
        return -HAL_EINVAL;
    if (!(c->cart_v_mps > 0.0f) || !(c->cart_a_mps2 > 0.0f) || !(c->load_size_m > 0.0f)) return -HAL_EINVAL;
    return 0;
}

int rc_app_init(rc_app_t *self, const hal_ops_t *hal, void *hal_ctx, const rc_config_t *cfg)
{
    if (!hal || !hal->can_send || !cfg || rc_config_check(cfg) != 0) return -HAL_EINVAL;
    memset(self, 0, sizeof *self);
    self->hal = hal;
    self->hal_ctx = hal_ctx;
    self->cfg = *cfg;
    isotp_rx_init(&self->isotp, self->isotp_buf, (uint16_t)ISOTP_MAX_LEN);
    if (cfg->start_container)
        self->occupied[cfg->start_container - 1] = (uint8_t)(1u << (cfg->start_slot - 1u));
    memcpy(self->q_sp, cfg->arm.q_home_rad, sizeof cfg->arm.q_home_rad); /* hold home from the first period */
    memcpy(self->q_goal, self->q_sp, sizeof self->q_goal);
    memcpy(self->q_sp_last, self->q_sp, sizeof self->q_sp_last);
    self->state = RC_ST_IDLE;
    return 0;
}

/* ---- joint configuration over TMCL (as the youBot host does it) -------- */

static void tmcl_send(rc_app_t *self, int i, uint8_t cmd, uint8_t type, int32_t value)
{
    struct hil_dbc_tmcl_req_j1_t m = {.command = cmd, .type = type, .motor = 0, .value = value};
    uint8_t d[8];
    int n = hil_dbc_tmcl_req_j1_pack(d, &m, sizeof d);
    send(self, (uint32_t)(i + 1), d, (uint8_t)n); /* request id = module id */
    self->tmcl_wait[i] = true;
    self->tmcl_cmd[i] = cmd;
    self->tmcl_sent_us[i] = self->now_us;
}

/* The k-th configuration request of axis i: timeout flag clear, the
 * controller's own interpolation (ramp off), the position loop's speed clip,
 * the soft-limit window (off, min, max, on), then a read of the flags. */
static void tmcl_init_request(rc_app_t *self, int i, uint8_t k)
{
    const rc_axis_t *a = &self->cfg.axis[i];
    int32_t lo = to_ticks(a, a->q_min), hi = to_ticks(a, a->q_max);
    if (lo > hi) { int32_t t = lo; lo = hi; hi = t; }
    float rpm = a->v_max * self->cfg.v_margin * rc_absf(a->ticks_per_unit) * 60.0f / a->ticks_per_rev;
    int32_t vmax = rpm > (float)JC_VEL_RANGE_RPM ? JC_VEL_RANGE_RPM : (int32_t)rpm + 1;
    switch (k) {
    case 0: tmcl_send(self, i, JC_TMCL_SAP, JC_AP_CLEAR_TIMEOUT, 1); break;
    case 1: tmcl_send(self, i, JC_TMCL_SAP, JC_AP_RAMP_EN, 0); break;
    case 2: tmcl_send(self, i, JC_TMCL_SAP, JC_AP_MAX_POS_VEL, vmax); break;
    case 3: tmcl_send(self, i, JC_TMCL_SAP, JC_AP_SOFT_LIMIT_EN, 0); break;
    case 4: tmcl_send(self, i, JC_TMCL_SAP, JC_AP_SOFT_LIMIT_MIN, lo); break;
    case 5: tmcl_send(self, i, JC_TMCL_SAP, JC_AP_SOFT_LIMIT_MAX, hi); break;
    case 6: tmcl_send(self, i, JC_TMCL_SAP, JC_AP_SOFT_LIMIT_EN, 1); break;
    default: tmcl_send(self, i, JC_TMCL_GAP, JC_AP_STATUS_FLAGS, 0); break;
    }
}

static void tmcl_configure(rc_app_t *self)
{
    if (self->configured || self->state == RC_ST_ERROR) return;
    bool all = true;
    for (int i = 0; i < RC_N_AXES; i++) {
        if (self->tmcl_wait[i]) {
            if (self->now_us - self->tmcl_sent_us[i] > (uint64_t)self->cfg.tmcl_timeout_ms * 1000u) {
                error(self, CODE(JOINT_FAULT), (uint16_t)(i + 1));
                return;
            }
            all = false;
            continue;
        }
        if (self->tmcl_next[i] < RC_TMCL_INIT_LEN) {
            tmcl_init_request(self, i, self->tmcl_next[i]);
            all = false;
        }
    }
    self->configured = all;
}

static void on_tmcl_reply(rc_app_t *self, int i, const hal_can_frame_t *fr)
{
    struct hil_dbc_tmcl_reply_j1_t m;
    if (!self->tmcl_wait[i] || hil_dbc_tmcl_reply_j1_unpack(&m, fr->data, fr->dlc) != 0 || m.command != self->tmcl_cmd[i])
        return;
    self->tmcl_wait[i] = false;
    if (m.status != JC_ST_OK) {
        error(self, CODE(JOINT_FAULT), (uint16_t)(i + 1));
        return;
    }
    self->tmcl_next[i]++;
}

/* ---- mission validation: everything solved before anything moves ------- */

static void approach(const rc_pose_t *grip, float dz, rc_pose_t *out)
{
    *out = *grip;
    out->p_m[2] += dz;
}

/* Slot k of container c as grip poses in the arm frame (platform parked at c). */
static void slot_poses(const rc_config_t *cfg, int c, unsigned k, rc_pose_t *grip, rc_pose_t *app)
{
    rc_pose_t w;
    rc_slot_grip_pose(&cfg->cont[c], k, cfg->load_size_m, &w);
    rc_world_to_arm(&w, cfg->cont[c].park_x_m, cfg->cont[c].park_y_m, cfg->base_z_m, grip);
    approach(grip, cfg->approach_dz_m, app);
}

static void lerp_pose(const rc_pose_t *a, const rc_pose_t *b, float s, rc_pose_t *out)
{
    *out = *a;
    for (int i = 0; i < 3; i++) out->p_m[i] = a->p_m[i] + s * (b->p_m[i] - a->p_m[i]);
}

/* The approach point and the straight line down to the grip pose: q_app, q_grip. */
static int solve_slot(const rc_config_t *cfg, int c, unsigned k, float q_app[RC_N_ARM], float q_grip[RC_N_ARM],
                      rc_ik_diag_t *d)
{
    rc_pose_t grip, app;
    slot_poses(cfg, c, k, &grip, &app);
    if (rc_ik(&cfg->arm, &app, cfg->arm.q_home_rad, q_app, d) != 0) return -HAL_ERANGE;
    float q[RC_N_ARM];
    memcpy(q, q_app, sizeof q);
    for (int n = 1; n <= LINE_CHECKS; n++) {
        rc_pose_t p;
        lerp_pose(&app, &grip, (float)n / (float)LINE_CHECKS, &p);
        float qn[RC_N_ARM];
        if (rc_ik_track(&cfg->arm, &p, q, LINE_MAX_STEP_RAD, qn, d) != 0) return -HAL_ERANGE;
        memcpy(q, qn, sizeof q);
    }
    memcpy(q_grip, q, sizeof q);
    return 0;
}

static bool platf_ok(const rc_config_t *c, float x, float y)
{
    return x >= c->platf_x_min_m && x <= c->platf_x_max_m && y >= c->platf_y_min_m && y <= c->platf_y_max_m;
}

/* 0, or the error code with *detail (joint for a limit, else the command's offset). */
static uint8_t validate(rc_app_t *self, uint8_t *bad_cmd, uint16_t *detail)
{
    const rc_config_t *cfg = &self->cfg;
    uint8_t occ[RC_N_CONTAINERS];
    memcpy(occ, self->occupied, sizeof occ);
    float platf[2] = {0.0f, 0.0f};   /* each command starts where the last one left the platform */
    float q_arm[RC_N_ARM];
    memcpy(q_arm, cfg->arm.q_home_rad, sizeof q_arm);
    for (uint8_t n = 0; n < self->n_cmds; n++) {
        const rc_cmd_t *c = &self->cmds[n];
        rc_plan_t *p = &self->plan[n];
        *bad_cmd = n;
        *detail = c->offset;
        rc_ik_diag_t d = {0, 0};
        if (c->kind == RC_CMD_MOVE) {
            int cs = c->src.container - 1, cd = c->dst.container - 1;
            unsigned ks = c->src.slot, kd = c->dst.slot;
            if (ks == 0) /* the container's occupied slot */
                for (unsigned k = 1; k <= cfg->cont[cs].slot_count && !ks; k++)
                    if (occ[cs] & (1u << (k - 1u))) ks = k;
            if (ks == 0 || !(occ[cs] & (1u << (ks - 1u)))) return CODE(EMPTY_SOURCE);
            occ[cs] = (uint8_t)(occ[cs] & ~(1u << (ks - 1u))); /* lifted: its slot is free for dst */
            if (kd == 0)
                for (unsigned k = 1; k <= cfg->cont[cd].slot_count && !kd; k++)
                    if (!(occ[cd] & (1u << (k - 1u))) && !(cd == cs && k == ks)) kd = k;
            if (kd == 0 || (occ[cd] & (1u << (kd - 1u)))) return CODE(FULL_TARGET);
            if (cd == cs && kd == ks) return CODE(SAME_SLOT);
            occ[cd] = (uint8_t)(occ[cd] | (1u << (kd - 1u)));
            p->src_slot = (uint8_t)ks;
            p->dst_slot = (uint8_t)kd;
            if (!platf_ok(cfg, cfg->cont[cs].park_x_m, cfg->cont[cs].park_y_m) ||
                !platf_ok(cfg, cfg->cont[cd].park_x_m, cfg->cont[cd].park_y_m))
                return CODE(PLATFORM_LIMIT);
            if (solve_slot(cfg, cs, ks, p->q_src_app, p->q_src, &d) != 0 ||
                solve_slot(cfg, cd, kd, p->q_dst_app, p->q_dst, &d) != 0) {
                if (d.code == CODE(JOINT_LIMIT)) *detail = d.joint;
                return d.code;
            }
            platf[0] = platf[1] = 0.0f;
            memcpy(q_arm, cfg->arm.q_home_rad, sizeof q_arm);
        } else if (c->kind == RC_CMD_MOVETO) {
            rc_pose_t w, a;
            rc_rot_zyx(c->pose[3], c->pose[4], c->pose[5], w.r);
            memcpy(w.p_m, c->pose, sizeof w.p_m);
            rc_world_to_arm(&w, platf[0], platf[1], cfg->base_z_m, &a);
            if (rc_ik(&cfg->arm, &a, q_arm, p->q_target, &d) != 0) {
                if (d.code == CODE(JOINT_LIMIT)) *detail = d.joint;
                return d.code;
            }
            memcpy(p->platf, platf, sizeof platf);
            memcpy(q_arm, p->q_target, sizeof q_arm);
        } else if (c->kind == RC_CMD_MOVEJ) {
            /* a joint-space target: no inverse geometry, only the travel of every axis */
            for (int i = 0; i < RC_N_ARM; i++)
                if (c->q[i] < cfg->arm.q_min_rad[i] || c->q[i] > cfg->arm.q_max_rad[i]) {
                    *detail = (uint16_t)(i + 1);
                    return CODE(JOINT_LIMIT);
                }
            if (!platf_ok(cfg, c->q[AX_X], c->q[AX_Y])) return CODE(PLATFORM_LIMIT);
            memcpy(p->q_target, c->q, sizeof p->q_target);
            platf[0] = p->platf[0] = c->q[AX_X];
            platf[1] = p->platf[1] = c->q[AX_Y];
            memcpy(q_arm, p->q_target, sizeof q_arm);
        } else {
            platf[0] = platf[1] = 0.0f;
            memcpy(q_arm, cfg->arm.q_home_rad, sizeof q_arm);
        }
    }
    return 0;
}

static void start_command(rc_app_t *self);

void rc_app_on_text(rc_app_t *self, const uint8_t *text, uint16_t len)
{
    self->mission_seq++;
    rc_rcl_world_t w = {.n_containers = self->cfg.n_containers};
    for (int k = 0; k < self->cfg.n_containers; k++) {
        w.slot_count[k] = self->cfg.cont[k].slot_count;
        w.tag[k] = self->cfg.cont[k].tag;
    }
    rc_rcl_error_t err;
    uint8_t save_cur = self->cur, save_step = self->step;
    self->cur = 0;
    self->step = 0;
    if (self->state == RC_ST_RUNNING || self->state == RC_ST_WAITING || self->braking) {
        self->cur = save_cur;
        self->step = save_step;
        event(self, EV(REJECTED), CODE(BUSY), 0);
        return;
    }
    if (!self->configured && self->state == RC_ST_ERROR) {
        /* a joint refused or missed its configuration: nothing can move */
        event(self, EV(ERROR), CODE(JOINT_FAULT), self->last_error_detail);
        return;
    }
    int n = rc_rcl_parse((const char *)text, len, &w, self->cmds, RC_MAX_CMDS, &err);
    if (n < 0) {
        event(self, EV(REJECTED), err.code, (uint16_t)(err.offset > 0xFFFFu ? 0xFFFFu : err.offset));
        return;
    }
    self->n_cmds = (uint8_t)n;
    uint8_t bad = 0;
    uint16_t detail = 0;
    uint8_t code = validate(self, &bad, &detail);
    if (code) {
        self->cur = bad;
        self->have_mission = false;
        error(self, code, detail);
        return;
    }
    self->have_mission = true;
    self->cur = (uint8_t)(n > 0 ? n : 0);
    event(self, EV(ACCEPTED), 0, len);
    self->cur = 0;
    self->state = RC_ST_RUNNING;
    start_command(self);
}

/* ---- motion ------------------------------------------------------------ */

static uint32_t profile_us(const rc_app_t *self, float dist, float v, float a)
{
    /* s(t) = (1 - cos(pi t / T)) / 2: peak speed pi d / 2T, peak acceleration pi^2 d / 2T^2 */
    float t1 = RC_PI_F * dist / (2.0f * v), t2 = RC_PI_F * rc_sqrtf(dist / (2.0f * a));
    float t = t1 > t2 ? t1 : t2;
    float periods = t * 1e6f / (float)self->cfg.period_us;
    uint32_t n = (uint32_t)periods + 1u;
    return n * self->cfg.period_us;
}

static void add_joint_seg(rc_app_t *self, uint16_t axes, const float goal[RC_N_AXES])
{
    rc_segment_t *s = &self->seg[self->n_seg++];
    memset(s, 0, sizeof *s);
    s->kind = SEG_JOINT;
    s->axes = axes;
    uint32_t dur = self->cfg.period_us;
    for (int i = 0; i < RC_N_AXES; i++) {
        s->q0[i] = self->q_goal[i];
        s->q1[i] = (axes & (1u << i)) ? goal[i] : self->q_goal[i];
        uint32_t d = profile_us(self, rc_absf(s->q1[i] - s->q0[i]), self->cfg.axis[i].v_max, self->cfg.axis[i].a_max);
        if ((axes & (1u << i)) && d > dur) dur = d;
    }
    s->dur_us = dur;
    memcpy(self->q_goal, s->q1, sizeof self->q_goal);
}

static void add_line_seg(rc_app_t *self, const rc_pose_t *from, const rc_pose_t *to, const float q_end[RC_N_ARM])
{
    rc_segment_t *s = &self->seg[self->n_seg++];
    memset(s, 0, sizeof *s);
    s->kind = SEG_LINE;
    s->axes = ARM_AXES;
    s->p0 = *from;
    s->p1 = *to;
    float dx = to->p_m[0] - from->p_m[0], dy = to->p_m[1] - from->p_m[1], dz = to->p_m[2] - from->p_m[2];
    s->dur_us = profile_us(self, rc_sqrtf(dx * dx + dy * dy + dz * dz), self->cfg.cart_v_mps, self->cfg.cart_a_mps2);
    memcpy(s->q0, self->q_goal, sizeof s->q0);
    memcpy(s->q1, self->q_goal, sizeof s->q1);
    memcpy(s->q1, q_end, sizeof(float) * RC_N_ARM);
    memcpy(self->q_goal, s->q1, sizeof self->q_goal);
}

/* one period of the current segment; false on an IK failure (error sent) */
static bool run_motion(rc_app_t *self)
{
    while (self->seg_i < self->n_seg) {
        const rc_segment_t *s = &self->seg[self->seg_i];
        uint64_t t = self->now_us - self->seg_since_us;
        if (t >= s->dur_us) {
            for (int i = 0; i < RC_N_AXES; i++)
                if (s->axes & (1u << i)) self->q_sp[i] = s->q1[i];
            self->seg_i++;
            self->seg_since_us += s->dur_us;
            continue;
        }
        float x = (float)t / (float)s->dur_us;
        float sv = 0.5f - 0.5f * rc_cosf(RC_PI_F * x);
        if (s->kind == SEG_JOINT) {
            for (int i = 0; i < RC_N_AXES; i++)
                if (s->axes & (1u << i)) self->q_sp[i] = s->q0[i] + sv * (s->q1[i] - s->q0[i]);
        } else {
            rc_pose_t p;
            lerp_pose(&s->p0, &s->p1, sv, &p);
            float q[RC_N_ARM];
            rc_ik_diag_t d;
            if (rc_ik_track(&self->cfg.arm, &p, self->q_sp, LINE_MAX_STEP_RAD, q, &d) != 0) {
                error(self, d.code, d.code == CODE(JOINT_LIMIT) ? d.joint : self->cmds[self->cur].offset);
                return false;
            }
            memcpy(self->q_sp, q, sizeof q);
        }
        return true;
    }
    return true;
}

static uint8_t step_end(const rc_app_t *self)
{
    uint8_t kind = self->cmds[self->cur].kind;
    if (kind == RC_CMD_MOVETO) return END_MANIP;
    if (kind == RC_CMD_HOME || kind == RC_CMD_MOVEJ) return END_PLATF_MANIP;
    switch (self->step) {
    case ST_PLATF_SRC: case ST_PLATF_DST: case ST_PLATF_ORIGIN: return END_PLATF;
    case ST_MANIP_SRC: case ST_MANIP_DST: return END_MANIP;
    case ST_GRAB_ON: return END_GRAB;
    default: return END_NOW;
    }
}

/* Build the motions of the current step (self->step of command self->cur). */
static void build_step(rc_app_t *self)
{
    const rc_config_t *cfg = &self->cfg;
    const rc_cmd_t *c = &self->cmds[self->cur];
    const rc_plan_t *p = &self->plan[self->cur];
    float goal[RC_N_AXES];
    memcpy(goal, self->q_goal, sizeof goal);
    self->n_seg = 0;
    self->seg_i = 0;
    self->seg_since_us = self->now_us;
    if (c->kind == RC_CMD_MOVETO || c->kind == RC_CMD_MOVEJ) {
        memcpy(goal, p->q_target, sizeof p->q_target);
        goal[AX_X] = p->platf[0];
        goal[AX_Y] = p->platf[1];
        add_joint_seg(self, ARM_AXES | PLATF_AXES, goal);
        return;
    }
    if (c->kind == RC_CMD_HOME) {
        memcpy(goal, cfg->arm.q_home_rad, sizeof cfg->arm.q_home_rad);
        goal[AX_X] = goal[AX_Y] = 0.0f;
        add_joint_seg(self, ARM_AXES | PLATF_AXES, goal);
        return;
    }
    int cs = c->src.container - 1, cd = c->dst.container - 1;
    rc_pose_t grip, app;
    switch (self->step) {
    case ST_ORIGIN:
    case ST_GRAB_OFF:
        self->magnet_on = false;
        break;
    case ST_GRAB_ON:
        self->magnet_on = true;
        break;
    case ST_PLATF_SRC:
    case ST_PLATF_DST:
    case ST_PLATF_ORIGIN: {
        if (self->step != ST_PLATF_SRC) { /* lift straight out of the slot first */
            int ci = self->step == ST_PLATF_DST ? cs : cd;
            slot_poses(cfg, ci, self->step == ST_PLATF_DST ? p->src_slot : p->dst_slot, &grip, &app);
            add_line_seg(self, &grip, &app, self->step == ST_PLATF_DST ? p->q_src_app : p->q_dst_app);
        }
        memcpy(goal, cfg->arm.q_home_rad, sizeof cfg->arm.q_home_rad);
        goal[AX_X] = self->step == ST_PLATF_SRC ? cfg->cont[cs].park_x_m
                   : self->step == ST_PLATF_DST ? cfg->cont[cd].park_x_m : 0.0f;
        goal[AX_Y] = self->step == ST_PLATF_SRC ? cfg->cont[cs].park_y_m
                   : self->step == ST_PLATF_DST ? cfg->cont[cd].park_y_m : 0.0f;
        add_joint_seg(self, ARM_AXES | PLATF_AXES, goal);
        break;
    }
    case ST_MANIP_SRC:
    case ST_MANIP_DST: {
        bool src = self->step == ST_MANIP_SRC;
        slot_poses(cfg, src ? cs : cd, src ? p->src_slot : p->dst_slot, &grip, &app);
        memcpy(goal, src ? p->q_src_app : p->q_dst_app, sizeof p->q_src_app);
        add_joint_seg(self, ARM_AXES, goal);
        add_line_seg(self, &app, &grip, src ? p->q_src : p->q_dst);
        break;
    }
    default:
        break;
    }
}

static uint8_t first_step(const rc_app_t *self)
{
    uint8_t kind = self->cmds[self->cur].kind;
    if (kind == RC_CMD_MOVETO || kind == RC_CMD_MOVEJ) return ST_MANIP_DST; /* one step: to the target */
    return kind == RC_CMD_HOME ? ST_PLATF_ORIGIN : ST_ORIGIN;
}

static bool last_step(const rc_app_t *self)
{
    return self->cmds[self->cur].kind != RC_CMD_MOVE || self->step == ST_PLATF_ORIGIN;
}

/* The step is due: wait for the operator (manual) or start it. */
static void begin_step(rc_app_t *self)
{
    self->step_active = false;
    self->held = 0;
    self->step_since_us = self->now_us;
    if (self->cfg.manual) {
        self->state = RC_ST_WAITING;
        self->operator_cmd = 0;
        event(self, EV(WAIT_OPERATOR), 0, 0);
        return;
    }
    self->state = RC_ST_RUNNING;
    self->step_active = true;
    build_step(self);
    event(self, EV(STEP_START), 0, 0);
}

static void start_command(rc_app_t *self)
{
    self->step = first_step(self);
    begin_step(self);
}

static void command_done(rc_app_t *self)
{
    const rc_cmd_t *c = &self->cmds[self->cur];
    if (c->kind == RC_CMD_MOVE) {
        const rc_plan_t *p = &self->plan[self->cur];
        int cs = c->src.container - 1, cd = c->dst.container - 1;
        self->occupied[cs] = (uint8_t)(self->occupied[cs] & ~(1u << (p->src_slot - 1u)));
        self->occupied[cd] = (uint8_t)(self->occupied[cd] | (1u << (p->dst_slot - 1u)));
    }
    event(self, EV(MOVE_DONE), 0, 0);
    if (self->cur + 1 >= self->n_cmds) {
        self->state = RC_ST_DONE;
        self->have_mission = false;
        event(self, EV(MISSION_DONE), 0, 0);
        return;
    }
    self->cur++;
    start_command(self);
}

/* ---- criteria ---------------------------------------------------------- */

static bool dplatf(const rc_app_t *self)
{
    for (int i = AX_X; i <= AX_Y; i++)
        if (rc_absf(pos_of(self, i) - self->q_goal[i]) >= self->cfg.platf_eps_m ||
            rc_absf(vel_of(self, i)) >= self->cfg.platf_eps_mps)
            return false;
    return true;
}

static bool dmanip(const rc_app_t *self)
{
    for (int i = 0; i < RC_N_ARM; i++)
        if (rc_absf(pos_of(self, i) - self->q_goal[i]) >= self->cfg.manip_eps_rad ||
            rc_absf(vel_of(self, i)) >= self->cfg.manip_eps_rad_s)
            return false;
    return true;
}

static bool dgrab(const rc_app_t *self)
{
    float rate = ((float)self->gap_um - (float)self->prev_gap_um) * 1e6f / (float)self->cfg.period_us;
    return self->grip_seen && self->grabbed && (float)self->gap_um < self->cfg.grab_eps_um &&
           rc_absf(rate) < self->cfg.grab_eps_um_s;
}

static void supervise(rc_app_t *self)
{
    uint64_t lim = (uint64_t)self->cfg.feedback_timeout_ms * 1000u;
    for (int i = 0; i < RC_N_AXES; i++) {
        const rc_feedback_t *f = &self->fb[i];
        if (!f->seen || self->now_us - f->t_us > lim || (f->flags & FATAL_FLAGS)) {
            error(self, CODE(JOINT_FAULT), (uint16_t)(i + 1));
            return;
        }
    }
    if (!self->grip_seen || self->now_us - self->grip_t_us > lim) {
        error(self, CODE(GRIP_FAULT), 0);
        return;
    }
    bool carrying = self->cmds[self->cur].kind == RC_CMD_MOVE &&
                    (self->step == ST_PLATF_DST || self->step == ST_MANIP_DST ||
                     (self->step == ST_GRAB_OFF && !self->step_active));
    if (carrying && (!self->grabbed || (float)self->gap_um > self->cfg.drop_gap_um)) {
        error(self, CODE(DROPPED), 0);
        return;
    }
    if (self->step_active && self->step == ST_GRAB_ON && !self->magnet_power) error(self, CODE(GRIP_FAULT), 0);
}

static void run_step(rc_app_t *self)
{
    if (self->state == RC_ST_WAITING) {
        if (self->steps % RC_OPERATOR_POLL_EVERY != 0) return;
        if (self->operator_cmd == HIL_DBC_RC_OPERATOR_COMMAND_NEXT_STEP_CHOICE) {
            self->operator_cmd = 0;
            self->state = RC_ST_RUNNING;
            self->step_active = true;
            self->step_since_us = self->now_us;
            build_step(self);
            event(self, EV(STEP_START), 0, 0);
        }
        return;
    }
    if (self->state != RC_ST_RUNNING || !self->step_active) return;
    if (!run_motion(self)) return;
    uint8_t end = step_end(self);
    bool ok = false;
    if (self->seg_i >= self->n_seg) {
        switch (end) {
        case END_NOW: ok = true; break;
        case END_PLATF: ok = dplatf(self); break;
        case END_MANIP: ok = dmanip(self); break;
        case END_GRAB: ok = dgrab(self); break;
        default: ok = dplatf(self) && dmanip(self); break;
        }
    }
    self->held = ok ? (uint16_t)(self->held + 1u) : 0u;
    if (end != END_NOW && self->held < self->cfg.hold_periods) {
        if (self->now_us - self->step_since_us > (uint64_t)self->cfg.step_timeout_ms * 1000u)
            error(self, CODE(TIMEOUT), 0);
        return;
    }
    if (end == END_NOW && !ok) return;
    event(self, EV(STEP_DONE), 0, 0);
    self->step_active = false;
    if (last_step(self)) {
        command_done(self);
        return;
    }
    self->step++;
    begin_step(self);
}

/* ---- input ------------------------------------------------------------- */

void rc_app_rx(rc_app_t *self, const hal_can_frame_t *fr, uint64_t now_us)
{
    self->now_us = now_us;
    const uint32_t id = fr->id;
    if (id & (HAL_CAN_RTR_FLAG | HAL_CAN_ERR_FLAG)) return;
    if (id & HAL_CAN_EFF_FLAG) {
        if ((id & HAL_CAN_EFF_MASK) == HIL_DBC_ROBOT_GRIP_SENSE_FRAME_ID) {
            struct hil_dbc_robot_grip_sense_t m;
            if (hil_dbc_robot_grip_sense_unpack(&m, fr->data, fr->dlc) != 0) return;
            self->gap_um = m.gap_um;
            self->magnet_power = m.magnet_power != 0;
            self->grabbed = m.grabbed != 0;
            self->grip_seen = true;
            self->grip_t_us = now_us;
        }
        return;
    }
    if (id > JC_ID_PD_OUT_A && id <= JC_ID_PD_OUT_A + RC_N_AXES) {
        struct hil_dbc_pd_out_a_j1_t m;
        if (hil_dbc_pd_out_a_j1_unpack(&m, fr->data, fr->dlc) != 0) return;
        rc_feedback_t *f = &self->fb[id - JC_ID_PD_OUT_A - 1u];
        f->pos_ticks = m.actual_pos_ticks;
        f->vel_rpm = m.actual_vel_rpm;
        f->seen = true;
        f->t_us = now_us;
    } else if (id > JC_ID_PD_OUT_B && id <= JC_ID_PD_OUT_B + RC_N_AXES) {
        struct hil_dbc_pd_out_b_j1_t m;
        if (hil_dbc_pd_out_b_j1_unpack(&m, fr->data, fr->dlc) != 0) return;
        self->fb[id - JC_ID_PD_OUT_B - 1u].flags = m.status_flags;
    } else if (id > HIL_DBC_TMCL_REPLY_J1_FRAME_ID - 1u && id < HIL_DBC_TMCL_REPLY_J1_FRAME_ID + RC_N_AXES) {
        on_tmcl_reply(self, (int)(id - HIL_DBC_TMCL_REPLY_J1_FRAME_ID), fr);
    } else if (id == HIL_DBC_RCL_ISOTP_REQ_FRAME_ID) {
        uint8_t fc[8], fc_len = 0;
        int rc = isotp_rx_frame(&self->isotp, fr->data, fr->dlc, now_us, fc, &fc_len);
        if (fc_len) send(self, HIL_DBC_RCL_ISOTP_RSP_FRAME_ID, fc, fc_len);
        if (rc == -HAL_EBUSY) {
            uint8_t c = self->cur;
            event(self, EV(REJECTED), CODE(TRANSPORT), 0); /* the aborted message */
            self->cur = c;
            if ((fr->data[0] >> 4) == 0) rc_app_on_text(self, self->isotp.buf, self->isotp.got);
        } else if (rc == -HAL_EMSGSIZE) {
            event(self, EV(REJECTED), CODE(TOO_LONG), 0);
        } else if (rc < 0) {
            event(self, EV(REJECTED), CODE(TRANSPORT), 0);
        } else if (rc == 1) {
            rc_app_on_text(self, self->isotp.buf, self->isotp.got);
        }
    } else if (id == HIL_DBC_RC_OPERATOR_FRAME_ID) {
        struct hil_dbc_rc_operator_t m;
        if (hil_dbc_rc_operator_unpack(&m, fr->data, fr->dlc) != 0) return;
        if (m.command == HIL_DBC_RC_OPERATOR_COMMAND_ABORT_CHOICE) {
            if (self->state == RC_ST_RUNNING || self->state == RC_ST_WAITING) error(self, CODE(ABORTED), 0);
        } else if (m.command == HIL_DBC_RC_OPERATOR_COMMAND_NEXT_STEP_CHOICE) {
            self->operator_cmd = m.command;
        }
    }
}

/* ---- the period -------------------------------------------------------- */

static uint8_t status_flags(const rc_app_t *self)
{
    uint8_t f = self->magnet_on ? RC_FLAG_GRAB : 0u;
    bool all = true;
    for (int i = 0; i < RC_N_AXES; i++) all = all && self->fb[i].seen;
    if (all && dplatf(self)) f |= RC_FLAG_DPLATF;
    if (all && dmanip(self)) f |= RC_FLAG_DMANIP;
    if (dgrab(self)) f |= RC_FLAG_DGRAB;
    return f;
}

void rc_app_step(rc_app_t *self, uint64_t now_us)
{
    self->now_us = now_us;
    self->steps++;
    int rc = isotp_rx_poll(&self->isotp, now_us);
    if (rc < 0) event(self, EV(REJECTED), CODE(TRANSPORT), 0);
    tmcl_configure(self);
    if (self->state == RC_ST_RUNNING || self->state == RC_ST_WAITING) {
        if (self->configured) {
            supervise(self);
            if (self->state != RC_ST_ERROR) run_step(self);
        } else {
            /* the joints are still being configured: the step's clock has not started */
            self->step_since_us = now_us;
            self->seg_since_us = now_us;
        }
    }
    if (self->braking) brake(self);
    send_cyclic(self);
    float per_s = 1e6f / (float)self->cfg.period_us;
    for (int i = 0; i < RC_N_AXES; i++) {
        self->v_sp[i] = (self->q_sp[i] - self->q_sp_last[i]) * per_s;
        self->q_sp_last[i] = self->q_sp[i];
    }
    self->flags = status_flags(self);
    self->prev_gap_um = self->gap_um;
    if (self->steps % RC_STATUS_EVERY == 0) {
        uint64_t ms = (now_us - self->step_since_us) / 1000u;
        struct hil_dbc_rc_status_t m = {.state = self->state, .step = self->step, .move = self->cur,
                                        .flags = self->flags,
                                        .step_ms = (uint32_t)(ms > 0xFFFFFFFFu ? 0xFFFFFFFFu : ms)};
        uint8_t d[8];
        (void)hil_dbc_rc_status_pack(d, &m, sizeof d);
        send(self, HIL_DBC_RC_STATUS_FRAME_ID, d, 8);
    }
    if (self->steps % RC_HEARTBEAT_EVERY == 1) {
        uint8_t d[1] = {JC_NMT_OPERATIONAL};
        send(self, HIL_DBC_HEARTBEAT_ROBOT_FRAME_ID, d, 1);
    }
}
