//! One LSTM step, the primitive every model is built from.
//!
//! Order of operations (the crate's contract, the same on every target): for each gate row `r` in 0..4H,
//! `z[r] = (dot(w_hh[r], h) + x_r) + bias[r]` (bit for bit `(x_r + dot(w_hh[r], h)) + bias[r]`: IEEE addition
//! commutes), where `x_r = dot(w_ih[r], x)` for a dense input (both products through `math::matvec`, which keeps
//! `dot`'s order) and `x_r = w_ih[r][k]` for the one-hot input `k` (a column gather: no multiplication by one).
//! Then for each unit j: `i = σ(z_i)`, `f = σ(z_f)`, `g = tanh(z_g)`, `o = σ(z_o)`, `c' = (f * c) + (i * g)`,
//! `h' = o * tanh(c')`, all with the old `h` and `c` (the state is updated after every gate is computed).

use crate::capacity::MAX_HIDDEN;
use crate::math::{all_finite, matvec, matvec_add, tanh_in_place};
use crate::model::LstmWeights;

/// The hidden and cell state of one LSTM, sized by [`MAX_HIDDEN`]; only the first H entries are used and the rest
/// stay zero.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LstmState {
    /// Hidden state h.
    pub h: [f32; MAX_HIDDEN],
    /// Cell state c.
    pub c: [f32; MAX_HIDDEN],
}

impl LstmState {
    /// The zero state.
    pub const ZERO: LstmState = LstmState { h: [0.0; MAX_HIDDEN], c: [0.0; MAX_HIDDEN] };
}

impl Default for LstmState {
    fn default() -> Self {
        LstmState::ZERO
    }
}

/// The input of one step.
#[derive(Clone, Copy, Debug)]
pub enum CellInput<'x> {
    /// A dense vector of the cell's input width.
    Dense(&'x [f32]),
    /// A one-hot vector with a one at this index (read as a column of `w_ih`).
    OneHot(usize),
}

/// Advances `state` by one step of the cell `w`. Inputs are not checked here: callers pass inputs of the cell's width
/// (a shorter dense input reads as zero-padded, an out-of-range one-hot index as all zeros).
///
/// Returns false, leaving `state` as it was, when a gate is not finite (a product overflowed: NaN). Otherwise the new
/// state is finite whenever the old one is (`|c'| <= |c| + 1`, `|h'| <= 1`), so a caller that keeps its state finite
/// needs neither a copy to roll back to nor a check of the new state.
#[inline]
pub fn lstm_step(w: &LstmWeights<'_>, input: CellInput<'_>, state: &mut LstmState) -> bool {
    // Resolved where the input kind is known (the encoders' dense steps do not carry the one-hot code).
    match input {
        CellInput::Dense(x) => step_dense(w, x, state),
        CellInput::OneHot(k) => step_onehot(w, k, state),
    }
}

/// [`lstm_step`] for a dense input.
fn step_dense(w: &LstmWeights<'_>, x: &[f32], state: &mut LstmState) -> bool {
    let h = w.hidden;
    let mut z = [0.0f32; 4 * MAX_HIDDEN];
    let zs = z.get_mut(..4 * h).unwrap_or(&mut []);
    let hs = state.h.get(..h).unwrap_or(&state.h);
    if !crate::math::lstm_gates_kernel(w.w_hh, hs, w.w_ih, w.input, x, w.bias, zs) {
        // The recurrent product first, then the input product added onto it, then the bias: IEEE addition is
        // commutative, so this is bit for bit `(x_r + dot(w_hh[r], h)) + bias[r]`, and needs one gate buffer.
        matvec(w.w_hh, h, &state.h, zs);
        matvec_add(w.w_ih, w.input, x, zs);
        for (zr, b) in zs.iter_mut().zip(w.bias) {
            *zr += b;
        }
    }
    cell(zs, state, true)
}

/// [`lstm_step`] for a one-hot input: the recurrent product with the bias, then the column onto it in the gate buffer
/// (the rows' operations of [`step_shared`], which the decoder uses). Not on the decoder's path: the second buffer
/// adds nothing to a prediction's stack.
#[inline(never)]
fn step_onehot(w: &LstmWeights<'_>, k: usize, state: &mut LstmState) -> bool {
    let (mut r, mut z) = ([0.0f32; 4 * MAX_HIDDEN], [0.0f32; 4 * MAX_HIDDEN]);
    recurrent(w, &state.h, &mut r);
    let zs = z.get_mut(..4 * w.hidden).unwrap_or(&mut []);
    pre_activations(w, k, 0, &r, zs);
    cell(zs, state, true)
}

/// The recurrent product of the cell `w` for the hidden state `h`, with the bias: `r[row] = dot(w_hh[row], h) +
/// bias[row]` for the 4H gate rows. Every one-hot step from one state shares it, so beam search computes it once per
/// hypothesis and reuses it for each of its children ([`step_shared`]), whose gates are then `r[row] +
/// w_ih[row][k]`: one addition per gate of a child, the bias's added once per parent. On ARM hard-float targets one
/// assembly kernel (twenty columns, `h` in registers).
pub(crate) fn recurrent(w: &LstmWeights<'_>, h: &[f32; MAX_HIDDEN], r: &mut [f32; 4 * MAX_HIDDEN]) {
    let n = w.hidden;
    let (h, r) = (h.get(..n).unwrap_or(h), r.get_mut(..4 * n).unwrap_or(&mut []));
    if crate::math::recurrent_kernel(w.w_hh, h, w.bias, r) {
        return;
    }
    matvec(w.w_hh, n, h, r);
    for (v, b) in r.iter_mut().zip(w.bias) {
        *v += b;
    }
}

/// The one-hot step with input `k` from `state`, given `r`, the [`recurrent`] product of `state.h`: bit for bit
/// [`lstm_step`] with `CellInput::OneHot(k)` (the gates are `r[row] + w_ih[row][k]`, the bias in `r`), without the
/// gates' check (a non-finite gate makes the state NaN, which the decoder's callers find in the log-probabilities). On ARM hard-float targets one assembly function does the whole step unit by unit,
/// without a gate buffer; elsewhere the gates go through a copy of `r`.
///
/// `from`: the state `r` was computed from, when it is not `state` itself; the step then reads its cell and writes
/// the H units of `state`'s `h` and `c` (whose contents before do not matter). On ARM hard-float targets the kernel reads the parent's cell
/// where it is, so a hypothesis's children need no copy of its state; elsewhere the cell is copied first.
pub(crate) fn step_shared(
    w: &LstmWeights<'_>,
    r: &[f32; 4 * MAX_HIDDEN],
    k: usize,
    from: Option<&LstmState>,
    state: &mut LstmState,
) {
    let n = w.hidden.min(MAX_HIDDEN);
    #[cfg(not(all(target_arch = "arm", target_abi = "eabihf")))]
    if let Some(parent) = from {
        state.c = parent.c;
    }
    let c_in = from.map(|p| p.c.get(..n).unwrap_or(&[]));
    let (h, c) = (state.h.get_mut(..n).unwrap_or(&mut []), state.c.get_mut(..n).unwrap_or(&mut []));
    let done = crate::math::lstm_child_kernel(r.get(..4 * n).unwrap_or(r), w.w_ih, w.input, k, c_in, h, c);
    // The kernel's lengths hold for every model (validated at construction); a state it cannot advance is made
    // NaN, which the decoder's callers report.
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    if !done {
        state.h.iter_mut().for_each(|v| *v = f32::NAN);
    }
    #[cfg(target_arch = "x86_64")]
    if !done {
        // x86-64: through a gate buffer, so that the gate functions run over whole blocks in vector registers.
        let mut z = [0.0f32; 4 * MAX_HIDDEN];
        let zs = z.get_mut(..4 * n).unwrap_or(&mut []);
        pre_activations(w, k, 0, r, zs);
        cell(zs, state, false);
    }
    #[cfg(not(any(target_arch = "x86_64", all(target_arch = "arm", target_abi = "eabihf"))))]
    if !done {
        step_shared_portable(w, r, k, state);
    }
}

/// [`step_shared`] on targets without the kernel: gate block by gate block, in the state itself (its `h` is spent
/// once `r` is computed) and one block of scratch `t`, with no 4H gate buffer: `t = f`, `c = c * t`, `t = i`,
/// `h = g`, `c = c + (t * h)` (that is `(f * c) + (i * g)`), `t = o`, `h = tanh(c)`, `h = h * t`. Out of line,
/// so that its scratch is not in the frame of the decoder step that also calls the projection (RV32's peak stack
/// 2 128 -> 1 928 bytes).
#[cfg(any(test, not(any(target_arch = "x86_64", all(target_arch = "arm", target_abi = "eabihf")))))]
#[inline(never)]
fn step_shared_portable(w: &LstmWeights<'_>, r: &[f32; 4 * MAX_HIDDEN], k: usize, state: &mut LstmState) {
    let n = w.hidden.min(MAX_HIDDEN);
    let mut t = [0.0f32; MAX_HIDDEN];
    let t = t.get_mut(..n).unwrap_or(&mut []);
    let (h, c) = (state.h.get_mut(..n).unwrap_or(&mut []), state.c.get_mut(..n).unwrap_or(&mut []));
    for gate in [1, 0, 2, 3] {
        // Rows of the gate (0 i, 1 f, 2 g, 3 o) with input k: r + column (the bias is in r).
        let out = if gate == 2 { &mut *h } else { &mut *t };
        pre_activations(w, k, gate * n, r.get(gate * n..).unwrap_or(&[]), out);
        if gate == 2 {
            tanh_in_place(out)
        } else {
            crate::math::sigmoid_in_place(out)
        }
        match gate {
            1 => c.iter_mut().zip(t.iter()).for_each(|(cj, &f)| *cj *= f),
            2 => c.iter_mut().zip(t.iter().zip(h.iter())).for_each(|(cj, (&i, &g))| *cj += i * g),
            3 => {
                h.iter_mut().zip(c.iter()).for_each(|(hj, &cj)| *hj = cj);
                tanh_in_place(h);
                h.iter_mut().zip(t.iter()).for_each(|(hj, &o)| *hj *= o);
            }
            _ => {}
        }
    }
}

/// `out[i] = r[i] + w_ih[first + i][k]`: the one-hot input's column gathered onto the recurrent product with the
/// bias, `r`, of the gate rows from `first` on ([`recurrent`]; an index beyond the input width reads as a zero
/// column). The portable form of every one-hot pre-activation (the M4F's child kernel does the same operations).
#[inline(always)]
fn pre_activations(w: &LstmWeights<'_>, k: usize, first: usize, r: &[f32], out: &mut [f32]) {
    let cols = w.input.max(1);
    let column = w.w_ih.get(first * cols..).unwrap_or(&[]).chunks_exact(cols);
    for ((o, &rr), row) in out.iter_mut().zip(r).zip(column) {
        *o = rr + row.get(k).copied().unwrap_or(0.0);
    }
}

/// The gate functions over the pre-activations `zs` (4H), then the state update; with `check`, false and `state`
/// untouched when a gate is not finite.
pub(crate) fn cell(zs: &mut [f32], state: &mut LstmState, check: bool) -> bool {
    let h = zs.len() / 4;
    // The gate functions in place (i, f: sigmoid; g: tanh; o: sigmoid), which a vector unit runs several units at a
    // time (element by element the same operations, so the same bits on every target).
    crate::math::gates_in_place(zs, h);
    if check && !all_finite(zs) {
        return false;
    }
    cell_update(zs, state);
    true
}

/// The state update from the gates `zs` (4H, after their functions): `c' = (f * c) + (i * g)`, `h' = o * tanh(c')`
/// (the g block is spent on tanh(c')).
#[inline(always)]
pub(crate) fn cell_update(zs: &mut [f32], state: &mut LstmState) {
    let h = zs.len() / 4;
    let (if_, rest) = zs.split_at_mut((2 * h).min(zs.len()));
    let (g_, o_) = rest.split_at_mut(h.min(rest.len()));
    let (gi, gf) = if_.split_at(h.min(if_.len()));
    let c = state.c.get_mut(..h).unwrap_or(&mut []);
    for (((cj, &i), &f), &g) in c.iter_mut().zip(gi).zip(gf).zip(g_.iter()) {
        *cj = (f * *cj) + (i * g);
    }
    // tanh(c') into the g block, which is spent (on x86-64 into a buffer of whole vectors of eight, the lanes after
    // c' computed and not used), then h' = o * tanh(c').
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    let mut buf = [0.0f32; MAX_HIDDEN];
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    let g_ = buf.get_mut(..h.next_multiple_of(8)).unwrap_or(g_);
    for (t, &cj) in g_.iter_mut().zip(c.iter()) {
        *t = cj;
    }
    tanh_in_place(g_);
    for ((hj, &t), &o) in state.h.iter_mut().zip(g_.iter()).zip(o_.iter()) {
        *hj = o * t;
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;

    /// H = 1, input 1: every gate is a scalar, so the step can be derived by hand.
    #[test]
    fn one_unit_step_by_hand() {
        // Rows i, f, g, o.
        let w_ih = [0.5f32, -0.5, 1.0, 0.25];
        let w_hh = [0.1f32, 0.2, -0.3, 0.4];
        let bias = [0.0f32, 1.0, 0.0, -1.0];
        let w = LstmWeights { w_ih: &w_ih, w_hh: &w_hh, bias: &bias, input: 1, hidden: 1 };
        let mut s = LstmState::ZERO;
        s.h[0] = 0.5;
        s.c[0] = -0.2;
        assert!(lstm_step(&w, CellInput::Dense(&[2.0]), &mut s));
        let sig = |x: f64| 1.0 / (1.0 + (-x).exp());
        let zi = 0.5 * 2.0 + 0.1 * 0.5;
        let zf = -0.5 * 2.0 + 0.2 * 0.5 + 1.0;
        let zg = 1.0 * 2.0 - 0.3 * 0.5;
        let zo = 0.25 * 2.0 + 0.4 * 0.5 - 1.0;
        let c = sig(zf) * -0.2 + sig(zi) * f64::tanh(zg);
        let h = sig(zo) * c.tanh();
        assert!((s.c[0] as f64 - c).abs() < 1e-6, "{} vs {c}", s.c[0]);
        assert!((s.h[0] as f64 - h).abs() < 1e-6, "{} vs {h}", s.h[0]);
        assert_eq!(s.h[1..], [0.0; MAX_HIDDEN - 1]);
    }

    #[test]
    fn one_hot_equals_dense_one_hot() {
        let h = 2;
        let input = 3;
        let w_ih: [f32; 24] = core::array::from_fn(|k| (k as f32 * 0.37).sin());
        let w_hh: [f32; 16] = core::array::from_fn(|k| (k as f32 * 0.11).cos() * 0.5);
        let bias: [f32; 8] = core::array::from_fn(|k| k as f32 * 0.01 - 0.04);
        let w = LstmWeights { w_ih: &w_ih, w_hh: &w_hh, bias: &bias, input, hidden: h };
        let mut a = LstmState::ZERO;
        a.h[0] = 0.3;
        a.c[1] = -0.7;
        let mut b = a;
        assert!(lstm_step(&w, CellInput::OneHot(1), &mut a));
        assert!(lstm_step(&w, CellInput::Dense(&[0.0, 1.0, 0.0]), &mut b));
        // The one-hot gates are `(W_hh h + b) + column`, the dense ones `(W_hh h + W_ih x) + b`: the same sums, an
        // ulp or so apart by the order of the additions.
        for j in 0..h {
            assert!((a.h[j] - b.h[j]).abs() < 1e-6 && (a.c[j] - b.c[j]).abs() < 1e-6, "unit {j}: {a:?} {b:?}");
        }
        assert_ne!(a.h[0], 0.0);
    }

    /// The one-hot order by hand: `(W_hh h + b) + column` with `W_hh h = 1`, `b = 3e-8` (below half an ulp of 1) and
    /// a column of -1 gives gates of exactly 0, so tanh(g) = 0 and c' = 0; the dense order `(W_hh h + W_ih x) + b`
    /// with the same one-hot vector gives 3e-8 and a c' of about 1.5e-8.
    #[test]
    fn one_hot_gates_add_the_bias_to_the_recurrent_product_first() {
        let (w_ih, w_hh, bias) = ([-1.0f32, 0.0, -1.0, 0.0, -1.0, 0.0, -1.0, 0.0], [1.0f32; 4], [3e-8f32; 4]);
        let w = LstmWeights { w_ih: &w_ih, w_hh: &w_hh, bias: &bias, input: 2, hidden: 1 };
        let mut a = LstmState::ZERO;
        a.h[0] = 1.0;
        let mut b = a;
        assert!(lstm_step(&w, CellInput::OneHot(0), &mut a));
        assert_eq!((a.c[0], a.h[0]), (0.0, 0.0));
        assert!(lstm_step(&w, CellInput::Dense(&[1.0, 0.0]), &mut b));
        assert!((b.c[0] - 1.5e-8).abs() < 1e-9, "{}", b.c[0]);
    }

    /// The decoder's step from a shared recurrent product is bit for bit the one-hot step, at hidden sizes that are
    /// and are not multiples of four, for every input index including one beyond the matrix (a zero column).
    #[test]
    fn shared_step_equals_one_hot_step() {
        for hidden in [1usize, 3, 4, 5, 20] {
            let input = 7;
            let n = 4 * hidden;
            let w_ih: [f32; 4 * 20 * 7] = core::array::from_fn(|k| (k as f32 * 0.37).sin() * 2.0);
            let w_hh: [f32; 4 * 20 * 20] = core::array::from_fn(|k| (k as f32 * 0.11).cos());
            let bias: [f32; 4 * 20] = core::array::from_fn(|k| k as f32 * 0.05 - 0.4);
            let (w_ih, w_hh, bias) = (&w_ih[..n * input], &w_hh[..n * hidden], &bias[..n]);
            let w = LstmWeights { w_ih, w_hh, bias, input, hidden };
            let mut s0 = LstmState::ZERO;
            for j in 0..hidden {
                s0.h[j] = (j as f32 * 0.7).sin();
                s0.c[j] = (j as f32 * 1.3).cos() * 3.0;
            }
            let mut r = [0.0f32; 4 * MAX_HIDDEN];
            recurrent(&w, &s0.h, &mut r);
            for k in 0..=input {
                let (mut a, mut b) = (s0, s0);
                assert!(lstm_step(&w, CellInput::OneHot(k), &mut a));
                step_shared(&w, &r, k, None, &mut b);
                // From the parent into a state of other contents (a beam search's free slot): the same values.
                let mut d = LstmState { h: [9.0; MAX_HIDDEN], c: [-9.0; MAX_HIDDEN] };
                step_shared(&w, &r, k, Some(&s0), &mut d);
                for j in 0..hidden {
                    assert_eq!(a.h[j].to_bits(), d.h[j].to_bits(), "h from the parent, hidden {hidden}, k {k}");
                    assert_eq!(a.c[j].to_bits(), d.c[j].to_bits(), "c from the parent, hidden {hidden}, k {k}");
                }
                assert_eq!(a.h.map(f32::to_bits), b.h.map(f32::to_bits), "h, hidden {hidden}, k {k}");
                assert_eq!(a.c.map(f32::to_bits), b.c.map(f32::to_bits), "c, hidden {hidden}, k {k}");
                // The gate-by-gate path of the targets without a kernel (RV32), on this host too.
                let mut p = s0;
                step_shared_portable(&w, &r, k, &mut p);
                assert_eq!(a.h.map(f32::to_bits), p.h.map(f32::to_bits), "portable h, hidden {hidden}, k {k}");
                assert_eq!(a.c.map(f32::to_bits), p.c.map(f32::to_bits), "portable c, hidden {hidden}, k {k}");
            }
        }
    }
}
