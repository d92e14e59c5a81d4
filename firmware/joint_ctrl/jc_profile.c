/* jc_profile.c - the joint profile table (jc_profile.h). youBot: the
 * reference values (gear [youbot_driver], Kt, R 978 mOhm AP 240, L 0.573 mH
 * estimate). Service robot: plant/params/service_robot.params ([joint1..6],
 * [platform]); docs/joint_ctrl.md "Joint profiles". */
#include "jc_profile.h"

#include <stddef.h>

#define YB_L_UH 573u /* estimate (docs/joint_ctrl.md) */
/* Supply windows, 0.01 V: the youBot's 24 V board (18..30 V, the values
 * joint_ctrl always had); the robot's TMCM-1630-class boards run 14.5..48 V
 * ([PyTrinamic] TMCM1630.py), flagged above 50 V (estimate: 48 V + 4 %). */
#define YB_SUPPLY 1800, 3000
#define TMCM1630_SUPPLY 1450, 5000

static const jc_profile_t profiles[] = {
    {"youbot.j1", 1, JC_SET_YOUBOT_J1 + 0, JC_AXIS_ROTARY, 156000, 4000, 0, YB_SUPPLY, 33500, 978, YB_L_UH},
    {"youbot.j2", 2, JC_SET_YOUBOT_J1 + 1, JC_AXIS_ROTARY, 156000, 4000, 0, YB_SUPPLY, 33500, 978, YB_L_UH},
    {"youbot.j3", 3, JC_SET_YOUBOT_J1 + 2, JC_AXIS_ROTARY, 100000, 4000, 0, YB_SUPPLY, 33500, 978, YB_L_UH},
    {"youbot.j4", 4, JC_SET_YOUBOT_J1 + 3, JC_AXIS_ROTARY, 71000, 4000, 0, YB_SUPPLY, 51000, 978, YB_L_UH},
    {"youbot.j5", 5, JC_SET_YOUBOT_J1 + 4, JC_AXIS_ROTARY, 71000, 4000, 0, YB_SUPPLY, 49000, 978, YB_L_UH},
    {"puma.j1", 1, JC_SET_PUMA_J1 + 0, JC_AXIS_ROTARY, 62611, 4000, 0, TMCM1630_SUPPLY, 228000, 2840, 2800},
    {"puma.j2", 2, JC_SET_PUMA_J1 + 1, JC_AXIS_ROTARY, 107815, 4000, 0, TMCM1630_SUPPLY, 228000, 2840, 2800},
    {"puma.j3", 3, JC_SET_PUMA_J1 + 2, JC_AXIS_ROTARY, 53706, 4000, 0, TMCM1630_SUPPLY, 228000, 2840, 2800},
    {"puma.j4", 4, JC_SET_PUMA_J1 + 3, JC_AXIS_ROTARY, 76036, 4000, 0, TMCM1630_SUPPLY, 52200, 566, 300},
    {"puma.j5", 5, JC_SET_PUMA_J1 + 4, JC_AXIS_ROTARY, 71923, 4000, 0, TMCM1630_SUPPLY, 52200, 566, 300},
    {"puma.j6", 6, JC_SET_PUMA_J1 + 5, JC_AXIS_ROTARY, 76686, 4000, 0, TMCM1630_SUPPLY, 52200, 566, 300},
    {"platform.x", 7, JC_SET_PLATFORM_X, JC_AXIS_LINEAR, 5000, 4000, 254648, TMCM1630_SUPPLY, 52200, 566, 300},
    {"platform.y", 8, JC_SET_PLATFORM_Y, JC_AXIS_LINEAR, 5000, 4000, 254648, TMCM1630_SUPPLY, 52200, 566, 300},
};

_Static_assert(sizeof profiles / sizeof profiles[0] == JC_NUM_SETS,
               "one factory column per profile");

static int jc_streq(const char *a, const char *b)
{
    while (*a && *a == *b) {
        a++;
        b++;
    }
    return *a == *b;
}

const jc_profile_t *jc_profile_at(unsigned k)
{
    return k < sizeof profiles / sizeof profiles[0] ? &profiles[k] : NULL;
}

const jc_profile_t *jc_profile_find(const char *name)
{
    if (!name) return NULL;
    for (unsigned k = 0; k < sizeof profiles / sizeof profiles[0]; k++)
        if (jc_streq(profiles[k].name, name)) return &profiles[k];
    return NULL;
}

const jc_profile_t *jc_profile_youbot(uint8_t joint)
{
    if (joint < 1 || joint > 5) return NULL;
    return &profiles[JC_SET_YOUBOT_J1 + joint - 1];
}
