"""Kind ``robot-move``: run an RCL mission with the WITAS service robot
(docs/robot.md).

``hil run robot-move --mission examples/robot/slot_to_slot.rcl --out DIR``
checks the mission (grammar, containers and slots of the parameter file, the
load's slot), starts the plant (model ``service_robot``), eight
``joint_ctrl`` (J1..J6 the arm, J7/J8 the platform's x/y axes), ``robot_ctrl``
and the lockstep host script
:func:`hil_bridge.vehicles.robot.mission.script_mission`, which uploads the
mission and ends the run when the firmware reports it done (or rejected it);
``duration_s`` is a limit, by default the mission's own
(:func:`mission_limit_s`). Then it writes ``robot3d.png`` (the paper's Fig. 11),
``timeline.png`` and ``summary.json`` with ``steps``,
``load_position_error_mm``, ``load_tilt_deg``, ``outcome``
(:data:`~hil_bridge.vehicles.robot.mission.OUTCOMES`).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import select
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil_bridge import recorder
from hil_bridge.bus import derive_channel, open_bus, release_base, run_base
from hil_bridge.errors import ConfigError, HilError
from hil_bridge.run import plan, run_processes, write_summary
from hil_bridge.scenario import REPO, Scenario
from hil_bridge.vehicles import Check, Evidence, Kind
from hil_bridge.vehicles.robot import cell as cell_mod
from hil_bridge.vehicles.robot import faults, rcl
from hil_bridge.vehicles.robot import mission as rm
from hil_bridge.vehicles.robot import path as cpath
from hil_bridge.vehicles.robot.nodes import ROBOT_CTRL

#: the host script of a mission run
SCRIPT = "hil_bridge.vehicles.robot.mission:script_mission"
#: a mission's default limit: per MOVE (eight steps), per MOVETO / HOME, plus a margin
LIMIT_PER_MOVE_S = 120.0
LIMIT_PER_COMMAND_S = 15.0
LIMIT_MARGIN_S = 5.0
#: ``--step manual`` with a person at stdin: the limit is this much longer (s)
MANUAL_EXTRA_S = 3600.0


@dataclass(frozen=True)
class RobotOptions:
    """Options of ``hil run robot-move`` (see :func:`add_arguments`)."""

    mission: Path | None = None
    path: Path | None = None
    replay: Path | None = None
    step: str = "auto"
    operator: str = "stdin"
    unchecked: bool = False
    no_plots: bool = False


class RobotKind(Kind):
    """The WITAS service robot carrying the load between container slots."""

    Options = RobotOptions
    host_scripts = {"robot-move": SCRIPT}
    #: the host.options mission.script_mission reads (text and step also come from
    #: --mission and --step)
    host_script_options = {"robot-move": rm.MISSION_OPTIONS}
    has_plots = True
    benches = {"robot": "hil_bridge.vehicles.robot.bench"}
    programs = (ROBOT_CTRL,)

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        """``--mission``, ``--path``, ``--replay``, ``--step``, ``--operator``, ``--unchecked``,
        ``--no-plots``."""
        add_arguments(p)

    def run(self, scn: Scenario, run: Any, opts: RobotOptions) -> dict[str, Any]:
        """One mission: run, analyse, draw, write ``summary.json``."""
        return run_mission(scn, run, opts)

    def describe(self, summary: dict[str, Any]) -> list[str]:
        """The outcome (and why), the load's error, how the run ended."""
        if "outcome" not in summary:
            return []
        line = f"outcome: {summary['outcome']} ({summary.get('outcome_reason', '')})"
        if summary.get("load_position_error_mm") is not None and summary["outcome"] != "success":
            line += (f"; load {summary['load_position_error_mm']:.1f} mm from "
                     f"{summary['target_slot']}, tilted {summary['load_tilt_deg']:.1f} deg")
        ended = summary.get("ended_by")
        if ended == "job_done":
            line += f"; ended at {summary.get('sim_time_s', 0):.2f} s"
        elif ended:
            line += f"; ended by {ended}"
        return [line]

    def default_duration_s(self, raw: dict[str, Any]) -> float | None:
        """A scenario without ``duration_s``: its mission's limit (:func:`mission_limit_s`)."""
        m = (raw.get("options") or {}).get("mission")
        if not isinstance(m, str):
            return None
        plant = raw.get("plant") or {}
        params = plant.get("params")
        ppath = Path(params) if isinstance(params, str) and params else cell_mod.PARAMS
        if not ppath.is_absolute():
            ppath = REPO / ppath
        return mission_limit_s(rcl.load_mission(resolve_path(m), cell_mod.load(ppath)))

    def fault_plan(self, scn: Scenario, p: Any, mode: str) -> None:
        """The scenario's mission (``options.mission``), checked, as the host's text."""
        m = _load(scn, RobotOptions())
        p.host_script = p.host_script or SCRIPT
        p.host_options = {**scn.host_options, "text": m.text}

    def fault_evidence(self, scn: Scenario, rec: dict[str, Any]) -> None:
        """The mission's analysis (steps, load, outcome) as ``rec["robot"]``."""
        traj = Path(rec["run_dir"]) / "trajectory.csv"
        if not traj.is_file():
            return
        summ = rec["summary"] or {}
        try:
            cell = _cell(scn)
            rec["robot"] = rm.analyse(rm.read_trajectory(traj), _load(scn, RobotOptions()),
                                      cell, summ.get("host", {}),
                                      events=rm.bus_events(Path(rec["run_dir"]) / "bus.log"))
        except (HilError, ValueError, KeyError) as exc:
            rec["robot"] = {"error": str(exc)}

    def fault_outputs(self, scn: Scenario, rec: dict[str, Any], mode: str) -> dict[str, Any]:
        """The bus log converted, the mission's analysis (``rec["robot"]``) and, when the
        scenario draws, ``robot3d.png`` and ``timeline.png``."""
        out = super().fault_outputs(scn, rec, mode)
        r = rec.get("robot") or {}
        out.update({k: v for k, v in r.items() if k != "error"})
        run_dir = Path(rec["run_dir"])
        traj = run_dir / "trajectory.csv"
        if scn.plots and traj.is_file() and "outcome" in r:
            from hil_bridge.vehicles.robot import plots

            tr = rm.read_trajectory(traj)
            title = f"{scn.name} + faults ({r['outcome']})"
            out["outputs"]["robot3d"] = str(plots.plot_robot3d(
                tr, _cell(scn), _load(scn, RobotOptions()), run_dir / "robot3d.png", title,
                scn.plant_params))
            out["outputs"]["timeline"] = str(plots.plot_timeline(
                tr, r.get("steps", []), rm.bus_events(run_dir / "bus.log") or [],
                run_dir / "timeline.png", title))
        return out

    def detectors(self) -> dict[str, Check]:
        """robot_error, robot_reject."""
        return faults.DETECTORS

    def safe_states(self) -> dict[str, Check]:
        """robot_stopped."""
        return faults.SAFE_STATES

    def recoveries(self) -> dict[str, Check]:
        """mission."""
        return faults.RECOVERIES

    def limits(self, ev: Evidence) -> list[str]:
        """The load dropped outside a slot, a collision."""
        return faults.limits(ev.rec)

    def target_label(self, target: int) -> str:
        """J1..J8 for the joints, robot_ctrl for 17."""
        return "robot_ctrl" if target == 17 else f"J{target}"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of this kind."""
    p.add_argument("--mission", type=Path,
                   help="RCL file (default: the scenario's options.mission); - reads the "
                        "plan typed in on stdin up to Ctrl-D (kept as OUT/mission.rcl)")
    p.add_argument("--path", type=Path,
                   help="a Cartesian path file (t_s,x,y,z,roll,pitch,yaw) instead of --mission: "
                        "one MOVETO per pose; writes joint_path.csv (docs/robot.md)")
    p.add_argument("--replay", type=Path,
                   help="a joint trajectory saved by --path (OUT/joint_path.csv) instead of "
                        "--mission: one MOVEJ per row; writes this run's joint_path.csv")
    p.add_argument("--step", choices=("auto", "manual"), default="auto",
                   help="manual: each Table 1 step starts only on an operator command "
                        "(RC_OPERATOR next-step)")
    p.add_argument("--operator", choices=("stdin", "auto"), default="stdin",
                   help="with --step manual: stdin (type n and Enter for the next step, "
                        "a and Enter to abort; the run keeps to the wall clock while the "
                        "firmware waits) or auto (the host answers after 0.2 s of sim time)")
    p.add_argument("--unchecked", action="store_true",
                   help="send the file as written, without the host-side RCL check "
                        "(to see the firmware reject it)")
    p.add_argument("--no-plots", action="store_true",
                   help="draw no figures (robot3d.png, timeline.png)")


def mission_limit_s(m: rcl.Mission) -> float:
    """The default limit of a run of ``m`` (s; :data:`LIMIT_PER_MOVE_S`, ...)."""
    n_move = len(m.moves)
    return LIMIT_PER_MOVE_S * n_move + LIMIT_PER_COMMAND_S * (len(m.commands) - n_move) \
        + LIMIT_MARGIN_S


def resolve_path(m: str, flag: str = "--mission") -> Path:
    """A mission or path file as given, else below the repository; ``FLAG FILE: no such
    file`` (exit 2) when neither is."""
    path = Path(m)
    if not path.is_absolute() and not path.is_file():
        path = REPO / path
    if not path.is_file():
        raise ConfigError(f"{flag} {m}: no such file")
    return path


def _mission_path(scn: Scenario, opts: RobotOptions) -> Path:
    m = opts.mission or scn.kind_options.get("mission")
    if not m:
        raise ConfigError(f"scenario {scn.path}: no mission (give --mission FILE or set "
                          "options.mission)")
    return resolve_path(str(m))


def _cell(scn: Scenario) -> cell_mod.Cell:
    return cell_mod.load(scn.plant_params or cell_mod.PARAMS)


def _load(scn: Scenario, opts: RobotOptions) -> rcl.Mission:
    return rcl.load_mission(_mission_path(scn, opts), _cell(scn))


class _Operator:
    """``--step manual --operator stdin``: ``n`` + Enter on stdin sends ``RC_OPERATOR``
    next-step (``a``: abort) on the run's monitor channel, from the run's poll hook."""

    def __init__(self, channel: str) -> None:
        self.bus = open_bus(channel)
        self.sent = 0
        self.eof = False
        self.fd = sys.stdin.fileno()
        self._buf = b""

    def poll(self, _t: float | None, _parts: Any) -> None:
        from hil_bridge.vehicles.robot.mission import operator_frame

        # the descriptor itself, not sys.stdin: its buffer would hide lines from select
        while not self.eof and select.select([self.fd], [], [], 0)[0]:
            chunk = os.read(self.fd, 4096)
            if not chunk:
                self.eof = True
                break
            self._buf += chunk
        while b"\n" in self._buf:
            line, self._buf = self._buf.split(b"\n", 1)
            cmd = line.decode(errors="replace").strip().lower()
            if cmd in ("n", "next", ""):
                self.bus.send(operator_frame("next_step"))
                self.sent += 1
            elif cmd in ("a", "abort"):
                self.bus.send(operator_frame("abort"))
                self.sent += 1

    def close(self) -> None:
        self.bus.shutdown()


def _typed_in(out_dir: Path) -> Path:
    """``--mission -``: the plan typed in (or piped) on stdin up to end of file (Ctrl-D),
    kept as ``OUT/mission.rcl`` (the run's record of it)."""
    if sys.stdin.isatty():
        sys.stderr.write("robot-move: type the RCL mission, one command per line; "
                         "end with Ctrl-D\n")
        sys.stderr.flush()
    text = sys.stdin.read()
    path = out_dir / "mission.rcl"
    path.write_text(text)
    return path


def _rc_node(n: Any, scn: Scenario, opts: RobotOptions) -> Any:
    """robot_ctrl's node with the run's cell (``--params``: the plant's parameter file
    unless the node names one) and ``--step manual``."""
    if n.program != ROBOT_CTRL.name:
        return n
    o = dict(n.options)
    if "params" not in o and scn.plant_params is not None:
        o["params"] = str(scn.plant_params)
    if opts.step == "manual":
        o["step"] = "manual"
    return dataclasses.replace(n, options=o)


def run_mission(scn: Scenario, run: Any, opts: RobotOptions) -> dict[str, Any]:
    """One mission into ``run.out``: run, analyse, draw, write ``summary.json``."""
    out_dir = run.out
    cell = _cell(scn)
    poses = None
    given = [f for f, v in (("--mission", opts.mission), ("--path", opts.path),
                            ("--replay", opts.replay)) if v is not None]
    if len(given) > 1:
        raise ConfigError(f"give one of --mission, --path, --replay, not {' and '.join(given)}")
    if opts.path is not None:
        path = resolve_path(str(opts.path), "--path")
        m, poses = cpath.to_mission(path, cell)
    elif opts.replay is not None:
        path = resolve_path(str(opts.replay), "--replay")
        m, poses = cpath.replay_mission(path, cell)
    elif opts.mission is not None and str(opts.mission) == "-":
        path = _typed_in(out_dir)
    else:
        path = _mission_path(scn, opts)
    if poses is None and opts.unchecked:
        text = path.read_text()
        try:
            m = rcl.parse_rcl(text, cell, str(path))
        except ConfigError:
            m = rcl.Mission(str(path), text, ())
    elif poses is None:
        m = rcl.load_mission(path, cell)
    manual_stdin = opts.step == "manual" and opts.operator == "stdin"
    limit_from = "scenario" if "duration_s" in scn.raw else "mission"
    if limit_from == "mission":
        scn = dataclasses.replace(scn, duration_s=mission_limit_s(m) if m.commands
                                  else LIMIT_MARGIN_S)
    if manual_stdin:
        scn = dataclasses.replace(scn, duration_s=scn.duration_s + MANUAL_EXTRA_S)
    scn = dataclasses.replace(scn, nodes=[_rc_node(n, scn, opts) for n in scn.nodes])
    hopts = {**scn.host_options, "text": m.text, "step": opts.step, "operator": opts.operator}
    own_base = run.base is None
    base = run_base(scn.transport) if run.base is None else run.base
    op = None
    try:
        p = plan(scn, out_dir, base=base, pin_cpu=run.cpu, progress=run.progress,
                 monitor=run.monitor)
        p.host_script = p.host_script or SCRIPT
        p.host_options = hopts
        if manual_stdin:
            op = _Operator(p.monitor)
            p.on_poll = op.poll
            sys.stderr.write("robot-move: --step manual: type n and Enter for each next step "
                             "(a and Enter: abort)\n")
        try:
            s = run_processes(p)
        finally:
            if op is not None:
                op.close()
    finally:
        if own_base:
            release_base(base)
    s["mission"] = str(path)
    s["step_mode"] = opts.step
    s["outputs"] = recorder.finish_outputs(scn, out_dir)
    s["monitor_channel"] = p.monitor or derive_channel(base, 0)
    s["limit_s"] = scn.duration_s
    s["limit_from"] = limit_from
    host = s.get("host", {})
    tr = rm.read_trajectory(out_dir / "trajectory.csv")
    events = rm.bus_events(out_dir / "bus.log")
    s.update(rm.analyse(tr, m, cell, host, ended_by(s.get("plant", {}).get("end"), host),
                        events))
    if poses is not None:
        rows = cpath.joint_trajectory(tr, events or host.get("events", []), poses)
        s["outputs"]["joint_path"] = str(cpath.write_joint_trajectory(
            rows, out_dir / "joint_path.csv"))
        s["path_poses"], s["path_poses_reached"] = len(poses), len(rows)
    if scn.plots and not opts.no_plots:
        from hil_bridge.vehicles.robot import plots  # matplotlib: only when figures are drawn

        title = f"{scn.name}: {path.name} ({s['outcome']})"
        s["outputs"]["robot3d"] = str(plots.plot_robot3d(tr, cell, m, out_dir / "robot3d.png",
                                                         title, scn.plant_params))
        evs = events or host.get("events", [])
        s["outputs"]["timeline"] = str(plots.plot_timeline(tr, s["steps"], evs,
                                                           out_dir / "timeline.png", title))
    write_summary(out_dir, s)
    return s


def ended_by(plant_end: str | None, host: dict[str, Any]) -> str:
    """``job_done`` (the host ended the run), ``limit`` or the plant's ``end``."""
    if plant_end == "host_done":
        return "job_done"
    if plant_end in ("duration_limit", "duration"):
        return "limit"
    return str(plant_end or "unknown")
