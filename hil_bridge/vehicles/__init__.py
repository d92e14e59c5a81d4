"""Vehicles and their scenario kinds, behind one :class:`Kind` interface.

A scenario's ``kind`` names a :class:`Kind`; ``hil run``, ``hil inject``,
``hil campaign`` and ``hil bench`` use only this interface, never a
vehicle's name. Each vehicle is one package (``hil_bridge/vehicles/youbot/``,
``hil_bridge/vehicles/heli/``) holding its driver, host scripts, kind,
analysis, figures, bench and fault detectors; ``basic`` is the generic kind
(one run of the scenario as written).

Kinds are found the way python-can finds its interfaces: :data:`KINDS` maps a
name to ``"module:Class"``, imported only when asked for, and the entry-point
group ``hil_bridge.kinds`` adds out-of-tree vehicles::

    [project.entry-points."hil_bridge.kinds"]
    rover = "my_rover.kind:RoverKind"

A new in-tree vehicle is its own package plus one line in :data:`KINDS` (and,
on the C side, its firmware app and plant model). Its package holds, as the
youBot's and the helicopter's do:

* ``__init__.py``: what the package has;
* ``kind.py``: the :class:`Kind` subclass, its options dataclass, its run
  (plan, analysis, outputs) and the :class:`Program` of its firmware
  (``youbot/nodes.py``: how node options become ``joint_ctrl``'s argv);
* the host side of its protocol (``youbot/driver.py``, ``heli/mission.py``)
  and its host scripts (``youbot/scripts.py``);
* ``faults.py``: its detectors, safe states, recoveries and limits;
* ``bench.py``: ``hil bench NAME``; ``plots.py``: its figures.

What a kind gives (override what applies; the defaults do nothing):

* its command-line options: :meth:`Kind.add_arguments` adds them to the
  parser, :attr:`Kind.Options` is the dataclass they are parsed into (field
  names = argparse ``dest``), built once by :meth:`Kind.options`;
* its run plan, analysis and outputs: :meth:`Kind.run`;
* its host scripts by short name: :attr:`Kind.host_scripts`, and the
  ``host.options`` each reads: :attr:`Kind.host_script_options` (checked when
  a scenario is loaded);
* whether it draws figures: :attr:`Kind.has_plots`;
* the firmware programs its scenarios' nodes run: :attr:`Kind.programs`
  (:class:`Program`: the executable, its ``SIM_HELLO`` node kind, how node
  options become its argv, the hub's acceptance filter for its port);
* its benches: :attr:`Kind.benches` (``hil bench NAME`` -> module; the module
  defines ``run(args)``, optionally ``add_arguments(parser)`` and
  ``describe(result)``);
* the console lines that say how a run went: :meth:`Kind.describe`;
* its 3D scene for ``run.mcap``, ``hil view`` and ``hil render``:
  :attr:`Kind.plant_models` (the plant models, ``plant_summary.json``
  ``model``, whose runs it draws) and :attr:`Kind.scene_builder`
  (``"module:function"``, ``function(run_dir, trajectory)`` returns a
  :class:`hil_bridge.view.scene.Scene`);
* its fault runs (``hil inject``, ``hil campaign``): :meth:`Kind.fault_plan`
  prepares the plan, :meth:`Kind.fault_evidence` adds its own analysis to the
  run record, :meth:`Kind.detectors`, :meth:`Kind.safe_states` and
  :meth:`Kind.recoveries` name the checks a campaign row may ask for,
  :meth:`Kind.limits` lists the limits the run violated,
  :meth:`Kind.configured_safe_state` names the safe state the run configured
  and :meth:`Kind.fault_outputs` writes the kind's usual outputs of a fault run.
"""

from __future__ import annotations

import abc
import argparse
import dataclasses
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

from hil_bridge.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover - types only
    from hil_bridge.recorder import Frame
    from hil_bridge.run import RunPlan
    from hil_bridge.scenario import Node, Scenario

#: Built-in kinds: scenario ``kind`` -> ``"module:Class"`` (imported when asked for).
KINDS: dict[str, str] = {
    "basic": "hil_bridge.vehicles.basic:BasicKind",
    "youbot-ptp": "hil_bridge.vehicles.youbot.kind:PtpKind",
    "heli": "hil_bridge.vehicles.heli.kind:HeliKind",
    "robot-move": "hil_bridge.vehicles.robot.kind:RobotKind",
    "robot-heli": "hil_bridge.vehicles.robot_heli.kind:RobotHeliKind",
}

#: Entry-point group of out-of-tree kinds (name -> ``module:Class``).
ENTRY_POINT_GROUP = "hil_bridge.kinds"


@dataclass(frozen=True)
class RunOptions:
    """The options every kind takes (``hil run``), parsed once.

    ``--transport``, ``--realtime`` and ``--set`` are applied to the scenario
    before the kind sees it; these are what is left for the run itself.
    """

    #: output directory
    out: Path
    #: base channel of the run (None: a free one, :func:`hil_bridge.bus.run_base`)
    base: str | None = None
    #: monitor channel instead of the base's channel 0
    monitor: str | None = None
    #: pin every process to this CPU (None: unpinned)
    cpu: int | None = None
    #: no progress bar
    quiet: bool = False
    #: how ``cpu`` was chosen (:class:`hil_bridge.placement.Placement`; reported in the summary)
    placement: Any = None
    #: ``--view``: serve the live page on 127.0.0.1 at this port (None: no page)
    view_port: int | None = None

    @property
    def progress(self) -> bool:
        """Whether to show the progress bar."""
        return not self.quiet


def opt_str(v: Any) -> str:
    """A scenario option as a command-line value (booleans on/off, lists comma-joined)."""
    if isinstance(v, bool):
        return "on" if v else "off"
    if isinstance(v, list):
        return ",".join(opt_str(x) for x in v)
    return str(v)


@dataclass(frozen=True)
class Program:
    """A firmware program a scenario's node may run (``nodes[].program``)."""

    #: the name in scenarios and of the executable in ``build/bin``
    name: str
    #: its ``SIM_HELLO.node_kind`` (a name of the DBC's value table)
    node_kind: str
    #: ``argv(node, run_dir)``: the node's options as arguments (default: ``--key
    #: value`` for each, ``_`` read as ``-``)
    argv: Callable[[Node, Path], list[str]] | None = None
    #: ``port_filter(node)``: the hub's acceptance filter for the node's port
    #: (``ID:MASK,...``), or None to accept every frame
    port_filter: Callable[[Node], str | None] | None = None

    def options_argv(self, node: Node, run_dir: Path) -> list[str]:
        """The node's options as arguments of this program."""
        if self.argv is not None:
            return self.argv(node, run_dir)
        out: list[str] = []
        for k, v in node.options.items():
            out += [f"--{k.replace('_', '-')}", opt_str(v)]
        return out


@dataclass(frozen=True)
class NoOptions:
    """Options of a kind that adds none."""


@dataclass
class Evidence:
    """What a fault check looks at: the run's own records (docs/faults.md)."""

    scn: Scenario
    out_dir: Path
    #: the run record of :func:`hil_bridge.campaign.run_with_faults`
    rec: dict[str, Any]
    #: the hub's bus log
    frames: list[Frame]
    #: the node number the row looks at (None: none given)
    target: int | None
    #: the NAME of ``detect = "check:NAME"`` ("" when there is none)
    arg: str
    onset_us: int
    #: end of the last fault (its onset when it has no end)
    end_us: int
    #: when the detector fired (None: it did not, or no detector)
    t_det_us: int | None = None


@dataclass(frozen=True)
class Check:
    """One named fault check of a kind: a detector (returns the sim time in us
    it fired, or None), a safe state (returns ``(reached, since_s)``, either
    None when not measured) or a recovery (returns True/False/None)."""

    fn: Callable[[Evidence], Any]
    #: what the check says, for error messages and docs
    help: str = ""
    #: the NAMEs ``check:NAME`` accepts (empty: the check takes no NAME)
    args: tuple[str, ...] = ()
    #: whether it needs the row's ``target`` (without one it measures nothing)
    needs_target: bool = True


class Kind(abc.ABC):
    """A scenario kind (the interface; see the module docstring)."""

    #: the scenario ``kind`` (set by :func:`get`)
    name: ClassVar[str] = ""
    #: the dataclass :meth:`options` builds from the parsed arguments
    Options: ClassVar[type] = NoOptions
    #: host scripts by short name: ``host.script = "NAME"`` -> ``"module:function"``
    host_scripts: ClassVar[dict[str, str]] = {}
    #: the ``host.options`` each host script reads, by short name (a scenario's
    #: other keys are refused); a script not listed here is not checked
    host_script_options: ClassVar[dict[str, frozenset[str]]] = {}
    #: whether the kind draws figures (``outputs.plots = true`` is refused otherwise)
    has_plots: ClassVar[bool] = False
    #: ``hil bench NAME`` -> the bench's module
    benches: ClassVar[dict[str, str]] = {}
    #: the firmware programs this vehicle brings
    programs: ClassVar[tuple[Program, ...]] = ()
    #: the plant models (``plant_summary.json`` ``model``) whose runs :attr:`scene_builder` draws
    plant_models: ClassVar[tuple[str, ...]] = ()
    #: ``"module:function"``: ``function(run_dir, trajectory)`` returns the run's 3D
    #: scene (:class:`hil_bridge.view.scene.Scene`); None: the viewer plots the trajectory only
    scene_builder: ClassVar[str | None] = None

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Add the kind's own options to ``hil run``'s parser (optional)."""
        return None

    def options(self, args: argparse.Namespace | None = None) -> Any:
        """The kind's :attr:`Options` from parsed arguments (None: the defaults)."""
        if args is None:
            return self.Options()
        return self.Options(**{f.name: vars(args)[f.name]
                               for f in dataclasses.fields(self.Options)})

    @abc.abstractmethod
    def run(self, scn: Scenario, run: RunOptions, opts: Any) -> dict[str, Any]:
        """Run the scenario into ``run.out``; write and return ``summary.json``'s dict
        (every kind defines it: a class without it cannot be made)."""

    def describe(self, summary: dict[str, Any]) -> list[str]:
        """Console lines saying how the run went, beyond its times (e.g. its outcome)."""
        return []

    def default_nodes(self, scn: Scenario) -> list[Node]:
        """The nodes of a scenario that lists none (``[[nodes]]`` omitted): empty,
        or a kind's own set (robot-heli: the two vehicles' nodes)."""
        return []

    def default_duration_s(self, raw: dict[str, Any]) -> float | None:
        """The limit of a scenario (its parsed TOML, ``raw``) that gives no
        ``duration_s`` (None: it must give one)."""
        return None

    # ----------------------------------------------------------------- fault runs

    def fault_modes(self) -> tuple[str, ...]:
        """The values ``hil inject --mode`` / a campaign row's ``mode`` may take
        (the first is the default)."""
        return ("default",)

    def fault_plan(self, scn: Scenario, plan: RunPlan, mode: str) -> None:
        """Prepare a fault run's plan (host and plant options) for ``mode``
        (optional)."""
        return None

    def fault_evidence(self, scn: Scenario, rec: dict[str, Any]) -> None:
        """Add the kind's own analysis of a finished fault run to ``rec``
        (optional)."""
        return None

    def detectors(self) -> dict[str, Check]:
        """The kind's detectors (``detect = "NAME[:ARG]"``), beside the generic ones."""
        return {}

    def safe_states(self) -> dict[str, Check]:
        """The kind's safe-state checks (``safe = "NAME"``)."""
        return {}

    def recoveries(self) -> dict[str, Check]:
        """The kind's recovery checks (``recover = "NAME"``)."""
        return {}

    def limits(self, ev: Evidence) -> list[str]:
        """The limits the run violated, in words."""
        return []

    def inject_recovery(self, detect: str) -> str:
        """The recovery ``hil inject --detect DETECT`` judges (a name of :meth:`recoveries`)."""
        return "none"

    def configured_safe_state(self, scn: Scenario, rec: dict[str, Any], target: int | None,
                              detect: str) -> str | None:
        """The safe state (a name of :meth:`safe_states`) this fault run configured its
        firmware to take on what ``detect`` detects at ``target``, from the run record
        of :func:`hil_bridge.campaign.run_with_faults`; None when it configured none.
        ``hil inject`` judges it; a campaign row naming another one differs."""
        return None

    def fault_outputs(self, scn: Scenario, rec: dict[str, Any], mode: str) -> dict[str, Any]:
        """The kind's usual outputs of a finished fault run (``hil inject``), e.g. the
        bus log converted and its figures; returns what it adds to the run's
        ``summary.json`` (at least ``outputs``)."""
        from hil_bridge import recorder

        return {"outputs": recorder.finish_outputs(scn, Path(rec["run_dir"]))}

    def target_label(self, target: int) -> str:
        """How the campaign table names a row's target node."""
        return f"node{target}"


def _registry() -> dict[str, str]:
    reg = dict(KINDS)
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        reg.setdefault(ep.name, ep.value)
    return reg


def names() -> list[str]:
    """The kinds known (built in and installed)."""
    return sorted(_registry())


_LOADED: dict[str, Kind] = {}


def get(kind: str) -> Kind:
    """The :class:`Kind` called ``kind`` (imported on first use).

    :raises ConfigError: when there is none.
    """
    if kind in _LOADED:
        return _LOADED[kind]
    reg = _registry()
    spec = reg.get(kind)
    if spec is None:
        raise ConfigError(f"scenario kind {kind!r}: unknown (known: {', '.join(sorted(reg))})")
    mod_name, _, cls_name = spec.partition(":")
    try:
        cls = getattr(importlib.import_module(mod_name), cls_name)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"scenario kind {kind!r}: cannot load {spec}: {exc}") from None
    if not (isinstance(cls, type) and issubclass(cls, Kind)):
        raise ConfigError(f"scenario kind {kind!r}: {spec} is not a hil_bridge Kind")
    obj = cls()
    obj.name = kind  # type: ignore[misc]
    _LOADED[kind] = obj
    return obj


def host_script(name: str) -> str | None:
    """``module:function`` of a host script's short name, from every kind; or None."""
    for k in names():
        spec = get(k).host_scripts.get(name)
        if spec:
            return spec
    return None


def resolve_host_script(spec: str) -> str:
    """``module:function`` of ``spec``: itself, or the script a kind names so.

    :raises ConfigError: a name no kind gives.
    """
    if ":" in spec:
        return spec
    full = host_script(spec)
    if full is None:
        raise ConfigError(f"host script {spec!r}: not module:function and not a built-in"
                          f" ({', '.join(host_script_names())})")
    return full


def host_script_options(name: str) -> frozenset[str] | None:
    """The ``host.options`` the host script called ``name`` declares (from the kind
    that brings it), or None when it declares none (then they are not checked)."""
    for k in names():
        kind = get(k)
        if name in kind.host_scripts:
            return kind.host_script_options.get(name)
    return None


def host_script_names() -> list[str]:
    """Every short host-script name of every kind."""
    return sorted({n for k in names() for n in get(k).host_scripts})


def programs() -> dict[str, Program]:
    """Every firmware program of every kind, by name."""
    return {p.name: p for k in names() for p in get(k).programs}


def program(name: str) -> Program:
    """The :class:`Program` called ``name``.

    :raises ConfigError: when no kind brings it.
    """
    progs = programs()
    if name not in progs:
        raise ConfigError(f"node program {name!r}: unknown (one of {', '.join(sorted(progs))})")
    return progs[name]


def benches() -> dict[str, str]:
    """``hil bench`` names the kinds give -> their modules."""
    out: dict[str, str] = {}
    for k in names():
        out.update(get(k).benches)
    return out
