/*
 * model.h - what the plant's main loop needs of a physics model.
 *
 * A model owns its ODE world and turns I/O frames from nodes into forces and
 * its state into sensor frames. main.c picks one by name (--model NAME) from
 * pm_models[] (ode_models/registry.c). A model knows nothing of the hub: what
 * it needs of the run (the actuator faults) comes in its step's pm_env_t.
 */
#ifndef PM_MODEL_H
#define PM_MODEL_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include "hal.h"
#include "params.h"

/** What the running hub lends a model for one step. */
typedef struct pm_env {
    /** Actuator-fault gain of (node_id, channel) at this step: 1.0 healthy,
     *  0.0 lost; channel is model-specific (docs/faults.md, actuator_loss). */
    double (*actuator_gain)(void *ctx, int node_id, int channel);
    void *ctx;
} pm_env_t;

/** env's actuator gain; 1.0 without an env (tests and probes stepping a model). */
static inline double pm_actuator_gain(const pm_env_t *env, int node_id, int channel)
{
    return env && env->actuator_gain ? env->actuator_gain(env->ctx, node_id, channel) : 1.0;
}

typedef struct pm_model_ops {
    const char *name;   /* "youbot_arm", "helicopter", "null" */
    /** Build the model from a parameter file (NULL: no --params) and model options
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
    /** Advance physics by dt_s (fixed step); env may be NULL (all gains 1).
     *  0 or negative errno. */
    int (*step)(void *self, const pm_env_t *env, double dt_s);
    /** Trajectory log: header line(s) and one row at sim time t_s. */
    void (*log_header)(void *self, FILE *f);
    void (*log_row)(void *self, FILE *f, double t_s);
    /** Optional (NULL: none refused): how many I/O frames actuate refused
     *  because they name another node than the participant's (node_id) whose
     *  port they came on. actuate must take the node from its node_id
     *  argument, never from the frame: a port drives only its own node. The
     *  hub reports the count as the integrity counter io_rejected. */
    uint64_t (*io_rejected)(void *self);
} pm_model_ops_t;

/** NULL-terminated table of models compiled in. */
extern const pm_model_ops_t *const pm_models[];

#endif /* PM_MODEL_H */
