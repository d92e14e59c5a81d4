"""The bus hub on real SocketCAN vcan (runs in the VM: ``hil vm``).

Same lockstep as test_hub.py over ``socketcan:vcanN`` ports: every echo node gets
every tick, their application frames are routed and mirrored to the monitor
interface, and a python-can tool's frame on the monitor reaches the nodes' ports.
"""

from __future__ import annotations

import json
import socket
import subprocess
import threading

import can
import pytest

from hil_bridge.bus import derive_channel, open_bus

pytestmark = pytest.mark.vcan


def _deep_queue(b: can.BusABC) -> can.BusABC:
    """A receive queue that holds the run's bursts (python is slow in the VM)."""
    b.socket.setsockopt(socket.SOL_SOCKET, getattr(socket, "SO_RCVBUFFORCE", 33), 32 << 20)
    return b


def test_lockstep_routing_and_monitor_on_vcan(bin_path, can_base, tmp_path):
    mon = _deep_queue(open_bus(derive_channel(can_base, 0)))
    j2 = _deep_queue(open_bus(derive_channel(can_base, 2)))  # a listener on node 2's port
    heard: list[can.Message] = []
    at_j2: list[can.Message] = []
    stop = threading.Event()

    def listen() -> None:
        sent = False
        while True:
            m = mon.recv(0.2)
            if m is None:
                if stop.is_set():  # set after the run: drained once it is quiet
                    break
                continue
            heard.append(m)
            if not sent and m.arbitration_id == 0x101 and m.data[0] >= 20:
                mon.send(can.Message(arbitration_id=0x555, is_extended_id=False,
                                     data=b"\x55" * 8))
                sent = True

    def listen_j2() -> None:
        while True:
            m = j2.recv(0.2)
            if m is None:
                if stop.is_set():
                    break
                continue
            if not m.is_extended_id:
                at_j2.append(m)

    threads = [threading.Thread(target=listen), threading.Thread(target=listen_j2)]
    for t in threads:
        t.start()
    echoes = [subprocess.Popen([str(bin_path("echo_node")), "--channel",
                                derive_channel(can_base, k), "--node-id", str(k),
                                "--app-id", hex(0x100 + k), "--idle-timeout-s", "20"])
              for k in (1, 2)]
    try:
        r = subprocess.run([str(bin_path("plant")), "--model", "null", "--base", can_base,
                            "--participant", "j1:echo:1:1", "--participant", "j2:echo:2:1",
                            "--duration-s", "1", "--summary", str(tmp_path / "s.json"),
                            "--bus-log", str(tmp_path / "bus.log")],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        for e in echoes:
            assert e.wait(timeout=20) == 0
    finally:
        stop.set()
        for t in threads:
            t.join(10)
        for e in echoes:
            if e.poll() is None:
                e.kill()
        mon.shutdown()
        j2.shutdown()
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["ticks"] == 1000
    assert [p["acks"] for p in s["ports"][1:]] == [1000, 1000]
    ids = [m.arbitration_id for m in heard]
    monitor = s["ports"][0]
    assert monitor["tx_errors"] == 0
    assert len(heard) == monitor["app_out"] == s["frames_routed"] - 1  # not its own 0x555
    assert ids.count(0x101) == ids.count(0x102) >= 999  # the last tick's frames stay queued
    assert not any(m.is_extended_id for m in heard)  # no simulation frames on the monitor
    assert [m.arbitration_id for m in at_j2].count(0x555) == 1
    assert "monitor 555#5555555555555555" in (tmp_path / "bus.log").read_text()
