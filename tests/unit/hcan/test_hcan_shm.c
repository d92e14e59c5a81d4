/*
 * test_hcan_shm - the shm transport (tools/lib/hcan/hcan_shm.c): channel
 * strings, a port's two rings and doorbells between processes, filters,
 * a full ring, a second participant refused, stale segments of a killed
 * plant replaced, a plant that dies seen by its node (-EPIPE, no hang), the
 * names unlinked on close, and the run's doorbells (hcan_shm.h: one tick
 * bell, the ACK countdown). Needs /dev/shm, no network.
 */
#include <errno.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <fcntl.h>
#include <sys/mman.h>

#include "check.h"
#include "hcan.h"
#include "hcan_shm.h"
#include "hcan_shm_layout.h"

static char g_name[80];

static const char *chan(const char *suffix)
{
    snprintf(g_name, sizeof g_name, "shm:hcan-test-%d-%s", (int)getpid(), suffix);
    return g_name;
}

static bool seg_exists(const char *channel)
{
    char path[128];
    struct stat st;
    snprintf(path, sizeof path, "/dev/shm/%s", channel + strlen("shm:"));
    return stat(path, &st) == 0;
}

static int64_t now_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

static void test_channels(void)
{
    char out[96];
    CHECK_EQ(hcan_derive_channel("shm:hil-1-2", 0, out, sizeof out), 0);
    CHECK(strcmp(out, "shm:hil-1-2-0") == 0, ": %s", out);
    CHECK_EQ(hcan_derive_channel("shm:hil-1-2", 7, out, sizeof out), 0);
    CHECK(strcmp(out, "shm:hil-1-2-7") == 0, ": %s", out);
    const char *bad[] = {"shm:", "shm:a/b", "shm:.hidden", "shm:a?port=3", "shm:a b",
                         "shm:0123456789012345678901234567890123456789012345678901234567890"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        hcan_t *b = NULL;
        const char *err = NULL;
        int r = hcan_open(&b, bad[i], &err);
        CHECK(r < 0 && b == NULL && err != NULL, ": %s -> %d", bad[i], r);
        if (err) {
            CHECK(strstr(err, "shm") != NULL, ": %s", err);
        }
    }
    hcan_t *b = NULL;
    const char *err = NULL;
    CHECK(hcan_open(&b, "can:x", &err) < 0 && strstr(err, "shm") != NULL);
}

/* Both sides in one process: open before the plant, attach, frames both
 * ways with their fields, sources, filters, a full ring, a second node. */
static void test_one_process(void)
{
    const char *ch = chan("a");
    char name[80];
    snprintf(name, sizeof name, "%s", ch);
    hcan_t *node = NULL, *plant = NULL, *other = NULL;
    const char *err = NULL;
    CHECK_EQ(hcan_open(&node, name, &err), 0);
    CHECK_EQ(hcan_is_shm(node), 1);
    CHECK_EQ(hcan_fd(node), -EOPNOTSUPP);
    hal_can_frame_t f = {0x123, 2, {1, 2}}, g;
    CHECK_EQ(hcan_send(node, &f), 0);           /* nobody there: lost, not an error */
    CHECK_EQ(hcan_recv(node, &g, 0), 0);
    CHECK_EQ(hcan_open_ex(&plant, name, HCAN_OPEN_CREATE, &err), 0);
    CHECK(seg_exists(name));
    hcan_t *again = NULL;
    CHECK_EQ(hcan_open_ex(&again, name, HCAN_OPEN_CREATE, &err), -EBUSY);
    CHECK(again == NULL && strstr(err, "live plant") != NULL, ": %s", err);
    CHECK_EQ(hcan_recv(plant, &g, 0), 0);       /* the frame before the plant is lost */
    /* the node attaches on its next call; what the port held before is not its */
    CHECK_EQ(hcan_recv(node, &g, 0), 0);

    hal_can_frame_t down[3] = {{0x7ff, 8, {1, 2, 3, 4, 5, 6, 7, 8}},
                               {HAL_CAN_EFF_FLAG | 0x1abcdef0, 3, {9, 8, 7}},
                               {HAL_CAN_RTR_FLAG | 0x10, 4, {0}}};
    CHECK_EQ(hcan_send_many(plant, down, 3), 3);
    for (int i = 0; i < 3; i++) {
        CHECK_EQ(hcan_recv(node, &g, 1000000), 1);
        CHECK(g.id == down[i].id && g.dlc == down[i].dlc &&
              memcmp(g.data, down[i].data, down[i].dlc) == 0, ": frame %d", i);
        CHECK(hcan_last_source(node) != 0);
        CHECK(hcan_last_timestamp(node) > 1.6e9);
    }
    CHECK_EQ(hcan_pending(node), 0);
    /* a second participant on a held port is refused with one line */
    CHECK(hcan_open(&other, name, &err) == -EBUSY && other == NULL);
    CHECK(err != NULL && strstr(err, "another live participant") != NULL);

    hal_can_frame_t up[2] = {{0x201, 1, {0x42}}, {0x301, 0, {0}}};
    CHECK_EQ(hcan_send_many(node, up, 2), 2);
    CHECK_EQ(hcan_pending(plant), 1);
    CHECK_EQ(hcan_recv(plant, &g, 0), 1);
    CHECK(g.id == 0x201 && g.dlc == 1 && g.data[0] == 0x42);
    uint64_t src = hcan_last_source(plant);
    CHECK(src != 0);
    CHECK_EQ(hcan_recv(plant, &g, 0), 1);
    CHECK(g.id == 0x301 && hcan_last_source(plant) == src);
    CHECK_EQ(hcan_recv(plant, &g, 0), 0);

    /* invalid frames are refused at the sender */
    hal_can_frame_t badf = {0x800, 1, {0}};
    CHECK_EQ(hcan_send(node, &badf), -EINVAL);

    /* acceptance filters, error frames bypass them */
    hcan_filter_t flt = {0x100, 0x700};
    CHECK_EQ(hcan_set_filters(node, &flt, 1), 0);
    hal_can_frame_t mix[3] = {{0x105, 0, {0}}, {0x205, 0, {0}}, {HAL_CAN_ERR_FLAG | 4, 8, {0}}};
    CHECK_EQ(hcan_send_many(plant, mix, 3), 3);
    CHECK_EQ(hcan_recv(node, &g, 0), 1);
    CHECK_EQ(g.id, 0x105u);
    CHECK_EQ(hcan_recv(node, &g, 0), 1);
    CHECK_EQ(g.id, HAL_CAN_ERR_FLAG | 4u);
    CHECK_EQ(hcan_recv(node, &g, 0), 0);
    hcan_stats_t st;
    hcan_get_stats(node, &st);
    CHECK_EQ(st.rx_filtered, 1u);
    CHECK_EQ(st.rx_frames, 5u);

    /* a full ring takes what fits, then -ENOBUFS; nothing is overwritten */
    static hal_can_frame_t many[4096];
    for (int i = 0; i < 4096; i++) {
        many[i] = (hal_can_frame_t){(uint32_t)(i & 0x7ff), 2, {(uint8_t)i, (uint8_t)(i >> 8)}};
    }
    int sent = hcan_send_many(plant, many, 4096);
    CHECK(sent > 0 && sent < 4096, ": %d", sent);
    CHECK_EQ(hcan_send_many(plant, many, 1), -ENOBUFS);
    CHECK_EQ(hcan_set_filters(node, NULL, 0), 0);
    int got = 0, in_order = 1;
    while (hcan_recv(node, &g, 0) == 1) {
        in_order &= g.data[0] == (uint8_t)got && g.data[1] == (uint8_t)(got >> 8);
        got++;
    }
    CHECK_EQ(got, sent);
    CHECK(in_order);

    /* the timeout of a wait holds (no frame, no hang) */
    int64_t t0 = now_us();
    CHECK_EQ(hcan_recv(node, &g, 20000), 0);
    int64_t dt = now_us() - t0;
    CHECK(dt >= 19000 && dt < 500000, ": %lld us", (long long)dt);
    hcan_t *w[1] = {plant};
    t0 = now_us();
    CHECK_EQ(hcan_wait_many(w, 1, 20000), 0);
    dt = now_us() - t0;
    CHECK(dt >= 19000 && dt < 500000, ": %lld us", (long long)dt);

    hcan_close(node);
    hcan_close(plant);
    CHECK(!seg_exists(name)); /* the plant's close unlinks */
    CHECK_EQ(hcan_shm_unlink(name), -ENOENT);
    CHECK_EQ(hcan_shm_unlink("udp_multicast:239.1.1.1"), -EINVAL);
}

/* A node process echoes every frame it gets, sleeping on its doorbell; the
 * plant side waits with hcan_wait_many. Round trips in lockstep shape. */
static void test_two_processes(void)
{
    char name[80];
    snprintf(name, sizeof name, "%s", chan("b"));
    const int rounds = 2000;
    hcan_t *p = NULL;
    CHECK_EQ(hcan_open_ex(&p, name, HCAN_OPEN_CREATE, NULL), 0);
    pid_t pid = fork();
    if (pid == 0) {
        hcan_t *n = NULL;
        hal_can_frame_t f = {0x700, 0, {0}};
        if (hcan_open(&n, name, NULL) < 0 || hcan_send(n, &f) != 0) {
            _exit(10);
        }
        for (int i = 0; i < rounds; i++) {
            if (hcan_recv(n, &f, 5000000) != 1) {
                _exit(11);
            }
            f.id += 1;
            if (hcan_send(n, &f) != 0) {
                _exit(12);
            }
        }
        hcan_close(n);
        _exit(0);
    }
    hal_can_frame_t f, g;
    hcan_t *w[1] = {p};
    CHECK_EQ(hcan_wait_many(w, 1, 5000000), 1);
    CHECK(hcan_recv(p, &g, 0) == 1 && g.id == 0x700); /* the node is there */
    int ok = 0;
    for (int i = 0; i < rounds; i++) {
        f = (hal_can_frame_t){(uint32_t)(i & 0x3ff), 4, {(uint8_t)i}};
        CHECK_EQ(hcan_send(p, &f), 0);
        int r = 0;
        while ((r = hcan_recv(p, &g, 0)) == 0 && hcan_wait_many(w, 1, 2000000) == 1) {
        }
        if (r != 1 || g.id != f.id + 1 || g.data[0] != (uint8_t)i) {
            break;
        }
        ok++;
    }
    int st = 0;
    waitpid(pid, &st, 0);
    CHECK_EQ(ok, rounds);
    CHECK(WIFEXITED(st) && WEXITSTATUS(st) == 0, ": status %d", st);
    hcan_close(p);
    CHECK(!seg_exists(name));
}

/* A plant killed with SIGKILL leaves its segment: a node does not attach to
 * it (waits for the new one), a new plant replaces it. A plant that dies
 * under an attached node: the node's wait returns -EPIPE. */
static void test_stale_and_dead(void)
{
    char name[80];
    snprintf(name, sizeof name, "%s", chan("c"));
    int ready[2];
    CHECK_EQ(pipe(ready), 0);
    pid_t pid = fork();
    if (pid == 0) {
        hcan_t *p = NULL;
        if (hcan_open_ex(&p, name, HCAN_OPEN_CREATE, NULL) < 0) {
            _exit(10);
        }
        char c = 'r';
        (void)write(ready[1], &c, 1);
        pause();
        _exit(0);
    }
    char c = 0;
    CHECK_EQ(read(ready[0], &c, 1), 1);
    hcan_t *node = NULL;
    CHECK_EQ(hcan_open(&node, name, NULL), 0);
    hal_can_frame_t g;
    CHECK_EQ(hcan_recv(node, &g, 0), 0); /* attached, nothing yet */
    kill(pid, SIGKILL);
    waitpid(pid, NULL, 0);
    int64_t t0 = now_us();
    CHECK_EQ(hcan_recv(node, &g, 5000000), -EPIPE);
    CHECK(now_us() - t0 < 1000000, ": %lld us", (long long)(now_us() - t0));
    hcan_close(node);
    CHECK(seg_exists(name)); /* the killed plant could not unlink it */

    /* a node opening the stale name does not attach to the dead segment */
    CHECK_EQ(hcan_open(&node, name, NULL), 0);
    CHECK_EQ(hcan_recv(node, &g, 30000), 0);
    /* a new plant replaces it, and the waiting node attaches to the new one */
    hcan_t *p = NULL;
    CHECK_EQ(hcan_open_ex(&p, name, HCAN_OPEN_CREATE, NULL), 0);
    CHECK_EQ(hcan_recv(node, &g, 0), 0); /* attaches (a port's old frames are dropped then) */
    hal_can_frame_t f = {0x55, 1, {0x5a}};
    CHECK_EQ(hcan_send(p, &f), 0);
    CHECK_EQ(hcan_recv(node, &g, 1000000), 1);
    CHECK(g.id == 0x55 && g.data[0] == 0x5a);
    hcan_close(node);
    hcan_close(p);
    CHECK(!seg_exists(name));
    close(ready[0]);
    close(ready[1]);
}

/* A participant that is not hcan writes nonsense into the segment: a head
 * far past the tail is dropped in one step (no 2^31 skipped records), a bad
 * record is counted, never a frame; a tail moved past the head stops the
 * plant's sends (-ENOBUFS), never an overwrite of memory outside the ring. */
static void test_hostile_writer(void)
{
    char name[80];
    snprintf(name, sizeof name, "%s", chan("d"));
    hcan_t *p = NULL, *n = NULL;
    CHECK_EQ(hcan_open_ex(&p, name, HCAN_OPEN_CREATE, NULL), 0);
    CHECK_EQ(hcan_open(&n, name, NULL), 0);
    hal_can_frame_t g;
    CHECK_EQ(hcan_recv(n, &g, 0), 0); /* attached */
    char path[128];
    snprintf(path, sizeof path, "/dev/shm/%s", name + strlen("shm:"));
    int fd = open(path, O_RDWR);
    CHECK(fd >= 0);
    struct hcan_shm_seg *s = mmap(NULL, sizeof *s, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    CHECK(s != MAP_FAILED);
    if (fd < 0 || s == MAP_FAILED) {
        return;
    }
    s->up.rec[0] = (hcan_shm_rec_t){.id = 0x123, .dlc = 12}; /* dlc > 8 */
    s->up.rec[1] = (hcan_shm_rec_t){.id = 0x124, .dlc = 1, .data = {7}};
    atomic_store(&s->up.head, atomic_load(&s->up.tail) + 2);
    CHECK_EQ(hcan_recv(p, &g, 0), 1);
    CHECK(g.id == 0x124 && g.data[0] == 7);
    atomic_store(&s->up.head, atomic_load(&s->up.tail) + 0x80000000u);
    int64_t t0 = now_us();
    CHECK_EQ(hcan_recv(p, &g, 0), 0);
    CHECK(now_us() - t0 < 100000, ": %lld us", (long long)(now_us() - t0));
    hcan_stats_t st;
    hcan_get_stats(p, &st);
    CHECK_EQ(st.rx_invalid, 2u);
    atomic_store(&s->down.tail, atomic_load(&s->down.head) + 5000);
    hal_can_frame_t f = {0x55, 0, {0}};
    CHECK_EQ(hcan_send(p, &f), -ENOBUFS);
    munmap(s, sizeof *s);
    close(fd);
    hcan_close(n);
    hcan_close(p);
    CHECK(!seg_exists(name));
}

#define T_DONE_ID (HAL_CAN_EFF_FLAG | 0x1abc00u) /* the tests' "SIM_ACK" */
#define T_TICK_ID 0x100u
#define T_STOP_ID 0x101u
#define T_PORTS 3

static struct hcan_shm_seg *map_seg(const char *channel)
{
    char path[128];
    snprintf(path, sizeof path, "/dev/shm/%s", channel + strlen("shm:"));
    int fd = open(path, O_RDWR);
    if (fd < 0) {
        return NULL;
    }
    void *m = mmap(NULL, sizeof(struct hcan_shm_seg), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    close(fd);
    return m == MAP_FAILED ? NULL : m;
}

/* One process: a group names its leader in every port, refuses what is not
 * the plant's side; the countdown counts done frames only, reaches 0 early
 * on a stray one (the caller still reads its ports), and its wait times out. */
static void test_group_one_process(void)
{
    char names[2][80];
    hcan_t *p[2] = {NULL, NULL}, *n[2] = {NULL, NULL};
    for (int i = 0; i < 2; i++) {
        snprintf(names[i], sizeof names[i], "%s", chan(i ? "g1" : "g0"));
        CHECK_EQ(hcan_open_ex(&p[i], names[i], HCAN_OPEN_CREATE, NULL), 0);
        CHECK_EQ(hcan_open(&n[i], names[i], NULL), 0);
    }
    hcan_shm_group_t *g = NULL, *g2 = NULL;
    CHECK_EQ(hcan_shm_group_open(&g2, n, 2, T_DONE_ID), -EINVAL); /* a participant's side */
    CHECK_EQ(hcan_shm_group_open(&g, p, 2, T_DONE_ID), 0);
    CHECK_EQ(hcan_shm_group_open(&g2, p, 2, T_DONE_ID), -EINVAL); /* already in one */
    for (int i = 0; i < 2; i++) {
        struct hcan_shm_seg *s = map_seg(names[i]);
        CHECK(s != NULL);
        if (s != NULL) {
            CHECK_EQ(atomic_load(&s->group_set), 1u);
            CHECK_EQ(s->group_bit, 1u << i);
            CHECK_EQ(s->done_id, T_DONE_ID);
            CHECK(strcmp(s->group_name + 1, names[0] + strlen("shm:")) == 0, ": %s",
                  s->group_name);
            munmap(s, sizeof *s);
        }
    }
    hal_can_frame_t done = {T_DONE_ID, 8, {0}}, other = {0x200, 1, {1}}, g_f;
    hcan_shm_group_expect(g, 2);
    CHECK_EQ(hcan_shm_group_left(g), 2);
    CHECK_EQ(hcan_send(n[1], &other), 0); /* not a done frame */
    CHECK_EQ(hcan_shm_group_left(g), 2);
    CHECK_EQ(hcan_send(n[1], &done), 0); /* port 1 maps the leader, port 0's segment */
    CHECK_EQ(hcan_shm_group_left(g), 1);
    int64_t t0 = now_us();
    CHECK_EQ(hcan_shm_group_wait(g, 20000), 0);
    int64_t dt = now_us() - t0;
    CHECK(dt >= 19000 && dt < 500000, ": %lld us", (long long)dt);
    hal_can_frame_t two[2] = {done, done};
    CHECK_EQ(hcan_send_many(n[1], two, 2), 2); /* a stray one: spent early */
    CHECK_EQ(hcan_shm_group_left(g), -1);
    CHECK_EQ(hcan_shm_group_wait(g, 20000), 1); /* at once */
    CHECK_EQ(hcan_recv(p[0], &g_f, 0), 0);      /* ... yet port 0 owes its frame */
    hcan_shm_group_add(g, 2);
    CHECK_EQ(hcan_send(n[0], &done), 0);
    CHECK_EQ(hcan_shm_group_left(g), 0);
    CHECK_EQ(hcan_shm_group_wait(g, 20000), 1);
    CHECK_EQ(hcan_recv(p[0], &g_f, 0), 1);
    CHECK_EQ(g_f.id, T_DONE_ID);
    /* frames pass unchanged, nothing is swallowed */
    int got = 0;
    while (hcan_recv(p[1], &g_f, 0) == 1) {
        got++;
    }
    CHECK_EQ(got, 4);
    hcan_shm_group_close(g);
    struct hcan_shm_seg *s = map_seg(names[1]);
    CHECK(s != NULL && atomic_load(&s->group_set) == 0u);
    if (s != NULL) {
        munmap(s, sizeof *s);
    }
    for (int i = 0; i < 2; i++) {
        hcan_close(n[i]);
        hcan_close(p[i]);
        CHECK(!seg_exists(names[i]));
    }
}

/* T_PORTS participant processes sleep on the tick bell: a round's sends are
 * deferred and rung as one; the countdown wakes the plant when every
 * participant's done frame is in its ring; after the group closes they wake
 * on their own bells (T_STOP_ID arrives). A port not sent to is not due. */
static void test_group_processes(void)
{
    const int rounds = 500;
    char names[T_PORTS][80];
    hcan_t *p[T_PORTS];
    pid_t pid[T_PORTS];
    for (int i = 0; i < T_PORTS; i++) {
        char suf[16];
        snprintf(suf, sizeof suf, "h%d", i);
        snprintf(names[i], sizeof names[i], "%s", chan(suf));
        CHECK_EQ(hcan_open_ex(&p[i], names[i], HCAN_OPEN_CREATE, NULL), 0);
    }
    hcan_shm_group_t *g = NULL;
    CHECK_EQ(hcan_shm_group_open(&g, p, T_PORTS, T_DONE_ID), 0);
    if (g == NULL) {
        return;
    }
    for (int i = 0; i < T_PORTS; i++) {
        pid[i] = fork();
        if (pid[i] == 0) {
            hcan_t *n = NULL;
            hal_can_frame_t f = {0x700, 0, {0}};
            if (hcan_open(&n, names[i], NULL) < 0 || hcan_send(n, &f) != 0) {
                _exit(10);
            }
            for (;;) {
                if (hcan_recv(n, &f, 5000000) != 1) {
                    _exit(11);
                }
                if (f.id == T_STOP_ID) {
                    break;
                }
                hal_can_frame_t ack = {T_DONE_ID, 8, {f.data[0], f.data[1]}};
                if (f.id != T_TICK_ID || hcan_send(n, &ack) != 0) {
                    _exit(12);
                }
            }
            hcan_close(n);
            _exit(0);
        }
    }
    int hello = 0;
    while (hello < T_PORTS && hcan_wait_many(p, T_PORTS, 5000000) == 1) {
        hal_can_frame_t f;
        for (int i = 0; i < T_PORTS; i++) {
            while (hcan_recv(p[i], &f, 0) == 1) {
                hello += f.id == 0x700;
            }
        }
    }
    CHECK_EQ(hello, T_PORTS);
    /* an idle participant sleeps on the tick bell, not on its ring */
    struct hcan_shm_seg *s0 = map_seg(names[T_PORTS - 1]);
    CHECK(s0 != NULL);
    int64_t until = now_us() + 5000000;
    while (s0 != NULL && atomic_load(&s0->down.waiting) != HCAN_SHM_WAIT_GROUP &&
           now_us() < until) {
        nanosleep(&(struct timespec){0, 1000000}, NULL);
    }
    CHECK(s0 != NULL && atomic_load(&s0->down.waiting) == HCAN_SHM_WAIT_GROUP);
    int ok = 0;
    for (int r = 0; r < rounds; r++) {
        int due = r % 7 == 6 ? T_PORTS - 1 : T_PORTS; /* now and then the last port is not due */
        hcan_shm_group_expect(g, due);
        hcan_shm_group_defer(g);
        for (int i = 0; i < due; i++) {
            hal_can_frame_t t = {T_TICK_ID, 2, {(uint8_t)r, (uint8_t)(r >> 8)}};
            CHECK_EQ(hcan_send(p[i], &t), 0);
        }
        hcan_shm_group_wake(g);
        if (hcan_shm_group_wait(g, 5000000) != 1) {
            break;
        }
        /* the countdown reached 0: every due port's done frame is there */
        int acks = 0;
        for (int i = 0; i < T_PORTS; i++) {
            hal_can_frame_t f;
            while (hcan_recv(p[i], &f, 0) == 1) {
                acks += i < due && f.id == T_DONE_ID && f.data[0] == (uint8_t)r;
            }
        }
        if (acks != due) {
            break;
        }
        ok++;
    }
    CHECK_EQ(ok, rounds);
    if (s0 != NULL) {
        munmap(s0, sizeof *s0);
    }
    hcan_shm_group_close(g); /* from here each rings its own bell again */
    for (int i = 0; i < T_PORTS; i++) {
        hal_can_frame_t stop = {T_STOP_ID, 0, {0}};
        CHECK_EQ(hcan_send(p[i], &stop), 0);
    }
    for (int i = 0; i < T_PORTS; i++) {
        int st = 0;
        waitpid(pid[i], &st, 0);
        CHECK(WIFEXITED(st) && WEXITSTATUS(st) == 0, ": port %d status %d", i, st);
        hcan_close(p[i]);
        CHECK(!seg_exists(names[i]));
    }
}

int main(void)
{
    test_channels();
    test_one_process();
    test_two_processes();
    test_stale_and_dead();
    test_hostile_writer();
    test_group_one_process();
    test_group_processes();
    return check_summary("test_hcan_shm");
}
