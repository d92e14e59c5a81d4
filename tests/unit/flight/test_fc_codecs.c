/*
 * test_fc_codecs.c - flight_ctrl codecs and supervision without a plant:
 * Q16.16 helpers against libm, ISO-TP receive/transmit (in order, out of
 * order, truncated, timeout, overflow, aborts), the FCL parser (valid text,
 * syntax errors, NaN, huge values, unknown commands, envelope), and the app
 * (bad input -> FC_EVENT rejected, no mode or queue change).
 */
#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <string.h>

#include "check.h"
#include "fc_app.h"
#include "hal.h"
#include "fc_fcl.h"
#include "fx_q16.h"
#include "isotp.h"
#include "hil_dbc.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif


static double q2d(fx_q16_16_t v) { return v / 65536.0; }
static fx_q16_16_t d2q(double v) { return (fx_q16_16_t)lround(v * 65536.0); }

static void test_fx(void)
{
    CHECK(fx_mul_sat_q16_16(FX_Q16(2.5), FX_Q16(-4.0)) == FX_Q16(-10.0));
    CHECK(fx_mul_sat_q16_16(FX_Q16(30000.0), FX_Q16(30000.0)) == INT32_MAX);
    CHECK(fx_mul_sat_q16_16(FX_Q16(-30000.0), FX_Q16(30000.0)) == INT32_MIN);
    CHECK(fx_div_sat_q16_16(FX_Q16(1.0), 0) == INT32_MAX);
    CHECK(fx_div_sat_q16_16(FX_Q16(-1.0), 0) == INT32_MIN);
    CHECK(fx_div_sat_q16_16(FX_Q16(10.0), FX_Q16(4.0)) == FX_Q16(2.5));
    CHECK(fx_add_sat_q16_16(INT32_MAX, 5) == INT32_MAX);
    CHECK(fx_sub_sat_q16_16(INT32_MIN, 5) == INT32_MIN);
    CHECK(fx_abs_sat_q16_16(INT32_MIN) == INT32_MAX);
    CHECK(fx_slew_q16_16(0, FX_Q16(5.0), FX_Q16(1.0)) == FX_Q16(1.0));
    CHECK(fx_slew_q16_16(0, FX_Q16(-0.5), FX_Q16(1.0)) == FX_Q16(-0.5));
    double worst_sin = 0, worst_atan = 0, worst_sqrt = 0;
    for (double a = -10; a <= 10; a += 0.01) {
        double e = fabs(q2d(fx_sin_q16_16(d2q(a))) - sin(a));
        if (e > worst_sin) worst_sin = e;
        e = fabs(q2d(fx_cos_q16_16(d2q(a))) - cos(a));
        if (e > worst_sin) worst_sin = e;
    }
    for (double y = -50; y <= 50; y += 1.7)
        for (double x = -50; x <= 50; x += 2.3) {
            double e = fabs(remainder(q2d(fx_atan2_q16_16(d2q(y), d2q(x))) - atan2(y, x), 2 * M_PI));
            if (e > worst_atan) worst_atan = e;
        }
    for (double v = 0; v < 30000; v = v * 1.3 + 0.01) {
        double e = fabs(q2d(fx_sqrt_q16_16(d2q(v))) - sqrt(v)) / (sqrt(v) + 1e-3);
        if (e > worst_sqrt) worst_sqrt = e;
    }
    CHECK(worst_sin < 3e-4);
    CHECK(worst_atan < 3e-4);
    CHECK(worst_sqrt < 1e-3);
    CHECK(fabs(q2d(fx_norm3_q16_16(FX_Q16(3000.0), FX_Q16(4000.0), 0)) - 5000.0) < 1e-3);
    CHECK(fx_norm3_q16_16(INT32_MAX, INT32_MAX, INT32_MAX) == INT32_MAX);
    CHECK(fabs(q2d(fx_wrap_pi_q16_16(FX_Q16(7.0))) - remainder(7.0, 2 * M_PI)) < 1e-4);
    printf("fx: worst sin/cos %.2g, atan2 %.2g rad, sqrt rel %.2g\n", worst_sin, worst_atan, worst_sqrt);
}

/* Segment msg with the transmitter, feed the receiver; returns the last rx rc. */
static int roundtrip(const uint8_t *msg, uint16_t len, uint8_t bs, uint8_t *out, uint16_t *out_len)
{
    isotp_tx_t tx;
    isotp_rx_t rx;
    static uint8_t rx_buf[FC_ISOTP_MAX_LEN];
    memset(&tx, 0, sizeof tx);
    isotp_rx_init(&rx, rx_buf, FC_ISOTP_MAX_LEN);
    uint8_t f[8], fc[8], dlc, fcl;
    if (isotp_tx_start(&tx, msg, len, f, &dlc)) return -1000;
    int rc = isotp_rx_frame(&rx, f, dlc, 0, fc, &fcl);
    while (tx.active && rc == 0) {
        if (fcl) {
            /* the receiver sends BS 0; pretend a peer asked for blocks of bs */
            fc[1] = bs;
            if (isotp_tx_on_fc(&tx, fc, fcl)) return -1001;
            fcl = 0;
        }
        if (isotp_tx_next(&tx, f, &dlc) != 1) {
            if (tx.wait_fc) { uint8_t again[3] = { 0x30, bs, 0 }; isotp_tx_on_fc(&tx, again, 3); continue; }
            break;
        }
        rc = isotp_rx_frame(&rx, f, dlc, 0, fc, &fcl);
    }
    memcpy(out, rx.buf, rx.got);
    *out_len = rx.got;
    return rc;
}

static void test_isotp(void)
{
    uint8_t msg[1200], got[1200];
    for (int i = 0; i < 1200; i++) msg[i] = (uint8_t)(i * 7 + 3);
    int ok = 1;
    for (uint16_t len = 1; len <= FC_ISOTP_MAX_LEN; len = (uint16_t)(len < 20 ? len + 1 : len * 2 - 3)) {
        uint16_t gl = 0;
        int rc = roundtrip(msg, len, (uint8_t)(len % 3), got, &gl);
        if (rc != 1 || gl != len || memcmp(msg, got, len)) { ok = 0; printf("roundtrip len %u rc %d\n", len, rc); }
    }
    CHECK(ok);

    isotp_rx_t rx;
    static uint8_t rx_buf2[FC_ISOTP_MAX_LEN];
    uint8_t fc[8], fcl;
    isotp_rx_init(&rx, rx_buf2, FC_ISOTP_MAX_LEN);
    /* FF: answered with flow control CTS, BS 0, STmin 0 */
    uint8_t ff[8] = { 0x10, 20, 'F', 'L', 'Y', '-', 'T', 'O' };
    CHECK(isotp_rx_frame(&rx, ff, 8, 0, fc, &fcl) == 0);
    CHECK(fcl == 8 && fc[0] == 0x30 && fc[1] == 0 && fc[2] == 0);
    /* out of order: SN 2 instead of 1 */
    uint8_t cf2[8] = { 0x22, 1, 2, 3, 4, 5, 6, 7 };
    CHECK(isotp_rx_frame(&rx, cf2, 8, 0, fc, &fcl) == -HAL_EBADMSG);
    CHECK(!rx.active);
    /* CF without FF */
    uint8_t cf1[8] = { 0x21, 1, 2, 3, 4, 5, 6, 7 };
    CHECK(isotp_rx_frame(&rx, cf1, 8, 0, fc, &fcl) == -HAL_EBADMSG);
    /* truncated: SF says 5 bytes, DLC 3; FF with DLC 5; CF too short */
    uint8_t sf[8] = { 0x05, 'L', 'A' };
    CHECK(isotp_rx_frame(&rx, sf, 3, 0, fc, &fcl) == -HAL_EINVAL);
    CHECK(isotp_rx_frame(&rx, ff, 5, 0, fc, &fcl) == -HAL_EINVAL);
    CHECK(isotp_rx_frame(&rx, ff, 8, 0, fc, &fcl) == 0);
    CHECK(isotp_rx_frame(&rx, cf1, 4, 0, fc, &fcl) == -HAL_EINVAL);
    /* SF length 0 and > 7, DLC 0, FF announcing <= 7 bytes, unknown PCI */
    uint8_t sf0[8] = { 0x00 }, sf9[8] = { 0x09 }, ff5[8] = { 0x10, 5 }, bad[8] = { 0x70 };
    CHECK(isotp_rx_frame(&rx, sf0, 8, 0, fc, &fcl) == -HAL_EINVAL);
    CHECK(isotp_rx_frame(&rx, sf9, 8, 0, fc, &fcl) == -HAL_EINVAL);
    CHECK(isotp_rx_frame(&rx, sf0, 0, 0, fc, &fcl) == -HAL_EINVAL);
    CHECK(isotp_rx_frame(&rx, ff5, 8, 0, fc, &fcl) == -HAL_EINVAL);
    CHECK(isotp_rx_frame(&rx, bad, 8, 0, fc, &fcl) == -HAL_EINVAL);
    /* overflow: FF of 4000 bytes -> FC overflow */
    uint8_t ffbig[8] = { 0x1F, 0xA0, 0, 0, 0, 0, 0, 0 };
    CHECK(isotp_rx_frame(&rx, ffbig, 8, 0, fc, &fcl) == -HAL_EMSGSIZE);
    CHECK(fcl == 8 && fc[0] == 0x32);
    /* timeout: FF then nothing for N_Cr */
    CHECK(isotp_rx_frame(&rx, ff, 8, 1000, fc, &fcl) == 0);
    CHECK(isotp_rx_poll(&rx, 1000 + ISOTP_N_CR_US) == 0);
    CHECK(isotp_rx_poll(&rx, 1001 + ISOTP_N_CR_US) == -HAL_ETIMEDOUT);
    CHECK(isotp_rx_poll(&rx, 2001 + ISOTP_N_CR_US) == 0);
    /* a new SF while a message is in progress: the old one is reported aborted */
    CHECK(isotp_rx_frame(&rx, ff, 8, 0, fc, &fcl) == 0);
    uint8_t sf_ok[8] = { 0x06, 'L', 'A', 'N', 'D', '(', ')' };
    CHECK(isotp_rx_frame(&rx, sf_ok, 7, 0, fc, &fcl) == -HAL_EBUSY);
    CHECK(rx.got == 6 && !memcmp(rx.buf, "LAND()", 6));
    /* transmitter: peer overflow aborts */
    isotp_tx_t tx;
    memset(&tx, 0, sizeof tx);
    uint8_t f[8], dlc;
    CHECK(isotp_tx_start(&tx, msg, 100, f, &dlc) == 0 && f[0] == 0x10 && f[1] == 100);
    CHECK(isotp_tx_next(&tx, f, &dlc) == 0); /* waits for FC */
    uint8_t ovf[3] = { 0x32, 0, 0 };
    CHECK(isotp_tx_on_fc(&tx, ovf, 3) == -HAL_EMSGSIZE && !tx.active);
    CHECK(isotp_tx_start(&tx, msg, 0, f, &dlc) == -HAL_EINVAL);
}

static fc_envelope_t env(void)
{
    fc_params_t p;
    fc_params_default(&p);
    return p.env;
}

static int parse(const char *s, fc_cmd_t *out, fc_fcl_error_t *err)
{
    fc_envelope_t e = env();
    return fc_fcl_parse(s, strlen(s), &e, out, 8, err);
}

static void test_fcl(void)
{
    fc_cmd_t c[8];
    fc_fcl_error_t err;
    CHECK(parse("FLY-TO-POINT(10, -2.5, 7.25, 3, 1)", c, &err) == 1 && err.code == FC_FCL_OK);
    CHECK(c[0].kind == FC_CMD_FLY_TO && c[0].x_m == FX_Q16(10.0) && c[0].y_m == FX_Q16(-2.5));
    CHECK(c[0].z_m == FX_Q16(7.25) && c[0].v_mps == FX_Q16(3.0) && c[0].p_m == FX_Q16(1.0));
    CHECK(parse("  fly-to-point( 1 ,2,3 ,4, .5 ) ; land ( )\n# comment\nLAND()  # again\n", c, &err) == 3);
    CHECK(c[1].kind == FC_CMD_LAND && c[2].kind == FC_CMD_LAND && c[0].p_m == FX_Q16(0.5));
    CHECK(fabs(q2d(c[0].x_m) - 1.0) < 1e-9);
    struct { const char *text; uint8_t code; } bad[] = {
        { "FLY-TO-POINT(1,2,3,4,1", FC_FCL_SYNTAX },
        { "FLY-TO-POINT 1,2,3,4,1)", FC_FCL_SYNTAX },
        { "FLY-TO-POINT(1 2,3,4,1)", FC_FCL_SYNTAX },
        { "FLY-TO-POINT(1,2,3,4,1) x", FC_FCL_SYNTAX },
        { "FLY-TO-POINT(1,2,,4,1)", FC_FCL_NOT_NUMBER },
        { "FLY-TO-POINT(NaN,2,3,4,1)", FC_FCL_NOT_NUMBER },
        { "FLY-TO-POINT(1,inf,3,4,1)", FC_FCL_NOT_NUMBER },
        { "FLY-TO-POINT(1,2,1e3,4,1)", FC_FCL_NOT_NUMBER },
        { "FLY-TO-POINT(1,2,-,4,1)", FC_FCL_NOT_NUMBER },
        { "FLY-TO-POINT(99999999999999999999,2,3,4,1)", FC_FCL_RANGE },
        { "FLY-TO-POINT(40000,2,3,4,1)", FC_FCL_RANGE },
        { "FLY-TO-POINT(6000,2,3,4,1)", FC_FCL_ENVELOPE },
        { "FLY-TO-POINT(1,2,3,0,1)", FC_FCL_ENVELOPE },
        { "FLY-TO-POINT(1,2,3,40,1)", FC_FCL_ENVELOPE },
        { "FLY-TO-POINT(1,2,3000,4,1)", FC_FCL_ENVELOPE },
        { "FLY-TO-POINT(0,0,-5,2,1)", FC_FCL_ENVELOPE },      /* below the take-off ground */
        { "FLY-TO-POINT(1,2,3,4,0.01)", FC_FCL_ENVELOPE },
        { "FLY-TO-POINT(1,2,3,4)", FC_FCL_ARITY },
        { "FLY-TO-POINT(1,2,3,4,5,6)", FC_FCL_ARITY },
        { "LAND(1)", FC_FCL_ARITY },
        { "TAKEOFF(5)", FC_FCL_UNKNOWN },
        { "SELF-DESTRUCT()", FC_FCL_UNKNOWN },
        { "FLY-TO-POINT-AND-BEYOND-THE-MOON(1)", FC_FCL_UNKNOWN },
        { "(1,2)", FC_FCL_SYNTAX },
        { "", FC_FCL_EMPTY },
        { " # only a comment\n", FC_FCL_EMPTY },
        { "LAND();LAND();LAND();LAND();LAND();LAND();LAND();LAND();LAND()", FC_FCL_TOO_MANY },
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        int rc = parse(bad[i].text, c, &err);
        if (err.code != bad[i].code) printf("  '%s' -> %u (want %u)\n", bad[i].text, err.code, bad[i].code);
        /* the reason is a protocol code; the return an errno */
        CHECK(rc == -HAL_EINVAL && err.code == bad[i].code);
    }
    CHECK(parse("LAND() junk", c, &err) == -HAL_EINVAL && err.code == FC_FCL_SYNTAX && err.offset == 7);
    /* a NUL inside the text is junk, not an end */
    fc_envelope_t e = env();
    CHECK(fc_fcl_parse("LAND()\0LAND()", 13, &e, c, 8, &err) == -HAL_EINVAL && err.code == FC_FCL_SYNTAX);
}

/* ---- app: bad input gets an error frame and no state change ---------------- */

static hal_can_frame_t sent[256];
static int n_sent;
static int cap(void *ctx, const hal_can_frame_t *f) { (void)ctx; if (n_sent < 256) sent[n_sent++] = *f; return 0; }
static const hal_ops_t k_ops = { .can_send = cap };

static int count_event(int ev, int code)
{
    int n = 0;
    for (int i = 0; i < n_sent; i++)
        if (sent[i].id == FC_ID_EVENT && sent[i].data[0] == ev && (code < 0 || sent[i].data[1] == code)) n++;
    return n;
}

static void send_text(fc_app_t *app, const char *text, uint64_t now)
{
    isotp_tx_t tx;
    memset(&tx, 0, sizeof tx);
    hal_can_frame_t f = { .id = FC_ID_ISOTP_REQ };
    isotp_tx_start(&tx, (const uint8_t *)text, (uint16_t)strlen(text), f.data, &f.dlc);
    fc_app_rx(app, &f, now);
    uint8_t cts[3] = { 0x30, 0, 0 };
    if (tx.active) isotp_tx_on_fc(&tx, cts, 3);
    while (isotp_tx_next(&tx, f.data, &f.dlc) == 1) fc_app_rx(app, &f, now);
}

static void feed_sensors(fc_app_t *app, uint64_t now, double z)
{
    hal_can_frame_t f;
    memset(&f, 0, sizeof f);
    struct hil_dbc_heli_pos_t p = { .x = 0, .y = 0, .z = (int32_t)(z * 100), .valid = 1 };
    f.id = HAL_CAN_EFF_FLAG | HIL_DBC_HELI_POS_FRAME_ID; f.dlc = 8; hil_dbc_heli_pos_pack(f.data, &p, 8);
    fc_app_rx(app, &f, now);
    struct hil_dbc_heli_vel_t v = { .valid = 1 };
    f.id = HAL_CAN_EFF_FLAG | HIL_DBC_HELI_VEL_FRAME_ID; f.dlc = 7; hil_dbc_heli_vel_pack(f.data, &v, 7);
    fc_app_rx(app, &f, now);
    struct hil_dbc_heli_att_t a = { .valid = 1 };
    f.id = HAL_CAN_EFF_FLAG | HIL_DBC_HELI_ATT_FRAME_ID; f.dlc = 7; hil_dbc_heli_att_pack(f.data, &a, 7);
    fc_app_rx(app, &f, now);
    struct hil_dbc_heli_rate_t r = { .valid = 1, .gear_contact = z < 1 };
    f.id = HAL_CAN_EFF_FLAG | HIL_DBC_HELI_RATE_FRAME_ID; f.dlc = 7; hil_dbc_heli_rate_pack(f.data, &r, 7);
    fc_app_rx(app, &f, now);
    struct hil_dbc_heli_agl_t g = { .agl = (uint16_t)(z * 100), .valid = 1 };
    f.id = HAL_CAN_EFF_FLAG | HIL_DBC_HELI_AGL_FRAME_ID; f.dlc = 3; hil_dbc_heli_agl_pack(f.data, &g, 3);
    fc_app_rx(app, &f, now);
}

static bool ok_state = true;

static void test_app(void)
{
    static fc_app_t app;
    CHECK(fc_app_init(&app, &k_ops, NULL) == 0);
    uint64_t now = 0;
    feed_sensors(&app, now, 0.5);
    fc_app_step(&app, now);
    CHECK(app.mode == FC_MODE_IDLE);
    /* bad commands in IDLE: rejected, nothing queued, mode unchanged */
    const char *bad[] = { "FLY-TO-POINT(1,2,NaN,4,1)", "HOVER()", "FLY-TO-POINT(1e9,0,5,2,1)",
                          "FLY-TO-POINT(1,2,3", "FLY-TO-POINT(100000000000,0,5,2,1)" };
    n_sent = 0;
    for (int i = 0; i < 5; i++) send_text(&app, bad[i], now);
    CHECK(count_event(FC_EV_REJECTED, -1) == 5);
    CHECK(count_event(FC_EV_REJECTED, FC_FCL_NOT_NUMBER) == 2);
    CHECK(count_event(FC_EV_REJECTED, FC_FCL_UNKNOWN) == 1);
    CHECK(count_event(FC_EV_REJECTED, FC_FCL_SYNTAX) == 1);
    CHECK(count_event(FC_EV_REJECTED, FC_FCL_RANGE) == 1);
    CHECK(count_event(FC_EV_MODE, -1) == 0);
    CHECK(app.q_count == 0 && app.mode == FC_MODE_IDLE && app.rejected == 5);
    /* below the ground (issue 16 item 5): refused as outside the envelope, and
     * the rest of a text with it is not queued either */
    n_sent = 0;
    uint16_t seq0 = app.next_seq, acc0 = app.accepted;
    send_text(&app, "FLY-TO-POINT(0,0,-5,2,1)", now);
    send_text(&app, "FLY-TO-POINT(0,0,5,2,1); FLY-TO-POINT(3,0,-0.01,2,1)", now);
    CHECK(count_event(FC_EV_REJECTED, FC_FCL_ENVELOPE) == 2 && count_event(FC_EV_ACCEPTED, -1) == 0);
    CHECK(count_event(FC_EV_MODE, -1) == 0);
    CHECK(app.q_count == 0 && app.mode == FC_MODE_IDLE && app.rejected == 7 && app.accepted == acc0 &&
          app.next_seq == seq0 && app.last_reject_code == FC_FCL_ENVELOPE);
    {
        fc_cmd_t c[2];
        fc_fcl_error_t err;
        CHECK(fc_fcl_parse("FLY-TO-POINT(3,0,0,2,1)", 23, &app.prm.env, c, 2, &err) == 1); /* on the ground: ok */
    }
    /* a good command: accepted, take-off */
    n_sent = 0;
    send_text(&app, "FLY-TO-POINT(0, 0, 10, 2, 1)", now);
    CHECK(count_event(FC_EV_ACCEPTED, -1) == 1 && app.q_count == 1);
    now += 10000;
    feed_sensors(&app, now, 0.5);
    fc_app_step(&app, now);
    CHECK(app.mode == FC_MODE_TAKEOFF && app.has_cur && app.cur.seq == 1);
    now += 10000;
    feed_sensors(&app, now, 3.0);
    fc_app_step(&app, now);
    CHECK(app.mode == FC_MODE_FLY);
    /* while flying: bad FCL and bad ISO-TP are rejected, the command continues */
    fc_cmd_t before = app.cur;
    n_sent = 0;
    send_text(&app, "FLY-TO-POINT(0,0,10,99,1)", now);
    hal_can_frame_t f = { .id = FC_ID_ISOTP_REQ, .dlc = 8, .data = { 0x10, 30, 'F', 'L', 'Y', '-', 'T', 'O' } };
    fc_app_rx(&app, &f, now);
    hal_can_frame_t cf = { .id = FC_ID_ISOTP_REQ, .dlc = 8, .data = { 0x23, '-', 'P', 'O', 'I', 'N', 'T', '(' } };
    fc_app_rx(&app, &cf, now);   /* out of order */
    fc_app_rx(&app, &cf, now);   /* CF without FF */
    hal_can_frame_t tr = { .id = FC_ID_ISOTP_REQ, .dlc = 2, .data = { 0x06, 'L' } };
    fc_app_rx(&app, &tr, now);   /* truncated SF */
    fc_app_rx(&app, &f, now);    /* FF, then silence: N_Cr timeout */
    now += 10000;
    feed_sensors(&app, now, 5.0);
    fc_app_step(&app, now);
    now += ISOTP_N_CR_US + 10000;
    feed_sensors(&app, now, 5.0);
    fc_app_step(&app, now);
    CHECK(count_event(FC_EV_REJECTED, FC_FCL_ENVELOPE) == 1);
    CHECK(count_event(FC_EV_REJECTED, FC_FCL_ISOTP_SEQ) == 2);
    CHECK(count_event(FC_EV_REJECTED, FC_FCL_ISOTP_MALFORMED) == 1);
    CHECK(count_event(FC_EV_REJECTED, FC_FCL_ISOTP_TIMEOUT) == 1);
    CHECK(count_event(FC_EV_MODE, -1) == 0);
    CHECK(app.mode == FC_MODE_FLY && app.has_cur && app.cur.seq == before.seq && app.cur.z_m == before.z_m);
    CHECK(app.q_count == 0);
    /* every output inside its envelope */
    CHECK(app.act.f_main_n >= 0 && app.act.f_main_n <= app.prm.f_main_max_n);
    CHECK(fx_abs_sat_q16_16(app.act.tilt_x_rad) <= app.prm.tilt_max_rad);
    CHECK(fx_abs_sat_q16_16(app.act.tilt_y_rad) <= app.prm.tilt_max_rad);
    CHECK(fx_abs_sat_q16_16(app.act.f_tail_n) <= app.prm.f_tail_max_n);
    /* sensor loss: no sensor frames for > 100 ms -> sensor hover, then land */
    n_sent = 0;
    now += 200000;
    fc_app_step(&app, now);
    CHECK(app.mode == FC_MODE_SENSOR_HOVER && count_event(FC_EV_MODE, -1) == 1);
    now += app.prm.sensor_hover_us + 10000;
    fc_app_step(&app, now);
    CHECK(app.mode == FC_MODE_SENSOR_LAND);
    /* commands are refused during the emergency */
    n_sent = 0;
    send_text(&app, "FLY-TO-POINT(0,0,10,2,1)", now);
    CHECK(count_event(FC_EV_REJECTED, FC_FCL_BUSY) == 1 && app.q_count == 0);
}

/* ---- fuzz: random and mutated input never breaks an invariant ------------ */

static uint64_t rng = 0x9E3779B97F4A7C15ull;
static uint32_t rnd(void)
{
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return (uint32_t)(rng >> 11);
}

static void test_fuzz(void)
{
    fc_envelope_t e = env();
    static const char *seeds[] = { "FLY-TO-POINT(10, -2.5, 7.25, 3, 1)", "LAND()",
                                   "fly-to-point(1,2,3,4,.5);land()", "FLY-TO-POINT(0,0,5,2,1)\nLAND()" };
    static const char alphabet[] = "FLY-TOPINTAD(),.;#\n 0123456789+-eENaIf\t";
    int accepted = 0, bad_accept = 0, bad_rc = 0;
    for (int it = 0; it < 200000; it++) {
        char buf[96];
        const char *sd = seeds[rnd() % 4];
        size_t n = strlen(sd);
        memcpy(buf, sd, n);
        for (int k = (int)(rnd() % 4); k >= 0; k--) {
            size_t at = n ? rnd() % n : 0;
            switch (rnd() % 3) {
            case 0: buf[at] = alphabet[rnd() % (sizeof alphabet - 1)]; break;          /* replace */
            case 1: if (n < sizeof buf - 1) { memmove(buf + at + 1, buf + at, n - at); buf[at] = alphabet[rnd() % (sizeof alphabet - 1)]; n++; } break;
            default: if (n > 1) { memmove(buf + at, buf + at + 1, n - at - 1); n--; } break; /* delete */
            }
        }
        fc_cmd_t c[8];
        fc_fcl_error_t err;
        int rc = fc_fcl_parse(buf, n, &e, c, 8, &err);
        if ((rc < 0 && (rc != -HAL_EINVAL || err.code == FC_FCL_OK || err.code > FC_FCL_BUSY)) || rc == 0 ||
            rc > 8 || err.offset > n || (rc > 0 && err.code != FC_FCL_OK))
            bad_rc++;
        for (int i = 0; i < rc; i++) {
            accepted++;
            if (c[i].kind == FC_CMD_FLY_TO &&
                (c[i].z_m > e.z_max_m || c[i].z_m < e.z_min_m || c[i].v_mps < e.v_min_mps ||
                 c[i].v_mps > e.v_max_mps || c[i].p_m < e.p_min_m || c[i].x_m > e.xy_max_m ||
                 c[i].x_m < -e.xy_max_m || c[i].y_m > e.xy_max_m || c[i].y_m < -e.xy_max_m))
                bad_accept++;
        }
    }
    printf("fuzz: 200000 mutated texts, %d commands accepted\n", accepted);
    CHECK(bad_rc == 0);
    CHECK(bad_accept == 0);  /* whatever is accepted is inside the envelope */
    CHECK(accepted > 1000);  /* the mutations do reach the accepting paths */

    /* random ISO-TP frames into the app: state stays consistent, outputs in envelope */
    static fc_app_t app;
    fc_app_init(&app, &k_ops, NULL);
    uint64_t now = 0;
    for (int it = 0; it < 100000; it++) {
        hal_can_frame_t f = { .id = FC_ID_ISOTP_REQ, .dlc = (uint8_t)(rnd() % 9) };
        for (int k = 0; k < 8; k++) f.data[k] = (uint8_t)rnd();
        f.data[0] = (uint8_t)((f.data[0] & 0x0F) | ((rnd() % 4) << 4)); /* mostly valid PCIs */
        n_sent = 0;
        fc_app_rx(&app, &f, now);
        if (it % 50 == 0) {
            feed_sensors(&app, now, 0.5);
            fc_app_step(&app, now);
            now += 10000;
        }
        if (app.isotp.got > app.isotp.len || app.isotp.len > FC_ISOTP_MAX_LEN || app.q_count > FC_QUEUE_LEN) { ok_state = false; break; }
        if (app.act.f_main_n < 0 || app.act.f_main_n > app.prm.f_main_max_n) { ok_state = false; break; }
    }
    CHECK(ok_state);
    printf("fuzz: 100000 random ISO-TP frames, %u rejected, %u accepted, mode %u\n", app.rejected, app.accepted, app.mode);
}

int main(void)
{
    test_fx();
    test_isotp();
    test_fcl();
    test_app();
    test_fuzz();
    return check_summary("test_fc_codecs");
}
