"""Fault scripts: TOML data files (and a Python API) compiled into the rule
file the plant's bus hub loads (``plant/faults.c``, format in docs/faults.md).

A script::

    seed = 7
    [[fault]]
    class = "drop"          # what
    frame = "PD_IN_J1"      # where: frame name from tools/dbc/hil.dbc, or id/mask
    at_ms = 1000            # when: sim time (or on = {frame = ..., ...})
    duration_ms = 200       # how long (omitted: to the end of the run)
    probability = 0.5

Every mistake raises :class:`~hil_bridge.errors.ConfigError` with one line
``FILE:LINE: fault[N].FIELD: problem``.
"""

from __future__ import annotations

import math
import re
import subprocess
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_bridge.errors import ConfigError
from hil_bridge.proto import DBC_PATH

EFF_FLAG = 0x80000000
SFF_MASK = 0x7FF
EFF_MASK = 0x1FFFFFFF

#: Classes applied by the C engine in the hub.
HUB_CLASSES = (
    "drop", "delay", "duplicate", "reorder", "corrupt", "spoof", "flood",
    "error_state", "node_stop", "node_mute",
    "sensor_stuck", "sensor_noise", "sensor_offset", "sensor_dropout",
    "actuator_loss",
)
#: Classes the Python orchestrator applies (process control).
ORCH_CLASSES = ("node_kill", "node_restart")
CLASSES = HUB_CLASSES + ORCH_CLASSES

#: expect_integrity names at most (the plant's FLT_MAX_EXPECT)
EXPECT_MAX = 8
#: a seed the plant's loader takes (uint64)
SEED_MAX = 2**64 - 1
#: at_ms / duration_ms at most (a year of sim time: the tick count stays far inside uint64)
MS_MAX = 3.2e10
_COMMON = {"class", "name", "at_ms", "duration_ms", "on", "seed", "from"}
_MATCH = {"frame", "id", "mask", "extended", "where"}
_FIELDS: dict[str, set[str]] = {
    "drop": _COMMON | _MATCH | {"probability"},
    "delay": _COMMON | _MATCH | {"probability", "ticks"},
    "duplicate": _COMMON | _MATCH | {"probability", "ticks"},
    "reorder": _COMMON | _MATCH | {"probability", "window_ticks"},
    "corrupt": _COMMON | _MATCH | {"probability", "modify", "flip_bits"},
    "spoof": _COMMON | {"frame", "id", "extended", "data", "dlc", "period_ms", "count",
                        "signals"},
    "flood": _COMMON | {"frame", "id", "extended", "data", "dlc", "rate_fps"},
    "error_state": _COMMON | {"node", "state"},
    "node_stop": _COMMON | {"node"},
    "node_mute": _COMMON | {"node"},
    "sensor_stuck": _COMMON | {"signal", "where", "value"},
    "sensor_noise": _COMMON | {"signal", "where", "sigma"},
    "sensor_offset": _COMMON | {"signal", "where", "offset"},
    "sensor_dropout": _COMMON | {"frame", "signal", "where", "probability"},
    "actuator_loss": _COMMON | {"node", "channel", "gain"},
    "node_kill": _COMMON | {"node"},
    "node_restart": _COMMON | {"node", "restart_ms"},
}
_ERR_STATES = {"error_passive": 1, "bus_off": 2}
_ACT_CHANNELS = {"motor_phase": 0, "main_rotor": 0, "tail_rotor": 1}
_CMP = {"==": 0, "!=": 1, ">=": 2, "<=": 3, ">": 4, "<": 5}
_GW_OPS = ("AND", "OR", "XOR", "SET")

#: Bits of recessive idle a bus-off node must see before it may rejoin (ISO 11898-1).
BUS_OFF_RECOVERY_BITS = 128 * 11


def _line_index(text: str) -> tuple[list[int], dict[tuple[int, str], int], dict[str, int]]:
    """Map (fault index, key) and top-level keys to 1-based source lines."""
    headers: list[int] = []
    keys: dict[tuple[int, str], int] = {}
    top: dict[str, int] = {}
    cur = -1
    for n, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if re.match(r"^\[\[\s*fault\s*\]\]", line):
            headers.append(n)
            cur = len(headers) - 1
            continue
        if line.startswith("["):
            cur = -2  # some other table: not a fault
            continue
        m = re.match(r"^([A-Za-z_][A-Za-z0-9_]*)\s*=", line)
        if m:
            if cur >= 0:
                keys.setdefault((cur, m.group(1)), n)
            elif cur == -1:
                top.setdefault(m.group(1), n)
    return headers, keys, top


@dataclass
class Fault:
    """One fault. ``params`` holds the class-specific fields as written in TOML."""

    cls: str
    params: dict[str, Any] = field(default_factory=dict)
    index: int = 0
    line: int = 0  # source line of its [[fault]] header (0: built in Python)

    @property
    def name(self) -> str:
        return str(self.params.get("name", f"{self.cls}#{self.index}"))


@dataclass
class FaultScript:
    """A validated fault script."""

    faults: list[Fault]
    seed: int = 0
    source: str = "<api>"
    #: integrity counters this script's faults make move (plant: not a failure)
    expect_integrity: list[str] = field(default_factory=list)
    _lines: dict[tuple[int, str], int] = field(default_factory=dict, repr=False)

    # -- construction -------------------------------------------------------
    @classmethod
    def load(cls, path: str | Path) -> FaultScript:
        """Read and validate a TOML fault script."""
        p = Path(path)
        try:
            if not p.is_file():
                raise ConfigError(f"{p}: cannot read fault script: not a regular file")
            text = p.read_text(encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"{p}: cannot read fault script: {exc.strerror}") from None
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{p}: not a fault script: not UTF-8 text (byte {exc.start})"
                              ) from None
        return cls.loads(text, source=str(p))

    @classmethod
    def loads(cls, text: str, source: str = "<string>") -> FaultScript:
        """Parse and validate TOML text."""
        try:
            doc = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{source}: not valid TOML: {exc}") from None
        except RecursionError:
            raise ConfigError(f"{source}: not valid TOML: nested too deeply") from None
        headers, keys, top = _line_index(text)
        for k in doc:
            if k not in ("seed", "fault", "name", "description", "expect_integrity"):
                raise ConfigError(f"{source}:{top.get(k, 1)}: {k}: unknown top-level field")
        seed = doc.get("seed", 0)
        if not isinstance(seed, int) or isinstance(seed, bool) or not 0 <= seed <= SEED_MAX:
            raise ConfigError(f"{source}:{top.get('seed', 1)}: seed: must be an integer in "
                              f"[0, {SEED_MAX}] (the plant's 64-bit seed)")
        raw = doc.get("fault", [])
        if not isinstance(raw, list) or not raw:
            raise ConfigError(f"{source}:1: fault: the script needs at least one [[fault]] table")
        faults = []
        for i, tbl in enumerate(raw):
            hline = headers[i] if i < len(headers) else 1
            faults.append(Fault(cls=str(tbl.get("class", "")), params=dict(tbl), index=i,
                                line=hline))
        expect = doc.get("expect_integrity", [])
        if not isinstance(expect, list) or not all(
                isinstance(x, str) and re.fullmatch(r"[a-z_]{1,31}", x) for x in expect) or len(
                    expect) > EXPECT_MAX:
            raise ConfigError(f"{source}:{top.get('expect_integrity', 1)}: expect_integrity: "
                              f"must be a list of at most {EXPECT_MAX} integrity counter names "
                              "(docs/architecture.md \"Integrity\")")
        script = cls(faults=faults, seed=seed, source=source, _lines=keys,
                     expect_integrity=list(expect))
        script.validate()
        return script

    @classmethod
    def build(cls, faults: list[dict[str, Any]], seed: int = 0) -> FaultScript:
        """Python API: ``FaultScript.build([{"class": "drop", "frame": "PD_IN_J1"}])``."""
        fl = [Fault(cls=str(d.get("class", "")), params=dict(d), index=i)
              for i, d in enumerate(faults)]
        s = cls(faults=fl, seed=seed)
        s.validate()
        return s

    # -- errors -------------------------------------------------------------
    def _err(self, f: Fault, key: str, msg: str) -> ConfigError:
        line = self._lines.get((f.index, key.split(".")[0]), f.line or 0)
        where = f"{self.source}:{line}" if line else self.source
        return ConfigError(f"{where}: fault[{f.index}].{key}: {msg}")

    # -- validation ---------------------------------------------------------
    def validate(self) -> None:
        """Check every field; raise ConfigError naming the first bad one."""
        for f in self.faults:
            if f.cls not in CLASSES:
                raise self._err(f, "class", f"unknown class {f.cls!r} "
                                f"(one of: {', '.join(CLASSES)})")
            allowed = _FIELDS[f.cls]
            for k in f.params:
                if k not in allowed:
                    raise self._err(f, k, f"unknown field for class {f.cls!r}")
            self._check_common(f)
            getattr(self, f"_check_{f.cls}", lambda _f: None)(f)

    def _num(self, f: Fault, key: str, lo: float | None = None, hi: float | None = None,
             integer: bool = False, default: Any = None) -> Any:
        if key not in f.params:
            return default
        v = f.params[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or (
                integer and not isinstance(v, int)):
            raise self._err(f, key, f"must be {'an integer' if integer else 'a number'} "
                            f"(got {v!r})")
        if isinstance(v, float) and not math.isfinite(v):
            raise self._err(f, key, f"must be finite (got {v!r})")
        if lo is not None and v < lo:
            if lo == 0 and hi is None:
                raise self._err(f, key, f"must not be negative (got {v!r})")
            rng = f"[{lo:g}, {hi:g}]" if hi is not None else f">= {lo:g}"
            raise self._err(f, key, f"must be {'in ' if hi is not None else ''}{rng} (got {v!r})")
        if hi is not None and v > hi:
            raise self._err(f, key, f"must be in [{lo:g}, {hi:g}] (got {v!r})")
        return v

    def _check_common(self, f: Fault) -> None:
        for key in ("at_ms", "duration_ms"):
            v = self._num(f, key, 0)  # "must not be negative" first
            if v is not None and v > MS_MAX:
                raise self._err(f, key, f"must be in [0, {MS_MAX:g}] (got {v!r})")
        if f.params.get("duration_ms", 1) == 0:
            raise self._err(f, "duration_ms", "must be > 0 (leave it out: to the end of the run)")
        self._num(f, "seed", 0, SEED_MAX, integer=True)
        if "probability" in f.params:
            self._num(f, "probability", 0, 1)
        if "name" in f.params and not isinstance(f.params["name"], str):
            raise self._err(f, "name", "must be a string")
        if "from" in f.params:
            self._node(f, "from")
        if "on" in f.params:
            self._check_event(f)
        if "mask" in f.params and "id" not in f.params and "frame" not in f.params:
            raise self._err(f, "mask", "needs an id (or frame) to apply to")
        if "id" in f.params or "mask" in f.params:
            self._match(f)
        if "where" in f.params and not isinstance(f.params["where"], dict):
            raise self._err(f, "where", "must be a table of signal = value")

    def _check_event(self, f: Fault) -> None:
        on = f.params["on"]
        if not isinstance(on, dict):
            raise self._err(f, "on", "must be a table, e.g. {frame = \"PD_IN_J1\"}")
        for k in on:
            if k not in ("frame", "id", "mask", "extended", "signal", "op", "value", "from"):
                raise self._err(f, f"on.{k}", "unknown field")
        if "frame" not in on and "id" not in on:
            raise self._err(f, "on", "needs frame or id")
        if "op" in on and on["op"] not in _CMP:
            raise self._err(f, "on.op", f"must be one of {' '.join(_CMP)}")
        if "signal" in on and "value" not in on:
            raise self._err(f, "on.value", "needed with on.signal")
        v = on.get("value", 0)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self._err(f, "on.value", f"must be a finite number (got {v!r})")

    def _require(self, f: Fault, *keys: str) -> None:
        for k in keys:
            if k not in f.params:
                raise self._err(f, k, f"required for class {f.cls!r}")

    def _check_delay(self, f: Fault) -> None:
        self._require(f, "ticks")
        self._num(f, "ticks", 1, 100000, integer=True)
        self._need_match(f)

    def _check_drop(self, f: Fault) -> None:
        self._need_match(f)

    def _check_duplicate(self, f: Fault) -> None:
        self._num(f, "ticks", 0, 100000, integer=True)
        self._need_match(f)

    def _check_reorder(self, f: Fault) -> None:
        self._num(f, "window_ticks", 1, 10000, integer=True)
        self._need_match(f)

    def _check_corrupt(self, f: Fault) -> None:
        self._need_match(f)
        if "modify" not in f.params and "flip_bits" not in f.params:
            raise self._err(f, "modify", "corrupt needs modify (can-gw style) or flip_bits")
        self._mods(f)

    def _check_spoof(self, f: Fault) -> None:
        self._tx_frame(f)
        self._num(f, "period_ms", 0)
        self._num(f, "count", 1, integer=True)

    def _check_flood(self, f: Fault) -> None:
        self._tx_frame(f)
        self._require(f, "rate_fps")
        self._num(f, "rate_fps", 1, 1e7)

    def _check_error_state(self, f: Fault) -> None:
        self._require(f, "node", "state")
        self._node(f, "node")
        if f.params["state"] not in _ERR_STATES:
            raise self._err(f, "state", f"must be one of {', '.join(_ERR_STATES)}")

    def _check_node_stop(self, f: Fault) -> None:
        self._require(f, "node")
        self._node(f, "node")

    _check_node_mute = _check_node_stop
    _check_node_kill = _check_node_stop

    def _check_node_restart(self, f: Fault) -> None:
        self._require(f, "node")
        self._node(f, "node")
        self._num(f, "restart_ms", 0)

    def _check_sensor(self, f: Fault) -> None:
        self._require(f, "signal")
        self._signal(f, "signal")
        self._where(f)

    def _check_sensor_stuck(self, f: Fault) -> None:
        self._check_sensor(f)
        self._num(f, "value")

    def _check_sensor_noise(self, f: Fault) -> None:
        self._check_sensor(f)
        self._require(f, "sigma")
        self._num(f, "sigma", 0)

    def _check_sensor_offset(self, f: Fault) -> None:
        self._check_sensor(f)
        self._require(f, "offset")
        self._num(f, "offset")

    def _check_sensor_dropout(self, f: Fault) -> None:
        if "signal" not in f.params and "frame" not in f.params:
            raise self._err(f, "frame", "sensor_dropout needs frame (or signal)")
        if "signal" in f.params:
            self._signal(f, "signal")
        self._where(f)

    def _check_actuator_loss(self, f: Fault) -> None:
        self._require(f, "node")
        self._node(f, "node")
        ch = f.params.get("channel", 0)
        if isinstance(ch, str):
            if ch not in _ACT_CHANNELS:
                raise self._err(f, "channel", f"must be an integer or one of "
                                f"{', '.join(_ACT_CHANNELS)}")
        else:
            self._num(f, "channel", 0, 15, integer=True)
        self._num(f, "gain", 0, 1)

    # -- field helpers ------------------------------------------------------
    def _need_match(self, f: Fault) -> None:
        if "frame" not in f.params and "id" not in f.params:
            raise self._err(f, "id", f"class {f.cls!r} needs frame or id (with optional mask)")
        self._match(f)

    def _match(self, f: Fault) -> tuple[int, int]:
        """(id, mask) with the EFF flag, as the C engine compares them."""
        ext = f.params.get("extended")
        if ext is not None and not isinstance(ext, bool):
            raise self._err(f, "extended", "must be true or false")
        if "frame" in f.params:
            msg = self._frame(f, "frame")
            fid = msg.frame_id
            ext = msg.is_extended_frame
        else:
            fid = f.params.get("id")
            if isinstance(fid, bool) or not isinstance(fid, int):
                raise self._err(f, "id", f"must be an integer CAN id (got {fid!r})")
            if ext is None:
                ext = fid > SFF_MASK
            lim = EFF_MASK if ext else SFF_MASK
            if not 0 <= fid <= lim:
                raise self._err(f, "id", f"0x{fid:X} out of range for a "
                                f"{'29' if ext else '11'}-bit id (max 0x{lim:X})")
        lim = EFF_MASK if ext else SFF_MASK
        mask = f.params.get("mask", lim)
        if isinstance(mask, bool) or not isinstance(mask, int):
            raise self._err(f, "mask", f"must be an integer (got {mask!r})")
        if not 0 <= mask <= lim:
            raise self._err(f, "mask", f"0x{mask:X} has bits outside the "
                            f"{'29' if ext else '11'}-bit id (max 0x{lim:X})")
        if fid & ~mask & lim:
            raise self._err(f, "mask", f"id 0x{fid:X} has bits outside mask 0x{mask:X} "
                            "(they would never match)")
        flag = EFF_FLAG if ext else 0
        return fid | flag, mask | EFF_FLAG

    def _frame(self, f: Fault, key: str, name: Any = None):
        name = f.params[key] if name is None else name
        if not isinstance(name, str):
            raise self._err(f, key, f"must be a frame name from {DBC_PATH.name}")
        try:
            return dbc().get_message_by_name(name)
        except KeyError:
            raise self._err(f, key, f"no frame {name!r} in {DBC_PATH.name}") from None

    def _signal(self, f: Fault, key: str, spec: Any = None):
        spec = f.params[key] if spec is None else spec
        if not isinstance(spec, str) or "." not in spec:
            raise self._err(f, key, "must be MESSAGE.SIGNAL, e.g. \"JOINT_SENSE.pos_ticks\"")
        mname, sname = spec.split(".", 1)
        msg = self._frame(f, key, mname)
        try:
            return msg, msg.get_signal_by_name(sname)
        except KeyError:
            raise self._err(f, key, f"frame {mname} has no signal {sname!r}") from None

    def _where(self, f: Fault) -> None:
        w = f.params.get("where", {})
        if not isinstance(w, dict):
            raise self._err(f, "where", "must be a table of signal = value")
        if "signal" in f.params:
            msg = self._signal(f, "signal")[0]
        elif "frame" in f.params:
            msg = self._frame(f, "frame")
        else:
            msg = None
        for k, v in w.items():
            if msg is None:
                raise self._err(f, f"where.{k}", "needs frame or signal to name a signal of")
            try:
                msg.get_signal_by_name(k)
            except KeyError:
                raise self._err(f, f"where.{k}", f"frame {msg.name} has no signal {k!r}") from None
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise self._err(f, f"where.{k}", "must be a finite number")

    def _node(self, f: Fault, key: str) -> None:
        v = f.params[key]
        if isinstance(v, bool) or not isinstance(v, (int, str)):
            raise self._err(f, key, "must be a node name (joint1, host...) or a port number")
        if isinstance(v, int) and not 0 <= v <= 63:
            raise self._err(f, key, f"port must be in [0, 63] (got {v})")

    def _tx_frame(self, f: Fault) -> None:
        if "frame" not in f.params and "id" not in f.params:
            raise self._err(f, "id", f"class {f.cls!r} needs frame or id")
        if "frame" in f.params:
            self._frame(f, "frame")
        else:
            self._match(f)
        self._num(f, "dlc", 0, 8, integer=True)
        if "data" in f.params:
            self._hex(f, "data", 8)
        if "signals" in f.params:
            if "frame" not in f.params or not isinstance(f.params["signals"], dict):
                raise self._err(f, "signals", "needs frame and a table of signal = value")

    def _hex(self, f: Fault, key: str, nmax: int, text: Any = None) -> bytes:
        t = f.params[key] if text is None else text
        if not isinstance(t, str) or not re.fullmatch(r"([0-9A-Fa-f]{2})*", t.replace(" ", "")):
            raise self._err(f, key, f"must be a hex string of bytes (got {t!r})")
        b = bytes.fromhex(t.replace(" ", ""))
        if len(b) > nmax:
            raise self._err(f, key, f"at most {nmax} bytes (got {len(b)})")
        return b

    def _mods(self, f: Fault) -> list[tuple[str, str, int, int, bytes]]:
        """can-gw modifications: list of (op, fields, id, dlc, data)."""
        out = []
        mods = f.params.get("modify", [])
        if isinstance(mods, str):
            mods = [mods]
        if not isinstance(mods, list):
            raise self._err(f, "modify", "must be a list of \"OP:FIELDS:ID.DLC.DATA\"")
        for m in mods:
            mm = re.fullmatch(r"(AND|OR|XOR|SET):([ILD]+):([0-9A-Fa-f]+)\.([0-9A-Fa-f])\."
                              r"([0-9A-Fa-f]{16})", m) if isinstance(m, str) else None
            if not mm:
                raise self._err(f, "modify", f"bad modification {m!r}: expected can-gw "
                                "syntax OP:FIELDS:ID.DLC.DATA, OP in AND OR XOR SET, "
                                "FIELDS of I L D, e.g. XOR:D:000.0.00000000000000FF")
            op, flds, sid, sdlc, sdata = mm.groups()
            if int(sdlc, 16) > 8:
                raise self._err(f, "modify", f"bad modification {m!r}: DLC {sdlc} > 8")
            out.append((op, flds, int(sid, 16), int(sdlc, 16), bytes.fromhex(sdata)))
        bits = f.params.get("flip_bits", [])
        if not isinstance(bits, list) or any(
                isinstance(b, bool) or not isinstance(b, int) or not 0 <= b < 64 for b in bits):
            raise self._err(f, "flip_bits", "must be a list of bit numbers in [0, 63] "
                            "(bit n = byte n//8, bit n%8)")
        if bits:
            x = bytearray(8)
            for b in bits:
                x[b // 8] ^= 1 << (b % 8)
            out.append(("XOR", "D", 0, 0, bytes(x)))
        if len(out) > 4:
            raise self._err(f, "modify", "at most 4 modifications per frame (as can-gw)")
        return out

    # -- compilation --------------------------------------------------------
    def compile(self, ports: dict[str, int] | None = None, tick_us: int = 1000,
                bitrate: int = 1_000_000, node_ids: dict[str, int] | None = None) -> str:
        """The rule file text for ``plant --faults FILE`` (docs/faults.md).

        :param ports: node name -> hub port (default: jointN -> N, monitor -> 0).
        :param node_ids: node name -> node id (actuator faults name the model's node id;
            default: the number a name ends in).
        """
        self._node_ids = dict(node_ids or {})
        ports = dict(ports or {})
        ports.setdefault("monitor", 0)
        lines = ["HILFLT 1", f"seed {self.seed}", f"tick_us {tick_us}", f"bitrate {bitrate}"]
        lines += [f"expect_anomaly {name}" for name in self.expect_integrity]
        for f in self.faults:
            lines.append(self._compile_one(f, ports, tick_us, bitrate))
        return "\n".join(lines) + "\n"

    def write_rules(self, path: str | Path, **kw: Any) -> Path:
        """Compile and write the rule file, then have the plant's own loader read it
        (``plant --check-faults``: what it refuses is refused here, one line, before
        any run); returns its path.

        :raises ConfigError: the script, or the plant's loader refusing its rules.
        """
        p = Path(path)
        p.write_text(self.compile(**kw))
        check_rules(p, self.source)
        return p

    def port_of(self, f: Fault, key: str, ports: dict[str, int]) -> int:
        """Resolve a node name or number to a hub port."""
        v = f.params[key]
        if isinstance(v, int):
            return v
        if v in ports:
            return ports[v]
        m = re.fullmatch(r"joint([1-9][0-9]?)", v)
        if m and not any(k.startswith("joint") for k in ports):
            return int(m.group(1))
        raise self._err(f, key, f"unknown node {v!r} (known: {', '.join(sorted(ports))})")

    def _ticks(self, ms: float, tick_us: int) -> int:
        return int(round(ms * 1000.0 / tick_us))

    def _compile_one(self, f: Fault, ports: dict[str, int], tick_us: int, bitrate: int) -> str:
        p = f.params
        kv: list[tuple[str, Any]] = [("line", f.line), ("idx", f.index)]
        start = self._ticks(p.get("at_ms", 0), tick_us)
        kv.append(("start", start))
        if "duration_ms" in p:
            dur = self._ticks(p["duration_ms"], tick_us)
            if dur == 0:
                raise self._err(f, "duration_ms", f"{p['duration_ms']} ms is less than one "
                                f"tick ({tick_us} us)")
            kv.append(("dur", dur))
        seed = p.get("seed", (self.seed * 1000003 + f.index * 7919 + 1) & 0xFFFFFFFFFFFF)
        kv.append(("seed", seed))
        if "from" in p:
            kv.append(("src", self.port_of(f, "from", ports)))
        if "on" in p:
            on = p["on"]
            sub = Fault(cls=f.cls, params=on, index=f.index, line=f.line)
            eid, emask = self._match(sub)
            kv += [("ev_id", f"0x{eid:X}"), ("ev_mask", f"0x{emask:X}")]
            if "from" in on:
                kv.append(("ev_src", self.port_of(sub, "from", ports)))
            if "signal" in on:
                sname = on["signal"] if "." in on["signal"] else (
                    f"{on['frame']}.{on['signal']}" if "frame" in on else on["signal"])
                msg, sig = self._signal(f, "on.signal", sname)
                kv += self._sig_kv("ev_", sig)
                kv += [("ev_op", _CMP[on.get("op", "==")]),
                       ("ev_val", self._raw(sig, on["value"]))]
        c = f.cls
        if c in ("drop", "delay", "duplicate", "reorder", "corrupt"):
            fid, mask = self._match(f)
            kv += [("id", f"0x{fid:X}"), ("mask", f"0x{mask:X}"),
                   ("p", repr(float(p.get("probability", 1.0))))]
            kv += self._where_kv(f)
            if c == "delay":
                kv.append(("ticks", p["ticks"]))
            if c == "duplicate":
                kv.append(("ticks", p.get("ticks", 0)))
            if c == "reorder":
                kv.append(("ticks", p.get("window_ticks", 5)))
            if c == "corrupt":
                for i, (op, flds, mid, mdlc, mdata) in enumerate(self._mods(f)):
                    kv.append((f"m{i}", f"{op}:{flds}:{mid:X}.{mdlc:X}.{mdata.hex().upper()}"))
        elif c in ("spoof", "flood"):
            fid, data, dlc = self._tx_bytes(f)
            kv += [("id", f"0x{fid:X}"), ("dlc", dlc), ("data", data.hex().upper() or "-")]
            if c == "spoof":
                kv += [("period", self._ticks(p.get("period_ms", 0), tick_us)),
                       ("count", p.get("count", 1))]
            else:
                kv.append(("rate_mfpt", int(round(p["rate_fps"] * tick_us / 1000.0))))
            if "from" not in p:
                kv.append(("src", 0))
        elif c == "error_state":
            kv += [("port", self.port_of(f, "node", ports)), ("state", _ERR_STATES[p["state"]]),
                   ("recovery", max(1, math.ceil(BUS_OFF_RECOVERY_BITS * 1e6 / bitrate
                                                 / tick_us)))]
        elif c in ("node_stop", "node_mute", "node_kill", "node_restart"):
            kv.append(("port", self.port_of(f, "node", ports)))
        elif c.startswith("sensor_"):
            if "signal" in p:
                msg, sig = self._signal(f, "signal")
            else:
                msg, sig = self._frame(f, "frame"), None
            fid = msg.frame_id | (EFF_FLAG if msg.is_extended_frame else 0)
            kv += [("id", f"0x{fid:X}"), ("mask", f"0x{EFF_FLAG | EFF_MASK:X}")]
            kv += self._where_kv(f, msg)
            if sig is not None:
                kv += self._sig_kv("", sig)
            if c == "sensor_stuck" and "value" in p:
                kv.append(("value", self._raw(sig, p["value"])))
            if c == "sensor_noise":
                kv.append(("sigma", repr(float(p["sigma"]) / float(sig.scale))))
            if c == "sensor_offset":
                kv.append(("value", int(round(p["offset"] / sig.scale))))
            if c == "sensor_dropout":
                kv.append(("p", repr(float(p.get("probability", 1.0)))))
        elif c == "actuator_loss":
            node = p["node"]
            if isinstance(node, str) and node in getattr(self, "_node_ids", {}):
                node_id = self._node_ids[node]
            elif isinstance(node, str):
                m = re.search(r"([0-9]+)$", node)
                node_id = int(m.group(1)) if m else self.port_of(f, "node", ports)
            else:
                node_id = node
            ch = p.get("channel", 0)
            ch = _ACT_CHANNELS[ch] if isinstance(ch, str) else ch
            kv += [("node", node_id), ("channel", ch), ("gain", repr(float(p.get("gain", 0.0))))]
        return c + " " + " ".join(f"{k}={v}" for k, v in kv)

    @staticmethod
    def _sig_kv(prefix: str, sig) -> list[tuple[str, Any]]:
        return [(f"{prefix}bit", sig.start), (f"{prefix}len", sig.length),
                (f"{prefix}be", 1 if sig.byte_order == "big_endian" else 0),
                (f"{prefix}signed", 1 if sig.is_signed else 0)]

    @staticmethod
    def _raw(sig, value: float) -> int:
        raw = int(round((value - float(sig.offset)) / float(sig.scale)))
        lo = -(1 << (sig.length - 1)) if sig.is_signed else 0
        hi = (1 << (sig.length - 1)) - 1 if sig.is_signed else (1 << sig.length) - 1
        return max(lo, min(hi, raw))

    def _where_kv(self, f: Fault, msg=None) -> list[tuple[str, Any]]:
        w = f.params.get("where", {})
        if not w:
            return []
        if msg is None:
            msg = self._frame(f, "frame")
        if len(w) > 1:
            raise self._err(f, "where", "one signal condition at most")
        (k, v), = w.items()
        sig = msg.get_signal_by_name(k)
        return self._sig_kv("w_", sig) + [("w_val", self._raw(sig, v))]

    def _tx_bytes(self, f: Fault) -> tuple[int, bytes, int]:
        p = f.params
        if "frame" in p:
            msg = self._frame(f, "frame")
            fid = msg.frame_id | (EFF_FLAG if msg.is_extended_frame else 0)
            if "signals" in p:
                vals = {s.name: 0 for s in msg.signals}
                vals.update(p["signals"])
                try:
                    data = msg.encode(vals, strict=True)
                except Exception as exc:  # cantools raises several types
                    raise self._err(f, "signals", str(exc)) from None
            else:
                data = self._hex(f, "data", 8) if "data" in p else bytes(msg.length)
            dlc = p.get("dlc", len(data) if "data" in p or "signals" in p else msg.length)
        else:
            fid, _ = self._match(f)
            data = self._hex(f, "data", 8) if "data" in p else b""
            dlc = p.get("dlc", len(data))
        data = data + bytes(8 - len(data)) if len(data) < dlc else data
        return fid, data[:8], dlc

    # -- orchestrator view --------------------------------------------------
    def orchestrator_actions(self, tick_us: int = 1000) -> list[dict[str, Any]]:
        """Kill/restart actions the Python runner performs: sorted by tick."""
        out = []
        for f in self.faults:
            if f.cls not in ORCH_CLASSES:
                continue
            t = self._ticks(f.params.get("at_ms", 0), tick_us)
            node = f.params["node"]
            if f.cls == "node_kill":
                out.append({"tick": t, "action": "kill", "node": node, "fault": f.index})
            else:
                # node_restart: kill at at_ms, start again restart_ms later (default 0).
                out.append({"tick": t, "action": "kill", "node": node, "fault": f.index})
                t2 = t + self._ticks(f.params.get("restart_ms", 0), tick_us)
                out.append({"tick": t2, "action": "start", "node": node, "fault": f.index})
        return sorted(out, key=lambda a: (a["tick"], a["fault"]))

    def onset_ms(self) -> float:
        """Earliest fault onset in sim ms (for detection latency)."""
        return min(float(f.params.get("at_ms", 0)) for f in self.faults)

    def to_dict(self) -> dict[str, Any]:
        return {"seed": self.seed, "fault": [dict(f.params) for f in self.faults]}


def check_rules(path: Path, source: str = "") -> None:
    """Have the plant's loader read a compiled rule file (skipped when the plant
    is not built: then the run that needs it cannot start either).

    :raises ConfigError: with the loader's one line.
    """
    from hil_bridge.paths import executable

    exe = executable("plant")
    if not exe.is_file():
        return
    r = subprocess.run([str(exe), "--check-faults", str(path)], capture_output=True, text=True,
                       timeout=30)
    if r.returncode != 0:
        why = (r.stderr.strip().splitlines() or [f"exit {r.returncode}"])[-1]
        why = why.removeprefix("plant: error: ")
        raise ConfigError(f"{source or path}: the plant's fault loader refuses it: {why}")


def dbc():
    """The project's DBC (cantools database), loaded once (:func:`hil_bridge.proto.db`)."""
    from hil_bridge import proto

    return proto.db()


def load(path: str | Path) -> FaultScript:
    """Shorthand for :meth:`FaultScript.load`."""
    return FaultScript.load(path)


__all__ = ["CLASSES", "Fault", "FaultScript", "load", "dbc"]
