/*
 * hcan.c - host CAN library: SocketCAN raw sockets and python-can 4.x's
 * udp_multicast wire format (one msgpack map per datagram) behind hcan.h.
 *
 * Fast path: no allocation after hcan_open. Frames are packed with
 * libmsgpack into fixed per-bus buffers (~60 ns). Received datagrams in the
 * canonical layout (hcan's and python-can's own) are decoded by comparing
 * against pre-packed key segments (~30 ns); anything else goes through
 * msgpack_unpack into a per-bus zone that is cleared, not freed, after a
 * bounds walk that keeps msgpack-c from allocating for lying headers. A
 * frame costs one syscall each way when data is ready.
 */
#include "hcan.h"

#include <arpa/inet.h>
#include <errno.h>
#include <limits.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <msgpack.h>
#include <net/if.h>
#include <netinet/in.h>
#include <poll.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#define HCAN_UDP_DEFAULT_PORT 43113
#define HCAN_DGRAM_MAX 512    /* a classic frame packs to <= 170 bytes */
#define HCAN_BATCH_MAX 64     /* frames per sendmmsg call */
#define HCAN_IFNAME_MAX 16    /* IFNAMSIZ */
#define HCAN_FILTERS_MAX 64
#define HCAN_RX_MAX 65536     /* batched ports: any UDP datagram */
#define HCAN_TX_BATCH_BYTES 16384 /* batched ports: bytes per datagram (~100 frames) */

enum hcan_kind { HCAN_UDP = 1, HCAN_SOCKETCAN = 2 };

/* Fixed-buffer writer for msgpack_packer: no heap on the send path. */
typedef struct hcan_wbuf {
    char *p;
    size_t len;
    size_t cap;
    bool overflow;
} hcan_wbuf_t;

struct hcan {
    enum hcan_kind kind;
    int fd;              /* receive socket (udp) or the CAN_RAW socket */
    int tx_fd;           /* udp: send socket, connected to the group */
    uint16_t tx_port_be; /* udp: our send socket's source port (network order) */
    hcan_stats_t stats;
    int n_filters;       /* udp software filters */
    hcan_filter_t filters[HCAN_FILTERS_MAX];
    msgpack_zone zone;   /* udp: unpack zone, cleared per datagram */
    bool batch;          /* udp ?batch=1: many maps per datagram both ways */
    size_t rx_off, rx_len; /* batched: frames of the last datagram not yet returned */
    char rx_buf[HCAN_RX_MAX];
    char tx_flat[HCAN_TX_BATCH_BYTES];
    char tx_buf[HCAN_BATCH_MAX][HCAN_DGRAM_MAX];
    struct mmsghdr tx_msgs[HCAN_BATCH_MAX];
    struct iovec tx_iov[HCAN_BATCH_MAX];
};

/* ---- error messages -------------------------------------------------- */

/* One line naming the problem; valid until the next hcan_open in the same
 * thread (so it can name the offending interface or group). */
static _Thread_local char hcan_msg[192];

static int hcan_fail(const char **err_msg, int err, const char *fmt, const char *arg)
{
    if (err_msg) {
        snprintf(hcan_msg, sizeof hcan_msg, fmt, arg ? arg : "");
        *err_msg = hcan_msg;
    }
    return err;
}

/* ---- channel strings ------------------------------------------------- */

typedef struct hcan_channel {
    enum hcan_kind kind;
    char name[64];   /* group address or interface name */
    int port;        /* udp only; default 43113 */
    bool has_port;
    bool batch;      /* udp only: ?batch=1 */
} hcan_channel_t;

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
static int hcan_parse(const char *s, hcan_channel_t *ch, const char **err_msg)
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
    } else {
        return hcan_fail(err_msg, -EINVAL,
                         "unknown interface in '%.100s' (use udp_multicast or socketcan)", s);
    }
    const char *name = colon + 1;
    const char *q = strchr(name, '?');
    size_t nlen = q ? (size_t)(q - name) : strlen(name);
    if (nlen == 0) {
        return hcan_fail(err_msg, -EINVAL,
                         ch->kind == HCAN_UDP
                             ? "missing multicast group in '%.100s' (e.g. udp_multicast:239.74.163.2)"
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
                             "'%.100s': socketcan takes no options (only udp_multicast has ?port=N)",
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
    if (k < 0 || out == NULL || out_len <= 0 || hcan_parse(base, &ch, NULL) < 0) {
        return -EINVAL;
    }
    if (ch.kind == HCAN_UDP) {
        if (ch.port + k > 65535) {
            return -EINVAL;
        }
        n = snprintf(out, (size_t)out_len, "udp_multicast:%s?port=%d", ch.name, ch.port + k);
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

static int64_t hcan_now_us(void);
static uint32_t hcan_be(const unsigned char *p, int n);

/* ---- msgpack codec (python-can 4.x udp_multicast) --------------------- */

static int hcan_wbuf_write(void *data, const char *buf, size_t len)
{
    hcan_wbuf_t *w = data;
    if (w->len + len > w->cap) {
        w->overflow = true;
        return -1;
    }
    memcpy(w->p + w->len, buf, len);
    w->len += len;
    return 0;
}

#define HCAN_PACK_KEY(pk, lit) msgpack_pack_str_with_body((pk), (lit), sizeof(lit) - 1)

/* The constant parts of a datagram (keys, in python-can's order), packed
 * once with libmsgpack. The receive fast path compares against them: the
 * canonical layout decodes in ~30 ns without msgpack_unpack (~200 ns). */
enum { HCAN_SEG_HEAD, HCAN_SEG_EXT, HCAN_SEG_RTR, HCAN_SEG_ERR, HCAN_SEG_DLC, HCAN_SEG_DATA,
       HCAN_SEG_TAIL, HCAN_N_SEGS };
typedef struct hcan_seg {
    uint8_t len;
    char b[64];
} hcan_seg_t;
static hcan_seg_t hcan_segs[HCAN_N_SEGS];

static void hcan_seg_pack(int seg, void (*fn)(msgpack_packer *))
{
    hcan_wbuf_t w = {hcan_segs[seg].b, 0, sizeof hcan_segs[seg].b, false};
    msgpack_packer pk;
    msgpack_packer_init(&pk, &w, hcan_wbuf_write);
    fn(&pk);
    hcan_segs[seg].len = (uint8_t)w.len;
}

/* The keys and constant values, in python-can's pack_message order. */
static void hcan_pk_head(msgpack_packer *pk)
{
    msgpack_pack_map(pk, 11);
    HCAN_PACK_KEY(pk, "timestamp");
    msgpack_pack_double(pk, 0.0); /* the receiver substitutes its own */
    HCAN_PACK_KEY(pk, "arbitration_id");
}
static void hcan_pk_ext(msgpack_packer *pk) { HCAN_PACK_KEY(pk, "is_extended_id"); }
static void hcan_pk_rtr(msgpack_packer *pk) { HCAN_PACK_KEY(pk, "is_remote_frame"); }
static void hcan_pk_err(msgpack_packer *pk) { HCAN_PACK_KEY(pk, "is_error_frame"); }
static void hcan_pk_dlc(msgpack_packer *pk)
{
    HCAN_PACK_KEY(pk, "channel");
    msgpack_pack_nil(pk);
    HCAN_PACK_KEY(pk, "dlc");
}
static void hcan_pk_data(msgpack_packer *pk) { HCAN_PACK_KEY(pk, "data"); }
static void hcan_pk_tail(msgpack_packer *pk)
{
    HCAN_PACK_KEY(pk, "is_fd");
    msgpack_pack_false(pk);
    HCAN_PACK_KEY(pk, "bitrate_switch");
    msgpack_pack_false(pk);
    HCAN_PACK_KEY(pk, "error_state_indicator");
    msgpack_pack_false(pk);
}

__attribute__((constructor)) static void hcan_segs_init(void)
{
    hcan_seg_pack(HCAN_SEG_HEAD, hcan_pk_head);
    hcan_seg_pack(HCAN_SEG_EXT, hcan_pk_ext);
    hcan_seg_pack(HCAN_SEG_RTR, hcan_pk_rtr);
    hcan_seg_pack(HCAN_SEG_ERR, hcan_pk_err);
    hcan_seg_pack(HCAN_SEG_DLC, hcan_pk_dlc);
    hcan_seg_pack(HCAN_SEG_DATA, hcan_pk_data);
    hcan_seg_pack(HCAN_SEG_TAIL, hcan_pk_tail);
}

/* Pack one frame exactly as python-can's pack_message does (same 11 keys,
 * same order; timestamp 0.0 because the receiver substitutes its own).
 * Always sends is_extended_id: python-can defaults it to True. Returns the
 * datagram length or -EINVAL for a frame python-can would reject. */
int hcan_encode(const hal_can_frame_t *f, char *buf, size_t cap)
{
    const bool ext = (f->id & HAL_CAN_EFF_FLAG) != 0;
    const bool rtr = (f->id & HAL_CAN_RTR_FLAG) != 0;
    const bool err = (f->id & HAL_CAN_ERR_FLAG) != 0;
    const uint32_t id = f->id & (ext ? HAL_CAN_EFF_MASK : HAL_CAN_SFF_MASK);
    if (f->dlc > 8 || (rtr && err)) {
        return -EINVAL;
    }
    hcan_wbuf_t w = {buf, 0, cap, false};
    msgpack_packer pk;
    msgpack_packer_init(&pk, &w, hcan_wbuf_write);
    msgpack_pack_map(&pk, 11);
    HCAN_PACK_KEY(&pk, "timestamp");
    msgpack_pack_double(&pk, 0.0);
    HCAN_PACK_KEY(&pk, "arbitration_id");
    msgpack_pack_uint32(&pk, id);
    HCAN_PACK_KEY(&pk, "is_extended_id");
    ext ? msgpack_pack_true(&pk) : msgpack_pack_false(&pk);
    HCAN_PACK_KEY(&pk, "is_remote_frame");
    rtr ? msgpack_pack_true(&pk) : msgpack_pack_false(&pk);
    HCAN_PACK_KEY(&pk, "is_error_frame");
    err ? msgpack_pack_true(&pk) : msgpack_pack_false(&pk);
    HCAN_PACK_KEY(&pk, "channel");
    msgpack_pack_nil(&pk);
    HCAN_PACK_KEY(&pk, "dlc");
    msgpack_pack_uint8(&pk, f->dlc);
    HCAN_PACK_KEY(&pk, "data");
    /* RTR frames carry no data; python-can's check rejects any. */
    msgpack_pack_bin_with_body(&pk, f->data, rtr ? 0 : f->dlc);
    HCAN_PACK_KEY(&pk, "is_fd");
    msgpack_pack_false(&pk);
    HCAN_PACK_KEY(&pk, "bitrate_switch");
    msgpack_pack_false(&pk);
    HCAN_PACK_KEY(&pk, "error_state_indicator");
    msgpack_pack_false(&pk);
    if (w.overflow) {
        return -ENOBUFS;
    }
    return (int)w.len;
}

/* Fast path for the canonical layout (hcan's and python-can's own): the
 * keys in pack_message's order with a float64 timestamp. 1 and *f filled,
 * 0 when the layout differs (the caller falls back to the general decoder),
 * -EBADMSG for a canonical datagram python-can would reject. */
/* With used == NULL the whole of [cbuf, len) must be the one map; with
 * used, the map may be followed by more (a batched datagram) and *used is
 * set to its length whenever the layout matched (1 or -EBADMSG): the
 * canonical layout fixes where the map ends, so no msgpack walk is needed. */
static int hcan_decode_canonical(const char *cbuf, size_t len, hal_can_frame_t *f,
                                 size_t *used)
{
    const unsigned char *p = (const unsigned char *)cbuf, *end = p + len;
#define SEG(seg)                                                                        \
    do {                                                                                \
        if ((size_t)(end - p) < hcan_segs[seg].len ||                                   \
            memcmp(p, hcan_segs[seg].b, hcan_segs[seg].len) != 0) {                     \
            return 0;                                                                   \
        }                                                                               \
        p += hcan_segs[seg].len;                                                        \
    } while (0)
#define BOOL(var)                                                                       \
    do {                                                                                \
        if (p >= end || (*p != 0xc2 && *p != 0xc3)) {                                   \
            return 0;                                                                   \
        }                                                                               \
        (var) = *p++ == 0xc3;                                                           \
    } while (0)
    /* HEAD ends with timestamp's value then the arbitration_id key; compare the
     * map header and timestamp key, skip the float64, then the id key. */
    const size_t ts_key = 1 + 1 + 9; /* 8b, a9 "timestamp" */
    const size_t ts_val = 9;         /* cb + 8 bytes */
    if (len < ts_key + ts_val || memcmp(p, hcan_segs[HCAN_SEG_HEAD].b, ts_key) != 0 ||
        p[ts_key] != 0xcb) {
        return 0;
    }
    p += ts_key + ts_val;
    const size_t id_key = hcan_segs[HCAN_SEG_HEAD].len - ts_key - ts_val;
    if ((size_t)(end - p) < id_key ||
        memcmp(p, hcan_segs[HCAN_SEG_HEAD].b + ts_key + ts_val, id_key) != 0) {
        return 0;
    }
    p += id_key;
    uint32_t id;
    if (p >= end) {
        return 0;
    }
    if (*p < 0x80) {
        id = *p++;
    } else if (*p == 0xcc && end - p >= 2) {
        id = p[1];
        p += 2;
    } else if (*p == 0xcd && end - p >= 3) {
        id = hcan_be(p + 1, 2);
        p += 3;
    } else if (*p == 0xce && end - p >= 5) {
        id = hcan_be(p + 1, 4);
        p += 5;
    } else {
        return 0;
    }
    bool ext, rtr, err;
    SEG(HCAN_SEG_EXT);
    BOOL(ext);
    SEG(HCAN_SEG_RTR);
    BOOL(rtr);
    SEG(HCAN_SEG_ERR);
    BOOL(err);
    SEG(HCAN_SEG_DLC);
    if (p >= end || *p > 0x7f) {
        return 0;
    }
    unsigned dlc = *p++;
    SEG(HCAN_SEG_DATA);
    if (end - p < 2 || p[0] != 0xc4 || (size_t)(end - p - 2) < p[1]) {
        return 0;
    }
    unsigned n = p[1];
    const unsigned char *data = p + 2;
    p += 2 + n;
    SEG(HCAN_SEG_TAIL);
#undef SEG
#undef BOOL
    if (used) {
        *used = (size_t)(p - (const unsigned char *)cbuf);
    } else if (p != end) {
        return 0;
    }
    if ((rtr && err) || dlc > 8 || id >= (ext ? 0x20000000u : 0x800u) ||
        (rtr ? n != 0 : n != dlc)) {
        return -EBADMSG;
    }
    f->id = id | (ext ? HAL_CAN_EFF_FLAG : 0u) | (rtr ? HAL_CAN_RTR_FLAG : 0u) |
            (err ? HAL_CAN_ERR_FLAG : 0u);
    f->dlc = (uint8_t)dlc;
    memset(f->data, 0, sizeof f->data);
    memcpy(f->data, data, n);
    return 1;
}

static bool hcan_key_is(const msgpack_object *k, const char *lit, size_t n)
{
    return k->via.str.size == n && memcmp(k->via.str.ptr, lit, n) == 0;
}
#define HCAN_KEY(k, lit) hcan_key_is((k), (lit), sizeof(lit) - 1)

static bool hcan_obj_bool(const msgpack_object *o, bool *v)
{
    if (o->type == MSGPACK_OBJECT_BOOLEAN) {
        *v = o->via.boolean;
        return true;
    }
    /* python-can takes Python truthiness; accept 0/1 like bool(int). */
    if (o->type == MSGPACK_OBJECT_POSITIVE_INTEGER) {
        *v = o->via.u64 != 0;
        return true;
    }
    return o->type == MSGPACK_OBJECT_NIL ? (*v = false, true) : false;
}

static uint32_t hcan_be(const unsigned char *p, int n)
{
    uint32_t v = 0;
    for (int i = 0; i < n; i++) {
        v = (v << 8) | p[i];
    }
    return v;
}

/* Walk the msgpack bytes without allocating: one well-formed object (its
 * length returned, 0 if malformed or truncated) and no container claiming
 * more elements than bytes remain. msgpack-c allocates a container's element table from its header before reading the
 * elements, so a 5-byte "array of 2^32" would otherwise ask for 64 GB. */
static size_t hcan_mp_walk(const unsigned char *p, size_t len)
{
    size_t i = 0;
    uint64_t pending = 1; /* objects still to read */
    while (pending > 0) {
        if (i >= len) {
            return 0;
        }
        unsigned char b = p[i++];
        uint64_t skip = 0, add = 0;
        int hdr = 0;
        pending--;
        if (b <= 0x7f || b >= 0xe0 || b == 0xc0 || b == 0xc2 || b == 0xc3) {
            continue;
        } else if (b >= 0x80 && b <= 0x8f) {
            add = 2u * (b & 0x0fu);
        } else if (b >= 0x90 && b <= 0x9f) {
            add = b & 0x0fu;
        } else if (b >= 0xa0 && b <= 0xbf) {
            skip = b & 0x1fu;
        } else {
            switch (b) {
            case 0xc4: case 0xd9: hdr = 1; break;            /* bin8, str8 */
            case 0xc5: case 0xda: hdr = 2; break;            /* bin16, str16 */
            case 0xc6: case 0xdb: hdr = 4; break;            /* bin32, str32 */
            case 0xc7: hdr = 1; skip = 1; break;             /* ext8: len, type */
            case 0xc8: hdr = 2; skip = 1; break;
            case 0xc9: hdr = 4; skip = 1; break;
            case 0xca: skip = 4; break;
            case 0xcb: skip = 8; break;
            case 0xcc: case 0xd0: skip = 1; break;
            case 0xcd: case 0xd1: skip = 2; break;
            case 0xce: case 0xd2: skip = 4; break;
            case 0xcf: case 0xd3: skip = 8; break;
            case 0xd4: skip = 2; break;                      /* fixext: type + data */
            case 0xd5: skip = 3; break;
            case 0xd6: skip = 5; break;
            case 0xd7: skip = 9; break;
            case 0xd8: skip = 17; break;
            case 0xdc: case 0xdd: case 0xde: case 0xdf: {    /* array/map 16/32 */
                int n = (b == 0xdc || b == 0xde) ? 2 : 4;
                if (len - i < (size_t)n) {
                    return 0;
                }
                add = hcan_be(p + i, n) * ((b >= 0xde) ? 2u : 1u);
                i += (size_t)n;
                break;
            }
            default:
                return 0; /* 0xc1: never used */
            }
            if (hdr) {
                if (len - i < (size_t)hdr) {
                    return 0;
                }
                skip += hcan_be(p + i, hdr);
                i += (size_t)hdr;
            }
        }
        if (skip > len - i) {
            return 0;
        }
        i += (size_t)skip;
        pending += add;
        if (pending > len - i) {
            return 0; /* every element takes at least one byte */
        }
    }
    return i;
}

/* Exactly one well-formed object (trailing bytes: python-can's unpackb
 * rejects them). */
static bool hcan_mp_sane(const unsigned char *p, size_t len)
{
    return len > 0 && hcan_mp_walk(p, len) == len;
}

/* Decode one datagram with the checks python-can's Message(check=True)
 * applies. 0 and *f filled, or -EBADMSG. Classic frames only: an FD frame
 * is rejected (python-can's fd=False bus drops those too). */
static int hcan_decode(const char *buf, size_t len, msgpack_zone *zone, hal_can_frame_t *f)
{
    msgpack_object obj;
    size_t off = 0;
    int fast = hcan_decode_canonical(buf, len, f, NULL);
    if (fast != 0) {
        return fast < 0 ? fast : 0;
    }
    if (!hcan_mp_sane((const unsigned char *)buf, len)) {
        return -EBADMSG;
    }
    msgpack_zone_clear(zone);
    if (msgpack_unpack(buf, len, &off, zone, &obj) != MSGPACK_UNPACK_SUCCESS ||
        obj.type != MSGPACK_OBJECT_MAP) {
        return -EBADMSG; /* not msgpack, truncated, trailing bytes, or not a map */
    }
    uint64_t id = 0;
    bool ext = true; /* python-can's default for a missing is_extended_id */
    bool rtr = false, err = false, fd = false, brs = false, esi = false;
    int64_t dlc = -1;
    const char *data = NULL;
    uint32_t data_len = 0;
    for (uint32_t i = 0; i < obj.via.map.size; i++) {
        const msgpack_object *k = &obj.via.map.ptr[i].key;
        const msgpack_object *v = &obj.via.map.ptr[i].val;
        if (k->type != MSGPACK_OBJECT_STR) {
            return -EBADMSG;
        }
        bool ok;
        if (HCAN_KEY(k, "arbitration_id")) {
            ok = v->type == MSGPACK_OBJECT_POSITIVE_INTEGER;
            id = v->via.u64;
        } else if (HCAN_KEY(k, "is_extended_id")) {
            ok = hcan_obj_bool(v, &ext);
        } else if (HCAN_KEY(k, "is_remote_frame")) {
            ok = hcan_obj_bool(v, &rtr);
        } else if (HCAN_KEY(k, "is_error_frame")) {
            ok = hcan_obj_bool(v, &err);
        } else if (HCAN_KEY(k, "is_fd")) {
            ok = hcan_obj_bool(v, &fd);
        } else if (HCAN_KEY(k, "bitrate_switch")) {
            ok = hcan_obj_bool(v, &brs);
        } else if (HCAN_KEY(k, "error_state_indicator")) {
            ok = hcan_obj_bool(v, &esi);
        } else if (HCAN_KEY(k, "dlc")) {
            if (v->type == MSGPACK_OBJECT_NIL) {
                ok = true;
            } else {
                ok = v->type == MSGPACK_OBJECT_POSITIVE_INTEGER && v->via.u64 <= 64;
                dlc = ok ? (int64_t)v->via.u64 : -1;
            }
        } else if (HCAN_KEY(k, "data")) {
            if (v->type == MSGPACK_OBJECT_BIN) {
                data = v->via.bin.ptr;
                data_len = v->via.bin.size;
                ok = true;
            } else {
                ok = v->type == MSGPACK_OBJECT_NIL;
            }
        } else if (HCAN_KEY(k, "timestamp") || HCAN_KEY(k, "channel") ||
                   HCAN_KEY(k, "is_rx")) {
            /* python-can replaces the timestamp with its receive time before
             * checking, and takes any channel: any value is fine. */
            ok = true;
        } else {
            ok = false; /* unknown key: python-can raises TypeError */
        }
        if (!ok) {
            return -EBADMSG;
        }
    }
    if (dlc < 0) {
        dlc = data_len;
    }
    if (fd || brs || esi || (rtr && err) || dlc > 8) {
        return -EBADMSG;
    }
    if (id >= (ext ? 0x20000000u : 0x800u)) {
        return -EBADMSG;
    }
    if (rtr ? data_len != 0 : (uint64_t)dlc != data_len) {
        return -EBADMSG;
    }
    f->id = (uint32_t)id | (ext ? HAL_CAN_EFF_FLAG : 0u) | (rtr ? HAL_CAN_RTR_FLAG : 0u) |
            (err ? HAL_CAN_ERR_FLAG : 0u);
    f->dlc = (uint8_t)dlc;
    memset(f->data, 0, sizeof f->data);
    if (data_len) {
        memcpy(f->data, data, data_len);
    }
    return 0;
}

int hcan_decode_datagram(const char *buf, size_t len, hal_can_frame_t *f)
{
    msgpack_zone zone;
    if (!msgpack_zone_init(&zone, 1024)) {
        return -ENOMEM;
    }
    int rc = hcan_decode(buf, len, &zone, f);
    msgpack_zone_destroy(&zone);
    return rc;
}

int hcan_decode_batch(const char *buf, size_t len, hal_can_frame_t *frames, int max,
                      int *n_invalid)
{
    msgpack_zone zone;
    int n = 0, bad = 0;
    size_t off = 0;
    if (buf == NULL || frames == NULL || max < 0 || !msgpack_zone_init(&zone, 1024)) {
        return -EINVAL;
    }
    while (off < len && n < max) {
        size_t used = 0;
        int c = hcan_decode_canonical(buf + off, len - off, &frames[n], &used);
        if (c != 0) { /* the usual layout: decoded without a walk */
            n += c > 0;
            bad += c < 0;
            off += used;
            continue;
        }
        size_t ol = hcan_mp_walk((const unsigned char *)buf + off, len - off);
        if (ol == 0) {
            bad++; /* not msgpack: the rest is dropped, as on a bus */
            break;
        }
        if (hcan_decode(buf + off, ol, &zone, &frames[n]) == 0) {
            n++;
        } else {
            bad++;
        }
        off += ol;
    }
    msgpack_zone_destroy(&zone);
    if (n_invalid) {
        *n_invalid = bad;
    }
    return n;
}

/* ---- open / close ------------------------------------------------------ */

/* Bind the send socket to 127.0.0.1 on a port below the multicast ports
 * runs use (43113 and up). A kernel-chosen ephemeral port (32768-60999)
 * could land on a group port; the send socket has no SO_REUSEADDR, so a
 * python-can bus binding that port later would fail with EADDRINUSE. */
static int hcan_bind_tx_port(int fd, struct sockaddr_in *la)
{
    const uint32_t lo_port = 20000, n_ports = HCAN_UDP_DEFAULT_PORT - 20000;
    uint32_t start = ((uint32_t)getpid() * 2654435761u + (uint32_t)hcan_now_us()) % n_ports;
    for (uint32_t i = 0; i < n_ports; i++) {
        la->sin_port = htons((uint16_t)(lo_port + (start + i) % n_ports));
        if (bind(fd, (const struct sockaddr *)la, sizeof *la) == 0) {
            return 0;
        }
        if (errno != EADDRINUSE) {
            return -errno;
        }
    }
    errno = EADDRINUSE;
    return -EADDRINUSE;
}

static int hcan_open_udp(hcan_t *b, const hcan_channel_t *ch, const char **err_msg)
{
    struct in_addr group;
    const struct in_addr lo = {htonl(INADDR_LOOPBACK)};
    if (strchr(ch->name, ':')) {
        return hcan_fail(err_msg, -EAFNOSUPPORT,
                         "udp_multicast:%.64s: IPv6 groups are not supported (use an IPv4 group "
                         "such as 239.74.163.2)",
                         ch->name);
    }
    if (inet_pton(AF_INET, ch->name, &group) != 1) {
        return hcan_fail(err_msg, -EINVAL,
                         "udp_multicast:%.64s: not an IPv4 address (want a group such as "
                         "239.74.163.2)",
                         ch->name);
    }
    if (!IN_MULTICAST(ntohl(group.s_addr))) {
        return hcan_fail(err_msg, -EINVAL,
                         "udp_multicast:%.64s: not a multicast group (want 224.0.0.0/4, e.g. "
                         "239.74.163.2)",
                         ch->name);
    }
    const int one = 1;
    const unsigned char ttl = 1, loop = 1;
    struct sockaddr_in ga = {.sin_family = AF_INET, .sin_port = htons((uint16_t)ch->port),
                             .sin_addr = group};

    /* Receive socket: shared port (REUSEADDR+REUSEPORT like python-can),
     * bound to the group so other groups on the same port stay out, joined
     * on loopback only. */
    b->fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
    if (b->fd < 0) {
        return hcan_fail(err_msg, -errno, "udp_multicast: cannot create a UDP socket%s", "");
    }
    const int zero = 0;
    struct ip_mreq mreq = {.imr_multiaddr = group, .imr_interface = lo};
    if (setsockopt(b->fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one) < 0 ||
        setsockopt(b->fd, SOL_SOCKET, SO_REUSEPORT, &one, sizeof one) < 0 ||
        setsockopt(b->fd, IPPROTO_IP, IP_MULTICAST_ALL, &zero, sizeof zero) < 0) {
        return hcan_fail(err_msg, -errno, "udp_multicast: setsockopt failed%s", "");
    }
    /* Bursts (a hub's fan-out, a test's 10,000 frames) must not overflow
     * the default ~200 kB queue; as root FORCE lifts rmem_max, else the
     * kernel caps the plain request silently. */
    const int rcvbuf = 8 << 20;
    if (setsockopt(b->fd, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, sizeof rcvbuf) < 0) {
        (void)setsockopt(b->fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    }
    if (bind(b->fd, (const struct sockaddr *)&ga, sizeof ga) < 0) {
        return hcan_fail(err_msg, -errno, "udp_multicast:%.64s: cannot bind the group's port",
                         ch->name);
    }
    if (setsockopt(b->fd, IPPROTO_IP, IP_ADD_MEMBERSHIP, &mreq, sizeof mreq) < 0) {
        int e = -errno;
        return hcan_fail(err_msg, e,
                         "udp_multicast:%.64s: cannot join the group on 127.0.0.1 (is lo up? "
                         "run inside tools/in_netns)",
                         ch->name);
    }

    /* Send socket: separate, bound to 127.0.0.1 on a port of its own.
     * Multicast loop delivers our own datagrams to our receive socket; no
     * other socket can hold the same bound port, so "source port == tx
     * port" on receive identifies exactly our own frames (CAN semantics: a
     * node does not hear itself). Egress is pinned to lo twice: by
     * IP_MULTICAST_IF, and by the 127.0.0.1 source address (Linux routes a
     * multicast datagram with a bound source out of that address's device);
     * TTL 1. */
    b->tx_fd = socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (b->tx_fd < 0) {
        return hcan_fail(err_msg, -errno, "udp_multicast: cannot create a UDP socket%s", "");
    }
    struct sockaddr_in la = {.sin_family = AF_INET, .sin_port = 0, .sin_addr = lo};
    socklen_t sl = sizeof la;
    if (setsockopt(b->tx_fd, IPPROTO_IP, IP_MULTICAST_IF, &lo, sizeof lo) < 0 ||
        setsockopt(b->tx_fd, IPPROTO_IP, IP_MULTICAST_TTL, &ttl, sizeof ttl) < 0 ||
        setsockopt(b->tx_fd, IPPROTO_IP, IP_MULTICAST_LOOP, &loop, sizeof loop) < 0) {
        return hcan_fail(err_msg, -errno, "udp_multicast: cannot pin multicast to 127.0.0.1%s",
                         "");
    }
    if (hcan_bind_tx_port(b->tx_fd, &la) < 0 ||
        getsockname(b->tx_fd, (struct sockaddr *)&la, &sl) < 0) {
        return hcan_fail(err_msg, -errno,
                         "udp_multicast: cannot bind a send socket on 127.0.0.1 (is lo up?)%s", "");
    }
    b->tx_port_be = la.sin_port;
    /* Connected: the route is looked up once here (an unreachable group
     * fails now, not on the first send) and sendmmsg needs no address. */
    if (connect(b->tx_fd, (const struct sockaddr *)&ga, sizeof ga) < 0) {
        int e = -errno;
        return hcan_fail(err_msg, e,
                         "udp_multicast:%.64s: group unreachable via lo (run inside "
                         "tools/in_netns)",
                         ch->name);
    }
    if (!msgpack_zone_init(&b->zone, 2048)) {
        return hcan_fail(err_msg, -ENOMEM, "udp_multicast: out of memory%s", "");
    }
    for (int i = 0; i < HCAN_BATCH_MAX; i++) {
        b->tx_iov[i].iov_base = b->tx_buf[i];
        b->tx_msgs[i].msg_hdr.msg_iov = &b->tx_iov[i];
        b->tx_msgs[i].msg_hdr.msg_iovlen = 1;
    }
    b->kind = HCAN_UDP;
    b->batch = ch->batch;
    return 0;
}

static int hcan_open_socketcan(hcan_t *b, const hcan_channel_t *ch, const char **err_msg)
{
    b->fd = socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC | SOCK_NONBLOCK, CAN_RAW);
    if (b->fd < 0) {
        int e = -errno;
        if (e == -EAFNOSUPPORT || e == -EPROTONOSUPPORT) {
            return hcan_fail(err_msg, e,
                             "socketcan:%.16s: this kernel has no SocketCAN (AF_CAN); use "
                             "udp_multicast or run inside `hil vm`",
                             ch->name);
        }
        return hcan_fail(err_msg, e, "socketcan:%.16s: cannot create a CAN_RAW socket", ch->name);
    }
    unsigned int ifindex = if_nametoindex(ch->name);
    if (ifindex == 0) {
        return hcan_fail(err_msg, -ENODEV, "socketcan:%.16s: no such CAN interface", ch->name);
    }
    /* Receive error frames too (class mask all); vcan never makes them,
     * real adapters do. */
    const can_err_mask_t err_mask = CAN_ERR_MASK;
    if (setsockopt(b->fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) < 0) {
        return hcan_fail(err_msg, -errno, "socketcan:%.16s: cannot set the error filter",
                         ch->name);
    }
    const int rcvbuf = 8 << 20; /* as on udp: bursts must not overflow the queue */
    if (setsockopt(b->fd, SOL_SOCKET, SO_RCVBUFFORCE, &rcvbuf, sizeof rcvbuf) < 0) {
        (void)setsockopt(b->fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    }
    struct sockaddr_can addr = {.can_family = AF_CAN, .can_ifindex = (int)ifindex};
    if (bind(b->fd, (const struct sockaddr *)&addr, sizeof addr) < 0) {
        int e = -errno;
        return hcan_fail(err_msg, e, "socketcan:%.16s: cannot bind (is it a CAN interface, up?)",
                         ch->name);
    }
    b->kind = HCAN_SOCKETCAN;
    return 0;
}

int hcan_open(hcan_t **out, const char *channel_string, const char **err_msg)
{
    hcan_channel_t ch;
    if (out == NULL) {
        return -EINVAL;
    }
    *out = NULL;
    int rc = hcan_parse(channel_string, &ch, err_msg);
    if (rc < 0) {
        return rc;
    }
    hcan_t *b = calloc(1, sizeof *b);
    if (b == NULL) {
        return hcan_fail(err_msg, -ENOMEM, "out of memory%s", "");
    }
    b->fd = -1;
    b->tx_fd = -1;
    rc = ch.kind == HCAN_UDP ? hcan_open_udp(b, &ch, err_msg)
                             : hcan_open_socketcan(b, &ch, err_msg);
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
    if (bus->fd >= 0) {
        close(bus->fd);
    }
    if (bus->tx_fd >= 0) {
        close(bus->tx_fd);
    }
    free(bus);
}

/* ---- send ---------------------------------------------------------------- */

static void hcan_to_can(const hal_can_frame_t *f, struct can_frame *cf)
{
    memset(cf, 0, sizeof *cf);
    cf->can_id = f->id; /* same flag bits as SocketCAN */
    cf->len = f->dlc;
    if (!(f->id & HAL_CAN_RTR_FLAG)) {
        memcpy(cf->data, f->data, f->dlc);
    }
}

static bool hcan_frame_ok(const hal_can_frame_t *f)
{
    if (f->dlc > 8) {
        return false;
    }
    if (f->id & HAL_CAN_ERR_FLAG) {
        return !(f->id & HAL_CAN_RTR_FLAG);
    }
    return (f->id & HAL_CAN_EFF_FLAG) ? true : (f->id & ~(HAL_CAN_RTR_FLAG)) <= HAL_CAN_SFF_MASK;
}

/* One datagram on the connected send socket. 0 or negative errno. */
static int hcan_send_dgram(hcan_t *bus, const char *buf, size_t len)
{
    for (;;) {
        ssize_t w = send(bus->tx_fd, buf, len, 0);
        if (w == (ssize_t)len) {
            return 0;
        }
        if (w < 0 && errno == EINTR) {
            continue;
        }
        return w < 0 ? -errno : -EIO;
    }
}

/* Batched port: the frames as concatenated maps, as few datagrams as fit
 * HCAN_TX_BATCH_BYTES (one per call in a lockstep tick). */
static int hcan_send_batched(hcan_t *bus, const hal_can_frame_t *frames, int n)
{
    int sent = 0, in_buf = 0;
    size_t len = 0;
    for (int i = 0; i < n; i++) {
        if (!hcan_frame_ok(&frames[i])) {
            break;
        }
        int l = hcan_encode(&frames[i], bus->tx_flat + len, sizeof bus->tx_flat - len);
        if (l == -ENOBUFS && in_buf > 0) {
            int rc = hcan_send_dgram(bus, bus->tx_flat, len);
            if (rc < 0) {
                return sent ? sent : rc;
            }
            sent += in_buf;
            bus->stats.tx_frames += (uint64_t)in_buf;
            in_buf = 0;
            len = 0;
            l = hcan_encode(&frames[i], bus->tx_flat, sizeof bus->tx_flat);
        }
        if (l < 0) {
            break;
        }
        len += (size_t)l;
        in_buf++;
    }
    if (in_buf > 0) {
        int rc = hcan_send_dgram(bus, bus->tx_flat, len);
        if (rc < 0) {
            return sent ? sent : rc;
        }
        sent += in_buf;
        bus->stats.tx_frames += (uint64_t)in_buf;
    }
    return sent == 0 && n > 0 ? -EINVAL : sent;
}

int hcan_send_many(hcan_t *bus, const hal_can_frame_t *frames, int n)
{
    if (bus == NULL || (frames == NULL && n > 0) || n < 0) {
        return -EINVAL;
    }
    int sent = 0;
    if (bus->kind == HCAN_SOCKETCAN) {
        for (; sent < n; sent++) {
            struct can_frame cf;
            if (!hcan_frame_ok(&frames[sent])) {
                return sent ? sent : -EINVAL;
            }
            hcan_to_can(&frames[sent], &cf);
            ssize_t w = write(bus->fd, &cf, sizeof cf);
            if (w != (ssize_t)sizeof cf) {
                int e = w < 0 ? -errno : -EIO;
                if (sent) {
                    break;
                }
                if (e == -EAGAIN) {
                    /* Queue full: wait for room rather than drop. */
                    struct pollfd p = {.fd = bus->fd, .events = POLLOUT};
                    (void)poll(&p, 1, 100);
                    w = write(bus->fd, &cf, sizeof cf);
                    if (w == (ssize_t)sizeof cf) {
                        continue;
                    }
                    e = w < 0 ? -errno : -EIO;
                }
                return e;
            }
        }
        bus->stats.tx_frames += (uint64_t)sent;
        return sent;
    }
    if (bus->batch) {
        return hcan_send_batched(bus, frames, n);
    }
    while (sent < n) {
        int batch = n - sent < HCAN_BATCH_MAX ? n - sent : HCAN_BATCH_MAX;
        for (int i = 0; i < batch; i++) {
            if (!hcan_frame_ok(&frames[sent + i])) {
                return sent ? sent : -EINVAL;
            }
            int len = hcan_encode(&frames[sent + i], bus->tx_buf[i], HCAN_DGRAM_MAX);
            if (len < 0) {
                return sent ? sent : len;
            }
            bus->tx_iov[i].iov_len = (size_t)len;
        }
        int r = sendmmsg(bus->tx_fd, bus->tx_msgs, (unsigned int)batch, 0);
        if (r < 0) {
            if (errno == EINTR) {
                continue;
            }
            return sent ? sent : -errno;
        }
        sent += r;
        bus->stats.tx_frames += (uint64_t)r;
        if (r < batch) {
            break;
        }
    }
    return sent;
}

int hcan_send(hcan_t *bus, const hal_can_frame_t *frame)
{
    if (bus == NULL || frame == NULL || !hcan_frame_ok(frame)) {
        return -EINVAL;
    }
    if (bus->kind == HCAN_SOCKETCAN) {
        int r = hcan_send_many(bus, frame, 1);
        return r == 1 ? 0 : (r < 0 ? r : -EIO);
    }
    int len = hcan_encode(frame, bus->tx_buf[0], HCAN_DGRAM_MAX);
    if (len < 0) {
        return len;
    }
    int rc = hcan_send_dgram(bus, bus->tx_buf[0], (size_t)len);
    if (rc == 0) {
        bus->stats.tx_frames++;
    }
    return rc;
}

/* ---- receive ------------------------------------------------------------- */

static bool hcan_pass_filters(const hcan_t *b, uint32_t id)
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

/* Batched port: the next frame of the buffered datagram. 1 frame, 0 when
 * it is used up (or the rest was skipped). A map that is not a valid frame
 * is counted invalid and skipped; a tail that is not msgpack at all is
 * counted once and dropped. */
static int hcan_next_buffered(hcan_t *b, hal_can_frame_t *f)
{
    while (b->rx_off < b->rx_len) {
        const unsigned char *p = (const unsigned char *)b->rx_buf + b->rx_off;
        size_t left = b->rx_len - b->rx_off;
        size_t used = 0;
        int c = hcan_decode_canonical((const char *)p, left, f, &used);
        if (c != 0) { /* the usual layout: its length is known, no walk */
            b->rx_off += used;
            if (c < 0) {
                b->stats.rx_invalid++;
                continue;
            }
        } else {
            size_t ol = hcan_mp_walk(p, left);
            if (ol == 0) {
                b->stats.rx_invalid++;
                b->rx_off = b->rx_len = 0;
                return 0;
            }
            b->rx_off += ol;
            if (hcan_decode((const char *)p, ol, &b->zone, f) < 0) {
                b->stats.rx_invalid++;
                continue;
            }
        }
        if (!hcan_pass_filters(b, f->id)) {
            b->stats.rx_filtered++;
            continue;
        }
        b->stats.rx_frames++;
        return 1;
    }
    b->rx_off = b->rx_len = 0;
    return 0;
}

/* One non-blocking read attempt: 1 frame, 0 nothing usable (skipped or
 * -EAGAIN via *again), or negative errno. */
static int hcan_try_recv(hcan_t *b, hal_can_frame_t *f, bool *again)
{
    *again = false;
    if (b->rx_len > 0 && hcan_next_buffered(b, f) == 1) {
        return 1;
    }
    if (b->kind == HCAN_SOCKETCAN) {
        struct can_frame cf;
        ssize_t r = read(b->fd, &cf, sizeof cf);
        if (r < 0) {
            if (errno == EAGAIN || errno == EINTR) {
                *again = true;
                return 0;
            }
            return -errno;
        }
        if (r != (ssize_t)sizeof cf || cf.len > 8) {
            b->stats.rx_invalid++;
            return 0;
        }
        f->id = cf.can_id;
        f->dlc = cf.len;
        memset(f->data, 0, sizeof f->data);
        if (!(cf.can_id & CAN_RTR_FLAG)) {
            memcpy(f->data, cf.data, cf.len);
        }
        b->stats.rx_frames++;
        return 1;
    }
    struct sockaddr_in src;
    socklen_t sl = sizeof src;
    /* MSG_TRUNC: r is the real length, so an oversize datagram is seen as
     * invalid rather than decoded from its first bytes. */
    const size_t cap = b->batch ? sizeof b->rx_buf : HCAN_DGRAM_MAX;
    ssize_t r = recvfrom(b->fd, b->rx_buf, cap, MSG_TRUNC, (struct sockaddr *)&src, &sl);
    if (r < 0) {
        if (errno == EAGAIN || errno == EINTR) {
            *again = true;
            return 0;
        }
        return -errno;
    }
    if (src.sin_port == b->tx_port_be && src.sin_addr.s_addr == htonl(INADDR_LOOPBACK)) {
        return 0; /* our own frame looped back */
    }
    if (b->batch && (size_t)r <= cap) {
        b->rx_off = 0;
        b->rx_len = (size_t)r;
        return hcan_next_buffered(b, f);
    }
    if ((size_t)r > cap || hcan_decode(b->rx_buf, (size_t)r, &b->zone, f) < 0) {
        b->stats.rx_invalid++;
        return 0;
    }
    if (!hcan_pass_filters(b, f->id)) {
        b->stats.rx_filtered++;
        return 0;
    }
    b->stats.rx_frames++;
    return 1;
}

static int64_t hcan_now_us(void)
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
        int r = hcan_try_recv(bus, frame, &again);
        if (r != 0) {
            return r;
        }
        if (!again) {
            continue; /* skipped a datagram; more may be queued */
        }
        if (timeout_us == 0) {
            return 0;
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

int hcan_set_filters(hcan_t *bus, const hcan_filter_t *filters, int n)
{
    if (bus == NULL || n < 0 || n > HCAN_FILTERS_MAX || (n > 0 && filters == NULL)) {
        return -EINVAL;
    }
    if (bus->kind == HCAN_SOCKETCAN) {
        struct can_filter kf[HCAN_FILTERS_MAX];
        for (int i = 0; i < n; i++) {
            kf[i].can_id = filters[i].id;
            kf[i].can_mask = filters[i].mask;
        }
        /* n = 0 with a NULL table would drop everything; the kernel's
         * default (accept all) is one {0, 0} filter. */
        struct can_filter all = {0, 0};
        const void *p = n ? (const void *)kf : (const void *)&all;
        socklen_t len = (socklen_t)(n ? (size_t)n * sizeof kf[0] : sizeof all);
        if (setsockopt(bus->fd, SOL_CAN_RAW, CAN_RAW_FILTER, p, len) < 0) {
            return -errno;
        }
        return 0;
    }
    memcpy(bus->filters, filters, (size_t)n * sizeof *filters);
    bus->n_filters = n;
    return 0;
}

int hcan_pending(const hcan_t *bus)
{
    return bus != NULL && bus->rx_off < bus->rx_len;
}

int hcan_fd(const hcan_t *bus)
{
    return bus ? bus->fd : -EINVAL;
}

void hcan_get_stats(const hcan_t *bus, hcan_stats_t *stats)
{
    if (bus && stats) {
        *stats = bus->stats;
    }
}
