//! The motion that executes a grasp plan: arm configuration, pre-grasp, hover, transfer,
//! approach, closing and lift, as joint targets the robot is sent ([`plan_motion`]); inverse
//! kinematics along straight lines; the open hand's path checked against the snapshot
//! ([`SceneCheck`]). Every joint target it returns lies within the robot's position limits
//! ([`MotionPlan::check_limits`]).

use super::Robot;
use crate::fit::GraspPlan;
use crate::geometry::DVec3;
use crate::kinematics::arm_shapes::{arm_collision_at, ArmCapsule, ArmHit, ArmObstacle};
use crate::kinematics::{Chain, IkOptions, FLANGE_TO_PALM};
use crate::limits::Limits;
use crate::wire::DOF;
use crate::{Error, ErrorKind, Pose};
use alloc::format;
use alloc::string::String;
use alloc::vec;
use alloc::vec::Vec;
use serde::{Deserialize, Serialize};

/// How a plan is executed: the motion's distances and speeds, the grip force and the
/// finger opening.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotionOptions {
    /// Pre-grasp distance back along the hand's approach axis (-z), metres.
    pub pregrasp: f64,
    /// Joint velocity cap of the move to the pre-grasp pose, rad/s.
    pub velocity: f64,
    /// Joint velocity cap of the approach, rad/s.
    pub approach_velocity: f64,
    /// Grip force, newtons.
    pub force: f64,
    /// Lift height, metres.
    pub lift: f64,
    /// Seed of the inverse kinematics restarts.
    pub seed: u64,
    /// Finger opening of the preshape, radians (standard: 30 degrees; the preview may open
    /// wider for a large object, see [`super::preview`]).
    pub opening: f64,
}

impl Default for MotionOptions {
    /// 10 cm pre-grasp, 0.8 rad/s on the transfer and descent, 0.3 rad/s on the approach,
    /// 20 N grip, 10 cm lift, the standard opening.
    fn default() -> Self {
        MotionOptions {
            pregrasp: 0.10,
            velocity: 0.8,
            approach_velocity: 0.3,
            force: 20.0,
            lift: 0.10,
            seed: 0,
            opening: crate::kinematics::sdh::DEFAULT_OPENING,
        }
    }
}

fn to_array(q: &[f64]) -> Result<[f64; DOF], Error> {
    q.try_into().map_err(|_| {
        Error::new(
            ErrorKind::Mismatch,
            format!("plan has {} arm joints, the robot {DOF}", q.len()),
        )
    })
}

/// Joints for the wrist (palm) pose `wrist`, near `near`.
fn ik(arm: &Chain, wrist: &Pose, near: &[f64], seed: u64) -> Result<[f64; DOF], Error> {
    let flange = wrist.mul_pose(&FLANGE_TO_PALM.inverse());
    let s = arm.inverse(
        &flange,
        Some(near),
        &IkOptions {
            seed,
            ..IkOptions::default()
        },
    )?;
    to_array(&s.q)
}

/// An IK question, bit for bit (the wrist pose's rotation and translation, the starting
/// joints, the seed), and its answer.
type IkAnswers = alloc::collections::BTreeMap<[u64; 15], Result<[f64; DOF], Error>>;

/// The arm's inverse kinematics answers already computed for one grasp ([`plan_motion_with`]):
/// the preview plans one grasp's motion at several finger openings, and its arm
/// configurations, lift and approach lines do not depend on the opening. An answer is reused
/// only for the very same question (pose, starting joints and seed, bit for bit), so the
/// motion is the one computed afresh.
#[derive(Debug, Default)]
pub struct IkMemo {
    answers: core::cell::RefCell<IkAnswers>,
    hits: core::cell::Cell<usize>,
}

impl IkMemo {
    /// How many questions were answered from the memo.
    pub fn answered(&self) -> usize {
        self.hits.get()
    }

    /// [`ik`], remembered.
    fn ik(&self, arm: &Chain, wrist: &Pose, near: &[f64], seed: u64) -> Result<[f64; DOF], Error> {
        if near.len() != DOF {
            return ik(arm, wrist, near, seed);
        }
        let mut key = [0u64; 15];
        let (r, t) = (wrist.r.to_array(), wrist.t.to_array());
        for (k, v) in key.iter_mut().zip(r.iter().chain(&t).chain(near)) {
            *k = v.to_bits();
        }
        key[14] = seed;
        if let Some(a) = self.answers.borrow().get(&key) {
            self.hits.set(self.hits.get() + 1);
            return a.clone();
        }
        let a = ik(arm, wrist, near, seed);
        self.answers.borrow_mut().insert(key, a.clone());
        a
    }
}

/// What the host knows of the scene from the snapshot: the object points and the table plane
/// (base frame), for checking the open hand's path.
#[derive(Debug, Clone)]
pub struct SceneCheck {
    grid: crate::spatial::SpatialGrid,
    top: f64,
    table: (DVec3, f64),
}

/// Margin kept between the open hand's boxes and the snapshot's object points on the
/// transfer and the descent, metres (the final approach keeps none, like the planner's own
/// feasibility test: the fingers end close to the surface by design).
pub const PATH_MARGIN: f64 = 0.005;
/// How far below the snapshot's table plane a box may reach on a checked path, metres (the
/// plane is estimated from noisy depth; the planner allows boxes down to the plane).
pub const TABLE_TOLERANCE: f64 = 0.002;
/// Height the hovering hand keeps above the highest object point, metres.
pub const HOVER_CLEARANCE: f64 = 0.05;
/// Lowest the closing fingers may reach above the table, metres (the host raises the grasp
/// when the closing motion would dig the fingertips into the table).
pub const CLOSING_TABLE_CLEARANCE: f64 = 0.003;
/// Largest upward correction of the grasp for the closing table clearance, metres.
pub const MAX_CLOSING_LIFT: f64 = 0.03;

impl SceneCheck {
    /// From the snapshot's object points and table plane `n . x = d` (n up).
    pub fn new(points: &[DVec3], table: (DVec3, f64)) -> Result<SceneCheck, Error> {
        // 2 cm cells, as the fit's obstacles: the checks are exact whatever the cell, and a
        // hand's or an arm link's box scans a quarter of the rows it scanned at 1 cm.
        let grid = crate::spatial::SpatialGrid::build(points, 0.02)?.with_block_counts();
        let top = points
            .iter()
            .map(|p| table.0.dot(*p) - table.1)
            .fold(0.0, f64::max);
        Ok(SceneCheck { grid, top, table })
    }

    /// Whether the open hand (boxes in the palm frame) at wrist pose `w` is clear of the object
    /// points by `margin` and no lower than [`TABLE_TOLERANCE`] below the table.
    fn clear(&self, boxes: &[crate::geometry::Obb], w: &Pose, margin: f64) -> bool {
        boxes.iter().all(|b| {
            let mut g = b.transformed(w);
            let above =
                g.min_signed_distance_to_plane(self.table.0, self.table.1) >= -TABLE_TOLERANCE;
            g.half += DVec3::splat(margin);
            above && !self.grid.any_in_obb(&g)
        })
    }

    /// Whether the straight line (position lerp, rotation slerp) from `a` to `b` is clear.
    fn line_clear(&self, boxes: &[crate::geometry::Obb], a: &Pose, b: &Pose, margin: f64) -> bool {
        let n = (libm::ceil((b.t - a.t).length() / 0.005) as usize).clamp(1, 400);
        (0..=n).all(|k| self.clear(boxes, &lerp(a, b, k as f64 / n as f64), margin))
    }

    /// The first collision of the arm's links (and of the open hand `hand` with the arm,
    /// [`crate::kinematics::arm_shapes`]) with the snapshot's obstacle points and table along
    /// the joint-space moves from `start` through `path` (the way the controller moves, in
    /// steps of at most 0.02 rad): the index of the waypoint being moved to, and the hit.
    pub fn arm_path_hit(
        &self,
        arm: &Chain,
        start: &[f64; DOF],
        path: &[[f64; DOF]],
        hand: Option<&ArmCapsule>,
    ) -> Option<(usize, ArmHit)> {
        let mut prev = *start;
        for (k, q) in path.iter().enumerate() {
            let dq = prev
                .iter()
                .zip(q)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            let n = (libm::ceil(dq / 0.02) as usize).clamp(1, 200);
            for s in 1..=n {
                let f = s as f64 / n as f64;
                let x: Vec<f64> = prev.iter().zip(q).map(|(a, b)| a + f * (b - a)).collect();
                match arm_collision_at(arm, &x, Some(&self.grid), Some(self.table), hand) {
                    Ok(None) => {}
                    Ok(Some(hit)) => return Some((k, hit)),
                    // A configuration the chain refuses is no clear path.
                    Err(_) => {
                        return Some((
                            k,
                            ArmHit {
                                link: "iiwa",
                                with: ArmObstacle::Link("its joint limits"),
                            },
                        ))
                    }
                }
            }
            prev = *q;
        }
        None
    }

    /// Lowest point of `boxes` at `w` above the table plane.
    fn lowest(&self, boxes: &[crate::geometry::Obb], w: &Pose) -> f64 {
        boxes
            .iter()
            .map(|b| {
                b.transformed(w)
                    .min_signed_distance_to_plane(self.table.0, self.table.1)
            })
            .fold(f64::INFINITY, f64::min)
    }
}

fn lerp(a: &Pose, b: &Pose, s: f64) -> Pose {
    Pose::new(a.r.slerp(b.r, s), a.t + (b.t - a.t) * s)
}

/// One commanded move.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Move {
    /// Joint target.
    pub q: [f64; DOF],
    /// Joint velocity cap, rad/s.
    pub velocity: f64,
}

/// The motion that executes a plan: a joint-space transfer to a hover pose above the
/// pre-grasp pose, straight down to the pre-grasp pose, straight in to the grasp; then the
/// closing and the lift.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionPlan {
    /// The grasp joints (the plan's, or corrected for the closing table clearance).
    pub grasp: [f64; DOF],
    /// The pre-grasp joints.
    pub pregrasp: [f64; DOF],
    /// Pre-grasp distance, metres.
    pub pregrasp_distance: f64,
    /// Direction of the pre-grasp from the grasp ("approach axis" or "above").
    pub pregrasp_direction: String,
    /// Upward correction of the grasp for the closing table clearance, metres.
    pub closing_lift: f64,
    /// Every move, in order (the last one reaches `grasp`).
    pub moves: Vec<Move>,
    /// Grip force of the closing, newtons.
    pub force: f64,
    /// Finger opening of the preshape, radians.
    pub opening: f64,
    /// Lift height, metres.
    pub lift: f64,
    /// Joints along the straight lift from `grasp` (the robot's own `Lift` is tried first;
    /// these are the joint moves the host falls back to), empty when no lift was planned.
    pub lift_path: Vec<[f64; DOF]>,
    /// Notes on the choices made.
    pub notes: Vec<String>,
}

/// Joints along the straight line from wrist pose `a` to `b` (every 2 cm and 10 degrees),
/// starting near `start` (the joints at `a`); the first element is at the first step past
/// `a`, the last at `b`.
fn line_ik(
    memo: &IkMemo,
    arm: &Chain,
    a: &Pose,
    b: &Pose,
    start: &[f64; DOF],
    seed: u64,
) -> Result<Vec<[f64; DOF]>, Error> {
    let n = (libm::ceil(((b.t - a.t).length() / 0.02).max(a.angle_to(b) / 0.17)) as usize)
        .clamp(1, 200);
    let mut out = Vec::with_capacity(n);
    let mut prev = *start;
    for k in 1..=n {
        let q = memo.ik(arm, &lerp(a, b, k as f64 / n as f64), &prev, seed)?;
        out.push(q);
        prev = q;
    }
    Ok(out)
}

/// Smallest distance of `q` to its joint limits, radians.
fn limit_margin(arm: &Chain, q: &[f64]) -> f64 {
    arm.joints()
        .iter()
        .zip(q)
        .map(|(j, v)| (v - j.lower).min(j.upper - v))
        .fold(f64::INFINITY, f64::min)
}

/// Whether the open hand stays clear of the snapshot along the joint-space line from `a` to
/// `b` (forward kinematics at 100 points).
fn joint_line_clear(
    arm: &Chain,
    sc: &SceneCheck,
    boxes: &[crate::geometry::Obb],
    a: &[f64; DOF],
    b: &[f64; DOF],
) -> bool {
    (0..=100).all(|k| {
        let s = k as f64 / 100.0;
        let q: Vec<f64> = a.iter().zip(b).map(|(x, y)| x + s * (y - x)).collect();
        arm.forward(&q)
            .map(|f| sc.clear(boxes, &f.mul_pose(&FLANGE_TO_PALM), PATH_MARGIN))
            .unwrap_or(false)
    })
}

/// Plan the motion that executes `plan` (see [`MotionPlan`]) from joints `start`, checking the
/// open hand's path against what the snapshot showed (`scene`; without one, no checks):
///
/// * Closing table clearance: when the closing fingers (their boxes along the whole closing
///   motion) would reach below [`CLOSING_TABLE_CLEARANCE`] above the snapshot's table, the
///   grasp is raised by the deficit (at most [`MAX_CLOSING_LIFT`]).
/// * Arm configuration: among the plan's joints and other inverse-kinematics solutions of the
///   same wrist pose (nearest the middle of the joint ranges, and seeded restarts), the one
///   whose lift (the wrist raised by [`MotionOptions::lift`]) is reachable and that keeps the
///   largest distance to the joint limits along it.
/// * Pre-grasp: the grasp backed off along the hand's approach axis by 1, 1.5 or 2 times
///   [`MotionOptions::pregrasp`], else straight up by as much: the first whose straight path to
///   the grasp and whose vertical descent from the hover pose are clear of the snapshot's
///   object points (by [`PATH_MARGIN`]) and reachable.
/// * Hover: the pre-grasp raised until the hand clears the highest object point by
///   [`HOVER_CLEARANCE`] (or 15 or 30 cm when the joint-space transfer from `start` to the
///   lower hover is not clear of the snapshot). The descent and the approach are straight
///   lines of inverse-kinematics waypoints computed backward from the grasp joints, so the
///   arm keeps its configuration; the transfer from `start` is one joint-space move.
pub fn plan_motion(
    robot: &Robot,
    plan: &GraspPlan,
    scene: Option<&SceneCheck>,
    start: &[f64; DOF],
    o: &MotionOptions,
) -> Result<MotionPlan, Error> {
    plan_motion_with(robot, plan, scene, start, o, &IkMemo::default())
}

/// [`plan_motion`], reusing the inverse kinematics answers in `memo` (those of the same
/// grasp's motion at another opening) and adding its own: the same motion, computed faster.
pub fn plan_motion_with(
    robot: &Robot,
    plan: &GraspPlan,
    scene: Option<&SceneCheck>,
    start: &[f64; DOF],
    o: &MotionOptions,
    memo: &IkMemo,
) -> Result<MotionPlan, Error> {
    let arm = &robot.arm;
    let sdh = &robot.hand;
    let plan_q = to_array(&plan.joints)?;
    arm.check_limits(&plan_q)
        .map_err(|e| e.context("plan joints"))?;
    crate::kinematics::sdh::check_opening(o.opening)?;
    let mut boxes: Vec<_> = sdh
        .boxes_at(&sdh.opened_joints(plan.preshape, o.opening))?
        .into_iter()
        .map(|(_, b)| b)
        .collect();
    boxes.push(sdh.palm_box());
    let mut notes = Vec::new();
    let mut grasp = plan.wrist_pose;
    let mut closing_lift = 0.0;
    let up = scene.map_or(DVec3::Z, |s| s.table.0);
    if let Some(sc) = scene {
        let mut low = f64::INFINITY;
        for k in 0..=10 {
            let j = sdh.closing_joints_from(plan.preshape, o.opening, k as f64 / 10.0)?;
            let bx: Vec<_> = sdh.boxes_at(&j)?.into_iter().map(|(_, b)| b).collect();
            low = low.min(sc.lowest(&bx, &grasp));
        }
        if low < CLOSING_TABLE_CLEARANCE {
            let dz = (CLOSING_TABLE_CLEARANCE - low).min(MAX_CLOSING_LIFT);
            let raised = Pose::new(grasp.r, grasp.t + up * dz);
            if memo.ik(arm, &raised, &plan_q, o.seed).is_ok() {
                grasp = raised;
                closing_lift = dz;
                notes.push(format!(
                    "grasp raised {:.1} mm so the closing fingers clear the table",
                    dz * 1e3
                ));
            } else {
                notes.push("closing fingers may touch the table (raised grasp unreachable)".into());
            }
        }
    }
    // Arm configuration.
    let mut candidates: Vec<[f64; DOF]> = Vec::new();
    if closing_lift == 0.0 {
        candidates.push(plan_q);
    }
    let mid = arm.mid_configuration();
    let mut prefs: Vec<Vec<f64>> = vec![plan_q.to_vec(), mid.clone()];
    let mut rng = crate::rng::Rng::new(o.seed ^ 0x0067_7261_7370);
    for _ in 0..6 {
        prefs.push(arm.random_configuration(&mut rng));
    }
    for p in &prefs {
        if let Ok(q) = memo.ik(arm, &grasp, p, o.seed) {
            if candidates
                .iter()
                .all(|c| c.iter().zip(&q).any(|(a, b)| (a - b).abs() > 1e-3))
            {
                candidates.push(q);
            }
        }
    }
    let lifted = Pose::new(grasp.r, grasp.t + up * o.lift);
    let mut best: Option<(f64, [f64; DOF])> = None;
    let mut lift_path = Vec::new();
    for q in &candidates {
        let Ok(path) = line_ik(memo, arm, &grasp, &lifted, q, o.seed) else {
            continue;
        };
        let margin = path
            .iter()
            .map(|p| limit_margin(arm, p))
            .fold(limit_margin(arm, q), f64::min);
        if best.is_none_or(|(m, _)| margin > m + 1e-9) {
            best = Some((margin, *q));
            lift_path = path;
        }
    }
    let grasp_q = match best {
        Some((m, q)) => {
            if q != plan_q {
                notes.push(format!(
                    "arm configuration re-solved for the lift ({:.2} rad from the joint limits)",
                    m
                ));
            }
            q
        }
        None => {
            notes.push("no configuration reaches the lift pose: keeping the plan's".into());
            if closing_lift > 0.0 {
                memo.ik(arm, &grasp, &plan_q, o.seed)?
            } else {
                plan_q
            }
        }
    };
    let back_axis = grasp.transform_vector(DVec3::new(0.0, 0.0, -1.0));
    struct Cand {
        pre: Pose,
        d: f64,
        name: &'static str,
        back: Vec<[f64; DOF]>,
        hover: Option<(Pose, Vec<[f64; DOF]>)>,
        clear: bool,
    }
    let hover_of =
        |pre: &Pose, pre_q: &[f64; DOF], clearance: f64| -> Option<(Pose, Vec<[f64; DOF]>)> {
            let sc = scene?;
            let need = sc.top + clearance - sc.lowest(&boxes, pre);
            if need <= 0.005 {
                return None;
            }
            let hover = Pose::new(pre.r, pre.t + up * need);
            line_ik(memo, arm, pre, &hover, pre_q, o.seed)
                .ok()
                .map(|r| (hover, r))
        };
    let mut fallback: Option<Cand> = None;
    let mut chosen: Option<Cand> = None;
    'search: for (dir, name) in [(back_axis, "approach axis"), (up, "above")] {
        for d in [
            o.pregrasp,
            1.5 * o.pregrasp,
            2.0 * o.pregrasp,
            0.5 * o.pregrasp,
            0.25 * o.pregrasp,
            3.0 * o.pregrasp,
        ] {
            let pre = Pose::new(grasp.r, grasp.t + dir * d);
            let Ok(back) = line_ik(memo, arm, &grasp, &pre, &grasp_q, o.seed) else {
                continue;
            };
            let pre_q = back.last().copied().unwrap_or(grasp_q);
            let mut hover = hover_of(&pre, &pre_q, HOVER_CLEARANCE);
            let clear = scene.is_none_or(|sc| {
                if !sc.line_clear(&boxes, &pre, &grasp, 0.0) {
                    return false;
                }
                if hover
                    .as_ref()
                    .is_none_or(|(h, _)| sc.line_clear(&boxes, h, &pre, PATH_MARGIN))
                {
                    return true;
                }
                // Beside a tall object the fingers would pass through it on the way down:
                // go to the pre-grasp pose in one joint move instead, when that is clear.
                if joint_line_clear(arm, sc, &boxes, start, &pre_q) {
                    hover = None;
                    return true;
                }
                false
            });
            let c = Cand {
                pre,
                d,
                name,
                back,
                hover,
                clear,
            };
            if clear {
                chosen = Some(c);
                break 'search;
            }
            if fallback.is_none() {
                fallback = Some(c);
            }
        }
    }
    let Some(c) = chosen.or(fallback) else {
        return Err(Error::new(
            ErrorKind::NoConvergence,
            "no reachable pre-grasp pose near the grasp",
        ));
    };
    if !c.clear {
        notes.push("no pre-grasp path clear of the snapshot: approaching anyway".into());
    }
    let _ = c.pre;
    let pre_q = c.back.last().copied().unwrap_or(grasp_q);
    let mut approach: Vec<[f64; DOF]> = c.back.iter().rev().skip(1).copied().collect();
    approach.push(grasp_q);
    // The transfer: a joint-space move to the hover pose (or the pre-grasp pose), raised
    // further (15 or 30 cm above the object) when the move from `start` is not clear of the
    // snapshot.
    let mut hover = c.hover.clone();
    if let Some(sc) = scene {
        let first = |h: &Option<(Pose, Vec<[f64; DOF]>)>| {
            h.as_ref()
                .and_then(|(_, r)| r.last().copied())
                .unwrap_or(pre_q)
        };
        if !joint_line_clear(arm, sc, &boxes, start, &first(&hover)) {
            let mut found = false;
            for extra in [0.15, 0.30] {
                let h = hover_of(&c.pre, &pre_q, extra);
                if h.is_some() && joint_line_clear(arm, sc, &boxes, start, &first(&h)) {
                    hover = h;
                    found = true;
                    break;
                }
            }
            if !found {
                notes.push("transfer is not clear of the snapshot".into());
            }
        }
    }
    // When even that is not clear: a straight line from the start's wrist pose to the highest
    // hover pose, its waypoints solved backward from the hover joints (so the arm arrives in
    // the configuration of the descent), after a joint move at the start's pose.
    let mut transfer: Vec<[f64; DOF]> = Vec::new();
    if let (Some(sc), true) = (
        scene,
        notes
            .last()
            .is_some_and(|n| n.starts_with("transfer is not clear")),
    ) {
        if let Some((h, rise)) = hover_of(&c.pre, &pre_q, 0.30) {
            let hq = rise.last().copied().unwrap_or(pre_q);
            let ws = arm.forward(start).map(|f| f.mul_pose(&FLANGE_TO_PALM));
            if let Ok(ws) = ws {
                if let Ok(back) = line_ik(memo, arm, &h, &ws, &hq, o.seed) {
                    let t0 = back.last().copied().unwrap_or(hq);
                    let mut fwd: Vec<[f64; DOF]> = back.iter().rev().copied().collect();
                    fwd.push(hq);
                    let ok = joint_line_clear(arm, sc, &boxes, start, &t0)
                        && fwd
                            .windows(2)
                            .all(|p| joint_line_clear(arm, sc, &boxes, &p[0], &p[1]));
                    if ok {
                        notes.pop();
                        notes.push("transfer along a straight line from the start".into());
                        transfer = fwd;
                        hover = Some((h, rise));
                    }
                }
            }
        }
    }
    let mut moves: Vec<Move> = transfer
        .iter()
        .map(|q| Move {
            q: *q,
            velocity: o.velocity,
        })
        .collect();
    if let Some((_, rise)) = &hover {
        if transfer.is_empty() {
            moves.push(Move {
                q: rise.last().copied().unwrap_or(pre_q),
                velocity: o.velocity,
            });
        }
        let mut down: Vec<[f64; DOF]> = rise.iter().rev().skip(1).copied().collect();
        down.push(pre_q);
        moves.extend(down.into_iter().map(|q| Move {
            q,
            velocity: o.velocity,
        }));
    } else {
        moves.push(Move {
            q: pre_q,
            velocity: o.velocity,
        });
    }
    moves.extend(approach.iter().map(|q| Move {
        q: *q,
        velocity: o.approach_velocity,
    }));
    notes.push(format!("pre-grasp {:.0} mm back ({})", c.d * 1e3, c.name));
    if let Some((h, _)) = &hover {
        notes.push(format!(
            "hover {:.0} mm above the pre-grasp",
            (h.t - c.pre.t).length() * 1e3
        ));
    }
    let motion = MotionPlan {
        grasp: grasp_q,
        pregrasp: pre_q,
        pregrasp_distance: c.d,
        pregrasp_direction: c.name.into(),
        closing_lift,
        moves,
        force: o.force,
        opening: o.opening,
        lift: o.lift,
        lift_path,
        notes,
    };
    // Nothing leaves the planner that the robot would refuse.
    motion
        .check_limits(&robot.limits)
        .map_err(|e| e.context("planned motion"))?;
    Ok(motion)
}

impl MotionPlan {
    /// Check every command this motion sends against the robot's `limits`: each move's joint
    /// targets and velocity cap, the lift path's joints, the grip force, the finger opening
    /// and the lift height. The error names the command, the joint and the bound.
    pub fn check_limits(&self, limits: &Limits) -> Result<(), Error> {
        let joints = |what: &str, q: &[f64; DOF]| -> Result<(), Error> {
            for (i, (v, (lo, hi))) in q.iter().zip(&limits.position).enumerate() {
                if !(v.is_finite() && *v >= *lo && *v <= *hi) {
                    return Err(Error::new(
                        ErrorKind::InvalidParameter,
                        format!(
                            "{what}: joint {} target {v:.4} rad is outside its position limit [{lo:.4}, {hi:.4}] rad",
                            i + 1
                        ),
                    ));
                }
            }
            Ok(())
        };
        for (k, m) in self.moves.iter().enumerate() {
            joints(&format!("move {k}"), &m.q)?;
            if let Some((i, b)) = limits
                .velocity
                .iter()
                .enumerate()
                .find(|(_, b)| !(m.velocity > 0.0 && m.velocity <= **b))
            {
                return Err(Error::new(
                    ErrorKind::InvalidParameter,
                    format!(
                        "move {k}: velocity {} rad/s exceeds the velocity limit {b} rad/s of joint {}",
                        m.velocity,
                        i + 1
                    ),
                ));
            }
        }
        for (k, q) in self.lift_path.iter().enumerate() {
            joints(&format!("lift waypoint {k}"), q)?;
        }
        for (what, v, (lo, hi)) in [
            ("grip force (N)", self.force, limits.force),
            ("finger opening (rad)", self.opening, limits.opening),
            ("lift distance (m)", self.lift, (0.0, limits.max_lift)),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(Error::new(
                    ErrorKind::InvalidParameter,
                    format!("{what} {v} is outside its limit [{lo}, {hi}]"),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motion() -> MotionPlan {
        let q = [0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0];
        MotionPlan {
            grasp: q,
            pregrasp: q,
            pregrasp_distance: 0.1,
            pregrasp_direction: "approach axis".into(),
            closing_lift: 0.0,
            moves: vec![Move { q, velocity: 0.8 }],
            force: 20.0,
            opening: crate::kinematics::sdh::DEFAULT_OPENING,
            lift: 0.1,
            lift_path: vec![q],
            notes: Vec::new(),
        }
    }

    /// A lift waypoint past joint 4's 120 degree limit, a transfer move past joint 2's, an
    /// over-fast move, a force or opening out of range: each is refused by name; the motion
    /// within the limits passes.
    #[test]
    fn commands_outside_the_limits_are_refused() {
        let lim = Limits::urdf();
        motion().check_limits(&lim).unwrap();
        let mut m = motion();
        m.lift_path.push([0.0, 0.6, 0.0, -2.2, 0.0, 1.1, 0.0]);
        let e = m.check_limits(&lim).unwrap_err().to_string();
        assert!(
            e.contains("lift waypoint 1") && e.contains("joint 4"),
            "{e}"
        );
        let mut m = motion();
        m.moves[0].q[1] = 2.5;
        let e = m.check_limits(&lim).unwrap_err().to_string();
        assert!(e.contains("move 0") && e.contains("joint 2"), "{e}");
        let mut m = motion();
        m.moves[0].velocity = 50.0;
        assert!(m.check_limits(&lim).is_err());
        let mut m = motion();
        m.force = 60.0;
        assert!(m.check_limits(&lim).is_err());
        let mut m = motion();
        m.opening = 2.0;
        assert!(m.check_limits(&lim).is_err());
        let mut m = motion();
        m.moves[0].q[6] = f64::NAN;
        assert!(m.check_limits(&lim).is_err());
    }
}

#[cfg(test)]
mod arm_tests {
    use super::*;
    use crate::kinematics::arm_shapes::{ArmObstacle, IIWA7_CAPSULES};

    /// A path from the ready pose to firmware-sim's HOME: a box of points placed around an arm
    /// link half-way along it is found, with the link's name (a link whose capsule truly
    /// reaches into the box); the same path without the box is clear.
    #[test]
    fn an_arm_link_through_a_box_on_the_path_is_detected() {
        let arm = Chain::iiwa7().unwrap();
        let start = super::super::ready_joints(&arm).unwrap();
        let home = [0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0];
        let table = (DVec3::Z, -0.5);
        let clear = SceneCheck::new(&[DVec3::new(5.0, 5.0, 5.0)], table).unwrap();
        assert_eq!(clear.arm_path_hit(&arm, &start, &[home], None), None);
        // Link 4 (the elbow) half-way: a 6 cm box of points around its capsule's middle.
        let mid: Vec<f64> = start
            .iter()
            .zip(&home)
            .map(|(a, b)| 0.5 * (a + b))
            .collect();
        let links = arm.link_poses(&mid).unwrap();
        let c = &IIWA7_CAPSULES[4];
        let centre =
            links[4].transform_point((DVec3::from_array(c.a) + DVec3::from_array(c.b)) * 0.5);
        let mut pts = Vec::new();
        for i in 0..7 {
            for j in 0..7 {
                for k in 0..7 {
                    let f = |n: usize| (n as f64 / 6.0 - 0.5) * 0.06;
                    pts.push(centre + DVec3::new(f(i), f(j), f(k)));
                }
            }
        }
        let boxed = SceneCheck::new(&pts, table).unwrap();
        let (k, hit) = boxed.arm_path_hit(&arm, &start, &[home], None).unwrap();
        assert_eq!(k, 0);
        assert_eq!(hit.with, ArmObstacle::Points);
        let i = IIWA7_CAPSULES
            .iter()
            .position(|c| c.link == hit.link)
            .unwrap();
        assert!(i >= 2, "{}", hit.link);
        // Independent check: at some configuration on the path that link's capsule reaches
        // within its radius (and the margin) of a box point.
        let reaches = (0..=100).any(|s| {
            let f = s as f64 / 100.0;
            let q: Vec<f64> = start
                .iter()
                .zip(&home)
                .map(|(a, b)| a + f * (b - a))
                .collect();
            let p = arm.link_poses(&q).unwrap()[i];
            let c = &IIWA7_CAPSULES[i];
            let (a, b) = (
                p.transform_point(DVec3::from_array(c.a)),
                p.transform_point(DVec3::from_array(c.b)),
            );
            pts.iter().any(|x| {
                crate::kinematics::arm_shapes::segment_distance(*x, *x, a, b)
                    <= c.radius + crate::kinematics::arm_shapes::ARM_POINT_MARGIN + 1e-9
            })
        });
        assert!(reaches, "{} does not reach the box", hit.link);
    }
}
