/* rc_params.c - the cell's parameter file -> rc_config_t (see rc_params.h). */
#include "rc_params.h"

#include <inttypes.h>
#include <math.h>
#include <stdbool.h>
#include <string.h>

#include "hil_cli.h"
#include "params.h"

typedef struct unit_factor {
    const char *unit;
    double factor;
} unit_factor_t;

static const unit_factor_t U_M[] = {{"m", 1.0}, {"mm", 1e-3}, {NULL, 0}};
static const unit_factor_t U_RAD[] = {{"rad", 1.0}, {"deg", M_PI / 180.0}, {NULL, 0}};
static const unit_factor_t U_NONE[] = {{"-", 1.0}, {NULL, 0}};
static const unit_factor_t U_TICK_REV[] = {{"tick/rev", 1.0}, {"-", 1.0}, {NULL, 0}};
static const unit_factor_t U_TICK_M[] = {{"tick/m", 1.0}, {NULL, 0}};
static const unit_factor_t U_MPS[] = {{"m/s", 1.0}, {NULL, 0}};
static const unit_factor_t U_MPS2[] = {{"m/s^2", 1.0}, {NULL, 0}};
static const unit_factor_t U_RADPS[] = {{"rad/s", 1.0}, {"deg/s", M_PI / 180.0}, {NULL, 0}};
static const unit_factor_t U_RADPS2[] = {{"rad/s^2", 1.0}, {"deg/s^2", M_PI / 180.0}, {NULL, 0}};
static const unit_factor_t U_S[] = {{"s", 1.0}, {"ms", 1e-3}, {NULL, 0}};

/* section.key in one of the units (SI out). Missing: *out = dflt when
 * optional, else an error. 0 or an exit code after the message. */
static int get(const pp_file_t *pf, const char *sec, const char *key, const unit_factor_t *units, bool optional,
               double dflt, double *out)
{
    const pp_entry_t *e = pp_find(pf, sec, key);
    char err[512];
    if (!e) {
        if (optional) { *out = dflt; return 0; }
        pp_error(pf, sec, key, err, sizeof err, "missing (robot_ctrl needs it)");
        return cli_error("%s", err);
    }
    if (!e->is_number) {
        pp_error(pf, sec, key, err, sizeof err, "not a number: %s", e->text);
        return cli_error("%s", err);
    }
    for (const unit_factor_t *u = units; u->unit; u++)
        if (strcmp(e->unit, u->unit) == 0) {
            *out = e->value * u->factor;
            return 0;
        }
    pp_error(pf, sec, key, err, sizeof err, "unit %s, want %s%s", e->unit, units[0].unit,
             units[1].unit ? " (or another of its scale)" : "");
    return cli_error("%s", err);
}

#define GET(sec, key, units, dst)                                                   \
    do {                                                                            \
        double v_;                                                                  \
        int rc_ = get(pf, sec, key, units, false, 0.0, &v_);                        \
        if (rc_) return rc_;                                                        \
        (dst) = (float)v_;                                                          \
    } while (0)
#define OPT(sec, key, units, dst)                                                   \
    do {                                                                            \
        double v_;                                                                  \
        int rc_ = get(pf, sec, key, units, true, (double)(dst), &v_);               \
        if (rc_) return rc_;                                                        \
        (dst) = (float)v_;                                                          \
    } while (0)

static int get_count(const pp_file_t *pf, const char *sec, const char *key, long lo, long hi, long *out)
{
    double v;
    int rc = get(pf, sec, key, U_NONE, false, 0.0, &v);
    if (rc) return rc;
    if (v != floor(v) || v < (double)lo || v > (double)hi) {
        char err[512];
        pp_error(pf, sec, key, err, sizeof err, "want an integer in %ld..%ld", lo, hi);
        return cli_error("%s", err);
    }
    *out = (long)v;
    return 0;
}

static int read_container(const pp_file_t *pf, const char *sec, uint8_t tag, rc_container_t *ct)
{
    long n;
    GET(sec, "x", U_M, ct->x_m);
    GET(sec, "y", U_M, ct->y_m);
    GET(sec, "yaw", U_RAD, ct->yaw_rad);
    GET(sec, "floor_z", U_M, ct->floor_z_m);
    int rc = get_count(pf, sec, "slot_count", 1, RC_MAX_SLOTS, &n);
    if (rc) return rc;
    ct->slot_count = (uint8_t)n;
    GET(sec, "slot_s", U_M, ct->slot_s_m);
    GET(sec, "slot_d", U_M, ct->slot_d_m);
    GET(sec, "park_x", U_M, ct->park_x_m);
    GET(sec, "park_y", U_M, ct->park_y_m);
    ct->tag = tag;
    return 0;
}

/* A file of the combined plant (plant/params/robot_heli.params) names the cell's own
 * file in [parts] robot (relative to itself) and adds the helicopter's containers
 * [h1], [h2], ...: the cell is read from that file, then those. */
int rc_params_load(const char *path, rc_config_t *c)
{
    static pp_file_t top_file, cell_file; /* large: not on the stack */
    pp_file_t *pf = &top_file;
    char err[512];
    if (pp_load(pf, path, err, sizeof err) != 0) return cli_error("%s", err);
    const pp_file_t *top = NULL;
    if (pp_find(pf, "parts", "robot")) {
        const char *name = NULL;
        char cell[sizeof cell_file.path];
        if (pp_get_text(pf, "parts", "robot", &name, err, sizeof err) < 0) return cli_error("%s", err);
        const char *slash = strrchr(path, '/');
        int len = name[0] == '/' || !slash ? snprintf(cell, sizeof cell, "%s", name)
                                           : snprintf(cell, sizeof cell, "%.*s/%s", (int)(slash - path), path, name);
        if (len < 0 || (size_t)len >= sizeof cell) return cli_error("%s: parts.robot: path too long", path);
        if (pp_load(&cell_file, cell, err, sizeof err) != 0) return cli_error("%s", err);
        top = pf;
        pf = &cell_file;
    }
    rc_config_defaults(c);
    for (int i = 0; i < RC_N_ARM; i++) {
        char sec[16];
        snprintf(sec, sizeof sec, "joint%d", i + 1);
        rc_dh_t *h = &c->arm.dh[i];
        GET(sec, "d", U_M, h->d_m);
        GET(sec, "a", U_M, h->a_m);
        GET(sec, "alpha", U_RAD, h->alpha_rad);
        GET(sec, "theta_offset", U_RAD, h->theta_offset_rad);
        GET(sec, "q_min", U_RAD, c->arm.q_min_rad[i]);
        GET(sec, "q_max", U_RAD, c->arm.q_max_rad[i]);
        GET(sec, "q_home", U_RAD, c->arm.q_home_rad[i]);
        float gear = 0, dir = 1, enc = 0;
        GET(sec, "gear_ratio", U_NONE, gear);
        OPT(sec, "direction", U_NONE, dir);
        GET(sec, "encoder_ticks", U_TICK_REV, enc);
        rc_axis_t *a = &c->axis[i];
        /* motor = direction * gear_ratio * joint; ticks 0 at q = 0 (the plant's absolute encoder) */
        a->ticks_per_unit = (float)((double)dir * (double)gear * (double)enc / (2.0 * M_PI));
        a->ticks_per_rev = enc;
        a->q_min = c->arm.q_min_rad[i];
        a->q_max = c->arm.q_max_rad[i];
    }
    float dir = 1, enc = 4000, tpm = 0;
    GET("platform", "base_z", U_M, c->base_z_m);
    GET("platform", "x_min", U_M, c->platf_x_min_m);
    GET("platform", "x_max", U_M, c->platf_x_max_m);
    GET("platform", "y_min", U_M, c->platf_y_min_m);
    GET("platform", "y_max", U_M, c->platf_y_max_m);
    GET("platform", "ticks_per_m", U_TICK_M, tpm);
    OPT("platform", "encoder_ticks", U_TICK_REV, enc);
    OPT("platform", "direction", U_NONE, dir);
    for (int i = RC_N_ARM; i < RC_N_AXES; i++) {
        c->axis[i].ticks_per_unit = dir * tpm;
        c->axis[i].ticks_per_rev = enc;
    }
    c->axis[6].q_min = c->platf_x_min_m;
    c->axis[6].q_max = c->platf_x_max_m;
    c->axis[7].q_min = c->platf_y_min_m;
    c->axis[7].q_max = c->platf_y_max_m;
    GET("grip", "tool_d", U_M, c->arm.tool_d_m);
    float rest_gap = c->grab_eps_um * 1e-6f;
    OPT("grip", "rest_gap_max", U_M, rest_gap);
    c->grab_eps_um = rest_gap * 1e6f;
    GET("load", "size", U_M, c->load_size_m);
    c->n_containers = 0;
    for (int k = 0; k < RC_N_CONTAINERS; k++) {
        char sec[16];
        snprintf(sec, sizeof sec, "container%d", k + 1);
        if (!pp_find(pf, sec, "x")) break;
        int rc = read_container(pf, sec, RC_TAG_CELL, &c->cont[k]);
        if (rc) return rc;
        c->n_containers++;
    }
    if (c->n_containers == 0) return cli_error("%s: no [container1] section", pf->path);
    for (int k = 1; top && pp_find(top, "h1", "x"); k++) {
        char sec[16];
        snprintf(sec, sizeof sec, "h%d", k);
        if (!pp_find(top, sec, "x")) break;
        if (c->n_containers >= RC_N_CONTAINERS)
            return cli_error("%s: [%s]: at most %d containers in all", path, sec, RC_N_CONTAINERS);
        int rc = read_container(top, sec, RC_TAG_HELI, &c->cont[c->n_containers]);
        if (rc) return rc;
        c->n_containers++;
    }
    long sc = 0, ss = 0;
    if (pp_find(pf, "load", "start_container")) {
        int rc = get_count(pf, "load", "start_container", 0, c->n_containers, &sc);
        if (rc) return rc;
        if (sc) {
            rc = get_count(pf, "load", "start_slot", 1, c->cont[sc - 1].slot_count, &ss);
            if (rc) return rc;
        }
    }
    c->start_container = (uint8_t)sc;
    c->start_slot = (uint8_t)ss;
    /* the controller's own thresholds and speeds: optional [controller] section */
    const char *k = "controller";
    for (int i = 0; i < RC_N_ARM; i++) { /* J1..J3 "arm_", J4..J6 "wrist_" */
        OPT(k, i < 3 ? "arm_v_max" : "wrist_v_max", U_RADPS, c->axis[i].v_max);
        OPT(k, i < 3 ? "arm_a_max" : "wrist_a_max", U_RADPS2, c->axis[i].a_max);
    }
    for (int i = RC_N_ARM; i < RC_N_AXES; i++) {
        OPT(k, "platform_v_max", U_MPS, c->axis[i].v_max);
        OPT(k, "platform_a_max", U_MPS2, c->axis[i].a_max);
    }
    OPT(k, "approach_dz", U_M, c->approach_dz_m);
    OPT(k, "cart_v", U_MPS, c->cart_v_mps);
    OPT(k, "cart_a", U_MPS2, c->cart_a_mps2);
    OPT(k, "platf_eps", U_M, c->platf_eps_m);
    OPT(k, "platf_eps_rate", U_MPS, c->platf_eps_mps);
    OPT(k, "manip_eps", U_RAD, c->manip_eps_rad);
    OPT(k, "manip_eps_rate", U_RADPS, c->manip_eps_rad_s);
    float ge = c->grab_eps_um * 1e-6f, ger = c->grab_eps_um_s * 1e-6f, dg = c->drop_gap_um * 1e-6f;
    OPT(k, "grab_eps", U_M, ge);
    OPT(k, "grab_eps_rate", U_MPS, ger);
    OPT(k, "drop_gap", U_M, dg);
    c->grab_eps_um = ge * 1e6f;
    c->grab_eps_um_s = ger * 1e6f;
    c->drop_gap_um = dg * 1e6f;
    float hold = (float)c->hold_periods, st = (float)c->step_timeout_ms * 1e-3f;
    OPT(k, "hold_periods", U_NONE, hold);
    OPT(k, "step_timeout", U_S, st);
    c->hold_periods = (uint16_t)(hold < 1 ? 1 : hold > 1000 ? 1000 : hold);
    c->step_timeout_ms = (uint32_t)(st * 1000.0f);
    OPT(k, "wrist_margin", U_RAD, c->arm.wrist_min_rad);
    OPT(k, "elbow_margin", U_RAD, c->arm.elbow_min_rad);
    OPT(k, "shoulder_margin", U_M, c->arm.shoulder_min_m);
    if (rc_config_check(c) != 0)
        return cli_error("%s: not a configuration robot_ctrl can use (a PUMA-type arm: a1 = d2 = a4 = a5 = a6 = d5 "
                         "= 0, alpha 90/0/-90/90/-90/0 deg; home inside the limits; the origin inside the platform "
                         "travel; 1..%d slots per container)", path, RC_MAX_SLOTS);
    return 0;
}

void rc_params_print_slots(FILE *f, const rc_config_t *c)
{
    fprintf(f, "container slot x_m y_m z_m\n");
    for (int k = 0; k < c->n_containers; k++)
        for (unsigned s = 1; s <= c->cont[k].slot_count; s++) {
            float p[3];
            rc_slot_centre(&c->cont[k], s, p);
            for (int i = 0; i < 3; i++)
                if (fabsf(p[i]) < 5e-7f) p[i] = 0.0f; /* no "-0.000000" from cos(pi/2) */
            fprintf(f, "%d %u %.6f %.6f %.6f\n", k + 1, s, (double)p[0], (double)p[1], (double)p[2]);
        }
}


/* A float as a C literal that reads back to the same float. */
static void flt(FILE *f, float v)
{
    char b[40];
    snprintf(b, sizeof b, "%.9g", (double)v);
    if (!strpbrk(b, ".en")) strcat(b, ".0");
    fprintf(f, "%sf", b);
}

static void flts(FILE *f, const float *v, int n)
{
    fputc('{', f);
    for (int i = 0; i < n; i++) {
        if (i) fputs(", ", f);
        flt(f, v[i]);
    }
    fputc('}', f);
}

#define F1(name, v) do { fprintf(f, "    ." name " = "); flt(f, (v)); fputs(",\n", f); } while (0)

void rc_params_print_config_c(FILE *f, const rc_config_t *c, const char *source)
{
    fprintf(f, "/* Generated by tools/gen_robot_config.sh from %s: do not edit.\n"
               " * robot_ctrl's configuration for the board image (rc_config_t, rc_app.h), as\n"
               " * build/bin/robot_ctrl reads it from the parameter file (tests/unit/robot checks\n"
               " * that they are equal). */\n", source);
    fputs("#include \"robot_config.h\"\n\nconst rc_config_t rc_board_config = {\n", f);
    fputs("    .arm = {\n        .dh = {", f);
    for (int i = 0; i < RC_N_ARM; i++) {
        const rc_dh_t *h = &c->arm.dh[i];
        fputs(i ? ", {" : "{", f);
        flt(f, h->d_m); fputs(", ", f); flt(f, h->a_m); fputs(", ", f);
        flt(f, h->alpha_rad); fputs(", ", f); flt(f, h->theta_offset_rad); fputc('}', f);
    }
    fputs("},\n        .q_min_rad = ", f); flts(f, c->arm.q_min_rad, RC_N_ARM);
    fputs(",\n        .q_max_rad = ", f); flts(f, c->arm.q_max_rad, RC_N_ARM);
    fputs(",\n        .q_home_rad = ", f); flts(f, c->arm.q_home_rad, RC_N_ARM);
    fputs(",\n        .tool_d_m = ", f); flt(f, c->arm.tool_d_m);
    fputs(",\n        .wrist_min_rad = ", f); flt(f, c->arm.wrist_min_rad);
    fputs(",\n        .elbow_min_rad = ", f); flt(f, c->arm.elbow_min_rad);
    fputs(",\n        .shoulder_min_m = ", f); flt(f, c->arm.shoulder_min_m);
    fputs(",\n    },\n    .axis = {\n", f);
    for (int i = 0; i < RC_N_AXES; i++) {
        const rc_axis_t *a = &c->axis[i];
        const float v[6] = {a->ticks_per_unit, a->ticks_per_rev, a->q_min, a->q_max, a->v_max, a->a_max};
        fputs("        ", f);
        flts(f, v, 6);
        fputs(",\n", f);
    }
    fputs("    },\n", f);
    F1("base_z_m", c->base_z_m);
    F1("platf_x_min_m", c->platf_x_min_m);
    F1("platf_x_max_m", c->platf_x_max_m);
    F1("platf_y_min_m", c->platf_y_min_m);
    F1("platf_y_max_m", c->platf_y_max_m);
    F1("load_size_m", c->load_size_m);
    fprintf(f, "    .n_containers = %u,\n    .cont = {\n", c->n_containers);
    for (int k = 0; k < RC_N_CONTAINERS; k++) {
        const rc_container_t *ct = &c->cont[k];
        fputs("        {", f);
        flt(f, ct->x_m); fputs(", ", f); flt(f, ct->y_m); fputs(", ", f); flt(f, ct->yaw_rad); fputs(", ", f);
        flt(f, ct->floor_z_m); fprintf(f, ", %u, ", ct->slot_count); flt(f, ct->slot_s_m); fputs(", ", f);
        flt(f, ct->slot_d_m); fputs(", ", f); flt(f, ct->park_x_m); fputs(", ", f); flt(f, ct->park_y_m);
        fprintf(f, ", %u},\n", ct->tag);
    }
    fprintf(f, "    },\n    .start_container = %u,\n    .start_slot = %u,\n", c->start_container, c->start_slot);
    F1("approach_dz_m", c->approach_dz_m);
    F1("cart_v_mps", c->cart_v_mps);
    F1("cart_a_mps2", c->cart_a_mps2);
    F1("platf_eps_m", c->platf_eps_m);
    F1("platf_eps_mps", c->platf_eps_mps);
    F1("manip_eps_rad", c->manip_eps_rad);
    F1("manip_eps_rad_s", c->manip_eps_rad_s);
    F1("grab_eps_um", c->grab_eps_um);
    F1("grab_eps_um_s", c->grab_eps_um_s);
    fprintf(f, "    .hold_periods = %u,\n", c->hold_periods);
    F1("drop_gap_um", c->drop_gap_um);
    fprintf(f, "    .step_timeout_ms = %" PRIu32 "u,\n    .feedback_timeout_ms = %" PRIu32 "u,\n"
               "    .tmcl_timeout_ms = %" PRIu32 "u,\n", c->step_timeout_ms, c->feedback_timeout_ms, c->tmcl_timeout_ms);
    F1("v_margin", c->v_margin);
    fprintf(f, "    .manual = %s,\n    .period_us = %" PRIu32 "u,\n};\n", c->manual ? "true" : "false", c->period_us);
}
