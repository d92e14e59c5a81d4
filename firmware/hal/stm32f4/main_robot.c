/*
 * main_robot.c - robot_ctrl on the STM32F407 board (Cortex-M4F: the app's
 * float runs on its FPU), processor-in-the-loop: the unchanged rc_
 * application; the joints' TMCL/process data, the grip frames and the RCL
 * ISO-TP frames are CAN frames on the plant's bus already, so the board only
 * feeds received frames in and steps every 10 ms on SysTick time. Its
 * configuration is compiled in (robot_config.c, generated from the cell's
 * parameter file).
 */
#include <stdint.h>

#include "board.h"
#include "rc_app.h"
#include "robot_config.h"

#define STEP_US 10000u

int main(void);

static board_t g_board;
static rc_app_t g_app;

static int op_can_send(void *ctx, const hal_can_frame_t *f)
{
    return bxcan_send(&((board_t *)ctx)->can, f);
}

static void op_watchdog_kick(void *ctx)
{
    (void)ctx;
    board_watchdog_kick();
}

static const hal_ops_t g_ops = {
    .can_send = op_can_send,
    .watchdog_kick = op_watchdog_kick,
};

int main(void)
{
    (void)board_init(&g_board, NULL, 0); /* every frame: the app filters */
    rc_config_t cfg = rc_board_config;
    cfg.period_us = STEP_US;
    if (rc_app_init(&g_app, &g_ops, &g_board, &cfg) != 0) {
        for (;;) {
            board_wait_for_interrupt(); /* the watchdog resets us */
        }
    }
    uint64_t t0 = board_time_us(), next = t0;
    for (;;) {
        hal_can_frame_t f;
        uint64_t now = board_time_us();
        while (bxcan_recv(&g_board.can, &f) == 1) {
            rc_app_rx(&g_app, &f, now - t0);
        }
        (void)bxcan_poll(&g_board.can, (uint32_t)now);
        if (now >= next) {
            rc_app_step(&g_app, now - t0);
            board_watchdog_kick(); /* the application does not kick itself */
            next += STEP_US;
            if (now > next + 100000u) {
                next = now + STEP_US;
            }
            continue;
        }
        board_wait_for_interrupt();
    }
}
