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

/* The HAL ops both images serve from their board alike. ctx is the image's
 * own state, whose first member is its board_t (C11 6.7.2.1: a pointer to a
 * struct converts to a pointer to its first member). */
int joint_op_can_send(void *ctx, const hal_can_frame_t *f);
int joint_op_nvm_read(void *ctx, uint32_t off, void *buf, uint32_t len);
int joint_op_nvm_write(void *ctx, uint32_t off, const void *buf, uint32_t len);
uint32_t joint_op_nvm_size(void *ctx);
void joint_op_watchdog_kick(void *ctx);

#endif /* JOINT_COMMON_H */
