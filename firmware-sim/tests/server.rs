//! The `firmware-sim` binary end to end over TCP and a pseudo-terminal: concurrent clients,
//! hostile connections (stalls, resets, garbage floods), a host that disappears mid-command,
//! replayed frames, unreachable robots.

use firmware_sim::host::SerialLink;
use protograsp::wire::client::{Client, ClientConfig, ClientError};
use protograsp::wire::{
    encode_frame, ErrorCode, FaultCause, Hello, Mode, Request, MAX_FRAME_LEN, PROTOCOL_VERSION,
};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const HOME: [f64; 7] = firmware_sim::host::HOME;

struct Server {
    child: Child,
    line: String,
}

impl Server {
    fn start(args: &[&str]) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_firmware-sim"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn firmware-sim");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        Server {
            child,
            line: line.trim_end().to_string(),
        }
    }
    fn addr(&self) -> SocketAddr {
        self.line
            .strip_prefix("listening on ")
            .unwrap_or_else(|| panic!("first line {:?}", self.line))
            .parse()
            .unwrap()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn cfg(id: u64) -> ClientConfig {
    ClientConfig {
        timeout: Duration::from_millis(500),
        retries: 3,
        client_id: id,
    }
}

fn frame(seq: u32, req: &Request) -> Vec<u8> {
    let mut b = [0u8; MAX_FRAME_LEN];
    let n = encode_frame(PROTOCOL_VERSION, seq, req, &mut b).unwrap();
    b[..n].to_vec()
}

#[test]
fn first_line_and_loopback_only() {
    let s = Server::start(&["--listen", "127.0.0.1:0"]);
    let a = s.addr();
    assert_eq!(s.line, format!("listening on 127.0.0.1:{}", a.port()));
    assert_ne!(a.port(), 0);
    let out = Command::new(env!("CARGO_BIN_EXE_firmware-sim"))
        .args(["--listen", "0.0.0.0:0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--allow-remote"));
    let out = Command::new(env!("CARGO_BIN_EXE_firmware-sim"))
        .args(["--object", "x.obj", "--object-pose", "0,0,0,2,0,0,0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn concurrent_clients_survive_hostile_connections() {
    let s = Server::start(&["--listen", "127.0.0.1:0", "--watchdog-ms", "1000"]);
    let addr = s.addr();
    let hello = frame(
        0,
        &Request::Hello(Hello {
            min_version: 1,
            max_version: PROTOCOL_VERSION,
            client_id: 99,
        }),
    );
    // A connection that stalls in the middle of a frame.
    let mut staller = TcpStream::connect(addr).unwrap();
    staller.write_all(&hello[..hello.len() / 2]).unwrap();
    // Connections that send a request and reset (close with the reply unread).
    for _ in 0..5 {
        let mut r = TcpStream::connect(addr).unwrap();
        r.write_all(&hello).unwrap();
        r.write_all(&frame(1, &Request::GetState)[..10]).unwrap();
        std::thread::sleep(Duration::from_millis(5));
        drop(r);
    }
    // A garbage flood.
    let flood = std::thread::spawn(move || {
        let mut f = TcpStream::connect(addr).unwrap();
        let mut x = 0x1234_5678_u32;
        let mut buf = vec![0u8; 64 * 1024];
        for _ in 0..32 {
            for b in buf.iter_mut() {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                *b = x as u8;
            }
            if f.write_all(&buf).is_err() {
                break;
            }
        }
    });
    let workers: Vec<_> = (0..4u64)
        .map(|k| {
            std::thread::spawn(move || {
                let mut c = Client::connect_tcp(addr, cfg(1000 + k)).unwrap();
                for _ in 0..200 {
                    let st = c.state().unwrap();
                    assert!(st.joints.iter().all(|q| q.is_finite()));
                }
            })
        })
        .collect();
    for w in workers {
        w.join().unwrap();
    }
    flood.join().unwrap();
    // The server still works, and counted the garbage.
    let mut c = Client::connect_tcp(addr, cfg(5)).unwrap();
    let mut t = HOME;
    t[0] = 0.2;
    c.move_joints(t, 1.0).unwrap();
    let st = c.wait_until_still(Duration::from_secs(5)).unwrap();
    assert!((st.joints[0] - 0.2).abs() < 1e-9);
    assert!(st.bad_frames > 100, "{}", st.bad_frames);
    drop(staller);
}

#[test]
fn host_disappearing_mid_command_stops_the_arm() {
    let s = Server::start(&["--listen", "127.0.0.1:0", "--watchdog-ms", "200"]);
    let addr = s.addr();
    let mut b = Client::connect_tcp(addr, cfg(2)).unwrap();
    // First a host that stalls: connected, silent.
    let mut stalled = Client::connect_tcp(addr, cfg(3)).unwrap();
    let mut t = HOME;
    t[2] = 1.0;
    stalled.move_joints(t, 0.5).unwrap();
    std::thread::sleep(Duration::from_millis(400));
    let st = b.state().unwrap();
    assert_eq!(
        (st.mode, st.fault),
        (Mode::Fault, Some(FaultCause::Watchdog))
    );
    b.clear_fault().unwrap();
    // Then a host that vanishes mid-command.
    let mut a = Client::connect_tcp(addr, cfg(1)).unwrap();
    let mut t = st.joints;
    t[0] = 2.5;
    let ack = a.move_joints(t, 0.5).unwrap();
    assert_eq!(ack.mode, Mode::Moving);
    drop(a);
    let start = Instant::now();
    let st = loop {
        let st = b.state().unwrap();
        if st.mode == Mode::Fault || start.elapsed() > Duration::from_secs(3) {
            break st;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(st.fault, Some(FaultCause::Watchdog));
    let q = st.joints[0];
    assert!(q > 0.0 && q < 0.5, "stopped early: {q}");
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(b.state().unwrap().joints[0], q);
    assert!(matches!(
        b.move_joints(HOME, 0.5),
        Err(ClientError::Refused(ErrorCode::Faulted { .. }))
    ));
    b.clear_fault().unwrap();
    assert_eq!(b.state().unwrap().mode, Mode::Idle);
}

#[test]
fn replayed_frames_are_not_executed_twice() {
    let s = Server::start(&["--listen", "127.0.0.1:0"]);
    let mut raw = TcpStream::connect(s.addr()).unwrap();
    raw.set_read_timeout(Some(Duration::from_secs(2))).unwrap();
    let read_frame = |raw: &mut TcpStream| -> Vec<u8> {
        let mut v = Vec::new();
        let mut b = [0u8; 1];
        loop {
            raw.read_exact(&mut b).unwrap();
            v.push(b[0]);
            if b[0] == 0 {
                return v;
            }
        }
    };
    raw.write_all(&frame(
        0,
        &Request::Hello(Hello {
            min_version: 1,
            max_version: PROTOCOL_VERSION,
            client_id: 42,
        }),
    ))
    .unwrap();
    read_frame(&mut raw);
    let mut t = HOME;
    t[1] += 0.3;
    let mv = frame(
        1,
        &Request::MoveJoints {
            target: t,
            max_velocity: 1.0,
        },
    );
    raw.write_all(&mv).unwrap();
    let first = read_frame(&mut raw);
    std::thread::sleep(Duration::from_millis(400));
    raw.write_all(&mv).unwrap();
    let again = read_frame(&mut raw);
    assert_eq!(first, again, "the cached reply, byte for byte");
    // A client resuming the same session sees it as executed once.
    let mut c = Client::connect_tcp(s.addr(), cfg(42)).unwrap();
    assert_eq!(c.welcome().unwrap().last_seq, 1);
    let st = c.wait_until_still(Duration::from_secs(3)).unwrap();
    assert!((st.joints[1] - t[1]).abs() < 1e-9);
}

#[test]
fn unreachable_and_silent_robots_give_clear_errors() {
    // Nothing listens on a port we just released.
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let e = Client::connect_tcp(("127.0.0.1", port).into_addr(), cfg(1)).unwrap_err();
    assert!(matches!(e, ClientError::Unreachable { .. }), "{e}");
    assert!(e.to_string().contains("unreachable"));
    // Something accepts but never answers: retries with the same number, then a timeout.
    let l = TcpListener::bind("127.0.0.1:0").unwrap();
    let a = l.local_addr().unwrap();
    let sink = std::thread::spawn(move || {
        let (mut s, _) = l.accept().unwrap();
        let mut all = Vec::new();
        let _ = s.read_to_end(&mut all);
        all
    });
    let quick = ClientConfig {
        timeout: Duration::from_millis(50),
        retries: 2,
        client_id: 3,
    };
    let e = Client::connect_tcp(a, quick).unwrap_err();
    assert!(matches!(e, ClientError::Timeout { attempts: 3, .. }), "{e}");
    let sent = sink.join().unwrap();
    // Three copies of one frame (each after a flush delimiter).
    let frames: Vec<&[u8]> = sent.split(|&b| b == 0).filter(|f| !f.is_empty()).collect();
    assert_eq!(frames.len(), 3);
    assert!(frames.iter().all(|f| f == &frames[0]));
}

trait IntoAddr {
    fn into_addr(self) -> SocketAddr;
}
impl IntoAddr for (&str, u16) {
    fn into_addr(self) -> SocketAddr {
        format!("{}:{}", self.0, self.1).parse().unwrap()
    }
}

#[test]
fn serial_pseudo_terminal() {
    let s = Server::start(&["--serial"]);
    let path = s
        .line
        .strip_prefix("serial on ")
        .unwrap_or_else(|| panic!("{:?}", s.line))
        .to_string();
    assert!(path.starts_with("/dev/pts/"), "{path}");
    let link = SerialLink::open(&path).unwrap();
    let mut c = Client::new(link, cfg(7));
    c.hello().unwrap();
    let mut t = HOME;
    t[6] = 0.4;
    c.move_joints(t, 2.0).unwrap();
    let st = c.wait_until_still(Duration::from_secs(3)).unwrap();
    assert!((st.joints[6] - 0.4).abs() < 1e-9);
    // Garbage on the line, then the client goes on.
    c.link_mut().write_all(&[0x55; 700]).unwrap();
    assert!(c.state().is_ok());
}

#[test]
fn bench_subcommand_runs() {
    let out = Command::new(env!("CARGO_BIN_EXE_firmware-sim"))
        .args(["bench", "--round-trips", "200", "--garbage-mib", "1"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("median") && text.contains("MB/s"), "{text}");
}
