/* robot_config.h - robot_ctrl's configuration on the board (no file system):
 * robot_config.c, generated from plant/params/service_robot.params by
 * tools/gen_robot_config.sh (the sim main's reader, so both builds run the
 * same numbers; tests/unit/robot/test_rc_board_config.c checks it). */
#ifndef ROBOT_CONFIG_H
#define ROBOT_CONFIG_H

#include "rc_app.h"

extern const rc_config_t rc_board_config;

#endif /* ROBOT_CONFIG_H */
