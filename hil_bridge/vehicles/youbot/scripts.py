"""youBot host scripts (run by the lockstep host participant) and the motion
profiles they command: ``youbot-ptp`` (:func:`script_ptp`), ``youbot-calibrate``
(:func:`script_calibrate`) and ``idle`` (:func:`script_idle`)."""

from __future__ import annotations

import math
from collections.abc import Generator, Sequence
from typing import Any

from hil_bridge.errors import HilError
from hil_bridge.vehicles.youbot.driver import (
    _STATUS_POSITION_REACHED,
    AP,
    DEFAULT_HOST_HEARTBEAT_MS,
    Cmd,
    SafeState,
    YouBotArm,
    decode_status,
    encode_host_heartbeat,
)

# --------------------------------------------------------------------------- profiles


def trapezoid(
    q0: float, q1: float, vmax: float, amax: float, t: Sequence[float] | Any
) -> tuple[Any, Any]:
    """The ideal v-ramp profile (what the ramp generator commands): from ``q0`` to
    ``q1`` at acceleration ``amax`` capped at ``vmax``, starting at t = 0.

    :returns: (q(t), dq(t)) as numpy arrays (q0 held for t < 0).
    """
    import numpy as np

    t = np.asarray(t, dtype=float)
    d = q1 - q0
    s = 1.0 if d >= 0 else -1.0
    d = abs(d)
    if vmax <= 0 or amax <= 0 or d == 0:
        return np.full_like(t, q0), np.zeros_like(t)
    ta = vmax / amax
    if amax * ta * ta >= d:  # triangle: vmax not reached
        ta = math.sqrt(d / amax)
        vp = amax * ta
        tc = 0.0
    else:
        vp = vmax
        tc = (d - amax * ta * ta) / vmax
    tt = 2 * ta + tc
    tc_ = np.clip(t, 0.0, tt)
    pos = np.where(
        tc_ < ta,
        0.5 * amax * tc_**2,
        np.where(
            tc_ < ta + tc,
            0.5 * amax * ta**2 + vp * (tc_ - ta),
            d - 0.5 * amax * (tt - tc_) ** 2,
        ),
    )
    vel = np.where(
        (t < 0) | (t > tt),
        0.0,
        np.where(tc_ < ta, amax * tc_, np.where(tc_ < ta + tc, vp, amax * (tt - tc_))),
    )
    return q0 + s * pos, s * vel


def step_profile(q0: float, q1: float, vmax: float, t: Sequence[float] | Any) -> tuple[Any, Any]:
    """The ideal PID-mode profile: the joint at ``vmax`` (the position PID's
    output clip) from ``q0`` straight to ``q1``, infinite acceleration."""
    import numpy as np

    t = np.asarray(t, dtype=float)
    d = q1 - q0
    if vmax <= 0 or d == 0:
        return np.full_like(t, q0), np.zeros_like(t)
    tt = abs(d) / vmax
    s = 1.0 if d >= 0 else -1.0
    tc_ = np.clip(t, 0.0, tt)
    vel = np.where((t >= 0) & (t < tt), s * vmax, 0.0)
    return q0 + s * vmax * tc_, vel


# --------------------------------------------------------------------------- host scripts


def _opt_list(opts: dict, key: str, n: int, default: Sequence[float]) -> list[float]:
    v = opts.get(key, list(default))
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise HilError(f"host option {key}: want a list of {n} numbers, got {v!r}")
    return [float(x) for x in v]


def host_heartbeat_ms(opts: dict) -> int:
    """The host heartbeat period of a scenario: host option ``host_heartbeat_ms``
    (default :data:`DEFAULT_HOST_HEARTBEAT_MS`; 0: no heartbeat, consumer off).

    :raises HilError: on a value that is no integer in 0..65535.
    """
    v = opts.get("host_heartbeat_ms", DEFAULT_HOST_HEARTBEAT_MS)
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= 0xFFFF:
        raise HilError(f"host option host_heartbeat_ms: want an integer 0..65535 (ms), got {v!r}")
    return v


def with_host_heartbeat(
    host: Any, script: Generator[int, None, Any], period_ms: int
) -> Generator[int, None, Any]:
    """Run a host script and produce the host heartbeat (0x77F, operational)
    every ``period_ms`` of sim time from the first tick on, on a fixed grid
    (deterministic in lockstep). The script's sleeps are cut at heartbeat ticks
    and resumed when due. When the script returns, its result goes into
    ``host.result`` (``script_finished``) and the heartbeat goes on until the
    run stops (the joints would otherwise take their safe state). ``period_ms``
    0: just the script.
    """
    if period_ms <= 0:
        return (yield from script)
    every = max(1, int(round(period_ms * 1e-3 / host.tick_s)))
    next_hb = host.tick
    wake = host.tick
    finished = False
    while True:
        now = host.tick
        if now >= next_hb:
            host.send(encode_host_heartbeat())
            while next_hb <= now:
                next_hb += every
        if not finished and now >= wake:
            try:
                n = next(script)
            except StopIteration as stop:
                finished = True
                host.result.update(stop.value or {})
                host.result["script_finished"] = True
            else:
                wake = now + max(1, int(n))
        due = next_hb if finished else min(wake, next_hb)
        yield max(1, due - now)


def script_ptp(host: Any) -> Generator[int, None, dict]:
    """``youbot-ptp`` (:func:`ptp`) with the host heartbeat (option
    ``host_heartbeat_ms``, default 100)."""
    hb = host_heartbeat_ms(host.options)
    return (yield from with_host_heartbeat(host, ptp(host, hb), hb))


def ptp(host: Any, heartbeat_ms: int = 0) -> Generator[int, None, dict]:
    """Host script ``youbot-ptp``: every joint from ``start_deg`` to ``goal_deg``
    (model frame) in ``mode`` ``pid`` (ramp off, AP 146 = 0) or ``vramp``
    (AP 146 = 1, AP 4 / AP 11), commanded together by the cyclic frames; the
    run ends (``host.end_run()``) when the job is done: every joint has
    reported "position reached" and the arm has settled (:func:`settled`).

    Options: ``start_deg``, ``goal_deg`` (5 each), ``mode``, ``vmax_rpm``
    (AP 4), ``accel_rpm_s`` (AP 11), ``settle_s`` (hold at the start before
    the move), ``initialise`` (the firmware-2.0 init sequence first),
    ``encoder`` (``absolute``: the plant's encoder is absolute; ``calibrate``),
    ``safe_state`` (``off``, ``brake`` or ``hold``: AP 91 on every joint;
    default: what the joints have), ``settle_tol_deg``, ``settle_speed_rad_s``,
    ``settle_hold_s`` (:data:`SETTLE`).

    Init: firmware versions, the host-heartbeat consumer (GP 221 =
    ``heartbeat_ms``, when not 0), AP 146/4/11, AP 91 (read back into
    ``safe_state_ap91``: what a fault run's safe state is judged against), the
    soft limits (AP 60-62) in the absolute encoder's frame (or after
    calibration). A command timeout seen meanwhile is cleared (SAP 158,
    :meth:`YouBotArm.cyclic`); the clears are in the result (``timeout_clears``:
    ``[tick, joint]``). A move that never settles goes on commanding the goal
    until ``duration_s`` (the limit) cuts the run; ``job_done`` says which.
    """
    o = host.options
    arm = YouBotArm.attach(host)
    n = len(arm.joints)
    start = [math.radians(x) for x in _opt_list(o, "start_deg", n, [0.0] * n)]
    goal = [math.radians(x) for x in _opt_list(o, "goal_deg", n, [0.0] * n)]
    mode = o.get("mode", "vramp")
    if mode not in ("pid", "vramp"):
        raise HilError(f"host option mode: want pid or vramp, got {mode!r}")
    vmax_rpm = int(o.get("vmax_rpm", 4000))
    accel = int(o.get("accel_rpm_s", 2000))
    settle_s = float(o.get("settle_s", 0.3))
    encoder = o.get("encoder", "absolute")
    result: dict[str, Any] = host.result
    result["mode"] = mode
    if encoder == "absolute":
        arm.assume_absolute_encoder()
    # hold the start pose from the first tick (frictionless: the arm would fall)
    arm.command_model_positions(start)
    yield arm.period_ticks
    result["firmware"] = yield from arm.firmware_versions()
    result["timeout_clears"] = arm.timeout_clears
    if heartbeat_ms:
        yield from arm.enable_host_heartbeat(heartbeat_ms)
    result["host_heartbeat_ms"] = heartbeat_ms
    yield from arm.set_ap_all(AP.RAMP_ENABLE, [1 if mode == "vramp" else 0] * n)
    yield from arm.set_ap_all(AP.MAX_POSITIONING_VELOCITY, [vmax_rpm] * n)
    yield from arm.set_ap_all(AP.ACCELERATION, [accel] * n)
    if "safe_state" in o:
        yield from arm.set_ap_all(AP.SAFE_STATE, [safe_state_option(o)] * n)
    for num, vals in ap_option(o.get("ap", {}), n):  # e.g. the loop gains, AP 130-135
        yield from arm.set_ap_all(num, vals)
    result["safe_state_ap91"] = yield from arm.get_ap_all(AP.SAFE_STATE)
    if o.get("initialise", False):
        yield from arm.initialise()
    if encoder == "calibrate":
        yield from arm.calibrate(float(o.get("calib_joint_rpm", 1.0)))
    else:
        yield from arm.set_soft_limits()
    result["soft_limits_ticks"] = {str(k): list(v) for k, v in sorted(arm.soft_limits.items())}
    settle = int(round(settle_s / arm.tick_s))
    t = 0
    while t < settle:
        arm.command_model_positions(start)
        yield arm.period_ticks
        t += arm.period_ticks
    result["start_measured_deg"] = [math.degrees(q) for q in arm.model_positions()]
    # the move: all five set-points in one tick
    arm.command_model_positions(goal)
    result["move_tick"] = arm.tick
    result["move_effective_tick"] = arm.tick + 1
    reached: dict[int, int] = {}
    peak_rpm = [0] * n
    tol = math.radians(float(o.get("settle_tol_deg", SETTLE["settle_tol_deg"])))
    speed = float(o.get("settle_speed_rad_s", SETTLE["settle_speed_rad_s"]))
    hold = int(round(float(o.get("settle_hold_s", SETTLE["settle_hold_s"])) / arm.tick_s))
    still_since: int | None = None
    result["job_done"] = False
    move_tick = result["move_tick"]
    feedback = [arm.feedback[j.number] for j in arm.joints]
    numbers = [j.number for j in arm.joints]
    # the state of the last wake: the results are made from it once, when the run
    # has stopped (the limit may end it before the job is done), not every wake
    last: dict[str, Any] = {}

    def results() -> None:
        result["reached_tick"] = {str(k): v for k, v in sorted(reached.items())}
        result["peak_motor_rpm"] = list(peak_rpm)
        result["end_measured_deg"] = [math.degrees(q) for q in last["q"]]
        result["status"] = {str(k): decode_status(st)
                            for k, st in zip(numbers, last["status"], strict=True)}

    host.finalizers.append(results)
    while True:
        yield arm.period_ticks
        arm.command_model_positions(goal)
        for i, fb in enumerate(feedback):
            v = abs(fb.vel_rpm)
            if v > peak_rpm[i]:
                peak_rpm[i] = v
            if fb.status & _STATUS_POSITION_REACHED and fb.tick_b > move_tick + 2 and \
                    numbers[i] not in reached:
                reached[numbers[i]] = arm.tick
        q = arm.model_positions()
        if not last:  # the keys in the order the results had when made every wake
            for k in ("reached_tick", "peak_motor_rpm", "end_measured_deg", "status"):
                result[k] = None
        last["q"] = q
        last["status"] = [fb.status for fb in feedback]
        if settled(q, arm.velocities(), goal, tol, speed):
            still_since = arm.tick if still_since is None else still_since
        else:
            still_since = None
        if len(reached) == n and still_since is not None and arm.tick - still_since >= hold:
            break
    results()
    result["settled_since_tick"] = still_since
    result["job_done_tick"] = arm.tick
    result["job_done"] = True
    host.end_run()  # the plant finishes this tick and ends the run
    return result


#: When the arm has settled (:func:`settled`), from the runs' data: after the
#: move the joints sit in a limit cycle of at most one speed quantum of the
#: firmware (7.5 rpm at the motor: 0.012 rad/s at J4/J5's 71:1) and within
#: 0.04 deg of the goal; 0.1 deg, 0.025 rad/s (twice the quantum) held for
#: 0.1 s (10 host periods, longer than the cycle) separate that from the move
#: (90 deg at up to 5.9 rad/s) with margin. Host options of the same names
#: override them.
SETTLE = {"settle_tol_deg": 0.1, "settle_speed_rad_s": 0.025, "settle_hold_s": 0.1}

#: the host options each script reads (``host.options``; the kind refuses others)
PTP_OPTIONS = frozenset({"start_deg", "goal_deg", "mode", "vmax_rpm", "accel_rpm_s", "settle_s",
                         "initialise", "calib_joint_rpm", "encoder", "safe_state",
                         "host_heartbeat_ms", "ap", *SETTLE})
CALIBRATE_OPTIONS = frozenset({"initialise", "calib_joint_rpm", "calib_timeout_s",
                               "host_heartbeat_ms"})


def settled(q: Sequence[float], qd: Sequence[float], goal: Sequence[float],
            tol_rad: float, speed_rad_s: float) -> bool:
    """Every joint within ``tol_rad`` of its goal and slower than ``speed_rad_s``
    (the measured angles and rates of the cyclic feedback)."""
    return all(abs(a - g) <= tol_rad for a, g in zip(q, goal, strict=True)) and \
        all(abs(w) <= speed_rad_s for w in qd)


def ap_option(ap: Any, n: int) -> list[tuple[int, list[int]]]:
    """Host option ``ap``: ``{"130" = 300}`` (every joint) or ``{"130" = [a, b, c, d, e]}``
    (one value per joint), set after AP 4/11/91 (a sweep's gains): (AP, values) sorted.

    :raises HilError: not a table of AP numbers to integers.
    """
    if not isinstance(ap, dict):
        raise HilError(f"host option ap: want a table AP number -> value, got {ap!r}")
    out = []
    for k, v in ap.items():
        if not str(k).isdigit() or not 0 <= int(k) <= 255:
            raise HilError(f"host option ap: {k!r} is not an AP number (0..255)")
        vals = v if isinstance(v, list) else [v] * n
        if len(vals) != n or not all(isinstance(x, int) and not isinstance(x, bool)
                                     for x in vals):
            raise HilError(f"host option ap.{k}: want an integer or {n} integers, got {v!r}")
        out.append((int(k), list(vals)))
    return sorted(out)


#: host option ``safe_state`` -> AP 91
SAFE_STATE_NAMES = {m.name.lower(): int(m) for m in SafeState}


def safe_state_option(opts: dict) -> int:
    """AP 91 of host option ``safe_state`` (``off``, ``brake``, ``hold``).

    :raises HilError: on another value.
    """
    v = opts["safe_state"]
    if v not in SAFE_STATE_NAMES:
        raise HilError(f"host option safe_state: want one of {', '.join(SAFE_STATE_NAMES)}, "
                       f"got {v!r}")
    return SAFE_STATE_NAMES[v]


def script_calibrate(host: Any) -> Generator[int, None, dict]:
    """``youbot-calibrate`` (:func:`calibrate`) with the host heartbeat."""
    hb = host_heartbeat_ms(host.options)
    return (yield from with_host_heartbeat(host, calibrate(host, hb), hb))


def calibrate(host: Any, heartbeat_ms: int = 0) -> Generator[int, None, dict]:
    """Host script ``youbot-calibrate``: firmware versions, the host-heartbeat
    consumer (GP 221, when ``heartbeat_ms``), the initialisation and calibration
    sequences (soft limits off, re-zero, soft limits on in the new frame), the
    calibrated flags; then the job is done and the run ends (``host.end_run()``)."""
    o = host.options
    arm = YouBotArm.attach(host)
    result: dict[str, Any] = host.result
    result["firmware"] = yield from arm.firmware_versions()
    result["timeout_clears"] = arm.timeout_clears
    if heartbeat_ms:
        yield from arm.enable_host_heartbeat(heartbeat_ms)
    result["host_heartbeat_ms"] = heartbeat_ms
    if o.get("initialise", True):
        yield from arm.initialise()
        result["initialised_tick"] = arm.tick
    yield from arm.calibrate(float(o.get("calib_joint_rpm", 1.0)),
                             float(o.get("calib_timeout_s", 60.0)))
    result["calibrated_tick"] = arm.tick
    result["positions_after_calibration_rad"] = arm.positions()
    result["soft_limits_ticks"] = {str(k): list(v) for k, v in sorted(arm.soft_limits.items())}
    flags = yield from arm.tmcl_many((j.number, Cmd.GGP, 16, 0, 2) for j in arm.joints)
    result["calibrated_flag"] = [r.value for r in flags]
    result["job_done_tick"] = arm.tick
    host.end_run()  # calibrated and the flags read back: the job is done
    return result


def script_idle(host: Any) -> Generator[int, None, dict]:
    """Host script ``idle``: registers and sleeps (a participant with no work)."""
    yield 0xFFFF
    return {}



