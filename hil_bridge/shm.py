"""shm ports from Python: a ctypes binding of hcan's C code (``build/lib/libhcan.so``,
``tools/lib/hcan/hcan_shm.c``), not a second implementation.

:class:`ShmBus` is a python-can bus (``send``, ``recv``, ``shutdown``) on an
``shm:NAME`` participant port, plus the raw calls the lockstep host uses per tick
(:meth:`ShmBus.recv_raw`, :meth:`ShmBus.send_raw_many`: no ``Message`` objects,
one C call per frame in and one per tick out). See docs/transport.md "shm".
"""

from __future__ import annotations

import ctypes
import errno
import os
import struct
from functools import cache
from typing import Any

import can

from hil_bridge.errors import BusError, ConfigError, MissingDependencyError
from hil_bridge.paths import build_dir

EFF_FLAG = 0x80000000
RTR_FLAG = 0x40000000
ERR_FLAG = 0x20000000
EFF_MASK = 0x1FFFFFFF
SFF_MASK = 0x7FF
#: frames one :meth:`ShmBus.send_raw_many` call hands to C at a time
SEND_CHUNK = 256
#: frames one :meth:`ShmBus.recv_raw_many` call takes at most
RECV_CHUNK = 256
#: ``hal_can_frame_t`` as bytes: id, dlc, data[8], padding to 16
_FRAME = struct.Struct("<IB8s3x")


class PlantGoneError(BusError):
    """The plant that made the port is gone (it holds the segment's lock for its
    lifetime): the run is over; the orchestrator reports why the plant ended."""


class _Frame(ctypes.Structure):
    """``hal_can_frame_t``."""

    _fields_ = [("id", ctypes.c_uint32), ("dlc", ctypes.c_uint8), ("data", ctypes.c_uint8 * 8)]


class _Stats(ctypes.Structure):
    """``hcan_stats_t``."""

    _fields_ = [("rx_frames", ctypes.c_uint64), ("tx_frames", ctypes.c_uint64),
                ("rx_invalid", ctypes.c_uint64), ("rx_filtered", ctypes.c_uint64)]


class _Filter(ctypes.Structure):
    """``hcan_filter_t``."""

    _fields_ = [("id", ctypes.c_uint32), ("mask", ctypes.c_uint32)]


@cache
def lib() -> ctypes.CDLL:
    """The shared hcan library, its prototypes declared.

    :raises MissingDependencyError: not built (says how to build it).
    """
    path = build_dir() / "lib" / "libhcan.so"
    if not path.is_file():
        raise MissingDependencyError(f"{path} not built: run `make build` (or set HIL_BUILD_DIR)")
    so = ctypes.CDLL(str(path), use_errno=True)
    vp, c_int, i64 = ctypes.c_void_p, ctypes.c_int, ctypes.c_int64
    proto = {
        "hcan_open_ex": (c_int, [ctypes.POINTER(vp), ctypes.c_char_p, ctypes.c_uint,
                                 ctypes.POINTER(ctypes.c_char_p)]),
        "hcan_close": (None, [vp]),
        "hcan_send_many": (c_int, [vp, ctypes.POINTER(_Frame), c_int]),
        "hcan_recv": (c_int, [vp, ctypes.POINTER(_Frame), i64]),
        "hcan_recv_many": (c_int, [vp, ctypes.POINTER(_Frame), ctypes.POINTER(ctypes.c_uint64),
                                   c_int, i64]),
        "hcan_set_filters": (c_int, [vp, ctypes.POINTER(_Filter), c_int]),
        "hcan_get_stats": (None, [vp, ctypes.POINTER(_Stats)]),
        "hcan_last_source": (ctypes.c_uint64, [vp]),
        "hcan_last_timestamp": (ctypes.c_double, [vp]),
        "hcan_is_shm": (c_int, [vp]),
        "hcan_shm_unlink": (c_int, [ctypes.c_char_p]),
        "hcan_derive_channel": (c_int, [ctypes.c_char_p, c_int, ctypes.c_char_p, c_int]),
    }
    for name, (res, args) in proto.items():
        fn = getattr(so, name)
        fn.restype, fn.argtypes = res, args
    return so


def unlink(channel: str) -> bool:
    """Remove an shm channel's segment (a run's teardown after its plant was killed:
    a plant that ends by itself unlinks its own). True when one was removed."""
    r = lib().hcan_shm_unlink(channel.encode())
    if r == -errno.EINVAL:
        raise ConfigError(f"{channel!r}: not an shm channel")
    return r == 0


class ShmBus(can.BusABC):
    """A python-can bus on an ``shm:NAME`` participant port (the plant makes the
    segment; opening before it exists is fine: the bus attaches when it appears).

    :param channel: ``shm:NAME`` (or just ``NAME``, python-can style with
        ``interface="shm"``).
    :raises ConfigError: a malformed name.
    :raises BusError: the port is held by another live participant, or not hcan's.
    """

    def __init__(self, channel: str, **kwargs: Any) -> None:
        ch = channel if channel.startswith("shm:") else f"shm:{channel}"
        so = lib()
        self._lib = so
        self._bus = ctypes.c_void_p()
        err = ctypes.c_char_p()
        r = so.hcan_open_ex(ctypes.byref(self._bus), ch.encode(), 0, ctypes.byref(err))
        if r < 0:
            msg = (err.value or b"").decode(errors="replace") or os.strerror(-r)
            raise (ConfigError if r == -errno.EINVAL else BusError)(msg)
        self.channel_info = ch
        self._rx = _Frame()
        self._rxa = (_Frame * RECV_CHUNK)()
        self._srcs = (ctypes.c_uint64 * RECV_CHUNK)()
        self._tx = (_Frame * SEND_CHUNK)()
        self._txb = bytearray(_FRAME.size * SEND_CHUNK)
        self._closed = False
        super().__init__(channel=ch, **kwargs)

    # ---- raw calls (the lockstep host's per-tick path)

    def recv_raw(self, timeout: float | None) -> tuple[int, bool, bytes] | None:
        """One frame as ``(arbitration_id, is_extended_id, data)``, or None after
        ``timeout`` s (None: wait forever).

        :raises BusError: the plant that made the port is gone, or another error.
        """
        us = -1 if timeout is None else max(0, int(timeout * 1e6))
        f = self._rx
        r = self._lib.hcan_recv(self._bus, ctypes.byref(f), us)
        if r == 1:
            fid = f.id
            ext = bool(fid & EFF_FLAG)
            return (fid & (EFF_MASK if ext else SFF_MASK), ext, bytes(f.data[:f.dlc]))
        if r == 0:
            return None
        if r == -errno.EPIPE:
            raise PlantGoneError(f"{self.channel_info}: the plant is gone")
        raise BusError(f"{self.channel_info}: receive failed: {os.strerror(-r)}")

    def recv_raw_many(self, timeout: float | None) -> list[tuple[int, bool, bytes, int]]:
        """What the port has, up to :data:`RECV_CHUNK` frames, as ``(arbitration_id,
        is_extended_id, data, source)``, waiting up to ``timeout`` s (None: forever) for
        the first: one C call for a tick's frames. ``[]`` after the timeout.

        :raises BusError: the plant that made the port is gone, or another error.
        """
        us = -1 if timeout is None else max(0, int(timeout * 1e6))
        r = self._lib.hcan_recv_many(self._bus, self._rxa, self._srcs, RECV_CHUNK, us)
        if r <= 0:
            if r == 0:
                return []
            if r == -errno.EPIPE:
                raise PlantGoneError(f"{self.channel_info}: the plant is gone")
            raise BusError(f"{self.channel_info}: receive failed: {os.strerror(-r)}")
        raw = ctypes.string_at(self._rxa, r * _FRAME.size)
        out = []
        for (fid, dlc, data), src in zip(_FRAME.iter_unpack(raw), self._srcs[:r], strict=True):
            if fid & EFF_FLAG:
                out.append((fid & EFF_MASK, True, data[:dlc], src))
            else:
                out.append((fid & SFF_MASK, False, data[:dlc], src))
        return out

    def send_raw_many(self, frames: list[tuple[int, bool, bytes]]) -> None:
        """Send ``(arbitration_id, is_extended_id, data)`` frames in order, one C call
        (one doorbell) per :data:`SEND_CHUNK`.

        :raises BusError: the ring is full (the plant is that far behind) or bad frame.
        """
        tx, buf, pack = self._tx, self._txb, _FRAME.pack_into
        size = _FRAME.size
        for start in range(0, len(frames), SEND_CHUNK):
            chunk = frames[start:start + SEND_CHUNK]
            off = 0
            for arb_id, ext, data in chunk:  # data shorter than 8: packed with zeros
                pack(buf, off, arb_id | EFF_FLAG if ext else arb_id, len(data), data)
                off += size
            ctypes.memmove(tx, bytes(buf[:off]), off)
            n = len(chunk)
            r = self._lib.hcan_send_many(self._bus, tx, n)
            if r != n:
                raise BusError(f"{self.channel_info}: send failed: "
                               f"{os.strerror(-r) if r < 0 else f'{r} of {n} frames'}")

    def last_source(self) -> int:
        """Who sent the frame received last (``hcan_last_source``: never 0)."""
        return int(self._lib.hcan_last_source(self._bus))

    def stats(self) -> dict[str, int]:
        """``hcan_stats_t`` as a dict."""
        st = _Stats()
        self._lib.hcan_get_stats(self._bus, ctypes.byref(st))
        return {k: int(getattr(st, k)) for k, _ in _Stats._fields_}

    # ---- python-can

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        """python-can's send: one frame (RTR and error frames keep their flags)."""
        f = self._tx[0]
        f.id = (msg.arbitration_id | (EFF_FLAG if msg.is_extended_id else 0)
                | (RTR_FLAG if msg.is_remote_frame else 0)
                | (ERR_FLAG if msg.is_error_frame else 0))
        f.dlc = msg.dlc
        data = b"" if msg.is_remote_frame else bytes(msg.data)
        ctypes.memset(f.data, 0, 8)
        ctypes.memmove(f.data, data, len(data))
        r = self._lib.hcan_send_many(self._bus, self._tx, 1)
        if r != 1:
            raise can.CanOperationError(f"{self.channel_info}: send failed: {os.strerror(-r)}")

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        us = -1 if timeout is None else max(0, int(timeout * 1e6))
        f = self._rx
        r = self._lib.hcan_recv(self._bus, ctypes.byref(f), us)
        if r == 0:
            return None, False
        if r < 0:
            raise can.CanOperationError(f"{self.channel_info}: receive failed: {os.strerror(-r)}")
        fid = f.id
        ext = bool(fid & EFF_FLAG)
        msg = can.Message(
            timestamp=float(self._lib.hcan_last_timestamp(self._bus)),
            arbitration_id=fid & (EFF_MASK if ext else SFF_MASK), is_extended_id=ext,
            is_remote_frame=bool(fid & RTR_FLAG), is_error_frame=bool(fid & ERR_FLAG),
            dlc=f.dlc, data=bytes(f.data[:f.dlc]) if not fid & RTR_FLAG else b"",
            channel=self.channel_info,
        )
        return msg, False

    def shutdown(self) -> None:
        """Detach from the port (the plant's segment stays until the plant ends)."""
        if not self._closed:
            self._closed = True
            self._lib.hcan_close(self._bus)
        super().shutdown()
