"""build/bin/plant command line: --help, and bad input gives one line naming it, exit 2.

None of these open a socket (rejected before the ports are opened), so no netns.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

BASE = "udp_multicast:239.74.163.2?port=43113"


def run(bin_path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(bin_path("plant")), *args], capture_output=True, text=True,
                          timeout=20)


def test_help_lists_options_and_models(bin_path):
    r = run(bin_path, "--help")
    assert r.returncode == 0
    for opt in ("--model", "--params", "--model-opt", "--base", "--monitor", "--participant",
                "--tick-us", "--duration-s", "--bitrate", "--deadline-ms", "--hello-timeout-s",
                "--realtime", "--log", "--log-every", "--bus-log", "--summary", "--faults",
                "--monitor-sim", "--watch-pid", "--cpu"):
        assert opt in r.stdout
    assert " null" in r.stdout


@pytest.fixture
def bad_params(tmp_path: Path) -> Path:
    p = tmp_path / "bad.params"
    p.write_text("[link1]\nmass = 1.39\n")  # no unit
    return p


CASES = [
    pytest.param(["--model", "nosuch", "--base", BASE], "unknown model 'nosuch'", id="model"),
    pytest.param(["--model", "null", "--base", BASE, "--frobnicate"],
                 "unknown option '--frobnicate'", id="option"),
    pytest.param(["--model", "null", "--base", "bogus:thing"], "--base 'bogus:thing'",
                 id="base"),
    pytest.param(["--model", "null"], "--base or --monitor is required", id="no-channel"),
    pytest.param(["--base", BASE], "--model is required", id="no-model"),
    pytest.param(["--model", "null", "--base", BASE, "--participant", "j1:rover:1:1"],
                 "unknown kind 'rover'", id="kind"),
    pytest.param(["--model", "null", "--base", BASE, "--participant", "j1:joint:1"],
                 "want NAME:KIND:NODE_ID:PERIOD", id="spec"),
    pytest.param(["--model", "null", "--base", BASE, "--participant", "j1:joint:300:1"],
                 "node id '300'", id="node-id"),
    pytest.param(["--model", "null", "--base", BASE, "--participant", "j1:joint:1:1",
                  "--participant", "j1:joint:2:1"], "--participant j1 given twice", id="dup"),
    pytest.param(["--model", "null", "--monitor", BASE, "--participant", "j1:joint:1:1"],
                 "j1 has no channel and there is no --base", id="no-port"),
    pytest.param(["--model", "null", "--base", BASE, "--tick-us", "0"], "--tick-us '0'",
                 id="tick"),
    pytest.param(["--model", "null", "--base", BASE, "--bitrate", "fast"], "--bitrate 'fast'",
                 id="bitrate"),
    pytest.param(["--model", "null", "--base", BASE, "--duration-s", "-1"],
                 "--duration-s '-1'", id="duration"),
    pytest.param(["--model", "null", "--base", BASE, "--stuffing", "some"],
                 "--stuffing 'some'", id="stuffing"),
    pytest.param(["--model", "null", "--base", BASE, "--watch-pid", "j9=12"],
                 "--watch-pid 'j9=12'", id="watch"),
    pytest.param(["--model", "null", "--base", BASE, "--params", "/nonexistent.params"],
                 "/nonexistent.params", id="params-missing"),
    pytest.param(["--model", "null", "--base", BASE, "--model-opt", "friction=off"],
                 "model null takes no --model-opt", id="model-opt"),
    pytest.param(["--model", "null", "--base", BASE, "--summary", "/nonexistent/dir/s.json",
                  "--log", "/nonexistent/dir/t.log"], "--log /nonexistent/dir/t.log",
                 id="log-path"),
    pytest.param(["--model", "null", "--base", BASE, "extra"], "unexpected argument 'extra'",
                 id="positional"),
]


@pytest.mark.parametrize("args,needle", CASES)
def test_bad_input_one_line_exit_2(bin_path, args, needle):
    r = run(bin_path, *args)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("plant: error: "), r.stderr
    assert needle in lines[0]
    assert r.stdout == ""


def test_bad_params_file_names_file_and_line(bin_path, bad_params):
    # --duration-s: should the loader accept it, the run still ends at once
    r = run(bin_path, "--model", "null", "--base", BASE, "--params", str(bad_params),
            "--duration-s", "0.001")
    assert r.returncode == 2
    line = r.stderr.strip()
    assert "\n" not in line and f"{bad_params}:2" in line and "no unit" in line


def test_bad_channel_at_open(bin_path):
    """A channel that parses as a string but cannot be opened: named, exit 2."""
    r = run(bin_path, "--model", "null", "--monitor", "udp_multicast:10.1.2.3",
            "--hello-timeout-s", "0.1")
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "udp_multicast:10.1.2.3" in lines[0]
    assert "not a multicast group" in lines[0]
