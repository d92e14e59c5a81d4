/*
 * registry.c - the models compiled into the plant (pm_models[], model.h).
 *
 * A model is its file in ode_models/, its params file in params/ and one
 * line here.
 */
#include "model.h"

extern const pm_model_ops_t pm_youbot_arm_ops;
extern const pm_model_ops_t pm_helicopter_ops;
extern const pm_model_ops_t pm_service_robot_ops;
extern const pm_model_ops_t pm_robot_heli_ops;
extern const pm_model_ops_t pm_null_ops;

const pm_model_ops_t *const pm_models[] = {
    &pm_youbot_arm_ops,
    &pm_helicopter_ops,
    &pm_service_robot_ops,
    &pm_robot_heli_ops,
    &pm_null_ops,
    NULL,
};
