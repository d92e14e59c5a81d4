/*
 * sim_node.c - the sim node runtime; the rules are in sim_node.h.
 */
#include "sim_node.h"

#include <errno.h>
#include <inttypes.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>

#include "hcan.h"
#include "hil_cli.h"
#include "hil_dbc.h"

#define SN_MAX_PENDING 512          /* lockstep: frames held for one TICK */
#define SN_MAX_OPTIONS 32           /* common + application long options */
#define SN_WATCH_EVERY_US 200000u   /* --watch-pid check interval */
#define SN_WAIT_STARTED_US 100000   /* receive wait once ticked (idle checks) */
#define SN_STALL_US 100000u         /* realtime: this late, skip instead of burst */
#define SN_LATE_BIN_US 10u          /* realtime lateness histogram bin */
#define SN_LATE_BINS 1000
#define SN_PID_MAX 4194304L         /* Linux PID_MAX_LIMIT */
#define SN_SECRET_ENV "HIL_SIM_SECRET" /* the participant's SIM_HELLO.secret (hex) */
#define SN_SECRET_MAX 0xFFFFu
#define SN_TICK_US_MIN 10u          /* the plant's --tick-us range */
#define SN_TICK_US_MAX 1000000u

enum {
    SN_OPT_BUS = 1,
    SN_OPT_REALTIME,
    SN_OPT_HELLO_MS,
    SN_OPT_IDLE_S,
    SN_OPT_WATCH_PID,
    SN_OPT_VERBOSE,
    SN_OPT_HELP,
    SN_OPT_SECRET,
};

struct sn_node {
    const sn_app_t *app;
    void *ctx;
    sn_config_t cfg;
    sn_identity_t id;
    hcan_t *bus;
    bool queue;              /* lockstep: app frames wait for the tick's batch */
    int n_out;
    uint32_t frames_sent;    /* app frames of the current tick (SIM_ACK.frames_sent) */
    uint64_t next_watch_us;
    hal_can_frame_t out[SN_MAX_OUT + 1]; /* + the SIM_ACK */
    hal_can_frame_t pending[SN_MAX_PENDING];
    int n_pending;
    uint64_t dropped;
    /* run authentication (docs/architecture.md "Run id") */
    uint16_t secret;         /* HIL_SIM_SECRET; 0 without */
    bool has_secret;         /* set: no TICK counts before a WELCOME echoing it */
    bool welcomed;
    uint32_t run_id;         /* from SIM_WELCOME; 0 before (an unauthenticated harness) */
    uint32_t tick_us;        /* fixed by the first TICK */
    uint32_t last_tick;
    uint64_t foreign;        /* SIM frames of another run, a forger, or not for a node */
    uint64_t plant_src;      /* sender of the WELCOME (udp_multicast; 0: any) */
    /* realtime lateness of each step against its schedule */
    uint64_t late_hist[SN_LATE_BINS + 1];
    uint64_t late_max_us, rt_steps, rt_skipped;
};

static volatile sig_atomic_t sn_stop_sig;

static void sn_on_signal(int sig) { sn_stop_sig = sig; }

/* ---- output ---------------------------------------------------------------- */

static int sn_flush(sn_node_t *n)
{
    int rc = 0;
    if (n->n_out > 0) rc = hcan_send_many(n->bus, n->out, n->n_out);
    n->n_out = 0;
    return rc < 0 ? rc : 0;
}

/* Queue a frame for the tick's batch (one slot is kept for the SIM_ACK). */
static void sn_push(sn_node_t *n, const hal_can_frame_t *f)
{
    if (n->n_out == SN_MAX_OUT) (void)sn_flush(n);
    n->out[n->n_out++] = *f;
}

int sn_send(sn_node_t *n, const hal_can_frame_t *f)
{
    int rc = 0;
    if (n->queue) {
        sn_push(n, f);
    } else {
        rc = hcan_send(n->bus, f);
    }
    if (rc == 0) n->frames_sent++;
    return rc;
}

static void sn_push_sim(sn_node_t *n, uint32_t id, const uint8_t *d, int len)
{
    if (len <= 0) return;
    hal_can_frame_t f = {.id = id | HAL_CAN_EFF_FLAG, .dlc = (uint8_t)len};
    memcpy(f.data, d, (size_t)len);
    n->out[n->n_out++] = f;
}

static int sn_send_hello(sn_node_t *n)
{
    struct hil_dbc_sim_hello_t h = {.node_id = n->id.node_id, .node_kind = n->id.node_kind,
                                    .period_ticks = n->id.period_ticks,
                                    .proto_version = SN_PROTO_VERSION, .secret = n->secret};
    uint8_t d[HIL_DBC_SIM_HELLO_LENGTH];
    (void)sn_flush(n);
    sn_push_sim(n, HIL_DBC_SIM_HELLO_FRAME_ID, d, hil_dbc_sim_hello_pack(d, &h, sizeof d));
    return sn_flush(n);
}

/* ---- process --------------------------------------------------------------- */

/* --watch-pid: true once the watched process (the orchestrator) is gone. */
static bool sn_watched_gone(sn_node_t *n, uint64_t now_us)
{
    if (n->cfg.watch_pid <= 0 || now_us < n->next_watch_us) return false;
    n->next_watch_us = now_us + SN_WATCH_EVERY_US;
    if (kill((pid_t)n->cfg.watch_pid, 0) < 0 && errno == ESRCH) {
        fprintf(stderr, "%s: watched process %ld is gone, exiting\n", n->app->prog,
                n->cfg.watch_pid);
        return true;
    }
    return false;
}

static bool sn_is_sim(const hal_can_frame_t *f, uint32_t id)
{
    return (f->id & HAL_CAN_EFF_FLAG) && (f->id & HAL_CAN_EFF_MASK) == id;
}

static int sn_bus_error(const sn_node_t *n, const char *what, int rc)
{
    if (rc == -EPIPE) { /* hcan's shm port: the plant that made it is gone */
        fprintf(stderr, "%s: error: bus %s: the plant is gone (its port closed)\n", n->app->prog, what);
        return SN_EXIT_GONE;
    }
    fprintf(stderr, "%s: error: bus %s: %s\n", n->app->prog, what, strerror(-rc));
    return SN_EXIT_GONE;
}

/* ---- lockstep -------------------------------------------------------------- */

/* SIM_TICK: the held frames at the tick's time, the work, then the batch
 * with the SIM_ACK. 0 or an exit code. */
static int sn_lockstep_tick(sn_node_t *n, const struct hil_dbc_sim_tick_t *t, bool first)
{
    const uint64_t now_us = (uint64_t)t->tick * t->tick_us; /* t->tick_us: checked, plain */
    for (int i = 0; i < n->n_pending && n->app->on_frame; i++)
        n->app->on_frame(n->ctx, &n->pending[i], now_us);
    n->n_pending = 0;
    const sn_tick_t st = {.tick = t->tick, .tick_us = t->tick_us, .now_us = now_us,
                          .period_us = (uint32_t)n->id.period_ticks * t->tick_us,
                          .first = first};
    uint16_t delta = n->app->on_tick(n->ctx, &st);
    struct hil_dbc_sim_ack_t a = {
        .tick = t->tick ^ n->run_id, /* SIM_ACK.tick carries tick XOR the run id */
        .frames_sent = (uint16_t)(n->frames_sent > UINT16_MAX ? UINT16_MAX : n->frames_sent),
        .next_tick_delta = delta};
    uint8_t d[HIL_DBC_SIM_ACK_LENGTH];
    sn_push_sim(n, HIL_DBC_SIM_ACK_FRAME_ID, d, hil_dbc_sim_ack_pack(d, &a, sizeof d));
    n->frames_sent = 0;
    int rc = sn_flush(n);
    return rc < 0 ? sn_bus_error(n, "send", rc) : 0;
}

/* A SIM frame that fails the run's checks: dropped, counted, said once. */
static void sn_foreign(sn_node_t *n, const char *why)
{
    if (n->foreign++ == 0)
        fprintf(stderr, "%s: warning: dropped a foreign lockstep frame (%s)\n", n->app->prog, why);
}

/* SIM_WELCOME: the first that echoes our secret gives the run id. */
static void sn_welcome(sn_node_t *n, const hal_can_frame_t *f)
{
    struct hil_dbc_sim_welcome_t w;
    if (hil_dbc_sim_welcome_unpack(&w, f->data, f->dlc) != 0 || w.secret != n->secret ||
        w.run_id == 0) {
        sn_foreign(n, "SIM_WELCOME without this node's secret");
    } else if (!n->welcomed) {
        n->welcomed = true;
        n->run_id = w.run_id;
        n->plant_src = hcan_last_source(n->bus); /* from now on only the plant counts */
    } else if (w.run_id != n->run_id) {
        sn_foreign(n, "SIM_WELCOME of another run");
    } /* else: the answer to a repeated HELLO */
}

/* SIM_TICK: true when it is this run's next tick; t->tick_us made plain. */
static bool sn_tick_ok(sn_node_t *n, struct hil_dbc_sim_tick_t *t, bool started)
{
    if (n->has_secret && !n->welcomed) {
        sn_foreign(n, "SIM_TICK before SIM_WELCOME");
        return false;
    }
    const uint32_t tick_us = t->tick_us ^ n->run_id;
    if (!started ? (tick_us < SN_TICK_US_MIN || tick_us > SN_TICK_US_MAX)
                 : (tick_us != n->tick_us || t->tick <= n->last_tick)) {
        sn_foreign(n, "SIM_TICK of another run or out of order");
        return false;
    }
    n->tick_us = tick_us;
    n->last_tick = t->tick;
    t->tick_us = tick_us;
    return true;
}

/* SIM_STOP: this run's (DLC 1, no run id: an unauthenticated harness's). */
static bool sn_stop_ok(sn_node_t *n, const hal_can_frame_t *f)
{
    struct hil_dbc_sim_stop_t m = {0};
    if (f->dlc >= HIL_DBC_SIM_STOP_LENGTH) (void)hil_dbc_sim_stop_unpack(&m, f->data, f->dlc);
    if (f->dlc < 1 || m.run_id != n->run_id) {
        sn_foreign(n, "SIM_STOP of another run");
        return false;
    }
    return true;
}

/* End on SIM_STOP: 0, or SN_EXIT_INTEGRITY when foreign frames were dropped. */
static int sn_stop_exit(const sn_node_t *n)
{
    if (n->foreign == 0) return SN_EXIT_STOP;
    fprintf(stderr, "%s: integrity: %" PRIu64 " foreign lockstep frames dropped\n", n->app->prog,
            n->foreign);
    return SN_EXIT_INTEGRITY;
}

static int sn_run_lockstep(sn_node_t *n)
{
    bool started = false;
    uint64_t next_hello = 0, last_rx = cli_now_us();
    hal_can_frame_t f;
    n->queue = true;
    while (!sn_stop_sig) {
        uint64_t now = cli_now_us();
        if (sn_watched_gone(n, now)) return SN_EXIT_GONE;
        if (!started && now >= next_hello) {
            int rc = sn_send_hello(n);
            if (rc < 0) return sn_bus_error(n, "send", rc);
            next_hello = now + (uint64_t)(n->cfg.hello_ms * 1000.0);
        }
        int64_t wait = started ? SN_WAIT_STARTED_US
                               : (int64_t)(next_hello > now ? next_hello - now : 0);
        int rc = hcan_recv(n->bus, &f, wait);
        if (rc < 0 && rc != -EINTR) return sn_bus_error(n, "receive", rc);
        if (rc <= 0) {
            if (n->cfg.idle_timeout_s > 0 &&
                (double)(cli_now_us() - last_rx) > n->cfg.idle_timeout_s * 1e6) {
                fprintf(stderr, "%s: error: no frame from the plant for %.1f s\n", n->app->prog,
                        n->cfg.idle_timeout_s);
                return SN_EXIT_GONE;
            }
            continue;
        }
        last_rx = cli_now_us();
        if (n->plant_src != 0 && hcan_last_source(n->bus) != n->plant_src) {
            sn_foreign(n, "a frame from another sender than the plant");
            continue;
        }
        if (sn_is_sim(&f, HIL_DBC_SIM_STOP_FRAME_ID)) {
            if (sn_stop_ok(n, &f)) return sn_stop_exit(n);
            continue;
        }
        if (sn_is_sim(&f, HIL_DBC_SIM_WELCOME_FRAME_ID)) {
            sn_welcome(n, &f);
            continue;
        }
        if (sn_is_sim(&f, HIL_DBC_SIM_TICK_FRAME_ID)) {
            struct hil_dbc_sim_tick_t t;
            if (hil_dbc_sim_tick_unpack(&t, f.data, f.dlc) != 0 || !sn_tick_ok(n, &t, started)) {
                if (f.dlc < HIL_DBC_SIM_TICK_LENGTH) sn_foreign(n, "short SIM_TICK");
                continue;
            }
            rc = sn_lockstep_tick(n, &t, !started);
            if (rc != 0) return rc;
            started = true;
            continue;
        }
        if (sn_is_sim(&f, HIL_DBC_SIM_ACK_FRAME_ID) || sn_is_sim(&f, HIL_DBC_SIM_HELLO_FRAME_ID) ||
            sn_is_sim(&f, HIL_DBC_SIM_END_REQ_FRAME_ID)) {
            sn_foreign(n, "a node's lockstep frame on this node's port");
            continue;
        }
        if (n->n_pending < SN_MAX_PENDING) {
            n->pending[n->n_pending++] = f;
        } else if (n->dropped++ == 0) {
            fprintf(stderr, "%s: warning: more than %d frames in one tick, dropping\n",
                    n->app->prog, SN_MAX_PENDING);
        }
    }
    return SN_EXIT_SIGNAL;
}

/* ---- realtime -------------------------------------------------------------- */

static double sn_late_pct(const sn_node_t *n, double q)
{
    uint64_t want = (uint64_t)(q * (double)n->rt_steps), acc = 0;
    for (int k = 0; k <= SN_LATE_BINS; k++) {
        acc += n->late_hist[k];
        if (acc > want) return k * (double)SN_LATE_BIN_US;
    }
    return SN_LATE_BINS * (double)SN_LATE_BIN_US;
}

static void sn_realtime_summary(const sn_node_t *n)
{
    if (!n->rt_steps) return;
    fprintf(stderr,
            "%s: realtime: %llu ticks, lateness median %.0f us, p99 %.0f us, max %llu us, "
            "%llu ticks skipped\n",
            n->app->prog, (unsigned long long)n->rt_steps, sn_late_pct(n, 0.5),
            sn_late_pct(n, 0.99), (unsigned long long)n->late_max_us,
            (unsigned long long)n->rt_skipped);
}

static int sn_run_realtime(sn_node_t *n)
{
    (void)prctl(PR_SET_TIMERSLACK, 1000UL); /* 1 us: wake on time, not 50 us late */
    const uint32_t period_us = (uint32_t)n->id.period_ticks * SN_REALTIME_TICK_US;
    uint64_t t0 = cli_now_us(), next = t0;
    hal_can_frame_t f;
    int rc = SN_EXIT_SIGNAL;
    n->queue = false;
    while (!sn_stop_sig) {
        uint64_t now = cli_now_us();
        if (sn_watched_gone(n, now)) {
            rc = SN_EXIT_GONE;
            break;
        }
        if (now >= next) {
            uint64_t late = now - next;
            n->late_hist[late / SN_LATE_BIN_US < SN_LATE_BINS ? late / SN_LATE_BIN_US
                                                              : SN_LATE_BINS]++;
            if (late > n->late_max_us) n->late_max_us = late;
            const sn_tick_t st = {.tick = (uint32_t)n->rt_steps, .tick_us = SN_REALTIME_TICK_US,
                                  .now_us = now - t0, .period_us = period_us,
                                  .first = n->rt_steps == 0};
            n->rt_steps++;
            (void)n->app->on_tick(n->ctx, &st); /* no ACK: next_tick_delta unused */
            n->frames_sent = 0;
            next += period_us;
            if (now > next + SN_STALL_US) { /* stalled: don't burst */
                n->rt_skipped += (now - next) / period_us;
                next = now + period_us;
            }
            continue;
        }
        int r = hcan_recv(n->bus, &f, (int64_t)(next - now));
        if (r < 0 && r != -EINTR) {
            rc = sn_bus_error(n, "receive", r);
            break;
        }
        if (r == 1) {
            if (sn_is_sim(&f, HIL_DBC_SIM_STOP_FRAME_ID)) {
                /* realtime has no HELLO/WELCOME: its STOP is not authenticated */
                rc = SN_EXIT_STOP;
                break;
            }
            if (sn_is_sim(&f, HIL_DBC_SIM_TICK_FRAME_ID) ||
                sn_is_sim(&f, HIL_DBC_SIM_ACK_FRAME_ID) || sn_is_sim(&f, HIL_DBC_SIM_HELLO_FRAME_ID))
                continue;
            if (n->app->on_frame) n->app->on_frame(n->ctx, &f, cli_now_us() - t0);
        }
    }
    sn_realtime_summary(n);
    return rc;
}

/* ---- options --------------------------------------------------------------- */

void sn_print_common_usage(FILE *f, const sn_app_t *app)
{
    fprintf(f,
            "common options (every sim node, docs/architecture.md \"Lockstep protocol\"):\n"
            "  --bus CHANNEL         the node's own port, e.g. udp_multicast:239.74.163.2?port=43114\n"
            "                        or socketcan:vcan1 (alias --channel)\n"
            "                        (%s%s)\n"
            "  --realtime            step on CLOCK_MONOTONIC, no SIM_HELLO/TICK/ACK\n"
            "                        (default: lockstep, time from SIM_TICK)\n"
            "  --hello-ms MS         SIM_HELLO repeat interval until the first TICK, wall ms\n"
            "                        (default 50)\n"
            "  --idle-timeout-s S    lockstep: exit 3 when no frame arrives for S wall seconds\n"
            "                        (default %g; 0 = never)\n"
            "  --watch-pid PID       exit 3 when process PID is gone (checked every 200 ms;\n"
            "                        default: not watched)\n"
            "  --sim-secret HEX      the run's secret for this node (0..ffff; default env\n"
            "                        HIL_SIM_SECRET): SIM_HELLO carries it, the plant's\n"
            "                        SIM_WELCOME must echo it (docs/architecture.md \"Run id\")\n"
            "  --verbose             print what the node does on stderr\n"
            "  --help                this text\n"
            "\n"
            "Lockstep: frames that arrive between two SIM_TICKs reach the application in\n"
            "arrival order when the next TICK arrives, stamped with its sim time; then the\n"
            "tick's work runs and its frames leave in one batch ending with SIM_ACK.\n"
            "Realtime: frames reach it as they arrive, stamped with the node's clock.\n"
            "\n"
            "exit: 0 on SIM_STOP, 2 bad option, 3 bus error / plant or watched process gone,\n"
            "5 on SIM_STOP after foreign lockstep frames were dropped, 130 on signal.\n",
            app->default_channel ? "default " : "required",
            app->default_channel ? app->default_channel : "", app->default_idle_timeout_s);
}

static void sn_usage(FILE *f, const sn_app_t *app)
{
    fprintf(f, "usage: %s %s\n", app->prog, app->synopsis);
    fprintf(f, "%*s [--bus CHANNEL] [--realtime] [--hello-ms MS] [--idle-timeout-s S]\n"
               "%*s [--watch-pid PID] [--verbose]\n\n",
            (int)strlen(app->prog) + 7, "", (int)strlen(app->prog) + 7, "");
    fputs(app->help, f);
    fputc('\n', f);
    sn_print_common_usage(f, app);
}

/* The participant's SIM_HELLO.secret, hex 0..ffff. 0 or an exit code. */
static int sn_set_secret(sn_node_t *n, const char *what, const char *arg)
{
    long v = 0;
    if (cli_parse_long(arg, 16, 0, SN_SECRET_MAX, &v) != 0)
        return cli_error("%s '%s': want a hex number 0..ffff", what, arg);
    n->secret = (uint16_t)v;
    n->has_secret = true;
    return 0;
}

/* Parse argv into n->cfg and the application; -1 to go on, else an exit code. */
static int sn_parse(sn_node_t *n, int argc, char **argv)
{
    static const struct option common[] = {
        {"bus", required_argument, 0, SN_OPT_BUS},
        {"channel", required_argument, 0, SN_OPT_BUS},
        {"realtime", no_argument, 0, SN_OPT_REALTIME},
        {"hello-ms", required_argument, 0, SN_OPT_HELLO_MS},
        {"idle-timeout-s", required_argument, 0, SN_OPT_IDLE_S},
        {"watch-pid", required_argument, 0, SN_OPT_WATCH_PID},
        {"verbose", no_argument, 0, SN_OPT_VERBOSE},
        {"help", no_argument, 0, SN_OPT_HELP},
        {"sim-secret", required_argument, 0, SN_OPT_SECRET},
    };
    const int n_common = (int)(sizeof common / sizeof common[0]);
    static struct option all[SN_MAX_OPTIONS + 1];
    const sn_app_t *app = n->app;
    int k = 0;
    for (; k < n_common; k++) all[k] = common[k];
    for (const struct option *o = app->options; o && o->name; o++) {
        if (k == SN_MAX_OPTIONS) return cli_error("too many options (internal)");
        all[k++] = *o;
    }
    all[k] = (struct option){0, 0, 0, 0};

    n->cfg = (sn_config_t){.channel = app->default_channel, .hello_ms = 50,
                           .idle_timeout_s = app->default_idle_timeout_s};
    int c;
    opterr = 0;
    while ((c = getopt_long(argc, argv, ":h", all, NULL)) != -1) {
        int e = 0;
        long v = 0;
        switch (c) {
        case SN_OPT_BUS: n->cfg.channel = optarg; break;
        case SN_OPT_REALTIME: n->cfg.realtime = true; break;
        case SN_OPT_HELLO_MS:
            e = cli_opt_double("--hello-ms", optarg, 1, 10000, &n->cfg.hello_ms);
            break;
        case SN_OPT_IDLE_S:
            e = cli_opt_double("--idle-timeout-s", optarg, 0, 1e6, &n->cfg.idle_timeout_s);
            break;
        case SN_OPT_WATCH_PID:
            e = cli_opt_long("--watch-pid", optarg, 1, SN_PID_MAX, &v);
            n->cfg.watch_pid = v;
            break;
        case SN_OPT_VERBOSE: n->cfg.verbose++; break;
        case SN_OPT_SECRET: e = sn_set_secret(n, "--sim-secret", optarg); break;
        case 'h':
        case SN_OPT_HELP: sn_usage(stdout, app); return 0;
        case ':': return cli_error("option %s needs a value", argv[optind - 1]);
        case '?': return cli_error("unknown option '%s' (see --help)", argv[optind - 1]);
        default:
            e = app->parse_option ? app->parse_option(n->ctx, c, optarg)
                                  : cli_error("unknown option '%s' (see --help)", argv[optind - 1]);
            break;
        }
        if (e) return e;
    }
    if (optind < argc) return cli_error("unexpected argument '%s' (see --help)", argv[optind]);
    if (!n->cfg.channel) return cli_error("--bus is required (see --help)");
    return -1;
}

int sn_main(const sn_app_t *app, void *ctx, int argc, char **argv)
{
    static sn_node_t node;
    sn_node_t *n = &node;
    n->app = app;
    n->ctx = ctx;
    cli_set_prog(app->prog);
    int rc = sn_parse(n, argc, argv);
    if (rc >= 0) return rc;

    const char *sec = getenv(SN_SECRET_ENV);
    if (!n->has_secret && sec != NULL && *sec != '\0' &&
        (rc = sn_set_secret(n, SN_SECRET_ENV, sec)) != 0)
        return rc;
    const char *err = NULL;
    rc = hcan_open(&n->bus, n->cfg.channel, &err);
    if (rc != 0) return cli_error("--bus %s: %s", n->cfg.channel, err ? err : strerror(-rc));
    n->id = (sn_identity_t){.period_ticks = 1};
    rc = app->init(ctx, n, &n->cfg, &n->id);
    if (rc == 0 && n->id.period_ticks == 0) rc = cli_error("period must be >= 1 tick");
    if (rc != 0) {
        hcan_close(n->bus);
        return rc;
    }
    if (n->cfg.verbose)
        fprintf(stderr, "%s: node %u (kind %u, period %u) on %s, %s\n", app->prog,
                (unsigned)n->id.node_id, (unsigned)n->id.node_kind, (unsigned)n->id.period_ticks,
                n->cfg.channel, n->cfg.realtime ? "realtime" : "lockstep");

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = sn_on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    rc = n->cfg.realtime ? sn_run_realtime(n) : sn_run_lockstep(n);
    if (app->fini) app->fini(ctx);
    hcan_close(n->bus);
    return rc;
}
