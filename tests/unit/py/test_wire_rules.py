"""The Python host decodes datagrams by hcan's rules (issue 18, case 11): the one
corpus tests/fuzz/corpus/wire_rules.txt, which ctest ``hcan_wire_rules`` holds
hcan to, holds ``hil_bridge.lockstep.decode_datagram`` here; and the corpus is
what tests/fuzz/gen_wire_rules.py makes (no drift)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import msgpack

from hil_bridge.lockstep import decode_datagram

FUZZ = Path(__file__).resolve().parents[2] / "fuzz"
CORPUS = FUZZ / "corpus" / "wire_rules.txt"


def _gen():
    spec = importlib.util.spec_from_file_location("gen_wire_rules", FUZZ / "gen_wire_rules.py")
    assert spec and spec.loader
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_python_host_decodes_the_corpus_as_hcan() -> None:
    gen = _gen()
    n = 0
    for line in CORPUS.read_text().splitlines():
        if line.startswith("#"):
            continue
        mode, want, hexdata = line.split(" ")
        got = gen.show(decode_datagram(bytes.fromhex(hexdata), mode == "batch", msgpack.unpackb))
        assert got == want, (mode, hexdata[:80])
        n += 1
    assert n > 1000


def test_corpus_is_the_generators() -> None:
    assert CORPUS.read_text() == "\n".join(_gen().lines()) + "\n"


def test_issue_cases_are_refused() -> None:
    """The issue's own: a map32 of 2^31 entries, ids -1 / 2^64-1 / 0x800 standard,
    9..64 data bytes, FD, remote + error, an integer ``data``."""
    pack = msgpack.Packer(use_bin_type=True).pack
    base = {"timestamp": 0.0, "arbitration_id": 1, "is_extended_id": False,
            "is_remote_frame": False, "is_error_frame": False, "channel": None, "dlc": 1,
            "data": b"\x00", "is_fd": False, "bitrate_switch": False,
            "error_state_indicator": False}
    bad = [{"arbitration_id": -1}, {"arbitration_id": 2**64 - 1}, {"arbitration_id": 0x800},
           {"data": bytes(9), "dlc": 9}, {"data": bytes(64), "dlc": 64}, {"is_fd": True},
           {"is_remote_frame": True, "is_error_frame": True, "data": b"", "dlc": 0},
           {"data": 3, "dlc": 3}]
    assert decode_datagram(bytes.fromhex("df80000000"), False, msgpack.unpackb) == []
    assert decode_datagram(pack(base), False, msgpack.unpackb) == [(1, False, False, False, 1,
                                                                    b"\x00")]
    for b in bad:
        for batched in (False, True):
            assert decode_datagram(pack({**base, **b}), batched, msgpack.unpackb) == [], b
