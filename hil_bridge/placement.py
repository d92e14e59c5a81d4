"""Where a lockstep run's processes go: all on one CPU, or left to the scheduler.

Which is faster depends on the machine: on one, same-CPU wake-ups beat cross-CPU
ones; on another (issue 16 item 8) the pinned run is 1.4x slower. So ``hil run``
measures once: ``lockstep_probe`` in a run's shape (1 master + 5 ports, batched)
pinned and unpinned, interleaved, median ``us_per_tick`` of each, and keeps the
faster. The answer is cached per machine and build in
``${XDG_CACHE_HOME:-~/.cache}/hil/cpu_placement.json`` (with the load average it
was measured at: one taken on a busy machine is measured again once the machine
is quiet; delete the file to measure again).

An shm run (``--transport shm``) is measured with the shm probe and cached under its
own key (shm hand-offs favour other placements than udp's).

Overrides: ``--cpu N`` (one CPU, N), ``--cpu -1`` (unpinned), and the environment
variable ``HIL_CPU_PLACEMENT`` = ``one-cpu`` | ``unpinned`` (tests and benches
that need a fixed placement; no measurement). A realtime run is never pinned.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import statistics
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_bridge import bus, netns
from hil_bridge.errors import ConfigError, HilError
from hil_bridge.run import default_pin_cpu, executable

ONE_CPU = "one-cpu"
UNPINNED = "unpinned"
MODES = (ONE_CPU, UNPINNED)
ENV = "HIL_CPU_PLACEMENT"
#: the probe's shape: a youbot-ptp run (5 joint ports, TICK + JOINT_SENSE down,
#: two frames up per port, batched node ports)
PROBE_ARGS = ("--nodes", "5", "--down", "2", "--up", "2", "--batch", "1")
PROBE_TICKS = 2000
PROBE_ROUNDS = 3
#: what changes the answer: the executables the run's timing depends on
TIMED_EXECUTABLES = ("plant", "lockstep_probe")


@dataclass
class Placement:
    """The placement a run uses and why."""

    mode: str
    cpu: int | None
    #: "option", "environment", "realtime", "single-cpu", "measured", "cached", or
    #: "default" (no probe: not built, or outside a loopback-only namespace; one CPU,
    #: as before measuring)
    source: str
    measured_us_per_tick: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """The ``cpu_placement`` entry of ``summary.json``."""
        d: dict[str, Any] = {"mode": self.mode, "cpu": self.cpu, "source": self.source}
        if self.measured_us_per_tick:
            d["measured_us_per_tick"] = dict(self.measured_us_per_tick)
        return d


def cache_path() -> Path:
    """``${XDG_CACHE_HOME:-~/.cache}/hil/cpu_placement.json``."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache")
    return Path(base, "hil", "cpu_placement.json")


def machine_key() -> str:
    """What the measurement holds for: this machine (host, kernel, CPU model, the
    CPUs this process may use) and this build (size and mtime of the timed
    executables)."""
    try:
        model = next((ln.split(":", 1)[1].strip()
                      for ln in Path("/proc/cpuinfo").read_text().splitlines()
                      if ln.startswith("model name")), "")
    except OSError:
        model = ""
    parts = [platform.node(), platform.release(), model,
             ",".join(str(c) for c in sorted(os.sched_getaffinity(0)))]
    for name in TIMED_EXECUTABLES:
        try:
            st = executable(name).stat()
            parts.append(f"{name}:{st.st_size}:{st.st_mtime_ns}")
        except (OSError, HilError):
            parts.append(f"{name}:-")
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:16]


def _probe_us_per_tick(cpu: int | None, base: str) -> float:
    argv = [str(executable("lockstep_probe")), *PROBE_ARGS, "--ticks", str(PROBE_TICKS)]
    # an shm probe names its own segments (the base only holds the monitor's slot)
    argv += (["--transport", "shm"] if base.startswith("shm:") else ["--base", base])
    if cpu is not None:
        argv += ["--pin-cpu", str(cpu)]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=60)
    if r.returncode != 0:
        raise OSError(f"lockstep_probe exited {r.returncode}: {r.stderr.strip()}")
    return float(json.loads(r.stdout)["us_per_tick"])


def measure(cpu: int, rounds: int = PROBE_ROUNDS,
            transport: str = "udp_multicast") -> dict[str, float]:
    """Median ``us_per_tick`` of the probe pinned to ``cpu`` and unpinned (interleaved,
    so a burst of load elsewhere hits both), on the run's transport (udp_multicast or
    shm; socketcan is measured as udp_multicast). Must run in the run's namespace.

    :raises OSError: the probe could not run.
    """
    base = bus.run_base("shm" if transport == "shm" else "udp_multicast")
    try:
        got: dict[str, list[float]] = {ONE_CPU: [], UNPINNED: []}
        for _ in range(rounds):
            got[ONE_CPU].append(_probe_us_per_tick(cpu, base))
            got[UNPINNED].append(_probe_us_per_tick(None, base))
    finally:
        bus.release_base(base)
    return {k: round(statistics.median(v), 2) for k, v in got.items()}


def _read_cache(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _write_cache(path: Path, key: str, entry: dict[str, Any]) -> None:
    """Add ``entry`` under ``key`` (atomic replace; a cache that cannot be written is
    only a lost shortcut)."""
    data = _read_cache(path)
    data[key] = entry
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}")
        tmp.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
        tmp.replace(path)
    except OSError:
        pass


def _load() -> float:
    """The 1-minute load average (-1 if unknown)."""
    try:
        return round(os.getloadavg()[0], 2)
    except OSError:
        return -1.0


def _usable(entry: Any) -> bool:
    """A well-formed cache entry, not one measured on a busy machine that is quiet now
    (a loaded machine favours other placements; measure again when it is quiet)."""
    if not (isinstance(entry, dict) and entry.get("mode") in MODES
            and isinstance(entry.get("measured_us_per_tick"), dict)):
        return False
    ncpu = len(os.sched_getaffinity(0))
    was = entry.get("load_1min", -1.0)
    return not (isinstance(was, (int, float)) and was >= ncpu and 0 <= _load() < ncpu / 2)


def choose(cpu_option: int | None, realtime: bool = False,
           transport: str = "udp_multicast") -> Placement:
    """The placement of a run.

    :param cpu_option: ``--cpu`` as given: None (choose), -1 (unpinned), N (one CPU, N).
    :param realtime: a run paced to the wall clock (never pinned unless asked).
    :param transport: the run's ports: shm is measured (and cached) on its own, the
        others as udp_multicast.
    :raises ConfigError: ``HIL_CPU_PLACEMENT`` is neither mode.
    """
    if cpu_option is not None:
        if cpu_option == -1:
            return Placement(UNPINNED, None, "option")
        return Placement(ONE_CPU, cpu_option, "option")
    if realtime:
        return Placement(UNPINNED, None, "realtime")
    cpu = default_pin_cpu()
    forced = os.environ.get(ENV)
    if forced:
        if forced not in MODES:
            raise ConfigError(f"{ENV}={forced!r}: use {' or '.join(MODES)}")
        if forced == ONE_CPU and cpu is not None:
            return Placement(ONE_CPU, cpu, "environment")
        return Placement(UNPINNED, None, "environment")
    if cpu is None:
        return Placement(UNPINNED, None, "single-cpu")
    path, key = cache_path(), machine_key() + ("-shm" if transport == "shm" else "")
    entry = _read_cache(path).get(key)
    source = "cached"
    if not _usable(entry):
        if not netns.in_private_netns():  # the probe's multicast must not leave
            return Placement(ONE_CPU, cpu, "default")
        try:
            us = measure(cpu, transport="shm") if transport == "shm" else measure(cpu)
        except (OSError, ValueError, KeyError, subprocess.SubprocessError, HilError):
            # no probe (not built, not in a namespace): the historical default
            return Placement(ONE_CPU, cpu, "default")
        entry = {"mode": min(us, key=us.__getitem__), "measured_us_per_tick": us,
                 "load_1min": _load()}
        _write_cache(path, key, entry)
        source = "measured"
    mode = entry["mode"]
    return Placement(mode, cpu if mode == ONE_CPU else None, source,
                     dict(entry["measured_us_per_tick"]))
