"""The service robot's fault checks (``hil inject``, ``hil campaign``; docs/faults.md).

``robot_reject``: the first ``RC_EVENT`` rejected at or after the onset (a
spoofed text refused); ``robot_error``: the first ``RC_EVENT`` error (or a ``RC_STATUS`` in state
``error``) at or after the onset, named by its code (``check:dropped``,
``check:joint_fault``, ...); ``robot_stopped``: after detection the arm and
the platform stand still (no joint moves more than :data:`STILL_RAD` /
:data:`STILL_M` over the rest of the run); ``mission``: the outcome is
``success``; limits: a collision. The last
ones read the mission's analysis (:meth:`RobotKind.fault_evidence`).
A campaign row names the code: ``detect = "robot_error:dropped"``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hil_bridge.recorder import Frame
from hil_bridge.vehicles import Check, Evidence
from hil_bridge.vehicles.robot.mission import CODES, EVENT_ID, STATES, STATUS_ID, decode_event

#: "stands still" after detection: no arm joint moves more than this (rad), no
#: platform axis more than this (m), from 0.5 s after detection to the end
STILL_RAD = 0.01
STILL_M = 0.005
STILL_AFTER_S = 0.5
_ERROR_STATE = next(v for v, n in STATES.items() if n == "error")


def detect_robot_error(frames: list[Frame], onset_us: int, code: str = "") -> int | None:
    """First ``RC_EVENT`` error (with ``code`` when given) at/after onset; without a
    code also the first ``RC_STATUS`` in state ``error``."""
    for f in frames:
        if f.t_us < onset_us or not f.data:
            continue
        if f.id == EVENT_ID:
            e = decode_event(f.data)
            if e["event"] == "error" and (not code or e["code"] == code):
                return f.t_us
        elif f.id == STATUS_ID and not code and f.data[0] == _ERROR_STATE:
            return f.t_us
    return None


def detect_robot_reject(frames: list[Frame], onset_us: int, code: str = "") -> int | None:
    """First ``RC_EVENT`` rejected (with ``code`` when given) at/after onset: the
    firmware refused a text (a spoofed mission while one runs: ``busy``)."""
    for f in frames:
        if f.id == EVENT_ID and f.t_us >= onset_us and f.data:
            e = decode_event(f.data)
            if e["event"] == "rejected" and (not code or e["code"] == code):
                return f.t_us
    return None


def _stopped(ev: Evidence) -> tuple[bool | None, float | None]:
    if ev.t_det_us is None:
        return None, None
    from hil_bridge import recorder

    path = ev.out_dir / "trajectory.csv"
    if "run_dir" in ev.rec:
        from pathlib import Path

        path = Path(ev.rec["run_dir"]) / "trajectory.csv"
    try:
        tr = recorder.read_trajectory(path, min_rows=2)
    except Exception:  # noqa: BLE001 - no trajectory: not measured
        return None, None
    t0 = ev.t_det_us * 1e-6 + STILL_AFTER_S
    rows = tr["t_s"] >= t0
    if not rows.any():
        return None, None
    still = all(float(np.ptp(tr[f"q{i}"][rows])) <= STILL_RAD for i in range(1, 7)) and all(
        float(np.ptp(tr[a][rows])) <= STILL_M for a in ("px", "py"))
    return still, STILL_AFTER_S


def limits(rec: dict[str, Any]) -> list[str]:
    """A collision (from the mission's analysis); a dropped load is the outcome
    ``dropped``, which the detector ``robot_error:dropped`` is asked to see."""
    r = rec.get("robot") or {}
    if r.get("outcome") == "collision":
        return [f"collision: {r.get('outcome_reason')}"]
    return []


DETECTORS: dict[str, Check] = {
    "robot_error": Check(lambda ev: detect_robot_error(ev.frames, ev.onset_us, ev.arg),
                         "an RC_EVENT error (check:CODE: with that code) or RC_STATUS error",
                         args=tuple(n for n in CODES.values() if n != "none"),
                         needs_target=False),
    "robot_reject": Check(lambda ev: detect_robot_reject(ev.frames, ev.onset_us, ev.arg),
                          "an RC_EVENT rejected (check:CODE: with that code)",
                          args=tuple(n for n in CODES.values() if n != "none"),
                          needs_target=False),
}
SAFE_STATES: dict[str, Check] = {
    "robot_stopped": Check(_stopped, "arm and platform stand still after detection",
                           needs_target=False),
}
RECOVERIES: dict[str, Check] = {
    "mission": Check(lambda ev: (ev.rec.get("robot") or {}).get("outcome") == "success",
                     "the mission's outcome is success", needs_target=False),
}
