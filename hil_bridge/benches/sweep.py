"""Sweeps on Dask: runs/min with 1 and 2 workers beside the serial loop's cost.

One call measures, on this machine, for the fixed sweep ``examples/sweeps/bench.toml``
(24 short youbot-ptp runs):

* ``single_run_wall_s``: one run's wall time done as a serial loop would (the same
  job as a worker's: ``tools/in_netns`` + the run + its folder packed), no Dask;
  the median of 3 runs per round, as the run's placement chose;
* ``serial_loop_s`` = single_run_wall_s x the run count: what a loop costs;
* per worker count N (1, 2): ``sweep_s_wN`` (submit to last result, the cluster up),
  ``startup_s_wN`` (the embedded cluster's start and stop), ``runs_per_min_wN``,
  ``speedup_vs_serial_wN`` = serial_loop_s / sweep_s_wN, ``job_wall_s_wN`` (median
  per-run cost on a worker), ``overhead_per_run_s_wN`` = (sweep_s x N - the jobs'
  walls) / runs (Dask's own cost per run and the idle time);
* ``speedup_2_vs_1`` and ``target_speedup_vs_serial_w2`` (1.6) with ``meets_target``;
* ``same_bus_hashes``: every run's bus-log hash equal with 1 and 2 workers.

``--repeat R`` rounds of [3 serial runs, the 1-worker sweep, the 2-worker sweep],
interleaved, each figure the median over the rounds; ``load_average_start_end``
says how busy the machine was.

Embedded workers pin their runs each to its own CPU (``cpu_placement`` says
which); the machine is shared, so the figures vary from call to call: compare the
ones of one call.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from hil_bridge import cluster, sweep
from hil_bridge.errors import RunError
from hil_bridge.paths import REPO

BENCH = REPO / "examples" / "sweeps" / "bench.toml"
TARGET_SPEEDUP_W2 = 1.6
WORKERS = (1, 2)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``--repeat``."""
    p.add_argument("--repeat", type=int, default=1,
                   help="rounds of [3 serial runs, 1 worker, 2 workers]; medians reported")


def _hashes(done: dict[str, cluster.Done], tmp: Path) -> dict[str, str | None]:
    out = {}
    for name, d in sorted(done.items()):
        if d.result is None:
            raise RunError(f"hil bench sweep: run {name} lost: {d.lost}")
        rd = tmp / name
        cluster.unpack(d.result["tar"], rd)
        out[name] = sweep.bus_hash(rd)
    return out


def _single(runs: list[sweep.Run]) -> tuple[list[float], Any]:
    """Wall times of ``runs`` one after another, as a serial loop does them."""
    out, place = [], None
    for r in runs:
        t0 = time.perf_counter()
        res = cluster.execute(r.job)
        out.append(time.perf_counter() - t0)
        if res["answer"] is None or res["answer"].get("error"):
            raise RunError(f"hil bench sweep: the single run failed: {res['stderr'][-300:]}")
        place = (res["answer"]["summary"] or {}).get("cpu_placement")
    return out, place


def _sweep(jobs: dict[str, dict[str, Any]], w: int) -> tuple[float, float, list[float],
                                                              dict[str, cluster.Done]]:
    t0 = time.perf_counter()
    with cluster.client(None, w) as c:
        t1 = time.perf_counter()
        done = cluster.run_jobs(c, jobs, progress=False, what="bench")
        t2 = time.perf_counter()
    t3 = time.perf_counter()
    walls = [d.result["wall_s"] for d in done.values() if d.result]
    return t2 - t1, (t1 - t0) + (t3 - t2), walls, done


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Measure (each run in its own namespace: no tools/in_netns needed around it):
    ``--repeat`` rounds of [3 serial single runs, the sweep with 1 worker, with 2],
    interleaved so that a change of the machine's load hits all alike; medians."""
    sw = sweep.load(BENCH)
    jobs = {r.name: r.job for r in sw.runs}
    n = len(jobs)
    singles: list[float] = []
    got: dict[int, list[tuple[float, float, list[float]]]] = {w: [] for w in WORKERS}
    hashes: dict[int, dict[str, str | None]] = {}
    place = None
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="hil-bench-sweep-") as tmp:
        for rep in range(max(1, args.repeat)):
            s, place = _single(sw.runs[3 * rep: 3 * rep + 3] or sw.runs[:3])
            singles += s
            for w in WORKERS:
                el, start, walls, done = _sweep(jobs, w)
                got[w].append((el, start, walls))
                h = _hashes(done, Path(tmp) / f"r{rep}w{w}")
                if hashes.setdefault(w, h) != h:
                    raise RunError(f"hil bench sweep: {w} worker(s): bus hashes differ "
                                   f"between rounds")
    single = statistics.median(singles)
    out: dict[str, Any] = {
        "sweep": str(BENCH.relative_to(REPO)), "runs": n, "rounds": max(1, args.repeat),
        "cpus": len(os.sched_getaffinity(0)),
        "load_average_start_end": [round(load0, 1), round(os.getloadavg()[0], 1)],
        "single_run_wall_s": round(single, 3), "serial_loop_s": round(single * n, 2),
        "serial_cpu_placement": place, "transport": "udp_multicast (each run's loopback)",
        "cpu_placement": "embedded worker k pins its runs to CPU k",
        "target_speedup_vs_serial_w2": TARGET_SPEEDUP_W2}
    for w in WORKERS:
        el = statistics.median(g[0] for g in got[w])
        walls = [x for g in got[w] for x in g[2]]
        out.update({
            f"sweep_s_w{w}": round(el, 2),
            f"startup_s_w{w}": round(statistics.median(g[1] for g in got[w]), 2),
            f"runs_per_min_w{w}": round(n / el * 60, 1),
            f"speedup_vs_serial_w{w}": round(single * n / el, 2),
            f"job_wall_s_w{w}": round(statistics.median(walls), 3),
            f"overhead_per_run_s_w{w}": round(
                statistics.median((g[0] * w - sum(g[2])) / n for g in got[w]), 3)})
    out["speedup_2_vs_1"] = round(out["sweep_s_w1"] / out["sweep_s_w2"], 2)
    out["meets_target"] = out["speedup_vs_serial_w2"] >= TARGET_SPEEDUP_W2
    out["same_bus_hashes"] = hashes[1] == hashes[2] and all(hashes[1].values())
    return out


def describe(r: dict[str, Any]) -> str:
    """Each sweep's figures beside the serial loop of the same call."""
    lines = [f"{r['runs']} runs ({r['sweep']}), {r['cpus']} CPUs, load "
             f"{r['load_average_start_end']}, {r['rounds']} round(s); one run "
             f"{r['single_run_wall_s']:.2f} s wall: a serial loop {r['serial_loop_s']:.1f} s",
             f"{'workers':>8s} {'sweep s':>8s} {'runs/min':>9s} {'vs serial':>10s} "
             f"{'job s':>7s} {'ovh/run s':>10s} {'startup s':>10s}"]
    for w in WORKERS:
        lines.append(f"{w:>8d} {r[f'sweep_s_w{w}']:>8.1f} {r[f'runs_per_min_w{w}']:>9.1f} "
                     f"{r[f'speedup_vs_serial_w{w}']:>9.2f}x {r[f'job_wall_s_w{w}']:>7.2f} "
                     f"{r[f'overhead_per_run_s_w{w}']:>10.3f} {r[f'startup_s_w{w}']:>10.1f}")
    lines.append(f"2 vs 1 worker {r['speedup_2_vs_1']:.2f}x; target 2 workers >= "
                 f"{r['target_speedup_vs_serial_w2']}x the serial loop: "
                 f"{'met' if r['meets_target'] else 'NOT met'}; bus hashes 1 = 2 workers: "
                 f"{r['same_bus_hashes']}")
    return "\n".join(lines)
