"""Bus logs in python-can's formats, with simulated time stamps.

The plant's hub writes every routed frame to ``bus.log`` in candump ``-l``
format, stamped with the simulated end-of-transmission time and the source
port's name as the channel. :func:`convert` turns it into ASC or BLF with
python-can's writers (what CANalyzer, ``python -m can.logconvert`` and
``can.LogReader`` read). Time stamps stay simulated, so two runs of a
scenario give the same frames at the same times; only the writers' header
dates differ (:func:`body_lines` leaves them out for comparisons).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import can

from hil_bridge.errors import ConfigError


def read_candump(path: Path, channels: dict[str, int] | None = None) -> Iterator[can.Message]:
    """Frames of a candump ``-l`` log (``(sec.usec) CHANNEL ID#DATA``).

    :param channels: port name -> channel number (ASC/BLF channels are numbers;
        without it python-can derives one from the name's digits).
    """
    with can.CanutilsLogReader(str(path)) as r:
        for m in r:
            if channels is not None and m.channel in channels:
                m.channel = channels[m.channel]
            yield m


def write(messages: Iterable[can.Message], out: Path) -> int:
    """Write frames to ``out`` (format by suffix: ``.asc``, ``.blf``, ``.log``).

    :returns: the number of frames written.
    :raises ConfigError: on an unknown suffix.
    """
    suffix = out.suffix.lower()
    if suffix == ".asc":
        writer: Any = can.ASCWriter(str(out))
    elif suffix == ".blf":
        writer = can.BLFWriter(str(out))
    elif suffix == ".log":
        writer = can.CanutilsLogWriter(str(out))
    else:
        raise ConfigError(f"bus log {out}: unknown format {suffix!r} (use .asc, .blf or .log)")
    n = 0
    try:
        for m in messages:
            writer.on_message_received(m)
            n += 1
    finally:
        writer.stop()
    return n


def convert(src: Path, fmt: str, channels: dict[str, int] | None = None) -> tuple[Path, int]:
    """``bus.log`` (candump) -> ``bus.asc`` / ``bus.blf`` beside it."""
    out = src.with_suffix(f".{fmt}")
    return out, write(read_candump(src, channels), out)


def port_channels(plant_summary: Path) -> dict[str, int] | None:
    """Port name -> python-can channel number = the plant's port index (the ASC
    writer prints it 1-based: monitor 1, nodes 2.., host last), from the plant's summary."""
    import json

    try:
        ports = json.loads(plant_summary.read_text()).get("ports") or []
    except (OSError, ValueError):
        return None
    return {p["name"]: int(p["port"]) for p in ports if "name" in p and "port" in p}


def body_lines(path: Path) -> list[str]:
    """The frame lines of a text log without the writer's dated header."""
    lines = path.read_text(errors="replace").splitlines()
    skip = ("date ", "base ", "internal events", "begin triggerblock", "end triggerblock",
            "no internal events")
    return [ln for ln in lines if not ln.strip().lower().startswith(skip)]


def digest(path: Path) -> str:
    """SHA-256 of a log: for text logs over :func:`body_lines`, else the raw bytes."""
    h = hashlib.sha256()
    if path.suffix.lower() in (".asc", ".log", ".csv"):
        for ln in body_lines(path):
            h.update(ln.encode())
            h.update(b"\n")
    else:
        h.update(path.read_bytes())
    return h.hexdigest()


def finish_outputs(scn: Any, run_dir: Path) -> dict[str, Any]:
    """Convert a run's bus log to the scenario's format; name the output files."""
    out: dict[str, Any] = {}
    src = run_dir / "bus.log"
    if src.is_file() and scn.bus_log in ("asc", "blf"):
        path, n = convert(src, scn.bus_log, port_channels(run_dir / "plant_summary.json"))
        out["bus_log_channels"] = ("ASC/BLF channel = plant port + 1: 1 monitor, 2.. the "
                                   "nodes in order, then the host")
        out["bus_log"] = str(path)
        out["bus_log_frames"] = n
        out["bus_log_candump"] = str(src)
    traj = run_dir / "trajectory.csv"
    if traj.is_file():
        out["trajectory"] = str(traj)
    return out
