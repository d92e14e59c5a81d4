"""Write tests/fuzz/corpus/wire_rules.txt: the one corpus of python-can udp_multicast
datagrams that hcan (tests/unit/hcan/wire_rules.c, ctest ``hcan_wire_rules``) and
the Python host (``hil_bridge.lockstep.decode_datagram``,
tests/unit/py/test_wire_rules.py) must decode alike (issue 18, case 11). The
expected column is the rule as the Python host applies it; the C test holds
hcan to it. Run ``.venv/bin/python tests/fuzz/gen_wire_rules.py`` after a rule
changes (tests/unit/py/test_wire_rules.py fails on drift)."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path
from typing import Any

import msgpack

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from hil_bridge.lockstep import WireFrame, decode_datagram  # noqa: E402

OUT = Path(__file__).resolve().parent / "corpus" / "wire_rules.txt"
_pack = msgpack.Packer(use_bin_type=True).pack


def frame_map(**kw: Any) -> dict[str, Any]:
    """python-can's pack_message map of a classic data frame, fields overridden."""
    d: dict[str, Any] = {"timestamp": 0.0, "arbitration_id": 0x123, "is_extended_id": False,
                         "is_remote_frame": False, "is_error_frame": False, "channel": None,
                         "dlc": 2, "data": b"\x01\x02", "is_fd": False,
                         "bitrate_switch": False, "error_state_indicator": False}
    for k, v in kw.items():
        if v is _DROP:
            d.pop(k, None)
        else:
            d[k] = v
    return d


_DROP = object()


def maps() -> list[bytes]:
    """The single-map cases: every field's edge values and wrong types."""
    out: list[bytes] = []
    ids = [0, 1, 0x7FF, 0x800, 0x1FFFFFFF, 0x20000000, 2**32 - 1, 2**32, 2**63, 2**64 - 1, -1,
           -(2**63), 1.5, "1", None, True, b"\x01"]
    for aid, ext in itertools.product(ids, (False, True, None, 0, 1, 2, -1, "x", _DROP)):
        out.append(_pack(frame_map(arbitration_id=aid, is_extended_id=ext)))
    for n in list(range(0, 10)) + [15, 16, 63, 64, 65, 200]:
        data = bytes(range(n % 256)) if n < 256 else bytes(n)
        for dlc in (n, n - 1, n + 1, None, _DROP, 8, 64, 65, -1, "8"):
            out.append(_pack(frame_map(data=data, dlc=dlc)))
    for data in (None, _DROP, 3, 0, -1, "ab", [1, 2], {"a": 1}, 1.0, True):
        out.append(_pack(frame_map(data=data, dlc=_DROP)))
        out.append(_pack(frame_map(data=data, dlc=0)))
    flags = ("is_remote_frame", "is_error_frame", "is_fd", "bitrate_switch",
             "error_state_indicator")
    for f, v in itertools.product(flags, (True, False, None, 0, 1, 7, 2**64 - 1, -1, "t", 0.0,
                                          _DROP)):
        out.append(_pack(frame_map(**{f: v})))
    for rtr, err, data, dlc in itertools.product((True, False), (True, False),
                                                 (b"", b"\x01"), (0, 1, 8)):
        out.append(_pack(frame_map(is_remote_frame=rtr, is_error_frame=err, data=data,
                                   dlc=dlc)))
    for ts in (0.0, 1, -1, None, "now", [1, 2], {"a": {"b": 1}}, {1: 2}, b"\x00" * 10):
        out.append(_pack(frame_map(timestamp=ts)))
        out.append(_pack(frame_map(channel=ts)))
    extra = [("is_rx", True), ("is_rx", "x"), ("foo", 1), ("", 0), ("dlc ", 1)]
    for k, v in extra:
        m = frame_map()
        m[k] = v
        out.append(_pack(m))
    out.append(_pack({}))
    out.append(_pack({"arbitration_id": 5}))
    out.append(_pack({"data": b"\x01", "dlc": 1}))
    out.append(_pack({1: 2}))
    out.append(_pack({b"arbitration_id": 1}))
    out.append(_pack([1, 2, 3]))
    out.append(_pack(7))
    out.append(_pack(frame_map()) + b"\x00")  # trailing byte
    # nesting: a deep timestamp (C's msgpack-c has a parse stack; depth is a rule too)
    for depth in (1, 8, 30, 31, 32, 33, 40, 100):
        v: Any = 0
        for _ in range(depth):
            v = [v]
        out.append(_pack(frame_map(timestamp=v)))
    return out


def lying() -> list[bytes]:
    """Headers that claim more than the datagram holds (case 10): top level and
    nested in timestamp, channel, data, a one-entry map."""
    heads = [bytes.fromhex(h) for h in (
        "df80000000", "dfffffffff", "df7fffffff", "de8000", "ddffffffff", "dd80000000",
        "dc8000", "c6ffffffff", "c680000000", "dbffffffff", "c9ffffffff01", "c5ffff")]
    out = list(heads)
    key = {"timestamp": b"\xa9timestamp", "channel": b"\xa7channel", "data": b"\xa4data"}
    for k, kb in key.items():
        for h in heads:
            out.append(b"\x81" + kb + h)
            # the full frame map with that field's value replaced by the lying header
            m = _pack(frame_map())
            i = m.index(kb) + len(kb)
            j = i + len(_pack(frame_map()[k]))
            out.append(m[:i] + h + m[j:])
    return out


def batches() -> list[bytes]:
    good = [_pack(frame_map(arbitration_id=i, data=bytes([i]), dlc=1)) for i in range(1, 5)]
    bad = [_pack({"x": 1}), _pack(frame_map(arbitration_id=0x800)), b"\xc1", b"\xff",
           _pack(frame_map(is_fd=True)), b"\xdf\x80\x00\x00\x00"]
    out = [b"".join(good)]
    for b in bad:
        out.append(good[0] + b + good[1])
        out.append(b + good[0])
        out.append(good[0] + good[1] + b)
    out.append(b"\xff" * 4096)
    out.append(good[0] + b"\xff" * 4096)
    return out


def show(frames: list[WireFrame]) -> str:
    if not frames:
        return "-"
    return ";".join(f"{aid:x}:{int(ext)}{int(rtr)}{int(err)}:{dlc}:{'' if rtr else data.hex()}"
                    for aid, ext, rtr, err, dlc, data in frames)


def lines() -> list[str]:
    unpack = msgpack.unpackb
    out = ["# generated by tests/fuzz/gen_wire_rules.py: MODE EXPECT HEX (see wire_rules.c)"]
    for raw in maps() + lying():
        out.append(f"plain {show(decode_datagram(raw, False, unpack))} {raw.hex()}")
        out.append(f"batch {show(decode_datagram(raw, True, unpack))} {raw.hex()}")
    for raw in batches():
        out.append(f"batch {show(decode_datagram(raw, True, unpack))} {raw.hex()}")
    return out


def main() -> int:
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text("\n".join(lines()) + "\n")
    print(f"{OUT}: {len(lines()) - 1} cases")
    return 0


if __name__ == "__main__":
    sys.exit(main())
