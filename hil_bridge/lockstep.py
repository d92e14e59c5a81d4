"""A Python lockstep participant (``docs/architecture.md``, "Lockstep protocol").

:class:`LockstepClient` sits on its own port of a run (a python-can bus):
it repeats ``SIM_HELLO`` every 50 ms wall until the first ``SIM_TICK``; per
TICK it hands the frames received before it to the host script, lets the
script queue frames, sends them and ``SIM_ACK(k, frames_sent,
next_tick_delta)`` so the plant skips it until it is due again.

On ``udp_multicast`` python-can receives the node's own datagrams: they are
recognised (FIFO of what was sent) and dropped. The receive path reads the
python-can bus's socket directly and decodes python-can's msgpack wire format,
making a :class:`can.Message` only for application frames: the per-tick cost
is a few microseconds plus the frames themselves.

Run as a process (what ``hil run`` starts)::

    python -m hil_bridge.lockstep --channel CH --node-id 127 --period 10 \\
        --script youbot-ptp --options JSON --out DIR
"""

from __future__ import annotations

import argparse
import collections
import importlib
import json
import os
import select
import socket
import struct
import sys
import time
from collections.abc import Callable, Generator
from pathlib import Path
from typing import Any

import can
from can.interfaces.udp_multicast import UdpMulticastBus

from hil_bridge import proto
from hil_bridge.bus import UDP_DEFAULT_PORT, is_batched, open_bus, parse_channel
from hil_bridge.errors import ConfigError, HilError, RunError
from hil_bridge.shm import PlantGoneError, ShmBus

# the lockstep frames' ids and layouts from the DBC (hil_bridge.proto)
_TICK_L = proto.layout("SIM_TICK")
_ACK_L = proto.layout("SIM_ACK")
_HELLO_L = proto.layout("SIM_HELLO")
SIM_TICK_ID = _TICK_L.frame_id
SIM_ACK_ID = _ACK_L.frame_id
SIM_HELLO_ID = _HELLO_L.frame_id
SIM_STOP_ID = proto.frame_id("SIM_STOP")
_STOP_L = proto.layout("SIM_STOP")
_WELCOME_L = proto.layout("SIM_WELCOME")
SIM_WELCOME_ID = _WELCOME_L.frame_id
#: the lockstep id block (docs/architecture.md): 0x1F000000 up; never application frames
SIM_ID_MIN = SIM_TICK_ID & ~0xFF
#: hcan's plain-port receive size: a longer datagram is invalid there
HCAN_DGRAM_MAX = 512

#: a received frame: (arbitration id, extended, data)
RawFrame = tuple[int, bool, bytes]

#: SIM_HELLO.node_kind by name (the DBC's value table)
NODE_KINDS = {name: v for v, name in proto.choices("SIM_HELLO", "node_kind").items()}
NODE_KIND_HOST = NODE_KINDS["host"]
PROTO_VERSION = 2
#: the participant's SIM_HELLO.secret (hex 0..ffff), handed by the orchestrator
SECRET_ENV = "HIL_SIM_SECRET"
#: the plant's --tick-us range: a first TICK outside it is foreign
TICK_US_MIN, TICK_US_MAX = 10, 1_000_000
#: ``hil`` exit status of a participant that dropped foreign frames (as the C nodes)
EXIT_INTEGRITY = 5
HELLO_INTERVAL_S = 0.05
MAX_DELTA = 0xFFFF
#: SIM_END_REQ(tick): a host's job is done, the run ends after that tick
_END_REQ_L = proto.layout("SIM_END_REQ")
SIM_END_REQ_ID = _END_REQ_L.frame_id
#: a node's lockstep frames: never sent to a node, foreign on its port
_NODE_SIM_IDS = frozenset((SIM_ACK_ID, SIM_HELLO_ID, SIM_END_REQ_ID))

#: python-can's udp_multicast frame map (its pack_message, key order kept) as
#: msgpack lays it out for a data frame (timestamp 0.0, not RTR, not error,
#: channel nil, not FD): what hcan and this module send. Frames in this layout
#: are encoded and decoded by slicing; anything else goes through msgpack.
_FR_HEAD = b"\x8b\xa9timestamp\xcb" + bytes(8) + b"\xaearbitration_id"
_FR_EXT = b"\xaeis_extended_id"
_FR_MID = b"\xafis_remote_frame\xc2\xaeis_error_frame\xc2\xa7channel\xc0\xa3dlc"
_FR_DATA = b"\xa4data\xc4"
_FR_TAIL = b"\xa5is_fd\xc2\xaebitrate_switch\xc2\xb5error_state_indicator\xc2"
_U16 = struct.Struct(">H")
_U32 = struct.Struct(">I")


def _mp_uint(v: int) -> bytes:
    """msgpack's shortest form of an unsigned int below 2**32 (as msgpack-python packs it)."""
    if v < 0x80:
        return bytes((v,))
    if v < 0x100:
        return bytes((0xCC, v))
    if v < 0x10000:
        return b"\xcd" + _U16.pack(v)
    return b"\xce" + _U32.pack(v)


def encode_frame(arb_id: int, ext: bool, data: bytes) -> bytes | None:
    """The frame's python-can map, byte-identical to msgpack's packing of it;
    None when it is outside the fast layout (id not in 0..2**32-1, 128+ bytes)."""
    if not 0 <= arb_id < 1 << 32 or len(data) >= 0x80:
        return None
    n = bytes((len(data),))
    return b"".join((_FR_HEAD, _mp_uint(arb_id), _FR_EXT, b"\xc3" if ext else b"\xc2",
                     _FR_MID, n, _FR_DATA, n, data, _FR_TAIL))


def decode_frames(raw: bytes, out: collections.deque[tuple[int, bool, bytes]]) -> int:
    """Append the frames of ``raw`` in the fast layout to ``out``, from the
    start; returns the offset of the first map that is not in it (``len(raw)``
    when all were), or ``-1 - offset`` of a map in the layout that is no valid
    frame (hcan's -EBADMSG: the datagram ends there)."""
    i = 0
    n = len(raw)
    h = len(_FR_HEAD)
    try:
        while i < n:
            if not raw.startswith(_FR_HEAD, i):
                return i
            j = i + h
            b = raw[j]
            if b < 0x80:
                aid = b
                j += 1
            elif b == 0xCC:
                aid = raw[j + 1]
                j += 2
            elif b == 0xCD:
                aid = _U16.unpack_from(raw, j + 1)[0]
                j += 3
            elif b == 0xCE:
                aid = _U32.unpack_from(raw, j + 1)[0]
                j += 5
            else:
                return i
            if not raw.startswith(_FR_EXT, j):
                return i
            j += len(_FR_EXT)
            e = raw[j]
            if e not in (0xC2, 0xC3):
                return i
            j += 1
            if not raw.startswith(_FR_MID, j) or raw[j + len(_FR_MID)] >= 0x80:
                return i
            j += len(_FR_MID) + 1
            if not raw.startswith(_FR_DATA, j):
                return i
            j += len(_FR_DATA)
            ln = raw[j]
            j += 1
            if j + ln > n or not raw.startswith(_FR_TAIL, j + ln):
                return i
            dlc = raw[j - len(_FR_DATA) - 2]
            ext = e == 0xC3
            if dlc > 8 or ln != dlc or aid >= (0x20000000 if ext else 0x800):
                return -1 - i  # in the layout, but no valid frame: the datagram ends here
            data = raw[j:j + ln]
            i = j + ln + len(_FR_TAIL)
            out.append((aid, ext, data))
    except (IndexError, struct.error):
        return i
    return i


#: the keys python-can's Message takes from a map (hcan_decode's list)
_KNOWN_KEYS = frozenset((
    "arbitration_id", "is_extended_id", "is_remote_frame", "is_error_frame", "is_fd",
    "bitrate_switch", "error_state_indicator", "dlc", "data", "timestamp", "channel", "is_rx",
))
_BOOL_KEYS = ("is_extended_id", "is_remote_frame", "is_error_frame", "is_fd", "bitrate_switch",
              "error_state_indicator")
_U64 = 1 << 64

#: a decoded frame with every flag: (id, extended, remote, error, dlc, data)
WireFrame = tuple[int, bool, bool, bool, int, bytes]


def _uint(v: Any) -> bool:
    return type(v) is int and 0 <= v < _U64


#: containers nested in one object at most: msgpack-c's parse stack
#: (MSGPACK_EMBED_STACK_SIZE), so deeper datagrams are refused by hcan too
MP_DEPTH_MAX = 32


def _depth_ok(obj: Any, limit: int = MP_DEPTH_MAX) -> bool:
    stack = [(obj, 1)]
    while stack:
        o, d = stack.pop()
        if isinstance(o, dict):
            items: Any = [*o.keys(), *o.values()]
        elif isinstance(o, list):
            items = o
        else:
            continue
        if d > limit:
            return False
        stack.extend((x, d + 1) for x in items)
    return True


def frame_of_map(d: Any) -> WireFrame | None:
    """One unpacked python-can map as a frame by hcan_decode's rules (python-can's
    ``Message(check=True)`` for classic frames), or None when hcan refuses it:
    unknown keys, wrong types, id out of range for its format, more than 8 data
    bytes, FD flags, remote + error, dlc disagreeing with the data."""
    if not isinstance(d, dict) or not all(isinstance(k, str) for k in d) or not _depth_ok(d):
        return None
    if not _KNOWN_KEYS.issuperset(d):
        return None
    flags = {"is_extended_id": True}
    for k in _BOOL_KEYS:
        if k in d:
            v = d[k]
            if v is None:
                flags[k] = False
            elif type(v) is bool or _uint(v):
                flags[k] = bool(v)
            else:
                return None
    if "arbitration_id" in d and not _uint(d["arbitration_id"]):
        return None
    aid = int(d.get("arbitration_id", 0))
    data = d.get("data")
    if data is not None and type(data) is not bytes:
        return None
    data = data or b""
    dlc = d.get("dlc")
    if dlc is not None and not (_uint(dlc) and dlc <= 64):
        return None
    dlc = len(data) if dlc is None else int(dlc)
    ext = flags["is_extended_id"]
    rtr = flags.get("is_remote_frame", False)
    err = flags.get("is_error_frame", False)
    if (flags.get("is_fd") or flags.get("bitrate_switch") or flags.get("error_state_indicator")
            or (rtr and err) or dlc > 8):
        return None
    if aid >= (0x20000000 if ext else 0x800):
        return None
    if (len(data) != 0) if rtr else (dlc != len(data)):
        return None
    return aid, ext, rtr, err, dlc, data


def decode_datagram(raw: bytes, batched: bool, unpack: Callable[..., Any]) -> list[WireFrame]:
    """Every frame of one datagram by hcan's rules: a plain port takes exactly one
    map; a batched port its maps in order up to the first that is not a valid
    frame (that one and the rest are dropped: bounded work per datagram). The
    canonical layout decodes by slicing (:func:`decode_frames`), the rest through
    msgpack (``unpack``: ``msgpack.unpackb``)."""
    import msgpack

    out: list[WireFrame] = []
    if not batched:
        try:
            f = frame_of_map(unpack(raw, raw=False, strict_map_key=False))
        except Exception:  # noqa: BLE001 - not one msgpack object
            return out
        return [f] if f is not None else out
    fast: collections.deque[tuple[int, bool, bytes]] = collections.deque()
    off = decode_frames(raw, fast)
    out.extend((aid, ext, False, False, len(data), data) for aid, ext, data in fast)
    if off < 0 or off >= len(raw):
        return out
    up = msgpack.Unpacker(raw=False, strict_map_key=False, max_buffer_size=len(raw))
    up.feed(raw[off:] if off else raw)
    try:
        for d in up:
            f = frame_of_map(d)
            if f is None:
                break
            out.append(f)
    except Exception:  # noqa: BLE001 - not msgpack: the rest is dropped
        pass
    return out


_TICK = _TICK_L.st
_ACK = _ACK_L.st
_HELLO = _HELLO_L.st


class LockstepClient:
    """One lockstep participant on its own port.

    :param channel: the participant's channel string.
    :param node_id: ``SIM_HELLO.node_id``.
    :param kind: ``SIM_HELLO.node_kind`` (3 host).
    :param period_ticks: registered period.
    :param watch_pid: exit when this process dies (the orchestrator).
    :param secret: ``SIM_HELLO.secret`` (default: env ``HIL_SIM_SECRET``, hex; without
        it TICKs count before a ``SIM_WELCOME``, run id 0: hand-made harnesses).

    Run id (docs/architecture.md "Run id"): the first ``SIM_WELCOME`` echoing the
    secret gives the run id and the plant's sender; a TICK must carry tick_us XOR
    it (the first TICK's tick_us, ticks increasing), a STOP the run id; the ACK
    carries tick XOR it. Any other lockstep frame, and on udp_multicast any
    datagram from another sender than the plant's, is foreign: dropped, counted
    in :attr:`foreign`.
    """

    def __init__(
        self,
        channel: str,
        node_id: int,
        kind: int = NODE_KIND_HOST,
        period_ticks: int = 1,
        watch_pid: int | None = None,
        secret: int | None = None,
    ) -> None:
        if secret is None:
            env = os.environ.get(SECRET_ENV, "")
            try:
                secret = int(env, 16) if env else None
            except ValueError:
                secret = -1
            if secret is not None and not 0 <= secret <= 0xFFFF:
                raise ConfigError(f"{SECRET_ENV} {env!r}: want a hex number 0..ffff")
        self.has_secret = secret is not None
        self.secret = secret or 0
        self.run_id = 0
        self.welcomed = False
        self._plant_src: Any = None
        self.foreign = 0
        self.channel = channel
        self.node_id = node_id
        self.kind = kind
        self.period_ticks = period_ticks
        self.watch_pid = watch_pid
        self.bus = open_bus(channel)
        # python-can's udp_multicast (or hil_bridge.bus's loopback-pinned subclass)
        self._udp = isinstance(self.bus, UdpMulticastBus)
        # an shm port (hcan's C code through ctypes): raw frames, a tick's output in
        # one call, the sender of each frame known (docs/transport.md "shm")
        self._shm = isinstance(self.bus, ShmBus)
        self._shmq: collections.deque[tuple[int, bool, bytes, int]] = collections.deque()
        self._sent: collections.deque[tuple[int, bytes]] = collections.deque()
        #: datagrams sent and not yet seen back: (bytes, frames in it); an own echo
        #: equal to the oldest is dropped whole, without decoding it
        self._sent_dg: collections.deque[tuple[bytes, int]] = collections.deque()
        #: this tick's frames: a :class:`can.Message` (:meth:`send`) or ``(id, extended,
        #: data)`` (:meth:`send_raw`: no Message made)
        self._out: list[can.Message | RawFrame] = []
        self.tick = -1
        self.tick_us = 0
        self.stopped = False
        self.stop_reason = -1
        self._end_req = False
        self.frames_in = 0
        self.frames_out = 0
        self._sock: socket.socket | None = None
        self._src: Any = None
        self._own_src: Any = None
        # a batched port (?batch=1): a tick's output in one datagram, and every
        # map of a received datagram decoded (the rest queued in _rxq)
        self._batch = self._udp and is_batched(channel)
        self._rxq: collections.deque[tuple[int, bool, bytes]] = collections.deque()
        self._txb: list[bytes] = []
        if self._udp:
            import msgpack

            self._msgpack = msgpack
            self._unpack = msgpack.unpackb
            self._pack = msgpack.Packer(use_bin_type=True).pack
            _, group, port = parse_channel(channel)
            self._dest = (group, port or UDP_DEFAULT_PORT)
            self._sock = socket.socket(fileno=os.dup(self.bus.fileno()))
            self._sock.setblocking(False)
            self._own_src = self._sock.getsockname()

    # ---- sending

    def send(self, msg: can.Message) -> None:
        """Queue an application frame for the current tick (sent before the ACK)."""
        self._out.append(msg)

    def send_raw(self, arb_id: int, ext: bool, data: bytes) -> None:
        """:meth:`send` of a data frame given as id, format and bytes (no Message)."""
        self._out.append((arb_id, ext, data))

    def _out_raw(self) -> list[RawFrame]:
        """The queued frames as ``(id, extended, data)``."""
        return [m if type(m) is tuple else (m.arbitration_id, m.is_extended_id, bytes(m.data))
                for m in self._out]

    def _send_now(self, msg: can.Message | RawFrame) -> None:
        if isinstance(msg, tuple):
            if self._udp:
                self._send_raw(*msg)
            else:
                self.bus.send(can.Message(arbitration_id=msg[0], is_extended_id=msg[1],
                                          data=msg[2]))
        elif self._udp:
            self._send_raw(msg.arbitration_id, msg.is_extended_id, bytes(msg.data))
        else:
            self.bus.send(msg)

    def _send_raw(self, arb_id: int, ext: bool, data: bytes, hold: bool = False) -> None:
        """python-can's udp_multicast datagram (its pack_message map), sent on the
        bus's own socket without making a Message first. ``hold`` (batched port):
        keep the map for :meth:`_flush_batch` instead of sending it now."""
        self._sent.append((arb_id, data))
        assert self._sock is not None
        raw = encode_frame(arb_id, ext, data) or self._pack({
            "timestamp": 0.0, "arbitration_id": arb_id, "is_extended_id": ext,
            "is_remote_frame": False, "is_error_frame": False, "channel": None,
            "dlc": len(data), "data": data, "is_fd": False, "bitrate_switch": False,
            "error_state_indicator": False,
        })
        if hold:
            self._txb.append(raw)
        else:
            self._sock.sendto(raw, self._dest)
            self._sent_dg.append((raw, 1))

    def _flush_batch(self) -> None:
        """Send the held maps as one datagram (concatenated, as hcan's batched ports)."""
        if self._txb:
            assert self._sock is not None
            raw = b"".join(self._txb)
            self._sock.sendto(raw, self._dest)
            self._sent_dg.append((raw, len(self._txb)))
            self._txb.clear()

    def _sim(self, arb_id: int, data: bytes) -> None:
        if self._shm:
            self.bus.send_raw_many([(arb_id, True, data)])
        elif self._udp:
            self._send_raw(arb_id, True, data)
        else:
            self.bus.send(can.Message(arbitration_id=arb_id, data=data, is_extended_id=True))

    def hello(self) -> None:
        """Send one ``SIM_HELLO``."""
        self._sim(
            SIM_HELLO_ID,
            _HELLO.pack(self.node_id, self.kind, self.period_ticks, PROTO_VERSION, self.secret),
        )

    def end_run(self) -> None:
        """The job is done: ``SIM_END_REQ`` for the current tick goes out with its
        ``SIM_ACK``; the plant finishes that tick and ends the run (only a host
        participant's request is honoured, docs/plant.md)."""
        self._end_req = True

    def _take_end_req(self) -> bytes | None:
        if not self._end_req:
            return None
        self._end_req = False
        return _END_REQ_L.pack(self.tick & 0xFFFFFFFF, self.run_id)

    def ack(self, next_tick_delta: int = 0) -> None:
        """Send the queued frames, ``SIM_END_REQ`` if :meth:`end_run` was called,
        then ``SIM_ACK`` for the current tick."""
        n = len(self._out)
        delta = max(0, min(MAX_DELTA, int(next_tick_delta)))
        # SIM_ACK.tick carries tick XOR the run id
        ack = _ACK.pack((self.tick & 0xFFFFFFFF) ^ self.run_id, min(n, 0xFFFF), delta)
        end = self._take_end_req()
        if self._shm:
            out = self._out_raw()
            if end is not None:
                out.append((SIM_END_REQ_ID, True, end))
            out.append((SIM_ACK_ID, True, ack))
            self.bus.send_raw_many(out)
            self.frames_out += n
            self._out.clear()
            return
        if self._batch:
            for aid, ext, data in self._out_raw():
                self._send_raw(aid, ext, data, hold=True)
            if end is not None:
                self._send_raw(SIM_END_REQ_ID, True, end, hold=True)
            self._send_raw(SIM_ACK_ID, True, ack, hold=True)
            self._flush_batch()
            self.frames_out += n
            self._out.clear()
            return
        for m in self._out:
            self._send_now(m)
        self.frames_out += n
        self._out.clear()
        if end is not None:
            self._sim(SIM_END_REQ_ID, end)
        self._sim(SIM_ACK_ID, ack)

    # ---- receiving

    def _is_own(self, arb_id: int, data: bytes) -> bool:
        if self._sent and self._sent[0] == (arb_id, data):
            self._sent.popleft()
            return True
        return False

    def _recv_udp(self, timeout: float) -> tuple[int, bool, bytes] | None:
        if self._rxq:
            return self._rxq.popleft()
        sock = self._sock
        assert sock is not None
        cap = 65536 if self._batch else 256
        try:
            raw, src = sock.recvfrom(cap)
        except BlockingIOError:
            r, _, _ = select.select([sock], [], [], timeout)
            if not r:
                return None
            try:
                raw, src = sock.recvfrom(cap)
            except BlockingIOError:
                return None
        dg = self._sent_dg
        if dg and dg[0][0] == raw:  # our own datagram back (multicast loop)
            sent = self._sent
            for _ in range(dg.popleft()[1]):
                if sent:
                    sent.popleft()
            return (-1, False, b"")
        self._src = src
        if self._plant_src is not None and src != self._plant_src and not self._is_own_src(src):
            self._foreign("a datagram from another sender than the plant")
            return (-1, False, b"")
        if self._batch:
            self._decode_batch(raw)
            return self._rxq.popleft() if self._rxq else (-1, False, b"")
        if len(raw) > HCAN_DGRAM_MAX:
            return (-1, False, b"")  # hcan's plain ports read at most this much
        got = decode_datagram(raw, False, self._unpack)
        return (got[0][0], got[0][1], got[0][5]) if got else (-1, False, b"")

    def _is_own_src(self, src: Any) -> bool:
        """Our own sending socket (an echo the FIFO did not recognise)."""
        return src == self._own_src

    def _decode_batch(self, raw: bytes) -> None:
        """Queue every frame of a batched datagram in order up to the first map that
        is no valid frame (it and the rest are dropped), as hcan does."""
        off = decode_frames(raw, self._rxq)
        if off < 0 or off >= len(raw):
            return
        for f in decode_datagram(raw[off:], True, self._unpack):
            self._rxq.append((f[0], f[1], f[5]))

    def _foreign(self, why: str) -> None:
        if self.foreign == 0:
            print(f"hil-host: warning: dropped a foreign lockstep frame ({why})", file=sys.stderr)
        self.foreign += 1

    def _welcome(self, data: bytes) -> None:
        if len(data) < _WELCOME_L.length:
            self._foreign("short SIM_WELCOME")
            return
        run_id, secret, _version = _WELCOME_L.unpack(data)
        if secret != self.secret or run_id == 0:
            self._foreign("SIM_WELCOME without this node's secret")
        elif not self.welcomed:
            self.welcomed = True
            self.run_id = run_id
            if self._udp or self._shm:
                self._plant_src = self._src
        elif run_id != self.run_id:
            self._foreign("SIM_WELCOME of another run")

    def _tick_ok(self, data: bytes) -> bool:
        """Whether a SIM_TICK is this run's next; sets tick and tick_us."""
        if len(data) < _TICK.size:
            self._foreign("short SIM_TICK")
            return False
        if self.has_secret and not self.welcomed:
            self._foreign("SIM_TICK before SIM_WELCOME")
            return False
        tick, tag = _TICK.unpack_from(data, 0)
        tick_us = tag ^ self.run_id
        if (not TICK_US_MIN <= tick_us <= TICK_US_MAX if self.tick < 0
                else tick_us != self.tick_us or tick <= self.tick):
            self._foreign("SIM_TICK of another run or out of order")
            return False
        self.tick, self.tick_us = tick, tick_us
        return True

    def _stop_ok(self, data: bytes) -> bool:
        run_id = _STOP_L.unpack(data)[1] if len(data) >= _STOP_L.length else 0
        if not data or run_id != self.run_id:
            self._foreign("SIM_STOP of another run")
            return False
        self.stopped = True
        self.stop_reason = data[0]
        return True

    def _recv_any(self, timeout: float) -> tuple[int, bool, bytes] | None:
        if self._udp:
            return self._recv_udp(timeout)
        if self._shm:
            q = self._shmq
            if not q:
                q.extend(self.bus.recv_raw_many(timeout))  # a tick's frames, one call
                if not q:
                    return None
            arb_id, ext, data, src = q.popleft()
            self._src = src
            if self._plant_src is not None and src != self._plant_src:
                self._foreign("a frame from another sender than the plant")
                return (-1, False, b"")
            return (arb_id, ext, data)
        m = self.bus.recv(timeout)
        if m is None:
            return None
        return m.arbitration_id, m.is_extended_id, bytes(m.data)

    def wait_tick(self, frames: list[RawFrame], idle_timeout_s: float = 1.0) -> bool:
        """Collect ``(id, extended, data)`` frames into ``frames`` until the next
        ``SIM_TICK`` (True) or ``SIM_STOP`` (False). Sends HELLO every 50 ms until the first tick.

        :raises RunError: when the watched process is gone.
        """
        first = self.tick < 0
        next_hello = time.monotonic()
        while True:
            if first:
                now = time.monotonic()
                if now >= next_hello:
                    self.hello()
                    next_hello = now + HELLO_INTERVAL_S
            timeout = HELLO_INTERVAL_S if first else idle_timeout_s
            if self._shm:
                r = self._shm_take(frames, timeout)
                if r is None:
                    if self.watch_pid is not None and not _alive(self.watch_pid):
                        raise RunError(f"watched process {self.watch_pid} is gone")
                elif r:
                    return r == 1
                continue
            rxq = self._rxq
            got = rxq.popleft() if rxq else self._recv_any(timeout)
            if got is None:
                if self.watch_pid is not None and not _alive(self.watch_pid):
                    raise RunError(f"watched process {self.watch_pid} is gone")
                continue
            arb_id, ext, data = got
            if arb_id < 0:
                continue
            if self._udp and self._is_own(arb_id, data):
                continue
            if ext and arb_id >= SIM_ID_MIN:
                if arb_id == SIM_TICK_ID:
                    if self._tick_ok(data):
                        return True
                elif arb_id == SIM_STOP_ID:
                    if self._stop_ok(data):
                        return False
                elif arb_id == SIM_WELCOME_ID:
                    self._welcome(data)
                elif arb_id in _NODE_SIM_IDS:
                    self._foreign("a node's lockstep frame on this node's port")
                continue
            self.frames_in += 1
            frames.append((arb_id, ext, data))

    def _shm_take(self, frames: list[RawFrame], timeout: float) -> int | None:
        """:meth:`wait_tick` on shm, a port call's frames in one loop: application
        frames into ``frames`` up to the next SIM_TICK (1) or SIM_STOP (2); 0 when
        the call's frames held neither, None when none came within ``timeout``."""
        q = self._shmq
        if not q:
            q.extend(self.bus.recv_raw_many(timeout))  # a tick's frames, one call
            if not q:
                return None
        plant = self._plant_src
        n = 0
        try:
            while q:
                arb_id, ext, data, src = q.popleft()
                if plant is not None and src != plant:
                    self._src = src
                    self._foreign("a frame from another sender than the plant")
                    continue
                if ext and arb_id >= SIM_ID_MIN:
                    self._src = src
                    if arb_id == SIM_TICK_ID:
                        if self._tick_ok(data):
                            return 1
                    elif arb_id == SIM_STOP_ID:
                        if self._stop_ok(data):
                            return 2
                    elif arb_id == SIM_WELCOME_ID:
                        self._welcome(data)
                        plant = self._plant_src
                    elif arb_id in _NODE_SIM_IDS:
                        self._foreign("a node's lockstep frame on this node's port")
                    continue
                n += 1
                frames.append((arb_id, ext, data))
        finally:
            self.frames_in += n
        return 0

    def collect_until(self, deadline: float, frames: list[RawFrame]) -> bool:
        """Real-time mode: collect application frames until the monotonic
        ``deadline``; False when ``SIM_STOP`` came (there are no TICKs)."""
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                return True
            got = self._recv_any(min(left, 1.0))
            if got is None:
                if self.watch_pid is not None and not _alive(self.watch_pid):
                    raise RunError(f"watched process {self.watch_pid} is gone")
                continue
            arb_id, ext, data = got
            if arb_id < 0 or (self._udp and self._is_own(arb_id, data)):
                continue
            if ext and arb_id >= SIM_ID_MIN:
                if arb_id == SIM_STOP_ID:  # real time has no WELCOME: not authenticated
                    self.stopped = True
                    return False
                continue
            self.frames_in += 1
            frames.append((arb_id, ext, data))

    def run_realtime(self, step: Callable[[int, list[RawFrame]], int], tick_s: float) -> int:
        """Real-time mode: call ``step(tick, frames)`` on the wall clock (tick =
        elapsed wall time / ``tick_s``), sleeping the ticks it returns; send its
        frames right away (no HELLO/ACK). Until ``SIM_STOP``."""
        t0 = time.monotonic()
        frames: list[RawFrame] = []
        n = 0
        wake = t0
        while True:
            self.tick = int((time.monotonic() - t0) / tick_s)
            delta = max(1, step(self.tick, frames))
            frames.clear()
            for m in self._out:
                self._send_now(m)
            self.frames_out += len(self._out)
            self._out.clear()
            end = self._take_end_req()
            if end is not None:
                self._sim(SIM_END_REQ_ID, end)
            n += 1
            wake += delta * tick_s
            if not self.collect_until(wake, frames):
                return n

    def run(self, step: Callable[[int, list[RawFrame]], int]) -> int:
        """Loop: per TICK call ``step(tick, frames) -> next_tick_delta`` and ACK,
        until ``SIM_STOP``. Returns the number of ticks served."""
        n = 0
        frames: list[RawFrame] = []
        while self.wait_tick(frames):
            delta = step(self.tick, frames)
            frames.clear()
            self.ack(delta)
            n += 1
        return n

    def close(self) -> None:
        """Close the bus."""
        if self._sock is not None:
            self._sock.close()
        self.bus.shutdown()


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _not_in_a_run() -> None:
    raise RunError("end_run: this host is not serving a run")


# --------------------------------------------------------------------------- host scripts


class Host:
    """What a host script sees: the tick, received frames, a way to send, its
    options and output directory.

    A host script is a generator function ``script(host)`` that yields the
    number of ticks to sleep; it may return a dict of results (merged into
    ``summary.json`` under ``host``).
    """

    def __init__(
        self,
        send: Callable[[can.Message], None],
        options: dict[str, Any],
        out_dir: Path,
        period_ticks: int,
        tick_s: float = 0.001,
    ) -> None:
        self.send = send
        #: queue ``(id, extended, data)`` without a Message (:meth:`LockstepClient.send_raw`;
        #: set by :func:`serve`; outside a run: a Message through :attr:`send`)
        self.send_raw: Callable[[int, bool, bytes], None] = self._send_raw_as_message
        self.options = options
        self.out_dir = out_dir
        self.period_ticks = period_ticks
        self.tick_s = tick_s
        self.tick = 0
        #: called with each received frame as a :class:`can.Message`
        self.handlers: list[Callable[[can.Message], None]] = []
        #: called with each received frame as ``(id, extended, data)`` (no Message made)
        self.raw_handlers: list[Callable[[int, bool, bytes], None]] = []
        #: results so far (written to ``host_result.json`` at the end of the run)
        self.result: dict[str, Any] = {}
        self.tick_hooks: list[Callable[[int], None]] = []
        #: the job is done: the plant ends the run after this tick
        #: (:meth:`LockstepClient.end_run`, set by :func:`serve`)
        self.end_run: Callable[[], None] = _not_in_a_run
        #: called once when the run has stopped, before :attr:`result` is read: a
        #: script fills in results from its last state there instead of every wake
        self.finalizers: list[Callable[[], None]] = []

    def _send_raw_as_message(self, arb_id: int, ext: bool, data: bytes) -> None:
        self.send(can.Message(arbitration_id=arb_id, is_extended_id=ext, data=data))

    @property
    def t_s(self) -> float:
        """Current sim time."""
        return self.tick * self.tick_s


def load_script(spec: str) -> Callable[[Host], Generator[int, None, Any]]:
    """Resolve ``module:function`` (a vehicle's short script names are resolved
    before, by :func:`hil_bridge.vehicles.host_script`, so this module knows no
    vehicle).

    :raises ConfigError: when it does not resolve.
    """
    if ":" not in spec:
        raise ConfigError(f"host script {spec!r}: want module:function")
    mod_name, _, fn = spec.partition(":")
    try:
        mod = importlib.import_module(mod_name)
    except ImportError as exc:
        raise ConfigError(f"host script {spec!r}: cannot import {mod_name}: {exc}") from None
    f = getattr(mod, fn, None)
    if not callable(f):
        raise ConfigError(f"host script {spec!r}: {mod_name} has no function {fn!r}")
    return f


def serve(
    client: LockstepClient,
    script: Callable[[Host], Generator[int, None, Any]],
    host: Host,
    realtime: bool = False,
) -> dict[str, Any]:
    """Run a host script on a lockstep client until ``SIM_STOP`` (in real time:
    on the wall clock, asynchronous to the plant's ticks).

    After the script returns the participant keeps ACKing with the largest
    delta (it sleeps until the end of the run).
    """
    host.send = client.send
    host.send_raw = client.send_raw
    host.end_run = client.end_run
    gen = script(host)
    result: dict[str, Any] = {}
    done = False
    sleep_until = 0

    cpu0: list[float] = []

    def step(tick: int, frames: list[RawFrame]) -> int:
        nonlocal done, sleep_until, result
        if not cpu0:  # the process's CPU clock (ns; os.times counts 10 ms ticks)
            cpu0.append(time.process_time())
        host.tick = tick
        for hook in host.tick_hooks:
            hook(tick)
        for f in frames:
            for rh in host.raw_handlers:
                rh(*f)
            if host.handlers:
                m = can.Message(arbitration_id=f[0], is_extended_id=f[1], data=f[2],
                                timestamp=tick * host.tick_s)
                for h in host.handlers:
                    h(m)
        if done:
            return MAX_DELTA
        if tick < sleep_until:
            return sleep_until - tick
        try:
            n = next(gen)
        except StopIteration as stop:
            done = True
            result = dict(stop.value or {})
            return MAX_DELTA
        except HilError as exc:
            host.result["error"] = str(exc)
            raise
        n = max(1, int(n))
        sleep_until = tick + n
        return n

    ticks = client.run_realtime(step, host.tick_s) if realtime else client.run(step)
    cpu1 = time.process_time()
    for fin in host.finalizers:
        fin()
    result = {**host.result, **result}
    result["host_cpu_loop_s"] = round(cpu1 - (cpu0[0] if cpu0 else cpu1), 6)
    result.setdefault("script_finished", done)
    result["ticks_served"] = ticks
    result["frames_in"] = client.frames_in
    result["frames_out"] = client.frames_out
    result["own_echoes_pending"] = len(client._sent)
    return result


def main(argv: list[str] | None = None) -> int:
    """Entry point of the host participant process."""
    p = argparse.ArgumentParser(prog="hil-host", description="lockstep host participant")
    p.add_argument("--channel", required=True)
    p.add_argument("--node-id", type=int, default=127)
    p.add_argument("--period", type=int, default=10, help="registered period in ticks")
    p.add_argument("--script", required=True, help="the host script, module:function")
    p.add_argument("--options", default="{}", help="JSON object for the script")
    p.add_argument("--out", required=True, help="output directory (host_result.json)")
    p.add_argument("--watch-pid", type=int, default=None)
    p.add_argument("--tick-s", type=float, default=0.001)
    p.add_argument("--realtime", action="store_true",
                   help="wall-clock loop (the plant sends no TICK in real time)")
    p.add_argument("--secret", default=None,
                   help=f"SIM_HELLO.secret, hex 0..ffff (default: env {SECRET_ENV})")
    a = p.parse_args(argv)
    out = Path(a.out)
    try:
        script = load_script(a.script)
        secret = None
        if a.secret is not None:
            try:
                secret = int(a.secret, 16)
            except ValueError:
                secret = -1
            if not 0 <= secret <= 0xFFFF:
                raise ConfigError(f"--secret {a.secret!r}: want a hex number 0..ffff")
        client = LockstepClient(a.channel, a.node_id, NODE_KIND_HOST, a.period, a.watch_pid,
                                secret=secret)
        host = Host(client.send, json.loads(a.options), out, a.period, a.tick_s)
        try:
            if os.environ.get("HIL_HOST_PROFILE"):  # cProfile of the host loop -> host.prof
                import cProfile

                # =cpu: CPU time per function (the wall clock counts the waits for the plant)
                prof = (cProfile.Profile(time.process_time)
                        if os.environ["HIL_HOST_PROFILE"] == "cpu" else cProfile.Profile())
                result = prof.runcall(serve, client, script, host, a.realtime)
                prof.dump_stats(str(out / "host.prof"))
            else:
                result = serve(client, script, host, a.realtime)
        finally:
            client.close()
    except PlantGoneError as exc:  # not the script's failure: the run reports the plant's end
        print(f"hil-host: {exc}, exiting", file=sys.stderr)
        return exc.exit_code
    except HilError as exc:
        print(f"hil-host: error: {exc}", file=sys.stderr)
        (out / "host_error.txt").write_text(f"{exc}\n")
        return exc.exit_code
    except KeyboardInterrupt:
        return 130
    t = os.times()
    result["host_cpu_s"] = round(t.user + t.system, 4)
    result["foreign_frames"] = client.foreign
    (out / "host_result.json").write_text(json.dumps(result, indent=1, sort_keys=True) + "\n")
    if client.foreign:
        print(f"hil-host: integrity: {client.foreign} foreign lockstep frames dropped",
              file=sys.stderr)
        return EXIT_INTEGRITY
    return 0


if __name__ == "__main__":
    sys.exit(main())
