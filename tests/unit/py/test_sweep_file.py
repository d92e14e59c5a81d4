"""Sweep files (hil_bridge.sweep): the runs are the product of the axes (or the
listed ones), every run is built and checked before anything runs, and a bad
file is one line ``FILE:LINE: field: problem`` with exit 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hil_bridge import sweep
from hil_bridge.errors import ConfigError

REPO = Path(__file__).resolve().parents[3]


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_product_of_axes_range_and_node_field(tmp_path):
    p = _write(tmp_path, """
scenario = "heli-mission"
args = ["--no-plots"]
[axes]
"nodes.fc.period_ticks" = [10, 20]
"time.tick_us" = { from = 1000, to = 3000, step = 1000 }
"--wind" = ["none", "constant"]
""")
    sw = sweep.load(p)
    assert len(sw.runs) == 2 * 3 * 2
    r = sw.runs[-1]
    assert r.values == {"nodes.fc.period_ticks": 20, "time.tick_us": 3000, "--wind": "constant"}
    assert r.job["raw"]["nodes"][0]["period_ticks"] == 20
    assert r.job["raw"]["time"]["tick_us"] == 3000
    assert r.job["args"][-2:] == ["--wind", "constant"]
    assert r.job["scenario"] == "examples/heli-mission.toml"  # the worker's checkout
    assert len({r.name for r in sw.runs}) == len(sw.runs)
    assert sw.figures == sweep.DEFAULT_FIGURES["heli"]


def test_listed_runs_and_file_transform(tmp_path):
    p = _write(tmp_path, """
scenario = "heli-mission"
[axes]
"--mission" = ["examples/square.fcl", "examples/hop.fcl"]
"--mission.p" = [1, 4]
[[run]]
"--mission.p" = 4
[[run]]
"--mission" = "examples/hop.fcl"
""")
    sw = sweep.load(p)
    assert [r.values for r in sw.runs] == [
        {"--mission": "examples/square.fcl", "--mission.p": 4},
        {"--mission": "examples/hop.fcl", "--mission.p": 1}]
    job = sw.runs[0].job
    (name, text), = job["files"].items()
    assert job["args"] == ["--mission", "{dir}/" + name]  # the file travels with the job
    fly = [ln for ln in text.splitlines() if ln.startswith("FLY-TO-POINT")]
    assert fly and all(ln.endswith(", 4)") for ln in fly)


@pytest.mark.parametrize("body,line,what", [
    ('scenario = "youbot-ptp"\n[axes]\n"time.tick_us" = []\n', 3, "axes.time.tick_us: an empty"),
    ('scenario = "youbot-ptp"\n[axes]\n"time.tick_us" = [1000, -5]\n', 3,
     "axes.time.tick_us (run 001--5): field 'time.tick_us'"),
    ('scenario = "youbot-ptp"\n\n[axes]\n"nodes.j9.options.joint" = [1]\n', 4,
     "no node named 'j9'"),
    ('scenario = "heli-mission"\n[axes]\n"--wind" = ["calm"]\n', 3, "axes.--wind"),
    ('scenario = "heli-mission"\n[axes]\n"--mission.q" = [1]\n', 3, "unknown transform 'q'"),
    ('scenario = "nope"\n', 1, "scenario:"),
    ('scenario = "youbot-ptp"\nspeed = 3\n', 2, "speed: unknown field"),
    ('scenario = "youbot-ptp"\n[axes]\nseed = { from = 3, to = 1 }\n', 3, "from <= to"),
    ('scenario = "youbot-ptp"\n[axes]\nseed = [1]\n[[run]]\nx = 2\n', 4, "run[0]: names only"),
    ('scenario = "youbot-ptp"\nsets = [\n', 2, "not valid TOML"),
])
def test_bad_sweep_file_one_line(tmp_path, body, line, what):
    p = _write(tmp_path, body)
    with pytest.raises(ConfigError) as ei:
        sweep.load(p)
    msg = str(ei.value)
    assert msg.startswith(f"{p}:{line}: "), msg
    assert what in msg, msg
    assert "\n" not in msg


def test_cli_bad_file_exit_2_nothing_runs(tmp_path):
    p = _write(tmp_path, 'scenario = "youbot-ptp"\n[axes]\n"time.tick_us" = [0]\n')
    out = tmp_path / "o"
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "sweep", str(p), "--out",
                        str(out)], capture_output=True, text=True, timeout=60, cwd=REPO)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and f"{p}:3: axes.time.tick_us" in r.stderr, r.stderr
    assert not out.exists()


def test_shipped_sweeps_load():
    for f in sorted((REPO / "examples" / "sweeps").glob("*.toml")):
        sw = sweep.load(f)
        assert sw.runs, f


def test_tables_are_sorted_by_run_and_hash_bus_logs(tmp_path):
    p = _write(tmp_path, 'scenario = "youbot-ptp"\nfigures = ["a.b"]\n[axes]\nseed = [1, 2]\n')
    sw = sweep.load(p)
    d = tmp_path / "r"
    (d / "vramp").mkdir(parents=True)
    (d / "vramp" / "bus.log").write_bytes(b"(0.001) can0 123#00\n")
    rows = [sweep.row_of(sw, sw.runs[1], {"summary": {"a": {"b": 1.5}}, "error": None}, d,
                         None, None, None),
            sweep.row_of(sw, sw.runs[0], None, d, "worker x died", "lost twice", None)]
    sweep.write_tables(sw, rows, tmp_path)
    lines = (tmp_path / "results.csv").read_text().splitlines()
    assert lines[0] == "run,seed,outcome,a.b,bus_sha256,error,retried"
    assert lines[1].startswith(f"{sw.runs[0].name},1,lost,,,lost twice,worker x died")
    assert lines[2].startswith(f"{sw.runs[1].name},2,ok,1.5,{sweep.bus_hash(d)},")


def test_plots_drawn_again_from_the_csv(tmp_path):
    p = _write(tmp_path, """scenario = "youbot-ptp"
figures = ["a"]
[axes]
seed = [1, 2]
"time.tick_us" = [1000, 2000]
[[plot]]
x = "seed"
y = "time.tick_us"
[[plot]]
x = "seed"
y = "time.tick_us"
value = "a"
file = "a.png"
""")
    sw = sweep.load(p)
    d = tmp_path / "r"
    d.mkdir()
    rows = [sweep.row_of(sw, r, {"summary": {"outcome": "success" if i % 2 else "too_slow",
                                             "a": float(i)}, "error": None}, d, None, None,
                         None) for i, r in enumerate(sw.runs)]
    sweep.write_tables(sw, rows, tmp_path)
    paths = sweep.heatmaps(sw, sweep.read_table(tmp_path), tmp_path)
    assert [x.name for x in paths] == ["heatmap.png", "a.png"]
    assert all(x.stat().st_size > 1000 for x in paths)
    with pytest.raises(ConfigError, match=r"s.toml:\d+: plot\[0\].x: want one of the axes"):
        sweep.load(_write(tmp_path, 'scenario = "youbot-ptp"\n[axes]\nseed = [1]\n'
                          '[[plot]]\nx = "nope"\ny = "seed"\n'))
