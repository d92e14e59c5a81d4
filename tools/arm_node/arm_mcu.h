/*
 * arm_mcu.h - an STM32F407 (Cortex-M4F at 168 MHz) around the Unicorn CPU
 * emulator: the ELF loader, the core's exception model (NVIC, SysTick, SCB:
 * Unicorn has none of it) and the peripherals the board images use, at
 * register level (RM0090): RCC, FLASH (wait states, sector erase, program,
 * the parameter sectors backed by a file), IWDG, GPIO, bxCAN1, DBGMCU, and
 * TIM1, TIM2, ADC1 with the joint board behind them (arm_jointio.c).
 * Everything runs on emulated time: a cycle counter at 168 MHz (one cycle per
 * instruction, counted per translation block; interrupt entry/exit 12
 * cycles); WFI jumps to the next event,
 * so only the instructions the image executes cost host time.
 * docs/board.md "The image in the loop" says what the models cover.
 */
#ifndef ARM_MCU_H
#define ARM_MCU_H

#include <stdbool.h>
#include <stdint.h>

#include "arm_jointio.h"
#include "hal.h"

#define AM_SYSCLK_HZ 168000000u
#define AM_CYCLES_PER_US (AM_SYSCLK_HZ / 1000000u)
#define AM_CAN_QUEUE 256 /* frames waiting to arrive on the wire */

typedef struct am_mcu am_mcu_t;

/** A frame the image's bxCAN put on the bus. */
typedef void (*am_tx_fn)(void *ctx, const hal_can_frame_t *f);

typedef struct am_config {
    const char *elf_path;    /* the image (build/arm/NAME.elf) */
    const char *flash_path;  /* parameter sectors' file (NULL: RAM only) */
    uint32_t strap;          /* GPIOE IDR[2:0] (board id straps), 0: none */
    am_tx_fn tx;
    void *tx_ctx;
    int verbose;
    /* fault hooks (docs/faults.md "ARM image"): the Nth flash operation
     * (program or erase, from 1) is cut by a power loss half way; 0 never */
    uint32_t power_cut_at_op;
    /* a per-instruction code hook counts beside the block hook (slow; the
     * test that the block counts are the instructions executed) */
    bool count_check;
} am_config_t;

/** What the run measured (cycles of 168 MHz). */
typedef struct am_stats {
    uint64_t instructions;     /* executed */
    uint64_t instructions_hooked; /* --count-check: counted per instruction */
    uint64_t instructions_it_skipped; /* --count-check: IT condition failed (no code hook) */
    uint64_t count_mismatches; /* --count-check: instructions/runs where the counts differ */
    uint64_t blocks;           /* translation blocks entered */
    uint64_t slices;           /* uc_emu_start calls */
    uint64_t tlb_it_fixes;     /* TLB fills inside an IT block (Unicorn >= 2.1: see hook_tlb) */
    uint64_t cycles;           /* emulated time */
    uint64_t busy_cycles;      /* not asleep in WFI, not stalled */
    uint64_t resets_iwdg, resets_power, resets_sys;
    uint64_t can_tx, can_rx, can_rx_overruns, can_rx_filtered;
    uint64_t flash_erases, flash_programs;
    uint64_t irqs;             /* exception entries */
    /* per step of the control loop: entry of a function to the next marker */
    uint64_t ctrl_cycles_max, cur_cycles_max;
    uint64_t ctrl_steps, cur_steps;
    uint64_t first_ctrl_cycle; /* boot: power-on to the first control step */
    const char *lockup;        /* why the core stopped (NULL: running) */
} am_stats_t;

/** Load the image and power on. 0, or -1 after a message on stderr. */
int am_open(am_mcu_t **out, const am_config_t *cfg);
void am_close(am_mcu_t *m);

/** Run the chip until emulated time reaches until_cycles (sim time in cycles
 *  since power-on). 0, or -1 after a message (emulator failure). */
int am_run_until(am_mcu_t *m, uint64_t until_cycles);

/** A frame on the bus for the image, starting to arrive at the current time
 *  (frames queue behind each other at the bit rate the image set). */
void am_can_deliver(am_mcu_t *m, const hal_can_frame_t *f);

/** Freeze the core (a hung image): it executes nothing until a reset. */
void am_freeze(am_mcu_t *m);

/** TIM1/TIM2/ADC1 and the joint board behind them (arm_jointio.h). */
aj_t *am_jointio(am_mcu_t *m);
/** The CPU emulator and its version ("unicorn 2.1.4"). */
const char *am_emulator(void);
/** Emulated time, cycles since power-on. */
uint64_t am_cycles(const am_mcu_t *m);
const am_stats_t *am_stats(const am_mcu_t *m);
/** Whether the image has the control-step symbols (jc_step_control, ...). */
bool am_has_step_marks(const am_mcu_t *m);
/** The core's program counter (where a hung image hangs). */
uint32_t am_pc(const am_mcu_t *m);

#endif /* ARM_MCU_H */
