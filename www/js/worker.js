// Web Worker running the wasm core for the page's heavy calls (loading files, preparing and
// fitting snapshots, learning, teaching). A wasm call blocks this worker; progress is posted
// as it happens, and cancellation works two ways (see client.js):
//  * cross-origin isolated page (protograsp serve sends COOP/COEP): the page sets a
//    SharedArrayBuffer flag that the progress callback reads with Atomics.load and returns,
//    so the core stops at its next progress check with a "cancelled" error;
//  * otherwise the page terminates this worker and starts a new one.
import init, * as wasm from '../pkg/protograsp_web.js';

let flag = null;
const meshes = new Map();
const ready = init();

function geometryObject(g) {
  const o = {
    kind: g.kind, positions: g.positions, colors: g.colors ?? null,
    triangles: g.triangles, triangleNormals: g.triangleNormals,
    count: g.count, total: g.total, width: g.width, height: g.height,
    viewpoint: g.viewpoint ? Array.from(g.viewpoint) : null, bounds: Array.from(g.bounds),
  };
  g.free();
  return o;
}

const buffers = (o) => [o.positions, o.colors, o.triangles, o.triangleNormals].filter(Boolean).map((a) => a.buffer);

/// The mesh kept under `name` (a demo's object path); `file` names the bytes' format.
function mesh(name, bytes, file) {
  if (bytes) {
    meshes.get(name)?.free();
    meshes.set(name, wasm.Mesh.load(bytes, file || name));
  }
  const m = meshes.get(name);
  if (!m) throw new Error(`mesh ${name} is not loaded in the worker`);
  return m;
}

const ops = {
  about: () => [JSON.parse(wasm.about())],
  loadGeometry: ({ bytes, name }) => {
    const o = geometryObject(wasm.loadGeometry(bytes, name));
    return [o, buffers(o)];
  },
  loadDict: ({ bytes, name }) => {
    const d = wasm.Dict.parse(bytes, name);
    try {
      const summary = JSON.parse(d.summary());
      const points = [], normals = [];
      for (let i = 0; i < d.length; i++) { points.push(d.points(i)); normals.push(d.normals(i)); }
      const json = d.toJson();
      return [{ summary, points, normals, json }, points.map((p) => p.buffer)];
    } finally { d.free(); }
  },
  dictPostcard: ({ json }) => {
    const d = wasm.Dict.parse(new TextEncoder().encode(json), 'dictionary.json');
    try { const b = d.toPostcard(); return [b, [b.buffer]]; } finally { d.free(); }
  },
  prepare: ({ bytes, name, cameraPose }) => {
    const s = wasm.prepareScene(bytes, name, cameraPose ? Float64Array.from(cameraPose) : undefined);
    const o = { view: JSON.parse(s.view), points: s.points, labels: s.labels };
    s.free();
    return [o, [o.points.buffer, o.labels.buffer]];
  },
  fit: ({ bytes, name, dict, cameraPose, seed }, progress) => {
    const t0 = performance.now();
    const json = wasm.fit(bytes, name, dict, cameraPose ? Float64Array.from(cameraPose) : undefined, BigInt(seed || 0), progress);
    const r = JSON.parse(json);
    r.seconds = (performance.now() - t0) / 1000;
    return [r];
  },
  loadMesh: ({ name, bytes, file }) => {
    const m = mesh(name, bytes, file);
    const o = geometryObject(m.geometry());
    return [o, buffers(o)];
  },
  candidates: ({ name, demo, seed }) => [JSON.parse(wasm.teachCandidates(mesh(name), JSON.stringify(demo), BigInt(seed || 0)))],
  check: ({ name, demo }) => [JSON.parse(wasm.teachCheck(mesh(name), JSON.stringify(demo)))],
  place: ({ name, placement }) => [JSON.parse(wasm.teachPlace(mesh(name), JSON.stringify(placement)))],
  learn: ({ demos, meshes: files, seed, clusters, perturbations }, progress) => {
    const l = new wasm.Learner();
    try {
      for (const [name, m] of Object.entries(files)) l.addMesh(name, m.bytes, m.file);
      const t0 = performance.now();
      const json = l.learn(JSON.stringify(demos), BigInt(seed || 0), clusters || '', perturbations || 0, progress);
      return [{ json, seconds: (performance.now() - t0) / 1000 }];
    } finally { l.free(); }
  },
};

self.onmessage = async (e) => {
  const m = e.data;
  if (m.op === 'init') {
    flag = m.flag ? new Int32Array(m.flag) : null;
    try {
      await ready;
      self.postMessage({ id: m.id, ok: true, result: JSON.parse(wasm.about()) });
    } catch (err) {
      self.postMessage({ id: m.id, ok: false, error: `cannot load the wasm package: ${err.message || err}` });
    }
    return;
  }
  await ready;
  const progress = (stage, done, total) => {
    self.postMessage({ id: m.id, progress: { stage, done, total } });
    return flag ? Atomics.load(flag, 0) !== 0 : false;
  };
  try {
    if (flag) Atomics.store(flag, 0, 0);
    const f = ops[m.op];
    if (!f) throw new Error(`unknown operation ${m.op}`);
    const [result, transfer] = f(m.args || {}, progress);
    self.postMessage({ id: m.id, ok: true, result }, transfer || []);
  } catch (err) {
    self.postMessage({ id: m.id, ok: false, error: String(err && err.message ? err.message : err) });
  }
};
