//! The wire protocol's frame decoder and client, from outside the core: seeded random
//! chunking and mutation, garbage, oversize frames, and the client's retry logic over an
//! in-memory link.

use protograsp::rng::Rng;
use protograsp::wire::client::{Client, ClientConfig, ClientError, Link};
use protograsp::wire::{
    decode_payload, encode_frame, DecodeError, Event, FrameDecoder, Mode, Request, Response,
    Welcome, DOF, MAX_FRAME_LEN, MAX_RAW_LEN, PROTOCOL_VERSION,
};
use std::collections::VecDeque;
use std::io::{self, Read, Write};
use std::time::Duration;

fn frame(seq: u32, req: &Request) -> Vec<u8> {
    let mut b = [0u8; MAX_FRAME_LEN];
    let n = encode_frame(PROTOCOL_VERSION, seq, req, &mut b).unwrap();
    b[..n].to_vec()
}

fn some_request(rng: &mut Rng) -> Request {
    let mut t = [0.0; DOF];
    for v in t.iter_mut() {
        *v = rng.uniform() * 4.0 - 2.0;
    }
    match rng.below(4) {
        0 => Request::MoveJoints {
            target: t,
            max_velocity: rng.uniform(),
        },
        1 => Request::CloseHand {
            force: rng.uniform() * 30.0,
        },
        2 => Request::Lift {
            distance: rng.uniform(),
        },
        _ => Request::Heartbeat,
    }
}

fn decode(bytes: &[u8], chunks: &mut Rng) -> (Vec<(u32, Request)>, usize) {
    let mut dec = FrameDecoder::new();
    let mut got = Vec::new();
    let mut dropped = 0;
    let mut rest = bytes;
    while !rest.is_empty() {
        let k = 1 + chunks.below(rest.len().min(300));
        dec.feed_all(&rest[..k], |ev| match ev {
            Event::Frame(f) => got.push((f.seq, decode_payload::<Request>(f.payload).unwrap())),
            Event::Dropped(_) => dropped += 1,
        });
        rest = &rest[k..];
    }
    (got, dropped)
}

#[test]
fn random_chunking_finds_every_frame_between_garbage() {
    let mut rng = Rng::new(1);
    for _ in 0..200 {
        let mut stream = Vec::new();
        let mut want = Vec::new();
        for seq in 1..20u32 {
            if rng.below(3) == 0 {
                // Garbage without a delimiter, then one to resynchronise.
                stream.extend((0..rng.below(400)).map(|_| 1 + rng.below(255) as u8));
                stream.push(0);
            }
            let r = some_request(&mut rng);
            stream.extend_from_slice(&frame(seq, &r));
            want.push((seq, r));
        }
        let (got, _) = decode(&stream, &mut rng);
        assert_eq!(got, want);
    }
}

#[test]
fn mutated_frames_never_decode_as_something_else() {
    let mut rng = Rng::new(2);
    for round in 0..20_000 {
        let r = some_request(&mut rng);
        let mut f = frame(round, &r);
        let n = f.len();
        let flips = 1 + rng.below(3);
        for _ in 0..flips {
            let i = rng.below(n - 1);
            f[i] ^= 1 + rng.below(255) as u8;
        }
        let (got, _) = decode(&f, &mut rng);
        // A mutation can only be caught (no frame) - never accepted as another message.
        assert!(
            got.is_empty() || got == [(round, r)],
            "round {round}: {got:?}"
        );
    }
}

#[test]
fn garbage_never_panics_and_costs_linear_time() {
    let mut rng = Rng::new(3);
    let mut dec = FrameDecoder::new();
    let mut events = 0usize;
    let mut bytes = 0usize;
    for _ in 0..200 {
        let len = rng.below(70_000);
        let mode = rng.below(4);
        let g: Vec<u8> = (0..len)
            .map(|_| match mode {
                0 => rng.below(256) as u8,
                1 => 0,
                2 => 0xFF,
                _ => [0u8, 1, 2, 0xFE, 0xFF][rng.below(5)],
            })
            .collect();
        bytes += g.len();
        dec.feed_all(&g, |_| events += 1);
    }
    // At most one event per delimiter plus one oversize per run.
    assert!(events <= bytes);
}

#[test]
fn oversize_frames_are_rejected_and_the_next_frame_survives() {
    let mut s = vec![0xFFu8; 3 * MAX_RAW_LEN];
    s.push(0);
    s.extend(vec![0x01u8; 10 * MAX_RAW_LEN]); // a run of empty blocks: zeros after decoding
    s.push(0);
    s.extend_from_slice(&frame(9, &Request::Stop));
    let mut dec = FrameDecoder::new();
    let mut evs = Vec::new();
    dec.feed_all(&s, |ev| {
        evs.push(match ev {
            Event::Frame(f) => Ok(f.seq),
            Event::Dropped(e) => Err(e),
        })
    });
    assert_eq!(
        evs,
        [
            Err(DecodeError::Oversize),
            Err(DecodeError::Oversize),
            Ok(9)
        ]
    );
}

/// An in-memory robot: answers each request frame, dropping the first `drop_first` replies.
struct FakeRobot {
    dec: FrameDecoder,
    out: VecDeque<u8>,
    drop_first: usize,
    seen: Vec<u32>,
}

impl Read for FakeRobot {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if self.out.is_empty() {
            return Err(io::ErrorKind::TimedOut.into());
        }
        let n = buf.len().min(self.out.len());
        for b in buf.iter_mut().take(n) {
            *b = self.out.pop_front().unwrap();
        }
        Ok(n)
    }
}

impl Write for FakeRobot {
    fn write(&mut self, data: &[u8]) -> io::Result<usize> {
        let mut replies = Vec::new();
        self.dec.feed_all(data, |ev| {
            if let Event::Frame(f) = ev {
                let req = decode_payload::<Request>(f.payload).unwrap();
                replies.push((f.seq, req));
            }
        });
        for (seq, req) in replies {
            self.seen.push(seq);
            if self.drop_first > 0 {
                self.drop_first -= 1;
                continue;
            }
            let resp = match req {
                Request::Hello(_) => Response::Welcome(Welcome {
                    version: 1,
                    last_seq: 41,
                    max_frame: MAX_FRAME_LEN as u16,
                    watchdog_ms: 500,
                    dof: 7,
                }),
                other => Response::Ack(protograsp::wire::Ack {
                    command: other.kind(),
                    mode: Mode::Idle,
                    eta_ms: 0,
                }),
            };
            let mut b = [0u8; MAX_FRAME_LEN];
            let n = encode_frame(1, seq, &resp, &mut b).unwrap();
            // An unrelated stale reply first: the client must skip it.
            let mut stale = [0u8; MAX_FRAME_LEN];
            let k = encode_frame(1, seq.wrapping_sub(7), &resp, &mut stale).unwrap();
            self.out.extend(&stale[..k]);
            self.out.extend(&b[..n]);
        }
        Ok(data.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Link for FakeRobot {
    fn set_read_timeout(&mut self, _: Duration) -> io::Result<()> {
        Ok(())
    }
}

#[test]
fn client_retries_with_the_same_sequence_number() {
    let robot = FakeRobot {
        dec: FrameDecoder::new(),
        out: VecDeque::new(),
        drop_first: 0,
        seen: Vec::new(),
    };
    let cfg = ClientConfig {
        timeout: Duration::from_millis(5),
        retries: 3,
        client_id: 1,
    };
    let mut c = Client::new(robot, cfg);
    c.hello().unwrap();
    // The session had reached 41: new requests continue after it.
    assert_eq!(c.next_seq(), 42);
    c.link_mut().drop_first = 2;
    let a = c.heartbeat().unwrap();
    assert_eq!(a.command, protograsp::wire::CommandKind::Heartbeat);
    assert_eq!(&c.link_mut().seen[1..], &[42, 42, 42]);
    c.link_mut().drop_first = 10;
    let e = c.stop().unwrap_err();
    assert!(
        matches!(
            e,
            ClientError::Timeout {
                seq: 43,
                attempts: 4,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(c.pending().map(|p| p.0), Some(43));
    c.link_mut().drop_first = 0;
    assert!(c.retry_pending().unwrap().is_some());
    assert_eq!(c.link_mut().seen.last(), Some(&43));
}
