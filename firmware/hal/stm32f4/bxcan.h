/*
 * bxcan.h - STM32F4 bxCAN driver: bit timing, acceptance filters, the three
 * TX mailboxes behind a software queue, RX FIFO 0 drained into a software
 * ring, error state tracking and bus-off recovery.
 *
 * The driver is handed its register block by pointer (the board passes
 * CAN1's address; host tests pass a fake struct) and never spins without a
 * bound: every wait polls at most BXCAN_WAIT_POLLS times and calls
 * dev->hw_poll (NULL on the board; the test's hardware model otherwise),
 * which is also called once inside the filter-init (FINIT) window.
 *
 * Concurrency on the board: bxcan_isr_rx() runs in the CAN1_RX0 interrupt,
 * bxcan_isr_tx() in CAN1_TX; the application side calls bxcan_recv() and
 * bxcan_send() from thread mode. Rings are single-producer single-consumer.
 */
#ifndef BXCAN_H
#define BXCAN_H

#include <stdbool.h>
#include <stdint.h>

#include "hal.h"
#include "stm32f4_regs.h"

#define BXCAN_RX_RING 32u /* power of two */
#define BXCAN_TX_RING 16u /* power of two */
#define BXCAN_MAX_FILTERS 14u /* CAN1's share of the 28 banks */
#define BXCAN_WAIT_POLLS 100000u

typedef enum bxcan_state {
    BXCAN_ERROR_ACTIVE = 0,
    BXCAN_ERROR_WARNING = 1, /* TEC or REC >= 96 */
    BXCAN_ERROR_PASSIVE = 2, /* TEC or REC >= 128 */
    BXCAN_BUS_OFF = 3,       /* TEC > 255: off the bus until recovered */
} bxcan_state_t;

typedef struct bxcan_filter {
    uint32_t id;   /* HAL id, HAL_CAN_EFF_FLAG for 29-bit */
    uint32_t mask; /* HAL id bits that must match (flags included) */
} bxcan_filter_t;

typedef struct bxcan_config {
    uint32_t pclk_hz;        /* APB1 clock feeding the peripheral */
    uint32_t bitrate_bps;    /* e.g. 1000000 */
    bool auto_bus_off_recovery; /* true: hardware ABOM; false: bxcan_poll() restarts */
    uint32_t bus_off_holdoff_us; /* software recovery waits this long after bus-off */
    bool loopback;           /* LBKM + SILM, for bring-up on a bare board */
    const bxcan_filter_t *filters; /* n_filters = 0: accept everything */
    uint32_t n_filters;
} bxcan_config_t;

typedef struct bxcan_stats {
    uint32_t rx_frames;
    uint32_t tx_frames;       /* handed to a mailbox */
    uint32_t rx_overruns;     /* hardware FIFO overruns (FOVR) */
    uint32_t rx_ring_drops;   /* software ring full */
    uint32_t tx_ring_drops;   /* -EAGAIN returned to the caller */
    uint32_t tx_errors;       /* mailbox completed with TERR/ALST and no TXOK */
    uint32_t bus_off_events;
    uint32_t recoveries;
} bxcan_stats_t;

typedef struct bxcan {
    bxcan_regs_t *regs;
    void (*hw_poll)(void *ctx); /* called in every wait loop; NULL on the board */
    void *hw_ctx;
    /* Mask/restore the CAN interrupts around thread-side queue work (the
     * board sets PRIMASK save/restore; NULL: nothing to mask). */
    uint32_t (*irq_save)(void);
    void (*irq_restore)(uint32_t state);
    bool auto_recovery;
    uint32_t holdoff_us;
    bxcan_state_t state;
    bool recovering;
    uint32_t bus_off_since_us;
    bxcan_stats_t stats;
    uint8_t tec, rec, lec;
    hal_can_frame_t rx[BXCAN_RX_RING];
    volatile uint32_t rx_head, rx_tail; /* head: ISR writes; tail: thread */
    hal_can_frame_t tx[BXCAN_TX_RING];
    volatile uint32_t tx_head, tx_tail; /* head: thread writes; tail: ISR */
} bxcan_t;

/** Compute BTR for pclk/bitrate with 8..25 time quanta and a sample point
 *  near 87.5 % (CiA 301). 0 or -EINVAL when no exact divider exists. */
int bxcan_bit_timing(uint32_t pclk_hz, uint32_t bitrate_bps, uint32_t *btr_out);

/** Leave sleep, enter init, program timing/filters/interrupt enables, go
 *  normal. 0, -EINVAL (bad config), -ETIMEDOUT (peripheral did not answer:
 *  e.g. CAN RX pin floating, transceiver unpowered). */
int bxcan_init(bxcan_t *dev, bxcan_regs_t *regs, const bxcan_config_t *cfg);

/** Program filters (called by init; may be called again: enters FINIT).
 *  Each filter takes one 32-bit mask-mode bank, all to FIFO 0. */
int bxcan_set_filters(bxcan_t *dev, const bxcan_filter_t *filters, uint32_t n);

/** Queue a frame: straight into a free mailbox when the software queue is
 *  empty, else behind it (order preserved; TXFP=1 sends mailboxes in
 *  request order). -EAGAIN when everything is full, -ENETDOWN in bus-off. */
int bxcan_send(bxcan_t *dev, const hal_can_frame_t *frame);
/** Pop one received frame: 1 with a frame, 0 when none. */
int bxcan_recv(bxcan_t *dev, hal_can_frame_t *frame);

/** RX FIFO 0 interrupt body: move every pending frame into the ring. */
void bxcan_isr_rx(bxcan_t *dev);
/** TX-mailbox-empty interrupt body: account completions, refill mailboxes. */
void bxcan_isr_tx(bxcan_t *dev);

/** Read the error status (TEC, REC, LEC, state) and run the software
 *  bus-off recovery when enabled. Call at least once per ms. Returns the
 *  state after the call. */
bxcan_state_t bxcan_poll(bxcan_t *dev, uint32_t now_us);

const char *bxcan_state_name(bxcan_state_t s);

#endif /* BXCAN_H */
