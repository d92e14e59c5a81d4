/* fx_filt.c - DisDer and P2V. */
#include "fx_filt.h"

#include "fx.h"

void fx_disder_init(fx_disder_t *d, int n)
{
    d->n = (uint8_t)(n < 1 ? 1 : (n > FX_DISDER_MAX ? FX_DISDER_MAX : n));
    fx_disder_reset(d);
}

void fx_disder_reset(fx_disder_t *d)
{
    d->idx = 0;
    d->count = 0;
    for (int k = 0; k < FX_DISDER_MAX; k++) d->buf[k] = 0;
}

int32_t fx_disder_step(fx_disder_t *d, int32_t x, int32_t num, int32_t den)
{
    /* Ring of the last n samples; buf[idx] is the oldest once full. */
    int32_t out = 0;
    if (d->count > 0) {
        uint8_t m = d->count;
        uint8_t old = (uint8_t)((d->idx + d->n - m) % d->n);
        int64_t dx = (int64_t)x - d->buf[old];
        out = fx_sat_i32(fx_div_round_i64(dx * num, (int64_t)m * (den > 0 ? den : 1)));
    }
    d->buf[d->idx] = x;
    d->idx = (uint8_t)((d->idx + 1) % d->n);
    if (d->count < d->n) d->count++;
    return out;
}

int32_t fx_p2v_mV(int32_t pwm, int32_t pwm_full, int32_t supply_mV)
{
    if (pwm_full <= 0) return 0;
    return fx_muldiv_round_i32(pwm, supply_mV, pwm_full);
}
