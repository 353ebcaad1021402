// protograsp viewer: Review (fit a dictionary to a snapshot), Dictionary (prototypes and the
// embedding of Fig. 4), Teach (place grasps on training objects, learn).
//
// The wasm core runs twice: in this thread for cheap calls (kinematics, boxes), and in a Web
// Worker (worker.js) for everything that takes time (parsing files, preparing and fitting
// snapshots, cutting candidates, checking grasps, learning), so the page stays responsive.
//
// URL parameters: cloud=URL, dict=URL, fit=1 (fit once both are loaded), plan=1 (then plan:
// the grasp the robot executes, with its motion), simulate=1 (then simulate it), view=review|
// dictionary|teach, seed=N, camera=x,y,z,qw,qx,qy,qz, target=x,y,z (the object to grasp when
// the snapshot shows several: a point near it, base frame; as `protograsp plan --target`;
// also picked in the panel or by ctrl/alt + click on the cloud); object=URL (the true mesh of a rendered
// snapshot, for the simulation), object_pose=x,y,z,qw,qx,qy,qz, object_collision=URL (its
// convex decomposition), object_mass=kg, object_friction=mu. document.body.dataset.state is
// idle, loading, fitting, simulating, done or error; window.protograsp.lastResult is the last
// fit result, with `plan` (the choice), `planJson` (its exact text), `target` (the point it was
// planned for, or null) and `simulation` (the grade) once planned and simulated.

import init, * as wasm from '../pkg/protograsp_web.js';
import { Viewer, heightColors, boxLines, aabbBox, axes, ramp } from './gl.js';
import { WasmWorker, CancelledError } from './client.js';
import { Planner } from './planner.js';
import * as M from './math.js';
import { embeddingPlot, PALETTE } from './plot.js';
import { Robot } from './robot.js';
import { Player } from './player.js';

const MAX_BYTES = 200e6;
// The demonstrations' standard preshape opening, 30 degrees in radians (the core's DEFAULT_OPENING).
const STANDARD_OPENING = Math.PI / 6;
/// Snapshots shipped in www/assets (see assets/README.md), with their camera pose when known.
/// A rendered snapshot also names its true object (assets/README.md), which the simulation uses.
const SAMPLES = [
  {
    url: 'assets/mug_snapshot.pcd', label: 'mug (rendered, 640×480)', camera: [0.15, 0.0, 0.75, 0.199262, -0.67845, 0.67845, -0.199262],
    // The YCB mug (data/scenes/novel.json: 118 g, friction 0.5 against the pads).
    object: { mesh: 'assets/meshes/ycb-novel/mug.ply', collision: 'assets/meshes/ycb-novel/mug_collision.obj', pose: [0.6, 0, 0.040652, 1, 0, 0, 0], mass: 0.118, friction: 0.5 },
  },
  { url: 'assets/milk_cartoon_all_small_clorox.pcd', label: 'milk, cartoon, clorox (real Kinect, PCL)', camera: null },
];
const DEFAULT_DICT = 'assets/dictionary.json';
const $ = (id) => document.getElementById(id);

const app = (window.protograsp = {
  lastResult: null,
  state: 'loading',
  timings: {},
  longTasks: [],
  ready: null,
});

try {
  new PerformanceObserver((list) => {
    for (const e of list.getEntries()) app.longTasks.push({ start: Math.round(e.startTime), duration: Math.round(e.duration), state: app.state });
  }).observe({ type: 'longtask', buffered: true });
} catch { /* not supported */ }

// ---------------------------------------------------------------- status, messages, progress

function setState(s) {
  app.state = s;
  document.body.dataset.state = s;
}

function status(text) {
  $('status-text').textContent = text;
}

function showProgress(p) {
  const bar = $('progress');
  if (!p) { bar.hidden = true; $('cancel').hidden = true; return; }
  bar.hidden = false;
  $('cancel').hidden = false;
  if (p.total > 0) { bar.max = p.total; bar.value = p.done; status(`${p.stage}: ${p.done}/${p.total}`); } else { bar.removeAttribute('value'); status(p.stage); }
}

function message(text, kind = 'error') {
  $('message').hidden = false;
  $('message').className = kind;
  $('message-text').textContent = text;
}
$('message-close').onclick = () => { $('message').hidden = true; };

/// Run async work with the state set to `busy` and errors shown; returns its value or null.
async function task(busy, label, f, after = 'idle') {
  setState(busy);
  status(label);
  if (busy === 'fitting' || busy === 'simulating') showProgress({ stage: label, done: 0, total: 0 });
  try {
    const v = await f();
    setState(typeof after === 'function' ? after(v) : after);
    if ($('status-text').textContent === label) status('ready');
    return v;
  } catch (e) {
    showProgress(null);
    if (e instanceof CancelledError) {
      status('cancelled');
      setState('idle');
      return null;
    }
    console.warn(e);
    message(String(e.message || e));
    status('error');
    setState('error');
    return null;
  }
}

$('cancel').onclick = () => { planner.cancel(); };

// ---------------------------------------------------------------- files

function sizeCheck(n, name) {
  if (n > MAX_BYTES) throw new Error(`${name}: ${(n / 1e6).toFixed(0)} MB is more than the ${MAX_BYTES / 1e6} MB the viewer reads`);
}

/// A fetched file as a Blob: the worker reads it (web/src/worker.rs, FileReaderSync), so the
/// bytes never pass through this thread. A Content-Length over the limit is refused early.
async function fetchFile(url) {
  let r;
  try {
    r = await fetch(url);
  } catch (e) {
    throw new Error(`${url}: cannot fetch (${e.message})`);
  }
  if (!r.ok) throw new Error(`${url}: HTTP ${r.status} ${r.statusText}`);
  sizeCheck(Number(r.headers.get('content-length') || 0), url);
  return r.blob();
}

const baseName = (url) => decodeURIComponent(String(url).split(/[?#]/)[0].split('/').pop() || 'file');

function download(name, data, type) {
  const a = document.createElement('a');
  a.href = URL.createObjectURL(new Blob([data], { type }));
  a.download = name;
  document.body.appendChild(a);
  a.click();
  setTimeout(() => { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
}

// ---------------------------------------------------------------- boot

setState('loading');
await init();
app.timings.wasmReady = Math.round(performance.now()); // ms since navigation start
const viewer = new Viewer($('view'));
app.viewer = viewer;
const worker = new WasmWorker();
app.worker = worker;
const planner = new Planner(worker);
// What the page plans with (the end-to-end test plans snapshots through it).
app.planner = planner;
const robot = new Robot(viewer);
const about = JSON.parse(wasm.about());
app.about = about;
const LABELS = JSON.parse(wasm.sceneLabels());
viewer.onPick = (x, y) => pickTarget(x, y);

// Views keep their own camera.
const cams = {};
let view = 'review';
function switchView(v) {
  cams[view] = { target: viewer.target.slice(), distance: viewer.distance, yaw: viewer.yaw, pitch: viewer.pitch };
  view = v;
  document.body.dataset.view = v;
  for (const b of document.querySelectorAll('nav button')) b.classList.toggle('on', b.dataset.tab === v);
  for (const s of document.querySelectorAll('aside section')) s.hidden = s.dataset.panel !== v;
  for (const g of ['review', 'dict', 'teach']) viewer.setVisible(`${g}/`, g === (v === 'dictionary' ? 'dict' : v));
  reapplyToggles();
  $('plot').hidden = v !== 'dictionary';
  if (cams[v]) Object.assign(viewer, cams[v]);
  viewer.redraw();
  legend();
  if (v === 'teach') teach.enter();
}
for (const b of document.querySelectorAll('nav button')) b.onclick = () => switchView(b.dataset.tab);

function reapplyToggles() {
  if (view !== 'review') return;
  for (const c of document.querySelectorAll('[data-layer]')) viewer.setVisible(c.dataset.layer, c.checked);
}
for (const c of document.querySelectorAll('[data-layer]')) c.onchange = reapplyToggles;

function legend() {
  const t = {
    review: 'cloud: file colours or height · <span style="color:#e07b00">■</span> fitted prototype · wire: finger and palm boxes · <span style="color:#d91a80">✚</span> target · drag: orbit · right drag: pan · wheel: zoom · ctrl/alt + click: pick the object to grasp',
    dictionary: 'prototype points (part frame) · axes: part frame and grasp (wrist) frame · wire: finger and palm boxes',
    teach: '<span style="color:#d62728">■</span> small <span style="color:#ff7f0e">■</span> medium <span style="color:#1f77b4">■</span> large ROI and the candidates they cut',
  };
  $('legend').innerHTML = t[view];
}

// ---------------------------------------------------------------- review

const review = { cloud: null, dict: null, scene: null, result: null, selected: null };
app.review = review;

function cloudColors(g, toBase) {
  if (g.colors) return g.colors;
  const pts = toBase ? M.transformPoints(toBase, g.positions) : g.positions;
  // Camera frame (y down) before the base frame is known; z up after.
  return toBase ? heightColors(pts, 2, 1) : heightColors(pts, 1, -1);
}

function drawCloud() {
  const c = review.cloud;
  if (!c) return;
  const toBase = review.scene?.view?.cloud_to_base || null;
  const model = toBase ? M.poseMatrix(toBase) : M.identity();
  const bounds = toBase ? M.boundsOf(M.transformPoints(toBase, c.g.positions)) : c.g.bounds;
  viewer.set('review/cloud', 'points', { positions: c.g.positions, colors: cloudColors(c.g, toBase) }, { model, size: 2, bounds, group: 'review/cloud' });
  viewer.clear('review/table');
  const v = review.scene?.view;
  if (v && v.table_outline.length > 1) {
    const o = v.table_outline, line = [];
    for (let i = 0; i < o.length; i++) line.push(...o[i], ...o[(i + 1) % o.length]);
    viewer.set('review/table/outline', 'lines', { positions: new Float32Array(line), color: [0.45, 0.45, 0.45] }, { group: 'review/table' });
    const cam = v.camera_pose;
    const ax = axes(0.1);
    viewer.set('review/table/camera', 'lines', ax, { model: M.poseMatrix(cam), group: 'review/table' });
  }
  reapplyToggles();
}

function describeLoaded() {
  const c = review.cloud, d = review.dict;
  const parts = [];
  if (c) parts.push(`<b>${esc(c.name)}</b>: ${c.g.count.toLocaleString()} points${c.g.count !== c.g.total ? ` of ${c.g.total.toLocaleString()}` : ''}${c.g.height > 1 ? ` (${c.g.width}×${c.g.height})` : ''}${c.g.colors ? ', rgb' : ''}`);
  if (review.scene) {
    const v = review.scene.view;
    parts.push(`scene: ${v.objects.length} object(s) on the table${v.camera_pose_estimated ? ', camera placed by default' : ''}`);
  } else if (review.sceneError) parts.push(`<span class="bad">scene: ${esc(review.sceneError)}</span>`);
  if (d) parts.push(`<b>${esc(d.name)}</b>: ${d.summary.prototypes.length} prototypes, ${d.summary.candidates.length} candidates`);
  $('loaded').innerHTML = parts.join('<br>');
  listTargets();
  $('fit').disabled = $('plan').disabled = !(c && d && about.fit);
  if (!about.fit) $('fit').title = 'this build of the core has no fit_snapshot yet';
}

const esc = (s) => String(s).replace(/[&<>"]/g, (c) => ({ '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;' }[c]));

/// The `n` numbers of `text` (spaces or commas between), or null when it is empty; `what`
/// names them in the error.
function numbersIn(text, n, what) {
  const t = (text || '').trim();
  if (!t) return null;
  const v = t.split(/[\s,]+/).map(Number);
  if (v.length !== n || !v.every(Number.isFinite)) throw new Error(`${what}: expected ${n} numbers`);
  return v;
}

/// The target point of the plan (`#target`: x y z, base frame), or null for any object.
const targetPoint = () => numbersIn($('target').value, 3, 'target x y z (base frame, metres)');

const fmtPoint = (p) => p.map((v) => Number(v.toFixed(4))).join(' ');

/// The segmented objects of the prepared snapshot as choices of the target (their centroids).
function listTargets() {
  const sel = $('target-object'), objs = review.scene?.view?.objects || [];
  const want = objs.map((o, k) => `${k}:${fmtPoint(o.centroid)}`).join('|');
  if (sel.dataset.objects !== want) {
    sel.dataset.objects = want;
    while (sel.options.length > 1) sel.remove(1);
    objs.forEach((o, k) => {
      const opt = document.createElement('option');
      opt.value = fmtPoint(o.centroid);
      opt.textContent = `object ${k}: ${o.points} points at ${o.centroid.map((v) => v.toFixed(2)).join(', ')} m`;
      sel.appendChild(opt);
    });
  }
  syncTarget();
}

/// The object nearest the target point (as the planner picks it: the segmented object
/// nearest the point), shown in the select, and a marker at the point.
function syncTarget() {
  let p = null;
  try { p = targetPoint(); } catch { /* shown when planning */ }
  const objs = review.scene?.view?.objects || [];
  let k = -1;
  if (p && objs.length) {
    let best = Infinity;
    objs.forEach((o, i) => { const d = Math.hypot(o.centroid[0] - p[0], o.centroid[1] - p[1], o.centroid[2] - p[2]); if (d < best) { best = d; k = i; } });
  }
  $('target-object').selectedIndex = k + 1;
  const key = p ? p.join() : '';
  if (key === syncTarget.drawn) return;
  syncTarget.drawn = key;
  viewer.clear('review/target');
  if (p) {
    const s = 0.03, line = [];
    for (let a = 0; a < 3; a++) {
      const lo = p.slice(), hi = p.slice();
      lo[a] -= s; hi[a] += s;
      line.push(...lo, ...hi);
    }
    viewer.set('review/target', 'lines', { positions: new Float32Array(line), color: [0.85, 0.1, 0.5] });
  }
}

$('target-object').onchange = (e) => { $('target').value = e.target.value; syncTarget(); };
$('target').oninput = () => syncTarget();

/// Ctrl/alt + click on the view: the target is the nearest point of a segmented object drawn
/// within 12 pixels of the click (the front one among the close ones).
function pickTarget(x, y) {
  const sc = review.scene;
  if (view !== 'review' || !sc?.points || !sc?.labels) return;
  let best = null;
  for (let i = 0; i < sc.labels.length; i++) {
    if (sc.labels[i] < LABELS.object0) continue;
    const p = [sc.points[3 * i], sc.points[3 * i + 1], sc.points[3 * i + 2]];
    const s = viewer.project(p);
    if (!s) continue;
    const d = Math.hypot(s[0] - x, s[1] - y);
    if (d > 12) continue;
    const key = Math.round(d / 4) * 1e3 + s[2];
    if (!best || key < best.key) best = { key, p };
  }
  if (!best) { status('no segmented object under the pointer'); return; }
  $('target').value = fmtPoint(best.p);
  syncTarget();
  status(`target: ${$('target-object').selectedOptions[0]?.textContent || fmtPoint(best.p)}`);
}

const cameraPose = () => numbersIn($('camera-pose').value, 7, 'camera pose x y z qw qx qy qz');

async function loadCloud(bytes, name) {
  const g = await worker.call('loadGeometry', { bytes, name });
  if (g.kind !== 'cloud') throw new Error(`${name}: a mesh; the Review view needs a depth snapshot (a PCD or PLY point cloud)`);
  review.cloud = { bytes, name, g };
  review.scene = null;
  review.sceneError = null;
  review.result = null;
  clearFit();
  drawCloud();
  viewer.frame(g.bounds);
  describeLoaded();
  if (app.timings.firstRender === undefined) {
    await new Promise(requestAnimationFrame);
    app.timings.firstRender = Math.round(performance.now()); // ms since navigation start
  }
  try {
    status('preparing the snapshot');
    review.scene = await worker.call('prepare', { bytes, name, cameraPose: cameraPose() });
    drawCloud();
    viewer.frameAll();
  } catch (e) {
    if (e instanceof CancelledError) throw e;
    review.sceneError = String(e.message || e);
  }
  describeLoaded();
  drawHome();
  status(`${name} loaded`);
}

function drawHome() {
  if (review.result) return;
  const q = robot.info.joints.map((j, i) => [0, 0.5, 0, -1.3, 0, 1.2, 0][i] ?? 0);
  const poses = robot.drawArm('review/robot/arm', q);
  const flange = poses[poses.length - 1];
  robot.drawHand('review/robot/hand', M.composePose(flange, robot.info.flange_to_palm), 'parallel', 0);
  reapplyToggles();
}

async function loadDict(bytes, name) {
  const d = await worker.call('loadDict', { bytes, name });
  review.dict = { name, json: d.json, bytes: new TextEncoder().encode(d.json), summary: d.summary, points: d.points, normals: d.normals };
  describeLoaded();
  dictView.show();
  return review.dict;
}

function clearFit() {
  viewer.clear('review/fit');
  viewer.clear('review/sim');
  $('fit-list').textContent = '';
  $('best').textContent = '';
  for (const id of ['choice', 'cand-list', 'sim-result']) $(id).textContent = '';
  if (app.plan) {
    Object.assign(app.plan, { choice: null, json: null, shown: null, sim: null });
    app.motionPlayer.load([]);
    app.simPlayer.load([]);
  }
  $('simulate').disabled = true;
}

async function fit() {
  if (!review.cloud || !review.dict) throw new Error('open a snapshot and a dictionary first');
  // Nothing is redrawn while the worker fits: the main thread only updates the progress bar.
  const t = performance.now();
  const r = await worker.call('fit', {
    bytes: review.cloud.bytes, name: review.cloud.name, dict: review.dict.bytes,
    cameraPose: cameraPose(), seed: Number($('seed').value) || 0,
  }, showProgress);
  const tEnd = performance.now();
  await new Promise((ok) => setTimeout(ok, 0));
  showProgress(null);
  app.timings.fit = Number(((tEnd - t) / 1000).toFixed(3));
  app.timings.fitWasm = Number(r.seconds.toFixed(3));
  app.timings.fitLongTasks = app.longTasks.filter((l) => l.start >= t && l.start < tEnd);
  review.result = r;
  app.lastResult = r;
  review.scene = { ...(review.scene || {}), view: r.view };
  clearFit();
  drawCloud();
  showResult(r);
  if (r.best) frameGrasp(r.best.wrist_pose);
  status(r.best ? `best: prototype #${r.best.prototype} (${r.best.preshape}), score ${r.best.score.toFixed(3)} in ${app.timings.fit} s` : `no grasp: ${r.reason}`);
  return r;
}

function showResult(r) {
  const list = $('fit-list');
  list.textContent = '';
  const items = [...r.prototypes].sort((a, b) => (b.score ?? -Infinity) - (a.score ?? -Infinity));
  for (const p of items) {
    const li = document.createElement('li');
    const ref = p.refusals || {};
    li.innerHTML = p.score !== null && p.score !== undefined
      ? `#${p.prototype} ${p.preshape}: <b>${p.score.toFixed(3)}</b>`
      : `#${p.prototype} ${p.preshape}: refused (table ${ref.table}, collision ${ref.collision}, reach ${ref.unreachable})`;
    if (p.score === null || p.score === undefined) li.classList.add('refused');
    li.dataset.prototype = p.prototype;
    li.onclick = () => selectFit(p);
    list.appendChild(li);
  }
  if (r.best) {
    $('best').innerHTML = `<table class="kv"><tr><td>best</td><td>prototype #${r.best.prototype} (${r.best.preshape})</td></tr>
      <tr><td>score</td><td>${r.best.score.toFixed(4)}</td></tr>
      <tr><td>wrist</td><td>${r.best.wrist_pose.position.map((v) => v.toFixed(3)).join(', ')} m</td></tr>
      <tr><td>joints</td><td>${r.best.joints.map((v) => (v * 180 / Math.PI).toFixed(1)).join(', ')}°</td></tr>
      <tr><td>time</td><td>${app.timings.fit} s</td></tr></table>`;
    selectFit(r.prototypes.find((p) => p.prototype === r.best.prototype) || r.best);
  } else {
    $('best').innerHTML = `<span class="bad">${esc(r.reason || 'no feasible grasp')}</span>`;
  }
}

function protoIndex(id) {
  const ps = review.dict?.summary.prototypes || [];
  const i = ps.findIndex((p) => p.id === id);
  return i;
}

/// Draw one prototype's fit: its points and boxes at the part pose, the hand at the wrist pose
/// in the preshape, the arm at the joints.
function selectFit(p) {
  review.selected = p.prototype;
  for (const li of $('fit-list').children) li.classList.toggle('on', Number(li.dataset.prototype) === p.prototype);
  viewer.clear('review/fit');
  viewer.clear('review/robot');
  if (!p.part_pose || !p.wrist_pose) { drawHome(); return; }
  const part = M.poseFromJson(p.part_pose), wrist = M.poseFromJson(p.wrist_pose);
  const k = protoIndex(p.prototype);
  if (k >= 0) {
    const pts = review.dict.points[k];
    viewer.set('review/fit/points', 'points', { positions: pts, color: [0.88, 0.48, 0.0] }, { model: M.poseMatrix(part), size: 3, group: 'review/fit' });
    const boxes = review.dict.summary.prototypes[k].finger_boxes;
    viewer.set('review/fit/boxes', 'lines', { positions: boxLines(boxes), color: [0.1, 0.3, 0.8] }, { model: M.poseMatrix(part), group: 'review/fit' });
  }
  viewer.set('review/fit/wrist', 'lines', axes(0.06), { model: M.poseMatrix(wrist), group: 'review/fit' });
  robot.drawHand('review/robot/hand', wrist, p.preshape, 0, 1, p.opening);
  if (p.joints) robot.drawArm('review/robot/arm', p.joints);
  reapplyToggles();
}

$('fit').onclick = () => task('fitting', 'fitting…', fit, (r) => (r ? 'done' : 'idle'));

// ---------------------------------------------------------------- plan, motion, simulation
//
// The plan is the core's protograsp::plan::plan (worker op `plan`), the call `protograsp grasp`
// makes: the chosen grasp, its motion and every candidate with its preview verdict. The
// simulation is protograsp-grade (the simulator's rapier3d grading) in a second wasm module,
// fetched by its own worker on the first simulate (sim.js, sim-worker.js).

/// Closing time of the drawn hand, seconds (the simulator's SDH closes at 1.25 closure/s).
const CLOSING_SECONDS = 0.8;
/// Lift speed of the drawn lift, m/s (the robot's Lift).
const LIFT_SPEED = 0.1;

const plan = { choice: null, json: null, shown: null, sim: null, simWorker: null };
app.plan = plan;

const motionPlayer = new Player({
  range: $('motion-scrub'), button: $('motion-play'), label: $('motion-phase'),
  draw: (st) => drawRobotAt(st.q, st.closing),
});
const simPlayer = new Player({
  range: $('sim-scrub'), button: $('sim-play'), label: $('sim-phase'),
  draw: (st) => drawSimAt(st),
});
app.motionPlayer = motionPlayer;
app.simPlayer = simPlayer;

/// The finger opening the robot is told for the shown plan: the motion's (the preview may
/// open wider than the prototype), else the plan's own.
function executedOpening(ex) {
  return ex.motion?.opening ?? ex.grasp?.opening;
}

function drawRobotAt(q, closing) {
  const ex = plan.shown;
  if (!ex) return;
  const poses = robot.drawArm('review/robot/arm', q);
  const wrist = M.composePose(poses[poses.length - 1], robot.info.flange_to_palm);
  robot.drawHand('review/robot/hand', wrist, ex.grasp.preshape, closing, 1, executedOpening(ex));
  reapplyToggles();
}

/// Keyframes of a motion for the player: the start, every move (timed as the controller
/// times it: the farthest-moving joint at the move's velocity cap), the closing, the lift.
function motionFrames(motion) {
  const dist = (a, b) => Math.max(...a.map((v, i) => Math.abs(b[i] - v)));
  const frames = [{ phase: 'start', q: robot.info.home, closing: 0 }];
  let prev = robot.info.home, reached = false;
  for (const m of motion.moves) {
    frames.push({ phase: reached ? 'approach' : 'to pre-grasp', q: m.q, closing: 0, seconds: dist(prev, m.q) / m.velocity });
    if (dist(m.q, motion.pregrasp) < 1e-12) reached = true;
    prev = m.q;
  }
  frames.push({ phase: 'closing', q: motion.grasp, closing: 1, seconds: CLOSING_SECONDS });
  const lift = motion.lift_path || [];
  for (const q of lift) frames.push({ phase: 'lift', q, closing: 1, seconds: motion.lift / LIFT_SPEED / lift.length });
  return frames;
}

function outcomeClass(o) {
  return o === 'Firm' || o === 'firm' ? 'ok' : o === 'Loose' || o === 'loose' ? '' : 'bad';
}

/// Show one execution (the chosen grasp, or candidate i): the prototype, the arm and hand at
/// the grasp, its motion in the player.
function showExecution(i) {
  const c = plan.choice;
  const isChosen = i === null || i === c.chosen;
  const grasp = isChosen ? c.grasp : c.candidates[i].preview.plan;
  const motion = isChosen ? c.motion : c.candidates[i].preview.motion;
  plan.shown = grasp ? { index: isChosen ? c.chosen : i, grasp, motion } : null;
  for (const li of $('cand-list').children) li.classList.toggle('on', Number(li.dataset.index) === plan.shown?.index);
  viewer.clear('review/sim');
  simPlayer.load([]);
  if (!grasp) return;
  selectFit(grasp);
  if (motion) motionPlayer.load(motionFrames(motion));
  else motionPlayer.load([]);
  $('simulate').disabled = !motion;
  const p = isChosen ? null : c.candidates[i].preview;
  $('sim-result').innerHTML = p ? `candidate ${i}: ${esc(p.outcome)} in the preview${p.motion ? '' : ' (no motion: nothing to simulate)'}` : '';
}

function showChoice(c) {
  const g = c.grasp;
  const rows = [
    `<tr><td>verdict</td><td class="${c.verdict === 'grasp' ? 'ok' : 'bad'}">${c.verdict === 'grasp' ? 'grasp' : 'no grasp'}</td></tr>`,
    c.reasons.length ? `<tr><td>reasons</td><td>${c.reasons.map(esc).join('<br>')}</td></tr>` : '',
    c.chosen !== null ? `<tr><td>chosen</td><td>candidate ${c.chosen} of ${c.candidates.length} (${c.planned} plans fitted)</td></tr>` : '',
    c.expected ? `<tr><td>expected</td><td class="${outcomeClass(c.expected)}">${esc(c.expected)} (preview on the perceived object)</td></tr>` : '',
    g ? `<tr><td>grasp</td><td>prototype #${g.prototype} (${g.preshape}), score ${g.score.toFixed(4)}</td></tr>` : '',
    c.motion ? `<tr><td>motion</td><td>${c.motion.moves.length} moves, pre-grasp ${(c.motion.pregrasp_distance * 100).toFixed(0)} cm (${esc(c.motion.pregrasp_direction)}), opening ${(c.motion.opening * 180 / Math.PI).toFixed(0)}°, ${c.motion.force} N, lift ${(c.motion.lift * 100).toFixed(0)} cm</td></tr>` : '',
    c.motion?.notes.length ? `<tr><td>notes</td><td>${c.motion.notes.map(esc).join('<br>')}</td></tr>` : '',
    `<tr><td>time</td><td>${app.timings.plan} s</td></tr>`,
  ];
  $('choice').innerHTML = `<table class="kv">${rows.join('')}</table><div class="row"><button id="choice-json" title="the choice of protograsp grasp --json, byte for byte">choice JSON</button></div>`;
  $('choice-json').onclick = () => download('choice.json', plan.json, 'application/json');
  const list = $('cand-list');
  list.textContent = '';
  c.candidates.forEach((cand, i) => {
    const p = cand.preview;
    const li = document.createElement('li');
    li.dataset.index = i;
    li.className = `${i === c.chosen ? 'chosen' : ''} ${p.outcome === 'Failure' ? 'refused' : ''}`;
    li.innerHTML = `${i === c.chosen ? '▶ ' : ''}#${p.plan.prototype} ${p.plan.preshape} (${cand.fit}, ${(p.opening * 180 / Math.PI).toFixed(0)}°): <span class="${outcomeClass(p.outcome)}">${esc(p.outcome)}</span> — ${esc(p.reason)}`;
    li.onclick = () => showExecution(i);
    list.appendChild(li);
  });
}

async function runPlan() {
  if (!review.cloud || !review.dict) throw new Error('open a snapshot and a dictionary first');
  const target = targetPoint();
  const t = performance.now();
  const r = await planner.plan({
    bytes: review.cloud.bytes, name: review.cloud.name, dict: review.dict.bytes,
    cameraPose: cameraPose(), seed: Number($('seed').value) || 0, start: robot.info.home, target,
  }, showProgress);
  showProgress(null);
  app.timings.plan = Number(((performance.now() - t) / 1000).toFixed(3));
  app.timings.planWasm = Number(r.seconds.toFixed(3));
  plan.choice = r.choice;
  plan.json = r.choiceJson;
  plan.sim = null;
  app.lastResult = { ...(review.result || {}), plan: r.choice, planJson: r.choiceJson, target, simulation: null };
  showChoice(r.choice);
  showExecution(null);
  if (r.choice.grasp) frameGrasp(r.choice.grasp.wrist_pose);
  status(r.choice.verdict === 'grasp' ? `plan: candidate ${r.choice.chosen}, expected ${r.choice.expected}, in ${app.timings.plan} s` : `no grasp: ${r.choice.reasons.join('; ')}`);
  return r.choice;
}

/// The object the page simulates: the true mesh when known (link parameters object=,
/// object_pose=, object_collision=, object_mass=, object_friction=; or the shipped rendered
/// snapshot's own), else null (the planner's completed object).
function trueObject() {
  const q = new URLSearchParams(location.search);
  if (q.get('object')) {
    const pose = numbersIn(q.get('object_pose'), 7, 'object_pose x,y,z,qw,qx,qy,qz');
    if (!pose) throw new Error('object_pose: expected 7 numbers x,y,z,qw,qx,qy,qz');
    const num = (k, d) => (q.get(k) === null ? d : Number(q.get(k)));
    return { mesh: q.get('object'), collision: q.get('object_collision'), pose, mass: num('object_mass', 0.5), friction: num('object_friction', 0.4) };
  }
  const s = SAMPLES.find((x) => x.object && review.cloud?.name === baseName(x.url) && (cameraPose() || []).join() === x.camera.join());
  return s ? s.object : null;
}

async function simulate() {
  const ex = plan.shown;
  if (!ex?.motion) throw new Error('plan first: there is no motion to simulate');
  if (!plan.simWorker) {
    // Loaded on the first simulate only: the first paint never fetches the physics.
    const { SimWorker } = await import('./sim.js');
    plan.simWorker = new SimWorker();
  }
  const o = trueObject();
  const args = { execution: { grasp: ex.grasp, motion: ex.motion }, start: robot.info.home };
  if (o) {
    args.object = { mesh: new URL(o.mesh, location.href).href, meshName: baseName(o.mesh), collision: o.collision ? new URL(o.collision, location.href).href : null, collisionName: o.collision ? baseName(o.collision) : '', pose: o.pose, mass: o.mass, friction: o.friction };
  } else {
    Object.assign(args, { snapshot: review.cloud.bytes, name: review.cloud.name, cameraPose: cameraPose() });
  }
  const t = performance.now();
  const r = await plan.simWorker.simulate(args, showProgress);
  showProgress(null);
  app.timings.simulate = Number(((performance.now() - t) / 1000).toFixed(3));
  app.timings.simulateWasm = Number(r.seconds.toFixed(3));
  app.timings.simulateLoad = Number(r.loadSeconds.toFixed(3));
  const s = r.simulation;
  plan.sim = { ...s, candidate: ex.index };
  app.lastResult = { ...(app.lastResult || {}), simulation: { candidate: ex.index, object: s.object, note: s.note, grade: s.grade } };
  // The object's shape for drawing: the true mesh's triangles, or the completed points.
  viewer.clear('review/sim');
  if (o) {
    const g = await worker.call('loadGeometry', { bytes: await fetchFile(o.mesh), name: baseName(o.mesh) });
    plan.simShape = { kind: 'mesh', positions: g.triangles, normals: g.triangleNormals };
  } else {
    plan.simShape = { kind: 'points', positions: new Float32Array(s.points.flat()) };
  }
  const g = s.grade;
  $('sim-result').innerHTML = `<table class="kv">
    <tr><td>outcome</td><td class="${outcomeClass(g.outcome)}" id="sim-outcome">${esc(g.outcome)}</td></tr>
    <tr><td>why</td><td id="sim-reason">${esc(g.reason)}</td></tr>
    <tr><td>object</td><td>${esc(s.note)}</td></tr>
    <tr><td>contact</td><td>${g.fingers_on_object} finger(s) on the object at the lift, closure ${g.closure.toFixed(2)}${g.pushes.length ? `, pushed on approach by ${g.pushes.map((p) => esc(p.link)).join(', ')}` : ''}</td></tr>
    <tr><td>time</td><td>${app.timings.simulate} s (${g.simulated.toFixed(1)} s simulated, ${g.steps} steps)</td></tr></table>`;
  simPlayer.load(s.frames.map((f, i) => ({
    phase: f.phase, q: [...f.object, ...f.palm], closing: ['close', 'lift', 'hold', 'shake', 'rest'].includes(f.phase) ? 1 : 0,
    seconds: i ? f.t - s.frames[i - 1].t : 0,
  })));
  status(`simulated: ${g.outcome} (${g.reason}) in ${app.timings.simulate} s`);
  return s;
}

/// One instant of the simulation: the object where the engine had it, the hand at the palm.
function drawSimAt(st) {
  const sh = plan.simShape, ex = plan.shown;
  if (!sh || !ex) return;
  const norm = (p) => { const n = Math.hypot(p[3], p[4], p[5], p[6]) || 1; return [p[0], p[1], p[2], p[3] / n, p[4] / n, p[5] / n, p[6] / n]; };
  const obj = norm(st.q.slice(0, 7)), palm = norm(st.q.slice(7, 14));
  const model = M.poseMatrix(obj);
  if (sh.kind === 'mesh') viewer.set('review/sim/object', 'mesh', { positions: sh.positions, normals: sh.normals, color: [0.2, 0.62, 0.35] }, { model, alpha: 0.8, group: 'review/sim' });
  else viewer.set('review/sim/object', 'points', { positions: sh.positions, color: [0.2, 0.62, 0.35] }, { model, size: 3, group: 'review/sim' });
  // The engine's palm alone: the arm is not part of the grading.
  viewer.clear('review/robot/arm');
  robot.drawHand('review/robot/hand', palm, ex.grasp.preshape, st.closing, 1, executedOpening(ex));
  reapplyToggles();
}

/// Frame the object the hand takes and the hand, not the whole table.
function frameGrasp(wristJson) {
  const w = M.poseFromJson(wristJson);
  const objs = review.scene?.view?.objects || [];
  let b = [w[0] - 0.12, w[1] - 0.12, w[2] - 0.12, w[0] + 0.12, w[1] + 0.12, w[2] + 0.12];
  if (objs.length) {
    const d = (o) => Math.hypot(...[0, 1, 2].map((k) => Math.max(o.min[k] - w[k], 0, w[k] - o.max[k])));
    const o = objs.reduce((a, x) => (d(x) < d(a) ? x : a));
    b = [0, 1, 2].map((k) => Math.min(b[k], o.min[k])).concat([0, 1, 2].map((k) => Math.max(b[k + 3], o.max[k])));
  }
  viewer.frame(b);
}

$('plan').onclick = () => task('fitting', 'planning…', runPlan, (r) => (r ? 'done' : 'idle'));
$('simulate').onclick = () => task('simulating', 'simulating…', simulate, (r) => (r ? 'done' : 'idle'));

async function openCloudFile(file) {
  await task('loading', `reading ${file.name}`, async () => loadCloud(file, file.name));
}
async function openDictFile(file) {
  await task('loading', `reading ${file.name}`, async () => loadDict(file, file.name));
}
$('cloud-file').onchange = (e) => e.target.files[0] && openCloudFile(e.target.files[0]);
for (const x of SAMPLES) {
  const o = document.createElement('option');
  o.value = x.url;
  o.textContent = x.label;
  $('sample').appendChild(o);
}
$('sample').onchange = (e) => {
  const x = SAMPLES.find((s) => s.url === e.target.value);
  if (!x) return;
  $('camera-pose').value = x.camera ? x.camera.join(' ') : '';
  task('loading', `loading ${x.label}`, async () => loadCloud(await fetchFile(x.url), baseName(x.url)));
};
$('dict-file').onchange = (e) => e.target.files[0] && openDictFile(e.target.files[0]);

// Drag and drop: dictionaries by extension (.json, .bin, .postcard), meshes to Teach, the rest
// as snapshots.
const stage = $('stage');
stage.addEventListener('dragover', (e) => { e.preventDefault(); $('drop').hidden = false; });
stage.addEventListener('dragleave', () => { $('drop').hidden = true; });
stage.addEventListener('drop', async (e) => {
  e.preventDefault();
  $('drop').hidden = true;
  for (const f of e.dataTransfer.files) {
    if (/\.(json|bin|postcard|pc)$/i.test(f.name)) await openDictFile(f);
    else if (view === 'teach' && /\.(obj|stl|ply)$/i.test(f.name)) await teach.openFile(f);
    else await openCloudFile(f);
  }
});

// ---------------------------------------------------------------- dictionary view

const dictView = {
  selected: null,
  pick: null,
  show() {
    const d = review.dict;
    if (!d) return;
    const s = d.summary;
    $('dict-info').innerHTML = `<b>${esc(d.name)}</b>: format ${esc(s.format)} v${s.version}, σ = ${s.sigma} m, ${s.prototypes.length} prototypes from ${s.candidates.length} candidates
      <div class="row"><button id="dl-json">JSON</button><button id="dl-postcard">postcard</button></div>`;
    $('dl-json').onclick = () => download('dictionary.json', d.json, 'application/json');
    $('dl-postcard').onclick = async () => {
      const b = await worker.call('dictPostcard', { json: d.json });
      download('dictionary.postcard', b, 'application/octet-stream');
    };
    const list = $('proto-list');
    list.textContent = '';
    const byCand = new Map();
    s.prototypes.forEach((p, i) => {
      byCand.set(p.provenance.candidate, p.id);
      const li = document.createElement('li');
      const e = s.embeddings.find((x) => x.preshape === p.preshape && x.grip === p.grip && x.opening === p.opening);
      const wide = p.opening !== undefined && p.opening !== STANDARD_OPENING ? `, opened ${Math.round((p.opening * 180) / Math.PI)}°` : '';
      const color = PALETTE[p.provenance.cluster % PALETTE.length];
      li.innerHTML = `<span class="swatch" style="background:${color}"></span>#${p.id} <b>${p.preshape}</b>${p.grip === 'tips' ? ` (fingertips${wide})` : wide ? ` (${wide.slice(2)})` : ''} cluster ${p.provenance.cluster} (${p.provenance.members.length}${e ? ` of ${e.candidates.length}` : ''}): ${esc(p.provenance.demo)}, ${p.provenance.roi} ROI, ${p.points} points`;
      li.dataset.index = i;
      li.onclick = () => this.select(i);
      list.appendChild(li);
    });
    this.pick = embeddingPlot($('plot'), s.embeddings, s.candidates, byCand, (cand, e, i) => this.candidate(cand, e, i, byCand));
    if (s.prototypes.length) this.select(0, false);
  },
  select(i, frame = true) {
    const d = review.dict, p = d.summary.prototypes[i];
    if (!p) return;
    this.selected = i;
    for (const li of $('proto-list').children) li.classList.toggle('on', Number(li.dataset.index) === i);
    viewer.clear('dict/');
    const pts = d.points[i];
    const lines = boxLines(p.finger_boxes);
    const bounds = M.boundsOf(lines).map((v, k) => (k < 3 ? Math.min(v, p.bounds[k]) : Math.max(v, p.bounds[k])));
    viewer.set('dict/points', 'points', { positions: pts, colors: heightColors(pts, 2, 1) }, { size: 3, bounds });
    viewer.set('dict/boxes', 'lines', { positions: lines, color: [0.1, 0.3, 0.8] });
    viewer.set('dict/part-frame', 'lines', axes(0.04));
    viewer.set('dict/grasp-frame', 'lines', axes(0.06), { model: M.poseMatrix(p.wrist_in_part) });
    robot.drawHand('dict/hand', p.wrist_in_part, p.preshape, 0, 0.35, p.opening);
    viewer.setVisible('dict/', view === 'dictionary');
    if (frame && view === 'dictionary') viewer.frame(bounds);
    if (view !== 'dictionary' && !cams.dictionary) {
      const r = Math.hypot(bounds[3] - bounds[0], bounds[4] - bounds[1], bounds[5] - bounds[2]) / 2;
      cams.dictionary = { target: [0, 1, 2].map((k) => (bounds[k] + bounds[k + 3]) / 2), distance: (r / Math.tan(0.4)) * 1.1, yaw: -2.4, pitch: 0.5 };
    }
    this.pick?.(p.provenance.candidate);
    $('candidate-info').innerHTML = `<table class="kv">
      <tr><td>prototype</td><td>#${p.id} (${p.preshape}, ${p.grip === 'tips' ? 'fingertip pinch' : 'pads'})</td></tr>
      <tr><td>from</td><td>${esc(p.provenance.demo)}, ${p.provenance.roi} ROI (candidate ${p.provenance.candidate})</td></tr>
      <tr><td>cluster</td><td>${p.provenance.cluster}: ${p.provenance.members.length} members</td></tr>
      <tr><td>demos</td><td>${p.provenance.member_demos.map(esc).join(', ')}</td></tr>
      <tr><td>grasp</td><td>wrist at ${p.wrist_in_part.slice(0, 3).map((v) => v.toFixed(3)).join(', ')} m in the part frame</td></tr></table>`;
  },
  candidate(cand, e, i, byCand) {
    const s = review.dict.summary, c = s.candidates[cand] || {};
    if (byCand.has(cand)) {
      const k = s.prototypes.findIndex((p) => p.id === byCand.get(cand));
      if (k >= 0) { this.select(k); return; }
    }
    this.pick?.(cand);
    const proto = s.prototypes.find((p) => p.preshape === e.preshape && p.grip === e.grip && p.provenance.cluster === e.labels[i]);
    $('candidate-info').innerHTML = `<table class="kv">
      <tr><td>candidate</td><td>${cand}</td></tr>
      <tr><td>demo</td><td>${esc(c.demo)}</td></tr>
      <tr><td>object</td><td>${esc(c.object)}</td></tr>
      <tr><td>ROI</td><td>${esc(c.roi)} (${c.preshape})</td></tr>
      <tr><td>points</td><td>${c.points}</td></tr>
      <tr><td>embedding</td><td>${e.coords[i].map((v) => v.toFixed(4)).join(', ')}</td></tr>
      <tr><td>cluster</td><td>${e.labels[i]}${proto ? `, prototype #${proto.id}` : ''}</td></tr></table>`;
  },
};

// ---------------------------------------------------------------- teach view

const teach = {
  demos: [],
  shipped: null,
  objects: new Map(), // object path -> {name, file, bytes, g, pose}
  current: null,
  wrist: null,
  q: null,
  learned: null,
  timer: null,
  entered: false,

  async enter() {
    if (this.entered) return;
    this.entered = true;
    await task('loading', 'loading training objects', async () => {
      await this.loadShipped();
      const sel = $('teach-object');
      sel.textContent = '';
      for (const o of [...new Set(this.shipped.demos.map((d) => d.object))]) {
        const opt = document.createElement('option');
        opt.value = o;
        opt.textContent = o.split('/').pop().replace(/\.\w+$/, '').replace(/_/g, ' ');
        sel.appendChild(opt);
      }
      this.buildSliders();
      await this.select(sel.value);
    });
  },

  async loadShipped() {
    if (this.shipped) return this.shipped;
    this.shipped = JSON.parse(await (await fetchFile('assets/demos.json')).text());
    return this.shipped;
  },

  async meshBytes(object) {
    const o = this.objects.get(object);
    if (o?.bytes) return o;
    const file = `assets/${object.replace(/\.obj$/i, '.ply')}`;
    const bytes = await fetchFile(file);
    return { object, file: baseName(file), bytes };
  },

  async select(object) {
    let o = this.objects.get(object);
    if (!o) {
      const m = await this.meshBytes(object);
      const g = await worker.call('loadMesh', { name: object, bytes: m.bytes, file: m.file });
      const demo = this.shipped?.demos.find((d) => d.object === object);
      let pose;
      if (demo) pose = M.poseFromJson(demo.object_pose);
      else {
        const b = g.bounds;
        pose = [0.6 - (b[0] + b[3]) / 2, -(b[1] + b[4]) / 2, -b[2], 1, 0, 0, 0];
      }
      o = { ...m, g, pose, demo };
      this.objects.set(object, o);
    }
    this.current = o;
    viewer.clear('teach/');
    viewer.set('teach/object', 'mesh', { positions: o.g.triangles, normals: o.g.triangleNormals, color: [0.75, 0.72, 0.62] }, { model: M.poseMatrix(o.pose), alpha: 0.55 });
    const wb = M.boundsOf(M.transformPoints(o.pose, o.g.positions));
    if (!this.wrist && o.demo) {
      this.wrist = M.poseFromJson(o.demo.wrist_pose);
      $('teach-preshape').value = o.demo.preshape;
      $('teach-opening').value = String(Math.round(((o.demo.opening ?? STANDARD_OPENING) * 180) / Math.PI));
    } else if (!this.wrist) {
      // Side grasp at mid height, approaching along +x, closing vertically.
      const c = [(wb[0] + wb[3]) / 2, (wb[1] + wb[4]) / 2, (wb[2] + wb[5]) / 2];
      const r = Array.from(wasm.handRotation(Float64Array.from([1, 0, 0]), Float64Array.from([0, 0, 1])));
      const off = M.quatRotate(r, Array.from(wasm.graspCentre($('teach-preshape').value)));
      this.wrist = [c[0] - off[0] - 0.03, c[1] - off[1], c[2] - off[2], ...r];
    }
    this.setSliders();
    viewer.set('teach/floor', 'lines', { positions: grid(wb), color: [0.8, 0.8, 0.8] }, { bounds: wb });
    // Frame the object and the hand around it.
    const fb = [0, 1, 2].map((k) => Math.min(wb[k], this.wrist[k] - 0.12)).concat([0, 1, 2].map((k) => Math.max(wb[k + 3], this.wrist[k] + 0.12)));
    if (view === 'teach') viewer.frame(fb);
    else cams.teach = { target: [0, 1, 2].map((k) => (fb[k] + fb[k + 3]) / 2), distance: (Math.hypot(fb[3] - fb[0], fb[4] - fb[1], fb[5] - fb[2]) / 2 / Math.tan(0.4)) * 1.1, yaw: -2.4, pitch: 0.5 };
    viewer.setVisible('teach/', view === 'teach');
    this.update();
  },

  async openFile(file) {
    await task('loading', `reading ${file.name}`, async () => {
      const bytes = file;
      const g = await worker.call('loadMesh', { name: file.name, bytes });
      const b = g.bounds;
      const pose = [0.6 - (b[0] + b[3]) / 2, -(b[1] + b[4]) / 2, -b[2], 1, 0, 0, 0];
      this.objects.set(file.name, { object: file.name, file: file.name, bytes, g, pose, demo: null });
      const opt = document.createElement('option');
      opt.value = file.name;
      opt.textContent = file.name;
      $('teach-object').appendChild(opt);
      $('teach-object').value = file.name;
      this.wrist = null;
      await this.select(file.name);
    });
  },

  buildSliders() {
    const box = $('sliders');
    box.textContent = '';
    const defs = [['x', -0.4, 1.2, 0.001, 'm'], ['y', -0.6, 0.6, 0.001, 'm'], ['z', -0.2, 0.8, 0.001, 'm'], ['roll', -180, 180, 0.5, '°'], ['pitch', -90, 90, 0.5, '°'], ['yaw', -180, 180, 0.5, '°']];
    for (const [name, lo, hi, step] of defs) {
      const row = document.createElement('label');
      row.className = 'slider';
      row.innerHTML = `<span>${name}</span><input type="range" id="s-${name}" min="${lo}" max="${hi}" step="${step}"><output id="o-${name}"></output>`;
      box.appendChild(row);
      row.querySelector('input').oninput = () => this.fromSliders();
    }
  },

  setSliders() {
    const w = this.wrist;
    const rpy = M.quatToRpy(w.slice(3, 7)).map((v) => (v * 180) / Math.PI);
    const vals = { x: w[0], y: w[1], z: w[2], roll: rpy[0], pitch: rpy[1], yaw: rpy[2] };
    for (const [k, v] of Object.entries(vals)) {
      $(`s-${k}`).value = v;
      $(`o-${k}`).textContent = k.length === 1 ? v.toFixed(3) : v.toFixed(1);
    }
  },

  fromSliders() {
    const g = (k) => Number($(`s-${k}`).value);
    const d = Math.PI / 180;
    this.wrist = [g('x'), g('y'), g('z'), ...M.quatFromRpy(g('roll') * d, g('pitch') * d, g('yaw') * d)];
    for (const k of ['x', 'y', 'z']) $(`o-${k}`).textContent = g(k).toFixed(3);
    for (const k of ['roll', 'pitch', 'yaw']) $(`o-${k}`).textContent = g(k).toFixed(1);
    this.update();
  },

  demo(id) {
    const o = this.current;
    return {
      id: id || 'taught',
      object: o.object,
      object_pose: M.poseToJson(o.pose),
      wrist_pose: M.poseToJson(this.wrist),
      preshape: $('teach-preshape').value,
      grip: $('teach-grip').value,
      ...(this.opening() !== STANDARD_OPENING ? { opening: this.opening() } : {}),
      note: 'placed in the browser viewer',
    };
  },

  /// The preshape opening chosen in the Teach view, radians.
  opening() {
    const deg = Number($('teach-opening').value);
    // Degrees to radians as the core and the rules script convert them, so the same opening
    // groups with theirs when learning.
    return deg === 30 ? STANDARD_OPENING : deg * (Math.PI / 180);
  },

  /// Redraw the hand, the ROIs and (debounced, in the worker) the candidates they cut.
  update() {
    if (!this.current || !this.wrist) return;
    $('teach-result').textContent = '';
    const pre = $('teach-preshape').value, s = Number($('teach-close').value);
    robot.drawHand('teach/hand', this.wrist, pre, s, 0.5, this.opening());
    const model = M.poseMatrix(this.wrist);
    const rois = JSON.parse(wasm.rois(pre));
    const colors = { small: [0.84, 0.15, 0.16], medium: [1.0, 0.5, 0.05], large: [0.12, 0.47, 0.71] };
    for (const r of rois) viewer.set(`teach/roi/${r.name}`, 'lines', { positions: boxLines(aabbBox(r.min, r.max)), color: colors[r.name] }, { model });
    viewer.set('teach/wrist', 'lines', axes(0.05), { model });
    $('teach-arm-status').textContent = '';
    if ($('teach-arm').checked) {
      try {
        this.q = Array.from(wasm.armIk(Float64Array.from(this.wrist), this.q ? Float64Array.from(this.q) : undefined, 0n));
        robot.drawArm('teach/arm', this.q, 0.9);
        $('teach-arm-status').textContent = `joints ${this.q.map((v) => ((v * 180) / Math.PI).toFixed(0)).join(', ')}°`;
      } catch (e) {
        viewer.clear('teach/arm');
        $('teach-arm-status').innerHTML = `<span class="bad">${esc(e.message)}</span>`;
      }
    } else viewer.clear('teach/arm');
    viewer.setVisible('teach/', view === 'teach');
    clearTimeout(this.timer);
    this.timer = setTimeout(() => this.cut(), 120);
  },

  async cut() {
    const o = this.current, seq = (this.cutSeq = (this.cutSeq || 0) + 1);
    try {
      const c = await worker.call('candidates', { name: o.object, demo: this.demo(), seed: 0 });
      if (seq !== this.cutSeq) return;
      const model = M.poseMatrix(this.wrist);
      const colors = { small: [0.84, 0.15, 0.16], medium: [1.0, 0.5, 0.05], large: [0.12, 0.47, 0.71] };
      for (const x of [...c].reverse()) viewer.set(`teach/cand/${x.roi}`, 'points', { positions: new Float32Array(x.points), color: colors[x.roi] }, { model, size: 3 });
      viewer.setVisible('teach/', view === 'teach');
      $('teach-cands').innerHTML = `candidates: ${c.map((x) => `${x.roi} ${x.count}`).join(', ')} points`;
    } catch (e) {
      if (seq !== this.cutSeq) return;
      viewer.clear('teach/cand');
      $('teach-cands').innerHTML = `<span class="bad">${esc(e.message)}</span>`;
    }
  },

  async check() {
    const r = await worker.call('check', { name: this.current.object, demo: this.demo() });
    $('teach-result').innerHTML = checkHtml(r);
    return r;
  },

  async snap() {
    const pre = $('teach-preshape').value;
    const centre = M.transformPoint(this.wrist, Array.from(wasm.graspCentre(pre)));
    const q = this.wrist.slice(3, 7);
    const r = await worker.call('place', {
      name: this.current.object,
      placement: {
        id: 'taught', object: this.current.object, object_pose: M.poseToJson(this.current.pose), preshape: pre,
        grip: $('teach-grip').value,
        target: centre, approach: M.quatRotate(q, [0, 0, 1]), closing_axis: M.quatRotate(q, [1, 0, 0]), note: '',
        // A pinch is snapped with the table (the objects rest on z = 0), as the CLI's rules do.
        ...($('teach-grip').value === 'tips' ? { table_z: 0 } : {}),
        ...(this.opening() !== STANDARD_OPENING ? { opening: this.opening() } : {}),
      },
    });
    this.wrist = M.poseFromJson(r.demo.wrist_pose);
    this.setSliders();
    this.update();
    $('teach-result').innerHTML = `placed: ${checkHtml(r.check)}`;
  },

  add() {
    const o = this.current;
    const stem = o.object.split('/').pop().replace(/\.\w+$/, '');
    let n = this.demos.length + 1, id;
    do { id = `${stem}-${$('teach-preshape').value}-web${n++}`; } while (this.demos.some((d) => d.id === id));
    this.demos.push(this.demo(id));
    this.listDemos();
  },

  listDemos() {
    const list = $('demo-list');
    list.textContent = '';
    this.demos.forEach((d, i) => {
      const li = document.createElement('li');
      li.innerHTML = `${esc(d.id)} <a href="#" title="remove">×</a>`;
      li.onclick = async (e) => {
        if (e.target.tagName === 'A') { e.preventDefault(); this.demos.splice(i, 1); this.listDemos(); return; }
        $('teach-object').value = d.object;
        this.wrist = M.poseFromJson(d.wrist_pose);
        $('teach-preshape').value = d.preshape;
        $('teach-grip').value = d.grip || 'pads';
        $('teach-opening').value = String(Math.round(((d.opening ?? STANDARD_OPENING) * 180) / Math.PI));
        // The demo's object pose, also when its mesh was not loaded yet (select would give it
        // the pose of the first shipped demo on that mesh: an upright box for a flat one).
        await this.select(d.object);
        this.objects.get(d.object).pose = M.poseFromJson(d.object_pose);
        await this.select(d.object);
        this.wrist = M.poseFromJson(d.wrist_pose);
        this.setSliders();
        this.update();
      };
      list.appendChild(li);
    });
    $('teach-learn').disabled = !this.demos.length;
  },

  async learn() {
    if (!this.demos.length) throw new Error('add demos first (or load the shipped ones)');
    const meshes = {};
    for (const o of new Set(this.demos.map((d) => d.object))) {
      const m = this.objects.get(o)?.bytes ? this.objects.get(o) : await this.meshBytes(o);
      meshes[o] = { bytes: m.bytes, file: m.file };
    }
    const demos = { format: 'protograsp-demos', version: 1, provenance: 'taught in the protograsp browser viewer', demos: this.demos };
    const r = await worker.call('learn', { demos, meshes, seed: 0 }, showProgress);
    showProgress(null);
    app.timings.learn = Number(r.seconds.toFixed(2));
    this.learned = r.json;
    $('teach-dl-dict').disabled = false;
    await loadDict(new TextEncoder().encode(r.json), 'learned dictionary');
    status(`learned ${review.dict.summary.prototypes.length} prototypes in ${app.timings.learn} s`);
    return r;
  },
};
app.teach = teach;

function checkHtml(r) {
  const c = r.contacts.map((v, i) => `${['finger 1', 'finger 2', 'thumb'][i]} ${v === null ? '—' : `s=${v.toFixed(2)}`}`).join(', ');
  return `<span class="${r.ok ? 'ok' : 'bad'}">${r.ok ? 'grasp OK' : 'grasp fails'}</span>: ${r.penetrating} samples inside the hand, contacts ${c}, palm clearance ${(r.palm_clearance * 1000).toFixed(1)} mm${r.problems.length ? `<br>${r.problems.map(esc).join('<br>')}` : ''}`;
}

function grid(b) {
  const out = [], cx = (b[0] + b[3]) / 2, cy = (b[1] + b[4]) / 2, s = 0.3, z = Math.min(0, b[2]);
  for (let i = -6; i <= 6; i++) {
    const t = (i / 6) * s;
    out.push(cx - s, cy + t, z, cx + s, cy + t, z, cx + t, cy - s, z, cx + t, cy + s, z);
  }
  return new Float32Array(out);
}

$('teach-object').onchange = (e) => task('loading', 'loading object', async () => { teach.wrist = null; await teach.select(e.target.value); });
$('teach-file').onchange = (e) => e.target.files[0] && teach.openFile(e.target.files[0]);
$('teach-preshape').onchange = () => teach.update();
$('teach-opening').onchange = () => teach.update();
$('teach-close').oninput = () => teach.update();
$('teach-arm').onchange = () => teach.update();
$('teach-check').onclick = () => task('loading', 'checking the grasp', () => teach.check());
$('teach-snap').onclick = () => task('loading', 'placing the grasp', () => teach.snap());
$('teach-add').onclick = () => teach.add();
$('teach-shipped').onclick = () => task('loading', 'loading demos', async () => {
  const s = await teach.loadShipped();
  for (const d of s.demos) if (!teach.demos.some((x) => x.id === d.id)) teach.demos.push(d);
  teach.listDemos();
});
$('teach-learn').onclick = () => task('fitting', 'learning…', () => teach.learn(), (r) => (r ? 'done' : 'idle'));
$('teach-dl-dict').onclick = () => teach.learned && download('dictionary.json', teach.learned, 'application/json');
$('teach-dl-demos').onclick = () => download('demos.json', JSON.stringify({ format: 'protograsp-demos', version: 1, provenance: 'taught in the protograsp browser viewer', demos: teach.demos }, null, 2), 'application/json');
teach.listDemos();

// ---------------------------------------------------------------- start

async function start() {
  const q = new URLSearchParams(location.search);
  if (q.get('seed')) $('seed').value = q.get('seed');
  if (q.get('camera')) $('camera-pose').value = q.get('camera').replace(/,/g, ' ');
  if (q.get('target')) $('target').value = q.get('target').replace(/,/g, ' ');
  legend();
  status('loading robot meshes');
  await robot.preload();
  drawHome();
  const cloudUrl = q.get('cloud') || SAMPLES[0].url, dictUrl = q.get('dict') || DEFAULT_DICT;
  const sample = SAMPLES.find((x) => cloudUrl.endsWith(x.url));
  if (!q.get('camera') && sample?.camera) $('camera-pose').value = sample.camera.join(' ');
  const ok = await task('loading', 'loading snapshot and dictionary', async () => {
    const [c, d] = await Promise.all([fetchFile(cloudUrl), fetchFile(dictUrl)]);
    await Promise.all([loadCloud(c, baseName(cloudUrl)), loadDict(d, baseName(dictUrl))]);
    return true;
  });
  if (q.get('view')) switchView(q.get('view') === 'dict' ? 'dictionary' : q.get('view'));
  if (ok && q.get('fit') === '1') {
    if (!about.fit) { status('this build cannot fit yet'); setState('idle'); return; }
    const r = await task('fitting', 'fitting…', fit, (x) => (x ? 'done' : 'idle'));
    const c = r && q.get('plan') === '1' ? await task('fitting', 'planning…', runPlan, (x) => (x ? 'done' : 'idle')) : null;
    if (c && q.get('simulate') === '1' && c.motion) await task('simulating', 'simulating…', simulate, (x) => (x ? 'done' : 'idle'));
  } else if (ok) status('ready');
}

app.ready = start();
