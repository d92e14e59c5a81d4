/*
 * joint_common.h - what both joint images (main_joint.c: the real board,
 * main_joint_pil.c: processor in the loop) do alike around the unchanged
 * jc_ application.
 */
#ifndef JOINT_COMMON_H
#define JOINT_COMMON_H

#include "board.h"
#include "jc.h"

/** The stored TMCL bit rate (GP 69: 1=10k .. 8=1M, as on the module) applies
 *  from boot; a changed GP 69 takes effect after STGP and a reset. */
void joint_apply_stored_bitrate(board_t *b, jc_t *jc);

#endif /* JOINT_COMMON_H */
