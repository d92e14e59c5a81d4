"""Shared pytest fixtures (owned by the transport part; others may append fixtures).

* ``build_dir``: the CMake build directory, ``$HIL_BUILD_DIR`` or ``<repo>/build``.
* ``bin_path(name)``: an executable in ``build_dir/bin``; fails naming the target to
  build when it is missing.
* ``run_base`` / ``can_base``: a udp_multicast / socketcan base channel no other
  live run or xdist worker uses (released after the test).
* Tests marked ``hil`` or ``vcan`` fail loudly unless the process is in a
  loopback-only network namespace (``tools/in_netns``; the ``hil vm`` guest counts).
  ``vcan`` tests skip when no vcan interface exists (run them with ``hil vm``).
"""

from __future__ import annotations

import os
import signal
import subprocess
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from hil_bridge import bus, netns

REPO = Path(__file__).resolve().parent.parent

# A suite started in the background by a non-interactive shell (``make test &``, a CI
# runner's job) inherits SIGINT ignored, and exec passes SIG_IGN on: the tests that
# press Ctrl-C on a ``hil run`` (test_cli, test_youbot_hil) would see it ignored.
# A handler here is reset to the default in every child the tests start.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(scope="session")
def repo() -> Path:
    """The repository root."""
    return REPO


@pytest.fixture(scope="session")
def build_dir() -> Path:
    """The build directory: ``$HIL_BUILD_DIR`` (engineers use their own) or ``build``."""
    return Path(os.environ.get("HIL_BUILD_DIR") or REPO / "build").resolve()


@pytest.fixture(scope="session")
def bin_path(build_dir: Path) -> Callable[[str], Path]:
    """``bin_path(name)`` -> ``build_dir/bin/name``; fails the test if it was not built."""

    def get(name: str) -> Path:
        p = build_dir / "bin" / name
        if not os.access(p, os.X_OK):
            pytest.fail(
                f"{p} is missing: build it with `cmake --build {build_dir} --target {name}` "
                f"(or `make build`; HIL_BUILD_DIR selects the build directory)"
            )
        return p

    return get


@pytest.fixture
def run_base() -> Iterator[str]:
    """A udp_multicast base channel unique among live runs; released after the test."""
    base = bus.run_base("udp_multicast")
    yield base
    bus.release_base(base)


@pytest.fixture
def can_base() -> Iterator[str]:
    """A socketcan base (``socketcan:vcanN``, 8 interfaces) unique among live runs."""
    base = bus.run_base("socketcan")
    yield base
    bus.release_base(base)


def _has_vcan() -> bool:
    try:
        out = subprocess.run(
            ["ip", "-br", "link", "show", "type", "vcan"],
            capture_output=True, text=True, timeout=10,
        ).stdout
    except (OSError, subprocess.SubprocessError):
        return False
    return bool(out.strip())


_netns_ok: bool | None = None


def pytest_runtest_setup(item: pytest.Item) -> None:
    """Guard process-level tests: loopback-only netns required; vcan tests need vcan."""
    global _netns_ok
    marks = {m.name for m in item.iter_markers()}
    if not marks & {"hil", "vcan"}:
        return
    if _netns_ok is None:
        _netns_ok = netns.in_private_netns()
    if not _netns_ok:
        pytest.fail(
            "HIL tests must run inside a loopback-only network namespace (this machine "
            "routes multicast out of eth0): run `tools/in_netns .venv/bin/pytest ...` or "
            "`make test`",
            pytrace=False,
        )
    if "vcan" in marks and not _has_vcan():
        pytest.skip("needs vcan interfaces: run with `hil vm -- .venv/bin/pytest -m vcan ...`")


def pytest_ignore_collect(collection_path: Path, config: pytest.Config) -> bool | None:
    """With ``-m vcan`` (the VM run), skip importing test files that never mention
    vcan: under TCG, importing the whole suite (numpy, pinocchio...) costs minutes."""
    if (config.getoption("markexpr", "") or "").strip() != "vcan":
        return None
    if collection_path.suffix != ".py" or not collection_path.name.startswith("test_"):
        return None
    try:
        return "vcan" not in collection_path.read_text(errors="replace")
    except OSError:
        return None
