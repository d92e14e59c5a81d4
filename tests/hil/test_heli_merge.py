"""The merged helicopter model flies what the fully jointed one flies.

``merge_parts = 1`` (door and tail rotor as masses of the body, the tail's spin
as a gyroscopic torque) and ``merge_gimbal = 1`` (the tilt stages as one
universal joint) are the parameter file's defaults: 19 constraint rows instead
of 35 for ODE (docs/helicopter.md "Compute"). The same mission with both off must
end the same way and stay close along the whole trajectory. The bounds are about
twice the deviations measured when the merge was made (square: 0.056 m, 0.42 deg;
square in gusts with the load: 0.036 m, 0.75 deg): a merge that changed the
physics (the main rotor as an axisymmetric spinning mass precesses ~40 % more,
and the minute mission then fails to land) is far outside them.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.hil, pytest.mark.timeout(240)]

REPO = Path(__file__).resolve().parents[2]
JOINTED = ["--set", "plant.options.merge_parts=0", "--set", "plant.options.merge_gimbal=0"]
#: max |position difference| m, max |roll, pitch, yaw difference| deg, |max_deviation_m change| m
BOUNDS = (0.15, 1.5, 0.1)
SAME = ("outcome", "points_reached", "points_total", "landed", "hull_contact", "ended_by")


def _run(build_dir: Path, out: Path, base: str, *args: str) -> tuple[dict, list[dict]]:
    env = {**__import__("os").environ, "HIL_BUILD_DIR": str(build_dir)}
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "run", "heli-mission", "--out",
                        str(out), "--quiet", "--base", base, "--set", 'outputs.bus_log="none"',
                        "--set", "outputs.plots=false", *args],
                       capture_output=True, text=True, timeout=200, cwd=REPO, env=env)
    assert r.returncode == 0, r.stderr
    with open(out / "trajectory.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    return json.loads((out / "summary.json").read_text()), rows


def _deviation(a: list[dict], b: list[dict]) -> tuple[float, float]:
    """Max position (m) and attitude (deg, wrapped) difference over the common rows."""
    bt = {r["t_s"]: r for r in b}
    dp = da = 0.0
    for r in a:
        q = bt.get(r["t_s"])
        if q is None:
            continue
        dp = max(dp, math.dist([float(r[k]) for k in ("x_m", "y_m", "z_m")],
                               [float(q[k]) for k in ("x_m", "y_m", "z_m")]))
        for k in ("roll_rad", "pitch_rad", "yaw_rad"):
            d = (float(r[k]) - float(q[k]) + math.pi) % (2 * math.pi) - math.pi
            da = max(da, abs(math.degrees(d)))
    return dp, da


@pytest.mark.parametrize("extra", [
    pytest.param([], id="square"),
    pytest.param(["--wind", "gusts", "--load"], id="square-gusts-load"),
])
def test_merged_model_flies_like_the_jointed_one(bin_path, build_dir, run_base, tmp_path, extra):
    bin_path("flight_ctrl")
    args = ["--mission", "examples/square.fcl", *extra]
    sm, tm = _run(build_dir, tmp_path / "merged", run_base, *args)
    sj, tj = _run(build_dir, tmp_path / "jointed", run_base, *args, *JOINTED)
    assert sm["plant_options"].get("merge_parts") is None  # the defaults: the params file's
    assert sj["plant_options"]["merge_parts"] == 0 and sj["plant_options"]["merge_gimbal"] == 0
    assert {k: sm[k] for k in SAME} == {k: sj[k] for k in SAME}
    assert sm["outcome"] == "success"
    assert len(tm) == len(tj) > 5000  # the same run length, row for row
    dp, da = _deviation(tm, tj)
    assert 0 < dp < BOUNDS[0], f"position deviation {dp:.3f} m"
    assert da < BOUNDS[1], f"attitude deviation {da:.2f} deg"
    assert abs(sm["max_deviation_m"] - sj["max_deviation_m"]) < BOUNDS[2]
