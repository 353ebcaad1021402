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
// then, on a second page with plan=1 and the true mug (object=...), checks the plan against the
// native one and `protograsp plan --json`, clicks through the candidates, plays and scrubs the
// motion, presses simulate and checks the outcome shown equals the native grade
// (web/tests/data/mug_grade.json); saves screenshots under target/e2e/ and prints their paths
// and the measured figures (target/e2e/metrics.json). E2E_LEARN=1 also learns the shipped
// demos in the page; E2E_PLANS=1 compares the page's plans with `protograsp plan --json` on
// six snapshots (three rendered, one of them with two objects, planned with and without
// `--target`; three real clouds from ../shared/data/clouds) and checks the page's &target=
// link parameter and its target picker against `protograsp plan --target`.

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
  const requests = [];
  page.on('request', (r) => requests.push(r.url()));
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
    check(r && Array.isArray(r.prototypes) && r.prototypes.length === 7, 'result lists the 7 prototypes', r ? `${r.prototypes?.length}` : 'no result');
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
  check(nProto === 7, 'dictionary lists 7 prototypes', String(nProto));
  check(nDots === 114, 'embedding plot has the 114 candidates', String(nDots));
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
    await page.click('#demo-list li a'); // the demo added above: learn the shipped 38 only
    await page.click('#teach-shipped');
    await page.waitForFunction(() => document.querySelectorAll('#demo-list li').length === 38);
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
    // A shipped fingertip pinch opens with its grip, and snapping it keeps the hand above the
    // table: the page's place is the CLI's teach (the same demo comes back).
    await page.click('nav button[data-tab=teach]');
    // (on the item itself: a click at its centre may land on its remove link)
    await page.evaluate(() => [...document.querySelectorAll('#demo-list li')].find((li) => li.textContent.startsWith('sugar-flat-parallel-1 ')).click());
    await page.waitForFunction(() => document.getElementById('teach-grip').value === 'tips', null, { timeout: 30000 });
    await page.click('#teach-snap');
    await page.waitForFunction(() => /placed: .*grasp (OK|fails)/.test(document.getElementById('teach-result').textContent), null, { timeout: 60000 });
    const snapped = await page.locator('#teach-result').textContent();
    check(/grasp OK/.test(snapped), 'a shipped pinch snaps with the table and checks OK', snapped.slice(0, 80));
    const wrist = await page.evaluate(() => Array.from(window.protograsp.teach.wrist));
    const shippedDemo = JSON.parse(readFileSync(join(ROOT, 'data/demos.json'), 'utf8')).demos.find((d) => d.id === 'sugar-flat-parallel-1');
    const dz = Math.abs(wrist[2] - shippedDemo.wrist_pose.position[2]);
    check(dz < 1.5e-3, 'and lands where `protograsp teach` put it', `wrist z ${wrist[2].toFixed(4)} vs ${shippedDemo.wrist_pose.position[2].toFixed(4)}`);
    // A shipped wide pinch opens at its 75 degrees, is drawn and snapped at it, and lands where
    // `protograsp teach` put it (at 30 degrees the hand would sit lower and fail the check).
    await page.evaluate(() => [...document.querySelectorAll('#demo-list li')].find((li) => li.textContent.startsWith('sugar-flat-parallel-3 ')).click());
    await page.waitForFunction(() => document.getElementById('teach-opening').value === '75', null, { timeout: 30000 });
    await page.click('#teach-snap');
    await page.waitForFunction(() => /placed: .*grasp (OK|fails)/.test(document.getElementById('teach-result').textContent), null, { timeout: 60000 });
    const wideSnap = await page.locator('#teach-result').textContent();
    const wideDemo = JSON.parse(readFileSync(join(ROOT, 'data/demos.json'), 'utf8')).demos.find((d) => d.id === 'sugar-flat-parallel-3');
    const wideWrist = await page.evaluate(() => Array.from(window.protograsp.teach.wrist));
    const wdz = Math.abs(wideWrist[2] - wideDemo.wrist_pose.position[2]);
    check(/grasp OK/.test(wideSnap) && wdz < 1.5e-3, 'a shipped 75-degree pinch snaps and checks OK at its opening', `${wideSnap.slice(0, 60)}; wrist z ${wideWrist[2].toFixed(4)} vs ${wideDemo.wrist_pose.position[2].toFixed(4)}`);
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

  // ---- The plan the robot executes: plan=1 on the rendered mug, the candidates, the motion,
  // and the simulation on the true mug (issue 12 part 3).
  check(!requests.some((u) => /pkg-sim|sim-worker|sim\.js/.test(u)), 'the physics module is not fetched until simulate is pressed', requests.filter((u) => /sim/.test(u)).join(' '));
  if (fitAvailable) {
    const MUG_OBJECT = 'object=assets/meshes/ycb-novel/mug.ply&object_collision=assets/meshes/ycb-novel/mug_collision.obj&object_pose=0.6,0,0.040652,1,0,0,0&object_mass=0.118&object_friction=0.5';
    const pp = await browser.newPage({ viewport: { width: 1280, height: 800 } });
    const perrors = [];
    pp.on('pageerror', (e) => perrors.push(`pageerror: ${e.message}`));
    pp.on('console', (m) => { if (m.type() === 'error') perrors.push(`console: ${m.text()}`); });
    const pstate = () => pp.evaluate(() => document.body.dataset.state);
    const pwait = (states, timeout) => pp.waitForFunction((s) => s.includes(document.body.dataset.state) && window.protograsp?.plan?.choice !== undefined, states, { timeout, polling: 200 });
    await pp.goto(`${server.url}index.html?cloud=assets/mug_snapshot.pcd&dict=assets/dictionary.json&fit=1&plan=1&camera=${CAMERA}&${MUG_OBJECT}`);
    await pp.waitForFunction(() => window.protograsp?.plan?.choice || document.body.dataset.state === 'error', null, { timeout: 900000, polling: 500 });
    await pwait(['done', 'error'], 60000);
    const pmsg = await pp.evaluate(() => document.getElementById('message-text').textContent);
    check(await pstate() === 'done', 'plan=1 plans after the fit', pmsg);
    const lr = await pp.evaluate(() => window.protograsp.lastResult);
    const planJson = lr?.planJson;
    const recorded = readFileSync(join(ROOT, 'web/tests/data/mug_plan.json'), 'utf8');
    check(planJson === recorded, 'the page plans the mug exactly as the native build (web/tests/data/mug_plan.json)', planJson ? `${planJson.length} vs ${recorded.length} bytes` : 'no plan');
    check(Array.isArray(lr?.prototypes) && lr.plan?.verdict, 'lastResult carries the fit and the plan');
    const cliPlan = [process.env.PROTOGRASP_BIN, process.env.CARGO_TARGET_DIR && join(process.env.CARGO_TARGET_DIR, 'release/protograsp'), join(ROOT, 'target/release/protograsp')]
      .filter(Boolean).find((b) => existsSync(b) && spawnSync(b, ['plan', '--help']).status === 0);
    if (cliPlan && planJson) {
      const out = spawnSync(cliPlan, ['plan', join(WWW, 'assets/mug_snapshot.pcd'), '--dict', join(WWW, 'assets/dictionary.json'), '--camera-pose', CAMERA, '--seed', '0', '--json'], { encoding: 'utf8', maxBuffer: 1 << 28 });
      check(out.stdout.trim() === `{"choice":${planJson}}`, 'the page plans exactly as `protograsp plan --json`', out.status ? out.stderr.slice(0, 200) : '');
    } else console.log('note: no protograsp binary with `plan`: the comparison with the CLI is skipped');
    const choice = lr.plan;
    const nCand = await pp.locator('#cand-list li').count();
    check(nCand === choice.candidates.length && nCand > 1, 'the candidates are listed with their verdicts', `${nCand} listed, ${choice.candidates.length} in the plan`);
    const shownText = await pp.locator('#choice').textContent();
    check(shownText.includes(choice.verdict === 'grasp' ? 'grasp' : 'no grasp') && shownText.includes(`candidate ${choice.chosen}`), 'the chosen grasp is shown with its verdict', shownText.slice(0, 120));
    // Click another candidate (one with a motion), then the chosen one again.
    const other = choice.candidates.findIndex((c, i) => i !== choice.chosen && c.preview.motion);
    if (other >= 0) {
      await pp.evaluate((i) => document.querySelector(`#cand-list li[data-index="${i}"]`).click(), other);
      const sh = await pp.evaluate(() => window.protograsp.plan.shown.index);
      const on = await pp.evaluate(() => document.querySelector('#cand-list li.on')?.dataset.index);
      check(sh === other && Number(on) === other, 'clicking a candidate shows it', `candidate ${other}: ${choice.candidates[other].preview.outcome}`);
    }
    await pp.evaluate((i) => document.querySelector(`#cand-list li[data-index="${i}"]`).click(), choice.chosen);
    check(await pp.evaluate(() => window.protograsp.plan.shown.index) === choice.chosen, 'and the chosen one again');
    // Play the motion to its end, then scrub through it: every phase is drawn.
    const dur = await pp.evaluate(() => window.protograsp.motionPlayer.duration);
    await pp.evaluate(() => document.getElementById('motion-play').click());
    await pp.waitForFunction(() => !window.protograsp.motionPlayer.playing, null, { timeout: 60000 + dur * 3000, polling: 200 });
    const played = await pp.evaluate(() => ({ t: window.protograsp.motionPlayer.t, d: window.protograsp.motionPlayer.duration }));
    check(played.d > 1 && Math.abs(played.t - played.d) < 1e-9, 'the motion plays to its end', `${played.d.toFixed(1)} s`);
    const phases = await pp.evaluate(() => {
      const r = document.getElementById('motion-scrub'), seen = new Set();
      for (let k = 0; k <= 400; k++) {
        r.value = String(k / 400);
        r.dispatchEvent(new Event('input'));
        seen.add(document.getElementById('motion-phase').textContent.split(' · ')[0]);
      }
      return [...seen];
    });
    const want = ['to pre-grasp', 'approach', 'closing', ...(choice.motion.lift_path.length ? ['lift'] : [])];
    check(want.every((p) => phases.includes(p)), 'scrubbing shows pre-grasp, approach, closing and lift', phases.join(', '));
    shot = join(OUT, 'viewer-plan.png');
    await pp.screenshot({ path: shot });
    console.log(`screenshot: ${shot}`);
    // Simulate: the outcome shown is the native grade of the same task.
    const simReq = [];
    pp.on('request', (r) => simReq.push(r.url()));
    await pp.evaluate(() => document.getElementById('simulate').click());
    await pp.waitForFunction(() => ['done', 'error'].includes(document.body.dataset.state) && (window.protograsp.lastResult?.simulation || document.body.dataset.state === 'error'), null, { timeout: 600000, polling: 200 });
    const smsg = await pp.evaluate(() => document.getElementById('message-text').textContent);
    check(await pstate() === 'done', 'simulate runs', smsg);
    check(simReq.some((u) => /pkg-sim\/protograsp_web_sim_bg\.wasm/.test(u)), 'the physics module is fetched on the first simulate');
    const sim = await pp.evaluate(() => window.protograsp.lastResult.simulation);
    const native = JSON.parse(readFileSync(join(ROOT, 'web/tests/data/mug_grade.json'), 'utf8'));
    const shownOutcome = await pp.locator('#sim-outcome').textContent().catch(() => '');
    const shownReason = await pp.locator('#sim-reason').textContent().catch(() => '');
    check(sim?.object === 'mesh', 'the true mug is simulated', sim?.note);
    check(shownOutcome === native.outcome && shownReason === native.reason, 'the outcome shown is the native grade of the same task (web/tests/data/mug_grade.json)', `page: ${shownOutcome}: ${shownReason}; native: ${native.outcome}: ${native.reason}`);
    check(sim && JSON.stringify(sim.grade.measures) === JSON.stringify(native.measures) && sim.grade.steps === native.steps, 'and its measures are the native ones exactly', sim ? JSON.stringify(sim.grade.measures).slice(0, 100) : '');
    // Play the simulation: the object's motion.
    await pp.evaluate(() => document.getElementById('sim-play').click());
    const sdur = await pp.evaluate(() => window.protograsp.simPlayer.duration);
    await pp.waitForFunction(() => !window.protograsp.simPlayer.playing, null, { timeout: 60000 + sdur * 3000, polling: 200 });
    const sp = await pp.evaluate(() => ({ t: window.protograsp.simPlayer.t, d: window.protograsp.simPlayer.duration, phase: document.getElementById('sim-phase').textContent }));
    check(sp.d > 1 && Math.abs(sp.t - sp.d) < 1e-9, 'the simulation plays to its end', `${sp.d.toFixed(1)} s: ${sp.phase}`);
    check(await pp.evaluate(() => window.protograsp.viewer.coverage()) > 0.02, 'the simulated scene is drawn');
    shot = join(OUT, 'viewer-simulate.png');
    await pp.screenshot({ path: shot });
    console.log(`screenshot: ${shot}`);
    const tp = await pp.evaluate(() => window.protograsp.timings);
    Object.assign(metrics, {
      planFitSeconds: tp.fit, planSeconds: tp.plan, planWasmSeconds: tp.planWasm,
      simulateSeconds: tp.simulate, simulateWasmSeconds: tp.simulateWasm, simulateModuleLoadSeconds: tp.simulateLoad,
      motionSeconds: Number(played.d.toFixed(2)), simulatedSeconds: native.simulated,
    });
    // E2E_PLANS=1: the page's plan equals `protograsp plan --json` byte for byte on five
    // snapshots: two rendered (the shipped mug; the pitcher of data/scenes/novel.json, rendered
    // here by the CLI) and three real clouds from ../shared/data/clouds (skipped when absent).
    if (process.env.E2E_PLANS === '1' && cliPlan) {
      const shared = join(ROOT, '..', 'shared', 'data', 'clouds');
      const pitcher = join(OUT, 'pitcher_1.pcd');
      const PITCHER_CAMERA = '0.0,0.0,0.9,0.250538,-0.689622,0.638612,-0.232006';
      const rend = spawnSync(cliPlan, ['render', join(ROOT, 'data/meshes/ycb-novel/pitcher.obj'), '--object-pose=0.65,0.05,0.121193,0.94832366,0,0,0.31730466', `--camera-pose=${PITCHER_CAMERA}`, '--out', pitcher], { encoding: 'utf8' });
      check(rend.status === 0, 'the pitcher snapshot renders', rend.stderr.slice(0, 200));
      const snaps = [
        { file: join(WWW, 'assets/mug_snapshot.pcd'), camera: CAMERA },
        { file: pitcher, camera: PITCHER_CAMERA },
        { file: join(shared, 'pcl-test/milk_cartoon_all_small_clorox.pcd'), camera: null },
        { file: join(shared, 'mosd/learn0.pcd'), camera: null },
        { file: join(shared, 'mosd/test31.pcd'), camera: null },
      ];
      // A two-object scene (the first that `protograsp scenes generate` draws with two objects
      // from the default pool, rendered with the Kinect model): planned without a target and
      // with the other object's centre as the target (`--target`, the plan op's `target`).
      const scenesDir = join(OUT, 'two-objects');
      const gen = spawnSync(cliPlan, ['scenes', 'generate', '--pool', join(ROOT, 'data/pools/default.json'), '--seed', '0', '--count', '1', '--objects', '2', '--split', 'dev', '--out', scenesDir], { encoding: 'utf8' });
      check(gen.status === 0, 'the two-object snapshot renders', gen.stderr.slice(0, 200));
      let two = null;
      if (gen.status === 0) {
        const sc = JSON.parse(readFileSync(join(scenesDir, 'dev.json'), 'utf8')).scenes[0];
        two = { file: join(scenesDir, sc.snapshot), camera: sc.camera_pose.join(','), objects: [sc.pose.slice(0, 3), sc.others[0].pose.slice(0, 3)], name: sc.name };
        snaps.push({ file: two.file, camera: two.camera });
        snaps.push({ file: two.file, camera: two.camera, target: two.objects[1] });
        snaps.push({ file: two.file, camera: two.camera, target: two.objects[0] });
      }
      if (!existsSync(shared)) console.log('note: ../shared/data/clouds is absent: the three real clouds are skipped');
      await pp.route('**/e2e-files/**', (route) => route.fulfill({ path: decodeURIComponent(new URL(route.request().url()).pathname.replace(/^\/e2e-files/, '')) }));
      metrics.plans = [];
      for (const s of snaps.filter((x) => existsSync(x.file))) {
        const name = s.file.split('/').pop();
        const page = await pp.evaluate(async ({ url, name, camera, target }) => {
          const b = await (await fetch(url)).blob();
          const t = performance.now();
          try {
            const r = await window.protograsp.planner.plan({ bytes: b, name, dict: window.protograsp.review.dict.bytes, cameraPose: camera, seed: 0, start: null, target });
            return { json: r.choiceJson, seconds: (performance.now() - t) / 1000, steps: r.steps };
          } catch (e) { return { error: String(e.message || e), seconds: (performance.now() - t) / 1000 }; }
        }, { url: `${server.url}e2e-files${s.file}`, name, camera: s.camera ? s.camera.split(',').map(Number) : null, target: s.target || null });
        const args = ['plan', s.file, '--dict', join(WWW, 'assets/dictionary.json'), '--seed', '0', '--json', ...(s.camera ? [`--camera-pose=${s.camera}`] : []), ...(s.target ? [`--target=${s.target.join(',')}`] : [])];
        const t = Date.now();
        const out = spawnSync(cliPlan, args, { encoding: 'utf8', maxBuffer: 1 << 28 });
        const cliSeconds = (Date.now() - t) / 1000;
        // A refusal is compared too: the same message from both.
        const same = page.json !== undefined ? out.stdout.trim() === `{"choice":${page.json}}` : out.status !== 0 && out.stderr.includes(page.error.split(': ').slice(1).join(': '));
        const verdict = page.json ? JSON.parse(page.json).verdict : `error: ${page.error}`;
        const what = s.target ? `${name} --target=${s.target.map((v) => v.toFixed(3)).join(',')}` : name;
        check(same, `plan of ${what}: the page's equals \`protograsp plan --json\``, `${verdict}; page ${page.seconds.toFixed(1)} s, CLI ${cliSeconds.toFixed(1)} s`);
        metrics.plans.push({ snapshot: name, target: s.target || null, identical: same, verdict, pageSeconds: Number(page.seconds.toFixed(2)), cliSeconds, pageSteps: page.steps });
        if (s.target && page.json) s.json = page.json;
      }
      // The targets chose different objects: the two targeted plans differ.
      const aimed = snaps.filter((x) => x.target && x.json);
      if (aimed.length === 2) check(aimed[0].json !== aimed[1].json, 'the two targets give different plans on the two-object snapshot');
      // The page's link parameter &target=x,y,z plans as `--target`, and so does the object
      // picked in the panel.
      if (two) {
        const cliTarget = (t) => {
          const out = spawnSync(cliPlan, ['plan', two.file, '--dict', join(WWW, 'assets/dictionary.json'), '--seed', '0', '--json', `--camera-pose=${two.camera}`, `--target=${t.join(',')}`], { encoding: 'utf8', maxBuffer: 1 << 28 });
          return out.stdout.trim();
        };
        const url = `${server.url}index.html?cloud=${encodeURIComponent(`e2e-files${two.file}`)}&dict=assets/dictionary.json&fit=1&plan=1&camera=${two.camera}&target=${two.objects[1].join(',')}`;
        await pp.goto(url);
        await pp.waitForFunction(() => window.protograsp?.lastResult?.planJson || document.body.dataset.state === 'error', null, { timeout: 300000, polling: 200 });
        await pwait(['done', 'error'], 60000);
        const lt = await pp.evaluate(() => window.protograsp.lastResult);
        check(JSON.stringify(lt?.target) === JSON.stringify(two.objects[1]), 'the link parameter &target= is what the page planned for', JSON.stringify(lt?.target));
        check(lt?.planJson && cliTarget(two.objects[1]) === `{"choice":${lt.planJson}}`, 'the page with &target= plans exactly as `protograsp plan --target`', `${two.name}, ${lt?.plan?.verdict}`);
        // Pick the other object in the panel, plan again.
        const opts = await pp.evaluate(() => [...document.getElementById('target-object').options].map((o) => ({ value: o.value, selected: o.selected })));
        check(opts.length === 3 && opts.some((o) => o.selected && o.value), 'the two segmented objects are offered as targets, the link\'s one selected', JSON.stringify(opts));
        const pick = opts.find((o) => o.value && !o.selected);
        if (pick) {
          await pp.selectOption('#target-object', pick.value);
          await pp.evaluate(() => document.getElementById('plan').click());
          await pp.waitForFunction((v) => window.protograsp.lastResult?.target?.join(' ') === v.split(' ').map(Number).join(' ') && ['done', 'error'].includes(document.body.dataset.state), pick.value, { timeout: 300000, polling: 200 });
          const lp = await pp.evaluate(() => window.protograsp.lastResult);
          const t = pick.value.split(' ').map(Number);
          check(lp.planJson !== lt.planJson && cliTarget(t) === `{"choice":${lp.planJson}}`, 'the object picked in the panel plans exactly as `protograsp plan --target` on its centroid, another plan', pick.value);
        }
      }
    }
    check(perrors.length === 0, 'no page errors while planning and simulating', perrors.join(' | '));
    await pp.close();
  }
  check(errors.length === 0, 'no page errors', errors.join(' | '));
} finally {
  await browser.close();
  server.proc.kill();
}

const wasm = join(WWW, 'pkg', 'protograsp_web_bg.wasm');
metrics.bundleBytes = statSync(wasm).size;
const simWasm = join(WWW, 'pkg-sim', 'protograsp_web_sim_bg.wasm');
if (existsSync(simWasm)) metrics.physicsModuleBytes = statSync(simWasm).size;
writeFileSync(join(OUT, 'metrics.json'), JSON.stringify(metrics, null, 2));
console.log(`metrics: ${JSON.stringify(metrics)}`);
console.log(`metrics file: ${join(OUT, 'metrics.json')}`);
console.log(failures ? `${failures} check(s) failed` : 'all checks passed');
process.exit(failures ? 1 : 0);
