"""Kind ``youbot-ptp``: the comparison test of the youBot paper (docs/references.md).

Every joint moves 90 degrees point to point, frictionless, once with the
firmware in PID mode (ramp off) and once in v-ramp mode; each is compared
with a reference run of ideal joints (the plant's kinematic replay, the
paper's System.Dummy) replaying the commanded profile from the pose the
firmware run had when the move was commanded:

* v-ramp: the trapezoid of AP 4 (vmax) and AP 11 (acceleration);
* PID: the joint at AP 4 (the position PID's output clip) from start to goal.

Outputs (``docs/youbot.md``): ``ee_paths.png`` (Fig. 12),
``angle_error.png`` (Fig. 13), ``joint_velocity.png`` (Fig. 14),
``summary.json``, and per run ``pid/``, ``vramp/``, ``ref_pid/``,
``ref_vramp/`` with ``trajectory.csv``, ``bus.log`` and ``bus.asc``.
"""

from __future__ import annotations

import argparse
import copy
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hil_bridge import recorder
from hil_bridge.bus import derive_channel, release_base, run_base
from hil_bridge.errors import ConfigError, RunError
from hil_bridge.run import plan, run_processes, write_summary
from hil_bridge.scenario import Scenario
from hil_bridge.vehicles import Check, Kind, RunOptions
from hil_bridge.vehicles.firmware import arm_loads
from hil_bridge.vehicles.youbot import faults, scripts
from hil_bridge.vehicles.youbot.driver import YOUBOT_JOINTS
from hil_bridge.vehicles.youbot.nodes import (
    ARM_JOINT,
    ARM_JOINT_PIL,
    FIRMWARES,
    JOINT_CTRL,
    with_firmware,
)
from hil_bridge.vehicles.youbot.scripts import SAFE_STATE_NAMES, step_profile, trapezoid

MODES = ("pid", "vramp")


@dataclass(frozen=True)
class PtpOptions:
    """Options of ``hil run youbot-ptp``."""

    #: comma-separated subset of :data:`MODES`
    modes: str = ",".join(MODES)
    #: skip the ideal replay runs (no errors, no figures)
    no_reference: bool = False
    #: the joints' firmware: the native build or the ARM image on ``arm_node``
    firmware: str = "native"


class PtpKind(Kind):
    """The youBot arm: point-to-point moves compared with an ideal replay."""

    Options = PtpOptions
    host_scripts = {
        "youbot-ptp": "hil_bridge.vehicles.youbot.scripts:script_ptp",
        "youbot-calibrate": "hil_bridge.vehicles.youbot.scripts:script_calibrate",
        "idle": "hil_bridge.vehicles.youbot.scripts:script_idle",
    }
    #: the host.options each script reads (scripts.ptp / scripts.calibrate; the kind's
    #: comparison reads start_deg, goal_deg, vmax_rpm, accel_rpm_s)
    host_script_options = {
        "youbot-ptp": scripts.PTP_OPTIONS,
        "youbot-calibrate": scripts.CALIBRATE_OPTIONS,
        "idle": frozenset(),
    }
    has_plots = True
    benches = {"youbot": "hil_bridge.vehicles.youbot.bench",
               "firmware": "hil_bridge.vehicles.youbot.bench_firmware",
               "arm": "hil_bridge.vehicles.youbot.bench_arm"}
    programs = (JOINT_CTRL, ARM_JOINT, ARM_JOINT_PIL)
    plant_models = ("youbot_arm",)
    scene_builder = "hil_bridge.vehicles.youbot.scene:scene"

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        """``--modes``, ``--no-reference``."""
        p.add_argument("--modes", default=",".join(MODES),
                       help="comma-separated subset of pid,vramp (default both)")
        p.add_argument("--no-reference", action="store_true",
                       help="skip the ideal replay runs (no errors, no figures)")
        p.add_argument("--firmware", default="native", choices=FIRMWARES,
                       help="native: the firmware built for Linux (default); arm: the real "
                            "joint board's image build/arm/joint_ctrl.elf on an emulated "
                            "STM32F407, its encoder timer, halls, ADC and PWM fed by the plant; "
                            "arm-pil: the processor-in-the-loop image joint_ctrl_pil.elf "
                            "(docs/board.md)")

    def run(self, scn: Scenario, run: RunOptions, opts: PtpOptions) -> dict[str, Any]:
        """The comparison test: firmware runs, reference runs, errors, figures, summary."""
        return run_ptp(scn, run, opts)

    def describe(self, summary: dict[str, Any]) -> list[str]:
        """Whether the limit cut a mode's run; the peak summed joint-angle error
        against the ideal replay, per mode."""
        out = []
        if summary.get("cut_by_limit"):
            out.append(f"duration_s (the limit) cut the run of {', '.join(summary['cut_by_limit'])}"
                       " before the arm settled")
        if "peak_error_sum_rad" in summary:
            by_mode = summary.get("peak_error_sum_by_mode", summary["peak_error_sum_rad"])
            out.append("peak summed joint-angle error vs the ideal replay: "
                       f"{json.dumps(by_mode)} rad (paper: 0.55 rad vs the real robot)")
        return out

    def fault_modes(self) -> tuple[str, ...]:
        """The firmware mode of a fault run: v-ramp (default) or PID."""
        return ("vramp", "pid")

    def fault_plan(self, scn: Scenario, plan: Any, mode: str) -> None:
        """The host script in ``mode``; the arm starts at ``start_deg``."""
        hopts = dict(scn.host_options)
        plan.host_options = {**hopts, "mode": mode}
        start = [math.radians(x) for x in hopts.get("start_deg", [0.0] * 5)]
        plan.plant_options = {**scn.plant_options, "q0": ",".join(f"{x:.12g}" for x in start)}

    def detectors(self) -> dict[str, Check]:
        """flag:NAME, tmcl_error."""
        return faults.DETECTORS

    def safe_states(self) -> dict[str, Check]:
        """motor_off, hold, brake."""
        return faults.SAFE_STATES

    def recoveries(self) -> dict[str, Check]:
        """flag_clear, goal."""
        return faults.RECOVERIES

    def limits(self, ev: Any) -> list[str]:
        """Joint range, speed and current limits over the run's trajectory."""
        return faults.check_limits(ev.out_dir, ev.scn)

    def inject_recovery(self, detect: str) -> str:
        """A status flag: the flag cleared again."""
        return "flag_clear" if detect.startswith("flag:") else "none"

    def configured_safe_state(self, scn: Scenario, rec: dict[str, Any], target: int | None,
                              detect: str) -> str | None:
        """AP 91 of the target joint (as the host read it back) and whether the flag
        is a sensor fault or a command loss (:func:`faults.configured_safe_state`)."""
        if target is None:
            return None
        return faults.configured_safe_state(faults.run_ap91(scn, fault_host(rec), target), detect)

    def fault_outputs(self, scn: Scenario, rec: dict[str, Any], mode: str) -> dict[str, Any]:
        """The bus log converted and, with the trajectory, the run against the ideal
        replay of its mode (``ref_MODE/``): the comparison and the three figures."""
        run_dir = Path(rec["run_dir"])
        out: dict[str, Any] = {"outputs": recorder.finish_outputs(scn, run_dir)}
        fw = {"host": fault_host(rec), "plant": rec.get("plant") or {}}
        if not scn.trajectory or "move_effective_tick" not in fw["host"]:
            out["figures_not_drawn"] = ("no trajectory" if not scn.trajectory
                                        else "the host never commanded the move")
            return out
        fw_tr = read_trajectory(run_dir / "trajectory.csv")
        goal = np.radians(np.asarray(scn.host_options["goal_deg"], dtype=float))
        base = run_base(scn.transport)
        try:
            ref, ref_tr = reference_run(scn, run_dir, mode, fw, fw_tr, goal, base, None, False)
        finally:
            release_base(base)
        c = compare(scn, fw, fw_tr, ref_tr, mode)
        out["comparison"] = {mode: c.result}
        out["reference_run"] = ref
        # titled by the scenario and the fault script: not the paper's figure
        label = f"{scn.name} + {Path(rec.get('script') or 'faults').name}"
        out["figures"] = draw_figures(label, run_dir, {mode: c})
        return out

    def target_label(self, target: int) -> str:
        """``jointN``."""
        return f"joint{target}"


def fault_host(rec: dict[str, Any]) -> dict[str, Any]:
    """The host script's result of a fault run (also when the run ended in an error)."""
    summ = rec.get("summary") or {}
    if summ.get("host"):
        return summ["host"]
    hp = Path(rec["run_dir"]) / "host_result.json"
    try:
        return json.loads(hp.read_text())
    except (OSError, json.JSONDecodeError):
        return {}


def read_trajectory(path: Path) -> dict[str, np.ndarray]:
    """A plant trajectory log as columns (:func:`hil_bridge.recorder.read_trajectory`)."""
    return recorder.read_trajectory(path)


def joint_cols(tr: dict[str, np.ndarray], prefix: str, suffix: str) -> np.ndarray:
    """(N, 5) array of the columns ``{prefix}{i}{suffix}``."""
    return np.stack([tr[f"{prefix}{i}{suffix}"] for i in range(1, 6)], axis=1)


def _profile_vmax_amax(opts: dict[str, Any]) -> tuple[list[float], list[float]]:
    vmax_rpm = float(opts.get("vmax_rpm", 4000))
    acc = float(opts.get("accel_rpm_s", 2000))
    vm = [vmax_rpm * 2 * math.pi / 60.0 / j.gear_ratio for j in YOUBOT_JOINTS]
    am = [acc * 2 * math.pi / 60.0 / j.gear_ratio for j in YOUBOT_JOINTS]
    return vm, am


def reference_trace(
    mode: str, q_move: np.ndarray, goal: np.ndarray, t_move: float, duration: float,
    tick_s: float, opts: dict[str, Any],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The commanded profile as a replay trace: (t, q, qd), qd = 0 before t_move."""
    t = np.arange(0.0, duration + tick_s / 2, tick_s)
    vm, am = _profile_vmax_amax(opts)
    q = np.zeros((t.size, 5))
    qd = np.zeros((t.size, 5))
    for i in range(5):
        if mode == "vramp":
            q[:, i], qd[:, i] = trapezoid(q_move[i], goal[i], vm[i], am[i], t - t_move)
        else:
            q[:, i], qd[:, i] = step_profile(q_move[i], goal[i], vm[i], t - t_move)
    return t, q, qd


def write_trace(path: Path, t: np.ndarray, qd: np.ndarray) -> None:
    """Replay trace in the plant's format: ``t_s,qd1,...,qd5`` (s, rad/s)."""
    with open(path, "w") as f:
        f.write("t_s,qd1,qd2,qd3,qd4,qd5\n")
        for k in range(t.size):
            f.write(f"{t[k]:.6f}," + ",".join(f"{v:.12g}" for v in qd[k]) + "\n")


def _q0_opt(q: np.ndarray | list[float]) -> str:
    return ",".join(f"{x:.12g}" for x in q)


def reference_run(
    scn: Scenario, out_dir: Path, mode: str, fw: dict[str, Any], fw_tr: dict[str, np.ndarray],
    goal: np.ndarray, base: str, pin: int | None, progress: bool,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The ideal replay of what the firmware run ``fw`` commanded in ``mode``, into
    ``out_dir/ref_MODE``: from the pose it had at the move command, as long as
    that run's trajectory (the comparison covers the whole run, however it ended).

    :returns: the replay run's summary and its trajectory.
    :raises RunError: when the firmware run never commanded the move.
    """
    host = fw["host"]
    if "move_effective_tick" not in host:
        raise RunError(f"run {mode}: the host script never commanded the move "
                       f"({host.get('error', 'no result')})")
    tick_s = scn.tick_us * 1e-6
    t_move = host["move_effective_tick"] * tick_s
    k = int(np.argmin(np.abs(fw_tr["t_s"] - t_move)))
    q_move = joint_cols(fw_tr, "q", "_rad")[k]
    rdir = out_dir / f"ref_{mode}"
    rdir.mkdir(parents=True, exist_ok=True)
    # the trajectory's span (= ticks for a run that ended normally; also for one
    # that a dead node ended): the replay has exactly the run's rows
    duration = round(float(fw_tr["t_s"][-1]) / tick_s) * tick_s
    t, _, qd = reference_trace(mode, q_move, goal, t_move, duration, tick_s,
                               dict(scn.host_options))
    write_trace(rdir / "replay.csv", t, qd)
    rs = copy.copy(scn)
    rs.nodes = []
    rs.bus_log = "none"  # nothing on the bus: no nodes, no host
    rs.duration_s = duration
    p = plan(rs, out_dir, base=base, tag=f"ref_{mode}", pin_cpu=pin, progress=progress)
    p.with_nodes = False
    p.host_script = None
    p.plant_options = {**scn.plant_options, "q0": _q0_opt(q_move),
                       "replay": str(rdir / "replay.csv")}
    s = run_processes(p, rdir)
    s["outputs"] = recorder.finish_outputs(scn, rdir)
    return s, read_trajectory(rdir / "trajectory.csv")


def run_ptp(scn: Scenario, run: RunOptions, opts: PtpOptions) -> dict[str, Any]:
    """The comparison test into ``run.out`` (see the module docstring)."""
    out_dir = run.out
    modes = [m for m in opts.modes.split(",") if m]
    for m in modes:
        if m not in MODES:
            raise ConfigError(f"--modes: unknown mode {m!r} (pid, vramp)")
    with_ref = not opts.no_reference
    scn = with_firmware(scn, opts.firmware)
    if with_ref and not scn.trajectory:
        raise ConfigError(f"scenario {scn.path}: field 'outputs.trajectory': the comparison "
                          "needs the trajectory log (or pass --no-reference)")
    hopts = dict(scn.host_options)
    start_deg = hopts.get("start_deg")
    goal_deg = hopts.get("goal_deg")
    if not (isinstance(start_deg, list) and isinstance(goal_deg, list)
            and len(start_deg) == 5 and len(goal_deg) == 5):
        raise ConfigError(f"scenario {scn.path}: field 'host.options.start_deg'/'goal_deg':"
                          " want 5 angles each (degrees, model frame)")
    start = np.radians(np.asarray(start_deg, dtype=float))
    goal = np.radians(np.asarray(goal_deg, dtype=float))
    # the host refuses targets outside the joint ranges: say so before starting
    for name, pose in (("start_deg", start), ("goal_deg", goal)):
        for j, q in zip(YOUBOT_JOINTS, pose, strict=True):
            lo, hi = j.model_limits_rad
            if not lo <= q <= hi:
                raise ConfigError(
                    f"scenario {scn.path}: field 'host.options.{name}': joint {j.number} at "
                    f"{math.degrees(q):.1f} deg is outside its range "
                    f"{math.degrees(lo):.1f}..{math.degrees(hi):.1f} deg")
    if "safe_state" in hopts and hopts["safe_state"] not in SAFE_STATE_NAMES:
        raise ConfigError(f"scenario {scn.path}: field 'host.options.safe_state': want one of "
                          f"{', '.join(SAFE_STATE_NAMES)} (AP 91), got {hopts['safe_state']!r}")
    own_base = run.base is None
    base = run.base if run.base is not None else run_base(scn.transport)
    pin = run.cpu
    progress = run.progress
    runs: dict[str, dict[str, Any]] = {}
    traj: dict[str, dict[str, np.ndarray]] = {}
    try:
        for mode in modes:
            p = plan(scn, out_dir, base=base, tag=mode, pin_cpu=pin, progress=progress,
                     monitor=run.monitor)
            p.host_options = {**hopts, "mode": mode}
            p.plant_options = {**scn.plant_options, "q0": _q0_opt(start)}
            s = run_processes(p, out_dir / mode)
            s["outputs"] = recorder.finish_outputs(scn, out_dir / mode)
            runs[mode] = s
            if with_ref:
                traj[mode] = read_trajectory(out_dir / mode / "trajectory.csv")
        if with_ref:
            for mode in modes:
                runs[f"ref_{mode}"], traj[f"ref_{mode}"] = reference_run(
                    scn, out_dir, mode, runs[mode], traj[mode], goal, base, pin, progress)
    finally:
        if own_base:
            release_base(base)
    summary = _analyse(scn, out_dir, modes, runs, traj, with_ref, start, goal)
    summary["monitor_channel"] = derive_channel(base, 0)
    if opts.firmware != "native":
        summary["firmware"] = opts.firmware
        summary["cpu_load"] = {m: arm_loads(out_dir / m) for m in modes}
        summary["cpu_load_max"] = {
            name: max(summary["cpu_load"][m][name]["cpu_load_max"] for m in modes
                      if name in summary["cpu_load"][m])
            for name in sorted({k for m in modes for k in summary["cpu_load"][m]})}
        if scn.plots:
            summary.setdefault("figures", {})["cpu_load"] = str(plot_cpu_load(
                scn.name, out_dir, summary["cpu_load"]))
    write_summary(out_dir, summary)
    return summary


def _analyse(
    scn: Scenario, out_dir: Path, modes: list[str], runs: dict[str, dict[str, Any]],
    traj: dict[str, dict[str, np.ndarray]], with_ref: bool, start: np.ndarray, goal: np.ndarray,
) -> dict[str, Any]:
    fw = [runs[m] for m in modes]
    sim = sum(r["sim_time_s"] for r in fw)
    wall = sum(r["wall_time_s"] for r in fw)
    wall_all = sum(r["wall_time_with_startup_s"] for r in runs.values())
    summary: dict[str, Any] = {
        "scenario": scn.name,
        "kind": scn.kind,
        "seed": scn.seed,
        "sim_time_s": sim,
        "wall_time_s": wall,
        "real_time_factor": sim / wall if wall > 0 else None,
        "wall_time_with_startup_s": wall_all,
        "ticks": sum(r["ticks"] for r in fw),
        "bus_load_max": max((r["bus_load_max"] or 0.0) for r in fw),
        "deadline_misses": sum(r["deadline_misses"] for r in runs.values()),
        "start_deg": np.degrees(start).round(6).tolist(),
        "goal_deg": np.degrees(goal).round(6).tolist(),
        "modes": modes,
        "runs": runs,
        "note_rtf": "sim_time_s / wall_time_s over the firmware runs (pid, vramp), wall time "
                    "of the plant's tick loop; wall_time_with_startup_s adds process start "
                    "and teardown of every run incl. the plant-only reference replays",
    }
    summary["end"] = {m: runs[m]["plant"].get("end") for m in modes}
    summary["cut_by_limit"] = [m for m in modes if summary["end"][m] == LIMIT_END]
    if not with_ref:
        return summary
    cmp = {m: compare(scn, runs[m], traj[m], traj[f"ref_{m}"]) for m in modes}
    per_mode = {m: c.result for m, c in cmp.items()}
    primary = "vramp" if "vramp" in modes else modes[0]
    summary["peak_error_rad"] = per_mode[primary]["peak_error_rad"]
    summary["peak_error_sum_rad"] = per_mode[primary]["peak_error_sum_rad"]
    summary["peak_error_mode"] = primary
    summary["peak_error_sum_by_mode"] = {m: per_mode[m]["peak_error_sum_rad"] for m in modes}
    summary["comparison"] = per_mode
    summary["figures"] = draw_figures(scn.name, out_dir, cmp)
    return summary


#: the plant summary's ``end`` when ``--duration-s`` (the scenario's limit) cut the run
LIMIT_END = "duration_limit"
#: the scenario whose figures are the youBot paper's Fig. 12-14 ([youBot-paper] section 5)
PAPER_SCENARIO = "youbot-ptp"


@dataclass
class Comparison:
    """One firmware run against its ideal replay, from the move command on."""

    #: what goes into ``summary.json`` ``comparison.MODE``
    result: dict[str, Any]
    #: time after the move command (s) and the joint angle differences (N, 5) rad
    t: np.ndarray
    error: np.ndarray
    #: label (``MODE``, ``reference MODE``) -> (time after the move, grip path (N, 3) m,
    #: joint rates (N, 5) rad/s)
    traces: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]


def compare(scn: Scenario, fw: dict[str, Any], fw_tr: dict[str, np.ndarray],
            ref_tr: dict[str, np.ndarray], mode: str | None = None) -> Comparison:
    """The firmware run ``fw`` (its trajectory ``fw_tr``) against its replay
    (:func:`reference_run`, the same length): the window is the move command
    to the end of the run (``window_s``)."""
    mode = mode or fw["host"].get("mode", "")
    tick_s = scn.tick_us * 1e-6
    t_move = fw["host"]["move_effective_tick"] * tick_s
    n = fw_tr["t_s"].size
    if ref_tr["t_s"].size != n:
        raise RunError(f"run {mode}: the replay has {ref_tr['t_s'].size} trajectory rows, "
                       f"the run {n}: not the same window")
    t = fw_tr["t_s"]
    sel = t >= t_move - 1e-9
    e = (joint_cols(fw_tr, "q", "_rad") - joint_cols(ref_tr, "q", "_rad"))[sel]
    ts = t[sel] - t_move
    peak = np.abs(e).max(axis=0)
    esum = np.abs(e).sum(axis=1)
    ksum = int(np.argmax(esum))
    result = {
        "peak_error_rad": {f"J{i + 1}": float(peak[i]) for i in range(5)},
        "peak_error_sum_rad": float(esum[ksum]),
        "peak_error_sum_at_s": float(ts[ksum]),
        "final_error_rad": {f"J{i + 1}": float(e[-1, i]) for i in range(5)},
        "move_start_s": t_move,
        "window_s": [t_move, float(t[-1])],
        "reached_tick": fw["host"].get("reached_tick"),
        "end": fw["plant"].get("end"),
    }
    traces = {}
    for label, tr in ((mode, fw_tr), (f"reference {mode}", ref_tr)):
        tsel = tr["t_s"] >= t_move - 1e-9
        traces[label] = (tr["t_s"][tsel] - t_move,
                         np.stack([tr["grip_x_m"], tr["grip_y_m"], tr["grip_z_m"]],
                                  axis=1)[tsel],
                         joint_cols(tr, "qd", "_rad_s")[tsel])
    return Comparison(result, ts, e, traces)


def plot_cpu_load(scenario: str, out_dir: Path, loads: dict[str, dict[str, Any]]) -> Path:
    """``cpu_load.png``: each ARM node's CPU load per tick (of 168 MHz), one panel
    line per node and mode (``arm_node --stats`` ``cpu_load_per_tick``)."""
    from hil_bridge.vehicles.youbot import plots  # matplotlib: only when figures are drawn

    series: dict[str, np.ndarray] = {}
    t: np.ndarray | None = None
    for mode, nodes in loads.items():
        for name, st in nodes.items():
            y = np.asarray(st["cpu_load_per_tick"], dtype=float)
            t0 = st["cpu_load_first_tick"] * st["period_us"] * 1e-6
            tt = t0 + np.arange(len(y)) * st["period_us"] * 1e-6
            t = tt if t is None or len(tt) < len(t) else t
            series[f"{name} {mode}"] = y
    assert t is not None
    n = len(t)
    return plots.lines(t, {k: v[:n] for k, v in series.items()}, out_dir / "cpu_load.png",
                       "CPU load per 1 ms tick (of 168 MHz)",
                       f"{scenario}: the ARM images' CPU load on the real chip")


def figure_title(scenario: str, what: str, fig: int) -> str:
    """``SCENARIO: WHAT``, with the paper's figure number for :data:`PAPER_SCENARIO`."""
    return f"{scenario}: {what}" + (f" (Fig. {fig})" if scenario == PAPER_SCENARIO else "")


def arm_poses(out_dir: Path, modes: list[str]) -> dict[str, np.ndarray]:
    """The arm's chain at the start and the end of the first firmware run (Fig. 12's
    grey arm); empty when that run left no trajectory."""
    from hil_bridge.vehicles.youbot.scene import chain_points, joint_angles

    for path in [out_dir / m / "trajectory.csv" for m in modes] + [out_dir / "trajectory.csv"]:
        if path.is_file():
            q = joint_angles(read_trajectory(path))
            return {"start": chain_points(q[0]), "end": chain_points(q[-1])}
    return {}


def draw_figures(scenario: str, out_dir: Path, cmp: dict[str, Comparison]) -> dict[str, str]:
    """``ee_paths.png``, ``angle_error.png``, ``joint_velocity.png`` of the
    comparisons (one per mode) into ``out_dir``; their paths by name."""
    from hil_bridge.vehicles.youbot import plots  # matplotlib: only when figures are drawn

    traces = {label: tr for c in cmp.values() for label, tr in c.traces.items()}
    xlabel = "time after the move command [s]"
    return {
        "ee_paths": str(plots.end_effector_paths(
            {label: tr[1] for label, tr in traces.items()}, out_dir / "ee_paths.png",
            figure_title(scenario, "end-effector paths, firmware+plant vs ideal replay", 12),
            poses=arm_poses(out_dir, list(cmp)))),
        "angle_error": str(plots.angle_error(
            {m: (c.t, c.error) for m, c in cmp.items()}, out_dir / "angle_error.png",
            figure_title(scenario, "joint angle difference to the ideal replay", 13),
            xlabel=xlabel)),
        "joint_velocity": str(plots.joint_velocities(
            {label: tr[0] for label, tr in traces.items()},
            {label: tr[2] for label, tr in traces.items()}, out_dir / "joint_velocity.png",
            figure_title(scenario, "joint velocities, firmware+plant vs ideal replay", 14),
            xlabel=xlabel)),
    }
