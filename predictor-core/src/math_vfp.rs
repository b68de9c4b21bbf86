//! The multiply-accumulate kernels for ARM hard-float targets (the Cortex-M4F), in VFP assembly.
//!
//! The operations are exactly those of the portable kernels in `math.rs`: lane `l` of a row starts at `+0.0` and
//! takes `acc = acc + w * x` for element `l` of every chunk in chunk order. `VMLA.F32` is the non-fused
//! multiply-accumulate (the product is rounded to f32, then the sum is rounded: two roundings, as in Rust's
//! `acc + w * x`), so results are bit-identical to the portable code on every other target, which the cross-target
//! tests check on every recorded value.
//!
//! Why assembly (`unsafe`): LLVM compiles the portable kernels to one `VLDR` per element, with spills, so the
//! Cortex-M4F encoder step took 4.79 instructions per multiply-accumulate (34 517 per step at F = 32, E = 50,
//! H = 20). `VLDMIA` loads a whole chunk of four weights in one instruction with the pointer increment folded in,
//! which the compiler does not form: four rows per pass cost 21 instructions per 16 multiply-accumulates plus the
//! loop branch, and the tail, the lane sums and the store of four results stay in registers. Measured with `cargo run -p firmware-sim --release -- cost` (see the README's cost table).

use super::DOT_LANES;
use core::arch::asm;

/// Sixteen zeros: one `VLDMIA` clears sixteen accumulators.
static ZEROS: [f32; 16] = [0.0; 16];

/// Rows per block of [`dot_block`]: four accumulator chunks take sixteen of the sixteen-plus-sixteen single registers
/// the kernel uses.
pub(super) const BLOCK: usize = 4;

/// The dot products with `x` of the four rows of `x.len()` columns that `block` holds, by [`dot4`].
#[inline(always)]
pub(super) fn dot_block(block: &[f32], x: &[f32]) -> [f32; 4] {
    dot4(super::rows4(block, x.len()), x)
}

/// Four rows' dot products with `x` in [`super::dot`]'s order: the lanes over whole chunks, the elements after the last
/// whole chunk added to lanes `0..` in order, then `(acc[0] + acc[1]) + (acc[2] + acc[3])`. Every row is read over
/// `x.len()` elements; a row shorter than `x` gives zeros (the caller passes rows of `x`'s length).
#[inline(always)]
pub(super) fn dot4(rows: [&[f32]; 4], x: &[f32]) -> [f32; 4] {
    let [r0, r1, r2, r3] = rows;
    let len = x.len();
    if r0.len() < len || r1.len() < len || r2.len() < len || r3.len() < len {
        return [0.0; 4];
    }
    let (n, t) = (len / DOT_LANES, len % DOT_LANES);
    let mut out = [0.0f32; 4];
    // SAFETY: the four rows and `x` each hold at least `len = 4 n + t` f32 (checked above); the loop reads exactly `n`
    // chunks of four from each, advancing one chunk per pass, and the tail reads the `t <= 3` elements after them;
    // `ZEROS` holds the sixteen f32 read; the four results are stored to `out`. Stable Rust cannot name the
    // float registers as operands or clobbers (the `sreg` class needs the unstable `vfp2` feature), so the kernel saves
    // s0-s27 on the stack first and restores them last: the float registers are unchanged as the compiler sees them,
    // and the pointer and counter operands and the flags are the only registers written.
    unsafe {
        asm!(
            "vpush {{s0-s27}}",
            "vldmia {z}, {{s0-s15}}",
            "cmp {n}, #0",
            "beq 3f",
            "2:",
            "vldmia {x}!, {{s16-s19}}",
            "vldmia {p0}!, {{s20-s23}}",
            "vldmia {p1}!, {{s24-s27}}",
            "vmla.f32 s0, s20, s16",
            "vmla.f32 s1, s21, s17",
            "vmla.f32 s2, s22, s18",
            "vmla.f32 s3, s23, s19",
            "vldmia {p2}!, {{s20-s23}}",
            "vmla.f32 s4, s24, s16",
            "vmla.f32 s5, s25, s17",
            "vmla.f32 s6, s26, s18",
            "vmla.f32 s7, s27, s19",
            "vldmia {p3}!, {{s24-s27}}",
            "vmla.f32 s8, s20, s16",
            "vmla.f32 s9, s21, s17",
            "vmla.f32 s10, s22, s18",
            "vmla.f32 s11, s23, s19",
            "vmla.f32 s12, s24, s16",
            "vmla.f32 s13, s25, s17",
            "vmla.f32 s14, s26, s18",
            "vmla.f32 s15, s27, s19",
            "subs {n}, {n}, #1",
            "bne 2b",
            "3:",
            // The tail: element j of each row goes to lane j.
            "cmp {t}, #0",
            "beq 4f",
            "vldr s16, [{x}]",
            "vldr s20, [{p0}]",
            "vldr s21, [{p1}]",
            "vldr s22, [{p2}]",
            "vldr s23, [{p3}]",
            "vmla.f32 s0, s20, s16",
            "vmla.f32 s4, s21, s16",
            "vmla.f32 s8, s22, s16",
            "vmla.f32 s12, s23, s16",
            "cmp {t}, #1",
            "beq 4f",
            "vldr s16, [{x}, #4]",
            "vldr s20, [{p0}, #4]",
            "vldr s21, [{p1}, #4]",
            "vldr s22, [{p2}, #4]",
            "vldr s23, [{p3}, #4]",
            "vmla.f32 s1, s20, s16",
            "vmla.f32 s5, s21, s16",
            "vmla.f32 s9, s22, s16",
            "vmla.f32 s13, s23, s16",
            "cmp {t}, #2",
            "beq 4f",
            "vldr s16, [{x}, #8]",
            "vldr s20, [{p0}, #8]",
            "vldr s21, [{p1}, #8]",
            "vldr s22, [{p2}, #8]",
            "vldr s23, [{p3}, #8]",
            "vmla.f32 s2, s20, s16",
            "vmla.f32 s6, s21, s16",
            "vmla.f32 s10, s22, s16",
            "vmla.f32 s14, s23, s16",
            "4:",
            // (acc[0] + acc[1]) + (acc[2] + acc[3]) per row, into s16-s19.
            "vadd.f32 s20, s0, s1",
            "vadd.f32 s21, s2, s3",
            "vadd.f32 s16, s20, s21",
            "vadd.f32 s20, s4, s5",
            "vadd.f32 s21, s6, s7",
            "vadd.f32 s17, s20, s21",
            "vadd.f32 s20, s8, s9",
            "vadd.f32 s21, s10, s11",
            "vadd.f32 s18, s20, s21",
            "vadd.f32 s20, s12, s13",
            "vadd.f32 s21, s14, s15",
            "vadd.f32 s19, s20, s21",
            "vstmia {o}, {{s16-s19}}",
            "vpop {{s0-s27}}",
            z = in(reg) ZEROS.as_ptr(),
            o = in(reg) out.as_mut_ptr(),
            t = in(reg) t,
            x = inout(reg) x.as_ptr() => _,
            p0 = inout(reg) r0.as_ptr() => _,
            p1 = inout(reg) r1.as_ptr() => _,
            p2 = inout(reg) r2.as_ptr() => _,
            p3 = inout(reg) r3.as_ptr() => _,
            n = inout(reg) n => _,
        );
    }
    out
}
