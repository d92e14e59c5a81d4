/* fx.c - integer square root and the Eq. 2 gain blend. */
#include "fx.h"

uint32_t fx_isqrt_u64(uint64_t x)
{
    /* Bitwise method: exact floor, no division (cheap on Cortex-M4). */
    uint64_t rem = x, root = 0, bit = (uint64_t)1 << 62;
    while (bit > rem) bit >>= 2;
    while (bit != 0) {
        if (rem >= root + bit) {
            rem -= root + bit;
            root = (root >> 1) + bit;
        } else {
            root >>= 1;
        }
        bit >>= 2;
    }
    return (uint32_t)root;
}

int32_t fx_blend_i32(int32_t k1, int32_t k2, int32_t v, int32_t thr)
{
    int32_t av = fx_abs_sat_i32(v);
    if (thr <= 0 || av >= thr) return k2;
    /* k1 + |v|/a * (k2 - k1): |v| < a so the result lies between k1 and k2. */
    int64_t d = ((int64_t)k2 - (int64_t)k1) * (int64_t)av / (int64_t)thr;
    return fx_sat_i32((int64_t)k1 + d);
}
