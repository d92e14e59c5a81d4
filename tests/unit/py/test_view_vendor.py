"""The page's scripts are the pinned npm packages' own files (hil_bridge/view/static/vendor,
``pins.json``), and the page loads nothing from anywhere else."""

from __future__ import annotations

import hashlib
import json
import re

from hil_bridge.view.server import STATIC

VENDOR = STATIC / "vendor"
PINS = {k: v for k, v in json.loads((VENDOR / "pins.json").read_text()).items()
        if not k.startswith("_")}


def test_vendored_files_are_the_pinned_ones() -> None:
    """Every vendored file has the SHA-256 recorded from the pinned tarball (whose
    registry integrity ``pins.json`` keeps), a licence beside it, and nothing else
    lies in vendor/."""
    listed = {VENDOR / "pins.json"}
    for name, pin in PINS.items():
        assert re.fullmatch(r"\d+\.\d+\.\d+", pin["version"]), name
        assert "LICENSE" in pin["sha256"], name
        for rel, sha in pin["sha256"].items():
            path = VENDOR / name / rel
            listed.add(path)
            assert hashlib.sha256(path.read_bytes()).hexdigest() == sha, path
    assert {p for p in VENDOR.rglob("*") if p.is_file()} == listed
    rev = re.search(r"REVISION = '(\d+)'", (VENDOR / "three/build/three.core.js").read_text())
    assert rev and f"0.{rev.group(1)}.0" == PINS["three"]["version"]


def test_page_loads_only_shipped_files() -> None:
    """No URL of another host in the page, its script or its style; every file they
    name is shipped."""
    for f in ("index.html", "app.js", "style.css"):
        text = (STATIC / f).read_text()
        assert not re.search(r"https?://", text), f
        for ref in re.findall(r"""["'](/static/[^"']+)["']""", text):
            assert (STATIC / ref[len("/static/"):]).is_file(), (f, ref)
