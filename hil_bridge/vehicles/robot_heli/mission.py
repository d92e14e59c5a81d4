"""The robot loads the helicopter, the helicopter flies with the load: the host side
(``docs/robot.md``, "The helicopter as a container").

* :func:`script_robot_heli`: the lockstep host script (``hil run robot-heli``): the
  robot's mission script (:func:`hil_bridge.vehicles.robot.mission.script_mission`:
  the RCL over ISO-TP, its events) and, when the robot's mission is done, the
  helicopter's (:func:`hil_bridge.vehicles.heli.mission.script_mission`: the FCL, the
  heartbeat), each on a view of the one host (:class:`Phase`) whose ``end_run`` ends
  its phase, not the run;
* :func:`analyse`: both phases with each vehicle's own analysis on its part of the
  trajectory, the cube in its helicopter slot, attached after landing, the springs'
  stretch, and the outcome (:data:`OUTCOMES`).
"""

from __future__ import annotations

from collections.abc import Generator
from typing import Any

import numpy as np

from hil_bridge.vehicles.heli import mission as hm
from hil_bridge.vehicles.heli.fcl import FclCommand
from hil_bridge.vehicles.robot import mission as rm
from hil_bridge.vehicles.robot.cell import Cell
from hil_bridge.vehicles.robot.rcl import Mission

#: the host options :func:`script_robot_heli` reads: ``robot`` and ``heli`` are the two
#: scripts' own options (``rm.MISSION_OPTIONS``, ``hm.MISSION_OPTIONS``)
SCRIPT_OPTIONS = frozenset({"robot", "heli"})
#: the outcome of a run: ``success`` (both phases succeeded and the cube is still on
#: board after landing), the robot's failure (``robot_`` + its outcome), the cube not
#: handed over (``not_loaded``), the flight's failure (``flight_`` + its outcome), the
#: cube lost on the way (``load_lost``)
OUTCOMES = ("success", "not_loaded", "load_lost") + tuple(
    f"robot_{o}" for o in rm.OUTCOMES if o != "success") + tuple(
    f"flight_{o}" for o in hm.OUTCOMES if o != "success") + ("flight_not_started",)
#: after landing the cube counts as on board when it is attached and within this of
#: where it was attached (the slot, in the helicopter's frame)
ON_BOARD_MM = 15.0


class Phase:
    """One vehicle's script on the one lockstep host: its own options and result;
    ``end_run`` marks the phase over (the run goes on); the rest is the host's."""

    def __init__(self, host: Any, options: dict[str, Any]) -> None:
        self._host = host
        self.options = options
        self.result: dict[str, Any] = {}
        self.over = False

    def end_run(self) -> None:
        """The phase's script is done."""
        self.over = True

    def __getattr__(self, name: str) -> Any:
        return getattr(self._host, name)


def script_robot_heli(host: Any) -> Generator[int, None, dict[str, Any]]:
    """Host script: the robot's RCL mission, then, when the firmware reported it done
    (``mission_done``), the helicopter's FCL mission; ends the run when the flight's
    job is done or the robot's mission failed.

    Options: ``robot`` (the robot script's options: ``text`` the RCL, ...), ``heli``
    (the helicopter script's: ``commands`` the FCL lines, ...).
    """
    o = host.options
    robot = Phase(host, dict(o.get("robot", {})))
    heli = Phase(host, dict(o.get("heli", {})))
    phases: dict[str, Any] = {"robot_end_t_s": None, "heli_start_t_s": None,
                              "heli_end_t_s": None}
    g = rm.script_mission(robot)
    flying = False
    while True:
        delay = next(g)
        if not flying and robot.over:
            phases["robot_end_t_s"] = round(host.t_s, 3)
            if robot.result.get("over") == "mission_done":
                flying = True
                phases["heli_start_t_s"] = round(host.t_s, 3)
                g = hm.script_mission(heli)
                delay = next(g)
            else:
                host.end_run()
        elif flying and heli.over and phases["heli_end_t_s"] is None:
            phases["heli_end_t_s"] = round(host.t_s, 3)
            host.end_run()
        host.result.update({"robot": robot.result, "heli": heli.result, **phases})
        yield delay


# ----------------------------------------------------------------------------- analysis


def phase_rows(tr: dict[str, np.ndarray], lo: float | None, hi: float | None
               ) -> dict[str, np.ndarray]:
    """The rows of ``tr`` with ``lo <= t_s <= hi`` (None: open)."""
    t = tr["t_s"]
    keep = np.ones(len(t), dtype=bool)
    if lo is not None:
        keep &= t >= lo
    if hi is not None:
        keep &= t <= hi
    return {k: v[keep] for k, v in tr.items()}


def cube_in_heli_frame(tr: dict[str, np.ndarray]) -> np.ndarray:
    """The cube's centre in the helicopter's body frame (N, 3; m): the body's
    position and ZYX angles of the trajectory."""
    d = np.stack([tr["load_x"] - tr["x_m"], tr["load_y"] - tr["y_m"],
                  tr["load_z"] - tr["z_m"]], axis=1)
    r, p, y = tr["roll_rad"], tr["pitch_rad"], tr["yaw_rad"]
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    # R = Rz(y) Ry(p) Rx(r); body = R^T d
    R = np.empty((len(r), 3, 3))
    R[:, 0] = np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=1)
    R[:, 1] = np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=1)
    R[:, 2] = np.stack([-sp, cp * sr, cp * cr], axis=1)
    return np.einsum("nji,nj->ni", R, d)


def analyse(tr: dict[str, np.ndarray], rcl: Mission, cell: Cell, fcl: list[FclCommand],
            host: dict[str, Any], robot_events: list[dict[str, Any]] | None,
            real_time_factor: float | None, ended: str, limit_s: float) -> dict[str, Any]:
    """The run's figures and outcome (:data:`OUTCOMES`)."""
    t_robot = host.get("robot_end_t_s")
    t_heli = host.get("heli_start_t_s")
    rob_tr = phase_rows(tr, None, t_robot)
    robot = rm.analyse(rob_tr, rcl, cell, host.get("robot", {}), ended if t_robot is None
                       else "job_done", robot_events)
    res: dict[str, Any] = {"robot": robot, "robot_outcome": robot["outcome"],
                           "robot_steps": robot["steps"], "target_slot": robot["target_slot"],
                           "load_position_error_mm": robot["load_position_error_mm"],
                           "robot_end_t_s": t_robot, "heli_start_t_s": t_heli}
    att = tr["attached"] > 0
    res["attached_t_s"] = round(float(tr["t_s"][np.argmax(att)]), 3) if att.any() else None
    res["attach_slot"] = int(tr["attach_slot"][np.argmax(att)]) if att.any() else None
    res["attached_at_flight_start"] = bool(phase_rows(tr, t_heli, None)["attached"][0] > 0) \
        if t_heli is not None else False
    res["max_spring_stretch_mm"] = round(float(tr["stretch_mm"].max()), 3)
    flight = None
    if t_heli is not None:
        fl_tr = phase_rows(tr, t_heli, None)
        flight = hm.analyse(fl_tr, fcl, host.get("heli", {}), real_time_factor, ended, limit_s)
        res["flight"] = {k: v for k, v in flight.items() if k != "events"}
        res["flight_outcome"] = flight["outcome"]
        res["max_spring_stretch_in_flight_mm"] = round(float(fl_tr["stretch_mm"].max()), 3)
        res["max_altitude_m"] = round(float(fl_tr["z_m"].max() - fl_tr["ground_m"].max()), 3)
        body = cube_in_heli_frame(fl_tr)
        drift = np.linalg.norm(body - body[0], axis=1)
        res["load_drift_in_flight_mm"] = round(float(drift.max() * 1e3), 2)
        res["load_drift_after_landing_mm"] = round(float(drift[-1] * 1e3), 2)
        res["attached_after_landing"] = bool(fl_tr["attached"][-1] > 0)
    else:
        res["flight_outcome"] = None
        res["attached_after_landing"] = False
    res["outcome"], res["outcome_reason"] = classify(res)
    return res


def classify(res: dict[str, Any]) -> tuple[str, str]:
    """The outcome and why (:data:`OUTCOMES`)."""
    if res["robot_outcome"] != "success":
        return f"robot_{res['robot_outcome']}", f"the robot's mission: {res['robot_outcome']}"
    if not res["attached_at_flight_start"]:
        return "not_loaded", "the helicopter's load springs had not taken the cube at take-off"
    if res["flight_outcome"] is None:
        return "flight_not_started", "the flight never started"
    if res["flight_outcome"] != "success":
        return f"flight_{res['flight_outcome']}", res["flight"].get("outcome_reason", "")
    if not res["attached_after_landing"] or res["load_drift_after_landing_mm"] > ON_BOARD_MM:
        return "load_lost", (f"the cube {res['load_drift_after_landing_mm']:.1f} mm from where it "
                             "was attached after landing")
    return "success", (
        f"loaded into {res['target_slot']} ({res['load_position_error_mm']:.1f} mm), flown "
        f"and landed with it (drift {res['load_drift_after_landing_mm']:.2f} mm, springs "
        f"stretched {res['max_spring_stretch_in_flight_mm']:.3f} mm at most)")
