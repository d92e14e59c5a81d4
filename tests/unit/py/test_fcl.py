"""The host side of the helicopter, no processes: FCL files and errors, ISO-TP
segmentation against can-isotp (the reference implementation), the mission
sender's flow control, and the analysis that classifies a flight."""

from __future__ import annotations

from pathlib import Path

import can
import isotp
import numpy as np
import pytest

from hil_bridge import isotp as heli_isotp
from hil_bridge.errors import ConfigError
from hil_bridge.vehicles.heli import fcl
from hil_bridge.vehicles.heli import mission as heli
from hil_bridge.vehicles.heli.mission import ISOTP_REQ_ID, ISOTP_RSP_ID

REPO = Path(__file__).resolve().parents[3]
MISSIONS = sorted((REPO / "examples").glob("*.fcl"))


@pytest.mark.parametrize("path", MISSIONS, ids=[p.stem for p in MISSIONS])
def test_example_missions_parse(path):
    cmds = fcl.load_mission(path)
    assert cmds and cmds[-1].kind == "LAND"
    for c in cmds[:-1]:
        assert c.kind == "FLY-TO-POINT"
        # the canonical text round-trips
        assert fcl.parse_fcl(c.text)[0] == fcl.FclCommand(c.kind, c.x, c.y, c.z, c.v, c.p, 1)


def test_hard_cases_are_what_the_paper_calls_hard():
    """sharp_corners turns by about 150 degrees at each zig-zag point (and 104 at the last,
    heading home); short_legs has every leg under 20 m."""
    def legs(name: str) -> np.ndarray:
        pts = [(c.x, c.y) for c in fcl.load_mission(REPO / "examples" / name)
               if c.kind == "FLY-TO-POINT"]
        return np.diff(np.asarray(pts), axis=0)

    d = legs("sharp_corners.fcl")[1:]  # after the climb
    turns = [np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))
             for a, b in zip(d[:-1], d[1:], strict=True)]
    assert min(turns[:-1]) > 150 and turns[-1] > 100
    lengths = np.linalg.norm(legs("short_legs.fcl")[1:], axis=1)
    assert lengths.max() < 20


@pytest.mark.parametrize("text,msg", [
    pytest.param("FLY-TO-POINT(1,2,3,4)", "want FLY-TO-POINT", id="arity"),
    pytest.param("FLY-TO-POINT(NaN,2,3,4,1)", "want FLY-TO-POINT", id="nan"),
    pytest.param("FLY-TO-POINT(1e3,2,3,4,1)", "want FLY-TO-POINT", id="exponent"),
    pytest.param("HOVER(5)", "unknown command", id="unknown"),
    pytest.param("FLY-TO-POINT(1,2,3,40,1)", "v outside the flight envelope", id="too-fast"),
    pytest.param("FLY-TO-POINT(9000,2,3,4,1)", "x outside", id="too-far"),
    pytest.param("# nothing\n\n", "no FCL command", id="empty"),
])
def test_bad_fcl_is_one_clear_error(text, msg):
    with pytest.raises(ConfigError, match=msg) as e:
        fcl.parse_fcl("FLY-TO-POINT(0,0,5,2,1)\n" + text if "nothing" not in text else text,
                       "m.fcl")
    assert "\n" not in str(e.value)
    if "nothing" not in text:
        assert str(e.value).startswith("m.fcl:2: ")


def test_missing_mission_file(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        fcl.load_mission(tmp_path / "nope.fcl")


def _canisotp_frames(payload: bytes) -> list[bytes]:
    """What can-isotp sends for payload (receiver: BS 0, STmin 0), padded with 0xCC."""
    out: list[bytes] = []
    rx: list[isotp.CanMessage] = []
    addr = isotp.Address(isotp.AddressingMode.Normal_11bits, txid=ISOTP_REQ_ID,
                         rxid=ISOTP_RSP_ID)
    st = isotp.TransportLayerLogic(rxfn=lambda t: rx.pop(0) if rx else None,
                                   txfn=lambda m: out.append(bytes(m.data)), address=addr,
                                   params={"tx_padding": heli_isotp.PAD, "tx_data_min_length": 8})
    st.send(payload)
    for _ in range(3):
        st.process()
    if len(out) == 1 and out[0][0] >> 4 == 1:
        rx.append(isotp.CanMessage(arbitration_id=ISOTP_RSP_ID,
                                   data=bytes([0x30, 0, 0, 0xCC, 0xCC, 0xCC, 0xCC, 0xCC])))
        for _ in range(len(payload) // 7 + 5):
            st.process()
    return out


@pytest.mark.parametrize("n", [1, 6, 7, 8, 13, 14, 29, 100, 700])
def test_isotp_segmentation_matches_can_isotp(n):
    payload = bytes((i * 37 + 11) & 0xFF for i in range(n))
    assert heli_isotp.isotp_segment(payload) == _canisotp_frames(payload)


def test_isotp_segmentation_limits():
    with pytest.raises(ConfigError):
        heli_isotp.isotp_segment(b"")
    with pytest.raises(ConfigError):
        heli_isotp.isotp_segment(bytes(4096))
    f = heli_isotp.isotp_segment(bytes(4095))
    assert f[0][:2] == b"\x1f\xff" and [x[0] & 0xF for x in f[1:17]] == [*range(1, 16), 0]


class _Rec:
    def __init__(self) -> None:
        self.frames: list[bytes] = []

    def __call__(self, m: can.Message) -> None:
        assert m.arbitration_id == ISOTP_REQ_ID and not m.is_extended_id
        self.frames.append(bytes(m.data))


def _fc(fs: int, bs: int = 0) -> can.Message:
    return can.Message(arbitration_id=ISOTP_RSP_ID, is_extended_id=False,
                       data=bytes([0x30 | fs, bs, 0, 0xCC, 0xCC, 0xCC, 0xCC, 0xCC]))


def test_sender_waits_for_flow_control_and_honours_block_size():
    rec = _Rec()
    tx = heli_isotp.IsoTpSender(rec, ISOTP_REQ_ID, ISOTP_RSP_ID)
    tx.send_text("FLY-TO-POINT(40, 0, 10, 4, 2)")  # 29 bytes: FF + 4 CFs
    tx.step(0)
    assert len(rec.frames) == 1 and tx.busy
    tx.step(1)
    assert len(rec.frames) == 1  # no CF before the FC
    tx.on_frame(_fc(0, bs=2))
    tx.step(2)
    assert len(rec.frames) == 3 and tx.busy  # one block of 2, then wait again
    tx.on_frame(_fc(0, bs=0))
    tx.step(3)
    assert len(rec.frames) == 5 and not tx.busy
    assert b"".join(f[1:] for f in rec.frames[1:])[:23] == b"-POINT(40, 0, 10, 4, 2)"


def test_sender_overflow_and_timeout_abort():
    rec = _Rec()
    tx = heli_isotp.IsoTpSender(rec, ISOTP_REQ_ID, ISOTP_RSP_ID, n_bs_ticks=10)
    tx.send_text("x" * 20)
    tx.step(0)
    tx.on_frame(_fc(2))
    assert not tx.busy and tx.aborted == 1
    tx.send_text("y" * 20)
    tx.step(1)
    tx.step(12)
    assert not tx.busy and tx.aborted == 2


def test_decode_event():
    e = heli.decode_event(bytes([2, 3, 1, 5, 0, 7, 13, 0]))
    assert e == {"event": "rejected", "code": 3, "reason": "not_a_number", "mode": "fly",
                 "seq": 5, "queue_free": 7, "detail": 13}


def test_distance_to_polyline():
    line = np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0]], dtype=float)
    p = np.array([[5, 3, 0], [12, 5, 0], [10, 14, 0], [-1, 0, 2]], dtype=float)
    np.testing.assert_allclose(heli.distance_to_polyline(p, line), [3, 2, 4, np.sqrt(5)])


def _flight(n: int = 400, tilt_end: float = 0.0, hull: int = 0, drift: float = 0.0):
    t = np.arange(n) * 0.1
    z = np.concatenate([np.linspace(0.6, 5, n // 4), np.full(n // 2, 5.0),
                        np.linspace(5, 0.6, n - n // 4 - n // 2)])
    x = np.linspace(0, 10, n) + drift * t
    contacts = np.where(z <= 0.61, 4, 0)
    vz = np.gradient(z, t)
    tr = {"t_s": t, "x_m": x, "y_m": np.zeros(n), "z_m": z, "vz_mps": vz,
          "roll_rad": np.zeros(n), "pitch_rad": np.zeros(n), "gear_contacts": contacts,
          "hull_contact": np.full(n, hull), "ground_m": np.zeros(n)}
    tr["roll_rad"][-5:] = np.radians(tilt_end)
    return tr


CMDS = fcl.parse_fcl("FLY-TO-POINT(0,0,5,2,1)\nFLY-TO-POINT(10,0,5,2,1)\nLAND()")


def test_classify_success_and_failures():
    ok = heli.analyse(_flight(), CMDS, {"commands_done": 3, "landed_t_s": 39.0}, 50.0)
    assert ok["outcome"] == "success" and ok["points_reached"] == 2
    assert ok["landing_vertical_speed_mps"] > 0 and ok["landing_tilt_deg"] == 0
    tilted = heli.analyse(_flight(tilt_end=15), CMDS, {"commands_done": 3, "landed_t_s": 39.0},
                          50.0)
    assert tilted["outcome"] == "lost_vertical_or_rotational_control"
    crash = heli.analyse(_flight(hull=1), CMDS, {"commands_done": 1}, 50.0)
    assert crash["outcome"] == "lost_vertical_or_rotational_control"
    away = heli.analyse(_flight(drift=3.0), fcl.parse_fcl("FLY-TO-POINT(0,0,5,2,1)\n"
                                                           "FLY-TO-POINT(0,0,6,2,1)"),
                        {"commands_done": 1}, 50.0)
    assert away["outcome"] == "lost_horizontal_control"
    slow = heli.analyse(_flight(), CMDS, {"commands_done": 1}, 50.0)
    assert slow["outcome"] == "too_slow"
    slow_sim = heli.analyse(_flight(), CMDS, {"commands_done": 3, "landed_t_s": 39.0}, 0.01)
    assert slow_sim["outcome"] == "too_slow"


@pytest.mark.parametrize("args,msg", [
    pytest.param(["--mission", "/nonexistent.fcl"], "--mission /nonexistent.fcl: no such file",
                 id="missing"),
    pytest.param(["--mission", "BAD"], ":2: 'FLY-TO-POINT(1,2)': want FLY-TO-POINT", id="bad"),
    pytest.param(["--inject", "soon:LAND()"], "--inject 'soon:LAND()': want T:TEXT", id="inject"),
    pytest.param(["--inject-frames", "1:zz"], "--inject-frames '1:zz': want T:HEX", id="frames"),
])
def test_hil_run_heli_bad_input_one_line_exit_2(tmp_path, args, msg):
    import subprocess
    import sys

    bad = tmp_path / "bad.fcl"
    bad.write_text("FLY-TO-POINT(0,0,5,2,1)\nFLY-TO-POINT(1,2)\n")
    args = [str(bad) if a == "BAD" else a for a in args]
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "run", "heli-mission",
                        "--out", str(tmp_path / "o"), *args], capture_output=True, text=True,
                       timeout=60, cwd=REPO)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hil run: error: ") and msg in lines[0], lines
