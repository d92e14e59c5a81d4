/*
 * board.h - STM32F407 board services shared by the node mains: clocks,
 * SysTick time base, independent watchdog, CAN1 pins and interrupts, and
 * the hal_ops_t table (CAN over bxCAN, nvm over flash sectors 1-2).
 *
 * Board: STM32F4-Discovery-like (8 MHz HSE; HSI fallback), CAN1 on PD0
 * (RX) / PD1 (TX), AF9, to a 3.3 V transceiver (e.g. SN65HVD230).
 */
#ifndef BOARD_H
#define BOARD_H

#include <stdbool.h>
#include <stdint.h>

#include "bxcan.h"
#include "flash_nvm.h"
#include "hal.h"

#define BOARD_SYSCLK_HZ 168000000u
#define BOARD_PCLK1_HZ 42000000u
#define BOARD_CAN_BITRATE_BPS 1000000u
#define BOARD_WATCHDOG_MS 1000u /* above a 16 KiB sector erase (max 500 ms) */

typedef struct board {
    bxcan_t can;
    flash_nvm_t nvm;
    bool hse_ok;          /* false: running from HSI (crystal did not start) */
    const bxcan_filter_t *filters;
    uint32_t n_filters;
    uint32_t can_bitrate_bps;
    bool reset_by_watchdog;
    hal_ops_t ops;
} board_t;

/** Clocks (168 MHz PLL), SysTick at 1 kHz, watchdog, CAN1 with filters,
 *  flash nvm, interrupts on. 0 or a negative errno (CAN init failed: the
 *  caller decides; the watchdog is running either way). */
int board_init(board_t *b, const bxcan_filter_t *filters, uint32_t n_filters);

/** Re-initialise CAN1 at another bit rate (same filters). 0, -EINVAL (no
 *  exact timing at 42 MHz), -ETIMEDOUT. */
int board_can_set_bitrate(board_t *b, uint32_t bitrate_bps);

/** Microseconds since board_init (monotonic, wraps after ~584000 years). */
uint64_t board_time_us(void);
/** Sleep until the next interrupt. */
void board_wait_for_interrupt(void);
void board_watchdog_kick(void);
/** The board id straps PE2..PE0 (pull-downs: 0 when open), read once at boot. */
uint32_t board_id_strap(void);

/* IWDG helpers on a register block (host tests can hand a fake). */
void iwdg_start(iwdg_regs_t *r, uint32_t timeout_ms);
void iwdg_kick(iwdg_regs_t *r);

#endif /* BOARD_H */
