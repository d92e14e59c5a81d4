/*
 * joint_io.h - the plant's side of a joint_ctrl node's I/O frames, shared by
 * the models whose joints are driven by joint_ctrl boards (youbot_arm.c,
 * service_robot.c; tools/dbc/hil.dbc):
 *
 *   JOINT_SENSE  (out, every tick)       encoder count, motor speed, hall code
 *   JOINT_SUPPLY (out, every 100 ticks)  supply voltage and board temperature
 *   JOINT_DRIVE  (in)                    the winding current the board commands
 *
 * and the board's power stage: without a JOINT_DRIVE for drive_timeout the
 * bridge is off (a hung MCU stops refreshing the drive; docs/plant.md). The
 * model keeps one jio_drive_t per joint and computes the motor shaft angle
 * and rate its own way (hinge or slider, gear, direction, delay); the
 * encoding and the bookkeeping are here, once.
 */
#ifndef PM_JOINT_IO_H
#define PM_JOINT_IO_H

#include <stddef.h>
#include <stdint.h>

#include "hal.h"

#define JIO_SUPPLY_EVERY 100 /* ticks per JOINT_SUPPLY (100 ms) */

/** What one joint's sense frames report. */
typedef struct jio_sense {
    int joint;            /* node id = the frames' joint field */
    double motor_rad;     /* motor shaft angle (direction and gear applied), rad */
    double motor_rad_s;   /* its rate, rad/s */
    double ticks_per_rev; /* encoder counts per motor turn */
    double poles;         /* motor poles (the hall code turns with poles/2 x the shaft) */
    double noise_ticks;   /* added to the rounded count (0: an ideal encoder) */
    double supply_V, temp_C;
} jio_sense_t;

/** One joint's last JOINT_DRIVE and the board's power stage. */
typedef struct jio_drive {
    double i_A;   /* winding current commanded (0 with the motor disabled) */
    double age_s; /* sim time since that frame */
    int seen;     /* a JOINT_DRIVE has arrived (before: i_A as set at start) */
    int node;     /* the node driving the joint (pm_actuator_gain) */
} jio_drive_t;

/**
 * The hinge angle's change since *last_raw_rad, wrapped into [-pi, pi] (ODE
 * reports a hinge angle in (-pi, pi]; the encoder counts turns): the caller
 * adds it to its unwrapped angle. *last_raw_rad becomes raw_rad.
 */
double jio_unwrap_delta(double *last_raw_rad, double raw_rad);

/**
 * JOINT_SENSE into out[0] and, at every JIO_SUPPLY_EVERY-th tick and when
 * max allows, JOINT_SUPPLY into out[1]. Returns the number of frames (0 when
 * max < 1).
 */
int jio_sense_frames(const jio_sense_t *s, uint64_t tick, hal_can_frame_t *out, int max);

/**
 * A frame from node node_id's port: a JOINT_DRIVE from a joint node
 * (node_kind) with node_id in 1..n_joints updates drive[node_id - 1] and
 * returns 0. Returns 1 when the frame is no JOINT_DRIVE (another model frame),
 * -EINVAL for a JOINT_DRIVE refused: not from a joint node, not a whole frame,
 * a node outside 1..n_joints or, with check_field, naming another joint than
 * its port's node (the youBot counts these as io_rejected; the service robot
 * takes the port's node, whatever the field says).
 */
int jio_drive_rx(jio_drive_t *drive, int n_joints, int node_kind, int node_id,
                 const hal_can_frame_t *f, int check_field);

/**
 * The current the power stage passes this step of h s: the commanded one, or
 * 0 once timeout_s has passed since the last JOINT_DRIVE (none seen yet: the
 * commanded one); ages the drive by h.
 */
double jio_drive_current(jio_drive_t *d, double timeout_s, double h);

/**
 * The model option drive_timeout_ms=VALUE: a time > 0 in ms or "off" (probe
 * runs that hold one current for seconds) into *timeout_s. 0, or -EINVAL with
 * a message in err.
 */
int jio_drive_timeout_option(const char *v, double *timeout_s, char *err, size_t n);

#endif /* PM_JOINT_IO_H */
