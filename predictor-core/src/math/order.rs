//! The dot product's order of operations and the primitives every matrix kernel builds it from (a leaf: the
//! target kernels in [`super::arch`] use these).

/// Number of interleaved partial sums in [`dot`].
///
/// Four independent accumulators fill one x86-64 SSE2 vector register and give the Cortex-M4F independent chains to
/// hide FPU latency; [`matvec`](crate::math::matvec()) runs four rows at once, so sixteen chains are in flight. The order below is the same
/// whatever a target vectorises.
pub const DOT_LANES: usize = 4;

/// Dot product in the crate's fixed summation order.
///
/// With `acc[l]` starting at `+0.0`, element `i` (in increasing `i`) is added to `acc[i % 4]` as
/// `acc[l] = acc[l] + a[i] * b[i]` (product rounded, then sum rounded). The result is
/// `(acc[0] + acc[1]) + (acc[2] + acc[3])`.
/// Only the first `min(a.len(), b.len())` elements take part.
#[inline]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (a.get(..n).unwrap_or(a), b.get(..n).unwrap_or(b));
    let ((ca, ta), (cb, tb)) = (a.as_chunks::<DOT_LANES>(), b.as_chunks::<DOT_LANES>());
    let mut acc = [0.0f32; DOT_LANES];
    for (w, x) in ca.iter().zip(cb) {
        mac(&mut acc, w, x);
    }
    tail(&mut acc, ta, tb);
    reduce(acc)
}

#[inline(always)]
pub(super) fn put(o: &mut f32, v: f32, add: bool) {
    *o = if add { *o + v } else { v };
}

/// One chunk of a row: `acc[l] = acc[l] + w[l] * x[l]`.
#[inline(always)]
pub(super) fn mac(acc: &mut [f32; DOT_LANES], w: &[f32; DOT_LANES], x: &[f32; DOT_LANES]) {
    for ((s, w), x) in acc.iter_mut().zip(w).zip(x) {
        *s += w * x;
    }
}

/// The elements after the last whole chunk, added to lanes `0..` in order (the end of [`dot`]'s order).
#[inline(always)]
pub(super) fn tail(acc: &mut [f32; DOT_LANES], w: &[f32], x: &[f32]) {
    for ((s, w), x) in acc.iter_mut().zip(w).zip(x) {
        *s += w * x;
    }
}

/// The first four rows of `cols` columns in `block` (shorter, down to empty, where `block` ends first): the block of
/// the four-row kernels (x86-64 takes eight rows at a time).
#[cfg(not(any(target_arch = "x86_64", all(target_arch = "arm", target_abi = "eabihf"))))]
#[inline(always)]
pub(super) fn rows4(block: &[f32], cols: usize) -> [&[f32]; 4] {
    let (r0, rest) = block.split_at(cols.min(block.len()));
    let (r1, rest) = rest.split_at(cols.min(rest.len()));
    let (r2, r3) = rest.split_at(cols.min(rest.len()));
    [r0, r1, r2, r3]
}

#[inline(always)]
pub(super) fn reduce(acc: [f32; DOT_LANES]) -> f32 {
    let [a0, a1, a2, a3] = acc;
    (a0 + a1) + (a2 + a3)
}
