//! A time-stepped simulated arm and hand implementing [`Robot`].
//!
//! * Arm: each joint moves toward the controller's setpoint at most at its URDF velocity limit
//!   per step (the controller already rate-limits to the commanded velocity, so the arm follows
//!   the setpoint exactly unless the controller is bypassed).
//! * Hand: the SDH knuckle moves between preshapes (0 for parallel, 60 degrees for cylindric)
//!   at [`KNUCKLE_SPEED`]; the fingers close and open at [`CLOSING_SPEED`] (closure per second).
//!   Without a [`GraspJudge`] nothing stops the fingers, so they close fully.
//! * Lift: the sim's own forward kinematics of the iiwa 7 (joint origins from the URDF) and a
//!   damped-least-squares solve give the joint target that raises the flange, orientation kept;
//!   the controller then moves there in joint space (close to a vertical line for lifts of a
//!   few centimetres).
//!
//! The grasp outcome (firm / loose / failure) comes from physics on the object mesh through the
//! [`GraspJudge`] seam: the host build's `host::judge::PhysicsJudge` (contacts, friction cones,
//! weight and lift inertia, collisions of the open hand on approach). Without a judge
//! ([`NoJudge`], or `None`) the fingers close on nothing and the outcome is `None`.

use crate::robot::Robot;
use glam::{DMat3, DQuat, DVec3, EulerRot};
use protograsp::kinematics::sdh::DEFAULT_OPENING;
use protograsp::wire::{GraspOutcome, HandMotion, HandState, Preshape, DOF};

/// Knuckle speed, rad/s.
pub const KNUCKLE_SPEED: f64 = 2.0;
/// Finger closing and opening speed, closure (0..1) per second.
pub const CLOSING_SPEED: f64 = 1.25;
/// Knuckle angle of the cylindric preshape, radians (60 degrees).
pub const CYLINDRIC_KNUCKLE: f64 = core::f64::consts::FRAC_PI_3;

/// What the physics judge is told about one grasp and lift.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspTrial {
    /// Arm joints when the hand closed.
    pub grasp_joints: [f64; DOF],
    /// Arm joints at the end of the lift.
    pub lift_joints: [f64; DOF],
    /// Preshape.
    pub preshape: Preshape,
    /// Finger opening the hand closed from, radians.
    pub opening: f64,
    /// Commanded grip force, newtons.
    pub force: f64,
    /// Finger closure reached when closing stopped.
    pub closure: f64,
}

/// The physics seam: finger contacts on the object mesh, friction and weight decide what the
/// simulated hand touches and how a grasp ends. Implementations must reason from the object
/// (mesh, pose, mass, friction), never from the planner's score.
pub trait GraspJudge {
    /// The closure (0..1) at which the fingers, closing with `preshape` from `opening`
    /// radians at arm joints `joints`, first touch the object and stall; `None` when they
    /// close on nothing.
    fn contact_closure(
        &mut self,
        joints: &[f64; DOF],
        preshape: Preshape,
        opening: f64,
    ) -> Option<f64>;
    /// The outcome of a grasp followed by a lift.
    fn judge(&mut self, trial: &GraspTrial) -> GraspOutcome;
    /// Every control cycle while the hand is open (not closing, not closed): the arm's joints,
    /// the preshape, the knuckle's current angle and the finger opening (radians), so the
    /// judge can sweep the open hand along the actual motion and notice collisions on
    /// approach.
    fn observe(&mut self, joints: &[f64; DOF], preshape: Preshape, knuckle: f64, opening: f64) {
        let _ = (joints, preshape, knuckle, opening);
    }
    /// The hand was told to open: the grasp, if any, is over (a new approach starts).
    fn released(&mut self) {}
}

/// No physics yet: the fingers close on nothing and no outcome is reported.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoJudge;

impl GraspJudge for NoJudge {
    fn contact_closure(&mut self, _: &[f64; DOF], _: Preshape, _: f64) -> Option<f64> {
        None
    }
    fn judge(&mut self, _: &GraspTrial) -> GraspOutcome {
        GraspOutcome::Failure
    }
}

/// A simulated iiwa 7 with an SDH.
#[derive(Debug, Clone)]
pub struct SimRobot<J: GraspJudge = NoJudge> {
    q: [f64; DOF],
    setpoint: [f64; DOF],
    vmax: [f64; DOF],
    preshape: Preshape,
    opening: f64,
    knuckle: f64,
    closure: f64,
    closure_goal: f64,
    force: f64,
    stalled: bool,
    grasp: Option<(GraspTrial, bool)>,
    outcome: Option<GraspOutcome>,
    judge: Option<J>,
    fault: Option<u16>,
}

impl SimRobot<NoJudge> {
    /// A simulated arm at joints `q`, hand open in the parallel preshape, no physics judge.
    pub fn new(q: [f64; DOF]) -> Self {
        Self::with_judge(q, None)
    }
}

impl<J: GraspJudge> SimRobot<J> {
    /// A simulated arm with a physics judge for grasps (`None`: fingers close on nothing).
    pub fn with_judge(q: [f64; DOF], judge: Option<J>) -> Self {
        let mut vmax = [0.0; DOF];
        for (v, j) in vmax.iter_mut().zip(crate::limits::IIWA7_JOINTS.iter()) {
            *v = j.velocity;
        }
        SimRobot {
            q,
            setpoint: q,
            vmax,
            preshape: Preshape::Parallel,
            opening: DEFAULT_OPENING,
            knuckle: 0.0,
            closure: 0.0,
            closure_goal: 0.0,
            force: 0.0,
            stalled: false,
            grasp: None,
            outcome: None,
            judge,
            fault: None,
        }
    }

    /// Inject (or clear) a hardware fault, for tests.
    pub fn set_fault(&mut self, code: Option<u16>) {
        self.fault = code;
    }

    /// The current joint setpoint.
    pub fn setpoint(&self) -> [f64; DOF] {
        self.setpoint
    }

    /// The physics judge, if any.
    pub fn judge(&self) -> Option<&J> {
        self.judge.as_ref()
    }

    /// The physics judge, mutably.
    pub fn judge_mut(&mut self) -> Option<&mut J> {
        self.judge.as_mut()
    }

    fn knuckle_goal(&self) -> f64 {
        match self.preshape {
            Preshape::Parallel => 0.0,
            Preshape::Cylindric => CYLINDRIC_KNUCKLE,
        }
    }
}

fn approach(x: f64, goal: f64, step: f64) -> f64 {
    if x < goal {
        (x + step).min(goal)
    } else {
        (x - step).max(goal)
    }
}

impl<J: GraspJudge> Robot for SimRobot<J> {
    fn read_joints(&mut self) -> [f64; DOF] {
        self.q
    }
    fn set_joint_targets(&mut self, q: &[f64; DOF]) {
        self.setpoint = *q;
    }
    fn set_preshape(&mut self, preshape: Preshape, opening: f64) {
        self.preshape = preshape;
        self.opening = opening;
    }
    fn close_hand(&mut self, force: f64) {
        self.force = force;
        self.stalled = false;
        let contact = self
            .judge
            .as_mut()
            .and_then(|j| j.contact_closure(&self.q, self.preshape, self.opening));
        self.closure_goal = contact.unwrap_or(1.0).clamp(0.0, 1.0);
        self.outcome = None;
        self.grasp = None;
    }
    fn open_hand(&mut self) {
        self.force = 0.0;
        self.closure_goal = 0.0;
        self.stalled = false;
        self.grasp = None;
        if let Some(j) = self.judge.as_mut() {
            j.released();
        }
    }
    fn stop_hand(&mut self) {
        self.closure_goal = self.closure;
        self.knuckle = self.knuckle_goal();
    }
    fn hand(&mut self) -> HandState {
        let motion = if self.closure != self.closure_goal {
            if self.closure_goal > self.closure {
                HandMotion::Closing
            } else {
                HandMotion::Opening
            }
        } else if self.knuckle != self.knuckle_goal() {
            HandMotion::Preshaping
        } else {
            HandMotion::Still
        };
        HandState {
            preshape: self.preshape,
            closure: self.closure,
            force: self.force,
            motion,
        }
    }
    fn lift_target(&mut self, q: &[f64; DOF], distance: f64) -> Option<[f64; DOF]> {
        lift_ik(q, distance)
    }
    fn cycle(&mut self, dt: f64) {
        for i in 0..DOF {
            self.q[i] = approach(self.q[i], self.setpoint[i], self.vmax[i] * dt);
        }
        self.knuckle = approach(self.knuckle, self.knuckle_goal(), KNUCKLE_SPEED * dt);
        self.closure = approach(self.closure, self.closure_goal, CLOSING_SPEED * dt);
        if self.closure == 0.0 && self.closure_goal == 0.0 {
            if let Some(j) = self.judge.as_mut() {
                j.observe(&self.q, self.preshape, self.knuckle, self.opening);
            }
        }
        // Closing was commanded (a force is set) and the fingers stopped, possibly at once when
        // they already touched something at the preshape.
        if self.force > 0.0 && self.closure == self.closure_goal && !self.stalled {
            self.stalled = true;
            self.grasp = Some((
                GraspTrial {
                    grasp_joints: self.q,
                    lift_joints: self.q,
                    preshape: self.preshape,
                    opening: self.opening,
                    force: self.force,
                    closure: self.closure,
                },
                false,
            ));
        }
        // A grasp is judged once: the first time the arm has moved with the hand closed and
        // come to rest (a lift streamed as small moves comes to rest at every move; the grasp,
        // and so its outcome, is the same).
        if let Some((trial, moved)) = self.grasp.as_mut().filter(|_| self.outcome.is_none()) {
            let at_rest = self.q == self.setpoint;
            if self.q != trial.lift_joints {
                *moved = true;
                trial.lift_joints = self.q;
            }
            if *moved && at_rest {
                let t = *trial;
                *moved = false;
                if let Some(j) = self.judge.as_mut() {
                    self.outcome = Some(j.judge(&t));
                }
            }
        }
    }
    fn fault(&mut self) -> Option<u16> {
        self.fault
    }
    fn grasp_outcome(&mut self) -> Option<GraspOutcome> {
        self.outcome
    }
}

/// Joint origins of the iiwa 7 R800 (`xyz`, `rpy` of `iiwa_joint_1..7` in
/// `iiwa7_expanded.urdf`); every joint turns about its local z.
const ORIGINS: [([f64; 3], [f64; 3]); DOF] = {
    use core::f64::consts::{FRAC_PI_2 as H, PI};
    [
        ([0.0, 0.0, 0.15], [0.0, 0.0, 0.0]),
        ([0.0, 0.0, 0.19], [H, 0.0, PI]),
        ([0.0, 0.21, 0.0], [H, 0.0, PI]),
        ([0.0, 0.0, 0.19], [H, 0.0, 0.0]),
        ([0.0, 0.21, 0.0], [-H, PI, 0.0]),
        ([0.0, 0.0607, 0.19], [H, 0.0, 0.0]),
        ([0.0, 0.081, 0.0607], [-H, PI, 0.0]),
    ]
};
/// `iiwa_joint_ee`: the flange, 4.5 cm along the last link's z.
const FLANGE: [f64; 3] = [0.0, 0.0, 0.045];

/// Flange pose in the arm's base frame, plus each joint's axis and position (for the
/// Jacobian).
pub fn flange_pose(q: &[f64; DOF]) -> (DMat3, DVec3) {
    let (r, p, _, _) = fk(q);
    (r, p)
}

fn fk(q: &[f64; DOF]) -> (DMat3, DVec3, [DVec3; DOF], [DVec3; DOF]) {
    let mut r = DMat3::IDENTITY;
    let mut p = DVec3::ZERO;
    let mut axes = [DVec3::ZERO; DOF];
    let mut pos = [DVec3::ZERO; DOF];
    for i in 0..DOF {
        let (xyz, rpy) = ORIGINS[i];
        p += r * DVec3::from_array(xyz);
        r *= DMat3::from_euler(EulerRot::ZYX, rpy[2], rpy[1], rpy[0]);
        axes[i] = r.z_axis;
        pos[i] = p;
        r *= DMat3::from_rotation_z(q[i]);
    }
    p += r * DVec3::from_array(FLANGE);
    (r, p, axes, pos)
}

// Dense matrix code reads best with indices.
#[allow(clippy::needless_range_loop)]
/// Solve `a x = b` for a 6x6 system by Gaussian elimination with partial pivoting.
fn solve6(mut a: [[f64; 6]; 6], mut b: [f64; 6]) -> Option<[f64; 6]> {
    for c in 0..6 {
        let mut piv = c;
        for r in c + 1..6 {
            if libm::fabs(a[r][c]) > libm::fabs(a[piv][c]) {
                piv = r;
            }
        }
        if libm::fabs(a[piv][c]) < 1e-12 {
            return None;
        }
        a.swap(c, piv);
        b.swap(c, piv);
        for r in c + 1..6 {
            let f = a[r][c] / a[c][c];
            for k in c..6 {
                a[r][k] -= f * a[c][k];
            }
            b[r] -= f * b[c];
        }
    }
    let mut x = [0.0; 6];
    for c in (0..6).rev() {
        let mut s = b[c];
        for k in c + 1..6 {
            s -= a[c][k] * x[k];
        }
        x[c] = s / a[c][c];
    }
    Some(x)
}

/// Joints that put the flange `distance` metres higher than at `q` with the same orientation,
/// by damped least squares; `None` if it does not converge to 10 um and 0.1 mrad.
#[allow(clippy::needless_range_loop)]
pub fn lift_ik(q: &[f64; DOF], distance: f64) -> Option<[f64; DOF]> {
    let (r0, p0) = flange_pose(q);
    let goal_p = p0 + DVec3::Z * distance;
    let goal_r = DQuat::from_mat3(&r0);
    let mut x = *q;
    for _ in 0..100 {
        let (r, p, axes, pos) = fk(&x);
        let ep = goal_p - p;
        let dq = goal_r * DQuat::from_mat3(&r).inverse();
        let (axis, mut angle) = dq.to_axis_angle();
        if angle > core::f64::consts::PI {
            angle -= 2.0 * core::f64::consts::PI;
        }
        let er = axis * angle;
        if ep.length() < 1e-5 && er.length() < 1e-4 {
            return Some(x);
        }
        // Limit the task-space step for a stable iteration.
        let scale = (0.05 / ep.length().max(1e-12)).min(1.0);
        let e = [ep.x * scale, ep.y * scale, ep.z * scale, er.x, er.y, er.z];
        let mut jac = [[0.0; DOF]; 6];
        for i in 0..DOF {
            let v = axes[i].cross(p - pos[i]);
            let col = [v.x, v.y, v.z, axes[i].x, axes[i].y, axes[i].z];
            for (row, c) in jac.iter_mut().zip(col) {
                row[i] = c;
            }
        }
        let mut a = [[0.0; 6]; 6];
        for r in 0..6 {
            for c in 0..6 {
                let mut s = 0.0;
                for k in 0..DOF {
                    s += jac[r][k] * jac[c][k];
                }
                a[r][c] = s + if r == c { 1e-6 } else { 0.0 };
            }
        }
        let y = solve6(a, e)?;
        for (k, xk) in x.iter_mut().enumerate() {
            let mut s = 0.0;
            for (r, yr) in y.iter().enumerate() {
                s += jac[r][k] * yr;
            }
            *xk += s;
        }
    }
    None
}
