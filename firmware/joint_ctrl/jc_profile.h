/*
 * jc_profile.h - joint profiles: which joint a joint_ctrl is (module id,
 * factory parameter column, gear, encoder, linear axis), as data. The same
 * firmware drives the youBot's five joints and the service robot's PUMA
 * joints and platform axes (docs/joint_ctrl.md "Joint profiles").
 */
#ifndef JC_PROFILE_H
#define JC_PROFILE_H

#include <stdint.h>

#include "jc_params.h"

/* Factory columns of jc_params.c (one per profile, table order). */
enum {
    JC_SET_YOUBOT_J1 = 0, /* .. J5 = 4 */
    JC_SET_PUMA_J1 = 5,   /* .. J6 = 10 */
    JC_SET_PLATFORM_X = 11,
    JC_SET_PLATFORM_Y = 12,
};

typedef enum jc_axis {
    JC_AXIS_ROTARY = 0, /* position in motor ticks of a revolute joint */
    JC_AXIS_LINEAR = 1, /* prismatic axis: ticks_per_m ticks per metre */
} jc_axis_t;

typedef struct jc_profile {
    const char *name;       /* "youbot.j1", "puma.j3", "platform.x" */
    uint8_t module_id;      /* TMCL module id = node id: request id, reply 0x40+id,
                               PD 0x100+id, heartbeat 0x700+id */
    uint8_t set;            /* factory column (JC_SET_*) */
    jc_axis_t axis;
    uint32_t gear_milli;    /* motor turns per joint (pinion) turn, x1000 */
    uint16_t enc_ticks;     /* encoder ticks per motor turn (= factory AP 250) */
    uint32_t ticks_per_m;   /* linear axes: ticks per metre of travel; 0 rotary */
    int32_t supply_min_cV;  /* supply window of the board: under-voltage flag below */
    int32_t supply_max_cV;  /* over-voltage flag above (status bits 1, 2) */
    /* The motor the board drives (the sim board model's defaults). */
    uint32_t kt_uNm_A;      /* torque constant, uN*m/A */
    uint32_t r_mohm;        /* winding resistance, mOhm */
    uint32_t l_uH;          /* winding inductance, uH */
} jc_profile_t;

/** The profile called name, or NULL. */
const jc_profile_t *jc_profile_find(const char *name);
/** The youBot joint 1..5 profile, or NULL. */
const jc_profile_t *jc_profile_youbot(uint8_t joint);
/** Profile k (0-based, table order), or NULL past the end. */
const jc_profile_t *jc_profile_at(unsigned k);

#endif /* JC_PROFILE_H */
