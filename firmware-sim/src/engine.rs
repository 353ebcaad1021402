//! Grading of the simulated grasps by a rigid-body engine ([`EngineJudge`], host build): the
//! quasi-static [`PhysicsJudge`] still decides where the fingers stall (the hand state the
//! controller reports) and is kept as the planner's fast preview, reported beside the grade;
//! the grade itself comes from [`protograsp_grade`], which simulates the recorded approach,
//! the closing under the grip force, the lift, the hold and the shake with rapier3d (see
//! `firmware-sim/PHYSICS.md`).

use crate::host::judge::{GraspReport, PhysicsJudge};
use crate::host::physics::contact::{Collision, ObjectModel};
use crate::sim::{GraspJudge, GraspTrial};
use glam::DVec3;
use protograsp::geometry::Pose;
use protograsp::kinematics::Sdh;
use protograsp::wire::{GraspOutcome, Preshape as WirePreshape, DOF};
use protograsp_grade::simulate::NEAR;
use protograsp_grade::{Grade, GradeParams, GraspTask, Hand, HandSample, ObjectSpec, Outcome};
use std::sync::Arc;
use std::time::Instant;

/// Control period of the simulated robot, seconds (`Config::cycle_us`, 1 kHz): the time
/// between two [`GraspJudge::observe`] calls.
pub const CYCLE: f64 = 0.001;
/// Every how many control cycles the approach is sampled for the engine (4 ms: the arm moves
/// at most about 4 mm between samples, which the engine interpolates).
pub const SAMPLE_EVERY: u64 = 4;

/// Which judge grades the executed grasps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Grading {
    /// The rigid-body engine.
    Engine,
    /// The quasi-static friction-cone judge (the planner's preview), the engine's verdict
    /// reported beside it.
    QuasiStatic,
    /// The quasi-static judge alone: the engine is not run (it costs about a second per
    /// grasp), so no engine report.
    QuasiStaticOnly,
}

/// What the engine judge saw of the last grasp.
#[derive(Debug, Clone)]
pub struct EngineReport {
    /// The task the engine simulated.
    pub task: GraspTask,
    /// The engine's grade, or why it could not grade.
    pub grade: Result<Grade, String>,
    /// The quasi-static judge's outcome of the same grasp (reported beside the grade).
    pub quasi_static: Option<GraspReport>,
    /// Wall-clock seconds the engine took.
    pub seconds: f64,
}

impl EngineReport {
    /// The outcome that grades the grasp: the engine's; the quasi-static one only when the
    /// engine failed to run.
    pub fn outcome(&self) -> GraspOutcome {
        match &self.grade {
            Ok(g) => wire_outcome(g.outcome),
            Err(_) => self
                .quasi_static
                .as_ref()
                .map_or(GraspOutcome::Failure, |r| r.outcome),
        }
    }

    /// The reason for [`outcome`](Self::outcome).
    pub fn reason(&self) -> String {
        match &self.grade {
            Ok(g) => g.reason.clone(),
            Err(e) => format!("engine error: {e}"),
        }
    }
}

/// The engine's outcome in the wire protocol's terms.
pub fn wire_outcome(o: Outcome) -> GraspOutcome {
    match o {
        Outcome::Firm => GraspOutcome::Firm,
        Outcome::Loose => GraspOutcome::Loose,
        Outcome::Failure => GraspOutcome::Failure,
    }
}

/// The simulator's judge with engine grading: [`PhysicsJudge`] for the finger stalls and the
/// preview, the rigid-body engine for the grade.
#[derive(Debug, Clone)]
pub struct EngineJudge {
    preview: PhysicsJudge,
    object: ObjectSpec,
    hand: Arc<Hand>,
    params: GradeParams,
    grading: Grading,
    samples: Vec<HandSample>,
    cycles: u64,
    radius: f64,
    report: Option<EngineReport>,
}

/// How far the engine lifts the palm from the grasp, metres (the paper's 10 cm lift), straight
/// up, whatever the robot's lift streams.
pub const ENGINE_LIFT: f64 = 0.10;

impl EngineJudge {
    /// A judge grading by `grading`, with `preview` for the stalls and the quasi-static
    /// outcome and `object` for the engine.
    pub fn new(
        preview: PhysicsJudge,
        object: ObjectSpec,
        params: GradeParams,
        grading: Grading,
    ) -> Result<EngineJudge, String> {
        object.validate().map_err(|e| e.to_string())?;
        let hand = Hand::sdh().map_err(|e| e.to_string())?;
        let radius = object
            .parts
            .iter()
            .flatten()
            .map(|v| DVec3::from_array(*v).length())
            .fold(0.0, f64::max);
        Ok(EngineJudge {
            preview,
            object,
            hand: Arc::new(hand),
            params,
            grading,
            samples: Vec::new(),
            cycles: 0,
            radius,
            report: None,
        })
    }

    /// The judge for an object given on the command line: its mesh, pose, mass and friction
    /// for both judges, its collision mesh (when given) for the engine's convex parts.
    pub fn from_spec(spec: &crate::host::ObjectSpec, grading: Grading) -> Result<Self, String> {
        let preview = PhysicsJudge::from_spec(spec)?;
        let mesh = protograsp::io::read_mesh_file(std::path::Path::new(&spec.mesh))
            .map_err(|e| format!("--object {}: {e}", spec.mesh))?;
        let collision = spec
            .collision
            .as_ref()
            .map(|c| {
                protograsp::io::read_mesh_file(std::path::Path::new(c))
                    .map_err(|e| format!("--collision {c}: {e}"))
            })
            .transpose()?;
        let pose = Pose::try_from_parts(
            [spec.pose[0], spec.pose[1], spec.pose[2]],
            [spec.pose[3], spec.pose[4], spec.pose[5], spec.pose[6]],
        )
        .map_err(|e| format!("--object-pose: {e}"))?;
        let object =
            ObjectSpec::from_mesh(&mesh, collision.as_ref(), &pose, spec.mass, spec.friction);
        Self::new(preview, object, GradeParams::default(), grading)
    }

    /// The quasi-static judge.
    pub fn preview(&self) -> &PhysicsJudge {
        &self.preview
    }
    /// The quasi-static judge's report of the last grasp.
    pub fn last_report(&self) -> Option<&GraspReport> {
        self.preview.last_report()
    }
    /// The engine's report of the last grasp.
    pub fn last_engine(&self) -> Option<&EngineReport> {
        self.report.as_ref()
    }
    /// The hand model of the quasi-static judge.
    pub fn sdh(&self) -> &Sdh {
        self.preview.sdh()
    }
    /// The quasi-static judge's object model.
    pub fn object(&self) -> &ObjectModel {
        self.preview.object()
    }
    /// The engine's object.
    pub fn engine_object(&self) -> &ObjectSpec {
        &self.object
    }
    /// The quasi-static judge's approach collision, if any.
    pub fn collision(&self) -> Option<&Collision> {
        self.preview.collision()
    }
    /// Which judge grades.
    pub fn grading(&self) -> Grading {
        self.grading
    }

    fn near(&self, palm: &Pose) -> bool {
        let c = palm.transform_point(DVec3::new(0.0, 0.0, 0.11));
        (c - self.object.pose.t).length() <= self.radius + NEAR || c.z <= NEAR
    }

    fn sample(&self, joints: &[f64; DOF], knuckle: f64, opening: f64) -> Option<HandSample> {
        let palm = self.preview.wrist_pose(joints).ok()?;
        Some(HandSample {
            t: self.cycles as f64 * CYCLE,
            palm,
            knuckle,
            opening,
        })
    }
}

impl GraspJudge for EngineJudge {
    fn contact_closure(
        &mut self,
        joints: &[f64; DOF],
        preshape: WirePreshape,
        opening: f64,
    ) -> Option<f64> {
        self.preview.contact_closure(joints, preshape, opening)
    }

    fn judge(&mut self, trial: &GraspTrial) -> GraspOutcome {
        let quasi = self.preview.judge(trial);
        if self.grading == Grading::QuasiStaticOnly {
            self.report = None;
            return quasi;
        }
        let preshape = crate::host::judge::preshape(trial.preshape);
        let mut approach = self.samples.clone();
        // The grasp pose itself ends the approach.
        if let Some(s) = self.sample(&trial.grasp_joints, preshape.knuckle(), trial.opening) {
            if approach.last().is_none_or(|l| l.palm != s.palm) {
                approach.push(HandSample {
                    t: approach
                        .last()
                        .map_or(0.0, |l| l.t + CYCLE * SAMPLE_EVERY as f64),
                    ..s
                });
            }
        }
        // The engine's lift: ENGINE_LIFT straight up from the grasp.
        let lift = self
            .preview
            .wrist_pose(&trial.grasp_joints)
            .map(|w| Pose::new(w.r, w.t + DVec3::Z * ENGINE_LIFT))
            .unwrap_or(Pose::IDENTITY);
        let task = GraspTask {
            object: self.object.clone(),
            approach,
            preshape,
            lift,
            force: trial.force,
        };
        let t0 = Instant::now();
        let grade =
            protograsp_grade::grade(&self.hand, &task, &self.params).map_err(|e| e.to_string());
        let report = EngineReport {
            task,
            grade,
            quasi_static: self.preview.last_report().cloned(),
            seconds: t0.elapsed().as_secs_f64(),
        };
        let outcome = match self.grading {
            Grading::Engine => report.outcome(),
            Grading::QuasiStatic | Grading::QuasiStaticOnly => quasi,
        };
        self.report = Some(report);
        outcome
    }

    fn observe(&mut self, joints: &[f64; DOF], preshape: WirePreshape, knuckle: f64, opening: f64) {
        self.preview.observe(joints, preshape, knuckle, opening);
        let due = self.cycles.is_multiple_of(SAMPLE_EVERY);
        self.cycles += 1;
        if !due {
            return;
        }
        if let Some(s) = self.sample(joints, knuckle, opening) {
            // Far from the object and the table the hand cannot touch anything: keep only
            // the latest far sample, where the engine's approach starts.
            if !self.near(&s.palm) {
                self.samples.clear();
            }
            self.samples.push(s);
        }
    }

    fn released(&mut self) {
        self.preview.released();
        self.samples.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::host::judge::JudgeParams;
    use crate::robot::Robot;
    use crate::sim::{lift_ik, SimRobot};
    use glam::{DMat3, DQuat};
    use protograsp::kinematics::sdh::DEFAULT_OPENING;
    use protograsp::kinematics::{Chain, IkOptions, FLANGE_TO_PALM};
    use protograsp::TriMesh;

    fn joints_at(palm: &Pose, near: Option<&[f64]>) -> [f64; DOF] {
        let arm = Chain::iiwa7().unwrap();
        let flange = palm.mul_pose(&FLANGE_TO_PALM.inverse());
        let q = arm.inverse(&flange, near, &IkOptions::default()).unwrap().q;
        let mut out = [0.0; DOF];
        out.copy_from_slice(&q);
        out
    }

    /// Through the simulated robot: approach from 16 cm above a 14 cm wide box the open hand
    /// cannot pass around, close, lift. Both judges see a failure; the engine's report holds
    /// the recorded approach, the quasi-static report is kept beside it.
    fn run(grading: Grading) -> (Option<GraspOutcome>, EngineReport) {
        let half = DVec3::new(0.07, 0.03, 0.05);
        let pose = Pose::from_translation(DVec3::new(0.6 - 0.0095, 0.0, half.z));
        let mesh = TriMesh::cuboid(half);
        let preview = PhysicsJudge::new(&mesh, &pose, 0.3, 0.6, JudgeParams::default()).unwrap();
        let object = ObjectSpec::from_mesh(&mesh, None, &pose, 0.3, 0.6);
        let judge = EngineJudge::new(preview, object, GradeParams::default(), grading).unwrap();
        let r = DQuat::from_mat3(&DMat3::from_cols(DVec3::X, -DVec3::Y, -DVec3::Z));
        let q_pre = joints_at(&Pose::new(r, DVec3::new(0.6, 0.0, 0.44)), None);
        let q = joints_at(&Pose::new(r, DVec3::new(0.6, 0.0, 0.28)), Some(&q_pre));
        let mut robot = SimRobot::with_judge(q_pre, Some(judge));
        robot.set_preshape(WirePreshape::Parallel, DEFAULT_OPENING);
        for k in 1..=400 {
            let s = k as f64 / 400.0;
            let mut t = [0.0; DOF];
            for i in 0..DOF {
                t[i] = q_pre[i] + s * (q[i] - q_pre[i]);
            }
            robot.set_joint_targets(&t);
            robot.cycle(0.001);
        }
        robot.close_hand(10.0);
        for _ in 0..1500 {
            robot.cycle(0.001);
        }
        robot.set_joint_targets(&lift_ik(&q, 0.1).unwrap());
        for _ in 0..2000 {
            robot.cycle(0.001);
        }
        let rep = robot.judge().unwrap().last_engine().cloned().unwrap();
        (robot.grasp_outcome(), rep)
    }

    #[test]
    fn the_engine_grades_and_the_quasi_static_judge_is_reported_beside() {
        let (o, rep) = run(Grading::Engine);
        let g = rep.grade.as_ref().unwrap();
        assert_eq!(o, Some(wire_outcome(g.outcome)));
        assert_eq!(g.outcome, Outcome::Failure, "{}", g.reason);
        let qs = rep.quasi_static.as_ref().unwrap();
        assert_eq!(qs.outcome, GraspOutcome::Failure);
        assert!(
            qs.reason.starts_with("collision on approach"),
            "{}",
            qs.reason
        );
        // The approach was recorded down to the grasp pose, 4 ms apart.
        assert!(rep.task.approach.len() > 50, "{}", rep.task.approach.len());
        let last = rep.task.approach.last().unwrap();
        assert!((last.palm.t.z - 0.28).abs() < 1e-3, "{:?}", last.palm);
        assert!((rep.task.lift.t.z - 0.38).abs() < 1e-3);
        // Graded by the quasi-static judge instead: its outcome, the engine's still reported.
        let (o, rep2) = run(Grading::QuasiStatic);
        assert_eq!(o, Some(GraspOutcome::Failure));
        assert_eq!(rep2.grade.as_ref().unwrap().outcome, g.outcome);
    }

    /// The command line chooses the grading (quasi-static unless told otherwise: the engine
    /// is slow on scanned meshes); the object given there (mesh file, optional collision
    /// mesh) builds the engine's judge.
    #[test]
    fn the_command_line_chooses_the_grading() {
        use crate::host::Options;
        let args = |a: &[&str]| a.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let dir = std::env::temp_dir().join(format!("fwsim-grading-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let obj = dir.join("box.stl");
        let mesh = TriMesh::cuboid(DVec3::new(0.03, 0.03, 0.05));
        std::fs::write(&obj, protograsp::io::stl::write_binary(&mesh).unwrap()).unwrap();
        let obj = obj.to_string_lossy().to_string();
        let base = [
            "--object",
            obj.as_str(),
            "--object-pose",
            "0.6,0,0.05,1,0,0,0",
        ];
        // The engine grades by default.
        let o = Options::parse(&args(&base)).unwrap();
        assert_eq!(o.grading, Grading::Engine);
        let j = EngineJudge::from_spec(o.object.as_ref().unwrap(), o.grading).unwrap();
        assert_eq!(j.grading(), Grading::Engine);
        assert_eq!(j.engine_object().parts.len(), 1);
        assert!((j.engine_object().pose.t.x - 0.6).abs() < 1e-12);
        let mut a = base.to_vec();
        a.extend(["--grading", "quasi-static", "--collision", obj.as_str()]);
        let o = Options::parse(&args(&a)).unwrap();
        assert_eq!(o.grading, Grading::QuasiStaticOnly);
        let j = EngineJudge::from_spec(o.object.as_ref().unwrap(), o.grading).unwrap();
        assert_eq!(j.grading(), Grading::QuasiStaticOnly);
        let e = Options::parse(&args(&["--grading", "fast"])).unwrap_err();
        assert!(e.contains("--grading \"fast\""), "{e}");
        let e = Options::parse(&args(&["--collision", "x.obj"])).unwrap_err();
        assert!(e.contains("need --object"), "{e}");
        let mut bad = base.to_vec();
        bad.extend(["--collision", "/nonexistent/c.obj"]);
        let o = Options::parse(&args(&bad)).unwrap();
        let e = EngineJudge::from_spec(o.object.as_ref().unwrap(), o.grading).unwrap_err();
        assert!(e.contains("--collision /nonexistent/c.obj"), "{e}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
