/* adc_inj.c - timer-triggered injected conversions; see adc_inj.h. */
#include "adc_inj.h"

#include <errno.h>

#define ADC_CHANNELS 19u
#define ADC_SMP_BITS 3u
#define ADC_SMPR2_CHANNELS 10u /* 0..9 in SMPR2, 10..18 in SMPR1 */
#define ADC_JSQ_MASK 0x1Fu

int adc_inj_init(adc_inj_t *a, adc_regs_t *adc, adc_common_regs_t *common, const adc_inj_cfg_t *cfg)
{
    if (cfg->n < 1u || cfg->n > ADC_INJ_MAX || cfg->jextsel > 0xFu || cfg->sample_time > 7u) {
        return -EINVAL;
    }
    uint32_t jsqr = (cfg->n - 1u) << ADC_JSQR_JL_SHIFT;
    bool temp = false;
    for (uint32_t r = 0; r < cfg->n; r++) {
        uint32_t ch = cfg->channels[r];
        if (ch >= ADC_CHANNELS) {
            return -EINVAL;
        }
        temp = temp || ch == ADC_CH_TEMP;
        /* n conversions occupy JSQ(5-n)..JSQ4 (RM0090 13.13.12) */
        jsqr |= (ch & ADC_JSQ_MASK) << ADC_JSQR_JSQ_SHIFT(ADC_INJ_MAX - cfg->n + r);
        uint32_t shift = ADC_SMP_BITS * (ch % ADC_SMPR2_CHANNELS);
        if (ch < ADC_SMPR2_CHANNELS) {
            adc->SMPR2 = (adc->SMPR2 & ~(7u << shift)) | (cfg->sample_time << shift);
        } else {
            adc->SMPR1 = (adc->SMPR1 & ~(7u << shift)) | (cfg->sample_time << shift);
        }
        adc->JOFR[r] = cfg->offset[r];
    }
    a->adc = adc;
    a->n = cfg->n;
    common->CCR = ADC_CCR_ADCPRE_DIV4 | (temp ? ADC_CCR_TSVREFE : 0u);
    adc->CR2 = 0;
    adc->JSQR = jsqr;
    adc->CR1 = ADC_CR1_SCAN | (cfg->irq ? ADC_CR1_JEOCIE : 0u); /* 12-bit, right aligned */
    adc->SR = 0;
    adc->CR2 = ADC_CR2_ADON | (cfg->jextsel << ADC_CR2_JEXTSEL_SHIFT) | (ADC_JEXTEN_RISING << ADC_CR2_JEXTEN_SHIFT);
    return 0;
}

bool adc_inj_take(adc_inj_t *a)
{
    if ((a->adc->SR & ADC_SR_JEOC) == 0u) {
        return false;
    }
    a->adc->SR = ~(ADC_SR_JEOC | ADC_SR_JSTRT); /* rc_w0 */
    return true;
}

int32_t adc_inj_result(const adc_inj_t *a, uint32_t rank)
{
    return rank < a->n ? (int32_t)(int16_t)(uint16_t)a->adc->JDR[rank] : 0;
}
