/*
 * robot_probe.c - validation probe for the ODE service robot
 * (build/bin/robot_probe), as arm_probe.c is for the youBot arm.
 *
 * Loads the parameter file through the same path as the plant
 * (pp_load + sr_create) and answers one query as JSON on stdout, so
 * tests/host/test_robot_validation.py can compare with Pinocchio.
 *
 *   robot_probe [--params FILE] [--opt KEY=VALUE]... COMMAND [ARGS]
 *     check                       armature, slots, start pose of the load
 *     fk      --q Q [--p P]       grip pose and the DH frame origins
 *     gravity --q Q [--p P]       generalised forces holding the robot at rest
 *     accel   --q Q --qd QD --p P --pd PD --tau T
 *                                 accelerations of the 8 driven joints
 *     sense   --q Q --p P [--qd QD --pd PD] [--tick K]
 *                                 JOINT_SENSE of joints 1..8, ROBOT_GRIP_SENSE
 *     sim     --seconds S [--every N] [--magnet-s A,B] [--to Q8 --move-s T]
 *                                 the arm servoed (exact, no firmware) to its
 *                                 start pose, moving to Q8 over T s (smooth
 *                                 3 s^2 - 2 s^3 profile);
 *                                 magnet on from A to B s; rows of the load,
 *                                 the grip and the gap; --free 1: no servo
 *                                 (no current either: the joints coast)
 *   Q, QD: six numbers (rad, rad/s); P, PD: two (m, m/s); T, Q8: eight
 *   (J1..J6 N*m / rad, J7, J8 N / m), comma-separated.
 * Bad input: one line "robot_probe: error: ..." on stderr, exit 2.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hil_cli.h"
#include "hil_dbc.h"
#include "params.h"
#include "probe.h"
#include "service_robot.h"

static void rp_set(sr_robot_t *r, const double x[SR_NJ], const double v[SR_NJ])
{
    sr_set_state(r, x, v, x + SR_NQ, v + SR_NQ);
}

static void rp_get(const sr_robot_t *r, double x[SR_NJ], double v[SR_NJ])
{
    sr_get_state(r, x, v, x + SR_NQ, v + SR_NQ);
}

/* The robot as the shared dynamics queries drive it (probe.h): the six arm
 * joints, then the platform's two axes. */
static void rp_set_state(void *self, const double *x, const double *v) { rp_set(self, x, v); }
static void rp_get_state(void *self, double *x, double *v) { rp_get(self, x, v); }
static void rp_set_extra(void *self, const double *f) { sr_set_extra(self, f); }
static void rp_step(void *self, double h) { (void)sr_step(self, h); }

/* The robot_probe options beside --params and --opt (whole numbers and the
 * --free flag as doubles: probe_num's range check, then the cast). */
typedef struct rp_opts {
    double q[SR_NQ], qd[SR_NQ], p[2], pd[2], tau[SR_NJ];
    double to[SR_NJ], magnet[2], power_off_s, free_run;
    double h, seconds, dt, move_s, every, tick;
    int h_given, have_q, have_to;
} rp_opts_t;

/* The run's actuator faults as the hub lends them (model.h pm_env_t):
 * --power-off-s T: the magnet's supply (robot node, channel 0) lost from T. */
typedef struct rp_env {
    double t_s, power_off_s;
} rp_env_t;

static double rp_gain(void *ctx, int node_id, int channel)
{
    const rp_env_t *e = ctx;
    if (node_id == SR_ROBOT_NODE && channel == 0 && e->power_off_s >= 0 && e->t_s >= e->power_off_s)
        return 0.0;
    return 1.0;
}

/* ROBOT_GRIP_CMD through the model's actuate(), as robot_ctrl's port sends it. */
static void rp_grip_cmd(sr_robot_t *r, int on)
{
    struct hil_dbc_robot_grip_cmd_t g = {.magnet_on = (uint8_t)(on ? 1 : 0)};
    hal_can_frame_t f = {.id = HIL_DBC_ROBOT_GRIP_CMD_FRAME_ID | HAL_CAN_EFF_FLAG,
                         .dlc = HIL_DBC_ROBOT_GRIP_CMD_LENGTH};
    hil_dbc_robot_grip_cmd_pack(f.data, &g, sizeof(f.data));
    pm_service_robot_ops.actuate(r, HIL_DBC_SIM_HELLO_NODE_KIND_ROBOT_CHOICE, SR_ROBOT_NODE, &f);
}

static void rp_sim_row(sr_robot_t *r, double t, int first)
{
    double x[SR_NJ], v[SR_NJ], lp[3], lq[4], gp[3], gq[4];
    rp_get(r, x, v);
    sr_load_pose(r, lp, lq);
    sr_grip_pose(r, gp, gq);
    printf("%s{\"t\": %.6f, ", first ? "" : ", ", t);
    probe_print("x", x, SR_NJ, ", ");
    probe_print("load_p", lp, 3, ", ");
    probe_print("load_q", lq, 4, ", ");
    probe_print("grip_p", gp, 3, ", ");
    probe_print("grip_q", gq, 4, ", ");
    hal_can_frame_t g;
    struct hil_dbc_robot_grip_sense_t gs = {0};
    if (pm_service_robot_ops.sense(r, HIL_DBC_SIM_HELLO_NODE_KIND_ROBOT_CHOICE, SR_ROBOT_NODE, t,
                                   0, &g, 1) == 1)
        hil_dbc_robot_grip_sense_unpack(&gs, g.data, g.dlc);
    printf("\"gap_m\": %.9g, \"grabbed\": %d, \"sense\": {\"gap_um\": %u, "
           "\"magnet_power\": %u, \"grabbed\": %u}}",
           sr_gap(r), sr_grabbed(r), gs.gap_um, gs.magnet_power, gs.grabbed);
}

static const char RP_USAGE[] =
    "usage: robot_probe [--params FILE] [--opt KEY=VALUE]... "
    "{check|fk|gravity|accel|sense|sim} [--q Q] [--qd QD] [--p P] [--pd PD] "
    "[--tau T] [--h H] [--dt DT] [--tick K] [--seconds S] [--every N] "
    "[--magnet-s A,B] [--to Q8] [--move-s T]";
static const char RP_COMMANDS[] = "check, fk, gravity, accel, sense, sim";

int main(int argc, char **argv)
{
    cli_set_prog("robot_probe");
    probe_args_t pa = {.params = "plant/params/service_robot.params"};
    rp_opts_t o = {.magnet = {-1, -1}, .power_off_s = -1, .h = 5e-6, .seconds = 1.0, .dt = 1e-3,
                   .move_s = 1.0, .every = 10};
    const probe_opt_t own[] = {
        {"--q", SR_NQ, 0, o.q, &o.have_q},
        {"--qd", SR_NQ, 0, o.qd, NULL},
        {"--p", 2, 0, o.p, NULL},
        {"--pd", 2, 0, o.pd, NULL},
        {"--tau", SR_NJ, 0, o.tau, NULL},
        {"--to", SR_NJ, 0, o.to, &o.have_to},
        {"--power-off-s", 0, -1e-300, &o.power_off_s, NULL},
        {"--free", 0, -0.5, &o.free_run, NULL},
        {"--magnet-s", 2, 0, o.magnet, NULL},
        {"--h", 0, 0, &o.h, &o.h_given},
        {"--dt", 0, 0, &o.dt, NULL},
        {"--seconds", 0, 0, &o.seconds, NULL},
        {"--move-s", 0, 0, &o.move_s, NULL},
        {"--every", 0, 0.5, &o.every, NULL},
        {"--tick", 0, -0.5, &o.tick, NULL},
    };
    probe_parse_args(argc, argv, RP_USAGE, RP_COMMANDS, &pa, own, PROBE_COUNT(own));
    const char *cmd = pa.cmd;
    const double h = o.h, seconds = o.seconds, dt = o.dt, move_s = o.move_s;
    const long every = (long)o.every, tick = (long)o.tick;
    const int free_run = (int)o.free_run != 0;
    static pp_file_t pf;
    char err[512];
    probe_load(pa.params, &pf);
    sr_robot_t *r = NULL;
    if (sr_create(&pf, pa.opts, pa.n_opts, &r, err, sizeof(err)) != 0)
        cli_die("%s", err);
    const probe_model_t model = {r, SR_NJ, rp_set_state, rp_get_state, rp_set_extra, rp_step};
    double x[SR_NJ], v[SR_NJ];
    memcpy(x, o.q, sizeof(o.q));
    memcpy(x + SR_NQ, o.p, sizeof(o.p));
    memcpy(v, o.qd, sizeof(o.qd));
    memcpy(v + SR_NQ, o.pd, sizeof(o.pd));

    if (!strcmp(cmd, "check")) {
        double A[SR_NJ], lp[3], lq[4], x0[SR_NJ], v0[SR_NJ];
        sr_armature(r, A);
        rp_get(r, x0, v0);
        sr_load_pose(r, lp, lq);
        printf("{");
        probe_print("armature", A, SR_NJ, ", ");
        probe_print("x0", x0, SR_NJ, ", ");
        probe_print("load_p", lp, 3, ", ");
        probe_print("load_q", lq, 4, ", ");
        printf("\"slots\": [");
        for (int c = 1; c <= SR_NC; c++)
            for (int s = 1; sr_slot(r, c, s, lp, &lq[0]) == 0; s++)
                printf("%s{\"container\": %d, \"slot\": %d, \"p\": [%.17g, %.17g, %.17g], "
                       "\"yaw\": %.17g}",
                       c == 1 && s == 1 ? "" : ", ", c, s, lp[0], lp[1], lp[2], lq[0]);
        printf("]}\n");
    } else if (!strcmp(cmd, "fk")) {
        double gp[3], gq[4];
        rp_set(r, x, v);
        sr_grip_pose(r, gp, gq);
        printf("{");
        probe_print("p_m", gp, 3, ", ");
        probe_print("quat_wxyz", gq, 4, "}\n");
    } else if (!strcmp(cmd, "gravity")) {
        double g[SR_NJ];
        probe_gravity(&model, x, o.h_given ? h : 1e-2, g);
        printf("{");
        probe_print("tau", g, SR_NJ, "}\n");
    } else if (!strcmp(cmd, "accel")) {
        double a[SR_NJ];
        probe_accel(&model, x, v, o.tau, h, a);
        printf("{");
        probe_print("qdd", a, SR_NJ, "}\n");
    } else if (!strcmp(cmd, "sense")) {
        if (o.have_q)
            rp_set(r, x, v);
        printf("{\"joints\": [");
        for (int j = 1; j <= SR_NJ; j++) {
            hal_can_frame_t fr[4];
            int n = pm_service_robot_ops.sense(r, HIL_DBC_SIM_HELLO_NODE_KIND_JOINT_CHOICE, j, 0.0,
                                               (uint64_t)tick, fr, 4);
            struct hil_dbc_joint_sense_t s = {0};
            for (int k = 0; k < n; k++)
                if ((fr[k].id & HAL_CAN_EFF_MASK) == HIL_DBC_JOINT_SENSE_FRAME_ID)
                    hil_dbc_joint_sense_unpack(&s, fr[k].data, fr[k].dlc);
            printf("%s{\"joint\": %d, \"frames\": %d, \"pos_ticks\": %d, \"motor_speed_rpm\": %d}",
                   j > 1 ? ", " : "", s.joint, n, s.pos_ticks, s.motor_speed_rpm);
        }
        hal_can_frame_t g;
        int n = pm_service_robot_ops.sense(r, HIL_DBC_SIM_HELLO_NODE_KIND_ROBOT_CHOICE,
                                           SR_ROBOT_NODE, 0.0, (uint64_t)tick, &g, 1);
        struct hil_dbc_robot_grip_sense_t gs = {0};
        if (n == 1)
            hil_dbc_robot_grip_sense_unpack(&gs, g.data, g.dlc);
        printf("], \"grip\": {\"frames\": %d, \"gap_um\": %u, \"magnet_power\": %u, "
               "\"grabbed\": %u}}\n",
               n, gs.gap_um, gs.magnet_power, gs.grabbed);
    } else if (!strcmp(cmd, "sim")) {
        double start[SR_NJ], v0[SR_NJ], tgt[SR_NJ];
        rp_get(r, start, v0);
        if (!o.have_to)
            memcpy(o.to, start, sizeof(o.to));
        long steps = lround(seconds / dt);
        printf("{\"rows\": [");
        rp_sim_row(r, 0.0, 1);
        for (long k = 0; k < steps; k++) {
            double t = (double)k * dt;
            /* smooth start and stop (3 s^2 - 2 s^3): bounded accelerations */
            double sp = move_s > 0 ? fmin(t / move_s, 1.0) : 1.0;
            double u = sp * sp * (3 - 2 * sp);
            for (int i = 0; i < SR_NJ; i++)
                tgt[i] = start[i] + u * (o.to[i] - start[i]);
            sr_set_servo(r, tgt, free_run ? 0.0 : 0.02);
            rp_grip_cmd(r, t >= o.magnet[0] && t < o.magnet[1]);
            rp_env_t ectx = {t, o.power_off_s};
            pm_env_t env = {rp_gain, &ectx};
            pm_service_robot_ops.step(r, &env, dt);
            if ((k + 1) % every == 0)
                rp_sim_row(r, (double)(k + 1) * dt, 0);
        }
        printf("]}\n");
    } else {
        cli_die("unknown command %s", cmd);
    }
    sr_destroy(r);
    return 0;
}
