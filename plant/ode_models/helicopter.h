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

#endif
