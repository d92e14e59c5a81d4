/* tim_pwm3.c - three-phase center-aligned PWM on TIM1; see tim_pwm3.h. */
#include "tim_pwm3.h"

#include <errno.h>

#define DTG_LINEAR_MAX 127u /* DTG[7] = 0: dead time = DTG x tDTS */

static uint32_t ccer_for(uint32_t driven)
{
    uint32_t ccer = 0;
    for (uint32_t k = 0; k < PWM3_PHASES; k++) {
        if (driven & (1u << k)) {
            ccer |= TIM_CCER_CCE(k) | TIM_CCER_CCNE(k);
        }
    }
    return ccer;
}

int pwm3_init(pwm3_t *p, tim_regs_t *tim, uint32_t arr, uint32_t dead_ticks)
{
    if (arr < 2u || arr > 0xFFFFu || dead_ticks > DTG_LINEAR_MAX) {
        return -EINVAL;
    }
    p->tim = tim;
    p->arr = arr;
    p->driven = 0;
    p->on = false;
    p->breaks = 0;
    tim->CR1 = 0;
    /* MOE clear; OSSR/OSSI 0: off outputs are not driven; BKIN active low */
    tim->BDTR = dead_ticks | TIM_BDTR_BKE;
    tim->CCER = 0;
    tim->PSC = 0;
    tim->ARR = arr;
    tim->RCR = 1u; /* one update per period (center-aligned: 2 under/overflows) */
    const uint32_t pwm1 = TIM_CCMR_OCM_PWM1 << TIM_CCMR_OC1M_SHIFT;
    tim->CCMR1 = pwm1 | (pwm1 << TIM_CCMR_CH2_SHIFT);
    tim->CCMR2 = pwm1;
    for (uint32_t k = 0; k < PWM3_PHASES; k++) {
        tim->CCR[k] = arr / 2u;
    }
    tim->CR2 = TIM_CR2_MMS_UPDATE;
    tim->EGR = TIM_EGR_UG; /* load PSC/ARR/RCR, counter to 0 */
    tim->SR = 0;
    tim->DIER = TIM_DIER_BIE;
    tim->CR1 = TIM_CR1_CMS_CENTER1 | TIM_CR1_ARPE | TIM_CR1_URS | TIM_CR1_CEN;
    return 0;
}

void pwm3_set(pwm3_t *p, const uint32_t ccr[PWM3_PHASES], uint32_t driven_mask)
{
    for (uint32_t k = 0; k < PWM3_PHASES; k++) {
        p->tim->CCR[k] = ccr[k] > p->arr ? p->arr : ccr[k];
    }
    if (driven_mask != p->driven) {
        p->tim->CCER = ccer_for(driven_mask);
        p->driven = driven_mask;
    }
}

void pwm3_enable(pwm3_t *p, bool on)
{
    if (on == p->on) {
        return;
    }
    if (on) {
        p->tim->BDTR |= TIM_BDTR_MOE;
    } else {
        p->tim->BDTR &= ~TIM_BDTR_MOE;
    }
    p->on = on;
}

bool pwm3_take_break(pwm3_t *p)
{
    if ((p->tim->SR & TIM_SR_BIF) == 0u) {
        return false;
    }
    p->tim->SR = ~TIM_SR_BIF; /* rc_w0 */
    p->on = false;
    p->breaks++;
    return true;
}
