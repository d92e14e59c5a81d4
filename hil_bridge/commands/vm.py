"""``hil vm [--vcan N] [--timeout S] [--kvm] -- CMD...``: run CMD in a VM with real vcan."""

from __future__ import annotations

import argparse

from hil_bridge import vm
from hil_bridge.errors import ConfigError


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hil vm``."""
    p = sub.add_parser(
        "vm",
        help="run a command in a virtme-ng VM with vcan, can-raw, can-gw (returns its status)",
        description=(
            "Boot this machine's root filesystem with Debian's linux-image-amd64 kernel "
            "(virtme-ng, QEMU TCG), create vcan0..vcan{N-1} and can0..can7, put lo up with "
            "224.0.0.0/4, and run CMD from the repo. The exit status is CMD's."
        ),
    )
    p.add_argument("--vcan", type=int, default=64, metavar="N",
                   help="create vcan0..vcan{N-1} (default 64)")
    p.add_argument("--timeout", type=float, default=1800.0, metavar="S",
                   help="wall-clock limit for boot and command in seconds (default 1800)")
    p.add_argument("--memory", default="2G", help="guest memory (default 2G)")
    p.add_argument("--kvm", action="store_true",
                   help="use KVM if a short probe boot succeeds (TCG otherwise)")
    p.add_argument("cmd", nargs=argparse.REMAINDER, help="-- CMD [ARGS...]")
    p.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    cmd = list(args.cmd)
    if cmd and cmd[0] == "--":
        cmd = cmd[1:]
    if not cmd:
        raise ConfigError("no command given: hil vm [--vcan N] [--timeout S] -- CMD...")
    use_kvm = bool(args.kvm) and vm.kvm_works()
    return vm.run(cmd, n_vcan=args.vcan, timeout_s=args.timeout, memory=args.memory, kvm=use_kvm)
