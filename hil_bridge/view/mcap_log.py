"""``run.mcap``: one run as an MCAP file that Foxglove and PlotJuggler open as it is.

Written after the run from its own files (:mod:`.runview`), every message in
simulated time (log and publish time = sim time in ns since the run's start):

========================  ====================  ===========================================
topic                     schema (jsonschema)   what
========================  ====================  ===========================================
``/can/monitor/frames``   ``hil.can.Frame``     every application frame of the bus log
                                                (port, id, flags, ``data`` as an int array)
``/can/decoded/MSG``      ``hil.can.MSG``       each frame decoded by the DBC, one channel per
                                                message, one numeric field per signal; units
                                                in the schema (``description``) and the
                                                channel's metadata (``unit.SIGNAL``)
``/plant/state``          ``hil.plant.State``   every trajectory row (joint angles, rates and
                                                currents; pose; ...) as numbers
``/tf``                   ``foxglove.FrameTransforms``  world -> each body, per scene sample
``/scene``                ``foxglove.SceneUpdate``      the bodies (frame-locked to their frames)
                                                and the static items (mission, terrain)
``/events``               ``foxglove.Log``      mission and mode events, faults
========================  ====================  ===========================================

JSON messages with jsonschema schemas: PlotJuggler skips schemaless channels
and plots JSON numbers (``/topic/field``); Foxglove's 3D panel reads the
``foxglove.*`` schemas by name and needs the transform at each entity's
``timestamp``, so the scene is stamped at the first sample.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge.view.runview import RunView, units

#: the file's profile (no ROS): plain JSON
PROFILE = ""
WORLD = "world"
_NUM = {"type": "number"}
_STR = {"type": "string"}
_INT = {"type": "integer"}
_BOOL = {"type": "boolean"}


def _obj(props: dict[str, Any], title: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {"type": "object", "properties": props, "required": list(props)}
    if title:
        out["title"] = title
    return out


def _arr(items: dict[str, Any]) -> dict[str, Any]:
    return {"type": "array", "items": items}


_TIME = _obj({"sec": _INT, "nsec": _INT})
_VEC3 = _obj({"x": _NUM, "y": _NUM, "z": _NUM})
_QUAT = _obj({"x": _NUM, "y": _NUM, "z": _NUM, "w": _NUM})
_POSE = _obj({"position": _VEC3, "orientation": _QUAT})
_COLOR = _obj({"r": _NUM, "g": _NUM, "b": _NUM, "a": _NUM})
_CUBE = _obj({"pose": _POSE, "size": _VEC3, "color": _COLOR})
_CYL = _obj({"pose": _POSE, "size": _VEC3, "bottom_scale": _NUM, "top_scale": _NUM,
             "color": _COLOR})
_LINE = _obj({"type": _INT, "pose": _POSE, "thickness": _NUM, "scale_invariant": _BOOL,
              "points": _arr(_VEC3), "color": _COLOR, "colors": _arr(_COLOR),
              "indices": _arr(_INT)})
_ENTITY = _obj({"timestamp": _TIME, "frame_id": _STR, "id": _STR, "lifetime": _TIME,
                "frame_locked": _BOOL, "metadata": _arr(_obj({"key": _STR, "value": _STR})),
                "arrows": _arr({}), "cubes": _arr(_CUBE), "spheres": _arr(_CUBE),
                "cylinders": _arr(_CYL), "lines": _arr(_LINE), "triangles": _arr({}),
                "texts": _arr({}), "models": _arr({})})
_TRANSFORM = _obj({"timestamp": _TIME, "parent_frame_id": _STR, "child_frame_id": _STR,
                   "translation": _VEC3, "rotation": _QUAT})

#: the Foxglove schemas used, by name (fields of foxglove's message schemas)
FOXGLOVE_SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.SceneUpdate": _obj({"deletions": _arr({}), "entities": _arr(_ENTITY)},
                                 "foxglove.SceneUpdate"),
    "foxglove.FrameTransforms": _obj({"transforms": _arr(_TRANSFORM)},
                                     "foxglove.FrameTransforms"),
    "foxglove.Log": _obj({"timestamp": _TIME, "level": _INT, "message": _STR, "name": _STR,
                          "file": _STR, "line": _INT}, "foxglove.Log"),
}

FRAME_SCHEMA = _obj({"timestamp": _TIME, "port": _STR, "id": _INT, "is_extended": _BOOL,
                     "is_rtr": _BOOL, "dlc": _INT, "data": _arr(_INT), "message": _STR},
                    "hil.can.Frame")


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


def _time(t_s: float) -> dict[str, int]:
    ns = _ns(t_s)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _pose(p: Any) -> dict[str, Any]:
    x, y, z, qw, qx, qy, qz = (float(v) for v in p)
    return {"position": {"x": x, "y": y, "z": z},
            "orientation": {"x": qx, "y": qy, "z": qz, "w": qw}}


_IDENTITY = (0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)


def _color(c: Any) -> dict[str, float]:
    return dict(zip("rgba", (float(v) for v in c), strict=True))


def _entity(t0: float, frame: str, ident: str, shape: str, size: Any, color: Any,
            pose: Any = _IDENTITY, points: Any = None) -> dict[str, Any]:
    e: dict[str, Any] = {"timestamp": _time(t0), "frame_id": frame, "id": ident,
                         "lifetime": {"sec": 0, "nsec": 0}, "frame_locked": frame != WORLD,
                         "metadata": [], "arrows": [], "cubes": [], "spheres": [],
                         "cylinders": [], "lines": [], "triangles": [], "texts": [],
                         "models": []}
    sz = dict(zip("xyz", (float(v) for v in size), strict=True))
    if shape == "cube":
        e["cubes"].append({"pose": _pose(pose), "size": sz, "color": _color(color)})
    elif shape == "sphere":
        e["spheres"].append({"pose": _pose(pose), "size": sz, "color": _color(color)})
    elif shape == "cylinder":
        e["cylinders"].append({"pose": _pose(pose), "size": sz, "bottom_scale": 1.0,
                               "top_scale": 1.0, "color": _color(color)})
    elif shape == "line":
        e["lines"].append({"type": 0, "pose": _pose(_IDENTITY), "thickness": 2.0,
                           "scale_invariant": True,
                           "points": [dict(zip("xyz", map(float, p), strict=True))
                                      for p in points],
                           "color": _color(color), "colors": [], "indices": []})
    return e


def _number(v: float) -> float | None:
    """A JSON number (NaN and infinities as null: JSON has none)."""
    f = float(v)
    return f if np.isfinite(f) else None


class _Out:
    """The writer with its schemas and channels, registered on first use."""

    def __init__(self, f: Any) -> None:
        from mcap.writer import CompressionType, Writer

        self.w = Writer(f, compression=CompressionType.ZSTD)
        self.w.start(profile=PROFILE, library="hil_bridge")
        self.channels: dict[str, int] = {}

    def channel(self, topic: str, schema_name: str, schema: dict[str, Any],
                metadata: dict[str, str] | None = None) -> int:
        if topic not in self.channels:
            sid = self.w.register_schema(name=schema_name, encoding="jsonschema",
                                         data=json.dumps(schema, sort_keys=True).encode())
            self.channels[topic] = self.w.register_channel(
                topic=topic, message_encoding="json", schema_id=sid, metadata=metadata or {})
        return self.channels[topic]

    def add(self, ch: int, t_s: float, msg: dict[str, Any]) -> None:
        ns = max(0, _ns(t_s))
        self.w.add_message(channel_id=ch, log_time=ns, publish_time=ns,
                           data=json.dumps(msg, separators=(",", ":"),
                                           allow_nan=False).encode())


def write(v: RunView, path: Path) -> Path:
    """Write the run's MCAP file (atomically: a temporary file renamed)."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        out = _Out(f)
        _write_frames(out, v)
        _write_state(out, v)
        _write_scene(out, v)
        _write_events(out, v)
        out.w.finish()
    tmp.replace(path)
    return path


def _write_frames(out: _Out, v: RunView) -> None:
    raw = out.channel("/can/monitor/frames", "hil.can.Frame", FRAME_SCHEMA)
    for f in v.frames:
        out.add(raw, f.t_s, {"timestamp": _time(f.t_s), "port": f.port, "id": f.id,
                             "is_extended": f.extended, "is_rtr": False, "dlc": len(f.data),
                             "data": list(f.data), "message": f.name})
        if f.name and f.signals:
            u = units(f.name)
            schema = _obj({"timestamp": _TIME, "port": _STR,
                           **{k: {"type": "number", "description": u.get(k, "")}
                              for k in u}}, f"hil.can.{f.name}")
            schema["required"] = ["timestamp", "port"]
            ch = out.channel(f"/can/decoded/{f.name}", f"hil.can.{f.name}", schema,
                             {f"unit.{k}": unit for k, unit in u.items()})
            out.add(ch, f.t_s, {"timestamp": _time(f.t_s), "port": f.port,
                                **{k: _number(x) for k, x in f.signals.items()}})


def _unit_of(column: str) -> str:
    """The unit a trajectory column's name ends with (``q1_rad`` -> ``rad``)."""
    for suffix, unit in (("_rad_s", "rad/s"), ("_mps", "m/s"), ("_radps", "rad/s"),
                         ("_rad", "rad"), ("_mA", "mA"), ("_Nm", "N*m"), ("_n", "N"),
                         ("_m", "m"), ("_s", "s")):
        if column.endswith(suffix):
            return unit
    return ""


def _write_state(out: _Out, v: RunView) -> None:
    cols = [c for c in v.traj if c != "t_s"]
    schema = _obj({"timestamp": _TIME, "t_s": _NUM,
                   **{c: {"type": "number", "description": _unit_of(c)} for c in cols}},
                  "hil.plant.State")
    ch = out.channel("/plant/state", "hil.plant.State", schema,
                     {f"unit.{c}": _unit_of(c) for c in cols})
    t = v.traj["t_s"]
    for k in range(len(t)):
        out.add(ch, float(t[k]), {"timestamp": _time(float(t[k])), "t_s": float(t[k]),
                                  **{c: _number(v.traj[c][k]) for c in cols}})


def _write_scene(out: _Out, v: RunView) -> None:
    s = v.scene
    if not len(s.t_s):
        return
    tf = out.channel("/tf", "foxglove.FrameTransforms", FOXGLOVE_SCHEMAS[
        "foxglove.FrameTransforms"])
    for k, t in enumerate(s.t_s):
        out.add(tf, float(t), {"transforms": [
            {"timestamp": _time(float(t)), "parent_frame_id": WORLD, "child_frame_id": b.id,
             "translation": _pose(b.pose[k])["position"],
             "rotation": _pose(b.pose[k])["orientation"]} for b in s.bodies]})
    sc = out.channel("/scene", "foxglove.SceneUpdate", FOXGLOVE_SCHEMAS["foxglove.SceneUpdate"])
    t0 = float(s.t_s[0])
    ents = [_entity(t0, b.id, b.id, b.shape, b.size, b.color) for b in s.bodies]
    ents += [_entity(t0, WORLD, x.id, x.shape, x.size, x.color, x.pose, x.points)
             for x in s.statics]
    out.add(sc, t0, {"deletions": [], "entities": ents})


def _write_events(out: _Out, v: RunView) -> None:
    ch = out.channel("/events", "foxglove.Log", FOXGLOVE_SCHEMAS["foxglove.Log"])
    for e in v.events:
        out.add(ch, e.t_s, {"timestamp": _time(e.t_s), "level": e.level, "message": e.text,
                            "name": e.kind, "file": "", "line": 0})


def write_run(run_dir: Path) -> Path:
    """``run_dir/run.mcap`` of a finished run."""
    from hil_bridge.view import runview

    return write(runview.load(run_dir), run_dir / "run.mcap")


def write_all(out: Path) -> list[Path]:
    """``run.mcap`` in every run of ``out`` (itself or its sub-runs: ``pid/``, ``ref_pid/``)."""
    from hil_bridge.view.scene import runs_in

    return [write_run(d) for d in runs_in(out)]
