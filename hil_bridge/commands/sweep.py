"""``hil sweep SWEEP.toml --out DIR [--scheduler ADDRESS | --workers N]``: run a
parameter sweep (docs/sweeps.md) on Dask: an existing scheduler, or an embedded
cluster on 127.0.0.1 with one worker process per CPU. Each run happens in its
own private namespace on its worker; its folder comes back to ``DIR/runs/NAME/``;
the table is ``DIR/results.csv`` and ``DIR/results.md``. Exits 1 when a run was
lost (its worker died twice), 0 otherwise: a run that failed by itself is a
result."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil_bridge import sweep
from hil_bridge.run import check_out, locked_out


def add_cluster_options(p: argparse.ArgumentParser) -> None:
    """``--scheduler`` and ``--workers`` (``hil sweep`` and ``hil campaign``)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing Dask scheduler, e.g. tcp://127.0.0.1:8786 (default: an "
                        "embedded cluster on 127.0.0.1)")
    g.add_argument("--workers", type=int, metavar="N",
                   help="worker processes of the embedded cluster (default: one per CPU)")


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hil sweep``."""
    p = sub.add_parser("sweep", help="run a parameter sweep on Dask (table in CSV and Markdown)",
                       description=__doc__)
    p.add_argument("file", type=Path, metavar="SWEEP", help="sweep file (examples/sweeps/)")
    p.add_argument("--out", required=True, type=Path, help="output directory")
    add_cluster_options(p)
    p.add_argument("--runs", help="comma-separated run names (default: all)")
    p.add_argument("--list", action="store_true", help="list the runs and exit")
    p.add_argument("--plot-only", action="store_true",
                   help="draw the sweep's [[plot]]s again from DIR/results.csv; run nothing")
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="the progress bar (default: when stderr is a terminal)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Check the sweep file (one line, exit 2), run it, print the table."""
    sw = sweep.load(args.file)
    only = [r for r in args.runs.split(",") if r] if args.runs else None
    if only:
        unknown = sorted(set(only) - {r.name for r in sw.runs})
        if unknown:
            from hil_bridge.errors import ConfigError
            raise ConfigError(f"--runs: no run named {', '.join(unknown)} (hil sweep "
                              f"{args.file} --list)")
    if args.list:
        for r in sw.runs:
            print(r.name, " ".join(f"{k}={v}" for k, v in r.values.items()))
        return 0
    if args.plot_only:
        for f in sweep.heatmaps(sw, sweep.read_table(args.out), args.out):
            print(f)
        return 0
    check_out(args.out)
    with locked_out(args.out):  # one sweep at a time in a folder
        rows = sweep.run_sweep(sw, args.out, scheduler=args.scheduler, workers=args.workers,
                               only=only, progress=args.progress)
    print((args.out / "results.md").read_text(), end="")
    lost = [r["run"] for r in rows if r["outcome"] == "lost"]
    if lost:
        print(f"hil sweep: {len(lost)} run(s) lost (their workers died twice): "
              + ", ".join(lost))
        return 1
    print(f"hil sweep: {len(rows)} run(s); table in {args.out}/results.csv")
    return 0
