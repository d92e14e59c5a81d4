/*
 * sn_app_node.h - what the sim mains of the application nodes (robot_ctrl,
 * flight_ctrl: firmware/hal/sim/robot, firmware/hal/sim/flight) share beyond
 * the runtime (sim_node.h): the HAL table that sends on the node's bus, and
 * the options --node-id N and --period-ticks N with the SIM_HELLO identity
 * and the realtime period they give.
 *
 * Option values: the node's two are SN_OPT_NODE_ID and SN_OPT_PERIOD_TICKS,
 * an application's own start at SN_OPT_APP_OWN. In the long options table:
 * SN_APP_NODE_OPTIONS; in parse_option: sn_app_node_option() first
 * (SN_APP_NODE_NOT_MINE: the value is the application's).
 */
#ifndef SN_APP_NODE_H
#define SN_APP_NODE_H

#include <stdbool.h>
#include <stdint.h>

#include "hal.h"
#include "sim_node.h"

#define SN_OPT_NODE_ID SN_OPT_APP             /* --node-id N */
#define SN_OPT_PERIOD_TICKS (SN_OPT_APP + 1)  /* --period-ticks N */
#define SN_OPT_APP_OWN (SN_OPT_APP + 2)       /* the application's own option values */
#define SN_NODE_ID_MAX 255
#define SN_PERIOD_TICKS_MAX 1000

/** The two long options, for an application's struct option table. */
#define SN_APP_NODE_OPTIONS                                        \
    {"node-id", required_argument, 0, SN_OPT_NODE_ID},             \
    {"period-ticks", required_argument, 0, SN_OPT_PERIOD_TICKS}

/**
 * An application node: --node-id and --period-ticks as parsed (the main sets
 * the defaults) and the application the runtime's frames and ticks go to.
 * A sim main's context (sn_main's ctx) starts with one, so that
 * sn_app_node_on_frame and sn_app_node_on_tick can be its sn_app_t's.
 */
typedef struct sn_app_node {
    long node_id;      /* 1..SN_NODE_ID_MAX */
    long period_ticks; /* 1..SN_PERIOD_TICKS_MAX: the control period in plant ticks */
    void *app;
    void (*rx)(void *app, const hal_can_frame_t *f, uint64_t now_us); /* a frame for the app */
    void (*step)(void *app, uint64_t now_us);                         /* one control step */
    uint32_t *period_us; /* the app's control period: set from the node's first tick */
} sn_app_node_t;

/** The HAL of an application node: can_send is sn_send; its ctx is the sn_node_t. */
extern const hal_ops_t sn_app_node_hal;

#define SN_APP_NODE_NOT_MINE (-1) /* sn_app_node_option: not one of the node's options */

/** One option of parse_option: for SN_OPT_NODE_ID and SN_OPT_PERIOD_TICKS 0
 *  or an exit code (a bad value), for any other val SN_APP_NODE_NOT_MINE. */
int sn_app_node_option(sn_app_node_t *n, int val, const char *arg);

/** The SIM_HELLO identity of the node (kind: HIL_DBC_SIM_HELLO_NODE_KIND_*_CHOICE). */
sn_identity_t sn_app_node_identity(const sn_app_node_t *n, uint8_t node_kind);

/** The control period under --realtime (us); lockstep sets it from the first tick. */
uint32_t sn_app_node_realtime_period_us(const sn_app_node_t *n);

/** sn_app_t.on_frame of a context that starts with its sn_app_node_t: n->rx. */
void sn_app_node_on_frame(void *ctx, const hal_can_frame_t *f, uint64_t now_us);

/** sn_app_t.on_tick of such a context: on the first tick *n->period_us = the
 *  node's period (the control dt), then n->step. */
uint16_t sn_app_node_on_tick(void *ctx, const sn_tick_t *t);

#endif /* SN_APP_NODE_H */
