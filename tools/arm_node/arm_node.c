/*
 * arm_node.c - build/bin/arm_node: a board image (build/arm/NAME.elf, as
 * `make firmware` writes it) on an emulated STM32F407 as a participant of
 * the plant's run. The bus side is the sim node runtime (sim_node.h): each
 * SIM_TICK hands the frames of the tick to the emulated bxCAN (they arrive
 * one after the other at the bit rate the image set), runs the chip for the
 * tick's emulated time at 168 MHz and sends what its bxCAN transmitted with
 * the SIM_ACK. Options: arm_node --help; docs/board.md "The image in the loop".
 */
#include <stdio.h>
#include <string.h>
#include <time.h>

#include "arm_mcu.h"
#include "hil_cli.h"
#include "hil_dbc.h"
#include "jc_profile.h"
#include "sim_node.h"

#define PROG "arm_node"
#define LOAD_BINS 101 /* per-tick CPU load histogram, 1 % bins */
#define BOOT_MS_DEFAULT 10.0
#define BOOT_TX_MAX 64 /* frames the image sends while booting */
#define LOAD_SERIES_MAX (1u << 20) /* per-tick loads kept for --stats (17 min of 1 ms ticks) */

enum {
    OPT_ELF = SN_OPT_APP,
    OPT_FLASH,
    OPT_JOINT,
    OPT_NODE_ID,
    OPT_KIND,
    OPT_STATS,
    OPT_FREEZE_MS,
    OPT_POWER_CUT,
    OPT_BOOT_MS,
    OPT_PERIOD,
    OPT_JOINT_IO,
    OPT_COUNT_CHECK,
};

typedef struct arm {
    sn_node_t *node;
    am_mcu_t *mcu;
    am_config_t cfg;
    const char *stats_path;
    long node_id, kind, joint, period_ticks;
    double freeze_ms;
    double boot_ms;
    uint64_t boot_cycles;  /* power-on this long before the first tick */
    bool started;          /* first tick seen */
    bool realtime;         /* --realtime */
    bool joint_io;         /* --joint-io: the plant's JOINT_* frames go to the board's pins */
    hal_can_frame_t boot_tx[BOOT_TX_MAX];
    int n_boot_tx;
    bool boot_deferred;    /* --joint-io: power-on once the plant's start state is known */
    hal_can_frame_t early[BOOT_TX_MAX]; /* bus frames that came before it */
    int n_early;
    bool frozen;
    uint64_t t0_us;
    uint64_t last_busy, ticks;
    double load_max, load_sum;
    uint64_t load_max_tick; /* ticks since power-on */
    uint64_t load_ticks;    /* ticks counted in the load figures */
    bool mcu_has_marks;     /* the image has the step symbols */
    uint32_t period_us;     /* one step's emulated time */
    uint64_t load_hist[LOAD_BINS];
    uint64_t load_first_tick;           /* tick index of load_series[0] */
    uint32_t n_series;
} arm_t;

static float s_load_series[LOAD_SERIES_MAX];

static void on_tx(void *ctx, const hal_can_frame_t *f)
{
    arm_t *a = ctx;
    if (!a->started) { /* booting before the run: leave with the first tick */
        if (a->n_boot_tx < BOOT_TX_MAX) a->boot_tx[a->n_boot_tx++] = *f;
        return;
    }
    (void)sn_send(a->node, f);
}

/* --joint-io: the plant's sensor frames are the board's analog and encoder
 * inputs (arm_jointio.c), not bus traffic for the image; true if taken. */
static bool jointio_frame(arm_t *a, const hal_can_frame_t *f)
{
    if (!a->joint_io || !(f->id & HAL_CAN_EFF_FLAG)) return false;
    uint32_t id = f->id & HAL_CAN_EFF_MASK;
    aj_t *j = am_jointio(a->mcu);
    if (id == HIL_DBC_JOINT_SENSE_FRAME_ID) {
        struct hil_dbc_joint_sense_t m;
        if (hil_dbc_joint_sense_unpack(&m, f->data, f->dlc) == 0 && m.joint == a->joint)
            aj_sense(j, am_cycles(a->mcu), m.pos_ticks, m.hall_state, m.motor_speed_rpm);
        return true;
    }
    if (id == HIL_DBC_JOINT_SUPPLY_FRAME_ID) {
        struct hil_dbc_joint_supply_t m;
        if (hil_dbc_joint_supply_unpack(&m, f->data, f->dlc) == 0 && m.joint == a->joint)
            aj_supply(j, am_cycles(a->mcu), m.supply_c_v / 100.0, m.temperature_d_c / 10.0);
        return true;
    }
    return false;
}

static int16_t sat16(int32_t v) { return (int16_t)(v > INT16_MAX ? INT16_MAX : (v < INT16_MIN ? INT16_MIN : v)); }

/* The tick's JOINT_DRIVE from the board model, as the native node sends it. */
static void jointio_drive(arm_t *a)
{
    aj_drive_t d = aj_drive(am_jointio(a->mcu), am_cycles(a->mcu));
    struct hil_dbc_joint_drive_t m = {.winding_current_m_a = sat16(d.i_mA), .pwm = sat16(d.pwm),
                                      .phase_voltage_m_v = sat16(d.v_mV), .motor_enable = d.enable ? 1 : 0,
                                      .joint = (uint8_t)a->joint};
    hal_can_frame_t f = {.id = HIL_DBC_JOINT_DRIVE_FRAME_ID | HAL_CAN_EFF_FLAG};
    int n = hil_dbc_joint_drive_pack(f.data, &m, sizeof f.data);
    if (n > 0) {
        f.dlc = (uint8_t)n;
        (void)sn_send(a->node, &f);
    }
}

static void app_on_frame(void *ctx, const hal_can_frame_t *f, uint64_t now_us)
{
    (void)now_us;
    arm_t *a = ctx;
    if (jointio_frame(a, f)) return;
    if (a->boot_deferred) {
        if (a->n_early < BOOT_TX_MAX) a->early[a->n_early++] = *f;
        return;
    }
    am_can_deliver(a->mcu, f);
}

/* The boot: boot_ms of emulated time before the run's first tick. With
 * --joint-io it runs at the first tick, after that tick's JOINT_SENSE set
 * the encoder and halls, so the board powers on with the motor where the
 * plant starts it (as the native node's first sample); the tick's bus
 * frames then arrive after the boot, at the tick's start. */
static int boot(arm_t *a)
{
    a->boot_deferred = false;
    if (am_run_until(a->mcu, a->boot_cycles) != 0) return -1;
    a->last_busy = am_stats(a->mcu)->busy_cycles; /* the first tick's load is its own, not the boot's */
    for (int i = 0; i < a->n_early; i++) am_can_deliver(a->mcu, &a->early[i]);
    a->n_early = 0;
    return 0;
}

static uint16_t app_on_tick(void *ctx, const sn_tick_t *t)
{
    arm_t *a = ctx;
    if (t->first) {
        if (a->boot_deferred && boot(a) != 0) fprintf(stderr, PROG ": error: emulation failed\n");
        a->t0_us = t->now_us; /* the run starts boot_ms after power-on */
        a->started = true;
        for (int i = 0; i < a->n_boot_tx; i++) (void)sn_send(a->node, &a->boot_tx[i]);
    }
    uint64_t rel_us = t->now_us - a->t0_us;
    if (a->freeze_ms > 0 && !a->frozen && (double)rel_us >= a->freeze_ms * 1000.0) {
        /* MS after the run's start */
        am_freeze(a->mcu);
        a->frozen = true;
        fprintf(stderr, PROG ": CPU frozen at %.1f ms (fault)\n", (double)rel_us / 1000.0);
    }
    /* lockstep: up to the end of the tick; realtime: one period per step, so
     * emulated time runs slower than the wall clock when the host cannot keep
     * up (instead of ever longer slices and late replies) */
    uint64_t end = a->realtime ? am_cycles(a->mcu) + (uint64_t)t->period_us * AM_CYCLES_PER_US
                               : a->boot_cycles + (rel_us + t->period_us) * AM_CYCLES_PER_US;
    bool booted = am_stats(a->mcu)->ctrl_steps > 0u; /* boot ticks are not control ticks */
    if (am_run_until(a->mcu, end) != 0) {
        fprintf(stderr, PROG ": error: emulation failed\n");
    }
    if (a->joint_io) jointio_drive(a);
    const am_stats_t *s = am_stats(a->mcu);
    double load = (double)(s->busy_cycles - a->last_busy) / ((double)t->period_us * AM_CYCLES_PER_US);
    a->last_busy = s->busy_cycles;
    a->ticks++;
    a->period_us = t->period_us;
    if (!booted && a->mcu_has_marks) return 0;
    if (a->load_ticks == 0u) a->load_first_tick = a->ticks - 1u;
    if (a->n_series < LOAD_SERIES_MAX) s_load_series[a->n_series++] = (float)load;
    a->load_ticks++;
    a->load_sum += load;
    if (load > a->load_max) {
        a->load_max = load;
        a->load_max_tick = a->ticks - 1u;
    }
    int bin = (int)(load * 100.0);
    a->load_hist[bin < 0 ? 0 : (bin >= LOAD_BINS ? LOAD_BINS - 1 : bin)]++;
    return 0;
}

static void write_stats(arm_t *a)
{
    if (!a->stats_path || !a->mcu) return;
    FILE *f = fopen(a->stats_path, "w");
    if (!f) {
        fprintf(stderr, PROG ": warning: --stats %s: cannot write\n", a->stats_path);
        return;
    }
    const am_stats_t *s = am_stats(a->mcu);
    const double cyc_ms = AM_SYSCLK_HZ / 1000.0, cyc_50us = AM_SYSCLK_HZ / 20000.0;
    fprintf(f, "{\n \"elf\": \"%s\",\n \"emulator\": \"%s\",\n \"cpu_hz\": %u,\n \"ticks\": %llu,\n", a->cfg.elf_path,
            am_emulator(), AM_SYSCLK_HZ, (unsigned long long)a->ticks);
    fprintf(f, " \"cpu_load_max_tick\": %llu,\n", (unsigned long long)a->load_max_tick);
    fprintf(f, " \"cpu_load_max\": %.6f,\n \"cpu_load_mean\": %.6f,\n", a->load_max,
            a->load_ticks ? a->load_sum / (double)a->load_ticks : 0.0);
    fprintf(f, " \"load_ticks\": %llu,\n \"boot_cycles\": %llu,\n", (unsigned long long)a->load_ticks,
            (unsigned long long)s->first_ctrl_cycle);
    fprintf(f, " \"control_step_cycles_max\": %llu,\n \"control_step_load_max\": %.6f,\n",
            (unsigned long long)s->ctrl_cycles_max, (double)s->ctrl_cycles_max / cyc_ms);
    fprintf(f, " \"current_step_cycles_max\": %llu,\n \"current_step_load_max\": %.6f,\n",
            (unsigned long long)s->cur_cycles_max, (double)s->cur_cycles_max / cyc_50us);
    fprintf(f, " \"control_steps\": %llu,\n \"current_steps\": %llu,\n", (unsigned long long)s->ctrl_steps,
            (unsigned long long)s->cur_steps);
    fprintf(f, " \"instructions\": %llu,\n \"cycles\": %llu,\n \"busy_cycles\": %llu,\n",
            (unsigned long long)s->instructions, (unsigned long long)s->cycles, (unsigned long long)s->busy_cycles);
    fprintf(f, " \"irqs\": %llu,\n \"resets_iwdg\": %llu,\n \"resets_power\": %llu,\n \"resets_sys\": %llu,\n",
            (unsigned long long)s->irqs, (unsigned long long)s->resets_iwdg, (unsigned long long)s->resets_power,
            (unsigned long long)s->resets_sys);
    fprintf(f, " \"can_tx\": %llu,\n \"can_rx\": %llu,\n \"can_rx_overruns\": %llu,\n \"can_rx_filtered\": %llu,\n",
            (unsigned long long)s->can_tx, (unsigned long long)s->can_rx, (unsigned long long)s->can_rx_overruns,
            (unsigned long long)s->can_rx_filtered);
    fprintf(f, " \"flash_erases\": %llu,\n \"flash_programs\": %llu,\n", (unsigned long long)s->flash_erases,
            (unsigned long long)s->flash_programs);
    const aj_t *jio = am_jointio(a->mcu);
    fprintf(f, " \"tim1_updates\": %llu,\n \"adc_conversions\": %llu,\n \"overcurrent_trips\": %llu,\n",
            (unsigned long long)jio->updates, (unsigned long long)jio->conversions,
            (unsigned long long)jio->breaks);
    fprintf(f, " \"blocks\": %llu,\n \"slices\": %llu,\n \"tlb_it_fixes\": %llu,\n", (unsigned long long)s->blocks,
            (unsigned long long)s->slices, (unsigned long long)s->tlb_it_fixes);
    if (a->cfg.count_check)
        fprintf(f, " \"instructions_hooked\": %llu,\n \"instructions_it_skipped\": %llu,\n \"count_mismatches\": %llu,\n",
                (unsigned long long)s->instructions_hooked, (unsigned long long)s->instructions_it_skipped,
                (unsigned long long)s->count_mismatches);
    fprintf(f, " \"pc_at_exit\": \"0x%08x\",\n", am_pc(a->mcu));
    struct timespec cpu;
    (void)clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &cpu);
    double cpu_s = (double)cpu.tv_sec + (double)cpu.tv_nsec * 1e-9;
    fprintf(f, " \"process_cpu_s\": %.6f,\n \"instructions_per_cpu_s\": %.0f,\n", cpu_s,
            cpu_s > 0 ? (double)s->instructions / cpu_s : 0.0);
    fprintf(f, " \"lockup\": ");
    if (s->lockup) fprintf(f, "\"%s\",\n", s->lockup);
    else fprintf(f, "null,\n");
    fprintf(f, " \"period_us\": %u,\n \"cpu_load_first_tick\": %llu,\n \"cpu_load_per_tick\": [",
            a->period_us, (unsigned long long)a->load_first_tick);
    for (uint32_t i = 0; i < a->n_series; i++) fprintf(f, "%s%.4f", i ? "," : "", (double)s_load_series[i]);
    fprintf(f, "],\n");
    fprintf(f, " \"cpu_load_hist_pct\": [");
    for (int i = 0; i < LOAD_BINS; i++) fprintf(f, "%s%llu", i ? ", " : "", (unsigned long long)a->load_hist[i]);
    fprintf(f, "]\n}\n");
    fclose(f);
}

static int app_parse_option(void *ctx, int val, const char *arg)
{
    arm_t *a = ctx;
    long v = 0;
    int e = 0;
    switch (val) {
    case OPT_ELF: a->cfg.elf_path = arg; return 0;
    case OPT_FLASH: a->cfg.flash_path = arg; return 0;
    case OPT_STATS: a->stats_path = arg; return 0;
    case OPT_JOINT: return cli_opt_long("--joint", arg, 1, 5, &a->joint);
    case OPT_NODE_ID: return cli_opt_long("--node-id", arg, 1, 127, &a->node_id);
    case OPT_KIND:
        if (strcmp(arg, "joint") == 0) a->kind = HIL_DBC_SIM_HELLO_NODE_KIND_JOINT_CHOICE;
        else if (strcmp(arg, "flight") == 0) a->kind = HIL_DBC_SIM_HELLO_NODE_KIND_FLIGHT_CHOICE;
        else return cli_error("--node-kind: want joint or flight, got '%s'", arg);
        return 0;
    case OPT_FREEZE_MS: return cli_opt_double("--freeze-at-ms", arg, 0, 1e9, &a->freeze_ms);
    case OPT_BOOT_MS: return cli_opt_double("--boot-ms", arg, 0, 10000, &a->boot_ms);
    case OPT_PERIOD: return cli_opt_long("--period-ticks", arg, 1, 1000, &a->period_ticks);
    case OPT_JOINT_IO: a->joint_io = true; return 0;
    case OPT_COUNT_CHECK: a->cfg.count_check = true; return 0;
    case OPT_POWER_CUT:
        e = cli_opt_long("--power-cut-at-op", arg, 0, 1000000000L, &v);
        a->cfg.power_cut_at_op = (uint32_t)v;
        return e;
    default: return cli_error("unknown option (internal %d)", val);
    }
}

static int app_init(void *ctx, sn_node_t *node, const sn_config_t *cfg, sn_identity_t *id)
{
    arm_t *a = ctx;
    a->node = node;
    if (!a->cfg.elf_path) return cli_error("--elf is required (see --help)");
    a->cfg.strap = (uint32_t)a->joint;
    a->cfg.tx = on_tx;
    a->cfg.tx_ctx = a;
    a->cfg.verbose = cfg->verbose;
    a->realtime = cfg->realtime;
    if (a->joint_io && !a->joint) return cli_error("--joint-io needs --joint N (the motor of joint N)");
    if (am_open(&a->mcu, &a->cfg) != 0) return SN_EXIT_USAGE;
    if (a->joint_io) {
        /* the motor on the board: the youBot joint's (the sim node's defaults) */
        const jc_profile_t *p = jc_profile_youbot((uint8_t)a->joint);
        jbm_params_t bp = {.r_ohm = p->r_mohm / 1000.0, .l_H = p->l_uH * 1e-6, .kt_Nm_A = p->kt_uNm_A / 1e6,
                           .supply_V = 24.0};
        aj_connect(am_jointio(a->mcu), &bp);
    }
    a->mcu_has_marks = am_has_step_marks(a->mcu);
    a->boot_cycles = (uint64_t)(a->boot_ms * 1000.0) * AM_CYCLES_PER_US;
    a->boot_deferred = a->joint_io;
    if (!a->joint_io && boot(a) != 0) return SN_EXIT_GONE;
    long nid = a->node_id ? a->node_id : (a->joint ? a->joint : 1);
    *id = (sn_identity_t){.node_id = (uint8_t)nid, .node_kind = (uint8_t)a->kind,
                          .period_ticks = (uint16_t)a->period_ticks};
    return 0;
}

static void app_fini(void *ctx)
{
    arm_t *a = ctx;
    write_stats(a);
    const am_stats_t *s = a->mcu ? am_stats(a->mcu) : NULL;
    if (s && s->lockup) fprintf(stderr, PROG ": core stopped: %s\n", s->lockup);
    am_close(a->mcu);
    a->mcu = NULL;
}

static const struct option arm_options[] = {
    {"elf", required_argument, 0, OPT_ELF},
    {"flash", required_argument, 0, OPT_FLASH},
    {"joint", required_argument, 0, OPT_JOINT},
    {"node-id", required_argument, 0, OPT_NODE_ID},
    {"node-kind", required_argument, 0, OPT_KIND},
    {"stats", required_argument, 0, OPT_STATS},
    {"freeze-at-ms", required_argument, 0, OPT_FREEZE_MS},
    {"power-cut-at-op", required_argument, 0, OPT_POWER_CUT},
    {"boot-ms", required_argument, 0, OPT_BOOT_MS},
    {"period-ticks", required_argument, 0, OPT_PERIOD},
    {"joint-io", no_argument, 0, OPT_JOINT_IO},
    {"count-check", no_argument, 0, OPT_COUNT_CHECK},
    {0, 0, 0, 0},
};

static const sn_app_t arm_app = {
    .prog = PROG,
    .synopsis = "--elf IMAGE [--flash FILE] [--joint N] [--node-id N] [--node-kind joint|flight]\n"
                "                [--period-ticks N] [--joint-io]\n"
                "                [--boot-ms MS] [--stats FILE] [--freeze-at-ms MS] [--power-cut-at-op N]\n"
                "                [--count-check]",
    .help = "A board image on an emulated STM32F407 (Cortex-M4F, 168 MHz; Unicorn) as a\n"
            "participant of the plant (docs/board.md \"The image in the loop\").\n"
            "\n"
            "  --elf IMAGE          the image `make firmware` wrote (build/arm/joint_ctrl.elf)\n"
            "  --flash FILE         flash sectors 1-2 (the parameter store) in FILE, 32 KiB,\n"
            "                       created erased if empty or missing (default: RAM only)\n"
            "  --joint N            the board id straps PE2..PE0 read N (joint 1..5; default\n"
            "                       0: open, the image's build-time joint)\n"
            "  --node-id N          SIM_HELLO node id (default: the joint, else 1)\n"
            "  --node-kind K        SIM_HELLO kind, joint or flight (default joint)\n"
            "  --period-ticks N     SIM_HELLO period: the chip runs N ticks per SIM_TICK\n"
            "                       (default 1; the flight controller: 10)\n"
            "  --joint-io           the real joint board (build/arm/joint_ctrl.elf): the plant's\n"
            "                       JOINT_SENSE/JOINT_SUPPLY drive the encoder timer, halls and\n"
            "                       ADC inputs, the board model runs on TIM1's duty, its current\n"
            "                       in the ADC, JOINT_DRIVE from it each tick (needs --joint)\n"
            "  --boot-ms MS         power-on MS emulated ms before the run's first tick, so the\n"
            "                       image has booted when the plant starts, as a native node\n"
            "                       (default 10; frames sent meanwhile leave with tick 0)\n"
            "  --stats FILE         at exit: CPU load per tick (cpu_load_max, of 168 MHz), the\n"
            "                       control/current step cycles, counters, as JSON\n"
            "  --freeze-at-ms MS    fault: the core stops executing MS after power-on (the\n"
            "                       watchdog then resets it)\n"
            "  --power-cut-at-op N  fault: power lost half way through the Nth flash program\n"
            "                       or erase (from 1), then a power-on reset\n"
            "  --count-check        count every instruction once more with a per-instruction\n"
            "                       hook beside the per-block count (slow; --stats then has\n"
            "                       instructions_hooked and count_mismatches, which must be 0)\n",
    .options = arm_options,
    .parse_option = app_parse_option,
    .default_channel = SN_JOINT_DEFAULT_CHANNEL,
    .default_idle_timeout_s = 30,
    .init = app_init,
    .on_frame = app_on_frame,
    .on_tick = app_on_tick,
    .fini = app_fini,
};

int main(int argc, char **argv)
{
    static arm_t a = {.kind = HIL_DBC_SIM_HELLO_NODE_KIND_JOINT_CHOICE, .boot_ms = BOOT_MS_DEFAULT,
                      .period_ticks = 1};
    return sn_main(&arm_app, &a, argc, argv);
}
