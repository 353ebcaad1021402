//! The controller through its wire interface, in process (no sockets): validation, the state
//! machine, replay protection, the watchdog, several sessions, and seeded fuzzing.

use firmware_sim::controller::{Config, Controller};
use firmware_sim::host::HOME;
use firmware_sim::sim::SimRobot;
use firmware_sim::Port;
use protograsp::rng::Rng;
use protograsp::wire::{
    decode_payload, encode_frame, CommandKind, ErrorCode, Event, FaultCause, Field, FrameDecoder,
    Hello, Mode, Preshape, Request, Response, DOF, MAX_FRAME_LEN, PROTOCOL_VERSION,
};

type Ctl = Controller<SimRobot>;

fn ctl() -> Ctl {
    Controller::new(SimRobot::new(HOME), Config::default())
}

fn frame(seq: u32, req: &Request) -> Vec<u8> {
    let mut b = [0u8; MAX_FRAME_LEN];
    let n = encode_frame(PROTOCOL_VERSION, seq, req, &mut b).unwrap();
    b[..n].to_vec()
}

/// Send raw bytes on `port`, return the decoded replies `(seq, response)`.
fn send_raw(c: &mut Ctl, port: &mut Port, bytes: &[u8]) -> Vec<(u32, Response)> {
    let mut raw = Vec::new();
    port.receive(c, bytes, |r| raw.extend_from_slice(r));
    let mut out = Vec::new();
    FrameDecoder::new().feed_all(&raw, |ev| {
        if let Event::Frame(f) = ev {
            out.push((f.seq, decode_payload::<Response>(f.payload).unwrap()));
        }
    });
    out
}

fn send(c: &mut Ctl, port: &mut Port, seq: u32, req: Request) -> Response {
    let r = send_raw(c, port, &frame(seq, &req));
    assert_eq!(r.len(), 1, "one reply to {req:?}");
    assert_eq!(r[0].0, seq);
    r[0].1
}

fn hello(c: &mut Ctl, port: &mut Port, id: u64) {
    let r = send(
        c,
        port,
        0,
        Request::Hello(Hello {
            min_version: 1,
            max_version: PROTOCOL_VERSION,
            client_id: id,
        }),
    );
    assert!(matches!(r, Response::Welcome(_)), "{r:?}");
}

fn refused(r: Response) -> ErrorCode {
    match r {
        Response::Error(e) => e,
        other => panic!("expected a refusal, got {other:?}"),
    }
}

fn run_ms(c: &mut Ctl, ms: u64) {
    let t = c.now_us();
    c.tick(t + ms * 1000);
}

#[test]
fn hello_first_and_version_negotiation() {
    let mut c = ctl();
    let mut p = Port::new();
    assert_eq!(
        refused(send(&mut c, &mut p, 1, Request::GetState)),
        ErrorCode::HelloRequired
    );
    let r = send(
        &mut c,
        &mut p,
        0,
        Request::Hello(Hello {
            min_version: 3,
            max_version: 9,
            client_id: 1,
        }),
    );
    assert!(matches!(
        refused(r),
        ErrorCode::UnsupportedVersion { min: 1, max: 2 }
    ));
    let r = send(
        &mut c,
        &mut p,
        0,
        Request::Hello(Hello {
            min_version: 0,
            max_version: 9,
            client_id: 1,
        }),
    );
    let Response::Welcome(w) = r else { panic!() };
    assert_eq!((w.version, w.last_seq, w.dof), (2, 0, 7));
    assert!(matches!(
        send(&mut c, &mut p, 1, Request::GetState),
        Response::State(_)
    ));
}

/// A version-1 host gets version 1, and the version-2 `SetPreshapeOpening` is not a message of
/// its session: refused as malformed, not executed. Version 2 checks the opening's range.
#[test]
fn preshape_opening_needs_version_2_and_is_range_checked() {
    let v1 = |seq: u32, req: &Request| {
        let mut b = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(1, seq, req, &mut b).unwrap();
        b[..n].to_vec()
    };
    let mut c = ctl();
    let mut p = Port::new();
    let hello1 = Request::Hello(Hello {
        min_version: 1,
        max_version: 1,
        client_id: 7,
    });
    let r = send_raw(&mut c, &mut p, &v1(0, &hello1));
    assert!(
        matches!(r[0].1, Response::Welcome(w) if w.version == 1),
        "{r:?}"
    );
    let open60 = Request::SetPreshapeOpening {
        preshape: Preshape::Cylindric,
        opening: 60f64.to_radians(),
    };
    let r = send_raw(&mut c, &mut p, &v1(1, &open60));
    assert_eq!(refused(r[0].1), ErrorCode::Malformed);
    assert_eq!(c.state().hand.preshape, Preshape::Parallel);
    let r = send_raw(
        &mut c,
        &mut p,
        &v1(2, &Request::SetPreshape(Preshape::Cylindric)),
    );
    assert!(matches!(r[0].1, Response::Ack(_)), "{r:?}");

    let mut c = ctl();
    let mut p = Port::new();
    hello(&mut c, &mut p, 8);
    let Response::Ack(a) = send(&mut c, &mut p, 1, open60) else {
        panic!("60 degrees is accepted")
    };
    assert_eq!(a.command, CommandKind::SetPreshapeOpening);
    assert_eq!(c.state().hand.preshape, Preshape::Cylindric);
    for (seq, bad) in [(2, 85f64.to_radians()), (3, -0.1), (4, f64::NAN)] {
        let r = refused(send(
            &mut c,
            &mut p,
            seq,
            Request::SetPreshapeOpening {
                preshape: Preshape::Parallel,
                opening: bad,
            },
        ));
        if bad.is_nan() {
            assert_eq!(
                r,
                ErrorCode::NonFinite {
                    field: Field::Opening
                }
            );
        } else {
            assert!(
                matches!(r, ErrorCode::OutOfRange { field: Field::Opening, min, max, .. }
                    if min == 0.0 && (max - 80f64.to_radians()).abs() < 1e-12),
                "{r:?}"
            );
        }
    }
    // Refused openings leave the preshape alone.
    assert_eq!(c.state().hand.preshape, Preshape::Cylindric);
}

#[test]
fn limits_are_named() {
    let mut c = ctl();
    let mut p = Port::new();
    hello(&mut c, &mut p, 1);
    let mut t = HOME;
    t[3] = -2.5;
    let e = refused(send(
        &mut c,
        &mut p,
        1,
        Request::MoveJoints {
            target: t,
            max_velocity: 1.0,
        },
    ));
    assert_eq!(
        e,
        ErrorCode::JointLimit {
            joint: 3,
            value: -2.5,
            lower: -2.0943951023931953,
            upper: 2.0943951023931953
        }
    );
    t = HOME;
    t[6] = f64::NAN;
    assert_eq!(
        refused(send(
            &mut c,
            &mut p,
            2,
            Request::MoveJoints {
                target: t,
                max_velocity: 1.0
            }
        )),
        ErrorCode::NonFinite {
            field: Field::Target(6)
        }
    );
    t = HOME;
    t[1] += 0.1;
    assert_eq!(
        refused(send(
            &mut c,
            &mut p,
            3,
            Request::MoveJoints {
                target: t,
                max_velocity: 10.5
            }
        )),
        ErrorCode::VelocityLimit {
            joint: 1,
            value: 10.5,
            bound: 10.0
        }
    );
    assert!(matches!(
        refused(send(
            &mut c,
            &mut p,
            4,
            Request::MoveJoints {
                target: t,
                max_velocity: -1.0
            }
        )),
        ErrorCode::OutOfRange {
            field: Field::MaxVelocity,
            ..
        }
    ));
    assert!(matches!(
        refused(send(&mut c, &mut p, 5, Request::CloseHand { force: 1e6 })),
        ErrorCode::OutOfRange {
            field: Field::Force,
            value: 1e6,
            ..
        }
    ));
    assert!(matches!(
        refused(send(&mut c, &mut p, 6, Request::Lift { distance: 7.0 })),
        ErrorCode::OutOfRange {
            field: Field::Distance,
            ..
        }
    ));
    // Nothing moved.
    assert_eq!(c.mode(), Mode::Idle);
    assert_eq!(c.state().target, HOME);
}

#[test]
fn grasp_sequence_and_state_machine() {
    let mut c = ctl();
    let mut p = Port::new();
    hello(&mut c, &mut p, 1);
    let mut t = HOME;
    t[0] = 0.5;
    let Response::Ack(a) = send(
        &mut c,
        &mut p,
        1,
        Request::MoveJoints {
            target: t,
            max_velocity: 0.5,
        },
    ) else {
        panic!()
    };
    assert_eq!(
        (a.command, a.mode, a.eta_ms),
        (CommandKind::MoveJoints, Mode::Moving, 1000)
    );
    // Not while moving.
    assert!(matches!(
        refused(send(&mut c, &mut p, 2, Request::CloseHand { force: 10.0 })),
        ErrorCode::InvalidState {
            command: CommandKind::CloseHand,
            mode: Mode::Moving
        }
    ));
    // Halfway: joint 0 moves at the commanded velocity.
    for _ in 0..5 {
        run_ms(&mut c, 100);
        let seq = 0x100 + c.now_us() as u32 / 1000;
        send(&mut c, &mut p, seq, Request::Heartbeat);
    }
    let q = c.state().joints[0];
    assert!((q - 0.25).abs() < 0.01, "{q}");
    for _ in 0..6 {
        run_ms(&mut c, 100);
        let seq = 0x1000 + c.now_us() as u32 / 1000;
        send(&mut c, &mut p, seq, Request::Heartbeat);
    }
    let s = c.state();
    assert_eq!(s.mode, Mode::Idle);
    assert!((s.joints[0] - 0.5).abs() < 1e-9);
    let mut seq = 0x10000;
    let mut next = || {
        seq += 1;
        seq
    };
    assert!(matches!(
        send(
            &mut c,
            &mut p,
            next(),
            Request::SetPreshape(Preshape::Cylindric)
        ),
        Response::Ack(_)
    ));
    assert!(matches!(
        send(&mut c, &mut p, next(), Request::CloseHand { force: 10.0 }),
        Response::Ack(_)
    ));
    assert_eq!(c.mode(), Mode::Grasping);
    assert!(matches!(
        refused(send(
            &mut c,
            &mut p,
            next(),
            Request::SetPreshape(Preshape::Parallel)
        )),
        ErrorCode::InvalidState { .. }
    ));
    for _ in 0..10 {
        run_ms(&mut c, 100);
        send(&mut c, &mut p, next(), Request::Heartbeat);
    }
    assert_eq!(c.mode(), Mode::Holding);
    let before = c.state();
    let Response::Ack(a) = send(&mut c, &mut p, next(), Request::Lift { distance: 0.1 }) else {
        panic!()
    };
    assert_eq!(a.mode, Mode::Moving);
    for _ in 0..12 {
        run_ms(&mut c, 100);
        send(&mut c, &mut p, next(), Request::Heartbeat);
    }
    let after = c.state();
    assert_eq!(after.mode, Mode::Holding);
    let (_, p0) = firmware_sim::sim::flange_pose(&before.joints);
    let (_, p1) = firmware_sim::sim::flange_pose(&after.joints);
    assert!(((p1 - p0) - glam::DVec3::new(0.0, 0.0, 0.1)).length() < 1e-4);
    // No physics judge: no outcome is invented.
    assert_eq!(after.grasp, None);
    assert!(matches!(
        send(&mut c, &mut p, next(), Request::OpenHand),
        Response::Ack(_)
    ));
    assert_eq!(c.mode(), Mode::Idle);
}

#[test]
fn replay_is_answered_from_cache_not_executed() {
    let mut c = ctl();
    let mut p = Port::new();
    hello(&mut c, &mut p, 7);
    let mut t = HOME;
    t[2] = 0.3;
    let mv = Request::MoveJoints {
        target: t,
        max_velocity: 1.0,
    };
    let first = send(&mut c, &mut p, 5, mv);
    let executed = c.stats().executed;
    run_ms(&mut c, 100);
    // The same frame again (a retry): the same bytes back, nothing executed.
    let again = send(&mut c, &mut p, 5, mv);
    assert_eq!(first, again);
    assert_eq!(c.stats().executed, executed);
    assert_eq!(c.stats().replays, 1);
    // An older number: refused.
    assert_eq!(
        refused(send(&mut c, &mut p, 4, Request::Stop)),
        ErrorCode::StaleSequence { seq: 4, last: 5 }
    );
    assert_eq!(c.mode(), Mode::Moving);
    // Sequence 0 is never executed.
    let mut p2 = Port::new();
    hello(&mut c, &mut p2, 8);
    assert!(matches!(
        refused(send(&mut c, &mut p2, 0, Request::Stop)),
        ErrorCode::StaleSequence { .. }
    ));
    // Reconnecting with the same client id resumes the session and its cache.
    let mut p3 = Port::new();
    let r = send(
        &mut c,
        &mut p3,
        0,
        Request::Hello(Hello {
            min_version: 1,
            max_version: PROTOCOL_VERSION,
            client_id: 7,
        }),
    );
    let Response::Welcome(w) = r else { panic!() };
    assert_eq!(w.last_seq, 5);
    assert_eq!(send(&mut c, &mut p3, 5, mv), first);
    assert_eq!(c.stats().executed, executed);
}

#[test]
fn watchdog_stops_the_arm_of_a_silent_host() {
    let mut c = ctl();
    let mut p = Port::new();
    hello(&mut c, &mut p, 1);
    let mut other = Port::new();
    hello(&mut c, &mut other, 2);
    let mut t = HOME;
    t[0] = 2.0;
    send(
        &mut c,
        &mut p,
        1,
        Request::MoveJoints {
            target: t,
            max_velocity: 0.5,
        },
    );
    // Another session polling does not keep the owner's motion alive.
    let mut seq = 1;
    for _ in 0..7 {
        run_ms(&mut c, 100);
        seq += 1;
        send(&mut c, &mut other, seq, Request::GetState);
    }
    let s = c.state();
    assert_eq!(s.mode, Mode::Fault);
    assert_eq!(s.fault, Some(FaultCause::Watchdog));
    let stopped = s.joints[0];
    assert!(stopped > 0.2 && stopped < 0.3, "{stopped}");
    run_ms(&mut c, 1000);
    assert_eq!(c.state().joints[0], stopped, "the arm stays halted");
    assert!(matches!(
        refused(send(
            &mut c,
            &mut p,
            2,
            Request::MoveJoints {
                target: t,
                max_velocity: 0.5
            }
        )),
        ErrorCode::Faulted {
            cause: FaultCause::Watchdog
        }
    ));
    assert!(matches!(
        send(&mut c, &mut p, 3, Request::ClearFault),
        Response::Ack(_)
    ));
    assert_eq!(c.mode(), Mode::Idle);
}

#[test]
fn hardware_fault_halts() {
    let mut c = ctl();
    let mut p = Port::new();
    hello(&mut c, &mut p, 1);
    c.robot_mut().set_fault(Some(42));
    run_ms(&mut c, 2);
    assert_eq!(c.state().fault, Some(FaultCause::Hardware(42)));
    assert!(matches!(
        refused(send(&mut c, &mut p, 1, Request::ClearFault)),
        ErrorCode::Faulted { .. }
    ));
    c.robot_mut().set_fault(None);
    send(&mut c, &mut p, 2, Request::ClearFault);
    assert_eq!(c.mode(), Mode::Idle);
}

#[test]
fn other_sessions_are_busy_but_may_stop() {
    let mut c = ctl();
    let (mut a, mut b) = (Port::new(), Port::new());
    hello(&mut c, &mut a, 1);
    hello(&mut c, &mut b, 2);
    let mut t = HOME;
    t[4] = 1.0;
    send(
        &mut c,
        &mut a,
        1,
        Request::MoveJoints {
            target: t,
            max_velocity: 0.5,
        },
    );
    assert_eq!(
        refused(send(
            &mut c,
            &mut b,
            1,
            Request::MoveJoints {
                target: HOME,
                max_velocity: 0.5
            }
        )),
        ErrorCode::Busy {
            command: CommandKind::MoveJoints
        }
    );
    run_ms(&mut c, 100);
    assert!(matches!(
        send(&mut c, &mut b, 2, Request::Stop),
        Response::Ack(_)
    ));
    assert_eq!(c.mode(), Mode::Idle);
    let q = c.state().joints;
    run_ms(&mut c, 500);
    assert_eq!(c.state().joints, q);
}

/// Seeded mutation fuzzing: valid command frames, mutated (bit flips, byte changes,
/// truncation, splices, garbage), fed in random chunks to one link while another link keeps
/// working. The controller never panics, never executes a frame that was altered, and keeps
/// answering the healthy link.
#[test]
fn fuzz_controller_with_mutated_frames() {
    let mut rng = Rng::new(0xF022);
    let mut c = ctl();
    let mut bad = Port::new();
    let mut good = Port::new();
    hello(&mut c, &mut bad, 1);
    hello(&mut c, &mut good, 2);
    let mut good_seq = 1u32;
    let reqs = |rng: &mut Rng| -> Request {
        let mut t = HOME;
        for v in t.iter_mut() {
            *v += (rng.uniform() - 0.5) * 0.2;
        }
        match rng.below(9) {
            7 => Request::SetPreshapeOpening {
                preshape: Preshape::Parallel,
                opening: rng.uniform() * 1.6,
            },
            0 => Request::MoveJoints {
                target: t,
                max_velocity: rng.uniform() * 2.0,
            },
            1 => Request::CloseHand {
                force: rng.uniform() * 50.0,
            },
            2 => Request::Lift {
                distance: rng.uniform() * 0.2,
            },
            3 => Request::SetPreshape(Preshape::Cylindric),
            4 => Request::OpenHand,
            5 => Request::Stop,
            6 => Request::ClearFault,
            _ => Request::GetState,
        }
    };
    let mut seq = 1u32;
    for round in 0..3000 {
        let mut f = frame(seq, &reqs(&mut rng));
        let mut originals = vec![f.clone()];
        let body = f.len() - 1;
        match rng.below(6) {
            0 => f[rng.below(body)] ^= 1 << rng.below(8),
            1 => {
                let i = rng.below(body);
                f[i] = f[i].wrapping_add(1 + rng.below(255) as u8);
            }
            2 => f.truncate(rng.below(body)),
            3 => {
                let other = frame(seq + 1, &reqs(&mut rng));
                originals.push(other.clone());
                let cut = rng.below(body);
                f.truncate(cut);
                f.extend_from_slice(&other[cut.min(other.len() - 1)..]);
            }
            4 => f = (0..rng.below(600)).map(|_| rng.below(256) as u8).collect(),
            _ => {
                let i = rng.below(body);
                f.insert(i, rng.below(256) as u8);
            }
        }
        let before = c.stats().executed;
        let mut rest = &f[..];
        while !rest.is_empty() {
            let k = 1 + rng.below(rest.len());
            let _ = send_raw(&mut c, &mut bad, &rest[..k]);
            rest = &rest[k..];
        }
        // A delimiter ends whatever was left open; nothing altered may have run.
        let _ = send_raw(&mut c, &mut bad, &[0]);
        // A splice can reproduce an original frame whole; only that may run.
        let intact = originals
            .iter()
            .any(|o| f.windows(o.len() - 1).any(|w| w == &o[..o.len() - 1]));
        if !intact {
            assert_eq!(
                c.stats().executed,
                before,
                "round {round}: altered frame executed"
            );
        }
        seq += 2;
        if round % 50 == 0 {
            c.tick(c.now_us() + 20_000);
            good_seq += 1;
            let r = send(&mut c, &mut good, good_seq, Request::GetState);
            assert!(matches!(r, Response::State(_)));
        }
    }
    assert!(c.stats().bad_frames > 2000);
}

/// Valid but hostile commands (random values in and out of range): every one is either
/// executed within limits or refused with a typed error; the setpoint never leaves the limits.
#[test]
fn fuzz_controller_with_hostile_values() {
    let mut rng = Rng::new(0xBAD);
    let mut c = ctl();
    let mut p = Port::new();
    hello(&mut c, &mut p, 1);
    let lim = c.config().limits;
    let specials = [
        f64::NAN,
        f64::INFINITY,
        -f64::INFINITY,
        0.0,
        -0.0,
        1e308,
        -1e-300,
    ];
    let val = |rng: &mut Rng, scale: f64| -> f64 {
        if rng.below(10) == 0 {
            specials[rng.below(specials.len())]
        } else {
            (rng.uniform() - 0.5) * scale
        }
    };
    for seq in 1..4000u32 {
        let mut target = [0.0; DOF];
        for v in target.iter_mut() {
            *v = val(&mut rng, 7.0);
        }
        let req = match rng.below(8) {
            0 | 1 => Request::MoveJoints {
                target,
                max_velocity: val(&mut rng, 25.0),
            },
            6 => Request::SetPreshapeOpening {
                preshape: Preshape::Cylindric,
                opening: val(&mut rng, 4.0),
            },
            2 => Request::CloseHand {
                force: val(&mut rng, 100.0),
            },
            3 => Request::Lift {
                distance: val(&mut rng, 1.0),
            },
            4 => Request::Stop,
            5 => Request::OpenHand,
            _ => Request::ClearFault,
        };
        let r = send(&mut c, &mut p, seq, req);
        if let Request::SetPreshapeOpening { opening, .. } = req {
            let ok = opening.is_finite() && (lim.opening.0..=lim.opening.1).contains(&opening);
            if !ok {
                assert!(matches!(r, Response::Error(_)), "{opening} accepted: {r:?}");
            }
        }
        c.tick(c.now_us() + 1000 * rng.below(50) as u64);
        let s = c.state();
        for i in 0..DOF {
            let (lo, hi) = lim.position[i];
            assert!(s.target[i] >= lo && s.target[i] <= hi && s.joints[i].is_finite());
        }
    }
}
