// Web Worker of the simulate button: the physics module (www/pkg-sim, the protograsp-web-sim
// crate: protograsp-grade's rapier3d grading) loaded here only, on the first simulate. One
// operation, `simulate` (see sim.js); progress is reported between its stages (the grading
// itself is one wasm call). The grading is Rust; this file only fetches the object's files.
import init, { simulateMesh, simulateCompleted } from '../pkg-sim/protograsp_web_sim.js';

const ready = init();

async function bytesOf(v, what) {
  if (v instanceof Uint8Array) return v;
  if (v instanceof ArrayBuffer) return new Uint8Array(v);
  if (v instanceof Blob) return new Uint8Array(await v.arrayBuffer());
  if (typeof v === 'string') {
    const r = await fetch(v);
    if (!r.ok) throw new Error(`${what} ${v}: HTTP ${r.status} ${r.statusText}`);
    return new Uint8Array(await r.arrayBuffer());
  }
  throw new Error(`${what}: expected a URL, a Blob or bytes`);
}

self.onmessage = async (e) => {
  const { id, op, args } = e.data;
  const progress = (stage) => self.postMessage({ id, progress: { stage, done: 0, total: 0 } });
  try {
    progress('loading the physics module');
    const t0 = performance.now();
    await ready;
    const loadSeconds = (performance.now() - t0) / 1000;
    if (op !== 'simulate') throw new Error(`unknown operation ${op}`);
    const exec = JSON.stringify(args.execution);
    const start = args.start ? Float64Array.from(args.start) : undefined;
    let json;
    const o = args.object;
    if (o) {
      progress('fetching the object');
      const mesh = await bytesOf(o.mesh, 'object mesh');
      const coll = o.collision ? await bytesOf(o.collision, 'object collision mesh') : undefined;
      progress('simulating (rapier3d): approach, close, lift, hold, shake');
      const t1 = performance.now();
      json = simulateMesh(exec, start, mesh, o.meshName, coll, o.collisionName || '', Float64Array.from(o.pose), o.mass, o.friction);
      self.postMessage({ id, ok: true, result: { json, seconds: (performance.now() - t1) / 1000, loadSeconds } });
    } else {
      const snap = await bytesOf(args.snapshot, 'snapshot');
      progress('simulating (rapier3d) the completed object');
      const t1 = performance.now();
      json = simulateCompleted(exec, start, snap, args.name, args.cameraPose ? Float64Array.from(args.cameraPose) : undefined);
      self.postMessage({ id, ok: true, result: { json, seconds: (performance.now() - t1) / 1000, loadSeconds } });
    }
  } catch (err) {
    self.postMessage({ id, ok: false, error: String(err?.message || err) });
  }
};
