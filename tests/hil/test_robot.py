"""The service robot end to end (plant + 8 joint_ctrl + robot_ctrl + the Python
host over the bus): a slot-to-slot MOVE, targets out of reach and near a
singularity refused before anything moves, bad RCL on both sides, the manual
step mode, determinism, and the slot table of C and Python. ``hil run
robot-move`` as a user runs it. The chain of MOVEs is marked ``slow``
(HIL_SLOW=1)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hil_bridge.vehicles.robot import cell as cell_mod
from hil_bridge.vehicles.robot import mission as rm
from hil_bridge.vehicles.robot.mission import (
    LOAD_POSITION_BOUND_MM,
    LOAD_TILT_BOUND_DEG,
    MOVETO_BOUND_MM,
)

pytestmark = [pytest.mark.hil, pytest.mark.timeout(300)]

REPO = Path(__file__).resolve().parents[2]
MISSIONS = REPO / "examples" / "robot"
#: joint travel (rad, m) below which "nothing moved" (the joints hold the start pose
#: against gravity within a milliradian)
STILL = 5e-3
JOINTS = ("q1", "q2", "q3", "q4", "q5", "q6", "px", "py")
#: a replay against the Cartesian run, per pose: Dmanip's and Dplatf's thresholds
#: (robot_ctrl's defaults, docs/robot.md) on the joints and axes; the grip point within
#: this (mm; 0.002 rad on J1..J3 at this path's lever arms could move it ~4 mm at
#: worst; measured: 0.12 mm, the joints 0.0002 rad)
MANIP_EPS_RAD = 0.002
PLATF_EPS_M = 0.001
REPLAY_GRIP_MM = 2.0


def robot_run(build_dir: Path, out: Path, *args: str, timeout: float = 280,
              ok: bool = True) -> dict:
    """``hil run robot-move ARGS --out OUT``; the summary."""
    env = {**os.environ, "HIL_BUILD_DIR": str(build_dir)}
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "run", "robot-move",
                        "--out", str(out), "--quiet", *args],
                       capture_output=True, text=True, timeout=timeout, cwd=REPO, env=env)
    if ok:
        assert r.returncode == 0, r.stderr
    return json.loads((out / "summary.json").read_text())


def events(s: dict, kind: str) -> list[dict]:
    return [e for e in s["host"]["events"] if e["event"] == kind]


def test_slot_to_slot_move_puts_the_load_in_the_slot(bin_path, build_dir, run_base, tmp_path):
    bin_path("robot_ctrl")
    s = robot_run(build_dir, tmp_path, "--mission", str(MISSIONS / "slot_to_slot.rcl"),
                  "--base", run_base)
    assert s["outcome"] == "success", s["outcome_reason"]
    assert s["target_slot"] == "c2.s3"
    assert s["load_position_error_mm"] < LOAD_POSITION_BOUND_MM
    assert s["load_tilt_deg"] < LOAD_TILT_BOUND_DEG
    assert s["ended_by"] == "job_done" and s["deadline_misses"] == 0
    # the eight steps of Table 1, in order, each ended on its criterion
    st = s["steps"]
    assert [x["step"] for x in st] == list(range(8))
    assert all(x["done_s"] is not None and x["duration_s"] >= 0 for x in st)
    assert all(a["done_s"] <= b["start_s"] + 0.2 for a, b in zip(st, st[1:], strict=False))
    assert len(events(s, "mission_done")) == 1 and s["grabbed"]
    for key in ("robot3d", "timeline"):
        png = Path(s["outputs"][key])
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20000
    head = (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(",")
    for col in ("t_s", "q1", "q6", "px", "py", "load_x", "load_qw", "grab", "gap_mm"):
        assert col in head


@pytest.mark.parametrize("name,outcome,code", [
    ("unreachable", "unreachable", "out_of_reach"),
    ("near_singular", "singular", "singular"),
])
def test_bad_target_refused_before_anything_moves(bin_path, build_dir, run_base, tmp_path,
                                                  name, outcome, code):
    """The firmware's inverse geometry refuses the target when the mission arrives:
    an RC_EVENT with the code, the outcome says it, no joint and no axis moved."""
    bin_path("robot_ctrl")
    s = robot_run(build_dir, tmp_path, "--mission", str(MISSIONS / f"{name}.rcl"),
                  "--base", run_base, "--no-plots")
    assert s["outcome"] == outcome, s["outcome_reason"]
    assert s["firmware_error"]["code"] == code
    assert s["max_joint_travel"] < STILL
    assert not events(s, "step_start") or s["firmware_error"]["event"] == "rejected"
    assert s["sim_time_s"] < 5.0


def test_bad_rcl_past_the_host_check_is_rejected_by_the_firmware(bin_path, build_dir,
                                                                  run_base, tmp_path):
    """--unchecked sends the text as written: the firmware rejects the whole text with
    a code and the byte offset, nothing moves."""
    bin_path("robot_ctrl")
    bad = tmp_path / "bad.rcl"
    bad.write_text("MOVE(c1.s1, c2.s3)\nMOVE(c2.s3 c1.s2)\n")
    s = robot_run(build_dir, tmp_path / "out", "--mission", str(bad), "--unchecked",
                  "--base", run_base, "--no-plots")
    rej = events(s, "rejected")
    assert len(rej) == 1 and rej[0]["code"] == "syntax"
    assert 19 <= rej[0]["detail"] <= 36  # on the second line
    assert not events(s, "step_start") and s["max_joint_travel"] < STILL


def test_bad_rcl_is_one_line_exit_2_before_anything_runs(build_dir, tmp_path):
    bad = tmp_path / "bad.rcl"
    bad.write_text("MOVE(c1.s1, c2.s3)\nMOVETO(1, 2, 3)\n")
    env = {**os.environ, "HIL_BUILD_DIR": str(build_dir)}
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "run", "robot-move",
                        "--mission", str(bad), "--out", str(tmp_path / "out")],
                       capture_output=True, text=True, timeout=60, cwd=REPO, env=env)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{bad}:2:7: MOVETO takes 6 numbers" in lines[0]
    assert not (tmp_path / "out" / "logs").exists()


def test_a_plan_typed_in_is_checked_the_same_way(build_dir, tmp_path):
    """--mission -: the plan from stdin (kept as OUT/mission.rcl), one line, exit 2."""
    env = {**os.environ, "HIL_BUILD_DIR": str(build_dir)}
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "run", "robot-move",
                        "--mission", "-", "--out", str(tmp_path)], input="HOME()\nMOVE(c1)\n",
                       capture_output=True, text=True, timeout=60, cwd=REPO, env=env)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and f"{tmp_path / 'mission.rcl'}:2:5: MOVE takes 2 ends" in lines[0]
    assert (tmp_path / "mission.rcl").read_text() == "HOME()\nMOVE(c1)\n"


def test_same_mission_twice_gives_byte_identical_bus_logs(bin_path, build_dir, tmp_path):
    """Lockstep: the same mission (cut at 3 s, mid-move) gives the same bus log twice."""
    bin_path("robot_ctrl")
    logs = []
    for i in range(2):
        out = tmp_path / f"run{i}"
        robot_run(build_dir, out, "--mission", str(MISSIONS / "slot_to_slot.rcl"),
                  "--set", "duration_s=3", "--no-plots")
        logs.append((out / "bus.log").read_bytes())
    assert len(logs[0]) > 10000 and logs[0] == logs[1]


def test_manual_steps_wait_for_the_operator(bin_path, build_dir, run_base, tmp_path):
    """--step manual: every step starts only after wait_operator and the operator's
    RC_OPERATOR next-step (here the host's automatic operator)."""
    bin_path("robot_ctrl")
    s = robot_run(build_dir, tmp_path, "--mission", str(MISSIONS / "slot_to_slot.rcl"),
                  "--step", "manual", "--operator", "auto", "--no-plots", "--base", run_base)
    assert s["outcome"] == "success", s["outcome_reason"]
    waits = events(s, "wait_operator")
    starts = events(s, "step_start")
    assert len(waits) >= 7 and s["host"]["operator_sent"] >= 7
    # each step after the first began no earlier than 0.2 s (the operator) after its wait
    for w, st in zip(waits, starts[1:], strict=False):
        assert st["t_s"] >= w["t_s"] + 0.19


def test_python_slot_table_equals_robot_ctrl(bin_path):
    """The slot formula is written once per language: C (robot_ctrl --print-slots) and
    Python (hil_bridge.vehicles.robot.cell) give the same table."""
    exe = bin_path("robot_ctrl")
    r = subprocess.run([str(exe), "--params", str(cell_mod.PARAMS), "--print-slots"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].split() == ["container", "slot", "x_m", "y_m", "z_m"]
    rows = [ln.split() for ln in lines[1:] if ln.strip()]
    cell = cell_mod.load()
    want = cell.slots()
    assert len(rows) == len(want)
    for row, (c, k, centre) in zip(rows, want, strict=True):
        assert f"c{row[0]}.s{row[1]}" == f"{c}.s{k}"
        # single precision in the firmware (its board has an FPU)
        assert [float(v) for v in row[2:5]] == pytest.approx(centre, abs=2e-6)


@pytest.fixture(scope="module")
def square_path(build_dir, tmp_path_factory) -> tuple[Path, dict]:
    """``hil run robot-move --path examples/robot/square.path``, once for the module: its
    output directory and summary."""
    out = tmp_path_factory.mktemp("square_path")
    return out, robot_run(build_dir, out, "--path", str(MISSIONS / "square.path"),
                          "--no-plots")


def test_cartesian_moves_and_path_reach_their_poses(bin_path, build_dir, run_base, tmp_path,
                                                    square_path):
    """MOVETOs (the firmware's inverse geometry, checked against the plant's grip point)
    and a Cartesian path file: every pose reached within the bound, the path's joint
    trajectory saved."""
    bin_path("robot_ctrl")
    s = robot_run(build_dir, tmp_path / "c", "--mission", str(MISSIONS / "cartesian.rcl"),
                  "--base", run_base, "--no-plots")
    assert s["outcome"] == "success", s["outcome_reason"]
    assert len(s["moveto_errors_mm"]) == 2
    assert max(s["moveto_errors_mm"]) < MOVETO_BOUND_MM
    out, s = square_path
    assert s["outcome"] == "success", s["outcome_reason"]
    assert s["path_poses"] == s["path_poses_reached"] == 5
    rows = (out / "joint_path.csv").read_text().splitlines()
    assert rows[0].startswith("pose,t_path_s,t_s,x,y,z,roll,pitch,yaw,q1,") and len(rows) == 6
    assert max(s["moveto_errors_mm"]) < MOVETO_BOUND_MM


def _reached(out: Path) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per pose reached (its step_done): the joints and axes (q1..q6 rad, px, py m) and
    the grip point (m) in the run's trajectory.csv."""
    s = json.loads((out / "summary.json").read_text())
    tr = rm.read_trajectory(out / "trajectory.csv")
    res = []
    for st in s["steps"]:
        k = min(int(np.searchsorted(tr["t_s"], st["done_s"])), len(tr["t_s"]) - 1)
        res.append((np.array([tr[c][k] for c in JOINTS]),
                    np.array([tr[c][k] for c in ("grip_x", "grip_y", "grip_z")])))
    return res


def test_replayed_joint_trajectory_reaches_the_cartesian_poses(bin_path, build_dir,
                                                               square_path, tmp_path):
    """--replay OUT/joint_path.csv (one MOVEJ per row) reaches the poses the Cartesian
    run reached: per pose every arm joint within Dmanip's threshold (manip_eps 0.002 rad)
    and each platform axis within Dplatf's (platf_eps 1 mm) of the Cartesian run's (both
    runs stop within those of the same angles), the grip point within REPLAY_GRIP_MM;
    and the replay is deterministic (two replays: byte-identical bus logs and joint
    trajectories)."""
    bin_path("robot_ctrl")
    cart_dir, _ = square_path
    runs = []
    for i in range(2):
        out = tmp_path / f"replay{i}"
        s = robot_run(build_dir, out, "--replay", str(cart_dir / "joint_path.csv"),
                      "--no-plots")
        assert s["outcome"] == "success", s["outcome_reason"]
        assert s["path_poses"] == s["path_poses_reached"] == 5
        assert max(s["replay_errors_mm"]) < MOVETO_BOUND_MM
        assert [x["step"] for x in s["steps"]] == [5] * 5
        runs.append(out)
    cart, rep = _reached(cart_dir), _reached(runs[0])
    assert len(cart) == len(rep) == 5
    for (q_c, g_c), (q_r, g_r) in zip(cart, rep, strict=True):
        assert np.abs(q_r[:6] - q_c[:6]).max() < MANIP_EPS_RAD
        assert np.abs(q_r[6:] - q_c[6:]).max() < PLATF_EPS_M
        assert np.linalg.norm(g_r - g_c) * 1e3 < REPLAY_GRIP_MM
    a, b = runs
    assert (a / "bus.log").read_bytes() == (b / "bus.log").read_bytes()
    assert (a / "joint_path.csv").read_bytes() == (b / "joint_path.csv").read_bytes()


def test_movej_beyond_a_joints_travel_is_refused_by_the_firmware(bin_path, build_dir,
                                                                 run_base, tmp_path):
    """Past the host check (--unchecked) robot_ctrl itself refuses a MOVEJ outside a
    joint's travel when the mission arrives: joint_limit with the joint, nothing moves."""
    bin_path("robot_ctrl")
    bad = tmp_path / "bad.rcl"
    bad.write_text("MOVEJ(10, -20, -70, 0, -80, 0, 0.2, 0)\nMOVEJ(0, -15, -75, 0, -105, 0, 0, 0)\n")
    s = robot_run(build_dir, tmp_path / "out", "--mission", str(bad), "--unchecked",
                  "--base", run_base, "--no-plots")
    err = s["firmware_error"]
    assert err["event"] == "error" and err["code"] == "joint_limit", err
    assert err["move"] == 1 and err["detail"] == 5
    assert s["outcome"] == "unreachable"
    assert not events(s, "step_start") and s["max_joint_travel"] < STILL


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("HIL_SLOW") != "1", reason="long mission: HIL_SLOW=1")
def test_chain_of_moves(bin_path, build_dir, run_base, tmp_path):
    """c1.s1 -> c2.s3 -> c1.s2, then HOME: the load ends in c1.s2."""
    bin_path("robot_ctrl")
    s = robot_run(build_dir, tmp_path, "--mission", str(MISSIONS / "chain.rcl"),
                  "--base", run_base, timeout=900)
    assert s["outcome"] == "success", s["outcome_reason"]
    assert s["target_slot"] == "c1.s2"
    assert s["load_position_error_mm"] < LOAD_POSITION_BOUND_MM
    assert [x["move"] for x in s["steps"] if x["step"] == 0] == [0, 1]
    assert len([e for e in s["host"]["events"] if e["event"] == "move_done"]) == 3
