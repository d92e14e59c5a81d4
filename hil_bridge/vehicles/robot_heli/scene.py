"""The 3D scene of a robot-heli run (``hil view``, ``run.mcap``, ``hil render``): the
helicopter's parts (:mod:`hil_bridge.vehicles.heli.scene`, placed by the logged pose;
the combined log has no tilt angles, so the rotor is drawn untilted), the cube (its
logged pose), the cell's containers with h1, the tracks of the helicopter and the cube;
plots of the heights and of the load springs; the robot's and the flight controller's
events. The arm is not drawn (the robot kind has no scene of its own)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hil_bridge.paths import REPO

#: the run's parameter file when its summary names none (a live run)
DEFAULT_PARAMS = REPO / "plant" / "params" / "robot_heli.params"
CUBE_RGBA = (0.9, 0.45, 0.1, 1.0)
CONTAINER_RGBA = (0.5, 0.5, 0.5, 0.5)
CUBE_TRACK_RGBA = (0.9, 0.45, 0.1, 0.8)


def scene(run_dir: Path, tr: dict[str, np.ndarray]):  # noqa: ANN201 - Scene (lazy import)
    """The run's :class:`~hil_bridge.view.scene.Scene` (see the module docstring)."""
    from hil_bridge.vehicles.heli import scene as heli_scene
    from hil_bridge.vehicles.robot import cell as cell_mod
    from hil_bridge.view.scene import Body, Event, Plot, Scene, Static, decimate, read_json

    idx = decimate(len(tr["t_s"]))
    t = tr["t_s"][idx]
    flat = {**tr, "tilt_x_rad": np.zeros_like(tr["t_s"]), "tilt_y_rad": np.zeros_like(tr["t_s"])}
    poses = heli_scene.part_poses(flat, idx)
    bodies = [Body(p.id, p.shape, p.size, p.color, poses[p.id],
                   part="rotor" if "rotor" in p.id else "helicopter") for p in heli_scene.parts()]
    cube = np.stack([tr[k][idx] for k in ("load_x", "load_y", "load_z", "load_qw", "load_qx",
                                          "load_qy", "load_qz")], axis=1)
    params = read_json(run_dir / "summary.json").get("plant_params")
    cell = cell_mod.load(Path(params) if isinstance(params, str) and Path(params).is_file()
                         else DEFAULT_PARAMS)
    a = cell.load_size
    bodies.append(Body("cube", "cube", (a, a, a), CUBE_RGBA, cube, part="load"))
    statics = [Static("track", "line", heli_scene.TRACK_RGBA,
                      points=np.stack([tr["x_m"], tr["y_m"], tr["z_m"]], axis=1)[idx]),
               Static("cube_track", "line", CUBE_TRACK_RGBA, points=cube[:, :3])]
    for c in cell.containers:
        if c.name.startswith(cell_mod.HELI_PREFIX):
            continue  # h1 rides on the helicopter: its parts show where it is
        r = c.slot_d - c.slot_s / 2 + c.size_x / 2
        cx, cy = c.x + np.cos(c.yaw) * r, c.y + np.sin(c.yaw) * r
        statics.append(Static(c.name, "cube", CONTAINER_RGBA,
                              (float(cx), float(cy), c.floor_z - c.wall / 2,
                               float(np.cos(c.yaw / 2)), 0.0, 0.0, float(np.sin(c.yaw / 2))),
                              (c.size_x, c.size_y, c.wall)))
    plots = [Plot("height", "m", {"helicopter": tr["z_m"][idx], "cube": tr["load_z"][idx]}),
             Plot("load springs", "mm", {"longest": tr["stretch_mm"][idx],
                                         "attached": tr["attached"][idx]})]
    host = read_json(run_dir / "host_result.json")
    events = []
    for who in ("robot", "heli"):
        part = host.get(who) if isinstance(host.get(who), dict) else {}
        for e in part.get("events") or []:
            if isinstance(e, dict) and "t_s" in e:
                events.append(Event(float(e["t_s"]), f"{who}:{e.get('event', '?')}",
                                    f"{who}: {e.get('event', '?')}",
                                    4 if e.get("event") in ("error", "rejected") else 2))
    readouts = {"helicopter z": (tr["z_m"][idx], "m"), "cube z": (tr["load_z"][idx], "m"),
                "attached": (tr["attached"][idx], "")}
    return Scene(t, bodies, statics, plots, sorted(events, key=lambda e: e.t_s), readouts)

