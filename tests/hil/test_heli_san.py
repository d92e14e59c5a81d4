"""The helicopter on the ASan + UBSan build (``make test-san`` sets HIL_SAN=1 after
building ``build-san``; ``HIL_SAN_BUILD_DIR`` picks another): a hop in random wind
with bad FCL and bad ISO-TP injected. Any sanitizer report fails the test (UBSan
is built with -fno-sanitize-recover, so UB aborts the process)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.hil, pytest.mark.timeout(200)]
REPO = Path(__file__).resolve().parents[2]
SAN = Path(os.environ.get("HIL_SAN_BUILD_DIR") or REPO / "build-san").resolve()


def test_heli_hop_sanitized(run_base, tmp_path):
    if os.environ.get("HIL_SAN") != "1":
        pytest.skip("run by `make test-san` (HIL_SAN=1), which builds build-san first")
    for name in ("plant", "flight_ctrl"):
        if not os.access(SAN / "bin" / name, os.X_OK):
            pytest.skip(f"{SAN / 'bin' / name} missing: `make build-san`")
    env = {**os.environ, "HIL_BUILD_DIR": str(SAN)}
    out = tmp_path / "san"
    r = subprocess.run(
        [sys.executable, "-m", "hil_bridge.cli", "run", "heli-mission", "--mission",
         "examples/hop.fcl", "--out", str(out), "--base", run_base, "--quiet", "--no-plots",
         "--wind", "random", "--set", "duration_s=25", "--set", "time.deadline_ms=5000",
         "--inject", "5:FLY-TO-POINT(NaN,0,5,2,1)", "--inject", "5.5:" + "LAND();" * 10,
         "--inject-frames", "6:21414243444546cc",
         "--inject-frames", "6.5:1014464c592d544f,2341424344454647",
         "--inject-frames", "7:064c", "--inject-frames", "7.5:1fa0000000000000"],
        capture_output=True, text=True, timeout=180, cwd=REPO, env=env)
    logs = "".join(p.read_text(errors="replace") for p in (out / "logs").glob("*.log"))
    for marker in ("runtime error", "AddressSanitizer", "LeakSanitizer"):
        assert marker not in logs, logs[-3000:]
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    reasons = [e["reason"] for e in s["host"]["events"] if e["event"] == "rejected"]
    assert reasons == ["not_a_number", "too_many", "isotp_sequence", "isotp_sequence",
                       "isotp_malformed", "isotp_overflow"], reasons
    assert s["outcome"] == "success", s["outcome_reason"]
