"""The pictures of a robot-heli run: ``robot3d.png`` (the loading: the robot's own
figure, :func:`hil_bridge.vehicles.robot.plots.plot_robot3d`, on the robot's part of
the run; the helicopter's container h1 is one of the cell's) and ``robot_heli.png``
(the whole run: in 3D the helicopter's path and the cube's, where the cube was handed
over, the cell's containers, the helicopter's body at the start and the end; over
time the heights of the helicopter and the cube, the phases, when the springs held the
cube, their stretch and the cube's drift in the helicopter's frame)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge import params
from hil_bridge.vehicles.robot import plots as robot_plots
from hil_bridge.vehicles.robot.cell import Cell
from hil_bridge.vehicles.robot.rcl import Mission
from hil_bridge.vehicles.robot_heli.mission import cube_in_heli_frame, phase_rows


def _body_box(ax: Any, tr: dict[str, np.ndarray], i: int, size: Sequence[float], **kw: Any) -> None:
    """The helicopter's body box at trajectory row ``i`` (yaw only: it stands or flies
    nearly level)."""
    c = np.array([tr["x_m"][i], tr["y_m"][i], tr["z_m"][i]])
    yaw = float(tr["yaw_rad"][i])
    R = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    h = np.asarray(size) / 2
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    w = corners @ R.T + c
    for a in range(8):
        for b in range(a + 1, 8):
            if bin(a ^ b).count("1") == 1:
                ax.plot(*zip(w[a], w[b], strict=True), **kw)


def plot_run(tr: dict[str, np.ndarray], cell: Cell, summary: dict[str, Any],
             heli_params: Path, out: Path, title: str = "") -> Path:
    """``robot_heli.png`` (see the module docstring)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pf = params.load(heli_params)
    size = [pf.get("body", k, "m") for k in ("size_x", "size_y", "size_z")]
    t = tr["t_s"]
    heli = np.stack([tr["x_m"], tr["y_m"], tr["z_m"]], axis=1)
    cube = np.stack([tr["load_x"], tr["load_y"], tr["load_z"]], axis=1)
    att = tr["attached"] > 0
    fig = plt.figure(figsize=(14, 7))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    for c in cell.containers:
        robot_plots._container(ax, c, color="0.45", lw=1.0)
    ax.plot(*heli.T, color="tab:blue", lw=1.5, label="helicopter (body centre)")
    ax.plot(*cube[~att].T, ".", color="tab:orange", ms=1.5, label="cube, carried by the robot")
    ax.plot(*cube[att].T, ".", color="tab:red", ms=1.5, label="cube, on the helicopter's springs")
    if att.any():
        i = int(np.argmax(att))
        ax.scatter(*[[v] for v in cube[i]], color="k", marker="*", s=80,
                   label=f"handed over, {t[i]:.1f} s")
    _body_box(ax, tr, 0, size, color="tab:blue", lw=0.8, alpha=0.35)
    _body_box(ax, tr, -1, size, color="tab:blue", lw=1.2)
    allp = np.vstack([heli, cube])
    lo, hi = allp.min(axis=0) - 1.0, allp.max(axis=0) + 1.0
    span = float((hi[:2] - lo[:2]).max())
    mid = (hi + lo) / 2
    ax.set_xlim(mid[0] - span / 2, mid[0] + span / 2)
    ax.set_ylim(mid[1] - span / 2, mid[1] + span / 2)
    ax.set_zlim(0.0, float(hi[2]))
    ax.set_box_aspect((span, span, float(hi[2])))  # one scale on every axis
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_zlabel("z (m)")
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title(title)
    a1 = fig.add_subplot(3, 2, 2)
    a1.plot(t, tr["z_m"], color="tab:blue", label="helicopter z")
    a1.plot(t, tr["load_z"], color="tab:orange", label="cube z")
    marks: dict[float, list[str]] = {}
    for key, lab in (("robot_end_t_s", "robot done"), ("heli_start_t_s", "FCL sent")):
        if summary.get(key) is not None:
            marks.setdefault(float(summary[key]), []).append(lab)
    for tm, labs in marks.items():
        a1.axvline(tm, color="0.4", ls="--", lw=0.8)
        a1.text(tm, a1.get_ylim()[1] * 0.9, " " + ", ".join(labs), fontsize=7)
    a1.set_ylabel("m")
    a1.legend(fontsize=8)
    a2 = fig.add_subplot(3, 2, 4, sharex=a1)
    a2.plot(t, tr["stretch_mm"], color="tab:red", label="longest load spring (mm)")
    a2.fill_between(t, 0, att * max(float(tr["stretch_mm"].max()), 1e-3), color="tab:red",
                    alpha=0.1, step="post", label="attached")
    a2.legend(fontsize=8)
    a3 = fig.add_subplot(3, 2, 6, sharex=a1)
    if att.any():
        seg = phase_rows(tr, float(t[int(np.argmax(att))]), None)
        body = cube_in_heli_frame(seg)
        a3.plot(seg["t_s"], np.linalg.norm(body - body[0], axis=1) * 1e3, color="tab:red")
    a3.set_ylabel("cube drift in the\nhelicopter's frame (mm)", fontsize=8)
    a3.set_xlabel("sim time (s)")
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out


def draw(tr: dict[str, np.ndarray], cell: Cell, rcl: Mission, summary: dict[str, Any],
         out_dir: Path, title: str, heli_params: Path) -> dict[str, str]:
    """Both pictures into ``out_dir``; their paths by output name."""
    rob = phase_rows(tr, None, summary.get("robot_end_t_s"))
    return {
        "robot3d": str(robot_plots.plot_robot3d(rob, cell, rcl, out_dir / "robot3d.png",
                                                f"{title}: the loading", cell.robot_path)),
        "robot_heli": str(plot_run(tr, cell, summary, heli_params, out_dir / "robot_heli.png",
                                   title)),
    }
