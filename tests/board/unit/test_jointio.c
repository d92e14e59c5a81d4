/* test_jointio.c - the joint board's drivers and the emulator's model of the
 * peripherals they drive.
 *
 * Drivers (tim_pwm3.c, tim_enc.c, adc_inj.c) on register blocks in RAM: the
 * values RM0090 asks for (center-aligned, RCR, PWM mode 1, dead time, MOE,
 * TRGO; encoder mode 3 with filters; the injected sequence's JSQ placement,
 * sample times, offsets, trigger).
 *
 * Model (tools/arm_node/arm_jointio.c) through its register bus, with the
 * sequences the drivers write: TIM1's update every 2 x ARR cycles (RCR = 1),
 * the conversion started by TRGO ending after its conversion time with the
 * JEOC interrupt, the winding current in JDR1 the one the board model gives
 * for the duty in the compare registers (bit for bit against jbm_step run
 * directly), the bridge off without MOE or with a floating phase, the halls at
 * PC6..8 from the next period, the encoder counter following the plant. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "adc_inj.h"
#include "arm_jointio.h"
#include "arm_mcu.h"
#include "check.h"
#include "hal.h"
#include "jbm.h"
#include "joint_board_io.h"
#include "tim_enc.h"
#include "tim_pwm3.h"

#define TIM1_OFF 0x10000u
#define TIM2_OFF 0x00000u
#define ADC1_OFF 0x12000u
#define ADC_CCR_OFF 0x12304u
#define IRQ_ADC 18u
#define IRQ_TIM1_BRK 24u

static int s_pends[100];

static void pend(void *ctx, uint32_t irq)
{
    (void)ctx;
    if (irq < 100u) s_pends[irq]++;
}

static void test_drivers(void)
{
    tim_regs_t t;
    memset(&t, 0, sizeof t);
    pwm3_t p;
    CHECK_EQ(pwm3_init(&p, &t, 1u, 10u), -22);
    CHECK_EQ(pwm3_init(&p, &t, JBIO_PWM_ARR, 128u), -22);
    CHECK_EQ(pwm3_init(&p, &t, JBIO_PWM_ARR, 84u), 0);
    CHECK_EQ(JBIO_PWM_ARR, 4200);
    CHECK_EQ(t.ARR, 4200);
    CHECK_EQ(t.RCR, 1);
    CHECK_EQ(t.PSC, 0);
    CHECK_EQ(t.CR1, TIM_CR1_CEN | TIM_CR1_CMS_CENTER1 | TIM_CR1_ARPE | TIM_CR1_URS);
    CHECK_EQ((t.CR2 >> 4) & 7u, 2); /* MMS: update */
    CHECK_EQ(t.CCMR1, 0x6060);       /* OC1M = OC2M = 110, no preload */
    CHECK_EQ(t.CCMR2, 0x0060);
    CHECK_EQ(t.BDTR, 84 | TIM_BDTR_BKE); /* dead time, MOE clear, break input (active low) */
    CHECK_EQ(t.DIER, TIM_DIER_BIE);
    CHECK_EQ(t.CCER, 0);
    uint32_t ccr[3] = {3000, 1200, 5000};
    pwm3_set(&p, ccr, 5u);
    CHECK_EQ(t.CCR[0], 3000);
    CHECK_EQ(t.CCR[2], 4200);        /* clipped to ARR */
    CHECK_EQ(t.CCER, 0x505);         /* CC1E CC1NE CC3E CC3NE */
    pwm3_enable(&p, true);
    CHECK_EQ(t.BDTR, 84 | TIM_BDTR_BKE | TIM_BDTR_MOE);
    /* a trip: the hardware cleared MOE and set BIF */
    t.BDTR &= ~TIM_BDTR_MOE;
    t.SR = TIM_SR_BIF;
    CHECK(pwm3_take_break(&p));
    CHECK_EQ(t.SR & TIM_SR_BIF, 0);
    CHECK_EQ(p.breaks, 1);
    t.SR = 0;
    CHECK(!pwm3_take_break(&p));
    pwm3_enable(&p, true); /* set again after the trip (the driver knows it is off) */
    CHECK_EQ(t.BDTR, 84 | TIM_BDTR_BKE | TIM_BDTR_MOE);
    pwm3_enable(&p, false);
    CHECK_EQ(t.BDTR, 84 | TIM_BDTR_BKE);

    memset(&t, 0, sizeof t);
    t.CNT = 1234u; /* a preset position stays */
    tim_enc_t e;
    CHECK_EQ(tim_enc_init(&e, &t, 16u), -22);
    CHECK_EQ(tim_enc_init(&e, &t, 3u), 0);
    CHECK_EQ(t.SMCR, 3);
    CHECK_EQ(t.CCMR1, 0x3131);
    CHECK_EQ(t.ARR, 0xFFFFFFFFu);
    CHECK_EQ(t.CR1, TIM_CR1_CEN);
    CHECK_EQ(tim_enc_pos_ticks(&e), 1234);
    t.CNT = 0xFFFFFFF0u;
    CHECK_EQ(tim_enc_pos_ticks(&e), -16);

    adc_regs_t a;
    adc_common_regs_t c;
    memset(&a, 0, sizeof a);
    memset(&c, 0, sizeof c);
    adc_inj_t ai;
    adc_inj_cfg_t cfg = {.channels = {10, 11, 16}, .offset = {2048, 0, 0}, .n = 3, .jextsel = 1,
                         .sample_time = 1, .irq = true};
    CHECK_EQ(adc_inj_init(&ai, &a, &c, &cfg), 0);
    /* 3 conversions: JL = 2, ranks in JSQ2..JSQ4 */
    CHECK_EQ(a.JSQR, (2u << 20) | (10u << 5) | (11u << 10) | (16u << 15));
    CHECK_EQ(a.SMPR1, (1u << 0) | (1u << 3) | (1u << 18));
    CHECK_EQ(a.JOFR[0], 2048);
    CHECK_EQ(a.CR1, ADC_CR1_SCAN | ADC_CR1_JEOCIE);
    CHECK_EQ(a.CR2, ADC_CR2_ADON | (1u << 16) | (1u << 20));
    CHECK_EQ(c.CCR, ADC_CCR_ADCPRE_DIV4 | ADC_CCR_TSVREFE);
    a.SR = 0;
    CHECK(!adc_inj_take(&ai));
    a.SR = ADC_SR_JEOC | ADC_SR_JSTRT;
    CHECK(adc_inj_take(&ai));
    CHECK_EQ(a.SR & (ADC_SR_JEOC | ADC_SR_JSTRT), 0); /* written 0: cleared (rc_w0) */
    a.JDR[0] = 0xFFF0u; /* sign-extended -16 */
    CHECK_EQ(adc_inj_result(&ai, 0), -16);
    CHECK_EQ(adc_inj_result(&ai, 3), 0);
    cfg.n = 0;
    CHECK_EQ(adc_inj_init(&ai, &a, &c, &cfg), -22);
}

static aj_t s_j;

static void w(uint32_t off, uint32_t v, uint64_t now) { aj_write(&s_j, off, v, now); }
static uint32_t r(uint32_t off, uint64_t now) { return aj_read(&s_j, off, now); }

/* Run the model's events up to `until`. */
static void run_to(uint64_t until)
{
    for (;;) {
        uint64_t t = aj_next_event(&s_j);
        if (t > until) break;
        aj_do_events(&s_j, t);
    }
}

static void test_model(void)
{
    aj_t *j = &s_j;
    aj_init(j, pend, NULL);
    jbm_params_t mp = {.r_ohm = 0.978, .l_H = 0.573e-3, .kt_Nm_A = 0.0335, .supply_V = 24.0};
    aj_connect(j, &mp);
    aj_sense(j, 0, 78000, 5, 0.0); /* before power-on: the plant's start */
    CHECK_EQ(r(TIM2_OFF + 0x24u, 0), 78000);
    /* ADC as adc_inj_init writes it */
    w(ADC_CCR_OFF, 1u << 16 | 1u << 23, 0);
    w(ADC1_OFF + 0x0Cu, (1u << 0) | (1u << 3) | (1u << 18), 0);
    w(ADC1_OFF + 0x14u, 2048, 0);
    w(ADC1_OFF + 0x38u, (2u << 20) | (10u << 5) | (11u << 10) | (16u << 15), 0);
    w(ADC1_OFF + 0x04u, (1u << 8) | (1u << 7), 0);
    w(ADC1_OFF + 0x08u, 1u | (1u << 16) | (1u << 20), 0);
    /* TIM2 encoder */
    w(TIM2_OFF + 0x08u, 3u, 0);
    w(TIM2_OFF + 0x00u, 1u, 0);
    /* TIM1 as pwm3_init writes it, started at cycle 1000 */
    const uint64_t t0 = 1000, per = 2u * JBIO_PWM_ARR;
    w(TIM1_OFF + 0x44u, 84u, t0);
    w(TIM1_OFF + 0x2Cu, JBIO_PWM_ARR, t0);
    w(TIM1_OFF + 0x30u, 1u, t0);
    w(TIM1_OFF + 0x18u, 0x6060u, t0);
    w(TIM1_OFF + 0x1Cu, 0x0060u, t0);
    w(TIM1_OFF + 0x04u, 2u << 4, t0);
    w(TIM1_OFF + 0x14u, 1u, t0); /* UG */
    w(TIM1_OFF + 0x10u, 0u, t0);
    run_to(t0 + 700u); /* UG started a conversion too (TRGO = update) */
    w(ADC1_OFF + 0x00u, 0u, t0 + 700u);
    memset(s_pends, 0, sizeof s_pends);
    w(TIM1_OFF + 0x00u, (1u << 5) | (1u << 7) | (1u << 2) | 1u, t0);
    CHECK_EQ(aj_next_event(j), t0 + JBIO_PWM_ARR); /* overflow at ARR: no update (RCR) */
    run_to(t0 + JBIO_PWM_ARR);
    CHECK_EQ(j->updates, 1); /* the UG's */
    CHECK_EQ(r(TIM1_OFF + 0x24u, t0 + JBIO_PWM_ARR + 100u), JBIO_PWM_ARR - 100u); /* counting down */
    CHECK_EQ(r(TIM1_OFF + 0x00u, t0 + JBIO_PWM_ARR + 100u) & (1u << 4), 1u << 4);  /* DIR */
    run_to(t0 + per);
    CHECK_EQ(j->updates, 2); /* underflow: the update */
    CHECK_EQ(r(TIM1_OFF + 0x10u, t0 + per) & 1u, 1u); /* UIF */
    /* conversion: 3 x (15 + 12) ADC clocks of 8 CPU cycles (PCLK2/4) */
    const uint64_t conv = 3u * 27u * 8u;
    CHECK_EQ(aj_next_event(j), t0 + per + conv);
    CHECK_EQ(r(ADC1_OFF, t0 + per + conv - 1u) & 4u, 0);
    run_to(t0 + per + conv);
    CHECK_EQ(r(ADC1_OFF, t0 + per + conv) & 4u, 4u); /* JEOC */
    CHECK_EQ(s_pends[IRQ_ADC], 1);
    CHECK_EQ((int16_t)r(ADC1_OFF + 0x3Cu, t0 + per + conv), 0); /* no current: JDR1 = 2048 - JOFR1 */
    CHECK_EQ(r(ADC1_OFF + 0x40u, 0), (uint32_t)lround(24000.0 / 16.0 * 4096.0 / 3300.0)); /* supply */
    CHECK_EQ(r(ADC1_OFF + 0x44u, 0), (uint32_t)lround(760.0 * 4096.0 / 3300.0));        /* 25 C */
    /* the halls at the pins: the plant's code since the first update */
    CHECK_EQ(aj_gpio_idr(j, 2), 5u << 6);
    CHECK_EQ(aj_gpio_idr(j, 0), 0);

    /* drive: hall 5 = A+ B-, duty +10 % on the winding */
    uint64_t now = t0 + per + 1000u;
    const uint32_t half = JBIO_PWM_ARR / 2u, d = 210u;
    w(TIM1_OFF + 0x34u, half + d, now);
    w(TIM1_OFF + 0x38u, half - d, now);
    w(TIM1_OFF + 0x3Cu, half, now);
    w(TIM1_OFF + 0x20u, 0x055u, now); /* phases A, B: both switches */
    w(TIM1_OFF + 0x44u, 84u | (1u << 15), now); /* MOE */
    /* the same winding by jbm directly: the rest of this period, then whole ones */
    jbm_t ref;
    jbm_init(&ref, &mp);
    const uint64_t next_uev = t0 + 2u * per;
    jbm_step(&ref, (int32_t)(2u * d), (int32_t)JBIO_PWM_ARR, true, (double)(next_uev - now) / AM_SYSCLK_HZ);
    for (int k = 0; k < 200; k++)
        jbm_step(&ref, (int32_t)(2u * d), (int32_t)JBIO_PWM_ARR, true, (double)per / AM_SYSCLK_HZ);
    run_to(next_uev + 200u * per);
    CHECK(j->motor.i_A == ref.i_A, "model %.9f A, jbm %.9f A", j->motor.i_A, ref.i_A);
    CHECK(fabs(ref.i_A - 0.1 * 24.0 / 0.978) < 1e-3, "steady state %.6f A", ref.i_A);
    run_to(next_uev + 200u * per + conv);
    int32_t counts = (int16_t)r(ADC1_OFF + 0x3Cu, 0);
    CHECK_EQ(counts, lround(ref.i_A * 100.0 * 4096.0 / 3300.0));
    aj_drive_t dr = aj_drive(j, next_uev + 200u * per + conv);
    CHECK(dr.enable);
    CHECK_EQ(dr.pwm, lround(2.0 * d / JBIO_PWM_ARR * HAL_JOINT_PWM_FULL));
    CHECK(abs(dr.i_mA - (int32_t)lround(ref.i_A * 1000.0)) <= 1, "%d mA", dr.i_mA);
    /* a floating driven phase (CC2NE off): the bridge is off */
    now = next_uev + 201u * per;
    w(TIM1_OFF + 0x20u, 0x015u, now);
    CHECK(!aj_drive(j, now).enable);
    w(TIM1_OFF + 0x20u, 0x055u, now);
    CHECK(aj_drive(j, now).enable);
    /* MOE off: free-wheeling, the current decays */
    w(TIM1_OFF + 0x44u, 84u | (1u << 12), now); /* BKE on from here */
    double i0 = j->motor.i_A;
    run_to(now + 10u * per);
    CHECK(!aj_drive(j, now + 10u * per).enable);
    CHECK(j->motor.i_A < i0 * 0.5, "%.6f of %.6f", j->motor.i_A, i0);
    /* another sector: the pins change at the next update */
    aj_sense(j, now + 10u * per + 1u, 78000, 1, 0.0);
    CHECK_EQ(aj_gpio_idr(j, 2), 5u << 6);
    run_to(now + 12u * per);
    CHECK_EQ(aj_gpio_idr(j, 2), 1u << 6);

    /* overcurrent: the break input trips above 15 A (full duty on a stalled
     * motor: 24.5 A steady state), MOE cleared, BIF, the break interrupt;
     * MOE cannot be set while the current is above the trip */
    uint64_t t_trip = now + 12u * per;
    w(TIM1_OFF + 0x0Cu, 1u << 7, t_trip); /* BIE */
    w(TIM1_OFF + 0x34u, JBIO_PWM_ARR, t_trip);
    w(TIM1_OFF + 0x38u, 0u, t_trip);
    w(TIM1_OFF + 0x44u, 84u | (1u << 12) | (1u << 15), t_trip);
    aj_sense(j, t_trip, 78000, 5, 0.0);
    run_to(t_trip + 2u * per); /* the halls: A+ B- again */
    CHECK(aj_drive(j, t_trip + 2u * per).enable);
    uint64_t t_br = t_trip + 2u * per;
    while (j->breaks == 0u && t_br < t_trip + 100u * per) {
        t_br += per;
        run_to(t_br);
    }
    CHECK_EQ(j->breaks, 1);
    CHECK_EQ(s_pends[IRQ_TIM1_BRK], 1);
    CHECK_EQ(r(TIM1_OFF + 0x10u, 0) & (1u << 7), 1u << 7); /* BIF */
    CHECK_EQ(r(TIM1_OFF + 0x44u, 0) & (1u << 15), 0);       /* MOE */
    CHECK(!aj_drive(j, t_br).enable);
    double i_trip = j->motor.i_A; /* checked once per period: a period's rise past 15 A */
    CHECK(i_trip > 15.0 && i_trip < 17.0, "%.3f A at the trip", i_trip);
    w(TIM1_OFF + 0x44u, 84u | (1u << 12) | (1u << 15), t_br);
    CHECK_EQ(r(TIM1_OFF + 0x44u, 0) & (1u << 15), 0); /* still above: MOE stays clear */
    CHECK_EQ(j->breaks, 1);
    run_to(t_br + 40u * per); /* free-wheeling below the trip */
    w(TIM1_OFF + 0x44u, 84u | (1u << 12) | (1u << 15), t_br + 40u * per);
    CHECK_EQ(r(TIM1_OFF + 0x44u, 0) & (1u << 15), 1u << 15);
    w(TIM1_OFF + 0x44u, 84u, t_br + 40u * per);
    now = t_br + 40u * per;

    /* encoder: counting in mode 3 from the preset, DIR down, a write offsets */
    aj_sense(j, now, 78010, 1, 0.0);
    CHECK_EQ(r(TIM2_OFF + 0x24u, now), 78010);
    aj_sense(j, now, 77990, 1, 0.0);
    CHECK_EQ(r(TIM2_OFF + 0x24u, now), 77990);
    CHECK_EQ(r(TIM2_OFF + 0x00u, now) & (1u << 4), 1u << 4);
    w(TIM2_OFF + 0x24u, 0u, now);
    aj_sense(j, now, 78000, 1, 0.0);
    CHECK_EQ(r(TIM2_OFF + 0x24u, now), 10);
    /* a chip reset: the counter holds the plant's count again */
    aj_reset(j, now);
    CHECK_EQ(r(TIM2_OFF + 0x24u, now), 78000);
    CHECK_EQ(aj_next_event(j), UINT64_MAX);
}

int main(void)
{
    test_drivers();
    test_model();
    return check_summary("test_jointio");
}
