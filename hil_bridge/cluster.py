"""Runs on Dask: a :class:`distributed.Client` on an existing scheduler or an
embedded loopback-only ``LocalCluster``, one job per run, each run in a fresh
private namespace on its worker, its output folder shipped back as a tar.

A *job* is a JSON-able dict read by :mod:`hil_bridge.jobs` (``type`` = ``run``
or ``campaign_row``). On the worker, :func:`execute` starts
``tools/in_netns python -m hil_bridge.jobs`` with ``HIL_NETNS_FRESH=1``: a new
network namespace with only ``lo`` (plus a user namespace for an ordinary user,
and a pid namespace so that nothing of the run outlives it), even when the
worker itself already runs inside one. The run's channels (``bus.run_base``)
are its own in that namespace; its traffic never leaves the worker's machine.
Only Dask's own control traffic (pickled tasks, results) crosses machines.

Worker death vs a run's own failure (docs/sweeps.md): the scheduler's
``allowed-failures`` is 0 for the embedded cluster, so a run whose worker died
ends in ``KilledWorker`` at once; :func:`run_jobs` then submits it once more,
on another worker when there is one, and marks the row (``retried``). A second
death makes the row ``lost``. A scheduler that retries by itself
(``allowed-failures`` > 0) is read after each run (the task's ``suspicious``
count) so that such a row is marked too. A run that fails by itself is a result
(its outcome and error), never retried.
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import tarfile
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hil_bridge.errors import ConfigError, HilError, MissingDependencyError, RunError
from hil_bridge.netns import netns_argv

#: the output folder of a job inside its temporary folder on the worker
RUN_DIR = "run"
#: what :mod:`hil_bridge.jobs` writes beside it (the job's answer)
RESULT_FILE = "result.json"
#: the run's folder in the answer's paths (they are the same wherever the job ran)
RUN_MARK = "{run}"
#: Dask scheduler settings the embedded cluster runs with: a dead worker's run ends
#: in KilledWorker at once (we retry it, once, and mark it); one queued task per
#: one-thread worker, so that a crash charges no bystander (view_and_scale.md §4)
SCHEDULER_CONFIG = {"distributed.scheduler.allowed-failures": 0,
                    "distributed.scheduler.worker-saturation": 1.0}
#: a job that runs longer than this is killed (a hung run is a result, not a hang)
JOB_TIMEOUT_S = 1800.0
_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """The run's namespace dies with the worker (SIGKILL when its thread goes)."""
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise MissingDependencyError(
            "the Python package 'distributed' (Dask) is not installed: run tools/bootstrap.sh "
            "(it is pinned in requirements.lock)") from None
    return distributed


def _pack(d: Path) -> bytes:
    """``d`` as a gzip'd tar (names relative to it, sorted: the same bytes for the same
    files), for the trip back to the submitting machine."""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz", compresslevel=1) as tar:
        if d.is_dir():
            for p in sorted(d.rglob("*")):
                if p.is_file() and not p.is_symlink():
                    tar.add(p, arcname=str(p.relative_to(d)), recursive=False)
    return buf.getvalue()


def unpack(data: bytes, dest: Path) -> None:
    """Unpack a job's folder (from :func:`_pack`) into ``dest`` (created; replaced)."""
    if dest.exists():
        import shutil
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    with tarfile.open(fileobj=io.BytesIO(data), mode="r:gz") as tar:
        for m in tar.getmembers():  # only plain files below dest (the "data" filter's
            # rule; by hand: not every 3.11 has extractall(filter=))
            if not m.isfile() or m.name.startswith("/") or ".." in Path(m.name).parts:
                raise RunError(f"a job's folder holds {m.name!r}: not a plain file in it")
            f = tar.extractfile(m)
            assert f is not None
            q = dest / m.name
            q.parent.mkdir(parents=True, exist_ok=True)
            q.write_bytes(f.read())


def execute(job: dict[str, Any], cpu: int | None = None) -> dict[str, Any]:
    """Run one job on this machine in a fresh private namespace (the Dask task).

    :param job: the job (:mod:`hil_bridge.jobs`).
    :param cpu: the CPU the run is pinned to (None: the run's own choice).
    :returns: ``{"answer": what the job wrote (or None), "returncode", "stderr" (its
        tail), "tar": the output folder, "wall_s", "host", "worker"}``.
    """
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="hil-job-") as tmp:
        spec = {**job, "dir": tmp, "out": str(Path(tmp) / RUN_DIR)}
        if cpu is not None:
            spec["cpu"] = cpu
        env = {**os.environ, "HIL_NETNS_FRESH": "1"}
        argv = netns_argv([sys.executable, "-m", "hil_bridge.jobs"])
        try:
            r = subprocess.run(argv, input=json.dumps(spec), capture_output=True, text=True,
                               env=env, timeout=job.get("timeout_s", JOB_TIMEOUT_S),
                               preexec_fn=_die_with_parent)
            rc, err = r.returncode, r.stderr
        except subprocess.TimeoutExpired as exc:
            rc = -int(signal.SIGKILL)
            err = (exc.stderr or b"").decode(errors="replace") if isinstance(
                exc.stderr, bytes) else (exc.stderr or "")
            err += f"\njob killed after {exc.timeout:g} s"
        res = Path(tmp) / RESULT_FILE
        answer = json.loads(res.read_text()) if res.is_file() else None
        tar = _pack(Path(tmp) / RUN_DIR)
    return {"answer": answer, "returncode": rc, "stderr": err[-2000:], "tar": tar,
            "wall_s": time.perf_counter() - t0, "host": socket.gethostname(),
            "worker": _worker_address()}


def _worker_address() -> str | None:
    try:
        from distributed import get_worker
        return str(get_worker().address)
    except (ImportError, ValueError):
        return None


def _worker_cpu() -> int | None:
    """The CPU of this worker's runs: an embedded cluster's worker ``k`` pins its
    runs to the ``k``-th CPU it may use (two workers on two cores never share one);
    a worker of another kind leaves the choice to the run."""
    try:
        from distributed import get_worker
        name = get_worker().name
    except (ImportError, ValueError):
        return None
    if not isinstance(name, int):
        return None
    cpus = sorted(os.sched_getaffinity(0))
    return cpus[name % len(cpus)]


def execute_on_worker(job: dict[str, Any], pin: bool = True) -> dict[str, Any]:
    """:func:`execute` with this worker's CPU (:func:`_worker_cpu`) when ``pin``."""
    return execute(job, _worker_cpu() if pin else None)


def _suspicious(dask_scheduler: Any, keys: list[str]) -> dict[str, int]:
    """How often each task's worker died under it (runs on the scheduler)."""
    return {k: int(dask_scheduler.tasks[k].suspicious) for k in keys
            if k in dask_scheduler.tasks}


@contextlib.contextmanager
def client(scheduler: str | None = None, workers: int | None = None) -> Iterator[Any]:
    """A Dask client: on ``scheduler`` (``tcp://HOST:PORT``) or on an embedded
    ``LocalCluster`` bound to 127.0.0.1, no dashboard, ``workers`` one-thread worker
    processes (default: one per CPU this process may use).

    :raises ConfigError: no scheduler at that address, or ``workers`` < 1.
    """
    distributed = _distributed()
    import dask

    if workers is not None and workers < 1:
        raise ConfigError(f"--workers {workers}: want 1 or more")
    with dask.config.set(SCHEDULER_CONFIG):
        if scheduler:
            try:
                c = distributed.Client(scheduler, timeout=10, set_as_default=False)
            except (OSError, TimeoutError, ValueError) as exc:
                raise ConfigError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
            try:
                yield c
            finally:
                c.close()
            return
        n = workers or len(os.sched_getaffinity(0))
        cluster = distributed.LocalCluster(
            n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address=None, silence_logs=logging.ERROR, scheduler_port=0,
            worker_dashboard_address=None)
        try:
            with distributed.Client(cluster, set_as_default=False) as c:
                yield c
        finally:
            cluster.close()


@dataclass
class Done:
    """One job's end, as :func:`run_jobs` hands it over."""

    name: str
    result: dict[str, Any] | None     # execute()'s answer; None when lost
    attempts: int = 1
    retried: str | None = None         # why it ran again (a worker died), or None
    lost: str | None = None            # it never finished (its workers died), or None
    workers: list[str] = field(default_factory=list)


class _Bar:
    """A one-line progress bar on stderr (only on a terminal, or when forced)."""

    def __init__(self, total: int, what: str, show: bool) -> None:
        self.total, self.what, self.n, self.show = total, what, 0, show
        self.t0 = time.monotonic()
        self._draw()

    def _draw(self) -> None:
        if not self.show:
            return
        w = 30
        k = w * self.n // max(self.total, 1)
        el = time.monotonic() - self.t0
        sys.stderr.write(f"\r{self.what} [{'#' * k}{'.' * (w - k)}] {self.n}/{self.total} "
                         f"{el:.0f} s")
        sys.stderr.flush()

    def step(self) -> None:
        self.n += 1
        self._draw()

    def close(self) -> None:
        if self.show:
            sys.stderr.write("\n")


def run_jobs(c: Any, jobs: dict[str, dict[str, Any]],
             on_done: Callable[[Done], None] | None = None, *, progress: bool | None = None,
             what: str = "runs", pin: bool = True) -> dict[str, Done]:
    """Run ``jobs`` (name -> job) on the cluster of ``c``; a worker death retries a
    job once (on another worker when there is one) and marks it; a second makes it
    lost. ``on_done`` sees each job as it ends (in completion order); the answer is
    by name.

    :param progress: the progress bar (default: when stderr is a terminal).
    :param pin: pin an embedded worker's runs to its own CPU (:func:`_worker_cpu`).
    """
    distributed = _distributed()
    bar = _Bar(len(jobs), what, sys.stderr.isatty() if progress is None else progress)
    out: dict[str, Done] = {}
    key_of: dict[Any, tuple[str, int]] = {}
    ac = distributed.as_completed(loop=c.loop)
    # fed as threads free up, never more in flight than the cluster has threads: a
    # job waits here, not queued on a worker, so a worker's death charges only the
    # job it was running, whatever the scheduler's worker-saturation
    todo: list[tuple[str, int, str | None]] = [(n, 1, None) for n in jobs]
    busy = 0

    def feed() -> None:
        nonlocal busy
        info = c.scheduler_info(n_workers=-1)["workers"]
        room = max(1, sum(int(w.get("nthreads", 1)) for w in info.values())) - busy
        while todo and room > 0:
            name, attempt, avoid = todo.pop(0)
            kw: dict[str, Any] = {}
            others = [w for w in info if w != avoid]
            if avoid and others:
                kw = {"workers": others, "allow_other_workers": True}
            f = c.submit(execute_on_worker, jobs[name], pin, key=f"hil-{name}-try{attempt}",
                         pure=False, **kw)
            key_of[f.key] = (name, attempt)
            ac.add(f)
            busy += 1
            room -= 1

    feed()
    killed = distributed.KilledWorker
    try:
        for f in ac:
            name, attempt = key_of[f.key]
            busy -= 1
            if f.status == "finished":
                try:
                    sus = c.run_on_scheduler(_suspicious, [f.key]).get(f.key, 0)
                except Exception:  # noqa: BLE001 - a scheduler that refuses: no mark
                    sus = 0
                res = f.result()
                d = out.get(name) or Done(name, None)
                d.result, d.attempts = res, attempt + sus
                d.workers.append(str(res.get("worker")))
                if sus and not d.retried:
                    d.retried = (f"its worker died {sus} time(s); the scheduler ran it "
                                 f"again")
                out[name] = d
                f.release()
                bar.step()
                if on_done:
                    on_done(d)
                feed()
                continue
            exc = f.exception()
            f.release()
            if not isinstance(exc, killed):
                bar.close()
                raise RunError(f"run {name}: the cluster failed it: "
                               f"{type(exc).__name__}: {exc}")
            last = getattr(exc, "last_worker", None)
            last_addr = getattr(last, "address", None) or (str(last) if last else None)
            d = out.setdefault(name, Done(name, None))
            d.workers.append(str(last_addr))
            if attempt == 1:
                d.retried = f"worker {last_addr} died under it; retried once"
                todo.insert(0, (name, 2, last_addr))
                feed()
                continue
            d.attempts = attempt
            d.lost = f"its worker died on both attempts ({', '.join(d.workers)})"
            bar.step()
            if on_done:
                on_done(d)
            feed()
    finally:
        bar.close()
    return out


def workers_of(c: Any) -> int:
    """How many workers the cluster of ``c`` has now."""
    return len(c.scheduler_info(n_workers=-1)["workers"])


__all__ = ["client", "execute", "run_jobs", "unpack", "Done", "workers_of", "HilError"]
