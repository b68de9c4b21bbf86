//! Helpers shared by the integration tests: a tiny deterministic generator and random models.
#![allow(dead_code)]

use predictor_core::{Activation, ContextMode, DecoderStart, Dims, ModelKind};

/// SplitMix64: tests need reproducible numbers, not quality.
pub struct Gen(pub u64);

impl Gen {
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [-scale, scale).
    pub fn f(&mut self, scale: f32) -> f32 {
        ((self.next_u64() >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0) * scale
    }
    pub fn below(&mut self, n: u64) -> u64 {
        self.next_u64() % n
    }
    pub fn vec(&mut self, n: usize, scale: f32) -> Vec<f32> {
        (0..n).map(|_| self.f(scale)).collect()
    }
}

pub fn anticipation_dims(f: u16, e: u16, h: u16, v: u16, has_end: bool, context: ContextMode) -> Dims {
    Dims {
        kind: ModelKind::Anticipation,
        features: f,
        embed: e,
        hidden: h,
        vocab: v,
        activation: Activation::Relu,
        has_end,
        decoder_start: DecoderStart::StartToken,
        context,
    }
}

pub fn intention_dims(f: u16, e: u16, h: u16, v: u16) -> Dims {
    Dims {
        kind: ModelKind::Intention,
        features: f,
        embed: e,
        hidden: h,
        vocab: v,
        activation: Activation::Tanh,
        has_end: false,
        decoder_start: DecoderStart::StartToken,
        context: ContextMode::Streaming,
    }
}
