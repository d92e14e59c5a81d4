/*
 * fc_app.h - the flight controller application: FCL mission over ISO-TP,
 * mission sequencing, modes, sensor and link supervision, control law.
 *
 * Given a HAL table at init and handed time: fc_app_rx() for each frame
 * received, fc_app_step() every 0.01 s of sim time (it sends HELI_ACT, and
 * FC_STATUS / heartbeat at their periods, FC_EVENT on events).
 * Axis convention and units: fc_ctrl.h and docs/helicopter.md.
 */
#ifndef FC_APP_H
#define FC_APP_H

#include <stdbool.h>
#include <stdint.h>

#include "fc_ctrl.h"
#include "fc_fcl.h"
#include "isotp.h"
#include "hal.h"

#define FC_QUEUE_LEN 8
#define FC_ISOTP_MAX_LEN 1024u /* longest FCL text accepted, bytes (ISO-TP overflow above) */
#define FC_NODE_ID 16

/* CAN ids (tools/dbc/hil.dbc) */
#define FC_ID_ISOTP_REQ 0x6A0u
#define FC_ID_ISOTP_RSP 0x6A8u
#define FC_ID_EVENT 0x1A0u
#define FC_ID_STATUS 0x2A0u
#define FC_ID_HEARTBEAT 0x710u
#define FC_ID_HOST_HEARTBEAT 0x77Fu

enum fc_mode {
    FC_MODE_IDLE = 0,
    FC_MODE_FLY = 1,
    FC_MODE_HOVER = 2,
    FC_MODE_LAND = 3,
    FC_MODE_LANDED = 4,
    FC_MODE_SENSOR_HOVER = 5,
    FC_MODE_SENSOR_LAND = 6,
    FC_MODE_LINK_HOVER = 7,
    FC_MODE_TAKEOFF = 8,
};

enum fc_event {
    FC_EV_ACCEPTED = 1,
    FC_EV_REJECTED = 2,
    FC_EV_DONE = 3,
    FC_EV_REQUEST_NEXT = 4,
    FC_EV_MODE = 5,
    FC_EV_LANDED = 6,
};

/* FC_STATUS.flags */
#define FC_FLAG_POS_LOST 0x01u
#define FC_FLAG_VEL_LOST 0x02u
#define FC_FLAG_ATT_LOST 0x04u
#define FC_FLAG_RATE_LOST 0x08u
#define FC_FLAG_LINK_LOST 0x10u

typedef struct fc_sensor {
    bool seen;
    uint64_t t_us;     /* last valid frame */
} fc_sensor_t;

typedef struct fc_app {
    const hal_ops_t *hal;
    void *hal_ctx;
    fc_params_t prm;
    isotp_rx_t isotp;
    uint8_t isotp_buf[FC_ISOTP_MAX_LEN];
    fc_ctrl_t ctrl;
    fc_actuators_t act;
    /* mission */
    fc_cmd_t queue[FC_QUEUE_LEN];
    uint8_t q_head, q_count;
    fc_cmd_t cur;
    bool has_cur;
    uint16_t next_seq;
    fx_q16_16_t leg_from_m[3];
    fx_q16_16_t hold_m[3];
    fx_q16_16_t last_target_m[2];    /* x, y of the last FLY-TO-POINT: LAND lands there */
    bool have_target;
    fx_q16_16_t yaw_des_rad, yaw_target_rad;
    /* modes */
    uint8_t mode;
    uint64_t mode_since_us, touch_since_us, last_req_us;
    bool touching;
    /* sensors */
    fc_state_est_t est;
    fx_q16_16_t agl_m;
    bool gear_contact;
    fc_sensor_t s_pos, s_vel, s_att, s_rate, s_agl;
    /* link */
    bool link_seen, link_lost;
    uint64_t link_t_us;
    /* bookkeeping */
    uint64_t now_us;
    uint32_t steps;
    uint16_t rejected, accepted;
    uint16_t last_reject_code;
} fc_app_t;

/** Initialise with factory parameters (override fields of self->prm after). */
int fc_app_init(fc_app_t *self, const hal_ops_t *hal, void *hal_ctx);
/** One received frame at sim time now_us. */
void fc_app_rx(fc_app_t *self, const hal_can_frame_t *frame, uint64_t now_us);
/** The 0.01 s control step at sim time now_us. */
void fc_app_step(fc_app_t *self, uint64_t now_us);
/** Sensor/link flags as in FC_STATUS. */
uint8_t fc_app_flags(const fc_app_t *self);

#endif /* FC_APP_H */
