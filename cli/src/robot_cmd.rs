//! The host side of the command layer: `protograsp robot state`, `protograsp robot
//! move-joints` and `protograsp grasp` (plan on a snapshot, then approach, close, lift and
//! report over the wire protocol), plus the grasp executor that `evaluate` shares.
//!
//! Robots are named `tcp://HOST:PORT` (or plain `HOST:PORT`) and `serial:///dev/...`. Every
//! request is retried with the same sequence number on a timeout (the robot answers a retry
//! from its reply cache, never executing twice); connecting is retried too. Refusals are
//! reported with the limit they name (joint, value, bound).

use protograsp::fit::GraspPlan;
use protograsp::plan::{GraspChoice, MotionOptions, MotionPlan};
use protograsp::wire::client::{Client, ClientConfig, ClientError, Link};
use protograsp::wire::{
    ErrorCode, Field, GraspOutcome, HandMotion, Mode, Preshape, RobotState, DOF,
};
use protograsp::{Error, ErrorKind};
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
/// feeds the watchdog); fails on a fault or after `max_robot_ms` of robot time. Time is the
/// robot's (its `uptime_ms`), not the host's: an in-process robot on a virtual clock may take
/// any wall time per cycle (a loaded machine, the engine grading a grasp). Only a robot whose
/// clock stops advancing for four times `max_robot_ms` plus 10 s of wall time is given up on.
pub fn wait_still<L: Link>(
    c: &mut Client<L>,
    robot: &str,
    what: &str,
    poll: Duration,
    max_robot_ms: u64,
) -> Result<RobotState, Error> {
    let stall = Duration::from_millis(max_robot_ms.saturating_mul(4)) + Duration::from_secs(10);
    wait_still_with(c, robot, what, poll, max_robot_ms, stall)
}

/// [`wait_still`] giving up when the robot's clock has not advanced for `stall` of wall time.
fn wait_still_with<L: Link>(
    c: &mut Client<L>,
    robot: &str,
    what: &str,
    poll: Duration,
    max_robot_ms: u64,
    stall: Duration,
) -> Result<RobotState, Error> {
    let mut start = None;
    let mut progress: Option<(u64, Instant)> = None;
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
        // Wall time counts only while the robot's clock stands still.
        let stalled = match progress {
            Some((u, at)) if u == s.uptime_ms => at.elapsed() > stall,
            _ => {
                progress = Some((s.uptime_ms, Instant::now()));
                false
            }
        };
        if s.uptime_ms.saturating_sub(t0) > max_robot_ms || stalled {
            let _ = c.stop();
            return Err(Error::new(
                ErrorKind::Io,
                format!(
                    "robot {robot}: {what} did not finish within {max_robot_ms} ms{} (stopped)",
                    if stalled { " (its clock stopped)" } else { "" }
                ),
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
    /// Which mirror plane completes the preview's perceived object.
    pub back: protograsp::snapshot::complete::Completion,
}

impl ExecOptions {
    /// The planning part of these options (everything but the polling).
    pub fn motion(&self) -> MotionOptions {
        MotionOptions {
            pregrasp: self.pregrasp,
            velocity: self.velocity,
            approach_velocity: self.approach_velocity,
            force: self.force,
            lift: self.lift,
            seed: self.seed,
            opening: self.opening,
        }
    }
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
            back: protograsp::snapshot::complete::Completion::Prior,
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
    pub pregrasp_direction: String,
    /// The grasp joints used (the plan's, or re-solved; see
    /// [`protograsp::plan::plan_motion`]).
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

/// Execute `plan` on the robot behind `c` by sending what `motion` says and nothing else
/// (see [`protograsp::plan::plan_motion`]): open the hand if needed, set the preshape and
/// opening, the moves (hover, pre-grasp, approach), close with the motion's grip force, lift,
/// and read the outcome.
pub fn execute<L: Link>(
    c: &mut Client<L>,
    robot: &str,
    plan: &GraspPlan,
    motion: &MotionPlan,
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
    c.set_preshape_opening(preshape, motion.opening)
        .map_err(|e| client_error(e, robot, "SetPreshapeOpening"))?;
    if (motion.opening - protograsp::kinematics::sdh::DEFAULT_OPENING).abs() > 1e-9 {
        log.push(format!(
            "fingers opened {:.0} degrees",
            motion.opening.to_degrees()
        ));
    }
    for m in &motion.moves {
        let a = c
            .move_joints(m.q, m.velocity)
            .map_err(|e| client_error(e, robot, "MoveJoints"))?;
        w(c, "a move", a.eta_ms)?;
    }
    log.push(format!("{} moves to the grasp", motion.moves.len()));
    c.close_hand(motion.force)
        .map_err(|e| client_error(e, robot, "CloseHand"))?;
    let s = w(c, "CloseHand", 5_000)?;
    log.push(format!(
        "closed at {:.3} with {} N",
        s.hand.closure, motion.force
    ));
    // A lift the robot cannot plan (a joint limit on the way) is retried shorter.
    let mut lifted = None;
    let mut last = None;
    for h in [motion.lift, 0.75 * motion.lift, 0.5 * motion.lift] {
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
            // The robot's own lift planner refused: the planned lift's joint moves (within
            // the limits, checked by the planner).
            let err = last.unwrap_or_else(|| Error::new(ErrorKind::Io, "Lift refused"));
            if motion.lift_path.is_empty() {
                return Err(err);
            }
            let mut st = s;
            for q in &motion.lift_path {
                let a = c
                    .move_joints(*q, o.approach_velocity)
                    .map_err(|e| client_error(e, robot, "MoveJoints (lift)"))?;
                st = w(c, "the lift", a.eta_ms)?;
            }
            log.push(format!(
                "Lift refused by the robot; lifted {:.0} mm by joint moves",
                motion.lift * 1e3
            ));
            st
        }
    };
    let moves = motion.moves.iter().map(|m| m.q).collect();
    Ok(Execution {
        outcome: state.grasp,
        pregrasp: motion.pregrasp,
        pregrasp_distance: motion.pregrasp_distance,
        pregrasp_direction: motion.pregrasp_direction.clone(),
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
    /// The object to grasp: a point `x,y,z` near it, base frame.
    pub target: Option<&'a str>,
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
    let scene = protograsp::fit::prepare_snapshot(
        &cloud,
        camera,
        &protograsp::snapshot::PrepareParams::default(),
    )
    .map_err(|e| e.context(a.snapshot.display()))?;
    let mut c = connect(&addr, &a.conn)?;
    let start = c
        .state()
        .map_err(|e| client_error(e, a.robot, "GetState"))?;
    let bar = crate::progress::Bar::new(a.quiet || a.json);
    let robot = protograsp::plan::Robot::iiwa7_sdh()?;
    let choice = protograsp::plan::plan(
        &scene,
        &dict,
        &robot,
        &start.joints,
        &protograsp::plan::PlanOptions {
            target: a.target.map(parse_point).transpose()?,
            ..plan_options(&a.exec, a.seed, protograsp::plan::Selection::Preview)
        },
        &bar,
    )
    .map_err(|e| e.context(a.snapshot.display()))?;
    bar.finish();
    let plan_s = t0.elapsed().as_secs_f64();
    let (plan, motion) = match choice.executable() {
        Ok(x) => x,
        // The planner expects every candidate to fail: the robot is not moved, and the
        // verdict with its reasons is the result.
        Err(e) => {
            let text = if a.json {
                with_choice(
                    &choice,
                    serde_json::json!({
                        "outcome": "no_grasp",
                        "reasons": choice.reasons,
                        "seconds": {"plan": plan_s},
                    }),
                )?
            } else {
                format!("outcome: no_grasp (the robot was not moved)\n{e}")
            };
            return writeln!(out, "{text}").map_err(|e| Error::new(ErrorKind::Io, e.to_string()));
        }
    };
    let t1 = Instant::now();
    let ex = execute(&mut c, a.robot, plan, motion, &a.exec)?;
    let exec_s = t1.elapsed().as_secs_f64();
    let outcome = ex.outcome.map(outcome_name);
    let text = if a.json {
        let rest = serde_json::json!({
            "outcome": outcome,
            "plan": plan,
            "preview": choice.chosen.map(|i| serde_json::json!({
                "candidates": choice.candidates.len(),
                "chosen": i,
                "expected": choice.expected.map(outcome_name),
                "reason": choice.candidates[i].preview.reason,
            })),
            "pregrasp_joints": ex.pregrasp,
            "pregrasp_distance": ex.pregrasp_distance,
            "pregrasp_direction": ex.pregrasp_direction,
            "grasp_joints": ex.grasp,
            "moves": ex.approach,
            "closing_lift": ex.closing_lift,
            "grip_force": motion.force,
            "opening_deg": motion.opening.to_degrees(),
            "lift": motion.lift,
            "robot": state_json(&ex.state),
            "steps": ex.log,
            "seconds": {"plan": plan_s, "execute": exec_s},
        });
        with_choice(&choice, rest)?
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

/// A point `x,y,z` (metres) of `--target` (`grasp` and `plan`).
pub fn parse_point(s: &str) -> Result<[f64; 3], Error> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| Error::param(format!("--target {s:?}: {e}")))?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([x, y, z]),
        _ => Err(Error::param(format!(
            "--target {s:?}: expected three finite numbers x,y,z"
        ))),
    }
}

/// The planner's options from the CLI's execution settings.
pub fn plan_options(
    exec: &ExecOptions,
    seed: u64,
    select: protograsp::plan::Selection,
) -> protograsp::plan::PlanOptions {
    protograsp::plan::PlanOptions {
        seed,
        motion: exec.motion(),
        priors: protograsp::plan::Priors {
            back: exec.back,
            ..Default::default()
        },
        select,
        search: protograsp::plan::Search::DEFAULT,
        target: None,
    }
}

/// The JSON object `{"choice": CHOICE, ...rest}`, where CHOICE is byte for byte
/// `serde_json::to_string(choice)` (what the browser prints for the same inputs).
pub fn with_choice(choice: &GraspChoice, rest: serde_json::Value) -> Result<String, Error> {
    let c = serde_json::to_string(choice)
        .map_err(|e| Error::new(ErrorKind::Format, format!("plan JSON: {e}")))?;
    let r = rest.to_string();
    let inner = r
        .strip_prefix('{')
        .and_then(|r| r.strip_suffix('}'))
        .unwrap_or("");
    Ok(if inner.is_empty() {
        format!("{{\"choice\":{c}}}")
    } else {
        format!("{{\"choice\":{c},{inner}}}")
    })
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

    /// The in-process robot on a virtual clock: `step` of robot time per request.
    fn mem_client(step: Duration) -> Client<crate::evaluate::MemLink> {
        let ctl = firmware_sim::controller::Controller::new(
            firmware_sim::sim::SimRobot::with_judge(protograsp::kinematics::HOME, None),
            firmware_sim::controller::Config::default(),
        );
        let mut c = Client::new(
            crate::evaluate::MemLink::new(ctl, step),
            ClientConfig::default(),
        );
        c.hello().unwrap();
        c
    }

    #[test]
    fn waits_count_robot_time_not_wall_time() {
        // A move of about a robot second, waited for with no wall-time allowance at all: the
        // robot's clock advances with every poll, so the wait ends when the move does.
        let mut c = mem_client(Duration::from_millis(5));
        let mut q = protograsp::kinematics::HOME;
        q[0] += 0.5;
        let ack = c.move_joints(q, 0.5).unwrap();
        let s = wait_still_with(
            &mut c,
            "mem",
            "MoveJoints",
            Duration::ZERO,
            u64::from(ack.eta_ms) + 5_000,
            Duration::ZERO,
        )
        .unwrap();
        assert!((s.joints[0] - q[0]).abs() < 1e-6, "{:?}", s.joints);
        assert!(s.uptime_ms >= u64::from(ack.eta_ms), "{}", s.uptime_ms);
        // The same move with too little robot time is stopped and says so.
        let mut c = mem_client(Duration::from_millis(5));
        c.move_joints(q, 0.5).unwrap();
        let e = wait_still_with(
            &mut c,
            "mem",
            "MoveJoints",
            Duration::ZERO,
            100,
            Duration::MAX,
        )
        .unwrap_err();
        assert!(
            e.to_string().contains("did not finish within 100 ms"),
            "{e}"
        );
        // A robot whose clock stands still (1 us per request: the millisecond uptime stays
        // the same for a thousand polls) is given up on after the wall-time allowance.
        let mut c = mem_client(Duration::from_micros(1));
        c.move_joints(q, 0.5).unwrap();
        let e = wait_still_with(
            &mut c,
            "mem",
            "MoveJoints",
            Duration::ZERO,
            60_000,
            Duration::ZERO,
        )
        .unwrap_err();
        assert!(e.to_string().contains("its clock stopped"), "{e}");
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
