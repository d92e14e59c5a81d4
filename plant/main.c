/*
 * main.c - build/bin/plant: the bus hub and lockstep clock around one
 * physics model chosen at start. Options: `plant --help`, docs/plant.md.
 */
#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "faults.h"
#include "hcan.h"
#include "hil_cli.h"
#include "hub.h"
#include "model.h"
#include "params.h"

#define MAX_MODEL_OPTS 32
#define MAX_WATCH 32

static void usage(FILE *f)
{
    fprintf(f,
            "usage: plant --model NAME [--params FILE] [--model-opt KEY=VALUE ...]\n"
            "             (--base CHANNEL | --monitor CHANNEL)\n"
            "             --participant NAME:KIND:NODE_ID:PERIOD[:CHANNEL] ...\n"
            "             [--tick-us N] [--duration-s S] [--bitrate BPS] [--stuffing worst|none]\n"
            "             [--deadline-ms N] [--hello-timeout-s S] [--realtime]\n"
            "             [--log FILE] [--log-every N] [--bus-log FILE] [--summary FILE]\n"
            "             [--faults FILE] [--monitor-sim] [--watch-pid NAME=PID ...] [--cpu N]\n"
            "             [--allow-restart NAME ...] [--progress FILE] [--progress-every N]\n"
            "             [--port-filter NAME=ID:MASK[,ID:MASK...] ...]\n"
            "\n"
            "The plant: physics model + simulated CAN bus hub + lockstep time master\n"
            "(protocol: docs/architecture.md, options and outputs: docs/plant.md).\n"
            "\n"
            "  --model NAME          physics model:");
    for (int i = 0; pm_models[i] != NULL; i++) {
        fprintf(f, " %s", pm_models[i]->name);
    }
    fprintf(f,
            "\n"
            "  --params FILE         model parameter file (plant/params/*.params)\n"
            "  --model-opt K=V       model option (repeatable), e.g. friction=off\n"
            "  --base CHANNEL        run base: monitor = channel 0, participant i = channel i\n"
            "                        (e.g. udp_multicast:239.74.163.2?port=43113)\n"
            "  --monitor CHANNEL     monitor channel (overrides the one derived from --base)\n"
            "  --participant SPEC    NAME:KIND:NODE_ID:PERIOD[:CHANNEL], in port order 1..n;\n"
            "                        KIND joint|flight|host|echo, PERIOD in ticks (0: as the\n"
            "                        node's SIM_HELLO says); CHANNEL defaults to --base + i\n"
            "                        (a udp_multicast CHANNEL may be batched: &batch=1)\n"
            "  --tick-us N           tick (physics step) in us (default 1000)\n"
            "  --duration-s S        limit of simulated time (default 0: none); a host\n"
            "                        participant's SIM_END_REQ ends the run sooner\n"
            "  --bitrate BPS         simulated CAN bit rate (default 1000000)\n"
            "  --stuffing MODE       frame length estimate: worst (default) or none\n"
            "  --deadline-ms N       wall time a participant has to ACK a tick (default 1000)\n"
            "  --hello-timeout-s S   wall time to wait for every SIM_HELLO (default 10)\n"
            "  --realtime            pace ticks to CLOCK_MONOTONIC; nodes run on their own\n"
            "                        timers (no TICK/ACK); step jitter in the summary\n"
            "  --log FILE            trajectory log (model's columns), see --log-every\n"
            "  --log-every N         ticks between trajectory rows (default 1)\n"
            "  --bus-log FILE        every routed frame, candump -l format, sim time\n"
            "  --summary FILE        run summary (JSON)\n"
            "  --faults FILE         compiled fault rule file (hil_bridge.faults)\n"
            "  --monitor-sim         also mirror simulation frames to the monitor\n"
            "  --watch-pid NAME=PID  end the run (exit 3) when that participant's process exits\n"
            "  --allow-restart NAME  that participant's exit is not fatal: it is not ticked and\n"
            "                        its actuators are safe until a new SIM_HELLO on its port\n"
            "  --progress FILE       rewrite FILE in place with 'TICK SIM_S run|end' every\n"
            "                        --progress-every ticks (default 10) and at the end\n"
            "  --port-filter NAME=ID:MASK[,ID:MASK...]\n"
            "                        acceptance filters (hex) on the application frames the\n"
            "                        hub delivers to that participant, like a CAN controller's\n"
            "                        filter; an ID above 7FF is extended; default accept all;\n"
            "                        the monitor always gets everything\n"
            "  --secret NAME=HEX     the SIM_HELLO.secret (0..ffff) participant NAME must send\n"
            "                        (its HIL_SIM_SECRET); a HELLO without it is foreign\n"
            "  --expect-anomaly NAME an integrity counter a fault script makes move (not an\n"
            "                        integrity failure): foreign_frames, io_rejected,\n"
            "                        frames_dropped_queue_full, rx_overflow, rx_invalid,\n"
            "                        stale_acks, ack_count_mismatch\n"
            "  --check-faults FILE   only load a compiled fault rule file: exit 0, or one\n"
            "                        line and 2 (what hil_bridge.faults checks compiles by)\n"
            "  --cpu N               pin the plant to CPU N\n"
            "  --help                this text\n"
            "\n"
            "exit: 0 end of run, 2 bad input, 3 deadline miss / dead or missing participant,\n"
            "5 the run ended but an integrity counter moved that no --expect-anomaly named\n"
            "(summary \"integrity\"), 130 SIGINT/SIGTERM.\n");
}

/* User mistakes exit with the hub's configuration code (hil_cli's cli_error). */
_Static_assert(HUB_EXIT_CONFIG == CLI_EXIT_USAGE, "plant: bad input exits 2");

static bool good_name(const char *s)
{
    if (!*s || strlen(s) >= HUB_NAME_MAX || !strcmp(s, "monitor")) {
        return false;
    }
    for (; *s; s++) {
        if (!((*s >= 'a' && *s <= 'z') || (*s >= 'A' && *s <= 'Z') || (*s >= '0' && *s <= '9') ||
              *s == '_' || *s == '-' || *s == '.')) {
            return false;
        }
    }
    return true;
}

/* NAME:KIND:NODE_ID:PERIOD[:CHANNEL]; the channel may itself contain ':'. */
static int parse_participant(const char *spec, hub_participant_cfg_t *p)
{
    char buf[512];
    if (strlen(spec) >= sizeof buf) {
        return cli_error("--participant '%.60s...': too long", spec);
    }
    strcpy(buf, spec);
    char *field[5] = {0};
    char *s = buf;
    int n = 0;
    for (; n < 4; n++) {
        field[n] = s;
        char *c = strchr(s, ':');
        if (c == NULL) {
            n++;
            break;
        }
        *c = 0;
        s = c + 1;
        if (n == 3) {
            field[4] = s;
            n = 5;
            break;
        }
    }
    if (n < 4) {
        return cli_error("--participant '%s': want NAME:KIND:NODE_ID:PERIOD[:CHANNEL]", spec);
    }
    if (!good_name(field[0])) {
        return cli_error("--participant '%s': bad name '%s' (letters, digits, _ - ., < %d chars, "
                    "not 'monitor')",
                    spec, field[0], HUB_NAME_MAX);
    }
    snprintf(p->name, sizeof p->name, "%s", field[0]);
    p->kind = hub_kind_parse(field[1]);
    if (p->kind < 0) {
        char known[128] = "";
        size_t len = 0;
        for (int k = 0; k < 32 && len < sizeof known - 16; k++) {
            if (strcmp(hub_kind_name(k), "?") != 0) {
                len += (size_t)snprintf(known + len, sizeof known - len, "%s%s", len ? ", " : "",
                                        hub_kind_name(k));
            }
        }
        return cli_error("--participant '%s': unknown kind '%s' (%s)", spec, field[1], known);
    }
    long v;
    if (cli_parse_long(field[2], 10, 0, 255, &v)) {
        return cli_error("--participant '%s': node id '%s' not in 0..255", spec, field[2]);
    }
    p->node_id = (int)v;
    if (cli_parse_long(field[3], 10, 0, 65535, &v)) {
        return cli_error("--participant '%s': period '%s' not in 0..65535 ticks", spec, field[3]);
    }
    p->period_ticks = (int)v;
    if (field[4]) {
        if (!*field[4] || strlen(field[4]) >= HUB_CHANNEL_MAX) {
            return cli_error("--participant '%s': bad channel", spec);
        }
        snprintf(p->channel, sizeof p->channel, "%s", field[4]);
    }
    return 0;
}

static hub_cfg_t cfg;

/* NAME=ID:MASK[,ID:MASK...], hex; an ID above 0x7FF is extended. The mask
 * always covers the EFF flag, so a standard filter passes no extended frame. */
static int parse_port_filter(const char *spec)
{
    const char *eq = strchr(spec, '=');
    hub_participant_cfg_t *p = NULL;
    for (int i = 0; eq && i < cfg.n_parts; i++) {
        if (strlen(cfg.parts[i].name) == (size_t)(eq - spec) &&
            !strncmp(cfg.parts[i].name, spec, (size_t)(eq - spec))) {
            p = &cfg.parts[i];
        }
    }
    if (p == NULL) {
        return cli_error("--port-filter '%s': want NAME=ID:MASK[,ID:MASK...] of a --participant",
                    spec);
    }
    const char *s = eq + 1;
    p->n_filters = 0;
    for (;;) {
        char *end;
        errno = 0;
        unsigned long id = strtoul(s, &end, 16);
        if (end == s || *end != ':' || errno || id > 0x1FFFFFFFul) {
            return cli_error("--port-filter '%s': bad ID at '%s' (hex, up to 1FFFFFFF)", spec, s);
        }
        s = end + 1;
        unsigned long mask = strtoul(s, &end, 16);
        if (end == s || (*end != ',' && *end != 0) || errno || mask > 0x1FFFFFFFul) {
            return cli_error("--port-filter '%s': bad MASK at '%s' (hex, up to 1FFFFFFF)", spec, s);
        }
        if (p->n_filters == HUB_PORT_FILTERS_MAX) {
            return cli_error("--port-filter '%s': more than %d filters", spec, HUB_PORT_FILTERS_MAX);
        }
        uint32_t eff = id > 0x7FFul ? HAL_CAN_EFF_FLAG : 0u;
        p->filter_id[p->n_filters] = (uint32_t)id | eff;
        p->filter_mask[p->n_filters] = (uint32_t)mask | HAL_CAN_EFF_FLAG;
        p->n_filters++;
        if (*end == 0) {
            return 0;
        }
        s = end + 1;
    }
}

static FILE *open_out(const char *opt, const char *path, int *rc)
{
    FILE *f = fopen(path, "w");
    if (f == NULL) {
        *rc = cli_error("%s %s: %s", opt, path, strerror(errno));
        return NULL;
    }
    static char bufs[3][1 << 20];
    static int used;
    if (used < 3) {
        setvbuf(f, bufs[used++], _IOFBF, sizeof bufs[0]);
    }
    return f;
}

enum {
    OPT_MODEL = 256, OPT_PARAMS, OPT_MODEL_OPT, OPT_BASE, OPT_MONITOR, OPT_PARTICIPANT,
    OPT_TICK_US, OPT_DURATION, OPT_BITRATE, OPT_STUFFING, OPT_DEADLINE, OPT_HELLO, OPT_REALTIME,
    OPT_LOG, OPT_LOG_EVERY, OPT_BUS_LOG, OPT_SUMMARY, OPT_FAULTS, OPT_MONITOR_SIM, OPT_WATCH,
    OPT_CPU, OPT_HELP, OPT_ALLOW_RESTART, OPT_SECRET, OPT_EXPECT_ANOMALY, OPT_CHECK_FAULTS, OPT_PROGRESS, OPT_PROGRESS_EVERY, OPT_PORT_FILTER,
};

static pp_file_t params;

int main(int argc, char **argv)
{
    cli_set_prog("plant");
    static const struct option opts[] = {
        {"model", required_argument, 0, OPT_MODEL},
        {"params", required_argument, 0, OPT_PARAMS},
        {"model-opt", required_argument, 0, OPT_MODEL_OPT},
        {"base", required_argument, 0, OPT_BASE},
        {"monitor", required_argument, 0, OPT_MONITOR},
        {"participant", required_argument, 0, OPT_PARTICIPANT},
        {"tick-us", required_argument, 0, OPT_TICK_US},
        {"duration-s", required_argument, 0, OPT_DURATION},
        {"bitrate", required_argument, 0, OPT_BITRATE},
        {"stuffing", required_argument, 0, OPT_STUFFING},
        {"deadline-ms", required_argument, 0, OPT_DEADLINE},
        {"hello-timeout-s", required_argument, 0, OPT_HELLO},
        {"realtime", no_argument, 0, OPT_REALTIME},
        {"log", required_argument, 0, OPT_LOG},
        {"log-every", required_argument, 0, OPT_LOG_EVERY},
        {"bus-log", required_argument, 0, OPT_BUS_LOG},
        {"summary", required_argument, 0, OPT_SUMMARY},
        {"faults", required_argument, 0, OPT_FAULTS},
        {"monitor-sim", no_argument, 0, OPT_MONITOR_SIM},
        {"watch-pid", required_argument, 0, OPT_WATCH},
        {"cpu", required_argument, 0, OPT_CPU},
        {"allow-restart", required_argument, 0, OPT_ALLOW_RESTART},
        {"secret", required_argument, 0, OPT_SECRET},
        {"check-faults", required_argument, 0, OPT_CHECK_FAULTS},
        {"expect-anomaly", required_argument, 0, OPT_EXPECT_ANOMALY},
        {"progress", required_argument, 0, OPT_PROGRESS},
        {"progress-every", required_argument, 0, OPT_PROGRESS_EVERY},
        {"port-filter", required_argument, 0, OPT_PORT_FILTER},
        {"help", no_argument, 0, OPT_HELP},
        {0, 0, 0, 0},
    };
    const char *model_name = NULL, *params_path = NULL, *base = NULL, *monitor = NULL;
    const char *log_path = NULL, *bus_log_path = NULL, *faults_path = NULL;
    const char *model_opts[MAX_MODEL_OPTS];
    int n_model_opts = 0;
    const char *watch[MAX_WATCH];
    int n_watch = 0;
    const char *restartable[MAX_WATCH];
    const char *secrets[MAX_WATCH];
    int n_secrets = 0;
    int n_restartable = 0;
    const char *pfilters[MAX_WATCH];
    int n_pfilters = 0;
    double duration_s = 0, hello_s = 10;
    long v;
    cfg.tick_us = 1000;
    cfg.bitrate_bps = 1000000;
    cfg.stuffing = HUB_STUFF_WORST;
    cfg.deadline_ms = 1000;
    cfg.log_every = 1;
    cfg.cpu = -1;
    cfg.progress_every = 10;
    opterr = 0;
    int c;
    while ((c = getopt_long(argc, argv, ":h", opts, NULL)) != -1) {
        switch (c) {
        case OPT_MODEL: model_name = optarg; break;
        case OPT_PARAMS: params_path = optarg; break;
        case OPT_MODEL_OPT:
            if (n_model_opts == MAX_MODEL_OPTS || !strchr(optarg, '=')) {
                return cli_error("--model-opt '%s': want KEY=VALUE (at most %d)", optarg,
                            MAX_MODEL_OPTS);
            }
            model_opts[n_model_opts++] = optarg;
            break;
        case OPT_BASE: base = optarg; break;
        case OPT_MONITOR: monitor = optarg; break;
        case OPT_PARTICIPANT:
            if (cfg.n_parts == HUB_MAX_PORTS - 1) {
                return cli_error("too many --participant (at most %d)", HUB_MAX_PORTS - 1);
            }
            if (parse_participant(optarg, &cfg.parts[cfg.n_parts])) {
                return HUB_EXIT_CONFIG;
            }
            cfg.n_parts++;
            break;
        case OPT_TICK_US:
            if (cli_parse_long(optarg, 10, 10, 1000000, &v)) {
                return cli_error("--tick-us '%s': want an integer 10..1000000", optarg);
            }
            cfg.tick_us = (uint32_t)v;
            break;
        case OPT_DURATION:
            if (cli_parse_double(optarg, 0, 1e7, &duration_s)) {
                return cli_error("--duration-s '%s': want seconds >= 0", optarg);
            }
            break;
        case OPT_BITRATE:
            if (cli_parse_long(optarg, 10, 1000, 10000000, &v)) {
                return cli_error("--bitrate '%s': want bits/s in 1000..10000000", optarg);
            }
            cfg.bitrate_bps = (uint32_t)v;
            break;
        case OPT_STUFFING:
            if (!strcmp(optarg, "worst")) {
                cfg.stuffing = HUB_STUFF_WORST;
            } else if (!strcmp(optarg, "none")) {
                cfg.stuffing = HUB_STUFF_NONE;
            } else {
                return cli_error("--stuffing '%s': want worst or none", optarg);
            }
            break;
        case OPT_DEADLINE:
            if (cli_parse_long(optarg, 10, 1, 3600000, &v)) {
                return cli_error("--deadline-ms '%s': want an integer >= 1", optarg);
            }
            cfg.deadline_ms = (uint32_t)v;
            break;
        case OPT_HELLO:
            if (cli_parse_double(optarg, 0.001, 3600, &hello_s)) {
                return cli_error("--hello-timeout-s '%s': want seconds > 0", optarg);
            }
            break;
        case OPT_REALTIME: cfg.realtime = true; break;
        case OPT_LOG: log_path = optarg; break;
        case OPT_LOG_EVERY:
            if (cli_parse_long(optarg, 10, 1, 1000000000, &v)) {
                return cli_error("--log-every '%s': want ticks >= 1", optarg);
            }
            cfg.log_every = (uint32_t)v;
            break;
        case OPT_BUS_LOG: bus_log_path = optarg; break;
        case OPT_SUMMARY: cfg.summary_path = optarg; break;
        case OPT_FAULTS: faults_path = optarg; break;
        case OPT_CHECK_FAULTS: {
            /* the loader alone (hil_bridge.faults.check_rules): 0, or one line and 2 */
            flt_t *chk = NULL;
            char cerr[512] = "";
            if (flt_load(&chk, optarg, cerr, sizeof cerr) < 0) {
                return cli_error("%s", cerr[0] ? cerr : "cannot load fault rules");
            }
            for (int e = 0; flt_expected_anomaly(chk, e) != NULL; e++) {
                if (hub_integrity_parse(flt_expected_anomaly(chk, e)) < 0) {
                    int r = cli_error("%s: expect_anomaly '%s': not an integrity counter",
                                      optarg, flt_expected_anomaly(chk, e));
                    flt_free(chk);
                    return r;
                }
            }
            flt_free(chk);
            return 0;
        }
        case OPT_MONITOR_SIM: cfg.monitor_sim = true; break;
        case OPT_WATCH:
            if (n_watch == MAX_WATCH) {
                return cli_error("too many --watch-pid");
            }
            watch[n_watch++] = optarg;
            break;
        case OPT_SECRET:
            if (n_secrets == MAX_WATCH) {
                return cli_error("too many --secret");
            }
            secrets[n_secrets++] = optarg;
            break;
        case OPT_EXPECT_ANOMALY: {
            int a = hub_integrity_parse(optarg);
            if (a < 0) {
                return cli_error("--expect-anomaly '%s': not an integrity counter (see --help)",
                                 optarg);
            }
            cfg.expect_anomaly |= 1u << a;
            break;
        }
        case OPT_ALLOW_RESTART:
            if (n_restartable == MAX_WATCH) {
                return cli_error("too many --allow-restart");
            }
            restartable[n_restartable++] = optarg;
            break;
        case OPT_PORT_FILTER:
            if (n_pfilters == MAX_WATCH) {
                return cli_error("too many --port-filter");
            }
            pfilters[n_pfilters++] = optarg;
            break;
        case OPT_PROGRESS: cfg.progress_path = optarg; break;
        case OPT_PROGRESS_EVERY:
            if (cli_parse_long(optarg, 10, 1, 1000000000, &v)) {
                return cli_error("--progress-every '%s': want ticks >= 1", optarg);
            }
            cfg.progress_every = (uint32_t)v;
            break;
        case OPT_CPU:
            if (cli_parse_long(optarg, 10, 0, 1023, &v)) {
                return cli_error("--cpu '%s': want a CPU number", optarg);
            }
            cfg.cpu = (int)v;
            break;
        case OPT_HELP:
        case 'h': usage(stdout); return 0;
        case ':': return cli_error("option %s needs a value", argv[optind - 1]);
        default:
            return cli_error("unknown option '%s' (see --help)", argv[optind - 1]);
        }
    }
    if (optind < argc) {
        return cli_error("unexpected argument '%s' (see --help)", argv[optind]);
    }
    /* model */
    if (model_name == NULL) {
        return cli_error("--model is required (see --help)");
    }
    const pm_model_ops_t *model = NULL;
    for (int i = 0; pm_models[i] != NULL; i++) {
        if (!strcmp(pm_models[i]->name, model_name)) {
            model = pm_models[i];
        }
    }
    if (model == NULL) {
        char known[256] = "";
        size_t len = 0;
        for (int i = 0; pm_models[i] != NULL && len < sizeof known - 40; i++) {
            len += (size_t)snprintf(known + len, sizeof known - len, "%s%s", len ? ", " : "",
                                    pm_models[i]->name);
        }
        return cli_error("unknown model '%s' (known: %s)", model_name, known);
    }
    /* channels */
    if (base == NULL && monitor == NULL) {
        return cli_error("--base or --monitor is required (see --help)");
    }
    if (monitor) {
        if (strlen(monitor) >= HUB_CHANNEL_MAX) {
            return cli_error("--monitor: channel too long");
        }
        snprintf(cfg.monitor_channel, sizeof cfg.monitor_channel, "%s", monitor);
    } else if (hcan_derive_channel(base, 0, cfg.monitor_channel, HUB_CHANNEL_MAX) < 0) {
        return cli_error("--base '%s': not a channel that derives (udp_multicast:GROUP[?port=N] or "
                    "socketcan:vcanN)",
                    base);
    }
    for (int i = 0; i < cfg.n_parts; i++) {
        hub_participant_cfg_t *p = &cfg.parts[i];
        for (int j = 0; j < i; j++) {
            if (!strcmp(cfg.parts[j].name, p->name)) {
                return cli_error("--participant %s given twice", p->name);
            }
        }
        if (p->channel[0] == 0) {
            if (base == NULL) {
                return cli_error("--participant %s has no channel and there is no --base", p->name);
            }
            if (hcan_derive_channel(base, i + 1, p->channel, HUB_CHANNEL_MAX) < 0) {
                return cli_error("--base '%s': cannot derive channel %d for %s", base, i + 1,
                            p->name);
            }
        }
    }
    for (int w = 0; w < n_watch; w++) {
        const char *eq = strchr(watch[w], '=');
        int found = 0;
        if (eq && cli_parse_long(eq + 1, 10, 1, 4194304, &v) == 0) {
            for (int i = 0; i < cfg.n_parts; i++) {
                if (strlen(cfg.parts[i].name) == (size_t)(eq - watch[w]) &&
                    !strncmp(cfg.parts[i].name, watch[w], (size_t)(eq - watch[w]))) {
                    cfg.parts[i].watch_pid = (int)v;
                    found = 1;
                }
            }
        }
        if (!found) {
            return cli_error("--watch-pid '%s': want NAME=PID of a --participant", watch[w]);
        }
    }
    for (int r = 0; r < n_restartable; r++) {
        int found = 0;
        for (int i = 0; i < cfg.n_parts; i++) {
            if (!strcmp(cfg.parts[i].name, restartable[r])) {
                cfg.parts[i].allow_restart = true;
                found = 1;
            }
        }
        if (!found) {
            return cli_error("--allow-restart '%s': not a --participant name", restartable[r]);
        }
    }
    for (int w = 0; w < n_secrets; w++) {
        const char *eq = strchr(secrets[w], '=');
        long sv = 0;
        int found = 0;
        if (eq && cli_parse_long(eq + 1, 16, 0, 0xFFFF, &sv) == 0) {
            for (int i = 0; i < cfg.n_parts; i++) {
                if (strlen(cfg.parts[i].name) == (size_t)(eq - secrets[w]) &&
                    !strncmp(cfg.parts[i].name, secrets[w], (size_t)(eq - secrets[w]))) {
                    cfg.parts[i].secret = (uint16_t)sv;
                    found = 1;
                }
            }
        }
        if (!found) {
            return cli_error("--secret '%s': want NAME=HEX (0..ffff) of a --participant",
                             secrets[w]);
        }
    }
    for (int r = 0; r < n_pfilters; r++) {
        if (parse_port_filter(pfilters[r])) {
            return 2;
        }
    }
    cfg.duration_ticks = (uint64_t)llround(duration_s * 1e6 / cfg.tick_us);
    cfg.hello_timeout_ms = (uint32_t)llround(hello_s * 1000.0);
    /* parameters and model */
    char err[512] = "";
    const pp_file_t *pf = NULL;
    if (params_path) {
        if (pp_load(&params, params_path, err, sizeof err) < 0) {
            return cli_error("%s", err);
        }
        pf = &params;
    }
    if (model->create(pf, model_opts, n_model_opts, &cfg.model_self, err, sizeof err) < 0) {
        return cli_error("%s", err[0] ? err : "model create failed");
    }
    cfg.model = model;
    int rc = 0;
    if (faults_path) {
        if (flt_load(&cfg.flt, faults_path, err, sizeof err) < 0) {
            model->destroy(cfg.model_self);
            return cli_error("%s", err);
        }
        for (int e = 0; flt_expected_anomaly(cfg.flt, e) != NULL; e++) {
            int a = hub_integrity_parse(flt_expected_anomaly(cfg.flt, e));
            if (a < 0) {
                return cli_error("--faults %s: expect_anomaly '%s': not an integrity counter",
                                 faults_path, flt_expected_anomaly(cfg.flt, e));
            }
            cfg.expect_anomaly |= 1u << a;
        }
    }
    if (log_path && (cfg.traj_log = open_out("--log", log_path, &rc)) == NULL) {
        return rc;
    }
    if (bus_log_path && (cfg.bus_log = open_out("--bus-log", bus_log_path, &rc)) == NULL) {
        return rc;
    }
    rc = hub_run(&cfg);
    if (cfg.traj_log) {
        fclose(cfg.traj_log);
    }
    if (cfg.bus_log) {
        fclose(cfg.bus_log);
    }
    if (cfg.flt) {
        flt_free(cfg.flt);
    }
    model->destroy(cfg.model_self);
    return rc;
}
