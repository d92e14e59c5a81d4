/*
 * robot_heli.c - the service robot's cell and the landed helicopter in one plant
 * (docs/robot.md "The helicopter as a container"): the robot loads the cube into
 * the helicopter's load platform (container h1), then the helicopter flies with it.
 * Parameters: plant/params/robot_heli.params, which names the two vehicles' own
 * files ([parts]) and adds the helicopter's place, h1 and the handover.
 *
 * The two models are built as they are, each in its own ODE world (model.h: a model
 * owns its world): service_robot.c (arm, platform, grip, the cube, c1, c2) and
 * helicopter.c. Between them act only explicit forces, computed here from the state
 * at t before either world steps: the cube's vertices against h1's tray (the cell's
 * contact law, its reaction on the helicopter's body) and, once handed over, the
 * helicopter's four load springs on the cube. Bodies of two worlds share no joint,
 * so this is the integration ODE gives two islands of one world (it steps islands
 * separately).
 *
 * Handover: the magnet off, the cube at rest in a slot of h1 (within attach_dist of
 * its rest position, slower than attach_speed relative to the helicopter, for
 * attach_hold): the springs attach at its bottom corners where they are. The magnet
 * on again (the robot takes the cube) detaches them.
 *
 * Ports: joint and robot participants go to the service robot, the flight
 * controller to the helicopter. Options: "heli.KEY=VALUE" the helicopter's
 * (docs/helicopter.md), any other the service robot's (docs/plant.md).
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <ode/ode.h>

#include "helicopter.h"
#include "hil_dbc.h"
#include "m3.h"
#include "model.h"
#include "service_robot.h"

#define RH_MAX_OPTS 32
#define RH_CORNERS 4
#define RH_HELI_PREFIX "heli."

typedef struct rh {
    pp_file_t *pf_robot, *pf_heli; /* the parts' files (large: heap, at create) */
    sr_robot_t *robot;
    void *heli;
    /* h1: the tray in the helicopter's fuselage box frame */
    double tray_o[3], tray_R[9];   /* origin and rotation (fuselage box frame: pm_heli_fuselage_point) */
    double lo[SR_NBOX][3], hi[SR_NBOX][3];
    double slot_s, slot_d;
    int n_slots;
    /* handover */
    double attach_dist, attach_speed, attach_hold_s, spring_k, spring_d;
    double rest_s;                 /* how long the attach condition has held */
    int attached, slot;            /* the slot it was attached in (1-based) */
    double body_pt[RH_CORNERS][3], load_pt[RH_CORNERS][3];
    double stretch_m;              /* longest spring at the last step */
    int tray_contacts;
    double t_s;
} rh_t;

static int rh_dir_join(const char *base, const char *name, char *out, size_t n)
{
    const char *slash = strrchr(base, '/');
    int len = name[0] == '/' || !slash ? snprintf(out, n, "%s", name)
                                       : snprintf(out, n, "%.*s/%s", (int)(slash - base), base, name);
    return len < 0 || (size_t)len >= n ? -ENAMETOOLONG : 0;
}

static int rh_part(const pp_file_t *pf, const char *key, pp_file_t **out, char *err, size_t n)
{
    const char *name = NULL;
    char path[sizeof((*out)->path)];
    if (pp_get_text(pf, "parts", key, &name, err, n) < 0)
        return -EINVAL;
    if (rh_dir_join(pf->path, name, path, sizeof path))
        return pp_error(pf, "parts", key, err, n, "path too long");
    *out = calloc(1, sizeof **out);
    if (!*out)
        return -ENOMEM;
    if (pp_load(*out, path, err, n) < 0)
        return -EINVAL;
    return 0;
}

/** An angle in rad or deg. */
static int rh_angle(const pp_file_t *pf, const char *sec, const char *key, double *out, char *err,
                    size_t n)
{
    const pp_entry_t *e = pp_find(pf, sec, key);
    int deg = e && !strcmp(e->unit, "deg");
    if (pp_get(pf, sec, key, deg ? "deg" : "rad", out, err, n) < 0)
        return -EINVAL;
    if (deg)
        *out *= M_PI / 180.0;
    return 0;
}

static int rh_get(const pp_file_t *pf, const char *sec, const char *key, const char *unit,
                  double *out, char *err, size_t n)
{
    return pp_get(pf, sec, key, unit, out, err, n) < 0 ? -EINVAL : 0;
}

/** The helicopter's file with [body] start_x, start_y replaced by [helicopter] x, y. */
static int rh_place_heli(const pp_file_t *pf, pp_file_t *heli, double *hx, double *hy, char *err,
                         size_t n)
{
    static const char *const keys[2][2] = {{"x", "start_x"}, {"y", "start_y"}};
    double *v[2] = {hx, hy};
    for (int i = 0; i < 2; i++) {
        if (rh_get(pf, "helicopter", keys[i][0], "m", v[i], err, n))
            return -EINVAL;
        pp_entry_t *e = (pp_entry_t *)pp_find(heli, "body", keys[i][1]); /* our own copy */
        if (!e)
            return pp_error(heli, "body", keys[i][1], err, n, "missing");
        e->value = *v[i];
    }
    return 0;
}

static int rh_read_tray(rh_t *m, const pp_file_t *pf, double hx, double hy, char *err, size_t n)
{
    double x, y, yaw, sx, sy, sz, wall, ns;
    if (rh_get(pf, "h1", "x", "m", &x, err, n) || rh_get(pf, "h1", "y", "m", &y, err, n) ||
        rh_angle(pf, "h1", "yaw", &yaw, err, n) || rh_get(pf, "h1", "size_x", "m", &sx, err, n) ||
        rh_get(pf, "h1", "size_y", "m", &sy, err, n) ||
        rh_get(pf, "h1", "size_z", "m", &sz, err, n) || rh_get(pf, "h1", "wall", "m", &wall, err, n) ||
        rh_get(pf, "h1", "slot_count", "-", &ns, err, n) ||
        rh_get(pf, "h1", "slot_s", "m", &m->slot_s, err, n) ||
        rh_get(pf, "h1", "slot_d", "m", &m->slot_d, err, n) ||
        rh_get(pf, "handover", "attach_dist", "m", &m->attach_dist, err, n) ||
        rh_get(pf, "handover", "attach_speed", "m/s", &m->attach_speed, err, n) ||
        rh_get(pf, "handover", "attach_hold", "s", &m->attach_hold_s, err, n) ||
        rh_get(pf, "handover", "k", "N/m", &m->spring_k, err, n) ||
        rh_get(pf, "handover", "d", "N*s/m", &m->spring_d, err, n))
        return -EINVAL;
    if (!(ns >= 1 && ns <= 8 && ns == floor(ns)))
        return pp_error(pf, "h1", "slot_count", err, n, "must be an integer 1..8");
    if (!(sx > 0 && sy > 0 && sz > 0 && wall > 0 && m->slot_s > 0))
        return pp_error(pf, "h1", "size_x", err, n, "sizes, wall and slot_s must be > 0");
    if (!(m->spring_k > 0 && m->spring_d >= 0))
        return pp_error(pf, "handover", "k", err, n, "k must be > 0, d >= 0");
    if (!(m->attach_dist > 0 && m->attach_speed > 0 && m->attach_hold_s >= 0))
        return pp_error(pf, "handover", "attach_dist", err, n,
                        "attach_dist and attach_speed must be > 0, attach_hold >= 0");
    m->n_slots = (int)ns;
    /* the tray's frame in the body frame of the helicopter as it starts (yaw 0, at
     * (hx, hy)): h1's reference point, its yaw; the floor is the load platform */
    m->tray_o[0] = x - hx;
    m->tray_o[1] = y - hy;
    m->tray_o[2] = 0;
    double c = cos(yaw), s = sin(yaw);
    const double R[9] = {c, -s, 0, s, c, 0, 0, 0, 1};
    memcpy(m->tray_R, R, sizeof R);
    sr_container_boxes(sx, sy, sz, wall, pm_heli_platform_z(m->heli), m->slot_s, m->slot_d, m->lo,
                       m->hi);
    return 0;
}

static void rh_destroy(void *self);

static int rh_create(const pp_file_t *params, const char *const *options, int n_options, void **self,
                     char *err, size_t err_len)
{
    if (!params) {
        snprintf(err, err_len, "robot_heli: --params is required");
        return -EINVAL;
    }
    if (n_options > RH_MAX_OPTS) {
        snprintf(err, err_len, "robot_heli: at most %d model options", RH_MAX_OPTS);
        return -EINVAL;
    }
    rh_t *m = calloc(1, sizeof *m);
    if (!m)
        return -ENOMEM;
    *self = NULL;
    const char *ro[RH_MAX_OPTS], *ho[RH_MAX_OPTS];
    int nr = 0, nh = 0;
    for (int i = 0; i < n_options; i++) {
        if (!strncmp(options[i], RH_HELI_PREFIX, strlen(RH_HELI_PREFIX)))
            ho[nh++] = options[i] + strlen(RH_HELI_PREFIX);
        else
            ro[nr++] = options[i];
    }
    double hx = 0, hy = 0;
    int rc = rh_part(params, "robot", &m->pf_robot, err, err_len);
    if (!rc)
        rc = rh_part(params, "helicopter", &m->pf_heli, err, err_len);
    if (!rc)
        rc = rh_place_heli(params, m->pf_heli, &hx, &hy, err, err_len);
    if (!rc)
        rc = sr_create(m->pf_robot, ro, nr, &m->robot, err, err_len);
    if (!rc)
        rc = pm_helicopter_ops.create(m->pf_heli, ho, nh, &m->heli, err, err_len);
    if (!rc)
        rc = rh_read_tray(m, params, hx, hy, err, err_len);
    if (rc) {
        rh_destroy(m);
        return rc;
    }
    *self = m;
    return 0;
}

static void rh_destroy(void *self)
{
    rh_t *m = self;
    if (!m)
        return;
    if (m->heli)
        pm_helicopter_ops.destroy(m->heli);
    if (m->robot)
        sr_destroy(m->robot);
    free(m->pf_robot);
    free(m->pf_heli);
    free(m);
}

/* ---- the tray and the handover ---- */

/** The tray's frame in the world: rotation R (row-major) and origin o. */
static void rh_tray_world(const rh_t *m, double R[9], double o[3])
{
    dBodyID b = pm_heli_body(m->heli);
    const dReal *Rb = dBodyGetRotation(b);
    double Rw[9];
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            Rw[r * 3 + c] = Rb[r * 4 + c];
    m3_mul(Rw, m->tray_R, R);
    pm_heli_fuselage_point(m->heli, m->tray_o[0], m->tray_o[1], m->tray_o[2], o);
}

/** World point p in the tray's frame. */
static void rh_to_tray(const double R[9], const double o[3], const dReal *p, double l[3])
{
    double d[3] = {p[0] - o[0], p[1] - o[1], p[2] - o[2]};
    for (int i = 0; i < 3; i++)
        l[i] = R[0 * 3 + i] * d[0] + R[1 * 3 + i] * d[1] + R[2 * 3 + i] * d[2];
}

static void rh_tray_contacts(rh_t *m)
{
    dBodyID load = sr_load_body(m->robot), body = pm_heli_body(m->heli);
    double R[9], o[3], h = sr_load_size(m->robot) / 2;
    rh_tray_world(m, R, o);
    m->tray_contacts = 0;
    for (int v = 0; v < 8; v++) {
        dVector3 pw, vl, vb;
        dBodyGetRelPointPos(load, (v & 1) ? h : -h, (v & 2) ? h : -h, (v & 4) ? h : -h, pw);
        dBodyGetPointVel(load, pw[0], pw[1], pw[2], vl);
        dBodyGetPointVel(body, pw[0], pw[1], pw[2], vb);
        double l[3], p[3] = {pw[0], pw[1], pw[2]};
        double rel[3] = {vl[0] - vb[0], vl[1] - vb[1], vl[2] - vb[2]};
        rh_to_tray(R, o, pw, l);
        for (int b = 0; b < SR_NBOX; b++) {
            double f[3];
            if (sr_load_box_contact(m->robot, l, m->lo[b], m->hi[b], R, p, rel, f)) {
                dBodyAddForceAtPos(body, -f[0], -f[1], -f[2], p[0], p[1], p[2]);
                m->tray_contacts++;
            }
        }
    }
}

static void rh_springs(rh_t *m)
{
    m->stretch_m = 0;
    if (!m->attached)
        return;
    dBodyID load = sr_load_body(m->robot);
    for (int i = 0; i < RH_CORNERS; i++)
        m->stretch_m = fmax(m->stretch_m, pm_heli_load_spring(m->heli, load, m->spring_k, m->spring_d, m->body_pt[i],
                                                             m->load_pt[i]));
}

/** The slot (1-based) whose rest position the cube's centre is within attach_dist
 *  of, or 0. */
static int rh_slot_of_load(const rh_t *m)
{
    double R[9], o[3], l[3], h = sr_load_size(m->robot) / 2;
    rh_tray_world(m, R, o);
    rh_to_tray(R, o, dBodyGetPosition(sr_load_body(m->robot)), l);
    for (int k = 1; k <= m->n_slots; k++) {
        double d[3] = {l[0] - (m->slot_d + (k - 1) * m->slot_s), l[1],
                       l[2] - (pm_heli_platform_z(m->heli) + h)};
        if (sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) < m->attach_dist)
            return k;
    }
    return 0;
}

static void rh_handover(rh_t *m, double dt_s)
{
    dBodyID load = sr_load_body(m->robot), body = pm_heli_body(m->heli);
    if (m->attached) {
        if (sr_grabbed(m->robot)) /* the robot takes it back */
            m->attached = 0, m->slot = 0, m->rest_s = 0;
        return;
    }
    int k = sr_grabbed(m->robot) ? 0 : rh_slot_of_load(m);
    const dReal *pc = dBodyGetPosition(load), *vc = dBodyGetLinearVel(load);
    dVector3 vb;
    dBodyGetPointVel(body, pc[0], pc[1], pc[2], vb);
    double dv[3] = {vc[0] - vb[0], vc[1] - vb[1], vc[2] - vb[2]};
    if (!k || sqrt(dv[0] * dv[0] + dv[1] * dv[1] + dv[2] * dv[2]) >= m->attach_speed) {
        m->rest_s = 0;
        return;
    }
    m->rest_s += dt_s;
    if (m->rest_s + 1e-9 < m->attach_hold_s)
        return;
    /* the springs' ends where the bottom corners are now: rest length 0 */
    double h = sr_load_size(m->robot) / 2;
    for (int i = 0; i < RH_CORNERS; i++) {
        double lp[3] = {(i & 1) ? h : -h, (i & 2) ? h : -h, -h};
        dVector3 w, b;
        dBodyGetRelPointPos(load, lp[0], lp[1], lp[2], w);
        dBodyGetPosRelPoint(body, w[0], w[1], w[2], b);
        for (int c = 0; c < 3; c++) {
            m->load_pt[i][c] = lp[c];
            m->body_pt[i][c] = b[c];
        }
    }
    m->attached = 1;
    m->slot = k;
}

/* ---- pm_model_ops_t ---- */

static int rh_is_heli(int node_kind) { return node_kind == HIL_DBC_SIM_HELLO_NODE_KIND_FLIGHT_CHOICE; }

static int rh_sense(void *self, int node_kind, int node_id, double t_s, uint64_t tick,
                    hal_can_frame_t *out, int max)
{
    rh_t *m = self;
    return rh_is_heli(node_kind) ? pm_helicopter_ops.sense(m->heli, node_kind, node_id, t_s, tick, out, max)
                                 : pm_service_robot_ops.sense(m->robot, node_kind, node_id, t_s, tick, out, max);
}

static void rh_actuate(void *self, int node_kind, int node_id, const hal_can_frame_t *f)
{
    rh_t *m = self;
    /* HELI_ACT from any port goes to the helicopter: it refuses (io_rejected) all
     * but the flight controller's */
    if (rh_is_heli(node_kind) || (f->id & HAL_CAN_EFF_MASK) == HIL_DBC_HELI_ACT_FRAME_ID)
        pm_helicopter_ops.actuate(m->heli, node_kind, node_id, f);
    else
        pm_service_robot_ops.actuate(m->robot, node_kind, node_id, f);
}

static void rh_safe_default(void *self, int node_kind, int node_id)
{
    rh_t *m = self;
    if (rh_is_heli(node_kind))
        pm_helicopter_ops.safe_default(m->heli, node_kind, node_id);
    else
        pm_service_robot_ops.safe_default(m->robot, node_kind, node_id);
}

static int rh_step(void *self, const pm_env_t *env, double dt_s)
{
    rh_t *m = self;
    /* the forces between the two, from the state at t, before either world steps */
    rh_tray_contacts(m);
    rh_springs(m);
    int rc = pm_helicopter_ops.step(m->heli, env, dt_s);
    if (!rc)
        rc = pm_service_robot_ops.step(m->robot, env, dt_s);
    m->t_s += dt_s;
    if (!rc)
        rh_handover(m, dt_s);
    return rc;
}

static void rh_log_header(void *self, FILE *f)
{
    (void)self;
    fputs("t_s", f);
    for (int i = 1; i <= SR_NQ; i++)
        fprintf(f, ",q%d", i);
    fputs(",px,py,load_x,load_y,load_z,load_qw,load_qx,load_qy,load_qz,grip_x,grip_y,grip_z,grab,"
          "gap_mm,x_m,y_m,z_m,roll_rad,pitch_rad,yaw_rad,vz_mps,ground_m,gear_contacts,hull_contact,"
          "attached,attach_slot,stretch_mm,tray_contacts\n",
          f);
}

static void rh_log_row(void *self, FILE *f, double t_s)
{
    rh_t *m = self;
    double q[SR_NQ], qd[SR_NQ], p[2], pd[2], lp[3], lq[4], gp[3], gq[4];
    sr_get_state(m->robot, q, qd, p, pd);
    sr_load_pose(m->robot, lp, lq);
    sr_grip_pose(m->robot, gp, gq);
    pm_heli_probe_t hp;
    pm_helicopter_probe(m->heli, &hp);
    fprintf(f, "%.6f", t_s);
    for (int i = 0; i < SR_NQ; i++)
        fprintf(f, ",%.9g", q[i]);
    fprintf(f, ",%.9g,%.9g", p[0], p[1]);
    fprintf(f, ",%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%.6f,%d,%.4f", lp[0], lp[1], lp[2], lq[0],
            lq[1], lq[2], lq[3], gp[0], gp[1], gp[2], sr_grabbed(m->robot), sr_gap(m->robot) * 1e3);
    fprintf(f, ",%.4f,%.4f,%.4f,%.5f,%.5f,%.5f,%.4f,%.4f,%d,%d,%d,%d,%.4f,%d\n", hp.pos_m[0], hp.pos_m[1],
            hp.pos_m[2], hp.att_rad[0], hp.att_rad[1], hp.att_rad[2], hp.vel_mps[2], hp.ground_m, hp.gear_contacts,
            hp.hull_contact, m->attached, m->slot, m->stretch_m * 1e3, m->tray_contacts);
}

static uint64_t rh_io_rejected(void *self)
{
    rh_t *m = self;
    return pm_helicopter_ops.io_rejected ? pm_helicopter_ops.io_rejected(m->heli) : 0;
}

const pm_model_ops_t pm_robot_heli_ops = {
    .name = "robot_heli",
    .create = rh_create,
    .destroy = rh_destroy,
    .sense = rh_sense,
    .actuate = rh_actuate,
    .safe_default = rh_safe_default,
    .step = rh_step,
    .log_header = rh_log_header,
    .log_row = rh_log_row,
    .io_rejected = rh_io_rejected,
};
