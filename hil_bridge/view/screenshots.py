"""``python -m hil_bridge.view.screenshots OUT RUN...``: the page of each run folder in
headless Chromium, a PNG each (``OUT/view_NAME.png``; the slider at the given
fraction of the run). Made the docs' screenshots (docs/view.md); run it inside
``tools/in_netns``."""

from __future__ import annotations

import argparse
from pathlib import Path

from hil_bridge.view import server
from hil_bridge.view.browser import Chromium


def shoot(run: Path, out: Path, at: float = 0.6) -> Path:
    """One screenshot of ``run``'s page with the slider at ``at`` (0..1) of the run."""
    srv = server.serve_in_thread(run, 0, live=False)
    try:
        with Chromium(1400, 1500) as c:
            c.goto(server.url(srv))
            c.wait("document.body.dataset.ready")
            c.eval(f"hilView.setTime(Math.round({at} * (hilView.run.t.length - 1)))")
            return c.screenshot(out)
    finally:
        srv.shutdown()
        srv.server_close()


def main() -> None:
    """Shoot each run given."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("out", type=Path)
    p.add_argument("runs", type=Path, nargs="+")
    p.add_argument("--at", type=float, default=0.6)
    a = p.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    for r in a.runs:
        print(shoot(r, a.out / f"view_{r.name}.png", a.at))


if __name__ == "__main__":
    main()
