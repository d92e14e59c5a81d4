"""``hil bench NAME [--json]``: print benchmark figures beside the bare limit."""

from __future__ import annotations

import argparse
import importlib
import json
import pkgutil

import hil_bridge.benches as _benches


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hil bench`` with one sub-subcommand per module in :mod:`hil_bridge.benches`."""
    p = sub.add_parser("bench", help="run a benchmark (figures beside the bare limit)")
    bsub = p.add_subparsers(dest="bench", metavar="NAME")
    for info in sorted(pkgutil.iter_modules(_benches.__path__), key=lambda m: m.name):
        mod = importlib.import_module(f"hil_bridge.benches.{info.name}")
        bp = bsub.add_parser(info.name, help=(mod.__doc__ or "").strip().splitlines()[0])
        bp.add_argument("--json", action="store_true", help="print one JSON object")
        if hasattr(mod, "add_arguments"):
            mod.add_arguments(bp)
        bp.set_defaults(func=lambda a, m=mod: _run(m, a))
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _run(mod, args: argparse.Namespace) -> int:
    result = mod.run(args)
    if args.json:
        print(json.dumps(result, indent=None, sort_keys=True))
    elif hasattr(mod, "describe"):
        print(mod.describe(result))
    else:
        for k, v in result.items():
            print(f"{k:40s} {v}")
    return 0
