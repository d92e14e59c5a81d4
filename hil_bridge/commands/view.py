"""``hil view DIR [--port N]``: serve the page of a finished run (or of a run still
being written) on 127.0.0.1: its 3D scene, synchronised plots, the bus trace
with decoded signals and a filter, the event timeline and a time slider.
Every script it loads ships with the project (docs/view.md). Ctrl-C stops it."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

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


def main(args: argparse.Namespace) -> int:
    """Serve until Ctrl-C."""
    srv = server.serve(args.dir, args.port, live=False)
    print(f"hil view: {args.dir} at {server.url(srv)} (Ctrl-C stops)", flush=True)
    try:
        srv.serve_forever()
    except KeyboardInterrupt:
        print("hil view: stopped", file=sys.stderr)
    finally:
        srv.server_close()
    return 0
