"""The attack sender of issue 18 (tests/hil/test_trust.py): what a stranger with a
shell in a run's network namespace can do with a plain socket, as datagrams in
python-can's udp_multicast format sent to a run's ports.

As a host script (``host.script = "tests.hil.trust_attack:attacking"``) it runs the
youBot's ``youbot-ptp`` script and, at tick ``host.options.attack_at``, sends the
attack ``host.options.attack`` against ``host.options.base``: the attack lands
inside a lockstep tick (the plant waits for this host's ACK), so it is part of
the run whatever the machine's load. As a command::

    python tests/hil/trust_attack.py --base udp_multicast:239.74.163.2?port=43113 \\
        --attack forged_ack --tick 100
"""

from __future__ import annotations

import argparse
import os
import socket
import struct
import sys
import time
from collections.abc import Callable, Generator
from typing import Any

from hil_bridge import proto
from hil_bridge.bus import UDP_DEFAULT_PORT, derive_channel, parse_channel
from hil_bridge.lockstep import encode_frame

#: the youBot run's ports: joints 1..5, the host 6 (monitor 0)
HOST_PORT = 6
SIM_TICK = proto.frame_id("SIM_TICK")
SIM_ACK = proto.frame_id("SIM_ACK")
SIM_HELLO = proto.frame_id("SIM_HELLO")
SIM_STOP = proto.frame_id("SIM_STOP")
JOINT_DRIVE = proto.frame_id("JOINT_DRIVE")
#: a datagram of 0xff bytes as large as UDP allows: 65507 msgpack objects
JUNK = b"\xff" * 65507


class Sender:
    """A plain UDP socket aimed at port *k* of a run's base."""

    def __init__(self, base: str) -> None:
        self.base = base
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF,
                             socket.inet_aton("127.0.0.1"))
        self.sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)

    def addr(self, k: int) -> tuple[str, int]:
        _, group, port = parse_channel(derive_channel(self.base, k))
        return group, port or UDP_DEFAULT_PORT

    def raw(self, k: int, data: bytes) -> None:
        self.sock.sendto(data, self.addr(k))

    def frame(self, k: int, arb_id: int, data: bytes, ext: bool = True) -> None:
        raw = encode_frame(arb_id, ext, data)
        assert raw is not None
        self.raw(k, raw)

    def close(self) -> None:
        self.sock.close()


def drive_other_joint(s: Sender, tick: int) -> None:
    """Case 1: JOINT_DRIVE naming joint 1 (32767 mA, enabled) on joint 5's port."""
    data = proto.message("JOINT_DRIVE").encode(
        {"winding_current_mA": 32767, "pwm": 0, "phase_voltage_mV": 0, "motor_enable": 1,
         "joint": 1})
    s.frame(5, JOINT_DRIVE, bytes(data))


def forged_ack(s: Sender, tick: int) -> None:
    """Case 2: SIM_ACK(k, 0, next_tick_delta 65535) on joint 1's port, 24 times."""
    for k in range(tick, tick + 24):
        s.frame(1, SIM_ACK, struct.pack("<IHH", k, 0, 0xFFFF))


def forged_tick_us(s: Sender, tick: int) -> None:
    """Case 3: SIM_TICK(k, tick_us 0xFFFFFFFF) on joint 1's port."""
    s.frame(1, SIM_TICK, struct.pack("<II", tick + 1, 0xFFFFFFFF))


def forged_tick_max(s: Sender, tick: int) -> None:
    """Case 3: SIM_TICK(2^31 - 1, 1000) on joint 1's port."""
    s.frame(1, SIM_TICK, struct.pack("<II", 2**31 - 1, 1000))


def forged_ticks5(s: Sender, tick: int) -> None:
    """Case 3: five SIM_TICKs with a plausible tick_us (20 ms) on port 1 (the
    helicopter's flight_ctrl), right after it started."""
    for k in range(tick + 1, tick + 6):
        s.frame(1, SIM_TICK, struct.pack("<II", k, 20000))


def host_port_tmcl(s: Sender, tick: int) -> None:
    """Case 6: TMCL MST (stop motor) to joint 1, sent on the host's port."""
    s.frame(HOST_PORT, 1, bytes([3, 0, 0, 0, 0, 0, 0]), ext=False)


def stop(s: Sender, tick: int) -> None:
    """Case 7: one SIM_STOP(end) on joint 2's port."""
    s.frame(2, SIM_STOP, bytes([0]))


def hello_spray(s: Sender, tick: int) -> None:
    """Case 7: SIM_HELLOs (proto 2, a guessed secret) on every port."""
    for k in range(1, HOST_PORT + 1):
        s.frame(k, SIM_HELLO, struct.pack("<BBHBxH", k, 1, 1, 2, 0x1234))


def junk(s: Sender, tick: int) -> None:
    """Case 8: 64 KiB datagrams of 0xff on every batched port, 10 each."""
    for _ in range(10):
        for k in range(1, HOST_PORT + 1):
            s.raw(k, JUNK)


def monitor_babble(s: Sender, tick: int) -> None:
    """Case 5: 3000 frames on the monitor within one tick (more than a port's
    per-tick input)."""
    for i in range(3000):
        s.frame(0, 0x7F0, struct.pack("<H", i), ext=False)


def none(s: Sender, tick: int) -> None:
    """Nothing: the clean run with the same host schedule."""


ATTACKS: dict[str, Callable[[Sender, int], None]] = {
    f.__name__: f for f in (none, drive_other_joint, forged_ack, forged_tick_us, forged_tick_max,
                            forged_ticks5, host_port_tmcl, stop, hello_spray, junk,
                            monitor_babble)
}
#: how long ``wait_flag`` holds its tick at most
WAIT_FLAG_S = 60.0


def wait_flag(path: str) -> None:
    """Hold the run inside this tick until the file ``path`` exists (case 4: a
    second run on the same base runs meanwhile)."""
    end = time.monotonic() + WAIT_FLAG_S
    while not os.path.exists(path) and time.monotonic() < end:
        time.sleep(0.01)


def attack(base: str, name: str, tick: int) -> None:
    """Send attack ``name`` (a key of :data:`ATTACKS`) to the run on ``base``."""
    s = Sender(base)
    try:
        ATTACKS[name](s, tick)
    finally:
        s.close()


def attacking(host: Any) -> Generator[int, None, dict]:
    """Host script: the kind's own (``host.options.inner``, default ``youbot-ptp``),
    with the attack sent at tick ``attack_at``."""
    from hil_bridge import vehicles
    from hil_bridge.lockstep import load_script

    opts = host.options
    at = int(opts["attack_at"])
    gen = load_script(vehicles.resolve_host_script(str(opts.get("inner", "youbot-ptp"))))(host)
    sent = False
    while True:
        try:
            n = next(gen)
        except StopIteration as done:
            return dict(done.value or {})
        if not sent and host.tick + n > at:
            if host.tick < at:
                yield at - host.tick
                n -= at - host.tick
            if opts["attack"] == "wait_flag":
                wait_flag(str(opts["flag"]))
            else:
                attack(str(opts["base"]), str(opts["attack"]), host.tick)
            sent = True
        if n > 0:
            yield n


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="trust_attack", description=__doc__.splitlines()[0])
    p.add_argument("--base", required=True, help="the run's base channel")
    p.add_argument("--attack", required=True, choices=sorted(ATTACKS))
    p.add_argument("--tick", type=int, default=0, help="the tick the forged frames name")
    a = p.parse_args(argv)
    attack(a.base, a.attack, a.tick)
    return 0


if __name__ == "__main__":
    sys.exit(main())
