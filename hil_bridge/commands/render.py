"""``hil render DIR [--run NAME] [--out FILE.gif]``: an animation of a run's 3D
scene (the arm, the helicopter with its mission), as a GIF: ``DIR/run.gif`` by
default (for a folder of several runs, e.g. youbot-ptp's, the first firmware
run's, or ``--run NAME``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil_bridge.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hil render``."""
    p = sub.add_parser("render", help="an animated GIF of a run's 3D scene",
                       description=__doc__)
    p.add_argument("dir", type=Path, metavar="DIR", help="a run's --out folder")
    p.add_argument("--run", metavar="NAME", help="the sub-run to draw (pid, vramp, ...)")
    p.add_argument("--out", type=Path, metavar="FILE", help="the GIF (default DIR/run.gif)")
    p.add_argument("--frames", type=int, default=60, help="frames (default 60)")
    p.add_argument("--fps", type=int, default=12, help="frames per second (default 12)")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    """Draw the frames, write the GIF, say where."""
    from hil_bridge.view import render, runview
    from hil_bridge.view.scene import runs_in

    runs = runs_in(args.dir)
    if args.run:
        pick = next((r for r in runs if r.name == args.run), None)
        if pick is None:
            raise ConfigError(f"{args.dir}: no run {args.run!r} (runs: "
                              f"{', '.join(r.name for r in runs)})")
    else:
        pick = runs[0]
    out = args.out or args.dir / "run.gif"
    if out.suffix.lower() != ".gif":
        raise ConfigError(f"--out {out}: write a .gif")
    if args.frames < 2 or args.fps < 1:
        raise ConfigError("--frames must be at least 2 and --fps at least 1")
    v = runview.load(pick)
    render.render_gif(v, out, frames=args.frames, fps=args.fps)
    print(f"hil render: {out} ({args.frames} frames of {v.name}, "
          f"{float(v.scene.t_s[-1]):.2f} s sim)")
    return 0
