// The page's planner: the plan of `protograsp plan` (protograsp::plan::plan) on two workers,
// because a worker has one thread and the CLI two. The first worker runs the plan in steps
// (planStart, planResume: the standard fit and its previews, then the wide fit's previews);
// the second starts the fallback fits at once (fallbackFit: wide, then retry; they need
// neither the start joints nor the standard fit) and hands their plans over as bytes when the
// first asks for them; the retry's plans are previewed half in each (previewShare). A loose
// standard pick asks for the retry first (it then waits for the wide fit to be made first),
// and for the wide fit after it when the pick is still not firm.
// The steps are plan's own (web/src/plan.rs), so the answer is `protograsp plan --json`'s.
import { WasmWorker } from './client.js';

export class Planner {
  constructor(main) {
    this.main = main;
    this.helper = null; // started on the first plan
    this.stopping = null; // the helper's cancellation of the last plan's unneeded fits
  }

  /// Plan with the `plan` op's arguments; `onProgress` hears the first worker. Resolves to
  /// {choice, choiceJson, seconds, steps}: seconds is the first worker's wasm time, steps
  /// what each step took (wasm seconds, and for a resume how long the first worker waited for
  /// the second's fit, which took `fitSeconds` there).
  async plan(args, onProgress = null) {
    this.helper ??= new WasmWorker();
    const helper = this.helper;
    const fits = {};
    let over = false;
    // A cancellation still under way would cancel the new calls too: they wait for it (the
    // first worker starts at once).
    const ready = this.stopping ?? Promise.resolve();
    fits.wide = ready.then(() => helper.call('fallbackFit', { ...args, fit: 'wide' }));
    fits.retry = fits.wide.then(() => (over ? null : helper.call('fallbackFit', { ...args, fit: 'retry' })));
    // Unneeded fits are cancelled below: their rejections are not errors of the plan.
    fits.wide.catch(() => {});
    fits.retry.catch(() => {});
    try {
      let r = await this.main.call('planStart', args, onProgress);
      let seconds = r.seconds;
      const steps = [{ step: 'start', seconds: r.seconds }];
      while (r.needs) {
        onProgress?.({ stage: `waiting for the ${r.needs} fit`, done: 0, total: 1 });
        const t = performance.now();
        const f = await fits[r.needs];
        const waited = (performance.now() - t) / 1000;
        let previewSeconds = 0;
        if (f.fit === 'retry') {
          // Both workers preview half the plans each (in order: the first half here).
          const share = (w, index) => w.call('previewShare', { fit: f.fit, plans: f.plans, index, of: 2, start: args.start });
          const parts = await Promise.all([share(helper, 0), share(this.main, 1)]);
          previewSeconds = parts[1].seconds;
          r = await this.main.call('planResume', { fit: f.fit, parts: parts.map((p) => p.previews) }, onProgress);
        } else {
          r = await this.main.call('planResume', { fit: f.fit, plans: f.plans }, onProgress);
        }
        seconds += previewSeconds + r.seconds;
        steps.push({ step: f.fit, seconds: previewSeconds + r.seconds, waited, fitSeconds: f.seconds });
      }
      return { choice: r.choice, choiceJson: r.choiceJson, seconds, steps };
    } finally {
      // The fits the plan did not need stop now (the helper restarts when not isolated).
      over = true;
      this.stopping = helper.cancel();
    }
  }

  /// Cancel a plan under way in both workers.
  async cancel() {
    await Promise.all([this.main.cancel(), this.helper?.cancel()]);
  }
}
