/*
 * hcan_shm.h - the plant's run-wide doorbells over its shm ports
 * (hcan_shm.c; docs/transport.md "shm"). Without a group every port rings
 * its own futex: a tick costs the plant one wake per due participant and a
 * sleep per port that answers after the one it waits on. With a group:
 *
 *  - tick bell: participants idle on one futex word in the leader segment
 *    (the group's first port), each with its port's bit; the plant's sends
 *    between hcan_shm_group_defer and hcan_shm_group_wake collect the bits of
 *    the ports whose participant sleeps, and one FUTEX_WAKE_BITSET wakes them
 *    all (a participant not due is not woken);
 *  - ACK countdown: hcan_shm_group_expect(g, n) (or _add per port ticked)
 *    before a tick's sends; every
 *    frame a participant sends with the group's done id (SIM_ACK) counts
 *    down, and the one that reaches 0 wakes the plant sleeping in
 *    hcan_shm_group_wait: one wake-up of the plant per tick.
 *
 * Neither changes a frame: the countdown only says when to look. The caller
 * still reads every port and decides what was acknowledged (a stray done
 * frame makes the plant look early, never miss one).
 */
#ifndef HCAN_SHM_H
#define HCAN_SHM_H

#include <stdint.h>

#include "hcan.h"

typedef struct hcan_shm_group hcan_shm_group_t;

/** Join n created shm ports (the plant's side, hcan_open_ex with
 *  HCAN_OPEN_CREATE) into one group whose leader is buses[0]; done_id is
 *  the id (with HAL_CAN_EFF_FLAG) of the frame that ends a participant's
 *  tick. Allocates once. 0 or negative errno (-EINVAL: not created shm
 *  ports, n out of 1..HCAN_SHM_GROUP_MAX). */
int hcan_shm_group_open(hcan_shm_group_t **out, hcan_t *const *buses, int n, uint32_t done_id);
/** Sends from now on collect their wake-ups (until hcan_shm_group_wake). */
void hcan_shm_group_defer(hcan_shm_group_t *g);
/** One FUTEX_WAKE_BITSET for the wake-ups collected; ends the deferral. */
void hcan_shm_group_wake(hcan_shm_group_t *g);
/** Arm the countdown: n done frames are owed (call before the sends that ask for them). */
void hcan_shm_group_expect(hcan_shm_group_t *g, int n);
/** Owe n more done frames (a port ticked after the countdown was armed). */
void hcan_shm_group_add(hcan_shm_group_t *g, int n);
/** Done frames still owed (<= 0: all came, or some stray ones did). */
int hcan_shm_group_left(const hcan_shm_group_t *g);
/** Sleep until the countdown reaches 0: 1 (at once when it is <= 0), 0 after
 *  timeout_us (< 0: none), negative errno. EINTR is 0. */
int hcan_shm_group_wait(hcan_shm_group_t *g, int64_t timeout_us);
/** Leave the ports to their own bells; before the ports close. NULL is a no-op. */
void hcan_shm_group_close(hcan_shm_group_t *g);

#define HCAN_SHM_GROUP_MAX 256

#endif /* HCAN_SHM_H */
