/*
 * main_joint.c - joint_ctrl.elf: the youBot joint controller on the real
 * joint board (joint_board_io.h): the unchanged jc_ application driving a
 * three-phase bridge on TIM1 (tim_pwm3.c), its phase current, supply and
 * temperature sampled by ADC1's injected group at every PWM update
 * (adc_inj.c), the position from the quadrature encoder on TIM2 (tim_enc.c),
 * six-step commutation from the hall sensors on PC6..PC8. CAN (TMCL,
 * process data, heartbeats), parameters in flash sectors 1-2 and the
 * watchdog as in the PIL image (main_joint_pil.c), which instead gets its
 * sensors over CAN and runs the board model itself.
 *
 * Timing: the end of each injected conversion (20 kHz, triggered by TIM1's
 * update) runs the 50 us current step in the ADC interrupt; every 20th one
 * requests the 1 ms control step, run in thread mode right after it (so a
 * current step may preempt it, never the reverse). The application's time
 * advances in whole milliseconds of the SysTick clock, as in the PIL image.
 * Should the current interrupts stop (no PWM clock, a dead ADC), the control
 * step goes on from SysTick with the bridge off, so TMCL and the watchdog
 * keep working.
 *
 * Joint number: the board id straps PE2..PE0 (1..5), else -DJOINT_NODE_ID.
 */
#include <stddef.h>
#include <stdint.h>

#include "adc_inj.h"
#include "board.h"
#include "jc.h"
#include "joint_common.h"
#include "joint_board_io.h"
#include "tim_enc.h"
#include "tim_pwm3.h"

#ifndef JOINT_NODE_ID
#define JOINT_NODE_ID 1
#endif
#define TICK_US 1000u
#define CUR_STEPS_PER_TICK (JBIO_PWM_HZ / (1000000u / TICK_US))
#define CUR_LOST_US (2u * TICK_US)      /* no current step this long: step on SysTick */
#define DEAD_TICKS (JBIO_DEAD_TIME_NS * (BOARD_SYSCLK_HZ / 1000000u) / 1000u)
#define ENC_FILTER 3u                   /* fCK_INT/1, N = 8 (RM0090 ICxF): 95 ns at 84 MHz */
#define IRQ_ADC 18u
#define IRQ_TIM1_BRK 24u
#define BREAK_HOLD_STEPS CUR_STEPS_PER_TICK /* after a trip: the bridge off 1 ms */
#define RANK_CURRENT 0u
#define RANK_SUPPLY 1u
#define RANK_TEMP 2u
#define MV_PER_V 1000
#define UV_PER_MV 1000
#define CV_PER_V 100
#define DC_PER_C 10
#define TEMP_REF_DC 250                 /* the sensor's reference, 25 C */

_Static_assert(JOINT_NODE_ID >= 1 && JOINT_NODE_ID <= 5, "joint 1..5");
_Static_assert(FLASH_NVM_BANK_BYTES == JC_STORE_SLOT_SIZE, "one store slot per flash bank");
_Static_assert(CUR_STEPS_PER_TICK == 20u, "20 current steps per 1 ms control step");
_Static_assert(DEAD_TICKS < 128u, "dead time in DTG's linear range");

#define TIM1 ((tim_regs_t *)STM32_TIM1_BASE)
#define TIM2 ((tim_regs_t *)STM32_TIM2_BASE)
#define ADC1 ((adc_regs_t *)STM32_ADC1_BASE)
#define ADC_COMMON ((adc_common_regs_t *)STM32_ADC_COMMON_BASE)
#define RCC ((rcc_regs_t *)STM32_RCC_BASE)
#define GPIOA ((gpio_regs_t *)STM32_GPIOA_BASE)
#define GPIOB ((gpio_regs_t *)STM32_GPIOB_BASE)
#define GPIOC ((gpio_regs_t *)STM32_GPIOC_BASE)
#define NVIC_ISER0 (*(volatile uint32_t *)STM32_NVIC_ISER_BASE)

int main(void);
void ADC_IRQHandler(void);
void TIM1_BRK_TIM9_IRQHandler(void);
void board_step_end(void);

typedef struct jb {
    board_t board;
    pwm3_t pwm;
    tim_enc_t enc;
    adc_inj_t adc;
    int32_t pwm_duty;   /* the application's last duty (Q15) and enable */
    bool enable;
    volatile uint32_t cur_steps;  /* current steps run (ADC interrupt) */
    volatile uint32_t ctrl_req;   /* control steps requested by it */
    uint32_t break_hold;          /* current steps the bridge stays off after a trip */
} jb_t;
_Static_assert(offsetof(jb_t, board) == 0, "the joint_op_ HAL ops take ctx as its board_t");

static jb_t g_jb;
static jc_t g_jc;
static uint8_t g_joint = JOINT_NODE_ID;

/* ---- pins ---- */

static void pin_mode(gpio_regs_t *g, uint32_t pin, uint32_t mode)
{
    g->MODER = (g->MODER & ~(3u << (2u * pin))) | (mode << (2u * pin));
}

static void pin_af(gpio_regs_t *g, uint32_t pin, uint32_t af)
{
    pin_mode(g, pin, 2u);
    uint32_t r = pin / 8u, s = 4u * (pin % 8u);
    g->AFR[r] = (g->AFR[r] & ~(0xFu << s)) | (af << s);
    g->OSPEEDR |= 3u << (2u * pin);
}

static void io_init(void)
{
    RCC->AHB1ENR |= RCC_AHB1ENR_GPIOA | RCC_AHB1ENR_GPIOB | RCC_AHB1ENR_GPIOC;
    RCC->APB2ENR |= RCC_APB2ENR_TIM1 | RCC_APB2ENR_ADC1;
    RCC->APB1ENR |= RCC_APB1ENR_TIM2;
    (void)RCC->APB1ENR; /* 2 cycles before the blocks may be touched */
    static const uint8_t pwm_a[] = {8u, 9u, 10u}, pwm_b[] = {13u, 14u, 15u};
    for (uint32_t k = 0; k < PWM3_PHASES; k++) {
        pin_af(GPIOA, pwm_a[k], 1u); /* TIM1_CH1..3 */
        pin_af(GPIOB, pwm_b[k], 1u); /* TIM1_CH1N..3N */
    }
    pin_af(GPIOB, JBIO_BKIN_PIN, 1u); /* TIM1_BKIN: the overcurrent comparator */
    GPIOB->PUPDR = (GPIOB->PUPDR & ~(3u << (2u * JBIO_BKIN_PIN))) | (1u << (2u * JBIO_BKIN_PIN));
    pin_af(GPIOA, 0u, 1u); /* TIM2_CH1: encoder A */
    pin_af(GPIOA, 1u, 1u); /* TIM2_CH2: encoder B */
    for (uint32_t k = 0; k < 3u; k++) {
        uint32_t pin = JBIO_HALL_PORT_PIN0 + k;
        pin_mode(GPIOC, pin, 0u);
        GPIOC->PUPDR = (GPIOC->PUPDR & ~(3u << (2u * pin))) | (1u << (2u * pin)); /* open-collector halls */
    }
    pin_mode(GPIOC, 0u, 3u); /* IN10 current, IN11 supply: analog */
    pin_mode(GPIOC, 1u, 3u);
    pin_mode(GPIOB, JBIO_TP_PIN, 1u);
}

static uint8_t hall_code(void)
{
    return (uint8_t)((GPIOC->IDR >> JBIO_HALL_PORT_PIN0) & JBIO_HALL_MASK);
}

/* The test point: high from a step's start to its end (a scope measures the
 * steps on the board; the emulator measures them from board_step_end). */
static void tp_high(void)
{
    GPIOB->BSRR = 1u << JBIO_TP_PIN;
}

__attribute__((noinline)) void board_step_end(void)
{
    GPIOB->BSRR = 1u << (16u + JBIO_TP_PIN);
}

/* ---- HAL ops ---- */

static int op_enc_read(void *ctx, int32_t *pos, uint8_t *hall)
{
    jb_t *b = ctx;
    *pos = tim_enc_pos_ticks(&b->enc);
    *hall = hall_code();
    return 0;
}

static int32_t div_round(int64_t num, int64_t den)
{
    return (int32_t)(num >= 0 ? (num + den / 2) / den : -((-num + den / 2) / den));
}

static int op_cur_read(void *ctx, int32_t *i_mA)
{
    /* JDR1 = counts - JOFR1 (the zero-current level): signed counts */
    int32_t c = adc_inj_result(&((jb_t *)ctx)->adc, RANK_CURRENT);
    *i_mA = div_round((int64_t)c * JBIO_VREF_MV * MV_PER_V, (int64_t)JBIO_ADC_FULL * JBIO_ISENSE_MV_PER_A);
    return 0;
}

static int op_supply_read(void *ctx, int32_t *cV, int32_t *dC)
{
    jb_t *b = ctx;
    int32_t vbus = adc_inj_result(&b->adc, RANK_SUPPLY), t = adc_inj_result(&b->adc, RANK_TEMP);
    *cV = div_round((int64_t)vbus * JBIO_VREF_MV * JBIO_VBUS_DIVIDER * CV_PER_V, (int64_t)JBIO_ADC_FULL * MV_PER_V);
    int64_t t_uV = (int64_t)t * JBIO_VREF_MV * UV_PER_MV / JBIO_ADC_FULL;
    *dC = TEMP_REF_DC + div_round((t_uV - (int64_t)JBIO_TEMP_V25_MV * UV_PER_MV) * DC_PER_C, JBIO_TEMP_UV_PER_C);
    return 0;
}

/* Six-step: the hall code picks the phase pair; the duty's sign the
 * direction. The pair's midpoints move apart symmetrically about 50 %, so
 * the winding sees duty x supply: CCR = ARR/2 +- duty x ARR/2. */
static void bridge_apply(jb_t *b)
{
    const int8_t *w = jbio_commutation[hall_code()];
    bool valid = w[0] != 0 || w[1] != 0 || w[2] != 0;
    if (b->break_hold > 0u) { /* tripped: off for a while, then try again */
        b->break_hold--;
        valid = false;
    }
    if (!b->enable || !valid) {
        pwm3_enable(&b->pwm, false);
        return;
    }
    const int32_t half = (int32_t)(b->pwm.arr / 2u);
    int32_t d = div_round((int64_t)b->pwm_duty * half, HAL_JOINT_PWM_FULL);
    uint32_t ccr[PWM3_PHASES], mask = 0;
    for (uint32_t k = 0; k < PWM3_PHASES; k++) {
        ccr[k] = (uint32_t)(half + w[k] * d);
        if (w[k] != 0) {
            mask |= 1u << k;
        }
    }
    pwm3_set(&b->pwm, ccr, mask);
    pwm3_enable(&b->pwm, true);
}

static int op_pwm_write(void *ctx, int32_t pwm, bool enable)
{
    jb_t *b = ctx;
    b->pwm_duty = pwm > HAL_JOINT_PWM_FULL ? HAL_JOINT_PWM_FULL : (pwm < -HAL_JOINT_PWM_FULL ? -HAL_JOINT_PWM_FULL : pwm);
    b->enable = enable;
    bridge_apply(b);
    return 0;
}

static const hal_ops_t g_ops = {
    .can_send = joint_op_can_send,
    .nvm_read = joint_op_nvm_read,
    .nvm_write = joint_op_nvm_write,
    .nvm_size = joint_op_nvm_size,
    .watchdog_kick = joint_op_watchdog_kick,
    .joint_encoder_read = op_enc_read,
    .joint_current_read = op_cur_read,
    .joint_pwm_write = op_pwm_write,
    .joint_supply_read = op_supply_read,
};

/* The overcurrent trip (TIM1 break): the hardware already turned the bridge
 * off; keep it off for a millisecond before the current loop drives again. */
void TIM1_BRK_TIM9_IRQHandler(void)
{
    if (pwm3_take_break(&g_jb.pwm)) {
        g_jb.break_hold = BREAK_HOLD_STEPS;
    }
}

/* ---- the current step: end of the injected conversions, 20 kHz ---- */

void ADC_IRQHandler(void)
{
    jb_t *b = &g_jb;
    if (!adc_inj_take(&b->adc)) {
        return;
    }
    tp_high();
    jc_step_current(&g_jc);
    uint32_t n = b->cur_steps + 1u;
    b->cur_steps = n;
    if (n % CUR_STEPS_PER_TICK == 0u) {
        b->ctrl_req = b->ctrl_req + 1u;
    }
    board_step_end();
}

static void power_stage_init(jb_t *b)
{
    io_init();
    (void)tim_enc_init(&b->enc, TIM2, ENC_FILTER);
    const adc_inj_cfg_t acfg = {
        .channels = {JBIO_CH_CURRENT, JBIO_CH_SUPPLY, JBIO_CH_TEMP},
        .offset = {JBIO_ISENSE_ZERO_COUNTS, 0u, 0u},
        .n = 3u,
        .jextsel = ADC_JEXTSEL_TIM1_TRGO,
        .sample_time = ADC_SMP_15_CYCLES,
        .irq = true,
    };
    (void)adc_inj_init(&b->adc, ADC1, ADC_COMMON, &acfg);
    NVIC_ISER0 = (1u << IRQ_ADC) | (1u << IRQ_TIM1_BRK);
    (void)pwm3_init(&b->pwm, TIM1, JBIO_PWM_ARR, DEAD_TICKS); /* starts the updates: bridge off */
}

int main(void)
{
    static const bxcan_filter_t filters[] = {{0u, 0u}}; /* standard ids: TMCL, PD, heartbeats */
    jb_t *b = &g_jb;
    uint32_t strap = board_id_strap();
    if (strap >= 1u && strap <= 5u) {
        g_joint = (uint8_t)strap;
    }
    (void)board_init(&b->board, filters, 1u); /* CAN down: bus-off logic retries */
    jc_cfg_t cfg = {.joint = g_joint};
    if (jc_init(&g_jc, &g_ops, b, &cfg) != 0) {
        for (;;) {
            board_wait_for_interrupt(); /* the watchdog resets us */
        }
    }
    joint_apply_stored_bitrate(&b->board, &g_jc);
    power_stage_init(b);
    uint64_t app_us = 0, last_step_us = board_time_us(), last_cur_us = last_step_us;
    uint32_t ctrl_done = 0, cur_seen = 0;
    bool stepped = false;
    for (;;) {
        hal_can_frame_t f;
        while (bxcan_recv(&b->board.can, &f) == 1) {
            jc_on_frame(&g_jc, &f);
        }
        uint64_t now = board_time_us();
        (void)bxcan_poll(&b->board.can, (uint32_t)now);
        uint32_t req = b->ctrl_req, cur = b->cur_steps;
        if (cur != cur_seen) {
            cur_seen = cur;
            last_cur_us = now;
        }
        /* no current steps: the control step on SysTick, the bridge off */
        bool lost = now - last_cur_us >= CUR_LOST_US;
        if (lost) {
            pwm3_enable(&b->pwm, false);
        }
        if (req != ctrl_done || (lost && now - last_step_us >= TICK_US)) {
            ctrl_done = req;
            if (stepped) {
                /* whole periods (a flash stall counts as the periods it lasted) */
                uint64_t periods = (now - last_step_us + TICK_US / 2u) / TICK_US;
                app_us += TICK_US * (periods > 0u ? periods : 1u);
            }
            last_step_us = now;
            stepped = true;
            tp_high();
            jc_step_control(&g_jc, app_us);
            board_step_end();
            continue;
        }
        /* Sleep unless a request came in since the check: WFI wakes on a
         * pending interrupt even with PRIMASK set, which closes the window. */
        __asm volatile("cpsid i" ::: "memory");
        if (b->ctrl_req == ctrl_done) {
            board_wait_for_interrupt();
        }
        __asm volatile("cpsie i" ::: "memory");
    }
}
