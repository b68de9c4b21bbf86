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
    clip_grad_norm_paired(grad, max_norm, &[])
}

/// [`clip_grad_norm`] over a model whose `paired` blocks stand for two PyTorch tensors with the same gradient
/// (`b_ih` and `b_hh`, see [`Adam::step_paired`]): their squares count twice in the norm, as they do in PyTorch's.
///
/// # Panics
/// If a block is out of range.
pub fn clip_grad_norm_paired(grad: &mut [f32], max_norm: f32, paired: &[(usize, usize)]) -> f64 {
    let sq = |g: &[f32]| g.iter().map(|&g| f64::from(g) * f64::from(g)).sum::<f64>();
    let norm = (sq(grad) + paired.iter().map(|&(a, b)| sq(&grad[a..b])).sum::<f64>()).sqrt();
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
        self.step_paired(params, grad, &[]);
    }

    /// [`Adam::step`] where each block `(start, end)` of `paired` (in increasing order, not overlapping) stands for
    /// a pair of PyTorch tensors whose sum it is, as PyTorch's `nn.LSTMCell` keeps `b_ih` and `b_hh` for the one bias
    /// the core uses. Both tensors of a pair get the block's gradient, so with equal moments Adam moves each by the
    /// same amount and their sum by twice it: the block takes twice the step. Weight decay acts on each half, taken
    /// as `p / 2` (exact when the halves are equal; they start as independent draws).
    ///
    /// # Panics
    /// If a block is out of range or the blocks are not in increasing order.
    pub fn step_paired(&mut self, params: &mut [f32], grad: &[f32], paired: &[(usize, usize)]) {
        self.t += 1;
        let t = i32::try_from(self.t).unwrap_or(i32::MAX);
        let bc1 = 1.0 - f64::from(self.beta1).powi(t);
        let bc2 = 1.0 - f64::from(self.beta2).powi(t);
        let step = (f64::from(self.lr) / bc1) as f32;
        let bc2_sqrt = bc2.sqrt() as f32;
        let wd = self.weight_decay;
        let mut at = 0;
        for &(a, b) in paired {
            assert!(at <= a && a <= b, "paired blocks out of order");
            self.update(params, grad, (at, a), step, bc2_sqrt, wd);
            self.update(params, grad, (a, b), 2.0 * step, bc2_sqrt, 0.5 * wd);
            at = b;
        }
        self.update(params, grad, (at, params.len()), step, bc2_sqrt, wd);
    }

    /// The update of the entries `r.0..r.1` with step size `step` and weight decay `wd`.
    fn update(&mut self, params: &mut [f32], grad: &[f32], r: (usize, usize), step: f32, bc2_sqrt: f32, wd: f32) {
        let (b1, b2, eps) = (self.beta1, self.beta2, self.eps);
        let (p, g) = (&mut params[r.0..r.1], &grad[r.0..r.1]);
        let (m, v) = (&mut self.m[r.0..r.1], &mut self.v[r.0..r.1]);
        for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m).zip(v) {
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

    /// PyTorch keeps an LSTM bias as two tensors `b_ih`, `b_hh` with the same gradient, each with its own Adam
    /// moments; a paired block must follow their sum, step for step, while unpaired entries are unchanged.
    #[test]
    fn paired_block_follows_the_sum_of_two_adam_tensors() {
        let (ih, hh) = ([0.3f32, -0.2], [-0.1f32, 0.25]);
        let mut merged = vec![1.5f32, ih[0] + hh[0], ih[1] + hh[1], -0.7];
        let mut adam = Adam::new(4, 0.01, 0.9, 0.999, 1e-8, 0.0);
        let (mut a, mut b) = (ih.to_vec(), hh.to_vec());
        let (mut adam_a, mut adam_b) =
            (Adam::new(2, 0.01, 0.9, 0.999, 1e-8, 0.0), Adam::new(2, 0.01, 0.9, 0.999, 1e-8, 0.0));
        let mut plain = vec![1.5f32, -0.7];
        let mut adam_plain = Adam::new(2, 0.01, 0.9, 0.999, 1e-8, 0.0);
        for k in 0..50 {
            let x = k as f32;
            let g = [0.5 - 0.03 * x, (0.1 * x).sin(), -0.2 + 0.01 * x, (0.2 * x).cos()];
            adam.step_paired(&mut merged, &g, &[(1, 3)]);
            adam_a.step(&mut a, &g[1..3]);
            adam_b.step(&mut b, &g[1..3]);
            adam_plain.step(&mut plain, &[g[0], g[3]]);
        }
        for j in 0..2 {
            assert!((merged[1 + j] - (a[j] + b[j])).abs() < 1e-6, "{merged:?} vs {a:?} + {b:?}");
        }
        assert_eq!([merged[0], merged[3]], [plain[0], plain[1]]);
        // The pair moved: twice one tensor's displacement, not once.
        let moved = merged[1] - (ih[0] + hh[0]);
        assert!((moved - 2.0 * (a[0] - ih[0])).abs() < 1e-6 && moved.abs() > 0.1, "{moved}");
    }

    #[test]
    fn paired_blocks_count_twice_in_the_clipping_norm() {
        let mut g = vec![3.0f32, 4.0, 12.0];
        // sqrt(9 + 16 + 144 + 144) = sqrt(313)
        let n = clip_grad_norm_paired(&mut g, 100.0, &[(2, 3)]);
        assert!((n - 313f64.sqrt()).abs() < 1e-12);
        assert_eq!(g, vec![3.0, 4.0, 12.0]);
        let n = clip_grad_norm_paired(&mut g, 1.0, &[(0, 2)]);
        assert!((n - (50.0f64 + 144.0).sqrt()).abs() < 1e-12);
        let after =
            (g.iter().map(|&x| f64::from(x).powi(2)).sum::<f64>() + f64::from(g[0]).powi(2) + f64::from(g[1]).powi(2))
                .sqrt();
        assert!((after - 1.0).abs() < 1e-5, "{after}");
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
