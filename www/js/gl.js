// WebGL2 viewer: point clouds, shaded meshes and line sets, each with a model matrix, seen by
// an orbit camera (z up). Left drag orbits, right drag (or shift + left) pans, the wheel zooms,
// double click frames everything; ctrl or alt + click calls `onPick(x, y)` (CSS pixels in the
// canvas; `project` maps a world point there).

import { identity, lookAt, multiply, perspective, poseMatrix, quatToRows } from './math.js';

const POINT_VS = `#version 300 es
layout(location=0) in vec3 pos;
layout(location=1) in vec3 col;
uniform mat4 mvp;
uniform float size;
out vec3 vcol;
void main() { gl_Position = mvp * vec4(pos, 1.0); gl_PointSize = size; vcol = col; }`;
const POINT_FS = `#version 300 es
precision mediump float;
in vec3 vcol;
uniform float alpha;
out vec4 o;
void main() { o = vec4(vcol, alpha); }`;
const MESH_VS = `#version 300 es
layout(location=0) in vec3 pos;
layout(location=1) in vec3 nrm;
uniform mat4 mvp;
uniform mat4 model;
out vec3 vn;
void main() { gl_Position = mvp * vec4(pos, 1.0); vn = mat3(model) * nrm; }`;
const MESH_FS = `#version 300 es
precision mediump float;
in vec3 vn;
uniform vec3 color;
uniform float alpha;
out vec4 o;
void main() {
  vec3 n = normalize(vn);
  float d = abs(dot(n, normalize(vec3(0.4, 0.3, 0.85))));
  float e = abs(dot(n, normalize(vec3(-0.6, -0.5, 0.2))));
  o = vec4(color * (0.3 + 0.6 * d + 0.2 * e), alpha);
}`;

function compile(gl, vs, fs) {
  const p = gl.createProgram();
  for (const [type, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
    const s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    gl.attachShader(p, s);
  }
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
  const u = {};
  for (const n of ['mvp', 'model', 'size', 'alpha', 'color']) u[n] = gl.getUniformLocation(p, n);
  return { p, u };
}

/// Colour ramp (viridis-like) for t in [0, 1].
export function ramp(t) {
  const s = [[0.267, 0.005, 0.329], [0.229, 0.322, 0.546], [0.128, 0.567, 0.551], [0.369, 0.789, 0.383], [0.993, 0.906, 0.144]];
  t = Math.min(1, Math.max(0, t)) * (s.length - 1);
  const i = Math.min(s.length - 2, Math.floor(t)), f = t - i;
  return s[i].map((v, k) => v + f * (s[i + 1][k] - v));
}

/// Per-point colours (Float32Array, 0..1) along `axis` of `pts` (flat xyz), by height; the
/// ramp spans the 1st to the 99.5th percentile so a few outliers do not flatten it.
export function heightColors(pts, axis = 2, sign = 1) {
  const n = pts.length / 3, step = Math.max(1, Math.floor(n / 4000)), sample = [];
  for (let i = 0; i < n; i += step) sample.push(sign * pts[3 * i + axis]);
  sample.sort((a, b) => a - b);
  const lo = sample[Math.floor(0.01 * (sample.length - 1))] ?? 0, hi = sample[Math.floor(0.995 * (sample.length - 1))] ?? 1;
  const out = new Float32Array(pts.length), span = hi - lo || 1;
  for (let i = 0; i < pts.length; i += 3) {
    const c = ramp((sign * pts[i + axis] - lo) / span);
    out[i] = c[0]; out[i + 1] = c[1]; out[i + 2] = c[2];
  }
  return out;
}

export function uniformColors(n, c) {
  const out = new Float32Array(n * 3);
  for (let i = 0; i < n; i++) out.set(c, i * 3);
  return out;
}

/// Lines of the 12 edges of boxes given as 10 numbers each [c, q, half].
export function boxLines(boxes10) {
  const out = [];
  for (let b = 0; b + 10 <= boxes10.length; b += 10) {
    const c = [boxes10[b], boxes10[b + 1], boxes10[b + 2]];
    const R = quatToRows(boxes10[b + 3], boxes10[b + 4], boxes10[b + 5], boxes10[b + 6]);
    const h = [boxes10[b + 7], boxes10[b + 8], boxes10[b + 9]];
    const corner = (i) => {
      const l = [(i & 1 ? 1 : -1) * h[0], (i & 2 ? 1 : -1) * h[1], (i & 4 ? 1 : -1) * h[2]];
      return [0, 1, 2].map((k) => c[k] + R[k][0] * l[0] + R[k][1] * l[1] + R[k][2] * l[2]);
    };
    for (const [i, j] of [[0, 1], [2, 3], [4, 5], [6, 7], [0, 2], [1, 3], [4, 6], [5, 7], [0, 4], [1, 5], [2, 6], [3, 7]]) {
      out.push(...corner(i), ...corner(j));
    }
  }
  return new Float32Array(out);
}

/// Axis-aligned box [min, max] as 10 numbers.
export const aabbBox = (min, max) => [
  (min[0] + max[0]) / 2, (min[1] + max[1]) / 2, (min[2] + max[2]) / 2, 1, 0, 0, 0,
  (max[0] - min[0]) / 2, (max[1] - min[1]) / 2, (max[2] - min[2]) / 2,
];

/// RGB axes of length s at the origin: positions and colours.
export function axes(s = 0.05) {
  return {
    positions: new Float32Array([0, 0, 0, s, 0, 0, 0, 0, 0, 0, s, 0, 0, 0, 0, 0, 0, s]),
    colors: new Float32Array([1, 0, 0, 1, 0, 0, 0, 0.8, 0, 0, 0.8, 0, 0, 0.3, 1, 0, 0.3, 1]),
  };
}

/// Solid box triangles (positions and normals) of boxes10.
export function boxMesh(boxes10) {
  const pos = [], nrm = [];
  const faces = [[0, 2, 3, 1, [0, 0, -1]], [4, 5, 7, 6, [0, 0, 1]], [0, 1, 5, 4, [0, -1, 0]], [2, 6, 7, 3, [0, 1, 0]], [0, 4, 6, 2, [-1, 0, 0]], [1, 3, 7, 5, [1, 0, 0]]];
  for (let b = 0; b + 10 <= boxes10.length; b += 10) {
    const c = [boxes10[b], boxes10[b + 1], boxes10[b + 2]];
    const R = quatToRows(boxes10[b + 3], boxes10[b + 4], boxes10[b + 5], boxes10[b + 6]);
    const h = [boxes10[b + 7], boxes10[b + 8], boxes10[b + 9]];
    const rot = (l) => [0, 1, 2].map((k) => R[k][0] * l[0] + R[k][1] * l[1] + R[k][2] * l[2]);
    const corner = (i) => {
      const r = rot([(i & 1 ? 1 : -1) * h[0], (i & 2 ? 1 : -1) * h[1], (i & 4 ? 1 : -1) * h[2]]);
      return [c[0] + r[0], c[1] + r[1], c[2] + r[2]];
    };
    for (const [a, bb, cc, d, n] of faces) {
      const wn = rot(n);
      for (const i of [a, bb, cc, a, cc, d]) { pos.push(...corner(i)); nrm.push(...wn); }
    }
  }
  return { positions: new Float32Array(pos), normals: new Float32Array(nrm) };
}

/// A cylinder of radius r from point a to point b (triangles, normals).
export function cylinderMesh(a, b, r, n = 20) {
  const d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
  const L = Math.hypot(...d) || 1e-9;
  const z = d.map((v) => v / L);
  const t = Math.abs(z[2]) < 0.9 ? [0, 0, 1] : [1, 0, 0];
  let x = [t[1] * z[2] - t[2] * z[1], t[2] * z[0] - t[0] * z[2], t[0] * z[1] - t[1] * z[0]];
  const xl = Math.hypot(...x); x = x.map((v) => v / xl);
  const y = [z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]];
  const pos = [], nrm = [];
  const ring = (i) => {
    const ang = (i / n) * 2 * Math.PI, c = Math.cos(ang), s = Math.sin(ang);
    return [0, 1, 2].map((k) => c * x[k] + s * y[k]);
  };
  for (let i = 0; i < n; i++) {
    const u = ring(i), v = ring(i + 1);
    const p = (o, w) => [o[0] + r * w[0], o[1] + r * w[1], o[2] + r * w[2]];
    const quad = [[a, u], [b, u], [b, v], [a, u], [b, v], [a, v]];
    for (const [o, w] of quad) { pos.push(...p(o, w)); nrm.push(...w); }
    for (const [o, s] of [[a, -1], [b, 1]]) {
      const tri = s > 0 ? [[o, null], [p(o, u), 0], [p(o, v), 0]] : [[o, null], [p(o, v), 0], [p(o, u), 0]];
      for (const [q] of tri) { pos.push(...q); nrm.push(...z.map((k) => s * k)); }
    }
  }
  return { positions: new Float32Array(pos), normals: new Float32Array(nrm) };
}

export class Viewer {
  constructor(canvas) {
    this.canvas = canvas;
    const gl = canvas.getContext('webgl2', { antialias: true, preserveDrawingBuffer: true });
    if (!gl) throw new Error('WebGL2 is not available in this browser');
    this.gl = gl;
    this.points = compile(gl, POINT_VS, POINT_FS);
    this.mesh = compile(gl, MESH_VS, MESH_FS);
    this.layers = new Map();
    this.shared = new Map();
    this.target = [0, 0, 0];
    this.distance = 1.5;
    this.yaw = -2.4;
    this.pitch = 0.5;
    this.background = [0.97, 0.97, 0.96];
    this.dirty = true;
    this.frames = 0;
    this.onFirstFrame = null;
    this.onPick = null;
    this._mouse(canvas);
    new ResizeObserver(() => this.redraw()).observe(canvas);
    const tick = () => {
      if (this.dirty) this.render();
      requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  }

  _buffer(data) {
    const gl = this.gl, b = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, b);
    gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
    return b;
  }

  _vao(a, b) {
    const gl = this.gl, vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    const bufs = [];
    for (const [i, data] of [[0, a], [1, b]]) {
      const buf = this._buffer(data);
      bufs.push(buf);
      gl.enableVertexAttribArray(i);
      gl.vertexAttribPointer(i, 3, gl.FLOAT, false, 0, 0);
    }
    gl.bindVertexArray(null);
    return { vao, bufs };
  }

  /// Add or replace a layer. kind: 'points' (positions, colors), 'lines' (positions, colors
  /// or color), 'mesh' (positions, normals, color). Options: model (4x4), size, alpha, group.
  /// opts.shared: a key under which the uploaded buffers are kept and reused by every layer
  /// set with the same key (robot link meshes).
  set(name, kind, data, opts = {}) {
    this.remove(name);
    let gpu = opts.shared ? this.shared.get(opts.shared) : null;
    if (!gpu) {
      const n = data.positions.length / 3;
      if (!n) return;
      let second = kind === 'mesh' ? data.normals : data.colors;
      if (!second) second = uniformColors(n, data.color || [0.2, 0.2, 0.2]);
      if (second.constructor !== Float32Array) {
        const scale = second instanceof Uint8Array ? 1 / 255 : 1;
        second = Float32Array.from(second, (v) => v * scale);
      }
      const pos = data.positions.constructor === Float32Array ? data.positions : new Float32Array(data.positions);
      gpu = { ...this._vao(pos, second), count: n };
      if (opts.shared) this.shared.set(opts.shared, gpu);
    }
    const { vao, bufs, count: n } = gpu;
    this.layers.set(name, {
      kind, vao, bufs, count: n, sharedGpu: !!opts.shared,
      model: opts.model || identity(),
      color: data.color || [0.6, 0.6, 0.6],
      size: opts.size || 2,
      alpha: opts.alpha ?? 1,
      visible: opts.visible ?? true,
      group: opts.group || name,
      bounds: opts.bounds,
    });
    this.redraw();
  }

  remove(name) {
    const l = this.layers.get(name);
    if (!l) return;
    const gl = this.gl;
    if (!l.sharedGpu) {
      gl.deleteVertexArray(l.vao);
      l.bufs.forEach((b) => gl.deleteBuffer(b));
    }
    this.layers.delete(name);
    this.redraw();
  }

  /// Remove every layer whose group starts with prefix.
  clear(prefix = '') {
    for (const [k, l] of [...this.layers]) if (l.group.startsWith(prefix)) this.remove(k);
  }

  setModel(name, model) {
    const l = this.layers.get(name);
    if (l) { l.model = model; this.redraw(); }
  }

  setVisible(prefix, v) {
    for (const l of this.layers.values()) if (l.group.startsWith(prefix)) l.visible = v;
    this.redraw();
  }

  redraw() { this.dirty = true; }

  /// Point the camera at bounds [minx, miny, minz, maxx, maxy, maxz].
  frame(b) {
    if (!b || !b.every(Number.isFinite)) return;
    this.target = [(b[0] + b[3]) / 2, (b[1] + b[4]) / 2, (b[2] + b[5]) / 2];
    const r = Math.max(0.05, Math.hypot(b[3] - b[0], b[4] - b[1], b[5] - b[2]) / 2);
    this.distance = r / Math.tan(0.4) * 1.1;
    this.redraw();
  }

  eye() {
    const cp = Math.cos(this.pitch);
    return [
      this.target[0] + this.distance * cp * Math.cos(this.yaw),
      this.target[1] + this.distance * cp * Math.sin(this.yaw),
      this.target[2] + this.distance * Math.sin(this.pitch),
    ];
  }

  render() {
    this.dirty = false;
    const gl = this.gl, c = this.canvas;
    const dpr = window.devicePixelRatio || 1;
    const w = Math.max(1, Math.round(c.clientWidth * dpr)), h = Math.max(1, Math.round(c.clientHeight * dpr));
    if (c.width !== w || c.height !== h) { c.width = w; c.height = h; }
    gl.viewport(0, 0, w, h);
    gl.clearColor(...this.background, 1);
    gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    gl.depthFunc(gl.LEQUAL);
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
    const vp = this.viewProjection(w / h);
    const sorted = [...this.layers.values()].filter((l) => l.visible).sort((a, b) => (b.alpha >= 1) - (a.alpha >= 1));
    for (const l of sorted) {
      const prog = l.kind === 'mesh' ? this.mesh : this.points;
      gl.useProgram(prog.p);
      gl.uniformMatrix4fv(prog.u.mvp, false, multiply(vp, l.model));
      gl.uniform1f(prog.u.alpha, l.alpha);
      gl.depthMask(l.alpha >= 1);
      if (l.kind === 'mesh') {
        gl.uniformMatrix4fv(prog.u.model, false, l.model);
        gl.uniform3fv(prog.u.color, l.color);
      } else {
        gl.uniform1f(prog.u.size, l.size * dpr);
      }
      gl.bindVertexArray(l.vao);
      gl.drawArrays(l.kind === 'points' ? gl.POINTS : l.kind === 'lines' ? gl.LINES : gl.TRIANGLES, 0, l.count);
    }
    gl.bindVertexArray(null);
    gl.depthMask(true);
    this.frames++;
    if (this.frames === 1 && this.onFirstFrame) this.onFirstFrame();
  }

  viewProjection(aspect) {
    const near = Math.max(0.001, this.distance / 200);
    return multiply(perspective(0.8, aspect, near, this.distance * 50 + 10), lookAt(this.eye(), this.target, [0, 0, 1]));
  }

  /// Where world point `p` appears: [x, y] in CSS pixels of the canvas and its clip depth w,
  /// or null behind the camera.
  project(p) {
    const c = this.canvas, w = c.clientWidth || 1, h = c.clientHeight || 1;
    const m = this.viewProjection(w / h);
    const x = m[0] * p[0] + m[4] * p[1] + m[8] * p[2] + m[12];
    const y = m[1] * p[0] + m[5] * p[1] + m[9] * p[2] + m[13];
    const ww = m[3] * p[0] + m[7] * p[1] + m[11] * p[2] + m[15];
    if (ww <= 0) return null;
    return [(x / ww + 1) * 0.5 * w, (1 - y / ww) * 0.5 * h, ww];
  }

  /// Fraction of pixels that differ from the background (renders first).
  coverage() {
    this.render();
    const gl = this.gl, w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
    const px = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    const bg = this.background.map((v) => Math.round(v * 255));
    let n = 0;
    for (let i = 0; i < px.length; i += 4) {
      if (Math.abs(px[i] - bg[0]) + Math.abs(px[i + 1] - bg[1]) + Math.abs(px[i + 2] - bg[2]) > 24) n++;
    }
    return n / (w * h);
  }

  _mouse(c) {
    let last = null, mode = null;
    c.addEventListener('contextmenu', (e) => e.preventDefault());
    c.addEventListener('pointerdown', (e) => {
      if ((e.ctrlKey || e.altKey) && e.button === 0 && this.onPick) {
        const r = c.getBoundingClientRect();
        this.onPick(e.clientX - r.left, e.clientY - r.top);
        e.preventDefault();
        return;
      }
      last = [e.clientX, e.clientY];
      mode = e.button === 2 || e.shiftKey ? 'pan' : 'orbit';
      c.setPointerCapture(e.pointerId);
    });
    c.addEventListener('pointerup', (e) => { last = null; c.releasePointerCapture(e.pointerId); });
    c.addEventListener('pointermove', (e) => {
      if (!last) return;
      const dx = e.clientX - last[0], dy = e.clientY - last[1];
      last = [e.clientX, e.clientY];
      if (mode === 'orbit') {
        this.yaw -= dx * 0.01;
        this.pitch = Math.max(-1.55, Math.min(1.55, this.pitch + dy * 0.01));
      } else {
        const s = this.distance * 0.0015;
        const e0 = this.eye();
        const f = [this.target[0] - e0[0], this.target[1] - e0[1], this.target[2] - e0[2]];
        const fl = Math.hypot(...f);
        const fwd = f.map((v) => v / fl);
        let r = [fwd[1], -fwd[0], 0];
        const rl = Math.hypot(...r) || 1; r = r.map((v) => v / rl);
        const u = [r[1] * fwd[2] - r[2] * fwd[1], r[2] * fwd[0] - r[0] * fwd[2], r[0] * fwd[1] - r[1] * fwd[0]];
        for (let k = 0; k < 3; k++) this.target[k] += (-dx * r[k] + dy * u[k]) * s;
      }
      this.redraw();
    });
    c.addEventListener('wheel', (e) => {
      e.preventDefault();
      this.distance *= Math.exp(e.deltaY * 0.001);
      this.redraw();
    }, { passive: false });
    c.addEventListener('dblclick', () => this.frameAll());
  }

  frameAll() {
    let b = null;
    for (const l of this.layers.values()) {
      if (!l.visible || !l.bounds) continue;
      b = b ? [0, 1, 2].map((k) => Math.min(b[k], l.bounds[k])).concat([3, 4, 5].map((k) => Math.max(b[k], l.bounds[k]))) : l.bounds.slice();
    }
    if (b) this.frame(b);
  }
}

export { poseMatrix };
