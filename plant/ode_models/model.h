/*
 * model.h - what the plant's main loop needs of a physics model.
 *
 * A model owns its ODE world and turns I/O frames from nodes into forces and
 * its state into sensor frames. main.c picks one by name (--model NAME) from
 * pm_models[] (ode_models/registry.c).
 */
#ifndef PM_MODEL_H
#define PM_MODEL_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include "hal.h"
#include "params.h"

typedef struct pm_model_ops {
    const char *name;   /* "youbot_arm", "helicopter" */
    /** Build the model from a parameter file and model options
     *  ("key=value" strings, e.g. "friction=off", "payload_kg=0.5",
     *  "replay=FILE"). On error fill err (one line naming the field) and
     *  return -EINVAL; the caller exits 2. */
    int (*create)(const pp_file_t *params, const char *const *options, int n_options,
                  void **self, char *err, size_t err_len);
    void (*destroy)(void *self);
    /** Sensor frames for participant (kind, node_id) at the start of a tick
     *  (state at t_s). Returns the number written into out (<= max). */
    int (*sense)(void *self, int node_kind, int node_id, double t_s, uint64_t tick,
                 hal_can_frame_t *out, int max);
    /** An I/O frame a participant sent during the tick (e.g. JOINT_DRIVE). */
    void (*actuate)(void *self, int node_kind, int node_id, const hal_can_frame_t *frame);
    /** Actuator safe default for a participant that missed its deadline. */
    void (*safe_default)(void *self, int node_kind, int node_id);
    /** Advance physics by dt_s (fixed step). 0 or negative errno. */
    int (*step)(void *self, double dt_s);
    /** Trajectory log: header line(s) and one row at sim time t_s. */
    void (*log_header)(void *self, FILE *f);
    void (*log_row)(void *self, FILE *f, double t_s);
} pm_model_ops_t;

/** NULL-terminated table of models compiled in. */
extern const pm_model_ops_t *const pm_models[];

#endif /* PM_MODEL_H */
