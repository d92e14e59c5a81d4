/*
 * probe.h - what the ODE models' validation probes share (plant/tools/
 * arm_probe.c, robot_probe.c): the command line (--params, --opt, one
 * command, the probe's own options), number and vector arguments, JSON
 * vectors on stdout, and the two dynamics queries the Pinocchio tests
 * compare: the accelerations at a state under generalised forces, and the
 * forces holding the model at rest. A probe hands its model over as
 * probe_model_t (state, extra forces, step).
 */
#ifndef PM_PROBE_H
#define PM_PROBE_H

#include "params.h"

#define PROBE_MAX_OPTS 16 /* --opt KEY=VALUE per call */
#define PROBE_MAX_N 8     /* generalised coordinates of a model */

/** The options every probe takes. */
typedef struct probe_args {
    const char *params;               /* --params FILE (the probe's default before parsing) */
    const char *opts[PROBE_MAX_OPTS]; /* --opt KEY=VALUE, handed to the model's create */
    int n_opts;
    const char *cmd;                  /* the command */
} probe_args_t;

/** One of a probe's own options: "--name VALUE", a number or a vector. */
typedef struct probe_opt {
    const char *name; /* "--q" */
    int n;            /* 0: one number > lo (probe_num); n > 0: n numbers (probe_vec) */
    double lo;
    double *val;      /* where the value goes */
    int *given;       /* set to 1 when the option is given (NULL: not wanted) */
} probe_opt_t;

/**
 * argv into pa and the probe's own options own[0..n_own). -h/--help prints
 * usage and exits 0; a mistake (an option without a value, an unknown one, a
 * bad value, a second command, none) is one error line, exit 2 (no_cmd: what
 * the "no command" line lists).
 */
void probe_parse_args(int argc, char **argv, const char *usage, const char *no_cmd,
                      probe_args_t *pa, const probe_opt_t *own, int n_own);

/** The number of entries of an options table. */
#define PROBE_COUNT(table) ((int)(sizeof(table) / sizeof((table)[0])))

/** The parameter file at path, read as the plant reads it (pp_load), or die. */
void probe_load(const char *path, pp_file_t *pf);

/** n comma-separated finite numbers s of option name into v, or die. */
void probe_vec(const char *name, const char *s, double *v, int n);
/** A number s > lo of option name, or die. */
double probe_num(const char *name, const char *s, double lo);
/** "key": [v0, ..., vn-1] and then sep, on stdout (%.17g). */
void probe_print(const char *key, const double *v, int n, const char *sep);

/** A model as the dynamics queries drive it: n coordinates, their rates. */
typedef struct probe_model {
    void *self;
    int n; /* 1..PROBE_MAX_N */
    void (*set_state)(void *self, const double *x, const double *v);
    void (*get_state)(void *self, double *x, double *v);
    void (*set_extra)(void *self, const double *f); /* generalised forces added */
    void (*step)(void *self, double h_s);
} probe_model_t;

/**
 * The accelerations at (x, v) under f into a: K steps of h from the state, a
 * cubic least-squares fit of the rates after the ERP transient, Richardson-
 * combined over h and h/2 (probe.c says why one step is not enough).
 */
void probe_accel(const probe_model_t *m, const double *x, const double *v, const double *f,
                 double h, double *a);

/**
 * The generalised forces holding the model at rest at x, into g: the
 * response to f is affine, a(f) = a0 + Minv f; one step of h from rest per
 * column, then a(g) = 0 solved. The extra forces are zero afterwards.
 */
void probe_gravity(const probe_model_t *m, const double *x, double h, double *g);

#endif /* PM_PROBE_H */
