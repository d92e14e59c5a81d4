/*
 * m3.h - the small linear algebra the ODE models share: row-major 3x3
 * matrices and 3-vectors (double). Each result goes through a temporary, so
 * out may alias an input.
 */
#ifndef PM_M3_H
#define PM_M3_H

#include <string.h>

/** out = a * b (3x3). */
static inline void m3_mul(const double a[9], const double b[9], double out[9])
{
    double t[9];
    for (int i = 0; i < 3; i++)
        for (int k = 0; k < 3; k++)
            t[i * 3 + k] = a[i * 3] * b[k] + a[i * 3 + 1] * b[3 + k] + a[i * 3 + 2] * b[6 + k];
    memcpy(out, t, sizeof(t));
}

/** out = a * v. */
static inline void m3_mulv(const double a[9], const double v[3], double out[3])
{
    double t[3];
    for (int i = 0; i < 3; i++)
        t[i] = a[i * 3] * v[0] + a[i * 3 + 1] * v[1] + a[i * 3 + 2] * v[2];
    memcpy(out, t, sizeof(t));
}

/** out = a x b. */
static inline void m3_cross(const double a[3], const double b[3], double out[3])
{
    double t[3] = {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                   a[0] * b[1] - a[1] * b[0]};
    memcpy(out, t, sizeof(t));
}

#endif /* PM_M3_H */
