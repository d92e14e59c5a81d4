/*
 * arm_mcu.c - the STM32F407 model around Unicorn (see arm_mcu.h).
 *
 * Time: m->cyc counts 168 MHz cycles since power-on, one per instruction.
 * A block hook adds a translation block's instruction count (decoded once
 * per block address and cached) when the block is entered, and stops the
 * CPU before the first block entered at or after the next event (a SysTick
 * wrap, a CAN frame's last bit, a flash operation's end, the watchdog's
 * expiry) or when an interrupt can be taken; in the block that crosses the
 * event, the clock the peripherals read stops at the event (m->over holds
 * the rest until the block ends), so no register shows time past an event
 * not yet delivered. Between runs the loop delivers the events, enters
 * exceptions (the frame of PM0214 2.3.7, FP frame when CONTROL.FPCA) and
 * skips WFI sleep and flash stalls to the next event; the block hook does
 * the same itself where the CPU can go on (serve_here). Exception return
 * arrives as Unicorn's EXCP_EXCEPTION_EXIT (intno 8) and is unstacked in the
 * interrupt hook.
 */
#include "arm_mcu.h"

#include <elf.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include <unicorn/unicorn.h>

/* ---- memory map (RM0090 2.3, PM0214 4.1) -------------------------------- */
#define FLASH_BASE 0x08000000u
#define FLASH_SIZE 0x100000u
#define NVM_BASE 0x08004000u /* sectors 1 and 2: MMIO so programming is seen */
#define NVM_SIZE 0x8000u
#define CODE_BASE 0x0800C000u
#define SECTOR0_SIZE 0x4000u
#define SRAM_BASE 0x20000000u
#define SRAM_SIZE 0x20000u
#define CCM_BASE 0x10000000u
#define CCM_SIZE 0x10000u
#define PERIPH_BASE 0x40000000u
#define PERIPH_SIZE 0x80000u /* APB1, APB2, AHB1 */
#define SCS_BASE 0xE000E000u
#define SCS_SIZE 0x1000u
#define DWT_BASE 0xE0001000u
#define DBGMCU_BASE 0xE0042000u
#define NEVER_PC 0x00100000u /* uc_emu_start's "until": never executed */

/* peripheral offsets from PERIPH_BASE */
#define P_IWDG 0x3000u
#define P_CAN1 0x6400u
#define P_GPIO 0x20000u
#define P_GPIO_STRIDE 0x400u
#define P_GPIO_PORTS 9u
#define P_RCC 0x23800u
#define P_FLASH 0x23C00u
#define P_BLOCK 0x400u
#define GPIO_IDR 0x10u
#define GPIO_PORT_E 4u

/* RCC (RM0090 7.3) */
#define RCC_CR 0x00u
#define RCC_PLLCFGR 0x04u
#define RCC_CFGR 0x08u
#define RCC_CSR 0x74u
#define RCC_CR_RESET 0x00000083u
#define RCC_PLLCFGR_RESET 0x24003010u
#define RCC_CSR_RESET 0x0E000000u
#define RCC_CSR_RMVF (1u << 24)
#define RCC_CSR_FLAGS 0xFE000000u
#define RCC_CSR_PORRSTF (1u << 27)
#define RCC_CSR_PINRSTF (1u << 26)
#define RCC_CSR_SFTRSTF (1u << 28)
#define RCC_CSR_IWDGRSTF (1u << 29)
#define RCC_CSR_LSION 1u
#define RCC_CSR_LSIRDY 2u

/* FLASH interface (RM0090 3.9) */
#define FL_ACR 0x00u
#define FL_KEYR 0x04u
#define FL_OPTKEYR 0x08u
#define FL_SR 0x0Cu
#define FL_CR 0x10u
#define FL_OPTCR 0x14u
#define FL_KEY1 0x45670123u
#define FL_KEY2 0xCDEF89ABu
#define FL_SR_EOP (1u << 0)
#define FL_SR_OPERR (1u << 1)
#define FL_SR_WRPERR (1u << 4)
#define FL_SR_PGAERR (1u << 5)
#define FL_SR_PGPERR (1u << 6)
#define FL_SR_PGSERR (1u << 7)
#define FL_SR_BSY (1u << 16)
#define FL_SR_W1C 0xF3u
#define FL_CR_PG (1u << 0)
#define FL_CR_SER (1u << 1)
#define FL_CR_MER (1u << 2)
#define FL_CR_SNB_SHIFT 3u
#define FL_CR_PSIZE_SHIFT 8u
#define FL_CR_STRT (1u << 16)
#define FL_CR_LOCK (1u << 31)
#define FL_CR_MASK 0x8301FFFFu
/* DS8626 "Flash memory programming" typical times at x32 */
#define FL_PROGRAM_US 16u
#define FL_ERASE16_US 250000u
#define FL_ERASE64_US 550000u
#define FL_ERASE128_US 1000000u

/* IWDG (RM0090 21.4) */
#define IW_KR 0x0u
#define IW_PR 0x4u
#define IW_RLR 0x8u
#define IW_SR 0xCu
#define IW_KEY_START 0xCCCCu
#define IW_KEY_ACCESS 0x5555u
#define IW_KEY_RELOAD 0xAAAAu
#define LSI_HZ 32000u
#define IW_SR_LSI_PERIODS 5u

/* bxCAN (RM0090 32.9) */
#define CAN_MCR 0x000u
#define CAN_MSR 0x004u
#define CAN_TSR 0x008u
#define CAN_RF0R 0x00Cu
#define CAN_RF1R 0x010u
#define CAN_IER 0x014u
#define CAN_ESR 0x018u
#define CAN_BTR 0x01Cu
#define CAN_TX0 0x180u
#define CAN_RX0 0x1B0u
#define CAN_FMR 0x200u
#define CAN_FM1R 0x204u
#define CAN_FS1R 0x20Cu
#define CAN_FFA1R 0x214u
#define CAN_FA1R 0x21Cu
#define CAN_FB0 0x240u
#define CAN_BANKS 28u
#define MCR_INRQ (1u << 0)
#define MCR_SLEEP (1u << 1)
#define MCR_TXFP (1u << 2)
#define MCR_RFLM (1u << 3)
#define MCR_NART (1u << 4)
#define MCR_ABOM (1u << 6)
#define MCR_RESET (1u << 15)
#define MCR_RESET_VAL 0x00010002u
#define MSR_INAK (1u << 0)
#define MSR_SLAK (1u << 1)
#define MSR_ERRI (1u << 2)
#define MSR_TXM (1u << 8)
#define MSR_RXM (1u << 9)
#define MSR_RX (1u << 11)
#define TSR_RQCP(m) (1u << (8u * (m)))
#define TSR_TXOK(m) (2u << (8u * (m)))
#define TSR_TERR(m) (8u << (8u * (m)))
#define TSR_ABRQ(m) (0x80u << (8u * (m)))
#define TSR_TME(m) (1u << (26u + (m)))
#define TIR_TXRQ 1u
#define RFR_FMP 3u
#define RFR_FULL (1u << 3)
#define RFR_FOVR (1u << 4)
#define RFR_RFOM (1u << 5)
#define IER_TMEIE (1u << 0)
#define IER_FMPIE(f) (1u << (1u + 3u * (f)))
#define IER_FFIE(f) (1u << (2u + 3u * (f)))
#define IER_FOVIE(f) (1u << (3u + 3u * (f)))
#define IER_ERRIE (1u << 15)
#define IER_EWGIE (1u << 8)
#define IER_EPVIE (1u << 9)
#define IER_BOFIE (1u << 10)
#define ESR_EWGF (1u << 0)
#define ESR_EPVF (1u << 1)
#define ESR_BOFF (1u << 2)
#define ESR_LEC_ACK 3u
#define BTR_RESET 0x01230000u
#define BTR_LBKM (1u << 30)
#define BTR_SILM (1u << 31)
#define FMR_FINIT 1u
#define FMR_RESET 0x2A1C0E01u
#define CAN_FIFO_DEPTH 3u
#define CAN_SOF_TO_IFS_STD 47u /* frame bits without data, no stuffing (RM0090 fig. 343) */
#define CAN_SOF_TO_IFS_EXT 67u
#define CAN_RECOVERY_BITS (128u * 11u)
#define CAN_SYNC_BITS 11u
#define TEC_ACK_ERROR 8u

/* IRQ numbers (RM0090 table 61) */
#define IRQ_CAN1_TX 19u
#define IRQ_CAN1_RX0 20u
#define IRQ_CAN1_RX1 21u
#define IRQ_CAN1_SCE 22u
#define IRQ_FLASH 4u
#define N_IRQ 82u
#define N_EXC (16u + N_IRQ)
#define EXC_NMI 2u
#define EXC_HARDFAULT 3u
#define EXC_SVC 11u
#define EXC_PENDSV 14u
#define EXC_SYSTICK 15u
#define EXC_ENTRY_CYCLES 12u
#define EXC_EXIT_CYCLES 12u
#define MAX_NEST 32

/* SCS offsets from SCS_BASE (PM0214 4) */
#define ST_CTRL 0x010u
#define ST_LOAD 0x014u
#define ST_VAL 0x018u
#define ST_CALIB 0x01Cu
#define NV_ISER 0x100u
#define NV_ICER 0x180u
#define NV_ISPR 0x200u
#define NV_ICPR 0x280u
#define NV_IABR 0x300u
#define NV_IPR 0x400u
#define SCB_CPUID 0xD00u
#define SCB_ICSR 0xD04u
#define SCB_VTOR 0xD08u
#define SCB_AIRCR 0xD0Cu
#define SCB_SCR 0xD10u
#define SCB_CCR 0xD14u
#define SCB_SHPR 0xD18u
#define SCB_SHCSR 0xD24u
#define SCB_CPACR 0xD88u
#define NV_STIR 0xF00u
#define FP_FPCCR 0xF34u
#define CPUID_M4_R0P1 0x410FC241u
#define CCR_RESET 0x00000200u
#define FPCCR_RESET 0xC0000000u
#define AIRCR_VECTKEY 0x05FAu
#define AIRCR_READKEY 0xFA050000u
#define AIRCR_SYSRESETREQ (1u << 2)
#define ICSR_PENDSTSET (1u << 26)
#define ICSR_PENDSTCLR (1u << 25)
#define ICSR_PENDSVSET (1u << 28)
#define ICSR_PENDSVCLR (1u << 27)
#define ICSR_ISRPENDING (1u << 22)
#define ST_ENABLE 1u
#define ST_TICKINT 2u
#define ST_CLKSOURCE 4u
#define ST_COUNTFLAG (1u << 16)
#define ST_CALIB_VAL 0x40002903u /* NOREF, TENMS = 10499 (HCLK/8 = 21 MHz on F4) */
#define DWT_CTRL 0x0u
#define DWT_CYCCNT 0x4u
#define DBG_IDCODE_F407 0x10076413u
#define CONTROL_SPSEL 2u
#define CONTROL_FPCA 4u
#define XPSR_ALIGN (1u << 9)
#define XPSR_T (1u << 24)
#define XPSR_IT (0x3u << 25 | 0xFCu << 8) /* ITSTATE[1:0], ITSTATE[7:2] */
#define INSN_WFI 0xBF30u
#define INSN_WFE 0xBF20u
#define EXCP_EXCEPTION_EXIT 8
#define EXCP_PREFETCH_ABORT 3
#define EXC_RETURN_MIN 0xFFFFFF00u
#define INSN_IT_MASK 0xFF00u /* IT: 0xBFxy, mask y != 0 (y == 0: the hints) */
#define INSN_IT 0xBF00u
#define T32_FIRST_MIN 0x1Du /* top 5 bits of a 32-bit instruction's first halfword */
#define BLK_CACHE 16384u /* direct-mapped by halfword address (power of two): 32 KiB of code without a clash */

/* A translation block (Unicorn's, from its start address): its instruction
 * count and the IT state it leaves when entered outside an IT block. */
typedef struct {
    uint32_t addr, size; /* size in bytes; 0: empty slot */
    uint16_t n;
    uint8_t it_out;
    bool marks; /* holds a step marker (then walked at every entry) */
    bool wfi;   /* starts with WFI (the block hook sleeps there: sleep_here) */
} blk_t;

typedef struct {
    uint32_t tir, tdtr, tdlr, tdhr;
} can_mb_t;

typedef struct {
    hal_can_frame_t f;
    uint64_t at; /* cycle of its last bit */
} can_wire_t;

typedef struct {
    uint32_t mcr, msr, tsr, ier, esr, btr;
    uint32_t rfr[2];
    uint32_t fmr, fm1r, fs1r, ffa1r, fa1r;
    uint32_t fb[CAN_BANKS][2];
    can_mb_t tx[3];
    uint32_t tx_seq[3]; /* request order, for TXFP */
    uint32_t seq;
    can_mb_t rx[2][CAN_FIFO_DEPTH];
    uint32_t fmp[2];
    int tx_busy;        /* mailbox on the wire, -1 none */
    uint64_t tx_done;   /* its last bit */
    uint64_t init_leave; /* INAK drops at this cycle (0: no request) */
    bool bus_off;
    uint32_t tec, rec;
    can_wire_t q[AM_CAN_QUEUE];
    int q_head, q_n;
    uint64_t wire_free;
} can_t;

struct am_mcu {
    am_config_t cfg;
    uc_engine *uc;
    uint8_t *flash, *sram, *ccm;
    uint32_t periph[PERIPH_SIZE / 4u]; /* plain registers of unmodelled blocks */
    uint64_t cyc, budget;
    uint64_t over; /* cycles of the running block past the budget (see Time) */
    uint64_t until; /* am_run_until's end */
    bool stop_req;
    bool stop_at_code; /* --count-check: the code hook stops (exact PC) */
    uint32_t chk_pc, chk_end, chk_it; /* --count-check: next instruction of the block */
    uint32_t it_left; /* instructions left in the current IT block */
    blk_t blk[BLK_CACHE]; /* instruction counts per translation block */
    uint32_t reset_pending; /* RCC_CSR flag of a reset the run loop does */
    bool sleeping, frozen;
    uint64_t stall_until; /* flash busy: the core waits on its fetches */
    am_stats_t st;
    /* core */
    uint8_t prio[N_EXC];
    uint32_t pend[4], ena[4];
    uint8_t active[MAX_NEST];
    int n_active;
    bool irq_poll;
    uint32_t vtor, aircr_prigroup, scr, ccr, shcsr, cpacr, fpccr;
    uint32_t st_ctrl, st_load, st_v0;
    uint64_t st_base, st_next;
    bool st_countflag;
    uint32_t dwt_ctrl;
    uint32_t dbg_cr, dbg_apb1, dbg_apb2;
    /* RCC, flash, IWDG, GPIO */
    uint32_t rcc_cr, rcc_pllcfgr, rcc_cfgr, rcc_csr;
    uint32_t fl_acr, fl_sr, fl_cr, fl_key_state, fl_optcr;
    bool fl_key_fail;
    uint32_t fl_op_sector; /* erase in progress: sector+1 */
    uint64_t fl_done;
    uint32_t fl_ops;
    bool iw_running, iw_access;
    uint32_t iw_pr, iw_rlr, iw_pr_next, iw_rlr_next;
    uint64_t iw_expire, iw_sr_busy;
    uint32_t gpio[P_GPIO_PORTS][P_BLOCK / 4u];
    can_t can;
    int nvm_fd;
    uint32_t mark_ctrl, mark_cur, mark_model;
    uint64_t mark_ctrl_at, mark_cur_at;
    int mark_state; /* 0 none, 1 in control step, 2 in current step */
    aj_t jio; /* TIM1, TIM2, ADC1 and the joint board (arm_jointio.c) */
};

static void sched(am_mcu_t *m, uint64_t at)
{
    if (at < m->budget) m->budget = at;
}

static uint32_t rd32(const uint8_t *p) { return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24; }

/* ---- exceptions ------------------------------------------------------------ */

static bool bit_get(const uint32_t *v, uint32_t n) { return (v[n / 32u] >> (n % 32u)) & 1u; }
static void bit_set(uint32_t *v, uint32_t n) { v[n / 32u] |= 1u << (n % 32u); }
static void bit_clr(uint32_t *v, uint32_t n) { v[n / 32u] &= ~(1u << (n % 32u)); }

static void pend(am_mcu_t *m, uint32_t exc)
{
    bit_set(m->pend, exc);
    m->irq_poll = true;
    sched(m, m->cyc); /* look at it at the next block boundary */
}

static void pend_irq(am_mcu_t *m, uint32_t irq) { pend(m, 16u + irq); }
static void jio_pend(void *ctx, uint32_t irq) { pend_irq(ctx, irq); }

/* Group priority (PRIGROUP, 4 implemented bits); NMI/HardFault negative. */
static int group_prio(const am_mcu_t *m, uint32_t exc)
{
    if (exc == EXC_NMI) return -2;
    if (exc == EXC_HARDFAULT) return -1;
    uint32_t sub_bits = m->aircr_prigroup + 1u;
    uint32_t mask = sub_bits >= 8u ? 0u : (0xFFu << sub_bits) & 0xF0u;
    return (int)(m->prio[exc] & mask);
}

static bool exc_enabled(const am_mcu_t *m, uint32_t exc)
{
    return exc < 16u || bit_get(m->ena, exc - 16u);
}

static int exec_prio(const am_mcu_t *m)
{
    int p = 256;
    for (int i = 0; i < m->n_active; i++) {
        int g = group_prio(m, m->active[i]);
        if (g < p) p = g;
    }
    return p;
}

/* The pending exception to take now (0: none); mask: PRIMASK/BASEPRI apply. */
static uint32_t exc_pick(am_mcu_t *m, bool masked)
{
    uint32_t best = 0;
    int best_p = 1000;
    bool any = false;
    for (uint32_t w = 0; w < 4u; w++) {
        uint32_t bits = m->pend[w];
        while (bits) {
            uint32_t e = 32u * w + (uint32_t)__builtin_ctz(bits);
            bits &= bits - 1u;
            if (e >= N_EXC || !exc_enabled(m, e)) continue;
            any = true;
            int p = group_prio(m, e);
            if (p < best_p) {
                best_p = p;
                best = e;
            }
        }
    }
    if (!any) {
        m->irq_poll = false;
        return 0;
    }
    int limit = exec_prio(m);
    if (masked && best_p >= 0) {
        uint32_t primask = 0, basepri = 0;
        uc_reg_read(m->uc, UC_ARM_REG_PRIMASK, &primask);
        if (primask & 1u) return 0;
        uc_reg_read(m->uc, UC_ARM_REG_BASEPRI, &basepri);
        if ((basepri & 0xF0u) != 0u && (int)(basepri & 0xF0u) < limit) limit = (int)(basepri & 0xF0u);
    }
    return best_p < limit ? best : 0;
}

static void fix_hflags(am_mcu_t *m)
{
    /* Unicorn 2.0/2.1 on M4: an IPSR write does not rebuild the cached
     * flags; writing APSR back does (arm_in_the_loop.md section 1). */
    uint32_t nzcv = 0;
    uc_reg_read(m->uc, UC_ARM_REG_APSR_NZCV, &nzcv);
    uc_reg_write(m->uc, UC_ARM_REG_APSR_NZCV, &nzcv);
}

static int exc_enter(am_mcu_t *m, uint32_t exc, uint32_t pc)
{
    uc_engine *uc = m->uc;
    uint32_t r[8], control = 0, ipsr = 0, sp = 0;
    /* pc: the return address (from the block hook, Unicorn's PC register
     * may still hold an earlier block's) */
    static const int regs[8] = {UC_ARM_REG_R0, UC_ARM_REG_R1, UC_ARM_REG_R2, UC_ARM_REG_R3,
                                UC_ARM_REG_R12, UC_ARM_REG_LR, UC_ARM_REG_PC, UC_ARM_REG_XPSR};
    for (int i = 0; i < 8; i++)
        if (i != 6) uc_reg_read(uc, regs[i], &r[i]);
    r[6] = pc & ~1u;
    uc_reg_read(uc, UC_ARM_REG_CONTROL, &control);
    uc_reg_read(uc, UC_ARM_REG_IPSR, &ipsr);
    if ((ipsr & 0x1FFu) == 0u && (control & CONTROL_SPSEL)) {
        m->st.lockup = "exception from thread mode on PSP (not modelled)";
        return -1;
    }
    uc_reg_read(uc, UC_ARM_REG_SP, &sp);
    bool fp = (control & CONTROL_FPCA) != 0u;
    uint32_t size = fp ? 0x68u : 0x20u;
    uint32_t align = sp & 4u;
    sp = (sp - size) & ~7u;
    r[7] = (r[7] & ~XPSR_ALIGN) | XPSR_T | (align ? XPSR_ALIGN : 0u);
    uint32_t frame[26];
    memcpy(frame, r, sizeof r);
    if (fp) {
        for (int i = 0; i < 16; i++) uc_reg_read(uc, UC_ARM_REG_S0 + i, &frame[8 + i]);
        uc_reg_read(uc, UC_ARM_REG_FPSCR, &frame[24]);
        frame[25] = 0;
    }
    if (uc_mem_write(uc, sp, frame, size) != UC_ERR_OK) {
        m->st.lockup = "stack overflow on exception entry";
        return -1;
    }
    bool handler = (ipsr & 0x1FFu) != 0u;
    uint32_t lr = handler ? 0xFFFFFFF1u : 0xFFFFFFF9u;
    if (fp) lr &= ~0x10u;
    uint32_t vec = 0;
    uint32_t vaddr = m->vtor + 4u * exc;
    if (uc_mem_read(uc, vaddr < SECTOR0_SIZE ? FLASH_BASE + vaddr : vaddr, &vec, 4) != UC_ERR_OK) {
        m->st.lockup = "vector table unreadable";
        return -1;
    }
    uc_reg_write(uc, UC_ARM_REG_SP, &sp);
    uc_reg_write(uc, UC_ARM_REG_LR, &lr);
    uc_reg_write(uc, UC_ARM_REG_IPSR, &exc);
    control &= ~CONTROL_FPCA;
    uc_reg_write(uc, UC_ARM_REG_CONTROL, &control);
    fix_hflags(m);
    uc_reg_write(uc, UC_ARM_REG_PC, &vec);
    if (m->cfg.verbose >= 2)
        fprintf(stderr, "arm_node: %llu enter %u from pc 0x%08x sp 0x%08x fp %d lr 0x%08x [%08x %08x %08x %08x %08x %08x]\n", (unsigned long long)m->cyc,
                exc, r[6], sp, fp, lr, r[0], r[1], r[2], r[3], r[4], r[5]);
    bit_clr(m->pend, exc);
    if (m->n_active < MAX_NEST) m->active[m->n_active++] = (uint8_t)exc;
    m->cyc += EXC_ENTRY_CYCLES;
    m->st.busy_cycles += EXC_ENTRY_CYCLES;
    m->st.irqs++;
    m->sleeping = false;
    return 0;
}

/* EXC_RETURN reached (Unicorn intno 8; or 3 at 0xFFFFFFxx on an M4 whose
 * flags were not rebuilt). */
static void exc_return(am_mcu_t *m, uint32_t exc_return)
{
    uc_engine *uc = m->uc;
    uint32_t sp = 0, control = 0;
    m->cyc += m->over; /* the returning block is over */
    m->over = 0;
    bool psp = (exc_return & 4u) != 0u;
    bool fp = (exc_return & 0x10u) == 0u;
    uc_reg_read(uc, psp ? UC_ARM_REG_PSP : UC_ARM_REG_MSP, &sp);
    uint32_t size = fp ? 0x68u : 0x20u;
    uint32_t frame[26];
    if (uc_mem_read(uc, sp, frame, size) != UC_ERR_OK) {
        m->st.lockup = "exception return: stack unreadable";
        uc_emu_stop(uc);
        return;
    }
    static const int regs[6] = {UC_ARM_REG_R0, UC_ARM_REG_R1, UC_ARM_REG_R2, UC_ARM_REG_R3,
                                UC_ARM_REG_R12, UC_ARM_REG_LR};
    for (int i = 0; i < 6; i++) uc_reg_write(uc, regs[i], &frame[i]);
    if (fp) {
        for (int i = 0; i < 16; i++) uc_reg_write(uc, UC_ARM_REG_S0 + i, &frame[8 + i]);
        uc_reg_write(uc, UC_ARM_REG_FPSCR, &frame[24]);
    }
    sp += size + ((frame[7] & XPSR_ALIGN) ? 4u : 0u);
    if (m->n_active > 0) m->n_active--;
    uint32_t xpsr = frame[7] & ~XPSR_ALIGN;
    uint32_t ipsr = xpsr & 0x1FFu;
    uc_reg_write(uc, psp ? UC_ARM_REG_PSP : UC_ARM_REG_MSP, &sp);
    uc_reg_write(uc, UC_ARM_REG_XPSR, &xpsr);
    uc_reg_write(uc, UC_ARM_REG_IPSR, &ipsr);
    uc_reg_read(uc, UC_ARM_REG_CONTROL, &control);
    control = fp ? (control | CONTROL_FPCA) : (control & ~CONTROL_FPCA);
    uc_reg_write(uc, UC_ARM_REG_CONTROL, &control);
    fix_hflags(m);
    uint32_t pc = frame[6] | 1u;
    uc_reg_write(uc, UC_ARM_REG_PC, &pc);
    if (m->cfg.verbose >= 2)
        fprintf(stderr, "arm_node: %llu return 0x%08x to pc 0x%08x sp 0x%08x xpsr 0x%08x [%08x %08x %08x %08x %08x %08x]\n", (unsigned long long)m->cyc,
                exc_return, pc, sp, xpsr, frame[0], frame[1], frame[2], frame[3], frame[4], frame[5]);
    m->cyc += EXC_EXIT_CYCLES;
    m->st.busy_cycles += EXC_EXIT_CYCLES;
    if (m->pend[0] | m->pend[1] | m->pend[2] | m->pend[3]) {
        m->irq_poll = true; /* tail-chain at the next block */
        sched(m, m->cyc);
    }
}

/* ---- SysTick (PM0214 4.5) ---------------------------------------------------- */

static uint64_t st_div(const am_mcu_t *m) { return (m->st_ctrl & ST_CLKSOURCE) ? 1u : 8u; }

static uint32_t st_val(const am_mcu_t *m)
{
    if (!(m->st_ctrl & ST_ENABLE)) return m->st_v0;
    uint64_t t = (m->cyc - m->st_base) / st_div(m);
    if (t <= m->st_v0) return (uint32_t)(m->st_v0 - t);
    uint64_t p = (uint64_t)m->st_load + 1u;
    return m->st_load - (uint32_t)((t - m->st_v0 - 1u) % p);
}

/* Re-base the counter at the current value (after a register write). */
static void st_rebase(am_mcu_t *m, uint32_t v0)
{
    m->st_v0 = v0;
    m->st_base = m->cyc;
    if ((m->st_ctrl & ST_ENABLE) && m->st_load > 0u) {
        uint64_t first = v0 > 0u ? v0 : (uint64_t)m->st_load + 1u;
        m->st_next = m->st_base + first * st_div(m);
        sched(m, m->st_next);
    } else {
        m->st_next = UINT64_MAX;
    }
}

static void st_event(am_mcu_t *m)
{
    while (m->st_next <= m->cyc) {
        m->st_countflag = true;
        if (m->st_ctrl & ST_TICKINT) pend(m, EXC_SYSTICK);
        m->st_next += ((uint64_t)m->st_load + 1u) * st_div(m);
    }
}

/* ---- SCS, DWT, DBGMCU ------------------------------------------------------- */

static void request_reset(am_mcu_t *m, uint32_t why);

static uint64_t scs_read(uc_engine *uc, uint64_t off, unsigned size, void *ud)
{
    (void)uc;
    (void)size;
    am_mcu_t *m = ud;
    uint32_t o = (uint32_t)off & ~3u;
    uint32_t v = 0;
    if (o >= NV_IPR && o < NV_IPR + N_IRQ) {
        uint32_t b = o - NV_IPR;
        for (uint32_t i = 0; i < 4u && b + i < N_IRQ; i++) v |= (uint32_t)m->prio[16u + b + i] << (8u * i);
    } else if (o >= SCB_SHPR && o < SCB_SHPR + 12u) {
        uint32_t b = o - SCB_SHPR + 4u;
        for (uint32_t i = 0; i < 4u; i++) v |= (uint32_t)m->prio[b + i] << (8u * i);
    } else if (o >= NV_ISER && o < NV_ISER + 12u) {
        v = m->ena[(o - NV_ISER) / 4u];
    } else if (o >= NV_ICER && o < NV_ICER + 12u) {
        v = m->ena[(o - NV_ICER) / 4u];
    } else if (o >= NV_ISPR && o < NV_ISPR + 12u) {
        uint32_t w = (o - NV_ISPR) / 4u;
        for (uint32_t i = 0; i < 32u && 32u * w + i < N_IRQ; i++) v |= (uint32_t)bit_get(m->pend, 16u + 32u * w + i) << i;
    } else if (o >= NV_ICPR && o < NV_ICPR + 12u) {
        uint32_t w = (o - NV_ICPR) / 4u;
        for (uint32_t i = 0; i < 32u && 32u * w + i < N_IRQ; i++) v |= (uint32_t)bit_get(m->pend, 16u + 32u * w + i) << i;
    } else if (o >= NV_IABR && o < NV_IABR + 12u) {
        for (int i = 0; i < m->n_active; i++) {
            uint32_t e = m->active[i];
            if (e >= 16u && (e - 16u) / 32u == (o - NV_IABR) / 4u) v |= 1u << ((e - 16u) % 32u);
        }
    } else {
        switch (o) {
        case ST_CTRL:
            v = m->st_ctrl | (m->st_countflag ? ST_COUNTFLAG : 0u);
            m->st_countflag = false; /* cleared by reading */
            break;
        case ST_LOAD: v = m->st_load; break;
        case ST_VAL: v = st_val(m); break;
        case ST_CALIB: v = ST_CALIB_VAL; break;
        case SCB_CPUID: v = CPUID_M4_R0P1; break;
        case SCB_ICSR: {
            uint32_t active = m->n_active ? m->active[m->n_active - 1] : 0u;
            uint32_t pending = exc_pick(m, false);
            v = active | (pending << 12) | (bit_get(m->pend, EXC_SYSTICK) ? ICSR_PENDSTSET : 0u) |
                (bit_get(m->pend, EXC_PENDSV) ? ICSR_PENDSVSET : 0u) |
                ((m->pend[0] >> 16 | m->pend[1] | m->pend[2] | m->pend[3]) ? ICSR_ISRPENDING : 0u);
            break;
        }
        case SCB_VTOR: v = m->vtor; break;
        case SCB_AIRCR: v = AIRCR_READKEY | (m->aircr_prigroup << 8); break;
        case SCB_SCR: v = m->scr; break;
        case SCB_CCR: v = m->ccr; break;
        case SCB_SHCSR: v = m->shcsr; break;
        case SCB_CPACR: v = m->cpacr; break;
        case FP_FPCCR: v = m->fpccr; break;
        default: v = 0; break;
        }
    }
    return v >> (8u * ((uint32_t)off & 3u));
}

static void scs_write(uc_engine *uc, uint64_t off, unsigned size, uint64_t value, void *ud)
{
    (void)uc;
    am_mcu_t *m = ud;
    uint32_t o = (uint32_t)off;
    uint32_t v = (uint32_t)value;
    if (o >= NV_IPR && o < NV_IPR + N_IRQ) {
        for (uint32_t i = 0; i < size && o - NV_IPR + i < N_IRQ; i++)
            m->prio[16u + o - NV_IPR + i] = (uint8_t)((v >> (8u * i)) & 0xF0u);
        m->irq_poll = true;
        sched(m, m->cyc);
        return;
    }
    if (o >= SCB_SHPR && o < SCB_SHPR + 12u) {
        for (uint32_t i = 0; i < size; i++) m->prio[o - SCB_SHPR + 4u + i] = (uint8_t)((v >> (8u * i)) & 0xF0u);
        m->irq_poll = true;
        sched(m, m->cyc);
        return;
    }
    o &= ~3u;
    if (o >= NV_ISER && o < NV_ISER + 12u) {
        m->ena[(o - NV_ISER) / 4u] |= v;
    } else if (o >= NV_ICER && o < NV_ICER + 12u) {
        m->ena[(o - NV_ICER) / 4u] &= ~v;
    } else if (o >= NV_ISPR && o < NV_ISPR + 12u) {
        for (uint32_t i = 0; i < 32u; i++)
            if (v & (1u << i)) pend_irq(m, 32u * ((o - NV_ISPR) / 4u) + i);
    } else if (o >= NV_ICPR && o < NV_ICPR + 12u) {
        for (uint32_t i = 0; i < 32u; i++)
            if (v & (1u << i)) bit_clr(m->pend, 16u + 32u * ((o - NV_ICPR) / 4u) + i);
    } else {
        switch (o) {
        case ST_CTRL: {
            uint32_t cur = st_val(m);
            m->st_ctrl = v & (ST_ENABLE | ST_TICKINT | ST_CLKSOURCE);
            st_rebase(m, cur);
            break;
        }
        case ST_LOAD: {
            uint32_t cur = st_val(m);
            m->st_load = v & 0xFFFFFFu;
            st_rebase(m, cur);
            break;
        }
        case ST_VAL:
            m->st_countflag = false;
            st_rebase(m, 0); /* any write clears it */
            break;
        case SCB_ICSR:
            if (v & ICSR_PENDSTSET) pend(m, EXC_SYSTICK);
            if (v & ICSR_PENDSTCLR) bit_clr(m->pend, EXC_SYSTICK);
            if (v & ICSR_PENDSVSET) pend(m, EXC_PENDSV);
            if (v & ICSR_PENDSVCLR) bit_clr(m->pend, EXC_PENDSV);
            break;
        case SCB_VTOR: m->vtor = v & 0xFFFFFE00u; break;
        case SCB_AIRCR:
            if ((v >> 16) == AIRCR_VECTKEY) {
                m->aircr_prigroup = (v >> 8) & 7u;
                if (v & AIRCR_SYSRESETREQ) request_reset(m, RCC_CSR_SFTRSTF);
            }
            break;
        case SCB_SCR: m->scr = v & 0x16u; break;
        case SCB_CCR: m->ccr = v; break;
        case SCB_SHCSR: m->shcsr = v; break;
        case SCB_CPACR: m->cpacr = v & (0xFu << 20); break;
        case FP_FPCCR: m->fpccr = v; break;
        case NV_STIR:
            if ((v & 0x1FFu) < N_IRQ) pend_irq(m, v & 0x1FFu);
            break;
        default: break;
        }
    }
    if (m->pend[0] | m->pend[1] | m->pend[2] | m->pend[3]) {
        m->irq_poll = true;
        sched(m, m->cyc);
    }
}

static uint64_t dwt_read(uc_engine *uc, uint64_t off, unsigned size, void *ud)
{
    (void)uc;
    (void)size;
    am_mcu_t *m = ud;
    if (off == DWT_CTRL) return m->dwt_ctrl;
    if (off == DWT_CYCCNT) return (uint32_t)m->cyc; /* CYCCNT counts cycles (enable not modelled) */
    return 0;
}

static void dwt_write(uc_engine *uc, uint64_t off, unsigned size, uint64_t value, void *ud)
{
    (void)uc;
    (void)size;
    am_mcu_t *m = ud;
    if (off == DWT_CTRL) m->dwt_ctrl = (uint32_t)value;
}

static uint64_t dbg_read(uc_engine *uc, uint64_t off, unsigned size, void *ud)
{
    (void)uc;
    (void)size;
    am_mcu_t *m = ud;
    switch (off & ~3u) {
    case 0x0: return DBG_IDCODE_F407;
    case 0x4: return m->dbg_cr;
    case 0x8: return m->dbg_apb1;
    case 0xC: return m->dbg_apb2;
    default: return 0;
    }
}

static void dbg_write(uc_engine *uc, uint64_t off, unsigned size, uint64_t value, void *ud)
{
    (void)uc;
    (void)size;
    am_mcu_t *m = ud;
    /* The freeze bits act only while a debugger halts the core: stored. */
    switch (off & ~3u) {
    case 0x4: m->dbg_cr = (uint32_t)value; break;
    case 0x8: m->dbg_apb1 = (uint32_t)value; break;
    case 0xC: m->dbg_apb2 = (uint32_t)value; break;
    default: break;
    }
}

/* ---- flash ------------------------------------------------------------------ */

static uint32_t sector_base(uint32_t s)
{
    if (s < 4u) return FLASH_BASE + s * 0x4000u;
    if (s == 4u) return FLASH_BASE + 0x10000u;
    return FLASH_BASE + 0x20000u * (s - 4u);
}

static uint32_t sector_size(uint32_t s) { return s < 4u ? 0x4000u : (s == 4u ? 0x10000u : 0x20000u); }

static uint32_t sector_erase_us(uint32_t s)
{
    return s < 4u ? FL_ERASE16_US : (s == 4u ? FL_ERASE64_US : FL_ERASE128_US);
}

static void nvm_persist(am_mcu_t *m, uint32_t addr, uint32_t len)
{
    if (m->nvm_fd < 0 || addr + len <= NVM_BASE || addr >= NVM_BASE + NVM_SIZE) return;
    uint32_t lo = addr < NVM_BASE ? NVM_BASE : addr;
    uint32_t hi = addr + len > NVM_BASE + NVM_SIZE ? NVM_BASE + NVM_SIZE : addr + len;
    ssize_t n = pwrite(m->nvm_fd, m->flash + (lo - FLASH_BASE), hi - lo, (off_t)(lo - NVM_BASE));
    if (n != (ssize_t)(hi - lo)) fprintf(stderr, "arm_node: warning: %s: %s\n", m->cfg.flash_path, strerror(errno));
}

static void power_on(am_mcu_t *m);

/* The power cut of the fault hook: the operation is half done. */
static bool power_cut_now(am_mcu_t *m)
{
    return m->cfg.power_cut_at_op != 0u && m->fl_ops == m->cfg.power_cut_at_op;
}

static void flash_op_done(am_mcu_t *m)
{
    if (m->fl_op_sector) {
        uint32_t s = m->fl_op_sector - 1u;
        memset(m->flash + (sector_base(s) - FLASH_BASE), 0xFF, sector_size(s));
        nvm_persist(m, sector_base(s), sector_size(s));
        m->fl_op_sector = 0;
        m->st.flash_erases++;
    }
    m->fl_sr = (m->fl_sr & ~FL_SR_BSY) | FL_SR_EOP;
    m->fl_done = UINT64_MAX;
    if (m->fl_cr & (1u << 24)) pend_irq(m, IRQ_FLASH); /* EOPIE */
}

static void flash_start(am_mcu_t *m, uint32_t us)
{
    m->fl_sr |= FL_SR_BSY;
    m->fl_done = m->cyc + (uint64_t)us * AM_CYCLES_PER_US;
    m->stall_until = m->fl_done; /* code runs from the same bank */
    sched(m, m->cyc); /* the block hook stops before the next block (a
                       * uc_emu_stop here would run this store again) */
}

static void flash_cr_write(am_mcu_t *m, uint32_t v)
{
    if (m->fl_cr & FL_CR_LOCK) return; /* locked: writes ignored */
    if (m->fl_sr & FL_SR_BSY) return;  /* (a real write stalls until BSY clears) */
    m->fl_cr = v & FL_CR_MASK;
    if (!(v & FL_CR_STRT)) return;
    m->fl_cr &= ~FL_CR_STRT;
    if (v & FL_CR_MER) {
        m->fl_ops++;
        m->st.lockup = "mass erase of the running image";
        memset(m->flash, 0xFF, FLASH_SIZE);
        nvm_persist(m, NVM_BASE, NVM_SIZE);
        m->frozen = true;
        sched(m, m->cyc);
        return;
    }
    if (!(v & FL_CR_SER)) {
        m->fl_sr |= FL_SR_PGSERR;
        return;
    }
    uint32_t s = (v >> FL_CR_SNB_SHIFT) & 0xFu;
    if (s > 11u) {
        m->fl_sr |= FL_SR_WRPERR;
        return;
    }
    m->fl_ops++;
    if (power_cut_now(m)) {
        /* half the sector erased, then no power */
        memset(m->flash + (sector_base(s) - FLASH_BASE), 0xFF, sector_size(s) / 2u);
        nvm_persist(m, sector_base(s), sector_size(s) / 2u);
        power_on(m);
        return;
    }
    m->fl_op_sector = s + 1u;
    flash_start(m, sector_erase_us(s));
}

/* A store into the parameter sectors (programming). */
static void nvm_write(uc_engine *uc, uint64_t off, unsigned size, uint64_t value, void *ud)
{
    (void)uc;
    am_mcu_t *m = ud;
    uint32_t addr = NVM_BASE + (uint32_t)off;
    if (m->fl_sr & FL_SR_BSY) return;
    if (!(m->fl_cr & FL_CR_PG) || (m->fl_cr & FL_CR_LOCK)) {
        m->fl_sr |= FL_SR_PGSERR;
        return;
    }
    uint32_t psize = 1u << ((m->fl_cr >> FL_CR_PSIZE_SHIFT) & 3u);
    if (psize == 8u || size != psize) {
        m->fl_sr |= FL_SR_PGPERR;
        return;
    }
    if (addr & (size - 1u)) {
        m->fl_sr |= FL_SR_PGAERR;
        return;
    }
    m->fl_ops++;
    if (m->cfg.verbose >= 2 && m->st.flash_programs < 20u)
        fprintf(stderr, "arm_node: %llu program 0x%08x = 0x%08llx\n", (unsigned long long)m->cyc, addr,
                (unsigned long long)value);
    uint8_t *p = m->flash + (addr - FLASH_BASE);
    uint32_t keep = power_cut_now(m) ? 0xFFFF0000u : 0u; /* cut: only the low half programmed */
    for (unsigned i = 0; i < size; i++) p[i] &= (uint8_t)((value | keep) >> (8u * i)); /* 1 -> 0 only */
    nvm_persist(m, addr, size);
    if (keep) {
        power_on(m);
        return;
    }
    m->st.flash_programs++;
    flash_start(m, FL_PROGRAM_US);
}

static uint64_t nvm_read(uc_engine *uc, uint64_t off, unsigned size, void *ud)
{
    (void)uc;
    am_mcu_t *m = ud;
    uint64_t v = 0;
    const uint8_t *p = m->flash + (NVM_BASE - FLASH_BASE) + off;
    for (unsigned i = 0; i < size; i++) v |= (uint64_t)p[i] << (8u * i);
    return v;
}

/* ---- IWDG ----------------------------------------------------------------- */

static uint64_t iw_cycles_per_count(uint32_t pr)
{
    uint32_t div = 4u << (pr > 6u ? 6u : pr);
    return (uint64_t)div * (AM_SYSCLK_HZ / LSI_HZ);
}

static void iw_reload(am_mcu_t *m)
{
    m->iw_pr = m->iw_pr_next;
    m->iw_rlr = m->iw_rlr_next;
    m->iw_expire = m->cyc + ((uint64_t)m->iw_rlr + 1u) * iw_cycles_per_count(m->iw_pr);
    sched(m, m->iw_expire);
}

/* ---- bxCAN ---------------------------------------------------------------- */

static uint64_t can_bit_cycles(const am_mcu_t *m)
{
    uint32_t btr = m->can.btr;
    uint32_t brp = (btr & 0x3FFu) + 1u, ts1 = ((btr >> 16) & 0xFu) + 1u, ts2 = ((btr >> 20) & 7u) + 1u;
    uint32_t ppre1 = (m->rcc_cfgr >> 10) & 7u;
    uint32_t apb_div = ppre1 < 4u ? 1u : (2u << (ppre1 - 4u));
    return (uint64_t)brp * apb_div * (1u + ts1 + ts2);
}

static uint64_t can_frame_cycles(const am_mcu_t *m, uint32_t id_eff, uint32_t dlc)
{
    uint32_t bits = (id_eff ? CAN_SOF_TO_IFS_EXT : CAN_SOF_TO_IFS_STD) + 8u * (dlc > 8u ? 8u : dlc);
    return bits * can_bit_cycles(m);
}

static void can_update_esr(am_mcu_t *m)
{
    can_t *c = &m->can;
    uint32_t old = c->esr;
    c->esr &= ~(ESR_EWGF | ESR_EPVF | ESR_BOFF | 0xFFFF0000u);
    if (c->tec >= 96u || c->rec >= 96u) c->esr |= ESR_EWGF;
    if (c->tec > 127u || c->rec > 127u) c->esr |= ESR_EPVF;
    if (c->bus_off) c->esr |= ESR_BOFF;
    c->esr |= (c->tec > 255u ? 255u : c->tec) << 16 | (c->rec > 255u ? 255u : c->rec) << 24;
    uint32_t rose = (c->esr & ~old) & (ESR_EWGF | ESR_EPVF | ESR_BOFF);
    uint32_t want = ((c->ier & IER_EWGIE) ? ESR_EWGF : 0u) | ((c->ier & IER_EPVIE) ? ESR_EPVF : 0u) |
                    ((c->ier & IER_BOFIE) ? ESR_BOFF : 0u);
    if (rose & want) {
        c->msr |= MSR_ERRI;
        if (c->ier & IER_ERRIE) pend_irq(m, IRQ_CAN1_SCE);
    }
}

static bool can_normal(const can_t *c) { return !(c->msr & (MSR_INAK | MSR_SLAK)) && !c->bus_off; }

static void can_tx_start(am_mcu_t *m)
{
    can_t *c = &m->can;
    if (c->tx_busy >= 0 || !can_normal(c)) return;
    int best = -1;
    for (int k = 0; k < 3; k++) {
        if (!(c->tx[k].tir & TIR_TXRQ) || (c->tsr & TSR_TME((uint32_t)k))) continue;
        if (best < 0) {
            best = k;
        } else if (c->mcr & MCR_TXFP) {
            if (c->tx_seq[k] < c->tx_seq[best]) best = k;
        } else {
            /* identifier priority: the lower arbitration field wins */
            if ((c->tx[k].tir >> 1) < (c->tx[best].tir >> 1)) best = k;
        }
    }
    if (best < 0) return;
    c->tx_busy = best;
    uint64_t start = c->wire_free > m->cyc ? c->wire_free : m->cyc;
    c->tx_done = start + can_frame_cycles(m, c->tx[best].tir & 4u, c->tx[best].tdtr & 0xFu);
    sched(m, c->tx_done);
}

static void can_irqs(am_mcu_t *m)
{
    can_t *c = &m->can;
    for (uint32_t f = 0; f < 2u; f++) {
        if (((c->ier & IER_FMPIE(f)) && c->fmp[f]) || ((c->ier & IER_FFIE(f)) && (c->rfr[f] & RFR_FULL)) ||
            ((c->ier & IER_FOVIE(f)) && (c->rfr[f] & RFR_FOVR)))
            pend_irq(m, f ? IRQ_CAN1_RX1 : IRQ_CAN1_RX0);
    }
}

static hal_can_frame_t can_mb_frame(const can_mb_t *mb)
{
    hal_can_frame_t f = {0};
    if (mb->tir & 4u) {
        f.id = ((mb->tir >> 3) & HAL_CAN_EFF_MASK) | HAL_CAN_EFF_FLAG;
    } else {
        f.id = (mb->tir >> 21) & HAL_CAN_SFF_MASK;
    }
    if (mb->tir & 2u) f.id |= HAL_CAN_RTR_FLAG;
    f.dlc = (uint8_t)((mb->tdtr & 0xFu) > 8u ? 8u : (mb->tdtr & 0xFu));
    for (int i = 0; i < 4; i++) {
        f.data[i] = (uint8_t)(mb->tdlr >> (8 * i));
        f.data[4 + i] = (uint8_t)(mb->tdhr >> (8 * i));
    }
    return f;
}

static void can_receive(am_mcu_t *m, const hal_can_frame_t *f);

static void can_tx_event(am_mcu_t *m)
{
    can_t *c = &m->can;
    uint32_t k = (uint32_t)c->tx_busy;
    c->tx_busy = -1;
    c->wire_free = c->tx_done;
    hal_can_frame_t f = can_mb_frame(&c->tx[k]);
    bool silent = (c->btr & BTR_SILM) != 0u, loop = (c->btr & BTR_LBKM) != 0u;
    /* The plant's hub acknowledges every frame on the bus (an ACK error
     * needs a lone node: not in a run). */
    c->tsr |= TSR_RQCP(k) | TSR_TXOK(k) | TSR_TME(k);
    c->tx[k].tir &= ~TIR_TXRQ;
    if (c->tec > 0u) c->tec--;
    can_update_esr(m);
    if (!silent && m->cfg.tx) m->cfg.tx(m->cfg.tx_ctx, &f);
    if (loop) can_receive(m, &f);
    m->st.can_tx++;
    if (c->ier & IER_TMEIE) pend_irq(m, IRQ_CAN1_TX);
    can_tx_start(m);
}

/* RIR-format identifier of a frame (STID/EXID, IDE, RTR). */
static uint32_t can_id_reg(const hal_can_frame_t *f)
{
    uint32_t r = (f->id & HAL_CAN_EFF_FLAG) ? (((f->id & HAL_CAN_EFF_MASK) << 3) | 4u)
                                            : ((f->id & HAL_CAN_SFF_MASK) << 21);
    if (f->id & HAL_CAN_RTR_FLAG) r |= 2u;
    return r;
}

/* 16-bit filter image: STID[10:0] RTR IDE EXID[17:15]. */
static uint32_t can_id16(uint32_t r) { return ((r >> 21) << 5) | (((r >> 1) & 1u) << 4) | (((r >> 2) & 1u) << 3) | ((r >> 15) & 7u); }

/* Acceptance filtering (RM0090 32.7.4): the FIFO, or -1; *fmi the match index. */
static int can_filter(const am_mcu_t *m, uint32_t r, uint32_t *fmi)
{
    const can_t *c = &m->can;
    uint32_t n_banks = (c->fmr >> 8) & 0x3Fu; /* CAN2SB: CAN1 owns banks below */
    if (n_banks > CAN_BANKS) n_banks = CAN_BANKS;
    uint32_t num[2] = {0, 0};
    for (uint32_t b = 0; b < n_banks; b++) {
        uint32_t fifo = (c->ffa1r >> b) & 1u;
        bool list = (c->fm1r >> b) & 1u, s32 = (c->fs1r >> b) & 1u;
        uint32_t r1 = c->fb[b][0], r2 = c->fb[b][1];
        uint32_t count = s32 ? (list ? 2u : 1u) : (list ? 4u : 2u);
        if ((c->fa1r >> b) & 1u) {
            int hit = -1;
            if (s32 && !list) {
                if (((r ^ r1) & r2 & ~1u) == 0u) hit = 0;
            } else if (s32) {
                if (((r ^ r1) & ~1u) == 0u) hit = 0;
                else if (((r ^ r2) & ~1u) == 0u) hit = 1;
            } else {
                uint32_t i16 = can_id16(r);
                if (!list) {
                    if (((i16 ^ r1) & (r1 >> 16) & 0xFFFFu) == 0u) hit = 0;
                    else if (((i16 ^ r2) & (r2 >> 16) & 0xFFFFu) == 0u) hit = 1;
                } else {
                    const uint32_t ids[4] = {r1 & 0xFFFFu, r1 >> 16, r2 & 0xFFFFu, r2 >> 16};
                    for (int i = 0; i < 4 && hit < 0; i++)
                        if (ids[i] == i16) hit = i;
                }
            }
            if (hit >= 0) {
                *fmi = num[fifo] + (uint32_t)hit;
                return (int)fifo;
            }
        }
        num[fifo] += count;
    }
    return -1;
}

static void can_receive(am_mcu_t *m, const hal_can_frame_t *f)
{
    can_t *c = &m->can;
    if (!can_normal(c) || (c->fmr & FMR_FINIT)) return; /* not on the bus */
    if (c->rec > 0u) c->rec--;
    uint32_t r = can_id_reg(f), fmi = 0;
    int fifo = can_filter(m, r, &fmi);
    if (fifo < 0) {
        m->st.can_rx_filtered++;
        return;
    }
    uint32_t slot = c->fmp[fifo];
    if (slot >= CAN_FIFO_DEPTH) {
        c->rfr[fifo] |= RFR_FOVR;
        m->st.can_rx_overruns++;
        if (c->mcr & MCR_RFLM) {
            can_irqs(m);
            return; /* locked: the new one is lost */
        }
        slot = CAN_FIFO_DEPTH - 1u; /* the last one is overwritten */
    } else {
        c->fmp[fifo]++;
    }
    can_mb_t *mb = &c->rx[fifo][slot];
    mb->tir = r;
    mb->tdtr = f->dlc | (fmi << 8);
    mb->tdlr = (uint32_t)f->data[0] | (uint32_t)f->data[1] << 8 | (uint32_t)f->data[2] << 16 | (uint32_t)f->data[3] << 24;
    mb->tdhr = (uint32_t)f->data[4] | (uint32_t)f->data[5] << 8 | (uint32_t)f->data[6] << 16 | (uint32_t)f->data[7] << 24;
    if (c->fmp[fifo] == CAN_FIFO_DEPTH) c->rfr[fifo] |= RFR_FULL;
    m->st.can_rx++;
    can_irqs(m);
}

static void can_reset(am_mcu_t *m)
{
    can_t *c = &m->can;
    can_wire_t q[AM_CAN_QUEUE];
    int head = c->q_head, n = c->q_n;
    memcpy(q, c->q, sizeof q);
    memset(c, 0, sizeof *c);
    memcpy(c->q, q, sizeof q); /* the wire keeps its frames */
    c->q_head = head;
    c->q_n = n;
    c->mcr = MCR_RESET_VAL;
    c->msr = 0x00000C02u;
    c->tsr = TSR_TME(0) | TSR_TME(1) | TSR_TME(2);
    c->btr = BTR_RESET;
    c->fmr = FMR_RESET;
    c->tx_busy = -1;
}

static void can_mcr_write(am_mcu_t *m, uint32_t v)
{
    can_t *c = &m->can;
    if (v & MCR_RESET) {
        can_reset(m);
        return;
    }
    uint32_t was = c->mcr;
    c->mcr = v & 0x000100FFu;
    if (v & MCR_INRQ) {
        /* init mode (a frame on the wire would finish first: immediate here) */
        c->msr = (c->msr | MSR_INAK) & ~MSR_SLAK;
        c->init_leave = 0;
        if (c->tx_busy >= 0) {
            c->tx_busy = -1;
        }
    } else if (v & MCR_SLEEP) {
        c->msr = (c->msr | MSR_SLAK) & ~MSR_INAK;
    } else if (c->msr & (MSR_INAK | MSR_SLAK)) {
        c->msr &= ~MSR_SLAK;
        if ((was & MCR_INRQ) || (c->msr & MSR_INAK)) {
            /* leave init on 11 recessive bits; after bus-off 128 x 11 */
            uint32_t bits = c->bus_off ? CAN_RECOVERY_BITS : CAN_SYNC_BITS;
            c->init_leave = m->cyc + bits * can_bit_cycles(m);
            sched(m, c->init_leave);
        }
    }
}

static void can_tsr_write(am_mcu_t *m, uint32_t v)
{
    can_t *c = &m->can;
    for (uint32_t k = 0; k < 3u; k++) {
        if (v & TSR_RQCP(k)) c->tsr &= ~(0xFu << (8u * k)); /* RQCP, TXOK, ALST, TERR */
        if ((v & TSR_ABRQ(k)) && (c->tx[k].tir & TIR_TXRQ) && c->tx_busy != (int)k) {
            c->tx[k].tir &= ~TIR_TXRQ;
            c->tsr |= TSR_RQCP(k) | TSR_TME(k);
        }
    }
}

static void can_rfr_write(am_mcu_t *m, uint32_t f, uint32_t v)
{
    can_t *c = &m->can;
    if (v & RFR_FULL) c->rfr[f] &= ~RFR_FULL;
    if (v & RFR_FOVR) c->rfr[f] &= ~RFR_FOVR;
    if ((v & RFR_RFOM) && c->fmp[f] > 0u) {
        memmove(&c->rx[f][0], &c->rx[f][1], sizeof(can_mb_t) * (CAN_FIFO_DEPTH - 1u));
        c->fmp[f]--;
        c->rfr[f] &= ~RFR_FULL;
    }
    can_irqs(m);
}

static uint32_t can_read(am_mcu_t *m, uint32_t o)
{
    can_t *c = &m->can;
    if (o >= CAN_TX0 && o < CAN_TX0 + 0x30u) {
        const can_mb_t *mb = &c->tx[(o - CAN_TX0) / 16u];
        const uint32_t v[4] = {mb->tir, mb->tdtr, mb->tdlr, mb->tdhr};
        return v[(o & 0xFu) / 4u];
    }
    if (o >= CAN_RX0 && o < CAN_RX0 + 0x20u) {
        uint32_t f = (o - CAN_RX0) / 16u;
        if (!c->fmp[f]) return 0;
        const can_mb_t *mb = &c->rx[f][0];
        const uint32_t v[4] = {mb->tir, mb->tdtr, mb->tdlr, mb->tdhr};
        return v[(o & 0xFu) / 4u];
    }
    if (o >= CAN_FB0 && o < CAN_FB0 + 8u * CAN_BANKS) return c->fb[(o - CAN_FB0) / 8u][((o - CAN_FB0) / 4u) & 1u];
    switch (o) {
    case CAN_MCR: return c->mcr;
    case CAN_MSR: return c->msr;
    case CAN_TSR: {
        uint32_t code = 0; /* next free mailbox */
        for (uint32_t k = 0; k < 3u; k++)
            if (c->tsr & TSR_TME(k)) {
                code = k;
                break;
            }
        return (c->tsr & ~(3u << 24)) | code << 24;
    }
    case CAN_RF0R: return c->fmp[0] | c->rfr[0];
    case CAN_RF1R: return c->fmp[1] | c->rfr[1];
    case CAN_IER: return c->ier;
    case CAN_ESR: return c->esr;
    case CAN_BTR: return c->btr;
    case CAN_FMR: return c->fmr;
    case CAN_FM1R: return c->fm1r;
    case CAN_FS1R: return c->fs1r;
    case CAN_FFA1R: return c->ffa1r;
    case CAN_FA1R: return c->fa1r;
    default: return 0;
    }
}

static void can_write(am_mcu_t *m, uint32_t o, uint32_t v)
{
    can_t *c = &m->can;
    bool init = (c->msr & MSR_INAK) != 0u;
    bool finit = (c->fmr & FMR_FINIT) != 0u;
    if (o >= CAN_TX0 && o < CAN_TX0 + 0x30u) {
        uint32_t k = (o - CAN_TX0) / 16u;
        can_mb_t *mb = &c->tx[k];
        if (!(c->tsr & TSR_TME(k))) return; /* pending mailbox: write protected */
        switch (o & 0xFu) {
        case 0x0:
            mb->tir = v;
            if (v & TIR_TXRQ) {
                c->tsr &= ~(TSR_TME(k) | (0xFu << (8u * k)));
                c->tx_seq[k] = ++c->seq;
                can_tx_start(m);
            }
            break;
        case 0x4: mb->tdtr = v & 0xFFFF010Fu; break;
        case 0x8: mb->tdlr = v; break;
        default: mb->tdhr = v; break;
        }
        return;
    }
    if (o >= CAN_FB0 && o < CAN_FB0 + 8u * CAN_BANKS) {
        uint32_t b = (o - CAN_FB0) / 8u;
        if (finit || !((c->fa1r >> b) & 1u)) c->fb[b][((o - CAN_FB0) / 4u) & 1u] = v;
        return;
    }
    switch (o) {
    case CAN_MCR: can_mcr_write(m, v); break;
    case CAN_MSR: c->msr &= ~(v & 0x1Cu); break; /* ERRI WKUI SLAKI: w1c */
    case CAN_TSR: can_tsr_write(m, v); break;
    case CAN_RF0R: can_rfr_write(m, 0, v); break;
    case CAN_RF1R: can_rfr_write(m, 1, v); break;
    case CAN_IER:
        c->ier = v & 0x00038F7Fu;
        can_irqs(m);
        break;
    case CAN_ESR: c->esr = (c->esr & ~0x70u) | (v & 0x70u); break; /* LEC */
    case CAN_BTR:
        if (init) c->btr = v & 0xC37F03FFu; /* init mode only */
        break;
    case CAN_FMR: c->fmr = (c->fmr & ~0x3F01u) | (v & 0x3F01u); break;
    case CAN_FM1R: if (finit) c->fm1r = v & 0x0FFFFFFFu; break;
    case CAN_FS1R: if (finit) c->fs1r = v & 0x0FFFFFFFu; break;
    case CAN_FFA1R: if (finit) c->ffa1r = v & 0x0FFFFFFFu; break;
    case CAN_FA1R: c->fa1r = v & 0x0FFFFFFFu; break;
    default: break;
    }
}

/* ---- peripheral bus ------------------------------------------------------- */

static uint32_t periph_read32(am_mcu_t *m, uint32_t off)
{
    if (off >= P_CAN1 && off < P_CAN1 + P_BLOCK) return can_read(m, off - P_CAN1);
    if (aj_owns(off)) return aj_read(&m->jio, off, m->cyc);
    if (off >= P_GPIO && off < P_GPIO + P_GPIO_PORTS * P_GPIO_STRIDE) {
        uint32_t port = (off - P_GPIO) / P_GPIO_STRIDE, r = (off - P_GPIO) % P_GPIO_STRIDE;
        if (r == GPIO_IDR) return port == GPIO_PORT_E ? m->cfg.strap : aj_gpio_idr(&m->jio, port);
        return m->gpio[port][r / 4u];
    }
    switch (off) {
    case P_RCC + RCC_CR: return m->rcc_cr;
    case P_RCC + RCC_PLLCFGR: return m->rcc_pllcfgr;
    case P_RCC + RCC_CFGR: return m->rcc_cfgr;
    case P_RCC + RCC_CSR: return m->rcc_csr;
    case P_FLASH + FL_ACR: return m->fl_acr;
    case P_FLASH + FL_SR: return m->fl_sr;
    case P_FLASH + FL_CR: return m->fl_cr;
    case P_FLASH + FL_OPTCR: return m->fl_optcr;
    case P_IWDG + IW_PR: return m->iw_pr_next;
    case P_IWDG + IW_RLR: return m->iw_rlr_next;
    case P_IWDG + IW_SR: return m->cyc < m->iw_sr_busy ? 3u : 0u; /* PVU RVU */
    default: return m->periph[off / 4u];
    }
}

static void periph_write32(am_mcu_t *m, uint32_t off, uint32_t v)
{
    if (off >= P_CAN1 && off < P_CAN1 + P_BLOCK) {
        can_write(m, off - P_CAN1, v);
        return;
    }
    if (aj_owns(off)) {
        aj_write(&m->jio, off, v, m->cyc);
        sched(m, aj_next_event(&m->jio)); /* a timer started, a conversion */
        return;
    }
    if (off >= P_GPIO && off < P_GPIO + P_GPIO_PORTS * P_GPIO_STRIDE) {
        uint32_t port = (off - P_GPIO) / P_GPIO_STRIDE, r = (off - P_GPIO) % P_GPIO_STRIDE;
        if (r == 0x18u) { /* BSRR */
            m->gpio[port][0x14u / 4u] = (m->gpio[port][0x14u / 4u] | (v & 0xFFFFu)) & ~(v >> 16);
        } else if (r != GPIO_IDR) {
            m->gpio[port][r / 4u] = v;
        }
        return;
    }
    switch (off) {
    case P_RCC + RCC_CR: {
        /* oscillators and the PLL report ready at once (start-up times not modelled) */
        uint32_t on = v & 0x050D0001u;
        m->rcc_cr = on | (v & 0xF8u) | ((on & 1u) << 1) | ((on & (1u << 16)) << 1) | ((on & (1u << 24)) << 1) |
                    ((on & (1u << 26)) << 1);
        break;
    }
    case P_RCC + RCC_PLLCFGR: m->rcc_pllcfgr = v; break;
    case P_RCC + RCC_CFGR: m->rcc_cfgr = (v & ~0xCu) | ((v & 3u) << 2); break; /* SWS follows SW */
    case P_RCC + RCC_CSR:
        m->rcc_csr = (m->rcc_csr & RCC_CSR_FLAGS) | (v & RCC_CSR_LSION) | ((v & RCC_CSR_LSION) ? RCC_CSR_LSIRDY : 0u);
        if (v & RCC_CSR_RMVF) m->rcc_csr &= ~RCC_CSR_FLAGS;
        break;
    case P_FLASH + FL_ACR: m->fl_acr = v & 0x1F07u & ~0x1800u; break; /* ICRST/DCRST self-clear */
    case P_FLASH + FL_KEYR:
        if (m->fl_key_fail) break;
        if (m->fl_key_state == 0u && v == FL_KEY1) {
            m->fl_key_state = 1;
        } else if (m->fl_key_state == 1u && v == FL_KEY2) {
            m->fl_cr &= ~FL_CR_LOCK;
            m->fl_key_state = 0;
        } else {
            m->fl_key_fail = true; /* locked until reset (bus error on the real chip) */
        }
        break;
    case P_FLASH + FL_SR: m->fl_sr &= ~(v & FL_SR_W1C); break;
    case P_FLASH + FL_CR: flash_cr_write(m, v); break;
    case P_FLASH + FL_OPTCR: break;
    case P_IWDG + IW_KR:
        v &= 0xFFFFu;
        if (v == IW_KEY_START) {
            m->iw_running = true;
            m->iw_access = false;
            iw_reload(m);
        } else if (v == IW_KEY_RELOAD) {
            m->iw_access = false;
            if (m->iw_running) iw_reload(m);
        } else {
            m->iw_access = v == IW_KEY_ACCESS;
        }
        break;
    case P_IWDG + IW_PR:
        if (m->iw_access) {
            m->iw_pr_next = v & 7u;
            m->iw_sr_busy = m->cyc + IW_SR_LSI_PERIODS * (AM_SYSCLK_HZ / LSI_HZ);
        }
        break;
    case P_IWDG + IW_RLR:
        if (m->iw_access) {
            m->iw_rlr_next = v & 0xFFFu;
            m->iw_sr_busy = m->cyc + IW_SR_LSI_PERIODS * (AM_SYSCLK_HZ / LSI_HZ);
        }
        break;
    default: m->periph[off / 4u] = v; break;
    }
}

static uint64_t periph_read(uc_engine *uc, uint64_t off, unsigned size, void *ud)
{
    (void)uc;
    uint32_t o = (uint32_t)off;
    uint32_t v = periph_read32(ud, o & ~3u);
    (void)size;
    return v >> (8u * (o & 3u));
}

static void periph_write(uc_engine *uc, uint64_t off, unsigned size, uint64_t value, void *ud)
{
    (void)uc;
    am_mcu_t *m = ud;
    uint32_t o = (uint32_t)off;
    uint32_t v = (uint32_t)value;
    if (size < 4u) {
        /* narrow store: merge into the register (peripherals here take words) */
        uint32_t shift = 8u * (o & 3u), mask = (size == 1u ? 0xFFu : 0xFFFFu) << shift;
        uint32_t old = periph_read32(m, o & ~3u);
        v = (old & ~mask) | ((v << shift) & mask);
    }
    periph_write32(m, o & ~3u, v);
}

/* ---- reset ------------------------------------------------------------------ */

static void core_reset(am_mcu_t *m)
{
    uc_engine *uc = m->uc;
    memset(m->prio, 0, sizeof m->prio);
    memset(m->pend, 0, sizeof m->pend);
    memset(m->ena, 0, sizeof m->ena);
    m->n_active = 0;
    m->irq_poll = false;
    m->vtor = 0;
    m->aircr_prigroup = 0;
    m->scr = 0;
    m->ccr = CCR_RESET;
    m->shcsr = 0;
    m->cpacr = 0;
    m->fpccr = FPCCR_RESET;
    m->st_ctrl = 0;
    m->st_load = 0;
    m->st_v0 = 0;
    m->st_next = UINT64_MAX;
    m->st_countflag = false;
    m->dwt_ctrl = 0;
    m->dbg_cr = m->dbg_apb1 = m->dbg_apb2 = 0;
    m->rcc_cr = RCC_CR_RESET;
    m->rcc_pllcfgr = RCC_PLLCFGR_RESET;
    m->rcc_cfgr = 0;
    m->fl_acr = 0;
    m->fl_sr = 0;
    m->fl_cr = FL_CR_LOCK;
    m->fl_key_state = 0;
    m->fl_key_fail = false;
    m->fl_op_sector = 0;
    m->fl_done = UINT64_MAX;
    m->stall_until = 0;
    m->iw_running = false;
    m->iw_access = false;
    m->iw_pr = m->iw_pr_next = 0;
    m->iw_rlr = m->iw_rlr_next = 0xFFFu;
    m->iw_expire = UINT64_MAX;
    m->iw_sr_busy = 0;
    memset(m->gpio, 0, sizeof m->gpio);
    memset(m->periph, 0, sizeof m->periph);
    can_reset(m);
    aj_reset(&m->jio, m->cyc);
    m->sleeping = false;
    m->frozen = false;
    m->it_left = 0;
    m->mark_state = 0;
    m->st.lockup = NULL;
    uint32_t sp = rd32(m->flash), pc = rd32(m->flash + 4), zero = 0;
    uc_reg_write(uc, UC_ARM_REG_MSP, &sp);
    uc_reg_write(uc, UC_ARM_REG_PSP, &zero);
    uc_reg_write(uc, UC_ARM_REG_CONTROL, &zero);
    uc_reg_write(uc, UC_ARM_REG_PRIMASK, &zero);
    uc_reg_write(uc, UC_ARM_REG_BASEPRI, &zero);
    uc_reg_write(uc, UC_ARM_REG_FAULTMASK, &zero);
    uc_reg_write(uc, UC_ARM_REG_IPSR, &zero);
    uint32_t xpsr = XPSR_T;
    uc_reg_write(uc, UC_ARM_REG_XPSR, &xpsr);
    fix_hflags(m);
    uc_reg_write(uc, UC_ARM_REG_SP, &sp);
    uint32_t lr = 0xFFFFFFFFu;
    uc_reg_write(uc, UC_ARM_REG_LR, &lr);
    pc |= 1u;
    uc_reg_write(uc, UC_ARM_REG_PC, &pc);
    if (m->cfg.verbose) fprintf(stderr, "arm_node: reset at cycle %llu, pc 0x%08x sp 0x%08x\n", (unsigned long long)m->cyc, pc, sp);
}

/* A system reset (watchdog, SYSRESETREQ): the RCC flags say why; RAM keeps
 * its contents. */
static void do_reset(am_mcu_t *m, uint32_t why)
{
    core_reset(m);
    m->rcc_csr = (m->rcc_csr & RCC_CSR_FLAGS) | why | RCC_CSR_PINRSTF;
    if (why == RCC_CSR_IWDGRSTF) m->st.resets_iwdg++;
    else m->st.resets_sys++;
}

/* From a register write (SYSRESETREQ, a power cut): done by the run loop
 * at the next block entry. */
static void request_reset(am_mcu_t *m, uint32_t why)
{
    m->reset_pending = why;
    sched(m, m->cyc);
}

/* Power-on reset: RAM cleared (its content after a power loss is undefined). */
static void do_power_on(am_mcu_t *m)
{
    memset(m->sram, 0, SRAM_SIZE);
    memset(m->ccm, 0, CCM_SIZE);
    core_reset(m);
    m->rcc_csr = RCC_CSR_RESET | RCC_CSR_PORRSTF;
    if (m->cyc > 0u) m->st.resets_power++;
}

static void power_on(am_mcu_t *m) { request_reset(m, RCC_CSR_PORRSTF); }

/* ---- hooks and run loop ----------------------------------------------------- */

/* Step markers: cycles of the 1 ms control step (its entry to the first
 * current step) and of each 50 us current step (to the board model); now:
 * the cycle the instruction at a starts. */
static void hook_mark(am_mcu_t *m, uint32_t a, uint64_t now)
{
    if (m->mark_state == 1 && (a == m->mark_cur || a == m->mark_model)) {
        uint64_t d = now - m->mark_ctrl_at;
        if (d > m->st.ctrl_cycles_max) m->st.ctrl_cycles_max = d;
        m->st.ctrl_steps++;
        m->mark_state = 0;
    }
    if (m->mark_state == 2 && (a == m->mark_model || a == m->mark_cur || a == m->mark_ctrl)) {
        uint64_t d = now - m->mark_cur_at;
        if (d > m->st.cur_cycles_max) m->st.cur_cycles_max = d;
        m->st.cur_steps++;
        m->mark_state = 0;
    }
    if (a == m->mark_ctrl) {
        if (m->st.ctrl_steps == 0u && m->st.first_ctrl_cycle == 0u) m->st.first_ctrl_cycle = now;
        m->mark_state = 1;
        m->mark_ctrl_at = now;
    } else if (a == m->mark_cur) {
        m->mark_state = 2;
        m->mark_cur_at = now;
    }
}

static bool is_mark(const am_mcu_t *m, uint32_t a)
{
    return m->mark_ctrl != 0u && (a == m->mark_ctrl || a == m->mark_cur || a == m->mark_model);
}

/* The code halfword at a (flash, its boot alias, SRAM: host memory; else
 * through Unicorn). */
static uint16_t code_hw(am_mcu_t *m, uint32_t a)
{
    const uint8_t *p = NULL;
    if (a >= FLASH_BASE && a - FLASH_BASE + 2u <= FLASH_SIZE) p = m->flash + (a - FLASH_BASE);
    else if (a + 2u <= SECTOR0_SIZE) p = m->flash + a;
    else if (a >= SRAM_BASE && a - SRAM_BASE + 2u <= SRAM_SIZE) p = m->sram + (a - SRAM_BASE);
    uint16_t hw = 0;
    if (p) hw = (uint16_t)(p[0] | p[1] << 8);
    else (void)uc_mem_read(m->uc, a, &hw, 2);
    return hw;
}

/* Thumb-2: a first halfword whose top five bits are 0b11101, 0b11110 or
 * 0b11111 starts a 32-bit instruction. */
static uint32_t insn_bytes(uint16_t hw) { return (uint32_t)(hw >> 11) >= T32_FIRST_MIN ? 4u : 2u; }

/* The IT state after the instruction hw (*left: covered instructions to go;
 * IT covers 4 - ctz(mask) instructions). */
static void it_step(uint32_t *left, uint16_t hw)
{
    if (*left > 0u) (*left)--;
    if ((hw & INSN_IT_MASK) == INSN_IT && (hw & 0xFu) != 0u) *left = 4u - (uint32_t)__builtin_ctz(hw & 0xFu);
}

/* Walk the instructions of [a, a + size) with *it IT-covered instructions
 * pending at a: their count, and the IT state after them (*it). With now !=
 * NULL the step markers in the block are seen, at *now + their index. */
static uint32_t blk_walk(am_mcu_t *m, uint32_t a, uint32_t size, uint32_t *it, const uint64_t *now)
{
    uint32_t n = 0, left = *it;
    for (uint32_t p = a; p < a + size; n++) {
        uint16_t hw = code_hw(m, p);
        if (now && is_mark(m, p)) hook_mark(m, p, *now + n);
        it_step(&left, hw);
        p += insn_bytes(hw);
    }
    *it = left;
    return n;
}

/* The cached count of the block at a (code in flash: it never changes
 * under a running image; SRAM and CCM are not executable, see am_open;
 * code elsewhere would be walked each time). */
static const blk_t *blk_get(am_mcu_t *m, uint32_t a, uint32_t size)
{
    static blk_t tmp;
    bool cache = a >= FLASH_BASE ? a - FLASH_BASE < FLASH_SIZE : a < SECTOR0_SIZE;
    blk_t *b = cache ? &m->blk[(a >> 1) & (BLK_CACHE - 1u)] : &tmp;
    if (cache && b->addr == a && b->size == size) return b;
    uint32_t it = 0;
    b->addr = a;
    b->size = size;
    b->n = (uint16_t)blk_walk(m, a, size, &it, NULL);
    b->it_out = (uint8_t)it;
    b->marks = false;
    for (uint32_t p = a; p < a + size; p += insn_bytes(code_hw(m, p)))
        if (is_mark(m, p)) b->marks = true;
    b->wfi = code_hw(m, a) == INSN_WFI;
    return b;
}

static void chk_skip(am_mcu_t *m, uint32_t to);
static uint64_t next_event(const am_mcu_t *m);
static void do_events(am_mcu_t *m);

/* Stop before this block. Without a code hook Unicorn sets the PC to the
 * block's start (the exit request is checked before its first
 * instruction); with --count-check's code hook it would not, so that hook
 * stops at the block's first instruction, where the PC is exact. */
static void stop_here(am_mcu_t *m)
{
    m->stop_req = true;
    if (m->cfg.count_check) m->stop_at_code = true;
    else uc_emu_stop(m->uc);
}

/* At a block entry where the CPU is to stop: the run loop's work done here
 * instead when the CPU can go on in this uc_emu_start (the events due, an
 * exception entry: the same steps in the same order as am_run_until), which
 * saves the stop and the restart. True: run this block; false: the CPU
 * stops, or goes on at a handler (its PC written: Unicorn leaves this block
 * before its first instruction and continues there). */
static bool serve_here(am_mcu_t *m, uint32_t a)
{
    if (m->reset_pending || m->frozen || m->cyc >= m->until || (m->iw_running && m->iw_expire <= m->cyc)) {
        stop_here(m); /* resets and the end of the run: the run loop's */
        return false;
    }
    do_events(m);
    uint64_t ev = next_event(m), stop = ev < m->until ? ev : m->until;
    if (m->frozen || m->cyc < m->stall_until || m->reset_pending || stop <= m->cyc) {
        stop_here(m);
        return false;
    }
    m->budget = stop;
    uint32_t exc = exc_pick(m, true);
    if (exc == 0u) return true;
    if (exc_enter(m, exc, a) != 0) {
        m->frozen = true;
        stop_here(m);
    }
    return false;
}

/* Every translation block, when entered: one cycle per instruction, counted
 * for the whole block at once. The CPU stops only here, at block entries:
 * before the first one at or after the budget, or when an interrupt can be
 * taken. Never inside an IT block: Unicorn does not keep ITSTATE in the
 * xPSR it reports, so an exception taken there would return with the
 * block's conditions lost (a real M4 stacks them); a block starts inside
 * one only when the previous block ended in it (at a page boundary). */
/* The WFI at a, entered (its cycle counted): the run loop's sleep done
 * here, in its steps and order (am_run_until after a slice that ended at a
 * WFI), so that a sleep which an interrupt ends goes on in this
 * uc_emu_start (the real board sleeps after each of its 20 current steps per
 * ms). The WFI itself is not left to Unicorn: the PC written (the handler's,
 * or the instruction after the WFI) leaves this block before it. Resets,
 * the watchdog, a frozen or stalled core and the end of the run go to the
 * run loop, asleep, at the instruction after the WFI. */
static void sleep_here(am_mcu_t *m, uint32_t a)
{
    uint32_t next = a + 2u;
    m->cyc += m->over; /* the WFI's block is over */
    m->over = 0;
    if (m->cfg.count_check) { /* executed here: Unicorn's code hook never sees it */
        m->st.instructions_hooked++;
        m->chk_pc = m->chk_end;
    }
    m->sleeping = true;
    for (;;) {
        if (m->reset_pending || m->frozen || m->cyc >= m->until || m->cyc < m->stall_until ||
            (m->iw_running && m->iw_expire <= m->cyc))
            break;
        do_events(m);
        uint64_t ev = next_event(m), stop = ev < m->until ? ev : m->until;
        if (m->reset_pending || m->frozen || m->cyc < m->stall_until) break;
        if (exc_pick(m, false) == 0u) { /* nothing pending: sleep to the next event */
            if (stop > m->cyc) m->cyc = stop;
            continue;
        }
        m->sleeping = false; /* WFI wakes on a pending enabled interrupt */
        uint32_t exc = exc_pick(m, true);
        if (exc != 0u && exc_enter(m, exc, next) != 0) {
            m->frozen = true;
            break;
        }
        m->budget = stop;
        if (m->cyc >= m->budget) m->budget = m->cyc + 1u;
        if (exc == 0u) {
            uint32_t pc = next | 1u;
            uc_reg_write(m->uc, UC_ARM_REG_PC, &pc);
        }
        return;
    }
    uint32_t pc = next | 1u;
    uc_reg_write(m->uc, UC_ARM_REG_PC, &pc);
    m->budget = m->cyc; /* with --count-check's stop at the next block's first
                           instruction, that block is not counted (serve_here) */
    stop_here(m);
}

static __attribute__((noinline)) void block_slow(am_mcu_t *m, uint32_t a, uint32_t size)
{
    m->cyc += m->over; /* the previous block is over */
    m->over = 0;
    if (m->cfg.count_check) chk_skip(m, UINT32_MAX);
    if (m->it_left == 0u && (m->cyc >= m->budget || (m->irq_poll && exc_pick(m, true) != 0u)) &&
        !serve_here(m, a))
        return;
    const blk_t *b = blk_get(m, a, size);
    uint32_t n = b->n;
    if (m->cfg.count_check) {
        m->chk_pc = a;
        m->chk_end = a + size;
        m->chk_it = m->it_left;
    }
    if (m->it_left > 0u || b->marks) {
        uint32_t it = m->it_left;
        n = blk_walk(m, a, size, &it, &m->cyc);
        m->it_left = it;
    } else {
        m->it_left = b->it_out;
    }
    /* the peripherals' clock stops at the budget until the block ends */
    uint64_t end = m->cyc + n, lim = m->budget > m->cyc ? m->budget : m->cyc;
    if (end > lim) {
        m->over = end - lim;
        m->cyc = lim;
    } else {
        m->cyc = end;
    }
    m->st.instructions += n;
    m->st.busy_cycles += n;
    m->st.blocks++;
    if (b->wfi && m->it_left == 0u && !m->stop_req) sleep_here(m, a);
}

/* The common case inline (a cached block without markers ending before the
 * budget, no interrupt waiting, outside IT blocks, no --count-check): the
 * same as block_slow then, without its call. */
static void hook_block(uc_engine *uc, uint64_t address, uint32_t size, void *ud)
{
    (void)uc;
    am_mcu_t *m = ud;
    uint32_t a = (uint32_t)address;
    const blk_t *b = &m->blk[(a >> 1) & (BLK_CACHE - 1u)];
    uint64_t end = m->cyc + b->n;
    if (__builtin_expect((m->over | m->it_left | m->irq_poll | m->cfg.count_check | b->marks | b->wfi) != 0u ||
                             b->addr != a || b->size != size || end >= m->budget,
                         0)) {
        block_slow(m, a, size);
        return;
    }
    m->cyc = end; /* what block_slow does in this case */
    m->it_left = b->it_out;
    m->st.instructions += b->n;
    m->st.busy_cycles += b->n;
    m->st.blocks++;
}

/* --count-check: the instructions of the current block up to (not
 * including) `to` the code hook was not called for: Unicorn skips it for an
 * instruction in an IT block whose condition fails (the block hook counts
 * it: the M4 spends its cycle on it too). Any other gap is a mismatch. */
static void chk_skip(am_mcu_t *m, uint32_t to)
{
    while (m->chk_pc < to && m->chk_pc < m->chk_end) {
        uint16_t hw = code_hw(m, m->chk_pc);
        if (m->chk_it > 0u) m->st.instructions_it_skipped++;
        else m->st.count_mismatches++;
        it_step(&m->chk_it, hw);
        m->chk_pc += insn_bytes(hw);
    }
}

/* --count-check: every executed instruction once more, as the
 * per-instruction hook of the first version counted them (am_stats:
 * instructions_hooked); and the stops the block hook asked for. */
static void hook_count(uc_engine *uc, uint64_t address, uint32_t size, void *ud)
{
    (void)size;
    am_mcu_t *m = ud;
    if (m->stop_at_code) {
        m->stop_at_code = false;
        uc_emu_stop(uc);
        return;
    }
    uint32_t a = (uint32_t)address;
    if (a < m->chk_pc || a >= m->chk_end) {
        m->st.count_mismatches++; /* outside the block the block hook saw */
    } else {
        chk_skip(m, a);
        uint16_t hw = code_hw(m, a);
        it_step(&m->chk_it, hw);
        m->chk_pc = a + insn_bytes(hw);
    }
    m->st.instructions_hooked++;
}

#if UC_API_MAJOR > 2 || (UC_API_MAJOR == 2 && UC_API_MINOR >= 1)
#define AM_VTLB 1
/* Unicorn >= 2.1, virtual TLB: the page permissions its TLB gets. With its
 * CPU TLB the M4's default memory map makes SRAM and CCM executable, and a
 * store to an executable page never loses Unicorn's slow path (a lookup of
 * the region on every store); here they are not (the images run from
 * flash). Unicorn's own region permissions (flash read-only) still apply. */
static bool hook_tlb(uc_engine *uc, uint64_t vaddr, uc_mem_type type, uc_tlb_entry *e, void *ud)
{
    (void)type;
    am_mcu_t *m = ud;
    /* Unicorn restores the CPU state to the access's instruction before this
     * hook (cpu_restore_state), ITSTATE included: a fill inside an IT block
     * leaves the core's ITSTATE set while the translated block goes on
     * without it, and the next block looked up is translated as if inside
     * an IT block (its instructions skipped: the real board's ADC setup,
     * whose IT-conditional loads from ADC1 fill its page). The block ends
     * its IT block itself (or stores ITSTATE when it stops inside one), so
     * the core's copy is cleared here. */
    uint32_t xpsr = 0;
    uc_reg_read(uc, UC_ARM_REG_XPSR, &xpsr);
    if (xpsr & XPSR_IT) {
        xpsr &= ~XPSR_IT;
        uc_reg_write(uc, UC_ARM_REG_XPSR, &xpsr);
        m->st.tlb_it_fixes++;
    }
    uint32_t a = (uint32_t)vaddr;
    bool ram = (a >= SRAM_BASE && a - SRAM_BASE < SRAM_SIZE) || (a >= CCM_BASE && a - CCM_BASE < CCM_SIZE);
    e->paddr = vaddr;
    e->perms = ram ? (uc_prot)(UC_PROT_READ | UC_PROT_WRITE) : UC_PROT_ALL;
    return true;
}
#endif

static void hook_intr(uc_engine *uc, uint32_t intno, void *ud)
{
    am_mcu_t *m = ud;
    uint32_t pc = 0;
    uc_reg_read(uc, UC_ARM_REG_PC, &pc);
    if (intno == EXCP_EXCEPTION_EXIT || (intno == EXCP_PREFETCH_ABORT && pc >= EXC_RETURN_MIN)) {
        exc_return(m, pc | 1u);
        return;
    }
    static char why[96];
    snprintf(why, sizeof why, "core exception %u at pc 0x%08x (HardFault: the core locks up)", intno, pc);
    m->st.lockup = why;
    m->frozen = true;
    m->stop_req = true;
    uc_emu_stop(uc);
}

static uint64_t next_event(const am_mcu_t *m)
{
    uint64_t t = m->st_next;
    if (m->iw_running && m->iw_expire < t) t = m->iw_expire;
    if (m->fl_done < t) t = m->fl_done;
    const can_t *c = &m->can;
    if (c->tx_busy >= 0 && c->tx_done < t) t = c->tx_done;
    if (c->init_leave && c->init_leave < t) t = c->init_leave;
    if (c->q_n > 0 && c->q[c->q_head].at < t) t = c->q[c->q_head].at;
    uint64_t j = aj_next_event(&m->jio);
    return j < t ? j : t;
}

static void do_events(am_mcu_t *m)
{
    if (m->reset_pending) {
        uint32_t why = m->reset_pending;
        m->reset_pending = 0;
        if (why == RCC_CSR_PORRSTF) do_power_on(m);
        else do_reset(m, why);
    }
    if (m->st_next <= m->cyc) st_event(m);
    if (m->fl_done <= m->cyc) flash_op_done(m);
    aj_do_events(&m->jio, m->cyc);
    can_t *c = &m->can;
    if (c->init_leave && c->init_leave <= m->cyc) {
        c->init_leave = 0;
        c->msr &= ~MSR_INAK;
        if (c->bus_off) {
            c->bus_off = false;
            c->tec = c->rec = 0;
            can_update_esr(m);
        }
        can_tx_start(m);
    }
    if (c->tx_busy >= 0 && c->tx_done <= m->cyc) can_tx_event(m);
    while (c->q_n > 0 && c->q[c->q_head].at <= m->cyc) {
        hal_can_frame_t f = c->q[c->q_head].f;
        c->q_head = (c->q_head + 1) % AM_CAN_QUEUE;
        c->q_n--;
        can_receive(m, &f);
    }
    if (m->iw_running && m->iw_expire <= m->cyc) {
        if (m->cfg.verbose) fprintf(stderr, "arm_node: watchdog reset at cycle %llu\n", (unsigned long long)m->cyc);
        m->iw_running = false;
        do_reset(m, RCC_CSR_IWDGRSTF);
    }
}

static bool at_wfi(am_mcu_t *m)
{
    uint32_t pc = 0;
    uint16_t insn = 0;
    uc_reg_read(m->uc, UC_ARM_REG_PC, &pc);
    if (uc_mem_read(m->uc, (pc & ~1u) - 2u, &insn, 2) != UC_ERR_OK) return false;
    return insn == INSN_WFI || insn == INSN_WFE;
}

int am_run_until(am_mcu_t *m, uint64_t until)
{
    m->until = until;
    while (m->cyc < until) {
        do_events(m);
        uint64_t ev = next_event(m);
        uint64_t stop = ev < until ? ev : until;
        if (m->frozen || m->cyc < m->stall_until || m->sleeping) {
            if (m->sleeping && exc_pick(m, false) != 0u) {
                m->sleeping = false; /* WFI wakes on a pending enabled interrupt */
            } else {
                uint64_t to = stop;
                if (!m->frozen && m->cyc < m->stall_until && m->stall_until < to) to = m->stall_until;
                if (to > m->cyc) m->cyc = to;
                continue;
            }
        }
        uint32_t exc = exc_pick(m, true);
        if (exc != 0u) {
            uint32_t pc = 0;
            uc_reg_read(m->uc, UC_ARM_REG_PC, &pc);
            if (exc_enter(m, exc, pc) != 0) {
                m->frozen = true;
                continue;
            }
        }
        m->budget = stop;
        if (m->cyc >= m->budget) m->budget = m->cyc + 1u;
        m->stop_req = false;
        uint32_t pc = 0;
        uc_reg_read(m->uc, UC_ARM_REG_PC, &pc);
        uc_err err = uc_emu_start(m->uc, pc | 1u, NEVER_PC, 0, 0);
        m->cyc += m->over;
        m->over = 0;
        m->stop_at_code = false;
        m->st.slices++;
        if (m->cfg.count_check) {
            chk_skip(m, UINT32_MAX);
            if (m->st.instructions_hooked + m->st.instructions_it_skipped != m->st.instructions) {
                m->st.count_mismatches++;
                m->st.instructions_hooked = m->st.instructions - m->st.instructions_it_skipped;
            }
        }
        if (err != UC_ERR_OK) {
            static char why[128];
            uc_reg_read(m->uc, UC_ARM_REG_PC, &pc);
            snprintf(why, sizeof why, "%s at pc 0x%08x (HardFault: the core locks up)", uc_strerror(err), pc);
            m->st.lockup = why;
            m->frozen = true;
            fprintf(stderr, "arm_node: %s\n", why);
            continue;
        }
        if (!m->stop_req && !m->frozen) {
            if (at_wfi(m)) {
                m->sleeping = true;
            } else {
                uc_reg_read(m->uc, UC_ARM_REG_PC, &pc);
                if (pc == NEVER_PC) {
                    fprintf(stderr, "arm_node: error: the image ran into 0x%08x\n", NEVER_PC);
                    return -1;
                }
            }
        }
    }
    m->st.cycles = m->cyc;
    return 0;
}

void am_can_deliver(am_mcu_t *m, const hal_can_frame_t *f)
{
    can_t *c = &m->can;
    if (c->q_n == AM_CAN_QUEUE) {
        m->st.can_rx_overruns++;
        return;
    }
    /* frames queue on the wire behind each other (and behind our own) */
    uint64_t start = c->wire_free > m->cyc ? c->wire_free : m->cyc;
    if (c->q_n > 0) {
        uint64_t last = c->q[(c->q_head + c->q_n - 1) % AM_CAN_QUEUE].at;
        if (last > start) start = last;
    }
    uint64_t at = start + can_frame_cycles(m, f->id & HAL_CAN_EFF_FLAG, f->dlc);
    c->q[(c->q_head + c->q_n) % AM_CAN_QUEUE] = (can_wire_t){*f, at};
    c->q_n++;
}

void am_freeze(am_mcu_t *m)
{
    m->frozen = true;
    m->st.lockup = "frozen by a fault script";
}

uint64_t am_cycles(const am_mcu_t *m) { return m->cyc; }
aj_t *am_jointio(am_mcu_t *m) { return &m->jio; }

const char *am_emulator(void)
{
    static char v[32];
    unsigned major = 0, minor = 0;
    unsigned ver = uc_version(&major, &minor);
    snprintf(v, sizeof v, "unicorn %u.%u.%u", major, minor, (ver >> 8) & 0xFFu);
    return v;
}
const am_stats_t *am_stats(const am_mcu_t *m) { return &m->st; }
bool am_has_step_marks(const am_mcu_t *m) { return m->mark_ctrl != 0u; }

uint32_t am_pc(const am_mcu_t *m)
{
    uint32_t pc = 0;
    uc_reg_read(m->uc, UC_ARM_REG_PC, &pc);
    return pc;
}

/* ---- ELF ------------------------------------------------------------------ */

static int load_elf(am_mcu_t *m, const char *path)
{
    FILE *fp = fopen(path, "rb");
    if (!fp) {
        fprintf(stderr, "arm_node: error: --elf %s: %s\n", path, strerror(errno));
        return -1;
    }
    fseek(fp, 0, SEEK_END);
    long len = ftell(fp);
    fseek(fp, 0, SEEK_SET);
    uint8_t *buf = len > 0 ? malloc((size_t)len) : NULL;
    int rc = -1;
    if (!buf || fread(buf, 1, (size_t)len, fp) != (size_t)len) {
        fprintf(stderr, "arm_node: error: --elf %s: cannot read\n", path);
        goto out;
    }
    const Elf32_Ehdr *eh = (const Elf32_Ehdr *)buf;
    if ((size_t)len < sizeof *eh || memcmp(eh->e_ident, ELFMAG, SELFMAG) != 0 || eh->e_ident[EI_CLASS] != ELFCLASS32 ||
        eh->e_machine != EM_ARM) {
        fprintf(stderr, "arm_node: error: --elf %s: not a 32-bit ARM ELF image\n", path);
        goto out;
    }
    for (int i = 0; i < eh->e_phnum; i++) {
        const Elf32_Phdr *ph = (const Elf32_Phdr *)(buf + eh->e_phoff + (size_t)i * eh->e_phentsize);
        if (ph->p_type != PT_LOAD || ph->p_filesz == 0) continue;
        if (ph->p_paddr < FLASH_BASE || ph->p_paddr + ph->p_filesz > FLASH_BASE + FLASH_SIZE ||
            ph->p_offset + ph->p_filesz > (size_t)len) {
            fprintf(stderr, "arm_node: error: --elf %s: segment at 0x%08x is not in flash\n", path, ph->p_paddr);
            goto out;
        }
        memcpy(m->flash + (ph->p_paddr - FLASH_BASE), buf + ph->p_offset, ph->p_filesz);
    }
    /* step markers from the symbol table (optional) */
    for (int i = 0; i < eh->e_shnum; i++) {
        const Elf32_Shdr *sh = (const Elf32_Shdr *)(buf + eh->e_shoff + (size_t)i * eh->e_shentsize);
        if (sh->sh_type != SHT_SYMTAB) continue;
        const Elf32_Shdr *strs = (const Elf32_Shdr *)(buf + eh->e_shoff + (size_t)sh->sh_link * eh->e_shentsize);
        const char *names = (const char *)buf + strs->sh_offset;
        for (uint32_t k = 0; k < sh->sh_size / sizeof(Elf32_Sym); k++) {
            const Elf32_Sym *s = (const Elf32_Sym *)(buf + sh->sh_offset) + k;
            const char *nm = names + s->st_name;
            uint32_t a = s->st_value & ~1u;
            if (strcmp(nm, "jc_step_control") == 0) m->mark_ctrl = a;
            else if (strcmp(nm, "jc_step_current") == 0) m->mark_cur = a;
            else if (strcmp(nm, "jbm_step") == 0 || strcmp(nm, "board_step_end") == 0) m->mark_model = a;
        }
    }
    rc = 0;
out:
    free(buf);
    fclose(fp);
    return rc;
}

static int nvm_open(am_mcu_t *m, const char *path)
{
    m->nvm_fd = -1;
    if (!path) return 0;
    int fd = open(path, O_RDWR | O_CREAT, 0644);
    if (fd < 0) {
        fprintf(stderr, "arm_node: error: --flash %s: %s\n", path, strerror(errno));
        return -1;
    }
    struct stat sb;
    uint8_t *nvm = m->flash + (NVM_BASE - FLASH_BASE);
    if (fstat(fd, &sb) == 0 && sb.st_size == (off_t)NVM_SIZE) {
        if (pread(fd, nvm, NVM_SIZE, 0) != (ssize_t)NVM_SIZE) {
            fprintf(stderr, "arm_node: error: --flash %s: %s\n", path, strerror(errno));
            close(fd);
            return -1;
        }
    } else if (sb.st_size != 0) {
        fprintf(stderr, "arm_node: error: --flash %s: %lld bytes, want %u (sectors 1-2) or an empty file\n", path,
                (long long)sb.st_size, NVM_SIZE);
        close(fd);
        return -1;
    } else if (pwrite(fd, nvm, NVM_SIZE, 0) != (ssize_t)NVM_SIZE) {
        fprintf(stderr, "arm_node: error: --flash %s: %s\n", path, strerror(errno));
        close(fd);
        return -1;
    }
    m->nvm_fd = fd;
    return 0;
}

int am_open(am_mcu_t **out, const am_config_t *cfg)
{
    am_mcu_t *m = calloc(1, sizeof *m);
    if (!m) return -1;
    m->cfg = *cfg;
    m->nvm_fd = -1;
    m->flash = aligned_alloc(4096, FLASH_SIZE);
    m->sram = aligned_alloc(4096, SRAM_SIZE);
    m->ccm = aligned_alloc(4096, CCM_SIZE);
    if (!m->flash || !m->sram || !m->ccm) goto fail;
    memset(m->flash, 0xFF, FLASH_SIZE);
    memset(m->sram, 0, SRAM_SIZE);
    memset(m->ccm, 0, CCM_SIZE);
    if (load_elf(m, cfg->elf_path) != 0 || nvm_open(m, cfg->flash_path) != 0) goto fail;
    uc_err e = uc_open(UC_ARCH_ARM, UC_MODE_THUMB, &m->uc);
#ifdef AM_VTLB
    /* 4 KiB pages (Unicorn's ARM default: 1 KiB): blocks chain directly only
     * within a page (docs/board.md "Speed"); the map below is 4 KiB aligned.
     * (2.0's page size setting fails after the CPU model and is off by one.) */
    if (e == UC_ERR_OK) e = uc_ctl_set_page_size(m->uc, 4096);
#endif
    if (e == UC_ERR_OK) e = uc_ctl_set_cpu_model(m->uc, UC_CPU_ARM_CORTEX_M4);
#ifdef AM_VTLB
    if (e == UC_ERR_OK) e = uc_ctl_tlb_mode(m->uc, UC_TLB_VIRTUAL);
#endif
    const uint32_t rx = UC_PROT_READ | UC_PROT_EXEC, rw = UC_PROT_READ | UC_PROT_WRITE;
    if (e == UC_ERR_OK) e = uc_mem_map_ptr(m->uc, 0, SECTOR0_SIZE, rx, m->flash); /* boot alias */
    if (e == UC_ERR_OK) e = uc_mem_map_ptr(m->uc, FLASH_BASE, SECTOR0_SIZE, rx, m->flash);
    if (e == UC_ERR_OK) e = uc_mmio_map(m->uc, NVM_BASE, NVM_SIZE, nvm_read, m, nvm_write, m);
    if (e == UC_ERR_OK)
        e = uc_mem_map_ptr(m->uc, CODE_BASE, FLASH_SIZE - (CODE_BASE - FLASH_BASE), rx, m->flash + (CODE_BASE - FLASH_BASE));
    /* SRAM not executable (the images run from flash): see hook_tlb */
    if (e == UC_ERR_OK) e = uc_mem_map_ptr(m->uc, SRAM_BASE, SRAM_SIZE, rw, m->sram);
    if (e == UC_ERR_OK) e = uc_mem_map_ptr(m->uc, CCM_BASE, CCM_SIZE, rw, m->ccm);
    if (e == UC_ERR_OK) e = uc_mmio_map(m->uc, PERIPH_BASE, PERIPH_SIZE, periph_read, m, periph_write, m);
    if (e == UC_ERR_OK) e = uc_mmio_map(m->uc, SCS_BASE, SCS_SIZE, scs_read, m, scs_write, m);
    if (e == UC_ERR_OK) e = uc_mmio_map(m->uc, DWT_BASE, 0x1000, dwt_read, m, dwt_write, m);
    if (e == UC_ERR_OK) e = uc_mmio_map(m->uc, DBGMCU_BASE, 0x1000, dbg_read, m, dbg_write, m);
    uc_hook h;
    if (e == UC_ERR_OK) e = uc_hook_add(m->uc, &h, UC_HOOK_BLOCK, (void *)hook_block, m, 1, 0);
#ifdef AM_VTLB
    if (e == UC_ERR_OK) e = uc_hook_add(m->uc, &h, UC_HOOK_TLB_FILL, (void *)hook_tlb, m, 1, 0);
#endif
    if (e == UC_ERR_OK && cfg->count_check) e = uc_hook_add(m->uc, &h, UC_HOOK_CODE, (void *)hook_count, m, 1, 0);
    if (e == UC_ERR_OK) e = uc_hook_add(m->uc, &h, UC_HOOK_INTR, (void *)hook_intr, m, 1, 0);
    if (e != UC_ERR_OK) {
        fprintf(stderr, "arm_node: error: unicorn: %s\n", uc_strerror(e));
        goto fail;
    }
    aj_init(&m->jio, jio_pend, m);
    do_power_on(m);
    *out = m;
    return 0;
fail:
    am_close(m);
    return -1;
}

void am_close(am_mcu_t *m)
{
    if (!m) return;
    if (m->uc) uc_close(m->uc);
    if (m->nvm_fd >= 0) close(m->nvm_fd);
    free(m->flash);
    free(m->sram);
    free(m->ccm);
    free(m);
}
