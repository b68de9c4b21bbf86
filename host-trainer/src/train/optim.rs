//! Weight initialisation, gradient clipping and the Adam optimiser, on flat `f32` vectors in the layout of
//! `predictor_core::Dims::layout()`.

use predictor_core::Dims;
use serde::{Deserialize, Serialize};

use crate::rng::Rng;

/// PyTorch's default initialisation in the flat layout, drawn block by block in layout order:
/// `nn.Linear(in, out)` weight and bias uniform in `±1/sqrt(in)` (embedding: in = F; projection: in = H), every
/// `nn.LSTMCell` tensor uniform in `±1/sqrt(H)`, and the LSTM's single bias the sum of two such draws (PyTorch's
/// `bias_ih + bias_hh`).
pub fn init_params(dims: &Dims, rng: &mut Rng) -> Vec<f32> {
    let l = dims.layout();
    let mut p = vec![0.0f32; l.total];
    let kf = 1.0 / f32::from(dims.features.max(1)).sqrt();
    let kh = 1.0 / f32::from(dims.hidden.max(1)).sqrt();
    let blocks = [
        (l.embed_w, kf, false),
        (l.embed_b, kf, false),
        (l.enc_w_ih, kh, false),
        (l.enc_w_hh, kh, false),
        (l.enc_b, kh, true),
        (l.dec_w_ih, kh, false),
        (l.dec_w_hh, kh, false),
        (l.dec_b, kh, true),
        (l.proj_w, kh, false),
        (l.proj_b, kh, false),
    ];
    for ((start, end), bound, lstm_bias) in blocks {
        for x in &mut p[start..end] {
            let a = rng.uniform(-bound, bound);
            *x = if lstm_bias { a + rng.uniform(-bound, bound) } else { a };
        }
    }
    p
}

/// Scales `grad` so that its global L2 norm is at most `max_norm` (PyTorch's `clip_grad_norm_`: factor
/// `max_norm / (norm + 1e-6)` when that is below 1). Returns the norm before clipping (summed in f64).
pub fn clip_grad_norm(grad: &mut [f32], max_norm: f32) -> f64 {
    let norm = grad.iter().map(|&g| f64::from(g) * f64::from(g)).sum::<f64>().sqrt();
    let coef = f64::from(max_norm) / (norm + 1e-6);
    if coef < 1.0 {
        let c = coef as f32;
        for g in grad.iter_mut() {
            *g *= c;
        }
    }
    norm
}

/// Adam (Kingma and Ba) as PyTorch's `torch.optim.Adam`, with optional L2 weight decay added to the gradient
/// (`weight_decay`, coupled, as in the authors' code) on every parameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    /// Learning rate.
    pub lr: f32,
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Denominator term.
    pub eps: f32,
    /// L2 weight decay.
    pub weight_decay: f32,
    /// First moments.
    pub m: Vec<f32>,
    /// Second moments.
    pub v: Vec<f32>,
    /// Steps taken.
    pub t: u64,
}

impl Adam {
    /// A fresh optimiser for `n` parameters.
    pub fn new(n: usize, lr: f32, beta1: f32, beta2: f32, eps: f32, weight_decay: f32) -> Self {
        Adam { lr, beta1, beta2, eps, weight_decay, m: vec![0.0; n], v: vec![0.0; n], t: 0 }
    }

    /// One update of `params` with `grad`:
    /// `g += wd p; m = b1 m + (1-b1) g; v = b2 v + (1-b2) g^2; p -= (lr / (1-b1^t)) m / (sqrt(v) / sqrt(1-b2^t) + eps)`.
    pub fn step(&mut self, params: &mut [f32], grad: &[f32]) {
        self.t += 1;
        let t = i32::try_from(self.t).unwrap_or(i32::MAX);
        let bc1 = 1.0 - f64::from(self.beta1).powi(t);
        let bc2 = 1.0 - f64::from(self.beta2).powi(t);
        let step = (f64::from(self.lr) / bc1) as f32;
        let bc2_sqrt = bc2.sqrt() as f32;
        let (b1, b2, eps, wd) = (self.beta1, self.beta2, self.eps, self.weight_decay);
        for (((p, &g), m), v) in params.iter_mut().zip(grad).zip(&mut self.m).zip(&mut self.v) {
            let g = if wd != 0.0 { g + wd * *p } else { g };
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            let denom = v.sqrt() / bc2_sqrt + eps;
            *p -= step * *m / denom;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_scales_to_the_norm() {
        let mut g = vec![3.0f32, 4.0];
        let n = clip_grad_norm(&mut g, 1.0);
        assert_eq!(n, 5.0);
        assert!((g[0] - 0.6).abs() < 1e-6 && (g[1] - 0.8).abs() < 1e-6);
        let mut small = vec![0.3f32, 0.4];
        clip_grad_norm(&mut small, 1.0);
        assert_eq!(small, vec![0.3, 0.4]);
    }

    #[test]
    fn adam_first_step_moves_by_lr() {
        // After bias correction the first step is lr * g / (|g| + eps') = lr * sign(g).
        let mut p = vec![1.0f32, -1.0, 0.5];
        let mut adam = Adam::new(3, 0.1, 0.9, 0.999, 1e-8, 0.0);
        adam.step(&mut p, &[2.0, -0.5, 0.0]);
        assert!((p[0] - 0.9).abs() < 1e-6, "{p:?}");
        assert!((p[1] + 0.9).abs() < 1e-6, "{p:?}");
        assert_eq!(p[2], 0.5);
        // A quadratic is minimised.
        let mut x = vec![5.0f32];
        let mut adam = Adam::new(1, 0.1, 0.9, 0.999, 1e-8, 0.0);
        for _ in 0..500 {
            let g = [2.0 * x[0]];
            adam.step(&mut x, &g);
        }
        assert!(x[0].abs() < 1e-2, "{x:?}");
    }

    #[test]
    fn init_bounds_follow_pytorch() {
        let dims = predictor_core::Dims::paper_anticipation(16, 5);
        let p = init_params(&dims, &mut Rng::new(1));
        let l = dims.layout();
        let max_in = |r: (usize, usize)| p[r.0..r.1].iter().fold(0.0f32, |m, x| m.max(x.abs()));
        assert!(max_in(l.embed_w) <= 0.25 && max_in(l.embed_w) > 0.2);
        let kh = 1.0 / 20f32.sqrt();
        assert!(max_in(l.enc_w_hh) <= kh && max_in(l.enc_w_hh) > 0.9 * kh);
        assert!(max_in(l.enc_b) <= 2.0 * kh && max_in(l.enc_b) > kh);
        assert!(max_in(l.proj_b) <= kh);
        assert_eq!(p, init_params(&dims, &mut Rng::new(1)));
    }
}
