"""``hil run SCENARIO --out DIR [--transport T] [--set KEY=VALUE ...]``: run a
scenario (a name from ``examples/`` or a path); its ``kind`` picks the runner
(:mod:`hil_bridge.vehicles`), which may take more options of its own
(``hil run SCENARIO --help``). ``summary.json`` is written in DIR however the
run ends (``"interrupted": true`` after Ctrl-C, ``"error"`` after a failure);
``monitor.json`` says how to attach a tool while it runs (``hil attach``)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from hil_bridge import placement, vehicles
from hil_bridge import scenario as scenario_mod
from hil_bridge.errors import ConfigError, HilError
from hil_bridge.run import check_out, locked_out, partial_summary, write_summary
from hil_bridge.vehicles import RunOptions

#: the port of ``--view`` without a value (``hil view``'s default)
VIEW_PORT = 8765

_USAGE = "hil run [-h] SCENARIO --out DIR [options] [options of the scenario's kind]"


class _ParseError(Exception):
    """A parse error of the pre-parse (reported, once, by the full parse)."""


def common_parser(prog: str = "hil run SCENARIO", usage: str | None = None,
                  quiet_errors: bool = False, out_required: bool = True
                  ) -> argparse.ArgumentParser:
    """The options every kind takes (the one place they are described); the
    pre-parse (``quiet_errors``) only picks the overrides and requires nothing."""
    p = argparse.ArgumentParser(prog=prog, usage=usage, add_help=False)
    if quiet_errors:
        def error(msg: str) -> None:
            raise _ParseError(msg)

        p.error = error  # type: ignore[method-assign]
    p.add_argument("--out", type=Path, metavar="DIR", required=out_required,
                   help="output folder (required; created; one run at a time)")
    p.add_argument("--transport", choices=scenario_mod.TRANSPORTS,
                   help="the participants' ports: udp_multicast, socketcan or shm (shared "
                        "memory; the monitor stays on udp_multicast) (overrides bus.transport)")
    p.add_argument("--base", metavar="CHANNEL",
                   help="base channel of the run, e.g. udp_multicast:239.74.163.2?port=43120 "
                        "(default: a free one)")
    p.add_argument("--monitor", metavar="CHANNEL",
                   help="monitor channel instead of the base's channel 0 (e.g. socketcan:can0)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a scenario field, VALUE in TOML (duration_s=5, "
                        "host.options.vmax_rpm=1000); repeatable")
    p.add_argument("--cpu", type=int, metavar="N",
                   help="pin every process of the run to CPU N; -1 unpinned (lockstep "
                        "default: one CPU or unpinned, whichever a cached probe measured "
                        "faster; HIL_CPU_PLACEMENT=one-cpu|unpinned forces one)")
    p.add_argument("--realtime", action="store_true",
                   help="pace the run to the wall clock (time.mode = realtime)")
    p.add_argument("--view", type=int, nargs="?", const=VIEW_PORT, metavar="PORT",
                   help=f"serve the run's page live on 127.0.0.1:PORT while it runs (default "
                        f"{VIEW_PORT}; 0: a free one; hil view DIR after the run)")
    p.add_argument("--quiet", action="store_true",
                   help="no progress bar and no monitor line on stderr")
    p.add_argument("-h", "--help", action="store_true", help="show this help and exit")
    return p


def _epilog() -> str:
    """The common options' help (from :func:`common_parser`), for ``hil run --help``."""
    text = common_parser(usage=argparse.SUPPRESS).format_help().strip()
    return ("options after SCENARIO:" + text.partition(":")[2] + "\n\n"
            "plus the options of the scenario's kind: hil run SCENARIO --help")


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``hil run``."""
    p = sub.add_parser(
        "run", help="run a scenario (examples/NAME or a .toml path)",
        description=__doc__, epilog=_epilog(), usage=_USAGE,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario", metavar="SCENARIO",
                   help="a name from examples/ or a path to a .toml file")
    p.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    p.set_defaults(func=main)


def _wants_help(rest: list[str]) -> bool:
    return "-h" in rest or "--help" in rest


def parse(scenario: str, rest: list[str]) -> tuple[scenario_mod.Scenario, RunOptions, Any]:
    """Load the scenario and parse the options once: the common ones into
    :class:`RunOptions` (``--cpu`` resolved: the lockstep default, -1 unpinned),
    the kind's into its :attr:`~hil_bridge.vehicles.Kind.Options`. ``--help``
    prints the help and exits 0.

    :raises ConfigError: bad scenario or options (one line, exit 2).
    """
    try:
        pre_args, _ = common_parser(quiet_errors=True, out_required=False).parse_known_args(rest)
    except _ParseError:
        pre_args = None  # the full parse below reports it
    sets = list(pre_args.set) if pre_args else []
    if pre_args and pre_args.transport:
        sets.append(f'bus.transport="{pre_args.transport}"')
    if pre_args and pre_args.realtime:
        sets.append('time.mode="realtime"')
    try:
        scn = scenario_mod.load(scenario, sets)
    except ConfigError:
        if not _wants_help(rest):
            raise
        scn = scenario_mod.load(scenario)  # the help does not need the overrides
    kind = vehicles.get(scn.kind)
    full = common_parser(f"hil run {scenario}")
    # the kind's options under their own heading in --help (a group parses as the parser)
    kind.add_arguments(full.add_argument_group(  # type: ignore[arg-type]
        f"options of kind {scn.kind}"))
    if _wants_help(rest):
        full.print_help()
        raise SystemExit(0)
    args = _parse(full, rest)
    check_out(args.out)  # before anything runs (the placement probe included)
    # one CPU or unpinned: whichever a cached probe measured faster here (placement.py)
    where = placement.choose(args.cpu, realtime=scn.time_mode == "realtime",
                             transport=scn.transport)
    run = RunOptions(out=args.out, base=args.base, monitor=args.monitor, cpu=where.cpu,
                     quiet=args.quiet, placement=where, view_port=args.view)
    return scn, run, kind.options(args)


def _parse(p: argparse.ArgumentParser, rest: list[str]) -> argparse.Namespace:
    def error(msg: str) -> None:
        raise ConfigError(msg)

    p.error = error  # type: ignore[method-assign]
    return p.parse_args(rest)


def run_kind(scn: scenario_mod.Scenario, run: RunOptions, opts: Any) -> dict[str, Any]:
    """Run the scenario with ``run.out`` locked; ``summary.json`` is written however
    the run ends (what is known, when it did not finish)."""
    kind = vehicles.get(scn.kind)
    with locked_out(run.out):
        try:
            summary = kind.run(scn, run, opts)
        except (KeyboardInterrupt, HilError) as exc:
            part = partial_summary(scn, run.out, exc)
            if run.placement is not None:
                part["cpu_placement"] = run.placement.as_dict()
            write_summary(run.out, part)
            if isinstance(exc, KeyboardInterrupt):
                print(f"{scn.name}: interrupted at {part['sim_time_s']:.2f} s sim; what is "
                      f"known is in {run.out}/summary.json", file=sys.stderr)
            raise
        if run.placement is not None:
            summary["cpu_placement"] = run.placement.as_dict()
        # every run also leaves run.mcap (Foxglove, PlotJuggler; docs/view.md)
        from hil_bridge.view import mcap_log

        summary["mcap"] = [str(p) for p in mcap_log.write_all(run.out)]
        write_summary(run.out, summary)
    return summary


def main(args: argparse.Namespace) -> int:
    """Run the scenario; print where its results are."""
    scn, run, opts = parse(args.scenario, args.rest)
    srv = None
    if run.view_port is not None:
        from hil_bridge.view import server

        run.out.mkdir(parents=True, exist_ok=True)
        srv = server.serve_in_thread(run.out, run.view_port, live=True, kind=scn.kind)
        # on stderr like the monitor line: a tool (or a test) reads the address from it
        print(f"{scn.name}: live view at {server.url(srv)}", file=sys.stderr, flush=True)
    try:
        summary = run_kind(scn, run, opts)
    finally:
        if srv is not None:
            srv.shutdown()
            srv.server_close()
    rtf = summary.get("real_time_factor")
    print(f"{scn.name}: {summary.get('sim_time_s', 0):.3f} s sim in "
          f"{summary.get('wall_time_s', 0):.2f} s wall"
          + (f" ({rtf:.1f}x real time)" if rtf else "")
          + f"; results in {run.out}/ (summary.json)", file=sys.stdout)
    for line in vehicles.get(scn.kind).describe(summary):
        print(f"{scn.name}: {line}")
    return 0
