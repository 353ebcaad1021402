// End-to-end test of the browser viewer in a real headless Chromium (Debian's /usr/bin/chromium,
// driven by playwright-core; no browser download).
//
//   node tests/e2e/viewer.mjs            (after scripts/build-web; from anywhere)
//
// Serves www/ with `protograsp serve` when the binary has that subcommand (PROTOGRASP_BIN, or
// target/release/protograsp), else with `python3 -m http.server`; opens
// index.html?cloud=...&dict=...&fit=1, waits for data-state "done", checks the fit result and
// that the canvas is not blank (pixels read back), exercises bad input (not a cloud, a file
// over 200 MB, a dictionary of another version), cancellation, the Dictionary and Teach views,
// saves screenshots under target/e2e/ and prints their paths and the measured figures
// (target/e2e/metrics.json). E2E_LEARN=1 also learns the shipped demos in the page.

import { chromium } from 'playwright-core';
import { spawn, spawnSync } from 'node:child_process';
import { existsSync, mkdirSync, readFileSync, statSync, writeFileSync } from 'node:fs';
import { dirname, join, resolve } from 'node:path';
import { fileURLToPath } from 'node:url';

const ROOT = resolve(dirname(fileURLToPath(import.meta.url)), '../..');
const WWW = join(ROOT, 'www');
const OUT = join(ROOT, 'target', 'e2e');
const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';
const CAMERA = '0.15,0.0,0.75,0.199262,-0.67845,0.67845,-0.199262';
mkdirSync(OUT, { recursive: true });

let failures = 0;
function check(cond, what, detail = '') {
  console.log(`${cond ? 'ok  ' : 'FAIL'} ${what}${detail ? `: ${detail}` : ''}`);
  if (!cond) failures++;
}

if (!existsSync(join(WWW, 'pkg', 'protograsp_web_bg.wasm'))) {
  console.error('www/pkg is missing: run scripts/build-web first');
  process.exit(2);
}

/// Start a static server on a free port; resolves to { url, proc, kind }. In order:
/// `protograsp serve` (PROTOGRASP_BIN or target/release/protograsp, when it has the
/// subcommand), the same server as `cargo run -p protograsp-web --example serve` (its binary
/// under CARGO_TARGET_DIR or target/), else python3's http.server (no cross-origin isolation).
function serverCommand() {
  const targets = [process.env.CARGO_TARGET_DIR, join(ROOT, 'target')].filter(Boolean);
  if (process.env.E2E_PYTHON !== '1') {
    const bins = [process.env.PROTOGRASP_BIN, ...targets.map((t) => join(t, 'release/protograsp'))].filter(Boolean);
    const bin = bins.find((b) => {
      if (!existsSync(b)) return false;
      const h = spawnSync(b, ['serve', '--help'], { encoding: 'utf8' });
      return h.status === 0 && /--port/.test(h.stdout);
    });
    if (bin) return [bin, ['serve', '--port', '0', '--root', WWW], 'protograsp serve'];
    const ex = targets.map((t) => join(t, 'release/examples/serve')).find(existsSync);
    if (ex) return [ex, ['--port', '0', '--root', WWW], 'serve.rs (example binary)'];
  }
  return ['python3', ['-u', '-c', "import http.server as h, socketserver as s, functools as f, sys\n" +
    "class Q(h.SimpleHTTPRequestHandler):\n    def log_message(self, *a): pass\n" +
    "H = f.partial(Q, directory=sys.argv[1])\n" +
    "Q.extensions_map['.wasm'] = 'application/wasm'\n" +
    "srv = s.ThreadingTCPServer(('127.0.0.1', 0), H)\n" +
    "print(f'serving http://127.0.0.1:{srv.server_address[1]}/', flush=True)\nsrv.serve_forever()", WWW], 'python3 http.server'];
}

function serve() {
  const [cmd, args, kind] = serverCommand();
  return new Promise((ok, fail) => {
    const proc = spawn(cmd, args, { stdio: ['ignore', 'pipe', 'inherit'] });
    let buf = '';
    proc.stdout.on('data', (d) => {
      buf += d;
      const m = buf.match(/^serving (http:\/\/127\.0\.0\.1:\d+\/)/);
      if (m) ok({ url: m[1], proc, kind });
    });
    proc.on('exit', (c) => fail(new Error(`${kind} exited with ${c}`)));
    setTimeout(() => fail(new Error(`${kind} did not start`)), 15000);
  });
}

const server = await serve();
console.log(`server: ${server.kind} at ${server.url}`);
const browser = await chromium.launch({
  executablePath: CHROMIUM,
  headless: true,
  args: ['--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-component-update', '--disable-sync', '--no-first-run', '--use-angle=swiftshader', '--enable-unsafe-swiftshader'],
});
const metrics = { server: server.kind };

try {
  const page = await browser.newPage({ viewport: { width: 1280, height: 800 } });
  const errors = [];
  page.on('pageerror', (e) => errors.push(`pageerror: ${e.message}`));
  page.on('console', (m) => {
    if (m.type() === 'error') errors.push(`console: ${m.text()}`);
    if (process.env.E2E_VERBOSE) console.log(`[page ${m.type()}] ${m.text()}`);
  });
  page.on('pageerror', (e) => { if (process.env.E2E_VERBOSE) console.log(`[page error] ${e.stack || e.message}`); });
  const state = () => page.evaluate(() => document.body.dataset.state);
  const waitState = (states, timeout = 120000) => page.waitForFunction((s) => s.includes(document.body.dataset.state), states, { timeout, polling: 100 });

  // ---- Review: load both, fit, check the result and the pixels.
  const t0 = Date.now();
  await page.goto(`${server.url}index.html?cloud=assets/mug_snapshot.pcd&dict=assets/dictionary.json&fit=1&camera=${CAMERA}`);
  const fitAvailable = await page.waitForFunction(() => window.protograsp?.about, null, { timeout: 30000 }).then(() => page.evaluate(() => window.protograsp.about.fit));
  metrics.crossOriginIsolated = await page.evaluate(() => self.crossOriginIsolated);
  if (fitAvailable) {
    await waitState(['done', 'error']);
    const s = await state();
    const msg = await page.evaluate(() => document.getElementById('message-text').textContent);
    check(s === 'done', 'fit reaches state done', s === 'done' ? '' : msg);
    const r = await page.evaluate(() => window.protograsp.lastResult);
    check(r && Array.isArray(r.prototypes) && r.prototypes.length === 5, 'result lists the 5 prototypes', r ? `${r.prototypes?.length}` : 'no result');
    const b = r?.best;
    check(!!b, 'a best grasp', b ? '' : r?.reason);
    if (b) {
      check(Number.isInteger(b.prototype) && ['parallel', 'cylindric'].includes(b.preshape), 'best has prototype and preshape', `#${b.prototype} ${b.preshape}`);
      check(Number.isFinite(b.score), 'best score is finite', String(b.score));
      check(Array.isArray(b.joints) && b.joints.length === 7 && b.joints.every(Number.isFinite), 'best has 7 joint angles');
      const q = b.wrist_pose.quaternion_wxyz;
      check(b.wrist_pose.position.length === 3 && Math.abs(Math.hypot(...q) - 1) < 1e-6, 'wrist pose is a rigid pose');
      check(Object.keys(b.hand_joints).length === 8, 'hand joints by name', Object.keys(b.hand_joints).join(' '));
      check(b.flange_to_palm && b.flange_to_palm.position.length === 3, 'flange_to_palm present');
      // The mug stands at (0.6, 0, 0.04): the wrist must be within 30 cm of it.
      const p = b.wrist_pose.position;
      check(Math.hypot(p[0] - 0.6, p[1], p[2] - 0.04) < 0.3, 'wrist near the mug', p.map((v) => v.toFixed(3)).join(', '));
    }
    // The CLI on the same files and seed gives the same numbers (when it is built).
    const cli = [process.env.PROTOGRASP_BIN, process.env.CARGO_TARGET_DIR && join(process.env.CARGO_TARGET_DIR, 'release/protograsp'), join(ROOT, 'target/release/protograsp')]
      .filter(Boolean).find((b) => existsSync(b) && spawnSync(b, ['fit', '--help']).status === 0);
    if (cli && r) {
      const out = spawnSync(cli, ['fit', join(WWW, 'assets/mug_snapshot.pcd'), '--dict', join(WWW, 'assets/dictionary.json'), '--camera-pose', CAMERA, '--seed', '0', '--json'], { encoding: 'utf8' });
      let c = null;
      try { c = JSON.parse(out.stdout); } catch { /* reported below */ }
      const scores = (x) => JSON.stringify(x.prototypes.map((p) => [p.prototype, p.score]));
      check(c && scores(c) === scores(r) && JSON.stringify(c.best) === JSON.stringify(r.best), 'the page fits exactly as `protograsp fit --json`', c ? '' : out.stderr.slice(0, 200));
    } else console.log('note: no protograsp binary with `fit`: the comparison with the CLI is skipped');
    const t = await page.evaluate(() => window.protograsp.timings);
    // First paint: the browser's first-contentful-paint entry (the page and its panel), the
    // main thread's wasm ready, and the first frame with the snapshot drawn.
    metrics.firstContentfulPaintMs = await page.evaluate(() => Math.round(performance.getEntriesByName('first-contentful-paint')[0]?.startTime ?? NaN));
    metrics.wasmReadyMs = t.wasmReady;
    Object.assign(metrics, { firstRenderMs: t.firstRender, fitSeconds: t.fit, fitWasmSeconds: t.fitWasm, longTasksWhileFitting: t.fitLongTasks, pageLoadToDoneMs: Date.now() - t0 });
  } else {
    console.log('note: this build has no fit_snapshot; checking the Dictionary view instead');
    await waitState(['idle', 'error']);
    check(await state() === 'idle', 'page loads to idle');
  }
  const coverage = await page.evaluate(() => window.protograsp.viewer.coverage());
  check(coverage > 0.02, 'canvas is not blank', `${(coverage * 100).toFixed(1)} % of pixels drawn`);
  metrics.reviewCoverage = Number(coverage.toFixed(4));
  let shot = join(OUT, 'viewer-review.png');
  await page.screenshot({ path: shot });
  console.log(`screenshot: ${shot}`);

  // ---- Dictionary view: prototypes listed, embedding plotted, a click shows a candidate.
  await page.click('nav button[data-tab=dictionary]');
  const nProto = await page.locator('#proto-list li').count();
  const nDots = await page.locator('#plot circle').count();
  check(nProto === 5, 'dictionary lists 5 prototypes', String(nProto));
  check(nDots === 96, 'embedding plot has the 96 candidates', String(nDots));
  await page.locator('#plot circle:not([stroke="#000"])').last().dispatchEvent('click');
  const info = await page.locator('#candidate-info').textContent();
  check(/candidate/.test(info) && /demo/.test(info), 'clicking a candidate shows it', info.slice(0, 60));
  await page.click('#proto-list li:nth-child(2)');
  const dcov = await page.evaluate(() => window.protograsp.viewer.coverage());
  check(dcov > 0.01, 'prototype drawn', `${(dcov * 100).toFixed(1)} %`);
  shot = join(OUT, 'viewer-dictionary.png');
  await page.screenshot({ path: shot });
  console.log(`screenshot: ${shot}`);

  // ---- Teach view: object, ROIs, candidates, check.
  await page.click('nav button[data-tab=teach]');
  await page.waitForFunction(() => /candidates:/.test(document.getElementById('teach-cands').textContent), null, { timeout: 60000 });
  check(true, 'teach view cuts the three candidates', await page.locator('#teach-cands').textContent());
  await page.click('#teach-check');
  await page.waitForFunction(() => /grasp (OK|fails)/.test(document.getElementById('teach-result').textContent), null, { timeout: 60000 });
  const chk = await page.locator('#teach-result').textContent();
  check(/grasp OK/.test(chk), 'the shipped demo checks OK', chk.slice(0, 80));
  await page.click('#teach-add');
  check(await page.locator('#demo-list li').count() === 1, 'demo added to the list');
  shot = join(OUT, 'viewer-teach.png');
  await page.screenshot({ path: shot });
  console.log(`screenshot: ${shot}`);
  if (process.env.E2E_LEARN === '1') {
    await page.click('#demo-list li a'); // the demo added above: learn the shipped 32 only
    await page.click('#teach-shipped');
    await page.waitForFunction(() => document.querySelectorAll('#demo-list li').length === 32);
    const tl = Date.now();
    await page.click('#teach-learn');
    await waitState(['done', 'error'], 600000);
    const n = await page.evaluate(() => window.protograsp.review.dict?.summary.prototypes.length);
    check(await state() === 'done' && n >= 2, 'learns a dictionary in the page', `${n} prototypes in ${(Date.now() - tl) / 1000} s`);
    metrics.learnSeconds = await page.evaluate(() => window.protograsp.timings.learn);
    // The same demos and seed give the CLI's dictionary: target/dictionary.json when CI's main
    // job wrote it (`protograsp learn data/demos.json --out target/dictionary.json`), else the
    // shipped www/assets/dictionary.json.
    const learned = await page.evaluate(() => window.protograsp.teach.learned);
    const shippedPath = join(WWW, 'assets/dictionary.json'), freshPath = join(ROOT, 'target/dictionary.json');
    const refPath = existsSync(freshPath) ? freshPath : shippedPath;
    const same = { identical: readFileSync(refPath, 'utf8') === learned, reference: refPath };
    check(same.identical, 'the page learns exactly the CLI dictionary', refPath);
    if (refPath === freshPath && readFileSync(shippedPath, 'utf8') !== learned) {
      console.log('note: www/assets/dictionary.json differs from what this build learns: regenerate it (see www/assets/README.md)');
    }
    metrics.learnedIdenticalToCli = same.identical;
  }

  // ---- The real Kinect cloud (PCL test data, rgb) loads and draws.
  await page.click('nav button[data-tab=review]');
  await page.selectOption('#sample', 'assets/milk_cartoon_all_small_clorox.pcd');
  await waitState(['idle', 'error'], 60000);
  check(await state() === 'idle', 'the real Kinect cloud loads', (await page.locator('#loaded').textContent()).slice(0, 120));
  check(await page.evaluate(() => window.protograsp.viewer.coverage()) > 0.02, 'and is drawn');
  shot = join(OUT, 'viewer-kinect.png');
  await page.screenshot({ path: shot });
  console.log(`screenshot: ${shot}`);
  if (fitAvailable && process.env.E2E_KINECT_FIT === '1') {
    await page.evaluate(() => document.getElementById('fit').click());
    await waitState(['done', 'error']);
    console.log(`note: fit on the Kinect cloud: ${await state()}: ${await page.locator('#status-text').textContent()} ${await page.locator('#message-text').textContent()}`);
  }
  await page.selectOption('#sample', 'assets/mug_snapshot.pcd');
  await waitState(['idle', 'error'], 60000);

  // ---- Bad input leaves the page usable.
  await page.click('nav button[data-tab=review]');
  await page.setInputFiles('#cloud-file', { name: 'notes.pcd', mimeType: 'text/plain', buffer: Buffer.from('hello, not a cloud\n') });
  await waitState(['error'], 20000);
  let msg = await page.locator('#message-text').textContent();
  check(/notes\.pcd/.test(msg), 'a file that is not a cloud gives a clear message', msg);
  await page.setInputFiles('#dict-file', { name: 'old.json', mimeType: 'application/json', buffer: Buffer.from('{"format": "protograsp-dictionary", "version": 99, "prototypes": []}') });
  await page.waitForFunction(() => /version/.test(document.getElementById('message-text').textContent), null, { timeout: 20000 });
  msg = await page.locator('#message-text').textContent();
  check(/version 99|version Some\(99\)/.test(msg), 'a dictionary of another version is refused', msg);
  await page.evaluate(() => {
    const dt = new DataTransfer();
    dt.items.add(new File([new Uint8Array(201e6)], 'huge.pcd'));
    document.getElementById('stage').dispatchEvent(new DragEvent('drop', { dataTransfer: dt, bubbles: true, cancelable: true }));
  });
  await page.waitForFunction(() => /200 MB/.test(document.getElementById('message-text').textContent), null, { timeout: 20000 });
  check(true, 'a file over 200 MB is refused', await page.locator('#message-text').textContent());
  // Still usable: the last good snapshot and dictionary are kept, fitting works again, and
  // can be cancelled.
  if (fitAvailable) {
    check(!(await page.isDisabled('#fit')), 'fit button still enabled after bad input');
    // Software GL (SwiftShader) takes most of a second per frame here: let pending frames
    // finish, and click through the DOM so Playwright does not wait for stable frames.
    const quiet = async () => {
      await page.waitForFunction(() => !window.protograsp.viewer.dirty, null, { polling: 50 });
      await page.waitForTimeout(1000);
    };
    await quiet();
    await page.evaluate(() => document.getElementById('fit').click());
    await page.waitForFunction(() => /fitting prototypes/.test(document.getElementById('status-text').textContent), null, { timeout: 20000, polling: 10 });
    const tc = Date.now();
    await page.evaluate(() => document.getElementById('cancel').click());
    await waitState(['idle', 'done'], 10000).catch(() => {});
    const st = await state();
    check(st === 'idle' && /cancelled/.test(await page.locator('#status-text').textContent()), 'fit can be cancelled', `${st} after ${Date.now() - tc} ms (${metrics.crossOriginIsolated ? 'shared flag' : 'worker restart'})`);
    metrics.cancelMs = Date.now() - tc;
    // A fit on a quiet page: the main-thread long tasks while the worker fits.
    await quiet();
    await page.evaluate(() => document.getElementById('fit').click());
    await waitState(['done', 'error']);
    check(await state() === 'done', 'fit again after cancel');
    const t = await page.evaluate(() => window.protograsp.timings);
    Object.assign(metrics, { quietFitSeconds: t.fit, quietFitWasmSeconds: t.fitWasm, quietFitLongTasks: t.fitLongTasks });
    check(t.fitLongTasks.every((l) => l.duration <= 100), 'no main-thread long task over 100 ms while fitting', JSON.stringify(t.fitLongTasks));
  }
  check(errors.length === 0, 'no page errors', errors.join(' | '));
} finally {
  await browser.close();
  server.proc.kill();
}

const wasm = join(WWW, 'pkg', 'protograsp_web_bg.wasm');
metrics.bundleBytes = statSync(wasm).size;
writeFileSync(join(OUT, 'metrics.json'), JSON.stringify(metrics, null, 2));
console.log(`metrics: ${JSON.stringify(metrics)}`);
console.log(`metrics file: ${join(OUT, 'metrics.json')}`);
console.log(failures ? `${failures} check(s) failed` : 'all checks passed');
process.exit(failures ? 1 : 0);
