"""Kind ``heli``: fly an FCL mission with the WITAS helicopter (docs/helicopter.md).

``hil run heli-mission --mission examples/square.fcl --out DIR`` checks the
mission (grammar, the firmware's envelope, not below the plant's terrain),
starts the plant (model ``helicopter``), ``flight_ctrl`` and the lockstep host
script :func:`hil_bridge.vehicles.heli.mission.script_mission`, which ends the
run when the job is done; ``duration_s`` is a limit, by default the
mission's own (:func:`hil_bridge.vehicles.heli.mission.mission_limit_s`). Then it
writes ``flight3d.png`` (the paper's picture), ``timeline.png`` and
``summary.json`` with ``points_reached``, ``max_deviation_m``,
``landing_vertical_speed_mps``, ``landing_tilt_deg``, ``settled``, ``ended_by``,
``limit_s``, ``limit_from`` and ``outcome`` (``docs/helicopter.md``).
"""

from __future__ import annotations

import argparse
import dataclasses
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_bridge import recorder
from hil_bridge.bus import derive_channel, release_base, run_base
from hil_bridge.errors import ConfigError, HilError
from hil_bridge.run import plan, run_processes, write_summary
from hil_bridge.scenario import REPO, Node, Scenario
from hil_bridge.vehicles import Check, Evidence, Kind, Program, RunOptions
from hil_bridge.vehicles.firmware import FIRMWARES, arm_image, arm_loads
from hil_bridge.vehicles.heli import faults, fcl, terrain
from hil_bridge.vehicles.heli import mission as heli

#: the host script of a mission run
SCRIPT = "hil_bridge.vehicles.heli.mission:script_mission"


@dataclass(frozen=True)
class HeliOptions:
    """Options of ``hil run heli-mission`` (see :func:`add_arguments`)."""

    mission: Path | None = None
    unchecked: bool = False
    terrain: str | None = None
    wind: str | None = None
    load: bool = False
    seed: int | None = None
    sensor_loss_at_s: float | None = None
    link_loss_at_s: float | None = None
    inject: list[str] = field(default_factory=list)
    inject_frames: list[str] = field(default_factory=list)
    no_plots: bool = False
    firmware: str = "native"


class HeliKind(Kind):
    """The WITAS helicopter flying an FCL mission."""

    Options = HeliOptions
    host_scripts = {"heli-mission": SCRIPT}
    #: the host.options mission.script_mission reads (commands, link_loss_at_s and
    #: inject also come from --mission, --link-loss-at-s, --inject)
    host_script_options = {"heli-mission": heli.MISSION_OPTIONS}
    has_plots = True
    benches = {"heli": "hil_bridge.vehicles.heli.bench"}
    #: the flight controller (its options as ``--key value``)
    programs = (Program("flight_ctrl", "flight", argv=lambda n, d: flight_argv(n)),
                Program("arm_flight", "flight", argv=lambda n, d: arm_flight_argv(n, d)))
    plant_models = ("helicopter",)
    scene_builder = "hil_bridge.vehicles.heli.scene:scene"

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        """``--mission`` and the flight's conditions."""
        add_arguments(p)

    def run(self, scn: Scenario, run: RunOptions, opts: HeliOptions) -> dict[str, Any]:
        """One mission: run, analyse, draw, write ``summary.json``."""
        return run_mission(scn, run, opts)

    def describe(self, summary: dict[str, Any]) -> list[str]:
        """The mission's outcome (and why), points reached, and how the run ended."""
        if "outcome" not in summary:
            return []
        why = summary.get("outcome_reason")
        line = (f"outcome: {summary['outcome']}" + (f" ({why})" if why else "")
                + (f"; points reached {summary['points_reached']}/{summary['points_total']}"
                   if "points_reached" in summary else ""))
        ended = summary.get("ended_by")
        if ended == "job_done":
            line += f"; ended with the job done at {summary.get('sim_time_s', 0):.2f} s"
        elif ended == "limit":
            line += (f"; cut by the {summary.get('limit_s', 0):g} s limit "
                     f"(from the {summary.get('limit_from', 'scenario')})")
        elif ended:
            line += f"; ended by {ended}"
        return [line]

    def default_duration_s(self, raw: dict[str, Any]) -> float | None:
        """A scenario without ``duration_s``: its mission's limit
        (:func:`hil_bridge.vehicles.heli.mission.mission_limit_s`; None without a mission)."""
        mission = (raw.get("options") or {}).get("mission")
        if not isinstance(mission, str):
            return None
        plant = raw.get("plant") or {}
        params = plant.get("params")
        ppath = Path(params) if isinstance(params, str) and params else None
        if ppath is not None and not ppath.is_absolute():
            ppath = REPO / ppath
        cmds = fcl.load_mission(_resolve(mission))
        return heli.mission_limit_s(cmds, terrain.from_plant(plant.get("options") or {}, ppath))

    def fault_plan(self, scn: Scenario, plan: Any, mode: str) -> None:
        """The scenario's mission (``options.mission``), checked, as the host's commands."""
        path = _mission_path(scn, HeliOptions())
        cmds = fcl.load_mission(path)
        fcl.check_terrain(cmds, terrain.from_plant(plan.plant_options, scn.plant_params),
                          str(path))
        plan.host_script = plan.host_script or SCRIPT
        plan.host_options = {**scn.host_options, "commands": [c.text for c in cmds]}

    def fault_evidence(self, scn: Scenario, rec: dict[str, Any]) -> None:
        """The flight's analysis (points, landing, outcome) as ``rec["heli"]``."""
        traj = Path(rec["run_dir"]) / "trajectory.csv"
        if not traj.is_file():
            return
        cmds = fcl.load_mission(_mission_path(scn, HeliOptions()))
        summ = rec["summary"] or {}
        host = summ.get("host", {})
        try:
            rec["heli"] = heli.analyse(heli.read_trajectory(traj), cmds, host,
                                       summ.get("real_time_factor"),
                                       heli.ended_by((rec.get("plant") or {}).get("end"), host),
                                       scn.duration_s)
        except (HilError, ValueError, KeyError) as exc:
            rec["heli"] = {"error": str(exc)}

    def detectors(self) -> dict[str, Check]:
        """heli_mode."""
        return faults.DETECTORS

    def safe_states(self) -> dict[str, Check]:
        """heli_landed."""
        return faults.SAFE_STATES

    def recoveries(self) -> dict[str, Check]:
        """mission."""
        return faults.RECOVERIES

    def limits(self, ev: Evidence) -> list[str]:
        """Ground impact, lost vertical or rotational control."""
        return faults.limits(ev.rec)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of this kind."""
    p.add_argument("--mission", type=Path,
                   help="FCL file (default: the scenario's options.mission)")
    p.add_argument("--unchecked", action="store_true",
                   help="send the mission's lines as written, without the host-side FCL check "
                        "(to see the firmware reject them)")
    p.add_argument("--terrain", choices=("flat", "table", "slope"),
                   help="the ground (overrides plant.options.terrain)")
    p.add_argument("--wind", choices=("none", "constant", "random", "gusts"),
                   help="the wind (overrides plant.options.wind)")
    p.add_argument("--load", action="store_true", help="attach the load under the floor")
    p.add_argument("--seed", type=int, help="plant seed (wind, sensor noise)")
    p.add_argument("--sensor-loss-at-s", type=float, help="navigation sensors go invalid at T")
    p.add_argument("--link-loss-at-s", type=float, help="the host goes silent at T")
    p.add_argument("--inject", action="append", default=[], metavar="T:TEXT",
                   help="also send TEXT over ISO-TP at sim time T (repeatable)")
    p.add_argument("--inject-frames", action="append", default=[], metavar="T:HEX[,HEX...]",
                   help="also send raw frames on the ISO-TP id at sim time T (repeatable)")
    p.add_argument("--no-plots", action="store_true",
                   help="draw no figures (flight3d.png, timeline.png)")
    p.add_argument("--firmware", default="native", choices=FIRMWARES,
                   help="native: the flight controller built for Linux (default); arm: the "
                        "flashed image build/arm/flight_ctrl.elf on an emulated STM32F407 "
                        "(docs/board.md)")


def flight_argv(n: Node) -> list[str]:
    """``flight_ctrl``'s arguments: the node's options as ``--key value``, and its
    period (the scenario's ``period_ticks``, which the plant checks against the
    node's HELLO) unless the options already give one."""
    out = Program("flight_ctrl", "flight").options_argv(n, Path())
    if "period_ticks" not in n.options:
        out += ["--period-ticks", str(n.period_ticks)]
    return out


def arm_flight_argv(n: Node, run_dir: Path) -> list[str]:
    """``build/arm/flight_ctrl.elf`` on ``arm_node`` (as ``arm_flight``): the node's id
    and period, its flash sectors and load figures in the run directory."""
    return ["--elf", str(n.options.get("elf") or arm_image("flight_ctrl")), "--node-kind",
            "flight", "--node-id", str(n.node_id), "--period-ticks", str(n.period_ticks),
            "--flash", str(run_dir / f"{n.name}.flash"),
            "--stats", str(run_dir / f"{n.name}.arm.json")]


def _mission_path(scn: Scenario, opts: HeliOptions) -> Path:
    m = opts.mission or scn.kind_options.get("mission")
    if not m:
        raise ConfigError(f"scenario {scn.path}: no mission (give --mission FILE or set "
                          "options.mission)")
    return _resolve(str(m))


def _resolve(m: str) -> Path:
    """A mission file as given, else relative to the repository."""
    path = Path(m)
    if not path.is_absolute() and not path.is_file():
        path = REPO / path
    if not path.is_file():
        raise ConfigError(f"--mission {m}: no such file")
    return path


def _raw_lines(path: Path) -> list[str]:
    lines = []
    for raw in path.read_text().splitlines():
        s = raw.split("#", 1)[0].strip()
        if s:
            lines.append(s)
    if not lines:
        raise ConfigError(f"mission {path}: no command")
    return lines


def _inject_frames(specs: list[str]) -> list[dict[str, Any]]:
    out = []
    for s in specs:
        t, sep, hexes = s.partition(":")
        frames = [h for h in hexes.split(",") if h]
        try:
            ts = float(t)
            ok = sep and ts >= 0 and frames and all(1 <= len(bytes.fromhex(h)) <= 8
                                                   for h in frames)
        except ValueError:
            ok = False
        if not ok:
            raise ConfigError(f"--inject-frames {s!r}: want T:HEX[,HEX...] (1..8 bytes each)")
        out.append({"t_s": ts, "frames": frames})
    return out


def _inject(specs: list[str]) -> list[dict[str, Any]]:
    out = []
    for s in specs:
        t, sep, text = s.partition(":")
        try:
            ts = float(t)
        except ValueError:
            ts = -1.0
        if not sep or ts < 0 or not text:
            raise ConfigError(f"--inject {s!r}: want T:TEXT with T >= 0 (sim seconds)")
        out.append({"t_s": ts, "text": text})
    return out


class RealtimeHost:
    """The mission sender in real time (``--realtime``: no TICK for a host participant):
    :func:`hil_bridge.vehicles.heli.mission.script_mission` driven by the wall clock from the run's
    poll hook, on the monitor channel (frames sent there enter the run)."""

    def __init__(self, channel: str, options: dict[str, Any], out_dir: Path) -> None:
        from hil_bridge.bus import open_bus
        from hil_bridge.lockstep import Host

        self.bus = open_bus(channel)
        self.host = Host(self.bus.send, options, out_dir, period_ticks=10, tick_s=0.001)
        #: set when the script ends the run (its job is done): the run's ``stop``
        self.done = threading.Event()
        self.host.end_run = self.done.set
        self.gen = heli.script_mission(self.host)
        self.t0: float | None = None
        self.next_tick = 0

    def poll(self, _t_sim: float | None, _parts: Any) -> None:
        """One wall-clock poll: hand received frames over, run the script when due."""
        now = time.monotonic()
        if self.t0 is None:
            self.t0 = now
        self.host.tick = int((now - self.t0) * 1000)
        while (m := self.bus.recv(0)) is not None:
            for h in self.host.handlers:
                h(m)
        if self.host.tick >= self.next_tick:
            self.next_tick = self.host.tick + next(self.gen)

    def close(self) -> dict[str, Any]:
        """Stop; the script's results."""
        self.bus.shutdown()
        return dict(self.host.result)


def run_mission(scn: Scenario, run: RunOptions, opts: HeliOptions) -> dict[str, Any]:
    """One mission into ``run.out``: run, analyse, draw, write ``summary.json``."""
    out_dir = run.out
    path = _mission_path(scn, opts)
    if opts.unchecked:
        texts = _raw_lines(path)
        try:
            cmds = fcl.parse_fcl("\n".join(texts), str(path))
        except ConfigError:
            cmds = []
    else:
        cmds = fcl.load_mission(path)
        texts = [c.text for c in cmds]
    popts = dict(scn.plant_options)
    for key, val in (("terrain", opts.terrain), ("wind", opts.wind), ("seed", opts.seed)):
        if val is not None:
            popts[key] = val
    if opts.load:
        popts["load"] = "on"
    if opts.sensor_loss_at_s is not None:
        popts["sensor_loss_at_s"] = opts.sensor_loss_at_s
    ground = terrain.from_plant(popts, scn.plant_params)
    if not opts.unchecked:
        fcl.check_terrain(cmds, ground, str(path))
    # duration_s is a limit: the scenario's or --set's, else this mission's own
    limit_from = "scenario" if "duration_s" in scn.raw else "mission"
    if limit_from == "mission" and cmds:
        scn = dataclasses.replace(scn, duration_s=heli.mission_limit_s(cmds, ground))
    hopts = {**scn.host_options, "commands": texts}
    if opts.link_loss_at_s is not None:
        hopts["link_loss_at_s"] = opts.link_loss_at_s
    hopts["inject"] = (list(hopts.get("inject", [])) + _inject(opts.inject)
                       + _inject_frames(opts.inject_frames))
    if opts.firmware == "arm":
        scn = dataclasses.replace(scn, nodes=[
            dataclasses.replace(n, program="arm_flight") if n.program == "flight_ctrl" else n
            for n in scn.nodes])
    own_base = run.base is None
    base = run_base(scn.transport) if run.base is None else run.base
    try:
        p = plan(scn, out_dir, base=base, pin_cpu=run.cpu, progress=run.progress,
                 monitor=run.monitor)
        p.host_script = p.host_script or SCRIPT
        p.host_options = hopts
        p.plant_options = popts
        rt = None
        if scn.time_mode == "realtime":
            rt = RealtimeHost(p.monitor, hopts, out_dir)
            p.host_script = None
            p.on_poll = rt.poll
            p.stop = rt.done
        try:
            s = run_processes(p)
        finally:
            if rt is not None:
                host_result = rt.close()
        if rt is not None:
            s["host"] = host_result
    finally:
        if own_base:
            release_base(base)
    s["seed"] = scn.seed
    s["mission"] = str(path)
    s["plant_options"] = popts
    s["outputs"] = recorder.finish_outputs(scn, out_dir)
    s["monitor_channel"] = p.monitor or derive_channel(base, 0)
    s["limit_s"] = scn.duration_s
    s["limit_from"] = limit_from
    if opts.firmware != "native":
        s["firmware"] = opts.firmware
        s["cpu_load"] = arm_loads(out_dir)
        s["cpu_load_max"] = {k: v["cpu_load_max"] for k, v in s["cpu_load"].items()}
    tr = heli.read_trajectory(out_dir / "trajectory.csv")
    host = s.get("host", {})
    s.update(heli.analyse(tr, cmds, host, s.get("real_time_factor"),
                          heli.ended_by(s.get("plant", {}).get("end"), host), scn.duration_s))
    if scn.plots and not opts.no_plots:
        title = f"{scn.name}: {path.name} ({s['outcome']})"
        from hil_bridge.vehicles.heli import plots  # matplotlib: only when figures are drawn

        s["outputs"]["flight3d"] = str(plots.plot_flight(tr, cmds, out_dir / "flight3d.png",
                                                        title, ground))
        s["outputs"]["timeline"] = str(plots.plot_timeline(
            tr, out_dir / "timeline.png", host.get("events", []), title,
            s.get("outcome_reason", ""), cmds))
    write_summary(out_dir, s)
    return s
