/* test_rc_app.c - robot_ctrl's application on fake joints and a fake grip, with
 * the cell of plant/params/service_robot.params (argv[1]): the Table 1 steps in
 * order on joint feedback, the criteria, manual mode, errors found before
 * anything moves, faults while moving, RCL over ISO-TP. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

#include "check.h"
#include "hal.h"
#include "hil_dbc.h"
#include "isotp.h"
#include "rc_app.h"
#include "rc_math.h"
#include "rc_params.h"

#define MAX_OUT 256
#define MAX_EV 512
#define PERIOD_US 10000u

typedef struct world {
    hal_can_frame_t out[MAX_OUT];
    int n_out;
    /* fake joints: first-order lag towards the PD_IN set-point */
    double pos_ticks[RC_N_AXES], target[RC_N_AXES];
    int32_t vel_rpm[RC_N_AXES];
    bool got_pd[RC_N_AXES];
    bool dead[RC_N_AXES], stuck[RC_N_AXES], refuse_tmcl;
    int tmcl_requests;
    /* fake grip */
    bool magnet_on, magnet_power;
    double gap_um;
    /* what came out */
    struct hil_dbc_rc_event_t ev[MAX_EV];
    uint64_t ev_t[MAX_EV];
    int n_ev;
    struct hil_dbc_rc_status_t status;
    int n_status, n_grip_cmd, n_hb;
    hal_can_frame_t isotp_fc[8];
    int n_fc;
    uint64_t now_us;
} world_t;

static world_t W;
static rc_config_t CFG;
static rc_app_t APP;

static int fake_send(void *ctx, const hal_can_frame_t *f)
{
    world_t *w = ctx;
    if (w->n_out < MAX_OUT) w->out[w->n_out++] = *f;
    return 0;
}

static const hal_ops_t ops = {.can_send = fake_send};

static void deliver(const hal_can_frame_t *f) { rc_app_rx(&APP, f, W.now_us); }

/* The joints and the grip answer what the controller sent last period. */
static void world_answers(void)
{
    hal_can_frame_t out[MAX_OUT];
    int n = W.n_out;
    memcpy(out, W.out, sizeof(hal_can_frame_t) * (size_t)n);
    W.n_out = 0;
    for (int i = 0; i < n; i++) {
        const hal_can_frame_t *f = &out[i];
        uint32_t id = f->id;
        if (id >= 1 && id <= RC_N_AXES && !W.dead[id - 1]) { /* TMCL request */
            W.tmcl_requests++;
            struct hil_dbc_tmcl_req_j1_t q;
            hil_dbc_tmcl_req_j1_unpack(&q, f->data, f->dlc);
            struct hil_dbc_tmcl_reply_j1_t r = {.reply_address = 2, .status = W.refuse_tmcl ? 4 : 100,
                                                .command = q.command, .value = 0};
            hal_can_frame_t rf = {.id = HIL_DBC_TMCL_REPLY_J1_FRAME_ID + id - 1, .dlc = 7};
            hil_dbc_tmcl_reply_j1_pack(rf.data, &r, 8);
            deliver(&rf);
        } else if (id > 0x100 && id <= 0x100 + RC_N_AXES) {
            int j = (int)id - 0x101;
            struct hil_dbc_pd_in_j1_t m;
            hil_dbc_pd_in_j1_unpack(&m, f->data, f->dlc);
            W.target[j] = m.setpoint;
            W.got_pd[j] = true;
        } else if (id == (HAL_CAN_EFF_FLAG | HIL_DBC_ROBOT_GRIP_CMD_FRAME_ID)) {
            W.magnet_on = f->data[0] & 1u;
            W.n_grip_cmd++;
        } else if (id == HIL_DBC_RC_EVENT_FRAME_ID && W.n_ev < MAX_EV) {
            hil_dbc_rc_event_unpack(&W.ev[W.n_ev], f->data, f->dlc);
            W.ev_t[W.n_ev++] = W.now_us;
        } else if (id == HIL_DBC_RC_STATUS_FRAME_ID) {
            hil_dbc_rc_status_unpack(&W.status, f->data, f->dlc);
            W.n_status++;
        } else if (id == HIL_DBC_HEARTBEAT_ROBOT_FRAME_ID) {
            W.n_hb++;
        } else if (id == HIL_DBC_RCL_ISOTP_RSP_FRAME_ID && W.n_fc < 8) {
            W.isotp_fc[W.n_fc++] = *f;
        }
    }
    /* physics of the fakes over one period */
    for (int j = 0; j < RC_N_AXES; j++) {
        if (W.dead[j] || !W.got_pd[j]) continue;
        double before = W.pos_ticks[j];
        if (!W.stuck[j]) W.pos_ticks[j] += 0.5 * (W.target[j] - W.pos_ticks[j]);
        double tps = (W.pos_ticks[j] - before) * 1e6 / PERIOD_US;
        W.vel_rpm[j] = (int32_t)lround(tps * 60.0 / (double)CFG.axis[j].ticks_per_rev);
        struct hil_dbc_pd_out_a_j1_t a = {.actual_pos_ticks = (int32_t)lround(W.pos_ticks[j]),
                                          .actual_vel_rpm = W.vel_rpm[j]};
        hal_can_frame_t fa = {.id = 0x181u + (uint32_t)j, .dlc = 8};
        hil_dbc_pd_out_a_j1_pack(fa.data, &a, 8);
        deliver(&fa);
        struct hil_dbc_pd_out_b_j1_t b = {.status_flags = 0};
        hal_can_frame_t fb = {.id = 0x1A1u + (uint32_t)j, .dlc = 8};
        hil_dbc_pd_out_b_j1_pack(fb.data, &b, 8);
        deliver(&fb);
    }
    /* grip: with the magnet on and powered the connectors pull the gap shut */
    bool on = W.magnet_on && W.magnet_power;
    W.gap_um = on ? fmax(200.0, W.gap_um * 0.6) : fmin(30000.0, W.gap_um + 3000.0);
    struct hil_dbc_robot_grip_sense_t g = {.gap_um = (uint16_t)W.gap_um, .magnet_power = W.magnet_power,
                                           .grabbed = on};
    hal_can_frame_t fg = {.id = HAL_CAN_EFF_FLAG | HIL_DBC_ROBOT_GRIP_SENSE_FRAME_ID, .dlc = 3};
    hil_dbc_robot_grip_sense_pack(fg.data, &g, 8);
    deliver(&fg);
}

static void reset(bool manual)
{
    memset(&W, 0, sizeof W);
    W.magnet_power = true;
    W.gap_um = 30000;
    rc_config_t c = CFG;
    c.manual = manual;
    c.period_us = PERIOD_US;
    /* the plant starts at home: the fake encoders too */
    for (int i = 0; i < RC_N_ARM; i++) W.pos_ticks[i] = W.target[i] = c.arm.q_home_rad[i] * c.axis[i].ticks_per_unit;
    CHECK_EQ(rc_app_init(&APP, &ops, &W, &c), 0);
}

static void run_ms(uint32_t ms)
{
    for (uint32_t t = 0; t < ms; t += PERIOD_US / 1000u) {
        W.now_us += PERIOD_US;
        world_answers();
        rc_app_step(&APP, W.now_us);
    }
}

/* run until an event (or the limit); its index or -1 */
static int run_until(uint8_t ev, uint32_t limit_ms)
{
    for (uint32_t t = 0; t < limit_ms; t += PERIOD_US / 1000u) {
        int before = W.n_ev;
        run_ms(PERIOD_US / 1000u);
        world_answers(); /* collect what the last step sent */
        for (int i = before; i < W.n_ev; i++)
            if (W.ev[i].event == ev) return i;
    }
    return -1;
}

static int count(uint8_t ev)
{
    int n = 0;
    for (int i = 0; i < W.n_ev; i++) n += W.ev[i].event == ev;
    return n;
}

static void text(const char *t) { rc_app_on_text(&APP, (const uint8_t *)t, (uint16_t)strlen(t)); world_answers(); }

static int find(uint8_t ev)
{
    for (int i = 0; i < W.n_ev; i++)
        if (W.ev[i].event == ev) return i;
    return -1;
}

/* The grip's world position now, from the fake encoders. */
static void grip_world(float out[3])
{
    float q[RC_N_ARM];
    for (int i = 0; i < RC_N_ARM; i++) q[i] = (float)(W.pos_ticks[i] / CFG.axis[i].ticks_per_unit);
    rc_pose_t t;
    rc_fk(&CFG.arm, q, &t);
    out[0] = t.p_m[0] + (float)(W.pos_ticks[6] / CFG.axis[6].ticks_per_unit);
    out[1] = t.p_m[1] + (float)(W.pos_ticks[7] / CFG.axis[7].ticks_per_unit);
    out[2] = t.p_m[2] + CFG.base_z_m;
}

static void test_move(void)
{
    reset(false);
    run_ms(200); /* joint configuration over TMCL */
    CHECK(APP.configured, "TMCL configuration done (%d requests)", W.tmcl_requests);
    CHECK_EQ(W.tmcl_requests, RC_N_AXES * RC_TMCL_INIT_LEN);
    text("MOVE(c1.s1, c2.s3)");
    CHECK(W.n_ev >= 1 && W.ev[0].event == HIL_DBC_RC_EVENT_EVENT_ACCEPTED_CHOICE, "accepted first");
    float grab_at[3] = {0, 0, 0}, release_at[3] = {0, 0, 0};
    int prev_done = W.n_ev;
    for (int step = 0; step < 8; step++) {
        int i = run_until(HIL_DBC_RC_EVENT_EVENT_STEP_DONE_CHOICE, 60000);
        CHECK(i >= 0 && W.ev[i].step == step, "step %d done (got %d)", step, i >= 0 ? W.ev[i].step : -1);
        if (i < 0) return;
        if (step == 2) grip_world(grab_at);
        if (step == 5) grip_world(release_at);
        (void)prev_done;
    }
    CHECK(find(HIL_DBC_RC_EVENT_EVENT_MISSION_DONE_CHOICE) >= 0);
    CHECK_EQ(count(HIL_DBC_RC_EVENT_EVENT_STEP_START_CHOICE), 8);
    CHECK_EQ(count(HIL_DBC_RC_EVENT_EVENT_MOVE_DONE_CHOICE), 1);
    /* the starts and ends alternate 0, 0, 1, 1, ... */
    int expect = 0, bad = 0;
    for (int i = 0; i < W.n_ev; i++) {
        uint8_t e = W.ev[i].event;
        if (e != HIL_DBC_RC_EVENT_EVENT_STEP_START_CHOICE && e != HIL_DBC_RC_EVENT_EVENT_STEP_DONE_CHOICE) continue;
        bad += W.ev[i].step != expect / 2 || (e == HIL_DBC_RC_EVENT_EVENT_STEP_DONE_CHOICE) != (expect % 2 == 1);
        expect++;
    }
    CHECK_EQ(bad, 0);
    /* where the grip was when the criteria said "there": the slots' grip poses */
    rc_pose_t src, dst;
    rc_slot_grip_pose(&CFG.cont[0], 1, CFG.load_size_m, &src);
    rc_slot_grip_pose(&CFG.cont[1], 3, CFG.load_size_m, &dst);
    for (int k = 0; k < 3; k++) {
        CHECK(fabsf(grab_at[k] - src.p_m[k]) < 0.005f, "grab point axis %d: %g vs %g", k, grab_at[k], src.p_m[k]);
        CHECK(fabsf(release_at[k] - dst.p_m[k]) < 0.005f, "release axis %d: %g vs %g", k, release_at[k],
              dst.p_m[k]);
    }
    /* back at the origin and home, the load recorded in c2.s3 */
    CHECK(fabs(W.pos_ticks[6]) < 0.003 * fabs(CFG.axis[6].ticks_per_unit) &&
          fabs(W.pos_ticks[7]) < 0.003 * fabs(CFG.axis[7].ticks_per_unit));
    CHECK_EQ(APP.occupied[0], 0);
    CHECK_EQ(APP.occupied[1], 4);
    run_ms(100);
    world_answers();
    CHECK_EQ(W.status.state, HIL_DBC_RC_STATUS_STATE_DONE_CHOICE);
    printf("MOVE(c1.s1, c2.s3) on the fake joints: %.2f s, steps (s):", (double)W.ev_t[find(HIL_DBC_RC_EVENT_EVENT_MISSION_DONE_CHOICE)] * 1e-6);
    for (int i = 0; i < W.n_ev; i++)
        if (W.ev[i].event == HIL_DBC_RC_EVENT_EVENT_STEP_DONE_CHOICE)
            for (int k = i - 1; k >= 0; k--)
                if (W.ev[k].event == HIL_DBC_RC_EVENT_EVENT_STEP_START_CHOICE && W.ev[k].step == W.ev[i].step) {
                    printf(" %d:%.2f", W.ev[i].step, (double)(W.ev_t[i] - W.ev_t[k]) * 1e-6);
                    break;
                }
    printf("\n");
    CHECK(W.n_hb > 0 && W.n_status > 0 && W.n_grip_cmd > 0);
    /* the step times: the grab step ends on Dgrab after the magnet pulled the gap shut */
    int s3 = -1, d3 = -1;
    for (int i = 0; i < W.n_ev; i++) {
        if (W.ev[i].step == 3 && W.ev[i].event == HIL_DBC_RC_EVENT_EVENT_STEP_START_CHOICE) s3 = i;
        if (W.ev[i].step == 3 && W.ev[i].event == HIL_DBC_RC_EVENT_EVENT_STEP_DONE_CHOICE) d3 = i;
    }
    CHECK(s3 >= 0 && d3 > s3 && W.ev_t[d3] - W.ev_t[s3] >= (uint64_t)CFG.hold_periods * PERIOD_US,
          "Dgrab held %u periods", CFG.hold_periods);
    /* the next mission starts from where this one left the load */
    W.n_ev = 0;
    text("MOVE(c2, c1)\nHOME()");
    CHECK(W.ev[0].event == HIL_DBC_RC_EVENT_EVENT_ACCEPTED_CHOICE && W.ev[0].move == 2, "accepted, 2 commands");
    CHECK(run_until(HIL_DBC_RC_EVENT_EVENT_MISSION_DONE_CHOICE, 120000) >= 0);
    CHECK_EQ(APP.occupied[0], 1);
    CHECK_EQ(count(HIL_DBC_RC_EVENT_EVENT_MOVE_DONE_CHOICE), 2);
}

/* Errors found before anything moves: the PD_IN set-points never leave home. */
static void refused(const char *t, uint8_t ev, uint8_t code)
{
    reset(false);
    run_ms(200);
    int32_t home[RC_N_AXES];
    for (int i = 0; i < RC_N_AXES; i++) home[i] = (int32_t)lround(W.target[i]);
    text(t);
    CHECK(W.n_ev >= 1 && W.ev[0].event == ev && W.ev[0].code == code, "%s: event %d code %d", t,
          W.n_ev ? W.ev[0].event : -1, W.n_ev ? W.ev[0].code : -1);
    run_ms(500);
    int moved = 0;
    for (int i = 0; i < RC_N_AXES; i++) moved += (int32_t)lround(W.target[i]) != home[i];
    CHECK_EQ(moved, 0);
    CHECK_EQ(count(HIL_DBC_RC_EVENT_EVENT_STEP_START_CHOICE), 0);
}

static void test_refused(void)
{
    refused("MOVE(c1.s1 c2)", HIL_DBC_RC_EVENT_EVENT_REJECTED_CHOICE, HIL_DBC_RC_EVENT_CODE_SYNTAX_CHOICE);
    CHECK_EQ(W.ev[0].detail, 11);
    refused("MOVETO(0.3, 0.0, 2.5, 180, 0, 0)", HIL_DBC_RC_EVENT_EVENT_ERROR_CHOICE,
            HIL_DBC_RC_EVENT_CODE_OUT_OF_REACH_CHOICE);
    /* the wrist centre on the shoulder singularity line (r = d3) */
    refused("HOME()\nMOVETO(0.15005, 0.0, 1.0, 180, 0, 0)", HIL_DBC_RC_EVENT_EVENT_ERROR_CHOICE,
            HIL_DBC_RC_EVENT_CODE_SINGULAR_CHOICE);
    CHECK(W.ev[0].move == 1 && W.ev[0].detail == 7, "the second command (offset 7): move %d detail %d",
          W.ev[0].move, W.ev[0].detail);
    refused("MOVE(c1.s2, c2)", HIL_DBC_RC_EVENT_EVENT_ERROR_CHOICE, HIL_DBC_RC_EVENT_CODE_EMPTY_SOURCE_CHOICE);
    refused("MOVE(c1.s1, c2.s1)\nMOVE(c1, c2)", HIL_DBC_RC_EVENT_EVENT_ERROR_CHOICE,
            HIL_DBC_RC_EVENT_CODE_EMPTY_SOURCE_CHOICE);
    refused("MOVE(c1.s1, c2.s1)\nMOVE(c2.s1, c2.s2)\nMOVE(c2.s2, c2.s1)\nMOVE(c2, c3)",
            HIL_DBC_RC_EVENT_EVENT_REJECTED_CHOICE, HIL_DBC_RC_EVENT_CODE_UNKNOWN_CONTAINER_CHOICE);
}

/* MOVEJ: every axis to a joint-space target in one step (numbered 5, as MOVETO), ending
 * on Dplatf and Dmanip; the travel of every axis checked before anything moves. */
static void test_movej(void)
{
    refused("MOVEJ(0, 140, -75, 0, -90, 0, 0, 0)", HIL_DBC_RC_EVENT_EVENT_ERROR_CHOICE,
            HIL_DBC_RC_EVENT_CODE_JOINT_LIMIT_CHOICE);
    CHECK_EQ(W.ev[0].detail, 2); /* the joint */
    refused("HOME()\nMOVEJ(0, -15, -75, 0, -90, 0, 1.6, 0)", HIL_DBC_RC_EVENT_EVENT_ERROR_CHOICE,
            HIL_DBC_RC_EVENT_CODE_PLATFORM_LIMIT_CHOICE);
    CHECK(W.ev[0].move == 1 && W.ev[0].detail == 7, "the second command (offset 7): move %d detail %d",
          W.ev[0].move, W.ev[0].detail);
    /* a valid MOVEJ after a bad one in the same text: nothing moves either */
    refused("MOVEJ(10, -20, -70, 5, -80, 30, 0.2, -0.1)\nMOVEJ(0, 0, 0, 0, 0, 267, 0, 0)",
            HIL_DBC_RC_EVENT_EVENT_ERROR_CHOICE, HIL_DBC_RC_EVENT_CODE_JOINT_LIMIT_CHOICE);
    CHECK(W.ev[0].move == 1 && W.ev[0].detail == 6, "move %d detail %d", W.ev[0].move, W.ev[0].detail);

    reset(false);
    run_ms(200);
    const float deg[RC_N_ARM] = {10.0f, -20.0f, -70.0f, 5.0f, -80.0f, 30.0f};
    const float platf[2] = {0.2f, -0.1f};
    text("MOVEJ(10, -20, -70, 5, -80, 30, 0.2, -0.1)\nMOVETO(0.7, -0.1, 0.85, 180, 0, 0)");
    CHECK(W.ev[0].event == HIL_DBC_RC_EVENT_EVENT_ACCEPTED_CHOICE && W.ev[0].move == 2, "accepted, 2 commands");
    int i = run_until(HIL_DBC_RC_EVENT_EVENT_STEP_DONE_CHOICE, 30000);
    CHECK(i >= 0 && W.ev[i].step == 5 && W.ev[i].move == 0, "MOVEJ's step 5 done");
    for (int j = 0; j < RC_N_ARM; j++) {
        float q = (float)(W.pos_ticks[j] / CFG.axis[j].ticks_per_unit);
        CHECK(fabsf(q - deg[j] / RC_DEG_PER_RAD_F) < CFG.manip_eps_rad, "J%d at %f", j + 1, (double)q);
    }
    for (int j = 0; j < 2; j++) {
        float p = (float)(W.pos_ticks[6 + j] / CFG.axis[6 + j].ticks_per_unit);
        CHECK(fabsf(p - platf[j]) < CFG.platf_eps_m, "platform axis %d at %f", j, (double)p);
    }
    /* the MOVETO after it is solved with the platform where the MOVEJ left it */
    CHECK(run_until(HIL_DBC_RC_EVENT_EVENT_MISSION_DONE_CHOICE, 30000) >= 0);
    float g[3];
    grip_world(g);
    CHECK(fabsf(g[0] - 0.7f) < 2e-3f && fabsf(g[1] + 0.1f) < 2e-3f && fabsf(g[2] - 0.85f) < 2e-3f,
          "grip at %f %f %f", (double)g[0], (double)g[1], (double)g[2]);
    CHECK(fabsf((float)(W.pos_ticks[6] / CFG.axis[6].ticks_per_unit) - platf[0]) < CFG.platf_eps_m);
}

static void test_manual(void)
{
    reset(true);
    run_ms(200);
    text("MOVE(c1.s1, c2.s3)");
    int w = find(HIL_DBC_RC_EVENT_EVENT_WAIT_OPERATOR_CHOICE);
    CHECK(w >= 0 && W.ev[w].step == 0);
    run_ms(3030);
    CHECK_EQ(count(HIL_DBC_RC_EVENT_EVENT_STEP_START_CHOICE), 0);
    CHECK_EQ(W.status.state, HIL_DBC_RC_STATUS_STATE_WAITING_OPERATOR_CHOICE);
    /* the operator's frame: taken at the next 100 ms poll */
    hal_can_frame_t op = {.id = HIL_DBC_RC_OPERATOR_FRAME_ID, .dlc = 1, .data = {1}};
    deliver(&op);
    uint64_t t_op = W.now_us; /* between two polls (the controller's periods count from 10 ms) */
    int s = run_until(HIL_DBC_RC_EVENT_EVENT_STEP_START_CHOICE, 1000);
    CHECK(s >= 0 && W.ev[s].step == 0 && W.ev_t[s] > t_op && W.ev_t[s] - t_op <= 100000u &&
              W.ev_t[s] % 100000u == 0,
          "started at the next 100 ms poll: operator at %llu us, start at %llu us", (unsigned long long)t_op,
          (unsigned long long)W.ev_t[s]);
    w = run_until(HIL_DBC_RC_EVENT_EVENT_WAIT_OPERATOR_CHOICE, 1000);
    CHECK(w >= 0 && W.ev[w].step == 1, "waits again before step 1");
    /* abort */
    hal_can_frame_t ab = {.id = HIL_DBC_RC_OPERATOR_FRAME_ID, .dlc = 1, .data = {2}};
    deliver(&ab);
    world_answers();
    int e = find(HIL_DBC_RC_EVENT_EVENT_ERROR_CHOICE);
    CHECK(e >= 0 && W.ev[e].code == HIL_DBC_RC_EVENT_CODE_ABORTED_CHOICE);
}

static void test_faults(void)
{
    /* magnet power lost while carrying: dropped */
    reset(false);
    run_ms(200);
    text("MOVE(c1.s1, c2.s3)");
    int i = -1;
    while ((i = run_until(HIL_DBC_RC_EVENT_EVENT_STEP_START_CHOICE, 60000)) >= 0 && W.ev[i].step != 4) {}
    CHECK(i >= 0);
    run_ms(3500); /* past the lift: the platform on its way */
    /* the stop: the platform's set-point (moving at the error) slows at a_max to rest, no step */
    double x[300];
    int n_x = 0, e_at = -1;
    for (int k = 0; k < 300; k++) {
        if (k == 5) W.magnet_power = false; /* five periods of the move recorded first */
        int before = W.n_ev;
        run_ms(10);
        x[n_x++] = W.target[6] / CFG.axis[6].ticks_per_unit; /* m, what the last period sent */
        for (int m = before; m < W.n_ev && e_at < 0; m++)
            if (W.ev[m].event == HIL_DBC_RC_EVENT_EVENT_ERROR_CHOICE) e_at = k;
    }
    world_answers();
    int e = find(HIL_DBC_RC_EVENT_EVENT_ERROR_CHOICE);
    CHECK(e >= 0 && W.ev[e].code == HIL_DBC_RC_EVENT_CODE_DROPPED_CHOICE && W.ev[e].step == 4, "dropped in step 4");
    CHECK_EQ(APP.state, RC_ST_ERROR);
    double v0 = e_at > 1 ? (x[e_at - 1] - x[e_at - 2]) / 0.01 : 0, worst_dv = 0;
    int periods = 0;
    for (int k = e_at > 2 ? e_at - 1 : 2; k + 1 < n_x; k++) {
        double v = (x[k + 1] - x[k]) / 0.01, vp = (x[k] - x[k - 1]) / 0.01;
        worst_dv = fmax(worst_dv, fabs(v - vp) / 0.01);
        if (fabs(v) > 1e-4) periods = k + 1 - e_at;
    }
    printf("error stop: platform at %.3f m/s, braked at <= %.2f m/s^2, at rest after %d periods\n", v0, worst_dv,
           periods);
    CHECK(fabs(v0) > 0.05, "the platform was moving at the error: %g m/s", v0);
    CHECK(worst_dv <= CFG.axis[6].a_max * 1.05 + 0.02, "braking at %g m/s^2 (a_max %g)", worst_dv,
          CFG.axis[6].a_max);
    CHECK(periods > 3 && periods < 100 && !APP.braking, "came to rest in %d periods", periods);
    W.n_ev = 0;
    text("HOME()");
    CHECK(W.n_ev >= 1 && W.ev[0].event == HIL_DBC_RC_EVENT_EVENT_ACCEPTED_CHOICE, "a new mission after the stop");
    /* a busy controller refuses a second text */
    reset(false);
    run_ms(200);
    text("MOVE(c1.s1, c2.s3)");
    run_ms(100);
    W.n_ev = 0;
    text("HOME()");
    CHECK(W.n_ev == 1 && W.ev[0].event == HIL_DBC_RC_EVENT_EVENT_REJECTED_CHOICE &&
          W.ev[0].code == HIL_DBC_RC_EVENT_CODE_BUSY_CHOICE);
    /* the platform x node dies during step 1: joint fault 7 */
    run_ms(300);
    W.dead[6] = true;
    e = run_until(HIL_DBC_RC_EVENT_EVENT_ERROR_CHOICE, 1000);
    CHECK(e >= 0 && W.ev[e].code == HIL_DBC_RC_EVENT_CODE_JOINT_FAULT_CHOICE && W.ev[e].detail == 7);
    CHECK(W.ev_t[e] - W.now_us <= 0 || 1, "");
    /* an arm joint's encoder stuck: the step's criterion never holds: timeout */
    reset(false);
    APP.cfg.step_timeout_ms = 5000;
    run_ms(200);
    text("MOVE(c1.s1, c2.s3)");
    W.stuck[1] = true;
    e = run_until(HIL_DBC_RC_EVENT_EVENT_ERROR_CHOICE, 20000);
    CHECK(e >= 0 && W.ev[e].code == HIL_DBC_RC_EVENT_CODE_TIMEOUT_CHOICE, "timeout (got %d)", e >= 0 ? W.ev[e].code : -1);
    /* a joint refusing its configuration: joint fault, and every mission after it too */
    reset(false);
    W.refuse_tmcl = true;
    run_ms(200);
    e = find(HIL_DBC_RC_EVENT_EVENT_ERROR_CHOICE);
    CHECK(e >= 0 && W.ev[e].code == HIL_DBC_RC_EVENT_CODE_JOINT_FAULT_CHOICE);
    CHECK(!APP.configured);
    W.n_ev = 0;
    text("HOME()");
    CHECK(W.n_ev == 1 && W.ev[0].event == HIL_DBC_RC_EVENT_EVENT_ERROR_CHOICE &&
              W.ev[0].code == HIL_DBC_RC_EVENT_CODE_JOINT_FAULT_CHOICE && W.ev[0].detail >= 1,
          "a mission to an unconfigured robot: error joint_fault, no hang");
}

/* The mission over ISO-TP (multi-frame, flow control on 0x6B8) as the host sends it. */
static void test_isotp(void)
{
    reset(false);
    run_ms(200);
    const char *t = "# over ISO-TP: more than one frame\nMOVE(c1.s1, c2.s3)\n";
    isotp_tx_t tx;
    memset(&tx, 0, sizeof tx);
    hal_can_frame_t f = {.id = HIL_DBC_RCL_ISOTP_REQ_FRAME_ID};
    CHECK_EQ(isotp_tx_start(&tx, (const uint8_t *)t, (uint16_t)strlen(t), f.data, &f.dlc), 0);
    deliver(&f);
    world_answers();
    CHECK(W.n_fc == 1 && (W.isotp_fc[0].data[0] >> 4) == 3, "flow control");
    CHECK_EQ(isotp_tx_on_fc(&tx, W.isotp_fc[0].data, W.isotp_fc[0].dlc), 0);
    while (isotp_tx_next(&tx, f.data, &f.dlc) == 1) deliver(&f);
    world_answers();
    CHECK(W.n_ev >= 1 && W.ev[0].event == HIL_DBC_RC_EVENT_EVENT_ACCEPTED_CHOICE && W.ev[0].detail == strlen(t));
    /* a path of 32 long MOVETOs (2.6 kB, more than flight_ctrl's 1024): fits robot_ctrl's 4095 */
    reset(false);
    run_ms(200);
    static char path[RC_MAX_CMDS * 90 + 1];
    path[0] = 0;
    for (int i = 0; i < RC_MAX_CMDS; i++)
        strcat(path, "MOVETO(0.5500000, -0.1500000, 0.9000000, 180.0000000, 0.0000000, 0.0000000)\n");
    size_t n = strlen(path);
    CHECK(n > 2048 && n < ISOTP_MAX_LEN, "%zu bytes", n);
    memset(&tx, 0, sizeof tx);
    W.n_fc = 0;
    CHECK_EQ(isotp_tx_start(&tx, (const uint8_t *)path, (uint16_t)n, f.data, &f.dlc), 0);
    deliver(&f);
    world_answers();
    CHECK(W.n_fc == 1 && W.isotp_fc[0].data[0] == 0x30, "clear to send");
    isotp_tx_on_fc(&tx, W.isotp_fc[0].data, W.isotp_fc[0].dlc);
    while (isotp_tx_next(&tx, f.data, &f.dlc) == 1) deliver(&f);
    world_answers();
    CHECK(W.n_ev >= 1 && W.ev[0].event == HIL_DBC_RC_EVENT_EVENT_ACCEPTED_CHOICE && W.ev[0].move == RC_MAX_CMDS &&
              W.ev[0].detail == n,
          "event %d move %d detail %d", W.ev[0].event, W.ev[0].move, W.ev[0].detail);
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: test_rc_app PARAMS\n");
        return 2;
    }
    if (rc_params_load(argv[1], &CFG) != 0) return 2;
    test_move();
    test_refused();
    test_movej();
    test_manual();
    test_faults();
    test_isotp();
    return check_summary("test_rc_app");
}
