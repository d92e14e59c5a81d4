/*
 * helicopter.c - the WITAS helicopter ([WITAS-paper] §2.2) as an ODE multibody.
 *
 * Eleven parts (Fig. 5 skeleton): main body (with the reference cylinder
 * and the load platform rigidly merged into its mass), tilt stage X
 * (revolute about body Y), tilt stage Y (revolute about X), mast (rigid
 * joint on stage Y), main rotor (revolute about the mast), tail rotor
 * (revolute), door (revolute), left and right landing gear (prismatic,
 * spring-damper). Revolute joints are driven by PD motors
 * t = k (qref - q) + d (dqref - dq) (the paper's law; for the spinning
 * rotors qref moves at the reference speed, for the door and tilt stages
 * dqref = 0). The rotor force acts at the hub along the tilted mast axis,
 * the tail force at the tail along body +y. Ground: four gear contact
 * points with the paper's law (spring-damper normal force, viscous
 * friction tangential) on a terrain height function; hull points (box
 * corners, tail, hub, load) use the same law so a crash rests on the
 * ground. Wind: constant + seeded Ornstein-Uhlenbeck + 1-cos gusts, as a
 * drag force relative to the air and a random torque. Load: a box held
 * by four stiff springs at the floor connectors.
 *
 * Axes: world x east, y north, z up; body x forward, y left, z up.
 * Attitude reported as ZYX Euler angles (yaw about Z, pitch about Y
 * positive nose down, roll about X). Options: docs/helicopter.md.
 */
#include <errno.h>
#include <math.h>
#include <ode/ode.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hil_dbc.h"
#include "hil_dbc_scale.h"
#include "fmt_fixed.h"
#include "helicopter.h"
#include "m3.h"
#include "model.h"

#define HK_FLIGHT HIL_DBC_SIM_HELLO_NODE_KIND_FLIGHT_CHOICE
#define HIST 256
#define N_HULL 8

typedef struct snap {
    double pos[3], vel[3], att[3], rate[3], agl;
    int contact;
    /* the body's rotation (row-major 3x3) and world angular velocity: att and rate
     * are made from them when the snapshot is read (snap_read), not every tick */
    double R[9], w[3];
    int ready;
} snap_t;

typedef struct heli {
    /* parameters */
    double g, erp, cfm;
    int merge_rigid; /* 1: the mast is merged into tilt stage Y (no ODE fixed joint) */
    int merge_parts; /* 1: the door and the tail rotor are masses of the body (no ODE hinges) */
    int merge_gimbal; /* 1: the tilt stages are one ODE universal joint, stage X a mass of stage Y */
    double body_mass, bx, by, bz;
    double tilt_hz, tilt_k, tilt_d, tilt_max;
    double hub_z, spin, rk, rd, kq, thrust_max;
    double tail_arm, tail_z, tail_spin, tk, td, tail_max;
    double door_angle, door_k, door_d;
    double gear_y, gear_xf, gear_xr, gear_drop, gear_k, gear_d, gear_travel;
    double gc, gd, gfric;
    int terrain; /* 0 flat, 1 table, 2 slope */
    double tab_h, tab_x0, tab_x1, tab_y0, tab_y1, slope, slope_x0;
    double drag, ang_drag;
    int wind_mode; /* 0 none 1 constant 2 random 3 gusts */
    double wvx, wvy, wsigma, wtau, gust, gust_period, gust_len, tq_sigma;
    int load_on;
    double load_m, load_size, load_h, load_k, load_d, platform_z;
    double n_pos, n_vel, n_att, n_rate, n_agl, delay_s;
    double loss_at_s;
    /* made once from the parameters (heli_create): tan(slope) and the slope normal's
     * z (terrain_h), the wind heading's cos and sin (gusts), the Ornstein-Uhlenbeck
     * factors for a step of ou_dt (random wind) */
    double slope_tan, slope_nz, wind_c, wind_s, ou_dt, ou_a, ou_b;
    int loss_all; /* 0: navigation (position, velocity, altimeter) 1: every sensor */
    /* ODE */
    dWorldID w;
    dBodyID body, stx, sty, mast, rotor, tail, door, gear[2], load;
    dJointID jtx, jty, jmast, jrot, jtail, jdoor, jgear[2];
    dJointID jtilt; /* merge_gimbal: the universal joint (axis 1 body X on stage Y, axis 2 body Y on the body) */
    double rot_q, rot_qref, tail_q, tail_qref;
    /* merge_parts: the fuselage box's centre in the body's frame (origin the merged
     * centre of mass), the tail rotor's spin angular momentum (N m s, along body y) */
    double com_off[3], tail_h;
    /* inputs */
    double f_main, f_tail, tilt_x, tilt_y;
    /* environment */
    double wind[3], ou[2];
    uint64_t rng_wind, rng_sens;
    double t;
    int contacts, hull_contact;
    /* sensor history */
    snap_t hist[HIST];
    unsigned head;
    unsigned delay_steps;
    double dt_last;
    uint64_t act_frames;
    uint64_t io_rejected;  /* HELI_ACT from another port than the flight controller's */
    int fc_node; /* node id of the flight controller (pm_actuator_gain) */
} heli_t;

/* ---- random numbers: xorshift64*, Box-Muller ----------------------------- */

static double rnd_u(uint64_t *s)
{
    *s ^= *s >> 12;
    *s ^= *s << 25;
    *s ^= *s >> 27;
    return (double)((*s * 2685821657736338717ull) >> 11) / 9007199254740992.0;
}

static double rnd_n(uint64_t *s)
{
    double u1 = rnd_u(s), u2 = rnd_u(s);
    if (u1 < 1e-300) u1 = 1e-300;
    return sqrt(-2.0 * log(u1)) * cos(2.0 * M_PI * u2);
}

/* ---- terrain -------------------------------------------------------------- */

static double terrain_h(const heli_t *h, double x, double y, double n[3])
{
    n[0] = 0; n[1] = 0; n[2] = 1;
    if (h->terrain == 1) {
        if (x >= h->tab_x0 && x <= h->tab_x1 && y >= h->tab_y0 && y <= h->tab_y1) return h->tab_h;
        return 0.0;
    }
    if (h->terrain == 2 && x > h->slope_x0) {
        double s = h->slope_tan, k = h->slope_nz;
        n[0] = -s * k; n[2] = k;
        return (x - h->slope_x0) * s;
    }
    return 0.0;
}

/* The paper's contact law at one point of body b; returns 1 when touching. */
static int contact(heli_t *h, dBodyID b, double lx, double ly, double lz)
{
    dVector3 p, v;
    if (b == h->body && h->merge_parts) { lx += h->com_off[0]; ly += h->com_off[1]; lz += h->com_off[2]; }
    dBodyGetRelPointPos(b, lx, ly, lz, p);
    dBodyGetRelPointVel(b, lx, ly, lz, v);
    double n[3];
    double s0 = terrain_h(h, p[0], p[1], n);
    double depth = (s0 - p[2]) * n[2];
    if (depth <= 0) return 0;
    double vn = v[0] * n[0] + v[1] * n[1] + v[2] * n[2];
    double fn = h->gc * depth - h->gd * vn;
    if (fn < 0) fn = 0;
    double f[3];
    for (int i = 0; i < 3; i++) f[i] = fn * n[i] - h->gfric * (v[i] - vn * n[i]);
    dBodyAddForceAtPos(b, f[0], f[1], f[2], p[0], p[1], p[2]);
    return 1;
}

/* ---- parameters ----------------------------------------------------------- */

typedef struct pget {
    const pp_file_t *pf;
    char *err;
    size_t err_len;
    int rc;
} pget_t;

static double P(pget_t *g, const char *sec, const char *key, const char *unit)
{
    double v = 0;
    if (g->rc) return 0;
    if (pp_get(g->pf, sec, key, unit, &v, g->err, g->err_len) < 0) g->rc = -EINVAL;
    return v;
}

static int pick(const char *s, const char *const *names, int n)
{
    for (int i = 0; i < n; i++)
        if (!strcmp(s, names[i])) return i;
    return -1;
}

static const char *const k_terrains[] = { "flat", "table", "slope" };
static const char *const k_winds[] = { "none", "constant", "random", "gusts" };

static int load_params(heli_t *h, const pp_file_t *pf, char *err, size_t err_len)
{
    pget_t g = { pf, err, err_len, 0 };
    h->g = P(&g, "solver", "gravity", "m/s^2");
    h->erp = P(&g, "solver", "erp", "-");
    h->cfm = P(&g, "solver", "cfm", "-");
    h->merge_rigid = P(&g, "solver", "merge_rigid", "-") != 0;
    h->merge_parts = P(&g, "solver", "merge_parts", "-") != 0;
    h->merge_gimbal = P(&g, "solver", "merge_gimbal", "-") != 0;
    h->body_mass = P(&g, "body", "mass", "kg") + P(&g, "ref_cylinder", "mass", "kg") +
                   P(&g, "load_platform", "mass", "kg");
    h->bx = P(&g, "body", "size_x", "m");
    h->by = P(&g, "body", "size_y", "m");
    h->bz = P(&g, "body", "size_z", "m");
    h->platform_z = P(&g, "load_platform", "z", "m");
    h->tilt_hz = P(&g, "tilt", "hinge_z", "m");
    h->tilt_k = P(&g, "tilt", "k", "N*m/rad");
    h->tilt_d = P(&g, "tilt", "d", "N*m*s/rad");
    h->tilt_max = P(&g, "tilt", "max", "rad");
    h->hub_z = P(&g, "main_rotor", "hub_z", "m");
    h->spin = P(&g, "main_rotor", "spin", "rad/s");
    h->rk = P(&g, "main_rotor", "k", "N*m/rad");
    h->rd = P(&g, "main_rotor", "d", "N*m*s/rad");
    h->kq = P(&g, "main_rotor", "torque_per_thrust", "m");
    h->thrust_max = P(&g, "main_rotor", "thrust_max", "N");
    h->tail_arm = P(&g, "tail_rotor", "arm", "m");
    h->tail_z = P(&g, "tail_rotor", "z", "m");
    h->tail_spin = P(&g, "tail_rotor", "spin", "rad/s");
    h->tk = P(&g, "tail_rotor", "k", "N*m/rad");
    h->td = P(&g, "tail_rotor", "d", "N*m*s/rad");
    h->tail_max = P(&g, "tail_rotor", "force_max", "N");
    h->door_angle = P(&g, "door", "angle", "rad");
    h->door_k = P(&g, "door", "k", "N*m/rad");
    h->door_d = P(&g, "door", "d", "N*m*s/rad");
    h->gear_y = P(&g, "gear", "y", "m");
    h->gear_xf = P(&g, "gear", "x_front", "m");
    h->gear_xr = P(&g, "gear", "x_rear", "m");
    h->gear_drop = P(&g, "gear", "drop", "m");
    h->gear_k = P(&g, "gear", "k", "N/m");
    h->gear_d = P(&g, "gear", "d", "N*s/m");
    h->gear_travel = P(&g, "gear", "travel", "m");
    h->gc = P(&g, "ground", "c", "N/m");
    h->gd = P(&g, "ground", "d", "N*s/m");
    h->gfric = P(&g, "ground", "cfric", "N*s/m");
    h->tab_h = P(&g, "ground", "table_height", "m");
    h->tab_x0 = P(&g, "ground", "table_x0", "m");
    h->tab_x1 = P(&g, "ground", "table_x1", "m");
    h->tab_y0 = P(&g, "ground", "table_y0", "m");
    h->tab_y1 = P(&g, "ground", "table_y1", "m");
    h->slope = P(&g, "ground", "slope_deg", "deg") * M_PI / 180.0;
    h->slope_x0 = P(&g, "ground", "slope_x0", "m");
    h->drag = P(&g, "aero", "drag", "N*s/m");
    h->ang_drag = P(&g, "aero", "angular_drag", "N*m*s/rad");
    h->wvx = P(&g, "wind", "vx", "m/s");
    h->wvy = P(&g, "wind", "vy", "m/s");
    h->wsigma = P(&g, "wind", "sigma", "m/s");
    h->wtau = P(&g, "wind", "tau", "s");
    h->gust = P(&g, "wind", "gust", "m/s");
    h->gust_period = P(&g, "wind", "gust_period", "s");
    h->gust_len = P(&g, "wind", "gust_length", "s");
    h->tq_sigma = P(&g, "wind", "torque_sigma", "N*m");
    h->rng_wind = (uint64_t)P(&g, "wind", "seed", "-") * 0x9E3779B97F4A7C15ull + 1;
    h->load_on = P(&g, "load", "attach", "-") != 0;
    h->load_m = P(&g, "load", "mass", "kg");
    h->load_size = P(&g, "load", "size", "m");
    h->load_h = P(&g, "load", "height", "m");
    h->load_k = P(&g, "load", "k", "N/m");
    h->load_d = P(&g, "load", "d", "N*s/m");
    h->n_pos = P(&g, "sensors", "noise_pos", "m");
    h->n_vel = P(&g, "sensors", "noise_vel", "m/s");
    h->n_att = P(&g, "sensors", "noise_att", "rad");
    h->n_rate = P(&g, "sensors", "noise_rate", "rad/s");
    h->n_agl = P(&g, "sensors", "noise_agl", "m");
    h->delay_s = P(&g, "sensors", "delay", "s");
    h->rng_sens = (uint64_t)P(&g, "sensors", "seed", "-") * 0x9E3779B97F4A7C15ull + 3;
    if (g.rc) return g.rc;
    const char *txt = NULL;
    if (pp_get_text(pf, "ground", "terrain", &txt, err, err_len) < 0) return -EINVAL;
    if ((h->terrain = pick(txt, k_terrains, 3)) < 0) {
        snprintf(err, err_len, "%s: ground.terrain '%s': want flat, table or slope", pf->path, txt);
        return -EINVAL;
    }
    if (pp_get_text(pf, "wind", "mode", &txt, err, err_len) < 0) return -EINVAL;
    if ((h->wind_mode = pick(txt, k_winds, 4)) < 0) {
        snprintf(err, err_len, "%s: wind.mode '%s': want none, constant, random or gusts", pf->path, txt);
        return -EINVAL;
    }
    return 0;
}

static int opt_num(const char *key, const char *val, double *out, char *err, size_t err_len)
{
    char *end = NULL;
    double v = strtod(val, &end);
    if (end == val || *end || !isfinite(v)) {
        snprintf(err, err_len, "--model-opt %s=%s: not a number", key, val);
        return -EINVAL;
    }
    *out = v;
    return 0;
}

static int apply_options(heli_t *h, const char *const *opts, int n, char *err, size_t err_len)
{
    for (int i = 0; i < n; i++) {
        char key[64];
        const char *eq = strchr(opts[i], '=');
        if (!eq || eq == opts[i] || (size_t)(eq - opts[i]) >= sizeof key) {
            snprintf(err, err_len, "--model-opt '%s': want KEY=VALUE", opts[i]);
            return -EINVAL;
        }
        memcpy(key, opts[i], (size_t)(eq - opts[i]));
        key[eq - opts[i]] = 0;
        const char *val = eq + 1;
        double v = 0;
        if (!strcmp(key, "terrain")) {
            if ((h->terrain = pick(val, k_terrains, 3)) < 0) {
                snprintf(err, err_len, "--model-opt terrain=%s: want flat, table or slope", val);
                return -EINVAL;
            }
        } else if (!strcmp(key, "wind")) {
            if ((h->wind_mode = pick(val, k_winds, 4)) < 0) {
                snprintf(err, err_len, "--model-opt wind=%s: want none, constant, random or gusts", val);
                return -EINVAL;
            }
        } else if (!strcmp(key, "load")) {
            if (strcmp(val, "on") && strcmp(val, "off")) {
                snprintf(err, err_len, "--model-opt load=%s: want on or off", val);
                return -EINVAL;
            }
            h->load_on = !strcmp(val, "on");
        } else if (!strcmp(key, "noise")) {
            if (strcmp(val, "off") && strcmp(val, "on")) {
                snprintf(err, err_len, "--model-opt noise=%s: want on or off", val);
                return -EINVAL;
            }
            if (!strcmp(val, "off")) h->n_pos = h->n_vel = h->n_att = h->n_rate = h->n_agl = 0;
        } else {
            if (opt_num(key, val, &v, err, err_len)) return -EINVAL;
            if (!strcmp(key, "seed")) {
                h->rng_wind = (uint64_t)v * 0x9E3779B97F4A7C15ull + 1;
                h->rng_sens = (uint64_t)v * 0x9E3779B97F4A7C15ull + 3;
            } else if (!strcmp(key, "delay_ms")) {
                if (v < 0 || v > 200) { snprintf(err, err_len, "--model-opt delay_ms=%s: want 0..200", val); return -EINVAL; }
                h->delay_s = v / 1000.0;
            } else if (!strcmp(key, "slope_deg")) {
                if (v < 0 || v > 60) { snprintf(err, err_len, "--model-opt slope_deg=%s: want 0..60", val); return -EINVAL; }
                h->slope = v * M_PI / 180.0;
            } else if (!strcmp(key, "merge_rigid")) {
                h->merge_rigid = v != 0;
            } else if (!strcmp(key, "merge_parts")) {
                h->merge_parts = v != 0;
            } else if (!strcmp(key, "merge_gimbal")) {
                h->merge_gimbal = v != 0;
            } else if (!strcmp(key, "slope_x0")) {
                h->slope_x0 = v;
            } else if (!strcmp(key, "wind_vx")) {
                h->wvx = v;
            } else if (!strcmp(key, "wind_vy")) {
                h->wvy = v;
            } else if (!strcmp(key, "sensor_loss_at_s")) {
                h->loss_at_s = v;
            } else if (!strcmp(key, "sensor_loss_all")) {
                h->loss_all = v != 0;
            } else {
                snprintf(err, err_len,
                         "--model-opt %s: unknown (terrain, wind, wind_vx, wind_vy, load, noise, seed, "
                         "delay_ms, slope_deg, slope_x0, sensor_loss_at_s, sensor_loss_all, merge_rigid, "
                         "merge_parts, merge_gimbal)", key);
                return -EINVAL;
            }
        }
    }
    return 0;
}

/* ---- building the multibody ---------------------------------------------- */

static dBodyID box_body(heli_t *h, double m, double sx, double sy, double sz, double x, double y, double z)
{
    dBodyID b = dBodyCreate(h->w);
    dMass ms;
    dMassSetBoxTotal(&ms, m, sx, sy, sz);
    dBodySetMass(b, &ms);
    dBodySetPosition(b, x, y, z);
    return b;
}

/* A box of mass m spinning fast about its axis ax (0 x, 1 y, 2 z) on a body: that
 * body sees the box's inertia averaged over a turn (the two other moments alike);
 * the spin's angular momentum is I[ax] times the spin speed (heli_step's gyroscopic
 * torque). */
static void spun_box(dMass *ms, double m, double sx, double sy, double sz, int ax)
{
    double s2[3] = { sx * sx, sy * sy, sz * sz }, in[3];
    for (int i = 0; i < 3; i++) in[i] = m * (s2[(i + 1) % 3] + s2[(i + 2) % 3]) / 12.0;
    int a = (ax + 1) % 3, b = (ax + 2) % 3;
    in[a] = in[b] = 0.5 * (in[a] + in[b]);
    dMassSetParameters(ms, m, 0, 0, 0, in[0], in[1], in[2], 0, 0, 0);
}

static dJointID hinge(heli_t *h, dBodyID a, dBodyID b, double x, double y, double z, double ax, double ay, double az)
{
    dJointID j = dJointCreateHinge(h->w, 0);
    dJointAttach(j, a, b);
    dJointSetHingeAnchor(j, x, y, z);
    dJointSetHingeAxis(j, ax, ay, az);
    return j;
}

static int build(heli_t *h, const pp_file_t *pf, char *err, size_t err_len)
{
    pget_t g = { pf, err, err_len, 0 };
    double stage_m = P(&g, "tilt", "stage_mass", "kg");
    double mast_m = P(&g, "mast", "mass", "kg");
    double rotor_m = P(&g, "main_rotor", "mass", "kg");
    double rotor_r = P(&g, "main_rotor", "radius", "m");
    double tail_m = P(&g, "tail_rotor", "mass", "kg");
    double tail_r = P(&g, "tail_rotor", "radius", "m");
    double door_m = P(&g, "door", "mass", "kg");
    double door_x = P(&g, "door", "size_x", "m");
    double door_z = P(&g, "door", "size_z", "m");
    double gear_m = P(&g, "gear", "mass", "kg");
    double sx = P(&g, "body", "start_x", "m"), sy = P(&g, "body", "start_y", "m");
    if (g.rc) return g.rc;

    h->w = dWorldCreate();
    dWorldSetGravity(h->w, 0, 0, -h->g);
    dWorldSetERP(h->w, h->erp);
    dWorldSetCFM(h->w, h->cfm);
    double n[3];
    double z0 = terrain_h(h, sx, sy, n) + h->gear_drop + 0.01;
    double x0 = sx, y0 = sy;

    double mast_len = h->hub_z - h->tilt_hz, mast_zc = z0 + 0.5 * (h->tilt_hz + h->hub_z);
    if (h->merge_parts) {
        /* The door (held at its angle by its PD motor) and the tail rotor (spinning at
         * its reference speed; its angular momentum acts as a gyroscopic torque in
         * heli_step) are masses of the body. ODE's step costs about the cube of its
         * constraint rows: 2 hinges fewer is 10 rows fewer (35 -> 25). The body's
         * frame is the fuselage box's moved to the merged centre of mass (com_off:
         * the box centre in that frame). */
        dMass mb, md, mt;
        dMassSetBoxTotal(&mb, h->body_mass, h->bx, h->by, h->bz);
        dMassSetBoxTotal(&md, door_m, door_x, 0.02, door_z);
        dMatrix3 rd;
        dRFromAxisAndAngle(rd, 0, 0, 1, h->door_angle);
        dMassRotate(&md, rd);
        dMassTranslate(&md, 0.5 * door_x * (1 - cos(h->door_angle)), 0.5 * h->by + 0.02 - 0.5 * door_x * sin(h->door_angle), 0);
        spun_box(&mt, tail_m, 2 * tail_r, 0.02, 0.05, 1);
        h->tail_h = mt.I[1 * 4 + 1] * h->tail_spin;
        dMassTranslate(&mt, -h->tail_arm, 0, h->tail_z);
        dMassAdd(&mb, &md);
        dMassAdd(&mb, &mt);
        for (int i = 0; i < 3; i++) h->com_off[i] = -mb.c[i];
        dMassTranslate(&mb, -mb.c[0], -mb.c[1], -mb.c[2]);
        h->body = dBodyCreate(h->w);
        dBodySetMass(h->body, &mb);
        dBodySetPosition(h->body, x0 - h->com_off[0], y0 - h->com_off[1], z0 - h->com_off[2]);
    } else {
        h->body = box_body(h, h->body_mass, h->bx, h->by, h->bz, x0, y0, z0);
    }
    /* merge_gimbal: the two tilt stages (alike, centred on the tilt hinge) are one
     * mass on stage Y, the hinges between them and the body an ODE universal joint
     * (4 constraint rows instead of 10, one body fewer) */
    double sty_m = h->merge_gimbal ? 2 * stage_m : stage_m;
    if (!h->merge_gimbal) h->stx = box_body(h, stage_m, 0.1, 0.1, 0.05, x0, y0, z0 + h->tilt_hz);
    if (h->merge_rigid) {
        /* stage Y and the mast rigidly joined: one ODE body (ODE's advice for fixed
         * joints; it saves 6 constraint rows per step), centre of mass between them */
        dMass ms, mm;
        dMassSetBoxTotal(&ms, sty_m, 0.1, 0.1, 0.05);
        dMassSetBoxTotal(&mm, mast_m, 0.04, 0.04, mast_len);
        double zc = (sty_m * (z0 + h->tilt_hz) + mast_m * mast_zc) / (sty_m + mast_m);
        dMassTranslate(&ms, 0, 0, z0 + h->tilt_hz - zc);
        dMassTranslate(&mm, 0, 0, mast_zc - zc);
        dMassAdd(&ms, &mm);
        dMassTranslate(&ms, -ms.c[0], -ms.c[1], -ms.c[2]);
        h->sty = dBodyCreate(h->w);
        dBodySetMass(h->sty, &ms);
        dBodySetPosition(h->sty, x0, y0, zc);
        h->mast = h->sty;
    } else {
        h->sty = box_body(h, sty_m, 0.1, 0.1, 0.05, x0, y0, z0 + h->tilt_hz);
        h->mast = box_body(h, mast_m, 0.04, 0.04, mast_len, x0, y0, mast_zc);
    }
    h->rotor = box_body(h, rotor_m, 2 * rotor_r, 0.1, 0.02, x0, y0, z0 + h->hub_z);
    if (!h->merge_parts) {
        h->tail = box_body(h, tail_m, 2 * tail_r, 0.02, 0.05, x0 - h->tail_arm, y0, z0 + h->tail_z);
        h->door = box_body(h, door_m, door_x, 0.02, door_z, x0, y0 + 0.5 * h->by + 0.02, z0);
    }
    for (int s = 0; s < 2; s++) {
        double yy = s == 0 ? h->gear_y : -h->gear_y;
        h->gear[s] = box_body(h, gear_m, h->gear_xf - h->gear_xr + 0.2, 0.05, 0.05, x0, y0 + yy, z0 - h->gear_drop);
    }
    /* tilt stage X about body Y, stage Y about X, on the mast axis: thrust along the
     * mast passes through both hinges, so only inertia loads the tilt servos */
    if (h->merge_gimbal) {
        h->jtilt = dJointCreateUniversal(h->w, 0);
        dJointAttach(h->jtilt, h->sty, h->body);
        dJointSetUniversalAnchor(h->jtilt, x0, y0, z0 + h->tilt_hz);
        dJointSetUniversalAxis1(h->jtilt, 1, 0, 0);
        dJointSetUniversalAxis2(h->jtilt, 0, 1, 0);
        dJointSetUniversalParam(h->jtilt, dParamLoStop, -h->tilt_max - 0.05);
        dJointSetUniversalParam(h->jtilt, dParamHiStop, h->tilt_max + 0.05);
        dJointSetUniversalParam(h->jtilt, dParamLoStop2, -h->tilt_max - 0.05);
        dJointSetUniversalParam(h->jtilt, dParamHiStop2, h->tilt_max + 0.05);
    } else {
        h->jtx = hinge(h, h->stx, h->body, x0, y0, z0 + h->tilt_hz, 0, 1, 0);
        h->jty = hinge(h, h->sty, h->stx, x0, y0, z0 + h->tilt_hz, 1, 0, 0);
        dJointSetHingeParam(h->jtx, dParamLoStop, -h->tilt_max - 0.05);
        dJointSetHingeParam(h->jtx, dParamHiStop, h->tilt_max + 0.05);
        dJointSetHingeParam(h->jty, dParamLoStop, -h->tilt_max - 0.05);
        dJointSetHingeParam(h->jty, dParamHiStop, h->tilt_max + 0.05);
    }
    if (!h->merge_rigid) {
        h->jmast = dJointCreateFixed(h->w, 0);
        dJointAttach(h->jmast, h->mast, h->sty);
        dJointSetFixed(h->jmast);
    }
    h->jrot = hinge(h, h->rotor, h->mast, x0, y0, z0 + h->hub_z, 0, 0, 1);
    if (!h->merge_parts) {
        h->jtail = hinge(h, h->tail, h->body, x0 - h->tail_arm, y0, z0 + h->tail_z, 0, 1, 0);
        h->jdoor = hinge(h, h->door, h->body, x0 + 0.5 * door_x, y0 + 0.5 * h->by + 0.02, z0, 0, 0, 1);
    }
    for (int s = 0; s < 2; s++) {
        h->jgear[s] = dJointCreateSlider(h->w, 0);
        dJointAttach(h->jgear[s], h->gear[s], h->body);
        dJointSetSliderAxis(h->jgear[s], 0, 0, 1);
        dJointSetSliderParam(h->jgear[s], dParamLoStop, -h->gear_travel);
        dJointSetSliderParam(h->jgear[s], dParamHiStop, h->gear_travel);
    }
    if (h->load_on) {
        double lz = z0 + h->platform_z - 0.5 * h->load_h;
        h->load = box_body(h, h->load_m, h->load_size, h->load_size, h->load_h, x0, y0, lz);
    }
    return 0;
}

/* ---- state ---------------------------------------------------------------- */

/* A point of the fuselage box (its frame: origin the box centre) in the world. */
static void fuselage_point(const heli_t *h, double lx, double ly, double lz, dVector3 p)
{
    dBodyGetRelPointPos(h->body, lx + h->com_off[0], ly + h->com_off[1], lz + h->com_off[2], p);
}

/* The snapshot at hist[idx] with its attitude and body rates (made once). */
static const snap_t *snap_read(heli_t *h, unsigned idx)
{
    snap_t *s = &h->hist[idx];
    if (!s->ready) {
        const double *R = s->R, *wv = s->w;
        /* ZYX Euler angles of R = Rz(yaw) Ry(pitch) Rx(roll) */
        double r20 = R[6], r21 = R[7], r22 = R[8], r10 = R[3], r00 = R[0];
        if (r20 > 1) r20 = 1;
        if (r20 < -1) r20 = -1;
        s->att[0] = atan2(r21, r22);
        s->att[1] = -asin(r20);
        s->att[2] = atan2(r10, r00);
        /* body rates: R^T w */
        for (int i = 0; i < 3; i++) s->rate[i] = R[0 * 3 + i] * wv[0] + R[1 * 3 + i] * wv[1] + R[2 * 3 + i] * wv[2];
        s->ready = 1;
    }
    return s;
}

static void snapshot(heli_t *h, snap_t *s)
{
    const dReal *p = dBodyGetPosition(h->body), *v = dBodyGetLinearVel(h->body);
    const dReal *R = dBodyGetRotation(h->body), *wv = dBodyGetAngularVel(h->body);
    dVector3 pc, vc;
    if (h->merge_parts) { /* the box centre, as without the merge, not the merged centre of mass */
        fuselage_point(h, 0, 0, 0, pc);
        dBodyGetRelPointVel(h->body, h->com_off[0], h->com_off[1], h->com_off[2], vc);
        p = pc;
        v = vc;
    }
    for (int i = 0; i < 3; i++) {
        s->pos[i] = p[i];
        s->vel[i] = v[i];
        s->w[i] = wv[i];
        for (int k = 0; k < 3; k++) s->R[3 * i + k] = R[4 * i + k];
    }
    s->ready = 0;
    double n[3], lowest = 1e9;
    for (int g = 0; g < 2; g++)
        for (int k = 0; k < 2; k++) {
            dVector3 q;
            dBodyGetRelPointPos(h->gear[g], k ? h->gear_xf : h->gear_xr, 0, 0, q);
            double a = q[2] - terrain_h(h, q[0], q[1], n);
            if (a < lowest) lowest = a;
        }
    s->agl = lowest < 0 ? 0 : lowest;
    s->contact = h->contacts > 0;
}

static void update_wind(heli_t *h, double dt)
{
    h->wind[0] = h->wind[1] = h->wind[2] = 0;
    if (h->wind_mode == 0) return;
    h->wind[0] = h->wvx;
    h->wind[1] = h->wvy;
    if (h->wind_mode == 2) {
        /* Ornstein-Uhlenbeck: stationary sigma, correlation time tau */
        if (dt != h->ou_dt) {
            h->ou_dt = dt;
            h->ou_a = exp(-dt / h->wtau);
            h->ou_b = h->wsigma * sqrt(1 - h->ou_a * h->ou_a);
        }
        double a = h->ou_a, b = h->ou_b;
        for (int i = 0; i < 2; i++) h->ou[i] = a * h->ou[i] + b * rnd_n(&h->rng_wind);
        h->wind[0] += h->ou[0];
        h->wind[1] += h->ou[1];
    } else if (h->wind_mode == 3) {
        double ph = fmod(h->t, h->gust_period);
        if (ph < h->gust_len) {
            double gs = 0.5 * h->gust * (1 - cos(2 * M_PI * ph / h->gust_len));
            h->wind[0] += gs * h->wind_c;
            h->wind[1] += gs * h->wind_s;
        }
    }
}

/* ---- pm_model_ops_t --------------------------------------------------------- */

static int ode_refs;

static int heli_create(const pp_file_t *params, const char *const *options, int n_options, void **self,
                       char *err, size_t err_len)
{
    if (!params) {
        snprintf(err, err_len, "helicopter: --params is required");
        return -EINVAL;
    }
    heli_t *h = calloc(1, sizeof *h);
    if (!h) return -ENOMEM;
    h->loss_at_s = -1;
    int rc = load_params(h, params, err, err_len);
    if (!rc) rc = apply_options(h, options, n_options, err, err_len);
    if (rc) { free(h); return rc; }
    h->slope_tan = tan(h->slope);
    h->slope_nz = 1.0 / sqrt(1.0 + h->slope_tan * h->slope_tan);
    double hd = atan2(h->wvy, h->wvx);
    h->wind_c = cos(hd);
    h->wind_s = sin(hd);
    if (ode_refs++ == 0) dInitODE2(0);
    rc = build(h, params, err, err_len);
    if (rc) { free(h); return rc; }
    h->rot_q = h->rot_qref = 0;
    snapshot(h, &h->hist[0]);
    for (unsigned i = 1; i < HIST; i++) h->hist[i] = h->hist[0];
    h->dt_last = 0.001;
    *self = h;
    return 0;
}

static void heli_destroy(void *self)
{
    heli_t *h = self;
    if (!h) return;
    dWorldDestroy(h->w);
    if (--ode_refs == 0) dCloseODE();
    free(h);
}

/* Physical value -> raw signal value by the DBC's scale and offset
 * (hil_dbc_scale.h), rounded half away from zero, saturated to the raw range. */
static long long to_raw(double v, double offset, double per_unit, double raw_min, double raw_max)
{
    return llround(fmax(raw_min, fmin(raw_max, (v - offset) * per_unit)));
}

#define HELI_RAW(v, sig) to_raw((v), sig##_OFFSET, sig##_PER_UNIT, sig##_RAW_MIN, sig##_RAW_MAX)
#define HELI_PHYS(raw, sig) ((double)(raw) * sig##_SCALE + sig##_OFFSET)
#define HELI_FRAME(f, msg)                                             \
    do {                                                               \
        (f).id = msg##_FRAME_ID | (msg##_IS_EXTENDED ? HAL_CAN_EFF_FLAG : 0u); \
        (f).dlc = msg##_LENGTH;                                        \
    } while (0)

static int heli_sense(void *self, int node_kind, int node_id, double t_s, uint64_t tick, hal_can_frame_t *out,
                      int max)
{
    heli_t *h = self;
    (void)node_id; (void)tick;
    if (node_kind != HK_FLIGHT || max < 5) return 0;
    unsigned d = (unsigned)llround(h->delay_s / h->dt_last);
    if (d >= HIST) d = HIST - 1;
    const snap_t *s = snap_read(h, (h->head + HIST - d) % HIST);
    int lost = h->loss_at_s >= 0 && t_s >= h->loss_at_s;
    int valid = !lost;                    /* navigation frames */
    int valid_imu = !(lost && h->loss_all); /* attitude and rates */
    uint64_t *r = &h->rng_sens;
    int n = 0;
    {
        struct hil_dbc_heli_pos_t m = { 0 };
        double x = s->pos[0] + h->n_pos * rnd_n(r), y = s->pos[1] + h->n_pos * rnd_n(r), z = s->pos[2] + h->n_pos * rnd_n(r);
        m.x = (int32_t)HELI_RAW(x, HIL_DBC_HELI_POS_X);
        m.y = (int32_t)HELI_RAW(y, HIL_DBC_HELI_POS_Y);
        m.z = (int32_t)HELI_RAW(z, HIL_DBC_HELI_POS_Z);
        m.valid = (uint8_t)valid;
        HELI_FRAME(out[n], HIL_DBC_HELI_POS);
        hil_dbc_heli_pos_pack(out[n].data, &m, out[n].dlc);
        n++;
    }
    {
        struct hil_dbc_heli_vel_t m = { 0 };
        m.vx = (int16_t)HELI_RAW(s->vel[0] + h->n_vel * rnd_n(r), HIL_DBC_HELI_VEL_VX);
        m.vy = (int16_t)HELI_RAW(s->vel[1] + h->n_vel * rnd_n(r), HIL_DBC_HELI_VEL_VY);
        m.vz = (int16_t)HELI_RAW(s->vel[2] + h->n_vel * rnd_n(r), HIL_DBC_HELI_VEL_VZ);
        m.valid = (uint8_t)valid;
        HELI_FRAME(out[n], HIL_DBC_HELI_VEL);
        hil_dbc_heli_vel_pack(out[n].data, &m, out[n].dlc);
        n++;
    }
    {
        struct hil_dbc_heli_att_t m = { 0 };
        m.roll = (int16_t)HELI_RAW(s->att[0] + h->n_att * rnd_n(r), HIL_DBC_HELI_ATT_ROLL);
        m.pitch = (int16_t)HELI_RAW(s->att[1] + h->n_att * rnd_n(r), HIL_DBC_HELI_ATT_PITCH);
        double yaw = s->att[2] + h->n_att * rnd_n(r);
        yaw = remainder(yaw, 2 * M_PI);
        m.yaw = (int16_t)HELI_RAW(yaw, HIL_DBC_HELI_ATT_YAW);
        m.valid = (uint8_t)valid_imu;
        HELI_FRAME(out[n], HIL_DBC_HELI_ATT);
        hil_dbc_heli_att_pack(out[n].data, &m, out[n].dlc);
        n++;
    }
    {
        struct hil_dbc_heli_rate_t m = { 0 };
        m.p = (int16_t)HELI_RAW(s->rate[0] + h->n_rate * rnd_n(r), HIL_DBC_HELI_RATE_P);
        m.q = (int16_t)HELI_RAW(s->rate[1] + h->n_rate * rnd_n(r), HIL_DBC_HELI_RATE_Q);
        m.r = (int16_t)HELI_RAW(s->rate[2] + h->n_rate * rnd_n(r), HIL_DBC_HELI_RATE_R);
        m.valid = (uint8_t)valid_imu;
        m.gear_contact = (uint8_t)s->contact;
        HELI_FRAME(out[n], HIL_DBC_HELI_RATE);
        hil_dbc_heli_rate_pack(out[n].data, &m, out[n].dlc);
        n++;
    }
    {
        struct hil_dbc_heli_agl_t m = { 0 };
        m.agl = (uint16_t)HELI_RAW(s->agl + h->n_agl * rnd_n(r), HIL_DBC_HELI_AGL_AGL);
        m.valid = (uint8_t)valid;
        HELI_FRAME(out[n], HIL_DBC_HELI_AGL);
        hil_dbc_heli_agl_pack(out[n].data, &m, out[n].dlc);
        n++;
    }
    return n;
}

static void heli_actuate(void *self, int node_kind, int node_id, const hal_can_frame_t *f)
{
    heli_t *h = self;
    (void)node_id;
    if ((f->id & HAL_CAN_EFF_MASK) != HIL_DBC_HELI_ACT_FRAME_ID) return;
    struct hil_dbc_heli_act_t m;
    if (node_kind != HK_FLIGHT || hil_dbc_heli_act_unpack(&m, f->data, f->dlc)) {
        h->io_rejected++; /* only the flight controller's port drives, with a whole frame */
        return;
    }
    h->f_main = fmin(h->thrust_max, HELI_PHYS(m.main_force, HIL_DBC_HELI_ACT_MAIN_FORCE));
    h->f_tail = fmax(-h->tail_max, fmin(h->tail_max, HELI_PHYS(m.tail_force, HIL_DBC_HELI_ACT_TAIL_FORCE)));
    h->tilt_x = fmax(-h->tilt_max, fmin(h->tilt_max, HELI_PHYS(m.tilt_x, HIL_DBC_HELI_ACT_TILT_X)));
    h->tilt_y = fmax(-h->tilt_max, fmin(h->tilt_max, HELI_PHYS(m.tilt_y, HIL_DBC_HELI_ACT_TILT_Y)));
    h->act_frames++;
    h->fc_node = node_id;
}

static uint64_t heli_io_rejected(void *self) { return ((heli_t *)self)->io_rejected; }

static void heli_safe_default(void *self, int node_kind, int node_id)
{
    heli_t *h = self;
    (void)node_kind; (void)node_id;
    /* No thrust would drop it: level rotor, tail neutral, thrust just
     * below hover (a slow descent, the nearest thing to autorotation). */
    h->tilt_x = h->tilt_y = 0;
    h->f_tail = 0;
    h->f_main = 0.95 * 50.0 * h->g;
}

static void pd_hinge(dJointID j, double k, double d, double qref, double q, double dqref, double dq)
{
    dJointAddHingeTorque(j, k * (qref - q) + d * (dqref - dq));
}

/* One load spring-damper (k N/m, d N*s/m) from body point (bx, by, bz) (body frame)
 * to load point (lx, ly, lz) (load frame), force on both; returns its length (m).
 * Also the run-time load of a combined model (pm_heli_load_spring). */
static double load_spring(heli_t *h, dBodyID load, double k_n_m, double d_ns_m, double bx, double by,
                          double bz, double lx, double ly, double lz)
{
    dVector3 pb, vb, pl, vl;
    dBodyGetRelPointPos(h->body, bx, by, bz, pb);
    dBodyGetRelPointVel(h->body, bx, by, bz, vb);
    dBodyGetRelPointPos(load, lx, ly, lz, pl);
    dBodyGetRelPointVel(load, lx, ly, lz, vl);
    double f[3];
    for (int k = 0; k < 3; k++) f[k] = k_n_m * (pb[k] - pl[k]) + d_ns_m * (vb[k] - vl[k]);
    dBodyAddForceAtPos(load, f[0], f[1], f[2], pl[0], pl[1], pl[2]);
    dBodyAddForceAtPos(h->body, -f[0], -f[1], -f[2], pb[0], pb[1], pb[2]);
    return sqrt((pb[0] - pl[0]) * (pb[0] - pl[0]) + (pb[1] - pl[1]) * (pb[1] - pl[1]) +
                (pb[2] - pl[2]) * (pb[2] - pl[2]));
}

static int heli_step(void *self, const pm_env_t *env, double dt)
{
    heli_t *h = self;
    h->dt_last = dt;
    update_wind(h, dt);
    /* PD motors: tilt stages, rotors (reference moves at the spin speed), door (the last
     * two only when they are bodies: merge_parts = 0) */
    if (h->merge_gimbal) {
        dReal a1, a2; /* tilt_y about body X, tilt_x about body Y */
        dJointGetUniversalAngles(h->jtilt, &a1, &a2);
        dJointAddUniversalTorques(h->jtilt, h->tilt_k * (h->tilt_y - a1) - h->tilt_d * dJointGetUniversalAngle1Rate(h->jtilt),
                                  h->tilt_k * (h->tilt_x - a2) - h->tilt_d * dJointGetUniversalAngle2Rate(h->jtilt));
    } else {
        pd_hinge(h->jtx, h->tilt_k, h->tilt_d, h->tilt_x, dJointGetHingeAngle(h->jtx), 0, dJointGetHingeAngleRate(h->jtx));
        pd_hinge(h->jty, h->tilt_k, h->tilt_d, h->tilt_y, dJointGetHingeAngle(h->jty), 0, dJointGetHingeAngleRate(h->jty));
    }
    const dReal *Rm = dBodyGetRotation(h->mast);
    double ax[3] = { Rm[2], Rm[6], Rm[10] }; /* mast z axis in the world */
    /* actuator_loss: channel 0 main rotor, 1 tail rotor (docs/faults.md) */
    double F = fmax(0, h->f_main) * pm_actuator_gain(env, h->fc_node, 0);
    double f_tail = h->f_tail * pm_actuator_gain(env, h->fc_node, 1);
    double rr = dJointGetHingeAngleRate(h->jrot);
    h->rot_qref += h->spin * dt;
    pd_hinge(h->jrot, h->rk, h->rd, h->rot_qref, h->rot_q, h->spin, rr);
    /* main rotor: thrust along the mast axis at the hub, drag torque on the rotor */
    const dReal *hub = dBodyGetPosition(h->rotor);
    dBodyAddForceAtPos(h->rotor, F * ax[0], F * ax[1], F * ax[2], hub[0], hub[1], hub[2]);
    double q = -h->kq * F * (rr > 0 ? 1 : (rr < 0 ? -1 : 0));
    dBodyAddTorque(h->rotor, q * ax[0], q * ax[1], q * ax[2]);
    if (h->merge_parts) {
        /* the tail rotor turns at its reference speed: its spin's angular momentum H
         * (along body y) turned by the body's rate w is the gyroscopic torque -w x H
         * (what its hinge passed on to the body) */
        const dReal *wb = dBodyGetAngularVel(h->body), *Rb = dBodyGetRotation(h->body);
        double hb[3] = { h->tail_h * Rb[1], h->tail_h * Rb[5], h->tail_h * Rb[9] }, gb[3]; /* along body y */
        m3_cross(wb, hb, gb);
        dBodyAddTorque(h->body, -gb[0], -gb[1], -gb[2]);
        /* tail rotor force along body +y at the tail */
        dBodyAddRelForceAtRelPos(h->body, 0, f_tail, 0, -h->tail_arm + h->com_off[0], h->com_off[1],
                                 h->tail_z + h->com_off[2]);
    } else {
        double tr = dJointGetHingeAngleRate(h->jtail);
        h->tail_qref += h->tail_spin * dt;
        pd_hinge(h->jtail, h->tk, h->td, h->tail_qref, h->tail_q, h->tail_spin, tr);
        pd_hinge(h->jdoor, h->door_k, h->door_d, h->door_angle, dJointGetHingeAngle(h->jdoor), 0,
                 dJointGetHingeAngleRate(h->jdoor));
        /* tail rotor force along body +y at the tail */
        dBodyAddRelForceAtRelPos(h->body, 0, f_tail, 0, -h->tail_arm, 0, h->tail_z);
    }
    /* landing gear springs */
    for (int s = 0; s < 2; s++) {
        double x = dJointGetSliderPosition(h->jgear[s]), v = dJointGetSliderPositionRate(h->jgear[s]);
        dJointAddSliderForce(h->jgear[s], -h->gear_k * x - h->gear_d * v);
    }
    /* air: drag relative to the wind, rotational damping, random torque */
    const dReal *v = dBodyGetLinearVel(h->body), *wv = dBodyGetAngularVel(h->body);
    dBodyAddForce(h->body, h->drag * (h->wind[0] - v[0]), h->drag * (h->wind[1] - v[1]), h->drag * (h->wind[2] - v[2]));
    double tq[3] = { 0, 0, 0 };
    if (h->wind_mode >= 2)
        for (int i = 0; i < 3; i++) tq[i] = h->tq_sigma * rnd_n(&h->rng_wind);
    dBodyAddTorque(h->body, -h->ang_drag * wv[0] + tq[0], -h->ang_drag * wv[1] + tq[1], -h->ang_drag * wv[2] + tq[2]);
    /* ground contacts: 4 gear points (the paper's), hull points for crashes */
    h->contacts = 0;
    /* far above the ground no point can touch it: skip the contact tests (a third of
     * the step's cost besides dWorldStep) */
    double nn[3];
    const dReal *pc = dBodyGetPosition(h->body);
    double clear = pc[2] - terrain_h(h, pc[0], pc[1], nn);
    double reach = 3.0 + (h->terrain == 2 ? 3.0 * h->slope_tan : (h->terrain == 1 ? fabs(h->tab_h) : 0.0));
    if (clear > reach && !h->load) goto integrate;
    for (int g = 0; g < 2; g++) {
        h->contacts += contact(h, h->gear[g], h->gear_xf, 0, 0);
        h->contacts += contact(h, h->gear[g], h->gear_xr, 0, 0);
    }
    static const double hull[N_HULL][3] = {
        { 1, 1, -1 }, { 1, -1, -1 }, { -1, 1, -1 }, { -1, -1, -1 },
        { 1, 1, 1 }, { 1, -1, 1 }, { -1, 1, 1 }, { -1, -1, 1 },
    };
    int hc = 0;
    for (int i = 0; i < N_HULL; i++)
        hc += contact(h, h->body, hull[i][0] * 0.5 * h->bx, hull[i][1] * 0.5 * h->by, hull[i][2] * 0.5 * h->bz);
    hc += contact(h, h->body, -h->tail_arm, 0, h->tail_z);
    hc += contact(h, h->rotor, 0, 0, 0);
    h->hull_contact = hc > 0 || h->hull_contact; /* latched: any hull touch is a crash */
    if (h->load) {
        double hs = 0.5 * h->load_size, hz = 0.5 * h->load_h;
        for (int i = 0; i < 4; i++) {
            double lx = (i & 1) ? hs : -hs, ly = (i & 2) ? hs : -hs;
            const double *o = h->com_off; /* zero without merge_parts */
            load_spring(h, h->load, h->load_k, h->load_d, lx + o[0], ly + o[1], h->platform_z + o[2], lx, ly,
                        hz);
            contact(h, h->load, lx, ly, -hz);
        }
    }
integrate:
    dWorldStep(h->w, dt);
    h->rot_q += dJointGetHingeAngleRate(h->jrot) * dt;
    if (!h->merge_parts) h->tail_q += dJointGetHingeAngleRate(h->jtail) * dt;
    h->t += dt;
    h->head = (h->head + 1) % HIST;
    snapshot(h, &h->hist[h->head]);
    const dReal *p = dBodyGetPosition(h->body);
    if (!isfinite(p[0]) || !isfinite(p[1]) || !isfinite(p[2])) return -EDOM;
    return 0;
}

/* The trajectory log's columns (docs/helicopter.md) and their decimals (-1: an int);
 * heli_log_row fills them in this order. */
enum { LOG_COLS = 27 };
static const struct { const char *name; signed char prec; } k_log_cols[LOG_COLS] = {
    { "t_s", 3 },          { "x_m", 4 },           { "y_m", 4 },            { "z_m", 4 },
    { "roll_rad", 5 },     { "pitch_rad", 5 },     { "yaw_rad", 5 },        { "vx_mps", 4 },
    { "vy_mps", 4 },       { "vz_mps", 4 },        { "tail_x_m", 4 },       { "tail_y_m", 4 },
    { "tail_z_m", 4 },     { "f_main_n", 2 },      { "f_tail_n", 2 },       { "tilt_x_cmd_rad", 5 },
    { "tilt_y_cmd_rad", 5 }, { "tilt_x_rad", 5 },  { "tilt_y_rad", 5 },     { "gear_contacts", -1 },
    { "hull_contact", -1 }, { "agl_m", 4 },        { "ground_m", 4 },       { "wind_x_mps", 3 },
    { "wind_y_mps", 3 },   { "rotor_radps", 2 },   { "load_z_m", 4 },
};

static void heli_log_header(void *self, FILE *f)
{
    (void)self;
    for (int i = 0; i < LOG_COLS; i++) fprintf(f, "%s%s", i ? "," : "", k_log_cols[i].name);
    fputc('\n', f);
}

static void heli_log_row(void *self, FILE *f, double t_s)
{
    heli_t *h = self;
    const snap_t *s = snap_read(h, h->head);
    dVector3 tp;
    fuselage_point(h, -h->tail_arm, 0, h->tail_z, tp);
    double n[3];
    double ground = terrain_h(h, s->pos[0], s->pos[1], n);
    dReal ty = 0, tx = 0;
    if (h->merge_gimbal) dJointGetUniversalAngles(h->jtilt, &ty, &tx);
    double lz = h->load ? dBodyGetPosition(h->load)[2] : 0.0;
    const double v[LOG_COLS] = {
        t_s, s->pos[0], s->pos[1], s->pos[2], s->att[0], s->att[1], s->att[2], s->vel[0], s->vel[1], s->vel[2],
        tp[0], tp[1], tp[2], h->f_main, h->f_tail, h->tilt_x, h->tilt_y,
        h->merge_gimbal ? tx : dJointGetHingeAngle(h->jtx), h->merge_gimbal ? ty : dJointGetHingeAngle(h->jty),
        h->contacts, h->hull_contact, s->agl, ground, h->wind[0], h->wind[1], dJointGetHingeAngleRate(h->jrot), lz,
    };
    static signed char prec[LOG_COLS];
    if (!prec[0])
        for (int i = 0; i < LOG_COLS; i++) prec[i] = k_log_cols[i].prec;
    /* printf's %.Nf costs ~1.4k instructions a number (multi-precision); fmt_fixed.h
     * writes the same bytes at a fraction of that */
    fmt_fixed_row(f, v, prec, LOG_COLS);
}

const pm_model_ops_t pm_helicopter_ops = {
    .name = "helicopter",
    .create = heli_create,
    .destroy = heli_destroy,
    .sense = heli_sense,
    .actuate = heli_actuate,
    .safe_default = heli_safe_default,
    .step = heli_step,
    .log_header = heli_log_header,
    .log_row = heli_log_row,
    .io_rejected = heli_io_rejected,
};

void pm_helicopter_probe(void *self, pm_heli_probe_t *out)
{
    heli_t *h = self;
    const snap_t *s = snap_read(h, h->head);
    memset(out, 0, sizeof *out);
    out->t_s = h->t;
    for (int i = 0; i < 3; i++) { out->pos_m[i] = s->pos[i]; out->vel_mps[i] = s->vel[i]; out->att_rad[i] = s->att[i]; }
    dVector3 tp;
    fuselage_point(h, -h->tail_arm, 0, h->tail_z, tp);
    for (int i = 0; i < 3; i++) out->tail_m[i] = tp[i];
    double n[3];
    out->ground_m = terrain_h(h, s->pos[0], s->pos[1], n);
    out->gear_contacts = h->contacts;
    out->hull_contact = h->hull_contact;
}

/* ---- combined models (plant/ode_models/robot_heli.c) ------------------------
 * The helicopter beside another model's bodies: its body (for forces between the
 * two, e.g. a load resting on its floor), its floor height and the load springs
 * attached at run time to a body of the other model. Each model steps its own
 * world; forces between them are explicit (helicopter.h). */

dBodyID pm_heli_body(void *self) { return ((heli_t *)self)->body; }

double pm_heli_platform_z(void *self) { return ((heli_t *)self)->platform_z; }

void pm_heli_fuselage_point(void *self, double lx, double ly, double lz, double p[3])
{
    dVector3 w;
    fuselage_point(self, lx, ly, lz, w);
    for (int k = 0; k < 3; k++) p[k] = w[k];
}

double pm_heli_load_spring(void *self, dBodyID load, double k_n_m, double d_ns_m, const double body_pt[3],
                           const double load_pt[3])
{
    return load_spring(self, load, k_n_m, d_ns_m, body_pt[0], body_pt[1], body_pt[2], load_pt[0], load_pt[1],
                       load_pt[2]);
}
