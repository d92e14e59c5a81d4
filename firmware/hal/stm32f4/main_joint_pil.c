/*
 * main_joint_pil.c - joint_ctrl_pil.elf: joint_ctrl on the STM32F407 board,
 * processor-in-the-loop (main_joint.c is the real board with its power stage):
 * the unchanged jc_ application, its I/O over CAN from the plant exactly as
 * the sim HAL's real-time mode does it (JOINT_SENSE / JOINT_SUPPLY in,
 * JOINT_DRIVE out, docs/architecture.md "Joint node I/O"), the sim's board
 * model (firmware/hal/joint_board/jbm.c, the same source) standing in for the
 * power stage and winding, the 50 us current loop run 20 times per 1 ms
 * tick like the sim. Parameters in flash sectors 1-2, watchdog kicked by the
 * application's control step.
 *
 * Joint number: the board id straps PE2..PE0 (1..5) when fitted, else the
 * build-time -DJOINT_NODE_ID=n (CMake HIL_BOARD_JOINT), so one image serves
 * every joint of the arm.
 */
#include <stddef.h>
#include <stdint.h>

#include "board.h"
#include "hil_dbc.h"
#include "jbm.h"
#include "jc.h"
#include "joint_common.h"

#ifndef JOINT_NODE_ID
#define JOINT_NODE_ID 1
#endif
#define CUR_STEP_US 50u
#define TICK_US 1000u
#define FIRST_SAMPLE_WAIT_US 100000u /* then step on the own clock without samples */

_Static_assert(JOINT_NODE_ID >= 1 && JOINT_NODE_ID <= 5, "joint 1..5");
_Static_assert(FLASH_NVM_BANK_BYTES == JC_STORE_SLOT_SIZE, "one store slot per flash bank");

int main(void);

/* Kt per joint, Nm/A, as the sim HAL (reference section 4: D5, M1);
 * winding 0.978 ohm, 0.573 mH (sim defaults). */
static const double kt_Nm_A[5] = {0.0335, 0.0335, 0.0335, 0.051, 0.049};

typedef struct pil {
    board_t board;
    jbm_t model;
    int32_t enc_ticks;
    uint8_t hall;
    bool enc_fresh, enc_error;
    int32_t supply_cV, temp_dC;
    int32_t pwm;
    bool enable;
} pil_t;
_Static_assert(offsetof(pil_t, board) == 0, "the joint_op_ HAL ops take ctx as its board_t");

static pil_t g_pil;
static jc_t g_jc;
static uint8_t g_joint = JOINT_NODE_ID;

static int op_enc_read(void *ctx, int32_t *pos, uint8_t *hall)
{
    pil_t *p = ctx;
    if (!p->enc_fresh) {
        return -HAL_EAGAIN;
    }
    p->enc_fresh = false;
    if (p->enc_error) {
        return -HAL_EIO;
    }
    *pos = p->enc_ticks;
    *hall = p->hall;
    return 0;
}

static int op_cur_read(void *ctx, int32_t *i_mA)
{
    *i_mA = jbm_current_mA(&((pil_t *)ctx)->model);
    return 0;
}

static int op_pwm_write(void *ctx, int32_t pwm, bool enable)
{
    pil_t *p = ctx;
    p->pwm = pwm;
    p->enable = enable;
    return 0;
}

static int op_supply_read(void *ctx, int32_t *cV, int32_t *dC)
{
    pil_t *p = ctx;
    *cV = p->supply_cV;
    *dC = p->temp_dC;
    return 0;
}

static const hal_ops_t g_ops = {
    .can_send = joint_op_can_send,
    .nvm_read = joint_op_nvm_read,
    .nvm_write = joint_op_nvm_write,
    .nvm_size = joint_op_nvm_size,
    .watchdog_kick = joint_op_watchdog_kick,
    .joint_encoder_read = op_enc_read,
    .joint_current_read = op_cur_read,
    .joint_pwm_write = op_pwm_write,
    .joint_supply_read = op_supply_read,
};

static int16_t sat16(int32_t v)
{
    return (int16_t)(v > 32767 ? 32767 : (v < -32768 ? -32768 : v));
}

static void send_drive(pil_t *p)
{
    struct hil_dbc_joint_drive_t m = {
        .winding_current_m_a = sat16(jbm_current_mA(&p->model)),
        .pwm = sat16(p->pwm),
        .phase_voltage_m_v = sat16((int32_t)(p->model.v_phase_V * 1000.0)),
        .motor_enable = p->enable ? 1 : 0,
        .joint = g_joint,
    };
    hal_can_frame_t f = {.id = HIL_DBC_JOINT_DRIVE_FRAME_ID | HAL_CAN_EFF_FLAG};
    int n = hil_dbc_joint_drive_pack(f.data, &m, sizeof f.data);
    if (n > 0) {
        f.dlc = (uint8_t)n;
        (void)bxcan_send(&p->board.can, &f);
    }
}

static void handle(pil_t *p, const hal_can_frame_t *f)
{
    if ((f->id & HAL_CAN_EFF_FLAG) == 0u) {
        jc_on_frame(&g_jc, f); /* TMCL, PD_IN, host heartbeat */
        return;
    }
    uint32_t id = f->id & HAL_CAN_EFF_MASK;
    if (id == HIL_DBC_JOINT_SENSE_FRAME_ID) {
        struct hil_dbc_joint_sense_t m;
        if (hil_dbc_joint_sense_unpack(&m, f->data, f->dlc) == 0 && m.joint == g_joint) {
            p->enc_ticks = m.pos_ticks;
            p->hall = m.hall_state;
            p->enc_error = m.encoder_error != 0;
            p->enc_fresh = true;
            p->model.speed_rpm = m.motor_speed_rpm;
        }
    } else if (id == HIL_DBC_JOINT_SUPPLY_FRAME_ID) {
        struct hil_dbc_joint_supply_t m;
        if (hil_dbc_joint_supply_unpack(&m, f->data, f->dlc) == 0 && m.joint == g_joint) {
            p->supply_cV = m.supply_c_v;
            p->temp_dC = m.temperature_d_c;
            p->model.supply_V = m.supply_c_v / 100.0;
        }
    }
}

int main(void)
{
    /* Standard ids (TMCL, PD, heartbeats; the module id may change at run
     * time via GP 71) and the JOINT_* simulation I/O frames. */
    static const bxcan_filter_t filters[] = {
        {0u, 0u},
        {HIL_DBC_JOINT_SENSE_FRAME_ID | HAL_CAN_EFF_FLAG, 0x1FFF0000u | HAL_CAN_EFF_FLAG},
    };
    pil_t *p = &g_pil;
    uint32_t strap = board_id_strap();
    if (strap >= 1u && strap <= 5u) {
        g_joint = (uint8_t)strap;
    }
    (void)board_init(&p->board, filters, 2u); /* CAN down: bus-off logic retries */
    jbm_params_t bp = {.r_ohm = 0.978, .l_H = 0.573e-3, .kt_Nm_A = kt_Nm_A[g_joint - 1u], .supply_V = 24.0};
    jbm_init(&p->model, &bp);
    p->supply_cV = 2400;
    p->temp_dC = 250;
    jc_cfg_t cfg = {.joint = g_joint};
    if (jc_init(&g_jc, &g_ops, p, &cfg) != 0) {
        for (;;) {
            board_wait_for_interrupt(); /* the watchdog resets us */
        }
    }
    /* The stored TMCL bit rate (GP 69) applies from boot, as on the module;
     * a changed GP 69 takes effect after STGP and a reset. */
    joint_apply_stored_bitrate(&p->board, &g_jc);
    uint64_t boot_us = board_time_us(), next = boot_us;
    uint64_t app_us = 0, last_step_us = boot_us; /* the time handed to the application */
    bool stepped = false; /* the first step waits for the first sample (or the timeout) */
    for (;;) {
        hal_can_frame_t f;
        while (bxcan_recv(&p->board.can, &f) == 1) {
            handle(p, &f);
        }
        uint64_t now = board_time_us();
        (void)bxcan_poll(&p->board.can, (uint32_t)now);
        /* The control step runs on each fresh JOINT_SENSE sample (the plant's
         * tick, as the sim HAL steps on SIM_TICK), at most one per half tick;
         * without samples (plant silent, sensor fault) on its own 1 ms clock,
         * after 100 ms at boot. */
        bool sample = p->enc_fresh && now + TICK_US / 2u >= next;
        /* next: when the next sample is due; half a tick late, the clock steps */
        bool clock = stepped ? now >= next + TICK_US / 2u : now - boot_us >= FIRST_SAMPLE_WAIT_US;
        if (sample || clock) {
            /* The application's time advances by whole periods (the samples'
             * nominal spacing, as SIM_TICK's tick * tick_us natively): the few
             * us of interrupt latency before a step must not make it see
             * 999 us and skip its control loop (jc_step_control runs the
             * loops only when a full period has passed). A stall (flash
             * erase) counts as the periods it lasted. */
            if (stepped) {
                uint64_t periods = (now - last_step_us + TICK_US / 2u) / TICK_US;
                app_us += TICK_US * (periods > 0u ? periods : 1u);
            }
            last_step_us = now;
            stepped = true;
            jc_step_control(&g_jc, app_us);
            for (uint32_t k = 0; k < TICK_US / CUR_STEP_US; k++) {
                jc_step_current(&g_jc);
                jbm_step(&p->model, p->pwm, HAL_JOINT_PWM_FULL, p->enable, CUR_STEP_US * 1e-6);
            }
            send_drive(p);
            next = sample ? now + TICK_US : now + TICK_US / 2u;
            if (now > next + 100000u) {
                next = now + TICK_US; /* stalled (flash erase): don't burst */
            }
            continue;
        }
        board_wait_for_interrupt(); /* SysTick or CAN RX */
    }
}
