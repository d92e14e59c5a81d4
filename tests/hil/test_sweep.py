"""``hil sweep`` on Dask (issue 13): the same table with 1 and 2 workers (the
per-run bus-log hashes equal), each run in its own namespace; a real ``dask
scheduler`` with two ``dask worker`` processes (loopback only), one killed
mid-sweep: every run accounted for, the killed one retried once and marked;
an ordinary user's sweep. The sweeps are small (``examples/sweeps/tiny.toml``:
four 0.5 s youbot-ptp runs)."""

from __future__ import annotations

import csv
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers import REPO, descendants

from hil_bridge import sweep

pytestmark = [pytest.mark.hil, pytest.mark.timeout(300)]

TINY = REPO / "examples" / "sweeps" / "tiny.toml"
DASK = Path(sys.executable).with_name("dask")


def _sweep(*args: str, env: dict[str, str] | None = None, timeout: float = 240
           ) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hil_bridge.cli", "sweep", *args],
                          capture_output=True, text=True, timeout=timeout, cwd=REPO,
                          env=env or dict(os.environ))


def _table(out: Path) -> list[dict[str, str]]:
    with (out / "results.csv").open() as f:
        return list(csv.DictReader(f))


def _netns_inode() -> int:
    return os.stat("/proc/self/ns/net").st_ino


def test_same_table_with_one_and_two_workers(tmp_path):
    outs = {}
    for n in (1, 2):
        out = tmp_path / f"w{n}"
        r = _sweep(str(TINY), "--out", str(out), "--workers", str(n), "--no-progress")
        assert r.returncode == 0, r.stdout + r.stderr
        outs[n] = out
    t1 = _table(outs[1])
    assert (outs[1] / "results.csv").read_bytes() == (outs[2] / "results.csv").read_bytes()
    names = [r.name for r in sweep.load(TINY).runs]
    assert [row["run"] for row in t1] == names
    assert all(row["outcome"] == "ok" and len(row["bus_sha256"]) == 64 for row in t1), t1
    assert len({row["bus_sha256"] for row in t1}) == len(t1)  # the axes change the runs
    for out in outs.values():
        for row in _table(out):  # the shipped folder is the run's: its hash is the table's
            assert sweep.bus_hash(out / "runs" / row["run"]) == row["bus_sha256"]
    used = {w for v in json.loads((outs[2] / "runs.json").read_text()).values()
            for w in v["workers"]}
    assert len(used) == 2, used
    # every run in namespaces of its own: not this one's network, and its own pid
    # namespace (hil is pid 1; inode numbers of ended namespaces are reused, so two
    # runs one after the other may show the same one)
    mons = [json.loads((outs[2] / "runs" / n / "monitor.json").read_text()) for n in names]
    assert _netns_inode() not in {m["netns_inode"] for m in mons}
    assert {m["hil_pid"] for m in mons} == {1}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listening_not_loopback(pids: set[int]) -> list[str]:
    """TCP sockets of ``pids`` listening on another address than 127.0.0.1."""
    inodes: set[str] = set()
    for pid in pids:
        try:
            for fd in os.listdir(f"/proc/{pid}/fd"):
                t = os.readlink(f"/proc/{pid}/fd/{fd}")
                if t.startswith("socket:["):
                    inodes.add(t[8:-1])
        except OSError:
            continue
    bad = []
    for tab in ("/proc/net/tcp", "/proc/net/tcp6"):
        for ln in Path(tab).read_text().splitlines()[1:]:
            f = ln.split()
            if f[3] == "0A" and f[9] in inodes and f[1].split(":")[0] not in (
                    "0100007F", "00000000000000000000000001000000"):
                bad.append(f[1])
    return bad


def test_embedded_cluster_listens_on_loopback_only():
    from hil_bridge import cluster

    with cluster.client(None, 1) as c:
        pids = {os.getpid(), *c.run(os.getpid).values()}  # the scheduler is in this one
        assert cluster.workers_of(c) == 1
        assert not _listening_not_loopback(pids)


def test_cluster_of_separate_processes_survives_a_killed_worker(tmp_path):
    """``dask scheduler`` + two ``dask worker`` (loopback, no dashboard); a worker is
    killed while it runs a job: the sweep ends, every run in the table, the killed
    one retried once and marked, on the other worker."""
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "0",
           "DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION": "1.0"}
    procs: list[subprocess.Popen] = []
    logs = tmp_path / "logs"
    logs.mkdir()

    def start(name: str, *argv: str) -> subprocess.Popen:
        p = subprocess.Popen([str(DASK), *argv], env=env, stdout=subprocess.DEVNULL,
                             stderr=open(logs / f"{name}.log", "w"), start_new_session=True)
        procs.append(p)
        return p

    try:
        # --no-dashboard still serves HTTP (/health) on :8787, all interfaces: hence
        # --dashboard-address on loopback too (docs/sweeps.md)
        loop = ["--host", "127.0.0.1", "--no-dashboard", "--dashboard-address", "127.0.0.1:0"]
        start("scheduler", "scheduler", "--port", str(port), *loop)
        workers = [start(f"worker{i}", "worker", addr, "--nthreads", "1", "--no-nanny",
                         "--name", f"w{i}", *loop) for i in range(2)]
        from distributed import Client
        with Client(addr, timeout=30, set_as_default=False) as c:
            c.wait_for_workers(2, timeout=60)
            addrs = {v["name"]: k for k, v in c.scheduler_info()["workers"].items()}
            assert not _listening_not_loopback({p.pid for p in procs})
            out = tmp_path / "out"
            sw = subprocess.Popen([sys.executable, "-m", "hil_bridge.cli", "sweep", str(TINY),
                                   "--out", str(out), "--scheduler", addr, "--no-progress"],
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                  cwd=REPO)
            victim = addrs["w0"]
            deadline = time.monotonic() + 120
            # a job's namespace (tools/in_netns: a child of the worker) is up: its run
            # has most of a second to go, so the kill lands in it
            while not descendants(workers[0].pid):
                assert sw.poll() is None and time.monotonic() < deadline, "w0 got no job"
                time.sleep(0.01)
            assert c.processing().get(victim)
            workers[0].send_signal(signal.SIGKILL)
            workers[0].wait()
        so, se = sw.communicate(timeout=240)
        assert sw.returncode == 0, so + se
        rows = _table(out)
        assert [r["run"] for r in rows] == [r.name for r in sweep.load(TINY).runs]
        assert all(r["outcome"] == "ok" for r in rows), rows
        retried = [r for r in rows if r["retried"]]
        assert len(retried) == 1 and victim in retried[0]["retried"], rows
        where = json.loads((out / "runs.json").read_text())[retried[0]["run"]]
        assert where["attempts"] == 2 and where["workers"][-1] == addrs["w1"], where
        # the retried run is the same run: its bus log as the 1-worker sweep's
        ref = tmp_path / "ref"
        r = _sweep(str(TINY), "--out", str(ref), "--workers", "1", "--no-progress",
                   "--runs", retried[0]["run"])
        assert r.returncode == 0, r.stderr
        assert _table(ref)[0]["bus_sha256"] == retried[0]["bus_sha256"]
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_sweep_as_ordinary_user(tmp_path):
    """The embedded cluster and each run's namespace as a non-root user (an
    unprivileged user + network namespace per run)."""
    import shutil
    import tempfile

    from test_nonroot import NOBODY, _as_user, _env, _python

    from hil_bridge import netns

    home = Path(tempfile.mkdtemp(prefix="hil-nonroot-sweep-"))
    try:
        if netns.is_root():
            os.chown(home, NOBODY, NOBODY)
        prefix = _as_user()
        py, env = _python(prefix, _env(home))
        out = home / "out"
        r = subprocess.run([*prefix, *py, "-m", "hil_bridge.cli", "sweep", str(TINY), "--out",
                            str(out), "--workers", "1", "--no-progress",
                            "--runs", ",".join(r.name for r in sweep.load(TINY).runs[:2])],
                           env=env, cwd=home, capture_output=True, text=True, timeout=240)
        assert r.returncode == 0, r.stdout + r.stderr
        rows = _table(out)
        assert len(rows) == 2 and all(x["outcome"] == "ok" for x in rows), rows
        mon = json.loads((out / "runs" / rows[0]["run"] / "monitor.json").read_text())
        assert mon["userns_inode"] != os.stat("/proc/self/ns/user").st_ino
        if netns.is_root():
            assert (out / "results.csv").stat().st_uid == NOBODY
    finally:
        shutil.rmtree(home, ignore_errors=True)


def test_campaign_rows_on_two_workers(tmp_path):
    """``hil campaign`` on the same engine: each row a job, its folder shipped back
    into ``--out/ROW``, the table in row order."""
    rows = ["command_loss_j2", "node_kill_j1"]  # in the file's order (the table's)
    out = tmp_path / "c"
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "campaign", "--out", str(out),
                        "--rows", ",".join(rows), "--workers", "2", "--no-progress"],
                       capture_output=True, text=True, timeout=240, cwd=REPO)
    assert r.returncode == 0, r.stdout + r.stderr
    res = json.loads((out / "campaign.json").read_text())
    assert [x["row"] for x in res] == rows and all(x["ok"] for x in res), res
    for row in rows:
        assert (out / row / "bus.log").is_file() and (out / row / "faults.flt").is_file()
