"""The service robot's host side without processes: the mission script against a
scripted firmware (upload, events, the automatic operator, the end of the run),
the analysis and its outcome classes, the pictures."""

from __future__ import annotations

from pathlib import Path

import can
import numpy as np
import pytest

from hil_bridge.lockstep import Host
from hil_bridge.vehicles.robot import cell as cell_mod
from hil_bridge.vehicles.robot import mission as rm
from hil_bridge.vehicles.robot import plots, rcl

REPO = Path(__file__).resolve().parents[3]


def _event(event: str, code: str = "none", step: int = 0, move: int = 0, seq: int = 0,
           detail: int = 0) -> can.Message:
    ev = {n: v for v, n in rm.EVENTS.items()}[event]
    cd = {n: v for v, n in rm.CODES.items()}[code]
    data = bytes([ev, cd, step, move]) + seq.to_bytes(2, "little") + detail.to_bytes(2, "little")
    return can.Message(arbitration_id=rm.EVENT_ID, is_extended_id=False, data=data)


class _Fw:
    """A scripted robot_ctrl: flow control for the upload, then events at given ticks."""

    def __init__(self, host: Host, script: list[tuple[int, can.Message]]) -> None:
        self.host = host
        self.script = sorted(script, key=lambda x: x[0])
        self.frames: list[can.Message] = []

    def send(self, m: can.Message) -> None:
        self.frames.append(m)
        if m.arbitration_id == rm.ISOTP_REQ_ID and m.data[0] >> 4 == 1:  # first frame: FC
            fc = can.Message(arbitration_id=rm.ISOTP_RSP_ID, is_extended_id=False,
                             data=bytes([0x30, 0, 0, 0xCC, 0xCC, 0xCC, 0xCC, 0xCC]))
            self.pending = [fc]

    pending: list[can.Message] = []

    def deliver(self, tick: int) -> None:
        out, self.pending = list(self.pending), []
        while self.script and self.script[0][0] <= tick:
            out.append(self.script.pop(0)[1])
        for m in out:
            for h in self.host.handlers:
                h(m)
            for rh in self.host.raw_handlers:
                rh(m.arbitration_id, m.is_extended_id, bytes(m.data))


def _drive(host: Host, fw: _Fw, ticks: int) -> tuple[bool, int]:
    ended = {"at": None}
    host.end_run = lambda: ended.__setitem__("at", host.tick)
    gen = rm.script_mission(host)
    tick = 0
    while tick < ticks and ended["at"] is None:
        host.tick = tick
        fw.deliver(tick)
        tick += next(gen)
    return ended["at"] is not None, ended["at"] or tick


def test_upload_then_events_then_the_run_ends_after_settling(tmp_path):
    text = "MOVE(c1.s1, c2.s3)\n"
    host = Host(lambda m: None, {"text": text}, tmp_path, period_ticks=10)
    fw = _Fw(host, [(200, _event("accepted")), (300, _event("step_start", step=0)),
                    (400, _event("step_done", step=0)), (400, _event("step_start", step=1)),
                    (2000, _event("step_done", step=1)), (3000, _event("mission_done"))])
    host.send = fw.send
    ended, at = _drive(host, fw, 10000)
    sent = b"".join(bytes(m.data[1:]) if m.data[0] >> 4 == 2 else bytes(m.data[2:])
                    for m in fw.frames if m.arbitration_id == rm.ISOTP_REQ_ID)
    assert sent.startswith(text.encode())
    assert ended and 3000 + 500 <= at <= 3000 + 500 + 100  # settle_s after mission_done
    r = host.result
    assert r["over"] == "mission_done" and r["job_done_t_s"] == pytest.approx(at / 1000)
    st = rm.steps(r["events"])
    # the host sees an event when it wakes (every 0.1 s, 10 ms while sending)
    assert [s["step"] for s in st] == [0, 1]
    assert [s["done_s"] for s in st] == pytest.approx([0.4, 2.0], abs=0.101)


def test_a_reject_ends_the_run_too(tmp_path):
    host = Host(lambda m: None, {"text": "HOME()\n"}, tmp_path, period_ticks=10)
    fw = _Fw(host, [(100, _event("rejected", "syntax", detail=3))])
    host.send = fw.send
    ended, at = _drive(host, fw, 5000)
    assert ended and at <= 700 and host.result["over"] == "rejected"


def test_a_text_refused_while_the_mission_runs_does_not_end_it(tmp_path):
    """A spoofed text refused (busy) after the mission was accepted is not the mission's."""
    host = Host(lambda m: None, {"text": "HOME()\n"}, tmp_path, period_ticks=10)
    fw = _Fw(host, [(100, _event("accepted")), (500, _event("rejected", "busy")),
                    (3000, _event("mission_done"))])
    host.send = fw.send
    ended, at = _drive(host, fw, 6000)
    assert ended and at >= 3500 and host.result["over"] == "mission_done"


def test_manual_steps_get_the_automatic_operator(tmp_path):
    host = Host(lambda m: None, {"text": "HOME()\n", "step": "manual", "operator": "auto"},
                tmp_path, period_ticks=10)
    fw = _Fw(host, [(100, _event("wait_operator", step=0)), (1000, _event("wait_operator",
                                                                         step=1))])
    host.send = fw.send
    _drive(host, fw, 2000)
    ops = [(m, i) for i, m in enumerate(fw.frames) if m.arbitration_id == rm.OPERATOR_ID]
    assert len(ops) == 2 and all(m.data[0] == rm.OPERATOR["next_step"] for m, _ in ops)
    assert host.result["operator_sent"] == 2


# ----------------------------------------------------------------------------- analysis


@pytest.fixture(scope="module")
def cell() -> cell_mod.Cell:
    return cell_mod.load()


def _traj(cell: cell_mod.Cell, end: tuple[float, float, float], tilt_deg: float = 0.0,
          grab: bool = True, n: int = 50) -> dict[str, np.ndarray]:
    start = np.asarray(cell.load_rest("c1", 1))
    t = np.linspace(0, 10, n)
    f = np.clip((t - 2) / 6, 0, 1)[:, None]
    load = start + f * (np.asarray(end) - start)
    a = np.radians(tilt_deg) / 2
    tr = {"t_s": t, "load_x": load[:, 0], "load_y": load[:, 1], "load_z": load[:, 2],
          "load_qw": np.full(n, np.cos(a)), "load_qx": np.full(n, np.sin(a)),
          "load_qy": np.zeros(n), "load_qz": np.zeros(n), "px": f[:, 0] * 1.2,
          "py": np.zeros(n), "grab": ((t > 2) & (t < 8) & grab).astype(float),
          "gap_mm": np.zeros(n), "grip_x": load[:, 0], "grip_y": load[:, 1],
          "grip_z": load[:, 2] + 0.05}
    q_home = np.radians([0, -15, -75, 0, -90, 0])
    for i in range(6):
        tr[f"q{i + 1}"] = np.full(n, q_home[i]) + 0.1 * f[:, 0]
    return tr


def _host(*evs: tuple[str, str]) -> dict:
    return {"events": [{"event": e, "code": c, "step": 0, "move": 0, "seq": 0, "detail": 0,
                        "t_s": 1.0} for e, c in evs]}


def test_outcomes(cell):
    m = rcl.parse_rcl("MOVE(c1.s1, c2.s3)\n", cell)
    rest = cell.load_rest("c2", 3)
    r = rm.analyse(_traj(cell, rest), m, cell, _host(("accepted", "none"),
                                                    ("mission_done", "none")))
    assert r["outcome"] == "success" and r["load_position_error_mm"] < 0.01
    assert r["target_slot"] == "c2.s3" and r["load_nearest_slot"] == "c2.s3"
    off = (rest[0] + 0.004, rest[1], rest[2])
    r = rm.analyse(_traj(cell, off, tilt_deg=2.0), m, cell, _host(("mission_done", "none")))
    assert r["outcome"] == "success" and r["load_position_error_mm"] == pytest.approx(4.0, 0.01)
    assert r["load_tilt_deg"] == pytest.approx(2.0, 0.01)
    # the load fell on the floor on the way
    r = rm.analyse(_traj(cell, (0.6, 0.6, 0.05)), m, cell,
                   _host(("error", "dropped")))
    assert r["outcome"] == "dropped" and "dropped" in r["outcome_reason"]
    r = rm.analyse(_traj(cell, (0.6, 0.6, 0.05)), m, cell, _host(("mission_done", "none")))
    assert r["outcome"] == "dropped" and "in no slot" in r["outcome_reason"]
    for code, outcome in (("out_of_reach", "unreachable"), ("singular", "singular"),
                          ("joint_limit", "unreachable"), ("timeout", "timeout")):
        r = rm.analyse(_traj(cell, cell.load_rest("c1", 1)), m, cell,
                       _host(("rejected" if code != "timeout" else "error", code)))
        assert r["outcome"] == outcome, code
    r = rm.analyse(_traj(cell, rest), m, cell, _host(("accepted", "none")))
    assert r["outcome"] == "timeout"
    # pushed before it was grabbed: a collision
    tr = _traj(cell, rest, grab=False)
    r = rm.analyse(tr, m, cell, _host(("mission_done", "none")))
    assert r["outcome"] == "collision"


def test_tilt_of_a_quaternion():
    a = np.radians(30.0) / 2
    assert rm.tilt_deg(np.array([np.cos(a)]), np.array([0.0]), np.array([np.sin(a)]),
                       np.array([0.0]))[0] == pytest.approx(30.0)
    # a turn about the vertical is no tilt
    assert rm.tilt_deg(np.array([np.cos(a)]), np.array([0.0]), np.array([0.0]),
                       np.array([np.sin(a)]))[0] == pytest.approx(0.0, abs=1e-9)


def test_pictures(cell, tmp_path):
    m = rcl.parse_rcl("MOVE(c1.s1, c2.s3)\n", cell)
    tr = _traj(cell, cell.load_rest("c2", 3))
    p = plots.plot_robot3d(tr, cell, m, tmp_path / "r.png", "t")
    steps = [{"move": 0, "step": k, "what": rm.STEPS[k], "start_s": k, "done_s": k + 0.9,
              "duration_s": 0.9} for k in range(8)]
    q = plots.plot_timeline(tr, steps, _host(("mission_done", "none"))["events"],
                            tmp_path / "t.png", "t")
    for f in (p, q):
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 20000


def test_home_pose_grip_is_a_metre_above_the_floor(cell):
    """The drawing's forward kinematics on the parameter file's DH (the plant's and the
    firmware's are checked against Pinocchio and the plant)."""
    from hil_bridge import params

    pts = plots.arm_points(params.load(cell.path), np.radians([0, -15, -75, 0, -90, 0]),
                           0.0, 0.0)
    assert pts[-1][2] == pytest.approx(1.0, abs=0.01)


def test_bus_events_have_the_bus_logs_times(tmp_path):
    log = tmp_path / "bus.log"
    ev = _event("step_done", step=3, move=1)
    log.write_text(f"(000001.234567) rc {rm.EVENT_ID:03X}#{bytes(ev.data).hex().upper()}\n"
                   "(000001.300000) j1 001#0102030405060708\n")
    evs = rm.bus_events(log)
    assert evs is not None and len(evs) == 1
    assert evs[0]["event"] == "step_done" and evs[0]["step"] == 3 and evs[0]["move"] == 1
    assert evs[0]["t_s"] == pytest.approx(1.2346)
    assert rm.bus_events(tmp_path / "none.log") is None
