//! protograsp's robot-side controller as a firmware image.
//!
//! The command layer arrives on USART2 (polled; register addresses of the STM32F401), goes
//! through the same [`firmware_sim::Port`] and [`firmware_sim::Controller`] as in the
//! simulator, and replies go back on the same UART. SysTick gives the 1 kHz time base. The arm
//! and hand are a stub [`Robot`] (the setpoints land in a mailbox where a real driver would
//! pick them up), which is enough to size the image and prove that the command path needs no
//! heap: the global allocator below is a link-time trap, so an allocation anywhere on a
//! reachable path makes the link fail.
#![no_std]
#![no_main]

use core::alloc::{GlobalAlloc, Layout};
use core::mem::MaybeUninit;
use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m_rt::{entry, exception};
use firmware_sim::{Config, Controller, Port, Robot};
use protograsp::wire::{HandMotion, HandState, Preshape, DOF};

/// Milliseconds since boot, counted by SysTick.
static MILLIS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    MILLIS.fetch_add(1, Ordering::Relaxed);
}

extern "C" {
    /// Deliberately undefined: referenced only if something allocates.
    fn __protograsp_firmware_must_not_allocate(size: usize) -> *mut u8;
}

struct NoHeap;

unsafe impl GlobalAlloc for NoHeap {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        __protograsp_firmware_must_not_allocate(layout.size())
    }
    unsafe fn dealloc(&self, _: *mut u8, layout: Layout) {
        __protograsp_firmware_must_not_allocate(layout.size());
    }
}

#[global_allocator]
static HEAP: NoHeap = NoHeap;

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    // A real image would drive the brakes here; the controller itself never panics on input.
    loop {
        core::hint::spin_loop();
    }
}

/// Polled USART2 of an STM32F401 (status at 0x4000_4400, data at 0x4000_4404).
mod uart {
    const SR: *const u32 = 0x4000_4400 as *const u32;
    const DR: *mut u32 = 0x4000_4404 as *mut u32;
    const RXNE: u32 = 1 << 5;
    const TXE: u32 = 1 << 7;

    /// Read the bytes waiting (at most `buf.len()`).
    pub fn read(buf: &mut [u8]) -> usize {
        let mut n = 0;
        while n < buf.len() {
            // SAFETY: fixed, aligned peripheral register addresses of the target part.
            let sr = unsafe { SR.read_volatile() };
            if sr & RXNE == 0 {
                break;
            }
            buf[n] = unsafe { DR.read_volatile() } as u8;
            n += 1;
        }
        n
    }

    /// Send `bytes`, waiting for the transmitter.
    pub fn write(bytes: &[u8]) {
        for &b in bytes {
            // SAFETY: as above.
            while unsafe { SR.read_volatile() } & TXE == 0 {}
            unsafe { DR.write_volatile(u32::from(b)) };
        }
    }
}

/// Where a real arm driver (e.g. a FRI-style real-time link) would pick up the setpoints.
static mut SETPOINT_MAILBOX: [f64; DOF] = [0.0; DOF];

/// Stub hardware: perfect tracking, an instant hand.
struct StubRobot {
    q: [f64; DOF],
    hand: HandState,
}

impl Robot for StubRobot {
    fn read_joints(&mut self) -> [f64; DOF] {
        self.q
    }
    fn set_joint_targets(&mut self, q: &[f64; DOF]) {
        self.q = *q;
        // SAFETY: single-threaded main loop; the volatile write keeps the setpoint observable.
        unsafe { core::ptr::addr_of_mut!(SETPOINT_MAILBOX).write_volatile(*q) };
    }
    fn set_preshape(&mut self, preshape: Preshape, _opening: f64) {
        // The stub's instant hand has no finger opening to set.
        self.hand.preshape = preshape;
    }
    fn close_hand(&mut self, force: f64) {
        self.hand.closure = 1.0;
        self.hand.force = force;
    }
    fn open_hand(&mut self) {
        self.hand.closure = 0.0;
        self.hand.force = 0.0;
    }
    fn stop_hand(&mut self) {}
    fn hand(&mut self) -> HandState {
        self.hand
    }
}

/// The controller and the UART's link state.
static mut STATE: MaybeUninit<(Controller<StubRobot>, Port)> = MaybeUninit::uninit();

#[entry]
fn main() -> ! {
    // SysTick at 1 kHz from the 16 MHz internal oscillator.
    const SYST_CSR: *mut u32 = 0xE000_E010 as *mut u32;
    const SYST_RVR: *mut u32 = 0xE000_E014 as *mut u32;
    const SYST_CVR: *mut u32 = 0xE000_E018 as *mut u32;
    // SAFETY: the architecturally defined SysTick registers.
    unsafe {
        SYST_RVR.write_volatile(16_000 - 1);
        SYST_CVR.write_volatile(0);
        SYST_CSR.write_volatile(0b111);
    }
    let robot = StubRobot {
        q: [0.0, 0.6, 0.0, -1.4, 0.0, 1.1, 0.0],
        hand: HandState {
            preshape: Preshape::Parallel,
            closure: 0.0,
            force: 0.0,
            motion: HandMotion::Still,
        },
    };
    // The controller and the link state live in a static (not on the stack), so the image's
    // .bss shows the RAM they take.
    // SAFETY: written once here, before any use; `main` never returns and nothing else
    // touches it.
    let (ctl, port) = unsafe {
        (*core::ptr::addr_of_mut!(STATE))
            .write((Controller::new(robot, Config::default()), Port::new()))
    };
    let mut rx = [0u8; 64];
    let mut ms_hi = 0u64;
    let mut last = 0u32;
    loop {
        let ms = MILLIS.load(Ordering::Relaxed);
        if ms < last {
            ms_hi += 1 << 32;
        }
        last = ms;
        ctl.tick((ms_hi + u64::from(ms)) * 1000);
        let n = uart::read(&mut rx);
        port.receive(ctl, &rx[..n], uart::write);
    }
}
