"""``hil bench heli | youbot | robot --callgrind`` without valgrind: the differencing of
a long and a short run per process, the grouping by role (several joints: the mean
per process), the report, the roles of a run's children."""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path
from typing import Any

import pytest

from hil_bridge import callgrind
from hil_bridge.errors import ConfigError, RunError
from hil_bridge.run import Child

#: Ir per process: start-up + per tick * ticks
START = {"plant": 5_000_000, "joint1": 300_000, "joint2": 310_000, "host": 40_000_000}
PER_TICK = {"plant": 100_000, "joint1": 14_000, "joint2": 15_000, "host": 50_000}
ROLES = {"plant": "plant", "joint1": "joint_ctrl", "joint2": "joint_ctrl", "host": "host"}


@pytest.fixture()
def fake_valgrind(monkeypatch: pytest.MonkeyPatch) -> None:
    @contextlib.contextmanager
    def under(cg_dir: Path, roles: dict[str, str]) -> Any:
        roles.update(ROLES)
        yield

    monkeypatch.setattr(callgrind, "under_callgrind", under)


def _run(duration_s: float, cg_dir: Path) -> dict[str, Any]:
    ticks = int(round(duration_s / 0.001))
    for name in ROLES:
        ir = START[name] + PER_TICK[name] * ticks
        (cg_dir / f"{name}.cg").write_text(f"events: Ir\nsummary: {ir}\n")
    return {"ticks": ticks, "outcome": "ok"}


def test_per_tick_is_the_difference_over_the_ticks_grouped_by_role(fake_valgrind, tmp_path):
    r = callgrind.measure(_run, 3.0, tmp_path / "keep", order=("plant", "joint_ctrl", "host"))
    assert (r["ticks"], r["ticks_short_run"]) == (3000, 1000)
    assert r["ir_per_tick"] == {"plant": 100_000, "joint_ctrl": 14_500, "host": 50_000}
    assert r["processes"] == {"plant": 1, "joint_ctrl": 2, "host": 1}
    assert r["ir_per_tick_total"] == 100_000 + 14_000 + 15_000 + 50_000
    assert r["ir_per_tick_by_process"]["joint2"] == 15_000
    assert (tmp_path / "keep" / "plant.cg").exists()  # the long run's files kept
    lines = callgrind.describe("t", r).splitlines()
    assert "3000 - 1000 ticks" in lines[0]
    assert [ln.rsplit(None, 1)[0].strip() for ln in lines[1:]] == [
        "plant", "joint_ctrl (x2, each)", "host", "total"]
    assert lines[-1].split()[-1] == "179,000"


def test_a_run_not_longer_than_the_short_one_is_an_error(fake_valgrind):
    with pytest.raises(RunError, match="not longer"):
        callgrind.measure(_run, 1.0, None)


def test_a_missing_count_names_the_process(tmp_path):
    with pytest.raises(RunError, match="no count for joint3"):
        callgrind.read_total(tmp_path / "joint3.cg")


def test_roles_of_a_runs_children(tmp_path):
    mk = lambda role, argv: Child("x", role, argv, tmp_path / "x.log")  # noqa: E731
    assert callgrind.role_of(mk("plant", ["/b/plant"])) == "plant"
    assert callgrind.role_of(mk("host", ["/usr/bin/python3", "-m", "x"])) == "host"
    assert callgrind.role_of(mk("node", ["/b/bin/joint_ctrl", "--bus", "x"])) == "joint_ctrl"


def test_keep_without_callgrind_is_a_config_error():
    with pytest.raises(ConfigError, match="--callgrind-keep needs --callgrind"):
        callgrind.check(argparse.Namespace(callgrind=False, callgrind_keep=Path("x")))
    callgrind.check(argparse.Namespace(callgrind=True, callgrind_keep=Path("x")))
