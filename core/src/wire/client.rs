//! Host-side client of the command layer (std only).
//!
//! [`Client`] speaks the protocol over any [`Link`] (a `Read + Write` byte stream whose reads
//! can time out): a TCP stream, a serial port, an in-memory pipe. Each request is sent as one
//! frame, stop-and-wait: the client waits up to [`ClientConfig::timeout`] for the reply with
//! the same sequence number and, when none comes, sends the *same* frame again (same sequence
//! number, so the robot answers from its reply cache instead of executing twice), up to
//! [`ClientConfig::retries`] times.
//!
//! ```no_run
//! use protograsp::wire::client::{Client, ClientConfig};
//! let mut robot = Client::connect_tcp("127.0.0.1:7000", ClientConfig::default())?;
//! let ack = robot.move_joints([0.0, 0.5, 0.0, -1.0, 0.0, 0.8, 0.0], 0.5)?;
//! let state = robot.wait_until_still(std::time::Duration::from_secs(10))?;
//! # let _ = (ack, state);
//! # Ok::<(), protograsp::wire::client::ClientError>(())
//! ```

use super::{
    decode_payload, encode_frame, Ack, CommandKind, EncodeError, ErrorCode, Event, FrameDecoder,
    HandMotion, Hello, Mode, Preshape, Request, Response, RobotState, Welcome, DOF, MAX_FRAME_LEN,
    MIN_PROTOCOL_VERSION, PROTOCOL_VERSION,
};
use std::fmt;
use std::io::{self, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

/// A byte stream the client can talk over: `Read + Write` whose reads can be bounded in time.
pub trait Link: Read + Write {
    /// Make the next reads return (with `WouldBlock` or `TimedOut`) after at most `timeout`.
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()>;
}

impl Link for TcpStream {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        TcpStream::set_read_timeout(self, Some(timeout.max(Duration::from_micros(1))))
    }
}

/// Wrap any `Read + Write` whose reads return by themselves (a non-blocking stream, a serial
/// port configured with its own read timeout) as a [`Link`]; the client then checks its
/// deadlines between reads.
#[derive(Debug)]
pub struct Untimed<T>(pub T);

impl<T: Read> Read for Untimed<T> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        self.0.read(buf)
    }
}
impl<T: Write> Write for Untimed<T> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.0.flush()
    }
}
impl<T: Read + Write> Link for Untimed<T> {
    fn set_read_timeout(&mut self, _timeout: Duration) -> io::Result<()> {
        Ok(())
    }
}

/// Client settings.
#[derive(Debug, Clone, Copy)]
pub struct ClientConfig {
    /// How long to wait for each reply before resending.
    pub timeout: Duration,
    /// How many times a request is resent (with the same sequence number) before giving up.
    pub retries: u32,
    /// Session identifier sent in `Hello`; reuse it to resume a session after reconnecting.
    pub client_id: u64,
}

impl Default for ClientConfig {
    /// 250 ms per attempt, 3 retries, a random client id.
    fn default() -> Self {
        ClientConfig {
            timeout: Duration::from_millis(250),
            retries: 3,
            client_id: random_client_id(),
        }
    }
}

/// A client id that differs between processes and calls.
pub fn random_client_id() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u32(std::process::id());
    if let Ok(t) = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH) {
        h.write_u128(t.as_nanos());
    }
    h.finish()
}

/// What went wrong talking to the robot.
#[derive(Debug)]
pub enum ClientError {
    /// No connection could be made.
    Unreachable {
        /// The address tried.
        addr: String,
        /// The last connection error.
        source: io::Error,
    },
    /// The link failed.
    Io(io::Error),
    /// The robot closed the link.
    Disconnected,
    /// No reply after every retry.
    Timeout {
        /// Sequence number of the unanswered request.
        seq: u32,
        /// Frames sent.
        attempts: u32,
        /// Time spent.
        waited: Duration,
    },
    /// The robot refused the request.
    Refused(ErrorCode),
    /// The robot answered with a response that does not fit the request.
    Unexpected {
        /// What was asked.
        request: &'static str,
        /// What came back.
        response: Box<Response>,
    },
    /// The request could not be encoded.
    Encode(EncodeError),
}

impl fmt::Display for ClientError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ClientError::Unreachable { addr, source } => {
                write!(f, "robot unreachable at {addr}: {source}")
            }
            ClientError::Io(e) => write!(f, "link error: {e}"),
            ClientError::Disconnected => write!(f, "the robot closed the connection"),
            ClientError::Timeout {
                seq,
                attempts,
                waited,
            } => write!(
                f,
                "no reply to request {seq} after {attempts} attempts ({:.0} ms): robot unreachable",
                waited.as_secs_f64() * 1e3
            ),
            ClientError::Refused(code) => write!(f, "robot refused: {code}"),
            ClientError::Unexpected { request, response } => {
                write!(f, "unexpected reply to {request}: {response:?}")
            }
            ClientError::Encode(e) => write!(f, "cannot encode request: {e}"),
        }
    }
}

impl std::error::Error for ClientError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            ClientError::Unreachable { source, .. } => Some(source),
            ClientError::Io(e) => Some(e),
            _ => None,
        }
    }
}

impl From<io::Error> for ClientError {
    fn from(e: io::Error) -> Self {
        ClientError::Io(e)
    }
}

/// The host side of the command layer.
#[derive(Debug)]
pub struct Client<L: Link> {
    link: L,
    cfg: ClientConfig,
    dec: FrameDecoder,
    next_seq: u32,
    version: u8,
    welcome: Option<Welcome>,
    pending: Option<(u32, Request)>,
    flush_first: bool,
    rx: [u8; 512],
}

impl Client<TcpStream> {
    /// Connect over TCP (with `TCP_NODELAY`), say `Hello` and return the ready client.
    pub fn connect_tcp(
        addr: impl ToSocketAddrs + fmt::Display,
        cfg: ClientConfig,
    ) -> Result<Self, ClientError> {
        let name = addr.to_string();
        let unreachable = |source| ClientError::Unreachable {
            addr: name.clone(),
            source,
        };
        let mut last = io::Error::new(io::ErrorKind::NotFound, "address resolves to nothing");
        for a in addr.to_socket_addrs().map_err(unreachable)? {
            match TcpStream::connect_timeout(&a, cfg.timeout.max(Duration::from_millis(1))) {
                Ok(s) => {
                    s.set_nodelay(true)?;
                    s.set_write_timeout(Some(cfg.timeout.max(Duration::from_millis(1))))?;
                    let mut c = Client::new(s, cfg);
                    c.hello()?;
                    return Ok(c);
                }
                Err(e) => last = e,
            }
        }
        Err(unreachable(last))
    }
}

impl<L: Link> Client<L> {
    /// A client over `link`; call [`hello`](Self::hello) before anything else.
    pub fn new(link: L, cfg: ClientConfig) -> Self {
        Client {
            link,
            cfg,
            dec: FrameDecoder::new(),
            next_seq: 1,
            version: PROTOCOL_VERSION,
            welcome: None,
            pending: None,
            flush_first: true,
            rx: [0; 512],
        }
    }

    /// The settings.
    pub fn config(&self) -> &ClientConfig {
        &self.cfg
    }

    /// The robot's `Welcome`, once `hello` succeeded.
    pub fn welcome(&self) -> Option<&Welcome> {
        self.welcome.as_ref()
    }

    /// The sequence number the next new request will carry.
    pub fn next_seq(&self) -> u32 {
        self.next_seq
    }

    /// The request that failed without a reply (timeout, broken link), if any, with its
    /// sequence number: [`retry_pending`](Self::retry_pending) sends it again unchanged.
    pub fn pending(&self) -> Option<(u32, Request)> {
        self.pending
    }

    /// Borrow the link.
    pub fn link_mut(&mut self) -> &mut L {
        &mut self.link
    }

    /// Give back the link.
    pub fn into_link(self) -> L {
        self.link
    }

    /// Replace a broken link (after a TCP reset, a re-opened serial port) and resume the
    /// session with `Hello` (same client id: sequence numbers and the reply cache carry over).
    pub fn reconnect(&mut self, link: L) -> Result<Welcome, ClientError> {
        self.link = link;
        self.dec.reset();
        self.flush_first = true;
        self.hello()
    }

    /// Negotiate the version and open (or resume) the session.
    pub fn hello(&mut self) -> Result<Welcome, ClientError> {
        let req = Request::Hello(Hello {
            min_version: MIN_PROTOCOL_VERSION,
            max_version: PROTOCOL_VERSION,
            client_id: self.cfg.client_id,
        });
        match self.exchange(0, &req)? {
            Response::Welcome(w) => {
                self.version = w.version;
                let after = w.last_seq.wrapping_add(1).max(1);
                if super::seq_newer(after, self.next_seq) {
                    self.next_seq = after;
                }
                self.welcome = Some(w);
                Ok(w)
            }
            Response::Error(code) => Err(ClientError::Refused(code)),
            other => Err(ClientError::Unexpected {
                request: "Hello",
                response: Box::new(other),
            }),
        }
    }

    /// Send a request with a new sequence number and return the robot's response as is
    /// (including `Response::Error`).
    pub fn request(&mut self, req: &Request) -> Result<Response, ClientError> {
        if let Request::Hello(_) = req {
            return self.hello().map(Response::Welcome);
        }
        let seq = self.next_seq;
        self.next_seq = match seq.wrapping_add(1) {
            0 => 1,
            s => s,
        };
        self.pending = Some((seq, *req));
        let r = self.exchange(seq, req)?;
        self.pending = None;
        Ok(r)
    }

    /// Send the pending request again with its original sequence number (see
    /// [`pending`](Self::pending)); the robot answers from its cache if it already ran it.
    pub fn retry_pending(&mut self) -> Result<Option<Response>, ClientError> {
        match self.pending {
            None => Ok(None),
            Some((seq, req)) => {
                let r = self.exchange(seq, &req)?;
                self.pending = None;
                Ok(Some(r))
            }
        }
    }

    fn exchange(&mut self, seq: u32, req: &Request) -> Result<Response, ClientError> {
        let mut frame = [0u8; MAX_FRAME_LEN + 1];
        let n =
            encode_frame(self.version, seq, req, &mut frame[1..]).map_err(ClientError::Encode)?;
        let start = Instant::now();
        let attempts = self.cfg.retries.saturating_add(1);
        for _ in 0..attempts {
            // A leading delimiter flushes whatever partial frame the robot holds.
            let bytes = if self.flush_first {
                &frame[..n + 1]
            } else {
                &frame[1..n + 1]
            };
            self.link.write_all(bytes)?;
            self.link.flush()?;
            self.flush_first = false;
            let deadline = Instant::now() + self.cfg.timeout;
            if let Some(r) = self.receive(seq, deadline)? {
                return Ok(r);
            }
            // Lost or late: flush the robot's decoder before the retry.
            self.flush_first = true;
        }
        Err(ClientError::Timeout {
            seq,
            attempts,
            waited: start.elapsed(),
        })
    }

    /// Read until the reply with `seq` arrives or `deadline` passes.
    fn receive(&mut self, seq: u32, deadline: Instant) -> Result<Option<Response>, ClientError> {
        loop {
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            self.link.set_read_timeout(deadline - now)?;
            let got = match self.link.read(&mut self.rx) {
                Ok(0) => return Err(ClientError::Disconnected),
                Ok(k) => k,
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                    ) =>
                {
                    continue
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(ClientError::Io(e)),
            };
            let mut off = 0usize;
            let mut found = None;
            while off < got {
                let (used, ev) = self.dec.feed(&self.rx[off..got]);
                off += used;
                if let Some(Event::Frame(f)) = ev {
                    // Replies to earlier attempts or requests carry other numbers: skip them.
                    if f.seq == seq {
                        if let Some(r) = decode_payload::<Response>(f.payload) {
                            found = Some(r);
                        }
                    }
                }
            }
            if found.is_some() {
                return Ok(found);
            }
        }
    }

    fn command(&mut self, req: Request, name: &'static str) -> Result<Ack, ClientError> {
        match self.request(&req)? {
            Response::Ack(a) => Ok(a),
            Response::Error(code) => Err(ClientError::Refused(code)),
            other => Err(ClientError::Unexpected {
                request: name,
                response: Box::new(other),
            }),
        }
    }

    /// Read the robot state.
    pub fn state(&mut self) -> Result<RobotState, ClientError> {
        match self.request(&Request::GetState)? {
            Response::State(s) => Ok(s),
            Response::Error(code) => Err(ClientError::Refused(code)),
            other => Err(ClientError::Unexpected {
                request: "GetState",
                response: Box::new(other),
            }),
        }
    }

    /// Start a joint-space move (radians, rad/s).
    pub fn move_joints(
        &mut self,
        target: [f64; DOF],
        max_velocity: f64,
    ) -> Result<Ack, ClientError> {
        self.command(
            Request::MoveJoints {
                target,
                max_velocity,
            },
            "MoveJoints",
        )
    }

    /// Set the hand preshape.
    pub fn set_preshape(&mut self, preshape: Preshape) -> Result<Ack, ClientError> {
        self.command(Request::SetPreshape(preshape), "SetPreshape")
    }

    /// Set the hand preshape with the fingers opened `opening` radians
    /// ([`Request::SetPreshapeOpening`]). A robot that speaks only version 1 gets a plain
    /// `SetPreshape` when `opening` is the standard 30 degrees, and the request is refused
    /// here (nothing sent) otherwise.
    pub fn set_preshape_opening(
        &mut self,
        preshape: Preshape,
        opening: f64,
    ) -> Result<Ack, ClientError> {
        if self.version >= 2 {
            return self.command(
                Request::SetPreshapeOpening { preshape, opening },
                "SetPreshapeOpening",
            );
        }
        if (opening - crate::kinematics::sdh::DEFAULT_OPENING).abs() < 1e-9 {
            return self.set_preshape(preshape);
        }
        Err(ClientError::Refused(ErrorCode::Unsupported {
            command: CommandKind::SetPreshapeOpening,
        }))
    }

    /// Close the hand with `force` newtons.
    pub fn close_hand(&mut self, force: f64) -> Result<Ack, ClientError> {
        self.command(Request::CloseHand { force }, "CloseHand")
    }

    /// Open the hand.
    pub fn open_hand(&mut self) -> Result<Ack, ClientError> {
        self.command(Request::OpenHand, "OpenHand")
    }

    /// Lift the flange by `distance` metres.
    pub fn lift(&mut self, distance: f64) -> Result<Ack, ClientError> {
        self.command(Request::Lift { distance }, "Lift")
    }

    /// Halt all motion.
    pub fn stop(&mut self) -> Result<Ack, ClientError> {
        self.command(Request::Stop, "Stop")
    }

    /// Feed the watchdog.
    pub fn heartbeat(&mut self) -> Result<Ack, ClientError> {
        self.command(Request::Heartbeat, "Heartbeat")
    }

    /// Leave the fault mode.
    pub fn clear_fault(&mut self) -> Result<Ack, ClientError> {
        self.command(Request::ClearFault, "ClearFault")
    }

    /// Poll the state (which also feeds the watchdog) every 10 ms until neither the arm nor the
    /// hand moves, and return it. A fault is returned as `Refused(Faulted)`.
    pub fn wait_until_still(&mut self, timeout: Duration) -> Result<RobotState, ClientError> {
        let start = Instant::now();
        loop {
            let s = self.state()?;
            if let (Mode::Fault, Some(cause)) = (s.mode, s.fault) {
                return Err(ClientError::Refused(ErrorCode::Faulted { cause }));
            }
            if !matches!(s.mode, Mode::Moving | Mode::Grasping)
                && s.hand.motion == HandMotion::Still
            {
                return Ok(s);
            }
            if start.elapsed() >= timeout {
                return Err(ClientError::Timeout {
                    seq: self.next_seq.wrapping_sub(1),
                    attempts: 1,
                    waited: start.elapsed(),
                });
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}
