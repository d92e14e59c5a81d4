"""The service robot's fault checks (``hil inject``, ``hil campaign``; docs/faults.md).

``robot_reject``: the first ``RC_EVENT`` rejected at or after the onset (a
spoofed text refused); ``robot_error``: the first ``RC_EVENT`` error (or a ``RC_STATUS`` in state
``error``) at or after the onset, named by its code (``check:dropped``,
``check:joint_fault``, ...); ``robot_stopped``: after detection the arm and
the platform come to rest (no joint farther than :data:`STILL_RAD` /
:data:`STILL_M` from where it ended, for at least :data:`STILL_HOLD_S`; the
time is when that began); ``mission``: the outcome is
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

#: "came to rest" after detection: no arm joint farther than this (rad) and no
#: platform axis farther than this (m) from where it ended, for at least STILL_HOLD_S
STILL_RAD = 0.01
STILL_M = 0.005
STILL_HOLD_S = 0.2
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
    """Whether arm and platform came to rest after detection, and when (s of sim time):
    from then on no arm joint is more than :data:`STILL_RAD` and no axis more than
    :data:`STILL_M` from where it ended, for at least :data:`STILL_HOLD_S`."""
    if ev.t_det_us is None:
        return None, None
    from pathlib import Path

    from hil_bridge import recorder

    path = Path(ev.rec.get("run_dir", ev.out_dir)) / "trajectory.csv"
    try:
        tr = recorder.read_trajectory(path, min_rows=2)
    except Exception:  # noqa: BLE001 - no trajectory: not measured
        return None, None
    t = tr["t_s"]
    after = t >= ev.t_det_us * 1e-6
    if not after.any() or t[-1] - ev.t_det_us * 1e-6 < STILL_HOLD_S:
        return None, None
    moving = np.zeros(len(t), dtype=bool)
    for col, tol in [(f"q{i}", STILL_RAD) for i in range(1, 7)] + [("px", STILL_M),
                                                                      ("py", STILL_M)]:
        moving |= np.abs(tr[col] - tr[col][-1]) > tol
    last = np.flatnonzero(moving & after)
    t_still = float(t[last[-1] + 1]) if last.size and last[-1] + 1 < len(t) else (
        float(t[after][0]) if not last.size else float(t[-1]))
    return bool(t[-1] - t_still >= STILL_HOLD_S), t_still


def limits(rec: dict[str, Any]) -> list[str]:
    """A collision the plant saw (the load pushed before it was grabbed, or tilted in
    its slot; from the mission's analysis), not the firmware stopping on a joint fault
    (that is its reaction to the fault); a dropped load is the outcome ``dropped``,
    which the detector ``robot_error:dropped`` is asked to see."""
    r = rec.get("robot") or {}
    if r.get("outcome") == "collision" and (r.get("firmware_error") or {}).get(
            "code") != "joint_fault":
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
