/*
 * fmt_fixed.h - printf("%.*f") for the trajectory log without printf: the same
 * bytes as glibc (the exact binary value rounded half to even, "-" on every
 * negative value and -0.0), at a fraction of its cost (__printf_fp works in
 * multi-precision). Values too large for the fast path (|v| 10^prec >= 2^52),
 * NaN and inf are left to the caller (fmt_fixed returns -1; fmt_fixed_row prints
 * them with fprintf).
 *
 * Why it is exact: p = v s rounded, e = fma(v, s, -p) its exact error, so v s =
 * p + e. r = nearbyint(p) (ties to even) and p - r is exact. With |p| < 2^52,
 * ulp(p) <= 0.5 and p - r is a multiple of it: |p - r| < 0.5 means |p - r| <=
 * 0.5 - ulp(p), and |e| <= ulp(p) / 2, so r is the rounding of v s; |p - r| = 0.5
 * is a decimal tie only when e = 0 (r is then the even neighbour), else the sign
 * of e says which side v s lies on. tests/unit/flight/test_fmt_fixed.c checks it
 * against snprintf.
 */
#ifndef PM_FMT_FIXED_H
#define PM_FMT_FIXED_H

#include <math.h>
#include <stdint.h>
#include <stdio.h>

#define FMT_FIXED_MAX_PREC 9

/** Writes v with prec (0..FMT_FIXED_MAX_PREC) decimals at out (room for 32 bytes,
 *  not terminated); returns the number of bytes written, or -1 (nothing written)
 *  for NaN, inf, |v| 10^prec >= 2^52 or a precision out of range. */
static inline int fmt_fixed(char *out, double v, int prec)
{
    static const double k_scale[FMT_FIXED_MAX_PREC + 1] = { 1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9 };
    static const uint64_t k_scale_u[FMT_FIXED_MAX_PREC + 1] = { 1u, 10u, 100u, 1000u, 10000u, 100000u,
                                                                1000000u, 10000000u, 100000000u, 1000000000u };
    if (prec < 0 || prec > FMT_FIXED_MAX_PREC) return -1;
    double s = k_scale[prec];
    double p = v * s;
    if (!isfinite(p) || fabs(p) >= 4503599627370496.0 /* 2^52 */) return -1;
    double e = fma(v, s, -p);
    double r = nearbyint(p);
    double d = p - r;
    if (d == 0.5 && e > 0) r += 1;
    else if (d == -0.5 && e < 0) r -= 1;
    uint64_t u = (uint64_t)fabs(r);
    uint64_t ip = u / k_scale_u[prec], fp = u % k_scale_u[prec];
    char tmp[32];
    int n = 0, k = 0;
    do { tmp[k++] = (char)('0' + ip % 10); ip /= 10; } while (ip);
    if (signbit(v)) out[n++] = '-';
    while (k) out[n++] = tmp[--k];
    if (prec) {
        out[n++] = '.';
        for (int i = prec - 1; i >= 0; i--) { out[n + i] = (char)('0' + fp % 10); fp /= 10; }
        n += prec;
    }
    return n;
}

/** Writes the int v at out (room for 12 bytes, not terminated); returns the length. */
static inline int fmt_int(char *out, int v)
{
    char tmp[12];
    int n = 0, k = 0;
    unsigned u = v < 0 ? 0u - (unsigned)v : (unsigned)v;
    do { tmp[k++] = (char)('0' + u % 10); u /= 10; } while (u);
    if (v < 0) out[n++] = '-';
    while (k) out[n++] = tmp[--k];
    return n;
}

/** One CSV row: v[i] with prec[i] decimals (prec -1: v[i] is an int, "%d"), comma
 *  separated, newline terminated; the same bytes as fprintf with "%.{prec}f" / "%d"
 *  per column, in one fwrite (fields the fast path leaves go through fprintf). */
static inline void fmt_fixed_row(FILE *f, const double *v, const signed char *prec, int n)
{
    char buf[1024];
    size_t at = 0;
    for (int i = 0; i < n; i++) {
        if (at > sizeof buf - 40) { fwrite(buf, 1, at, f); at = 0; }
        if (i) buf[at++] = ',';
        int k = prec[i] < 0 ? fmt_int(buf + at, (int)v[i]) : fmt_fixed(buf + at, v[i], prec[i]);
        if (k < 0) {
            fwrite(buf, 1, at, f);
            at = 0;
            fprintf(f, "%.*f", (int)prec[i], v[i]);
        } else {
            at += (size_t)k;
        }
    }
    buf[at++] = '\n';
    fwrite(buf, 1, at, f);
}

#endif /* PM_FMT_FIXED_H */
