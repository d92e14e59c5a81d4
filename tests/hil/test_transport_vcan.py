"""hcan (C) <-> python-can on real SocketCAN vcan (runs in the VM: ``hil vm``).

Same exchange as test_transport.py (dlc 0..8, standard and extended ids, RTR,
data intact, order, 10,000 frames) plus ``candump`` showing the C program's
frames, kernel filters, error frames, and a missing interface.
"""

from __future__ import annotations

import json
import socket
import subprocess
import time

import can
import pytest
from test_transport import fmt, frames_of, py_messages, short, start_recv, stats_of

from hil_bridge import bus

pytestmark = pytest.mark.vcan

N_FRAMES = 10_000


def _deep_queue(b: can.BusABC) -> can.BusABC:
    """A python-can socketcan bus with a receive queue that holds a burst."""
    b.socket.setsockopt(socket.SOL_SOCKET, getattr(socket, "SO_RCVBUFFORCE", 33), 32 << 20)
    return b


def test_c_to_python_and_candump(bin_path, can_base):
    ch = bus.derive_channel(can_base, 1)
    iface = short(ch)
    dump = subprocess.Popen(["candump", "-r", str(32 << 20), "-n", str(N_FRAMES), iface],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        with _deep_queue(bus.open_bus(ch)) as pybus:
            # candump has no ready signal: wait until its receiver is registered
            # (python-can's and candump's show in the kernel's receive lists).
            for _ in range(400):
                if _receivers(iface) >= 2:
                    break
                time.sleep(0.05)
            assert _receivers(iface) >= 2, "candump did not start"
            send = subprocess.run(
                [str(bin_path("hcan_tool")), "send", ch, "--count", str(N_FRAMES), "--mix",
                 "--id-min", "0x700", "--id-max", "0x3FFFF", "--seed", "9", "--batch", "8",
                 "--print"],
                capture_output=True, text=True, timeout=120,
            )
            assert send.returncode == 0, send.stderr
            sent = [ln.rstrip() for ln in frames_of(send.stdout)]
            got = []
            while len(got) < N_FRAMES:
                msg = pybus.recv(timeout=10.0)
                if msg is None:
                    break
                got.append(fmt(iface, msg).rstrip())
        out, err = dump.communicate(timeout=60)
    finally:
        dump.kill()
    assert len(sent) == N_FRAMES
    assert got == sent
    # candump right-aligns standard ids once it has seen an extended one: compare
    # the fields, not the padding.
    assert [ln.split() for ln in out.splitlines()] == [ln.split() for ln in sent], err


def _receivers(iface: str) -> int:
    """Raw-socket receivers on iface per /proc/net/can/rcvlist_all."""
    try:
        with open("/proc/net/can/rcvlist_all") as f:
            return sum(1 for ln in f if ln.split()[:1] == [iface])
    except OSError:
        return 0


def test_python_to_c(bin_path, can_base):
    ch = bus.derive_channel(can_base, 2)
    msgs = py_messages(N_FRAMES, seed=13)
    recv = start_recv(bin_path("hcan_tool"), ch, "--count", str(N_FRAMES), "--idle-ms", "10000")
    try:
        with bus.open_bus(ch) as pybus:
            for m in msgs:
                pybus.send(m)
        out, err = recv.communicate(timeout=120)
    finally:
        recv.kill()
    assert recv.returncode == 0, err
    assert [ln.rstrip() for ln in frames_of(out)] == [fmt(short(ch), m).rstrip() for m in msgs]
    assert stats_of(out)["rx_frames"] == N_FRAMES


def test_kernel_filters(bin_path, can_base):
    ch = bus.derive_channel(can_base, 3)
    recv = start_recv(bin_path("hcan_tool"), ch, "--count", "3", "--idle-ms", "5000",
                      "--filter", "120:7F0", "--filter", "80ABCDEF:9FFFFFFF")
    try:
        with bus.open_bus(ch) as pybus:
            for ident, ext in [(0x130, False), (0x121, False), (0x1EF, False),
                               (0xABCDEF, True), (0x12F, False)]:
                pybus.send(can.Message(arbitration_id=ident, is_extended_id=ext, data=b"\x01"))
        out, err = recv.communicate(timeout=30)
    finally:
        recv.kill()
    c = short(ch)
    assert [ln.rstrip() for ln in frames_of(out)] == [
        f"{c}  121   [1]  01", f"{c}  00ABCDEF   [1]  01", f"{c}  12F   [1]  01"]
    assert stats_of(out)["rx_filtered"] == 0  # the kernel filtered; hcan never saw them


def test_error_frame_reaches_hcan(bin_path, can_base):
    """hcan sets CAN_RAW_ERR_FILTER to all classes: an error frame written on the
    interface (vcan never makes its own) arrives with HAL_CAN_ERR_FLAG."""
    ch = bus.derive_channel(can_base, 4)
    recv = start_recv(bin_path("hcan_tool"), ch, "--count", "2", "--idle-ms", "5000")
    try:
        with bus.open_bus(ch) as pybus:
            pybus.send(can.Message(arbitration_id=0x040, is_extended_id=False,
                                   is_error_frame=True, data=bytes(8)))  # CAN_ERR_BUSOFF
            pybus.send(can.Message(arbitration_id=0x7, is_extended_id=False, data=b"\x05"))
        out, err = recv.communicate(timeout=30)
    finally:
        recv.kill()
    assert [ln.rstrip() for ln in frames_of(out)] == [
        f"{short(ch)}  00000040   [8]  ERRORFRAME", f"{short(ch)}  007   [1]  05"], err


def test_missing_interface(bin_path):
    for argv in ([str(bin_path("hcan_tool")), "recv", "socketcan:vcan99"],
                 [str(bin_path("lockstep_probe")), "--nodes", "1", "--base", "socketcan:vcan99"]):
        r = subprocess.run(argv, capture_output=True, text=True, timeout=10)
        assert r.returncode == 2
        assert r.stderr.splitlines() == [
            f"{argv[0].rsplit('/', 1)[1]}: error: socketcan:vcan100: no such CAN interface"
            if "lockstep" in argv[0] else
            "hcan_tool: error: socketcan:vcan99: no such CAN interface"]


def test_lockstep_probe_on_vcan(bin_path, can_base):
    r = subprocess.run([str(bin_path("lockstep_probe")), "--nodes", "2", "--ticks", "100",
                        "--warmup", "10", "--base", can_base],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert res["ticks"] == 100 and res["ticks_per_s"] > 0
