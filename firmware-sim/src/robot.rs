//! The hardware seam: what the controller needs from an arm and a hand.

use protograsp::wire::{GraspOutcome, HandState, Preshape, DOF};

/// An arm with a hand, as the controller drives it: one call of [`cycle`](Robot::cycle) per
/// control period, joint position setpoints that the controller has already checked against
/// the limits and rate-limited to the commanded velocity, and hand commands.
///
/// The same controller runs on firmware (an implementation talking to the arm's real-time
/// interface and the hand's bus) and against the simulator ([`crate::sim::SimRobot`]).
pub trait Robot {
    /// Measured joint positions, radians.
    fn read_joints(&mut self) -> [f64; DOF];
    /// The position setpoint for the current control cycle, radians.
    fn set_joint_targets(&mut self, q: &[f64; DOF]);
    /// Move the hand's knuckle to `preshape` and open the fingers `opening` radians
    /// (proximal flexion `-opening`, distal `+opening`; hand open). The controller has checked
    /// `opening` against its limits.
    fn set_preshape(&mut self, preshape: Preshape, opening: f64);
    /// Close the fingers until they stall at `force` newtons or close fully.
    fn close_hand(&mut self, force: f64);
    /// Open the fingers.
    fn open_hand(&mut self);
    /// Freeze the hand where it is.
    fn stop_hand(&mut self);
    /// State of the hand.
    fn hand(&mut self) -> HandState;
    /// The joint configuration that raises the flange by `distance` metres from `q` while
    /// keeping its orientation, if this robot side has the arm's kinematics; `None` when it has
    /// none or the pose is unreachable (the controller then refuses `Lift`).
    fn lift_target(&mut self, q: &[f64; DOF], distance: f64) -> Option<[f64; DOF]> {
        let _ = (q, distance);
        None
    }
    /// One control period of `dt` seconds has passed: simulators integrate here, drivers
    /// exchange their cyclic messages.
    fn cycle(&mut self, dt: f64) {
        let _ = dt;
    }
    /// A hardware fault code, if the hardware reports one (the controller halts and enters
    /// `Fault`).
    fn fault(&mut self) -> Option<u16> {
        None
    }
    /// The outcome of the last grasp and lift, where the robot side can judge it (a simulator
    /// with a physics [`GraspJudge`](crate::sim::GraspJudge)).
    fn grasp_outcome(&mut self) -> Option<GraspOutcome> {
        None
    }
}
