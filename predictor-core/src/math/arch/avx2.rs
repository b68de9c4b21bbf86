//! The x86-64 kernels for AVX2 builds (the workspace builds for `x86-64-v3`), with explicit vector instructions.
//!
//! The operations are exactly those of the portable code in `crate::math::dot` and `crate::math::scalar`, so the results are the same bits:
//! - the block of eight rows: two rows per 256-bit accumulator (row `2k` in the low half, `2k + 1` in the high half),
//!   lane `l` of each half taking `acc + w * x` for element `l` of every chunk of four, in chunk order (VMULPS then
//!   VADDPS: no fused multiply-add); the tail of one to three elements by masked loads, whose zero lanes add `+-0` to
//!   lanes that cannot be `-0` (a lane starts at `+0`, and a sum is `-0` only when both terms are), so they stay as
//!   they are; then `(acc[0] + acc[1]) + (acc[2] + acc[3])` per row by two horizontal additions (VHADDPS adds
//!   adjacent lanes) and an interleave that puts the rows in order.
//! - the gate functions: `crate::math::scalar::cubic_piece` eight elements at a time, each piece's four coefficients read as two
//!   64-bit pairs by gathers. The index is computed in the float domain (`clamp(t - 1.5 * 2^23, -128, 127)`),
//!   which equals the portable code's clamped difference of bit patterns for every finite input; for NaN and
//!   infinite inputs the fraction is NaN and the result NaN whichever entry is read (the index only has to stay in
//!   the table, which the clamp guarantees).
//!
//! - the column-major product ([`matvec_columns`], for the decoder's copies in `crate::columns`): eight rows per
//!   vector, each row's four partial sums in four accumulators, one broadcast input element per column.
//!
//! Why (`unsafe`: the intrinsics read through raw pointers): measured with `perf` on the no-END worst-case predict
//! (78 decoder steps), the portable eight-row kernel spent more time on the row bookkeeping and the lane sums
//! (shuffles) than on the products, and the gate functions, whose table the compiler reads with scalar loads, took
//! 28 % of the time; with the row-major block kernel the decoder's 80 x 20 recurrent product took 1 677
//! instructions (callgrind), the column-major one about 840.

use core::arch::x86_64::*;

/// Rows per block of [`matvec_blocks`].
const BLOCK: usize = 8;

/// The mask of the first `t` of four lanes.
#[inline(always)]
fn tail_mask(t: usize) -> __m128i {
    let m = |k: usize| if k < t { -1i32 } else { 0 };
    // SAFETY: `_mm_setr_epi32` only builds a register; it is unsafe only through the target feature, which the
    // build enables (this module exists only with AVX2).
    unsafe { _mm_setr_epi32(m(0), m(1), m(2), m(3)) }
}

/// The eight dot products of the rows at `w` (eight rows of `cols` f32, one after the other) with `x`.
///
/// # Safety
/// `w` must be valid for `8 cols` reads and `x` for `cols` reads.
#[inline(always)]
unsafe fn block8(w: *const f32, cols: usize, x: *const f32) -> [f32; 8] {
    let (n, t) = (cols / 4, cols % 4);
    // SAFETY: every load below reads within the eight rows (`w + r cols + [0, cols)`) or `x[0, cols)`: chunk `c < n`
    // reads elements `4c..4c + 4 <= cols`, the masked tail reads only the `t` lanes of elements `4n..cols`.
    unsafe {
        let row = |r: usize| w.add(r * cols);
        let mut acc = [_mm256_setzero_ps(); 4];
        for c in 0..n {
            let xv = _mm256_broadcast_ps(&_mm_loadu_ps(x.add(4 * c)));
            for (k, a) in acc.iter_mut().enumerate() {
                let wv = _mm256_loadu2_m128(row(2 * k + 1).add(4 * c), row(2 * k).add(4 * c));
                *a = _mm256_add_ps(*a, _mm256_mul_ps(wv, xv));
            }
        }
        if t > 0 {
            let mask = tail_mask(t);
            let xt = _mm_maskload_ps(x.add(4 * n), mask);
            let xv = _mm256_set_m128(xt, xt);
            for (k, a) in acc.iter_mut().enumerate() {
                let lo = _mm_maskload_ps(row(2 * k).add(4 * n), mask);
                let hi = _mm_maskload_ps(row(2 * k + 1).add(4 * n), mask);
                *a = _mm256_add_ps(*a, _mm256_mul_ps(_mm256_set_m128(hi, lo), xv));
            }
        }
        // Low halves: rows 0, 2, 4, 6; high halves: rows 1, 3, 5, 7.
        let h1 = _mm256_hadd_ps(acc[0], acc[1]);
        let h2 = _mm256_hadd_ps(acc[2], acc[3]);
        let h = _mm256_hadd_ps(h1, h2);
        let (even, odd) = (_mm256_castps256_ps128(h), _mm256_extractf128_ps::<1>(h));
        let mut out = [0.0f32; 8];
        _mm_storeu_ps(out.as_mut_ptr(), _mm_unpacklo_ps(even, odd));
        _mm_storeu_ps(out.as_mut_ptr().add(4), _mm_unpackhi_ps(even, odd));
        out
    }
}

/// `out[r] = dot(w[r], x)` (or `out[r] + dot(w[r], x)` when `add`) for the rows in whole blocks of eight
/// (`cols = x.len()` columns); returns the number of rows done (the caller does the rest).
#[inline(always)]
pub(super) fn matvec_blocks(w: &[f32], cols: usize, x: &[f32], out: &mut [f32], add: bool) -> usize {
    if cols == 0 || x.len() < cols {
        return 0;
    }
    let mut done = 0;
    for (block, o) in w.chunks_exact((BLOCK * cols).max(1)).zip(out.chunks_exact_mut(BLOCK)) {
        // SAFETY: `block` holds exactly `8 cols` f32 (chunks_exact) and `x` at least `cols` (checked above).
        let v = unsafe { block8(block.as_ptr(), cols, x.as_ptr()) };
        for (o, v) in o.iter_mut().zip(v) {
            crate::math::order::put(o, v, add);
        }
        done += BLOCK;
    }
    done
}

/// `crate::math::scalar::cubic_piece` of eight elements `x`, each with its own scale (8 for the sigmoid, 16 for tanh) and table
/// (`first`: the index of its table's first entry in `GATE_CUBICS`, 0 for the sigmoid's, 256 for tanh's).
///
/// # Safety
/// Every lane of `first` must be 0 or 256.
#[inline(always)]
unsafe fn pieces8(x: __m256, scale: __m256, first: __m256i) -> __m256 {
    let table = crate::math::scalar::GATE_CUBICS.as_ptr().cast::<f32>();
    // SAFETY: each gather reads the 8 bytes at `table + 16 e` or `table + 16 e + 8` (entry e's two coefficient pairs)
    // for `e = first + clamp(..) + 128`, within 0..512 (the clamp bounds the second term to 0..=255 and the caller
    // `first` to 0 or 256), inside GATE_CUBICS's 8 192 bytes (an unaligned 64-bit read is allowed to gathers).
    unsafe {
        let shift = _mm256_set1_ps(12_582_912.0);
        let (lo, hi) = (_mm256_set1_ps(-128.0), _mm256_set1_ps(127.0));
        let order = _mm256_setr_epi32(0, 1, 4, 5, 2, 3, 6, 7);
        let y = _mm256_mul_ps(x, scale);
        let t = _mm256_add_ps(y, shift);
        let n = _mm256_sub_ps(t, shift);
        let f = _mm256_sub_ps(y, n);
        // max/min return their second operand (the bound) for a NaN: the index stays in the table.
        let i = _mm256_cvttps_epi32(_mm256_min_ps(_mm256_max_ps(n, lo), hi));
        // Entry e's coefficients as two 64-bit pairs, (c0, c1) and (c2, c3), at pair indices 2e and 2e + 1 (the
        // scale is 8 bytes): four gathers of four pairs instead of four of eight floats. The entries are gathered in
        // the order 0, 1, 4, 5 and 2, 3, 6, 7, so that one shuffle per coefficient puts them back in element order.
        let e = _mm256_add_epi32(_mm256_add_epi32(i, _mm256_set1_epi32(128)), first);
        let k = _mm256_permutevar8x32_epi32(_mm256_slli_epi32::<1>(e), order);
        let (k_a, k_b) = (_mm256_castsi256_si128(k), _mm256_extracti128_si256::<1>(k));
        let p01_a = _mm256_castpd_ps(_mm256_i32gather_pd::<8>(table.cast::<f64>(), k_a));
        let p01_b = _mm256_castpd_ps(_mm256_i32gather_pd::<8>(table.cast::<f64>(), k_b));
        let p23_a = _mm256_castpd_ps(_mm256_i32gather_pd::<8>(table.add(2).cast::<f64>(), k_a));
        let p23_b = _mm256_castpd_ps(_mm256_i32gather_pd::<8>(table.add(2).cast::<f64>(), k_b));
        let c0 = _mm256_shuffle_ps::<0b10_00_10_00>(p01_a, p01_b);
        let c1 = _mm256_shuffle_ps::<0b11_01_11_01>(p01_a, p01_b);
        let c2 = _mm256_shuffle_ps::<0b10_00_10_00>(p23_a, p23_b);
        let c3 = _mm256_shuffle_ps::<0b11_01_11_01>(p23_a, p23_b);
        let p = _mm256_add_ps(c2, _mm256_mul_ps(f, c3));
        let p = _mm256_add_ps(c1, _mm256_mul_ps(f, p));
        _mm256_add_ps(c0, _mm256_mul_ps(f, p))
    }
}

/// `v[i] = sigmoid(v[i])` (`TANH`: `tanh(v[i])`) for every element: eight at a time by gathers, the rest one by one.
#[inline(always)]
pub(super) fn cubics<const TANH: bool>(v: &mut [f32]) {
    let (chunks, rest) = v.as_chunks_mut::<8>();
    // SAFETY: `first` is 256 or 0 in every lane; the loads and stores touch exactly one chunk of `v`.
    unsafe {
        let scale = _mm256_set1_ps(if TANH { 16.0 } else { 8.0 });
        let first = _mm256_set1_epi32(if TANH { 256 } else { 0 });
        for c in chunks.iter_mut() {
            _mm256_storeu_ps(c.as_mut_ptr(), pieces8(_mm256_loadu_ps(c.as_ptr()), scale, first));
        }
    }
    for x in rest.iter_mut() {
        *x = if TANH { crate::math::scalar::tanh(*x) } else { crate::math::scalar::sigmoid(*x) };
    }
}

/// An LSTM's gate functions over its pre-activations `z` (blocks i, f, g, o of `h` each): tanh on the g block, the
/// sigmoid elsewhere, eight elements at a time whatever block they are in (each lane with its function's scale and
/// table), the rest one by one. The same values as [`cubics`] block by block, without a partial vector at each
/// block's end.
#[inline(always)]
pub(super) fn gates(z: &mut [f32], h: usize) {
    let (g_lo, g_hi) = (2 * h, 3 * h);
    let (chunks, rest) = z.as_chunks_mut::<8>();
    let done = 8 * chunks.len();
    let (Ok(lo), Ok(hi)) = (i32::try_from(g_lo), i32::try_from(g_hi)) else { return };
    // SAFETY: `first` is 256 or 0 in every lane (a comparison mask and 256); the loads and stores touch exactly one
    // chunk of `z`.
    unsafe {
        let lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
        let (lo, hi) = (_mm256_set1_epi32(lo - 1), _mm256_set1_epi32(hi));
        let (eight, sixteen, tanh_first) = (_mm256_set1_ps(8.0), _mm256_set1_ps(16.0), _mm256_set1_epi32(256));
        let mut at = _mm256_setzero_si256();
        for c in chunks.iter_mut() {
            let index = _mm256_add_epi32(at, lane);
            let is_g = _mm256_and_si256(_mm256_cmpgt_epi32(index, lo), _mm256_cmpgt_epi32(hi, index));
            let scale = _mm256_blendv_ps(eight, sixteen, _mm256_castsi256_ps(is_g));
            let first = _mm256_and_si256(is_g, tanh_first);
            _mm256_storeu_ps(c.as_mut_ptr(), pieces8(_mm256_loadu_ps(c.as_ptr()), scale, first));
            at = _mm256_add_epi32(at, _mm256_set1_epi32(8));
        }
    }
    for (j, x) in rest.iter_mut().enumerate() {
        let index = done + j;
        *x = if (g_lo..g_hi).contains(&index) {
            crate::math::scalar::tanh(*x)
        } else {
            crate::math::scalar::sigmoid(*x)
        };
    }
}

/// `out[r] = dot(w[r], x) + bias[r]` for every row of `out` (a multiple of eight), from the column-major `wt`
/// (column `j`, the `out.len()` values `w[r][j]`, at `j * out.len()`): the rows across the lanes, so no lane sums,
/// up to three blocks of eight rows per pass (twelve accumulators, a broadcast input and a product fill fourteen of
/// the sixteen vector registers).
/// The same operations as the row-major products: row `r`'s four partial sums take `w[r][j] * x[j]` for `j` in
/// order, `j` into sum `j % 4` (whole chunks of four, then the tail), then `(s0 + s1) + (s2 + s3)`, then the bias.
/// Nothing is written when a length does not fit (`wt` shorter than `out.len() * x.len()`, `bias` than `out`, or a
/// row count that is not a multiple of eight).
#[inline(always)]
pub(super) fn matvec_columns(wt: &[f32], x: &[f32], bias: &[f32], out: &mut [f32]) {
    let rows = out.len();
    if !rows.is_multiple_of(BLOCK) || bias.len() < rows || wt.len() < rows * x.len() {
        return;
    }
    let mut at = 0;
    while at < rows {
        // SAFETY: the pass reads `wt[j * rows + at ..][.. 8 NB]` for `j < x.len()`, `bias[at..][..8 NB]` and writes
        // `out[at..][..8 NB]`, all within the lengths checked above (`at + 8 NB <= rows`).
        unsafe {
            let (wt, b, o) = (wt.as_ptr().add(at), bias.as_ptr().add(at), out.as_mut_ptr().add(at));
            if at + 3 * BLOCK <= rows {
                columns_pass::<3>(wt, rows, x, b, o);
                at += 3 * BLOCK;
            } else if at + 2 * BLOCK <= rows {
                columns_pass::<2>(wt, rows, x, b, o);
                at += 2 * BLOCK;
            } else {
                columns_pass::<1>(wt, rows, x, b, o);
                at += BLOCK;
            }
        }
    }
}

/// `NB` blocks of eight rows of [`matvec_columns`] from `wt` (the first of the rows in column 0; a column every
/// `stride` values).
///
/// # Safety
/// `wt` must be valid for reads of `8 NB` values at `j * stride` for every `j < x.len()`, `bias` for `8 NB` reads and
/// `out` for `8 NB` writes.
#[inline(always)]
unsafe fn columns_pass<const NB: usize>(wt: *const f32, stride: usize, x: &[f32], bias: *const f32, out: *mut f32) {
    // SAFETY: the reads and writes are those the caller guarantees.
    unsafe {
        let mut acc = [[_mm256_setzero_ps(); 4]; NB];
        let (chunks, tail) = x.as_chunks::<4>();
        let mut col = wt;
        // Element j of x into partial sum j % 4 of each block: whole chunks of four, then the tail.
        let mut column = |l: usize, xj: f32| {
            let xv = _mm256_set1_ps(xj);
            for (k, a) in acc.iter_mut().enumerate() {
                if let Some(a) = a.get_mut(l) {
                    *a = _mm256_add_ps(*a, _mm256_mul_ps(_mm256_loadu_ps(col.add(BLOCK * k)), xv));
                }
            }
            col = col.add(stride);
        };
        for xs in chunks {
            for (l, &xj) in xs.iter().enumerate() {
                column(l, xj);
            }
        }
        for (l, &xj) in tail.iter().enumerate() {
            column(l, xj);
        }
        for (k, [a0, a1, a2, a3]) in acc.into_iter().enumerate() {
            let s = _mm256_add_ps(_mm256_add_ps(a0, a1), _mm256_add_ps(a2, a3));
            _mm256_storeu_ps(out.add(BLOCK * k), _mm256_add_ps(s, _mm256_loadu_ps(bias.add(BLOCK * k))));
        }
    }
}
