"""youBot lockstep run: real-time factor of the full 5-joint run beside the bare transport limit.

The run is ``youbot-ptp`` in v-ramp mode (5 ``joint_ctrl`` with the 50 us
current loop inside each 1 ms tick, the ODE arm, the Python host every
10 ticks) for ``--duration-s`` of simulated time; its real-time factor is the
plant's tick loop (first TICK to STOP). The limit is ``lockstep_probe`` in the
same run with the same shape: 1 master + 5 processes, 2 frames down
(``JOINT_SENSE``, ``SIM_TICK``) and 2 up (``JOINT_DRIVE``, ``SIM_ACK``) per
tick, plus as many frames down as the run's hub delivered application frames
(TMCL, process data, heartbeats) to each joint's port per tick, rounded; no
work. On udp_multicast both use batched ports (one datagram per port per tick
each way); on shm (issue 17) the run's participants and the probe's children use
shm ports (rings in shared memory, futex doorbells), the monitor stays on udp.
Beside them the pipe probe (``lockstep_probe --transport pipe``: 1 master + 5
children, one pipe each way, one 8-byte write per tick each way) is the kernel's
cheapest process hand-off for the shape.

Every figure is the median of ``--repeat`` runs, transports and placements
interleaved in one call (a burst of load elsewhere hits all), measured unpinned
and with every process on one CPU; the top-level figures are the faster
placement on shm, with ``shm_over_udp`` the ratio of the two transports' run RTF
in the same placement.

``--callgrind`` instead counts instructions per tick of each process (the plant,
each ``joint_ctrl``, the host): the same run, ``--duration-s`` and 1 s, every
process under callgrind (:mod:`hil_bridge.callgrind`), on udp_multicast (batched
ports): valgrind 3.19 does not know the futex_waitv the shm ports wait with.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import tempfile
from pathlib import Path
from typing import Any

from hil_bridge import callgrind
from hil_bridge import scenario as scenario_mod
from hil_bridge.bus import release_base, run_base
from hil_bridge.errors import RunError
from hil_bridge.run import executable, plan, run_processes

TRANSPORTS = ("udp_multicast", "shm")
PLACEMENTS = ("unpinned", "one_cpu")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``hil bench youbot``."""
    p.add_argument("--duration-s", type=float, default=3.0, help="simulated time per run")
    p.add_argument("--probe-ticks", type=int, default=5000, help="ticks of the transport probe")
    p.add_argument("--cpu", type=int, default=0, help="the CPU for the one-CPU placement")
    p.add_argument("--repeat", type=int, default=3,
                   help="runs and probes per transport and placement (medians are reported)")
    callgrind.add_arguments(p)


def _probe(transport: str, ticks: int, cpu: int | None, down: int,
           base: str | None = None) -> dict[str, Any]:
    """``lockstep_probe`` in the run's shape (pipe: one frame each way)."""
    argv = [str(executable("lockstep_probe")), "--nodes", "5", "--ticks", str(ticks),
            "--transport", transport]
    if transport == "pipe":
        argv += ["--down", "1", "--up", "1"]
    else:
        argv += ["--down", str(down), "--up", "2", "--batch", "1"]  # as the run's node ports
    if base is not None:
        argv += ["--base", base]
    if cpu is not None:
        argv += ["--pin-cpu", str(cpu)]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    if r.returncode != 0:
        raise RunError(f"lockstep_probe failed ({r.returncode}): {r.stderr.strip()}")
    return json.loads(r.stdout)


def _youbot(base: str, duration: float, cpu: int | None, out: Path) -> dict[str, Any]:
    scn = scenario_mod.load("youbot-ptp", [f"duration_s={duration}", "outputs.bus_log=\"none\"",
                                           "outputs.trajectory=false"])
    p = plan(scn, out, base=base, tag="bench", pin_cpu=cpu, progress=False)
    p.host_options = {**scn.host_options, "mode": "vramp"}
    q0 = ",".join(f"{x * 3.141592653589793 / 180:.9g}" for x in scn.host_options["start_deg"])
    p.plant_options = {**scn.plant_options, "q0": q0}
    s = run_processes(p, out)
    ps = s["plant"]
    # application frames (TMCL, PD, heartbeats) the hub delivered to each joint's
    # port per tick on top of JOINT_SENSE and SIM_TICK (after its acceptance
    # filters: a joint port takes only its own TMCL, PD_IN and the host heartbeat)
    joints = [q for q in ps.get("ports", []) if q.get("kind") == "joint"]
    if joints:
        per_port = sum(float(q["app_out"]) for q in joints) / len(joints) / max(1, s["ticks"])
    else:  # a plant without per-port counters: every routed frame to every port but its source
        per_port = float(ps.get("frames_routed", 0)) / max(1, s["ticks"]) * 5 / 6
    return {"real_time_factor": s["real_time_factor"], "ticks": s["ticks"],
            "app_frames_per_port_per_tick": per_port,
            "us_per_tick": 1e6 * s["wall_time_s"] / max(1, s["ticks"]),
            "tick_wall_us": ps.get("tick_wall_us"),
            "wall_time_with_startup_s": s["wall_time_with_startup_s"]}


def _med(xs: list[float], nd: int = 2) -> float:
    return round(statistics.median(xs), nd)


def _config(runs: list[dict[str, Any]], lims: list[dict[str, Any]], down: int,
            transport: str) -> dict[str, Any]:
    """One transport in one placement: medians of the runs and of the probes."""
    rtf = [r["real_time_factor"] for r in runs]
    lim_rtf = [x["ticks_per_s"] * 1e-3 for x in lims]  # 1 ms ticks
    run_p50 = [float((r["tick_wall_us"] or {}).get("median") or r["us_per_tick"]) for r in runs]
    lim_p50 = [float(x["us_per_tick_p50"]) for x in lims]
    probe = f"lockstep_probe --transport {transport} --nodes 5 --down {down} --up 2 --batch 1"
    return {
        "transport": transport,
        "real_time_factor": _med(rtf),
        "real_time_factor_runs": [round(x, 2) for x in rtf],
        "us_per_tick": _med([r["us_per_tick"] for r in runs], 1),
        "tick_wall_us_p50": _med(run_p50, 1),
        "limit_real_time_factor": _med(lim_rtf),
        "limit_real_time_factor_runs": [round(x, 2) for x in lim_rtf],
        "limit_us_per_tick": _med([float(x["us_per_tick"]) for x in lims]),
        "limit_us_per_tick_p50": _med(lim_p50),
        "fraction_of_limit": round(statistics.median(rtf) / statistics.median(lim_rtf), 3),
        # medians per tick: the typical tick, without the machine's tail (other load)
        "fraction_of_limit_p50": round(statistics.median(lim_p50) / statistics.median(run_p50),
                                       3),
        "app_frames_per_port_per_tick": round(
            statistics.median(r["app_frames_per_port_per_tick"] for r in runs), 3),
        "limit_shape": probe,
    }


#: the report's order of the processes counted by ``--callgrind``
CG_ORDER = ("plant", "joint_ctrl", "host")
#: the transport of the ``--callgrind`` runs: valgrind 3.19 does not know futex_waitv
#: (syscall 449), which the shm ports wait with
CG_TRANSPORT = "udp_multicast"


def _callgrind(args: argparse.Namespace) -> dict[str, Any]:
    """Instructions per plant tick of each process (a long and a 1 s run, differenced)."""
    base = run_base(CG_TRANSPORT)
    try:
        r = callgrind.measure(lambda d, cg: _youbot(base, d, None, cg / "run"), args.duration_s,
                              args.callgrind_keep, order=CG_ORDER)
    finally:
        release_base(base)
    return {"scenario": "youbot-ptp (v-ramp)", "duration_s": args.duration_s,
            "transport": CG_TRANSPORT, **r}


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Both transports in both placements, interleaved; medians beside their limits."""
    callgrind.check(args)
    if args.callgrind:
        return _callgrind(args)
    bases = {t: run_base(t) for t in TRANSPORTS}
    runs: dict[tuple[str, str], list[dict[str, Any]]] = {}
    lims: dict[tuple[str, str], list[dict[str, Any]]] = {}
    pipes: dict[str, list[dict[str, Any]]] = {pl: [] for pl in PLACEMENTS}
    downs: dict[str, int] = {}
    try:
        with tempfile.TemporaryDirectory(prefix="hil-bench-youbot-") as tmp:
            for i in range(max(1, args.repeat)):
                for pl in PLACEMENTS:
                    cpu = None if pl == "unpinned" else args.cpu
                    for t in TRANSPORTS:
                        yb = _youbot(bases[t], args.duration_s, cpu, Path(tmp) / f"{t}-{pl}-{i}")
                        runs.setdefault((t, pl), []).append(yb)
                        down = downs.setdefault(
                            t, 2 + int(round(yb["app_frames_per_port_per_tick"])))
                        lims.setdefault((t, pl), []).append(_probe(
                            t, args.probe_ticks, cpu, down,
                            bases[t] if t == "udp_multicast" else None))
                    pipes[pl].append(_probe("pipe", args.probe_ticks, cpu, 1))
    finally:
        for b in bases.values():
            release_base(b)
    configs: dict[str, dict[str, Any]] = {}
    for pl in PLACEMENTS:
        per = {t: _config(runs[(t, pl)], lims[(t, pl)], downs[t], t) for t in TRANSPORTS}
        pipe_rtf = [x["ticks_per_s"] * 1e-3 for x in pipes[pl]]
        configs[pl] = {
            "cpu": None if pl == "unpinned" else args.cpu,
            **per,
            "pipe_limit_real_time_factor": _med(pipe_rtf),
            "pipe_limit_us_per_tick_p50": _med([float(x["us_per_tick_p50"]) for x in pipes[pl]]),
            "pipe_limit_shape": "lockstep_probe --transport pipe --nodes 5 (one 8-byte write "
                                "each way per tick)",
            "shm_over_udp": round(per["shm"]["real_time_factor"]
                                  / per["udp_multicast"]["real_time_factor"], 3),
        }
    best = max(PLACEMENTS, key=lambda pl: configs[pl]["shm"]["real_time_factor"])
    b = configs[best]["shm"]
    return {
        "transport": "shm",
        "real_time_factor": b["real_time_factor"],
        "limit_real_time_factor": b["limit_real_time_factor"],
        "fraction_of_limit": b["fraction_of_limit"],
        "fraction_of_limit_p50": b["fraction_of_limit_p50"],
        "us_per_tick": b["us_per_tick"],
        "limit_us_per_tick": b["limit_us_per_tick"],
        "shm_over_udp": configs[best]["shm_over_udp"],
        "configuration": best,
        "configurations": configs,
        "repeat": max(1, args.repeat),
        "sim_time_s": args.duration_s,
        "tick_us": 1000,
        "current_loop_us": 50,
        "load_1min_at_end": round(os.getloadavg()[0], 2),
        "shape": "plant + 5 joint_ctrl (every tick) + python host (every 10 ticks); limit: "
                 "lockstep_probe 1 master + 5 nodes on the same transport, 2 up and 2 + the "
                 "run's application frames per port (rounded) down per tick",
        "target": {"shm_over_udp": 2.0, "fraction_of_limit": 0.6, "real_time_factor": 20},
    }


def describe(r: dict[str, Any]) -> str:
    """Human-readable table."""
    if "ir_per_tick" in r:
        return callgrind.describe(f"{r['scenario']} over {r['transport']}", r)
    lines = [f"{'placement':10s} {'transport':14s} {'RTF':>7s} {'us/tick':>8s} "
             f"{'limit RTF':>10s} {'limit us/tick':>14s} {'fraction':>9s}"]
    for pl, c in r["configurations"].items():
        for t in TRANSPORTS:
            x = c[t]
            lines.append(f"{pl:10s} {t:14s} {x['real_time_factor']:7.2f} {x['us_per_tick']:8.1f} "
                         f"{x['limit_real_time_factor']:10.2f} {x['limit_us_per_tick']:14.1f} "
                         f"{x['fraction_of_limit']:9.3f}")
        lines.append(f"{pl:10s} {'pipe probe':14s} {'':7s} {'':8s} "
                     f"{c['pipe_limit_real_time_factor']:10.2f} "
                     f"{c['pipe_limit_us_per_tick_p50']:14.1f}   (p50)")
        lines.append(f"{pl:10s} shm/udp run RTF {c['shm_over_udp']:.2f}x")
    lines.append(f"shm: real_time_factor {r['real_time_factor']}  limit_real_time_factor "
                 f"{r['limit_real_time_factor']}  fraction_of_limit {r['fraction_of_limit']}  "
                 f"shm_over_udp {r['shm_over_udp']}  ({r['configuration']}, medians of "
                 f"{r['repeat']})")
    return "\n".join(lines)
