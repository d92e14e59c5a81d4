/*
 * lockstep_probe - the bare transport limit of a lockstep run's shape:
 * 1 master + N child processes, each child on its own derived channel
 * (k = 1..N from --base). Per tick the master sends D frames to every
 * child; each child, having read its D frames, answers U frames; the tick
 * ends when the master has every child's U frames. No work is done, so the
 * result is what the transport alone costs for that shape in this run. The
 * frames are a lockstep run's (hil_dbc.h): a child says SIM_HELLO (kind echo)
 * until the first tick, the last of the D frames is SIM_TICK and the last of
 * the U frames SIM_ACK, the others are D-1 / U-1 I/O frames of L bytes;
 * SIM_STOP ends the children.
 *
 *   lockstep_probe [--nodes N] [--down D] [--up U] [--ticks T] [--transport T]
 *                  [--base CHANNEL] [--pin-cpu C] [--dlc L] [--warmup W] [--batch 0|1]
 *                  [--tick-bell 0|1]
 *
 * --transport udp_multicast (the default: --base), shm (shm ports, hcan_shm.c;
 * --base shm:NAME or a name of its own, unique per probe) or pipe: no hcan,
 * one pipe each way per child and one small write per tick each way (what
 * the kernel's cheapest process hand-off costs; D and U must be 1).
 *
 * Defaults: N 5, D 1, U 1, T 5000, base udp_multicast:239.74.163.2?port=43113,
 * L 8, W 200 warm-up ticks (not timed). --pin-cpu C puts every process on
 * CPU C. --batch 1 makes every child's channel a batched port (?batch=1 on
 * udp_multicast: the D and U frames of a tick go as one datagram each way, as
 * in a lockstep run whose node channels are batched). --tick-bell 1 (the
 * default; shm only) uses the plant's run doorbells (hcan_shm.h: one wake-up
 * for every child's TICK, an ACK countdown whose last ACK wakes the master),
 * 0 a futex per port each way, as without a group. Prints one JSON object: nodes, down, up, ticks, ticks_per_s,
 * us_per_tick (mean), us_per_tick_p50, us_per_tick_p99, frames_per_s, base,
 * pin_cpu, batch, transport, tick_bell (1 when the doorbells were used). Exit 0 ok, 1 runtime failure (e.g. a child stopped answering
 * for 2 s), 2 bad usage or channel.
 */
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "hcan.h"
#include "hcan_shm.h"
#include "hil_cli.h"
#include "hil_dbc.h"

#define MAX_NODES 64
#define ID_HELLO (HAL_CAN_EFF_FLAG | HIL_DBC_SIM_HELLO_FRAME_ID)
#define ID_TICK (HAL_CAN_EFF_FLAG | HIL_DBC_SIM_TICK_FRAME_ID)
#define ID_ACK (HAL_CAN_EFF_FLAG | HIL_DBC_SIM_ACK_FRAME_ID)
#define ID_STOP (HAL_CAN_EFF_FLAG | HIL_DBC_SIM_STOP_FRAME_ID)
/* I/O frames besides SIM_TICK / SIM_ACK: simulation ids no DBC frame uses */
#define ID_DOWN (HAL_CAN_EFF_FLAG | 0x1F000100u)
#define ID_UP (HAL_CAN_EFF_FLAG | 0x1F000200u)
#define PROBE_PROTO_VERSION 1
#define PROBE_TICK_US 1000u
#define STALL_US 2000000

#define PROG "lockstep_probe"

typedef struct opts {
    int nodes, down, up, dlc, pin_cpu, batch, tick_bell;
    long ticks, warmup;
    const char *base;
    const char *transport;
} opts_t;




static void pin(int cpu)
{
    if (cpu >= 0) {
        cpu_set_t set;
        CPU_ZERO(&set);
        CPU_SET((size_t)cpu, &set);
        if (sched_setaffinity(0, sizeof set, &set) < 0) {
            fprintf(stderr, "%s: error: cannot pin to CPU %d: %s\n", PROG, cpu, strerror(errno));
            exit(2);
        }
    }
}

/* Channel k of the run: derived from the base, batched with --batch 1. */
static int probe_channel(const opts_t *o, int k, char *ch, int len)
{
    int r = hcan_derive_channel(o->base, k, ch, len);
    if (r == 0 && o->batch && strncmp(ch, "udp_multicast:", 14) == 0) {
        size_t n = strlen(ch);
        if (n + 8 >= (size_t)len) {
            return -ENAMETOOLONG;
        }
        memcpy(ch + n, "&batch=1", 9);
    }
    return r;
}

/* Child k: SIM_HELLO every 10 ms until the first down frame; then per tick
 * read D frames (the last is SIM_TICK) and answer U frames (the last is
 * SIM_ACK for that tick). */
static int child_main(const opts_t *o, int k)
{
    char ch[128];
    hcan_t *bus;
    const char *msg = NULL;
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (probe_channel(o, k, ch, sizeof ch) < 0 || hcan_open(&bus, ch, &msg) < 0) {
        fprintf(stderr, "%s: error: child %d: %s\n", PROG, k, msg ? msg : "bad channel");
        return 1;
    }
    hal_can_frame_t up[64];
    for (int j = 0; j < o->up - 1; j++) {
        memset(&up[j], 0, sizeof up[j]);
        up[j].id = ID_UP + (uint32_t)j;
        up[j].dlc = (uint8_t)o->dlc;
    }
    hal_can_frame_t *ack = &up[o->up - 1];
    *ack = (hal_can_frame_t){.id = ID_ACK, .dlc = HIL_DBC_SIM_ACK_LENGTH};
    hal_can_frame_t h = {.id = ID_HELLO, .dlc = HIL_DBC_SIM_HELLO_LENGTH};
    const struct hil_dbc_sim_hello_t hm = {.node_id = (uint8_t)k,
                                           .node_kind = HIL_DBC_SIM_HELLO_NODE_KIND_ECHO_CHOICE,
                                           .period_ticks = 1,
                                           .proto_version = PROBE_PROTO_VERSION};
    (void)hil_dbc_sim_hello_pack(h.data, &hm, sizeof h.data);
    bool started = false;
    int got = 0;
    for (;;) {
        hal_can_frame_t f;
        int r = hcan_recv(bus, &f, started ? STALL_US : 10000);
        if (r < 0) {
            return 1;
        }
        if (r == 0) {
            if (started) {
                return 1; /* master gone */
            }
            (void)hcan_send(bus, &h);
            continue;
        }
        if (f.id == ID_STOP) {
            break;
        }
        if ((f.id & ~0xFFu) != ID_DOWN && f.id != ID_TICK) {
            continue;
        }
        started = true;
        if (++got < o->down) {
            continue;
        }
        got = 0;
        struct hil_dbc_sim_tick_t tm;
        if (f.id != ID_TICK || hil_dbc_sim_tick_unpack(&tm, f.data, f.dlc) != 0) {
            return 1; /* the D-th frame of a tick is its SIM_TICK */
        }
        const struct hil_dbc_sim_ack_t am = {.tick = tm.tick,
                                             .frames_sent = (uint16_t)(o->up - 1)};
        (void)hil_dbc_sim_ack_pack(ack->data, &am, sizeof ack->data);
        if (hcan_send_many(bus, up, o->up) != o->up) {
            return 1;
        }
    }
    hcan_close(bus);
    return 0;
}

static int cmp_i64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

static void kill_children(const pid_t *pids, int n)
{
    for (int i = 0; i < n; i++) {
        if (pids[i] > 0) {
            kill(pids[i], SIGKILL);
            waitpid(pids[i], NULL, 0);
        }
    }
}

/* Wait for a readable port: poll on sockets, one futex_waitv on shm ports
 * (there every port counts as readable afterwards). > 0 ready, 0 timeout. */
static int probe_wait(hcan_t **bus, struct pollfd *pfd, int n, bool shm, int timeout_ms)
{
    if (!shm) {
        return poll(pfd, (nfds_t)n, timeout_ms);
    }
    int r = hcan_wait_many(bus, n, (int64_t)timeout_ms * 1000);
    for (int k = 0; k < n; k++) {
        pfd[k].revents = r > 0 ? POLLIN : 0;
    }
    return r;
}

/* --transport pipe: a master and N children, one pipe each way per child;
 * per tick the master writes the tick number (8 bytes) to every child, each
 * child writes it back, the tick ends when every answer is read. */
static int pipe_probe(const opts_t *o)
{
    int down[MAX_NODES][2], up[MAX_NODES][2];
    pid_t pids[MAX_NODES] = {0};
    for (int k = 0; k < o->nodes; k++) {
        if (pipe2(down[k], O_CLOEXEC) < 0 || pipe2(up[k], O_CLOEXEC) < 0) {
            fprintf(stderr, "%s: error: pipe: %s\n", PROG, strerror(errno));
            return 1;
        }
    }
    for (int k = 0; k < o->nodes; k++) {
        pid_t p = fork();
        if (p < 0) {
            kill_children(pids, o->nodes);
            fprintf(stderr, "%s: error: fork: %s\n", PROG, strerror(errno));
            return 1;
        }
        if (p == 0) {
            prctl(PR_SET_PDEATHSIG, SIGKILL);
            uint64_t t;
            while (read(down[k][0], &t, sizeof t) == (ssize_t)sizeof t && t != UINT64_MAX) {
                if (write(up[k][1], &t, sizeof t) != (ssize_t)sizeof t) {
                    _exit(1);
                }
            }
            _exit(0);
        }
        pids[k] = p;
    }
    struct pollfd pfd[MAX_NODES];
    for (int k = 0; k < o->nodes; k++) {
        pfd[k] = (struct pollfd){.fd = up[k][0], .events = POLLIN};
    }
    long total = o->warmup + o->ticks;
    int64_t *dt = calloc((size_t)o->ticks, sizeof *dt);
    int64_t t_start = 0;
    int rc = dt ? 0 : 1;
    for (long t = 0; t < total && rc == 0; t++) {
        int64_t t0 = cli_now_ns();
        if (t == o->warmup) {
            t_start = t0;
        }
        uint64_t v = (uint64_t)t;
        bool got[MAX_NODES] = {false};
        for (int k = 0; k < o->nodes && rc == 0; k++) {
            rc = write(down[k][1], &v, sizeof v) == (ssize_t)sizeof v ? 0 : 1;
        }
        int done = 0;
        while (done < o->nodes && rc == 0) {
            if (poll(pfd, (nfds_t)o->nodes, STALL_US / 1000) <= 0) {
                fprintf(stderr, "%s: error: tick %ld: a child stopped answering\n", PROG, t);
                rc = 1;
                break;
            }
            for (int k = 0; k < o->nodes; k++) {
                uint64_t a;
                if (!got[k] && (pfd[k].revents & POLLIN) &&
                    read(up[k][0], &a, sizeof a) == (ssize_t)sizeof a && a == v) {
                    got[k] = true;
                    done++;
                }
            }
        }
        if (t >= o->warmup) {
            dt[t - o->warmup] = cli_now_ns() - t0;
        }
    }
    int64_t t_total = cli_now_ns() - t_start;
    const uint64_t stop = UINT64_MAX;
    for (int k = 0; k < o->nodes; k++) {
        (void)!write(down[k][1], &stop, sizeof stop);
    }
    for (int k = 0; k < o->nodes; k++) {
        int st = 0;
        if (rc) {
            kill(pids[k], SIGKILL);
        }
        waitpid(pids[k], &st, 0);
    }
    if (rc == 0) {
        qsort(dt, (size_t)o->ticks, sizeof *dt, cmp_i64);
        double secs = (double)t_total / 1e9;
        long p99 = (long)((double)(o->ticks - 1) * 0.99 + 0.5);
        printf("{\"nodes\": %d, \"down\": 1, \"up\": 1, \"ticks\": %ld, \"ticks_per_s\": %.1f, "
               "\"us_per_tick\": %.2f, \"us_per_tick_p50\": %.2f, \"us_per_tick_p99\": %.2f, "
               "\"frames_per_s\": %.1f, \"base\": \"pipe\", \"pin_cpu\": %d, \"batch\": 0, "
               "\"transport\": \"pipe\"}\n",
               o->nodes, o->ticks, (double)o->ticks / secs, secs * 1e6 / (double)o->ticks,
               (double)dt[o->ticks / 2] / 1e3, (double)dt[p99] / 1e3,
               (double)o->ticks * o->nodes * 2 / secs, o->pin_cpu);
    }
    free(dt);
    return rc;
}


int main(int argc, char **argv)
{
    cli_set_prog(PROG);
    opts_t o = {5, 1, 1, 8, -1, 0, 1, 5000, 200, "udp_multicast:239.74.163.2?port=43113",
                "udp_multicast"};
    bool base_given = false;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!v) {
            cli_usage_error(strncmp(a, "--", 2) ? "unexpected argument" : "missing value for", a);
        }
        i++;
        if (!strcmp(a, "--nodes")) {
            o.nodes = (int)cli_long_or_die(a, v, 1, MAX_NODES);
        } else if (!strcmp(a, "--down")) {
            o.down = (int)cli_long_or_die(a, v, 1, 64);
        } else if (!strcmp(a, "--up")) {
            o.up = (int)cli_long_or_die(a, v, 1, 64);
        } else if (!strcmp(a, "--ticks")) {
            o.ticks = cli_long_or_die(a, v, 1, 100000000L);
        } else if (!strcmp(a, "--warmup")) {
            o.warmup = cli_long_or_die(a, v, 0, 1000000L);
        } else if (!strcmp(a, "--dlc")) {
            o.dlc = (int)cli_long_or_die(a, v, 4, 8);
        } else if (!strcmp(a, "--pin-cpu")) {
            o.pin_cpu = (int)cli_long_or_die(a, v, 0, 1023);
        } else if (!strcmp(a, "--batch")) {
            o.batch = (int)cli_long_or_die(a, v, 0, 1);
        } else if (!strcmp(a, "--tick-bell")) {
            o.tick_bell = (int)cli_long_or_die(a, v, 0, 1);
        } else if (!strcmp(a, "--base")) {
            o.base = v;
            base_given = true;
        } else if (!strcmp(a, "--transport")) {
            o.transport = v;
        } else {
            cli_usage_error("unknown option", a);
        }
    }
    pin(o.pin_cpu);
    if (!strcmp(o.transport, "pipe")) {
        if (o.down != 1 || o.up != 1) {
            cli_usage_error("--transport pipe takes one frame each way (--down 1 --up 1)",
                            o.transport);
        }
        return pipe_probe(&o);
    }
    bool shm = !strcmp(o.transport, "shm");
    if (!shm && strcmp(o.transport, "udp_multicast")) {
        cli_usage_error("--transport must be udp_multicast, shm or pipe", o.transport);
    }
    char shm_base[64];
    if (shm && !base_given) {
        unsigned rnd = (unsigned)(cli_now_ns() ^ ((int64_t)getpid() << 20));
        snprintf(shm_base, sizeof shm_base, "shm:probe-%d-%08x", (int)getpid(), rnd);
        o.base = shm_base;
    } else if (shm != (strncmp(o.base, "shm:", 4) == 0)) {
        cli_usage_error("--base does not match --transport", o.base);
    }

    /* The master's end of every child's channel, opened before the fork so
     * that a bad base fails once, in the parent, with one line. */
    hcan_t *bus[MAX_NODES];
    struct pollfd pfd[MAX_NODES];
    for (int k = 1; k <= o.nodes; k++) {
        char ch[128];
        const char *msg = NULL;
        if (probe_channel(&o, k, ch, sizeof ch) < 0) {
            cli_usage_error("cannot derive a channel from --base", o.base);
        }
        int r = hcan_open_ex(&bus[k - 1], ch, HCAN_OPEN_CREATE, &msg);
        if (r < 0) {
            fprintf(stderr, "%s: error: %s\n", PROG, msg ? msg : strerror(-r));
            return 2;
        }
        pfd[k - 1].fd = hcan_fd(bus[k - 1]);
        pfd[k - 1].events = POLLIN;
    }
    /* shm: the plant's run doorbells (hcan_shm.h), unless --tick-bell 0 */
    hcan_shm_group_t *grp = NULL;
    if (shm && o.tick_bell) {
        int r = hcan_shm_group_open(&grp, bus, o.nodes, ID_ACK);
        if (r < 0) {
            fprintf(stderr, "%s: error: shm doorbells: %s\n", PROG, strerror(-r));
            return 1;
        }
    }
    fflush(stdout);
    pid_t pids[MAX_NODES] = {0};
    for (int k = 1; k <= o.nodes; k++) {
        pid_t p = fork();
        if (p < 0) {
            kill_children(pids, o.nodes);
            fprintf(stderr, "%s: error: fork: %s\n", PROG, strerror(errno));
            return 1;
        }
        if (p == 0) {
            for (int j = 0; j < o.nodes; j++) {
                /* the child's copies of the master's sockets; an shm port stays
                 * mapped (closing the owner's copy would unlink the name) */
                if (!shm) {
                    hcan_close(bus[j]);
                }
            }
            _exit(child_main(&o, k));
        }
        pids[k - 1] = p;
    }

    /* Wait for every child's HELLO. */
    bool hello[MAX_NODES] = {false};
    int n_hello = 0;
    int64_t t_end = cli_now_ns() + 10 * 1000000000LL;
    while (n_hello < o.nodes) {
        if (cli_now_ns() > t_end) {
            kill_children(pids, o.nodes);
            fprintf(stderr, "%s: error: children did not say hello within 10 s\n", PROG);
            return 1;
        }
        (void)probe_wait(bus, pfd, o.nodes, shm, 100);
        for (int k = 0; k < o.nodes; k++) {
            hal_can_frame_t f;
            while (hcan_recv(bus[k], &f, 0) == 1) {
                if (f.id == ID_HELLO && !hello[k]) {
                    hello[k] = true;
                    n_hello++;
                }
            }
        }
    }

    hal_can_frame_t down[64];
    for (int j = 0; j < o.down - 1; j++) {
        memset(&down[j], 0, sizeof down[j]);
        down[j].id = ID_DOWN + (uint32_t)j;
        down[j].dlc = (uint8_t)o.dlc;
    }
    hal_can_frame_t *tick_f = &down[o.down - 1];
    *tick_f = (hal_can_frame_t){.id = ID_TICK, .dlc = HIL_DBC_SIM_TICK_LENGTH};
    long total = o.warmup + o.ticks;
    int64_t *dt = calloc((size_t)o.ticks, sizeof *dt);
    int got[MAX_NODES];
    int64_t t_start = 0;
    int rc = 0;
    for (long t = 0; t < total && rc == 0; t++) {
        int64_t t0 = cli_now_ns();
        if (t == o.warmup) {
            t_start = t0;
        }
        const struct hil_dbc_sim_tick_t tm = {.tick = (uint32_t)t, .tick_us = PROBE_TICK_US};
        (void)hil_dbc_sim_tick_pack(tick_f->data, &tm, sizeof tick_f->data);
        if (grp) {
            /* as the plant: every child owes its ACK, one wake-up for all */
            hcan_shm_group_expect(grp, o.nodes);
            hcan_shm_group_defer(grp);
        }
        for (int k = 0; k < o.nodes; k++) {
            if (hcan_send_many(bus[k], down, o.down) != o.down) {
                fprintf(stderr, "%s: error: send to child %d failed\n", PROG, k + 1);
                rc = 1;
            }
            got[k] = 0;
        }
        if (grp) {
            hcan_shm_group_wake(grp);
        }
        int done = 0;
        while (done < o.nodes && rc == 0) {
            /* frames a batched port already holds count as readable */
            bool buffered = false;
            for (int k = 0; k < o.nodes; k++) {
                buffered = buffered || (got[k] < o.up && hcan_pending(bus[k]));
            }
            /* shm: as the plant, sleep until the last child not done rings
             * (the others have usually answered by then: one wake-up a tick) */
            int last = o.nodes - 1;
            while (shm && last > 0 && got[last] == o.up) {
                last--;
            }
            int pr = shm && grp && hcan_shm_group_left(grp) > 0
                         ? hcan_shm_group_wait(grp, buffered ? 0 : STALL_US)
                     : shm ? probe_wait(&bus[last], &pfd[last], 1, true,
                                        buffered ? 0 : STALL_US / 1000)
                           : probe_wait(bus, pfd, o.nodes, shm, buffered ? 0 : STALL_US / 1000);
            if (shm && pr > 0) {
                for (int k = 0; k < o.nodes; k++) {
                    pfd[k].revents = POLLIN;
                }
            }
            if (pr < 0 || (pr == 0 && !buffered)) {
                fprintf(stderr, "%s: error: tick %ld: a child stopped answering\n", PROG, t);
                rc = 1;
                break;
            }
            for (int k = 0; k < o.nodes; k++) {
                if (!(pfd[k].revents & POLLIN) && !hcan_pending(bus[k])) {
                    continue;
                }
                hal_can_frame_t f;
                while (got[k] < o.up && hcan_recv(bus[k], &f, 0) == 1) {
                    struct hil_dbc_sim_ack_t am;
                    bool mine = (f.id & ~0xFFu) == ID_UP ||
                                (f.id == ID_ACK &&
                                 hil_dbc_sim_ack_unpack(&am, f.data, f.dlc) == 0 &&
                                 am.tick == (uint32_t)t);
                    if (mine) {
                        if (++got[k] == o.up) {
                            done++;
                        }
                    }
                }
            }
        }
        if (t >= o.warmup && dt) {
            dt[t - o.warmup] = cli_now_ns() - t0;
        }
    }
    int64_t t_total = cli_now_ns() - t_start;
    hal_can_frame_t stop = {.id = ID_STOP, .dlc = HIL_DBC_SIM_STOP_LENGTH};
    const struct hil_dbc_sim_stop_t sm = {.reason = 0};
    (void)hil_dbc_sim_stop_pack(stop.data, &sm, sizeof stop.data);
    for (int k = 0; k < o.nodes; k++) {
        (void)hcan_send(bus[k], &stop);
    }
    for (int k = 0; k < o.nodes; k++) {
        int st = 0;
        /* A child that missed STOP (rc != 0) is killed rather than awaited. */
        if (rc) {
            kill(pids[k], SIGKILL);
        }
        waitpid(pids[k], &st, 0);
        if (rc == 0 && !(WIFEXITED(st) && WEXITSTATUS(st) == 0)) {
            fprintf(stderr, "%s: error: child %d failed\n", PROG, k + 1);
            rc = 1;
        }
    }
    if (rc == 0 && dt) {
        qsort(dt, (size_t)o.ticks, sizeof *dt, cmp_i64);
        double secs = (double)t_total / 1e9;
        long p99 = (long)((double)(o.ticks - 1) * 0.99 + 0.5);
        printf("{\"nodes\": %d, \"down\": %d, \"up\": %d, \"ticks\": %ld, \"ticks_per_s\": %.1f, "
               "\"us_per_tick\": %.2f, \"us_per_tick_p50\": %.2f, \"us_per_tick_p99\": %.2f, "
               "\"frames_per_s\": %.1f, \"base\": \"%s\", \"pin_cpu\": %d, \"batch\": %d, "
               "\"transport\": \"%s\", \"tick_bell\": %d}\n",
               o.nodes, o.down, o.up, o.ticks, (double)o.ticks / secs, secs * 1e6 / (double)o.ticks,
               (double)dt[o.ticks / 2] / 1e3, (double)dt[p99] / 1e3,
               (double)o.ticks * o.nodes * (o.down + o.up) / secs, o.base, o.pin_cpu,
               o.batch, o.transport, grp != NULL);
    }
    free(dt);
    hcan_shm_group_close(grp);
    for (int k = 0; k < o.nodes; k++) {
        hcan_close(bus[k]);
    }
    return rc;
}
