//! The rigid-body simulation of one grasp (crate docs): scene building, the phases, and the
//! measures [`crate::classify`] decides from.
//!
//! # Scene
//!
//! * Table: a fixed box whose top is `z = 0`, friction [`GradeParams::table_friction`]
//!   (combined with the object's by the minimum).
//! * Object: one dynamic body, one convex-hull collider per part, restitution 0; its mass,
//!   its centre of mass (the uniform solid's when given, else the parts'), the inertia of the
//!   parts at uniform density. Friction against the pads: the object's coefficient (pads are
//!   given a large coefficient and the minimum rule).
//! * Hand ([`crate::hand`]): one rapier multibody (reduced coordinates: the links cannot
//!   drift off their joints, and a link's velocity is always the one its joint rates give).
//!   Its root is the palm, a heavy body ([`PALM_MASS`]) whose velocity is set every step to
//!   follow the wrist trajectory exactly (rapier's multibody does not follow a kinematic
//!   root); the knuckles and finger links hang from it on revolute joints (URDF frames and
//!   axes) with force-based position motors: knuckles held at the preshape by the URDF effort
//!   limit; proximal and distal joints held at the opening on approach (URDF effort), then
//!   closing along the SDH's closing line (proximal from `-opening` to 0, distal from
//!   `opening` to the preshape's closed flexion, per finger, at
//!   [`GradeParams::closing_speed`]) with the torque that gives the grip force `F` at the
//!   distal pad: proximal `F` x [`PROXIMAL_LEVER`], distal `F` x [`DISTAL_LEVER`] (both capped
//!   at the URDF effort), twice that for the thumb in the parallel preshape, where it opposes
//!   both fingers (the forces balance instead of the thumb being pushed open). A joint limit
//!   at the closed pose stops an empty finger. After the closing ramp a finger keeps
//!   pressing through the lift (the SDH's grasp is a position command to the closed pose under
//!   a current limit): the proximal joint aims [`HOLD_LEAD`] beyond the most-closed angle it
//!   has reached (a ratchet: it follows a surface that recedes, it does not spring back) with
//!   its grip torque, the distal joint stays at its angle at the end of the ramp, and both
//!   yield to a push only at [`BACKDRIVE`] times their torque. A finger held where it stalled,
//!   as in the first version, let go as soon as the palm rose (pad forces fell from 19 N to
//!   1-3 N within 60 ms: the pads slid along a surface that recedes by a fraction of a
//!   millimetre); a distal joint that also pressed let a centred box sag 9.8 mm during the lift,
//!   the fingers walking down its sides (PHYSICS.md). Hand links
//!   collide with the object and the table, not with each other (the parallel preshape's
//!   fingers interleave with the thumb when they close on nothing).
//!
//! # Why a multibody
//!
//! With the fingers on impulse joints the grasped object crept 4-19 mm in the hand during
//! the lift, even towards the palm against gravity (PHYSICS.md): the joint constraints of
//! the three-link chains did not converge in rapier's iterations, the finger links kept a
//! velocity of up to 1 cm/s that the next step's position correction took back, and the
//! pads' friction (solved on velocities) carried the object along with that phantom
//! velocity. In reduced coordinates the links have no such velocity; with
//! [`GradeParams::pgs_iterations`] inner iterations the pads' friction converges.

use crate::classify::{classify, Measures, Outcome};
use crate::hand::{Hand, LinkJoint};
use crate::object::ObjectSpec;
use glam::{DQuat, DVec3};
use protograsp::geometry::Pose;
use protograsp::kinematics::sdh::{
    closing_flexion, Preshape, CLOSED_PROXIMAL, FINGER_LINKS, MAX_OPENING,
};
use protograsp::{Error, Result};
use rapier3d::prelude::{
    ActiveCollisionTypes, CoefficientCombineRule, ColliderBuilder, ColliderHandle,
    GenericJointBuilder, Group, InteractionGroups, InteractionTestMode, JointAxesMask, JointAxis,
    MassProperties, MotorModel, MultibodyJointHandle, PhysicsWorld, RigidBodyBuilder,
    RigidBodyHandle,
};
use serde::{Deserialize, Serialize};
use std::string::{String, ToString};
use std::vec::Vec;

type RPose = rapier3d::math::Pose;
type RVec = rapier3d::math::Vector;
type RQuat = rapier3d::math::Rotation;

/// Lever of the proximal joint's torque: from the proximal axis to the middle of the distal
/// pad (0.0865 m proximal link, half the 0.0685 m distal link), metres.
pub const PROXIMAL_LEVER: f64 = 0.0865 + 0.0343;
/// Lever of the distal joint's torque: to the middle of the distal pad, metres.
pub const DISTAL_LEVER: f64 = 0.0343;
/// Distance from the open hand's centre (palm-frame `z = 0.11`) within which the hand can
/// reach the object's bounding sphere or the table (the quasi-static judge's 0.17 m plus a
/// margin), metres: the approach is simulated from the first sample this near.
pub const NEAR: f64 = 0.2;
/// How far ahead of a closed finger's most-closed proximal angle its motor aims, radians: the
/// finger presses with its grip torque there, and pushed open by this much it resists with
/// [`BACKDRIVE`] times that torque.
pub const HOLD_LEAD: f64 = 0.01;
/// Torque it takes to push a closed finger open, in units of the torque it closes with: the
/// SDH's geared drives are not free to backdrive (gear friction; an efficiency of about 1/2
/// doubles the torque needed from the output side). Without it the parallel preshape's thumb
/// (twice a finger's torque) and two fingers balance in every position, and a held object
/// drifts along the closing direction as it is lifted (a centred box moved 9 mm, 9 degrees).
pub const BACKDRIVE: f64 = 2.0;
/// Rise of the palm from the grasp after which the object is carried by the hand (its weight
/// moved from the table to the fingers, the lift's acceleration over): the in-hand motion
/// before it is the load transfer (`Measures::settle_shift`), after it the lift's, metres.
pub const CARRY_RISE: f64 = 0.02;
/// Relative speed of the object in the palm frame above which it is slipping, m/s.
pub const SLIP_SPEED: f64 = 0.01;
/// Relative turning rate above which it is slipping, rad/s (10 degrees per second).
pub const SLIP_RATE: f64 = 10.0 * core::f64::consts::PI / 180.0;
/// Period of the slip detector and of the measures, seconds.
pub const MEASURE_PERIOD: f64 = 0.01;
/// Mass of the palm body, kg: the root of the hand's multibody, so heavy that the object's
/// contacts do not move it within a step (its velocity is reset to the arm's every step).
pub const PALM_MASS: f64 = 1000.0;

/// One sample of the hand's motion on approach.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HandSample {
    /// Time, seconds (increasing).
    pub t: f64,
    /// Palm pose (`sdh_palm_link`) in the base frame.
    pub palm: Pose,
    /// Knuckle angle, radians.
    pub knuckle: f64,
    /// Finger opening, radians (proximal `-opening`, distal `+opening`).
    pub opening: f64,
}

/// One grasp to grade.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspTask {
    /// The object.
    pub object: ObjectSpec,
    /// The hand's motion with the fingers open, ending at the grasp pose (where the hand
    /// closes), at least one sample.
    pub approach: Vec<HandSample>,
    /// Preshape the hand closes with.
    pub preshape: Preshape,
    /// Palm pose at the top of the lift.
    pub lift: Pose,
    /// Grip force, newtons.
    pub force: f64,
}

/// Simulation settings; the defaults are the documented grading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GradeParams {
    /// Time step, seconds.
    pub dt: f64,
    /// Solver iterations (substeps) per step.
    pub solver_iterations: usize,
    /// Inner projected Gauss-Seidel iterations per substep (rapier's
    /// `num_internal_pgs_iterations`): with fewer than 2 the pads' friction does not converge
    /// and a held object slides; with 3 (sessions 9-11) the grades of the dev grasps were still
    /// biased towards slipping (76 firm and 28 failures of 120, against 84-86 firm and 21-24
    /// failures for 6 to 16 iterations, or for 1 ms steps: PHYSICS.md, "Convergence, session
    /// 12"); 8 is on that plateau for 20 % more time.
    #[serde(default = "default_pgs")]
    pub pgs_iterations: usize,
    /// Gravity, m/s^2.
    pub gravity: f64,
    /// Time the object settles on the table before the hand moves, seconds.
    pub settle: f64,
    /// Longest stretch of an unchanging hand on approach that is simulated (waits are cut
    /// to this), seconds.
    pub max_wait: f64,
    /// Finger closing speed, closure per second (the simulator's SDH: 1.25).
    pub closing_speed: f64,
    /// Time the closed hand keeps squeezing before the lift, seconds.
    pub squeeze: f64,
    /// Lift acceleration and deceleration, m/s^2.
    pub lift_acceleration: f64,
    /// Lift speed, m/s.
    pub lift_speed: f64,
    /// Hold after the lift, seconds.
    pub hold: f64,
    /// Shake amplitude (palm displacement), metres.
    pub shake_amplitude: f64,
    /// Shake frequency, Hz.
    pub shake_frequency: f64,
    /// Shake duration per axis (world x, then y), seconds.
    pub shake_duration: f64,
    /// Rest after the shake, seconds.
    pub rest: f64,
    /// Table friction coefficient.
    pub table_friction: f64,
    /// Natural frequency of the contact springs, Hz (rapier's default 30 Hz is tuned for
    /// piles of game objects; a hand squeezing light links needs stiffer contacts, or the pads
    /// sink millimetres into the object and wedge it out).
    pub contact_frequency: f64,
    /// Period of the returned trace, seconds (0: no trace).
    pub trace_period: f64,
}

fn default_pgs() -> usize {
    8
}

impl Default for GradeParams {
    fn default() -> Self {
        GradeParams {
            dt: 1.0 / 500.0,
            solver_iterations: 2,
            pgs_iterations: default_pgs(),
            gravity: 9.81,
            settle: 0.2,
            max_wait: 0.1,
            closing_speed: 1.25,
            squeeze: 0.3,
            lift_acceleration: 0.5,
            lift_speed: 0.1,
            hold: 0.5,
            shake_amplitude: 0.01,
            shake_frequency: 2.0,
            shake_duration: 1.0,
            rest: 0.3,
            table_friction: 0.5,
            contact_frequency: 300.0,
            trace_period: 0.02,
        }
    }
}

/// Simulation phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// The object settles.
    Settle,
    /// The open hand moves to the grasp pose.
    Approach,
    /// The fingers close and squeeze.
    Close,
    /// The palm rises.
    Lift,
    /// The palm holds still.
    Hold,
    /// The palm is shaken.
    Shake,
    /// The palm rests after the shake.
    Rest,
}

/// A push on approach: a hand link touching the object before the fingers close.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Push {
    /// Hand link (URDF name).
    pub link: String,
    /// Time of the first and last step in contact, seconds from the start of the approach.
    pub t: [f64; 2],
    /// How far the object's centre of mass moved meanwhile, metres.
    pub shift: f64,
    /// How far the object turned meanwhile, radians.
    pub turn: f64,
}

/// A slip: the object moving relative to the palm during the lift, hold, shake or rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Slip {
    /// Phase in which it started.
    pub phase: Phase,
    /// Start and end, seconds from the start of the approach.
    pub t: [f64; 2],
    /// Net motion of the centre of mass in the palm frame, metres.
    pub shift: f64,
    /// Net rotation in the palm frame, radians.
    pub turn: f64,
}

/// The object's state at one time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TracePoint {
    /// Seconds from the start of the approach (negative while settling).
    pub t: f64,
    /// Phase.
    pub phase: Phase,
    /// Object frame in the palm frame.
    pub in_palm: Pose,
    /// Height of the object's centre of mass, metres.
    pub com_z: f64,
    /// Height of the palm frame, metres.
    pub palm_z: f64,
}

/// The engine's grade of one grasp.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grade {
    /// Outcome.
    pub outcome: Outcome,
    /// Why.
    pub reason: String,
    /// What the outcome was decided from.
    pub measures: Measures,
    /// Hand links touching the object on approach.
    pub pushes: Vec<Push>,
    /// Slips in the hand after closing.
    pub slips: Vec<Slip>,
    /// Fingers touching the object when the lift starts.
    pub fingers_on_object: usize,
    /// Whether the palm touches the object when the lift starts.
    pub palm_on_object: bool,
    /// Finger closure (0..1 along the closing line, the largest of the three) when the lift
    /// starts.
    pub closure: f64,
    /// The object over time ([`GradeParams::trace_period`]).
    pub trace: Vec<TracePoint>,
    /// Simulated seconds (settle to rest).
    pub simulated: f64,
    /// Engine steps.
    pub steps: usize,
}

/// A grade as a physics dump records it (version 2, `executed[].grade`, read by
/// `scripts/validate_physics.py` and `examples/regrade.rs`): the outcome, the reason, the
/// measures, pushes and slips, and the seconds the grade took; no trace.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct DumpedGrade<'a> {
    /// Outcome.
    pub outcome: Outcome,
    /// Why.
    pub reason: &'a str,
    /// What the outcome was decided from.
    pub measures: &'a Measures,
    /// Hand links touching the object on approach.
    pub pushes: &'a [Push],
    /// Slips in the hand after closing.
    pub slips: &'a [Slip],
    /// Wall seconds of the grade.
    pub seconds: f64,
}

impl Grade {
    /// This grade as a physics dump records it, `seconds` its wall time.
    pub fn dumped(&self, seconds: f64) -> DumpedGrade<'_> {
        DumpedGrade {
            outcome: self.outcome,
            reason: &self.reason,
            measures: &self.measures,
            pushes: &self.pushes,
            slips: &self.slips,
            seconds,
        }
    }
}

fn rvec(v: DVec3) -> RVec {
    RVec::new(v.x as f32, v.y as f32, v.z as f32)
}
fn rpose(p: &Pose) -> RPose {
    let q = p.r;
    RPose::from_parts(
        rvec(p.t),
        RQuat::from_xyzw(q.x as f32, q.y as f32, q.z as f32, q.w as f32).normalize(),
    )
}
fn dpose(p: &RPose) -> Pose {
    let t = p.translation;
    let q = p.rotation;
    Pose::new(
        DQuat::from_xyzw(
            f64::from(q.x),
            f64::from(q.y),
            f64::from(q.z),
            f64::from(q.w),
        )
        .normalize(),
        DVec3::new(f64::from(t.x), f64::from(t.y), f64::from(t.z)),
    )
}
fn dvec(v: RVec) -> DVec3 {
    DVec3::new(f64::from(v.x), f64::from(v.y), f64::from(v.z))
}

const HAND: Group = Group::GROUP_1;
const OBJECT: Group = Group::GROUP_2;
const TABLE: Group = Group::GROUP_3;

fn groups(member: Group, filter: Group) -> InteractionGroups {
    InteractionGroups::new(member, filter, InteractionTestMode::And)
}

/// A finger joint's role.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Role {
    Knuckle,
    Proximal(usize),
    Distal(usize),
}

struct Scene {
    world: PhysicsWorld,
    palm: RigidBodyHandle,
    object: RigidBodyHandle,
    object_colliders: Vec<ColliderHandle>,
    /// Hand colliders and their link index (0 the palm, 1 + i for FINGER_LINKS[i]).
    hand_colliders: Vec<(ColliderHandle, usize)>,
    /// The finger joints: multibody joint, role, URDF name.
    joints: Vec<(MultibodyJointHandle, Role, String)>,
}

fn link_name(i: usize) -> &'static str {
    if i == 0 {
        protograsp::kinematics::sdh::PALM_LINK
    } else {
        FINGER_LINKS[i - 1]
    }
}

/// Motor settings for one joint: target, torque limit, stiffness, damping.
#[derive(Debug, Clone, Copy)]
struct Motor {
    target: f64,
    max: f64,
    stiffness: f64,
    damping: f64,
}

/// Rough link inertia about its joint for the damping, kg m^2.
fn inertia(role: Role) -> f64 {
    match role {
        Role::Knuckle => 2e-4,
        Role::Proximal(_) => 8e-4,
        Role::Distal(_) => 2e-4,
    }
}

fn motor(role: Role, target: f64, max: f64, saturate_at: f64) -> Motor {
    let stiffness = (max / saturate_at).max(1.0);
    Motor {
        target,
        max,
        stiffness,
        damping: 2.0 * (stiffness * inertia(role)).sqrt(),
    }
}

impl Scene {
    fn build(hand: &Hand, task: &GraspTask, p: &GradeParams) -> Result<Scene> {
        let mut world = PhysicsWorld::new();
        world.gravity = RVec::new(0.0, 0.0, -(p.gravity as f32));
        world.integration_parameters.dt = p.dt as f32;
        world.integration_parameters.num_solver_iterations = p.solver_iterations.max(1);
        world.integration_parameters.num_internal_pgs_iterations = p.pgs_iterations.max(1);
        world
            .integration_parameters
            .contact_softness
            .natural_frequency = p.contact_frequency as f32;
        world
            .integration_parameters
            .static_contact_softness
            .natural_frequency = 2.0 * p.contact_frequency as f32;
        // Table.
        let (table, _) = world.insert(
            RigidBodyBuilder::fixed().translation(RVec::new(0.0, 0.0, -0.05)),
            ColliderBuilder::cuboid(3.0, 3.0, 0.05)
                .friction(p.table_friction as f32)
                .friction_combine_rule(CoefficientCombineRule::Min)
                .collision_groups(groups(TABLE, HAND | OBJECT)),
        );
        let _ = table;
        // Object.
        let o = &task.object;
        let mut hulls = Vec::with_capacity(o.parts.len());
        let mut volume = 0.0f64;
        for (i, part) in o.parts.iter().enumerate() {
            let pts: Vec<RVec> = part.iter().map(|v| rvec(DVec3::from_array(*v))).collect();
            let c = ColliderBuilder::convex_hull(&pts).ok_or_else(|| {
                Error::param(format!(
                    "object part {i}: no convex hull (flat or degenerate)"
                ))
            })?;
            let built = c.clone().density(1.0).build();
            volume += f64::from(built.volume());
            hulls.push((c, built.mass_properties()));
        }
        if volume.is_nan() || volume <= 0.0 {
            return Err(Error::param("object parts enclose no volume"));
        }
        let density = o.mass / volume;
        let mut mp = MassProperties::default();
        for (_, m) in &hulls {
            mp += *m;
        }
        // Scale the unit-density properties to the object's mass.
        let scale = density as f32;
        let mut mprops = MassProperties::new(
            mp.local_com,
            mp.mass() * scale,
            mp.principal_inertia() * scale,
        );
        mprops.principal_inertia_local_frame = mp.principal_inertia_local_frame;
        if let Some(c) = o.com {
            mprops.local_com = rvec(DVec3::from_array(c));
        }
        let object = world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(rpose(&o.pose))
                .additional_mass_properties(mprops)
                .can_sleep(false),
        );
        let mut object_colliders = Vec::new();
        for (c, _) in hulls {
            let h = world.insert_collider(
                c.density(0.0)
                    .friction(o.friction as f32)
                    .friction_combine_rule(CoefficientCombineRule::Min)
                    .restitution(0.0)
                    .collision_groups(groups(OBJECT, HAND | TABLE)),
                Some(object),
            );
            object_colliders.push(h);
        }
        // Hand at the first approach sample.
        let first = task.approach[0];
        let palm_pose = first.palm;
        let flex = [(-first.opening, first.opening); 3];
        let link_poses = hand.link_poses(first.knuckle, flex)?;
        let pad = |b: ColliderBuilder| {
            b.friction(1e3)
                .friction_combine_rule(CoefficientCombineRule::Min)
                .restitution(0.0)
                .collision_groups(groups(HAND, OBJECT | TABLE))
                .active_collision_types(ActiveCollisionTypes::all())
        };
        let hull = |pts: &[[f64; 3]], what: &str| -> Result<ColliderBuilder> {
            let v: Vec<RVec> = pts.iter().map(|x| rvec(DVec3::from_array(*x))).collect();
            ColliderBuilder::convex_hull(&v)
                .ok_or_else(|| Error::param(format!("{what}: no convex hull")))
        };
        // The multibody's root; its centre of mass at the palm frame's origin, so the root's
        // linear velocity is the frame's.
        let palm = world.insert_body(
            RigidBodyBuilder::dynamic()
                .pose(rpose(&palm_pose))
                .gravity_scale(0.0)
                .additional_mass_properties(MassProperties::new(
                    RVec::ZERO,
                    PALM_MASS as f32,
                    RVec::splat((PALM_MASS * 0.01) as f32),
                ))
                .can_sleep(false),
        );
        let mut hand_colliders = Vec::new();
        let c = world.insert_collider(pad(hull(&hand.palm_hull, "palm")?.density(0.0)), Some(palm));
        hand_colliders.push((c, 0));
        // Each link's body and its frame in that body.
        let mut body_of: Vec<(RigidBodyHandle, Pose)> = Vec::with_capacity(hand.links.len());
        let mut joints = Vec::new();
        for (i, l) in hand.links.iter().enumerate() {
            let (parent_body, parent_off) = match l.parent {
                None => (palm, Pose::IDENTITY),
                Some(k) => body_of[k],
            };
            let shape = hull(&l.hull, l.name)?;
            match &l.joint {
                LinkJoint::Fixed => {
                    let off = parent_off.mul_pose(&l.origin);
                    let c = world.insert_collider(
                        pad(shape.density(0.0)).position(rpose(&off)),
                        Some(parent_body),
                    );
                    hand_colliders.push((c, i + 1));
                    body_of.push((parent_body, off));
                }
                LinkJoint::Revolute { name, axis } => {
                    let world_pose = palm_pose.mul_pose(&link_poses[i]);
                    let b = world.insert_body(
                        RigidBodyBuilder::dynamic()
                            .pose(rpose(&world_pose))
                            .gravity_scale(0.0)
                            .can_sleep(false),
                    );
                    // Density for the link's mass.
                    let vol = f64::from(shape.clone().density(1.0).build().volume()).max(1e-9);
                    let c =
                        world.insert_collider(pad(shape.density((l.mass / vol) as f32)), Some(b));
                    hand_colliders.push((c, i + 1));
                    // The joint's X axis is the URDF axis: frames rotated by the arc X -> axis.
                    let ra = Pose::new(
                        DQuat::from_rotation_arc(DVec3::X, DVec3::from_array(*axis).normalize()),
                        DVec3::ZERO,
                    );
                    let f1 = parent_off.mul_pose(&l.origin).mul_pose(&ra);
                    let role = match i % 3 {
                        0 => Role::Knuckle,
                        1 => Role::Proximal(i / 3),
                        _ => Role::Distal(i / 3),
                    };
                    let mut j = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
                        .local_frame1(rpose(&f1))
                        .local_frame2(rpose(&ra))
                        .contacts_enabled(false)
                        .build();
                    j.set_motor_model(JointAxis::AngX, MotorModel::ForceBased);
                    if let Role::Proximal(_) = role {
                        // An empty finger stops at the end of the closing line.
                        j.set_limits(
                            JointAxis::AngX,
                            [-(MAX_OPENING as f32) - 0.2, CLOSED_PROXIMAL as f32],
                        );
                    }
                    let h = world
                        .insert_multibody_joint(parent_body, b, j)
                        .ok_or_else(|| {
                            Error::new(
                                protograsp::ErrorKind::Mismatch,
                                format!("SDH joint '{name}' does not extend the hand's tree"),
                            )
                        })?;
                    joints.push((h, role, name.clone()));
                    body_of.push((b, Pose::IDENTITY));
                }
            }
        }
        Ok(Scene {
            world,
            palm,
            object,
            object_colliders,
            hand_colliders,
            joints,
        })
    }

    fn set_motor(&mut self, k: usize, m: Motor) {
        let h = self.joints[k].0;
        if let Some(link) = self
            .world
            .multibody_joints
            .get_mut(h)
            .and_then(|(mb, id)| mb.link_mut(id))
        {
            let d = &mut link.joint.data;
            d.set_motor_position(
                JointAxis::AngX,
                m.target as f32,
                m.stiffness as f32,
                m.damping as f32,
            );
            d.set_motor_max_force(JointAxis::AngX, m.max as f32);
        }
    }

    /// Current angle of joint `k`: its reduced coordinate (the rotation about the joint's
    /// X axis, the only free one).
    fn angle(&self, k: usize) -> f64 {
        self.world
            .multibody_joints
            .get(self.joints[k].0)
            .and_then(|(mb, id)| mb.link(id))
            .map_or(0.0, |l| f64::from(l.joint.coords()[3]))
    }

    fn palm_pose(&self) -> Pose {
        self.world
            .bodies
            .get(self.palm)
            .map_or(Pose::IDENTITY, |b| dpose(b.position()))
    }
    fn object_pose(&self) -> Pose {
        self.world
            .bodies
            .get(self.object)
            .map_or(Pose::IDENTITY, |b| dpose(b.position()))
    }
    /// The object's linear and angular velocity, world frame.
    fn object_velocity(&self) -> (DVec3, DVec3) {
        self.world
            .bodies
            .get(self.object)
            .map_or((DVec3::ZERO, DVec3::ZERO), |b| {
                (dvec(b.linvel()), dvec(b.angvel()))
            })
    }
    /// The object's centre of mass in its own frame.
    fn object_local_com(&self) -> DVec3 {
        self.world.bodies.get(self.object).map_or(DVec3::ZERO, |b| {
            dvec(b.mass_properties().local_mprops.local_com)
        })
    }
    fn object_com(&self) -> DVec3 {
        self.world
            .bodies
            .get(self.object)
            .map_or(DVec3::ZERO, |b| dvec(b.center_of_mass()))
    }
    /// Set the palm's velocity so that it reaches `p` at the end of the step: the root's
    /// six generalized velocities (linear, then angular, in the world frame).
    fn drive_palm(&mut self, p: &Pose) {
        let cur = self.palm_pose();
        let dt = f64::from(self.world.integration_parameters.dt);
        let v = (p.t - cur.t) / dt;
        let w = (p.r * cur.r.inverse()).to_scaled_axis() / dt;
        let Some(h) = self.joints.first().map(|j| j.0) else {
            return;
        };
        if let Some((mb, _)) = self.world.multibody_joints.get_mut(h) {
            let mut g = mb.generalized_velocity_mut();
            if g.len() >= 6 {
                for k in 0..3 {
                    g[k] = v[k] as f32;
                    g[3 + k] = w[k] as f32;
                }
            }
        }
    }

    /// Hand links (0 palm, 1 + i finger link i) touching the object now.
    fn touching(&self) -> Vec<usize> {
        let mut out = Vec::new();
        for oc in &self.object_colliders {
            for pair in self.world.narrow_phase.contact_pairs_with(*oc) {
                if !pair.has_any_active_contact() {
                    continue;
                }
                let other = if pair.collider1 == *oc {
                    pair.collider2
                } else {
                    pair.collider1
                };
                if let Some((_, l)) = self.hand_colliders.iter().find(|(c, _)| *c == other) {
                    if !out.contains(l) {
                        out.push(*l);
                    }
                }
            }
        }
        out.sort_unstable();
        out
    }

    /// Deepest any hand collider reaches below the table top, metres (0 when above).
    fn table_depth(&self) -> f64 {
        let mut lo = f64::INFINITY;
        for (c, _) in &self.hand_colliders {
            if let Some(c) = self.world.colliders.get(*c) {
                lo = lo.min(f64::from(c.compute_aabb().mins.z));
            }
        }
        (-lo).max(0.0)
    }
}

/// Interpolated hand sample at time `t` on a (time-sorted) approach.
fn sample_at(s: &[HandSample], t: f64) -> HandSample {
    let Some(last) = s.last() else {
        return HandSample {
            t,
            palm: Pose::IDENTITY,
            knuckle: 0.0,
            opening: 0.0,
        };
    };
    if t >= last.t {
        return *last;
    }
    if t <= s[0].t {
        return s[0];
    }
    let k = s.partition_point(|x| x.t <= t).clamp(1, s.len() - 1);
    let (a, b) = (s[k - 1], s[k]);
    let u = if b.t > a.t {
        (t - a.t) / (b.t - a.t)
    } else {
        1.0
    };
    HandSample {
        t,
        palm: Pose::new(a.palm.r.slerp(b.palm.r, u), a.palm.t.lerp(b.palm.t, u)),
        knuckle: a.knuckle + u * (b.knuckle - a.knuckle),
        opening: a.opening + u * (b.opening - a.opening),
    }
}

/// The approach from the first sample near the object or the table, with waits cut to
/// `max_wait` and times starting at 0.
fn trim_approach(s: &[HandSample], o: &ObjectSpec, max_wait: f64) -> Vec<HandSample> {
    let centre = o.pose.transform_point(DVec3::ZERO);
    let radius = o
        .parts
        .iter()
        .flatten()
        .map(|v| DVec3::from_array(*v).length())
        .fold(0.0, f64::max);
    let near = |x: &HandSample| {
        let c = x.palm.transform_point(DVec3::new(0.0, 0.0, 0.11));
        (c - centre).length() <= radius + NEAR || c.z <= NEAR
    };
    let start = s.iter().position(near).unwrap_or(s.len() - 1);
    let mut out: Vec<HandSample> = Vec::with_capacity(s.len() - start);
    let mut t = 0.0;
    for (k, x) in s[start..].iter().enumerate() {
        if k > 0 {
            let prev = &s[start + k - 1];
            let mut dt = (x.t - prev.t).max(0.0);
            let still =
                prev.palm == x.palm && prev.knuckle == x.knuckle && prev.opening == x.opening;
            if still {
                dt = dt.min(max_wait);
            }
            t += dt;
        }
        out.push(HandSample { t, ..*x });
    }
    out
}

fn check(task: &GraspTask, p: &GradeParams) -> Result<()> {
    task.object.validate()?;
    if task.approach.is_empty() {
        return Err(Error::param("grasp task: the approach has no sample"));
    }
    for (i, s) in task.approach.iter().enumerate() {
        if !(s.t.is_finite() && s.palm.is_finite() && s.knuckle.is_finite()) {
            return Err(Error::param(format!("approach sample {i} is not finite")));
        }
        protograsp::kinematics::sdh::check_opening(s.opening)
            .map_err(|e| e.context(format!("approach sample {i}")))?;
        if i > 0 && s.t < task.approach[i - 1].t {
            return Err(Error::param(format!(
                "approach sample {i}: time goes backward"
            )));
        }
    }
    if !task.lift.is_finite() {
        return Err(Error::param("grasp task: lift pose is not finite"));
    }
    if !(task.force.is_finite() && task.force > 0.0) {
        return Err(Error::param(format!(
            "grip force must be > 0 N, got {}",
            task.force
        )));
    }
    let pos = [
        p.dt,
        p.contact_frequency,
        p.closing_speed,
        p.lift_acceleration,
        p.lift_speed,
        p.gravity,
    ];
    if pos.iter().any(|x| !(x.is_finite() && *x > 0.0))
        || [
            p.settle,
            p.max_wait,
            p.squeeze,
            p.hold,
            p.shake_amplitude,
            p.shake_frequency,
            p.shake_duration,
            p.rest,
            p.table_friction,
            p.trace_period,
        ]
        .iter()
        .any(|x| !(x.is_finite() && *x >= 0.0))
    {
        return Err(Error::param(
            "grade parameters must be finite, times and rates positive",
        ));
    }
    if p.dt > 0.01 {
        return Err(Error::param(format!(
            "time step {} s is too coarse (at most 0.01 s)",
            p.dt
        )));
    }
    Ok(())
}

/// Distance along a trapezoidal profile (acceleration `a`, top speed `v`, length `d`) at
/// time `t`, and its duration.
fn trapezoid(d: f64, a: f64, v: f64, t: f64) -> (f64, f64) {
    if d <= 0.0 {
        return (0.0, 0.0);
    }
    let ta = v / a;
    if a * ta * ta >= d {
        // Triangular: never reaches v.
        let th = (d / a).sqrt();
        let s = if t < th {
            0.5 * a * t * t
        } else if t < 2.0 * th {
            let u = 2.0 * th - t;
            d - 0.5 * a * u * u
        } else {
            d
        };
        return (s, 2.0 * th);
    }
    let tc = (d - a * ta * ta) / v;
    let total = 2.0 * ta + tc;
    let s = if t < ta {
        0.5 * a * t * t
    } else if t < ta + tc {
        0.5 * a * ta * ta + v * (t - ta)
    } else if t < total {
        let u = total - t;
        d - 0.5 * a * u * u
    } else {
        d
    };
    (s, total)
}

/// Relative measures of the object in the palm frame.
#[derive(Debug, Clone, Copy)]
struct InPalm {
    com: DVec3,
    rot: DQuat,
}

fn in_palm(sc: &Scene) -> InPalm {
    let palm = sc.palm_pose();
    let inv = palm.inverse();
    InPalm {
        com: inv.transform_point(sc.object_com()),
        rot: inv.mul_pose(&sc.object_pose()).r,
    }
}

fn angle_between(a: DQuat, b: DQuat) -> f64 {
    let d = a.dot(b).abs().min(1.0);
    // libm, not the platform's: the same last bit natively and in wasm.
    2.0 * libm::acos(d)
}

/// Below this speed of every point of the object (metres per second) for [`REST_HOLD`]
/// seconds, the object is at rest ([`rest_pose`]).
pub const REST_SPEED: f64 = 0.002;
/// How long the object must stay below [`REST_SPEED`], seconds.
pub const REST_HOLD: f64 = 0.2;

/// Where `object` comes to rest on the table by itself, simulated with `params` (the
/// grading's engine, the hand far above): its pose once every point of it has moved slower
/// than [`REST_SPEED`] for [`REST_HOLD`] s, or after `max_seconds`. Also returns the simulated
/// time. A scene generator places the object on a face of the visual mesh's hull; on its
/// convex collision parts that pose may rock, roll or walk. The `rest` example measures that
/// with it; the grading does not start from this pose (tried: the walk does not end, so it
/// only moves the start; PHYSICS.md, "The objects that walk on the table by themselves").
pub fn rest_pose(
    hand: &Hand,
    object: &ObjectSpec,
    params: &GradeParams,
    max_seconds: f64,
) -> Result<(Pose, f64)> {
    object.validate()?;
    if !(max_seconds.is_finite() && max_seconds >= 0.0) {
        return Err(Error::param(format!(
            "rest: the time limit must be finite and >= 0 s, got {max_seconds}"
        )));
    }
    // The hand 2 m above the object, pointing down: out of reach of it.
    let up = object.pose.t + DVec3::new(0.0, 0.0, 2.0);
    let palm = Pose::new(DQuat::from_rotation_x(core::f64::consts::PI), up);
    let task = GraspTask {
        object: object.clone(),
        approach: std::vec![HandSample {
            t: 0.0,
            palm,
            knuckle: 0.0,
            opening: protograsp::kinematics::sdh::DEFAULT_OPENING,
        }],
        preshape: Preshape::Cylindric,
        lift: palm,
        force: 1.0,
    };
    check(&task, params)?;
    let mut sc = Scene::build(hand, &task, params)?;
    // A point of the object at most this far from its centre of mass moves at most
    // |v| + |w| r.
    let r = object
        .parts
        .iter()
        .flatten()
        .map(|v| (DVec3::from_array(*v) - sc.object_local_com()).length())
        .fold(0.0, f64::max);
    let (mut t, mut still) = (0.0, 0.0);
    while t < max_seconds {
        sc.drive_palm(&palm);
        sc.world.step();
        t += params.dt;
        let (v, w) = sc.object_velocity();
        if v.length() + w.length() * r < REST_SPEED {
            still += params.dt;
            if still >= REST_HOLD {
                break;
            }
        } else {
            still = 0.0;
        }
    }
    Ok((sc.object_pose(), t))
}

/// Grade one grasp by simulating it (crate docs). Errors name what is wrong with the task.
pub fn grade(hand: &Hand, task: &GraspTask, params: &GradeParams) -> Result<Grade> {
    check(task, params)?;
    let p = params;
    let approach = trim_approach(&task.approach, &task.object, p.max_wait);
    let mut sc = Scene::build(hand, task, p)?;
    let dt = p.dt;
    let grasp = *approach.last().unwrap_or(&task.approach[0]);
    let closed_distal = task.preshape.closed_distal();
    let tau_p = (task.force * PROXIMAL_LEVER).min(hand_effort(hand, Role::Proximal(0), &sc));
    let tau_d = (task.force * DISTAL_LEVER).min(hand_effort(hand, Role::Distal(0), &sc));
    let efforts: Vec<f64> = sc.joints.iter().map(|(_, _, n)| hand.effort(n)).collect();
    // Most-closed proximal angle of each finger since the end of the closing ramp.
    let mut ratchet = [f64::NEG_INFINITY; 3];
    // Distal angle of each finger at the end of the closing ramp.
    let mut distal_hold: [Option<f64>; 3] = [None; 3];

    let mut t = -p.settle;
    let mut steps = 0usize;
    let mut trace = Vec::new();
    let mut next_trace = t;
    let mut next_measure = 0.0;
    let mut m = Measures::default();
    let mut pushes: Vec<Push> = Vec::new();
    let mut open_push: Vec<(usize, f64, DVec3, DQuat)> = Vec::new();
    let mut slips = Vec::new();
    let mut slip: Option<(Phase, f64, InPalm)> = None;
    let mut prev_rel: Option<InPalm> = None;
    // In-palm pose at the end of the squeeze, and once the object is carried (CARRY_RISE).
    let mut ref_rel: Option<InPalm> = None;
    let mut carry_rel: Option<InPalm> = None;
    let mut obj0: Option<(DVec3, DQuat)> = None;
    let mut grasp_palm_z = grasp.palm.t.z;
    let mut grasp_obj_z = 0.0;
    let mut fingers_on_object = 0;
    let mut palm_on_object = false;
    let mut closure = 0.0;

    let close_time = 1.0 / p.closing_speed + p.squeeze;
    let lift_d = (task.lift.t - grasp.palm.t).length();
    let (_, lift_time) = trapezoid(lift_d, p.lift_acceleration, p.lift_speed, 0.0);
    let t_close = grasp.t;
    let t_lift = t_close + close_time;
    let t_hold = t_lift + lift_time;
    let t_shake = t_hold + p.hold;
    let t_rest = t_shake + 2.0 * p.shake_duration;
    let t_end = t_rest + p.rest;

    while t < t_end - 1e-9 {
        let phase = if t < 0.0 {
            Phase::Settle
        } else if t < t_close {
            Phase::Approach
        } else if t < t_lift {
            Phase::Close
        } else if t < t_hold {
            Phase::Lift
        } else if t < t_shake {
            Phase::Hold
        } else if t < t_rest {
            Phase::Shake
        } else {
            Phase::Rest
        };
        let tn = t + dt;
        // Palm target at the end of this step.
        let hs = sample_at(&approach, tn.max(0.0));
        let palm_target = match phase {
            Phase::Settle | Phase::Approach | Phase::Close => hs.palm,
            _ => {
                let (s, _) = trapezoid(
                    lift_d,
                    p.lift_acceleration,
                    p.lift_speed,
                    (tn - t_lift).max(0.0),
                );
                let u = if lift_d > 0.0 { s / lift_d } else { 1.0 };
                let mut pose = Pose::new(
                    grasp.palm.r.slerp(task.lift.r, u),
                    grasp.palm.t.lerp(task.lift.t, u),
                );
                if tn >= t_shake && tn < t_rest && p.shake_duration > 0.0 {
                    let tau = tn - t_shake;
                    let (axis, tt) = if tau < p.shake_duration {
                        (DVec3::X, tau)
                    } else {
                        (DVec3::Y, tau - p.shake_duration)
                    };
                    // libm: the same shake natively and in wasm.
                    let env = libm::sin(core::f64::consts::PI * tt / p.shake_duration).powi(2);
                    let off = p.shake_amplitude
                        * env
                        * libm::sin(core::f64::consts::TAU * p.shake_frequency * tt);
                    pose.t += axis * off;
                }
                pose
            }
        };
        sc.drive_palm(&palm_target);
        // Finger motors.
        let (knuckle, opening) = match phase {
            Phase::Settle | Phase::Approach => (hs.knuckle, hs.opening),
            _ => (grasp.knuckle, grasp.opening),
        };
        let closing = !matches!(phase, Phase::Settle | Phase::Approach);
        let s_ramp = ((tn - t_close) * p.closing_speed).clamp(0.0, 1.0);
        let mut prox_angle = [0.0; 3];
        let mut dist_angle = [0.0; 3];
        for (k, (_, role, _)) in sc.joints.iter().enumerate() {
            match role {
                Role::Proximal(f) => prox_angle[*f] = sc.angle(k),
                Role::Distal(f) => dist_angle[*f] = sc.angle(k),
                Role::Knuckle => {}
            }
        }
        for (k, &effort) in efforts.iter().enumerate() {
            let (_, role, name) = sc.joints[k].clone();
            let mo = match role {
                Role::Knuckle => motor(role, hand.knuckle_value(&name, knuckle), effort, 0.05),
                Role::Proximal(_) if !closing => motor(role, -opening, effort, 0.05),
                Role::Distal(_) if !closing => motor(role, opening, effort, 0.05),
                Role::Proximal(f) if s_ramp >= 1.0 => {
                    // Closed: pressing at the grip torque, following a surface that recedes
                    // (the most-closed angle reached is the reference), and yielding to a
                    // push only at BACKDRIVE times that torque (the drive train's friction).
                    let lim = tau_p * balance(task.preshape, role);
                    let q_r = ratchet[f].max(prox_angle[f]);
                    ratchet[f] = q_r;
                    motor(
                        role,
                        q_r + HOLD_LEAD,
                        BACKDRIVE * lim,
                        BACKDRIVE * HOLD_LEAD,
                    )
                }
                Role::Proximal(_) => {
                    // Along the closing line at the closing speed, torque limited: a finger
                    // that touches the object stalls and presses at its limit.
                    let target = closing_flexion(task.preshape, opening, s_ramp).0;
                    motor(role, target, tau_p * balance(task.preshape, role), 0.05)
                }
                Role::Distal(f) if s_ramp >= 1.0 => {
                    // Closed: the distal joint stays where the closing left it, yielding to a
                    // push only at BACKDRIVE times its torque. (Left to follow the proximal's
                    // progress, the two joints walked the pads down the sides of a held box,
                    // 1 cm during a lift, the object carried along.)
                    let lim = tau_d * balance(task.preshape, role);
                    let q = *distal_hold[f].get_or_insert(dist_angle[f]);
                    motor(role, q, BACKDRIVE * lim, BACKDRIVE * HOLD_LEAD)
                }
                Role::Distal(f) => {
                    // The finger's own progress on the closing line.
                    let span = CLOSED_PROXIMAL + opening;
                    let s_f = if span > 1e-6 {
                        ((prox_angle[f] + opening) / span).clamp(0.0, 1.0)
                    } else {
                        s_ramp
                    };
                    let target = opening + s_f * (closed_distal - opening);
                    motor(role, target, tau_d * balance(task.preshape, role), 0.05)
                }
            };
            sc.set_motor(k, mo);
        }
        sc.world.step();
        steps += 1;
        t = tn;

        // Measures.
        if phase == Phase::Settle && tn >= -1e-9 || (obj0.is_none() && tn >= 0.0) {
            obj0 = Some((sc.object_com(), sc.object_pose().r));
        }
        if phase == Phase::Approach {
            if let Some((c0, r0)) = obj0 {
                let c = sc.object_com();
                let r = sc.object_pose().r;
                m.approach_shift = m.approach_shift.max((c - c0).length());
                // Tilt: how far the object's up axis turned.
                let up0 = r0 * DVec3::Z;
                let up = r * DVec3::Z;
                m.approach_tilt = m
                    .approach_tilt
                    .max(libm::acos(up0.dot(up).clamp(-1.0, 1.0)));
                m.table_depth = m.table_depth.max(sc.table_depth());
                let now = sc.touching();
                // Close the pushes of links no longer touching, open new ones.
                let mut k = 0;
                while k < open_push.len() {
                    let (l, ts, pc, pr) = open_push[k];
                    if !now.contains(&l) {
                        pushes.push(Push {
                            link: link_name(l).to_string(),
                            t: [ts, tn],
                            shift: (c - pc).length(),
                            turn: angle_between(pr, r),
                        });
                        open_push.swap_remove(k);
                    } else {
                        k += 1;
                    }
                }
                for l in now {
                    if !open_push.iter().any(|x| x.0 == l) {
                        open_push.push((l, tn, c, r));
                    }
                }
            }
        }
        if phase == Phase::Close && tn + dt >= t_lift {
            // End of the squeeze: the pushes end, the hold is referenced here.
            let c = sc.object_com();
            let r = sc.object_pose().r;
            for (l, ts, pc, pr) in open_push.drain(..) {
                pushes.push(Push {
                    link: link_name(l).to_string(),
                    t: [ts, t_close],
                    shift: (c - pc).length(),
                    turn: angle_between(pr, r),
                });
            }
            let touch = sc.touching();
            palm_on_object = touch.contains(&0);
            fingers_on_object = (0..3)
                .filter(|f| {
                    touch
                        .iter()
                        .any(|l| *l >= 1 && (l - 1) / 3 == *f && (l - 1) % 3 != 0)
                })
                .count();
            closure = prox_angle
                .iter()
                .map(|q| {
                    if opening > 1e-6 {
                        ((q + opening) / opening).clamp(0.0, 1.0)
                    } else {
                        1.0
                    }
                })
                .fold(0.0, f64::max);
            ref_rel = Some(in_palm(&sc));
            prev_rel = ref_rel;
            grasp_palm_z = sc.palm_pose().t.z;
            grasp_obj_z = c.z;
            next_measure = tn + MEASURE_PERIOD;
        }
        if let (Some(r0), true) = (
            ref_rel,
            matches!(
                phase,
                Phase::Lift | Phase::Hold | Phase::Shake | Phase::Rest
            ),
        ) {
            if tn + 1e-9 >= next_measure {
                next_measure += MEASURE_PERIOD;
                let rel = in_palm(&sc);
                let carried = sc.palm_pose().t.z - grasp_palm_z >= CARRY_RISE
                    || !matches!(phase, Phase::Lift);
                if carried && carry_rel.is_none() {
                    carry_rel = Some(rel);
                }
                match (phase, carry_rel) {
                    (_, None) => {
                        m.settle_shift = m.settle_shift.max((rel.com - r0.com).length());
                        m.settle_turn = m.settle_turn.max(angle_between(rel.rot, r0.rot));
                    }
                    (Phase::Lift | Phase::Hold, Some(c)) => {
                        m.lift_shift = m.lift_shift.max((rel.com - c.com).length());
                        m.lift_turn = m.lift_turn.max(angle_between(rel.rot, c.rot));
                    }
                    (_, Some(c)) => {
                        m.shake_shift = m.shake_shift.max((rel.com - c.com).length());
                        m.shake_turn = m.shake_turn.max(angle_between(rel.rot, c.rot));
                    }
                }
                if let Some(pr) = prev_rel {
                    let v = (rel.com - pr.com).length() / MEASURE_PERIOD;
                    let w = angle_between(rel.rot, pr.rot) / MEASURE_PERIOD;
                    let moving = v > SLIP_SPEED || w > SLIP_RATE;
                    match (&slip, moving) {
                        (None, true) => slip = Some((phase, tn - MEASURE_PERIOD, pr)),
                        (Some((ph, ts, s0)), false) => {
                            slips.push(Slip {
                                phase: *ph,
                                t: [*ts, tn],
                                shift: (rel.com - s0.com).length(),
                                turn: angle_between(rel.rot, s0.rot),
                            });
                            slip = None;
                        }
                        _ => {}
                    }
                }
                prev_rel = Some(rel);
                if phase == Phase::Hold && tn + MEASURE_PERIOD >= t_shake {
                    m.palm_rise = sc.palm_pose().t.z - grasp_palm_z;
                    m.object_rise = sc.object_com().z - grasp_obj_z;
                }
            }
        }
        if p.trace_period > 0.0 && tn + 1e-9 >= next_trace {
            next_trace += p.trace_period;
            let palm = sc.palm_pose();
            trace.push(TracePoint {
                t: tn,
                phase,
                in_palm: palm.inverse().mul_pose(&sc.object_pose()),
                com_z: sc.object_com().z,
                palm_z: palm.t.z,
            });
        }
    }
    if let Some((ph, ts, s0)) = slip {
        let rel = in_palm(&sc);
        slips.push(Slip {
            phase: ph,
            t: [ts, t],
            shift: (rel.com - s0.com).length(),
            turn: angle_between(rel.rot, s0.rot),
        });
    }
    if p.hold <= 0.0 {
        m.palm_rise = sc.palm_pose().t.z - grasp_palm_z;
        m.object_rise = sc.object_com().z - grasp_obj_z;
    }
    if let Some(r0) = carry_rel.or(ref_rel) {
        let rel = in_palm(&sc);
        m.final_shift = (rel.com - r0.com).length();
    }
    m.final_rise = sc.object_com().z - grasp_obj_z;
    m.final_palm_rise = sc.palm_pose().t.z - grasp_palm_z;
    let (outcome, reason) = classify(&m);
    Ok(Grade {
        outcome,
        reason,
        measures: m,
        pushes,
        slips,
        fingers_on_object,
        palm_on_object,
        closure,
        trace,
        simulated: t + p.settle,
        steps,
    })
}

/// Torque multiplier of a finger so the preshape's forces balance: in the parallel preshape
/// the thumb opposes the two fingers and presses with their sum (twice the grip force);
/// in the cylindric preshape the three fingers stand 120 degrees apart and press alike.
fn balance(preshape: Preshape, role: Role) -> f64 {
    match role {
        Role::Proximal(k) | Role::Distal(k) => protograsp::kinematics::sdh::grip_share(preshape, k),
        _ => 1.0,
    }
}

fn hand_effort(hand: &Hand, role: Role, sc: &Scene) -> f64 {
    sc.joints
        .iter()
        .find(|(_, r, _)| std::mem::discriminant(r) == std::mem::discriminant(&role))
        .map_or(0.0, |(_, _, n)| hand.effort(n))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 6 x 4 x 2 cm box on its large face is at rest where it was put; the same box stood
    /// on one edge, turned 30 degrees off its face, falls onto that face (closed form: its
    /// centre at half its 2 cm height, its faces square to the table).
    #[test]
    fn a_box_rests_on_a_face_and_falls_onto_one_from_an_edge() {
        let hand = Hand::sdh().unwrap();
        let half = DVec3::new(0.03, 0.02, 0.01);
        let parts = vec![(0..8)
            .map(|k| {
                let s = |b: usize, h: f64| if k & b == 0 { -h } else { h };
                [s(1, half.x), s(2, half.y), s(4, half.z)]
            })
            .collect()];
        let spec = |pose| ObjectSpec {
            parts: parts.clone(),
            pose,
            mass: 0.2,
            friction: 0.5,
            com: None,
        };
        let p = GradeParams::default();
        let flat = Pose::new(DQuat::IDENTITY, DVec3::new(0.5, 0.0, half.z));
        let (rest, t) = rest_pose(&hand, &spec(flat), &p, 3.0).unwrap();
        assert!((rest.t - flat.t).length() < 1e-3, "{rest:?}");
        assert!(t < 1.0, "not at rest after {t} s");
        // On the edge y = -2 cm, z = -1 cm (box frame), 30 degrees about x: that edge on the
        // table, the centre above it.
        let r = DQuat::from_rotation_x(30f64.to_radians());
        let edge = r * DVec3::new(0.0, -half.y, -half.z);
        let tipped = Pose::new(r, DVec3::new(0.5, 0.0, -edge.z));
        let (rest, t) = rest_pose(&hand, &spec(tipped), &p, 3.0).unwrap();
        assert!((rest.t.z - half.z).abs() < 1e-3, "{rest:?} after {t} s");
        let up = rest.r * DVec3::Z;
        assert!(up.z.abs() > 0.999, "not on a large face: up {up:?}");
        assert!(t < 3.0, "not at rest after {t} s");
        assert!(rest_pose(&hand, &spec(flat), &p, f64::NAN).is_err());
    }

    /// The palm (the multibody's root, driven by velocity) follows a wrist motion that turns
    /// and translates, to float precision and without drift, with the fingers riding along.
    #[test]
    fn the_palm_follows_a_turning_wrist() {
        let hand = Hand::sdh().unwrap();
        let p0 = Pose::new(
            DQuat::from_rotation_x(core::f64::consts::PI),
            DVec3::new(0.6, 0.0, 0.5),
        );
        let turn = DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 1.2);
        let p1 = Pose::new(turn * p0.r, p0.t + DVec3::new(-0.1, 0.2, 0.05));
        let far = ObjectSpec {
            parts: vec![(0..8)
                .map(|k| {
                    let s = |b: usize| if k & b == 0 { -0.02 } else { 0.02 };
                    [s(1) - 0.5, s(2), s(4) + 0.02]
                })
                .collect()],
            pose: Pose::IDENTITY,
            mass: 0.2,
            friction: 0.5,
            com: None,
        };
        let task = GraspTask {
            object: far,
            approach: vec![HandSample {
                t: 0.0,
                palm: p0,
                knuckle: 0.0,
                opening: 0.5,
            }],
            preshape: Preshape::Parallel,
            lift: p1,
            force: 10.0,
        };
        let p = GradeParams::default();
        let mut sc = Scene::build(&hand, &task, &p).unwrap();
        let link0 = hand.link_poses(0.0, [(-0.5, 0.5); 3]).unwrap()[1];
        let n = 500;
        for k in 1..=n {
            let u = k as f64 / n as f64;
            let target = Pose::new(p0.r.slerp(p1.r, u), p0.t.lerp(p1.t, u));
            sc.drive_palm(&target);
            sc.world.step();
            let got = sc.palm_pose();
            assert!(
                (got.t - target.t).length() < 1e-5,
                "{k}: {got:?} {target:?}"
            );
            assert!(angle_between(got.r, target.r) < 1e-4, "{k}");
        }
        // A finger link stays where its joints put it relative to the palm.
        let b = sc.world.multibody_joints.get(sc.joints[1].0).unwrap();
        let rb = b.0.link(b.1).unwrap().rigid_body_handle();
        let rel = sc
            .palm_pose()
            .inverse()
            .mul_pose(&dpose(sc.world.bodies.get(rb).unwrap().position()));
        assert!((rel.t - link0.t).length() < 2e-3, "{rel:?} {link0:?}");
    }
}
