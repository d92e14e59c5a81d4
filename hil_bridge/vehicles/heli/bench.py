"""The helicopter: a 60 s FCL mission in lockstep beside the bare transport limit.

* ``real_time_factor``: ``hil run heli-mission`` on ``examples/minute.fcl`` for 60 s
  of sim time (plant with the ODE helicopter, ``flight_ctrl`` every 10 ticks, the
  Python host participant every 0.5 s), sim time / wall time of the plant's tick
  loop; the median of ``--repeat`` interleaved runs;
* ``limit_real_time_factor``: ``lockstep_probe --nodes 1 --down 6 --up 2 --batch 1`` (per
  flight period: 5 sensor frames + SIM_TICK down, HELI_ACT + SIM_ACK up, no work),
  one probe round trip per 10 ms of sim time; the host's 120 round trips a minute
  are not in it;
* ``fraction_of_limit`` = real_time_factor / limit_real_time_factor;
* ``*_one_cpu``: the same with every process pinned to ``--cpu`` (default 0);
* ``in_process_real_time_factor``: ``heli_loop`` (flight_ctrl + helicopter linked in
  one process, no bus): what the control and physics work alone allow.

``--callgrind`` instead counts instructions: the same mission with the plant,
``flight_ctrl`` and the host (``HIL_HOST_EXEC=1``: its own interpreter) each under
``valgrind --tool=callgrind``, run twice (``--duration-s`` and 1 s); the difference
of the two runs' counts over the difference of their plant ticks is each process's
``ir_per_tick`` with start-up and teardown cancelled out; ``--callgrind-keep DIR``
keeps the long run's files (``DIR/plant.cg`` ...) for ``callgrind_annotate``.

Runs inside a loopback-only network namespace (re-executes itself there).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from hil_bridge import netns, scenario
from hil_bridge.bus import release_base, run_base
from hil_bridge.errors import ConfigError, MissingDependencyError, RunError
from hil_bridge.run import executable
from hil_bridge.scenario import REPO

MISSION = REPO / "examples" / "minute.fcl"
PARAMS = REPO / "plant" / "params" / "helicopter.params"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``--duration-s``, ``--repeat``, ``--cpu``."""
    p.add_argument("--duration-s", type=float, default=60.0, help="sim time of the mission run")
    p.add_argument("--repeat", type=int, default=3,
                   help="runs of each measurement, interleaved; the median is reported")
    p.add_argument("--cpu", type=int, default=0,
                   help="the CPU of the one-CPU measurement (default 0)")
    p.add_argument("--callgrind", action="store_true",
                   help="count instructions per tick of the plant, flight_ctrl and the host "
                        "(valgrind) instead of timing")
    p.add_argument("--callgrind-keep", type=Path, default=None, metavar="DIR",
                   help="with --callgrind: keep the long run's callgrind files (plant.cg, fc.cg, "
                        "host.cg) in DIR for callgrind_annotate")


def _mission_rtf(duration_s: float, cpu: int | None) -> dict[str, Any]:
    from hil_bridge.vehicles import RunOptions
    from hil_bridge.vehicles.heli.kind import HeliOptions, run_mission

    scn = scenario.load("heli-mission", [f"duration_s={duration_s}", 'outputs.bus_log="none"',
                                         "outputs.plots=false"])
    with tempfile.TemporaryDirectory(prefix="hil-bench-heli-") as tmp:
        s = run_mission(scn, RunOptions(out=Path(tmp), quiet=True, cpu=cpu),
                        HeliOptions(mission=MISSION, no_plots=True))
    return {"real_time_factor": s["real_time_factor"], "outcome": s["outcome"],
            "points_reached": s["points_reached"], "sim_time_s": s["sim_time_s"],
            "wall_time_s": s["wall_time_s"]}


#: the processes counted by ``--callgrind``: Child.name -> report key
CG_ROLES = {"plant": "plant", "fc": "flight_ctrl", "host": "host"}
#: wall time the lockstep waits for a participant under valgrind (it runs ~50x slower)
CG_WAIT_S = 600
#: exec valgrind on the child's argv without its ``--watch-pid`` options: valgrind 3.19
#: does not know pidfd_open (syscall 434), and the watch only guards a dead parent
CG_EXEC = ('vg=$1; shift; n=$#; i=0; skip=0; for a; do i=$((i+1)); '
           'if [ $skip = 1 ]; then skip=0; elif [ "$a" = --watch-pid ]; then skip=1; '
           'else set -- "$@" "$a"; fi; done; shift $n; exec "$vg" "$@"')


def _callgrind_run(duration_s: float, cg_dir: Path) -> dict[str, Any]:
    """One mission with every process under callgrind: Ir per process, plant ticks."""
    from hil_bridge import run as run_mod

    vg = shutil.which("valgrind")
    if vg is None:
        raise MissingDependencyError("valgrind not found (apt-get install valgrind)")
    orig = run_mod.build_children

    def wrapped(p: Any, run_dir: Path) -> tuple[list[Any], Any]:
        parts, plant = orig(p, run_dir)
        for c in [*parts, plant]:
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
        s = _mission_rtf(duration_s, None)
    finally:
        run_mod.build_children = orig
        run_mod.PARTICIPANT_EXIT_S = exit_s
        if old_exec is None:
            os.environ.pop("HIL_HOST_EXEC", None)
        else:
            os.environ["HIL_HOST_EXEC"] = old_exec
    ir: dict[str, int] = {}
    for name, key in CG_ROLES.items():
        f = cg_dir / f"{name}.cg"
        m = re.search(r"^(?:summary|totals):\s*(\d+)", f.read_text(), re.M) if f.exists() else None
        if m is None:
            raise RunError(f"callgrind wrote no count for {name} ({f})")
        ir[key] = int(m.group(1))
    return {"ir": ir, "ticks": int(round(float(s["sim_time_s"]) / 0.001)),
            "outcome": s["outcome"]}


def _callgrind(args: argparse.Namespace) -> dict[str, Any]:
    """Instructions per plant tick of each process: a long and a 1 s run, differenced."""
    with tempfile.TemporaryDirectory(prefix="hil-bench-heli-cg-") as tmp:
        runs = []
        for i, d in enumerate((args.duration_s, 1.0)):
            cg = args.callgrind_keep if i == 0 and args.callgrind_keep else Path(tmp) / str(i)
            cg.mkdir(parents=True, exist_ok=True)
            runs.append(_callgrind_run(d, cg))
    long, short = runs
    dt = long["ticks"] - short["ticks"]
    if dt <= 0:
        raise RunError(f"--callgrind: the {args.duration_s} s run is not longer than 1 s")
    per = {k: round((long["ir"][k] - short["ir"][k]) / dt) for k in CG_ROLES.values()}
    return {"mission": str(MISSION.relative_to(REPO)), "duration_s": args.duration_s,
            "ticks": long["ticks"], "ticks_short_run": short["ticks"],
            "outcome": long["outcome"], "ir_per_tick": per,
            "ir_per_tick_total": sum(per.values()),
            "ir_long_run": long["ir"], "ir_short_run": short["ir"]}


def _probe(ticks: int, cpu: int | None) -> dict[str, Any]:
    base = run_base("udp_multicast")
    try:
        argv = [str(executable("lockstep_probe")), "--nodes", "1", "--down", "6", "--up", "2",
                "--ticks", str(ticks), "--base", base, "--batch", "1"]  # as the run's ports
        if cpu is not None:
            argv += ["--pin-cpu", str(cpu)]
        r = subprocess.run(argv, capture_output=True, text=True, timeout=120)
        if r.returncode != 0:
            raise RunError(f"lockstep_probe failed ({r.returncode}): {r.stderr.strip()}")
        return json.loads(r.stdout.strip().splitlines()[-1])
    finally:
        release_base(base)


def _in_process(duration_s: float) -> float | None:
    try:
        exe = executable("heli_loop")
    except Exception:  # noqa: BLE001 - optional figure: the test binary may not be built
        return None
    t0 = time.perf_counter()
    r = subprocess.run([str(exe), "--params", str(PARAMS), "--mission", str(MISSION),
                        "--duration-s", repr(duration_s)], capture_output=True, text=True,
                       timeout=300)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise RunError(f"heli_loop failed ({r.returncode}): {r.stderr.strip()}")
    m = [tok for tok in r.stdout.split() if tok.startswith("t_end=")]
    sim = float(m[0].split("=")[1]) if m else duration_s
    return sim / wall


def _check(args: argparse.Namespace) -> None:
    if args.callgrind_keep and not args.callgrind:
        raise ConfigError("--callgrind-keep needs --callgrind")


def _measure(args: argparse.Namespace) -> dict[str, Any]:
    _check(args)
    if args.callgrind:
        return _callgrind(args)
    ticks = int(round(args.duration_s / 0.01))
    out: dict[str, Any] = {
        "mission": str(MISSION.relative_to(REPO)),
        "duration_s": args.duration_s,
        "repeat": args.repeat,
        "cpu": args.cpu,
        "target_real_time_factor": 100.0,
    }
    # unpinned, then every process on one CPU (cross-CPU wake-ups dominate on this VM)
    for tag, cpu in (("", None), ("_one_cpu", args.cpu)):
        rtf: list[float] = []
        lim: list[float] = []
        last: dict[str, Any] = {}
        for _ in range(max(1, args.repeat)):  # interleaved: load changes hit both
            last = _mission_rtf(args.duration_s, cpu)
            rtf.append(float(last["real_time_factor"]))
            lim.append(float(_probe(ticks, cpu)["ticks_per_s"]) * 0.010)
        r, limit = statistics.median(rtf), statistics.median(lim)
        out[f"real_time_factor{tag}"] = round(r, 2)
        out[f"real_time_factor_runs{tag}"] = [round(x, 2) for x in rtf]
        out[f"limit_real_time_factor{tag}"] = round(limit, 2)
        out[f"limit_real_time_factor_runs{tag}"] = [round(x, 2) for x in lim]
        out[f"fraction_of_limit{tag}"] = round(r / limit, 3) if limit > 0 else None
        out[f"outcome_last_run{tag}"] = last.get("outcome")
    # the faster configuration (`hil run` picks by a cached probe: hil_bridge.placement)
    best = max(("", "_one_cpu"), key=lambda t: out[f"real_time_factor{t}"])
    out["best_configuration"] = "one_cpu" if best else "unpinned"
    out["best_real_time_factor"] = out[f"real_time_factor{best}"]
    out["best_fraction_of_limit"] = out[f"fraction_of_limit{best}"]
    out["in_process_real_time_factor"] = _round(_in_process(args.duration_s))
    return out


def _round(v: float | None) -> float | None:
    return None if v is None else round(v, 1)


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Measure (inside a private netns: re-executes itself there when not in one)."""
    _check(args)
    if netns.in_private_netns():
        return _measure(args)
    argv = [sys.executable, "-m", "hil_bridge.vehicles.heli.bench", "--duration-s",
            repr(args.duration_s), "--repeat", str(args.repeat), "--cpu", str(args.cpu)]
    if args.callgrind:
        argv.append("--callgrind")
    if args.callgrind_keep:
        argv += ["--callgrind-keep", str(args.callgrind_keep.resolve())]
    r = netns.run_in_netns(argv, capture_output=True, text=True,
                           timeout=7200 if args.callgrind else 900)
    if r.returncode != 0:
        raise RunError(f"hil bench heli failed in the netns: {r.stderr.strip()}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def describe(r: dict[str, Any]) -> str:
    """The mission's real-time factor beside the bare limit of the same shape."""
    if "ir_per_tick" in r:
        per = r["ir_per_tick"]
        lines = [f"helicopter mission {r['mission']}: instructions per 1 ms plant tick "
                 f"(callgrind, {r['ticks']} - {r['ticks_short_run']} ticks)"]
        lines += [f"{k:12s} {v:12,d}" for k, v in per.items()]
        lines.append(f"{'total':12s} {r['ir_per_tick_total']:12,d}")
        return "\n".join(lines)
    rows = [("real_time_factor (lockstep: plant + flight_ctrl + host)", "real_time_factor"),
            ("limit_real_time_factor (lockstep_probe 1 node, 6 down 2 up)",
             "limit_real_time_factor"),
            ("fraction_of_limit", "fraction_of_limit")]
    lines = [f"helicopter mission {r['mission']}, {r['duration_s']:.0f} s sim, median of "
             f"{r['repeat']}",
             f"{'':60s} {'unpinned':>9s} {'one CPU':>9s}"]
    for label, key in rows:
        lines.append(f"{label:60s} {r[key]:9.3g} {r[key + '_one_cpu']:9.3g}")
    ip = r["in_process_real_time_factor"]
    lines.append(f"{'in_process_real_time_factor (heli_loop, no bus)':60s} "
                 f"{ip if ip is not None else float('nan'):9.3g}")
    lines.append(f"{'target':60s} {r['target_real_time_factor']:9.3g}")
    if "best_configuration" in r:
        lines.append(f"{'faster configuration':60s} {r['best_configuration']:>9s} "
                     f"{r['best_real_time_factor']:9.3g}")
    return "\n".join(lines)


def main() -> int:
    """``python -m hil_bridge.vehicles.heli.bench``: the measurement as one JSON line."""
    p = argparse.ArgumentParser(prog="hil bench heli")
    add_arguments(p)
    print(json.dumps(_measure(p.parse_args())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
