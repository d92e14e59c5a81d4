"""``run.mcap`` and the run's page, on real runs (youbot-ptp, a helicopter mission).

The MCAP file is read by two independent readers: the ``mcap`` Python package
and Foxglove's TypeScript reader ``@mcap/core`` under Node
(``tests/tools/mcap_reader``, the reader Foxglove's app is built on); every
message is checked against its channel's JSON schema. The page is opened in
real headless Chromium (Debian's ``chromium``, WebGL by SwiftShader) over the
DevTools protocol: the scene and the plots rendered, the numbers in the DOM are
the run's, the slider moves the arm, a live run's page follows the run.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers import REPO, hil_env, hil_run

from hil_bridge import recorder
from hil_bridge.view import server
from hil_bridge.view.browser import Chromium

pytestmark = pytest.mark.hil

NODE_CHECK = REPO / "tests" / "tools" / "mcap_reader" / "check.cjs"


@pytest.fixture(scope="module")
def runs(build_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A full youbot-ptp run and the square mission (each writes its run.mcap)."""
    base = tmp_path_factory.mktemp("view")
    out = {"ptp": base / "ptp", "heli": base / "heli"}
    r = hil_run(build_dir, "youbot-ptp", "--out", str(out["ptp"]), "--quiet")
    assert r.returncode == 0, r.stderr
    r = hil_run(build_dir, "heli-mission", "--mission", "examples/square.fcl",
                "--out", str(out["heli"]), "--quiet")
    assert r.returncode == 0, r.stderr
    return out


# ------------------------------------------------------------------ MCAP


def _validate(schema: dict[str, Any], v: Any, where: str) -> None:
    """The jsonschema subset the schemas use: type, properties, required, items."""
    t = schema.get("type")
    ok = {"object": isinstance(v, dict), "array": isinstance(v, list),
          "string": isinstance(v, str), "boolean": isinstance(v, bool),
          "integer": isinstance(v, int) and not isinstance(v, bool),
          "number": (isinstance(v, (int, float)) and not isinstance(v, bool)) or v is None,
          None: True}[t]
    assert ok, f"{where}: {v!r} is not {t}"
    if t == "object":
        for k in schema.get("required", []):
            assert k in v, f"{where}: no field {k}"
        for k, sub in schema.get("properties", {}).items():
            if k in v:
                _validate(sub, v[k], f"{where}.{k}")
        extra = set(v) - set(schema.get("properties", {}))
        assert not extra, f"{where}: fields not in the schema: {sorted(extra)}"
    if t == "array":
        for i, x in enumerate(v[:50]):
            _validate(schema.get("items", {}), x, f"{where}[{i}]")


def _read(path: Path) -> dict[str, Any]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        r = make_reader(f, validate_crcs=True)
        summ = r.get_summary()
        topics = {c.topic: c for c in summ.channels.values()}
        msgs: dict[str, list[tuple[int, int, Any]]] = {t: [] for t in topics}
        for schema, ch, m in r.iter_messages(log_time_order=True):
            assert schema is not None and schema.encoding == "jsonschema", ch.topic
            assert ch.message_encoding == "json"
            body = json.loads(m.data)
            _validate(json.loads(schema.data), body, ch.topic)
            msgs[ch.topic].append((m.log_time, m.publish_time, body))
        return {"summary": summ, "topics": topics, "msgs": msgs,
                "schemas": {c.topic: summ.schemas[c.schema_id].name for c in topics.values()}}


@pytest.mark.parametrize("which", ["ptp/pid", "ptp/ref_vramp", "heli"])
def test_mcap_is_valid_and_complete(runs: dict[str, Path], which: str) -> None:
    """Every channel has a schema every message meets; the frames, the plant's rows,
    the scene and the events are all there, in sim time."""
    key, _, sub = which.partition("/")
    d = runs[key] / sub if sub else runs[key]
    got = _read(d / "run.mcap")
    frames = recorder.read_frames(d / "bus.log")
    traj = recorder.read_trajectory(d / "trajectory.csv")
    msgs = got["msgs"]
    assert got["schemas"]["/scene"] == "foxglove.SceneUpdate"
    assert got["schemas"]["/tf"] == "foxglove.FrameTransforms"
    assert got["schemas"]["/events"] == "foxglove.Log"
    # raw frames: every one of the bus log, bytes as numbers, at its sim time
    raw = msgs.get("/can/monitor/frames", [])
    assert len(raw) == len(frames)
    for (lt, pt, body), f in zip(raw, frames, strict=True):
        assert lt == pt == f.t_us * 1000
        assert body["id"] == f.id and bytes(body["data"]) == f.data and body["port"] == f.port
    # decoded: one channel per DBC message, together one message per frame
    dec = {t: m for t, m in msgs.items() if t.startswith("/can/decoded/")}
    assert sum(len(m) for m in dec.values()) == len(frames)
    for t in dec:
        meta = got["topics"][t].metadata
        assert all(k.startswith("unit.") for k in meta), meta
    # the plant: every trajectory row, times equal
    state = msgs["/plant/state"]
    assert len(state) == len(traj["t_s"])
    assert [s[0] for s in state] == [round(t * 1e9) for t in traj["t_s"]]
    # scene: each body's frame has a transform at the scene's timestamp
    (t_scene, _, upd), = msgs["/scene"]
    framed = {e["frame_id"] for e in upd["entities"] if e["frame_locked"]}
    first_tf = {x["child_frame_id"] for x in msgs["/tf"][0][2]["transforms"]}
    assert framed and framed <= first_tf and msgs["/tf"][0][0] == t_scene
    summ = got["summary"].statistics
    assert summ.message_end_time <= round(float(traj["t_s"][-1]) * 1e9) + 10**9
    if key == "heli":
        texts = [m[2]["message"] for m in msgs["/events"]]
        assert "mode takeoff" in texts and any(t.endswith("done") for t in texts)
        ids = {e["id"] for e in upd["entities"]}
        assert {"body", "main_rotor", "tail_rotor", "mission_line", "point1", "point5"} <= ids
        assert "HEARTBEAT_FLIGHT" in {t.rsplit("/", 1)[1] for t in dec}
        st = msgs["/can/decoded/FC_STATUS"][0][2]
        assert set(st) > {"timestamp", "port"}
    elif sub == "pid":
        assert {e["id"] for e in upd["entities"]} >= {f"link{i}" for i in range(1, 6)}
        texts = [m[2]["message"] for m in msgs["/events"]]
        assert texts[0] == "move command sent" and texts[-1] == "job done"
    else:  # a replay: no bus
        assert not raw and not dec


def test_mcap_second_reader(runs: dict[str, Path]) -> None:
    """Foxglove's own reader (@mcap/core, indexed and streamed, CRCs checked) reads
    every file with the same channels, schemas and counts as the Python reader."""
    node = shutil.which("node")
    assert node, "node not installed (Debian package nodejs; tools/bootstrap.sh installs it)"
    for d in (runs["ptp"] / "pid", runs["heli"]):
        r = subprocess.run([node, str(NODE_CHECK), str(d / "run.mcap")], capture_output=True,
                           text=True, timeout=120, check=False)
        assert r.returncode == 0, r.stderr
        js = json.loads(r.stdout)
        py = _read(d / "run.mcap")
        assert js["errors"] == []
        assert {t: c["schema"] for t, c in js["channels"].items()} == py["schemas"]
        assert js["counts"] == {t: len(m) for t, m in py["msgs"].items()}
        assert js["streamed"] == sum(js["counts"].values())
        st = py["summary"].statistics
        assert (js["start"], js["end"]) == (st.message_start_time, st.message_end_time)


# ------------------------------------------------------------------ the page


@pytest.fixture(scope="module")
def chromium() -> Any:
    with Chromium() as c:
        yield c


def _open(c: Chromium, d: Path) -> Any:
    srv = server.serve_in_thread(d, 0, live=False)
    c.goto(server.url(srv))
    c.wait("document.body.dataset.ready || document.body.dataset.error")
    assert c.eval("document.body.dataset.error || ''") == ""
    return srv


def _colours(png: Path, box: tuple[int, int, int, int] | None = None) -> int:
    from PIL import Image

    im = Image.open(png).convert("RGB")
    if box:
        im = im.crop(box)
    return len(im.getcolors(1 << 20) or [])


def _scene_box(c: Chromium) -> tuple[int, int, int, int]:
    r = c.eval("(() => { const b = document.querySelector('#scene canvas')"
               ".getBoundingClientRect(); return [b.left, b.top, b.right, b.bottom]; })()")
    return tuple(int(v) for v in r)


def test_page_youbot(runs: dict[str, Path], chromium: Chromium, tmp_path: Path) -> None:
    """The arm, five plots, the trace and the events render; the numbers are the run's;
    moving the slider moves the arm."""
    c = chromium
    d = runs["ptp"]
    srv = _open(c, d)
    try:
        assert c.eval("[...document.querySelectorAll('#run option')].map(o => o.value)") == [
            "pid", "vramp", "ref_pid", "ref_vramp"]
        assert c.eval("document.querySelectorAll('#scene canvas').length") == 1
        titles = c.eval("[...document.querySelectorAll('.plot')].map(p => p.dataset.title)")
        assert titles == ["joint angle", "joint angle: reference (ideal replay)", "joint rate",
                          "winding current", "bus load"]
        assert c.eval("document.querySelectorAll('.uplot canvas').length") >= 5
        host = json.loads((d / "pid" / "host_result.json").read_text())
        events = c.eval("[...document.querySelectorAll('#event-list li')].map(l => l.textContent)")
        assert events[0] == "0.250 s move command sent" and events[-1].endswith("job done")
        assert len(events) == 2 + len(host["reached_tick"])
        traj = recorder.read_trajectory(d / "pid" / "trajectory.csv")
        n = c.eval("hilView.run.t.length")
        # start: the slider at 0
        c.eval("(() => { const s = document.getElementById('slider'); s.value = '0';"
               " s.dispatchEvent(new Event('input')); })()")
        p0 = c.eval("hilView.bodyPosition('gripper')")
        q1_0 = float(c.eval("document.querySelector('#readouts [data-key=q1]').dataset.value"))
        shot0 = c.screenshot(tmp_path / "start.png")
        # the end
        c.eval(f"(() => {{ const s = document.getElementById('slider'); s.value = '{n - 1}';"
               " s.dispatchEvent(new Event('input')); })()")
        p1 = c.eval("hilView.bodyPosition('gripper')")
        q = [float(c.eval(f"document.querySelector('#readouts [data-key=q{j}]').dataset.value"))
             for j in range(1, 6)]
        shot1 = c.screenshot(tmp_path / "end.png")
        assert q1_0 == pytest.approx(traj["q1_rad"][0], abs=1e-6)
        assert q == pytest.approx([traj[f"q{j}_rad"][-1] for j in range(1, 6)], abs=1e-6)
        assert np.linalg.norm(np.subtract(p1, p0)) > 0.1  # the arm moved (m)
        assert c.eval("document.getElementById('time').textContent") == (
            f"t = {traj['t_s'][-1]:.3f} s")
        rows = c.eval("document.querySelectorAll('#trace tbody tr').length")
        assert rows == 300  # the last TRACE_ROWS frames up to the end
        c.eval("(() => { const f = document.getElementById('filter'); f.value = 'TMCL_REPLY_J3';"
               " f.dispatchEvent(new Event('input')); })()")
        names = c.eval("[...document.querySelectorAll('#trace tbody tr')]"
                       ".map(r => r.children[3].textContent)")
        frames = recorder.read_frames(d / "pid" / "bus.log")
        assert names == ["TMCL_REPLY_J3"] * sum(f.id == 0x43 for f in frames)
        # pictures: not blank, and the scene changed with the slider
        box = _scene_box(c)
        assert _colours(shot1) > 200 and _colours(shot1, box) > 50
        from PIL import Image, ImageChops

        diff = ImageChops.difference(Image.open(shot0).convert("RGB").crop(box),
                                     Image.open(shot1).convert("RGB").crop(box))
        assert diff.getbbox() is not None
        # a chosen DBC signal gets its own plot, one point per frame of its message
        c.eval("(() => { const s = document.getElementById('add-signal');"
               " s.value = 'PD_OUT_A_J1.actual_pos_ticks'; s.dispatchEvent(new Event('change'));"
               " })()")
        assert c.eval("document.querySelector('.plot:last-child').dataset.title") == (
            "PD_OUT_A_J1.actual_pos_ticks")
        assert c.eval("hilView.plots[hilView.plots.length - 1].data[0].length") == sum(
            f.id == 0x181 for f in frames)
        assert c.eval("hilView.run.name") == "pid"
        assert not [m for m in c.console if "exception" in m]
    finally:
        srv.shutdown()
        srv.server_close()


def test_page_heli(runs: dict[str, Path], chromium: Chromium, tmp_path: Path) -> None:
    """The helicopter with its mission boxes and lines, its plots and events."""
    c = chromium
    srv = _open(c, runs["heli"])
    try:
        names = set(c.eval("hilView.run.statics.map(s => s.id)"))
        assert {f"point{i}" for i in range(1, 6)} | {"mission_line", "track"} <= names
        assert set(c.eval("Object.keys(hilView.meshes)")) >= {"body", "main_rotor", "tail_rotor"}
        titles = c.eval("[...document.querySelectorAll('.plot')].map(p => p.dataset.title)")
        assert "deviation from the mission line" in titles and "bus load" in titles
        summary = json.loads((runs["heli"] / "summary.json").read_text())
        dev = c.eval("Math.max(...hilView.run.plots.find(p => p.title.startsWith('deviation'))"
                     ".series.deviation)")
        assert dev == pytest.approx(summary["max_deviation_m"], rel=0.05, abs=0.05)
        n = c.eval("hilView.run.t.length")
        c.eval(f"hilView.setTime({n // 3})")
        z = float(c.eval("document.querySelector('#readouts [data-key=z]').dataset.value"))
        assert z > 2.0  # in flight a third of the way in
        events = c.eval("[...document.querySelectorAll('#event-list li')].map(l => l.textContent)")
        assert any("mode takeoff" in e for e in events)
        shot = c.screenshot(tmp_path / "heli.png")
        assert _colours(shot, _scene_box(c)) > 50
    finally:
        srv.shutdown()
        srv.server_close()


def test_live_page_follows_the_run(build_dir: Path, chromium: Chromium, tmp_path: Path) -> None:
    """``hil run --realtime --view 0``: the page shows the run while it goes and its
    time grows; it says when the run ended."""
    out = tmp_path / "live"
    p = subprocess.Popen([sys.executable, "-m", "hil_bridge.cli", "run", "heli-mission",
                          "--mission", "examples/square.fcl", "--realtime",
                          "--set", "duration_s=6", "--view", "0", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=REPO,
                         env=hil_env(build_dir))
    try:
        line = ""
        assert p.stderr is not None
        for line in p.stderr:
            if "live view at" in line:
                break
        m = re.search(r"live view at (http://127\.0\.0\.1:\d+/)", line)
        assert m, line
        c = chromium
        c.goto(m.group(1))
        c.wait("document.body.dataset.ready")
        t1 = float(c.wait("document.getElementById('status').dataset.finished === 'false'"
                          " && document.getElementById('time').dataset.t"))
        u1 = int(c.eval("document.body.dataset.updates"))
        t2 = float(c.wait(f"parseFloat(document.getElementById('time').dataset.t) > {t1} + 0.5"
                          " && document.getElementById('time').dataset.t", timeout_s=30))
        assert t2 > t1 and int(c.eval("document.body.dataset.updates")) > u1
        c.wait("document.getElementById('status').textContent.includes('ended')",
               timeout_s=60)
    finally:
        rc = p.wait(timeout=120)
    assert rc == 0


def test_view_bad_input(tmp_path: Path, build_dir: Path) -> None:
    """Not a run folder, or the port taken: one line, exit 2."""
    env = hil_env(build_dir)
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "view", str(tmp_path)],
                       capture_output=True, text=True, timeout=30, env=env)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "not a run folder" in r.stderr
    run = tmp_path / "r"
    run.mkdir()
    (run / "trajectory.csv").write_text("t_s,x_m\n0,0\n")
    (run / "plant_summary.json").write_text("{}")
    srv = server.serve(run, 0)
    try:
        port = srv.server_address[1]
        r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "view", str(run),
                            "--port", str(port)], capture_output=True, text=True, timeout=30,
                           env=env)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
        assert f"port {port} on 127.0.0.1" in r.stderr and "in use" in r.stderr
    finally:
        srv.server_close()


def test_render_gif(runs: dict[str, Path], build_dir: Path, tmp_path: Path) -> None:
    """``hil render``: a GIF of the run whose frames show the arm moving; bad input
    one line, exit 2."""
    from PIL import Image, ImageChops

    out = tmp_path / "ptp.gif"
    env = hil_env(build_dir)
    r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "render", str(runs["ptp"]),
                        "--run", "vramp", "--frames", "4", "--out", str(out)],
                       capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr
    im = Image.open(out)
    assert im.n_frames == 4
    first = im.convert("RGB")
    im.seek(3)
    assert ImageChops.difference(first, im.convert("RGB")).getbbox() is not None
    for bad in (["--run", "nope"], ["--out", str(tmp_path / "x.mp3")]):
        r = subprocess.run([sys.executable, "-m", "hil_bridge.cli", "render",
                            str(runs["ptp"]), *bad], capture_output=True, text=True,
                           timeout=60, env=env)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
