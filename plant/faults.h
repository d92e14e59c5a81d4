/*
 * faults.h - fault rules applied by the bus hub (plant process).
 *
 * Rules come from a compiled rule file (written by hil_bridge.faults from a
 * user's TOML fault script; format documented in docs/faults.md). The hub
 * calls these hooks; with no rule file (flt == NULL) every hook is a no-op
 * pass-through, so the hub always calls them.
 */
#ifndef FLT_FAULTS_H
#define FLT_FAULTS_H

#include <stddef.h>
#include <stdint.h>
#include "hal.h"

typedef struct flt flt_t;

/** Load a compiled rule file. 0 or -EINVAL with err naming line and field. */
int flt_load(flt_t **out, const char *path, char *err, size_t err_len);
void flt_free(flt_t *flt);

#define FLT_MAX_EXPECT 8    /* "expect_anomaly NAME" lines per rule file */
#define FLT_EXPECT_NAME 32
/** The i-th integrity counter the rule file declares its faults make move
 *  ("expect_anomaly NAME"; the hub's names, docs/architecture.md "Integrity"),
 *  or NULL past the last. */
const char *flt_expected_anomaly(const flt_t *flt, int i);

/** Called for every frame about to be routed at tick `tick` from `src_port`
 *  (0 = monitor). Writes 0..max_out frames (0 = dropped, 2 = duplicated,
 *  modified = corrupted) with a per-output extra delay in ticks. Applies to
 *  application and I/O frames alike (sensor faults act on I/O frames). */
int flt_filter(flt_t *flt, uint64_t tick, int src_port, const hal_can_frame_t *in,
               hal_can_frame_t *out, uint32_t *delay_ticks, int max_out);

/** Frames to inject at tick (spoof, flood/babbling node). Returns count. */
int flt_inject(flt_t *flt, uint64_t tick, hal_can_frame_t *out, int *src_port, int max_out);

/** Node-level state of a port at tick: bit flags below. */
#define FLT_PORT_MUTE       0x1u  /* frames from it are not delivered (bus-off) */
#define FLT_PORT_ERR_PASSIVE 0x2u
#define FLT_PORT_BUS_OFF    0x4u
#define FLT_PORT_STOPPED    0x8u  /* node frozen: no TICK sent (not a deadline miss) */
uint32_t flt_port_state(flt_t *flt, uint64_t tick, int port);

/** Error counters of a port from the error-state model (additive API):
 *  transmit error counter (ISO 11898-1 rules: +8 per error, -1 per success)
 *  and receive error counter. 0 always; zeros with no rules. */
int flt_port_counters(const flt_t *flt, int port, int *tec, int *rec);

/** Actuator faults for the model: gain on an actuator channel of a node
 *  (1.0 = healthy, 0.0 = lost). channel: model-specific (joint: 0 = motor
 *  phase; heli: 0 main rotor, 1 tail rotor). */
double flt_actuator_gain(flt_t *flt, uint64_t tick, int node_id, int channel);

/** Record of what was injected, for the run summary (JSON lines). */
void flt_report(const flt_t *flt, void *file /* FILE* */);

#endif /* FLT_FAULTS_H */
