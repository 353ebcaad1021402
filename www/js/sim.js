// Client of the simulate button's worker (sim-worker.js). app.js imports this module
// dynamically on the first simulate, so neither it nor the physics module is part of the
// first paint.

export class SimWorker {
  constructor() {
    this.worker = new Worker(new URL('./sim-worker.js', import.meta.url), { type: 'module' });
    this.seq = 0;
    this.pending = new Map();
    this.worker.onmessage = (e) => {
      const m = e.data, p = this.pending.get(m.id);
      if (!p) return;
      if (m.progress) { p.onProgress?.(m.progress); return; }
      this.pending.delete(m.id);
      if (m.ok) p.resolve(m.result);
      else p.reject(new Error(m.error));
    };
    this.worker.onerror = (e) => {
      const err = new Error(`physics worker: ${e.message || 'failed to start (is www/pkg-sim built? scripts/build-web)'}`);
      for (const p of this.pending.values()) p.reject(err);
      this.pending.clear();
    };
  }

  /// Simulate `args` ({execution, start, object | snapshot+name+cameraPose}); resolves to
  /// {simulation, seconds, loadSeconds}.
  simulate(args, onProgress = null) {
    const id = ++this.seq;
    return new Promise((resolve, reject) => {
      this.pending.set(id, {
        resolve: (r) => resolve({ simulation: JSON.parse(r.json), json: r.json, seconds: r.seconds, loadSeconds: r.loadSeconds }),
        reject,
        onProgress,
      });
      this.worker.postMessage({ id, op: 'simulate', args });
    });
  }

  /// Stop a running simulation (restarts the worker: the grading is one wasm call).
  cancel() {
    this.worker.terminate();
    for (const p of this.pending.values()) p.reject(Object.assign(new Error('cancelled'), { name: 'CancelledError' }));
    this.pending.clear();
  }
}
