"""Cartesian paths: the grip's pose as a function of time, a file of poses,
turned into a joint trajectory by the firmware's inverse geometry and saved
(``docs/robot.md``, "Cartesian paths").

A path file is CSV with the header ``t_s,x,y,z,roll,pitch,yaw`` (s; m; deg, the
ZYX angles of ``MOVETO``), one pose per row, ``t_s`` increasing. ``hil run
robot-move --path FILE`` sends it as a mission of one ``MOVETO`` per pose: the
firmware solves every pose before anything moves (a pose out of reach or at a
singularity refuses the whole path) and drives the joints from pose to pose,
each to its criterion. The run writes ``joint_path.csv``: per pose the sim time
the firmware reached it (its ``step_done``), the pose, and the joint angles
``q1..q6`` and platform axes ``px, py`` the plant had then: the joint
trajectory of the path.

``hil run robot-move --replay OUT/joint_path.csv`` replays it: one ``MOVEJ`` per
row (:func:`replay_mission`), the joints driven to the saved angles with the
same criteria, the arm's inverse geometry not involved; each MOVEJ carries the
pose its row was recorded at, which the analysis compares the grip with
(``replay_errors_mm``). The replay writes its own ``joint_path.csv`` (same
columns), so a replay of a replay works the same way.
"""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge.errors import ConfigError
from hil_bridge.vehicles.robot import rcl
from hil_bridge.vehicles.robot.cell import Cell

COLUMNS = ("t_s", "x", "y", "z", "roll", "pitch", "yaw")
JOINT_COLUMNS = ("pose", "t_path_s", "t_s", "x", "y", "z", "roll", "pitch", "yaw",
                 "q1", "q2", "q3", "q4", "q5", "q6", "px", "py")


def load_path(path: Path) -> list[tuple[float, ...]]:
    """The poses of a path file (rows of :data:`COLUMNS`).

    :raises ConfigError: ``FILE:LINE:COL: reason`` for the first bad row.
    """
    rows: list[tuple[float, ...]] = []
    for n, vals in _rows(path, COLUMNS, "path", plain=True):
        if rows and vals[0] <= rows[-1][0]:
            raise ConfigError(f"{path}:{n}:1: t_s {vals[0]:g} not after the previous "
                              f"row's {rows[-1][0]:g}")
        rows.append(vals)
    if not rows:
        raise ConfigError(f"{path}:1:1: no pose")
    return rows


def _rows(path: Path, columns: tuple[str, ...], what: str, plain: bool,
          hint: str = "") -> list[tuple[int, tuple[float, ...]]]:
    """(line number, values) of every row of a CSV file with the header ``columns``;
    ``#`` comments and blank lines skipped. ``plain``: every value a plain decimal (as
    RCL's numbers), else any finite number (what :mod:`csv` wrote).

    :raises ConfigError: ``FILE:LINE:COL: reason`` for the first bad row.
    """
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise ConfigError(f"{what} {path}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}:1:1: not UTF-8 text") from None
    rows: list[tuple[int, tuple[float, ...]]] = []
    head_seen = False
    for n, raw in enumerate(lines, 1):
        s = raw.split("#", 1)[0].strip()
        if not s:
            continue
        cells = [c.strip() for c in s.split(",")]
        if not head_seen:
            if tuple(cells) != columns:
                raise ConfigError(f"{path}:{n}:1: want the header {','.join(columns)}{hint}")
            head_seen = True
            continue
        if len(cells) != len(columns):
            raise ConfigError(f"{path}:{n}:1: want {len(columns)} values "
                              f"({','.join(columns)}), got {len(cells)}")
        vals = []
        col = 1
        for c, name in zip(cells, columns, strict=True):
            vals.append(_number(c, plain))
            if not math.isfinite(vals[-1]):
                raise ConfigError(f"{path}:{n}:{col}: {name} {c!r} is not a "
                                  f"{'plain decimal' if plain else 'number'}")
            col += len(c) + 1
        rows.append((n, tuple(vals)))
    return rows


def _number(c: str, plain: bool) -> float:
    """``c`` as a number; NaN when it is none (or, ``plain``, not a plain decimal)."""
    if plain and not rcl._NUM_RE.match(c):
        return math.nan
    try:
        return float(c)
    except ValueError:
        return math.nan


def _g(v: float, digits: int = 5) -> str:
    s = f"{v:.{digits}f}".rstrip("0").rstrip(".")
    return s if s not in ("", "-0") else "0"


def to_mission(path: Path, cell: Cell) -> tuple[rcl.Mission, list[tuple[float, ...]]]:
    """The path as a mission of MOVETOs (checked as RCL: the firmware's limits, e.g.
    its number of commands, name the path file's row) and its poses."""
    poses = load_path(path)
    text = "".join(f"MOVETO({', '.join(_g(v) for v in p[1:])})  # {path.name} row {i + 1}\n"
                   for i, p in enumerate(poses))
    try:
        m = rcl.parse_rcl(text, cell, str(path))
    except ConfigError as exc:
        raise ConfigError(f"{exc} (pose rows of {path.name}, as MOVETO commands)") from None
    return m, poses


def joint_trajectory(tr: dict[str, np.ndarray], events: list[dict[str, Any]],
                     poses: list[tuple[float, ...]]) -> list[list[float]]:
    """Per pose reached (its MOVETO's ``step_done``): :data:`JOINT_COLUMNS`."""
    done = {int(e["move"]): float(e["t_s"]) for e in events if e["event"] == "step_done"}
    t = tr["t_s"]
    out = []
    for i, p in enumerate(poses):
        if i not in done:
            continue
        k = min(int(np.searchsorted(t, done[i])), len(t) - 1)
        out.append([i + 1, p[0], round(done[i], 4), *p[1:],
                    *(round(float(tr[f"q{j}"][k]), 6) for j in range(1, 7)),
                    round(float(tr["px"][k]), 6), round(float(tr["py"][k]), 6)])
    return out


def write_joint_trajectory(rows: list[list[float]], out: Path) -> Path:
    """``joint_path.csv``."""
    with open(out, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(JOINT_COLUMNS)
        w.writerows(rows)
    return out


#: decimals of MOVEJ's numbers in a replay: 1e-6 deg and 1e-6 m, finer than the
#: joint trajectory's own 1e-6 rad and 1e-6 m (and than the firmware's float)
REPLAY_DIGITS = 6


def load_joint_trajectory(path: Path) -> list[tuple[float, ...]]:
    """The rows of a ``joint_path.csv`` (:data:`JOINT_COLUMNS`, as written by
    :func:`write_joint_trajectory`).

    :raises ConfigError: ``FILE:LINE:COL: reason`` for the first bad row.
    """
    return [r for _, r in _joint_rows(path)]


def _joint_rows(path: Path) -> list[tuple[int, tuple[float, ...]]]:
    """(line number, row) of every row of a ``joint_path.csv``."""
    rows = _rows(path, JOINT_COLUMNS, "--replay", plain=False,
                 hint=" (a joint_path.csv of hil run robot-move --path)")
    if not rows:
        raise ConfigError(f"{path}:2:1: no pose (the path reached none)")
    return rows


def replay_mission(path: Path, cell: Cell) -> tuple[rcl.Mission, list[tuple[float, ...]]]:
    """A saved joint trajectory as a mission of one ``MOVEJ`` per row (q in deg), checked
    as RCL (the joints' and the platform's travel, the firmware's limits), each command
    carrying the pose its row was recorded at (``expect_pose``); and the rows' poses
    (``t_path_s`` and the pose, as :func:`load_path` gives them) for the replay's own
    joint trajectory."""
    numbered = _joint_rows(path)
    rows = [r for _, r in numbered]
    ix = {c: i for i, c in enumerate(JOINT_COLUMNS)}
    q_at = [ix[f"q{j}"] for j in range(1, 7)]
    pose_at = [ix[c] for c in COLUMNS[1:]]
    text = ""
    for r in rows:
        nums = [_g(math.degrees(r[i]), REPLAY_DIGITS) for i in q_at]
        nums += [_g(r[ix["px"]], REPLAY_DIGITS), _g(r[ix["py"]], REPLAY_DIGITS)]
        text += f"MOVEJ({', '.join(nums)})  # pose {int(r[ix['pose']])}\n"
    where = f"<{path.name} as MOVEJ>"
    try:
        m = rcl.parse_rcl(text, cell, where)
    except ConfigError as exc:
        # the generated text's line k is the file's k-th row: name that row's line
        head, _, reason = str(exc).partition(": ")
        k = int(head.split(":")[-2]) if head.startswith(where) else 0
        line = numbered[k - 1][0] if 1 <= k <= len(numbered) else 1
        raise ConfigError(f"{path}:{line}:1: {reason} (the row as a MOVEJ)") from None
    cmds = tuple(dataclasses.replace(c, expect_pose=tuple(r[i] for i in pose_at))
                 for c, r in zip(m.commands, rows, strict=True))
    poses = [(r[ix["t_path_s"]], *(r[i] for i in pose_at)) for r in rows]
    return rcl.Mission(m.path, m.text, cmds), poses
