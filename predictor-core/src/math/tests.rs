//! The kernels against their documented order and the scalar functions against their error bounds.
#![allow(clippy::indexing_slicing, clippy::unwrap_used)]

use super::*;

#[test]
fn dot_follows_the_documented_order() {
    // 11 elements: lanes 0..2 get three terms, lane 3 two.
    let a: [f32; 11] = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0];
    let b: [f32; 11] = [0.5, -1.0, 0.25, 2.0, -0.5, 1.5, 3.0, -2.0, 1.0, 1.0, 1.0];
    // products 0.5 -2 0.75 8 -2.5 9 21 -16 9 10 11; lanes: 0: 0.5-2.5+9 = 7, 1: -2+9+10 = 17,
    // 2: 0.75+21+11 = 32.75, 3: 8-16 = -8; (7+17) + (32.75-8) = 48.75
    assert_eq!(dot(&a, &b), 48.75);
    let mut out = [0.0f32; 5];
    // matvec keeps the order: five rows (a block of four and one left over), each equal to dot bit for bit.
    let w: [f32; 55] = core::array::from_fn(|k| (k as f32 * 0.37).sin() * 1e3);
    matvec(&w, 11, &a, &mut out);
    for (r, o) in out.iter().enumerate() {
        assert_eq!(o.to_bits(), dot(&w[r * 11..(r + 1) * 11], &a).to_bits());
    }
    assert_eq!(dot(&[], &[]), 0.0);
}

/// Every target kernel (eight-row AVX blocks on x86-64, VFP blocks on the Cortex-M4F, the portable ones
/// elsewhere) against [`dot`] row by row, for every shape up to 40 x 40 (tails, partial blocks), plain and added.
#[test]
fn matvec_kernels_equal_dot_for_every_shape() {
    let mut s = 7u32;
    let mut next = || {
        s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        ((s >> 8) as f32 / (1u32 << 24) as f32 - 0.5) * 4.0
    };
    let w: [f32; 1600] = core::array::from_fn(|_| next());
    let x: [f32; 40] = core::array::from_fn(|_| next());
    for rows in 1..=40 {
        for cols in 1..=40 {
            let (w, x) = (&w[..rows * cols], &x[..cols]);
            let mut out = [0.0f32; 40];
            matvec(w, cols, x, &mut out[..rows]);
            let mut added = [1.5f32; 40];
            matvec_add(w, cols, x, &mut added[..rows]);
            for r in 0..rows {
                let d = dot(&w[r * cols..(r + 1) * cols], x);
                assert_eq!(out[r].to_bits(), d.to_bits(), "{rows} x {cols}, row {r}");
                assert_eq!(added[r].to_bits(), (1.5 + d).to_bits(), "{rows} x {cols}, row {r} (add)");
            }
        }
    }
}

/// The slice loops (vectorised or assembly) against the scalar functions, element by element, over a sweep and
/// the special values, for lengths that leave every remainder.
#[test]
fn gate_loops_equal_the_scalar_functions() {
    let mut xs = [0.0f32; 1000];
    for (k, x) in xs.iter_mut().enumerate() {
        *x = (k as f32 - 500.0) * 0.037;
    }
    let special = [0.0, -0.0, 1e-40, -1e-40, 15.9, -15.9, 1e30, -1e30, 3e38, -3e38, f32::INFINITY, f32::NAN];
    xs[..special.len()].copy_from_slice(&special);
    for len in [1usize, 7, 8, 9, 17, 1000] {
        let (mut s, mut t) = (xs, xs);
        sigmoid_in_place(&mut s[..len]);
        tanh_in_place(&mut t[..len]);
        for k in 0..len {
            assert_eq!(s[k].to_bits(), sigmoid(xs[k]).to_bits(), "sigmoid({})", xs[k]);
            assert_eq!(t[k].to_bits(), tanh(xs[k]).to_bits(), "tanh({})", xs[k]);
        }
    }
}

/// The gate block's pass against the scalar functions (tanh on the third quarter, the sigmoid elsewhere), for
/// every hidden size up to the capacity: blocks that do and do not end on a vector boundary.
#[test]
fn gate_block_equals_the_scalar_functions() {
    let special = [0.0, -0.0, 1e-40, -1e-40, 15.9, -15.9, 1e30, -1e30, 3e38, -3e38, f32::INFINITY, f32::NAN];
    for h in 1..=crate::capacity::MAX_HIDDEN {
        let z: [f32; 4 * crate::capacity::MAX_HIDDEN] = core::array::from_fn(|k| match k % 29 {
            j if j < special.len() => special[j],
            j => (j as f32 - 20.0) * (0.7 + k as f32 * 0.01),
        });
        let mut g = z;
        gates_in_place(&mut g[..4 * h], h);
        for k in 0..4 * h {
            let want = if (2 * h..3 * h).contains(&k) { tanh(z[k]) } else { sigmoid(z[k]) };
            assert_eq!(g[k].to_bits(), want.to_bits(), "h {h}, element {k} ({})", z[k]);
        }
        assert!(g[4 * h..].iter().zip(&z[4 * h..]).all(|(a, b)| a.to_bits() == b.to_bits()), "beyond, h {h}");
    }
}

#[test]
fn dot_order_is_observable_and_kept() {
    // Terms chosen so that the naive left-to-right sum differs from the lane order.
    let big = 1.0e8f32;
    let a = [big, 1.0, -big, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    let b = [1.0f32; 9];
    // Left-to-right: ((1e8 + 1) - 1e8) + 1 + 1 = 0 + 2 = 2 (1e8 + 1 rounds to 1e8).
    let naive: f32 = a.iter().zip(&b).fold(0.0, |s, (x, y)| s + x * y);
    assert_eq!(naive, 2.0);
    // Lanes: l0 = (1e8 + 0) + 1 = 1e8, l1 = 1, l2 = -1e8, l3 = 1 -> (1e8 + 1) + (-1e8 + 1) = 1e8 - 1e8 = 0.
    assert_eq!(dot(&a, &b), 0.0);
}

#[test]
fn sigmoid_and_tanh_reference_values() {
    assert_eq!(sigmoid(0.0), 0.5);
    assert_eq!(sigmoid(-200.0), 0.0);
    assert_eq!(sigmoid(-16.0), 0.0);
    // Around -1.5 * 2^23, where y + 1.5 * 2^23 changes sign.
    assert_eq!(sigmoid(-12_582_913.0 / 8.0), 0.0);
    assert_eq!(sigmoid(-1e30), 0.0);
    assert_eq!(sigmoid(200.0), 1.0);
    assert_eq!(tanh(-9.0), -1.0);
    assert_eq!(tanh(1e30), 1.0);
    assert!(sigmoid(f32::NAN).is_nan() && tanh(f32::INFINITY).is_nan());
    assert!((sigmoid(1.0) as f64 - 1.0 / (1.0 + (-1.0f64).exp())).abs() < 1e-7);
    assert_eq!(tanh(0.0), 0.0);
    assert!((tanh(0.5) as f64 - 0.5f64.tanh()).abs() < 1e-7);
}

/// Every 257th f32 bit pattern (all signs and exponents, about 16.7 million inputs) and every f32 in [-1, 1]
/// with a 12-bit stride of the mantissa: the bound holds and the result is within [-1, 1].
#[test]
fn exp_and_sigmoid_error_bounds_hold() {
    let ulps = |a: f32, b: f32| (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs() as u32;
    let (lo, hi) = (EXP_MIN_ARG.to_bits(), EXP_MAX_ARG.to_bits());
    let mut worst = 0u32;
    // Positive arguments up to EXP_MAX_ARG, negative ones down to EXP_MIN_ARG (sign bit set: larger bits).
    for bits in (0..=hi).step_by(64).chain((0x8000_0000u32..=lo).step_by(64)) {
        let x = f32::from_bits(bits);
        worst = worst.max(ulps(exp(x), libm::expf(x)));
    }
    assert!(worst <= EXP_MAX_ULP, "exp: {worst} ulp");
    assert_eq!(exp(0.0), 1.0);
    assert_eq!(exp(1000.0), exp(EXP_MAX_ARG));
    assert!(exp(-1000.0) > 0.0 && exp(-1000.0).is_normal());
    let mut worst = 0.0f32;
    let mut check = |x: f32| {
        if x.is_nan() || x.abs() >= 2f32.powi(125) {
            assert!(sigmoid(x).is_nan(), "sigmoid({x})");
        } else if x.is_finite() {
            let ours = sigmoid(x);
            assert!((0.0..=1.0).contains(&ours), "sigmoid({x}) = {ours}");
            worst = worst.max((ours - 1.0 / (1.0 + libm::expf(-x))).abs());
        }
    };
    for bits in (0..=u32::MAX).step_by(257) {
        check(f32::from_bits(bits));
    }
    // Densely over the pieces: every 2^-16 in [-17, 17].
    for k in -(17i32 << 16)..=(17 << 16) {
        check(k as f32 / (1 << 16) as f32);
    }
    assert!(worst <= SIGMOID_MAX_ABS_ERROR, "sigmoid: {worst:e}");
    assert!(worst > 0.0);
}

#[test]
fn tanh_error_bound_holds_over_the_whole_range() {
    let mut worst = 0.0f32;
    let mut check = |x: f32| {
        if x.is_nan() || x.abs() >= 2f32.powi(124) {
            assert!(tanh(x).is_nan(), "tanh({x})");
            return;
        }
        let ours = tanh(x);
        // Odd, exactly: the table's negative pieces mirror the positive ones.
        assert_eq!(tanh(-x).to_bits(), (-ours).to_bits() & !(u32::from(ours == 0.0) << 31), "tanh(-{x})");
        let err = (ours - libm::tanhf(x)).abs();
        assert!((-1.0..=1.0).contains(&ours), "tanh({x}) = {ours}");
        worst = worst.max(err);
    };
    for bits in (0..=u32::MAX).step_by(257) {
        check(f32::from_bits(bits));
    }
    for k in -(9i32 << 16)..=(9 << 16) {
        check(k as f32 / (1 << 16) as f32);
    }
    assert!(worst <= TANH_MAX_ABS_ERROR, "max error {worst:e}");
    assert!(worst > 0.0);
}

#[test]
fn log_softmax_normalises() {
    let mut z = [1.0f32, 2.0, 3.0];
    log_softmax(&mut z);
    let s: f64 = z.iter().map(|&v| (v as f64).exp()).sum();
    assert!((s - 1.0).abs() < 1e-6);
    // log(e^1 + e^2 + e^3) = 3.40760596
    assert!((z[2] as f64 - (3.0 - 3.407_605_964_4)).abs() < 1e-6);
    let mut p = [0.0f32, 0.0];
    softmax(&mut p);
    assert_eq!(p, [0.5, 0.5]);
}

#[test]
fn log_softmax_of_large_tied_logits_keeps_the_normaliser() {
    // Found by fuzzing the model loader: with m = 1e26, m + ln 2 rounds to m, so both tied maxima got
    // log-probability 0 and two beams probability 1 each.
    let mut z = [1e26f32, 1e26, -3.0];
    log_softmax(&mut z);
    assert_eq!(z[0], -core::f32::consts::LN_2);
    assert_eq!(z[1], -core::f32::consts::LN_2);
    assert_eq!(z[2], -1e26);
    let mut p = [-5e30f32, 2e9, 2e9];
    softmax(&mut p);
    assert_eq!(p[1..], [0.5, 0.5]);
    assert!(p[0] < 1e-37, "exp's floor, not a probability: {}", p[0]);
}
