//! The physics judge of the simulated grasps ([`PhysicsJudge`], host build only): what the
//! hand touches and how a grasp ends, from the object's mesh, pose, mass and friction, never
//! from the planner's score.
//!
//! 1. **Approach.** While the hand is open the simulator reports every control cycle's arm
//!    joints ([`GraspJudge::observe`]); the judge places the palm and finger boxes at the wrist
//!    pose (forward kinematics of the iiwa 7 and [`FLANGE_TO_PALM`]) and the current knuckle
//!    angle, and records the first collision with the object or the table. A collision makes
//!    the grasp a failure ("collision on approach"): the object was knocked over or away. An
//!    overlap the open hand is already in when observation starts (or when the hand has just
//!    opened) is not a collision until the hand has been clear once.
//! 2. **Closing.** On `CloseHand` each finger closes on its own until its proximal or distal
//!    box touches the object (a fingertip that meets the table slides along it; a proximal
//!    link in the table stops the finger); the hand reports the largest finger closure
//!    ([`protograsp::physics::contact`]). The contact patches give contact points and normals.
//! 3. **Lift.** When the arm has moved with the hand closed and come to rest, the statics
//!    ([`protograsp::physics::statics`]) decide, with every finger pressing with at most the
//!    commanded grip force, friction coefficient `mu`, and the load `m (g + a)` of a lift
//!    accelerating upward at [`JudgeParams::lift_acceleration`]:
//!
//! | outcome | when |
//! |---|---|
//! | failure | collision on approach; fewer than two fingers on the object; no equilibrium squeeze (`squeeze <` [`JudgeParams::min_squeeze`]: no opposing contacts); or the contacts cannot carry the load even if the object turns (`lambda_force < 1`) |
//! | loose | the load is carried but without the margin (`1 <= lambda_full <` [`JudgeParams::firm_margin`]: contacts loaded beyond 1 / margin of their friction limit slip partially and creep), or only once the object has turned in the hand (`lambda_full < 1 <= lambda_force`) |
//! | firm | `lambda_full >=` [`JudgeParams::firm_margin`] |

use crate::host::ObjectSpec;
use crate::sim::{GraspJudge, GraspTrial};
use glam::DVec3;
use protograsp::geometry::{Obb, Pose};
use protograsp::kinematics::arm_shapes::{arm_collision, ArmHit, ArmObstacle};
use protograsp::kinematics::sdh::DEFAULT_OPENING;
use protograsp::kinematics::{Chain, Sdh, FLANGE_TO_PALM};
use protograsp::physics::contact::{
    close_hand, hand_boxes, hand_joints, open_hand_collision, Closing, Collision, ObjectModel,
    Stall,
};
use protograsp::physics::judge::StaticsJudge;
pub use protograsp::physics::judge::{classify, JudgeParams};
use protograsp::physics::statics::Statics;
use protograsp::wire::{GraspOutcome, Preshape as WirePreshape, DOF};
use protograsp::TriMesh;

/// The kinematics' preshape for the wire's.
pub fn preshape(p: WirePreshape) -> protograsp::grasp::Preshape {
    match p {
        WirePreshape::Parallel => protograsp::grasp::Preshape::Parallel,
        WirePreshape::Cylindric => protograsp::grasp::Preshape::Cylindric,
    }
}

/// Everything the judge concluded about one grasp.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspReport {
    /// The outcome.
    pub outcome: GraspOutcome,
    /// Why, in words.
    pub reason: String,
    /// The first collision of the open hand, if any.
    pub collision: Option<Collision>,
    /// How the fingers closed (None after a collision that ended the grasp before closing,
    /// or on a physics error).
    pub closing: Option<Closing>,
    /// The statics, when the contacts were analysed.
    pub statics: Option<Statics>,
    /// Load the grasp had to carry, newtons (`m (g + a)`).
    pub load: f64,
    /// Grip force per finger, newtons.
    pub grip_force: f64,
    /// Height the wrist rose between closing and the end of the motion, metres.
    pub lift_height: f64,
}

/// The physics judge (module docs).
#[derive(Debug, Clone)]
pub struct PhysicsJudge {
    statics: StaticsJudge,
    arm: Chain,
    open_boxes: Option<(f64, f64, [Obb; 10])>,
    seen_clear: bool,
    collision: Option<Collision>,
    /// The first collision of an arm link (iiwa links 2-7 against the object, the table and
    /// each other) seen while the hand was open.
    arm_hit: Option<ArmHit>,
    closing: Option<([f64; DOF], Closing)>,
    error: Option<String>,
    report: Option<GraspReport>,
}

impl PhysicsJudge {
    /// A judge for `mesh` (in its own frame) placed at `pose` in the robot base frame (table top
    /// at `z = 0`), with its mass (kg) and friction coefficient against the finger pads.
    pub fn new(
        mesh: &TriMesh,
        pose: &Pose,
        mass: f64,
        friction: f64,
        params: JudgeParams,
    ) -> Result<Self, String> {
        let object = ObjectModel::new(mesh, pose, mass, friction)?;
        Self::with_object(object, params)
    }

    /// A judge for a prepared object model.
    pub fn with_object(object: ObjectModel, params: JudgeParams) -> Result<Self, String> {
        Ok(PhysicsJudge {
            statics: StaticsJudge::new(object, params)?,
            arm: Chain::iiwa7().map_err(|e| e.to_string())?,
            open_boxes: None,
            seen_clear: false,
            collision: None,
            arm_hit: None,
            closing: None,
            error: None,
            report: None,
        })
    }

    /// A judge for the object of the `firmware-sim` command line (reads the mesh file).
    pub fn from_spec(spec: &ObjectSpec) -> Result<Self, String> {
        let mesh = protograsp::io::read_mesh_file(std::path::Path::new(&spec.mesh))
            .map_err(|e| format!("--object {}: {e}", spec.mesh))?;
        let pose = Pose::try_from_parts(
            [spec.pose[0], spec.pose[1], spec.pose[2]],
            [spec.pose[3], spec.pose[4], spec.pose[5], spec.pose[6]],
        )
        .map_err(|e| format!("--object-pose: {e}"))?;
        Self::new(
            &mesh,
            &pose,
            spec.mass,
            spec.friction,
            JudgeParams::default(),
        )
    }

    /// The object model.
    pub fn object(&self) -> &ObjectModel {
        self.statics.object()
    }

    /// The parameters.
    pub fn params(&self) -> &JudgeParams {
        self.statics.params()
    }

    /// The hand model.
    pub fn sdh(&self) -> &Sdh {
        self.statics.sdh()
    }

    /// The report of the last judged grasp.
    pub fn last_report(&self) -> Option<&GraspReport> {
        self.report.as_ref()
    }

    /// The first collision of the open hand since it last opened.
    pub fn collision(&self) -> Option<&Collision> {
        self.collision.as_ref()
    }

    /// The wrist (`sdh_palm_link`) pose at arm joints `q`.
    pub fn wrist_pose(&self, q: &[f64; DOF]) -> Result<Pose, String> {
        Ok(self
            .arm
            .forward(q)
            .map_err(|e| e.to_string())?
            .mul_pose(&FLANGE_TO_PALM))
    }

    /// Close the hand at `wrist` (no state change).
    pub fn close_at(
        &self,
        wrist: &Pose,
        preshape: protograsp::grasp::Preshape,
    ) -> Result<Closing, String> {
        self.close_at_opening(wrist, preshape, DEFAULT_OPENING)
    }

    /// Close the hand at `wrist` from the fingers opened `opening` radians (no state change).
    pub fn close_at_opening(
        &self,
        wrist: &Pose,
        preshape: protograsp::grasp::Preshape,
        opening: f64,
    ) -> Result<Closing, String> {
        self.statics.close_at_opening(wrist, preshape, opening)
    }

    /// The statics of a closing with grip force `force` per finger, and the outcome they give.
    pub fn assess(&self, closing: &Closing, force: f64) -> (GraspOutcome, String, Option<Statics>) {
        self.statics.assess(closing, force)
    }

    /// [`assess`](Self::assess) with friction coefficient `friction` instead of the object's.
    pub fn assess_with_friction(
        &self,
        closing: &Closing,
        force: f64,
        friction: f64,
    ) -> (GraspOutcome, String, Option<Statics>) {
        self.statics.assess_with_friction(closing, force, friction)
    }

    /// The load factor with every finger's normal force held at the balanced squeeze
    /// ([`StaticsJudge::fixed_normal_lambda`]).
    pub fn fixed_normal_lambda(&self, closing: &Closing, force: f64, s: &Statics) -> f64 {
        self.statics.fixed_normal_lambda(closing, force, s)
    }

    fn open_boxes(
        &mut self,
        preshape: protograsp::grasp::Preshape,
        knuckle: f64,
        opening: f64,
    ) -> Option<[Obb; 10]> {
        if let Some((k, o, b)) = self.open_boxes {
            if k == knuckle && o == opening {
                return Some(b);
            }
        }
        let b = hand_boxes(
            self.statics.sdh(),
            &hand_joints(preshape, knuckle, [0.0; 3], opening),
        )
        .ok()?;
        self.open_boxes = Some((knuckle, opening, b));
        Some(b)
    }
}

/// Radius about the open hand's centre (the palm-frame point `z = 0.11`) that holds every box
/// of the open hand (largest: 0.156 m to the fingertips), metres.
const HAND_RADIUS: f64 = 0.17;

impl GraspJudge for PhysicsJudge {
    fn contact_closure(
        &mut self,
        joints: &[f64; DOF],
        preshape_w: WirePreshape,
        opening: f64,
    ) -> Option<f64> {
        let p = preshape(preshape_w);
        let closing = self
            .wrist_pose(joints)
            .and_then(|w| close_hand(self.statics.object(), self.statics.sdh(), &w, p, opening));
        match closing {
            Ok(c) => {
                let any = c.fingers.iter().any(|f| f.stall != Stall::Nothing);
                let s = c.hand_closure();
                self.closing = Some((*joints, c));
                self.error = None;
                any.then_some(s)
            }
            Err(e) => {
                self.error = Some(e);
                self.closing = None;
                None
            }
        }
    }

    fn judge(&mut self, trial: &GraspTrial) -> GraspOutcome {
        let load = self.statics.load();
        let lift_height = match (
            self.wrist_pose(&trial.grasp_joints),
            self.wrist_pose(&trial.lift_joints),
        ) {
            (Ok(a), Ok(b)) => b.t.z - a.t.z,
            _ => 0.0,
        };
        let mut report = GraspReport {
            outcome: GraspOutcome::Failure,
            reason: String::new(),
            collision: self.collision.clone(),
            closing: None,
            statics: None,
            load,
            grip_force: trial.force,
            lift_height,
        };
        let closing = match &self.closing {
            Some((q, c)) if *q == trial.grasp_joints && c.opening == trial.opening => Ok(c.clone()),
            _ => self.wrist_pose(&trial.grasp_joints).and_then(|w| {
                close_hand(
                    self.statics.object(),
                    self.statics.sdh(),
                    &w,
                    preshape(trial.preshape),
                    trial.opening,
                )
            }),
        };
        if let Some(h) = &self.arm_hit {
            report.reason = format!(
                "arm collision: {} hit {}",
                h.link,
                match h.with {
                    ArmObstacle::Table => "the table",
                    ArmObstacle::Points => "the object",
                    ArmObstacle::Link(l) => l,
                    ArmObstacle::Hand => "the hand",
                }
            );
            report.closing = closing.ok();
        } else if let Some(c) = &self.collision {
            report.reason = format!(
                "collision on approach: {} hit the {}",
                c.link,
                if c.table { "table" } else { "object" }
            );
            report.closing = closing.ok();
        } else if let Some(e) = &self.error {
            report.reason = format!("physics error: {e}");
        } else {
            match closing {
                Ok(c) => {
                    let (o, r, s) = self.assess(&c, trial.force);
                    report.outcome = o;
                    report.reason = r;
                    report.statics = s;
                    report.closing = Some(c);
                }
                Err(e) => report.reason = format!("physics error: {e}"),
            }
        }
        let outcome = report.outcome;
        self.report = Some(report);
        outcome
    }

    fn observe(
        &mut self,
        joints: &[f64; DOF],
        preshape_w: WirePreshape,
        knuckle: f64,
        opening: f64,
    ) {
        if self.collision.is_some() || self.arm_hit.is_some() {
            return;
        }
        // The arm's links (capsules enclosing the iiwa's collision meshes) against the true
        // object, the table top z = 0 and each other: a collision is a failure naming the link.
        if let Ok(links) = self.arm.link_poses(joints) {
            self.arm_hit = arm_collision(
                &links,
                Some(self.statics.object().grid()),
                Some((DVec3::Z, 0.0)),
                None,
            );
            if self.arm_hit.is_some() {
                return;
            }
        }
        let Ok(wrist) = self.wrist_pose(joints) else {
            return;
        };
        let centre = wrist.transform_point(DVec3::new(0.0, 0.0, 0.11));
        let near_object =
            (centre - self.object().centre).length() <= self.object().radius + HAND_RADIUS;
        let near_table = centre.z <= HAND_RADIUS;
        if !near_object && !near_table {
            self.seen_clear = true;
            return;
        }
        if let Some(boxes) = self.open_boxes(preshape(preshape_w), knuckle, opening) {
            let hit = open_hand_collision(self.statics.object(), &boxes, &wrist);
            // An overlap the hand starts in (the object was put there, or the hand has just
            // opened around it) is not a collision; entering one after being clear is.
            if hit.is_none() {
                self.seen_clear = true;
            } else if self.seen_clear {
                self.collision = hit;
            }
        }
    }

    fn released(&mut self) {
        self.seen_clear = false;
        self.collision = None;
        self.arm_hit = None;
        self.closing = None;
        self.error = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::Robot;
    use crate::sim::{lift_ik, SimRobot};
    use glam::{DMat3, DQuat};
    use protograsp::kinematics::IkOptions;

    /// An axis-aligned box mesh with outward faces, centred at the origin.
    fn box_mesh(h: DVec3) -> TriMesh {
        TriMesh::cuboid(h)
    }

    /// The hand pointing straight down with its palm frame at (0.6, 0, h), closing along x.
    fn down(h: f64) -> Pose {
        let r = DMat3::from_cols(DVec3::X, -DVec3::Y, -DVec3::Z);
        Pose::new(DQuat::from_mat3(&r), DVec3::new(0.6, 0.0, h))
    }

    fn joints_at(wrist: &Pose, near: Option<&[f64]>) -> [f64; DOF] {
        let arm = Chain::iiwa7().unwrap();
        let flange = wrist.mul_pose(&FLANGE_TO_PALM.inverse());
        let q = arm.inverse(&flange, near, &IkOptions::default()).unwrap().q;
        let mut out = [0.0; DOF];
        out.copy_from_slice(&q);
        out
    }

    /// A box standing on the table between the thumb and the fingers of the hand at
    /// `down(0.28)`: 5 cm across the closing axis, 10 cm tall.
    fn judge_for(half: DVec3, centre_x: f64, mass: f64, mu: f64) -> PhysicsJudge {
        let pose = Pose::from_translation(DVec3::new(0.6 + centre_x, 0.0, half.z));
        PhysicsJudge::new(&box_mesh(half), &pose, mass, mu, JudgeParams::default()).unwrap()
    }

    const BOX: DVec3 = DVec3::new(0.025, 0.03, 0.05);

    fn outcome_at(
        j: &PhysicsJudge,
        force: f64,
    ) -> (GraspOutcome, String, Option<Statics>, Closing) {
        let c = j
            .close_at(&down(0.28), protograsp::grasp::Preshape::Parallel)
            .unwrap();
        let (o, r, s) = j.assess(&c, force);
        (o, r, s, c)
    }

    /// A standing cylinder of radius `r` and height `h` (a 48-sided prism, outward faces) on
    /// the table at `(x, 0)`.
    fn cylinder_judge(r: f64, h: f64, x: f64) -> PhysicsJudge {
        let n = 48u32;
        let mut v = Vec::new();
        for z in [0.0, h] {
            for i in 0..n {
                let a = f64::from(i) * core::f64::consts::TAU / f64::from(n);
                v.push(DVec3::new(x + r * a.cos(), r * a.sin(), z));
            }
        }
        v.push(DVec3::new(x, 0.0, 0.0));
        v.push(DVec3::new(x, 0.0, h));
        let mut f = Vec::new();
        for i in 0..n {
            let k = (i + 1) % n;
            f.push([i, k, n + k]);
            f.push([i, n + k, n + i]);
            f.push([2 * n, k, i]);
            f.push([2 * n + 1, n + i, n + k]);
        }
        let m = TriMesh::try_new(v, f).unwrap();
        PhysicsJudge::new(&m, &Pose::IDENTITY, 0.2, 0.6, JudgeParams::default()).unwrap()
    }

    /// A 13 cm cylinder (the pitcher's body) grasped from the side: the standard 30-degree
    /// opening puts a proximal link into it, the 60-degree opening passes around it and the
    /// closing holds it firmly.
    #[test]
    fn a_wider_opening_passes_around_a_wide_cylinder() {
        use protograsp::grasp::Preshape;
        use protograsp::kinematics::sdh::DEFAULT_OPENING;
        let j = cylinder_judge(0.065, 0.2, 0.7);
        // Palm +z along +x (approach), closing axis along y.
        let r = DQuat::from_mat3(&DMat3::from_cols(DVec3::Y, DVec3::Z, DVec3::X));
        let open = |opening: f64| {
            hand_boxes(
                j.sdh(),
                &hand_joints(Preshape::Parallel, 0.0, [0.0; 3], opening),
            )
            .unwrap()
        };
        let w = Pose::new(r, DVec3::new(0.7 - 0.195, 0.0095, 0.1));
        let hit = open_hand_collision(j.object(), &open(DEFAULT_OPENING), &w);
        assert!(hit.as_ref().is_some_and(|c| !c.table), "{hit:?}");
        let sixty = 60f64.to_radians();
        assert_eq!(open_hand_collision(j.object(), &open(sixty), &w), None);
        let c = j.close_at_opening(&w, Preshape::Parallel, sixty).unwrap();
        assert_eq!(c.fingers_in_contact(), 3, "{c:?}");
        // The pads press toward the axis, across the closing axis (world y).
        for p in c.fingers.iter().flat_map(|f| &f.patches) {
            assert!(p.normal.y.abs() > 0.5 && p.normal.z.abs() < 0.2, "{p:?}");
        }
        let (o, r, _) = j.assess(&c, 20.0);
        assert_eq!(o, GraspOutcome::Firm, "{r}");
        // Out of range: an error, not a closing.
        assert!(j.close_at_opening(&w, Preshape::Parallel, 1.6).is_err());
        assert!(j
            .close_at_opening(&w, Preshape::Parallel, f64::NAN)
            .is_err());
    }

    #[test]
    fn squeezed_box_firm_frictionless_failure_heavy_loose() {
        // Centre the box where the thumb and finger pads meet (hand x = -0.0095, which is
        // world x = 0.6 - 0.0095 for this hand orientation).
        let j = judge_for(BOX, -0.0095, 0.3, 0.6);
        let (o, r, s, c) = outcome_at(&j, 20.0);
        assert_eq!(c.fingers_in_contact(), 3, "{c:?}");
        for f in &c.fingers {
            assert_eq!(f.stall, Stall::Object);
            assert!(f.closure > 0.05 && f.closure < 0.95, "{f:?}");
            // Normals push across the closing axis (world x).
            for p in &f.patches {
                assert!(p.normal.x.abs() > 0.99, "{p:?}");
            }
        }
        let s = s.unwrap();
        assert_eq!(o, GraspOutcome::Firm, "{r} {s:?}");
        assert!(
            (s.squeeze - 2.0).abs() < 0.1,
            "thumb against two fingers: {s:?}"
        );
        // Without friction nothing carries the weight.
        let j0 = judge_for(BOX, -0.0095, 0.3, 0.0);
        let (o, r, s0, _) = outcome_at(&j0, 20.0);
        assert_eq!(o, GraspOutcome::Failure, "{r}");
        assert!(s0.unwrap().lambda_force < 1e-9);
        // Heavy enough that the load factor is 1.2: loose (near the friction limit); 0.8:
        // failure.
        let per_kg = s.lambda_full * 0.3;
        for (lambda, want) in [(1.2, GraspOutcome::Loose), (0.8, GraspOutcome::Failure)] {
            let jh = judge_for(BOX, -0.0095, per_kg / lambda, 0.6);
            let (o, r, sh, _) = outcome_at(&jh, 20.0);
            assert_eq!(o, want, "{r}");
            assert!((sh.unwrap().lambda_full - lambda).abs() < 1e-6);
        }
        // The load factor scales with friction times grip force over weight.
        let (_, _, s2, _) = outcome_at(&j, 10.0);
        assert!((s2.unwrap().lambda_full - s.lambda_full / 2.0).abs() < 1e-6);
    }

    #[test]
    fn one_finger_only_is_a_failure() {
        // A 2.5 cm slab next to the thumb: the thumb reaches it, the fingers close past it.
        let j = judge_for(DVec3::new(0.0125, 0.03, 0.05), -0.0475, 0.1, 0.8);
        let (o, r, _, c) = outcome_at(&j, 20.0);
        assert_eq!(c.fingers[2].stall, Stall::Object, "{c:?}");
        assert_eq!(c.fingers[0].stall, Stall::Nothing);
        assert_eq!(c.fingers_in_contact(), 1);
        assert_eq!(o, GraspOutcome::Failure);
        assert!(r.contains("fewer than two fingers"), "{r}");
    }

    /// Approach from 16 cm above, close, lift 10 cm, all through the simulated robot.
    fn run(judge: PhysicsJudge, grasp_h: f64) -> (Option<GraspOutcome>, GraspReport) {
        let q_pre = joints_at(&down(grasp_h + 0.16), None);
        let q = joints_at(&down(grasp_h), Some(&q_pre));
        let mut r = SimRobot::with_judge(q_pre, Some(judge));
        r.set_preshape(WirePreshape::Parallel, DEFAULT_OPENING);
        // Move in small synchronised steps, as the controller's interpolation does.
        for k in 1..=200 {
            let s = k as f64 / 200.0;
            let mut t = [0.0; DOF];
            for i in 0..DOF {
                t[i] = q_pre[i] + s * (q[i] - q_pre[i]);
            }
            r.set_joint_targets(&t);
            r.cycle(0.001);
        }
        r.close_hand(20.0);
        for _ in 0..2000 {
            r.cycle(0.001);
        }
        let up = lift_ik(&q, 0.1).unwrap();
        r.set_joint_targets(&up);
        for _ in 0..2000 {
            r.cycle(0.001);
        }
        let rep = r
            .judge()
            .unwrap()
            .last_report()
            .cloned()
            .unwrap_or_else(|| {
                panic!(
                    "no report: hand {:?}, q {:?} vs {q:?}",
                    r.hand(),
                    r.read_joints()
                )
            });
        (r.grasp_outcome(), rep)
    }

    /// The arm bent down until link 6's frame is below the table top (forward kinematics):
    /// the simulator reports an arm collision naming an iiwa link and the table, and no
    /// collision at the evaluation's ready pose.
    #[test]
    fn an_arm_link_through_the_table_is_a_failure_naming_the_link() {
        let arm = Chain::iiwa7().unwrap();
        let low = [0.0, 2.0, 0.0, -1.2, 0.0, 0.0, 0.0];
        let links = arm.link_poses(&low).unwrap();
        assert!(links[6].t.z < 0.0, "link 6 at {:?}", links[6].t);
        let mut j = judge_for(BOX, 0.0, 0.3, 0.6);
        j.observe(&low, WirePreshape::Parallel, 0.0, DEFAULT_OPENING);
        let hit = j.arm_hit.expect("an arm collision");
        assert!(hit.link.starts_with("iiwa_link_"), "{hit:?}");
        assert_eq!(hit.with, ArmObstacle::Table);
        let trial = GraspTrial {
            grasp_joints: low,
            lift_joints: low,
            preshape: WirePreshape::Parallel,
            opening: DEFAULT_OPENING,
            force: 20.0,
            closure: 0.0,
        };
        assert_eq!(j.judge(&trial), GraspOutcome::Failure);
        let r = j.last_report().unwrap();
        assert!(
            r.reason.starts_with("arm collision: iiwa_link_") && r.reason.ends_with("the table"),
            "{}",
            r.reason
        );
        // The ready pose of the evaluation is clear.
        let mut j = judge_for(BOX, 0.0, 0.3, 0.6);
        let ready = protograsp::plan::ready_joints(&arm).unwrap();
        j.observe(&ready, WirePreshape::Parallel, 0.0, DEFAULT_OPENING);
        assert!(j.arm_hit.is_none(), "{:?}", j.arm_hit);
    }

    #[test]
    fn approach_collisions_with_object_and_table() {
        // Clear approach: firm.
        let (o, rep) = run(judge_for(BOX, -0.0095, 0.3, 0.6), 0.28);
        assert_eq!(o, Some(GraspOutcome::Firm), "{}", rep.reason);
        assert!(rep.collision.is_none());
        assert!((rep.lift_height - 0.1).abs() < 1e-3, "{}", rep.lift_height);
        // A 13 cm wide box does not fit between the open fingers: they hit its top.
        let (o, rep) = run(
            judge_for(DVec3::new(0.065, 0.03, 0.05), -0.0095, 0.3, 0.6),
            0.28,
        );
        assert_eq!(o, Some(GraspOutcome::Failure));
        assert!(
            rep.reason.starts_with("collision on approach"),
            "{}",
            rep.reason
        );
        let c = rep.collision.unwrap();
        assert!(!c.table, "{c:?}");
        // Going 2 cm too deep puts the fingertips into the table (the box is far away).
        let (o, rep) = run(judge_for(BOX, 0.4, 0.3, 0.6), 0.215);
        assert_eq!(o, Some(GraspOutcome::Failure));
        assert!(rep.collision.unwrap().table, "{}", rep.reason);
        assert!(rep.reason.contains("hit the table"), "{}", rep.reason);
    }

    #[test]
    fn bad_objects_are_refused() {
        let m = box_mesh(BOX);
        let p = Pose::IDENTITY;
        assert!(PhysicsJudge::new(&m, &p, 0.0, 0.5, JudgeParams::default()).is_err());
        assert!(PhysicsJudge::new(&m, &p, f64::NAN, 0.5, JudgeParams::default()).is_err());
        assert!(PhysicsJudge::new(&m, &p, 1.0, -0.1, JudgeParams::default()).is_err());
        let flat = TriMesh::try_new(vec![DVec3::ZERO; 3], vec![[0, 1, 2]]).unwrap();
        assert!(PhysicsJudge::new(&flat, &p, 1.0, 0.5, JudgeParams::default()).is_err());
        let bad = JudgeParams {
            firm_margin: f64::NAN,
            ..JudgeParams::default()
        };
        assert!(PhysicsJudge::new(&m, &p, 1.0, 0.5, bad).is_err());
    }
}
