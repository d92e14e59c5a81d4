// hil view: the 3D scene (three.js), synchronised plots (uPlot), the bus trace
// and the event timeline of one run, scrubbed with the time slider; a live
// run (hil run --view) is polled and followed. Data: /api/runs, /api/run.
import * as THREE from "three";
import { OrbitControls } from "/static/vendor/three/examples/jsm/controls/OrbitControls.js";

const $ = (id) => document.getElementById(id);
const POLL_MS = 300;      // a live run's update period (as fast as the page takes it)
const TRACE_ROWS = 300;   // bus-trace rows shown up to the slider's time

const view = {
  run: null, k: 0, follow: true, updates: 0, plots: [], meshes: {}, playing: false, chosen: [],
};
let readyResolve;
view.ready = new Promise((r) => { readyResolve = r; });
window.hilView = view;

// ---------------------------------------------------------------- 3D scene
const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xdfe6ea);
const camera = new THREE.PerspectiveCamera(45, 1, 0.01, 5000);
camera.up.set(0, 0, 1);
scene.add(new THREE.HemisphereLight(0xffffff, 0x888888, 2.0));
const sun = new THREE.DirectionalLight(0xffffff, 1.5);
sun.position.set(3, -5, 10);
scene.add(sun);
const world = new THREE.Group();
scene.add(world);
$("scene").appendChild(renderer.domElement);
const controls = new OrbitControls(camera, renderer.domElement);
controls.addEventListener("change", render);

function resize() {
  const el = $("scene");
  renderer.setSize(el.clientWidth, el.clientHeight);
  camera.aspect = el.clientWidth / el.clientHeight;
  camera.updateProjectionMatrix();
  render();
}
function render() { renderer.render(scene, camera); }

const color = (c) => new THREE.Color(c[0], c[1], c[2]);
function material(c) {
  return new THREE.MeshStandardMaterial({ color: color(c), transparent: c[3] < 1, opacity: c[3] });
}
function geometry(shape, size) {
  if (shape === "cube") return new THREE.BoxGeometry(size[0], size[1], size[2]);
  if (shape === "sphere") return new THREE.SphereGeometry(size[0] / 2, 16, 12);
  // Foxglove's (and the scene's) cylinder axis is z, three's is y
  const g = new THREE.CylinderGeometry(size[0] / 2, size[0] / 2, size[2], 24);
  g.rotateX(Math.PI / 2);
  return g;
}
function setPose(o, p) {
  o.position.set(p[0], p[1], p[2]);
  o.quaternion.set(p[4], p[5], p[6], p[3]);
}

function buildScene(run) {
  world.clear();
  view.meshes = {};
  const box = new THREE.Box3();
  for (const s of run.statics) {
    let o;
    if (s.shape === "line") {
      const g = new THREE.BufferGeometry().setFromPoints(
        s.points.map((p) => new THREE.Vector3(p[0], p[1], p[2])));
      const m = s.dashed
        ? new THREE.LineDashedMaterial({ color: color(s.color), dashSize: 1, gapSize: 0.6 })
        : new THREE.LineBasicMaterial({ color: color(s.color) });
      o = new THREE.Line(g, m);
      if (s.dashed) o.computeLineDistances();
      s.points.forEach((p) => box.expandByPoint(new THREE.Vector3(p[0], p[1], p[2])));
    } else if (s.id.startsWith("point")) {
      o = new THREE.LineSegments(new THREE.EdgesGeometry(geometry(s.shape, s.size)),
        new THREE.LineBasicMaterial({ color: color(s.color) }));
      setPose(o, s.pose);
    } else {
      o = new THREE.Mesh(geometry(s.shape, s.size), material(s.color));
      setPose(o, s.pose);
    }
    o.name = s.id;
    world.add(o);
  }
  for (const b of run.bodies) {
    const m = new THREE.Mesh(geometry(b.shape, b.size), material(b.color));
    m.name = b.id;
    world.add(m);
    view.meshes[b.id] = { mesh: m, body: b };
    b.pose.forEach((p, i) => { if (i % 20 === 0) box.expandByPoint(new THREE.Vector3(p[0], p[1], p[2])); });
  }
  if (box.isEmpty()) box.set(new THREE.Vector3(-1, -1, 0), new THREE.Vector3(1, 1, 1));
  const c = box.getCenter(new THREE.Vector3());
  const r = Math.max(box.getSize(new THREE.Vector3()).length() / 2, 0.3);
  controls.target.copy(c);
  camera.position.set(c.x + 1.4 * r, c.y - 1.9 * r, c.z + 1.1 * r);
  camera.near = r / 100; camera.far = r * 100;
  camera.updateProjectionMatrix();
  controls.update();
}

// ---------------------------------------------------------------- plots
function cursorPlugin() {
  return { hooks: { draw: (u) => {
    const t = view.run ? view.run.t[view.k] : null;
    if (t == null) return;
    const x = u.valToPos(t, "x", true);
    const ctx = u.ctx;
    ctx.save(); ctx.strokeStyle = "#c62828"; ctx.lineWidth = 1.5;
    ctx.beginPath(); ctx.moveTo(x, u.bbox.top); ctx.lineTo(x, u.bbox.top + u.bbox.height);
    ctx.stroke(); ctx.restore();
  } } };
}
const PALETTE = ["#1565c0", "#ef6c00", "#2e7d32", "#6a1b9a", "#c62828", "#00838f", "#5d4037"];

function addPlot(title, unit, t, series) {
  const box = $("plots");
  const div = document.createElement("div");
  div.className = "plot";
  div.dataset.title = title;
  box.appendChild(div);
  const names = Object.keys(series);
  const opts = {
    title: `${title} (${unit})`, width: Math.max(300, box.clientWidth - 4), height: 120,
    cursor: { sync: { key: "hil" } }, legend: { live: false },
    scales: { x: { time: false } },
    series: [{ label: "t (s)" }, ...names.map((n, i) => ({ label: n, stroke: PALETTE[i % PALETTE.length], width: 1.2 }))],
    plugins: [cursorPlugin()],
  };
  view.plots.push(new uPlot(opts, [t, ...names.map((n) => series[n])], div));
}
// a decoded signal of the bus trace ("MSG.signal"), at its frames' times
function signalPlot(run, key) {
  const [msg, sig] = key.split(".");
  const t = [], y = [];
  let unit = "";
  for (const f of run.trace) {
    if (f.name === msg && sig in f.signals) { t.push(f.t); y.push(f.signals[sig][0]); unit = f.signals[sig][1]; }
  }
  addPlot(key, unit || "-", t, { [sig]: y });
}
function buildPlots(run) {
  $("plots").innerHTML = "";
  view.plots = [];
  for (const p of run.plots) addPlot(p.title, p.unit, run.t, p.series);
  for (const key of view.chosen) signalPlot(run, key);
  const keys = new Set();
  for (const f of run.trace) for (const s of Object.keys(f.signals)) keys.add(`${f.name}.${s}`);
  const sel = $("add-signal");
  const have = new Set([...sel.options].map((o) => o.value));
  for (const k of [...keys].sort()) {
    if (!have.has(k)) { const o = document.createElement("option"); o.value = k; o.textContent = k; sel.appendChild(o); }
  }
}

// ---------------------------------------------------------------- trace, events
function hex(id, ext) { return id.toString(16).toUpperCase().padStart(ext ? 8 : 3, "0"); }
function renderTrace() {
  const run = view.run;
  const t = run.t[view.k];
  const f = $("filter").value.trim().toLowerCase();
  const rows = [];
  for (let i = run.trace.length - 1; i >= 0 && rows.length < TRACE_ROWS; i--) {
    const fr = run.trace[i];
    if (fr.t > t + 1e-9) continue;
    const sig = Object.entries(fr.signals).map(([k, [v, u]]) => `${k}=${v}${u ? " " + u : ""}`).join(" ");
    const text = `${fr.name} ${hex(fr.id, fr.ext)} ${fr.port} ${sig}`.toLowerCase();
    if (f && !text.includes(f)) continue;
    rows.push(`<tr><td>${fr.t.toFixed(6)}</td><td>${fr.port}</td><td>${hex(fr.id, fr.ext)}</td>` +
      `<td>${fr.name}</td><td>${fr.data}</td><td title="${sig}">${sig}</td></tr>`);
  }
  rows.reverse();
  const body = $("trace").tBodies[0];
  body.innerHTML = rows.join("");
  body.scrollTop = body.scrollHeight;
  $("trace-count").textContent = `(${rows.length} shown of ${run.frames_total} frames)`;
}
function buildEvents(run) {
  const t0 = run.t[0] || 0, t1 = run.t[run.t.length - 1] || 1;
  $("event-list").innerHTML = run.events.map((e, i) =>
    `<li class="l${e.level}" data-i="${i}" data-t="${e.t}">${e.t.toFixed(3)} s ${e.text}</li>`).join("");
  $("marks").innerHTML = run.events.map((e) =>
    `<span class="l${e.level}" title="${e.text}" style="left:${(100 * (e.t - t0) / Math.max(t1 - t0, 1e-9)).toFixed(2)}%"></span>`).join("");
  for (const li of $("event-list").children) {
    li.onclick = () => { view.follow = false; setTime(indexAt(parseFloat(li.dataset.t))); };
  }
}
function indexAt(t) {
  const ts = view.run.t;
  let lo = 0, hi = ts.length - 1;
  while (lo < hi) { const m = (lo + hi + 1) >> 1; if (ts[m] <= t) lo = m; else hi = m - 1; }
  return lo;
}

// ---------------------------------------------------------------- time
function setTime(k) {
  const run = view.run;
  if (!run || !run.t.length) return;
  k = Math.max(0, Math.min(run.t.length - 1, k | 0));
  view.k = k;
  $("slider").value = String(k);
  for (const { mesh, body } of Object.values(view.meshes)) setPose(mesh, body.pose[k]);
  const t = run.t[k];
  $("time").textContent = `t = ${t.toFixed(3)} s`;
  $("time").dataset.t = String(t);
  $("readouts").innerHTML = Object.entries(run.readouts).map(([n, r]) =>
    `<span data-key="${n}" data-value="${r.values[k]}">${n} = ${r.values[k] == null ? "-" : r.values[k].toFixed(4)} ${r.unit}</span>`).join("");
  for (const li of $("event-list").children) li.classList.toggle("past", parseFloat(li.dataset.t) <= t);
  for (const u of view.plots) u.redraw(false, false);
  renderTrace();
  render();
}
view.setTime = setTime;
view.bodyPosition = (id) => { const m = view.meshes[id]; return m ? m.mesh.position.toArray() : null; };

// ---------------------------------------------------------------- loading
async function getJSON(url) {
  const r = await fetch(url, { cache: "no-store" });
  if (!r.ok) throw new Error(`${url}: ${r.status} ${await r.text()}`);
  return r.json();
}
function show(run, first) {
  view.run = run;
  $("slider").max = String(Math.max(0, run.t.length - 1));
  $("status").textContent = run.final ? `finished: ${run.t.length} samples, ${run.frames_total} frames, ${run.events.length} events`
    : `live: ${run.t.length} samples, ${run.frames_total} frames, ${run.events.length} events`;
  $("status").dataset.finished = String(run.final);
  if (first) { buildScene(run); resize(); }
  else {
    // a live run: bodies keep their meshes, the data grows
    for (const b of run.bodies) if (view.meshes[b.id]) view.meshes[b.id].body = b;
    if (Object.keys(view.meshes).length !== run.bodies.length) buildScene(run);
  }
  buildPlots(run);
  buildEvents(run);
  setTime(view.follow || first && !run.final ? run.t.length - 1 : view.k);
  view.updates += 1;
  document.body.dataset.updates = String(view.updates);
}
async function load(name, first) {
  const run = await getJSON(`/api/run?name=${encodeURIComponent(name)}`);
  show(run, first);
  return run;
}
function fillRuns(info) {
  const sel = $("run");
  const keep = sel.value;
  sel.innerHTML = info.runs.map((r) => `<option value="${r.id}">${r.name}</option>`).join("");
  if (keep && info.runs.some((r) => r.id === keep)) sel.value = keep;
}
async function poll(name) {
  try {
    const run = await load(name, false);
    if (run.final) { $("status").textContent += " (the live run ended)"; return; }
    if (run.finished && view.follow) {
      // this part is done (youbot-ptp: pid, vramp, ...): follow the next one
      const info = await getJSON("/api/runs");
      fillRuns(info);
      const next = info.runs.find((r) => !r.finished);
      if (next && next.id !== name) {
        $("run").value = next.id;
        view.chosen = [];
        await load(next.id, true);
        name = next.id;
      }
    }
  } catch (e) {
    if (e instanceof TypeError) {  // no answer: hil run --view stops its server with the run
      $("status").textContent += " (the live run ended)";
      $("status").dataset.finished = "true";
      return;
    }
    // not readable yet (503): try again
  }
  setTimeout(() => poll(name), POLL_MS);
}
async function start() {
  let info;
  for (;;) {  // a live run may not have written its first rows yet
    info = await getJSON("/api/runs");
    if (info.runs.length) break;
    $("status").textContent = "waiting for the run to start";
    await new Promise((r) => setTimeout(r, POLL_MS));
  }
  const sel = $("run");
  fillRuns(info);
  let name = (info.live && info.runs.find((r) => !r.finished) || info.runs[0]).id;
  sel.value = name;
  for (;;) {
    try { await load(name, true); break; } catch (e) {
      $("status").textContent = String(e);
      await new Promise((r) => setTimeout(r, POLL_MS));
    }
  }
  view.follow = !view.run.final;
  if (!view.run.final) setTimeout(() => poll(name), POLL_MS);
  else setTime(0);
  sel.onchange = async () => {
    name = sel.value; view.follow = false; view.chosen = [];
    $("add-signal").length = 1;
    await load(name, true); setTime(0);
  };
  document.body.dataset.ready = "1";
  readyResolve(true);
}

$("slider").addEventListener("input", (e) => { view.follow = false; setTime(parseInt(e.target.value, 10)); });
$("filter").addEventListener("input", () => renderTrace());
$("add-signal").addEventListener("change", (e) => {
  const key = e.target.value;
  if (!key || view.chosen.includes(key)) return;
  view.chosen.push(key);
  signalPlot(view.run, key);
  e.target.value = "";
});
$("play").addEventListener("click", () => {
  view.playing = !view.playing;
  $("play").textContent = view.playing ? "pause" : "play";
  if (!view.playing) return;
  view.follow = false;
  let last = performance.now();
  const step = (now) => {
    if (!view.playing) return;
    const run = view.run;
    const t = run.t[view.k] + (now - last) / 1000;  // paced to the wall clock
    last = now;
    const k = indexAt(t);
    setTime(k >= run.t.length - 1 ? (view.playing = false, run.t.length - 1) : Math.max(k, view.k + 1));
    if (view.playing) requestAnimationFrame(step); else $("play").textContent = "play";
  };
  requestAnimationFrame(step);
});
window.addEventListener("resize", resize);
start().catch((e) => { $("status").textContent = String(e); document.body.dataset.error = String(e); });
