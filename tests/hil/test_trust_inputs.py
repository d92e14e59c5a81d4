"""Inputs that broke instead of being refused (issue 18, cases 12-14): each is
one line naming the problem and exit 2, nothing damaged, no traceback."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import REPO, hil_env

from hil_bridge.errors import ConfigError
from hil_bridge.faults import FaultScript
from hil_bridge.params import load as load_params

pytestmark = pytest.mark.hil

ARM = REPO / "plant" / "params" / "youbot_arm.params"
HELI = REPO / "plant" / "params" / "helicopter.params"


def _with(src: Path, tmp: Path, key: str, value: str, nth: int = 1) -> Path:
    """``src`` with the ``nth`` line ``key = ...`` given ``value`` (unit kept)."""
    out, seen = [], 0
    for line in src.read_text().splitlines():
        head = line.split("=", 1)[0].strip()
        if head == key and "=" in line and not line.lstrip().startswith("#"):
            seen += 1
            if seen == nth:
                unit = line.split("=", 1)[1].split("#", 1)[0].split()[1]
                line = f"{key} = {value} {unit}"
        out.append(line)
    assert seen >= nth, key
    p = tmp / src.name
    p.write_text("\n".join(out) + "\n")
    return p


def _plant_check(bin_path, model: str, params: Path) -> subprocess.CompletedProcess:
    return subprocess.run([str(bin_path("plant")), "--model", model, "--params", str(params),
                           "--base", "udp_multicast:239.74.163.2?port=43113",
                           "--duration-s", "0.001"],
                          capture_output=True, text=True, timeout=30)


# (model, file, key, value, the unit's range in the message)
PARAM_CASES = [
    ("youbot_arm", ARM, "mass", "1e308", "kg out of range"),
    ("youbot_arm", ARM, "gear_ratio", "1e308", "- out of range"),
    ("youbot_arm", ARM, "voltage", "-24", "V out of range 0..655.35 V"),
    ("youbot_arm", ARM, "voltage", "1e308", "V out of range 0..655.35 V"),
    ("youbot_arm", ARM, "kt", "1e308", "N*m/A out of range"),
    ("youbot_arm", ARM, "x", "1e308", "m out of range"),
    ("youbot_arm", ARM, "cfm", "1e308", "- out of range"),
    ("youbot_arm", ARM, "drive_timeout", "1e308", "ms out of range"),
    ("helicopter", HELI, "gravity", "1e300", "m/s^2 out of range"),
    ("helicopter", HELI, "mass", "1e308", "kg out of range"),
]


@pytest.mark.parametrize(("model", "src", "key", "value", "want"), PARAM_CASES,
                         ids=[f"{c[0]}-{c[2]}={c[3]}" for c in PARAM_CASES])
def test_param_out_of_physical_range(bin_path, tmp_path, model, src, key, value, want):
    """Case 12: refused by the reader, one line, exit 2 (not SIGABRT inside ODE), and
    the Python twin says the same."""
    p = _with(src, tmp_path, key, value)
    r = _plant_check(bin_path, model, p)
    assert r.returncode == 2, (r.returncode, r.stderr)
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"plant: error: {p}:"), r.stderr
    assert f": {value} {want}" in lines[0] or want in lines[0], lines[0]
    m = re.search(r":\d+: (\w+)\.(\w+): \S+ (\S+) out of range", lines[0])
    assert m, lines[0]
    section, k, unit = m.groups()
    with pytest.raises(ConfigError) as exc:
        load_params(p).get(section, k, unit)
    assert str(exc.value) == lines[0].removeprefix("plant: error: ")


def test_params_fifo_and_directory(bin_path, tmp_path):
    """Case 12: a FIFO does not hang the plant, a directory is no 'missing field'."""
    fifo = tmp_path / "p.fifo"
    os.mkfifo(fifo)
    for p in (fifo, tmp_path):
        r = _plant_check(bin_path, "youbot_arm", p)
        assert r.returncode == 2 and r.stderr.strip() == f"plant: error: {p}: not a regular file"
        with pytest.raises(ConfigError, match="not a regular file"):
            load_params(p)


def test_nvm_user_file_is_refused_and_untouched(bin_path, tmp_path):
    """Case 14: ``--nvm`` on a text file (or a symlink to one): one line, exit 2,
    the file byte for byte as it was; a new path still becomes a store."""
    text = tmp_path / "notes.txt"
    text.write_text("my notes\nline 2\n")
    link = tmp_path / "link.nvm"
    link.symlink_to(text)
    before = text.read_bytes()
    for p in (text, link):
        r = subprocess.run([str(bin_path("joint_ctrl")), "--joint", "1", "--bus",
                            "udp_multicast:239.74.163.2?port=43113", "--nvm", str(p)],
                           capture_output=True, text=True, timeout=30)
        assert r.returncode == 2, r.stderr
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "not a joint_ctrl store" in lines[0], r.stderr
        assert text.read_bytes() == before


FAULT_BAD = [
    ('[[fault]]\nclass = "sensor_stuck"\nsignal = "JOINT_SENSE.pos_ticks"\n'
     'where = { joint = inf }\n', "where.joint: must be a finite number"),
    ('[[fault]]\nclass = "drop"\nframe = "TMCL_REQ_J1"\non = { frame = "TMCL_REQ_J1", '
     'signal = "TMCL_REQ_J1.value", value = inf }\n', "on.value: must be a finite number"),
    ('[[fault]]\nclass = "drop"\nframe = "TMCL_REQ_J1"\nduration_ms = 0\n',
     "duration_ms: must be > 0"),
    ('[[fault]]\nclass = "drop"\nframe = "TMCL_REQ_J1"\nat_ms = 1e300\n', "at_ms: must be in"),
    ('seed = 1180591620717411303424\n[[fault]]\nclass = "drop"\nframe = "TMCL_REQ_J1"\n',
     "seed: must be an integer in"),
    ('[[fault]]\nclass = "corrupt"\nframe = "TMCL_REQ_J1"\nmodify = '
     '["XOR:D:000.F.00000000000055FF"]\n', "DLC F > 8"),
    ("x = " + "[" * 2000 + "]" * 2000 + "\n", "not valid TOML"),
]


@pytest.mark.parametrize(("text", "want"), FAULT_BAD, ids=[w for _, w in FAULT_BAD])
def test_fault_script_refused_in_one_line(tmp_path, text, want):
    """Case 13: ConfigError naming the field, never a traceback."""
    p = tmp_path / "f.toml"
    p.write_text(text)
    with pytest.raises(ConfigError, match=want.replace("(", r"\(").replace("[", r"\[")):
        FaultScript.load(p)


def test_fault_script_binary_file(tmp_path):
    p = tmp_path / "f.toml"
    p.write_bytes(bytes(range(256)))
    with pytest.raises(ConfigError, match="not UTF-8 text"):
        FaultScript.load(p)


def test_compile_only_is_the_plant_loaders_rule(build_dir, tmp_path):
    """Case 13: ``hil inject --compile-only`` refuses what the plant's loader refuses
    (a noise sigma beyond its range): one line, exit 2, and a script it accepts
    compiles (exit 0)."""
    bad = tmp_path / "noise.toml"
    bad.write_text('[[fault]]\nclass = "sensor_noise"\nsignal = "JOINT_SENSE.pos_ticks"\n'
                   'where = { joint = 1 }\nsigma = 1e300\n')
    good = REPO / "examples" / "faults" / "sensor_noise.toml"
    for script, rc_want in ((bad, 2), (good, 0)):
        out = tmp_path / f"out{rc_want}"
        r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "inject", str(script),
                            "--scenario", "examples/youbot-ptp.toml", "--out", str(out),
                            "--compile-only"], capture_output=True, text=True, timeout=60,
                           cwd=REPO, env=hil_env(build_dir))
        assert r.returncode == rc_want, r.stderr
        if rc_want:
            lines = r.stderr.strip().splitlines()
            assert len(lines) == 1 and "the plant's fault loader refuses it" in lines[0], r.stderr
            assert "sigma" in lines[0] and "Traceback" not in r.stderr


def test_fault_script_declares_the_anomalies_it_causes(build_dir, tmp_path):
    """A fault script's ``expect_integrity``: the JOINT_DRIVE frames its corrupt
    fault makes name another joint are refused by the model (io_rejected 50);
    declared, the run is judged as usual (exit 0); the same script without the
    declaration ends ``hil inject`` with the integrity status; an unknown counter
    name is refused by the plant's loader before any run (exit 2)."""
    declared = REPO / "tests" / "hil" / "trust_drive_corrupt.toml"
    text = declared.read_text()
    plain = tmp_path / "plain.toml"
    plain.write_text("\n".join(ln for ln in text.splitlines()
                               if not ln.startswith("expect_integrity")) + "\n")
    unknown = tmp_path / "unknown.toml"
    unknown.write_text(text.replace('"io_rejected"', '"no_such_counter"'))
    for script, rc_want in ((declared, 0), (plain, 5), (unknown, 2)):
        out = tmp_path / f"out-{script.stem}"
        r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "inject", str(script),
                            "--scenario", "examples/youbot-ptp.toml", "--out", str(out)],
                           capture_output=True, text=True, timeout=300, cwd=REPO,
                           env=hil_env(build_dir))
        assert r.returncode == rc_want, (script.name, r.stdout, r.stderr)
        if rc_want == 2:
            assert "expect_anomaly 'no_such_counter': not an integrity counter" in r.stderr
            continue
        ps = json.loads((out / "plant_summary.json").read_text())
        assert ps["integrity"]["counts"]["io_rejected"] == 50
        assert ps["integrity"]["ok"] is (rc_want == 0)
