// Time the page's planning call outside the browser, in node: `planGrasp` of the page's
// module (www/pkg, or the folder given: one thread, as in the page's worker) on snapshots,
// and check each plan against `protograsp plan --json` byte for byte when PROTOGRASP_BIN (or
// target/release/protograsp) exists. The mug's plan is also checked against
// web/tests/data/mug_plan.json.
//
//   node tests/e2e/plan-bench.mjs [PKG_DIR]        (after scripts/build-web)
//
// Snapshots: the shipped mug (its camera), and the real clouds of ../shared/data/clouds
// (milk carton, mOSD learn0 and test31, default camera placement) when present.

import { existsSync, readFileSync } from 'node:fs';
import { spawnSync } from 'node:child_process';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';

const ROOT = resolve(dirname(fileURLToPath(import.meta.url)), '../..');
const dir = resolve(process.argv[2] || join(ROOT, 'www/pkg'));
const glue = await import(pathToFileURL(join(dir, 'protograsp_web.js')).href);
glue.initSync({ module: readFileSync(join(dir, 'protograsp_web_bg.wasm')) });
const dict = readFileSync(join(ROOT, 'www/assets/dictionary.json'));
const shared = join(ROOT, '..', 'shared', 'data', 'clouds');
const CAMERA = [0.15, 0.0, 0.75, 0.199262, -0.67845, 0.67845, -0.199262];
const snaps = [
  { file: join(ROOT, 'www/assets/mug_snapshot.pcd'), camera: CAMERA, recorded: join(ROOT, 'web/tests/data/mug_plan.json') },
  { file: join(shared, 'pcl-test/milk_cartoon_all_small_clorox.pcd'), camera: null },
  { file: join(shared, 'mosd/learn0.pcd'), camera: null },
  { file: join(shared, 'mosd/test31.pcd'), camera: null },
].filter((s) => existsSync(s.file));
const cli = [process.env.PROTOGRASP_BIN, process.env.CARGO_TARGET_DIR && join(process.env.CARGO_TARGET_DIR, 'release/protograsp'), join(ROOT, 'target/release/protograsp')]
  .filter(Boolean).find(existsSync);
let bad = 0;
for (const s of snaps) {
  const name = s.file.split('/').pop();
  const t = performance.now();
  const json = glue.planGrasp(readFileSync(s.file), name, dict, s.camera ? Float64Array.from(s.camera) : undefined, 0n, undefined, undefined, undefined);
  const sec = (performance.now() - t) / 1000;
  const notes = [];
  if (s.recorded) {
    const same = readFileSync(s.recorded, 'utf8') === json;
    notes.push(`${same ? 'equals' : 'DIFFERS from'} ${s.recorded.slice(ROOT.length + 1)}`);
    if (!same) bad++;
  }
  if (cli) {
    const args = ['plan', s.file, '--dict', join(ROOT, 'www/assets/dictionary.json'), '--seed', '0', '--json', ...(s.camera ? [`--camera-pose=${s.camera.join(',')}`] : [])];
    const out = spawnSync(cli, args, { encoding: 'utf8', maxBuffer: 1 << 28 });
    const same = out.stdout.trim() === `{"choice":${json}}`;
    notes.push(`${same ? 'equals' : 'DIFFERS from'} protograsp plan --json`);
    if (!same) bad++;
  }
  console.log(`${name}: ${sec.toFixed(3)} s, ${JSON.parse(json).verdict}; ${notes.join(', ')}`);
}
process.exit(bad ? 1 : 0);
