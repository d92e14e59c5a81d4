/* jc_params.c - parameter tables. Factory values: reference table "fw2"
 * (A1: joint_configurator arm-N.cfg). Ours (not in the reference) are marked. */
#include "jc_params.h"

#include <stddef.h>

#define RW (JC_P_R | JC_P_W)
#define RWS (JC_P_R | JC_P_W | JC_P_STORE)
#define RO (JC_P_R | JC_P_LIVE)
#define PROT (JC_P_R | JC_P_W | JC_P_STORE | JC_P_PROT)
#define ALL(v) {v, v, v, v, v}
#define I32MIN (-2147483647 - 1)
#define I32MAX 2147483647

static const jc_param_desc_t ap_tab[] = {
    {0, RW, -JC_POS_RANGE_TICKS, JC_POS_RANGE_TICKS, ALL(0)}, /* target position */
    {1, RW | JC_P_LIVE, -JC_POS_RANGE_TICKS, JC_POS_RANGE_TICKS, ALL(0)}, /* actual position; SAP sets the count */
    {2, RW, -JC_VEL_RANGE_RPM, JC_VEL_RANGE_RPM, ALL(0)}, /* target velocity */
    {3, RO, 0, 0, ALL(0)},                    /* actual velocity */
    {4, RWS, 0, JC_VEL_RANGE_RPM, ALL(4000)},
    {5, RWS, 0, 32767, ALL(32767)},           /* PWM limit (fw 1.4x number; ours for fw2) */
    {6, RWS, 0, 20000, {5768, 5768, 3899, 2746, 1750}},
    {7, RWS, 0, 200000, ALL(500)},
    {8, RWS, 0, 200000, ALL(0)},
    {9, RWS, 0, 200000, ALL(5)},
    {10, RWS, 0, 65535, ALL(5)},
    {11, RWS, 1, 1000000, ALL(2000)},       /* 0 would make the position ramp jump */
    {12, RWS, 0, 200000, ALL(0)},
    {13, RO, 0, 0, ALL(0)},
    {14, RWS, 0, 200000, ALL(2000)},
    {15, RW, 0, 1, ALL(0)},
    {25, RWS, 1, 1000000, {16600, 16600, 16600, 13200, 8100}},
    {26, RWS, 0, I32MAX, {156250, 156250, 156250, 25540, 3285}},
    {27, RO, 0, 0, ALL(0)},
    {28, RO, 0, 0, ALL(0)},
    {29, RW, 0, 1, ALL(0)},
    /* 60..62 (ours): optional soft position limits, off by default as on the
     * real board (the youBot driver protects the range); the window is the
     * driver's tick range after calibration (reference section 4, D5). */
    {60, RWS, 0, 1, ALL(0)},
    {61, RWS, -JC_POS_RANGE_TICKS, JC_POS_RANGE_TICKS, {-580000, -260000, -320000, -155000, -255000}},
    {62, RWS, -JC_POS_RANGE_TICKS, JC_POS_RANGE_TICKS, {-1000, -1000, -1000, -1000, -5000}},
    {90, RWS, 0, 65535, ALL(100)},
    /* 91, 92 (ours): safe state (0 off, 1 brake, 2 hold; factory hold, not
     * the real board's bridge-off) and the back-EMF constant in uV/rpm
     * (Kt * 2 pi / 60: 33.5 / 51 / 49 mNm/A, reference section 4). */
    {91, RWS, 0, 2, ALL(2)},
    {92, RWS, 0, 100000, {3508, 3508, 3508, 5341, 5131}},
    {130, RWS, 0, 65535, {200, 200, 200, 200, 50}},
    {131, RWS, 0, 65535, ALL(0)},
    {132, RWS, 0, 65535, ALL(0)},
    {133, RWS, 0, 10, ALL(1)},
    {134, RWS, 0, 10, ALL(1)},
    {135, RWS, 0, 65535, ALL(500)},
    {140, RWS, 0, 65535, ALL(200)},
    {141, RWS, 0, 65535, ALL(200)},
    {142, RWS, 0, 65535, ALL(0)},
    {143, RWS, 0, 65535, ALL(500)},
    {146, RWS, 0, 1, ALL(1)},
    {150, RO, 0, 0, ALL(0)},
    {151, RO, 0, 0, ALL(0)},
    {152, RO, 0, 0, ALL(0)},
    {154, RW, -32767, 32767, ALL(0)},         /* target PWM (PWM mode) */
    {155, RW, -20000, 20000, ALL(0)},         /* target current (current mode) */
    {156, RO, 0, 0, ALL(0)},
    {157, RO, 0, 0, ALL(0)},
    {158, RW, I32MIN, I32MAX, ALL(0)},        /* any write clears the timeout flag */
    {159, RWS, 0, 7, ALL(7)},
    {172, RWS, 0, 65535, {1200, 1500, 1500, 3000, 4000}},
    {173, RWS, 0, 65535, {1000, 1500, 1500, 3000, 4000}},
    {174, RWS, 0, 65535, ALL(0)},
    {175, RWS, 0, 65535, ALL(1000)},
    {177, PROT, 0, 20000, ALL(3000)},         /* commutation current mA */
    {200, RO, 0, 0, ALL(0)},
    {201, RO, 0, 0, ALL(0)},
    {226, RO, 0, 0, ALL(0)},
    {227, RO, 0, 0, ALL(0)},
    {228, RO, 0, 0, ALL(0)},
    {229, RO, 0, 0, ALL(0)},
    {230, RWS, 0, 65535, {200, 200, 200, 200, 50}},
    {231, RWS, 0, 65535, ALL(0)},
    {232, RWS, 0, 65535, ALL(0)},
    {233, RWS, 0, 65535, ALL(1000)},
    {234, RWS, 0, 65535, {2500, 2000, 2000, 1000, 800}},
    {235, RWS, 0, 65535, {2000, 6000, 4000, 2000, 600}},
    {236, RWS, 0, 65535, ALL(0)},
    {237, RWS, 0, 65535, ALL(1000)},
    {238, PROT, 0, 65535, ALL(0)},
    {239, PROT, 0, 65535, ALL(0)},
    {240, PROT, 0, 65535, ALL(978)},          /* coil resistance mOhm */
    {241, PROT, -200000, 200000, ALL(-200)},
    {244, PROT, 0, 65535, ALL(1000)},         /* sine-init delay ms */
    {245, PROT, 0, 1, ALL(1)},
    {248, JC_P_R | JC_P_W, I32MIN, I32MAX, ALL(0)}, /* password */
    {249, PROT, 0, 7, ALL(1)},
    {250, PROT, 16, 65535, ALL(4000)},
    {251, PROT, 0, 1, ALL(1)},
    {253, PROT, 2, 64, {16, 16, 16, 16, 8}},
    {254, PROT, 0, 1, ALL(1)},
};

static const jc_param_desc_t gp_tab[] = {
    {69, RWS, 1, 8, ALL(8)},                  /* CAN bit rate (8 = 1 Mbit/s) */
    {70, RWS, 0, 0x7FF, {0x41, 0x42, 0x43, 0x44, 0x45}},
    {71, RWS, 1, 0x7FF, {1, 2, 3, 4, 5}},
    {73, RW, I32MIN, I32MAX, ALL(0)},         /* 1234 lock, 4321 unlock */
    {132, RO, 0, 0, ALL(0)},
    {200, RO, 0, 0, ALL(0)},
    {201, RW | JC_P_LIVE, 0, 0, ALL(0)},      /* counters 201..214: SGP 0 clears */
    {202, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {203, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {204, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {205, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {206, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {207, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {208, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {209, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {210, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {211, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {212, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {213, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {214, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {215, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {216, RW | JC_P_LIVE, 0, 0, ALL(0)},
    {220, RWS, 0, 65535, ALL(100)},
    {221, RWS, 0, 65535, ALL(0)},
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
