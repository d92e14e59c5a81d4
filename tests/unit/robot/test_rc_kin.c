/* test_rc_kin.c - robot_ctrl's kinematics: float math against libm, FK(IK(T)) == T
 * on many poses and all 8 branches, reach / singularity / limit detection, slots. */
#include <math.h>
#include <stdint.h>

#include "check.h"
#include "hal.h"
#include "hil_dbc.h"
#include "p560.h"

static uint32_t rng = 12345u;
static float frand(float lo, float hi)
{
    rng = rng * 1664525u + 1013904223u;
    return lo + (hi - lo) * (float)(rng >> 8) / 16777216.0f;
}

static float pose_err(const rc_pose_t *a, const rc_pose_t *b, float *rot_err)
{
    float e = 0, r = 0;
    for (int i = 0; i < 3; i++) {
        e = fmaxf(e, fabsf(a->p_m[i] - b->p_m[i]));
        for (int j = 0; j < 3; j++) r = fmaxf(r, fabsf(a->r[i][j] - b->r[i][j]));
    }
    *rot_err = r;
    return e;
}

static void test_math(void)
{
    double worst_sin = 0, worst_atan = 0, worst_acos = 0;
    for (int i = -20000; i <= 20000; i++) {
        float x = (float)i * 0.00157f;
        worst_sin = fmax(worst_sin, fabs((double)rc_sinf(x) - sin((double)x)));
        worst_sin = fmax(worst_sin, fabs((double)rc_cosf(x) - cos((double)x)));
        float y = frand(-3, 3), z = frand(-3, 3);
        worst_atan = fmax(worst_atan, fabs((double)rc_atan2f(y, z) - atan2((double)y, (double)z)));
        float c = frand(-1, 1);
        worst_acos = fmax(worst_acos, fabs((double)rc_acosf(c) - acos((double)c)));
        worst_acos = fmax(worst_acos, fabs((double)rc_asinf(c) - asin((double)c)));
    }
    CHECK(worst_sin < 1e-6, "sin/cos error %g", worst_sin);
    CHECK(worst_atan < 1e-6, "atan2 error %g", worst_atan);
    CHECK(worst_acos < 2e-4, "asin/acos error %g (ends of the range: sqrt of a float)", worst_acos);
    CHECK(fabs((double)rc_acosf(0.5f) - acos(0.5)) < 1e-6);
    CHECK(rc_sqrtf(-1.0f) == 0.0f && rc_sqrtf(NAN) == 0.0f && fabsf(rc_sqrtf(2.0f) - 1.41421356f) < 1e-6f);
    CHECK(rc_atan2f(0, 0) == 0.0f && fabsf(rc_atan2f(0, -1) - RC_PI_F) < 1e-6f);
    CHECK(!rc_isfinitef(NAN) && !rc_isfinitef(INFINITY) && rc_isfinitef(1e30f));
    CHECK(fabsf(rc_wrap_pif(7.0f) - (7.0f - RC_TWO_PI_F)) < 1e-5f);
}

/* Random joint vectors inside the limits, away from the singular margins:
 * every branch that solves reproduces the pose, the original is among them. */
static void test_round_trip(void)
{
    rc_arm_t arm;
    p560_arm(&arm);
    CHECK_EQ(rc_arm_check(&arm), 0);
    int poses = 0, solved_branches = 0, all8 = 0, branch_seen[RC_IK_BRANCHES] = {0};
    float worst_p = 0, worst_r = 0;
    int singular = 0;
    rc_arm_t nomargin = arm;
    nomargin.wrist_min_rad = nomargin.elbow_min_rad = nomargin.shoulder_min_m = 0;
    rc_arm_t wide = arm; /* limits +-2 pi: every branch of a generic pose exists */
    for (int i = 0; i < RC_N_ARM; i++) { wide.q_min_rad[i] = -RC_TWO_PI_F; wide.q_max_rad[i] = RC_TWO_PI_F; }
    for (int n = 0; n < 3000; n++) {
        float q[RC_N_ARM];
        for (int i = 0; i < RC_N_ARM; i++) q[i] = frand(arm.q_min_rad[i], arm.q_max_rad[i]);
        rc_pose_t t;
        rc_fk(&arm, q, &t);
        float sol[RC_N_ARM];
        rc_ik_diag_t d;
        /* without margins every pose inside the limits has a solution */
        CHECK(rc_ik(&nomargin, &t, q, sol, &d) == 0, "code %d", d.code);
        /* with them, tracking from the original: that one, or refused as singular */
        if (rc_ik_track(&arm, &t, q, 0.01f, sol, &d) != 0) {
            CHECK(d.code == HIL_DBC_RC_EVENT_CODE_SINGULAR_CHOICE, "code %d", d.code);
            singular++;
            continue;
        }
        float maxdq = 0;
        for (int i = 0; i < RC_N_ARM; i++) maxdq = fmaxf(maxdq, fabsf(sol[i] - q[i]));
        CHECK(maxdq < 1e-3f, "the nearest branch is the original configuration: max dq %g", maxdq);
        poses++;
        int ok = 0;
        for (unsigned b = 0; b < RC_IK_BRANCHES; b++) {
            float qb[RC_N_ARM];
            if (rc_ik_branch(&wide, &t, b, qb, &d) != 0) continue;
            ok++;
            branch_seen[b]++;
            rc_pose_t back;
            rc_fk(&arm, qb, &back);
            float re, pe = pose_err(&t, &back, &re);
            worst_p = fmaxf(worst_p, pe);
            worst_r = fmaxf(worst_r, re);
        }
        solved_branches += ok;
        all8 += ok == RC_IK_BRANCHES;
    }
    CHECK(poses > 2000 && singular > 10, "%d poses solved, %d singular", poses, singular);
    CHECK(all8 > poses * 9 / 10, "all 8 branches on %d of %d poses", all8, poses);
    for (unsigned b = 0; b < RC_IK_BRANCHES; b++) CHECK(branch_seen[b] > 1000, "branch %u: %d", b, branch_seen[b]);
    CHECK(worst_p < 1e-4f, "position error %g m", worst_p);
    CHECK(worst_r < 1e-4f, "rotation error %g", worst_r);
    printf("round trip: %d poses (%d refused: margins), %d branch solutions, worst %.3g m, %.3g\n", poses,
           singular, solved_branches, worst_p, worst_r);
}

static void test_detection(void)
{
    rc_arm_t arm;
    p560_arm(&arm);
    float q[RC_N_ARM];
    rc_ik_diag_t d;
    rc_pose_t t;
    /* 2 m away: out of reach */
    float far[3] = {2.0f, 0.0f, 0.7f};
    rc_pose_down(far, 0, &t);
    CHECK(rc_ik(&arm, &t, NULL, q, &d) == -HAL_ERANGE && d.code == HIL_DBC_RC_EVENT_CODE_OUT_OF_REACH_CHOICE);
    /* inside the shoulder offset circle (r < d3): out of reach */
    float in[3] = {0.05f, 0.0f, 0.9f};
    rc_pose_down(in, 0, &t);
    CHECK(rc_ik(&arm, &t, NULL, q, &d) == -HAL_ERANGE && d.code == HIL_DBC_RC_EVENT_CODE_OUT_OF_REACH_CHOICE,
          "code %d", d.code);
    /* just inside that circle (1 cm): the shoulder singularity's neighbourhood, said so */
    float in2[3] = {0.14f, 0.0f, 0.9f};
    rc_pose_down(in2, 0, &t);
    CHECK(rc_ik(&arm, &t, NULL, q, &d) == -HAL_ERANGE && d.code == HIL_DBC_RC_EVENT_CODE_SINGULAR_CHOICE,
          "code %d", d.code);
    /* wrist singular: q5 = 0 (axes 4 and 6 aligned): that configuration is refused; the
     * pose is reached by another one (a planned joint motion, not a jump), but a path
     * through it is refused */
    const float qw[RC_N_ARM] = {0.3f, 0.6f, -1.8f, 0.2f, 0.0f, 0.4f};
    rc_fk(&arm, qw, &t);
    float qa[RC_N_ARM];
    CHECK(rc_ik(&arm, &t, qw, qa, &d) == 0, "code %d", d.code);
    float far_rad = 0;
    for (int i = 0; i < RC_N_ARM; i++) far_rad = fmaxf(far_rad, fabsf(qa[i] - qw[i]));
    CHECK(far_rad > 0.3f, "another configuration: %g", far_rad);
    CHECK(rc_ik_track(&arm, &t, qw, 0.2f, q, &d) == -HAL_ERANGE && d.code == HIL_DBC_RC_EVENT_CODE_SINGULAR_CHOICE);
    for (unsigned b = 0; b < RC_IK_BRANCHES; b++) {
        float qb[RC_N_ARM];
        int rc = rc_ik_branch(&arm, &t, b, qb, &d);
        if (rc != 0 && d.code == HIL_DBC_RC_EVENT_CODE_SINGULAR_CHOICE) continue;
        CHECK(rc != 0 || fabsf(qb[0] - qw[0]) > 0.3f || fabsf(qb[2] - qw[2]) > 0.3f,
              "branch %u: the singular configuration is never a solution", b);
    }
    const float qw2[RC_N_ARM] = {0.3f, 0.6f, -1.8f, 0.2f, DEG(3), 0.4f}; /* within the 5 deg margin */
    rc_fk(&arm, qw2, &t);
    CHECK(rc_ik_track(&arm, &t, qw2, 0.2f, q, &d) == -HAL_ERANGE && d.code == HIL_DBC_RC_EVENT_CODE_SINGULAR_CHOICE);
    const float qw3[RC_N_ARM] = {0.3f, 0.6f, -1.8f, 0.2f, DEG(8), 0.4f}; /* outside it */
    rc_fk(&arm, qw3, &t);
    CHECK(rc_ik_track(&arm, &t, qw3, 0.2f, q, &d) == 0, "code %d", d.code);
    /* a straight path from q5 = 8 deg down through q5 = 0: refused on the way */
    rc_pose_t a0, a1;
    rc_fk(&arm, qw3, &a0);
    const float qw4[RC_N_ARM] = {0.3f, 0.6f, -1.8f, 0.2f, DEG(-8), 0.4f};
    rc_fk(&arm, qw4, &a1);
    float qp[RC_N_ARM];
    memcpy(qp, qw3, sizeof qp);
    int refused = 0;
    for (int n = 1; n <= 16 && !refused; n++) {
        rc_pose_t p = a0;
        float sv = (float)n / 16.0f;
        for (int i = 0; i < 3; i++) p.p_m[i] = a0.p_m[i] + sv * (a1.p_m[i] - a0.p_m[i]);
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) p.r[i][j] = a0.r[i][j] + sv * (a1.r[i][j] - a0.r[i][j]);
        float qn[RC_N_ARM];
        if (rc_ik_track(&arm, &p, qp, 0.2f, qn, &d) != 0) refused = n;
        else memcpy(qp, qn, sizeof qp);
    }
    CHECK(refused > 0 && d.code == HIL_DBC_RC_EVENT_CODE_SINGULAR_CHOICE, "refused at point %d", refused);
    /* elbow stretched: theta3 = theta3* = -pi/2 + atan2(a3, d4) */
    const float qe[RC_N_ARM] = {0.2f, 0.3f, -RC_HALF_PI_F + atan2f(0.0203f, 0.4318f), 0.1f, 0.7f, 0.0f};
    rc_fk(&arm, qe, &t);
    CHECK(rc_ik(&arm, &t, NULL, q, &d) == -HAL_ERANGE && d.code == HIL_DBC_RC_EVENT_CODE_SINGULAR_CHOICE,
          "code %d", d.code);
    /* shoulder: wrist centre on the line r = d3 (above the base, offset d3) */
    rc_pose_t s;
    rc_fk(&arm, qw3, &s);
    float wc[3] = {0.01f, 0.15005f, 0.672f + 0.5f};
    for (int i = 0; i < 3; i++) s.p_m[i] = wc[i] + arm.tool_d_m * s.r[i][2];
    CHECK(rc_ik(&arm, &s, NULL, q, &d) == -HAL_ERANGE && d.code == HIL_DBC_RC_EVENT_CODE_SINGULAR_CHOICE,
          "code %d", d.code);
    /* joint limit: a reachable pose whose every branch needs J1 beyond +-160 deg */
    rc_arm_t narrow = arm;
    narrow.q_min_rad[0] = DEG(-20);
    narrow.q_max_rad[0] = DEG(20);
    narrow.q_home_rad[0] = 0;
    const float ql[RC_N_ARM] = {DEG(90), 0.6f, -1.8f, 0.2f, 0.7f, 0.4f};
    rc_fk(&arm, ql, &t);
    CHECK(rc_ik(&arm, &t, NULL, q, &d) == 0);
    CHECK(rc_ik(&narrow, &t, NULL, q, &d) == -HAL_ERANGE && d.code == HIL_DBC_RC_EVENT_CODE_JOINT_LIMIT_CHOICE &&
              d.joint == 1, "code %d joint %d", d.code, d.joint);
    /* structure check */
    rc_arm_t bad = arm;
    bad.dh[3].a_m = 0.05f;
    CHECK_EQ(rc_arm_check(&bad), -HAL_EINVAL);
    bad = arm;
    bad.q_home_rad[1] = DEG(120);
    CHECK_EQ(rc_arm_check(&bad), -HAL_EINVAL);
}

static void test_slots(void)
{
    rc_container_t c = {.x_m = 1.0f, .y_m = 0.5f, .yaw_rad = RC_HALF_PI_F, .floor_z_m = 0.3f, .slot_count = 3,
                        .slot_s_m = 0.15f, .slot_d_m = 0.1f};
    float p[3];
    rc_slot_centre(&c, 1, p);
    CHECK(fabsf(p[0] - 1.0f) < 1e-6f && fabsf(p[1] - 0.6f) < 1e-6f && p[2] == 0.3f);
    rc_slot_centre(&c, 3, p);
    CHECK(fabsf(p[0] - 1.0f) < 1e-6f && fabsf(p[1] - 0.9f) < 1e-6f);
    rc_pose_t g;
    rc_slot_grip_pose(&c, 2, 0.1f, &g);
    CHECK(fabsf(g.p_m[1] - 0.75f) < 1e-6f && fabsf(g.p_m[2] - 0.4f) < 1e-6f);
    CHECK(g.r[2][2] == -1.0f && fabsf(g.r[1][0] - 1.0f) < 1e-6f, "x_grip along the container's x (yaw 90)");
    float r[3][3];
    rc_rot_zyx(RC_PI_F, 0, RC_HALF_PI_F, r);
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) CHECK(fabsf(r[i][j] - g.r[i][j]) < 1e-6f, "down = roll 180 deg");
    rc_pose_t a;
    rc_world_to_arm(&g, 0.2f, -0.1f, 0.5f, &a);
    CHECK(fabsf(a.p_m[0] - 0.8f) < 1e-6f && fabsf(a.p_m[1] - 0.85f) < 1e-6f && fabsf(a.p_m[2] + 0.1f) < 1e-6f);
}

int main(void)
{
    test_math();
    test_round_trip();
    test_detection();
    test_slots();
    return check_summary("test_rc_kin");
}
