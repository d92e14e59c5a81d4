/*
 * arm_probe.c - validation probe for the ODE youBot arm (build/bin/arm_probe).
 *
 * Loads the parameter file through the same path as the plant
 * (pp_load + ya_create) and answers one query as JSON on stdout, so the
 * Pinocchio tests (tests/host/test_arm_validation.py) can compare.
 *
 *   arm_probe [--params FILE] [--opt KEY=VALUE]... COMMAND [ARGS]
 *     check                                  load + build, print the model summary
 *     fk      --q Q                          gripper pose
 *     accel   --q Q --qd QD --tau T [--h H]  joint accelerations (rad/s^2)
 *     sim     --q Q --qd QD --tau T --seconds S [--dt DT] [--every N]
 *     energy  --q Q --qd QD --seconds S [--dt DT]
 *     gravity --q Q                          joint torques holding the arm at rest
 *     bench   --steps N [--dt DT]            physics steps per second
 *     sense   --q Q --qd QD [--tau T --steps N] [--tick K]
 *                                            JOINT_SENSE/JOINT_SUPPLY of joints 1..5
 *                                            (after N steps of DT under T)
 *   --current-mA I (accel, sim): winding currents sent as JOINT_DRIVE frames
 *   through the model's actuate(), i.e. the plant's motor path (once, at
 *   t = 0: the board's drive timeout applies; --opt drive_timeout_ms=off).
 *   --phase-gain G (sim): motor phase U gain per joint (actuator_loss).
 *   sim rows also give i_mA (current that flowed) and tau (motor torque).
 *   Q, QD, T: five comma-separated numbers (rad, rad/s, N*m).
 * Bad input: one line "arm_probe: error: ..." on stderr, exit 2.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hil_cli.h"
#include "hil_dbc.h"
#include "params.h"
#include "probe.h"
#include "youbot_arm.h"

/* The arm as the shared dynamics queries drive it (probe.h). */
static void ap_set_state(void *self, const double *x, const double *v) { ya_set_state(self, x, v); }
static void ap_get_state(void *self, double *x, double *v) { ya_get_state(self, x, v); }
static void ap_set_extra(void *self, const double *f) { ya_set_extra_torque(self, f); }
static void ap_step(void *self, double h) { (void)ya_step(self, h); }

/* The arm_probe options beside --params and --opt (whole numbers as doubles:
 * probe_num's range check, then the cast). */
typedef struct ap_opts {
    double q[YA_N], qd[YA_N], tau[YA_N];
    double h, seconds, dt, steps, every, tick;
    int h_given, steps_given, have_current;
    double cur_mA[YA_N];
    double phase_gain[YA_N];
} ap_opts_t;

static void ap_print_vec(const char *key, const double v[YA_N], int comma)
{
    probe_print(key, v, YA_N, comma ? ", " : "");
}

static const char AP_USAGE[] =
    "usage: arm_probe [--params FILE] [--opt KEY=VALUE]... "
    "{check|fk|accel|sim|energy|gravity|bench} [--q Q] [--qd QD] [--tau T] "
    "[--h H] [--seconds S] [--dt DT] [--every N] [--steps N]";
static const char AP_COMMANDS[] = "check, fk, accel, sim, energy, gravity, bench";

int main(int argc, char **argv)
{
    cli_set_prog("arm_probe");
    probe_args_t pa = {.params = "plant/params/youbot_arm.params"};
    ap_opts_t o = {.h = 5e-6, .seconds = 1.0, .dt = 1e-3, .steps = 100000, .every = 1,
                   .phase_gain = {1, 1, 1, 1, 1}};
    const probe_opt_t own[] = {
        {"--q", YA_N, 0, o.q, NULL},
        {"--qd", YA_N, 0, o.qd, NULL},
        {"--tau", YA_N, 0, o.tau, NULL},
        {"--h", 0, 0, &o.h, &o.h_given},
        {"--seconds", 0, 0, &o.seconds, NULL},
        {"--dt", 0, 0, &o.dt, NULL},
        {"--every", 0, 0.5, &o.every, NULL},
        {"--current-mA", YA_N, 0, o.cur_mA, &o.have_current},
        {"--phase-gain", YA_N, 0, o.phase_gain, NULL},
        {"--tick", 0, -0.5, &o.tick, NULL},
        {"--steps", 0, 0.5, &o.steps, &o.steps_given},
    };
    probe_parse_args(argc, argv, AP_USAGE, AP_COMMANDS, &pa, own, PROBE_COUNT(own));
    const char *cmd = pa.cmd;
    const double *q = o.q, *qd = o.qd, *tau = o.tau, *cur_mA = o.cur_mA;
    const double h = o.h, seconds = o.seconds, dt = o.dt;
    const long steps = (long)o.steps, every = (long)o.every, tick = (long)o.tick;

    static pp_file_t pf;
    char err[512];
    probe_load(pa.params, &pf);
    ya_arm_t *arm = NULL;
    if (ya_create(&pf, pa.opts, pa.n_opts, &arm, err, sizeof(err)) != 0)
        cli_die("%s", err);
    const probe_model_t model = {arm, YA_N, ap_set_state, ap_get_state, ap_set_extra, ap_step};

    void *self = arm;
    for (int i = 0; i < YA_N; i++)
        ya_set_phase_gain(arm, i, o.phase_gain[i]);
    if (o.have_current)
        for (int i = 0; i < YA_N; i++) {
            struct hil_dbc_joint_drive_t d = {0};
            if (fabs(cur_mA[i]) > 32767)
                cli_die("--current-mA: each current must fit int16 mA");
            d.winding_current_m_a = (int16_t)lround(cur_mA[i]);
            d.motor_enable = 1;
            d.joint = (uint8_t)(i + 1);
            hal_can_frame_t f = {.id = HIL_DBC_JOINT_DRIVE_FRAME_ID | HAL_CAN_EFF_FLAG,
                                 .dlc = HIL_DBC_JOINT_DRIVE_LENGTH};
            hil_dbc_joint_drive_pack(f.data, &d, sizeof(f.data));
            pm_youbot_arm_ops.actuate(self, HIL_DBC_SIM_HELLO_NODE_KIND_JOINT_CHOICE, i + 1, &f);
        }
    if (!strcmp(cmd, "sense")) {
        ya_set_state(arm, q, qd);
        ya_set_extra_torque(arm, tau);
        for (long k = 0; o.steps_given && k < steps; k++)
            ya_step(arm, dt);
        printf("{\"joints\": [");
        for (int j = 1; j <= YA_N; j++) {
            hal_can_frame_t fr[4];
            int n = pm_youbot_arm_ops.sense(self, HIL_DBC_SIM_HELLO_NODE_KIND_JOINT_CHOICE, j, 0.0,
                                             (uint64_t)tick, fr, 4);
            struct hil_dbc_joint_sense_t s = {0};
            struct hil_dbc_joint_supply_t p = {0};
            int have_supply = 0;
            for (int k = 0; k < n; k++) {
                uint32_t id = fr[k].id & HAL_CAN_EFF_MASK;
                if (id == HIL_DBC_JOINT_SENSE_FRAME_ID)
                    hil_dbc_joint_sense_unpack(&s, fr[k].data, fr[k].dlc);
                else if (id == HIL_DBC_JOINT_SUPPLY_FRAME_ID) {
                    hil_dbc_joint_supply_unpack(&p, fr[k].data, fr[k].dlc);
                    have_supply = 1;
                }
            }
            printf("%s{\"joint\": %d, \"frames\": %d, \"pos_ticks\": %d, \"motor_speed_rpm\": %d, "
                   "\"hall_state\": %d, \"encoder_error\": %d",
                   j > 1 ? ", " : "", s.joint, n, s.pos_ticks, s.motor_speed_rpm, s.hall_state,
                   s.encoder_error);
            if (have_supply)
                printf(", \"supply_cV\": %u, \"temperature_dC\": %d", p.supply_c_v,
                       p.temperature_d_c);
            printf("}");
        }
        printf("]}\n");
    } else if (!strcmp(cmd, "check")) {
        double A[YA_N], lo[YA_N], hi[YA_N];
        ya_armature(arm, A);
        ya_range(arm, lo, hi);
        printf("{");
        ap_print_vec("armature_kgm2", A, 1);
        ap_print_vec("lo_rad", lo, 1);
        ap_print_vec("hi_rad", hi, 0);
        printf("}\n");
    } else if (!strcmp(cmd, "fk")) {
        double p[3], quat[4];
        ya_set_state(arm, q, qd);
        ya_gripper_pose(arm, p, quat);
        printf("{\"p_m\": [%.17g, %.17g, %.17g], \"quat_wxyz\": [%.17g, %.17g, %.17g, %.17g]}\n",
               p[0], p[1], p[2], quat[0], quat[1], quat[2], quat[3]);
    } else if (!strcmp(cmd, "accel")) {
        double a[YA_N];
        probe_accel(&model, q, qd, tau, h, a);
        printf("{");
        ap_print_vec("qdd", a, 0);
        printf(", \"h\": %g}\n", h);
    } else if (!strcmp(cmd, "gravity")) {
        double g[YA_N];
        probe_gravity(&model, q, o.h_given ? h : 1e-2, g);
        printf("{");
        ap_print_vec("tau_g", g, 0);
        printf("}\n");
    } else if (!strcmp(cmd, "sim") || !strcmp(cmd, "energy")) {
        int energy = !strcmp(cmd, "energy");
        long n = lround(seconds / dt);
        ya_set_state(arm, q, qd);
        if (!energy)
            ya_set_extra_torque(arm, tau);
        double e0 = ya_energy(arm), emax = 0, qq[YA_N], qqd[YA_N];
        printf("{\"dt\": %g, \"rows\": [", dt);
        int first = 1;
        for (long k = 0; k <= n; k++) {
            if (k > 0)
                ya_step(arm, dt);
            ya_get_state(arm, qq, qqd);
            double e = ya_energy(arm);
            if (fabs(e - e0) > emax)
                emax = fabs(e - e0);
            if (!energy && (k % every == 0 || k == n)) {
                printf("%s{\"t\": %.9g, ", first ? "" : ", ", (double)k * dt);
                ap_print_vec("q", qq, 1);
                ap_print_vec("qd", qqd, 1);
                double iw[YA_N], tm[YA_N];
                ya_winding_current(arm, iw);
                ya_motor_torque(arm, tm);
                for (int i = 0; i < YA_N; i++)
                    iw[i] *= 1000.0;
                ap_print_vec("i_mA", iw, 1);
                ap_print_vec("tau", tm, 0);
                printf("}");
                first = 0;
            }
        }
        double e1 = ya_energy(arm);
        printf("], \"e0_J\": %.17g, \"e_end_J\": %.17g, \"max_abs_drift_J\": %.17g}\n", e0, e1,
               emax);
    } else if (!strcmp(cmd, "bench")) {
        ya_set_state(arm, q, qd);
        ya_set_extra_torque(arm, tau);
        double t0 = 1e-9 * (double)cli_now_ns();
        for (long k = 0; k < steps; k++)
            ya_step(arm, dt);
        double el = 1e-9 * (double)cli_now_ns() - t0;
        printf("{\"steps\": %ld, \"dt\": %g, \"seconds\": %.6f, \"steps_per_s\": %.1f}\n", steps,
               dt, el, (double)steps / el);
    } else {
        ya_destroy(arm);
        cli_die("unknown command %s", cmd);
    }
    ya_destroy(arm);
    return 0;
}
