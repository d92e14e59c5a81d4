"""Kind ``basic``: one run of the scenario's plant, nodes and host script."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hil_bridge import recorder
from hil_bridge.run import plan, run_processes, write_summary
from hil_bridge.scenario import Scenario


def run(scn: Scenario, out_dir: Path, args: argparse.Namespace) -> dict[str, Any]:
    """Run once, convert the bus log, write ``summary.json``."""
    p = plan(scn, out_dir, base=getattr(args, "base", None), pin_cpu=getattr(args, "cpu", None),
             progress=not getattr(args, "quiet", False), monitor=getattr(args, "monitor", None))
    s = run_processes(p)
    s["seed"] = scn.seed
    s["outputs"] = recorder.finish_outputs(scn, out_dir)
    write_summary(out_dir, s)
    return s
