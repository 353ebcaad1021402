//! protograsp's robot-side controller as a firmware image.
//!
//! The command layer arrives on USART2 (polled; the STM32F401's registers, which QEMU's
//! `netduinoplus2`, an STM32F405, has at the same address), goes through the same
//! [`firmware_sim::Port`] and [`firmware_sim::Controller`] as in the simulator, and replies go
//! back on the same UART. TIM2, free-running at 1 MHz, is the clock the controller's 1 kHz
//! cycle and watchdog run on.
//!
//! The arm and hand are [`firmware_sim::sim::SimRobot`] without a physics judge: a heap-free
//! kinematic model (joints move toward their setpoints at most at the URDF velocity, the
//! controller having already rate-limited them to the commanded velocity; the knuckle and
//! fingers move at fixed speeds; lift targets from the arm's forward kinematics). It is one
//! implementation of the [`firmware_sim::Robot`] trait; a real driver (the arm's real-time
//! link, the hand's bus) implements the same trait and replaces it in [`main`], nothing else.
//!
//! The global allocator below is a link-time trap: an allocation anywhere on a reachable path
//! makes the link fail, which proves the command path and the model need no heap.
//!
//! Clocks differ by board (cargo features, see `Cargo.toml`): [`board`] names the timer and
//! APB1 clocks that TIM2's prescaler and the baud-rate divisor are computed from.
//!
//! Why TIM2 and not SysTick interrupts counting milliseconds: under QEMU the SysTick interrupt
//! is serviced late when the host is loaded (the guest polls the UART, and the emulator's
//! timers wait for the device lock), so a tick count ran at 0.38 of wall time on a loaded
//! 2-core machine; QEMU computes TIM2's counter from its virtual clock at every read, and on
//! hardware a free-running counter cannot lose ticks either.
#![no_std]
#![no_main]

use core::alloc::{GlobalAlloc, Layout};
use core::mem::MaybeUninit;
use cortex_m_rt::entry;
use firmware_sim::sim::SimRobot;
use firmware_sim::{Config, Controller, Port};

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

/// The clocks of the board the image is built for.
mod board {
    /// STM32F401 out of reset: the 16 MHz internal oscillator (HSI) drives the core, APB1
    /// and APB1's timers (no PLL, all prescalers 1).
    #[cfg(not(feature = "board-netduinoplus2"))]
    pub const TIMER_HZ: u32 = 16_000_000;
    /// Core clock (SysTick's, which only wakes the idle loop), Hz.
    #[cfg(not(feature = "board-netduinoplus2"))]
    pub const CORE_HZ: u32 = 16_000_000;
    /// APB1 clock (USART2's kernel clock), Hz.
    #[cfg(not(feature = "board-netduinoplus2"))]
    pub const APB1_HZ: u32 = 16_000_000;

    /// QEMU's `netduinoplus2` (STM32F405): the emulator counts its general-purpose timers at
    /// a fixed 1 GHz of virtual time, whatever RCC says (RCC is not emulated); measured
    /// against wall clock in firmware-sim/BENCHMARKS-wire.md.
    #[cfg(feature = "board-netduinoplus2")]
    pub const TIMER_HZ: u32 = 1_000_000_000;
    /// The core clock QEMU gives the machine (168 MHz), Hz.
    #[cfg(feature = "board-netduinoplus2")]
    pub const CORE_HZ: u32 = 168_000_000;
    /// APB1 at HCLK / 4, as on a real 168 MHz F405 (QEMU ignores the baud rate).
    #[cfg(feature = "board-netduinoplus2")]
    pub const APB1_HZ: u32 = 42_000_000;

    /// Serial line speed, baud.
    pub const BAUD: u32 = 115_200;
}

/// TIM2 as a free-running 32-bit microsecond counter.
mod clock {
    const RCC_APB1ENR: *mut u32 = 0x4002_3840 as *mut u32;
    const CR1: *mut u32 = 0x4000_0000 as *mut u32;
    const EGR: *mut u32 = 0x4000_0014 as *mut u32;
    const CNT: *const u32 = 0x4000_0024 as *const u32;
    const PSC: *mut u32 = 0x4000_0028 as *mut u32;
    const ARR: *mut u32 = 0x4000_002C as *mut u32;

    /// Clock TIM2, count at 1 MHz up to 2^32 - 1 and wrap.
    pub fn init() {
        // SAFETY: fixed, aligned peripheral register addresses of the target part, written
        // once at boot.
        unsafe {
            RCC_APB1ENR.write_volatile(RCC_APB1ENR.read_volatile() | 1); // TIM2EN
            PSC.write_volatile(super::board::TIMER_HZ / 1_000_000 - 1);
            ARR.write_volatile(u32::MAX);
            EGR.write_volatile(1); // UG: load the prescaler now, counter to 0
            CR1.write_volatile(1); // CEN
        }
    }

    /// Microseconds, modulo 2^32.
    pub fn now_us() -> u32 {
        // SAFETY: as above.
        unsafe { CNT.read_volatile() }
    }
}

/// Polled USART2 of an STM32F401 (status at 0x4000_4400, data at 0x4000_4404), on PA2 (TX)
/// and PA3 (RX).
mod uart {
    const RCC_AHB1ENR: *mut u32 = 0x4002_3830 as *mut u32;
    const RCC_APB1ENR: *mut u32 = 0x4002_3840 as *mut u32;
    const GPIOA_MODER: *mut u32 = 0x4002_0000 as *mut u32;
    const GPIOA_AFRL: *mut u32 = 0x4002_0020 as *mut u32;
    const SR: *const u32 = 0x4000_4400 as *const u32;
    const DR: *mut u32 = 0x4000_4404 as *mut u32;
    const BRR: *mut u32 = 0x4000_4408 as *mut u32;
    const CR1: *mut u32 = 0x4000_440C as *mut u32;
    const RXNE: u32 = 1 << 5;
    const TXE: u32 = 1 << 7;
    const CR1_UE: u32 = 1 << 13;
    const CR1_TE: u32 = 1 << 3;
    const CR1_RE: u32 = 1 << 2;
    const CR1_RXNEIE: u32 = 1 << 5;

    /// Clock the USART and its pins, route PA2/PA3 to it (alternate function 7), set 8N1 at
    /// [`super::board::BAUD`] and enable the transmitter and receiver.
    pub fn init() {
        // SAFETY: fixed, aligned peripheral register addresses of the target part, written
        // once at boot before anything else uses them (QEMU ignores RCC and GPIO writes).
        unsafe {
            RCC_AHB1ENR.write_volatile(RCC_AHB1ENR.read_volatile() | 1); // GPIOAEN
            RCC_APB1ENR.write_volatile(RCC_APB1ENR.read_volatile() | 1 << 17); // USART2EN
            let moder = GPIOA_MODER.read_volatile() & !(0b1111 << 4);
            GPIOA_MODER.write_volatile(moder | 0b1010 << 4);
            let afrl = GPIOA_AFRL.read_volatile() & !(0xFF << 8);
            GPIOA_AFRL.write_volatile(afrl | 0x77 << 8);
            // Oversampling by 16: BRR holds APB1 / baud as mantissa.fraction (4 fraction
            // bits), i.e. the divisor rounded to the nearest integer.
            let brr = (super::board::APB1_HZ + super::board::BAUD / 2) / super::board::BAUD;
            BRR.write_volatile(brr);
            // RXNEIE: a received byte pends USART2's interrupt, which wakes [`super::idle`]
            // (interrupts stay masked; nothing is handled in interrupt context).
            CR1.write_volatile(CR1_UE | CR1_TE | CR1_RE | CR1_RXNEIE);
        }
    }

    /// Whether a received byte waits.
    pub fn rx_ready() -> bool {
        // SAFETY: as above.
        unsafe { SR.read_volatile() & RXNE != 0 }
    }

    /// Read the bytes waiting (at most `buf.len()`).
    pub fn read(buf: &mut [u8]) -> usize {
        let mut n = 0;
        while n < buf.len() {
            // SAFETY: as above; reading SR then DR also clears an overrun.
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

/// Sleep (WFI) until a byte arrives or the next millisecond's SysTick: a polling loop would
/// keep the core busy, and under QEMU would take the host CPU from the emulator's I/O thread
/// that feeds the UART. Interrupts are masked (PRIMASK), so a pending USART2 interrupt or
/// SysTick only wakes the core; both are un-pended here before sleeping.
fn idle() {
    const NVIC_ICPR1: *mut u32 = 0xE000_E284 as *mut u32;
    const SCB_ICSR: *mut u32 = 0xE000_ED04 as *mut u32;
    const PENDSTCLR: u32 = 1 << 25;
    // SAFETY: architecturally defined NVIC / SCB registers; WFI has no memory effects.
    unsafe {
        NVIC_ICPR1.write_volatile(1 << (USART2_IRQ - 32));
        SCB_ICSR.write_volatile(PENDSTCLR);
        // A byte that arrived before the un-pend would not wake us: look first.
        if !uart::rx_ready() {
            core::arch::asm!("wfi", options(nomem, nostack, preserves_flags));
        }
    }
}

/// USART2's interrupt number on the STM32F401 / F405.
const USART2_IRQ: u32 = 38;

/// Mask interrupts, let USART2's and SysTick's pend (to wake [`idle`]), SysTick every 1 ms.
fn init_wakeups() {
    const NVIC_ISER1: *mut u32 = 0xE000_E104 as *mut u32;
    const SYST_CSR: *mut u32 = 0xE000_E010 as *mut u32;
    const SYST_RVR: *mut u32 = 0xE000_E014 as *mut u32;
    const SYST_CVR: *mut u32 = 0xE000_E018 as *mut u32;
    // SAFETY: architecturally defined registers; PRIMASK keeps every handler from running.
    unsafe {
        core::arch::asm!("cpsid i", options(nomem, nostack, preserves_flags));
        NVIC_ISER1.write_volatile(1 << (USART2_IRQ - 32));
        SYST_RVR.write_volatile(board::CORE_HZ / 1000 - 1);
        SYST_CVR.write_volatile(0);
        SYST_CSR.write_volatile(0b111); // enable, pend on wrap, processor clock
    }
}

/// The arm's joints at boot: elbow bent, flange pointing down.
use protograsp::kinematics::HOME;

/// The robot behind the controller: here the kinematic model; a hardware image puts its
/// driver type here.
type Hardware = SimRobot;

/// The controller and the UART's link state.
static mut STATE: MaybeUninit<(Controller<Hardware>, Port)> = MaybeUninit::uninit();

#[entry]
fn main() -> ! {
    clock::init();
    init_wakeups();
    uart::init();
    let robot: Hardware = SimRobot::new(HOME);
    // The controller and the link state live in a static (not on the stack), so the image's
    // .bss shows the RAM they take.
    // SAFETY: written once here, before any use; `main` never returns and nothing else
    // touches it.
    let (ctl, port) = unsafe {
        (*core::ptr::addr_of_mut!(STATE))
            .write((Controller::new(robot, Config::default()), Port::new()))
    };
    let mut rx = [0u8; 64];
    // Widen the 32-bit counter (it wraps every 71.6 minutes; the loop runs far more often).
    let mut us_hi = 0u64;
    let mut last = clock::now_us();
    loop {
        let us = clock::now_us();
        if us < last {
            us_hi += 1 << 32;
        }
        last = us;
        ctl.tick(us_hi + u64::from(us));
        let n = uart::read(&mut rx);
        port.receive(ctl, &rx[..n], uart::write);
        if n == 0 {
            idle();
        }
    }
}
