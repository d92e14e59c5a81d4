/*
 * tim_enc.h - quadrature encoder on a general-purpose timer in encoder mode
 * (RM0090 18.3.16): TI1 and TI2 (the encoder's A and B) through the input
 * filters, the counter counting up or down on every edge of both (SMS = 011,
 * x4), so CNT is the position in encoder ticks. On TIM2 or TIM5 the counter
 * has 32 bits: read as int32_t it is the signed position. The driver takes
 * the register block by pointer.
 */
#ifndef TIM_ENC_H
#define TIM_ENC_H

#include <stdint.h>

#include "stm32f4_regs.h"

#define TIM_ENC_FILTER_MAX 15u

typedef struct tim_enc {
    tim_regs_t *tim;
} tim_enc_t;

/** Encoder mode 3 with input filter ic_filter (0..15, RM0090 ICxF), counter
 *  full 32-bit range, started from the value it holds (0 after a reset; the
 *  emulator presets the plant's count there, docs/board.md). 0 or -EINVAL. */
int tim_enc_init(tim_enc_t *e, tim_regs_t *tim, uint32_t ic_filter);
/** The position, ticks since the counter started (or was last set). */
int32_t tim_enc_pos_ticks(const tim_enc_t *e);

#endif /* TIM_ENC_H */
