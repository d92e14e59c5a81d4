/* joint_io.c - joint_ctrl's I/O frames on the plant's side (see joint_io.h). */
#include "joint_io.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hil_dbc.h"
#include "hil_dbc_scale.h"

#define JIO_PI 3.14159265358979323846

static int32_t jio_sat_i32(double v)
{
    return v > 2147483647.0 ? INT32_MAX : (v < -2147483648.0 ? INT32_MIN : (int32_t)v);
}

static int16_t jio_sat_i16(double v)
{
    return v > 32767.0 ? INT16_MAX : (v < -32768.0 ? INT16_MIN : (int16_t)v);
}

/** Hall code H1 | H2 << 1 | H3 << 2 of three sensors 120 deg (electrical)
 *  apart: H1 high for e in [0, 180), H2 in [120, 300), H3 in [240, 60). */
static uint8_t jio_hall(double theta_e_rad)
{
    double e = fmod(theta_e_rad * 180.0 / JIO_PI, 360.0);
    if (e < 0)
        e += 360.0;
    int h1 = e < 180.0;
    int h2 = e >= 120.0 && e < 300.0;
    int h3 = e >= 240.0 || e < 60.0;
    return (uint8_t)(h1 | (h2 << 1) | (h3 << 2));
}

double jio_unwrap_delta(double *last_raw_rad, double raw_rad)
{
    double d = raw_rad - *last_raw_rad;
    while (d > JIO_PI)
        d -= 2 * JIO_PI;
    while (d < -JIO_PI)
        d += 2 * JIO_PI;
    *last_raw_rad = raw_rad;
    return d;
}

int jio_sense_frames(const jio_sense_t *s, uint64_t tick, hal_can_frame_t *out, int max)
{
    if (max < 1)
        return 0;
    double ticks = floor(s->motor_rad / (2 * JIO_PI) * s->ticks_per_rev + 0.5);
    ticks += s->noise_ticks;
    struct hil_dbc_joint_sense_t m = {0};
    m.pos_ticks = jio_sat_i32(ticks);
    m.motor_speed_rpm = jio_sat_i16(floor(s->motor_rad_s * 60.0 / (2 * JIO_PI) + 0.5));
    m.hall_state = jio_hall(s->motor_rad * s->poles / 2.0);
    m.encoder_error = 0;
    m.joint = (uint8_t)s->joint;
    int n = 0;
    out[n].id = HIL_DBC_JOINT_SENSE_FRAME_ID | HAL_CAN_EFF_FLAG;
    out[n].dlc = HIL_DBC_JOINT_SENSE_LENGTH;
    hil_dbc_joint_sense_pack(out[n].data, &m, sizeof(out[n].data));
    n++;
    if (tick % JIO_SUPPLY_EVERY == 0 && n < max) {
        struct hil_dbc_joint_supply_t p = {0};
        p.supply_c_v = (uint16_t)lround((s->supply_V - HIL_DBC_JOINT_SUPPLY_SUPPLY_C_V_OFFSET) *
                                        HIL_DBC_JOINT_SUPPLY_SUPPLY_C_V_PER_UNIT);
        p.temperature_d_c =
            jio_sat_i16(floor((s->temp_C - HIL_DBC_JOINT_SUPPLY_TEMPERATURE_D_C_OFFSET) *
                                  HIL_DBC_JOINT_SUPPLY_TEMPERATURE_D_C_PER_UNIT +
                              0.5));
        p.joint = (uint8_t)s->joint;
        out[n].id = HIL_DBC_JOINT_SUPPLY_FRAME_ID | HAL_CAN_EFF_FLAG;
        out[n].dlc = HIL_DBC_JOINT_SUPPLY_LENGTH;
        hil_dbc_joint_supply_pack(out[n].data, &p, sizeof(out[n].data));
        n++;
    }
    return n;
}

int jio_drive_rx(jio_drive_t *drive, int n_joints, int node_kind, int node_id,
                 const hal_can_frame_t *f, int check_field)
{
    if ((f->id & HAL_CAN_EFF_MASK) != HIL_DBC_JOINT_DRIVE_FRAME_ID)
        return 1;
    struct hil_dbc_joint_drive_t d;
    /* only a joint node drives, with a whole frame; the joint is the port's node */
    if (node_kind != HIL_DBC_SIM_HELLO_NODE_KIND_JOINT_CHOICE || node_id < 1 || node_id > n_joints ||
        hil_dbc_joint_drive_unpack(&d, f->data, f->dlc) != 0 || (check_field && d.joint != node_id))
        return -EINVAL;
    jio_drive_t *j = &drive[node_id - 1];
    j->i_A = d.motor_enable ? d.winding_current_m_a / 1000.0 : 0.0;
    j->age_s = 0.0;
    j->seen = 1;
    j->node = node_id;
    return 0;
}

double jio_drive_current(jio_drive_t *d, double timeout_s, double h)
{
    double i_cmd = d->i_A;
    if (d->seen) {
        if (d->age_s + 1e-9 >= timeout_s)
            i_cmd = 0.0;
        d->age_s += h;
    }
    return i_cmd;
}

int jio_drive_timeout_option(const char *v, double *timeout_s, char *err, size_t n)
{
    char *end = NULL;
    double t = strtod(v, &end);
    if (!strcmp(v, "off")) {
        *timeout_s = INFINITY;
    } else if (end == v || *end || !(t > 0)) {
        snprintf(err, n, "option drive_timeout_ms=%s: expected a time > 0 in ms or off", v);
        return -EINVAL;
    } else {
        *timeout_s = t * 1e-3;
    }
    return 0;
}
