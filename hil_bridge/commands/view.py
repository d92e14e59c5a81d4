"""``hil view DIR [--port N]``: serve the page of a finished run (or of a run still
being written) on 127.0.0.1: its 3D scene, synchronised plots, the bus trace
with decoded signals and a filter, the event timeline and a time slider.
Every script it loads ships with the project (docs/view.md). Ctrl-C stops it."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hil_bridge.errors import HilError
from hil_bridge.view import server

DEFAULT_PORT = 8765


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hil view``."""
    p = sub.add_parser("view", help="serve a run's page (3D scene, plots, bus trace) "
                                    "on 127.0.0.1", description=__doc__)
    p.add_argument("dir", type=Path, metavar="DIR", help="a run's --out folder")
    p.add_argument("--port", type=int, default=DEFAULT_PORT,
                   help=f"TCP port on 127.0.0.1 (default {DEFAULT_PORT}; 0: a free one)")
    p.set_defaults(func=main)


def _going(d: Path) -> tuple[bool, str | None]:
    """Whether a run is writing into ``d`` now, and its scenario's kind (from its
    ``monitor.json``; None when unknown)."""
    from hil_bridge.run import run_going

    if not run_going(d):
        return False, None
    try:
        from hil_bridge import scenario as scenario_mod

        name = json.loads((d / "monitor.json").read_text()).get("run")
        return True, scenario_mod.load(str(name)).kind if name else None
    except (OSError, ValueError, HilError):
        return True, None


def main(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C (a run still going: its page follows it)."""
    live, kind = _going(args.dir)
    srv = server.serve(args.dir, args.port, live=live, kind=kind)
    print(f"hil view: {args.dir}{' (running)' if live else ''} at {server.url(srv)} "
          "(Ctrl-C stops)", flush=True)
    try:
        srv.serve_forever()
    except KeyboardInterrupt:
        print("hil view: stopped", file=sys.stderr)
    finally:
        srv.server_close()
    return 0
