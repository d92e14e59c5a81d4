"""The long sweeps of the docs (issue 13), behind ``HIL_SLOW=1``: the heli failure
study (90 runs) and the youBot gains sweep (40 runs) run to the end on the
embedded cluster, every run accounted for, the paper's classes in the table and
the figures drawn. docs/helicopter.md "Where it fails" and docs/youbot.md "Gains and
payload" come from the same command (by hand: ``hil sweep FILE --out DIR``)."""

from __future__ import annotations

import csv
import os
import subprocess
import sys

import pytest
from helpers import REPO

from hil_bridge import sweep

pytestmark = [pytest.mark.hil, pytest.mark.slow, pytest.mark.timeout(3600),
              pytest.mark.skipif(os.environ.get("HIL_SLOW") != "1",
                                 reason="long sweeps: HIL_SLOW=1")]


@pytest.mark.parametrize("name,good", [("heli_failure", {"success"}), ("youbot_gains", {"ok"})])
def test_long_sweep(tmp_path, name, good):
    f = REPO / "examples" / "sweeps" / f"{name}.toml"
    out = tmp_path / name
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "sweep", str(f), "--out",
                        str(out), "--no-progress"], capture_output=True, text=True,
                       timeout=3500, cwd=REPO)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    sw = sweep.load(f)
    with (out / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [x["run"] for x in rows] == [x.name for x in sw.runs]
    assert all(x["outcome"] != "lost" and x["bus_sha256"] for x in rows)
    assert good & {x["outcome"] for x in rows}
    for pl in sw.plots:
        assert (out / pl["file"]).stat().st_size > 0
