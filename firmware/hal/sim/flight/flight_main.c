/*
 * flight_main.c - build/bin/flight_ctrl: the flight controller application
 * (firmware/flight_ctrl) as a Linux process on the sim HAL.
 *
 * Lockstep (default, docs/architecture.md): SIM_HELLO(node, kind 2,
 * period 10) until the first SIM_TICK; frames that arrive before TICK k are
 * handed to the app at sim time k*tick_us, then the 0.01 s step runs and
 * its frames go out in one batch followed by SIM_ACK. --realtime: the step
 * runs every 10 ms of CLOCK_MONOTONIC and frames are handed over as they
 * arrive. Options: flight_ctrl --help; docs/helicopter.md.
 */
#include <errno.h>
#include <getopt.h>
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "fc_app.h"
#include "hcan.h"
#include "hil_dbc.h"

#define PROG "flight_ctrl"
#define KIND_FLIGHT 2
#define PROTO_VERSION 1
#define MAX_PENDING 512
#define MAX_TX 64

typedef struct sim {
    hcan_t *bus;
    hal_can_frame_t tx[MAX_TX];
    int n_tx;
    bool batch;          /* lockstep: collect the app's frames, send with the ACK */
    uint32_t frames_sent;
    int node_id;
    uint32_t period_ticks;
    bool verbose;
} sim_t;

static volatile sig_atomic_t g_stop;
static void on_signal(int sig) { g_stop = sig; }

static int fail(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs(PROG ": error: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    return 2;
}

static int flush_tx(sim_t *s)
{
    int rc = 0;
    if (s->n_tx > 0) rc = hcan_send_many(s->bus, s->tx, s->n_tx);
    s->n_tx = 0;
    return rc < 0 ? rc : 0;
}

static int op_can_send(void *ctx, const hal_can_frame_t *f)
{
    sim_t *s = ctx;
    s->frames_sent++;
    if (!s->batch) return hcan_send(s->bus, f);
    if (s->n_tx == MAX_TX) (void)flush_tx(s);
    s->tx[s->n_tx++] = *f;
    return 0;
}

static const hal_ops_t sim_ops = { .can_send = op_can_send };

static void push_sim(sim_t *s, uint32_t id, const uint8_t *d, uint8_t dlc)
{
    hal_can_frame_t f = { .id = id | HAL_CAN_EFF_FLAG, .dlc = dlc };
    memcpy(f.data, d, dlc);
    if (s->n_tx == MAX_TX) (void)flush_tx(s);
    s->tx[s->n_tx++] = f;
}

static void send_hello(sim_t *s)
{
    struct hil_dbc_sim_hello_t h = { .node_id = (uint8_t)s->node_id, .node_kind = KIND_FLIGHT,
                                     .period_ticks = (uint16_t)s->period_ticks, .proto_version = PROTO_VERSION };
    uint8_t d[8];
    int n = hil_dbc_sim_hello_pack(d, &h, sizeof d);
    if (n > 0) { push_sim(s, HIL_DBC_SIM_HELLO_FRAME_ID, d, (uint8_t)n); (void)flush_tx(s); }
}

static uint64_t mono_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

static bool is_sim(const hal_can_frame_t *f, uint32_t id)
{
    return (f->id & HAL_CAN_EFF_FLAG) && (f->id & HAL_CAN_EFF_MASK) == id;
}

static int run_lockstep(sim_t *s, fc_app_t *app, double hello_ms, double idle_s)
{
    static hal_can_frame_t pending[MAX_PENDING];
    int n_pending = 0;
    bool started = false;
    uint64_t next_hello = 0, last_rx = mono_us(), dropped = 0;
    hal_can_frame_t f;
    s->batch = true;
    while (!g_stop) {
        uint64_t now = mono_us();
        if (!started && now >= next_hello) {
            send_hello(s);
            next_hello = now + (uint64_t)(hello_ms * 1000.0);
        }
        int64_t wait = started ? 100000 : (int64_t)(next_hello > now ? next_hello - now : 0);
        int rc = hcan_recv(s->bus, &f, wait);
        if (rc < 0 && rc != -EINTR) return fail("bus receive: %s", strerror(-rc)), 3;
        if (rc <= 0) {
            if (idle_s > 0 && (double)(mono_us() - last_rx) > idle_s * 1e6) {
                fprintf(stderr, PROG ": error: no frame from the plant for %.1f s\n", idle_s);
                return 3;
            }
            continue;
        }
        last_rx = mono_us();
        if (is_sim(&f, HIL_DBC_SIM_STOP_FRAME_ID)) return 0;
        if (is_sim(&f, HIL_DBC_SIM_TICK_FRAME_ID)) {
            struct hil_dbc_sim_tick_t t;
            if (hil_dbc_sim_tick_unpack(&t, f.data, f.dlc) != 0) continue;
            if (!started) app->prm.step_us = s->period_ticks * t.tick_us; /* control dt = period */
            started = true;
            uint64_t now_us = (uint64_t)t.tick * t.tick_us;
            for (int i = 0; i < n_pending; i++) fc_app_rx(app, &pending[i], now_us);
            n_pending = 0;
            fc_app_step(app, now_us);
            struct hil_dbc_sim_ack_t a = { .tick = t.tick,
                                           .frames_sent = (uint16_t)(s->frames_sent > 65535 ? 65535 : s->frames_sent),
                                           .next_tick_delta = 0 };
            uint8_t d[8];
            int n = hil_dbc_sim_ack_pack(d, &a, sizeof d);
            if (n > 0) push_sim(s, HIL_DBC_SIM_ACK_FRAME_ID, d, (uint8_t)n);
            if (flush_tx(s) < 0) return fail("bus send failed"), 3;
            s->frames_sent = 0;
            continue;
        }
        if (is_sim(&f, HIL_DBC_SIM_ACK_FRAME_ID) || is_sim(&f, HIL_DBC_SIM_HELLO_FRAME_ID)) continue;
        if (n_pending < MAX_PENDING) pending[n_pending++] = f;
        else if (dropped++ == 0) fprintf(stderr, PROG ": warning: more than %d frames in one tick, dropping\n", MAX_PENDING);
    }
    return 130;
}

static int run_realtime(sim_t *s, fc_app_t *app)
{
    const uint64_t period_us = 10000;
    uint64_t t0 = mono_us(), next = t0, worst_late = 0, steps = 0;
    hal_can_frame_t f;
    s->batch = false;
    while (!g_stop) {
        uint64_t now = mono_us();
        if (now >= next) {
            if (now - next > worst_late) worst_late = now - next;
            fc_app_step(app, now - t0);
            steps++;
            next += period_us;
            if (now > next + 100000) next = now + period_us; /* stalled: don't burst */
            continue;
        }
        int rc = hcan_recv(s->bus, &f, (int64_t)(next - now));
        if (rc < 0 && rc != -EINTR) return fail("bus receive: %s", strerror(-rc)), 3;
        if (rc == 1) {
            if (is_sim(&f, HIL_DBC_SIM_STOP_FRAME_ID)) break;
            fc_app_rx(app, &f, mono_us() - t0);
        }
    }
    if (s->verbose) fprintf(stderr, PROG ": %llu steps, worst lateness %llu us\n", (unsigned long long)steps,
                            (unsigned long long)worst_late);
    return g_stop ? 130 : 0;
}

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " PROG " --bus CHANNEL [--realtime] [--node-id N] [--period-ticks N]\n"
            "                   [--link-timeout-s S] [--link-hover-s S] [--sensor-timeout-ms MS]\n"
            "                   [--hello-ms MS] [--idle-timeout-s S] [--verbose]\n"
            "\n"
            "The WITAS helicopter flight controller (firmware/flight_ctrl) on the Linux sim HAL.\n"
            "Receives FCL missions over ISO-TP (id 0x6A0, flow control on 0x6A8), sends FC_EVENT\n"
            "0x1A0, FC_STATUS 0x2A0, heartbeat 0x710 and HELI_ACT every 0.01 s (docs/helicopter.md).\n"
            "\n"
            "  --bus CHANNEL          the node's own port, e.g. udp_multicast:239.74.163.2?port=43114\n"
            "  --realtime             step every 10 ms of CLOCK_MONOTONIC, no SIM_HELLO/TICK/ACK\n"
            "                         (default: lockstep, time from SIM_TICK)\n"
            "  --node-id N            node id in SIM_HELLO (default 16)\n"
            "  --period-ticks N       lockstep period in plant ticks (default 10: 0.01 s at 1 ms)\n"
            "  --link-timeout-s S     no host heartbeat (0x77F) for S: command link lost (default 1)\n"
            "  --link-hover-s S       after link loss and the command: hover S, then land (default 5)\n"
            "  --sensor-timeout-ms MS sensor frame older than MS: sensor lost (default 100)\n"
            "  --hello-ms MS          SIM_HELLO repeat interval, wall ms (default 50)\n"
            "  --idle-timeout-s S     lockstep: exit 3 when no frame arrives for S wall s (default 0: never)\n"
            "  --verbose              print what the node does on stderr\n"
            "  --help                 this text\n"
            "\n"
            "exit: 0 on SIM_STOP, 2 bad option, 3 bus error / plant gone, 130 on signal.\n");
}

static int parse_double(const char *opt, const char *s, double lo, double hi, double *out)
{
    char *end = NULL;
    errno = 0;
    double v = strtod(s, &end);
    if (end == s || *end || errno || !(v >= lo && v <= hi))
        return fail("%s '%s': want a number in %g..%g", opt, s, lo, hi);
    *out = v;
    return 0;
}

int main(int argc, char **argv)
{
    static const struct option lopts[] = {
        { "bus", required_argument, 0, 'b' },        { "realtime", no_argument, 0, 'r' },
        { "node-id", required_argument, 0, 'n' },    { "period-ticks", required_argument, 0, 'p' },
        { "link-timeout-s", required_argument, 0, 'l' }, { "link-hover-s", required_argument, 0, 'o' },
        { "sensor-timeout-ms", required_argument, 0, 's' }, { "hello-ms", required_argument, 0, 'H' },
        { "idle-timeout-s", required_argument, 0, 'I' }, { "verbose", no_argument, 0, 'v' },
        { "help", no_argument, 0, 'h' },             { 0, 0, 0, 0 },
    };
    const char *bus = NULL;
    bool realtime = false, verbose = false;
    double node = FC_NODE_ID, period = 10, link_s = 1, hover_s = 5, sens_ms = 100, hello = 50, idle = 0;
    int c;
    opterr = 0;
    while ((c = getopt_long(argc, argv, ":h", lopts, NULL)) != -1) {
        int e = 0;
        switch (c) {
        case 'b': bus = optarg; break;
        case 'r': realtime = true; break;
        case 'n': e = parse_double("--node-id", optarg, 1, 255, &node); break;
        case 'p': e = parse_double("--period-ticks", optarg, 1, 1000, &period); break;
        case 'l': e = parse_double("--link-timeout-s", optarg, 0.05, 3600, &link_s); break;
        case 'o': e = parse_double("--link-hover-s", optarg, 0, 3600, &hover_s); break;
        case 's': e = parse_double("--sensor-timeout-ms", optarg, 10, 10000, &sens_ms); break;
        case 'H': e = parse_double("--hello-ms", optarg, 1, 10000, &hello); break;
        case 'I': e = parse_double("--idle-timeout-s", optarg, 0, 1e6, &idle); break;
        case 'v': verbose = true; break;
        case 'h': usage(stdout); return 0;
        case ':': return fail("option %s needs a value", argv[optind - 1]);
        default: return fail("unknown option '%s' (see --help)", argv[optind - 1]);
        }
        if (e) return e;
    }
    if (optind < argc) return fail("unexpected argument '%s' (see --help)", argv[optind]);
    if (!bus) return fail("--bus is required (see --help)");
    if (node != (int)node || period != (int)period) return fail("--node-id and --period-ticks take integers");

    static sim_t s;
    static fc_app_t app;
    s.node_id = (int)node;
    s.period_ticks = (uint32_t)period;
    s.verbose = verbose;
    const char *err = NULL;
    int rc = hcan_open(&s.bus, bus, &err);
    if (rc != 0) return fail("--bus %s: %s", bus, err ? err : strerror(-rc));
    if (fc_app_init(&app, &sim_ops, &s) != 0) return fail("init failed");
    app.prm.link_timeout_us = (uint32_t)(link_s * 1e6);
    app.prm.link_hover_us = (uint32_t)(hover_s * 1e6);
    app.prm.sensor_timeout_us = (uint32_t)(sens_ms * 1e3);
    app.prm.step_us = 10000;
    if (verbose) fprintf(stderr, PROG ": node %d on %s, %s\n", s.node_id, bus, realtime ? "realtime" : "lockstep");

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    rc = realtime ? run_realtime(&s, &app) : run_lockstep(&s, &app, hello, idle);
    hcan_close(s.bus);
    return rc;
}
