"""The page's scripts are the pinned npm packages' own files (hil_bridge/view/static/vendor,
``pins.json``), and the page loads nothing from anywhere else."""

from __future__ import annotations

import base64
import hashlib
import json
import os
import re
import shutil
import subprocess
import tarfile
from pathlib import Path

import pytest

from hil_bridge.view.server import STATIC

VENDOR = STATIC / "vendor"
PINS = {k: v for k, v in json.loads((VENDOR / "pins.json").read_text()).items()
        if not k.startswith("_")}


def test_vendored_files_are_the_pinned_ones() -> None:
    """Every vendored file has the hash recorded from the pinned tarball, a licence
    beside it, and nothing else lies in vendor/."""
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


@pytest.mark.slow
def test_vendored_files_equal_the_registrys(tmp_path: Path) -> None:
    """``npm pack NAME@VERSION`` (needs the npm registry: HIL_SLOW=1, outside the
    network namespace): the tarball has the pinned integrity and the same files."""
    if not os.environ.get("HIL_SLOW"):
        pytest.skip("needs the npm registry: HIL_SLOW=1")
    npm = shutil.which("npm")
    assert npm, "npm not installed"
    for name, pin in PINS.items():
        r = subprocess.run([npm, "pack", f"{name}@{pin['version']}", "--silent"],
                           cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        tgz = tmp_path / r.stdout.strip().splitlines()[-1]
        algo, _, want = pin["integrity"].partition("-")
        got = base64.b64encode(hashlib.new(algo, tgz.read_bytes()).digest()).decode()
        assert got == want, name
        with tarfile.open(tgz) as t:
            for rel, sha in pin["sha256"].items():
                data = t.extractfile(f"package/{rel}").read()  # type: ignore[union-attr]
                assert hashlib.sha256(data).hexdigest() == sha, (name, rel)
