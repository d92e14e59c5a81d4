/*
 * hcan.c - host CAN library core (hcan.h): channel strings and their
 * derivation, open/close, and the calls that pick the transport
 * (hcan_udp.c, hcan_socketcan.c, hcan_shm.c; wire format in hcan_wire.c).
 *
 * Fast path: no allocation after hcan_open; a frame costs one syscall each
 * way when data is ready.
 */
#include "hcan_impl.h"

#include <errno.h>
#include <limits.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

/* ---- error messages -------------------------------------------------- */

/* One line naming the problem; valid until the next hcan_open in the same
 * thread (so it can name the offending interface or group). */
static _Thread_local char hcan_msg[192];

int hcan_fail(const char **err_msg, int err, const char *fmt, const char *arg)
{
    if (err_msg) {
        snprintf(hcan_msg, sizeof hcan_msg, fmt, arg ? arg : "");
        *err_msg = hcan_msg;
    }
    return err;
}

/* ---- channel strings ------------------------------------------------- */

static int hcan_parse_port(const char *s, int *port)
{
    long v = 0;
    if (*s == '\0') {
        return -EINVAL;
    }
    for (const char *c = s; *c; c++) {
        if (*c < '0' || *c > '9' || v > 65535) {
            return -EINVAL;
        }
        v = v * 10 + (*c - '0');
    }
    if (v < 1 || v > 65535) {
        return -EINVAL;
    }
    *port = (int)v;
    return 0;
}

/* Parse "interface:channel[?port=N]". Messages name the problem. */
int hcan_parse_channel(const char *s, hcan_channel_t *ch, const char **err_msg)
{
    memset(ch, 0, sizeof *ch);
    if (s == NULL || *s == '\0') {
        return hcan_fail(err_msg, -EINVAL,
                         "empty channel string: expected interface:channel[?port=N]%s", "");
    }
    const char *colon = strchr(s, ':');
    if (colon == NULL) {
        return hcan_fail(err_msg, -EINVAL,
                         "malformed channel string '%.100s': expected interface:channel[?port=N]",
                         s);
    }
    size_t ilen = (size_t)(colon - s);
    if (ilen == strlen("udp_multicast") && memcmp(s, "udp_multicast", ilen) == 0) {
        ch->kind = HCAN_UDP;
    } else if (ilen == strlen("socketcan") && memcmp(s, "socketcan", ilen) == 0) {
        ch->kind = HCAN_SOCKETCAN;
    } else if (ilen == strlen("shm") && memcmp(s, "shm", ilen) == 0) {
        ch->kind = HCAN_SHM;
    } else {
        return hcan_fail(err_msg, -EINVAL,
                         "unknown interface in '%.100s' (use udp_multicast, socketcan or shm)", s);
    }
    const char *name = colon + 1;
    const char *q = strchr(name, '?');
    size_t nlen = q ? (size_t)(q - name) : strlen(name);
    if (nlen == 0) {
        return hcan_fail(err_msg, -EINVAL,
                         ch->kind == HCAN_UDP
                             ? "missing multicast group in '%.100s' (e.g. udp_multicast:239.74.163.2)"
                         : ch->kind == HCAN_SHM
                             ? "missing segment name in '%.100s' (e.g. shm:hil-run1)"
                             : "missing interface name in '%.100s' (e.g. socketcan:vcan0)",
                         s);
    }
    if (nlen >= sizeof ch->name) {
        return hcan_fail(err_msg, -ENAMETOOLONG, "channel name too long in '%.100s'", s);
    }
    memcpy(ch->name, name, nlen);
    ch->name[nlen] = '\0';
    ch->port = HCAN_UDP_DEFAULT_PORT;
    if (q) {
        if (ch->kind != HCAN_UDP) {
            return hcan_fail(err_msg, -EINVAL,
                             ch->kind == HCAN_SHM
                                 ? "'%.100s': shm takes no options (every call's frames are one "
                                   "batch already)"
                                 : "'%.100s': socketcan takes no options (only udp_multicast has "
                                   "?port=N)",
                             s);
        }
        /* "?port=N", "?batch=0|1", or both joined by '&' */
        const char *o = q + 1;
        for (;;) {
            const char *amp = strchr(o, '&');
            size_t olen = amp ? (size_t)(amp - o) : strlen(o);
            char val[16];
            if (olen >= 5 && strncmp(o, "port=", 5) == 0) {
                size_t vlen = olen - 5 < sizeof val ? olen - 5 : sizeof val - 1;
                memcpy(val, o + 5, vlen);
                val[vlen] = '\0';
                if (ch->has_port || olen - 5 >= sizeof val || hcan_parse_port(val, &ch->port) < 0) {
                    return hcan_fail(err_msg, -EINVAL, "bad port in '%.100s': want 1..65535", s);
                }
                ch->has_port = true;
            } else if (olen == 7 && (strncmp(o, "batch=0", 7) == 0 ||
                                     strncmp(o, "batch=1", 7) == 0)) {
                ch->batch = o[6] == '1';
            } else {
                return hcan_fail(err_msg, -EINVAL,
                                 "malformed option in '%.100s': only ?port=N and batch=0|1 are "
                                 "understood",
                                 s);
            }
            if (amp == NULL) {
                break;
            }
            o = amp + 1;
        }
    }
    if (ch->kind == HCAN_SOCKETCAN && nlen >= HCAN_IFNAME_MAX) {
        return hcan_fail(err_msg, -ENAMETOOLONG,
                         "interface name too long in '%.100s' (max 15 characters)", s);
    }
    return 0;
}

int hcan_derive_channel(const char *base, int k, char *out, int out_len)
{
    hcan_channel_t ch;
    int n;
    if (k < 0 || out == NULL || out_len <= 0 || hcan_parse_channel(base, &ch, NULL) < 0) {
        return -EINVAL;
    }
    if (ch.kind == HCAN_UDP) {
        if (ch.port + k > 65535) {
            return -EINVAL;
        }
        n = snprintf(out, (size_t)out_len, "udp_multicast:%s?port=%d", ch.name, ch.port + k);
    } else if (ch.kind == HCAN_SHM) {
        /* shm:NAME -> shm:NAME-k: one segment per port */
        n = snprintf(out, (size_t)out_len, "shm:%s-%d", ch.name, k);
        if (n >= 0 && (size_t)n - strlen("shm:") > HCAN_SHM_NAME_MAX) {
            return -ENAMETOOLONG;
        }
    } else {
        /* vcanN -> vcan(N+k): split off the trailing decimal number. */
        size_t len = strlen(ch.name);
        size_t d = len;
        while (d > 0 && ch.name[d - 1] >= '0' && ch.name[d - 1] <= '9') {
            d--;
        }
        if (d == len || len - d > 6) {
            return -EINVAL;
        }
        long num = strtol(ch.name + d, NULL, 10) + k;
        if (num > INT_MAX) {
            return -EINVAL;
        }
        n = snprintf(out, (size_t)out_len, "socketcan:%.*s%ld", (int)d, ch.name, num);
        if (n >= 0 && (size_t)n - strlen("socketcan:") >= HCAN_IFNAME_MAX) {
            return -EINVAL;
        }
    }
    if (n < 0 || n >= out_len) {
        return -ENAMETOOLONG;
    }
    return 0;
}

/* ---- open / close ------------------------------------------------------ */

int hcan_open(hcan_t **out, const char *channel_string, const char **err_msg)
{
    return hcan_open_ex(out, channel_string, 0, err_msg);
}

int hcan_open_ex(hcan_t **out, const char *channel_string, unsigned flags, const char **err_msg)
{
    hcan_channel_t ch;
    if (out == NULL) {
        return -EINVAL;
    }
    *out = NULL;
    int rc = hcan_parse_channel(channel_string, &ch, err_msg);
    if (rc < 0) {
        return rc;
    }
    hcan_t *b = calloc(1, sizeof *b);
    if (b == NULL) {
        return hcan_fail(err_msg, -ENOMEM, "out of memory%s", "");
    }
    b->fd = -1;
    b->tx_fd = -1;
    b->inotify_fd = -1;
    rc = ch.kind == HCAN_UDP    ? hcan_udp_open(b, &ch, err_msg)
         : ch.kind == HCAN_SHM ? hcan_shm_open(b, &ch, (flags & HCAN_OPEN_CREATE) != 0, err_msg)
                               : hcan_socketcan_open(b, &ch, err_msg);
    if (rc < 0 && ch.kind == HCAN_SHM) {
        hcan_shm_close(b);
        free(b);
        return rc;
    }
    if (rc < 0) {
        if (b->fd >= 0) {
            close(b->fd);
        }
        if (b->tx_fd >= 0) {
            close(b->tx_fd);
        }
        free(b);
        return rc;
    }
    *out = b;
    return 0;
}

void hcan_close(hcan_t *bus)
{
    if (bus == NULL) {
        return;
    }
    if (bus->kind == HCAN_UDP) {
        msgpack_zone_destroy(&bus->zone);
    }
    if (bus->kind == HCAN_SHM) {
        hcan_shm_close(bus);
        free(bus);
        return;
    }
    if (bus->fd >= 0) {
        close(bus->fd);
    }
    if (bus->tx_fd >= 0) {
        close(bus->tx_fd);
    }
    free(bus);
}

/* ---- send ---------------------------------------------------------------- */

bool hcan_frame_ok(const hal_can_frame_t *f)
{
    if (f->dlc > 8) {
        return false;
    }
    if (f->id & HAL_CAN_ERR_FLAG) {
        return !(f->id & HAL_CAN_RTR_FLAG);
    }
    return (f->id & HAL_CAN_EFF_FLAG) ? true : (f->id & ~(HAL_CAN_RTR_FLAG)) <= HAL_CAN_SFF_MASK;
}

int hcan_send_many(hcan_t *bus, const hal_can_frame_t *frames, int n)
{
    if (bus == NULL || (frames == NULL && n > 0) || n < 0) {
        return -EINVAL;
    }
    return bus->kind == HCAN_SOCKETCAN ? hcan_socketcan_send_many(bus, frames, n)
           : bus->kind == HCAN_SHM     ? hcan_shm_send_many(bus, frames, n)
                                       : hcan_udp_send_many(bus, frames, n);
}

int hcan_send(hcan_t *bus, const hal_can_frame_t *frame)
{
    if (bus == NULL || frame == NULL || !hcan_frame_ok(frame)) {
        return -EINVAL;
    }
    if (bus->kind == HCAN_SOCKETCAN || bus->kind == HCAN_SHM) {
        int r = bus->kind == HCAN_SHM ? hcan_shm_send_many(bus, frame, 1)
                                      : hcan_socketcan_send_many(bus, frame, 1);
        return r == 1 ? 0 : (r < 0 ? r : -EIO);
    }
    return hcan_udp_send(bus, frame);
}

/* ---- receive ------------------------------------------------------------- */

bool hcan_pass_filters(const hcan_t *b, uint32_t id)
{
    if (b->n_filters == 0 || (id & HAL_CAN_ERR_FLAG)) {
        return true; /* error frames bypass id filters, as on SocketCAN */
    }
    for (int i = 0; i < b->n_filters; i++) {
        if ((id & b->filters[i].mask) == (b->filters[i].id & b->filters[i].mask)) {
            return true;
        }
    }
    return false;
}

int64_t hcan_now_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

int hcan_recv(hcan_t *bus, hal_can_frame_t *frame, int64_t timeout_us)
{
    if (bus == NULL || frame == NULL) {
        return -EINVAL;
    }
    int64_t deadline = 0;
    bool have_deadline = false;
    for (;;) {
        bool again;
        int r = bus->kind == HCAN_SOCKETCAN ? hcan_socketcan_try_recv(bus, frame, &again)
                : bus->kind == HCAN_SHM     ? hcan_shm_try_recv(bus, frame, &again)
                                            : hcan_udp_try_recv(bus, frame, &again);
        if (r != 0) {
            return r;
        }
        if (!again) {
            continue; /* skipped a datagram; more may be queued */
        }
        if (timeout_us == 0) {
            return 0;
        }
        if (bus->kind == HCAN_SHM) {
            int64_t left = timeout_us;
            if (timeout_us > 0) {
                int64_t now = hcan_now_us();
                if (!have_deadline) {
                    deadline = now + timeout_us;
                    have_deadline = true;
                }
                left = deadline - now;
                if (left <= 0) {
                    return 0;
                }
            }
            int w = hcan_shm_wait(bus, left);
            if (w <= 0) {
                return w;
            }
            continue;
        }
        struct timespec ts, *tsp = NULL;
        if (timeout_us > 0) {
            int64_t now = hcan_now_us();
            if (!have_deadline) {
                deadline = now + timeout_us;
                have_deadline = true;
            }
            int64_t left = deadline - now;
            if (left <= 0) {
                return 0;
            }
            ts.tv_sec = (time_t)(left / 1000000);
            ts.tv_nsec = (long)(left % 1000000) * 1000;
            tsp = &ts;
        }
        struct pollfd p = {.fd = bus->fd, .events = POLLIN};
        int pr = ppoll(&p, 1, tsp, NULL);
        if (pr < 0 && errno != EINTR) {
            return -errno;
        }
        if (pr == 0) {
            return 0;
        }
    }
}

int hcan_recv_many(hcan_t *bus, hal_can_frame_t *frames, uint64_t *srcs, int max,
                   int64_t timeout_us)
{
    if (bus == NULL || frames == NULL || max <= 0) {
        return -EINVAL;
    }
    int n = 0;
    for (; n < max; n++) {
        int r = hcan_recv(bus, &frames[n], n == 0 ? timeout_us : 0);
        if (r < 0) {
            return n > 0 ? n : r;
        }
        if (r == 0) {
            break;
        }
        if (srcs != NULL) {
            srcs[n] = hcan_last_source(bus);
        }
    }
    return n;
}

int hcan_set_filters(hcan_t *bus, const hcan_filter_t *filters, int n)
{
    if (bus == NULL || n < 0 || n > HCAN_FILTERS_MAX || (n > 0 && filters == NULL)) {
        return -EINVAL;
    }
    if (bus->kind == HCAN_SOCKETCAN) {
        return hcan_socketcan_set_filters(bus, filters, n);
    }
    if (n > 0) { /* memcpy from NULL (no filters) is undefined even for 0 bytes */
        memcpy(bus->filters, filters, (size_t)n * sizeof *filters);
    }
    bus->n_filters = n;
    return 0;
}

int hcan_pending(const hcan_t *bus)
{
    if (bus != NULL && bus->kind == HCAN_SHM) {
        return hcan_shm_pending(bus);
    }
    return bus != NULL && bus->rx_off < bus->rx_len;
}

int hcan_fd(const hcan_t *bus)
{
    if (bus != NULL && bus->kind == HCAN_SHM) {
        return -EOPNOTSUPP; /* a futex, not a descriptor: hcan_recv / hcan_wait_many */
    }
    return bus ? bus->fd : -EINVAL;
}

int hcan_is_shm(const hcan_t *bus)
{
    return bus != NULL && bus->kind == HCAN_SHM;
}

uint64_t hcan_last_source(const hcan_t *bus)
{
    return bus->kind == HCAN_SOCKETCAN ? 0 : bus->last_src;
}

double hcan_last_timestamp(const hcan_t *bus)
{
    return bus->kind == HCAN_SHM ? bus->last_ts_s : 0.0;
}

void hcan_get_stats(const hcan_t *bus, hcan_stats_t *stats)
{
    if (bus && stats) {
        *stats = bus->stats;
    }
}
