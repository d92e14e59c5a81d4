/*
 * test_fmt_general.c - fmt_general (plant/ode_models/fmt_fixed.h) gives the bytes
 * of snprintf("%.*g") for P 1..9: zeros, powers of ten and their neighbours (where
 * log10's guess of the exponent is off by one and where rounding carries into a new
 * digit), ties, the style switch at 1e-4 and 10^P, and seeded random values over 26
 * decades, both signs; it declines (-1) only NaN, inf, 0 < |v| < 1e-13 and values
 * that print in style e with a positive exponent. The fmt_row_* builders give
 * fprintf's row.
 */
#define _POSIX_C_SOURCE 200809L /* open_memstream */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmt_fixed.h"

static int fails;
static long declined, checks;

static void check(double v, int P)
{
    char want[64], got[64];
    snprintf(want, sizeof want, "%.*g", P, v);
    int n = fmt_general(got, v, P);
    checks++;
    if (n < 0) {
        declined++;
        int ok = !isfinite(v) || (v != 0 && fabs(v) < 1e-13) || strchr(want, '+') != NULL;
        if (!ok && fails++ < 20) printf("FAIL %.17g P %d: declined ('%s')\n", v, P, want);
        return;
    }
    got[n] = 0;
    if (strcmp(want, got) && fails++ < 20)
        printf("FAIL %.17g P %d: snprintf '%s', fmt_general '%s'\n", v, P, want, got);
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
    static const double edges[] = { 0.0, -0.0, 0.5, 1.5, 2.5, 0.125, 1e-4, 9.99995e-5, 1e-5, 1e-13, 1e-14,
                                    123456789.0, 999999999.0, 999999999.5, 1e9, 9.9999999996, 0.1, 0.3,
                                    1.0 / 3.0, 2.0 / 3.0, 3.14159265358979, -2.718281828459045, NAN,
                                    INFINITY, -INFINITY, 5e-324 };
    for (int P = 1; P <= FMT_FIXED_MAX_PREC; P++) {
        for (size_t i = 0; i < sizeof edges / sizeof edges[0]; i++) {
            check(edges[i], P);
            check(-edges[i], P);
        }
        /* powers of ten, their neighbours, and values just below a rounding carry */
        for (int e = -14; e <= 10; e++) {
            double t = pow(10.0, e);
            double near[] = { t, nextafter(t, 0), nextafter(t, INFINITY), t * (1 - 0.5 * pow(10.0, -P)),
                              nextafter(t * (1 - 0.5 * pow(10.0, -P)), 0),
                              nextafter(t * (1 - 0.5 * pow(10.0, -P)), INFINITY) };
            for (size_t k = 0; k < sizeof near / sizeof near[0]; k++) {
                check(near[k], P);
                check(-near[k], P);
            }
        }
    }
    /* binary ties k / 2^j and neighbours */
    for (int j = 0; j <= 12; j++)
        for (int k = -2048; k <= 2048; k++) {
            double v = ldexp((double)k, -j);
            for (int P = 1; P <= FMT_FIXED_MAX_PREC; P++) {
                check(v, P);
                check(nextafter(v, INFINITY), P);
                check(nextafter(v, -INFINITY), P);
            }
        }
    /* random values 1e-15 .. 1e11, random short decimals */
    for (long i = 0; i < 2000000; i++) {
        uint64_t r = next();
        double m = (double)(r >> 11) / 9007199254740992.0;
        double v = m * pow(10.0, (double)(int)(next() % 27) - 15.0);
        if (r & 1) v = -v;
        int P = 1 + (int)(next() % FMT_FIXED_MAX_PREC);
        check(v, P);
        check((double)(int64_t)(next() % 20000001u - 10000000) / 10000.0, P);
    }
    /* rows: the youBot arm's shape, fields past the fast paths included */
    for (int k = 0; k < 2000; k++) {
        char *a = NULL, *b = NULL;
        size_t la = 0, lb = 0;
        FILE *fa = open_memstream(&a, &la), *fb = open_memstream(&b, &lb);
        fmt_row_t row;
        fmt_row_begin(&row);
        for (int i = 0; i < 30; i++) {
            double v = ((double)(int64_t)(next() % 2000001u) - 1000000.0) * pow(10.0, (double)(int)(next() % 30) - 20.0);
            int kind = (int)(next() % 4), p = (int)(next() % 10);
            if (i) fputc(',', fa);
            if (kind == 0) { fprintf(fa, "%.*f", p, v); fmt_row_f(&row, fb, v, p); }
            else if (kind == 1) { fprintf(fa, "%.*g", p ? p : 1, v); fmt_row_g(&row, fb, v, p ? p : 1); }
            else if (kind == 2) { int iv = (int)(next() % 2001) - 1000; fprintf(fa, "%d", iv); fmt_row_d(&row, fb, iv); }
            else { fprintf(fa, "%.6f", 1e300); fmt_row_f(&row, fb, 1e300, 6); }
        }
        fputc('\n', fa);
        fmt_row_end(&row, fb);
        fclose(fa);
        fclose(fb);
        checks++;
        if ((la != lb || memcmp(a, b, la)) && fails++ < 20) printf("FAIL row: fprintf '%s', fmt_row '%s'\n", a, b);
        free(a);
        free(b);
    }
    printf("test_fmt_general: %ld checks, %d failures (%ld declined)\n", checks, fails, declined);
    return fails != 0;
}
