/*
 * rc_kin.h - the service robot's geometry in single precision: forward
 * kinematics of the 6R arm (standard DH), its closed-form inverse (Paul &
 * Zhang 1986 for the PUMA 560's spherical wrist, as Corke's ikine6s) with
 * reach, singularity and joint-limit checks, and the containers' slots.
 *
 * Frames (docs/robot.md): world z up, floor z = 0. The arm base (DH frame 0)
 * sits at (px, py, base_z) in world with world's orientation, (px, py) the
 * platform's axes. Joint variable q_i (what the encoder measures, 0 at the
 * joint's zero) gives DH theta_i = q_i + theta_offset_i. The grip frame is
 * frame 6 moved tool_d along z6. A grip pose's angles (roll, pitch, yaw) are
 * ZYX Euler angles of the grip frame in world: R = Rz(yaw) Ry(pitch) Rx(roll);
 * "pointing straight down with yaw psi" is roll = 180 deg, pitch = 0,
 * yaw = psi (z_grip = -z_world, x_grip = (cos psi, sin psi, 0)).
 *
 * Slot k (1-based) of container c: centre ref + Rz(yaw) (slot_d + (k-1) slot_s,
 * 0, 0) at z = floor_z; the load (a cube of side load_size) rests with its
 * centre load_size/2 above that; the grip target is the load's top face
 * centre, pointing down, grip yaw = container yaw.
 */
#ifndef RC_KIN_H
#define RC_KIN_H

#include <stdint.h>

#define RC_N_ARM 6          /* arm joints J1..J6 */
#define RC_N_AXES 8         /* + platform x (J7), y (J8) */
#define RC_N_CONTAINERS 3   /* the cell's c1, c2 and one more (the helicopter's h1) */
#define RC_MAX_SLOTS 8
#define RC_IK_BRANCHES 8    /* arm left/right x elbow up/down x wrist flip */

typedef struct rc_dh {
    float d_m, a_m, alpha_rad, theta_offset_rad;
} rc_dh_t;

typedef struct rc_arm {
    rc_dh_t dh[RC_N_ARM];
    float q_min_rad[RC_N_ARM], q_max_rad[RC_N_ARM], q_home_rad[RC_N_ARM];
    float tool_d_m;                 /* grip point from frame 6 along z6 */
    /* singularity margins: refuse a target closer than these */
    float wrist_min_rad;            /* |theta5| (mod pi) below: axes 4 and 6 aligned */
    float elbow_min_rad;            /* elbow angle Psi (or pi - Psi) below: arm stretched/folded */
    float shoulder_min_m;           /* wrist centre nearer than this to the shoulder line */
} rc_arm_t;

typedef struct rc_container {
    float x_m, y_m, yaw_rad;        /* reference point, world */
    float floor_z_m;                /* top of its floor */
    uint8_t slot_count;             /* 1..RC_MAX_SLOTS */
    float slot_s_m, slot_d_m;       /* spacing, offset of slot 1 */
    float park_x_m, park_y_m;       /* platform position serving it */
    uint8_t tag;                    /* its RCL letter: RC_TAG_CELL ("c1") or RC_TAG_HELI ("h1") */
} rc_container_t;

/* A container's RCL name is its letter and its number among the containers of
 * that letter, in configuration order: c1, c2, h1 (docs/robot.md). */
#define RC_TAG_CELL 0u      /* "c": the cell's containers (0: what a zeroed config says) */
#define RC_TAG_HELI 1u      /* "h": a container carried by the helicopter */

/** A pose: position and rotation matrix (columns: the frame's x, y, z axes). */
typedef struct rc_pose {
    float p_m[3];
    float r[3][3];
} rc_pose_t;

/** Why a target has no solution (codes of RC_EVENT.code, tools/dbc/hil.dbc). */
typedef struct rc_ik_diag {
    uint8_t code;    /* 0 ok, or HIL_DBC_RC_EVENT_CODE_{OUT_OF_REACH,SINGULAR,JOINT_LIMIT}_CHOICE */
    uint8_t joint;   /* 1..6 for JOINT_LIMIT (the first joint outside), else 0 */
} rc_ik_diag_t;

/** R = Rz(yaw) Ry(pitch) Rx(roll). */
void rc_rot_zyx(float roll_rad, float pitch_rad, float yaw_rad, float r[3][3]);
/** The grip pose "pointing straight down" at p with yaw. */
void rc_pose_down(const float p_m[3], float yaw_rad, rc_pose_t *out);

/** Check that the DH table has the PUMA structure the closed form needs
 *  (a1 = d2 = a4 = a5 = a6 = d5 = 0, alpha = +-90, 0, -+90, +-90, -+90, 0 deg).
 *  0 or -HAL_EINVAL. */
int rc_arm_check(const rc_arm_t *arm);
/** Grip pose in the arm base frame for joint variables q. */
void rc_fk(const rc_arm_t *arm, const float q_rad[RC_N_ARM], rc_pose_t *out);
/**
 * One closed-form branch (bit 0 left arm, bit 1 elbow down, bit 2 wrist
 * flipped) for grip pose t in the arm base frame. q is wrapped into the
 * joint limits where a multiple of 2 pi allows. 0, or -HAL_ERANGE with
 * diag (out of reach, within a singularity margin, outside a joint limit).
 */
int rc_ik_branch(const rc_arm_t *arm, const rc_pose_t *t, unsigned branch, float q_rad[RC_N_ARM],
                 rc_ik_diag_t *diag);
/**
 * The solution nearest q_near (NULL: home; distance = the joint steps
 * weighted by how much of the arm they swing: 1, 1, 1, 0.5, 0.5, 0.25) among
 * the branches inside the limits and the singularity margins.
 * 0, or -HAL_ERANGE with diag: OUT_OF_REACH (no branch reaches the pose),
 * else the code of the nearest branch that reaches it (SINGULAR, JOINT_LIMIT).
 */
int rc_ik(const rc_arm_t *arm, const rc_pose_t *t, const float q_near_rad[RC_N_ARM],
          float q_rad[RC_N_ARM], rc_ik_diag_t *diag);
/**
 * rc_ik for the next point of a continuous path from q_prev: also refused
 * (SINGULAR) when the solution is more than max_step_rad from q_prev in
 * some joint, i.e. the path would pass a singularity or switch
 * configuration: never a jump.
 */
int rc_ik_track(const rc_arm_t *arm, const rc_pose_t *t, const float q_prev_rad[RC_N_ARM], float max_step_rad,
                float q_rad[RC_N_ARM], rc_ik_diag_t *diag);

/** World position of slot k (1-based) of c: the slot centre on its floor. */
void rc_slot_centre(const rc_container_t *c, unsigned k, float out_m[3]);
/** The grip pose (world) that holds the load resting in slot k. */
void rc_slot_grip_pose(const rc_container_t *c, unsigned k, float load_size_m, rc_pose_t *out);
/** A world pose expressed in the arm base frame of a platform at (px, py). */
void rc_world_to_arm(const rc_pose_t *world, float px_m, float py_m, float base_z_m, rc_pose_t *out);

#endif /* RC_KIN_H */
