"""joint_ctrl on real SocketCAN (runs in the VM: ``hil vm -- .venv/bin/pytest
-m vcan tests/hil/test_tmcl_vcan.py``): python-can requests on ``can7`` and
PyTrinamic's own unmodified SocketCAN TMCL adapter (which accepts only
can0..can7 and filters replies by host id under mask 0x7F)."""

from __future__ import annotations

import struct
import subprocess
import time

import can
import pytest

pytestmark = [pytest.mark.vcan, pytest.mark.timeout(120)]

PORT = "can7"
JOINT = 1


@pytest.fixture
def node(bin_path):
    p = subprocess.Popen(
        [
            str(bin_path("joint_ctrl")),
            "--joint",
            str(JOINT),
            "--realtime",
            "--bus",
            f"socketcan:{PORT}",
        ],
        stderr=subprocess.PIPE,
        text=True,
    )
    b = can.Bus(interface="socketcan", channel=PORT)
    try:
        end = time.monotonic() + 10
        while time.monotonic() < end:
            b.send(
                can.Message(
                    arbitration_id=JOINT, data=bytes([6, 4, 0, 0, 0, 0, 0]), is_extended_id=False
                )
            )
            m = b.recv(0.2)
            if m is not None and m.arbitration_id == 0x40 + JOINT:
                break
        else:
            pytest.fail(f"joint_ctrl did not answer on {PORT}: {p.poll()}")
        yield b
    finally:
        b.shutdown()
        p.terminate()
        p.wait(5)


def _ask(b: can.BusABC, data: bytes) -> can.Message:
    while b.recv(0) is not None:
        pass
    b.send(can.Message(arbitration_id=JOINT, data=data, is_extended_id=False))
    end = time.monotonic() + 2
    while (left := end - time.monotonic()) > 0:
        m = b.recv(left)
        if m is not None and m.arbitration_id == 0x40 + JOINT:
            return m
    pytest.fail("no reply")


def test_python_can_requests(node):
    m = _ask(node, bytes([6, 6, 0, 0, 0, 0, 0]))
    assert m.dlc == 7 and m.data[1] == 100 and struct.unpack(">i", bytes(m.data[3:7]))[0] == 5768
    d = bytes([5, 7, 0]) + struct.pack(">i", 450)
    m = _ask(node, d + bytes([(JOINT + sum(d) + 1) & 0xFF]))
    assert m.data[1] == 1  # wrong checksum
    m = _ask(node, bytes([136, 0, 0, 0, 0, 0, 0, (JOINT + 136) & 0xFF]))
    assert bytes(m.data) == b"1610V200"


def test_pytrinamic_socketcan_adapter(node):
    from pytrinamic.connections.can_tmcl.socketcan_tmcl_interface import SocketcanTmclInterface

    iface = SocketcanTmclInterface(
        PORT, 1000000, host_id=0x40 + JOINT, module_id=JOINT, timeout_s=2
    )
    # PyTrinamic sets its host-id filter only after opening the socket: frames
    # the node sent in between (JOINT_DRIVE, 1 kHz on its own port) sit in the
    # queue unfiltered and would be taken for a reply. Drain them once; the
    # adapter itself is used unmodified.
    while iface._connection.recv(0) is not None:
        pass
    try:
        assert iface.get_axis_parameter(6, 0) == 5768
        iface.set_axis_parameter(7, 0, 450)
        assert iface.get_axis_parameter(7, 0) == 450
        assert iface.get_global_parameter(70, 0) == 0x40 + JOINT
        assert iface.get_version_string() == "1610V200"
    finally:
        iface.close()
