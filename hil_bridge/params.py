"""Parameter files: ``key = value unit  # source`` lines in ``[sections]``.

The Python twin of ``plant/params.c`` (same rules, same error messages), so
the validation tests build their reference models from the very file the
plant reads. Format: docs/architecture.md, "Parameter files".
"""

from __future__ import annotations

import functools
import math
import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path

from hil_bridge.errors import ConfigError
from hil_bridge.paths import REPO

#: the physical range of a value by its unit: the one table, read by plant/params.c too
UNITS_DEF = REPO / "plant" / "params_units.def"
_UNIT_LINE = re.compile(r'^PP_UNIT\("([^"]+)",\s*([^,]+),\s*([^)]+)\)\s*$')


@functools.cache
def unit_ranges() -> dict[str, tuple[float, float]]:
    """``unit -> (lo, hi)`` from :data:`UNITS_DEF`."""
    out = {}
    for line in UNITS_DEF.read_text().splitlines():
        m = _UNIT_LINE.match(line.strip())
        if m:
            out[m.group(1)] = (float(m.group(2)), float(m.group(3)))
    return out

_NAME = re.compile(r"^[A-Za-z0-9_.\-]+$")
_NUMBER = re.compile(r"^[0-9+\-.eE]+$")
MAX_NAME = 64
MAX_UNIT = 24
MAX_ENTRIES = 512


@dataclass(frozen=True)
class Entry:
    """One ``key = value unit`` line."""

    section: str
    key: str
    unit: str
    text: str
    value: float | None
    line: int


def _number(tok: str) -> float | None:
    if not _NUMBER.match(tok):
        return None
    try:
        v = float(tok)
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def _field(section: str, key: str) -> str:
    return f"{section}.{key}" if section else key


class ParamFile:
    """A parsed parameter file; ask for fields with the unit you expect."""

    def __init__(self, path: str | Path, entries: list[Entry]) -> None:
        self.path = str(path)
        self.entries = entries
        self._index = {(e.section, e.key): e for e in entries}

    @classmethod
    def load(cls, path: str | Path) -> ParamFile:
        """Parse ``path``.

        :raises ConfigError: ``FILE:LINE: reason`` on any malformed line.
        """
        p = str(path)
        try:
            # only a regular file: a FIFO would hang the reader, a directory is no file
            if not stat.S_ISREG(os.stat(p).st_mode):
                raise ConfigError(f"{p}: not a regular file")
            lines = Path(p).read_text(encoding="utf-8").splitlines()
        except OSError as exc:
            raise ConfigError(f"{p}: cannot open: {exc.strerror}") from None
        entries: list[Entry] = []
        seen: dict[tuple[str, str], int] = {}
        section = ""
        for lineno, raw in enumerate(lines, start=1):
            s = raw.split("#", 1)[0].strip()
            if not s:
                continue
            if s.startswith("["):
                if not s.endswith("]"):
                    raise ConfigError(f"{p}:{lineno}: section header must be '[name]'")
                name = s[1:-1].strip()
                if not _NAME.match(name) or len(name) >= MAX_NAME:
                    raise ConfigError(f"{p}:{lineno}: bad section name '{name}'")
                section = name
                continue
            if "=" not in s:
                raise ConfigError(f"{p}:{lineno}: expected 'key = value unit'")
            key, rest = (x.strip() for x in s.split("=", 1))
            if not _NAME.match(key) or len(key) >= MAX_NAME:
                raise ConfigError(f"{p}:{lineno}: bad key '{key}'")
            toks = rest.split()
            fld = _field(section, key)
            if not toks:
                raise ConfigError(f"{p}:{lineno}: {fld}: no value")
            if len(toks) < 2:
                raise ConfigError(f"{p}:{lineno}: {fld}: no unit (write '-' for none)")
            if len(toks) > 2:
                raise ConfigError(f"{p}:{lineno}: {fld}: unexpected '{toks[2]}' after the unit")
            if len(toks[0]) >= MAX_NAME or len(toks[1]) >= MAX_UNIT:
                raise ConfigError(f"{p}:{lineno}: {fld}: value or unit too long")
            if (section, key) in seen:
                raise ConfigError(
                    f"{p}:{lineno}: {fld}: duplicate (first on line {seen[(section, key)]})"
                )
            if len(entries) >= MAX_ENTRIES:
                raise ConfigError(f"{p}:{lineno}: more than {MAX_ENTRIES} entries")
            seen[(section, key)] = lineno
            entries.append(Entry(section, key, toks[1], toks[0], _number(toks[0]), lineno))
        return cls(p, entries)

    def find(self, section: str, key: str) -> Entry | None:
        """The entry ``section.key`` or None."""
        return self._index.get((section, key))

    def error(self, section: str, key: str, msg: str) -> ConfigError:
        """A :class:`ConfigError` worded like ``pp_error`` in C."""
        e = self.find(section, key)
        where = f"{self.path}:{e.line}" if e else self.path
        return ConfigError(f"{where}: {_field(section, key)}: {msg}")

    def get(self, section: str, key: str, unit: str) -> float:
        """``section.key`` as a number in exactly ``unit``.

        :raises ConfigError: missing, wrong unit or not a number.
        """
        e = self.find(section, key)
        if e is None:
            raise self.error(section, key, f"missing field (want a value in {unit})")
        if e.unit != unit:
            raise self.error(section, key, f"wrong unit '{e.unit}' (expected '{unit}')")
        if e.value is None:
            raise self.error(section, key, f"'{e.text}' is not a number")
        rng = unit_ranges().get(unit)
        if rng is not None and not rng[0] <= e.value <= rng[1]:
            raise self.error(section, key,
                             f"{e.text} {unit} out of range {rng[0]:g}..{rng[1]:g} {unit}")
        return e.value

    def get_text(self, section: str, key: str) -> str:
        """``section.key`` as text (its unit must be ``-``)."""
        e = self.find(section, key)
        if e is None:
            raise self.error(section, key, "missing field")
        if e.unit != "-":
            raise self.error(section, key, f"wrong unit '{e.unit}' (expected '-')")
        return e.text

    def has(self, section: str, key: str) -> bool:
        """True if ``section.key`` is present."""
        return (section, key) in self._index


def load(path: str | Path) -> ParamFile:
    """Shorthand for :meth:`ParamFile.load`."""
    return ParamFile.load(path)
