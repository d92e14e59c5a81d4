/*
 * sim_node.h - the sim node runtime: everything a Linux process needs to be
 * a participant of the plant's run, around one application (joint_ctrl,
 * flight_ctrl, echo_node). The runtime owns the process: common options,
 * the bus (hcan), SIM_HELLO until the first SIM_TICK, SIM_TICK -> work ->
 * SIM_ACK(frames_sent, next_tick_delta), SIM_STOP, the idle timeout,
 * SIGINT/SIGTERM, --watch-pid, the --realtime loop and batching (a tick's
 * output leaves in one hcan_send_many: one datagram on a batched port).
 * The application is a small ops table (sn_app_t) and is handed time.
 *
 * When a received frame reaches the application, and with what time stamp
 * (the one rule of every node):
 *   lockstep  - the frames that arrive on the port between two SIM_TICKs are
 *               held and handed to on_frame, in arrival order, when the next
 *               SIM_TICK(k, tick_us) arrives, each stamped with that tick's
 *               sim time k * tick_us; then on_tick runs for the same time.
 *               What the app sends meanwhile (sn_send) leaves in the tick's
 *               one batch, before SIM_ACK, and counts in its frames_sent.
 *               (The plant sends a tick's frames before its TICK, so this is
 *               "everything queued up to the TICK, then the work due at t".)
 *   realtime  - each frame is handed to on_frame as it arrives, stamped with
 *               CLOCK_MONOTONIC since the node started (us); on_tick runs
 *               every period_ticks * SN_REALTIME_TICK_US of the same clock.
 * Simulation frames the runtime consumes (SIM_TICK, SIM_STOP) or that are
 * not for a node (SIM_HELLO, SIM_ACK) never reach the application; every
 * other frame (I/O frames such as JOINT_SENSE, application traffic) does.
 * An application with its own clock may ignore the stamp (joint_ctrl's
 * jc_on_frame acts at its last control step).
 *
 * Application options parse with hil_cli's cli_opt_long/cli_opt_double.
 * Common options (every node, see sn_print_common_usage): --bus CHANNEL
 * (alias --channel), --realtime, --hello-ms MS, --idle-timeout-s S,
 * --watch-pid PID, --sim-secret HEX, --verbose, --help.
 * Run id (docs/architecture.md "Run id"): SIM_HELLO carries the secret of
 * --sim-secret HEX or env HIL_SIM_SECRET (0..ffff; the orchestrator hands it); the first
 * SIM_WELCOME echoing it gives the run id; a TICK must carry tick_us XOR it
 * (the tick_us of the first TICK, ticks increasing), a STOP the run id, the
 * ACK tick XOR it. Anything else on the port that is a lockstep frame is
 * foreign: dropped and counted. Without HIL_SIM_SECRET a node takes TICKs
 * before any WELCOME (run id 0: hand-made test harnesses).
 * Exit codes: 0 on SIM_STOP, 2 bad option, 3 bus error / plant gone /
 * watched process gone, 5 on SIM_STOP after foreign frames, 130 on
 * SIGINT/SIGTERM.
 */
#ifndef SIM_NODE_H
#define SIM_NODE_H

#include <getopt.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>

#include "hal.h"
#include "hil_cli.h"

#define SN_EXIT_STOP 0      /* SIM_STOP received */
#define SN_EXIT_USAGE CLI_EXIT_USAGE /* bad option */
#define SN_EXIT_GONE 3      /* bus error, plant silent, watched process gone */
#define SN_EXIT_INTEGRITY 5 /* SIM_STOP after foreign lockstep frames were dropped */
#define SN_EXIT_SIGNAL 130  /* SIGINT/SIGTERM */

#define SN_PROTO_VERSION 2        /* SIM_HELLO.proto_version: 2 = run id + secret */
#define SN_REALTIME_TICK_US 1000u /* realtime: one tick of the node's period */
#define SN_OPT_APP 256            /* application option values start here */
#define SN_MAX_OUT 64             /* frames per tick before an early flush */

/** The joint nodes' default port (a run gives every node its own --bus). */
#define SN_JOINT_DEFAULT_CHANNEL "udp_multicast:239.74.163.2?port=43114"

typedef struct sn_node sn_node_t;

/** The common options, as parsed (read-only for the application). */
typedef struct sn_config {
    const char *channel;     /* --bus / --channel */
    bool realtime;           /* --realtime */
    int verbose;             /* --verbose, counted */
    double hello_ms;         /* --hello-ms, SIM_HELLO repeat (default 50) */
    double idle_timeout_s;   /* --idle-timeout-s: no frame for S wall s -> exit 3; 0 never */
    long watch_pid;          /* --watch-pid: exit 3 once it is gone; 0 none */
} sn_config_t;

/** What SIM_HELLO says; filled by the application's init. */
typedef struct sn_identity {
    uint8_t node_id;
    uint8_t node_kind;       /* HIL_DBC_SIM_HELLO_NODE_KIND_*_CHOICE (the DBC's values) */
    uint16_t period_ticks;   /* >= 1 */
} sn_identity_t;

/** One step handed to on_tick. */
typedef struct sn_tick {
    uint32_t tick;       /* lockstep: SIM_TICK.tick; realtime: steps so far */
    uint32_t tick_us;    /* lockstep: SIM_TICK.tick_us; realtime: SN_REALTIME_TICK_US */
    uint64_t now_us;     /* tick * tick_us (lockstep); monotonic since start (realtime) */
    uint32_t period_us;  /* period_ticks * tick_us: the nominal time one step covers */
    bool first;          /* the node's first step */
} sn_tick_t;

typedef struct sn_app {
    const char *prog;        /* program name in messages */
    const char *synopsis;    /* usage line after the program name: the app's options */
    const char *help;        /* description and the app's options, for --help */
    const struct option *options; /* app's long options (val >= SN_OPT_APP), {0} ended; or NULL */
    /** One app option (val, optarg). 0, or an exit code after a message. */
    int (*parse_option)(void *app, int val, const char *arg);
    const char *default_channel;  /* NULL: --bus is required */
    double default_idle_timeout_s;
    /** After options, with the bus open: set up and say who the node is.
     *  0 or an exit code after a message. */
    int (*init)(void *app, sn_node_t *node, const sn_config_t *cfg, sn_identity_t *id);
    /** A received frame (see the rule above); NULL: the app takes none. */
    void (*on_frame)(void *app, const hal_can_frame_t *frame, uint64_t now_us);
    /** The work due at t->now_us; frames go out with sn_send. Returns
     *  SIM_ACK.next_tick_delta (0: the period). */
    uint16_t (*on_tick)(void *app, const sn_tick_t *t);
    /** At exit (may be NULL). */
    void (*fini)(void *app);
} sn_app_t;

/** Run the node: parse argv, open the bus, loop until SIM_STOP, a signal or
 *  an error. Returns the exit code for main. */
int sn_main(const sn_app_t *app, void *ctx, int argc, char **argv);

/** Send a frame from the application. Lockstep: queued and sent with the
 *  tick's SIM_ACK (counted in its frames_sent); realtime: sent now. 0 or a
 *  negative errno. */
int sn_send(sn_node_t *node, const hal_can_frame_t *frame);

/** The common options' --help text (sn_main prints it after app->help). */
void sn_print_common_usage(FILE *f, const sn_app_t *app);

#endif /* SIM_NODE_H */
