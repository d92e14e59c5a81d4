"""One job of a sweep or a campaign, run inside its own private namespace on a
worker: ``python -m hil_bridge.jobs`` reads the job (JSON) on stdin, runs it
with its output folder at ``out`` and writes its answer to ``dir/result.json``
(:mod:`hil_bridge.cluster` starts it and ships both back).

Jobs:

* ``{"type": "run", "scenario": PATH, "raw": {...}, "args": [...], "files": {...},
  "faults": PATH|null, "mode": ""}``: the scenario as a parsed table with the
  sweep's values in it (``scenario.from_dict``, relative paths as from PATH), the
  kind's options ``args`` (``hil run`` options), ``files`` (name -> text) written
  into the job's folder first, ``{dir}`` in an arg replaced by that folder; with
  ``faults`` the run is a fault run (``campaign.run_with_faults``). The answer is
  the run's ``summary.json`` (or the fault record), or its error.
* ``{"type": "campaign_row", "file": PATH, "row": NAME}``: one row of a fault
  campaign (``campaign.run_row``); the answer is the row's result.
"""

from __future__ import annotations

import json
import sys
import traceback
from pathlib import Path
from typing import Any

from hil_bridge import campaign, placement, vehicles
from hil_bridge import scenario as scenario_mod
from hil_bridge.cluster import RESULT_FILE, RUN_MARK
from hil_bridge.commands.run import _parse, common_parser, run_kind
from hil_bridge.errors import HilError
from hil_bridge.faults import load as load_faults
from hil_bridge.paths import REPO
from hil_bridge.vehicles import RunOptions


def _path(s: str) -> Path:
    """A job's path: relative ones are in this worker's checkout."""
    p = Path(s)
    return p if p.is_absolute() else REPO / p


def _run(job: dict[str, Any], out: Path) -> dict[str, Any]:
    d = Path(job["dir"])
    for name, text in job.get("files", {}).items():
        (d / name).write_text(text)
    scn = scenario_mod.from_dict(job["raw"], _path(job["scenario"]))
    if job.get("faults"):
        rec = campaign.run_with_faults(scn, load_faults(_path(job["faults"])), out,
                                       mode=job.get("mode", ""))
        return {"summary": rec.get("summary") or {}, "error": rec.get("error"),
                "faults": rec.get("faults", []), "orchestrator": rec.get("orchestrator", [])}
    kind = vehicles.get(scn.kind)
    p = common_parser(f"hil run {scn.name}")
    kind.add_arguments(p.add_argument_group(f"options of kind {scn.kind}"))  # type: ignore
    cpu = ["--cpu", str(job["cpu"])] if job.get("cpu") is not None else []
    args = _parse(p, ["--out", str(out), "--quiet", *cpu,
                      *(a.replace("{dir}", str(d)) for a in job.get("args", []))])
    where = placement.choose(args.cpu, realtime=scn.time_mode == "realtime",
                             transport=scn.transport)
    run = RunOptions(out=args.out, base=None, monitor=None, cpu=where.cpu, quiet=True,
                     placement=where)
    try:
        return {"summary": run_kind(scn, run, kind.options(args)), "error": None}
    except HilError as exc:  # a run's own failure: a result
        s = out / "summary.json"
        summ = json.loads(s.read_text()) if s.is_file() else {}
        return {"summary": summ, "error": f"{type(exc).__name__}: {exc}"}


def _campaign_row(job: dict[str, Any], out: Path) -> dict[str, Any]:
    rows = {r.name: r for r in campaign.load_campaign(_path(job["file"]))}
    parent = Path(job["dir"], "rows")  # run_row writes into parent/NAME: that is the out
    try:
        return {"result": campaign.run_row(rows[job["row"]], parent), "error": None}
    except HilError as exc:  # the harness failed: a row that differs (run_campaign's rule)
        return {"result": None, "error": f"{type(exc).__name__}: {exc}"}
    finally:
        if (parent / job["row"]).is_dir():
            (parent / job["row"]).rename(out)


JOBS = {"run": _run, "campaign_row": _campaign_row}


def main() -> int:
    """Run the job on stdin; its answer goes to ``dir/result.json``; 0, or 1 when the
    job could not be run at all (its traceback on stderr)."""
    job = json.loads(sys.stdin.read())
    out = Path(job["out"])
    try:
        answer = JOBS[job["type"]](job, out)
    except Exception as exc:  # noqa: BLE001 - the job's own failure is its answer
        traceback.print_exc()
        answer = {"error": f"{type(exc).__name__}: {exc}", "summary": {}}
    # the job's folders are temporary: paths in the answer say {run} (the run's folder,
    # shipped back) and {job}, so that the answer is the same wherever it ran
    text = json.dumps(answer, default=str).replace(str(out), RUN_MARK).replace(
        job["dir"], "{job}")
    Path(job["dir"], RESULT_FILE).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
