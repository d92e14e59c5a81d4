/* rc_kin.c - DH forward kinematics, closed-form inverse, slots (see rc_kin.h). */
#include "rc_kin.h"

#include <string.h>

#include "hal.h"
#include "hil_dbc.h"
#include "rc_math.h"

#define DH_TOL 1e-3f  /* structure check: lengths (m) and angles (rad) */

void rc_rot_zyx(float roll_rad, float pitch_rad, float yaw_rad, float r[3][3])
{
    float cr = rc_cosf(roll_rad), sr = rc_sinf(roll_rad);
    float cp = rc_cosf(pitch_rad), sp = rc_sinf(pitch_rad);
    float cy = rc_cosf(yaw_rad), sy = rc_sinf(yaw_rad);
    r[0][0] = cy * cp; r[0][1] = cy * sp * sr - sy * cr; r[0][2] = cy * sp * cr + sy * sr;
    r[1][0] = sy * cp; r[1][1] = sy * sp * sr + cy * cr; r[1][2] = sy * sp * cr - cy * sr;
    r[2][0] = -sp;     r[2][1] = cp * sr;                r[2][2] = cp * cr;
}

void rc_pose_down(const float p_m[3], float yaw_rad, rc_pose_t *out)
{
    memcpy(out->p_m, p_m, sizeof out->p_m);
    rc_rot_zyx(RC_PI_F, 0.0f, yaw_rad, out->r);
    /* exact zeros and ones (cos(pi) in float is not exactly -1 after rounding) */
    out->r[2][0] = 0.0f; out->r[2][1] = 0.0f; out->r[2][2] = -1.0f;
    out->r[0][2] = 0.0f; out->r[1][2] = 0.0f;
}

static int near(float v, float want) { return rc_absf(v - want) <= DH_TOL; }

int rc_arm_check(const rc_arm_t *arm)
{
    const rc_dh_t *h = arm->dh;
    static const float alpha[RC_N_ARM] = {RC_HALF_PI_F, 0.0f, -RC_HALF_PI_F, RC_HALF_PI_F,
                                          -RC_HALF_PI_F, 0.0f};
    for (int i = 0; i < RC_N_ARM; i++)
        if (!near(h[i].alpha_rad, alpha[i])) return -HAL_EINVAL;
    if (!near(h[0].a_m, 0) || !near(h[1].d_m, 0) || !near(h[3].a_m, 0) || !near(h[4].a_m, 0) ||
        !near(h[5].a_m, 0) || !near(h[4].d_m, 0) || h[1].a_m <= DH_TOL)
        return -HAL_EINVAL;
    for (int i = 0; i < RC_N_ARM; i++)
        if (!(arm->q_min_rad[i] < arm->q_max_rad[i]) || arm->q_home_rad[i] < arm->q_min_rad[i] ||
            arm->q_home_rad[i] > arm->q_max_rad[i])
            return -HAL_EINVAL;
    return 0;
}

/* m = a * b (3x3) */
static void mul3(const float a[3][3], const float b[3][3], float m[3][3])
{
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) m[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
}

/* t = t * A_i(theta): Rz(theta) Tz(d) Tx(a) Rx(alpha) */
static void chain(rc_pose_t *t, const rc_dh_t *h, float theta)
{
    float ct = rc_cosf(theta), st = rc_sinf(theta), ca = rc_cosf(h->alpha_rad), sa = rc_sinf(h->alpha_rad);
    const float a[3][3] = {{ct, -st * ca, st * sa}, {st, ct * ca, -ct * sa}, {0.0f, sa, ca}};
    const float p[3] = {h->a_m * ct, h->a_m * st, h->d_m};
    float r[3][3];
    for (int i = 0; i < 3; i++)
        t->p_m[i] += t->r[i][0] * p[0] + t->r[i][1] * p[1] + t->r[i][2] * p[2];
    mul3(t->r, a, r);
    memcpy(t->r, r, sizeof r);
}

static void identity(rc_pose_t *t)
{
    memset(t, 0, sizeof *t);
    t->r[0][0] = t->r[1][1] = t->r[2][2] = 1.0f;
}

void rc_fk(const rc_arm_t *arm, const float q_rad[RC_N_ARM], rc_pose_t *out)
{
    identity(out);
    for (int i = 0; i < RC_N_ARM; i++) chain(out, &arm->dh[i], q_rad[i] + arm->dh[i].theta_offset_rad);
    for (int i = 0; i < 3; i++) out->p_m[i] += arm->tool_d_m * out->r[i][2];
}

/* q into [q_min, q_max] by multiples of 2 pi, nearest to ref; 0 or -1 when none fits. */
static int fit_limit(float q, float lo, float hi, float ref, float *out)
{
    int found = 0;
    float best = 0.0f;
    for (int k = -2; k <= 2; k++) {
        float c = q + (float)k * RC_TWO_PI_F;
        if (c < lo || c > hi) continue;
        if (!found || rc_absf(c - ref) < rc_absf(best - ref)) best = c;
        found = 1;
    }
    if (found) *out = best;
    return found ? 0 : -1;
}

static int fail(rc_ik_diag_t *diag, uint8_t code, uint8_t joint)
{
    diag->code = code;
    diag->joint = joint;
    return -HAL_ERANGE;
}

/* One branch. Out of reach: -HAL_ERANGE, q untouched. Otherwise q is filled
 * (wrapped into the limits where 2 pi allows, else nearest ref) and diag says
 * whether it is valid: 0, or SINGULAR (a margin; said first, it is the pose's
 * property) / JOINT_LIMIT (return -HAL_ERANGE). */
static int ik_branch(const rc_arm_t *arm, const rc_pose_t *t, unsigned branch, const float ref[RC_N_ARM],
                     float q[RC_N_ARM], rc_ik_diag_t *diag)
{
    const rc_dh_t *h = arm->dh;
    const float a2 = h[1].a_m, a3 = h[2].a_m, d3 = h[2].d_m, d4 = h[3].d_m;
    const float wd = h[5].d_m + arm->tool_d_m; /* wrist centre to grip along z6 */
    int singular = 0;
    float px = t->p_m[0] - wd * t->r[0][2];
    float py = t->p_m[1] - wd * t->r[1][2];
    float pz = t->p_m[2] - wd * t->r[2][2] - h[0].d_m;
    float th[RC_N_ARM];
    /* theta1: the wrist centre's offset along z1 is d3 */
    float r = rc_sqrtf(px * px + py * py);
    if (r < rc_absf(d3)) {
        /* inside the circle r = d3: unreachable, but just inside is the singularity's neighbourhood */
        if (rc_absf(d3) - r > arm->shoulder_min_m || r <= 0.0f)
            return fail(diag, HIL_DBC_RC_EVENT_CODE_OUT_OF_REACH_CHOICE, 0);
        r = rc_absf(d3);
        singular = 1;
    }
    float lat = rc_sqrtf(r * r - d3 * d3); /* distance from the shoulder singularity line */
    if (lat < arm->shoulder_min_m) singular = 1;
    float phi = rc_atan2f(py, px), as = rc_asinf(d3 / r);
    th[0] = (branch & 1u) ? phi + RC_PI_F - as : phi + as;
    float c1 = rc_cosf(th[0]), s1 = rc_sinf(th[0]);
    /* theta2, theta3: the planar two-link problem in frame 1 */
    float v = px * c1 + py * s1;
    float rho = rc_sqrtf(v * v + pz * pz);
    if (rho <= 0.0f) return fail(diag, HIL_DBC_RC_EVENT_CODE_OUT_OF_REACH_CHOICE, 0);
    float cpsi = (a2 * a2 - d4 * d4 - a3 * a3 + v * v + pz * pz) / (2.0f * a2 * rho);
    if (cpsi > 1.0f || cpsi < -1.0f) return fail(diag, HIL_DBC_RC_EVENT_CODE_OUT_OF_REACH_CHOICE, 0);
    float psi = rc_acosf(cpsi);
    if (psi < arm->elbow_min_rad || psi > RC_PI_F - arm->elbow_min_rad) singular = 1;
    /* elbow up/down; Corke negates it for the left arm so "up" stays up */
    float n2 = (branch & 2u) ? -1.0f : 1.0f;
    if (branch & 1u) n2 = -n2;
    th[1] = rc_atan2f(pz, v) + n2 * psi;
    float c2 = rc_cosf(th[1]), s2 = rc_sinf(th[1]);
    float num = c2 * v + s2 * pz - a2, den = c2 * pz - s2 * v;
    th[2] = rc_atan2f(den, num) - rc_atan2f(d4, a3);
    /* wrist: R36 = R03^T R06 = Rz(theta4) Ry(-theta5) Rz(theta6) */
    rc_pose_t f3;
    identity(&f3);
    for (int i = 0; i < 3; i++) chain(&f3, &h[i], th[i]);
    float m[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            m[i][j] = f3.r[0][i] * t->r[0][j] + f3.r[1][i] * t->r[1][j] + f3.r[2][i] * t->r[2][j];
    float sb = rc_sqrtf(m[0][2] * m[0][2] + m[1][2] * m[1][2]);
    float beta = rc_atan2f(sb, m[2][2]); /* 0..pi */
    if (beta < arm->wrist_min_rad || beta > RC_PI_F - arm->wrist_min_rad) singular = 1;
    float a4 = rc_atan2f(m[1][2], m[0][2]), a6 = rc_atan2f(m[2][1], -m[2][0]);
    if (branch & 4u) { a4 += RC_PI_F; beta = -beta; a6 += RC_PI_F; }
    th[3] = a4;
    th[4] = -beta;
    th[5] = a6;
    uint8_t limit_joint = 0;
    for (int i = 0; i < RC_N_ARM; i++) {
        float qi = rc_wrap_pif(th[i] - h[i].theta_offset_rad);
        if (fit_limit(qi, arm->q_min_rad[i], arm->q_max_rad[i], ref[i], &q[i]) != 0) {
            /* none fits: the representative nearest ref, for the cost */
            q[i] = ref[i] + rc_wrap_pif(qi - ref[i]);
            if (!limit_joint) limit_joint = (uint8_t)(i + 1);
        }
    }
    if (singular) return fail(diag, HIL_DBC_RC_EVENT_CODE_SINGULAR_CHOICE, 0);
    if (limit_joint) return fail(diag, HIL_DBC_RC_EVENT_CODE_JOINT_LIMIT_CHOICE, limit_joint);
    diag->code = 0;
    diag->joint = 0;
    return 0;
}

int rc_ik_branch(const rc_arm_t *arm, const rc_pose_t *t, unsigned branch, float q_rad[RC_N_ARM],
                 rc_ik_diag_t *diag)
{
    float q[RC_N_ARM];
    int rc = ik_branch(arm, t, branch, arm->q_home_rad, q, diag);
    if (rc == 0) memcpy(q_rad, q, sizeof q);
    return rc;
}

static float max_step(const float a[RC_N_ARM], const float b[RC_N_ARM])
{
    float m = 0.0f;
    for (int i = 0; i < RC_N_ARM; i++) {
        float e = rc_absf(a[i] - b[i]);
        if (e > m) m = e;
    }
    return m;
}

/* How far a configuration is from another: the joint steps weighted by how
 * much of the arm each one swings (base, shoulder, elbow 1; wrist 0.5, 0.5;
 * the grip's roll 0.25), so the arm is not thrown over the top to save a roll. */
static float travel(const float a[RC_N_ARM], const float b[RC_N_ARM])
{
    static const float w[RC_N_ARM] = {1.0f, 1.0f, 1.0f, 0.5f, 0.5f, 0.25f};
    float c = 0.0f;
    for (int i = 0; i < RC_N_ARM; i++) c += w[i] * rc_absf(a[i] - b[i]);
    return c;
}

int rc_ik(const rc_arm_t *arm, const rc_pose_t *t, const float q_near_rad[RC_N_ARM],
          float q_rad[RC_N_ARM], rc_ik_diag_t *diag)
{
    const float *ref = q_near_rad ? q_near_rad : arm->q_home_rad;
    float best_cost = 0.0f, best_q[RC_N_ARM], near_cost = 0.0f;
    rc_ik_diag_t near = {HIL_DBC_RC_EVENT_CODE_OUT_OF_REACH_CHOICE, 0};
    int found = 0, reached = 0;
    for (unsigned b = 0; b < RC_IK_BRANCHES; b++) {
        float q[RC_N_ARM];
        rc_ik_diag_t d;
        int rc = ik_branch(arm, t, b, ref, q, &d);
        if (rc != 0 && d.code == HIL_DBC_RC_EVENT_CODE_OUT_OF_REACH_CHOICE) continue;
        float cost = travel(q, ref);
        if (rc != 0) { /* reaches, but singular or beyond a limit: what to report if nothing is valid */
            if (!reached || cost < near_cost) { near_cost = cost; near = d; }
            reached = 1;
            continue;
        }
        if (!found || cost < best_cost) {
            best_cost = cost;
            memcpy(best_q, q, sizeof q);
        }
        found = 1;
    }
    if (!found) {
        *diag = near;
        return -HAL_ERANGE;
    }
    diag->code = 0;
    diag->joint = 0;
    memcpy(q_rad, best_q, sizeof best_q);
    return 0;
}

int rc_ik_track(const rc_arm_t *arm, const rc_pose_t *t, const float q_prev_rad[RC_N_ARM], float max_step_rad,
                float q_rad[RC_N_ARM], rc_ik_diag_t *diag)
{
    float q[RC_N_ARM];
    if (rc_ik(arm, t, q_prev_rad, q, diag) != 0) return -HAL_ERANGE;
    if (max_step(q, q_prev_rad) > max_step_rad) {
        /* the path leaves its configuration: it crosses a singularity (or a limit forces a flip) */
        diag->code = HIL_DBC_RC_EVENT_CODE_SINGULAR_CHOICE;
        diag->joint = 0;
        return -HAL_ERANGE;
    }
    memcpy(q_rad, q, sizeof q);
    return 0;
}

void rc_slot_centre(const rc_container_t *c, unsigned k, float out_m[3])
{
    float along = c->slot_d_m + (float)(k - 1u) * c->slot_s_m;
    out_m[0] = c->x_m + rc_cosf(c->yaw_rad) * along;
    out_m[1] = c->y_m + rc_sinf(c->yaw_rad) * along;
    out_m[2] = c->floor_z_m;
}

void rc_slot_grip_pose(const rc_container_t *c, unsigned k, float load_size_m, rc_pose_t *out)
{
    float p[3];
    rc_slot_centre(c, k, p);
    p[2] += load_size_m; /* centre size/2 above the floor, top face another size/2 */
    rc_pose_down(p, c->yaw_rad, out);
}

void rc_world_to_arm(const rc_pose_t *world, float px_m, float py_m, float base_z_m, rc_pose_t *out)
{
    *out = *world;
    out->p_m[0] -= px_m;
    out->p_m[1] -= py_m;
    out->p_m[2] -= base_z_m;
}
