/* helicopter.h - the helicopter model's extra probe for tests and the
 * closed-loop harness (the plant itself only uses pm_helicopter_ops). */
#ifndef PM_HELICOPTER_H
#define PM_HELICOPTER_H

#include "model.h"

typedef struct pm_heli_probe {
    double t_s;
    double pos_m[3], vel_mps[3], att_rad[3]; /* true state, no noise or delay */
    double tail_m[3];                        /* tail rotor hub, world frame */
    double ground_m;                         /* terrain height below the body */
    int gear_contacts;                       /* gear points touching now (0..4) */
    int hull_contact;                        /* latched: the hull touched the ground */
} pm_heli_probe_t;

extern const pm_model_ops_t pm_helicopter_ops;
void pm_helicopter_probe(void *self, pm_heli_probe_t *out);

/* Combined models (robot_heli.c): the helicopter beside another model's bodies in
 * the same plant. Each model steps its own ODE world (bodies of two worlds share
 * no joint, so this is the same integration as two islands of one world); the
 * forces between them are explicit spring-dampers from the state at t, added
 * before either world steps. */
struct dxBody;
/** The main body (the load platform is merged into it). */
struct dxBody *pm_heli_body(void *self);
/** [load_platform] z: the floor's height in the fuselage box's frame (m). */
double pm_heli_platform_z(void *self);
/** A point of the fuselage box's frame (origin the box centre; with
 *  merge_parts the body's ODE origin is the merged centre of mass, a
 *  centimetre away) in the world. */
void pm_heli_fuselage_point(void *self, double lx, double ly, double lz, double p[3]);
/** One of the helicopter's load springs (its law; stiffness k_n_m, damping
 *  d_ns_m: [load] k, d are sized for its own 10 kg load) between body_pt (body
 *  frame, m) and load_pt (frame of load, a body of another world), force on
 *  both; returns the spring's length (m). */
double pm_heli_load_spring(void *self, struct dxBody *load, double k_n_m, double d_ns_m,
                           const double body_pt[3], const double load_pt[3]);

#endif
