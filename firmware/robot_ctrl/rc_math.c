/* rc_math.c - float helpers without libm (see rc_math.h). */
#include "rc_math.h"

float rc_absf(float x) { return x < 0.0f ? -x : x; }

int rc_isfinitef(float x)
{
    /* NaN fails x == x; +-inf fails the bound */
    return x == x && x <= 3.4e38f && x >= -3.4e38f;
}

float rc_sqrtf(float x)
{
    if (!(x > 0.0f)) return 0.0f;
    return __builtin_sqrtf(x);
}

float rc_wrap_pif(float x)
{
    if (!rc_isfinitef(x)) return 0.0f;
    /* k = round(x / 2pi) in float: enough for |x| < 1e4 */
    float k = x * (1.0f / RC_TWO_PI_F);
    long n = (long)(k < 0.0f ? k - 0.5f : k + 0.5f);
    /* Cody-Waite: 2 pi = HI + LO with HI exact in few bits, so n * HI is exact */
    float r = (x - (float)n * 6.28125f) - (float)n * 1.93530717959e-3f;
    if (r >= RC_PI_F) r -= RC_TWO_PI_F;
    if (r < -RC_PI_F) r += RC_TWO_PI_F;
    return r;
}

/* sin on [-pi/2, pi/2]: Taylor to x^13 (truncation < 6e-9 at pi/2). */
static float sin_core(float x)
{
    float x2 = x * x;
    float p = 1.0f / 6227020800.0f;
    p = -1.0f / 39916800.0f + x2 * p;
    p = 1.0f / 362880.0f + x2 * p;
    p = -1.0f / 5040.0f + x2 * p;
    p = 1.0f / 120.0f + x2 * p;
    p = -1.0f / 6.0f + x2 * p;
    return x + x * x2 * p;
}

float rc_sinf(float x)
{
    float r = rc_wrap_pif(x);
    if (r > RC_HALF_PI_F) r = RC_PI_F - r;
    else if (r < -RC_HALF_PI_F) r = -RC_PI_F - r;
    return sin_core(r);
}

float rc_cosf(float x) { return rc_sinf(rc_wrap_pif(x) + RC_HALF_PI_F); }

/* atan on [-1, 1]: one half-angle step (|z| <= tan(pi/8)), then the series to z^17. */
static float atan_unit(float z)
{
    float h = z / (1.0f + rc_sqrtf(1.0f + z * z));
    float h2 = h * h;
    float p = 1.0f / 17.0f;
    p = -1.0f / 15.0f + h2 * p;
    p = 1.0f / 13.0f + h2 * p;
    p = -1.0f / 11.0f + h2 * p;
    p = 1.0f / 9.0f + h2 * p;
    p = -1.0f / 7.0f + h2 * p;
    p = 1.0f / 5.0f + h2 * p;
    p = -1.0f / 3.0f + h2 * p;
    return 2.0f * (h + h * h2 * p);
}

float rc_atan2f(float y, float x)
{
    float ax = rc_absf(x), ay = rc_absf(y);
    if (ax == 0.0f && ay == 0.0f) return 0.0f;
    float a = ay <= ax ? atan_unit(ay / ax) : RC_HALF_PI_F - atan_unit(ax / ay);
    if (x < 0.0f) a = RC_PI_F - a;
    return y < 0.0f ? -a : a;
}

float rc_asinf(float x)
{
    if (x > 1.0f) x = 1.0f;
    if (x < -1.0f) x = -1.0f;
    return rc_atan2f(x, rc_sqrtf(1.0f - x * x));
}

float rc_acosf(float x)
{
    if (x > 1.0f) x = 1.0f;
    if (x < -1.0f) x = -1.0f;
    return rc_atan2f(rc_sqrtf(1.0f - x * x), x);
}
