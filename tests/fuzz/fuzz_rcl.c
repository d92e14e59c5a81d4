// fuzz-build: firmware/robot_ctrl/rc_rcl.c | -Ifirmware/robot_ctrl -Ifirmware/proto -Ifirmware/hal/include
/* libFuzzer harness: the Robot Command Language parser
 * (firmware/robot_ctrl/rc_rcl.c). Properties: no out-of-bounds access; the
 * result is 1..max commands or -HAL_EINVAL with a nonzero code and an offset
 * inside the text; accepted commands name existing containers and slots, sit
 * at offsets inside the text, and carry finite numbers within the ranges
 * (MOVETO's pose, MOVEJ's joints and platform axes). */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "hal.h"
#include "rc_rcl.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    const rc_rcl_world_t world = {.n_containers = 2, .slot_count = {3, 5}};
    rc_cmd_t out[RC_MAX_CMDS];
    rc_rcl_error_t err = {.code = 0xFF, .offset = (size_t)-1};
    int rc = rc_rcl_parse((const char *)data, size, &world, out, RC_MAX_CMDS, &err);
    if (rc == 0 || rc > RC_MAX_CMDS) __builtin_trap();
    if (rc < 0 && (rc != -HAL_EINVAL || err.code == 0 || err.offset > size)) __builtin_trap();
    if (rc > 0 && err.code != 0) __builtin_trap();
    for (int i = 0; i < rc; i++) {
        const rc_cmd_t *c = &out[i];
        if (c->offset >= size) __builtin_trap();
        if (c->kind == RC_CMD_MOVE) {
            const rc_end_t *e[2] = {&c->src, &c->dst};
            for (int k = 0; k < 2; k++)
                if (e[k]->container < 1 || e[k]->container > world.n_containers ||
                    e[k]->slot > world.slot_count[e[k]->container - 1])
                    __builtin_trap();
        } else if (c->kind == RC_CMD_MOVETO) {
            for (int k = 0; k < 6; k++) {
                float v = c->pose[k], lim = k < 3 ? RC_RCL_XYZ_MAX_M : 6.3f;
                if (!(v >= -lim && v <= lim)) __builtin_trap();
            }
        } else if (c->kind == RC_CMD_MOVEJ) {
            for (int k = 0; k < RC_N_AXES; k++) {
                float v = c->q[k], lim = k < RC_N_ARM ? 6.3f : RC_RCL_PLATF_MAX_M;
                if (!(v >= -lim && v <= lim)) __builtin_trap();
            }
        } else if (c->kind != RC_CMD_HOME) {
            __builtin_trap();
        }
    }
    return 0;
}
