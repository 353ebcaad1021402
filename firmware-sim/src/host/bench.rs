//! `firmware-sim bench`: command round trip over loopback TCP and decoder throughput, each
//! with a baseline measured in the same run.

use super::Sim;
use crate::controller::Config;
use protograsp::wire::client::{Client, ClientConfig};
use protograsp::wire::{
    decode_payload, encode_frame, Event, FrameDecoder, Request, DOF, MAX_FRAME_LEN,
    PROTOCOL_VERSION,
};
use std::hint::black_box;
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::time::{Duration, Instant};

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    if sorted.is_empty() {
        return Duration::ZERO;
    }
    let i = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn us(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}

fn splitmix(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Random bytes from a seed.
pub fn garbage(len: usize, seed: u64) -> Vec<u8> {
    let mut s = seed;
    let mut v = Vec::with_capacity(len + 8);
    while v.len() < len {
        v.extend_from_slice(&splitmix(&mut s).to_le_bytes());
    }
    v.truncate(len);
    v
}

/// Round trip figures.
#[derive(Debug, Clone, Copy)]
pub struct RoundTrip {
    /// Median.
    pub median: Duration,
    /// 99th percentile.
    pub p99: Duration,
    /// Median of the raw TCP echo baseline.
    pub echo_median: Duration,
    /// Request frame bytes on the wire.
    pub request_bytes: usize,
    /// Reply frame bytes on the wire.
    pub reply_bytes: usize,
}

/// `n` GetState round trips through the simulator's TCP server, and `n` round trips of a raw
/// echo of the same sizes as the baseline.
pub fn round_trip(n: usize) -> Result<RoundTrip, String> {
    let sim = Sim::start(Config::default(), None);
    let listener = TcpListener::bind("127.0.0.1:0").map_err(|e| e.to_string())?;
    let addr = listener.local_addr().map_err(|e| e.to_string())?;
    sim.serve_tcp(listener);
    let mut c = Client::connect_tcp(addr, ClientConfig::default()).map_err(|e| e.to_string())?;
    for _ in 0..500.min(n) {
        c.state().map_err(|e| e.to_string())?;
    }
    let mut times = Vec::with_capacity(n);
    let mut reply_len = 0usize;
    for _ in 0..n {
        let t = Instant::now();
        let s = c.state().map_err(|e| e.to_string())?;
        times.push(t.elapsed());
        black_box(s);
    }
    {
        let mut buf = [0u8; MAX_FRAME_LEN];
        let st = sim.lock().state();
        reply_len = reply_len.max(
            encode_frame(
                PROTOCOL_VERSION,
                1,
                &protograsp::wire::Response::State(st),
                &mut buf,
            )
            .unwrap_or(0),
        );
    }
    sim.shutdown();
    times.sort();
    let mut req = [0u8; MAX_FRAME_LEN];
    let req_len = encode_frame(PROTOCOL_VERSION, 1, &Request::GetState, &mut req).unwrap_or(0);

    // Baseline: a bare TCP echo of the same message sizes, no framing, no controller.
    let l = TcpListener::bind("127.0.0.1:0").map_err(|e| e.to_string())?;
    let eaddr = l.local_addr().map_err(|e| e.to_string())?;
    let server = std::thread::spawn(move || -> std::io::Result<()> {
        let (mut s, _) = l.accept()?;
        s.set_nodelay(true)?;
        let mut inb = vec![0u8; req_len];
        let outb = vec![1u8; reply_len];
        loop {
            if s.read_exact(&mut inb).is_err() {
                return Ok(());
            }
            s.write_all(&outb)?;
        }
    });
    let mut s = TcpStream::connect(eaddr).map_err(|e| e.to_string())?;
    s.set_nodelay(true).map_err(|e| e.to_string())?;
    let mut back = vec![0u8; reply_len];
    let mut echo = Vec::with_capacity(n);
    for i in 0..n + 500.min(n) {
        let t = Instant::now();
        s.write_all(&req[..req_len]).map_err(|e| e.to_string())?;
        s.read_exact(&mut back).map_err(|e| e.to_string())?;
        if i >= 500.min(n) {
            echo.push(t.elapsed());
        }
    }
    drop(s);
    let _ = server.join();
    echo.sort();
    Ok(RoundTrip {
        median: percentile(&times, 0.5),
        p99: percentile(&times, 0.99),
        echo_median: percentile(&echo, 0.5),
        request_bytes: req_len,
        reply_bytes: reply_len,
    })
}

/// Decoder throughput on `data` fed in 64 KiB chunks, MB/s (best of `reps`), and the number
/// of intact frames found.
pub fn decode_rate(data: &[u8], reps: usize) -> (f64, usize) {
    let mut best = f64::INFINITY;
    let mut frames = 0usize;
    for _ in 0..reps.max(1) {
        let mut dec = FrameDecoder::new();
        let mut found = 0usize;
        let t = Instant::now();
        for chunk in data.chunks(64 * 1024) {
            dec.feed_all(black_box(chunk), |ev| {
                if let Event::Frame(f) = ev {
                    if decode_payload::<Request>(f.payload).is_some() {
                        found += 1;
                    }
                }
            });
        }
        best = best.min(t.elapsed().as_secs_f64());
        frames = found;
    }
    (data.len() as f64 / best / 1e6, frames)
}

/// Baseline: scanning the same bytes for delimiters only, MB/s (best of `reps`).
pub fn scan_rate(data: &[u8], reps: usize) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..reps.max(1) {
        let t = Instant::now();
        let z = black_box(data).iter().filter(|&&b| b == 0).count();
        black_box(z);
        best = best.min(t.elapsed().as_secs_f64());
    }
    data.len() as f64 / best / 1e6
}

/// `n` GetState round trips, one by one, to a robot already listening at `addr` (e.g. the
/// firmware image in QEMU, `scripts/run-firmware`), after `n / 10` warm-up requests: the
/// sorted round-trip times.
pub fn round_trip_to(addr: &str, n: usize) -> Result<Vec<Duration>, String> {
    let cfg = ClientConfig {
        timeout: Duration::from_secs(2),
        ..ClientConfig::default()
    };
    let mut c = Client::connect_tcp(addr, cfg).map_err(|e| format!("{addr}: {e}"))?;
    for _ in 0..n / 10 {
        c.state().map_err(|e| e.to_string())?;
    }
    let mut times = Vec::with_capacity(n);
    for _ in 0..n {
        let t = Instant::now();
        black_box(c.state().map_err(|e| e.to_string())?);
        times.push(t.elapsed());
    }
    times.sort();
    Ok(times)
}

/// Run the benchmarks and print the figures.
pub fn run(args: &[String]) -> Result<(), String> {
    let mut n = 10_000usize;
    let mut mib = 64usize;
    let mut robot = None;
    let mut i = 0;
    while i < args.len() {
        let v = args.get(i + 1).and_then(|v| v.parse::<usize>().ok());
        match (args[i].as_str(), v) {
            ("--round-trips", Some(v)) if v > 0 => n = v,
            ("--garbage-mib", Some(v)) if v > 0 => mib = v,
            ("--robot", _) if i + 1 < args.len() => robot = Some(args[i + 1].clone()),
            (a, _) => return Err(format!("bench: bad argument {a:?}\n{}", super::USAGE)),
        }
        i += 2;
    }
    if let Some(addr) = robot {
        let addr = addr.strip_prefix("tcp://").unwrap_or(&addr);
        let t = round_trip_to(addr, n)?;
        println!(
            "round trip GetState to {addr} over TCP ({n} requests): median {:.1} us, p99 {:.1} us, min {:.1} us, max {:.1} us",
            us(percentile(&t, 0.5)),
            us(percentile(&t, 0.99)),
            us(t[0]),
            us(t[t.len() - 1])
        );
        return Ok(());
    }
    println!("firmware-sim bench ({} round trips, {mib} MiB garbage)", n);
    let rt = round_trip(n)?;
    println!(
        "round trip GetState ({} B out, {} B back) over loopback TCP: median {:.1} us, p99 {:.1} us (raw TCP echo of the same sizes: median {:.1} us, ratio {:.2})",
        rt.request_bytes,
        rt.reply_bytes,
        us(rt.median),
        us(rt.p99),
        us(rt.echo_median),
        us(rt.median) / us(rt.echo_median).max(1e-9)
    );
    let g = garbage(mib << 20, 0x5EED);
    let (rate, frames) = decode_rate(&g, 3);
    let scan = scan_rate(&g, 3);
    println!(
        "decoder on random garbage: {rate:.0} MB/s ({frames} frames accepted; delimiter scan baseline {scan:.0} MB/s, ratio {:.2})",
        rate / scan
    );
    let mut stream = Vec::with_capacity(mib << 20);
    let mut buf = [0u8; MAX_FRAME_LEN];
    let mut seq = 1u32;
    while stream.len() < (mib << 20) / 4 {
        let req = Request::MoveJoints {
            target: [0.1 * f64::from(seq % 7); DOF],
            max_velocity: 0.5,
        };
        let k = encode_frame(PROTOCOL_VERSION, seq, &req, &mut buf).unwrap_or(0);
        stream.extend_from_slice(&buf[..k]);
        seq = seq.wrapping_add(1);
    }
    let (rate, frames) = decode_rate(&stream, 3);
    println!(
        "decoder on valid MoveJoints frames: {rate:.0} MB/s, {:.2} M frames/s ({frames} frames)",
        rate * 1e6 / (stream.len() as f64 / frames.max(1) as f64) / 1e6
    );
    Ok(())
}
