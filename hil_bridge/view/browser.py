"""Headless Chromium (Debian's ``chromium``) driven over the DevTools protocol: open
the page, evaluate JavaScript, take screenshots. Used by the page's tests and by
``tools/view_figures.py`` (the screenshots in docs/figures); no driver download,
loopback only, WebGL through SwiftShader (``--enable-unsafe-swiftshader``:
Chromium >= 139 refuses software WebGL without it)."""

from __future__ import annotations

import base64
import itertools
import json
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from hil_bridge.errors import ConfigError, RunError

#: how long Chromium may take to start and write its DevTools port, s
START_S = 30.0


def executable() -> str:
    """The Chromium binary.

    :raises ConfigError: not installed (Debian package ``chromium``).
    """
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    raise ConfigError("chromium not found: install the Debian package chromium "
                      "(tools/bootstrap.sh does)")


class Chromium:
    """One headless Chromium with one page (a context manager)."""

    def __init__(self, width: int = 1400, height: int = 900) -> None:
        import websocket

        self._dir = tempfile.mkdtemp(prefix="hil-chromium-")
        self.proc = subprocess.Popen(
            [executable(), "--headless", "--no-sandbox", "--disable-gpu-sandbox",
             "--enable-unsafe-swiftshader", "--use-angle=swiftshader",
             f"--user-data-dir={self._dir}", "--remote-debugging-address=127.0.0.1",
             "--remote-debugging-port=0", "--no-first-run", "--no-default-browser-check",
             "--disable-background-networking", "--disable-component-update",
             "--disable-sync", "--metrics-recording-only", "--mute-audio",
             f"--window-size={width},{height}", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        port_file = Path(self._dir) / "DevToolsActivePort"
        deadline = time.monotonic() + START_S
        while not (port_file.is_file() and port_file.read_text().count("\n") >= 1):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.close()
                raise RunError("chromium did not start (no DevToolsActivePort)")
            time.sleep(0.05)
        port = int(port_file.read_text().split()[0])
        import urllib.request

        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
            pages = [p for p in json.load(r) if p.get("type") == "page"]
        self.ws = websocket.create_connection(pages[0]["webSocketDebuggerUrl"], timeout=60,
                                              suppress_origin=True)
        self._ids = itertools.count(1)
        self.console: list[str] = []
        self.cdp("Runtime.enable")
        self.cdp("Page.enable")

    def cdp(self, method: str, **params: Any) -> dict[str, Any]:
        """One DevTools command; its result (events seen meanwhile: console kept)."""
        i = next(self._ids)
        self.ws.send(json.dumps({"id": i, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == i:
                if "error" in msg:
                    raise RunError(f"chromium {method}: {msg['error'].get('message')}")
                return msg.get("result", {})
            if msg.get("method") == "Runtime.consoleAPICalled":
                self.console.append(" ".join(str(a.get("value", a.get("description", "")))
                                             for a in msg["params"].get("args", [])))
            elif msg.get("method") == "Runtime.exceptionThrown":
                d = msg["params"]["exceptionDetails"]
                self.console.append("exception: " + str(d.get("exception", {}).get(
                    "description", d.get("text"))))

    def goto(self, url: str) -> None:
        """Open ``url`` (returns when it is loading; wait on the page with :meth:`eval`)."""
        self.cdp("Page.navigate", url=url)

    def eval(self, expr: str, timeout_s: float = 60.0) -> Any:
        """The value of a JavaScript expression (promises awaited)."""
        r = self.cdp("Runtime.evaluate", expression=expr, awaitPromise=True,
                      returnByValue=True, timeout=int(timeout_s * 1000))
        if "exceptionDetails" in r:
            raise RunError(f"page: {r['exceptionDetails'].get('exception', {}).get('description')}")
        return r.get("result", {}).get("value")

    def wait(self, expr: str, timeout_s: float = 60.0) -> Any:
        """Wait (in the page, no polling from here) until ``expr`` is truthy; its value."""
        js = (f"new Promise((ok, no) => {{ const t0 = performance.now(); (function f() {{"
              f" let v; try {{ v = ({expr}); }} catch (e) {{ v = undefined; }}"
              f" if (v) ok(v); else if (performance.now() - t0 > {timeout_s * 1000})"
              f" no(new Error('timed out waiting for: ' + {json.dumps(expr)}));"
              f" else setTimeout(f, 20); }})(); }})")
        return self.eval(js, timeout_s + 5)

    def screenshot(self, out: Path) -> Path:
        """A PNG of the page's viewport."""
        r = self.cdp("Page.captureScreenshot", format="png")
        out.write_bytes(base64.b64decode(r["data"]))
        return out

    def close(self) -> None:
        """End Chromium (this object's own process) and remove its profile."""
        try:
            if getattr(self, "ws", None):
                self.ws.close()
        finally:
            if self.proc.poll() is None:
                self.proc.terminate()
                try:
                    self.proc.wait(10)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait()
            shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self) -> Chromium:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
