/* fx_pid.c - TMCL integer PID; see fx_pid.h for the rounding/clip choices. */
#include "fx_pid.h"

#include "fx.h"

void fx_pid_reset(fx_pid_t *s)
{
    s->esum = 0;
    s->e_last = 0;
    s->e = 0;
    s->out = 0;
    s->has_last = false;
}

int32_t fx_pid_error_i32(int32_t input, int32_t in_lim, int32_t actual)
{
    int32_t lim = in_lim < 0 ? 0 : in_lim;
    return fx_sub_sat_i32(fx_clip_i32(input, -lim, lim), actual);
}

int32_t fx_pid_step_i32(fx_pid_t *s, const fx_pid_gains_t *g, int32_t e,
                        int32_t out_lim, int32_t i_div)
{
    int64_t lim = out_lim < 0 ? 0 : out_lim;
    /* K in 1..2^24 and ICLIP <= 65535 per mille keep esum_max * I < 2^62. */
    if (i_div <= 0) i_div = 65536;
    if (i_div > (1 << 24)) i_div = 1 << 24;

    int32_t de = s->has_last ? fx_sub_sat_i32(e, s->e_last) : 0;
    int64_t pterm = (int64_t)e * g->p / 256;
    int64_t dterm = (int64_t)de * g->d / 256;

    /* Integrator: clamp the sum so that the I-term stays within ICLIP, and
     * conditional integration: eSUM does not grow in magnitude in a step
     * whose output with the previous eSUM is already at or beyond the limit
     * in the direction of e (it would store a lag that overshoots once the
     * output can follow again). Unwinding (e against eSUM) always runs. */
    if (g->i <= 0) {
        s->esum = 0;
    } else {
        int64_t u0 = pterm + s->esum * g->i / i_div + dterm;
        bool hold = (e > 0 && s->esum >= 0 && u0 >= lim) || (e < 0 && s->esum <= 0 && u0 <= -lim);
        int64_t iclip = g->iclip_pm < 0 ? 0 : (g->iclip_pm > 65535 ? 65535 : g->iclip_pm);
        int64_t esum_max = iclip * lim / 1000 * (int64_t)i_div / g->i;
        s->esum = fx_clip_i64(hold ? s->esum : s->esum + e, -esum_max, esum_max);
    }
    int64_t iterm = s->esum * g->i / i_div;
    int64_t out = fx_clip_i64(pterm + iterm + dterm, -lim, lim);

    s->e_last = e;
    s->e = e;
    s->has_last = true;
    s->out = (int32_t)out;
    return s->out;
}

void fx_pid_gains_blend(fx_pid_gains_t *out, const fx_pid_gains_t *set1,
                        const fx_pid_gains_t *set2, int32_t v, int32_t thr)
{
    out->p = fx_blend_i32(set1->p, set2->p, v, thr);
    out->i = fx_blend_i32(set1->i, set2->i, v, thr);
    out->d = fx_blend_i32(set1->d, set2->d, v, thr);
    out->iclip_pm = fx_blend_i32(set1->iclip_pm, set2->iclip_pm, v, thr);
}

int32_t fx_pid_esum_i32(const fx_pid_t *s)
{
    return fx_sat_i32(s->esum);
}
