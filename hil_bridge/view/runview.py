"""One run's data for the viewer and the MCAP log: the scene (:mod:`.scene`), the bus
log's frames decoded by the DBC (signals with units), the bus load over time.

Read from the run's own files only, so a finished run and one still being
written (``hil run --view``) are read the same way.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge.view.scene import (
    Event,
    Plot,
    Scene,
    build_scene,
    faults_events,
    load_trajectory,
    read_json,
)

#: window of the bus-load plot, s
LOAD_WINDOW_S = 0.01
#: DBC value tables are decoded to their names in the trace, kept numeric in MCAP
_STD_BITS, _EXT_BITS = 34, 54


def frame_bits(n_data: int, extended: bool, stuffing: str = "worst") -> int:
    """A frame's length in bits with the interframe space, the plant's bit-time model
    (docs/plant.md "Bit-time model"; Davis et al. 2007)."""
    g = _EXT_BITS if extended else _STD_BITS
    bits = g + 8 * n_data + 13
    return bits + ((g + 8 * n_data - 1) // 4 if stuffing == "worst" else 0)


@dataclass
class Decoded:
    """A frame of the bus log with its DBC message and signals."""

    t_s: float
    port: str
    id: int
    data: bytes
    extended: bool
    #: the DBC message's name ("" when the DBC has none for the id)
    name: str
    #: signal -> value (numbers; value-table entries as their number)
    signals: dict[str, float]


@functools.cache
def _units() -> dict[str, dict[str, str]]:
    """DBC message -> signal -> unit."""
    from hil_bridge import proto

    return {m.name: {s.name: s.unit or "" for s in m.signals} for m in proto.db().messages}


def units(message: str) -> dict[str, str]:
    """The units of a DBC message's signals (empty for an unknown message)."""
    return _units().get(message, {})


def decode_frames(path: Path) -> list[Decoded]:
    """The bus log's frames, each decoded by the DBC (``tools/dbc/hil.dbc``)."""
    from hil_bridge import proto, recorder

    db = proto.db()
    out = []
    for f in recorder.read_frames(path):
        name, sig = "", {}
        try:
            m = db.get_message_by_frame_id(f.id | (0x80000000 if f.extended else 0))
        except KeyError:
            try:
                m = db.get_message_by_frame_id(f.id)
            except KeyError:
                m = None
        if m is not None and not f.remote:
            name = m.name
            try:
                raw = m.decode(f.data, decode_choices=False, scaling=True,
                               allow_truncated=True)
                sig = {k: float(v) for k, v in raw.items() if isinstance(v, (int, float))}
            except Exception:  # noqa: BLE001 - a frame the DBC cannot decode stays raw
                sig = {}
        out.append(Decoded(f.t_us / 1e6, f.port, f.id, f.data, f.extended, name, sig))
    return out


def bus_load(frames: list[Decoded], t_end_s: float, bitrate_bps: float,
             stuffing: str = "worst") -> tuple[np.ndarray, np.ndarray]:
    """Bus load (share of the bit budget) per :data:`LOAD_WINDOW_S` window of the
    application frames: (window end times, load)."""
    n = max(1, int(np.ceil(t_end_s / LOAD_WINDOW_S)))
    bits = np.zeros(n)
    for f in frames:
        k = min(n - 1, int(f.t_s / LOAD_WINDOW_S))
        bits[k] += frame_bits(len(f.data), f.extended, stuffing)
    return (np.arange(1, n + 1) * LOAD_WINDOW_S, bits / (bitrate_bps * LOAD_WINDOW_S))


@dataclass
class RunView:
    """Everything the page, ``run.mcap`` and ``hil render`` show of one run."""

    run_dir: Path
    name: str
    traj: dict[str, np.ndarray]
    scene: Scene
    frames: list[Decoded]
    events: list[Event]
    #: whether the run has finished (its plant summary is written)
    finished: bool


def load(run_dir: Path, name: str | None = None, kind: str | None = None) -> RunView:
    """The :class:`RunView` of a run folder (one with ``trajectory.csv``); ``kind``: the
    scenario kind of a live run (its plant names its model only at the end).

    :raises RunError: no trajectory (yet).
    """
    traj = load_trajectory(run_dir)
    scene = build_scene(run_dir, traj, kind)
    frames = decode_frames(run_dir / "bus.log")
    ps = read_json(run_dir / "plant_summary.json")
    t_end = float(traj["t_s"][-1]) if len(traj["t_s"]) else 0.0
    if frames:
        tl, load_ = bus_load(frames, max(t_end, frames[-1].t_s),
                             float(ps.get("bitrate_bps") or 1e6), str(ps.get("stuffing", "worst")))
        scene.plots.append(Plot("bus load", "share", {
            f"load ({LOAD_WINDOW_S * 1000:g} ms)": np.interp(scene.t_s, tl, load_)}))
    events = sorted(scene.events + faults_events(run_dir), key=lambda e: e.t_s)
    return RunView(run_dir, name or run_dir.name, traj, scene, frames, events,
                   finished=bool(ps))


def _f(a: np.ndarray, nd: int = 6) -> list[float | None]:
    """Rounded numbers, NaN as null (JSON has no NaN; the plots show a gap)."""
    return [round(float(x), nd) if np.isfinite(x) else None for x in np.asarray(a, dtype=float)]


def to_json(v: RunView, max_trace: int | None = None) -> dict[str, Any]:
    """The page's view of a run (plain JSON types; numbers rounded to 1e-6)."""
    s = v.scene
    frames = v.frames if max_trace is None else v.frames[-max_trace:]
    return {
        "name": v.name,
        "finished": v.finished,
        "t": _f(s.t_s),
        "up": s.up,
        "bodies": [{"id": b.id, "shape": b.shape, "size": list(b.size), "color": list(b.color),
                    "part": b.part, "pose": [_f(r) for r in b.pose]} for b in s.bodies],
        "statics": [{"id": x.id, "shape": x.shape, "color": list(x.color),
                     "pose": list(x.pose), "size": list(x.size), "dashed": x.dashed,
                     "points": None if x.points is None else [_f(p) for p in x.points]}
                    for x in s.statics],
        "plots": [{"title": p.title, "unit": p.unit,
                   "series": {k: _f(a) for k, a in p.series.items()}} for p in s.plots],
        "readouts": {k: {"unit": u, "values": _f(a)} for k, (a, u) in s.readouts.items()},
        "events": [{"t": round(e.t_s, 6), "kind": e.kind, "text": e.text, "level": e.level}
                   for e in v.events],
        "trace": [{"t": round(f.t_s, 6), "port": f.port, "id": f.id, "ext": f.extended,
                   "data": f.data.hex(), "name": f.name,
                   "signals": {k: [round(x, 6), units(f.name).get(k, "")]
                               for k, x in f.signals.items()}} for f in frames],
        "frames_total": len(v.frames),
    }
