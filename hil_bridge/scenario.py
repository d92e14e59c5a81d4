"""Scenario files: one TOML file says what a HIL run is (``docs/scenarios.md``).

A scenario names its plant model and parameters, the firmware nodes, the bus,
the time mode, the host script, the duration, the seed and the outputs.
:func:`load` validates it and returns a :class:`Scenario`; any problem is a
:class:`~hil_bridge.errors.ConfigError` naming the file and the field (the
``hil`` command prints it on one line and exits 2).
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_bridge import vehicles
from hil_bridge.errors import ConfigError
from hil_bridge.paths import REPO

EXAMPLES = REPO / "examples"

TRANSPORTS = ("udp_multicast", "socketcan", "shm")
TIME_MODES = ("lockstep", "realtime")
BUS_LOG_FORMATS = ("asc", "blf", "none")
#: a node's program when the scenario names none (older youBot scenario files)
DEFAULT_PROGRAM = "joint_ctrl"
_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_-]{0,30}$")


@dataclass
class Node:
    """One firmware node process."""

    name: str
    program: str
    node_id: int
    options: dict[str, Any] = field(default_factory=dict)
    period_ticks: int = 1


@dataclass
class Scenario:
    """A validated scenario (all defaults filled in)."""

    name: str
    path: Path | None
    kind: str
    description: str
    duration_s: float
    seed: int
    time_mode: str
    tick_us: int
    deadline_ms: int
    transport: str
    bitrate: int
    plant_model: str
    plant_params: Path | None
    plant_options: dict[str, Any]
    nodes: list[Node]
    host_script: str | None
    host_period_ticks: int
    host_options: dict[str, Any]
    bus_log: str
    trajectory: bool
    plots: bool
    log_every: int
    raw: dict[str, Any]
    kind_options: dict[str, Any]

    @property
    def ticks(self) -> int:
        """Duration in ticks."""
        return int(round(self.duration_s * 1e6 / self.tick_us))


class FieldError(ConfigError):
    """A scenario field is wrong (names the file, the dotted field and the problem)."""

    def __init__(self, where: str, fieldname: str, problem: str) -> None:
        super().__init__(f"scenario {where}: field '{fieldname}': {problem}")
        self.field = fieldname
        self.problem = problem


class _V:
    """Field access with errors that name the file and the dotted field."""

    def __init__(self, where: str) -> None:
        self.where = where

    def fail(self, fieldname: str, problem: str) -> FieldError:
        return FieldError(self.where, fieldname, problem)

    def table(self, d: dict, key: str, prefix: str, required: bool = False) -> dict:
        name = f"{prefix}{key}"
        if key not in d:
            if required:
                raise self.fail(name, "missing")
            return {}
        v = d[key]
        if not isinstance(v, dict):
            raise self.fail(name, f"must be a table, got {type(v).__name__}")
        return v

    def get(
        self,
        d: dict,
        key: str,
        prefix: str,
        typ: type | tuple[type, ...],
        default: Any = ...,
        choices: tuple | None = None,
        lo: float | None = None,
        hi: float | None = None,
    ) -> Any:
        name = f"{prefix}{key}"
        if key not in d:
            if default is ...:
                raise self.fail(name, "missing")
            return default
        v = d[key]
        if typ is float and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        types = typ if isinstance(typ, tuple) else (typ,)
        if isinstance(v, bool) and bool not in types:
            raise self.fail(name, f"must be {_tname(typ)}, got a boolean")
        if not isinstance(v, types):
            raise self.fail(name, f"must be {_tname(typ)}, got {type(v).__name__} {v!r}")
        if isinstance(v, float) and not math.isfinite(v):
            raise self.fail(name, f"must be a finite number, got {v!r}")
        if choices is not None and v not in choices:
            raise self.fail(name, f"must be one of {', '.join(map(str, choices))}, got {v!r}")
        if lo is not None and v < lo:
            raise self.fail(name, f"must be >= {lo}, got {v!r}")
        if hi is not None and v > hi:
            raise self.fail(name, f"must be <= {hi}, got {v!r}")
        return v

    def unknown(self, d: dict, known: set[str], prefix: str) -> None:
        for k in d:
            if k not in known:
                known_s = ", ".join(sorted(known))
                raise self.fail(f"{prefix}{k}", f"unknown field (known: {known_s})")


def _tname(t: type | tuple[type, ...]) -> str:
    names = {int: "an integer", float: "a number", str: "a string", bool: "a boolean",
             list: "a list", dict: "a table"}
    if isinstance(t, tuple):
        return " or ".join(names.get(x, x.__name__) for x in t)
    return names.get(t, t.__name__)


def example_names() -> list[str]:
    """The scenarios in ``examples/``: its TOML files with a ``[plant]`` table (the
    campaign file and fault scripts are not scenarios)."""
    out = []
    for x in sorted(EXAMPLES.glob("*.toml")):
        try:
            if isinstance(tomllib.loads(x.read_text()).get("plant"), dict):
                out.append(x.stem)
        except (OSError, tomllib.TOMLDecodeError):
            continue
    return out


def resolve(spec: str) -> Path:
    """A scenario name from ``examples/`` (``youbot-ptp``) or a path.

    :raises ConfigError: when neither exists.
    """
    p = Path(spec)
    if p.suffix == ".toml" and p.is_file():
        return p
    if p.is_file():
        return p
    cand = EXAMPLES / f"{spec}.toml"
    if cand.is_file():
        return cand
    names = example_names()
    raise ConfigError(
        f"no scenario {spec!r}: not a file, and not one of examples/ ({', '.join(names) or 'none'})"
    )


def apply_sets(raw: dict[str, Any], sets: list[str]) -> dict[str, Any]:
    """Apply ``--set key.sub=value`` overrides (value parsed as TOML, else a string).

    :raises ConfigError: on a malformed override.
    """
    out = copy.deepcopy(raw)
    for s in sets:
        key, eq, val = s.partition("=")
        if not eq or not key:
            raise ConfigError(f"--set {s!r}: expected key=value (e.g. duration_s=2)")
        try:
            value = tomllib.loads(f"v = {val}")["v"]
        except tomllib.TOMLDecodeError:
            value = val
        parts = key.split(".")
        d = out
        for p in parts[:-1]:
            nxt = d.setdefault(p, {})
            if not isinstance(nxt, dict):
                raise ConfigError(f"--set {s!r}: {p!r} is not a table")
            d = nxt
        d[parts[-1]] = value
    return out


def load(spec: str | Path, sets: list[str] | None = None) -> Scenario:
    """Read, override and validate a scenario.

    :param spec: a name from ``examples/`` or a path.
    :param sets: ``key=value`` overrides.
    :raises ConfigError: naming the file and the field.
    """
    path = resolve(str(spec))
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"scenario {path}: not valid TOML: {exc}") from None
    except OSError as exc:
        raise ConfigError(f"scenario {path}: cannot read: {exc.strerror}") from None
    sets = sets or []
    try:
        return from_dict(apply_sets(raw, sets), path)
    except FieldError as exc:
        culprit = _set_of(sets, exc.field)
        if culprit is None:
            raise
        raise ConfigError(f"--set {culprit}: field '{exc.field}': {exc.problem}") from None


def _set_of(sets: list[str], fieldname: str) -> str | None:
    """The last ``--set`` that wrote ``fieldname`` (or a table above or below it)."""
    for s in reversed(sets):
        key = s.partition("=")[0].strip()
        if (key == fieldname or fieldname.startswith((key + ".", key + "["))
                or key.startswith(fieldname + ".")):
            return s
    return None


_TOP = {"name", "kind", "description", "duration_s", "seed", "time", "bus", "plant", "nodes",
        "host", "outputs", "options"}


def from_dict(raw: dict[str, Any], path: Path | None = None) -> Scenario:
    """Validate a parsed scenario (see :func:`load`)."""
    v = _V(str(path) if path else "<dict>")
    v.unknown(raw, _TOP, "")
    name = v.get(raw, "name", "", str, default=path.stem if path else None)
    if name is None or not _NAME_RE.match(name):
        raise v.fail("name", f"must be a short identifier (letters, digits, - _), got {name!r}")
    kind = v.get(raw, "kind", "", str, default="basic")
    if not re.match(r"^[a-z][a-z0-9_-]*$", kind):
        raise v.fail("kind", f"must be a lower-case identifier, got {kind!r}")
    description = v.get(raw, "description", "", str, default="")
    # omitted: the kind's limit for its job (Kind.default_duration_s), else an error
    duration = v.get(raw, "duration_s", "", float, default=None, lo=0.001, hi=3600.0)
    seed = v.get(raw, "seed", "", int, default=0, lo=0, hi=2**31 - 1)

    t = v.table(raw, "time", "")
    v.unknown(t, {"mode", "tick_us", "deadline_ms"}, "time.")
    time_mode = v.get(t, "mode", "time.", str, default="lockstep", choices=TIME_MODES)
    tick_us = v.get(t, "tick_us", "time.", int, default=1000, lo=10, hi=1_000_000)
    deadline_ms = v.get(t, "deadline_ms", "time.", int, default=1000, lo=1, hi=600_000)

    b = v.table(raw, "bus", "")
    v.unknown(b, {"transport", "bitrate"}, "bus.")
    transport = v.get(b, "transport", "bus.", str, default="udp_multicast", choices=TRANSPORTS)
    bitrate = v.get(b, "bitrate", "bus.", int, default=1_000_000, lo=10_000, hi=8_000_000)

    p = v.table(raw, "plant", "", required=True)
    v.unknown(p, {"model", "params", "options"}, "plant.")
    model = v.get(p, "model", "plant.", str)
    params_s = v.get(p, "params", "plant.", str, default="")
    params: Path | None = None
    if params_s:
        params = Path(params_s)
        if not params.is_absolute():
            params = REPO / params
    popts = v.table(p, "options", "plant.")
    for k, val in popts.items():
        if not isinstance(val, (str, int, float, bool, list)):
            raise v.fail(f"plant.options.{k}", "must be a string, number, boolean or list")

    nodes_raw = raw.get("nodes", [])
    if not isinstance(nodes_raw, list):
        raise v.fail("nodes", "must be an array of tables ([[nodes]])")
    nodes: list[Node] = []
    seen: set[str] = set()
    for i, n in enumerate(nodes_raw):
        pre = f"nodes[{i}]."
        if not isinstance(n, dict):
            raise v.fail(f"nodes[{i}]", "must be a table")
        v.unknown(n, {"name", "program", "node_id", "options", "period_ticks"}, pre)
        prog = v.get(n, "program", pre, str, default=DEFAULT_PROGRAM,
                     choices=tuple(sorted(vehicles.programs())))
        nid = v.get(n, "node_id", pre, int, lo=1, hi=255)
        nname = v.get(n, "name", pre, str, default=f"{prog.split('_')[0]}{nid}")
        if not _NAME_RE.match(nname):
            raise v.fail(f"{pre}name", f"must be a short identifier, got {nname!r}")
        if nname in seen:
            raise v.fail(f"{pre}name", f"duplicate node name {nname!r}")
        seen.add(nname)
        nopts = v.table(n, "options", pre)
        period = v.get(n, "period_ticks", pre, int, default=1, lo=1, hi=65535)
        nodes.append(Node(nname, prog, nid, dict(nopts), period))

    h = v.table(raw, "host", "")
    v.unknown(h, {"script", "period_ticks", "options"}, "host.")
    script = v.get(h, "script", "host.", str, default=None) if h else None
    if script is not None and not re.match(r"^[A-Za-z_][\w.]*(:[A-Za-z_]\w*)?$|^[a-z][a-z0-9_-]*$",
                                           script):
        raise v.fail("host.script", f"must be module:function or a built-in name, got {script!r}")
    hperiod = v.get(h, "period_ticks", "host.", int, default=10, lo=1, hi=65535)
    hopts = v.table(h, "options", "host.")
    declared = vehicles.host_script_options(script) if script is not None else None
    if declared is not None:
        v.unknown(hopts, set(declared), "host.options.")

    o = v.table(raw, "outputs", "")
    v.unknown(o, {"bus_log", "trajectory", "plots", "log_every"}, "outputs.")
    bus_log = v.get(o, "bus_log", "outputs.", str, default="asc", choices=BUS_LOG_FORMATS)
    traj = v.get(o, "trajectory", "outputs.", bool, default=True)
    plots = v.get(o, "plots", "outputs.", bool, default=True)
    if o.get("plots") is True and kind in vehicles.names() and not vehicles.get(kind).has_plots:
        raise v.fail("outputs.plots", f"kind {kind!r} draws no figures")
    log_every = v.get(o, "log_every", "outputs.", int, default=1, lo=1, hi=1_000_000)

    kopts = v.table(raw, "options", "")

    if params is not None and not params.is_file():
        raise v.fail("plant.params", f"no such file {params}")
    if duration is None:
        duration = vehicles.get(kind).default_duration_s(raw)
        if duration is None:
            raise v.fail("duration_s", "missing")

    scn = Scenario(
        name=name, path=path, kind=kind, description=description, duration_s=duration,
        seed=seed, time_mode=time_mode, tick_us=tick_us, deadline_ms=deadline_ms,
        transport=transport, bitrate=bitrate, plant_model=model, plant_params=params,
        plant_options=dict(popts), nodes=nodes, host_script=script,
        host_period_ticks=hperiod, host_options=dict(hopts), bus_log=bus_log,
        trajectory=traj, plots=plots, log_every=log_every, raw=raw, kind_options=dict(kopts),
    )
    if not nodes and kind in vehicles.names():
        own = vehicles.get(kind).default_nodes(scn)
        if own:
            scn = dataclasses.replace(scn, nodes=list(own))
    return scn
