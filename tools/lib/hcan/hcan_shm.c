/*
 * hcan_shm.c - the shm transport of lockstep ports (channel "shm:NAME";
 * docs/transport.md "shm"). One POSIX shared-memory segment per port,
 * /dev/shm/NAME, created by the plant (hcan_open_ex with HCAN_OPEN_CREATE),
 * attached by the one participant of the port. Two single-producer
 * single-consumer rings of fixed frame records: down (plant -> node) and up
 * (node -> plant). A futex word per ring is the doorbell: a consumer with
 * nothing to read sleeps on it; a producer wakes it only when it said it
 * sleeps (no syscall on a busy port). The plant waits on several ports at
 * once (futex_waitv; plant/hub/hub.c picks which).
 *
 * Liveness without pids (a pid means nothing in another pid namespace): the
 * plant holds an open-file-description lock on byte 0 of the segment for its
 * lifetime, the node one on byte 1. The kernel drops them when a process
 * dies, so a segment whose byte 0 is unlocked is stale (a crashed earlier
 * run): the plant replaces it, a node waits for the new one. A second live
 * node on a port is refused. No allocation after hcan_open.
 *
 * The plant may group its ports (hcan_shm_group_open, hcan_shm.h): then an
 * idle participant sleeps on the leader segment's tick bell with its port's
 * bit instead of on its ring, so one FUTEX_WAKE_BITSET wakes every port a
 * tick's sends reached, and its done frames (SIM_ACK) count down the
 * leader's acks_left, whose last one wakes the plant.
 */
#include "hcan_impl.h"
#include "hcan_shm.h"
#include "hcan_shm_layout.h"

#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <linux/futex.h>
#include <poll.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/inotify.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <sys/syscall.h>
#include <time.h>
#include <unistd.h>

/* ---- small helpers -------------------------------------------------------- */

static bool hcan_shm_name_ok(const char *name)
{
    size_t n = strlen(name);
    if (n == 0 || n > HCAN_SHM_NAME_MAX) {
        return false;
    }
    for (const char *c = name; *c; c++) {
        bool ok = (*c >= 'a' && *c <= 'z') || (*c >= 'A' && *c <= 'Z') ||
                  (*c >= '0' && *c <= '9') || *c == '-' || *c == '_' || *c == '.';
        if (!ok) {
            return false;
        }
    }
    return name[0] != '.';
}

/* Take the byte without waiting: 0, or -EAGAIN when a live process holds it. */
static int hcan_shm_lock(int fd, off_t byte)
{
    struct flock fl = {.l_type = F_WRLCK, .l_whence = SEEK_SET, .l_start = byte, .l_len = 1};
    return fcntl(fd, F_OFD_SETLK, &fl) < 0 ? -errno : 0;
}

/* 1 when some process holds the byte, 0 when not, negative errno. */
static int hcan_shm_locked(int fd, off_t byte)
{
    struct flock fl = {.l_type = F_WRLCK, .l_whence = SEEK_SET, .l_start = byte, .l_len = 1};
    if (fcntl(fd, F_OFD_GETLK, &fl) < 0) {
        return -errno;
    }
    return fl.l_type != F_UNLCK;
}

static long hcan_futex(_Atomic uint32_t *addr, int op, uint32_t val, const struct timespec *ts)
{
    return syscall(SYS_futex, (uint32_t *)addr, op, val, ts, NULL, 0);
}

static struct timespec hcan_abs_ts(int64_t deadline_us);

static double hcan_wall_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

struct hcan_shm_group {
    struct hcan_shm_seg *leader; /* buses[0]'s mapping */
    uint32_t pending;            /* bits of the wake-ups collected while deferred */
    bool defer;
    int n;
    hcan_t *bus[];
};

_Static_assert(HCAN_SHM_GROUP_NAME >= HCAN_SHM_NAME_MAX + 2, "a leader name fits");

static void hcan_shm_unmap(hcan_t *b)
{
    if (b->grp_mapped && b->grp != NULL) {
        munmap(b->grp, sizeof *b->grp);
    }
    b->grp = NULL;
    b->grp_mapped = false;
    if (b->shm != NULL) {
        munmap(b->shm, sizeof *b->shm);
        b->shm = NULL;
    }
    if (b->fd >= 0) {
        close(b->fd); /* drops our OFD lock */
        b->fd = -1;
    }
}

/* ---- the plant side: create --------------------------------------------- */

static int hcan_shm_create(hcan_t *b, const char **err_msg)
{
    for (int attempt = 0; attempt < 2; attempt++) {
        int fd = shm_open(b->shm_name, O_RDWR | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
        if (fd < 0 && errno == EEXIST) {
            /* A live plant holds byte 0; a crashed run's segment is replaced. */
            int old = shm_open(b->shm_name, O_RDWR | O_CLOEXEC, 0);
            if (old < 0) {
                continue; /* vanished meanwhile: try again */
            }
            int held = hcan_shm_locked(old, HCAN_SHM_LOCK_OWNER);
            close(old);
            if (held != 0) {
                return hcan_fail(err_msg, -EBUSY,
                                 "shm:%.64s: in use by another live plant (names are per run: "
                                 "take one from hil_bridge.bus.run_base('shm'))",
                                 b->shm_name + 1);
            }
            shm_unlink(b->shm_name); /* stale: a crashed earlier run */
            continue;
        }
        if (fd < 0) {
            return hcan_fail(err_msg, -errno, "shm:%.64s: cannot create the segment in " HCAN_SHM_DIR,
                             b->shm_name + 1);
        }
        b->fd = fd;
        b->owner = true; /* from here hcan_close unlinks */
        /* locked first: another plant never takes a segment being made for stale */
        if (hcan_shm_lock(fd, HCAN_SHM_LOCK_OWNER) < 0 ||
            ftruncate(fd, (off_t)sizeof *b->shm) < 0) {
            return hcan_fail(err_msg, -errno, "shm:%.64s: cannot size or lock the segment",
                             b->shm_name + 1);
        }
        void *m = mmap(NULL, sizeof *b->shm, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
        if (m == MAP_FAILED) {
            return hcan_fail(err_msg, -errno, "shm:%.64s: cannot map the segment", b->shm_name + 1);
        }
        b->shm = m;
        b->shm->slots = HCAN_SHM_SLOTS;
        b->shm->rec_size = (uint32_t)sizeof(hcan_shm_rec_t);
        b->shm->version = HCAN_SHM_VERSION;
        atomic_thread_fence(memory_order_seq_cst);
        b->shm->magic = HCAN_SHM_MAGIC; /* last: an attacher sees a complete header */
        b->attached = true;
        return 0;
    }
    return hcan_fail(err_msg, -EBUSY, "shm:%.64s: the name keeps changing under us",
                     b->shm_name + 1);
}

/* ---- the node side: attach ------------------------------------------------ */

/* 1 attached, 0 not there yet (no segment, or a stale one), negative errno. */
static int hcan_shm_try_attach(hcan_t *b)
{
    if (b->attached) {
        return 1;
    }
    int fd = shm_open(b->shm_name, O_RDWR | O_CLOEXEC, 0);
    if (fd < 0) {
        return errno == ENOENT ? 0 : -errno;
    }
    struct stat st;
    if (fstat(fd, &st) < 0 || (size_t)st.st_size != sizeof *b->shm ||
        hcan_shm_locked(fd, HCAN_SHM_LOCK_OWNER) != 1) {
        close(fd); /* being made, or stale (its plant is gone): wait for the new one */
        return 0;
    }
    void *m = mmap(NULL, sizeof *b->shm, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    if (m == MAP_FAILED) {
        int e = -errno;
        close(fd);
        return e;
    }
    struct hcan_shm_seg *s = m;
    if (s->magic != HCAN_SHM_MAGIC || s->version != HCAN_SHM_VERSION ||
        s->slots != HCAN_SHM_SLOTS || s->rec_size != sizeof(hcan_shm_rec_t)) {
        bool unfinished = s->magic == 0; /* the plant is filling it in */
        munmap(m, sizeof *s);
        close(fd);
        return unfinished ? 0 : -EPROTO;
    }
    if (hcan_shm_lock(fd, HCAN_SHM_LOCK_NODE) < 0) {
        munmap(m, sizeof *s);
        close(fd);
        return -EBUSY; /* another live participant has this port */
    }
    b->fd = fd;
    b->shm = s;
    b->attached = true;
    /* Frames left for a participant that died are not ours (a restarted node
     * does not get its predecessor's datagrams on udp either). */
    atomic_store(&s->down.tail, atomic_load(&s->down.head));
    if (b->inotify_fd >= 0) {
        close(b->inotify_fd);
        b->inotify_fd = -1;
    }
    return 1;
}

static int hcan_shm_attach_error(const hcan_t *b, int r)
{
    if (r == -EBUSY) {
        fprintf(stderr, "hcan: shm:%s: another live participant holds this port\n",
                b->shm_name + 1);
    } else if (r == -EPROTO) {
        fprintf(stderr, "hcan: shm:%s: not an hcan shm segment of this version\n",
                b->shm_name + 1);
    }
    return r;
}

/* Wait (at most until deadline_us, <0 forever) for the plant's segment.
 * 1 attached, 0 timed out, negative errno. */
static int hcan_shm_wait_attach(hcan_t *b, int64_t deadline_us)
{
    for (;;) {
        if (b->inotify_fd < 0) {
            b->inotify_fd = inotify_init1(IN_CLOEXEC | IN_NONBLOCK);
            if (b->inotify_fd >= 0 &&
                inotify_add_watch(b->inotify_fd, HCAN_SHM_DIR, IN_CREATE | IN_MOVED_TO | IN_ATTRIB |
                                                                   IN_MODIFY | IN_CLOSE_WRITE) < 0) {
                close(b->inotify_fd);
                b->inotify_fd = -1;
            }
        }
        int r = hcan_shm_try_attach(b); /* after the watch: no creation is missed */
        if (r != 0) {
            return r < 0 ? hcan_shm_attach_error(b, r) : 1;
        }
        int64_t now = hcan_now_us();
        if (deadline_us >= 0 && now >= deadline_us) {
            return 0;
        }
        /* The segment is created, sized, locked and filled in steps: the
         * slice bounds a step inotify does not report (the lock). */
        int64_t left = deadline_us < 0 ? 10000 : deadline_us - now;
        if (left > 10000) {
            left = 10000;
        }
        if (b->inotify_fd >= 0) {
            struct pollfd p = {.fd = b->inotify_fd, .events = POLLIN};
            struct timespec ts = {.tv_sec = 0, .tv_nsec = (long)left * 1000};
            if (ppoll(&p, 1, &ts, NULL) > 0) {
                char ev[4096];
                while (read(b->inotify_fd, ev, sizeof ev) > 0) {
                }
            }
        } else {
            struct timespec ts = {.tv_sec = 0, .tv_nsec = (long)left * 1000};
            nanosleep(&ts, NULL);
        }
    }
}

/* ---- open / close ------------------------------------------------------- */

int hcan_shm_open(hcan_t *b, const hcan_channel_t *ch, bool create, const char **err_msg)
{
    b->kind = HCAN_SHM;
    b->inotify_fd = -1;
    if (!hcan_shm_name_ok(ch->name)) {
        return hcan_fail(err_msg, -EINVAL,
                         "shm:%.64s: bad name (want 1..60 of A-Z a-z 0-9 . _ -, not starting "
                         "with '.')",
                         ch->name);
    }
    /* the name is checked (<= HCAN_SHM_NAME_MAX): the precision only tells the compiler */
    snprintf(b->shm_name, sizeof b->shm_name, "/%.*s", HCAN_SHM_NAME_MAX, ch->name);
    b->src_token = (uint32_t)getpid() | 1u; /* never 0 */
    if (create) {
        return hcan_shm_create(b, err_msg);
    }
    /* A participant starts before the plant: attach now if the segment is
     * there, else on the first send/recv that finds it. */
    int r = hcan_shm_try_attach(b);
    if (r == -EBUSY) {
        return hcan_fail(err_msg, r, "shm:%.64s: another live participant holds this port",
                         ch->name);
    }
    if (r == -EPROTO) {
        return hcan_fail(err_msg, r, "shm:%.64s: not an hcan shm segment of this version",
                         ch->name);
    }
    if (r < 0) {
        return hcan_fail(err_msg, r, "shm:%.64s: cannot open the segment", ch->name);
    }
    return 0;
}

void hcan_shm_close(hcan_t *b)
{
    if (b->owner) {
        shm_unlink(b->shm_name);
    }
    hcan_shm_unmap(b);
    if (b->inotify_fd >= 0) {
        close(b->inotify_fd);
        b->inotify_fd = -1;
    }
}

int hcan_shm_unlink(const char *channel)
{
    hcan_channel_t ch;
    const char *err = NULL;
    if (hcan_parse_channel(channel, &ch, &err) < 0 || ch.kind != HCAN_SHM ||
        !hcan_shm_name_ok(ch.name)) {
        return -EINVAL;
    }
    char path[HCAN_SHM_NAME_MAX + 2];
    snprintf(path, sizeof path, "/%.*s", HCAN_SHM_NAME_MAX, ch.name);
    return shm_unlink(path) < 0 ? -errno : 0;
}

/* ---- the run's doorbells (hcan_shm.h) -------------------------------------- */

static void hcan_shm_group_wake_bits(hcan_shm_group_t *g, uint32_t bits)
{
    atomic_fetch_add_explicit(&g->leader->tick_bell, 1, memory_order_seq_cst);
    (void)syscall(SYS_futex, (uint32_t *)&g->leader->tick_bell, FUTEX_WAKE_BITSET, INT_MAX, NULL,
                  NULL, bits);
}

/* A send reached a port whose participant sleeps on the tick bell. */
static void hcan_shm_group_ring(hcan_shm_group_t *g, uint32_t bit)
{
    if (g->defer) {
        g->pending |= bit;
    } else {
        hcan_shm_group_wake_bits(g, bit);
    }
}

/* A participant: the leader segment its plant named, mapped once; NULL while
 * the plant has named none (or no more, or it cannot be mapped: then the
 * ring's own bell serves, as without a group). */
static struct hcan_shm_seg *hcan_shm_grp(hcan_t *b)
{
    if (!b->attached || b->owner ||
        !atomic_load_explicit(&b->shm->group_set, memory_order_acquire)) {
        return NULL;
    }
    if (b->grp != NULL || b->grp_failed) {
        return b->grp;
    }
    char name[HCAN_SHM_GROUP_NAME];
    memcpy(name, b->shm->group_name, sizeof name);
    name[sizeof name - 1] = '\0';
    b->grp_bit = b->shm->group_bit;
    b->done_id = b->shm->done_id;
    b->grp_failed = true; /* until mapped */
    if (b->grp_bit == 0 || name[0] != '/' || !hcan_shm_name_ok(name + 1)) {
        return NULL;
    }
    if (strcmp(name, b->shm_name) == 0) {
        b->grp = b->shm;
        b->grp_failed = false;
        return b->grp;
    }
    int fd = shm_open(name, O_RDWR | O_CLOEXEC, 0);
    if (fd < 0) {
        return NULL;
    }
    struct stat st;
    void *m = MAP_FAILED;
    if (fstat(fd, &st) == 0 && (size_t)st.st_size == sizeof *b->grp) {
        m = mmap(NULL, sizeof *b->grp, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
    }
    close(fd); /* the mapping stays; no lock of ours is on the leader */
    if (m == MAP_FAILED) {
        return NULL;
    }
    struct hcan_shm_seg *s = m;
    if (s->magic != HCAN_SHM_MAGIC || s->version != HCAN_SHM_VERSION) {
        munmap(m, sizeof *s);
        return NULL;
    }
    b->grp = s;
    b->grp_mapped = true;
    b->grp_failed = false;
    return s;
}

/* A participant sent m frames: its done frames count down the plant's
 * acks_left (after their records are published); the one that reaches 0
 * wakes the plant if it sleeps. */
static void hcan_shm_count_done(hcan_t *b, const hal_can_frame_t *frames, int m)
{
    struct hcan_shm_seg *g = hcan_shm_grp(b);
    if (g == NULL || b->done_id == 0) {
        return;
    }
    int32_t done = 0;
    for (int i = 0; i < m; i++) {
        done += frames[i].id == b->done_id;
    }
    if (done == 0) {
        return;
    }
    int32_t old = atomic_fetch_sub_explicit(&g->acks_left, done, memory_order_seq_cst);
    if (old > 0 && old <= done && atomic_load_explicit(&g->plant_waiting, memory_order_seq_cst)) {
        (void)hcan_futex((_Atomic uint32_t *)&g->acks_left, FUTEX_WAKE, 1, NULL);
    }
}

int hcan_shm_group_open(hcan_shm_group_t **out, hcan_t *const *buses, int n, uint32_t done_id)
{
    if (out == NULL || buses == NULL || n < 1 || n > HCAN_SHM_GROUP_MAX) {
        return -EINVAL;
    }
    *out = NULL;
    for (int i = 0; i < n; i++) {
        const hcan_t *b = buses[i];
        if (b == NULL || b->kind != HCAN_SHM || !b->owner || !b->attached || b->group != NULL) {
            return -EINVAL;
        }
    }
    hcan_shm_group_t *g = calloc(1, sizeof *g + (size_t)n * sizeof g->bus[0]);
    if (g == NULL) {
        return -ENOMEM;
    }
    g->leader = buses[0]->shm;
    g->n = n;
    atomic_store(&g->leader->tick_bell, 0);
    atomic_store(&g->leader->acks_left, 0);
    atomic_store(&g->leader->plant_waiting, 0);
    for (int i = 0; i < n; i++) {
        hcan_t *b = buses[i];
        struct hcan_shm_seg *s = b->shm;
        g->bus[i] = b;
        b->group = g;
        /* 32 bits: ports i and i+32 share one (a spurious wake-up, never a lost one) */
        s->group_bit = 1u << (i % 32);
        s->done_id = done_id;
        memset(s->group_name, 0, sizeof s->group_name);
        memcpy(s->group_name, buses[0]->shm_name, strlen(buses[0]->shm_name));
        atomic_store_explicit(&s->group_set, 1, memory_order_release);
    }
    *out = g;
    return 0;
}

void hcan_shm_group_defer(hcan_shm_group_t *g)
{
    g->defer = true;
}

void hcan_shm_group_wake(hcan_shm_group_t *g)
{
    g->defer = false;
    if (g->pending != 0) {
        hcan_shm_group_wake_bits(g, g->pending);
        g->pending = 0;
    }
}

void hcan_shm_group_expect(hcan_shm_group_t *g, int n)
{
    atomic_store_explicit(&g->leader->acks_left, (int32_t)n, memory_order_seq_cst);
}

void hcan_shm_group_add(hcan_shm_group_t *g, int n)
{
    atomic_fetch_add_explicit(&g->leader->acks_left, (int32_t)n, memory_order_seq_cst);
}

int hcan_shm_group_left(const hcan_shm_group_t *g)
{
    return (int)atomic_load_explicit(&g->leader->acks_left, memory_order_seq_cst);
}

int hcan_shm_group_wait(hcan_shm_group_t *g, int64_t timeout_us)
{
    struct hcan_shm_seg *l = g->leader;
    int64_t deadline = timeout_us < 0 ? -1 : hcan_now_us() + timeout_us;
    for (;;) {
        atomic_store_explicit(&l->plant_waiting, 1, memory_order_seq_cst);
        int32_t v = atomic_load_explicit(&l->acks_left, memory_order_seq_cst);
        if (v <= 0) {
            atomic_store_explicit(&l->plant_waiting, 0, memory_order_relaxed);
            return 1;
        }
        struct timespec ts = hcan_abs_ts(deadline);
        long rc = syscall(SYS_futex, (uint32_t *)&l->acks_left, FUTEX_WAIT_BITSET, (uint32_t)v,
                          deadline < 0 ? NULL : &ts, NULL, FUTEX_BITSET_MATCH_ANY);
        int e = rc < 0 ? errno : 0;
        atomic_store_explicit(&l->plant_waiting, 0, memory_order_relaxed);
        if (rc == 0 || e == EAGAIN) {
            continue; /* woken, or it moved meanwhile: look again */
        }
        if (e == ETIMEDOUT || e == EINTR) {
            return 0;
        }
        return -e;
    }
}

void hcan_shm_group_close(hcan_shm_group_t *g)
{
    if (g == NULL) {
        return;
    }
    for (int i = 0; i < g->n; i++) {
        atomic_store_explicit(&g->bus[i]->shm->group_set, 0, memory_order_release);
        g->bus[i]->group = NULL;
    }
    /* whoever sleeps on the tick bell looks again, now at its ring's own bell */
    hcan_shm_group_wake_bits(g, FUTEX_BITSET_MATCH_ANY);
    free(g);
}

/* ---- rings ---------------------------------------------------------------- */

static hcan_shm_ring_t *hcan_shm_tx_ring(hcan_t *b)
{
    return b->owner ? &b->shm->down : &b->shm->up;
}

static hcan_shm_ring_t *hcan_shm_rx_ring(hcan_t *b)
{
    return b->owner ? &b->shm->up : &b->shm->down;
}

int hcan_shm_send_many(hcan_t *b, const hal_can_frame_t *frames, int n)
{
    for (int i = 0; i < n; i++) {
        if (!hcan_frame_ok(&frames[i])) {
            return i > 0 ? i : -EINVAL;
        }
    }
    if (n == 0) {
        return 0;
    }
    if (!b->attached) {
        int r = hcan_shm_try_attach(b);
        if (r < 0) {
            return hcan_shm_attach_error(b, r);
        }
        if (r == 0) {
            /* No plant yet: the frames are lost, as datagrams to a group
             * nobody has joined (a node repeats its SIM_HELLO). */
            b->stats.tx_frames += (uint64_t)n;
            return n;
        }
    }
    hcan_shm_ring_t *r = hcan_shm_tx_ring(b);
    uint32_t head = atomic_load_explicit(&r->head, memory_order_relaxed);
    uint32_t tail = atomic_load_explicit(&r->tail, memory_order_acquire);
    if (head - tail > HCAN_SHM_SLOTS) {
        return -ENOBUFS; /* a reader that is not hcan moved its tail past our head */
    }
    uint32_t room = HCAN_SHM_SLOTS - (head - tail);
    int m = (uint32_t)n < room ? n : (int)room;
    if (m == 0) {
        return -ENOBUFS; /* the reader is HCAN_SHM_SLOTS frames behind */
    }
    double ts = hcan_wall_s();
    for (int i = 0; i < m; i++) {
        hcan_shm_rec_t *rec = &r->rec[(head + (uint32_t)i) & (HCAN_SHM_SLOTS - 1)];
        rec->id = frames[i].id;
        rec->dlc = frames[i].dlc;
        /* the data bytes the frame has, zeros after them (a remote frame has none) */
        size_t len = (frames[i].id & HAL_CAN_RTR_FLAG) ? 0 : frames[i].dlc;
        memset(rec->data, 0, sizeof rec->data);
        memcpy(rec->data, frames[i].data, len);
        rec->src = b->src_token;
        rec->ts_s = ts;
    }
    /* Publish, then look whether the reader sleeps (seq_cst on both sides:
     * it sets waiting before it looks at head). */
    atomic_store_explicit(&r->head, head + (uint32_t)m, memory_order_seq_cst);
    uint32_t waiting = atomic_load_explicit(&r->waiting, memory_order_seq_cst);
    if (waiting == HCAN_SHM_WAIT_GROUP && b->group != NULL) {
        hcan_shm_group_ring(b->group, b->shm->group_bit);
    } else if (waiting) {
        atomic_fetch_add_explicit(&r->bell, 1, memory_order_seq_cst);
        (void)hcan_futex(&r->bell, FUTEX_WAKE, 1, NULL);
    }
    if (!b->owner) {
        hcan_shm_count_done(b, frames, m);
    }
    b->stats.tx_frames += (uint64_t)m;
    return m;
}

int hcan_shm_try_recv(hcan_t *b, hal_can_frame_t *f, bool *again)
{
    *again = false;
    if (!b->attached) {
        int r = hcan_shm_try_attach(b);
        if (r <= 0) {
            *again = r == 0;
            return r < 0 ? hcan_shm_attach_error(b, r) : 0;
        }
    }
    hcan_shm_ring_t *r = hcan_shm_rx_ring(b);
    uint32_t tail = atomic_load_explicit(&r->tail, memory_order_relaxed);
    uint32_t head = atomic_load_explicit(&r->head, memory_order_acquire);
    if (tail == head) {
        *again = true;
        return 0;
    }
    if (head - tail > HCAN_SHM_SLOTS) {
        /* a writer that is not hcan claims more than the ring holds: what is
         * in it is dropped, counted once (bounded work, as a bad datagram) */
        b->stats.rx_invalid++;
        atomic_store_explicit(&r->tail, head, memory_order_release);
        *again = true;
        return 0;
    }
    const hcan_shm_rec_t *rec = &r->rec[tail & (HCAN_SHM_SLOTS - 1)];
    hal_can_frame_t g = {.id = rec->id, .dlc = rec->dlc};
    memcpy(g.data, rec->data, sizeof g.data);
    b->last_src = rec->src;
    b->last_ts_s = rec->ts_s;
    atomic_store_explicit(&r->tail, tail + 1, memory_order_release);
    if (!hcan_frame_ok(&g)) {
        b->stats.rx_invalid++; /* a writer that is not hcan: skipped, never a frame */
        return 0;
    }
    if (!hcan_pass_filters(b, g.id)) {
        b->stats.rx_filtered++;
        return 0;
    }
    b->stats.rx_frames++;
    *f = g;
    return 1;
}

int hcan_shm_pending(const hcan_t *b)
{
    if (!b->attached) {
        return 0;
    }
    const hcan_shm_ring_t *r = b->owner ? &b->shm->up : &b->shm->down;
    return atomic_load_explicit(&r->tail, memory_order_relaxed) !=
           atomic_load_explicit(&r->head, memory_order_acquire);
}

/* ---- waiting ------------------------------------------------------------ */

static struct timespec hcan_abs_ts(int64_t deadline_us)
{
    struct timespec ts = {.tv_sec = (time_t)(deadline_us / 1000000),
                          .tv_nsec = (long)(deadline_us % 1000000) * 1000};
    return ts;
}

/* futex_waitv (Linux 5.16) is absent on older kernels (Ubuntu 22.04's 5.15)
 * and under valgrind: then one ring is the same FUTEX_WAIT, and several are a
 * FUTEX_WAIT on the first in slices of HCAN_SHM_NOWAITV_SLICE_US, all looked
 * at again after each (slower, the same frames). HCAN_SHM_NO_WAITV=1 forces
 * it (tests). */
#define HCAN_SHM_NOWAITV_SLICE_US 1000
static int g_no_waitv = -1; /* -1: not yet known */

static long hcan_shm_waitv(struct futex_waitv *w, int nw, int64_t limit_us)
{
    if (g_no_waitv < 0) {
        const char *env = getenv("HCAN_SHM_NO_WAITV");
        g_no_waitv = env != NULL && env[0] == '1';
    }
    if (!g_no_waitv) {
        struct timespec ts = hcan_abs_ts(limit_us);
        long rc = syscall(SYS_futex_waitv, w, (unsigned)nw, 0u, limit_us < 0 ? NULL : &ts,
                          CLOCK_MONOTONIC);
        if (rc >= 0 || errno != ENOSYS) {
            return rc;
        }
        g_no_waitv = 1;
    }
    int64_t until = limit_us;
    if (nw > 1) {
        int64_t slice = hcan_now_us() + HCAN_SHM_NOWAITV_SLICE_US;
        until = until < 0 || slice < until ? slice : until;
    }
    struct timespec ts = hcan_abs_ts(until);
    return syscall(SYS_futex, (uint32_t *)(uintptr_t)w[0].uaddr, FUTEX_WAIT_BITSET, (uint32_t)w[0].val,
                   until < 0 ? NULL : &ts, NULL, FUTEX_BITSET_MATCH_ANY);
}

int hcan_wait_many(hcan_t *const *buses, int n, int64_t timeout_us)
{
    if (buses == NULL || n < 0 || n > FUTEX_WAITV_MAX) {
        return -EINVAL;
    }
    int64_t deadline = timeout_us < 0 ? -1 : hcan_now_us() + timeout_us;
    for (;;) {
        struct futex_waitv w[FUTEX_WAITV_MAX];
        hcan_shm_ring_t *rings[FUTEX_WAITV_MAX];
        int nw = 0, ready = 0;
        int64_t limit = deadline;
        for (int i = 0; i < n; i++) {
            hcan_t *b = buses[i];
            if (b == NULL || b->kind != HCAN_SHM) {
                return -EINVAL;
            }
            if (!b->attached) {
                int r = hcan_shm_try_attach(b);
                if (r < 0) {
                    return hcan_shm_attach_error(b, r);
                }
                if (r == 0) {
                    /* a participant waiting for its plant: look again soon */
                    int64_t soon = hcan_now_us() + 10000;
                    limit = limit < 0 || soon < limit ? soon : limit;
                    continue;
                }
            }
            hcan_shm_ring_t *r = hcan_shm_rx_ring(b);
            atomic_store_explicit(&r->waiting, HCAN_SHM_WAIT_RING, memory_order_seq_cst);
            uint32_t bell = atomic_load_explicit(&r->bell, memory_order_seq_cst);
            if (atomic_load_explicit(&r->head, memory_order_seq_cst) !=
                atomic_load_explicit(&r->tail, memory_order_relaxed)) {
                ready = 1;
            }
            rings[nw] = r;
            w[nw] = (struct futex_waitv){.val = bell, .uaddr = (uint64_t)(uintptr_t)&r->bell,
                                         .flags = FUTEX_32};
            nw++;
        }
        long rc = 0;
        if (!ready) {
            if (limit >= 0 && hcan_now_us() >= limit) {
                rc = -1;
                errno = ETIMEDOUT;
            } else if (nw == 0) {
                struct timespec rel = {.tv_sec = 0, .tv_nsec = (long)(limit - hcan_now_us()) * 1000};
                nanosleep(&rel, NULL);
                rc = -1;
                errno = ETIMEDOUT;
            } else {
                rc = hcan_shm_waitv(w, nw, limit);
            }
        }
        int e = errno;
        for (int i = 0; i < nw; i++) {
            atomic_store_explicit(&rings[i]->waiting, 0, memory_order_relaxed);
        }
        if (ready || rc >= 0 || e == EAGAIN) {
            return 1; /* data, or a bell rang (maybe a frame we then skip) */
        }
        if (e == EINTR) {
            return 0; /* a signal: the caller looks at its flags */
        }
        if (e != ETIMEDOUT) {
            return -e;
        }
        if (deadline >= 0 && hcan_now_us() >= deadline) {
            return 0;
        }
    }
}

/* A participant of a group: sleep on the tick bell with its port's bit
 * (the plant's send sees waiting == HCAN_SHM_WAIT_GROUP and rings it).
 * 1 ready or rung, 0 timeout or signal, negative errno. */
static int hcan_shm_group_wait1(hcan_t *b, struct hcan_shm_seg *g, int64_t timeout_us)
{
    hcan_shm_ring_t *r = &b->shm->down;
    atomic_store_explicit(&r->waiting, HCAN_SHM_WAIT_GROUP, memory_order_seq_cst);
    uint32_t bell = atomic_load_explicit(&g->tick_bell, memory_order_seq_cst);
    long rc = 0;
    int e = 0;
    if (atomic_load_explicit(&r->head, memory_order_seq_cst) ==
        atomic_load_explicit(&r->tail, memory_order_relaxed)) {
        struct timespec ts = hcan_abs_ts(hcan_now_us() + timeout_us);
        rc = syscall(SYS_futex, (uint32_t *)&g->tick_bell, FUTEX_WAIT_BITSET, bell, &ts, NULL,
                     b->grp_bit);
        e = rc < 0 ? errno : 0;
    }
    atomic_store_explicit(&r->waiting, 0, memory_order_relaxed);
    if (rc == 0 || e == EAGAIN) {
        return 1;
    }
    return e == ETIMEDOUT || e == EINTR ? 0 : -e;
}

/* One bus: the node's wait in hcan_recv. Slices of HCAN_SHM_SLICE_US check
 * that the plant still holds its lock: a plant that died is -EPIPE, not a
 * hang. 1 ready, 0 timeout, negative errno. */
int hcan_shm_wait(hcan_t *b, int64_t timeout_us)
{
    int64_t deadline = timeout_us < 0 ? -1 : hcan_now_us() + timeout_us;
    if (!b->attached) {
        int r = hcan_shm_wait_attach(b, deadline);
        if (r <= 0) {
            return r;
        }
        return 1;
    }
    for (;;) {
        int64_t now = hcan_now_us();
        if (deadline >= 0 && now >= deadline) {
            return 0;
        }
        int64_t slice = deadline < 0 || deadline - now > HCAN_SHM_SLICE_US ? HCAN_SHM_SLICE_US
                                                                           : deadline - now;
        struct hcan_shm_seg *g = hcan_shm_grp(b);
        int r = g != NULL ? hcan_shm_group_wait1(b, g, slice) : hcan_wait_many(&b, 1, slice);
        if (r != 0) {
            return r;
        }
        if (!b->owner && hcan_shm_locked(b->fd, HCAN_SHM_LOCK_OWNER) == 0) {
            return -EPIPE; /* the plant is gone */
        }
    }
}
