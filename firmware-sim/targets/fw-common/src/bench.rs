//! Kernel microbenchmarks: instructions of the core's arithmetic kernels in isolation (`predictor_core::math`),
//! run when the suite asks for them ([`crate::input::SUITE_FLAG_KERNELS`]).
//!
//! Trace lines: `Q <kernel> <calls> <units>` (cost, not compared) and `R <kernel> <f>` (the last result's bits,
//! compared).

use crate::Platform;
use crate::platform::Clock;
use crate::trace::Writer;
use core::hint::black_box;
use predictor_core::LstmState;
use predictor_core::lstm::{CellInput, lstm_step};
use predictor_core::math::{dot, exp, log_softmax, matvec, sigmoid, sigmoid_in_place, tanh, tanh_in_place};
use predictor_core::model::LstmWeights;

/// Deterministic inputs in [-2, 2): a small LCG.
fn fill(buf: &mut [f32], seed: u32) {
    let mut s = seed;
    for v in buf.iter_mut() {
        s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        *v = ((s >> 8) as f32 / (1u32 << 24) as f32) * 4.0 - 2.0;
    }
}

fn report<P: Platform>(w: &mut Writer<'_, P>, clock: Clock, name: &str, calls: u32, units: (u64, u64), result: f32) {
    w.text("Q ");
    w.text(name);
    w.dec(calls);
    w.dec(clock.instructions(units.0, units.1));
    w.end();
    w.text("R ");
    w.text(name);
    w.f32(result);
    w.end();
}

/// Weights of the LSTM-step benchmarks: 4H x 50 at H = 20.
const BENCH_WEIGHTS: usize = 80 * 50;

/// Runs every kernel benchmark and writes its lines. `scratch` (the weights buffer, before any model is loaded into
/// it) holds the benchmarks' weight matrices, so that they add nothing to the stack or the flash; the LSTM-step
/// benchmarks are skipped when it is shorter than `BENCH_WEIGHTS`.
pub fn run<P: Platform>(w: &mut Writer<'_, P>, clock: Clock, scratch: &mut [f32]) {
    let mut a = [0.0f32; 64];
    let mut b = [0.0f32; 64];
    fill(&mut a, 1);
    fill(&mut b, 2);
    for n in [8usize, 20, 32, 50, 64] {
        let (x, y) = (a.get(..n).unwrap_or(&[]), b.get(..n).unwrap_or(&[]));
        let t0 = w.platform().counter();
        let r = dot(black_box(x), black_box(y));
        let t1 = w.platform().counter();
        let name = match n {
            8 => "dot8",
            20 => "dot20",
            32 => "dot32",
            50 => "dot50",
            _ => "dot64",
        };
        report(w, clock, name, 1, (t0, t1), black_box(r));
    }
    type Kernel = fn(f32) -> f32;
    let kernels: [(&str, Kernel); 5] = [
        ("exp", exp),
        ("libm_expf", libm::expf),
        ("tanh", tanh),
        ("sigmoid", sigmoid),
        ("libm_logf", |x: f32| libm::logf(x.abs() + 0.5)),
    ];
    for (name, k) in kernels {
        let mut r = 0.0f32;
        let t0 = w.platform().counter();
        for &x in a.iter().take(32) {
            r = k(black_box(x));
            black_box(r);
        }
        let t1 = w.platform().counter();
        report(w, clock, name, 32, (t0, t1), r);
    }
    let mut z = [0.0f32; 11];
    fill(&mut z, 3);
    let t0 = w.platform().counter();
    let norm = log_softmax(black_box(&mut z));
    let t1 = w.platform().counter();
    report(w, clock, "log_softmax11", 1, (t0, t1), black_box(norm));

    // The parts of one LSTM step at the paper's sizes (H = 20, input 50): gate functions over slices, the two
    // products, and the whole step.
    let mut gates = [0.0f32; 80];
    fill(&mut gates, 4);
    let (g, u) = (&mut gates[..], &mut [0.0f32; 20][..]);
    let t0 = w.platform().counter();
    sigmoid_in_place(black_box(&mut *g));
    let t1 = w.platform().counter();
    report(w, clock, "sigmoid_in_place80", 80, (t0, t1), black_box(g.iter().sum()));
    u.copy_from_slice(g.get(..20).unwrap_or(&[0.0; 20]));
    let t0 = w.platform().counter();
    tanh_in_place(black_box(&mut *u));
    let t1 = w.platform().counter();
    report(w, clock, "tanh_in_place20", 20, (t0, t1), black_box(u.iter().sum()));
    let Some(wts) = scratch.get_mut(..BENCH_WEIGHTS) else {
        return;
    };
    fill(wts, 5);
    let wts = &*wts;
    for (name, cols) in [("matvec80x20", 20usize), ("matvec80x50", 50)] {
        let (m, x) = (wts.get(..80 * cols).unwrap_or(&[]), a.get(..cols).unwrap_or(&[]));
        let t0 = w.platform().counter();
        matvec(black_box(m), cols, black_box(x), &mut *g);
        let t1 = w.platform().counter();
        report(w, clock, name, 1, (t0, t1), black_box(g.iter().sum()));
    }
    let mut bias = [0.0f32; 80];
    fill(&mut bias, 7);
    let cell = LstmWeights { w_ih: wts, w_hh: wts.get(..80 * 20).unwrap_or(&[]), bias: &bias, input: 50, hidden: 20 };
    let mut state = LstmState::ZERO;
    fill(&mut state.h, 6);
    state.h.iter_mut().skip(20).for_each(|h| *h = 0.0);
    let x = a.get(..50).unwrap_or(&[]);
    let t0 = w.platform().counter();
    lstm_step(black_box(&cell), CellInput::Dense(black_box(x)), &mut state);
    let t1 = w.platform().counter();
    report(w, clock, "lstm_step50x20", 1, (t0, t1), black_box(state.h.iter().sum()));
    // One decoder step of the paper model (one-hot LSTM step, projection, log-softmax) and its LSTM step alone.
    let dims = predictor_core::Dims::paper_anticipation(32, 11);
    let Some(params) = scratch.get_mut(..dims.param_count()) else {
        return;
    };
    fill(params, 8);
    params.iter_mut().for_each(|p| *p *= 0.25);
    let Ok(model) = predictor_core::Model::new(dims, params) else {
        return;
    };
    let mut lp = [0.0f32; predictor_core::capacity::MAX_VOCAB];
    let t0 = w.platform().counter();
    predictor_core::host::decoder_step(black_box(&model), 3, &mut state, &mut lp);
    let t1 = w.platform().counter();
    report(w, clock, "decoder_step", 1, (t0, t1), black_box(lp.iter().sum()));
    let t0 = w.platform().counter();
    lstm_step(black_box(model.decoder()), CellInput::OneHot(4), &mut state);
    let t1 = w.platform().counter();
    report(w, clock, "lstm_step_onehot", 1, (t0, t1), black_box(state.h.iter().sum()));
    // The beam search's own bookkeeping: K = 11, N = 8 over a decoder that only copies fixed log-probabilities
    // (78 decodes, every beam live).
    struct Fixed([f32; predictor_core::capacity::MAX_VOCAB]);
    impl predictor_core::Decoder for Fixed {
        type State = u32;
        type Score = f32;
        type Shared = ();
        const SHARED: () = ();
        fn vocab(&self) -> usize {
            11
        }
        fn share(&self, _: &u32, _: &mut ()) {}
        fn end_action(&self) -> Option<u8> {
            None
        }
        fn decode(
            &self,
            _: &(),
            input: usize,
            from: Option<&u32>,
            state: &mut u32,
            lp: &mut [f32; predictor_core::capacity::MAX_VOCAB],
        ) -> Result<(), predictor_core::Error> {
            if let Some(parent) = from {
                *state = *parent;
            }
            *state = state.wrapping_mul(31).wrapping_add(input as u32);
            *lp = self.0;
            Ok(())
        }
    }
    let mut lps = [0.0f32; predictor_core::capacity::MAX_VOCAB];
    fill(&mut lps, 9);
    lps.iter_mut().for_each(|v| *v = -2.5 + *v * 0.5);
    let dec = Fixed(lps);
    let mut slots = [0u32; 11];
    let t0 = w.platform().counter();
    let p = predictor_core::beam::beam_search::<_, 11, 8>(black_box(&dec), &0, 11, 8, 11, &mut slots);
    let t1 = w.platform().counter();
    report(w, clock, "beam_bookkeeping_78", 78, (t0, t1), black_box(p.map_or(0.0, |p| p.mass)));
}
