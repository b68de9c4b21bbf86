//! The log-softmax and the decoder's head: log-probabilities with their normaliser, and the finiteness check that
//! turns an overflow into an error.

use super::arch;
use super::dense::{Activation, dense};
use super::gates::exp_shifted_in_place;

/// In-place log-softmax: `(z[i] - m) - ln(sum_j exp(z[j] - m))` with `m = max z` (the first of the largest by `>`,
/// NaN ignored), the crate's [`exp`](crate::math::exp), sums in index order, and `libm::logf`.
///
/// `m` is subtracted before `ln(sum)` (which lies in `[0, ln n]`): folded into one normaliser `m + ln(sum)`, it would
/// vanish into a large `m` (beyond 2^24 or so), and two tied maxima would each get log-probability 0, a probability
/// mass of 2.
///
/// Returns the log-normaliser `m + ln(sum)`. An empty slice is left as it is and gives `-inf`. At most
/// [`crate::capacity::MAX_VOCAB`] elements take part (the vocabulary's capacity); the rest are left as they are.
pub fn log_softmax(z: &mut [f32]) -> f32 {
    log_softmax_checked(z).0
}

/// The first of the largest elements of `z` by `>` (NaN never wins; `-inf` when none is larger): the same on every
/// target, where `f32::max` is a library call on the Cortex-M4F (fmaxf, about 25 instructions) and leaves the choice
/// between -0 and +0 open. [`log_softmax`]'s shift.
#[inline(always)]
pub(crate) fn largest(z: &[f32]) -> f32 {
    let mut m = f32::NEG_INFINITY;
    for &v in z {
        if v > m {
            m = v;
        }
    }
    m
}

/// [`log_softmax`], and whether every log-probability it wrote is finite (from its normalising loop).
fn log_softmax_checked(z: &mut [f32]) -> (f32, bool) {
    let n = z.len().min(crate::capacity::MAX_VOCAB);
    let z = z.get_mut(..n).unwrap_or(&mut []);
    let m = largest(z);
    // The exps' sum in index order: on ARM hard-float targets one assembly loop (the exps are not kept).
    let sum = match arch::exp_sum(z, m) {
        Some(sum) => sum,
        None => {
            let mut e = [0.0f32; crate::capacity::MAX_VOCAB];
            let e = e.get_mut(..n).unwrap_or(&mut []);
            e.copy_from_slice(z);
            exp_shifted_in_place(e, m);
            let mut sum = 0.0f32;
            for &v in e.iter() {
                sum += v;
            }
            sum
        }
    };
    normalise(z, m, sum)
}

/// The end of [`log_softmax`]: `z[i] = (z[i] - m) - ln(sum)` with `libm::logf`; returns `m + ln(sum)` and whether
/// every new `z[i]` is finite (by [`all_finite`](crate::math::all_finite)'s sum of `z[i] * 0`, in the same loop). Out of line: one copy of
/// `logf` for both of its callers.
#[inline(never)]
pub(crate) fn normalise(z: &mut [f32], m: f32, sum: f32) -> (f32, bool) {
    let log_sum = libm::logf(sum);
    let mut probe = 0.0f32;
    for v in z.iter_mut() {
        *v = (*v - m) - log_sum;
        probe += *v * 0.0;
    }
    (m + log_sum, probe == 0.0)
}

/// The log-probabilities of a dense layer's outputs: `out = log_softmax(dot(w[r], x) + b[r])` over the rows of `out`
/// (`cols` columns), exactly [`dense`](crate::math::dense()) (identity activation) and then [`log_softmax`], so the same bits;
/// with a temperature's reciprocal `inv_temperature` ([`crate::temperature`]), each logit is multiplied by it in
/// between. Returns the log-normaliser, or `None` when a log-probability is not finite (an overflow; the outputs are
/// written all the same). On ARM hard-float targets with twenty columns (the paper's hidden size: every
/// decoder step's projection) and no temperature, one assembly kernel computes the logits, their largest and the
/// exps' sum, with `x` in registers throughout (the dense layer's block kernel, its tail rows and the log-softmax's
/// loops took 1 430 instructions per step with 11 actions, this 800; measured with
/// `cargo run -p firmware-sim --release -- cost`).
pub fn dense_log_softmax(
    w: &[f32],
    b: &[f32],
    x: &[f32],
    cols: usize,
    inv_temperature: Option<f32>,
    out: &mut [f32],
) -> Option<f32> {
    if inv_temperature.is_none()
        && let Some((m, sum)) = arch::head20(w, b, x, cols, out)
    {
        let (norm, finite) = normalise(out, m, sum);
        return finite.then_some(norm);
    }
    dense(w, b, x, cols, Activation::Identity, out);
    if let Some(inv) = inv_temperature {
        crate::temperature::scale_f32(out, inv);
    }
    let (norm, finite) = log_softmax_checked(out);
    finite.then_some(norm)
}

/// In-place softmax through [`log_softmax`]: `p[i] = exp(log_softmax(z)[i])`, so a probability and its reported
/// log-probability always agree. At most [`crate::capacity::MAX_VOCAB`] elements take part, as in [`log_softmax`].
pub fn softmax(z: &mut [f32]) {
    log_softmax(z);
    let n = z.len().min(crate::capacity::MAX_VOCAB);
    exp_shifted_in_place(z.get_mut(..n).unwrap_or(&mut []), 0.0);
}
