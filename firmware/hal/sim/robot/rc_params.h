/*
 * rc_params.h - robot_ctrl's configuration from the cell's parameter file
 * (plant/params/service_robot.params, read with the plant's reader
 * plant/params.c): host side of the sim HAL; the app gets the struct.
 * Units: the file's (m or mm, rad or deg, ...), converted to SI.
 */
#ifndef RC_PARAMS_H
#define RC_PARAMS_H

#include <stdio.h>

#include "rc_app.h"

/** Fill c from the file: 0, or an exit code after one "PROG: error: FILE:LINE: ..." line. */
int rc_params_load(const char *path, rc_config_t *c);
/** The slot table (header, then "container slot x_m y_m z_m" per slot: each slot's centre). */
void rc_params_print_slots(FILE *f, const rc_config_t *c);
/** c as a C file defining `const rc_config_t rc_board_config` (the board image's
 *  configuration: it has no file system; tools/gen_robot_config.sh). */
void rc_params_print_config_c(FILE *f, const rc_config_t *c, const char *source);

#endif /* RC_PARAMS_H */
