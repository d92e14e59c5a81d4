/*
 * jc.h - youBot joint controller application (TMCM-1610 firmware 2.00 as
 * the youBot driver uses it), against hal.h only. Freestanding.
 *
 * Entry points (the platform calls them; the app never reads a clock):
 *   jc_init(self, ops, ctx, cfg)    once; loads the parameter store
 *   jc_on_frame(self, frame)        every received CAN frame
 *   jc_step_control(self, now_us)   every 1 ms (runs the position/velocity
 *                                   loops each AP 133 ms, timeouts, cyclic
 *                                   frames)
 *   jc_step_current(self)           every 50 us (current loop each AP 134
 *                                   calls)
 *
 * Modules: jc.c modes, cascade, safety and parameters; jc_dispatch.c what a
 * received frame does and the cyclic frames (jc_on_frame, jc_send_cyclic),
 * through the functions declared here only; jc_tmcl.c the pure wire codec;
 * jc_params.c the parameter tables; jc_store.c the non-volatile image.
 */
#ifndef JC_H
#define JC_H

#include <stdbool.h>
#include <stdint.h>

#include "fx_filt.h"
#include "fx_i2t.h"
#include "fx_pid.h"
#include "fx_ramp.h"
#include "hal.h"
#include "jc_params.h"
#include "jc_profile.h"
#include "jc_store.h"
#include "jc_tmcl.h"


/* Status flag bits (AP 156, PD_OUT_B) - youBot layout; bit 18 is ours. */
#define JC_F_OVERCURRENT (1u << 0)
#define JC_F_UNDERVOLTAGE (1u << 1)
#define JC_F_OVERVOLTAGE (1u << 2)
#define JC_F_OVERTEMP (1u << 3)
#define JC_F_HALTED (1u << 4)
#define JC_F_HALL_ERR (1u << 5)
#define JC_F_ENCODER_ERR (1u << 6)
#define JC_F_SINE_INIT_ERR (1u << 7)
#define JC_F_PWM_MODE (1u << 8)
#define JC_F_VEL_MODE (1u << 9)
#define JC_F_POS_MODE (1u << 10)
#define JC_F_CUR_MODE (1u << 11)
#define JC_F_EMERGENCY (1u << 12)
#define JC_F_FREERUNNING (1u << 13)
#define JC_F_POS_END (1u << 14)
#define JC_F_INITIALIZED (1u << 15)
#define JC_F_TIMEOUT (1u << 16)
#define JC_F_I2T (1u << 17)
#define JC_F_HOST_HB_LOST (1u << 18)

#define JC_SENSOR_TIMEOUT_US 10000 /* docs/architecture.md */
#define JC_PROTECT_PASSWORD 5648   /* AP 248 (0x1610; real value unknown) */
#define JC_CURRENT_I_DIV 65536     /* current-loop K: the 1630 fw 2.x value */
#define JC_VEL_WINDOW_MS 2         /* DisDer window for the actual velocity */

/* AP 91 (ours, JC_AP_SAFE_STATE): the safe state a detected fault leaves
 * the joint in. */
#define JC_SAFE_OFF 0   /* bridge off, the joint free-wheels (the real board) */
#define JC_SAFE_BRAKE 1 /* windings shorted (bridge on, V = 0), current limited to AP 6 */
#define JC_SAFE_HOLD 2  /* hold the position; brake when the encoder is not valid */
/* AP 92 (ours, JC_AP_KE): back-EMF constant, uV/rpm (Kt 33.5 mNm/A = 3508
 * uV/rpm); 0 = no back-EMF bound on the PWM. */
#define JC_HOLD_RPM 30 /* safe hold: position held from below this speed */
/* Encoder plausibility: a back-EMF (V - R i, averaged over a control period)
 * worth more than JC_ENC_STUCK_RPM while the count has not moved for
 * JC_ENC_STUCK_MS -> encoder error (bit 6), the sensor-loss safe state. */
#define JC_ENC_STUCK_RPM 500
#define JC_ENC_STUCK_MS 20

typedef enum jc_mode {
    JC_MODE_OFF = 0, /* bridge disabled (fault stop, boot) */
    JC_MODE_POS,
    JC_MODE_VEL,
    JC_MODE_CUR,
    JC_MODE_PWM,
    JC_MODE_BRAKE, /* safe state: windings shorted, current limited to AP 6 */
} jc_mode_t;

typedef struct jc_cfg {
    uint8_t joint;                 /* youBot joint 1..5, used when profile is NULL */
    const jc_profile_t *profile;   /* the joint profile (jc_profile.h), or NULL */
} jc_cfg_t;

/** The frame side's own state (jc_dispatch.c). */
typedef struct jc_link {
    bool pd_pending;      /* a PD_IN arrived: answer PD_OUT_A/B this tick */
    bool hb_boot_sent;
    uint64_t next_hb_us;
} jc_link_t;

typedef struct jc {
    const hal_ops_t *ops;
    void *ctx;
    uint8_t joint;        /* module id (the profile's): default ids, store image */
    uint8_t set;          /* factory column (the profile's) */
    const jc_profile_t *profile;

    int32_t ap[JC_NUM_AP];
    int32_t gp[JC_NUM_GP];
    int32_t uv[JC_NUM_UV];

    jc_mode_t mode;
    fx_pid_t pid_pos, pid_vel, pid_cur;
    fx_ramp_t ramp;
    fx_disder_t vel_dd;
    fx_i2t_t i2t;

    int32_t enc_raw;      /* last encoder count from the HAL */
    int32_t enc_offset;   /* AP1 = enc_raw + enc_offset */
    bool sensor_ok;
    bool have_sensor;
    bool sensor_lost;     /* timeout event taken */
    int32_t i_set_mA;     /* velocity-loop output / current-mode target */
    int32_t pwm;
    bool enable;
    bool protect_unlocked;
    bool eeprom_locked;
    uint32_t flags;

    uint64_t now_us;
    uint64_t last_ctrl_us;
    bool ctrl_started;
    uint64_t last_sense_us;
    uint64_t last_cmd_us;
    bool cmd_armed;       /* command timeout armed by the first PD_IN */
    uint64_t host_hb_us;  /* last host heartbeat (or enable time) */
    uint16_t cur_div;
    uint8_t dout;         /* digital outputs 0..7 (SIO / GIO bank 2) */
    jc_link_t link;       /* jc_dispatch.c's own */

    bool cur_init;        /* next current step: start the PID at the back-EMF */
    bool bridge_prev;     /* bridge enabled in the last current step */
    int64_t emf_acc_mV;   /* sum of V - R i over the current steps of a period */
    int32_t emf_n;
    int32_t stuck_ms;     /* ms the count has not moved with a back-EMF present */
    int32_t stuck_pos;
    bool enc_stuck;       /* encoder implausible until the count moves again */
    bool enc_new;         /* a new encoder sample since the last control period */
    bool vel_gap;         /* a period without one: velocity held, DisDer restarts */
    bool hold_pending;    /* safe hold: braking with v_set 0, then hold the position */

    jc_store_t store;
} jc_t;

/** 0, or -HAL_EINVAL (no profile / bad joint / missing ops). A missing or corrupt store
 *  is not an error (factory values, GP 200 says so). */
int jc_init(jc_t *self, const hal_ops_t *ops, void *ctx, const jc_cfg_t *cfg);
/** Handle one received frame (TMCL request, PD_IN, host heartbeat). */
void jc_on_frame(jc_t *self, const hal_can_frame_t *frame);
/** Called every 1 ms with the time in us. */
void jc_step_control(jc_t *self, uint64_t now_us);
/** Called every 50 us (20 per control tick). */
void jc_step_current(jc_t *self);

/* Parameter access as TMCL sees it; return a TMCL status code (JC_ST_*)
 * and change nothing when it is not JC_ST_OK. */
uint8_t jc_get_ap(jc_t *self, uint8_t num, int32_t *value);
uint8_t jc_set_ap(jc_t *self, uint8_t num, int32_t value);
uint8_t jc_get_gp(jc_t *self, uint8_t bank, uint8_t num, int32_t *value);
uint8_t jc_set_gp(jc_t *self, uint8_t bank, uint8_t num, int32_t value);
/** STAP / RSAP, STGP / RSGP: write one value to the store (durable when it
 *  returns), or take it back from the store (factory value if never stored). */
uint8_t jc_store_ap(jc_t *self, uint8_t num);
uint8_t jc_restore_ap(jc_t *self, uint8_t num);
uint8_t jc_store_gp(jc_t *self, uint8_t bank, uint8_t num);
uint8_t jc_restore_gp(jc_t *self, uint8_t bank, uint8_t num);
/** MST / PD stop: target velocity 0 (a joint that is off stays off). */
uint8_t jc_stop(jc_t *self);
/** SIO bank 2: digital output port 0..7 to value 0 or 1. */
uint8_t jc_set_output(jc_t *self, uint8_t port, int32_t value);
/** GIO: bank 0 digital inputs, 1 analog inputs, 2 outputs. */
uint8_t jc_get_io(jc_t *self, uint8_t bank, uint8_t port, int32_t *value);
/** Count one event in a GP counter (JC_GP_CNT_*), saturating. */
void jc_count(jc_t *self, uint8_t gp_counter);
/** A command arrived now: feeds the AP 90 timeout (a cyclic one arms it). */
void jc_note_command(jc_t *self, bool cyclic);
/** The host heartbeat arrived now. */
void jc_note_host_heartbeat(jc_t *self);

/** jc_dispatch.c: the cyclic frames due now (PD_OUT_A/B after a PD_IN,
 *  heartbeat); jc_step_control calls it once per tick. */
void jc_send_cyclic(jc_t *self);

/** Factory value of AP num in profile p (false if no such parameter). */
bool jc_ap_factory(const jc_profile_t *p, uint8_t num, int32_t *value);

#endif /* JC_H */
