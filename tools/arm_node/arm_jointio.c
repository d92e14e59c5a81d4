/*
 * arm_jointio.c - TIM1, TIM2, ADC1 and the joint board behind them (see
 * arm_jointio.h). Register offsets and bits from RM0090 (written here, not
 * taken from the firmware's header: the model checks the drivers).
 *
 * Time is the MCU's cycle counter (168 MHz); the timers' clock is 168 MHz
 * (APB2 84 MHz and APB1 42 MHz, each x2: the board's prescalers), the ADC's
 * PCLK2 / ADCPRE. TIM1's counter is computed from the cycle it started;
 * its overflows and underflows are events of the MCU's scheduler, so WFI
 * still skips the time between them.
 */
#include "arm_jointio.h"

#include <math.h>
#include <string.h>

#include "arm_mcu.h"
#include "hal.h"
#include "joint_board_io.h"

/* blocks, offsets from 0x40000000 */
#define B_TIM2 0x00000u
#define B_TIM1 0x10000u
#define B_ADC1 0x12000u
#define B_ADC_COMMON 0x12300u
#define B_SIZE 0x400u
#define GPIO_PORT_C 2u

/* timer registers (word index) */
enum { T_CR1, T_CR2, T_SMCR, T_DIER, T_SR, T_EGR, T_CCMR1, T_CCMR2, T_CCER, T_CNT, T_PSC, T_ARR, T_RCR,
       T_CCR1, T_CCR2, T_CCR3, T_CCR4, T_BDTR, T_DCR, T_DMAR, T_OR };
#define CR1_CEN (1u << 0)
#define CR1_UDIS (1u << 1)
#define CR1_URS (1u << 2)
#define CR1_DIR (1u << 4)
#define CR1_CMS_SHIFT 5u
#define CR1_ARPE (1u << 7)
#define CR2_MMS(v) (((v) >> 4) & 7u)
#define MMS_UPDATE 2u
#define SMCR_SMS(v) ((v) & 7u)
#define SMS_ENCODER3 3u
#define DIER_UIE (1u << 0)
#define DIER_BIE (1u << 7)
#define SR_UIF (1u << 0)
#define SR_BIF (1u << 7)
#define EGR_UG (1u << 0)
#define EGR_BG (1u << 7)
#define CCMR_OCPE(ch) (1u << (3u + 8u * ((ch) & 1u)))
#define CCMR_OCM(v, ch) (((v) >> (4u + 8u * ((ch) & 1u))) & 7u)
#define OCM_PWM1 6u
#define OCM_PWM2 7u
#define CCER_PAIR(ch) (5u << (4u * (ch))) /* CCxE | CCxNE */
#define BDTR_BKE (1u << 12)
#define BDTR_BKP (1u << 13)
#define BDTR_MOE (1u << 15)
#define TIM_ARR_RESET 0xFFFFu
#define TIM2_ARR_RESET 0xFFFFFFFFu
#define IRQ_TIM1_BRK 24u
#define IRQ_TIM1_UP 25u
#define IRQ_TIM2 28u
#define IRQ_ADC 18u

/* ADC registers (word index) */
enum { A_SR, A_CR1, A_CR2, A_SMPR1, A_SMPR2, A_JOFR1, A_JOFR2, A_JOFR3, A_JOFR4, A_HTR, A_LTR, A_SQR1, A_SQR2,
       A_SQR3, A_JSQR, A_JDR1, A_JDR2, A_JDR3, A_JDR4, A_DR };
#define ADC_SR_JEOC (1u << 2)
#define ADC_SR_JSTRT (1u << 3)
#define ADC_CR1_JEOCIE (1u << 7)
#define ADC_CR1_RES(v) (((v) >> 24) & 3u)
#define ADC_CR2_ADON (1u << 0)
#define ADC_CR2_ALIGN (1u << 11)
#define ADC_CR2_JEXTSEL(v) (((v) >> 16) & 0xFu)
#define ADC_CR2_JEXTEN(v) (((v) >> 20) & 3u)
#define ADC_CR2_JSWSTART (1u << 22)
#define JEXTSEL_TIM1_TRGO 1u
#define ADC_CCR_ADCPRE(v) (((v) >> 16) & 3u)
#define ADC_CCR_TSVREFE (1u << 23)
#define ADC_HTR_RESET 0xFFFu
#define ADC_CH_TEMP 16u
#define ADC_CH_VREFINT 17u
#define VREFINT_MV 1210u /* DS8626 typical */
#define PCLK2_DIV 2u     /* HCLK / PCLK2 on the board */

static const uint32_t smp_cycles[8] = {3, 15, 28, 56, 84, 112, 144, 480};

/* ---- the motor model (the board behind the pins) --------------------------- */

static void drive_eval(aj_t *j);

/* The board's overcurrent comparator on TIM1_BKIN (active low; BKP = 0
 * expected, as wired): is the break input active now? */
static bool break_active(const aj_t *j)
{
    bool over = fabs(j->motor.i_A) * 1000.0 > (double)JBIO_OVERCURRENT_MA;
    return (j->t1[T_BDTR] & BDTR_BKE) && (over != ((j->t1[T_BDTR] & BDTR_BKP) != 0u));
}

/* A break: MOE cleared at once (AOE not modelled: it stays clear), BIF. */
static void break_check(aj_t *j)
{
    if (!(j->t1[T_BDTR] & BDTR_MOE) || !break_active(j)) return;
    j->t1[T_BDTR] &= ~BDTR_MOE;
    j->t1[T_SR] |= SR_BIF;
    j->breaks++;
    if (j->t1[T_DIER] & DIER_BIE) j->pend(j->pend_ctx, IRQ_TIM1_BRK);
    drive_eval(j);
}

/* Integrate the winding up to now with the drive of the last segment; the
 * comparator is looked at after each segment (at least once per PWM period). */
static void advance(aj_t *j, uint64_t now)
{
    if (!j->connected || now <= j->adv_at) {
        if (now > j->adv_at) j->adv_at = now;
        return;
    }
    double dt_s = (double)(now - j->adv_at) / (double)AM_SYSCLK_HZ;
    jbm_step(&j->motor, j->eff_num, (int32_t)j->eff_full, j->eff_en, dt_s);
    j->adv_at = now;
    break_check(j);
}

/* What the bridge applies to the winding: for the hall code at the pins the
 * commutation table's phase pair; each phase's duty from its active compare
 * value (PWM mode 1: high while CNT < CCR, a fraction CCR/ARR of the
 * center-aligned period; mode 2 the complement); both switches of both
 * phases must be switching and MOE set, else the bridge is off (the current
 * free-wheels through the diodes). */
static void drive_eval(aj_t *j)
{
    const int8_t *w = jbio_commutation[j->hall & JBIO_HALL_MASK];
    uint32_t full = j->t1_arr ? j->t1_arr : 1u;
    bool en = (j->t1[T_BDTR] & BDTR_MOE) != 0u && (w[0] | w[1] | w[2]) != 0;
    int32_t num = 0;
    for (uint32_t k = 0; k < 3u; k++) {
        if (w[k] == 0) continue;
        uint32_t ocm = CCMR_OCM(j->t1[k < 2u ? T_CCMR1 : T_CCMR2], k);
        bool pair = (j->t1[T_CCER] & CCER_PAIR(k)) == CCER_PAIR(k);
        if (!pair || (ocm != OCM_PWM1 && ocm != OCM_PWM2)) {
            en = false;
            continue;
        }
        uint32_t c = j->t1_ccr[k] > full ? full : j->t1_ccr[k];
        int32_t d = (int32_t)(ocm == OCM_PWM1 ? c : full - c);
        num += w[k] * d;
    }
    j->eff_num = en ? num : 0;
    j->eff_full = full;
    j->eff_en = en;
}

/* A register write that may change the drive: integrate the old drive up to
 * the write, then take the new one. */
static void drive_changed(aj_t *j, uint64_t now)
{
    advance(j, now);
    drive_eval(j);
}

static uint16_t clamp_counts(double c)
{
    double full = (double)(JBIO_ADC_FULL - 1u);
    return (uint16_t)(c < 0.0 ? 0.0 : (c > full ? full : floor(c + 0.5)));
}

static uint16_t mv_counts(double mv) { return clamp_counts(mv * (double)JBIO_ADC_FULL / (double)JBIO_VREF_MV); }

/* The analog value at a channel now (12-bit counts). */
static uint16_t channel_counts(const aj_t *j, uint32_t ch, uint32_t ccr)
{
    if (ch == JBIO_CH_CURRENT) {
        double mv = j->motor.i_A * (double)JBIO_ISENSE_MV_PER_A;
        return clamp_counts((double)JBIO_ISENSE_ZERO_COUNTS + mv * (double)JBIO_ADC_FULL / (double)JBIO_VREF_MV);
    }
    if (ch == JBIO_CH_SUPPLY) return mv_counts(j->motor.supply_V * 1000.0 / (double)JBIO_VBUS_DIVIDER);
    if (ch == ADC_CH_TEMP && (ccr & ADC_CCR_TSVREFE))
        return mv_counts((double)JBIO_TEMP_V25_MV + (j->temp_C - 25.0) * (double)JBIO_TEMP_UV_PER_C / 1000.0);
    if (ch == ADC_CH_VREFINT && (ccr & ADC_CCR_TSVREFE)) return mv_counts((double)VREFINT_MV);
    return 0u;
}

/* ---- ADC1 injected group ----------------------------------------------------- */

static uint32_t adc_smp(const aj_t *j, uint32_t ch)
{
    uint32_t reg = ch < 10u ? j->adc[A_SMPR2] : j->adc[A_SMPR1];
    return smp_cycles[(reg >> (3u * (ch % 10u))) & 7u];
}

static void adc_start(aj_t *j, uint64_t at)
{
    if (!(j->adc[A_CR2] & ADC_CR2_ADON) || j->adc_done != UINT64_MAX) return; /* off, or busy: trigger lost */
    uint32_t n = ((j->adc[A_JSQR] >> 20) & 3u) + 1u;
    uint32_t res_bits = 12u - 2u * ADC_CR1_RES(j->adc[A_CR1]);
    uint64_t adcclk = 2u * (ADC_CCR_ADCPRE(j->adc_ccr) + 1u) * PCLK2_DIV; /* CPU cycles per ADC clock */
    uint64_t t = 0;
    for (uint32_t r = 0; r < n; r++) {
        uint32_t ch = (j->adc[A_JSQR] >> (5u * (4u - n + r))) & 0x1Fu; /* JSQ(5-n).. JSQ4 */
        /* every rank sampled at the trigger: the analog values do not move in
         * the group's few microseconds (the motor model steps per period) */
        j->adc_raw[r] = (uint16_t)(channel_counts(j, ch, j->adc_ccr) >> (12u - res_bits));
        t += (adc_smp(j, ch) + res_bits) * adcclk;
    }
    j->adc[A_SR] |= ADC_SR_JSTRT;
    j->adc[A_CR2] &= ~ADC_CR2_JSWSTART;
    j->adc_done = at + t;
}

static void adc_finish(aj_t *j)
{
    uint32_t n = ((j->adc[A_JSQR] >> 20) & 3u) + 1u;
    for (uint32_t r = 0; r < n; r++) {
        int32_t v = (int32_t)j->adc_raw[r] - (int32_t)(j->adc[A_JOFR1 + r] & 0xFFFu);
        /* right aligned: sign-extended 16 bits; left aligned: shifted up */
        j->adc[A_JDR1 + r] = (j->adc[A_CR2] & ADC_CR2_ALIGN) ? (uint32_t)(uint16_t)(v * 16) : (uint32_t)(uint16_t)(int16_t)v;
    }
    j->adc_done = UINT64_MAX;
    j->adc[A_SR] |= ADC_SR_JEOC;
    j->conversions++;
    if (j->adc[A_CR1] & ADC_CR1_JEOCIE) j->pend(j->pend_ctx, IRQ_ADC);
}

/* ---- TIM1 -------------------------------------------------------------------- */

static bool t1_center(const aj_t *j) { return ((j->t1[T_CR1] >> CR1_CMS_SHIFT) & 3u) != 0u; }

static uint64_t t1_step(const aj_t *j)
{
    uint64_t n = t1_center(j) ? j->t1_arr : (uint64_t)j->t1_arr + 1u;
    return (n ? n : 1u) * ((uint64_t)j->t1_psc + 1u);
}

static void t1_update(aj_t *j, uint64_t at, bool by_ug)
{
    advance(j, at);
    j->t1_arr = j->t1[T_ARR];
    j->t1_psc = j->t1[T_PSC];
    j->t1_rep = j->t1[T_RCR] & 0xFFu;
    for (uint32_t k = 0; k < 4u; k++)
        if (j->t1[k < 2u ? T_CCMR1 : T_CCMR2] & CCMR_OCPE(k)) j->t1_ccr[k] = j->t1[T_CCR1 + k];
    j->hall = j->hall_plant; /* the hall edges land on the period boundary */
    drive_eval(j);
    j->updates++;
    if (!(by_ug && (j->t1[T_CR1] & CR1_URS))) {
        j->t1[T_SR] |= SR_UIF;
        if (j->t1[T_DIER] & DIER_UIE) j->pend(j->pend_ctx, IRQ_TIM1_UP);
    }
    if (CR2_MMS(j->t1[T_CR2]) == MMS_UPDATE && ADC_CR2_JEXTEN(j->adc[A_CR2]) != 0u &&
        ADC_CR2_JEXTSEL(j->adc[A_CR2]) == JEXTSEL_TIM1_TRGO)
        adc_start(j, at);
}

/* One overflow or underflow at t1_next. */
static void t1_event(aj_t *j)
{
    uint64_t at = j->t1_next;
    bool center = t1_center(j);
    bool over = j->t1_next_over;
    if (center) {
        j->t1_next_over = !over;
        if (!over) j->t1_start = at;
    } else {
        j->t1_start = at;
    }
    bool uev = j->t1_rep == 0u;
    if (!uev) j->t1_rep--;
    if (uev && !(j->t1[T_CR1] & CR1_UDIS)) t1_update(j, at, false);
    else if (uev) j->t1_rep = j->t1[T_RCR] & 0xFFu;
    j->t1_next = at + t1_step(j);
}

static uint32_t t1_cnt(const aj_t *j, uint64_t now)
{
    if (!j->t1_run) return j->t1[T_CNT];
    uint64_t ticks = (now - j->t1_start) / ((uint64_t)j->t1_psc + 1u);
    if (!t1_center(j)) return (uint32_t)ticks;
    return j->t1_next_over ? (uint32_t)ticks : j->t1_arr - (uint32_t)(ticks - j->t1_arr);
}

static void t1_cr1(aj_t *j, uint32_t v, uint64_t now)
{
    bool was = j->t1_run;
    if (was) j->t1[T_CNT] = t1_cnt(j, now);
    j->t1[T_CR1] = v & 0x3FFu;
    j->t1_run = (v & CR1_CEN) != 0u;
    if (j->t1_run && !was) {
        /* counting up from CNT */
        j->t1_start = now - (uint64_t)j->t1[T_CNT] * ((uint64_t)j->t1_psc + 1u);
        j->t1_next_over = true;
        j->t1_next = j->t1_start + t1_step(j);
        if (j->t1_next <= now) j->t1_next = now + 1u;
    }
    if (!j->t1_run) j->t1_next = UINT64_MAX;
}

static void t1_write(aj_t *j, uint32_t r, uint32_t v, uint64_t now)
{
    switch (r) {
    case T_CR1: t1_cr1(j, v, now); break;
    case T_SR: j->t1[T_SR] &= v; break; /* rc_w0 */
    case T_EGR:
        if (v & EGR_UG) {
            j->t1[T_CNT] = 0;
            if (j->t1_run) {
                j->t1_start = now;
                j->t1_next_over = true;
            }
            t1_update(j, now, true);
            if (j->t1_run) j->t1_next = now + t1_step(j);
        }
        if (v & EGR_BG) { /* software break: outputs off, BIF */
            j->t1[T_SR] |= SR_BIF;
            j->t1[T_BDTR] &= ~BDTR_MOE;
            drive_changed(j, now);
        }
        break;
    case T_CNT:
        j->t1[T_CNT] = v & 0xFFFFu;
        if (j->t1_run) {
            j->t1_start = now - (uint64_t)j->t1[T_CNT] * ((uint64_t)j->t1_psc + 1u);
            j->t1_next_over = true;
            j->t1_next = j->t1_start + t1_step(j);
        }
        break;
    case T_ARR:
        j->t1[T_ARR] = v & 0xFFFFu;
        if (!(j->t1[T_CR1] & CR1_ARPE)) j->t1_arr = j->t1[T_ARR];
        break;
    case T_CCR1: case T_CCR2: case T_CCR3: case T_CCR4: {
        uint32_t k = r - T_CCR1;
        j->t1[r] = v & 0xFFFFu;
        if (!(j->t1[k < 2u ? T_CCMR1 : T_CCMR2] & CCMR_OCPE(k))) {
            j->t1_ccr[k] = j->t1[r];
            drive_changed(j, now);
        }
        break;
    }
    case T_BDTR:
        advance(j, now);
        j->t1[r] = v & 0xFFFFu;
        if (break_active(j)) j->t1[r] &= ~BDTR_MOE; /* MOE cannot be set while the break is active */
        drive_eval(j);
        break;
    case T_CCER: case T_CCMR1: case T_CCMR2:
        j->t1[r] = v & (r == T_CCER ? 0x3FFFu : 0xFFFFu);
        drive_changed(j, now);
        break;
    default: j->t1[r] = v; break;
    }
}

/* ---- TIM2: encoder mode ------------------------------------------------------ */

static bool t2_counting(const aj_t *j)
{
    return (j->t2[T_CR1] & CR1_CEN) && SMCR_SMS(j->t2[T_SMCR]) == SMS_ENCODER3;
}

/* ---- the register bus -------------------------------------------------------- */

bool aj_owns(uint32_t off)
{
    return off < B_TIM2 + B_SIZE || /* TIM2 at the bus base */ (off >= B_TIM1 && off < B_TIM1 + B_SIZE) ||
           (off >= B_ADC1 && off < B_ADC1 + B_SIZE);
}

uint32_t aj_read(aj_t *j, uint32_t off, uint64_t now)
{
    if (off >= B_ADC_COMMON && off < B_ADC_COMMON + 0x10u) return off == B_ADC_COMMON + 4u ? j->adc_ccr : 0u;
    uint32_t r = (off & (B_SIZE - 1u)) / 4u;
    if (off >= B_ADC1 && off < B_ADC1 + B_SIZE) return r < AJ_ADC_REGS ? j->adc[r] : 0u;
    if (r >= AJ_TIM_REGS) return 0u;
    if (off >= B_TIM1 && off < B_TIM1 + B_SIZE) {
        if (r == T_CNT) return t1_cnt(j, now);
        if (r == T_CR1) return (j->t1[T_CR1] & ~CR1_DIR) | (j->t1_run && !j->t1_next_over ? CR1_DIR : 0u);
        if (r == T_EGR) return 0u;
        return j->t1[r];
    }
    return r == T_EGR ? 0u : j->t2[r];
}

void aj_write(aj_t *j, uint32_t off, uint32_t v, uint64_t now)
{
    if (off >= B_ADC_COMMON && off < B_ADC_COMMON + 0x10u) {
        if (off == B_ADC_COMMON + 4u) j->adc_ccr = v;
        return;
    }
    uint32_t r = (off & (B_SIZE - 1u)) / 4u;
    if (off >= B_ADC1 && off < B_ADC1 + B_SIZE) {
        if (r == A_SR) j->adc[A_SR] &= v; /* rc_w0 */
        else if (r >= A_JDR1 && r <= A_DR) return; /* read-only */
        else if (r < AJ_ADC_REGS) j->adc[r] = v;
        if (r == A_CR2 && (v & ADC_CR2_JSWSTART) && ADC_CR2_JEXTEN(v) == 0u) adc_start(j, now);
        return;
    }
    if (r >= AJ_TIM_REGS) return;
    if (off >= B_TIM1 && off < B_TIM1 + B_SIZE) {
        t1_write(j, r, v, now);
        return;
    }
    if (r == T_EGR) {
        if (v & EGR_UG) j->t2[T_CNT] = 0;
        return;
    }
    if (r == T_SR) j->t2[T_SR] &= v;
    else j->t2[r] = v;
}

uint64_t aj_next_event(const aj_t *j)
{
    uint64_t t = j->t1_run ? j->t1_next : UINT64_MAX;
    return j->adc_done < t ? j->adc_done : t;
}

void aj_do_events(aj_t *j, uint64_t now)
{
    for (;;) {
        uint64_t t1 = j->t1_run ? j->t1_next : UINT64_MAX;
        if (j->adc_done <= now && j->adc_done <= t1) adc_finish(j);
        else if (t1 <= now) t1_event(j);
        else break;
    }
}

uint32_t aj_gpio_idr(const aj_t *j, uint32_t port)
{
    return port == GPIO_PORT_C ? (uint32_t)(j->hall & JBIO_HALL_MASK) << JBIO_HALL_PORT_PIN0 : 0u;
}

void aj_init(aj_t *j, aj_pend_fn pend, void *ctx)
{
    memset(j, 0, sizeof *j);
    j->pend = pend;
    j->pend_ctx = ctx;
    j->temp_C = 25.0;
    aj_reset(j, 0);
}

void aj_reset(aj_t *j, uint64_t now)
{
    advance(j, now);
    memset(j->t1, 0, sizeof j->t1);
    memset(j->t2, 0, sizeof j->t2);
    memset(j->adc, 0, sizeof j->adc);
    j->t1[T_ARR] = TIM_ARR_RESET;
    j->t2[T_ARR] = TIM2_ARR_RESET;
    j->t2[T_CNT] = (uint32_t)j->enc_last; /* the plant's count (see aj_sense) */
    j->adc[A_HTR] = ADC_HTR_RESET;
    j->adc_ccr = 0;
    j->t1_arr = TIM_ARR_RESET;
    j->t1_psc = 0;
    memset(j->t1_ccr, 0, sizeof j->t1_ccr);
    j->t1_rep = 0;
    j->t1_run = false;
    j->t1_next = UINT64_MAX;
    j->adc_done = UINT64_MAX;
    drive_eval(j); /* MOE clear: the bridge off */
}

/* ---- plant side ------------------------------------------------------------------ */

void aj_connect(aj_t *j, const jbm_params_t *motor)
{
    jbm_init(&j->motor, motor);
    j->connected = true;
}

void aj_sense(aj_t *j, uint64_t now, int32_t pos_ticks, uint8_t hall, double speed_rpm)
{
    advance(j, now);
    j->motor.speed_rpm = speed_rpm;
    j->hall_plant = hall & JBIO_HALL_MASK;
    if (!j->t1_run) { /* no PWM periods: the pins follow at once */
        j->hall = j->hall_plant;
        drive_eval(j);
    }
    /* The counter's zero is the plant's (JOINT_SENSE's pos_ticks is what the
     * native node reads as its position): while the counter is off (and at
     * reset) it holds the plant's count; counting in encoder mode, it adds
     * the edges since the last sample, so a write to CNT offsets it. */
    uint32_t d = (uint32_t)pos_ticks - (uint32_t)j->enc_last;
    j->enc_last = pos_ticks;
    if (!t2_counting(j)) {
        if (!(j->t2[T_CR1] & CR1_CEN)) j->t2[T_CNT] = (uint32_t)pos_ticks;
        return;
    }
    if (d == 0u) return;
    uint32_t arr = j->t2[T_ARR];
    uint32_t cnt = j->t2[T_CNT];
    if (arr == 0xFFFFFFFFu) {
        cnt += d;
    } else {
        int64_t m = (int64_t)arr + 1, sd = (int32_t)d;
        cnt = (uint32_t)((((int64_t)cnt + sd) % m + m) % m);
    }
    j->t2[T_CNT] = cnt;
    j->t2[T_CR1] = ((int32_t)d < 0) ? (j->t2[T_CR1] | CR1_DIR) : (j->t2[T_CR1] & ~CR1_DIR);
}

void aj_supply(aj_t *j, uint64_t now, double supply_V, double temp_C)
{
    advance(j, now);
    j->motor.supply_V = supply_V;
    j->temp_C = temp_C;
}

aj_drive_t aj_drive(aj_t *j, uint64_t now)
{
    advance(j, now);
    double v = j->eff_en ? (double)j->eff_num / (double)j->eff_full : 0.0;
    return (aj_drive_t){.i_mA = jbm_current_mA(&j->motor),
                        .pwm = (int32_t)lround(v * HAL_JOINT_PWM_FULL),
                        .v_mV = (int32_t)lround(j->motor.v_phase_V * 1000.0),
                        .enable = j->eff_en};
}
