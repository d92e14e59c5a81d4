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

/** v 10^k rounded half to even, exactly (the fma remainder, as fmt_fixed): its
 *  magnitude in *u; -1 when |v 10^k| >= 2^52 or not finite. 10^k is exact for k <= 22. */
static inline int fmt_round_scaled(double v, int k, uint64_t *u)
{
    static const double k_pow[23] = { 1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11,
                                      1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22 };
    if (k < 0 || k > 22) return -1;
    double s = k_pow[k];
    double p = v * s;
    if (!isfinite(p) || fabs(p) >= 4503599627370496.0 /* 2^52 */) return -1;
    double e = fma(v, s, -p);
    double r = nearbyint(p);
    double d = p - r;
    if (d == 0.5 && e > 0) r += 1;
    else if (d == -0.5 && e < 0) r -= 1;
    *u = (uint64_t)fabs(r);
    return 0;
}

/** printf("%.{P}g", v) for P 1..FMT_FIXED_MAX_PREC: the same bytes (P significant
 *  digits, style e when the exponent X of the rounded value is < -4 or >= P,
 *  trailing zeros and a bare point removed) at out (room for 32 bytes, not
 *  terminated); returns the length, or -1 (nothing written) for NaN, inf,
 *  |v| < 1e-13 but not 0, and X >= P (the caller prints those with snprintf). */
static inline int fmt_general(char *out, double v, int P)
{
    static const uint64_t k_pow_u[FMT_FIXED_MAX_PREC + 1] = { 1u, 10u, 100u, 1000u, 10000u, 100000u,
                                                              1000000u, 10000000u, 100000000u,
                                                              1000000000u };
    if (P < 1 || P > FMT_FIXED_MAX_PREC || !isfinite(v)) return -1;
    double a = fabs(v);
    int n = 0;
    if (a == 0) {
        if (signbit(v)) out[n++] = '-';
        out[n++] = '0';
        return n;
    }
    if (a < 1e-13) return -1;
    /* X from log10, corrected by the rounded digits: P of them, no more, no fewer */
    int x = (int)floor(log10(a));
    uint64_t u = 0;
    for (int t = 0;; t++) {
        if (t == 3 || x >= P || fmt_round_scaled(v, P - 1 - x, &u) < 0) return -1;
        if (u >= k_pow_u[P]) x++;
        else if (u < k_pow_u[P - 1]) x--;
        else break;
    }
    char d[FMT_FIXED_MAX_PREC];
    for (int i = P - 1; i >= 0; i--) { d[i] = (char)('0' + u % 10); u /= 10; }
    int last = P - 1; /* the last digit kept: trailing zeros go */
    if (signbit(v)) out[n++] = '-';
    if (x < -4) {
        while (last > 0 && d[last] == '0') last--;
        out[n++] = d[0];
        if (last > 0) {
            out[n++] = '.';
            for (int i = 1; i <= last; i++) out[n++] = d[i];
        }
        out[n++] = 'e';
        out[n++] = '-';
        out[n++] = (char)('0' + (-x) / 10);
        out[n++] = (char)('0' + (-x) % 10);
        return n;
    }
    if (x >= 0) {
        while (last > x && d[last] == '0') last--;
        for (int i = 0; i <= x; i++) out[n++] = d[i];
        if (last > x) {
            out[n++] = '.';
            for (int i = x + 1; i <= last; i++) out[n++] = d[i];
        }
        return n;
    }
    while (last > 0 && d[last] == '0') last--;
    out[n++] = '0';
    out[n++] = '.';
    for (int i = 0; i < -x - 1; i++) out[n++] = '0';
    for (int i = 0; i <= last; i++) out[n++] = d[i];
    return n;
}

/** A CSV row built field by field (comma separated) and written in one fwrite:
 *  the same bytes as fprintf with each field's format. */
typedef struct fmt_row {
    char buf[2048];
    size_t at;
    int fields;
} fmt_row_t;

/** an empty row (the buffer is not cleared: a row costs what it writes) */
static inline void fmt_row_begin(fmt_row_t *r)
{
    r->at = 0;
    r->fields = 0;
}

static inline void fmt_row_sep(fmt_row_t *r, FILE *f)
{
    if (r->at > sizeof r->buf - 400) { fwrite(r->buf, 1, r->at, f); r->at = 0; }
    if (r->fields++) r->buf[r->at++] = ',';
}

/** ",%.{prec}f" (no comma on the first field) */
static inline void fmt_row_f(fmt_row_t *r, FILE *f, double v, int prec)
{
    fmt_row_sep(r, f);
    int k = fmt_fixed(r->buf + r->at, v, prec);
    if (k < 0) {
        fwrite(r->buf, 1, r->at, f);
        r->at = 0;
        fprintf(f, "%.*f", prec, v);
    } else {
        r->at += (size_t)k;
    }
}

/** ",%.{P}g" */
static inline void fmt_row_g(fmt_row_t *r, FILE *f, double v, int P)
{
    fmt_row_sep(r, f);
    int k = fmt_general(r->buf + r->at, v, P);
    if (k < 0) k = snprintf(r->buf + r->at, sizeof r->buf - r->at, "%.*g", P, v);
    r->at += (size_t)k;
}

/** ",%d" */
static inline void fmt_row_d(fmt_row_t *r, FILE *f, int v)
{
    fmt_row_sep(r, f);
    r->at += (size_t)fmt_int(r->buf + r->at, v);
}

/** the newline, and the row out */
static inline void fmt_row_end(fmt_row_t *r, FILE *f)
{
    r->buf[r->at++] = '\n';
    fwrite(r->buf, 1, r->at, f);
    r->at = 0;
    r->fields = 0;
}

#endif /* PM_FMT_FIXED_H */
