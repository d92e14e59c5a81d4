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
import os
import re
import signal
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_bridge import bus, vehicles
from hil_bridge.errors import ConfigError, HilError
from hil_bridge.faults import ORCH_CLASSES, FaultScript
from hil_bridge.faults import load as load_script
from hil_bridge.recorder import Frame, read_frames
from hil_bridge.scenario import REPO, Scenario
from hil_bridge.scenario import load as load_scenario
from hil_bridge.vehicles import Check, Evidence

#: CANopen heartbeat (NMT error control) id base: 0x700 + node id.
HB_BASE = 0x700
HB_PERIOD_MS = 100  # GP 220 factory value (firmware/joint_ctrl/jc_params.c)
SANITIZER = re.compile(r"ERROR: (Address|Leak|Memory|Thread)Sanitizer|runtime error:")


# --------------------------------------------------------------------------- detection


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


def heartbeat_back_after(frames: list[Frame], node: int, t_us: int) -> int | None:
    for f in frames:
        if f.id == HB_BASE + node and f.t_us > t_us:
            return f.t_us
    return None


def _plant_dead(ev: Evidence) -> int | None:
    err = ev.rec.get("error") or ""
    m = re.search(r"(dead participant|deadline miss): node \S+ tick (\d+)", err)
    return int(m.group(2)) * ev.scn.tick_us if m else None


def _run_ended(ev: Evidence) -> tuple[bool, None]:
    err = ev.rec.get("error") or ""
    return ("dead participant" in err or "deadline miss" in err) and not crashed(ev.rec), None


def _hb_back(ev: Evidence) -> bool:
    assert ev.target is not None
    return heartbeat_back_after(ev.frames, ev.target, max(ev.t_det_us or 0, ev.end_us)) is not None


_NONE = Check(lambda ev: None, "nothing", needs_target=False)
#: The checks every kind has (a kind's own come from :class:`hil_bridge.vehicles.Kind`).
GENERIC_DETECTORS: dict[str, Check] = {
    "none": _NONE,
    "heartbeat": Check(lambda ev: detect_heartbeat(ev.frames, ev.target, ev.onset_us),
                       "a CANopen heartbeat consumer (1.5 x 100 ms) on 0x700 + target"),
    "plant_dead": Check(_plant_dead, "the plant named a node dead", needs_target=False),
}
GENERIC_SAFE: dict[str, Check] = {
    "none": Check(lambda ev: (None, None), "nothing", needs_target=False),
    "run_ended": Check(_run_ended, "the plant ended the run (no crash)", needs_target=False),
}
GENERIC_RECOVER: dict[str, Check] = {
    "none": _NONE,
    "heartbeat": Check(_hb_back, "the heartbeat comes back"),
}


def checks(kind: vehicles.Kind) -> tuple[dict[str, Check], dict[str, Check], dict[str, Check]]:
    """(detectors, safe states, recoveries) a row of a scenario of this kind may name."""
    return ({**GENERIC_DETECTORS, **kind.detectors()}, {**GENERIC_SAFE, **kind.safe_states()},
            {**GENERIC_RECOVER, **kind.recoveries()})


def check_row_checks(kind: vehicles.Kind, detect: str, safe: str, recover: str,
                     target: int | None, where: str, node_ids: set[int] | None = None) -> None:
    """Refuse a detector, safe state or recovery the scenario's kind does not have,
    a NAME a detector does not know, or a missing target (before anything runs).

    :param where: the row (``FILE:LINE: row[i]``); "" for ``hil inject``'s options.
    :param node_ids: the scenario's node ids (a target must be one of them).
    :raises ConfigError: naming the field and the choices.
    """
    det, saf, rec = checks(kind)
    name, _, arg = detect.partition(":")

    def at(fld: str) -> str:  # a row's field, or the option of hil inject
        return f"{where}.{fld}" if where else f"--{fld}"

    for fld, table, key in (("detect", det, name), ("safe", saf, safe),
                            ("recover", rec, recover)):
        c = table.get(key)
        if c is None:
            raise ConfigError(f"{at(fld)}: {key!r} unknown for kind {kind.name!r} "
                              f"(one of {', '.join(sorted(table))})")
        if c.needs_target and target is None:
            raise ConfigError(f"{at(fld)}: {key!r} needs a target (the node number)")
    if target is not None and node_ids is not None and target not in node_ids:
        raise ConfigError(f"{at('target')}: {target} is not a node of the scenario "
                          f"(node ids {', '.join(map(str, sorted(node_ids)))})")
    c = det[name]
    if c.args and arg not in c.args:
        raise ConfigError(f"{at('detect')}: {detect!r}: want {name}:NAME, NAME one of "
                          f"{', '.join(c.args)}")
    if not c.args and arg:
        raise ConfigError(f"{at('detect')}: {detect!r}: {name} takes no :NAME")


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
    mode: str = ""                     # the kind's fault mode ("": its default)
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
    default_scn = doc.get("scenario")  # the rows' default scenario
    for i, r in enumerate(doc.get("row", [])):
        line = heads[i] if i < len(heads) else 0
        where = f"{path}:{line}: row[{i}]"
        try:
            row = Row(name=r["name"], script=(path.parent / r["script"]).resolve(),
                      scenario=r.get("scenario", default_scn), target=r.get("target"),
                      detect=r.get("detect", "none"), safe=r.get("safe", "none"),
                      recover=r.get("recover", "none"), sets=list(r.get("sets", [])),
                      mode=r.get("mode", ""), short=bool(r.get("short", False)),
                      expect=dict(r.get("expect", {})), known_gap=r.get("known_gap"),
                      line=line)
        except KeyError as exc:
            raise ConfigError(f"{where}.{exc.args[0]}: required") from None
        for k in row.expect:
            if k not in EXPECT_KEYS:
                raise ConfigError(f"{where}.expect.{k}: unknown (one of {', '.join(EXPECT_KEYS)})")
        if not row.script.is_file():
            raise ConfigError(f"{where}.script: no such file {row.script}")
        if not isinstance(row.scenario, str):
            raise ConfigError(f"{where}.scenario: required (or a top-level scenario = NAME)")
        try:
            scn = load_scenario(row.scenario, row.sets)
            kind = vehicles.get(scn.kind)
        except ConfigError as exc:
            raise ConfigError(f"{where}.scenario: {exc}") from None
        row.mode = row.mode or kind.fault_modes()[0]
        if row.mode not in kind.fault_modes():
            raise ConfigError(f"{where}.mode: {row.mode!r} (one of "
                              f"{', '.join(kind.fault_modes())})")
        check_row_checks(kind, row.detect, row.safe, row.recover, row.target, where,
                         {n.node_id for n in scn.nodes})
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
                    mode: str = "", base: str | None = None,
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
    base = base or bus.run_base(scn.transport)
    p = runmod.plan(scn, out_dir, base=base, tag="faults", progress=progress)
    kind = vehicles.get(scn.kind)
    kind.fault_plan(scn, p, mode or kind.fault_modes()[0])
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
    rec: dict[str, Any] = {"run_dir": str(out_dir), "script": script.source, "error": None,
                           "summary": None}
    try:
        rec["summary"] = runmod.run_processes(p, out_dir)
    except HilError as exc:
        rec["error"] = f"{type(exc).__name__}: {exc}"
    finally:
        orch.close()
        if own:
            bus.release_base(base)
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
    kind.fault_evidence(scn, rec)
    return rec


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
    # hil_bridge.run.exit_words: "node j2 killed by SIGSEGV ...", "node j2 tick 5 (killed by ..."
    m = re.search(r"node (\S+) (?:tick \d+ \()?killed by (SIG\w+|signal \d+)", err)
    if m and m.group(1) not in killed:
        out.append(f"{m.group(1)}: killed by {m.group(2)}")
    if re.search(r"plant killed by ", err):
        out.append("plant: killed by a signal")
    return out


#: What a run does on its own when a generic detector fires (no kind configures it).
GENERIC_CONFIGURED_SAFE = {"plant_dead": "run_ended"}


def configured_safe_state(kind: vehicles.Kind, scn: Scenario, rec: dict[str, Any],
                          target: int | None, detect: str) -> str | None:
    """The safe state a fault run configured for what ``detect`` detects: the
    kind's (:meth:`hil_bridge.vehicles.Kind.configured_safe_state`, e.g. the youBot's
    AP 91), else the run's own (a dead node ends it). What ``hil inject`` judges and
    what a campaign row naming another safe state is checked against."""
    return (kind.configured_safe_state(scn, rec, target, detect)
            or GENERIC_CONFIGURED_SAFE.get(detect.partition(":")[0]))


def fault_counts(script: FaultScript, rec: dict[str, Any], tick_us: int) -> list[dict[str, Any]]:
    """How often each fault of the script was applied in the run ``rec``: the hub's
    count of its rule, or for a process fault (``node_kill``, ``node_restart``) the
    kills the orchestrator did; with why a fault that never fired did not."""
    plant = {f.get("fault"): f for f in rec.get("faults", [])}
    ticks = (rec.get("plant") or {}).get("ticks")
    out = []
    for f in script.faults:
        e = plant.get(f.index, {})
        if f.cls in ORCH_CLASSES:
            n = sum(1 for a in rec.get("orchestrator", [])
                    if a.get("fault") == f.index and a["action"] == "kill")
        else:
            n = int(e.get("applied", 0))
        c: dict[str, Any] = {"fault": f.index, "class": f.cls, "line": f.line, "applied": n}
        if n == 0:
            onset = e.get("onset_tick")
            at = int(round(float(f.params.get("at_ms", 0)) * 1000 / tick_us))
            if ticks is not None and (onset if onset is not None else at) >= ticks:
                c["why"] = (f"its onset (at_ms {f.params.get('at_ms', 0)}) is after the run's "
                            f"end at {ticks * tick_us / 1e6:g} s")
            elif e.get("matched", 0) == 0 and f.cls not in ORCH_CLASSES:
                what = f.params.get("frame") or f.params.get("id")
                c["why"] = (f"nothing it matches ({what}) was on the bus" if what is not None
                            else "nothing it matches was on the bus")
            else:
                c["why"] = "it matched but never applied"
        out.append(c)
    return out


def evaluate(row: Row, scn: Scenario, script: FaultScript, rec: dict[str, Any]) -> dict[str, Any]:
    """The row's measured answer from a run record."""
    out_dir = Path(rec["run_dir"])
    frames = read_frames(out_dir / "bus.log")
    tick_us = scn.tick_us
    counts = fault_counts(script, rec, tick_us)
    onsets = [f["onset_tick"] for f in rec["faults"] if f.get("onset_tick") is not None]
    onset_tick = min(onsets) if onsets else int(round(script.onset_ms() * 1000 / tick_us))
    ends = [f["end_tick"] for f in rec["faults"] if f.get("end_tick") is not None]
    end_tick = max(ends) if ends else None
    onset_us = onset_tick * tick_us
    injected = any(c["applied"] for c in counts)
    kind = vehicles.get(scn.kind)
    det, saf, rcv = checks(kind)
    name, _, arg = row.detect.partition(":")
    n = row.target
    end_us = (end_tick if end_tick is not None else onset_tick) * tick_us
    ev = Evidence(scn=scn, out_dir=out_dir, rec=rec, frames=frames, target=n, arg=arg,
                  onset_us=onset_us, end_us=end_us)

    def measure(c: Check | None, default: Any = None) -> Any:
        if c is None or (c.needs_target and n is None):
            return default
        return c.fn(ev)

    t_det: int | None = measure(det.get(name))
    ev.t_det_us = t_det
    detected = t_det is not None
    safe, t_safe = measure(saf.get(row.safe), (None, None))
    recovered = measure(rcv.get(row.recover))
    limits = kind.limits(ev)
    crash = crashed(rec)
    return {
        "row": row.name,
        "script": str(row.script.relative_to(REPO)) if row.script.is_relative_to(REPO)
        else str(row.script),
        "classes": sorted({f.cls for f in script.faults}),
        "target": kind.target_label(n) if n else None,
        "injected": injected,
        "applied": sum(c["applied"] for c in counts),
        "fault_counts": counts,
        "never_fired": [c for c in counts if not c["applied"]],
        "safe_configured": configured_safe_state(kind, scn, rec, n, row.detect),
        "onset_ms": onset_tick * tick_us / 1000.0,
        "detected": detected,
        "detected_by": row.detect if detected else None,
        "detect_ms": (t_det - onset_us) / 1000.0 if t_det is not None else None,
        "safe": row.safe,
        "safe_state": safe,
        "safe_ms": (t_safe * 1000.0 - onset_us / 1000.0) if t_safe is not None else None,
        "recovered": recovered,
        "limit_violated": bool(limits),
        "limits": limits,
        "crash": bool(crash),
        "crashes": crash,
        "run_error": rec.get("error"),
    }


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
    if row.safe != "none" and res["safe_configured"] not in (None, row.safe):
        res["diffs"].append(f"safe: the row judges {row.safe!r}, the run configured "
                            f"{res['safe_configured']!r}")
    res["known_gap"] = row.known_gap
    # a known gap is "as expected" while it still differs
    res["ok"] = (not res["diffs"]) if row.known_gap is None else bool(res["diffs"])
    return res


def run_campaign(path: Path, out_dir: Path, short: bool = False,
                 only: list[str] | None = None, *, scheduler: str | None = None,
                 workers: int | None = None,
                 progress: bool | None = None) -> list[dict[str, Any]]:
    """Every row (or the short ones, or the named ones), each a Dask job in its own
    private namespace (:mod:`hil_bridge.cluster`: on ``scheduler``, else an embedded
    cluster of ``workers`` processes); each row's folder lands in ``out_dir/NAME``;
    writes campaign.json and .md (rows in file order, whoever ran them)."""
    from hil_bridge import cluster

    rows = load_campaign(path)
    if short:
        rows = [r for r in rows if r.short]
    if only:
        rows = [r for r in rows if r.name in only]
    out_dir.mkdir(parents=True, exist_ok=True)
    src = str(path.resolve().relative_to(REPO)) if path.resolve().is_relative_to(REPO) \
        else str(path.resolve())
    jobs = {r.name: {"type": "campaign_row", "file": src, "row": r.name} for r in rows}
    got: dict[str, dict[str, Any]] = {}

    def done(d: cluster.Done) -> None:
        r = next(x for x in rows if x.name == d.name)
        res = d.result or {}
        if d.result is not None:
            cluster.unpack(res["tar"], out_dir / r.name)
        answer = json.loads(json.dumps(res.get("answer") or {}).replace(
            cluster.RUN_MARK, str(out_dir / r.name)))  # the row's folder, here
        if answer.get("result") is not None:
            got[r.name] = answer["result"]
        else:  # the harness itself failed (or the worker died twice): a row that differs
            why = d.lost or answer.get("error") or (
                f"the row's job failed (exit {res.get('returncode')}): "
                + " ".join((res.get("stderr") or "").split()[-30:]))
            got[r.name] = {"row": r.name, "ok": False, "diffs": [why], "expected": r.expect}
        if d.retried:
            got[r.name]["retried"] = d.retried

    with cluster.client(scheduler, workers) as c:
        cluster.run_jobs(c, jobs, done, progress=progress, what="campaign")
    results = [got[r.name] for r in rows]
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
