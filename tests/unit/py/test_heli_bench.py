"""``hil bench heli --callgrind`` pieces that run without valgrind: the exec wrapper
that drops ``--watch-pid`` (valgrind 3.19 lacks pidfd_open) and the report."""

from __future__ import annotations

import subprocess
import sys

from hil_bridge import callgrind
from hil_bridge.vehicles.heli import bench


def test_exec_wrapper_drops_watch_pid_and_keeps_the_rest():
    argv = ["/bin/sh", "-c", callgrind.CG_EXEC, "sh", "echo", "--tool=callgrind", "prog",
            "--watch-pid", "123", "a b", "--watch-pid", "fc=456", "--log", "x"]
    r = subprocess.run(argv, capture_output=True, text=True, check=True)
    assert r.stdout.split("\n")[0] == "--tool=callgrind prog a b --log x"


def test_callgrind_report_lists_each_process_and_the_total():
    r = {"mission": "examples/minute.fcl", "ticks": 51101, "ticks_short_run": 1000,
         "ir_per_tick": {"plant": 44000, "flight_ctrl": 960, "host": 580},
         "ir_per_tick_total": 45540}
    lines = bench.describe(r).splitlines()
    assert "51101 - 1000 ticks" in lines[0]
    assert [ln.split()[0] for ln in lines[1:]] == ["plant", "flight_ctrl", "host", "total"]
    assert lines[-1].split()[-1] == "45,540"


def test_callgrind_keep_without_callgrind_is_one_error_line():
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "bench", "heli", "--callgrind-keep",
                        "/tmp/unused"], capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == ["hil bench: error: --callgrind-keep needs --callgrind"]
