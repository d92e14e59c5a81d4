"""Host driver for the youBot arm's joint controllers over CAN, like the
youBot driver (``youbot/youbot_driver``) does it over EtherCAT.

Units and frames (``docs/youbot.md``; the TMCL and youBot sources in ``docs/references.md``):

* joint angles in rad, rates in rad/s, currents in A on the host side;
  encoder ticks (4000 per motor revolution), motor rpm and mA on the wire;
  gear ratios 156/156/100/71/71 and the inverse directions of joints 1, 2, 4, 5;
* the *driver frame* of a joint is the youBot driver's: 0 rad at the
  calibration stop, the range given by the tick limits of
  ``youbot-manipulator.cfg``; the *model frame* is the paper's Table 2
  (``model = stop_model_rad + driver``);
* TMCL over CAN (request id = module id, reply id 0x40 + n, 7 data bytes) for
  parameters and commands; cyclic ``PD_IN``/``PD_OUT_A``/``PD_OUT_B`` frames
  for set-points and feedback;
* joint limits are enforced here, on the host, as the real board does not.

The arm object is driven by ticks: every operation that waits is a generator
(``reply = yield from arm.get_ap(1, 1)``) that yields the number of ticks it
wants to sleep; :class:`hil_bridge.lockstep.LockstepClient` (or a wall-clock
loop) resumes it with the frames received meanwhile fed to :meth:`YouBotArm.feed`.
"""

from __future__ import annotations

import enum
import functools
import math
from collections.abc import Callable, Generator, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import can

from hil_bridge import proto
from hil_bridge.errors import ConfigError, HilError, RunError

# --------------------------------------------------------------------------- joints

TICKS_PER_REV = 4000
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class JointSpec:
    """Static data of one youBot joint ([youbot_driver] youbot-manipulator.cfg).

    :ivar number: joint number 1..5 (module id and TMCL address).
    :ivar gear_ratio: motor revolutions per joint revolution.
    :ivar inverse: the youBot driver's ``InverseMovementDirection``.
    :ivar tick_min: lower encoder limit in the driver frame (ticks).
    :ivar tick_max: upper encoder limit in the driver frame (ticks).
    :ivar kt_nm_per_a: motor torque constant.
    :ivar max_current_a: factory AP 6.
    :ivar calib_current_a: calibration stop-detection current.
    :ivar stop_model_rad: model-frame angle of the calibration stop.
    """

    number: int
    gear_ratio: float
    inverse: bool
    tick_min: int
    tick_max: int
    kt_nm_per_a: float
    max_current_a: float
    calib_current_a: float
    stop_model_rad: float

    @property
    def sign(self) -> int:
        """-1 for an inverse joint, else +1."""
        return -1 if self.inverse else 1

    @functools.cached_property
    def ticks_per_rad(self) -> float:
        """Encoder ticks per joint radian (unsigned)."""
        return TICKS_PER_REV * self.gear_ratio / TWO_PI

    @property
    def calib_direction(self) -> int:
        """Direction (driver frame) in which calibration drives: towards the stop at 0."""
        return 1 if self.limits_rad[0] < 0 else -1

    @functools.cached_property
    def limits_rad(self) -> tuple[float, float]:
        """(lower, upper) driver-frame angle limits from the tick limits."""
        a = ticks_to_rad(self, self.tick_min)
        b = ticks_to_rad(self, self.tick_max)
        return (min(a, b), max(a, b))

    @property
    def model_limits_rad(self) -> tuple[float, float]:
        """(lower, upper) limits in the model frame."""
        lo, hi = self.limits_rad
        return (self.stop_model_rad + lo, self.stop_model_rad + hi)


def _deg(x: float) -> float:
    return math.radians(x)


#: The five arm joints: ratios, directions, limits, calibration [D5][A1];
#: the stops in the model frame from the youBot paper's Table 2 (as in
#: ``plant/params/youbot_arm.params``; :func:`joints_from_params` reads them).
YOUBOT_JOINTS: tuple[JointSpec, ...] = (
    JointSpec(1, 156.0, True, -580000, -1000, 0.0335, 5.768, 2.0, _deg(-169.0)),
    JointSpec(2, 156.0, True, -260000, -1000, 0.0335, 5.768, 0.5, _deg(-65.0)),
    JointSpec(3, 100.0, False, -320000, -1000, 0.0335, 3.899, 1.0, _deg(146.0)),
    JointSpec(4, 71.0, True, -155000, -1000, 0.051, 2.746, 0.5, _deg(-102.5)),
    JointSpec(5, 71.0, True, -255000, -5000, 0.049, 1.75, 0.5, _deg(-165.0)),
)


def joints_from_params(path: str) -> tuple[JointSpec, ...]:
    """The joints with ratio, Kt, direction and the calibration stop (``lo``
    for a joint calibrating downwards, ``hi`` upwards) from a plant parameter file."""
    from dataclasses import replace

    from hil_bridge.params import load as load_params

    pf = load_params(path)
    out = []
    for j in YOUBOT_JOINTS:
        sec = f"joint{j.number}"
        ratio = pf.get(sec, "gear_ratio", "-")
        inverse = pf.get(sec, "direction", "-") < 0
        kt = pf.get(sec, "kt", "N*m/A")
        stop_key = "lo" if j.calib_direction < 0 else "hi"
        stop = math.radians(pf.get(sec, stop_key, "deg"))
        out.append(replace(j, gear_ratio=ratio, inverse=inverse, kt_nm_per_a=kt,
                           stop_model_rad=stop))
    return tuple(out)


def rad_to_ticks(j: JointSpec, rad: float) -> int:
    """Driver-frame joint angle -> encoder ticks (rounded)."""
    return int(round(j.sign * rad * j.ticks_per_rad))


def ticks_to_rad(j: JointSpec, ticks: int) -> float:
    """Encoder ticks -> driver-frame joint angle."""
    return j.sign * ticks / j.ticks_per_rad


def rads_to_rpm(j: JointSpec, rad_s: float) -> int:
    """Joint rate -> motor rpm (signed, rounded): rpm = w*60/(2*pi*g), g = 1/ratio."""
    return int(round(j.sign * rad_s * 60.0 * j.gear_ratio / TWO_PI))


def rpm_to_rads(j: JointSpec, rpm: float) -> float:
    """Motor rpm -> joint rate."""
    return j.sign * rpm * TWO_PI / (60.0 * j.gear_ratio)


def amps_to_ma(j: JointSpec, amps: float) -> int:
    """Joint-side current (positive drives positive joint torque) -> motor mA."""
    return int(round(j.sign * amps * 1000.0))


def ma_to_amps(j: JointSpec, ma: float) -> float:
    """Motor mA -> joint-side current."""
    return j.sign * ma / 1000.0


def current_to_torque(j: JointSpec, amps: float) -> float:
    """Joint torque of a joint-side current: I * Kt * ratio (no efficiency)."""
    return amps * j.kt_nm_per_a * j.gear_ratio


def model_to_driver(j: JointSpec, model_rad: float) -> float:
    """Model-frame (Table 2) angle -> driver-frame angle."""
    return model_rad - j.stop_model_rad


def driver_to_model(j: JointSpec, driver_rad: float) -> float:
    """Driver-frame angle -> model-frame (Table 2) angle."""
    return driver_rad + j.stop_model_rad


class JointLimitError(HilError):
    """A command would move a joint outside its range (refused on the host)."""

    exit_code = 2


def check_limit(j: JointSpec, driver_rad: float) -> None:
    """Refuse a driver-frame target outside the joint's tick limits.

    :raises JointLimitError: naming the joint, the target and the range.
    """
    lo, hi = j.limits_rad
    if not (lo <= driver_rad <= hi) or math.isnan(driver_rad):
        raise JointLimitError(
            f"joint {j.number}: target {driver_rad:.4f} rad outside [{lo:.4f}, {hi:.4f}] rad"
        )


# --------------------------------------------------------------------------- status flags


class Status(enum.IntFlag):
    """Status flag bits (AP 156 and ``PD_OUT_B.status_flags``) [M1][Y1]."""

    OVER_CURRENT = 1 << 0
    UNDER_VOLTAGE = 1 << 1
    OVER_VOLTAGE = 1 << 2
    OVER_TEMPERATURE = 1 << 3
    MOTOR_HALTED = 1 << 4
    HALL_SENSOR_ERROR = 1 << 5
    ENCODER_ERROR = 1 << 6
    SINE_INIT_ERROR = 1 << 7
    PWM_MODE = 1 << 8
    VELOCITY_MODE = 1 << 9
    POSITION_MODE = 1 << 10
    TORQUE_MODE = 1 << 11
    EMERGENCY_STOP = 1 << 12
    FREERUNNING = 1 << 13
    POSITION_REACHED = 1 << 14
    INITIALIZED = 1 << 15
    TIMEOUT = 1 << 16
    I2T_EXCEEDED = 1 << 17


#: Flags that mean something is wrong (the youBot driver logs these as errors).
ERROR_FLAGS = (
    Status.OVER_CURRENT
    | Status.UNDER_VOLTAGE
    | Status.OVER_VOLTAGE
    | Status.OVER_TEMPERATURE
    | Status.HALL_SENSOR_ERROR
    | Status.ENCODER_ERROR
    | Status.SINE_INIT_ERROR
    | Status.EMERGENCY_STOP
    | Status.TIMEOUT
    | Status.I2T_EXCEEDED
)


#: bit -> name of every :class:`Status` flag (built once: iterating an enum is slow)
_STATUS_NAMES: dict[int, str] = {int(m): m.name.lower() for m in Status if m.name}
#: flags -> decoded names (a run sees a handful of distinct values, the host asks every period)
_STATUS_CACHE: dict[int, tuple[str, ...]] = {}
_STATUS_POSITION_REACHED = int(Status.POSITION_REACHED)
_STATUS_TIMEOUT = int(Status.TIMEOUT)
_STATUS_INITIALIZED = int(Status.INITIALIZED)
_ERROR_FLAGS = int(ERROR_FLAGS)


def decode_status(flags: int) -> list[str]:
    """Names of the set status bits, lowest bit first (unknown bits as ``bitN``)."""
    flags = int(flags) & 0xFFFFFFFF
    names = _STATUS_CACHE.get(flags)
    if names is None:
        names = tuple(_STATUS_NAMES.get(1 << bit, f"bit{bit}")
                      for bit in range(32) if flags & (1 << bit))
        if len(_STATUS_CACHE) < 4096:
            _STATUS_CACHE[flags] = names
    return list(names)


def status_errors(flags: int) -> list[str]:
    """Names of the set error bits only."""
    return decode_status(flags & _ERROR_FLAGS)


# --------------------------------------------------------------------------- TMCL


class Cmd(enum.IntEnum):
    """TMCL command numbers [D1][T1]."""

    ROR = 1
    ROL = 2
    MST = 3
    MVP = 4
    SAP = 5
    GAP = 6
    STAP = 7
    RSAP = 8
    SGP = 9
    GGP = 10
    STGP = 11
    RSGP = 12
    GIO = 15
    FIRMWARE_VERSION = 136


class AP(enum.IntEnum):
    """Axis parameter numbers the driver uses [D3][T1]."""

    TARGET_POSITION = 0
    ACTUAL_POSITION = 1
    TARGET_VELOCITY = 2
    ACTUAL_VELOCITY = 3
    MAX_POSITIONING_VELOCITY = 4
    MAX_CURRENT = 6
    MAX_VELOCITY_TO_SET_POSITION = 7
    POSITION_REACHED_DISTANCE = 10
    ACCELERATION = 11
    RAMP_VELOCITY = 13
    SOFT_LIMIT_ENABLE = 60
    SOFT_LIMIT_MIN = 61
    SOFT_LIMIT_MAX = 62
    COMMAND_TIMEOUT = 90
    SAFE_STATE = 91  # ours (docs/joint_ctrl.md "Safe state"): :class:`SafeState`
    POSITION_P = 130
    RAMP_ENABLE = 146
    ACTUAL_CURRENT = 150
    SUPPLY_VOLTAGE = 151
    TARGET_CURRENT = 155
    STATUS_FLAGS = 156
    CLEAR_TIMEOUT = 158


class SafeState(enum.IntEnum):
    """AP 91, the joint's safe state after a safety stop (ours; jc.h ``JC_SAFE_*``):
    bridge off (the real board), windings shorted, or hold the position (factory;
    after a sensor fault the hold falls back to the brake)."""

    OFF = 0
    BRAKE = 1
    HOLD = 2


#: TMCL reply status codes [T1][Py].
TMCL_STATUS = {
    100: "ok",
    101: "loaded into EEPROM",
    1: "wrong checksum",
    2: "invalid command",
    3: "wrong type",
    4: "invalid value",
    5: "EEPROM locked",
    6: "command not available",
    8: "write or password protected",
}

# ids and layouts from the DBC (hil_bridge.proto): joint n's frame is the
# message ``..._Jn``, i.e. base + n
_TMCL_REQ_L = proto.layout("TMCL_REQ_J1", ("command", "type", "motor", "value"), False)
_TMCL_REPLY_L = proto.layout("TMCL_REPLY_J1")
_PD_IN_L = proto.layout("PD_IN_J1")
_PD_OUT_A_L = proto.layout("PD_OUT_A_J1")
_PD_OUT_B_L = proto.layout("PD_OUT_B_J1")
TMCL_REPLY_BASE = _TMCL_REPLY_L.frame_id - 1
PD_IN_BASE = _PD_IN_L.frame_id - 1
PD_OUT_A_BASE = _PD_OUT_A_L.frame_id - 1
PD_OUT_B_BASE = _PD_OUT_B_L.frame_id - 1
HEARTBEAT_BASE = proto.frame_id("HEARTBEAT_J1") - 1
HOST_HEARTBEAT_ID = proto.frame_id("HEARTBEAT_HOST")
#: NMT state "operational" in a heartbeat frame (CiA 301)
NMT_OPERATIONAL = 5
#: global parameter (bank 0): the firmware's host-heartbeat consumer period, ms (0 off)
GP_HOST_HEARTBEAT_MS = 221
#: the host heartbeat period when the scenario gives none (``host_heartbeat_ms``)
DEFAULT_HOST_HEARTBEAT_MS = 100

#: the youBot's TMCL request: command, type, motor, value (7 bytes; PyTrinamic's
#: form adds the DBC's checksum byte, :func:`encode_tmcl`)
_TMCL_REQ = _TMCL_REQ_L.st
_TMCL_REPLY = _TMCL_REPLY_L.st
_PD_IN = _PD_IN_L.st
_PD_OUT_A = _PD_OUT_A_L.st
_PD_OUT_B = _PD_OUT_B_L.st


class TmclError(RunError):
    """A TMCL reply with an error status (or none in time)."""


@dataclass(frozen=True)
class TmclReply:
    """One decoded TMCL reply frame."""

    module: int
    address: int
    status: int
    command: int
    value: int

    @property
    def ok(self) -> bool:
        """True for status 100 or 101."""
        return self.status in (100, 101)


def encode_tmcl(
    module_id: int, command: int, type_: int, value: int, motor: int = 0, checksum: bool = False
) -> can.Message:
    """A TMCL request frame (7 bytes; 8 with PyTrinamic's checksum byte).

    :raises ConfigError: on a field out of range.
    """
    if not 0 <= module_id <= 0x7FF:
        raise ConfigError(f"TMCL module id {module_id} outside 0..0x7FF")
    if not -(2**31) <= value < 2**31:
        raise ConfigError(f"TMCL value {value} outside int32")
    data = bytearray(_TMCL_REQ.pack(command & 0xFF, type_ & 0xFF, motor & 0xFF, value))
    if checksum:
        data.append((module_id + sum(data)) & 0xFF)
    return can.Message(arbitration_id=module_id, data=data, is_extended_id=False)


def decode_tmcl_reply(msg: can.Message) -> TmclReply | None:
    """Decode a TMCL reply (ids 0x41..0x45 by default); None if it is none."""
    if msg.is_extended_id or len(msg.data) < _TMCL_REPLY.size:
        return None
    addr, status, command, value = _TMCL_REPLY.unpack_from(bytes(msg.data), 0)
    return TmclReply(msg.arbitration_id - TMCL_REPLY_BASE, addr, status, command, value)


def encode_pd_in(joint: int, setpoint: int, mode: int) -> can.Message:
    """Cyclic set-point frame ``PD_IN_Jn``: int32 value + uint8 mode."""
    return can.Message(
        arbitration_id=PD_IN_BASE + joint,
        data=_PD_IN.pack(int(setpoint), int(mode)),
        is_extended_id=False,
    )


class PdMode(enum.IntEnum):
    """Process-data modes [D2][M1]."""

    STOP = 0
    POSITION = 1
    VELOCITY = 2
    NO_ACTION = 3
    SET_REFERENCE = 4
    PWM = 5
    CURRENT = 6
    INITIALIZE = 7


@dataclass
class JointFeedback:
    """Latest cyclic feedback of one joint (raw wire units) and when it came."""

    pos_ticks: int = 0
    vel_rpm: int = 0
    current_ma: int = 0
    status: int = 0
    pwm: int = 0
    tick_a: int = -1
    tick_b: int = -1


# --------------------------------------------------------------------------- the arm

Wait = Generator[int, None, object]


@dataclass
class _Pending:
    command: int
    sent_tick: int
    reply: TmclReply | None = None
    #: sent without waiting (SAP 158 from :meth:`YouBotArm.cyclic`): nobody pops it
    background: bool = False


def encode_host_heartbeat(state: int = NMT_OPERATIONAL) -> can.Message:
    """The host's heartbeat ``HEARTBEAT_HOST`` (0x77F, one byte: NMT state)."""
    return can.Message(arbitration_id=HOST_HEARTBEAT_ID, data=bytes([state & 0x7F]),
                       is_extended_id=False)


@dataclass
class YouBotArm:
    """The host side of the arm: TMCL client, cyclic frames, conversions, limits.

    :param send: callable that queues one :class:`can.Message` for the bus.
    :param joints: joint data (default the five youBot joints).
    :param period_ticks: ticks to sleep while waiting (the host period).
    :param tick_s: duration of one tick (1 ms for the arm).
    :param reply_timeout_ticks: a TMCL reply not seen after this many ticks fails.
    """

    send: Callable[[can.Message], None]
    joints: Sequence[JointSpec] = YOUBOT_JOINTS
    period_ticks: int = 1
    tick_s: float = 0.001
    reply_timeout_ticks: int = 200
    tick: int = 0
    feedback: dict[int, JointFeedback] = field(default_factory=dict)
    _pending: dict[int, _Pending] = field(default_factory=dict)
    enforce_limits: bool = True
    #: raw encoder ticks of driver angle 0 per joint (0 after calibration)
    tick_offset: dict[int, int] = field(default_factory=dict)
    #: clear a command timeout (status bit 16) seen while commanding (SAP 158)
    clear_timeouts: bool = True
    #: at most one SAP 158 per joint in this many ticks (AP 90's factory 100 ms)
    timeout_clear_holdoff_ticks: int = 100
    #: (tick, joint) of every SAP 158 sent by :meth:`cyclic`
    timeout_clears: list[tuple[int, int]] = field(default_factory=list)
    #: soft limits (AP 60-62) last set on the firmware: joint -> (min, max) raw ticks
    soft_limits: dict[int, tuple[int, int]] = field(default_factory=dict)
    #: queue ``(id, extended, data)`` without a Message (the lockstep host's
    #: ``send_raw``): the cyclic frames go through it when set
    send_raw: Callable[[int, bool, bytes], None] | None = None

    def __post_init__(self) -> None:
        self._by_number = {j.number: j for j in self.joints}
        for j in self.joints:
            self.feedback.setdefault(j.number, JointFeedback())
            self.tick_offset.setdefault(j.number, 0)
        #: per joint what the conversions read (the host's per-wake path, the same
        #: arithmetic in the same order as rad_to_ticks, ticks_to_rad, model_to_driver)
        self._conv = [(j, j.number, j.stop_model_rad, *j.limits_rad, j.sign, j.ticks_per_rad)
                      for j in self.joints]
        #: the cyclic feedback ids -> (joint number, 0 = PD_OUT_A / 1 = PD_OUT_B)
        self._pd_ids = {**{PD_OUT_A_BASE + n: (n, 0) for n in self.feedback},
                        **{PD_OUT_B_BASE + n: (n, 1) for n in self.feedback}}

    @classmethod
    def attach(cls, host: Any, **kw: Any) -> YouBotArm:
        """An arm on a :class:`hil_bridge.lockstep.Host`: frames fed, tick kept."""
        arm = cls(send=host.send, period_ticks=host.period_ticks, tick_s=host.tick_s,
                  send_raw=getattr(host, "send_raw", None), **kw)
        host.raw_handlers.append(arm.feed_raw)
        host.tick_hooks.append(arm._set_tick)
        return arm

    def _set_tick(self, tick: int) -> None:
        self.tick = tick

    def assume_absolute_encoder(self) -> None:
        """Use the plant's absolute encoder (raw ticks 0 at model angle 0) instead
        of calibrating: driver angle 0 is then the stop, ``rad_to_ticks(stop)``."""
        for j in self.joints:
            self.tick_offset[j.number] = rad_to_ticks(j, j.stop_model_rad)

    def to_raw(self, j: JointSpec, driver_rad: float) -> int:
        """Driver-frame angle -> raw encoder ticks of the firmware."""
        return rad_to_ticks(j, driver_rad) + self.tick_offset[j.number]

    def from_raw(self, j: JointSpec, ticks: int) -> float:
        """Raw encoder ticks -> driver-frame angle."""
        return ticks_to_rad(j, ticks - self.tick_offset[j.number])

    # ---- frames in

    def joint(self, number: int) -> JointSpec:
        """The :class:`JointSpec` of joint ``number``."""
        try:
            return self._by_number[number]
        except KeyError:
            raise HilError(f"no joint {number} (have {sorted(self._by_number)})") from None

    def feed(self, msg: can.Message) -> None:
        """Take one received frame (TMCL reply or cyclic feedback)."""
        self.feed_raw(msg.arbitration_id, msg.is_extended_id, bytes(msg.data))

    def feed_raw(self, aid: int, ext: bool, data: bytes) -> None:
        """:meth:`feed` without a :class:`can.Message`."""
        if ext:
            return
        pd = self._pd_ids.get(aid)  # the cyclic feedback first, by one dict lookup
        if pd is not None:
            fb = self.feedback.get(pd[0])
            if fb is not None:
                if pd[1] == 0 and len(data) >= _PD_OUT_A.size:
                    fb.pos_ticks, fb.vel_rpm = _PD_OUT_A.unpack_from(data, 0)
                    fb.tick_a = self.tick
                    return
                if pd[1] == 1 and len(data) >= _PD_OUT_B.size:
                    fb.current_ma, fb.status, fb.pwm = _PD_OUT_B.unpack_from(data, 0)
                    fb.tick_b = self.tick
                    return
        n = aid - PD_OUT_A_BASE
        if n in self.feedback and len(data) >= _PD_OUT_A.size:
            fb = self.feedback[n]
            fb.pos_ticks, fb.vel_rpm = _PD_OUT_A.unpack_from(data, 0)
            fb.tick_a = self.tick
            return
        n = aid - PD_OUT_B_BASE
        if n in self.feedback and len(data) >= _PD_OUT_B.size:
            fb = self.feedback[n]
            fb.current_ma, fb.status, fb.pwm = _PD_OUT_B.unpack_from(data, 0)
            fb.tick_b = self.tick
            return
        n = aid - TMCL_REPLY_BASE
        p = self._pending.get(n)
        if p is not None and p.reply is None and len(data) >= _TMCL_REPLY.size:
            addr, status, command, value = _TMCL_REPLY.unpack_from(data, 0)
            if command == p.command:
                p.reply = TmclReply(n, addr, status, command, value)

    # ---- TMCL

    def tmcl_many(
        self, requests: Iterable[tuple[int, ...]], check: bool = True
    ) -> Generator[int, None, list[TmclReply]]:
        """Send TMCL requests to distinct joints at once and wait for all replies.

        :param requests: ``(joint, command, type, value[, motor_or_bank])`` each.
        :param check: raise :class:`TmclError` on an error status.
        :returns: the replies in request order.
        """
        reqs = [tuple(r) + (0,) * (5 - len(r)) for r in requests]
        joints = [r[0] for r in reqs]
        if len(set(joints)) != len(joints):
            raise HilError("one outstanding TMCL command per module: joints repeat")
        # a background SAP 158 still in flight on one of them: its reply first
        while any(self._background_busy(j) for j in joints):
            yield self.period_ticks
        for j in joints:
            p = self._pending.get(j)
            if p is not None and p.background:
                del self._pending[j]
        for joint, cmd, type_, value, motor in reqs:
            self.joint(joint)
            self._pending[joint] = _Pending(int(cmd), self.tick)
            self.send(encode_tmcl(joint, int(cmd), int(type_), int(value), int(motor)))
        waited = 0
        while any(self._pending[j].reply is None for j in joints):
            if waited >= self.reply_timeout_ticks:
                late = [j for j in joints if self._pending[j].reply is None]
                raise TmclError(
                    f"no TMCL reply from joint {late[0]} within {self.reply_timeout_ticks}"
                    f" ticks (command {reqs[joints.index(late[0])][1]}, tick {self.tick})"
                )
            yield self.period_ticks
            waited += self.period_ticks
        replies = [self._pending.pop(j).reply for j in joints]
        out: list[TmclReply] = [r for r in replies if r is not None]
        if check:
            for (joint, cmd, type_, value, _m), r in zip(reqs, out, strict=True):
                if not r.ok:
                    raise TmclError(
                        f"joint {joint}: TMCL command {cmd} type {type_} value {value}:"
                        f" status {r.status} ({TMCL_STATUS.get(r.status, 'unknown')})"
                    )
        return out

    def tmcl(
        self, joint: int, cmd: int, type_: int, value: int = 0, check: bool = True
    ) -> Generator[int, None, TmclReply]:
        """One TMCL request and its reply."""
        (r,) = yield from self.tmcl_many([(joint, cmd, type_, value)], check)
        return r

    def set_ap(self, joint: int, ap: int, value: int) -> Generator[int, None, TmclReply]:
        """SAP: set an axis parameter (wire units)."""
        return (yield from self.tmcl(joint, Cmd.SAP, ap, value))

    def get_ap(self, joint: int, ap: int) -> Generator[int, None, int]:
        """GAP: read an axis parameter (wire units)."""
        r = yield from self.tmcl(joint, Cmd.GAP, ap, 0)
        return r.value

    def set_ap_all(self, ap: int, values: Sequence[int]) -> Generator[int, None, None]:
        """SAP the same parameter on every joint at once (one value per joint)."""
        yield from self.tmcl_many(
            (j.number, Cmd.SAP, ap, v) for j, v in zip(self.joints, values, strict=True)
        )

    def get_ap_all(self, ap: int) -> Generator[int, None, list[int]]:
        """GAP the same parameter on every joint at once."""
        rs = yield from self.tmcl_many((j.number, Cmd.GAP, ap, 0) for j in self.joints)
        return [r.value for r in rs]

    def firmware_versions(self) -> Generator[int, None, list[str]]:
        """Command 136 type 1 on every joint: ``"<type>V<version>"`` strings."""
        rs = yield from self.tmcl_many((j.number, Cmd.FIRMWARE_VERSION, 1, 0) for j in self.joints)
        # binary form [T1]: module type << 16 | major << 8 | minor (2.00 -> 0x0200)
        return [f"{(r.value >> 16) & 0xFFFF}V{(r.value >> 8) & 0xFF}{r.value & 0xFF:02d}"
                for r in rs]

    # ---- firmware safety: soft limits, host heartbeat

    def soft_limit_window(self, j: JointSpec) -> tuple[int, int]:
        """AP 61/62 of a joint: its driver tick limits in the firmware's present
        encoder frame (raw ticks = driver ticks + :attr:`tick_offset`)."""
        a = j.tick_min + self.tick_offset[j.number]
        b = j.tick_max + self.tick_offset[j.number]
        return (min(a, b), max(a, b))

    def set_soft_limits(self) -> Generator[int, None, None]:
        """Hand the joint limits to the firmware: SAP 61 = min, SAP 62 = max
        (:meth:`soft_limit_window`), then SAP 60 = 1 (the firmware refuses
        targets outside and stops a joint at them; SAP 1 is refused meanwhile)."""
        if self.soft_limits:  # a window of ours is on: off first, the new one may not overlap
            yield from self.disable_soft_limits()
        wins = {j.number: self.soft_limit_window(j) for j in self.joints}
        yield from self.tmcl_many((n, Cmd.SAP, AP.SOFT_LIMIT_MIN, w[0]) for n, w in wins.items())
        yield from self.tmcl_many((n, Cmd.SAP, AP.SOFT_LIMIT_MAX, w[1]) for n, w in wins.items())
        yield from self.tmcl_many((n, Cmd.SAP, AP.SOFT_LIMIT_ENABLE, 1) for n in wins)
        self.soft_limits = wins

    def disable_soft_limits(self) -> Generator[int, None, None]:
        """SAP 60 = 0 on every joint (before re-zeroing the encoder)."""
        yield from self.tmcl_many((j.number, Cmd.SAP, AP.SOFT_LIMIT_ENABLE, 0) for j in self.joints)
        self.soft_limits = {}

    def enable_host_heartbeat(self, period_ms: int) -> Generator[int, None, None]:
        """Arm the firmware's host-heartbeat consumer (SGP 221 = ``period_ms``, bank 0;
        0 turns it off): without a 0x77F for 1.5 x period a joint takes its safe
        state (AP 91) and flags bits 16 and 18. The host must be producing already
        (:func:`with_host_heartbeat`): the consumer counts from the SGP."""
        yield from self.tmcl_many(
            (j.number, Cmd.SGP, GP_HOST_HEARTBEAT_MS, int(period_ms), 0) for j in self.joints)

    # ---- cyclic set-points

    def cyclic(self, mode: int, setpoints: Sequence[int]) -> None:
        """Send one ``PD_IN`` per joint (wire units); it also keeps AP 90 from timing out.

        A joint reporting a command timeout (bit 16: AP 90 or the host heartbeat)
        while the host commands it gets SAP 158, as the youBot driver clears it
        (``ClearMotorControllerTimeoutFlag``): the flag is sticky and, while set,
        the firmware would not stop the joint on a second command loss.
        """
        raw = self.send_raw
        if raw is None:
            for j, sp in zip(self.joints, setpoints, strict=True):
                self.send(encode_pd_in(j.number, sp, mode))
        else:  # encode_pd_in's bytes, no Message
            m = int(mode)
            pack = _PD_IN.pack
            for j, sp in zip(self.joints, setpoints, strict=True):
                raw(PD_IN_BASE + j.number, False, pack(int(sp), m))
        if self.clear_timeouts:
            self._clear_seen_timeouts()

    def _background_busy(self, joint: int) -> bool:
        p = self._pending.get(joint)
        return (p is not None and p.background and p.reply is None
                and self.tick - p.sent_tick < self.reply_timeout_ticks)

    def _clear_seen_timeouts(self) -> None:
        """SAP 158 (fire and forget) to each joint whose last status has bit 16,
        unless a TMCL request is outstanding there or one was sent within
        :attr:`timeout_clear_holdoff_ticks`; the feedback must be newer than it."""
        last = {n: t for t, n in self.timeout_clears}
        for j in self.joints:
            n = j.number
            fb = self.feedback[n]
            if not fb.status & _STATUS_TIMEOUT or fb.tick_b < 0:
                continue
            p = self._pending.get(n)
            if p is not None and (not p.background or self._background_busy(n)):
                continue
            t_last = last.get(n)
            if t_last is not None and (self.tick - t_last < self.timeout_clear_holdoff_ticks
                                       or fb.tick_b <= t_last):
                continue
            self._pending[n] = _Pending(int(Cmd.SAP), self.tick, background=True)
            self.send(encode_tmcl(n, int(Cmd.SAP), int(AP.CLEAR_TIMEOUT), 1))
            self.timeout_clears.append((self.tick, n))

    def command_positions(self, driver_rad: Sequence[float]) -> None:
        """Position set-points (driver frame, rad) for all joints, limit-checked first."""
        if self.enforce_limits:
            for j, q in zip(self.joints, driver_rad, strict=True):
                check_limit(j, q)
        self.cyclic(
            PdMode.POSITION,
            [self.to_raw(j, q) for j, q in zip(self.joints, driver_rad, strict=True)],
        )

    def command_model_positions(self, model_rad: Sequence[float]) -> None:
        """Position set-points in the model frame (Table 2), limit-checked (what
        :meth:`command_positions` of :func:`model_to_driver` does, inlined)."""
        conv = self._conv
        if len(model_rad) != len(conv):
            raise ValueError("one set-point per joint")
        driver = [q - c[2] for c, q in zip(conv, model_rad, strict=True)]
        if self.enforce_limits:
            for c, q in zip(conv, driver, strict=True):
                if not (c[3] <= q <= c[4]) or q != q:  # NaN
                    check_limit(c[0], q)
        off = self.tick_offset
        self.cyclic(PdMode.POSITION, [int(round(c[5] * q * c[6])) + off[c[1]]
                                      for c, q in zip(conv, driver, strict=True)])

    def model_positions(self) -> list[float]:
        """Last reported angles in the model frame."""
        off, fb = self.tick_offset, self.feedback
        return [c[5] * (fb[c[1]].pos_ticks - off[c[1]]) / c[6] + c[2] for c in self._conv]

    def command_velocities(self, rad_s: Sequence[float]) -> None:
        """Velocity set-points (rad/s) for all joints; a joint at a limit moving out is stopped."""
        sps = []
        for j, w in zip(self.joints, rad_s, strict=True):
            q = self.position(j.number)
            lo, hi = j.limits_rad
            if self.enforce_limits and ((q <= lo and w < 0) or (q >= hi and w > 0)):
                w = 0.0
            sps.append(rads_to_rpm(j, w))
        self.cyclic(PdMode.VELOCITY, sps)

    def command_currents(self, amps: Sequence[float]) -> None:
        """Current set-points (A, joint side) for all joints, clipped to AP 6 factory limits."""
        sps = []
        for j, a in zip(self.joints, amps, strict=True):
            a = max(-j.max_current_a, min(j.max_current_a, a))
            sps.append(amps_to_ma(j, a))
        self.cyclic(PdMode.CURRENT, sps)

    # ---- feedback in SI

    def position(self, joint: int) -> float:
        """Last reported driver-frame angle of a joint (rad)."""
        return self.from_raw(self.joint(joint), self.feedback[joint].pos_ticks)

    def positions(self) -> list[float]:
        """Last reported driver-frame angles (rad)."""
        return [self.position(j.number) for j in self.joints]

    def velocities(self) -> list[float]:
        """Last reported joint rates (rad/s)."""
        return [rpm_to_rads(j, self.feedback[j.number].vel_rpm) for j in self.joints]

    def currents(self) -> list[float]:
        """Last reported joint-side currents (A)."""
        return [ma_to_amps(j, self.feedback[j.number].current_ma) for j in self.joints]

    def status(self, joint: int) -> int:
        """Last reported status flags of a joint."""
        return self.feedback[joint].status

    # ---- sequences

    def wait_ticks(self, n: int) -> Generator[int, None, None]:
        """Sleep ``n`` ticks (in host periods), keeping nothing else alive."""
        left = n
        while left > 0:
            step = min(self.period_ticks, left)
            yield step
            left -= step

    def hold(
        self, mode: int, setpoints: Sequence[int], ticks: int
    ) -> Generator[int, None, None]:
        """Repeat one cyclic set-point every host period for ``ticks`` ticks."""
        left = ticks
        while left > 0:
            self.cyclic(mode, setpoints)
            step = min(self.period_ticks, left)
            yield step
            left -= step

    def initialise(self, timeout_s: float = 2.0) -> Generator[int, None, None]:
        """Firmware-2.0 initialisation like the youBot driver: command 100 rpm
        until every joint reports ``initialized`` (bit 15), then 0 current.

        :raises RunError: naming the joints not initialised within ``timeout_s``.
        """
        yield from self.tmcl_many((j.number, Cmd.SAP, AP.CLEAR_TIMEOUT, 1) for j in self.joints)
        done: set[int] = set()
        limit = int(round(timeout_s / self.tick_s))
        t = 0
        while len(done) < len(self.joints):
            if t > limit:
                missing = [j.number for j in self.joints if j.number not in done]
                raise RunError(f"joints {missing} not initialised within {timeout_s} s")
            self.cyclic(
                PdMode.VELOCITY,
                [0 if j.number in done else 100 for j in self.joints],
            )
            yield self.period_ticks
            t += self.period_ticks
            for j in self.joints:
                fb = self.feedback[j.number]
                if fb.tick_b >= 0 and fb.status & _STATUS_INITIALIZED:
                    done.add(j.number)
        self.cyclic(PdMode.CURRENT, [0] * len(self.joints))
        yield self.period_ticks

    def calibrate(
        self,
        joint_rpm: float = 1.0,
        timeout_s: float = 60.0,
        settle_s: float = 0.1,
        limits: bool = True,
    ) -> Generator[int, None, None]:
        """Calibration like the youBot driver: drive every joint towards its stop
        at ``joint_rpm`` (joint side) until |I| exceeds its calibration current,
        command 0 current, wait ``settle_s``, zero the encoder (SAP 1 = 0) and set
        bank-2 variable 16 ("calibrated"). The soft limits (AP 60) are off while the
        joints seek their stops and re-zero, then set in the new frame (``limits``)."""
        yield from self.disable_soft_limits()
        done: set[int] = set()
        limit = int(round(timeout_s / self.tick_s))
        t = 0
        w = joint_rpm * TWO_PI / 60.0
        while len(done) < len(self.joints):
            if t > limit:
                missing = [j.number for j in self.joints if j.number not in done]
                raise RunError(f"joints {missing} found no stop within {timeout_s} s")
            sps = []
            for j in self.joints:
                if j.number in done:
                    sps.append(0)
                else:
                    sps.append(rads_to_rpm(j, j.calib_direction * w))
            # per joint: a stopped joint holds 0 current, the others keep moving
            for j, sp in zip(self.joints, sps, strict=True):
                mode = PdMode.CURRENT if j.number in done else PdMode.VELOCITY
                self.send(encode_pd_in(j.number, sp, mode))
            yield self.period_ticks
            t += self.period_ticks
            for j in self.joints:
                fb = self.feedback[j.number]
                if fb.tick_b >= 0 and abs(fb.current_ma) > j.calib_current_a * 1000.0:
                    done.add(j.number)
        yield from self.hold(PdMode.CURRENT, [0] * len(self.joints), int(settle_s / self.tick_s))
        yield from self.tmcl_many((j.number, Cmd.SAP, AP.ACTUAL_POSITION, 0) for j in self.joints)
        yield from self.tmcl_many((j.number, Cmd.SGP, 16, 1, 2) for j in self.joints)
        for j in self.joints:
            self.tick_offset[j.number] = 0
        if limits:
            yield from self.set_soft_limits()
        # fresh feedback in the new encoder frame, still at 0 current
        yield from self.hold(PdMode.CURRENT, [0] * len(self.joints), 3 * self.period_ticks)

    def set_reference(
        self, driver_rad: Sequence[float], limits: bool = True
    ) -> Generator[int, None, None]:
        """Tell every joint where it is (SAP 1 = ticks of a known pose), instead of
        calibrating when the pose is known (the plant's initial pose); soft limits
        off before, on in the new frame after (``limits``)."""
        yield from self.disable_soft_limits()
        yield from self.tmcl_many(
            (j.number, Cmd.SAP, AP.ACTUAL_POSITION, rad_to_ticks(j, q))
            for j, q in zip(self.joints, driver_rad, strict=True)
        )
        for j in self.joints:
            self.tick_offset[j.number] = 0
        if limits:
            yield from self.set_soft_limits()
        # the next PD_OUT carries the new encoder value
        yield from self.hold(PdMode.NO_ACTION, [0] * len(self.joints), 2 * self.period_ticks)


# --------------------------------------------------------------------------- PyTrinamic


def pytrinamic_interface(bus: can.BusABC, joint: int = 1, timeout_s: float = 5.0) -> Any:
    """PyTrinamic's generic CAN TMCL interface (unmodified, from PyPI) on a
    python-can bus of ours, e.g. the run's udp_multicast monitor channel.

    ``CanTmclInterface`` is the base class of PyTrinamic's own adapters: each
    subclass only opens a bus and sets a filter, so this one hands it ours. The
    reply id of joint n is ``0x40 + n`` (PyTrinamic's host id); the filter
    keeps exactly that id (python-can's udp_multicast also receives our own
    requests).
    """
    from pytrinamic.connections.can_tmcl_interface import CanTmclInterface

    host_id = TMCL_REPLY_BASE + joint

    class HilCanTmclInterface(CanTmclInterface):
        def __init__(self) -> None:
            super().__init__(str(bus.channel_info), 1_000_000, host_id, joint, timeout_s)
            bus.set_filters([{"can_id": host_id, "can_mask": 0x7FF, "extended": False}])
            self._connection = bus

    return HilCanTmclInterface()
