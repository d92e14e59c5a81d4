/*
 * jc_bench.c - build/bin/jc_bench: cost of one 1 ms control tick of the
 * joint application (jc_step_control + 20 x jc_step_current) on this host,
 * against the board model and a rigid motor, no bus (can_send discards).
 * The "bare" figure is the same loop with the application calls left out
 * (board model + motor only), i.e. what the sim HAL costs by itself.
 *
 *   jc_bench [--ticks N] [--repeats R] [--bare]
 *
 * Prints one JSON line. Under callgrind use --toggle-collect=bench_ticks and
 * divide the instructions by N.
 */
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hil_cli.h"
#include "jbm.h"
#include "jc.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

typedef struct bench {
    jbm_t board;
    double theta, w;
    int32_t pwm;
    bool en;
    uint8_t nvm[2 * JC_STORE_SLOT_SIZE];
    unsigned sent;
} bench_t;

static int b_send(void *c, const hal_can_frame_t *f) { (void)f; ((bench_t *)c)->sent++; return 0; }
static int b_rd(void *c, uint32_t o, void *b, uint32_t l) { memcpy(b, ((bench_t *)c)->nvm + o, l); return 0; }
static int b_wr(void *c, uint32_t o, const void *b, uint32_t l) { memcpy(((bench_t *)c)->nvm + o, b, l); return 0; }
static uint32_t b_sz(void *c) { (void)c; return 2 * JC_STORE_SLOT_SIZE; }
static int b_enc(void *c, int32_t *p, uint8_t *h)
{
    *p = (int32_t)lround(((bench_t *)c)->theta * 4000.0 / (2 * M_PI));
    *h = 0;
    return 0;
}
static int b_cur(void *c, int32_t *i) { *i = jbm_current_mA(&((bench_t *)c)->board); return 0; }
static int b_pwm(void *c, int32_t p, bool e) { ((bench_t *)c)->pwm = p; ((bench_t *)c)->en = e; return 0; }
static int b_sup(void *c, int32_t *v, int32_t *t) { (void)c; *v = 2400; *t = 300; return 0; }
static const hal_ops_t ops = {b_send, b_rd, b_wr, b_sz, NULL, b_enc, b_cur, b_pwm, b_sup};

static void plant_step(bench_t *b)
{
    b->board.speed_rpm = b->w * 60.0 / (2 * M_PI);
    jbm_step(&b->board, b->pwm, HAL_JOINT_PWM_FULL, b->en, 50e-6);
    b->w += (0.0335 * b->board.i_A - 1e-5 * b->w) / 5e-5 * 50e-6;
    b->theta += b->w * 50e-6;
}

/* Kept out of line so callgrind can count exactly this function. */
__attribute__((noinline)) void bench_ticks(jc_t *jc, bench_t *b, uint64_t *now, int n, int bare);
__attribute__((noinline)) void bench_ticks(jc_t *jc, bench_t *b, uint64_t *now, int n, int bare)
{
    for (int t = 0; t < n; t++) {
        *now += 1000;
        if (!bare) jc_step_control(jc, *now);
        for (int k = 0; k < 20; k++) {
            if (!bare) jc_step_current(jc);
            plant_step(b);
        }
    }
}

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv)
{
    int ticks = 20000, repeats = 7, bare = 0;
    cli_set_prog("jc_bench");
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--ticks") && i + 1 < argc)
            ticks = (int)cli_long_or_die("--ticks", argv[++i], 1, INT_MAX);
        else if (!strcmp(argv[i], "--repeats") && i + 1 < argc)
            repeats = (int)cli_long_or_die("--repeats", argv[++i], 1, 101);
        else if (!strcmp(argv[i], "--bare")) bare = 1;
        else return cli_error("unknown argument '%s' (--ticks N --repeats R --bare)", argv[i]);
    }
    static bench_t b;
    static jc_t jc;
    double ns[101];
    for (int r = 0; r < repeats; r++) {
        memset(&b, 0, sizeof b);
        memset(b.nvm, 0xFF, sizeof b.nvm);
        jbm_params_t p = {0.978, 0.573e-3, 0.0335, 24.0};
        jbm_init(&b.board, &p);
        jc_cfg_t cfg = {.profile = jc_profile_youbot(1)};
        if (jc_init(&jc, &ops, &b, &cfg) != 0) return 1;
        uint64_t now = 0;
        bench_ticks(&jc, &b, &now, 5, bare);
        /* the full cascade: position mode, v-ramp, a long move */
        jc.ap[0] = 0;
        (void)jc_set_ap(&jc, 0, 4000000);
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        bench_ticks(&jc, &b, &now, ticks, bare);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        ns[r] = ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec)) / ticks;
    }
    int32_t pos = 0;
    (void)jc_get_ap(&jc, 1, &pos);
    qsort(ns, (size_t)repeats, sizeof ns[0], cmp_d);
    printf("{\"ticks\": %d, \"repeats\": %d, \"bare\": %d, \"ns_per_tick_median\": %.1f, "
           "\"ns_per_tick_min\": %.1f, \"ns_per_tick_max\": %.1f, \"final_pos_ticks\": %d}\n",
           ticks, repeats, bare, ns[repeats / 2], ns[0], ns[repeats - 1], (int)pos);
    return 0;
}
