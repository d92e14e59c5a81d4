/*
 * registry.c - the models compiled into the plant (pm_models[], model.h).
 *
 * The helicopter is referenced weakly so the plant still links while its
 * model is absent: an undefined weak symbol has address NULL, which simply
 * ends the table early (it is the last entry on purpose).
 */
#include "model.h"

extern const pm_model_ops_t pm_youbot_arm_ops;
extern const pm_model_ops_t pm_helicopter_ops __attribute__((weak));

const pm_model_ops_t *const pm_models[] = {
    &pm_youbot_arm_ops,
    &pm_helicopter_ops, /* NULL when ode_models/helicopter.c is not linked */
    NULL,
};
