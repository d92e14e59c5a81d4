"""run.mcap from a small made-up run folder (no processes): every channel has its
schema, the frames are decoded with their units, faults become events; and the
scene's arm chain is the plant's own forward kinematics (``arm_probe fk``)."""

from __future__ import annotations

import json
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from hil_bridge.vehicles.youbot.scene import PARAMS, chain_points
from hil_bridge.view import mcap_log, runview

_Q = ["q1_rad", "q2_rad", "q3_rad", "q4_rad", "q5_rad"]
_COLS = (["t_s", *_Q] + [f"qd{j}_rad_s" for j in range(1, 6)] + [f"i{j}_mA" for j in range(1, 6)]
         + [f"tau{j}_Nm" for j in range(1, 6)]
         + ["grip_x_m", "grip_y_m", "grip_z_m", "grip_qw", "grip_qx", "grip_qy", "grip_qz"])


def _run(d: Path) -> Path:
    d.mkdir()
    rows = []
    for k in range(5):
        q = np.array([0.1, 0.2, -0.3, 0.4, 0.5]) * k / 4
        g = chain_points(q)[-1]
        rows.append([k * 0.001, *q, *[0.0] * 15, *g, 1.0, 0.0, 0.0, 0.0])
    (d / "trajectory.csv").write_text(",".join(_COLS) + "\n" + "\n".join(
        ",".join(f"{v:.9f}" for v in r) for r in rows) + "\n")
    # PD_IN_J1 (0x101: set-point, mode) from the host, HEARTBEAT_J1 (0x701) from joint1
    (d / "bus.log").write_text("(0.001105) host 101#B030010001\n(0.002000) joint1 701#05\n")
    (d / "plant_summary.json").write_text(json.dumps(
        {"model": "youbot_arm", "tick_us": 1000, "bitrate_bps": 1000000, "stuffing": "worst"}))
    (d / "host_result.json").write_text(json.dumps({"move_tick": 1, "job_done_tick": 4,
                                                    "reached_tick": {"1": 3}}))
    (d / "faults_report.json").write_text(json.dumps(
        {"faults": [{"fault": 0, "class": "drop", "onset_tick": 2, "end_tick": 3,
                     "script_line": 4}], "detect_ms": 1.0, "detected_by": "heartbeat"}))
    return d


def test_mcap_of_a_made_up_run(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    d = _run(tmp_path / "run")
    path = mcap_log.write_run(d)
    with open(path, "rb") as f:
        r = make_reader(f, validate_crcs=True)
        got: dict[str, list] = {}
        for schema, ch, m in r.iter_messages(log_time_order=True):
            assert schema is not None and schema.encoding == "jsonschema"
            got.setdefault(ch.topic, []).append((m.log_time, json.loads(m.data), ch.metadata))
    assert [m[0] for m in got["/can/monitor/frames"]] == [1_105_000, 2_000_000]
    assert got["/can/monitor/frames"][0][1]["data"] == list(bytes.fromhex("B030010001"))
    pd = got["/can/decoded/PD_IN_J1"][0]
    units = runview.units("PD_IN_J1")
    assert set(pd[1]) == {"timestamp", "port", *units}
    assert pd[2] == {f"unit.{k}": u for k, u in units.items()}
    assert len(got["/plant/state"]) == 5 and got["/plant/state"][4][1]["q5_rad"] == 0.5
    texts = [(t, m["message"], m["level"]) for t, m, _ in got["/events"]]
    assert texts == [(1_000_000, "move command sent", 2),
                     (2_000_000, "fault drop (#0, script line 4) injected", 3),
                     (3_000_000, "joint 1: position reached", 2),
                     (3_000_000, "fault drop (#0, script line 4) ended", 2),
                     (3_000_000, "fault detected by heartbeat after 1.0 ms", 4),
                     (4_000_000, "job done", 2)]
    tf = got["/tf"][-1][1]["transforms"]
    assert [x["child_frame_id"] for x in tf] == [*(f"link{i}" for i in range(1, 6)), "gripper"]


def test_bus_load_uses_the_plants_bit_model() -> None:
    """135 bits for a standard 8-byte frame, 160 extended, 111 nominal
    (docs/plant.md "Bit-time model")."""
    assert runview.frame_bits(8, False) == 135
    assert runview.frame_bits(8, True) == 160
    assert runview.frame_bits(8, False, "none") == 111


def test_arm_chain_is_the_plants_kinematics(bin_path: Callable[[str], Path]) -> None:
    """The scene's gripper point equals ``arm_probe fk`` (the plant's loader and model)
    at random poses."""
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(-1.5, 1.5, 5)
        out = subprocess.run([str(bin_path("arm_probe")), "--params", str(PARAMS), "fk", "--q",
                              ",".join(repr(float(x)) for x in q)], capture_output=True,
                             text=True, timeout=30, check=True).stdout
        assert chain_points(q)[-1] == pytest.approx(json.loads(out)["p_m"], abs=1e-9)
