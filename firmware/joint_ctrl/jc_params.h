/* jc_params.h - axis/global parameter descriptors (numbers, ranges, access,
 * factory values per joint profile: youBot joints 1..5 of a TMCM-1610 fw
 * 2.00, the youBot joint reference section 2; the service robot's joints). */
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

/* Axis parameter numbers (bank 0 of the motor; TMCM-1610 fw 2.00 as the
 * youBot uses them, reference section 2; 5, 60..62, 91, 92 are ours). */
#define JC_AP_TARGET_POS 0
#define JC_AP_ACTUAL_POS 1          /* SAP sets the count (re-zero) */
#define JC_AP_TARGET_VEL 2
#define JC_AP_ACTUAL_VEL 3
#define JC_AP_MAX_POS_VEL 4         /* MaximumPositioningVelocity, rpm */
#define JC_AP_PWM_LIMIT 5           /* the fw 1.4x number; ours for fw 2 */
#define JC_AP_MAX_CURRENT 6         /* mA */
#define JC_AP_MAX_VEL_SET_POS 7     /* position end only below this, rpm */
#define JC_AP_VEL_SWITCH_THR 8      /* velocity loop gain set 1 <-> 2, rpm */
#define JC_AP_HALTED_VEL 9          /* rpm */
#define JC_AP_TARGET_REACHED_DIST 10 /* ticks */
#define JC_AP_ACCEL 11              /* rpm/s */
#define JC_AP_POS_SWITCH_THR 12     /* position loop gain set 1 <-> 2, rpm */
#define JC_AP_RAMP_VEL 13           /* ramp generator speed, rpm */
#define JC_AP_HALLFX_VEL 14
#define JC_AP_INIT_JOINT 15
#define JC_AP_I2T_TAU_MS 25
#define JC_AP_I2T_LIMIT 26
#define JC_AP_I2T_SUM 27
#define JC_AP_I2T_EXCEED_CNT 28
#define JC_AP_I2T_CLEAR 29
#define JC_AP_SOFT_LIMIT_EN 60      /* ours: soft position limits on */
#define JC_AP_SOFT_LIMIT_MIN 61     /* ticks */
#define JC_AP_SOFT_LIMIT_MAX 62     /* ticks */
#define JC_AP_CMD_TIMEOUT_MS 90     /* MotorControllerTimeout */
#define JC_AP_SAFE_STATE 91         /* ours: JC_SAFE_* */
#define JC_AP_KE 92                 /* ours: back-EMF constant, uV/rpm; 0 = no bound */
#define JC_AP_POS_P1 130
#define JC_AP_POS_I1 131
#define JC_AP_POS_D1 132
#define JC_AP_PID_PERIOD_MS 133     /* position and velocity loop period */
#define JC_AP_CUR_LOOP_DIV 134      /* current loop period, 50 us steps */
#define JC_AP_POS_ICLIP1 135
#define JC_AP_VEL_P1 140
#define JC_AP_VEL_I1 141
#define JC_AP_VEL_D1 142
#define JC_AP_VEL_ICLIP1 143
#define JC_AP_RAMP_EN 146
#define JC_AP_ACTUAL_CURRENT 150    /* mA */
#define JC_AP_SUPPLY_CV 151         /* 0.01 V */
#define JC_AP_TEMP_DC 152           /* 0.1 degC */
#define JC_AP_TARGET_PWM 154
#define JC_AP_TARGET_CURRENT 155    /* mA */
#define JC_AP_STATUS_FLAGS 156      /* JC_F_* */
#define JC_AP_SUPPLY_CURRENT 157    /* mA */
#define JC_AP_CLEAR_TIMEOUT 158
#define JC_AP_COMMUTATION_MODE 159
#define JC_AP_CUR_P 172
#define JC_AP_CUR_I 173
#define JC_AP_CUR_D 174
#define JC_AP_CUR_ICLIP 175
#define JC_AP_COMMUTATION_CURRENT 177
#define JC_AP_CUR_ERR 200
#define JC_AP_CUR_ERR_SUM 201
#define JC_AP_POS_ERR 226
#define JC_AP_POS_ERR_SUM 227
#define JC_AP_VEL_ERR 228
#define JC_AP_VEL_ERR_SUM 229
#define JC_AP_POS_P2 230
#define JC_AP_POS_I2 231
#define JC_AP_POS_D2 232
#define JC_AP_POS_ICLIP2 233
#define JC_AP_VEL_P2 234
#define JC_AP_VEL_I2 235
#define JC_AP_VEL_D2 236
#define JC_AP_VEL_ICLIP2 237
#define JC_AP_INERTIA 238
#define JC_AP_BEMF_CONST 239
#define JC_AP_COIL_R_MOHM 240
#define JC_AP_SINE_INIT_VEL 241
#define JC_AP_SINE_INIT_DELAY_MS 244
#define JC_AP_OVERVOLT_PROT 245
#define JC_AP_PASSWORD 248          /* write JC_PROTECT_PASSWORD to unlock */
#define JC_AP_INIT_MODE 249
#define JC_AP_ENC_STEPS 250         /* encoder ticks per motor turn */
#define JC_AP_ENC_DIR 251
#define JC_AP_POLES 253
#define JC_AP_HALL_INVERT 254

/* Global parameters (bank 0). 69..73, 132 as TMCL; 200.. are ours. */
#define JC_GP_BITRATE 69
#define JC_GP_REPLY_ID 70
#define JC_GP_MODULE_ID 71
#define JC_GP_EEPROM_LOCK 73
#define JC_GP_TICK_MS 132
#define JC_GP_STORE_STATUS 200   /* bit0 corrupt->factory, bit1 slot recovered, bit2 write failed, bit3 no store */
#define JC_GP_CNT_RX 201         /* TMCL requests received */
#define JC_GP_CNT_DLC 202        /* wrong dlc (TMCL and PD_IN) */
#define JC_GP_CNT_CHECKSUM 203   /* status 1 */
#define JC_GP_CNT_CMD 204        /* status 2 and 6 */
#define JC_GP_CNT_TYPE 205       /* status 3 */
#define JC_GP_CNT_VALUE 206      /* status 4 (and rejected PD_IN) */
#define JC_GP_CNT_PROTECT 207    /* status 5 and 8 */
#define JC_GP_CNT_CMD_TIMEOUT 208
#define JC_GP_CNT_SENSOR_TIMEOUT 209
#define JC_GP_CNT_HOST_HB_TIMEOUT 210
#define JC_GP_CNT_NVM_ERR 211
#define JC_GP_CNT_I2T 212
#define JC_GP_CNT_OVERCURRENT 213
#define JC_GP_CNT_PD_IN 214
#define JC_GP_CNT_SOFT_LIMIT 215 /* soft-limit stops (AP 60..62) */
#define JC_GP_CNT_ENC_STUCK 216  /* encoder implausible (back-EMF without counts) */
#define JC_GP_HB_PERIOD_MS 220   /* heartbeat producer, 0 = off */
#define JC_GP_HOST_HB_MS 221     /* host heartbeat consumer, 0 = off; timeout 1.5x */
#define JC_GP_CNT_FIRST 201
#define JC_GP_CNT_LAST 216

/* Bank 2: user variables; 0..15 are write protected (youBot). */
#define JC_BANK_GLOBAL 0
#define JC_BANK_USER 2
#define JC_NUM_UV 56
#define JC_NUM_AP 256
#define JC_NUM_GP 256
#define JC_UV_FIRST_FREE 16

/* Factory columns: one per joint profile (jc_profile.h JC_SET_*). */
#define JC_NUM_SETS 13

#define JC_P_R 1u      /* readable */
#define JC_P_W 2u      /* writable */
#define JC_P_STORE 4u  /* STAP/RSAP allowed */
#define JC_P_PROT 8u   /* write needs the AP 248 password (status 8) */
#define JC_P_LIVE 16u  /* value computed by the firmware */

typedef struct jc_param_desc {
    uint8_t num;
    uint8_t flags;
    int32_t min, max;
    int32_t factory[JC_NUM_SETS]; /* one column per joint profile (JC_SET_*) */
} jc_param_desc_t;

/** NULL when the number is not a parameter (status 3). */
const jc_param_desc_t *jc_ap_desc(uint8_t num);
const jc_param_desc_t *jc_gp_desc(uint8_t num);

#endif /* JC_PARAMS_H */
