/* test_rc_board_config.c - the board image's compiled-in configuration
 * (firmware/hal/stm32f4/robot_config.c) is exactly what the sim main reads
 * from the parameter file (argv[1]): regenerate with tools/gen_robot_config.sh. */
#include "check.h"
#include "rc_params.h"
#include "robot_config.h"

int main(int argc, char **argv)
{
    if (argc != 2) return 2;
    static rc_config_t c; /* static: padding zero as in the initialised constant */
    if (rc_params_load(argv[1], &c) != 0) return 2;
    CHECK(memcmp(&c, &rc_board_config, sizeof c) == 0,
          "firmware/hal/stm32f4/robot_config.c is stale: run tools/gen_robot_config.sh");
    CHECK(rc_config_check(&rc_board_config) == 0);
    return check_summary("test_rc_board_config");
}
