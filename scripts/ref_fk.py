#!/usr/bin/env python3
"""Independent reference forward kinematics for the kinematics tests.

Parses the vendored URDFs with xml.etree (no ROS, no numpy) and composes 4x4 homogeneous
matrices: origin = Trans(xyz) * Rz(yaw) * Ry(pitch) * Rx(roll), then Rot(axis, q) for revolute
joints and Trans(axis * q) for prismatic ones, mimic joints following their leader.

Prints Rust constants for tests/tests/kinematics_fk.rs. Regenerate with

    python3 scripts/ref_fk.py > /tmp/ref.rs

and paste the block between the `// BEGIN ref_fk.py` and `// END ref_fk.py` markers.
"""
import math
import os
import sys
import xml.etree.ElementTree as ET

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "robots")
IIWA = os.path.join(ROOT, "kuka-iiwa", "iiwa7_expanded.urdf")
SDH = os.path.join(ROOT, "schunk-sdh", "sdh_expanded.urdf")


def matmul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]


def trans(v):
    return [[1, 0, 0, v[0]], [0, 1, 0, v[1]], [0, 0, 1, v[2]], [0, 0, 0, 1]]


def rot_axis(a, q):
    # Rodrigues
    n = math.sqrt(sum(x * x for x in a))
    x, y, z = (c / n for c in a)
    c, s = math.cos(q), math.sin(q)
    C = 1 - c
    return [
        [c + x * x * C, x * y * C - z * s, x * z * C + y * s, 0],
        [y * x * C + z * s, c + y * y * C, y * z * C - x * s, 0],
        [z * x * C - y * s, z * y * C + x * s, c + z * z * C, 0],
        [0, 0, 0, 1],
    ]


def origin(el):
    o = el.find("origin")
    xyz = [0.0, 0.0, 0.0]
    rpy = [0.0, 0.0, 0.0]
    if o is not None:
        if o.get("xyz"):
            xyz = [float(v) for v in o.get("xyz").split()]
        if o.get("rpy"):
            rpy = [float(v) for v in o.get("rpy").split()]
    r, p, y = rpy
    m = trans(xyz)
    m = matmul(m, rot_axis([0, 0, 1], y))
    m = matmul(m, rot_axis([0, 1, 0], p))
    m = matmul(m, rot_axis([1, 0, 0], r))
    return m


def load(path):
    root = ET.parse(path).getroot()
    joints = {}
    for j in root.findall("joint"):
        ax = j.find("axis")
        mimic = j.find("mimic")
        joints[j.get("name")] = dict(
            type=j.get("type"),
            parent=j.find("parent").get("link"),
            child=j.find("child").get("link"),
            origin=origin(j),
            axis=[float(v) for v in ax.get("xyz").split()] if ax is not None else [1.0, 0.0, 0.0],
            mimic=(mimic.get("joint"), float(mimic.get("multiplier", "1")), float(mimic.get("offset", "0")))
            if mimic is not None
            else None,
        )
    return joints


def link_poses(joints, root, values):
    """Pose of every link below `root` in the root frame; values: joint name -> position."""
    out = {root: trans([0, 0, 0])}
    changed = True
    while changed:
        changed = False
        for name, j in joints.items():
            if j["parent"] in out and j["child"] not in out:
                m = matmul(out[j["parent"]], j["origin"])
                if j["type"] in ("revolute", "continuous", "prismatic"):
                    if j["mimic"] is not None:
                        lead, mul, off = j["mimic"]
                        q = mul * values[lead] + off
                    else:
                        q = values[name]
                    if j["type"] == "prismatic":
                        m = matmul(m, trans([a * q for a in j["axis"]]))
                    else:
                        m = matmul(m, rot_axis(j["axis"], q))
                out[j["child"]] = m
                changed = True
    return out


def quat_wxyz(m):
    # Shepperd's method, w >= 0
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        w, x, y, z = 0.25 * s, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s
    elif m[0][0] > m[1][1] and m[0][0] > m[2][2]:
        s = math.sqrt(1.0 + m[0][0] - m[1][1] - m[2][2]) * 2
        w, x, y, z = (m[2][1] - m[1][2]) / s, 0.25 * s, (m[0][1] + m[1][0]) / s, (m[0][2] + m[2][0]) / s
    elif m[1][1] > m[2][2]:
        s = math.sqrt(1.0 + m[1][1] - m[0][0] - m[2][2]) * 2
        w, x, y, z = (m[0][2] - m[2][0]) / s, (m[0][1] + m[1][0]) / s, 0.25 * s, (m[1][2] + m[2][1]) / s
    else:
        s = math.sqrt(1.0 + m[2][2] - m[0][0] - m[1][1]) * 2
        w, x, y, z = (m[1][0] - m[0][1]) / s, (m[0][2] + m[2][0]) / s, (m[1][2] + m[2][1]) / s, 0.25 * s
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    return [w, x, y, z]


def fmt(v):
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


# Arm configurations: zero, a hand-picked bent pose, and two pseudo-random ones (fixed).
IIWA_Q = [
    [0, 0, 0, 0, 0, 0, 0],
    [0.3, -0.5, 0.7, 1.2, -0.4, 0.9, -1.1],
    [-2.1, 1.4, -0.6, -1.9, 2.5, -1.7, 2.9],
    [1.0, 2.0, 2.9, -0.1, -2.9, 0.05, -3.0],
]
IIWA_LINKS = ["iiwa_link_%d" % i for i in range(1, 8)] + ["iiwa_link_ee"]

SDH_Q = [
    # knuckle, 12, 13, 22, 23, thumb 2, thumb 3 (finger_21 mimics the knuckle)
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0471975511965976, -0.5, 0.4, -0.3, 0.2, 0.6, -0.7],
]
SDH_JOINTS = [
    "sdh_knuckle_joint",
    "sdh_finger_12_joint",
    "sdh_finger_13_joint",
    "sdh_finger_22_joint",
    "sdh_finger_23_joint",
    "sdh_thumb_2_joint",
    "sdh_thumb_3_joint",
]
SDH_LINKS = [
    "sdh_finger_11_link",
    "sdh_finger_12_link",
    "sdh_finger_13_link",
    "sdh_finger_21_link",
    "sdh_finger_22_link",
    "sdh_finger_23_link",
    "sdh_thumb_1_link",
    "sdh_thumb_2_link",
    "sdh_thumb_3_link",
    "sdh_grasp_link",
]


def main():
    out = sys.stdout
    out.write("// BEGIN ref_fk.py (python3 scripts/ref_fk.py)\n")
    arm = load(IIWA)
    out.write("/// (q, [(link, position, quaternion wxyz)]) in the iiwa_link_0 frame.\n")
    out.write("pub const IIWA_REF: &[([f64; 7], &[(&str, [f64; 3], [f64; 4])])] = &[\n")
    for q in IIWA_Q:
        vals = {"iiwa_joint_%d" % (i + 1): v for i, v in enumerate(q)}
        poses = link_poses(arm, "iiwa_link_0", vals)
        out.write("    (\n        %s,\n        &[\n" % fmt(q))
        for l in IIWA_LINKS:
            m = poses[l]
            out.write('            ("%s", %s, %s),\n' % (l, fmt([m[0][3], m[1][3], m[2][3]]), fmt(quat_wxyz(m))))
        out.write("        ],\n    ),\n")
    out.write("];\n")
    hand = load(SDH)
    out.write("/// Joint order of SDH_REF's q.\n")
    out.write("pub const SDH_REF_JOINTS: [&str; 7] = [%s];\n" % ", ".join('"%s"' % j for j in SDH_JOINTS))
    out.write("/// (q, [(link, position, quaternion wxyz)]) in the sdh_palm_link frame.\n")
    out.write("pub const SDH_REF: &[([f64; 7], &[(&str, [f64; 3], [f64; 4])])] = &[\n")
    for q in SDH_Q:
        vals = dict(zip(SDH_JOINTS, q))
        poses = link_poses(hand, "sdh_palm_link", vals)
        out.write("    (\n        %s,\n        &[\n" % fmt(q))
        for l in SDH_LINKS:
            m = poses[l]
            out.write('            ("%s", %s, %s),\n' % (l, fmt([m[0][3], m[1][3], m[2][3]]), fmt(quat_wxyz(m))))
        out.write("        ],\n    ),\n")
    out.write("];\n// END ref_fk.py\n")


if __name__ == "__main__":
    main()
