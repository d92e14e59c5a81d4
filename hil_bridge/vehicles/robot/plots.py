"""The service robot's pictures: ``robot3d.png`` (the WITAS paper's Fig. 11:
the robot at the start (faint) and at the end, the containers as open boxes,
their slots, the load's path and the platform's path, the load where it ended;
one scale on every axis) and ``timeline.png`` (the Table 1 steps of each MOVE,
the grab state and gap, the platform axes, the arm joints)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge import params
from hil_bridge.vehicles.robot.cell import Cell, Container
from hil_bridge.vehicles.robot.mission import STEPS
from hil_bridge.vehicles.robot.rcl import Mission


def _angle(pf: params.ParamFile, sec: str, key: str) -> float:
    e = pf.find(sec, key)
    if e is not None and e.unit == "deg":
        return math.radians(pf.get(sec, key, "deg"))
    return pf.get(sec, key, "rad")


def arm_points(pf: params.ParamFile, q: np.ndarray, px: float, py: float) -> np.ndarray:
    """The arm's frame origins (base, joints 1..6, grip point) in world, for drawing:
    standard DH of ``[joint1..6]`` on the platform at (px, py, base_z)."""
    t = np.eye(4)
    t[:3, 3] = (px, py, pf.get("platform", "base_z", "m"))
    pts = [t[:3, 3].copy()]
    for i in range(6):
        sec = f"joint{i + 1}"
        th = float(q[i]) + _angle(pf, sec, "theta_offset")
        d, a = pf.get(sec, "d", "m"), pf.get(sec, "a", "m")
        al = _angle(pf, sec, "alpha")
        ct, st, ca, sa = math.cos(th), math.sin(th), math.cos(al), math.sin(al)
        t = t @ np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                          [0, sa, ca, d], [0, 0, 0, 1]])
        pts.append(t[:3, 3].copy())
    tool = pf.get("grip", "tool_d", "m")
    pts.append((t @ np.array([0, 0, tool, 1.0]))[:3])
    return np.asarray(pts)


def _container(ax: Any, c: Container, **kw: Any) -> None:
    """An open box: floor, back wall and the two side walls (no top, no front)."""
    cy, sy = math.cos(c.yaw), math.sin(c.yaw)

    def w(u: float, v: float, z: float) -> tuple[float, float, float]:
        return (c.x + cy * u - sy * v, c.y + sy * u + cy * v, z)

    z0, z1 = c.floor_z, c.floor_z + c.size_z
    hy = c.size_y / 2
    # along the container's x the box spans the slots (size_x from slot_d - slot_s/2);
    # the front wall (the near end, the robot's side) and the top are missing
    u0 = c.slot_d - c.slot_s / 2
    u1 = u0 + c.size_x
    floor = [((u0, -hy, z0), (u1, -hy, z0)), ((u1, -hy, z0), (u1, hy, z0)),
             ((u1, hy, z0), (u0, hy, z0)), ((u0, hy, z0), (u0, -hy, z0))]
    walls = [((u1, -hy, z0), (u1, -hy, z1)), ((u1, hy, z0), (u1, hy, z1)),
             ((u1, -hy, z1), (u1, hy, z1)),  # back wall
             ((u0, -hy, z0), (u0, -hy, z1)), ((u0, -hy, z1), (u1, -hy, z1)),
             ((u0, hy, z0), (u0, hy, z1)), ((u0, hy, z1), (u1, hy, z1))]  # side walls
    for a, b in floor + walls:
        pa, pb = w(*a), w(*b)
        ax.plot([pa[0], pb[0]], [pa[1], pb[1]], [pa[2], pb[2]], **kw)


def _cube(ax: Any, centre: np.ndarray, quat: np.ndarray, size: float, **kw: Any) -> None:
    import itertools

    w, x, y, z = quat / max(float(np.linalg.norm(quat)), 1e-9)
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    corners = [centre + r @ (np.asarray(d) * size / 2)
               for d in itertools.product((-1, 1), repeat=3)]
    for i, a in enumerate(corners):
        for j in range(i + 1, len(corners)):
            if bin(i ^ j).count("1") == 1:
                b = corners[j]
                ax.plot([a[0], b[0]], [a[1], b[1]], [a[2], b[2]], **kw)


def plot_robot3d(tr: dict[str, np.ndarray], cell: Cell, mission: Mission, out: Path,
                 title: str = "", params_path: Path | None = None) -> Path:
    """The paper's Fig. 11: robot, containers, slots, the load's and the platform's
    paths. PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pf = params.load(params_path or cell.path)
    load = np.stack([tr["load_x"], tr["load_y"], tr["load_z"]], axis=1)
    q = np.stack([tr[f"q{i}"] for i in range(1, 7)], axis=1)
    px, py = tr["px"], tr["py"]
    fig = plt.figure(figsize=(10, 8))
    ax = fig.add_subplot(111, projection="3d")
    for c in cell.containers:
        _container(ax, c, color="0.45", lw=1.2)
        for k in range(1, c.slot_count + 1):
            x, y, z = c.slot_centre(k)
            ax.scatter([x], [y], [z], color="tab:green", marker="s", s=18)
            ax.text(x, y, z + 0.02, f"{c.name}.s{k}", fontsize=7, color="tab:green")
        ax.scatter([c.park_x], [c.park_y], [0.0], color="tab:purple", marker="^", s=30)
        ax.text(c.park_x, c.park_y, 0.02, f"park {c.name}", fontsize=7, color="tab:purple")
    tgt = mission.final_slot
    if tgt is not None:
        ax.scatter(*[[v] for v in cell.load_rest(*tgt)], color="tab:red", marker="x", s=60,
                   label=f"target {tgt[0]}.s{tgt[1]}")
    ax.plot(px, py, np.zeros_like(px), color="tab:purple", lw=2, label="platform path")
    ax.plot(load[:, 0], load[:, 1], load[:, 2], color="tab:orange", lw=1.8, label="load path")
    if "grip_x" in tr:
        ax.plot(tr["grip_x"], tr["grip_y"], tr["grip_z"], color="tab:blue", lw=0.8, ls=":",
                label="grip path")
    for idx, alpha, lab in ((0, 0.25, "robot at the start"), (-1, 1.0, "robot at the end")):
        pts = arm_points(pf, q[idx], float(px[idx]), float(py[idx]))
        ax.plot([px[idx], px[idx]], [py[idx], py[idx]], [0.0, pts[0, 2]], color="k",
                lw=4, alpha=alpha)
        ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], "-o", color="k", lw=2.5, ms=3, alpha=alpha,
                label=lab)
    quat = np.array([tr["load_qw"][-1], tr["load_qx"][-1], tr["load_qy"][-1],
                     tr["load_qz"][-1]])
    _cube(ax, load[-1], quat, cell.load_size, color="tab:orange", lw=1.5)
    # one scale on every axis
    allp = np.vstack([load, np.stack([px, py, np.zeros_like(px)], axis=1),
                      *[np.asarray([c.slot_centre(k) for k in range(1, c.slot_count + 1)])
                        for c in cell.containers]])
    lo, hi = allp.min(axis=0) - 0.3, allp.max(axis=0) + 0.3
    top = max(float(hi[2]), 1.6)
    span = float((hi[:2] - lo[:2]).max())
    mid = (hi + lo) / 2
    ax.set_xlim(mid[0] - span / 2, mid[0] + span / 2)
    ax.set_ylim(mid[1] - span / 2, mid[1] + span / 2)
    ax.set_zlim(0.0, top)
    ax.set_box_aspect((span, span, top))  # a metre as long up as across
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title or "service robot")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def plot_timeline(tr: dict[str, np.ndarray], steps: list[dict[str, Any]],
                  events: list[dict[str, Any]], out: Path, title: str = "") -> Path:
    """The steps of each MOVE (bars), grab and gap, platform axes, arm joints. PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = tr["t_s"]
    fig, axs = plt.subplots(4, 1, figsize=(11, 9), sharex=True,
                            gridspec_kw={"height_ratios": [2, 1, 1, 1.4]})
    ax = axs[0]
    cmap = plt.get_cmap("tab10")
    moves = sorted({s["move"] for s in steps})
    for s in steps:
        end = s["done_s"] if s["done_s"] is not None else float(t[-1])
        row = s["step"] + 8 * moves.index(s["move"])
        ax.barh(row, end - s["start_s"], left=s["start_s"], color=cmap(s["step"] % 10),
                edgecolor="k", lw=0.4)
    ax.set_yticks([s + 8 * i for i in range(len(moves)) for s in range(8)])
    ax.set_yticklabels([f"cmd {m + 1} step {s}: {STEPS[s]}" for m in moves for s in range(8)],
                       fontsize=6)
    ax.invert_yaxis()
    for e in events:
        if e["event"] in ("rejected", "error", "mission_done"):
            ax.axvline(e["t_s"], color="r" if e["event"] != "mission_done" else "g", lw=1)
            ax.text(e["t_s"], 0, f" {e['event']} {e['code'] if e['code'] != 'none' else ''}",
                    fontsize=7, va="top")
    ax.set_title(title or "steps")
    axs[1].plot(t, tr.get("grab", np.zeros_like(t)), label="grab (springs on)")
    if "gap_mm" in tr:
        ax2 = axs[1].twinx()
        ax2.plot(t, tr["gap_mm"], color="tab:orange", lw=0.8, label="gap")
        ax2.set_ylabel("gap [mm]")
    axs[1].set_ylabel("grab")
    axs[1].set_ylim(-0.1, 1.1)
    axs[2].plot(t, tr["px"], label="platform x")
    axs[2].plot(t, tr["py"], label="platform y")
    axs[2].set_ylabel("[m]")
    axs[2].legend(fontsize=7, loc="upper right")
    for i in range(1, 7):
        axs[3].plot(t, np.degrees(tr[f"q{i}"]), label=f"q{i}", lw=1)
    axs[3].set_ylabel("joint [deg]")
    axs[3].set_xlabel("sim time [s]")
    axs[3].legend(fontsize=7, ncol=6, loc="upper right")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
