/*
 * main_joint.c - flight_ctrl on the STM32F407 board (placeholder until the
 * flight application lands: board bring-up, heartbeat 0x700+n, watchdog).
 */
#include <stdint.h>

#include "board.h"

#ifndef FLIGHT_NODE_ID
#define FLIGHT_NODE_ID 0x20u
#endif

int main(void);

static board_t g_board;

int main(void)
{
    (void)board_init(&g_board, NULL, 0);
    uint64_t next_hb_us = 0;
    for (;;) {
        hal_can_frame_t f;
        while (bxcan_recv(&g_board.can, &f) == 1) {
        }
        uint64_t now = board_time_us();
        (void)bxcan_poll(&g_board.can, (uint32_t)now);
        if (now >= next_hb_us) {
            hal_can_frame_t hb = {.id = 0x700u + FLIGHT_NODE_ID, .dlc = 1, .data = {0x05}};
            (void)bxcan_send(&g_board.can, &hb);
            next_hb_us = now + 1000000u;
        }
        board_watchdog_kick();
        board_wait_for_interrupt();
    }
}
