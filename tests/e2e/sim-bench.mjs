// Time the page's physics module (www/pkg-sim, or the folder given) outside the browser, in
// node: the simulate button's call (`simulateMesh`) on the recorded mug plan
// (web/tests/data/mug_plan.json) and the true mug, as the page makes it, and check that the
// grade equals the native one (web/tests/data/mug_grade.json) exactly.
//
//   node tests/e2e/sim-bench.mjs [PKG_DIR] [RUNS]      (after scripts/build-web)
//
// Prints one line per run (seconds inside the wasm call, and the SHA-256 of the whole answer:
// grade, trace and frames, so that two builds can be compared beyond the grade) and exits
// non-zero when a grade differs from the native one (GRADE=FILE: another recorded grade). `node --cpu-prof tests/e2e/sim-bench.mjs` writes a profile with the wasm functions'
// names (the module keeps its name section).

import { readFileSync } from 'node:fs';
import { createHash } from 'node:crypto';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';

const ROOT = resolve(dirname(fileURLToPath(import.meta.url)), '../..');
const dir = resolve(process.argv[2] || join(ROOT, 'www/pkg-sim'));
const runs = Number(process.argv[3] || 1);
const glue = await import(pathToFileURL(join(dir, 'protograsp_web_sim.js')).href);
const t0 = performance.now();
glue.initSync({ module: readFileSync(join(dir, 'protograsp_web_sim_bg.wasm')) });
console.log(`instantiate: ${((performance.now() - t0) / 1000).toFixed(3)} s`);

const choice = JSON.parse(readFileSync(join(ROOT, 'web/tests/data/mug_plan.json'), 'utf8'));
const exec = JSON.stringify({ grasp: choice.grasp, motion: choice.motion });
const mesh = readFileSync(join(ROOT, 'www/assets/meshes/ycb-novel/mug.ply'));
const coll = readFileSync(join(ROOT, 'www/assets/meshes/ycb-novel/mug_collision.obj'));
const native = JSON.stringify(JSON.parse(readFileSync(process.env.GRADE || join(ROOT, 'web/tests/data/mug_grade.json'), 'utf8')));
let bad = 0;
for (let i = 0; i < runs; i++) {
  const t = performance.now();
  const json = glue.simulateMesh(exec, undefined, mesh, 'mug.ply', coll, 'mug_collision.obj', Float64Array.from([0.6, 0, 0.040652, 1, 0, 0, 0]), 0.118, 0.5);
  const s = (performance.now() - t) / 1000;
  const g = JSON.parse(json).grade;
  const same = JSON.stringify(g) === native;
  if (!same) bad++;
  const sha = createHash('sha256').update(json).digest('hex').slice(0, 16);
  console.log(`run ${i}: ${s.toFixed(3)} s, ${g.steps} steps, ${g.outcome}: ${g.reason}; answer sha256 ${sha}; ${same ? 'equals' : 'DIFFERS from'} ${process.env.GRADE || 'web/tests/data/mug_grade.json'}`);
}
process.exit(bad ? 1 : 0);
