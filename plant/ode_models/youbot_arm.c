/*
 * youbot_arm.c - ODE model of the KUKA youBot arm ([youBot-paper] appendix A).
 *
 * Bodies: link 1..5 (the gripper and an optional payload are merged into
 * link 5's body: they are rigidly attached, and merging avoids a fixed joint,
 * which ODE documents as a poor substitute). The base is the static world.
 * Per joint: a hinge (with the Table 2 stops), an angular motor row that
 * carries the reflected rotor inertia and viscous friction implicitly, and an
 * angular motor row for Coulomb friction (ODE's usual dry-friction trick).
 * Frames, units and the reasons: docs/plant.md "Arm model".
 */
#include "youbot_arm.h"
#include "joint_io.h"
#include "fmt_fixed.h"
#include "m3.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <ode/ode.h>

#include "hil_dbc.h"
#include "hil_dbc_scale.h"

#define YA_PI 3.14159265358979323846
#define YA_HIST 128              /* encoder delay ring (ticks of 1 step) */
#define YA_FMAX_REPLAY 1.0e6     /* N*m: velocity motor strong enough to be "exact" */
#define YA_ARMATURE_FMAX 1.0e6   /* N*m: the inertia row never saturates */
#define YA_EFF_V_EPS 1.0e-3      /* rad/s: below this the gear counts as driving */

typedef struct ya_joint {
    double t_m[3];        /* translation in the parent frame */
    double rxyz_rad[3];   /* fixed rotation Rx*Ry*Rz after the translation */
    double lo_rad, hi_rad;
    double ratio, eta, kt_NmA, r_ohm, l_H, poles, ticks_per_rev, dir;
    double j_rotor_kgm2, visc_Nms, coul_Nm;
    double armature_kgm2; /* ratio^2 * j_rotor */
} ya_joint_t;

typedef struct ya_inertia {
    double m_kg;
    double c_m[3];      /* centre of mass in the link frame */
    double i_kgm2[6];   /* xx yy zz xy xz yz about the centre of mass, link axes */
} ya_inertia_t;

typedef struct ya_replay {
    int n;
    double *t_s;
    double (*qd)[YA_N];
} ya_replay_t;

struct ya_arm {
    ya_joint_t j[YA_N];
    ya_inertia_t link[YA_N];
    ya_inertia_t grip, payload;
    double grip_t_m[3], grip_rxyz_rad[3];
    double g_ms2, erp, cfm, stop_erp, stop_cfm;
    double supply_V, temp_C;
    double drive_timeout_s;  /* [board] drive_timeout: bridge off without JOINT_DRIVE */
    int friction;
    int stops;
    double payload_kg;
    ya_replay_t replay;
    int noise_ticks, delay_ticks;
    uint64_t rng;
    double q0[YA_N];
    double start_q[YA_N], start_qd[YA_N]; /* last ya_set_state */

    double c5_m[3]; /* merged link-5 centre of mass in the link-5 frame */
    dWorldID world;
    dBodyID body[YA_N];
    dJointID hinge[YA_N], inertia_row[YA_N], coulomb_row[YA_N];
    jio_drive_t drive[YA_N]; /* last JOINT_DRIVE (winding current commanded), its node */
    double i_eff_A[YA_N];    /* current that flowed in the last step (phase fault, timeout) */
    double phase_gain[YA_N]; /* phase U path gain: 1 intact, 0 open (actuator_loss) */
    uint64_t io_rejected;    /* JOINT_DRIVE naming another joint than its port's */
    double extra_Nm[YA_N];
    double tau_motor_Nm[YA_N];
    double q_unwrapped[YA_N], q_last_raw[YA_N];
    double t_s;
    double hist_q[YA_HIST][YA_N], hist_qd[YA_HIST][YA_N];
    unsigned long hist_n;
};

/* ---------- small linear algebra (row-major 3x3) ---------- */

static void ya_rot(int axis, double a, double r[9])
{
    double c = cos(a), s = sin(a);
    memset(r, 0, 9 * sizeof(double));
    if (axis == 0) {
        r[0] = 1; r[4] = c; r[5] = -s; r[7] = s; r[8] = c;
    } else if (axis == 1) {
        r[0] = c; r[2] = s; r[4] = 1; r[6] = -s; r[8] = c;
    } else {
        r[0] = c; r[1] = -s; r[3] = s; r[4] = c; r[8] = 1;
    }
}

static void ya_rxyz(const double rxyz[3], double r[9])
{
    double a[9], b[9], c[9];
    ya_rot(0, rxyz[0], a);
    ya_rot(1, rxyz[1], b);
    ya_rot(2, rxyz[2], c);
    m3_mul(a, b, r);
    m3_mul(r, c, r);
}

/* ---------- parameters ---------- */

static int ya_get(const pp_file_t *pf, const char *sec, const char *key, const char *unit,
                  double scale, double *out, char *err, size_t n)
{
    double v;
    int rc = pp_get(pf, sec, key, unit, &v, err, n);
    if (rc)
        return -EINVAL;
    *out = v * scale;
    return 0;
}

static int ya_positive(const pp_file_t *pf, const char *sec, const char *key, double v,
                       char *err, size_t n)
{
    if (!(v > 0))
        return pp_error(pf, sec, key, err, n, "must be > 0 (got %g)", v);
    return 0;
}

/** Read mass, centre of mass and inertia; check the inertia is positive
 *  definite (Sylvester) and physically realisable (triangle inequality of the
 *  principal moments), as ODE's dMassCheck would otherwise abort. */
static int ya_read_inertia(const pp_file_t *pf, const char *sec, ya_inertia_t *in, char *err,
                           size_t n)
{
    static const char *const ck[3] = {"com_x", "com_y", "com_z"};
    static const char *const ik[6] = {"ixx", "iyy", "izz", "ixy", "ixz", "iyz"};
    if (ya_get(pf, sec, "mass", "kg", 1.0, &in->m_kg, err, n))
        return -EINVAL;
    if (ya_positive(pf, sec, "mass", in->m_kg, err, n))
        return -EINVAL;
    for (int k = 0; k < 3; k++)
        if (ya_get(pf, sec, ck[k], "cm", 0.01, &in->c_m[k], err, n))
            return -EINVAL;
    for (int k = 0; k < 6; k++)
        if (ya_get(pf, sec, ik[k], "kg*cm^2", 1e-4, &in->i_kgm2[k], err, n))
            return -EINVAL;
    const double *I = in->i_kgm2;
    double xx = I[0], yy = I[1], zz = I[2], xy = I[3], xz = I[4], yz = I[5];
    double d2 = xx * yy - xy * xy;
    double d3 = xx * (yy * zz - yz * yz) - xy * (xy * zz - yz * xz) + xz * (xy * yz - yy * xz);
    if (!(xx > 0) || !(d2 > 0) || !(d3 > 0))
        return pp_error(pf, sec, "ixx", err, n,
                        "inertia tensor [%s] is not positive definite", sec);
    if (xy == 0 && xz == 0 && yz == 0 &&
        (xx + yy < zz * (1 - 1e-9) || yy + zz < xx * (1 - 1e-9) || xx + zz < yy * (1 - 1e-9)))
        return pp_error(pf, sec, "ixx", err, n,
                        "inertia tensor [%s] violates the triangle inequality", sec);
    return 0;
}

static int ya_read_frame(const pp_file_t *pf, const char *sec, double t_m[3], double r_rad[3],
                         char *err, size_t n)
{
    static const char *const tk[3] = {"x", "y", "z"};
    static const char *const rk[3] = {"rx", "ry", "rz"};
    for (int k = 0; k < 3; k++) {
        if (ya_get(pf, sec, tk[k], "cm", 0.01, &t_m[k], err, n))
            return -EINVAL;
        if (ya_get(pf, sec, rk[k], "deg", YA_PI / 180.0, &r_rad[k], err, n))
            return -EINVAL;
    }
    return 0;
}

static int ya_read_params(ya_arm_t *a, const pp_file_t *pf, char *err, size_t n)
{
    static const char *const parent[YA_N + 1] = {"base", "joint1", "joint2", "joint3",
                                                 "joint4", "joint5"};
    if (ya_get(pf, "solver", "gravity", "m/s^2", 1.0, &a->g_ms2, err, n) ||
        ya_get(pf, "solver", "erp", "-", 1.0, &a->erp, err, n) ||
        ya_get(pf, "solver", "cfm", "-", 1.0, &a->cfm, err, n) ||
        ya_get(pf, "solver", "stop_erp", "-", 1.0, &a->stop_erp, err, n) ||
        ya_get(pf, "solver", "stop_cfm", "-", 1.0, &a->stop_cfm, err, n) ||
        ya_get(pf, "supply", "voltage", "V", 1.0, &a->supply_V, err, n) ||
        ya_get(pf, "supply", "temperature", "degC", 1.0, &a->temp_C, err, n) ||
        ya_get(pf, "board", "drive_timeout", "ms", 1e-3, &a->drive_timeout_s, err, n))
        return -EINVAL;
    if (ya_positive(pf, "board", "drive_timeout", a->drive_timeout_s, err, n))
        return -EINVAL;
    if (a->erp < 0 || a->erp > 1)
        return pp_error(pf, "solver", "erp", err, n, "must be in [0, 1]");
    if (a->stop_erp < 0 || a->stop_erp > 1)
        return pp_error(pf, "solver", "stop_erp", err, n, "must be in [0, 1]");
    if (a->cfm < 0)
        return pp_error(pf, "solver", "cfm", err, n, "must be >= 0");
    if (a->stop_cfm < 0)
        return pp_error(pf, "solver", "stop_cfm", err, n, "must be >= 0");
    for (int i = 0; i < YA_N; i++) {
        char js[16], ls[16];
        snprintf(js, sizeof(js), "joint%d", i + 1);
        snprintf(ls, sizeof(ls), "link%d", i + 1);
        ya_joint_t *j = &a->j[i];
        const char *par = NULL;
        if (pp_get_text(pf, js, "parent", &par, err, n))
            return -EINVAL;
        if (strcmp(par, parent[i]) != 0)
            return pp_error(pf, js, "parent", err, n,
                            "must be '%s' (the arm is a serial chain)", parent[i]);
        if (ya_read_frame(pf, js, j->t_m, j->rxyz_rad, err, n) ||
            ya_get(pf, js, "lo", "deg", YA_PI / 180.0, &j->lo_rad, err, n) ||
            ya_get(pf, js, "hi", "deg", YA_PI / 180.0, &j->hi_rad, err, n) ||
            ya_get(pf, js, "gear_ratio", "-", 1.0, &j->ratio, err, n) ||
            ya_get(pf, js, "gear_efficiency", "-", 1.0, &j->eta, err, n) ||
            ya_get(pf, js, "kt", "N*m/A", 1.0, &j->kt_NmA, err, n) ||
            ya_get(pf, js, "resistance", "ohm", 1.0, &j->r_ohm, err, n) ||
            ya_get(pf, js, "inductance", "mH", 1e-3, &j->l_H, err, n) ||
            ya_get(pf, js, "poles", "-", 1.0, &j->poles, err, n) ||
            ya_get(pf, js, "encoder_ticks", "tick/rev", 1.0, &j->ticks_per_rev, err, n) ||
            ya_get(pf, js, "direction", "-", 1.0, &j->dir, err, n) ||
            ya_get(pf, js, "rotor_inertia", "g*cm^2", 1e-7, &j->j_rotor_kgm2, err, n) ||
            ya_get(pf, js, "viscous", "N*m*s/rad", 1.0, &j->visc_Nms, err, n) ||
            ya_get(pf, js, "coulomb", "N*m", 1.0, &j->coul_Nm, err, n))
            return -EINVAL;
        /* ODE hinge stops are only valid inside (-pi, pi) (the hinge angle
         * wraps there); the youBot's ranges all are. */
        if (!(j->lo_rad > -YA_PI && j->lo_rad < j->hi_rad && j->hi_rad < YA_PI))
            return pp_error(pf, js, "lo", err, n,
                            "joint range must satisfy -180 < lo < hi < 180 deg");
        if (ya_positive(pf, js, "gear_ratio", j->ratio, err, n) ||
            ya_positive(pf, js, "kt", j->kt_NmA, err, n) ||
            ya_positive(pf, js, "resistance", j->r_ohm, err, n) ||
            ya_positive(pf, js, "inductance", j->l_H, err, n) ||
            ya_positive(pf, js, "encoder_ticks", j->ticks_per_rev, err, n))
            return -EINVAL;
        if (!(j->eta > 0 && j->eta <= 1))
            return pp_error(pf, js, "gear_efficiency", err, n, "must be in (0, 1]");
        if (j->dir != 1 && j->dir != -1)
            return pp_error(pf, js, "direction", err, n, "must be 1 or -1");
        if (!(j->poles >= 2) || fmod(j->poles, 2) != 0)
            return pp_error(pf, js, "poles", err, n, "must be an even number >= 2");
        if (j->j_rotor_kgm2 < 0)
            return pp_error(pf, js, "rotor_inertia", err, n, "must be >= 0");
        if (j->visc_Nms < 0)
            return pp_error(pf, js, "viscous", err, n, "must be >= 0");
        if (j->coul_Nm < 0)
            return pp_error(pf, js, "coulomb", err, n, "must be >= 0");
        j->armature_kgm2 = j->ratio * j->ratio * j->j_rotor_kgm2;
        if (ya_read_inertia(pf, ls, &a->link[i], err, n))
            return -EINVAL;
    }
    const char *gp = NULL;
    if (pp_get_text(pf, "gripper", "parent", &gp, err, n))
        return -EINVAL;
    if (strcmp(gp, "joint5") != 0)
        return pp_error(pf, "gripper", "parent", err, n, "must be 'joint5'");
    if (ya_read_frame(pf, "gripper", a->grip_t_m, a->grip_rxyz_rad, err, n) ||
        ya_read_inertia(pf, "gripper", &a->grip, err, n))
        return -EINVAL;
    double pm, pmax;
    if (ya_get(pf, "payload", "mass", "kg", 1.0, &pm, err, n) ||
        ya_get(pf, "payload", "max_mass", "kg", 1.0, &pmax, err, n) ||
        ya_get(pf, "payload", "com_x", "cm", 0.01, &a->payload.c_m[0], err, n) ||
        ya_get(pf, "payload", "com_y", "cm", 0.01, &a->payload.c_m[1], err, n) ||
        ya_get(pf, "payload", "com_z", "cm", 0.01, &a->payload.c_m[2], err, n))
        return -EINVAL;
    if (pm < 0 || pm > pmax)
        return pp_error(pf, "payload", "mass", err, n, "must be in [0, max_mass = %g kg]", pmax);
    a->payload.m_kg = pm;
    a->payload_kg = pm;
    return 0;
}

/* ---------- replay trace ---------- */

static int ya_load_replay(ya_replay_t *r, const char *path, char *err, size_t n)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        snprintf(err, n, "option replay=%s: cannot open: %s", path, strerror(errno));
        return -EINVAL;
    }
    int cap = 0, lineno = 0, rc = 0;
    char line[512];
    while (fgets(line, sizeof(line), f)) {
        lineno++;
        char *s = line;
        while (*s == ' ' || *s == '\t')
            s++;
        if (*s == '#' || *s == '\n' || *s == '\r' || *s == '\0')
            continue;
        if (r->n == 0 && strncmp(s, "t_s", 3) == 0)
            continue; /* header line */
        double v[1 + YA_N];
        char *p = s, *end;
        int k;
        for (k = 0; k < 1 + YA_N; k++) {
            v[k] = strtod(p, &end);
            if (end == p || !isfinite(v[k]))
                break;
            p = end;
            while (*p == ' ' || *p == '\t')
                p++;
            if (k < YA_N) {
                if (*p != ',')
                    break;
                p++;
            }
        }
        while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n')
            p++;
        if (k != 1 + YA_N || *p != '\0') {
            snprintf(err, n, "%s:%d: expected 't_s,qd1,qd2,qd3,qd4,qd5' (s, rad/s)", path,
                     lineno);
            rc = -EINVAL;
            break;
        }
        if (r->n > 0 && !(v[0] > r->t_s[r->n - 1])) {
            snprintf(err, n, "%s:%d: time must increase", path, lineno);
            rc = -EINVAL;
            break;
        }
        if (r->n == cap) {
            cap = cap ? cap * 2 : 1024;
            double *nt = realloc(r->t_s, (size_t)cap * sizeof(double));
            double(*nq)[YA_N] = nt ? realloc(r->qd, (size_t)cap * sizeof(*r->qd)) : NULL;
            if (nt)
                r->t_s = nt;
            if (!nt || !nq) {
                snprintf(err, n, "%s: out of memory", path);
                rc = -EINVAL;
                break;
            }
            r->qd = nq;
        }
        r->t_s[r->n] = v[0];
        memcpy(r->qd[r->n], &v[1], sizeof(r->qd[0]));
        r->n++;
    }
    fclose(f);
    if (!rc && r->n == 0) {
        snprintf(err, n, "%s: replay trace has no samples", path);
        rc = -EINVAL;
    }
    return rc;
}

/** Trace velocity at t (linear interpolation; 0 before the first and after
 *  the last sample: the joints are at rest outside the trace). */
static double ya_replay_at(const ya_replay_t *r, int j, double t)
{
    if (t < r->t_s[0] || t > r->t_s[r->n - 1])
        return 0.0;
    int lo = 0, hi = r->n - 1;
    while (hi - lo > 1) {
        int mid = (lo + hi) / 2;
        if (r->t_s[mid] <= t)
            lo = mid;
        else
            hi = mid;
    }
    if (hi == lo)
        return r->qd[lo][j];
    double u = (t - r->t_s[lo]) / (r->t_s[hi] - r->t_s[lo]);
    return r->qd[lo][j] + u * (r->qd[hi][j] - r->qd[lo][j]);
}

/* ---------- options ---------- */

static int ya_parse_options(ya_arm_t *a, const char *const *opt, int n_opt, char *err,
                            size_t n)
{
    for (int k = 0; k < n_opt; k++) {
        const char *o = opt[k];
        const char *eq = strchr(o, '=');
        if (!eq) {
            snprintf(err, n, "option '%s': expected key=value", o);
            return -EINVAL;
        }
        size_t kl = (size_t)(eq - o);
        const char *v = eq + 1;
        char *end = NULL;
#define YA_IS(name) (kl == strlen(name) && strncmp(o, name, kl) == 0)
        if (YA_IS("friction")) {
            if (!strcmp(v, "on"))
                a->friction = 1;
            else if (!strcmp(v, "off"))
                a->friction = 0;
            else {
                snprintf(err, n, "option friction=%s: expected on or off", v);
                return -EINVAL;
            }
        } else if (YA_IS("stops")) {
            /* validation only: lets the energy test swing freely */
            if (!strcmp(v, "on"))
                a->stops = 1;
            else if (!strcmp(v, "off"))
                a->stops = 0;
            else {
                snprintf(err, n, "option stops=%s: expected on or off", v);
                return -EINVAL;
            }
        } else if (YA_IS("payload_kg")) {
            double m = strtod(v, &end);
            if (end == v || *end || !(m >= 0)) {
                snprintf(err, n, "option payload_kg=%s: expected a mass >= 0 in kg", v);
                return -EINVAL;
            }
            a->payload_kg = m;
        } else if (YA_IS("replay")) {
            if (ya_load_replay(&a->replay, v, err, n))
                return -EINVAL;
        } else if (YA_IS("encoder_noise_ticks") || YA_IS("encoder_delay_ticks") ||
                   YA_IS("seed")) {
            long x = strtol(v, &end, 10);
            if (end == v || *end || x < 0 ||
                (YA_IS("encoder_delay_ticks") && x >= YA_HIST) || x > 1000000000L) {
                snprintf(err, n, "option %.*s=%s: expected an integer in 0..%d", (int)kl, o, v,
                         YA_IS("encoder_delay_ticks") ? YA_HIST - 1 : 1000000000);
                return -EINVAL;
            }
            if (YA_IS("seed"))
                a->rng = (uint64_t)x * 0x9E3779B97F4A7C15ull + 1u;
            else if (YA_IS("encoder_noise_ticks"))
                a->noise_ticks = (int)x;
            else
                a->delay_ticks = (int)x;
        } else if (YA_IS("drive_timeout_ms")) {
            if (jio_drive_timeout_option(v, &a->drive_timeout_s, err, n))
                return -EINVAL;
        } else if (YA_IS("q0")) {
            const char *p = v;
            for (int i = 0; i < YA_N; i++) {
                a->q0[i] = strtod(p, &end);
                if (end == p || (i < YA_N - 1 && *end != ',') || (i == YA_N - 1 && *end)) {
                    snprintf(err, n, "option q0=%s: expected 5 comma-separated angles in rad",
                             v);
                    return -EINVAL;
                }
                p = end + 1;
            }
        } else {
            snprintf(err, n,
                     "option '%.*s': unknown (known: friction, stops, payload_kg, replay, "
                     "encoder_noise_ticks, encoder_delay_ticks, seed, q0, drive_timeout_ms)",
                     (int)kl, o);
            return -EINVAL;
        }
#undef YA_IS
    }
    return 0;
}

/* ---------- kinematics and ODE set-up ---------- */

/** World pose of each link frame (origin p, rotation R) at q. */
static void ya_fk(const ya_arm_t *a, const double q[YA_N], double p[YA_N][3], double R[YA_N][9])
{
    double Rp[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1}, pp[3] = {0, 0, 0};
    for (int i = 0; i < YA_N; i++) {
        double t[3], Rf[9], Rq[9];
        m3_mulv(Rp, a->j[i].t_m, t);
        for (int k = 0; k < 3; k++)
            p[i][k] = pp[k] + t[k];
        ya_rxyz(a->j[i].rxyz_rad, Rf);
        ya_rot(2, q[i], Rq);
        m3_mul(Rp, Rf, R[i]);
        m3_mul(R[i], Rq, R[i]);
        memcpy(Rp, R[i], sizeof(Rp));
        memcpy(pp, p[i], sizeof(pp));
    }
}

static void ya_com_local(const ya_arm_t *a, int i, double c[3])
{
    if (i == YA_N - 1)
        memcpy(c, a->c5_m, 3 * sizeof(double));
    else
        memcpy(c, a->link[i].c_m, 3 * sizeof(double));
}

void ya_set_state(ya_arm_t *a, const double q[YA_N], const double qd[YA_N])
{
    double p[YA_N][3], R[YA_N][9];
    ya_fk(a, q, p, R);
    double w[3] = {0, 0, 0}, vo[3] = {0, 0, 0}, po[3] = {0, 0, 0};
    for (int i = 0; i < YA_N; i++) {
        /* origin velocity of frame i from the parent's motion */
        double d[3] = {p[i][0] - po[0], p[i][1] - po[1], p[i][2] - po[2]}, wxd[3];
        m3_cross(w, d, wxd);
        for (int k = 0; k < 3; k++)
            vo[k] += wxd[k];
        for (int k = 0; k < 3; k++)
            w[k] += qd[i] * R[i][k * 3 + 2];
        double cl[3], cw[3], wxc[3];
        ya_com_local(a, i, cl);
        m3_mulv(R[i], cl, cw);
        m3_cross(w, cw, wxc);
        dMatrix3 M;
        for (int r = 0; r < 3; r++) {
            for (int c = 0; c < 3; c++)
                M[r * 4 + c] = R[i][r * 3 + c];
            M[r * 4 + 3] = 0;
        }
        dBodySetPosition(a->body[i], p[i][0] + cw[0], p[i][1] + cw[1], p[i][2] + cw[2]);
        dBodySetRotation(a->body[i], M);
        dBodySetLinearVel(a->body[i], vo[0] + wxc[0], vo[1] + wxc[1], vo[2] + wxc[2]);
        dBodySetAngularVel(a->body[i], w[0], w[1], w[2]);
        memcpy(po, p[i], sizeof(po));
        a->q_unwrapped[i] = q[i];
        a->start_q[i] = q[i];
        a->start_qd[i] = qd[i];
    }
    for (int i = 0; i < YA_N; i++)
        if (a->hinge[i])
            a->q_last_raw[i] = dJointGetHingeAngle(a->hinge[i]);
    a->hist_n = 0;
}

static void ya_set_mass(const ya_inertia_t *in, const double shift_m[3], dMass *m)
{
    const double *I = in->i_kgm2;
    dMassSetParameters(m, in->m_kg, 0, 0, 0, I[0], I[1], I[2], I[3], I[4], I[5]);
    dMassTranslate(m, in->c_m[0] - shift_m[0], in->c_m[1] - shift_m[1],
                   in->c_m[2] - shift_m[2]);
}

static int ya_build(ya_arm_t *a)
{
    a->world = dWorldCreate();
    dWorldSetGravity(a->world, 0, 0, -a->g_ms2);
    dWorldSetERP(a->world, a->erp);
    dWorldSetCFM(a->world, a->cfm);
    /* link 5 + gripper (+ payload) as one rigid body, in the link-5 frame */
    dMass m5, mg, mp;
    double zero[3] = {0, 0, 0};
    ya_set_mass(&a->link[YA_N - 1], zero, &m5);
    {
        double Rg[9];
        ya_rxyz(a->grip_rxyz_rad, Rg);
        ya_set_mass(&a->grip, zero, &mg);
        dMatrix3 M;
        for (int r = 0; r < 3; r++) {
            for (int c = 0; c < 3; c++)
                M[r * 4 + c] = Rg[r * 3 + c];
            M[r * 4 + 3] = 0;
        }
        dMassRotate(&mg, M);
        dMassTranslate(&mg, a->grip_t_m[0], a->grip_t_m[1], a->grip_t_m[2]);
        dMassAdd(&m5, &mg);
        if (a->payload_kg > 0) {
            /* point mass at the payload point of the gripper frame */
            double cp[3];
            m3_mulv(Rg, a->payload.c_m, cp);
            dMassSetZero(&mp);
            mp.mass = a->payload_kg;
            dMassTranslate(&mp, a->grip_t_m[0] + cp[0], a->grip_t_m[1] + cp[1],
                           a->grip_t_m[2] + cp[2]);
            /* dMassTranslate on zero inertia gives the point-mass tensor */
            dMassAdd(&m5, &mp);
        }
        for (int k = 0; k < 3; k++)
            a->c5_m[k] = m5.c[k];
        dMassTranslate(&m5, -m5.c[0], -m5.c[1], -m5.c[2]);
    }
    for (int i = 0; i < YA_N; i++) {
        a->body[i] = dBodyCreate(a->world);
        dMass m;
        if (i == YA_N - 1)
            m = m5;
        else
            ya_set_mass(&a->link[i], a->link[i].c_m, &m);
        dBodySetMass(a->body[i], &m);
        dBodySetGyroscopicMode(a->body[i], 1);
    }
    /* bodies at q = 0: the hinge angle reference is the creation pose */
    double q0[YA_N] = {0}, qd0[YA_N] = {0};
    double p[YA_N][3], R[YA_N][9];
    ya_fk(a, q0, p, R);
    for (int i = 0; i < YA_N; i++)
        a->hinge[i] = NULL;
    ya_set_state(a, q0, qd0); /* before joints exist: only places bodies */
    for (int i = 0; i < YA_N; i++) {
        dBodyID parent = i ? a->body[i - 1] : NULL;
        const double ax[3] = {R[i][2], R[i][5], R[i][8]};
        ya_joint_t *j = &a->j[i];
        /* body1 = child, body2 = parent: the hinge angle is then +q */
        a->hinge[i] = dJointCreateHinge(a->world, 0);
        dJointAttach(a->hinge[i], a->body[i], parent);
        dJointSetHingeAnchor(a->hinge[i], p[i][0], p[i][1], p[i][2]);
        dJointSetHingeAxis(a->hinge[i], ax[0], ax[1], ax[2]);
        if (a->replay.n == 0 && a->stops) {
            dJointSetHingeParam(a->hinge[i], dParamLoStop, j->lo_rad);
            dJointSetHingeParam(a->hinge[i], dParamHiStop, j->hi_rad);
            dJointSetHingeParam(a->hinge[i], dParamBounce, 0);
            dJointSetHingeParam(a->hinge[i], dParamStopERP, a->stop_erp);
            dJointSetHingeParam(a->hinge[i], dParamStopCFM, a->stop_cfm);
        }
        a->inertia_row[i] = dJointCreateAMotor(a->world, 0);
        dJointAttach(a->inertia_row[i], a->body[i], parent);
        dJointSetAMotorMode(a->inertia_row[i], dAMotorUser);
        dJointSetAMotorNumAxes(a->inertia_row[i], 1);
        dJointSetAMotorAxis(a->inertia_row[i], 0, 1, ax[0], ax[1], ax[2]);
        dJointSetAMotorParam(a->inertia_row[i], dParamFMax, 0);
        a->coulomb_row[i] = dJointCreateAMotor(a->world, 0);
        dJointAttach(a->coulomb_row[i], a->body[i], parent);
        dJointSetAMotorMode(a->coulomb_row[i], dAMotorUser);
        dJointSetAMotorNumAxes(a->coulomb_row[i], 1);
        dJointSetAMotorAxis(a->coulomb_row[i], 0, 1, ax[0], ax[1], ax[2]);
        dJointSetAMotorParam(a->coulomb_row[i], dParamFMax, 0);
        dJointSetAMotorParam(a->coulomb_row[i], dParamVel, 0);
        dJointSetAMotorParam(a->coulomb_row[i], dParamCFM, 1e-9);
    }
    ya_set_state(a, a->q0, qd0);
    return 0;
}

static int ya_ode_users;

int ya_create(const pp_file_t *params, const char *const *options, int n_options,
              ya_arm_t **out, char *err, size_t err_len)
{
    ya_arm_t *a = calloc(1, sizeof(*a));
    if (!a) {
        snprintf(err, err_len, "youbot_arm: out of memory");
        return -ENOMEM;
    }
    a->friction = 1;
    a->stops = 1;
    for (int i = 0; i < YA_N; i++) {
        a->phase_gain[i] = 1.0;
        a->drive[i].node = i + 1;
    }
    a->rng = 0x9E3779B97F4A7C15ull + 1u;
    if (ya_read_params(a, params, err, err_len) ||
        ya_parse_options(a, options, n_options, err, err_len)) {
        free(a->replay.t_s);
        free(a->replay.qd);
        free(a);
        return -EINVAL;
    }
    if (a->payload_kg > 0 && a->payload_kg > a->payload.m_kg) {
        double pmax = 0;
        char e2[8];
        pp_get(params, "payload", "max_mass", "kg", &pmax, e2, sizeof(e2));
        if (a->payload_kg > pmax) {
            snprintf(err, err_len, "option payload_kg=%g: above the arm's payload %g kg",
                     a->payload_kg, pmax);
            free(a->replay.t_s);
            free(a->replay.qd);
            free(a);
            return -EINVAL;
        }
    }
    for (int i = 0; i < YA_N; i++)
        if (a->q0[i] < a->j[i].lo_rad || a->q0[i] > a->j[i].hi_rad) {
            snprintf(err, err_len, "option q0: joint %d angle %g rad outside its range", i + 1,
                     a->q0[i]);
            free(a->replay.t_s);
            free(a->replay.qd);
            free(a);
            return -EINVAL;
        }
    if (ya_ode_users++ == 0)
        dInitODE2(0);
    ya_build(a);
    *out = a;
    return 0;
}

void ya_destroy(ya_arm_t *a)
{
    if (!a)
        return;
    dWorldDestroy(a->world);
    if (--ya_ode_users == 0)
        dCloseODE();
    free(a->replay.t_s);
    free(a->replay.qd);
    free(a);
}

void ya_get_state(const ya_arm_t *a, double q[YA_N], double qd[YA_N])
{
    for (int i = 0; i < YA_N; i++) {
        q[i] = a->q_unwrapped[i];
        qd[i] = dJointGetHingeAngleRate(a->hinge[i]);
    }
}

void ya_set_current(ya_arm_t *a, int j, double i_A)
{
    if (j >= 0 && j < YA_N)
        a->drive[j].i_A = i_A;
}

void ya_set_extra_torque(ya_arm_t *a, const double tau[YA_N])
{
    memcpy(a->extra_Nm, tau, sizeof(a->extra_Nm));
}

/** Joint-side torque from winding current. The gear passes eta of the power
 *  when the motor drives the joint and needs 1/eta more resisting torque when
 *  the joint back-drives the motor (power flows load -> motor), i.e. gear
 *  friction always opposes motion (Modelica LossyGear's rule). Near rest
 *  (|qd| < 1e-3 rad/s) the driving case applies. */
static double ya_motor_joint_torque(const ya_joint_t *j, double i_A, double qd)
{
    double ideal = i_A * j->kt_NmA * j->ratio * j->dir;
    if (ideal * qd < 0 && fabs(qd) >= YA_EFF_V_EPS)
        return ideal / j->eta;
    return ideal * j->eta;
}

void ya_set_phase_gain(ya_arm_t *a, int j, double gain)
{
    if (j >= 0 && j < YA_N)
        a->phase_gain[j] = gain < 0 ? 0 : (gain > 1 ? 1 : gain);
}

void ya_winding_current(const ya_arm_t *a, double i_A[YA_N])
{
    memcpy(i_A, a->i_eff_A, sizeof(a->i_eff_A));
}

/** Measure of [0, x] (electrical rad) inside the sectors where phase U floats
 *  under six-step commutation: [60, 120) and [240, 300) deg, i.e. [pi/3, 2pi/3)
 *  of every half turn. */
static double ya_float_measure(double x)
{
    double k = floor(x / YA_PI);
    double r = x - k * YA_PI - YA_PI / 3.0;
    return k * (YA_PI / 3.0) + (r < 0 ? 0 : (r > YA_PI / 3.0 ? YA_PI / 3.0 : r));
}

/** Share of the commanded current that flows over a step with phase U's path
 *  at `gain` (0 = open phase). Six-step commutation drives two of the three
 *  phases per 60-deg sector; U is one of them in 4 of 6 sectors (there the
 *  current path through U has the gain), in the 2 others it floats and the
 *  V-W path is intact. Averaged over the electrical angle the rotor sweeps in
 *  the step (e0 -> e1), so a fast motor gets the mean (1 + 2 gain) / 3 and a
 *  motor at rest the value of its sector. */
static double ya_phase_share(double gain, double e0, double e1)
{
    if (gain >= 1.0)
        return 1.0;
    double lo = fmin(e0, e1), hi = fmax(e0, e1);
    double f_float;
    if (hi - lo < 1e-9) {
        double x = lo - floor(lo / YA_PI) * YA_PI;
        f_float = (x >= YA_PI / 3.0 && x < 2.0 * YA_PI / 3.0) ? 1.0 : 0.0;
    } else {
        f_float = (ya_float_measure(hi) - ya_float_measure(lo)) / (hi - lo);
    }
    return f_float + (1.0 - f_float) * gain;
}

int ya_step(ya_arm_t *a, double h)
{
    if (!(h > 0))
        return -EINVAL;
    for (int i = 0; i < YA_N; i++) {
        ya_joint_t *j = &a->j[i];
        double qd = dJointGetHingeAngleRate(a->hinge[i]);
        double i_cmd = jio_drive_current(&a->drive[i], a->drive_timeout_s, h);
        double pp = j->poles / 2.0 * j->dir * j->ratio;
        double e0 = pp * a->q_unwrapped[i];
        a->i_eff_A[i] = i_cmd * ya_phase_share(a->phase_gain[i], e0, e0 + pp * qd * h);
        double tau = ya_motor_joint_torque(j, a->i_eff_A[i], qd);
        a->tau_motor_Nm[i] = tau;
        if (a->replay.n) {
            /* System.Dummy: the joint follows the trace. The average of the
             * trace over [t, t+h] makes q(t) the trace's exact integral for
             * piecewise-linear traces (ODE integrates positions with v_{n+1}). */
            double v = 0.5 * (ya_replay_at(&a->replay, i, a->t_s) +
                              ya_replay_at(&a->replay, i, a->t_s + h));
            dJointSetHingeParam(a->hinge[i], dParamVel, v);
            dJointSetHingeParam(a->hinge[i], dParamFMax, YA_FMAX_REPLAY);
            dJointSetAMotorParam(a->inertia_row[i], dParamFMax, 0);
            dJointSetAMotorParam(a->coulomb_row[i], dParamFMax, 0);
            continue;
        }
        dJointAddHingeTorque(a->hinge[i], tau + a->extra_Nm[i]);
        /* Implicit rotor inertia A and viscous friction b in one motor row:
         * the row's force is (c - qd') / cfm (ODE: J v' = c - cfm * lambda),
         * we want -A (qd' - qd) / h - b qd', so 1/cfm = A/h + b and
         * c = cfm * A qd / h. */
        double A = j->armature_kgm2, b = a->friction ? j->visc_Nms : 0.0;
        if (A > 0 || b > 0) {
            double k = A / h + b;
            dJointSetAMotorParam(a->inertia_row[i], dParamCFM, 1.0 / k);
            dJointSetAMotorParam(a->inertia_row[i], dParamVel, (A / h) * qd / k);
            dJointSetAMotorParam(a->inertia_row[i], dParamFMax, YA_ARMATURE_FMAX);
        }
        dJointSetAMotorParam(a->coulomb_row[i], dParamFMax, a->friction ? j->coul_Nm : 0.0);
    }
    dWorldStep(a->world, h);
    a->t_s += h;
    for (int i = 0; i < YA_N; i++)
        a->q_unwrapped[i] += jio_unwrap_delta(&a->q_last_raw[i], dJointGetHingeAngle(a->hinge[i]));
    memcpy(a->hist_q[a->hist_n % YA_HIST], a->q_unwrapped, sizeof(a->hist_q[0]));
    for (int i = 0; i < YA_N; i++)
        a->hist_qd[a->hist_n % YA_HIST][i] = dJointGetHingeAngleRate(a->hinge[i]);
    a->hist_n++;
    return 0;
}

double ya_energy(const ya_arm_t *a)
{
    double e = 0;
    for (int i = 0; i < YA_N; i++) {
        dMass m;
        dBodyGetMass(a->body[i], &m);
        const dReal *v = dBodyGetLinearVel(a->body[i]);
        const dReal *w = dBodyGetAngularVel(a->body[i]);
        const dReal *R = dBodyGetRotation(a->body[i]);
        const dReal *p = dBodyGetPosition(a->body[i]);
        double wl[3]; /* body-frame angular velocity: R^T w */
        for (int k = 0; k < 3; k++)
            wl[k] = R[0 * 4 + k] * w[0] + R[1 * 4 + k] * w[1] + R[2 * 4 + k] * w[2];
        double Iw[3];
        for (int r = 0; r < 3; r++)
            Iw[r] = m.I[r * 4 + 0] * wl[0] + m.I[r * 4 + 1] * wl[1] + m.I[r * 4 + 2] * wl[2];
        e += 0.5 * m.mass * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        e += 0.5 * (wl[0] * Iw[0] + wl[1] * Iw[1] + wl[2] * Iw[2]);
        e += m.mass * a->g_ms2 * p[2];
        double qd = dJointGetHingeAngleRate(a->hinge[i]);
        e += 0.5 * a->j[i].armature_kgm2 * qd * qd;
    }
    return e;
}

void ya_gripper_pose(const ya_arm_t *a, double pw[3], double quat[4])
{
    const dReal *R = dBodyGetRotation(a->body[YA_N - 1]);
    const dReal *pc = dBodyGetPosition(a->body[YA_N - 1]);
    double R5[9], Rg[9], Rw[9], off[3], ow[3];
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            R5[r * 3 + c] = R[r * 4 + c];
    for (int k = 0; k < 3; k++)
        off[k] = a->grip_t_m[k] - a->c5_m[k];
    m3_mulv(R5, off, ow);
    for (int k = 0; k < 3; k++)
        pw[k] = pc[k] + ow[k];
    ya_rxyz(a->grip_rxyz_rad, Rg);
    m3_mul(R5, Rg, Rw);
    dMatrix3 M;
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++)
            M[r * 4 + c] = Rw[r * 3 + c];
        M[r * 4 + 3] = 0;
    }
    dQuaternion q;
    dRtoQ(M, q);
    if (q[0] < 0)
        for (int k = 0; k < 4; k++)
            q[k] = -q[k];
    for (int k = 0; k < 4; k++)
        quat[k] = q[k];
}

void ya_motor_torque(const ya_arm_t *a, double tau[YA_N])
{
    memcpy(tau, a->tau_motor_Nm, sizeof(a->tau_motor_Nm));
}

void ya_armature(const ya_arm_t *a, double A[YA_N])
{
    for (int i = 0; i < YA_N; i++)
        A[i] = a->j[i].armature_kgm2;
}

void ya_range(const ya_arm_t *a, double lo[YA_N], double hi[YA_N])
{
    for (int i = 0; i < YA_N; i++) {
        lo[i] = a->j[i].lo_rad;
        hi[i] = a->j[i].hi_rad;
    }
}

/* ---------- pm_model_ops_t ---------- */

static int ya_op_create(const pp_file_t *params, const char *const *options, int n_options,
                        void **self, char *err, size_t err_len)
{
    ya_arm_t *a = NULL;
    if (!params) {
        snprintf(err, err_len, "youbot_arm: --params is required");
        return -EINVAL;
    }
    int rc = ya_create(params, options, n_options, &a, err, err_len);
    *self = a;
    return rc;
}

static void ya_op_destroy(void *self)
{
    ya_destroy(self);
}

static uint64_t ya_rand(ya_arm_t *a)
{
    /* xorshift64*: deterministic per seed= */
    a->rng ^= a->rng >> 12;
    a->rng ^= a->rng << 25;
    a->rng ^= a->rng >> 27;
    return a->rng * 0x2545F4914F6CDD1Dull;
}

static int ya_op_sense(void *self, int node_kind, int node_id, double t_s, uint64_t tick,
                       hal_can_frame_t *out, int max)
{
    ya_arm_t *a = self;
    (void)t_s;
    if (node_kind != HIL_DBC_SIM_HELLO_NODE_KIND_JOINT_CHOICE || node_id < 1 || node_id > YA_N || max < 1)
        return 0;
    int i = node_id - 1;
    const ya_joint_t *j = &a->j[i];
    double q = a->q_unwrapped[i];
    double qd = dJointGetHingeAngleRate(a->hinge[i]);
    if (a->delay_ticks > 0) {
        /* the state delay_ticks steps ago (the start state before that) */
        if (a->hist_n > (unsigned long)a->delay_ticks) {
            unsigned long h = (a->hist_n - 1 - (unsigned long)a->delay_ticks) % YA_HIST;
            q = a->hist_q[h][i];
            qd = a->hist_qd[h][i];
        } else {
            q = a->start_q[i];
            qd = a->start_qd[i];
        }
    }
    double noise = 0.0;
    if (a->noise_ticks > 0)
        noise = (double)(int64_t)(ya_rand(a) % (uint64_t)(2 * a->noise_ticks + 1)) - a->noise_ticks;
    jio_sense_t js = {.joint = node_id, .motor_rad = j->dir * j->ratio * q,
                      .motor_rad_s = j->dir * j->ratio * qd, .ticks_per_rev = j->ticks_per_rev,
                      .poles = j->poles, .noise_ticks = noise, .supply_V = a->supply_V,
                      .temp_C = a->temp_C};
    return jio_sense_frames(&js, tick, out, max);
}

static void ya_op_actuate(void *self, int node_kind, int node_id, const hal_can_frame_t *f)
{
    ya_arm_t *a = self;
    /* a JOINT_DRIVE not from a joint node, not whole, or naming another joint
     * than its port's: refused and counted */
    if (jio_drive_rx(a->drive, YA_N, node_kind, node_id, f, 1) < 0)
        a->io_rejected++;
}

static void ya_op_safe_default(void *self, int node_kind, int node_id)
{
    ya_arm_t *a = self;
    if (node_kind == HIL_DBC_SIM_HELLO_NODE_KIND_JOINT_CHOICE && node_id >= 1 && node_id <= YA_N)
        a->drive[node_id - 1].i_A = 0.0;
}

static uint64_t ya_op_io_rejected(void *self) { return ((ya_arm_t *)self)->io_rejected; }

static int ya_op_step(void *self, const pm_env_t *env, double dt_s)
{
    ya_arm_t *a = self;
    /* actuator_loss channel 0 = an open (gain 0) or degraded motor phase */
    for (int i = 0; i < YA_N; i++)
        ya_set_phase_gain(a, i, pm_actuator_gain(env, a->drive[i].node, 0));
    return ya_step(a, dt_s);
}

static void ya_op_log_header(void *self, FILE *f)
{
    (void)self;
    fputs("t_s", f);
    for (int i = 1; i <= YA_N; i++)
        fprintf(f, ",q%d_rad", i);
    for (int i = 1; i <= YA_N; i++)
        fprintf(f, ",qd%d_rad_s", i);
    for (int i = 1; i <= YA_N; i++)
        fprintf(f, ",i%d_mA", i);
    for (int i = 1; i <= YA_N; i++)
        fprintf(f, ",tau%d_Nm", i);
    fputs(",grip_x_m,grip_y_m,grip_z_m,grip_qw,grip_qx,grip_qy,grip_qz\n", f);
}

static void ya_op_log_row(void *self, FILE *f, double t_s)
{
    ya_arm_t *a = self;
    double q[YA_N], qd[YA_N], p[3], quat[4];
    ya_get_state(a, q, qd);
    ya_gripper_pose(a, p, quat);
    /* the bytes of fprintf "%.6f" t, "%.9g" q qd, "%.0f" mA, "%.6g" tau, "%.6f" pose,
     * without printf's multi-precision path (fmt_fixed.h; a row every tick) */
    fmt_row_t row;
    fmt_row_begin(&row);
    fmt_row_f(&row, f, t_s, 6);
    for (int i = 0; i < YA_N; i++)
        fmt_row_g(&row, f, q[i], 9);
    for (int i = 0; i < YA_N; i++)
        fmt_row_g(&row, f, qd[i], 9);
    for (int i = 0; i < YA_N; i++)
        fmt_row_f(&row, f, a->i_eff_A[i] * 1000.0, 0);
    for (int i = 0; i < YA_N; i++)
        fmt_row_g(&row, f, a->tau_motor_Nm[i], 6);
    for (int k = 0; k < 3; k++)
        fmt_row_f(&row, f, p[k], 6);
    for (int k = 0; k < 4; k++)
        fmt_row_f(&row, f, quat[k], 6);
    fmt_row_end(&row, f);
}

const pm_model_ops_t pm_youbot_arm_ops = {
    .name = "youbot_arm",
    .create = ya_op_create,
    .destroy = ya_op_destroy,
    .sense = ya_op_sense,
    .actuate = ya_op_actuate,
    .safe_default = ya_op_safe_default,
    .step = ya_op_step,
    .log_header = ya_op_log_header,
    .log_row = ya_op_log_row,
    .io_rejected = ya_op_io_rejected,
};
