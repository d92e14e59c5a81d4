"""shm:NAME channel strings (hil_bridge.bus) against the C rules they mirror
(tools/lib/hcan/hcan.c, called through hil_bridge.shm's binding), and the shm
run bases: unique per run, the monitor's udp slot named in them."""

from __future__ import annotations

import ctypes

import pytest

from hil_bridge import bus, shm
from hil_bridge.errors import ConfigError


def _c_derive(base: str, k: int) -> str | None:
    out = ctypes.create_string_buffer(128)
    r = shm.lib().hcan_derive_channel(base.encode(), k, out, len(out))
    return out.value.decode() if r == 0 else None


@pytest.mark.parametrize("base", ["shm:hil43113-0a1b2c3d", "shm:x", "shm:a.b_c-9",
                                  "udp_multicast:239.74.163.2?port=43177", "socketcan:vcan8"])
@pytest.mark.parametrize("k", [0, 1, 7, 32])
def test_derive_is_the_c_rule(base, k):
    assert bus.derive_channel(base, k) == _c_derive(base, k)


def test_derive_too_long_both_sides():
    base = "shm:" + "n" * 58
    with pytest.raises(ConfigError, match="too long"):
        bus.derive_channel(base, 12)
    assert _c_derive(base, 12) is None
    assert bus.derive_channel(base, 1) == _c_derive(base, 1) == base + "-1"


@pytest.mark.parametrize("ch,needle", [
    ("shm:", "missing segment name"),
    ("shm:.x", "bad name"),
    ("shm:a/b", "bad name"),
    ("shm:" + "n" * 61, "bad name"),
    ("shm:a?port=1", "shm takes no options"),
    ("shmem:a", "use udp_multicast, socketcan or shm"),
])
def test_bad_shm_channels(ch, needle):
    with pytest.raises(ConfigError, match=needle):
        bus.parse_channel(ch)
    b = ctypes.c_void_p()
    err = ctypes.c_char_p()
    assert shm.lib().hcan_open_ex(ctypes.byref(b), ch.encode(), 0, ctypes.byref(err)) < 0
    assert err.value


def test_shm_is_never_batched():
    assert bus.batched("shm:x-1") == "shm:x-1" and not bus.is_batched("shm:x-1")


def test_run_base_shm_names_its_monitor_slot():
    a, b = bus.run_base("shm"), bus.run_base("shm")
    try:
        assert a != b
        ma, mb = bus.monitor_of(a), bus.monitor_of(b)
        assert ma != mb and ma.startswith("udp_multicast:") and mb.startswith("udp_multicast:")
        port = int(ma.rsplit("=", 1)[1])
        assert a.startswith(f"shm:hil{port}-") and bus.parse_channel(a)[0] == "shm"
        assert bus.monitor_of("udp_multicast:239.74.163.2?port=43177") == \
            "udp_multicast:239.74.163.2?port=43177"
        with pytest.raises(ConfigError, match="names no monitor slot"):
            bus.monitor_of("shm:mine")
    finally:
        bus.release_base(a)
        bus.release_base(b)
