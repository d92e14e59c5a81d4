"""The service robot: a mission run in lockstep beside the bare transport limit
of the same shape, measured in the same call (``hil bench robot --json``).

* ``real_time_factor``: ``hil run robot-move`` on ``examples/robot/slot_to_slot.rcl``
  (the plant with the ODE service robot, eight ``joint_ctrl`` every 1 ms tick,
  ``robot_ctrl`` every 10 ticks, the Python host every 100 ms), at most
  ``--duration-s`` of sim time: sim time / wall time of the plant's tick loop;
* ``limit_real_time_factor``: ``lockstep_probe --nodes 10 --down D --up 2 --batch 1``:
  the run's ten participants as probe nodes every tick (2 frames up: the actuator
  frame and SIM_ACK; D down: SIM_TICK, the sensor frame and the application frames
  the run's hub delivered per joint port per tick, rounded), no work;
* ``limit_every_tick_real_time_factor``: the same with only the participants due
  every tick (``--nodes 8``, the joints; robot_ctrl is due every 10th tick, the host
  every 100th);
* ``fraction_of_limit`` = real_time_factor / limit_real_time_factor;

each unpinned (keys ``*_unpinned``) and with every process on ``--cpu``
(``*_one_cpu``), median of ``--repeat`` interleaved runs; the top-level
``real_time_factor``, ``limit_real_time_factor``, ``fraction_of_limit`` are the
faster configuration's (``configuration``). Per transport (``--transport``,
default both, interleaved): udp_multicast on loopback (batched ports) and shm
(issue 17: shared-memory ports, the probe on shm too), each under
``transports``; the top-level figures are the last transport's (shm), with
``shm_over_udp`` per placement. Inside a private network namespace (re-executes
itself there).

``--callgrind`` instead counts instructions per tick of each process (the plant, each
``joint_ctrl``, ``robot_ctrl``, the host): the mission for ``--duration-s`` and 1 s,
every process under callgrind (:mod:`hil_bridge.callgrind`), on udp_multicast (batched
ports): valgrind 3.19 does not know the futex_waitv the shm ports wait with.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from hil_bridge import callgrind, netns, scenario
from hil_bridge.bus import release_base, run_base
from hil_bridge.errors import RunError
from hil_bridge.run import executable
from hil_bridge.scenario import REPO

MISSION = REPO / "examples" / "robot" / "slot_to_slot.rcl"
#: the run's participants: 8 joints, robot_ctrl, the host
PARTICIPANTS = 10
#: ... of which due every tick: the joints
EVERY_TICK = 8
TRANSPORTS = ("udp_multicast", "shm")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``--duration-s``, ``--repeat``, ``--probe-ticks``, ``--cpu``."""
    p.add_argument("--duration-s", type=float, default=10.0,
                   help="sim time of the mission run at most (it ends when done)")
    p.add_argument("--repeat", type=int, default=3,
                   help="runs of each measurement, interleaved; the median is reported")
    p.add_argument("--probe-ticks", type=int, default=3000, help="ticks of the transport probe")
    p.add_argument("--cpu", type=int, default=0,
                   help="the CPU of the one-CPU measurement (default 0)")
    p.add_argument("--transport", choices=(*TRANSPORTS, "both"), default="both",
                   help="the participants' ports (default both, interleaved)")
    callgrind.add_arguments(p)


def _mission(duration_s: float, cpu: int | None, transport: str) -> dict[str, Any]:
    from hil_bridge.vehicles import RunOptions
    from hil_bridge.vehicles.robot.kind import RobotOptions, run_mission

    scn = scenario.load("robot-move", [f"duration_s={duration_s}", 'outputs.bus_log="none"',
                                       "outputs.plots=false", f'bus.transport="{transport}"'])
    with tempfile.TemporaryDirectory(prefix="hil-bench-robot-") as tmp:
        s = run_mission(scn, RunOptions(out=Path(tmp), quiet=True, cpu=cpu),
                        RobotOptions(mission=MISSION, no_plots=True))
    ps = s["plant"]
    joints = [q for q in ps.get("ports", []) if q.get("kind") == "joint"]
    per_port = (sum(float(q["app_out"]) for q in joints) / len(joints) / max(1, s["ticks"])
                if joints else 0.0)
    return {"real_time_factor": float(s["real_time_factor"]), "outcome": s["outcome"],
            "ticks": s["ticks"],
            "sim_time_s": s["sim_time_s"], "app_frames_per_port_per_tick": per_port}


def _probe(ticks: int, cpu: int | None, down: int, nodes: int,
           transport: str) -> dict[str, Any]:
    base = run_base(transport)
    try:
        argv = [str(executable("lockstep_probe")), "--nodes", str(nodes), "--down",
                str(down), "--up", "2", "--ticks", str(ticks), "--batch", "1",
                "--transport", transport]
        # an shm probe names its own segments; its base here only holds the slot
        argv += ["--base", base] if transport == "udp_multicast" else []
        if cpu is not None:
            argv += ["--pin-cpu", str(cpu)]
        r = subprocess.run(argv, capture_output=True, text=True, timeout=300)
        if r.returncode != 0:
            raise RunError(f"lockstep_probe failed ({r.returncode}): {r.stderr.strip()}")
        return json.loads(r.stdout.strip().splitlines()[-1])
    finally:
        release_base(base)


_TRANSPORT_LABEL = {"udp_multicast": "udp_multicast (loopback, batched)",
                    "shm": "shm (shared-memory ports; monitor on udp_multicast)"}


#: the report's order of the processes counted by ``--callgrind``
CG_ORDER = ("plant", "joint_ctrl", "robot_ctrl", "host")
#: the transport of the ``--callgrind`` runs (see the module's doc)
CG_TRANSPORT = "udp_multicast"


def _callgrind(args: argparse.Namespace) -> dict[str, Any]:
    """Instructions per plant tick of each process (a long and a 1 s run, differenced)."""
    r = callgrind.measure(lambda d, _cg: _mission(d, None, CG_TRANSPORT), args.duration_s,
                          args.callgrind_keep, order=CG_ORDER)
    return {"mission": str(MISSION.relative_to(REPO)), "duration_s": args.duration_s,
            "transport": CG_TRANSPORT, **r}


def _measure(args: argparse.Namespace) -> dict[str, Any]:
    callgrind.check(args)
    if args.callgrind:
        return _callgrind(args)
    transports = TRANSPORTS if args.transport == "both" else (args.transport,)
    res: dict[str, dict[str, Any]] = {}
    for t in transports:
        res[t] = {"mission": str(MISSION.relative_to(REPO)),
                  "duration_s": args.duration_s, "repeat": args.repeat,
                  "cpu": args.cpu, "transport": _TRANSPORT_LABEL[t],
                  "participants": PARTICIPANTS, "every_tick": EVERY_TICK}
    for tag, cpu in (("_unpinned", None), ("_one_cpu", args.cpu)):
        rtf: dict[str, list[float]] = {t: [] for t in transports}
        lim: dict[str, list[float]] = {t: [] for t in transports}
        lim_all: dict[str, list[float]] = {t: [] for t in transports}
        last: dict[str, dict[str, Any]] = {}
        down: dict[str, int] = {}
        for _ in range(max(1, args.repeat)):  # interleaved: load changes hit all
            for t in transports:
                last[t] = _mission(args.duration_s, cpu, t)
                rtf[t].append(last[t]["real_time_factor"])
                down[t] = 2 + int(round(last[t]["app_frames_per_port_per_tick"]))
                lim[t].append(float(_probe(args.probe_ticks, cpu, down[t], PARTICIPANTS, t)
                                    ["ticks_per_s"]) * 1e-3)
                lim_all[t].append(float(_probe(args.probe_ticks, cpu, down[t], EVERY_TICK, t)
                                        ["ticks_per_s"]) * 1e-3)
        for t in transports:
            _figures(res[t], tag, rtf[t], lim[t], lim_all[t], down[t], last[t], t)
    for out in res.values():
        _best(out)
    final = dict(res[transports[-1]])
    final["transports"] = res
    if len(transports) == 2:
        for tag in ("_unpinned", "_one_cpu"):
            u, m = (res[t][f"real_time_factor{tag}"] for t in transports)
            final[f"shm_over_udp{tag}"] = round(m / u, 3) if u > 0 else None
    final["target"] = {"fraction_of_limit": 0.5, "real_time_factor_shm": 10}
    return final


def _figures(out: dict[str, Any], tag: str, rtf: list[float], lim: list[float],
             lim_all: list[float], down: int, last: dict[str, Any], transport: str) -> None:
    """One transport in one placement: medians beside the limits."""
    r, limit = statistics.median(rtf), statistics.median(lim)
    out[f"limit_every_tick_real_time_factor{tag}"] = round(statistics.median(lim_all), 3)
    out[f"real_time_factor{tag}"] = round(r, 3)
    out[f"real_time_factor_runs{tag}"] = [round(x, 3) for x in rtf]
    out[f"limit_real_time_factor{tag}"] = round(limit, 3)
    out[f"limit_real_time_factor_runs{tag}"] = [round(x, 3) for x in lim]
    out[f"fraction_of_limit{tag}"] = round(r / limit, 3) if limit > 0 else None
    out[f"limit_shape{tag}"] = (f"lockstep_probe --transport {transport} --nodes "
                                f"{PARTICIPANTS} --down {down} --up 2 --batch 1")
    out[f"outcome_last_run{tag}"] = last.get("outcome")


def _best(out: dict[str, Any]) -> None:
    """The faster placement's figures at the top of one transport's entry."""
    best = max(("_unpinned", "_one_cpu"), key=lambda t: out[f"real_time_factor{t}"])
    out["configuration"] = best[1:]
    out["real_time_factor"], out["limit_real_time_factor"], out["fraction_of_limit"] = (
        out[f"real_time_factor{best}"], out[f"limit_real_time_factor{best}"],
        out[f"fraction_of_limit{best}"])
    out["limit_shape"] = out[f"limit_shape{best}"]


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Measure (inside a private netns: re-executes itself there when not in one)."""
    callgrind.check(args)
    if netns.in_private_netns():
        return _measure(args)
    argv = [sys.executable, "-m", "hil_bridge.vehicles.robot.bench", "--duration-s",
            repr(args.duration_s), "--repeat", str(args.repeat), "--probe-ticks",
            str(args.probe_ticks), "--cpu", str(args.cpu), "--transport", args.transport]
    if args.callgrind:
        argv.append("--callgrind")
    if args.callgrind_keep:
        argv += ["--callgrind-keep", str(args.callgrind_keep.resolve())]
    r = netns.run_in_netns(argv, capture_output=True, text=True,
                           timeout=7200 if args.callgrind else 1800)
    if r.returncode != 0:
        raise RunError(f"hil bench robot failed in the netns: {r.stderr.strip()}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def describe(r: dict[str, Any]) -> str:
    """The mission's real-time factor beside the bare limit of the same shape, per
    transport."""
    if "ir_per_tick" in r:
        return callgrind.describe(f"service robot mission {r['mission']} over {r['transport']}",
                                  r)
    parts = [_describe_one(x) for x in r.get("transports", {"": r}).values()]
    for tag, label in (("_unpinned", "unpinned"), ("_one_cpu", "one CPU")):
        if f"shm_over_udp{tag}" in r:
            parts.append(f"shm / udp_multicast run RTF, {label}: {r[f'shm_over_udp{tag}']}x")
    return "\n".join(parts)


def _describe_one(r: dict[str, Any]) -> str:
    rows = [("real_time_factor (plant + 8 joint_ctrl + robot_ctrl + host)", "real_time_factor"),
            (f"limit_real_time_factor ({r['limit_shape']})", "limit_real_time_factor"),
            ("fraction_of_limit", "fraction_of_limit"),
            (f"limit_every_tick_real_time_factor (the same, --nodes {EVERY_TICK})",
             "limit_every_tick_real_time_factor")]
    lines = [f"service robot mission {r['mission']}, <= {r['duration_s']:g} s sim, median of "
             f"{r['repeat']}, {r['transport']}",
             f"{'':72s} {'unpinned':>9s} {'one CPU':>9s}"]
    for label, key in rows:
        lines.append(f"{label:72s} {r[key + '_unpinned']:9.3g} {r[key + '_one_cpu']:9.3g}")
    lines.append(f"{'faster configuration':72s} {r['configuration']:>9s} "
                 f"{r['real_time_factor']:9.3g}")
    return "\n".join(lines)


def main() -> int:
    """``python -m hil_bridge.vehicles.robot.bench``: the measurement as one JSON line."""
    p = argparse.ArgumentParser(prog="hil bench robot")
    add_arguments(p)
    print(json.dumps(_measure(p.parse_args())))
    return 0


if __name__ == "__main__":
    sys.exit(main())
