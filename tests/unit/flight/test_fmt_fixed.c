/*
 * test_fmt_fixed.c - fmt_fixed (plant/ode_models/fmt_fixed.h) gives the bytes of
 * snprintf("%.*f") for every precision the trajectory log uses and more: edge
 * values (ties, zeros, -0.0, values that round to zero, the 2^52 limit), numbers
 * with few decimals (exact ties in binary: 0.125, 2.5) and seeded random values
 * over 24 decades, both signs; it declines (-1) only NaN, inf and values past
 * 2^52 / 10^prec. fmt_fixed_row gives fprintf's row, declined fields included.
 */
#define _POSIX_C_SOURCE 200809L /* open_memstream */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmt_fixed.h"

static int fails;
static long declined;

static void check(double v, int prec)
{
    char want[512], got[512];
    snprintf(want, sizeof want, "%.*f", prec, v);
    int n = fmt_fixed(got, v, prec);
    if (n < 0) {
        declined++;
        if (isfinite(v) && fabs(v) * pow(10.0, prec) < 4503599627370496.0 && fails++ < 20)
            printf("FAIL %.17g prec %d: declined\n", v, prec);
        return;
    }
    got[n] = 0;
    if (strcmp(want, got)) {
        if (fails++ < 20) printf("FAIL %.17g prec %d: snprintf '%s', fmt_fixed '%s'\n", v, prec, want, got);
    }
}

/* fmt_fixed_row against fprintf with the same formats */
static void check_row(const double *v, const signed char *prec, int n)
{
    char *a = NULL, *b = NULL;
    size_t la = 0, lb = 0;
    FILE *fa = open_memstream(&a, &la), *fb = open_memstream(&b, &lb);
    for (int i = 0; i < n; i++) {
        if (i) fputc(',', fa);
        if (prec[i] < 0) fprintf(fa, "%d", (int)v[i]);
        else fprintf(fa, "%.*f", (int)prec[i], v[i]);
    }
    fputc('\n', fa);
    fmt_fixed_row(fb, v, prec, n);
    fclose(fa);
    fclose(fb);
    if ((la != lb || memcmp(a, b, la)) && fails++ < 20) printf("FAIL row: fprintf '%s', fmt_fixed_row '%s'\n", a, b);
    free(a);
    free(b);
}

static uint64_t rng = 0x9E3779B97F4A7C15ull;

static uint64_t next(void)
{
    rng ^= rng >> 12;
    rng ^= rng << 25;
    rng ^= rng >> 27;
    return rng * 2685821657736338717ull;
}

int main(void)
{
    static const double edges[] = { 0.0, -0.0, 0.5, 1.5, 2.5, -2.5, 0.125, -0.125, 0.0625, 1e-300, -1e-300,
                                    5e-324, 0.00005, -0.00005, 0.000049999, 0.0004999999999, 1.0005, 2.675,
                                    4503599627370495.0, 4503599627370496.0, 9.9999999999e15, 1e300, -1e300,
                                    123456.5, 999.9995, -999.9995, 0.1, 0.2, 0.3 };
    long checks = 0;
    for (int prec = 0; prec <= FMT_FIXED_MAX_PREC; prec++) {
        for (size_t i = 0; i < sizeof edges / sizeof edges[0]; i++) { check(edges[i], prec); checks++; }
        check(NAN, prec);
        check(-NAN, prec);
        check(INFINITY, prec);
        check(-INFINITY, prec);
        checks += 4;
    }
    /* binary ties and their neighbours: k / 2^j for small k, j */
    for (int j = 0; j <= 12; j++)
        for (int k = -4096; k <= 4096; k++) {
            double v = ldexp((double)k, -j);
            for (int prec = 0; prec <= 6; prec++) {
                check(v, prec);
                check(nextafter(v, INFINITY), prec);
                check(nextafter(v, -INFINITY), prec);
                checks += 3;
            }
        }
    /* random values, 1e-12 .. 1e12, and random decimals with few digits */
    for (long i = 0; i < 2000000; i++) {
        uint64_t r = next();
        double m = (double)(r >> 11) / 9007199254740992.0;
        double v = m * pow(10.0, (double)(int)(next() % 25) - 12.0);
        if (r & 1) v = -v;
        int prec = (int)(next() % (FMT_FIXED_MAX_PREC + 1));
        check(v, prec);
        double dec = (double)(int64_t)(next() % 20000001u - 10000000) / 10000.0;
        check(dec, (int)(next() % 7));
        checks += 2;
    }
    char b[16];
    static const int ints[] = { 0, 1, -1, 9, 10, -10, 2147483647, -2147483647 - 1 };
    for (size_t i = 0; i < sizeof ints / sizeof ints[0]; i++) {
        char want[16];
        snprintf(want, sizeof want, "%d", ints[i]);
        b[fmt_int(b, ints[i])] = 0;
        if (strcmp(want, b) && fails++ < 20) printf("FAIL int %d: '%s' '%s'\n", ints[i], want, b);
        checks++;
    }
    /* rows: the trajectory log's shape, one with fields past the fast path */
    static const signed char prec[] = { 3, 4, 4, 4, 5, 5, 5, -1, -1, 2, 4 };
    double row[] = { 12.345, -0.00004, 1e300, 7.25, NAN, -INFINITY, 0.123455, 4, -2, 1e15, 0.5 };
    check_row(row, prec, 11);
    for (int k = 0; k < 1000; k++) {
        double wide[40];
        signed char wp[40];
        for (int i = 0; i < 40; i++) {
            wide[i] = ((double)(int64_t)(next() % 2000001u) - 1000000.0) / 7.0;
            wp[i] = (signed char)(next() % 7);
        }
        check_row(wide, wp, 40);
        checks++;
    }
    printf("test_fmt_fixed: %ld checks, %d failures (%ld declined: NaN, inf, past 2^52)\n", checks, fails,
           declined);
    return fails != 0;
}
