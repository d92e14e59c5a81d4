/*
 * fx_i2t.h - I2t monitor (AP 25-29): a first-order thermal model
 *
 *   sum += I^2*dt - sum*dt/tau        (sum in mA^2*ms; AP 27 = sum/1e6 A^2*ms)
 *
 * so a steady current I settles at I^2*tau. The limit (AP 26) is in
 * (I[mA]/1000)^2 * t[ms]. When AP27 > AP26 the flag (status bit 17) is set
 * (the caller forces PWM 0); AP 28 counts each full second spent over the
 * limit. The flag is sticky; SAP 29 clears it only after cool-down, which we
 * define as AP27 <= AP26. The leak is truncated toward zero (errs hot).
 */
#ifndef FX_I2T_H
#define FX_I2T_H

#include <stdbool.h>
#include <stdint.h>

typedef struct fx_i2t {
    uint64_t sum_mA2ms;
    uint32_t over_us;       /* time over the limit not yet counted */
    uint32_t exceed_count;  /* AP 28 */
    bool flag;              /* status bit 17 */
} fx_i2t_t;

void fx_i2t_reset(fx_i2t_t *s);
/** One step of dt_us with current i_mA; tau_ms (AP 25) >= 1, limit (AP 26). */
void fx_i2t_step(fx_i2t_t *s, int32_t i_mA, int32_t dt_us, int32_t tau_ms,
                 int32_t limit_A2ms);
/** AP 27: sum in A^2*ms (truncated), saturated to int32. */
int32_t fx_i2t_sum_A2ms(const fx_i2t_t *s);
/** SAP 29: clears the flag if cooled down; returns true when cleared. */
bool fx_i2t_clear(fx_i2t_t *s, int32_t limit_A2ms);

#endif /* FX_I2T_H */
