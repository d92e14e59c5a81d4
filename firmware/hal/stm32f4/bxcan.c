/*
 * bxcan.c - STM32F4 bxCAN driver (see bxcan.h). RM0090 chapter 32.
 *
 * Registers with write-1-to-clear bits (TSR, RFxR) are read once into a
 * local and cleared by writing only the bits to clear, never read-modify-
 * write: a RMW would clear flags that were set in between.
 */
#include "bxcan.h"

#include <errno.h>
#include <stdatomic.h>
#include <string.h>

static void hw_wait_step(bxcan_t *dev)
{
    if (dev->hw_poll != NULL) {
        dev->hw_poll(dev->hw_ctx);
    }
}

/* Wait until (*reg & mask) == want; false after BXCAN_WAIT_POLLS polls. */
static bool wait_bits(bxcan_t *dev, volatile uint32_t *reg, uint32_t mask, uint32_t want)
{
    for (uint32_t i = 0; i < BXCAN_WAIT_POLLS; i++) {
        if ((*reg & mask) == want) {
            return true;
        }
        hw_wait_step(dev);
    }
    return (*reg & mask) == want;
}

static uint32_t lock(const bxcan_t *dev)
{
    return dev->irq_save != NULL ? dev->irq_save() : 0u;
}

static void unlock(const bxcan_t *dev, uint32_t st)
{
    if (dev->irq_restore != NULL) {
        dev->irq_restore(st);
    }
}

int bxcan_bit_timing(uint32_t pclk_hz, uint32_t bitrate_bps, uint32_t *btr_out)
{
    if (pclk_hz == 0u || bitrate_bps == 0u || btr_out == NULL) {
        return -EINVAL;
    }
    /* Try every quanta count; keep the one whose sample point is nearest
     * 87.5 % (error in 1/1000), ties to more quanta (finer resync). */
    uint32_t best_err = UINT32_MAX, best_btr = 0;
    for (uint32_t ntq = 25u; ntq >= 8u; ntq--) {
        uint64_t div = (uint64_t)bitrate_bps * ntq;
        if (pclk_hz % div != 0u) {
            continue;
        }
        uint64_t brp = pclk_hz / div;
        if (brp < 1u || brp > 1024u) {
            continue;
        }
        uint32_t ts2 = (ntq + 4u) / 8u; /* round(ntq * 0.125) */
        if (ts2 < 1u) {
            ts2 = 1u;
        }
        uint32_t ts1 = ntq - 1u - ts2;
        if (ts1 > 16u) {
            ts1 = 16u;
            ts2 = ntq - 1u - ts1;
        }
        if (ts2 > 8u || ts1 < 1u) {
            continue;
        }
        uint32_t sp_permille = (1000u * (1u + ts1)) / ntq;
        uint32_t err = sp_permille > 875u ? sp_permille - 875u : 875u - sp_permille;
        if (err < best_err) {
            best_err = err;
            uint32_t sjw = ts2 < 4u ? ts2 : 4u;
            best_btr = ((uint32_t)(brp - 1u) << BXCAN_BTR_BRP_SHIFT) | ((ts1 - 1u) << BXCAN_BTR_TS1_SHIFT) |
                       ((ts2 - 1u) << BXCAN_BTR_TS2_SHIFT) | ((sjw - 1u) << BXCAN_BTR_SJW_SHIFT);
        }
    }
    if (best_err == UINT32_MAX) {
        return -EINVAL;
    }
    *btr_out = best_btr;
    return 0;
}

/* HAL id -> identifier register layout (STID[31:21] or EXID[31:3], IDE, RTR). */
static uint32_t id_to_reg(uint32_t id)
{
    uint32_t r;
    if ((id & HAL_CAN_EFF_FLAG) != 0u) {
        r = ((id & HAL_CAN_EFF_MASK) << BXCAN_XIR_EXID_SHIFT) | BXCAN_XIR_IDE;
    } else {
        r = (id & HAL_CAN_SFF_MASK) << BXCAN_XIR_STID_SHIFT;
    }
    if ((id & HAL_CAN_RTR_FLAG) != 0u) {
        r |= BXCAN_XIR_RTR;
    }
    return r;
}

static uint32_t reg_to_id(uint32_t r)
{
    uint32_t id;
    if ((r & BXCAN_XIR_IDE) != 0u) {
        id = ((r >> BXCAN_XIR_EXID_SHIFT) & HAL_CAN_EFF_MASK) | HAL_CAN_EFF_FLAG;
    } else {
        id = (r >> BXCAN_XIR_STID_SHIFT) & HAL_CAN_SFF_MASK;
    }
    if ((r & BXCAN_XIR_RTR) != 0u) {
        id |= HAL_CAN_RTR_FLAG;
    }
    return id;
}

/* The frame format always takes part in matching: bxCAN keeps standard and
 * extended ids in different register bits, so a mask cannot ignore IDE. */
static uint32_t mask_to_reg(uint32_t id, uint32_t mask)
{
    uint32_t r = BXCAN_XIR_IDE;
    if ((id & HAL_CAN_EFF_FLAG) != 0u) {
        r |= (mask & HAL_CAN_EFF_MASK) << BXCAN_XIR_EXID_SHIFT;
    } else {
        r |= (mask & HAL_CAN_SFF_MASK) << BXCAN_XIR_STID_SHIFT;
    }
    if ((mask & HAL_CAN_RTR_FLAG) != 0u) {
        r |= BXCAN_XIR_RTR;
    }
    return r;
}

int bxcan_set_filters(bxcan_t *dev, const bxcan_filter_t *filters, uint32_t n)
{
    if (n > BXCAN_MAX_FILTERS || (n > 0u && filters == NULL)) {
        return -EINVAL;
    }
    bxcan_regs_t *r = dev->regs;
    /* FINIT, CAN1 keeps banks 0..13 (CAN2SB = 14, the reset split). */
    r->FMR = BXCAN_FMR_FINIT | (14u << BXCAN_FMR_CAN2SB_SHIFT);
    r->FA1R &= ~((1u << BXCAN_MAX_FILTERS) - 1u);
    uint32_t active = 0;
    if (n == 0u) {
        r->FB[0].FR1 = 0;
        r->FB[0].FR2 = 0; /* mask 0: accept all */
        active = 1u;
    } else {
        for (uint32_t i = 0; i < n; i++) {
            r->FB[i].FR1 = id_to_reg(filters[i].id);
            r->FB[i].FR2 = mask_to_reg(filters[i].id, filters[i].mask);
            active |= 1u << i;
        }
    }
    uint32_t bank_bits = (1u << BXCAN_MAX_FILTERS) - 1u;
    r->FM1R &= ~bank_bits;  /* mask mode */
    r->FS1R |= bank_bits;   /* 32-bit scale */
    r->FFA1R &= ~bank_bits; /* FIFO 0 */
    r->FA1R |= active;
    hw_wait_step(dev); /* FINIT has no acknowledge; let a model see the window */
    r->FMR = 14u << BXCAN_FMR_CAN2SB_SHIFT;
    return 0;
}

int bxcan_init(bxcan_t *dev, bxcan_regs_t *regs, const bxcan_config_t *cfg)
{
    if (dev == NULL || regs == NULL || cfg == NULL) {
        return -EINVAL;
    }
    uint32_t btr;
    int rc = bxcan_bit_timing(cfg->pclk_hz, cfg->bitrate_bps, &btr);
    if (rc != 0) {
        return rc;
    }
    if (cfg->n_filters > BXCAN_MAX_FILTERS) {
        return -EINVAL;
    }
    /* Keep the hooks the caller set; reset everything else. */
    void (*hw_poll)(void *) = dev->hw_poll;
    void *hw_ctx = dev->hw_ctx;
    uint32_t (*irq_save)(void) = dev->irq_save;
    void (*irq_restore)(uint32_t) = dev->irq_restore;
    memset(dev, 0, sizeof(*dev));
    dev->hw_poll = hw_poll;
    dev->hw_ctx = hw_ctx;
    dev->irq_save = irq_save;
    dev->irq_restore = irq_restore;
    dev->regs = regs;
    dev->auto_recovery = cfg->auto_bus_off_recovery;
    dev->holdoff_us = cfg->bus_off_holdoff_us;

    /* Wake up and request init mode (RM0090 32.4.1). */
    regs->MCR = (regs->MCR & ~BXCAN_MCR_SLEEP) | BXCAN_MCR_INRQ;
    if (!wait_bits(dev, &regs->MSR, BXCAN_MSR_INAK | BXCAN_MSR_SLAK, BXCAN_MSR_INAK)) {
        return -ETIMEDOUT;
    }
    uint32_t mcr = BXCAN_MCR_INRQ | BXCAN_MCR_TXFP;
    if (cfg->auto_bus_off_recovery) {
        mcr |= BXCAN_MCR_ABOM;
    }
    regs->MCR = mcr;
    if (cfg->loopback) {
        btr |= BXCAN_BTR_LBKM | BXCAN_BTR_SILM;
    }
    regs->BTR = btr;
    rc = bxcan_set_filters(dev, cfg->filters, cfg->n_filters);
    if (rc != 0) {
        return rc;
    }
    regs->IER = BXCAN_IER_FMPIE0 | BXCAN_IER_FOVIE0 | BXCAN_IER_TMEIE;
    /* Leave init: the peripheral synchronises on 11 recessive bits. */
    regs->MCR = mcr & ~BXCAN_MCR_INRQ;
    if (!wait_bits(dev, &regs->MSR, BXCAN_MSR_INAK, 0u)) {
        return -ETIMEDOUT;
    }
    dev->state = BXCAN_ERROR_ACTIVE;
    return 0;
}

static void write_mailbox(bxcan_tx_mailbox_t *mb, const hal_can_frame_t *f)
{
    uint8_t d[8] = {0};
    uint8_t dlc = f->dlc > 8u ? 8u : f->dlc;
    memcpy(d, f->data, dlc);
    mb->TIR = id_to_reg(f->id); /* TXRQ clear while filling */
    mb->TDTR = dlc;
    mb->TDLR = (uint32_t)d[0] | ((uint32_t)d[1] << 8) | ((uint32_t)d[2] << 16) | ((uint32_t)d[3] << 24);
    mb->TDHR = (uint32_t)d[4] | ((uint32_t)d[5] << 8) | ((uint32_t)d[6] << 16) | ((uint32_t)d[7] << 24);
    mb->TIR = id_to_reg(f->id) | BXCAN_TIR_TXRQ;
}

/* Account completed mailboxes and move queued frames into empty ones.
 * Runs with the CAN interrupts masked (or inside the TX ISR). */
static void tx_service(bxcan_t *dev)
{
    bxcan_regs_t *r = dev->regs;
    uint32_t tsr = r->TSR;
    uint32_t clear = 0;
    for (uint32_t m = 0; m < 3u; m++) {
        if ((tsr & BXCAN_TSR_RQCP(m)) != 0u) {
            if ((tsr & BXCAN_TSR_TXOK(m)) == 0u) {
                dev->stats.tx_errors++;
            }
            /* Clearing RQCP also clears TXOK, ALST and TERR of the box. */
            clear |= BXCAN_TSR_RQCP(m);
        }
    }
    if (clear != 0u) {
        r->TSR = clear;
    }
    /* Free: TME set and TXRQ clear (hardware clears TXRQ when the box
     * empties; checking both also covers a TSR read just after a request). */
    uint32_t empty = 0;
    for (uint32_t m = 0; m < 3u; m++) {
        if ((tsr & BXCAN_TSR_TME(m)) != 0u && (r->TX[m].TIR & BXCAN_TIR_TXRQ) == 0u) {
            empty |= 1u << m;
        }
    }
    while (dev->tx_tail != dev->tx_head && empty != 0u) {
        uint32_t m = (empty & 1u) != 0u ? 0u : ((empty & 2u) != 0u ? 1u : 2u);
        write_mailbox(&r->TX[m], &dev->tx[dev->tx_tail & (BXCAN_TX_RING - 1u)]);
        empty &= ~(1u << m);
        dev->tx_tail++;
        dev->stats.tx_frames++;
    }
}

int bxcan_send(bxcan_t *dev, const hal_can_frame_t *frame)
{
    if (frame == NULL || frame->dlc > 8u) {
        return -EINVAL;
    }
    if (dev->state == BXCAN_BUS_OFF) {
        return -ENETDOWN;
    }
    uint32_t st = lock(dev);
    int rc = 0;
    if (dev->tx_head - dev->tx_tail >= BXCAN_TX_RING) {
        tx_service(dev); /* maybe a mailbox completed since the last ISR */
    }
    if (dev->tx_head - dev->tx_tail >= BXCAN_TX_RING) {
        dev->stats.tx_ring_drops++;
        rc = -EAGAIN;
    } else {
        dev->tx[dev->tx_head & (BXCAN_TX_RING - 1u)] = *frame;
        dev->tx_head++;
        tx_service(dev);
    }
    unlock(dev, st);
    return rc;
}

void bxcan_isr_tx(bxcan_t *dev)
{
    tx_service(dev);
}

void bxcan_isr_rx(bxcan_t *dev)
{
    bxcan_regs_t *r = dev->regs;
    for (uint32_t guard = 0; guard < 4u; guard++) {
        uint32_t rfr = r->RFR[0];
        if ((rfr & BXCAN_RFR_FOVR) != 0u) {
            dev->stats.rx_overruns++;
        }
        if ((rfr & BXCAN_RFR_FMP_MASK) == 0u) {
            if ((rfr & BXCAN_RFR_FOVR) != 0u) {
                r->RFR[0] = BXCAN_RFR_FOVR;
            }
            return;
        }
        bxcan_rx_fifo_t *mb = &r->RX[0];
        hal_can_frame_t f;
        uint32_t rir = mb->RIR, rdtr = mb->RDTR, lo = mb->RDLR, hi = mb->RDHR;
        f.id = reg_to_id(rir);
        f.dlc = (uint8_t)(rdtr & 0xFu);
        if (f.dlc > 8u) {
            f.dlc = 8u;
        }
        for (uint32_t i = 0; i < 4u; i++) {
            f.data[i] = (uint8_t)(lo >> (8u * i));
            f.data[4u + i] = (uint8_t)(hi >> (8u * i));
        }
        /* Release the output mailbox (and clear an overrun flag). */
        r->RFR[0] = BXCAN_RFR_RFOM | (rfr & BXCAN_RFR_FOVR);
        (void)wait_bits(dev, &r->RFR[0], BXCAN_RFR_RFOM, 0u);
        if (dev->rx_head - dev->rx_tail >= BXCAN_RX_RING) {
            dev->stats.rx_ring_drops++;
        } else {
            dev->rx[dev->rx_head & (BXCAN_RX_RING - 1u)] = f;
            /* The frame is in the ring before the index says so (the
             * compiler may not move the copy past the volatile store). */
            atomic_signal_fence(memory_order_seq_cst);
            dev->rx_head++;
            dev->stats.rx_frames++;
        }
    }
}

int bxcan_recv(bxcan_t *dev, hal_can_frame_t *frame)
{
    if (dev->rx_tail == dev->rx_head) {
        return 0;
    }
    atomic_signal_fence(memory_order_seq_cst); /* read the frame after the index */
    *frame = dev->rx[dev->rx_tail & (BXCAN_RX_RING - 1u)];
    atomic_signal_fence(memory_order_seq_cst); /* ... and before freeing the slot */
    dev->rx_tail++;
    return 1;
}

bxcan_state_t bxcan_poll(bxcan_t *dev, uint32_t now_us)
{
    bxcan_regs_t *r = dev->regs;
    uint32_t esr = r->ESR;
    dev->tec = (uint8_t)(esr >> BXCAN_ESR_TEC_SHIFT);
    dev->rec = (uint8_t)(esr >> BXCAN_ESR_REC_SHIFT);
    dev->lec = (uint8_t)((esr & BXCAN_ESR_LEC_MASK) >> BXCAN_ESR_LEC_SHIFT);
    bxcan_state_t prev = dev->state;
    bxcan_state_t now;
    if ((esr & BXCAN_ESR_BOFF) != 0u) {
        now = BXCAN_BUS_OFF;
    } else if ((esr & BXCAN_ESR_EPVF) != 0u) {
        now = BXCAN_ERROR_PASSIVE;
    } else if ((esr & BXCAN_ESR_EWGF) != 0u) {
        now = BXCAN_ERROR_WARNING;
    } else {
        now = BXCAN_ERROR_ACTIVE;
    }
    if (dev->recovering && (r->MSR & BXCAN_MSR_INAK) != 0u) {
        now = BXCAN_BUS_OFF; /* still waiting for 128 x 11 recessive bits */
    }
    if (now == BXCAN_BUS_OFF && prev != BXCAN_BUS_OFF) {
        dev->stats.bus_off_events++;
        dev->bus_off_since_us = now_us;
    }
    if (now != BXCAN_BUS_OFF && prev == BXCAN_BUS_OFF) {
        dev->stats.recoveries++;
        dev->recovering = false;
    }
    if (now == BXCAN_BUS_OFF && !dev->auto_recovery && !dev->recovering &&
        (uint32_t)(now_us - dev->bus_off_since_us) >= dev->holdoff_us) {
        /* Software recovery (ABOM = 0): init mode and back; the peripheral
         * then waits for 128 x 11 recessive bits before joining the bus. */
        r->MCR |= BXCAN_MCR_INRQ;
        if (wait_bits(dev, &r->MSR, BXCAN_MSR_INAK, BXCAN_MSR_INAK)) {
            r->MCR &= ~BXCAN_MCR_INRQ;
            dev->recovering = true;
        } else {
            r->MCR &= ~BXCAN_MCR_INRQ;
        }
    }
    dev->state = now;
    uint32_t st = lock(dev);
    tx_service(dev); /* completions also when the TX interrupt is off */
    unlock(dev, st);
    return now;
}

const char *bxcan_state_name(bxcan_state_t s)
{
    switch (s) {
    case BXCAN_ERROR_ACTIVE:
        return "error-active";
    case BXCAN_ERROR_WARNING:
        return "error-warning";
    case BXCAN_ERROR_PASSIVE:
        return "error-passive";
    case BXCAN_BUS_OFF:
        return "bus-off";
    }
    return "?";
}
