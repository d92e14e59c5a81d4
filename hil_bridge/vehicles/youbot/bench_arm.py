"""ARM image in the loop: emulated instructions per second and the RTF of the
five-joint youBot on ``arm_node`` beside the native run, in the same call.

Both runs are ``youbot-ptp`` in v-ramp mode for ``--duration-s`` of simulated
time on the same base channel, unpinned (the placement the OS gives; this is
the machine's whole CPU set): the native one with five ``joint_ctrl``, the
ARM one with five ``arm_node`` running ``build/arm/joint_ctrl.elf`` (the real
board: ``--firmware arm``, the default) or the processor-in-the-loop
``joint_ctrl_pil.elf`` (``--firmware arm-pil``, which also runs the board
model in the image). The
emulator's speed is each node's executed instructions over its own process
CPU time (median of the five, ``arm_node --stats``); what one real-time
second of the arm needs is the nodes' busy cycles per simulated second (one
cycle per instruction at 168 MHz), so ``bound_real_time_factor`` = CPUs x
instructions per CPU second / instructions per simulated second is what this
machine could reach with the emulator alone (no plant, no bus). Also: the
emulator and its version, the instructions per translation block (the block
hook's calls: its cost per instruction) and the ``uc_emu_start`` calls per
simulated second (each node, summed).
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
from pathlib import Path
from typing import Any

from hil_bridge import scenario as scenario_mod
from hil_bridge.bus import release_base, run_base
from hil_bridge.run import plan, run_processes
from hil_bridge.vehicles.firmware import ARM, arm_image, arm_loads
from hil_bridge.vehicles.youbot.nodes import ARM_PIL, with_firmware

#: the issue's target: the five-joint youBot at the chip's own speed
TARGET_RTF = 1.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``hil bench arm``."""
    p.add_argument("--duration-s", type=float, default=1.0,
                   help="simulated time per run at most (it ends when the job is done)")
    p.add_argument("--firmware", default=ARM, choices=(ARM, ARM_PIL),
                   help="the joint image: arm, the real board (default), or arm-pil")


def _run(base: str, duration: float, firmware: str, out: Path) -> dict[str, Any]:
    scn = scenario_mod.load("youbot-ptp", [f"duration_s={duration}", "outputs.bus_log=\"none\"",
                                           "outputs.trajectory=false", "time.deadline_ms=60000"])
    scn = with_firmware(scn, firmware)
    p = plan(scn, out, base=base, tag=firmware, pin_cpu=None, progress=False)
    p.host_options = {**scn.host_options, "mode": "vramp"}
    q0 = ",".join(f"{x * 3.141592653589793 / 180:.9g}" for x in scn.host_options["start_deg"])
    p.plant_options = {**scn.plant_options, "q0": q0}
    s = run_processes(p, out)
    return {"real_time_factor": s["real_time_factor"], "ticks": s["ticks"],
            "wall_time_s": s["wall_time_s"], "sim_time_s": s["sim_time_s"]}


def run(args: argparse.Namespace) -> dict[str, Any]:
    """Native then ARM, same base and placement."""
    # a clear error before anything runs
    arm_image("joint_ctrl" if args.firmware == ARM else "joint_ctrl_pil", args.firmware)
    base = run_base("udp_multicast")
    try:
        with tempfile.TemporaryDirectory(prefix="hil-bench-arm-") as tmp:
            native = _run(base, args.duration_s, "native", Path(tmp) / "native")
            arm = _run(base, args.duration_s, args.firmware, Path(tmp) / "arm")
            loads = arm_loads(Path(tmp) / "arm")
    finally:
        release_base(base)
    ips = statistics.median(v["instructions_per_cpu_s"] for v in loads.values())
    instr = sum(v["instructions"] for v in loads.values())
    blocks = sum(v["blocks"] for v in loads.values())
    slices = sum(v["slices"] for v in loads.values())
    per_sim_s = instr / arm["sim_time_s"]
    cpus = len(os.sched_getaffinity(0))
    return {
        "firmware": args.firmware,
        "arm_real_time_factor": round(arm["real_time_factor"], 3),
        "native_real_time_factor": round(native["real_time_factor"], 2),
        "arm_over_native": round(arm["real_time_factor"] / native["real_time_factor"], 4),
        "emulated_instructions_per_cpu_s": round(ips),
        "emulated_instructions_per_wall_s": round(instr / arm["wall_time_s"]),
        "instructions_per_sim_s": round(per_sim_s),
        "instructions_per_block": round(instr / blocks, 2),
        "emu_starts_per_sim_s": round(slices / arm["sim_time_s"]),
        "emulator": sorted({v["emulator"] for v in loads.values()}),
        "cpu_load_mean": {k: round(v["cpu_load_mean"], 3) for k, v in sorted(loads.items())},
        "cpu_load_max": {k: round(v["cpu_load_max"], 3) for k, v in sorted(loads.items())},
        "cpus": cpus,
        "bound_real_time_factor": round(cpus * ips / per_sim_s, 3),
        "placement": "unpinned",
        "transport": "udp_multicast",
        "duration_s": args.duration_s,
        "sim_time_s": round(arm["sim_time_s"], 3),
        "target": {"arm_real_time_factor": TARGET_RTF},
    }


def describe(r: dict[str, Any]) -> str:
    """Human-readable summary."""
    return (f"youbot-ptp vramp {r['sim_time_s']} s (of {r['duration_s']}) "
            f"--firmware {r['firmware']}, {r['placement']}, {r['transport']}: "
            f"ARM RTF {r['arm_real_time_factor']} beside native RTF "
            f"{r['native_real_time_factor']} (ratio {r['arm_over_native']})\n"
            f"emulator: {r['emulated_instructions_per_cpu_s'] / 1e6:.1f} M instructions per CPU s "
            f"(median node); the arm needs {r['instructions_per_sim_s'] / 1e6:.1f} M per sim s "
            f"-> bound RTF {r['bound_real_time_factor']} on {r['cpus']} CPUs "
            f"(target {r['target']['arm_real_time_factor']}); {', '.join(r['emulator'])}, "
            f"{r['instructions_per_block']} instructions per block")
