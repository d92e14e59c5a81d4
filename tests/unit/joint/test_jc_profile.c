/*
 * test_jc_profile.c - the joint profiles (firmware/joint_ctrl/jc_profile.c):
 * lookup by name and youBot joint, one factory column per profile, the ids a
 * profile gives jc_init, and the service robot's columns against the file
 * they are derived from (argv[1]: plant/params/service_robot.params).
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "jc.h"
#include "jc_params.h"
#include "jc_profile.h"
#include "jc_tmcl.h"
#include "params.h"

#define PI 3.14159265358979323846
#define NVM_SZ (2 * JC_STORE_SLOT_SIZE)

static uint8_t nvm[NVM_SZ];
static hal_can_frame_t tx[16];
static int ntx;

static int f_send(void *ctx, const hal_can_frame_t *f)
{
    (void)ctx;
    if (ntx < 16) tx[ntx++] = *f;
    return 0;
}
static int f_nvm_read(void *ctx, uint32_t off, void *buf, uint32_t len)
{
    (void)ctx;
    memcpy(buf, nvm + off, len);
    return 0;
}
static int f_nvm_write(void *ctx, uint32_t off, const void *buf, uint32_t len)
{
    (void)ctx;
    memcpy(nvm + off, buf, len);
    return 0;
}
static uint32_t f_nvm_size(void *ctx)
{
    (void)ctx;
    return NVM_SZ;
}
static int32_t supply_cV = 2400;
static int f_sup(void *ctx, int32_t *cv, int32_t *dc)
{
    (void)ctx;
    *cv = supply_cV;
    *dc = 250;
    return 0;
}

static const hal_ops_t ops = {.can_send = f_send, .nvm_read = f_nvm_read,
                              .nvm_write = f_nvm_write, .nvm_size = f_nvm_size,
                              .joint_supply_read = f_sup};

static int32_t factory(const jc_profile_t *p, int gp, uint8_t num)
{
    const jc_param_desc_t *d = gp ? jc_gp_desc(num) : jc_ap_desc(num);
    return d ? d->factory[p->set] : INT32_MIN;
}

static void test_lookup(void)
{
    static const char *const names[] = {"youbot.j1", "youbot.j2", "youbot.j3", "youbot.j4",
                                        "youbot.j5", "puma.j1",   "puma.j2",   "puma.j3",
                                        "puma.j4",   "puma.j5",   "puma.j6",   "platform.x",
                                        "platform.y"};
    static const uint8_t ids[] = {1, 2, 3, 4, 5, 1, 2, 3, 4, 5, 6, 7, 8};
    unsigned n = 0;
    while (jc_profile_at(n)) n++;
    CHECK_EQ(n, JC_NUM_SETS);
    CHECK_EQ(n, sizeof names / sizeof names[0]);
    for (unsigned k = 0; k < n; k++) {
        const jc_profile_t *p = jc_profile_find(names[k]);
        CHECK(p == jc_profile_at(k), "%s", names[k]);
        if (!p) continue;
        CHECK_EQ(p->set, k);             /* its own factory column */
        CHECK_EQ(p->module_id, ids[k]);
        /* the factory ids are the profile's (TMCL module id, reply 0x40+id) */
        CHECK_EQ(factory(p, 1, JC_GP_MODULE_ID), p->module_id);
        CHECK_EQ(factory(p, 1, JC_GP_REPLY_ID), 0x40 + p->module_id);
        CHECK_EQ(factory(p, 0, JC_AP_ENC_STEPS), p->enc_ticks);
        CHECK_EQ(p->axis == JC_AXIS_LINEAR, p->ticks_per_m != 0);
        CHECK(factory(p, 0, JC_AP_SOFT_LIMIT_MIN) < factory(p, 0, JC_AP_SOFT_LIMIT_MAX), "%s",
              names[k]);
    }
    for (uint8_t j = 1; j <= 5; j++) {
        char nm[16];
        snprintf(nm, sizeof nm, "youbot.j%u", (unsigned)j);
        CHECK(jc_profile_youbot(j) == jc_profile_find(nm), "joint %u", (unsigned)j);
    }
    CHECK(jc_profile_youbot(0) == NULL);
    CHECK(jc_profile_youbot(6) == NULL);
    CHECK(jc_profile_find("puma.j7") == NULL);
    CHECK(jc_profile_find("puma.j") == NULL);
    CHECK(jc_profile_find("puma.j11") == NULL);
    CHECK(jc_profile_find("") == NULL);
    CHECK(jc_profile_find(NULL) == NULL);
    CHECK(jc_profile_at(JC_NUM_SETS) == NULL);
    /* youBot factory values (the golden runs hold them byte for byte) */
    CHECK_EQ(factory(jc_profile_youbot(3), 0, JC_AP_MAX_CURRENT), 3899);
    CHECK_EQ(factory(jc_profile_youbot(5), 0, JC_AP_SOFT_LIMIT_MIN), -255000);
    CHECK_EQ(jc_profile_youbot(4)->kt_uNm_A, 51000);
}

/* jc_init takes its ids from the profile; a joint number alone is a youBot
 * joint; neither is an error. */
static void test_init(void)
{
    static jc_t jc;
    jc_cfg_t cfg = {.profile = jc_profile_find("puma.j6")};
    memset(nvm, 0xFF, sizeof nvm);
    CHECK_EQ(jc_init(&jc, &ops, NULL, &cfg), 0);
    CHECK_EQ(jc.joint, 6);
    CHECK_EQ(jc.gp[JC_GP_MODULE_ID], 6);
    CHECK_EQ(jc.ap[JC_AP_MAX_CURRENT], 3000);
    /* PD_IN of module 6 is answered with PD_OUT_A/B of module 6 */
    ntx = 0;
    hal_can_frame_t pd = {.id = JC_ID_PD_IN + 6, .dlc = 5};
    jc_on_frame(&jc, &pd);
    jc_step_control(&jc, 1000);
    int got_a = 0;
    for (int k = 0; k < ntx; k++)
        if (tx[k].id == JC_ID_PD_OUT_A + 6) got_a = 1;
    CHECK(got_a, "PD_OUT_A of module 6");

    cfg = (jc_cfg_t){.profile = jc_profile_find("platform.y")};
    memset(nvm, 0xFF, sizeof nvm);
    CHECK_EQ(jc_init(&jc, &ops, NULL, &cfg), 0);
    CHECK_EQ(jc.joint, 8);
    cfg = (jc_cfg_t){.joint = 2};
    CHECK_EQ(jc_init(&jc, &ops, NULL, &cfg), 0);
    CHECK(jc.profile == jc_profile_youbot(2));
    cfg = (jc_cfg_t){.joint = 6};
    CHECK_EQ(jc_init(&jc, &ops, NULL, &cfg), -HAL_EINVAL);
    cfg = (jc_cfg_t){.joint = 0};
    CHECK_EQ(jc_init(&jc, &ops, NULL, &cfg), -HAL_EINVAL);
}

/* The supply window is the board's: 48 V is over-voltage on a youBot joint
 * (18..30 V), normal on the robot's (14.5..50 V); 12 V is under-voltage on
 * both. */
static void test_supply_window(void)
{
    static const struct {
        const char *profile;
        int32_t cv;
        uint32_t flags;
    } cases[] = {
        {"youbot.j2", 2400, 0},
        {"youbot.j2", 4800, JC_F_OVERVOLTAGE},
        {"youbot.j2", 1200, JC_F_UNDERVOLTAGE},
        {"puma.j2", 4800, 0},
        {"puma.j2", 2400, 0},
        {"platform.x", 5100, JC_F_OVERVOLTAGE},
        {"puma.j5", 1200, JC_F_UNDERVOLTAGE},
    };
    static jc_t jc;
    for (unsigned k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        jc_cfg_t cfg = {.profile = jc_profile_find(cases[k].profile)};
        memset(nvm, 0xFF, sizeof nvm);
        supply_cV = cases[k].cv;
        CHECK_EQ(jc_init(&jc, &ops, NULL, &cfg), 0);
        jc_step_control(&jc, 1000);
        jc_step_control(&jc, 2000);
        CHECK_EQ(jc.flags & (JC_F_OVERVOLTAGE | JC_F_UNDERVOLTAGE), cases[k].flags);
    }
    supply_cV = 2400;
}

static double get(const pp_file_t *pf, const char *sec, const char *key, const char *unit)
{
    char err[256];
    double v = NAN;
    if (pp_get(pf, sec, key, unit, &v, err, sizeof err) != 0) printf("%s\n", err);
    CHECK(!isnan(v), "%s.%s", sec, key);
    return v;
}

/* The service robot's columns are derived from its parameter file
 * (jc_params.c header): they must still say what the file says. */
static void test_against_params(const char *path)
{
    static pp_file_t pf;
    char err[256];
    if (pp_load(&pf, path, err, sizeof err) != 0) {
        CHECK(0, "%s", err);
        return;
    }
    for (int j = 1; j <= 8; j++) {
        char sec[16], nm[16];
        if (j <= 6) {
            snprintf(sec, sizeof sec, "joint%d", j);
            snprintf(nm, sizeof nm, "puma.j%d", j);
        } else {
            snprintf(sec, sizeof sec, "platform");
            snprintf(nm, sizeof nm, "platform.%c", j == 7 ? 'x' : 'y');
        }
        const jc_profile_t *p = jc_profile_find(nm);
        CHECK(p != NULL, "%s", nm);
        if (!p) continue;
        double gear = get(&pf, sec, "gear_ratio", "-");
        double cpr = get(&pf, sec, "encoder_ticks", "tick/rev");
        double dir = get(&pf, sec, "direction", "-");
        CHECK(fabs(p->gear_milli - gear * 1000.0) <= 0.5, "%s gear", nm);
        CHECK_EQ(p->enc_ticks, lround(cpr));
        CHECK_EQ(p->kt_uNm_A, lround(get(&pf, sec, "kt", "N*m/A") * 1e6));
        CHECK_EQ(p->r_mohm, lround(get(&pf, sec, "resistance", "ohm") * 1e3));
        CHECK_EQ(p->l_uH, lround(get(&pf, sec, "inductance", "mH") * 1e3));
        CHECK_EQ(factory(p, 0, JC_AP_MAX_CURRENT), lround(get(&pf, sec, "i_max", "A") * 1e3));
        CHECK_EQ(factory(p, 0, JC_AP_COIL_R_MOHM), p->r_mohm);
        CHECK_EQ(factory(p, 0, JC_AP_POLES), lround(get(&pf, sec, "poles", "-")));
        CHECK_EQ(factory(p, 0, JC_AP_KE), lround(p->kt_uNm_A * 2.0 * PI / 60.0));
        double lo, hi;
        if (j <= 6) {
            double k = dir * gear * cpr / (2.0 * PI);
            lo = get(&pf, sec, "q_min", "rad") * k;
            hi = get(&pf, sec, "q_max", "rad") * k;
        } else {
            double tpm = get(&pf, sec, "ticks_per_m", "tick/m");
            CHECK_EQ(p->ticks_per_m, lround(tpm));
            lo = get(&pf, sec, j == 7 ? "x_min" : "y_min", "m") * tpm;
            hi = get(&pf, sec, j == 7 ? "x_max" : "y_max", "m") * tpm;
        }
        if (lo > hi) {
            double t = lo;
            lo = hi;
            hi = t;
        }
        CHECK(fabs(factory(p, 0, JC_AP_SOFT_LIMIT_MIN) - lo) <= 1.0, "%s soft min %d vs %.1f", nm,
              factory(p, 0, JC_AP_SOFT_LIMIT_MIN), lo);
        CHECK(fabs(factory(p, 0, JC_AP_SOFT_LIMIT_MAX) - hi) <= 1.0, "%s soft max %d vs %.1f", nm,
              factory(p, 0, JC_AP_SOFT_LIMIT_MAX), hi);
    }
}

int main(int argc, char **argv)
{
    test_lookup();
    test_init();
    test_supply_window();
    CHECK(argc == 2, "usage: test_jc_profile plant/params/service_robot.params");
    if (argc == 2) test_against_params(argv[1]);
    return check_summary("test_jc_profile");
}
