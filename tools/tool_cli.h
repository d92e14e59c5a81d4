/*
 * tool_cli.h - command-line helpers shared by the C tools (hcan_tool,
 * lockstep_probe): one error line and exit 2 for user mistakes, bounded
 * integer options, a monotonic clock. The including file defines
 * `static const char *prog` first.
 */
#ifndef TOOL_CLI_H
#define TOOL_CLI_H

#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static void usage_error(const char *what, const char *arg)
{
    fprintf(stderr, "%s: error: %s%s%s\n", prog, what, arg ? " " : "", arg ? arg : "");
    exit(2);
}

static long parse_long(const char *opt, const char *s, long lo, long hi)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 0);
    if (errno || *end || end == s || v < lo || v > hi) {
        char msg[96];
        snprintf(msg, sizeof msg, "bad value for %s (want %ld..%ld):", opt, lo, hi);
        usage_error(msg, s);
    }
    return v;
}

static int64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

#endif /* TOOL_CLI_H */
