/*
 * joint_main.c - build/bin/joint_ctrl: one youBot joint controller as a
 * Linux process. The sim HAL: bus port (hcan), time (SIM_TICK in lockstep,
 * CLOCK_MONOTONIC with --realtime), encoder/supply from JOINT_SENSE and
 * JOINT_SUPPLY, the board model running the 50 us current loop inside each
 * 1 ms tick, JOINT_DRIVE back to the plant, the NVM file.
 * Options: joint_ctrl --help; docs/joint_ctrl.md.
 */
#include <errno.h>
#include <getopt.h>
#include <signal.h>
#include <sys/prctl.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hcan.h"
#include "hil_dbc.h"
#include "jbm.h"
#include "jc.h"
#include "nvm_file.h"

#define PROG "joint_ctrl"
#define NVM_SIZE (2u * JC_STORE_SLOT_SIZE)
#define CUR_STEP_US 50
#define KIND_JOINT 1
#define PROTO_VERSION 1

/* Kt per joint, Nm/A (reference section 4: D5, M1). */
static const double kt_default[5] = {0.0335, 0.0335, 0.0335, 0.051, 0.049};

#define OUT_MAX 64

typedef struct sim {
    hcan_t *bus;
    nvm_file_t nvm;
    jbm_t board;
    int joint;
    /* latest sensor frame */
    int32_t enc_ticks;
    uint8_t hall;
    bool enc_fresh;
    bool enc_error;
    int32_t supply_cV;
    int32_t temp_dC;
    bool supply_seen;
    int32_t pwm;
    bool enable;
    unsigned frames_sent;
    /* lockstep: a tick's output (app frames, JOINT_DRIVE, SIM_ACK) goes out
     * with one hcan_send_many (one datagram on a batched port) */
    bool queue;
    int n_out;
    hal_can_frame_t out[OUT_MAX];
    bool ctrl_started;
    uint64_t last_ctrl_us;
    int verbose;
} sim_t;

static volatile sig_atomic_t g_stop;
static long g_watch_pid;
static uint64_t g_next_watch_us;

/* --watch-pid: true once the watched process (the orchestrator) is gone. */
static bool watched_gone(uint64_t now_us)
{
    if (g_watch_pid <= 0 || now_us < g_next_watch_us) return false;
    g_next_watch_us = now_us + 200000;
    if (kill((pid_t)g_watch_pid, 0) < 0 && errno == ESRCH) {
        fprintf(stderr, PROG ": watched process %ld is gone, exiting\n", g_watch_pid);
        return true;
    }
    return false;
}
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

/* ---- hal ops ------------------------------------------------------------ */

static void out_flush(sim_t *s)
{
    if (s->n_out > 0) {
        (void)hcan_send_many(s->bus, s->out, s->n_out);
        s->n_out = 0;
    }
}

static int out_put(sim_t *s, const hal_can_frame_t *f)
{
    if (!s->queue) return hcan_send(s->bus, f);
    if (s->n_out == OUT_MAX) out_flush(s);
    s->out[s->n_out++] = *f;
    return 0;
}

static int op_can_send(void *ctx, const hal_can_frame_t *f)
{
    sim_t *s = ctx;
    int rc = out_put(s, f);
    if (rc == 0) s->frames_sent++;
    return rc;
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

static void send_sim(sim_t *s, uint32_t id, const uint8_t *d, uint8_t dlc)
{
    hal_can_frame_t f = {.id = id | HAL_CAN_EFF_FLAG, .dlc = dlc};
    memcpy(f.data, d, dlc);
    (void)out_put(s, &f);
}

static void send_hello(sim_t *s)
{
    struct hil_dbc_sim_hello_t h = {.node_id = (uint8_t)s->joint, .node_kind = KIND_JOINT,
                                    .period_ticks = 1, .proto_version = PROTO_VERSION};
    uint8_t d[8];
    int n = hil_dbc_sim_hello_pack(d, &h, sizeof d);
    if (n > 0) send_sim(s, HIL_DBC_SIM_HELLO_FRAME_ID, d, (uint8_t)n);
}

static void send_drive(sim_t *s)
{
    int32_t i = jbm_current_mA(&s->board);
    int32_t v = (int32_t)(s->board.v_phase_V * 1000.0);
    struct hil_dbc_joint_drive_t m = {
        .winding_current_m_a = (int16_t)(i > 32767 ? 32767 : (i < -32768 ? -32768 : i)),
        .pwm = (int16_t)(s->pwm > 32767 ? 32767 : (s->pwm < -32768 ? -32768 : s->pwm)),
        .phase_voltage_m_v = (int16_t)(v > 32767 ? 32767 : (v < -32768 ? -32768 : v)),
        .motor_enable = s->enable ? 1 : 0,
        .joint = (uint8_t)s->joint,
    };
    uint8_t d[8];
    int n = hil_dbc_joint_drive_pack(d, &m, sizeof d);
    if (n > 0) {
        send_sim(s, HIL_DBC_JOINT_DRIVE_FRAME_ID, d, (uint8_t)n);
        s->frames_sent++;
    }
}

/* Returns 1 on SIM_TICK (tick, tick_us set), 2 on SIM_STOP, 0 otherwise. */
static int handle(sim_t *s, jc_t *jc, const hal_can_frame_t *f, bool lockstep,
                  uint32_t *tick, uint32_t *tick_us)
{
    if (f->id & HAL_CAN_EFF_FLAG) {
        uint32_t id = f->id & HAL_CAN_EFF_MASK;
        if (id == HIL_DBC_SIM_TICK_FRAME_ID && lockstep) {
            struct hil_dbc_sim_tick_t t;
            if (hil_dbc_sim_tick_unpack(&t, f->data, f->dlc) != 0) return 0;
            *tick = t.tick;
            *tick_us = t.tick_us;
            return 1;
        }
        if (id == HIL_DBC_SIM_STOP_FRAME_ID) return 2;
        if (id == HIL_DBC_JOINT_SENSE_FRAME_ID) {
            struct hil_dbc_joint_sense_t m;
            if (hil_dbc_joint_sense_unpack(&m, f->data, f->dlc) != 0 || m.joint != s->joint) return 0;
            s->enc_ticks = m.pos_ticks;
            s->hall = m.hall_state;
            s->enc_error = m.encoder_error != 0;
            s->enc_fresh = true;
            s->board.speed_rpm = m.motor_speed_rpm;
            return 0;
        }
        if (id == HIL_DBC_JOINT_SUPPLY_FRAME_ID) {
            struct hil_dbc_joint_supply_t m;
            if (hil_dbc_joint_supply_unpack(&m, f->data, f->dlc) != 0 || m.joint != s->joint) return 0;
            s->supply_cV = m.supply_c_v;
            s->temp_dC = m.temperature_d_c;
            s->board.supply_V = m.supply_c_v / 100.0;
            return 0;
        }
        return 0; /* other simulation traffic */
    }
    jc_on_frame(jc, f);
    return 0;
}

/* One tick of tick_us: the 1 ms control step when one is due (every tick
 * for tick_us >= 1000; every 1000/tick_us ticks in full-rate mode, e.g.
 * --tick-us 50 at the plant), then tick_us/50 current-loop steps against
 * the board model (at least one). */
static void run_tick(sim_t *s, jc_t *jc, uint64_t now_us, uint32_t tick_us)
{
    if (!s->ctrl_started || tick_us >= 1000 || now_us - s->last_ctrl_us >= 1000) {
        jc_step_control(jc, now_us);
        s->ctrl_started = true;
        s->last_ctrl_us = now_us;
    }
    uint32_t n = tick_us / CUR_STEP_US;
    if (n == 0) n = 1;
    for (uint32_t k = 0; k < n; k++) {
        jc_step_current(jc);
        jbm_step(&s->board, s->pwm, HAL_JOINT_PWM_FULL, s->enable, (double)tick_us * 1e-6 / n);
    }
}

static uint64_t mono_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000u + (uint64_t)ts.tv_nsec / 1000u;
}

static int run_lockstep(sim_t *s, jc_t *jc, double hello_ms, double idle_s)
{
    bool started = false;
    uint64_t next_hello = 0, last_rx = mono_us();
    hal_can_frame_t f;
    s->queue = true;
    while (!g_stop) {
        uint64_t now = mono_us();
        if (watched_gone(now)) return 3;
        if (!started && now >= next_hello) {
            send_hello(s);
            out_flush(s);
            next_hello = now + (uint64_t)(hello_ms * 1000.0);
        }
        int64_t wait = started ? 100000 : (int64_t)(next_hello > now ? next_hello - now : 0);
        /* queued output goes out before we block, not per received frame */
        int rc = s->n_out > 0 ? hcan_recv(s->bus, &f, 0) : 0;
        if (rc == 0) {
            out_flush(s);
            rc = hcan_recv(s->bus, &f, wait);
        }
        if (rc < 0 && rc != -EINTR) return fail("bus receive: %s", strerror(-rc)), 3;
        if (rc <= 0) {
            if (idle_s > 0 && (double)(mono_us() - last_rx) > idle_s * 1e6) {
                fprintf(stderr, PROG ": error: no frame from the plant for %.1f s\n", idle_s);
                return 3;
            }
            continue;
        }
        last_rx = mono_us();
        uint32_t tick = 0, tick_us = 0;
        int what = handle(s, jc, &f, true, &tick, &tick_us);
        if (what == 2) {
            out_flush(s);
            return 0;
        }
        if (what == 1) {
            started = true;
            run_tick(s, jc, (uint64_t)tick * tick_us, tick_us);
            send_drive(s);
            struct hil_dbc_sim_ack_t a = {.tick = tick,
                                          .frames_sent = (uint16_t)(s->frames_sent > 65535 ? 65535 : s->frames_sent),
                                          .next_tick_delta = 0};
            uint8_t d[8];
            int n = hil_dbc_sim_ack_pack(d, &a, sizeof d);
            if (n > 0) send_sim(s, HIL_DBC_SIM_ACK_FRAME_ID, d, (uint8_t)n);
            out_flush(s);
            s->frames_sent = 0;
        }
    }
    out_flush(s);
    return 130;
}

/* Real-time lateness of each tick against its schedule, 10 us bins. */
#define LATE_BINS 1000
static uint64_t g_late_hist[LATE_BINS + 1];
static uint64_t g_late_max_us, g_rt_ticks, g_rt_skipped;

static double late_pct(double q)
{
    uint64_t want = (uint64_t)(q * (double)g_rt_ticks), acc = 0;
    for (int k = 0; k <= LATE_BINS; k++) {
        acc += g_late_hist[k];
        if (acc > want) return k * 10.0;
    }
    return LATE_BINS * 10.0;
}

static void realtime_summary(void)
{
    if (!g_rt_ticks) return;
    fprintf(stderr,
            PROG ": realtime: %llu ticks, lateness median %.0f us, p99 %.0f us, max %llu us, "
            "%llu ticks skipped\n",
            (unsigned long long)g_rt_ticks, late_pct(0.5), late_pct(0.99),
            (unsigned long long)g_late_max_us, (unsigned long long)g_rt_skipped);
}

static int run_realtime(sim_t *s, jc_t *jc)
{
    (void)prctl(PR_SET_TIMERSLACK, 1000UL); /* 1 us: wake on time, not 50 us late */
    uint64_t t0 = mono_us(), next = t0;
    hal_can_frame_t f;
    int rc = 130;
    while (!g_stop) {
        uint64_t now = mono_us();
        if (watched_gone(now)) {
            rc = 3;
            break;
        }
        if (now >= next) {
            uint64_t late = now - next;
            g_late_hist[late / 10 < LATE_BINS ? late / 10 : LATE_BINS]++;
            if (late > g_late_max_us) g_late_max_us = late;
            g_rt_ticks++;
            run_tick(s, jc, now - t0, 1000);
            send_drive(s);
            s->frames_sent = 0;
            next += 1000;
            if (now > next + 100000) { /* stalled: don't burst */
                g_rt_skipped += (now - next) / 1000;
                next = now + 1000;
            }
            continue;
        }
        int r = hcan_recv(s->bus, &f, (int64_t)(next - now));
        if (r < 0 && r != -EINTR) {
            realtime_summary();
            return fail("bus receive: %s", strerror(-r)), 3;
        }
        if (r == 1) {
            uint32_t a, b;
            if (handle(s, jc, &f, false, &a, &b) == 2) {
                rc = 0;
                break;
            }
        }
    }
    realtime_summary();
    return rc;
}

static void usage(FILE *f)
{
    fprintf(f,
            "usage: " PROG " [--joint N] [--bus CHANNEL] [--realtime] [--nvm FILE]\n"
            "                  [--winding-r-ohm R] [--winding-l-mh L] [--kt-nm-a KT] [--supply-v V]\n"
            "                  [--hello-ms MS] [--idle-timeout-s S] [--watch-pid PID] [--verbose]\n"
            "\n"
            "youBot joint controller (TMCM-1610 fw 2.00 behaviour, TMCL over CAN) as a\n"
            "lockstep participant of the plant (docs/joint_ctrl.md).\n"
            "\n"
            "  --joint N            joint 1..5: factory parameters, module id N, reply id\n"
            "                       0x40+N, process data 0x100+N, heartbeat 0x700+N (default 1)\n"
            "  --bus CHANNEL        the node's own port, e.g. udp_multicast:239.74.163.2?port=43114\n"
            "                       or socketcan:vcan1 (default udp_multicast:239.74.163.2?port=43114)\n"
            "  --realtime           run on CLOCK_MONOTONIC every 1 ms, no SIM_HELLO/TICK/ACK\n"
            "                       (default: lockstep, time from SIM_TICK)\n"
            "  --nvm FILE           parameter store file (STAP/STGP), created if missing\n"
            "                       (default: none, a RAM store lost at exit)\n"
            "  --winding-r-ohm R    winding resistance, ohm (default 0.978, reference AP 240)\n"
            "  --winding-l-mh L     winding inductance, mH (default 0.573, estimate)\n"
            "  --kt-nm-a KT         torque = back-EMF constant, Nm/A (default per joint:\n"
            "                       0.0335 0.0335 0.0335 0.051 0.049)\n"
            "  --supply-v V         supply voltage until JOINT_SUPPLY arrives (default 24)\n"
            "  --hello-ms MS        SIM_HELLO repeat interval, wall ms (default 50)\n"
            "  --idle-timeout-s S   lockstep: exit 3 when no frame arrives for S wall\n"
            "                       seconds after the first TICK (default 30; 0 = never)\n"
            "  --watch-pid PID      exit 3 when process PID is gone (checked every 200 ms;\n"
            "                       default: not watched)\n"
            "  --verbose            print what the node does on stderr\n"
            "  --help               this text\n"
            "\n"
            "exit: 0 on SIM_STOP, 2 bad option, 3 bus error / plant gone, 130 on signal.\n");
}

static int parse_double(const char *opt, const char *s, double lo, double hi, double *out)
{
    char *end;
    errno = 0;
    double v = strtod(s, &end);
    if (errno || end == s || *end || !(v >= lo && v <= hi))
        return fail("%s: '%s' is not a number in %g..%g", opt, s, lo, hi);
    *out = v;
    return 0;
}

int main(int argc, char **argv)
{
    static const struct option lopts[] = {
        {"joint", required_argument, 0, 'j'},       {"bus", required_argument, 0, 'b'},
        {"realtime", no_argument, 0, 'r'},          {"nvm", required_argument, 0, 'n'},
        {"winding-r-ohm", required_argument, 0, 'R'}, {"winding-l-mh", required_argument, 0, 'L'},
        {"kt-nm-a", required_argument, 0, 'K'},     {"supply-v", required_argument, 0, 'V'},
        {"hello-ms", required_argument, 0, 'H'},    {"idle-timeout-s", required_argument, 0, 'I'},
        {"verbose", no_argument, 0, 'v'},           {"help", no_argument, 0, 'h'},
        {"watch-pid", required_argument, 0, 'W'},
        {0, 0, 0, 0},
    };
    double joint = 1, r = 0.978, l_mH = 0.573, kt = -1, vs = 24, hello = 50, idle = 30;
    const char *bus = "udp_multicast:239.74.163.2?port=43114", *nvm = NULL;
    bool realtime = false;
    int verbose = 0, c;
    opterr = 0;
    while ((c = getopt_long(argc, argv, ":", lopts, NULL)) != -1) {
        int e = 0;
        switch (c) {
        case 'j': e = parse_double("--joint", optarg, 1, 5, &joint); if (!e && joint != (int)joint) e = fail("--joint: '%s' is not 1..5", optarg); break;
        case 'b': bus = optarg; break;
        case 'r': realtime = true; break;
        case 'n': nvm = optarg; break;
        case 'R': e = parse_double("--winding-r-ohm", optarg, 1e-3, 1e3, &r); break;
        case 'L': e = parse_double("--winding-l-mh", optarg, 1e-3, 1e3, &l_mH); break;
        case 'K': e = parse_double("--kt-nm-a", optarg, 1e-5, 10, &kt); break;
        case 'V': e = parse_double("--supply-v", optarg, 0, 100, &vs); break;
        case 'H': e = parse_double("--hello-ms", optarg, 1, 10000, &hello); break;
        case 'I': e = parse_double("--idle-timeout-s", optarg, 0, 1e6, &idle); break;
        case 'v': verbose++; break;
        case 'W': {
            double w;
            e = parse_double("--watch-pid", optarg, 1, 4194304, &w);
            g_watch_pid = (long)w;
            break;
        }
        case 'h': usage(stdout); return 0;
        case ':': return fail("option %s needs a value", argv[optind - 1]);
        default: return fail("unknown option '%s' (see --help)", argv[optind - 1]);
        }
        if (e) return e;
    }
    if (optind < argc) return fail("unexpected argument '%s' (see --help)", argv[optind]);

    static sim_t s;
    static jc_t jc;
    s.joint = (int)joint;
    s.supply_cV = (int32_t)(vs * 100.0 + 0.5);
    s.temp_dC = 250;
    s.verbose = verbose;
    const char *err = NULL;
    if (nvm_file_open(&s.nvm, nvm, NVM_SIZE, &err) != 0) return fail("--nvm %s: %s", nvm, err);
    jbm_params_t bp = {.r_ohm = r, .l_H = l_mH * 1e-3,
                       .kt_Nm_A = kt > 0 ? kt : kt_default[s.joint - 1], .supply_V = vs};
    jbm_init(&s.board, &bp);
    int rc = hcan_open(&s.bus, bus, &err);
    if (rc != 0) return fail("--bus %s: %s", bus, err ? err : strerror(-rc));
    jc_cfg_t cfg = {.joint = (uint8_t)s.joint};
    if (jc_init(&jc, &sim_ops, &s, &cfg) != 0) return fail("init failed");
    if (verbose)
        fprintf(stderr, PROG ": joint %d on %s, %s, store status %u\n", s.joint, bus,
                realtime ? "realtime" : "lockstep", (unsigned)jc.store.status);

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);

    rc = realtime ? run_realtime(&s, &jc) : run_lockstep(&s, &jc, hello, idle);
    hcan_close(s.bus);
    nvm_file_close(&s.nvm);
    return rc;
}
