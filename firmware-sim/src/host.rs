//! The `firmware-sim` host program: the controller against the simulator, served over TCP and
//! serial; and its benchmarks.

use crate::controller::{Config, Controller};
use crate::sim::SimRobot;
use crate::Port;
use protograsp::wire::client::Link;
use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::os::fd::{AsFd, OwnedFd};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread;
use std::time::{Duration, Instant};

/// The simulated arm's starting joints: elbow bent, flange pointing down over the table.
pub use protograsp::kinematics::HOME;

/// Most TCP connections served at once; more are closed right after `accept`.
pub const MAX_CONNECTIONS: usize = 64;

/// The object to grasp, as given on the command line (simulated by the grasp judge).
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectSpec {
    /// Mesh file (OBJ, PLY, STL).
    pub mesh: String,
    /// Pose in the robot base frame: translation (m) and unit quaternion (w, x, y, z).
    pub pose: [f64; 7],
    /// Mass, kg.
    pub mass: f64,
    /// Coulomb friction coefficient between fingers and object.
    pub friction: f64,
    /// Collision mesh for the engine (convex parts, e.g. a shipped `*_collision.obj`);
    /// `None`: the convex hull of `mesh`.
    pub collision: Option<String>,
}

/// Parsed command line of the server.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// TCP address to listen on.
    pub listen: Option<SocketAddr>,
    /// Accept a non-loopback listen address.
    pub allow_remote: bool,
    /// Serial: `Some(None)` creates a pseudo-terminal, `Some(Some(path))` opens a device.
    pub serial: Option<Option<String>>,
    /// The object.
    pub object: Option<ObjectSpec>,
    /// Controller settings.
    pub watchdog_ms: u64,
    /// Which judge grades the grasps on the object (default: the quasi-static judge alone;
    /// the engine takes minutes per grasp on scanned meshes, firmware-sim/PHYSICS.md).
    pub grading: engine::Grading,
}

/// Usage text.
pub const USAGE: &str =
    "usage: firmware-sim [--listen ADDR:PORT] [--allow-remote] [--serial [DEVICE]]
                    [--watchdog-ms MS]
                    [--object MESH --object-pose tx,ty,tz,qw,qx,qy,qz --mass KG --friction MU
                     [--collision MESH] [--grading engine|quasi-static]]
       firmware-sim bench [--round-trips N] [--garbage-mib N] [--robot tcp://ADDR:PORT]

Serves the protograsp command layer from a simulated KUKA iiwa 7 + Schunk SDH.
--listen      TCP address (default 127.0.0.1:0 when no --serial; port 0 picks one).
              Prints `listening on ADDR:PORT` as the first line of stdout.
--serial      without DEVICE: create a pseudo-terminal and print `serial on /dev/pts/N`.
--grading     who grades a grasp on the object: `engine` (default: the rigid-body engine
              simulates approach, close, lift, shake, the quasi-static verdict beside it) or
              `quasi-static` (the friction-cone judge alone; firmware-sim/PHYSICS.md).
--collision   convex parts of the object for the engine (default: the hull of --object).
bench --robot time GetState round trips to a robot already listening there (e.g. the
              firmware image in QEMU: scripts/run-firmware) instead of the simulator.";

fn parse_f64s(s: &str, n: usize, what: &str) -> Result<Vec<f64>, String> {
    let v: Result<Vec<f64>, _> = s.split(',').map(|x| x.trim().parse::<f64>()).collect();
    match v {
        Ok(v) if v.len() == n && v.iter().all(|x| x.is_finite()) => Ok(v),
        _ => Err(format!(
            "{what}: expected {n} finite comma-separated numbers, got {s:?}"
        )),
    }
}

impl Options {
    /// Parse the server's arguments (without the program name).
    pub fn parse(args: &[String]) -> Result<Options, String> {
        let mut o = Options {
            listen: None,
            allow_remote: false,
            serial: None,
            object: None,
            watchdog_ms: 500,
            grading: engine::Grading::Engine,
        };
        let (mut mesh, mut pose, mut mass, mut friction) = (None, None, None, None);
        let mut collision = None;
        let mut i = 0;
        let value = |i: &mut usize, name: &str| -> Result<String, String> {
            *i += 1;
            args.get(*i)
                .cloned()
                .ok_or_else(|| format!("{name} needs a value"))
        };
        while i < args.len() {
            match args[i].as_str() {
                "--listen" => {
                    let v = value(&mut i, "--listen")?;
                    o.listen = Some(
                        v.parse()
                            .map_err(|e| format!("--listen {v:?}: {e} (want IP:PORT)"))?,
                    );
                }
                "--allow-remote" => o.allow_remote = true,
                "--serial" => {
                    let dev = args.get(i + 1).filter(|a| !a.starts_with("--")).cloned();
                    if dev.is_some() {
                        i += 1;
                    }
                    o.serial = Some(dev);
                }
                "--watchdog-ms" => {
                    let v = value(&mut i, "--watchdog-ms")?;
                    o.watchdog_ms =
                        v.parse().ok().filter(|&w| w > 0).ok_or_else(|| {
                            format!("--watchdog-ms {v:?}: want a positive integer")
                        })?;
                }
                "--object" => mesh = Some(value(&mut i, "--object")?),
                "--object-pose" => {
                    let v = parse_f64s(&value(&mut i, "--object-pose")?, 7, "--object-pose")?;
                    let n = (v[3] * v[3] + v[4] * v[4] + v[5] * v[5] + v[6] * v[6]).sqrt();
                    if (n - 1.0).abs() > 1e-3 {
                        return Err(format!(
                            "--object-pose: quaternion (qw,qx,qy,qz) has norm {n}, want 1"
                        ));
                    }
                    let mut p = [0.0; 7];
                    p.copy_from_slice(&v);
                    pose = Some(p);
                }
                "--mass" => {
                    let v = parse_f64s(&value(&mut i, "--mass")?, 1, "--mass")?[0];
                    if v <= 0.0 {
                        return Err(format!("--mass must be > 0 kg, got {v}"));
                    }
                    mass = Some(v);
                }
                "--friction" => {
                    let v = parse_f64s(&value(&mut i, "--friction")?, 1, "--friction")?[0];
                    if v < 0.0 {
                        return Err(format!("--friction must be >= 0, got {v}"));
                    }
                    friction = Some(v);
                }
                "--collision" => collision = Some(value(&mut i, "--collision")?),
                "--grading" => {
                    o.grading = match value(&mut i, "--grading")?.as_str() {
                        "engine" => engine::Grading::Engine,
                        "quasi-static" => engine::Grading::QuasiStaticOnly,
                        v => {
                            return Err(format!("--grading {v:?}: want `engine` or `quasi-static`"))
                        }
                    }
                }
                "-h" | "--help" => return Err(USAGE.to_string()),
                other => return Err(format!("unknown argument {other:?}\n{USAGE}")),
            }
            i += 1;
        }
        if let Some(mesh) = mesh {
            o.object = Some(ObjectSpec {
                mesh,
                pose: pose.unwrap_or([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]),
                mass: mass.unwrap_or(0.1),
                friction: friction.unwrap_or(0.5),
                collision,
            });
        } else if pose.is_some() || mass.is_some() || friction.is_some() || collision.is_some() {
            return Err(
                "--object-pose, --mass, --friction and --collision need --object MESH".into(),
            );
        }
        if o.listen.is_none() && o.serial.is_none() {
            o.listen = Some(SocketAddr::from(([127, 0, 0, 1], 0)));
        }
        if let Some(a) = o.listen {
            if !a.ip().is_loopback() && !o.allow_remote {
                return Err(format!(
                    "--listen {a} is not a loopback address: add --allow-remote to serve the network"
                ));
            }
        }
        Ok(o)
    }
}

/// The simulated robot's controller, shared by every link; the robot judges grasps with
/// [`engine::EngineJudge`] when an object is on the table.
pub type SimController = Controller<SimRobot<engine::EngineJudge>>;

/// The running simulator: the shared controller and its clock.
#[derive(Debug, Clone)]
pub struct Sim {
    ctl: Arc<Mutex<SimController>>,
    start: Instant,
    stop: Arc<AtomicBool>,
    /// The object given on the command line.
    pub object: Option<ObjectSpec>,
}

impl Sim {
    /// A simulator at [`HOME`] with `cfg`, and its 1 kHz control thread. The object, when
    /// given and loadable, is judged by the quasi-static judge alone
    /// ([`engine::EngineJudge`] with [`engine::Grading::QuasiStaticOnly`]: fast, for tests;
    /// the command line grades by the engine, see [`Sim::start_with_judge`]).
    pub fn start(cfg: Config, object: Option<ObjectSpec>) -> Sim {
        let judge = object
            .as_ref()
            .and_then(|o| engine::EngineJudge::from_spec(o, engine::Grading::QuasiStaticOnly).ok());
        Self::start_with_judge(cfg, object, judge)
    }

    /// A simulator at [`HOME`] whose grasps `judge` decides (`None`: the fingers close on
    /// nothing and no outcome is reported).
    pub fn start_with_judge(
        cfg: Config,
        object: Option<ObjectSpec>,
        judge: Option<engine::EngineJudge>,
    ) -> Sim {
        let sim = Sim {
            ctl: Arc::new(Mutex::new(Controller::new(
                SimRobot::with_judge(HOME, judge),
                cfg,
            ))),
            start: Instant::now(),
            stop: Arc::new(AtomicBool::new(false)),
            object,
        };
        let s = sim.clone();
        thread::spawn(move || {
            while !s.stop.load(Ordering::Relaxed) {
                drop(s.lock());
                thread::sleep(Duration::from_millis(1));
            }
        });
        sim
    }

    /// Microseconds since the simulator started.
    pub fn now_us(&self) -> u64 {
        u64::try_from(self.start.elapsed().as_micros()).unwrap_or(u64::MAX)
    }

    /// Lock the controller, brought up to the current time.
    pub fn lock(&self) -> MutexGuard<'_, SimController> {
        // A poisoned lock means a thread panicked while holding it; the controller's state is
        // still consistent (it has no multi-step invariants across a panic point), so go on.
        let mut g = self.ctl.lock().unwrap_or_else(|e| e.into_inner());
        g.tick(self.now_us());
        g
    }

    /// Stop the control thread (the listeners stop accepting too).
    pub fn shutdown(&self) {
        self.stop.store(true, Ordering::Relaxed);
    }

    /// True once [`shutdown`](Self::shutdown) was called.
    pub fn is_shut_down(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }

    /// Serve one link until it closes or fails: bytes in, replies out.
    pub fn serve_link(&self, rx: &mut impl Read, tx: &mut impl Write) -> io::Result<()> {
        let mut port = Port::new();
        let mut buf = [0u8; 4096];
        let mut out: Vec<u8> = Vec::with_capacity(512);
        loop {
            let n = match rx.read(&mut buf) {
                Ok(0) => return Ok(()),
                Ok(n) => n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                    ) =>
                {
                    if self.is_shut_down() {
                        return Ok(());
                    }
                    continue;
                }
                Err(e) => return Err(e),
            };
            out.clear();
            port.receive_shared(
                &buf[..n],
                |f| f(&mut self.lock()),
                |reply| out.extend_from_slice(reply),
            );
            if !out.is_empty() {
                tx.write_all(&out)?;
                tx.flush()?;
            }
        }
    }

    /// Accept TCP connections on `listener` on a background thread, one thread per connection
    /// (at most [`MAX_CONNECTIONS`]).
    pub fn serve_tcp(&self, listener: TcpListener) {
        let sim = self.clone();
        let live = Arc::new(AtomicUsize::new(0));
        thread::spawn(move || {
            for conn in listener.incoming() {
                if sim.is_shut_down() {
                    return;
                }
                let Ok(stream) = conn else { continue };
                if live.load(Ordering::Relaxed) >= MAX_CONNECTIONS {
                    drop(stream);
                    continue;
                }
                live.fetch_add(1, Ordering::Relaxed);
                let sim = sim.clone();
                let live = live.clone();
                thread::spawn(move || {
                    let _ = serve_tcp_conn(&sim, stream);
                    live.fetch_sub(1, Ordering::Relaxed);
                });
            }
        });
    }
}

fn serve_tcp_conn(sim: &Sim, stream: TcpStream) -> io::Result<()> {
    stream.set_nodelay(true)?;
    // A peer that stops reading is dropped instead of blocking its thread forever; the read
    // timeout only lets the thread notice a shutdown.
    stream.set_write_timeout(Some(Duration::from_secs(2)))?;
    stream.set_read_timeout(Some(Duration::from_millis(500)))?;
    let mut rx = stream.try_clone()?;
    let mut tx = stream;
    sim.serve_link(&mut rx, &mut tx)
}

/// A serial line: a pseudo-terminal's master side or a tty device, in raw mode.
#[derive(Debug)]
pub struct Serial {
    file: std::fs::File,
    /// For a pseudo-terminal: the slave side, kept open so the master never sees a hang-up
    /// when the host closes its end.
    _slave: Option<OwnedFd>,
    /// Path a host opens.
    pub path: String,
}

fn make_raw(fd: impl AsFd) -> io::Result<()> {
    use nix::sys::termios::{cfmakeraw, tcgetattr, tcsetattr, SetArg};
    let mut t = tcgetattr(&fd).map_err(io::Error::from)?;
    cfmakeraw(&mut t);
    tcsetattr(&fd, SetArg::TCSANOW, &t).map_err(io::Error::from)
}

impl Serial {
    /// Create a pseudo-terminal; hosts open [`path`](Self::path).
    pub fn pty() -> io::Result<Serial> {
        let pty = nix::pty::openpty(None, None).map_err(io::Error::from)?;
        make_raw(&pty.slave)?;
        let path = std::fs::read_link(format!("/proc/self/fd/{}", {
            use std::os::fd::AsRawFd;
            pty.slave.as_raw_fd()
        }))
        .map(|p| p.display().to_string())
        .or_else(|_| nix::unistd::ttyname(&pty.slave).map(|p| p.display().to_string()))
        .map_err(|e| io::Error::other(format!("cannot name the pty: {e}")))?;
        Ok(Serial {
            file: std::fs::File::from(pty.master),
            _slave: Some(pty.slave),
            path,
        })
    }

    /// Open a serial device in raw mode.
    pub fn open(path: &str) -> io::Result<Serial> {
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(|e| io::Error::new(e.kind(), format!("{path}: {e}")))?;
        make_raw(&file)?;
        Ok(Serial {
            file,
            _slave: None,
            path: path.to_string(),
        })
    }

    /// Wait up to `timeout` for bytes to read; true when there are some.
    fn wait_readable(&self, timeout: Duration) -> io::Result<bool> {
        use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
        let ms = u16::try_from(timeout.as_millis().max(1)).unwrap_or(u16::MAX);
        let mut fds = [PollFd::new(self.file.as_fd(), PollFlags::POLLIN)];
        let n = poll(&mut fds, PollTimeout::from(ms)).map_err(io::Error::from)?;
        Ok(n > 0)
    }
}

/// A [`Serial`] as a client [`Link`] (reads wait at most the set timeout, by `poll`).
#[derive(Debug)]
pub struct SerialLink {
    serial: Serial,
    timeout: Duration,
}

impl SerialLink {
    /// Open a serial device (e.g. the `/dev/pts/N` printed by the server) for a client.
    pub fn open(path: &str) -> io::Result<SerialLink> {
        Ok(SerialLink {
            serial: Serial::open(path)?,
            timeout: Duration::from_millis(250),
        })
    }
}

impl Read for SerialLink {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if !self.serial.wait_readable(self.timeout)? {
            return Err(io::ErrorKind::TimedOut.into());
        }
        self.serial.file.read(buf)
    }
}
impl Write for SerialLink {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.serial.file.write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.serial.file.flush()
    }
}
impl Link for SerialLink {
    fn set_read_timeout(&mut self, timeout: Duration) -> io::Result<()> {
        self.timeout = timeout;
        Ok(())
    }
}

impl Sim {
    /// Serve a serial line on a background thread.
    pub fn serve_serial(&self, serial: Serial) -> io::Result<()> {
        let mut tx = serial.file.try_clone()?;
        let sim = self.clone();
        thread::spawn(move || {
            let mut rx = SerialRx(serial);
            loop {
                match sim.serve_link(&mut rx, &mut tx) {
                    // EOF or a hang-up: the host closed its end; wait for the next one.
                    Ok(()) | Err(_) if !sim.is_shut_down() => {
                        thread::sleep(Duration::from_millis(20))
                    }
                    _ => return,
                }
            }
        });
        Ok(())
    }
}

/// Reading side of a served serial line: returns `TimedOut` every 500 ms of silence so the
/// server notices a shutdown.
struct SerialRx(Serial);

impl Read for SerialRx {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if !self.0.wait_readable(Duration::from_millis(500))? {
            return Err(io::ErrorKind::TimedOut.into());
        }
        match self.0.file.read(buf) {
            // EIO on a pty master: no slave open right now.
            Err(e) if e.raw_os_error() == Some(5) => {
                thread::sleep(Duration::from_millis(20));
                Err(io::ErrorKind::TimedOut.into())
            }
            r => r,
        }
    }
}

/// Run the server as the binary does: bind, print the addresses, serve until killed.
pub fn run(opts: &Options) -> Result<(), String> {
    let cfg = Config {
        watchdog_us: opts.watchdog_ms.saturating_mul(1000),
        ..Config::default()
    };
    let judge = opts
        .object
        .as_ref()
        .map(|o| engine::EngineJudge::from_spec(o, opts.grading))
        .transpose()?;
    let sim = Sim::start_with_judge(cfg, opts.object.clone(), judge);
    let mut stdout = io::stdout();
    if let Some(addr) = opts.listen {
        let listener =
            TcpListener::bind(addr).map_err(|e| format!("cannot listen on {addr}: {e}"))?;
        let local = listener.local_addr().map_err(|e| e.to_string())?;
        writeln!(stdout, "listening on {local}").map_err(|e| e.to_string())?;
        sim.serve_tcp(listener);
    }
    if let Some(dev) = &opts.serial {
        let serial = match dev {
            None => Serial::pty(),
            Some(path) => Serial::open(path),
        }
        .map_err(|e| format!("serial: {e}"))?;
        writeln!(stdout, "serial on {}", serial.path).map_err(|e| e.to_string())?;
        sim.serve_serial(serial)
            .map_err(|e| format!("serial: {e}"))?;
    }
    stdout.flush().map_err(|e| e.to_string())?;
    if let Some(o) = &opts.object {
        eprintln!(
            "object {} (mass {} kg, friction {}) on the table: grasps are graded by {}",
            o.mesh,
            o.mass,
            o.friction,
            match opts.grading {
                engine::Grading::Engine => "the rigid-body engine (quasi-static verdict beside it)",
                engine::Grading::QuasiStatic => "the quasi-static judge (the engine's beside it)",
                engine::Grading::QuasiStaticOnly => "the quasi-static judge",
            }
        );
    }
    loop {
        thread::park();
    }
}

pub mod bench;
#[path = "engine.rs"]
pub mod engine;
#[path = "judge.rs"]
pub mod judge;
/// The grasp physics, now in the core (the planner's preview uses it too).
pub use protograsp::physics;
