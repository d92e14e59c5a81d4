/*
 * hcan_wire.c - python-can 4.x's udp_multicast wire format: one msgpack map
 * per frame (its 11 keys in pack_message's order), packed with libmsgpack
 * into caller buffers; received datagrams in the canonical layout (hcan's
 * and python-can's own) are decoded by comparing against pre-packed key
 * segments (~30 ns); anything else goes through msgpack_unpack into a zone
 * that is cleared, not freed, after a bounds walk that keeps msgpack-c from
 * allocating for lying headers.
 */
#include "hcan_impl.h"

#include <errno.h>
#include <string.h>

/* Fixed-buffer writer for msgpack_packer: no heap on the send path. */
typedef struct hcan_wbuf {
    char *p;
    size_t len;
    size_t cap;
    bool overflow;
} hcan_wbuf_t;

/* Big-endian unsigned of n bytes (msgpack integers). */
static uint32_t hcan_be(const unsigned char *p, int n)
{
    uint32_t v = 0;
    for (int i = 0; i < n; i++) {
        v = (v << 8) | p[i];
    }
    return v;
}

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
int hcan_decode_canonical(const char *cbuf, size_t len, hal_can_frame_t *f,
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

/* Walk the msgpack bytes without allocating: one well-formed object (its
 * length returned, 0 if malformed or truncated) and no container claiming
 * more elements than bytes remain. msgpack-c allocates a container's element table from its header before reading the
 * elements, so a 5-byte "array of 2^32" would otherwise ask for 64 GB. */
size_t hcan_mp_walk(const unsigned char *p, size_t len)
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
                /* 64-bit: a map32 of 2^31 entries is 2^32 objects, not 0 */
                add = (uint64_t)hcan_be(p + i, n) * ((b >= 0xde) ? 2u : 1u);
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
int hcan_decode(const char *buf, size_t len, msgpack_zone *zone, hal_can_frame_t *f)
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
        if (c < 0) {
            bad++; /* the first invalid map ends the datagram (bounded work) */
            break;
        }
        if (c > 0) { /* the usual layout: decoded without a walk */
            n++;
            off += used;
            continue;
        }
        size_t ol = hcan_mp_walk((const unsigned char *)buf + off, len - off);
        if (ol == 0) {
            bad++; /* not msgpack: the rest is dropped, as on a bus */
            break;
        }
        if (hcan_decode(buf + off, ol, &zone, &frames[n]) != 0) {
            bad++; /* the first invalid map ends the datagram (bounded work) */
            break;
        }
        n++;
        off += ol;
    }
    msgpack_zone_destroy(&zone);
    if (n_invalid) {
        *n_invalid = bad;
    }
    return n;
}
