/*
 * main_flight.c - flight_ctrl on the STM32F407 board, processor-in-the-loop:
 * the unchanged fc_ application; its sensors (HELI_POS/VEL/ATT/RATE/AGL)
 * and actuator frame (HELI_ACT) are CAN frames on the plant's bus already,
 * so the board only feeds received frames in and steps every 10 ms on
 * SysTick time. The application's parameters are factory values (it uses
 * no nvm).
 */
#include <stdint.h>

#include "board.h"
#include "fc_app.h"

#define STEP_US 10000u

int main(void);

static board_t g_board;
static fc_app_t g_app;

static int op_can_send(void *ctx, const hal_can_frame_t *f)
{
    return bxcan_send(&((board_t *)ctx)->can, f);
}

static int op_nvm_read(void *ctx, uint32_t off, void *buf, uint32_t len)
{
    return flash_nvm_read(&((board_t *)ctx)->nvm, off, buf, len);
}

static int op_nvm_write(void *ctx, uint32_t off, const void *buf, uint32_t len)
{
    return flash_nvm_write(&((board_t *)ctx)->nvm, off, buf, len);
}

static uint32_t op_nvm_size(void *ctx)
{
    return flash_nvm_size(&((board_t *)ctx)->nvm);
}

static void op_watchdog_kick(void *ctx)
{
    (void)ctx;
    board_watchdog_kick();
}

static const hal_ops_t g_ops = {
    .can_send = op_can_send,
    .nvm_read = op_nvm_read,
    .nvm_write = op_nvm_write,
    .nvm_size = op_nvm_size,
    .watchdog_kick = op_watchdog_kick,
};

int main(void)
{
    (void)board_init(&g_board, NULL, 0); /* every frame: the app filters */
    if (fc_app_init(&g_app, &g_ops, &g_board) != 0) {
        for (;;) {
            board_wait_for_interrupt(); /* the watchdog resets us */
        }
    }
    uint64_t t0 = board_time_us(), next = t0;
    for (;;) {
        hal_can_frame_t f;
        uint64_t now = board_time_us();
        while (bxcan_recv(&g_board.can, &f) == 1) {
            fc_app_rx(&g_app, &f, now - t0);
        }
        (void)bxcan_poll(&g_board.can, (uint32_t)now);
        if (now >= next) {
            fc_app_step(&g_app, now - t0);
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
