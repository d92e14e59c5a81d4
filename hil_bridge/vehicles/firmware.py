"""What every vehicle's ``--firmware`` option shares: the choices, the ARM images
``make firmware`` writes and the load figures ``arm_node --stats`` leaves
(docs/board.md "The image in the loop")."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hil_bridge.errors import ConfigError
from hil_bridge.paths import build_dir

#: the native build for Linux (the default)
NATIVE = "native"
#: the flashed image of the real board on an emulated STM32F407
ARM = "arm"
#: ``--firmware`` choices every vehicle has
FIRMWARES = (NATIVE, ARM)


def arm_image(name: str, choice: str = ARM) -> Path:
    """``build/arm/NAME.elf``, the image ``make firmware`` writes.

    :param choice: the ``--firmware`` choice that needs it (for the message)
    :raises ConfigError: when it was not built.
    """
    elf = build_dir() / "arm" / f"{name}.elf"
    if not elf.is_file():
        raise ConfigError(f"--firmware {choice}: {elf} is missing (run make firmware)")
    return elf


def arm_loads(run_dir: Path) -> dict[str, dict[str, Any]]:
    """Each ARM node's ``RUN/NAME.arm.json`` (``arm_node --stats``), by node name."""
    out: dict[str, dict[str, Any]] = {}
    for p in sorted(run_dir.glob("*.arm.json")):
        out[p.name[: -len(".arm.json")]] = json.loads(p.read_text())
    return out
