/*
 * adc_inj.h - the ADC's injected group started by a timer's trigger
 * (RM0090 13.3.8, 13.6): up to four channels converted in scan order on each
 * trigger edge (here TIM1's TRGO = the PWM update, so the phase current is
 * sampled at the same point of every period), each result in its JDRx minus
 * its JOFRx offset (signed, sign-extended), the end of the group (JEOC)
 * raising the ADC interrupt. The driver takes the register blocks by
 * pointer.
 */
#ifndef ADC_INJ_H
#define ADC_INJ_H

#include <stdbool.h>
#include <stdint.h>

#include "stm32f4_regs.h"

#define ADC_INJ_MAX 4u

typedef struct adc_inj_cfg {
    uint8_t channels[ADC_INJ_MAX]; /* rank 1..n: channel 0..18 */
    uint16_t offset[ADC_INJ_MAX];  /* JOFRx: subtracted from the result */
    uint32_t n;                    /* 1..4 */
    uint32_t jextsel;              /* trigger (ADC_JEXTSEL_*) */
    uint32_t sample_time;          /* SMPx code (ADC_SMP_*) for every channel */
    bool irq;                      /* JEOCIE */
} adc_inj_cfg_t;

typedef struct adc_inj {
    adc_regs_t *adc;
    uint32_t n;
} adc_inj_t;

/** ADC on (clock PCLK2/4 = 21 MHz), the injected group armed on the
 *  trigger's rising edge. 0 or -EINVAL. */
int adc_inj_init(adc_inj_t *a, adc_regs_t *adc, adc_common_regs_t *common, const adc_inj_cfg_t *cfg);
/** End of group seen (JEOC): clear it and return true. */
bool adc_inj_take(adc_inj_t *a);
/** Result of rank 0..n-1 (raw minus offset). */
int32_t adc_inj_result(const adc_inj_t *a, uint32_t rank);

#endif /* ADC_INJ_H */
