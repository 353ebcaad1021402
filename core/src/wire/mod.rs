//! The robot command protocol: versioned messages in checksummed, sequence-numbered frames.
//!
//! Written once and used by both sides: the host (planner CLI, through [`client::Client`]) and
//! the robot-side controller (`firmware-sim`, on a microcontroller or against the simulator).
//!
//! * **Messages** ([`Request`], [`Response`]): postcard-encoded, fixed-size, `Copy`, no heap.
//!   Version negotiation by [`Hello`] / [`Welcome`]; typed acknowledgements ([`Ack`]) and
//!   errors ([`ErrorCode`]) that name the violated limit (joint index, value, bound).
//!   Version 2 adds [`Request::SetPreshapeOpening`] (the preshape with the fingers opened
//!   wider than the standard 30 degrees); in a version-1 session that request is
//!   [`ErrorCode::Malformed`], and the client falls back to `SetPreshape` when the opening is
//!   the standard one.
//! * **Frames** ([`encode_frame`], [`FrameDecoder`]): `COBS(version u8 | seq u32 LE | payload |
//!   CRC-32 LE) 0x00`, at most [`MAX_FRAME_LEN`] = 256 bytes on the wire. The streaming decoder
//!   takes arbitrary chunks, resynchronises on the next `0x00` after garbage, rejects oversize
//!   frames, never panics, O(n).
//! * **Sequence numbers**: every request carries one; the reply carries the same. Within a
//!   session (named by [`Hello::client_id`]) the robot executes a request only if its number
//!   is newer than the last one (serial-number arithmetic modulo 2^32); the same number again
//!   is answered with the cached reply (so a host may retry after a timeout without the command
//!   running twice), and an older one with [`ErrorCode::StaleSequence`]. Sequence number 0 is
//!   never executed: hosts start at 1. `Hello` itself is exempt and may use any number.
//! * **Watchdog**: while a motion runs, the session that started it must send a valid frame
//!   (any request; [`Request::Heartbeat`] when there is nothing else) within
//!   [`Welcome::watchdog_ms`], or the robot halts and enters [`Mode::Fault`].

mod crc;
mod frame;
mod msg;

#[cfg(feature = "std")]
pub mod client;

pub use crc::crc32;
pub use frame::{
    cobs_encode, decode_payload, encode_frame, DecodeError, EncodeError, Event, Frame,
    FrameDecoder, CRC_LEN, HEADER_LEN, MAX_FRAME_LEN, MAX_PAYLOAD_LEN, MAX_RAW_LEN,
};
pub use msg::{
    Ack, CommandKind, ErrorCode, FaultCause, Field, GraspOutcome, HandMotion, HandState, Hello,
    Mode, Preshape, Request, Response, RobotState, Welcome, DOF, MIN_PROTOCOL_VERSION,
    PROTOCOL_VERSION,
};

/// True when sequence number `seq` is newer than `last` (serial-number arithmetic: within
/// 2^31 ahead, modulo 2^32).
pub fn seq_newer(seq: u32, last: u32) -> bool {
    let d = seq.wrapping_sub(last);
    d != 0 && d < 0x8000_0000
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame_of(msg: &impl serde::Serialize, seq: u32) -> ([u8; MAX_FRAME_LEN], usize) {
        let mut out = [0u8; MAX_FRAME_LEN];
        let n = encode_frame(PROTOCOL_VERSION, seq, msg, &mut out).unwrap();
        (out, n)
    }

    fn decode_all(bytes: &[u8]) -> (Vec<(u32, Vec<u8>)>, Vec<DecodeError>) {
        let mut dec = FrameDecoder::new();
        let mut frames = Vec::new();
        let mut errs = Vec::new();
        dec.feed_all(bytes, |ev| match ev {
            Event::Frame(f) => frames.push((f.seq, f.payload.to_vec())),
            Event::Dropped(e) => errs.push(e),
        });
        (frames, errs)
    }

    #[test]
    fn round_trip_every_request() {
        let reqs = [
            Request::Hello(Hello {
                min_version: 1,
                max_version: 1,
                client_id: u64::MAX,
            }),
            Request::GetState,
            Request::MoveJoints {
                target: [0.1, -0.2, 0.3, -1.0, 0.5, 1.2, -3.0],
                max_velocity: 0.5,
            },
            Request::SetPreshape(Preshape::Cylindric),
            Request::CloseHand { force: 12.5 },
            Request::OpenHand,
            Request::Lift { distance: 0.1 },
            Request::Stop,
            Request::Heartbeat,
            Request::ClearFault,
            Request::SetPreshapeOpening {
                preshape: Preshape::Parallel,
                opening: 1.0,
            },
        ];
        for (i, r) in reqs.iter().enumerate() {
            let (buf, n) = frame_of(r, i as u32 + 1);
            assert!(n <= MAX_FRAME_LEN);
            assert_eq!(buf[..n - 1].iter().filter(|&&b| b == 0).count(), 0);
            let (frames, errs) = decode_all(&buf[..n]);
            assert!(errs.is_empty());
            assert_eq!(frames.len(), 1);
            assert_eq!(frames[0].0, i as u32 + 1);
            assert_eq!(decode_payload::<Request>(&frames[0].1), Some(*r));
        }
    }

    #[test]
    fn biggest_response_fits() {
        let st = RobotState {
            mode: Mode::Fault,
            fault: Some(FaultCause::Hardware(u16::MAX)),
            joints: [f64::MAX; DOF],
            target: [f64::MIN; DOF],
            hand: HandState {
                preshape: Preshape::Cylindric,
                closure: 1.0,
                force: 1.0,
                motion: HandMotion::Opening,
            },
            grasp: Some(GraspOutcome::Loose),
            uptime_ms: u64::MAX,
            bad_frames: u32::MAX,
        };
        let (buf, n) = frame_of(&Response::State(st), u32::MAX);
        let (frames, _) = decode_all(&buf[..n]);
        assert_eq!(
            decode_payload::<Response>(&frames[0].1),
            Some(Response::State(st))
        );
    }

    #[test]
    fn cobs_edge_lengths() {
        // Raw frames of every length, all-zero and all-nonzero, survive the round trip.
        for len in 0..=MAX_RAW_LEN {
            for fill in [0u8, 0x55] {
                let raw: Vec<u8> = (0..len)
                    .map(|i| if fill == 0 { 0 } else { (i % 255 + 1) as u8 })
                    .collect();
                let mut out = [0u8; MAX_FRAME_LEN];
                let n = cobs_encode(&raw, &mut out).unwrap();
                assert!(n <= MAX_FRAME_LEN, "len {len}: {n}");
                assert!(!out[..n - 1].contains(&0));
                // Decode through the frame decoder's COBS layer by checking the length error
                // path: frames shorter than 9 bytes are TooShort, others fail the CRC.
                let (frames, errs) = decode_all(&out[..n]);
                assert!(frames.is_empty());
                if len == 0 {
                    assert!(errs.is_empty() || errs == [DecodeError::TooShort]);
                } else if len < HEADER_LEN + CRC_LEN {
                    assert_eq!(errs, [DecodeError::TooShort]);
                } else {
                    assert_eq!(errs, [DecodeError::Crc], "len {len}");
                }
            }
        }
    }

    #[test]
    fn resync_after_garbage_and_truncation() {
        let (a, na) = frame_of(&Request::Stop, 5);
        let (b, nb) = frame_of(&Request::Heartbeat, 6);
        let mut s = vec![0x13, 0x37, 0x42];
        s.extend_from_slice(&a[..na / 2]); // truncated frame
        s.push(0);
        s.extend_from_slice(&a[..na]);
        s.extend_from_slice(&[0xFF; 600]); // oversize run
        s.push(0);
        s.extend_from_slice(&b[..nb]);
        let (frames, errs) = decode_all(&s);
        assert_eq!(
            frames.iter().map(|f| f.0).collect::<Vec<_>>(),
            vec![5, 6],
            "errors {errs:?}"
        );
        assert!(errs.contains(&DecodeError::Oversize));
    }

    #[test]
    fn every_single_bit_flip_is_caught() {
        let (a, n) = frame_of(
            &Request::MoveJoints {
                target: [0.5; DOF],
                max_velocity: 1.0,
            },
            9,
        );
        for i in 0..n - 1 {
            for bit in 0..8 {
                let mut c = a;
                c[i] ^= 1 << bit;
                let (frames, _) = decode_all(&c[..n]);
                assert!(frames.is_empty(), "flip byte {i} bit {bit} accepted");
            }
        }
    }

    #[test]
    fn byte_at_a_time_equals_whole() {
        let (a, n) = frame_of(&Request::CloseHand { force: 3.0 }, 77);
        let mut dec = FrameDecoder::new();
        let mut got = 0;
        for &b in &a[..n] {
            dec.feed_all(&[b], |ev| {
                if let Event::Frame(f) = ev {
                    assert_eq!(f.seq, 77);
                    got += 1;
                }
            });
        }
        assert_eq!(got, 1);
    }

    #[test]
    fn serial_numbers() {
        assert!(seq_newer(1, 0));
        assert!(!seq_newer(0, 0));
        assert!(!seq_newer(4, 5));
        assert!(seq_newer(2, u32::MAX));
    }
}
