"""The page's server: 127.0.0.1 only, the run's data as JSON, the page and its pinned
scripts from ``static/`` (nothing from the internet).

* ``/``: the page (``static/index.html``); ``/static/...``: its files;
* ``/api/runs``: the runs of the folder (``[{"name", "finished"}]``);
* ``/api/run?name=NAME``: one run (:func:`hil_bridge.view.runview.to_json`),
  re-read when its files changed (a live run: ``hil run --view``).
"""

from __future__ import annotations

import errno
import json
import mimetypes
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, urlparse

from hil_bridge.errors import ConfigError, RunError

HOST = "127.0.0.1"
STATIC = Path(__file__).resolve().parent / "static"
#: the most bus-trace rows a live page gets per update (a finished run: all)
LIVE_TRACE = 2000


class RunFolder:
    """The runs of one folder, each loaded again when its files change."""

    def __init__(self, root: Path, live: bool = False, kind: str | None = None) -> None:
        self.root = root
        self.live = live
        self.kind = kind
        self._cache: dict[str, tuple[tuple[float, ...], bytes]] = {}
        self._lock = threading.Lock()

    def runs(self) -> list[Path]:
        """The run folders (live: those that have started writing)."""
        from hil_bridge.view.scene import runs_in

        try:
            return runs_in(self.root, self.live)
        except ConfigError:
            if self.live:
                return []
            raise

    def going(self) -> bool:
        """Whether a ``hil run`` still writes into the folder (its lock is held)."""
        from hil_bridge.run import run_going

        return self.live and run_going(self.root)

    def _stamp(self, d: Path) -> tuple[float, ...]:
        out = []
        for n in ("trajectory.csv", "bus.log", "plant_summary.json", "host_result.json"):
            try:
                st = (d / n).stat()
                out += [st.st_mtime, float(st.st_size)]
            except OSError:
                out += [0.0, 0.0]
        parent = d.parent / "summary.json"
        own = d / "summary.json"
        for s in (own, parent):
            try:
                out.append(s.stat().st_mtime)
            except OSError:
                out.append(0.0)
        return tuple(out)

    def run_json(self, name: str | None) -> bytes:
        """The JSON of run ``name`` (default: the first).

        :raises KeyError: no such run; :raises RunError: not readable yet.
        """
        from hil_bridge.view import runview

        runs = self.runs()
        if not runs:
            raise RunError("no run has started writing yet")
        pick = runs[0] if not name else next((r for r in runs if r.name == name), None)
        if pick is None:
            raise KeyError(name)
        key = pick.name
        going = self.going()
        stamp = (*self._stamp(pick), going)
        with self._lock:
            hit = self._cache.get(key)
            if hit and hit[0] == stamp:
                return hit[1]
            v = runview.load(pick, key if pick != self.root else self.root.name,
                            self.kind if self.live else None)
            js = runview.to_json(v, None if v.finished else LIVE_TRACE)
            # final: nothing will change any more (the hil run that writes it has ended)
            js["final"] = v.finished and not going
            body = json.dumps(js, allow_nan=False, default=_nan).encode()
            self._cache[key] = (stamp, body)
            return body


def _nan(o: Any) -> Any:  # pragma: no cover - only numpy scalars reach here
    return float(o)


def _handler(folder: RunFolder) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        server_version = "hil-view"

        def log_message(self, fmt: str, *args: Any) -> None:  # quiet
            return None

        def _send(self, code: int, body: bytes, ctype: str) -> None:
            self.send_response(code)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def do_GET(self) -> None:  # noqa: N802 - http.server's name
            u = urlparse(self.path)
            q = parse_qs(u.query)
            try:
                if u.path in ("/", "/index.html"):
                    self._file(STATIC / "index.html")
                elif u.path.startswith("/static/"):
                    p = (STATIC / u.path[len("/static/"):]).resolve()
                    if STATIC not in p.parents or not p.is_file():
                        self._send(404, b"not found\n", "text/plain")
                    else:
                        self._file(p)
                elif u.path == "/api/runs":
                    runs = [{"name": r.name if r != folder.root else folder.root.name,
                             "id": "" if r == folder.root else r.name,
                             "finished": (r / "plant_summary.json").is_file()}
                            for r in folder.runs()]
                    self._send(200, json.dumps({"live": folder.live, "going": folder.going(),
                                                "runs": runs}).encode(),
                               "application/json")
                elif u.path == "/api/run":
                    self._send(200, folder.run_json((q.get("name") or [""])[0] or None),
                               "application/json")
                else:
                    self._send(404, b"not found\n", "text/plain")
            except KeyError:
                self._send(404, b'{"error": "no such run"}', "application/json")
            except (RunError, ConfigError) as exc:
                self._send(503, json.dumps({"error": str(exc)}).encode(), "application/json")
            except (BrokenPipeError, ConnectionResetError):
                pass

        def _file(self, p: Path) -> None:
            ctype = mimetypes.guess_type(p.name)[0] or "application/octet-stream"
            if p.suffix == ".js":
                ctype = "text/javascript"
            self._send(200, p.read_bytes(), ctype)

    return Handler


def serve(root: Path, port: int = 0, live: bool = False, kind: str | None = None
          ) -> ThreadingHTTPServer:
    """A server for the runs of ``root`` on 127.0.0.1:``port`` (0: a free one), not yet
    serving (call ``serve_forever``, or run it in a thread).

    :param kind: the scenario kind of a live run (draws its scene before the plant
        names its model).
    :raises ConfigError: the folder is not a run (unless ``live``), or the port is taken.
    """
    folder = RunFolder(root, live, kind)
    if not live:
        folder.runs()  # a folder that is not a run: one line, exit 2
    try:
        srv = ThreadingHTTPServer((HOST, port), _handler(folder))
    except OSError as exc:
        if exc.errno in (errno.EADDRINUSE, errno.EACCES):
            raise ConfigError(f"port {port} on {HOST}: {exc.strerror}") from None
        raise
    srv.daemon_threads = True
    return srv


def url(srv: ThreadingHTTPServer) -> str:
    """The page's address."""
    return f"http://{HOST}:{srv.server_address[1]}/"


def serve_in_thread(root: Path, port: int = 0, live: bool = True, kind: str | None = None
                    ) -> ThreadingHTTPServer:
    """:func:`serve` in a daemon thread (``hil run --view``: ``kind`` the scenario's);
    stop with ``shutdown()``."""
    srv = serve(root, port, live, kind)
    threading.Thread(target=srv.serve_forever, name="hil-view", daemon=True).start()
    return srv
