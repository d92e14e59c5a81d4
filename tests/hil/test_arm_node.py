"""The flashed joint images in the loop: ``build/arm/joint_ctrl.elf`` (the real
board) and ``joint_ctrl_pil.elf`` (processor in the loop) on ``arm_node``.

* ``hil run youbot-ptp --firmware arm-pil`` (PID mode) against the native run
  of the same scenario: the same job is done, and the bus log and the
  trajectory are the native run's byte for byte (docs/board.md "Native and ARM
  runs compared");
* ``--firmware arm``, the real board (encoder timer, halls, ADC and PWM fed by
  the plant through the emulated peripherals, the board model outside the
  image): the same job, the trajectory within a bound of the native run's,
  the bus log's differences the ones docs/board.md explains;
* the CPU load of the image on the real chip (``cpu_load_max`` per node in
  ``summary.json``) and the budget of its control and current steps;
* PyTrinamic (unmodified) sets and stores a parameter on an emulated image,
  which still has it after a restart of the image (flash sectors in a file);
* faults on the image: a frozen core is reset by its watchdog; a power cut
  half way through a flash write leaves a store the image boots from.

Builds the images as ``make firmware`` does; needs ``libunicorn-dev`` (arm_node). Run:
``tools/in_netns .venv/bin/pytest -q tests/hil/test_arm_node.py``.
"""

from __future__ import annotations

import csv
import fcntl
import json
import os
import subprocess
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from helpers import hil_run

from hil_bridge.paths import REPO

pytestmark = [pytest.mark.hil, pytest.mark.timeout(600)]

SCENARIO = "examples/youbot-ptp.toml"
#: wall deadline per tick: this machine is shared, a loaded host must not fail a
#: lockstep run (sim time, not wall time, is what the runs compare)
DEADLINE = "time.deadline_ms=60000"
#: CPU budget of the image's own steps, fraction of the step on the 168 MHz chip
STEP_BUDGET = 0.5
#: the whole image (with the PIL board model): no tick may overrun
TICK_BUDGET = 1.0
#: the real board's run against the native one (docs/board.md "The real board
#: against native"): joint angles at every tick (rad; measured up to 0.0085)
BOARD_Q_BOUND_RAD = 0.02
#: a joint's move starts within this many ticks of the native run's (a frame
#: that arrives after the tick's control step waits for the next one)
BOARD_START_TICKS = 1
#: the image's clock starts in its boot, before the run: its heartbeats lead
#: the native node's by up to the boot (arm_node --boot-ms, 10)
BOOT_MS = 10


def build_arm_images(build_dir: Path) -> Path:
    """``BUILD/arm``, (re)built as ``make firmware`` does, under the lock
    tests/board/test_board.py takes for the same tree."""
    arm = build_dir / "arm"
    lock = os.open(build_dir / f".{arm.name}.lock", os.O_CREAT | os.O_RDWR, 0o644)
    try:
        fcntl.flock(lock, fcntl.LOCK_EX)
        for argv in (["cmake", "-S", str(REPO), "-B", str(arm), "-G", "Ninja",
                      f"-DCMAKE_TOOLCHAIN_FILE={REPO / 'cmake' / 'arm-none-eabi.cmake'}"],
                     ["cmake", "--build", str(arm)]):
            r = subprocess.run(argv, capture_output=True, text=True, timeout=600)
            assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    finally:
        os.close(lock)
    return arm


@pytest.fixture(scope="session")
def arm_elf(build_dir: Path) -> Path:
    """``BUILD/arm/joint_ctrl.elf``, the real board's image."""
    return build_arm_images(build_dir) / "joint_ctrl.elf"


def run_ptp(build_dir: Path, out: Path, *extra: str, mode: str = "pid") -> dict:
    """youbot-ptp in one mode, no reference replay; its summary."""
    r = hil_run(build_dir, SCENARIO, "--modes", mode, "--no-reference", "--quiet",
                "--out", str(out), "--set", DEADLINE, *extra, timeout=540)
    assert r.returncode == 0, r.stderr
    return json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def runs(build_dir, bin_path, arm_elf, tmp_path_factory) -> dict[str, tuple[dict, Path]]:
    """youbot-ptp PID natively and on the two images (arm-pil, arm); v-ramp
    natively and on the real board (``native-vramp``, ``arm-vramp``)."""
    bin_path("arm_node")
    bin_path("arm_joint_pil")
    root = tmp_path_factory.mktemp("arm_runs")
    out = {}
    for fw, mode in (("native", "pid"), ("arm-pil", "pid"), ("arm", "pid"), ("native", "vramp"),
                     ("arm", "vramp")):
        key = fw if mode == "pid" else f"{fw}-{mode}"
        extra = () if fw == "native" else ("--firmware", fw)
        out[key] = (run_ptp(build_dir, root / key, *extra, mode=mode), root / key / mode)
    return out


def _trajectory(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path) as f:
        rows = csv.reader(line for line in f if not line.startswith("#"))
        head = next(rows)
        return head, np.array([[float(x) for x in r] for r in rows])


def _frames(path: Path, until_s: float) -> list[tuple[str, str]]:
    out = []
    for line in path.read_text().splitlines():
        t, src, frame = line.split()
        if float(t.strip("()")) > until_s:
            break
        out.append((src, frame))
    return out


@pytest.mark.parametrize("fw", ["arm-pil", "arm"])
def test_arm_run_does_the_job(runs, fw):
    """Every joint of the ARM run reaches its goal; the host saw the image's
    firmware version (so the bus, TMCL and the control loop work end to end)."""
    s, d = runs[fw]
    assert s["end"]["pid"] == "host_done"
    host = json.loads((d / "host_result.json").read_text())
    assert host["job_done"] and host["firmware"] == ["1610V200"] * 5
    goal = [45.0, 50.0, 45.0, 45.0, 45.0]
    assert np.allclose(host["end_measured_deg"], goal, atol=0.1)
    for j in range(1, 6):
        st = json.loads((d / f"joint{j}.arm.json").read_text())
        assert st["lockup"] is None and st["resets_iwdg"] == 0
        assert st["can_rx_overruns"] == 0
        if fw == "arm-pil":
            # one control step per tick after boot, 20 current steps each
            assert st["control_steps"] - st["load_ticks"] in (0, 1)
            assert st["current_steps"] == 20 * st["control_steps"]
        else:
            assert st["overcurrent_trips"] == 0  # 5.6 A peak, the trip at 15 A
            assert st["adc_conversions"] == st["tim1_updates"] >= 20 * st["ticks"]
            # the real board steps from its PWM clock from boot on (10 ms before
            # the run): one control step per 20 current steps (the first ones
            # before the first control step, up to 19 after the last)
            assert st["load_ticks"] == st["ticks"]
            assert 0 <= st["control_steps"] - st["ticks"] <= 10
            assert 0 <= st["current_steps"] - 20 * st["control_steps"] < 20 + 2


def test_arm_pil_run_is_the_native_run_byte_for_byte(runs):
    """The bus log and the trajectory of the PIL image's run are those of the
    native run, byte for byte (docs/board.md "Native and ARM runs compared"
    says why they can be: same frames, same ticks, same arithmetic); and the
    move starts at the same tick, the check that would still hold if not."""
    nat, arm = runs["native"][1], runs["arm-pil"][1]
    head, qa = _trajectory(nat / "trajectory.csv")
    _, qb = _trajectory(arm / "trajectory.csv")
    for j in range(1, 6):
        i = head.index(f"q{j}_rad")
        start_a = int(np.argmax(np.abs(qa[:, i] - qa[0, i]) > 0.01))
        start_b = int(np.argmax(np.abs(qb[:, i] - qb[0, i]) > 0.01))
        assert start_a == start_b, (j, start_a, start_b)
    frames_a, frames_b = _frames(nat / "bus.log", 1e9), _frames(arm / "bus.log", 1e9)
    assert len(frames_a) > 1000
    first = next((k for k, (x, y) in enumerate(zip(frames_a, frames_b, strict=False)) if x != y),
                 None)
    assert first is None and len(frames_a) == len(frames_b), f"first difference at frame {first}"
    assert (nat / "trajectory.csv").read_bytes() == (arm / "trajectory.csv").read_bytes()


@pytest.mark.parametrize("mode", ["pid", "vramp"])
def test_real_board_run_against_native(runs, mode):
    """The real board's run (its encoder timer, halls, ADC and PWM fed by the
    plant, the board model behind TIM1 and the ADC) against the native run,
    in PID and in v-ramp mode: the job done, the end angles within 0.1 deg;
    every joint angle within BOARD_Q_BOUND_RAD at every tick, each move
    starting within BOARD_START_TICKS (not the "position reached" ticks: a
    threshold on a slow approach, they move by hundreds of ticks with the
    control step's phase); on the bus the same frames (each id as often, but for
    the one heartbeat the image's earlier clock may add), the joints'
    heartbeats leading by less than the boot. Why not identical: docs/board.md
    "The real board against native"."""
    sfx = "" if mode == "pid" else f"-{mode}"
    (sn, nat), (sa, arm) = runs[f"native{sfx}"], runs[f"arm{sfx}"]
    head, qa = _trajectory(nat / "trajectory.csv")
    _, qb = _trajectory(arm / "trajectory.csv")
    n = min(len(qa), len(qb))
    assert n > 1900
    for j in range(1, 6):
        i = head.index(f"q{j}_rad")
        err = float(np.max(np.abs(qa[:n, i] - qb[:n, i])))
        assert err < BOARD_Q_BOUND_RAD, (j, err)
        start_a = int(np.argmax(np.abs(qa[:, i] - qa[0, i]) > 0.01))
        start_b = int(np.argmax(np.abs(qb[:, i] - qb[0, i]) > 0.01))
        assert abs(start_a - start_b) <= BOARD_START_TICKS, (j, start_a, start_b)
    assert sa["end"][mode] == "host_done"
    ha, hb = sn["runs"][mode]["host"], sa["runs"][mode]["host"]
    assert hb["job_done"] and np.allclose(hb["end_measured_deg"], ha["end_measured_deg"], atol=0.1)
    assert ha["move_tick"] == hb["move_tick"]
    until = min(qa[n - 1, 0], qb[n - 1, 0])
    fa, fb = _frames(nat / "bus.log", until), _frames(arm / "bus.log", until)
    ca = Counter(f.split("#")[0] for _, f in fa)
    cb = Counter(f.split("#")[0] for _, f in fb)
    assert set(ca) == set(cb)
    for k in ca:
        assert cb[k] - ca[k] in ((0, 1) if k.startswith("70") else (0,)), (k, ca[k], cb[k])
    for j in range(1, 6):
        ta = [t for t, f in _timed(nat / "bus.log") if f.startswith(f"70{j}#05")]
        tb = [t for t, f in _timed(arm / "bus.log") if f.startswith(f"70{j}#05")]
        assert 0 <= ta[0] - tb[0] < BOOT_MS / 1000, (j, ta[0], tb[0])


def _timed(path: Path) -> list[tuple[float, str]]:
    return [(float(t.strip("()")), f) for t, _, f in (ln.split() for ln in
                                                     path.read_text().splitlines())]


@pytest.mark.parametrize("fw", ["arm-pil", "arm"])
def test_cpu_load_in_summary_and_within_budget(runs, fw):
    """``cpu_load_max`` per node in summary.json (fraction of 168 MHz over a 1 ms
    tick) and plotted per tick; the image's 1 ms control step and 50 us current
    step (on the real board: the ADC interrupt's step) use at most STEP_BUDGET
    of their period, and no tick overruns."""
    s, d = runs[fw]
    assert sorted(s["cpu_load_max"]) == [f"joint{j}" for j in range(1, 6)]
    for name, load in s["cpu_load_max"].items():
        st = json.loads((d / f"{name}.arm.json").read_text())
        assert 0.0 < load == st["cpu_load_max"] < TICK_BUDGET
        assert 0.0 < st["control_step_load_max"] < STEP_BUDGET
        assert 0.0 < st["current_step_load_max"] < STEP_BUDGET
        assert sum(st["cpu_load_hist_pct"]) == st["load_ticks"]
    assert "cpu_load_max" not in runs["native"][0]
    # plotted: cpu_load.png from the per-tick series
    assert Path(s["figures"]["cpu_load"]) == d.parent / "cpu_load.png"
    assert (d.parent / "cpu_load.png").stat().st_size > 10000
    st = json.loads((d / "joint1.arm.json").read_text())
    assert len(st["cpu_load_per_tick"]) == st["load_ticks"]
    assert max(st["cpu_load_per_tick"]) == pytest.approx(st["cpu_load_max"], abs=1e-4)


def test_joint_io_needs_the_joint(bin_path, arm_elf):
    """--joint-io without --joint (which motor?): one error line, exit 2."""
    r = subprocess.run([str(bin_path("arm_node")), "--elf", str(arm_elf), "--joint-io"],
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [
        "arm_node: error: --joint-io needs --joint N (the motor of joint N)"]


# ---- the image alone on its port: TMCL, restart, faults ---------------------------

def _start(bin_path, elf: Path, ch: str, *args: str) -> subprocess.Popen:
    return subprocess.Popen([str(bin_path("arm_node")), "--bus", ch, "--realtime",
                             "--elf", str(elf), "--joint", "2", *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def _stop(p: subprocess.Popen) -> str:
    p.terminate()
    try:
        _, err = p.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        p.kill()
        _, err = p.communicate()
    return err


@pytest.fixture
def channel() -> Iterator[str]:
    from hil_bridge import bus as hb
    from hil_bridge.bus import derive_channel

    base = hb.run_base("udp_multicast")
    try:
        yield derive_channel(base, 1)
    finally:
        hb.release_base(base)


def test_pytrinamic_stores_a_parameter_that_survives_a_restart(bin_path, arm_elf, channel,
                                                               tmp_path):
    """SAP + STAP over PyTrinamic's own TMCL interface on the emulated image
    (flash program and sector erase through the modelled flash interface, the
    CPU stalled meanwhile), then a new arm_node on the same flash file reads
    the stored value back."""
    from hil_bridge.bus import open_bus
    from hil_bridge.vehicles.youbot.driver import pytrinamic_interface

    flash = tmp_path / "j2.flash"
    stats = tmp_path / "j2.json"
    bus = open_bus(channel)
    try:
        for round_ in (1, 2):
            p = _start(bin_path, arm_elf, channel, "--flash", str(flash), "--stats", str(stats))
            try:
                iface = pytrinamic_interface(bus, joint=2, timeout_s=5.0)
                end = time.monotonic() + 30
                while True:  # the image boots (and answers) within a few ms of emulated time
                    try:
                        version = iface.get_version_string()
                        break
                    except Exception:
                        if time.monotonic() > end:
                            raise
                assert version == "1610V200"
                if round_ == 1:
                    assert iface.get_axis_parameter(4, 0) == 4000  # factory max speed
                    # three commits: slots 0 and 1 (blank), then slot 0 again (erase)
                    for v in (3000, 3100, 3210):
                        iface.set_axis_parameter(4, 0, v)
                        iface.store_axis_parameter(4, 0)
                    assert iface.get_axis_parameter(4, 0) == 3210
                else:
                    assert iface.get_axis_parameter(4, 0) == 3210  # from flash
            finally:
                bus.set_filters(None)
                _stop(p)
            st = json.loads(stats.read_text())
            if round_ == 1:
                assert st["flash_erases"] >= 1 and st["flash_programs"] >= 1
    finally:
        bus.shutdown()


def _arm_run_with(build_dir: Path, out: Path, joint1_opts: str, duration_s: float,
                  fw: str = "arm") -> dict:
    """youbot-ptp (PID) on the ARM images (``--firmware fw``), joint 1 with extra
    node options."""
    text = (REPO / SCENARIO).read_text()
    text = text.replace("options = { joint = 1 }", f"options = {{ joint = 1, {joint1_opts} }}", 1)
    out.mkdir(parents=True)
    scn = out / "youbot-ptp.toml"
    scn.write_text(text)
    r = hil_run(build_dir, str(scn), "--modes", "pid", "--no-reference", "--quiet",
                "--firmware", fw, "--out", str(out), "--set", DEADLINE,
                "--set", f"duration_s={duration_s}", timeout=540)
    stats = out / "pid" / "joint1.arm.json"
    assert stats.is_file(), r.stderr
    return {"rc": r.returncode, "stderr": r.stderr, "stats": json.loads(stats.read_text())}


@pytest.mark.parametrize("fw", ["arm", "arm-pil"])
def test_block_counts_are_the_instructions_executed(build_dir, arm_elf, tmp_path, fw):
    """The cycle count per translation block (docs/board.md "Time") counts what
    a per-instruction hook counts: with ``--count-check`` (node option
    ``count_check``) joint 1 recounts every instruction with a code hook beside
    the block hook; every instruction the block hook counted was hooked or
    skipped by a failed IT condition (no hook call; the M4 spends its cycle on
    it too), none else. And the recount changes nothing: the run, its bus and
    joint 1's counters are those of the same run without it (so the inline fast
    path of the block hook counts as its general path does). On both images:
    the real board enters its ADC interrupt inside the block hook 20 times per
    ms."""
    check = _arm_run_with(build_dir, tmp_path / "check", "count_check = true", 0.4, fw)
    plain = _arm_run_with(build_dir, tmp_path / "plain", "count_check = false", 0.4, fw)
    assert check["rc"] == plain["rc"] == 0, check["stderr"] + plain["stderr"]
    c, p = check["stats"], plain["stats"]
    assert c["count_mismatches"] == 0
    assert c["instructions_it_skipped"] > 0
    assert c["instructions"] == c["instructions_hooked"] + c["instructions_it_skipped"]
    assert c["instructions"] > 10_000_000 and c["control_steps"] > 300
    for k in ("instructions", "cycles", "busy_cycles", "irqs", "slices", "control_steps",
              "current_steps", "control_step_cycles_max", "current_step_cycles_max",
              "cpu_load_per_tick", "can_tx", "can_rx"):
        assert c[k] == p[k], k
    assert "instructions_hooked" not in p
    # the sleeps an interrupt ends (the real board's 20 per ms) are served in
    # the block hook: about one uc_emu_start per tick (its end), not one per
    # wake-up
    assert c["slices"] < 2 * c["ticks"], (c["slices"], c["ticks"])
    for f in ("trajectory.csv", "bus.log"):
        assert ((tmp_path / "check" / "pid" / f).read_bytes()
                == (tmp_path / "plain" / "pid" / f).read_bytes()), f


def test_frozen_core_is_reset_by_its_watchdog(build_dir, arm_elf, tmp_path):
    """--freeze-at-ms: the core stops at 200 ms; the IWDG (1 s, emulated LSI)
    resets the chip once, which boots again (RCC_CSR.IWDGRSTF)."""
    res = _arm_run_with(build_dir, tmp_path / "freeze", "freeze_at_ms = 200", 1.6)
    st = res["stats"]
    assert st["resets_iwdg"] == 1, res["stderr"]
    # the boot again: a second run of the control steps' start-up
    assert st["control_steps"] > 0


def _tmcl_ready(iface, timeout_s: float = 30.0) -> None:
    end = time.monotonic() + timeout_s
    while True:
        try:
            assert iface.get_version_string() == "1610V200"
            return
        except (ConnectionError, OSError):
            if time.monotonic() > end:
                raise


def test_power_cut_during_a_flash_write_keeps_the_old_value(bin_path, arm_elf, channel, tmp_path):
    """--power-cut-at-op: the power goes half way through the 50th flash
    program of a STAP (the new slot half written), the chip powers up again;
    the store falls back to the older slot (CRC), and a later STAP works."""
    from hil_bridge.bus import open_bus
    from hil_bridge.vehicles.youbot.driver import pytrinamic_interface

    flash = tmp_path / "j2.flash"
    stats = tmp_path / "j2.json"
    bus = open_bus(channel)
    try:
        for round_, extra in ((1, ()), (2, ("--power-cut-at-op", "50")), (3, ())):
            p = _start(bin_path, arm_elf, channel, "--flash", str(flash), "--stats", str(stats),
                       *extra)
            try:
                iface = pytrinamic_interface(bus, joint=2, timeout_s=2.0)
                _tmcl_ready(iface)
                if round_ == 1:
                    iface.set_axis_parameter(4, 0, 3000)
                    iface.store_axis_parameter(4, 0)
                elif round_ == 2:
                    iface.set_axis_parameter(4, 0, 3100)
                    with pytest.raises(ConnectionError):
                        iface.store_axis_parameter(4, 0)  # no reply: the power went
                    _tmcl_ready(iface)  # booted again
                    assert iface.get_axis_parameter(4, 0) == 3000
                else:
                    assert iface.get_axis_parameter(4, 0) == 3000
                    iface.set_axis_parameter(4, 0, 3210)
                    iface.store_axis_parameter(4, 0)
                    assert iface.get_axis_parameter(4, 0) == 3210
            finally:
                bus.set_filters(None)
                _stop(p)
            st = json.loads(stats.read_text())
            assert st["resets_power"] == (1 if round_ == 2 else 0)
    finally:
        bus.shutdown()


def test_heli_mission_on_the_flight_image(build_dir, bin_path, arm_elf, tmp_path):
    """``hil run heli-mission --firmware arm``: build/arm/flight_ctrl.elf flies
    the square mission; its bus log and trajectory are the native flight
    controller's byte for byte, and its CPU load (per 10 ms step) is in
    summary.json and within budget."""
    bin_path("arm_flight")
    out = {}
    for fw in ("native", "arm"):
        r = hil_run(build_dir, "heli-mission", "--firmware", fw, "--quiet", "--no-plots",
                    "--out", str(tmp_path / fw), "--set", DEADLINE, timeout=540)
        assert r.returncode == 0, r.stderr
        out[fw] = json.loads((tmp_path / fw / "summary.json").read_text())
    nat, arm = out["native"], out["arm"]
    assert arm["outcome"] == nat["outcome"] == "success"
    assert arm["points_reached"] == nat["points_reached"] == arm["points_total"]
    for f in ("trajectory.csv", "bus.log"):
        assert (tmp_path / "native" / f).read_bytes() == (tmp_path / "arm" / f).read_bytes(), f
    assert 0.0 < arm["cpu_load_max"]["fc"] < STEP_BUDGET
    st = json.loads((tmp_path / "arm" / "fc.arm.json").read_text())
    assert st["lockup"] is None and st["resets_iwdg"] == 0 and st["can_rx_overruns"] == 0
