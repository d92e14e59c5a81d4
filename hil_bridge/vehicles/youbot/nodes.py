"""The youBot's firmware programs as scenario nodes: ``joint_ctrl`` (native) and
``arm_node`` running ``build/arm/joint_ctrl.elf`` (``--firmware arm``)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

from hil_bridge.errors import ConfigError
from hil_bridge.paths import build_dir
from hil_bridge.scenario import Node, Scenario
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


#: ``--firmware`` choices of the youBot kinds: the native build or the ARM image
FIRMWARES = ("native", "arm")


def arm_image(name: str) -> Path:
    """``build/arm/NAME.elf``, the image ``make firmware`` writes.

    :raises ConfigError: when it was not built.
    """
    elf = build_dir() / "arm" / f"{name}.elf"
    if not elf.is_file():
        raise ConfigError(f"--firmware arm: {elf} is missing (run make firmware)")
    return elf


def arm_joint_argv(n: Node, run_dir: Path) -> list[str]:
    """The joint image on ``arm_node``: the board straps say the joint, flash sectors
    1-2 in ``RUN/NAME.flash`` (or the node's ``flash`` option), the CPU load and
    counters to ``RUN/NAME.arm.json``, the fault options as given."""
    opts = dict(n.options)
    argv = ["--elf", str(opts.pop("elf", None) or arm_image("joint_ctrl")),
            "--joint", str(opts.pop("joint", n.node_id)), "--node-id", str(n.node_id)]
    flash = opts.pop("flash", None)
    argv += ["--flash", str(run_dir / f"{n.name}.flash") if flash is None else str(flash)]
    argv += ["--stats", str(run_dir / f"{n.name}.arm.json")]
    for k in ("freeze_at_ms", "power_cut_at_op"):
        if k in opts:
            argv += [f"--{k.replace('_', '-')}", opt_str(opts.pop(k))]
    if opts.pop("count_check", False):  # per-instruction recount (docs/board.md "Speed")
        argv.append("--count-check")
    return argv


def arm_joint_filter(n: Node) -> str | None:
    """The native joint's hub filter, for the same frames (None with its own flash file)."""
    return None if "flash" in n.options else joint_port_filter(n)


ARM_JOINT = Program("arm_node", "joint", argv=arm_joint_argv, port_filter=arm_joint_filter)


def with_firmware(scn: Scenario, firmware: str) -> Scenario:
    """The scenario with every joint node on ``firmware`` (``native``: unchanged).

    :raises ConfigError: for an unknown choice.
    """
    if firmware not in FIRMWARES:
        raise ConfigError(f"--firmware: want one of {', '.join(FIRMWARES)}, got {firmware!r}")
    if firmware == "native":
        return scn
    nodes = [replace(n, program=ARM_JOINT.name) if n.program == JOINT_CTRL.name else n
             for n in scn.nodes]
    return replace(scn, nodes=nodes)


def arm_loads(run_dir: Path) -> dict[str, dict[str, Any]]:
    """Each ARM node's ``RUN/NAME.arm.json`` (``arm_node --stats``), by node name."""
    out: dict[str, dict[str, Any]] = {}
    for p in sorted(run_dir.glob("*.arm.json")):
        out[p.name[: -len(".arm.json")]] = json.loads(p.read_text())
    return out
