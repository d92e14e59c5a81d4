/*
 * service_robot.h - the ODE WITAS service robot ([WITAS-paper] §3) behind
 * pm_service_robot_ops (model.h): a PUMA 560 arm on a two-axis platform, the
 * magnet grip, the 0.1 m load and the containers; plus the direct calls the
 * validation probe (plant/tools/robot_probe.c) needs. Conventions:
 * docs/plant.md "Service robot".
 */
#ifndef SR_SERVICE_ROBOT_H
#define SR_SERVICE_ROBOT_H

#include <stddef.h>
#include "model.h"
#include "params.h"

#define SR_NQ 6       /* arm joints (revolute, J1..J6) */
#define SR_NJ 8       /* driven joints: J1..J6, J7 platform x, J8 platform y */
#define SR_NC 2       /* containers */
#define SR_ROBOT_NODE 17 /* robot_ctrl's node id: its port's grip frames */

typedef struct sr_robot sr_robot_t;

extern const pm_model_ops_t pm_service_robot_ops;

/** Build from a parameter file and "key=value" options (docs/plant.md).
 *  0, or -EINVAL with err = one line naming the field / option. */
int sr_create(const pp_file_t *params, const char *const *options, int n_options,
              sr_robot_t **out, char *err, size_t err_len);
void sr_destroy(sr_robot_t *r);

/** Place the robot kinematically: joint angles q (rad), rates qd (rad/s),
 *  platform position p (m) and rate pd (m/s). The load is not moved. */
void sr_set_state(sr_robot_t *r, const double q[SR_NQ], const double qd[SR_NQ],
                  const double p[2], const double pd[2]);
/** The state as ODE sees it (angles unwrapped). */
void sr_get_state(const sr_robot_t *r, double q[SR_NQ], double qd[SR_NQ], double p[2],
                  double pd[2]);
/** An extra joint-side torque / force on each driven joint (probe input;
 *  bypasses the motors): J1..J6 N*m, J7, J8 N. */
void sr_set_extra(sr_robot_t *r, const double f[SR_NJ]);
/** Probe servo: every driven joint's own motor row tracks target (rad, m)
 *  with velocity (target - q) / tau_s, force unbounded; tau_s <= 0 ends it.
 *  Moves the arm exactly for the plant tests (no firmware). */
void sr_set_servo(sr_robot_t *r, const double target[SR_NJ], double tau_s);
/** Advance by dt_s (dWorldStep). 0 or -EINVAL (dt_s <= 0). */
int sr_step(sr_robot_t *r, double dt_s);
/** Grip point (m, world) and grip frame orientation (w, x, y, z): frame 6
 *  moved tool_d along its z axis. */
void sr_grip_pose(const sr_robot_t *r, double p_m[3], double quat_wxyz[4]);
/** Load centre (m, world) and orientation (w, x, y, z). */
void sr_load_pose(const sr_robot_t *r, double p_m[3], double quat_wxyz[4]);
/** Put the load at centre p_m with yaw (rad), at rest. */
void sr_place_load(sr_robot_t *r, const double p_m[3], double yaw_rad);
/** Put the load where the grip holds it (connectors together), at the grip's
 *  velocity. */
void sr_load_to_grip(sr_robot_t *r);
/** Magnet command (ROBOT_GRIP_CMD.magnet_on) and magnet supply. */
void sr_set_magnet(sr_robot_t *r, int on, int power);
/** 1 when the connector springs act (magnet on and powered). */
int sr_grabbed(const sr_robot_t *r);
/** Largest of the three connector distances grip-to-load (m). */
double sr_gap(const sr_robot_t *r);
/** Slot k (1-based) of container c (1-based): centre on the floor (m, world)
 *  and the container's yaw. 0 or -EINVAL (no such slot). */
int sr_slot(const sr_robot_t *r, int c, int k, double p_m[3], double *yaw_rad);
/** Reflected rotor inertia per driven joint (kg*m^2 or kg). */
void sr_armature(const sr_robot_t *r, double a[SR_NJ]);

/* Combined models (plant/ode_models/robot_heli.c): the load beside another
 * model's bodies (each model steps its own world; forces between them are
 * explicit, from the state at t). */
#define SR_NBOX 4 /* an open box: floor, far wall, two side walls */
struct dxBody;
/** The load's ODE body. */
struct dxBody *sr_load_body(const sr_robot_t *r);
/** The load's edge (m). */
double sr_load_size(const sr_robot_t *r);
/** A container's open box (the cell's shape, docs/robot.md) in its own frame:
 *  x along the slots from the reference point, floor top at floor_z. */
int sr_container_boxes(double size_x, double size_y, double size_z, double wall, double floor_z,
                       double slot_s, double slot_d, double lo[SR_NBOX][3], double hi[SR_NBOX][3]);
/** The load's contact law at one vertex: l the vertex in the box's frame, box
 *  [lo, hi] there; R that frame's rotation (row-major, to the world), p the
 *  vertex (world) and v its velocity relative to the box. Inside: the force
 *  is added to the load at p and returned in f (the box's body takes -f), 1;
 *  else 0. */
int sr_load_box_contact(sr_robot_t *r, const double l[3], const double lo[3], const double hi[3],
                        const double R[9], const double p[3], const double v[3], double f[3]);

#endif /* SR_SERVICE_ROBOT_H */
