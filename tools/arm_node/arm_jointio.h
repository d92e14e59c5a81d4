/*
 * arm_jointio.h - the joint board's motor I/O on the emulated STM32F407:
 * TIM1 (advanced-control timer: center-aligned PWM, repetition counter,
 * compare preload, complementary outputs, dead time stored, MOE, TRGO),
 * TIM2 (encoder mode), ADC1 (injected group, timer or software trigger,
 * offsets, JEOC interrupt; conversion times) at register level (RM0090 13,
 * 17, 18; the break input is the board's overcurrent comparator), and
 * behind them the board's power stage and winding: the joint
 * board model jbm.c (the same source as the sim node's), run natively at
 * each PWM period with the duty the image wrote in TIM1's compare
 * registers, its current in the ADC's data register. The plant's
 * JOINT_SENSE (encoder count, halls, motor speed) and JOINT_SUPPLY arrive
 * here (arm_node --joint-io), JOINT_DRIVE is built from here: the image
 * sees only registers. Board wiring and scaling: joint_board_io.h.
 * docs/board.md "The image in the loop" says what is covered.
 */
#ifndef ARM_JOINTIO_H
#define ARM_JOINTIO_H

#include <stdbool.h>
#include <stdint.h>

#include "jbm.h"

#define AJ_TIM_REGS 21u /* CR1 .. DMAR, OR */
#define AJ_ADC_REGS 20u /* SR .. DR */

typedef void (*aj_pend_fn)(void *ctx, uint32_t irq);

typedef struct aj_drive {
    int32_t i_mA;      /* winding current */
    int32_t pwm;       /* the winding's duty, Q15 (HAL_JOINT_PWM_FULL) */
    int32_t v_mV;      /* the winding's voltage */
    bool enable;       /* bridge switching */
} aj_drive_t;

typedef struct aj {
    aj_pend_fn pend;
    void *pend_ctx;
    /* TIM1 */
    uint32_t t1[AJ_TIM_REGS];
    uint32_t t1_arr, t1_psc, t1_ccr[4]; /* shadow (active) registers */
    uint32_t t1_rep;                   /* repetition down-counter */
    bool t1_run;
    bool t1_next_over;                 /* the next event is an overflow (counting up) */
    uint64_t t1_next;                  /* cycle of the next overflow/underflow */
    uint64_t t1_start;                 /* cycle the counter was last at 0 counting up */
    uint64_t updates;                  /* update events */
    uint64_t breaks;                   /* overcurrent trips (break input) */
    /* TIM2 (encoder) */
    uint32_t t2[AJ_TIM_REGS];
    int32_t enc_last;                  /* the plant's count at the last sample */
    /* ADC1 + common */
    uint32_t adc[AJ_ADC_REGS];
    uint32_t adc_ccr;
    uint64_t adc_done;                 /* end of the running injected group */
    uint16_t adc_raw[4];               /* its samples (counts) */
    uint64_t conversions;
    /* the board behind the pins */
    bool connected;                    /* arm_node --joint-io: the plant's I/O */
    uint8_t hall_plant, hall;          /* the plant's code; the one at the pins */
    jbm_t motor;
    double temp_C;
    uint64_t adv_at;                   /* the motor model is integrated up to here */
    int32_t eff_num;                   /* the winding's duty: eff_num / eff_full */
    uint32_t eff_full;
    bool eff_en;
} aj_t;

void aj_init(aj_t *j, aj_pend_fn pend, void *ctx);
/** Chip reset: the blocks' registers to their reset values (the motor and
 *  the encoder's position go on: they are not the chip). */
void aj_reset(aj_t *j, uint64_t now);
/** Whether off (from 0x40000000) is one of these blocks. */
bool aj_owns(uint32_t off);
uint32_t aj_read(aj_t *j, uint32_t off, uint64_t now);
void aj_write(aj_t *j, uint32_t off, uint32_t v, uint64_t now);
/** The next cycle something happens (UINT64_MAX: nothing). */
uint64_t aj_next_event(const aj_t *j);
/** Everything due up to now, each at its own cycle. */
void aj_do_events(aj_t *j, uint64_t now);
/** Input data register bits these pins give (GPIO port 0 = A). */
uint32_t aj_gpio_idr(const aj_t *j, uint32_t port);

/* plant side (arm_node) */
void aj_connect(aj_t *j, const jbm_params_t *motor);
void aj_sense(aj_t *j, uint64_t now, int32_t pos_ticks, uint8_t hall, double speed_rpm);
void aj_supply(aj_t *j, uint64_t now, double supply_V, double temp_C);
/** The winding's state now (integrated to now). */
aj_drive_t aj_drive(aj_t *j, uint64_t now);

#endif /* ARM_JOINTIO_H */
