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
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hil_cli.h"
#include "hil_dbc.h"
#include "params.h"
#include "service_robot.h"

#define RP_MAX_OPTS 16

static void rp_vec(const char *name, const char *s, double *v, int n)
{
    const char *p = s;
    char *end;
    for (int i = 0; i < n; i++) {
        v[i] = strtod(p, &end);
        if (end == p || !isfinite(v[i]) || (i < n - 1 && *end != ',') || (i == n - 1 && *end))
            cli_die("%s %s: expected %d comma-separated numbers", name, s, n);
        p = end + 1;
    }
}

static double rp_num(const char *name, const char *s, double lo)
{
    double v = 0;
    if (cli_parse_double(s, nextafter(lo, HUGE_VAL), DBL_MAX, &v) != 0)
        cli_die("%s %s: expected a number > %g", name, s, lo);
    return v;
}

static void rp_print(const char *key, const double *v, int n, const char *sep)
{
    printf("\"%s\": [", key);
    for (int i = 0; i < n; i++)
        printf("%s%.17g", i ? ", " : "", v[i]);
    printf("]%s", sep);
}

static void rp_set(sr_robot_t *r, const double x[SR_NJ], const double v[SR_NJ])
{
    sr_set_state(r, x, v, x + SR_NQ, v + SR_NQ);
}

static void rp_get(const sr_robot_t *r, double x[SR_NJ], double v[SR_NJ])
{
    sr_get_state(r, x, v, x + SR_NQ, v + SR_NQ);
}

/* Accelerations at (x, v) under f, as arm_probe.c: K steps of h from a
 * consistent state, a cubic least-squares fit of the rates after the ERP
 * transient, Richardson-combined over h and h/2 (see arm_probe.c for why a
 * single step lacks the constraints' velocity-product terms). */
static void rp_fit(sr_robot_t *r, const double x[SR_NJ], const double v[SR_NJ],
                   const double f[SR_NJ], double h, double a_out[SR_NJ])
{
    enum { K = 400, K0 = 100, P = 4 };
    static double vs[K + 1][SR_NJ];
    rp_set(r, x, v);
    sr_set_extra(r, f);
    for (int k = 1; k <= K; k++) {
        double xx[SR_NJ];
        sr_step(r, h);
        rp_get(r, xx, vs[k]);
    }
    for (int i = 0; i < SR_NJ; i++) {
        double N[P][P] = {{0}}, rr[P] = {0};
        for (int k = K0; k <= K; k++) {
            double s = (double)k / K, pw[P] = {1, s, s * s, s * s * s};
            for (int u = 0; u < P; u++) {
                rr[u] += pw[u] * vs[k][i];
                for (int w = 0; w < P; w++)
                    N[u][w] += pw[u] * pw[w];
            }
        }
        for (int c = 0; c < P; c++)
            for (int q = c + 1; q < P; q++) {
                double g = N[q][c] / N[c][c];
                for (int w = c; w < P; w++)
                    N[q][w] -= g * N[c][w];
                rr[q] -= g * rr[c];
            }
        double sol[P];
        for (int c = P - 1; c >= 0; c--) {
            double s = rr[c];
            for (int w = c + 1; w < P; w++)
                s -= N[c][w] * sol[w];
            sol[c] = s / N[c][c];
        }
        a_out[i] = sol[1] / (K * h);
    }
}

/* Generalised forces holding the robot at rest at x: the response to f is
 * affine, a(f) = a0 + Minv f; one long step per column (arm_probe.c). */
static void rp_gravity(sr_robot_t *r, const double x[SR_NJ], double h, double g[SR_NJ])
{
    double zero[SR_NJ] = {0}, a0[SR_NJ], M[SR_NJ][SR_NJ + 1], xx[SR_NJ], v1[SR_NJ];
    rp_set(r, x, zero);
    sr_set_extra(r, zero);
    sr_step(r, h);
    rp_get(r, xx, v1);
    for (int i = 0; i < SR_NJ; i++)
        a0[i] = v1[i] / h;
    for (int c = 0; c < SR_NJ; c++) {
        double t[SR_NJ] = {0};
        t[c] = 1.0;
        rp_set(r, x, zero);
        sr_set_extra(r, t);
        sr_step(r, h);
        rp_get(r, xx, v1);
        for (int q = 0; q < SR_NJ; q++)
            M[q][c] = v1[q] / h - a0[q];
    }
    for (int q = 0; q < SR_NJ; q++)
        M[q][SR_NJ] = -a0[q];
    for (int c = 0; c < SR_NJ; c++) {
        int piv = c;
        for (int q = c + 1; q < SR_NJ; q++)
            if (fabs(M[q][c]) > fabs(M[piv][c]))
                piv = q;
        for (int w = 0; w <= SR_NJ; w++) {
            double t = M[c][w];
            M[c][w] = M[piv][w];
            M[piv][w] = t;
        }
        for (int q = 0; q < SR_NJ; q++)
            if (q != c) {
                double k = M[q][c] / M[c][c];
                for (int w = c; w <= SR_NJ; w++)
                    M[q][w] -= k * M[c][w];
            }
    }
    for (int q = 0; q < SR_NJ; q++)
        g[q] = M[q][SR_NJ] / M[q][q];
    sr_set_extra(r, zero);
}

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
    rp_print("x", x, SR_NJ, ", ");
    rp_print("load_p", lp, 3, ", ");
    rp_print("load_q", lq, 4, ", ");
    rp_print("grip_p", gp, 3, ", ");
    rp_print("grip_q", gq, 4, ", ");
    hal_can_frame_t g;
    struct hil_dbc_robot_grip_sense_t gs = {0};
    if (pm_service_robot_ops.sense(r, HIL_DBC_SIM_HELLO_NODE_KIND_ROBOT_CHOICE, SR_ROBOT_NODE, t,
                                   0, &g, 1) == 1)
        hil_dbc_robot_grip_sense_unpack(&gs, g.data, g.dlc);
    printf("\"gap_m\": %.9g, \"grabbed\": %d, \"sense\": {\"gap_um\": %u, "
           "\"magnet_power\": %u, \"grabbed\": %u}}",
           sr_gap(r), sr_grabbed(r), gs.gap_um, gs.magnet_power, gs.grabbed);
}

int main(int argc, char **argv)
{
    cli_set_prog("robot_probe");
    const char *params = "plant/params/service_robot.params";
    const char *opts[RP_MAX_OPTS];
    int n_opts = 0;
    const char *cmd = NULL;
    double q[SR_NQ] = {0}, qd[SR_NQ] = {0}, p[2] = {0, 0}, pd[2] = {0, 0}, tau[SR_NJ] = {0};
    double to[SR_NJ] = {0}, magnet[2] = {-1, -1}, power_off_s = -1;
    double h = 5e-6, seconds = 1.0, dt = 1e-3, move_s = 1.0;
    int h_given = 0, have_q = 0, have_to = 0, free_run = 0;
    long every = 10, tick = 0;
    for (int k = 1; k < argc; k++) {
        const char *a = argv[k];
        const char *v = k + 1 < argc ? argv[k + 1] : NULL;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            puts("usage: robot_probe [--params FILE] [--opt KEY=VALUE]... "
                 "{check|fk|gravity|accel|sense|sim} [--q Q] [--qd QD] [--p P] [--pd PD] "
                 "[--tau T] [--h H] [--dt DT] [--tick K] [--seconds S] [--every N] "
                 "[--magnet-s A,B] [--to Q8] [--move-s T]");
            return 0;
        }
        if (a[0] == '-' && a[1] == '-') {
            if (!v)
                cli_die("%s needs a value", a);
            k++;
            if (!strcmp(a, "--params"))
                params = v;
            else if (!strcmp(a, "--opt")) {
                if (n_opts >= RP_MAX_OPTS)
                    cli_die("too many --opt");
                opts[n_opts++] = v;
            } else if (!strcmp(a, "--q")) {
                rp_vec(a, v, q, SR_NQ);
                have_q = 1;
            } else if (!strcmp(a, "--qd"))
                rp_vec(a, v, qd, SR_NQ);
            else if (!strcmp(a, "--p"))
                rp_vec(a, v, p, 2);
            else if (!strcmp(a, "--pd"))
                rp_vec(a, v, pd, 2);
            else if (!strcmp(a, "--tau"))
                rp_vec(a, v, tau, SR_NJ);
            else if (!strcmp(a, "--to")) {
                rp_vec(a, v, to, SR_NJ);
                have_to = 1;
            } else if (!strcmp(a, "--power-off-s"))
                power_off_s = rp_num(a, v, -1e-300);
            else if (!strcmp(a, "--free"))
                free_run = (int)rp_num(a, v, -0.5) != 0;
            else if (!strcmp(a, "--magnet-s"))
                rp_vec(a, v, magnet, 2);
            else if (!strcmp(a, "--h")) {
                h = rp_num(a, v, 0);
                h_given = 1;
            } else if (!strcmp(a, "--dt"))
                dt = rp_num(a, v, 0);
            else if (!strcmp(a, "--seconds"))
                seconds = rp_num(a, v, 0);
            else if (!strcmp(a, "--move-s"))
                move_s = rp_num(a, v, 0);
            else if (!strcmp(a, "--every"))
                every = (long)rp_num(a, v, 0.5);
            else if (!strcmp(a, "--tick"))
                tick = (long)rp_num(a, v, -0.5);
            else
                cli_die("unknown option %s", a);
        } else if (!cmd) {
            cmd = a;
        } else {
            cli_die("unexpected argument %s", a);
        }
    }
    if (!cmd)
        cli_die("no command (check, fk, gravity, accel, sense, sim)");
    static pp_file_t pf;
    char err[512];
    if (pp_load(&pf, params, err, sizeof(err)) != 0)
        cli_die("%s", err);
    sr_robot_t *r = NULL;
    if (sr_create(&pf, opts, n_opts, &r, err, sizeof(err)) != 0)
        cli_die("%s", err);
    double x[SR_NJ], v[SR_NJ];
    memcpy(x, q, sizeof(q));
    memcpy(x + SR_NQ, p, sizeof(p));
    memcpy(v, qd, sizeof(qd));
    memcpy(v + SR_NQ, pd, sizeof(pd));

    if (!strcmp(cmd, "check")) {
        double A[SR_NJ], lp[3], lq[4], x0[SR_NJ], v0[SR_NJ];
        sr_armature(r, A);
        rp_get(r, x0, v0);
        sr_load_pose(r, lp, lq);
        printf("{");
        rp_print("armature", A, SR_NJ, ", ");
        rp_print("x0", x0, SR_NJ, ", ");
        rp_print("load_p", lp, 3, ", ");
        rp_print("load_q", lq, 4, ", ");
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
        rp_print("p_m", gp, 3, ", ");
        rp_print("quat_wxyz", gq, 4, "}\n");
    } else if (!strcmp(cmd, "gravity")) {
        double g[SR_NJ];
        rp_gravity(r, x, h_given ? h : 1e-2, g);
        printf("{");
        rp_print("tau", g, SR_NJ, "}\n");
    } else if (!strcmp(cmd, "accel")) {
        double a1[SR_NJ], a2[SR_NJ], a[SR_NJ];
        rp_fit(r, x, v, tau, h, a1);
        rp_fit(r, x, v, tau, h / 2, a2);
        for (int i = 0; i < SR_NJ; i++)
            a[i] = 2 * a2[i] - a1[i];
        printf("{");
        rp_print("qdd", a, SR_NJ, "}\n");
    } else if (!strcmp(cmd, "sense")) {
        if (have_q)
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
        if (!have_to)
            memcpy(to, start, sizeof(to));
        long steps = lround(seconds / dt);
        printf("{\"rows\": [");
        rp_sim_row(r, 0.0, 1);
        for (long k = 0; k < steps; k++) {
            double t = (double)k * dt;
            /* smooth start and stop (3 s^2 - 2 s^3): bounded accelerations */
            double sp = move_s > 0 ? fmin(t / move_s, 1.0) : 1.0;
            double u = sp * sp * (3 - 2 * sp);
            for (int i = 0; i < SR_NJ; i++)
                tgt[i] = start[i] + u * (to[i] - start[i]);
            sr_set_servo(r, tgt, free_run ? 0.0 : 0.02);
            rp_grip_cmd(r, t >= magnet[0] && t < magnet[1]);
            rp_env_t ectx = {t, power_off_s};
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
