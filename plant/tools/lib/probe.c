/* probe.c - the validation probes' shared part (see probe.h). */
#include "probe.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hil_cli.h"

void probe_parse_args(int argc, char **argv, const char *usage, const char *no_cmd,
                      probe_args_t *pa, const probe_opt_t *own, int n_own)
{
    for (int k = 1; k < argc; k++) {
        const char *a = argv[k];
        const char *v = k + 1 < argc ? argv[k + 1] : NULL;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            puts(usage);
            exit(0);
        }
        if (a[0] == '-' && a[1] == '-') {
            if (!v)
                cli_die("%s needs a value", a);
            k++;
            if (!strcmp(a, "--params")) {
                pa->params = v;
                continue;
            }
            if (!strcmp(a, "--opt")) {
                if (pa->n_opts >= PROBE_MAX_OPTS)
                    cli_die("too many --opt");
                pa->opts[pa->n_opts++] = v;
                continue;
            }
            const probe_opt_t *o = NULL;
            for (int i = 0; i < n_own && !o; i++)
                if (!strcmp(a, own[i].name))
                    o = &own[i];
            if (!o)
                cli_die("unknown option %s", a);
            if (o->n > 0)
                probe_vec(a, v, o->val, o->n);
            else
                *o->val = probe_num(a, v, o->lo);
            if (o->given)
                *o->given = 1;
        } else if (!pa->cmd) {
            pa->cmd = a;
        } else {
            cli_die("unexpected argument %s", a);
        }
    }
    if (!pa->cmd)
        cli_die("no command (%s)", no_cmd);
}

void probe_load(const char *path, pp_file_t *pf)
{
    char err[512];
    if (pp_load(pf, path, err, sizeof(err)) != 0)
        cli_die("%s", err);
}

void probe_vec(const char *name, const char *s, double *v, int n)
{
    const char *p = s;
    char *end;
    for (int i = 0; i < n; i++) {
        v[i] = strtod(p, &end);
        if (end == p || !isfinite(v[i]) || (i < n - 1 && *end != ',') || (i == n - 1 && *end))
            cli_die("%s %s: expected %d comma-separated numbers", name, s, n);
        p = end + 1;
    }
}

double probe_num(const char *name, const char *s, double lo)
{
    double v = 0;
    if (cli_parse_double(s, nextafter(lo, HUGE_VAL), DBL_MAX, &v) != 0)
        cli_die("%s %s: expected a number > %g", name, s, lo);
    return v;
}

void probe_print(const char *key, const double *v, int n, const char *sep)
{
    printf("\"%s\": [", key);
    for (int i = 0; i < n; i++)
        printf("%s%.17g", i ? ", " : "", v[i]);
    printf("]%s", sep);
}

/* One dWorldStep from a kinematically consistent state gives
 * (v' - v) / h = M^-1 (f - C) EXCEPT for the velocity-product terms that act
 * through the joint constraints: ODE constrains velocities (J v' = 0), so the
 * first step lacks the J'v (centripetal) part of the constraint forces, which
 * its ERP drift correction only supplies from the next steps on. So instead
 * we step K = 400 steps of h (default 5 us) and fit v(t) = c0 + a t + b t^2 +
 * c t^3 by least squares over steps 100..K (after the ERP transient, which
 * only shifts c0): a is the acceleration at t = 0, with O(h) integration
 * error that a Richardson combination 2 a(h/2) - a(h) removes to O(h^2). */
static void probe_fit(const probe_model_t *m, const double *x, const double *v, const double *f,
                      double h, double *a_out)
{
    enum { K = 400, K0 = 100, P = 4 };
    static double vs[K + 1][PROBE_MAX_N];
    m->set_state(m->self, x, v);
    m->set_extra(m->self, f);
    for (int k = 1; k <= K; k++) {
        double xx[PROBE_MAX_N];
        m->step(m->self, h);
        m->get_state(m->self, xx, vs[k]);
    }
    for (int i = 0; i < m->n; i++) {
        /* normal equations in scaled time s = t / (K h) */
        double N[P][P] = {{0}}, r[P] = {0};
        for (int k = K0; k <= K; k++) {
            double s = (double)k / K, pw[P] = {1, s, s * s, s * s * s};
            for (int u = 0; u < P; u++) {
                r[u] += pw[u] * vs[k][i];
                for (int w = 0; w < P; w++)
                    N[u][w] += pw[u] * pw[w];
            }
        }
        for (int c = 0; c < P; c++) { /* Gaussian elimination, SPD: no pivoting */
            for (int rr = c + 1; rr < P; rr++) {
                double g = N[rr][c] / N[c][c];
                for (int w = c; w < P; w++)
                    N[rr][w] -= g * N[c][w];
                r[rr] -= g * r[c];
            }
        }
        double sol[P];
        for (int c = P - 1; c >= 0; c--) {
            double s = r[c];
            for (int w = c + 1; w < P; w++)
                s -= N[c][w] * sol[w];
            sol[c] = s / N[c][c];
        }
        a_out[i] = sol[1] / (K * h);
    }
}

void probe_accel(const probe_model_t *m, const double *x, const double *v, const double *f,
                 double h, double *a)
{
    double a1[PROBE_MAX_N], a2[PROBE_MAX_N];
    probe_fit(m, x, v, f, h, a1);
    probe_fit(m, x, v, f, h / 2, a2);
    for (int i = 0; i < m->n; i++)
        a[i] = 2 * a2[i] - a1[i];
}

/* At rest the single step is exact (no velocity products) except for the
 * joints' constraint compliance, which costs a relative error of about
 * CFM / h (the step solves (J M^-1 J^T + CFM/h) lambda = ...): hence the
 * long step the probes default to (10 ms; the model moves ~a h^2 in it, far
 * from the stops for the poses probed). */
void probe_gravity(const probe_model_t *m, const double *x, double h, double *g)
{
    enum { N = PROBE_MAX_N };
    const int n = m->n;
    double zero[N] = {0}, a0[N], M[N][N + 1], xx[N], v1[N];
    m->set_state(m->self, x, zero);
    m->set_extra(m->self, zero);
    m->step(m->self, h);
    m->get_state(m->self, xx, v1);
    for (int i = 0; i < n; i++)
        a0[i] = v1[i] / h;
    for (int c = 0; c < n; c++) {
        double t[N] = {0};
        t[c] = 1.0;
        m->set_state(m->self, x, zero);
        m->set_extra(m->self, t);
        m->step(m->self, h);
        m->get_state(m->self, xx, v1);
        for (int r = 0; r < n; r++)
            M[r][c] = v1[r] / h - a0[r];
    }
    for (int r = 0; r < n; r++)
        M[r][n] = -a0[r];
    for (int c = 0; c < n; c++) { /* Gauss-Jordan, partial pivoting */
        int piv = c;
        for (int r = c + 1; r < n; r++)
            if (fabs(M[r][c]) > fabs(M[piv][c]))
                piv = r;
        for (int w = 0; w <= n; w++) {
            double t = M[c][w];
            M[c][w] = M[piv][w];
            M[piv][w] = t;
        }
        for (int r = 0; r < n; r++)
            if (r != c) {
                double k = M[r][c] / M[c][c];
                for (int w = c; w <= n; w++)
                    M[r][w] -= k * M[c][w];
            }
    }
    for (int r = 0; r < n; r++)
        g[r] = M[r][n] / M[r][r];
    m->set_extra(m->self, zero);
}
