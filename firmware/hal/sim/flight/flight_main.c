/*
 * flight_main.c - build/bin/flight_ctrl: the flight controller application
 * (firmware/flight_ctrl) as a Linux process. Its HAL is the bus alone; bus,
 * time, lockstep (SIM_HELLO kind 2, period 10 ticks: 0.01 s at 1 ms) and
 * the common options are the sim node runtime's
 * (firmware/hal/sim/node/sim_node.h). Options: flight_ctrl --help;
 * docs/helicopter.md.
 */
#include "fc_app.h"
#include "hil_cli.h"
#include "hil_dbc.h"
#include "sim_node.h"
#include "sn_app_node.h"

#define PROG "flight_ctrl"

enum {
    OPT_LINK_TIMEOUT_S = SN_OPT_APP_OWN,
    OPT_LINK_HOVER_S,
    OPT_SENSOR_TIMEOUT_MS,
};

typedef struct sim {
    sn_app_node_t node; /* first: the runtime's frames and ticks (sn_app_node.h) */
    fc_app_t app;
    double link_s, hover_s, sens_ms;
} sim_t;

static void app_rx(void *app, const hal_can_frame_t *f, uint64_t now_us) { fc_app_rx(app, f, now_us); }
static void app_step(void *app, uint64_t now_us) { fc_app_step(app, now_us); }

static int app_parse_option(void *ctx, int val, const char *arg)
{
    sim_t *s = ctx;
    int rc = sn_app_node_option(&s->node, val, arg);
    if (rc != SN_APP_NODE_NOT_MINE) return rc;
    switch (val) {
    case OPT_LINK_TIMEOUT_S: return cli_opt_double("--link-timeout-s", arg, 0.05, 3600, &s->link_s);
    case OPT_LINK_HOVER_S: return cli_opt_double("--link-hover-s", arg, 0, 3600, &s->hover_s);
    case OPT_SENSOR_TIMEOUT_MS:
        return cli_opt_double("--sensor-timeout-ms", arg, 10, 10000, &s->sens_ms);
    default: return cli_error("unknown option (internal %d)", val);
    }
}

static int app_init(void *ctx, sn_node_t *node, const sn_config_t *cfg, sn_identity_t *id)
{
    sim_t *s = ctx;
    (void)cfg;
    if (fc_app_init(&s->app, &sn_app_node_hal, node) != 0) return cli_error("init failed");
    s->app.prm.link_timeout_us = (uint32_t)(s->link_s * 1e6);
    s->app.prm.link_hover_us = (uint32_t)(s->hover_s * 1e6);
    s->app.prm.sensor_timeout_us = (uint32_t)(s->sens_ms * 1e3);
    /* realtime step; lockstep sets it from the first TICK */
    s->app.prm.step_us = sn_app_node_realtime_period_us(&s->node);
    *id = sn_app_node_identity(&s->node, HIL_DBC_SIM_HELLO_NODE_KIND_FLIGHT_CHOICE);
    return 0;
}

static const struct option flight_options[] = {
    SN_APP_NODE_OPTIONS,
    {"link-timeout-s", required_argument, 0, OPT_LINK_TIMEOUT_S},
    {"link-hover-s", required_argument, 0, OPT_LINK_HOVER_S},
    {"sensor-timeout-ms", required_argument, 0, OPT_SENSOR_TIMEOUT_MS},
    {0, 0, 0, 0},
};

static const sn_app_t flight_app = {
    .prog = PROG,
    .synopsis = "[--node-id N] [--period-ticks N] [--link-timeout-s S] [--link-hover-s S]\n"
                "                   [--sensor-timeout-ms MS]",
    .help = "The WITAS helicopter flight controller (firmware/flight_ctrl) on the Linux sim HAL.\n"
            "Receives FCL missions over ISO-TP (id 0x6A0, flow control on 0x6A8), sends FC_EVENT\n"
            "0x1A0, FC_STATUS 0x2A0, heartbeat 0x710 and HELI_ACT every period (docs/helicopter.md).\n"
            "\n"
            "  --node-id N            node id in SIM_HELLO (default 16)\n"
            "  --period-ticks N       period in plant ticks, the control step (default 10:\n"
            "                         0.01 s at 1 ms; --realtime: N ms)\n"
            "  --link-timeout-s S     no host heartbeat (0x77F) for S: command link lost (default 1)\n"
            "  --link-hover-s S       after link loss and the command: hover S, then land (default 5)\n"
            "  --sensor-timeout-ms MS sensor frame older than MS: sensor lost (default 100)\n",
    .options = flight_options,
    .parse_option = app_parse_option,
    .init = app_init,
    .on_frame = sn_app_node_on_frame,
    .on_tick = sn_app_node_on_tick,
};

int main(int argc, char **argv)
{
    static sim_t s = {.node = {.node_id = FC_NODE_ID, .period_ticks = 10, .app = &s.app, .rx = app_rx,
                               .step = app_step, .period_us = &s.app.prm.step_us},
                      .link_s = 1, .hover_s = 5, .sens_ms = 100};
    return sn_main(&flight_app, &s, argc, argv);
}
