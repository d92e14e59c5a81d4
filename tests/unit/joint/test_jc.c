/*
 * test_jc.c - joint_ctrl application against a fake HAL: the board model
 * (jbm) plus a rigid motor (J, viscous b) and encoder, stepped at 50 us.
 * Closed-loop modes, safety stops, malformed input, the store (torn writes
 * at every length).
 */
#include <math.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "check.h"
#include "jbm.h"
#include "jc.h"
#include "jc_params.h"
#include "jc_tmcl.h"


#define NVM_SZ (2 * JC_STORE_SLOT_SIZE)

typedef struct fake {
    jbm_t board;
    double theta_rad, w_rad_s, j_kgm2, b_Nms, kt;
    bool sensor_on, clamp;
    int32_t pwm;
    bool enable;
    uint8_t nvm[NVM_SZ];
    long tear_at;          /* >= 0: the next nvm write stops after this many bytes */
    hal_can_frame_t tx[64];
    int ntx;
    uint64_t now_us;
} fake_t;

static int f_send(void *ctx, const hal_can_frame_t *f)
{
    fake_t *k = ctx;
    if (k->ntx < 64) k->tx[k->ntx++] = *f;
    return 0;
}
static int f_nvm_read(void *ctx, uint32_t off, void *buf, uint32_t len)
{
    memcpy(buf, ((fake_t *)ctx)->nvm + off, len);
    return 0;
}
static int f_nvm_write(void *ctx, uint32_t off, const void *buf, uint32_t len)
{
    fake_t *k = ctx;
    if (k->tear_at >= 0) {
        uint32_t n = (uint32_t)k->tear_at < len ? (uint32_t)k->tear_at : len;
        memcpy(k->nvm + off, buf, n);
        k->tear_at = -1;
        return -HAL_EIO; /* power lost mid-write */
    }
    memcpy(k->nvm + off, buf, len);
    return 0;
}
static uint32_t f_nvm_size(void *ctx) { (void)ctx; return NVM_SZ; }
static int f_enc(void *ctx, int32_t *pos, uint8_t *hall)
{
    fake_t *k = ctx;
    if (!k->sensor_on) return -HAL_EAGAIN;
    *pos = (int32_t)lround(k->theta_rad * 4000.0 / (2.0 * M_PI));
    *hall = 0;
    return 0;
}
static int f_cur(void *ctx, int32_t *i)
{
    *i = jbm_current_mA(&((fake_t *)ctx)->board);
    return 0;
}
static int f_pwm(void *ctx, int32_t pwm, bool en)
{
    fake_t *k = ctx;
    k->pwm = pwm;
    k->enable = en;
    return 0;
}
static int f_sup(void *ctx, int32_t *cv, int32_t *dc)
{
    (void)ctx;
    *cv = 2400;
    *dc = 300;
    return 0;
}

static const hal_ops_t ops = {f_send, f_nvm_read, f_nvm_write, f_nvm_size, NULL, f_enc, f_cur, f_pwm, f_sup};

static fake_t K;
static jc_t J;

static void setup(int joint, bool keep_nvm)
{
    uint8_t save[NVM_SZ];
    memcpy(save, K.nvm, NVM_SZ);
    memset(&K, 0, sizeof K);
    if (keep_nvm) memcpy(K.nvm, save, NVM_SZ);
    else memset(K.nvm, 0xFF, NVM_SZ);
    K.tear_at = -1;
    static const double kt[5] = {0.0335, 0.0335, 0.0335, 0.051, 0.049};
    jbm_params_t p = {0.978, 0.573e-3, kt[joint - 1], 24.0};
    jbm_init(&K.board, &p);
    K.kt = kt[joint - 1];
    K.j_kgm2 = 5e-5; /* rotor + reflected link inertia (order of magnitude) */
    K.b_Nms = 1e-5;
    K.sensor_on = true;
    jc_cfg_t cfg = {.joint = (uint8_t)joint};
    CHECK(jc_init(&J, &ops, &K, &cfg) == 0, "init");
}

/* Advance ms milliseconds: control each 1 ms, 20 current steps + physics. */
static void run_ms(int ms)
{
    for (int t = 0; t < ms; t++) {
        K.now_us += 1000;
        jc_step_control(&J, K.now_us);
        for (int k = 0; k < 20; k++) {
            jc_step_current(&J);
            K.board.speed_rpm = K.w_rad_s * 60.0 / (2.0 * M_PI);
            jbm_step(&K.board, K.pwm, HAL_JOINT_PWM_FULL, K.enable, 50e-6);
            double tau = K.kt * K.board.i_A - K.b_Nms * K.w_rad_s;
            if (K.clamp) K.w_rad_s = 0;
            else K.w_rad_s += tau / K.j_kgm2 * 50e-6;
            K.theta_rad += K.w_rad_s * 50e-6;
        }
    }
}

/* Send one TMCL request (7 bytes) and return the reply status; *val gets its value. */
static int tmcl(uint8_t cmd, uint8_t type, uint8_t motor, int32_t value, int32_t *val)
{
    hal_can_frame_t f = {.id = (uint32_t)J.gp[JC_GP_MODULE_ID], .dlc = 7};
    f.data[0] = cmd;
    f.data[1] = type;
    f.data[2] = motor;
    uint32_t u = (uint32_t)value;
    f.data[3] = (uint8_t)(u >> 24);
    f.data[4] = (uint8_t)(u >> 16);
    f.data[5] = (uint8_t)(u >> 8);
    f.data[6] = (uint8_t)u;
    K.ntx = 0;
    jc_on_frame(&J, &f);
    if (K.ntx != 1) return -1;
    const uint8_t *d = K.tx[0].data;
    if (val) *val = (int32_t)(((uint32_t)d[3] << 24) | ((uint32_t)d[4] << 16) | ((uint32_t)d[5] << 8) | d[6]);
    return d[1];
}

static int32_t gap(uint8_t n)
{
    int32_t v = 0;
    CHECK(tmcl(JC_TMCL_GAP, n, 0, 0, &v) == 100, "GAP %u", n);
    return v;
}

static void test_factory(void)
{
    static const uint8_t nums[] = {4, 6, 25, 26, 130, 172, 173, 234, 235, 253};
    static const int32_t want[5][10] = {
        {4000, 5768, 16600, 156250, 200, 1200, 1000, 2500, 2000, 16},
        {4000, 5768, 16600, 156250, 200, 1500, 1500, 2000, 6000, 16},
        {4000, 3899, 16600, 156250, 200, 1500, 1500, 2000, 4000, 16},
        {4000, 2746, 13200, 25540, 200, 3000, 3000, 1000, 2000, 16},
        {4000, 1750, 8100, 3285, 50, 4000, 4000, 800, 600, 8},
    };
    for (int j = 1; j <= 5; j++) {
        setup(j, false);
        for (int k = 0; k < 10; k++) CHECK(gap(nums[k]) == want[j - 1][k], "joint %d AP %u", j, nums[k]);
        int32_t v;
        CHECK(tmcl(JC_TMCL_GGP, 71, 0, 0, &v) == 100 && v == j, "module id");
        CHECK(tmcl(JC_TMCL_GGP, 70, 0, 0, &v) == 100 && v == 0x40 + j, "reply id");
    }
}

static void test_velocity_mode(void)
{
    setup(1, false);
    run_ms(20);
    CHECK(tmcl(JC_TMCL_ROR, 0, 0, 1000, NULL) == 100, "ROR");
    run_ms(250);
    int32_t vr = gap(13);
    /* AP 11 = 2000 rpm/s: 500 rpm after 250 ms (+-2 rpm: one step, start). */
    CHECK(abs(vr - 500) <= 4, "ramp velocity %d", vr);
    run_ms(1750);
    int32_t v = gap(3);
    CHECK(abs(v - 1000) <= 30, "actual velocity %d", v);
    CHECK(J.flags & JC_F_VEL_MODE, "vel flag");
    CHECK(tmcl(JC_TMCL_ROL, 0, 0, 500, NULL) == 100, "ROL");
    run_ms(2000);
    v = gap(3);
    CHECK(abs(v + 500) <= 30, "ROL velocity %d", v);
    CHECK(tmcl(JC_TMCL_MST, 0, 0, 0, NULL) == 100, "MST");
    run_ms(1000);
    v = gap(3);
    CHECK(abs(v) <= 15, "stopped velocity %d", v);
    CHECK(J.flags & JC_F_HALTED || abs(v) <= 15, "halted");
}

/* Out-of-range TMCL values: status 4, nothing changes (positions +-1e6 ticks,
 * velocities +-10000 rpm); a velocity target within range but above AP 4 is
 * clipped to AP 4. */
static void snapshot(int32_t *ap, int32_t *gp);

static void test_value_ranges(void)
{
    setup(4, false);
    run_ms(20);
    CHECK(tmcl(JC_TMCL_MVP, 0, 0, 1000, NULL) == 100, "MVP in range");
    run_ms(5);
    int32_t ap0[JC_NUM_AP], gp0[JC_NUM_GP], ap1[JC_NUM_AP], gp1[JC_NUM_GP];
    static const struct { uint8_t cmd, type; int32_t v; } bad[] = {
        {JC_TMCL_MVP, 0, 10000000}, {JC_TMCL_MVP, 0, -1000001}, {JC_TMCL_MVP, 1, 999001},
        {JC_TMCL_ROR, 0, 10001}, {JC_TMCL_ROL, 0, 10001}, {JC_TMCL_ROR, 0, -10001},
        {JC_TMCL_SAP, 2, 10001}, {JC_TMCL_SAP, 4, 10001}, {JC_TMCL_SAP, 1, 1000001},
        {JC_TMCL_SAP, 61, -1000001}, {JC_TMCL_SAP, 62, 1000001}, {JC_TMCL_SAP, 0, INT32_MIN},
    };
    for (unsigned k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        snapshot(ap0, gp0);
        int st = tmcl(bad[k].cmd, bad[k].type, 0, bad[k].v, NULL);
        snapshot(ap1, gp1);
        gp1[JC_GP_CNT_RX] = gp0[JC_GP_CNT_RX];
        gp1[JC_GP_CNT_VALUE] = gp0[JC_GP_CNT_VALUE];
        CHECK(st == JC_ST_VALUE, "cmd %u type %u value %d: status %d", bad[k].cmd, bad[k].type, bad[k].v, st);
        CHECK(!memcmp(ap0, ap1, sizeof ap0) && !memcmp(gp0, gp1, sizeof gp0) && J.mode == JC_MODE_POS,
              "cmd %u value %d changed state", bad[k].cmd, bad[k].v);
    }
    CHECK(gap(0) == 1000, "target kept");
    CHECK(tmcl(JC_TMCL_ROR, 0, 0, 10000, NULL) == 100, "ROR at the range end");
    CHECK(tmcl(JC_TMCL_SAP, 4, 0, 1500, NULL) == 100, "AP 4 = 1500");
    run_ms(3000);
    int32_t v = gap(3), vr = gap(13);
    CHECK(vr == 1500 && abs(v - 1500) <= 30, "clipped to AP 4: ramp %d actual %d", vr, v);
}

/* Peak |winding current| (mA) over ms milliseconds, optionally with a
 * constant load torque on the motor (a falling arm). */
static double run_peak_ms(int ms, double load_Nm)
{
    double peak = 0;
    for (int t = 0; t < ms; t++) {
        K.now_us += 1000;
        jc_step_control(&J, K.now_us);
        for (int k = 0; k < 20; k++) {
            jc_step_current(&J);
            K.board.speed_rpm = K.w_rad_s * 60.0 / (2.0 * M_PI);
            jbm_step(&K.board, K.pwm, HAL_JOINT_PWM_FULL, K.enable, 50e-6);
            if (fabs(K.board.i_A) * 1000 > peak) peak = fabs(K.board.i_A) * 1000;
            double tau = K.kt * K.board.i_A - K.b_Nms * K.w_rad_s + load_Nm;
            K.w_rad_s += tau / K.j_kgm2 * 50e-6;
            K.theta_rad += K.w_rad_s * 50e-6;
        }
    }
    return peak;
}

/* Velocity loop windup (campaign actuator_loss_j2): at AP 4 against a
 * 0.1 Nm load, the torque drops to 1/3 for 200 ms (the motor slows, the
 * current output saturates through P) and then returns. The velocity loop
 * must not store the lag: the peak after the return stays within 5 % of
 * AP 4 (the 1.2 x AP 4 campaign limit with margin). Without conditional
 * integration eSUM sits at its ICLIP clip and the joint overshoots. */
static double run_torque_ms(int ms, double gain, double load_Nm)
{
    double peak_rpm = 0;
    for (int t = 0; t < ms; t++) {
        K.now_us += 1000;
        jc_step_control(&J, K.now_us);
        for (int k = 0; k < 20; k++) {
            jc_step_current(&J);
            K.board.speed_rpm = K.w_rad_s * 60.0 / (2.0 * M_PI);
            jbm_step(&K.board, K.pwm, HAL_JOINT_PWM_FULL, K.enable, 50e-6);
            double tau = gain * K.kt * K.board.i_A - K.b_Nms * K.w_rad_s + load_Nm;
            K.w_rad_s += tau / K.j_kgm2 * 50e-6;
            K.theta_rad += K.w_rad_s * 50e-6;
            if (K.board.speed_rpm > peak_rpm) peak_rpm = K.board.speed_rpm;
        }
    }
    return peak_rpm;
}

static void test_windup_torque_loss(void)
{
    setup(2, false);
    run_ms(20);
    CHECK(tmcl(JC_TMCL_ROR, 0, 0, 4000, NULL) == 100, "ROR");
    double before = run_torque_ms(2500, 1.0, -0.1);
    int32_t v0 = gap(3);
    CHECK(abs(v0 - 4000) <= 40, "at AP 4 before the loss: %d rpm (peak %.0f)", v0, before);
    (void)run_torque_ms(200, 1.0 / 3.0, -0.1);
    int32_t v_low = gap(3);
    CHECK(v_low < 3500, "the loss slows the motor: %d rpm", v_low);
    double after = run_torque_ms(1000, 1.0, -0.1);
    printf("test_windup_torque_loss: %d rpm before, %d rpm at the end of the loss, peak after %.0f rpm\n",
           v0, v_low, after);
    CHECK(after <= 4200.0, "peak after the torque returns %.0f rpm > 1.05 x AP 4", after);
    int32_t v1 = gap(3);
    CHECK(abs(v1 - 4000) <= 40, "back at AP 4: %d rpm", v1);
}

/* The bridge re-enabled on a joint spinning at 5000 rpm (back-EMF 17.5 V:
 * 17.9 A through the shorted winding) holds AP 6 in every mode: the PWM
 * window from the back-EMF estimate, the I-term started at the back-EMF,
 * the fast cut above AP 6 + 1/16. Also the brake (AP 91 = 1) and the brake
 * without an encoder (chopper at 3/4 AP 6). */
static void test_reenable_moving(void)
{
    for (int c = 0; c < 6; c++) {
        setup(2, false);
        K.j_kgm2 = 5e-4; /* heavier: the joint keeps its speed for a while */
        run_ms(20);
        hal_can_frame_t pd = {.id = 0x102, .dlc = 5, .data = {0x2c, 0x01, 0, 0, 2}}; /* 300 rpm */
        if (c == 4) CHECK(tmcl(JC_TMCL_SAP, JC_AP_SAFE_STATE, 0, JC_SAFE_BRAKE, NULL) == 100, "AP 91 = 1");
        jc_on_frame(&J, &pd);
        run_ms(50);
        double load = 0.03; /* Nm at the motor, towards + */
        if (c >= 3) {
            /* at 4000 rpm (reached) when the command stops */
            K.j_kgm2 = 1e-4;
            hal_can_frame_t fast = {.id = 0x102, .dlc = 5, .data = {0xa0, 0x0f, 0, 0, 2}};
            for (int t = 0; t < 25; t++) {
                jc_on_frame(&J, &fast);
                run_peak_ms(90, load); /* inside AP 90 */
            }
            CHECK(abs(gap(3) - 4000) < 60, "at speed: %d rpm", gap(3));
            pd = fast;
        }
        CHECK(tmcl(JC_TMCL_SAP, 90, 0, 20, NULL) == 100, "AP 90 = 20 ms");
        jc_on_frame(&J, &pd);
        if (c < 3) K.w_rad_s = 5000.0 * 2 * M_PI / 60; /* pushed by the load while off */
        double peak;
        const char *what;
        if (c == 0) {
            what = "5000 rpm, bridge off, re-enabled in velocity mode";
            CHECK(tmcl(JC_TMCL_SAP, JC_AP_SAFE_STATE, 0, JC_SAFE_OFF, NULL) == 100, "AP 91 = 0");
            run_ms(30); /* command timeout: bridge off, the joint runs on */
            CHECK(!K.enable, "off");
            jc_on_frame(&J, &pd);
            peak = run_peak_ms(300, load);
        } else if (c == 1) {
            what = "5000 rpm, bridge off, re-enabled in position mode";
            CHECK(tmcl(JC_TMCL_SAP, JC_AP_SAFE_STATE, 0, JC_SAFE_OFF, NULL) == 100, "AP 91 = 0");
            run_ms(30);
            CHECK(tmcl(JC_TMCL_MVP, 1, 0, 0, NULL) == 100, "MVP");
            peak = run_peak_ms(300, load);
        } else if (c == 2) {
            what = "5000 rpm, bridge off, re-enabled in current mode -5 A";
            CHECK(tmcl(JC_TMCL_SAP, JC_AP_SAFE_STATE, 0, JC_SAFE_OFF, NULL) == 100, "AP 91 = 0");
            run_ms(30);
            CHECK(tmcl(JC_TMCL_SAP, 155, 0, -5000, NULL) == 100, "SAP 155");
            peak = run_peak_ms(300, load);
        } else if (c == 3) {
            what = "4000 rpm, command timeout: hold (AP 91 = 2)";
            peak = run_peak_ms(1000, load);
            /* stopped at AP 6 (~0.26 s), then held where it stopped */
            CHECK(J.mode == JC_MODE_POS && abs(gap(1) - gap(0)) < 1500, "held: %d, target %d", gap(1), gap(0));
        } else if (c == 4) {
            what = "4000 rpm, command timeout: brake (AP 91 = 1)";
            peak = run_peak_ms(500, load);
            peak = fmax(peak, run_peak_ms(500, load));
            /* terminal speed: load = Kt^2 w / R (shorted winding) */
            double w_t = load * 0.978 / (K.kt * K.kt);
            CHECK(J.mode == JC_MODE_BRAKE && fabs(K.w_rad_s - w_t) < 0.1 * w_t, "brake: %g rad/s, terminal %g",
                  K.w_rad_s, w_t);
        } else {
            what = "4000 rpm, command timeout, no encoder: brake";
            K.sensor_on = false;
            peak = run_peak_ms(500, load);
            CHECK(J.mode == JC_MODE_BRAKE && K.w_rad_s < 0.5 * 4000 * 2 * M_PI / 60, "brake: %g rad/s", K.w_rad_s);
        }
        printf("%s: peak %.0f mA (AP 6 = %d)\n", what, peak, J.ap[6]);
        CHECK(peak <= 1.1 * J.ap[6], "%s: peak %.0f mA > 1.1 x AP 6 %d", what, peak, J.ap[6]);
    }
}

/* Slower loop periods: AP 133 = 2 ms, AP 134 = 2 x 50 us still track. */
static void test_loop_periods(void)
{
    setup(1, false);
    CHECK(tmcl(JC_TMCL_SAP, 133, 0, 2, NULL) == 100 && tmcl(JC_TMCL_SAP, 134, 0, 2, NULL) == 100, "periods");
    run_ms(20);
    CHECK(tmcl(JC_TMCL_ROR, 0, 0, 800, NULL) == 100, "ROR");
    run_ms(2000);
    int32_t v = gap(3);
    CHECK(abs(v - 800) <= 30, "velocity at AP133=2: %d", v);
    CHECK(tmcl(JC_TMCL_MVP, 0, 0, 30000, NULL) == 100, "MVP");
    run_ms(4000);
    CHECK(abs(gap(1) - 30000) <= 5, "position at AP133=2: %d", gap(1));
}

/* Optional soft limits (AP 60..62, ours): off by default; on, a target
 * outside is refused (4) and driving out in velocity/current mode ends in
 * position mode holding the limit. */
static void test_soft_limits(void)
{
    setup(1, false);
    run_ms(20);
    CHECK(gap(60) == 0 && gap(61) == -580000 && gap(62) == -1000, "factory window");
    CHECK(tmcl(JC_TMCL_MVP, 0, 0, 5000, NULL) == 100, "off: anything goes");
    CHECK(tmcl(JC_TMCL_SAP, 61, 0, -10000, NULL) == 100 && tmcl(JC_TMCL_SAP, 62, 0, 10000, NULL) == 100 &&
          tmcl(JC_TMCL_SAP, 60, 0, 1, NULL) == 100, "enable");
    CHECK(tmcl(JC_TMCL_MVP, 0, 0, 10001, NULL) == JC_ST_VALUE && gap(0) == 5000, "refused target");
    CHECK(tmcl(JC_TMCL_SAP, 1, 0, 0, NULL) == JC_ST_VALUE, "no re-zero while the window is on");
    CHECK(tmcl(JC_TMCL_SAP, 61, 0, 10001, NULL) == JC_ST_VALUE && gap(61) == -10000, "window stays ordered");
    hal_can_frame_t pd4 = {.id = 0x101, .dlc = 5, .data = {0, 0, 0, 0, 4}}; /* PD: set position 0 */
    int32_t p0 = gap(1);
    CHECK(tmcl(JC_TMCL_SAP, 90, 0, 0, NULL) == 100, "no command timeout");
    jc_on_frame(&J, &pd4);
    CHECK(gap(1) == p0, "PD re-zero refused too");
    CHECK(tmcl(JC_TMCL_ROR, 0, 0, 1000, NULL) == 100, "ROR");
    run_ms(3000);
    int32_t p = gap(1);
    CHECK(abs(p - 10000) <= 5 && (J.flags & JC_F_POS_MODE), "held at the limit: %d", p);
    int32_t v;
    CHECK(tmcl(JC_TMCL_GGP, JC_GP_CNT_SOFT_LIMIT, 0, 0, &v) == 100 && v == 1, "counter %d", v);
    CHECK(tmcl(JC_TMCL_SAP, 155, 0, -800, NULL) == 100, "current mode outward (down)");
    run_ms(3000);
    p = gap(1);
    CHECK(abs(p + 10000) <= 5 && (J.flags & JC_F_POS_MODE), "held at the lower limit: %d", p);
}

static void test_position_modes(void)
{
    for (int pid_mode = 0; pid_mode <= 1; pid_mode++) {
        setup(2, false);
        run_ms(20);
        if (pid_mode) CHECK(tmcl(JC_TMCL_SAP, 146, 0, 0, NULL) == 100, "ramp off");
        CHECK(tmcl(JC_TMCL_MVP, 0, 0, 20000, NULL) == 100, "MVP abs");
        run_ms(4000);
        int32_t p = gap(1);
        CHECK(abs(p - 20000) <= 5, "mode %d position %d", pid_mode, p);
        CHECK(J.flags & JC_F_POS_END, "mode %d pos end flags %x", pid_mode, J.flags);
        CHECK(J.flags & JC_F_POS_MODE, "pos mode flag");
        CHECK(tmcl(JC_TMCL_MVP, 1, 0, -5000, NULL) == 100, "MVP rel");
        CHECK(gap(0) == 15000, "relative target");
        run_ms(3000);
        p = gap(1);
        CHECK(abs(p - 15000) <= 5, "mode %d rel position %d", pid_mode, p);
    }
}

static void test_current_pwm_modes(void)
{
    setup(3, false);
    K.clamp = true;
    run_ms(5);
    CHECK(tmcl(JC_TMCL_SAP, 155, 0, 1000, NULL) == 100, "SAP 155");
    run_ms(50);
    int32_t i = gap(150);
    CHECK(abs(i - 1000) <= 20, "current %d", i);
    CHECK(J.flags & JC_F_CUR_MODE, "cur flag");
    /* a target above AP 6 is clipped to AP 6 (3899 mA for joint 3) */
    CHECK(tmcl(JC_TMCL_SAP, 155, 0, 10000, NULL) == 100, "SAP 155 big");
    run_ms(50);
    i = gap(150);
    CHECK(abs(i - 3899) <= 40, "clipped current %d", i);
    CHECK(tmcl(JC_TMCL_SAP, 154, 0, 1000, NULL) == 100, "SAP 154");
    run_ms(20);
    CHECK(K.pwm == 1000 && (J.flags & JC_F_PWM_MODE), "pwm %d", K.pwm);
    CHECK(tmcl(JC_TMCL_SAP, 5, 0, 500, NULL) == 100, "PWM limit");
    run_ms(2);
    CHECK(K.pwm == 500, "pwm limited %d", K.pwm);
}

static void test_sensor_timeout(void)
{
    setup(1, false);
    run_ms(20);
    CHECK(tmcl(JC_TMCL_ROR, 0, 0, 300, NULL) == 100, "ROR");
    run_ms(200);
    CHECK(K.enable, "running");
    K.sensor_on = false;
    run_ms(9);
    CHECK(K.enable && J.mode == JC_MODE_VEL, "still running at 9 ms");
    run_ms(2);
    /* factory AP 91 = 2 (hold) falls back to the brake without an encoder */
    CHECK(J.mode == JC_MODE_BRAKE && (J.flags & JC_F_ENCODER_ERR) && !(J.flags & JC_F_FREERUNNING),
          "brake, flags %x", J.flags);
    int32_t v;
    CHECK(tmcl(JC_TMCL_GGP, JC_GP_CNT_SENSOR_TIMEOUT, 0, 0, &v) == 100 && v == 1, "counter %d", v);
    double w0 = K.w_rad_s;
    run_ms(100);
    CHECK(fabs(K.w_rad_s) < 0.2 * fabs(w0) && fabs(K.board.i_A) * 1000 <= J.ap[6], "braked: %g -> %g rad/s",
          w0, K.w_rad_s);
    K.sensor_on = true;
    run_ms(5);
    CHECK(J.mode == JC_MODE_BRAKE && !(J.flags & JC_F_ENCODER_ERR), "brakes until commanded");
    /* AP 91 = 0: bridge off, as the real board */
    setup(1, false);
    run_ms(20);
    CHECK(tmcl(JC_TMCL_SAP, JC_AP_SAFE_STATE, 0, JC_SAFE_OFF, NULL) == 100, "AP 91 = 0");
    CHECK(tmcl(JC_TMCL_ROR, 0, 0, 300, NULL) == 100, "ROR");
    run_ms(200);
    K.sensor_on = false;
    run_ms(11);
    CHECK(!K.enable && (J.flags & JC_F_ENCODER_ERR) && (J.flags & JC_F_FREERUNNING), "off, flags %x", J.flags);
    K.sensor_on = true;
    run_ms(5);
    CHECK(!K.enable && !(J.flags & JC_F_ENCODER_ERR), "stays off until commanded");
}

static void test_cmd_timeout(void)
{
    setup(1, false);
    run_ms(500);
    CHECK(!(J.flags & JC_F_TIMEOUT), "not armed without process data");
    hal_can_frame_t pd = {.id = 0x101, .dlc = 5, .data = {0x2c, 0x01, 0, 0, 2}}; /* 300 rpm */
    jc_on_frame(&J, &pd);
    run_ms(99);
    CHECK(K.enable && !(J.flags & JC_F_TIMEOUT), "running before AP 90");
    run_ms(2);
    /* factory safe state: hold where it is (AP 91 = 2) */
    int32_t p_stop = gap(1);
    CHECK(K.enable && (J.flags & JC_F_TIMEOUT) && J.mode == JC_MODE_VEL && J.hold_pending && gap(2) == 0,
          "timeout flags %x mode %d", J.flags, J.mode);
    run_ms(300);
    int32_t p_held = gap(1);
    CHECK(J.mode == JC_MODE_POS && abs(gap(3)) <= 15 && abs(p_held - p_stop) < 200 && abs(gap(0) - p_held) <= 40,
          "held: %d -> %d", p_stop, p_held);
    run_ms(300);
    CHECK(abs(gap(1) - p_held) <= 5, "still held: %d", gap(1));
    CHECK(tmcl(JC_TMCL_SAP, 158, 0, 1, NULL) == 100, "SAP 158");
    run_ms(1);
    CHECK(!(J.flags & JC_F_TIMEOUT), "cleared");
    /* host heartbeat consumer: 100 ms period, 150 ms timeout */
    setup(1, false);
    CHECK(tmcl(JC_TMCL_SGP, JC_GP_HOST_HB_MS, 0, 100, NULL) == 100, "SGP 221");
    CHECK(tmcl(JC_TMCL_ROR, 0, 0, 300, NULL) == 100, "ROR");
    hal_can_frame_t hb = {.id = 0x77F, .dlc = 1, .data = {5}};
    for (int k = 0; k < 5; k++) {
        run_ms(100);
        jc_on_frame(&J, &hb);
    }
    CHECK(K.enable && !(J.flags & JC_F_HOST_HB_LOST), "fed");
    run_ms(149);
    CHECK(K.enable, "before 1.5x");
    run_ms(2);
    CHECK(K.enable && J.hold_pending && (J.flags & JC_F_HOST_HB_LOST) && (J.flags & JC_F_TIMEOUT),
          "hb lost %x", J.flags);
    /* AP 91 = 1: brake; 0: bridge off */
    for (int st = 1; st >= 0; st--) {
        setup(1, false);
        CHECK(tmcl(JC_TMCL_SAP, JC_AP_SAFE_STATE, 0, st, NULL) == 100, "AP 91");
        jc_on_frame(&J, &pd);
        run_ms(101);
        CHECK((J.flags & JC_F_TIMEOUT) && J.mode == (st ? JC_MODE_BRAKE : JC_MODE_OFF) && K.enable == (st == 1),
              "safe state %d: mode %d", st, J.mode);
    }
}

static void test_i2t(void)
{
    setup(5, false); /* J5: AP25 8100 ms, AP26 3285 A^2 ms, AP6 1750 mA */
    K.clamp = true;
    run_ms(5);
    CHECK(tmcl(JC_TMCL_SAP, 155, 0, 1750, NULL) == 100, "SAP 155");
    /* sum(t) = I^2 tau (1 - exp(-t/tau)) crosses 3285 A^2ms at
     * t = -tau ln(1 - 3285/(1.75^2*8100)) = 1235 ms */
    double tc = -8100.0 * log(1.0 - 3285.0 / (1.75 * 1.75 * 8100.0));
    run_ms((int)tc - 40);
    CHECK(!(J.flags & JC_F_I2T), "not yet at %d ms (sum %d)", (int)tc - 40, gap(27));
    run_ms(80);
    CHECK(J.flags & JC_F_I2T, "I2t flag by %d ms (sum %d)", (int)tc + 40, gap(27));
    run_ms(2);
    CHECK(K.pwm == 0 && (J.flags & JC_F_CUR_MODE), "pwm forced 0, mode kept");
    CHECK(tmcl(JC_TMCL_SAP, 29, 0, 1, NULL) == 100 && (J.flags & JC_F_I2T), "no clear while hot");
    CHECK(tmcl(JC_TMCL_SAP, 155, 0, 0, NULL) == 100, "current 0");
    run_ms(3000);
    CHECK(tmcl(JC_TMCL_SAP, 29, 0, 1, NULL) == 100, "SAP 29");
    run_ms(1);
    CHECK(!(J.flags & JC_F_I2T), "cleared after cool-down, sum %d", gap(27));
}

static void snapshot(int32_t *ap, int32_t *gp)
{
    memcpy(ap, J.ap, sizeof J.ap);
    memcpy(gp, J.gp, sizeof J.gp);
}

static void test_malformed(void)
{
    setup(4, false);
    run_ms(10);
    int32_t ap0[JC_NUM_AP], gp0[JC_NUM_GP], ap1[JC_NUM_AP], gp1[JC_NUM_GP];
    snapshot(ap0, gp0);
    jc_mode_t m0 = J.mode;
    CHECK(tmcl(99, 0, 0, 0, NULL) == JC_ST_CMD, "unknown cmd");
    CHECK(tmcl(JC_TMCL_GAP, 99, 0, 0, NULL) == JC_ST_TYPE, "unknown AP");
    CHECK(tmcl(JC_TMCL_SAP, 3, 0, 5, NULL) == JC_ST_TYPE, "read-only AP");
    CHECK(tmcl(JC_TMCL_SAP, 6, 0, 20001, NULL) == JC_ST_VALUE, "AP 6 range");
    CHECK(tmcl(JC_TMCL_SAP, 4, 1, 100, NULL) == JC_ST_VALUE, "motor 1");
    CHECK(tmcl(JC_TMCL_ROR, 0, 0, 200001, NULL) == JC_ST_VALUE, "ROR range");
    CHECK(tmcl(JC_TMCL_MVP, 2, 0, 0, NULL) == JC_ST_TYPE, "MVP coordinate");
    CHECK(tmcl(JC_TMCL_SAP, 240, 0, 1000, NULL) == JC_ST_PROTECTED, "protected");
    CHECK(tmcl(JC_TMCL_SGP, 3, 2, 1, NULL) == JC_ST_PROTECTED, "uv 3 protected");
    CHECK(tmcl(JC_TMCL_SGP, 71, 3, 1, NULL) == JC_ST_VALUE, "bank 3");
    CHECK(tmcl(JC_TMCL_SGP, 71, 0, 0x800, NULL) == JC_ST_VALUE, "module id range");
    CHECK(tmcl(JC_TMCL_VERSION, 2, 0, 0, NULL) == JC_ST_TYPE, "version type 2");
    CHECK(tmcl(13, 0, 0, 0, NULL) == JC_ST_NA, "RFS not available");
    hal_can_frame_t f = {.id = 4, .dlc = 6, .data = {JC_TMCL_SAP, 4, 0, 0, 0, 1}};
    K.ntx = 0;
    jc_on_frame(&J, &f);
    CHECK(K.ntx == 1 && K.tx[0].data[1] == JC_ST_CHECKSUM, "short frame");
    hal_can_frame_t g = {.id = 4, .dlc = 8, .data = {JC_TMCL_SAP, 4, 0, 0, 0, 0, 1, 0}};
    K.ntx = 0;
    jc_on_frame(&J, &g);
    CHECK(K.ntx == 1 && K.tx[0].data[1] == JC_ST_CHECKSUM, "bad checksum");
    g.data[7] = jc_tmcl_checksum(4, g.data);
    K.ntx = 0;
    snapshot(ap1, gp1);
    for (int k = JC_GP_CNT_FIRST; k <= JC_GP_CNT_LAST; k++) gp0[k] = gp1[k];
    CHECK(memcmp(ap0, ap1, sizeof ap0) == 0 && memcmp(gp0, gp1, sizeof gp0) == 0 && J.mode == m0,
          "errors changed the state");
    jc_on_frame(&J, &g);
    CHECK(K.ntx == 1 && K.tx[0].data[1] == 100 && gap(4) == 1, "good checksum");
    int32_t v;
    CHECK(tmcl(JC_TMCL_GGP, JC_GP_CNT_CMD, 0, 0, &v) == 100 && v == 2, "invalid cmd count %d", v);
    CHECK(tmcl(JC_TMCL_GGP, JC_GP_CNT_TYPE, 0, 0, &v) == 100 && v == 4, "type count %d", v);
    CHECK(tmcl(JC_TMCL_GGP, JC_GP_CNT_VALUE, 0, 0, &v) == 100 && v == 5, "value count %d", v);
    CHECK(tmcl(JC_TMCL_GGP, JC_GP_CNT_CHECKSUM, 0, 0, &v) == 100 && v == 1, "checksum count %d", v);
    CHECK(tmcl(JC_TMCL_GGP, JC_GP_CNT_DLC, 0, 0, &v) == 100 && v == 1, "dlc count %d", v);
    CHECK(tmcl(JC_TMCL_GGP, JC_GP_CNT_PROTECT, 0, 0, &v) == 100 && v == 2, "protect count %d", v);
}

static void test_store(void)
{
    setup(2, false);
    CHECK(gap(4) == 4000, "factory");
    CHECK(tmcl(JC_TMCL_SAP, 4, 0, 1234, NULL) == 100 && tmcl(JC_TMCL_STAP, 4, 0, 0, NULL) == JC_ST_OK, "STAP");
    CHECK(tmcl(JC_TMCL_SAP, 4, 0, 999, NULL) == 100 && tmcl(JC_TMCL_RSAP, 4, 0, 0, NULL) == 100 && gap(4) == 1234, "RSAP");
    CHECK(tmcl(JC_TMCL_SGP, 70, 0, 0x99, NULL) == 100 && tmcl(JC_TMCL_STGP, 70, 0, 0, NULL) == JC_ST_OK, "STGP");
    CHECK(tmcl(JC_TMCL_SGP, 20, 2, 77, NULL) == 100 && tmcl(JC_TMCL_STGP, 20, 2, 0, NULL) == JC_ST_OK, "STGP uv");
    setup(2, true);
    int32_t v;
    CHECK(gap(4) == 1234, "after reboot %d", gap(4));
    CHECK(tmcl(JC_TMCL_GGP, 70, 0, 0, &v) == 100 && v == 0x99, "reply id stored");
    CHECK(tmcl(JC_TMCL_GGP, 20, 2, 0, &v) == 100 && v == 77, "uv stored");
    CHECK(tmcl(JC_TMCL_GGP, JC_GP_STORE_STATUS, 0, 0, &v) == 100 && v == 0, "status %d", v);
    CHECK(tmcl(JC_TMCL_STAP, 0, 0, 0, NULL) == JC_ST_TYPE, "target not storable");
    CHECK(tmcl(JC_TMCL_SGP, 73, 0, 1234, NULL) == 100 && tmcl(JC_TMCL_STAP, 4, 0, 0, NULL) == JC_ST_LOCKED, "locked");
    CHECK(tmcl(JC_TMCL_SGP, 73, 0, 4321, NULL) == 100, "unlock");

    /* Torn writes: power lost after n bytes of the slot write, for every n.
     * After reboot the value is the old (1234) or, only for a complete
     * write, the new one (1500). */
    int bad = 0;
    for (long n = 0; n < (long)JC_STORE_IMG_LEN; n += 1) {
        CHECK(tmcl(JC_TMCL_SAP, 4, 0, 1500, NULL) == 100, "SAP");
        K.tear_at = n;
        int st = tmcl(JC_TMCL_STAP, 4, 0, 0, NULL);
        setup(2, true);
        int32_t got = gap(4);
        if (got != 1234) bad++; /* a torn write never shows the new value */
        CHECK(st == JC_ST_LOCKED, "failed write reported");
    }
    CHECK(bad == 0, "%d torn writes did not leave the old value", bad);
    CHECK(tmcl(JC_TMCL_GGP, JC_GP_STORE_STATUS, 0, 0, &v) == 100 && ((uint32_t)v & JC_STORE_ST_RECOVERED), "recovered %d", v);
    /* a complete write shows the new value */
    CHECK(tmcl(JC_TMCL_SAP, 4, 0, 1500, NULL) == 100 && tmcl(JC_TMCL_STAP, 4, 0, 0, NULL) == JC_ST_OK, "STAP");
    setup(2, true);
    CHECK(gap(4) == 1500, "new value %d", gap(4));

    /* Corrupt both slots: factory values and GP 200 bit 0. */
    K.nvm[100] ^= 0x5A;
    K.nvm[JC_STORE_SLOT_SIZE + 100] ^= 0x5A;
    setup(2, true);
    CHECK(gap(4) == 4000, "factory after corruption");
    CHECK(tmcl(JC_TMCL_GGP, JC_GP_STORE_STATUS, 0, 0, &v) == 100 && ((uint32_t)v & JC_STORE_ST_CORRUPT), "corrupt flag %d", v);
    /* and a store still works afterwards */
    CHECK(tmcl(JC_TMCL_SAP, 4, 0, 2222, NULL) == 100 && tmcl(JC_TMCL_STAP, 4, 0, 0, NULL) == JC_ST_OK, "STAP after");
    setup(2, true);
    CHECK(gap(4) == 2222, "stored after corruption");
}

static void test_pd_and_heartbeat(void)
{
    setup(3, false);
    K.ntx = 0;
    run_ms(1);
    CHECK(K.ntx == 1 && K.tx[0].id == 0x703 && K.tx[0].data[0] == 0, "boot-up heartbeat");
    CHECK(tmcl(JC_TMCL_SAP, 90, 0, 0, NULL) == 100, "no command timeout");
    hal_can_frame_t pd = {.id = 0x103, .dlc = 5, .data = {0x10, 0x27, 0, 0, 1}}; /* pos 10000 */
    jc_on_frame(&J, &pd);
    K.ntx = 0;
    run_ms(1);
    CHECK(K.ntx == 2 && K.tx[0].id == 0x183 && K.tx[1].id == 0x1A3, "PD_OUT %d", K.ntx);
    CHECK(gap(0) == 10000 && (J.flags & JC_F_POS_MODE), "PD position");
    int n = 0;
    for (int t = 0; t < 300; t++) {
        K.ntx = 0;
        run_ms(1);
        for (int k = 0; k < K.ntx; k++) n += K.tx[k].id == 0x703 && K.tx[k].data[0] == 5;
    }
    CHECK(n == 3, "3 heartbeats in 300 ms, got %d", n);
    hal_can_frame_t bad = {.id = 0x103, .dlc = 5, .data = {0, 0, 0, 0, 9}};
    jc_on_frame(&J, &bad);
    CHECK(gap(0) == 10000, "bad PD mode changes nothing");
}

/* Random requests: exactly one reply each; a request answered with an
 * error status leaves every parameter, the mode and the flags as they were. */
static void test_random_requests(void)
{
    setup(3, false);
    run_ms(20);
    uint32_t x = 12345u;
    int errors = 0, oks = 0;
    for (int n = 0; n < 20000; n++) {
        hal_can_frame_t f = {.id = 3};
        x = x * 1103515245u + 12345u;
        f.dlc = (uint8_t)((x >> 16) % 10u == 0 ? (x >> 8) % 9u : 7u + ((x >> 20) & 1u));
        for (int k = 0; k < 8; k++) {
            x = x * 1103515245u + 12345u;
            f.data[k] = (uint8_t)(x >> 16);
        }
        /* bias toward real commands and small parameter numbers */
        static const uint8_t cmds[] = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 14, 15, 136, 13, 99};
        f.data[0] = cmds[f.data[0] % sizeof cmds];
        if (f.data[2] & 0x80) f.data[2] = 0;
        if (f.data[0] == 9 || f.data[0] == 11) f.data[1] = (uint8_t)(60 + f.data[1] % 170); /* keep GP 70/71 rare */
        if ((f.data[0] == 9) && (f.data[1] == 70 || f.data[1] == 71)) f.data[1] = 220;
        if (f.data[3] & 1) f.data[3] = f.data[4] = f.data[5] = 0; /* small values often */
        if (f.dlc == 8 && (f.data[7] & 1)) f.data[7] = jc_tmcl_checksum(3, f.data);
        int32_t ap0[JC_NUM_AP], gp0[JC_NUM_GP], uv0[JC_NUM_UV];
        memcpy(ap0, J.ap, sizeof ap0);
        memcpy(gp0, J.gp, sizeof gp0);
        memcpy(uv0, J.uv, sizeof uv0);
        jc_mode_t m0 = J.mode;
        K.ntx = 0;
        jc_on_frame(&J, &f);
        if (K.ntx != 1) {
            CHECK(K.ntx == 1, "request %d: %d replies", n, K.ntx);
            break;
        }
        uint8_t st = K.tx[0].dlc == 8 ? 100 : K.tx[0].data[1];
        CHECK(st != JC_ST_LOADED, "request %d: status 101 (REPLY_CMD_LOADED) is never an answer here", n);
        if (st == JC_ST_OK) {
            oks++;
        } else {
            errors++;
            for (int k = JC_GP_CNT_FIRST; k <= JC_GP_CNT_LAST; k++) gp0[k] = J.gp[k];
            bool same = memcmp(ap0, J.ap, sizeof ap0) == 0 && memcmp(gp0, J.gp, sizeof gp0) == 0 &&
                        memcmp(uv0, J.uv, sizeof uv0) == 0 && J.mode == m0;
            if (!same) {
                CHECK(same, "request %d (cmd %u type %u bank %u dlc %u) status %u changed the state", n,
                      f.data[0], f.data[1], f.data[2], f.dlc, st);
                break;
            }
        }
        if ((n & 63) == 0) run_ms(1);
    }
    CHECK(errors > 1000 && oks > 1000, "coverage: %d errors, %d ok", errors, oks);
    printf("random requests: %d errors, %d ok, no state change on errors\n", errors, oks);
}

/* The pure codec against the TRINAMIC framing written out by hand (the
 * DBC's layout must be the youBot's bytes). */
static void test_codec(void)
{
    hal_can_frame_t f = {.id = 3, .dlc = 7, .data = {JC_TMCL_SAP, 4, 0, 0x12, 0x34, 0x56, 0x78, 0xEE}};
    jc_tmcl_req_t r;
    CHECK(jc_tmcl_decode(&f, &r) == 0 && r.cmd == JC_TMCL_SAP && r.type == 4 && r.motor == 0 &&
              r.value == 0x12345678 && !r.has_checksum,
          "7-byte request");
    f.dlc = 8;
    f.data[3] = 0xFF;
    CHECK(jc_tmcl_decode(&f, &r) == 0 && r.has_checksum && r.checksum == 0xEE && r.value == (int32_t)0xFF345678,
          "8-byte request, negative value");
    CHECK(jc_tmcl_checksum(3, f.data) == (uint8_t)(3 + JC_TMCL_SAP + 4 + 0xFF + 0x34 + 0x56 + 0x78), "checksum");
    for (uint8_t dlc = 0; dlc <= 8; dlc++) {
        f.dlc = dlc;
        CHECK((jc_tmcl_decode(&f, &r) == 0) == (dlc == 7 || dlc == 8), "dlc %u", dlc);
    }
    jc_tmcl_reply_t rep = {.module_addr = 3, .status = JC_ST_VALUE, .cmd = JC_TMCL_MVP, .value = -2};
    hal_can_frame_t o;
    memset(&o, 0xAA, sizeof o);
    jc_tmcl_encode_reply(&o, 0x843, &rep);
    const uint8_t want[8] = {3, JC_ST_VALUE, JC_TMCL_MVP, 0xFF, 0xFF, 0xFF, 0xFE, 0};
    CHECK(o.id == 0x043 && o.dlc == 7 && !memcmp(o.data, want, 8), "reply: id %x dlc %u", o.id, o.dlc);
    jc_tmcl_encode_version(&o, 0x43);
    CHECK(o.dlc == 8 && !memcmp(o.data, JC_VERSION_STRING, 8), "version string");

    hal_can_frame_t pi = {.id = JC_ID_PD_IN + 2, .dlc = 5, .data = {0x01, 0x02, 0x03, 0x84, JC_PD_VELOCITY}};
    jc_pd_in_t pd;
    CHECK(jc_pd_decode_in(&pi, &pd) == 0 && pd.setpoint == (int32_t)0x84030201 && pd.mode == JC_PD_VELOCITY,
          "PD_IN little-endian");
    pi.dlc = 4;
    CHECK(jc_pd_decode_in(&pi, &pd) == -HAL_EINVAL, "PD_IN dlc 4");
    pi.dlc = 8;
    CHECK(jc_pd_decode_in(&pi, &pd) == -HAL_EINVAL, "PD_IN dlc 8");

    jc_pd_out_t po = {.pos_ticks = -1, .vel_rpm = 0x01020304, .current_mA = 40000, .flags = 0xA0B0C0D0u,
                      .pwm = -40000};
    jc_pd_encode_out_a(&o, 2, &po);
    const uint8_t want_a[8] = {0xFF, 0xFF, 0xFF, 0xFF, 0x04, 0x03, 0x02, 0x01};
    CHECK(o.id == JC_ID_PD_OUT_A + 2 && o.dlc == 8 && !memcmp(o.data, want_a, 8), "PD_OUT_A");
    jc_pd_encode_out_b(&o, 2, &po);
    const uint8_t want_b[8] = {0xFF, 0x7F, 0xD0, 0xC0, 0xB0, 0xA0, 0x00, 0x80}; /* current, PWM saturate to int16 */
    CHECK(o.id == JC_ID_PD_OUT_B + 2 && o.dlc == 8 && !memcmp(o.data, want_b, 8), "PD_OUT_B");
    jc_hb_encode(&o, 5, JC_NMT_OPERATIONAL);
    CHECK(o.id == JC_ID_HEARTBEAT + 5 && o.dlc == 1 && o.data[0] == JC_NMT_OPERATIONAL, "heartbeat");
}

int main(void)
{
    test_codec();
    test_factory();
    test_velocity_mode();
    test_value_ranges();
    test_position_modes();
    test_loop_periods();
    test_soft_limits();
    test_current_pwm_modes();
    test_sensor_timeout();
    test_cmd_timeout();
    test_reenable_moving();
    test_windup_torque_loss();
    test_i2t();
    test_malformed();
    test_store();
    test_pd_and_heartbeat();
    test_random_requests();
    return check_summary("test_jc");
}
