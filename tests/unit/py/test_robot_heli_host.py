"""The robot-heli host script without processes (a scripted robot_ctrl, a silent
flight_ctrl): the FCL goes out only after the robot's mission is done, a failed robot
mission ends the run without it; and the outcome classes."""

from __future__ import annotations

from pathlib import Path

import can
import pytest

from hil_bridge.lockstep import Host
from hil_bridge.vehicles.heli import mission as hm
from hil_bridge.vehicles.robot import mission as rm
from hil_bridge.vehicles.robot_heli import mission as rhm


def _event(event: str, code: str = "none") -> can.Message:
    ev = {n: v for v, n in rm.EVENTS.items()}[event]
    cd = {n: v for v, n in rm.CODES.items()}[code]
    return can.Message(arbitration_id=rm.EVENT_ID, is_extended_id=False,
                       data=bytes([ev, cd, 0, 0, 0, 0, 0, 0]))


def _drive(tmp_path: Path, events: list[tuple[int, can.Message]], ticks: int
           ) -> tuple[Host, list[tuple[int, can.Message]], int | None]:
    """Run the script; robot_ctrl answers the RCL's first frame with flow control and
    sends ``events`` at their ticks. The frames the host sent (tick, frame), and the
    tick it ended the run at."""
    opts = {"robot": {"text": "MOVE(c1.s1, h1.s2)\n"},
            "heli": {"commands": ["FLY-TO-POINT(0.6, -1.07, 4, 1, 0.5)", "LAND()"]}}
    host = Host(lambda m: None, opts, tmp_path, period_ticks=10)
    sent: list[tuple[int, can.Message]] = []
    pending: list[can.Message] = []

    def send(m: can.Message) -> None:
        sent.append((host.tick, m))
        if m.arbitration_id == rm.ISOTP_REQ_ID and m.data[0] >> 4 == 1:
            pending.append(can.Message(arbitration_id=rm.ISOTP_RSP_ID, is_extended_id=False,
                                       data=bytes([0x30, 0, 0, 0xCC, 0xCC, 0xCC, 0xCC, 0xCC])))

    host.send = send
    ended: dict[str, int | None] = {"at": None}
    host.end_run = lambda: ended.__setitem__("at", host.tick)
    gen = rhm.script_robot_heli(host)
    script = sorted(events, key=lambda x: x[0])
    tick = 0
    while tick < ticks and ended["at"] is None:
        host.tick = tick
        out = list(pending)
        pending.clear()
        while script and script[0][0] <= tick:
            out.append(script.pop(0)[1])
        for m in out:
            for h in host.handlers:
                h(m)
            for rh in host.raw_handlers:
                rh(m.arbitration_id, m.is_extended_id, bytes(m.data))
        tick += next(gen)
    return host, sent, ended["at"]


def test_fcl_only_after_the_robots_mission_is_done(tmp_path):
    host, sent, ended = _drive(tmp_path, [(200, _event("accepted")),
                                          (3000, _event("mission_done"))], 6000)
    fcl = [t for t, m in sent if m.arbitration_id == hm.ISOTP_REQ_ID]
    assert fcl and min(fcl) >= 3000 + rm.SETTLE_S * 1000
    assert ended is None  # the flight's job (landed) is not done: the run goes on
    r = host.result
    assert r["robot"]["over"] == "mission_done"
    assert r["robot_end_t_s"] == r["heli_start_t_s"] == pytest.approx(min(fcl) / 1000)
    assert r["heli"]["commands_sent"] >= 1


def test_failed_robot_mission_ends_the_run_without_fcl(tmp_path):
    host, sent, ended = _drive(tmp_path, [(200, _event("error", "out_of_reach"))], 10000)
    assert ended is not None and ended >= 200 + rm.ERROR_SETTLE_S * 1000
    assert not [m for _, m in sent if m.arbitration_id == hm.ISOTP_REQ_ID]
    assert host.result["heli_start_t_s"] is None and host.result["heli"] == {}


def _res(**kw):
    base = {"robot_outcome": "success", "attached_at_flight_start": True,
            "flight_outcome": "success", "flight": {"outcome_reason": "ok"},
            "attached_after_landing": True, "load_drift_after_landing_mm": 0.1,
            "target_slot": "h1.s2", "load_position_error_mm": 1.0,
            "max_spring_stretch_in_flight_mm": 0.05}
    return {**base, **kw}


@pytest.mark.parametrize("kw,want", [
    ({}, "success"),
    ({"robot_outcome": "unreachable"}, "robot_unreachable"),
    ({"attached_at_flight_start": False}, "not_loaded"),
    ({"flight_outcome": None}, "flight_not_started"),
    ({"flight_outcome": "too_slow"}, "flight_too_slow"),
    ({"attached_after_landing": False}, "load_lost"),
    ({"load_drift_after_landing_mm": rhm.ON_BOARD_MM + 1}, "load_lost"),
])
def test_outcome_classes(kw, want):
    out, why = rhm.classify(_res(**kw))
    assert out == want and out in rhm.OUTCOMES and why


def test_fault_runs_name_both_vehicles_nodes(tmp_path):
    """The scenario lists no nodes: the kind's (both vehicles') are the scenario's,
    so a fault script names ``j7`` or ``fc`` and the fault run gets both missions."""
    from hil_bridge import campaign, faults, run, scenario, vehicles

    scn = scenario.load("robot-heli")
    names = [n.name for n in scn.nodes]
    assert {"j1", "j7", "j8", "rc", "fc"} <= set(names), names
    script = faults.load(Path(__file__).parents[3] / "examples" / "faults" /
                         "robot_platform_kill.toml")
    ports = campaign._ports(scn)
    script.compile(ports=ports, tick_us=scn.tick_us, bitrate=scn.bitrate)
    p = run.plan(scn, tmp_path, base="t")
    vehicles.get(scn.kind).fault_plan(scn, p, "default")
    assert "MOVE(c1.s1, h1.s2)" in p.host_options["robot"]["text"]
    assert p.host_options["heli"]["commands"]
