// Promise-based client of worker.js, with progress and cancellation.

export class CancelledError extends Error {
  constructor() { super('cancelled'); this.name = 'CancelledError'; }
}

export class WasmWorker {
  constructor() {
    this.isolated = typeof SharedArrayBuffer !== 'undefined' && self.crossOriginIsolated === true;
    this.seq = 0;
    this.pending = new Map();
    this.ready = this._spawn();
  }

  _spawn() {
    this.worker = new Worker(new URL('./worker.js', import.meta.url), { type: 'module' });
    this.flag = this.isolated ? new Int32Array(new SharedArrayBuffer(4)) : null;
    this.worker.onmessage = (e) => this._message(e.data);
    this.worker.onerror = (e) => {
      const err = new Error(`worker error: ${e.message || 'failed to start (is www/pkg built?)'}`);
      for (const p of this.pending.values()) p.reject(err);
      this.pending.clear();
    };
    return this._send('init', null, { flag: this.flag ? this.flag.buffer : null }, []);
  }

  _message(m) {
    const p = this.pending.get(m.id);
    if (!p) return;
    if (m.progress) { p.onProgress?.(m.progress); return; }
    this.pending.delete(m.id);
    if (m.ok) p.resolve(m.result);
    else if (/^cancelled/.test(m.error)) p.reject(new CancelledError());
    else p.reject(new Error(m.error));
  }

  _send(op, onProgress, payload, transfer) {
    const id = ++this.seq;
    return new Promise((resolve, reject) => {
      this.pending.set(id, { resolve, reject, onProgress, op });
      if (op === 'init') this.worker.postMessage({ id, op, ...payload }, transfer);
      else this.worker.postMessage({ id, op, args: payload }, transfer);
    });
  }

  /// Run `op` with `args`; `onProgress({stage, done, total})`. Byte arrays are copied.
  async call(op, args = {}, onProgress = null) {
    await this.ready;
    return this._send(op, onProgress, args, []);
  }

  /// Cancel whatever runs: through the shared flag when isolated (the worker answers with a
  /// cancelled error), else (or if it does not answer within 1.5 s) by restarting the worker.
  async cancel() {
    if (!this.pending.size) return;
    if (this.flag) {
      Atomics.store(this.flag, 0, 1);
      const t0 = performance.now();
      while (this.pending.size && performance.now() - t0 < 1500) await new Promise((r) => setTimeout(r, 20));
      if (!this.pending.size) return;
    }
    this.worker.terminate();
    for (const p of this.pending.values()) p.reject(new CancelledError());
    this.pending.clear();
    this.ready = this._spawn();
    await this.ready;
  }
}
