/*
 * params.h - line-based parameter files with units and sources
 * (format: docs/architecture.md, "Parameter files").
 */
#ifndef PP_PARAMS_H
#define PP_PARAMS_H

#include <stddef.h>

#define PP_MAX_ENTRIES 512
#define PP_MAX_NAME 64
#define PP_MAX_UNIT 24

typedef struct pp_entry {
    char section[PP_MAX_NAME];
    char key[PP_MAX_NAME];
    char unit[PP_MAX_UNIT];
    char text[PP_MAX_NAME];   /* the value as written (for string values) */
    double value;
    int is_number;
    int line;
} pp_entry_t;

typedef struct pp_file {
    char path[256];
    int n;
    pp_entry_t e[PP_MAX_ENTRIES];
} pp_file_t;

/** Parse a file. 0, or -ENOENT / -EINVAL with err = "FILE:LINE: reason". */
int pp_load(pp_file_t *pf, const char *path, char *err, size_t err_len);
/** Get section.key as a number in exactly `unit`. 0, -ENOENT (missing) or
 *  -EINVAL (wrong unit / not a number); err names file:line and field. */
int pp_get(const pp_file_t *pf, const char *section, const char *key, const char *unit,
           double *out, char *err, size_t err_len);
/** Get section.key as text (unit must be "-"). */
int pp_get_text(const pp_file_t *pf, const char *section, const char *key,
                const char **out, char *err, size_t err_len);

/** The entry section.key, or NULL. */
const pp_entry_t *pp_find(const pp_file_t *pf, const char *section, const char *key);
/** Format a model-level error about section.key ("FILE:LINE: section.key: MSG",
 *  without LINE if the field is absent). Returns -EINVAL. */
int pp_error(const pp_file_t *pf, const char *section, const char *key, char *err,
             size_t err_len, const char *fmt, ...) __attribute__((format(printf, 6, 7)));

#endif /* PP_PARAMS_H */
