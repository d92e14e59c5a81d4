"""The youBot arm's 3D scene (``hil view``, ``run.mcap``, ``hil render``, the grey
poses of Fig. 12): the links as cylinders between the joint origins, placed by
the same parameter file the plant reads (Table 1 of [youBot-paper], the
convention of ``plant/params/youbot_arm.params``), and the gripper."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np

from hil_bridge.paths import REPO

PARAMS = REPO / "plant" / "params" / "youbot_arm.params"
N_JOINTS = 5
#: link colours: the youBot's orange links, the gripper dark
LINK_RGBA = (1.0, 0.55, 0.1, 1.0)
GRIPPER_RGBA = (0.2, 0.2, 0.2, 1.0)
BASE_RGBA = (0.35, 0.35, 0.4, 1.0)
LINK_DIAMETER_M = 0.05


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


@functools.cache
def _frames(path: Path = PARAMS) -> tuple[tuple[np.ndarray, np.ndarray], ...]:
    """(translation m, rotation) of joint1..joint5 and the gripper in their parents."""
    from hil_bridge.params import load

    pf = load(path)
    out = []
    for sec in [f"joint{i}" for i in range(1, N_JOINTS + 1)] + ["gripper"]:
        t = np.array([pf.get(sec, k, "cm") for k in ("x", "y", "z")]) * 0.01
        rx, ry, rz = np.radians([pf.get(sec, k, "deg") for k in ("rx", "ry", "rz")])
        out.append((t, _rot(0, rx) @ _rot(1, ry) @ _rot(2, rz)))
    return tuple(out)


def chain_points(q: np.ndarray) -> np.ndarray:
    """The base origin, joint 1..5 origins and the gripper frame origin (7, 3), m, for
    joint angles ``q`` (5,) rad: each frame placed in its parent (translation, then
    the fixed rotation), then turned by q_i about its own z."""
    p, r = np.zeros(3), np.eye(3)
    pts = [p.copy()]
    for i, (t, rf) in enumerate(_frames()):
        p = p + r @ t
        r = r @ rf
        if i < N_JOINTS:
            r = r @ _rot(2, float(q[i]))
        pts.append(p.copy())
    return np.array(pts)


def joint_angles(traj: dict[str, np.ndarray]) -> np.ndarray:
    """(N, 5) joint angles of a trajectory log."""
    return np.stack([traj[f"q{j}_rad"] for j in range(1, N_JOINTS + 1)], axis=1)


def scene(run_dir: Path, traj: dict[str, np.ndarray]):  # noqa: ANN201 - Scene (lazy import)
    """The arm's :class:`~hil_bridge.view.scene.Scene` of one run: links, gripper,
    base; plots of joint angles (and the commanded target), rates, currents; the
    move command, each joint's "position reached" and the job's end as events."""
    from hil_bridge.view.scene import (
        Body,
        Event,
        Plot,
        Scene,
        Static,
        decimate,
        read_json,
        segment_poses,
    )

    idx = decimate(len(traj["t_s"]))
    t = traj["t_s"][idx]
    q = joint_angles(traj)[idx]
    pts = np.array([chain_points(row) for row in q])  # (N, 7, 3)
    bodies = []
    for k in range(1, pts.shape[1]):
        pose, length = segment_poses(pts[:, k - 1], pts[:, k])
        last = k == pts.shape[1] - 1
        bodies.append(Body("gripper" if last else f"link{k}", "cylinder",
                           (LINK_DIAMETER_M * (0.7 if last else 1.0),) * 2
                           + (float(np.median(length)),),
                           GRIPPER_RGBA if last else LINK_RGBA, pose,
                           part="gripper" if last else "arm"))
    grip = np.stack([traj[c][idx] for c in ("grip_x_m", "grip_y_m", "grip_z_m")], axis=1)
    statics = [Static("base", "cube", BASE_RGBA, (0.0, 0.0, -0.025, 1.0, 0.0, 0.0, 0.0),
                      (0.3, 0.3, 0.05)),
               Static("gripper_path", "line", (0.1, 0.4, 0.9, 1.0), points=grip)]
    host = read_json(run_dir / "host_result.json")
    tick_s = float(read_json(run_dir / "plant_summary.json").get("tick_us", 1000)) / 1e6
    events = []
    if isinstance(host.get("move_tick"), int):
        events.append(Event(host["move_tick"] * tick_s, "move", "move command sent"))
    for j, tick in sorted((host.get("reached_tick") or {}).items()):
        if isinstance(tick, int):
            events.append(Event(tick * tick_s, "reached", f"joint {j}: position reached"))
    if isinstance(host.get("job_done_tick"), int):
        events.append(Event(host["job_done_tick"] * tick_s, "job_done", "job done"))
    plots = [Plot("joint angle", "rad", {f"q{j + 1}": q[:, j] for j in range(N_JOINTS)}),
             Plot("joint rate", "rad/s",
                  {f"qd{j}": traj[f"qd{j}_rad_s"][idx] for j in range(1, N_JOINTS + 1)}),
             Plot("winding current", "mA",
                  {f"i{j}": traj[f"i{j}_mA"][idx] for j in range(1, N_JOINTS + 1)})]
    ref_dir = run_dir.parent / f"ref_{run_dir.name}"
    if (ref_dir / "trajectory.csv").is_file():
        # the ideal replay of this run's commanded profile (the paper's System.Dummy)
        from hil_bridge.recorder import read_trajectory

        ref = read_trajectory(ref_dir / "trajectory.csv")
        plots.insert(1, Plot("joint angle: reference (ideal replay)", "rad",
                             {f"ref{j}": np.interp(t, ref["t_s"], ref[f"q{j}_rad"])
                              for j in range(1, N_JOINTS + 1)}))
    readouts = {f"q{j + 1}": (q[:, j], "rad") for j in range(N_JOINTS)}
    readouts.update({ax: (grip[:, i], "m") for i, ax in enumerate(("grip_x", "grip_y",
                                                                   "grip_z"))})
    return Scene(t, bodies, statics, plots, events, readouts)
