/* rc_rcl.c - RCL text to rc_cmd_t (see rc_rcl.h). */
#include "rc_rcl.h"

#include <stdbool.h>
#include <string.h>

#include "hal.h"
#include "hil_dbc.h"
#include "rc_math.h"

#define CODE(name) ((uint8_t)HIL_DBC_RC_EVENT_CODE_##name##_CHOICE)

typedef struct cursor {
    const char *s;
    size_t n, i;
} cursor_t;

static bool is_blank(char c) { return c == ' ' || c == '\t' || c == '\r'; }
static char up(char c) { return (c >= 'a' && c <= 'z') ? (char)(c - 32) : c; }
static bool is_digit(char c) { return c >= '0' && c <= '9'; }
static bool at(const cursor_t *c, char ch) { return c->i < c->n && c->s[c->i] == ch; }

/* Blanks and a comment up to (not including) the newline. */
static void skip_blank(cursor_t *c)
{
    while (c->i < c->n && is_blank(c->s[c->i])) c->i++;
    if (at(c, '#'))
        while (c->i < c->n && c->s[c->i] != '\n') c->i++;
}

static bool line_end(const cursor_t *c) { return c->i >= c->n || c->s[c->i] == '\n'; }

/* [+-]digits[.digits] into a float, |v| <= max. */
static uint8_t parse_number(cursor_t *c, float max, float *out)
{
    bool neg = false;
    if (at(c, '+') || at(c, '-')) neg = c->s[c->i++] == '-';
    size_t nint = 0, nfrac = 0;
    uint32_t ip = 0, frac = 0, scale = 1; /* digits as integers: one rounding at the end */
    bool big = false;
    while (c->i < c->n && is_digit(c->s[c->i])) {
        if (ip < 1000000u) ip = ip * 10u + (uint32_t)(c->s[c->i] - '0');
        else big = true;
        c->i++;
        nint++;
    }
    if (at(c, '.')) {
        c->i++;
        while (c->i < c->n && is_digit(c->s[c->i])) {
            if (scale < 10000000u) { frac = frac * 10u + (uint32_t)(c->s[c->i] - '0'); scale *= 10u; }
            c->i++;
            nfrac++;
        }
    }
    if (nint == 0 && nfrac == 0) return CODE(BAD_VALUE);
    if (c->i < c->n) { /* anything glued on (1e5, 3x, 1.2.3) is not a number */
        char ch = up(c->s[c->i]);
        if ((ch >= 'A' && ch <= 'Z') || ch == '.' || ch == '_' || is_digit(ch)) return CODE(BAD_VALUE);
    }
    float v = (float)ip + (float)frac / (float)scale;
    if (big || v > max) return CODE(BAD_VALUE);
    *out = neg ? -v : v;
    return 0;
}

static uint8_t parse_uint(cursor_t *c, unsigned *out)
{
    unsigned v = 0;
    size_t n = 0;
    while (c->i < c->n && is_digit(c->s[c->i]) && n < 4) {
        v = v * 10u + (unsigned)(c->s[c->i] - '0');
        c->i++;
        n++;
    }
    if (n == 0 || (c->i < c->n && is_digit(c->s[c->i]))) return CODE(SYNTAX);
    *out = v;
    return 0;
}

/* (c|h)<k>[.s<j>]: the k-th container of that letter (rc_kin.h, RC_TAG_*) */
static uint8_t parse_end(cursor_t *c, const rc_rcl_world_t *w, rc_end_t *e, size_t *err_at)
{
    static const char k_letter[] = {[RC_TAG_CELL] = 'C', [RC_TAG_HELI] = 'H'};
    *err_at = c->i;
    char letter = c->i < c->n ? up(c->s[c->i]) : 0;
    if (letter != k_letter[RC_TAG_CELL] && letter != k_letter[RC_TAG_HELI]) return CODE(SYNTAX);
    c->i++;
    unsigned k, j = 0, seen = 0, idx = 0;
    size_t num_at = c->i;
    if (parse_uint(c, &k)) return CODE(SYNTAX);
    for (unsigned m = 0; m < w->n_containers && !idx; m++)
        if (w->tag[m] < sizeof k_letter && k_letter[w->tag[m]] == letter && ++seen == k) idx = m + 1;
    if (k < 1 || !idx) { *err_at = num_at - 1; return CODE(UNKNOWN_CONTAINER); }
    k = idx;
    if (at(c, '.')) {
        c->i++;
        *err_at = c->i;
        if (!(c->i < c->n && up(c->s[c->i]) == 'S')) return CODE(SYNTAX);
        c->i++;
        if (parse_uint(c, &j)) return CODE(SYNTAX);
        if (j < 1 || j > w->slot_count[k - 1]) return CODE(UNKNOWN_SLOT);
    }
    if (c->i < c->n) {
        char ch = up(c->s[c->i]);
        if ((ch >= 'A' && ch <= 'Z') || ch == '_' || ch == '.') { *err_at = c->i; return CODE(SYNTAX); }
    }
    e->container = (uint8_t)k;
    e->slot = (uint8_t)j;
    return 0;
}

/* One command starting at c->i (not blank). */
static uint8_t parse_one(cursor_t *c, const rc_rcl_world_t *w, rc_cmd_t *cmd, size_t *err_at)
{
    static const struct { const char *name; uint8_t kind; int arity; } k_cmds[] = {
        {"MOVE", RC_CMD_MOVE, 2},
        {"MOVETO", RC_CMD_MOVETO, 6},
        {"HOME", RC_CMD_HOME, 0},
        {"MOVEJ", RC_CMD_MOVEJ, RC_N_AXES},
    };
    size_t name_at = c->i;
    char name[8];
    size_t nl = 0;
    while (c->i < c->n) {
        char ch = up(c->s[c->i]);
        if (!((ch >= 'A' && ch <= 'Z') || is_digit(ch) || ch == '_' || ch == '-')) break;
        if (nl < sizeof name - 1) name[nl] = ch;
        nl++;
        c->i++;
    }
    *err_at = name_at;
    if (nl == 0) return CODE(SYNTAX);
    if (nl >= sizeof name) return CODE(UNKNOWN_COMMAND);
    name[nl] = 0;
    int which = -1;
    for (size_t k = 0; k < sizeof k_cmds / sizeof k_cmds[0]; k++)
        if (strcmp(name, k_cmds[k].name) == 0) which = (int)k;
    if (which < 0) return CODE(UNKNOWN_COMMAND);
    memset(cmd, 0, sizeof *cmd);
    cmd->kind = k_cmds[which].kind;
    cmd->offset = (uint16_t)(name_at > 0xFFFFu ? 0xFFFFu : name_at);
    skip_blank(c);
    *err_at = c->i;
    if (!at(c, '(')) return CODE(SYNTAX);
    c->i++;
    int arity = k_cmds[which].arity, got = 0;
    skip_blank(c);
    if (at(c, ')')) {
        c->i++;
    } else {
        for (;;) {
            skip_blank(c);
            *err_at = c->i;
            if (got >= arity) return CODE(ARITY);
            uint8_t rc;
            if (cmd->kind == RC_CMD_MOVE) {
                rc = parse_end(c, w, got == 0 ? &cmd->src : &cmd->dst, err_at);
            } else if (cmd->kind == RC_CMD_MOVETO) {
                float v = 0.0f;
                bool angle = got >= 3;
                rc = parse_number(c, angle ? RC_RCL_ANGLE_MAX_DEG : RC_RCL_XYZ_MAX_M, &v);
                cmd->pose[got] = angle ? v / RC_DEG_PER_RAD_F : v;
            } else { /* MOVEJ: q1..q6 in degrees, then px, py in m */
                float v = 0.0f;
                bool angle = got < RC_N_ARM;
                rc = parse_number(c, angle ? RC_RCL_ANGLE_MAX_DEG : RC_RCL_PLATF_MAX_M, &v);
                cmd->q[got] = angle ? v / RC_DEG_PER_RAD_F : v;
            }
            if (rc) return rc;
            got++;
            skip_blank(c);
            *err_at = c->i;
            if (at(c, ',')) { c->i++; continue; }
            if (at(c, ')')) { c->i++; break; }
            return CODE(SYNTAX);
        }
    }
    if (got != arity) { *err_at = name_at; return CODE(ARITY); }
    if (cmd->kind == RC_CMD_MOVE && cmd->src.container == cmd->dst.container && cmd->src.slot == cmd->dst.slot &&
        cmd->src.slot != 0) {
        *err_at = name_at;
        return CODE(SAME_SLOT);
    }
    return 0;
}

int rc_rcl_parse(const char *text, size_t len, const rc_rcl_world_t *world, rc_cmd_t *out, int max,
                 rc_rcl_error_t *err)
{
    cursor_t c = {text, len, 0};
    int n = 0;
    err->code = 0;
    err->offset = 0;
    while (c.i < c.n) {
        skip_blank(&c);
        if (line_end(&c)) {
            if (c.i < c.n) c.i++;
            continue;
        }
        if (c.s[c.i] == '\0') { err->code = CODE(SYNTAX); err->offset = c.i; return -HAL_EINVAL; }
        if (n >= max) { err->code = CODE(TOO_MANY); err->offset = c.i; return -HAL_EINVAL; }
        size_t at_err = c.i;
        uint8_t rc = parse_one(&c, world, &out[n], &at_err);
        if (rc) { err->code = rc; err->offset = at_err; return -HAL_EINVAL; }
        skip_blank(&c);
        if (!line_end(&c)) { err->code = CODE(SYNTAX); err->offset = c.i; return -HAL_EINVAL; }
        n++;
    }
    if (n == 0) { err->code = CODE(EMPTY); err->offset = 0; return -HAL_EINVAL; }
    return n;
}
