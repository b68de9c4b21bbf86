//! The dense layer and its activations.

use super::arch;
use super::gates::tanh_in_place;
use super::matrix::matvec;

/// Activation of the embedding layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Activation {
    /// No activation.
    Identity,
    /// `max(0, x)`.
    Relu,
    /// `tanh(x)` with `libm::tanhf`.
    Tanh,
}

impl Activation {
    /// Applies the activation.
    #[inline]
    pub fn apply(self, x: f32) -> f32 {
        match self {
            Activation::Identity => x,
            // `x <= 0` rather than `max`: -0.0 maps to 0.0, and a NaN from an overflow (inf - inf) passes through, so
            // the encoder's finiteness check reports it instead of a silently zeroed feature.
            Activation::Relu => {
                if x <= 0.0 {
                    0.0
                } else {
                    x
                }
            }
            Activation::Tanh => super::scalar::tanh(x),
        }
    }
}

/// `out[r] = act(dot(w[r], x) + b[r])` for each row `r` of the row-major `w` (`out.len()` rows of `cols` columns;
/// a dense layer of the crate, through [`matvec`]).
pub fn dense(w: &[f32], b: &[f32], x: &[f32], cols: usize, act: Activation, out: &mut [f32]) {
    let done = arch::dense(w, b, x, cols, act == Activation::Relu, out);
    let (w_rest, b_rest) = (w.get(done * cols.max(1)..).unwrap_or(&[]), b.get(done..).unwrap_or(&[]));
    let rest = out.get_mut(done..).unwrap_or(&mut []);
    if !rest.is_empty() {
        matvec(w_rest, cols, x, rest);
    }
    for (o, bias) in rest.iter_mut().zip(b_rest) {
        *o += bias;
    }
    match act {
        Activation::Tanh => tanh_in_place(out),
        Activation::Relu => {
            for o in rest.iter_mut() {
                *o = act.apply(*o);
            }
        }
        Activation::Identity => {}
    }
}
