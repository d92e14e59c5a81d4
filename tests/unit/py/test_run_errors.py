"""How a run names a participant that failed: the same line whichever of the two
ways the plant saw it go (``hil_bridge.run._collect``), so the user's message does
not depend on process start-up timing."""
from __future__ import annotations

from pathlib import Path

import pytest

from hil_bridge import run, scenario
from hil_bridge.errors import RunError

OWN = "joint_ctrl: error: unknown option '--jiont' (see --help)"


def _plan_and_children(tmp_path: Path, plant_line: str, plant_rc: int,
                       joint_rc: int) -> tuple[run.RunPlan, run.Child, list[run.Child]]:
    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / "plant.log").write_text(plant_line + "\n")
    (logs / "joint3.log").write_text(OWN + "\n")
    plant = run.Child("plant", "plant", ["plant"], logs / "plant.log", returncode=plant_rc,
                      ended_early=True)
    joint = run.Child("joint3", "node", ["joint_ctrl"], logs / "joint3.log",
                      returncode=joint_rc, ended_early=True)
    p = run.RunPlan(scenario=scenario.load("youbot-calibrate"), out_dir=tmp_path, base="t")
    return p, plant, [joint]


@pytest.mark.parametrize("plant_line", [
    # the node was gone before the plant opened its pidfd
    "plant: error: --watch-pid joint3=4242: No such process",
    # the node was still parsing its options when the plant watched it (a loaded machine)
    "plant: dead participant: node joint3 (port 1) pid 4242 exited at tick 0",
])
def test_node_that_fails_at_start_is_named_with_its_own_error(tmp_path: Path,
                                                              plant_line: str) -> None:
    p, plant, parts = _plan_and_children(tmp_path, plant_line, 3, 2)
    with pytest.raises(RunError) as e:
        run._collect(p, tmp_path, plant, parts, 0.1)
    assert str(e.value) == f"node joint3 exited 2: {OWN}; logs in {tmp_path / 'logs'}/ (joint3.log)"


def test_node_that_dies_mid_run_is_reported_by_the_plant_with_its_tick(tmp_path: Path) -> None:
    p, plant, parts = _plan_and_children(
        tmp_path, "plant: dead participant: node joint3 (port 1) pid 4242 exited at tick 812", 3, 2)
    with pytest.raises(RunError) as e:
        run._collect(p, tmp_path, plant, parts, 0.1)
    assert str(e.value).startswith(f"dead participant: node joint3 tick 812 (exited 2: {OWN})")
