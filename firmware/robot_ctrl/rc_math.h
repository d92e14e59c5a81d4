/*
 * rc_math.h - the few single-precision functions robot_ctrl needs, written
 * here so the app stays freestanding (no libm): sqrt (the FPU's vsqrt.f32
 * through __builtin_sqrtf, built with -fno-math-errno), sin, cos, atan2,
 * asin, acos. Accuracy about 1e-7 rad (a few float ulps) over the angles the
 * kinematics uses (|x| < 1e4 rad for sin/cos).
 */
#ifndef RC_MATH_H
#define RC_MATH_H

#define RC_PI_F 3.14159265358979f
#define RC_TWO_PI_F 6.28318530717959f
#define RC_HALF_PI_F 1.57079632679490f
#define RC_DEG_PER_RAD_F 57.2957795130823f

float rc_sqrtf(float x);       /* 0 for x <= 0 (and NaN) */
float rc_sinf(float x);
float rc_cosf(float x);
float rc_atan2f(float y, float x); /* (-pi, pi]; 0 for (0, 0) */
float rc_asinf(float x);       /* x clamped to [-1, 1] */
float rc_acosf(float x);       /* x clamped to [-1, 1] */
float rc_absf(float x);
float rc_wrap_pif(float x);    /* to [-pi, pi) */
int rc_isfinitef(float x);

#endif /* RC_MATH_H */
