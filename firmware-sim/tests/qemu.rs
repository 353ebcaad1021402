//! The firmware image (firmware-sim/mcu, board netduinoplus2) booted in QEMU by
//! `scripts/run-firmware`, driven with the library client over TCP and over a
//! pseudo-terminal: boot, version negotiation, state, moves with arrival, refusals with the
//! state unchanged, preshape with opening, close, lift, stop, the watchdog, garbage.
//!
//! Skipped, with a message, only where `qemu-system-arm` is not installed. Timeouts are
//! generous and nothing asserts wall-clock durations: durations are read from the image's
//! own uptime.

use firmware_sim::host::SerialLink;
use firmware_sim::Limits;
use protograsp::wire::client::{Client, ClientConfig, ClientError, Link};
use protograsp::wire::{
    decode_payload, encode_frame, ErrorCode, Event, FaultCause, FrameDecoder, HandMotion, Hello,
    Mode, Preshape, Request, Response, RobotState, MAX_FRAME_LEN, MIN_PROTOCOL_VERSION,
    PROTOCOL_VERSION,
};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

const HOME: [f64; 7] = firmware_sim::host::HOME;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn qemu_present() -> bool {
    let ok = Command::new("qemu-system-arm")
        .arg("--version")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    if !ok {
        eprintln!("skipped: qemu-system-arm is not installed (apt-get install qemu-system-arm)");
    }
    ok
}

/// The netduinoplus2 image, built once for all tests (scripts/build-firmware's last line).
fn elf() -> &'static Path {
    static ELF: OnceLock<PathBuf> = OnceLock::new();
    ELF.get_or_init(|| {
        let out = Command::new(root().join("scripts/build-firmware"))
            .args(["--board", "netduinoplus2"])
            .stderr(Stdio::inherit())
            .output()
            .expect("run scripts/build-firmware");
        assert!(out.status.success(), "scripts/build-firmware failed");
        let text = String::from_utf8(out.stdout).unwrap();
        PathBuf::from(text.lines().last().expect("an ELF path").trim())
    })
}

/// `scripts/run-firmware` and its first line; stopped with SIGTERM on drop (the script then
/// stops QEMU).
struct Emulator {
    child: Child,
    line: String,
}

impl Emulator {
    fn start(args: &[&str]) -> Emulator {
        let mut child = Command::new(root().join("scripts/run-firmware"))
            .args(args)
            .arg("--elf")
            .arg(elf())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn scripts/run-firmware");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        Emulator {
            child,
            line: line.trim_end().to_string(),
        }
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .arg(self.child.id().to_string())
            .status();
        let _ = self.child.wait();
    }
}

/// Generous for a loaded 2-core machine: 2 s per attempt, 5 resends.
fn cfg(id: u64) -> ClientConfig {
    ClientConfig {
        timeout: Duration::from_secs(2),
        retries: 5,
        client_id: id,
    }
}

fn still<L: Link>(c: &mut Client<L>) -> RobotState {
    c.wait_until_still(Duration::from_secs(60)).unwrap()
}

fn close(a: &[f64; 7], b: &[f64; 7], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

/// The whole session over one link. `fresh` opens a new link (the previous one is closed
/// first: QEMU's TCP socket serves one connection at a time).
fn drive<L: Link>(mut fresh: impl FnMut() -> L) {
    // Version negotiation: a host that speaks only future versions is told the range (a raw
    // frame: the client itself always offers the versions it speaks).
    {
        let mut link = fresh();
        let mut b = [0u8; MAX_FRAME_LEN];
        let hello = Request::Hello(Hello {
            min_version: PROTOCOL_VERSION + 1,
            max_version: PROTOCOL_VERSION + 7,
            client_id: 11,
        });
        let n = encode_frame(PROTOCOL_VERSION, 0, &hello, &mut b).unwrap();
        link.write_all(&[0]).unwrap();
        link.write_all(&b[..n]).unwrap();
        link.set_read_timeout(Duration::from_secs(2)).unwrap();
        let mut dec = FrameDecoder::new();
        let mut reply = None;
        let t0 = Instant::now();
        while reply.is_none() && t0.elapsed() < Duration::from_secs(30) {
            let mut buf = [0u8; 256];
            let k = match link.read(&mut buf) {
                Ok(k) => k,
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => continue,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => continue,
                Err(e) => panic!("{e}"),
            };
            dec.feed_all(&buf[..k], |ev| {
                if let Event::Frame(f) = ev {
                    reply = Some(decode_payload::<Response>(f.payload).unwrap());
                }
            });
        }
        let r = reply.expect("a reply to Hello");
        assert_eq!(
            r,
            Response::Error(ErrorCode::UnsupportedVersion {
                min: MIN_PROTOCOL_VERSION,
                max: PROTOCOL_VERSION
            })
        );
    }
    let mut c = Client::new(fresh(), cfg(12));
    let w = c.hello().unwrap();
    assert_eq!(w.version, PROTOCOL_VERSION);

    // Boot state.
    let s0 = c.state().unwrap();
    assert_eq!((s0.mode, s0.fault), (Mode::Idle, None));
    assert!(close(&s0.joints, &HOME, 1e-12), "{:?}", s0.joints);
    assert_eq!(s0.hand.motion, HandMotion::Still);

    // A move arrives, no faster than commanded (by the image's own clock).
    let mut t = HOME;
    t[0] = 0.3;
    let ack = c.move_joints(t, 1.0).unwrap();
    assert_eq!(ack.mode, Mode::Moving);
    let t_ack = c.state().unwrap().uptime_ms;
    let s = still(&mut c);
    assert_eq!(s.mode, Mode::Idle);
    assert!(close(&s.joints, &t, 1e-9), "{:?}", s.joints);
    assert!(
        s.uptime_ms >= t_ack + 250,
        "0.3 rad at 1 rad/s took {} ms",
        s.uptime_ms - t_ack
    );

    // Out of the limits: refused, naming the joint and its limit; nothing changes.
    let before = c.state().unwrap();
    let mut bad = t;
    bad[1] = 2.5;
    let lim = Limits::urdf().position[1];
    match c.move_joints(bad, 0.5) {
        Err(ClientError::Refused(ErrorCode::JointLimit {
            joint,
            value,
            lower,
            upper,
        })) => {
            assert_eq!((joint, value, lower, upper), (1, 2.5, lim.0, lim.1));
        }
        other => panic!("{other:?}"),
    }
    let after = c.state().unwrap();
    assert_eq!(
        (after.mode, after.joints, after.target, after.hand),
        (before.mode, before.joints, before.target, before.hand)
    );

    // Preshape with an opening, close (no object: the fingers close fully), lift, open.
    c.set_preshape_opening(Preshape::Cylindric, 0.3).unwrap();
    let s = still(&mut c);
    assert_eq!(s.hand.preshape, Preshape::Cylindric);
    c.close_hand(10.0).unwrap();
    let s = still(&mut c);
    assert_eq!(s.mode, Mode::Holding);
    assert_eq!((s.hand.closure, s.hand.force), (1.0, 10.0));
    let (r0, p0) = firmware_sim::sim::flange_pose(&s.joints);
    assert_eq!(c.lift(0.05).unwrap().mode, Mode::Moving);
    let s = still(&mut c);
    assert_eq!(s.mode, Mode::Holding);
    let (r1, p1) = firmware_sim::sim::flange_pose(&s.joints);
    assert!(((p1 - p0) - glam::DVec3::new(0.0, 0.0, 0.05)).length() < 1e-4);
    assert!((r1 - r0).abs().to_cols_array().iter().all(|&x| x < 1e-3));
    assert_eq!(
        s.grasp, None,
        "no physics in the image: no outcome invented"
    );
    c.open_hand().unwrap();
    let s = still(&mut c);
    assert_eq!((s.mode, s.hand.closure), (Mode::Idle, 0.0));

    // Stop: the arm halts short of a slow move's target and stays there.
    let start = s.joints;
    let mut far = start;
    far[2] = start[2] + 1.0;
    c.move_joints(far, 0.2).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    c.stop().unwrap();
    let s = still(&mut c);
    assert_eq!(s.mode, Mode::Idle);
    assert!(
        s.joints[2] > start[2] && s.joints[2] < far[2],
        "{}",
        s.joints[2]
    );
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(c.state().unwrap().joints, s.joints);

    // The host falls silent mid-move: the watchdog (500 ms) stops the arm.
    let start = s.joints;
    let mut far = start;
    far[2] = start[2] - 1.0;
    c.move_joints(far, 0.3).unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let s = c.state().unwrap();
    assert_eq!((s.mode, s.fault), (Mode::Fault, Some(FaultCause::Watchdog)));
    assert!(
        s.joints[2] < start[2] && s.joints[2] > far[2],
        "{}",
        s.joints[2]
    );
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(c.state().unwrap().joints, s.joints);
    assert!(matches!(
        c.move_joints(HOME, 0.5),
        Err(ClientError::Refused(ErrorCode::Faulted { .. }))
    ));
    c.clear_fault().unwrap();
    assert_eq!(c.state().unwrap().mode, Mode::Idle);

    // 64 KiB of garbage, then a valid request is answered.
    let bad0 = c.state().unwrap().bad_frames;
    let mut x = 0x9e37_79b9_u32;
    let garbage: Vec<u8> = (0..64 * 1024)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            x as u8
        })
        .collect();
    let t0 = Instant::now();
    c.link_mut().write_all(&garbage).unwrap();
    // The emulated UART takes the flood a byte at a time: allow it a minute to drain.
    let s = loop {
        match c.state() {
            Ok(s) => break s,
            Err(ClientError::Timeout { .. }) if t0.elapsed() < Duration::from_secs(60) => {}
            Err(e) => panic!("after the garbage: {e}"),
        }
    };
    assert!(s.bad_frames > bad0 + 100, "{} -> {}", bad0, s.bad_frames);
    assert_eq!(s.mode, Mode::Idle);
    let mut t = s.joints;
    t[6] += 0.2;
    c.move_joints(t, 1.0).unwrap();
    assert!(close(&still(&mut c).joints, &t, 1e-9));
}

/// The `protograsp` binary next to this test's executable (built by `cargo build`).
fn cli() -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let p = exe.parent()?.parent()?.join("protograsp");
    p.exists().then_some(p)
}

/// `protograsp robot state|move-joints --robot URL` against the image, as against
/// firmware-sim: JSON state, a move that arrives, an out-of-limit move refused (exit code 1,
/// the limit named) with the state unchanged.
fn drive_cli(url: &str) {
    let Some(exe) = cli() else {
        eprintln!("CLI part skipped: the protograsp binary is not built (cargo build --release -p protograsp-cli)");
        return;
    };
    let run = |args: &[&str]| {
        Command::new(&exe)
            .arg("robot")
            .args(args)
            .args(["--robot", url, "--timeout-ms", "2000"])
            .output()
            .unwrap()
    };
    let state = || -> serde_json::Value {
        let out = run(&["state", "--json"]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let s = state();
    assert_eq!(s["mode"], "Idle", "{s}");
    let mut q: Vec<f64> = s["joints"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    q[3] += 0.1;
    let arg = q
        .iter()
        .map(|x| format!("{x}"))
        .collect::<Vec<_>>()
        .join(",");
    let out = run(&["move-joints", &arg, "--velocity", "1.0"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = state();
    assert!(
        (s["joints"][3].as_f64().unwrap() - q[3]).abs() < 1e-9,
        "{s}"
    );
    let mut bad = q.clone();
    bad[0] = 3.5;
    let arg = bad
        .iter()
        .map(|x| format!("{x}"))
        .collect::<Vec<_>>()
        .join(",");
    let out = run(&["move-joints", &arg]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("iiwa_joint_1") && err.contains("2.9671"),
        "{err}"
    );
    assert_eq!(state()["joints"], s["joints"]);
}

#[test]
fn image_over_tcp() {
    if !qemu_present() {
        return;
    }
    let e = Emulator::start(&[]);
    let addr = e
        .line
        .strip_prefix("listening on ")
        .unwrap_or_else(|| panic!("first line {:?}", e.line))
        .to_string();
    assert!(addr.starts_with("127.0.0.1:"), "{addr}");
    drive(|| {
        let s = std::net::TcpStream::connect(&addr).unwrap();
        s.set_nodelay(true).unwrap();
        s
    });
    drive_cli(&format!("tcp://{addr}"));
}

#[test]
fn image_over_pty() {
    if !qemu_present() {
        return;
    }
    let e = Emulator::start(&["--pty"]);
    let path = e
        .line
        .strip_prefix("serial on ")
        .unwrap_or_else(|| panic!("first line {:?}", e.line))
        .to_string();
    assert!(path.starts_with("/dev/pts/"), "{path}");
    drive(|| SerialLink::open(&path).unwrap());
    drive_cli(&format!("serial://{path}"));
}
