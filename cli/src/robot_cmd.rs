//! The host side of the command layer: `protograsp robot state`, `protograsp robot
//! move-joints` and `protograsp grasp` (plan on a snapshot, then approach, close, lift and
//! report over the wire protocol), plus the grasp executor that `evaluate` shares.
//!
//! Robots are named `tcp://HOST:PORT` (or plain `HOST:PORT`) and `serial:///dev/...`. Every
//! request is retried with the same sequence number on a timeout (the robot answers a retry
//! from its reply cache, never executing twice); connecting is retried too. Refusals are
//! reported with the limit they name (joint, value, bound).

use protograsp::fit::GraspPlan;
use protograsp::geometry::DVec3;
use protograsp::kinematics::{Chain, IkOptions, FLANGE_TO_PALM};
use protograsp::wire::client::{Client, ClientConfig, ClientError, Link};
use protograsp::wire::{
    ErrorCode, Field, GraspOutcome, HandMotion, Mode, Preshape, RobotState, DOF,
};
use protograsp::{Error, ErrorKind, Pose};
use std::io::{self, Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

/// Connection settings of the robot commands.
#[derive(Debug, Clone, Copy)]
pub struct Connection {
    /// Reply timeout per attempt.
    pub timeout: Duration,
    /// Resends of an unanswered request.
    pub retries: u32,
    /// Connection attempts before giving up (200 ms apart).
    pub connect_attempts: u32,
}

impl Default for Connection {
    fn default() -> Self {
        Connection {
            timeout: Duration::from_millis(500),
            retries: 3,
            connect_attempts: 3,
        }
    }
}

/// Connection settings of the robot commands, as command-line flags.
#[derive(clap::Args, Clone, Copy)]
pub struct ConnArgs {
    /// Reply timeout per attempt, milliseconds.
    #[arg(long, default_value_t = 500)]
    pub timeout_ms: u64,
    /// Resends of an unanswered request (same sequence number).
    #[arg(long, default_value_t = 3)]
    pub retries: u32,
    /// Connection attempts.
    #[arg(long, default_value_t = 3)]
    pub connect_attempts: u32,
}

impl ConnArgs {
    /// The settings.
    pub fn connection(self) -> Connection {
        Connection {
            timeout: std::time::Duration::from_millis(self.timeout_ms.max(1)),
            retries: self.retries,
            connect_attempts: self.connect_attempts.max(1),
        }
    }
}

/// `protograsp robot ...`.
#[derive(clap::Subcommand)]
pub enum RobotCmd {
    /// Print the robot state (JSON with --json: joints, target, mode, hand, grasp).
    State {
        /// tcp://HOST:PORT or serial:///dev/...
        #[arg(long)]
        robot: String,
        #[command(flatten)]
        conn: ConnArgs,
        #[arg(long)]
        json: bool,
    },
    /// Move the arm to joint positions q1,...,q7 (radians); refused when out of the limits.
    MoveJoints {
        /// q1,...,q7 in radians.
        #[arg(allow_hyphen_values = true)]
        joints: String,
        #[arg(long)]
        robot: String,
        /// Joint velocity cap, rad/s.
        #[arg(long, default_value_t = 0.5)]
        velocity: f64,
        /// Return once the move is accepted instead of when it ends.
        #[arg(long)]
        no_wait: bool,
        #[command(flatten)]
        conn: ConnArgs,
        #[arg(long)]
        json: bool,
    },
}

/// Run a `protograsp robot` subcommand.
pub fn run(cmd: RobotCmd, out: &mut dyn Write) -> Result<(), Error> {
    match cmd {
        RobotCmd::State { robot, conn, json } => state(&robot, &conn.connection(), json, out),
        RobotCmd::MoveJoints {
            joints,
            robot,
            velocity,
            no_wait,
            conn,
            json,
        } => move_joints(
            &robot,
            &conn.connection(),
            &joints,
            velocity,
            !no_wait,
            json,
            out,
        ),
    }
}

/// A robot address.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Address {
    /// `tcp://HOST:PORT`.
    Tcp(String),
    /// `serial:///dev/...`.
    Serial(String),
}

impl Address {
    /// Parse `tcp://HOST:PORT`, `HOST:PORT` or `serial:///dev/...`.
    pub fn parse(s: &str) -> Result<Address, Error> {
        if let Some(rest) = s.strip_prefix("tcp://") {
            if rest
                .rsplit_once(':')
                .is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok())
            {
                return Ok(Address::Tcp(rest.to_string()));
            }
        } else if let Some(path) = s.strip_prefix("serial://") {
            if path.starts_with('/') {
                return Ok(Address::Serial(path.to_string()));
            }
        } else if !s.contains("://")
            && s.rsplit_once(':')
                .is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok())
        {
            return Ok(Address::Tcp(s.to_string()));
        }
        Err(Error::param(format!(
            "--robot {s:?}: expected tcp://HOST:PORT or serial:///dev/PATH"
        )))
    }
}

impl std::fmt::Display for Address {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Address::Tcp(a) => write!(f, "tcp://{a}"),
            Address::Serial(p) => write!(f, "serial://{p}"),
        }
    }
}

/// A TCP stream or a serial line, as one [`Link`] type.
#[derive(Debug)]
pub enum NetLink {
    /// TCP.
    Tcp(TcpStream),
    /// Serial.
    Serial(firmware_sim::host::SerialLink),
}

impl Read for NetLink {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self {
            NetLink::Tcp(s) => s.read(buf),
            NetLink::Serial(s) => s.read(buf),
        }
    }
}

impl Write for NetLink {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self {
            NetLink::Tcp(s) => s.write(buf),
            NetLink::Serial(s) => s.write(buf),
        }
    }
    fn flush(&mut self) -> io::Result<()> {
        match self {
            NetLink::Tcp(s) => s.flush(),
            NetLink::Serial(s) => s.flush(),
        }
    }
}

impl Link for NetLink {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        match self {
            NetLink::Tcp(s) => Link::set_read_timeout(s, timeout),
            NetLink::Serial(s) => Link::set_read_timeout(s, timeout),
        }
    }
}

/// The name of joint `i` (0-based) of the iiwa.
fn joint_name(i: u8) -> String {
    firmware_sim::limits::IIWA7_JOINTS
        .get(usize::from(i))
        .map_or_else(
            || format!("joint {}", u16::from(i) + 1),
            |j| format!("joint {} ({})", u16::from(i) + 1, j.name),
        )
}

/// A refusal in words that name the violated limit.
pub fn refusal_message(code: &ErrorCode) -> String {
    match *code {
        ErrorCode::JointLimit {
            joint,
            value,
            lower,
            upper,
        } => format!(
            "{} target {value:.4} rad is outside its position limit [{lower:.4}, {upper:.4}] rad",
            joint_name(joint)
        ),
        ErrorCode::VelocityLimit {
            joint,
            value,
            bound,
        } => {
            format!(
                "velocity {value} rad/s exceeds the velocity limit {bound} rad/s of {}",
                joint_name(joint)
            )
        }
        ErrorCode::OutOfRange {
            field,
            value,
            min,
            max,
        } => {
            let name = match field {
                Field::Target(j) => format!("target of {}", joint_name(j)),
                Field::MaxVelocity => "max velocity".into(),
                Field::Force => "grip force (N)".into(),
                Field::Distance => "lift distance (m)".into(),
                Field::Opening => "finger opening (rad)".into(),
            };
            format!("{name} {value} is outside its limit [{min}, {max}]")
        }
        ref other => other.to_string(),
    }
}

/// A client error as a CLI error, naming the robot and what was asked.
pub fn client_error(e: ClientError, robot: &str, what: &str) -> Error {
    match e {
        ClientError::Refused(code) => Error::new(ErrorKind::InvalidParameter, format!("robot {robot} refused {what}: {}", refusal_message(&code))),
        ClientError::Unreachable { addr, source } => Error::new(ErrorKind::Io, format!("robot unreachable at {addr} ({source}): is the robot (e.g. firmware-sim) running and listening there?")),
        ClientError::Timeout { seq, attempts, waited } => Error::new(
            ErrorKind::Io,
            format!("robot {robot} did not answer {what} (request {seq}, {attempts} attempts in {:.0} ms): unreachable or not a protograsp robot", waited.as_secs_f64() * 1e3),
        ),
        ClientError::Disconnected => Error::new(ErrorKind::Io, format!("robot {robot} closed the connection during {what}")),
        other => Error::new(ErrorKind::Io, format!("robot {robot}, {what}: {other}")),
    }
}

/// Connect to `addr` and open a session, retrying the connection.
pub fn connect(addr: &Address, conn: &Connection) -> Result<Client<NetLink>, Error> {
    let cfg = ClientConfig {
        timeout: conn.timeout,
        retries: conn.retries,
        ..ClientConfig::default()
    };
    let name = addr.to_string();
    let mut last = None;
    for attempt in 0..conn.connect_attempts.max(1) {
        if attempt > 0 {
            std::thread::sleep(Duration::from_millis(200));
        }
        let link = match addr {
            Address::Tcp(a) => {
                use std::net::ToSocketAddrs;
                let addrs: Vec<_> = match a.to_socket_addrs() {
                    Ok(v) => v.collect(),
                    Err(e) => {
                        return Err(Error::new(
                            ErrorKind::Io,
                            format!("robot {name}: cannot resolve {a}: {e}"),
                        ))
                    }
                };
                let mut got = None;
                for sa in addrs {
                    match TcpStream::connect_timeout(&sa, conn.timeout) {
                        Ok(s) => {
                            got = Some(s);
                            break;
                        }
                        Err(e) => {
                            last = Some(ClientError::Unreachable {
                                addr: name.clone(),
                                source: e,
                            })
                        }
                    }
                }
                match got {
                    Some(s) => {
                        let _ = s.set_nodelay(true);
                        let _ = s.set_write_timeout(Some(conn.timeout));
                        NetLink::Tcp(s)
                    }
                    None => continue,
                }
            }
            Address::Serial(p) => match firmware_sim::host::SerialLink::open(p) {
                Ok(s) => NetLink::Serial(s),
                Err(e) => {
                    last = Some(ClientError::Unreachable {
                        addr: name.clone(),
                        source: e,
                    });
                    continue;
                }
            },
        };
        let mut c = Client::new(link, cfg);
        match c.hello() {
            Ok(_) => return Ok(c),
            Err(e @ ClientError::Refused(_)) => return Err(client_error(e, &name, "Hello")),
            Err(e) => last = Some(e),
        }
    }
    Err(client_error(
        last.unwrap_or(ClientError::Unreachable {
            addr: name.clone(),
            source: io::Error::other("no attempt made"),
        }),
        &name,
        "Hello",
    ))
}

/// Lowercase name of an outcome.
pub fn outcome_name(o: GraspOutcome) -> &'static str {
    match o {
        GraspOutcome::Firm => "firm",
        GraspOutcome::Loose => "loose",
        GraspOutcome::Failure => "failure",
    }
}

/// The robot state as JSON (`joints`, `target`, `mode`, `hand`, `grasp`, ...).
pub fn state_json(s: &RobotState) -> serde_json::Value {
    let mut v = serde_json::to_value(s).unwrap_or_default();
    v["grasp"] = s.grasp.map_or(serde_json::Value::Null, |g| {
        serde_json::json!(outcome_name(g))
    });
    v
}

/// Wait until neither the arm nor the hand moves, polling the state every `poll` (which also
/// feeds the watchdog); fails on a fault or after `max_robot_ms` of robot time (or four times
/// that plus 10 s of wall time, for a robot whose clock does not advance).
pub fn wait_still<L: Link>(
    c: &mut Client<L>,
    robot: &str,
    what: &str,
    poll: Duration,
    max_robot_ms: u64,
) -> Result<RobotState, Error> {
    let wall = Instant::now();
    let wall_max = Duration::from_millis(max_robot_ms.saturating_mul(4)) + Duration::from_secs(10);
    let mut start = None;
    loop {
        let s = c.state().map_err(|e| client_error(e, robot, "GetState"))?;
        if s.mode == Mode::Fault {
            return Err(Error::new(
                ErrorKind::Io,
                format!("robot {robot} faulted during {what}: {:?}", s.fault),
            ));
        }
        if !matches!(s.mode, Mode::Moving | Mode::Grasping) && s.hand.motion == HandMotion::Still {
            return Ok(s);
        }
        let t0 = *start.get_or_insert(s.uptime_ms);
        if s.uptime_ms.saturating_sub(t0) > max_robot_ms || wall.elapsed() > wall_max {
            let _ = c.stop();
            return Err(Error::new(
                ErrorKind::Io,
                format!("robot {robot}: {what} did not finish within {max_robot_ms} ms (stopped)"),
            ));
        }
        if !poll.is_zero() {
            std::thread::sleep(poll);
        }
    }
}

/// `protograsp robot state`.
pub fn state(robot: &str, conn: &Connection, json: bool, out: &mut dyn Write) -> Result<(), Error> {
    let addr = Address::parse(robot)?;
    let mut c = connect(&addr, conn)?;
    let s = c.state().map_err(|e| client_error(e, robot, "GetState"))?;
    let text = if json {
        state_json(&s).to_string()
    } else {
        format!(
            "mode {:?}{}\njoints {}\ntarget {}\nhand {:?}, closure {:.3}, force {} N, {:?}\ngrasp {}\nuptime {} ms, {} bad frames",
            s.mode,
            s.fault.map_or(String::new(), |f| format!(" ({f:?})")),
            fmt_joints(&s.joints),
            fmt_joints(&s.target),
            s.hand.preshape,
            s.hand.closure,
            s.hand.force,
            s.hand.motion,
            s.grasp.map_or("none", outcome_name),
            s.uptime_ms,
            s.bad_frames
        )
    };
    writeln!(out, "{text}").map_err(|e| Error::new(ErrorKind::Io, e.to_string()))
}

fn fmt_joints(q: &[f64]) -> String {
    q.iter()
        .map(|v| format!("{v:.4}"))
        .collect::<Vec<_>>()
        .join(",")
}

/// Parse `q1,...,q7` (radians).
pub fn parse_joints(s: &str) -> Result<[f64; DOF], Error> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|x| x.trim().parse::<f64>()).collect();
    let v = v.map_err(|_| {
        Error::param(format!(
            "joints {s:?}: expected {DOF} comma-separated numbers (radians)"
        ))
    })?;
    if v.len() != DOF {
        return Err(Error::param(format!(
            "joints {s:?}: expected {DOF} numbers, got {}",
            v.len()
        )));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(Error::new(
            ErrorKind::NonFinite,
            format!("joint {} value {} is not finite", i + 1, v[i]),
        ));
    }
    let mut q = [0.0; DOF];
    q.copy_from_slice(&v);
    Ok(q)
}

/// `protograsp robot move-joints`.
pub fn move_joints(
    robot: &str,
    conn: &Connection,
    joints: &str,
    velocity: f64,
    wait: bool,
    json: bool,
    out: &mut dyn Write,
) -> Result<(), Error> {
    let q = parse_joints(joints)?;
    let addr = Address::parse(robot)?;
    let mut c = connect(&addr, conn)?;
    let ack = c
        .move_joints(q, velocity)
        .map_err(|e| client_error(e, robot, "MoveJoints"))?;
    let state = if wait {
        Some(wait_still(
            &mut c,
            robot,
            "MoveJoints",
            Duration::from_millis(10),
            u64::from(ack.eta_ms) + 5_000,
        )?)
    } else {
        None
    };
    let text = if json {
        let mut v = serde_json::json!({"accepted": true, "eta_ms": ack.eta_ms, "mode": format!("{:?}", ack.mode)});
        if let Some(s) = &state {
            v["state"] = state_json(s);
            v["joints"] = serde_json::json!(s.joints);
        }
        v.to_string()
    } else {
        match &state {
            Some(s) => format!("moved: joints {}", fmt_joints(&s.joints)),
            None => format!("accepted: moving, eta {} ms", ack.eta_ms),
        }
    };
    writeln!(out, "{text}").map_err(|e| Error::new(ErrorKind::Io, e.to_string()))
}

/// How a plan is executed.
#[derive(Debug, Clone, Copy)]
pub struct ExecOptions {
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
    /// Polling period while waiting (0 for an in-process robot on a virtual clock).
    pub poll: Duration,
    /// Seed of the inverse kinematics restarts.
    pub seed: u64,
    /// Finger opening of the preshape, radians (standard: 30 degrees; the preview may open
    /// wider for a large object, see `select`).
    pub opening: f64,
}

impl Default for ExecOptions {
    /// 10 cm pre-grasp, 0.8 rad/s on the transfer and descent, 0.3 rad/s on the approach,
    /// 20 N grip, 10 cm lift, 10 ms polling.
    fn default() -> Self {
        ExecOptions {
            pregrasp: 0.10,
            velocity: 0.8,
            approach_velocity: 0.3,
            force: 20.0,
            lift: 0.10,
            poll: Duration::from_millis(10),
            seed: 0,
            opening: protograsp::kinematics::sdh::DEFAULT_OPENING,
        }
    }
}

/// What happened on the robot.
#[derive(Debug, Clone)]
pub struct Execution {
    /// The robot's outcome (None when the robot does not judge grasps).
    pub outcome: Option<GraspOutcome>,
    /// Pre-grasp joints.
    pub pregrasp: [f64; DOF],
    /// Pre-grasp distance used, metres.
    pub pregrasp_distance: f64,
    /// Direction of the pre-grasp from the grasp ("approach axis" or "above").
    pub pregrasp_direction: &'static str,
    /// The grasp joints used (the plan's, or re-solved; see [`plan_motion`]).
    pub grasp: [f64; DOF],
    /// Every move's joint target (hover, descent, approach), the last one the grasp.
    pub approach: Vec<[f64; DOF]>,
    /// Upward correction of the grasp for the closing table clearance, metres.
    pub closing_lift: f64,
    /// The state after the lift.
    pub state: RobotState,
    /// Steps taken, in words.
    pub log: Vec<String>,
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

/// What the host knows of the scene from the snapshot: the object points and the table plane
/// (base frame), for checking the open hand's path.
pub struct SceneCheck {
    grid: protograsp::spatial::SpatialGrid,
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
        let grid = protograsp::spatial::SpatialGrid::build(points, 0.01)?;
        let top = points
            .iter()
            .map(|p| table.0.dot(*p) - table.1)
            .fold(0.0, f64::max);
        Ok(SceneCheck { grid, top, table })
    }

    /// Whether the open hand (boxes in the palm frame) at wrist pose `w` is clear of the object
    /// points by `margin` and no lower than [`TABLE_TOLERANCE`] below the table.
    fn clear(&self, boxes: &[protograsp::geometry::Obb], w: &Pose, margin: f64) -> bool {
        boxes.iter().all(|b| {
            let mut g = b.transformed(w);
            let above =
                g.min_signed_distance_to_plane(self.table.0, self.table.1) >= -TABLE_TOLERANCE;
            g.half += DVec3::splat(margin);
            above && !self.grid.any_in_obb(&g)
        })
    }

    /// Whether the straight line (position lerp, rotation slerp) from `a` to `b` is clear.
    fn line_clear(
        &self,
        boxes: &[protograsp::geometry::Obb],
        a: &Pose,
        b: &Pose,
        margin: f64,
    ) -> bool {
        let n = (((b.t - a.t).length() / 0.005).ceil() as usize).clamp(1, 400);
        (0..=n).all(|k| self.clear(boxes, &lerp(a, b, k as f64 / n as f64), margin))
    }

    /// Lowest point of `boxes` at `w` above the table plane.
    fn lowest(&self, boxes: &[protograsp::geometry::Obb], w: &Pose) -> f64 {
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
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    /// Joint target.
    pub q: [f64; DOF],
    /// Joint velocity cap, rad/s.
    pub velocity: f64,
}

/// The motion that executes a plan: a joint-space transfer to a hover pose above the
/// pre-grasp pose, straight down to the pre-grasp pose, straight in to the grasp.
#[derive(Debug, Clone)]
pub struct MotionPlan {
    /// The grasp joints (the plan's, or corrected for the closing table clearance).
    pub grasp: [f64; DOF],
    /// The pre-grasp joints.
    pub pregrasp: [f64; DOF],
    /// Pre-grasp distance, metres.
    pub pregrasp_distance: f64,
    /// Direction of the pre-grasp from the grasp ("approach axis" or "above").
    pub pregrasp_direction: &'static str,
    /// Upward correction of the grasp for the closing table clearance, metres.
    pub closing_lift: f64,
    /// Every move, in order (the last one reaches `grasp`).
    pub moves: Vec<Move>,
    /// Notes on the choices made.
    pub notes: Vec<String>,
}

/// Joints along the straight line from wrist pose `a` to `b` (every 2 cm and 10 degrees),
/// starting near `start` (the joints at `a`); the first element is at the first step past
/// `a`, the last at `b`.
fn line_ik(
    arm: &Chain,
    a: &Pose,
    b: &Pose,
    start: &[f64; DOF],
    seed: u64,
) -> Result<Vec<[f64; DOF]>, Error> {
    let n = (((b.t - a.t).length() / 0.02)
        .max(a.angle_to(b) / 0.17)
        .ceil() as usize)
        .clamp(1, 200);
    let mut out = Vec::with_capacity(n);
    let mut prev = *start;
    for k in 1..=n {
        let q = ik(arm, &lerp(a, b, k as f64 / n as f64), &prev, seed)?;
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
    boxes: &[protograsp::geometry::Obb],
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
///   whose lift (the wrist raised by [`ExecOptions::lift`]) is reachable and that keeps the
///   largest distance to the joint limits along it.
/// * Pre-grasp: the grasp backed off along the hand's approach axis by 1, 1.5 or 2 times
///   [`ExecOptions::pregrasp`], else straight up by as much: the first whose straight path to
///   the grasp and whose vertical descent from the hover pose are clear of the snapshot's
///   object points (by [`PATH_MARGIN`]) and reachable.
/// * Hover: the pre-grasp raised until the hand clears the highest object point by
///   [`HOVER_CLEARANCE`] (or 15 or 30 cm when the joint-space transfer from `start` to the
///   lower hover is not clear of the snapshot). The descent and the approach are straight
///   lines of inverse-kinematics waypoints computed backward from the grasp joints, so the
///   arm keeps its configuration; the transfer from `start` is one joint-space move.
pub fn plan_motion(
    plan: &GraspPlan,
    scene: Option<&SceneCheck>,
    start: &[f64; DOF],
    o: &ExecOptions,
) -> Result<MotionPlan, Error> {
    let arm = Chain::iiwa7()?;
    let sdh = protograsp::kinematics::Sdh::new()?;
    let plan_q = to_array(&plan.joints)?;
    arm.check_limits(&plan_q)
        .map_err(|e| e.context("plan joints"))?;
    protograsp::kinematics::sdh::check_opening(o.opening)?;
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
            if ik(&arm, &raised, &plan_q, o.seed).is_ok() {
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
    let mut rng = protograsp::rng::Rng::new(o.seed ^ 0x0067_7261_7370);
    for _ in 0..6 {
        prefs.push(arm.random_configuration(&mut rng));
    }
    for p in &prefs {
        if let Ok(q) = ik(&arm, &grasp, p, o.seed) {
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
    for q in &candidates {
        let Ok(path) = line_ik(&arm, &grasp, &lifted, q, o.seed) else {
            continue;
        };
        let margin = path
            .iter()
            .map(|p| limit_margin(&arm, p))
            .fold(limit_margin(&arm, q), f64::min);
        if best.is_none_or(|(m, _)| margin > m + 1e-9) {
            best = Some((margin, *q));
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
                ik(&arm, &grasp, &plan_q, o.seed)?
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
            line_ik(&arm, pre, &hover, pre_q, o.seed)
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
            let Ok(back) = line_ik(&arm, &grasp, &pre, &grasp_q, o.seed) else {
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
                if joint_line_clear(&arm, sc, &boxes, start, &pre_q) {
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
        if !joint_line_clear(&arm, sc, &boxes, start, &first(&hover)) {
            let mut found = false;
            for extra in [0.15, 0.30] {
                let h = hover_of(&c.pre, &pre_q, extra);
                if h.is_some() && joint_line_clear(&arm, sc, &boxes, start, &first(&h)) {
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
                if let Ok(back) = line_ik(&arm, &h, &ws, &hq, o.seed) {
                    let t0 = back.last().copied().unwrap_or(hq);
                    let mut fwd: Vec<[f64; DOF]> = back.iter().rev().copied().collect();
                    fwd.push(hq);
                    let ok = joint_line_clear(&arm, sc, &boxes, start, &t0)
                        && fwd
                            .windows(2)
                            .all(|p| joint_line_clear(&arm, sc, &boxes, &p[0], &p[1]));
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
    Ok(MotionPlan {
        grasp: grasp_q,
        pregrasp: pre_q,
        pregrasp_distance: c.d,
        pregrasp_direction: c.name,
        closing_lift,
        moves,
        notes,
    })
}

/// Execute `plan` on the robot behind `c`: open the hand if needed, set the preshape, move
/// along [`plan_motion`] (hover, pre-grasp, approach), close with the grip force, lift, and
/// read the outcome. `scene` is what the snapshot showed (for the path checks).
pub fn execute<L: Link>(
    c: &mut Client<L>,
    robot: &str,
    plan: &GraspPlan,
    scene: Option<&SceneCheck>,
    o: &ExecOptions,
) -> Result<Execution, Error> {
    let mut log = Vec::new();
    let w = |c: &mut Client<L>, what: &str, eta_ms: u32| {
        wait_still(c, robot, what, o.poll, u64::from(eta_ms) + 10_000)
    };
    let s = c.state().map_err(|e| client_error(e, robot, "GetState"))?;
    if s.mode == Mode::Fault {
        return Err(Error::new(
            ErrorKind::Io,
            format!("robot {robot} is in fault ({:?}): clear it first", s.fault),
        ));
    }
    let motion = plan_motion(plan, scene, &s.joints, o)?;
    log.extend(motion.notes.iter().cloned());
    if s.mode != Mode::Idle || s.hand.closure > 0.0 {
        c.open_hand()
            .map_err(|e| client_error(e, robot, "OpenHand"))?;
        w(c, "OpenHand", 2_000)?;
        log.push("opened the hand".to_string());
    }
    let preshape = match plan.preshape {
        protograsp::grasp::Preshape::Parallel => Preshape::Parallel,
        protograsp::grasp::Preshape::Cylindric => Preshape::Cylindric,
    };
    c.set_preshape_opening(preshape, o.opening)
        .map_err(|e| client_error(e, robot, "SetPreshapeOpening"))?;
    if (o.opening - protograsp::kinematics::sdh::DEFAULT_OPENING).abs() > 1e-9 {
        log.push(format!(
            "fingers opened {:.0} degrees",
            o.opening.to_degrees()
        ));
    }
    for m in &motion.moves {
        let a = c
            .move_joints(m.q, m.velocity)
            .map_err(|e| client_error(e, robot, "MoveJoints"))?;
        w(c, "a move", a.eta_ms)?;
    }
    log.push(format!("{} moves to the grasp", motion.moves.len()));
    c.close_hand(o.force)
        .map_err(|e| client_error(e, robot, "CloseHand"))?;
    let s = w(c, "CloseHand", 5_000)?;
    log.push(format!(
        "closed at {:.3} with {} N",
        s.hand.closure, o.force
    ));
    // A lift the robot cannot plan (a joint limit on the way) is retried shorter.
    let mut lifted = None;
    let mut last = None;
    for h in [o.lift, 0.75 * o.lift, 0.5 * o.lift] {
        match c.lift(h) {
            Ok(a) => {
                lifted = Some((h, a));
                break;
            }
            Err(e @ ClientError::Refused(_)) => last = Some(client_error(e, robot, "Lift")),
            Err(e) => return Err(client_error(e, robot, "Lift")),
        }
    }
    let state = match lifted {
        Some((h, a)) => {
            let st = w(c, "Lift", a.eta_ms)?;
            log.push(format!("lifted {:.0} mm", h * 1e3));
            st
        }
        None => {
            // The robot's own lift planner refused: lift along the host's straight line.
            let err = last.unwrap_or_else(|| Error::new(ErrorKind::Io, "Lift refused"));
            let arm = Chain::iiwa7()?;
            let q0 = s.joints;
            let w0 = arm.forward(&q0)?.mul_pose(&FLANGE_TO_PALM);
            let top = Pose::new(w0.r, w0.t + DVec3::Z * o.lift);
            let path = line_ik(&arm, &w0, &top, &q0, o.seed).map_err(|_| err)?;
            let mut st = s;
            for q in path {
                let a = c
                    .move_joints(q, o.approach_velocity)
                    .map_err(|e| client_error(e, robot, "MoveJoints (lift)"))?;
                st = w(c, "the lift", a.eta_ms)?;
            }
            log.push(format!(
                "Lift refused by the robot; lifted {:.0} mm by joint moves",
                o.lift * 1e3
            ));
            st
        }
    };
    let moves = motion.moves.iter().map(|m| m.q).collect();
    Ok(Execution {
        outcome: state.grasp,
        pregrasp: motion.pregrasp,
        pregrasp_distance: motion.pregrasp_distance,
        pregrasp_direction: motion.pregrasp_direction,
        grasp: motion.grasp,
        approach: moves,
        closing_lift: motion.closing_lift,
        state,
        log,
    })
}

/// Everything `protograsp grasp` needs.
pub struct GraspArgs<'a> {
    /// Snapshot (PCD, PLY).
    pub snapshot: &'a std::path::Path,
    /// Dictionary JSON.
    pub dict: &'a std::path::Path,
    /// Camera pose.
    pub camera_pose: Option<&'a str>,
    /// Robot address.
    pub robot: &'a str,
    /// Seed.
    pub seed: u64,
    /// JSON output.
    pub json: bool,
    /// No progress bar.
    pub quiet: bool,
    /// Execution settings.
    pub exec: ExecOptions,
    /// Connection settings.
    pub conn: Connection,
}

/// `protograsp grasp`.
pub fn grasp(a: &GraspArgs<'_>, out: &mut dyn Write) -> Result<(), Error> {
    let addr = Address::parse(a.robot)?;
    let t0 = Instant::now();
    let cloud = protograsp::io::read_cloud_file(a.snapshot)?;
    let text = std::fs::read_to_string(a.dict)
        .map_err(|e| Error::new(ErrorKind::Io, format!("{}: {e}", a.dict.display())))?;
    let dict = protograsp::dictionary::Dictionary::from_json(&text)
        .map_err(|e| e.context(a.dict.display()))?;
    let camera = a
        .camera_pose
        .map(|c| crate::snap::parse_pose(c, "--camera-pose"))
        .transpose()?;
    let bar = crate::progress::Bar::new(a.quiet || a.json);
    let (report, plans, scene) = crate::select::candidates(&dict, &cloud, camera, a.seed, &bar)
        .map_err(|e| e.context(a.snapshot.display()))?;
    let check = crate::select::path_check(&scene)?;
    bar.finish();
    let plan_s = t0.elapsed().as_secs_f64();
    if plans.is_empty() {
        let why = report.reason.unwrap_or_else(|| "no feasible grasp".into());
        return Err(Error::new(
            ErrorKind::Empty,
            format!("no grasp planned ({why}); the robot was not moved"),
        ));
    }
    let mut c = connect(&addr, &a.conn)?;
    let t1 = Instant::now();
    let mut exec = ExecOptions {
        seed: a.seed,
        ..a.exec
    };
    // Preview every candidate on the perceived object from the robot's joints (crate::select).
    let start = c
        .state()
        .map_err(|e| client_error(e, a.robot, "GetState"))?;
    let (previews, pick) = crate::select::choose_or_widen(
        &dict,
        &scene,
        &check,
        &plans,
        &start.joints,
        &exec,
        &crate::select::Priors::default(),
        &protograsp::progress::Silent,
    )?;
    let (plan, opening) = crate::select::executed_plan(&previews, pick, &plans)?;
    exec.opening = opening;
    let preview = pick.map(|i| {
        serde_json::json!({
            "candidates": previews.len(),
            "chosen": i,
            "expected": outcome_name(previews[i].outcome),
            "reason": previews[i].reason,
        })
    });
    let ex = execute(&mut c, a.robot, &plan, Some(&check), &exec)?;
    let exec_s = t1.elapsed().as_secs_f64();
    let outcome = ex.outcome.map(outcome_name);
    let text = if a.json {
        serde_json::json!({
            "outcome": outcome,
            "plan": plan,
            "preview": preview,
            "pregrasp_joints": ex.pregrasp,
            "pregrasp_distance": ex.pregrasp_distance,
            "pregrasp_direction": ex.pregrasp_direction,
            "grasp_joints": ex.grasp,
            "moves": ex.approach,
            "closing_lift": ex.closing_lift,
            "grip_force": exec.force,
            "opening_deg": exec.opening.to_degrees(),
            "lift": exec.lift,
            "robot": state_json(&ex.state),
            "steps": ex.log,
            "seconds": {"plan": plan_s, "execute": exec_s},
        })
        .to_string()
    } else {
        format!(
            "plan: prototype #{} ({}), score {:.3}\n{}\noutcome: {}",
            plan.prototype,
            plan.preshape.name(),
            plan.score,
            ex.log.join("\n"),
            outcome.unwrap_or("not reported by the robot")
        )
    };
    writeln!(out, "{text}").map_err(|e| Error::new(ErrorKind::Io, e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use firmware_sim::controller::Config;
    use firmware_sim::host::Sim;
    use std::net::TcpListener;

    fn server() -> (Sim, String) {
        let sim = Sim::start(Config::default(), None);
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = format!("tcp://{}", l.local_addr().unwrap());
        sim.serve_tcp(l);
        (sim, addr)
    }

    #[test]
    fn addresses() {
        assert_eq!(
            Address::parse("tcp://127.0.0.1:7000").unwrap(),
            Address::Tcp("127.0.0.1:7000".into())
        );
        assert_eq!(
            Address::parse("localhost:7000").unwrap(),
            Address::Tcp("localhost:7000".into())
        );
        assert_eq!(
            Address::parse("serial:///dev/pts/3").unwrap(),
            Address::Serial("/dev/pts/3".into())
        );
        for bad in [
            "tcp://nohost",
            "udp://1.2.3.4:5",
            "serial://dev",
            "",
            "tcp://:80",
            "1.2.3.4:99999",
        ] {
            assert!(Address::parse(bad).is_err(), "{bad}");
        }
        assert!(parse_joints("1,2,3").is_err());
        assert!(parse_joints("0,0,0,0,0,0,nan").is_err());
        assert_eq!(parse_joints("0,0.5,0,-1,0,1,0").unwrap()[1], 0.5);
    }

    #[test]
    fn state_and_move_joints_against_an_in_process_server() {
        let (sim, addr) = server();
        let conn = Connection::default();
        let mut out = Vec::new();
        state(&addr, &conn, true, &mut out).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
        assert_eq!(v["joints"].as_array().unwrap().len(), DOF);
        assert_eq!(v["mode"], "Idle");
        assert_eq!(v["grasp"], serde_json::Value::Null);
        // A move within the limits, waited for.
        let mut out = Vec::new();
        move_joints(
            &addr,
            &conn,
            "0.1,0.6,0,-1.4,0,1.1,0",
            2.0,
            true,
            true,
            &mut out,
        )
        .unwrap();
        let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
        assert!((v["joints"][0].as_f64().unwrap() - 0.1).abs() < 1e-9, "{v}");
        // Joint 2 beyond its 120 degree limit: refused, and the message names the limit.
        let e = move_joints(
            &addr,
            &conn,
            "0,2.5,0,-1.4,0,1.1,0",
            1.0,
            true,
            false,
            &mut Vec::new(),
        )
        .unwrap_err();
        let m = e.to_string();
        assert!(
            m.contains("refused") && m.contains("joint 2 (iiwa_joint_2)") && m.contains("2.0944"),
            "{m}"
        );
        // Too fast.
        let e = move_joints(
            &addr,
            &conn,
            "0,0.6,0,-1.4,0,1.1,0",
            50.0,
            false,
            false,
            &mut Vec::new(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("velocity limit"), "{e}");
        // The finger opening (protocol 2): out of range is refused by name, in range is set.
        let mut c = connect(&Address::parse(&addr).unwrap(), &conn).unwrap();
        let e = c.set_preshape_opening(Preshape::Parallel, 1.6).unwrap_err();
        let m = client_error(e, &addr, "SetPreshapeOpening").to_string();
        assert!(m.contains("finger opening (rad) 1.6 is outside"), "{m}");
        c.set_preshape_opening(Preshape::Cylindric, 1.0).unwrap();
        assert_eq!(c.state().unwrap().hand.preshape, Preshape::Cylindric);
        sim.shutdown();
    }

    #[test]
    fn unreachable_robot_is_reported() {
        // A port nobody listens on (bound then closed).
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = format!("tcp://{}", l.local_addr().unwrap());
        drop(l);
        let conn = Connection {
            timeout: Duration::from_millis(100),
            retries: 1,
            connect_attempts: 2,
        };
        let e = state(&addr, &conn, false, &mut Vec::new()).unwrap_err();
        assert!(e.to_string().contains("unreachable"), "{e}");
        // A listener that never answers: timeouts and retries, then a clear message.
        let l = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = format!("tcp://{}", l.local_addr().unwrap());
        let e = state(&addr, &conn, false, &mut Vec::new()).unwrap_err();
        assert!(e.to_string().contains("did not answer"), "{e}");
        drop(l);
    }
}
