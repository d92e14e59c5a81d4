#!/usr/bin/env bash
# Regenerate firmware/hal/stm32f4/robot_config.c, robot_ctrl's configuration
# for the board image, from plant/params/service_robot.params with the sim
# main's reader (build/bin/robot_ctrl --print-config-c; build it first).
# tests/unit/robot/test_rc_board_config.c fails when the file is stale.
set -euo pipefail
cd "$(dirname "$0")/.."
bin="${HIL_BUILD_DIR:-build}/bin/robot_ctrl"
[ -x "$bin" ] || { echo "gen_robot_config.sh: error: $bin missing (make build)" >&2; exit 2; }
"$bin" --params plant/params/service_robot.params --print-config-c > firmware/hal/stm32f4/robot_config.c
