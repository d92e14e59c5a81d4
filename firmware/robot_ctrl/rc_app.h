/*
 * rc_app.h - the service robot's cell controller: RCL missions over ISO-TP,
 * the WITAS Table 1 step machine per MOVE, inverse geometry checked before
 * anything moves, the eight joints driven over TMCL + process data like the
 * youBot host drives its arm, the magnet grip (docs/robot.md).
 *
 * Given a HAL table and a configuration at init and handed time:
 * rc_app_rx() for each frame received, rc_app_step() every control period
 * (10 ms: it sends PD_IN_J1..J8 and ROBOT_GRIP_CMD, RC_STATUS every 100 ms,
 * the heartbeat every 1 s, RC_EVENT on events, TMCL requests while
 * configuring the joints).
 *
 * Axes: 0..5 the arm joints J1..J6 (rad), 6, 7 the platform's x (J7) and
 * y (J8) (m). Module id / TMCL address of axis i is i + 1. The encoders are
 * absolute: pos_ticks = q * ticks_per_unit (0 at q = 0, the plant's frame).
 */
#ifndef RC_APP_H
#define RC_APP_H

#include <stdbool.h>
#include <stdint.h>

#include "hal.h"
#include "isotp.h"
#include "rc_kin.h"
#include "rc_rcl.h"

#define RC_NODE_ID 17
#define RC_STATUS_EVERY 10        /* control periods per RC_STATUS (100 ms) */
#define RC_OPERATOR_POLL_EVERY 10 /* control periods per operator poll (100 ms, [WITAS-paper] §3.3) */
#define RC_HEARTBEAT_EVERY 100    /* control periods per heartbeat (1 s) */
#define RC_MAX_SEGMENTS 3         /* motions in one step */
#define RC_TMCL_INIT_LEN 8        /* configuration requests per joint */

/* RC_STATUS.flags */
#define RC_FLAG_GRAB 0x01u
#define RC_FLAG_DPLATF 0x02u
#define RC_FLAG_DMANIP 0x04u
#define RC_FLAG_DGRAB 0x08u

/** One axis on the wire (joint_ctrl's units) and its motion limits. */
typedef struct rc_axis {
    float ticks_per_unit;   /* encoder ticks per rad (arm) or per m (platform); signed */
    float ticks_per_rev;    /* encoder ticks per motor revolution (rpm conversion) */
    float q_min, q_max;     /* travel: the soft limits handed to the joint (rad or m) */
    float v_max, a_max;     /* the controller's interpolation: unit/s, unit/s^2 */
} rc_axis_t;

/** Everything the controller knows (the sim main fills it from plant/params/service_robot.params). */
typedef struct rc_config {
    rc_arm_t arm;                       /* geometry, limits, home, singular margins */
    rc_axis_t axis[RC_N_AXES];
    float base_z_m;                     /* arm base above the floor */
    float platf_x_min_m, platf_x_max_m, platf_y_min_m, platf_y_max_m;
    float load_size_m;
    uint8_t n_containers;
    rc_container_t cont[RC_N_CONTAINERS];
    uint8_t start_container, start_slot; /* where the load is at power-on */
    float approach_dz_m;                /* approach point above a slot's grip pose */
    float cart_v_mps, cart_a_mps2;      /* the straight descent / lift at a slot */
    /* step criteria ([WITAS-paper] Table 1): error and rate under thresholds, held */
    float platf_eps_m, platf_eps_mps;   /* Dplatf */
    float manip_eps_rad, manip_eps_rad_s; /* Dmanip */
    float grab_eps_um, grab_eps_um_s;   /* Dgrab: connector gap and its rate */
    uint16_t hold_periods;              /* control periods a criterion must hold */
    float drop_gap_um;                  /* carrying with a larger gap: dropped */
    uint32_t step_timeout_ms;           /* a step's criterion not met by then: timeout */
    uint32_t feedback_timeout_ms;       /* a joint or the grip silent this long: fault */
    uint32_t tmcl_timeout_ms;           /* a TMCL reply not seen by then: joint fault */
    float v_margin;                     /* AP 4 = v_max * v_margin (position loop clip) */
    bool manual;                        /* --step manual: each step waits for the operator */
    uint32_t period_us;                 /* control period */
} rc_config_t;

enum rc_state {
    RC_ST_IDLE = 0, RC_ST_RUNNING = 1, RC_ST_WAITING = 2, RC_ST_DONE = 3, RC_ST_ERROR = 4,
};

typedef struct rc_feedback {
    int32_t pos_ticks, vel_rpm;
    uint32_t flags;
    bool seen;
    uint64_t t_us;
} rc_feedback_t;

/** A command after validation: everything it needs, solved before anything moves. */
typedef struct rc_plan {
    uint8_t src_slot, dst_slot;            /* MOVE: resolved 1-based slots */
    float q_src_app[RC_N_ARM], q_src[RC_N_ARM], q_dst_app[RC_N_ARM], q_dst[RC_N_ARM];
    float q_target[RC_N_ARM];              /* MOVETO (solved), MOVEJ (as given) */
    float platf[2];                        /* MOVETO: where the platform stays; MOVEJ: its target */
} rc_plan_t;

typedef struct rc_segment {
    uint8_t kind;              /* 1 joint interpolation, 2 straight grip line */
    uint16_t axes;             /* joint: bit i = axis i moves */
    float q0[RC_N_AXES], q1[RC_N_AXES];
    rc_pose_t p0, p1;          /* line: grip poses in the arm base frame */
    uint32_t dur_us;
} rc_segment_t;

typedef struct rc_app {
    const hal_ops_t *hal;
    void *hal_ctx;
    rc_config_t cfg;
    isotp_rx_t isotp;
    uint8_t isotp_buf[ISOTP_MAX_LEN]; /* RCL texts up to ISO-TP's 4095 bytes (32 long MOVETOs fit) */
    /* inputs */
    rc_feedback_t fb[RC_N_AXES];
    uint16_t gap_um, prev_gap_um;
    bool magnet_power, grabbed, grip_seen;
    uint64_t grip_t_us;
    uint8_t operator_cmd;          /* latched RC_OPERATOR command, 0 none */
    /* joint configuration over TMCL */
    uint8_t tmcl_next[RC_N_AXES];  /* index of the next init request */
    bool tmcl_wait[RC_N_AXES];
    uint8_t tmcl_cmd[RC_N_AXES];
    uint64_t tmcl_sent_us[RC_N_AXES];
    bool configured;
    /* mission */
    rc_cmd_t cmds[RC_MAX_CMDS];
    rc_plan_t plan[RC_MAX_CMDS];
    uint8_t n_cmds, cur, step;
    bool have_mission, step_active;
    uint8_t occupied[RC_N_CONTAINERS]; /* bit k-1: slot k holds the load */
    uint8_t state;                 /* enum rc_state */
    uint16_t mission_seq;
    uint64_t step_since_us;
    uint16_t held;                 /* periods the step's criterion has held */
    /* motion */
    rc_segment_t seg[RC_MAX_SEGMENTS];
    uint8_t n_seg, seg_i;
    uint64_t seg_since_us;
    float q_sp[RC_N_AXES];         /* set-points sent every period */
    float q_goal[RC_N_AXES];       /* the step's final set-points (the criteria's reference) */
    float q_sp_last[RC_N_AXES], v_sp[RC_N_AXES]; /* last period's set-points and their rate */
    bool braking;                  /* after an error: every axis ramps to rest at a_max */
    bool magnet_on;
    /* bookkeeping */
    uint64_t now_us;
    uint32_t steps;
    uint8_t flags;                 /* RC_STATUS.flags of the last period */
    uint8_t last_error, last_error_detail;
} rc_app_t;

/** The defaults of the thresholds and speeds (geometry left zero: the caller fills it). */
void rc_config_defaults(rc_config_t *cfg);
/** Check a configuration: 0 or -HAL_EINVAL. */
int rc_config_check(const rc_config_t *cfg);
/** Initialise with a configuration (copied). 0 or -HAL_EINVAL. */
int rc_app_init(rc_app_t *self, const hal_ops_t *hal, void *hal_ctx, const rc_config_t *cfg);
/** One received frame at sim time now_us. */
void rc_app_rx(rc_app_t *self, const hal_can_frame_t *frame, uint64_t now_us);
/** The control step at sim time now_us. */
void rc_app_step(rc_app_t *self, uint64_t now_us);
/** Parse and validate a mission text as if it came over ISO-TP (tests, tools). */
void rc_app_on_text(rc_app_t *self, const uint8_t *text, uint16_t len);

#endif /* RC_APP_H */
