// Timeline player of a planned motion: keyframes of arm joints and hand closing, played at a
// fixed speed with a scrubber. It only interpolates and calls `draw`; what the keyframes are
// (pre-grasp, approach, closing, lift) comes from the plan (web/src/plan.rs).

/// keyframes: [{ phase, q: [7 joints], closing: 0..1, seconds }] where `seconds` is the time
/// taken to reach that keyframe from the previous one (ignored for the first).
export class Player {
  constructor({ range, button, label, draw }) {
    this.range = range;
    this.button = button;
    this.label = label;
    this.draw = draw;
    this.frames = [];
    this.times = [];
    this.t = 0;
    this.playing = false;
    this.phasesSeen = new Set();
    this.onEnd = null;
    range.oninput = () => { this.pause(); this.seek(Number(range.value) * this.duration); };
    button.onclick = () => (this.playing ? this.pause() : this.play());
  }

  get duration() { return this.times.length ? this.times[this.times.length - 1] : 0; }

  load(frames) {
    this.pause();
    this.frames = frames;
    let t = 0;
    this.times = frames.map((f, i) => (t += i === 0 ? 0 : Math.max(f.seconds ?? 0.5, 1e-3)));
    this.phasesSeen = new Set();
    this.range.disabled = this.button.disabled = frames.length < 2;
    this.seek(this.duration);
  }

  /// The interpolated state at time t: { phase, q, closing, index }.
  at(t) {
    const f = this.frames, ts = this.times;
    if (!f.length) return null;
    if (t <= 0) return { ...f[0], index: 0 };
    let i = ts.findIndex((x) => x >= t);
    if (i < 0) return { ...f[f.length - 1], index: f.length - 1 };
    if (i === 0) return { ...f[0], index: 0 };
    const a = f[i - 1], b = f[i], s = (t - ts[i - 1]) / (ts[i] - ts[i - 1]);
    return {
      phase: b.phase,
      q: a.q.map((v, k) => v + s * (b.q[k] - v)),
      closing: (a.closing ?? 0) + s * ((b.closing ?? 0) - (a.closing ?? 0)),
      index: i,
    };
  }

  seek(t) {
    this.t = Math.min(Math.max(t, 0), this.duration);
    this.range.value = this.duration ? String(this.t / this.duration) : '0';
    const st = this.at(this.t);
    if (!st) return;
    this.phasesSeen.add(st.phase);
    this.label.textContent = `${st.phase} · ${this.t.toFixed(1)} / ${this.duration.toFixed(1)} s`;
    this.draw(st);
  }

  play() {
    if (this.frames.length < 2) return;
    if (this.t >= this.duration) this.t = 0;
    this.playing = true;
    this.button.textContent = 'Pause';
    let last = performance.now();
    const step = (now) => {
      if (!this.playing) return;
      this.seek(this.t + (now - last) / 1000);
      last = now;
      if (this.t >= this.duration) { this.pause(); this.onEnd?.(); return; }
      this.raf = requestAnimationFrame(step);
    };
    this.raf = requestAnimationFrame(step);
  }

  pause() {
    this.playing = false;
    if (this.raf) cancelAnimationFrame(this.raf);
    this.button.textContent = 'Play';
  }
}
