/*
 * hcan.h - host CAN library: one API over SocketCAN, python-can's
 * udp_multicast wire format and shared-memory lockstep ports (shm). Used by the sim node runtime, the plant's bus
 * hub and the tools. Linux only: a host library (tools/lib/hcan), never in
 * a firmware image. Parts: hcan.c (channels, open, dispatch), hcan_udp.c,
 * hcan_socketcan.c, hcan_shm.c, hcan_wire.c (python-can's msgpack wire format).
 *
 * Channel strings use python-can's words, "interface:channel[?port=N]":
 *   udp_multicast:239.74.163.2            (port 43113, python-can's default)
 *   udp_multicast:239.74.163.2?port=43120
 *   udp_multicast:239.74.163.2?port=43120&batch=1   (see below)
 *   socketcan:vcan0
 *   shm:hil-1000-4242-1                              (see "shm ports" below)
 */
#ifndef HCAN_H
#define HCAN_H

#include <stdint.h>
#include "hal.h"

typedef struct hcan hcan_t;

typedef struct hcan_stats {
    uint64_t rx_frames;
    uint64_t tx_frames;
    uint64_t rx_invalid;   /* datagrams that were not a valid frame: skipped */
    uint64_t rx_filtered;  /* valid frames dropped by the software filter */
} hcan_stats_t;

typedef struct hcan_filter {
    uint32_t id;   /* with HAL_CAN_EFF_FLAG for extended ids */
    uint32_t mask; /* match when (rx_id & mask) == (id & mask) */
} hcan_filter_t;

/** Open a bus from a channel string. Returns 0 or a negative errno; on
 *  error *err_msg (if non-NULL) points to a static one-line reason naming
 *  the problem (unknown interface, malformed channel, no such interface...). */
int hcan_open(hcan_t **out, const char *channel_string, const char **err_msg);
/** hcan_open_ex flag: shm: create the port's segment (the plant's side) and
 *  unlink it on hcan_close; a stale one of a crashed run is replaced, one
 *  that a live plant holds is -EBUSY. Other transports ignore it. */
#define HCAN_OPEN_CREATE 1u
int hcan_open_ex(hcan_t **out, const char *channel_string, unsigned flags, const char **err_msg);
void hcan_close(hcan_t *bus);

/** Send one frame. 0 or negative errno. */
int hcan_send(hcan_t *bus, const hal_can_frame_t *frame);
/** Send several frames at once (sendmmsg where possible). Returns the
 *  number sent or a negative errno. */
int hcan_send_many(hcan_t *bus, const hal_can_frame_t *frames, int n);
/** Receive one frame, waiting up to timeout_us (0: poll, <0: forever).
 *  Returns 1 with a frame, 0 on timeout, negative errno on error. Invalid
 *  datagrams are counted in stats.rx_invalid and skipped. */
int hcan_recv(hcan_t *bus, hal_can_frame_t *frame, int64_t timeout_us);
/** Receive up to max frames: wait up to timeout_us for the first (as
 *  hcan_recv), then take what is ready without waiting. srcs (if non-NULL)
 *  gets each frame's hcan_last_source. Returns the number of frames, 0 on
 *  timeout, negative errno on error (frames already taken are returned
 *  first; the error comes with the next call). One call per tick for a
 *  caller that pays per call (the Python host's ctypes binding). */
int hcan_recv_many(hcan_t *bus, hal_can_frame_t *frames, uint64_t *srcs, int max,
                   int64_t timeout_us);
/** Set acceptance filters (kernel filters on socketcan, software on
 *  udp_multicast). n = 0 accepts everything. */
int hcan_set_filters(hcan_t *bus, const hcan_filter_t *filters, int n);
/** The file descriptor to poll()/epoll on for readability. On a batched
 *  port frames of an earlier datagram may be buffered: check hcan_pending
 *  before waiting on the fd. */
int hcan_fd(const hcan_t *bus);
/** 1 when hcan_recv may return a buffered frame without reading the socket
 *  (batched udp_multicast ports only), else 0. */
int hcan_pending(const hcan_t *bus);
void hcan_get_stats(const hcan_t *bus, hcan_stats_t *stats);
/** Who sent the frame hcan_recv returned last: udp_multicast: the source
 *  address and port of its datagram ((IPv4 << 16) | port, never 0); socketcan:
 *  0 (the medium has no sender address). The plant binds each port to the
 *  sender of its participant's authenticated SIM_HELLO. */
uint64_t hcan_last_source(const hcan_t *bus);

/** 1 for an shm port (no descriptor: wait with hcan_recv or hcan_wait_many). */
int hcan_is_shm(const hcan_t *bus);
/** Wait until one of n shm ports has a frame to read (or its doorbell rang),
 *  up to timeout_us (<0: forever). 1, 0 on timeout or a signal, negative
 *  errno (-EINVAL when a bus is not shm). One futex_waitv for all. */
int hcan_wait_many(hcan_t *const *buses, int n, int64_t timeout_us);
/** shm: the sender's timestamp (s since the epoch) of the frame hcan_recv
 *  returned last; 0.0 on the other transports (the receiver stamps it). */
double hcan_last_timestamp(const hcan_t *bus);
/** Remove an shm channel's segment (a run's teardown after its plant was
 *  killed). 0, -ENOENT, -EINVAL (not an shm channel). */
int hcan_shm_unlink(const char *channel);

/** Derive channel k of a run from a base channel string (see
 *  docs/architecture.md, "Channels"). Writes into out (size out_len).
 *  0 or -EINVAL / -ENAMETOOLONG. */
int hcan_derive_channel(const char *base, int k, char *out, int out_len);

/* The udp_multicast codec, exposed for tests and tools (the bus uses it
 * internally without allocating). */
/** Pack a frame as python-can 4.x's udp_multicast does (one msgpack map,
 *  its 11 keys in its order). Returns the datagram length, -EINVAL for a
 *  frame python-can would reject, -ENOBUFS if cap is too small. */
int hcan_encode(const hal_can_frame_t *frame, char *buf, size_t cap);
/** Decode one datagram with python-can's Message(check=True) rules
 *  (classic frames only). 0 or -EBADMSG. Allocates: not for the fast path. */
int hcan_decode_datagram(const char *buf, size_t len, hal_can_frame_t *frame);
/** Decode a batched datagram (concatenated maps) as a ?batch=1 port does:
 *  up to max frames into frames[], in order, up to the first map that is not
 *  a valid frame (or a non-msgpack tail); *n_invalid (if non-NULL) is 1 when
 *  one ended the datagram early, else 0. Returns the number of frames or
 *  -EINVAL. Allocates. */
int hcan_decode_batch(const char *buf, size_t len, hal_can_frame_t *frames, int max,
                      int *n_invalid);

/* Batching (udp_multicast only, ?batch=1; docs/transport.md "Batched ports"):
 * hcan_send_many packs all frames of the call into one datagram, python-can's
 * per-frame maps concatenated; hcan_recv decodes the maps of a datagram and
 * returns them one per call, in order, up to the first map that is not a
 * valid frame (or a tail that is not msgpack): that one counts once in
 * rx_invalid and drops the rest, so one datagram costs at most one decode per
 * valid frame plus one. Both ends of a port must agree; python-can's own udp_multicast
 * bus cannot read a batched port (it decodes one map per datagram). hcan_send
 * and single-frame datagrams stay python-can's format.
 *
 * shm ports (shm:NAME, docs/transport.md "shm"): the plant opens each
 * participant's port with HCAN_OPEN_CREATE (/dev/shm/NAME, two rings of
 * frame records, a futex doorbell each way); the participant's hcan_open
 * succeeds before the plant exists and attaches on the first send/recv that
 * finds the segment (frames sent before are lost, like datagrams nobody
 * hears). hcan_fd is -EOPNOTSUPP; hcan_recv sleeps on the doorbell and
 * returns -EPIPE when the plant that made the segment is gone.
 * hcan_derive_channel(shm:NAME, k) = shm:NAME-k.
 *
 * Notes (see docs/transport.md):
 * - hcan_open's *err_msg is a thread-local buffer, valid until the next
 *   hcan_open in the same thread.
 * - A bus never receives its own frames (CAN semantics; python-can's
 *   udp_multicast bus does receive its own).
 * - udp_multicast joins and sends on 127.0.0.1 only, TTL 1; run inside
 *   tools/in_netns anyway.
 * - Threads: one sending thread and one receiving thread per bus are fine
 *   (separate buffers; the stats counters are then approximate); two
 *   concurrent senders or two receivers on one bus need a lock. */

#endif /* HCAN_H */
