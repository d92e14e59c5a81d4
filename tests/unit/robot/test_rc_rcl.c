/* test_rc_rcl.c - the RCL parser: accepted texts and their commands, refused
 * texts with their code and byte offset. */
#include <math.h>

#include "check.h"
#include "hal.h"
#include "hil_dbc.h"
#include "rc_math.h"
#include "rc_rcl.h"

static const rc_rcl_world_t world = {.n_containers = 2, .slot_count = {3, 4}};

static int parse(const char *t, rc_cmd_t *out, rc_rcl_error_t *e)
{
    return rc_rcl_parse(t, strlen(t), &world, out, RC_MAX_CMDS, e);
}

#define REFUSED(text, want_code, want_off)                                                             \
    do {                                                                                               \
        rc_cmd_t o_[RC_MAX_CMDS];                                                                      \
        rc_rcl_error_t e_;                                                                             \
        int n_ = parse(text, o_, &e_);                                                                 \
        CHECK(n_ == -HAL_EINVAL && e_.code == (want_code) && e_.offset == (size_t)(want_off),          \
              "%s: n %d code %d offset %zu (want code %d offset %d)", #text, n_, e_.code, e_.offset,     \
              (int)(want_code), (int)(want_off));                                                      \
    } while (0)

static void test_accepts(void)
{
    rc_cmd_t c[RC_MAX_CMDS];
    rc_rcl_error_t e;
    const char *t = "# a mission\n"
                    "MOVE(c1.s1, c2.s3)\n"
                    "  move ( C2 , c1 )   # whole containers\r\n"
                    "\n"
                    "MOVETO(0.5, -0.25, 0.75, 180, 0, -90.5)\n"
                    "HOME()";
    CHECK_EQ(parse(t, c, &e), 4);
    CHECK_EQ(e.code, 0);
    CHECK(c[0].kind == RC_CMD_MOVE && c[0].src.container == 1 && c[0].src.slot == 1 && c[0].dst.container == 2 &&
          c[0].dst.slot == 3);
    CHECK_EQ(c[0].offset, 12);
    CHECK(c[1].kind == RC_CMD_MOVE && c[1].src.container == 2 && c[1].src.slot == 0 && c[1].dst.container == 1 &&
          c[1].dst.slot == 0);
    CHECK_EQ(c[1].offset, 33);
    CHECK(c[2].kind == RC_CMD_MOVETO);
    CHECK(fabsf(c[2].pose[0] - 0.5f) < 1e-6f && fabsf(c[2].pose[1] + 0.25f) < 1e-6f &&
          fabsf(c[2].pose[2] - 0.75f) < 1e-6f);
    CHECK(fabsf(c[2].pose[3] - RC_PI_F) < 1e-6f && c[2].pose[4] == 0.0f &&
          fabsf(c[2].pose[5] + 90.5f / RC_DEG_PER_RAD_F) < 1e-6f);
    CHECK(c[3].kind == RC_CMD_HOME);
    CHECK_EQ(parse("MOVE(c1,c1)", c, &e), 1); /* the container's occupied slot to its first free one */
    CHECK_EQ(parse("HOME( )\n", c, &e), 1);
    CHECK_EQ(parse("moveto(+1,2.,.5,0,0,360)", c, &e), 1);
    CHECK(fabsf(c[0].pose[1] - 2.0f) < 1e-6f && fabsf(c[0].pose[2] - 0.5f) < 1e-6f);
    char many[RC_MAX_CMDS * 8 + 1] = "";
    for (int i = 0; i < RC_MAX_CMDS; i++) strcat(many, "HOME()\n");
    CHECK_EQ(parse(many, c, &e), RC_MAX_CMDS);
    /* MOVEJ: q1..q6 in degrees (to rad), px, py in m */
    CHECK_EQ(parse("HOME()\nmovej(5.8, -12.1, -98.6, 0, -69.2, -174.2, 0.25, -0.5)  # a replay\n", c, &e), 2);
    CHECK(c[1].kind == RC_CMD_MOVEJ);
    CHECK_EQ(c[1].offset, 7);
    const float want[RC_N_AXES] = {5.8f, -12.1f, -98.6f, 0.0f, -69.2f, -174.2f};
    for (int i = 0; i < RC_N_ARM; i++) CHECK(fabsf(c[1].q[i] - want[i] / RC_DEG_PER_RAD_F) < 1e-6f, "q%d", i + 1);
    CHECK(fabsf(c[1].q[6] - 0.25f) < 1e-7f && fabsf(c[1].q[7] + 0.5f) < 1e-7f);
    CHECK_EQ(parse("MOVEJ(360, -360, 0, 0, 0, 0, 100, -100)", c, &e), 1);
}

static void test_refuses(void)
{
    REFUSED("", HIL_DBC_RC_EVENT_CODE_EMPTY_CHOICE, 0);
    REFUSED("# nothing\n\n", HIL_DBC_RC_EVENT_CODE_EMPTY_CHOICE, 0);
    REFUSED("HOME()\nJUMP()", HIL_DBC_RC_EVENT_CODE_UNKNOWN_COMMAND_CHOICE, 7);
    REFUSED("MOVEOVERTHERE(c1, c2)", HIL_DBC_RC_EVENT_CODE_UNKNOWN_COMMAND_CHOICE, 0);
    REFUSED("HOME", HIL_DBC_RC_EVENT_CODE_SYNTAX_CHOICE, 4);
    REFUSED("HOME(", HIL_DBC_RC_EVENT_CODE_ARITY_CHOICE, 5);
    REFUSED("HOME() HOME()", HIL_DBC_RC_EVENT_CODE_SYNTAX_CHOICE, 7);
    REFUSED("HOME();", HIL_DBC_RC_EVENT_CODE_SYNTAX_CHOICE, 6);
    REFUSED("HOME(1)", HIL_DBC_RC_EVENT_CODE_ARITY_CHOICE, 5);
    REFUSED("MOVE(c1.s1)", HIL_DBC_RC_EVENT_CODE_ARITY_CHOICE, 0);
    REFUSED("MOVE(c1.s1, c2, c1)", HIL_DBC_RC_EVENT_CODE_ARITY_CHOICE, 16);
    REFUSED("MOVE(c1.s1 c2)", HIL_DBC_RC_EVENT_CODE_SYNTAX_CHOICE, 11);
    REFUSED("MOVE(c3, c1)", HIL_DBC_RC_EVENT_CODE_UNKNOWN_CONTAINER_CHOICE, 5);
    REFUSED("MOVE(c1, c0)", HIL_DBC_RC_EVENT_CODE_UNKNOWN_CONTAINER_CHOICE, 9);
    REFUSED("MOVE(c1.s4, c2)", HIL_DBC_RC_EVENT_CODE_UNKNOWN_SLOT_CHOICE, 8);
    REFUSED("MOVE(c1, c2.s5)", HIL_DBC_RC_EVENT_CODE_UNKNOWN_SLOT_CHOICE, 12);
    REFUSED("MOVE(c1, c2.s0)", HIL_DBC_RC_EVENT_CODE_UNKNOWN_SLOT_CHOICE, 12);
    REFUSED("MOVE(c1.x1, c2)", HIL_DBC_RC_EVENT_CODE_SYNTAX_CHOICE, 8);
    REFUSED("MOVE(x1, c2)", HIL_DBC_RC_EVENT_CODE_SYNTAX_CHOICE, 5);
    REFUSED("MOVE(c1s1, c2)", HIL_DBC_RC_EVENT_CODE_SYNTAX_CHOICE, 7);
    REFUSED("MOVE(c, c2)", HIL_DBC_RC_EVENT_CODE_SYNTAX_CHOICE, 5);
    REFUSED("MOVE(c1.s2, c1.s2)", HIL_DBC_RC_EVENT_CODE_SAME_SLOT_CHOICE, 0);
    REFUSED("HOME()\nMOVETO(1, 2, 3, 4, 5)", HIL_DBC_RC_EVENT_CODE_ARITY_CHOICE, 7);
    REFUSED("MOVETO(1, 2, 3e2, 0, 0, 0)", HIL_DBC_RC_EVENT_CODE_BAD_VALUE_CHOICE, 13);
    REFUSED("MOVETO(1, nan, 3, 0, 0, 0)", HIL_DBC_RC_EVENT_CODE_BAD_VALUE_CHOICE, 10);
    REFUSED("MOVETO(1, 2, , 0, 0, 0)", HIL_DBC_RC_EVENT_CODE_BAD_VALUE_CHOICE, 13);
    REFUSED("MOVETO(1, 2, 100.5, 0, 0, 0)", HIL_DBC_RC_EVENT_CODE_BAD_VALUE_CHOICE, 13);
    REFUSED("MOVETO(1, 2, 3, 0, 0, 361)", HIL_DBC_RC_EVENT_CODE_BAD_VALUE_CHOICE, 22);
    REFUSED("MOVETO(1, 2, 3, 0, 0, 1.2.3)", HIL_DBC_RC_EVENT_CODE_BAD_VALUE_CHOICE, 22);
    REFUSED("MOVETO(1, 2, 3, 0, 0, 99999999)", HIL_DBC_RC_EVENT_CODE_BAD_VALUE_CHOICE, 22);
    REFUSED("MOVEJ(1, 2, 3, 4, 5, 6, 7)", HIL_DBC_RC_EVENT_CODE_ARITY_CHOICE, 0);
    REFUSED("MOVEJ(1, 2, 3, 4, 5, 6, 7, 8, 9)", HIL_DBC_RC_EVENT_CODE_ARITY_CHOICE, 30);
    REFUSED("MOVEJ()", HIL_DBC_RC_EVENT_CODE_ARITY_CHOICE, 0);
    REFUSED("MOVEJ(1, 2, 3, 4, 5, 360.5, 0, 0)", HIL_DBC_RC_EVENT_CODE_BAD_VALUE_CHOICE, 21);
    REFUSED("MOVEJ(1, 2, 3, 4, 5, 6, 0, 100.5)", HIL_DBC_RC_EVENT_CODE_BAD_VALUE_CHOICE, 27);
    REFUSED("MOVEJ(1, 2, 3, 4, 5, 6, 1e2, 0)", HIL_DBC_RC_EVENT_CODE_BAD_VALUE_CHOICE, 24);
    REFUSED("MOVEJ(1, 2, 3, 4, 5, 6, 0 0)", HIL_DBC_RC_EVENT_CODE_SYNTAX_CHOICE, 26);
    const char nul[] = "HOME()\n\0HOME()";
    rc_cmd_t o[RC_MAX_CMDS];
    rc_rcl_error_t e;
    CHECK(rc_rcl_parse(nul, sizeof nul - 1, &world, o, RC_MAX_CMDS, &e) == -HAL_EINVAL &&
          e.code == HIL_DBC_RC_EVENT_CODE_SYNTAX_CHOICE && e.offset == 7);
    char many[(RC_MAX_CMDS + 1) * 7 + 1] = "";
    for (int i = 0; i <= RC_MAX_CMDS; i++) strcat(many, "HOME()\n");
    REFUSED(many, HIL_DBC_RC_EVENT_CODE_TOO_MANY_CHOICE, RC_MAX_CMDS * 7);
}

/* the helicopter's container: the first container tagged RC_TAG_HELI is h1,
 * whatever its index; c counts only the cell's */
static void test_heli_container(void)
{
    static const rc_rcl_world_t w = {.n_containers = 3, .slot_count = {3, 3, 2},
                                     .tag = {RC_TAG_CELL, RC_TAG_CELL, RC_TAG_HELI}};
    rc_cmd_t c[RC_MAX_CMDS];
    rc_rcl_error_t e;
    const char *t = "MOVE(c1.s1, h1.s2)\nMOVE(H1, c2)";
    CHECK_EQ(rc_rcl_parse(t, strlen(t), &w, c, RC_MAX_CMDS, &e), 2);
    CHECK(c[0].dst.container == 3 && c[0].dst.slot == 2 && c[1].src.container == 3 && c[1].src.slot == 0);
    static const struct { const char *text; int code; size_t off; } bad[] = {
        {"MOVE(c1.s1, h2.s1)", HIL_DBC_RC_EVENT_CODE_UNKNOWN_CONTAINER_CHOICE, 12},
        {"MOVE(c3.s1, h1.s1)", HIL_DBC_RC_EVENT_CODE_UNKNOWN_CONTAINER_CHOICE, 5},
        {"MOVE(c1.s1, h1.s3)", HIL_DBC_RC_EVENT_CODE_UNKNOWN_SLOT_CHOICE, 15},
        {"MOVE(c1.s1, x1.s1)", HIL_DBC_RC_EVENT_CODE_SYNTAX_CHOICE, 12},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        int n = rc_rcl_parse(bad[i].text, strlen(bad[i].text), &w, c, RC_MAX_CMDS, &e);
        CHECK(n == -HAL_EINVAL && e.code == bad[i].code && e.offset == bad[i].off, "%s: code %d offset %zu",
              bad[i].text, e.code, e.offset);
    }
    /* the cell's world (no tags): h1 is no container */
    CHECK(parse("MOVE(c1.s1, h1.s1)", c, &e) == -HAL_EINVAL &&
          e.code == HIL_DBC_RC_EVENT_CODE_UNKNOWN_CONTAINER_CHOICE);
}

int main(void)
{
    test_accepts();
    test_heli_container();
    test_refuses();
    return check_summary("test_rc_rcl");
}
