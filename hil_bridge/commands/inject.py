"""``hil inject SCRIPT --scenario S --out DIR``: run a scenario with a fault script
applied by the bus hub. Writes the run's usual outputs (``summary.json``, the bus
log in the scenario's format, the kind's figures: for youbot-ptp the run against
the ideal replay of its mode) and ``DIR/faults_report.json``: what was injected,
when, and what the firmware did. The safe state judged is the one the run
configured (youBot: AP 91 of the target joint as the host read it back; the
scenario's ``host.options.safe_state``), as a campaign row's."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from hil_bridge import campaign, vehicles
from hil_bridge import faults as faults_mod
from hil_bridge import scenario as scenario_mod
from hil_bridge.errors import ConfigError, HilError, IntegrityError
from hil_bridge.run import check_out, locked_out, partial_summary, write_summary

#: exit status when a fault of the script never fired (the run and its report are complete)
EXIT_NOT_FIRED = 4

EPILOG = (f"exit status: 0 every fault fired (also when it ended the run, e.g. node_kill); "
          f"{EXIT_NOT_FIRED} a fault never fired (a warning names it and why: its at_ms after "
          f"the run's end, nothing it matches on the bus, e.g. a helicopter frame on a youBot "
          f"run); 2 bad input (nothing started); 1 the harness failed; 130 interrupted")


def _detector_names() -> list[str]:
    """Every detector of every kind, ``NAME:ARG`` for those that take one."""
    out: set[str] = set()
    for k in vehicles.names():
        det, _, _ = campaign.checks(vehicles.get(k))
        out |= {f"{n}:NAME" if c.args else n for n, c in det.items()}
    return sorted(out)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hil inject``."""
    p = sub.add_parser("inject", help="run a scenario with a fault script (docs/faults.md)",
                       description=__doc__, epilog=EPILOG)
    p.add_argument("script", type=Path, help="fault script (TOML, docs/faults.md)")
    p.add_argument("--scenario", required=True, help="a name from examples/ or a .toml path")
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario field (TOML value), repeatable")
    p.add_argument("--mode", default="",
                   help="the kind's fault mode (default its first): " + "; ".join(
                       f"{k}: {', '.join(m)}" for k in vehicles.names()
                       if len(m := vehicles.get(k).fault_modes()) > 1))
    p.add_argument("--target", type=int, help="node number the detection report looks at")
    p.add_argument("--detect", default=None,
                   help="detector for the report (the scenario's kind must have it): "
                        + ", ".join(_detector_names()))
    p.add_argument("--compile-only", action="store_true",
                   help="validate and write DIR/faults.flt, start nothing")
    p.set_defaults(func=main)


def _summary(scn: scenario_mod.Scenario, script_path: Path, mode: str,
             rec: dict[str, Any], res: dict[str, Any], report: Path) -> dict[str, Any]:
    """The fault run's ``summary.json``: the run's own summary (or, when a fault
    ended it, what the plant and the host recorded), the fault report's answer."""
    s = dict(rec["summary"] or {})
    plant = rec.get("plant") or {}
    if not s:
        ticks = plant.get("ticks")
        s = {"scenario": scn.name, "ticks": ticks, "plant": plant,
             "sim_time_s": ticks * scn.tick_us * 1e-6 if ticks is not None else None,
             "deadline_misses": len(plant.get("deadline_misses") or [])}
        hp = Path(rec["run_dir"]) / "host_result.json"
        if hp.is_file():
            s["host"] = json.loads(hp.read_text())
    s.update({"kind": scn.kind, "seed": scn.seed, "mode": mode,
              "fault_script": str(script_path), "run_error": rec["error"],
              "faults_report": str(report),
              "faults": {k: res[k] for k in ("injected", "applied", "fault_counts", "detected",
                                             "detect_ms", "safe_state", "safe_ms",
                                             "recovered", "limit_violated", "crash")}})
    return s


def main(args: argparse.Namespace) -> int:
    """Validate everything first (nothing starts on bad input), then run."""
    script = faults_mod.load(args.script)
    scn = scenario_mod.load(args.scenario, args.set)
    kind = vehicles.get(scn.kind)
    mode = args.mode or kind.fault_modes()[0]
    if mode not in kind.fault_modes():
        raise ConfigError(f"--mode {mode!r}: kind {scn.kind!r} has {', '.join(kind.fault_modes())}")
    detect = args.detect or "none"
    recover = kind.inject_recovery(detect)
    campaign.check_row_checks(kind, detect, "none", recover, args.target, "",
                              {n.node_id for n in scn.nodes})
    ports = campaign._ports(scn)
    # port names are checked here, before anything is started or written
    script.compile(ports=ports, tick_us=scn.tick_us, bitrate=scn.bitrate)
    check_out(args.out)
    args.out.mkdir(parents=True, exist_ok=True)
    if args.compile_only:
        p = script.write_rules(args.out / "faults.flt", ports=ports, tick_us=scn.tick_us,
                               bitrate=scn.bitrate)
        print(f"{p}: {len(script.faults)} rule(s)")
        return 0
    # one run at a time in --out; summary.json however the run ends
    with locked_out(args.out):
        try:
            rec = campaign.run_with_faults(scn, script, args.out, mode=mode,
                                           progress=sys.stderr.isatty())
        except (KeyboardInterrupt, HilError) as exc:
            write_summary(args.out, partial_summary(scn, args.out, exc))
            raise
        return _report(args, scn, kind, script, detect, recover, mode, rec)


def _report(args: argparse.Namespace, scn: scenario_mod.Scenario, kind: Any, script: Any,
            detect: str, recover: str, mode: str, rec: dict[str, Any]) -> int:
    """Judge the fault run, write its report and summary, say it in one line."""
    # the safe state the run configured (one definition with the campaign's rows)
    safe = campaign.configured_safe_state(kind, scn, rec, args.target, detect) or "none"
    row = campaign.Row(name=args.script.stem, script=args.script.resolve(),
                       scenario=args.scenario, target=args.target, detect=detect,
                       safe=safe, recover=recover, mode=mode)
    res = campaign.evaluate(row, scn, script, rec)
    res["faults"] = rec["faults"]
    res["orchestrator"] = rec["orchestrator"]
    report = args.out / "faults_report.json"
    report.write_text(json.dumps(res, indent=1, sort_keys=True, default=str) + "\n")
    summary = _summary(scn, args.script, mode, rec, res, report)
    summary.update(kind.fault_outputs(scn, rec, mode))
    if (args.out / "trajectory.csv").is_file():
        # run.mcap with the faults as events (docs/view.md)
        from hil_bridge.view import mcap_log

        summary["mcap"] = [str(mcap_log.write_run(args.out))]
    write_summary(args.out, summary)
    applied = ", ".join(f"{c['class']} x{c['applied']}" for c in res["fault_counts"])
    judged = (f"; safe state {safe} " + ("reached" if res["safe_state"] else "not reached")
              + (f" after {res['safe_ms']:.1f} ms" if res["safe_ms"] is not None else "")
              if safe != "none" else "")
    print(f"{scn.name} + {args.script.name}: injected {applied or 'nothing'}; "
          f"detected {campaign._cell(res['detected'])}"
          + (f" after {res['detect_ms']:.1f} ms" if res["detect_ms"] is not None else "")
          + judged
          + f"; run {'ended: ' + rec['error'] if rec['error'] else 'completed'}; "
          f"results in {args.out}/ (summary.json, faults_report.json)")
    for c in res["never_fired"]:
        print(f"hil inject: warning: {args.script}:{c['line']}: fault[{c['fault']}] "
              f"({c['class']}) never fired: {c['why']}", file=sys.stderr)
    if str(rec.get("error") or "").startswith(IntegrityError.__name__):
        return IntegrityError.exit_code  # anomalies the script did not declare: no evidence
    return EXIT_NOT_FIRED if res["never_fired"] else 0
