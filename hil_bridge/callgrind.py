"""Instructions per plant tick of each process of a lockstep run (``hil bench heli |
youbot | robot --callgrind``).

A run is made twice, long and short, with every process (the plant, each node, the
host in its own interpreter: ``HIL_HOST_EXEC=1``) under ``valgrind
--tool=callgrind``; the difference of the two runs' counts over the difference of
their plant ticks is each process's ``ir_per_tick``, with start-up and teardown
cancelled out. Processes are grouped by role: ``plant``, ``host`` and the node's
program (``joint_ctrl``, ``robot_ctrl``, ``flight_ctrl``); a role of several
processes reports the mean per process and their number.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from hil_bridge.errors import ConfigError, MissingDependencyError, RunError

#: wall time the lockstep waits for a participant under valgrind (it runs ~50x slower)
CG_WAIT_S = 600
#: exec valgrind on the child's argv without its ``--watch-pid`` options: valgrind 3.19
#: does not know pidfd_open (syscall 434), and the watch only guards a dead parent
CG_EXEC = ('vg=$1; shift; n=$#; i=0; skip=0; for a; do i=$((i+1)); '
           'if [ $skip = 1 ]; then skip=0; elif [ "$a" = --watch-pid ]; then skip=1; '
           'else set -- "$@" "$a"; fi; done; shift $n; exec "$vg" "$@"')


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``--callgrind`` and ``--callgrind-keep DIR``."""
    p.add_argument("--callgrind", action="store_true",
                   help="count instructions per tick of each process (valgrind) instead of "
                        "timing")
    p.add_argument("--callgrind-keep", type=Path, default=None, metavar="DIR",
                   help="with --callgrind: keep the long run's callgrind files (plant.cg, "
                        "host.cg, one per node) in DIR for callgrind_annotate")


def check(args: argparse.Namespace) -> None:
    """:raises ConfigError: ``--callgrind-keep`` without ``--callgrind``."""
    if getattr(args, "callgrind_keep", None) and not args.callgrind:
        raise ConfigError("--callgrind-keep needs --callgrind")


def role_of(child: Any) -> str:
    """``plant``, ``host``, or a node's program (the basename of its executable)."""
    if child.role in ("plant", "host"):
        return str(child.role)
    return Path(child.argv[0]).name


@contextlib.contextmanager
def under_callgrind(cg_dir: Path, roles: dict[str, str]) -> Iterator[None]:
    """Every run started inside runs each process under callgrind, writing
    ``cg_dir/NAME.cg``; ``roles`` is filled with child name -> :func:`role_of`."""
    from hil_bridge import run as run_mod

    vg = shutil.which("valgrind")
    if vg is None:
        raise MissingDependencyError("valgrind not found (apt-get install valgrind)")
    orig = run_mod.build_children

    def wrapped(p: Any, run_dir: Path) -> tuple[list[Any], Any]:
        parts, plant = orig(p, run_dir)
        for c in [*parts, plant]:
            roles[c.name] = role_of(c)
            c.argv = ["/bin/sh", "-c", CG_EXEC, "sh", vg, "--tool=callgrind",
                      f"--callgrind-out-file={cg_dir / c.name}.cg", *c.argv]
        plant.argv += ["--hello-timeout-s", str(CG_WAIT_S), "--deadline-ms",
                       str(CG_WAIT_S * 1000)]
        return parts, plant

    old_exec = os.environ.get("HIL_HOST_EXEC")
    os.environ["HIL_HOST_EXEC"] = "1"  # the host in its own (counted) interpreter, not forked
    run_mod.build_children = wrapped
    exit_s = run_mod.PARTICIPANT_EXIT_S
    run_mod.PARTICIPANT_EXIT_S = CG_WAIT_S  # valgrind writes its counts as a process ends
    try:
        yield
    finally:
        run_mod.build_children = orig
        run_mod.PARTICIPANT_EXIT_S = exit_s
        if old_exec is None:
            os.environ.pop("HIL_HOST_EXEC", None)
        else:
            os.environ["HIL_HOST_EXEC"] = old_exec


def read_total(f: Path) -> int:
    """The instruction count of one callgrind file.

    :raises RunError: no file or no count in it."""
    m = re.search(r"^(?:summary|totals):\s*(\d+)", f.read_text(), re.M) if f.exists() else None
    if m is None:
        raise RunError(f"callgrind wrote no count for {f.stem} ({f})")
    return int(m.group(1))


#: one run under callgrind: (sim duration s, the callgrind folder) -> its summary
#: (with ``sim_time_s`` or ``ticks``; ``outcome`` if it has one)
RunFn = Callable[[float, Path], dict[str, Any]]


def _one(run: RunFn, duration_s: float, cg_dir: Path, tick_s: float) -> dict[str, Any]:
    roles: dict[str, str] = {}
    with under_callgrind(cg_dir, roles):
        s = run(duration_s, cg_dir)
    ir = {name: read_total(cg_dir / f"{name}.cg") for name in roles}
    ticks = int(s["ticks"]) if "ticks" in s else int(round(float(s["sim_time_s"]) / tick_s))
    return {"ir": ir, "roles": roles, "ticks": ticks, "outcome": s.get("outcome")}


def measure(run: RunFn, duration_s: float, keep: Path | None, tick_s: float = 0.001,
            short_s: float = 1.0, order: tuple[str, ...] = ()) -> dict[str, Any]:
    """``run`` twice (``duration_s`` and ``short_s``) under callgrind; Ir per plant tick.

    :param keep: the folder for the long run's files (else a temporary one).
    :param order: roles listed first in the report (the rest follow by name).
    :returns: ``ir_per_tick`` (role -> per process), ``processes`` (role -> number),
        ``ir_per_tick_total`` (every process), ``ir_per_tick_by_process``, the ticks and
        each run's raw counts by role.
    """
    with tempfile.TemporaryDirectory(prefix="hil-callgrind-") as tmp:
        runs = []
        for i, d in enumerate((duration_s, short_s)):
            cg = keep if i == 0 and keep else Path(tmp) / str(i)
            cg.mkdir(parents=True, exist_ok=True)
            runs.append(_one(run, d, cg, tick_s))
    long, short = runs
    dt = long["ticks"] - short["ticks"]
    if dt <= 0:
        raise RunError(f"--callgrind: the {duration_s} s run is not longer than {short_s} s")
    by_proc = {n: round((long["ir"][n] - short["ir"].get(n, 0)) / dt) for n in long["ir"]}
    roles: dict[str, list[str]] = {}
    for n, r in long["roles"].items():
        roles.setdefault(r, []).append(n)
    keys = [r for r in order if r in roles] + sorted(r for r in roles if r not in order)

    def by_role(ir: dict[str, int]) -> dict[str, int]:
        return {r: sum(ir.get(n, 0) for n in roles[r]) for r in keys}

    return {"ticks": long["ticks"], "ticks_short_run": short["ticks"],
            "outcome": long["outcome"],
            "ir_per_tick": {r: round(sum(by_proc[n] for n in roles[r]) / len(roles[r]))
                            for r in keys},
            "processes": {r: len(roles[r]) for r in keys},
            "ir_per_tick_total": sum(by_proc.values()),
            "ir_per_tick_by_process": by_proc,
            "ir_long_run": by_role(long["ir"]), "ir_short_run": by_role(short["ir"])}


def describe(title: str, r: dict[str, Any]) -> str:
    """The table: one line per role (``xN, each`` for several processes), the total."""
    lines = [f"{title}: instructions per 1 ms plant tick (callgrind, {r['ticks']} - "
             f"{r['ticks_short_run']} ticks)"]
    n = r.get("processes", {})
    for k, v in r["ir_per_tick"].items():
        label = f"{k} (x{n[k]}, each)" if n.get(k, 1) > 1 else k
        lines.append(f"{label:22s} {v:12,d}")
    lines.append(f"{'total':22s} {r['ir_per_tick_total']:12,d}")
    return "\n".join(lines)
