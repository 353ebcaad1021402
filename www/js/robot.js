// The KUKA iiwa 7 and the Schunk SDH drawn from their URDF visuals: link poses come from the
// wasm core (forward kinematics), meshes from www/assets/robots (iiwa7 simplified, SDH as
// shipped). When a mesh is missing the arm falls back to cylinders between its link frames
// and the hand to its collision boxes.

import * as wasm from '../pkg/protograsp_web.js';
import { boxMesh, cylinderMesh } from './gl.js';
import { composePose, poseMatrix } from './math.js';

const ARM_COLOR = [0.86, 0.86, 0.84];
const ARM_ACCENT = [0.93, 0.45, 0.12];
const HAND_COLOR = [0.32, 0.33, 0.36];

export class Robot {
  constructor(viewer) {
    this.v = viewer;
    this.visuals = JSON.parse(wasm.robotVisuals());
    this.info = JSON.parse(wasm.armInfo());
    this.meshes = new Map();
  }

  static url(robot, file) {
    return robot === 'arm' ? `assets/robots/iiwa7/${file.replace(/\.stl$/i, '.ply')}` : `assets/robots/sdh/${file}`;
  }

  /// Fetch and parse every mesh the visuals name (missing ones are drawn simplified).
  async preload() {
    const jobs = [];
    for (const robot of ['arm', 'hand']) {
      for (const shapes of Object.values(this.visuals[robot])) {
        for (const s of shapes) {
          if (s.kind !== 'mesh') continue;
          const url = Robot.url(robot, s.shape.mesh);
          if (this.meshes.has(url)) continue;
          this.meshes.set(url, null);
          jobs.push(fetch(url).then((r) => (r.ok ? r.arrayBuffer() : null)).then((b) => {
            if (!b) return;
            const g = wasm.loadGeometry(new Uint8Array(b), url);
            this.meshes.set(url, { positions: g.triangles, normals: g.triangleNormals });
            g.free();
          }).catch(() => {}));
        }
      }
    }
    await Promise.all(jobs);
    this.armMeshes = Object.entries(this.visuals.arm).every(([, s]) => s.every((x) => x.kind !== 'mesh' || this.meshes.get(Robot.url('arm', x.shape.mesh))));
  }

  _drawLink(prefix, robot, link, pose, color, alpha) {
    const shapes = this.visuals[robot][link] || [];
    let drawn = 0;
    shapes.forEach((s, j) => {
      if (s.kind !== 'mesh') return;
      const url = Robot.url(robot, s.shape.mesh);
      const m = this.meshes.get(url);
      if (!m) return;
      const model = poseMatrix(composePose(pose, s.origin), s.shape.scale);
      this.v.set(`${prefix}/${link}/${j}`, 'mesh', { ...m, color }, { model, shared: url, alpha, group: prefix });
      drawn++;
    });
    return drawn;
  }

  /// The arm at joint positions q (radians), base frame.
  drawArm(prefix, q, alpha = 1) {
    this.v.clear(prefix);
    const flat = wasm.armLinkPoses(Float64Array.from(q));
    const links = this.info.links;
    const poses = links.map((_, i) => Array.from(flat.slice(7 * i, 7 * i + 7)));
    links.forEach((link, i) => {
      const color = i === 7 ? ARM_ACCENT : ARM_COLOR;
      if (this.armMeshes && this._drawLink(prefix, 'arm', link, poses[i], color, alpha)) return;
      if (i + 1 < poses.length) {
        const a = poses[i].slice(0, 3), b = poses[i + 1].slice(0, 3);
        if (Math.hypot(b[0] - a[0], b[1] - a[1], b[2] - a[2]) > 1e-3) {
          this.v.set(`${prefix}/${link}/cyl`, 'mesh', { ...cylinderMesh(a, b, i === 0 ? 0.09 : 0.065), color }, { alpha, group: prefix });
        }
      }
    });
    return poses;
  }

  /// The hand with its palm frame at wristPose (7 numbers, base frame), at closing s of a
  /// preshape opened `opening` radians (undefined: the standard 30 degrees).
  drawHand(prefix, wristPose, preshape, s = 0, alpha = 1, opening = undefined) {
    this.v.clear(prefix);
    const h = JSON.parse(wasm.handLinkPoses(preshape, s, opening));
    let drawn = 0;
    for (const { link, pose } of h.links) drawn += this._drawLink(prefix, 'hand', link, composePose(wristPose, pose), HAND_COLOR, alpha);
    if (!drawn) {
      const boxes = wasm.handBoxes(preshape, s, opening);
      this.v.set(`${prefix}/boxes`, 'mesh', { ...boxMesh(boxes), color: HAND_COLOR }, { model: poseMatrix(wristPose), alpha, group: prefix });
    }
    return h;
  }

  /// Palm and finger boxes (10 numbers each) in the palm frame.
  boxes(preshape, s = 0, opening = undefined) {
    return wasm.handBoxes(preshape, s, opening);
  }
}
