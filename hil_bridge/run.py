"""Run orchestration: one scenario's processes, started, watched, torn down.

:func:`run_processes` starts the firmware nodes, the host participant and the
plant as children in **one process group** (the first child leads it), each
told ``--watch-pid`` of this process so none outlives it; it shows a progress
bar on stderr, and on every exit path (normal end, error, ``KeyboardInterrupt``)
kills the group and reaps every child. A participant that dies or misses its
deadline becomes a :class:`~hil_bridge.errors.RunError` (or
:class:`~hil_bridge.errors.DeadlineMissError`) naming the node and the tick.

Channels: participant *k* of the run gets ``derive_channel(base, k)``
(monitor = 0, then the nodes in scenario order, then the host).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import secrets
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_bridge import vehicles
from hil_bridge.bus import batched, derive_channel, monitor_of, parse_channel, run_base
from hil_bridge.errors import ConfigError, DeadlineMissError, HilError, IntegrityError, RunError
from hil_bridge.paths import build_dir, executable  # noqa: F401  (re-exported)
from hil_bridge.scenario import Node, Scenario
from hil_bridge.vehicles import opt_str

#: the host participant's node id (SIM_HELLO.node_id; its kind is "host")
HOST_NODE_ID = 127
#: the plant's ``--progress`` file in a run's folder (``TICK SIM_S run|end``, rewritten
#: in place): the progress bar and the tick a run reached when a child died
PROGRESS_FILE = "progress"
PROGRESS_EVERY_TICKS = 10
#: wall time the participants get to end by themselves once the plant has ended, s
#: (then the group is signalled; ``hil bench heli --callgrind`` raises it for valgrind)
PARTICIPANT_EXIT_S = 2.0


@dataclass
class Child:
    """One process of a run."""

    name: str
    role: str  # "plant", "node", "host"
    argv: list[str]
    log: Path
    proc: subprocess.Popen | None = None
    returncode: int | None = None
    #: ended before the run's teardown signalled the group (the cause of a failure)
    ended_early: bool = False


@dataclass
class RunPlan:
    """Everything one process-level run needs (made by :func:`plan`)."""

    scenario: Scenario
    out_dir: Path
    base: str
    tag: str = ""
    plant_options: dict[str, Any] = field(default_factory=dict)
    with_nodes: bool = True
    host_options: dict[str, Any] = field(default_factory=dict)
    host_script: str | None = None
    pin_cpu: int | None = None
    progress: bool = True
    extra_plant_args: list[str] = field(default_factory=list)
    #: called every poll (~10 ms wall) with the sim time the trajectory log has
    #: reached (None before the first row) and the started children; the fault
    #: orchestrator (hil_bridge.campaign) kills/starts nodes from it.
    on_poll: Any = None
    #: a threading.Event (or anything with is_set()): when set, the plant is
    #: asked to stop (SIGTERM) and the run ends normally with what it has
    stop: Any = None
    monitor_channel: str | None = None
    #: node and host ports batched on udp_multicast (one datagram per port per tick
    #: each way; docs/transport.md "Batched ports"); the monitor never is
    batch: bool = True
    #: hub acceptance filters on node ports (:attr:`hil_bridge.vehicles.Program.port_filter`);
    #: off for
    #: a host that changes a joint's module id (GP 71) during the run
    port_filters: bool = True
    #: integrity counters a fault script makes move (plant ``--expect-anomaly``): not a
    #: failure of the run (docs/architecture.md "Integrity")
    expect_anomalies: list[str] = field(default_factory=list)

    def node_channel(self, k: int) -> str:
        """Channel of participant *k*: the base's channel k, batched on udp_multicast."""
        ch = derive_channel(self.base, k)
        if self.batch:
            return batched(ch)
        return ch

    @property
    def monitor(self) -> str:
        """The monitor channel: k = 0 (an shm base: the udp slot it names), or the one
        given (``can0`` for PyTrinamic)."""
        return self.monitor_channel or monitor_of(self.base)


def plan(
    scn: Scenario,
    out_dir: Path,
    base: str | None = None,
    tag: str = "",
    pin_cpu: int | None = None,
    progress: bool = True,
    monitor: str | None = None,
) -> RunPlan:
    """A :class:`RunPlan` with the scenario's plant options, nodes and host."""
    return RunPlan(
        monitor_channel=monitor,
        scenario=scn,
        out_dir=out_dir,
        base=base or run_base(scn.transport),
        tag=tag,
        plant_options=dict(scn.plant_options),
        host_options=dict(scn.host_options),
        host_script=scn.host_script,
        pin_cpu=pin_cpu,
        progress=progress,
    )


def _node_argv(n: Node, channel: str, scn: Scenario, run_dir: Path, me: int) -> list[str]:
    exe = executable(n.program)
    argv = [str(exe), "--bus", channel, "--watch-pid", str(me)]
    argv += vehicles.program(n.program).options_argv(n, run_dir)
    if scn.time_mode == "realtime":
        argv.append("--realtime")
    return argv


def default_pin_cpu() -> int | None:
    """The CPU ``hil run`` pins a lockstep run to by default: one of this process's
    allowed CPUs, the pytest-xdist worker's index modulo their number (so parallel
    workers use different CPUs); None with a single CPU (nothing to gain)."""
    try:
        cpus = sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return None
    if len(cpus) < 2:
        return None
    w = re.match(r"^gw(\d+)$", os.environ.get("PYTEST_XDIST_WORKER", ""))
    return cpus[(int(w.group(1)) if w else 0) % len(cpus)]


def build_children(p: RunPlan, run_dir: Path) -> tuple[list[Child], Child]:
    """The participant children (nodes, host) and the plant child, with argv."""
    scn = p.scenario
    me = os.getpid()
    logs = run_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    parts: list[Child] = []
    node_specs: list[tuple[str, str, int, int, str]] = []  # name, kind, id, period, channel
    # one secret per participant: its SIM_HELLO must carry it (docs/architecture.md "Run id")
    secret: dict[str, str] = {}

    def new_secret(name: str) -> str:
        secret[name] = f"{secrets.randbelow(0x10000):04x}"
        return secret[name]

    port_filters: list[str] = []
    k = 1
    if p.with_nodes:
        for n in scn.nodes:
            ch = p.node_channel(k)
            prog = vehicles.program(n.program)
            kind = prog.node_kind
            argv = _node_argv(n, ch, scn, run_dir, me) + ["--sim-secret", new_secret(n.name)]
            parts.append(Child(n.name, "node", argv, logs / f"{n.name}.log"))
            node_specs.append((n.name, kind, n.node_id, n.period_ticks, ch))
            pf = prog.port_filter(n) if p.port_filters and prog.port_filter else None
            if pf:
                port_filters.append(f"{n.name}={pf}")
            k += 1
    if p.host_script:
        ch = p.node_channel(k)
        argv = [sys.executable, "-m", "hil_bridge.lockstep", "--channel", ch,
                "--node-id", str(HOST_NODE_ID), "--period", str(scn.host_period_ticks),
                "--script", vehicles.resolve_host_script(p.host_script),
                "--options", json.dumps(p.host_options),
                "--out", str(run_dir), "--watch-pid", str(me),
                "--tick-s", str(scn.tick_us * 1e-6), "--secret", new_secret("host")]
        if scn.time_mode == "realtime":
            argv.append("--realtime")
        parts.append(Child("host", "host", argv, logs / "host.log"))
        node_specs.append(("host", "host", HOST_NODE_ID, scn.host_period_ticks, ch))
        k += 1
    argv = [str(executable("plant")), "--model", scn.plant_model,
            "--monitor", p.monitor, "--tick-us", str(scn.tick_us),
            "--duration-s", repr(scn.duration_s), "--bitrate", str(scn.bitrate),
            "--deadline-ms", str(scn.deadline_ms),
            "--summary", str(run_dir / "plant_summary.json")]
    if scn.plant_params is not None:
        argv += ["--params", str(scn.plant_params)]
    for key, val in p.plant_options.items():
        argv += ["--model-opt", f"{key}={opt_str(val)}"]
    for name, kind, nid, period, ch in node_specs:
        argv += ["--participant", f"{name}:{kind}:{nid}:{period}:{ch}",
                 "--secret", f"{name}={secret[name]}"]
    for anomaly in p.expect_anomalies:
        argv += ["--expect-anomaly", anomaly]
    if port_filters:
        for pf in port_filters:
            argv += ["--port-filter", pf]
    if scn.trajectory:
        argv += ["--log", str(run_dir / "trajectory.csv"), "--log-every", str(scn.log_every)]
    if scn.bus_log != "none":
        argv += ["--bus-log", str(run_dir / "bus.log")]
    if scn.time_mode == "realtime":
        argv.append("--realtime")
    if p.pin_cpu is not None:
        argv += ["--cpu", str(p.pin_cpu)]
    if "--progress" not in p.extra_plant_args:  # the fault campaign names its own
        argv += ["--progress", str(run_dir / PROGRESS_FILE), "--progress-every",
                 str(PROGRESS_EVERY_TICKS)]
    argv += p.extra_plant_args
    plant = Child("plant", "plant", argv, logs / "plant.log")
    return parts, plant


# --------------------------------------------------------------------------- processes


def group_pids(pgid: int) -> list[int]:
    """Live pids in process group ``pgid`` (a /proc scan; zombies excluded)."""
    out = []
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                st = f.read()
        except OSError:
            continue
        rest = st[st.rindex(")") + 2:].split()
        state, pg = rest[0], int(rest[2])
        if pg == pgid and state != "Z":
            out.append(int(d))
    return out


def _fork_host() -> bool:
    """Start the Python host participant by fork (imports already loaded: a new
    interpreter importing python-can takes ~0.2 s natively and ~45 s under the
    VM's TCG) unless ``HIL_HOST_EXEC=1``."""
    return os.environ.get("HIL_HOST_EXEC") != "1" and hasattr(os, "fork")


class _Forked:
    """Popen-like handle of a forked child."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            try:
                pid, st = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:
                self.returncode = -1
                return self.returncode
            if pid:
                self.returncode = os.waitstatus_to_exitcode(st)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        end = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if end is not None and time.monotonic() > end:
                raise subprocess.TimeoutExpired(str(self.pid), timeout or 0)
            time.sleep(0.005)
        assert self.returncode is not None
        return self.returncode


def _fork_python(c: Child, pgid: int | None) -> _Forked:
    """Fork and run ``hil_bridge.lockstep.main(argv)`` in the child (argv after ``-m MOD``)."""
    args = c.argv[3:]
    fd = os.open(c.log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child
        rc = 1
        try:
            os.setpgid(0, pgid or 0)
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            nul = os.open(os.devnull, os.O_RDONLY)
            os.dup2(nul, 0)
            from hil_bridge import lockstep

            rc = lockstep.main(args)
        except BaseException:  # noqa: BLE001 - report anything, then leave
            import traceback

            traceback.print_exc()
        finally:
            try:
                sys.stdout.flush()
                sys.stderr.flush()
            finally:
                os._exit(rc)
    os.close(fd)
    try:
        os.setpgid(pid, pgid or pid)  # also from the parent: no race with killpg
    except OSError:
        pass
    return _Forked(pid)


class _Group:
    """Children in one process group, torn down together."""

    def __init__(self, pin_cpu: int | None) -> None:
        self.pgid: int | None = None
        self.children: list[Child] = []
        self.pin_cpu = pin_cpu

    def start(self, c: Child) -> None:
        c.log.parent.mkdir(parents=True, exist_ok=True)
        if c.role == "host" and _fork_host():
            c.proc = _fork_python(c, self.pgid)  # type: ignore[assignment]
            self._started(c)
            return
        f = open(c.log, "wb")  # noqa: SIM115 - closed when the child is reaped
        try:
            c.proc = subprocess.Popen(
                c.argv, stdin=subprocess.DEVNULL, stdout=f, stderr=subprocess.STDOUT,
                process_group=0 if self.pgid is None else self.pgid,
            )
        except OSError as exc:
            raise ConfigError(f"cannot start {c.name} ({c.argv[0]}): {exc.strerror}") from None
        finally:
            f.close()
        self._started(c)

    def _started(self, c: Child) -> None:
        assert c.proc is not None
        if self.pgid is None:
            self.pgid = c.proc.pid
        if self.pin_cpu is not None:
            try:
                os.sched_setaffinity(c.proc.pid, {self.pin_cpu})
            except OSError:
                pass
        self.children.append(c)

    def poll(self) -> None:
        for c in self.children:
            if c.returncode is None and c.proc is not None:
                c.returncode = c.proc.poll()

    def teardown(self, grace_s: float = 1.0) -> None:
        """SIGTERM the group, SIGKILL what is left after ``grace_s``, reap all."""
        if self.pgid is None:
            return
        self.poll()
        for sig, wait_s in ((signal.SIGTERM, grace_s), (signal.SIGKILL, 5.0)):
            if not any(c.returncode is None for c in self.children) and not group_pids(self.pgid):
                break
            try:
                os.killpg(self.pgid, sig)
            except ProcessLookupError:
                pass
            end = time.monotonic() + wait_s
            while time.monotonic() < end:
                self.poll()
                if all(c.returncode is not None for c in self.children):
                    break
                time.sleep(0.01)
        for c in self.children:
            if c.proc is not None and c.returncode is None:
                c.returncode = c.proc.wait(timeout=5)


_PLANT_MSG = re.compile(
    r"plant: (deadline miss|dead participant): node (?P<node>[\w.-]+) \(port \d+\)"
    r"[^\n]*?tick (?P<tick>\d+)"
)


def exit_words(rc: int | None) -> str:
    """A child's exit status in words: ``killed by SIGKILL``, ``exited 2``."""
    if rc is None:
        return "still running"
    if rc < 0:
        try:
            return f"killed by {signal.Signals(-rc).name}"
        except ValueError:
            return f"killed by signal {-rc}"
    return f"exited {rc}"


def last_line(path: Path) -> str:
    """The last non-empty line of a log (a program's own error line), or ""."""
    try:
        lines = [x.strip() for x in path.read_text(errors="replace").splitlines()]
    except OSError:
        return ""
    lines = [x for x in lines if x and not x.lower().startswith(("usage:", "try "))]
    return lines[-1] if lines else ""


def _child_failure(c: Child, run_dir: Path, tick: int | None) -> RunError:
    """``node joint3 exited 2: joint_ctrl: unknown option '--jiont'; logs in DIR/logs/
    (joint3.log)``, ``plant killed by SIGKILL at tick 812; logs in ...``."""
    at = f" at tick {tick}" if tick is not None else ""
    own = last_line(c.log)
    what = {"plant": "plant", "host": "host script"}.get(c.role, f"node {c.name}")
    return RunError(f"{what} {exit_words(c.returncode)}{at}" + (f": {own}" if own else "")
                    + f"; logs in {run_dir / 'logs'}/ ({c.log.name})")


def _tail(path: Path, n: int = 6) -> str:
    try:
        lines = path.read_text(errors="replace").strip().splitlines()
    except OSError:
        return ""
    return " | ".join(lines[-n:])


class _Progress:
    def __init__(self, total_s: float, label: str, enabled: bool) -> None:
        self.total = total_s
        self.label = label
        self.enabled = enabled and total_s > 0
        self.last = -1.0
        self.shown = False

    def show(self, t_s: float) -> None:
        if not self.enabled:
            return
        frac = max(0.0, min(1.0, t_s / self.total))
        if frac - self.last < 0.01 and frac < 1.0:
            return
        self.last = frac
        width = 30
        bar = "#" * int(frac * width) + "-" * (width - int(frac * width))
        sys.stderr.write(f"\r{self.label} [{bar}] {t_s:7.2f}/{self.total:.2f} s sim")
        sys.stderr.flush()
        self.shown = True

    def done(self, t_end_s: float | None = None, end: str | None = None) -> None:
        """End the bar: drawn full at the run's real end (``t_end_s``, the plant's last
        tick; it may be before ``total``: the host ended the run) and a newline."""
        if self.enabled and t_end_s is not None:
            width = 30
            filled = width if end != "signal" else int(
                max(0.0, min(1.0, t_end_s / self.total)) * width)
            bar = "#" * filled + "-" * (width - filled)
            why = f" ({end})" if end and end != "duration_limit" else ""
            sys.stderr.write(f"\r{self.label} [{bar}] {t_end_s:7.2f}/{self.total:.2f} s sim"
                             f"{why}\n")
            sys.stderr.flush()
        elif self.shown:
            sys.stderr.write("\n")
            sys.stderr.flush()


#: the file in ``--out`` that says how to reach a running run (``hil attach``)
MONITOR_FILE = "monitor.json"
_ANNOUNCED: set[str] = set()


def proc_start(pid: int) -> int | None:
    """A process's start time (clock ticks since boot, /proc/PID/stat field 22): with
    the pid it names one process (pids are reused)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            st = f.read()
    except OSError:
        return None
    return int(st[st.rindex(")") + 2:].split()[19])


def _ns_inode(pid: int | str, ns: str) -> int | None:
    try:
        return os.stat(f"/proc/{pid}/ns/{ns}").st_ino
    except OSError:
        return None


def write_monitor(p: RunPlan, plant_pid: int) -> dict[str, Any]:
    """Write ``monitor.json`` in the run's ``--out``: the monitor channel and the
    plant's pid and network namespace, for ``hil attach OUT -- CMD``; say it once
    on stderr when the run is interactive (``progress``)."""
    info: dict[str, Any] = {
        "channel": p.monitor,
        "plant_pid": plant_pid,
        "plant_start": proc_start(plant_pid),
        "netns": f"/proc/{plant_pid}/ns/net",
        "netns_inode": _ns_inode(plant_pid, "net"),
        "userns_inode": _ns_inode(plant_pid, "user"),
        "hil_pid": os.getpid(),
        "run": p.tag or p.scenario.name,
        "attach": f"hil attach {p.out_dir} -- CMD",
    }
    p.out_dir.mkdir(parents=True, exist_ok=True)
    tmp = p.out_dir / f".{MONITOR_FILE}.tmp"
    tmp.write_text(json.dumps(info, indent=1) + "\n")
    tmp.replace(p.out_dir / MONITOR_FILE)
    key = str(p.out_dir.resolve())
    if p.progress and key not in _ANNOUNCED:
        _ANNOUNCED.add(key)
        sys.stderr.write(f"{p.scenario.name}: monitor {p.monitor}; attach a tool with "
                         f"hil attach {p.out_dir} -- CMD (it gets HIL_MONITOR)\n")
        sys.stderr.flush()
    return info


def _progress_time(run_dir: Path, scn: Scenario) -> float | None:
    """Sim time the plant's ``--progress`` file says (None before its first line)."""
    try:
        f = (run_dir / PROGRESS_FILE).read_text().split()
        return int(f[0]) * scn.tick_us * 1e-6
    except (OSError, ValueError, IndexError):
        return None


def _plant_end(run_dir: Path, scn: Scenario) -> tuple[float | None, str | None]:
    """The run's real end: (sim time of the plant's last tick, its ``end``); the
    last progress line when the plant wrote no summary (it was killed)."""
    try:
        ps = json.loads((run_dir / "plant_summary.json").read_text())
        return int(ps["ticks"]) * scn.tick_us * 1e-6, ps.get("end")
    except (OSError, ValueError, KeyError, TypeError):
        pass
    t = _progress_time(run_dir, scn)
    if t is None and scn.trajectory:
        t = _traj_time(run_dir / "trajectory.csv")
    return t, None


def _traj_time(path: Path) -> float | None:
    """Sim time of the last complete row of a trajectory log (progress only)."""
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            size = f.tell()
            f.seek(max(0, size - 4096))
            lines = f.read().splitlines()
    except OSError:
        return None
    for line in reversed(lines[:-1] if lines else []):
        head = line.split(b",", 1)[0].split()[0] if line.strip() else b""
        try:
            return float(head)
        except ValueError:
            continue
    return None


def _tick_now(run_dir: Path, scn: Scenario) -> int | None:
    """The tick the run had reached (its trajectory log), or None when unknown."""
    t = _plant_end(run_dir, scn)[0]
    return None if t is None else int(round(t / (scn.tick_us * 1e-6)))


def _unlink_shm(p: RunPlan, n_parts: int) -> None:
    """Remove the shm segments of the participants' ports (1..n, as
    :func:`build_children` numbers them): a plant that ends by itself has unlinked
    them, one that was killed (SIGKILL, a crash) could not."""
    if parse_channel(p.base)[0] == "shm":
        from hil_bridge import shm

        for k in range(1, n_parts + 1):
            shm.unlink(p.node_channel(k))


def run_processes(p: RunPlan, run_dir: Path | None = None) -> dict[str, Any]:
    """Run one plan to the end; return the run's summary dict.

    :raises RunError: a node died or missed its deadline (naming it and the
        tick), the plant failed, or the host script failed.
    """
    scn = p.scenario
    run_dir = run_dir or p.out_dir
    run_dir.mkdir(parents=True, exist_ok=True)
    for stale in ("plant_summary.json", "host_result.json", "host_error.txt", PROGRESS_FILE):
        (run_dir / stale).unlink(missing_ok=True)
    parts, plant = build_children(p, run_dir)
    group = _Group(p.pin_cpu)
    label = f"{scn.name}{'/' + p.tag if p.tag else ''}"
    prog = _Progress(scn.duration_s, label, p.progress and sys.stderr.isatty())
    t0 = time.monotonic()
    t_plant = t0
    failure: HilError | None = None
    try:
        for c in parts:
            group.start(c)
        for c in parts:
            assert c.proc is not None
            plant.argv += ["--watch-pid", f"{c.name}={c.proc.pid}"]
        t_plant = time.monotonic()
        group.start(plant)
        assert plant.proc is not None
        write_monitor(p, plant.proc.pid)
        dead_since: dict[str, float] = {}
        stopping = False
        next_prog = 0.0
        while True:
            group.poll()
            now = time.monotonic()
            if plant.returncode is not None:
                break
            for c in parts:
                if c.returncode is not None and c.name not in dead_since:
                    dead_since[c.name] = now
                elif c.returncode is None:
                    dead_since.pop(c.name, None)  # restarted by on_poll (node_restart)
            # the plant names a dead node within its deadline; give it 1.5 s
            for name, since in dead_since.items():
                if now - since > 1.5:
                    dead = next(c for c in parts if c.name == name)
                    dead.ended_early = True
                    failure = _child_failure(dead, run_dir, _tick_now(run_dir, scn))
                    break
            if failure:
                break
            if p.on_poll is not None:
                p.on_poll(_traj_time(run_dir / "trajectory.csv") if scn.trajectory else None,
                          parts)
            if p.stop is not None and p.stop.is_set() and not stopping:
                stopping = True
                assert plant.proc is not None
                plant.proc.send_signal(signal.SIGTERM)
            if now >= next_prog:
                t = _progress_time(run_dir, scn)
                if t is not None:
                    prog.show(t)
                next_prog = now + 0.2
            time.sleep(0.01)
        t_end = time.monotonic()
        if failure is None:
            # the participants end on SIM_STOP by themselves; let them (the host writes
            # host_result.json then) before the group is signalled
            while (time.monotonic() - t_end < PARTICIPANT_EXIT_S
                   and any(c.returncode is None for c in parts)):
                group.poll()
                time.sleep(0.005)
    finally:
        group.poll()
        for c in [*parts, plant]:
            c.ended_early = c.ended_early or c.returncode is not None
        group.teardown()
        _unlink_shm(p, len(parts))
        t_sim, end = _plant_end(run_dir, scn)
        prog.done(t_sim, end)
    wall = t_end - t_plant
    if failure is not None:
        raise failure
    return _collect(p, run_dir, plant, parts, wall)


def _collect(
    p: RunPlan, run_dir: Path, plant: Child, parts: list[Child], wall: float
) -> dict[str, Any]:
    scn = p.scenario
    ps: dict[str, Any] = {}
    sp = run_dir / "plant_summary.json"
    if sp.is_file():
        try:
            ps = json.loads(sp.read_text())
        except json.JSONDecodeError:
            ps = {}
    host: dict[str, Any] = {}
    hp = run_dir / "host_result.json"
    if hp.is_file():
        host = json.loads(hp.read_text())
    herr = run_dir / "host_error.txt"
    rc = plant.returncode
    if herr.is_file():
        raise RunError(f"host script failed: {herr.read_text().strip()}")
    log_text = plant.log.read_text(errors="replace") if plant.log.is_file() else ""
    m = _PLANT_MSG.search(log_text)
    logs = run_dir / "logs"
    integ = integrity_block(ps, parts)
    if not integ["ok"] and not m and rc in (0, None, EXIT_INTEGRITY):
        raise IntegrityError(f"integrity: {integ['why']}; the run is no evidence; logs in {logs}")
    if rc not in (0, None) or m:
        if m:
            node, tick = m.group("node"), int(m.group("tick"))
            dead = [c for c in parts if c.name == node]
            if (tick == 0 and "dead" in m.group(1) and dead and dead[0].returncode is not None
                    and dead[0].returncode > 0):
                # it ended by itself before the first tick (a bad option, a config
                # error): its own error line is the cause, whether the plant saw it
                # exit while registering or only found it gone (--watch-pid)
                raise _child_failure(dead[0], run_dir, None)
            how = ""
            if dead and dead[0].ended_early and dead[0].returncode is not None:
                own = last_line(dead[0].log)
                how = f" ({exit_words(dead[0].returncode)}" + (f": {own}" if own else "") + ")"
            what = m.group(1).lower()
            cls = DeadlineMissError if "deadline" in what else RunError
            raise cls(f"{what}: node {node} tick {tick}{how}; plant {exit_words(rc)}; "
                      f"logs in {logs}")
        if rc == 130 and p.stop is not None and p.stop.is_set():
            rc = 0
        elif rc == 130:
            raise KeyboardInterrupt
        else:
            # a plant killed by a signal (SIGKILL, a crash) is the cause: participants
            # that then end (an shm port's node sees its plant gone) only follow it
            if rc is not None and rc < 0:
                raise _child_failure(plant, run_dir, _tick_now(run_dir, scn))
            # a participant that ended by itself (a bad option, a crash) is the cause;
            # the plant only saw it gone (--watch-pid)
            for c in parts:
                if c.ended_early and c.returncode not in (0, None):
                    raise _child_failure(c, run_dir, None if c.returncode and c.returncode > 0
                                         else _tick_now(run_dir, scn))
            raise _child_failure(plant, run_dir, _tick_now(run_dir, scn))
    for c in parts:
        if c.returncode not in (0, None, -signal.SIGTERM):
            raise _child_failure(c, run_dir, _tick_now(run_dir, scn))
    ticks = int(ps.get("ticks", scn.ticks))
    sim = ticks * scn.tick_us * 1e-6
    # the plant's own wall time covers the ticks (first TICK to STOP); ``wall``
    # adds process start-up (HELLO) and teardown
    wall_ticks = float(ps.get("wall_time_s") or wall)
    out = {
        "scenario": scn.name,
        "run": p.tag or scn.name,
        "sim_time_s": sim,
        "wall_time_s": wall_ticks,
        "real_time_factor": sim / wall_ticks if wall_ticks > 0 else None,
        "wall_time_with_startup_s": wall,
        "ticks": ticks,
        "bus_load_max": ps.get("bus_load_max"),
        "bus_load_mean": ps.get("bus_load_mean"),
        "deadline_misses": len(ps.get("deadline_misses") or []),
        "plant": ps,
        "host": host,
        "transport": p.base.split(":", 1)[0],
        "base": p.base,
        "integrity": integ,
    }
    return out


#: exit status of a participant (C node or Python host) that dropped foreign
#: lockstep frames, and of a plant whose integrity counters moved unasked
EXIT_INTEGRITY = IntegrityError.exit_code


def integrity_block(ps: dict[str, Any], parts: list[Child] | None = None) -> dict[str, Any]:
    """The run's ``integrity`` block (docs/architecture.md "Integrity"): the plant's
    counters and what no fault script declared, plus each participant that ended
    with :data:`EXIT_INTEGRITY` (it dropped foreign lockstep frames); ``why`` the
    one line saying it (empty when ``ok``)."""
    pi = ps.get("integrity") or {}
    why = [str(pi["unexpected"])] if pi.get("unexpected") else []
    nodes = []
    for c in parts or []:
        if c.returncode == EXIT_INTEGRITY:
            own = last_line(c.log)
            nodes.append(c.name)
            why.append(f"{c.name}: {own}" if own else f"{c.name} dropped foreign frames")
    return {"ok": not why and bool(pi.get("ok", True)), "why": "; ".join(why),
            "plant": pi, "participants_with_foreign_frames": nodes}


def write_summary(out_dir: Path, summary: dict[str, Any]) -> Path:
    """Write ``summary.json`` (sorted keys, one value per line), with a top-level
    ``integrity`` block: the summary's own, or one over its ``runs`` (ok when every
    run's is)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    if "integrity" not in summary:
        runs = summary.get("runs")
        per = {name: r.get("integrity") for name, r in runs.items()
               if isinstance(r, dict) and r.get("integrity") is not None} if isinstance(
                   runs, dict) else {}
        summary = {**summary, "integrity": {
            "ok": all(bool(i.get("ok")) for i in per.values()),
            "why": "; ".join(f"{n}: {i['why']}" for n, i in per.items() if i.get("why")),
            "runs": per}}
    path = out_dir / "summary.json"
    path.write_text(json.dumps(summary, indent=1, sort_keys=True, default=str) + "\n")
    return path


def clean_dir(d: Path) -> None:
    """Remove a previous run's outputs in ``d`` (only files this module writes)."""
    for name in ("logs",):
        shutil.rmtree(d / name, ignore_errors=True)


# --------------------------------------------------------------------------- the output folder

#: the lock file in ``--out``: one run at a time writes there
LOCK_FILE = ".hil-run.lock"
#: file systems that are no place for a run's outputs
_PSEUDO_FS = (Path("/proc"), Path("/sys"), Path("/dev"))


def check_out(out: Path, flag: str = "--out") -> Path:
    """Make sure ``out`` can be the run's output folder (created when missing).

    :raises ConfigError: one line naming the problem: a file, below a file, under
        ``/proc`` (or ``/sys``, ``/dev``), not writable.
    """
    absolute = Path(os.path.abspath(out))
    for pseudo in _PSEUDO_FS:
        if absolute == pseudo or pseudo in absolute.parents:
            raise ConfigError(f"{flag} {out}: {pseudo} is not a place for outputs "
                              "(give a folder on a real file system)")
    if absolute.exists() and not absolute.is_dir():
        raise ConfigError(f"{flag} {out}: is a file, not a folder")
    for parent in absolute.parents:
        if parent.exists():
            if not parent.is_dir():
                raise ConfigError(f"{flag} {out}: {parent} is a file, not a folder")
            break
    try:
        absolute.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ConfigError(f"{flag} {out}: cannot create it: {exc.strerror}") from None
    if not os.access(absolute, os.W_OK | os.X_OK):
        raise ConfigError(f"{flag} {out}: not writable")
    return out


@contextlib.contextmanager
def locked_out(out: Path, flag: str = "--out") -> Iterator[Path]:
    """Hold the output folder for one run (checked by :func:`check_out` first): an
    exclusive ``flock`` on :data:`LOCK_FILE` in it, released when the run ends (or
    its process dies).

    :raises ConfigError: another run holds it (naming its pid).
    """
    check_out(out, flag)
    path = out / LOCK_FILE
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    except OSError as exc:
        raise ConfigError(f"{flag} {out}: cannot create {LOCK_FILE}: {exc.strerror}") from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            other = os.pread(fd, 64, 0).decode(errors="replace").strip() or "?"
            raise ConfigError(f"{flag} {out}: another run (pid {other}) is writing there; "
                              "wait for it or give another folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield out
    finally:
        os.close(fd)  # releases the lock


def run_going(out: Path) -> bool:
    """Whether a run holds ``out`` (its :data:`LOCK_FILE` is locked)."""
    try:
        fd = os.open(out / LOCK_FILE, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


def partial_summary(scn: Scenario, out: Path, why: BaseException) -> dict[str, Any]:
    """What is known of a run that did not finish (Ctrl-C, an error): the plant
    summaries of its runs (``out`` and its sub-folders) and how it ended.
    ``interrupted`` is true after Ctrl-C; ``error`` says the failure."""
    runs: dict[str, Any] = {}
    for ps_path in [out / "plant_summary.json", *sorted(out.glob("*/plant_summary.json"))]:
        try:
            ps = json.loads(ps_path.read_text())
        except (OSError, ValueError):
            continue
        ticks = int(ps.get("ticks") or 0)
        runs[ps_path.parent.name if ps_path.parent != out else scn.name] = {
            "ticks": ticks, "sim_time_s": ticks * scn.tick_us * 1e-6, "end": ps.get("end"),
            "plant": ps}
    interrupted = isinstance(why, KeyboardInterrupt)
    summary: dict[str, Any] = {
        "scenario": scn.name,
        "kind": scn.kind,
        "seed": scn.seed,
        "complete": False,
        "interrupted": interrupted,
        "error": None if interrupted else str(why),
        "sim_time_s": sum(r["sim_time_s"] for r in runs.values()),
        "end": next(reversed(runs.values()))["end"] if runs else None,
        "runs": runs,
        "integrity": {
            "ok": not isinstance(why, IntegrityError)
            and all((r["plant"].get("integrity") or {}).get("ok", True) for r in runs.values()),
            "why": str(why) if isinstance(why, IntegrityError) else "",
            "runs": {name: r["plant"].get("integrity") for name, r in runs.items()},
        },
    }
    return summary
