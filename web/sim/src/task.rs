//! The [`GraspTask`] of a planned grasp: the hand's path along the plan's moves, sampled the
//! way the simulator's engine judge samples the executed arm (`firmware-sim/src/engine.rs`),
//! the closing's preshape and force, and the lift.
//!
//! The simulator records the joints its controller drives every [`SAMPLE_PERIOD`], keeping
//! only the samples since the hand last came near the object or the table ([`near`]). Here
//! the controller's motion is reproduced from the plan itself: each move is a straight line
//! in joint space from the previous target, at a speed that brings its farthest-moving joint
//! there at the move's velocity cap (the controller's `MoveJoints`: duration
//! `max |dq| / velocity`). The lift is the robot's own `Lift`: the palm raised straight up by
//! [`MotionPlan::lift`] from the grasp.

use protograsp::fit::GraspPlan;
use protograsp::geometry::{DVec3, Pose};
use protograsp::kinematics::Chain;
use protograsp::plan::MotionPlan;
use protograsp::wire::DOF;
use protograsp::{Error, ErrorKind, Result};
use protograsp_grade::simulate::NEAR;
use protograsp_grade::{palm_pose, GraspTask, HandSample, ObjectSpec};
use serde::{Deserialize, Serialize};

/// Period of the approach samples, seconds: the engine judge's (every 4 control cycles of
/// 1 ms).
pub const SAMPLE_PERIOD: f64 = 0.004;

/// Most approach samples kept (the approach is at most a few seconds near the object).
pub const MAX_SAMPLES: usize = 100_000;

/// One grasp as executed: the grasp the hand closes at and the motion that gets it there
/// (the `grasp` and `motion` of a [`protograsp::plan::GraspChoice`], or a candidate's
/// `preview.plan` and `preview.motion`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Execution {
    /// The grasp (its preshape is the one the hand closes with).
    pub grasp: GraspPlan,
    /// Its motion (moves, opening, force, lift).
    pub motion: MotionPlan,
}

/// Radius of the object's bounding sphere about its frame origin, metres (the engine judge's
/// nearness test).
pub fn object_radius(object: &ObjectSpec) -> f64 {
    object
        .parts
        .iter()
        .flatten()
        .map(|v| DVec3::from_array(*v).length())
        .fold(0.0, f64::max)
}

/// Whether the hand at `palm` (simulation frame) may touch the object or the table: the
/// point 11 cm along the palm's approach axis (between the fingers) within `radius +`
/// [`NEAR`] of the object's origin, or within [`NEAR`] of the table. The engine judge's rule.
pub fn near(palm: &Pose, object: &ObjectSpec, radius: f64) -> bool {
    let c = palm.transform_point(DVec3::new(0.0, 0.0, 0.11));
    (c - object.pose.t).length() <= radius + NEAR || c.z <= NEAR
}

/// The joints every [`SAMPLE_PERIOD`] along the moves from `start` (time 0), the last
/// element the last move's target, with their times.
pub fn joint_path(start: &[f64; DOF], motion: &MotionPlan) -> Result<Vec<(f64, [f64; DOF])>> {
    if motion.moves.is_empty() {
        return Err(Error::param("the motion has no moves"));
    }
    // Move k runs from ends[k - 1] to ends[k] seconds.
    let mut from = *start;
    let mut segs = Vec::with_capacity(motion.moves.len());
    let mut t = 0.0;
    for (i, m) in motion.moves.iter().enumerate() {
        if !(m.velocity.is_finite() && m.velocity > 0.0) || m.q.iter().any(|x| !x.is_finite()) {
            return Err(Error::param(format!(
                "move {i}: velocity {} and joints must be finite, velocity > 0",
                m.velocity
            )));
        }
        let dq = from
            .iter()
            .zip(&m.q)
            .map(|(a, b)| (b - a).abs())
            .fold(0.0, f64::max);
        let d = dq / m.velocity;
        segs.push((t, d, from, m.q));
        t += d;
        from = m.q;
    }
    let total = t;
    let n = (total / SAMPLE_PERIOD).floor() as usize;
    if n > MAX_SAMPLES * 100 {
        return Err(Error::new(
            ErrorKind::InvalidParameter,
            format!("the motion lasts {total:.0} s: too long to simulate"),
        ));
    }
    let mut out = Vec::with_capacity(n + 2);
    let mut k = 0;
    for i in 0..=n {
        let ti = i as f64 * SAMPLE_PERIOD;
        while k + 1 < segs.len() && ti >= segs[k].0 + segs[k].1 {
            k += 1;
        }
        let (t0, d, a, b) = &segs[k];
        let s = if *d > 0.0 {
            ((ti - t0) / d).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let mut q = [0.0; DOF];
        for j in 0..DOF {
            q[j] = a[j] + s * (b[j] - a[j]);
        }
        out.push((ti, q));
    }
    // The grasp pose itself ends the approach (the engine judge adds it the same way).
    let last = motion.moves[motion.moves.len() - 1].q;
    if out.last().is_none_or(|(_, q)| *q != last) {
        let t_end = out.last().map_or(0.0, |(t, _)| t + SAMPLE_PERIOD);
        out.push((t_end, last));
    }
    Ok(out)
}

/// The task the engine grades for `exec` of the arm `arm` from joints `start`, on `object`
/// (its pose in the simulation frame, whose table top is `z = 0`); `to_sim` maps the robot
/// base frame to the simulation frame (identity when the base frame's table is `z = 0`).
pub fn grasp_task(
    arm: &Chain,
    start: &[f64; DOF],
    exec: &Execution,
    object: ObjectSpec,
    to_sim: &Pose,
) -> Result<GraspTask> {
    object.validate()?;
    let radius = object_radius(&object);
    let knuckle = exec.grasp.preshape.knuckle();
    let opening = exec.motion.opening;
    let mut approach: Vec<HandSample> = Vec::new();
    for (t, q) in joint_path(start, &exec.motion)? {
        let palm = to_sim.mul_pose(&palm_pose(arm, &q)?);
        // Far from the object and the table the hand cannot touch anything: keep only the
        // latest far sample, where the engine's approach starts.
        if !near(&palm, &object, radius) {
            approach.clear();
        }
        approach.push(HandSample {
            t,
            palm,
            knuckle,
            opening,
        });
    }
    if approach.len() > MAX_SAMPLES {
        return Err(Error::param(format!(
            "{} approach samples near the object: more than {MAX_SAMPLES}",
            approach.len()
        )));
    }
    let grasp_palm = palm_pose(arm, &exec.motion.moves[exec.motion.moves.len() - 1].q)?;
    let lift = Pose::new(
        grasp_palm.r,
        grasp_palm.t + DVec3::Z * exec.motion.lift.max(0.0),
    );
    Ok(GraspTask {
        object,
        approach,
        preshape: exec.grasp.preshape,
        lift: to_sim.mul_pose(&lift),
        force: exec.motion.force,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use protograsp::plan::Move;

    fn motion(moves: Vec<Move>) -> MotionPlan {
        MotionPlan {
            grasp: moves.last().map_or([0.0; DOF], |m| m.q),
            pregrasp: [0.0; DOF],
            pregrasp_distance: 0.1,
            pregrasp_direction: "approach axis".into(),
            closing_lift: 0.0,
            moves,
            force: 20.0,
            opening: 0.5,
            lift: 0.1,
            lift_path: Vec::new(),
            notes: Vec::new(),
        }
    }

    #[test]
    fn the_joint_path_is_the_controllers_timed_straight_lines() {
        let start = [0.0; DOF];
        let mut a = [0.0; DOF];
        a[0] = 0.4; // 0.5 s at 0.8 rad/s
        let mut b = a;
        b[3] = -0.3; // 1 s at 0.3 rad/s
        let m = motion(vec![
            Move {
                q: a,
                velocity: 0.8,
            },
            Move {
                q: b,
                velocity: 0.3,
            },
        ]);
        let p = joint_path(&start, &m).unwrap();
        // 1.5 s of samples every 4 ms, both ends included.
        assert_eq!(p.len(), 376);
        assert_eq!(p[0].1, start);
        assert_eq!(p.last().unwrap().1, b);
        // Halfway through the first move (0.25 s) and the second (1.0 s): the midpoints.
        let (t, q) = p[62];
        assert!((t - 0.248).abs() < 1e-12 && (q[0] - 0.8 * 0.248).abs() < 1e-12);
        let q = p[250].1;
        assert!(
            (q[0] - 0.4).abs() < 1e-12 && (q[3] + 0.15).abs() < 1e-9,
            "{q:?}"
        );
        // Times increase by the sample period.
        assert!(p
            .windows(2)
            .all(|w| (w[1].0 - w[0].0 - SAMPLE_PERIOD).abs() < 1e-12));
        let bad = motion(vec![Move {
            q: a,
            velocity: 0.0,
        }]);
        assert!(joint_path(&start, &bad).is_err());
        assert!(joint_path(&start, &motion(Vec::new())).is_err());
    }
}
