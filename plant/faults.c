/*
 * faults.c - the hub's fault engine: loads a compiled rule file (written by
 * hil_bridge.faults; format in docs/faults.md) and applies it to the frames
 * the hub routes. Deterministic: every rule has its own seeded generator
 * and the hub calls the hooks in a fixed order.
 */
#include "faults.h"

#include <errno.h>
#include <inttypes.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define FLT_MAX_RULES 256
#define FLT_MAX_MODS 4
#define FLT_FOREVER UINT64_MAX

enum flt_kind {
    K_DROP, K_DELAY, K_DUP, K_REORDER, K_CORRUPT, K_SPOOF, K_FLOOD, K_ERRSTATE,
    K_STOP, K_MUTE, K_STUCK, K_NOISE, K_OFFSET, K_DROPOUT, K_ACT, K_KILL, K_RESTART,
    K_COUNT
};

static const char *const kind_names[K_COUNT] = {
    "drop", "delay", "duplicate", "reorder", "corrupt", "spoof", "flood", "error_state",
    "node_stop", "node_mute", "sensor_stuck", "sensor_noise", "sensor_offset",
    "sensor_dropout", "actuator_loss", "node_kill", "node_restart",
};

enum { OP_AND, OP_OR, OP_XOR, OP_SET };
enum { FLD_I = 1, FLD_L = 2, FLD_D = 4 };
enum { CMP_EQ, CMP_NE, CMP_GE, CMP_LE, CMP_GT, CMP_LT };
enum { ES_ACTIVE, ES_PASSIVE, ES_BUS_OFF };

typedef struct flt_sig {
    uint32_t bit, len; /* DBC start bit and length */
    int be, sgn;       /* Motorola byte order, signed */
} flt_sig_t;

typedef struct flt_mod {
    int op, fields;
    uint32_t id;
    uint8_t dlc;
    uint8_t data[8];
} flt_mod_t;

typedef struct flt_rule {
    int kind, line, idx, fline;
    uint64_t start, dur; /* ticks; dur FLT_FOREVER: to the end */
    uint64_t rng;
    int src; /* -1: any source port */
    /* event trigger: the window starts `start` ticks after the first match */
    int has_ev, ev_src, ev_has_sig, ev_op, armed;
    uint32_t ev_id, ev_mask;
    flt_sig_t ev_sig;
    int64_t ev_val;
    uint64_t ev_tick;
    /* frame match */
    int has_match;
    uint32_t id, mask;
    double p;
    uint32_t ticks;
    int has_w;
    flt_sig_t w;
    int64_t w_val;
    int nmods;
    flt_mod_t mods[FLT_MAX_MODS];
    /* injection */
    hal_can_frame_t tx;
    uint64_t period, count, sent, rate_mfpt, acc_mfpt, capped;
    /* node level */
    int port, state;
    uint64_t recovery;
    /* sensor */
    int has_sig, has_value, stuck_have;
    flt_sig_t sig;
    int64_t value, stuck_val;
    double sigma;
    /* actuator */
    int node, channel;
    double gain;
    /* reorder: one held frame */
    int held, held_src;
    hal_can_frame_t held_frame;
    uint64_t held_tick;
    /* error-state model (TEC as ISO 11898-1: +8 per tx error, -1 per success) */
    int tec, es, tec_max;
    uint64_t t_passive, t_bus_off, t_recovered, errs_until;
    /* report */
    uint64_t matched, applied, first, last;
} flt_rule_t;

struct flt {
    uint64_t seed;
    uint32_t tick_us, bitrate;
    /* "expect_anomaly NAME": integrity counters the script's faults make move */
    int n_expect;
    char expect[FLT_MAX_EXPECT][FLT_EXPECT_NAME];
    int n;
    flt_rule_t r[FLT_MAX_RULES];
};

/* --- helpers ------------------------------------------------------------ */

static uint64_t splitmix64(uint64_t *s)
{
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static double rand01(flt_rule_t *r)
{
    return (double)(splitmix64(&r->rng) >> 11) * (1.0 / 9007199254740992.0);
}

static int chance(flt_rule_t *r)
{
    if (r->p >= 1.0)
        return 1;
    if (r->p <= 0.0)
        return 0;
    return rand01(r) < r->p;
}

static double gauss(flt_rule_t *r)
{
    double u1 = rand01(r), u2 = rand01(r);
    if (u1 < 1e-300)
        u1 = 1e-300;
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

/* Next bit position of a signal, DBC numbering (Intel ascending; Motorola
 * MSB first, walking down a byte then to the next byte's bit 7). */
static uint32_t sig_next(const flt_sig_t *s, uint32_t pos)
{
    if (!s->be)
        return pos + 1;
    return (pos % 8u == 0u) ? pos + 15u : pos - 1u;
}

static int sig_valid(const flt_sig_t *s)
{
    if (s->len < 1 || s->len > 64 || s->bit > 63)
        return 0;
    uint32_t pos = s->bit;
    for (uint32_t i = 0; i < s->len; i++) {
        if (pos > 63)
            return 0;
        if (i + 1 < s->len)
            pos = sig_next(s, pos);
    }
    return 1;
}

/* Highest byte a signal touches (to skip frames too short to carry it). */
static uint32_t sig_last_byte(const flt_sig_t *s)
{
    uint32_t pos = s->bit, hi = 0;
    for (uint32_t i = 0; i < s->len; i++) {
        if (pos / 8u > hi)
            hi = pos / 8u;
        pos = sig_next(s, pos);
    }
    return hi;
}

static int64_t sig_get(const uint8_t d[8], const flt_sig_t *s)
{
    uint64_t v = 0;
    uint32_t pos = s->bit;
    for (uint32_t i = 0; i < s->len; i++) {
        uint64_t b = (uint64_t)(((unsigned)d[pos / 8u] >> (pos % 8u)) & 1u);
        if (s->be)
            v = (v << 1) | b;
        else
            v |= b << i;
        pos = sig_next(s, pos);
    }
    if (s->sgn && s->len < 64 && (v >> (s->len - 1)) & 1u)
        v |= ~0ull << s->len;
    return (int64_t)v;
}

static int64_t sig_clamp(const flt_sig_t *s, int64_t v)
{
    if (s->len >= 64)
        return v;
    int64_t lo = s->sgn ? -((int64_t)1 << (s->len - 1)) : 0;
    int64_t hi = s->sgn ? ((int64_t)1 << (s->len - 1)) - 1 : (int64_t)((1ull << s->len) - 1);
    return v < lo ? lo : (v > hi ? hi : v);
}

static void sig_set(uint8_t d[8], const flt_sig_t *s, int64_t value)
{
    uint64_t v = (uint64_t)sig_clamp(s, value);
    uint32_t pos = s->bit;
    for (uint32_t i = 0; i < s->len; i++) {
        uint32_t k = s->be ? s->len - 1u - i : i;
        uint8_t m = (uint8_t)(1u << (pos % 8u));
        if ((v >> k) & 1u)
            d[pos / 8u] = (uint8_t)(d[pos / 8u] | m);
        else
            d[pos / 8u] = (uint8_t)(d[pos / 8u] & (uint8_t)~m);
        pos = sig_next(s, pos);
    }
}

static int sig_fits(const hal_can_frame_t *f, const flt_sig_t *s)
{
    return sig_last_byte(s) < f->dlc;
}

static int cmp_ok(int op, int64_t a, int64_t b)
{
    switch (op) {
    case CMP_EQ: return a == b;
    case CMP_NE: return a != b;
    case CMP_GE: return a >= b;
    case CMP_LE: return a <= b;
    case CMP_GT: return a > b;
    default: return a < b;
    }
}

/* Simulation traffic: 29-bit ids 0x1F000000..0x1FFFFFFF (docs/architecture.md). */
static int is_sim_frame(const hal_can_frame_t *f)
{
    return (f->id & HAL_CAN_EFF_FLAG) && (f->id & 0x1F000000u) == 0x1F000000u;
}

/* Window start tick of a rule (FLT_FOREVER while an event has not fired). */
static uint64_t rule_start(const flt_rule_t *r)
{
    if (r->has_ev)
        return r->armed ? r->ev_tick + r->start : FLT_FOREVER;
    return r->start;
}

static uint64_t rule_end(const flt_rule_t *r)
{
    uint64_t s = rule_start(r);
    if (s == FLT_FOREVER || r->dur == FLT_FOREVER || s > FLT_FOREVER - r->dur)
        return FLT_FOREVER;
    return s + r->dur;
}

static int rule_active(const flt_rule_t *r, uint64_t tick)
{
    uint64_t s = rule_start(r);
    return s != FLT_FOREVER && tick >= s && tick < rule_end(r);
}

static void note(flt_rule_t *r, uint64_t tick)
{
    if (r->applied == 0)
        r->first = tick;
    r->last = tick;
    r->applied++;
}

static int frame_match(const flt_rule_t *r, int src_port, const hal_can_frame_t *f)
{
    if (r->src >= 0 && r->src != src_port)
        return 0;
    if ((f->id & r->mask) != (r->id & r->mask))
        return 0;
    if (r->has_w && (!sig_fits(f, &r->w) || sig_get(f->data, &r->w) != r->w_val))
        return 0;
    return 1;
}

static void apply_mods(const flt_rule_t *r, hal_can_frame_t *f)
{
    for (int i = 0; i < r->nmods; i++) {
        const flt_mod_t *m = &r->mods[i];
        /* can-gw modifies id bits within the frame's own id space. */
        uint32_t idmask = (f->id & HAL_CAN_EFF_FLAG) ? HAL_CAN_EFF_MASK : HAL_CAN_SFF_MASK;
        uint32_t id = f->id & idmask;
        uint32_t dlc = f->dlc;
        for (int b = 0; b < 8 && (m->fields & FLD_D); b++) {
            uint8_t x = m->data[b];
            switch (m->op) {
            case OP_AND: f->data[b] = (uint8_t)(f->data[b] & x); break;
            case OP_OR: f->data[b] = (uint8_t)(f->data[b] | x); break;
            case OP_XOR: f->data[b] = (uint8_t)(f->data[b] ^ x); break;
            default: f->data[b] = x; break;
            }
        }
        if (m->fields & FLD_I) {
            switch (m->op) {
            case OP_AND: id &= m->id; break;
            case OP_OR: id |= m->id; break;
            case OP_XOR: id ^= m->id; break;
            default: id = m->id; break;
            }
        }
        if (m->fields & FLD_L) {
            switch (m->op) {
            case OP_AND: dlc &= m->dlc; break;
            case OP_OR: dlc |= m->dlc; break;
            case OP_XOR: dlc ^= m->dlc; break;
            default: dlc = m->dlc; break;
            }
            if (dlc > 8)
                dlc = 8; /* classic CAN: DLC 9..15 mean 8 bytes */
        }
        f->id = (f->id & ~idmask) | (id & idmask);
        f->dlc = (uint8_t)dlc;
    }
}

/* Error-state model of one node (port): during the rule's window each of its
 * transmissions fails (TEC += 8); bus_off: the frame is lost, TEC > 255 ->
 * bus-off; error_passive: the retransmission gets through and TEC is held
 * below bus-off. After the window successes count down (TEC -= 1); a bus-off
 * node rejoins after 128 x 11 recessive bits (`recovery` ticks). */
static void es_update(flt_rule_t *r, uint64_t tick)
{
    if (r->es == ES_BUS_OFF) {
        uint64_t end = rule_end(r);
        uint64_t from = end == FLT_FOREVER ? FLT_FOREVER : (end > r->t_bus_off ? end : r->t_bus_off);
        if (from != FLT_FOREVER && tick >= from + r->recovery) {
            r->es = ES_ACTIVE;
            r->tec = 0;
            r->t_recovered = tick;
        }
    } else if (r->es == ES_PASSIVE && r->tec < 128) {
        r->es = ES_ACTIVE;
        r->t_recovered = tick;
    }
}

/* 1: frame lost by the error model. */
static int es_frame(flt_rule_t *r, uint64_t tick)
{
    es_update(r, tick);
    if (r->es == ES_BUS_OFF)
        return 1;
    if (rule_active(r, tick)) {
        note(r, tick);
        r->tec += 8;
        if (r->state == 1 && r->tec > 255 - 8)
            r->tec = 255 - 8; /* error_passive: never reach bus-off */
        if (r->tec > r->tec_max)
            r->tec_max = r->tec;
        if (r->tec > 127 && r->es == ES_ACTIVE) {
            r->es = ES_PASSIVE;
            if (!r->t_passive)
                r->t_passive = tick;
        }
        if (r->tec > 255) {
            r->es = ES_BUS_OFF;
            r->t_bus_off = tick;
            return 1;
        }
        return r->state == 2; /* bus_off target: the failed frame is lost */
    }
    if (r->tec > 0)
        r->tec--;
    es_update(r, tick);
    return 0;
}

/* --- hooks -------------------------------------------------------------- */

int flt_filter(flt_t *flt, uint64_t tick, int src_port, const hal_can_frame_t *in,
               hal_can_frame_t *out, uint32_t *delay_ticks, int max_out)
{
    if (max_out < 1)
        return 0;
    out[0] = *in;
    delay_ticks[0] = 0;
    if (!flt)
        return 1;
    int n = 1;
    for (int i = 0; i < flt->n; i++) {
        flt_rule_t *r = &flt->r[i];
        if (r->has_ev && !r->armed && (r->ev_src < 0 || r->ev_src == src_port) &&
            (in->id & r->ev_mask) == (r->ev_id & r->ev_mask) &&
            (!r->ev_has_sig ||
             (sig_fits(in, &r->ev_sig) && cmp_ok(r->ev_op, sig_get(in->data, &r->ev_sig), r->ev_val)))) {
            r->armed = 1;
            r->ev_tick = tick;
        }
    }
    for (int i = 0; i < flt->n && n > 0; i++) {
        flt_rule_t *r = &flt->r[i];
        if (r->kind == K_ERRSTATE || r->kind == K_MUTE) {
            /* node-level faults act on what the node transmits on the bus,
             * not on the simulation (I/O, TICK) frames of its port */
            if (src_port != r->port || is_sim_frame(in))
                continue;
            if (r->kind == K_ERRSTATE) {
                if (es_frame(r, tick)) {
                    r->matched++;
                    return 0;
                }
            } else if (rule_active(r, tick)) {
                note(r, tick);
                return 0;
            }
            continue;
        }
        if (!r->has_match || !rule_active(r, tick) || !frame_match(r, src_port, in))
            continue;
        r->matched++;
        switch (r->kind) {
        case K_DROP:
        case K_DROPOUT:
            if (chance(r)) {
                note(r, tick);
                return 0;
            }
            break;
        case K_DELAY:
            if (chance(r)) {
                note(r, tick);
                for (int k = 0; k < n; k++)
                    delay_ticks[k] += r->ticks;
            }
            break;
        case K_DUP:
            if (n < max_out && chance(r)) {
                note(r, tick);
                out[n] = out[0];
                delay_ticks[n] = delay_ticks[0] + r->ticks;
                n++;
            }
            break;
        case K_REORDER:
            if (r->held) {
                /* the later frame overtakes the held one */
                if (n < max_out) {
                    out[n] = r->held_frame;
                    delay_ticks[n] = delay_ticks[0];
                    n++;
                    r->held = 0;
                }
            } else if (chance(r)) {
                note(r, tick);
                r->held = 1;
                r->held_frame = out[0];
                r->held_src = src_port;
                r->held_tick = tick;
                return 0;
            }
            break;
        case K_CORRUPT:
            if (chance(r)) {
                note(r, tick);
                for (int k = 0; k < n; k++)
                    apply_mods(r, &out[k]);
            }
            break;
        case K_STUCK:
        case K_NOISE:
        case K_OFFSET:
            for (int k = 0; k < n; k++) {
                if (!r->has_sig || !sig_fits(&out[k], &r->sig))
                    continue;
                int64_t v = sig_get(out[k].data, &r->sig);
                if (r->kind == K_STUCK) {
                    if (!r->stuck_have) {
                        r->stuck_val = r->has_value ? r->value : v;
                        r->stuck_have = 1;
                    }
                    v = r->stuck_val;
                } else if (r->kind == K_OFFSET) {
                    /* saturating: signals are at most 64 bits wide */
                    if (r->value > 0 && v > INT64_MAX - r->value)
                        v = INT64_MAX;
                    else if (r->value < 0 && v < INT64_MIN - r->value)
                        v = INT64_MIN;
                    else
                        v += r->value;
                } else {
                    double x = gauss(r) * r->sigma;
                    x = x > 4e18 ? 4e18 : (x < -4e18 ? -4e18 : x);
                    int64_t dv = (int64_t)llround(x);
                    if (dv > 0 && v > INT64_MAX - dv)
                        v = INT64_MAX;
                    else if (dv < 0 && v < INT64_MIN - dv)
                        v = INT64_MIN;
                    else
                        v += dv;
                }
                sig_set(out[k].data, &r->sig, v);
                if (k == 0)
                    note(r, tick);
            }
            break;
        default:
            break;
        }
    }
    return n;
}

int flt_inject(flt_t *flt, uint64_t tick, hal_can_frame_t *out, int *src_port, int max_out)
{
    if (!flt)
        return 0;
    int n = 0;
    for (int i = 0; i < flt->n && n < max_out; i++) {
        flt_rule_t *r = &flt->r[i];
        if (r->kind == K_REORDER && r->held && tick >= r->held_tick + r->ticks) {
            /* nothing overtook it within the window: release it late */
            out[n] = r->held_frame;
            src_port[n++] = r->held_src;
            r->held = 0;
            continue;
        }
        if (!rule_active(r, tick))
            continue;
        if (r->kind == K_SPOOF) {
            uint64_t s = rule_start(r);
            while (n < max_out && r->sent < r->count &&
                   (r->period == 0 || tick >= s + r->sent * r->period)) {
                out[n] = r->tx;
                src_port[n++] = r->src < 0 ? 0 : r->src;
                r->sent++;
                note(r, tick);
                if (r->period != 0)
                    break;
            }
        } else if (r->kind == K_FLOOD) {
            r->acc_mfpt += r->rate_mfpt;
            while (r->acc_mfpt >= 1000) {
                r->acc_mfpt -= 1000;
                if (n >= max_out) {
                    r->capped++;
                    continue;
                }
                out[n] = r->tx;
                src_port[n++] = r->src < 0 ? 0 : r->src;
                r->sent++;
                note(r, tick);
            }
        }
    }
    return n;
}

uint32_t flt_port_state(flt_t *flt, uint64_t tick, int port)
{
    if (!flt)
        return 0;
    uint32_t st = 0;
    for (int i = 0; i < flt->n; i++) {
        flt_rule_t *r = &flt->r[i];
        if (r->port != port)
            continue;
        switch (r->kind) {
        case K_STOP:
            if (rule_active(r, tick)) {
                st |= FLT_PORT_STOPPED;
                note(r, tick);
            }
            break;
        case K_MUTE:
            if (rule_active(r, tick)) {
                st |= FLT_PORT_MUTE;
                note(r, tick); /* the hub drops a muted port's frames itself */
            }
            break;
        case K_ERRSTATE:
            es_update(r, tick);
            if (r->es == ES_PASSIVE)
                st |= FLT_PORT_ERR_PASSIVE;
            else if (r->es == ES_BUS_OFF)
                st |= FLT_PORT_BUS_OFF | FLT_PORT_MUTE;
            break;
        default:
            break;
        }
    }
    return st;
}

int flt_port_counters(const flt_t *flt, int port, int *tec, int *rec)
{
    int t = 0;
    if (flt)
        for (int i = 0; i < flt->n; i++)
            if (flt->r[i].kind == K_ERRSTATE && flt->r[i].port == port && flt->r[i].tec > t)
                t = flt->r[i].tec;
    if (tec)
        *tec = t;
    if (rec)
        *rec = 0;
    return 0;
}

double flt_actuator_gain(flt_t *flt, uint64_t tick, int node_id, int channel)
{
    double g = 1.0;
    if (!flt)
        return g;
    for (int i = 0; i < flt->n; i++) {
        flt_rule_t *r = &flt->r[i];
        if (r->kind == K_ACT && r->node == node_id && r->channel == channel &&
            rule_active(r, tick)) {
            g *= r->gain;
            if (r->last != tick || r->applied == 0)
                note(r, tick);
        }
    }
    return g;
}

static void put_tick(FILE *f, const char *key, uint64_t v, int have)
{
    if (have)
        fprintf(f, ",\"%s\":%" PRIu64, key, v);
    else
        fprintf(f, ",\"%s\":null", key);
}

void flt_report(const flt_t *flt, void *file)
{
    FILE *f = file;
    if (!flt || !f)
        return;
    for (int i = 0; i < flt->n; i++) {
        const flt_rule_t *r = &flt->r[i];
        uint64_t s = rule_start(r), e = rule_end(r);
        fprintf(f, "{\"fault\":%d,\"class\":\"%s\",\"script_line\":%d", r->idx,
                kind_names[r->kind], r->fline);
        put_tick(f, "onset_tick", s, s != FLT_FOREVER);
        put_tick(f, "end_tick", e, e != FLT_FOREVER);
        fprintf(f, ",\"matched\":%" PRIu64 ",\"applied\":%" PRIu64, r->matched, r->applied);
        put_tick(f, "first_tick", r->first, r->applied > 0);
        put_tick(f, "last_tick", r->last, r->applied > 0);
        if (r->kind == K_ERRSTATE) {
            fprintf(f, ",\"tec_max\":%d,\"tec\":%d", r->tec_max, r->tec);
            put_tick(f, "passive_tick", r->t_passive, r->t_passive != 0);
            put_tick(f, "bus_off_tick", r->t_bus_off, r->t_bus_off != 0);
            put_tick(f, "recovered_tick", r->t_recovered, r->t_recovered != 0);
        }
        if (r->kind == K_FLOOD || r->kind == K_SPOOF)
            fprintf(f, ",\"sent\":%" PRIu64 ",\"capped\":%" PRIu64, r->sent, r->capped);
        if (r->kind == K_KILL || r->kind == K_RESTART)
            fprintf(f, ",\"orchestrator\":true");
        fputs("}\n", f);
    }
    fflush(f);
}

/* --- loading ------------------------------------------------------------ */

typedef struct pctx {
    const char *path;
    int lineno, fline;
    char *err;
    size_t err_len;
} pctx_t;

static int perr(pctx_t *c, const char *field, const char *fmt, ...)
{
    char msg[200];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    if (c->err && c->err_len) {
        if (c->fline > 0)
            snprintf(c->err, c->err_len, "%s:%d (script line %d): %s: %s", c->path, c->lineno,
                     c->fline, field, msg);
        else
            snprintf(c->err, c->err_len, "%s:%d: %s: %s", c->path, c->lineno, field, msg);
    }
    return -EINVAL;
}

static int p_u64(pctx_t *c, const char *k, const char *v, uint64_t *out)
{
    char *end;
    errno = 0;
    if (*v == '-')
        return perr(c, k, "must not be negative (got %s)", v);
    unsigned long long x = strtoull(v, &end, 0);
    if (errno || end == v || *end)
        return perr(c, k, "not an unsigned integer (got %s)", v);
    *out = (uint64_t)x;
    return 0;
}

static int p_i64(pctx_t *c, const char *k, const char *v, int64_t *out)
{
    char *end;
    errno = 0;
    long long x = strtoll(v, &end, 0);
    if (errno || end == v || *end)
        return perr(c, k, "not an integer (got %s)", v);
    *out = (int64_t)x;
    return 0;
}

static int p_int(pctx_t *c, const char *k, const char *v, int lo, int hi, int *out)
{
    int64_t x = 0;
    int rc = p_i64(c, k, v, &x);
    if (rc)
        return rc;
    if (x < lo || x > hi)
        return perr(c, k, "must be in [%d, %d] (got %s)", lo, hi, v);
    *out = (int)x;
    return 0;
}

static int p_u32(pctx_t *c, const char *k, const char *v, uint32_t *out)
{
    uint64_t x = 0;
    int rc = p_u64(c, k, v, &x);
    if (rc)
        return rc;
    if (x > UINT32_MAX)
        return perr(c, k, "out of range (got %s)", v);
    *out = (uint32_t)x;
    return 0;
}

static int p_dbl(pctx_t *c, const char *k, const char *v, double lo, double hi, double *out)
{
    char *end;
    double x = strtod(v, &end);
    if (end == v || *end || !isfinite(x))
        return perr(c, k, "not a number (got %s)", v);
    if (x < lo || x > hi)
        return perr(c, k, "must be in [%g, %g] (got %s)", lo, hi, v);
    *out = x;
    return 0;
}

static int hexval(char ch)
{
    if (ch >= '0' && ch <= '9')
        return ch - '0';
    if (ch >= 'a' && ch <= 'f')
        return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F')
        return ch - 'A' + 10;
    return -1;
}

static int p_hex(pctx_t *c, const char *k, const char *v, uint8_t *data, size_t cap, size_t *n)
{
    size_t len = strlen(v);
    *n = 0;
    if (strcmp(v, "-") == 0)
        return 0;
    if (len % 2 || len / 2 > cap)
        return perr(c, k, "need up to %zu hex bytes (got %s)", cap, v);
    for (size_t i = 0; i < len / 2; i++) {
        int hi = hexval(v[2 * i]), lo = hexval(v[2 * i + 1]);
        if (hi < 0 || lo < 0)
            return perr(c, k, "not hex (got %s)", v);
        data[i] = (uint8_t)(hi * 16 + lo);
    }
    *n = len / 2;
    return 0;
}

/* can-gw modification "OP:FIELDS:ID.DLC.DATA16". */
static int p_mod(pctx_t *c, const char *k, const char *v, flt_mod_t *m)
{
    char op[8], fields[8], id[16], dlc[8], data[24];
    memset(m, 0, sizeof *m);
    if (sscanf(v, "%7[A-Z]:%7[ILD]:%15[0-9A-Fa-f].%7[0-9A-Fa-f].%23[0-9A-Fa-f]", op, fields, id,
               dlc, data) != 5)
        return perr(c, k, "expected OP:FIELDS:ID.DLC.DATA (got %s)", v);
    if (!strcmp(op, "AND"))
        m->op = OP_AND;
    else if (!strcmp(op, "OR"))
        m->op = OP_OR;
    else if (!strcmp(op, "XOR"))
        m->op = OP_XOR;
    else if (!strcmp(op, "SET"))
        m->op = OP_SET;
    else
        return perr(c, k, "unknown operation %s (AND OR XOR SET)", op);
    for (const char *p = fields; *p; p++)
        m->fields |= *p == 'I' ? FLD_I : (*p == 'L' ? FLD_L : FLD_D);
    m->id = (uint32_t)strtoul(id, NULL, 16);
    unsigned long d = strtoul(dlc, NULL, 16);
    if (d > 8 && (m->fields & FLD_L))
        return perr(c, k, "dlc %lu > 8", d);
    m->dlc = (uint8_t)d;
    size_t nb;
    int rc = p_hex(c, k, data, m->data, 8, &nb);
    if (rc)
        return rc;
    if (nb != 8)
        return perr(c, k, "data needs 8 bytes (got %s)", data);
    return 0;
}

static int p_sig(pctx_t *c, const char *k, const char *v, const char *which, flt_sig_t *s)
{
    int x = 0;
    int rc;
    if (!strcmp(which, "bit")) {
        rc = p_int(c, k, v, 0, 63, &x);
        s->bit = (uint32_t)x;
    } else if (!strcmp(which, "len")) {
        rc = p_int(c, k, v, 1, 64, &x);
        s->len = (uint32_t)x;
    } else if (!strcmp(which, "be")) {
        rc = p_int(c, k, v, 0, 1, &s->be);
    } else {
        rc = p_int(c, k, v, 0, 1, &s->sgn);
    }
    return rc;
}

static int set_field(pctx_t *c, flt_rule_t *r, const char *k, const char *v, int *seen_sig,
                     int *seen_w, int *seen_ev_sig)
{
    size_t nb;
    if (!strcmp(k, "line"))
        return p_int(c, k, v, 0, 1 << 30, &r->fline);
    if (!strcmp(k, "idx"))
        return p_int(c, k, v, 0, 1 << 30, &r->idx);
    if (!strcmp(k, "start"))
        return p_u64(c, k, v, &r->start);
    if (!strcmp(k, "dur"))
        return p_u64(c, k, v, &r->dur);
    if (!strcmp(k, "seed"))
        return p_u64(c, k, v, &r->rng);
    if (!strcmp(k, "src"))
        return p_int(c, k, v, 0, 63, &r->src);
    if (!strcmp(k, "id")) {
        r->has_match = 1;
        return p_u32(c, k, v, &r->id);
    }
    if (!strcmp(k, "mask"))
        return p_u32(c, k, v, &r->mask);
    if (!strcmp(k, "p"))
        return p_dbl(c, k, v, 0.0, 1.0, &r->p);
    if (!strcmp(k, "ticks"))
        return p_u32(c, k, v, &r->ticks);
    if (!strncmp(k, "m", 1) && k[1] >= '0' && k[1] <= '9' && !k[2]) {
        if (r->nmods >= FLT_MAX_MODS)
            return perr(c, k, "at most %d modifications", FLT_MAX_MODS);
        return p_mod(c, k, v, &r->mods[r->nmods++]);
    }
    if (!strcmp(k, "dlc")) {
        int d = 0;
        int rc = p_int(c, k, v, 0, 8, &d);
        r->tx.dlc = (uint8_t)d;
        return rc;
    }
    if (!strcmp(k, "data"))
        return p_hex(c, k, v, r->tx.data, 8, &nb);
    if (!strcmp(k, "period"))
        return p_u64(c, k, v, &r->period);
    if (!strcmp(k, "count"))
        return p_u64(c, k, v, &r->count);
    if (!strcmp(k, "rate_mfpt"))
        return p_u64(c, k, v, &r->rate_mfpt);
    if (!strcmp(k, "port"))
        return p_int(c, k, v, 0, 63, &r->port);
    if (!strcmp(k, "state"))
        return p_int(c, k, v, 1, 2, &r->state);
    if (!strcmp(k, "recovery"))
        return p_u64(c, k, v, &r->recovery);
    if (!strcmp(k, "value")) {
        r->has_value = 1;
        return p_i64(c, k, v, &r->value);
    }
    if (!strcmp(k, "sigma"))
        return p_dbl(c, k, v, 0.0, 1e18, &r->sigma);
    if (!strcmp(k, "node"))
        return p_int(c, k, v, 0, 255, &r->node);
    if (!strcmp(k, "channel"))
        return p_int(c, k, v, 0, 15, &r->channel);
    if (!strcmp(k, "gain"))
        return p_dbl(c, k, v, 0.0, 1.0, &r->gain);
    if (!strcmp(k, "bit") || !strcmp(k, "len") || !strcmp(k, "be") || !strcmp(k, "signed")) {
        *seen_sig = 1;
        return p_sig(c, k, v, k, &r->sig);
    }
    if (!strncmp(k, "w_", 2)) {
        if (!strcmp(k, "w_val"))
            return p_i64(c, k, v, &r->w_val);
        *seen_w = 1;
        if (!strcmp(k + 2, "bit") || !strcmp(k + 2, "len") || !strcmp(k + 2, "be") ||
            !strcmp(k + 2, "signed"))
            return p_sig(c, k, v, k + 2, &r->w);
    }
    if (!strncmp(k, "ev_", 3)) {
        r->has_ev = 1;
        const char *s = k + 3;
        if (!strcmp(s, "id"))
            return p_u32(c, k, v, &r->ev_id);
        if (!strcmp(s, "mask"))
            return p_u32(c, k, v, &r->ev_mask);
        if (!strcmp(s, "src"))
            return p_int(c, k, v, 0, 63, &r->ev_src);
        if (!strcmp(s, "op"))
            return p_int(c, k, v, 0, CMP_LT, &r->ev_op);
        if (!strcmp(s, "val"))
            return p_i64(c, k, v, &r->ev_val);
        if (!strcmp(s, "bit") || !strcmp(s, "len") || !strcmp(s, "be") || !strcmp(s, "signed")) {
            *seen_ev_sig = 1;
            return p_sig(c, k, v, s, &r->ev_sig);
        }
    }
    return perr(c, k, "unknown field");
}

static int parse_rule(pctx_t *c, flt_t *flt, char *line)
{
    char *save = NULL;
    char *kind = strtok_r(line, " \t", &save);
    int kd = -1;
    for (int i = 0; i < K_COUNT; i++)
        if (!strcmp(kind, kind_names[i]))
            kd = i;
    if (kd < 0)
        return perr(c, "class", "unknown class '%s'", kind);
    if (flt->n >= FLT_MAX_RULES)
        return perr(c, "class", "more than %d rules", FLT_MAX_RULES);
    flt_rule_t *r = &flt->r[flt->n];
    memset(r, 0, sizeof *r);
    r->kind = kd;
    r->dur = FLT_FOREVER;
    r->src = -1;
    r->ev_src = -1;
    r->port = -1;
    r->p = 1.0;
    r->count = 1;
    r->mask = HAL_CAN_EFF_FLAG | HAL_CAN_EFF_MASK;
    r->ev_mask = HAL_CAN_EFF_FLAG | HAL_CAN_EFF_MASK;
    r->rng = flt->seed * UINT64_C(0x100000001B3) + (uint64_t)flt->n;
    r->line = c->lineno;
    int seen_sig = 0, seen_w = 0, seen_ev_sig = 0;
    c->fline = 0;
    for (char *tok; (tok = strtok_r(NULL, " \t", &save));) {
        char *eq = strchr(tok, '=');
        if (!eq || eq == tok)
            return perr(c, tok, "expected key=value");
        *eq = '\0';
        int rc = set_field(c, r, tok, eq + 1, &seen_sig, &seen_w, &seen_ev_sig);
        if (rc)
            return rc;
        if (!strcmp(tok, "line"))
            c->fline = r->fline;
    }
    if (r->dur == 0)
        return perr(c, "dur", "must be > 0 ticks");
    r->has_sig = seen_sig;
    r->has_w = seen_w;
    r->ev_has_sig = seen_ev_sig;
    if (seen_sig && !sig_valid(&r->sig))
        return perr(c, "bit", "signal bits outside the 8 data bytes");
    if (seen_w && !sig_valid(&r->w))
        return perr(c, "w_bit", "signal bits outside the 8 data bytes");
    if (seen_ev_sig && !sig_valid(&r->ev_sig))
        return perr(c, "ev_bit", "signal bits outside the 8 data bytes");
    if (r->id & ~r->mask & (HAL_CAN_EFF_FLAG | HAL_CAN_EFF_MASK))
        return perr(c, "mask", "id 0x%" PRIX32 " has bits outside mask 0x%" PRIX32, r->id, r->mask);
    switch (kd) {
    case K_DROP: case K_DELAY: case K_DUP: case K_REORDER: case K_CORRUPT:
    case K_STUCK: case K_NOISE: case K_OFFSET: case K_DROPOUT:
        if (!r->has_match)
            return perr(c, "id", "class %s needs id", kind_names[kd]);
        break;
    default:
        break;
    }
    if (kd == K_DELAY && r->ticks == 0)
        return perr(c, "ticks", "delay needs ticks >= 1");
    if (kd == K_REORDER && r->ticks == 0)
        r->ticks = 5;
    if (kd == K_CORRUPT && r->nmods == 0)
        return perr(c, "m0", "corrupt needs at least one modification");
    /* can-gw applies its modifications in a fixed order, AND, OR, XOR, SET,
     * whatever order they were given in: do the same (stable). */
    for (int a = 1; a < r->nmods; a++)
        for (int b = a; b > 0 && r->mods[b - 1].op > r->mods[b].op; b--) {
            flt_mod_t t = r->mods[b];
            r->mods[b] = r->mods[b - 1];
            r->mods[b - 1] = t;
        }
    if ((kd == K_STUCK || kd == K_NOISE || kd == K_OFFSET) && !seen_sig)
        return perr(c, "bit", "sensor fault needs the signal's bit/len");
    if ((kd == K_ERRSTATE || kd == K_STOP || kd == K_MUTE || kd == K_KILL || kd == K_RESTART) &&
        r->port < 0)
        return perr(c, "port", "class %s needs port", kind_names[kd]);
    if (kd == K_ERRSTATE && r->state == 0)
        return perr(c, "state", "error_state needs state=1 (passive) or 2 (bus-off)");
    if (kd == K_ACT && r->node == 0)
        return perr(c, "node", "actuator_loss needs node");
    if ((kd == K_SPOOF || kd == K_FLOOD) && !r->has_match)
        return perr(c, "id", "class %s needs id", kind_names[kd]);
    if (kd == K_SPOOF || kd == K_FLOOD) {
        r->tx.id = r->id;
        r->has_match = 0; /* the id is what it sends, not a filter */
    }
    if (kd == K_FLOOD && r->rate_mfpt == 0)
        return perr(c, "rate_mfpt", "flood needs a rate > 0");
    flt->n++;
    return 0;
}

int flt_load(flt_t **out, const char *path, char *err, size_t err_len)
{
    pctx_t c = {path, 0, 0, err, err_len};
    *out = NULL;
    FILE *f = fopen(path, "r");
    if (!f) {
        if (err && err_len)
            snprintf(err, err_len, "%s: cannot open fault rules: %s", path, strerror(errno));
        return -EINVAL;
    }
    flt_t *flt = calloc(1, sizeof *flt);
    if (!flt) {
        fclose(f);
        return -ENOMEM;
    }
    flt->tick_us = 1000;
    flt->bitrate = 1000000;
    char line[1024];
    int rc = 0, have_magic = 0;
    while (fgets(line, sizeof line, f)) {
        c.lineno++;
        c.fline = 0;
        size_t len = strlen(line);
        if (len == sizeof line - 1 && line[len - 1] != '\n') {
            rc = perr(&c, "line", "longer than %zu characters", sizeof line - 2);
            break;
        }
        while (len && (line[len - 1] == '\n' || line[len - 1] == '\r' || line[len - 1] == ' '))
            line[--len] = '\0';
        char *p = line;
        while (*p == ' ' || *p == '\t')
            p++;
        if (!*p || *p == '#')
            continue;
        if (!have_magic) {
            if (strcmp(p, "HILFLT 1") != 0) {
                rc = perr(&c, "header", "not a fault rule file (expected 'HILFLT 1')");
                break;
            }
            have_magic = 1;
            continue;
        }
        uint64_t v = 0;
        if (!strncmp(p, "seed ", 5)) {
            if ((rc = p_u64(&c, "seed", p + 5, &v)))
                break;
            flt->seed = v;
        } else if (!strncmp(p, "tick_us ", 8)) {
            if ((rc = p_u64(&c, "tick_us", p + 8, &v)))
                break;
            if (v == 0 || v > 1000000) {
                rc = perr(&c, "tick_us", "must be in [1, 1000000]");
                break;
            }
            flt->tick_us = (uint32_t)v;
        } else if (!strncmp(p, "expect_anomaly ", 15)) {
            const char *name = p + 15;
            size_t nlen = strlen(name);
            if (flt->n_expect == FLT_MAX_EXPECT || nlen == 0 || nlen >= FLT_EXPECT_NAME ||
                strspn(name, "abcdefghijklmnopqrstuvwxyz_") != nlen) {
                rc = perr(&c, "expect_anomaly", "want at most %d counter names [a-z_]",
                          FLT_MAX_EXPECT);
                break;
            }
            memcpy(flt->expect[flt->n_expect++], name, nlen + 1);
        } else if (!strncmp(p, "bitrate ", 8)) {
            if ((rc = p_u64(&c, "bitrate", p + 8, &v)))
                break;
            if (v < 1000 || v > 8000000) {
                rc = perr(&c, "bitrate", "must be in [1000, 8000000]");
                break;
            }
            flt->bitrate = (uint32_t)v;
        } else if ((rc = parse_rule(&c, flt, p))) {
            break;
        }
    }
    if (!rc && !have_magic) {
        c.lineno = 1;
        rc = perr(&c, "header", "empty rule file");
    }
    fclose(f);
    if (rc) {
        free(flt);
        return rc;
    }
    *out = flt;
    return 0;
}

void flt_free(flt_t *flt)
{
    free(flt);
}

const char *flt_expected_anomaly(const flt_t *flt, int i)
{
    return (flt && i >= 0 && i < flt->n_expect) ? flt->expect[i] : NULL;
}
