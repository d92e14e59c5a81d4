/*
 * hub.c - simulated CAN medium + lockstep time master (see hub.h).
 *
 * The hub is a singleton (one per plant process): its state is one static
 * struct, so the signal handler can reach it and nothing is allocated per
 * frame. Models get what they need of it (actuator faults) in their step's
 * pm_env_t, never by calling in.
 */
#include "hub.h"
#include "hil_dbc_scale.h"

#include <errno.h>
#include <fcntl.h>
#include <inttypes.h>
#include <sched.h>
#include <signal.h>
#include <stdlib.h>
#include <string.h>
#include <sys/epoll.h>
#include <sys/random.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

#include "hcan.h"
#include "hcan_shm.h"
#include "hil_dbc.h"

#define HUB_QUEUE_MAX 16384      /* frames waiting for the bus (all ports) */
#define HUB_IN_MAX 2048          /* application frames one port may send per tick */
#define HUB_IO_MAX 256           /* I/O frames one port may send per tick */
#define HUB_OUT_MAX 512          /* frames batched to one port before a send */
#define HUB_DELAY_MAX 4096       /* I/O frames held back by a fault delay */
#define HUB_FILTER_OUT 8         /* outputs of one flt_filter call */
#define HUB_SENSE_MAX 32         /* sense frames of one participant per tick */
#define HUB_HIST_BINS 100000     /* 1 us bins */
#define HUB_SLICE_MS 50          /* longest blocking wait: signals are seen this fast */
#define HUB_IDLE_POLL_TICKS 10   /* ticks with nobody due between polls for tool frames, exits */
#define HUB_SHM_SLICE_MS 5       /* shm ports: longest futex wait before exits and the
                                    monitor (epoll) are looked at again */
#define HUB_MISS_LIST_MAX 32

/* Simulation frames (SIM_* and the models' I/O frames) are the extended ids
 * from SIM_TICK's up; the lockstep ones are the DBC's (hil_dbc.h). */
#define SIM_ID_BASE (HIL_DBC_SIM_TICK_FRAME_ID & ~0xFFu)
#define SIM_TICK_ID (HIL_DBC_SIM_TICK_FRAME_ID | HAL_CAN_EFF_FLAG)
#define SIM_ACK_ID (HIL_DBC_SIM_ACK_FRAME_ID | HAL_CAN_EFF_FLAG)
#define SIM_HELLO_ID (HIL_DBC_SIM_HELLO_FRAME_ID | HAL_CAN_EFF_FLAG)
#define SIM_STOP_ID (HIL_DBC_SIM_STOP_FRAME_ID | HAL_CAN_EFF_FLAG)
#define SIM_END_REQ_ID (HIL_DBC_SIM_END_REQ_FRAME_ID | HAL_CAN_EFF_FLAG)
#define SIM_WELCOME_ID (HIL_DBC_SIM_WELCOME_FRAME_ID | HAL_CAN_EFF_FLAG)

/* SocketCAN error frame classes and controller bits (linux/can/error.h):
 * what a node's controller reports when it changes error state. */
#define HUB_ERR_CRTL 0x004u
#define HUB_ERR_BUSOFF 0x040u
#define HUB_ERR_RESTARTED 0x100u
#define HUB_ERR_CNT 0x200u           /* data[6] TEC, data[7] REC */
#define HUB_ERR_CRTL_TX_PASSIVE 0x20u
#define HUB_ERR_CRTL_ACTIVE 0x40u

typedef struct hub_entry {
    hal_can_frame_t f;
    uint32_t key;        /* hub_arb_key(f.id) */
    uint16_t src;        /* source port */
    uint32_t seq;        /* enqueue order: deterministic (port order at tick end) */
    uint64_t ready_tick; /* first tick it may take the bus */
    uint64_t enq_tick;   /* tick it would go out without bit-time or fault delay */
} hub_entry_t;

typedef struct hub_delayed_io {
    hal_can_frame_t f;
    uint16_t port;
    uint8_t down;        /* 1: sense frame to the node, 0: I/O frame to the model */
    uint64_t due_tick;
} hub_delayed_io_t;

typedef struct hub_port {
    hcan_t *bus;
    const hub_participant_cfg_t *cfg; /* NULL for the monitor */
    char name[HUB_NAME_MAX];
    int fd;
    int pidfd;
    bool hello;
    int period;
    uint64_t next_due;
    bool due;            /* ticked this tick, ACK outstanding */
    bool acked;
    uint32_t rx_since_tick;
    uint32_t state;      /* flt_port_state this tick */
    /* received this tick, applied at its end */
    hal_can_frame_t in[HUB_IN_MAX];
    int n_in;
    hal_can_frame_t io[HUB_IO_MAX];
    int n_io;
    /* batch to send */
    hal_can_frame_t out[HUB_OUT_MAX];
    int n_out;
    /* counters */
    uint64_t ticks_sent, acks, stale_acks, ack_count_mismatch;
    uint64_t io_down, io_up, app_in, app_out, app_filtered, dropped_mute, rx_overflow, tx_errors;
    uint64_t late_hello;
    uint64_t end_requests, end_requests_ignored; /* SIM_END_REQ honoured / not */
    uint32_t err_state;  /* FLT_PORT_ERR_PASSIVE / _BUS_OFF as last reported */
    uint64_t error_frames;
    bool gone;           /* restartable participant exited: not ticked until SIM_HELLO */
    uint64_t exits, rejoins;
    uint64_t src;        /* sender bound at the authenticated SIM_HELLO (0: any) */
    uint64_t foreign;    /* lockstep frames of another run, a forger or another sender */
} hub_port_t;

typedef struct hub_hist {
    uint32_t bins[HUB_HIST_BINS];    /* 1 us bins below 100 ms */
    uint32_t bins_ms[HUB_HIST_BINS]; /* 1 ms bins from 100 ms (stalls, catch-up) */
    uint64_t n, over;
    double max_us;
} hub_hist_t;

typedef struct hub_miss {
    int port;
    uint64_t tick;
    uint32_t wall_ms;
    int dead;            /* 1: process gone, 0: deadline */
} hub_miss_t;

static struct hub {
    const hub_cfg_t *cfg;
    hub_port_t ports[HUB_MAX_PORTS];
    int n_ports;
    int ep;
    hcan_t *shm_bus[HUB_MAX_PORTS]; /* the shm ports (no fd: waited on by futex) */
    int shm_port[HUB_MAX_PORTS];
    int n_shm;
    hcan_shm_group_t *shm_group; /* the shm ports' run doorbells (hcan_shm.h), or NULL */
    uint64_t tick;
    uint64_t idle_poll_k; /* the last tick whose ports were polled (collect_acks) */
    uint64_t seq;
    hub_entry_t q[HUB_QUEUE_MAX];
    int nq;
    int order[HUB_QUEUE_MAX];
    hub_delayed_io_t dly[HUB_DELAY_MAX];
    int ndly;
    /* bit-time model: bus busy until this bit (absolute, since t = 0) */
    uint64_t bus_busy_bits;
    uint64_t budget_bits;
    uint64_t bits_total;
    double load_max;
    /* counters */
    uint64_t frames_routed, frames_delayed_by_bitrate, frames_dropped_queue_full;
    uint64_t frames_injected, frames_fault_dropped;
    uint64_t max_queue_delay_us;
    hub_miss_t misses[HUB_MISS_LIST_MAX];
    int n_misses;
    hub_hist_t hist;     /* realtime: wake lateness; lockstep: wall time per tick */
    uint64_t wall_t0_ns;
    uint64_t wall_end_ns;
    const char *end_reason;
    int end_port;        /* > 0: that host's SIM_END_REQ ends the run after this tick */
    int progress_fd;     /* -1: no --progress */
    uint32_t run_id;     /* random, never 0: in every SIM frame of this run */
} H;

static volatile sig_atomic_t hub_signal;

static void hub_on_signal(int sig) { hub_signal = sig; }

/* ---- small helpers ------------------------------------------------------ */

static uint64_t hub_now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000u + (uint64_t)ts.tv_nsec;
}

static bool is_sim(uint32_t id)
{
    return (id & HAL_CAN_EFF_FLAG) && (id & HAL_CAN_EFF_MASK) >= SIM_ID_BASE;
}

/* SIM_HELLO.node_kind's names, as the DBC spells them */
static const char *const kind_names[] = HIL_DBC_SIM_HELLO_NODE_KIND_NAMES;
#define N_KIND_NAMES ((int)(sizeof kind_names / sizeof kind_names[0]))

const char *hub_kind_name(int kind)
{
    return kind >= 0 && kind < N_KIND_NAMES && kind_names[kind] ? kind_names[kind] : "?";
}

int hub_kind_parse(const char *name)
{
    for (int k = 0; k < N_KIND_NAMES; k++) {
        if (kind_names[k] && !strcmp(name, kind_names[k])) {
            return k;
        }
    }
    char *end;
    long v = strtol(name, &end, 10);
    return *name && !*end && v >= 0 && v < N_KIND_NAMES && kind_names[v] ? (int)v : -1;
}

uint32_t hub_frame_bits(const hal_can_frame_t *f, hub_stuffing_t stuffing)
{
    /* g: bits subject to stuffing besides the data (SOF..CRC): 34 standard,
     * 54 extended; 13 = CRC delimiter, ACK slot+delimiter, EOF 7, IFS 3.
     * Worst case adds one stuff bit per 4 after the first (Davis et al.,
     * "CAN schedulability analysis refuted, revisited and revised", 2007). */
    uint32_t g = (f->id & HAL_CAN_EFF_FLAG) ? 54u : 34u;
    uint32_t data_bits = (f->id & HAL_CAN_RTR_FLAG) ? 0u : 8u * (f->dlc > 8 ? 8u : f->dlc);
    uint32_t bits = g + data_bits + 13u;
    if (stuffing == HUB_STUFF_WORST) {
        bits += (g + data_bits - 1u) / 4u;
    }
    return bits;
}

uint32_t hub_arb_key(uint32_t id)
{
    uint32_t rtr = (id & HAL_CAN_RTR_FLAG) ? 1u : 0u;
    if (id & HAL_CAN_EFF_FLAG) {
        uint32_t eid = id & HAL_CAN_EFF_MASK;
        /* base11 | SRR (recessive) | IDE (recessive) | ext18 | RTR */
        return (eid >> 18) << 21 | 1u << 20 | 1u << 19 | (eid & 0x3FFFFu) << 1 | rtr;
    }
    /* base11 | RTR | IDE (dominant) */
    return (id & HAL_CAN_SFF_MASK) << 21 | rtr << 20;
}

/* pm_env_t.actuator_gain of a model's step: the fault rules at the tick being stepped. */
static double hub_env_gain(void *ctx, int node_id, int channel)
{
    (void)ctx;
    return flt_actuator_gain(H.cfg->flt, H.tick, node_id, channel);
}

static void hist_add(hub_hist_t *h, double us)
{
    if (us < 0) {
        us = 0;
    }
    if (us > h->max_us) {
        h->max_us = us;
    }
    h->n++;
    uint64_t b = (uint64_t)us;
    if (b < HUB_HIST_BINS) {
        h->bins[b]++;
    } else if (b / 1000u < HUB_HIST_BINS) {
        h->bins_ms[b / 1000u]++;
    } else {
        h->over++;
    }
}

/* Quantile q of the histogram in us (bin lower edge: 1 us below 100 ms,
 * 1 ms above; beyond 100 s the maximum). */
static double hist_q(const hub_hist_t *h, double q)
{
    if (h->n == 0) {
        return 0;
    }
    uint64_t want = (uint64_t)(q * (double)(h->n - 1)) + 1, acc = 0;
    for (int i = 0; i < HUB_HIST_BINS; i++) {
        acc += h->bins[i];
        if (acc >= want) {
            return i;
        }
    }
    for (int i = 0; i < HUB_HIST_BINS; i++) {
        acc += h->bins_ms[i];
        if (acc >= want) {
            return 1000.0 * i;
        }
    }
    return h->max_us;
}

/* ---- sending ------------------------------------------------------------ */

static void port_flush(hub_port_t *p)
{
    int off = 0;
    while (off < p->n_out) {
        int r = hcan_send_many(p->bus, p->out + off, p->n_out - off);
        if (r <= 0) {
            p->tx_errors += (uint64_t)(p->n_out - off);
            break;
        }
        off += r;
    }
    p->n_out = 0;
}

static void port_put(hub_port_t *p, const hal_can_frame_t *f)
{
    if (p->n_out == HUB_OUT_MAX) {
        port_flush(p);
    }
    p->out[p->n_out++] = *f;
}

static void mirror_sim(const hal_can_frame_t *f)
{
    if (H.cfg->monitor_sim) {
        port_put(&H.ports[0], f);
    }
}

static void send_stop_all(uint8_t reason)
{
    hal_can_frame_t f = {.id = SIM_STOP_ID, .dlc = HIL_DBC_SIM_STOP_LENGTH};
    const struct hil_dbc_sim_stop_t m = {.reason = reason, .run_id = H.run_id};
    (void)hil_dbc_sim_stop_pack(f.data, &m, sizeof f.data);
    for (int i = 1; i < H.n_ports; i++) {
        port_put(&H.ports[i], &f);
        mirror_sim(&f);
    }
    for (int i = 0; i < H.n_ports; i++) {
        port_flush(&H.ports[i]);
    }
}

/* ---- receiving ---------------------------------------------------------- */

/* A lockstep frame that fails the run's checks: dropped, counted, said once
 * per port (the run then ends with the integrity status). */
static void port_foreign(hub_port_t *p, const char *why)
{
    if (p->foreign++ == 0) {
        fprintf(stderr, "plant: dropped a foreign frame on port %d (%s): %s\n",
                (int)(p - H.ports), p->name, why);
    }
}

static void send_welcome(hub_port_t *p)
{
    hal_can_frame_t w = {.id = SIM_WELCOME_ID, .dlc = HIL_DBC_SIM_WELCOME_LENGTH};
    const struct hil_dbc_sim_welcome_t m = {.run_id = H.run_id, .secret = p->cfg->secret,
                                            .proto_version = HUB_PROTO_VERSION};
    (void)hil_dbc_sim_welcome_pack(w.data, &m, sizeof w.data);
    port_put(p, &w);
    mirror_sim(&w);
    port_flush(p);
}

static void handle_hello(hub_port_t *p, const hal_can_frame_t *f, int *bad)
{
    struct hil_dbc_sim_hello_t m;
    if (hil_dbc_sim_hello_unpack(&m, f->data, f->dlc) != 0 || m.secret != p->cfg->secret ||
        m.proto_version != HUB_PROTO_VERSION) {
        port_foreign(p, "SIM_HELLO without the participant's secret");
        return;
    }
    if (p->hello) {
        if (p->src != 0 && hcan_last_source(p->bus) != p->src) {
            port_foreign(p, "SIM_HELLO from another sender");
            return;
        }
        p->late_hello++; /* repeated until the first TICK: answered again */
        send_welcome(p);
        return;
    }
    int node_id = m.node_id, kind = m.node_kind, period = m.period_ticks;
    const hub_participant_cfg_t *c = p->cfg;
    if (kind != c->kind || node_id != c->node_id ||
        (c->period_ticks != 0 && period != c->period_ticks) || period == 0) {
        fprintf(stderr,
                "plant: error: participant %s: SIM_HELLO says kind %d node %d period %d, "
                "--participant says kind %d node %d period %d\n",
                c->name, kind, node_id, period, c->kind, c->node_id, c->period_ticks);
        *bad = 1;
        return;
    }
    p->hello = true;
    p->period = period;
    p->src = hcan_last_source(p->bus); /* from now on only this sender counts */
    send_welcome(p);
    if (p->gone) {
        /* a restarted participant: ticked from the next tick on */
        p->gone = false;
        p->next_due = H.tick + 1;
        p->rejoins++;
        fprintf(stderr, "plant: participant rejoined: node %s (port %d) at tick %" PRIu64 "\n",
                p->name, (int)(p - H.ports), H.tick + 1);
    }
}

/* SIM_END_REQ from port i: a host's job is done, the run ends after this
 * tick. Lockstep: only in the tick it names and while the port is due (a
 * late or stale request must not end a later tick); real time has no TICK,
 * so the tick it names is not checked. Anything else is ignored, counted and
 * reported once per port. */
static void handle_end_req(int i, const hal_can_frame_t *f)
{
    hub_port_t *p = &H.ports[i];
    struct hil_dbc_sim_end_req_t m;
    const char *why = NULL;
    if (p->cfg->kind != HUB_KIND_HOST) {
        why = "only a host may end the run";
    } else if (hil_dbc_sim_end_req_unpack(&m, f->data, f->dlc) != 0) {
        why = "too short";
    } else if (m.run_id != H.run_id && !H.cfg->realtime) { /* realtime: no WELCOME */
        port_foreign(p, "SIM_END_REQ of another run");
        return;
    } else if (!H.cfg->realtime && (!p->due || m.tick != (uint32_t)H.tick)) {
        why = "not for the current tick";
    }
    if (why != NULL) {
        if (p->end_requests_ignored++ == 0) {
            fprintf(stderr,
                    "plant: ignored SIM_END_REQ from node %s (port %d, kind %s) at tick %" PRIu64
                    ": %s\n",
                    p->name, i, hub_kind_name(p->cfg->kind), H.tick, why);
        }
        return;
    }
    p->end_requests++;
    if (H.end_port == 0) {
        H.end_port = i;
    }
}

/* One frame from port i during the current tick. */
static void handle_frame(int i, const hal_can_frame_t *f, int *bad)
{
    hub_port_t *p = &H.ports[i];
    if (i == 0) {
        /* Third-party tools: application frames enter routing; simulation
         * frames on the monitor are someone's mirror, never commands. */
        if (!is_sim(f->id)) {
            if (p->n_in < HUB_IN_MAX) {
                p->in[p->n_in++] = *f;
            } else {
                p->rx_overflow++;
            }
        }
        return;
    }
    if (p->gone && f->id != SIM_HELLO_ID) {
        p->stale_acks++; /* a left participant's last datagrams, or a restart's early ones */
        return;
    }
    if (f->id == SIM_HELLO_ID) {
        handle_hello(p, f, bad);
        return;
    }
    /* Tie the port to its participant: before its HELLO nothing counts, after
     * it only the sender of that HELLO (udp_multicast; socketcan has no
     * sender address). */
    if (!p->hello && !H.cfg->realtime) {
        port_foreign(p, "a frame before the participant's SIM_HELLO");
        return;
    }
    if (p->src != 0 && hcan_last_source(p->bus) != p->src) {
        port_foreign(p, "a frame from another sender than the participant");
        return;
    }
    if (is_sim(f->id)) {
        if (f->id == SIM_ACK_ID) {
            mirror_sim(f);
            struct hil_dbc_sim_ack_t a;
            if (hil_dbc_sim_ack_unpack(&a, f->data, f->dlc) != 0 ||
                (a.tick ^ H.run_id) > (uint32_t)H.tick) {
                port_foreign(p, "SIM_ACK of another run");
                return;
            }
            a.tick ^= H.run_id; /* SIM_ACK.tick carries tick XOR the run id */
            if (p->due && !p->acked && a.tick == (uint32_t)H.tick) {
                p->acked = true;
                p->acks++;
                uint32_t sent = a.frames_sent;
                uint32_t delta = a.next_tick_delta;
                if (sent != p->rx_since_tick) {
                    p->ack_count_mismatch++;
                }
                p->next_due = H.tick + (delta ? delta : (uint32_t)p->period);
            } else {
                p->stale_acks++;
            }
        } else if (f->id == SIM_END_REQ_ID) {
            mirror_sim(f);
            handle_end_req(i, f);
        } else if (f->id == SIM_TICK_ID || f->id == SIM_STOP_ID || f->id == SIM_WELCOME_ID) {
            port_foreign(p, "the plant's own lockstep frame"); /* never a node's */
        } else {
            mirror_sim(f);
            p->rx_since_tick++;
            if (p->n_io < HUB_IO_MAX) {
                p->io[p->n_io++] = *f;
            } else {
                p->rx_overflow++;
            }
        }
        return;
    }
    p->rx_since_tick++;
    if (p->n_in < HUB_IN_MAX) {
        p->in[p->n_in++] = *f;
    } else {
        p->rx_overflow++;
    }
}

/* Reads until the socket is empty; on a batched port hcan_recv returns the
 * frames buffered from a datagram first, so nothing is left behind that
 * epoll (level-triggered on the fd) would not report: hcan_pending is 0 on
 * return. */
static int drain_port(int i, int *bad)
{
    hal_can_frame_t f;
    int r;
    while ((r = hcan_recv(H.ports[i].bus, &f, 0)) == 1) {
        handle_frame(i, &f, bad);
    }
    return r < 0 ? r : 0;
}

static int epoll_events(int timeout_ms, int *bad);

/* shm ports: a futex wait in slices of HUB_SHM_SLICE_MS so that an exited
 * participant (pidfd) and the monitor (a socket) are seen within a slice even
 * while no shm port rings; they are also looked at (epoll, no wait) on every
 * call. While ACKs are outstanding the plant sleeps on the run's ACK
 * countdown (hcan_shm.h): the participant whose SIM_ACK takes it to 0 wakes
 * it, and it drains every port then, in port order, so a tick costs one
 * wake-up of the plant instead of one per participant. Should the countdown
 * be spent while ACKs are still owed (a stray SIM_ACK), only the last port
 * ticked that still owes one rings; with nothing owed every port rings. */
static int wait_events_shm(int timeout_ms, int *bad)
{
    int dead = epoll_events(0, bad);
    if (dead) {
        return dead;
    }
    int woke = 0;
    for (int j = 0; j < H.n_shm; j++) {
        woke |= hcan_pending(H.shm_bus[j]);
    }
    if (!woke && timeout_ms != 0) {
        int slice = timeout_ms < 0 || timeout_ms > HUB_SHM_SLICE_MS ? HUB_SHM_SLICE_MS : timeout_ms;
        hcan_t *const *w = H.shm_bus;
        int nw = H.n_shm;
        bool owed = false;
        for (int j = H.n_shm - 1; j >= 0; j--) {
            const hub_port_t *p = &H.ports[H.shm_port[j]];
            if (p->due && !p->acked) {
                w = &H.shm_bus[j];
                nw = 1;
                owed = true;
                break;
            }
        }
        if (owed && H.shm_group != NULL && hcan_shm_group_left(H.shm_group) > 0) {
            woke = hcan_shm_group_wait(H.shm_group, (int64_t)slice * 1000) > 0;
        } else {
            woke = hcan_wait_many(w, nw, (int64_t)slice * 1000) > 0;
        }
        if (!woke) {
            dead = epoll_events(0, bad);
        }
    }
    for (int j = 0; j < H.n_shm; j++) {
        (void)drain_port(H.shm_port[j], bad);
    }
    return dead;
}

/* Wait up to timeout_ms for readable ports or exited processes. Returns the
 * port index of a dead participant (> 0), or 0. */
static int wait_events(int timeout_ms, int *bad)
{
    return H.n_shm > 0 ? wait_events_shm(timeout_ms, bad) : epoll_events(timeout_ms, bad);
}

static int epoll_events(int timeout_ms, int *bad)
{
    struct epoll_event ev[HUB_MAX_PORTS * 2];
    int n = epoll_wait(H.ep, ev, HUB_MAX_PORTS * 2, timeout_ms);
    int dead = 0;
    for (int e = 0; e < n; e++) {
        uint32_t u = ev[e].data.u32;
        if (u >= 1000) {
            int i = (int)(u - 1000);
            if (dead == 0) {
                dead = i;
            }
        } else {
            (void)drain_port((int)u, bad);
        }
    }
    return dead;
}

/* ---- routing ------------------------------------------------------------ */

static int cmp_entry(const void *a, const void *b)
{
    const hub_entry_t *x = &H.q[*(const int *)a], *y = &H.q[*(const int *)b];
    if (x->key != y->key) {
        return x->key < y->key ? -1 : 1;
    }
    if (x->src != y->src) {
        return x->src < y->src ? -1 : 1;
    }
    return x->seq < y->seq ? -1 : (x->seq > y->seq);
}

static void enqueue(const hal_can_frame_t *f, int src, uint64_t ready, uint64_t enq)
{
    if (H.nq == HUB_QUEUE_MAX) {
        H.frames_dropped_queue_full++;
        return;
    }
    hub_entry_t *e = &H.q[H.nq++];
    e->f = *f;
    e->key = hub_arb_key(f->id);
    e->src = (uint16_t)src;
    e->seq = (uint32_t)H.seq++;
    e->ready_tick = ready;
    e->enq_tick = enq;
}

static void bus_log_frame(const hal_can_frame_t *f, int src, uint64_t end_bits)
{
    FILE *lf = H.cfg->bus_log;
    if (lf == NULL) {
        return;
    }
    /* End of transmission in sim time: bits at bitrate. Integer us keeps
     * the text exact run after run. */
    uint64_t t_us = end_bits * (uint64_t)1000000u / H.cfg->bitrate_bps;
    fprintf(lf, "(%" PRIu64 ".%06" PRIu64 ") %s ", (uint64_t)(t_us / 1000000u),
            (uint64_t)(t_us % 1000000u), H.ports[src].name);
    if (f->id & HAL_CAN_EFF_FLAG) {
        fprintf(lf, "%08" PRIX32 "#", f->id & HAL_CAN_EFF_MASK);
    } else {
        fprintf(lf, "%03" PRIX32 "#", f->id & HAL_CAN_SFF_MASK);
    }
    if (f->id & HAL_CAN_RTR_FLAG) {
        fputc('R', lf);
    } else {
        for (int b = 0; b < f->dlc && b < 8; b++) {
            fprintf(lf, "%02X", f->data[b]);
        }
    }
    fputc('\n', lf);
}

/* The port's acceptance filter on a routed frame (the monitor takes all). */
static bool port_accepts(const hub_port_t *p, uint32_t id)
{
    const hub_participant_cfg_t *c = p->cfg;
    if (c == NULL || c->n_filters == 0 || (id & HAL_CAN_ERR_FLAG)) {
        return true; /* error frames bypass id filters, as on SocketCAN */
    }
    for (int i = 0; i < c->n_filters; i++) {
        if ((id & c->filter_mask[i]) == (c->filter_id[i] & c->filter_mask[i])) {
            return true;
        }
    }
    return false;
}

/* Step 1: frames waiting since earlier ticks take the bus in arbitration
 * order until the tick's bit budget is used. */
static void route(uint64_t k)
{
    if (H.nq == 0) {
        return;
    }
    int n = 0;
    for (int i = 0; i < H.nq; i++) {
        if (H.q[i].ready_tick <= k) {
            H.order[n++] = i;
        }
    }
    if (n == 0) {
        return;
    }
    qsort(H.order, (size_t)n, sizeof H.order[0], cmp_entry);
    uint64_t win_start = k * H.budget_bits, win_end = win_start + H.budget_bits;
    uint64_t used = 0;
    int sent = 0;
    for (; sent < n; sent++) {
        hub_entry_t *e = &H.q[H.order[sent]];
        uint32_t bits = hub_frame_bits(&e->f, H.cfg->stuffing);
        uint64_t start = H.bus_busy_bits > win_start ? H.bus_busy_bits : win_start;
        /* A frame starts only if it ends inside the tick, except on an idle
         * bus (a frame longer than a tick at a slow bit rate still goes). */
        if (start + bits > win_end && start != win_start) {
            break;
        }
        if (start >= win_end) {
            break;
        }
        H.bus_busy_bits = start + bits;
        used += bits;
        for (int d = 0; d < H.n_ports; d++) {
            if (d == e->src) {
                continue;
            }
            if (!port_accepts(&H.ports[d], e->f.id)) {
                H.ports[d].app_filtered++;
                continue;
            }
            port_put(&H.ports[d], &e->f);
            H.ports[d].app_out++;
        }
        bus_log_frame(&e->f, e->src, H.bus_busy_bits);
        H.frames_routed++;
        if (k > e->enq_tick) {
            H.frames_delayed_by_bitrate++;
            uint64_t dly = (k - e->enq_tick) * H.cfg->tick_us;
            if (dly > H.max_queue_delay_us) {
                H.max_queue_delay_us = dly;
            }
        }
        e->ready_tick = UINT64_MAX; /* mark sent */
    }
    /* Frames left take the bus at the next tick; their enq_tick stays so the
     * queueing delay counts from when they first could have gone. */
    H.bits_total += used;
    double load = (double)used / (double)H.budget_bits;
    if (load > H.load_max) {
        H.load_max = load;
    }
    int w = 0;
    for (int i = 0; i < H.nq; i++) {
        if (H.q[i].ready_tick != UINT64_MAX) {
            H.q[w++] = H.q[i];
        }
    }
    H.nq = w;
}

/* End of tick k: queue what each port sent (in port order, so the result
 * does not depend on datagram arrival order) and apply I/O frames. */
static void end_of_tick(uint64_t k)
{
    hal_can_frame_t outf[HUB_FILTER_OUT];
    uint32_t dly[HUB_FILTER_OUT];
    flt_t *fl = H.cfg->flt;
    for (int i = 0; i < H.n_ports; i++) {
        hub_port_t *p = &H.ports[i];
        for (int j = 0; j < p->n_in; j++) {
            p->app_in++;
            if (p->state & (FLT_PORT_MUTE | FLT_PORT_BUS_OFF)) {
                p->dropped_mute++;
                continue;
            }
            int m = 1;
            if (fl) {
                m = flt_filter(fl, k, i, &p->in[j], outf, dly, HUB_FILTER_OUT);
                if (m < 0) {
                    m = 0;
                }
                if (m == 0) {
                    H.frames_fault_dropped++;
                }
            } else {
                outf[0] = p->in[j];
                dly[0] = 0;
            }
            for (int o = 0; o < m; o++) {
                enqueue(&outf[o], i, k + 1 + dly[o], k + 1 + dly[o]);
            }
        }
        p->n_in = 0;
    }
    /* I/O to the model: held-back frames first (they are older). */
    for (int d = 0; d < H.ndly; d++) {
        hub_delayed_io_t *x = &H.dly[d];
        if (!x->down && x->due_tick <= k) {
            const hub_participant_cfg_t *c = H.ports[x->port].cfg;
            H.cfg->model->actuate(H.cfg->model_self, c->kind, c->node_id, &x->f);
            x->due_tick = UINT64_MAX;
        }
    }
    for (int i = 1; i < H.n_ports; i++) {
        hub_port_t *p = &H.ports[i];
        for (int j = 0; j < p->n_io; j++) {
            p->io_up++;
            int m = 1;
            if (fl) {
                m = flt_filter(fl, k, i, &p->io[j], outf, dly, HUB_FILTER_OUT);
                if (m < 0) {
                    m = 0;
                }
            } else {
                outf[0] = p->io[j];
                dly[0] = 0;
            }
            for (int o = 0; o < m; o++) {
                if (dly[o] == 0) {
                    H.cfg->model->actuate(H.cfg->model_self, p->cfg->kind, p->cfg->node_id,
                                          &outf[o]);
                } else if (H.ndly < HUB_DELAY_MAX) {
                    H.dly[H.ndly++] = (hub_delayed_io_t){outf[o], (uint16_t)i, 0, k + dly[o]};
                }
            }
        }
        p->n_io = 0;
    }
}

static void compact_delayed(void)
{
    int w = 0;
    for (int d = 0; d < H.ndly; d++) {
        if (H.dly[d].due_tick != UINT64_MAX) {
            H.dly[w++] = H.dly[d];
        }
    }
    H.ndly = w;
}

/* Steps 2-3: sense frames and SIM_TICK to the participants due at k. */
static int send_ticks(uint64_t k, bool lockstep)
{
    hal_can_frame_t sense[HUB_SENSE_MAX], outf[HUB_FILTER_OUT];
    uint32_t dly[HUB_FILTER_OUT];
    flt_t *fl = H.cfg->flt;
    double t_s = (double)k * (double)H.cfg->tick_us * 1e-6;
    int n_due = 0;
    /* shm: the tick's wake-ups go out as one, after every port's frames; the
     * countdown owes one SIM_ACK per shm port ticked (added before its TICK
     * can be sent) */
    if (H.shm_group != NULL) {
        hcan_shm_group_expect(H.shm_group, 0);
        hcan_shm_group_defer(H.shm_group);
    }
    /* Sense frames a fault held back that are due now. */
    for (int d = 0; d < H.ndly; d++) {
        hub_delayed_io_t *x = &H.dly[d];
        if (x->down && x->due_tick <= k) {
            port_put(&H.ports[x->port], &x->f);
            mirror_sim(&x->f);
            x->due_tick = UINT64_MAX;
        }
    }
    for (int i = 1; i < H.n_ports; i++) {
        hub_port_t *p = &H.ports[i];
        p->due = false;
        p->acked = false;
        if (p->gone || k < p->next_due || (p->state & FLT_PORT_STOPPED)) {
            continue;
        }
        int ns = H.cfg->model->sense(H.cfg->model_self, p->cfg->kind, p->cfg->node_id, t_s, k,
                                     sense, HUB_SENSE_MAX);
        for (int s = 0; s < ns; s++) {
            p->io_down++;
            int m = 1;
            if (fl) {
                m = flt_filter(fl, k, i, &sense[s], outf, dly, HUB_FILTER_OUT);
                if (m < 0) {
                    m = 0;
                }
            } else {
                outf[0] = sense[s];
                dly[0] = 0;
            }
            for (int o = 0; o < m; o++) {
                if (dly[o] == 0) {
                    port_put(p, &outf[o]);
                    mirror_sim(&outf[o]);
                } else if (H.ndly < HUB_DELAY_MAX) {
                    H.dly[H.ndly++] = (hub_delayed_io_t){outf[o], (uint16_t)i, 1, k + dly[o]};
                }
            }
        }
        if (lockstep) {
            hal_can_frame_t t = {.id = SIM_TICK_ID, .dlc = HIL_DBC_SIM_TICK_LENGTH};
            /* tick_us XOR the run id: a TICK of another run fails the node's check */
            const struct hil_dbc_sim_tick_t m = {.tick = (uint32_t)k,
                                                 .tick_us = H.cfg->tick_us ^ H.run_id};
            (void)hil_dbc_sim_tick_pack(t.data, &m, sizeof t.data);
            if (H.shm_group != NULL && hcan_is_shm(p->bus)) {
                hcan_shm_group_add(H.shm_group, 1);
            }
            port_put(p, &t);
            mirror_sim(&t);
            p->due = true;
            p->rx_since_tick = 0;
            p->ticks_sent++;
            n_due++;
        } else {
            p->next_due = k + (uint32_t)(p->period > 0 ? p->period : 1);
        }
    }
    for (int i = 0; i < H.n_ports; i++) {
        hub_port_t *p = &H.ports[i];
        /* A lockstep participant not due this tick acts on its frames only at
         * its next TICK (the host and flight_ctrl queue them until then):
         * hold them and send them with that TICK, in the same order, one
         * wake-up instead of one per tick. Not for a frozen port: its
         * process still runs and reads. */
        if (lockstep && i > 0 && !p->due && p->hello && !p->gone &&
            !(p->state & FLT_PORT_STOPPED)) {
            continue;
        }
        port_flush(p);
    }
    if (H.shm_group != NULL) {
        hcan_shm_group_wake(H.shm_group);
    }
    return n_due;
}

/* ---- reporting ---------------------------------------------------------- */

static void json_str(FILE *f, const char *s);

/* The run's integrity: every counter that moves only when something no
 * participant of a clean run does happened (docs/architecture.md
 * "Integrity"). */
static void integrity_counts(uint64_t out[HUB_INTEGRITY_N])
{
    memset(out, 0, sizeof(uint64_t) * HUB_INTEGRITY_N);
    for (int i = 0; i < H.n_ports; i++) {
        const hub_port_t *p = &H.ports[i];
        hcan_stats_t st = {0};
        if (p->bus) {
            hcan_get_stats(p->bus, &st);
        }
        out[HUB_INTEGRITY_FOREIGN] += p->foreign;
        out[HUB_INTEGRITY_RX_INVALID] += st.rx_invalid;
        out[HUB_INTEGRITY_RX_OVERFLOW] += p->rx_overflow;
        /* a participant that left (restart allowed) sends its last datagrams late */
        out[HUB_INTEGRITY_STALE_ACKS] += p->exits ? 0 : p->stale_acks;
        out[HUB_INTEGRITY_ACK_MISMATCH] += p->ack_count_mismatch;
    }
    out[HUB_INTEGRITY_QUEUE_FULL] = H.frames_dropped_queue_full;
    out[HUB_INTEGRITY_IO_REJECTED] =
        H.cfg->model->io_rejected ? H.cfg->model->io_rejected(H.cfg->model_self) : 0;
}

static const char *const integrity_names[HUB_INTEGRITY_N] = HUB_INTEGRITY_NAMES;

int hub_integrity_parse(const char *name)
{
    for (int i = 0; i < HUB_INTEGRITY_N; i++) {
        if (strcmp(name, integrity_names[i]) == 0) {
            return i;
        }
    }
    return -1;
}

/* The anomalies no --expect-anomaly declared, as "name N, name N" (empty: none). */
static void integrity_unexpected(const uint64_t n[HUB_INTEGRITY_N], char *buf, size_t len)
{
    size_t at = 0;
    buf[0] = '\0';
    for (int i = 0; i < HUB_INTEGRITY_N && at < len; i++) {
        if (n[i] != 0 && !(H.cfg->expect_anomaly & (1u << i))) {
            at += (size_t)snprintf(buf + at, len - at, "%s%s %" PRIu64, at ? ", " : "",
                                   integrity_names[i], n[i]);
        }
    }
}

static void write_integrity(FILE *f)
{
    uint64_t n[HUB_INTEGRITY_N];
    char why[512];
    integrity_counts(n);
    integrity_unexpected(n, why, sizeof why);
    fprintf(f, ",\n  \"integrity\": {\"ok\": %s, \"unexpected\": ", why[0] ? "false" : "true");
    json_str(f, why);
    fprintf(f, ", \"expected\": [");
    for (int i = 0, k = 0; i < HUB_INTEGRITY_N; i++) {
        if (H.cfg->expect_anomaly & (1u << i)) {
            fprintf(f, "%s\"%s\"", k++ ? ", " : "", integrity_names[i]);
        }
    }
    fprintf(f, "], \"counts\": {");
    for (int i = 0; i < HUB_INTEGRITY_N; i++) {
        fprintf(f, "%s\"%s\": %" PRIu64, i ? ", " : "", integrity_names[i], n[i]);
    }
    fprintf(f, "}}");
}

static void json_str(FILE *f, const char *s)
{
    fputc('"', f);
    for (; *s; s++) {
        if (*s == '"' || *s == '\\') {
            fputc('\\', f);
        }
        if ((unsigned char)*s < 0x20) {
            fprintf(f, "\\u%04x", *s);
        } else {
            fputc(*s, f);
        }
    }
    fputc('"', f);
}

static void write_summary(uint64_t ticks)
{
    const hub_cfg_t *c = H.cfg;
    if (c->summary_path == NULL) {
        return;
    }
    FILE *f = fopen(c->summary_path, "w");
    if (f == NULL) {
        fprintf(stderr, "plant: error: cannot write summary %s: %s\n", c->summary_path,
                strerror(errno));
        return;
    }
    double wall_s = (double)(H.wall_end_ns - H.wall_t0_ns) * 1e-9;
    double sim_s = (double)ticks * (double)c->tick_us * 1e-6;
    fprintf(f, "{\n  \"model\": ");
    json_str(f, c->model->name);
    fprintf(f, ",\n  \"mode\": \"%s\",\n  \"end\": ", c->realtime ? "realtime" : "lockstep");
    json_str(f, H.end_reason ? H.end_reason : "duration_limit");
    fprintf(f, ",\n  \"tick_us\": %" PRIu32 ",\n  \"ticks\": %" PRIu64, c->tick_us, ticks);
    fprintf(f, ",\n  \"sim_time_s\": %.6f,\n  \"wall_time_s\": %.6f", sim_s, wall_s);
    fprintf(f, ",\n  \"real_time_factor\": %.3f", wall_s > 0 ? sim_s / wall_s : 0.0);
    fprintf(f, ",\n  \"ticks_per_s\": %.1f", wall_s > 0 ? (double)ticks / wall_s : 0.0);
    fprintf(f, ",\n  \"bitrate_bps\": %" PRIu32 ",\n  \"stuffing\": \"%s\"", c->bitrate_bps,
            c->stuffing == HUB_STUFF_WORST ? "worst" : "none");
    double mean = ticks ? (double)H.bits_total / ((double)ticks * (double)H.budget_bits) : 0.0;
    fprintf(f, ",\n  \"bus_load_max\": %.4f,\n  \"bus_load_mean\": %.6f", H.load_max, mean);
    fprintf(f, ",\n  \"frames_routed\": %" PRIu64, H.frames_routed);
    fprintf(f, ",\n  \"frames_delayed_by_bitrate\": %" PRIu64, H.frames_delayed_by_bitrate);
    fprintf(f, ",\n  \"frames_queued_at_end\": %d", H.nq);
    fprintf(f, ",\n  \"frames_dropped_queue_full\": %" PRIu64, H.frames_dropped_queue_full);
    fprintf(f, ",\n  \"frames_fault_dropped\": %" PRIu64, H.frames_fault_dropped);
    fprintf(f, ",\n  \"frames_injected\": %" PRIu64, H.frames_injected);
    fprintf(f, ",\n  \"max_queue_delay_us\": %" PRIu64, H.max_queue_delay_us);
    fprintf(f, ",\n  \"run_id\": \"%08" PRIx32 "\"", H.run_id);
    write_integrity(f);
    fprintf(f, ",\n  \"deadline_misses\": [");
    for (int m = 0; m < H.n_misses; m++) {
        fprintf(f, "%s{\"node\": ", m ? ", " : "");
        json_str(f, H.ports[H.misses[m].port].name);
        fprintf(f, ", \"port\": %d, \"tick\": %" PRIu64 ", \"wall_ms\": %" PRIu32
                   ", \"cause\": \"%s\"}",
                H.misses[m].port, H.misses[m].tick, H.misses[m].wall_ms,
                H.misses[m].dead ? "dead" : "deadline");
    }
    fprintf(f, "]");
    const char *hname = c->realtime ? "step_jitter_us" : "tick_wall_us";
    fprintf(f, ",\n  \"%s\": {\"n\": %" PRIu64 ", \"median\": %.0f, \"p99\": %.0f, \"max\": %.1f}",
            hname, H.hist.n, hist_q(&H.hist, 0.5), hist_q(&H.hist, 0.99), H.hist.max_us);
    if (!c->realtime) {
        fprintf(f, ",\n  \"step_jitter_us\": null");
    }
    fprintf(f, ",\n  \"ports\": [");
    for (int i = 0; i < H.n_ports; i++) {
        const hub_port_t *p = &H.ports[i];
        hcan_stats_t st = {0};
        if (p->bus) {
            hcan_get_stats(p->bus, &st);
        }
        fprintf(f, "%s\n    {\"port\": %d, \"name\": ", i ? "," : "", i);
        json_str(f, p->name);
        fprintf(f, ", \"channel\": ");
        json_str(f, i == 0 ? c->monitor_channel : p->cfg->channel);
        fprintf(f, ", \"kind\": \"%s\", \"node_id\": %d, \"period_ticks\": %d",
                i == 0 ? "monitor" : hub_kind_name(p->cfg->kind), i == 0 ? -1 : p->cfg->node_id,
                p->period);
        fprintf(f,
                ", \"ticks_sent\": %" PRIu64 ", \"acks\": %" PRIu64 ", \"io_down\": %" PRIu64
                ", \"io_up\": %" PRIu64 ", \"app_in\": %" PRIu64 ", \"app_out\": %" PRIu64
                ", \"app_filtered\": %" PRIu64,
                p->ticks_sent, p->acks, p->io_down, p->io_up, p->app_in, p->app_out,
                p->app_filtered);
        fprintf(f,
                ", \"dropped_mute\": %" PRIu64 ", \"rx_overflow\": %" PRIu64
                ", \"stale_acks\": %" PRIu64 ", \"ack_count_mismatch\": %" PRIu64
                ", \"tx_errors\": %" PRIu64 ", \"rx_invalid\": %" PRIu64
                ", \"exits\": %" PRIu64 ", \"rejoins\": %" PRIu64 ", \"gone_at_end\": %s"
                ", \"error_frames\": %" PRIu64 ", \"end_requests\": %" PRIu64
                ", \"end_requests_ignored\": %" PRIu64 ", \"foreign\": %" PRIu64 "}",
                p->dropped_mute, p->rx_overflow, p->stale_acks, p->ack_count_mismatch,
                p->tx_errors, st.rx_invalid, p->exits, p->rejoins, p->gone ? "true" : "false",
                p->error_frames, p->end_requests, p->end_requests_ignored, p->foreign);
    }
    fprintf(f, "\n  ]");
    if (c->flt) {
        /* flt_report writes JSON lines: each becomes an array element. */
        char *buf = NULL;
        size_t len = 0;
        FILE *mf = open_memstream(&buf, &len);
        if (mf) {
            flt_report(c->flt, mf);
            fclose(mf);
            fprintf(f, ",\n  \"faults\": [");
            int first = 1;
            for (char *line = strtok(buf, "\n"); line; line = strtok(NULL, "\n")) {
                if (*line) {
                    fprintf(f, "%s\n    %s", first ? "" : ",", line);
                    first = 0;
                }
            }
            fprintf(f, "\n  ]");
            free(buf);
        }
    }
    fprintf(f, "\n}\n");
    fclose(f);
}

/* ---- setup -------------------------------------------------------------- */

static int open_ports(void)
{
    const hub_cfg_t *c = H.cfg;
    H.n_ports = c->n_parts + 1;
    H.ep = epoll_create1(EPOLL_CLOEXEC);
    if (H.ep < 0) {
        fprintf(stderr, "plant: error: epoll_create1: %s\n", strerror(errno));
        return HUB_EXIT_CONFIG;
    }
    for (int i = 0; i < H.n_ports; i++) {
        hub_port_t *p = &H.ports[i];
        const char *ch = i == 0 ? c->monitor_channel : c->parts[i - 1].channel;
        p->cfg = i == 0 ? NULL : &c->parts[i - 1];
        snprintf(p->name, sizeof p->name, "%s", i == 0 ? "monitor" : p->cfg->name);
        p->pidfd = -1;
        p->period = i == 0 ? 0 : p->cfg->period_ticks;
        const char *err = NULL;
        /* the plant makes (and on exit unlinks) the shm segments of its ports */
        int r = hcan_open_ex(&p->bus, ch, i == 0 ? 0 : HCAN_OPEN_CREATE, &err);
        if (r < 0) {
            fprintf(stderr, "plant: error: %s %s: %s\n", i == 0 ? "monitor" : p->name, ch,
                    err ? err : strerror(-r));
            return HUB_EXIT_CONFIG;
        }
        if (hcan_is_shm(p->bus) && i == 0) {
            fprintf(stderr, "plant: error: monitor %s: the monitor is where third-party tools "
                            "attach: use udp_multicast or socketcan\n", ch);
            return HUB_EXIT_CONFIG;
        }
        p->fd = hcan_fd(p->bus);
        struct epoll_event ev = {.events = EPOLLIN, .data.u32 = (uint32_t)i};
        if (hcan_is_shm(p->bus)) {
            H.shm_bus[H.n_shm] = p->bus;
            H.shm_port[H.n_shm++] = i;
        } else if (epoll_ctl(H.ep, EPOLL_CTL_ADD, p->fd, &ev) < 0) {
            fprintf(stderr, "plant: error: epoll_ctl: %s\n", strerror(errno));
            return HUB_EXIT_CONFIG;
        }
        if (i > 0 && p->cfg->watch_pid > 0) {
            p->pidfd = (int)syscall(SYS_pidfd_open, (pid_t)p->cfg->watch_pid, 0);
            if (p->pidfd < 0) {
                fprintf(stderr, "plant: error: --watch-pid %s=%d: %s\n", p->name,
                        p->cfg->watch_pid, strerror(errno));
                return HUB_EXIT_PARTICIPANT;
            }
            struct epoll_event pe = {.events = EPOLLIN, .data.u32 = (uint32_t)(1000 + i)};
            (void)epoll_ctl(H.ep, EPOLL_CTL_ADD, p->pidfd, &pe);
        }
    }
    if (H.n_shm > 0) {
        int r = hcan_shm_group_open(&H.shm_group, H.shm_bus, H.n_shm, SIM_ACK_ID);
        if (r < 0) {
            fprintf(stderr, "plant: error: shm ports: cannot join their doorbells: %s\n",
                    strerror(-r));
            return HUB_EXIT_CONFIG;
        }
    }
    return 0;
}

static void close_ports(void)
{
    hcan_shm_group_close(H.shm_group);
    H.shm_group = NULL;
    H.n_shm = 0;
    for (int i = 0; i < H.n_ports; i++) {
        if (H.ports[i].bus) {
            hcan_close(H.ports[i].bus);
            H.ports[i].bus = NULL;
        }
        if (H.ports[i].pidfd >= 0) {
            close(H.ports[i].pidfd);
            H.ports[i].pidfd = -1;
        }
    }
    if (H.ep >= 0) {
        close(H.ep);
    }
}

static void report_dead(int i, uint64_t k, uint64_t since_ns)
{
    fprintf(stderr, "plant: dead participant: node %s (port %d) pid %d exited at tick %" PRIu64
                    "\n",
            H.ports[i].name, i, H.ports[i].cfg->watch_pid, k);
    if (H.n_misses < HUB_MISS_LIST_MAX) {
        H.misses[H.n_misses++] =
            (hub_miss_t){i, k, (uint32_t)((hub_now_ns() - since_ns) / 1000000u), 1};
    }
}

/* A watched participant with allow_restart exited: not fatal. Its pidfd is
 * closed (the restarted process has another pid), its actuators go to the
 * safe default, it is not ticked (no deadline) until a SIM_HELLO arrives on
 * its port (handle_hello re-admits it at the next tick). Returns 1 when
 * handled, 0 when the exit is fatal. */
static int port_leave(int i, uint64_t k, bool lockstep)
{
    hub_port_t *p = &H.ports[i];
    if (!p->cfg->allow_restart) {
        return 0;
    }
    fprintf(stderr,
            "plant: participant left: node %s (port %d) pid %d exited at tick %" PRIu64
            "; restart allowed, waiting for its SIM_HELLO\n",
            p->name, i, p->cfg->watch_pid, k);
    if (p->pidfd >= 0) {
        (void)epoll_ctl(H.ep, EPOLL_CTL_DEL, p->pidfd, NULL);
        close(p->pidfd);
        p->pidfd = -1;
    }
    p->exits++;
    p->n_io = 0; /* what it sent before dying does not outlive it */
    p->n_out = 0; /* nor what was held for it (it would have been lost) */
    H.cfg->model->safe_default(H.cfg->model_self, p->cfg->kind, p->cfg->node_id);
    if (lockstep) {
        p->gone = true;
        p->hello = false;
        p->due = false;
        p->acked = false;
    }
    return 1;
}

/* Registration: every participant's SIM_HELLO within the timeout. */
static int wait_hello(void)
{
    const hub_cfg_t *c = H.cfg;
    uint64_t t0 = hub_now_ns(), end = t0 + (uint64_t)c->hello_timeout_ms * 1000000u;
    int bad = 0;
    for (;;) {
        int missing = 0;
        for (int i = 1; i < H.n_ports; i++) {
            missing += !H.ports[i].hello;
        }
        if (missing == 0) {
            return 0;
        }
        if (hub_signal) {
            H.end_reason = "signal";
            return HUB_EXIT_SIGNAL;
        }
        uint64_t now = hub_now_ns();
        if (now >= end) {
            char list[1024] = "";
            size_t len = 0;
            for (int i = 1; i < H.n_ports && len < sizeof list - 80; i++) {
                if (!H.ports[i].hello) {
                    len += (size_t)snprintf(list + len, sizeof list - len, "%s%s (port %d)",
                                            len ? ", " : "", H.ports[i].name, i);
                }
            }
            fprintf(stderr, "plant: error: no SIM_HELLO within %.1f s from %s\n",
                    c->hello_timeout_ms / 1000.0, list);
            H.end_reason = "hello_timeout";
            return HUB_EXIT_PARTICIPANT;
        }
        uint64_t left_ms = (end - now) / 1000000u + 1;
        int dead = wait_events((int)(left_ms < HUB_SLICE_MS ? left_ms : HUB_SLICE_MS), &bad);
        if (bad) {
            H.end_reason = "hello_mismatch";
            return HUB_EXIT_CONFIG;
        }
        if (dead) {
            report_dead(dead, 0, t0);
            H.end_reason = "dead";
            return HUB_EXIT_PARTICIPANT;
        }
    }
}

/* Step 4-5 wait (lockstep): every due participant's ACK, or a miss. */
static int collect_acks(uint64_t k, int n_due)
{
    uint64_t t0 = hub_now_ns(), end = t0 + (uint64_t)H.cfg->deadline_ms * 1000000u;
    int bad = 0;
    for (;;) {
        int waiting = 0;
        if (n_due > 0) {
            for (int i = 1; i < H.n_ports; i++) {
                waiting += H.ports[i].due && !H.ports[i].acked;
            }
        }
        if (hub_signal) {
            H.end_reason = "signal";
            return HUB_EXIT_SIGNAL;
        }
        if (n_due > 0) {
            H.idle_poll_k = k; /* the waits for the ACKs drain every port */
        }
        if (waiting == 0) {
            /* Nobody due (or all done): still pick up tool frames and exits, at most
             * HUB_IDLE_POLL_TICKS ticks apart (an epoll_wait every idle tick was most of
             * the plant's system time in a run with one 10-tick participant). */
            int idle_poll = n_due == 0 && k - H.idle_poll_k >= HUB_IDLE_POLL_TICKS;
            if (idle_poll) {
                H.idle_poll_k = k;
            }
            int dead = idle_poll ? wait_events(0, &bad) : 0;
            if (dead && port_leave(dead, k, true)) {
                continue;
            }
            if (dead) {
                report_dead(dead, k, t0);
                H.end_reason = "dead";
                return HUB_EXIT_PARTICIPANT;
            }
            return 0;
        }
        uint64_t now = hub_now_ns();
        if (now >= end) {
            uint32_t ms = (uint32_t)((now - t0) / 1000000u);
            for (int i = 1; i < H.n_ports; i++) {
                hub_port_t *p = &H.ports[i];
                if (p->due && !p->acked) {
                    fprintf(stderr,
                            "plant: deadline miss: node %s (port %d) tick %" PRIu64
                            " after %" PRIu32 " ms\n",
                            p->name, i, k, ms);
                    if (H.n_misses < HUB_MISS_LIST_MAX) {
                        H.misses[H.n_misses++] = (hub_miss_t){i, k, ms, 0};
                    }
                    H.cfg->model->safe_default(H.cfg->model_self, p->cfg->kind,
                                               p->cfg->node_id);
                }
            }
            H.end_reason = "deadline_miss";
            return HUB_EXIT_PARTICIPANT;
        }
        uint64_t left_ms = (end - now + 999999u) / 1000000u;
        int dead = wait_events((int)(left_ms < HUB_SLICE_MS ? left_ms : HUB_SLICE_MS), &bad);
        if (dead && port_leave(dead, k, true)) {
            continue;
        }
        if (dead) {
            report_dead(dead, k, t0);
            H.cfg->model->safe_default(H.cfg->model_self, H.ports[dead].cfg->kind,
                                       H.ports[dead].cfg->node_id);
            H.end_reason = "dead";
            return HUB_EXIT_PARTICIPANT;
        }
    }
}

/* --progress: one fixed-width line rewritten in place (pwrite at 0), so a
 * reader always sees a whole line: "TICK SIM_S STATE" (run / end). */
static void progress_write(uint64_t k, const char *state)
{
    if (H.progress_fd < 0) {
        return;
    }
    char line[64];
    int n = snprintf(line, sizeof line, "%012" PRIu64 " %16.6f %s\n", k,
                     (double)k * (double)H.cfg->tick_us * 1e-6, state);
    if (n > 0 && pwrite(H.progress_fd, line, (size_t)n, 0) < 0) {
        /* progress is advisory: a full disk must not end the run */
        H.progress_fd = -1;
    }
}

/* The logs reach their files at most this often (wall), so that a live reader
 * (hil run --view) sees the run as it goes; their 1 MiB buffers stay. */
#define LOG_FLUSH_NS 100000000u

static void logs_flush_every(uint64_t period_ns)
{
    static uint64_t last_ns;
    uint64_t now = hub_now_ns();
    if (now - last_ns < period_ns) {
        return;
    }
    last_ns = now;
    if (H.cfg->bus_log) {
        fflush(H.cfg->bus_log);
    }
    if (H.cfg->traj_log) {
        fflush(H.cfg->traj_log);
    }
}

/* Real time: sleep to the absolute start of tick k+1, then take what came. */
static int pace(uint64_t k, uint64_t t0_ns)
{
    uint64_t target = t0_ns + (k + 1) * (uint64_t)H.cfg->tick_us * 1000u;
    struct timespec ts = {.tv_sec = (time_t)(target / 1000000000u),
                          .tv_nsec = (long)(target % 1000000000u)};
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) {
        if (hub_signal) {
            H.end_reason = "signal";
            return HUB_EXIT_SIGNAL;
        }
    }
    uint64_t now = hub_now_ns();
    hist_add(&H.hist, (double)(now - target) / 1000.0);
    int bad = 0;
    int dead = wait_events(0, &bad);
    while (dead && port_leave(dead, k, false)) {
        dead = wait_events(0, &bad);
    }
    if (dead) {
        report_dead(dead, k, now);
        H.cfg->model->safe_default(H.cfg->model_self, H.ports[dead].cfg->kind,
                                   H.ports[dead].cfg->node_id);
        H.end_reason = "dead";
        return HUB_EXIT_PARTICIPANT;
    }
    return hub_signal ? (H.end_reason = "signal", HUB_EXIT_SIGNAL) : 0;
}

/* A port whose error state the fault engine changed: a SocketCAN error
 * frame on the monitor (the node's controller reporting it; candump on vcan,
 * python-can is_error_frame): error-passive = CRTL + TX_PASSIVE, bus-off =
 * BUSOFF, back to error-active = CRTL + ACTIVE (+ RESTARTED after bus-off);
 * CNT with TEC/REC in data[6..7]; data[5] (controller-specific) = the port. */
static void error_frames(void)
{
    const uint32_t es = FLT_PORT_ERR_PASSIVE | FLT_PORT_BUS_OFF;
    for (int i = 1; i < H.n_ports; i++) {
        hub_port_t *p = &H.ports[i];
        uint32_t now = p->state & es, was = p->err_state;
        if (now == was) {
            continue;
        }
        p->err_state = now;
        hal_can_frame_t f = {.id = HAL_CAN_ERR_FLAG | HUB_ERR_CNT, .dlc = 8};
        if (now & FLT_PORT_BUS_OFF) {
            f.id |= HUB_ERR_BUSOFF;
        } else if (now & FLT_PORT_ERR_PASSIVE) {
            f.id |= HUB_ERR_CRTL;
            f.data[1] = HUB_ERR_CRTL_TX_PASSIVE;
        } else {
            f.id |= HUB_ERR_CRTL | ((was & FLT_PORT_BUS_OFF) ? HUB_ERR_RESTARTED : 0u);
            f.data[1] = HUB_ERR_CRTL_ACTIVE;
        }
        int tec = 0, rec = 0;
        (void)flt_port_counters(H.cfg->flt, i, &tec, &rec);
        f.data[5] = (uint8_t)i;
        f.data[6] = (uint8_t)(tec > 255 ? 255 : (tec < 0 ? 0 : tec));
        f.data[7] = (uint8_t)(rec > 255 ? 255 : (rec < 0 ? 0 : rec));
        port_put(&H.ports[0], &f);
        p->error_frames++;
    }
}

static void inject(uint64_t k)
{
    if (H.cfg->flt == NULL) {
        return;
    }
    hal_can_frame_t fr[64];
    int src[64];
    int n = flt_inject(H.cfg->flt, k, fr, src, 64);
    for (int i = 0; i < n; i++) {
        int s = src[i] >= 0 && src[i] < H.n_ports ? src[i] : 0;
        H.frames_injected++;
        if (is_sim(fr[i].id)) {
            if (s > 0) {
                port_put(&H.ports[s], &fr[i]); /* spoofed sense frame to that node */
            }
        } else {
            enqueue(&fr[i], s, k, k);
        }
    }
}

int hub_run(const hub_cfg_t *cfg)
{
    memset(&H, 0, sizeof H);
    H.cfg = cfg;
    H.ep = -1;
    H.progress_fd = -1;
    if (cfg->progress_path) {
        H.progress_fd = open(cfg->progress_path, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
        if (H.progress_fd < 0) {
            fprintf(stderr, "plant: error: --progress %s: %s\n", cfg->progress_path,
                    strerror(errno));
            return HUB_EXIT_CONFIG;
        }
    }
    hub_signal = 0;
    while (H.run_id == 0) {
        if (getrandom(&H.run_id, sizeof H.run_id, 0) != (ssize_t)sizeof H.run_id) {
            fprintf(stderr, "plant: error: no random run id: %s\n", strerror(errno));
            return HUB_EXIT_CONFIG;
        }
    }
    H.budget_bits = (uint64_t)cfg->tick_us * cfg->bitrate_bps / 1000000u;
    if (H.budget_bits == 0) {
        H.budget_bits = 1;
    }
    struct sigaction sa = {0};
    sa.sa_handler = hub_on_signal; /* no SA_RESTART: waits return EINTR */
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
    if (cfg->cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET((size_t)cfg->cpu, &set);
        if (sched_setaffinity(0, sizeof set, &set) < 0) {
            fprintf(stderr, "plant: error: --cpu %d: %s\n", cfg->cpu, strerror(errno));
            return HUB_EXIT_CONFIG;
        }
    }
    int rc = open_ports();
    if (rc) {
        close_ports();
        return rc;
    }
    if (cfg->traj_log) {
        cfg->model->log_header(cfg->model_self, cfg->traj_log);
        cfg->model->log_row(cfg->model_self, cfg->traj_log, 0.0);
    }
    bool lockstep = !cfg->realtime;
    if (lockstep) {
        rc = wait_hello();
    } else {
        for (int i = 1; i < H.n_ports; i++) {
            H.ports[i].period = H.ports[i].period > 0 ? H.ports[i].period : 1;
        }
    }
    uint64_t k = 0;
    uint32_t prog_every = cfg->progress_every ? cfg->progress_every : 1;
    progress_write(0, "run");
    H.wall_t0_ns = hub_now_ns();
    double dt_s = (double)cfg->tick_us * 1e-6;
    const pm_env_t env = {.actuator_gain = cfg->flt ? hub_env_gain : NULL};
    while (rc == 0 && (cfg->duration_ticks == 0 || k < cfg->duration_ticks)) {
        uint64_t tick_start = lockstep ? hub_now_ns() : 0;
        H.tick = k;
        for (int i = 0; i < H.n_ports; i++) {
            H.ports[i].state = cfg->flt ? flt_port_state(cfg->flt, k, i) : 0u;
        }
        error_frames();
        inject(k);
        route(k);
        int n_due = send_ticks(k, lockstep);
        rc = lockstep ? collect_acks(k, n_due) : pace(k, H.wall_t0_ns);
        if (rc) {
            break;
        }
        end_of_tick(k);
        compact_delayed();
        int sr = cfg->model->step(cfg->model_self, &env, dt_s);
        if (sr < 0) {
            fprintf(stderr, "plant: error: model %s step failed at tick %" PRIu64 ": %s\n",
                    cfg->model->name, k, strerror(-sr));
            H.end_reason = "model_error";
            rc = 1;
            k++;
            break;
        }
        k++;
        if (cfg->traj_log && k % cfg->log_every == 0) {
            cfg->model->log_row(cfg->model_self, cfg->traj_log, (double)k * dt_s);
        }
        if (k % prog_every == 0) {
            progress_write(k, "run");
            logs_flush_every(LOG_FLUSH_NS);
        }
        if (lockstep) {
            hist_add(&H.hist, (double)(hub_now_ns() - tick_start) / 1000.0);
        }
        if (H.end_port > 0) {
            H.end_reason = "host_done"; /* the tick it was sent in is complete */
            break;
        }
    }
    H.wall_end_ns = hub_now_ns();
    uint8_t reason = rc == 0                      ? HUB_STOP_END
                     : rc == HUB_EXIT_SIGNAL      ? HUB_STOP_SIGNAL
                     : H.end_reason && !strcmp(H.end_reason, "dead") ? HUB_STOP_DEAD
                     : rc == HUB_EXIT_PARTICIPANT ? HUB_STOP_DEADLINE
                                                  : HUB_STOP_ERROR;
    send_stop_all(reason);
    if (rc == 0 && H.end_reason == NULL) {
        H.end_reason = "duration_limit"; /* --duration-s cut the run */
    }
    if (cfg->bus_log) {
        fflush(cfg->bus_log);
    }
    if (cfg->traj_log) {
        fflush(cfg->traj_log);
    }
    write_summary(k);
    if (rc == 0) {
        uint64_t n[HUB_INTEGRITY_N];
        char why[512];
        integrity_counts(n);
        integrity_unexpected(n, why, sizeof why);
        if (why[0]) {
            fprintf(stderr, "plant: integrity: %s (no fault script declared them)\n", why);
            rc = HUB_EXIT_INTEGRITY;
        }
    }
    progress_write(k, "end"); /* after the summary: "end" means the summary is there */
    if (H.progress_fd >= 0) {
        close(H.progress_fd);
    }
    close_ports();
    H.cfg = NULL;
    return rc;
}
