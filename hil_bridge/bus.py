"""Channel strings, python-can buses and per-run channel bases.

A channel string is ``interface:channel[?port=N]`` in python-can's words
(``udp_multicast:239.74.163.2``, ``udp_multicast:239.74.163.2?port=43120``,
``socketcan:vcan3``, ``shm:hil43113-1a2b3c4d``: lockstep ports in shared memory).
The rules are the C library's (``tools/lib/hcan/hcan.c``); see ``docs/transport.md``.
"""

from __future__ import annotations

import fcntl
import ipaddress
import os
import re
import secrets
import socket
import stat
import struct
from typing import Any

import can
from can.interfaces.udp_multicast.bus import GeneralPurposeUdpMulticastBus, UdpMulticastBus

from hil_bridge.errors import BusError, ConfigError

#: python-can's default udp_multicast port.
UDP_DEFAULT_PORT = 43113
#: Default IPv4 group (python-can's IPv4 fallback).
UDP_DEFAULT_GROUP = "239.74.163.2"
#: Channels per run: udp ports per block, socketcan interfaces per block.
UDP_BLOCK = 64
CAN_BLOCK = 8
#: The VM creates vcan0..vcan63.
CAN_INTERFACES = 64

_INTERFACES = ("udp_multicast", "socketcan", "shm")
#: shm:NAME: the name hcan_shm.c takes (HCAN_SHM_NAME_MAX, no leading dot)
_SHM_NAME_RE = re.compile(r"^[A-Za-z0-9_\-][A-Za-z0-9_.\-]{0,59}$")
#: an shm base of :func:`run_base`: hil<PORT>-<hex>, PORT its monitor's udp slot
_SHM_BASE_RE = re.compile(r"^hil(\d{1,5})-[0-9a-f]{8}$")
_SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35)
_IFNAME_RE = re.compile(r"^[A-Za-z0-9_.\-]{1,15}$")


def parse_channel(s: str) -> tuple[str, str, int | None]:
    """Split a channel string into ``(interface, channel, port)``.

    :param s: e.g. ``udp_multicast:239.74.163.2?port=43120`` or ``socketcan:vcan0``.
    :returns: the interface, the group or interface name, and the port (``None`` when
        not given; only udp_multicast has one).
    :raises ConfigError: on a malformed string, naming the problem.
    """
    if not isinstance(s, str) or not s:
        raise ConfigError("empty channel string: expected interface:channel[?port=N]")
    if ":" not in s:
        raise ConfigError(f"malformed channel string {s!r}: expected interface:channel[?port=N]")
    iface, rest = s.split(":", 1)
    if iface not in _INTERFACES:
        raise ConfigError(f"unknown interface in {s!r} (use udp_multicast, socketcan or shm)")
    name, sep, query = rest.partition("?")
    if iface == "shm":
        if not name:
            raise ConfigError(f"missing segment name in {s!r} (e.g. shm:hil-run1)")
        if sep:
            raise ConfigError(f"{s!r}: shm takes no options (every call's frames are one batch "
                              "already)")
        if not _SHM_NAME_RE.match(name):
            raise ConfigError(f"shm:{name}: bad name (want 1..60 of A-Z a-z 0-9 . _ -, not "
                              "starting with '.')")
        return iface, name, None
    if not name:
        example = "udp_multicast:239.74.163.2" if iface == "udp_multicast" else "socketcan:vcan0"
        what = "multicast group" if iface == "udp_multicast" else "interface name"
        raise ConfigError(f"missing {what} in {s!r} (e.g. {example})")
    port: int | None = None
    if sep:
        if iface != "udp_multicast":
            raise ConfigError(f"{s!r}: socketcan takes no options (only udp_multicast has ?port=N)")
        for opt in query.split("&"):
            if opt.startswith("port="):
                digits = opt[5:]
                if port is not None or not digits.isdigit() or not 1 <= int(digits) <= 65535:
                    raise ConfigError(f"bad port in {s!r}: want 1..65535")
                port = int(digits)
            elif opt not in ("batch=0", "batch=1"):
                raise ConfigError(
                    f"malformed option in {s!r}: only ?port=N and batch=0|1 are understood")
    if iface == "socketcan" and not _IFNAME_RE.match(name):
        raise ConfigError(f"bad interface name in {s!r} (max 15 characters)")
    if iface == "udp_multicast":
        try:
            addr = ipaddress.ip_address(name)
        except ValueError:
            raise ConfigError(
                f"udp_multicast:{name}: not an IPv4 address (want a group such as "
                f"{UDP_DEFAULT_GROUP})"
            ) from None
        if addr.version != 4:
            raise ConfigError(
                f"udp_multicast:{name}: IPv6 groups are not supported (use an IPv4 group "
                f"such as {UDP_DEFAULT_GROUP})"
            )
        if not addr.is_multicast:
            raise ConfigError(
                f"udp_multicast:{name}: not a multicast group (want 224.0.0.0/4, e.g. "
                f"{UDP_DEFAULT_GROUP})"
            )
    return iface, name, port


def is_batched(s: str) -> bool:
    """True for a batched udp_multicast port (``...&batch=1``): many frames per
    datagram, python-can's maps concatenated (docs/transport.md "Batched ports").
    A python-can bus cannot read such a port.

    :raises ConfigError: on a malformed channel string.
    """
    iface, _, _ = parse_channel(s)
    _, _, query = s.partition("?")
    return iface == "udp_multicast" and "batch=1" in query.split("&")


def batched(ch: str) -> str:
    """``ch`` as a batched port (udp_multicast only; socketcan is returned as is:
    one frame per write is the kernel's unit there)."""
    iface, _, _ = parse_channel(ch)
    if iface != "udp_multicast" or is_batched(ch):
        return ch
    return ch + ("&batch=1" if "?" in ch else "?batch=1")


def derive_channel(base: str, k: int) -> str:
    """Channel *k* of a run (0 = monitor), same rule as ``hcan_derive_channel``.

    ``udp_multicast:G?port=P`` -> ``udp_multicast:G?port=P+k`` (P defaults to 43113);
    ``socketcan:vcanN`` -> ``socketcan:vcan(N+k)``; ``shm:NAME`` -> ``shm:NAME-k``
    (one segment per port).

    :raises ConfigError: bad base, negative k, or a result out of range.
    """
    iface, name, port = parse_channel(base)
    if not isinstance(k, int) or k < 0:
        raise ConfigError(f"channel index must be >= 0, got {k!r}")
    if iface == "udp_multicast":
        p = (port or UDP_DEFAULT_PORT) + k
        if p > 65535:
            raise ConfigError(f"cannot derive channel {k} from {base!r}: port {p} > 65535")
        return f"udp_multicast:{name}?port={p}"
    if iface == "shm":
        new = f"{name}-{k}"
        if not _SHM_NAME_RE.match(new):
            raise ConfigError(f"cannot derive channel {k} from {base!r}: shm:{new} is too long")
        return f"shm:{new}"
    m = re.match(r"^(.*?)(\d{1,6})$", name)
    if not m:
        raise ConfigError(
            f"cannot derive channels from {base!r}: the interface name must end in a number"
        )
    new = f"{m.group(1)}{int(m.group(2)) + k}"
    if len(new) > 15:
        raise ConfigError(f"cannot derive channel {k} from {base!r}: {new} is too long")
    return f"socketcan:{new}"


class _LoopbackMulticast(GeneralPurposeUdpMulticastBus):
    """python-can's multicast socket, but joined and sending on 127.0.0.1 only.

    python-can joins on INADDR_ANY, which sends an IGMP report out of whatever
    interface the multicast route names (eth0 here), and leaves IP_MULTICAST_IF
    unset. Same options otherwise (TTL, REUSEADDR/REUSEPORT, SO_TIMESTAMPNS, bind).
    """

    def _create_socket(self, address_family: socket.AddressFamily) -> socket.socket:
        if address_family != socket.AF_INET:
            raise can.CanInitializationError("only IPv4 groups are supported")
        lo = socket.inet_aton("127.0.0.1")
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, struct.pack("@I", 1))
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_IF, lo)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
            try:  # a deeper queue for bursts; root may exceed rmem_max (SO_RCVBUFFORCE)
                sock.setsockopt(socket.SOL_SOCKET, getattr(socket, "SO_RCVBUFFORCE", 33), 32 << 20)
            except OSError:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 32 << 20)
            sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
            self.timestamp_nanosecond = True
            sock.bind(("", self.port))
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                            socket.inet_aton(self.group) + lo)
            return sock
        except OSError as exc:
            sock.close()
            raise can.CanInitializationError(
                f"could not join {self.group} on 127.0.0.1: {exc}"
            ) from exc


class LoopbackUdpMulticastBus(UdpMulticastBus):
    """python-can's ``udp_multicast`` bus (same wire format, same behaviour: it
    receives its own frames) pinned to loopback like the C library."""

    def __init__(self, channel: str, port: int = UDP_DEFAULT_PORT, hop_limit: int = 1,
                 fd: bool = True, **kwargs: Any) -> None:
        can.BusABC.__init__(self, channel, **kwargs)
        self._multicast = _LoopbackMulticast(channel, port, hop_limit)
        self._can_protocol = can.CanProtocol.CAN_FD if fd else can.CanProtocol.CAN_20


def open_bus(s: str, **kw: Any) -> can.BusABC:
    """Open a python-can bus from a channel string.

    udp_multicast buses are :class:`LoopbackUdpMulticastBus` (python-can's, with the
    membership and egress pinned to 127.0.0.1). Extra keyword arguments go to the bus.

    :raises ConfigError: malformed string.
    :raises BusError: the bus could not be opened (no such interface, no route...).
    """
    iface, name, port = parse_channel(s)
    if iface == "shm":
        from hil_bridge.shm import ShmBus  # the C library: only when asked for

        return ShmBus(s, **kw)
    try:
        if iface == "udp_multicast":
            return LoopbackUdpMulticastBus(name, port=port or UDP_DEFAULT_PORT, **kw)
        return can.Bus(interface=iface, channel=name, **kw)
    except (OSError, can.CanError, ValueError) as exc:
        if iface == "socketcan":
            hint = " (no SocketCAN here? use udp_multicast or run inside `hil vm`)"
        else:
            hint = " (run inside tools/in_netns: lo up, 224.0.0.0/4 via lo)"
        raise BusError(f"cannot open {s}: {exc}{hint}") from None


# ---- per-run bases -------------------------------------------------------

_held: dict[str, int] = {}  # base -> lock fd, held for the life of the process


def _lock_dir() -> str:
    """The directory of the slot locks: one per user, only that user may open it
    (mode 0700, owned by us, not a symlink), whatever TMPDIR says: two shells with
    different TMPDIRs share it, another local user cannot hold (or read) a lock.
    ``HIL_LOCK_DIR`` names another, under the same rule.

    :raises BusError: the directory is not private to this user.
    """
    d = os.environ.get("HIL_LOCK_DIR")
    if not d:
        rt = os.environ.get("XDG_RUNTIME_DIR")
        if rt and os.path.isdir(rt) and os.access(rt, os.W_OK | os.X_OK):
            d = os.path.join(rt, "hil-run-bases")
        else:
            d = os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"),
                             "hil", "run-bases")
    try:
        os.makedirs(d, mode=0o700, exist_ok=True)
        st = os.lstat(d)
    except OSError as exc:
        raise BusError(f"run-base lock directory {d}: {exc.strerror}") from None
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.geteuid() or st.st_mode & 0o077:
        raise BusError(f"run-base lock directory {d}: not a directory only this user can open "
                       f"(want mode 0700, owner uid {os.geteuid()})")
    return d


def _ports_free(first: int, n: int) -> bool:
    """Whether udp ports first..first+n-1 can be bound the way hcan binds them (a
    process holding one without SO_REUSEADDR/SO_REUSEPORT makes the plant exit 2)."""
    for port in range(first, min(first + n, 65536)):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
            s.bind(("", port))
        except OSError:
            return False
        finally:
            s.close()
    return True


def _worker_index() -> int:
    w = os.environ.get("PYTEST_XDIST_WORKER", "")
    m = re.match(r"^gw(\d+)$", w)
    return int(m.group(1)) if m else 0


def run_base(transport: str = "udp_multicast") -> str:
    """A base channel no other live run on this machine uses.

    Slots are blocks of 64 udp ports from 43113 (or 8 vcan interfaces); the search
    starts at the pytest-xdist worker's index and takes the first slot whose lock
    file (in the user's private :func:`_lock_dir`) it can ``flock`` and, on udp,
    whose ports are free to bind as hcan binds them. The lock is held until
    :func:`release_base` or the process exits, so a crashed run frees its slot.

    An ``shm`` base takes a udp_multicast slot for its monitor (third-party tools
    attach there) and is named after it, unique per run: ``shm:hil<PORT>-<8 hex>``
    (:func:`monitor_of`); its participants' segments are ``/dev/shm/hil<PORT>-<hex>-k``.

    :param transport: ``udp_multicast``, ``socketcan`` or ``shm``.
    :raises ConfigError: unknown transport.
    :raises BusError: every slot is taken.
    """
    if transport == "shm":
        udp = run_base("udp_multicast")
        port = parse_channel(udp)[2]
        base = f"shm:hil{port}-{secrets.token_hex(4)}"
        _held[base] = _held.pop(udp)
        return base
    if transport == "udp_multicast":
        n_slots = (65535 - UDP_DEFAULT_PORT + 1) // UDP_BLOCK
    elif transport == "socketcan":
        n_slots = CAN_INTERFACES // CAN_BLOCK
    else:
        raise ConfigError(f"unknown transport {transport!r} (use udp_multicast, socketcan or shm)")
    d = _lock_dir()
    start = _worker_index()
    for i in range(n_slots):
        slot = (start + i) % n_slots
        if transport == "udp_multicast":
            base = f"udp_multicast:{UDP_DEFAULT_GROUP}?port={UDP_DEFAULT_PORT + slot * UDP_BLOCK}"
        else:
            base = f"socketcan:vcan{slot * CAN_BLOCK}"
        if base in _held:
            continue
        try:
            fd = os.open(os.path.join(d, f"{transport}-{slot}.lock"),
                         os.O_CREAT | os.O_RDWR | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
        except OSError as exc:
            raise BusError(f"run-base lock {d}/{transport}-{slot}.lock: {exc.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        if transport == "udp_multicast" and not _ports_free(UDP_DEFAULT_PORT + slot * UDP_BLOCK,
                                                            UDP_BLOCK):
            os.close(fd)
            continue
        _held[base] = fd
        return base
    raise BusError(f"no free {transport} channel block: {n_slots} runs are live")


def release_base(base: str) -> None:
    """Give back a base from :func:`run_base` (no-op for one not held)."""
    fd = _held.pop(base, None)
    if fd is not None:
        os.close(fd)


def monitor_of(base: str) -> str:
    """The monitor channel of a run on ``base``: its channel 0, or for an ``shm`` base
    of :func:`run_base` the udp_multicast slot named in it (the monitor stays where
    candump, cantools and PyTrinamic can attach).

    :raises ConfigError: an shm base that names no slot (give the monitor yourself).
    """
    iface, name, _ = parse_channel(base)
    if iface != "shm":
        return derive_channel(base, 0)
    m = _SHM_BASE_RE.match(name)
    if not m or not 1 <= int(m.group(1)) <= 65535:
        raise ConfigError(f"shm base {base!r} names no monitor slot (want shm:hil<PORT>-<8 hex> "
                          "from run_base('shm'), or give the monitor channel)")
    return f"udp_multicast:{UDP_DEFAULT_GROUP}?port={int(m.group(1))}"
