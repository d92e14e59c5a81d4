"""A run you can trust (issue 18): the attacks a stranger in a run's network
namespace can make with a plain socket (tests/hil/trust_attack.py) are dropped,
counted, and end the run with the integrity status (5), one line and an
``integrity`` block in ``summary.json``; the physics they aimed at did not move
(the trajectory is the clean run's, byte for byte).

Each attack lands inside a lockstep tick: the host script that sends it is a
participant, so the plant waits for it (no wall-clock race)."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import test_hub
from helpers import REPO, hil_env, hil_start, wait_progress

from hil_bridge import bus
from hil_bridge.bus import derive_channel

pytestmark = pytest.mark.hil
procs = test_hub.procs  # test_hub's fixture: processes killed and reaped after the test


@pytest.fixture(scope="module")
def run_base_module() -> Iterator[str]:
    """One udp_multicast base for this module's runs (one at a time)."""
    base = bus.run_base("udp_multicast")
    yield base
    bus.release_base(base)

ATTACK_AT = 100
#: youbot-ptp cut short: v-ramp only, no reference run, 0.3 s of sim time
SHORT = ["--set", "duration_s=0.3", "--set", "host.options.settle_s=0.05", "--modes", "vramp",
         "--no-reference", "--quiet", "--set", "host.script=tests.hil.trust_attack:attacking",
         "--set", f"host.options.attack_at={ATTACK_AT}",
         # a loaded machine must not turn a slow first tick into a deadline miss
         "--set", "time.deadline_ms=30000"]


def run(build_dir: Path, out: Path, base: str, attack: str, *extra: str,
        timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "hil_bridge.cli", "run", "examples/youbot-ptp.toml", "--out",
         str(out), "--base", base, *SHORT, "--set", f"host.options.attack={attack}", "--set",
         f"host.options.base={base}", *extra],
        capture_output=True, text=True, timeout=timeout, cwd=REPO, env=hil_env(build_dir))


@pytest.fixture(scope="module")
def clean(build_dir, tmp_path_factory, run_base_module) -> Path:
    """The run with the attacking host script sending nothing: exit 0, integrity ok."""
    out = tmp_path_factory.mktemp("clean")
    r = run(build_dir, out, run_base_module, "none")
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["integrity"]["ok"] is True and s["integrity"]["why"] == ""
    counts = s["integrity"]["runs"]["vramp"]["plant"]["counts"]
    assert set(counts.values()) == {0}
    return out / "vramp" / "trajectory.csv"


#: attack -> (the counter or participant the one line names, the physics stays the clean run's)
CASES = {
    "drive_other_joint": ("foreign_frames 1", True),    # case 1
    "forged_ack": ("foreign_frames 24", True),          # case 2
    "forged_tick_us": ("joint1: joint_ctrl: integrity", True),   # case 3
    "forged_tick_max": ("joint1: joint_ctrl: integrity", True),  # case 3
    "monitor_babble": ("rx_overflow", False),           # case 5 (routed frames take bus time)
    "host_port_tmcl": ("foreign_frames 1", True),       # case 6
    "stop": ("joint2: joint_ctrl: integrity", True),    # case 7
    "hello_spray": ("foreign_frames 6", True),          # case 7
    "junk": ("rx_invalid 60", True),                    # case 8
}


@pytest.mark.parametrize("attack", sorted(CASES))
def test_attack_is_dropped_counted_and_fails_the_run(attack, build_dir, tmp_path, clean,
                                                      run_base_module):
    out = tmp_path / "run"
    r = run(build_dir, out, run_base_module, attack)
    assert r.returncode == 5, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hil run: error: integrity: "), r.stderr
    want, same_physics = CASES[attack]
    assert want in lines[0]
    s = json.loads((out / "summary.json").read_text())
    assert s["integrity"]["ok"] is False and want in s["integrity"]["why"]
    assert "deadline" not in r.stderr  # case 8: bounded decode work, no tick stalls
    if same_physics:
        assert (out / "vramp" / "trajectory.csv").read_bytes() == clean.read_bytes()


def test_second_run_on_the_same_base(build_dir, tmp_path, clean, run_base_module):
    """Case 4: run A waits inside a tick (its host script, until a flag file) while
    run B on the same base runs to its end: B's HELLOs and TICKs reach A's ports
    and are foreign there (A ends with the integrity status); A was silent, so
    B's run is the clean one, byte for byte."""
    flag = tmp_path / "go"
    a = hil_start(build_dir, "examples/youbot-ptp.toml", "--out", str(tmp_path / "a"),
                  "--base", run_base_module, *SHORT, "--set", "host.options.attack=wait_flag",
                  "--set", f"host.options.base={run_base_module}",
                  "--set", f"host.options.flag={flag}", "--set", "time.deadline_ms=90000")
    try:
        progress = tmp_path / "a" / "vramp" / "progress"
        wait_progress(progress, ticks=ATTACK_AT, timeout=60, proc=a)
        b = run(build_dir, tmp_path / "b", run_base_module, "none")
        flag.write_text("go\n")
        _, err_a = a.communicate(timeout=120)
    finally:
        if a.poll() is None:
            a.kill()
            a.wait()
    assert a.returncode == 5, err_a
    assert "foreign_frames" in err_a
    assert b.returncode == 0, b.stderr
    assert (tmp_path / "b" / "vramp" / "trajectory.csv").read_bytes() == clean.read_bytes()


def test_attack_sender_command_line(tmp_path):
    """The attack sender as a command: names its attacks, refuses others."""
    r = subprocess.run([sys.executable, "tests/hil/trust_attack.py", "--base",
                        derive_channel("udp_multicast:239.74.163.2?port=43113", 0),
                        "--attack", "nonsense"], capture_output=True, text=True, cwd=REPO)
    assert r.returncode == 2 and "forged_ack" in r.stderr


# ---- plant level: the model's tie of I/O frames, HELLOs before the run


def test_io_frame_drives_only_its_ports_node(bin_path, procs, run_base, tmp_path):
    """Case 1 at the model: joint 5's own participant sends JOINT_DRIVE naming
    joint 1: refused (io_rejected), joint 1 never moves, the plant exits 5; the
    same run with ``--expect-anomaly io_rejected`` (a fault script that asked for
    it) exits 0."""
    import can
    from test_hub import ARM_PARAMS, PyParticipant, finish, plant, summary

    from hil_bridge import proto

    drive = proto.message("JOINT_DRIVE")
    bad = can.Message(arbitration_id=drive.frame_id, is_extended_id=True, data=drive.encode(
        {"winding_current_mA": 32767, "pwm": 0, "phase_voltage_mV": 0, "motor_enable": 1,
         "joint": 1}))
    for expect, rc_want in (((), 5), (("--expect-anomaly", "io_rejected"), 0)):
        j5 = PyParticipant(derive_channel(run_base, 1), 5, kind=1,
                           on_tick=lambda k: ([bad] if k == 3 else [], 0))
        j5.start()
        d = tmp_path / str(rc_want)
        d.mkdir()
        p = plant(bin_path, procs, run_base, ["j5:joint:5:1"], d, "--params", str(ARM_PARAMS),
                  "--log", str(d / "traj.csv"), *expect, duration=0.05, model="youbot_arm")
        rc, err = finish(p)
        j5.join(30)
        assert rc == rc_want, err
        s = summary(d)
        assert s["integrity"]["counts"]["io_rejected"] == 1
        assert s["integrity"]["ok"] is (rc_want == 0)
        if rc_want:
            assert "plant: integrity: io_rejected 1 (no fault script declared them)" in err
        rows = [r.split(",") for r in (d / "traj.csv").read_text().splitlines()]
        i1 = rows[0].index("i1_mA")  # joint 1's winding current: never commanded
        assert all(float(r[i1]) == 0.0 for r in rows[1:]), "joint 1 was driven"


def test_hello_spray_before_the_run_is_foreign_not_a_config_error(bin_path, procs, run_base,
                                                                   tmp_path):
    """Case 7: SIM_HELLOs with a guessed secret on a port before its participant
    starts: counted as foreign (exit 5 at the end), not "HELLO disagrees with the
    CLI" (exit 2); the run itself goes on once the real participant says HELLO."""
    import can
    from test_hub import WELCOME, echo, finish, plant, summary

    from hil_bridge.bus import open_bus

    watch = open_bus(derive_channel(run_base, 1))
    try:
        p = plant(bin_path, procs, run_base, ["j1:echo:1:1", "j2:echo:2:1"], tmp_path,
                  "--secret", "j1=1a2b", "--secret", "j2=3c4d", duration=0.05)
        echo(bin_path, procs, run_base, 1, 1, "--sim-secret", "1a2b")
        while True:  # the plant's WELCOME to j1: its ports are open
            m = watch.recv(30)
            assert m is not None, "no SIM_WELCOME within 30 s"
            if m.is_extended_id and m.arbitration_id == WELCOME:
                break
    finally:
        watch.shutdown()
    spray = open_bus(derive_channel(run_base, 2))
    try:
        for secret in range(5):
            spray.send(can.Message(arbitration_id=0x1F000003, is_extended_id=True,
                                   data=bytes([2, 4, 1, 0, 2, 0]) + secret.to_bytes(2, "little")))
    finally:
        spray.shutdown()
    echo(bin_path, procs, run_base, 2, 2, "--sim-secret", "3c4d")
    rc, err = finish(p)
    assert rc == 5, err
    assert "SIM_HELLO without the participant's secret" in err and "--participant says" not in err
    s = summary(tmp_path)
    assert s["integrity"]["counts"]["foreign_frames"] == 5 and s["end"] == "duration_limit"


def test_forged_ticks_do_not_set_the_flight_controllers_step(build_dir, tmp_path,
                                                             run_base_module):
    """Case 3 (helicopter): five forged SIM_TICKs right after flight_ctrl started
    used to fix its control step to their tick_us (the square mission went from
    success to too_slow); now flight_ctrl drops them (exit 5 on SIM_STOP, the run
    ends 5) and the flight is the clean one, byte for byte."""
    trajs = {}
    for attack, rc_want in (("none", 0), ("forged_ticks5", 5)):
        out = tmp_path / attack
        r = subprocess.run(
            [sys.executable, "-m", "hil_bridge.cli", "run", "examples/heli-mission.toml",
             "--out", str(out), "--base", run_base_module, "--quiet", "--set",
             "outputs.plots=false", "--set", "host.script=tests.hil.trust_attack:attacking",
             "--set", "host.options.inner=heli-mission", "--set", "host.options.attack_at=0",
             "--set", f"host.options.attack={attack}", "--set",
             f"host.options.base={run_base_module}", "--set", "time.deadline_ms=30000"],
            capture_output=True, text=True, timeout=300, cwd=REPO, env=hil_env(build_dir))
        assert r.returncode == rc_want, r.stderr
        if rc_want:
            assert "fc: flight_ctrl: integrity: 5 foreign lockstep frames dropped" in r.stderr
        trajs[attack] = (out / "trajectory.csv").read_bytes()
    assert trajs["forged_ticks5"] == trajs["none"]
