"""Run each libFuzzer harness (tests/fuzz/run.sh) for a fixed number of
executions: HIL_FUZZ_RUNS (default 20000) each; longer on demand, e.g.
``HIL_FUZZ_RUNS=2000000 tests/fuzz/run.sh tmcl``."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
HARNESSES = sorted(p.stem.removeprefix("fuzz_") for p in HERE.glob("fuzz_*.c"))

# Known findings the owners still have to fix: strict, so the test turns red
# (XPASS) once the bug is gone and this entry must be removed.
KNOWN: dict[str, str] = {
    # "hcan_decode" was here: msgpack allocated what a datagram's header announced
    # (a 5-byte datagram: > 1 GB); fixed in hcan.c, its inputs stay in the corpus.
}


@pytest.mark.skipif(shutil.which("clang") is None, reason="clang not installed")
@pytest.mark.timeout(240)
@pytest.mark.parametrize("name", HARNESSES)
def test_fuzz_harness(name: str) -> None:
    proc = subprocess.run([str(HERE / "run.sh"), name], capture_output=True, text=True,
                          timeout=230)
    out = proc.stdout + proc.stderr
    if "skip (not built yet" in proc.stdout:
        pytest.skip(proc.stdout.strip())
    if name in KNOWN:
        if proc.returncode != 0:
            pytest.xfail(KNOWN[name])
        pytest.fail(f"fuzz {name} passes now: remove it from KNOWN in {__file__}")
    assert proc.returncode == 0, out[-3000:]
    assert re.search(rf"fuzz {name}: ok \d+ runs", proc.stdout), out[-3000:]
