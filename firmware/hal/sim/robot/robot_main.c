/*
 * robot_main.c - build/bin/robot_ctrl: the service robot's cell controller
 * (firmware/robot_ctrl) as a Linux process. It reads the cell's parameter
 * file with the plant's reader (plant/params.c) and hands the application
 * its configuration struct (the app never parses files). Its HAL is the bus
 * alone; bus, time, lockstep (SIM_HELLO kind 5 "robot", period 10 ticks:
 * 10 ms at 1 ms) and the common options are the sim node runtime's
 * (firmware/hal/sim/node/sim_node.h). Options: robot_ctrl --help;
 * docs/robot.md.
 */
#include <stdio.h>
#include <string.h>

#include "hil_cli.h"
#include "hil_dbc.h"
#include "rc_app.h"
#include "rc_params.h"
#include "sim_node.h"
#include "sn_app_node.h"

#define PROG "robot_ctrl"

enum {
    OPT_PARAMS = SN_OPT_APP_OWN,
    OPT_STEP,
    OPT_PRINT_SLOTS,
    OPT_STEP_TIMEOUT_S,
};

typedef struct sim {
    sn_app_node_t node; /* first: the runtime's frames and ticks (sn_app_node.h) */
    rc_app_t app;
    rc_config_t cfg;
    const char *params;
    double step_timeout_s;
    bool manual;
} sim_t;

/* ---- the node ----------------------------------------------------------- */

static void app_rx(void *app, const hal_can_frame_t *f, uint64_t now_us) { rc_app_rx(app, f, now_us); }
static void app_step(void *app, uint64_t now_us) { rc_app_step(app, now_us); }

static int app_parse_option(void *ctx, int val, const char *arg)
{
    sim_t *s = ctx;
    int rc = sn_app_node_option(&s->node, val, arg);
    if (rc != SN_APP_NODE_NOT_MINE) return rc;
    switch (val) {
    case OPT_PARAMS: s->params = arg; return 0;
    case OPT_STEP:
        if (strcmp(arg, "auto") == 0) s->manual = false;
        else if (strcmp(arg, "manual") == 0) s->manual = true;
        else return cli_error("--step: want auto or manual, got '%s'", arg);
        return 0;
    case OPT_PRINT_SLOTS: return 0; /* handled before the runtime starts (main) */
    case OPT_STEP_TIMEOUT_S: return cli_opt_double("--step-timeout-s", arg, 0.1, 36000, &s->step_timeout_s);
    default: return cli_error("unknown option (internal %d)", val);
    }
}

static int app_init(void *ctx, sn_node_t *node, const sn_config_t *cfg, sn_identity_t *id)
{
    sim_t *s = ctx;
    (void)cfg;
    if (!s->params) return cli_error("--params FILE is required (plant/params/service_robot.params)");
    int rc = rc_params_load(s->params, &s->cfg);
    if (rc) return rc;
    s->cfg.manual = s->manual;
    if (s->step_timeout_s > 0) s->cfg.step_timeout_ms = (uint32_t)(s->step_timeout_s * 1000.0);
    /* realtime step; lockstep sets it from the first TICK */
    s->cfg.period_us = sn_app_node_realtime_period_us(&s->node);
    if (rc_app_init(&s->app, &sn_app_node_hal, node, &s->cfg) != 0) return cli_error("init failed");
    *id = sn_app_node_identity(&s->node, HIL_DBC_SIM_HELLO_NODE_KIND_ROBOT_CHOICE);
    return 0;
}

static const struct option robot_options[] = {
    {"params", required_argument, 0, OPT_PARAMS},
    {"step", required_argument, 0, OPT_STEP},
    {"print-slots", no_argument, 0, OPT_PRINT_SLOTS},
    {"print-config-c", no_argument, 0, OPT_PRINT_SLOTS},
    SN_APP_NODE_OPTIONS,
    {"step-timeout-s", required_argument, 0, OPT_STEP_TIMEOUT_S},
    {0, 0, 0, 0},
};

static const sn_app_t robot_app = {
    .prog = PROG,
    .synopsis = "--params FILE [--step auto|manual] [--node-id N] [--period-ticks N]\n"
                "                  [--step-timeout-s S]   |   --params FILE --print-slots",
    .help = "The WITAS service robot's cell controller (firmware/robot_ctrl) on the Linux sim HAL.\n"
            "Receives RCL missions over ISO-TP (id 0x6B0, flow control on 0x6B8), runs the Table 1\n"
            "steps per MOVE, drives joints 1..8 with TMCL and PD_IN, sends ROBOT_GRIP_CMD every period,\n"
            "RC_EVENT 0x1B0, RC_STATUS 0x2B0 every 100 ms, heartbeat 0x711 (docs/robot.md).\n"
            "\n"
            "  --params FILE          the cell's parameter file (plant/params/service_robot.params):\n"
            "                         arm, platform, grip, load, containers, optional [controller]\n"
            "  --step auto|manual     manual: each step waits for RC_OPERATOR next-step (polled\n"
            "                         every 100 ms of sim time); default auto\n"
            "  --print-slots          print the slot table (container slot x_m y_m z_m: each slot's\n"
            "                         centre on its container's floor) and exit; no bus\n"
            "  --print-config-c       print the configuration as C (the board image's, written\n"
            "                         by tools/gen_robot_config.sh) and exit; no bus\n"
            "  --node-id N            node id in SIM_HELLO (default 17)\n"
            "  --period-ticks N       period in plant ticks, the control step (default 10: 10 ms)\n"
            "  --step-timeout-s S     a step whose criterion is not met by then: error timeout\n"
            "                         (default [controller] step_timeout or 30 s)\n",
    .options = robot_options,
    .parse_option = app_parse_option,
    .init = app_init,
    .on_frame = sn_app_node_on_frame,
    .on_tick = sn_app_node_on_tick,
};

int main(int argc, char **argv)
{
    static sim_t s = {.node = {.node_id = RC_NODE_ID, .period_ticks = 10, .app = &s.app, .rx = app_rx,
                               .step = app_step, .period_us = &s.app.cfg.period_us}};
    /* --print-slots: a table from the parameter file, no bus (the host's slot test) */
    const char *params = NULL;
    bool slots = false, config_c = false;
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--print-slots") == 0) slots = true;
        else if (strcmp(argv[i], "--print-config-c") == 0) config_c = true;
        else if (strcmp(argv[i], "--params") == 0 && i + 1 < argc) params = argv[++i];
        else if (strncmp(argv[i], "--params=", 9) == 0) params = argv[i] + 9;
    }
    if (slots || config_c) {
        cli_set_prog(PROG);
        if (!params) return cli_error("--print-slots / --print-config-c need --params FILE");
        rc_config_t c;
        int rc = rc_params_load(params, &c);
        if (rc == 0 && slots) rc_params_print_slots(stdout, &c);
        if (rc == 0 && config_c) rc_params_print_config_c(stdout, &c, params);
        return rc;
    }
    return sn_main(&robot_app, &s, argc, argv);
}
