/* p560.h - the arm of the unit tests: Corke's p560 (standard DH, d1 0.672 m
 * as robotics-toolbox-python; /work/shared/reference service_robot.md sec. 1),
 * the youBot-like limits of the PY model, a home pose bent at the elbow. */
#ifndef TEST_P560_H
#define TEST_P560_H

#include <string.h>

#include "rc_kin.h"
#include "rc_math.h"

#define DEG(x) ((float)(x) * (RC_PI_F / 180.0f))

static void p560_arm(rc_arm_t *arm)
{
    memset(arm, 0, sizeof *arm);
    const rc_dh_t dh[RC_N_ARM] = {
        {0.672f, 0.0f, RC_HALF_PI_F, 0.0f},   {0.0f, 0.4318f, 0.0f, 0.0f},
        {0.15005f, 0.0203f, -RC_HALF_PI_F, 0.0f}, {0.4318f, 0.0f, RC_HALF_PI_F, 0.0f},
        {0.0f, 0.0f, -RC_HALF_PI_F, 0.0f},    {0.0f, 0.0f, 0.0f, 0.0f},
    };
    memcpy(arm->dh, dh, sizeof dh);
    const float lim_deg[RC_N_ARM] = {160, 110, 135, 266, 100, 266};
    const float home_deg[RC_N_ARM] = {0, 45, -135, 0, -45, 0};
    for (int i = 0; i < RC_N_ARM; i++) {
        arm->q_min_rad[i] = -DEG(lim_deg[i]);
        arm->q_max_rad[i] = DEG(lim_deg[i]);
        arm->q_home_rad[i] = DEG(home_deg[i]);
    }
    arm->tool_d_m = 0.1f;
    arm->wrist_min_rad = DEG(5);
    arm->elbow_min_rad = DEG(5);
    arm->shoulder_min_m = 0.05f;
}

#endif /* TEST_P560_H */
