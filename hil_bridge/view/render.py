"""``hil render``: a run's scene as an animated GIF (matplotlib frames, Pillow's GIF
writer): the same bodies and static items as the page and ``run.mcap``, one
scale on every axis, the sim time in the title."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from hil_bridge.view.runview import RunView
from hil_bridge.view.scene import quat_rotate


def _outline(shape: str, size: tuple[float, float, float], pose: np.ndarray
             ) -> list[np.ndarray]:
    """Polylines (world frame) drawing a primitive: a box's 12 edges, a flat
    cylinder's rim, a long cylinder's axis."""
    half = np.asarray(size, dtype=float) / 2
    q = np.asarray(pose[3:], dtype=float)

    def world(local: np.ndarray) -> np.ndarray:
        return pose[:3] + quat_rotate(np.broadcast_to(q, (len(local), 4)), local)

    if shape == "cube":
        c = [np.array(d) * half for d in itertools.product((-1, 1), repeat=3)]
        return [world(np.array([a, b])) for i, a in enumerate(c) for b in c[i + 1:]
                if np.count_nonzero(a != b) == 1]
    if shape == "cylinder" and half[2] < half[0]:
        a = np.linspace(0, 2 * np.pi, 33)
        return [world(np.stack([half[0] * np.cos(a), half[1] * np.sin(a), 0 * a], axis=1))]
    return [world(np.array([[0, 0, -half[2]], [0, 0, half[2]]]))]


def render_gif(v: RunView, out: Path, frames: int = 60, fps: int = 12,
               size_px: tuple[int, int] = (640, 520)) -> Path:
    """Write the animation of ``v`` to ``out`` (GIF); its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from PIL import Image

    s = v.scene
    n = len(s.t_s)
    ks = np.unique(np.linspace(0, n - 1, max(2, frames)).round().astype(int))
    pts = [b.pose[:, :3] for b in s.bodies] + [x.points for x in s.statics
                                               if x.points is not None]
    pts += [np.array([x.pose[:3]]) for x in s.statics if x.points is None and x.id != "terrain"]
    allp = np.vstack(pts) if pts else np.zeros((1, 3))
    lo, hi = allp.min(axis=0), allp.max(axis=0)
    span = max(float((hi - lo).max()), 0.5) * 0.55
    mid = (lo + hi) / 2
    dpi = 80
    fig = plt.figure(figsize=(size_px[0] / dpi, size_px[1] / dpi), dpi=dpi)
    ax = fig.add_subplot(111, projection="3d")
    images = []
    for k in ks:
        ax.cla()
        for x in s.statics:
            rgb = x.color[:3]
            if x.points is not None:
                ax.plot(*x.points.T, color=rgb, lw=1.0, ls="--" if x.dashed else "-", alpha=0.8)
            elif x.id != "terrain":
                for seg in _outline(x.shape, x.size, np.asarray(x.pose)):
                    ax.plot(*seg.T, color=rgb, lw=0.8)
        for b in s.bodies:
            lw = 6.0 if b.shape == "cylinder" and b.size[2] > b.size[0] else 1.5
            for seg in _outline(b.shape, b.size, b.pose[k]):
                ax.plot(*seg.T, color=b.color[:3], lw=lw, solid_capstyle="round")
        ax.set_xlim(mid[0] - span, mid[0] + span)
        ax.set_ylim(mid[1] - span, mid[1] + span)
        ax.set_zlim(max(mid[2] - span, min(0.0, lo[2])), max(mid[2] - span, min(0.0, lo[2]))
                    + 2 * span)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        ax.set_title(f"{v.name}: t = {s.t_s[k]:.2f} s", fontsize=10)
        fig.canvas.draw()
        rgba = np.asarray(fig.canvas.buffer_rgba())
        images.append(Image.fromarray(rgba[..., :3].copy()).convert(
            "P", palette=Image.Palette.ADAPTIVE, colors=128))
    plt.close(fig)
    out.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(out, save_all=True, append_images=images[1:], duration=int(1000 / fps),
                   loop=0, optimize=False)
    return out
