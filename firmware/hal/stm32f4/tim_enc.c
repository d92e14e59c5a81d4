/* tim_enc.c - quadrature encoder in timer encoder mode; see tim_enc.h. */
#include "tim_enc.h"

#include <errno.h>

int tim_enc_init(tim_enc_t *e, tim_regs_t *tim, uint32_t ic_filter)
{
    if (ic_filter > TIM_ENC_FILTER_MAX) {
        return -EINVAL;
    }
    e->tim = tim;
    tim->CR1 = 0;
    tim->SMCR = 0;
    /* CC1 = TI1, CC2 = TI2, both filtered, not inverted (CCxP = 0) */
    tim->CCMR1 = TIM_CCMR_CC1S_TI1 | (TIM_CCMR_CC1S_TI1 << TIM_CCMR_CH2_SHIFT) |
                 (ic_filter << TIM_CCMR_IC1F_SHIFT) | (ic_filter << TIM_CCMR_IC2F_SHIFT);
    tim->CCER = 0;
    tim->ARR = 0xFFFFFFFFu;
    tim->SMCR = TIM_SMCR_SMS_ENCODER3;
    tim->CR1 = TIM_CR1_CEN; /* CNT as it is: 0 after reset, or a preset position */
    return 0;
}

int32_t tim_enc_pos_ticks(const tim_enc_t *e)
{
    return (int32_t)e->tim->CNT;
}
