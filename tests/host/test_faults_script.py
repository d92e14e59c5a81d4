"""Fault scripts (hil_bridge.faults): format, validation with file:line, the
compiled rule file, and the C loader agreeing with the compiler."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hil_bridge.errors import ConfigError
from hil_bridge.faults import CLASSES, FaultScript, load

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((REPO / "examples" / "faults").glob("*.toml"))
# youbot-ptp's ports, and heli-mission's flight controller
PORTS = ({f"joint{i}": i for i in range(1, 6)} | {"host": 6, "fc": 1}
         | {f"j{i}": i for i in range(1, 9)} | {"rc": 9})  # youBot, heli, robot nodes


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "f.toml"
    p.write_text(text)
    return p


def err_of(tmp_path: Path, text: str) -> str:
    with pytest.raises(ConfigError) as ei:
        load(write(tmp_path, text))
    msg = str(ei.value)
    assert "\n" not in msg
    return msg


def test_every_class_has_an_example():
    stems = {load(p).faults[0].cls for p in EXAMPLES}
    assert set(CLASSES) <= stems


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_examples_validate_and_compile(path):
    s = load(path)
    text = s.compile(ports=PORTS)
    assert text.startswith("HILFLT 1\n")
    assert len(text.splitlines()) == 4 + len(s.faults)


@pytest.mark.parametrize("text,line,field,what", [
    ('seed = 1\n[[fault]]\nclass = "explode"\n', 3, "class", "unknown class 'explode'"),
    ('[[fault]]\nclass = "drop"\nid = 0x101\nmask = 0x800\n', 4, "mask", "0x800 has bits"),
    ('[[fault]]\nclass = "drop"\nid = 0x101\nmask = 0x700\n', 4, "mask", "outside mask"),
    ('[[fault]]\nclass = "drop"\nid = 0x101\nat_ms = -5\n', 4, "at_ms", "must not be negative"),
    ('[[fault]]\nclass = "drop"\nid = 0x101\n\nduration_ms = -1\n', 5, "duration_ms",
     "negative"),
    ('[[fault]]\nclass = "drop"\nid = 0x101\nprobability = 1.5\n', 4, "probability",
     "in [0, 1]"),
    ('[[fault]]\nclass = "drop"\nid = 0x101\nprobability = -0.1\n', 4, "probability",
     "in [0, 1]"),
    ('[[fault]]\nclass = "drop"\nid = 0x900\nextended = false\n', 3, "id", "out of range"),
    ('[[fault]]\nclass = "drop"\nid = 0x20000000\n', 3, "id", "out of range"),
    ('[[fault]]\nclass = "drop"\nframe = "NOPE"\n', 3, "frame", "no frame 'NOPE'"),
    ('[[fault]]\nclass = "drop"\nid = 1\ncolour = "red"\n', 4, "colour", "unknown field"),
    ('[[fault]]\nclass = "delay"\nid = 1\n', 1, "ticks", "required"),
    ('[[fault]]\nclass = "corrupt"\nid = 1\nmodify = ["NAND:D:0.0.00"]\n', 4, "modify",
     "can-gw syntax"),
    ('[[fault]]\nclass = "sensor_noise"\nsignal = "JOINT_SENSE.nope"\nsigma = 1\n', 3,
     "signal", "no signal 'nope'"),
    ('[[fault]]\nclass = "error_state"\nnode = "joint2"\nstate = "sleepy"\n', 4, "state",
     "one of"),
    ('[[fault]]\nclass = "flood"\nid = 0\nrate_fps = 0\n', 4, "rate_fps", "in [1, "),
    ('[[fault]]\nclass = "drop"\nid = 1\n[[fault]]\nclass = "drop"\nid = 2\nat_ms = "soon"\n',
     7, "at_ms", "must be a number"),
])
def test_bad_input_names_field_and_line(tmp_path, text, line, field, what):
    msg = err_of(tmp_path, text)
    assert f"f.toml:{line}:" in msg
    assert f".{field}:" in msg
    assert what in msg


def test_no_faults_and_bad_toml(tmp_path):
    assert "at least one [[fault]]" in err_of(tmp_path, "seed = 1\n")
    assert "not valid TOML" in err_of(tmp_path, "[[fault]\n")
    assert "seed: must be an integer" in err_of(tmp_path, 'seed = -1\n[[fault]]\nclass="drop"\n')


def test_python_api_and_determinism():
    f = [{"class": "drop", "frame": "PD_IN_J1", "probability": 0.25, "at_ms": 10.5}]
    a = FaultScript.build(f, seed=9).compile()
    b = FaultScript.build(f, seed=9).compile()
    c = FaultScript.build(f, seed=10).compile()
    assert a == b and a != c
    assert "start=10 " in a or "start=11 " in a  # 10.5 ms at 1 ms ticks, rounded
    with pytest.raises(ConfigError, match=r"fault\[0\]\.probability"):
        FaultScript.build([{"class": "drop", "id": 1, "probability": 2}])


def test_compile_resolves_frames_signals_and_ports():
    s = FaultScript.build([
        {"class": "sensor_offset", "signal": "JOINT_SENSE.pos_ticks", "where": {"joint": 3},
         "offset": 400},
        {"class": "error_state", "node": "joint2", "state": "bus_off"},
        {"class": "spoof", "frame": "TMCL_REQ_J1",
         "signals": {"command": 4, "type": 0, "motor": 0, "value": 100000}},
        {"class": "actuator_loss", "node": "joint4"},
    ])
    lines = s.compile(ports={"joint1": 1, "joint2": 2, "host": 6}).splitlines()
    assert "id=0x9F010000" in lines[4] and "w_bit=56" in lines[4] and "value=400" in lines[4]
    assert "bit=0 len=32 be=0 signed=1" in lines[4]
    assert "port=2" in lines[5] and "state=2" in lines[5] and "recovery=2" in lines[5]
    assert "dlc=7 data=040000000186A0 " in lines[6]  # TMCL big-endian value bytes 3..6
    assert "node=4" in lines[7] and "gain=0.0" in lines[7]
    with pytest.raises(ConfigError, match="unknown node 'joint9'"):
        FaultScript.build([{"class": "node_stop", "node": "joint9"}]).compile(
            ports={"joint1": 1})


def test_bus_off_recovery_follows_bit_rate():
    s = FaultScript.build([{"class": "error_state", "node": 1, "state": "bus_off"}])
    assert "recovery=2" in s.compile(bitrate=1_000_000)     # 1408 us -> 2 ticks
    assert "recovery=12" in s.compile(bitrate=125_000)      # 11264 us -> 12 ticks


def test_orchestrator_actions():
    s = FaultScript.build([{"class": "node_restart", "node": "joint1", "at_ms": 700,
                            "restart_ms": 100},
                           {"class": "node_kill", "node": "joint2", "at_ms": 50}])
    assert s.orchestrator_actions() == [
        {"tick": 50, "action": "kill", "node": "joint2", "fault": 1},
        {"tick": 700, "action": "kill", "node": "joint1", "fault": 0},
        {"tick": 800, "action": "start", "node": "joint1", "fault": 0},
    ]


def _build_dir() -> Path:
    return Path(os.environ.get("HIL_BUILD_DIR") or REPO / "build")


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_c_engine_loads_every_compiled_example(tmp_path, path):
    """The hub's loader accepts what the compiler writes, one rule per fault."""
    tool = _build_dir() / "bin" / "flt_check"
    if not tool.is_file():
        pytest.skip(f"{tool} not built")
    s = load(path)
    rules = s.write_rules(tmp_path / "r.flt", ports=PORTS)
    r = subprocess.run([str(tool), str(rules)], capture_output=True, text=True, timeout=20)
    assert r.returncode == 0, r.stderr
    rows = [json.loads(x) for x in r.stdout.splitlines()]
    assert [x["class"] for x in rows] == [f.cls for f in s.faults]
    assert [x["script_line"] for x in rows] == [f.line for f in s.faults]


def test_c_engine_rejects_bad_rules_one_line(tmp_path):
    tool = _build_dir() / "bin" / "flt_check"
    if not tool.is_file():
        pytest.skip(f"{tool} not built")
    p = tmp_path / "bad.flt"
    p.write_text("HILFLT 1\ndrop line=7 id=0x101 p=3\n")
    r = subprocess.run([str(tool), str(p)], capture_output=True, text=True, timeout=20)
    assert r.returncode == 2
    assert r.stderr.strip() == (f"flt_check: error: {p}:2 (script line 7): p: must be in "
                                "[0, 1] (got 3)")


def test_hil_inject_bad_script_exit_2_one_line(tmp_path):
    p = write(tmp_path, '[[fault]]\nclass = "drop"\nid = 0x101\nprobability = 7\n')
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "inject", str(p),
                        "--scenario", "youbot-ptp", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "f.toml:4: fault[0].probability: must be in [0, 1]" in lines[0]
    assert not (tmp_path / "o").exists()  # nothing started, nothing written
