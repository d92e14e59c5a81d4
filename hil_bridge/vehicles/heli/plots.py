"""The helicopter's pictures: ``flight3d.png`` (the paper's 3D picture: mission
boxes and lines, body and tail-rotor paths, shadow, the terrain; one scale on
every axis) and ``timeline.png`` (flight modes, heights, attitude, actuators,
each command's done)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge.vehicles.heli.fcl import FclCommand
from hil_bridge.vehicles.heli.mission import mission_path
from hil_bridge.vehicles.heli.terrain import Terrain


def _box(ax: Any, c: Sequence[float], h: float, hz: float, **kw: Any) -> None:
    """The 12 edges of a box of half sides ``h, h, hz`` centred on ``c``."""
    import itertools

    half = np.array([h, h, hz])
    corners = [np.asarray(c) + np.asarray(d) * half for d in itertools.product((-1, 1), repeat=3)]
    for i, a in enumerate(corners):
        for b in corners[i + 1:]:
            if np.count_nonzero(a != b) == 1:
                ax.plot([a[0], b[0]], [a[1], b[1]], [a[2], b[2]], **kw)


#: the times the shadow of :func:`plot_flight` is drawn at (evenly spaced)
SHADOW_SAMPLES = 40


def _hull(p: np.ndarray) -> np.ndarray:
    """Convex hull (counter-clockwise) of 2D points (monotone chain)."""
    pts = sorted(map(tuple, np.round(p, 9)))
    if len(pts) < 3:
        return np.asarray(pts)

    def half(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for q in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (q[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(q)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.asarray(lower[:-1] + upper[:-1])


def shadow_polygons(tr: dict[str, np.ndarray], terrain: Terrain,
                    samples: int = SHADOW_SAMPLES) -> list[np.ndarray]:
    """The shadow of the helicopter's parts (:mod:`hil_bridge.vehicles.heli.scene`)
    at ``samples`` evenly spaced rows: each part's outline projected straight down,
    its convex hull laid on the terrain (3D polygons, m)."""
    from hil_bridge.vehicles.heli.scene import silhouettes

    idx = np.unique(np.linspace(0, len(tr["t_s"]) - 1, samples).round().astype(int))
    out = []
    for outline in silhouettes(tr, idx):
        h = _hull(outline[:, :2])
        if len(h) >= 3:
            out.append(np.column_stack([h, terrain.height(h[:, 0], h[:, 1]) + 0.02]))
    return out


def _point_labels(points: np.ndarray) -> list[tuple[np.ndarray, str]]:
    """One label per distinct place: mission points at the same place (the square's
    first and last) share one, ``"1, 5"``."""
    out: list[tuple[np.ndarray, list[int]]] = []
    for i, c in enumerate(points, 1):
        for pos, nums in out:
            if np.linalg.norm(pos - c) < 0.5:
                nums.append(i)
                break
        else:
            out.append((c, [i]))
    return [(pos, ", ".join(map(str, nums))) for pos, nums in out]


def plot_flight(tr: dict[str, np.ndarray], cmds: Sequence[FclCommand], out: Path,
                title: str = "", terrain: Terrain | None = None) -> Path:
    """The paper's picture (Figs. 9 and 10): mission points as boxes joined by
    lines, the body trajectory, the tail-rotor trajectory, the shadow on the
    ground and the terrain (``terrain``: the run's; None: flat). One scale on
    all three axes (a metre is as long up as across). PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pos = np.stack([tr["x_m"], tr["y_m"], tr["z_m"]], axis=1)
    tail = np.stack([tr["tail_x_m"], tr["tail_y_m"], tr["tail_z_m"]], axis=1)
    # with LAND the line ends on the ground below the last point (as in the analysis)
    ground_end = float(tr["ground_m"][-1] + (pos[0, 2] - tr["ground_m"][0]))
    line = mission_path(cmds, pos[0], ground_end)
    fig = plt.figure(figsize=(10, 8))
    ax = fig.add_subplot(111, projection="3d")
    lo = np.minimum(np.minimum(pos.min(axis=0), tail.min(axis=0)), line.min(axis=0))
    hi = np.maximum(np.maximum(pos.max(axis=0), tail.max(axis=0)), line.max(axis=0))
    pad = max(2.0, 0.05 * float((hi[:2] - lo[:2]).max()))
    lo[:2] -= pad
    hi[:2] += pad
    # a narrow flight (one leg along x) gets ground around it: each horizontal side
    # at least half the other (the limits grow, the scale stays one)
    span = hi[:2] - lo[:2]
    grow = np.maximum(0.0, 0.5 * span.max() - span) / 2
    lo[:2] -= grow
    hi[:2] += grow
    lo[2] = min(0.0, float(tr["ground_m"].min()))
    hi[2] = max(float(hi[2]) + pad / 2, lo[2] + 1.0)
    # the terrain under the picture (the plant's law), lightly
    gx, gy = np.meshgrid(np.linspace(lo[0], hi[0], 81), np.linspace(lo[1], hi[1], 81))
    gz = (terrain or Terrain()).height(gx, gy)
    lo[2] = min(float(lo[2]), float(gz.min()))
    hi[2] = max(float(hi[2]), float(gz.max()) + 1.0)
    ax.plot_surface(gx, gy, gz, color="tan", alpha=0.4, linewidth=0, shade=False)
    ax.plot_wireframe(gx, gy, gz, color="0.45", lw=0.4, rstride=10, cstride=10, alpha=0.6)
    ax.plot([], [], color="tan", lw=6, alpha=0.5,
            label=f"ground ({(terrain or Terrain()).kind})")
    ax.plot(line[:, 0], line[:, 1], line[:, 2], color="0.35", lw=1.2, ls="--",
            label="mission line")
    h = max(0.4, 0.012 * float((hi - lo).max()))
    points = np.asarray([(c.x, c.y, c.z) for c in cmds if c.kind == "FLY-TO-POINT"]
                        ).reshape(-1, 3)
    for c in points:
        _box(ax, c, h, h, color="tab:red", lw=1.0)
    for c, text in _point_labels(points):
        ax.text(c[0], c[1], c[2] + 2.5 * h, text, color="tab:red", fontsize=9, ha="center")
    ax.plot([], [], color="tab:red", lw=1.0, label="mission points (numbered)")
    ax.plot(tail[:, 0], tail[:, 1], tail[:, 2], color="tab:orange", lw=0.6, alpha=0.8,
            label="tail rotor")
    ax.plot(pos[:, 0], pos[:, 1], pos[:, 2], color="tab:blue", lw=1.5,
            label="body (centre of mass)")
    ax.plot(pos[:, 0], pos[:, 1], tr["ground_m"], color="0.3", lw=1.0, alpha=0.6,
            label="ground track of the centre of mass")
    # the shadow: the silhouette of every part (body, boom, rotor discs, skids,
    # floor) projected straight down onto the terrain, at evenly spaced times
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    polys = shadow_polygons(tr, terrain or Terrain())
    # autolim off: the limits are set below from the data; matplotlib's own
    # autoscale of the collection once raised "Axis limits cannot be NaN or Inf"
    # (short_legs.fcl in make test, not reproduced on the same trajectory)
    ax.add_collection3d(Poly3DCollection(polys, facecolors="0.15", edgecolors="none",
                                         alpha=0.45), autolim=False)
    ax.plot([], [], color="0.15", lw=6, alpha=0.45,
            label=f"shadow (parts projected down, {SHADOW_SAMPLES} times)")
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(float(v) for v in hi - lo))  # one scale on every axis
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_zlabel("z up (m)")
    ax.view_init(elev=28, azim=-60)
    ax.legend(loc="upper left", fontsize=8)
    ax.set_title((title + "\n" if title else "") + "same scale on all axes", fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


#: background colour of each flight mode in ``timeline.png``
MODE_COLOURS = {"idle": "0.85", "takeoff": "tab:olive", "fly": "tab:green", "hover": "tab:cyan",
                "land": "tab:purple", "landed": "0.6", "sensor_hover": "tab:orange",
                "sensor_land": "tab:red", "link_hover": "tab:pink"}


def mode_spans(events: Sequence[dict[str, Any]], t_end: float) -> list[tuple[float, float, str]]:
    """``(start_s, end_s, mode)`` from the firmware's mode changes (its clock),
    ``idle`` before the first."""
    spans: list[tuple[float, float, str]] = []
    t0, mode = 0.0, "idle"
    for e in events:
        if e.get("event") == "mode_change":
            t = float(e.get("t_fw_s", e["t_s"]))
            if t > t0:
                spans.append((t0, t, mode))
            t0, mode = t, str(e["mode"])
    spans.append((t0, max(t0, t_end), mode))
    return spans


def break_wraps(t: np.ndarray, deg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """An angle in (-180, 180] over ``t`` with a NaN point where it wraps, so the
    line breaks there instead of drawing a 360 deg jump."""
    jump = np.flatnonzero(np.abs(np.diff(deg)) > 180.0) + 1
    if not jump.size:
        return t, deg
    return (np.insert(t.astype(float), jump, np.nan),
            np.insert(deg.astype(float), jump, np.nan))


def plot_timeline(tr: dict[str, np.ndarray], out: Path,
                  events: Sequence[dict[str, Any]] = (), title: str = "",
                  subtitle: str = "", cmds: Sequence[FclCommand] = ()) -> Path:
    """The flight modes, height (centre of mass and skids), attitude, rotor
    tilts and the four actuator outputs over time, with each command's ``done``
    marked and named. PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = tr["t_s"]
    fig, ax = plt.subplots(5, 1, figsize=(10, 10.5), sharex=True,
                           gridspec_kw={"height_ratios": [0.45, 1, 1, 1, 1]})
    # flight modes (the firmware's mode changes): one bar, coloured, named in its legend
    from matplotlib.patches import Patch

    seen: dict[str, Patch] = {}
    for a0, a1, mode in mode_spans(events, float(t[-1])):
        colour = MODE_COLOURS.get(mode, "0.5")
        ax[0].broken_barh([(a0, a1 - a0)], (0, 1), color=colour, alpha=0.7)
        if a1 - a0 > 0.04 * float(t[-1]):
            ax[0].text((a0 + a1) / 2, 0.5, mode, ha="center", va="center", fontsize=8)
        seen.setdefault(mode, Patch(color=colour, alpha=0.7, label=mode))
    ax[0].legend(handles=list(seen.values()), loc="lower center", bbox_to_anchor=(0.5, 1.0),
                 ncol=len(seen), fontsize=7, frameon=False)
    ax[0].set_yticks([])
    ax[0].set_ylabel("flight\nmode")
    ax[1].plot(t, tr["z_m"], label="z of the centre of mass")
    ax[1].plot(t, tr["ground_m"] + tr["agl_m"], label="z of the lowest skid point", lw=0.8)
    ax[1].plot(t, tr["ground_m"], label="ground below", color="0.5")
    ax[1].set_ylabel("height (m)")
    ax[2].plot(t, np.degrees(tr["roll_rad"]), label="roll")
    ax[2].plot(t, np.degrees(tr["pitch_rad"]), label="pitch")
    ax[2].plot(*break_wraps(t, np.degrees(tr["yaw_rad"])), label="yaw (+-180, wraps)", lw=0.8)
    ax[2].set_ylabel("attitude (deg)")
    ax[3].plot(t, np.degrees(tr["tilt_x_rad"]), label="rotor tilt x")
    ax[3].plot(t, np.degrees(tr["tilt_y_rad"]), label="rotor tilt y")
    ax[3].set_ylabel("rotor tilt (deg)")
    ax[4].plot(t, tr["f_main_n"], label="main rotor")
    ax[4].plot(t, tr["f_tail_n"], label="tail rotor")
    ax[4].set_ylabel("force (N)")
    ax[4].set_xlabel("sim time (s)")
    # each command's done, named after the command (point N, or LAND)
    names: list[str] = []
    k = 0
    for c in cmds:
        if c.kind == "FLY-TO-POINT":
            k += 1
            names.append(f"P{k}")
        else:
            names.append("LAND")
    dones = [e for e in events if e.get("event") == "done"]
    for i, e in enumerate(dones):
        te = float(e.get("t_fw_s", e["t_s"]))
        for a in ax[1:]:
            a.axvline(te, color="0.6", lw=0.7, ls=":")
        name = names[i] if i < len(names) else f"#{e.get('seq', i + 1)}"
        ax[1].annotate(f"{name} done", (te, 0.0), xycoords=("data", "axes fraction"),
                       xytext=(-9, 4), textcoords="offset points", fontsize=7,
                       color="0.3", rotation=90, va="bottom")
    for a in ax[1:]:
        a.legend(loc="upper right", fontsize=7)
        a.grid(alpha=0.3)
    if title or subtitle:
        fig.suptitle(title + (f"\n{subtitle}" if subtitle else ""), fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
