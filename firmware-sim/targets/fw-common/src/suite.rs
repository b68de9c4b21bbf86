//! The suite loop: every scenario of a suite, each run by the loop of [`crate::path`] on its model's number system
//! ([`crate::float`] for f32, [`crate::fixed`] for int8 and int16), between the trace's opening and closing lines.

use crate::fixed::Fixed;
use crate::float::Float;
use crate::input::{Scenario, Suite};
use crate::path::run_scenario;
use crate::platform::Clock;
use crate::trace::Writer;
use crate::{CoopBuffers, FwAnticipator, FwTracker, Platform};

/// Exit status: every scenario ran (core errors are outputs and recorded, not failures).
pub const STATUS_OK: u8 = 0;
/// Exit status: the suite is malformed.
pub const STATUS_BAD_INPUT: u8 = 2;

/// Runs every scenario of `suite`, loading each model into `params` (at least the suite's largest weight count)
/// and each cooperation model into `coop`, and writes the trace to the platform. Returns the exit status.
pub fn run_suite<P: Platform>(suite: &[u8], params: &mut [f32], coop: CoopBuffers<'_>, p: &mut P) -> u8 {
    let mut coop = coop;
    let mut w = Writer::new(p);
    let a = w.platform().counter();
    let b = w.platform().counter();
    let clock = Clock { overhead: b.wrapping_sub(a) };
    w.start("O", u32::try_from(clock.overhead).unwrap_or(u32::MAX));
    w.end();
    w.start("M", core::mem::size_of::<FwAnticipator<'_>>() as u32);
    w.dec(core::mem::size_of::<FwTracker<'_>>() as u32);
    w.end();
    let status = match Suite::parse(suite) {
        Ok(s) => {
            w.start("U", u32::from(s.count));
            w.end();
            if s.flags & crate::input::SUITE_FLAG_KERNELS != 0 {
                crate::bench::run(&mut w, clock, params);
            }
            let mut status = STATUS_OK;
            for (idx, sc) in s.scenarios().enumerate() {
                match sc {
                    Ok(sc) if is_fixed(&sc) => {
                        run_scenario::<Fixed, P>(idx as u32, &sc, params, &mut coop, &mut w, clock)
                    }
                    Ok(sc) => run_scenario::<Float, P>(idx as u32, &sc, params, &mut coop, &mut w, clock),
                    Err(e) => {
                        w.start("F", e.code());
                        w.end();
                        status = STATUS_BAD_INPUT;
                        break;
                    }
                }
            }
            status
        }
        Err(e) => {
            w.start("F", e.code());
            w.end();
            STATUS_BAD_INPUT
        }
    };
    w.start("D", u32::from(status));
    w.end();
    w.flush();
    status
}

/// Whether the scenario's blob holds a fixed-point model (int8 or int16 weights), for [`crate::fixed`]'s loop.
fn is_fixed(sc: &Scenario<'_>) -> bool {
    predictor_core::read_header(sc.blob).is_ok_and(|h| h.scalar != predictor_core::ScalarKind::F32)
}
