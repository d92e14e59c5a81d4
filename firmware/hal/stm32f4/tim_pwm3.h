/*
 * tim_pwm3.h - three-phase PWM on the advanced-control timer (TIM1, RM0090
 * 17): channels 1..3 with their complementary outputs drive three half
 * bridges, center-aligned (the counter runs 0..ARR..0, so the three phases
 * switch symmetrically about the period's middle and the bridge's ripple is
 * at twice the counter frequency), a dead time between a high and a low
 * switch of one phase, the outputs gated by BDTR.MOE (the main output
 * enable, cleared by the break input BKIN, active low: the board's
 * overcurrent trip; MOE then stays clear until software sets it again,
 * AOE = 0). TRGO is the update event, once per period
 * (RCR = 1: every other under/overflow), which starts the injected current
 * conversion (adc_inj.h). Compare registers are written without preload:
 * a duty written in the current step applies at once, in the same period.
 * The driver takes the register block by pointer (host tests hand a fake).
 */
#ifndef TIM_PWM3_H
#define TIM_PWM3_H

#include <stdbool.h>
#include <stdint.h>

#include "stm32f4_regs.h"

#define PWM3_PHASES 3u

typedef struct pwm3 {
    tim_regs_t *tim;
    uint32_t arr;        /* compare full scale: duty = CCR / ARR */
    uint32_t driven;     /* phases with both switches PWM-driven (bit k) */
    bool on;             /* MOE as last set (a break clears it: pwm3_take_break) */
    uint32_t breaks;     /* hardware trips seen */
} pwm3_t;

/** Configure and start the counter: period 2 x arr timer clocks, dead time
 *  dead_ticks (< 128), every output disabled and MOE clear (bridge off),
 *  the break input enabled (active low) with its interrupt. 0 or -EINVAL. */
int pwm3_init(pwm3_t *p, tim_regs_t *tim, uint32_t arr, uint32_t dead_ticks);
/** Compare values (0..arr each) and which phases switch (bit k: phase k
 *  PWM on both switches; clear: both switches off, the phase floats). */
void pwm3_set(pwm3_t *p, const uint32_t ccr[PWM3_PHASES], uint32_t driven_mask);
/** The main output enable (BDTR.MOE): false turns every switch off. While
 *  the break input is active the hardware keeps MOE clear. */
void pwm3_enable(pwm3_t *p, bool on);
/** From the break interrupt: a trip (BIF) seen? Clears it, counts it; the
 *  bridge is off (MOE cleared by the hardware) until pwm3_enable(true). */
bool pwm3_take_break(pwm3_t *p);

#endif /* TIM_PWM3_H */
