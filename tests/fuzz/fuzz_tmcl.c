// fuzz-build: firmware/joint_ctrl/jc.c firmware/joint_ctrl/jc_dispatch.c firmware/joint_ctrl/jc_params.c firmware/joint_ctrl/jc_profile.c firmware/joint_ctrl/jc_tmcl.c firmware/joint_ctrl/jc_store.c firmware/proto/hil_dbc.c firmware/core/fx.c firmware/core/fx_pid.c firmware/core/fx_ramp.c firmware/core/fx_filt.c firmware/core/fx_i2t.c firmware/core/fx_crc.c | -Ifirmware/joint_ctrl -Ifirmware/core -Ifirmware/hal/include -Ifirmware/proto
// fuzz-opts: -max_len=96
/* libFuzzer harness: the joint firmware's frame handling
 * (firmware/joint_ctrl: the pure codec jc_tmcl_decode / jc_pd_decode_in and
 * the whole jc_on_frame path - TMCL requests, PD_IN, host heartbeat - with control
 * steps in between) against a fake HAL with a RAM NVM and a fake sensor.
 * Input: records [id_sel, dlc, data(dlc)]; id_sel picks TMCL / PD_IN /
 * host heartbeat / any id. Properties: no out-of-bounds access or UB; every
 *  frame the app sends is a valid classic frame; the PWM it writes stays in
 * range. */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "jc.h"
#include "jc_tmcl.h"

static uint8_t nvm[4096];
static bool sensed;

static int f_send(void *ctx, const hal_can_frame_t *f)
{
    (void)ctx;
    if (f->dlc > 8)
        __builtin_trap();
    return 0;
}
static int f_nvm_read(void *ctx, uint32_t off, void *buf, uint32_t len)
{
    (void)ctx;
    if (off > sizeof nvm || len > sizeof nvm - off)
        return -HAL_EINVAL;
    memcpy(buf, nvm + off, len);
    return 0;
}
static int f_nvm_write(void *ctx, uint32_t off, const void *buf, uint32_t len)
{
    (void)ctx;
    if (off > sizeof nvm || len > sizeof nvm - off)
        return -HAL_EINVAL;
    memcpy(nvm + off, buf, len);
    return 0;
}
static uint32_t f_nvm_size(void *ctx)
{
    (void)ctx;
    return sizeof nvm;
}
static int32_t enc;
static int f_enc(void *ctx, int32_t *pos, uint8_t *hall)
{
    (void)ctx;
    if (!sensed)
        return -HAL_EAGAIN;
    *pos = enc;
    *hall = 1;
    return 0;
}
static int f_cur(void *ctx, int32_t *i)
{
    (void)ctx;
    *i = 0;
    return 0;
}
static int f_pwm(void *ctx, int32_t pwm, bool en)
{
    (void)ctx;
    (void)en;
    if (pwm > HAL_JOINT_PWM_FULL || pwm < -HAL_JOINT_PWM_FULL)
        __builtin_trap();
    return 0;
}
static int f_sup(void *ctx, int32_t *cv, int32_t *t)
{
    (void)ctx;
    *cv = 2400;
    *t = 250;
    return 0;
}

static const hal_ops_t ops = {
    .can_send = f_send, .nvm_read = f_nvm_read, .nvm_write = f_nvm_write,
    .nvm_size = f_nvm_size, .joint_encoder_read = f_enc, .joint_current_read = f_cur,
    .joint_pwm_write = f_pwm, .joint_supply_read = f_sup,
};

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    /* jc_init costs ~0.4 ms (parameter store): boot each joint once, start every
     * input from a copy of that freshly booted state (no pointers into itself) */
    static jc_t jc, booted[5];
    static bool have[5];
    jc_cfg_t cfg = {.joint = (uint8_t)(1 + (size ? data[0] % 5 : 0))};
    memset(nvm, 0xFF, sizeof nvm);
    if (!have[cfg.joint - 1]) {
        if (jc_init(&booted[cfg.joint - 1], &ops, NULL, &cfg) != 0)
            return 0;
        have[cfg.joint - 1] = true;
        memset(nvm, 0xFF, sizeof nvm);
    }
    jc = booted[cfg.joint - 1];
    uint64_t now = 0;
    size_t i = 1;
    sensed = true;
    enc = 0;
    while (i + 2 <= size) {
        uint8_t sel = data[i], dlc = (uint8_t)(data[i + 1] % 9u);
        i += 2;
        hal_can_frame_t f;
        memset(&f, 0, sizeof f);
        switch (sel & 3u) {
        case 0: f.id = cfg.joint; break;                      /* TMCL request */
        case 1: f.id = JC_ID_PD_IN + cfg.joint; break;        /* process data */
        case 2: f.id = JC_ID_HOST_HB; break;                  /* host heartbeat */
        default: f.id = (uint32_t)(sel >> 2) * 0x21u; break; /* anything else */
        }
        f.dlc = dlc;
        size_t n = size - i < dlc ? size - i : dlc;
        memcpy(f.data, data + i, n);
        i += n;
        jc_tmcl_req_t req;
        jc_pd_in_t pd;
        if (jc_tmcl_decode(&f, &req) == 0 && req.has_checksum != (f.dlc == 8))
            __builtin_trap();
        if (jc_pd_decode_in(&f, &pd) == 0 && f.dlc != 5)
            __builtin_trap();
        jc_on_frame(&jc, &f);
        /* time passes; the sensor sometimes stops (timeouts) */
        sensed = (sel & 0x40u) == 0;
        enc += (int32_t)(int8_t)sel;
        for (int s = 0; s < (sel >> 7) + 1; s++) {
            now += 1000;
            for (int c = 0; c < 20; c++)
                jc_step_current(&jc);
            jc_step_control(&jc, now);
        }
    }
    return 0;
}
