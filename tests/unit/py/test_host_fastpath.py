"""The host's per-wake fast paths give what the plain code gives: raw frames (no
can.Message) with the bytes of the Message path, the youBot arm's one-pass set-points
and positions equal to the conversion functions, the results a script makes at the end
(``Host.finalizers``)."""

from __future__ import annotations

import random

import can
import pytest

from hil_bridge.lockstep import Host
from hil_bridge.vehicles.youbot import driver as d


def test_host_send_raw_outside_a_run_is_a_message_through_send(tmp_path):
    sent: list[can.Message] = []
    host = Host(sent.append, {}, tmp_path, 10)
    host.send_raw(0x101, False, b"\x01\x02")
    assert [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in sent] == [
        (0x101, False, b"\x01\x02")]
    assert host.finalizers == []


def test_cyclic_frames_raw_have_the_message_paths_bytes():
    msgs: list[can.Message] = []
    raw: list[tuple[int, bool, bytes]] = []
    a = d.YouBotArm(send=msgs.append)
    b = d.YouBotArm(send=lambda m: pytest.fail("a Message was made"),
                    send_raw=lambda *f: raw.append(f))
    for arm in (a, b):
        arm.cyclic(d.PdMode.POSITION, [-123456, 0, 7, 2**31 - 1, -2**31])
    assert raw == [(m.arbitration_id, m.is_extended_id, bytes(m.data)) for m in msgs]


def test_model_set_points_and_positions_equal_the_conversion_functions():
    rng = random.Random(7)
    frames: list[can.Message] = []
    arm = d.YouBotArm(send=frames.append)
    arm.assume_absolute_encoder()
    for _ in range(2000):
        q = [rng.uniform(*j.model_limits_rad) for j in arm.joints]
        frames.clear()
        arm.command_model_positions(q)
        want = [arm.to_raw(j, d.model_to_driver(j, x)) for j, x in zip(arm.joints, q, strict=True)]
        got = [d._PD_IN.unpack(bytes(m.data))[0] for m in frames]
        assert got == want
        for j in arm.joints:
            arm.feedback[j.number].pos_ticks = rng.randint(-600000, 600000)
        assert arm.model_positions() == [d.driver_to_model(j, arm.position(j.number))
                                         for j in arm.joints]


def test_a_model_set_point_outside_the_limits_is_refused_as_before():
    arm = d.YouBotArm(send=lambda m: None)
    j = arm.joints[2]
    q = [jj.model_limits_rad[0] + 0.1 for jj in arm.joints]
    q[2] = j.model_limits_rad[1] + 0.5
    with pytest.raises(d.JointLimitError) as e:
        arm.command_model_positions(q)
    with pytest.raises(d.JointLimitError) as e0:
        d.check_limit(j, d.model_to_driver(j, q[2]))
    assert str(e.value) == str(e0.value)
    q[2] = float("nan")
    with pytest.raises(d.JointLimitError):
        arm.command_model_positions(q)
