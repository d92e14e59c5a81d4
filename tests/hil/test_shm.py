"""shm ports (docs/transport.md "shm"): a run over ``--transport shm`` is the run
over udp_multicast byte for byte, the monitor stays on udp_multicast, a dead
node, a frozen node (deadline miss) or a killed plant is named and leaves no
segment behind, a stale segment
of a crashed run is replaced, bad names are one line.

The C side (rings, doorbells, locks) is ctest ``hcan_shm``.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import time
from pathlib import Path

import pytest
from helpers import REPO, cmdline, descendants, kill_tree, sim_time, wait_for

from hil_bridge import bus, shm
from hil_bridge.errors import BusError, ConfigError

pytestmark = [pytest.mark.hil, pytest.mark.timeout(300)]

GOLDEN = json.loads((REPO / "tests" / "golden" / "run_hashes.json").read_text())
CASES = {
    "youbot-ptp": ["youbot-ptp"],
    "heli-mission square": ["heli-mission", "--mission", str(REPO / "examples" / "square.fcl")],
}


@pytest.fixture
def shm_base():
    """An shm base (its monitor's udp slot held) unique among live runs."""
    base = bus.run_base("shm")
    yield base
    bus.release_base(base)


def _segments(base: str) -> list[str]:
    name = base.split(":", 1)[1]
    return sorted(f for f in os.listdir("/dev/shm") if f.startswith(name + "-"))


def _sha256(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _stale_segment(channel: str) -> None:
    """Leave ``channel``'s segment as a plant killed with SIGKILL leaves it."""
    pid = os.fork()
    if pid == 0:
        import ctypes

        b = ctypes.c_void_p()
        rc = shm.lib().hcan_open_ex(ctypes.byref(b), channel.encode(), 1, None)
        os.kill(os.getpid(), signal.SIGKILL) if rc == 0 else os._exit(1)
    _, st = os.waitpid(pid, 0)
    assert os.WIFSIGNALED(st), st


def test_shm_without_futex_waitv_is_the_same_run(hil_cli, shm_base, tmp_path, monkeypatch):
    """Where futex_waitv (Linux 5.16) is missing (Ubuntu 22.04's 5.15, valgrind) the
    ports wait with FUTEX_WAIT (``HCAN_SHM_NO_WAITV=1`` forces it): the same bytes."""
    monkeypatch.setenv("HCAN_SHM_NO_WAITV", "1")
    out = tmp_path / "run"
    r = hil_cli.run(*CASES["youbot-ptp"], "--out", str(out), "--base", shm_base,
                    "--transport", "shm", "--quiet", timeout=240)
    assert r.returncode == 0, r.stderr
    got = {rel: _sha256(out / rel) for rel in GOLDEN["youbot-ptp"]}
    assert got == GOLDEN["youbot-ptp"]
    assert _segments(shm_base) == []


@pytest.mark.parametrize("case", sorted(CASES))
def test_shm_run_is_the_udp_run(case, hil_cli, shm_base, tmp_path):
    """Over shm the bus logs and trajectories hash to the stored udp_multicast
    values (tests/golden/run_hashes.json); a stale segment on the first port (a
    crashed run's) is replaced; the monitor is on udp; nothing is left in /dev/shm."""
    _stale_segment(bus.derive_channel(shm_base, 1))
    assert len(_segments(shm_base)) == 1
    out = tmp_path / "run"
    r = hil_cli.run(*CASES[case], "--out", str(out), "--base", shm_base, "--transport", "shm",
                    "--quiet", timeout=240)
    assert r.returncode == 0, r.stderr
    got = {rel: _sha256(out / rel) for rel in GOLDEN[case]}
    diff = {rel: (GOLDEN[case][rel], h) for rel, h in got.items() if h != GOLDEN[case][rel]}
    assert not diff, f"{case} over shm: changed files (udp, shm): {diff}"
    mon = json.loads(next(out.rglob("monitor.json")).read_text())
    assert mon["channel"] == bus.monitor_of(shm_base)
    assert mon["channel"].startswith("udp_multicast:")
    summary = json.loads(next(out.rglob("plant_summary.json")).read_text())
    assert all(p["channel"].startswith("shm:") for p in summary["ports"][1:]), summary["ports"]
    assert _segments(shm_base) == []


def test_robot_move_same_over_both_transports(hil_cli, run_base, shm_base, tmp_path):
    """robot-move slot to slot (11 processes): the same bus log and trajectory."""
    outs = {}
    for name, base, transport in (("udp", run_base, "udp_multicast"),
                                  ("shm", shm_base, "shm")):
        outs[name] = tmp_path / name
        r = hil_cli.run("robot-move", "--out", str(outs[name]), "--base", base, "--transport",
                        transport, "--quiet", timeout=240)
        assert r.returncode == 0, r.stderr
    for rel in ("bus.log", "trajectory.csv"):
        assert _sha256(outs["udp"] / rel) == _sha256(outs["shm"] / rel), rel
    assert _segments(shm_base) == []


def _start_long(hil_cli, base: str, out: Path, *extra: str):
    p = hil_cli.start("youbot-ptp", "--out", str(out), "--base", base, "--transport", "shm",
                      "--set", "duration_s=600", "--set", "host.options.settle_hold_s=600",
                      *extra, "--modes", "vramp", "--no-reference", "--quiet")
    traj = out / "vramp" / "trajectory.csv"
    try:
        wait_for(lambda: sim_time(traj) > 0.3 or p.poll() is not None, 60, "the run to start")
    except AssertionError:
        kill_tree(p)
        raise
    assert p.poll() is None, p.stderr.read() if p.stderr else ""
    return p, descendants(p.pid)


def test_dead_node_on_shm_is_named(hil_cli, shm_base, tmp_path):
    """A joint node killed mid-run: the plant sees it (pidfd beside the futex wait),
    the run names it; the plant unlinks every segment."""
    p, kids = _start_long(hil_cli, shm_base, tmp_path / "dead")
    try:
        j3 = [k for k in kids if "--joint\x003" in "\x00".join(cmdline(k))]
        assert len(j3) == 1
        t0 = time.monotonic()
        os.kill(j3[0], signal.SIGKILL)
        _, err = p.communicate(timeout=30)
        elapsed = time.monotonic() - t0
    finally:
        kill_tree(p)
    assert p.returncode not in (0, None)
    line = [ln for ln in err.splitlines() if "error" in ln]
    assert len(line) == 1 and "node joint3" in line[0] and "killed by SIGKILL" in line[0], err
    assert elapsed < 10, elapsed
    assert _segments(shm_base) == []


def test_frozen_node_on_shm_is_a_deadline_miss(hil_cli, shm_base, tmp_path):
    """A joint node stopped (SIGSTOP) mid-run: its SIM_ACK never takes the run's
    ACK countdown to 0, and the plant's deadline still names it and the tick."""
    p, kids = _start_long(hil_cli, shm_base, tmp_path / "stop", "--set", "time.deadline_ms=300")
    try:
        j2 = [k for k in kids if "--joint\x002" in "\x00".join(cmdline(k))]
        assert len(j2) == 1
        os.kill(j2[0], signal.SIGSTOP)
        _, err = p.communicate(timeout=30)
    finally:
        kill_tree(p)
    assert p.returncode not in (0, None)
    line = [ln for ln in err.splitlines() if "error" in ln]
    assert len(line) == 1 and "deadline miss: node joint2 tick " in line[0], err
    assert _segments(shm_base) == []


def test_killed_plant_leaves_no_segment(hil_cli, shm_base, tmp_path):
    """The plant SIGKILLed: its nodes see the plant gone (not a hang), the run ends
    with one error line, and its teardown unlinks the segments the plant could not."""
    p, kids = _start_long(hil_cli, shm_base, tmp_path / "plant")
    try:
        plant = [k for k in kids if cmdline(k)[:1] and cmdline(k)[0].endswith("/plant")]
        assert len(plant) == 1
        assert len(_segments(shm_base)) == 6  # five joints and the host
        os.kill(plant[0], signal.SIGKILL)
        _, err = p.communicate(timeout=30)
    finally:
        kill_tree(p)
    assert p.returncode not in (0, None)
    assert "plant killed by SIGKILL" in err, err
    assert _segments(shm_base) == []
    gone = [(f.name, f.read_text().strip().splitlines()[-1:])
            for f in (tmp_path / "plant").rglob("joint*.log")]
    assert gone and all(last == ["joint_ctrl: error: bus receive: the plant is gone (its port "
                                 "closed)"] for _, last in gone), gone


def test_bad_and_busy_names(hil_cli, shm_base, tmp_path, bin_path):
    for bad, why in (("shm:a/b", "bad name"), ("shm:x?port=1", "takes no options"),
                     ("shm:", "missing segment name")):
        with pytest.raises(ConfigError, match=why):
            bus.parse_channel(bad)
        r = hil_cli.run("youbot-ptp", "--out", str(tmp_path / "bad"), "--base", bad,
                        "--transport", "shm", "--quiet")
        assert r.returncode == 2, r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and why in r.stderr, r.stderr
    with pytest.raises(ConfigError, match="names no monitor slot"):
        bus.monitor_of("shm:mine")
    # a port held by a live plant: a second plant says so and exits 2
    ch = bus.derive_channel(shm_base, 1)
    import subprocess

    first = subprocess.Popen([str(bin_path("plant")), "--model", "null", "--monitor",
                              bus.monitor_of(shm_base), "--participant",
                              f"joint1:joint:1:1:{ch}", "--duration-s", "60"],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        wait_for(lambda: bool(_segments(shm_base)) or first.poll() is not None, 10,
                 "the first plant's segment")
        assert first.poll() is None, first.stderr.read() if first.stderr else ""
        second = subprocess.run([str(bin_path("plant")), "--model", "null", "--monitor",
                                 bus.monitor_of(shm_base), "--participant",
                                 f"joint1:joint:1:1:{ch}", "--duration-s", "1"],
                                capture_output=True, text=True, timeout=30)
        assert second.returncode == 2, second.stderr
        assert "in use by another live plant" in second.stderr, second.stderr
        # and a second participant on a held port is refused, not mixed in
        a = shm.ShmBus(ch)
        try:
            a.send_raw_many([(0x123, False, b"\x01")])  # attaches
            with pytest.raises(BusError, match="another live participant"):
                shm.ShmBus(ch)
        finally:
            a.shutdown()
    finally:
        first.terminate()
        first.wait(timeout=10)
    assert _segments(shm_base) == []


def test_shm_bus_is_a_python_can_bus(shm_base):
    """hil_bridge.shm.ShmBus against the plant's side of a port (the C library through
    the same binding): python-can Message meaning both ways, raw calls, stats."""
    import ctypes

    import can

    so = shm.lib()
    ch = bus.derive_channel(shm_base, 3)
    plant = ctypes.c_void_p()
    assert so.hcan_open_ex(ctypes.byref(plant), ch.encode(), 1, None) == 0
    b = None
    try:
        b = bus.open_bus(ch)
        assert isinstance(b, shm.ShmBus)
        assert b.recv(0) is None  # attaches; nothing yet
        f = shm._Frame()
        sent = [can.Message(arbitration_id=0x1ABCDEF0, is_extended_id=True, data=b"\x01\x02"),
                can.Message(arbitration_id=0x123, is_extended_id=False, is_remote_frame=True,
                            dlc=4),
                can.Message(arbitration_id=0x7FF, is_extended_id=False, data=bytes(range(8)))]
        for m in sent:
            b.send(m)
        got = []
        while so.hcan_recv(plant, ctypes.byref(f), 0) == 1:
            got.append((f.id, f.dlc, bytes(f.data[:f.dlc])))
        assert got == [(shm.EFF_FLAG | 0x1ABCDEF0, 2, b"\x01\x02"),
                       (shm.RTR_FLAG | 0x123, 4, bytes(4)),
                       (0x7FF, 8, bytes(range(8)))]
        # plant -> participant: timestamps are the sender's wall clock
        t0 = time.time()
        frames = (shm._Frame * 2)()
        frames[0].id, frames[0].dlc = shm.ERR_FLAG | 0x4, 8
        frames[1].id, frames[1].dlc = shm.EFF_FLAG | 0x100, 1
        frames[1].data[0] = 0x5A
        assert so.hcan_send_many(plant, frames, 2) == 2
        e = b.recv(1.0)
        assert e is not None and e.is_error_frame and e.arbitration_id == 4 and e.dlc == 8
        assert t0 - 1 <= e.timestamp <= time.time() + 1
        assert b.recv_raw(1.0) == (0x100, True, b"\x5a")
        src = b.last_source()
        assert src != 0
        assert so.hcan_send_many(plant, frames, 2) == 2
        # the raw calls give what the host's udp path gives: id, extended, data
        assert b.recv_raw_many(1.0) == [(0x4, False, bytes(8), src),
                                        (0x100, True, b"\x5a", src)]
        assert b.recv_raw_many(0.01) == []
        assert b.stats()["rx_frames"] == 4
        b.send_raw_many([(0x200 + i, False, bytes([i & 0xFF])) for i in range(600)])  # > a chunk
        n = 0
        while so.hcan_recv(plant, ctypes.byref(f), 0) == 1:
            assert f.id == 0x200 + n and f.data[0] == n & 0xFF
            n += 1
        assert n == 600
    finally:
        if b is not None:
            b.shutdown()
        so.hcan_close(plant)
    assert _segments(shm_base) == []
    with pytest.raises(ConfigError, match="bad name"):
        shm.ShmBus("shm:a/b")


def test_bench_transport_has_shm_and_pipe(build_dir):
    """``hil bench transport --json``: shm loses nothing (a full ring holds the sender
    back), and its lockstep figures and the pipe probe's are there."""
    import subprocess
    import sys

    env = dict(os.environ, HIL_BUILD_DIR=str(build_dir))
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "bench", "transport", "--json",
                        "--pings", "100", "--frames", "5000", "--ticks", "200"],
                       capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    s = res["shm"]
    assert s["base"].startswith("shm:") and s["one_way_lost"] == 0
    assert 0 < s["rtt_median_us"] <= s["rtt_p99_us"]
    for k in ("lockstep_n1", "lockstep_n5", "lockstep_n1_cpu0", "lockstep_n5_cpu0"):
        assert s[f"{k}_ticks_per_s"] > 0 and res["pipe"][f"{k}_ticks_per_s"] > 0
    assert _segments(s["base"]) == []


def test_shm_run_as_ordinary_user():
    """A non-root user's run over shm (the user made the way test_nonroot.py makes
    one): it runs, its ports were shm, its segments are gone at the end."""
    import shutil
    import subprocess
    import tempfile

    from test_nonroot import IN_NETNS, NOBODY, _as_user, _env, _python

    from hil_bridge import netns

    home = Path(tempfile.mkdtemp(prefix="hil-nonroot-shm-"))
    try:
        if netns.is_root():
            os.chown(home, NOBODY, NOBODY)
        prefix = _as_user()
        py, env = _python(prefix, _env(home))
        out = home / "out"
        r = subprocess.run(
            [*prefix, str(IN_NETNS), *py, "-m", "hil_bridge.cli", "run", "youbot-ptp",
             "--out", str(out), "--quiet", "--set", "duration_s=0.5", "--transport", "shm",
             "--modes", "vramp", "--no-reference"],
            env=env, cwd=home, capture_output=True, text=True, timeout=240)
        assert r.returncode == 0, r.stdout + r.stderr
        ps = json.loads((out / "vramp" / "plant_summary.json").read_text())
        chans = [p["channel"] for p in ps["ports"][1:]]
        assert chans and all(c.startswith("shm:") for c in chans)
        assert not [c for c in chans if os.path.exists("/dev/shm/" + c[4:])]
    finally:
        shutil.rmtree(home, ignore_errors=True)
