"""Scenario kinds: a scenario's ``kind`` selects the runner module
``hil_bridge.kinds.<kind>`` (``-`` read as ``_``).

A runner module defines ``run(scenario, out_dir, args) -> dict`` (the summary
it wrote to ``out_dir/summary.json``) and optionally
``add_arguments(parser)`` for options only that kind takes (``hil run
heli-mission --mission FILE``: the ``heli`` kind adds ``--mission``).
"""

from __future__ import annotations

import importlib
import pkgutil
from types import ModuleType

from hil_bridge.errors import ConfigError


def names() -> list[str]:
    """The kinds installed."""
    return sorted(m.name.replace("_", "-") for m in pkgutil.iter_modules(__path__))


def get(kind: str) -> ModuleType:
    """The runner module of a kind.

    :raises ConfigError: when there is none.
    """
    mod_name = f"hil_bridge.kinds.{kind.replace('-', '_')}"
    try:
        mod = importlib.import_module(mod_name)
    except ModuleNotFoundError as exc:
        if exc.name != mod_name:
            raise
        raise ConfigError(
            f"scenario kind {kind!r}: no runner {mod_name} (known: {', '.join(names())})"
        ) from None
    if not hasattr(mod, "run"):
        raise ConfigError(f"scenario kind {kind!r}: {mod_name} has no run()")
    return mod
