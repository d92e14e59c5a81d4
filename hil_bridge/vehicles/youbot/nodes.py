"""The youBot's firmware programs as scenario nodes: ``joint_ctrl`` (native),
``arm_node`` running the real joint board's ``build/arm/joint_ctrl.elf``
(``--firmware arm``: the board's encoder timer, halls, ADC and PWM fed by the
plant through the emulated peripherals) and ``arm_joint_pil`` (``arm_node``
under that name) running the processor-in-the-loop ``joint_ctrl_pil.elf``
(``--firmware arm-pil``: the plant's sensor frames over CAN to the image)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from hil_bridge.errors import ConfigError
from hil_bridge.scenario import Node, Scenario
from hil_bridge.vehicles import Program, opt_str
from hil_bridge.vehicles.firmware import ARM, NATIVE, arm_image
from hil_bridge.vehicles.firmware import FIRMWARES as BASE_FIRMWARES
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


#: the processor-in-the-loop joint image (sensors over CAN, board model inside)
ARM_PIL = "arm-pil"
#: ``--firmware`` choices of the youBot kinds: native, the real-board image, the PIL image
FIRMWARES = (*BASE_FIRMWARES, ARM_PIL)


def _arm_argv(n: Node, run_dir: Path, image: str, choice: str) -> list[str]:
    """A joint image on ``arm_node``: the board straps say the joint, flash sectors
    1-2 in ``RUN/NAME.flash`` (or the node's ``flash`` option), the CPU load and
    counters to ``RUN/NAME.arm.json``, the fault options as given."""
    opts = dict(n.options)
    argv = ["--elf", str(opts.pop("elf", None) or arm_image(image, choice)),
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


def arm_joint_argv(n: Node, run_dir: Path) -> list[str]:
    """The real-board image: the plant's joint I/O through the emulated peripherals."""
    return [*_arm_argv(n, run_dir, "joint_ctrl", ARM), "--joint-io"]


def arm_pil_argv(n: Node, run_dir: Path) -> list[str]:
    """The processor-in-the-loop image: the plant's sensor frames to its bxCAN."""
    return _arm_argv(n, run_dir, "joint_ctrl_pil", ARM_PIL)


def arm_joint_filter(n: Node) -> str | None:
    """The native joint's hub filter, for the same frames (None with its own flash file)."""
    return None if "flash" in n.options else joint_port_filter(n)


ARM_JOINT = Program("arm_node", "joint", argv=arm_joint_argv, port_filter=arm_joint_filter)
ARM_JOINT_PIL = Program("arm_joint_pil", "joint", argv=arm_pil_argv, port_filter=arm_joint_filter)
#: the joint program of each ``--firmware`` choice
JOINT_PROGRAMS = {NATIVE: JOINT_CTRL, ARM: ARM_JOINT, ARM_PIL: ARM_JOINT_PIL}


def with_firmware(scn: Scenario, firmware: str) -> Scenario:
    """The scenario with every joint node on ``firmware`` (``native``: unchanged).

    :raises ConfigError: for an unknown choice.
    """
    if firmware not in FIRMWARES:
        raise ConfigError(f"--firmware: want one of {', '.join(FIRMWARES)}, got {firmware!r}")
    if firmware == NATIVE:
        return scn
    prog = JOINT_PROGRAMS[firmware].name
    nodes = [replace(n, program=prog) if n.program == JOINT_CTRL.name else n for n in scn.nodes]
    return replace(scn, nodes=nodes)
