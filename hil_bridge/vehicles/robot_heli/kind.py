"""Kind ``robot-heli``: the service robot loads the landed helicopter, the helicopter
flies with the load (docs/robot.md, "The helicopter as a container").

``hil run robot-heli --out DIR`` (``examples/robot-heli.toml``) checks both missions
(the RCL against the cell with the helicopter's container ``h1``, the FCL against the
flat ground), starts one plant (model ``robot_heli``), the robot's participants and
the helicopter's (the nodes of :data:`NODES_FROM`, the two vehicles' own scenarios,
unless the scenario lists its own) and the host script
:func:`hil_bridge.vehicles.robot_heli.mission.script_robot_heli`: the RCL, then, when
``robot_ctrl`` reported the mission done, the FCL. Then ``summary.json`` (the robot's
outcome and steps, the cube's error in its helicopter slot, the flight's outcome,
whether the cube is still attached after landing, the springs' largest stretch),
``trajectory.csv``, the bus log, ``robot3d.png`` (the loading) and ``flight3d.png``
(the flight with the cube's path).
"""

from __future__ import annotations

import argparse
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hil_bridge import params, recorder
from hil_bridge import scenario as scenario_mod
from hil_bridge.bus import derive_channel, release_base, run_base
from hil_bridge.errors import ConfigError
from hil_bridge.run import plan, run_processes, write_summary
from hil_bridge.scenario import REPO, Scenario
from hil_bridge.vehicles import Kind
from hil_bridge.vehicles.heli import fcl, terrain
from hil_bridge.vehicles.heli import mission as hm
from hil_bridge.vehicles.robot import cell as cell_mod
from hil_bridge.vehicles.robot import kind as robot_kind
from hil_bridge.vehicles.robot import mission as rm
from hil_bridge.vehicles.robot import rcl
from hil_bridge.vehicles.robot_heli import mission as rhm

#: the host script of a run
SCRIPT = "hil_bridge.vehicles.robot_heli.mission:script_robot_heli"
#: the scenarios whose nodes a robot-heli run starts (in this order: the robot's
#: joints and robot_ctrl, then the flight controller)
NODES_FROM = (REPO / "examples" / "robot-move.toml", REPO / "examples" / "heli-mission.toml")
#: the plant's model options the helicopter takes (``heli.KEY``, robot_heli.c)
HELI_OPT = "heli."
#: the combined parameter file's key of the helicopter's own file (``[parts]``)
HELI_PART = "helicopter"


@dataclass(frozen=True)
class RobotHeliOptions:
    """Options of ``hil run robot-heli``."""

    rcl: Path | None = None
    fcl: Path | None = None
    no_plots: bool = False


def _paths(raw_opts: dict[str, Any], opts: RobotHeliOptions) -> tuple[Path, Path]:
    r = opts.rcl or raw_opts.get("rcl")
    f = opts.fcl or raw_opts.get("fcl")
    if not r or not f:
        raise ConfigError("robot-heli: give both missions (--rcl FILE, --fcl FILE or the "
                          "scenario's options.rcl, options.fcl)")
    return (robot_kind.resolve_path(str(r), "--rcl"),
            robot_kind.resolve_path(str(f), "--fcl"))


def _cell(params: Path | None) -> cell_mod.Cell:
    if params is None:
        raise ConfigError("robot-heli: the scenario needs plant.params (a file with [parts] "
                          "and [h1], e.g. plant/params/robot_heli.params)")
    c = cell_mod.load(params)
    if not any(k.name.startswith(cell_mod.HELI_PREFIX) for k in c.containers):
        raise ConfigError(f"robot-heli: {params}: no helicopter container [h1]")
    return c


def heli_params(path: Path | None) -> Path | None:
    """The helicopter's own parameter file a combined file names (``[parts] helicopter``)."""
    if path is None:
        return None
    return path.parent / params.load(path).get_text(cell_mod.PARTS_SECTION, HELI_PART)


def _limit_s(m: rcl.Mission, cmds: list[fcl.FclCommand]) -> float:
    return robot_kind.mission_limit_s(m) + hm.mission_limit_s(cmds)


class RobotHeliKind(Kind):
    """The robot loads the helicopter, the helicopter flies with the load."""

    Options = RobotHeliOptions
    host_scripts = {"robot-heli": SCRIPT}
    host_script_options = {"robot-heli": rhm.SCRIPT_OPTIONS}
    has_plots = True
    plant_models = ("robot_heli",)
    scene_builder = "hil_bridge.vehicles.robot_heli.scene:scene"

    def add_arguments(self, p: argparse.ArgumentParser) -> None:
        """``--rcl``, ``--fcl``, ``--no-plots``."""
        p.add_argument("--rcl", type=Path, help="the robot's RCL mission (default: the "
                       "scenario's options.rcl)")
        p.add_argument("--fcl", type=Path, help="the helicopter's FCL mission, flown when "
                       "the robot's is done (default: the scenario's options.fcl)")
        p.add_argument("--no-plots", action="store_true", help="draw no figures")

    def default_duration_s(self, raw: dict[str, Any]) -> float | None:
        """Both missions' limits (the robot's and the helicopter's own, added)."""
        o = raw.get("options") or {}
        if not isinstance(o.get("rcl"), str) or not isinstance(o.get("fcl"), str):
            return None
        params = (raw.get("plant") or {}).get("params")
        if not isinstance(params, str):
            return None
        r, f = _paths(o, RobotHeliOptions())
        return _limit_s(rcl.load_mission(r, _cell(REPO / params)), fcl.load_mission(f))

    def default_nodes(self, scn: Scenario) -> list[Any]:
        """The two vehicles' nodes (:func:`nodes`), so that fault scripts and campaign
        rows name them (``j7``, ``fc``) as in a run."""
        return nodes(scn)

    def fault_plan(self, scn: Scenario, p: Any, mode: str) -> None:
        """Both missions (the scenario's ``options.rcl``, ``options.fcl``), checked, as
        the host's options, as a plain run starts them."""
        hopts = _prepare(scn, RobotHeliOptions())[1]
        p.host_script = p.host_script or SCRIPT
        p.host_options = hopts

    def run(self, scn: Scenario, run: Any, opts: RobotHeliOptions) -> dict[str, Any]:
        """Both missions in one run: run, analyse, draw, write ``summary.json``."""
        return run_robot_heli(scn, run, opts)

    def describe(self, summary: dict[str, Any]) -> list[str]:
        """The outcome and why."""
        if "outcome" not in summary:
            return []
        return [f"outcome: {summary['outcome']} ({summary.get('outcome_reason', '')})"]


def nodes(scn: Scenario) -> list[Any]:
    """The run's nodes: the scenario's own, else those of :data:`NODES_FROM`, with
    ``robot_ctrl`` given the run's parameter file (its cell and ``h1``)."""
    ns = list(scn.nodes)
    if not ns:
        for path in NODES_FROM:
            ns += scenario_mod.load(path).nodes
    out = []
    for n in ns:
        if n.program == "robot_ctrl" and "params" not in n.options:
            n = dataclasses.replace(n, options={**n.options, "params": str(scn.plant_params)})
        out.append(n)
    return out


def _prepare(scn: Scenario, opts: RobotHeliOptions) -> tuple[
        Scenario, dict[str, Any], rcl.Mission, list[fcl.FclCommand], cell_mod.Cell,
        Path, Path, str]:
    """Both missions checked, the run's nodes and limit, the host's options: what a
    plain run and a fault run (:meth:`RobotHeliKind.fault_plan`) start alike."""
    rpath, fpath = _paths(scn.kind_options, opts)
    cell = _cell(scn.plant_params)
    m = rcl.load_mission(rpath, cell)
    cmds = fcl.load_mission(fpath)
    heli_opts = {k[len(HELI_OPT):]: v for k, v in scn.plant_options.items()
                 if k.startswith(HELI_OPT)}
    ground = terrain.from_plant(heli_opts, heli_params(scn.plant_params))
    fcl.check_terrain(cmds, ground, str(fpath))
    limit_from = "scenario" if "duration_s" in scn.raw else "missions"
    if limit_from == "missions":
        scn = dataclasses.replace(scn, duration_s=_limit_s(m, cmds))
    scn = dataclasses.replace(scn, nodes=nodes(scn))
    ho = scn.host_options
    for key, known in (("robot", rm.MISSION_OPTIONS), ("heli", hm.MISSION_OPTIONS)):
        sub = ho.get(key, {})
        if not isinstance(sub, dict):
            raise ConfigError(f"{scn.path}: host.options.{key}: must be a table")
        for k in sorted(set(sub) - set(known)):
            raise ConfigError(f"{scn.path}: host.options.{key}.{k}: unknown (known: "
                              f"{', '.join(sorted(known))})")
    hopts = {"robot": {**dict(ho.get("robot", {})), "text": m.text},
             "heli": {**dict(ho.get("heli", {})), "commands": [c.text for c in cmds]}}
    return scn, hopts, m, cmds, cell, rpath, fpath, limit_from


def run_robot_heli(scn: Scenario, run: Any, opts: RobotHeliOptions) -> dict[str, Any]:
    """One run into ``run.out``."""
    out_dir = run.out
    scn, hopts, m, cmds, cell, rpath, fpath, limit_from = _prepare(scn, opts)
    own_base = run.base is None
    base = run_base(scn.transport) if run.base is None else run.base
    try:
        p = plan(scn, out_dir, base=base, pin_cpu=run.cpu, progress=run.progress,
                 monitor=run.monitor)
        p.host_script = p.host_script or SCRIPT
        p.host_options = hopts
        s = run_processes(p)
    finally:
        if own_base:
            release_base(base)
    s["rcl"], s["fcl"] = str(rpath), str(fpath)
    s["plant_params"] = str(scn.plant_params)
    s["outputs"] = recorder.finish_outputs(scn, out_dir)
    s["monitor_channel"] = p.monitor or derive_channel(base, 0)
    s["limit_s"], s["limit_from"] = scn.duration_s, limit_from
    host = s.get("host", {})
    tr = recorder.read_trajectory(out_dir / "trajectory.csv", min_rows=2)
    ended = hm.ended_by(s.get("plant", {}).get("end"), host.get("heli", {})
                        if host.get("heli_end_t_s") is not None else {})
    s["ended_by"] = ended
    s.update(rhm.analyse(tr, m, cell, cmds, host, rm.bus_events(out_dir / "bus.log"),
                         s.get("real_time_factor"), ended, scn.duration_s))
    if scn.plots and not opts.no_plots:
        from hil_bridge.vehicles.robot_heli import plots  # matplotlib: only when drawn

        hp = heli_params(scn.plant_params)
        assert hp is not None  # _cell refused a run without plant.params
        s["outputs"].update(plots.draw(tr, cell, m, s, out_dir, f"{scn.name} ({s['outcome']})",
                                       hp))
    write_summary(out_dir, s)
    return s

