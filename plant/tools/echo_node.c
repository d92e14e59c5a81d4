/*
 * echo_node.c - build/bin/echo_node: a lockstep participant that does no
 * work. It registers (SIM_HELLO every 50 ms wall until the first SIM_TICK),
 * then answers every SIM_TICK with the I/O frames a joint sends (one
 * JOINT_DRIVE, zeros) and SIM_ACK; SIM_STOP ends it. For the hub tests and
 * `hil bench plant`: the plant's lockstep cost without control work.
 *
 *   echo_node --channel CH --node-id N [--kind echo|joint] [--period P]
 *             [--io-frames N] [--app-id ID] [--idle-timeout-s S] [--watch-pid PID]
 * (--bus is an alias of --channel, as the other node mains spell it.)
 */
#include <errno.h>
#include <signal.h>
#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hcan.h"

#define ECHO_TICK_ID (0x1F000001u | HAL_CAN_EFF_FLAG)
#define ECHO_ACK_ID (0x1F000002u | HAL_CAN_EFF_FLAG)
#define ECHO_HELLO_ID (0x1F000003u | HAL_CAN_EFF_FLAG)
#define ECHO_STOP_ID (0x1F000004u | HAL_CAN_EFF_FLAG)
#define ECHO_DRIVE_ID (0x1F010200u | HAL_CAN_EFF_FLAG)
#define ECHO_MAX_OUT 64

static int fail(const char *what, const char *arg)
{
    fprintf(stderr, "echo_node: error: %s '%s'\n", what, arg);
    return 2;
}

static long num(const char *s, long lo, long hi, int *bad)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 0);
    if (errno || end == s || *end || v < lo || v > hi) {
        *bad = 1;
    }
    return v;
}

static int64_t now_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

int main(int argc, char **argv)
{
    static const struct option opts[] = {
        {"channel", required_argument, 0, 'c'}, {"node-id", required_argument, 0, 'n'},
        {"kind", required_argument, 0, 'k'},    {"period", required_argument, 0, 'p'},
        {"io-frames", required_argument, 0, 'i'}, {"app-id", required_argument, 0, 'a'},
        {"idle-timeout-s", required_argument, 0, 't'}, {"help", no_argument, 0, 'h'},
        {"bus", required_argument, 0, 'c'}, {"watch-pid", required_argument, 0, 'w'},
        {0, 0, 0, 0},
    };
    const char *channel = NULL;
    long node_id = -1, kind = 4, period = 1, io_frames = 1, app_id = -1, idle_s = 60;
    long watch_pid = 0;
    int bad = 0, c;
    opterr = 0;
    while ((c = getopt_long(argc, argv, ":h", opts, NULL)) != -1) {
        switch (c) {
        case 'c': channel = optarg; break;
        case 'n': node_id = num(optarg, 0, 255, &bad); break;
        case 'k':
            kind = !strcmp(optarg, "joint") ? 1 : !strcmp(optarg, "echo") ? 4 : -1;
            if (kind < 0) {
                return fail("--kind: want echo or joint, got", optarg);
            }
            break;
        case 'p': period = num(optarg, 1, 65535, &bad); break;
        case 'i': io_frames = num(optarg, 0, ECHO_MAX_OUT - 2, &bad); break;
        case 'a': app_id = num(optarg, 0, 0x7FF, &bad); break;
        case 't': idle_s = num(optarg, 1, 86400, &bad); break;
        case 'w': watch_pid = num(optarg, 1, 4194304, &bad); break;
        case 'h':
            printf("usage: echo_node --channel CH --node-id N [--kind echo|joint] [--period P]\n"
                   "                 [--io-frames N] [--app-id ID] [--idle-timeout-s S]\n"
                   "                 [--watch-pid PID]\n"
                   "A lockstep participant with no work: HELLO, then per SIM_TICK N I/O frames\n"
                   "(JOINT_DRIVE, zeros; default 1 like a joint), optionally one application\n"
                   "frame with id ID, and SIM_ACK. Exits 0 on SIM_STOP, 1 after S s silence\n"
                   "(default 60) or when process PID is gone.\n");
            return 0;
        default: return fail("unknown option or missing value", argv[optind - 1]);
        }
        if (bad) {
            return fail("bad value for", argv[optind - 2 >= 0 ? optind - 2 : 0]);
        }
    }
    if (channel == NULL || node_id < 0) {
        fprintf(stderr, "echo_node: error: --channel and --node-id are required\n");
        return 2;
    }
    hcan_t *bus;
    const char *err = NULL;
    if (hcan_open(&bus, channel, &err) < 0) {
        fprintf(stderr, "echo_node: error: %s: %s\n", channel, err ? err : "cannot open");
        return 2;
    }
    hal_can_frame_t hello = {.id = ECHO_HELLO_ID, .dlc = 8,
                             .data = {(uint8_t)node_id, (uint8_t)kind, (uint8_t)period,
                                      (uint8_t)(period >> 8), 1}};
    hal_can_frame_t out[ECHO_MAX_OUT];
    int started = 0;
    int64_t last_hello = 0, last_rx = now_us();
    for (;;) {
        if (!started && now_us() - last_hello >= 50000) {
            (void)hcan_send(bus, &hello);
            last_hello = now_us();
        }
        hal_can_frame_t f;
        int r = hcan_recv(bus, &f, started ? 1000000 : 50000);
        if (r < 0) {
            fprintf(stderr, "echo_node: error: receive: %s\n", strerror(-r));
            hcan_close(bus);
            return 1;
        }
        if (r == 0) {
            if (watch_pid > 0 && kill((pid_t)watch_pid, 0) < 0 && errno == ESRCH) {
                fprintf(stderr, "echo_node %ld: watched process %ld is gone, exiting\n", node_id,
                        watch_pid);
                hcan_close(bus);
                return 1;
            }
            if (now_us() - last_rx > idle_s * 1000000) {
                fprintf(stderr, "echo_node %ld: no frame for %ld s, exiting\n", node_id, idle_s);
                hcan_close(bus);
                return 1;
            }
            continue;
        }
        last_rx = now_us();
        if (f.id == ECHO_STOP_ID) {
            break;
        }
        if (f.id != ECHO_TICK_ID) {
            continue; /* sense frames and routed traffic: no work */
        }
        started = 1;
        int n = 0;
        for (long i = 0; i < io_frames; i++) {
            out[n++] = (hal_can_frame_t){.id = ECHO_DRIVE_ID, .dlc = 8,
                                         .data = {0, 0, 0, 0, 0, 0, 0, (uint8_t)node_id}};
        }
        if (app_id >= 0) {
            out[n] = (hal_can_frame_t){.id = (uint32_t)app_id, .dlc = 8};
            memcpy(out[n].data, f.data, 4); /* the tick number: visible in the bus log */
            n++;
        }
        out[n] = (hal_can_frame_t){.id = ECHO_ACK_ID, .dlc = 8};
        memcpy(out[n].data, f.data, 4);
        out[n].data[4] = (uint8_t)n;
        out[n].data[5] = (uint8_t)(n >> 8);
        n++;
        if (hcan_send_many(bus, out, n) != n) {
            fprintf(stderr, "echo_node: error: send failed\n");
            hcan_close(bus);
            return 1;
        }
    }
    hcan_close(bus);
    return 0;
}
