"""hcan (C) <-> python-can over udp_multicast, natively in the test netns.

Frames go both ways (dlc 0..8, standard and extended ids, RTR, data intact,
per-sender order, 10,000 frames without loss); garbage datagrams are counted
and skipped by the C library; bad channel strings exit 2 with one line; and
no datagram reaches any interface but lo.
"""

from __future__ import annotations

import json
import os
import random
import socket
import subprocess
import sys
import textwrap

import can
import pytest
from can.interfaces.udp_multicast.utils import pack_message

from hil_bridge import bus

pytestmark = pytest.mark.hil

N_FRAMES = 10_000
GROUP = "239.74.163.2"


def fmt(name: str, msg: can.Message) -> str:
    """A python-can message in hcan_tool's candump-like line format."""
    ident = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
    line = f"{name}  {ident}   [{msg.dlc}] "
    if msg.is_remote_frame:
        return line + " remote request"
    return line + "".join(f" {b:02X}" for b in msg.data)


def frames_of(out: str) -> list[str]:
    return [ln for ln in out.splitlines() if ln and not ln.startswith("#")]


def stats_of(out: str) -> dict[str, int]:
    line = [ln for ln in out.splitlines() if ln.startswith("# stats ")][-1]
    return {k: int(v) for k, v in (kv.split("=") for kv in line.split()[2:])}


def short(channel: str) -> str:
    return channel.split(":", 1)[1]


def start_recv(tool, channel: str, *args: str) -> subprocess.Popen:
    p = subprocess.Popen(
        [str(tool), "recv", channel, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True,
    )
    first = p.stdout.readline()
    assert first.strip() == "# ready", f"hcan_tool recv did not start: {first!r} {p.stderr.read()}"
    return p


def py_messages(n: int, seed: int) -> list[can.Message]:
    """Standard/extended x data/RTR cycles with dlc 0..8 and random payloads."""
    rng = random.Random(seed)
    out = []
    for i in range(n):
        ext, rtr, dlc = bool(i & 1), bool(i & 2), i % 9
        ident = rng.randrange(0x20000000) if ext else rng.randrange(0x800)
        data = b"" if rtr else bytes(rng.randrange(256) for _ in range(dlc))
        out.append(can.Message(arbitration_id=ident, is_extended_id=ext, is_remote_frame=rtr,
                               dlc=dlc, data=data))
    return out


def test_c_to_python(bin_path, run_base):
    ch = bus.derive_channel(run_base, 1)
    with bus.open_bus(ch) as pybus:
        send = subprocess.run(
            [str(bin_path("hcan_tool")), "send", ch, "--count", str(N_FRAMES), "--mix",
             "--id-min", "0x700", "--id-max", "0x3FFFF", "--seed", "7", "--batch", "8",
             "--gap-us", "300", "--print"],
            capture_output=True, text=True, timeout=60,
        )
        assert send.returncode == 0, send.stderr
        sent = frames_of(send.stdout)
        assert len(sent) == N_FRAMES
        got = []
        while len(got) < N_FRAMES:
            msg = pybus.recv(timeout=5.0)
            if msg is None:
                break
            got.append(fmt(short(ch), msg))
    assert len(got) == N_FRAMES, f"python-can got {len(got)} of {N_FRAMES} frames"
    assert got == sent  # content, flags, dlc and order
    kinds = {(" remote" in s, len(s.split()[1]) == 8) for s in sent}
    assert kinds == {(False, False), (False, True), (True, False), (True, True)}
    assert {s.split("[")[1][0] for s in sent} == set("012345678")


def test_python_to_c(bin_path, run_base):
    ch = bus.derive_channel(run_base, 2)
    msgs = py_messages(N_FRAMES, seed=11)
    recv = start_recv(bin_path("hcan_tool"), ch, "--count", str(N_FRAMES), "--idle-ms", "5000")
    try:
        with bus.open_bus(ch) as pybus:
            for m in msgs:
                pybus.send(m)
        out, err = recv.communicate(timeout=60)
    finally:
        recv.kill()
    assert recv.returncode == 0, err
    got = frames_of(out)
    assert got == [fmt(short(ch), m) for m in msgs]
    st = stats_of(out)
    assert st["rx_frames"] == N_FRAMES and st["rx_invalid"] == 0


def _raw_sender(port: int) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton("127.0.0.1"))
    s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
    s.connect((GROUP, port))
    return s


def test_garbage_counted_and_skipped(bin_path, run_base):
    ch = bus.derive_channel(run_base, 3)
    _, _, port = bus.parse_channel(ch)
    valid = py_messages(200, seed=3)
    rng = random.Random(5)
    good = pack_message(can.Message(arbitration_id=0x321, is_extended_id=False, data=b"\x01\x02"))
    garbage = [
        b"",
        b"\xc1",                                    # reserved msgpack byte
        b"hello, not msgpack",
        good[:-5],                                  # truncated map
        good + b"\x00",                             # trailing byte
        b"\x81\xa3foo\x01",                         # unknown key
        b"\x82\xaearbitration_id\x01\xa4data\xa2ab",  # data as str (python-can rejects)
        b"\x82\xaearbitration_id\xcd\x08\x00\xaeis_extended_id\xc2",  # std id 0x800
        bytes(3000),                                # oversize
        b"\x92\x01\x02",                            # an array, not a map
    ]
    # Only what python-can itself rejects counts as garbage (random bytes can
    # happen to decode, e.g. a positive fixint is not a map but a lone map may be).
    def python_can_accepts(d: bytes) -> bool:
        try:
            can.interfaces.udp_multicast.utils.unpack_message(d, check=True)
            return True
        except Exception:
            return False

    garbage = [g for g in garbage if not python_can_accepts(g)]
    garbage += [bytes(rng.randrange(256) for _ in range(rng.randrange(1, 120))) for _ in range(100)]
    garbage = [g for g in garbage if not python_can_accepts(g)]
    recv = start_recv(bin_path("hcan_tool"), ch, "--count", str(len(valid) + 1),
                      "--idle-ms", "3000")
    try:
        s = _raw_sender(port)
        gi = 0
        for i, m in enumerate(valid):
            s.send(pack_message(m))
            if gi < len(garbage) and i % 2 == 0:
                s.send(garbage[gi])
                gi += 1
        while gi < len(garbage):
            s.send(garbage[gi])
            gi += 1
        # A last valid frame after all the garbage proves the reader is still alive.
        s.send(pack_message(valid[-1]))
        s.close()
        out, err = recv.communicate(timeout=30)
    finally:
        recv.kill()
    assert recv.returncode == 0, err
    assert frames_of(out) == [fmt(short(ch), m) for m in [*valid, valid[-1]]]
    st = stats_of(out)
    assert st["rx_invalid"] == len(garbage)
    assert st["rx_frames"] == len(valid) + 1


def test_garbage_exact_count(bin_path, run_base):
    """Garbage then one frame: rx_invalid equals the garbage sent, exactly."""
    ch = bus.derive_channel(run_base, 4)
    _, _, port = bus.parse_channel(ch)
    junk = [b"", b"\xff" * 10, b"\x80\x80", bytes(range(64)), b"\x81\xa4data\xc4\x09" + bytes(9)]
    recv = start_recv(bin_path("hcan_tool"), ch, "--count", "1", "--idle-ms", "3000")
    try:
        s = _raw_sender(port)
        for j in junk:
            s.send(j)
        s.send(pack_message(can.Message(arbitration_id=0x42, is_extended_id=False, data=b"\x07")))
        s.close()
        out, err = recv.communicate(timeout=30)
    finally:
        recv.kill()
    assert recv.returncode == 0, err
    assert frames_of(out) == [f"{short(ch)}  042   [1]  07"]
    assert stats_of(out)["rx_invalid"] == len(junk)


def test_software_filter(bin_path, run_base):
    ch = bus.derive_channel(run_base, 5)
    recv = start_recv(bin_path("hcan_tool"), ch, "--count", "3", "--idle-ms", "3000",
                      "--filter", "120:7F0", "--filter", "80ABCDEF:9FFFFFFF")
    try:
        with bus.open_bus(ch) as pybus:
            # 0x121 and 0x12F pass 120:7F0, extended 0xABCDEF the second; 0x130, 0x1EF fail.
            for ident, ext in [(0x130, False), (0x121, False), (0x1EF, False),
                               (0xABCDEF, True), (0x12F, False)]:
                pybus.send(can.Message(arbitration_id=ident, is_extended_id=ext, data=b"\x01"))
        out, err = recv.communicate(timeout=30)
    finally:
        recv.kill()
    c = short(ch)
    assert frames_of(out) == [f"{c}  121   [1]  01", f"{c}  00ABCDEF   [1]  01",
                              f"{c}  12F   [1]  01"]
    assert stats_of(out)["rx_filtered"] == 2


BAD_CHANNELS = [
    ("udp_multicast", "malformed channel string"),
    ("can:vcan0", "unknown interface"),
    ("socketcan:", "missing interface name"),
    ("udp_multicast:", "missing multicast group"),
    ("udp_multicast:10.0.0.1", "not a multicast group"),
    ("udp_multicast:239.74.163.2?port=99999", "bad port"),
    ("socketcan:vcan0", "no SocketCAN"),  # this kernel has no AF_CAN; in the VM: vcan tests
]


@pytest.mark.parametrize("channel,needle", BAD_CHANNELS)
def test_bad_channel_exit_2_one_line(bin_path, channel, needle):
    for argv in ([str(bin_path("hcan_tool")), "recv", channel, "--idle-ms", "100"],
                 [str(bin_path("lockstep_probe")), "--nodes", "1", "--ticks", "1",
                  "--base", channel]):
        r = subprocess.run(argv, capture_output=True, text=True, timeout=10)
        assert r.returncode == 2, (argv, r.stderr)
        lines = r.stderr.splitlines()
        assert len(lines) == 1 and ": error: " in lines[0], r.stderr
        assert needle in lines[0] or "derive" in lines[0], lines[0]
        assert r.stdout == ""


def test_bad_channel_python():
    from hil_bridge.errors import BusError, ConfigError

    for channel, _ in BAD_CHANNELS[:-1]:
        with pytest.raises(ConfigError):
            bus.open_bus(channel)
    with pytest.raises(BusError, match="socketcan:vcan0"):
        bus.open_bus("socketcan:vcan0")


def test_lockstep_probe_shape(bin_path, run_base):
    r = subprocess.run(
        [str(bin_path("lockstep_probe")), "--nodes", "2", "--down", "2", "--up", "3",
         "--ticks", "300", "--warmup", "20", "--base", run_base],
        capture_output=True, text=True, timeout=60,
    )
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert (res["nodes"], res["down"], res["up"], res["ticks"]) == (2, 2, 3, 300)
    assert res["ticks_per_s"] > 0 and res["us_per_tick_p50"] <= res["us_per_tick_p99"]
    assert res["base"] == run_base


def test_ping_echo(bin_path, run_base):
    ch = bus.derive_channel(run_base, 6)
    echo = subprocess.Popen([str(bin_path("hcan_tool")), "echo", ch, "--count", "50",
                             "--idle-ms", "5000"], stdout=subprocess.PIPE, text=True)
    try:
        assert echo.stdout.readline().strip() == "# ready"
        r = subprocess.run([str(bin_path("hcan_tool")), "ping", ch, "--count", "50",
                            "--timeout-ms", "3000"], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        res = json.loads(r.stdout)
        assert res["pings"] == 50 and 0 < res["rtt_median_us"] <= res["rtt_p99_us"]
        echo.communicate(timeout=30)
    finally:
        echo.kill()
    assert echo.returncode == 0


EGRESS_SCRIPT = r"""
set -euo pipefail
sysctl -qw net.ipv6.conf.all.disable_ipv6=1 net.ipv6.conf.default.disable_ipv6=1
ip link set lo up
# A stand-in for this machine's eth0: multicast and default routes through it.
ip link add leak0 type veth peer name leak1
ip addr add 10.77.0.1/24 dev leak0
ip link set leak1 up
ip link set leak0 up
ip route add 224.0.0.0/4 dev leak0
ip route add default dev leak0
tx() { ip -s -j link show "$1" |
  "$PY" -c 'import json,sys; print(json.load(sys.stdin)[0]["stats64"]["tx"]["packets"])'; }
echo "leak0_before $(tx leak0)"
echo "lo_before $(tx lo)"
"$TOOL" recv "$CH" --count 300 --idle-ms 3000 --quiet > "$OUT/recv.txt" &
rp=$!
sleep 0.3
"$TOOL" send "$CH" --count 300 --mix --id-min 0x100 --id-max 0x7FF --batch 4 > /dev/null
wait $rp
"$PY" -c '
import sys, can
from hil_bridge import bus
with bus.open_bus(sys.argv[1]) as b:
    for i in range(50):
        b.send(can.Message(arbitration_id=i, is_extended_id=False, data=b"x"))
' "$CH"
echo "leak0_after_hcan $(tx leak0)"
echo "lo_after $(tx lo)"
# Control: a socket that does not pin IP_MULTICAST_IF follows the route and leaks
# (so the counter above would have seen a leak).
"$PY" -c '
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 1)
for i in range(20):
    s.sendto(b"leak", ("239.74.163.2", int(sys.argv[1])))
' "$PORT"
echo "leak0_after_control $(tx leak0)"
"""


def test_no_datagram_leaves_lo(bin_path, run_base, tmp_path):
    """In a fresh netns whose multicast route points at a veth, hcan and
    hil_bridge.bus traffic stays on lo (pinned IP_MULTICAST_IF); an unpinned
    socket's datagrams do go out of the veth, proving the counter works."""
    ch = bus.derive_channel(run_base, 7)
    env = dict(os.environ, TOOL=str(bin_path("hcan_tool")), CH=ch, OUT=str(tmp_path),
               PY=sys.executable, PORT=str(bus.parse_channel(ch)[2]))
    r = subprocess.run(["unshare", "--net", "bash", "-c", textwrap.dedent(EGRESS_SCRIPT)],
                       capture_output=True, text=True, timeout=60, env=env)
    assert r.returncode == 0, r.stderr
    v = {k: int(x) for k, x in (ln.split() for ln in r.stdout.splitlines())}
    assert stats_of((tmp_path / "recv.txt").read_text())["rx_frames"] == 300
    assert v["leak0_after_hcan"] == v["leak0_before"], r.stdout
    assert v["lo_after"] >= v["lo_before"] + 350, r.stdout
    assert v["leak0_after_control"] >= v["leak0_after_hcan"] + 20, r.stdout


def test_send_socket_port_below_group_ports(bin_path, run_base):
    """hcan's send socket sits below the group ports (43113+), so a python-can bus can
    always bind a run's port later (the send socket has no SO_REUSEADDR)."""
    ch = bus.derive_channel(run_base, 8)
    recv = start_recv(bin_path("hcan_tool"), ch, "--count", "1", "--idle-ms", "5000")
    try:
        ss = subprocess.run(["ss", "-uanpH"], capture_output=True, text=True, timeout=10).stdout
        mine = [ln.split() for ln in ss.splitlines() if f"pid={recv.pid}," in ln]
        local = sorted(f[3] for f in mine)
        group_port = bus.parse_channel(ch)[2]
        assert f"{GROUP}:{group_port}" in local
        tx = [a for a in local if a.startswith("127.0.0.1:")]
        assert len(tx) == 1 and 20000 <= int(tx[0].rsplit(":", 1)[1]) < 43113, local
        with bus.open_bus(ch) as pybus:
            pybus.send(can.Message(arbitration_id=1, is_extended_id=False, data=b""))
        recv.communicate(timeout=30)
    finally:
        recv.kill()
    assert recv.returncode == 0


def test_unreachable_group_exit_2_one_line(bin_path):
    """In a namespace whose lo is down the group cannot be joined: one line, exit 2."""
    for argv in ([str(bin_path("hcan_tool")), "recv", "udp_multicast:239.74.163.2"],
                 [str(bin_path("hcan_tool")), "send", "udp_multicast:239.74.163.2"],
                 [str(bin_path("lockstep_probe")), "--nodes", "1"]):
        r = subprocess.run(["unshare", "--net", *argv], capture_output=True, text=True,
                           timeout=10)
        assert r.returncode == 2
        assert len(r.stderr.splitlines()) == 1
        assert "cannot join the group on 127.0.0.1 (is lo up?" in r.stderr


def test_bench_transport_json(bin_path, build_dir):
    for name in ("hcan_tool", "lockstep_probe"):
        bin_path(name)  # fails naming the target when not built
    env = dict(os.environ, HIL_BUILD_DIR=str(build_dir))
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "bench", "transport", "--json",
                        "--pings", "100", "--frames", "2000", "--ticks", "200"],
                       capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    udp = res["udp_multicast"]
    assert udp["one_way_frames"] == 2000 and udp["one_way_lost"] >= 0
    assert 0 < udp["rtt_median_us"] <= udp["rtt_p99_us"]
    for k in ("lockstep_n1", "lockstep_n5", "lockstep_n1_cpu0", "lockstep_n5_cpu0"):
        assert udp[f"{k}_ticks_per_s"] > 0
    assert isinstance(res["socketcan"], (str, dict))


def test_bench_transport_refuses_outside_netns():
    """With an IP interface besides lo (a veth stands in for eth0) it refuses: exit 2."""
    script = ("ip link set lo up; ip link add leak0 type veth peer name leak1; "
              f"exec {sys.executable} -m hil_bridge.cli bench transport")
    r = subprocess.run(["unshare", "--net", "bash", "-c", script], capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2
    assert len(r.stderr.splitlines()) == 1
    assert "loopback-only network namespace" in r.stderr and "leak0" in r.stderr


def test_attach_to_a_running_namespace(bin_path, run_base):
    """The documented way in: nsenter into a run's namespace (netns.attach_argv) and
    talk python-can on its channel."""
    from hil_bridge import netns

    ch = bus.derive_channel(run_base, 9)
    script = ("ip link set lo up; ip route add 224.0.0.0/4 dev lo; "
              f"exec {bin_path('hcan_tool')} recv '{ch}' --count 1 --idle-ms 10000")
    run = subprocess.Popen(["unshare", "--net", "bash", "-c", script], stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    try:
        assert run.stdout.readline().strip() == "# ready"
        sender = ("import sys, can; from hil_bridge import bus\n"
                  "with bus.open_bus(sys.argv[1]) as b:\n"
                  "    b.send(can.Message(arbitration_id=0x5A, is_extended_id=False, data=b'hi'))")
        r = subprocess.run(netns.attach_argv(run.pid, [sys.executable, "-c", sender, ch]),
                           capture_output=True, text=True, timeout=30)
        assert r.returncode == 0, r.stderr
        out, err = run.communicate(timeout=30)
    finally:
        run.kill()
    assert frames_of(out) == [f"{short(ch)}  05A   [2]  68 69"], err


# ---- batched ports (?batch=1, docs/transport.md "Batched ports")


def _listener(port: int) -> socket.socket:
    """A plain socket on the group's port: sees the datagrams as sent."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    s.bind(("", port))
    s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                 socket.inet_aton(GROUP) + socket.inet_aton("127.0.0.1"))
    s.settimeout(5.0)
    return s


def test_batched_c_datagrams_are_python_can_maps(bin_path, run_base):
    """hcan's batched send: one datagram per send_many call, each a run of maps
    that python-can's own unpack_message reads frame by frame."""
    import msgpack
    from can.interfaces.udp_multicast.utils import unpack_message

    ch = bus.batched(bus.derive_channel(run_base, 9))
    assert bus.is_batched(ch) and not bus.is_batched(bus.derive_channel(run_base, 9))
    _, _, port = bus.parse_channel(ch)
    lst = _listener(port)
    try:
        send = subprocess.run(
            [str(bin_path("hcan_tool")), "send", ch, "--count", "80", "--mix", "--seed", "3",
             "--batch", "8", "--print"], capture_output=True, text=True, timeout=60)
        assert send.returncode == 0, send.stderr
        sent = frames_of(send.stdout)
        got, dgrams = [], 0
        while len(got) < 80:
            raw = lst.recv(65536)
            dgrams += 1
            up = msgpack.Unpacker(raw=False)
            up.feed(raw)
            for d in up:
                got.append(fmt(short(ch), unpack_message(msgpack.packb(d, use_bin_type=True),
                                                         check=True)))
    finally:
        lst.close()
    assert dgrams == 10
    assert got == sent


def test_batched_python_lockstep_client_with_c(bin_path, run_base):
    """LockstepClient on a batched port: its tick output (frames + SIM_ACK) is one
    datagram that hcan decodes in order; it decodes hcan's batched datagrams."""
    from hil_bridge.lockstep import SIM_ACK_ID, LockstepClient

    ch = bus.batched(bus.derive_channel(run_base, 10))
    msgs = py_messages(40, seed=5)
    msgs = [m for m in msgs if not m.is_remote_frame]
    recv = start_recv(bin_path("hcan_tool"), ch, "--count", str(len(msgs) + 1),
                      "--idle-ms", "5000")
    client = LockstepClient(ch, node_id=9)
    try:
        client.tick = 77
        for m in msgs:
            client.send(m)
        client.ack()
        out, err = recv.communicate(timeout=60)
        assert recv.returncode == 0, err
        got = frames_of(out)
        ack = can.Message(arbitration_id=SIM_ACK_ID, is_extended_id=True,
                          data=bytes([77, 0, 0, 0, len(msgs), 0, 0, 0]))
        assert got == [fmt(short(ch), m) for m in msgs] + [fmt(short(ch), ack)]
        assert stats_of(out)["rx_invalid"] == 0
        # C -> Python: 60 frames in batches of 6 (10 datagrams)
        send = subprocess.run(
            [str(bin_path("hcan_tool")), "send", ch, "--count", "60", "--mix", "--seed", "9",
             "--batch", "6", "--gap-us", "200", "--print"],
            capture_output=True, text=True, timeout=60)
        assert send.returncode == 0, send.stderr
        rx = []
        while True:
            r = client._recv_any(2.0)
            if r is None:
                break
            arb, ext, data = r
            if arb < 0 or client._is_own(arb, data):
                continue
            rx.append((arb, ext, data))
        want = []
        for line in frames_of(send.stdout):
            _, ident, dlc, *rest = line.split(None, 3)
            if "remote" in line:
                want.append((int(ident, 16), len(ident) == 8, b""))
            else:
                want.append((int(ident, 16), len(ident) == 8, bytes.fromhex("".join(rest))))
        assert rx == want
    finally:
        recv.kill()
        client.close()


def test_python_can_on_unbatched_port_of_batched_hcan(bin_path, run_base):
    """A python-can bus reads an unbatched port as before even when the sender's
    frames went out through send_many (one datagram per frame there)."""
    ch = bus.derive_channel(run_base, 11)
    with bus.open_bus(ch) as pybus:
        send = subprocess.run(
            [str(bin_path("hcan_tool")), "send", ch, "--count", "50", "--mix", "--seed", "4",
             "--batch", "10", "--print"], capture_output=True, text=True, timeout=60)
        assert send.returncode == 0, send.stderr
        got = []
        while len(got) < 50:
            m = pybus.recv(timeout=5.0)
            if m is None:
                break
            got.append(fmt(short(ch), m))
    assert got == frames_of(send.stdout)


def test_lockstep_probe_batched(bin_path, run_base):
    r = subprocess.run(
        [str(bin_path("lockstep_probe")), "--nodes", "2", "--down", "3", "--up", "2",
         "--ticks", "300", "--warmup", "20", "--base", run_base, "--batch", "1"],
        capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert (res["nodes"], res["down"], res["up"], res["batch"]) == (2, 3, 2, 1)
