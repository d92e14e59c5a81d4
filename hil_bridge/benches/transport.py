"""Transport limits per backend: round trip, frames/s one way, lockstep-shape ticks/s.

Per backend available here (udp_multicast and shm always; socketcan when a
vcan/can interface exists, i.e. in ``hil vm``): frame round-trip latency (median, p99;
``hcan_tool ping`` against ``hcan_tool echo``), frames/s one way (``hcan_tool
send`` burst into ``hcan_tool recv``), and the lockstep-shaped limit (1 master +
N processes, one frame each way per tick, no work; ``lockstep_probe``) for
N = 1 and N = 5, unpinned and all on CPU 0. On shm the echo and the receiver
make the port (``--create``, the plant's side); the pipe probe
(``lockstep_probe --transport pipe``) stands beside them as the kernel's cheapest
hand-off. Must run in a loopback-only netns.
"""

from __future__ import annotations

import argparse
import json
import socket
import subprocess
from pathlib import Path

from hil_bridge import bus, netns
from hil_bridge.errors import RunError
from hil_bridge.paths import executable


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``hil bench transport``."""
    p.add_argument("--pings", type=int, default=2000, help="round trips (default 2000)")
    p.add_argument("--frames", type=int, default=50000, help="one-way burst (default 50000)")
    p.add_argument("--ticks", type=int, default=5000, help="lockstep ticks (default 5000)")


def _bin(name: str) -> str:
    return str(executable(name))


def _run(argv: list[str], timeout: float = 300) -> str:
    r = subprocess.run(argv, capture_output=True, text=True, timeout=timeout)
    if r.returncode != 0:
        raise RunError(f"{Path(argv[0]).name} failed: {r.stderr.strip() or r.returncode}")
    return r.stdout


def _json_line(out: str) -> dict:
    return json.loads(next(ln for ln in out.splitlines() if ln.startswith("{")))


def _socketcan_available() -> str | None:
    """None when socketcan:vcan0 can be opened here, else why not."""
    if not hasattr(socket, "AF_CAN"):
        return "python has no AF_CAN"
    try:
        s = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    except OSError:
        return "this kernel has no SocketCAN (run inside `hil vm`)"
    try:
        s.bind(("vcan0",))
    except OSError:
        return "no vcan0 interface"
    finally:
        s.close()
    return None


def measure(base: str, pings: int, frames: int, ticks: int) -> dict:
    """All figures for one backend, channels derived from ``base``."""
    tool, probe = _bin("hcan_tool"), _bin("lockstep_probe")
    res: dict = {"base": base}
    shm = base.startswith("shm:")
    make = ["--create"] if shm else []  # shm: the receiving end makes the segment
    # Round trip: ping on channel 1 against an echo process.
    ch = bus.derive_channel(base, 1)
    echo = subprocess.Popen([tool, "echo", ch, "--count", str(pings), "--idle-ms", "10000",
                             *make],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        if echo.stdout.readline().strip() != "# ready":
            raise RunError(f"hcan_tool echo did not start: {echo.stderr.read().strip()}")
        ping = _json_line(_run([tool, "ping", ch, "--count", str(pings), "--timeout-ms", "2000"]))
        echo.communicate(timeout=30)
    finally:
        echo.kill()
        echo.wait()
    res["rtt_median_us"] = ping["rtt_median_us"]
    res["rtt_p99_us"] = ping["rtt_p99_us"]
    # One way: a burst of 8-byte frames in batches of 32 (sendmmsg on udp).
    ch = bus.derive_channel(base, 2)
    recv = subprocess.Popen([tool, "recv", ch, "--count", str(frames), "--idle-ms", "1000",
                             "--quiet", "--json", *make], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        if recv.stdout.readline().strip() != "# ready":
            raise RunError(f"hcan_tool recv did not start: {recv.stderr.read().strip()}")
        sent = _json_line(_run([tool, "send", ch, "--count", str(frames), "--dlc", "8",
                                "--batch", "32", "--json"]))
        out, _ = recv.communicate(timeout=120)
    finally:
        recv.kill()
        recv.wait()
    got = _json_line(out)
    res["one_way_frames"] = frames
    res["one_way_send_frames_per_s"] = sent["frames_per_s"]
    res["one_way_recv_frames_per_s"] = got["frames_per_s"]
    res["one_way_lost"] = frames - got["frames"]
    # Lockstep shape: 1 master + N children, one frame each way per tick.
    lbase = bus.derive_channel(base, 8)
    for n in (1, 5):
        for pin in (None, 0):
            argv = [probe, "--nodes", str(n), "--ticks", str(ticks),
                    *(["--transport", "shm", "--base", lbase] if shm else ["--base", lbase])]
            if pin is not None:
                argv += ["--pin-cpu", str(pin)]
            r = _json_line(_run(argv))
            key = f"lockstep_n{n}" + ("_cpu0" if pin is not None else "")
            res[f"{key}_ticks_per_s"] = r["ticks_per_s"]
            res[f"{key}_us_per_tick"] = r["us_per_tick"]
            res[f"{key}_us_per_tick_p99"] = r["us_per_tick_p99"]
    return res


def run(args: argparse.Namespace) -> dict:
    """Measure every backend available here (see the module docstring)."""
    netns.require_private_netns("hil bench transport")
    pings = args.pings
    frames = args.frames
    ticks = args.ticks
    out: dict = {}
    base = bus.run_base("udp_multicast")
    try:
        out["udp_multicast"] = measure(base, pings, frames, ticks)
    finally:
        bus.release_base(base)
    base = bus.run_base("shm")
    try:
        out["shm"] = measure(base, pings, frames, ticks)
    finally:
        bus.release_base(base)
    pipe: dict = {"base": "pipe"}
    for n in (1, 5):
        for pin in (None, 0):
            argv = [_bin("lockstep_probe"), "--transport", "pipe", "--nodes", str(n),
                    "--ticks", str(ticks), *(["--pin-cpu", str(pin)] if pin is not None else [])]
            r = _json_line(_run(argv))
            key = f"lockstep_n{n}" + ("_cpu0" if pin is not None else "")
            pipe[f"{key}_ticks_per_s"] = r["ticks_per_s"]
            pipe[f"{key}_us_per_tick"] = r["us_per_tick"]
            pipe[f"{key}_us_per_tick_p99"] = r["us_per_tick_p99"]
    out["pipe"] = pipe
    why = _socketcan_available()
    if why is None:
        base = bus.run_base("socketcan")
        try:
            out["socketcan"] = measure(base, pings, frames, ticks)
        finally:
            bus.release_base(base)
    else:
        out["socketcan"] = f"not available: {why}"
    return out


def describe(result: dict) -> str:
    """Human-readable table of :func:`run`'s result."""
    lines = []
    for backend, r in result.items():
        if isinstance(r, str):
            lines.append(f"{backend}: {r}")
            continue
        lines.append(f"{backend} ({r['base']}):")
        if "rtt_median_us" in r:  # not the pipe probe: it has the lockstep shape only
            lines.append(f"  round trip           median {r['rtt_median_us']:.1f} us, "
                         f"p99 {r['rtt_p99_us']:.1f} us")
            lines.append(f"  one way              {r['one_way_recv_frames_per_s']:.0f} "
                         f"frames/s received (sender {r['one_way_send_frames_per_s']:.0f}/s, "
                         f"lost {r['one_way_lost']} of {r['one_way_frames']})")
        for n in (1, 5):
            for sfx, label in (("", "unpinned"), ("_cpu0", "all on CPU 0")):
                k = f"lockstep_n{n}{sfx}"
                lines.append(f"  lockstep N={n} {label:12s} {r[k + '_ticks_per_s']:.0f} ticks/s "
                             f"({r[k + '_us_per_tick']:.1f} us/tick, p99 "
                             f"{r[k + '_us_per_tick_p99']:.1f} us)")
    return "\n".join(lines)
