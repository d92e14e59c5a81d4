"""The helicopter's 3D scene (``hil view``, ``run.mcap``, ``hil render``) and the
outline of its parts (the shadow of ``flight3d.png``): body, tail boom, main and
tail rotor discs, skids and load platform, sized by
``plant/params/helicopter.params`` and placed by the logged pose (roll, pitch,
yaw about x, y, z; z-y-x order, the plant's), the main rotor tilted by the
logged tilt angles; the mission's points and lines, the terrain's patch."""

from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge.paths import REPO

PARAMS = REPO / "plant" / "params" / "helicopter.params"
BODY_RGBA = (0.85, 0.85, 0.2, 1.0)
ROTOR_RGBA = (0.3, 0.3, 0.3, 0.45)
SKID_RGBA = (0.2, 0.2, 0.2, 1.0)
POINT_RGBA = (0.85, 0.1, 0.1, 1.0)
LINE_RGBA = (0.35, 0.35, 0.35, 1.0)
LOAD_RGBA = (0.45, 0.3, 0.15, 1.0)
TRACK_RGBA = (0.1, 0.4, 0.9, 1.0)
#: thickness of a rotor disc and of a skid, m (drawing only)
DISC_M = 0.03
SKID_M = 0.05


@dataclass(frozen=True)
class Part:
    """One rigid part in the body frame: a box or a disc (cylinder, axis ``axis``)."""

    id: str
    shape: str
    #: centre in the body frame, m
    at: tuple[float, float, float]
    size: tuple[float, float, float]
    color: tuple[float, float, float, float]
    #: the disc's axis in the body frame (cylinders)
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    #: tilted with the rotor head (the main rotor)
    tilts: bool = False


@functools.cache
def parts(path: Path = PARAMS) -> tuple[Part, ...]:
    """The parts the scene and the shadow draw, from the parameter file."""
    from hil_bridge.params import load

    pf = load(path)

    def g(sec: str, key: str) -> float:
        return pf.get(sec, key, "m")

    arm, tail_z = g("tail_rotor", "arm"), g("tail_rotor", "z")
    bx = g("body", "size_x")
    boom_from = -bx / 2
    gy, drop = g("gear", "y"), g("gear", "drop")
    xf, xr = g("gear", "x_front"), g("gear", "x_rear")
    out = [
        Part("body", "cube", (0.0, 0.0, 0.0), (bx, g("body", "size_y"), g("body", "size_z")),
             BODY_RGBA),
        Part("tail_boom", "cube", ((boom_from - arm) / 2, 0.0, tail_z / 2),
             (arm + boom_from, 0.08, 0.08), BODY_RGBA),
        Part("main_rotor", "cylinder", (0.0, 0.0, g("main_rotor", "hub_z")),
             (2 * g("main_rotor", "radius"),) * 2 + (DISC_M,), ROTOR_RGBA, tilts=True),
        Part("tail_rotor", "cylinder", (-arm, 0.0, tail_z),
             (2 * g("tail_rotor", "radius"),) * 2 + (DISC_M,), ROTOR_RGBA, axis=(0.0, 1.0, 0.0)),
        Part("load_platform", "cube", (0.0, 0.0, g("load_platform", "z")),
             (g("load_platform", "size_x"), g("load_platform", "size_y"), 0.04), SKID_RGBA),
    ]
    for side, y in (("left", gy), ("right", -gy)):
        out.append(Part(f"skid_{side}", "cube", ((xf + xr) / 2, y, -drop),
                        (xf - xr + 0.3, SKID_M, SKID_M), SKID_RGBA))
    return tuple(out)


def _axis_angle(axis: np.ndarray, a: np.ndarray) -> np.ndarray:
    s = np.sin(np.asarray(a) / 2)[..., None]
    return np.concatenate([np.cos(np.asarray(a) / 2)[..., None], s * axis], axis=-1)


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2],
                    axis=-1)


def part_poses(tr: dict[str, np.ndarray], idx: np.ndarray) -> dict[str, np.ndarray]:
    """Each part's world pose ((N, 7): x, y, z, qw, qx, qy, qz) at the rows ``idx``."""
    from hil_bridge.view.scene import quat_from_z, quat_rotate, rpy_quat

    pos = np.stack([tr["x_m"], tr["y_m"], tr["z_m"]], axis=1)[idx]
    q = rpy_quat(tr["roll_rad"][idx], tr["pitch_rad"][idx], tr["yaw_rad"][idx])
    tilt = _qmul(_axis_angle(np.array([1.0, 0, 0]), tr["tilt_x_rad"][idx]),
                 _axis_angle(np.array([0, 1.0, 0]), tr["tilt_y_rad"][idx]))
    out = {}
    for p in parts():
        qp = _qmul(q, tilt) if p.tilts else q
        local = quat_from_z(np.array([p.axis]))[0]
        qp = _qmul(qp, np.broadcast_to(local, qp.shape))
        out[p.id] = np.hstack([pos + quat_rotate(q, p.at), qp])
    return out


def corners(p: Part, pose: np.ndarray) -> np.ndarray:
    """Outline points of a part at ``pose`` (7,): a box's 8 corners, a disc's rim
    (24 points on each face), world frame."""
    from hil_bridge.view.scene import quat_rotate

    half = np.asarray(p.size) / 2
    if p.shape == "cube":
        local = np.array([np.array(d) * half for d in itertools.product((-1, 1), repeat=3)])
    else:
        a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
        rim = np.stack([half[0] * np.cos(a), half[1] * np.sin(a)], axis=1)
        local = np.vstack([np.hstack([rim, np.full((24, 1), z)]) for z in (-half[2], half[2])])
    q = np.broadcast_to(pose[3:], (len(local), 4))
    return pose[:3] + quat_rotate(q, local)


def _mission(run_dir: Path) -> tuple[Any, list[Any]]:
    """The run's mission commands and terrain (from its summary; none while it runs)."""
    from hil_bridge.vehicles.heli import fcl, terrain
    from hil_bridge.view.scene import run_summary

    s = run_summary(run_dir)
    ground = terrain.from_plant(s.get("plant_options") or {}, PARAMS)
    m = s.get("mission")
    cmds: list[Any] = []
    if isinstance(m, str):
        for cand in (Path(m), REPO / m):
            if cand.is_file():
                cmds = fcl.load_mission(cand)
                break
    return ground, cmds


def scene(run_dir: Path, tr: dict[str, np.ndarray]):  # noqa: ANN201 - Scene (lazy import)
    """The helicopter's :class:`~hil_bridge.view.scene.Scene`: its parts, the mission's
    points (boxes) and lines, the body's track and its ground track, the terrain
    patch; plots of height, deviation from the mission line, attitude and
    actuators; the firmware's events (accepted, mode changes, done)."""
    from hil_bridge.vehicles.heli.mission import distance_to_polyline, mission_path
    from hil_bridge.view.scene import Body, Event, Plot, Scene, Static, decimate, read_json

    idx = decimate(len(tr["t_s"]))
    t = tr["t_s"][idx]
    poses = part_poses(tr, idx)
    bodies = [Body(p.id, p.shape, p.size, p.color, poses[p.id],
                   part="rotor" if "rotor" in p.id else "body") for p in parts()]
    pos = np.stack([tr["x_m"], tr["y_m"], tr["z_m"]], axis=1)
    if np.any(tr["load_z_m"] != 0.0):
        # the hung load (--model-opt load=on): the plant logs its height; it hangs
        # under the floor, so it is drawn below the body, turned with it
        from hil_bridge.params import load as load_params

        pf = load_params(PARAMS)
        side, height = pf.get("load", "size", "m"), pf.get("load", "height", "m")
        lp = np.hstack([pos[idx, :2], tr["load_z_m"][idx, None], poses["body"][:, 3:]])
        bodies.append(Body("load", "cube", (side, side, height), LOAD_RGBA, lp, part="load"))
    ground, cmds = _mission(run_dir)
    statics = [Static("track", "line", TRACK_RGBA, points=pos[idx]),
               Static("ground_track", "line", (0.3, 0.3, 0.3, 0.6),
                      points=np.stack([pos[idx, 0], pos[idx, 1], tr["ground_m"][idx]], axis=1))]
    plots = [Plot("height", "m", {"z": tr["z_m"][idx], "ground": tr["ground_m"][idx]})]
    if cmds:
        ground_end = float(tr["ground_m"][-1] + (pos[0, 2] - tr["ground_m"][0]))
        line = mission_path(cmds, pos[0], ground_end)
        statics.append(Static("mission_line", "line", LINE_RGBA, points=line, dashed=True))
        k = 0
        for c in cmds:
            if c.kind == "FLY-TO-POINT":
                k += 1
                statics.append(Static(f"point{k}", "cube", POINT_RGBA,
                                      (c.x, c.y, c.z, 1.0, 0.0, 0.0, 0.0), (0.8, 0.8, 0.8)))
        plots.append(Plot("deviation from the mission line", "m",
                          {"deviation": distance_to_polyline(pos[idx], line)}))
    lo, hi = pos[:, :2].min(axis=0) - 5.0, pos[:, :2].max(axis=0) + 5.0
    c = (lo + hi) / 2
    statics.append(Static("terrain", "cube", (0.82, 0.71, 0.55, 1.0),
                          (float(c[0]), float(c[1]),
                           float(ground.height(c[0], c[1])) - 0.025, 1.0, 0.0, 0.0, 0.0),
                          (float(hi[0] - lo[0]), float(hi[1] - lo[1]), 0.05)))
    plots += [Plot("attitude", "rad", {k: tr[f"{k}_rad"][idx] for k in ("roll", "pitch")}),
              Plot("rotor forces", "N", {"main": tr["f_main_n"][idx],
                                         "tail": tr["f_tail_n"][idx]})]
    host = read_json(run_dir / "host_result.json")
    events = []
    for e in host.get("events") or []:
        if not isinstance(e, dict) or "t_s" not in e:
            continue
        what = e.get("event", "?")
        text = {"mode_change": f"mode {e.get('mode')}",
                "accepted": f"command {e.get('seq')} accepted",
                "done": f"command {e.get('seq')} done"}.get(what, f"{what} {e.get('seq', '')}")
        events.append(Event(float(e["t_s"]), str(what), text.strip(),
                            3 if str(e.get("mode", "")).startswith(("sensor", "link")) else 2))
    readouts = {"x": (pos[idx, 0], "m"), "y": (pos[idx, 1], "m"), "z": (pos[idx, 2], "m"),
                "agl": (tr["agl_m"][idx], "m")}
    return Scene(t, bodies, statics, plots, events, readouts)


def silhouettes(tr: dict[str, np.ndarray], idx: np.ndarray) -> list[np.ndarray]:
    """The outlines of every part at rows ``idx`` (for the shadow: project them)."""
    poses = part_poses(tr, idx)
    return [corners(p, poses[p.id][k]) for k in range(len(idx)) for p in parts()]
