"""Corruption by the kernel's can-gw on vcan (runs in ``hil vm``), and the hub's
fault engine doing the same modification: same frames out.

A ``cangw -A -s vcanX -d vcanY -e -f ID:MASK -m XOR:D:...`` rule routes and
corrupts frames between two vcan interfaces; the fault script with
``modify = ["XOR:D:..."]`` compiles to a hub rule that ``flt_check`` applies
to the same input frames.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import can
import pytest

from hil_bridge.faults import FaultScript

pytestmark = pytest.mark.vcan
REPO = Path(__file__).resolve().parents[2]
MODS = ["XOR:D:000.0.00000000000000FF", "AND:D:000.0.F0FFFFFFFFFFFFFF",
        "SET:L:000.8.0000000000000000"]


def _ifaces(base: str) -> tuple[str, str]:
    name = base.split(":", 1)[1]
    stem, n = name.rstrip("0123456789"), int(name[len(name.rstrip("0123456789")):])
    return f"{stem}{n + 6}", f"{stem}{n + 7}"  # the block's last two: no run uses them here


def _cangw(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(["cangw", *args], capture_output=True, text=True, timeout=10)


def test_cangw_xor_matches_hub_engine(can_base, build_dir, tmp_path):
    if shutil.which("cangw") is None:
        pytest.skip("cangw (can-utils) not installed")
    src, dst = _ifaces(can_base)
    rule = ["-s", src, "-d", dst, "-e", "-f", "123:7FF"]
    for m in MODS:
        rule += ["-m", m]
    r = _cangw("-A", *rule)
    assert r.returncode == 0, r.stderr
    frames = [bytes([i, 0x11 * i & 0xFF, 0xAA, 0x55, 0, 0xFF, i ^ 0x5A, 0x80]) for i in range(8)]
    got: list[can.Message] = []
    try:
        with can.Bus(interface="socketcan", channel=dst) as rx, \
                can.Bus(interface="socketcan", channel=src) as tx:
            for d in frames:
                tx.send(can.Message(arbitration_id=0x123, is_extended_id=False, data=d[:5]))
                tx.send(can.Message(arbitration_id=0x124, is_extended_id=False, data=d[:5]))
            end = time.monotonic() + 5
            while len(got) < len(frames) and time.monotonic() < end:
                m = rx.recv(0.2)
                if m is not None:
                    got.append(m)
            time.sleep(0.1)
            m = rx.recv(0.1)
            assert m is None, f"can-gw forwarded a frame outside its filter: {m}"
    finally:
        _cangw("-D", *rule)
    assert [m.arbitration_id for m in got] == [0x123] * len(frames)
    kernel = [bytes(m.data) for m in got]
    # the hub's engine, same modifications, same inputs
    script = FaultScript.build([{"class": "corrupt", "id": 0x123, "modify": MODS}])
    rules = script.write_rules(tmp_path / "r.flt")
    tool = build_dir / "bin" / "flt_check"
    if not os.access(tool, os.X_OK):
        pytest.fail(f"{tool} not built")
    args = [f"{k}:0:123#{d[:5].hex().upper()}" for k, d in enumerate(frames)]
    out = subprocess.run([str(tool), str(rules), *args], capture_output=True, text=True,
                         timeout=20, check=True).stdout.splitlines()
    hub = [bytes.fromhex(line.split("#", 1)[1]) for line in out if " +0 " in line]
    assert hub == kernel
    # what the modifications mean: dlc 5 -> 8 (SET:L), byte 0 high nibble kept, byte 7 ^ 0xFF
    for d, k in zip(frames, kernel, strict=True):
        assert len(k) == 8 and k[0] == d[0] & 0xF0 and k[7] == 0xFF and k[1:5] == d[1:5]
