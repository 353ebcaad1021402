//! Limits the robot side enforces on every command.
//!
//! The joint table is copied from `shared/data/robots/kuka-iiwa/iiwa7_expanded.urdf`
//! (KUKA LBR iiwa 7 R800, BSD-2), the `<limit lower upper velocity effort>` and
//! `<safety_controller soft_lower_limit soft_upper_limit>` of joints `iiwa_joint_1` ..
//! `iiwa_joint_7`, digits as written there. A test in the host build parses the URDF and checks
//! this table against it.
//!
//! Note: the URDF's velocity limit is 10 rad/s for every joint; KUKA's data sheet for the
//! iiwa 7 R800 gives far lower axis speeds (98, 98, 100, 130, 140, 180, 180 deg/s). The
//! controller enforces the URDF values by default ([`Limits::urdf`]); [`Limits::datasheet`]
//! gives the data-sheet velocities for running a real arm.

use crate::wire::DOF;

/// Limits of one revolute joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimit {
    /// URDF joint name.
    pub name: &'static str,
    /// Hard lower position limit, radians (`<limit lower>`).
    pub lower: f64,
    /// Hard upper position limit, radians (`<limit upper>`).
    pub upper: f64,
    /// Soft lower limit of the safety controller, radians.
    pub soft_lower: f64,
    /// Soft upper limit of the safety controller, radians.
    pub soft_upper: f64,
    /// Velocity limit, rad/s (`<limit velocity>`).
    pub velocity: f64,
    /// Effort limit, N m (`<limit effort>`).
    pub effort: f64,
}

const fn joint(name: &'static str, hard: f64, soft: f64) -> JointLimit {
    JointLimit {
        name,
        lower: -hard,
        upper: hard,
        soft_lower: -soft,
        soft_upper: soft,
        velocity: 10.0,
        effort: 300.0,
    }
}

/// KUKA LBR iiwa 7 R800 joint limits, from `iiwa7_expanded.urdf` (see the module docs).
pub const IIWA7_JOINTS: [JointLimit; DOF] = [
    joint("iiwa_joint_1", 2.9670597283903604, 2.9321531433504737),
    joint("iiwa_joint_2", 2.0943951023931953, 2.0594885173533086),
    joint("iiwa_joint_3", 2.9670597283903604, 2.9321531433504737),
    joint("iiwa_joint_4", 2.0943951023931953, 2.0594885173533086),
    joint("iiwa_joint_5", 2.9670597283903604, 2.9321531433504737),
    joint("iiwa_joint_6", 2.0943951023931953, 2.0594885173533086),
    joint("iiwa_joint_7", 3.0543261909900763, 3.01941960595019),
];

/// Axis speeds of the KUKA LBR iiwa 7 R800 data sheet, rad/s (98, 98, 100, 130, 140, 180,
/// 180 deg/s).
pub const IIWA7_DATASHEET_VELOCITY: [f64; DOF] = [
    98.0 * core::f64::consts::PI / 180.0,
    98.0 * core::f64::consts::PI / 180.0,
    100.0 * core::f64::consts::PI / 180.0,
    130.0 * core::f64::consts::PI / 180.0,
    140.0 * core::f64::consts::PI / 180.0,
    180.0 * core::f64::consts::PI / 180.0,
    180.0 * core::f64::consts::PI / 180.0,
];

/// Every bound the controller checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Per-joint position bounds `(lower, upper)`, radians.
    pub position: [(f64, f64); DOF],
    /// Per-joint velocity bounds, rad/s.
    pub velocity: [f64; DOF],
    /// Grip force range, newtons. The SDH URDF gives no force; 1..=40 N is this project's
    /// safety bound for the simulated hand (a real SDH driver should set its own).
    pub force: (f64, f64),
    /// Finger opening range of `SetPreshapeOpening`, radians: 0 to 80 degrees (the SDH URDF's
    /// proximal joints stop at 90).
    pub opening: (f64, f64),
    /// Largest lift, metres.
    pub max_lift: f64,
    /// Lift speed, metres per second (the lift's duration is `distance / lift_speed`).
    pub lift_speed: f64,
}

impl Limits {
    /// The URDF's hard position limits and velocities (the default).
    pub const fn urdf() -> Self {
        let mut position = [(0.0, 0.0); DOF];
        let mut velocity = [0.0; DOF];
        let mut i = 0;
        while i < DOF {
            position[i] = (IIWA7_JOINTS[i].lower, IIWA7_JOINTS[i].upper);
            velocity[i] = IIWA7_JOINTS[i].velocity;
            i += 1;
        }
        Limits {
            position,
            velocity,
            force: (1.0, 40.0),
            opening: (0.0, crate::kinematics::sdh::MAX_OPENING),
            max_lift: 0.5,
            lift_speed: 0.1,
        }
    }

    /// The URDF's soft (safety-controller) position limits with the data-sheet velocities:
    /// the stricter set, for a real arm.
    pub const fn datasheet() -> Self {
        let mut l = Self::urdf();
        let mut i = 0;
        while i < DOF {
            l.position[i] = (IIWA7_JOINTS[i].soft_lower, IIWA7_JOINTS[i].soft_upper);
            l.velocity[i] = IIWA7_DATASHEET_VELOCITY[i];
            i += 1;
        }
        l
    }
}

impl Default for Limits {
    fn default() -> Self {
        Self::urdf()
    }
}
