"""The lockstep client's frame fast path (hil_bridge.lockstep.encode_frame /
decode_frames) against msgpack: byte-identical maps, the same frames back,
and msgpack taking over at the first map outside the layout."""

from __future__ import annotations

import collections
import random

import msgpack

from hil_bridge.lockstep import decode_frames, encode_frame


def _pack(aid: int, ext: bool, data: bytes, **kw: object) -> bytes:
    d = {"timestamp": 0.0, "arbitration_id": aid, "is_extended_id": ext,
         "is_remote_frame": False, "is_error_frame": False, "channel": None,
         "dlc": len(data), "data": data, "is_fd": False, "bitrate_switch": False,
         "error_state_indicator": False}
    d.update(kw)
    return msgpack.Packer(use_bin_type=True).pack(d)


def _frames(rng: random.Random, n: int) -> list[tuple[int, bool, bytes]]:
    ids = [0, 1, 0x7F, 0x80, 0xFF, 0x100, 0x7FF, 0xFFFF, 0x10000, 0x1F000002, 0x1FFFFFFF]
    out = []
    for _ in range(n):
        aid = rng.choice(ids) if rng.random() < 0.5 else rng.randrange(0, 1 << 29)
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
        ext = rng.random() < 0.5
        out.append((aid if ext else aid & 0x7FF, ext, data))  # valid frames (hcan's rules)
    return out


def test_encode_is_msgpack_byte_for_byte() -> None:
    for aid, ext, data in _frames(random.Random(1), 500):
        assert encode_frame(aid, ext, data) == _pack(aid, ext, data)
    assert encode_frame(1 << 32, True, b"") is None
    assert encode_frame(1, False, bytes(200)) is None


def test_decode_matches_msgpack_and_stops_at_foreign_map() -> None:
    rng = random.Random(2)
    fr = _frames(rng, 40)
    raw = b"".join(_pack(*f) for f in fr)
    q: collections.deque = collections.deque()
    assert decode_frames(raw, q) == len(raw)
    assert list(q) == fr
    # an RTR map in the middle: the fast path stops exactly there
    odd = _pack(0x123, False, b"", is_remote_frame=True)
    head = b"".join(_pack(*f) for f in fr[:3])
    q.clear()
    assert decode_frames(head + odd + raw, q) == len(head)
    assert list(q) == fr[:3]
    # truncated: stops before the cut map, nothing invented
    q.clear()
    cut = raw[: len(raw) - 5]
    off = decode_frames(cut, q)
    assert list(q) == fr[:-1] and off == len(raw) - len(_pack(*fr[-1]))
