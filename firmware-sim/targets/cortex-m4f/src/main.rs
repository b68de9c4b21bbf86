//! The Cortex-M4F image: runs the suite built in (see `build.rs`) through `fw_common::run_suite` and streams the
//! trace over semihosting. Instructions are counted with the CMSDK APB timer0 under QEMU `-icount shift=10`.
#![no_std]
#![no_main]

use core::ptr::{addr_of, addr_of_mut};
use cortex_m_rt::entry;
use fw_common::{COUNTER_UNITS_PER_INSTRUCTION, Platform};
use semihosting::io::Write;

include!(concat!(env!("OUT_DIR"), "/suite.rs"));

/// The weight buffer `predictor_core::load` fills for each scenario.
static mut PARAMS: [f32; PARAM_CAP] = [0.0; PARAM_CAP];
/// The transition table `predictor_core::planner::load_coop` fills for each scenario.
static mut COOP_NEXT: [u8; COOP_CAP] = [0; COOP_CAP];
/// The reward table.
static mut COOP_REWARD: [f32; COOP_CAP] = [0.0; COOP_CAP];
/// The reward table in Q16 (fixed-point scenarios).
static mut COOP_REWARD_Q16: [i32; COOP_CAP] = [0; COOP_CAP];

/// CMSDK APB timer0 of the MPS2 boards: a 32-bit down-counter at 25 MHz.
const TIMER0: usize = 0x4000_0000;
const TIMER_CTRL: *mut u32 = TIMER0 as *mut u32;
const TIMER_VALUE: *mut u32 = (TIMER0 + 4) as *mut u32;
const TIMER_RELOAD: *mut u32 = (TIMER0 + 8) as *mut u32;
/// With `-icount shift=10` one instruction takes 1024 ns of virtual time and a timer tick is 40 ns:
/// instructions = ticks * 40 / 1024, so ticks * 40 is the count in units of 1/1024 instruction.
const NS_PER_TICK: u64 = 40;
const _: () = assert!(COUNTER_UNITS_PER_INSTRUCTION == 1024);

/// Paint pattern for the stack measurements.
const PAINT: u32 = 0xCCCC_CCCC;
/// Bytes painted below the stack pointer ahead of each tick's core calls.
const TICK_PAINT_BYTES: usize = 16 * 1024;

unsafe extern "C" {
    static mut __ebss: u32;
}

struct M4 {
    out: Option<semihosting::io::Stdout>,
    last: u32,
    total: u64,
    painted_top: usize,
    painted_bottom: usize,
}

#[inline(always)]
fn sp() -> usize {
    cortex_m::register::msp::read() as usize
}

/// Paints `[bottom, top)` (word-aligned).
#[inline(never)]
fn paint(bottom: usize, top: usize) {
    let mut a = bottom & !3;
    while a + 4 <= top {
        // SAFETY: the range is free stack below the stack pointer (or between .bss and it); nothing lives there.
        unsafe { core::ptr::write_volatile(a as *mut u32, PAINT) };
        a += 4;
    }
}

/// Bytes of `[bottom, top)` overwritten since painting: from the lowest changed word up to `top`.
#[inline(never)]
fn used(bottom: usize, top: usize) -> usize {
    let mut a = bottom & !3;
    while a + 4 <= top {
        // SAFETY: reads of RAM inside the stack region.
        if unsafe { core::ptr::read_volatile(a as *const u32) } != PAINT {
            return top - a;
        }
        a += 4;
    }
    0
}

impl Platform for M4 {
    fn write(&mut self, bytes: &[u8]) {
        if let Some(out) = self.out.as_mut() {
            let _ = out.write_all(bytes);
        }
    }

    fn counter(&mut self) -> u64 {
        // SAFETY: timer0's VALUE register, read-only here.
        let now = unsafe { core::ptr::read_volatile(TIMER_VALUE) };
        self.total += u64::from(self.last.wrapping_sub(now));
        self.last = now;
        self.total * NS_PER_TICK
    }

    #[inline(never)]
    fn paint_stack(&mut self) {
        let top = sp();
        self.painted_top = top;
        self.painted_bottom = top - TICK_PAINT_BYTES;
        paint(self.painted_bottom, top);
    }

    #[inline(never)]
    fn stack_used(&mut self) -> u32 {
        used(self.painted_bottom, self.painted_top) as u32
    }
}

#[entry]
fn main() -> ! {
    // SAFETY: timer0 registers; nothing else uses the timer.
    unsafe {
        core::ptr::write_volatile(TIMER_CTRL, 0);
        core::ptr::write_volatile(TIMER_RELOAD, u32::MAX);
        core::ptr::write_volatile(TIMER_VALUE, u32::MAX);
        core::ptr::write_volatile(TIMER_CTRL, 1);
    }
    // The whole free stack, from the end of .bss up to here, for the run's peak.
    let (bottom, top) = (addr_of!(__ebss) as usize, sp() - 64);
    paint(bottom, top);
    let mut m4 =
        M4 { out: semihosting::io::stdout().ok(), last: u32::MAX, total: 0, painted_top: 0, painted_bottom: 0 };
    // SAFETY: the only reference to PARAMS, taken once.
    let params: &'static mut [f32] = unsafe { &mut *addr_of_mut!(PARAMS) };
    // SAFETY: the only references to the cooperation tables, taken once.
    let coop = unsafe {
        fw_common::CoopBuffers {
            next: &mut *addr_of_mut!(COOP_NEXT),
            reward: &mut *addr_of_mut!(COOP_REWARD),
            reward_q16: &mut *addr_of_mut!(COOP_REWARD_Q16),
        }
    };
    let status = fw_common::run_suite(SUITE, params, coop, &mut m4);
    let peak = used(bottom, top) + 64;
    let mut w = fw_common::trace::Writer::new(&mut m4);
    w.start("T", peak as u32);
    w.end();
    w.flush();
    semihosting::process::exit(i32::from(status))
}

/// Reports the panic's location (no formatting machinery: it would double the harness's code) and exits with 101.
#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    if let Ok(mut err) = semihosting::io::stderr() {
        let _ = err.write_all(b"firmware panic at ");
        if let Some(l) = info.location() {
            let _ = err.write_all(l.file().as_bytes());
            let mut line = [0u8; 10];
            let mut n = l.line();
            let mut k = line.len();
            loop {
                k -= 1;
                line[k] = b'0' + (n % 10) as u8;
                n /= 10;
                if n == 0 || k == 0 {
                    break;
                }
            }
            let _ = err.write_all(b":");
            let _ = err.write_all(&line[k..]);
        }
        let _ = err.write_all(b"\n");
    }
    semihosting::process::exit(101)
}
