/*
 * heli_loop.c - closed loop without a bus: the flight_ctrl application and
 * the ODE helicopter model linked in one process, frames passed by hand in
 * the lockstep order (sense -> rx -> step -> actuate -> 10 physics ticks).
 * A host stand-in sends the FCL mission over ISO-TP (isotp_tx), keeps
 * one command queued ahead and sends the host heartbeat every 100 ms.
 *
 *   heli_loop --params FILE --mission FILE [--opt K=V ...] [--duration-s S]
 *             [--log FILE] [--expect success|landed|no-crash] [--link-loss-at-s S]
 *
 * Prints one summary line; with --expect, exits 1 if it does not hold.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fc_app.h"
#include "hil_dbc.h"
#include "helicopter.h"
#include "params.h"

#define MAX_OUT 64
#define MAX_CMDS 64

typedef struct loop {
    hal_can_frame_t out[MAX_OUT];
    int n_out;
} loop_t;

static int cap_send(void *ctx, const hal_can_frame_t *f)
{
    loop_t *l = ctx;
    if (l->n_out < MAX_OUT) l->out[l->n_out++] = *f;
    return 0;
}

static const hal_ops_t k_ops = { .can_send = cap_send };

static char cmds[MAX_CMDS][128];
static int n_cmds, sent, done_count, rejected, landed_ev;
static int max_mode_seen;

static void read_mission(const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f) { fprintf(stderr, "heli_loop: error: cannot open %s\n", path); exit(2); }
    char line[256];
    while (fgets(line, sizeof line, f) && n_cmds < MAX_CMDS) {
        char *h = strchr(line, '#');
        if (h) *h = 0;
        char *s = line;
        while (*s == ' ' || *s == '\t') s++;
        size_t n = strlen(s);
        while (n && (s[n - 1] == '\n' || s[n - 1] == '\r' || s[n - 1] == ' ')) s[--n] = 0;
        if (n == 0) continue;
        size_t len = strlen(s) < sizeof cmds[0] - 1 ? strlen(s) : sizeof cmds[0] - 1;
        memcpy(cmds[n_cmds], s, len); /* longer lines are cut: the firmware then rejects them */
        cmds[n_cmds++][len] = 0;
    }
    fclose(f);
}

/* Send one text over ISO-TP into the app (flow control answered in place). */
static void isotp_send(fc_app_t *app, loop_t *l, const char *text, uint64_t now_us)
{
    isotp_tx_t tx;
    memset(&tx, 0, sizeof tx);
    hal_can_frame_t f = { .id = FC_ID_ISOTP_REQ };
    if (isotp_tx_start(&tx, (const uint8_t *)text, (uint16_t)strlen(text), f.data, &f.dlc)) return;
    fc_app_rx(app, &f, now_us);
    while (tx.active) {
        /* the app's flow control is in l->out */
        for (int i = 0; i < l->n_out; i++)
            if (l->out[i].id == FC_ID_ISOTP_RSP) isotp_tx_on_fc(&tx, l->out[i].data, l->out[i].dlc);
        if (isotp_tx_next(&tx, f.data, &f.dlc) != 1) break;
        fc_app_rx(app, &f, now_us);
    }
}

int main(int argc, char **argv)
{
    const char *params_path = NULL, *mission = NULL, *log_path = NULL, *expect = NULL;
    const char *opts[32];
    int n_opts = 0;
    double duration_s = 200, link_loss_at = -1;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--params") && i + 1 < argc) params_path = argv[++i];
        else if (!strcmp(argv[i], "--mission") && i + 1 < argc) mission = argv[++i];
        else if (!strcmp(argv[i], "--opt") && i + 1 < argc && n_opts < 32) opts[n_opts++] = argv[++i];
        else if (!strcmp(argv[i], "--duration-s") && i + 1 < argc) duration_s = atof(argv[++i]);
        else if (!strcmp(argv[i], "--link-loss-at-s") && i + 1 < argc) link_loss_at = atof(argv[++i]);
        else if (!strcmp(argv[i], "--log") && i + 1 < argc) log_path = argv[++i];
        else if (!strcmp(argv[i], "--expect") && i + 1 < argc) expect = argv[++i];
        else { fprintf(stderr, "heli_loop: error: bad argument '%s'\n", argv[i]); return 2; }
    }
    if (!params_path || !mission) { fprintf(stderr, "heli_loop: error: --params and --mission are required\n"); return 2; }
    read_mission(mission);
    static pp_file_t pf;
    char err[512];
    if (pp_load(&pf, params_path, err, sizeof err)) { fprintf(stderr, "heli_loop: error: %s\n", err); return 2; }
    void *model = NULL;
    if (pm_helicopter_ops.create(&pf, opts, n_opts, &model, err, sizeof err)) {
        fprintf(stderr, "heli_loop: error: %s\n", err);
        return 2;
    }
    FILE *log = log_path ? fopen(log_path, "w") : NULL;
    if (log) pm_helicopter_ops.log_header(model, log);
    static fc_app_t app;
    loop_t l = { .n_out = 0 };
    fc_app_init(&app, &k_ops, &l);

    const uint64_t ticks = (uint64_t)(duration_s * 1000);
    uint64_t landed_at = 0;
    double max_tilt = 0, touch_vz = 0, prev_vz = 0;
    int prev_contacts = 0, touched = 0;
    pm_heli_probe_t pr;
    for (uint64_t k = 0; k < ticks; k++) {
        uint64_t now_us = k * 1000;
        if (k % 10 == 0) {
            hal_can_frame_t sf[8];
            int ns = pm_helicopter_ops.sense(model, 2, FC_NODE_ID, (double)k * 1e-3, k, sf, 8);
            l.n_out = 0;
            for (int i = 0; i < ns; i++) fc_app_rx(&app, &sf[i], now_us);
            /* host stand-in, every 100 ms like a lockstep host participant */
            if (k % 100 == 0) {
                if (link_loss_at < 0 || (double)k * 1e-3 < link_loss_at) {
                    hal_can_frame_t hb = { .id = FC_ID_HOST_HEARTBEAT, .dlc = 1, .data = { 5 } };
                    fc_app_rx(&app, &hb, now_us);
                    while (sent < n_cmds && sent - done_count < 2) isotp_send(&app, &l, cmds[sent++], now_us);
                }
            }
            l.n_out = 0;
            fc_app_step(&app, now_us);
            for (int i = 0; i < l.n_out; i++) {
                const hal_can_frame_t *f = &l.out[i];
                if (f->id & HAL_CAN_EFF_FLAG) pm_helicopter_ops.actuate(model, 2, FC_NODE_ID, f);
                else if (f->id == FC_ID_EVENT) {
                    if (f->data[0] == FC_EV_DONE) done_count++;
                    if (f->data[0] == FC_EV_REJECTED) rejected++;
                    if (f->data[0] == FC_EV_LANDED) { landed_ev++; if (!landed_at) landed_at = k; }
                }
            }
            if (app.mode > max_mode_seen) max_mode_seen = app.mode;
            if (log) pm_helicopter_ops.log_row(model, log, (double)k * 1e-3);
        }
        if (pm_helicopter_ops.step(model, NULL, 0.001)) { fprintf(stderr, "heli_loop: physics diverged\n"); break; }
        pm_helicopter_probe(model, &pr);
        double tilt = acos(fmin(1, cos(pr.att_rad[0]) * cos(pr.att_rad[1])));
        if (pr.t_s > 1 && tilt > max_tilt) max_tilt = tilt;
        if (!touched && prev_contacts == 0 && pr.gear_contacts > 0 && pr.t_s > 2) {
            touched = 1;
            touch_vz = prev_vz;
        }
        if (pr.gear_contacts == 0) touched = 0; /* keep the last touchdown */
        prev_contacts = pr.gear_contacts;
        prev_vz = pr.vel_mps[2];
        if (landed_at && k > landed_at + 3000) break;
    }
    pm_helicopter_probe(model, &pr);
    double final_tilt = acos(fmin(1, cos(pr.att_rad[0]) * cos(pr.att_rad[1]))) * 180 / M_PI;
    int ok = done_count == n_cmds && landed_ev > 0 && !pr.hull_contact && final_tilt < 15;
    printf("heli_loop: commands=%d done=%d rejected=%d landed=%d hull_contact=%d t_end=%.2f "
           "final=(%.2f,%.2f,%.2f) final_tilt_deg=%.2f max_tilt_deg=%.1f touchdown_vz=%.2f mode=%d\n",
           n_cmds, done_count, rejected, landed_ev, pr.hull_contact, pr.t_s, pr.pos_m[0], pr.pos_m[1],
           pr.pos_m[2], final_tilt, max_tilt * 180 / M_PI, touch_vz, app.mode);
    if (log) fclose(log);
    pm_helicopter_ops.destroy(model);
    if (expect && !strcmp(expect, "success") && !ok) return 1;
    if (expect && !strcmp(expect, "no-crash") && pr.hull_contact && app.mode != FC_MODE_LANDED) return 1;
    if (expect && !strcmp(expect, "landed") && !(landed_ev > 0 && !pr.hull_contact && final_tilt < 10)) return 1;
    return 0;
}
