"""``hil campaign --out DIR [--short] [--rows A,B] [--scheduler ADDRESS | --workers N]``:
every row of the fault campaign (``examples/campaign.toml``: a fault script
against a scenario with its expected answer), each row a Dask job in its own
private namespace (an existing scheduler, or an embedded cluster on 127.0.0.1
with one worker per CPU: docs/sweeps.md); writes ``campaign.md`` and
``campaign.json`` and exits 1 when a row differs from its expected answer."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil_bridge import campaign
from hil_bridge.commands.sweep import add_cluster_options
from hil_bridge.run import locked_out
from hil_bridge.scenario import REPO


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hil campaign``."""
    p = sub.add_parser("campaign", help="run the fault campaign (table in Markdown and JSON)",
                       description=__doc__)
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument("--file", type=Path, default=REPO / "examples" / "campaign.toml",
                   help="campaign file (default examples/campaign.toml)")
    p.add_argument("--short", action="store_true", help="only the rows marked short")
    p.add_argument("--rows", help="comma-separated row names")
    add_cluster_options(p)
    p.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="the progress bar (default: when stderr is a terminal)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Run the campaign; print the table; 1 when a row differs."""
    campaign.load_campaign(args.file)  # bad file: one line, exit 2, nothing started
    only = [r for r in args.rows.split(",") if r] if args.rows else None
    with locked_out(args.out):  # one campaign at a time in a folder
        res = campaign.run_campaign(args.file, args.out, short=args.short, only=only,
                                    scheduler=args.scheduler, workers=args.workers,
                                    progress=args.progress)
    print((args.out / "campaign.md").read_text(), end="")
    bad = [r["row"] for r in res if not r.get("ok")]
    if bad:
        print(f"hil campaign: {len(bad)} row(s) differ from the expected answer: "
              + ", ".join(bad))
        return 1
    print(f"hil campaign: {len(res)} row(s) as expected")
    return 0
