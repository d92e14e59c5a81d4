/* fc_fx.c - Q16.16 saturating arithmetic, square root, trigonometry. */
#include "fc_fx.h"

fc_q16_16_t fc_sat_q16_16(int64_t v)
{
    if (v > INT32_MAX) return INT32_MAX;
    if (v < INT32_MIN) return INT32_MIN;
    return (fc_q16_16_t)v;
}

fc_q16_16_t fc_add_sat_q16_16(fc_q16_16_t a, fc_q16_16_t b)
{
    return fc_sat_q16_16((int64_t)a + b);
}

fc_q16_16_t fc_sub_sat_q16_16(fc_q16_16_t a, fc_q16_16_t b)
{
    return fc_sat_q16_16((int64_t)a - b);
}

fc_q16_16_t fc_mul_sat_q16_16(fc_q16_16_t a, fc_q16_16_t b)
{
    int64_t p = (int64_t)a * b;
    /* Arithmetic shift of a negative value: well defined on every target
     * gcc supports; written as a division-free floor. */
    return fc_sat_q16_16((p + 0x8000) >> 16);
}

fc_q16_16_t fc_div_sat_q16_16(fc_q16_16_t a, fc_q16_16_t b)
{
    if (b == 0) return a > 0 ? INT32_MAX : (a < 0 ? INT32_MIN : 0);
    return fc_sat_q16_16(((int64_t)a * 65536) / b);
}

fc_q16_16_t fc_clamp_q16_16(fc_q16_16_t v, fc_q16_16_t lo, fc_q16_16_t hi)
{
    if (v < lo) return lo;
    if (v > hi) return hi;
    return v;
}

fc_q16_16_t fc_abs_sat_q16_16(fc_q16_16_t v)
{
    return v == INT32_MIN ? INT32_MAX : (v < 0 ? -v : v);
}

fc_q16_16_t fc_slew_q16_16(fc_q16_16_t cur, fc_q16_16_t target, fc_q16_16_t step)
{
    int64_t d = (int64_t)target - cur;
    if (d > step) return fc_sat_q16_16((int64_t)cur + step);
    if (d < -(int64_t)step) return fc_sat_q16_16((int64_t)cur - step);
    return target;
}

uint64_t fc_isqrt_u64(uint64_t v)
{
    uint64_t r = 0, bit = (uint64_t)1 << 62;
    while (bit > v) bit >>= 2;
    while (bit != 0) {
        if (v >= r + bit) {
            v -= r + bit;
            r = (r >> 1) + bit;
        } else {
            r >>= 1;
        }
        bit >>= 2;
    }
    return r;
}

fc_q16_16_t fc_sqrt_q16_16(fc_q16_16_t a)
{
    if (a <= 0) return 0;
    return (fc_q16_16_t)fc_isqrt_u64((uint64_t)a << 16);
}

fc_q16_16_t fc_norm3_q16_16(fc_q16_16_t x, fc_q16_16_t y, fc_q16_16_t z)
{
    /* Squares are Q32.32 and each < 2^62; halve them so three always fit. */
    uint64_t sx = (uint64_t)((int64_t)x * x) >> 2;
    uint64_t sy = (uint64_t)((int64_t)y * y) >> 2;
    uint64_t sz = (uint64_t)((int64_t)z * z) >> 2;
    uint64_t r = fc_isqrt_u64(sx + sy + sz) << 1; /* sqrt(s/4)*2 */
    return r > INT32_MAX ? INT32_MAX : (fc_q16_16_t)r;
}

fc_q16_16_t fc_wrap_pi_q16_16(fc_q16_16_t a)
{
    int64_t v = a;
    v %= FC_Q16_TWO_PI;
    if (v >= FC_Q16_PI) v -= FC_Q16_TWO_PI;
    if (v < -FC_Q16_PI) v += FC_Q16_TWO_PI;
    return (fc_q16_16_t)v;
}

/* Taylor series to x^9 on [-pi/2, pi/2] (error < 4e-6 there, below Q16.16
 * resolution plus rounding). */
static fc_q16_16_t sin_core(fc_q16_16_t x)
{
    fc_q16_16_t x2 = fc_mul_sat_q16_16(x, x);
    /* Horner: x*(1 - x2/6*(1 - x2/20*(1 - x2/42*(1 - x2/72)))) */
    fc_q16_16_t t = FC_Q16_ONE - x2 / 72;
    t = FC_Q16_ONE - fc_mul_sat_q16_16(x2 / 42, t);
    t = FC_Q16_ONE - fc_mul_sat_q16_16(x2 / 20, t);
    t = FC_Q16_ONE - fc_mul_sat_q16_16(x2 / 6, t);
    return fc_mul_sat_q16_16(x, t);
}

fc_q16_16_t fc_sin_q16_16(fc_q16_16_t a)
{
    fc_q16_16_t x = fc_wrap_pi_q16_16(a);
    if (x > FC_Q16_HALF_PI) x = FC_Q16_PI - x;
    else if (x < -FC_Q16_HALF_PI) x = -FC_Q16_PI - x;
    return sin_core(x);
}

fc_q16_16_t fc_cos_q16_16(fc_q16_16_t a)
{
    return fc_sin_q16_16(fc_add_sat_q16_16(fc_wrap_pi_q16_16(a), FC_Q16_HALF_PI));
}

/* atan(2^-i) in Q16.16 for the CORDIC rotations. */
static const int32_t k_atan_tab[17] = {
    51472, 30386, 16055, 8150, 4091, 2047, 1024, 512, 256, 128, 64, 32, 16, 8, 4, 2, 1,
};

fc_q16_16_t fc_atan2_q16_16(fc_q16_16_t y, fc_q16_16_t x)
{
    if (x == 0 && y == 0) return 0;
    int64_t xx = x, yy = y, z = 0;
    /* Rotate into the right half plane first. */
    if (xx < 0) {
        int64_t t = xx;
        if (yy >= 0) { xx = yy; yy = -t; z = FC_Q16_HALF_PI; }
        else { xx = -yy; yy = t; z = -FC_Q16_HALF_PI; }
    }
    /* Scale up small vectors for precision (values are at most 2^31). */
    while (xx < ((int64_t)1 << 40) && yy < ((int64_t)1 << 40) && yy > -((int64_t)1 << 40)) {
        xx *= 2; /* not <<: yy may be negative */
        yy *= 2;
    }
    for (int i = 0; i < 17; i++) {
        int64_t nx, ny;
        if (yy > 0) {
            nx = xx + (yy >> i); ny = yy - (xx >> i); z += k_atan_tab[i];
        } else {
            nx = xx - (yy >> i); ny = yy + (xx >> i); z -= k_atan_tab[i];
        }
        xx = nx; yy = ny;
    }
    return fc_wrap_pi_q16_16((fc_q16_16_t)z);
}
