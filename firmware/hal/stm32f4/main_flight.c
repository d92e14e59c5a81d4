/*
 * main_flight.c - flight_ctrl on the STM32F407 board, processor-in-the-loop:
 * the unchanged fc_ application; its sensors (HELI_POS/VEL/ATT/RATE/AGL)
 * and actuator frame (HELI_ACT) are CAN frames on the plant's bus already,
 * so the board feeds received frames in and steps every 10 ms (on the
 * sensor frames' arrival, see main()). The application's parameters are factory values (it uses
 * no nvm).
 */
#include <stdint.h>

#include "board.h"
#include "fc_app.h"

#define STEP_US 10000u
#define QUIET_US 300u                /* > 2 frame times at 1 Mbit/s */
#define FIRST_FRAME_WAIT_US 100000u
#define HELD_MAX 32u                 /* frames held for one step (the driver's ring size) */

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
    /* The step runs when a period's frames have arrived (the plant hands a
     * 10 ms step's sensor frames together, back to back on the wire) and the
     * bus has then been quiet for QUIET_US; the frames reach the application
     * at the step with its time, which advances in whole periods (as the sim
     * runtime does on SIM_TICK). Without frames: on the own clock half a
     * period late, or 100 ms after boot. */
    static hal_can_frame_t held[HELD_MAX];
    uint32_t n_held = 0;
    uint64_t boot_us = board_time_us(), next = boot_us, last_rx_us = boot_us;
    uint64_t app_us = 0, last_step_us = boot_us;
    bool stepped = false;
    for (;;) {
        hal_can_frame_t f;
        uint64_t now = board_time_us();
        while (n_held < HELD_MAX && bxcan_recv(&g_board.can, &f) == 1) {
            held[n_held++] = f;
            last_rx_us = now;
        }
        (void)bxcan_poll(&g_board.can, (uint32_t)now);
        bool burst = n_held > 0u && now - last_rx_us >= QUIET_US && now + STEP_US / 2u >= next;
        bool clock = stepped ? now >= next + STEP_US / 2u : now - boot_us >= FIRST_FRAME_WAIT_US;
        if (burst || clock || n_held == HELD_MAX) {
            if (stepped) {
                uint64_t periods = (now - last_step_us + STEP_US / 2u) / STEP_US;
                app_us += STEP_US * (periods > 0u ? periods : 1u);
            }
            stepped = true;
            last_step_us = now;
            for (uint32_t i = 0; i < n_held; i++) {
                fc_app_rx(&g_app, &held[i], app_us);
            }
            n_held = 0;
            fc_app_step(&g_app, app_us);
            board_watchdog_kick(); /* the application does not kick itself */
            next = burst ? now + STEP_US : now + STEP_US / 2u;
            continue;
        }
        board_wait_for_interrupt(); /* CAN RX or SysTick */
    }
}
