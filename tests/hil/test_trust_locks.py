"""Run-base slots (issue 18, case 9): the lock files live in a directory only
this user can open, whatever TMPDIR says; a slot whose ports a process holds
without the reuse options hcan binds with is skipped, not handed out."""

from __future__ import annotations

import os
import socket
import stat
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import REPO

from hil_bridge import bus
from hil_bridge.errors import BusError

pytestmark = pytest.mark.hil

PICK = ("from hil_bridge import bus; import sys, time; print(bus.run_base(), flush=True); "
        "sys.stdin.read()")


def test_lock_dir_is_private_and_shared_across_tmpdirs(tmp_path, monkeypatch):
    locks = tmp_path / "locks"
    env = {**os.environ, "HIL_LOCK_DIR": str(locks), "PYTHONPATH": str(REPO)}
    env.pop("PYTEST_XDIST_WORKER", None)
    procs = []
    try:
        for t in ("t1", "t2"):  # two shells with their own TMPDIR: two slots
            (tmp_path / t).mkdir()
            procs.append(subprocess.Popen([sys.executable, "-c", PICK], stdin=subprocess.PIPE,
                                          stdout=subprocess.PIPE, text=True,
                                          env={**env, "TMPDIR": str(tmp_path / t)}))
        bases = [p.stdout.readline().strip() for p in procs]
    finally:
        for p in procs:
            p.communicate("", timeout=10)
    assert bases[0] != bases[1] and all(b.startswith("udp_multicast:") for b in bases)
    assert stat.S_IMODE(locks.stat().st_mode) == 0o700
    for f in locks.iterdir():
        assert stat.S_IMODE(f.stat().st_mode) == 0o600


def test_lock_dir_others_can_open_is_refused(tmp_path, monkeypatch):
    shared = tmp_path / "shared"
    shared.mkdir(mode=0o777)
    os.chmod(shared, 0o777)
    monkeypatch.setenv("HIL_LOCK_DIR", str(shared))
    with pytest.raises(BusError, match="not a directory only this user can open"):
        bus.run_base()
    link = tmp_path / "link"
    link.symlink_to(tmp_path)
    monkeypatch.setenv("HIL_LOCK_DIR", str(link))
    with pytest.raises(BusError, match="not a directory only this user can open"):
        bus.run_base()


def test_slot_with_a_port_bound_without_reuse_is_skipped(tmp_path, monkeypatch):
    monkeypatch.setenv("HIL_LOCK_DIR", str(tmp_path / "locks"))
    monkeypatch.delenv("PYTEST_XDIST_WORKER", raising=False)
    first = bus.run_base()
    bus.release_base(first)
    port = int(first.rsplit("=", 1)[1]) + 5  # a participant's port of that slot
    squat = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)  # no SO_REUSEADDR/PORT
    try:
        squat.bind(("", port))
        other = bus.run_base()
        try:
            assert other != first
        finally:
            bus.release_base(other)
    finally:
        squat.close()
    assert Path(tmp_path / "locks").is_dir()
