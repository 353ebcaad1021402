//! The robot-side controller: sessions, replay protection, validation, the state machine and
//! the watchdog. No heap: everything lives in fixed arrays (`heapless` for the reply cache).
//!
//! # State machine
//!
//! | mode | entered by | accepts (besides `GetState`, `Heartbeat`, `Stop`, `ClearFault`) |
//! |---|---|---|
//! | `Idle` | start, end of a move or `Stop` with the hand open, `OpenHand`, `ClearFault` | `MoveJoints`, `SetPreshape`, `SetPreshapeOpening` (0-80 degrees), `CloseHand`, `OpenHand`, `Lift` |
//! | `Moving` | `MoveJoints`, `Lift` | `MoveJoints` (re-target, same session), `SetPreshape`, `SetPreshapeOpening` (hand open) |
//! | `Grasping` | `CloseHand` | `OpenHand` |
//! | `Holding` | fingers stalled or fully closed, end of a move or `Stop` with the hand closed | `MoveJoints`, `OpenHand`, `Lift` |
//! | `Fault` | watchdog, hardware fault | `ClearFault` only |
//!
//! Anything else is refused with [`ErrorCode::InvalidState`]. While a motion runs (`Moving`,
//! `Grasping`) it belongs to the session that started it: motion commands from other sessions
//! get [`ErrorCode::Busy`]; `Stop` is accepted from anyone.
//!
//! # Watchdog
//!
//! While a motion runs, its owner session must send a valid frame (any new or retried request;
//! stale replays do not count) at least every [`Config::watchdog_us`]. Otherwise the arm holds
//! its current setpoint, the hand freezes, and the controller enters `Fault` with
//! [`FaultCause::Watchdog`] (chosen over `Idle` so a host that comes back learns that its
//! command was cut short); `ClearFault` returns to `Idle` or `Holding`. An idle or holding arm
//! has nothing to stop, so a silent host is not a fault then.

use crate::limits::Limits;
use crate::robot::Robot;
use heapless::Vec;
use protograsp::kinematics::sdh::DEFAULT_OPENING;
use protograsp::wire::{
    decode_payload, encode_frame, seq_newer, Ack, CommandKind, ErrorCode, FaultCause, Field, Frame,
    HandMotion, Hello, Mode, Preshape, Request, Response, RobotState, Welcome, DOF, MAX_FRAME_LEN,
    MIN_PROTOCOL_VERSION, PROTOCOL_VERSION,
};

/// Number of host sessions remembered at once (least recently heard is forgotten first).
pub const MAX_SESSIONS: usize = 8;

/// Controller settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Config {
    /// The limits every command is checked against.
    pub limits: Limits,
    /// Watchdog timeout, microseconds.
    pub watchdog_us: u64,
    /// Control period, microseconds.
    pub cycle_us: u64,
    /// Most control cycles one [`Controller::tick`] runs to catch up; time beyond that is
    /// dropped (the motion slows down instead of jumping).
    pub max_catch_up: u32,
}

impl Default for Config {
    /// URDF limits, 500 ms watchdog, 1 kHz control, catch up at most 1 s at once.
    fn default() -> Self {
        Config {
            limits: Limits::urdf(),
            watchdog_us: 500_000,
            cycle_us: 1_000,
            max_catch_up: 1_000,
        }
    }
}

#[derive(Debug, Clone)]
struct Session {
    active: bool,
    client_id: u64,
    version: u8,
    last_seq: u32,
    last_heard_us: u64,
    reply: Vec<u8, MAX_FRAME_LEN>,
}

impl Session {
    const EMPTY: Session = Session {
        active: false,
        client_id: 0,
        version: PROTOCOL_VERSION,
        last_seq: 0,
        last_heard_us: 0,
        reply: Vec::new(),
    };
}

/// Per-link state: which session a connection or serial line speaks for. One per link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkSession {
    bound: Option<(u8, u64)>,
}

impl LinkSession {
    /// A link that has not said `Hello` yet.
    pub const fn new() -> Self {
        LinkSession { bound: None }
    }
    /// The client id of the session this link speaks for.
    pub fn client_id(&self) -> Option<u64> {
        self.bound.map(|(_, id)| id)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct JointMotion {
    start: [f64; DOF],
    target: [f64; DOF],
    t0_us: u64,
    duration_us: u64,
}

/// Counters for diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Intact frames handled.
    pub frames: u32,
    /// Frames dropped by the decoders (reported through [`Controller::note_bad_frame`]).
    pub bad_frames: u32,
    /// Requests answered from the reply cache.
    pub replays: u32,
    /// Requests refused.
    pub refused: u32,
    /// Commands executed.
    pub executed: u32,
}

/// The robot-side controller, generic over the hardware.
#[derive(Debug)]
pub struct Controller<R: Robot> {
    robot: R,
    cfg: Config,
    mode: Mode,
    fault: Option<FaultCause>,
    motion: Option<JointMotion>,
    setpoint: [f64; DOF],
    gripping: bool,
    owner: Option<u8>,
    now_us: u64,
    wall_lag_us: u64,
    sessions: [Session; MAX_SESSIONS],
    stats: Stats,
}

fn ack(command: CommandKind, mode: Mode, eta_us: u64) -> Response {
    Response::Ack(Ack {
        command,
        mode,
        eta_ms: u32::try_from(eta_us.div_ceil(1000)).unwrap_or(u32::MAX),
    })
}

/// `value` finite and in `[lo, hi]`, or the error naming `field`.
fn in_range(field: Field, value: f64, (lo, hi): (f64, f64)) -> Result<(), ErrorCode> {
    if !value.is_finite() {
        return Err(ErrorCode::NonFinite { field });
    }
    if !(lo..=hi).contains(&value) {
        return Err(ErrorCode::OutOfRange {
            field,
            value,
            min: lo,
            max: hi,
        });
    }
    Ok(())
}

fn err(code: ErrorCode) -> Response {
    Response::Error(code)
}

impl<R: Robot> Controller<R> {
    /// A controller in `Idle` holding the arm where it is.
    pub fn new(mut robot: R, cfg: Config) -> Self {
        let q = robot.read_joints();
        let mut cfg = cfg;
        cfg.cycle_us = cfg.cycle_us.max(1);
        Controller {
            robot,
            cfg,
            mode: Mode::Idle,
            fault: None,
            motion: None,
            setpoint: q,
            gripping: false,
            owner: None,
            now_us: 0,
            wall_lag_us: 0,
            sessions: [Session::EMPTY; MAX_SESSIONS],
            stats: Stats::default(),
        }
    }

    /// The hardware.
    pub fn robot(&self) -> &R {
        &self.robot
    }
    /// The hardware, mutably (simulators: to place objects, inject faults).
    pub fn robot_mut(&mut self) -> &mut R {
        &mut self.robot
    }
    /// The settings.
    pub fn config(&self) -> &Config {
        &self.cfg
    }
    /// Current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }
    /// Controller time, microseconds (advanced only by control cycles).
    pub fn now_us(&self) -> u64 {
        self.now_us
    }
    /// Diagnostic counters.
    pub fn stats(&self) -> Stats {
        self.stats
    }
    /// Count a frame that a link's decoder dropped (shown in `RobotState::bad_frames`).
    pub fn note_bad_frame(&mut self) {
        self.stats.bad_frames = self.stats.bad_frames.saturating_add(1);
    }

    /// Snapshot of the robot.
    pub fn state(&mut self) -> RobotState {
        RobotState {
            mode: self.mode,
            fault: self.fault,
            joints: self.robot.read_joints(),
            target: self.motion.map_or(self.setpoint, |m| m.target),
            hand: self.robot.hand(),
            grasp: self.robot.grasp_outcome(),
            uptime_ms: self.now_us / 1000,
            bad_frames: self.stats.bad_frames,
        }
    }

    /// Run the control cycles due up to `now_us` (a monotonic clock in microseconds; the
    /// controller's own time advances by whole cycles and at most
    /// [`Config::max_catch_up`] cycles per call).
    pub fn tick(&mut self, now_us: u64) {
        let due = now_us.saturating_sub(self.wall_origin_plus_now()) / self.cfg.cycle_us;
        let run = due.min(u64::from(self.cfg.max_catch_up));
        for _ in 0..run {
            self.cycle();
        }
        if due > run {
            // Drop the time that could not be caught up.
            self.wall_lag_us = self
                .wall_lag_us
                .saturating_add((due - run) * self.cfg.cycle_us);
        }
    }

    fn wall_origin_plus_now(&self) -> u64 {
        self.now_us.saturating_add(self.wall_lag_us)
    }

    fn rest_mode(&self) -> Mode {
        if self.gripping {
            Mode::Holding
        } else {
            Mode::Idle
        }
    }

    /// Halt every motion: the arm holds its current setpoint, the hand freezes.
    fn halt(&mut self) {
        self.motion = None;
        if self.robot.hand().motion != HandMotion::Still {
            self.robot.stop_hand();
        }
        self.owner = None;
    }

    fn enter_fault(&mut self, cause: FaultCause) {
        self.halt();
        self.mode = Mode::Fault;
        self.fault = Some(cause);
    }

    /// One control cycle.
    fn cycle(&mut self) {
        let dt = self.cfg.cycle_us as f64 * 1e-6;
        self.now_us = self.now_us.saturating_add(self.cfg.cycle_us);
        if let Some(m) = self.motion {
            let elapsed = self.now_us.saturating_sub(m.t0_us);
            if elapsed >= m.duration_us {
                self.setpoint = m.target;
                self.motion = None;
                if self.mode == Mode::Moving {
                    self.mode = self.rest_mode();
                    self.owner = None;
                }
            } else {
                let s = elapsed as f64 / m.duration_us as f64;
                for i in 0..DOF {
                    self.setpoint[i] = m.start[i] + (m.target[i] - m.start[i]) * s;
                }
            }
        }
        self.robot.set_joint_targets(&self.setpoint);
        self.robot.cycle(dt);
        if self.mode == Mode::Grasping && self.robot.hand().motion == HandMotion::Still {
            self.mode = Mode::Holding;
            self.owner = None;
        }
        if let Some(code) = self.robot.fault() {
            if self.mode != Mode::Fault {
                self.enter_fault(FaultCause::Hardware(code));
            }
        }
        if matches!(self.mode, Mode::Moving | Mode::Grasping) {
            let heard = self
                .owner
                .and_then(|o| self.sessions.get(usize::from(o)))
                .map_or(0, |s| s.last_heard_us);
            if self.now_us.saturating_sub(heard) > self.cfg.watchdog_us {
                self.enter_fault(FaultCause::Watchdog);
            }
        }
    }

    /// Handle one intact frame received on `link`; writes the reply frame into `out` and
    /// returns its length (0 when there is nothing to send). Never panics, whatever the frame.
    pub fn handle_frame(
        &mut self,
        link: &mut LinkSession,
        frame: &Frame<'_>,
        out: &mut [u8; MAX_FRAME_LEN],
    ) -> usize {
        self.stats.frames = self.stats.frames.saturating_add(1);
        let req = decode_payload::<Request>(frame.payload);
        if let Some(Request::Hello(h)) = req {
            let (version, resp) = self.hello(link, &h);
            return encode_frame(version, frame.seq, &resp, out).unwrap_or(0);
        }
        let slot = match link.bound {
            Some((slot, id))
                if self
                    .sessions
                    .get(usize::from(slot))
                    .is_some_and(|s| s.active && s.client_id == id) =>
            {
                usize::from(slot)
            }
            _ => {
                self.stats.refused = self.stats.refused.saturating_add(1);
                return self.reply(
                    frame.version,
                    frame.seq,
                    &err(ErrorCode::HelloRequired),
                    out,
                );
            }
        };
        let version = self.sessions[slot].version;
        // A request newer than the session's version is not a message of that version.
        let Some(req) = req.filter(|r| frame.version == version && r.since_version() <= version)
        else {
            self.stats.refused = self.stats.refused.saturating_add(1);
            let code = if frame.version == version {
                ErrorCode::Malformed
            } else {
                ErrorCode::UnsupportedVersion {
                    min: MIN_PROTOCOL_VERSION,
                    max: PROTOCOL_VERSION,
                }
            };
            return self.reply(version, frame.seq, &err(code), out);
        };
        let last = self.sessions[slot].last_seq;
        if frame.seq == last && !self.sessions[slot].reply.is_empty() {
            // A retry: the same answer, not a second execution.
            self.sessions[slot].last_heard_us = self.now_us;
            self.stats.replays = self.stats.replays.saturating_add(1);
            let cached = &self.sessions[slot].reply;
            out[..cached.len()].copy_from_slice(cached);
            return cached.len();
        }
        if !seq_newer(frame.seq, last) {
            self.stats.refused = self.stats.refused.saturating_add(1);
            let code = ErrorCode::StaleSequence {
                seq: frame.seq,
                last,
            };
            return self.reply(version, frame.seq, &err(code), out);
        }
        self.sessions[slot].last_heard_us = self.now_us;
        let resp = self.execute(slot, &req);
        if let Response::Error(_) = resp {
            self.stats.refused = self.stats.refused.saturating_add(1);
        } else {
            self.stats.executed = self.stats.executed.saturating_add(1);
        }
        let n = self.reply(version, frame.seq, &resp, out);
        let s = &mut self.sessions[slot];
        s.last_seq = frame.seq;
        s.reply.clear();
        // n <= MAX_FRAME_LEN, the cache's capacity, so this cannot fail.
        let _ = s.reply.extend_from_slice(out.get(..n).unwrap_or(&[]));
        n
    }

    fn reply(
        &self,
        version: u8,
        seq: u32,
        resp: &Response,
        out: &mut [u8; MAX_FRAME_LEN],
    ) -> usize {
        encode_frame(version, seq, resp, out).unwrap_or(0)
    }

    fn hello(&mut self, link: &mut LinkSession, h: &Hello) -> (u8, Response) {
        let lo = h.min_version.max(MIN_PROTOCOL_VERSION);
        let hi = h.max_version.min(PROTOCOL_VERSION);
        if lo > hi {
            self.stats.refused = self.stats.refused.saturating_add(1);
            let code = ErrorCode::UnsupportedVersion {
                min: MIN_PROTOCOL_VERSION,
                max: PROTOCOL_VERSION,
            };
            return (PROTOCOL_VERSION, err(code));
        }
        let found = self
            .sessions
            .iter()
            .position(|s| s.active && s.client_id == h.client_id)
            .or_else(|| self.sessions.iter().position(|s| !s.active))
            .or_else(|| {
                // Forget the least recently heard session that owns no motion.
                let owner = self.owner.map(usize::from);
                self.sessions
                    .iter()
                    .enumerate()
                    .filter(|(i, _)| Some(*i) != owner)
                    .min_by_key(|(_, s)| s.last_heard_us)
                    .map(|(i, _)| i)
            });
        let Some(slot) = found else {
            return (PROTOCOL_VERSION, err(ErrorCode::SessionsFull));
        };
        let now = self.now_us;
        let s = &mut self.sessions[slot];
        if !(s.active && s.client_id == h.client_id) {
            *s = Session::EMPTY;
            s.active = true;
            s.client_id = h.client_id;
        }
        s.version = hi;
        s.last_heard_us = now;
        // slot < MAX_SESSIONS <= 255.
        link.bound = Some((slot as u8, h.client_id));
        let welcome = Welcome {
            version: hi,
            last_seq: s.last_seq,
            max_frame: MAX_FRAME_LEN as u16,
            watchdog_ms: u32::try_from(self.cfg.watchdog_us / 1000).unwrap_or(u32::MAX),
            dof: DOF as u8,
        };
        (hi, Response::Welcome(welcome))
    }

    /// Validate and execute one request for session `slot`.
    fn execute(&mut self, slot: usize, req: &Request) -> Response {
        let kind = req.kind();
        let mine = self.owner.map(usize::from) == Some(slot);
        let busy = matches!(self.mode, Mode::Moving | Mode::Grasping) && !mine;
        match *req {
            Request::Hello(_) => err(ErrorCode::Malformed),
            Request::GetState => Response::State(self.state()),
            Request::Heartbeat => ack(kind, self.mode, 0),
            Request::Stop => {
                self.halt();
                if self.mode != Mode::Fault {
                    self.mode = self.rest_mode();
                }
                ack(kind, self.mode, 0)
            }
            Request::ClearFault => {
                if self.mode == Mode::Fault {
                    if let Some(code) = self.robot.fault() {
                        return err(ErrorCode::Faulted {
                            cause: FaultCause::Hardware(code),
                        });
                    }
                    self.fault = None;
                    self.mode = self.rest_mode();
                }
                ack(kind, self.mode, 0)
            }
            _ if self.mode == Mode::Fault => err(ErrorCode::Faulted {
                cause: self.fault.unwrap_or(FaultCause::Watchdog),
            }),
            _ if busy => err(ErrorCode::Busy { command: kind }),
            Request::MoveJoints {
                target,
                max_velocity,
            } => {
                if let Err(code) = self.check_targets(&target) {
                    return err(code);
                }
                if !matches!(self.mode, Mode::Idle | Mode::Holding | Mode::Moving) {
                    return err(ErrorCode::InvalidState {
                        command: kind,
                        mode: self.mode,
                    });
                }
                match self.check_velocity(&target, max_velocity) {
                    Err(code) => err(code),
                    Ok(duration_us) => self.start_motion(slot, kind, target, duration_us),
                }
            }
            Request::SetPreshape(p) => self.set_preshape(kind, p, DEFAULT_OPENING),
            Request::SetPreshapeOpening { preshape, opening } => {
                if let Err(code) = in_range(Field::Opening, opening, self.cfg.limits.opening) {
                    return err(code);
                }
                self.set_preshape(kind, preshape, opening)
            }
            Request::CloseHand { force } => {
                if let Err(code) = in_range(Field::Force, force, self.cfg.limits.force) {
                    return err(code);
                }
                if self.mode != Mode::Idle {
                    return err(ErrorCode::InvalidState {
                        command: kind,
                        mode: self.mode,
                    });
                }
                self.robot.close_hand(force);
                self.gripping = true;
                self.mode = Mode::Grasping;
                self.owner = Some(slot as u8);
                ack(kind, self.mode, 0)
            }
            Request::OpenHand => {
                if !matches!(self.mode, Mode::Idle | Mode::Holding | Mode::Grasping) {
                    return err(ErrorCode::InvalidState {
                        command: kind,
                        mode: self.mode,
                    });
                }
                self.robot.open_hand();
                self.gripping = false;
                self.mode = Mode::Idle;
                self.owner = None;
                ack(kind, self.mode, 0)
            }
            Request::Lift { distance } => self.lift(slot, kind, distance),
        }
    }

    fn set_preshape(&mut self, kind: CommandKind, p: Preshape, opening: f64) -> Response {
        let hand = self.robot.hand();
        let open = !self.gripping && hand.closure <= 1e-6;
        if !matches!(self.mode, Mode::Idle | Mode::Moving) || !open {
            return err(ErrorCode::InvalidState {
                command: kind,
                mode: self.mode,
            });
        }
        self.robot.set_preshape(p, opening);
        ack(kind, self.mode, 0)
    }

    fn lift(&mut self, slot: usize, kind: CommandKind, distance: f64) -> Response {
        let lim = self.cfg.limits;
        if !distance.is_finite() {
            return err(ErrorCode::NonFinite {
                field: Field::Distance,
            });
        }
        if !(distance > 0.0 && distance <= lim.max_lift) {
            return err(ErrorCode::OutOfRange {
                field: Field::Distance,
                value: distance,
                min: 0.0,
                max: lim.max_lift,
            });
        }
        if !matches!(self.mode, Mode::Idle | Mode::Holding) {
            return err(ErrorCode::InvalidState {
                command: kind,
                mode: self.mode,
            });
        }
        let from = self.setpoint;
        let Some(target) = self.robot.lift_target(&from, distance) else {
            return err(ErrorCode::Unsupported { command: kind });
        };
        if let Err(code) = self.check_targets(&target) {
            return err(code);
        }
        // As slow as the lift speed asks, and never faster than any joint may go.
        let mut secs = distance / lim.lift_speed.max(1e-6);
        for i in 0..DOF {
            let dq = libm::fabs(target[i] - from[i]);
            secs = secs.max(dq / lim.velocity[i].max(1e-9));
        }
        self.start_motion(slot, kind, target, secs_to_us(secs))
    }

    fn start_motion(
        &mut self,
        slot: usize,
        kind: CommandKind,
        target: [f64; DOF],
        duration_us: u64,
    ) -> Response {
        self.motion = Some(JointMotion {
            start: self.setpoint,
            target,
            t0_us: self.now_us,
            duration_us: duration_us.max(1),
        });
        self.mode = Mode::Moving;
        self.owner = Some(slot as u8);
        ack(kind, self.mode, duration_us)
    }

    fn check_targets(&self, target: &[f64; DOF]) -> Result<(), ErrorCode> {
        for (i, (&v, &(lower, upper))) in target
            .iter()
            .zip(self.cfg.limits.position.iter())
            .enumerate()
        {
            let joint = i as u8;
            if !v.is_finite() {
                return Err(ErrorCode::NonFinite {
                    field: Field::Target(joint),
                });
            }
            if !(v >= lower && v <= upper) {
                return Err(ErrorCode::JointLimit {
                    joint,
                    value: v,
                    lower,
                    upper,
                });
            }
        }
        Ok(())
    }

    /// Check the velocity cap against every moving joint; returns the move's duration.
    fn check_velocity(&self, target: &[f64; DOF], v: f64) -> Result<u64, ErrorCode> {
        let lim = &self.cfg.limits.velocity;
        if !v.is_finite() {
            return Err(ErrorCode::NonFinite {
                field: Field::MaxVelocity,
            });
        }
        let slowest = lim.iter().copied().fold(f64::INFINITY, f64::min);
        if v <= 0.0 {
            return Err(ErrorCode::OutOfRange {
                field: Field::MaxVelocity,
                value: v,
                min: 0.0,
                max: slowest,
            });
        }
        let mut longest = 0.0f64;
        for i in 0..DOF {
            let dq = libm::fabs(target[i] - self.setpoint[i]);
            if dq > 0.0 && v > lim[i] {
                return Err(ErrorCode::VelocityLimit {
                    joint: i as u8,
                    value: v,
                    bound: lim[i],
                });
            }
            longest = longest.max(dq);
        }
        Ok(secs_to_us(longest / v))
    }
}

fn secs_to_us(s: f64) -> u64 {
    let us = libm::ceil(s * 1e6);
    if us.is_finite() && us > 0.0 {
        if us >= u64::MAX as f64 {
            u64::MAX
        } else {
            us as u64
        }
    } else {
        0
    }
}
