/*
 * rc_rcl.h - Robot Command Language parser (docs/robot.md "RCL").
 *
 *   MOVE(src, dst)                      the Table 1 step machine: the load from
 *                                       src to dst; each end is a container "c1"
 *                                       (src: its occupied slot, dst: its first
 *                                       free slot) or a slot "c1.s2"; "h1" is
 *                                       the first container tagged helicopter
 *   MOVETO(x, y, z, roll, pitch, yaw)   the grip to a world pose: m, degrees
 *                                       (ZYX Euler angles, rc_kin.h)
 *   HOME()                              platform to the origin, arm home
 *   MOVEJ(q1, .., q6, px, py)           every axis to a joint-space target:
 *                                       the arm joints in degrees, the
 *                                       platform's axes in m (a saved joint
 *                                       trajectory replayed, docs/robot.md)
 *
 * One command per line; '#' starts a comment; blanks (space, tab, CR) are
 * free around tokens. Names are case-insensitive; numbers are decimal
 * ([+-]digits[.digits], no exponent, NaN or inf). The text is accepted
 * whole or refused with a code (RC_EVENT.code, tools/dbc/hil.dbc) and the
 * byte offset of the offending token.
 */
#ifndef RC_RCL_H
#define RC_RCL_H

#include <stddef.h>
#include <stdint.h>

#include "rc_kin.h"

#define RC_MAX_CMDS 32
#define RC_RCL_XYZ_MAX_M 100.0f   /* |x|, |y|, |z| of a MOVETO */
#define RC_RCL_ANGLE_MAX_DEG 360.0f /* MOVETO's angles and MOVEJ's q1..q6 */
#define RC_RCL_PLATF_MAX_M 100.0f /* |px|, |py| of a MOVEJ */

enum rc_cmd_kind { RC_CMD_MOVE = 1, RC_CMD_MOVETO = 2, RC_CMD_HOME = 3, RC_CMD_MOVEJ = 4 };

/** One end of a MOVE: container 1..n; slot 1..slot_count, or 0 for "the
 *  container's occupied (src) / first free (dst) slot". */
typedef struct rc_end {
    uint8_t container, slot;
} rc_end_t;

typedef struct rc_cmd {
    uint8_t kind;             /* enum rc_cmd_kind */
    rc_end_t src, dst;        /* MOVE */
    float pose[6];            /* MOVETO: x, y, z (m), roll, pitch, yaw (rad) */
    float q[RC_N_AXES];       /* MOVEJ: q1..q6 (rad), px, py (m) */
    uint16_t offset;          /* byte offset of the command's name */
} rc_cmd_t;

/** What the parser checks names against (the controller's configuration). */
typedef struct rc_rcl_world {
    uint8_t n_containers;                   /* 1..RC_N_CONTAINERS */
    uint8_t slot_count[RC_N_CONTAINERS];
    uint8_t tag[RC_N_CONTAINERS];           /* RC_TAG_CELL "c", RC_TAG_HELI "h" */
} rc_rcl_world_t;

typedef struct rc_rcl_error {
    uint8_t code;      /* HIL_DBC_RC_EVENT_CODE_*_CHOICE; 0 when accepted */
    size_t offset;     /* byte offset of the problem */
} rc_rcl_error_t;

/**
 * Parse text[0..len) into out[0..max). Returns the number of commands
 * (>= 1), or -HAL_EINVAL with *err (out[] is then garbage).
 */
int rc_rcl_parse(const char *text, size_t len, const rc_rcl_world_t *world, rc_cmd_t *out, int max,
                 rc_rcl_error_t *err);

#endif /* RC_RCL_H */
