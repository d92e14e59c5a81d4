/* joint_common.c - see joint_common.h. */
#include "joint_common.h"

#define GP69_FACTORY 8 /* 1 Mbit/s */
#define GP69_RATES 9u

void joint_apply_stored_bitrate(board_t *b, jc_t *jc)
{
    static const uint32_t gp69_bps[GP69_RATES] = {0, 10000, 20000, 50000, 100000, 125000, 250000, 500000,
                                                  1000000};
    int32_t gp69 = GP69_FACTORY;
    if (jc_get_gp(jc, JC_BANK_GLOBAL, JC_GP_BITRATE, &gp69) == JC_ST_OK && gp69 >= 1 &&
        gp69 < (int32_t)GP69_RATES && gp69_bps[gp69] != b->can_bitrate_bps) {
        (void)board_can_set_bitrate(b, gp69_bps[gp69]);
    }
}

int joint_op_can_send(void *ctx, const hal_can_frame_t *f)
{
    return bxcan_send(&((board_t *)ctx)->can, f);
}

int joint_op_nvm_read(void *ctx, uint32_t off, void *buf, uint32_t len)
{
    return flash_nvm_read(&((board_t *)ctx)->nvm, off, buf, len);
}

int joint_op_nvm_write(void *ctx, uint32_t off, const void *buf, uint32_t len)
{
    return flash_nvm_write(&((board_t *)ctx)->nvm, off, buf, len);
}

uint32_t joint_op_nvm_size(void *ctx)
{
    return flash_nvm_size(&((board_t *)ctx)->nvm);
}

void joint_op_watchdog_kick(void *ctx)
{
    (void)ctx;
    board_watchdog_kick();
}
