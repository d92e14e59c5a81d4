/*
 * board.c - clocks, SysTick, CAN1 pins and interrupts, and the hal_ops_t
 * table of the STM32F407 board (see board.h). Only file that knows the
 * peripheral addresses besides the linker script.
 */
#include "board.h"

#include <errno.h>
#include <string.h>

#define RCC ((rcc_regs_t *)STM32_RCC_BASE)
#define FLASH_R ((flash_regs_t *)STM32_FLASH_R_BASE)
#define GPIOD ((gpio_regs_t *)STM32_GPIOD_BASE)
#define GPIOE ((gpio_regs_t *)STM32_GPIOE_BASE)
#define STRAP_PINS 3u
#define SYSTICK ((systick_regs_t *)STM32_SYSTICK_BASE)
#define IWDG ((iwdg_regs_t *)STM32_IWDG_BASE)
#define CAN1 ((bxcan_regs_t *)STM32_CAN1_BASE)
#define NVIC_ISER0 (*(volatile uint32_t *)STM32_NVIC_ISER_BASE)
#define DBGMCU_APB1_FZ (*(volatile uint32_t *)0xE0042008u)
#define SCB_ICSR (*(volatile uint32_t *)0xE000ED04u)
#define SCB_ICSR_PENDSTSET (1u << 26)

#define CLOCK_POLLS 200000u
#define IRQ_CAN1_TX 19u
#define IRQ_CAN1_RX0 20u

extern uint8_t _nvm_bank0[], _nvm_bank1[];

/* Copy of a bank for partial rewrites (flash_nvm.h); CCM keeps it out of
 * the main SRAM budget. */
static uint32_t s_rmw[FLASH_NVM_BANK_BYTES / 4u] __attribute__((section(".ccmbss")));
static volatile uint32_t s_ms;
static uint32_t s_ticks_per_us;
static board_t *s_board; /* for the interrupt handlers */

static uint32_t irq_save(void)
{
    uint32_t primask;
    __asm volatile("mrs %0, primask\n cpsid i" : "=r"(primask)::"memory");
    return primask;
}

static void irq_restore(uint32_t primask)
{
    __asm volatile("msr primask, %0" ::"r"(primask) : "memory");
}

static bool wait_set(volatile uint32_t *reg, uint32_t bit)
{
    for (uint32_t i = 0; i < CLOCK_POLLS; i++) {
        if ((*reg & bit) != 0u) {
            return true;
        }
    }
    return false;
}

/* 168 MHz from the 8 MHz crystal, or from HSI 16 MHz when it does not
 * start: VCO in = 1 MHz, x336, /2 (/7 = 48 MHz for USB). APB1 42, APB2 84. */
static bool clock_init(void)
{
    RCC->CR |= RCC_CR_HSEON;
    bool hse = wait_set(&RCC->CR, RCC_CR_HSERDY);
    uint32_t pllm = hse ? 8u : 16u;
    if (!hse) {
        RCC->CR &= ~RCC_CR_HSEON;
    }
    RCC->APB1ENR |= 1u << 28; /* PWR, for the voltage scale */
    FLASH_R->ACR = FLASH_ACR_LATENCY_5WS | FLASH_ACR_PRFTEN | FLASH_ACR_ICEN | FLASH_ACR_DCEN;
    RCC->PLLCFGR = pllm | (336u << 6) | (0u << 16) /* P = 2 */ | (7u << 24) | (hse ? RCC_PLLCFGR_SRC_HSE : 0u);
    RCC->CR |= RCC_CR_PLLON;
    if (!wait_set(&RCC->CR, RCC_CR_PLLRDY)) {
        return hse; /* stay on the current clock; timing constants then wrong */
    }
    RCC->CFGR = RCC_CFGR_PPRE1_DIV4 | RCC_CFGR_PPRE2_DIV2 | RCC_CFGR_SW_PLL;
    for (uint32_t i = 0; i < CLOCK_POLLS && (RCC->CFGR & RCC_CFGR_SWS_MASK) != RCC_CFGR_SWS_PLL; i++) {
    }
    return hse;
}

static void systick_init(void)
{
    s_ticks_per_us = BOARD_SYSCLK_HZ / 1000000u;
    SYSTICK->LOAD = BOARD_SYSCLK_HZ / 1000u - 1u;
    SYSTICK->VAL = 0;
    SYSTICK->CTRL = SYSTICK_CTRL_CLKSOURCE | SYSTICK_CTRL_TICKINT | SYSTICK_CTRL_ENABLE;
}

void SysTick_Handler(void);
void SysTick_Handler(void)
{
    s_ms++;
}

uint64_t board_time_us(void)
{
    uint32_t ms, val;
    bool pending;
    /* Read ms, then the down-counter; retry if a tick came in between. A
     * wrap whose interrupt is still pending (interrupts masked) counts too. */
    do {
        ms = s_ms;
        val = SYSTICK->VAL;
        pending = (SCB_ICSR & SCB_ICSR_PENDSTSET) != 0u;
    } while (ms != s_ms);
    uint32_t load = SYSTICK->LOAD;
    if (pending && val > load / 2u) {
        ms++;
    }
    uint32_t elapsed = (load - val) / s_ticks_per_us;
    return (uint64_t)ms * 1000u + elapsed;
}

void board_wait_for_interrupt(void)
{
    __asm volatile("wfi");
}

void board_watchdog_kick(void)
{
    iwdg_kick(IWDG);
}

static void hal_watchdog_kick(void *ctx)
{
    (void)ctx;
    iwdg_kick(IWDG);
}

static void erase_kick(void *ctx)
{
    (void)ctx;
    iwdg_kick(IWDG);
}

static int hal_can_send(void *ctx, const hal_can_frame_t *frame)
{
    board_t *b = ctx;
    return bxcan_send(&b->can, frame);
}

static int hal_nvm_read(void *ctx, uint32_t offset, void *buf, uint32_t len)
{
    board_t *b = ctx;
    return flash_nvm_read(&b->nvm, offset, buf, len);
}

static int hal_nvm_write(void *ctx, uint32_t offset, const void *buf, uint32_t len)
{
    board_t *b = ctx;
    return flash_nvm_write(&b->nvm, offset, buf, len);
}

static uint32_t hal_nvm_size(void *ctx)
{
    board_t *b = ctx;
    return flash_nvm_size(&b->nvm);
}

void CAN1_TX_IRQHandler(void);
void CAN1_TX_IRQHandler(void)
{
    if (s_board != NULL) {
        bxcan_isr_tx(&s_board->can);
    }
}

void CAN1_RX0_IRQHandler(void);
void CAN1_RX0_IRQHandler(void)
{
    if (s_board != NULL) {
        bxcan_isr_rx(&s_board->can);
    }
}

uint32_t board_id_strap(void)
{
    RCC->AHB1ENR |= RCC_AHB1ENR_GPIOE;
    (void)RCC->AHB1ENR;
    const uint32_t mask2 = (1u << (2u * STRAP_PINS)) - 1u;
    GPIOE->MODER &= ~mask2;                              /* inputs */
    GPIOE->PUPDR = (GPIOE->PUPDR & ~mask2) | 0x2Au;      /* pull-down each */
    return GPIOE->IDR & ((1u << STRAP_PINS) - 1u);
}

static void can_pins(void)
{
    RCC->AHB1ENR |= RCC_AHB1ENR_GPIOD;
    (void)RCC->AHB1ENR; /* 2 cycles before the port may be touched */
    /* PD0 CAN1_RX, PD1 CAN1_TX: alternate function 9. */
    GPIOD->MODER = (GPIOD->MODER & ~0xFu) | 0xAu;
    GPIOD->OSPEEDR |= 0xFu;
    GPIOD->PUPDR = (GPIOD->PUPDR & ~0xFu) | 0x1u; /* pull-up on RX: recessive when unwired */
    GPIOD->AFR[0] = (GPIOD->AFR[0] & ~0xFFu) | 0x99u;
    RCC->APB1ENR |= RCC_APB1ENR_CAN1;
    (void)RCC->APB1ENR;
}

int board_init(board_t *b, const bxcan_filter_t *filters, uint32_t n_filters)
{
    memset(b, 0, sizeof(*b));
    s_board = b;
    b->reset_by_watchdog = (RCC->CSR & RCC_CSR_IWDGRSTF) != 0u;
    RCC->CSR |= RCC_CSR_RMVF;
    DBGMCU_APB1_FZ |= 1u << 12; /* freeze the watchdog while halted in a debugger */
    iwdg_start(IWDG, BOARD_WATCHDOG_MS);
    b->hse_ok = clock_init();
    systick_init();

    b->ops.can_send = hal_can_send;
    b->ops.nvm_read = hal_nvm_read;
    b->ops.nvm_write = hal_nvm_write;
    b->ops.nvm_size = hal_nvm_size;
    b->ops.watchdog_kick = hal_watchdog_kick;

    int rc = flash_nvm_init(&b->nvm, FLASH_R, _nvm_bank0, 1u, _nvm_bank1, 2u);
    b->nvm.before_erase = erase_kick;
    b->nvm.rmw_buf = s_rmw;
    if (rc != 0) {
        return rc;
    }
    can_pins();
    b->can.irq_save = irq_save;
    b->can.irq_restore = irq_restore;
    b->filters = filters;
    b->n_filters = n_filters;
    rc = board_can_set_bitrate(b, BOARD_CAN_BITRATE_BPS);
    NVIC_ISER0 = (1u << IRQ_CAN1_TX) | (1u << IRQ_CAN1_RX0);
    return rc;
}

int board_can_set_bitrate(board_t *b, uint32_t bitrate_bps)
{
    const bxcan_config_t cfg = {
        .pclk_hz = BOARD_PCLK1_HZ,
        .bitrate_bps = bitrate_bps,
        .auto_bus_off_recovery = false,
        .bus_off_holdoff_us = 100000u, /* then rejoin; the app sees the state */
        .loopback = false,
        .filters = b->filters,
        .n_filters = b->n_filters,
    };
    uint32_t st = irq_save(); /* the ISRs must not see a half-reset driver */
    int rc = bxcan_init(&b->can, CAN1, &cfg);
    irq_restore(st);
    if (rc == 0) {
        b->can_bitrate_bps = bitrate_bps;
    }
    return rc;
}
