"""A run ends when its host's job is done (``SIM_END_REQ``, docs/plant.md "Bus hub").

A host participant (:meth:`hil_bridge.lockstep.LockstepClient.end_run`, a host
script's ``host.end_run()``) sends ``SIM_END_REQ(k)`` before its ``SIM_ACK(k)``:
the plant finishes tick k (every ACK, routing, the model's step), sends
``SIM_STOP`` reason 0 and exits 0 with ``end: host_done`` and ``ticks: k + 1``;
``--duration-s`` is only the limit (``end: duration_limit`` when it cut the run).
A request from any other node kind, for another tick, or too short is ignored and
counted per port (``end_requests_ignored``); simulation frames on the monitor are
never commands.
"""

from __future__ import annotations

import struct
import threading
from pathlib import Path

import can
import pytest
import test_hub
from test_hub import WAIT_S, PyParticipant, echo, finish, plant, port, summary

from hil_bridge import proto
from hil_bridge.bus import batched, derive_channel, open_bus
from hil_bridge.lockstep import (
    NODE_KIND_HOST,
    NODE_KINDS,
    SIM_END_REQ_ID,
    Host,
    LockstepClient,
    serve,
)

pytestmark = pytest.mark.hil

NODE_KIND_JOINT = NODE_KINDS["joint"]

STOP_END = next(v for v, n in proto.choices("SIM_STOP", "reason").items() if n == "end")
procs = test_hub.procs  # test_hub's fixture: processes killed and reaped after the test


def _host_thread(client: LockstepClient, host: Host, script, realtime: bool = False
                 ) -> tuple[threading.Thread, dict]:
    """``serve(client, script, host)`` in a thread; its result or error in the dict."""
    out: dict = {}

    def run() -> None:
        try:
            out["result"] = serve(client, script, host, realtime)
        except BaseException as exc:  # reported by the test
            out["error"] = exc
        finally:
            client.close()

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t, out


def _end_at(n: int):
    """A host script that sleeps to tick ``n`` and ends the run there."""

    def script(host: Host):
        while host.tick < n:
            yield n - host.tick
        host.end_run()
        return {"ended_at": host.tick}

    return script


@pytest.mark.parametrize("batch", [False, True], ids=["plain", "batched"])
def test_host_ends_run_at_its_tick(bin_path, procs, run_base, tmp_path, batch):
    """Host (period 10) ends the run at tick 137 of a 5 s limit: the plant runs
    ticks 0..137, exits 0, says host_done; the joints get SIM_STOP and exit 0."""
    n = 137
    ch = derive_channel(run_base, 3)
    if batch:
        ch = batched(ch)
    echo(bin_path, procs, run_base, 1, 1)
    echo(bin_path, procs, run_base, 2, 2)
    p = plant(bin_path, procs, run_base, ["j1:echo:1:1", "j2:echo:2:1", f"host:host:127:10:{ch}"],
              tmp_path, duration=5.0)
    client = LockstepClient(ch, 127, NODE_KIND_HOST, 10, watch_pid=p.pid)
    t, out = _host_thread(client, Host(client.send, {}, tmp_path, 10), _end_at(n))
    rc, err = finish(p)
    t.join(WAIT_S)
    assert rc == 0, err
    assert "error" not in out, out
    s = summary(tmp_path)
    assert s["end"] == "host_done"
    assert s["ticks"] == n + 1 and s["sim_time_s"] == pytest.approx((n + 1) * 1e-3)
    h = port(s, "host")
    assert (h["end_requests"], h["end_requests_ignored"], h["ack_count_mismatch"]) == (1, 0, 0)
    assert h["ticks_sent"] == 2  # tick 0, then tick 137 (it slept 137 ticks)
    assert port(s, "j1")["ticks_sent"] == n + 1 and port(s, "j1")["acks"] == n + 1
    r = out["result"]
    assert r["ended_at"] == n and r["script_finished"] is True
    assert client.stopped and client.stop_reason == STOP_END
    for e in procs[:2]:
        assert e.wait(timeout=WAIT_S) == 0  # SIM_STOP ends them


def test_duration_limit_is_named(bin_path, procs, run_base, tmp_path):
    """A host that never ends the run: the limit cuts it, and the summary says so."""
    echo(bin_path, procs, run_base, 1, 1)
    p = plant(bin_path, procs, run_base, ["j1:echo:1:1"], tmp_path, duration=0.1)
    rc, err = finish(p)
    assert rc == 0, err
    s = summary(tmp_path)
    assert (s["end"], s["ticks"]) == ("duration_limit", 100)
    assert port(s, "j1")["end_requests"] == 0


def test_end_requests_not_from_a_host_for_this_tick_are_ignored(bin_path, procs, run_base,
                                                                tmp_path):
    """A joint's request (LockstepClient.end_run), a host's for the next tick and a
    host's 2-byte one are ignored and counted; a tool's on the monitor is not a
    command: the run goes to its 0.3 s limit."""
    mon = open_bus(derive_channel(run_base, 0))
    sent_mon = threading.Event()

    def host_tick(k: int) -> tuple[list[can.Message], int]:
        if k == 10:
            mon.send(can.Message(arbitration_id=SIM_END_REQ_ID, is_extended_id=True,
                                 data=struct.pack("<II", k + 1, host.run_id)))
            sent_mon.set()
        if k == 20:
            return [can.Message(arbitration_id=SIM_END_REQ_ID, is_extended_id=True,
                                data=struct.pack("<II", k + 1, host.run_id))], 0
        if k == 30:
            return [can.Message(arbitration_id=SIM_END_REQ_ID, is_extended_id=True,
                                data=struct.pack("<H", k))], 0
        return [], 0

    host = PyParticipant(derive_channel(run_base, 2), 127, on_tick=host_tick)
    host.start()
    p = plant(bin_path, procs, run_base, ["j1:joint:1:1", "host:host:127:1"], tmp_path,
              duration=0.3)
    joint = LockstepClient(derive_channel(run_base, 1), 1, NODE_KIND_JOINT, 1, watch_pid=p.pid)

    def joint_step(tick: int, frames: list) -> int:
        if tick == 50:
            joint.end_run()
        return 0

    out: dict = {}

    def run_joint() -> None:
        try:
            out["ticks"] = joint.run(joint_step)
        except BaseException as exc:  # reported by the test
            out["error"] = exc
        finally:
            joint.close()

    t = threading.Thread(target=run_joint, daemon=True)
    t.start()
    try:
        rc, err = finish(p)
    finally:
        mon.shutdown()
    t.join(WAIT_S)
    host.join(WAIT_S)
    assert rc == 0, err
    assert "error" not in out and host.error is None, (out, host.error)
    assert sent_mon.is_set()
    s = summary(tmp_path)
    assert (s["end"], s["ticks"]) == ("duration_limit", 300)
    j1, h = port(s, "j1"), port(s, "host")
    assert (j1["end_requests"], j1["end_requests_ignored"]) == (0, 1)
    assert (h["end_requests"], h["end_requests_ignored"]) == (0, 2)
    assert port(s, "monitor")["end_requests_ignored"] == 0
    assert out["ticks"] == 300 and joint.stop_reason == STOP_END
    # one line per port, its first ignored request
    assert ("plant: ignored SIM_END_REQ from node j1 (port 1, kind joint) at tick 50: "
            "only a host may end the run") in err
    assert ("plant: ignored SIM_END_REQ from node host (port 2, kind host) at tick 20: "
            "not for the current tick") in err
    assert err.count("ignored SIM_END_REQ") == 2


def test_realtime_host_ends_run(bin_path, procs, run_base, tmp_path):
    """--realtime (no TICK): the host's request (its own wall-clock tick) ends the
    run at the plant's tick that takes it, far before the 10 s limit."""
    ch = derive_channel(run_base, 1)
    p = plant(bin_path, procs, run_base, ["host:host:127:10"], tmp_path, "--realtime",
              duration=10.0)
    client = LockstepClient(ch, 127, NODE_KIND_HOST, 10, watch_pid=p.pid)
    t, out = _host_thread(client, Host(client.send, {}, Path(tmp_path), 10), _end_at(200),
                          realtime=True)
    rc, err = finish(p)
    t.join(WAIT_S)
    assert rc == 0, err
    assert "error" not in out, out
    s = summary(tmp_path)
    assert s["end"] == "host_done" and 0 < s["ticks"] < 8000, s["ticks"]
    assert port(s, "host")["end_requests"] == 1
    assert client.stopped
