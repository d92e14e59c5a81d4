"""The service robot's host side of a mission run (``docs/robot.md``; the WITAS
paper's §3 in ``docs/references.md``).

* :func:`script_mission`: the lockstep host script (``hil run robot-move``):
  uploads the whole RCL text over ISO-TP (``RCL_ISOTP_REQ/RSP``, the shared
  :mod:`hil_bridge.isotp`), records every ``RC_EVENT`` and the last
  ``RC_STATUS``, answers ``wait_operator`` in ``--step manual`` (an automatic
  operator for tests, or the person at ``hil run``'s stdin, whose ``n`` the
  kind sends as ``RC_OPERATOR`` on the monitor channel), and ends the run when
  the job is over (:func:`job_over`);
* :func:`analyse`: the steps and their times, the load's final pose against
  the target slot (``load_position_error_mm``, ``load_tilt_deg``) and the
  outcome (:data:`OUTCOMES`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Generator
from pathlib import Path
from typing import Any

import can
import numpy as np

from hil_bridge import isotp, proto, recorder
from hil_bridge.vehicles.robot.cell import Cell
from hil_bridge.vehicles.robot.rcl import Mission, line_col

# ids, layouts and value tables from the DBC (hil_bridge.proto)
_EVENT_L = proto.layout("RC_EVENT")
_STATUS_L = proto.layout("RC_STATUS")
EVENT_ID = _EVENT_L.frame_id
STATUS_ID = _STATUS_L.frame_id
OPERATOR_ID = proto.frame_id("RC_OPERATOR")
ROBOT_HEARTBEAT_ID = proto.frame_id("HEARTBEAT_ROBOT")
GRIP_SENSE_ID = proto.frame_id("ROBOT_GRIP_SENSE")
GRIP_CMD_ID = proto.frame_id("ROBOT_GRIP_CMD")
#: the RCL upload channel (ISO-TP request / flow control)
ISOTP_REQ_ID, ISOTP_RSP_ID = isotp.ids("RCL")

EVENTS = proto.choices("RC_EVENT", "event")
CODES = proto.choices("RC_EVENT", "code")
STATES = proto.choices("RC_STATUS", "state")
OPERATOR = {n: v for v, n in proto.choices("RC_OPERATOR", "command").items()}
#: the WITAS paper's Table 1: what each step of a MOVE does
STEPS = ("origin, home, grab off", "platform to the source", "manipulator to the source slot",
         "grab on", "platform to the target, manipulator home",
         "manipulator to the target slot", "grab off", "platform to the origin, manipulator home")

OUTCOMES = ("success", "dropped", "unreachable", "singular", "timeout", "collision")
#: the firmware's reject / error codes -> the outcome they mean
CODE_OUTCOME = {"out_of_reach": "unreachable", "joint_limit": "unreachable",
                "platform_limit": "unreachable", "singular": "singular",
                "timeout": "timeout", "dropped": "dropped", "grip_fault": "dropped",
                "joint_fault": "collision"}

#: After ``mission_done`` (or a reject / an error) the host holds the run this long
#: (the load comes to rest; nothing moves after a reject) and then ends it
#: (host option ``settle_s``).
SETTLE_S = 0.5
#: ... and after an error (the firmware stopped mid-motion) this long: the axes brake
#: to rest, which the fault checks measure (host option ``error_settle_s``)
ERROR_SETTLE_S = 3.0
#: the host wakes this often (s; host option ``wake_s``)
WAKE_S = 0.1
#: ``--step manual`` with the automatic operator: it answers ``wait_operator`` after
#: this long (s of sim time; host option ``operator_delay_s``)
OPERATOR_DELAY_S = 0.2
#: ``--step manual`` with a person at stdin: while the firmware waits, the host paces
#: the run to the wall clock (each wake takes its sim period in wall time)
#: the host options the mission script reads (``host.options``; the kind refuses others)
MISSION_OPTIONS = frozenset({"text", "step", "operator", "operator_delay_s", "settle_s",
                             "error_settle_s", "wake_s"})

#: success: the load within this of the target slot's rest position and this upright
LOAD_POSITION_BOUND_MM = 15.0
LOAD_TILT_BOUND_DEG = 5.0
#: a MOVETO (a replayed MOVEJ: the pose it was recorded at) counts as reached when the
#: grip point is within this of its position
MOVETO_BOUND_MM = 10.0
#: the load moved this far before it was first grabbed: something hit it (collision)
COLLISION_PUSH_MM = 5.0


def decode_event(data: bytes) -> dict[str, Any]:
    """RC_EVENT payload (tools/dbc/hil.dbc) as a dict."""
    d = bytes(data) + bytes(max(0, _EVENT_L.st.size - len(data)))
    ev, code, step, move, seq, detail = _EVENT_L.unpack(d)
    return {"event": EVENTS.get(ev, str(ev)), "code": CODES.get(code, str(code)),
            "step": step, "move": move, "seq": seq, "detail": detail}


def decode_status(data: bytes) -> dict[str, Any]:
    """RC_STATUS payload as a dict (``flags`` bit0 grab on, bit1 Dplatf, bit2 Dmanip,
    bit3 Dgrab)."""
    d = bytes(data) + bytes(max(0, _STATUS_L.st.size - len(data)))
    state, step, move, flags, step_ms = _STATUS_L.unpack(d)
    return {"state": STATES.get(state, str(state)), "step": step, "move": move,
            "flags": flags, "step_ms": step_ms}


def operator_frame(command: str = "next_step") -> can.Message:
    """An ``RC_OPERATOR`` frame (``next_step`` or ``abort``)."""
    return can.Message(arbitration_id=OPERATOR_ID, is_extended_id=False,
                       data=bytes([OPERATOR[command]]))


def job_over(events: list[dict[str, Any]]) -> str | None:
    """``mission_done``, ``rejected`` (the mission's text, before any ``accepted``: a
    text refused later, e.g. a spoofed one while the mission runs, is not the
    mission's) or ``error`` when the firmware said so, else None."""
    accepted = False
    for e in events:
        if e["event"] == "accepted":
            accepted = True
        if e["event"] in ("mission_done", "error") or (e["event"] == "rejected"
                                                       and not accepted):
            return str(e["event"])
    return None


def script_mission(host: Any) -> Generator[int, None, dict[str, Any]]:
    """Host script: send ``options.text`` (RCL) over ISO-TP and follow the mission.

    Options: ``text`` (the mission as the firmware gets it), ``step`` (``auto`` or
    ``manual``: the firmware was started so), ``operator`` (manual: ``auto`` answers
    every ``wait_operator`` after ``operator_delay_s``; ``stdin``: a person does, the
    kind sends the frame; while the firmware waits the host paces the run to the wall
    clock), ``settle_s`` (:data:`SETTLE_S`), ``error_settle_s`` (:data:`ERROR_SETTLE_S`),
    ``wake_s`` (:data:`WAKE_S`).
    """
    o = host.options
    text = str(o.get("text", ""))
    manual = o.get("step", "auto") == "manual"
    operator = str(o.get("operator", "auto"))
    op_delay = float(o.get("operator_delay_s", OPERATOR_DELAY_S))
    settle_s = float(o.get("settle_s", SETTLE_S))
    error_settle_s = float(o.get("error_settle_s", ERROR_SETTLE_S))
    wake_s = float(o.get("wake_s", WAKE_S))
    tx = isotp.IsoTpSender(host.send, ISOTP_REQ_ID, ISOTP_RSP_ID)
    events: list[dict[str, Any]] = []
    state: dict[str, Any] = {"status": None, "waiting_since": None, "over_t_s": None,
                             "operator_sent": 0, "sent": False, "end_t_s": None}
    # the last RC_STATUS payload: decoded when read (once a wake), not per frame
    status_raw: list[bytes] = []

    def status() -> dict[str, Any] | None:
        if status_raw:
            state["status"] = decode_status(status_raw.pop())
            status_raw.clear()
        return state["status"]

    def on_frame(aid: int, ext: bool, data: bytes) -> None:
        if ext:
            return
        if aid == ISOTP_RSP_ID:
            tx.on_frame(can.Message(arbitration_id=aid, is_extended_id=False, data=data))
        elif aid == EVENT_ID:
            e = decode_event(data)
            e["t_s"] = round(host.t_s, 3)
            events.append(e)
            if e["event"] == "wait_operator" and state["waiting_since"] is None:
                state["waiting_since"] = host.t_s
        elif aid == STATUS_ID and len(data) >= _STATUS_L.length:
            status_raw.append(data)

    # raw frames: no Message for each of the joints' frames the port also carries
    host.raw_handlers.append(on_frame)
    period = max(1, int(round(wake_s / host.tick_s / host.period_ticks))) * host.period_ticks
    while True:
        t = host.t_s
        if not state["sent"] and text:
            tx.send_text(text)
            state["sent"] = True
        tx.step(host.tick)
        if manual and state["waiting_since"] is not None:
            if operator == "auto" and t - state["waiting_since"] >= op_delay:
                host.send(operator_frame())
                state["operator_sent"] += 1
                state["waiting_since"] = None
            elif operator == "stdin":
                time.sleep(period * host.tick_s)  # the person's time: pace to the wall clock
                st = status() or {}
                if st.get("state") != "waiting_operator" and t - state["waiting_since"] > 0.5:
                    state["waiting_since"] = None
        over = job_over(events)
        if over and state["over_t_s"] is None:
            state["over_t_s"] = t
        hold = error_settle_s if over == "error" else settle_s
        if state["over_t_s"] is not None and state["end_t_s"] is None \
                and t - state["over_t_s"] >= hold:
            state["end_t_s"] = round(t, 3)
            host.end_run()
        host.result.update({"events": events, "over": over, "over_t_s": state["over_t_s"],
                            "job_done_t_s": state["end_t_s"],
                            "last_status": status(), "isotp_aborted": tx.aborted,
                            "isotp_timed_out": len(tx.timed_out),
                            "operator_sent": state["operator_sent"], "step_mode":
                            "manual" if manual else "auto"})
        yield host.period_ticks if tx.busy else period


# ----------------------------------------------------------------------------- analysis


def read_trajectory(path: Path) -> dict[str, np.ndarray]:
    """The plant's trajectory CSV (``service_robot.c`` columns) as arrays."""
    return recorder.read_trajectory(path, min_rows=2)


def bus_events(bus_log: Path) -> list[dict[str, Any]] | None:
    """Every ``RC_EVENT`` of a run's bus log with its exact sim time (``t_s``: the end
    of its transmission), or None without a log. The host script sees them when it
    wakes (every 0.1 s); the analysis prefers these."""
    if not bus_log.is_file():
        return None
    out = []
    for f in recorder.read_frames(bus_log):
        if f.id == EVENT_ID and not f.extended and f.data:
            e = decode_event(f.data)
            e["t_s"] = round(f.t_us * 1e-6, 4)
            out.append(e)
    return out


def steps(events: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Every step the firmware ran: ``move``, ``step``, ``what``, ``start_s``,
    ``done_s`` (None: not finished), ``duration_s``; from ``step_start`` /
    ``step_done`` events."""
    out: list[dict[str, Any]] = []
    open_: dict[tuple[int, int], dict[str, Any]] = {}
    for e in events:
        key = (int(e["move"]), int(e["step"]))
        if e["event"] == "step_start":
            rec = {"move": key[0], "step": key[1],
                   "what": STEPS[key[1]] if key[1] < len(STEPS) else "?",
                   "start_s": e["t_s"], "done_s": None, "duration_s": None}
            out.append(rec)
            open_[key] = rec
        elif e["event"] == "step_done" and key in open_:
            rec = open_.pop(key)
            rec["done_s"] = e["t_s"]
            rec["duration_s"] = round(e["t_s"] - rec["start_s"], 3)
    return out


def tilt_deg(qw: np.ndarray, qx: np.ndarray, qy: np.ndarray, qz: np.ndarray) -> np.ndarray:
    """Angle between the load's z axis and the world's vertical (deg)."""
    n = np.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    n = np.where(n > 0, n, 1.0)
    zz = 1.0 - 2.0 * ((qx / n) ** 2 + (qy / n) ** 2)
    return np.degrees(np.arccos(np.clip(zz, -1.0, 1.0)))


def nearest_slot(cell: Cell, p: np.ndarray) -> tuple[str, int, float]:
    """The slot whose rest position is nearest to ``p``: (container, k, distance m)."""
    best = ("", 0, math.inf)
    for c, k, _ in cell.slots():
        d = float(np.linalg.norm(p - np.asarray(cell.load_rest(c, k))))
        if d < best[2]:
            best = (c, k, d)
    return best


def analyse(tr: dict[str, np.ndarray], mission: Mission, cell: Cell, host: dict[str, Any],
            ended: str | None = None, events: list[dict[str, Any]] | None = None
            ) -> dict[str, Any]:
    """The run's figures and outcome (:data:`OUTCOMES`); ``events`` the firmware's
    (:func:`bus_events`; None: the host's, as it saw them)."""
    events = list(host.get("events", [])) if events is None else events
    load = np.stack([tr["load_x"], tr["load_y"], tr["load_z"]], axis=1)
    tilt = tilt_deg(tr["load_qw"], tr["load_qx"], tr["load_qy"], tr["load_qz"])
    target = mission.final_slot
    res: dict[str, Any] = {"steps": steps(events), "events": len(events),
                           "target_slot": f"{target[0]}.s{target[1]}" if target else None,
                           "load_final_m": [round(float(v), 4) for v in load[-1]],
                           "load_tilt_deg": round(float(tilt[-1]), 2)}
    if target:
        rest = np.asarray(cell.load_rest(*target))
        res["load_position_error_mm"] = round(float(np.linalg.norm(load[-1] - rest)) * 1e3, 2)
    else:
        res["load_position_error_mm"] = None
    c, k, d = nearest_slot(cell, load[-1])
    res["load_nearest_slot"] = f"{c}.s{k}"
    res["load_nearest_slot_mm"] = round(d * 1e3, 2)
    joints = [f"q{i}" for i in range(1, 7) if f"q{i}" in tr] + [a for a in ("px", "py")
                                                                  if a in tr]
    moved = max((float(np.abs(tr[j] - tr[j][0]).max()) for j in joints), default=0.0)
    res["max_joint_travel"] = round(moved, 5)
    grab = tr.get("grab", np.zeros(len(load)))
    first = np.flatnonzero(grab > 0.5)
    before = load[: max(1, int(first[0]))] if first.size else load
    res["load_push_before_grab_mm"] = round(
        float(np.linalg.norm(before - load[0], axis=1).max()) * 1e3, 2)
    res["grabbed"] = bool(first.size)
    res["mission_done"] = any(e["event"] == "mission_done" for e in events)
    res["accepted"] = any(e["event"] == "accepted" for e in events)
    acc = next((i for i, e in enumerate(events) if e["event"] == "accepted"), len(events))
    res["texts_refused_while_running"] = sum(
        1 for i, e in enumerate(events) if e["event"] == "rejected" and i > acc)
    rej = [e for i, e in enumerate(events)
           if e["event"] == "error" or (e["event"] == "rejected" and i < acc)]
    res["firmware_error"] = ({"event": rej[0]["event"], "code": rej[0]["code"],
                              "move": rej[0]["move"], "step": rej[0]["step"],
                              "detail": rej[0]["detail"], "t_s": rej[0]["t_s"]}
                             if rej else None)
    if rej and rej[0]["event"] == "rejected" and rej[0]["code"] != "busy":
        # where in the text: the firmware's byte offset as the file's line and column
        line, col = line_col(mission.text, int(rej[0]["detail"]))
        res["firmware_error"]["at"] = f"{mission.path}:{line}:{col}"
    res["moveto_errors_mm"] = pose_errors_mm(tr, mission, events)
    if any(c.expect_pose is not None for c in mission.commands):
        res["replay_errors_mm"] = pose_errors_mm(tr, mission, events, "MOVEJ")
    if ended is not None:
        res["ended_by"] = ended
    res["outcome"], res["outcome_reason"] = classify(res, mission)
    return res


def pose_errors_mm(tr: dict[str, np.ndarray], mission: Mission,
                   events: list[dict[str, Any]], kind: str = "MOVETO") -> list[float | None]:
    """Per MOVETO (``kind`` MOVEJ: per MOVEJ of a replay, against the pose its joints
    were recorded at, ``expect_pose``): the grip point's distance (mm) from that
    position when the firmware reported it reached (its ``step_done``); None when it
    was not."""
    done = {int(e["move"]): float(e["t_s"]) for e in events if e["event"] == "step_done"}
    t = tr["t_s"]
    out: list[float | None] = []
    for i, c in enumerate(mission.commands):
        want = c.pose if kind == "MOVETO" else c.expect_pose
        if c.kind != kind or want is None:
            continue
        if i not in done or "grip_x" not in tr:
            out.append(None)
            continue
        k = min(int(np.searchsorted(t, done[i])), len(t) - 1)
        g = np.array([tr["grip_x"][k], tr["grip_y"][k], tr["grip_z"][k]])
        out.append(round(float(np.linalg.norm(g - np.asarray(want[:3]))) * 1e3, 2))
    return out


def classify(res: dict[str, Any], mission: Mission) -> tuple[str, str]:
    """One of :data:`OUTCOMES` and why."""
    err = res["firmware_error"]
    if err is not None:
        out = CODE_OUTCOME.get(err["code"])
        cmd = mission.commands[err["move"]] if err["move"] < len(mission.commands) else None
        what = f"command {err['move'] + 1}" + (f" {cmd.text!r} (line {cmd.line})"
                                                if cmd is not None else "")
        if err["event"] == "rejected":
            why = "the firmware rejected the text" + (f" at {err['at']}" if "at" in err else "")
        elif not res["steps"]:
            why = f"the firmware refused {what} before anything moved"
        else:
            why = f"the firmware stopped in step {err['step']} of {what}"
        if out is not None:
            return out, f"{why}: {err['code']}"
        if err["event"] == "rejected":
            return "unreachable", f"{why}: {err['code']}"
    if res["load_push_before_grab_mm"] > COLLISION_PUSH_MM:
        return ("collision", f"the load moved {res['load_push_before_grab_mm']:.0f} mm "
                             "before it was grabbed")
    target = res["target_slot"]
    if not res["mission_done"]:
        if err is not None:
            return "collision", f"the firmware stopped: {err['code']}"
        return "timeout", "the run ended before the firmware reported the mission done"
    errs = [e for e in res.get("moveto_errors_mm", []) if e is not None]
    if errs and max(errs) > MOVETO_BOUND_MM:
        return "collision", (f"a MOVETO ended {max(errs):.0f} mm from its pose "
                             f"(> {MOVETO_BOUND_MM:g})")
    rep = [e for e in res.get("replay_errors_mm", []) if e is not None]
    if rep and max(rep) > MOVETO_BOUND_MM:
        return "collision", (f"a replayed MOVEJ ended {max(rep):.0f} mm from the pose it "
                             f"was recorded at (> {MOVETO_BOUND_MM:g})")
    if target is None:
        if rep:
            return "success", (f"mission done, every replayed pose within {max(rep):.1f} mm "
                               "of where it was recorded")
        return "success", ("mission done" + (f", every MOVETO within {max(errs):.1f} mm of "
                                             "its pose" if errs else " (no MOVE)"))
    e_mm, tilt = res["load_position_error_mm"], res["load_tilt_deg"]
    if e_mm <= LOAD_POSITION_BOUND_MM and tilt <= LOAD_TILT_BOUND_DEG:
        return "success", f"the load rests in {target}: {e_mm:.1f} mm, tilted {tilt:.1f} deg"
    if res["load_nearest_slot_mm"] > LOAD_POSITION_BOUND_MM:
        return "dropped", (f"the load is {e_mm:.0f} mm from {target}, in no slot "
                           f"(nearest {res['load_nearest_slot']})")
    if e_mm > LOAD_POSITION_BOUND_MM:
        return "dropped", f"the load is in {res['load_nearest_slot']}, not in {target}"
    return "collision", f"the load rests in {target} tilted {tilt:.1f} deg"
