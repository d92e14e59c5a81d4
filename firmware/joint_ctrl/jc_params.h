/* jc_params.h - axis/global parameter descriptors (numbers, ranges, access,
 * factory values for joints 1..5 of a TMCM-1610 fw 2.00; reference:
 * ../shared/reference/youbot_joint.md section 2). */
#ifndef JC_PARAMS_H
#define JC_PARAMS_H

#include <stdint.h>

/* Value ranges (ours, narrower than the real board's, docs/joint_ctrl.md):
 * positions (AP 0, 1, 61, 62) within +-1e6 ticks = 250 motor turns (1.6 joint
 * turns at 156:1, > every joint's range); velocities (ROR/ROL, AP 2, AP 4)
 * within +-10000 rpm, above every joint motor's 24 V no-load speed
 * (6840 rpm at Kt 33.5 mNm/A). */
#define JC_POS_RANGE_TICKS 1000000
#define JC_VEL_RANGE_RPM 10000

#define JC_P_R 1u      /* readable */
#define JC_P_W 2u      /* writable */
#define JC_P_STORE 4u  /* STAP/RSAP allowed */
#define JC_P_PROT 8u   /* write needs the AP 248 password (status 8) */
#define JC_P_LIVE 16u  /* value computed by the firmware */

typedef struct jc_param_desc {
    uint8_t num;
    uint8_t flags;
    int32_t min, max;
    int32_t factory[5]; /* joints 1..5 */
} jc_param_desc_t;

/** NULL when the number is not a parameter (status 3). */
const jc_param_desc_t *jc_ap_desc(uint8_t num);
const jc_param_desc_t *jc_gp_desc(uint8_t num);

#endif /* JC_PARAMS_H */
