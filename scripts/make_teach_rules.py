#!/usr/bin/env python3
"""Writes data/teach_rules.json: how the team placed the shipped demonstrations.

Each rule says which object, how it rests on the table (which mesh axis points up), the preshape,
the approach direction, the closing axis and the height at which the grasp centres. These were
chosen by the team, by hand, to mirror the paper's Fig. 1b (side grasps on cylinders, grasps on
boxes, top grasps on cylinders and bottle caps). `protograsp teach` then slides the SDH along the
approach to the deepest pose that does not penetrate the object and checks that the object lies
between the fingers; its output is data/demos.json. Run from the repository root:

    python3 scripts/make_teach_rules.py && cargo run --release --bin protograsp -- teach data/teach_rules.json --out data/demos.json
"""
import json, math, os

HERE = os.path.dirname(os.path.abspath(__file__))
DATA = os.path.join(HERE, "..", "data")

def load_vertices(path):
    vs = []
    with open(os.path.join(DATA, path)) as f:
        for line in f:
            if line.startswith("v "):
                a = line.split()
                vs.append((float(a[1]), float(a[2]), float(a[3])))
    return vs

def quat_axis_angle(axis, deg):
    h = math.radians(deg) / 2
    s = math.sin(h)
    return (math.cos(h), axis[0] * s, axis[1] * s, axis[2] * s)

def rotate(q, v):
    w, x, y, z = q
    # v' = q v q*
    ix = w * v[0] + y * v[2] - z * v[1]
    iy = w * v[1] + z * v[0] - x * v[2]
    iz = w * v[2] + x * v[1] - y * v[0]
    iw = -x * v[0] - y * v[1] - z * v[2]
    return (ix * w + iw * -x + iy * -z - iz * -y,
            iy * w + iw * -y + iz * -x - ix * -z,
            iz * w + iw * -z + ix * -y - iy * -x)

# name -> (mesh, rest rotation (w, x, y, z) taking mesh coordinates to the world)
OBJECTS = {
    "bleach": ("meshes/ycb/bleach_cleanser.obj", (1, 0, 0, 0)),
    "cracker": ("meshes/ycb/cracker_box.obj", quat_axis_angle((0, 1, 0), -90)),
    "sugar": ("meshes/ycb/sugar_box.obj", quat_axis_angle((0, 1, 0), -90)),
    "shampoo": ("meshes/ycb/shampoo.obj", quat_axis_angle((1, 0, 0), 90)),
    "soup": ("meshes/ycb/tomato_soup_can.obj", (1, 0, 0, 0)),
    "chefcan": ("meshes/ycb/master_chef_can.obj", (1, 0, 0, 0)),
    "meatcan": ("meshes/ycb/potted_meat_can.obj", (1, 0, 0, 0)),
    "mustard": ("meshes/ycb/mustard_bottle.obj", (1, 0, 0, 0)),
    # Lying flat or on their side: the low objects of the top grasps ("flat" below).
    "sugar-flat": ("meshes/ycb/sugar_box.obj", (1, 0, 0, 0)),
    "soup-lying": ("meshes/ycb/tomato_soup_can.obj", quat_axis_angle((1, 0, 0), 90)),
    "chefcan-lying": ("meshes/ycb/master_chef_can.obj", quat_axis_angle((1, 0, 0), 90)),
}

# (object, preshape, kind, azimuth deg or None, height fraction)
# side: the hand comes from azimuth theta toward the object's vertical axis, closing
# horizontally; top: the hand comes down onto the top (cap) of the object.
GRASPS = [
    ("soup", "parallel", "side", 0, 0.5), ("soup", "parallel", "side", 90, 0.5),
    ("soup", "parallel", "side", 180, 0.55), ("soup", "parallel", "side", 270, 0.45),
    ("chefcan", "parallel", "side", 0, 0.5), ("chefcan", "parallel", "side", 120, 0.45),
    ("chefcan", "parallel", "side", 240, 0.55),
    ("meatcan", "parallel", "side", 0, 0.5), ("meatcan", "parallel", "side", 180, 0.5),
    ("meatcan", "parallel", "side", 90, 0.5),
    ("mustard", "parallel", "side", 0, 0.4), ("mustard", "parallel", "side", 180, 0.5),
    ("mustard", "parallel", "side", 0, 0.6),
    ("bleach", "parallel", "side", 90, 0.4), ("bleach", "parallel", "side", 270, 0.5),
    ("bleach", "parallel", "side", 90, 0.6),
    ("cracker", "parallel", "side", 90, 0.5), ("cracker", "parallel", "side", 270, 0.5),
    ("cracker", "parallel", "side", 90, 0.75), ("cracker", "parallel", "side", 270, 0.7),
    ("sugar", "parallel", "side", 90, 0.5), ("sugar", "parallel", "side", 270, 0.7),
    ("sugar", "parallel", "side", 0, 0.5), ("sugar", "parallel", "side", 180, 0.6),
    ("shampoo", "parallel", "side", 90, 0.5), ("shampoo", "parallel", "side", 0, 0.4),
    ("shampoo", "parallel", "side", 270, 0.6),
    ("soup", "cylindric", "top", None, None), ("chefcan", "cylindric", "top", None, None),
    ("bleach", "cylindric", "top", None, None), ("mustard", "cylindric", "top", None, None),
    ("shampoo", "cylindric", "top", None, None),
    # flat: the hand comes down onto a low object (a box lying flat, a can on its side) and
    # closes across it, along the azimuth (0: world x) at this offset from the centre along
    # the object's length; the fingertips keep clear of the table (the rule's table_z).
    ("sugar-flat", "parallel", "flat", 90, 0.0), ("sugar-flat", "parallel", "flat", 90, 0.05),
    ("soup-lying", "parallel", "flat", 0, 0.0), ("chefcan-lying", "parallel", "flat", 0, 0.02),
    # Wide pinches (a sixth element: the preshape opening, degrees): a box lying flat that is
    # longer than the standard 30-degree fingers span (their inner faces 11 cm apart), the
    # sugar box along its 17.6 cm at 75 degrees (19.5 cm apart). The cracker box across its
    # 16.4 cm fails at any opening: it is 7.2 cm tall, and the closing proximal links come
    # down on its top face.
    ("sugar-flat", "parallel", "flat", 0, 0.0, 75), ("sugar-flat", "parallel", "flat", 0, 0.02, 75),
]

PLACE = (0.6, 0.0)  # where each object stands on the table (z = 0 is the table top)

def main():
    rules = []
    counts = {}
    for obj, preshape, kind, az, frac, *wide in GRASPS:
        mesh, q = OBJECTS[obj]
        vs = [rotate(q, v) for v in load_vertices(mesh)]
        lo = [min(v[i] for v in vs) for i in range(3)]
        hi = [max(v[i] for v in vs) for i in range(3)]
        # Object pose: rest rotation, bounding-box centre over PLACE, bottom on the table.
        t = (PLACE[0] - (lo[0] + hi[0]) / 2, PLACE[1] - (lo[1] + hi[1]) / 2, -lo[2])
        height = hi[2] - lo[2]
        if kind == "side":
            th = math.radians(az)
            target = (PLACE[0], PLACE[1], frac * height)
            approach = (-math.cos(th), -math.sin(th), 0.0)
            closing = (-math.sin(th), math.cos(th), 0.0)
            note = f"side grasp on the {obj} from azimuth {az} deg at {int(frac * 100)} % of its height"
        elif kind == "flat":
            th = math.radians(az)
            closing = (math.cos(th), math.sin(th), 0.0)
            along = (-math.sin(th), math.cos(th), 0.0)
            target = (PLACE[0] + frac * along[0], PLACE[1] + frac * along[1], height - 0.015)
            approach = (0.0, 0.0, -1.0)
            note = (f"top grasp across the {obj.split('-')[0]} lying on the table, "
                    f"{int(round(frac * 1000))} mm off its centre")
        else:
            top = [v for v in vs if v[2] > hi[2] - 0.02]
            cx = sum(v[0] for v in top) / len(top) + t[0]
            cy = sum(v[1] for v in top) / len(top) + t[1]
            target = (cx, cy, height - 0.03)
            approach = (0.0, 0.0, -1.0)
            closing = (1.0, 0.0, 0.0)
            note = f"top grasp on the {obj}'s top (cap) centre"
        counts[obj] = counts.get(obj, 0) + 1
        rule = {
            "id": f"{obj}-{preshape}-{counts[obj]}",
            "object": mesh,
            "object_pose": {"position": list(t), "quaternion_wxyz": list(q)},
            "preshape": preshape,
            "target": list(target),
            "approach": list(approach),
            "closing_axis": list(closing),
            "note": note,
        }
        if kind == "flat":
            rule["grip"] = "tips"
            rule["table_z"] = 0.0
        if wide:
            rule["opening"] = math.radians(wide[0])
            rule["note"] += f", opened {wide[0]} deg"
        rules.append(rule)
    out = {
        "provenance": "Placed by the protograsp team (not converted from any grasp dataset): "
        "scripts/make_teach_rules.py states each grasp's object rest pose, preshape, approach, "
        "closing axis and height by hand, mirroring the paper's Fig. 1b; `protograsp teach` "
        "chose the standoff (deepest non-penetrating pose minus 4 mm) and checked that the "
        "object lies between the fingers.",
        "grasps": rules,
    }
    with open(os.path.join(DATA, "teach_rules.json"), "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")
    print(f"wrote {len(rules)} rules")

main()
