//! Integer primitives of the fixed-point path: rounding shifts, saturation, requantization and the table-based
//! activations. Integer arithmetic is exact, so every target computes the same bits by construction; the only
//! choices are the formats and the rounding, documented here.
//!
//! **Rounding**: every right shift by `s > 0` rounds to nearest with ties toward +infinity,
//! `(v + 2^(s-1)) >> s` with an arithmetic shift. **Saturation**: a result outside its type's range is clamped to it.

use super::tables::{EXP2_NEG_Q30, LOG2_1P_Q24, TANH_Q15};

/// Fractional bits of gate pre-activations, logits and the cell state (i32, range +-128).
pub const Z_FRAC: u32 = 24;
/// Fractional bits of the hidden state and of gate outputs (i16, range [-1, 1)).
pub const H_FRAC: u32 = 15;
/// Fractional bits of log-probabilities and beam scores (i32 nats, range +-32768).
pub const LP_FRAC: u32 = 16;
/// Fractional bits of probabilities (i32, 1.0 = 2^30).
pub const P_FRAC: u32 = 30;

/// `v / 2^s` rounded to nearest, ties toward +infinity (`s` = 0 returns `v`; `s` >= 63 gives 0 or -1 rounded).
#[inline(always)]
pub fn round_shift(v: i64, s: u32) -> i64 {
    if s == 0 {
        v
    } else if s >= 63 {
        // |v| < 2^63 <= 2^(s-1) * 2: rounds to 0 (or to 0 from -2^62.. as well).
        0
    } else {
        v.saturating_add(1i64 << (s - 1)) >> s
    }
}

/// `v` clamped to the i32 range.
#[inline(always)]
pub fn sat_i32(v: i64) -> i32 {
    v.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32
}

/// `v` clamped to the i16 range.
#[inline(always)]
pub fn sat_i16(v: i64) -> i16 {
    v.clamp(i64::from(i16::MIN), i64::from(i16::MAX)) as i16
}

/// Linear interpolation between table entries `t[i]` and `t[i + 1]` at `rem / 2^bits` (`rem < 2^bits`).
#[inline(always)]
fn lerp(t: &[i32], i: usize, rem: i64, bits: u32) -> i64 {
    let y0 = i64::from(t.get(i).copied().unwrap_or(0));
    let y1 = i64::from(t.get(i + 1).copied().unwrap_or(0));
    y0 + round_shift((y1 - y0) * rem, bits)
}

/// tanh of a Q24 value, in Q15: the table `TANH_Q15` (steps of 1/64 on [0, 8]) interpolated linearly, odd
/// symmetry, 32767 beyond 8. Max error against the exact tanh: 5e-5 (1.5 Q15 steps: interpolation, table and
/// result rounding; the tests sweep the whole input range).
#[inline(always)]
pub fn tanh_q15(z: i32) -> i16 {
    tanh_pre(z, 0)
}

/// The logistic function of a Q24 value, in Q15: `(2^15 + tanh_q15(z / 2)) / 2` (the halvings are arithmetic
/// shifts), in [0, 32767]. Max error: 5e-5. The tests' reference for the layers' table reading ([`Gate`]).
#[cfg(test)]
#[inline(always)]
pub fn sigmoid_q15(z: i32) -> i16 {
    sigmoid_pre(z, 0)
}

/// `tanh_q15(sat32(z 2^l))` for `l <= 18`: a pre-activation with `l` fractional bits fewer than Q24, as the layers
/// produce them ([`super::model`]), without forming the shifted value. With `sh = 18 - l`: the table index is
/// `|z| >> sh` and the interpolation `rs(dy (|z| mod 2^sh), sh)`, since `rs(v 2^l, 18) = rs(v, 18 - l)`; a
/// saturated `z 2^l` has an index beyond the table, as its unsaturated value does.
#[inline(always)]
pub fn tanh_pre(z: i32, l: u32) -> i16 {
    Gate::for_tanh(l).tanh(z) as i16
}

/// `sigmoid_q15(sat32(z 2^l))` for `l <= 18` (see [`tanh_pre`]): `z 2^l / 2` is `z 2^(l - 1)` for `l >= 1`, and
/// `z >> 1` for `l = 0`; a saturated `z 2^l` saturates both.
#[cfg(test)]
#[inline(always)]
pub fn sigmoid_pre(z: i32, l: u32) -> i16 {
    Gate::for_sigmoid(l).sigmoid(z) as i16
}

/// `TANH_Q15` with one more entry of 32767 (its last value), for the clamped read of [`Gate::tanh`]. (Built at
/// compile time: an index out of range would be a compile error, never a panic.)
#[allow(clippy::indexing_slicing)]
static TANH_PAD: [i16; TANH_Q15.len() + 1] = {
    let mut t = [i16::MAX; TANH_Q15.len() + 1];
    let mut k = 0;
    while k < TANH_Q15.len() {
        t[k] = TANH_Q15[k];
        k += 1;
    }
    t
};

/// The table reading of [`tanh_pre`] and `sigmoid_pre` (the tests' reference) for the pre-activations of one layer (`l` fixed), its
/// shifts worked out once: `tanh` of `z >> pre` with `sh` bits below the table step.
#[derive(Clone, Copy, Debug)]
pub struct Gate {
    pre: u32,
    sh: u32,
    mask: u32,
    half: i32,
}

impl Gate {
    fn with(pre: u32, sh: u32) -> Gate {
        Gate { pre, sh, mask: (1 << sh) - 1, half: (1 << sh) >> 1 }
    }

    /// The reading of [`tanh_pre`] at `l`.
    #[inline(always)]
    pub fn for_tanh(l: u32) -> Gate {
        Gate::with(0, 18u32.saturating_sub(l))
    }

    /// The reading of `sigmoid_pre` at `l`: tanh of half the pre-activation.
    #[inline(always)]
    pub fn for_sigmoid(l: u32) -> Gate {
        if l == 0 { Gate::with(1, 18) } else { Gate::with(0, 19u32.saturating_sub(l)) }
    }

    /// tanh of `z >> pre`, Q15 in [-32767, 32767] (odd: the table read at `|z|`).
    #[inline(always)]
    pub fn tanh(self, z: i32) -> i32 {
        let z = z >> self.pre;
        let a = z.unsigned_abs();
        // Beyond the table (index 512 and up) both entries read are 32767 (the padded copy's last two), so the
        // interpolation gives 32767 whatever the remainder: one clamp instead of a branch and two checks.
        let idx = ((a >> self.sh) as usize).min(TANH_Q15.len() - 1);
        let (y0, y1) = match (TANH_PAD.get(idx), TANH_PAD.get(idx + 1)) {
            (Some(&y0), Some(&y1)) => (i32::from(y0), i32::from(y1)),
            _ => (i32::from(i16::MAX), i32::from(i16::MAX)),
        };
        // |y1 - y0| <= 512 and the remainder is below 2^18: the product fits i32.
        let rem = (a & self.mask) as i32;
        let y = y0 + (((y1 - y0) * rem + self.half) >> self.sh);
        if z < 0 { -y } else { y }
    }

    /// `(2^15 + tanh(z >> pre)) / 2`, Q15 in [0, 32767]: the logistic function with [`Gate::for_sigmoid`].
    #[inline(always)]
    pub fn sigmoid(self, z: i32) -> i32 {
        (32768 + self.tanh(z)) >> 1
    }
}

/// `sat32(z 2^l)`.
#[inline(always)]
pub fn shl_sat32(z: i32, l: u32) -> i32 {
    if l >= 31 {
        return if z > 0 {
            i32::MAX
        } else if z < 0 {
            i32::MIN
        } else {
            0
        };
    }
    let lim = i32::MAX >> l;
    if z > lim {
        i32::MAX
    } else if z < !lim {
        i32::MIN
    } else {
        z << l
    }
}

/// `log2(e)` in Q30.
const LOG2E_Q30: i64 = 1_549_082_005;
/// `ln(2)` in Q30.
const LN2_Q30: i64 = 744_261_118;

/// `exp(d)` for `d <= 0` in Q24, as a Q30 probability: `2^-(d log2 e)` with the fraction's power of two from
/// `EXP2_NEG_Q30` (steps of 1/64, interpolated) and the integer part a rounding shift. 0 below -24 (exp(-24) is
/// under half a Q30 step); `d > 0` is treated as 0. Max error: 2e-5 relative plus one Q30 step.
#[inline]
pub fn exp_q30(d: i64) -> i32 {
    if d >= 0 {
        return 1 << P_FRAC;
    }
    if d < -(24i64 << Z_FRAC) {
        return 0;
    }
    // t = -d * log2(e) in Q24 (|d| < 2^29, so the product is below 2^60).
    let t = round_shift(-d * LOG2E_Q30, 30);
    let k = (t >> Z_FRAC) as u32;
    let f = t & ((1 << Z_FRAC) - 1);
    let idx = (f >> 18) as usize;
    let frac = lerp(&EXP2_NEG_Q30, idx, f & 0x3_FFFF, 18);
    sat_i32(round_shift(frac, k))
}

/// `ln(s / 2^30)` in Q24 for a Q30 sum `s >= 2^30`: `log2` from the position of the leading one and the table
/// `LOG2_1P_Q24` (steps of 1/64 of the mantissa, interpolated), times `ln 2`. Max error: 3.2e-5.
#[inline]
pub fn ln_q24(s: u64) -> i64 {
    let s = s.max(1 << P_FRAC);
    let msb = 63 - s.leading_zeros();
    // The 24 bits below the leading one (msb >= 30 > 24).
    let frac24 = ((s >> (msb - 24)) & ((1 << 24) - 1)) as i64;
    let idx = (frac24 >> 18) as usize;
    let log2m = lerp(&LOG2_1P_Q24, idx, frac24 & 0x3_FFFF, 18);
    let log2s = (i64::from(msb - P_FRAC) << Z_FRAC) + log2m;
    round_shift(log2s * LN2_Q30, 30)
}

/// Log-softmax of Q24 logits, in Q16 nats: `lp_i = (z_i - max) - ln(sum_j exp(z_j - max))`, each term by
/// [`exp_q30`] and [`ln_q24`], the sum exact in u64, the result rounded from Q24 to Q16 and saturated.
pub fn log_softmax_q16(z: &[i32], lp: &mut [i32]) {
    let max = z.iter().copied().max().unwrap_or(0);
    let mut sum = 0u64;
    for &zi in z {
        sum += exp_q30(i64::from(zi) - i64::from(max)) as u64;
    }
    let ln_sum = ln_q24(sum);
    for (out, &zi) in lp.iter_mut().zip(z) {
        let d = i64::from(zi) - i64::from(max) - ln_sum;
        *out = sat_i32(round_shift(d, Z_FRAC - LP_FRAC));
    }
}

/// The probability (Q30) of a Q16 log-probability.
#[inline]
pub fn prob_q30(lp: i32) -> i32 {
    exp_q30(i64::from(lp) << (Z_FRAC - LP_FRAC))
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used, clippy::cast_precision_loss)]
mod tests {
    use super::*;

    #[test]
    fn tables_follow_their_formulas() {
        for (k, &t) in TANH_Q15.iter().enumerate() {
            let exact = (libm::tanh(k as f64 / 64.0) * 32768.0).round().min(32767.0);
            assert_eq!(f64::from(t), exact, "tanh entry {k}");
        }
        for (j, &t) in EXP2_NEG_Q30.iter().enumerate() {
            assert_eq!(f64::from(t), (libm::exp2(-(j as f64) / 64.0) * 1073741824.0).round(), "exp2 entry {j}");
        }
        for (j, &t) in LOG2_1P_Q24.iter().enumerate() {
            assert_eq!(f64::from(t), (libm::log2(1.0 + j as f64 / 64.0) * 16777216.0).round(), "log2 entry {j}");
        }
    }

    #[test]
    fn rounding_shift_by_hand() {
        assert_eq!(round_shift(5, 1), 3); // 2.5 -> 3
        assert_eq!(round_shift(-5, 1), -2); // -2.5 -> -2 (ties toward +inf)
        assert_eq!(round_shift(7, 2), 2); // 1.75 -> 2
        assert_eq!(round_shift(-7, 2), -2);
        assert_eq!(round_shift(9, 0), 9);
        assert_eq!(round_shift(i64::MAX, 63), 0);
        assert_eq!(sat_i16(40_000), i16::MAX);
        assert_eq!(sat_i16(-40_000), i16::MIN);
        assert_eq!(sat_i32(i64::MAX), i32::MAX);
    }

    /// Sweeps the activations over their whole input range (every 2^10-th Q24 value and the extremes).
    #[test]
    fn activation_errors_are_bounded() {
        let mut worst_tanh = 0f64;
        let mut worst_sig = 0f64;
        let mut z = i32::MIN;
        loop {
            let x = f64::from(z) / 16_777_216.0;
            worst_tanh = worst_tanh.max((f64::from(tanh_q15(z)) / 32768.0 - libm::tanh(x)).abs());
            worst_sig = worst_sig.max((f64::from(sigmoid_q15(z)) / 32768.0 - 1.0 / (1.0 + libm::exp(-x))).abs());
            match z.checked_add(1 << 10) {
                Some(n) => z = n,
                None => break,
            }
        }
        for z in [i32::MAX, i32::MIN, 0, 1, -1] {
            let x = f64::from(z) / 16_777_216.0;
            worst_tanh = worst_tanh.max((f64::from(tanh_q15(z)) / 32768.0 - libm::tanh(x)).abs());
        }
        assert!(worst_tanh <= 5e-5, "tanh max error {worst_tanh}");
        assert!(worst_sig <= 5e-5, "sigmoid max error {worst_sig}");
        assert_eq!(tanh_q15(0), 0);
        assert_eq!(sigmoid_q15(0), 16384);
        assert_eq!(tanh_q15(i32::MAX), 32767);
        assert_eq!(tanh_q15(i32::MIN), -32767);
    }

    #[test]
    fn exp_and_ln_errors_are_bounded() {
        let mut worst_exp = 0f64;
        let mut d = -(25i64 << 24);
        while d <= 0 {
            let exact = libm::exp(d as f64 / 16_777_216.0);
            let got = f64::from(exp_q30(d)) / 1073741824.0;
            // Relative error beyond the absolute resolution of Q30 (one step, 9.3e-10).
            let err = ((got - exact).abs() - 1.0 / 1073741824.0).max(0.0) / exact;
            worst_exp = worst_exp.max(err);
            d += 997;
        }
        assert!(worst_exp <= 2e-5, "exp max relative error {worst_exp}");
        assert_eq!(exp_q30(0), 1 << 30);
        assert_eq!(exp_q30(-(30i64 << 24)), 0);
        let mut worst_ln = 0f64;
        let mut s: u64 = 1 << 30;
        while s < 64u64 << 30 {
            let exact = libm::log(s as f64 / 1073741824.0);
            worst_ln = worst_ln.max((ln_q24(s) as f64 / 16_777_216.0 - exact).abs());
            s += 1_234_567;
        }
        assert!(worst_ln <= 3.2e-5, "ln max error {worst_ln}");
        assert_eq!(ln_q24(1 << 30), 0);
        assert_eq!(ln_q24(2 << 30), 11_629_080); // round(ln 2 * 2^24)
    }

    #[test]
    fn log_softmax_against_f64() {
        let logits = [1.5f64, -0.25, 0.0, 3.0, -7.5];
        let z: [i32; 5] = core::array::from_fn(|i| (logits[i] * 16_777_216.0) as i32);
        let mut lp = [0i32; 5];
        log_softmax_q16(&z, &mut lp);
        let lse = libm::log(logits.iter().map(|&x| libm::exp(x - 3.0)).sum::<f64>()) + 3.0;
        for (i, &x) in logits.iter().enumerate() {
            let got = f64::from(lp[i]) / 65536.0;
            assert!((got - (x - lse)).abs() < 1e-4, "{i}: {got} vs {}", x - lse);
        }
        let total: i64 = lp.iter().map(|&l| i64::from(prob_q30(l))).sum();
        assert!((total - (1 << 30)).abs() < 1 << 14, "probabilities sum to {total}");
    }
}
