#!/usr/bin/env python3
"""Run the demo scenarios and write the figures the docs quote.

``docs/figures/measured.md`` is the one table of measured figures (peak errors
per mode, mission outcomes, the fault campaign, sim and wall time); the docs point to it instead
of quoting numbers that could disagree. The pictures the README and the docs
show are copied from the same runs into ``docs/figures/``.

Usage (each run goes through ``tools/in_netns`` itself)::

    .venv/bin/python tools/gen_figures.py            # rewrite docs/figures/
    .venv/bin/python tools/gen_figures.py --check    # exit 1 if they are stale
    .venv/bin/python tools/gen_figures.py --keep DIR # also keep the runs in DIR

Lockstep runs are deterministic, so everything above the "machine" section
of ``measured.md`` (and every copied picture) is the same on every machine;
``--check`` compares those. Wall time and real-time factor depend on the
machine and its load and are not compared.
"""

from __future__ import annotations

import argparse
import difflib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from hil_bridge.errors import ConfigError, HilError, RunError  # noqa: E402
from hil_bridge.netns import netns_argv  # noqa: E402

FIGURES = REPO / "docs" / "figures"
MEASURED = FIGURES / "measured.md"
HIL = REPO / ".venv" / "bin" / "hil"
#: the line that starts the part of measured.md that depends on the machine
MACHINE_HEADING = "## Sim and wall time (machine dependent)"


@dataclass(frozen=True)
class Run:
    """One ``hil run`` whose summary feeds the tables.

    :param name: short name, also the run's folder.
    :param args: ``hil run`` arguments without ``--out``.
    :param label: what the tables call it.
    :param pictures: ``(file in the run folder, file in docs/figures)`` to copy.
    """

    name: str
    args: tuple[str, ...]
    label: str
    pictures: tuple[tuple[str, str], ...] = field(default=())


YOUBOT = Run(
    "youbot-ptp", ("youbot-ptp",), "youbot-ptp (both modes + ideal replays)",
    (("ee_paths.png", "youbot_ee_paths.png"), ("angle_error.png", "youbot_angle_error.png"),
     ("joint_velocity.png", "youbot_joint_velocity.png")),
)
#: the helicopter missions of docs/helicopter.md, "Results"
MISSIONS = (
    Run("heli-square", ("heli-mission", "--mission", "examples/square.fcl"), "square.fcl",
        (("flight3d.png", "heli_square_flight3d.png"),
         ("timeline.png", "heli_square_timeline.png"))),
    Run("heli-square-gusts-load",
        ("heli-mission", "--mission", "examples/square.fcl", "--wind", "gusts", "--load"),
        "square.fcl, `--wind gusts --load`"),
    Run("heli-sharp-corners", ("heli-mission", "--mission", "examples/sharp_corners.fcl"),
        "sharp_corners.fcl"),
    Run("heli-short-legs", ("heli-mission", "--mission", "examples/short_legs.fcl"),
        "short_legs.fcl"),
    Run("heli-long", ("heli-mission", "--mission", "examples/long.fcl"), "long.fcl"),
    Run("heli-slope", ("heli-mission", "--mission", "examples/slope_landing.fcl",
                       "--terrain", "slope"), "slope_landing.fcl, `--terrain slope`"),
)
RUNS = (YOUBOT, *MISSIONS)
#: fault classes the orchestrator times by wall-clock polls of the plant's progress
#: file (docs/faults.md, "Determinism"): their rows move from run to run
WALL_TIMED = frozenset({"node_kill", "node_restart"})
CAMPAIGN_COLUMNS = (("row", "row"), ("classes", "classes"), ("target", "target"),
                    ("onset_ms", "onset ms"), ("detected_by", "detected by"),
                    ("detect_ms", "detected after ms"), ("safe_state", "safe state"),
                    ("safe_ms", "safe after ms"), ("recovered", "recovered"),
                    ("limit_violated", "limit violated"), ("crash", "crash"),
                    ("known_gap", "known gap"), ("ok", "as expected"))
JOINTS = ("J1", "J2", "J3", "J4", "J5")
MODES = (("vramp", "v-ramp"), ("pid", "PID"))


def run_one(run: Run, work: Path) -> dict:
    """Run ``run`` in its own loopback-only namespace and return its summary.

    :raises RunError: the run failed (its last output lines are in the message).
    """
    out = work / run.name
    argv = netns_argv([str(HIL), "run", *run.args, "--out", str(out), "--quiet"])
    print(f"gen_figures: {' '.join(['hil', 'run', *run.args])}", file=sys.stderr, flush=True)
    proc = subprocess.run(argv, cwd=REPO, capture_output=True, text=True)
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-5:]
        raise RunError(f"hil run {' '.join(run.args)} exited {proc.returncode}: "
                       + " | ".join(tail))
    return json.loads((out / "summary.json").read_text())


def run_campaign(work: Path) -> list[dict]:
    """``hil campaign`` (every row of ``examples/campaign.toml``); its rows.

    :raises RunError: the campaign failed or a row differs from its expected answer.
    """
    out = work / "campaign"
    print("gen_figures: hil campaign", file=sys.stderr, flush=True)
    proc = subprocess.run(netns_argv([str(HIL), "campaign", "--out", str(out)]), cwd=REPO,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-5:]
        raise RunError(f"hil campaign exited {proc.returncode}: " + " | ".join(tail))
    return json.loads((out / "campaign.json").read_text())


def _cell(v: object) -> str:
    """One campaign table cell: yes/no, a number in ms, a list, or '-'."""
    if v is None or v == []:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.1f}"
    if isinstance(v, list):
        return ", ".join(str(x) for x in v)
    return str(v)


def campaign_table(rows: list[dict], heading: str = "") -> list[str]:
    """A table of campaign rows (``campaign.json``), then each row's limits and known gap."""
    lines = [heading, ""] if heading else []
    lines += ["| " + " | ".join(h for _, h in CAMPAIGN_COLUMNS) + " |",
             "| " + " | ".join("---" for _ in CAMPAIGN_COLUMNS) + " |"]
    lines += ["| " + " | ".join(_cell(bool(r[k]) if k == "known_gap" else r.get(k))
                                for k, _ in CAMPAIGN_COLUMNS) + " |" for r in rows]
    notes = ["* " + r["row"] + ": " + ". ".join(
        p for p in ("; ".join(r["limits"]),
                    f"Known gap: {r['known_gap']}" if r["known_gap"] else "") if p)
        for r in rows if r["limits"] or r["known_gap"]]
    return lines + ([""] + notes if notes else []) + [""]


def _wall_timed(row: dict) -> bool:
    return bool(WALL_TIMED & set(row["classes"]))


def campaign_tables(rows: list[dict]) -> list[str]:
    """The deterministic rows of the campaign (the wall-timed ones go to the machine part)."""
    intro = [
        "## Fault campaign",
        "",
        "`hil campaign --out DIR` (docs/faults.md): each row a fault script against",
        "`youbot-ptp` (v-ramp) or `heli-mission` (`square.fcl`); times after the onset,",
        "as seen on the bus (detection) and in the trajectory (safe state). The rows",
        f"of {', '.join(sorted(WALL_TIMED))} are timed by the wall clock and are in the last",
        "section.",
        "",
    ]
    return intro + campaign_table([r for r in rows if not _wall_timed(r)])


def _f(x: float, digits: int = 4) -> str:
    """A figure with ``digits`` significant digits (no exponent for these magnitudes)."""
    return f"{x:.{digits}g}"


def youbot_tables(s: dict) -> list[str]:
    """The youbot-ptp tables from its ``summary.json``."""
    lines = [
        "## youbot-ptp: firmware against the ideal replay of what was commanded",
        "",
        "`hil run youbot-ptp` (docs/youbot.md): all joints +90 deg, once per mode.",
        "Peak \\|measured - ideal\\| per joint and of the sum over the joints",
        "(`summary.json` `comparison.MODE`), the largest final error, and the",
        "tick by which every joint reported \"position reached\".",
        "",
        "| mode | J1 rad | J2 rad | J3 rad | J4 rad | J5 rad | peak of the sum rad | at s "
        "| max \\|final error\\| rad | all reached at tick |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for key, label in MODES:
        c = s["comparison"][key]
        peaks = [_f(c["peak_error_rad"][j], 3) for j in JOINTS]
        final = max(abs(v) for v in c["final_error_rad"].values())
        reached = max(int(t) for t in c["reached_tick"].values())
        lines.append(f"| {label} | {' | '.join(peaks)} | **{_f(c['peak_error_sum_rad'], 4)}** "
                     f"| {c['peak_error_sum_at_s']:.3f} | {_f(final, 2)} | {reached} |")
    lines += [
        "",
        "Peak motor speed per joint (rpm; AP 4 = 4000) and the bus (`summary.json`",
        "`runs.MODE`):",
        "",
        "| mode | J1 | J2 | J3 | J4 | J5 | bus load max | bus load mean | frames routed |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for key, label in MODES:
        r = s["runs"][key]
        rpm = " | ".join(str(v) for v in r["host"]["peak_motor_rpm"])
        p = r["plant"]
        lines.append(f"| {label} | {rpm} | {p['bus_load_max']:.3f} | {p['bus_load_mean']:.4f} "
                     f"| {p['frames_routed']} |")
    return lines + [""]


def heli_table(runs: list[tuple[Run, dict]]) -> list[str]:
    """The mission table from each run's ``summary.json``."""
    lines = [
        "## Helicopter missions",
        "",
        "`hil run heli-mission --mission FILE` (docs/helicopter.md; lockstep, seed 1).",
        "Deviation: body to the mission polyline while airborne; landing: downward",
        "speed just before the last touchdown and tilt at the end. Ended by: `job_done`",
        "(the host ended the run once every command was done and the vehicle had",
        "settled) or `limit` (the run's limit, `limit_s`, from the mission's legs or",
        "the scenario, cut it).",
        "",
        "| mission | outcome | points | max deviation m | mean deviation m | landing vz m/s "
        "| landing tilt deg | max tilt in flight deg | flight time s | sim time s "
        "| ended by | limit s |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for run, s in runs:
        vz = s.get("landing_vertical_speed_mps")
        tilt = s.get("landing_tilt_deg")
        lines.append(
            f"| {run.label} | {s['outcome']} | {s['points_reached']}/{s['points_total']} "
            f"| {s['max_deviation_m']:.1f} | {s['mean_deviation_m']:.2f} "
            f"| {'-' if vz is None else f'{vz:.2f}'} | {'-' if tilt is None else f'{tilt:.2f}'} "
            f"| {s['max_tilt_in_flight_deg']:.1f} | {s['flight_time_s']:.1f} "
            f"| {s['sim_time_s']:.1f} | {s['ended_by']} "
            f"| {s['limit_s']:g} ({s['limit_from']}) |")
    lines += ["", "Outcome reasons:", ""]
    lines += [f"* {run.label}: {s['outcome_reason']}" for run, s in runs]
    return lines + [""]


def machine_table(runs: list[tuple[Run, dict]], campaign: list[dict]) -> list[str]:
    """Sim and wall time of every run, and what machine measured them."""
    load = os.getloadavg()[0]
    lines = [
        MACHINE_HEADING,
        "",
        f"Measured {time.strftime('%Y-%m-%d')} on a machine with {os.cpu_count()} CPUs,",
        f"load average {load:.1f} at the end; a run's figure moves with the load.",
        "Wall time is the plant's tick loop (first TICK to STOP) of the firmware runs;",
        "with start-up adds process start and teardown of every run (youbot-ptp: also",
        "the two plant-only replays).",
        "",
        "| run | sim time s | wall time s | real-time factor | wall time with start-up s |",
        "| --- | --- | --- | --- | --- |",
    ]
    for run, s in runs:
        lines.append(f"| {run.label} | {s['sim_time_s']:.1f} | {s['wall_time_s']:.2f} "
                     f"| {s['real_time_factor']:.1f} | {s['wall_time_with_startup_s']:.2f} |")
    lines.append("")
    return lines + campaign_table([r for r in campaign if _wall_timed(r)],
                                  "Fault campaign rows timed by the wall clock (a kill or start "
                                  "lands one ~10 ms poll after its tick at the latest):")


def render(results: list[tuple[Run, dict]], campaign: list[dict]) -> str:
    """The whole of ``measured.md``."""
    by_name = {run.name: s for run, s in results}
    head = [
        "# Measured figures",
        "",
        "Written by `tools/gen_figures.py` from the runs it makes; do not edit by hand,",
        "run it again (`.venv/bin/python tools/gen_figures.py`; `--check` says whether",
        "this file and the pictures beside it are current). The docs quote these",
        "figures from here. Lockstep runs are deterministic: everything above the last",
        "section is the same on every machine and every run.",
        "",
        "| run | command |",
        "| --- | --- |",
    ]
    head += [f"| {run.label} | `hil run {' '.join(run.args)} --out DIR` |" for run, _ in results]
    head += ["| fault campaign | `hil campaign --out DIR` |", ""]
    missions = [(run, s) for run, s in results if run in MISSIONS]
    body = (youbot_tables(by_name[YOUBOT.name]) + heli_table(missions) + campaign_tables(campaign)
            + machine_table(results, campaign))
    return "\n".join(head + body).rstrip("\n") + "\n"


def deterministic_part(text: str) -> str:
    """``measured.md`` without the machine-dependent section (what ``--check`` compares)."""
    return text.split(MACHINE_HEADING, 1)[0]


def check(results: list[tuple[Run, dict]], campaign: list[dict], work: Path) -> int:
    """Compare the fresh runs with the committed files; print what differs.

    :return: 0 when current, 1 when stale.
    """
    stale = []
    old = MEASURED.read_text() if MEASURED.is_file() else ""
    new = render(results, campaign)
    if deterministic_part(old) != deterministic_part(new):
        stale.append(str(MEASURED.relative_to(REPO)))
        sys.stdout.writelines(difflib.unified_diff(
            deterministic_part(old).splitlines(True), deterministic_part(new).splitlines(True),
            "committed", "measured now"))
    for run, _ in results:
        for src, dst in run.pictures:
            committed = FIGURES / dst
            if not committed.is_file() or committed.read_bytes() != (work / run.name /
                                                                        src).read_bytes():
                stale.append(str(committed.relative_to(REPO)))
    if stale:
        print(f"gen_figures: stale: {', '.join(stale)}; run tools/gen_figures.py",
              file=sys.stderr)
        return 1
    print("gen_figures: docs/figures is current", file=sys.stderr)
    return 0


def write(results: list[tuple[Run, dict]], campaign: list[dict], work: Path) -> None:
    """Rewrite ``measured.md`` and copy the pictures."""
    FIGURES.mkdir(parents=True, exist_ok=True)
    MEASURED.write_text(render(results, campaign))
    for run, _ in results:
        for src, dst in run.pictures:
            shutil.copyfile(work / run.name / src, FIGURES / dst)
    print(f"gen_figures: wrote {MEASURED.relative_to(REPO)} and "
          f"{sum(len(r.pictures) for r, _ in results)} pictures", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    """Command line: see the module docstring."""
    ap = argparse.ArgumentParser(prog="gen_figures.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true",
                    help="do not write; exit 1 when docs/figures differs from fresh runs")
    ap.add_argument("--keep", type=Path, metavar="DIR",
                    help="keep the runs in DIR (default: a temporary folder)")
    args = ap.parse_args(argv)
    try:
        if not HIL.is_file():
            raise ConfigError(f"{HIL.relative_to(REPO)} missing: run `make build` first")
        with tempfile.TemporaryDirectory(prefix="gen_figures.") as tmp:
            work = args.keep or Path(tmp)
            if args.keep and args.keep.exists() and any(args.keep.iterdir()):
                raise ConfigError(f"--keep {work}: not empty")
            results = [(run, run_one(run, work)) for run in RUNS]
            campaign = run_campaign(work)
            if args.check:
                return check(results, campaign, work)
            write(results, campaign, work)
            return 0
    except HilError as exc:
        print(f"gen_figures: error: {exc}", file=sys.stderr)
        return exc.exit_code


if __name__ == "__main__":
    sys.exit(main())
