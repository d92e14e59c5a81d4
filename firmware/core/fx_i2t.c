/* fx_i2t.c - I2t thermal monitor; see fx_i2t.h. */
#include "fx_i2t.h"

#include "fx.h"

void fx_i2t_reset(fx_i2t_t *s)
{
    s->sum_mA2ms = 0;
    s->over_us = 0;
    s->exceed_count = 0;
    s->flag = false;
}

void fx_i2t_step(fx_i2t_t *s, int32_t i_mA, int32_t dt_us, int32_t tau_ms,
                 int32_t limit_A2ms)
{
    /* Bounds keep every product inside 64 bit: |I| <= 1000 A, dt <= 1 s,
     * sum <= 2^62 (saturates: far beyond any limit AP 26 can express). */
    uint64_t dt = (uint64_t)(dt_us < 0 ? 0 : (dt_us > 1000000 ? 1000000 : dt_us));
    uint64_t tau_us = (uint64_t)(tau_ms < 1 ? 1 : tau_ms) * 1000u;
    uint64_t ia = (uint64_t)fx_abs_sat_i32(i_mA);
    if (ia > 1000000u) ia = 1000000u;
    uint64_t sum = s->sum_mA2ms;
    uint64_t leak;
    if (dt == 0) {
        leak = 0;
    } else if (sum <= UINT64_MAX / dt) {
        leak = sum * dt / tau_us; /* the normal case: exact, truncated */
    } else {
        uint64_t q = sum / tau_us;
        leak = q > sum / dt ? sum : q * dt;
    }
    uint64_t add = ia * ia * dt / 1000u; /* <= 1e12 * 1e6: fits */
    sum -= leak < sum ? leak : sum;
    const uint64_t cap = (uint64_t)1 << 62;
    s->sum_mA2ms = add > cap - (sum < cap ? sum : cap) ? cap : sum + add;
    uint64_t lim = (uint64_t)(limit_A2ms < 0 ? 0 : limit_A2ms) * 1000000u;
    if (s->sum_mA2ms > lim) {
        s->flag = true;
        s->over_us += (uint32_t)dt;
        while (s->over_us >= 1000000u) {
            s->over_us -= 1000000u;
            if (s->exceed_count < UINT32_MAX) s->exceed_count++;
        }
    }
}

int32_t fx_i2t_sum_A2ms(const fx_i2t_t *s)
{
    uint64_t v = s->sum_mA2ms / 1000000u;
    return v > (uint64_t)INT32_MAX ? INT32_MAX : (int32_t)v;
}

bool fx_i2t_clear(fx_i2t_t *s, int32_t limit_A2ms)
{
    uint64_t lim = (uint64_t)(limit_A2ms < 0 ? 0 : limit_A2ms) * 1000000u;
    if (s->sum_mA2ms > lim) return false;
    s->flag = false;
    s->over_us = 0;
    return true;
}
