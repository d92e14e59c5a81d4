/*
 * params.c - parameter files: "key = value unit  # source" in [sections].
 * Format and error wording: docs/architecture.md "Parameter files"; the
 * Python twin is hil_bridge/params.py (same rules, same messages).
 */
/* open(O_CLOEXEC), fdopen: POSIX.1-2008, whatever the including target asks. */
#define _POSIX_C_SOURCE 200809L
#include "params.h"

#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* The physical range of a value by its unit (params_units.def, also read by
 * hil_bridge/params.py). */
static const struct pp_unit_range {
    const char *unit;
    double lo, hi;
} pp_units[] = {
#define PP_UNIT(u, l, h) {(u), (l), (h)},
#include "params_units.def"
#undef PP_UNIT
};

static char *pp_strip(char *s)
{
    while (*s && isspace((unsigned char)*s))
        s++;
    size_t n = strlen(s);
    while (n > 0 && isspace((unsigned char)s[n - 1]))
        s[--n] = '\0';
    return s;
}

static int pp_valid_name(const char *s)
{
    if (!*s)
        return 0;
    for (; *s; s++)
        if (!(isalnum((unsigned char)*s) || *s == '_' || *s == '.' || *s == '-'))
            return 0;
    return 1;
}

/** Parse a whole token as a finite double. 1 if it is one. */
static int pp_parse_number(const char *tok, double *out)
{
    char *end = NULL;
    errno = 0;
    double v = strtod(tok, &end);
    if (end == tok || *end != '\0' || errno == ERANGE || !isfinite(v))
        return 0;
    /* strtod also accepts "inf", "nan", hex: only plain decimals count. */
    for (const char *p = tok; *p; p++)
        if (!(isdigit((unsigned char)*p) || strchr("+-.eE", *p)))
            return 0;
    *out = v;
    return 1;
}

int pp_load(pp_file_t *pf, const char *path, char *err, size_t err_len)
{
    memset(pf, 0, sizeof(*pf));
    snprintf(pf->path, sizeof(pf->path), "%s", path);
    /* O_NONBLOCK: a FIFO must not hang the plant; only a regular file is read */
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
    if (fd < 0) {
        snprintf(err, err_len, "%s: cannot open: %s", path, strerror(errno));
        return -ENOENT;
    }
    struct stat st;
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
        snprintf(err, err_len, "%s: not a regular file", path);
        close(fd);
        return -EINVAL;
    }
    (void)fcntl(fd, F_SETFL, 0);
    FILE *f = fdopen(fd, "r");
    if (!f) {
        snprintf(err, err_len, "%s: cannot open: %s", path, strerror(errno));
        close(fd);
        return -ENOENT;
    }
    char line[1024];
    char section[PP_MAX_NAME] = "";
    int lineno = 0;
    int rc = 0;
    while (fgets(line, sizeof(line), f)) {
        lineno++;
        if (!strchr(line, '\n') && !feof(f)) {
            snprintf(err, err_len, "%s:%d: line too long", path, lineno);
            rc = -EINVAL;
            break;
        }
        char *hash = strchr(line, '#');
        if (hash)
            *hash = '\0';
        char *s = pp_strip(line);
        if (!*s)
            continue;
        if (*s == '[') {
            size_t n = strlen(s);
            if (s[n - 1] != ']') {
                snprintf(err, err_len, "%s:%d: section header must be '[name]'", path, lineno);
                rc = -EINVAL;
                break;
            }
            s[n - 1] = '\0';
            char *name = pp_strip(s + 1);
            if (!pp_valid_name(name) || strlen(name) >= PP_MAX_NAME) {
                snprintf(err, err_len, "%s:%d: bad section name '%s'", path, lineno, name);
                rc = -EINVAL;
                break;
            }
            snprintf(section, sizeof(section), "%s", name);
            continue;
        }
        char *eq = strchr(s, '=');
        if (!eq) {
            snprintf(err, err_len, "%s:%d: expected 'key = value unit'", path, lineno);
            rc = -EINVAL;
            break;
        }
        *eq = '\0';
        char *key = pp_strip(s);
        char *rest = pp_strip(eq + 1);
        if (!pp_valid_name(key) || strlen(key) >= PP_MAX_NAME) {
            snprintf(err, err_len, "%s:%d: bad key '%s'", path, lineno, key);
            rc = -EINVAL;
            break;
        }
        char *val = strtok(rest, " \t");
        char *unit = val ? strtok(NULL, " \t") : NULL;
        char *extra = unit ? strtok(NULL, " \t") : NULL;
        if (!val) {
            snprintf(err, err_len, "%s:%d: %s%s%s: no value", path, lineno, section,
                     *section ? "." : "", key);
            rc = -EINVAL;
            break;
        }
        if (!unit) {
            snprintf(err, err_len, "%s:%d: %s%s%s: no unit (write '-' for none)", path, lineno,
                     section, *section ? "." : "", key);
            rc = -EINVAL;
            break;
        }
        if (extra) {
            snprintf(err, err_len, "%s:%d: %s%s%s: unexpected '%s' after the unit", path, lineno,
                     section, *section ? "." : "", key, extra);
            rc = -EINVAL;
            break;
        }
        if (strlen(val) >= PP_MAX_NAME || strlen(unit) >= PP_MAX_UNIT) {
            snprintf(err, err_len, "%s:%d: %s%s%s: value or unit too long", path, lineno,
                     section, *section ? "." : "", key);
            rc = -EINVAL;
            break;
        }
        int dup = 0;
        for (int i = 0; i < pf->n; i++)
            if (!strcmp(pf->e[i].section, section) && !strcmp(pf->e[i].key, key)) {
                snprintf(err, err_len, "%s:%d: %s%s%s: duplicate (first on line %d)", path,
                         lineno, section, *section ? "." : "", key, pf->e[i].line);
                dup = 1;
                break;
            }
        if (dup) {
            rc = -EINVAL;
            break;
        }
        if (pf->n >= PP_MAX_ENTRIES) {
            snprintf(err, err_len, "%s:%d: more than %d entries", path, lineno, PP_MAX_ENTRIES);
            rc = -EINVAL;
            break;
        }
        pp_entry_t *e = &pf->e[pf->n++];
        snprintf(e->section, sizeof(e->section), "%s", section);
        snprintf(e->key, sizeof(e->key), "%s", key);
        snprintf(e->unit, sizeof(e->unit), "%s", unit);
        snprintf(e->text, sizeof(e->text), "%s", val);
        e->is_number = pp_parse_number(val, &e->value);
        e->line = lineno;
    }
    fclose(f);
    return rc;
}

const pp_entry_t *pp_find(const pp_file_t *pf, const char *section, const char *key)
{
    for (int i = 0; i < pf->n; i++)
        if (!strcmp(pf->e[i].section, section) && !strcmp(pf->e[i].key, key))
            return &pf->e[i];
    return NULL;
}

int pp_error(const pp_file_t *pf, const char *section, const char *key, char *err,
             size_t err_len, const char *fmt, ...)
{
    char msg[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof(msg), fmt, ap);
    va_end(ap);
    const pp_entry_t *e = pp_find(pf, section, key);
    if (e)
        snprintf(err, err_len, "%s:%d: %s%s%s: %s", pf->path, e->line, section,
                 *section ? "." : "", key, msg);
    else
        snprintf(err, err_len, "%s: %s%s%s: %s", pf->path, section, *section ? "." : "", key,
                 msg);
    return -EINVAL;
}

int pp_get(const pp_file_t *pf, const char *section, const char *key, const char *unit,
           double *out, char *err, size_t err_len)
{
    const pp_entry_t *e = pp_find(pf, section, key);
    if (!e) {
        pp_error(pf, section, key, err, err_len, "missing field (want a value in %s)", unit);
        return -ENOENT;
    }
    if (strcmp(e->unit, unit) != 0)
        return pp_error(pf, section, key, err, err_len, "wrong unit '%s' (expected '%s')",
                        e->unit, unit);
    if (!e->is_number)
        return pp_error(pf, section, key, err, err_len, "'%s' is not a number", e->text);
    for (size_t i = 0; i < sizeof pp_units / sizeof pp_units[0]; i++)
        if (!strcmp(pp_units[i].unit, unit) &&
            (e->value < pp_units[i].lo || e->value > pp_units[i].hi))
            return pp_error(pf, section, key, err, err_len, "%s %s out of range %g..%g %s",
                            e->text, unit, pp_units[i].lo, pp_units[i].hi, unit);
    *out = e->value;
    return 0;
}

int pp_get_text(const pp_file_t *pf, const char *section, const char *key, const char **out,
                char *err, size_t err_len)
{
    const pp_entry_t *e = pp_find(pf, section, key);
    if (!e) {
        pp_error(pf, section, key, err, err_len, "missing field");
        return -ENOENT;
    }
    if (strcmp(e->unit, "-") != 0)
        return pp_error(pf, section, key, err, err_len, "wrong unit '%s' (expected '-')",
                        e->unit);
    *out = e->text;
    return 0;
}
