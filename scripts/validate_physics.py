#!/usr/bin/env python3
"""Cross-check firmware-sim's grasp grading against an independent physics engine (pybullet).

Development tool, not part of CI. Needs `pip install pybullet numpy scipy` (pybullet 3.2.7
installs from a wheel here in a few seconds; scipy for the objects' convex hulls' inertia).

    protograsp evaluate --dump-physics /tmp/grasps.json      # graded by the engine (default)
    python3 scripts/validate_physics.py /tmp/grasps.json [--json OUT] [--limit N] [--only SCENE]
        [--split test] [--jobs 2] [--set NAME=VALUE]
    python3 scripts/validate_physics.py --statics /tmp/grasps.json   # the quasi-static judge
    # The synthetic tasks of firmware-sim/grade/tests/grade.rs, with their closed-form truth:
    cargo run --release -p protograsp-grade --example synthetic_dump -- /tmp/synthetic.json
    python3 scripts/validate_physics.py /tmp/synthetic.json

Default: every executed grasp the rigid-body engine (rapier, firmware-sim/grade) graded is
replayed whole in pybullet (approach, close, lift, hold, shake; see the comment above
`replay`), classified by the same documented rules, and compared with the rapier grade:
success and outcome agreement and the confusion matrix.

`--statics`: for every judged grasp in the dump (every evaluation scene whose hand closed without a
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
    ap.add_argument("--fingers", choices=["held", "force"], default="held", help="finger model of --statics (see the docs)")
    ap.add_argument("--trace", action="store_true", help="print the replay's contacts every 20 ms from the start of the approach")
    ap.add_argument("--jobs", type=int, default=1, help="replay in this many processes (results identical to one)")
    ap.add_argument("--split", help="replay only the executed grasps of this split (dev, test)")
    ap.add_argument("--only", help="replay only the executed grasps whose scene contains this")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override a replay constant (sensitivity runs), e.g. R_DT=0.0005 HOLD_STIFFNESS=0.005")
    ap.add_argument("--statics", action="store_true",
                    help="check the quasi-static judge's statics (the dump's `grasps`) instead of replaying the executed grasps")
    a = ap.parse_args()
    global MODE, TRACE
    MODE = a.fingers
    TRACE = a.trace
    for kv in a.set:
        k, _, val = kv.partition("=")
        if k not in globals() or not k.isupper():
            sys.exit("--set: no constant %s" % k)
        globals()[k] = type(globals()[k])(float(val))
    d = json.load(open(a.dump))
    if not a.statics:
        return main_replay(a, d)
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


# ---------------------------------------------------------------------------------------------
# Replay of whole executed grasps (default mode): the dump's "executed" entries.
#
# For every grasp the rigid-body engine (rapier, firmware-sim/grade) graded, the same task is
# rebuilt and simulated in pybullet, independently of the rapier code (its own engine, its own
# hand model from the URDF, the same task data and the same documented rules). Every modelling
# choice:
#
# * engine: pybullet (Bullet's Featherstone multibodies, sequential-impulse contacts), 1 ms
#   steps (R_DT), 50 solver iterations (R_SOLVER_ITERATIONS), pybullet's default rigid
#   contacts (no contactStiffness / contactDamping, no frictionAnchor, restitution 0, rolling
#   and spinning friction 0: friction about a contact normal comes from the several points
#   of a contact manifold, as in rapier);
# * table: a fixed box whose top is z = 0; pybullet multiplies the two bodies' friction
#   coefficients, so the table's is min(0.5, mu) / mu (the documented min rule against the
#   object) and the hand's 1.0 (pad-object friction = the object's mu);
# * object: one convex hull per part of the task (the parts rapier collides with) on one
#   rigid multibody (the first part the base, the others fixed links with 1e-4 of the mass
#   each at the centre of mass); its mass; its centre of mass (the task's, else the parts');
#   its inertia computed here from the parts at uniform density (exact, `object_inertia`),
#   given as principal moments and axes (pybullet's own would be the first part's bounding
#   box with all the mass);
# * hand: the SDH URDF itself (data/robots/schunk-sdh: its STL collision meshes, which
#   pybullet takes as convex hulls; its link masses and inertias), the palm as the floating
#   base (1000 kg, inertial frame at the palm frame, gravity compensated, its velocity set
#   every step to reach the wrist trajectory's pose at the end of the step), the fingers'
#   weight compensated (the hand's controller carries it); the URDF joint damping
#   (1 N m s/rad) and all link damping set to 0: the motors are the only joint forces;
# * motion: the task's wrist samples from the first one near the object (palm point
#   (0, 0, 0.11) within the object's radius + 0.2 m, or below z = 0.2 m), waits cut to 0.1 s;
#   on approach the knuckle and fingers are held at the sample's preshape and opening by
#   pybullet's implicit position motors (URDF effort 100 N m); then the fingers close at
#   1.25 closure/s along the SDH's closing line (proximal target from -opening to 0, distal
#   from opening to 25 deg (parallel) or 20 deg (cylindric) following the finger's own
#   proximal progress) on implicit position motors limited to F x 0.121 m (proximal) and
#   F x 0.0343 m (distal), twice for the thumb in the parallel preshape: a finger that
#   touches the object stalls there and presses at its limit;
# * after the closing ramp (1 / 1.25 s after the closing starts; then the rest of the 0.3 s
#   squeeze, the lift, hold and shake), default R_HOLD_MODEL = 2, the engine's model since
#   9e0759a, as explicit joint torques (TORQUE_CONTROL, the implicit motors off): the proximal
#   joint presses with its closing torque limit L at HOLD_LEAD = 0.01 rad ahead of the most-closed
#   angle it has reached since the ramp ended (a ratchet: it follows a receding surface),
#   tau = (L / HOLD_LEAD) (q_max + HOLD_LEAD - q); the distal joint is a spring of the same
#   stiffness about its angle at the end of the ramp; both clipped to +-BACKDRIVE L
#   (BACKDRIVE = 2: a push opens a closed finger only at twice its torque); the proximal joint
#   stops at the closed pose (limit 0) as in the engine. The engine's motors also damp,
#   2 sqrt(K I); R_MOTOR_DAMPING = 1 adds that explicitly, which at 1 ms steps is unstable on
#   the light links (2 of 4 test grasps thrown; firm again at 0.25 ms), so it is off.
#   R_HOLD_MODEL = 0 (an earlier variant): the closing motors keep pressing, the proximal
#   target at the end of the closing line, the distal target following the finger's own
#   proximal progress (R_PRESS_TO_CLOSED = 1: the closed distal flexion instead), both limited
#   to R_PRESS_FRACTION = 1 of the closing torque;
#   R_HOLD_MODEL = 1 (the engine's first model, for comparison): every finger is held where
#   it stalled, each proximal and distal joint a torsional spring about its stalled angle q_h,
#   tau = K (q_h + c HOLD_STIFFNESS - q) clipped to +-limit, K = limit / HOLD_STIFFNESS
#   (HOLD_STIFFNESS = 0.01 rad), c = HOLD_PRELOAD = 0.8 for the proximal joint (it keeps
#   squeezing with 80 % of its limit) and DIST_PRELOAD = 0 for the distal one; explicit joint
#   torques (TORQUE_CONTROL, the implicit motors off), undamped (HOLD_DAMPING = 0: at 1 ms a
#   critically damped explicit spring chattered, a two-step velocity oscillation, because a
#   distal link's effective inertia in the chain is far below its own).
#   Why the earlier replay dropped even the centred box in the first 50 ms of the lift: the
#   URDF's joint damping (1 N m s/rad, which pybullet applies) on links of 1e-4 kg m^2 at 1 ms
#   steps. With it the same pressing fingers (and 0.8 of the torque) threw the box away
#   (proximal -14.5 -> -19.5 deg within 10 ms of the lift start, contact lost by 20 ms,
#   failure); without it (R_JOINT_DAMPING = 0, the default; -1 restores the URDF's) the box is
#   carried (firm; 6 mm of settle at the load transfer). With the URDF damping at 0.2 ms
#   steps the lift holds (4 mm) but the shake drops it.
#   The pressing fingers push the object down into the table during the squeeze (their tips
#   move down as the proximal joints close, the pads' friction saturated, |F_t| = mu F_n):
#   15.7 N on the 0.3 kg box at 10 N grip (the table carrying 18.7 N), 33 N on a 0.11 kg mug
#   at 20 N; at the lift the friction must reverse, which is the settle;
# * lift to the task's lift pose (0.5 m/s^2 up to 0.1 m/s), hold 0.5 s, shake +-1 cm at 2 Hz
#   along world x then y (1 s each, sin^2 envelope), rest 0.3 s (the GradeParams defaults);
# * measures: the object's centre of mass and orientation in the palm frame (pybullet's base
#   position is the centre of mass), the approach push and tilt from the object's pose when
#   the approach starts, the table depth from the hand-table penetration distance (pybullet's
#   link AABBs overestimate a turned link's extent by up to 1 cm: they gave 8-18 mm where no
#   link went below the table top); the in-hand motion for loose/firm from the object's pose
#   in the palm once it is carried (the first sample after the palm rose R_CARRY_RISE = 2 cm,
#   or the hold), the motion from the end of the squeeze to then the settle (loose beyond
#   10 mm / 10 deg); sampled every MEASURE_PERIOD = 10 ms from the end of the squeeze, as the
#   engine does; the tilt is the object frame's up axis (pybullet's base orientation is the
#   inertial frame's, the principal axes);
# * classification: the documented rules of firmware-sim/grade/src/classify.rs, from the
#   object's motion (pushed > 2 cm or tilted > 15 deg on approach, a hand link > 3 mm into the
#   table, not lifted (< half the palm's rise at the end of the hold), dropped (> 3 cm from
#   where the palm held it after the shake, or below half the palm's rise): failure; moved
#   > 5 mm or turned > 5 deg relative to the palm during lift and hold: loose; else firm).
#
# Every constant below can be overridden for a sensitivity run: --set NAME=VALUE.

SDH_URDF = "data/robots/schunk-sdh/sdh_expanded.urdf"
TRACE = False
R_DT = 1.0 / 1000.0
R_SOLVER_ITERATIONS = 50
R_HOLD_MODEL = 2
HOLD_LEAD = 0.01
BACKDRIVE = 2.0
R_MOTOR_DAMPING = 0.0
ENGINE_PROX_INERTIA = 8e-4
ENGINE_DIST_INERTIA = 2e-4
R_PRESS_TO_CLOSED = 0
R_PRESS_FRACTION = 1.0
R_JOINT_DAMPING = 0.0
R_CARRY_RISE = 0.02
MEASURE_PERIOD = 0.01
R_SETTLE = 0.2
R_MAX_WAIT = 0.1
R_NEAR = 0.2
R_CLOSING_SPEED = 1.25
R_SQUEEZE = 0.3
R_HOLD = 0.5
R_SHAKE_A = 0.01
R_SHAKE_F = 2.0
R_SHAKE_T = 1.0
R_REST = 0.3
R_TABLE_MU = 0.5
PROX_LEVER = 0.0865 + 0.0343
DIST_LEVER = 0.0343
HOLD_PRELOAD = 0.8
DIST_PRELOAD = 0.0
HOLD_DAMPING = 0.0
HOLD_STIFFNESS = 0.01
PROX_INERTIA = 2e-3
DIST_INERTIA = 2e-4
PALM_MASS = 1000.0
MAX_OPENING = math.radians(80.0)
CLOSED_DISTAL = {"parallel": math.radians(25.0), "cylindric": math.radians(20.0)}
FINGERS = [("sdh_finger_12_joint", "sdh_finger_13_joint"),
           ("sdh_finger_22_joint", "sdh_finger_23_joint"),
           ("sdh_thumb_2_joint", "sdh_thumb_3_joint")]
KNUCKLES = ["sdh_knuckle_joint", "sdh_finger_21_joint"]


def pose_of(d):
    """(position, quaternion xyzw) of a dumped Pose."""
    return list(d["position"]), wxyz_to_xyzw(d["quaternion_wxyz"])


def sdh_urdf(repo):
    """The SDH URDF with mesh paths resolved, the palm as the root (no `world` link) and a
    1000 kg palm whose inertial frame is the link frame (the base pose is then the palm's)."""
    import os
    import re
    import tempfile
    text = open(os.path.join(repo, SDH_URDF)).read()
    text = text.replace("package://schunk_description/", os.path.join(repo, "data/robots/schunk-sdh") + "/")
    text = re.sub(r'<link name="world"\s*/>', "", text)
    # The frame-only links get a negligible inertial (pybullet would give them 1 kg).
    for frame in ("sdh_grasp_link", "sdh_tip_link"):
        text = text.replace('<link name="%s"/>' % frame, '<link name="%s"><inertial><mass value="1e-4"/>'
                            '<inertia ixx="1e-9" ixy="0" ixz="0" iyy="1e-9" iyz="0" izz="1e-9"/></inertial></link>' % frame)
    text = re.sub(r'<joint name="sdh_palm_joint".*?</joint>', "", text, flags=re.S)
    text = re.sub(r'(<link name="sdh_palm_link">\s*<inertial>).*?(</inertial>)',
                  r'\1<mass value="%g"/><origin xyz="0 0 0"/><inertia ixx="10" ixy="0" ixz="0" iyy="10" iyz="0" izz="10"/>\2' % PALM_MASS,
                  text, flags=re.S)
    f = tempfile.NamedTemporaryFile("w", suffix=".urdf", delete=False)
    f.write(text)
    f.close()
    return f.name


def trapezoid(d, a, v, t):
    if d <= 0:
        return 0.0, 0.0
    ta = v / a
    if a * ta * ta >= d:
        th = math.sqrt(d / a)
        if t < th:
            s = 0.5 * a * t * t
        elif t < 2 * th:
            u = 2 * th - t
            s = d - 0.5 * a * u * u
        else:
            s = d
        return s, 2 * th
    tc = (d - a * ta * ta) / v
    total = 2 * ta + tc
    if t < ta:
        s = 0.5 * a * t * t
    elif t < ta + tc:
        s = 0.5 * a * ta * ta + v * (t - ta)
    elif t < total:
        u = total - t
        s = d - 0.5 * a * u * u
    else:
        s = d
    return s, total


def slerp(q0, q1, u):
    q0 = np.array(q0, float)
    q1 = np.array(q1, float)
    d = float(np.dot(q0, q1))
    if d < 0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + u * (q1 - q0)
        return list(q / np.linalg.norm(q))
    th = math.acos(min(d, 1.0))
    q = (math.sin((1 - u) * th) * q0 + math.sin(u * th) * q1) / math.sin(th)
    return list(q / np.linalg.norm(q))


def trim(samples, parts, obj_pos):
    radius = max(math.sqrt(sum(c * c for c in v)) for part in parts for v in part)
    def near(s):
        pos, q = pose_of(s["palm"])
        c = np.array(pos) + rot(q) @ np.array([0.0, 0.0, 0.11])
        return np.linalg.norm(c - np.array(obj_pos)) <= radius + R_NEAR or c[2] <= R_NEAR
    start = next((i for i, s in enumerate(samples) if near(s)), len(samples) - 1)
    out, t = [], 0.0
    for k, s in enumerate(samples[start:]):
        if k > 0:
            prev = samples[start + k - 1]
            dt = max(s["t"] - prev["t"], 0.0)
            if prev["palm"] == s["palm"] and prev["knuckle"] == s["knuckle"] and prev["opening"] == s["opening"]:
                dt = min(dt, R_MAX_WAIT)
            t += dt
        out.append(dict(s, t=t))
    return out


def sample_at(s, t):
    if t >= s[-1]["t"]:
        x = s[-1]
        return pose_of(x["palm"]) + (x["knuckle"], x["opening"])
    if t <= s[0]["t"]:
        x = s[0]
        return pose_of(x["palm"]) + (x["knuckle"], x["opening"])
    k = next(i for i in range(1, len(s)) if s[i]["t"] > t)
    a, b = s[k - 1], s[k]
    u = (t - a["t"]) / (b["t"] - a["t"]) if b["t"] > a["t"] else 1.0
    pa, qa = pose_of(a["palm"])
    pb, qb = pose_of(b["palm"])
    pos = [pa[i] + u * (pb[i] - pa[i]) for i in range(3)]
    return pos, slerp(qa, qb, u), a["knuckle"] + u * (b["knuckle"] - a["knuckle"]), a["opening"] + u * (b["opening"] - a["opening"])


def object_inertia(parts, mass, com=None):
    """Centre of mass, principal moments and principal-axes quaternion (xyzw) of the object's
    convex parts at uniform density, object frame (parts summed, as rapier sums them). The
    task's centre of mass replaces the parts' when given (the inertia is then taken about it,
    parallel axis theorem)."""
    from scipy.spatial import ConvexHull
    vol = 0.0
    first = np.zeros(3)
    second = np.zeros((3, 3))  # integral of x x^T over the solid
    for part in parts:
        pts = np.array(part, float)
        h = ConvexHull(pts)
        c0 = pts[h.vertices].mean(axis=0)
        for tri in h.simplices:
            a, b, c = pts[tri[0]] - c0, pts[tri[1]] - c0, pts[tri[2]] - c0
            v = abs(np.dot(a, np.cross(b, c))) / 6.0
            # Tetrahedron (c0, a, b, c): centroid and second moment (exact).
            cen = c0 + (a + b + c) / 4.0
            m2 = (np.outer(a, a) + np.outer(b, b) + np.outer(c, c) + np.outer(a + b + c, a + b + c)) / 20.0
            second += v * (m2 + np.outer(c0, cen) + np.outer(cen, c0) - np.outer(c0, c0))
            first += v * cen
            vol += v
    pc = first / vol
    c = np.array(com, float) if com is not None else pc
    rho = mass / vol
    s2 = rho * second - mass * (np.outer(c, pc) + np.outer(pc, c)) + mass * np.outer(c, c)
    tensor = np.trace(s2) * np.eye(3) - s2
    w, vecs = np.linalg.eigh(tensor)
    if np.linalg.det(vecs) < 0:
        vecs[:, 2] = -vecs[:, 2]
    r = vecs
    # Rotation matrix to quaternion (xyzw).
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2
        q = [0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s]
    elif r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2
        q = [(r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s]
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2
        q = [(r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s, (r[1, 0] - r[0, 1]) / s]
    return list(c), [max(float(x), 1e-9) for x in w], q


def quat_angle(qa, qb):
    d = abs(float(np.dot(qa, qb)))
    return 2.0 * math.acos(min(d, 1.0))


def replay(x, urdf):
    """Simulate one executed grasp in pybullet; its outcome and measures."""
    task = x["task"]
    o = task["object"]
    p.resetSimulation()
    p.setGravity(0, 0, -9.81)
    p.setTimeStep(R_DT)
    p.setPhysicsEngineParameter(numSolverIterations=R_SOLVER_ITERATIONS)
    mu = o["friction"]
    table_col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[3, 3, 0.05])
    table = p.createMultiBody(0, table_col, basePosition=[0, 0, -0.05])
    p.changeDynamics(table, -1, lateralFriction=(min(R_TABLE_MU, mu) / mu) if mu > 0 else 0.0)
    opos, oq = pose_of(o["pose"])
    com, inertia_diag, inertia_q = object_inertia(o["parts"], o["mass"], o.get("com"))
    # One convex hull per part: the first the base (object frame, inertial frame at the
    # centre of mass and the principal axes of the parts' inertia, all but 1e-4 of the mass
    # per other part), the others rigidly attached links with their sliver of the mass at the
    # centre of mass.
    hulls = [p.createCollisionShape(p.GEOM_MESH, vertices=part) for part in o["parts"]]
    k = len(hulls) - 1
    link_m = 1e-4 * o["mass"]
    base_m = o["mass"] - k * link_m
    obj = p.createMultiBody(
        baseMass=base_m, baseCollisionShapeIndex=hulls[0], basePosition=opos,
        baseOrientation=oq, baseInertialFramePosition=com, baseInertialFrameOrientation=inertia_q,
        linkMasses=[link_m] * k, linkCollisionShapeIndices=hulls[1:], linkVisualShapeIndices=[-1] * k,
        linkPositions=[[0, 0, 0]] * k, linkOrientations=[[0, 0, 0, 1]] * k,
        linkInertialFramePositions=[com] * k, linkInertialFrameOrientations=[[0, 0, 0, 1]] * k,
        linkParentIndices=[0] * k, linkJointTypes=[p.JOINT_FIXED] * k, linkJointAxis=[[0, 0, 1]] * k)
    p.changeDynamics(obj, -1, localInertiaDiagonal=[v * base_m / o["mass"] for v in inertia_diag])
    for j in range(-1, k):
        p.changeDynamics(obj, j, lateralFriction=mu, restitution=0.0, linearDamping=0.0, angularDamping=0.0)
    samples = trim(task["approach"], o["parts"], opos)
    ppos, pq, knuckle0, opening0 = sample_at(samples, 0.0)
    hand = p.loadURDF(urdf, basePosition=ppos, baseOrientation=pq, useFixedBase=False,
                      flags=p.URDF_USE_INERTIA_FROM_FILE)
    names = {}
    for j in range(p.getNumJoints(hand)):
        info = p.getJointInfo(hand, j)
        names[info[1].decode()] = j
        p.changeDynamics(hand, j, lateralFriction=1.0, restitution=0.0, linearDamping=0.0, angularDamping=0.0)
        if R_JOINT_DAMPING >= 0:
            p.changeDynamics(hand, j, jointDamping=R_JOINT_DAMPING)
    p.changeDynamics(hand, -1, lateralFriction=1.0, restitution=0.0)
    # The engine's proximal limits: an empty finger stops at the end of the closing line
    # (the URDF allows +-90 degrees; a closed finger's ratchet would otherwise keep closing).
    for prox, _ in FINGERS:
        p.changeDynamics(hand, names[prox], jointLowerLimit=-MAX_OPENING - 0.2, jointUpperLimit=0.0)
    for n in KNUCKLES:
        p.resetJointState(hand, names[n], knuckle0)
    for prox, dist in FINGERS:
        p.resetJointState(hand, names[prox], -opening0)
        p.resetJointState(hand, names[dist], opening0)
    link_mass = [p.getDynamicsInfo(hand, j)[0] for j in range(p.getNumJoints(hand))]
    preshape = task["preshape"]
    F = task["force"]
    tau_p = min(F * PROX_LEVER, 100.0)
    tau_d = min(F * DIST_LEVER, 100.0)
    closed_d = CLOSED_DISTAL[preshape]
    grasp = samples[-1]
    gpos, gq = pose_of(grasp["palm"])
    lpos, lq = pose_of(task["lift"])
    lift_d = float(np.linalg.norm(np.array(lpos) - np.array(gpos)))
    _, lift_time = trapezoid(lift_d, 0.5, 0.1, 0.0)
    t_close = grasp["t"]
    t_lift = t_close + 1.0 / R_CLOSING_SPEED + R_SQUEEZE
    t_hold = t_lift + lift_time
    t_shake = t_hold + R_HOLD
    t_rest = t_shake + 2 * R_SHAKE_T
    t_end = t_rest + R_REST
    kn, op = grasp["knuckle"], grasp["opening"]
    m = dict(approach_shift=0.0, approach_tilt=0.0, table_depth=0.0, lift_shift=0.0, lift_turn=0.0,
             shake_shift=0.0, shake_turn=0.0, settle_shift=0.0, settle_turn=0.0)
    obj0 = None
    ref = None
    next_measure = math.inf
    # The object's up axis (object frame z) in its inertial frame.
    inertial_up = rot(inertia_q).T @ np.array([0, 0, 1.0])
    held = None
    ratchet = [-math.inf] * 3
    carried = R_CARRY_RISE <= 0.0
    t = -R_SETTLE
    g = 9.81

    def rel():
        bp, bq = p.getBasePositionAndOrientation(hand)
        op_, oq_ = p.getBasePositionAndOrientation(obj)
        ip, iq = p.invertTransform(bp, bq)
        c, q = p.multiplyTransforms(ip, iq, op_, oq_)
        return np.array(c), np.array(q)

    while t < t_end - 1e-9:
        tn = t + R_DT
        if tn <= t_close:
            tpos, tq, k_now, o_now = sample_at(samples, max(tn, 0.0))
        elif tn <= t_lift:
            tpos, tq, k_now, o_now = gpos, gq, kn, op
        else:
            s, _ = trapezoid(lift_d, 0.5, 0.1, tn - t_lift)
            u = s / lift_d if lift_d > 0 else 1.0
            tpos = [gpos[i] + u * (lpos[i] - gpos[i]) for i in range(3)]
            tq = slerp(gq, lq, u)
            k_now, o_now = kn, op
            if t_shake <= tn < t_rest:
                tau = tn - t_shake
                axis, tt = (0, tau) if tau < R_SHAKE_T else (1, tau - R_SHAKE_T)
                env = math.sin(math.pi * tt / R_SHAKE_T) ** 2
                tpos[axis] += R_SHAKE_A * env * math.sin(2 * math.pi * R_SHAKE_F * tt)
        # Palm velocity to reach the target at the end of the step.
        bp, bq = p.getBasePositionAndOrientation(hand)
        v = [(tpos[i] - bp[i]) / R_DT for i in range(3)]
        # World-frame rotation from the current orientation to the target: tq * bq^-1.
        _, dq = p.multiplyTransforms([0, 0, 0], tq, [0, 0, 0], qconj(list(bq)))
        if dq[3] < 0:
            dq = [-c for c in dq]
        sn = math.sqrt(dq[0] ** 2 + dq[1] ** 2 + dq[2] ** 2)
        ang = 2.0 * math.atan2(sn, dq[3])
        w = [dq[i] / sn * ang / R_DT for i in range(3)] if sn > 1e-12 else [0.0, 0.0, 0.0]
        p.resetBaseVelocity(hand, v, w)
        # Gravity compensation of the hand.
        p.applyExternalForce(hand, -1, [0, 0, PALM_MASS * g], bp, p.WORLD_FRAME)
        for j, mj in enumerate(link_mass):
            if mj > 0:
                ls = p.getLinkState(hand, j)
                p.applyExternalForce(hand, j, [0, 0, mj * g], ls[0], p.WORLD_FRAME)
        # Finger motors.
        for n in KNUCKLES:
            p.setJointMotorControl2(hand, names[n], p.POSITION_CONTROL, targetPosition=k_now, force=100.0)
        closing = tn > t_close
        s_ramp = min(max((tn - t_close) * R_CLOSING_SPEED, 0.0), 1.0)
        if s_ramp >= 1.0 and held is None and R_HOLD_MODEL in (1, 2):
            # End of the closing ramp: every finger is held where it stalled (explicit
            # torque from here on; the implicit velocity motors off).
            held = []
            for f, (prox, dist) in enumerate(FINGERS):
                held.append((p.getJointState(hand, names[prox])[0], p.getJointState(hand, names[dist])[0]))
                for n in (prox, dist):
                    p.setJointMotorControl2(hand, names[n], p.VELOCITY_CONTROL, targetVelocity=0.0, force=0.0)
        for f, (prox, dist) in enumerate(FINGERS):
            bal = 2.0 if (preshape == "parallel" and f == 2) else 1.0
            if not closing:
                p.setJointMotorControl2(hand, names[prox], p.POSITION_CONTROL, targetPosition=-o_now, force=100.0)
                p.setJointMotorControl2(hand, names[dist], p.POSITION_CONTROL, targetPosition=o_now, force=100.0)
                continue
            if held is not None and R_HOLD_MODEL == 2:
                # Closed (the engine's model since 9e0759a, mirrored): the proximal joint
                # presses with its closing torque at HOLD_LEAD ahead of the most-closed angle
                # it has reached (it follows a receding surface), the distal one stays at its
                # angle at the end of the ramp; both are springs of stiffness limit / HOLD_LEAD
                # and yield to a push only at BACKDRIVE times their limit.
                # R_MOTOR_DAMPING = 1 adds the engine's motor damping, 2 sqrt(K I) with its
                # rough link inertias (ENGINE_PROX_INERTIA, ENGINE_DIST_INERTIA), explicitly.
                q_j, w_j = p.getJointState(hand, names[prox])[:2]
                ratchet[f] = max(ratchet[f], q_j)
                lim = tau_p * bal
                k_s = lim / HOLD_LEAD
                tau = k_s * (ratchet[f] + HOLD_LEAD - q_j) - R_MOTOR_DAMPING * 2.0 * math.sqrt(k_s * ENGINE_PROX_INERTIA) * w_j
                p.setJointMotorControl2(hand, names[prox], p.TORQUE_CONTROL, force=max(-BACKDRIVE * lim, min(BACKDRIVE * lim, tau)))
                q_j, w_j = p.getJointState(hand, names[dist])[:2]
                lim = tau_d * bal
                k_s = lim / HOLD_LEAD
                tau = k_s * (held[f][1] - q_j) - R_MOTOR_DAMPING * 2.0 * math.sqrt(k_s * ENGINE_DIST_INERTIA) * w_j
                p.setJointMotorControl2(hand, names[dist], p.TORQUE_CONTROL, force=max(-BACKDRIVE * lim, min(BACKDRIVE * lim, tau)))
                continue
            if held is not None:
                for n, q_h, lim, pre, inertia in ((prox, held[f][0], tau_p * bal, HOLD_PRELOAD, PROX_INERTIA),
                                                  (dist, held[f][1], tau_d * bal, DIST_PRELOAD, DIST_INERTIA)):
                    stiff = lim / HOLD_STIFFNESS
                    damp = HOLD_DAMPING * 2.0 * math.sqrt(stiff * inertia)
                    q_j, w_j = p.getJointState(hand, names[n])[:2]
                    tau = stiff * (q_h + pre * HOLD_STIFFNESS - q_j) - damp * w_j
                    p.setJointMotorControl2(hand, names[n], p.TORQUE_CONTROL, force=max(-lim, min(lim, tau)))
                continue
            q_p = p.getJointState(hand, names[prox])[0]
            span = 0.0 + op
            s_f = min(max((q_p + op) / span, 0.0), 1.0) if span > 1e-6 else s_ramp
            pre = R_PRESS_FRACTION if s_ramp >= 1.0 else 1.0
            if s_ramp >= 1.0 and R_PRESS_TO_CLOSED:
                s_f = 1.0
            p.setJointMotorControl2(hand, names[prox], p.POSITION_CONTROL,
                                    targetPosition=-op + s_ramp * op, force=pre * tau_p * bal)
            p.setJointMotorControl2(hand, names[dist], p.POSITION_CONTROL,
                                    targetPosition=op + s_f * (closed_d - op), force=pre * tau_d * bal)
        p.stepSimulation()
        t = tn
        if TRACE and int(round(tn / R_DT)) % 20 == 0 and tn >= 0.0:
            trace_line(tn - t_lift, hand, obj, table, names, rel)
        c, q = p.getBasePositionAndOrientation(obj)
        c = np.array(c)
        if obj0 is None and tn >= 0.0:
            obj0 = (c, np.array(q))
        if 0.0 <= tn <= t_close and obj0 is not None:
            m["approach_shift"] = max(m["approach_shift"], float(np.linalg.norm(c - obj0[0])))
            # The object frame's up axis (pybullet's base orientation is the inertial frame's,
            # whose principal axes are not the object's: a box turning about the vertical
            # would tilt its horizontal principal axis).
            up0 = rot(list(obj0[1])) @ inertial_up
            up = rot(list(q)) @ inertial_up
            m["approach_tilt"] = max(m["approach_tilt"], math.acos(max(-1.0, min(1.0, float(up0 @ up)))))
            # Depth of the hand's lowest point below the table top: the hand-table
            # penetration (exact for convex links against the table box; pybullet's link
            # AABBs overestimate a turned link's extent by up to a centimetre).
            cps = p.getClosestPoints(hand, table, 0.001)
            if cps:
                m["table_depth"] = max(m["table_depth"], -min(cp[8] for cp in cps))
        if ref is None and tn + R_DT >= t_lift:
            ref = rel()
            palm_z0 = p.getBasePositionAndOrientation(hand)[0][2]
            obj_z0 = c[2]
            next_measure = tn + MEASURE_PERIOD
        if ref is not None and tn > t_lift and tn + 1e-9 >= next_measure:
            # Sampled every MEASURE_PERIOD from the end of the squeeze, as the engine does.
            next_measure += MEASURE_PERIOD
            rc, rq = rel()
            if not carried and (p.getBasePositionAndOrientation(hand)[0][2] - palm_z0 >= R_CARRY_RISE or tn > t_hold):
                # The object is carried: in-hand motion is measured from here.
                carried = True
                ref = (rc, rq)
            sh = float(np.linalg.norm(rc - ref[0]))
            tu = quat_angle(rq, ref[1])
            if not carried:
                # The load passing from the table to the pads: the settle.
                m["settle_shift"] = max(m["settle_shift"], sh)
                m["settle_turn"] = max(m["settle_turn"], tu)
            elif tn < t_shake:
                m["lift_shift"] = max(m["lift_shift"], sh)
                m["lift_turn"] = max(m["lift_turn"], tu)
            else:
                m["shake_shift"] = max(m["shake_shift"], sh)
                m["shake_turn"] = max(m["shake_turn"], tu)
            if t_hold <= tn < t_shake <= tn + MEASURE_PERIOD:
                m["palm_rise"] = p.getBasePositionAndOrientation(hand)[0][2] - palm_z0
                m["object_rise"] = c[2] - obj_z0
    rc, rq = rel()
    m["final_shift"] = float(np.linalg.norm(rc - ref[0])) if ref is not None else 0.0
    m["final_rise"] = c[2] - obj_z0 if ref is not None else 0.0
    m["final_palm_rise"] = p.getBasePositionAndOrientation(hand)[0][2] - palm_z0 if ref is not None else 0.0
    m.setdefault("palm_rise", m["final_palm_rise"])
    m.setdefault("object_rise", m["final_rise"])
    return classify_engine(m), m


def trace_line(t, hand, obj, table, names, rel):
    """One diagnostic line (--trace): the object in the palm frame, per hand link the normal
    and friction force from the object, the net force of hand and table on it, the joints."""
    rc, _ = rel()
    cf = {}
    fv = np.zeros(3)
    for cp in p.getContactPoints(obj, hand):
        a = cf.setdefault(cp[4], [0.0, 0.0])
        a[0] += cp[9]
        a[1] += math.hypot(cp[10], cp[12])
        fv += cp[9] * np.array(cp[7]) + cp[10] * np.array(cp[11]) + cp[12] * np.array(cp[13])
    ft = sum((cp[9] * np.array(cp[7]) for cp in p.getContactPoints(obj, table)), np.zeros(3))
    js = [p.getJointState(hand, names[n])[0] for f in FINGERS for n in f]
    print("  t-lift %6.3f  in palm (mm) %s  contacts (N, F) %s  hand on obj %s  table %s  joints (deg) %s" % (
        t, np.round(rc * 1000, 1), {k: [round(v[0], 1), round(v[1], 1)] for k, v in sorted(cf.items())},
        np.round(fv, 1), np.round(ft, 1), np.round(np.degrees(js), 1)))


def classify_engine(m):
    """The rules of firmware-sim/grade/src/classify.rs (same thresholds, same order): the
    outcome and the rule that decided it (the first words of classify.rs's reasons)."""
    if m["approach_shift"] > 0.02:
        return "failure", "pushed away"
    if m["approach_tilt"] > math.radians(15.0):
        return "failure", "knocked over"
    if m["table_depth"] > 0.003:
        return "failure", "into the table"
    if m["palm_rise"] <= 0.0 or m["object_rise"] < 0.5 * m["palm_rise"]:
        return "failure", "not lifted"
    if m["final_shift"] > 0.03 or m["final_rise"] < 0.5 * m["final_palm_rise"]:
        return "failure", "dropped"
    if m["settle_shift"] > 0.01 or m["settle_turn"] > math.radians(10.0):
        return "loose", "slid in the hand as it left the table"
    if m["lift_shift"] > 0.005 or m["lift_turn"] > math.radians(5.0):
        return "loose", "moved in the hand"
    return "firm", "held"


# The engine's GradeParams defaults the replay's constants stand for (a dump graded otherwise
# is replayed with the defaults anyway, and warned about).
ENGINE_DEFAULTS = {"dt": 0.002, "settle": 0.2, "max_wait": 0.1, "closing_speed": 1.25, "squeeze": 0.3,
                   "lift_acceleration": 0.5, "lift_speed": 0.1, "hold": 0.5, "shake_amplitude": 0.01,
                   "shake_frequency": 2.0, "shake_duration": 1.0, "rest": 0.3, "table_friction": 0.5, "gravity": 9.81}


def _worker_init():
    p.connect(p.DIRECT)


def _replay_one(args):
    x, urdf = args
    return replay(x, urdf)


def _print_run(x, res, m):
    out, why = res
    print("%-28s run %d  rapier %-7s pybullet %-7s  pybullet: %s (push %.1f mm, settle %.1f mm %.1f deg, lift %.1f mm %.1f deg, rise %.1f/%.1f cm) | rapier: %s" % (
        x["scene"], x["trial"], x["grade"]["outcome"], out, why, 1e3 * m["approach_shift"], 1e3 * m["settle_shift"], math.degrees(m["settle_turn"]),
        1e3 * m["lift_shift"], math.degrees(m["lift_turn"]), 100 * m["object_rise"], 100 * m["palm_rise"], x["grade"]["reason"]), flush=True)


def main_replay(a, d):
    import os
    import time
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    urdf = sdh_urdf(repo)
    executed = d.get("executed") or []
    if a.split:
        executed = [x for x in executed if x.get("split") == a.split]
    if a.only:
        executed = [x for x in executed if a.only in x["scene"]]
    if a.limit:
        executed = executed[: a.limit]
    if not executed:
        sys.exit("no executed grasp in the dump (needs `protograsp evaluate --dump-physics` graded by the engine)")
    classes = ["firm", "loose", "failure"]
    runs = []
    t0 = time.time()
    for x in executed:
        differ = {k: v for k, v in (x.get("params") or {}).items() if k in ENGINE_DEFAULTS and abs(v - ENGINE_DEFAULTS[k]) > 1e-12}
        if differ:
            print("warning: %s run %d was graded with non-default settings %s; the replay uses the defaults" % (x["scene"], x["trial"], differ))
    if a.jobs > 1:
        import multiprocessing
        with multiprocessing.get_context("fork").Pool(a.jobs, initializer=_worker_init) as pool:
            results = pool.map(_replay_one, [(x, urdf) for x in executed], chunksize=1)
    else:
        p.connect(p.DIRECT)
        results = []
        for x in executed:
            results.append(_replay_one((x, urdf)))
            _print_run(x, *results[-1])
    for x, ((out, why), m) in zip(executed, results):
        if a.jobs > 1:
            _print_run(x, (out, why), m)
        eng = x["grade"]["outcome"]
        runs.append({"scene": x["scene"], "trial": x["trial"], "object": x.get("object"), "split": x.get("split"),
                     "rapier": eng, "pybullet": out, "rapier_reason": x["grade"]["reason"], "pybullet_reason": why,
                     "pybullet_measures": m, "rapier_measures": x["grade"]["measures"]})
    n = len(runs)
    exact = sum(r["rapier"] == r["pybullet"] for r in runs)
    succ = sum((r["rapier"] != "failure") == (r["pybullet"] != "failure") for r in runs)
    conf = {j: {q: sum(1 for r in runs if r["rapier"] == j and r["pybullet"] == q) for q in classes} for j in classes}
    print()
    print("executed grasps replayed: %d (%.1f s per grasp in pybullet)" % (n, (time.time() - t0) / n))
    print("outcome agreement (firm / loose / failure): %d / %d = %.1f %%" % (exact, n, 100.0 * exact / n))
    print("success agreement (firm or loose vs failure): %d / %d = %.1f %%" % (succ, n, 100.0 * succ / n))
    print("confusion (rows rapier, columns pybullet):")
    print("            " + " ".join("%8s" % c for c in classes))
    for j in classes:
        print("  %-9s " % j + " ".join("%8d" % conf[j][q] for q in classes))
    splits = sorted({r["split"] for r in runs if r.get("split")})
    if len(splits) > 1:
        for sp in splits:
            rs = [r for r in runs if r.get("split") == sp]
            print("split %-9s %3d grasps: outcome agreement %.1f %%, success agreement %.1f %%" % (
                sp, len(rs), 100.0 * sum(r["rapier"] == r["pybullet"] for r in rs) / len(rs),
                100.0 * sum((r["rapier"] != "failure") == (r["pybullet"] != "failure") for r in rs) / len(rs)))
    print("rapier: firm %d, loose %d, failure %d; pybullet: firm %d, loose %d, failure %d" % tuple(
        [sum(r["rapier"] == c for r in runs) for c in classes] + [sum(r["pybullet"] == c for r in runs) for c in classes]))
    # Disagreements by the rules that decided them (rapier's reason up to its colon).
    pairs = {}
    for r in runs:
        if r["rapier"] != r["pybullet"]:
            k = (r["rapier"], r["rapier_reason"].split(":")[0], r["pybullet"], r["pybullet_reason"])
            pairs[k] = pairs.get(k, 0) + 1
    if pairs:
        print("disagreements by rule (rapier outcome: rule -> pybullet outcome: rule):")
        for k, c in sorted(pairs.items(), key=lambda kv: -kv[1]):
            print("  %3d  %s: %s -> %s: %s" % ((c,) + k))
    objs = sorted({r["object"] for r in runs if r.get("object")})
    if len(objs) > 1:
        print("per object: grasps, outcome agreement, success agreement")
        for o in objs:
            rs = [r for r in runs if r.get("object") == o]
            print("  %-28s %3d  %3d  %3d" % (o, len(rs), sum(r["rapier"] == r["pybullet"] for r in rs),
                                           sum((r["rapier"] != "failure") == (r["pybullet"] != "failure") for r in rs)))
    truth = [(r, x["truth"]) for r, x in zip(runs, executed) if x.get("truth")]
    if truth:
        def fits(out, t):
            return out == t or (t == "not_firm" and out != "firm")
        print("closed-form truth (%d cases): pybullet %d, rapier %d agree" % (
            len(truth), sum(fits(r["pybullet"], t) for r, t in truth), sum(fits(r["rapier"], t) for r, t in truth)))
        for r, t in truth:
            r["truth"] = t
    if a.json:
        json.dump({"runs": runs, "agreement": exact / n, "success_agreement": succ / n, "confusion": conf}, open(a.json, "w"), indent=1)


if __name__ == "__main__":
    main()
