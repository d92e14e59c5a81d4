"""The robot loads the helicopter, the helicopter flies with the load (plant model
``robot_heli``, eight joint_ctrl, robot_ctrl, flight_ctrl and the Python host on one
bus): ``hil run robot-heli`` as a user runs it. The cube goes from c1 into the
helicopter's slot h1.s2, the helicopter's load springs take it at rest, the FCL
mission flies and lands with it still on board; a failed robot mission sends no FCL;
bad input is one line and exit 2; the same scenario twice gives byte-identical bus
logs; [h1] floor_z is where the landed helicopter's load platform really is.
About a minute (two runs of the scenario, one cut at 25 s); the two whole runs
compared byte for byte and the magnet taking the cube back from the springs are
``slow`` (HIL_SLOW=1)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hil_bridge import params, proto, recorder
from hil_bridge.vehicles.robot.mission import LOAD_POSITION_BOUND_MM
from hil_bridge.vehicles.robot_heli.mission import ON_BOARD_MM

pytestmark = [pytest.mark.hil, pytest.mark.timeout(300)]

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "examples" / "robot-heli.toml"
PARAMS = REPO / "plant" / "params" / "robot_heli.params"
#: [h1] floor_z against the load platform's height the run measures
FLOOR_TOLERANCE_M = 0.003


def run(build_dir: Path, out: Path, *args: str, ok: bool = True
        ) -> tuple[subprocess.CompletedProcess, dict | None]:
    env = {**os.environ, "HIL_BUILD_DIR": str(build_dir)}
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "run", str(SCENARIO),
                        "--out", str(out), "--quiet", *args],
                       capture_output=True, text=True, timeout=280, cwd=REPO, env=env)
    if ok:
        assert r.returncode == 0, r.stderr
    p = out / "summary.json"
    return r, json.loads(p.read_text()) if p.is_file() else None


@pytest.fixture(scope="module")
def full_run(bin_path, build_dir, tmp_path_factory) -> tuple[Path, dict]:
    """The scenario as written, once for the tests of this module."""
    bin_path("robot_ctrl")
    bin_path("flight_ctrl")
    out = tmp_path_factory.mktemp("robot_heli")
    _, s = run(build_dir, out)
    assert s is not None
    return out, s


def test_robot_loads_the_helicopter_which_flies_and_lands_with_it(full_run):
    tmp_path, s = full_run
    assert s is not None
    assert s["outcome"] == "success", s["outcome_reason"]
    # the robot: the eight Table 1 steps, the cube within the bound of h1.s2
    assert s["robot_outcome"] == "success" and s["target_slot"] == "h1.s2"
    assert [x["step"] for x in s["robot_steps"]] == list(range(8))
    assert s["load_position_error_mm"] < LOAD_POSITION_BOUND_MM
    # the handover: the springs took the cube in that slot before the FCL went out
    assert s["attach_slot"] == 2 and s["attached_at_flight_start"]
    assert s["attached_t_s"] < s["robot_end_t_s"] <= s["heli_start_t_s"]
    # the flight: every point, landed upright, the cube still on board
    assert s["flight_outcome"] == "success" and s["flight"]["landed"]
    assert s["max_altitude_m"] > 3.5
    assert s["attached_after_landing"] and s["load_drift_after_landing_mm"] < ON_BOARD_MM
    assert 0 < s["max_spring_stretch_in_flight_mm"] < 5
    assert s["ended_by"] == "job_done" and s["deadline_misses"] == 0
    for key in ("robot3d", "robot_heli"):
        png = Path(s["outputs"][key])
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20000
    # both vehicles' firmware on the one bus: RC_EVENT and FC_EVENT in the log
    ids = {f.id for f in recorder.read_frames(tmp_path / "bus.log", missing_ok=False)}
    assert {proto.frame_id("RC_EVENT"), proto.frame_id("FC_EVENT")} <= ids
    # hil view / run.mcap: the helicopter's parts and the cube, the cube's track
    from hil_bridge.view.scene import build_scene, load_trajectory

    sc = build_scene(tmp_path, load_trajectory(tmp_path))
    assert {"body", "main_rotor", "cube"} <= {b.id for b in sc.bodies}
    assert "cube_track" in {st.id for st in sc.statics} and sc.events
    # [h1] floor_z (robot_ctrl's) is the landed helicopter's load platform (the plant's)
    tr = recorder.read_trajectory(tmp_path / "trajectory.csv", min_rows=2)
    before = tr["t_s"] < s["heli_start_t_s"]
    heli = params.load(REPO / "plant" / "params" / "helicopter.params")
    floor = float(tr["z_m"][before][-1]) + heli.get("load_platform", "z", "m")
    assert abs(floor - params.load(PARAMS).get("h1", "floor_z", "m")) < FLOOR_TOLERANCE_M


def test_failed_robot_mission_sends_no_fcl(bin_path, build_dir, run_base, tmp_path):
    """The robot's mission refused (a target out of reach): the run ends, the helicopter
    never gets its mission and never leaves the ground."""
    bin_path("robot_ctrl")
    rcl = tmp_path / "far.rcl"
    rcl.write_text("MOVETO(0.5, 0, 2.5, 180, 0, 0)\n")
    _, s = run(build_dir, tmp_path / "out", "--base", run_base, "--rcl", str(rcl),
               "--no-plots")
    assert s is not None
    assert s["outcome"] == "robot_unreachable", s["outcome_reason"]
    assert s["heli_start_t_s"] is None and s["flight_outcome"] is None
    ids = {f.id for f in recorder.read_frames(tmp_path / "out" / "bus.log", missing_ok=False)}
    assert proto.frame_id("FCL_ISOTP_REQ") not in ids
    tr = recorder.read_trajectory(tmp_path / "out" / "trajectory.csv", min_rows=2)
    assert float(tr["z_m"].max() - tr["z_m"][0]) < 0.01


@pytest.mark.parametrize("name,text,flag,msg", [
    ("bad.rcl", "MOVE(c1.s1, h2.s1)\n", "--rcl", "unknown container 'h2'"),
    ("bad.fcl", "FLY-TO-POINT(0, 0)\n", "--fcl", "bad.fcl"),
])
def test_bad_mission_is_one_line_exit_2(build_dir, tmp_path, name, text, flag, msg):
    bad = tmp_path / name
    bad.write_text(text)
    r, _ = run(build_dir, tmp_path / "out", flag, str(bad), ok=False)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hil run: error:") and msg in lines[0], lines


def test_plant_refuses_a_combined_file_without_h1(bin_path, tmp_path):
    """The combined file's parts are read from beside it; a missing section is one line
    naming it, exit 2."""
    for part in ("service_robot.params", "helicopter.params"):
        (tmp_path / part).symlink_to(REPO / "plant" / "params" / part)
    text, keep = [], True
    for line in PARAMS.read_text().splitlines():
        if line.startswith("["):
            keep = line.strip() != "[h1]"
        if keep:
            text.append(line)
    bad = tmp_path / "rh.params"
    bad.write_text("\n".join(text) + "\n")
    r = subprocess.run([str(bin_path("plant")), "--model", "robot_heli", "--params", str(bad),
                        "--base", "udp_multicast:239.74.163.2?port=43113"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "h1.x" in lines[0], lines


def _lines_before(log: Path, t_s: float) -> list[str]:
    """The bus log's lines with a time stamp before t_s (candump ``(sec.usec)``)."""
    return [ln for ln in log.read_text().splitlines() if float(ln[1:ln.index(")")]) < t_s]


def test_same_scenario_twice_gives_byte_identical_bus_logs(full_run, build_dir, tmp_path):
    """Lockstep: the scenario again, cut at 25 s (the loading, the handover, the FCL
    and the take-off), logs the same frames at the same times as the whole run up to
    there (the two whole runs: ``slow``)."""
    out_full, _ = full_run
    cut = 25.0
    run(build_dir, tmp_path, "--set", f"duration_s={cut}", "--no-plots")
    again = _lines_before(tmp_path / "bus.log", cut - 0.1)
    assert len(again) > 10000 and again == _lines_before(out_full / "bus.log", cut - 0.1)


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("HIL_SLOW") != "1", reason="two whole runs: HIL_SLOW=1")
def test_whole_scenario_twice_gives_byte_identical_bus_logs(full_run, build_dir, tmp_path):
    out_full, _ = full_run
    run(build_dir, tmp_path, "--no-plots")
    assert (tmp_path / "bus.log").read_bytes() == (out_full / "bus.log").read_bytes()


@pytest.mark.slow
@pytest.mark.skipif(os.environ.get("HIL_SLOW") != "1", reason="two MOVEs and a flight: HIL_SLOW=1")
def test_the_magnet_takes_the_cube_back_from_the_springs(bin_path, build_dir, tmp_path):
    """MOVE into h1.s2, then out again into c2.s1: the springs attach, the magnet's
    grab detaches them, the cube ends in c2.s1 and the helicopter flies without it."""
    bin_path("robot_ctrl")
    rcl = tmp_path / "in_out.rcl"
    rcl.write_text("MOVE(c1.s1, h1.s2)\nMOVE(h1.s2, c2.s1)\n")
    _, s = run(build_dir, tmp_path / "out", "--rcl", str(rcl), "--no-plots")
    assert s is not None
    assert s["robot_outcome"] == "success" and s["target_slot"] == "c2.s1"
    assert s["attached_t_s"] is not None and s["attach_slot"] == 2
    assert not s["attached_at_flight_start"] and s["outcome"] == "not_loaded"


def test_python_slot_table_with_h1_equals_robot_ctrl(bin_path):
    """The combined file: robot_ctrl (rc_params.c) and the host (cell.py) read the same
    containers, h1 the third, with the same slots."""
    from hil_bridge.vehicles.robot import cell as cell_mod

    r = subprocess.run([str(bin_path("robot_ctrl")), "--params", str(PARAMS), "--print-slots"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    rows = [ln.split() for ln in r.stdout.splitlines()[1:] if ln.strip()]
    cell = cell_mod.load(PARAMS)
    assert [c.name for c in cell.containers] == ["c1", "c2", "h1"]
    want = cell.slots()
    assert len(rows) == len(want) and [row[0] for row in rows][-3:] == ["3"] * 3
    for row, (_, k, centre) in zip(rows, want, strict=True):
        assert int(row[1]) == k
        assert [float(v) for v in row[2:5]] == pytest.approx(centre, abs=2e-6)
