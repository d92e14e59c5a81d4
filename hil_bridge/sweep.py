"""Parameter sweeps (``hil sweep SWEEP.toml --out DIR``, docs/sweeps.md): a
scenario, axes over its fields, the kind's options and files, the runs as their
product (or a listed subset), each run a Dask job (:mod:`hil_bridge.cluster`),
one table of the results.

A sweep file::

    scenario = "heli-mission"          # a name from examples/ or a path
    sets = ["outputs.plots=false"]      # fixed --set overrides (optional)
    args = ["--no-plots"]               # fixed options of the kind (optional)
    faults = "examples/faults/x.toml"   # a fault script for every run (optional)
    figures = ["points_reached"]        # summary.json keys in the table (dotted)

    [axes]
    "nodes.fc.period_ticks" = [10, 20, 30]    # a scenario field (nodes.NAME. or nodes[i].)
    "time.tick_us" = { from = 1000, to = 3000, step = 1000 }   # a range, inclusive
    "--mission" = ["examples/square.fcl"]     # an option of the kind (a file: shipped)
    "--mission.p" = [1, 2, 4]                 # a transform of that option's file
    "--mission+--terrain" = [["examples/hop.fcl", "flat"], ["x.fcl", "slope"]]  # together

    [[run]]                              # optional: only these runs, not the product
    "time.tick_us" = 1000

Every run is built and checked (the scenario validated, the options parsed)
before anything starts: a bad file is one line ``FILE:LINE: field: problem``.
"""

from __future__ import annotations

import csv
import hashlib
import itertools
import json
import re
import textwrap
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_bridge import scenario as scenario_mod
from hil_bridge import vehicles
from hil_bridge.cluster import RUN_MARK
from hil_bridge.errors import ConfigError
from hil_bridge.paths import REPO

_TOP = {"scenario", "description", "sets", "args", "faults", "mode", "figures", "axes", "run",
        "plot"}
#: what a run's table shows of its summary when the sweep names no figures, per kind
DEFAULT_FIGURES: dict[str, list[str]] = {
    "heli": ["points_reached", "max_deviation_m", "flight_time_s", "landing_tilt_deg"],
    "youbot-ptp": ["peak_error_sum_by_mode.pid", "peak_error_sum_by_mode.vramp"],
}
#: the files whose bytes make a run's bus hash (sorted by path under the run)
BUS_LOG = "bus.log"
_NODE_RE = re.compile(r"^nodes(?:\[(\d+)\]|\.([A-Za-z0-9_-]+))\.(.+)$")


def _fcl_precision(text: str, value: Any, where: str) -> str:
    """Every FLY-TO-POINT of an FCL file with precision ``p = value`` (m)."""
    from hil_bridge.vehicles.heli.fcl import parse_fcl

    if isinstance(value, bool) or not isinstance(value, (int, float)) or value <= 0:
        raise ConfigError(f"{where}: want a precision in m > 0, got {value!r}")
    cmds = parse_fcl(text, where)
    return "\n".join(
        (c.text if c.kind != "FLY-TO-POINT" else
         type(c)(c.kind, c.x, c.y, c.z, c.v, float(value), c.line).text) for c in cmds) + "\n"


#: ``"--OPTION.NAME"`` axes: a transform of the file that option names (text, value)
TRANSFORMS: dict[str, Callable[[str, Any, str], str]] = {"p": _fcl_precision}


@dataclass
class Axis:
    """One axis: its key, its values and the line it is on."""

    key: str
    values: list[Any]
    line: int


@dataclass
class Run:
    """One run of a sweep: its name, its axis values and its job."""

    name: str
    values: dict[str, Any]
    job: dict[str, Any]


@dataclass
class Sweep:
    """A loaded sweep: every run built and checked."""

    path: Path
    scenario: str
    kind: str
    axes: list[Axis]
    runs: list[Run]
    figures: list[str]
    plots: list[dict[str, Any]] = field(default_factory=list)
    description: str = ""


def _lines(text: str) -> dict[str, int]:
    """Line of each ``key =`` (quoted or bare), first one wins; ``[[run]]`` heads as
    ``run[i]``."""
    out: dict[str, int] = {}
    runs = 0
    for n, ln in enumerate(text.splitlines(), 1):
        s = ln.strip()
        if s == "[[run]]":
            out.setdefault(f"run[{runs}]", n)
            runs += 1
            continue
        m = re.match(r'^(?:"([^"]+)"|([A-Za-z0-9_.\-\[\]]+))\s*=', s)
        if m:
            out.setdefault(m.group(1) or m.group(2), n)
        elif s.startswith("[") and not s.startswith("[["):
            out.setdefault(s.strip("[]").strip(), n)
    return out


def _values(key: str, v: Any, where: str) -> list[Any]:
    if isinstance(v, list):
        if not v:
            raise ConfigError(f"{where}: axes.{key}: an empty list")
        return list(v)
    if isinstance(v, dict):
        bad = set(v) - {"from", "to", "step"}
        if bad or "from" not in v or "to" not in v:
            raise ConfigError(f"{where}: axes.{key}: a range is {{ from = A, to = B, "
                              f"step = S }} (step optional, 1)")
        a, b, st = v["from"], v["to"], v.get("step", 1)
        nums = [x for x in (a, b, st) if isinstance(x, (int, float)) and not isinstance(x, bool)]
        if len(nums) != 3 or st <= 0 or b < a:
            raise ConfigError(f"{where}: axes.{key}: want numbers from <= to and step > 0")
        n = int(round((b - a) / st + 1e-9)) + 1
        return [a + i * st if all(isinstance(x, int) for x in (a, st))
                else round(a + i * st, 12) for i in range(n)]
    raise ConfigError(f"{where}: axes.{key}: want a list of values or a range table")


def _set_field(raw: dict[str, Any], key: str, value: Any, where: str) -> None:
    """Write ``value`` at the dotted ``key`` of the scenario's table (``nodes.NAME.`` or
    ``nodes[i].`` for a node)."""
    d: dict[str, Any] = raw
    m = _NODE_RE.match(key)
    if m:
        nodes = raw.get("nodes", [])
        if m.group(1) is not None:
            i = int(m.group(1))
            if i >= len(nodes):
                raise ConfigError(f"{where}: {key}: the scenario has {len(nodes)} node(s)")
            d = nodes[i]
        else:
            hit = [n for n in nodes if isinstance(n, dict) and n.get("name") == m.group(2)]
            if not hit:
                names = ", ".join(str(n.get("name")) for n in nodes if isinstance(n, dict))
                raise ConfigError(f"{where}: {key}: no node named {m.group(2)!r} "
                                  f"(nodes: {names or 'none named'})")
            d = hit[0]
        key = m.group(3)
    parts = key.split(".")
    for p in parts[:-1]:
        nxt = d.setdefault(p, {})
        if not isinstance(nxt, dict):
            raise ConfigError(f"{where}: {key}: {p!r} is not a table")
        d = nxt
    d[parts[-1]] = value


def _find(p: str, base: Path) -> Path | None:
    for root in (base, REPO):
        q = (root / p).resolve()
        if q.is_file():
            return q
    return None


def _rel(p: Path) -> str:
    """A path as the worker finds it: relative to the repository when inside it (the
    worker's checkout), else as it is."""
    return str(p.relative_to(REPO)) if p.is_relative_to(REPO) else str(p)


def _slug(v: Any) -> str:
    if isinstance(v, list):  # a zipped axis' value: one part when all say the same
        parts = list(dict.fromkeys(_slug(x) for x in v))
        return "+".join(parts)
    s = Path(v).stem if isinstance(v, str) and "/" in v else str(v)
    return re.sub(r"[^A-Za-z0-9.+-]+", "", s)[:16] or "x"


def _build(sw_path: Path, base: Path, spec: str, raw0: dict[str, Any], scn_path: Path,
           values: dict[str, Any], sets: list[str], args0: list[str], faults: str | None,
           mode: str, lines: dict[str, int], i: int, where_run: str) -> dict[str, Any]:
    """The job of one run (checked: the scenario validates, the options parse)."""
    def at(key: str) -> str:
        return f"{sw_path}:{lines.get(key, lines.get('axes', 0))}"

    raw = scenario_mod.apply_sets(raw0, sets)
    args = list(args0)
    flat: dict[str, Any] = {}
    for key, v in values.items():  # "A+B" = [a, b]: axes that move together
        if "+" in key:
            ks = key.split("+")
            if not isinstance(v, list) or len(v) != len(ks):
                raise ConfigError(f"{at(key)}: axes.{key}{where_run}: want a list of "
                                  f"{len(ks)} values (one per key), got {v!r}")
            flat.update(zip(ks, v, strict=True))
        else:
            flat[key] = v
    values = flat
    files: dict[str, str] = {}
    transforms: list[tuple[str, str, Any]] = []
    for key, v in values.items():
        if key.startswith("--"):
            opt, dot, tname = key.partition(".")
            if dot:
                if tname not in TRANSFORMS:
                    raise ConfigError(f"{at(key)}: axes.{key}: unknown transform {tname!r} "
                                      f"(one of {', '.join(TRANSFORMS)})")
                transforms.append((opt, tname, v))
                continue
            if v is True:
                args.append(opt)
            elif v is not False:
                args += [opt, str(v)]
        else:
            _set_field(raw, key, v, f"{at(key)}: axes")
    # files an option names travel with the job (a worker elsewhere has its own disk)
    for k, a in enumerate(list(args)):
        if k and args[k - 1].startswith("--") and not a.startswith("--") and (
                "/" in a or a.endswith((".fcl", ".toml", ".csv"))):
            f = _find(a, base)
            if f is None:
                raise ConfigError(f"{at(args[k - 1])}: {args[k - 1]} {a}: no such file")
            text = f.read_text()
            for opt, tname, v in transforms:
                if opt == args[k - 1]:
                    text = TRANSFORMS[tname](text, v, f"{at(opt + '.' + tname)}: axes."
                                             f"{opt}.{tname}")
            name = f"{args[k - 1][2:]}-{f.name}"
            files[name] = text
            args[k] = "{dir}/" + name
    for opt, tname, _ in transforms:
        if opt not in args:
            raise ConfigError(f"{at(opt + '.' + tname)}: axes.{opt}.{tname}: no {opt} FILE "
                              f"among the run's options")
    try:
        scn = scenario_mod.from_dict(raw, scn_path)
    except scenario_mod.FieldError as exc:
        cul = next((k for k in values if not k.startswith("--") and (
            k == exc.field or exc.field.startswith(k + ".") or k.startswith(exc.field + ".")
            or _NODE_RE.match(k))), None)
        raise ConfigError(f"{at(cul or 'scenario')}: {('axes.' + cul) if cul else 'scenario'}"
                          f"{where_run}: field '{exc.field}': {exc.problem}") from None
    kind = vehicles.get(scn.kind)
    from hil_bridge.commands.run import _parse, common_parser
    p = common_parser(f"hil run {scn.name}", out_required=False)
    kind.add_arguments(p.add_argument_group("kind"))  # type: ignore[arg-type]
    try:
        _parse(p, [a.replace("{dir}", str(base)) for a in args])
    except ConfigError as exc:
        cul = next((k for k in values if k.startswith("--") and k.split(".")[0] in str(exc)),
                   None)
        raise ConfigError(f"{at(cul or 'args')}: {('axes.' + cul) if cul else 'args'}"
                          f"{where_run}: {exc}") from None
    if faults:
        from hil_bridge.faults import load as load_faults
        f = _find(faults, base)
        if f is None:
            raise ConfigError(f"{at('faults')}: faults: no such file {faults}")
        load_faults(f)
        if args:
            raise ConfigError(f"{at('args')}: args: a fault run takes no options of the kind "
                              f"(its values go in sets or axes of scenario fields)")
    job: dict[str, Any] = {"type": "run", "scenario": _rel(scn_path), "raw": raw,
                           "args": args, "files": files, "mode": mode}
    if faults:
        job["faults"] = _rel(_find(faults, base))  # type: ignore[arg-type]
    return job


def load(path: Path) -> Sweep:
    """Read and check a sweep file; every run is built before anything starts.

    :raises ConfigError: ``FILE:LINE: field: problem`` (one line).
    """
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"line (\d+)", str(exc))
        line = m.group(1) if m else len(text.splitlines())  # "at end of document"
        raise ConfigError(f"{path}:{line}: not valid TOML: {exc}") from None
    lines = _lines(text)
    base = path.parent.resolve()

    def at(key: str) -> str:
        return f"{path}:{lines.get(key, 0)}"

    for k in doc:
        if k not in _TOP:
            raise ConfigError(f"{at(k)}: {k}: unknown field (known: {', '.join(sorted(_TOP))})")
    spec = doc.get("scenario")
    if not isinstance(spec, str):
        raise ConfigError(f"{at('scenario')}: scenario: required (a name from examples/ or "
                          f"a path)")
    for k, typ in (("sets", list), ("args", list), ("figures", list), ("axes", dict),
                   ("run", list), ("plot", (dict, list)), ("faults", str), ("mode", str),
                   ("description", str)):
        if k in doc and not isinstance(doc[k], typ):
            what = " or ".join(t.__name__ for t in typ) if isinstance(typ, tuple) \
                else typ.__name__
            raise ConfigError(f"{at(k)}: {k}: want a {what}")
    for k in ("sets", "args", "figures"):
        if not all(isinstance(x, str) for x in doc.get(k, [])):
            raise ConfigError(f"{at(k)}: {k}: want a list of strings")
    found = _find(spec, base) if spec.endswith(".toml") else None
    try:
        scn_path = found or scenario_mod.resolve(spec)
        raw0 = tomllib.loads(scn_path.read_text())
    except (ConfigError, OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{at('scenario')}: scenario: {exc}") from None
    axes = [Axis(k, _values(k, v, at(k)), lines.get(k, 0))
            for k, v in doc.get("axes", {}).items()]
    names = [a.key for a in axes]
    if doc.get("run"):
        combos = []
        for i, r in enumerate(doc["run"]):
            if not isinstance(r, dict) or set(r) - set(names) or not r:
                raise ConfigError(f"{at(f'run[{i}]')}: run[{i}]: names only axes "
                                  f"({', '.join(names) or 'none defined'}) (default: their "
                                  f"first value)")
            combos.append({a.key: r.get(a.key, a.values[0]) for a in axes})
    else:
        combos = [dict(zip(names, vs, strict=True))
                  for vs in itertools.product(*(a.values for a in axes))]
    runs = []
    width = max(3, len(str(len(combos) - 1)))
    for i, vals in enumerate(combos):
        name = f"{i:0{width}d}" + ("-" + "_".join(_slug(v) for v in vals.values())
                                   if vals else "")
        job = _build(path, base, spec, raw0, scn_path, vals, list(doc.get("sets", [])),
                     list(doc.get("args", [])), doc.get("faults"), doc.get("mode", ""),
                     lines, i, f" (run {name})")
        runs.append(Run(name[:64], vals, job))
    kind = str(raw0.get("kind", "basic"))
    figures = list(doc.get("figures", DEFAULT_FIGURES.get(kind, ["sim_time_s"])))
    plots = doc.get("plot", [])
    plots = [plots] if isinstance(plots, dict) else plots
    for i, pl in enumerate(plots):
        for k in ("x", "y"):
            if not isinstance(pl, dict) or pl.get(k) not in names:
                raise ConfigError(f"{at('plot')}: plot[{i}].{k}: want one of the axes "
                                  f"({', '.join(names)})")
        if pl.get("value", "outcome") not in ("outcome", *figures):
            raise ConfigError(f"{at('plot')}: plot[{i}].value: want outcome or a figure "
                              f"({', '.join(figures)})")
    return Sweep(path, spec, kind, axes, runs, figures, plots, str(doc.get("description", "")))


# --------------------------------------------------------------------------- results


def bus_hash(run_dir: Path) -> str | None:
    """sha256 over every ``bus.log`` under a run's folder (path and bytes, sorted)."""
    logs = sorted(run_dir.rglob(BUS_LOG))
    if not logs:
        return None
    h = hashlib.sha256()
    for p in logs:
        h.update(str(p.relative_to(run_dir)).encode() + b"\0" + p.read_bytes())
    return h.hexdigest()


def _dig(d: Any, key: str) -> Any:
    for k in key.split("."):
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


def row_of(sw: Sweep, run: Run, answer: dict[str, Any] | None, run_dir: Path,
           retried: str | None, lost: str | None, job_error: str | None) -> dict[str, Any]:
    """A run's row of the table: its axes, outcome, figures, bus hash and marks."""
    summ = (answer or {}).get("summary") or {}
    err = (answer or {}).get("error") or job_error
    if lost:
        outcome = "lost"
    elif err:
        outcome = "error"
    else:
        outcome = str(summ.get("outcome") or "ok")
    row: dict[str, Any] = {"run": run.name, **run.values, "outcome": outcome}
    for f in sw.figures:
        v = _dig(summ, f)
        row[f] = round(v, 6) if isinstance(v, float) else v
    row["bus_sha256"] = bus_hash(run_dir) if not lost else None
    why = (err or lost or "").replace(RUN_MARK, f"runs/{run.name}")
    row["error"] = why.splitlines()[0][:200] if why else None
    row["retried"] = retried
    return row


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, dict)):
        return json.dumps(v, sort_keys=True)
    return str(v)


def write_tables(sw: Sweep, rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """``results.csv`` and ``results.md`` (rows by run name: the same for any worker
    count)."""
    rows = sorted(rows, key=lambda r: r["run"])
    cols = ["run", *(a.key for a in sw.axes), "outcome", *sw.figures, "bus_sha256", "error",
            "retried"]
    cp = out / "results.csv"
    with cp.open("w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(cols)
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in cols])
    md = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        cells = [_cell(r.get(c)) for c in cols]
        cells[cols.index("bus_sha256")] = cells[cols.index("bus_sha256")][:12]
        md.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
    counts: dict[str, int] = {}
    for r in rows:
        counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
    mp = out / "results.md"
    mp.write_text(f"# Sweep {sw.path.name}\n\n{sw.description}\n\n" + "\n".join(md) + "\n\n"
                  + "Outcomes: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
                  + "\n")
    return [cp, mp]


def _number(v: Any) -> bool:
    if isinstance(v, bool) or v is None or v == "":
        return False
    try:
        float(v)
    except (TypeError, ValueError):
        return False
    return True


def read_table(out: Path) -> list[dict[str, Any]]:
    """The rows of ``out/results.csv`` (as text), e.g. to draw the plots again."""
    with (out / "results.csv").open() as f:
        return list(csv.DictReader(f))


def heatmaps(sw: Sweep, rows: list[dict[str, Any]], out: Path) -> list[Path]:
    """Each ``[[plot]]`` of the sweep as ``out/FILE`` (default ``heatmap.png``,
    ``heatmap-2.png``, ...): see :func:`heatmap`."""
    paths = []
    for i, pl in enumerate(sw.plots):
        p = out / pl.get("file", "heatmap.png" if i == 0 else f"heatmap-{i + 1}.png")
        paths.append(heatmap(sw, pl, rows, p))
    return paths


def heatmap(sw: Sweep, plot: dict[str, Any], rows: list[dict[str, Any]], path: Path) -> Path:
    """One plot (x, y: axes; value: a figure or ``outcome``; good: the outcome that
    counts as a pass) as a heat map: a numeric value's worst (max) over the other
    axes, or for the outcome the share of ``good`` runs, with the most frequent other
    outcome written in the cell."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    x, y = plot["x"], plot["y"]
    value = plot.get("value", "outcome")
    good = plot.get("good", "success")
    xs = next(a.values for a in sw.axes if a.key == x)
    ys = next(a.values for a in sw.axes if a.key == y)
    grid = np.full((len(ys), len(xs)), np.nan)
    notes = [["" for _ in xs] for _ in ys]
    for j, yv in enumerate(ys):
        for i, xv in enumerate(xs):
            # by their table cells: rows read back from results.csv are text
            cell = [r for r in rows if _cell(r.get(x)) == _cell(xv)
                    and _cell(r.get(y)) == _cell(yv)]
            if not cell:
                continue
            if value == "outcome":
                grid[j, i] = sum(r["outcome"] == good for r in cell) / len(cell)
                bad: dict[str, int] = {}
                for r in cell:
                    if r["outcome"] != good:
                        bad[r["outcome"]] = bad.get(r["outcome"], 0) + 1
                top = max(bad.items(), key=lambda kv: (kv[1], kv[0]))[0] if bad else ""
                notes[j][i] = f"{grid[j, i]:.0%}" + (
                    "\n" + textwrap.fill(top.replace("_", " "), 14) if top else "")
            else:
                vals = [float(r[value]) for r in cell if _number(r.get(value))]
                if vals:
                    grid[j, i] = max(vals)
                    notes[j][i] = f"{grid[j, i]:.3g}"
    fig, ax = plt.subplots(figsize=(1.6 + 1.3 * len(xs), 1.2 + 0.8 * len(ys)))
    cmap = "RdYlGn" if value == "outcome" else "viridis_r"
    im = ax.imshow(grid, cmap=cmap, aspect="auto", vmin=0 if value == "outcome" else None,
                   vmax=1 if value == "outcome" else None, origin="lower")
    ax.set_xticks(range(len(xs)), [_slug(v) for v in xs])
    ax.set_yticks(range(len(ys)), [_slug(v) for v in ys])
    ax.set_xlabel(x)
    ax.set_ylabel(y)
    for j in range(len(ys)):
        for i in range(len(xs)):
            ax.text(i, j, notes[j][i], ha="center", va="center", fontsize=6.5)
    fig.colorbar(im, ax=ax, label=f"share {good}" if value == "outcome" else f"max {value}")
    ax.set_title(plot.get("title", f"{sw.path.stem}: {value}"), fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def run_sweep(sw: Sweep, out: Path, *, scheduler: str | None = None,
              workers: int | None = None, only: list[str] | None = None,
              progress: bool | None = None) -> list[dict[str, Any]]:
    """Run the sweep's runs on the cluster; each run's folder lands in
    ``out/runs/NAME/``; writes results.csv, results.md, runs.json (who ran what,
    how long) and the heat map; returns the rows (by run name)."""
    from hil_bridge import cluster

    runs = {r.name: r for r in sw.runs if not only or r.name in only}
    (out / "runs").mkdir(parents=True, exist_ok=True)
    rows: dict[str, dict[str, Any]] = {}
    where: dict[str, dict[str, Any]] = {}

    def done(d: cluster.Done) -> None:
        run = runs[d.name]
        rd = out / "runs" / d.name
        res = d.result or {}
        if d.result is not None:
            cluster.unpack(res["tar"], rd)
        job_err = None
        if d.result is not None and res.get("answer") is None:
            job_err = (f"the job failed (exit {res.get('returncode')}): "
                       + (res.get("stderr") or "").strip().splitlines()[-1:][0]
                       if (res.get("stderr") or "").strip() else
                       f"the job failed (exit {res.get('returncode')})")
        rows[d.name] = row_of(sw, run, res.get("answer"), rd, d.retried, d.lost, job_err)
        where[d.name] = {"workers": d.workers, "attempts": d.attempts, "host": res.get("host"),
                         "wall_s": res.get("wall_s")}

    with cluster.client(scheduler, workers) as c:
        cluster.run_jobs(c, {n: r.job for n, r in runs.items()}, done, progress=progress,
                         what=sw.path.stem)
    out_rows = [rows[n] for n in sorted(rows)]
    write_tables(sw, out_rows, out)
    (out / "runs.json").write_text(json.dumps({n: where[n] for n in sorted(where)}, indent=1)
                                   + "\n")
    heatmaps(sw, out_rows, out)
    return out_rows


__all__ = ["run_sweep", "Sweep", "Run", "Axis", "load", "row_of", "write_tables", "heatmaps",
           "bus_hash", "TRANSFORMS", "DEFAULT_FIGURES"]
