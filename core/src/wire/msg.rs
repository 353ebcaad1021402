//! The messages of protocol versions 1 and 2 (2 adds [`Request::SetPreshapeOpening`]).
//!
//! Every message is a plain `Copy` value with fixed-size fields (no strings, no vectors), so it
//! encodes and decodes with postcard without a heap. Enums are encoded by variant index:
//! **append new variants at the end only**, and bump [`PROTOCOL_VERSION`] for any other change.
//! [`Request::Hello`] (variant 0) and [`Hello`] are frozen forever, so any version of either side
//! can negotiate with any other.

use serde::{Deserialize, Serialize};

/// The newest protocol version this build speaks.
pub const PROTOCOL_VERSION: u8 = 2;
/// The oldest protocol version this build speaks.
pub const MIN_PROTOCOL_VERSION: u8 = 1;
/// Number of arm joints carried by the messages (KUKA LBR iiwa: 7).
pub const DOF: usize = 7;

/// Opening message of a session: the versions the host speaks and who it is.
///
/// The `client_id` names the session: a host that reconnects (new TCP connection, serial line
/// re-opened) with the same id resumes its sequence numbers and its cached last reply, so a
/// retried command is still answered from the cache and never executed twice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Hello {
    /// Oldest version the host accepts.
    pub min_version: u8,
    /// Newest version the host accepts.
    pub max_version: u8,
    /// Random identifier of the host session (pick it once per client, e.g. from a clock and
    /// the process id). 0 is allowed but shared by every host that uses it.
    pub client_id: u64,
}

/// Hand preshape of the Schunk SDH.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Preshape {
    /// Knuckle at 0: two fingers side by side facing the thumb.
    Parallel,
    /// Knuckle at 60 degrees: three fingers 120 degrees apart.
    Cylindric,
}

/// A command from the host to the robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Request {
    /// Open or resume a session and negotiate the protocol version. Answered with
    /// [`Response::Welcome`] or [`ErrorCode::UnsupportedVersion`].
    Hello(Hello),
    /// Ask for a [`RobotState`].
    GetState,
    /// Joint-space move to `target` (radians), every joint at most `max_velocity` (rad/s);
    /// all joints start and arrive together.
    MoveJoints {
        /// Target joint positions, radians, joint 1 first.
        target: [f64; DOF],
        /// Velocity cap in rad/s, > 0 and within every moving joint's limit.
        max_velocity: f64,
    },
    /// Set the hand preshape (the hand must be open).
    SetPreshape(Preshape),
    /// Close the hand until the fingers stall at `force` newtons (or close fully).
    CloseHand {
        /// Grip force, newtons.
        force: f64,
    },
    /// Open the hand.
    OpenHand,
    /// Raise the flange vertically by `distance` metres, keeping its orientation.
    Lift {
        /// Lift height, metres.
        distance: f64,
    },
    /// Halt every arm and hand motion now. Accepted from any session in any mode.
    Stop,
    /// Keep the watchdog fed while nothing else needs to be said.
    Heartbeat,
    /// Leave [`Mode::Fault`] after its cause has been dealt with.
    ClearFault,
    /// Set the hand preshape with the fingers opened `opening` radians (proximal flexion
    /// `-opening`, distal `+opening`; the hand must be open). [`Request::SetPreshape`] is this
    /// with the standard 30 degrees. Protocol version 2 and later.
    SetPreshapeOpening {
        /// Knuckle preshape.
        preshape: Preshape,
        /// Finger opening, radians, in `[0, 80 degrees]`.
        opening: f64,
    },
}

/// The kind of a [`Request`], for acknowledgements and errors.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum CommandKind {
    /// [`Request::Hello`].
    Hello,
    /// [`Request::GetState`].
    GetState,
    /// [`Request::MoveJoints`].
    MoveJoints,
    /// [`Request::SetPreshape`].
    SetPreshape,
    /// [`Request::CloseHand`].
    CloseHand,
    /// [`Request::OpenHand`].
    OpenHand,
    /// [`Request::Lift`].
    Lift,
    /// [`Request::Stop`].
    Stop,
    /// [`Request::Heartbeat`].
    Heartbeat,
    /// [`Request::ClearFault`].
    ClearFault,
    /// [`Request::SetPreshapeOpening`].
    SetPreshapeOpening,
}

impl Request {
    /// The kind of this request.
    pub fn kind(&self) -> CommandKind {
        match self {
            Request::Hello(_) => CommandKind::Hello,
            Request::GetState => CommandKind::GetState,
            Request::MoveJoints { .. } => CommandKind::MoveJoints,
            Request::SetPreshape(_) => CommandKind::SetPreshape,
            Request::CloseHand { .. } => CommandKind::CloseHand,
            Request::OpenHand => CommandKind::OpenHand,
            Request::Lift { .. } => CommandKind::Lift,
            Request::Stop => CommandKind::Stop,
            Request::Heartbeat => CommandKind::Heartbeat,
            Request::ClearFault => CommandKind::ClearFault,
            Request::SetPreshapeOpening { .. } => CommandKind::SetPreshapeOpening,
        }
    }

    /// The oldest protocol version that has this request.
    pub fn since_version(&self) -> u8 {
        match self {
            Request::SetPreshapeOpening { .. } => 2,
            _ => 1,
        }
    }
}

/// The controller's state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Mode {
    /// Arm still, hand open (or opening / preshaping).
    Idle,
    /// Arm moving (a joint move or a lift), with or without an object in the hand.
    Moving,
    /// Hand closing, arm still.
    Grasping,
    /// Hand closed at its force, arm still.
    Holding,
    /// Motion halted after a fault; only [`Request::ClearFault`] leaves it.
    Fault,
}

/// Why the controller entered [`Mode::Fault`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum FaultCause {
    /// The session that owned the running motion sent no valid frame within the watchdog
    /// timeout.
    Watchdog,
    /// The hardware reported a fault (driver-specific code).
    Hardware(u16),
}

/// Motion of the hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum HandMotion {
    /// Not moving.
    Still,
    /// Moving the knuckle to a new preshape.
    Preshaping,
    /// Closing.
    Closing,
    /// Opening.
    Opening,
}

/// State of the hand.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HandState {
    /// Current preshape.
    pub preshape: Preshape,
    /// Finger closure, 0 = open, 1 = fully closed.
    pub closure: f64,
    /// Commanded grip force, newtons (0 when open).
    pub force: f64,
    /// What the hand is doing.
    pub motion: HandMotion,
}

/// Outcome of a grasp in the paper's Table I terms, as judged by the simulator's physics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum GraspOutcome {
    /// The object stays put in the hand during the lift.
    Firm,
    /// The object moves in the hand during the lift but is not dropped.
    Loose,
    /// The object is not lifted.
    Failure,
}

/// Snapshot of the robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    /// State machine mode.
    pub mode: Mode,
    /// Cause of the fault while in [`Mode::Fault`].
    pub fault: Option<FaultCause>,
    /// Measured joint positions, radians.
    pub joints: [f64; DOF],
    /// Current motion target (equal to the joints when still), radians.
    pub target: [f64; DOF],
    /// The hand.
    pub hand: HandState,
    /// Outcome of the last grasp-and-lift, when the robot side can judge it (a simulator with
    /// a physics judge); `None` otherwise.
    pub grasp: Option<GraspOutcome>,
    /// Controller time, milliseconds since start.
    pub uptime_ms: u64,
    /// Frames dropped for a bad checksum, bad encoding or excess length on every link so far.
    pub bad_frames: u32,
}

/// Answer to [`Request::Hello`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Welcome {
    /// The version chosen for this session.
    pub version: u8,
    /// Last sequence number executed in this session (0 for a new session): the next request
    /// must carry a larger one, or exactly this one to get the cached reply again.
    pub last_seq: u32,
    /// Longest frame the robot accepts, bytes on the wire including the delimiter.
    pub max_frame: u16,
    /// Watchdog timeout, milliseconds: while a motion runs, its session must send a valid
    /// frame at least this often or the arm stops.
    pub watchdog_ms: u32,
    /// Number of arm joints.
    pub dof: u8,
}

/// A command was accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Ack {
    /// What was accepted.
    pub command: CommandKind,
    /// Mode right after accepting it.
    pub mode: Mode,
    /// Expected duration of the motion it started, milliseconds (0 for none).
    pub eta_ms: u32,
}

/// A request field, for [`ErrorCode`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Field {
    /// `MoveJoints.target[i]` (0-based joint index).
    Target(u8),
    /// `MoveJoints.max_velocity`.
    MaxVelocity,
    /// `CloseHand.force`.
    Force,
    /// `Lift.distance`.
    Distance,
    /// `SetPreshapeOpening.opening`.
    Opening,
}

/// Why the robot refused a request. Limits name the joint (0-based), the value and the bound.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ErrorCode {
    /// No common protocol version.
    UnsupportedVersion {
        /// The robot's oldest version.
        min: u8,
        /// The robot's newest version.
        max: u8,
    },
    /// Send [`Request::Hello`] first (or again: the session was forgotten).
    HelloRequired,
    /// The frame was intact but its payload is not a valid message of the session's version.
    Malformed,
    /// The sequence number is older than the session's last one: a replay, not executed.
    StaleSequence {
        /// The refused sequence number.
        seq: u32,
        /// The session's last sequence number.
        last: u32,
    },
    /// A field is NaN or infinite.
    NonFinite {
        /// The field.
        field: Field,
    },
    /// A joint target is outside the joint's position limits.
    JointLimit {
        /// Joint index, 0-based.
        joint: u8,
        /// The requested position, radians.
        value: f64,
        /// Lower limit, radians.
        lower: f64,
        /// Upper limit, radians.
        upper: f64,
    },
    /// The velocity cap exceeds a moving joint's velocity limit.
    VelocityLimit {
        /// Joint index, 0-based.
        joint: u8,
        /// The requested velocity, rad/s.
        value: f64,
        /// The joint's limit, rad/s.
        bound: f64,
    },
    /// A scalar field is outside its allowed range.
    OutOfRange {
        /// The field.
        field: Field,
        /// The requested value.
        value: f64,
        /// Smallest allowed value.
        min: f64,
        /// Largest allowed value.
        max: f64,
    },
    /// The command is not allowed in the current mode.
    InvalidState {
        /// The refused command.
        command: CommandKind,
        /// The mode it was refused in.
        mode: Mode,
    },
    /// Another session owns the running motion (only `Stop` may interrupt it).
    Busy {
        /// The refused command.
        command: CommandKind,
    },
    /// The robot is in [`Mode::Fault`]: `ClearFault` first.
    Faulted {
        /// Why.
        cause: FaultCause,
    },
    /// The command is not available on this robot (e.g. no kinematics for `Lift`), or the
    /// motion it asks for cannot be planned (target unreachable).
    Unsupported {
        /// The refused command.
        command: CommandKind,
    },
    /// Every session slot is owned by a running motion.
    SessionsFull,
}

/// An answer from the robot to the host. It carries the sequence number of the request.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Response {
    /// Answer to `Hello`.
    Welcome(Welcome),
    /// Answer to `GetState`.
    State(RobotState),
    /// A command was accepted.
    Ack(Ack),
    /// A command was refused.
    Error(ErrorCode),
}

impl core::fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            ErrorCode::UnsupportedVersion { min, max } => {
                write!(f, "no common protocol version (robot speaks {min}..={max})")
            }
            ErrorCode::HelloRequired => write!(f, "no session: send Hello first"),
            ErrorCode::Malformed => write!(f, "malformed message"),
            ErrorCode::StaleSequence { seq, last } => {
                write!(
                    f,
                    "stale sequence number {seq} (last {last}): replay not executed"
                )
            }
            ErrorCode::NonFinite { field } => write!(f, "{field:?} is not finite"),
            ErrorCode::JointLimit {
                joint,
                value,
                lower,
                upper,
            } => write!(
                f,
                "joint {} target {value} rad outside [{lower}, {upper}]",
                u16::from(joint) + 1
            ),
            ErrorCode::VelocityLimit {
                joint,
                value,
                bound,
            } => write!(
                f,
                "velocity {value} rad/s exceeds joint {} limit {bound} rad/s",
                u16::from(joint) + 1
            ),
            ErrorCode::OutOfRange {
                field,
                value,
                min,
                max,
            } => write!(f, "{field:?} = {value} outside [{min}, {max}]"),
            ErrorCode::InvalidState { command, mode } => {
                write!(f, "{command:?} not allowed while {mode:?}")
            }
            ErrorCode::Busy { command } => {
                write!(f, "{command:?} refused: another session owns the motion")
            }
            ErrorCode::Faulted { cause } => write!(f, "robot in fault ({cause:?}): clear it first"),
            ErrorCode::Unsupported { command } => write!(f, "{command:?} not available"),
            ErrorCode::SessionsFull => write!(f, "no free session slot"),
        }
    }
}
