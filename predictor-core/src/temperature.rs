//! The probabilities' temperature: a model's distributions (the decoder's next action at every step, an intention
//! model's intentions after every frame) are `softmax(z / T)` of its logits `z`. A temperature fitted on held-out
//! data makes the probabilities say how often the predictions come true: `T > 1` softens an over-confident model,
//! `T < 1` sharpens an under-confident one. It reaches the model from the blob's temperature section (the loaders
//! read it) or from [`crate::Model::with_temperature`] and [`crate::fixed::QModel::with_temperature`]; without one,
//! `T = 1` and nothing is applied.
//!
//! A temperature does not change which action each step ranks first (up to rounding: two logits that differ by
//! less than the scaling resolves, or that saturate on the fixed-point path, tie, and a tie goes to the lower id),
//! but it changes beam search's ranking of whole futures (a sum of log-probabilities over steps of different confidence) and every probability the planner weighs.
//!
//! # Arithmetic (the same on every target)
//! - f32: each logit times `1 / T`, the reciprocal one correctly rounded division when the temperature is made, the
//!   product one rounding, before the log-softmax.
//! - Fixed point: each Q24 logit times `s = round(2^24 / T)`, computed from `T`'s bits with integer arithmetic (the
//!   fixed-point path executes no float operation), then `(z s + 2^23) >> 24` in i64, saturated to i32.
//!
//! `T = 1` is exact in both (`z * 1 = z`, `(z 2^24 + 2^23) >> 24 = z`), so a model without the section and one with
//! `T = 1` give the same bits; the models skip the multiplication then.

/// The smallest temperature a blob may hold, `2^-6`.
pub const MIN_TEMPERATURE: f32 = 0.015_625;
/// The largest temperature a blob may hold, `2^6`: far beyond any fitted value, and it keeps the fixed-point scale
/// within `[2^18, 2^30]`.
pub const MAX_TEMPERATURE: f32 = 64.0;

/// The bits of [`MIN_TEMPERATURE`] and [`MAX_TEMPERATURE`]: positive f32s order as their bits do, so the range is
/// checked without a float operation (NaN and negative values lie outside).
const MIN_BITS: u32 = 0x3C80_0000;
const MAX_BITS: u32 = 0x4280_0000;
const ONE_BITS: u32 = 0x3F80_0000;

/// A temperature checked to lie in [`MIN_TEMPERATURE`]`..=`[`MAX_TEMPERATURE`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Temperature(u32);

impl Temperature {
    /// The temperature `t`, or `None` when it is outside the range (NaN included). No float operation.
    pub fn new(t: f32) -> Option<Temperature> {
        let bits = t.to_bits();
        (MIN_BITS..=MAX_BITS).contains(&bits).then_some(Temperature(bits))
    }

    /// The temperature T.
    pub fn value(self) -> f32 {
        f32::from_bits(self.0)
    }

    /// True for T = 1, which applies nothing.
    pub fn is_one(self) -> bool {
        self.0 == ONE_BITS
    }

    /// `1 / T` in f32 (one correctly rounded division), the float path's scale.
    pub fn inverse(self) -> f32 {
        1.0 / self.value()
    }

    /// `round(2^24 / T)` (halves up), the fixed-point path's scale of Q24 logits, in `[2^18, 2^30]`. Integer
    /// arithmetic only: `T = m 2^(e - 150)` with the 24-bit significand `m` and the biased exponent `e` in 121..=133,
    /// so `2^24 / T = 2^(174 - e) / m`, a shift of 41 to 53 bits.
    pub fn scale_q24(self) -> i32 {
        let e = (self.0 >> 23) & 0xFF;
        let m = u64::from((self.0 & 0x7F_FFFF) | 0x80_0000);
        let shift = 174u32.saturating_sub(e).min(62);
        let q = ((1u64 << shift) + m / 2) / m;
        i32::try_from(q).unwrap_or(i32::MAX)
    }
}

/// Scales float logits in place by the reciprocal `inv` of a temperature: `z[i] * inv`. Out of line: one copy for
/// the decoder's and the intention model's heads (a controller's flash), a call per step against V multiplications.
#[inline(never)]
pub(crate) fn scale_f32(z: &mut [f32], inv: f32) {
    for v in z.iter_mut() {
        *v *= inv;
    }
}

/// Scales Q24 logits in place by a [`Temperature::scale_q24`] `s`: `(z[i] s + 2^23) >> 24`, saturated. Out of
/// line, as [`scale_f32`].
#[inline(never)]
pub(crate) fn scale_q24(z: &mut [i32], s: i32) {
    let s = i64::from(s);
    for v in z.iter_mut() {
        *v = crate::fixed::arith::sat_i32(crate::fixed::arith::round_shift(i64::from(*v) * s, 24));
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used, clippy::indexing_slicing)]
mod tests {
    use super::*;

    #[test]
    fn range_and_scales() {
        assert!(Temperature::new(0.015).is_none());
        assert!(Temperature::new(64.5).is_none());
        assert!(Temperature::new(f32::NAN).is_none());
        assert!(Temperature::new(-1.0).is_none());
        assert_eq!(Temperature::new(MIN_TEMPERATURE).unwrap().value(), MIN_TEMPERATURE);
        assert_eq!(Temperature::new(MAX_TEMPERATURE).unwrap().value(), MAX_TEMPERATURE);
        assert!(Temperature::new(f32::INFINITY).is_none() && Temperature::new(0.0).is_none());
        let one = Temperature::new(1.0).unwrap();
        assert!(one.is_one() && !Temperature::new(1.5).unwrap().is_one());
        assert_eq!((one.inverse(), one.scale_q24()), (1.0, 1 << 24));
        assert_eq!(Temperature::new(MIN_TEMPERATURE).unwrap().scale_q24(), 1 << 30);
        assert_eq!(Temperature::new(MAX_TEMPERATURE).unwrap().scale_q24(), 1 << 18);
        // 2^24 / 1.5 = 11184810.67 -> 11184811; 2^24 / 3 = 5592405.33 -> 5592405.
        assert_eq!(Temperature::new(1.5).unwrap().scale_q24(), 11_184_811);
        assert_eq!(Temperature::new(3.0).unwrap().scale_q24(), 5_592_405);
        // Against f64 over the range: the integer quotient is the correctly rounded one.
        let mut t = MIN_TEMPERATURE;
        while t <= MAX_TEMPERATURE {
            let s = Temperature::new(t).unwrap().scale_q24();
            let exact = 16_777_216.0f64 / f64::from(t);
            assert!((f64::from(s) - exact).abs() <= 0.5, "T = {t}: {s} against {exact}");
            t *= 1.037;
        }
    }

    #[test]
    fn scaling_is_exact_at_one_and_rounds_otherwise() {
        let mut z = [3 << 24, -(5 << 23), 1, -1, i32::MAX, i32::MIN];
        let kept = z;
        scale_q24(&mut z, Temperature::new(1.0).unwrap().scale_q24());
        assert_eq!(z, kept);
        let mut z = [3 << 24, -(5 << 23), 7, i32::MAX];
        scale_q24(&mut z, Temperature::new(0.5).unwrap().scale_q24());
        // Doubling: 6.0, -5.0, 14 ulps, and saturation.
        assert_eq!(z, [6 << 24, -(5 << 24), 14, i32::MAX]);
        let mut f = [1.0f32, -3.0, 0.25];
        scale_f32(&mut f, Temperature::new(2.0).unwrap().inverse());
        assert_eq!(f, [0.5, -1.5, 0.125]);
    }
}
