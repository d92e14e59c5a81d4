"""joint_ctrl in lockstep against a tiny Python plant (TICK sender).

The test plays the plant's part of docs/architecture.md: it waits for
SIM_HELLO, then per tick sends JOINT_SENSE (optional), the application
frames of that tick and SIM_TICK(k), and reads until SIM_ACK(k). Time is sim
time, so the safety stops are asserted to the exact tick:

* frames received before TICK k are handled at the time of tick k-1
  (the node's last control step);
* the sensor timeout (10 ms), AP 90 (100 ms) and the host heartbeat
  (1.5 x GP 221) fire at the first control step with elapsed >= limit.
"""

from __future__ import annotations

import struct
import subprocess
import time
from collections.abc import Iterator

import can
import pytest

from hil_bridge.bus import derive_channel, open_bus

pytestmark = [pytest.mark.hil, pytest.mark.timeout(120)]

JOINT = 2
TICK_ID, ACK_ID, HELLO_ID, STOP_ID = 0x1F000001, 0x1F000002, 0x1F000003, 0x1F000004
SENSE_ID, SUPPLY_ID, DRIVE_ID = 0x1F010000, 0x1F010100, 0x1F010200


class Plant:
    """The plant side of one joint node's port."""

    def __init__(self, bus: can.BusABC, tick_us: int = 1000) -> None:
        self.bus = bus
        self.k = 0
        self.tick_us = tick_us

    def send(self, arb_id: int, data: bytes, ext: bool = False) -> None:
        self.bus.send(can.Message(arbitration_id=arb_id, data=data, is_extended_id=ext))

    def wait_hello(self) -> tuple[int, int, int, int]:
        end = time.monotonic() + 10
        while time.monotonic() < end:
            m = self.bus.recv(0.5)
            if m is not None and m.is_extended_id and m.arbitration_id == HELLO_ID:
                return struct.unpack("<BBHB", bytes(m.data[:5]))
        pytest.fail("no SIM_HELLO within 10 s")

    def tick(
        self,
        sense: tuple[int, int] | None = (0, 0),
        frames: list[can.Message] | None = None,
        supply: tuple[int, int] | None = None,
    ) -> list[can.Message]:
        """One tick: app frames, JOINT_SENSE(pos, rpm), SIM_TICK; returns what the
        node sent up to and including its SIM_ACK."""
        own = {TICK_ID, SENSE_ID, SUPPLY_ID, HELLO_ID}
        for f in frames or []:
            self.bus.send(f)
            own.add(f.arbitration_id)  # python-can's udp_multicast hears itself
        if supply is not None:
            self.send(SUPPLY_ID, struct.pack("<Hh", *supply) + bytes([0, 0, 0, JOINT]), True)
        if sense is not None:
            self.send(SENSE_ID, struct.pack("<ihBB", sense[0], sense[1], 0, JOINT), True)
        self.send(TICK_ID, struct.pack("<II", self.k, self.tick_us), True)
        out: list[can.Message] = []
        end = time.monotonic() + 5
        while time.monotonic() < end:
            m = self.bus.recv(1.0)
            if m is None or m.arbitration_id in own:
                continue
            if m.is_extended_id and m.arbitration_id == ACK_ID:
                tick, n, delta = struct.unpack("<IHH", bytes(m.data))
                assert tick == self.k and delta == 0
                app = [x for x in out if not (x.is_extended_id and x.arbitration_id == HELLO_ID)]
                assert n == len(app), (n, app)
                self.k += 1
                return out
            out.append(m)
        pytest.fail(f"no SIM_ACK for tick {self.k}")


def drive(frames: list[can.Message]) -> tuple[int, int, int, int]:
    """(winding mA, pwm, phase mV, enable) of the tick's JOINT_DRIVE."""
    d = [m for m in frames if m.is_extended_id and m.arbitration_id == DRIVE_ID]
    assert len(d) == 1, frames
    i, pwm, mv, en, joint = struct.unpack("<hhhBB", bytes(d[0].data))
    assert joint == JOINT
    return i, pwm, mv, en & 1


def tmcl(cmd: int, typ: int = 0, motor: int = 0, value: int = 0) -> can.Message:
    return can.Message(
        arbitration_id=JOINT,
        data=bytes([cmd, typ, motor]) + struct.pack(">i", value),
        is_extended_id=False,
    )


def reply(frames: list[can.Message]) -> tuple[int, int]:
    r = [m for m in frames if not m.is_extended_id and m.arbitration_id == 0x40 + JOINT]
    assert len(r) == 1, frames
    return r[0].data[1], struct.unpack(">i", bytes(r[0].data[3:7]))[0]


@pytest.fixture
def plant(bin_path, run_base) -> Iterator[tuple[Plant, subprocess.Popen]]:
    ch = derive_channel(run_base, 1)
    b = open_bus(ch)
    p = subprocess.Popen(
        [str(bin_path("joint_ctrl")), "--joint", str(JOINT), "--bus", ch, "--idle-timeout-s", "20"],
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        pl = Plant(b)
        assert pl.wait_hello() == (JOINT, 1, 1, 2)  # proto 2: run id + secret
        yield pl, p
    finally:
        if p.poll() is None:
            p.kill()
        p.wait(5)
        b.shutdown()


def test_hello_ack_and_stop(plant):
    pl, p = plant
    f0 = pl.tick()
    assert any(m.arbitration_id == 0x700 + JOINT and m.data[0] == 0 for m in f0)  # boot-up
    assert drive(f0)[3] == 0  # motor off at boot
    for _ in range(5):
        pl.tick()
    pl.send(STOP_ID, b"\x00", True)
    assert p.wait(5) == 0


def test_sensor_timeout_exact_tick(plant):
    pl, _ = plant
    assert reply(pl.tick(frames=[tmcl(5, 91, 0, 0)]))[0] == 100  # safe state: bridge off
    for _ in range(19):
        pl.tick()
    f = pl.tick(frames=[tmcl(1, 0, 0, 300)])  # ROR 300 before TICK 20
    assert reply(f) == (100, 300)
    en = {}
    for k in range(21, 70):
        en[k] = drive(pl.tick(sense=(0, 0) if k < 50 else None))[3]
    # last JOINT_SENSE handled at tick 49: timeout at tick 59
    assert en[58] == 1 and all(en[k] == 0 for k in range(59, 70)), en
    st, flags = reply(pl.tick(frames=[tmcl(6, 156)]))
    assert st == 100 and flags & (1 << 6) and flags & (1 << 13)
    assert reply(pl.tick(frames=[tmcl(10, 209)])) == (100, 1)
    # the sensor is back: the motor stays off until the next command
    for _ in range(5):
        assert drive(pl.tick())[3] == 0
    assert reply(pl.tick(frames=[tmcl(1, 0, 0, 300)]))[0] == 100
    assert drive(pl.tick())[3] == 1


def test_command_timeout_exact_tick(plant):
    pl, _ = plant
    assert reply(pl.tick(frames=[tmcl(5, 91, 0, 0)]))[0] == 100  # safe state: bridge off
    for _ in range(99):
        pl.tick()
    pd = can.Message(
        arbitration_id=0x100 + JOINT, data=struct.pack("<iB", 300, 2), is_extended_id=False
    )
    f = pl.tick(frames=[pd])  # tick 100: handled at the time of tick 99
    ids = {m.arbitration_id for m in f}
    assert {0x180 + JOINT, 0x1A0 + JOINT} <= ids
    en = {k: drive(pl.tick())[3] for k in range(101, 210)}
    assert en[198] == 1 and all(en[k] == 0 for k in range(199, 210)), [k for k in en if not en[k]][
        :3
    ]
    st, flags = reply(pl.tick(frames=[tmcl(6, 156)]))
    assert flags & (1 << 16)
    assert reply(pl.tick(frames=[tmcl(5, 158, 0, 1)]))[0] == 100
    st, flags = reply(pl.tick(frames=[tmcl(6, 156)]))
    assert not flags & (1 << 16)
    assert reply(pl.tick(frames=[tmcl(10, 208)])) == (100, 1)


def test_host_heartbeat_timeout_exact_tick(plant):
    pl, _ = plant
    assert reply(pl.tick(frames=[tmcl(9, 221, 0, 100)]))[0] == 100  # tick 0: armed at t = 0
    assert reply(pl.tick(frames=[tmcl(5, 91, 0, 0)]))[0] == 100  # safe state: bridge off
    assert reply(pl.tick(frames=[tmcl(1, 0, 0, 200)]))[0] == 100
    hb = can.Message(arbitration_id=0x77F, data=b"\x05", is_extended_id=False)
    en = {}
    for k in range(2, 500):
        en[k] = drive(pl.tick(frames=[hb] if k in (100, 200, 300) else None))[3]
    # last heartbeat handled at the time of tick 299: 1.5 * 100 ms -> tick 449
    assert en[448] == 1 and all(en[k] == 0 for k in range(449, 500))
    st, flags = reply(pl.tick(frames=[tmcl(6, 156)]))
    assert flags & (1 << 18) and flags & (1 << 16)
    assert reply(pl.tick(frames=[tmcl(10, 210)])) == (100, 1)


def test_command_timeout_factory_hold(plant):
    """Factory AP 91 = 2: the command timeout at the same tick flags bit 16 but
    keeps the bridge on (hold: velocity 0, then the position), bit 13 clear."""
    pl, _ = plant
    assert reply(pl.tick(frames=[tmcl(6, 91)])) == (100, 2)
    for _ in range(99):
        pl.tick()
    pd = can.Message(
        arbitration_id=0x100 + JOINT, data=struct.pack("<iB", 300, 2), is_extended_id=False
    )
    pl.tick(frames=[pd])
    en = {k: drive(pl.tick(sense=(0, 0)))[3] for k in range(101, 230)}
    assert all(en[k] == 1 for k in range(101, 230)), [k for k in en if not en[k]][:3]
    st, flags = reply(pl.tick(frames=[tmcl(6, 156)]))
    assert flags & (1 << 16) and not flags & (1 << 13) and flags & (1 << 10), hex(flags)
    assert reply(pl.tick(frames=[tmcl(10, 208)])) == (100, 1)


def test_board_model_current_and_back_emf(plant):
    """Current mode at stall: the winding current settles on the target and
    the phase voltage is I*R; at a reported 1000 rpm it adds Kt*w (back-EMF,
    Kt 0.0335 Nm/A for joint 2): 0.978 V + 3.508 V."""
    pl, _ = plant
    for _ in range(5):
        pl.tick()
    pl.tick(frames=[tmcl(5, 155, 0, 1000)])
    for _ in range(60):
        f = pl.tick()
    i, pwm, mv, en = drive(f)
    assert en == 1 and abs(i - 1000) <= 10 and abs(mv - 978) <= 30, (i, mv)
    for k in range(600):  # the current PI's integrator takes the back-EMF step slowly
        # a count that moves with the reported speed (1000 rpm = 66.7 ticks/ms):
        # the PWM window and the encoder plausibility check use it
        f = pl.tick(sense=(k * 200 // 3, 1000))
    i, pwm, mv, en = drive(f)
    emf = 0.0335 * 1000 * 2 * 3.141592653589793 / 60 * 1000
    assert abs(i - 1000) <= 10 and abs(mv - (978 + emf)) <= 40, (i, mv, emf)
    # JOINT_SUPPLY: supply voltage reaches AP 151
    pl.tick(supply=(2000, 350))
    assert reply(pl.tick(frames=[tmcl(6, 151)])) == (100, 2000)


def _trace(bin_path, run_base) -> list[bytes]:
    ch = derive_channel(run_base, 2)
    b = open_bus(ch)
    p = subprocess.Popen([str(bin_path("joint_ctrl")), "--joint", str(JOINT), "--bus", ch])
    try:
        pl = Plant(b)
        pl.wait_hello()
        out = []
        for k in range(300):
            fr = [tmcl(1, 0, 0, 500)] if k == 10 else None
            # a crude motor: the position follows the commanded current
            f = pl.tick(sense=(k * k // 50, k), frames=fr)
            out += [bytes(m.data) for m in f if m.arbitration_id == DRIVE_ID]
        pl.send(STOP_ID, b"\x00", True)
        assert p.wait(5) == 0
        return out
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(5)
        b.shutdown()


def test_deterministic(bin_path, run_base):
    """The same inputs tick by tick give the same JOINT_DRIVE stream."""
    a = _trace(bin_path, run_base)
    b = _trace(bin_path, run_base)
    assert len(a) == 300 and a == b


def _velocity_run(bin_path, channel: str, tick_us: int, ms: int) -> list[float]:
    """ROR 1000 rpm on a rigid motor (J 5e-5 kg m^2, b 1e-5 Nm s, Kt 0.0335)
    integrated by the test at 50 us with the winding current of the last
    JOINT_DRIVE; returns the motor speed (rpm) at the end of each ms."""
    import math

    b = open_bus(channel)
    p = subprocess.Popen([str(bin_path("joint_ctrl")), "--joint", str(JOINT), "--bus", channel])
    try:
        pl = Plant(b, tick_us)
        pl.wait_hello()
        theta = w = 0.0
        out: list[float] = []
        per_ms = 1000 // tick_us
        for k in range(ms * per_ms):
            fr = [tmcl(1, 0, 0, 1000)] if k == 5 * per_ms else None
            pos = round(theta * 4000 / (2 * math.pi))
            f = pl.tick(sense=(pos, round(w * 60 / (2 * math.pi))), frames=fr)
            i_a = drive(f)[0] / 1000.0
            for _ in range(tick_us // 50):
                w += (0.0335 * i_a - 1e-5 * w) / 5e-5 * 50e-6
                theta += w * 50e-6
            if (k + 1) % per_ms == 0:
                out.append(w * 60 / (2 * math.pi))
        pl.send(STOP_ID, b"\x00", True)
        assert p.wait(5) == 0
        return out
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(5)
        b.shutdown()


def test_full_rate_agrees_with_board_model(bin_path, run_base):
    """The board model running 20 current steps inside each 1 ms tick (the
    plant sees the current once per ms) against the full-rate mode (a 50 us
    tick: JOINT_SENSE and JOINT_DRIVE every current step). Over a 1000 rpm
    velocity ramp the two speed traces agree within 0.5 % of the speed +
    1 rpm (measured: 0.64 rpm at most, during the ramp)."""
    import numpy as np

    ms = 300
    a = np.array(_velocity_run(bin_path, derive_channel(run_base, 3), 1000, ms))
    b = np.array(_velocity_run(bin_path, derive_channel(run_base, 4), 50, ms))
    assert a[-1] > 400  # it is ramping (2000 rpm/s from 5 ms)
    assert np.all(np.abs(a - b) <= 0.005 * np.abs(b) + 1), np.max(np.abs(a - b))
