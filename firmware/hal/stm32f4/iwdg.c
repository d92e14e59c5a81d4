/*
 * iwdg.c - independent watchdog (RM0090 21): LSI ~32 kHz / 32 = 1 tick per
 * ms, so the reload value is the timeout in ms (1..4095). Once started it
 * cannot be stopped; the debugger's DBG_IWDG_STOP can freeze it.
 */
#include <stdint.h>

#include "board.h"

#define IWDG_PR_DIV32 3u
#define IWDG_SR_POLLS 100000u

void iwdg_start(iwdg_regs_t *r, uint32_t timeout_ms)
{
    if (timeout_ms < 1u) {
        timeout_ms = 1u;
    }
    if (timeout_ms > 4095u) {
        timeout_ms = 4095u;
    }
    r->KR = IWDG_KEY_START; /* starts LSI and the counter */
    r->KR = IWDG_KEY_ENABLE;
    r->PR = IWDG_PR_DIV32;
    r->RLR = timeout_ms;
    /* Bounded: PVU/RVU take a few LSI cycles to settle. */
    for (uint32_t i = 0; i < IWDG_SR_POLLS && (r->SR & (IWDG_SR_PVU | IWDG_SR_RVU)) != 0u; i++) {
    }
    r->KR = IWDG_KEY_RELOAD;
}

void iwdg_kick(iwdg_regs_t *r)
{
    r->KR = IWDG_KEY_RELOAD;
}
