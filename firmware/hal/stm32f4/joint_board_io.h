/*
 * joint_board_io.h - the joint board's wiring around the STM32F407 (the
 * schematic, as data): which timer, ADC channel and pins carry the motor's
 * I/O, the analog front end's scaling and the BLDC commutation table.
 * Included by the drivers (tim_pwm3.c, tim_enc.c, adc_inj.c, main_joint.c)
 * and by the emulator's model of the board's analog/power side
 * (tools/arm_node/arm_jointio.c), so both sides agree on the board.
 *
 *   TIM1  CH1..3 PA8/PA9/PA10, CH1N..3N PB13/PB14/PB15 (AF1): three half
 *         bridges, phases A, B, C; 20 kHz center-aligned, dead time; TRGO =
 *         update starts the injected ADC conversions
 *   TIM2  CH1 PA0, CH2 PA1 (AF1): the quadrature encoder (32-bit counter)
 *   PC6..PC8: hall sensors H1..H3 (inputs, pull-ups)
 *   ADC1  IN10 PC0: phase current shunt amplifier (bidirectional, 1.65 V = 0 A)
 *         IN11 PC1: supply divider; IN16: the chip's temperature sensor
 *   PB12: TIM1_BKIN, the overcurrent comparator (low above 15 A): break
 *   PB0:  test point, high during the current and the control step (scope)
 */
#ifndef JOINT_BOARD_IO_H
#define JOINT_BOARD_IO_H

#include <stdint.h>

#define JBIO_PWM_HZ 20000u            /* current loop: one step per PWM period */
#define JBIO_TIM_CLK_HZ 168000000u    /* TIM1 on APB2 (84 MHz, x2 as PPRE2 != 1) */
/* center-aligned: the counter goes 0..ARR..0, one period = 2 x ARR clocks */
#define JBIO_PWM_ARR (JBIO_TIM_CLK_HZ / (2u * JBIO_PWM_HZ))
#define JBIO_DEAD_TIME_NS 500u        /* gate driver + MOSFET turn-off margin */

#define JBIO_HALL_PORT_PIN0 6u        /* PC6 = H1, PC7 = H2, PC8 = H3 */
#define JBIO_HALL_MASK 7u
#define JBIO_TP_PIN 0u                /* PB0 test point */
/* the shunt amplifier's window comparator pulls TIM1_BKIN (PB12, AF1, pull-up)
 * low above this current either way: the bridge's hardware trip */
#define JBIO_BKIN_PIN 12u
#define JBIO_OVERCURRENT_MA 15000u

#define JBIO_ADC_BITS 12u
#define JBIO_ADC_FULL (1u << JBIO_ADC_BITS)
#define JBIO_VREF_MV 3300u
#define JBIO_CH_CURRENT 10u           /* injected rank 1 -> JDR1 */
#define JBIO_CH_SUPPLY 11u            /* rank 2 -> JDR2 */
#define JBIO_CH_TEMP 16u              /* rank 3 -> JDR3 */
/* 5 mOhm shunt x 20 amplifier = 100 mV/A around mid-supply: +-16.5 A */
#define JBIO_ISENSE_MV_PER_A 100u
#define JBIO_ISENSE_ZERO_COUNTS (JBIO_ADC_FULL / 2u)
/* supply divider 150k/10k: 1/16, 52.8 V full scale */
#define JBIO_VBUS_DIVIDER 16u
/* temperature sensor (DS8626 5.3.21, typical): 760 mV at 25 C, 2.5 mV/C */
#define JBIO_TEMP_V25_MV 760u
#define JBIO_TEMP_UV_PER_C 2500u

/* Six-step commutation: for each hall code H1 | H2 << 1 | H3 << 2 (the
 * plant's: H1 high for 0..180 deg electrical, H2 120..300, H3 240..60) the
 * phase driven high (+1) and low (-1) for positive torque, the third
 * floating (0). Codes 0 and 7 are no valid position: the bridge is off. */
static const int8_t jbio_commutation[8][3] = {
    {0, 0, 0},   /* 0: invalid */
    {1, 0, -1},  /* 1:  60..120 deg: A+ C- */
    {-1, 1, 0},  /* 2: 180..240 deg: B+ A- */
    {0, 1, -1},  /* 3: 120..180 deg: B+ C- */
    {0, -1, 1},  /* 4: 300..360 deg: C+ B- */
    {1, -1, 0},  /* 5:   0..60 deg:  A+ B- */
    {-1, 0, 1},  /* 6: 240..300 deg: C+ A- */
    {0, 0, 0},   /* 7: invalid */
};

#endif /* JOINT_BOARD_IO_H */
