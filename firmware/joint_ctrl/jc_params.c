/* jc_params.c - parameter tables. Factory values of the youBot columns:
 * reference table "fw2" (A1: joint_configurator arm-N.cfg). Ours (not in
 * the reference) are marked. The service robot's columns (PUMA 560 joints,
 * platform axes; docs/joint_ctrl.md "Joint profiles") are derived from
 * plant/params/service_robot.params: AP 6 = i_max, AP 25/26 = a continuous
 * current (3.5 A arm, 1.5 A wrist, 3 A platform) over the youBot time
 * constants, AP 61/62 = q_min/q_max (x_min/x_max) in motor ticks
 * (direction * gear_ratio * q * encoder_ticks / 2 pi; ticks_per_m * x),
 * AP 92 = kt * 2 pi / 60 in uV/rpm, AP 240 = resistance, AP 253 = poles;
 * loop gains: the youBot joint-2 set (estimate), except the platform axes'
 * velocity P (AP 234) 6000: their motor sees ~16x the inertia of a youBot
 * joint's (83 kg at 400 rad/m), and with 2000 they limit-cycle +-3 mm;
 * build/bin/robot_loop measures both (docs/plant.md "Service robot"). */
#include "jc_params.h"

#include <stddef.h>

#define RW (JC_P_R | JC_P_W)
#define RWS (JC_P_R | JC_P_W | JC_P_STORE)
#define RO (JC_P_R | JC_P_LIVE)
#define PROT (JC_P_R | JC_P_W | JC_P_STORE | JC_P_PROT)
/* One factory column per joint profile (jc_profile.c, JC_SET_*): youBot
 * joints 1..5, PUMA 560 joints 1..6, platform axes x, y. */
#define YB5(v) v, v, v, v, v
#define ALL(v) {YB5(v), v, v, v, v, v, v, v, v}
#define I32MIN (-2147483647 - 1)
#define I32MAX 2147483647

static const jc_param_desc_t ap_tab[] = {
    {JC_AP_TARGET_POS, RW, -JC_POS_RANGE_TICKS, JC_POS_RANGE_TICKS, ALL(0)}, /* target position */
    {JC_AP_ACTUAL_POS, RW | JC_P_LIVE, -JC_POS_RANGE_TICKS, JC_POS_RANGE_TICKS, ALL(0)}, /* actual position; SAP sets the count */
    {JC_AP_TARGET_VEL, RW, -JC_VEL_RANGE_RPM, JC_VEL_RANGE_RPM, ALL(0)}, /* target velocity */
    {JC_AP_ACTUAL_VEL, RO, 0, 0, ALL(0)},                    /* actual velocity */
    {JC_AP_MAX_POS_VEL, RWS, 0, JC_VEL_RANGE_RPM, {YB5(4000), 1500, 1500, 1500, 4000, 4000, 4000, 4000, 4000}},
    {JC_AP_PWM_LIMIT, RWS, 0, 32767, ALL(32767)},           /* PWM limit (fw 1.4x number; ours for fw2) */
    {JC_AP_MAX_CURRENT, RWS, 0, 20000, {5768, 5768, 3899, 2746, 1750, 6000, 6000, 6000, 3000, 3000, 3000, 5000, 5000}},
    {JC_AP_MAX_VEL_SET_POS, RWS, 0, 200000, ALL(500)},
    {JC_AP_VEL_SWITCH_THR, RWS, 0, 200000, ALL(0)},
    {JC_AP_HALTED_VEL, RWS, 0, 200000, ALL(5)},
    {JC_AP_TARGET_REACHED_DIST, RWS, 0, 65535, ALL(5)},
    {JC_AP_ACCEL, RWS, 1, 1000000, ALL(2000)},       /* 0 would make the position ramp jump */
    {JC_AP_POS_SWITCH_THR, RWS, 0, 200000, ALL(0)},
    {JC_AP_RAMP_VEL, RO, 0, 0, ALL(0)},
    {JC_AP_HALLFX_VEL, RWS, 0, 200000, ALL(2000)},
    {JC_AP_INIT_JOINT, RW, 0, 1, ALL(0)},
    {JC_AP_I2T_TAU_MS, RWS, 1, 1000000, {16600, 16600, 16600, 13200, 8100, 16600, 16600, 16600, 13200, 13200, 13200, 16600, 16600}},
    {JC_AP_I2T_LIMIT, RWS, 0, I32MAX, {156250, 156250, 156250, 25540, 3285, 203350, 203350, 203350, 29700, 29700, 29700, 149400, 149400}},
    {JC_AP_I2T_SUM, RO, 0, 0, ALL(0)},
    {JC_AP_I2T_EXCEED_CNT, RO, 0, 0, ALL(0)},
    {JC_AP_I2T_CLEAR, RW, 0, 1, ALL(0)},
    /* 60..62 (ours): optional soft position limits, off by default as on the
     * real board (the youBot driver protects the range); the window is the
     * driver's tick range after calibration (reference section 4, D5). */
    {JC_AP_SOFT_LIMIT_EN, RWS, 0, 1, ALL(0)},
    {JC_AP_SOFT_LIMIT_MIN, RWS, -JC_POS_RANGE_TICKS, JC_POS_RANGE_TICKS, {-580000, -260000, -320000, -155000, -255000, -111308, -161722, -80559, -92933, -79914, -226650, -127324, -127324}},
    {JC_AP_SOFT_LIMIT_MAX, RWS, -JC_POS_RANGE_TICKS, JC_POS_RANGE_TICKS, {-1000, -1000, -1000, -1000, -5000, 111308, 161722, 80559, 143624, 79914, 226650, 381972, 381972}},
    {JC_AP_CMD_TIMEOUT_MS, RWS, 0, 65535, ALL(100)},
    /* 91, 92 (ours): safe state (0 off, 1 brake, 2 hold; factory hold, not
     * the real board's bridge-off) and the back-EMF constant in uV/rpm
     * (Kt * 2 pi / 60: 33.5 / 51 / 49 mNm/A, reference section 4). */
    {JC_AP_SAFE_STATE, RWS, 0, 2, ALL(2)},
    {JC_AP_KE, RWS, 0, 100000, {3508, 3508, 3508, 5341, 5131, 23876, 23876, 23876, 5466, 5466, 5466, 5466, 5466}},
    {JC_AP_POS_P1, RWS, 0, 65535, {200, 200, 200, 200, 50, 200, 200, 200, 200, 200, 200, 200, 200}},
    {JC_AP_POS_I1, RWS, 0, 65535, ALL(0)},
    {JC_AP_POS_D1, RWS, 0, 65535, ALL(0)},
    {JC_AP_PID_PERIOD_MS, RWS, 0, 10, ALL(1)},
    {JC_AP_CUR_LOOP_DIV, RWS, 0, 10, ALL(1)},
    {JC_AP_POS_ICLIP1, RWS, 0, 65535, ALL(500)},
    {JC_AP_VEL_P1, RWS, 0, 65535, ALL(200)},
    {JC_AP_VEL_I1, RWS, 0, 65535, ALL(200)},
    {JC_AP_VEL_D1, RWS, 0, 65535, ALL(0)},
    {JC_AP_VEL_ICLIP1, RWS, 0, 65535, ALL(500)},
    {JC_AP_RAMP_EN, RWS, 0, 1, ALL(1)},
    {JC_AP_ACTUAL_CURRENT, RO, 0, 0, ALL(0)},
    {JC_AP_SUPPLY_CV, RO, 0, 0, ALL(0)},
    {JC_AP_TEMP_DC, RO, 0, 0, ALL(0)},
    {JC_AP_TARGET_PWM, RW, -32767, 32767, ALL(0)},         /* target PWM (PWM mode) */
    {JC_AP_TARGET_CURRENT, RW, -20000, 20000, ALL(0)},         /* target current (current mode) */
    {JC_AP_STATUS_FLAGS, RO, 0, 0, ALL(0)},
    {JC_AP_SUPPLY_CURRENT, RO, 0, 0, ALL(0)},
    {JC_AP_CLEAR_TIMEOUT, RW, I32MIN, I32MAX, ALL(0)},        /* any write clears the timeout flag */
    {JC_AP_COMMUTATION_MODE, RWS, 0, 7, ALL(7)},
    {JC_AP_CUR_P, RWS, 0, 65535, {1200, 1500, 1500, 3000, 4000, 1500, 1500, 1500, 1500, 1500, 1500, 1500, 1500}},
    {JC_AP_CUR_I, RWS, 0, 65535, {1000, 1500, 1500, 3000, 4000, 1500, 1500, 1500, 1500, 1500, 1500, 1500, 1500}},
    {JC_AP_CUR_D, RWS, 0, 65535, ALL(0)},
    {JC_AP_CUR_ICLIP, RWS, 0, 65535, ALL(1000)},
    {JC_AP_COMMUTATION_CURRENT, PROT, 0, 20000, ALL(3000)},         /* commutation current mA */
    {JC_AP_CUR_ERR, RO, 0, 0, ALL(0)},
    {JC_AP_CUR_ERR_SUM, RO, 0, 0, ALL(0)},
    {JC_AP_POS_ERR, RO, 0, 0, ALL(0)},
    {JC_AP_POS_ERR_SUM, RO, 0, 0, ALL(0)},
    {JC_AP_VEL_ERR, RO, 0, 0, ALL(0)},
    {JC_AP_VEL_ERR_SUM, RO, 0, 0, ALL(0)},
    {JC_AP_POS_P2, RWS, 0, 65535, {200, 200, 200, 200, 50, 200, 200, 200, 200, 200, 200, 200, 200}},
    {JC_AP_POS_I2, RWS, 0, 65535, ALL(0)},
    {JC_AP_POS_D2, RWS, 0, 65535, ALL(0)},
    {JC_AP_POS_ICLIP2, RWS, 0, 65535, ALL(1000)},
    {JC_AP_VEL_P2, RWS, 0, 65535, {2500, 2000, 2000, 1000, 800, 2000, 2000, 2000, 2000, 2000, 2000, 6000, 6000}},
    {JC_AP_VEL_I2, RWS, 0, 65535, {2000, 6000, 4000, 2000, 600, 6000, 6000, 6000, 6000, 6000, 6000, 6000, 6000}},
    {JC_AP_VEL_D2, RWS, 0, 65535, ALL(0)},
    {JC_AP_VEL_ICLIP2, RWS, 0, 65535, ALL(1000)},
    {JC_AP_INERTIA, PROT, 0, 65535, ALL(0)},
    {JC_AP_BEMF_CONST, PROT, 0, 65535, ALL(0)},
    {JC_AP_COIL_R_MOHM, PROT, 0, 65535, {YB5(978), 2840, 2840, 2840, 566, 566, 566, 566, 566}},          /* coil resistance mOhm */
    {JC_AP_SINE_INIT_VEL, PROT, -200000, 200000, ALL(-200)},
    {JC_AP_SINE_INIT_DELAY_MS, PROT, 0, 65535, ALL(1000)},         /* sine-init delay ms */
    {JC_AP_OVERVOLT_PROT, PROT, 0, 1, ALL(1)},
    {JC_AP_PASSWORD, JC_P_R | JC_P_W, I32MIN, I32MAX, ALL(0)}, /* password */
    {JC_AP_INIT_MODE, PROT, 0, 7, ALL(1)},
    {JC_AP_ENC_STEPS, PROT, 16, 65535, ALL(4000)},
    {JC_AP_ENC_DIR, PROT, 0, 1, ALL(1)},
    {JC_AP_POLES, PROT, 2, 64, {16, 16, 16, 16, 8, 8, 8, 8, 8, 8, 8, 8, 8}},
    {JC_AP_HALL_INVERT, PROT, 0, 1, ALL(1)},
};

static const jc_param_desc_t gp_tab[] = {
    {JC_GP_BITRATE, RWS, 1, 8, ALL(8)},                  /* CAN bit rate (8 = 1 Mbit/s) */
    {JC_GP_REPLY_ID, RWS, 0, 0x7FF, {0x41, 0x42, 0x43, 0x44, 0x45, 0x41, 0x42, 0x43, 0x44, 0x45, 0x46, 0x47, 0x48}},
    {JC_GP_MODULE_ID, RWS, 1, 0x7FF, {1, 2, 3, 4, 5, 1, 2, 3, 4, 5, 6, 7, 8}},
    {JC_GP_EEPROM_LOCK, RW, I32MIN, I32MAX, ALL(0)},         /* 1234 lock, 4321 unlock */
    {JC_GP_TICK_MS, RO, 0, 0, ALL(0)},
    {JC_GP_STORE_STATUS, RO, 0, 0, ALL(0)},
    {JC_GP_CNT_RX, RW | JC_P_LIVE, 0, 0, ALL(0)},      /* counters 201..214: SGP 0 clears */
    {JC_GP_CNT_DLC, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {JC_GP_CNT_CHECKSUM, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {JC_GP_CNT_CMD, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {JC_GP_CNT_TYPE, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {JC_GP_CNT_VALUE, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {JC_GP_CNT_PROTECT, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {JC_GP_CNT_CMD_TIMEOUT, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {JC_GP_CNT_SENSOR_TIMEOUT, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {JC_GP_CNT_HOST_HB_TIMEOUT, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {JC_GP_CNT_NVM_ERR, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {JC_GP_CNT_I2T, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {JC_GP_CNT_OVERCURRENT, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {JC_GP_CNT_PD_IN, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {JC_GP_CNT_SOFT_LIMIT, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {JC_GP_CNT_ENC_STUCK, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {JC_GP_HB_PERIOD_MS, RWS, 0, 65535, ALL(100)},
    {JC_GP_HOST_HB_MS, RWS, 0, 65535, ALL(0)},
};

static const jc_param_desc_t *find(const jc_param_desc_t *t, size_t n, uint8_t num)
{
    for (size_t k = 0; k < n; k++)
        if (t[k].num == num) return &t[k];
    return NULL;
}

const jc_param_desc_t *jc_ap_desc(uint8_t num)
{
    return find(ap_tab, sizeof ap_tab / sizeof ap_tab[0], num);
}

const jc_param_desc_t *jc_gp_desc(uint8_t num)
{
    return find(gp_tab, sizeof gp_tab / sizeof gp_tab[0], num);
}
