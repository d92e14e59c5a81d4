/*
 * robot_loop.c - the service robot's eight joints in closed loop, in one
 * process (build/bin/robot_loop): the joint_ctrl application (its puma.jN /
 * platform.x/y profile) and the joint board model (jbm) per joint, against
 * the ODE model, stepped as joint_main.c steps them in lockstep (1 ms
 * control step, 20 current steps of 50 us, JOINT_DRIVE, physics step). No
 * bus: it checks that the profiles' factory gains move and hold the PUMA
 * joints and the platform axes (tests/host/test_robot_validation.py), and
 * times their moves.
 *
 *   robot_loop [--params FILE] [--opt KEY=VALUE]... --to X8 [--seconds S]
 *              [--tol X8]
 *   X8: eight joint targets (J1..J6 rad, J7, J8 m); the joints start at the
 *   model's start pose and get one position command (SAP 0, as TMCL MVP ABS)
 *   at t = 0. Prints per joint: settled (within tol from then on) at t_s,
 *   overshoot, final error, largest winding current.
 * Bad input: one line "robot_loop: error: ...", exit 2.
 */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hil_cli.h"
#include "hil_dbc.h"
#include "jbm.h"
#include "jc.h"
#include "params.h"
#include "service_robot.h"

#define RL_PI 3.14159265358979323846
#define RL_CUR_STEPS 20
#define RL_MAX_OPTS 16

typedef struct rl_joint {
    jc_t jc;
    jbm_t board;
    int32_t enc;
    int32_t pwm;
    bool enable, fresh;
    uint8_t nvm[2 * JC_STORE_SLOT_SIZE];
} rl_joint_t;

static rl_joint_t J[SR_NJ];

static int op_send(void *ctx, const hal_can_frame_t *f)
{
    (void)ctx;
    (void)f;
    return 0;
}
static int op_nvm_read(void *ctx, uint32_t off, void *buf, uint32_t len)
{
    memcpy(buf, ((rl_joint_t *)ctx)->nvm + off, len);
    return 0;
}
static int op_nvm_write(void *ctx, uint32_t off, const void *buf, uint32_t len)
{
    memcpy(((rl_joint_t *)ctx)->nvm + off, buf, len);
    return 0;
}
static uint32_t op_nvm_size(void *ctx)
{
    (void)ctx;
    return 2 * JC_STORE_SLOT_SIZE;
}
static int op_enc(void *ctx, int32_t *pos, uint8_t *hall)
{
    rl_joint_t *j = ctx;
    if (!j->fresh)
        return -HAL_EAGAIN;
    j->fresh = false;
    *pos = j->enc;
    *hall = 0;
    return 0;
}
static int op_cur(void *ctx, int32_t *i_mA)
{
    *i_mA = jbm_current_mA(&((rl_joint_t *)ctx)->board);
    return 0;
}
static int op_pwm(void *ctx, int32_t pwm, bool en)
{
    rl_joint_t *j = ctx;
    j->pwm = pwm;
    j->enable = en;
    return 0;
}
static int op_supply(void *ctx, int32_t *cv, int32_t *dc)
{
    *cv = (int32_t)lround(((rl_joint_t *)ctx)->board.supply_V * 100.0);
    *dc = 250;
    return 0;
}

static const hal_ops_t ops = {.can_send = op_send, .nvm_read = op_nvm_read,
                              .nvm_write = op_nvm_write, .nvm_size = op_nvm_size,
                              .joint_encoder_read = op_enc, .joint_current_read = op_cur,
                              .joint_pwm_write = op_pwm, .joint_supply_read = op_supply};

static void rl_vec(const char *name, const char *s, double v[SR_NJ])
{
    const char *p = s;
    char *end;
    for (int i = 0; i < SR_NJ; i++) {
        v[i] = strtod(p, &end);
        if (end == p || !isfinite(v[i]) || (i < SR_NJ - 1 && *end != ',') ||
            (i == SR_NJ - 1 && *end))
            cli_die("%s %s: expected 8 comma-separated numbers", name, s);
        p = end + 1;
    }
}

int main(int argc, char **argv)
{
    cli_set_prog("robot_loop");
    const char *params = "plant/params/service_robot.params";
    const char *opts[RL_MAX_OPTS];
    int n_opts = 0, have_to = 0;
    double to[SR_NJ], tol[SR_NJ] = {2e-3, 2e-3, 2e-3, 2e-3, 2e-3, 2e-3, 1e-3, 1e-3};
    double seconds = 3.0;
    for (int k = 1; k < argc; k++) {
        const char *a = argv[k], *v = k + 1 < argc ? argv[k + 1] : NULL;
        if (!v)
            cli_die("%s needs a value", a);
        k++;
        if (!strcmp(a, "--params"))
            params = v;
        else if (!strcmp(a, "--opt")) {
            if (n_opts >= RL_MAX_OPTS)
                cli_die("too many --opt");
            opts[n_opts++] = v;
        } else if (!strcmp(a, "--to")) {
            rl_vec(a, v, to);
            have_to = 1;
        } else if (!strcmp(a, "--tol"))
            rl_vec(a, v, tol);
        else if (!strcmp(a, "--seconds")) {
            if (cli_parse_double(v, 1e-3, 1e4, &seconds) != 0)
                cli_die("--seconds %s: expected a time in s", v);
        } else
            cli_die("unknown option %s", a);
    }
    if (!have_to)
        cli_die("--to X8 is required");
    static pp_file_t pf;
    char err[512];
    if (pp_load(&pf, params, err, sizeof(err)) != 0)
        cli_die("%s", err);
    sr_robot_t *r = NULL;
    if (sr_create(&pf, opts, n_opts, &r, err, sizeof(err)) != 0)
        cli_die("%s", err);
    void *self = r;
    static const char *const names[SR_NJ] = {"puma.j1", "puma.j2", "puma.j3", "puma.j4",
                                             "puma.j5", "puma.j6", "platform.x", "platform.y"};
    double supply_V = 0;
    if (pp_get(&pf, "supply", "voltage", "V", &supply_V, err, sizeof(err)) != 0)
        cli_die("%s", err);
    double ticks_per_unit[SR_NJ];
    for (int i = 0; i < SR_NJ; i++) {
        const jc_profile_t *p = jc_profile_find(names[i]);
        jbm_params_t bp = {p->r_mohm / 1000.0, p->l_uH * 1e-6, p->kt_uNm_A / 1e6, supply_V};
        jbm_init(&J[i].board, &bp);
        memset(J[i].nvm, 0xFF, sizeof(J[i].nvm));
        jc_cfg_t cfg = {.profile = p};
        if (jc_init(&J[i].jc, &ops, &J[i], &cfg) != 0)
            cli_die("jc_init %s failed", names[i]);
        double dir = 0;
        char sec[16];
        snprintf(sec, sizeof(sec), i < SR_NQ ? "joint%d" : "platform", i + 1);
        if (pp_get(&pf, sec, "direction", "-", &dir, err, sizeof(err)) != 0)
            cli_die("%s", err);
        ticks_per_unit[i] = p->axis == JC_AXIS_LINEAR
                                ? dir * p->ticks_per_m
                                : dir * p->gear_milli / 1000.0 * p->enc_ticks / (2 * RL_PI);
    }
    double x[SR_NJ], v[SR_NJ], x0[SR_NJ];
    sr_get_state(r, x, v, x + SR_NQ, v + SR_NQ);
    memcpy(x0, x, sizeof(x0));
    double settled[SR_NJ], over[SR_NJ] = {0}, i_peak[SR_NJ] = {0};
    for (int i = 0; i < SR_NJ; i++)
        settled[i] = -1;
    long steps = lround(seconds * 1000.0);
    uint64_t now_us = 0;
    for (long k = 0; k <= steps; k++) {
        for (int i = 0; i < SR_NJ; i++) {
            hal_can_frame_t fr[4];
            int n = pm_service_robot_ops.sense(self, HIL_DBC_SIM_HELLO_NODE_KIND_JOINT_CHOICE, i + 1,
                                               (double)k * 1e-3, (uint64_t)k, fr, 4);
            for (int m = 0; m < n; m++)
                if ((fr[m].id & HAL_CAN_EFF_MASK) == HIL_DBC_JOINT_SENSE_FRAME_ID) {
                    struct hil_dbc_joint_sense_t s;
                    hil_dbc_joint_sense_unpack(&s, fr[m].data, fr[m].dlc);
                    J[i].enc = s.pos_ticks;
                    J[i].board.speed_rpm = s.motor_speed_rpm;
                    J[i].fresh = true;
                }
            jc_step_control(&J[i].jc, now_us);
            if (k == 1) /* the first control step read the encoder: now command */
                (void)jc_set_ap(&J[i].jc, JC_AP_TARGET_POS,
                                (int32_t)lround(to[i] * ticks_per_unit[i]));
            for (int c = 0; c < RL_CUR_STEPS; c++) {
                jc_step_current(&J[i].jc);
                jbm_step(&J[i].board, J[i].pwm, HAL_JOINT_PWM_FULL, J[i].enable, 50e-6);
            }
            struct hil_dbc_joint_drive_t d = {
                .winding_current_m_a = (int16_t)jbm_current_mA(&J[i].board),
                .motor_enable = J[i].enable ? 1 : 0, .joint = (uint8_t)(i + 1)};
            hal_can_frame_t f = {.id = HIL_DBC_JOINT_DRIVE_FRAME_ID | HAL_CAN_EFF_FLAG,
                                 .dlc = HIL_DBC_JOINT_DRIVE_LENGTH};
            hil_dbc_joint_drive_pack(f.data, &d, sizeof(f.data));
            pm_service_robot_ops.actuate(self, HIL_DBC_SIM_HELLO_NODE_KIND_JOINT_CHOICE, i + 1, &f);
            i_peak[i] = fmax(i_peak[i], fabs(J[i].board.i_A));
        }
        sr_step(r, 1e-3);
        now_us += 1000;
        sr_get_state(r, x, v, x + SR_NQ, v + SR_NQ);
        for (int i = 0; i < SR_NJ; i++) {
            double e = x[i] - to[i];
            double dirn = to[i] >= x0[i] ? 1 : -1;
            over[i] = fmax(over[i], dirn * e);
            if (fabs(e) > tol[i])
                settled[i] = -1;
            else if (settled[i] < 0)
                settled[i] = (double)(k + 1) * 1e-3;
        }
    }
    printf("{\"joints\": [");
    for (int i = 0; i < SR_NJ; i++)
        printf("%s{\"name\": \"%s\", \"start\": %.9g, \"target\": %.9g, \"final\": %.9g, "
               "\"settled_s\": %.3f, \"overshoot\": %.9g, \"i_peak_A\": %.4f, \"flags\": %d}",
               i ? ", " : "", names[i], x0[i], to[i], x[i], settled[i], over[i], i_peak[i],
               (int)J[i].jc.flags);
    printf("]}\n");
    sr_destroy(r);
    return 0;
}
