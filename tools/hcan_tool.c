/*
 * hcan_tool - send, receive, echo and ping CAN frames through the hcan
 * library (the C side of the transport tests and `hil bench transport`).
 *
 *   hcan_tool send CHANNEL [--count N] [--id-min A] [--id-max B] [--dlc D]
 *                          [--ext] [--rtr] [--mix] [--seed S] [--gap-us U]
 *                          [--batch B] [--print]
 *   hcan_tool recv CHANNEL [--count N] [--idle-ms T] [--quiet] [--json]
 *                          [--filter ID:MASK]
 *   hcan_tool echo CHANNEL [--count N] [--idle-ms T] [--id-offset X]
 *   hcan_tool ping CHANNEL [--count N] [--timeout-ms T]
 *   hcan_tool derive BASE K        (prints hcan_derive_channel(BASE, K))
 *   --create (any mode): open as the port's maker (HCAN_OPEN_CREATE: on shm,
 *   the plant's side that creates the segment; the other end opens without)
 *
 * send: frame i has id id_min + i mod (id_max-id_min+1), dlc D (default
 * i mod 9), data bytes from a xorshift stream seeded with S; --mix cycles
 * standard, extended, standard RTR, extended RTR. --print echoes each frame
 * sent in the recv format. recv prints "# ready" once the bus is open, one
 * line per frame (candump-like: CHANNEL ID [DLC] BYTES | remote request),
 * and a final "# stats rx_frames=.. tx_frames=.. rx_invalid=.. rx_filtered=.."
 * line; it ends after --count frames or --idle-ms (default 2000) without one.
 * ping sends a frame and waits for its echo; prints JSON with the round-trip
 * median and p99 in us. Exit: 0 ok, 1 runtime failure, 2 bad usage/channel.
 */
#include <errno.h>
#include <inttypes.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include "hcan.h"
#include "hil_cli.h"

typedef struct opts {
    const char *mode;
    const char *channel;
    long count;
    uint32_t id_min, id_max;
    int dlc; /* -1: cycle 0..8 */
    bool ext, rtr, mix, print, quiet, json, create;
    uint64_t seed;
    long gap_us;
    int batch;
    long idle_ms;
    long timeout_ms;
    uint32_t id_offset;
    int n_filters;
    hcan_filter_t filters[8];
} opts_t;

#define PROG "hcan_tool"


static uint64_t xorshift(uint64_t *s)
{
    uint64_t x = *s;
    x ^= x << 13;
    x ^= x >> 7;
    x ^= x << 17;
    return *s = x;
}

static void make_frame(const opts_t *o, long i, uint64_t *rng, hal_can_frame_t *f)
{
    bool ext = o->ext, rtr = o->rtr;
    if (o->mix) {
        ext = (i & 1) != 0;
        rtr = (i & 2) != 0;
    }
    uint32_t span = o->id_max - o->id_min + 1;
    uint32_t id = o->id_min + (uint32_t)((uint64_t)i % span);
    id &= ext ? HAL_CAN_EFF_MASK : HAL_CAN_SFF_MASK;
    f->id = id | (ext ? HAL_CAN_EFF_FLAG : 0u) | (rtr ? HAL_CAN_RTR_FLAG : 0u);
    f->dlc = (uint8_t)(o->dlc >= 0 ? o->dlc : (int)(i % 9));
    memset(f->data, 0, sizeof f->data);
    uint64_t r = xorshift(rng);
    if (!rtr) {
        for (int j = 0; j < f->dlc; j++) {
            f->data[j] = (uint8_t)(r >> (8 * j));
        }
    }
}

static void print_frame(const char *ifname, const hal_can_frame_t *f)
{
    char line[96];
    int n;
    if (f->id & HAL_CAN_ERR_FLAG) {
        n = snprintf(line, sizeof line, "%s  %08" PRIX32 "   [%u]  ERRORFRAME", ifname,
                     f->id & HAL_CAN_EFF_MASK, f->dlc);
    } else if (f->id & HAL_CAN_EFF_FLAG) {
        n = snprintf(line, sizeof line, "%s  %08" PRIX32 "   [%u] ", ifname,
                     f->id & HAL_CAN_EFF_MASK, f->dlc);
    } else {
        n = snprintf(line, sizeof line, "%s  %03" PRIX32 "   [%u] ", ifname,
                     f->id & HAL_CAN_SFF_MASK, f->dlc);
    }
    if (!(f->id & HAL_CAN_ERR_FLAG)) {
        if (f->id & HAL_CAN_RTR_FLAG) {
            n += snprintf(line + n, sizeof line - (size_t)n, " remote request");
        } else {
            for (int j = 0; j < f->dlc; j++) {
                n += snprintf(line + n, sizeof line - (size_t)n, " %02X", f->data[j]);
            }
        }
    }
    puts(line);
}

static void parse_args(int argc, char **argv, opts_t *o)
{
    memset(o, 0, sizeof *o);
    o->count = -1;
    o->id_min = 0x100;
    o->id_max = 0x1FF;
    o->dlc = -1;
    o->seed = 1;
    o->batch = 1;
    o->idle_ms = 2000;
    o->timeout_ms = 1000;
    if (argc < 3) {
        cli_usage_error("usage: hcan_tool send|recv|echo|ping CHANNEL [options] (see the source "
                    "header or docs/transport.md)",
                    NULL);
    }
    o->mode = argv[1];
    o->channel = argv[2];
    if (strcmp(o->mode, "send") && strcmp(o->mode, "recv") && strcmp(o->mode, "echo") &&
        strcmp(o->mode, "ping")) {
        cli_usage_error("unknown mode (want send, recv, echo or ping):", o->mode);
    }
    for (int i = 3; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
#define NEEDV()                                   \
    do {                                          \
        if (!v) cli_usage_error("missing value for", a); \
        i++;                                      \
    } while (0)
        if (!strcmp(a, "--count")) {
            NEEDV();
            o->count = cli_long_or_die(a, v, 0, 1000000000L);
        } else if (!strcmp(a, "--id-min")) {
            NEEDV();
            o->id_min = (uint32_t)cli_long_or_die(a, v, 0, 0x1FFFFFFF);
        } else if (!strcmp(a, "--id-max")) {
            NEEDV();
            o->id_max = (uint32_t)cli_long_or_die(a, v, 0, 0x1FFFFFFF);
        } else if (!strcmp(a, "--dlc")) {
            NEEDV();
            o->dlc = (int)cli_long_or_die(a, v, -1, 8);
        } else if (!strcmp(a, "--seed")) {
            NEEDV();
            o->seed = (uint64_t)cli_long_or_die(a, v, 1, 0x7FFFFFFF);
        } else if (!strcmp(a, "--gap-us")) {
            NEEDV();
            o->gap_us = cli_long_or_die(a, v, 0, 10000000);
        } else if (!strcmp(a, "--batch")) {
            NEEDV();
            o->batch = (int)cli_long_or_die(a, v, 1, 1024);
        } else if (!strcmp(a, "--idle-ms")) {
            NEEDV();
            o->idle_ms = cli_long_or_die(a, v, 1, 3600000);
        } else if (!strcmp(a, "--timeout-ms")) {
            NEEDV();
            o->timeout_ms = cli_long_or_die(a, v, 1, 3600000);
        } else if (!strcmp(a, "--id-offset")) {
            NEEDV();
            o->id_offset = (uint32_t)cli_long_or_die(a, v, 0, 0x1FFFFFFF);
        } else if (!strcmp(a, "--filter")) {
            NEEDV();
            char *end;
            unsigned long id = strtoul(v, &end, 16), mask;
            if (*end != ':' || o->n_filters >= 8) {
                cli_usage_error("bad --filter (want hex ID:MASK, ID with 80000000 for extended):", v);
            }
            mask = strtoul(end + 1, &end, 16);
            if (*end) {
                cli_usage_error("bad --filter (want hex ID:MASK):", v);
            }
            o->filters[o->n_filters].id = (uint32_t)id;
            o->filters[o->n_filters].mask = (uint32_t)mask;
            o->n_filters++;
        } else if (!strcmp(a, "--ext")) {
            o->ext = true;
        } else if (!strcmp(a, "--rtr")) {
            o->rtr = true;
        } else if (!strcmp(a, "--mix")) {
            o->mix = true;
        } else if (!strcmp(a, "--print")) {
            o->print = true;
        } else if (!strcmp(a, "--quiet")) {
            o->quiet = true;
        } else if (!strcmp(a, "--json")) {
            o->json = true;
        } else if (!strcmp(a, "--create")) {
            o->create = true;
        } else {
            cli_usage_error("unknown option", a);
        }
#undef NEEDV
    }
    if (o->id_max < o->id_min) {
        cli_usage_error("--id-max is below --id-min", NULL);
    }
    if (!o->ext && !o->mix && o->id_max > 0x7FF) {
        cli_usage_error("standard ids go up to 0x7FF; add --ext for 29-bit ids", NULL);
    }
}

/* The interface part of the channel string, for the candump-like lines. */
static const char *short_name(const char *channel)
{
    const char *c = strchr(channel, ':');
    return c ? c + 1 : channel;
}

static void print_stats(const hcan_t *bus)
{
    hcan_stats_t st;
    hcan_get_stats(bus, &st);
    printf("# stats rx_frames=%" PRIu64 " tx_frames=%" PRIu64 " rx_invalid=%" PRIu64
           " rx_filtered=%" PRIu64 "\n",
           st.rx_frames, st.tx_frames, st.rx_invalid, st.rx_filtered);
}

static int do_send(hcan_t *bus, const opts_t *o)
{
    long count = o->count < 0 ? 1 : o->count;
    uint64_t rng = o->seed * 0x9E3779B97F4A7C15ull;
    hal_can_frame_t frames[1024];
    int64_t t0 = cli_now_ns();
    for (long i = 0; i < count;) {
        int n = 0;
        for (; n < o->batch && i + n < count; n++) {
            make_frame(o, i + n, &rng, &frames[n]);
        }
        int sent = 0;
        while (sent < n) {
            int r = hcan_send_many(bus, frames + sent, n - sent);
            if (r < 0) {
                if (r == -ENOBUFS || r == -EAGAIN) {
                    usleep(100);
                    continue;
                }
                fprintf(stderr, "%s: error: send failed: %s\n", PROG, strerror(-r));
                return 1;
            }
            sent += r;
        }
        if (o->print) {
            for (int j = 0; j < n; j++) {
                print_frame(short_name(o->channel), &frames[j]);
            }
        }
        i += n;
        if (o->gap_us) {
            usleep((useconds_t)o->gap_us);
        }
    }
    double dt = (double)(cli_now_ns() - t0) / 1e9;
    if (o->json) {
        printf("{\"frames\": %ld, \"seconds\": %.6f, \"frames_per_s\": %.1f}\n", count, dt,
               dt > 0 ? (double)count / dt : 0.0);
    }
    print_stats(bus);
    return 0;
}

static int do_recv(hcan_t *bus, const opts_t *o, bool echo)
{
    if (o->n_filters) {
        int r = hcan_set_filters(bus, o->filters, o->n_filters);
        if (r < 0) {
            fprintf(stderr, "%s: error: cannot set filters: %s\n", PROG, strerror(-r));
            return 1;
        }
    }
    /* Tests send 10,000-frame bursts at a receiver that a loaded machine
     * may deschedule: a deep queue (root: beyond rmem_max) keeps them. */
    const int rcvbuf = 64 << 20;
    if (!hcan_is_shm(bus) &&
        setsockopt(hcan_fd(bus), SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, sizeof rcvbuf) < 0) {
        (void)setsockopt(hcan_fd(bus), SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    }
    printf("# ready\n");
    fflush(stdout);
    long n = 0;
    int64_t t_first = 0, t_last = 0;
    while (o->count < 0 || n < o->count) {
        hal_can_frame_t f;
        int r = hcan_recv(bus, &f, o->idle_ms * 1000);
        if (r < 0) {
            fprintf(stderr, "%s: error: receive failed: %s\n", PROG, strerror(-r));
            return 1;
        }
        if (r == 0) {
            break; /* idle */
        }
        t_last = cli_now_ns();
        if (n == 0) {
            t_first = t_last;
        }
        n++;
        if (echo) {
            hal_can_frame_t e = f;
            if (o->id_offset) {
                uint32_t mask = (f.id & HAL_CAN_EFF_FLAG) ? HAL_CAN_EFF_MASK : HAL_CAN_SFF_MASK;
                e.id = (f.id & ~mask) | (((f.id & mask) + o->id_offset) & mask);
            }
            r = hcan_send(bus, &e);
            if (r < 0) {
                fprintf(stderr, "%s: error: send failed: %s\n", PROG, strerror(-r));
                return 1;
            }
        } else if (!o->quiet) {
            print_frame(short_name(o->channel), &f);
        }
    }
    if (o->json) {
        double dt = (double)(t_last - t_first) / 1e9;
        printf("{\"frames\": %ld, \"seconds\": %.6f, \"frames_per_s\": %.1f}\n", n, dt,
               dt > 0 && n > 1 ? (double)(n - 1) / dt : 0.0);
    }
    print_stats(bus);
    return 0;
}

static int cmp_i64(const void *a, const void *b)
{
    int64_t x = *(const int64_t *)a, y = *(const int64_t *)b;
    return (x > y) - (x < y);
}

static int do_ping(hcan_t *bus, const opts_t *o)
{
    long count = o->count < 0 ? 1000 : o->count;
    int64_t *rtt = calloc((size_t)count + 1, sizeof *rtt);
    if (!rtt) {
        return 1;
    }
    hal_can_frame_t f = {.id = o->id_min & HAL_CAN_SFF_MASK, .dlc = 8, .data = {0}};
    for (long i = 0; i < count; i++) {
        memcpy(f.data, &i, sizeof i);
        int64_t t0 = cli_now_ns();
        int r = hcan_send(bus, &f);
        if (r < 0) {
            fprintf(stderr, "%s: error: send failed: %s\n", PROG, strerror(-r));
            free(rtt);
            return 1;
        }
        for (;;) {
            hal_can_frame_t g;
            r = hcan_recv(bus, &g, o->timeout_ms * 1000);
            if (r <= 0) {
                fprintf(stderr, "%s: error: no echo for ping %ld within %ld ms (is `hcan_tool "
                        "echo` running on %s?)\n", PROG, i, o->timeout_ms, o->channel);
                free(rtt);
                return 1;
            }
            if (g.dlc == 8 && memcmp(g.data, &i, sizeof i) == 0) {
                break;
            }
        }
        rtt[i] = cli_now_ns() - t0;
    }
    qsort(rtt, (size_t)count, sizeof *rtt, cmp_i64);
    long p99 = (long)((double)(count - 1) * 0.99 + 0.5);
    printf("{\"pings\": %ld, \"rtt_median_us\": %.2f, \"rtt_p99_us\": %.2f, \"rtt_max_us\": "
           "%.2f}\n",
           count, (double)rtt[count / 2] / 1e3, (double)rtt[p99] / 1e3,
           (double)rtt[count - 1] / 1e3);
    free(rtt);
    return 0;
}

int main(int argc, char **argv)
{
    cli_set_prog(PROG);
    opts_t o;
    if (argc == 4 && !strcmp(argv[1], "derive")) {
        char out[128];
        long k = cli_long_or_die("K", argv[3], 0, 1000000);
        if (hcan_derive_channel(argv[2], (int)k, out, sizeof out) < 0) {
            cli_usage_error("cannot derive a channel from", argv[2]);
        }
        puts(out);
        return 0;
    }
    parse_args(argc, argv, &o);
    hcan_t *bus;
    const char *msg = NULL;
    int rc = hcan_open_ex(&bus, o.channel, o.create ? HCAN_OPEN_CREATE : 0, &msg);
    if (rc < 0) {
        fprintf(stderr, "%s: error: %s\n", PROG, msg ? msg : strerror(-rc));
        return 2;
    }
    if (!strcmp(o.mode, "send")) {
        rc = do_send(bus, &o);
    } else if (!strcmp(o.mode, "recv")) {
        rc = do_recv(bus, &o, false);
    } else if (!strcmp(o.mode, "echo")) {
        rc = do_recv(bus, &o, true);
    } else {
        rc = do_ping(bus, &o);
    }
    fflush(stdout);
    hcan_close(bus);
    return rc;
}
