/*
 * null_model.c - the "null" model: no physics, the I/O shape of the arm.
 *
 * Lets the hub run (tests, `hil bench plant`) without a physics model while
 * each joint/echo participant still gets the frames a joint gets from the
 * arm (JOINT_SENSE every tick, JOINT_SUPPLY every 100 ticks).
 */
#include <errno.h>
#include <stdio.h>
#include <string.h>

#include "hub.h"

#define NULL_SENSE_ID (0x1F010000u | HAL_CAN_EFF_FLAG)
#define NULL_SUPPLY_ID (0x1F010100u | HAL_CAN_EFF_FLAG)
#define NULL_SUPPLY_EVERY_TICKS 100u

typedef struct null_model {
    unsigned long long io_frames; /* I/O frames received (drive) */
} null_model_t;

static null_model_t null_self;

static int null_create(const pp_file_t *params, const char *const *options, int n_options,
                       void **self, char *err, size_t err_len)
{
    (void)params;
    if (n_options > 0) {
        snprintf(err, err_len, "model null takes no --model-opt (got '%s')", options[0]);
        return -EINVAL;
    }
    memset(&null_self, 0, sizeof null_self);
    *self = &null_self;
    return 0;
}

static void null_destroy(void *self) { (void)self; }

static int null_sense(void *self, int node_kind, int node_id, double t_s, uint64_t tick,
                      hal_can_frame_t *out, int max)
{
    (void)self;
    (void)t_s;
    if ((node_kind != HUB_KIND_JOINT && node_kind != HUB_KIND_ECHO) || max < 2) {
        return 0;
    }
    int n = 0;
    out[n] = (hal_can_frame_t){.id = NULL_SENSE_ID, .dlc = 8};
    out[n++].data[7] = (uint8_t)node_id;
    if (tick % NULL_SUPPLY_EVERY_TICKS == 0) {
        /* 24.00 V, 25.0 degC: what an idle supply reads */
        out[n] = (hal_can_frame_t){.id = NULL_SUPPLY_ID, .dlc = 8,
                                   .data = {0x60, 0x09, 0xFA, 0x00, 0, 0, 0, (uint8_t)node_id}};
        n++;
    }
    return n;
}

static void null_actuate(void *self, int node_kind, int node_id, const hal_can_frame_t *frame)
{
    (void)node_kind;
    (void)node_id;
    (void)frame;
    ((null_model_t *)self)->io_frames++;
}

static void null_safe_default(void *self, int node_kind, int node_id)
{
    (void)self;
    (void)node_kind;
    (void)node_id;
}

static int null_step(void *self, double dt_s)
{
    (void)self;
    (void)dt_s;
    return 0;
}

static void null_log_header(void *self, FILE *f)
{
    (void)self;
    fprintf(f, "# null model: t_s io_frames_received\nt_s io_frames\n");
}

static void null_log_row(void *self, FILE *f, double t_s)
{
    fprintf(f, "%.6f %llu\n", t_s, ((null_model_t *)self)->io_frames);
}

const pm_model_ops_t hub_null_model = {
    .name = "null",
    .create = null_create,
    .destroy = null_destroy,
    .sense = null_sense,
    .actuate = null_actuate,
    .safe_default = null_safe_default,
    .step = null_step,
    .log_header = null_log_header,
    .log_row = null_log_row,
};
