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
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from hil_bridge import callgrind, netns, scenario
from hil_bridge.bus import release_base, run_base
from hil_bridge.errors import RunError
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
    callgrind.add_arguments(p)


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


#: the report's order of the processes counted by ``--callgrind``
CG_ORDER = ("plant", "flight_ctrl", "host")


def _callgrind(args: argparse.Namespace) -> dict[str, Any]:
    """Instructions per plant tick of each process: a long and a 1 s run, differenced."""
    r = callgrind.measure(lambda d, _cg: _mission_rtf(d, None), args.duration_s,
                          args.callgrind_keep, order=CG_ORDER)
    return {"mission": str(MISSION.relative_to(REPO)), "duration_s": args.duration_s, **r}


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
    callgrind.check(args)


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
        return callgrind.describe(f"helicopter mission {r['mission']}", r)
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
