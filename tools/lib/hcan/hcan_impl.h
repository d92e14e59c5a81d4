/*
 * hcan_impl.h - hcan's internals shared by its parts (not a public API):
 *   hcan.c           channel strings, open/close, the calls that pick a transport
 *   hcan_udp.c       udp_multicast sockets, plain and batched ports
 *   hcan_socketcan.c SocketCAN CAN_RAW sockets
 *   hcan_shm.c       shm:NAME lockstep ports: rings in shared memory, futex doorbells
 *   hcan_wire.c      python-can 4.x's udp_multicast wire format (msgpack) and
 *                    the fast decoder of its canonical layout
 */
#ifndef HCAN_IMPL_H
#define HCAN_IMPL_H

#include "hcan.h"

#include <msgpack.h>
#include <stdbool.h>
#include <stddef.h>
#include <sys/socket.h>
#include <sys/uio.h>

#define HCAN_UDP_DEFAULT_PORT 43113
#define HCAN_DGRAM_MAX 512    /* a classic frame packs to <= 170 bytes */
#define HCAN_BATCH_MAX 64     /* frames per sendmmsg call */
#define HCAN_IFNAME_MAX 16    /* IFNAMSIZ */
#define HCAN_FILTERS_MAX 64
#define HCAN_RX_MAX 65536     /* batched ports: any UDP datagram */
#define HCAN_TX_BATCH_BYTES 16384 /* batched ports: bytes per datagram (~100 frames) */

#define HCAN_SHM_NAME_MAX 60  /* shm:NAME, NAME without the leading '/' */

enum hcan_kind { HCAN_UDP = 1, HCAN_SOCKETCAN = 2, HCAN_SHM = 3 };

struct hcan_shm_seg;
struct hcan_shm_group;

struct hcan {
    enum hcan_kind kind;
    int fd;              /* receive socket (udp) or the CAN_RAW socket */
    int tx_fd;           /* udp: send socket, connected to the group */
    uint16_t tx_port_be; /* udp: our send socket's source port (network order) */
    hcan_stats_t stats;
    uint64_t last_src;   /* udp: source (addr << 16 | port) of the last datagram read */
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
    /* shm (fd is the segment's descriptor, holding our lock) */
    struct hcan_shm_seg *shm; /* mapped segment, NULL until attached */
    bool owner;          /* the plant's side: created it, unlinks it */
    bool attached;
    int inotify_fd;      /* a participant waiting for the plant's segment, else -1 */
    uint32_t src_token;  /* stamped in our records: the receiver's hcan_last_source */
    double last_ts_s;    /* timestamp of the last record read */
    char shm_name[HCAN_SHM_NAME_MAX + 2]; /* "/NAME" */
    /* shm run doorbells (hcan_shm_group_open) */
    struct hcan_shm_group *group; /* the plant's side: the group of this port, or NULL */
    struct hcan_shm_seg *grp;     /* a participant: the leader segment, or NULL */
    bool grp_mapped;              /* grp is a mapping of its own (unmapped on close) */
    bool grp_failed;              /* no leader to map: the ring's own bell only */
    uint32_t grp_bit, done_id;
};

typedef struct hcan_channel {
    enum hcan_kind kind;
    char name[64];   /* group address or interface name */
    int port;        /* udp only; default 43113 */
    bool has_port;
    bool batch;      /* udp only: ?batch=1 */
} hcan_channel_t;

/* ---- hcan.c -------------------------------------------------------------- */
/** Parse a channel string (messages name the problem). 0 or negative errno. */
int hcan_parse_channel(const char *s, hcan_channel_t *ch, const char **err_msg);
/** Set *err_msg (if non-NULL) to the formatted one-line reason; returns err. */
int hcan_fail(const char **err_msg, int err, const char *fmt, const char *arg);
/** CLOCK_MONOTONIC in us. */
int64_t hcan_now_us(void);
/** Whether a frame is one the transports may send (classic, valid id). */
bool hcan_frame_ok(const hal_can_frame_t *f);
/** Whether id passes the bus's software filters (udp_multicast). */
bool hcan_pass_filters(const hcan_t *b, uint32_t id);

/* ---- hcan_wire.c --------------------------------------------------------- */
/** The canonical layout's fast decoder: 1 (frame), 0 (other layout: use
 *  hcan_decode), -EBADMSG; with used, the map may be followed by more. */
int hcan_decode_canonical(const char *cbuf, size_t len, hal_can_frame_t *f, size_t *used);
/** Length of the one msgpack object at p, 0 if malformed/truncated/lying. */
size_t hcan_mp_walk(const unsigned char *p, size_t len);
/** General decoder of one datagram into zone (cleared, not freed). 0 or -EBADMSG. */
int hcan_decode(const char *buf, size_t len, msgpack_zone *zone, hal_can_frame_t *f);

/* ---- hcan_udp.c ---------------------------------------------------------- */
int hcan_udp_open(hcan_t *b, const hcan_channel_t *ch, const char **err_msg);
int hcan_udp_send_many(hcan_t *bus, const hal_can_frame_t *frames, int n);
int hcan_udp_send(hcan_t *bus, const hal_can_frame_t *frame);
/** One non-blocking read attempt: 1 frame, 0 nothing usable (skipped, or
 *  -EAGAIN with *again set), or negative errno. */
int hcan_udp_try_recv(hcan_t *b, hal_can_frame_t *f, bool *again);

/* ---- hcan_socketcan.c ---------------------------------------------------- */
int hcan_socketcan_open(hcan_t *b, const hcan_channel_t *ch, const char **err_msg);
int hcan_socketcan_send_many(hcan_t *bus, const hal_can_frame_t *frames, int n);
int hcan_socketcan_try_recv(hcan_t *b, hal_can_frame_t *f, bool *again);
int hcan_socketcan_set_filters(hcan_t *bus, const hcan_filter_t *filters, int n);

/* ---- hcan_shm.c ---------------------------------------------------------- */
int hcan_shm_open(hcan_t *b, const hcan_channel_t *ch, bool create, const char **err_msg);
void hcan_shm_close(hcan_t *b);
int hcan_shm_send_many(hcan_t *b, const hal_can_frame_t *frames, int n);
int hcan_shm_try_recv(hcan_t *b, hal_can_frame_t *f, bool *again);
int hcan_shm_pending(const hcan_t *b);
/** Wait for a frame on one shm bus: 1 ready, 0 timeout, negative errno
 *  (-EPIPE: the plant is gone). */
int hcan_shm_wait(hcan_t *b, int64_t timeout_us);

#endif /* HCAN_IMPL_H */
