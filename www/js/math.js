// Small column-major 4x4 matrix and pose helpers (poses are [x, y, z, qw, qx, qy, qz]).

export const IDENTITY_POSE = [0, 0, 0, 1, 0, 0, 0];

export function identity() {
  return new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);
}

export function multiply(a, b) {
  const o = new Float32Array(16);
  for (let c = 0; c < 4; c++) {
    for (let r = 0; r < 4; r++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
      o[c * 4 + r] = s;
    }
  }
  return o;
}

export function perspective(fovy, aspect, near, far) {
  const f = 1 / Math.tan(fovy / 2);
  const nf = 1 / (near - far);
  return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0]);
}

export function lookAt(eye, target, up) {
  let zx = eye[0] - target[0], zy = eye[1] - target[1], zz = eye[2] - target[2];
  let l = Math.hypot(zx, zy, zz) || 1;
  zx /= l; zy /= l; zz /= l;
  let xx = up[1] * zz - up[2] * zy, xy = up[2] * zx - up[0] * zz, xz = up[0] * zy - up[1] * zx;
  l = Math.hypot(xx, xy, xz) || 1;
  xx /= l; xy /= l; xz /= l;
  const yx = zy * xz - zz * xy, yy = zz * xx - zx * xz, yz = zx * xy - zy * xx;
  return new Float32Array([
    xx, yx, zx, 0, xy, yy, zy, 0, xz, yz, zz, 0,
    -(xx * eye[0] + xy * eye[1] + xz * eye[2]),
    -(yx * eye[0] + yy * eye[1] + yz * eye[2]),
    -(zx * eye[0] + zy * eye[1] + zz * eye[2]), 1,
  ]);
}

/// Rotation matrix (row-major 3x3 as an array of rows) of a unit quaternion w, x, y, z.
export function quatToRows(w, x, y, z) {
  return [
    [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
    [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
    [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
  ];
}

/// 4x4 matrix of a pose [x, y, z, qw, qx, qy, qz], optionally scaled per axis.
export function poseMatrix(p, scale = [1, 1, 1]) {
  const R = quatToRows(p[3], p[4], p[5], p[6]);
  return new Float32Array([
    R[0][0] * scale[0], R[1][0] * scale[0], R[2][0] * scale[0], 0,
    R[0][1] * scale[1], R[1][1] * scale[1], R[2][1] * scale[1], 0,
    R[0][2] * scale[2], R[1][2] * scale[2], R[2][2] * scale[2], 0,
    p[0], p[1], p[2], 1,
  ]);
}

export function quatMul(a, b) {
  const [aw, ax, ay, az] = a, [bw, bx, by, bz] = b;
  return [
    aw * bw - ax * bx - ay * by - az * bz,
    aw * bx + ax * bw + ay * bz - az * by,
    aw * by - ax * bz + ay * bw + az * bx,
    aw * bz + ax * by - ay * bx + az * bw,
  ];
}

export function quatRotate(q, v) {
  const R = quatToRows(q[0], q[1], q[2], q[3]);
  return [0, 1, 2].map((i) => R[i][0] * v[0] + R[i][1] * v[1] + R[i][2] * v[2]);
}

/// a * b for poses.
export function composePose(a, b) {
  const qa = a.slice(3, 7), t = quatRotate(qa, b.slice(0, 3));
  const q = quatMul(qa, b.slice(3, 7));
  const n = Math.hypot(...q) || 1;
  return [a[0] + t[0], a[1] + t[1], a[2] + t[2], q[0] / n, q[1] / n, q[2] / n, q[3] / n];
}

export function invertPose(p) {
  const qi = [p[3], -p[4], -p[5], -p[6]];
  const t = quatRotate(qi, [-p[0], -p[1], -p[2]]);
  return [t[0], t[1], t[2], ...qi];
}

export function transformPoint(p, v) {
  const r = quatRotate(p.slice(3, 7), v);
  return [r[0] + p[0], r[1] + p[1], r[2] + p[2]];
}

/// Quaternion [w, x, y, z] from roll, pitch, yaw (radians): Rz(yaw) Ry(pitch) Rx(roll).
export function quatFromRpy(roll, pitch, yaw) {
  const cr = Math.cos(roll / 2), sr = Math.sin(roll / 2);
  const cp = Math.cos(pitch / 2), sp = Math.sin(pitch / 2);
  const cy = Math.cos(yaw / 2), sy = Math.sin(yaw / 2);
  return [
    cr * cp * cy + sr * sp * sy,
    sr * cp * cy - cr * sp * sy,
    cr * sp * cy + sr * cp * sy,
    cr * cp * sy - sr * sp * cy,
  ];
}

/// Pose object {position, quaternion_wxyz} (the core's JSON) to 7 numbers, and back.
export const poseFromJson = (p) => [...p.position, ...p.quaternion_wxyz];
export const poseToJson = (p) => ({ position: p.slice(0, 3), quaternion_wxyz: p.slice(3, 7) });

/// Transform flat xyz points by a pose into a new Float32Array.
export function transformPoints(pose, pts) {
  const R = quatToRows(pose[3], pose[4], pose[5], pose[6]);
  const out = new Float32Array(pts.length);
  for (let i = 0; i < pts.length; i += 3) {
    const x = pts[i], y = pts[i + 1], z = pts[i + 2];
    out[i] = R[0][0] * x + R[0][1] * y + R[0][2] * z + pose[0];
    out[i + 1] = R[1][0] * x + R[1][1] * y + R[1][2] * z + pose[1];
    out[i + 2] = R[2][0] * x + R[2][1] * y + R[2][2] * z + pose[2];
  }
  return out;
}

/// Bounds [minx, miny, minz, maxx, maxy, maxz] of flat points.
export function boundsOf(pts) {
  const b = [Infinity, Infinity, Infinity, -Infinity, -Infinity, -Infinity];
  for (let i = 0; i < pts.length; i += 3) {
    for (let k = 0; k < 3; k++) {
      const v = pts[i + k];
      if (v < b[k]) b[k] = v;
      if (v > b[k + 3]) b[k + 3] = v;
    }
  }
  return b;
}

/// Roll, pitch, yaw (radians) of a quaternion [w, x, y, z] (inverse of quatFromRpy).
export function quatToRpy(q) {
  const [w, x, y, z] = q;
  const roll = Math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y));
  const pitch = Math.asin(Math.max(-1, Math.min(1, 2 * (w * y - z * x))));
  const yaw = Math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
  return [roll, pitch, yaw];
}
