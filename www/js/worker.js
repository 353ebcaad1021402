// Web Worker running the wasm core for the page's heavy calls (loading files, preparing and
// fitting snapshots, learning, teaching). Its whole message protocol, file reading, progress
// and timing are Rust (web/src/worker.rs, through web-sys): this file only loads the package
// and hands it the messages that arrived meanwhile. Cancellation (see client.js): a
// SharedArrayBuffer flag when the page is cross-origin isolated, else terminating the worker.
import init, { startWorker } from '../pkg/protograsp_web.js';

const early = [];
self.onmessage = (e) => early.push(e.data);
init().then(() => startWorker(early)).catch((err) => {
  // Without the package nothing can answer but this: say why, to every call.
  const fail = (m) => self.postMessage({ id: m.id, ok: false, error: `cannot load the wasm package: ${err.message || err}` });
  early.forEach(fail);
  self.onmessage = (e) => fail(e.data);
});
