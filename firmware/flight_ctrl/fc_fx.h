/*
 * fc_fx.h - fixed-point helpers of the flight controller.
 *
 * One format everywhere: fc_q16_16_t, a signed Q16.16 number of SI units
 * (m, m/s, m/s^2, rad, rad/s, N, N*m): range about +-32768, resolution
 * 1/65536. Every operation saturates to the int32 range instead of
 * wrapping; products round half up (add 0x8000 before the shift).
 * Freestanding: <stdint.h> <stdbool.h> only.
 */
#ifndef FC_FX_H
#define FC_FX_H

#include <stdbool.h>
#include <stdint.h>

typedef int32_t fc_q16_16_t;

#define FC_Q16_ONE ((fc_q16_16_t)65536)
#define FC_Q16_MAX ((fc_q16_16_t)INT32_MAX)
#define FC_Q16_MIN ((fc_q16_16_t)INT32_MIN)
/** Compile-time constant from a decimal literal (rounded to nearest). */
#define FC_Q16(x) ((fc_q16_16_t)((x) * 65536.0 + ((x) >= 0 ? 0.5 : -0.5)))
#define FC_Q16_PI ((fc_q16_16_t)205887)      /* pi * 65536 */
#define FC_Q16_HALF_PI ((fc_q16_16_t)102944)
#define FC_Q16_TWO_PI ((fc_q16_16_t)411775)

/** Saturate an int64 to Q16.16 (int32) range. */
fc_q16_16_t fc_sat_q16_16(int64_t v);
fc_q16_16_t fc_add_sat_q16_16(fc_q16_16_t a, fc_q16_16_t b);
fc_q16_16_t fc_sub_sat_q16_16(fc_q16_16_t a, fc_q16_16_t b);
/** a*b, rounded half up, saturated. */
fc_q16_16_t fc_mul_sat_q16_16(fc_q16_16_t a, fc_q16_16_t b);
/** a/b, truncated toward zero, saturated; b == 0 gives +-max (0/0 gives 0). */
fc_q16_16_t fc_div_sat_q16_16(fc_q16_16_t a, fc_q16_16_t b);
fc_q16_16_t fc_clamp_q16_16(fc_q16_16_t v, fc_q16_16_t lo, fc_q16_16_t hi);
fc_q16_16_t fc_abs_sat_q16_16(fc_q16_16_t v);
/** Move cur toward target by at most step (step >= 0): a slew limiter. */
fc_q16_16_t fc_slew_q16_16(fc_q16_16_t cur, fc_q16_16_t target, fc_q16_16_t step);
/** Floor of the square root of an unsigned 64-bit integer. */
uint64_t fc_isqrt_u64(uint64_t v);
/** sqrt(a) for a >= 0 (negative gives 0). */
fc_q16_16_t fc_sqrt_q16_16(fc_q16_16_t a);
/** Euclidean norm of up to 3 components (pass 0 for unused), saturated. */
fc_q16_16_t fc_norm3_q16_16(fc_q16_16_t x, fc_q16_16_t y, fc_q16_16_t z);
/** Wrap an angle (rad) into [-pi, pi). */
fc_q16_16_t fc_wrap_pi_q16_16(fc_q16_16_t a);
/** sin and cos of an angle in rad; max error about 2e-4. */
fc_q16_16_t fc_sin_q16_16(fc_q16_16_t a);
fc_q16_16_t fc_cos_q16_16(fc_q16_16_t a);
/** atan2(y, x) in rad, [-pi, pi]; CORDIC, error about 1e-4; (0,0) gives 0. */
fc_q16_16_t fc_atan2_q16_16(fc_q16_16_t y, fc_q16_16_t x);

#endif /* FC_FX_H */
