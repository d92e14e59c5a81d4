"""The youBot's firmware program as a scenario node: ``joint_ctrl``."""

from __future__ import annotations

from pathlib import Path

from hil_bridge.scenario import Node
from hil_bridge.vehicles import Program, opt_str
from hil_bridge.vehicles.youbot.driver import HOST_HEARTBEAT_ID, PD_IN_BASE


def joint_argv(n: Node, run_dir: Path) -> list[str]:
    """``--joint`` (default: the node id; none when the node names a joint
    ``profile``, e.g. the service robot's ``puma.j1``), ``--nvm`` (default:
    ``RUN/NAME.nvm``, a fresh image per run), then the other options as ``--key value``."""
    opts = dict(n.options)
    argv = [] if "profile" in opts else ["--joint", str(opts.pop("joint", n.node_id))]
    nvm = opts.pop("nvm", None)
    argv += ["--nvm", str(run_dir / f"{n.name}.nvm") if nvm is None else str(nvm)]
    for k, v in opts.items():
        argv += [f"--{k.replace('_', '-')}", opt_str(v)]
    return argv


def joint_port_filter(n: Node) -> str | None:
    """The hub's acceptance filter for a joint_ctrl port: the frames jc_on_frame acts on.

    Its TMCL request id (module id = joint number on a fresh NVM image), its
    ``PD_IN`` (0x100 + joint) and the host heartbeat (0x77F); every other
    application frame the firmware would drop anyway, so the run computes the
    same and the hub sends fewer datagrams. None (accept all) for a joint given
    its own NVM image (its module id may differ).
    """
    if "nvm" in n.options:
        return None
    j = int(n.options.get("joint", n.node_id))
    return f"{j:X}:7FF,{PD_IN_BASE + j:X}:7FF,{HOST_HEARTBEAT_ID:X}:7FF"


JOINT_CTRL = Program("joint_ctrl", "joint", argv=joint_argv, port_filter=joint_port_filter)
