"""The service robot's firmware programs as scenario nodes: ``robot_ctrl``
(the cell controller; ``joint_ctrl`` is the youBot's program, the same
executable with a joint profile per node)."""

from __future__ import annotations

from pathlib import Path

from hil_bridge.paths import REPO
from hil_bridge.scenario import Node
from hil_bridge.vehicles import Program, opt_str


def robot_argv(n: Node, run_dir: Path) -> list[str]:
    """``--params`` (default: the cell's parameter file; a relative path is the
    repository's), then the other options as ``--key value`` (``step = "manual"``:
    ``--step manual``)."""
    from hil_bridge.vehicles.robot.cell import PARAMS

    opts = dict(n.options)
    p = Path(str(opts.pop("params", PARAMS)))
    argv = ["--params", str(p if p.is_absolute() else REPO / p)]
    for k, v in opts.items():
        argv += [f"--{k.replace('_', '-')}", opt_str(v)]
    return argv


ROBOT_CTRL = Program("robot_ctrl", "robot", argv=robot_argv)
