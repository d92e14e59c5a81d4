"""A run as the viewer sees it: its 3D scene, the signals to plot, its events.

One :class:`RunView` per run folder (a folder with the plant's
``trajectory.csv``; ``bus.log`` when it had a bus), built from the run's own
files. The 3D scene comes from the kind whose :attr:`Kind.plant_models
<hil_bridge.vehicles.Kind.plant_models>` names the run's plant model
(``plant_summary.json`` ``model``): its :attr:`Kind.scene_builder` returns a
:class:`Scene`. A new vehicle (the service robot) adds its scene the same way,
without touching the viewer.

The scene is a list of :class:`Body` (a primitive whose pose changes with
time: one pose per sample) and :class:`Static` items (primitives and
polylines that stay put: mission boxes, lines, containers). It is written
to MCAP as Foxglove ``SceneUpdate`` + ``FrameTransform`` messages
(:mod:`hil_bridge.view.mcap_log`), served to the page as JSON
(:mod:`hil_bridge.view.server`) and drawn by ``hil render``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge.errors import ConfigError, RunError

#: the primitives a body or static item may be (Foxglove SceneEntity's fields)
SHAPES = ("cube", "cylinder", "sphere", "line")

#: the most scene samples a run view keeps (the page and the MCAP stay small)
MAX_SAMPLES = 2000


@dataclass
class Body:
    """A primitive that moves: ``pose[k]`` = (x, y, z, qw, qx, qy, qz) in the
    world frame at sample ``k``; ``size`` = (x, y, z) extents in m (a cylinder's
    z is its axis)."""

    id: str
    shape: str
    size: tuple[float, float, float]
    #: RGBA, each 0..1
    color: tuple[float, float, float, float]
    pose: np.ndarray
    #: the part it belongs to (arm, gripper, body, rotor, ...), for legends
    part: str = ""


@dataclass
class Static:
    """A primitive or a polyline that stays put (world frame)."""

    id: str
    shape: str
    color: tuple[float, float, float, float]
    #: cube/cylinder/sphere: (x, y, z, qw, qx, qy, qz)
    pose: tuple[float, ...] = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: line: (M, 3) points
    points: np.ndarray | None = None
    #: a line drawn dashed (mission lines)
    dashed: bool = False


@dataclass
class Plot:
    """One plot of the page: series by label, all at the scene's sample times."""

    title: str
    unit: str
    series: dict[str, np.ndarray]


@dataclass
class Event:
    """Something that happened at a sim time (mission accepted/done, mode change, fault)."""

    t_s: float
    kind: str
    text: str
    #: Foxglove Log level: 1 debug, 2 info, 3 warning, 4 error
    level: int = 2


@dataclass
class Scene:
    """What a kind's scene builder returns for one run."""

    #: (N,) sample times, s
    t_s: np.ndarray
    bodies: list[Body]
    statics: list[Static] = field(default_factory=list)
    plots: list[Plot] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    #: numbers shown beside the scene at the slider's time: label -> ((N,) values, unit)
    readouts: dict[str, tuple[np.ndarray, str]] = field(default_factory=dict)
    #: 'z' is up (the plant's world frame)
    up: str = "z"


# ------------------------------------------------------------------ geometry helpers


def quat_from_z(d: np.ndarray) -> np.ndarray:
    """Quaternions (w, x, y, z) turning +z onto each row of ``d`` ((N, 3), any length)."""
    d = np.asarray(d, dtype=float)
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    u = np.divide(d, n, out=np.tile([0.0, 0.0, 1.0], d.shape[:-1] + (1,)), where=n > 1e-12)
    # half-way vector between z and u: q = (1 + z.u, z x u), normalised
    w = 1.0 + u[..., 2]
    q = np.stack([w, -u[..., 1], u[..., 0], np.zeros_like(w)], axis=-1)
    flip = w < 1e-9  # u = -z: half a turn about x
    q[flip] = [0.0, 1.0, 0.0, 0.0]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def segment_poses(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Poses ((N, 7): midpoint and quaternion) and lengths ((N,)) of cylinders
    from ``a`` to ``b`` (both (N, 3))."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return np.hstack([(a + b) / 2, quat_from_z(b - a)]), np.linalg.norm(b - a, axis=-1)


def rpy_quat(roll: np.ndarray, pitch: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """Quaternions (w, x, y, z) of z-y-x (yaw, pitch, roll) Euler angles, rows."""
    cr, sr = np.cos(np.asarray(roll) / 2), np.sin(np.asarray(roll) / 2)
    cp, sp = np.cos(np.asarray(pitch) / 2), np.sin(np.asarray(pitch) / 2)
    cy, sy = np.cos(np.asarray(yaw) / 2), np.sin(np.asarray(yaw) / 2)
    return np.stack([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy], axis=-1)


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate vectors ``v`` ((N, 3) or (3,)) by quaternions ``q`` ((N, 4), w first)."""
    q = np.asarray(q, dtype=float)
    w, u = q[..., :1], q[..., 1:]
    v = np.broadcast_to(np.asarray(v, dtype=float), u.shape)
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def decimate(n: int, limit: int = MAX_SAMPLES) -> np.ndarray:
    """Indices of at most ``limit`` evenly spaced samples of ``n``, the last one kept."""
    if n <= limit:
        return np.arange(n)
    idx = np.unique(np.linspace(0, n - 1, limit).round().astype(int))
    return idx


# ------------------------------------------------------------------ the run


def is_run(d: Path, live: bool = False) -> bool:
    """Whether ``d`` holds one run of the plant (its trajectory and summary; ``live``:
    its trajectory, the summary comes at the end)."""
    return (d / "trajectory.csv").is_file() and (live or (d / "plant_summary.json").is_file())


def runs_in(d: Path, live: bool = False) -> list[Path]:
    """The runs a folder holds: itself, or its sub-runs (``pid/``, ``ref_pid/``, ...),
    firmware runs (with a bus log) first.

    :raises ConfigError: none (one line: the folder is not a run).
    """
    if not d.is_dir():
        raise ConfigError(f"{d}: no such folder")
    if is_run(d, live):
        return [d]
    subs = sorted((s for s in d.iterdir() if s.is_dir() and is_run(s, live)),
                  key=lambda s: (not (s / "bus.log").is_file(), s.name))
    if not subs:
        raise ConfigError(f"{d}: not a run folder (no trajectory.csv and plant_summary.json "
                          "in it or in a sub-folder)")
    return subs


def plant_model(run_dir: Path) -> str:
    """The run's plant model (``plant_summary.json`` ``model``)."""
    try:
        return str(json.loads((run_dir / "plant_summary.json").read_text()).get("model", ""))
    except (OSError, ValueError):
        return ""


def read_json(path: Path) -> dict[str, Any]:
    """A JSON object from a run's files, ``{}`` when absent or unreadable (a run cut short)."""
    try:
        v = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return v if isinstance(v, dict) else {}


def run_summary(run_dir: Path) -> dict[str, Any]:
    """The ``summary.json`` of the run (its own, or its parent's for a sub-run)."""
    for d in (run_dir, run_dir.parent):
        s = read_json(d / "summary.json")
        if s:
            return s
    return {}


def build_scene(run_dir: Path, traj: dict[str, np.ndarray], kind: str | None = None) -> Scene:
    """The run's :class:`Scene`, from the kind that draws its plant model (or from
    ``kind``, a live run's, whose plant has not written its summary yet); a run no
    kind draws gets the trajectory's columns as plots and no bodies."""
    import importlib

    from hil_bridge import vehicles

    model = plant_model(run_dir)
    kinds = [vehicles.get(kind)] if kind else []
    kinds += [vehicles.get(n) for n in vehicles.names()
              if model and model in vehicles.get(n).plant_models]
    for k in kinds:
        if k.scene_builder:
            mod, _, fn = k.scene_builder.partition(":")
            return getattr(importlib.import_module(mod), fn)(run_dir, traj)
    t = traj["t_s"]
    return Scene(t, [], plots=[Plot(k, "", {k: v}) for k, v in traj.items() if k != "t_s"][:6])


def faults_events(run_dir: Path) -> list[Event]:
    """Faults injected and detected (``faults_report.json`` of ``hil inject``: each
    fault's ``onset_tick``/``end_tick``, the detector's ``detect_ms`` after the first
    onset), as events."""
    rep = read_json(run_dir / "faults_report.json") or read_json(run_dir.parent
                                                                 / "faults_report.json")
    tick_s = float(read_json(run_dir / "plant_summary.json").get("tick_us", 1000)) / 1e6
    faults = [f for f in rep.get("faults") or [] if isinstance(f, dict)]
    out: list[Event] = []
    onsets = []
    for f in faults:
        name = (f"{f.get('class', '?')} (#{f.get('fault', '?')}, script line "
                f"{f.get('script_line', '?')})")
        if isinstance(f.get("onset_tick"), int):
            onsets.append(f["onset_tick"] * tick_s)
            out.append(Event(onsets[-1], "fault_injected", f"fault {name} injected", 3))
        if isinstance(f.get("end_tick"), int):
            out.append(Event(f["end_tick"] * tick_s, "fault_ended", f"fault {name} ended", 2))
    if onsets and isinstance(rep.get("detect_ms"), (int, float)):
        out.append(Event(min(onsets) + rep["detect_ms"] / 1000.0, "fault_detected",
                         f"fault detected by {rep.get('detected_by') or 'the detector'} after "
                         f"{rep['detect_ms']:.1f} ms", 4))
    return sorted(out, key=lambda e: e.t_s)


def load_trajectory(run_dir: Path) -> dict[str, np.ndarray]:
    """The run's trajectory; while a run is writing it, its complete rows only."""
    from hil_bridge import recorder

    path = run_dir / "trajectory.csv"
    try:
        return recorder.read_trajectory(path, min_rows=1)
    except (RunError, ValueError, IndexError):
        # a live run: the last row may be half written
        lines = path.read_text(errors="replace").splitlines()
        if len(lines) < 3:
            raise RunError(f"trajectory log {path} has no rows yet") from None
        names = lines[0].split(",")
        rows = [r.split(",") for r in lines[1:-1]]
        rows = [r for r in rows if len(r) == len(names)]
        try:
            a = np.array(rows, dtype=float)
        except ValueError:
            raise RunError(f"trajectory log {path}: not a CSV table") from None
        if a.size == 0:
            raise RunError(f"trajectory log {path} has no rows yet") from None
        return {n: a[:, i] for i, n in enumerate(names)}
