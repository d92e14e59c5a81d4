"""The youBot's figures (matplotlib, Agg backend: no display needed).

The comparison figures follow the youBot paper's section 5 (docs/references.md):
end-effector paths in 3D (Fig. 12), per-joint angle difference and its sum
(Fig. 13), joint velocity comparison (Fig. 14).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

_STYLES = {
    "reference pid": {"color": "tab:blue", "linestyle": ":", "linewidth": 1.8},
    "reference vramp": {"color": "black", "linestyle": "--", "linewidth": 1.4},
    "reference": {"color": "black", "linestyle": "--", "linewidth": 1.4},
    "pid": {"color": "tab:blue", "linestyle": "-", "linewidth": 1.2},
    "vramp": {"color": "tab:orange", "linestyle": "-", "linewidth": 1.2},
}


def _style(label: str) -> dict:
    for k, v in _STYLES.items():
        if k in label:
            return dict(v)
    return {}


#: the markers of :func:`end_effector_paths` and what they mark
START_MARK = ("o", "start: the move command")
END_MARK = ("x", "end of the run")


#: the grey of the arm's start and end poses in Fig. 12 (the paper draws the arm in grey)
POSE_GREYS = {"start": "0.65", "end": "0.35"}


def end_effector_paths(paths: Mapping[str, np.ndarray], out: Path, title: str = "",
                       poses: Mapping[str, np.ndarray] | None = None) -> Path:
    """Fig. 12: end-effector paths in 3D; each path's start (:data:`START_MARK`)
    and end (:data:`END_MARK`) marked in its colour, both explained in the legend;
    the arm itself at its start and end pose in grey (:data:`POSE_GREYS`).

    :param paths: label -> (N, 3) positions in m (world frame).
    :param poses: ``"start"``/``"end"`` -> (K, 3) the arm's chain (base, joint
        origins, gripper), m.
    """
    from matplotlib.lines import Line2D

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(111, projection="3d")
    for which, chain in (poses or {}).items():
        c = np.asarray(chain)
        ax.plot(c[:, 0], c[:, 1], c[:, 2], color=POSE_GREYS.get(which, "0.5"), lw=5,
                solid_capstyle="round", alpha=0.8, label=f"arm, {which} pose")
        ax.scatter(c[1:-1, 0], c[1:-1, 1], c[1:-1, 2], color="0.2", s=12)
    for label, p in paths.items():
        p = np.asarray(p)
        ax.plot(p[:, 0], p[:, 1], p[:, 2], label=label, **_style(label))
        ax.scatter(*p[0], marker=START_MARK[0], s=25, color=_style(label).get("color"))
        ax.scatter(*p[-1], marker=END_MARK[0], s=40, color=_style(label).get("color"))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title or "End-effector paths")
    handles, _ = ax.get_legend_handles_labels()
    handles += [Line2D([], [], color="gray", marker=m, linestyle="none", label=what)
                for m, what in (START_MARK, END_MARK)]
    ax.legend(handles=handles, loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def angle_error(
    errors: Mapping[str, tuple[np.ndarray, np.ndarray]], out: Path, title: str = "",
    xlabel: str = "time [s]",
) -> Path:
    """Fig. 13: per-joint angle difference to the reference and the summed |error|.

    :param errors: label -> ((N,) time in s, (N, 5) angle differences in rad); each
        label's run may have its own length.
    """
    fig, axes = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for label, (t, e) in errors.items():
        e = np.asarray(e)
        ls = "-" if "pid" in label else "--"
        for j in range(e.shape[1]):
            axes[0].plot(t, e[:, j], ls, color=colors[j % len(colors)],
                         label=f"{label} J{j + 1}")
        axes[1].plot(t, np.abs(e).sum(axis=1), label=label, **_style(label))
    axes[0].set_ylabel("angle difference [rad]")
    axes[0].legend(ncol=2, fontsize=7)
    axes[0].grid(True, alpha=0.3)
    axes[1].set_ylabel("sum over joints of |difference| [rad]")
    axes[1].set_xlabel(xlabel)
    axes[1].legend()
    axes[1].grid(True, alpha=0.3)
    fig.suptitle(title or "Joint angle difference, firmware + plant vs ideal replay")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def joint_velocities(
    t: Mapping[str, np.ndarray], dq: Mapping[str, np.ndarray], out: Path, title: str = "",
    xlabel: str = "time [s]",
) -> Path:
    """Fig. 14: joint velocity comparison, one panel per joint.

    :param t: label -> (N,) time.
    :param dq: label -> (N, 5) joint rates in rad/s.
    """
    n = next(iter(dq.values())).shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(8, 2.0 * n), sharex=True)
    axes = np.atleast_1d(axes)
    for label, v in dq.items():
        for j in range(n):
            axes[j].plot(t[label], v[:, j], label=label, **_style(label))
    for j in range(n):
        axes[j].set_ylabel(f"J{j + 1} [rad/s]")
        axes[j].grid(True, alpha=0.3)
    axes[0].legend(fontsize=8, ncol=3)
    axes[-1].set_xlabel(xlabel)
    fig.suptitle(title or "Joint velocity comparison")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def lines(
    t: np.ndarray, ys: Mapping[str, Sequence[float]], out: Path, ylabel: str, title: str = ""
) -> Path:
    """A generic time plot of a few series."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for label, y in ys.items():
        ax.plot(t, y, label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
