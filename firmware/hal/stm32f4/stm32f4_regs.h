/*
 * stm32f4_regs.h - the few STM32F40x register blocks the board port uses
 * (RM0090 rev 19). Plain structs, no vendor headers: the drivers take a
 * pointer to a block so host tests can hand them a fake in RAM.
 */
#ifndef STM32F4_REGS_H
#define STM32F4_REGS_H

#include <stddef.h>
#include <stdint.h>

#define STM32_REG volatile uint32_t

/* ---- bxCAN (RM0090 32.9) ---- */
typedef struct bxcan_tx_mailbox {
    STM32_REG TIR;
    STM32_REG TDTR;
    STM32_REG TDLR;
    STM32_REG TDHR;
} bxcan_tx_mailbox_t;

typedef struct bxcan_rx_fifo {
    STM32_REG RIR;
    STM32_REG RDTR;
    STM32_REG RDLR;
    STM32_REG RDHR;
} bxcan_rx_fifo_t;

typedef struct bxcan_filter_bank {
    STM32_REG FR1;
    STM32_REG FR2;
} bxcan_filter_bank_t;

#define BXCAN_N_FILTER_BANKS 28u

typedef struct bxcan_regs {
    STM32_REG MCR;                         /* 0x000 */
    STM32_REG MSR;                         /* 0x004 */
    STM32_REG TSR;                         /* 0x008 */
    STM32_REG RFR[2];                      /* 0x00C RF0R, 0x010 RF1R */
    STM32_REG IER;                         /* 0x014 */
    STM32_REG ESR;                         /* 0x018 */
    STM32_REG BTR;                         /* 0x01C */
    uint32_t reserved0[88];                /* 0x020 */
    bxcan_tx_mailbox_t TX[3];              /* 0x180 */
    bxcan_rx_fifo_t RX[2];                 /* 0x1B0 */
    uint32_t reserved1[12];                /* 0x1D0 */
    STM32_REG FMR;                         /* 0x200 */
    STM32_REG FM1R;                        /* 0x204 */
    uint32_t reserved2;                    /* 0x208 */
    STM32_REG FS1R;                        /* 0x20C */
    uint32_t reserved3;                    /* 0x210 */
    STM32_REG FFA1R;                       /* 0x214 */
    uint32_t reserved4;                    /* 0x218 */
    STM32_REG FA1R;                        /* 0x21C */
    uint32_t reserved5[8];                 /* 0x220 */
    bxcan_filter_bank_t FB[BXCAN_N_FILTER_BANKS]; /* 0x240 */
} bxcan_regs_t;

_Static_assert(offsetof(bxcan_regs_t, TX) == 0x180u, "bxCAN TX mailboxes at 0x180");
_Static_assert(offsetof(bxcan_regs_t, RX) == 0x1B0u, "bxCAN RX FIFO at 0x1B0");
_Static_assert(offsetof(bxcan_regs_t, FMR) == 0x200u, "bxCAN FMR at 0x200");
_Static_assert(offsetof(bxcan_regs_t, FA1R) == 0x21Cu, "bxCAN FA1R at 0x21C");
_Static_assert(offsetof(bxcan_regs_t, FB) == 0x240u, "bxCAN filter banks at 0x240");

#define BXCAN_MCR_INRQ (1u << 0)
#define BXCAN_MCR_SLEEP (1u << 1)
#define BXCAN_MCR_TXFP (1u << 2)
#define BXCAN_MCR_RFLM (1u << 3)
#define BXCAN_MCR_NART (1u << 4)
#define BXCAN_MCR_AWUM (1u << 5)
#define BXCAN_MCR_ABOM (1u << 6)
#define BXCAN_MCR_TTCM (1u << 7)
#define BXCAN_MCR_RESET (1u << 15)
#define BXCAN_MCR_DBF (1u << 16)

#define BXCAN_MSR_INAK (1u << 0)
#define BXCAN_MSR_SLAK (1u << 1)
#define BXCAN_MSR_ERRI (1u << 2)

#define BXCAN_TSR_RQCP(m) (1u << (8u * (m)))
#define BXCAN_TSR_TXOK(m) (1u << (8u * (m) + 1u))
#define BXCAN_TSR_ALST(m) (1u << (8u * (m) + 2u))
#define BXCAN_TSR_TERR(m) (1u << (8u * (m) + 3u))
#define BXCAN_TSR_ABRQ(m) (1u << (8u * (m) + 7u))
#define BXCAN_TSR_TME(m) (1u << (26u + (m)))
#define BXCAN_TSR_CODE_SHIFT 24u

#define BXCAN_RFR_FMP_MASK 0x3u
#define BXCAN_RFR_FULL (1u << 3)
#define BXCAN_RFR_FOVR (1u << 4)
#define BXCAN_RFR_RFOM (1u << 5)

#define BXCAN_IER_TMEIE (1u << 0)
#define BXCAN_IER_FMPIE0 (1u << 1)
#define BXCAN_IER_FOVIE0 (1u << 3)
#define BXCAN_IER_EWGIE (1u << 8)
#define BXCAN_IER_EPVIE (1u << 9)
#define BXCAN_IER_BOFIE (1u << 10)
#define BXCAN_IER_ERRIE (1u << 15)

#define BXCAN_ESR_EWGF (1u << 0)
#define BXCAN_ESR_EPVF (1u << 1)
#define BXCAN_ESR_BOFF (1u << 2)
#define BXCAN_ESR_LEC_SHIFT 4u
#define BXCAN_ESR_LEC_MASK (7u << 4)
#define BXCAN_ESR_TEC_SHIFT 16u
#define BXCAN_ESR_REC_SHIFT 24u

#define BXCAN_BTR_BRP_SHIFT 0u
#define BXCAN_BTR_TS1_SHIFT 16u
#define BXCAN_BTR_TS2_SHIFT 20u
#define BXCAN_BTR_SJW_SHIFT 24u
#define BXCAN_BTR_LBKM (1u << 30)
#define BXCAN_BTR_SILM (1u << 31)

#define BXCAN_TIR_TXRQ (1u << 0)
#define BXCAN_XIR_RTR (1u << 1)
#define BXCAN_XIR_IDE (1u << 2)
#define BXCAN_XIR_EXID_SHIFT 3u
#define BXCAN_XIR_STID_SHIFT 21u

#define BXCAN_RDTR_FMI_SHIFT 8u
#define BXCAN_FMR_FINIT (1u << 0)
#define BXCAN_FMR_CAN2SB_SHIFT 8u

/* ---- embedded flash interface (RM0090 3.9) ---- */
typedef struct flash_regs {
    STM32_REG ACR;     /* 0x00 */
    STM32_REG KEYR;    /* 0x04 */
    STM32_REG OPTKEYR; /* 0x08 */
    STM32_REG SR;      /* 0x0C */
    STM32_REG CR;      /* 0x10 */
    STM32_REG OPTCR;   /* 0x14 */
} flash_regs_t;

#define FLASH_KEY1 0x45670123u
#define FLASH_KEY2 0xCDEF89ABu
#define FLASH_SR_EOP (1u << 0)
#define FLASH_SR_OPERR (1u << 1)
#define FLASH_SR_WRPERR (1u << 4)
#define FLASH_SR_PGAERR (1u << 5)
#define FLASH_SR_PGPERR (1u << 6)
#define FLASH_SR_PGSERR (1u << 7)
#define FLASH_SR_BSY (1u << 16)
#define FLASH_SR_ERRORS (FLASH_SR_OPERR | FLASH_SR_WRPERR | FLASH_SR_PGAERR | FLASH_SR_PGPERR | FLASH_SR_PGSERR)
#define FLASH_CR_PG (1u << 0)
#define FLASH_CR_SER (1u << 1)
#define FLASH_CR_SNB_SHIFT 3u
#define FLASH_CR_SNB_MASK (0xFu << 3)
#define FLASH_CR_PSIZE_X32 (2u << 8)
#define FLASH_CR_PSIZE_MASK (3u << 8)
#define FLASH_CR_STRT (1u << 16)
#define FLASH_CR_LOCK (1u << 31)
#define FLASH_ACR_LATENCY_5WS 5u
#define FLASH_ACR_PRFTEN (1u << 8)
#define FLASH_ACR_ICEN (1u << 9)
#define FLASH_ACR_DCEN (1u << 10)

/* ---- independent watchdog (RM0090 21.4) ---- */
typedef struct iwdg_regs {
    STM32_REG KR;  /* 0x00 */
    STM32_REG PR;  /* 0x04 */
    STM32_REG RLR; /* 0x08 */
    STM32_REG SR;  /* 0x0C */
} iwdg_regs_t;

#define IWDG_KEY_RELOAD 0xAAAAu
#define IWDG_KEY_ENABLE 0x5555u
#define IWDG_KEY_START 0xCCCCu
#define IWDG_SR_PVU (1u << 0)
#define IWDG_SR_RVU (1u << 1)

/* ---- reset and clock control (RM0090 7.3), the part we touch ---- */
typedef struct rcc_regs {
    STM32_REG CR;         /* 0x00 */
    STM32_REG PLLCFGR;    /* 0x04 */
    STM32_REG CFGR;       /* 0x08 */
    STM32_REG CIR;        /* 0x0C */
    STM32_REG AHB1RSTR;   /* 0x10 */
    STM32_REG AHB2RSTR;   /* 0x14 */
    STM32_REG AHB3RSTR;   /* 0x18 */
    uint32_t reserved0;   /* 0x1C */
    STM32_REG APB1RSTR;   /* 0x20 */
    STM32_REG APB2RSTR;   /* 0x24 */
    uint32_t reserved1[2];/* 0x28 */
    STM32_REG AHB1ENR;    /* 0x30 */
    STM32_REG AHB2ENR;    /* 0x34 */
    STM32_REG AHB3ENR;    /* 0x38 */
    uint32_t reserved2;   /* 0x3C */
    STM32_REG APB1ENR;    /* 0x40 */
    STM32_REG APB2ENR;    /* 0x44 */
    uint32_t reserved3[10];/* 0x48 */
    STM32_REG CSR;        /* 0x74 */
} rcc_regs_t;

#define RCC_CR_HSION (1u << 0)
#define RCC_CR_HSIRDY (1u << 1)
#define RCC_CR_HSEON (1u << 16)
#define RCC_CR_HSERDY (1u << 17)
#define RCC_CR_PLLON (1u << 24)
#define RCC_CR_PLLRDY (1u << 25)
#define RCC_PLLCFGR_SRC_HSE (1u << 22)
#define RCC_CFGR_SW_PLL 2u
#define RCC_CFGR_SWS_MASK (3u << 2)
#define RCC_CFGR_SWS_PLL (2u << 2)
#define RCC_CFGR_PPRE1_DIV4 (5u << 10)
#define RCC_CFGR_PPRE2_DIV2 (4u << 13)
#define RCC_AHB1ENR_GPIOA (1u << 0)
#define RCC_AHB1ENR_GPIOB (1u << 1)
#define RCC_AHB1ENR_GPIOC (1u << 2)
#define RCC_AHB1ENR_GPIOD (1u << 3)
#define RCC_AHB1ENR_GPIOE (1u << 4)
#define RCC_APB1ENR_CAN1 (1u << 25)
#define RCC_APB1ENR_TIM2 (1u << 0)
#define RCC_APB2ENR_TIM1 (1u << 0)
#define RCC_APB2ENR_ADC1 (1u << 8)
#define RCC_CSR_IWDGRSTF (1u << 29)
#define RCC_CSR_RMVF (1u << 24)
#define RCC_CSR_LSION (1u << 0)

/* ---- GPIO (RM0090 8.4) ---- */
typedef struct gpio_regs {
    STM32_REG MODER;
    STM32_REG OTYPER;
    STM32_REG OSPEEDR;
    STM32_REG PUPDR;
    STM32_REG IDR;
    STM32_REG ODR;
    STM32_REG BSRR;
    STM32_REG LCKR;
    STM32_REG AFR[2];
} gpio_regs_t;

/* ---- Cortex-M4 system control: SysTick, SCB, NVIC, DWT ---- */
typedef struct systick_regs {
    STM32_REG CTRL;
    STM32_REG LOAD;
    STM32_REG VAL;
    STM32_REG CALIB;
} systick_regs_t;

#define SYSTICK_CTRL_ENABLE (1u << 0)
#define SYSTICK_CTRL_TICKINT (1u << 1)
#define SYSTICK_CTRL_CLKSOURCE (1u << 2)
#define SYSTICK_CTRL_COUNTFLAG (1u << 16)

/* ---- advanced-control and general-purpose timers (RM0090 17.4, 18.4):
 *      one layout, TIM1/TIM8 use every register, TIM2-5 no RCR/BDTR ---- */
typedef struct tim_regs {
    STM32_REG CR1;   /* 0x00 */
    STM32_REG CR2;   /* 0x04 */
    STM32_REG SMCR;  /* 0x08 */
    STM32_REG DIER;  /* 0x0C */
    STM32_REG SR;    /* 0x10 */
    STM32_REG EGR;   /* 0x14 */
    STM32_REG CCMR1; /* 0x18 */
    STM32_REG CCMR2; /* 0x1C */
    STM32_REG CCER;  /* 0x20 */
    STM32_REG CNT;   /* 0x24 */
    STM32_REG PSC;   /* 0x28 */
    STM32_REG ARR;   /* 0x2C */
    STM32_REG RCR;   /* 0x30 */
    STM32_REG CCR[4]; /* 0x34 */
    STM32_REG BDTR;  /* 0x44 */
    STM32_REG DCR;   /* 0x48 */
    STM32_REG DMAR;  /* 0x4C */
} tim_regs_t;

_Static_assert(offsetof(tim_regs_t, CCR) == 0x34u, "TIM CCR1 at 0x34");
_Static_assert(offsetof(tim_regs_t, BDTR) == 0x44u, "TIM BDTR at 0x44");

#define TIM_CR1_CEN (1u << 0)
#define TIM_CR1_URS (1u << 2)
#define TIM_CR1_DIR (1u << 4)
#define TIM_CR1_CMS_SHIFT 5u
#define TIM_CR1_CMS_MASK (3u << 5)
#define TIM_CR1_CMS_CENTER1 (1u << 5) /* up/down; compare flags counting down */
#define TIM_CR1_ARPE (1u << 7)
#define TIM_CR2_MMS_SHIFT 4u
#define TIM_CR2_MMS_MASK (7u << 4)
#define TIM_CR2_MMS_UPDATE (2u << 4) /* TRGO = update event */
#define TIM_SMCR_SMS_MASK 7u
#define TIM_SMCR_SMS_ENCODER3 3u     /* encoder mode 3: count on TI1 and TI2 edges (x4) */
#define TIM_DIER_UIE (1u << 0)
#define TIM_DIER_BIE (1u << 7)
#define TIM_SR_UIF (1u << 0)
#define TIM_SR_BIF (1u << 7)
#define TIM_EGR_UG (1u << 0)
#define TIM_CCMR_CC1S_TI1 1u         /* CC1 input on TI1 (CC2S: TI2, same value at bit 8) */
#define TIM_CCMR_IC1F_SHIFT 4u
#define TIM_CCMR_IC2F_SHIFT 12u
#define TIM_CCMR_OC1PE (1u << 3)
#define TIM_CCMR_OC1M_SHIFT 4u
#define TIM_CCMR_OC1M_MASK (7u << 4)
#define TIM_CCMR_OCM_PWM1 6u         /* active while CNT < CCR */
#define TIM_CCMR_CH2_SHIFT 8u        /* channel 2 (4) fields are channel 1 (3) << 8 */
#define TIM_CCER_CCE(ch) (1u << (4u * (ch)))       /* ch 0..3 */
#define TIM_CCER_CCP(ch) (2u << (4u * (ch)))
#define TIM_CCER_CCNE(ch) (4u << (4u * (ch)))
#define TIM_BDTR_DTG_MASK 0xFFu
#define TIM_BDTR_OSSI (1u << 10)
#define TIM_BDTR_OSSR (1u << 11)
#define TIM_BDTR_BKE (1u << 12)
#define TIM_BDTR_BKP (1u << 13)
#define TIM_BDTR_AOE (1u << 14)
#define TIM_BDTR_MOE (1u << 15)

/* ---- analog-to-digital converters (RM0090 13.13) ---- */
typedef struct adc_regs {
    STM32_REG SR;      /* 0x00 */
    STM32_REG CR1;     /* 0x04 */
    STM32_REG CR2;     /* 0x08 */
    STM32_REG SMPR1;   /* 0x0C channels 10..18 */
    STM32_REG SMPR2;   /* 0x10 channels 0..9 */
    STM32_REG JOFR[4]; /* 0x14 */
    STM32_REG HTR;     /* 0x24 */
    STM32_REG LTR;     /* 0x28 */
    STM32_REG SQR1;    /* 0x2C */
    STM32_REG SQR2;    /* 0x30 */
    STM32_REG SQR3;    /* 0x34 */
    STM32_REG JSQR;    /* 0x38 */
    STM32_REG JDR[4];  /* 0x3C */
    STM32_REG DR;      /* 0x4C */
} adc_regs_t;

typedef struct adc_common_regs {
    STM32_REG CSR; /* 0x300 from ADC1 */
    STM32_REG CCR; /* 0x304 */
    STM32_REG CDR; /* 0x308 */
} adc_common_regs_t;

_Static_assert(offsetof(adc_regs_t, JSQR) == 0x38u, "ADC JSQR at 0x38");
_Static_assert(offsetof(adc_regs_t, DR) == 0x4Cu, "ADC DR at 0x4C");

#define ADC_SR_JEOC (1u << 2)
#define ADC_SR_JSTRT (1u << 3)
#define ADC_CR1_JEOCIE (1u << 7)
#define ADC_CR1_SCAN (1u << 8)
#define ADC_CR2_ADON (1u << 0)
#define ADC_CR2_JEXTSEL_SHIFT 16u
#define ADC_CR2_JEXTSEL_MASK (0xFu << 16)
#define ADC_JEXTSEL_TIM1_TRGO 1u
#define ADC_CR2_JEXTEN_SHIFT 20u
#define ADC_CR2_JEXTEN_MASK (3u << 20)
#define ADC_JEXTEN_RISING 1u
#define ADC_CR2_JSWSTART (1u << 22)
#define ADC_JSQR_JL_SHIFT 20u        /* JL = conversions - 1 */
#define ADC_JSQR_JSQ_SHIFT(k) (5u * (k)) /* JSQ1..JSQ4: k = 0..3; n = JL + 1 conversions run JSQ(5-n)..JSQ4 into JDR1..JDRn */
#define ADC_SMP_3_CYCLES 0u
#define ADC_SMP_15_CYCLES 1u
#define ADC_CCR_ADCPRE_SHIFT 16u
#define ADC_CCR_ADCPRE_DIV4 (1u << 16)
#define ADC_CCR_TSVREFE (1u << 23)
#define ADC_CH_TEMP 16u              /* ADC1 IN16: temperature sensor */

/* Peripheral addresses (RM0090 2.3 memory map). */
#define STM32_CAN1_BASE 0x40006400u
#define STM32_CAN2_BASE 0x40006800u
#define STM32_FLASH_R_BASE 0x40023C00u
#define STM32_IWDG_BASE 0x40003000u
#define STM32_RCC_BASE 0x40023800u
#define STM32_TIM1_BASE 0x40010000u
#define STM32_TIM2_BASE 0x40000000u
#define STM32_ADC1_BASE 0x40012000u
#define STM32_ADC_COMMON_BASE 0x40012300u
#define STM32_GPIOC_BASE 0x40020800u
#define STM32_GPIOA_BASE 0x40020000u
#define STM32_GPIOB_BASE 0x40020400u
#define STM32_GPIOD_BASE 0x40020C00u
#define STM32_GPIOE_BASE 0x40021000u
#define STM32_SYSTICK_BASE 0xE000E010u
#define STM32_NVIC_ISER_BASE 0xE000E100u
#define STM32_SCB_CPACR 0xE000ED88u
#define STM32_SCB_AIRCR 0xE000ED0Cu
#define STM32_SCB_VTOR 0xE000ED08u
#define STM32_DBGMCU_CR 0xE0042004u
#define STM32_DBGMCU_IDCODE 0xE0042000u

#define STM32_FLASH_BASE 0x08000000u

#endif /* STM32F4_REGS_H */
