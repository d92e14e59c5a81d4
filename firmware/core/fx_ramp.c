/* fx_ramp.c - linear ramp generator; see fx_ramp.h. */
#include "fx_ramp.h"

#include "fx.h"

#define FX_RAMP_VMAX_MRPM ((int64_t)200000 * 1000) /* TMCL velocity range */

void fx_ramp_init(fx_ramp_t *r, int32_t ticks_per_rev)
{
    r->v_mrpm = 0;
    r->pos_pu = 0;
    /* >= 16 ticks/rev keeps +-2^31 ticks in pu inside int64 */
    r->pu_per_tick = (int64_t)60000000000 / (ticks_per_rev >= 16 ? ticks_per_rev : 16);
}

void fx_ramp_reset(fx_ramp_t *r, int32_t v_rpm, int32_t pos_ticks)
{
    r->v_mrpm = fx_clip_i64((int64_t)v_rpm * 1000, -FX_RAMP_VMAX_MRPM, FX_RAMP_VMAX_MRPM);
    r->pos_pu = (int64_t)pos_ticks * r->pu_per_tick;
}

static int64_t dv_step(int32_t acc_rpm_s, int32_t dt_us)
{
    /* rpm/s * us = 1e-6 rpm = 1e-3 mrpm; at least 1 mrpm so a ramp moves. */
    int64_t dv = (int64_t)(acc_rpm_s < 0 ? 0 : acc_rpm_s) * (dt_us < 0 ? 0 : dt_us) / 1000;
    /* at least 1 mrpm so a ramp moves; at most twice the velocity range so
     * the braking arithmetic (dv^2) stays inside 64 bit */
    return dv < 1 ? 1 : (dv > 2 * FX_RAMP_VMAX_MRPM ? 2 * FX_RAMP_VMAX_MRPM : dv);
}

int32_t fx_ramp_vel_step(fx_ramp_t *r, int32_t v_target_rpm, int32_t vmax_rpm,
                         int32_t acc_rpm_s, int32_t dt_us)
{
    int64_t vmax = fx_clip_i64((int64_t)fx_abs_sat_i32(vmax_rpm) * 1000, 0, FX_RAMP_VMAX_MRPM);
    int64_t tgt = fx_clip_i64((int64_t)v_target_rpm * 1000, -vmax, vmax);
    int64_t dv = dv_step(acc_rpm_s, dt_us);
    int64_t v0 = r->v_mrpm;
    if (r->v_mrpm < tgt)
        r->v_mrpm = (tgt - r->v_mrpm > dv) ? r->v_mrpm + dv : tgt;
    else if (r->v_mrpm > tgt)
        r->v_mrpm = (r->v_mrpm - tgt > dv) ? r->v_mrpm - dv : tgt;
    /* trapezoidal; kept within the int32 tick range (informational here) */
    int64_t lim = (int64_t)INT32_MAX * r->pu_per_tick;
    int64_t dt = dt_us < 0 ? 0 : (dt_us > 100000000 ? 100000000 : dt_us);
    r->pos_pu = fx_clip_i64(r->pos_pu + (v0 + r->v_mrpm) * dt / 2, -lim, lim);
    return fx_ramp_vel_rpm(r);
}

/* Highest end-of-step speed (mrpm) from which the ramp can still stop at
 * the target: with the position integrated trapezoidally over the step,
 * d' = d - (v0 + v1)/2*dt and v1^2 = 2 a d'  =>
 * v1 = (-a dt + sqrt((a dt)^2 + 8 a (d - v0 dt/2))) / 2, a = acc/1000 mrpm/us. */
static int64_t v_brake_mrpm(int64_t d_pu, int64_t v0, int64_t dt, int32_t acc_rpm_s, int64_t vmax, int64_t dv)
{
    if (acc_rpm_s <= 0) return 0;
    int64_t rem = d_pu - v0 * dt / 2;
    if (rem <= 0) return 0;
    uint64_t vm = (uint64_t)vmax + (uint64_t)dv;
    uint64_t d_cap = vm * vm / (uint64_t)acc_rpm_s * 500u; /* braking distance from vmax */
    if ((uint64_t)rem >= d_cap) return vmax;
    uint64_t r = (uint64_t)rem, acc = (uint64_t)acc_rpm_s;
    uint64_t eight_a_d = (r / 125u) * acc + (r % 125u) * acc / 125u; /* 8*(acc/1000)*rem */
    uint64_t root = fx_isqrt_u64((uint64_t)(dv * dv) + eight_a_d);
    int64_t v1 = ((int64_t)root - dv) / 2;
    return v1 < 0 ? 0 : (v1 < vmax ? v1 : vmax);
}

int32_t fx_ramp_pos_step(fx_ramp_t *r, int32_t target_ticks, int32_t vmax_rpm,
                         int32_t acc_rpm_s, int32_t dt_us)
{
    int64_t dt = dt_us < 0 ? 0 : (dt_us > 100000000 ? 100000000 : dt_us);
    int64_t vmax = fx_clip_i64((int64_t)fx_abs_sat_i32(vmax_rpm) * 1000, 0, FX_RAMP_VMAX_MRPM);
    int64_t tgt = (int64_t)target_ticks * r->pu_per_tick;
    int64_t d = tgt - r->pos_pu;
    int64_t dv = dv_step(acc_rpm_s, dt_us);
    int64_t sgn = d > 0 ? 1 : (d < 0 ? -1 : 0);
    if (sgn == 0) {
        r->v_mrpm = 0;
        return 0;
    }
    /* Work toward +: dd > 0 distance, vv velocity toward the target. */
    int64_t dd = d * sgn, vv = r->v_mrpm * sgn, vn;
    if (vv < 0) {
        vn = vv + dv; /* moving away: turn around at a */
        if (vn > 0) vn = 0;
    } else {
        int64_t vb = v_brake_mrpm(dd, vv, dt, acc_rpm_s, vmax, dv);
        vn = vv + dv < vmax ? vv + dv : vmax; /* speed up by at most a*dt */
        if (vv > vmax) vn = vv - dv > vmax ? vv - dv : vmax; /* vmax lowered */
        if (vb < vn) vn = vb;                 /* brake along the profile */
    }
    int64_t step = (vv + vn) * dt / 2;
    if (step >= dd || (step <= 0 && vn <= 0 && vv >= 0)) {
        r->pos_pu = tgt; /* arrives within this step: snap */
        r->v_mrpm = 0;
        return 0;
    }
    r->pos_pu += step * sgn;
    r->v_mrpm = vn * sgn;
    return fx_ramp_vel_rpm(r);
}

int32_t fx_ramp_pos_ticks(const fx_ramp_t *r)
{
    return fx_sat_i32(fx_div_round_i64(r->pos_pu, r->pu_per_tick));
}

int32_t fx_ramp_vel_rpm(const fx_ramp_t *r)
{
    return fx_sat_i32(r->v_mrpm / 1000);
}

bool fx_ramp_pos_done(const fx_ramp_t *r, int32_t target_ticks)
{
    return r->v_mrpm == 0 && r->pos_pu == (int64_t)target_ticks * r->pu_per_tick;
}

bool fx_pos_end(int32_t pos_ticks, int32_t target_ticks, int32_t window_ticks,
                int32_t v_rpm, int32_t vmax_end_rpm)
{
    int64_t d = (int64_t)pos_ticks - target_ticks;
    if (d < 0) d = -d;
    return d <= window_ticks && fx_abs_sat_i32(v_rpm) <= vmax_end_rpm;
}
