"""The WITAS helicopter on the host side (``docs/helicopter.md``; the WITAS
paper in ``docs/references.md``).

* FCL files: :mod:`hil_bridge.vehicles.heli.fcl`; ISO-TP (shared with the
  service robot): :mod:`hil_bridge.isotp` on ``FCL_ISOTP_REQ/RSP``;
* :func:`script_mission`: the lockstep host script (``hil run heli-mission``):
  sends the mission one command ahead, the host heartbeat, optional bad
  input, records every ``FC_EVENT``, and ends the run when the job is done
  (:func:`job_done`);
* :func:`mission_limit_s`: a mission's default ``duration_s`` (a limit) from
  its legs and speeds;
* :func:`analyse`: points reached, deviation from the mission line, landing
  speed and tilt, whether it settled, the paper's failure classes (the
  pictures are in :mod:`hil_bridge.vehicles.heli.plots`).
"""

from __future__ import annotations

import math
from collections.abc import Generator, Sequence
from pathlib import Path
from typing import Any

import can
import numpy as np

from hil_bridge import isotp, proto, recorder
from hil_bridge.vehicles.heli.fcl import FIRMWARE, FclCommand
from hil_bridge.vehicles.heli.terrain import Terrain

# ids, layouts and value tables from the DBC (hil_bridge.proto)
_EVENT_L = proto.layout("FC_EVENT")
_STATUS_L = proto.layout("FC_STATUS")
EVENT_ID = _EVENT_L.frame_id
STATUS_ID = _STATUS_L.frame_id
FLIGHT_HEARTBEAT_ID = proto.frame_id("HEARTBEAT_FLIGHT")
HOST_HEARTBEAT_ID = proto.frame_id("HEARTBEAT_HOST")
#: the FCL upload channel (ISO-TP request / flow control)
ISOTP_REQ_ID, ISOTP_RSP_ID = isotp.ids("FCL")

EVENTS = proto.choices("FC_EVENT", "event")
MODES = proto.choices("FC_STATUS", "mode")
REJECT_CODES = {1: "syntax", 2: "unknown_command", 3: "not_a_number", 4: "out_of_range",
                5: "wrong_arity", 6: "envelope", 7: "queue_full", 8: "empty",
                9: "isotp_sequence", 10: "isotp_timeout", 11: "isotp_overflow",
                12: "isotp_malformed", 13: "too_many", 14: "busy"}
OUTCOMES = ("success", "lost_horizontal_control", "lost_vertical_or_rotational_control",
            "too_slow")
#: ``summary.json`` ``ended_by``: the host ended the run with its job done, or the
#: run's limit (``duration_s``) cut it; otherwise the plant's own ``end``
#: (``signal``, ``dead``, ...)
ENDED_BY = ("job_done", "limit")

#: The job is done when every command is done and the firmware reports ``landed``
#: (a last LAND; its gear switch closed for ``touchdown_us``) or ``hover`` (no
#: LAND at the end) for this long: then the host ends the run (host option ``settle_s``).
SETTLE_S = 2.0
#: What "settled" means in the trajectory: over the last SETTLED_WINDOW_S of the
#: run every row has gear contact and ``|vz|`` below SETTLED_VZ_MPS.
SETTLED_WINDOW_S = 1.0
SETTLED_VZ_MPS = 0.05

#: How often the host sends a mission command again whose ISO-TP first frame got
#: no flow control within N_Bs (the whole mission, not per command).
MAX_RESENDS = 3

#: A mission's default limit (``duration_s`` when neither the scenario nor ``--set``
#: gives one): LIMIT_SLACK x (the sum over legs of leg length / commanded speed, from
#: the take-off point, plus LAND's descent at the firmware's landing speeds) +
#: LIMIT_MARGIN_S (take-off, braking at each point, touchdown, settling).
LIMIT_SLACK = 1.25
LIMIT_MARGIN_S = 20.0


#: the host options the mission script reads (``host.options``; the kind refuses others)
MISSION_OPTIONS = frozenset({"commands", "ahead", "link_loss_at_s", "inject", "settle_s", "wake_s"})

def job_done(commands: Sequence[str], done: int, mode: str | None) -> bool:
    """Whether a mission's job is done: every command done and the firmware
    ``landed`` (last command LAND) or hovering at the last point."""
    if not commands or done < len(commands):
        return False
    ends_landed = commands[-1].strip().upper().startswith("LAND")
    return mode == ("landed" if ends_landed else "hover")


def mission_limit_s(cmds: Sequence[FclCommand], terrain: Terrain | None = None) -> float:
    """The default limit of a run of ``cmds`` (s, whole seconds; see :data:`LIMIT_SLACK`).

    The descent of a LAND: fast (``land_fast_mps``) down to ``land_slow_agl_m``
    above the ground, then slow (``land_slow_mps``), the firmware's parameters.
    """
    fast, slow = FIRMWARE["land_fast_mps"], FIRMWARE["land_slow_mps"]
    slow_agl = FIRMWARE["land_slow_agl_m"]
    pos = np.zeros(3)  # the take-off point is the origin
    t = 0.0
    for c in cmds:
        if c.kind == "FLY-TO-POINT":
            tgt = np.array([c.x, c.y, c.z])
            t += float(np.linalg.norm(tgt - pos)) / c.v
            pos = tgt
        else:
            ground = float(terrain.height(pos[0], pos[1])) if terrain is not None else 0.0
            h = max(0.0, float(pos[2]) - ground)
            t += max(0.0, h - slow_agl) / fast + min(h, slow_agl) / slow
            pos = np.array([pos[0], pos[1], ground])
    return float(math.ceil(LIMIT_SLACK * t + LIMIT_MARGIN_S))


def ended_by(plant_end: str | None, host: dict[str, Any]) -> str:
    """``job_done``, ``limit`` or the plant's ``end`` (see :data:`ENDED_BY`)."""
    if plant_end == "host_done" or (plant_end == "signal"
                                    and host.get("job_done_t_s") is not None):
        return "job_done"  # (signal: a real-time run, stopped by the host's request)
    if plant_end in ("duration_limit", "duration"):
        return "limit"
    return str(plant_end or "unknown")


# ----------------------------------------------------------------------------- host script


def decode_event(data: bytes) -> dict[str, Any]:
    """FC_EVENT payload (tools/dbc/hil.dbc) as a dict."""
    d = bytes(data) + bytes(max(0, _EVENT_L.st.size - len(data)))
    ev, code, mode, seq, queue_free, detail = _EVENT_L.unpack(d)
    return {"event": EVENTS.get(ev, str(ev)), "code": code,
            "reason": REJECT_CODES.get(code) if EVENTS.get(ev) == "rejected" else None,
            "mode": MODES.get(mode, str(mode)), "seq": seq,
            "queue_free": queue_free, "detail": detail}


def script_mission(host: Any) -> Generator[int, None, dict[str, Any]]:
    """Host script: fly ``options.commands`` (FCL texts) over ISO-TP.

    Options: ``commands`` (list of str), ``wake_s`` (host period: heartbeat and
    sending, default 0.5 s, below the firmware's 1 s link timeout), ``ahead``
    (commands queued in the firmware beyond the current one, default 1),
    ``link_loss_at_s`` (stop the heartbeat and stop sending from then), ``inject`` (list of
    ``{"t_s": T, "text": S}`` or ``{"t_s": T, "frames": ["hex", ...]}``: raw
    bad input, sent at T), ``settle_s`` (default :data:`SETTLE_S`).

    When the job is done (:func:`job_done`, held for ``settle_s``, nothing left to
    inject) it calls ``host.end_run()``: the plant finishes that tick and ends the run.
    """
    o = host.options
    cmds: list[str] = list(o.get("commands", []))
    ahead = int(o.get("ahead", 1))
    link_loss = o.get("link_loss_at_s")
    inject = sorted(o.get("inject", []), key=lambda d: float(d["t_s"]))
    tx = isotp.IsoTpSender(host.send, ISOTP_REQ_ID, ISOTP_RSP_ID)
    events: list[dict[str, Any]] = []
    settle_s = float(o.get("settle_s", SETTLE_S))
    state: dict[str, Any] = {"sent": 0, "done": 0, "rejected": 0, "landed_t_s": None,
                             "last_status": None, "job_since": None, "job_done_t_s": None,
                             "resent": 0}

    def on_frame(msg: can.Message) -> None:
        if msg.is_extended_id:
            return
        if msg.arbitration_id == ISOTP_RSP_ID:
            tx.on_frame(msg)
        elif msg.arbitration_id == EVENT_ID:
            e = decode_event(msg.data)
            e["t_s"] = round(host.t_s, 3)   # when the host saw it
            if e["event"] != "rejected":
                # the firmware's time of the event (10 ms units mod 655.36 s)
                wrap = 655.36
                tf = e["detail"] * 0.01
                tf += wrap * math.floor((host.t_s - tf) / wrap + 0.5)
                e["t_fw_s"] = round(tf, 2)
            events.append(e)
            if e["event"] == "done":
                state["done"] += 1
            elif e["event"] == "rejected":
                state["rejected"] += 1
            elif e["event"] == "landed" and state["landed_t_s"] is None:
                state["landed_t_s"] = e["t_s"]
        elif msg.arbitration_id == STATUS_ID and len(msg.data) >= _STATUS_L.length:
            state["last_status"] = MODES.get(msg.data[0], str(msg.data[0]))

    host.handlers.append(on_frame)
    # the host wakes every wake_s (heartbeat, next command): each wake is a Python round
    # trip in lockstep, the costliest participant, so not more often than needed
    wake_s = float(o.get("wake_s", 0.5))
    period = max(1, int(round(wake_s / host.tick_s / host.period_ticks))) * host.period_ticks
    while True:
        t = host.t_s
        link_ok = link_loss is None or t < float(link_loss)
        if link_ok:
            host.send(can.Message(arbitration_id=HOST_HEARTBEAT_ID, is_extended_id=False,
                                  data=bytes([5])))
            # keep `ahead` commands queued beyond the current one, one message at a time
            if (state["sent"] < len(cmds) and state["sent"] - state["done"] <= ahead
                    and not tx.busy and not tx.queue):
                tx.send_text(cmds[state["sent"]])
                state["sent"] += 1
        while inject and float(inject[0]["t_s"]) <= t:
            item = inject.pop(0)
            if "text" in item:
                tx.send_text(str(item["text"]))
            for hx in item.get("frames", []):
                host.send(can.Message(arbitration_id=ISOTP_REQ_ID, is_extended_id=False,
                                      data=bytes.fromhex(hx)))
        tx.step(host.tick)
        # a mission command whose first frame got no flow control (the receiver never
        # saw it: e.g. sent before a real-time run's firmware was up) goes again
        while tx.timed_out:
            lost = tx.timed_out.pop(0).decode(errors="replace")
            if (state["sent"] and lost == cmds[state["sent"] - 1]
                    and state["resent"] < MAX_RESENDS):
                state["sent"] -= 1
                state["resent"] += 1
        if state["job_done_t_s"] is None:
            if not inject and not tx.busy and job_done(cmds, state["done"],
                                                       state["last_status"]):
                if state["job_since"] is None:
                    state["job_since"] = t
                if t - state["job_since"] >= settle_s:
                    state["job_done_t_s"] = round(t, 3)
                    host.end_run()
            else:
                state["job_since"] = None
        host.result.update({"commands": len(cmds), "commands_sent": state["sent"],
                            "commands_done": state["done"], "rejected": state["rejected"],
                            "landed_t_s": state["landed_t_s"], "events": events,
                            "last_mode": state["last_status"], "isotp_aborted": tx.aborted,
                            "job_done_t_s": state["job_done_t_s"],
                            "commands_resent": state["resent"]})
        # with a message in flight, come back soon for its flow control
        yield host.period_ticks if tx.busy else period


# ----------------------------------------------------------------------------- analysis


def read_trajectory(path: Path) -> dict[str, np.ndarray]:
    """The plant's trajectory CSV (``helicopter.c`` columns) as arrays (2 rows at least)."""
    return recorder.read_trajectory(path, min_rows=2)


def mission_path(cmds: Sequence[FclCommand], start: Sequence[float],
                 ground_end: float | None = None) -> np.ndarray:
    """The mission line: start, every FLY-TO-POINT target, and for a LAND the
    point on the ground below the last target."""
    pts = [tuple(start)]
    for c in cmds:
        if c.kind == "FLY-TO-POINT":
            pts.append((c.x, c.y, c.z))
        elif c.kind == "LAND" and ground_end is not None:
            pts.append((pts[-1][0], pts[-1][1], ground_end))
    return np.asarray(pts, dtype=float)


def distance_to_polyline(p: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance of each row of ``p`` (N, 3) to the polyline ``line`` (M, 3)."""
    if len(line) == 1:
        return np.linalg.norm(p - line[0], axis=1)
    best = np.full(len(p), np.inf)
    for a, b in zip(line[:-1], line[1:], strict=True):
        ab = b - a
        den = float(ab @ ab)
        t = np.zeros(len(p)) if den == 0 else np.clip((p - a) @ ab / den, 0.0, 1.0)
        d = np.linalg.norm(p - (a + t[:, None] * ab), axis=1)
        best = np.minimum(best, d)
    return best


def tilt_deg(roll: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """Angle between the body z axis and the vertical."""
    return np.degrees(np.arccos(np.clip(np.cos(roll) * np.cos(pitch), -1.0, 1.0)))


#: Thresholds of the outcome classes (docs/helicopter.md "Outcomes").
UPRIGHT_DEG = 10.0        # landed "in a normal vertical position"
LOST_ROT_DEG = 60.0       # any tilt beyond this in flight: rotational control lost
FLY_AWAY_M = 30.0         # ended this much farther from the target than its best approach
TOO_SLOW_RTF = 1.0 / 30.0  # the paper: 30 times slower than real time


def analyse(tr: dict[str, np.ndarray], cmds: Sequence[FclCommand], host: dict[str, Any],
            real_time_factor: float | None, ended: str | None = None,
            limit_s: float | None = None) -> dict[str, Any]:
    """The helicopter's figures of one run and its outcome (the WITAS paper §2.5).

    :param ended: how the run ended (:func:`ended_by`), None when not known.
    :param limit_s: the run's limit (``duration_s``), for the outcome's reason.
    """
    t = tr["t_s"]
    pos = np.stack([tr["x_m"], tr["y_m"], tr["z_m"]], axis=1)
    tilt = tilt_deg(tr["roll_rad"], tr["pitch_rad"])
    contacts = tr["gear_contacts"]
    airborne = contacts == 0
    n_fly = sum(1 for c in cmds if c.kind == "FLY-TO-POINT")
    done = int(host.get("commands_done", 0))
    has_land = any(c.kind == "LAND" for c in cmds)
    landed = host.get("landed_t_s") is not None
    fly_done = min(done, n_fly)
    # deviation from the mission line while airborne
    ground_end = float(tr["ground_m"][-1] + (pos[0, 2] - tr["ground_m"][0]))
    line = mission_path(cmds, pos[0], ground_end if has_land else None)
    dev = distance_to_polyline(pos[airborne], line) if airborne.any() else np.zeros(1)
    # landing: the last touchdown (gear contact 0 -> >0) and the body's vertical speed before it
    touch = np.flatnonzero((contacts[1:] > 0) & (contacts[:-1] == 0)) + 1
    touch = touch[t[touch] > 0.5] if touch.size else touch
    land_vz = float(-tr["vz_mps"][touch[-1] - 1]) if touch.size else None
    flown = np.flatnonzero(airborne)
    in_flight_tilt = float(tilt[flown].max()) if flown.size else 0.0
    res: dict[str, Any] = {
        "points_total": n_fly,
        "points_reached": fly_done,
        "commands_done": done,
        "landed": landed,
        "max_deviation_m": round(float(dev.max()), 3),
        "mean_deviation_m": round(float(dev.mean()), 3),
        "landing_vertical_speed_mps": None if land_vz is None else round(land_vz, 3),
        "landing_tilt_deg": round(float(tilt[-1]), 2),
        "max_tilt_in_flight_deg": round(in_flight_tilt, 2),
        "hull_contact": bool(tr["hull_contact"].max() > 0),
        "final_position_m": [round(float(v), 3) for v in pos[-1]],
        "flight_time_s": round(float(t[flown[-1]] - t[flown[0]]), 2) if flown.size else 0.0,
        "settled": settled(tr),
    }
    if ended is not None:
        res["ended_by"] = ended
    res["outcome"], res["outcome_reason"] = classify(res, tr, cmds, real_time_factor,
                                                     has_land, host, limit_s)
    return res


def settled(tr: dict[str, np.ndarray]) -> bool:
    """On the ground and still at the end: every row of the last :data:`SETTLED_WINDOW_S`
    with gear contact and ``|vz|`` below :data:`SETTLED_VZ_MPS`."""
    t = tr["t_s"]
    last = t >= t[-1] - SETTLED_WINDOW_S
    return bool((tr["gear_contacts"][last] > 0).all()
                and (np.abs(tr["vz_mps"][last]) < SETTLED_VZ_MPS).all())


def leg_start_s(host: dict[str, Any]) -> float:
    """When the leg flying at the end began: the firmware's time of the last
    ``done`` (the previous point reached; the next command starts then), else 0."""
    done = [e for e in host.get("events", []) if e.get("event") == "done"]
    if not done:
        return 0.0
    return float(done[-1].get("t_fw_s", done[-1]["t_s"]))


#: flight modes the controller enters on its own when something failed
#: (navigation sensors lost, host link lost): an unfinished mission's reason names them
EMERGENCY_MODES = ("sensor_hover", "sensor_land", "link_hover")


def emergency(host: dict[str, Any]) -> str:
    """``; the controller went to MODE at T s`` for the first emergency mode the
    firmware reported (FC_EVENT), else ``""``."""
    for e in host.get("events", []):
        if e.get("mode") in EMERGENCY_MODES:
            return f"; the controller went to {e['mode']} at {e.get('t_s', 0.0):.1f} s"
    return ""


def classify(res: dict[str, Any], tr: dict[str, np.ndarray], cmds: Sequence[FclCommand],
             rtf: float | None, has_land: bool, host: dict[str, Any] | None = None,
             limit_s: float | None = None) -> tuple[str, str]:
    """One of :data:`OUTCOMES` and why.

    An unfinished mission is ``lost_horizontal_control`` when, on the leg it was
    flying at the end (since :func:`leg_start_s`), it ended :data:`FLY_AWAY_M`
    farther from that leg's point than its closest approach on the leg; else
    ``too_slow`` (still on its way when the run ended).
    """
    if res["hull_contact"]:
        return "lost_vertical_or_rotational_control", "the hull hit the ground (crash)"
    if res["max_tilt_in_flight_deg"] > LOST_ROT_DEG:
        return ("lost_vertical_or_rotational_control",
                f"tilt {res['max_tilt_in_flight_deg']:.0f} deg in flight > {LOST_ROT_DEG:.0f}")
    if res["landed"] and res["landing_tilt_deg"] >= UPRIGHT_DEG:
        return ("lost_vertical_or_rotational_control",
                f"landed tilted {res['landing_tilt_deg']:.1f} deg >= {UPRIGHT_DEG:.0f}")
    if rtf is not None and rtf < TOO_SLOW_RTF:
        return "too_slow", f"real-time factor {rtf:.3f} < 1/30"
    complete = res["points_reached"] == res["points_total"] and (res["landed"] or not has_land)
    if complete:
        return "success", "every point reached" + (", landed upright" if has_land else "")
    # not complete: flying away from the next target, or just not there yet
    nxt = [c for c in cmds if c.kind == "FLY-TO-POINT"][res["points_reached"]:]
    cut = (f"the run's {limit_s:g} s limit ended it" if res.get("ended_by") == "limit"
           and limit_s is not None else "the run ended")
    why = emergency(host or {})
    if not nxt:
        return "too_slow", f"{cut} before it landed{why}"
    k = res["points_reached"] + 1
    leg = tr["t_s"] >= leg_start_s(host or {})
    if not leg.any():
        leg[-1] = True
    d = np.hypot(tr["x_m"][leg] - nxt[0].x, tr["y_m"][leg] - nxt[0].y)
    if d[-1] > d.min() + FLY_AWAY_M:
        return ("lost_horizontal_control",
                f"{d[-1]:.0f} m from point {k}, was {d.min():.0f} m on this leg{why}")
    return "too_slow", f"{cut} on the way to point {k} ({d[-1]:.0f} m to go){why}"
