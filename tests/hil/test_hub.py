"""The plant's bus hub: lockstep, arbitration, bit time, monitor, deadlines, teardown.

Runs ``build/bin/plant --model null`` (no physics: the hub alone) with
``echo_node`` participants and Python lockstep participants written here on
python-can, so these tests do not depend on the joint firmware or the Python
host participant. Inside ``tools/in_netns``.
"""

from __future__ import annotations

import json
import os
import re
import signal
import struct
import subprocess
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import can
import pytest
from helpers import progress_tick, wait_progress

from hil_bridge.bus import derive_channel, open_bus

pytestmark = pytest.mark.hil

TICK, ACK, HELLO, STOP, END_REQ, WELCOME = (0x1F000001, 0x1F000002, 0x1F000003, 0x1F000004,
                                           0x1F000005, 0x1F000006)
KIND = {"joint": 1, "flight": 2, "host": 3, "echo": 4}
WAIT_S = 20  # a hang fails the test after this, never blocks the suite
ARM_PARAMS = Path(__file__).resolve().parents[2] / "plant" / "params" / "youbot_arm.params"


class PyParticipant(threading.Thread):
    """A lockstep participant on python-can (HELLO, per TICK: frames + ACK).

    :param channel: the participant's port.
    :param node_id: HELLO node id.
    :param kind: HELLO kind (3 host by default).
    :param period: HELLO period in ticks.
    :param on_tick: ``on_tick(k) -> (frames, next_tick_delta)``.
    """

    def __init__(
        self,
        channel: str,
        node_id: int,
        kind: int = 3,
        period: int = 1,
        on_tick: Callable[[int], tuple[list[can.Message], int]] | None = None,
    ) -> None:
        super().__init__(daemon=True)
        self.bus = open_bus(channel)
        self.node_id, self.kind, self.period = node_id, kind, period
        self.on_tick = on_tick or (lambda k: ([], 0))
        self.ticks: list[int] = []
        self.received: list[can.Message] = []  # application frames routed to this port
        self.sense: list[can.Message] = []
        self.stopped = False
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            self._loop()
        except BaseException as exc:  # reported by the test
            self.error = exc
        finally:
            self.bus.shutdown()

    def _loop(self) -> None:
        hello = can.Message(arbitration_id=HELLO, is_extended_id=True,
                            data=struct.pack("<BBHBxH", self.node_id, self.kind, self.period, 2,
                                             0))  # proto 2, secret 0 (the plant got no --secret)
        self.run_id = 0  # from SIM_WELCOME; the ACK carries tick XOR it
        own: list[tuple[int, bytes]] = []  # python-can hears its own frames, in order
        started, last_hello, end = False, 0.0, time.monotonic() + WAIT_S
        while time.monotonic() < end:
            if not started and time.monotonic() - last_hello >= 0.05:
                self.bus.send(hello)
                last_hello = time.monotonic()
            m = self.bus.recv(0.05)
            if m is None:
                continue
            aid = m.arbitration_id
            if m.is_extended_id and aid >= 0x1F000000:
                if aid == STOP:
                    self.stopped = True
                    return
                if aid == WELCOME:
                    self.run_id = struct.unpack_from("<I", m.data)[0]
                elif aid == TICK:
                    started = True
                    k = struct.unpack_from("<I", m.data)[0]
                    self.ticks.append(k)
                    frames, delta = self.on_tick(k)
                    # SIM_ACK.frames_sent does not count a SIM_END_REQ
                    n_app = sum(1 for f in frames if f.arbitration_id != END_REQ)
                    for f in frames:
                        own.append((f.arbitration_id, bytes(f.data)))
                        self.bus.send(f)
                    self.bus.send(can.Message(arbitration_id=ACK, is_extended_id=True,
                                              data=struct.pack("<IHH", k ^ self.run_id, n_app,
                                                               delta)))
                elif aid not in (ACK, HELLO):
                    self.sense.append(m)
            elif (aid, bytes(m.data)) in own:
                own.remove((aid, bytes(m.data)))
            else:
                self.received.append(m)


class Monitor(threading.Thread):
    """A third-party tool on the monitor channel: records what it hears. Its
    socket joins the group when it is made (before the run starts), and after
    ``done`` it reads on until the socket is empty: no wall-clock waits."""

    def __init__(self, channel: str, on_frame: Callable[[can.BusABC, can.Message], None]
                 | None = None) -> None:
        super().__init__(daemon=True)
        self.bus = open_bus(channel)
        self.frames: list[can.Message] = []
        self.on_frame = on_frame
        self.done = threading.Event()
        self.sent_ids: set[int] = set()

    def run(self) -> None:
        try:
            while True:
                m = self.bus.recv(0.1)
                if m is None:
                    if self.done.is_set():  # set after the run: the queue is drained
                        break
                    continue
                if m.arbitration_id not in self.sent_ids:
                    self.frames.append(m)
                    if self.on_frame:
                        self.on_frame(self.bus, m)
        finally:
            self.bus.shutdown()


@pytest.fixture
def procs() -> Iterator[list[subprocess.Popen]]:
    """Processes a test starts; killed (SIGCONT first) and reaped at the end."""
    ps: list[subprocess.Popen] = []
    yield ps
    for p in ps:
        if p.poll() is None:
            try:
                os.kill(p.pid, signal.SIGCONT)
            except ProcessLookupError:
                pass
            p.kill()
        p.wait(timeout=10)


def echo(bin_path, procs, base: str, k: int, node_id: int, *extra: str) -> subprocess.Popen:
    """Start echo_node on port k."""
    p = subprocess.Popen([str(bin_path("echo_node")), "--channel", derive_channel(base, k),
                          "--node-id", str(node_id), "--idle-timeout-s", "20", *extra],
                         stderr=subprocess.PIPE, text=True)
    procs.append(p)
    return p


def plant(bin_path, procs, base: str, parts: list[str], tmp: Path, *extra: str,
          duration: float | None = 0.2, model: str = "null", progress: bool = False
          ) -> subprocess.Popen:
    """Start the plant (the null model unless told); summary/bus log in tmp; with
    ``progress`` its ``--progress`` file is ``tmp/progress`` (every tick)."""
    argv = [str(bin_path("plant")), "--model", model, "--base", base,
            "--summary", str(tmp / "summary.json"), "--bus-log", str(tmp / "bus.log"),
            "--hello-timeout-s", "10"]
    if progress:
        argv += ["--progress", str(tmp / "progress"), "--progress-every", "1"]
    if duration is not None:
        argv += ["--duration-s", str(duration)]
    for s in parts:
        argv += ["--participant", s]
    p = subprocess.Popen(argv + list(extra), stderr=subprocess.PIPE, text=True)
    procs.append(p)
    return p


def finish(p: subprocess.Popen) -> tuple[int, str]:
    """Wait for the plant; return (exit code, stderr)."""
    _, err = p.communicate(timeout=WAIT_S)
    return p.returncode, err


def summary(tmp: Path) -> dict:
    return json.loads((tmp / "summary.json").read_text())


def port(s: dict, name: str) -> dict:
    return next(p for p in s["ports"] if p["name"] == name)


def test_lockstep_ticks_by_period(bin_path, procs, run_base, tmp_path):
    """Every participant gets exactly the ticks due by its period / next_tick_delta."""
    host = PyParticipant(derive_channel(run_base, 3), 127, period=10,
                         on_tick=lambda k: ([], 7))
    host.start()
    echo(bin_path, procs, run_base, 1, 1)
    echo(bin_path, procs, run_base, 2, 2, "--period", "10")
    p = plant(bin_path, procs, run_base,
              ["j1:echo:1:1", "fl:echo:2:0", "host:host:127:10"], tmp_path, duration=0.5)
    rc, err = finish(p)
    host.join(WAIT_S)
    assert rc == 0, err
    assert host.error is None
    s = summary(tmp_path)
    assert s["ticks"] == 500 and s["sim_time_s"] == pytest.approx(0.5)
    assert port(s, "j1")["ticks_sent"] == 500 and port(s, "j1")["acks"] == 500
    assert port(s, "fl")["ticks_sent"] == 50 and port(s, "fl")["period_ticks"] == 10
    assert host.ticks == list(range(0, 500, 7))  # next_tick_delta 7 overrides period 10
    assert port(s, "host")["acks"] == len(host.ticks)
    assert host.stopped
    # the null model sends a joint's I/O to echo/joint participants only
    assert port(s, "j1")["io_down"] == 500 + 5 and port(s, "j1")["io_up"] == 500
    assert host.sense == []
    for e in procs[:2]:
        assert e.wait(timeout=WAIT_S) == 0  # SIM_STOP ends them


def frame(aid: int, ext: bool = False, data: bytes = b"\x00" * 8) -> can.Message:
    return can.Message(arbitration_id=aid, is_extended_id=ext, data=data)


BUSLOG = re.compile(r"^\((\d+\.\d{6})\) (\S+) ([0-9A-F]{3}|[0-9A-F]{8})#([0-9A-F]*|R)$")


def read_buslog(path: Path) -> list[tuple[float, str, str, str]]:
    rows = []
    for line in path.read_text().splitlines():
        m = BUSLOG.match(line)
        assert m, line
        rows.append((float(m.group(1)), m.group(2), m.group(3), m.group(4)))
    return rows


def test_arbitration_order_and_bit_time(bin_path, procs, run_base, tmp_path):
    """Frames sent in tick 3 go out in tick 4 by CAN arbitration, the rest in 5, 6."""
    a_frames = [frame(0x300), frame(0x100), frame(0x00100000, ext=True),  # ext base 0x004
                frame(0x004), frame(0x00040000, ext=True),  # ext base 0x001 beats std 0x002
                frame(0x002), frame(0x7FF), frame(0x005, data=b"")]
    b_frames = [frame(0x100), frame(0x003), frame(0x00100001, ext=True), frame(0x006)]
    a = PyParticipant(derive_channel(run_base, 1), 10,
                      on_tick=lambda k: (a_frames if k == 3 else [], 0))
    b = PyParticipant(derive_channel(run_base, 2), 11,
                      on_tick=lambda k: (b_frames if k == 3 else [], 0))
    mon = Monitor(derive_channel(run_base, 0))
    for t in (a, b, mon):
        t.start()
    p = plant(bin_path, procs, run_base, ["a:host:10:1", "b:host:11:1"], tmp_path,
              duration=0.01)
    rc, err = finish(p)
    a.join(WAIT_S)
    b.join(WAIT_S)
    mon.done.set()
    mon.join(WAIT_S)
    assert rc == 0, err
    assert a.error is None and b.error is None
    # arbitration: 11-bit base id first (std beats ext on equal base), ties by port
    expect = [("a", "00040000"), ("b", "003"), ("a", "002"), ("a", "004"), ("a", "00100000"),
              ("b", "00100001"), ("a", "005"), ("a", "100"), ("b", "100"), ("a", "300"),
              ("b", "006"), ("a", "7FF")]
    expect.sort(key=lambda x: _key(x[1], x[0]))
    rows = read_buslog(tmp_path / "bus.log")
    assert [(r[1], r[2]) for r in rows] == expect
    # bit time: worst-case stuffing, 1 Mbit/s, 1000 bits per 1 ms tick
    spans = _spans(rows)
    assert [round(r[0] * 1e6) for r in rows] == [end for _, end in spans]
    tick_of = [start // 1000 for start, _ in spans]
    s = summary(tmp_path)
    delayed = sum(1 for t in tick_of if t > 4)
    assert delayed > 0 and s["frames_delayed_by_bitrate"] == delayed
    assert s["max_queue_delay_us"] == (max(tick_of) - 4) * 1000
    assert s["frames_routed"] == 12 and s["bus_load_max"] > 0.8
    # each port got the other's frames (not its own), the monitor got all in bus order
    assert sorted(m.arbitration_id for m in b.received) == sorted(
        f.arbitration_id for f in a_frames)
    assert sorted(m.arbitration_id for m in a.received) == sorted(
        f.arbitration_id for f in b_frames)
    got = [f"{m.arbitration_id:08X}" if m.is_extended_id else f"{m.arbitration_id:03X}"
           for m in mon.frames]
    assert got == [r[2] for r in rows]  # no simulation frames mirrored without --monitor-sim


def _key(aid: str, src: str) -> tuple[int, int, str]:
    v = int(aid, 16)
    if len(aid) == 8:
        k = (v >> 18) << 21 | 1 << 20 | 1 << 19 | (v & 0x3FFFF) << 1
    else:
        k = v << 21
    return (k, 0, src)


def _bits(aid: str, dlc: int) -> int:
    """Worst-case stuffed frame length incl. interframe space (Davis et al. 2007)."""
    g = 54 if len(aid) == 8 else 34
    return g + 8 * dlc + 13 + (g + 8 * dlc - 1) // 4


def _spans(rows) -> list[tuple[int, int]]:
    """(start, end) bit times (= us at 1 Mbit/s) under the continuous bus model: ready at
    tick 4, a frame starts only if it ends inside its tick (or the tick's bus is idle)."""
    out, busy = [], 0
    for _, _, aid, data in rows:
        n = _bits(aid, 0 if data == "R" else len(data) // 2)
        tick = max(4, busy // 1000)
        start = max(busy, tick * 1000)
        if start + n > (tick + 1) * 1000 and start != tick * 1000:
            tick += 1
            start = tick * 1000
        busy = start + n
        out.append((start, busy))
    return out


def test_monitor_mirror_and_injection(bin_path, procs, run_base, tmp_path):
    """A tool on the monitor hears application frames and its frame reaches a node."""
    sent = threading.Event()

    def on_frame(bus: can.BusABC, m: can.Message) -> None:
        if m.arbitration_id == 0x101 and not sent.is_set() and m.data[0] >= 20:
            mon.sent_ids.add(0x555)
            bus.send(frame(0x555, data=b"\x55" * 8))
            sent.set()

    mon = Monitor(derive_channel(run_base, 0), on_frame)
    host = PyParticipant(derive_channel(run_base, 2), 127, on_tick=lambda k: ([], 0))
    mon.start()
    host.start()
    echo(bin_path, procs, run_base, 1, 1, "--app-id", "0x101")
    p = plant(bin_path, procs, run_base, ["j1:echo:1:1", "host:host:127:1"], tmp_path,
              duration=2.0)
    rc, err = finish(p)
    host.join(WAIT_S)
    mon.done.set()
    mon.join(WAIT_S)
    assert rc == 0, err
    assert sent.is_set()
    assert [m.data for m in host.received if m.arbitration_id == 0x555] == [bytearray(b"\x55" * 8)]
    rows = read_buslog(tmp_path / "bus.log")
    injected = [r for r in rows if r[2] == "555"]
    assert len(injected) == 1 and injected[0][1] == "monitor"
    mirrored = [m for m in mon.frames if m.arbitration_id == 0x101]
    assert len(mirrored) == summary(tmp_path)["frames_routed"] - 1
    assert not any(m.is_extended_id for m in mon.frames)
    assert port(summary(tmp_path), "monitor")["app_in"] == 1


def test_monitor_sim_mirrors_simulation_frames(bin_path, procs, run_base, tmp_path):
    """--monitor-sim: TICK/ACK and I/O frames also appear on the monitor."""
    mon = Monitor(derive_channel(run_base, 0))
    mon.start()
    echo(bin_path, procs, run_base, 1, 1)
    p = plant(bin_path, procs, run_base, ["j1:echo:1:1"], tmp_path, "--monitor-sim",
              duration=0.05)
    rc, err = finish(p)
    mon.done.set()
    mon.join(WAIT_S)
    assert rc == 0, err
    ids = [m.arbitration_id for m in mon.frames]
    assert ids.count(TICK) == 50 and ids.count(ACK) == 50 and ids.count(0x1F010200) == 50
    assert ids.count(0x1F010000) == 50 and ids.count(STOP) == 1


@pytest.mark.parametrize("how", ["sigstop", "kill9"])
def test_deadline_miss_reported(bin_path, procs, run_base, tmp_path, how):
    """A stalled node: deadline miss naming node and tick, exit 3, all others stop."""
    e1 = echo(bin_path, procs, run_base, 1, 1)
    e2 = echo(bin_path, procs, run_base, 2, 2)
    p = plant(bin_path, procs, run_base, ["j1:echo:1:1", "j2:echo:2:1"], tmp_path,
              "--deadline-ms", "300", duration=None, progress=True)
    wait_progress(tmp_path / "progress", 100, proc=p)  # the run is going
    os.kill(e2.pid, signal.SIGSTOP if how == "sigstop" else signal.SIGKILL)
    t0 = time.monotonic()
    rc, err = finish(p)
    wall = time.monotonic() - t0
    assert rc == 3, err
    m = re.search(r"deadline miss: node j2 \(port 2\) tick (\d+) after (\d+) ms", err)
    assert m, err
    assert 300 <= int(m.group(2)) < 1000
    assert wall < 5  # generous bound for a loaded machine; the figure asserted is m.group(2)
    s = summary(tmp_path)
    assert s["end"] == "deadline_miss"
    assert s["deadline_misses"] == [{"node": "j2", "port": 2, "tick": int(m.group(1)),
                                     "wall_ms": int(m.group(2)), "cause": "deadline"}]
    assert s["ticks"] == int(m.group(1))
    assert e1.wait(timeout=WAIT_S) == 0  # got SIM_STOP
    if how == "sigstop":
        os.kill(e2.pid, signal.SIGCONT)  # it finds SIM_STOP queued and exits
        assert e2.wait(timeout=WAIT_S) == 0


def test_dead_participant_watch_pid(bin_path, procs, run_base, tmp_path):
    """--watch-pid: a participant's process exit ends the run at once (exit 3)."""
    echo(bin_path, procs, run_base, 1, 1)
    e2 = echo(bin_path, procs, run_base, 2, 2)
    p = plant(bin_path, procs, run_base, ["j1:echo:1:1", "j2:echo:2:1"], tmp_path,
              "--watch-pid", f"j2={e2.pid}", "--deadline-ms", "5000", duration=None,
              progress=True)
    wait_progress(tmp_path / "progress", 100, proc=p)  # the run is going
    e2.kill()
    e2.wait()
    rc, err = finish(p)
    assert rc == 3, err
    assert re.search(rf"dead participant: node j2 \(port 2\) pid {e2.pid} exited at tick \d+",
                     err), err
    s = summary(tmp_path)
    assert s["end"] == "dead" and s["deadline_misses"][0]["cause"] == "dead"
    assert s["deadline_misses"][0]["wall_ms"] < 5000  # not the deadline: the pidfd
    assert procs[0].wait(timeout=WAIT_S) == 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_teardown(bin_path, procs, run_base, tmp_path, sig):
    """SIGINT/SIGTERM: SIM_STOP to all, summary written, exit 130."""
    es = [echo(bin_path, procs, run_base, k, k) for k in (1, 2)]
    p = plant(bin_path, procs, run_base, ["j1:echo:1:1", "j2:echo:2:1"], tmp_path,
              duration=None, progress=True)
    wait_progress(tmp_path / "progress", 100, proc=p)  # the run is going
    p.send_signal(sig)
    rc, err = finish(p)
    assert rc == 130, err
    s = summary(tmp_path)
    assert s["end"] == "signal" and s["ticks"] > 0
    assert port(s, "j1")["acks"] - s["ticks"] in (0, 1)  # the tick in progress may be ACKed
    for e in es:
        assert e.wait(timeout=WAIT_S) == 0


def test_hello_timeout_names_missing(bin_path, procs, run_base, tmp_path):
    """A participant that never says HELLO is named; exit 3; the others get SIM_STOP."""
    e1 = echo(bin_path, procs, run_base, 1, 1)
    p = plant(bin_path, procs, run_base, ["j1:echo:1:1", "j2:echo:2:1", "j3:echo:3:1"],
              tmp_path, "--hello-timeout-s", "0.5")
    rc, err = finish(p)
    assert rc == 3
    assert "no SIM_HELLO within 0.5 s from j2 (port 2), j3 (port 3)" in err
    assert e1.wait(timeout=WAIT_S) == 0


def test_hello_disagreeing_with_cli(bin_path, procs, run_base, tmp_path):
    """HELLO kind/node/period must match --participant: else exit 2 naming both."""
    echo(bin_path, procs, run_base, 1, 7)
    p = plant(bin_path, procs, run_base, ["j1:echo:1:1"], tmp_path)
    rc, err = finish(p)
    assert rc == 2
    assert "participant j1: SIM_HELLO says kind 4 node 7 period 1" in err


def test_realtime_pacing(bin_path, procs, run_base, tmp_path):
    """--realtime: ticks paced to the wall clock, no TICK needed; jitter reported."""
    # Time from before the start: the plant paces from its own start, so a clock
    # started after Popen returned could read a little under the 0.3 s it ran.
    t0 = time.monotonic()
    p = plant(bin_path, procs, run_base, ["j1:joint:1:1"], tmp_path, "--realtime",
              duration=0.3)
    rc, err = finish(p)
    wall = time.monotonic() - t0
    assert rc == 0, err
    s = summary(tmp_path)
    assert s["mode"] == "realtime" and s["ticks"] == 300
    assert s["wall_time_s"] >= 0.3 and wall >= 0.3
    j = s["step_jitter_us"]
    assert j["n"] == 300 and 0 <= j["median"] <= j["p99"] <= j["max"]
    assert port(s, "j1")["ticks_sent"] == 0 and port(s, "j1")["io_down"] == 300 + 3


def _det_run(bin_path, procs, base: str, tmp: Path, extra: list[str]) -> tuple[str, str]:
    import random

    rng = random.Random(1234)
    plan = {k: [frame(rng.choice([0x080, 0x101, 0x181, 0x1C1, 0x701, 0x77F]),
                      data=bytes(rng.randrange(256) for _ in range(rng.randrange(9))))
                for _ in range(rng.randrange(12))] for k in range(300)}
    host = PyParticipant(derive_channel(base, 3), 127, on_tick=lambda k: (plan.get(k, []), 0))
    host.start()
    echo(bin_path, procs, base, 1, 1, "--kind", "joint", "--app-id", "0x181")
    echo(bin_path, procs, base, 2, 2, "--kind", "joint", "--app-id", "0x182")
    p = plant(bin_path, procs, base, ["j1:joint:1:1", "j2:joint:2:1", "host:host:127:1"], tmp,
              "--log", str(tmp / "traj.log"), "--params", str(ARM_PARAMS), *extra,
              duration=0.3, model="youbot_arm")
    rc, err = finish(p)
    host.join(WAIT_S)
    assert rc == 0, err
    return (tmp / "bus.log").read_text(), (tmp / "traj.log").read_text()


def test_determinism(bin_path, procs, run_base, tmp_path):
    """Two identical runs (youbot_arm: the arm falls under gravity with zero drive)
    give byte-identical bus logs and trajectory logs."""
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = _det_run(bin_path, procs, run_base, tmp_path / "a", [])
    b = _det_run(bin_path, procs, run_base, tmp_path / "b", [])
    assert a[0] == b[0] and a[1] == b[1]
    assert len(a[0].splitlines()) > 600  # the host's bursts exceed the bit budget
    assert summary(tmp_path / "a")["frames_delayed_by_bitrate"] > 0
    rows = a[1].splitlines()
    assert len(rows) > 300 and rows[-1].split(",")[1:11] != rows[2].split(",")[1:11]  # it moves


class _Lines:
    """Reads a process's stderr in a thread; ``wait_for(regex)`` returns the match."""

    def __init__(self, stream) -> None:
        self.lines: list[str] = []
        self.cv = threading.Condition()
        self.t = threading.Thread(target=self._run, args=(stream,), daemon=True)
        self.t.start()

    def _run(self, stream) -> None:
        for line in stream:
            with self.cv:
                self.lines.append(line)
                self.cv.notify_all()

    def wait_for(self, pattern: str, timeout: float = WAIT_S) -> re.Match:
        rx = re.compile(pattern)
        end = time.monotonic() + timeout
        with self.cv:
            while True:
                for ln in self.lines:
                    m = rx.search(ln)
                    if m:
                        return m
                left = end - time.monotonic()
                if left <= 0:
                    raise AssertionError(f"no {pattern!r} in plant stderr: {''.join(self.lines)}")
                self.cv.wait(left)

    def text(self) -> str:
        self.t.join(timeout=WAIT_S)
        return "".join(self.lines)


def test_restart_participant(bin_path, procs, run_base, tmp_path):
    """--allow-restart: a watched participant's exit is not fatal; it is not
    ticked while gone, and a new process that says SIM_HELLO on its port is
    ticked from the next tick on; the others never stop."""
    e1 = echo(bin_path, procs, run_base, 1, 1)
    e2 = echo(bin_path, procs, run_base, 2, 2)
    prog = tmp_path / "progress"
    p = plant(bin_path, procs, run_base, ["j1:echo:1:1", "j2:echo:2:1"], tmp_path,
              "--watch-pid", f"j1={e1.pid}", "--allow-restart", "j1", "--progress", str(prog),
              "--progress-every", "1", duration=None)
    err = _Lines(p.stderr)
    wait_progress(prog, 200)
    e1.kill()
    e1.wait()
    left = int(err.wait_for(rf"participant left: node j1 \(port 1\) pid {e1.pid} exited at "
                            r"tick (\d+); restart allowed").group(1))
    # gone: j2 keeps the run going, j1 gets no TICK
    wait_progress(prog, left + 100)
    e1b = echo(bin_path, procs, run_base, 1, 1)
    back = int(err.wait_for(r"participant rejoined: node j1 \(port 1\) at tick (\d+)").group(1))
    assert back > left + 100
    wait_progress(prog, back + 200)
    p.send_signal(signal.SIGTERM)
    assert p.wait(timeout=WAIT_S) == 130, err.text()
    assert "dead participant" not in err.text()
    s = summary(tmp_path)
    j1, j2 = port(s, "j1"), port(s, "j2")
    assert (j1["exits"], j1["rejoins"], j1["gone_at_end"]) == (1, 1, False)
    assert (j2["exits"], j2["rejoins"]) == (0, 0)
    # ticks 0..left (the one it died in ACKed or not), then back..end (the
    # tick in progress at SIGTERM sent, maybe not ACKed)
    n = s["ticks"]
    assert j1["ticks_sent"] - ((left + 1) + (n - back)) in (0, 1)
    assert j1["ticks_sent"] - j1["acks"] in (0, 1, 2)
    assert j2["ticks_sent"] - n in (0, 1) and j2["acks"] - n in (0, 1)
    assert progress_tick(prog) == (n, pytest.approx(n * 1e-3), "end")
    assert e1b.wait(timeout=WAIT_S) == 0 and e2.wait(timeout=WAIT_S) == 0


def test_restart_not_allowed_still_ends_run(bin_path, procs, run_base, tmp_path):
    """--allow-restart names one participant: another's exit still ends the run."""
    echo(bin_path, procs, run_base, 1, 1)
    e2 = echo(bin_path, procs, run_base, 2, 2)
    p = plant(bin_path, procs, run_base, ["j1:echo:1:1", "j2:echo:2:1"], tmp_path,
              "--watch-pid", f"j2={e2.pid}", "--allow-restart", "j1", duration=None,
              progress=True)
    wait_progress(tmp_path / "progress", 100, proc=p)  # the run is going
    e2.kill()
    e2.wait()
    rc, err = finish(p)
    assert rc == 3 and "dead participant: node j2" in err, err


def test_progress_file(bin_path, procs, run_base, tmp_path):
    """--progress: a whole 'TICK SIM_S STATE' line at every --progress-every
    ticks while running, 'end' with the final tick after the summary."""
    echo(bin_path, procs, run_base, 1, 1)
    prog = tmp_path / "progress"
    p = plant(bin_path, procs, run_base, ["j1:echo:1:1"], tmp_path, "--progress", str(prog),
              duration=None)
    t = wait_progress(prog, 50)
    assert t % 10 == 0 and progress_tick(prog)[2] in ("run", "end")
    p.send_signal(signal.SIGINT)
    assert finish(p)[0] == 130
    s = summary(tmp_path)
    assert progress_tick(prog) == (s["ticks"], pytest.approx(s["ticks"] * 1e-3), "end")
    assert len(prog.read_text()) == 12 + 1 + 16 + 1 + 3 + 1  # fixed width: rewritten in place


@pytest.mark.parametrize(("args", "msg"), [
    (["--allow-restart", "nobody"], "--allow-restart 'nobody': not a --participant name"),
    (["--progress", "/nonexistent/dir/p"], "--progress /nonexistent/dir/p: No such file"),
    (["--progress-every", "0"], "--progress-every '0': want ticks >= 1"),
])
def test_restart_progress_bad_input(bin_path, procs, run_base, tmp_path, args, msg):
    p = plant(bin_path, procs, run_base, ["j1:echo:1:1"], tmp_path, *args)
    rc, err = finish(p)
    assert rc == 2 and err.startswith(f"plant: error: {msg}") and err.count("\n") == 1, err


def test_error_state_changes_are_error_frames_on_monitor(bin_path, procs, run_base, tmp_path):
    """The fault engine's error states reach the monitor as SocketCAN error
    frames (linux/can/error.h): error-passive CRTL/TX_PASSIVE, bus-off BUSOFF,
    back to error-active CRTL/ACTIVE (+ RESTARTED after bus-off); CNT with
    TEC in data[6]; data[5] = the port."""
    _error_frames(bin_path, procs, run_base, tmp_path)


@pytest.mark.vcan
def test_error_frames_on_vcan_monitor(bin_path, procs, can_base, tmp_path):
    """The same on SocketCAN vcan ports (what candump -e shows; in ``hil vm``)."""
    _error_frames(bin_path, procs, can_base, tmp_path)


def _error_frames(bin_path, procs, run_base: str, tmp_path: Path) -> None:
    from hil_bridge.faults import FaultScript

    script = FaultScript.build([
        {"class": "error_state", "node": "j2", "state": "bus_off", "at_ms": 20,
         "duration_ms": 40},
        {"class": "error_state", "node": "j1", "state": "error_passive", "at_ms": 100,
         "duration_ms": 50},
    ], seed=1)
    rules = script.write_rules(tmp_path / "rules.flt", ports={"j1": 1, "j2": 2})
    mon = Monitor(derive_channel(run_base, 0))
    mon.start()
    echo(bin_path, procs, run_base, 1, 1, "--app-id", "0x101")
    echo(bin_path, procs, run_base, 2, 2, "--app-id", "0x102")
    p = plant(bin_path, procs, run_base, ["j1:echo:1:1", "j2:echo:2:1"], tmp_path,
              "--faults", str(rules), duration=0.3)
    rc, err = finish(p)
    mon.done.set()
    mon.join(WAIT_S)
    assert rc == 0, err
    errs = [(m.arbitration_id, m.data[1], m.data[5], m.data[6]) for m in mon.frames
            if m.is_error_frame]
    CRTL, BUSOFF, RESTARTED, CNT = 0x004, 0x040, 0x100, 0x200
    j2 = [e for e in errs if e[2] == 2]
    j1 = [e for e in errs if e[2] == 1]
    assert [e[:3] for e in j2] == [(CNT | CRTL, 0x20, 2), (CNT | BUSOFF, 0, 2),
                                   (CNT | CRTL | RESTARTED, 0x40, 2)], errs
    assert j2[0][3] >= 128 and j2[1][3] == 255 and j2[2][3] == 0
    assert [e[:3] for e in j1] == [(CNT | CRTL, 0x20, 1), (CNT | CRTL, 0x40, 1)], errs
    assert j1[0][3] >= 128 and j1[1][3] < 128
    assert all(m.dlc == 8 for m in mon.frames if m.is_error_frame)
    s = summary(tmp_path)
    assert (port(s, "j1")["error_frames"], port(s, "j2")["error_frames"]) == (2, 3)


def test_arm_actuator_loss_and_drive_timeout_through_hub(bin_path, procs, run_base, tmp_path):
    """The arm model reads the fault engine's actuator gain per step
    (pm_actuator_gain of its step's pm_env_t, channel 0 = motor phase) and turns a joint's bridge
    off [board] drive_timeout (10 ms) after its last JOINT_DRIVE. A Python
    joint 3 drives 1000 mA at ticks 0..99 and then goes quiet; phase U of
    joint 3 is open at 30..59 ms. Trajectory column i3_mA (current that
    flowed; the row at t = (k+1) ms is step k)."""
    import csv

    from hil_bridge.faults import FaultScript

    script = FaultScript.build([{"class": "actuator_loss", "node": 3, "channel": "motor_phase",
                                 "gain": 0.0, "at_ms": 30, "duration_ms": 30}], seed=1)
    rules = script.write_rules(tmp_path / "rules.flt", ports={"j3": 1})
    drive = struct.pack("<hhhBB", 1000, 0, 0, 1, 3)

    def on_tick(k: int) -> tuple[list[can.Message], int]:
        if k >= 100:
            return [], 0
        return [can.Message(arbitration_id=0x1F010200, is_extended_id=True, data=drive)], 0

    j3 = PyParticipant(derive_channel(run_base, 1), 3, kind=KIND["joint"], on_tick=on_tick)
    j3.start()
    p = plant(bin_path, procs, run_base, ["j3:joint:3:1"], tmp_path, "--faults", str(rules),
              "--params", str(ARM_PARAMS), "--log", str(tmp_path / "traj.csv"), duration=0.2,
              model="youbot_arm")
    rc, err = finish(p)
    j3.join(WAIT_S)
    assert rc == 0 and j3.error is None, (err, j3.error)
    rows = {round(float(r["t_s"]) * 1000): float(r["i3_mA"])
            for r in csv.DictReader(open(tmp_path / "traj.csv"))}
    assert all(rows[t] == 1000 for t in range(1, 31)), rows
    window = [rows[t] for t in range(31, 61)]
    assert all(0 <= i <= 1000 for i in window) and sum(window) / len(window) < 900, window
    assert all(rows[t] == 1000 for t in range(61, 110)), rows
    assert all(rows[t] == 0 for t in range(110, 201)), rows
    act = next(f for f in summary(tmp_path)["faults"] if f["class"] == "actuator_loss")
    assert act["first_tick"] == 30 and act["last_tick"] == 59


def test_port_filter(bin_path, procs, run_base, tmp_path):
    """--port-filter: the port gets only the routed frames its filters pass (a standard
    filter passes no extended frame); the bus log and the monitor still get all."""
    a_frames = [frame(0x100), frame(0x101), frame(0x200), frame(0x100, ext=True),
                frame(0x00100000, ext=True)]
    a = PyParticipant(derive_channel(run_base, 1), 10,
                      on_tick=lambda k: (a_frames if k == 3 else [], 0))
    b = PyParticipant(derive_channel(run_base, 2), 11, on_tick=lambda k: ([], 0))
    mon = Monitor(derive_channel(run_base, 0))
    for t in (a, b, mon):
        t.start()
    p = plant(bin_path, procs, run_base, ["a:host:10:1", "b:host:11:1"], tmp_path,
              "--port-filter", "b=100:7FE,100000:1FFFFFFF", duration=0.01)
    rc, err = finish(p)
    a.join(WAIT_S)
    b.join(WAIT_S)
    mon.done.set()
    mon.join(WAIT_S)
    assert rc == 0, err
    assert a.error is None and b.error is None
    assert sorted((m.arbitration_id, m.is_extended_id) for m in b.received) == [
        (0x100, False), (0x101, False), (0x00100000, True)]
    assert len(read_buslog(tmp_path / "bus.log")) == 5
    assert len(mon.frames) == 5
    s = summary(tmp_path)
    assert (port(s, "b")["app_out"], port(s, "b")["app_filtered"]) == (3, 2)
    assert (port(s, "a")["app_out"], port(s, "a")["app_filtered"]) == (0, 0)


@pytest.mark.parametrize("spec,msg", [
    ("nope=100:7FF", "of a --participant"),
    ("a=100", "bad ID"),
    ("a=100:7FG", "bad MASK"),
    ("a=20000000:7FF", "bad ID"),
])
def test_port_filter_bad_input(bin_path, run_base, spec, msg):
    r = subprocess.run([str(bin_path("plant")), "--model", "null", "--base", run_base,
                        "--participant", "a:host:10:1", "--port-filter", spec],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    assert msg in r.stderr and len(r.stderr.strip().splitlines()) == 1
