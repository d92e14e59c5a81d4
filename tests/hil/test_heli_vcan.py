"""The helicopter on real SocketCAN vcan (in the VM: ``hil vm``): a short hop
(plant, flight_ctrl, host on vcanN channels), ISO-TP mission over the kernel's CAN.
TCG is slow: the flight is 12 s of sim time."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import can
import pytest

pytestmark = [pytest.mark.vcan, pytest.mark.timeout(240)]

REPO = Path(__file__).resolve().parents[2]


def test_heli_hop_on_vcan(bin_path, build_dir, can_base, tmp_path):
    bin_path("flight_ctrl")
    out = tmp_path / "hop"
    mission = tmp_path / "hop.fcl"
    mission.write_text("FLY-TO-POINT(0, 0, 2.5, 2, 0.5)\nFLY-TO-POINT(2, 0, 2.5, 1, 0.5)\nLAND()\n")
    env = {**os.environ, "HIL_BUILD_DIR": str(build_dir)}
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "run", "heli-mission",
                        "--mission", str(mission), "--out", str(out), "--base", can_base,
                        "--set", "duration_s=14", "--set", "time.deadline_ms=5000", "--quiet",
                        "--no-plots"],
                       capture_output=True, text=True, timeout=220, cwd=REPO, env=env)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["transport"] == "socketcan"
    assert s["deadline_misses"] == 0
    assert s["outcome"] == "success", s["outcome_reason"]
    assert s["points_reached"] == 2 and s["landed"]
    ids = {m.arbitration_id for m in can.ASCReader(str(out / "bus.asc"))}
    assert {0x6A0, 0x6A8, 0x1A0, 0x2A0, 0x77F} <= ids
