"""Fault runs and the fault campaign: run a scenario with a fault script, then
say what was injected, whether and how fast the firmware detected it, whether
it reached its safe state and recovered, whether a limit was violated and
whether a process crashed (docs/faults.md).

Evidence comes from the run's own records, never from the fault engine's
intent alone: the hub's summary (what each rule applied, when), the bus log
(the firmware's status flags in ``PD_OUT_B_Jn``, TMCL replies, heartbeats),
the plant's trajectory (joint angles, speeds, currents) and the process logs.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_bridge.errors import ConfigError, HilError, RunError
from hil_bridge.faults import FaultScript
from hil_bridge.faults import load as load_script
from hil_bridge.scenario import REPO, Scenario
from hil_bridge.scenario import load as load_scenario

#: youBot status flag bits (PD_OUT_B status_flags, AP 156; firmware/joint_ctrl/jc.h).
FLAGS = {
    "OVERCURRENT": 0, "UNDERVOLTAGE": 1, "OVERVOLTAGE": 2, "OVERTEMP": 3, "HALTED": 4,
    "HALL_ERR": 5, "ENCODER_ERR": 6, "POS_MODE": 10, "FREERUNNING": 13, "POS_END": 14,
    "TIMEOUT": 16, "I2T": 17, "HOST_HB_LOST": 18,
}
HB_BASE = 0x700
PD_OUT_B_BASE = 0x1A0
TMCL_REPLY_BASE = 0x40
HB_PERIOD_MS = 100  # GP 220 factory value (firmware/joint_ctrl/jc_params.c)
SANITIZER = re.compile(r"ERROR: (Address|Leak|Memory|Thread)Sanitizer|runtime error:")
LOG_LINE = re.compile(r"\((\d+)\.(\d{6})\) (\S+) ([0-9A-F]+)#(R|[0-9A-F]*)")


# --------------------------------------------------------------------------- bus log


@dataclass
class Frame:
    """One routed frame of the hub's bus log."""

    t_us: int
    port: str
    id: int
    data: bytes


def read_bus_log(path: Path) -> list[Frame]:
    """The hub's ``--bus-log`` (candump -l style, sim time of end of transmission)."""
    out: list[Frame] = []
    if not path.is_file():
        return out
    for line in path.read_text(errors="replace").splitlines():
        m = LOG_LINE.match(line)
        if m:
            d = m.group(5)
            out.append(Frame(int(m.group(1)) * 1_000_000 + int(m.group(2)), m.group(3),
                             int(m.group(4), 16), b"" if d == "R" else bytes.fromhex(d)))
    return out


def pd_out_b(frames: list[Frame], joint: int) -> list[tuple[int, int, int, int]]:
    """(t_us, current_mA, status_flags, pwm) of joint n's PD_OUT_B frames."""
    out = []
    for f in frames:
        if f.id == PD_OUT_B_BASE + joint and len(f.data) >= 8:
            cur = int.from_bytes(f.data[0:2], "little", signed=True)
            flags = int.from_bytes(f.data[2:6], "little")
            pwm = int.from_bytes(f.data[6:8], "little", signed=True)
            out.append((f.t_us, cur, flags, pwm))
    return out


# --------------------------------------------------------------------------- detection


def detect_flag(frames: list[Frame], joint: int, bit: int, onset_us: int) -> int | None:
    """Sim time (us) of the first PD_OUT_B of ``joint`` at/after onset whose ``bit``
    went from clear to set; None if it never did."""
    prev = None
    for t, _, flags, _ in pd_out_b(frames, joint):
        on = bool(flags >> bit & 1)
        if t >= onset_us and on and prev is False:
            return t
        prev = on
    return None


def flag_cleared_after(frames: list[Frame], joint: int, bit: int, t_us: int) -> int | None:
    """First time after t_us at which the bit is clear again."""
    for t, _, flags, _ in pd_out_b(frames, joint):
        if t > t_us and not flags >> bit & 1:
            return t
    return None


def detect_heartbeat(frames: list[Frame], node: int, onset_us: int,
                     period_ms: float = HB_PERIOD_MS) -> int | None:
    """A CANopen consumer (timeout 1.5 x period) on ``0x700 + node``: the sim time
    it would fire at/after onset, or that of a boot-up message (state 0x00: the
    node was reset, a state change the consumer reports, CiA 301) at/after
    onset, whichever is first; or None."""
    limit = int(period_ms * 1500)
    hb = [f for f in frames if f.id == HB_BASE + node]
    times = [f.t_us for f in hb]
    end = frames[-1].t_us if frames else 0
    if not times:
        return None
    boot = next((f.t_us for f in hb if f.t_us >= onset_us and f.data[:1] == b"\x00"), None)
    for a, b in zip(times, times[1:] + [end + limit + 1], strict=True):
        fire = a + limit
        if b > fire and fire >= onset_us and fire <= end:
            return fire if boot is None else min(fire, boot)
    return boot


FC_STATUS_ID = 0x2A0
#: FC_STATUS.mode values of the flight controller's safe states (DBC VAL_ 672).
HELI_SAFE_MODES = {5: "sensor_hover", 6: "sensor_land", 7: "link_hover"}


def detect_heli_mode(frames: list[Frame], onset_us: int) -> int | None:
    """First FC_STATUS at/after onset whose mode is a safe mode (sensor_hover,
    sensor_land, link_hover)."""
    for f in frames:
        if f.id == FC_STATUS_ID and f.t_us >= onset_us and f.data and f.data[0] in HELI_SAFE_MODES:
            return f.t_us
    return None


def heartbeat_back_after(frames: list[Frame], node: int, t_us: int) -> int | None:
    for f in frames:
        if f.id == HB_BASE + node and f.t_us > t_us:
            return f.t_us
    return None


def detect_tmcl_error(frames: list[Frame], joint: int, onset_us: int) -> int | None:
    """First TMCL reply of the joint with a status other than 100/101 at/after onset."""
    for f in frames:
        if f.id == TMCL_REPLY_BASE + joint and f.t_us >= onset_us and len(f.data) >= 2:
            if f.data[1] not in (100, 101):
                return f.t_us
    return None


# --------------------------------------------------------------------------- campaign rows


@dataclass
class Row:
    """One campaign row: a fault script against a scenario, with its expected answer."""

    name: str
    script: Path
    scenario: str
    target: int | None = None          # joint / node number the detection looks at
    detect: str = "none"               # flag:NAME | heartbeat | tmcl_error | plant_dead | none
    safe: str = "none"                 # motor_off | hold | brake | run_ended | none
    recover: str = "none"              # flag_clear | heartbeat | goal | none
    sets: list[str] = field(default_factory=list)
    mode: str = "vramp"
    short: bool = False                # part of the short campaign (make test)
    expect: dict[str, Any] = field(default_factory=dict)
    known_gap: str | None = None       # the system does not give the expected answer yet
    line: int = 0


EXPECT_KEYS = ("injected", "detected", "detect_max_ms", "safe_state", "safe_max_ms",
               "recovered", "limit_violated", "crash")


def load_campaign(path: Path) -> list[Row]:
    """Read ``examples/campaign.toml`` (rows with expected answers)."""
    try:
        text = path.read_text()
        doc = tomllib.loads(text)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    heads = [n for n, ln in enumerate(text.splitlines(), 1) if ln.strip() == "[[row]]"]
    rows = []
    for i, r in enumerate(doc.get("row", [])):
        line = heads[i] if i < len(heads) else 0
        where = f"{path}:{line}: row[{i}]"
        try:
            row = Row(name=r["name"], script=(path.parent / r["script"]).resolve(),
                      scenario=r.get("scenario", "youbot-ptp"), target=r.get("target"),
                      detect=r.get("detect", "none"), safe=r.get("safe", "none"),
                      recover=r.get("recover", "none"), sets=list(r.get("sets", [])),
                      mode=r.get("mode", "vramp"), short=bool(r.get("short", False)),
                      expect=dict(r.get("expect", {})), known_gap=r.get("known_gap"),
                      line=line)
        except KeyError as exc:
            raise ConfigError(f"{where}.{exc.args[0]}: required") from None
        for k in row.expect:
            if k not in EXPECT_KEYS:
                raise ConfigError(f"{where}.expect.{k}: unknown (one of {', '.join(EXPECT_KEYS)})")
        if not row.script.is_file():
            raise ConfigError(f"{where}.script: no such file {row.script}")
        d = row.detect.split(":", 1)
        if d[0] not in ("flag", "heartbeat", "tmcl_error", "plant_dead", "heli_mode",
                        "none") or (
                d[0] == "flag" and (len(d) < 2 or d[1] not in FLAGS)):
            raise ConfigError(f"{where}.detect: {row.detect!r} (flag:NAME, heartbeat, "
                              "tmcl_error, plant_dead, none)")
        rows.append(row)
    if not rows:
        raise ConfigError(f"{path}: no [[row]]")
    return rows


# --------------------------------------------------------------------------- one run


class _Orchestrator:
    """Kills and restarts node processes at sim times from the script.

    Sim time comes from the plant's ``--progress`` file (rewritten every tick,
    docs/plant.md), polled every ~10 ms wall by ``run_processes``, so an action
    lands within one poll after its tick (a few tens of sim ms at the usual
    real-time factors). A restart starts the node's argv again in the run's
    process group (log appended); the plant was told ``--allow-restart`` for
    it and re-admits it at its first SIM_HELLO."""

    def __init__(self, actions: list[dict[str, Any]], progress: Path) -> None:
        self.pending = list(actions)
        self.done: list[dict[str, Any]] = []
        self.progress = progress

    def _tick(self) -> int | None:
        try:
            f = self.progress.read_text().split()
        except OSError:
            return None
        return int(f[0]) if len(f) == 3 else None

    def close(self) -> None:
        """Nothing held open (kept for the callers' try/finally)."""

    def _start(self, c: Any, parts: list) -> bool:
        import subprocess

        pgid = None
        for o in parts:
            if o is not c and o.proc is not None and o.proc.poll() is None:
                try:
                    pgid = os.getpgid(o.proc.pid)
                    break
                except ProcessLookupError:
                    continue
        with open(c.log, "ab") as f:
            try:
                c.proc = subprocess.Popen(c.argv, stdin=subprocess.DEVNULL, stdout=f,
                                          stderr=subprocess.STDOUT,
                                          process_group=0 if pgid is None else pgid)
            except OSError:
                return False
        c.returncode = None
        return True

    def __call__(self, _t_s: float | None, parts: list) -> None:
        tick = self._tick()
        if tick is None:
            return
        while self.pending and tick >= self.pending[0]["tick"]:
            a = self.pending.pop(0)
            for c in parts:
                if c.name != a["node"] or c.proc is None:
                    continue
                if a["action"] == "kill":
                    try:
                        os.kill(c.proc.pid, signal.SIGKILL)
                    except ProcessLookupError:
                        pass
                    c.proc.wait()
                    c.returncode = c.proc.returncode
                    self.done.append({**a, "at_tick": tick})
                elif a["action"] == "start" and self._start(c, parts):
                    self.done.append({**a, "at_tick": tick})


def _ports(scn: Scenario) -> dict[str, int]:
    ports = {n.name: k for k, n in enumerate(scn.nodes, start=1)}
    if scn.host_script:
        ports["host"] = len(scn.nodes) + 1
    return ports


def run_with_faults(scn: Scenario, script: FaultScript, out_dir: Path, *,
                    mode: str = "vramp", base: str | None = None,
                    progress: bool = False) -> dict[str, Any]:
    """Run ``scn`` once with ``script`` applied by the hub; returns a record with
    the run summary (or the run's error) and what the orchestrator did."""
    from hil_bridge import run as runmod

    out_dir.mkdir(parents=True, exist_ok=True)
    rules = script.write_rules(out_dir / "faults.flt", ports=_ports(scn), tick_us=scn.tick_us,
                               bitrate=scn.bitrate,
                               node_ids={n.name: n.node_id for n in scn.nodes})
    (out_dir / "faults.json").write_text(json.dumps(script.to_dict(), indent=1) + "\n")
    own = base is None
    base = base or runmod.run_base(scn.transport)
    p = runmod.plan(scn, out_dir, base=base, tag="faults", progress=progress)
    if scn.kind == "youbot-ptp":
        hopts = dict(scn.host_options)
        p.host_options = {**hopts, "mode": mode}
        start = [math.radians(x) for x in hopts.get("start_deg", [0.0] * 5)]
        p.plant_options = {**scn.plant_options, "q0": ",".join(f"{x:.12g}" for x in start)}
    cmds = None
    if scn.kind == "heli":
        from hil_bridge import heli

        m = scn.kind_options.get("mission")
        if not m:
            raise ConfigError(f"scenario {scn.name}: no options.mission")
        mpath = Path(m) if Path(m).is_absolute() else REPO / m
        cmds = heli.load_mission(mpath)
        p.host_script = p.host_script or "hil_bridge.heli:script_mission"
        p.host_options = {**scn.host_options, "commands": [c.text for c in cmds]}
    p.extra_plant_args = ["--faults", str(rules)]
    actions = script.orchestrator_actions(scn.tick_us)
    progress = out_dir / "progress"
    progress.unlink(missing_ok=True)  # a reused out dir: an old run's clock must not act
    orch = _Orchestrator(actions, progress)
    if orch.pending:
        p.on_poll = orch
        p.extra_plant_args += ["--progress", str(progress), "--progress-every", "1"]
        for node in sorted({str(a["node"]) for a in actions if a["action"] == "start"}):
            p.extra_plant_args += ["--allow-restart", node]
    rec: dict[str, Any] = {"run_dir": str(out_dir), "error": None, "summary": None}
    try:
        rec["summary"] = runmod.run_processes(p, out_dir)
    except HilError as exc:
        rec["error"] = f"{type(exc).__name__}: {exc}"
    finally:
        orch.close()
        if own:
            runmod.release_base(base)
    rec["orchestrator"] = orch.done
    ps = out_dir / "plant_summary.json"
    plant = {}
    if ps.is_file():
        try:
            plant = json.loads(ps.read_text())
        except json.JSONDecodeError:
            plant = {}
    rec["faults"] = plant.get("faults", [])
    rec["plant"] = plant
    if cmds is not None and (out_dir / "trajectory.csv").is_file():
        from hil_bridge import heli

        host = (rec["summary"] or {}).get("host", {})
        try:
            rec["heli"] = heli.analyse(heli.read_trajectory(out_dir / "trajectory.csv"), cmds,
                                       host, (rec["summary"] or {}).get("real_time_factor"))
        except (HilError, ValueError, KeyError) as exc:
            rec["heli"] = {"error": str(exc)}
    return rec


def _traj(out_dir: Path, name: str = "trajectory.csv") -> dict[str, Any] | None:
    p = out_dir / name
    if not p.is_file():
        return None
    import numpy as np

    try:
        d = np.genfromtxt(p, delimiter=",", names=True)
    except ValueError:
        return None
    if d.size == 0 or d.dtype.names is None:
        return None
    d = np.atleast_1d(d)
    return {n: d[n].astype(float) for n in d.dtype.names}


def check_limits(out_dir: Path, scn: Scenario) -> list[str]:
    """Joint range, joint speed and current limits against the run's trajectory."""
    return limit_violations(out_dir / "trajectory.csv",
                            float(scn.host_options.get("vmax_rpm", 4000)))


def limit_violations(traj_path: Path, vmax_rpm: float = 4000.0) -> list[str]:
    """Joint range (model frame, 1 deg tolerance), joint speed (1.2 x AP 4 at the
    motor) and winding current (1.2 x AP 6) over a youBot trajectory log."""
    from hil_bridge.youbot import YOUBOT_JOINTS

    tr = _traj(traj_path.parent, traj_path.name)
    if tr is None or "q1_rad" not in tr:
        return []
    bad = []
    tol_rad = math.radians(1.0)
    for j in YOUBOT_JOINTS:
        n = j.number
        lo, hi = j.model_limits_rad
        q = tr[f"q{n}_rad"]
        if q.min() < lo - tol_rad or q.max() > hi + tol_rad:
            bad.append(f"joint{n} range [{math.degrees(q.min()):.1f}, "
                       f"{math.degrees(q.max()):.1f}] deg outside "
                       f"[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}]")
        qd_lim = 1.2 * vmax_rpm * 2 * math.pi / 60.0 / j.gear_ratio
        key = f"qd{n}_rad_s"
        if key in tr and abs(tr[key]).max() > qd_lim:
            bad.append(f"joint{n} speed {abs(tr[key]).max():.2f} rad/s > {qd_lim:.2f}")
        key = f"i{n}_mA"
        i_lim = 1.2 * j.max_current_a * 1000
        if key in tr and abs(tr[key]).max() > i_lim:
            bad.append(f"joint{n} current {abs(tr[key]).max():.0f} mA > {i_lim:.0f}")
    return bad


def crashed(rec: dict[str, Any]) -> list[str]:
    """Processes that crashed (signal other than our own kill, sanitizer report)."""
    out = []
    logs = Path(rec["run_dir"]) / "logs"
    killed = {a["node"] for a in rec.get("orchestrator", [])}
    for lf in sorted(logs.glob("*.log")) if logs.is_dir() else []:
        text = lf.read_text(errors="replace")
        if SANITIZER.search(text):
            out.append(f"{lf.stem}: sanitizer report")
    err = rec.get("error") or ""
    m = re.search(r"node (\S+) .*killed by signal (\d+)", err)
    if m and m.group(1) not in killed:
        out.append(f"{m.group(1)}: killed by signal {m.group(2)}")
    m = re.search(r"node (\S+) exited (-?\d+)", err)
    if m and int(m.group(2)) < 0 and m.group(1) not in killed:
        out.append(f"{m.group(1)}: signal {-int(m.group(2))}")
    if "plant exited" in err and re.search(r"plant exited -\d+", err):
        out.append("plant: killed by a signal")
    return out


def evaluate(row: Row, scn: Scenario, script: FaultScript, rec: dict[str, Any]) -> dict[str, Any]:
    """The row's measured answer from a run record."""
    out_dir = Path(rec["run_dir"])
    frames = read_bus_log(out_dir / "bus.log")
    tick_us = scn.tick_us
    applied = [f for f in rec["faults"] if f.get("applied", 0) > 0]
    onsets = [f["onset_tick"] for f in rec["faults"] if f.get("onset_tick") is not None]
    onset_tick = min(onsets) if onsets else int(round(script.onset_ms() * 1000 / tick_us))
    ends = [f["end_tick"] for f in rec["faults"] if f.get("end_tick") is not None]
    end_tick = max(ends) if ends else None
    onset_us = onset_tick * tick_us
    injected = bool(applied) or bool(rec.get("orchestrator"))
    kind, _, arg = row.detect.partition(":")
    t_det: int | None = None
    n = row.target
    if kind == "flag" and n is not None:
        t_det = detect_flag(frames, n, FLAGS[arg], onset_us)
    elif kind == "heartbeat" and n is not None:
        t_det = detect_heartbeat(frames, n, onset_us)
    elif kind == "tmcl_error" and n is not None:
        t_det = detect_tmcl_error(frames, n, onset_us)
    elif kind == "heli_mode":
        t_det = detect_heli_mode(frames, onset_us)
    elif kind == "plant_dead":
        err = rec.get("error") or ""
        m = re.search(r"(dead participant|deadline miss): node \S+ tick (\d+)", err)
        if m:
            t_det = int(m.group(2)) * tick_us
    detected = t_det is not None
    safe = None
    t_safe: float | None = None
    if row.safe == "motor_off" and n is not None:
        t_safe = motor_off_time(out_dir, n, onset_us * 1e-6)
        safe = t_safe is not None
    elif row.safe in ("hold", "brake") and n is not None:
        t_safe = (held_time if row.safe == "hold" else braking_time)(out_dir, n, onset_us * 1e-6)
        safe = t_safe is not None
    elif row.safe == "heli_landed":
        h = rec.get("heli") or {}
        safe = bool(h.get("landed")) and not h.get("hull_contact", True)
    elif row.safe == "run_ended":
        err = rec.get("error") or ""
        safe = ("dead participant" in err or "deadline miss" in err) and not crashed(rec)
    recovered = None
    end_us = (end_tick if end_tick is not None else onset_tick) * tick_us
    if row.recover == "flag_clear" and n is not None and t_det is not None:
        recovered = flag_cleared_after(frames, n, FLAGS[arg], max(t_det, end_us)) is not None
    elif row.recover == "heartbeat" and n is not None:
        recovered = heartbeat_back_after(frames, n, max(t_det or 0, end_us)) is not None
    elif row.recover == "goal":
        recovered = _reached_goal(out_dir, scn)
    elif row.recover == "mission":
        recovered = (rec.get("heli") or {}).get("outcome") == "success"
    if scn.kind == "heli":
        h = rec.get("heli") or {}
        limits = []
        if h.get("hull_contact"):
            limits.append("ground impact: the hull hit the ground")
        if str(h.get("outcome", "")).startswith("lost_vertical"):
            limits.append(f"{h.get('outcome')}: {h.get('outcome_reason')}")
    else:
        limits = check_limits(out_dir, scn)
    crash = crashed(rec)
    return {
        "row": row.name,
        "script": str(row.script.relative_to(REPO)) if row.script.is_relative_to(REPO)
        else str(row.script),
        "classes": sorted({f.cls for f in script.faults}),
        "target": f"joint{n}" if n else None,
        "injected": injected,
        "applied": sum(int(f.get("applied", 0)) for f in rec["faults"]),
        "onset_ms": onset_tick * tick_us / 1000.0,
        "detected": detected,
        "detected_by": row.detect if detected else None,
        "detect_ms": (t_det - onset_us) / 1000.0 if t_det is not None else None,
        "safe_state": safe,
        "safe_ms": (t_safe * 1000.0 - onset_us / 1000.0) if t_safe is not None else None,
        "recovered": recovered,
        "limit_violated": bool(limits),
        "limits": limits,
        "crash": bool(crash),
        "crashes": crash,
        "run_error": rec.get("error"),
    }


def motor_off_time(out_dir: Path, joint: int, onset_s: float,
                   i_off_mA: float = 5.0) -> float | None:
    """Sim time (s) at/after onset from which the joint's winding current stays
    within +-i_off_mA for 5 log rows (bridge off, the firmware's safe state);
    None if it never does. From the plant's trajectory, i.e. what the motor
    did, not what the firmware reported."""
    tr = _traj(out_dir)
    key = f"i{joint}_mA"
    if tr is None or key not in tr:
        return None
    t, i = tr["t_s"], abs(tr[key])
    run = 0
    for k in range(len(t)):
        if t[k] < onset_s:
            continue
        run = run + 1 if i[k] <= i_off_mA else 0
        if run == 5:
            return float(t[k - 4])
    return None


def held_time(out_dir: Path, joint: int, onset_s: float,
              qd_max_rad_s: float = 0.05) -> float | None:
    """Sim time (s) at/after onset from which the joint stands still (|qd| <=
    qd_max_rad_s) for 5 log rows (the firmware's hold safe state, AP 91 = 2);
    None if it never does. From the plant's trajectory."""
    tr = _traj(out_dir)
    key = f"qd{joint}_rad_s"
    if tr is None or key not in tr:
        return None
    return _first_run(tr["t_s"], abs(tr[key]) <= qd_max_rad_s, onset_s)


def braking_time(out_dir: Path, joint: int, onset_s: float,
                 qd_still_rad_s: float = 0.05) -> float | None:
    """Sim time (s) at/after onset from which, for 5 log rows, the motor only
    takes energy out of the joint (torque against the motion, tau * qd <= 0)
    or the joint stands still: the brake safe state (windings shorted, or a
    hold); None if never. From the plant's trajectory."""
    tr = _traj(out_dir)
    kq, kt = f"qd{joint}_rad_s", f"tau{joint}_Nm"
    if tr is None or kq not in tr or kt not in tr:
        return None
    qd, tau = tr[kq], tr[kt]
    return _first_run(tr["t_s"], (tau * qd <= 0) | (abs(qd) <= qd_still_rad_s), onset_s)


def _first_run(t, ok, onset_s: float, rows: int = 5) -> float | None:
    run = 0
    for k in range(len(t)):
        if t[k] < onset_s:
            continue
        run = run + 1 if ok[k] else 0
        if run == rows:
            return float(t[k - rows + 1])
    return None


def _reached_goal(out_dir: Path, scn: Scenario, tol_deg: float = 2.0) -> bool | None:
    tr = _traj(out_dir)
    goal = scn.host_options.get("goal_deg")
    if tr is None or not goal or "q1_rad" not in tr:
        return None
    return all(abs(math.degrees(tr[f"q{i + 1}_rad"][-1]) - g) <= tol_deg
               for i, g in enumerate(goal))


def compare(result: dict[str, Any], expect: dict[str, Any]) -> list[str]:
    """Differences between a row's result and its expected answer."""
    diffs = []
    for k, v in expect.items():
        if k in ("detect_max_ms", "safe_max_ms"):
            key = k.replace("_max", "")
            got = result.get(key)
            if got is None or got > v:
                diffs.append(f"{key} {got} > expected max {v}")
        elif result.get(k) != v:
            diffs.append(f"{k}: got {result.get(k)!r}, expected {v!r}")
    return diffs


def run_row(row: Row, out_dir: Path, base: str | None = None) -> dict[str, Any]:
    """Run one campaign row and compare with its expectation."""
    scn = load_scenario(row.scenario, row.sets)
    script = load_script(row.script)
    rec = run_with_faults(scn, script, out_dir / row.name, mode=row.mode, base=base)
    res = evaluate(row, scn, script, rec)
    res["expected"] = row.expect
    res["diffs"] = compare(res, row.expect)
    res["known_gap"] = row.known_gap
    # a known gap is "as expected" while it still differs
    res["ok"] = (not res["diffs"]) if row.known_gap is None else bool(res["diffs"])
    return res


def run_campaign(path: Path, out_dir: Path, short: bool = False,
                 only: list[str] | None = None) -> list[dict[str, Any]]:
    """Every row (or the short ones, or the named ones); writes campaign.json and .md."""
    rows = load_campaign(path)
    if short:
        rows = [r for r in rows if r.short]
    if only:
        rows = [r for r in rows if r.name in only]
    out_dir.mkdir(parents=True, exist_ok=True)
    results = []
    for r in rows:
        try:
            results.append(run_row(r, out_dir))
        except RunError as exc:  # the harness itself failed: a row that differs
            results.append({"row": r.name, "ok": False, "diffs": [str(exc)],
                            "expected": r.expect})
    write_tables(results, out_dir)
    return results


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.1f}"
    return str(v)


def write_tables(results: list[dict[str, Any]], out_dir: Path) -> tuple[Path, Path]:
    """campaign.json and campaign.md."""
    jp = out_dir / "campaign.json"
    jp.write_text(json.dumps(results, indent=1, sort_keys=True, default=str) + "\n")
    cols = ("row", "classes", "target", "injected", "onset_ms", "detected", "detected_by",
            "detect_ms", "safe_state", "safe_ms", "recovered", "limit_violated", "crash",
            "known_gap", "ok")
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in results:
        cells = []
        for c in cols:
            v = r.get(c)
            if c == "known_gap":
                v = v is not None
            cells.append(", ".join(v) if isinstance(v, list) else _cell(v))
        lines.append("| " + " | ".join(cells) + " |")
    notes = [f"* {r['row']}: " + "; ".join(r.get("diffs", []) + r.get("limits", []) +
                                           r.get("crashes", []))
             for r in results if r.get("diffs") or r.get("limits") or r.get("crashes")]
    mp = out_dir / "campaign.md"
    mp.write_text("# Fault campaign\n\n" + "\n".join(lines) + "\n"
                  + ("\n" + "\n".join(notes) + "\n" if notes else ""))
    return jp, mp


__all__ = ["Row", "load_campaign", "run_with_faults", "evaluate", "run_row", "run_campaign",
           "write_tables"]
