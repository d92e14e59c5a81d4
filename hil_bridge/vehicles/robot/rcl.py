"""Robot Command Language files, checked on the host with the firmware's
grammar before anything is sent (``docs/robot.md``, "RCL").

One command per line, ``#`` starts a comment, blank lines are ignored, names
are case-insensitive, numbers are plain decimals:

* ``MOVE(src, dst)``: carry the load from ``src`` to ``dst``; each end is a
  slot ``cN.sK`` or a container ``cN`` (its occupied slot as a source, its
  first free slot as a destination); ``hN``, ``hN.sK`` are the helicopter's
  containers of a combined parameter file (``cell.HELI_PREFIX``);
* ``MOVETO(x, y, z, roll, pitch, yaw)``: the grip to that pose (world, m and
  degrees);
* ``HOME()``: platform to the origin, manipulator home;
* ``MOVEJ(q1, q2, q3, q4, q5, q6, px, py)``: every axis to a joint-space
  target (arm joints deg, platform axes m; a saved joint trajectory replayed,
  :mod:`hil_bridge.vehicles.robot.path`), each within its travel.

A bad line is one :class:`~hil_bridge.errors.ConfigError`
``FILE:LINE:COL: reason`` (``hil`` prints it and exits 2) before anything
runs. The host follows the load from slot to slot as the firmware does (one
load, starting where the parameter file puts it), so that every MOVE's ends
are resolved to slots: the analysis compares the load's final pose with the
last MOVE's target slot.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from hil_bridge.errors import ConfigError
from hil_bridge.paths import REPO
from hil_bridge.vehicles.robot.cell import Cell

#: The firmware's RCL limits are defined once, in its parser's header; the host
#: reads them from there rather than repeating them.
FIRMWARE_RCL_H = REPO / "firmware" / "robot_ctrl" / "rc_rcl.h"
_LIMITS = {"RC_MAX_CMDS": "max_commands", "RC_RCL_XYZ_MAX_M": "xyz_max_m",
           "RC_RCL_ANGLE_MAX_DEG": "angle_max_deg", "RC_RCL_PLATF_MAX_M": "platf_max_m"}


def firmware_limits(path: Path = FIRMWARE_RCL_H) -> dict[str, float]:
    """``max_commands``, ``xyz_max_m``, ``angle_max_deg``, ``platf_max_m`` of ``rc_rcl.h``.

    :raises ConfigError: the file cannot be read or lacks one of them.
    """
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the RCL parser's limits: "
                          f"{exc.strerror}") from None
    out = {}
    for macro, key in _LIMITS.items():
        m = re.search(rf"^#define\s+{macro}\s+([0-9.]+)f?\b", text, re.MULTILINE)
        if m is None:
            raise ConfigError(f"{path}: no #define {macro}")
        out[key] = float(m.group(1))
    return out


#: the firmware's limits (:func:`firmware_limits`)
LIMITS = firmware_limits()
#: the most bytes one mission may have (one ISO-TP message: 4095)
MAX_BYTES = 4095
#: the firmware's command names
COMMANDS = ("MOVE", "MOVETO", "HOME", "MOVEJ")
#: MOVEJ's arguments: the arm joints (deg), the platform's axes (m)
ARM_JOINTS = ("q1", "q2", "q3", "q4", "q5", "q6")
MOVEJ_ARGS = (*ARM_JOINTS, "px", "py")
#: the blanks the firmware skips around tokens (rc_rcl.c)
BLANKS = " \t\r"
_NUM = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)"
_NUM_RE = re.compile(rf"^{_NUM}$")
#: a MOVE end: ``cN`` (the cell's containers) or ``hN`` (the helicopter's), ``.sK``
_END_RE = re.compile(r"^([ch])(\d+)(?:\.s(\d+))?$", re.IGNORECASE)


@dataclass(frozen=True)
class RclCommand:
    """One RCL command. For ``MOVE``: ``src``/``dst`` as written and resolved
    to ``(container, slot)``; for ``MOVETO``: ``pose`` (x, y, z m; roll, pitch,
    yaw deg); for ``MOVEJ``: ``joints`` (q1..q6 deg, px, py m) and, when it
    replays a recorded joint trajectory, ``expect_pose``: the grip pose it was
    recorded at (as ``pose``)."""

    kind: str
    text: str
    line: int
    #: byte offset of the command in the mission text
    offset: int
    src: str = ""
    dst: str = ""
    src_slot: tuple[str, int] | None = None
    dst_slot: tuple[str, int] | None = None
    pose: tuple[float, float, float, float, float, float] | None = None
    joints: tuple[float, ...] | None = None
    expect_pose: tuple[float, ...] | None = None


@dataclass(frozen=True)
class Mission:
    """A checked mission: its text (as sent to the firmware) and commands."""

    path: str
    text: str
    commands: tuple[RclCommand, ...]

    @property
    def moves(self) -> list[RclCommand]:
        """The MOVE commands, in order."""
        return [c for c in self.commands if c.kind == "MOVE"]

    @property
    def final_slot(self) -> tuple[str, int] | None:
        """Where the last MOVE puts the load (None: no MOVE)."""
        mv = self.moves
        return mv[-1].dst_slot if mv else None


def line_col(text: str, offset: int) -> tuple[int, int]:
    """1-based line and column of byte ``offset`` of ``text`` (UTF-8)."""
    raw = text.encode()
    offset = max(0, min(offset, len(raw)))
    before = raw[:offset]
    line = before.count(b"\n") + 1
    col = offset - (before.rfind(b"\n") + 1) + 1
    return line, col


class _Err(Exception):
    def __init__(self, col0: int, msg: str) -> None:
        super().__init__(msg)
        self.col0 = col0


def _split_call(s: str) -> tuple[str, list[tuple[int, str]]]:
    """``NAME(a, b)`` -> (NAME, [(column of a, "a"), ...]); columns 0-based in ``s``."""
    m = re.match(r"^([A-Za-z0-9_-]+)[ \t\r]*", s)
    if not m:
        raise _Err(0, "want a command NAME(...)")
    name = m.group(1).upper()
    if name not in COMMANDS:
        raise _Err(0, f"unknown command {m.group(1)!r} (one of {', '.join(COMMANDS)})")
    i = m.end()
    if i >= len(s) or s[i] != "(":
        raise _Err(i, f"{name}: want '(' after the name")
    close = s.find(")", i)
    if close < 0:
        raise _Err(len(s), f"{name}: missing ')'")
    if s[close + 1:].strip(BLANKS):
        raise _Err(close + 1 + (len(s[close + 1:]) - len(s[close + 1:].lstrip(BLANKS))),
                   f"{name}: unexpected text after ')' (one command per line)")
    inner = s[i + 1:close]
    args: list[tuple[int, str]] = []
    if inner.strip(BLANKS):
        pos = i + 1
        for part in inner.split(","):
            lead = len(part) - len(part.lstrip(BLANKS))
            args.append((pos + lead, part.strip(BLANKS)))
            pos += len(part) + 1
    return name, args


def parse_rcl(text: str, cell: Cell, where: str = "<text>") -> Mission:
    """Parse and check RCL ``text`` against ``cell``.

    :raises ConfigError: ``WHERE:LINE:COL: reason`` for the first bad command.
    """
    raw = text.encode()
    if len(raw) > MAX_BYTES:
        raise ConfigError(f"{where}:1:1: {len(raw)} bytes, more than one mission may have "
                          f"({MAX_BYTES}: one ISO-TP message)")
    cmds: list[RclCommand] = []
    load_at: tuple[str, int] = (f"c{cell.start_container}", cell.start_slot)
    offset = 0
    for lineno, line in enumerate(text.split("\n"), 1):
        line_off = offset
        offset += len(line.encode()) + 1
        body = line.split("#", 1)[0]
        s = body.strip(BLANKS)
        if not s:
            continue
        lead = len(body) - len(body.lstrip(BLANKS))

        def fail(col0: int, msg: str, lineno: int = lineno, lead: int = lead) -> ConfigError:
            return ConfigError(f"{where}:{lineno}:{lead + col0 + 1}: {msg}")

        try:
            name, args = _split_call(s)
            off = line_off + len(body[:lead].encode())
            if name == "HOME":
                if args:
                    raise _Err(args[0][0], "HOME takes no argument: HOME()")
                cmds.append(RclCommand("HOME", s, lineno, off))
            elif name == "MOVETO":
                if len(args) != 6:
                    raise _Err(len(name), f"MOVETO takes 6 numbers (x, y, z m, roll, pitch, "
                                          f"yaw deg), got {len(args)}")
                vals = []
                for i, (col, a) in enumerate(args):
                    if not _NUM_RE.match(a):
                        raise _Err(col, f"MOVETO: {a!r} is not a plain decimal number")
                    hi = LIMITS["xyz_max_m"] if i < 3 else LIMITS["angle_max_deg"]
                    if abs(float(a)) > hi:
                        raise _Err(col, f"MOVETO: {a} outside -{hi:g}..{hi:g} "
                                        f"({'m' if i < 3 else 'deg'})")
                    vals.append(float(a))
                cmds.append(RclCommand("MOVETO", s, lineno, off,
                                       pose=tuple(vals)))  # type: ignore[arg-type]
            elif name == "MOVEJ":
                cmds.append(RclCommand("MOVEJ", s, lineno, off, joints=_movej(args, cell)))
            else:  # MOVE
                if len(args) != 2:
                    raise _Err(len(name), f"MOVE takes 2 ends (src, dst: cN or cN.sK), "
                                          f"got {len(args)}")
                (c_src, a_src), (c_dst, a_dst) = args
                src = _end(a_src, c_src, cell)
                dst = _end(a_dst, c_dst, cell)
                # the container's occupied slot as a source, its first free one as a target
                if src[1] == 0:
                    if load_at[0] != src[0]:
                        raise _Err(c_src, f"MOVE: container {src[0]} holds no load "
                                          f"(it is in {load_at[0]}.s{load_at[1]})")
                    src = load_at
                elif src != load_at:
                    raise _Err(c_src, f"MOVE: slot {src[0]}.s{src[1]} is empty "
                                      f"(the load is in {load_at[0]}.s{load_at[1]})")
                if dst[1] == 0:
                    cont = cell.container(dst[0])
                    assert cont is not None
                    free = [k for k in range(1, cont.slot_count + 1)
                            if (dst[0], k) != src]
                    dst = (dst[0], free[0])
                elif dst == src:
                    raise _Err(c_dst, f"MOVE: source and target are the same slot "
                                      f"{dst[0]}.s{dst[1]}")
                load_at = dst
                cmds.append(RclCommand("MOVE", s, lineno, off, a_src, a_dst, src, dst))
        except _Err as e:
            raise fail(e.col0, str(e)) from None
        if len(cmds) > LIMITS["max_commands"]:
            raise fail(0, f"more than {LIMITS['max_commands']:g} commands in one mission "
                          "(the firmware's limit)")
    if not cmds:
        raise ConfigError(f"{where}:1:1: no RCL command")
    return Mission(where, text, tuple(cmds))


def _movej(args: list[tuple[int, str]], cell: Cell) -> tuple[float, ...]:
    """MOVEJ's eight numbers, each within the firmware's range and its axis's travel
    (what ``robot_ctrl`` checks before anything moves: ``joint_limit``,
    ``platform_limit``)."""
    n = len(MOVEJ_ARGS)
    if len(args) != n:
        raise _Err(len("MOVEJ"), f"MOVEJ takes {n} numbers (q1..q6 deg, px, py m), "
                                 f"got {len(args)}")
    vals = []
    for i, (col, a) in enumerate(args):
        name = MOVEJ_ARGS[i]
        if not _NUM_RE.match(a):
            raise _Err(col, f"MOVEJ: {name} {a!r} is not a plain decimal number")
        v = float(a)
        arm = i < len(ARM_JOINTS)
        hi = LIMITS["angle_max_deg"] if arm else LIMITS["platf_max_m"]
        if abs(v) > hi:
            raise _Err(col, f"MOVEJ: {name} {a} outside -{hi:g}..{hi:g} "
                            f"({'deg' if arm else 'm'})")
        if arm:
            lo_q, hi_q = (math.degrees(cell.q_min[i]), math.degrees(cell.q_max[i]))
            if not lo_q <= v <= hi_q:
                raise _Err(col, f"MOVEJ: {name} {a} deg outside joint {i + 1}'s travel "
                                f"{lo_q:.2f}..{hi_q:.2f} deg")
        else:
            lo_p, hi_p = (cell.x_min, cell.x_max) if name == "px" else (cell.y_min, cell.y_max)
            if not lo_p <= v <= hi_p:
                raise _Err(col, f"MOVEJ: {name} {a} m outside the platform's travel "
                                f"{lo_p:g}..{hi_p:g} m")
        vals.append(v)
    return tuple(vals)


def _end(a: str, col: int, cell: Cell) -> tuple[str, int]:
    """A MOVE end ``cN`` (slot 0: to be resolved) or ``cN.sK``."""
    m = _END_RE.match(a)
    if not m:
        raise _Err(col, f"MOVE: {a!r} is not a container cN or a slot cN.sK")
    name = f"{m.group(1).lower()}{int(m.group(2))}"
    cont = cell.container(name)
    if cont is None:
        names = ", ".join(c.name for c in cell.containers)
        raise _Err(col, f"MOVE: unknown container {name!r} (the cell has {names})")
    if m.group(3) is None:
        return (name, 0)
    k = int(m.group(3))
    if not 1 <= k <= cont.slot_count:
        raise _Err(col, f"MOVE: unknown slot {a!r} ({name} has slots s1..s{cont.slot_count})")
    return (name, k)


def load_mission(path: Path, cell: Cell) -> Mission:
    """Read and check an ``.rcl`` file.

    :raises ConfigError: missing file or a bad command (file:line:col).
    """
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"mission {path}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}:1:1: not UTF-8 text") from None
    return parse_rcl(text, cell, str(path))
