/*
 * hub.h - the simulated CAN medium and lockstep time master of the plant.
 *
 * One port (hcan channel) per participant plus the monitor (port 0). Each
 * tick the hub routes the application frames queued at the end of the
 * previous tick in CAN arbitration order under a bit-time budget, sends the
 * model's sense frames and SIM_TICK to the participants due, collects their
 * frames and SIM_ACK under a wall-clock deadline, applies their I/O frames to
 * the model and steps it. Protocol: docs/architecture.md "Lockstep protocol";
 * options and outputs: docs/plant.md "Bus hub".
 *
 * No heap after hub_run() has opened its ports: every queue is preallocated.
 */
#ifndef HUB_H
#define HUB_H

#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include "faults.h"
#include "hal.h"
#include "hil_dbc.h"
#include "model.h"

#define HUB_MAX_PORTS 33        /* monitor + 32 participants */
#define HUB_NAME_MAX 32
#define HUB_CHANNEL_MAX 160
#define HUB_PORT_FILTERS_MAX 16 /* acceptance filters per participant port */

/* Exit codes of a run (docs/architecture.md "Errors"). */
#define HUB_EXIT_OK 0
#define HUB_EXIT_CONFIG 2       /* a port could not be opened, HELLO disagrees with the CLI */
#define HUB_EXIT_PARTICIPANT 3  /* deadline miss, dead participant, HELLO timeout */
#define HUB_EXIT_INTEGRITY 5    /* the run ended, but an integrity counter moved unasked */

#define HUB_PROTO_VERSION 2     /* SIM_HELLO / SIM_WELCOME proto_version */

/* Integrity counters (summary "integrity"; docs/architecture.md "Integrity"):
 * any non-zero one that no --expect-anomaly declared ends the run with
 * HUB_EXIT_INTEGRITY. */
enum {
    HUB_INTEGRITY_FOREIGN,       /* lockstep frames of another run / sender / forger */
    HUB_INTEGRITY_IO_REJECTED,   /* I/O frames naming another node than their port's */
    HUB_INTEGRITY_QUEUE_FULL,    /* application frames dropped: routing queue full */
    HUB_INTEGRITY_RX_OVERFLOW,   /* frames dropped: a port's per-tick input full */
    HUB_INTEGRITY_RX_INVALID,    /* datagrams that were no valid frame */
    HUB_INTEGRITY_STALE_ACKS,    /* ACKs of this run not for a tick waited on */
    HUB_INTEGRITY_ACK_MISMATCH,  /* SIM_ACK.frames_sent != frames received */
    HUB_INTEGRITY_N
};
#define HUB_INTEGRITY_NAMES                                                             \
    {"foreign_frames", "io_rejected", "frames_dropped_queue_full", "rx_overflow",        \
     "rx_invalid", "stale_acks", "ack_count_mismatch"}
/** The integrity counter called name (HUB_INTEGRITY_*), or -1. */
int hub_integrity_parse(const char *name);
#define HUB_EXIT_SIGNAL 130

/* SIM_STOP.reason values (the DBC's VAL_). */
#define HUB_STOP_END HIL_DBC_SIM_STOP_REASON_END_CHOICE
#define HUB_STOP_SIGNAL HIL_DBC_SIM_STOP_REASON_SIGNAL_CHOICE
#define HUB_STOP_DEADLINE HIL_DBC_SIM_STOP_REASON_DEADLINE_CHOICE
#define HUB_STOP_DEAD HIL_DBC_SIM_STOP_REASON_DEAD_CHOICE
#define HUB_STOP_ERROR HIL_DBC_SIM_STOP_REASON_ERROR_CHOICE

/* SIM_HELLO.node_kind values (the DBC's VAL_). */
#define HUB_KIND_JOINT ((int)HIL_DBC_SIM_HELLO_NODE_KIND_JOINT_CHOICE)
#define HUB_KIND_FLIGHT ((int)HIL_DBC_SIM_HELLO_NODE_KIND_FLIGHT_CHOICE)
#define HUB_KIND_HOST ((int)HIL_DBC_SIM_HELLO_NODE_KIND_HOST_CHOICE)
#define HUB_KIND_ECHO ((int)HIL_DBC_SIM_HELLO_NODE_KIND_ECHO_CHOICE)

/** A node kind's name from the DBC's value table ("?" when it has none). */
const char *hub_kind_name(int kind);
/** The node kind called ``name`` (or its number), or -1. */
int hub_kind_parse(const char *name);

/** Stuffing estimate of the bit-time model. */
typedef enum hub_stuffing {
    HUB_STUFF_WORST = 0,   /* worst-case stuff bits (Davis et al. 2007), the default */
    HUB_STUFF_NONE = 1,    /* nominal: no stuff bits */
} hub_stuffing_t;

typedef struct hub_participant_cfg {
    char name[HUB_NAME_MAX];
    int kind;               /* HUB_KIND_* */
    int node_id;            /* 0..255 */
    int period_ticks;       /* 0: take it from SIM_HELLO */
    char channel[HUB_CHANNEL_MAX];
    int watch_pid;          /* 0: none; else the run ends when this process exits */
    bool allow_restart;     /* its exit is not fatal: port kept, re-admitted on SIM_HELLO */
    uint16_t secret;        /* SIM_HELLO.secret it must send (--secret NAME=HEX; 0 without) */
    /* Acceptance filters on the routed (application) frames this port gets,
     * like a CAN controller's hardware filter: pass when
     * (id & mask) == (filter_id & mask), id with HAL_CAN_EFF_FLAG for
     * extended frames. 0 filters: accept all. Sense, SIM and error frames
     * the hub makes for the port are never filtered; the monitor gets all. */
    int n_filters;
    uint32_t filter_id[HUB_PORT_FILTERS_MAX];
    uint32_t filter_mask[HUB_PORT_FILTERS_MAX];
} hub_participant_cfg_t;

typedef struct hub_cfg {
    const pm_model_ops_t *model;
    void *model_self;
    char monitor_channel[HUB_CHANNEL_MAX];
    hub_participant_cfg_t parts[HUB_MAX_PORTS - 1];
    int n_parts;
    uint32_t tick_us;
    uint64_t duration_ticks;     /* 0: until a signal */
    uint32_t bitrate_bps;
    hub_stuffing_t stuffing;
    uint32_t deadline_ms;
    uint32_t hello_timeout_ms;
    bool realtime;
    bool monitor_sim;            /* also mirror simulation frames to the monitor */
    FILE *traj_log;              /* may be NULL */
    uint32_t log_every;          /* ticks between trajectory rows (>= 1) */
    FILE *bus_log;               /* may be NULL */
    const char *summary_path;    /* may be NULL */
    flt_t *flt;                  /* may be NULL: every fault hook passes through */
    int cpu;                     /* -1: not pinned */
    const char *progress_path;   /* may be NULL: sim-time progress file (docs/plant.md) */
    uint32_t progress_every;     /* ticks between progress updates (>= 1) */
    uint32_t expect_anomaly;     /* bit HUB_INTEGRITY_*: declared by --expect-anomaly */
} hub_cfg_t;

/** Run to the end. Prints `plant: ...` lines to stderr for failures and
 *  returns a process exit code (HUB_EXIT_*). */
int hub_run(const hub_cfg_t *cfg);

/** Bits one frame occupies on the bus, interframe space included. */
uint32_t hub_frame_bits(const hal_can_frame_t *f, hub_stuffing_t stuffing);

/** CAN arbitration key: lower wins. The 11-bit base id is compared first,
 *  then SRR/RTR and IDE (a standard frame beats an extended one with the
 *  same base id), then the 18-bit extension, then RTR of extended frames. */
uint32_t hub_arb_key(uint32_t id);

#endif /* HUB_H */
