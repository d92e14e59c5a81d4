/*
 * fx_ramp.h - TMCL linear ramp generator (AP 2/4/11/13/146) and the
 * position-end test (AP 7, AP 10).
 *
 * Units: velocity state in milli-rpm (mrpm), acceleration in rpm/s, time in
 * us. The position reference is kept in "pu" = 1/(ticks_per_rev ... ) steps:
 * 1 mrpm for 1 us moves 1 pu, so pu per encoder tick = 60e9/ticks_per_rev
 * (15,000,000 at 4000 ticks/rev) and integration is exact.
 *
 * Position ramp (v-ramp mode): trapezoid towards the target. Position is
 * integrated trapezoidally ((v0 + v1)/2 * dt); each step accelerates by at
 * most a*dt, never exceeds vmax, and never exceeds the highest end-of-step
 * speed from which a stop at deceleration a still reaches the target
 * exactly; it snaps to the target when the step would reach or pass it.
 */
#ifndef FX_RAMP_H
#define FX_RAMP_H

#include <stdbool.h>
#include <stdint.h>

typedef struct fx_ramp {
    int64_t v_mrpm;   /* ramp velocity (AP 13 = v_mrpm/1000, truncated) */
    int64_t pos_pu;   /* position reference (position ramp only) */
    int64_t pu_per_tick;
} fx_ramp_t;

/** ticks_per_rev (AP 250, 4000 on the youBot), clipped to >= 16. */
void fx_ramp_init(fx_ramp_t *r, int32_t ticks_per_rev);
/** Restart from a velocity (rpm) and position (ticks): no jump on a mode
 *  change. */
void fx_ramp_reset(fx_ramp_t *r, int32_t v_rpm, int32_t pos_ticks);

/** Velocity ramp: move towards clip(v_target, +-vmax) by at most
 *  acc*dt. Returns the ramp velocity in rpm (toward zero). */
int32_t fx_ramp_vel_step(fx_ramp_t *r, int32_t v_target_rpm, int32_t vmax_rpm,
                         int32_t acc_rpm_s, int32_t dt_us);

/** Position ramp: one step towards target_ticks. Returns the ramp velocity
 *  in rpm; fx_ramp_pos_ticks() gives the reference position. */
int32_t fx_ramp_pos_step(fx_ramp_t *r, int32_t target_ticks, int32_t vmax_rpm,
                         int32_t acc_rpm_s, int32_t dt_us);

/** Reference position in ticks (rounded to nearest). */
int32_t fx_ramp_pos_ticks(const fx_ramp_t *r);
int32_t fx_ramp_vel_rpm(const fx_ramp_t *r);
/** True when the position ramp has arrived (reference == target, v == 0). */
bool fx_ramp_pos_done(const fx_ramp_t *r, int32_t target_ticks);

/** Position-end flag (status bit 14): |pos - target| <= window (AP 10) and
 *  |v| <= vmax_end (AP 7). */
bool fx_pos_end(int32_t pos_ticks, int32_t target_ticks, int32_t window_ticks,
                int32_t v_rpm, int32_t vmax_end_rpm);

#endif /* FX_RAMP_H */
