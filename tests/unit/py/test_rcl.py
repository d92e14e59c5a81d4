"""RCL on the host (hil_bridge.vehicles.robot.rcl): the grammar, one error line
FILE:LINE:COL, the load followed from slot to slot; the cell's slot formula."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from hil_bridge.errors import ConfigError
from hil_bridge.vehicles.robot import cell as cell_mod
from hil_bridge.vehicles.robot import rcl

REPO = Path(__file__).resolve().parents[3]

PARAMS = """\
[platform]
base_z = 0.6 m  # source: test
x_min = -2 m  # source: test
x_max = 2 m  # source: test
y_min = -2 m  # source: test
y_max = 2 m  # source: test
[load]
size = 0.1 m  # source: test
start_container = c1 -  # source: test
start_slot = 1 -  # source: test
[container1]
x = 1.0 m  # source: test
y = 0.5 m  # source: test
yaw = 0 deg  # source: test
size_x = 0.6 m  # source: test
size_y = 0.3 m  # source: test
size_z = 0.2 m  # source: test
wall = 0.01 m  # source: test
floor_z = 0.4 m  # source: test
slot_count = 3 -  # source: test
slot_s = 0.15 m  # source: test
slot_d = 0.1 m  # source: test
park_x = 1.0 m  # source: test
park_y = 0 m  # source: test
[container2]
x = -1.0 m  # source: test
y = 0.5 m  # source: test
yaw = 90 deg  # source: test
size_x = 0.6 m  # source: test
size_y = 0.3 m  # source: test
size_z = 0.2 m  # source: test
wall = 0.01 m  # source: test
floor_z = 0.3 m  # source: test
slot_count = 4 -  # source: test
slot_s = 0.12 m  # source: test
slot_d = 0.08 m  # source: test
park_x = -1.0 m  # source: test
park_y = 0 m  # source: test
""" + "".join(f"[joint{i}]\nq_min = -{100 + i} deg  # source: test\n"
              f"q_max = {2.0 + i / 10} rad  # source: test\n" for i in range(1, 7))


@pytest.fixture
def cell(tmp_path: Path) -> cell_mod.Cell:
    p = tmp_path / "cell.params"
    p.write_text(PARAMS)
    return cell_mod.load(p)


def test_slot_formula(cell):
    c2 = cell.container("c2")
    assert c2 is not None and c2.slot_count == 4
    x, y, z = c2.slot_centre(3)  # ref + Rz(90 deg) (0.08 + 2 * 0.12, 0, 0)
    assert (x, y, z) == pytest.approx((-1.0, 0.5 + 0.32, 0.3))
    assert cell.load_rest("c1", 2) == pytest.approx((1.25, 0.5, 0.45))
    gx, gy, gz, gyaw = cell.grip_target("c2", 1)
    assert (gx, gy, gz) == pytest.approx((-1.0, 0.58, 0.4)) and gyaw == pytest.approx(math.pi / 2)
    assert len(cell.slots()) == 7


def test_parse_resolves_ends_and_follows_the_load(cell):
    m = rcl.parse_rcl("# a comment\nmove(c1, c2)  # first free of c2\n"
                      "MOVE(c2.s1, c1.s3)\nMOVETO(0.5, -0.2, 0.9, 0, 180, 45)\nHOME()\n",
                      cell, "m.rcl")
    kinds = [c.kind for c in m.commands]
    assert kinds == ["MOVE", "MOVE", "MOVETO", "HOME"]
    assert m.commands[0].src_slot == ("c1", 1) and m.commands[0].dst_slot == ("c2", 1)
    assert m.commands[1].dst_slot == ("c1", 3) and m.final_slot == ("c1", 3)
    assert m.commands[2].pose == (0.5, -0.2, 0.9, 0.0, 180.0, 45.0)
    assert m.commands[0].line == 2 and m.commands[0].offset == len("# a comment\n")
    # a container as the target: its first free slot (the source's own slot is not free)
    m = rcl.parse_rcl("MOVE(c1.s1, c1)\n", cell)
    assert m.final_slot == ("c1", 2)


@pytest.mark.parametrize("text, where, words", [
    ("MOVE(c1.s1, c3.s1)\n", "m.rcl:1:13:", "unknown container 'c3'"),
    ("MOVE(c1.s1, c2.s5)\n", "m.rcl:1:13:", "unknown slot 'c2.s5'"),
    ("\n  MOVE(c1.s2, c2.s1)\n", "m.rcl:2:8:", "slot c1.s2 is empty"),
    ("MOVE(c2, c1.s2)\n", "m.rcl:1:6:", "container c2 holds no load"),
    ("MOVE(c1.s1, c1.s1)\n", "m.rcl:1:13:", "same slot"),
    ("MOVE(c1.s1)\n", "m.rcl:1:5:", "MOVE takes 2 ends"),
    ("MOVETO(1, 2, x, 0, 0, 0)\n", "m.rcl:1:14:", "'x' is not a plain decimal"),
    ("MOVETO(1, 2, 3)\n", "m.rcl:1:7:", "MOVETO takes 6 numbers"),
    ("HOME(1)\n", "m.rcl:1:6:", "HOME takes no argument"),
    ("FLY(1)\n", "m.rcl:1:1:", "unknown command 'FLY'"),
    ("HOME() HOME()\n", "m.rcl:1:8:", "one command per line"),
    ("MOVE(c1.s1, c2.s1\n", "m.rcl:1:18:", "missing ')'"),
    ("HOME\n", "m.rcl:1:5:", "want '('"),
    ("# nothing\n\n", "m.rcl:1:1:", "no RCL command"),
    ("HOME()\n" * 600, "m.rcl:1:1:", "more than one mission may have"),
])
def test_bad_input_is_one_error_naming_line_and_column(cell, text, where, words):
    with pytest.raises(ConfigError) as ei:
        rcl.parse_rcl(text, cell, "m.rcl")
    msg = str(ei.value)
    assert msg.startswith(where) and words in msg and "\n" not in msg


def test_line_col_of_a_byte_offset():
    text = "HOME()\n  MOVE(c1.s1, c2.s1)\n"
    assert rcl.line_col(text, 0) == (1, 1)
    assert rcl.line_col(text, 9) == (2, 3)


def test_examples_parse_against_the_cell_of_the_repository():
    if not cell_mod.PARAMS.is_file():
        pytest.skip("no plant/params/service_robot.params yet")
    cell = cell_mod.load()
    for name in ("slot_to_slot", "chain", "cartesian", "unreachable", "near_singular"):
        m = rcl.load_mission(REPO / "examples" / "robot" / f"{name}.rcl", cell)
        assert m.commands


def test_cartesian_path_becomes_movetos_and_bad_rows_name_the_row(cell, tmp_path):
    from hil_bridge.vehicles.robot import path as cpath

    p = tmp_path / "p.path"
    p.write_text("# a path\nt_s,x,y,z,roll,pitch,yaw\n0,0.5,0,0.9,180,0,0\n"
                 "1.5,0.6,0.1,0.9,180,0,30\n")
    m, poses = cpath.to_mission(p, cell)
    assert [c.kind for c in m.commands] == ["MOVETO", "MOVETO"]
    assert m.commands[1].pose == (0.6, 0.1, 0.9, 180.0, 0.0, 30.0) and poses[1][0] == 1.5
    for body, where, words in (
            ("t,x\n", "p.path:1:1:", "want the header"),
            ("t_s,x,y,z,roll,pitch,yaw\n0,1,2,3,4,5\n", "p.path:2:1:", "want 7 values"),
            ("t_s,x,y,z,roll,pitch,yaw\n0,1,2,z,4,5,6\n", "p.path:2:7:", "z 'z' is not"),
            ("t_s,x,y,z,roll,pitch,yaw\n1,1,2,3,4,5,6\n1,1,2,3,4,5,6\n", "p.path:3:1:",
             "not after"),
    ):
        p.write_text(body)
        with pytest.raises(ConfigError) as ei:
            cpath.to_mission(p, cell)
        assert str(ei.value).startswith(str(tmp_path / where)) and words in str(ei.value)


def test_joint_trajectory_of_a_path():
    import numpy as np

    from hil_bridge.vehicles.robot import path as cpath

    t = np.linspace(0, 2, 201)
    tr = {"t_s": t, **{f"q{j}": t * j for j in range(1, 7)}, "px": t * 0, "py": t * 0}
    evs = [{"event": "step_done", "move": 0, "t_s": 0.5}, {"event": "step_done", "move": 1,
                                                             "t_s": 1.5}]
    rows = cpath.joint_trajectory(tr, evs, [(0, 1, 2, 3, 4, 5, 6), (1, 1, 2, 3, 4, 5, 6)])
    assert [r[0] for r in rows] == [1, 2] and rows[1][2] == 1.5
    assert rows[1][9] == pytest.approx(1.5) and rows[1][14] == pytest.approx(9.0)


def test_limits_are_the_firmwares(cell, tmp_path):
    """One definition: rc_rcl.h's RC_MAX_CMDS, RC_RCL_XYZ_MAX_M, RC_RCL_ANGLE_MAX_DEG."""
    text = rcl.FIRMWARE_RCL_H.read_text()
    assert f"#define RC_MAX_CMDS {int(rcl.LIMITS['max_commands'])}" in text
    with pytest.raises(ConfigError, match=r"m.rcl:1:11: MOVETO: 101 outside -100..100"):
        rcl.parse_rcl("MOVETO(0, 101, 1, 0, 0, 0)\n", cell, "m.rcl")
    with pytest.raises(ConfigError, match=r"m.rcl:1:23: MOVETO: -361 outside"):
        rcl.parse_rcl("MOVETO(0, 1, 1, 0, 0, -361)\n", cell, "m.rcl")
    with pytest.raises(ConfigError, match=r"m.rcl:33:1: more than 32 commands"):
        rcl.parse_rcl("HOME()\n" * 33, cell, "m.rcl")
    h = tmp_path / "rc_rcl.h"
    h.write_text("#define RC_MAX_CMDS 32\n")
    with pytest.raises(ConfigError, match=r"no #define RC_RCL_XYZ_MAX_M"):
        rcl.firmware_limits(h)


def test_movej_is_checked_as_the_firmware_checks_it(cell):
    """MOVEJ(q1..q6 deg, px, py m): eight plain decimals, the firmware's ranges, and (as
    robot_ctrl does before anything moves) every joint's travel and the platform's."""
    assert cell.q_min[0] == pytest.approx(math.radians(-101)) and cell.q_max[5] == 2.6
    m = rcl.parse_rcl("HOME()\nmovej(10, -20, -70.5, 0, -80, 30, 0.25, -0.5)  # j\n",
                      cell, "m.rcl")
    c = m.commands[1]
    assert c.kind == "MOVEJ" and c.offset == 7 and c.line == 2
    assert c.joints == (10.0, -20.0, -70.5, 0.0, -80.0, 30.0, 0.25, -0.5)
    assert c.expect_pose is None and m.final_slot is None
    assert "RC_RCL_PLATF_MAX_M" in rcl.FIRMWARE_RCL_H.read_text() and \
        rcl.LIMITS["platf_max_m"] == 100
    for text, where, words in (
            ("MOVEJ(1, 2, 3, 4, 5, 6, 7)", "m.rcl:1:6:", "MOVEJ takes 8 numbers"),
            ("MOVEJ(1, 2, 3, 4, 5, x, 0, 0)", "m.rcl:1:22:", "q6 'x' is not a plain"),
            ("MOVEJ(1, 2, 3, 4, 5, 6, 0, 1e2)", "m.rcl:1:28:", "py '1e2' is not a plain"),
            ("MOVEJ(1, 2, 3, 4, 5, 361, 0, 0)", "m.rcl:1:22:", "q6 361 outside -360..360"),
            ("MOVEJ(1, 2, 3, 4, 5, 6, 101, 0)", "m.rcl:1:25:", "px 101 outside -100..100"),
            ("MOVEJ(1, -102.5, 3, 4, 5, 6, 0, 0)", "m.rcl:1:10:",
             "q2 -102.5 deg outside joint 2's travel -102.00..126.05 deg"),
            ("MOVEJ(1, 2, 3, 4, 5, 6, 0, 2.5)", "m.rcl:1:28:",
             "py 2.5 m outside the platform's travel -2..2 m"),
    ):
        with pytest.raises(ConfigError) as ei:
            rcl.parse_rcl(text + "\n", cell, "m.rcl")
        assert str(ei.value).startswith(where) and words in str(ei.value), str(ei.value)


def test_a_saved_joint_trajectory_becomes_movejs(cell, tmp_path):
    """--replay: joint_path.csv (as the path run writes it) -> one MOVEJ per row, q in
    degrees, each carrying the pose it was recorded at; a bad file names its line."""
    from hil_bridge.vehicles.robot import path as cpath

    rows = [[1, 0.0, 2.672, 0.5, -0.1, 0.85, 180.0, 0.0, 0.0,
             0.101273, -0.211875, -1.721484, -0.0, -1.20822, -1.040222, 0.0, 0.0],
            [2, 2.0, 3.842, 0.5, 0.1, 0.85, 180.0, 0.0, 0.0,
             0.496073, -0.211718, -1.721575, 0.0, -1.20822, -0.645584, 0.3, -0.25]]
    jp = cpath.write_joint_trajectory(rows, tmp_path / "joint_path.csv")
    assert cpath.load_joint_trajectory(jp) == [tuple(float(v) for v in r) for r in rows]
    m, poses = cpath.replay_mission(jp, cell)
    assert [c.kind for c in m.commands] == ["MOVEJ", "MOVEJ"]
    got = m.commands[1].joints
    assert got is not None
    assert [math.radians(v) for v in got[:6]] == pytest.approx(rows[1][9:15], abs=1e-7)
    assert got[6:] == (0.3, -0.25)
    assert m.commands[1].expect_pose == (0.5, 0.1, 0.85, 180.0, 0.0, 0.0)
    assert poses == [(0.0, 0.5, -0.1, 0.85, 180.0, 0.0, 0.0),
                     (2.0, 0.5, 0.1, 0.85, 180.0, 0.0, 0.0)]
    head = ",".join(cpath.JOINT_COLUMNS)
    ok = ",".join(str(v) for v in rows[0])
    for body, where, words in (
            ("t_s,x\n", "joint_path.csv:1:1:", "want the header pose,t_path_s"),
            (f"{head}\n", "joint_path.csv:2:1:", "no pose"),
            (f"{head}\n{ok}\n1,2\n", "joint_path.csv:3:1:", "want 17 values (pose,t_path_s,"),
            (f"{head}\n{ok.replace('0.101273', 'nan')}\n", "joint_path.csv:2:",
             "q1 'nan' is not a number"),
            (f"{head}\n\n{ok}\n{ok.replace('-1.20822', '-2.5')}\n", "joint_path.csv:4:1:",
             "q5 -143.239449 deg outside joint 5's travel"),
    ):
        jp.write_text(body)
        with pytest.raises(ConfigError) as ei:
            cpath.replay_mission(jp, cell)
        assert str(ei.value).startswith(str(tmp_path / where)) and words in str(ei.value), \
            str(ei.value)


def test_replayed_movejs_are_measured_against_their_recorded_poses(cell):
    """analyse: replay_errors_mm per MOVEJ (the grip at its step_done against the pose the
    row was recorded at); success within MOVETO_BOUND_MM, else collision."""
    import dataclasses

    import numpy as np

    from hil_bridge.vehicles.robot import mission as rm

    m = rcl.parse_rcl("MOVEJ(0, 0, 0, 0, 0, 0, 0, 0)\nMOVEJ(1, 0, 0, 0, 0, 0, 0, 0)\n",
                      cell, "r")
    cmds = tuple(dataclasses.replace(c, expect_pose=(0.5, 0.0, 0.8 + i * 0.1, 180, 0, 0))
                 for i, c in enumerate(m.commands))
    m = rcl.Mission(m.path, m.text, cmds)
    t = np.linspace(0, 2, 201)
    z = np.where(t < 1.0, 0.8, 0.9 + 0.004)
    tr = {"t_s": t, "grip_x": t * 0 + 0.5, "grip_y": t * 0, "grip_z": z,
          **{k: t * 0 for k in ("load_x", "load_y", "load_z", "load_qx", "load_qy", "load_qz",
                                "grab", "px", "py", *(f"q{j}" for j in range(1, 7)))},
          "load_qw": t * 0 + 1}
    evs = [{"event": "accepted", "move": 2, "step": 0, "t_s": 0.0},
           {"event": "step_done", "move": 0, "step": 5, "t_s": 0.5},
           {"event": "step_done", "move": 1, "step": 5, "t_s": 1.5},
           {"event": "mission_done", "move": 1, "step": 5, "t_s": 1.5}]
    res = rm.analyse(tr, m, cell, {}, "job_done", evs)
    assert res["replay_errors_mm"] == [0.0, 4.0] and res["moveto_errors_mm"] == []
    assert res["outcome"] == "success", res["outcome_reason"]
    tr["grip_z"] = np.where(t < 1.0, 0.8, 0.95)
    res = rm.analyse(tr, m, cell, {}, "job_done", evs)
    assert res["outcome"] == "collision" and "replayed MOVEJ ended 50 mm" in res["outcome_reason"]
