//! protograsp's robot side: the controller that validates and executes the command layer
//! ([`protograsp::wire`]), written to link into firmware, and a simulator to run it against.
//!
//! * [`controller::Controller`]: sessions with replay protection, validation of every command
//!   against [`limits::Limits`] (KUKA LBR iiwa 7 R800 from its URDF), the state machine
//!   (Idle, Moving, Grasping, Holding, Fault) and the watchdog. No heap.
//! * [`robot::Robot`]: the hardware seam (joint setpoints, joint readings, hand commands).
//! * [`sim::SimRobot`]: a time-stepped simulated arm and SDH hand; [`sim::GraspJudge`] is the
//!   seam for the physics that will judge grasps.
//! * [`Port`]: one link's decoder and session, gluing bytes in to reply frames out.
//! * `host` (feature `std`): the TCP / serial server of the `firmware-sim` binary and its
//!   benchmarks.
//!
//! Without the default `std` feature the crate is `#![no_std]`.
#![cfg_attr(not(feature = "std"), no_std)]
#![warn(missing_docs)]

pub mod controller;
pub mod limits;
pub mod robot;
pub mod sim;

#[cfg(feature = "std")]
pub mod host;

pub use controller::{Config, Controller, LinkSession};
pub use limits::Limits;
pub use robot::Robot;

use protograsp::wire::{Event, FrameDecoder, MAX_FRAME_LEN};

/// One link (a TCP connection, a serial line): its frame decoder and the session it speaks
/// for. Feed it received bytes; it hands each reply frame to `send`.
#[derive(Debug, Clone)]
pub struct Port {
    decoder: FrameDecoder,
    session: LinkSession,
    out: [u8; MAX_FRAME_LEN],
}

impl Default for Port {
    fn default() -> Self {
        Self::new()
    }
}

impl Port {
    /// A fresh link.
    pub const fn new() -> Self {
        Port {
            decoder: FrameDecoder::new(),
            session: LinkSession::new(),
            out: [0; MAX_FRAME_LEN],
        }
    }

    /// The link's session binding.
    pub fn session(&self) -> &LinkSession {
        &self.session
    }

    /// Decode `bytes`, let `ctl` handle every intact frame (dropped ones are counted), and
    /// pass each reply to `send`. The controller should have been ticked to the current time.
    pub fn receive<R: Robot>(
        &mut self,
        ctl: &mut Controller<R>,
        mut bytes: &[u8],
        mut send: impl FnMut(&[u8]),
    ) {
        while !bytes.is_empty() {
            let (used, ev) = self.decoder.feed(bytes);
            match ev {
                Some(Event::Frame(f)) => {
                    let n = ctl.handle_frame(&mut self.session, &f, &mut self.out);
                    if let Some(reply) = self.out.get(..n).filter(|r| !r.is_empty()) {
                        send(reply);
                    }
                }
                Some(Event::Dropped(_)) => ctl.note_bad_frame(),
                None => {}
            }
            bytes = bytes.get(used..).unwrap_or(&[]);
        }
    }

    /// Like [`receive`](Self::receive) for a controller shared between links: `with_ctl` is
    /// called once per frame with a closure to run on the controller (lock it there), so the
    /// lock is held for one frame at a time, never while decoding or sending.
    pub fn receive_shared<R: Robot>(
        &mut self,
        mut bytes: &[u8],
        mut with_ctl: impl FnMut(&mut dyn FnMut(&mut Controller<R>)),
        mut send: impl FnMut(&[u8]),
    ) {
        while !bytes.is_empty() {
            let (used, ev) = self.decoder.feed(bytes);
            match ev {
                Some(Event::Frame(f)) => {
                    let mut n = 0;
                    let session = &mut self.session;
                    let out = &mut self.out;
                    with_ctl(&mut |ctl| n = ctl.handle_frame(session, &f, out));
                    if let Some(reply) = self.out.get(..n).filter(|r| !r.is_empty()) {
                        send(reply);
                    }
                }
                Some(Event::Dropped(_)) => with_ctl(&mut |ctl| ctl.note_bad_frame()),
                None => {}
            }
            bytes = bytes.get(used..).unwrap_or(&[]);
        }
    }
}
