//! What a prediction is: the beams (futures with their probabilities), most probable first, and the [`Score`] they are
//! ranked by, on the float path and the fixed-point one.

use heapless::Vec;

/// The scalar of a beam search: a log-probability that adds along a prefix, and the probability it stands for.
///
/// `f32` is the float path (natural-log probabilities, probabilities in [0, 1]). The fixed-point path uses `i32`
/// (log-probabilities in Q16 nats, probabilities in Q30, see [`crate::fixed`]).
pub trait Score: Copy + PartialOrd + core::fmt::Debug {
    /// The log-probability of the empty prefix (0).
    const ZERO: Self;
    /// A value no score is below (the bar of a candidate list that is not full).
    const MIN: Self;
    /// The score of a prefix extended by a step: `self + step`.
    fn extend(self, step: Self) -> Self;
    /// The probability `exp(self)` of a log-probability.
    fn prob(self) -> Self;
    /// The sum of two probabilities (the mass of a set of beams, summed in beam order).
    fn add_prob(self, other: Self) -> Self;
}

impl Score for f32 {
    const ZERO: f32 = 0.0;
    const MIN: f32 = f32::NEG_INFINITY;
    #[inline]
    fn extend(self, step: f32) -> f32 {
        self + step
    }
    #[inline]
    fn prob(self) -> f32 {
        libm::expf(self)
    }
    #[inline]
    fn add_prob(self, other: f32) -> f32 {
        self + other
    }
}

/// One predicted future: `N` or fewer actions with their probability.
#[derive(Clone, Debug, PartialEq)]
pub struct Beam<const N: usize, S = f32> {
    /// The actions, one per step of the horizon; after END (when the model has one) every action is END.
    pub actions: Vec<u8, N>,
    /// Summed log-probability of the actions.
    pub log_prob: S,
    /// Its probability, [`Score::prob`] of `log_prob` (`expf` on the float path).
    pub prob: S,
}

impl<const N: usize, S> Beam<N, S> {
    /// The actions before the first END (the whole sequence when `end` is `None` or absent).
    pub fn until_end(&self, end: Option<u8>) -> &[u8] {
        let n = match end {
            Some(e) => self.actions.iter().position(|&a| a == e).unwrap_or(self.actions.len()),
            None => self.actions.len(),
        };
        self.actions.get(..n).unwrap_or(&[])
    }
}

/// The result of a prediction: up to `K` beams, most probable first.
#[derive(Clone, Debug, PartialEq)]
pub struct Prediction<const K: usize, const N: usize, S = f32> {
    /// The beams, most probable first (ties as [`crate::beam`] documents).
    pub beams: Vec<Beam<N, S>, K>,
    /// Total probability of the beams, summed in beam order.
    pub mass: S,
}

impl<const K: usize, const N: usize, S: Score> Prediction<K, N, S> {
    /// An empty prediction.
    pub const fn new() -> Self {
        Prediction { beams: Vec::new(), mass: S::ZERO }
    }
}

impl<const K: usize, const N: usize, S: Score> Default for Prediction<K, N, S> {
    fn default() -> Self {
        Self::new()
    }
}

/// Index of the largest value, lowest index on ties; `None` for an empty slice.
pub fn argmax(values: &[f32]) -> Option<usize> {
    let mut best: Option<(usize, f32)> = None;
    for (i, &v) in values.iter().enumerate() {
        match best {
            Some((_, b)) if v <= b || v.is_nan() => {}
            _ => best = Some((i, v)),
        }
    }
    best.map(|(i, _)| i)
}
