#!/usr/bin/env python3
"""Cross-check firmware-sim's grasp judge against an independent physics engine (pybullet).

Development tool, not part of CI. Needs `pip install pybullet numpy` (pybullet 3.2.7 installs
from a wheel here in a few seconds).

    protograsp evaluate --dump-physics /tmp/grasps.json      # the judged grasps
    python3 scripts/validate_physics.py /tmp/grasps.json [--json OUT] [--limit N]

For every judged grasp in the dump (every evaluation scene whose hand closed without a
collision on approach) and every (mass, friction) variant the judge also decided, it builds
in pybullet:

* the table: the plane z = 0 (friction 0.5);
* the object: its collision mesh (the YCB meshes' convex decomposition, or the convex hull of
  the mesh for the KIT scans), scaled and placed as in the scene, with the variant's mass, its
  centre of mass where the judge put it (uniform density), lateral friction mu (pybullet
  multiplies the two bodies' coefficients; the fingers have 1.0);
* the hand, as boxes at the judged contact configuration: the palm and knuckle boxes on a lift
  carriage (a prismatic joint along world z, velocity-controlled), and each touching finger's
  proximal and distal boxes on a prismatic joint along the finger's mean contact normal,
  first backed off along it until it just touches pybullet's collision geometry (which
  differs from the judge's mesh by a few millimetres). `--fingers held` (default): a stiff
  position servo 2 mm into the object whose force limit is the grip force (a stalled SDH
  finger is position-held with a current limit: any normal force up to the grip force, as
  the judge assumes). `--fingers force`: a constant force along the joint, the judge's
  balanced squeeze (the grip force on every finger when the judge found no squeeze), the
  finger following the object over 3 cm of travel. Gravity on the hand is compensated.

It then squeezes for 0.3 s with the object on the table, lifts 10 cm (0.5 m/s^2 up to
0.1 m/s, then constant speed, then 0.5 m/s^2 down), holds 0.5 s, and classifies from the
object's motion relative to the fingers holding it (mean over the touching fingers) between
the start of the lift and the end:

* failure: the object rose less than half the lift or moved more than 3 cm in the hand;
* loose: it moved more than 5 mm or turned more than 5 degrees in the hand;
* firm: otherwise.

The same is run with the object 1.5 times heavier (the judge's firm margin) to check the
judge's "resists the load with margin" directly. Reported: agreement of the judge's outcome
with pybullet's (three classes and success / failure), the confusion matrix, and the agreement
of the judge's two static propositions (lambda_full >= 1: nothing slips under the load;
lambda_full >= 1.5: nothing slips under 1.5 times the load) with pybullet's no-motion runs.
"""
import argparse
import json
import math
import sys

import numpy as np

try:
    import pybullet as p
except ImportError:  # pragma: no cover
    sys.exit("validate_physics.py needs pybullet: pip install pybullet")

DT = 1.0 / 1000.0
SETTLE = 0.3
LIFT = 0.10
ACC = 0.5
VMAX = 0.10
HOLD = 0.5
TRAVEL = 0.03
PRELOAD = 0.002
MODE = "held"
FINGER_MASS = 0.2
CARRIAGE_MASS = 2.0
LOOSE_T = 0.005
LOOSE_R = math.radians(5.0)
DROP_T = 0.03


def qconj(q):
    return [-q[0], -q[1], -q[2], q[3]]


def wxyz_to_xyzw(q):
    return [q[1], q[2], q[3], q[0]]


def rot(q_xyzw):
    return np.array(p.getMatrixFromQuaternion(q_xyzw)).reshape(3, 3)


def lift_velocity(t):
    """Velocity profile of the lift carriage at time t after the lift starts."""
    ta = VMAX / ACC
    da = 0.5 * ACC * ta * ta
    tc = (LIFT - 2 * da) / VMAX
    if t < ta:
        return ACC * t
    if t < ta + tc:
        return VMAX
    if t < 2 * ta + tc:
        return VMAX - ACC * (t - ta - tc)
    return 0.0


def lift_duration():
    ta = VMAX / ACC
    return 2 * ta + (LIFT - ACC * ta * ta) / VMAX


def build_hand(g, forces):
    """The hand as one multibody: fixed base, lift carriage (palm, knuckles), three fingers."""
    palm = g["palm"]
    carriage_boxes = [palm] + [f["boxes"][0] for f in g["fingers"]]  # knuckles
    def compound(boxes, origin):
        shapes, pos, orn = [], [], []
        for b in boxes:
            shapes.append(p.GEOM_BOX)
            pos.append(list(np.array(b["center"]) - origin))
            orn.append(wxyz_to_xyzw(b["quaternion_wxyz"]))
        return p.createCollisionShapeArray(
            shapeTypes=shapes,
            halfExtents=[b["half"] for b in boxes],
            collisionFramePositions=pos,
            collisionFrameOrientations=orn,
        )
    origin = np.zeros(3)
    link_shapes = [compound(carriage_boxes, origin)]
    link_masses = [CARRIAGE_MASS]
    link_parents = [0]
    link_types = [p.JOINT_PRISMATIC]
    link_axes = [[0, 0, 1]]
    link_inertial = [list(np.array(palm["center"]))]
    fingers = []
    for f in g["fingers"]:
        boxes = f["boxes"][1:]
        touching = f["stall"] == "object" and np.linalg.norm(f["push"]) > 0.5
        axis = f["push"] if touching else [0, 0, 1]
        link_shapes.append(compound(boxes, origin))
        link_masses.append(FINGER_MASS)
        link_parents.append(1)
        link_types.append(p.JOINT_PRISMATIC if touching else p.JOINT_FIXED)
        link_axes.append(axis)
        link_inertial.append(list(np.mean([b["center"] for b in boxes], axis=0)))
        fingers.append(touching)
    n = len(link_shapes)
    body = p.createMultiBody(
        baseMass=0,
        basePosition=[0, 0, 0],
        linkMasses=link_masses,
        linkCollisionShapeIndices=link_shapes,
        linkVisualShapeIndices=[-1] * n,
        linkPositions=[[0, 0, 0]] * n,
        linkOrientations=[[0, 0, 0, 1]] * n,
        linkInertialFramePositions=link_inertial,
        linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
        linkParentIndices=link_parents,
        linkJointTypes=link_types,
        linkJointAxis=link_axes,
    )
    for j in range(-1, n):
        p.changeDynamics(body, j, lateralFriction=1.0, spinningFriction=0.0, rollingFriction=0.0)
    # Motors: the carriage holds its height (velocity control). Fingers, mode "held": a stiff
    # position servo PRELOAD into the object with the grip force as its force limit (a stalled
    # SDH finger is position-held with a current limit: any normal force up to the limit, the
    # judge's model); mode "force": a constant force along the joint (the judge's balanced
    # squeeze), the default motor off.
    p.setJointMotorControl2(body, 0, p.VELOCITY_CONTROL, targetVelocity=0.0, force=1e5)
    for k, touching in enumerate(fingers):
        if touching:
            p.changeDynamics(body, k + 1, jointLowerLimit=-TRAVEL, jointUpperLimit=TRAVEL, jointDamping=0.0, linearDamping=0.0)
            if MODE == "force":
                p.setJointMotorControl2(body, k + 1, p.VELOCITY_CONTROL, targetVelocity=0.0, force=0.0)
    return body, fingers


def push(body, fingers, forces, targets):
    for k, touching in enumerate(fingers):
        if not touching:
            continue
        if MODE == "force":
            p.setJointMotorControl2(body, k + 1, p.TORQUE_CONTROL, force=forces[k])
        else:
            p.setJointMotorControl2(body, k + 1, p.POSITION_CONTROL, targetPosition=targets[k], force=forces[k], positionGain=0.5, velocityGain=1.0)


def finger_forces(g, v):
    """Per finger: the force limit ("held") or the constant force ("force": the judge's
    balanced squeeze for this variant when the contacts can squeeze, else the grip force)."""
    sq = v.get("squeeze_forces")
    if MODE == "force" and sq is not None and v.get("squeeze", 0.0) >= 0.5:
        return [max(0.0, f) for f in sq]
    return [g["grip_force"]] * 3


def simulate(g, v, load_factor=1.0):
    mass, mu = v["mass"], v["friction"]
    p.resetSimulation()
    p.setGravity(0, 0, -9.81)
    p.setPhysicsEngineParameter(fixedTimeStep=DT, numSolverIterations=150, numSubSteps=0)
    plane = p.createCollisionShape(p.GEOM_PLANE)
    table = p.createMultiBody(0, plane)
    p.changeDynamics(table, -1, lateralFriction=0.5)
    mesh = g["collision"] or g["object"]
    s = g["scale"]
    col = p.createCollisionShape(p.GEOM_MESH, fileName=mesh, meshScale=[s, s, s])
    pose = g["pose"]
    t = np.array(pose[:3])
    q = wxyz_to_xyzw(pose[3:])
    com_local = rot(q).T @ (np.array(g["com"]) - t)
    m = mass * load_factor
    obj = p.createMultiBody(baseMass=m, baseCollisionShapeIndex=col, basePosition=list(t), baseOrientation=q, baseInertialFramePosition=list(com_local))
    p.changeDynamics(obj, -1, lateralFriction=mu, spinningFriction=0.0, rollingFriction=0.0, restitution=0.0)
    forces = finger_forces(g, v)
    hand, fingers = build_hand(g, forces)
    # The collision mesh differs from the judge's (visual) mesh by a few millimetres: start
    # each touching finger just touching pybullet's geometry (0.3 mm in), backed off along its
    # axis; and open the others clear of it.
    backoff = []
    for k, t in enumerate(fingers):
        j = k + 1
        if not t:
            continue
        q = 0.0
        for _ in range(6):
            cps = p.getClosestPoints(hand, obj, 0.01, linkIndexA=j)
            dmin = min([c[8] for c in cps]) if cps else 0.01
            if dmin >= -0.0005:
                break
            q -= (-dmin) - 0.0003
            p.resetJointState(hand, j, q)
        backoff.append(q)
    targets = [0.0, 0.0, 0.0]
    it = iter(backoff)
    for k, t in enumerate(fingers):
        if t:
            targets[k] = next(it) + PRELOAD
    masses = [CARRIAGE_MASS] + [FINGER_MASS] * 3
    touching = [k + 1 for k, t in enumerate(fingers) if t]

    def compensate():
        for j, mj in enumerate(masses):
            st = p.getLinkState(hand, j, computeForwardKinematics=True)
            p.applyExternalForce(hand, j, [0, 0, 9.81 * mj], st[0], p.WORLD_FRAME)
        push(hand, fingers, forces, targets)

    def rel():
        """The object's pose in the frame of each touching finger (the carriage when none)."""
        po, oo = p.getBasePositionAndOrientation(obj)
        out = []
        for j in touching or [0]:
            st = p.getLinkState(hand, j, computeForwardKinematics=True)
            inv = p.invertTransform(st[4], st[5])
            out.append(p.multiplyTransforms(inv[0], inv[1], po, oo))
        return out, po

    for _ in range(int(SETTLE / DT)):
        compensate()
        p.stepSimulation()
    r0, start = rel()
    steps = int((lift_duration() + HOLD) / DT)
    for i in range(steps):
        v = lift_velocity(i * DT)
        p.setJointMotorControl2(hand, 0, p.VELOCITY_CONTROL, targetVelocity=v, force=1e5)
        compensate()
        p.stepSimulation()
    r1, end = rel()
    # Slip: the object's mean motion relative to the fingers holding it.
    dts, angs = [], []
    for (a_p, a_o), (b_p, b_o) in zip(r0, r1):
        dts.append(float(np.linalg.norm(np.array(b_p) - np.array(a_p))))
        dq = p.getDifferenceQuaternion(a_o, b_o)
        angs.append(2 * math.acos(min(1.0, abs(dq[3]))))
    dt, ang = float(np.mean(dts)), float(np.mean(angs))
    rise = end[2] - start[2]
    if rise < 0.5 * LIFT or dt > DROP_T:
        out = "failure"
    elif dt > LOOSE_T or ang > LOOSE_R:
        out = "loose"
    else:
        out = "firm"
    return out, dt, ang, rise, backoff


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("dump")
    ap.add_argument("--json", help="write per-run results here")
    ap.add_argument("--limit", type=int, help="only the first N grasps")
    ap.add_argument("--scene-only", action="store_true", help="only each scene's own mass and friction")
    ap.add_argument("--fingers", choices=["held", "force"], default="held", help="finger model (see the docs)")
    a = ap.parse_args()
    global MODE
    MODE = a.fingers
    d = json.load(open(a.dump))
    p.connect(p.DIRECT)
    runs = []
    grasps = d["grasps"][: a.limit] if a.limit else d["grasps"]
    for g in grasps:
        variants = g["variants"]
        if a.scene_only:
            variants = [v for v in variants if v.get("scene")]
        for v in variants:
            out1, dt1, ang1, rise1, back = simulate(g, v, 1.0)
            outm, dtm, angm, _, _ = simulate(g, v, g["firm_margin"])
            r = {
                "scene": g["scene"], "mass": v["mass"], "friction": v["friction"],
                "judge": v["outcome"], "lambda_full": v["lambda_full"], "lambda_force": v["lambda_force"],
                "pybullet": out1, "slip_mm": dt1 * 1e3, "turn_deg": math.degrees(ang1), "rise_mm": rise1 * 1e3,
                "pybullet_margin_load": outm, "backoff_mm": [b * 1e3 for b in back],
            }
            runs.append(r)
            print("%-20s m %.3f mu %.1f  judge %-7s (lambda %s)  pybullet %-7s slip %6.1f mm turn %5.1f deg | at 1.5x load %s" % (
                g["scene"], v["mass"], v["friction"], v["outcome"],
                "-" if v["lambda_full"] is None else "%.2f" % v["lambda_full"], out1, dt1 * 1e3, math.degrees(ang1), outm), "back-off", ["%.1f" % (b * 1e3) for b in back], flush=True)
    n = len(runs)
    if n == 0:
        sys.exit("no judged grasp in the dump")
    classes = ["firm", "loose", "failure"]
    exact = sum(r["judge"] == r["pybullet"] for r in runs)
    succ = sum((r["judge"] != "failure") == (r["pybullet"] != "failure") for r in runs)
    conf = {j: {q: sum(1 for r in runs if r["judge"] == j and r["pybullet"] == q) for q in classes} for j in classes}
    # Static propositions.
    def holds(r, key):
        return r[key] == "firm"
    lam = [r for r in runs if r["lambda_full"] is not None]
    p1 = sum(((r["lambda_full"] >= 1.0) == holds(r, "pybullet")) for r in lam)
    p15 = sum(((r["lambda_full"] >= 1.5) == holds(r, "pybullet_margin_load")) for r in lam)
    print()
    print("runs %d (grasps %d)" % (n, len(grasps)))
    print("outcome agreement (firm / loose / failure): %d / %d = %.1f %%" % (exact, n, 100.0 * exact / n))
    print("success agreement (firm or loose vs failure): %d / %d = %.1f %%" % (succ, n, 100.0 * succ / n))
    print("confusion (rows judge, columns pybullet):")
    print("            " + " ".join("%8s" % c for c in classes))
    for j in classes:
        print("  %-9s " % j + " ".join("%8d" % conf[j][q] for q in classes))
    if lam:
        print("lambda_full >= 1   vs pybullet no motion at 1x load:   %d / %d = %.1f %%" % (p1, len(lam), 100.0 * p1 / len(lam)))
        print("lambda_full >= 1.5 vs pybullet no motion at 1.5x load: %d / %d = %.1f %%" % (p15, len(lam), 100.0 * p15 / len(lam)))
    if a.json:
        json.dump({"runs": runs, "agreement": exact / n, "success_agreement": succ / n, "confusion": conf}, open(a.json, "w"), indent=1)


if __name__ == "__main__":
    main()
