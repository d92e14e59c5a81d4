/* sn_app_node.c - an application node's HAL and node options (see sn_app_node.h). */
#include "sn_app_node.h"

static int sn_app_node_can_send(void *ctx, const hal_can_frame_t *f)
{
    return sn_send(ctx, f);
}

const hal_ops_t sn_app_node_hal = {.can_send = sn_app_node_can_send};

int sn_app_node_option(sn_app_node_t *n, int val, const char *arg)
{
    if (val == SN_OPT_NODE_ID) return cli_opt_long("--node-id", arg, 1, SN_NODE_ID_MAX, &n->node_id);
    if (val == SN_OPT_PERIOD_TICKS)
        return cli_opt_long("--period-ticks", arg, 1, SN_PERIOD_TICKS_MAX, &n->period_ticks);
    return SN_APP_NODE_NOT_MINE;
}

sn_identity_t sn_app_node_identity(const sn_app_node_t *n, uint8_t node_kind)
{
    return (sn_identity_t){.node_id = (uint8_t)n->node_id, .node_kind = node_kind,
                           .period_ticks = (uint16_t)n->period_ticks};
}

uint32_t sn_app_node_realtime_period_us(const sn_app_node_t *n)
{
    return (uint32_t)n->period_ticks * SN_REALTIME_TICK_US;
}

void sn_app_node_on_frame(void *ctx, const hal_can_frame_t *f, uint64_t now_us)
{
    const sn_app_node_t *n = ctx; /* the context's first member */
    n->rx(n->app, f, now_us);
}

uint16_t sn_app_node_on_tick(void *ctx, const sn_tick_t *t)
{
    const sn_app_node_t *n = ctx;
    if (t->first) *n->period_us = t->period_us; /* control dt = the node's period */
    n->step(n->app, t->now_us);
    return 0;
}
