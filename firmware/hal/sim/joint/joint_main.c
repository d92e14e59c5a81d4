/*
 * joint_main.c - build/bin/joint_ctrl: one joint controller (a youBot joint,
 * a service-robot PUMA joint or platform axis: its profile) as a Linux
 * process. The sim HAL of the joint: encoder/supply from JOINT_SENSE
 * and JOINT_SUPPLY, the board model (firmware/hal/joint_board) running the
 * 50 us current loop inside each tick, JOINT_DRIVE back to the plant, the
 * NVM file. Bus, time, lockstep and the common options are the sim node
 * runtime's (firmware/hal/sim/node/sim_node.h).
 * Options: joint_ctrl --help; docs/joint_ctrl.md.
 */
#include <stdio.h>
#include <string.h>

#include "fx.h"
#include "hil_cli.h"
#include "hil_dbc.h"
#include "jbm.h"
#include "jc.h"
#include "nvm_file.h"
#include "sim_node.h"

#define PROG "joint_ctrl"
#define NVM_SIZE (2u * JC_STORE_SLOT_SIZE)
#define CUR_STEP_US 50
#define CTRL_STEP_US 1000u
#define JOINT_MIN 1
#define JOINT_MAX 5

enum {
    OPT_JOINT = SN_OPT_APP,
    OPT_PROFILE,
    OPT_NVM,
    OPT_WINDING_R,
    OPT_WINDING_L,
    OPT_KT,
    OPT_SUPPLY_V,
};

typedef struct sim {
    sn_node_t *node;
    nvm_file_t nvm;
    jbm_t board;
    jc_t jc;
    /* options */
    int joint;                   /* the profile's module id (node id, JOINT_* frames) */
    const jc_profile_t *profile; /* --profile, or youbot.jN of --joint N */
    const char *nvm_path;
    double r_ohm, l_mH, kt, supply_V;
    /* latest sensor frame */
    int32_t enc_ticks;
    uint8_t hall;
    bool enc_fresh;
    bool enc_error;
    int32_t supply_cV;
    int32_t temp_dC;
    int32_t pwm;
    bool enable;
    bool ctrl_started;
    uint64_t last_ctrl_us;
} sim_t;

/* ---- hal ops ------------------------------------------------------------ */

static int op_can_send(void *ctx, const hal_can_frame_t *f)
{
    return sn_send(((sim_t *)ctx)->node, f);
}
static int op_nvm_read(void *ctx, uint32_t off, void *buf, uint32_t len)
{
    return nvm_file_read(&((sim_t *)ctx)->nvm, off, buf, len);
}
static int op_nvm_write(void *ctx, uint32_t off, const void *buf, uint32_t len)
{
    return nvm_file_write(&((sim_t *)ctx)->nvm, off, buf, len);
}
static uint32_t op_nvm_size(void *ctx) { return ((sim_t *)ctx)->nvm.size; }
static int op_enc_read(void *ctx, int32_t *pos, uint8_t *hall)
{
    sim_t *s = ctx;
    if (!s->enc_fresh) return -HAL_EAGAIN;
    s->enc_fresh = false;
    if (s->enc_error) return -HAL_EIO;
    *pos = s->enc_ticks;
    *hall = s->hall;
    return 0;
}
static int op_cur_read(void *ctx, int32_t *i_mA)
{
    *i_mA = jbm_current_mA(&((sim_t *)ctx)->board);
    return 0;
}
static int op_pwm_write(void *ctx, int32_t pwm, bool enable)
{
    sim_t *s = ctx;
    s->pwm = pwm;
    s->enable = enable;
    return 0;
}
static int op_supply_read(void *ctx, int32_t *cV, int32_t *dC)
{
    sim_t *s = ctx;
    *cV = s->supply_cV;
    *dC = s->temp_dC;
    return 0;
}

static const hal_ops_t sim_ops = {
    .can_send = op_can_send,
    .nvm_read = op_nvm_read,
    .nvm_write = op_nvm_write,
    .nvm_size = op_nvm_size,
    .watchdog_kick = NULL,
    .joint_encoder_read = op_enc_read,
    .joint_current_read = op_cur_read,
    .joint_pwm_write = op_pwm_write,
    .joint_supply_read = op_supply_read,
};

/* ---- frames ------------------------------------------------------------- */

static int16_t sat16(int32_t v) { return (int16_t)fx_clip_i32(v, INT16_MIN, INT16_MAX); }

static void send_drive(sim_t *s)
{
    struct hil_dbc_joint_drive_t m = {
        .winding_current_m_a = sat16(jbm_current_mA(&s->board)),
        .pwm = sat16(s->pwm),
        .phase_voltage_m_v = sat16((int32_t)(s->board.v_phase_V * 1000.0)),
        .motor_enable = s->enable ? 1 : 0,
        .joint = (uint8_t)s->joint,
    };
    hal_can_frame_t f = {.id = HIL_DBC_JOINT_DRIVE_FRAME_ID | HAL_CAN_EFF_FLAG};
    int n = hil_dbc_joint_drive_pack(f.data, &m, sizeof f.data);
    if (n > 0) {
        f.dlc = (uint8_t)n;
        (void)sn_send(s->node, &f);
    }
}

/* The board's own I/O frames (EFF) feed the sim HAL; application frames
 * (11-bit) go to the firmware, which acts at its last control step. */
static void app_on_frame(void *ctx, const hal_can_frame_t *f, uint64_t now_us)
{
    sim_t *s = ctx;
    (void)now_us;
    if (!(f->id & HAL_CAN_EFF_FLAG)) {
        jc_on_frame(&s->jc, f);
        return;
    }
    uint32_t id = f->id & HAL_CAN_EFF_MASK;
    if (id == HIL_DBC_JOINT_SENSE_FRAME_ID) {
        struct hil_dbc_joint_sense_t m;
        if (hil_dbc_joint_sense_unpack(&m, f->data, f->dlc) != 0 || m.joint != s->joint) return;
        s->enc_ticks = m.pos_ticks;
        s->hall = m.hall_state;
        s->enc_error = m.encoder_error != 0;
        s->enc_fresh = true;
        s->board.speed_rpm = m.motor_speed_rpm;
    } else if (id == HIL_DBC_JOINT_SUPPLY_FRAME_ID) {
        struct hil_dbc_joint_supply_t m;
        if (hil_dbc_joint_supply_unpack(&m, f->data, f->dlc) != 0 || m.joint != s->joint) return;
        s->supply_cV = m.supply_c_v;
        s->temp_dC = m.temperature_d_c;
        s->board.supply_V = m.supply_c_v / 100.0;
    }
}

/* One step of period_us: the 1 ms control step when one is due (every step
 * for period_us >= 1000; every 1000/period_us steps in full-rate mode, e.g.
 * --tick-us 50 at the plant), then period_us/50 current-loop steps against
 * the board model (at least one), then JOINT_DRIVE. */
static uint16_t app_on_tick(void *ctx, const sn_tick_t *t)
{
    sim_t *s = ctx;
    if (!s->ctrl_started || t->period_us >= CTRL_STEP_US ||
        t->now_us - s->last_ctrl_us >= CTRL_STEP_US) {
        jc_step_control(&s->jc, t->now_us);
        s->ctrl_started = true;
        s->last_ctrl_us = t->now_us;
    }
    uint32_t n = t->period_us / CUR_STEP_US;
    if (n == 0) n = 1;
    for (uint32_t k = 0; k < n; k++) {
        jc_step_current(&s->jc);
        jbm_step(&s->board, s->pwm, HAL_JOINT_PWM_FULL, s->enable, (double)t->period_us * 1e-6 / n);
    }
    send_drive(s);
    return 0;
}

/* ---- options and init ----------------------------------------------------- */

static int app_parse_option(void *ctx, int val, const char *arg)
{
    sim_t *s = ctx;
    long j = 0;
    int e = 0;
    switch (val) {
    case OPT_JOINT:
        e = cli_opt_long("--joint", arg, JOINT_MIN, JOINT_MAX, &j);
        if (e == 0) s->profile = jc_profile_youbot((uint8_t)j);
        return e;
    case OPT_PROFILE:
        s->profile = jc_profile_find(arg);
        if (!s->profile) {
            char known[256] = "";
            size_t n = 0;
            for (unsigned k = 0; jc_profile_at(k) && n < sizeof known; k++)
                n += (size_t)snprintf(known + n, sizeof known - n, "%s%s", k ? ", " : "",
                                      jc_profile_at(k)->name);
            return cli_error("--profile %s: unknown joint profile (known: %s)", arg, known);
        }
        return 0;
    case OPT_NVM: s->nvm_path = arg; return 0;
    case OPT_WINDING_R: return cli_opt_double("--winding-r-ohm", arg, 1e-3, 1e3, &s->r_ohm);
    case OPT_WINDING_L: return cli_opt_double("--winding-l-mh", arg, 1e-3, 1e3, &s->l_mH);
    case OPT_KT: return cli_opt_double("--kt-nm-a", arg, 1e-5, 10, &s->kt);
    case OPT_SUPPLY_V: return cli_opt_double("--supply-v", arg, 0, 100, &s->supply_V);
    default: return cli_error("unknown option (internal %d)", val);
    }
}

static int app_init(void *ctx, sn_node_t *node, const sn_config_t *cfg, sn_identity_t *id)
{
    sim_t *s = ctx;
    s->node = node;
    s->supply_cV = (int32_t)(s->supply_V * 100.0 + 0.5);
    s->temp_dC = 250;
    const char *err = NULL;
    if (nvm_file_open(&s->nvm, s->nvm_path, NVM_SIZE, &err) != 0)
        return cli_error("--nvm %s: %s", s->nvm_path, err);
    const jc_profile_t *p = s->profile;
    s->joint = p->module_id;
    /* The board model's motor: the options, else the profile's. */
    jbm_params_t bp = {.r_ohm = s->r_ohm > 0 ? s->r_ohm : p->r_mohm / 1000.0,
                       .l_H = (s->l_mH > 0 ? s->l_mH : p->l_uH / 1000.0) * 1e-3,
                       .kt_Nm_A = s->kt > 0 ? s->kt : p->kt_uNm_A / 1e6,
                       .supply_V = s->supply_V};
    jbm_init(&s->board, &bp);
    jc_cfg_t jcfg = {.profile = p};
    if (jc_init(&s->jc, &sim_ops, s, &jcfg) != 0) {
        nvm_file_close(&s->nvm);
        return cli_error("init failed");
    }
    if (cfg->verbose)
        fprintf(stderr, PROG ": profile %s, module id %d, store status %u\n", p->name,
                s->joint, (unsigned)s->jc.store.status);
    *id = (sn_identity_t){.node_id = (uint8_t)s->joint,
                          .node_kind = HIL_DBC_SIM_HELLO_NODE_KIND_JOINT_CHOICE,
                          .period_ticks = 1};
    return 0;
}

static void app_fini(void *ctx) { nvm_file_close(&((sim_t *)ctx)->nvm); }

static const struct option joint_options[] = {
    {"joint", required_argument, 0, OPT_JOINT},
    {"profile", required_argument, 0, OPT_PROFILE},
    {"nvm", required_argument, 0, OPT_NVM},
    {"winding-r-ohm", required_argument, 0, OPT_WINDING_R},
    {"winding-l-mh", required_argument, 0, OPT_WINDING_L},
    {"kt-nm-a", required_argument, 0, OPT_KT},
    {"supply-v", required_argument, 0, OPT_SUPPLY_V},
    {0, 0, 0, 0},
};

static const sn_app_t joint_app = {
    .prog = PROG,
    .synopsis = "[--joint N | --profile NAME] [--nvm FILE] [--winding-r-ohm R]\n"
                "                  [--winding-l-mh L] [--kt-nm-a KT] [--supply-v V]",
    .help = "Joint controller (TMCM-1610 fw 2.00 behaviour, TMCL over CAN) as a participant\n"
            "of the plant (docs/joint_ctrl.md). Period 1 tick; --realtime: 1 ms.\n"
            "\n"
            "  --joint N            youBot joint 1..5 = --profile youbot.jN (default 1)\n"
            "  --profile NAME       joint profile: youbot.j1..j5, puma.j1..j6, platform.x,\n"
            "                       platform.y: factory parameters, module id N, reply id\n"
            "                       0x40+N, process data 0x100+N, heartbeat 0x700+N\n"
            "  --nvm FILE           parameter store file (STAP/STGP), created if missing\n"
            "                       (default: none, a RAM store lost at exit)\n"
            "  --winding-r-ohm R    winding resistance, ohm (default: the profile's; youBot\n"
            "                       0.978, reference AP 240)\n"
            "  --winding-l-mh L     winding inductance, mH (default: the profile's; youBot\n"
            "                       0.573, estimate)\n"
            "  --kt-nm-a KT         torque = back-EMF constant, Nm/A (default: the profile's;\n"
            "                       youBot 0.0335 0.0335 0.0335 0.051 0.049)\n"
            "  --supply-v V         supply voltage until JOINT_SUPPLY arrives (default 24)\n",
    .options = joint_options,
    .parse_option = app_parse_option,
    .default_channel = SN_JOINT_DEFAULT_CHANNEL,
    .default_idle_timeout_s = 30,
    .init = app_init,
    .on_frame = app_on_frame,
    .on_tick = app_on_tick,
    .fini = app_fini,
};

int main(int argc, char **argv)
{
    static sim_t s = {.r_ohm = -1, .l_mH = -1, .kt = -1, .supply_V = 24};
    s.profile = jc_profile_youbot(1);
    return sn_main(&joint_app, &s, argc, argv);
}
