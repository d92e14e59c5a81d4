/*
 * service_robot.c - ODE model of the WITAS service robot ([WITAS-paper] §3):
 * a PUMA 560 arm (standard DH, [Corke-p560] / [AKB-1986]) on a platform with
 * two motor-driven prismatic axes, a magnet grip, a 0.1 m cube load and open
 * containers with slots. Parameters: plant/params/service_robot.params.
 *
 * Bodies: the x carriage (rail, slider x to the world), the platform (slider
 * y to the rail; it carries the arm base), links 1..6 (hinges with the
 * published stops where they fit ODE's (-pi, pi)), the load (free). Per
 * driven joint, as youbot_arm.c: the motor torque (force) from the winding
 * current of the node's JOINT_DRIVE, the reflected rotor inertia and viscous
 * friction implicitly in one motor row, Coulomb friction in another.
 * The grip: three explicit spring-dampers between the grip's and the load's
 * connectors while the magnet is on and powered. The load's eight vertices:
 * explicit spring-dampers with regularised Coulomb friction against the
 * floor (z = 0) and the containers' floors and walls (boxes). Explicit forces
 * are sized for the 1 ms step (the parameter file's notes, docs/plant.md).
 */
#include "service_robot.h"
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

#define SR_PI 3.14159265358979323846
#define SR_FMAX_ROW 1.0e7      /* the inertia row never saturates */

typedef struct sr_joint {
    /* arm joints: DH; platform axes: unused */
    double d, a, alpha, off;
    double lo, hi, home;        /* q range and home (rad or m) */
    double ratio, dir, eta, kt, i_max;
    double poles, cpr;          /* encoder ticks per motor turn */
    double tpm;                 /* linear axes: ticks per metre; 0 rotary */
    double jm, visc, coul;      /* joint side: armature kg*m^2 (kg), N*m*s/rad (N*s/m), N*m (N) */
    double gain;                /* torque (force) per winding ampere, joint side */
    int stop;                   /* hinge stops set (range inside +-pi) */
} sr_joint_t;

typedef struct sr_link {
    double m, c[3], I[3];
} sr_link_t;

typedef struct sr_box {
    double lo[3], hi[3];        /* container frame */
} sr_box_t;

typedef struct sr_container {
    double x, y, yaw, sx, sy, sz, wall, floor_z, s, d;
    int n_slots;
    sr_box_t box[SR_NBOX];
} sr_container_t;

struct sr_robot {
    sr_joint_t j[SR_NJ];
    sr_link_t link[SR_NQ];
    double base_z, plat_m, rail_m;
    double tool_d, gc[3][3], lc[3][3];      /* grip and load connectors */
    double spring_k, spring_c, spring_fmax;
    double load_a, load_m, contact_k, contact_c, mu, fric_c;
    int start_c, start_s;
    sr_container_t cont[SR_NC];
    double g, erp, cfm, stop_erp, stop_cfm, supply_V, temp_C, drive_timeout_s;
    int friction;
    double q0[SR_NQ], p0[2];
    int load_at_grip;
    double load_p[3], load_v[3];             /* options load_p / load_v */
    int have_load_p;

    dWorldID world;
    dBodyID rail, plat, body[SR_NQ], load;
    dJointID slider[2], hinge[SR_NQ], row_inertia[SR_NJ], row_coulomb[SR_NJ];

    jio_drive_t drive[SR_NJ];   /* last JOINT_DRIVE (winding current commanded), its node */
    double i_eff_A[SR_NJ], gain[SR_NJ], extra[SR_NJ];
    double q_unwrapped[SR_NQ], q_last_raw[SR_NQ];
    double servo_target[SR_NJ], servo_tau_s; /* probe servo (sr_set_servo) */
    int magnet_on, magnet_power;
    int robot_node;
    double t_s;
};

/* ---------- small linear algebra (row-major 3x3, 4x4 homogeneous) ---------- */

typedef struct sr_tf {
    double R[9], p[3];
} sr_tf_t;

/** T = T * A(theta, d, a, alpha) = T * Rz(theta) Tz(d) Tx(a) Rx(alpha). */
static void sr_dh(sr_tf_t *T, double th, double d, double a, double al)
{
    double ct = cos(th), st = sin(th), ca = cos(al), sa = sin(al);
    double R[9] = {ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0, sa, ca};
    double t[3] = {a * ct, a * st, d}, tw[3];
    m3_mulv(T->R, t, tw);
    for (int k = 0; k < 3; k++)
        T->p[k] += tw[k];
    m3_mul(T->R, R, T->R);
}

static void sr_to_ode(const double R[9], dMatrix3 M)
{
    for (int r = 0; r < 3; r++) {
        for (int c = 0; c < 3; c++)
            M[r * 4 + c] = R[r * 3 + c];
        M[r * 4 + 3] = 0;
    }
}

static void sr_from_ode(const dReal *M, double R[9])
{
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            R[r * 3 + c] = M[r * 4 + c];
}

static void sr_quat(const double R[9], double q[4])
{
    dMatrix3 M;
    dQuaternion qq;
    sr_to_ode(R, M);
    dRtoQ(M, qq);
    double s = qq[0] < 0 ? -1 : 1;
    for (int k = 0; k < 4; k++)
        q[k] = s * qq[k];
}

/* ---------- parameters ---------- */

static int sr_get(const pp_file_t *pf, const char *sec, const char *key, const char *unit,
                  double scale, double *out, char *err, size_t n)
{
    double v;
    if (pp_get(pf, sec, key, unit, &v, err, n))
        return -EINVAL;
    *out = v * scale;
    return 0;
}

static int sr_pos(const pp_file_t *pf, const char *sec, const char *key, double v, char *err,
                  size_t n)
{
    if (!(v > 0))
        return pp_error(pf, sec, key, err, n, "must be > 0 (got %g)", v);
    return 0;
}

/** Motor data common to the arm joints and the platform axes. */
static int sr_read_motor(const pp_file_t *pf, const char *sec, sr_joint_t *j, char *err,
                         size_t n)
{
    double r_ohm, l_mH, jm;
    if (sr_get(pf, sec, "gear_ratio", "-", 1, &j->ratio, err, n) ||
        sr_get(pf, sec, "direction", "-", 1, &j->dir, err, n) ||
        sr_get(pf, sec, "kt", "N*m/A", 1, &j->kt, err, n) ||
        sr_get(pf, sec, "resistance", "ohm", 1, &r_ohm, err, n) ||
        sr_get(pf, sec, "inductance", "mH", 1, &l_mH, err, n) ||
        sr_get(pf, sec, "i_max", "A", 1, &j->i_max, err, n) ||
        sr_get(pf, sec, "poles", "-", 1, &j->poles, err, n) ||
        sr_get(pf, sec, "encoder_ticks", "tick/rev", 1, &j->cpr, err, n) ||
        sr_get(pf, sec, "rotor_inertia", "kg*m^2", 1, &jm, err, n))
        return -EINVAL;
    if (sr_pos(pf, sec, "gear_ratio", j->ratio, err, n) || sr_pos(pf, sec, "kt", j->kt, err, n) ||
        sr_pos(pf, sec, "resistance", r_ohm, err, n) ||
        sr_pos(pf, sec, "inductance", l_mH, err, n) ||
        sr_pos(pf, sec, "i_max", j->i_max, err, n) ||
        sr_pos(pf, sec, "encoder_ticks", j->cpr, err, n))
        return -EINVAL;
    if (j->dir != 1 && j->dir != -1)
        return pp_error(pf, sec, "direction", err, n, "must be 1 or -1");
    if (!(j->poles >= 2) || fmod(j->poles, 2) != 0)
        return pp_error(pf, sec, "poles", err, n, "must be an even number >= 2");
    if (jm < 0)
        return pp_error(pf, sec, "rotor_inertia", err, n, "must be >= 0");
    j->jm = jm; /* motor side; the caller reflects it */
    return 0;
}

static int sr_read_arm(sr_robot_t *r, const pp_file_t *pf, char *err, size_t n)
{
    static const char *const ck[3] = {"com_x", "com_y", "com_z"};
    static const char *const ik[3] = {"ixx", "iyy", "izz"};
    for (int i = 0; i < SR_NQ; i++) {
        char sec[16];
        snprintf(sec, sizeof(sec), "joint%d", i + 1);
        sr_joint_t *j = &r->j[i];
        sr_link_t *l = &r->link[i];
        double b_motor, tc_motor;
        if (sr_get(pf, sec, "d", "m", 1, &j->d, err, n) ||
            sr_get(pf, sec, "a", "m", 1, &j->a, err, n) ||
            sr_get(pf, sec, "alpha", "rad", 1, &j->alpha, err, n) ||
            sr_get(pf, sec, "theta_offset", "rad", 1, &j->off, err, n) ||
            sr_get(pf, sec, "mass", "kg", 1, &l->m, err, n) ||
            sr_get(pf, sec, "q_min", "rad", 1, &j->lo, err, n) ||
            sr_get(pf, sec, "q_max", "rad", 1, &j->hi, err, n) ||
            sr_get(pf, sec, "q_home", "rad", 1, &j->home, err, n) ||
            sr_get(pf, sec, "gear_efficiency", "-", 1, &j->eta, err, n) ||
            sr_get(pf, sec, "viscous", "N*m*s/rad", 1, &b_motor, err, n) ||
            sr_get(pf, sec, "coulomb", "N*m", 1, &tc_motor, err, n) ||
            sr_read_motor(pf, sec, j, err, n))
            return -EINVAL;
        for (int k = 0; k < 3; k++)
            if (sr_get(pf, sec, ck[k], "m", 1, &l->c[k], err, n) ||
                sr_get(pf, sec, ik[k], "kg*m^2", 1, &l->I[k], err, n))
                return -EINVAL;
        if (sr_pos(pf, sec, "mass", l->m, err, n) || sr_pos(pf, sec, "ixx", l->I[0], err, n) ||
            sr_pos(pf, sec, "iyy", l->I[1], err, n) || sr_pos(pf, sec, "izz", l->I[2], err, n))
            return -EINVAL;
        if (!(j->lo < j->hi))
            return pp_error(pf, sec, "q_min", err, n, "must be below q_max");
        if (j->home < j->lo || j->home > j->hi)
            return pp_error(pf, sec, "q_home", err, n, "outside [q_min, q_max]");
        if (!(j->eta > 0 && j->eta <= 1))
            return pp_error(pf, sec, "gear_efficiency", err, n, "must be in (0, 1]");
        if (b_motor < 0 || tc_motor < 0)
            return pp_error(pf, sec, b_motor < 0 ? "viscous" : "coulomb", err, n,
                            "must be >= 0");
        /* ODE hinge stops only work inside (-pi, pi) (the angle wraps) */
        j->stop = j->lo > -SR_PI && j->hi < SR_PI;
        j->jm *= j->ratio * j->ratio;
        j->visc = b_motor * j->ratio * j->ratio;
        j->coul = tc_motor * j->ratio;
        j->gain = j->kt * j->ratio * j->dir;
        j->tpm = 0;
    }
    return 0;
}

static int sr_read_platform(sr_robot_t *r, const pp_file_t *pf, char *err, size_t n)
{
    const char *sec = "platform";
    sr_joint_t px;
    memset(&px, 0, sizeof(px));
    double tpm, visc, coul, lim[4];
    static const char *const lk[4] = {"x_min", "x_max", "y_min", "y_max"};
    if (sr_get(pf, sec, "base_z", "m", 1, &r->base_z, err, n) ||
        sr_get(pf, sec, "mass", "kg", 1, &r->plat_m, err, n) ||
        sr_get(pf, sec, "rail_mass", "kg", 1, &r->rail_m, err, n) ||
        sr_get(pf, sec, "ticks_per_m", "tick/m", 1, &tpm, err, n) ||
        sr_get(pf, sec, "viscous", "N*s/m", 1, &visc, err, n) ||
        sr_get(pf, sec, "coulomb", "N", 1, &coul, err, n) ||
        sr_read_motor(pf, sec, &px, err, n))
        return -EINVAL;
    for (int k = 0; k < 4; k++)
        if (sr_get(pf, sec, lk[k], "m", 1, &lim[k], err, n))
            return -EINVAL;
    if (sr_pos(pf, sec, "base_z", r->base_z, err, n) || sr_pos(pf, sec, "mass", r->plat_m, err, n) ||
        sr_pos(pf, sec, "rail_mass", r->rail_m, err, n) ||
        sr_pos(pf, sec, "ticks_per_m", tpm, err, n))
        return -EINVAL;
    if (visc < 0)
        return pp_error(pf, sec, "viscous", err, n, "must be >= 0");
    if (coul < 0)
        return pp_error(pf, sec, "coulomb", err, n, "must be >= 0");
    if (!(lim[0] < 0 && lim[1] > 0) || !(lim[2] < 0 && lim[3] > 0))
        return pp_error(pf, sec, "x_min", err, n,
                        "the travel must contain the origin (x_min < 0 < x_max, y likewise)");
    /* motor turns per metre tpm / cpr: rad of motor per metre */
    double k_rad_m = 2.0 * SR_PI * tpm / px.cpr;
    for (int a = 0; a < 2; a++) {
        sr_joint_t *j = &r->j[SR_NQ + a];
        *j = px;
        j->tpm = tpm;
        j->lo = lim[2 * a];
        j->hi = lim[2 * a + 1];
        j->home = 0;
        j->eta = 1;
        j->jm = px.jm * k_rad_m * k_rad_m; /* reflected rotor inertia, kg */
        j->visc = visc;
        j->coul = coul;
        j->gain = j->kt * k_rad_m * j->dir; /* N per A */
        j->stop = 1;
    }
    return 0;
}

static int sr_read_points(const pp_file_t *pf, const char *sec, double c[3][3], char *err,
                          size_t n)
{
    for (int i = 0; i < 3; i++)
        for (int k = 0; k < 3; k++) {
            char key[8];
            snprintf(key, sizeof(key), "c%d_%c", i + 1, "xyz"[k]);
            if (sr_get(pf, sec, key, "m", 1, &c[i][k], err, n))
                return -EINVAL;
        }
    return 0;
}

static int sr_read_world(sr_robot_t *r, const pp_file_t *pf, char *err, size_t n)
{
    double sc, ss;
    if (sr_get(pf, "grip", "tool_d", "m", 1, &r->tool_d, err, n) ||
        sr_read_points(pf, "grip", r->gc, err, n) ||
        sr_get(pf, "grip", "spring_k", "N/m", 1, &r->spring_k, err, n) ||
        sr_get(pf, "grip", "spring_c", "N*s/m", 1, &r->spring_c, err, n) ||
        sr_get(pf, "grip", "max_force", "N", 1, &r->spring_fmax, err, n) ||
        sr_get(pf, "load", "size", "m", 1, &r->load_a, err, n) ||
        sr_get(pf, "load", "mass", "kg", 1, &r->load_m, err, n) ||
        sr_read_points(pf, "load", r->lc, err, n) ||
        sr_get(pf, "load", "contact_k", "N/m", 1, &r->contact_k, err, n) ||
        sr_get(pf, "load", "contact_c", "N*s/m", 1, &r->contact_c, err, n) ||
        sr_get(pf, "load", "friction", "-", 1, &r->mu, err, n) ||
        sr_get(pf, "load", "friction_c", "N*s/m", 1, &r->fric_c, err, n) ||
        sr_get(pf, "load", "start_container", "-", 1, &sc, err, n) ||
        sr_get(pf, "load", "start_slot", "-", 1, &ss, err, n))
        return -EINVAL;
    if (sr_pos(pf, "grip", "spring_k", r->spring_k, err, n) ||
        sr_pos(pf, "grip", "max_force", r->spring_fmax, err, n) ||
        sr_pos(pf, "load", "size", r->load_a, err, n) ||
        sr_pos(pf, "load", "mass", r->load_m, err, n) ||
        sr_pos(pf, "load", "contact_k", r->contact_k, err, n))
        return -EINVAL;
    if (r->spring_c < 0)
        return pp_error(pf, "grip", "spring_c", err, n, "must be >= 0");
    if (r->contact_c < 0)
        return pp_error(pf, "load", "contact_c", err, n, "must be >= 0");
    if (r->mu < 0)
        return pp_error(pf, "load", "friction", err, n, "must be >= 0");
    if (r->fric_c < 0)
        return pp_error(pf, "load", "friction_c", err, n, "must be >= 0");
    for (int c = 0; c < SR_NC; c++) {
        char sec[16];
        snprintf(sec, sizeof(sec), "container%d", c + 1);
        sr_container_t *k = &r->cont[c];
        double ns;
        if (sr_get(pf, sec, "x", "m", 1, &k->x, err, n) ||
            sr_get(pf, sec, "y", "m", 1, &k->y, err, n) ||
            sr_get(pf, sec, "yaw", "rad", 1, &k->yaw, err, n) ||
            sr_get(pf, sec, "size_x", "m", 1, &k->sx, err, n) ||
            sr_get(pf, sec, "size_y", "m", 1, &k->sy, err, n) ||
            sr_get(pf, sec, "size_z", "m", 1, &k->sz, err, n) ||
            sr_get(pf, sec, "wall", "m", 1, &k->wall, err, n) ||
            sr_get(pf, sec, "floor_z", "m", 1, &k->floor_z, err, n) ||
            sr_get(pf, sec, "slot_count", "-", 1, &ns, err, n) ||
            sr_get(pf, sec, "slot_s", "m", 1, &k->s, err, n) ||
            sr_get(pf, sec, "slot_d", "m", 1, &k->d, err, n))
            return -EINVAL;
        if (sr_pos(pf, sec, "size_x", k->sx, err, n) || sr_pos(pf, sec, "size_y", k->sy, err, n) ||
            sr_pos(pf, sec, "size_z", k->sz, err, n) || sr_pos(pf, sec, "wall", k->wall, err, n) ||
            sr_pos(pf, sec, "floor_z", k->floor_z, err, n) ||
            sr_pos(pf, sec, "slot_s", k->s, err, n))
            return -EINVAL;
        if (!(ns >= 3) || ns != floor(ns) || ns > 99)
            return pp_error(pf, sec, "slot_count", err, n, "must be an integer 3..99");
        k->n_slots = (int)ns;
        /* Inner box from slot_d - slot_s/2 along x (the front, towards the
         * reference point, is open), centred on y = 0; floor top at floor_z. */
        double x0 = k->d - k->s / 2, x1 = x0 + k->sx;
        double lo[SR_NBOX][3], hi[SR_NBOX][3];
        sr_container_boxes(k->sx, k->sy, k->sz, k->wall, k->floor_z, k->s, k->d, lo, hi);
        for (int b = 0; b < SR_NBOX; b++) {
            memcpy(k->box[b].lo, lo[b], sizeof(lo[b]));
            memcpy(k->box[b].hi, hi[b], sizeof(hi[b]));
        }
        if (k->d + (k->n_slots - 1) * k->s + r->load_a / 2 > x1 ||
            k->d - r->load_a / 2 < x0)
            return pp_error(pf, sec, "size_x", err, n, "the slots (with the load) do not fit");
    }
    if (sc != 1 && sc != 2)
        return pp_error(pf, "load", "start_container", err, n, "must be 1 or 2");
    r->start_c = (int)sc;
    if (!(ss >= 1 && ss <= r->cont[r->start_c - 1].n_slots && ss == floor(ss)))
        return pp_error(pf, "load", "start_slot", err, n, "no such slot in container %d",
                        r->start_c);
    r->start_s = (int)ss;
    return 0;
}

static int sr_read_params(sr_robot_t *r, const pp_file_t *pf, char *err, size_t n)
{
    if (sr_get(pf, "solver", "gravity", "m/s^2", 1, &r->g, err, n) ||
        sr_get(pf, "solver", "erp", "-", 1, &r->erp, err, n) ||
        sr_get(pf, "solver", "cfm", "-", 1, &r->cfm, err, n) ||
        sr_get(pf, "solver", "stop_erp", "-", 1, &r->stop_erp, err, n) ||
        sr_get(pf, "solver", "stop_cfm", "-", 1, &r->stop_cfm, err, n) ||
        sr_get(pf, "supply", "voltage", "V", 1, &r->supply_V, err, n) ||
        sr_get(pf, "supply", "temperature", "degC", 1, &r->temp_C, err, n) ||
        sr_get(pf, "board", "drive_timeout", "ms", 1e-3, &r->drive_timeout_s, err, n))
        return -EINVAL;
    if (r->erp < 0 || r->erp > 1)
        return pp_error(pf, "solver", "erp", err, n, "must be in [0, 1]");
    if (r->stop_erp < 0 || r->stop_erp > 1)
        return pp_error(pf, "solver", "stop_erp", err, n, "must be in [0, 1]");
    if (r->cfm < 0 || r->stop_cfm < 0)
        return pp_error(pf, "solver", "cfm", err, n, "must be >= 0");
    if (sr_pos(pf, "board", "drive_timeout", r->drive_timeout_s, err, n))
        return -EINVAL;
    if (sr_read_arm(r, pf, err, n) || sr_read_platform(r, pf, err, n) ||
        sr_read_world(r, pf, err, n))
        return -EINVAL;
    return 0;
}

/* ---------- options ---------- */

static int sr_vec_opt(const char *name, const char *v, double *out, int n_want, char *err,
                      size_t n)
{
    const char *p = v;
    char *end = NULL;
    for (int i = 0; i < n_want; i++) {
        out[i] = strtod(p, &end);
        if (end == p || !isfinite(out[i]) || (i < n_want - 1 && *end != ',') ||
            (i == n_want - 1 && *end)) {
            snprintf(err, n, "option %s=%s: expected %d comma-separated numbers", name, v, n_want);
            return -EINVAL;
        }
        p = end + 1;
    }
    return 0;
}

static int sr_parse_options(sr_robot_t *r, const char *const *opt, int n_opt, char *err,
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
#define SR_IS(name) (kl == strlen(name) && strncmp(o, name, kl) == 0)
        if (SR_IS("friction")) {
            if (strcmp(v, "on") && strcmp(v, "off")) {
                snprintf(err, n, "option friction=%s: expected on or off", v);
                return -EINVAL;
            }
            r->friction = !strcmp(v, "on");
        } else if (SR_IS("q0")) {
            if (sr_vec_opt("q0", v, r->q0, SR_NQ, err, n))
                return -EINVAL;
            for (int i = 0; i < SR_NQ; i++)
                if (r->q0[i] < r->j[i].lo || r->q0[i] > r->j[i].hi) {
                    snprintf(err, n, "option q0: joint %d angle %g rad outside its range", i + 1,
                             r->q0[i]);
                    return -EINVAL;
                }
        } else if (SR_IS("p0")) {
            if (sr_vec_opt("p0", v, r->p0, 2, err, n))
                return -EINVAL;
            for (int a = 0; a < 2; a++)
                if (r->p0[a] < r->j[SR_NQ + a].lo || r->p0[a] > r->j[SR_NQ + a].hi) {
                    snprintf(err, n, "option p0: %c = %g m outside the platform's travel",
                             "xy"[a], r->p0[a]);
                    return -EINVAL;
                }
        } else if (SR_IS("load_at")) {
            if (!strcmp(v, "grip"))
                r->load_at_grip = 1;
            else if (!strcmp(v, "slot"))
                r->load_at_grip = 0;
            else {
                snprintf(err, n, "option load_at=%s: expected slot or grip", v);
                return -EINVAL;
            }
        } else if (SR_IS("load_p") || SR_IS("load_v")) {
            /* tests: the load's start centre (world, yaw 0) and velocity */
            int is_p = SR_IS("load_p");
            if (sr_vec_opt(is_p ? "load_p" : "load_v", v, is_p ? r->load_p : r->load_v, 3, err, n))
                return -EINVAL;
            r->have_load_p |= is_p;
        } else if (SR_IS("drive_timeout_ms")) {
            if (jio_drive_timeout_option(v, &r->drive_timeout_s, err, n))
                return -EINVAL;
        } else {
            snprintf(err, n,
                     "option '%.*s': unknown (known: friction, q0, p0, load_at, load_p, "
                     "load_v, drive_timeout_ms)",
                     (int)kl, o);
            return -EINVAL;
        }
#undef SR_IS
    }
    return 0;
}

/* ---------- kinematics and ODE set-up ---------- */

/** World pose of the DH frames 0..6 at (q, p): F[0] the arm base (joint-1
 *  frame), F[i] the frame of link i. */
static void sr_fk(const sr_robot_t *r, const double q[SR_NQ], const double p[2],
                  sr_tf_t F[SR_NQ + 1])
{
    sr_tf_t T = {{1, 0, 0, 0, 1, 0, 0, 0, 1}, {p[0], p[1], r->base_z}};
    F[0] = T;
    for (int i = 0; i < SR_NQ; i++) {
        const sr_joint_t *j = &r->j[i];
        sr_dh(&T, q[i] + j->off, j->d, j->a, j->alpha);
        F[i + 1] = T;
    }
}

static void sr_grip_tf(const sr_robot_t *r, const sr_tf_t *F6, sr_tf_t *G)
{
    *G = *F6;
    for (int k = 0; k < 3; k++)
        G->p[k] += F6->R[k * 3 + 2] * r->tool_d;
}

static const double sr_rail_z = 0.05, sr_plat_z = 0.15; /* body heights (no geometry acts) */

void sr_set_state(sr_robot_t *r, const double q[SR_NQ], const double qd[SR_NQ],
                  const double p[2], const double pd[2])
{
    sr_tf_t F[SR_NQ + 1];
    sr_fk(r, q, p, F);
    dMatrix3 I3;
    dRSetIdentity(I3);
    dBodySetPosition(r->rail, p[0], 0, sr_rail_z);
    dBodySetRotation(r->rail, I3);
    dBodySetLinearVel(r->rail, pd[0], 0, 0);
    dBodySetAngularVel(r->rail, 0, 0, 0);
    dBodySetPosition(r->plat, p[0], p[1], sr_plat_z);
    dBodySetRotation(r->plat, I3);
    dBodySetLinearVel(r->plat, pd[0], pd[1], 0);
    dBodySetAngularVel(r->plat, 0, 0, 0);
    double w[3] = {0, 0, 0}, vo[3] = {pd[0], pd[1], 0}, po[3];
    memcpy(po, F[0].p, sizeof(po));
    for (int i = 0; i < SR_NQ; i++) {
        /* joint i+1 turns about z of frame i at its origin; link i+1's
         * frame origin moves with the parent's twist plus that rotation */
        for (int k = 0; k < 3; k++)
            w[k] += qd[i] * F[i].R[k * 3 + 2];
        double d[3] = {F[i + 1].p[0] - po[0], F[i + 1].p[1] - po[1], F[i + 1].p[2] - po[2]};
        double wxd[3];
        m3_cross(w, d, wxd);
        for (int k = 0; k < 3; k++)
            vo[k] += wxd[k];
        memcpy(po, F[i + 1].p, sizeof(po));
        double cw[3], wxc[3];
        m3_mulv(F[i + 1].R, r->link[i].c, cw);
        m3_cross(w, cw, wxc);
        dMatrix3 M;
        sr_to_ode(F[i + 1].R, M);
        dBodySetPosition(r->body[i], F[i + 1].p[0] + cw[0], F[i + 1].p[1] + cw[1],
                         F[i + 1].p[2] + cw[2]);
        dBodySetRotation(r->body[i], M);
        dBodySetLinearVel(r->body[i], vo[0] + wxc[0], vo[1] + wxc[1], vo[2] + wxc[2]);
        dBodySetAngularVel(r->body[i], w[0], w[1], w[2]);
        r->q_unwrapped[i] = q[i];
    }
    for (int i = 0; i < SR_NQ; i++)
        if (r->hinge[i])
            r->q_last_raw[i] = dJointGetHingeAngle(r->hinge[i]);
}

void sr_get_state(const sr_robot_t *r, double q[SR_NQ], double qd[SR_NQ], double p[2],
                  double pd[2])
{
    for (int i = 0; i < SR_NQ; i++) {
        q[i] = r->q_unwrapped[i];
        qd[i] = dJointGetHingeAngleRate(r->hinge[i]);
    }
    for (int a = 0; a < 2; a++) {
        p[a] = dJointGetSliderPosition(r->slider[a]);
        pd[a] = dJointGetSliderPositionRate(r->slider[a]);
    }
}

static void sr_motor_rows(sr_robot_t *r, int i, dBodyID child, dBodyID parent,
                          const double ax[3])
{
    for (int k = 0; k < 2; k++) {
        dJointID m;
        if (i < SR_NQ) {
            m = dJointCreateAMotor(r->world, 0);
            dJointAttach(m, child, parent);
            dJointSetAMotorMode(m, dAMotorUser);
            dJointSetAMotorNumAxes(m, 1);
            dJointSetAMotorAxis(m, 0, 1, ax[0], ax[1], ax[2]);
            dJointSetAMotorParam(m, dParamFMax, 0);
            dJointSetAMotorParam(m, dParamVel, 0);
        } else {
            m = dJointCreateLMotor(r->world, 0);
            dJointAttach(m, child, parent);
            dJointSetLMotorNumAxes(m, 1);
            dJointSetLMotorAxis(m, 0, 1, ax[0], ax[1], ax[2]);
            dJointSetLMotorParam(m, dParamFMax, 0);
            dJointSetLMotorParam(m, dParamVel, 0);
        }
        if (k == 0)
            r->row_inertia[i] = m;
        else
            r->row_coulomb[i] = m;
    }
}

/** A motor row's parameter: angular rows for the arm (i < SR_NQ), linear
 *  rows for the platform axes. */
static void sr_set_row(int i, dJointID m, int param, double v)
{
    if (i < SR_NQ)
        dJointSetAMotorParam(m, param, v);
    else
        dJointSetLMotorParam(m, param, v);
}

static void sr_build(sr_robot_t *r)
{
    r->world = dWorldCreate();
    dWorldSetGravity(r->world, 0, 0, -r->g);
    dWorldSetERP(r->world, r->erp);
    dWorldSetCFM(r->world, r->cfm);
    dMass m;
    r->rail = dBodyCreate(r->world);
    dMassSetBoxTotal(&m, r->rail_m, 0.4, 0.4, 0.1); /* translates only: its inertia never acts */
    dBodySetMass(r->rail, &m);
    r->plat = dBodyCreate(r->world);
    dMassSetBoxTotal(&m, r->plat_m, 0.5, 0.5, 0.2);
    dBodySetMass(r->plat, &m);
    for (int i = 0; i < SR_NQ; i++) {
        const sr_link_t *l = &r->link[i];
        r->body[i] = dBodyCreate(r->world);
        dMassSetParameters(&m, l->m, 0, 0, 0, l->I[0], l->I[1], l->I[2], 0, 0, 0);
        dBodySetMass(r->body[i], &m);
        dBodySetGyroscopicMode(r->body[i], 1);
    }
    r->load = dBodyCreate(r->world);
    dMassSetBoxTotal(&m, r->load_m, r->load_a, r->load_a, r->load_a);
    dBodySetMass(r->load, &m);
    dBodySetGyroscopicMode(r->load, 1);

    /* joints created at q = 0, p = 0: the angle / position references */
    double q0[SR_NQ] = {0}, z6[SR_NQ] = {0}, z2[2] = {0, 0};
    for (int i = 0; i < SR_NQ; i++)
        r->hinge[i] = NULL;
    sr_set_state(r, q0, z6, z2, z2);
    sr_tf_t F[SR_NQ + 1];
    sr_fk(r, q0, z2, F);
    static const double axis[2][3] = {{1, 0, 0}, {0, 1, 0}};
    for (int a = 0; a < 2; a++) {
        sr_joint_t *j = &r->j[SR_NQ + a];
        dBodyID child = a ? r->plat : r->rail, parent = a ? r->rail : NULL;
        r->slider[a] = dJointCreateSlider(r->world, 0);
        /* body1 = child, body2 = parent: the position is + along the axis */
        dJointAttach(r->slider[a], child, parent);
        dJointSetSliderAxis(r->slider[a], axis[a][0], axis[a][1], axis[a][2]);
        dJointSetSliderParam(r->slider[a], dParamLoStop, j->lo);
        dJointSetSliderParam(r->slider[a], dParamHiStop, j->hi);
        dJointSetSliderParam(r->slider[a], dParamBounce, 0);
        dJointSetSliderParam(r->slider[a], dParamStopERP, r->stop_erp);
        dJointSetSliderParam(r->slider[a], dParamStopCFM, r->stop_cfm);
        sr_motor_rows(r, SR_NQ + a, child, parent, axis[a]);
    }
    for (int i = 0; i < SR_NQ; i++) {
        dBodyID parent = i ? r->body[i - 1] : r->plat;
        const double ax[3] = {F[i].R[2], F[i].R[5], F[i].R[8]};
        const sr_joint_t *j = &r->j[i];
        r->hinge[i] = dJointCreateHinge(r->world, 0);
        dJointAttach(r->hinge[i], r->body[i], parent);
        dJointSetHingeAnchor(r->hinge[i], F[i].p[0], F[i].p[1], F[i].p[2]);
        dJointSetHingeAxis(r->hinge[i], ax[0], ax[1], ax[2]);
        if (j->stop) {
            dJointSetHingeParam(r->hinge[i], dParamLoStop, j->lo);
            dJointSetHingeParam(r->hinge[i], dParamHiStop, j->hi);
            dJointSetHingeParam(r->hinge[i], dParamBounce, 0);
            dJointSetHingeParam(r->hinge[i], dParamStopERP, r->stop_erp);
            dJointSetHingeParam(r->hinge[i], dParamStopCFM, r->stop_cfm);
        }
        sr_motor_rows(r, i, r->body[i], parent, ax);
    }
    for (int i = 0; i < SR_NJ; i++) {
        sr_set_row(i, r->row_coulomb[i], dParamCFM, 1e-9);
    }
    sr_set_state(r, r->q0, z6, r->p0, z2);
}

int sr_slot(const sr_robot_t *r, int c, int k, double p[3], double *yaw)
{
    if (c < 1 || c > SR_NC || k < 1 || k > r->cont[c - 1].n_slots)
        return -EINVAL;
    const sr_container_t *ct = &r->cont[c - 1];
    double u = ct->d + (k - 1) * ct->s; /* the contract's slot formula */
    p[0] = ct->x + cos(ct->yaw) * u;
    p[1] = ct->y + sin(ct->yaw) * u;
    p[2] = ct->floor_z;
    *yaw = ct->yaw;
    return 0;
}

void sr_place_load(sr_robot_t *r, const double p[3], double yaw)
{
    dMatrix3 M;
    dRFromAxisAndAngle(M, 0, 0, 1, yaw);
    dBodySetPosition(r->load, p[0], p[1], p[2]);
    dBodySetRotation(r->load, M);
    dBodySetLinearVel(r->load, 0, 0, 0);
    dBodySetAngularVel(r->load, 0, 0, 0);
}

static void sr_grip_now(const sr_robot_t *r, sr_tf_t *G)
{
    const dReal *R6 = dBodyGetRotation(r->body[SR_NQ - 1]);
    const dReal *c6 = dBodyGetPosition(r->body[SR_NQ - 1]);
    sr_tf_t F6;
    sr_from_ode(R6, F6.R);
    double cw[3];
    m3_mulv(F6.R, r->link[SR_NQ - 1].c, cw);
    for (int k = 0; k < 3; k++)
        F6.p[k] = c6[k] - cw[k];
    sr_grip_tf(r, &F6, G);
}

void sr_load_to_grip(sr_robot_t *r)
{
    /* grip z points into the load's top face: load frame = grip frame
     * turned by pi about x, centre size/2 below the grip point */
    sr_tf_t G;
    sr_grip_now(r, &G);
    double Rx[9] = {1, 0, 0, 0, -1, 0, 0, 0, -1}, Rl[9];
    m3_mul(G.R, Rx, Rl);
    double top[3] = {0, 0, r->lc[0][2]}, tw[3];
    m3_mulv(Rl, top, tw);
    dMatrix3 M;
    sr_to_ode(Rl, M);
    dBodySetPosition(r->load, G.p[0] - tw[0], G.p[1] - tw[1], G.p[2] - tw[2]);
    dBodySetRotation(r->load, M);
    const dReal *v = dBodyGetLinearVel(r->body[SR_NQ - 1]);
    const dReal *w = dBodyGetAngularVel(r->body[SR_NQ - 1]);
    dBodySetLinearVel(r->load, v[0], v[1], v[2]);
    dBodySetAngularVel(r->load, w[0], w[1], w[2]);
}

static int sr_ode_users;

int sr_create(const pp_file_t *params, const char *const *options, int n_options,
              sr_robot_t **out, char *err, size_t err_len)
{
    sr_robot_t *r = calloc(1, sizeof(*r));
    if (!r) {
        snprintf(err, err_len, "service_robot: out of memory");
        return -ENOMEM;
    }
    r->friction = 1;
    r->robot_node = SR_ROBOT_NODE;
    r->magnet_power = 1;
    for (int i = 0; i < SR_NJ; i++) {
        r->gain[i] = 1.0;
        r->drive[i].node = i + 1;
    }
    if (sr_read_params(r, params, err, err_len)) {
        free(r);
        return -EINVAL;
    }
    for (int i = 0; i < SR_NQ; i++)
        r->q0[i] = r->j[i].home;
    if (sr_parse_options(r, options, n_options, err, err_len)) {
        free(r);
        return -EINVAL;
    }
    if (sr_ode_users++ == 0)
        dInitODE2(0);
    sr_build(r);
    if (r->load_at_grip) {
        sr_load_to_grip(r);
    } else if (r->have_load_p) {
        sr_place_load(r, r->load_p, 0.0);
    } else {
        double p[3], yaw;
        sr_slot(r, r->start_c, r->start_s, p, &yaw);
        p[2] += r->load_a / 2;
        sr_place_load(r, p, yaw);
    }
    dBodySetLinearVel(r->load, r->load_v[0], r->load_v[1], r->load_v[2]);
    *out = r;
    return 0;
}

void sr_destroy(sr_robot_t *r)
{
    if (!r)
        return;
    dWorldDestroy(r->world);
    if (--sr_ode_users == 0)
        dCloseODE();
    free(r);
}

void sr_set_extra(sr_robot_t *r, const double f[SR_NJ])
{
    memcpy(r->extra, f, sizeof(r->extra));
}

void sr_set_servo(sr_robot_t *r, const double target[SR_NJ], double tau_s)
{
    memcpy(r->servo_target, target, sizeof(r->servo_target));
    r->servo_tau_s = tau_s;
    for (int i = 0; i < SR_NJ; i++) {
        double fmax = tau_s > 0 ? SR_FMAX_ROW : 0.0;
        if (i < SR_NQ)
            dJointSetHingeParam(r->hinge[i], dParamFMax, fmax);
        else
            dJointSetSliderParam(r->slider[i - SR_NQ], dParamFMax, fmax);
    }
}

void sr_set_magnet(sr_robot_t *r, int on, int power)
{
    r->magnet_on = on != 0;
    r->magnet_power = power != 0;
}

int sr_grabbed(const sr_robot_t *r)
{
    return r->magnet_on && r->magnet_power;
}

void sr_armature(const sr_robot_t *r, double a[SR_NJ])
{
    for (int i = 0; i < SR_NJ; i++)
        a[i] = r->j[i].jm;
}

/* ---------- grip springs and load contacts ---------- */

static void sr_point_vel(dBodyID b, const double p[3], double v[3])
{
    dVector3 out;
    dBodyGetPointVel(b, p[0], p[1], p[2], out);
    for (int k = 0; k < 3; k++)
        v[k] = out[k];
}

/** World position of connector k on the grip (which = 0) or the load (1). */
static void sr_connector(const sr_robot_t *r, int which, int k, double out[3])
{
    if (which == 0) {
        sr_tf_t G;
        sr_grip_now(r, &G);
        m3_mulv(G.R, r->gc[k], out);
        for (int i = 0; i < 3; i++)
            out[i] += G.p[i];
    } else {
        dVector3 w;
        dBodyGetRelPointPos(r->load, r->lc[k][0], r->lc[k][1], r->lc[k][2], w);
        for (int i = 0; i < 3; i++)
            out[i] = w[i];
    }
}

double sr_gap(const sr_robot_t *r)
{
    double g = 0;
    for (int k = 0; k < 3; k++) {
        double a[3], b[3];
        sr_connector(r, 0, k, a);
        sr_connector(r, 1, k, b);
        double d = sqrt((a[0] - b[0]) * (a[0] - b[0]) + (a[1] - b[1]) * (a[1] - b[1]) +
                        (a[2] - b[2]) * (a[2] - b[2]));
        g = fmax(g, d);
    }
    return g;
}

/** The magnet: three spring-dampers connector to connector, the spring
 *  force saturated at max_force (the magnet's pull). */
static void sr_grip_forces(sr_robot_t *r)
{
    if (!sr_grabbed(r))
        return;
    dBodyID b6 = r->body[SR_NQ - 1];
    for (int k = 0; k < 3; k++) {
        double a[3], b[3], va[3], vb[3], f[3];
        sr_connector(r, 0, k, a);
        sr_connector(r, 1, k, b);
        sr_point_vel(b6, a, va);
        sr_point_vel(r->load, b, vb);
        double d[3] = {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
        double len = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
        double fs = r->spring_k * len;
        double sc = fs > r->spring_fmax ? r->spring_fmax / fs : 1.0;
        for (int i = 0; i < 3; i++)
            f[i] = r->spring_k * d[i] * sc + r->spring_c * (va[i] - vb[i]); /* on the load */
        dBodyAddForceAtPos(r->load, f[0], f[1], f[2], b[0], b[1], b[2]);
        dBodyAddForceAtPos(b6, -f[0], -f[1], -f[2], a[0], a[1], a[2]);
    }
}

/** Contact of one vertex (world p, velocity v) along outward normal n at
 *  depth pen > 0: spring-damper (pushes only) plus friction, tangential
 *  damping capped at mu * normal force. */
static int sr_contact_f(sr_robot_t *r, const double p[3], const double v[3], const double n[3],
                        double pen, double f[3])
{
    double vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
    double fn = r->contact_k * pen - r->contact_c * vn;
    if (fn <= 0)
        return 0;
    double vt[3] = {v[0] - vn * n[0], v[1] - vn * n[1], v[2] - vn * n[2]};
    double vts = sqrt(vt[0] * vt[0] + vt[1] * vt[1] + vt[2] * vt[2]);
    double ft = r->friction ? r->fric_c * vts : 0.0;
    if (ft > r->mu * fn)
        ft = r->mu * fn;
    for (int i = 0; i < 3; i++)
        f[i] = fn * n[i] - (vts > 0 ? ft * vt[i] / vts : 0.0);
    dBodyAddForceAtPos(r->load, f[0], f[1], f[2], p[0], p[1], p[2]);
    return 1;
}

static void sr_contact(sr_robot_t *r, const double p[3], const double v[3], const double n[3],
                       double pen)
{
    double f[3];
    sr_contact_f(r, p, v, n, pen, f);
}

/** Point l inside box bx (strictly): 1, the outward normal of the nearest
 *  face in nl and the depth below it in *depth; else 0. */
static int sr_box_depth(const double l[3], const sr_box_t *bx, double nl[3], double *depth)
{
    if (l[0] <= bx->lo[0] || l[0] >= bx->hi[0] || l[1] <= bx->lo[1] || l[1] >= bx->hi[1] ||
        l[2] <= bx->lo[2] || l[2] >= bx->hi[2])
        return 0;
    /* out through the nearest face */
    double best = INFINITY;
    nl[0] = nl[1] = nl[2] = 0;
    for (int ax = 0; ax < 3; ax++) {
        double dlo = l[ax] - bx->lo[ax], dhi = bx->hi[ax] - l[ax];
        if (dlo < best) {
            best = dlo;
            nl[0] = nl[1] = nl[2] = 0;
            nl[ax] = -1;
        }
        if (dhi < best) {
            best = dhi;
            nl[0] = nl[1] = nl[2] = 0;
            nl[ax] = 1;
        }
    }
    *depth = best;
    return 1;
}

static void sr_load_contacts(sr_robot_t *r)
{
    double h = r->load_a / 2;
    for (int v = 0; v < 8; v++) {
        dVector3 pw, vw;
        dBodyGetRelPointPos(r->load, (v & 1) ? h : -h, (v & 2) ? h : -h, (v & 4) ? h : -h, pw);
        dBodyGetPointVel(r->load, pw[0], pw[1], pw[2], vw);
        double p[3] = {pw[0], pw[1], pw[2]}, vel[3] = {vw[0], vw[1], vw[2]};
        if (p[2] < 0) {
            static const double up[3] = {0, 0, 1};
            sr_contact(r, p, vel, up, -p[2]);
        }
        for (int c = 0; c < SR_NC; c++) {
            const sr_container_t *ct = &r->cont[c];
            double cy = cos(ct->yaw), sy = sin(ct->yaw);
            double dx = p[0] - ct->x, dy = p[1] - ct->y;
            double l[3] = {cy * dx + sy * dy, -sy * dx + cy * dy, p[2]}; /* container frame */
            for (int b = 0; b < SR_NBOX; b++) {
                double best, nl[3];
                if (!sr_box_depth(l, &ct->box[b], nl, &best))
                    continue;
                double nw[3] = {cy * nl[0] - sy * nl[1], sy * nl[0] + cy * nl[1], nl[2]};
                sr_contact(r, p, vel, nw, best);
            }
        }
    }
}

/* ---------- stepping ---------- */

int sr_step(sr_robot_t *r, double h)
{
    if (!(h > 0))
        return -EINVAL;
    for (int i = 0; i < SR_NJ; i++) {
        sr_joint_t *j = &r->j[i];
        double v = i < SR_NQ ? dJointGetHingeAngleRate(r->hinge[i])
                             : dJointGetSliderPositionRate(r->slider[i - SR_NQ]);
        r->i_eff_A[i] = jio_drive_current(&r->drive[i], r->drive_timeout_s, h) * r->gain[i];
        double f = r->i_eff_A[i] * j->gain;
        /* gear losses oppose motion: eta driving, 1/eta back-driven */
        f = (f * v < 0 && fabs(v) >= 1e-3) ? f / j->eta : f * j->eta;
        f += r->extra[i];
        if (i < SR_NQ)
            dJointAddHingeTorque(r->hinge[i], f);
        else
            dJointAddSliderForce(r->slider[i - SR_NQ], f);
        /* implicit armature A and viscous b in one row (youbot_arm.c):
         * 1/cfm = A/h + b, target velocity A v / (h (A/h + b)) */
        double A = j->jm, b = r->friction ? j->visc : 0.0;
        if (A > 0 || b > 0) {
            double k = A / h + b;
            sr_set_row(i, r->row_inertia[i], dParamCFM, 1.0 / k);
            sr_set_row(i, r->row_inertia[i], dParamVel, (A / h) * v / k);
            sr_set_row(i, r->row_inertia[i], dParamFMax, SR_FMAX_ROW);
        }
        sr_set_row(i, r->row_coulomb[i], dParamFMax, r->friction ? j->coul : 0.0);
        if (r->servo_tau_s > 0) {
            double pos = i < SR_NQ ? r->q_unwrapped[i]
                                   : dJointGetSliderPosition(r->slider[i - SR_NQ]);
            double vs = (r->servo_target[i] - pos) / r->servo_tau_s;
            if (i < SR_NQ)
                dJointSetHingeParam(r->hinge[i], dParamVel, vs);
            else
                dJointSetSliderParam(r->slider[i - SR_NQ], dParamVel, vs);
        }
    }
    sr_grip_forces(r);
    sr_load_contacts(r);
    dWorldStep(r->world, h);
    r->t_s += h;
    for (int i = 0; i < SR_NQ; i++)
        r->q_unwrapped[i] += jio_unwrap_delta(&r->q_last_raw[i], dJointGetHingeAngle(r->hinge[i]));
    return 0;
}

void sr_grip_pose(const sr_robot_t *r, double p[3], double quat[4])
{
    sr_tf_t G;
    sr_grip_now(r, &G);
    memcpy(p, G.p, sizeof(G.p));
    sr_quat(G.R, quat);
}

void sr_load_pose(const sr_robot_t *r, double p[3], double quat[4])
{
    const dReal *pc = dBodyGetPosition(r->load);
    double R[9];
    sr_from_ode(dBodyGetRotation(r->load), R);
    for (int k = 0; k < 3; k++)
        p[k] = pc[k];
    sr_quat(R, quat);
}

/* ---------- pm_model_ops_t ---------- */

static int sr_op_create(const pp_file_t *params, const char *const *options, int n_options,
                        void **self, char *err, size_t err_len)
{
    sr_robot_t *r = NULL;
    if (!params) {
        snprintf(err, err_len, "service_robot: --params is required");
        return -EINVAL;
    }
    int rc = sr_create(params, options, n_options, &r, err, err_len);
    *self = r;
    return rc;
}

static void sr_op_destroy(void *self)
{
    sr_destroy(self);
}

static int sr_sense_joint(sr_robot_t *r, int node_id, uint64_t tick, hal_can_frame_t *out,
                          int max)
{
    int i = node_id - 1;
    const sr_joint_t *j = &r->j[i];
    double motor_rad, motor_rad_s;
    if (i < SR_NQ) {
        motor_rad = j->dir * j->ratio * r->q_unwrapped[i];
        motor_rad_s = j->dir * j->ratio * dJointGetHingeAngleRate(r->hinge[i]);
    } else {
        double k = 2.0 * SR_PI * j->tpm / j->cpr; /* motor rad per metre */
        motor_rad = j->dir * k * dJointGetSliderPosition(r->slider[i - SR_NQ]);
        motor_rad_s = j->dir * k * dJointGetSliderPositionRate(r->slider[i - SR_NQ]);
    }
    jio_sense_t js = {.joint = node_id, .motor_rad = motor_rad, .motor_rad_s = motor_rad_s,
                      .ticks_per_rev = j->cpr, .poles = j->poles, .noise_ticks = 0.0,
                      .supply_V = r->supply_V, .temp_C = r->temp_C};
    return jio_sense_frames(&js, tick, out, max);
}

static int sr_op_sense(void *self, int node_kind, int node_id, double t_s, uint64_t tick,
                       hal_can_frame_t *out, int max)
{
    sr_robot_t *r = self;
    (void)t_s;
    if (max < 1)
        return 0;
    if (node_kind == HIL_DBC_SIM_HELLO_NODE_KIND_JOINT_CHOICE && node_id >= 1 && node_id <= SR_NJ)
        return sr_sense_joint(r, node_id, tick, out, max);
    /* at each of robot_ctrl's ticks (its period, 10 ticks = 10 ms): robust to
     * a restarted node's new phase, which a tick % 10 rule would not be */
    if (node_kind == HIL_DBC_SIM_HELLO_NODE_KIND_ROBOT_CHOICE && node_id == r->robot_node) {
        struct hil_dbc_robot_grip_sense_t g = {0};
        double um = floor(sr_gap(r) * 1e6 + 0.5);
        g.gap_um = (uint16_t)(um > 65535.0 ? 65535.0 : um);
        g.magnet_power = (uint8_t)(r->magnet_power ? 1 : 0);
        g.grabbed = (uint8_t)(sr_grabbed(r) ? 1 : 0);
        out[0].id = HIL_DBC_ROBOT_GRIP_SENSE_FRAME_ID | HAL_CAN_EFF_FLAG;
        out[0].dlc = HIL_DBC_ROBOT_GRIP_SENSE_LENGTH;
        hil_dbc_robot_grip_sense_pack(out[0].data, &g, sizeof(out[0].data));
        return 1;
    }
    return 0;
}

static void sr_op_actuate(void *self, int node_kind, int node_id, const hal_can_frame_t *f)
{
    sr_robot_t *r = self;
    uint32_t id = f->id & HAL_CAN_EFF_MASK;
    /* a JOINT_DRIVE: the port's node is the joint it drives (not the frame's
     * joint field); one refused is ignored */
    if (jio_drive_rx(r->drive, SR_NJ, node_kind, node_id, f, 0) <= 0)
        return;
    if (node_kind == HIL_DBC_SIM_HELLO_NODE_KIND_ROBOT_CHOICE && node_id == r->robot_node &&
        id == HIL_DBC_ROBOT_GRIP_CMD_FRAME_ID) {
        struct hil_dbc_robot_grip_cmd_t g;
        if (hil_dbc_robot_grip_cmd_unpack(&g, f->data, f->dlc) == 0)
            r->magnet_on = g.magnet_on != 0;
    }
}

static void sr_op_safe_default(void *self, int node_kind, int node_id)
{
    sr_robot_t *r = self;
    /* a joint that missed its deadline: no current; the magnet's command is
     * latched on its board (it keeps the load) */
    if (node_kind == HIL_DBC_SIM_HELLO_NODE_KIND_JOINT_CHOICE && node_id >= 1 && node_id <= SR_NJ)
        r->drive[node_id - 1].i_A = 0.0;
}

static int sr_op_step(void *self, const pm_env_t *env, double dt_s)
{
    sr_robot_t *r = self;
    /* actuator_loss channel 0: a joint's current path gain; the robot
     * node's: the magnet's supply (lost below 0.5) */
    for (int i = 0; i < SR_NJ; i++) {
        double g = pm_actuator_gain(env, r->drive[i].node, 0);
        r->gain[i] = g < 0 ? 0 : (g > 1 ? 1 : g);
    }
    r->magnet_power = pm_actuator_gain(env, r->robot_node, 0) >= 0.5;
    return sr_step(r, dt_s);
}

static void sr_op_log_header(void *self, FILE *f)
{
    (void)self;
    fputs("t_s", f);
    for (int i = 1; i <= SR_NQ; i++)
        fprintf(f, ",q%d", i);
    for (int i = 1; i <= SR_NQ; i++)
        fprintf(f, ",qd%d", i);
    fputs(",px,py", f);
    for (int i = 1; i <= SR_NJ; i++)
        fprintf(f, ",i%d", i);
    fputs(",load_x,load_y,load_z,load_qw,load_qx,load_qy,load_qz,grip_x,grip_y,grip_z,grab,"
          "gap_mm\n",
          f);
}

static void sr_op_log_row(void *self, FILE *f, double t_s)
{
    sr_robot_t *r = self;
    double q[SR_NQ], qd[SR_NQ], p[2], pd[2], lp[3], lq[4], gp[3], gq[4];
    sr_get_state(r, q, qd, p, pd);
    sr_load_pose(r, lp, lq);
    sr_grip_pose(r, gp, gq);
    /* fprintf's bytes without its multi-precision path (fmt_fixed.h) */
    fmt_row_t row;
    fmt_row_begin(&row);
    fmt_row_f(&row, f, t_s, 6);
    for (int i = 0; i < SR_NQ; i++)
        fmt_row_g(&row, f, q[i], 9);
    for (int i = 0; i < SR_NQ; i++)
        fmt_row_g(&row, f, qd[i], 9);
    fmt_row_g(&row, f, p[0], 9);
    fmt_row_g(&row, f, p[1], 9);
    for (int i = 0; i < SR_NJ; i++)
        fmt_row_f(&row, f, r->i_eff_A[i], 4);
    const double pose[10] = {lp[0], lp[1], lp[2], lq[0], lq[1], lq[2], lq[3], gp[0], gp[1], gp[2]};
    for (int k = 0; k < 10; k++)
        fmt_row_f(&row, f, pose[k], 6);
    fmt_row_d(&row, f, sr_grabbed(r));
    fmt_row_f(&row, f, sr_gap(r) * 1e3, 4);
    fmt_row_end(&row, f);
}

const pm_model_ops_t pm_service_robot_ops = {
    .name = "service_robot",
    .create = sr_op_create,
    .destroy = sr_op_destroy,
    .sense = sr_op_sense,
    .actuate = sr_op_actuate,
    .safe_default = sr_op_safe_default,
    .step = sr_op_step,
    .log_header = sr_op_log_header,
    .log_row = sr_op_log_row,
};

/* ---------- combined models (plant/ode_models/robot_heli.c) ----------
 * The load beside another model's bodies: its body, its size, and the load's
 * vertex contact law against an open box carried by another body (the
 * helicopter's load platform as a container). service_robot.h. */

dBodyID sr_load_body(const sr_robot_t *r)
{
    return r->load;
}

double sr_load_size(const sr_robot_t *r)
{
    return r->load_a;
}

int sr_container_boxes(double size_x, double size_y, double size_z, double wall, double floor_z,
                       double slot_s, double slot_d, double lo[SR_NBOX][3], double hi[SR_NBOX][3])
{
    /* floor, far (back) wall, side walls; the front (towards the reference
     * point) and the top are open */
    double x0 = slot_d - slot_s / 2, x1 = x0 + size_x, w = wall, y = size_y / 2;
    double z0 = floor_z, z1 = floor_z + size_z;
    const double b[SR_NBOX][2][3] = {
        {{x0 - w, -y - w, z0 - w}, {x1 + w, y + w, z0}},
        {{x1, -y - w, z0}, {x1 + w, y + w, z1}},
        {{x0 - w, y, z0}, {x1 + w, y + w, z1}},
        {{x0 - w, -y - w, z0}, {x1 + w, -y, z1}},
    };
    for (int i = 0; i < SR_NBOX; i++)
        for (int k = 0; k < 3; k++) {
            lo[i][k] = b[i][0][k];
            hi[i][k] = b[i][1][k];
        }
    return SR_NBOX;
}

int sr_load_box_contact(sr_robot_t *r, const double l[3], const double lo[3], const double hi[3],
                        const double R[9], const double p[3], const double v[3], double f[3])
{
    sr_box_t bx;
    memcpy(bx.lo, lo, sizeof(bx.lo));
    memcpy(bx.hi, hi, sizeof(bx.hi));
    double nl[3], depth, nw[3];
    if (!sr_box_depth(l, &bx, nl, &depth))
        return 0;
    m3_mulv(R, nl, nw);
    return sr_contact_f(r, p, v, nw, depth, f);
}
