//! The arithmetic kernels for ARM hard-float targets (the Cortex-M4F), in VFP assembly: the matrix products
//! (`predictor_core_vfp_blocks` for whole matrices with the LSTM gates and dense-layer
//! modes, `predictor_core_vfp_rows20` for the decoder's recurrent product with its bias), the gate functions, a
//! decoder step from a shared recurrent product (`predictor_core_vfp_child`), the decoder's head (logits, their
//! largest and the exps' sum: `predictor_core_vfp_head20`), exp's loop and the finiteness check.
//!
//! The operations are exactly those of the portable code in `crate::math::dot` and `crate::math::scalar`: lane `l` of a row starts at `+0.0` and
//! takes `acc = acc + w * x` for element `l` of every chunk in chunk order. `VMLA.F32` is the non-fused
//! multiply-accumulate (the product is rounded to f32, then the sum is rounded: two roundings, as in Rust's
//! `acc + w * x`), and `VMLS.F32` likewise for `acc - w * x`, so results are bit-identical to the portable code on
//! every other target, which the cross-target tests check on every recorded value.
//!
//! Why assembly (`unsafe`): LLVM compiles the portable kernels to one `VLDR` per element, with spills, so the
//! Cortex-M4F encoder step took 4.79 instructions per multiply-accumulate (34 517 per step at F = 32, E = 50,
//! H = 20). `VLDMIA` loads a whole chunk of weights in one instruction with the pointer increment folded in, which
//! the compiler does not form; the whole-matrix kernel keeps the loop over blocks, both products of an LSTM's gates
//! and the bias in registers. With these kernels the step takes 13 968 instructions (1.94 per multiply-accumulate),
//! and the gate functions 13.3 (sigmoid) and 14.1 (tanh) instructions per element against 18.4 and 21.9 compiled.
//! The decoder's kernels (the child step, the 20-column recurrent product with its bias, the head) bring the full
//! prediction (K = 11, N = 8) to 386 283 instructions.
//! Measured with `cargo run -p firmware-sim --release -- cost` (see the README's cost table).

/// Sixteen zeros: one `VLDMIA` clears sixteen accumulators.
static ZEROS: [f32; 16] = [0.0; 16];

/// What [`predictor_core_vfp_blocks`] does with each block's four dot products `v` (matrix A against `x`).
#[repr(u32)]
#[derive(Clone, Copy)]
enum Mode {
    /// `out[r] = v[r]`.
    Store = 0,
    /// `out[r] = out[r] + v[r]`.
    Add = 1,
    /// `out[r] = (v[r] + u[r]) + bias[r]` with `u` the dot products of matrix B against `x2`: an LSTM's gates.
    Gates = 2,
    /// `out[r] = v[r] + bias[r]`: a dense layer.
    Bias = 3,
    /// `out[r] = relu(v[r] + bias[r])` with `relu(y) = 0` for `y <= 0`, `y` otherwise (NaN passes):
    /// [`crate::model::Activation::apply`]'s ReLU.
    BiasRelu = 4,
}

// The offsets the assembly reads.
const _: () = {
    use core::mem::offset_of;
    assert!(offset_of!(Blocks, w) == 0 && offset_of!(Blocks, x) == 4 && offset_of!(Blocks, out) == 8);
    assert!(offset_of!(Blocks, bias) == 12 && offset_of!(Blocks, w2) == 16 && offset_of!(Blocks, x2) == 20);
    assert!(offset_of!(Blocks, zeros) == 24 && offset_of!(Blocks, blocks) == 28 && offset_of!(Blocks, cols) == 32);
    assert!(offset_of!(Blocks, cols2) == 36 && offset_of!(Blocks, mode) == 40);
};

/// The arguments of [`predictor_core_vfp_blocks`], read from memory by offset (the assembly names the offsets).
#[repr(C)]
struct Blocks {
    /// First row of matrix A (rows of `cols` f32, one block of four rows after the other).
    w: *const f32,
    /// A's input, `cols` f32.
    x: *const f32,
    /// `4 blocks` outputs.
    out: *mut f32,
    /// `4 blocks` biases (Gates).
    bias: *const f32,
    /// First row of matrix B (Gates; rows of `cols2` f32).
    w2: *const f32,
    /// B's input, `cols2` f32 (Gates).
    x2: *const f32,
    /// Sixteen zeros.
    zeros: *const f32,
    blocks: u32,
    cols: u32,
    cols2: u32,
    mode: Mode,
}

unsafe extern "C" {
    /// Runs `args.blocks` blocks of four rows: the dot products of `crate::math::dot` (the same operations in the same
    /// order, so the same bits), then [`Mode`]'s combination.
    fn predictor_core_vfp_blocks(args: *const Blocks);
}

// The whole-matrix kernel: a function of its own (AAPCS: r4-r11 and s16-s31 saved, all registers free inside), so
// the loop over blocks, the two products of an LSTM's gates and the bias stay in registers. Per block: the four row
// pointers from the first and the row length; `DOT4` leaves the four dot products in s16-s19 and the fourth row
// pointer at the next block's first row. Two chunks (eight columns) at a time: one VLDMIA of eight inputs, one of
// eight weights per row, 32 VMLA; two such pairs per loop pass. Registers: r0 args, r1-r4 rows, r5 input,
// r6 columns, r7 zeros, r8 out, r9 A's next block, r10 B's next block, r11 bias, r12 blocks left, lr counter.
core::arch::global_asm!(
    ".syntax unified",
    ".thumb",
    // Module-level assembly does not inherit the target's features: name the FPU (the Cortex-M4F's, a subset of
    // every ARMv7E-M hard-float unit's).
    ".fpu fpv4-sp-d16",
    // Two chunks (eight columns) of the four rows: lane l of row k (s[4k + l]) takes element l of the first chunk,
    // then element l of the second.
    ".macro PAIR",
    "vldmia r5!, {{s16-s23}}",
    "vldmia r1!, {{s24-s31}}",
    "vmla.f32 s0, s24, s16",
    "vmla.f32 s1, s25, s17",
    "vmla.f32 s2, s26, s18",
    "vmla.f32 s3, s27, s19",
    "vmla.f32 s0, s28, s20",
    "vmla.f32 s1, s29, s21",
    "vmla.f32 s2, s30, s22",
    "vmla.f32 s3, s31, s23",
    "vldmia r2!, {{s24-s31}}",
    "vmla.f32 s4, s24, s16",
    "vmla.f32 s5, s25, s17",
    "vmla.f32 s6, s26, s18",
    "vmla.f32 s7, s27, s19",
    "vmla.f32 s4, s28, s20",
    "vmla.f32 s5, s29, s21",
    "vmla.f32 s6, s30, s22",
    "vmla.f32 s7, s31, s23",
    "vldmia r3!, {{s24-s31}}",
    "vmla.f32 s8, s24, s16",
    "vmla.f32 s9, s25, s17",
    "vmla.f32 s10, s26, s18",
    "vmla.f32 s11, s27, s19",
    "vmla.f32 s8, s28, s20",
    "vmla.f32 s9, s29, s21",
    "vmla.f32 s10, s30, s22",
    "vmla.f32 s11, s31, s23",
    "vldmia r4!, {{s24-s31}}",
    "vmla.f32 s12, s24, s16",
    "vmla.f32 s13, s25, s17",
    "vmla.f32 s14, s26, s18",
    "vmla.f32 s15, s27, s19",
    "vmla.f32 s12, s28, s20",
    "vmla.f32 s13, s29, s21",
    "vmla.f32 s14, s30, s22",
    "vmla.f32 s15, s31, s23",
    ".endm",
    ".macro DOT4",
    "vldmia r7, {{s0-s15}}",
    // Sixteen columns per pass, then one more pair of chunks, one chunk, and the tail.
    "lsrs lr, r6, #4",
    "beq 16f",
    "2:",
    "PAIR",
    "PAIR",
    "subs lr, lr, #1",
    "bne 2b",
    "16:",
    "tst r6, #8",
    "beq 3f",
    "PAIR",
    "3:",
    // An odd chunk.
    "tst r6, #4",
    "beq 4f",
    "vldmia r5!, {{s16-s19}}",
    "vldmia r1!, {{s24-s27}}",
    "vldmia r2!, {{s28-s31}}",
    "vmla.f32 s0, s24, s16",
    "vmla.f32 s1, s25, s17",
    "vmla.f32 s2, s26, s18",
    "vmla.f32 s3, s27, s19",
    "vmla.f32 s4, s28, s16",
    "vmla.f32 s5, s29, s17",
    "vmla.f32 s6, s30, s18",
    "vmla.f32 s7, s31, s19",
    "vldmia r3!, {{s24-s27}}",
    "vldmia r4!, {{s28-s31}}",
    "vmla.f32 s8, s24, s16",
    "vmla.f32 s9, s25, s17",
    "vmla.f32 s10, s26, s18",
    "vmla.f32 s11, s27, s19",
    "vmla.f32 s12, s28, s16",
    "vmla.f32 s13, s29, s17",
    "vmla.f32 s14, s30, s18",
    "vmla.f32 s15, s31, s19",
    "4:",
    // The tail of t = 1..3 elements: element j of each row goes to lane j; one VLDMIA of t registers per row, which
    // also advances the pointer past the row.
    "ands lr, r6, #3",
    "beq 5f",
    "cmp lr, #2",
    "beq 14f",
    "bhi 15f",
    "vldmia r5!, {{s16}}",
    "vldmia r1!, {{s24}}",
    "vldmia r2!, {{s25}}",
    "vldmia r3!, {{s26}}",
    "vldmia r4!, {{s27}}",
    "vmla.f32 s0, s24, s16",
    "vmla.f32 s4, s25, s16",
    "vmla.f32 s8, s26, s16",
    "vmla.f32 s12, s27, s16",
    "b 5f",
    "14:",
    "vldmia r5!, {{s16-s17}}",
    "vldmia r1!, {{s24-s25}}",
    "vldmia r2!, {{s26-s27}}",
    "vldmia r3!, {{s28-s29}}",
    "vldmia r4!, {{s30-s31}}",
    "vmla.f32 s0, s24, s16",
    "vmla.f32 s1, s25, s17",
    "vmla.f32 s4, s26, s16",
    "vmla.f32 s5, s27, s17",
    "vmla.f32 s8, s28, s16",
    "vmla.f32 s9, s29, s17",
    "vmla.f32 s12, s30, s16",
    "vmla.f32 s13, s31, s17",
    "b 5f",
    "15:",
    "vldmia r5!, {{s16-s18}}",
    "vldmia r1!, {{s24-s26}}",
    "vldmia r2!, {{s27-s29}}",
    "vmla.f32 s0, s24, s16",
    "vmla.f32 s1, s25, s17",
    "vmla.f32 s2, s26, s18",
    "vmla.f32 s4, s27, s16",
    "vmla.f32 s5, s28, s17",
    "vmla.f32 s6, s29, s18",
    "vldmia r3!, {{s24-s26}}",
    "vldmia r4!, {{s27-s29}}",
    "vmla.f32 s8, s24, s16",
    "vmla.f32 s9, s25, s17",
    "vmla.f32 s10, s26, s18",
    "vmla.f32 s12, s27, s16",
    "vmla.f32 s13, s28, s17",
    "vmla.f32 s14, s29, s18",
    "5:",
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
    ".endm",
    ".section .text.predictor_core_vfp_blocks,\"ax\",%progbits",
    ".global predictor_core_vfp_blocks",
    ".type predictor_core_vfp_blocks,%function",
    ".thumb_func",
    "predictor_core_vfp_blocks:",
    "push {{r4-r11, lr}}",
    "vpush {{s16-s31}}",
    "ldr r12, [r0, #28]",
    "cmp r12, #0",
    "beq 9f",
    "ldr r9, [r0, #0]",
    "ldr r8, [r0, #8]",
    "ldr r11, [r0, #12]",
    "ldr r10, [r0, #16]",
    "ldr r7, [r0, #24]",
    "1:",
    "ldr r5, [r0, #4]",
    "ldr r6, [r0, #32]",
    "mov r1, r9",
    "add r2, r1, r6, lsl #2",
    "add r3, r2, r6, lsl #2",
    "add r4, r3, r6, lsl #2",
    "DOT4",
    "mov r9, r4",
    // Store mode (the recurrent products, the most frequent) first.
    "ldr lr, [r0, #40]",
    "cmp lr, #0",
    "bne 13f",
    "vstmia r8!, {{s16-s19}}",
    "b 8f",
    "13:",
    "cmp lr, #2",
    "beq 7f",
    "bhi 10f",
    // Add mode.
    "vldmia r8, {{s20-s23}}",
    "vadd.f32 s16, s20, s16",
    "vadd.f32 s17, s21, s17",
    "vadd.f32 s18, s22, s18",
    "vadd.f32 s19, s23, s19",
    "vstmia r8!, {{s16-s19}}",
    "b 8f",
    "7:",
    // Gates: A's products wait in the outputs while B's are computed.
    "vstmia r8, {{s16-s19}}",
    "ldr r5, [r0, #20]",
    "ldr r6, [r0, #36]",
    "mov r1, r10",
    "add r2, r1, r6, lsl #2",
    "add r3, r2, r6, lsl #2",
    "add r4, r3, r6, lsl #2",
    "DOT4",
    "mov r10, r4",
    "vldmia r8, {{s20-s23}}",
    "vadd.f32 s16, s20, s16",
    "vadd.f32 s17, s21, s17",
    "vadd.f32 s18, s22, s18",
    "vadd.f32 s19, s23, s19",
    "vldmia r11!, {{s20-s23}}",
    "vadd.f32 s16, s16, s20",
    "vadd.f32 s17, s17, s21",
    "vadd.f32 s18, s18, s22",
    "vadd.f32 s19, s19, s23",
    "vstmia r8!, {{s16-s19}}",
    "b 8f",
    "10:",
    // Bias, then ReLU in mode 4: `vcmp` against zero, and `ls` (less or equal, false for NaN) replaces by +0.
    "vldmia r11!, {{s20-s23}}",
    "vadd.f32 s16, s16, s20",
    "vadd.f32 s17, s17, s21",
    "vadd.f32 s18, s18, s22",
    "vadd.f32 s19, s19, s23",
    "cmp lr, #4",
    "bne 11f",
    "movs r3, #0",
    "vmov s24, r3",
    "vcmp.f32 s16, #0",
    "vmrs APSR_nzcv, fpscr",
    "it ls",
    "vmovls.f32 s16, s24",
    "vcmp.f32 s17, #0",
    "vmrs APSR_nzcv, fpscr",
    "it ls",
    "vmovls.f32 s17, s24",
    "vcmp.f32 s18, #0",
    "vmrs APSR_nzcv, fpscr",
    "it ls",
    "vmovls.f32 s18, s24",
    "vcmp.f32 s19, #0",
    "vmrs APSR_nzcv, fpscr",
    "it ls",
    "vmovls.f32 s19, s24",
    "11:",
    "vstmia r8!, {{s16-s19}}",
    "b 8f",
    "8:",
    "subs r12, r12, #1",
    "bne 1b",
    "9:",
    "vpop {{s16-s31}}",
    "pop {{r4-r11, pc}}",
    ".size predictor_core_vfp_blocks, . - predictor_core_vfp_blocks",
    ".text",
);

/// Runs the whole-matrix kernel after checking every length it reads or writes.
#[inline]
fn run_blocks(args: &Blocks, w_len: usize, x_len: usize, out_len: usize, gates: Option<(usize, usize, usize)>) -> bool {
    let (blocks, cols, cols2) = (args.blocks as usize, args.cols as usize, args.cols2 as usize);
    let rows = 4 * blocks;
    let ok = w_len >= rows * cols
        && x_len >= cols
        && out_len >= rows
        && gates.is_none_or(|(w2_len, x2_len, b_len)| w2_len >= rows * cols2 && x2_len >= cols2 && b_len >= rows);
    if ok && blocks > 0 {
        // SAFETY: the checks above: matrix A holds `4 blocks` rows of `cols` f32 and the kernel reads exactly those
        // (each row pointer advances `cols` elements per block); `x` holds `cols` f32, read once per block; `out` holds
        // `4 blocks` f32, written (and in Add and Gates mode read) four per block; in Gates mode B holds `4 blocks`
        // rows of `cols2`, `x2` `cols2` f32 and `bias` `4 blocks` f32, read likewise (in the Bias modes only `bias`,
        // whose length is checked the same way, with `cols2 = 0`). `zeros` is ZEROS (sixteen f32). The function follows the AAPCS (it saves and restores r4-r11 and s16-s31) and touches no other memory.
        unsafe { predictor_core_vfp_blocks(args) };
    }
    ok
}

/// `out[r] = dot(w[r], x)` (or `out[r] + dot(w[r], x)` when `add`) for the rows in whole blocks of four, each in
/// [`crate::math::dot`]'s order over `x.len()` elements (the caller's `cols`). Returns the number of rows done (a multiple
/// of four; the caller does the rest), 0 when a length does not fit.
#[inline]
pub(super) fn matvec_blocks(w: &[f32], _cols: usize, x: &[f32], out: &mut [f32], add: bool) -> usize {
    let cols = x.len();
    let rows = w.len().checked_div(cols).map_or(0, |r| r.min(out.len()));
    let blocks = rows / 4;
    let (Ok(b), Ok(c)) = (u32::try_from(blocks), u32::try_from(cols)) else { return 0 };
    let args = Blocks {
        w: w.as_ptr(),
        x: x.as_ptr(),
        out: out.as_mut_ptr(),
        bias: core::ptr::null(),
        w2: core::ptr::null(),
        x2: core::ptr::null(),
        zeros: ZEROS.as_ptr(),
        blocks: b,
        cols: c,
        cols2: 0,
        mode: if add { Mode::Add } else { Mode::Store },
    };
    if run_blocks(&args, w.len(), x.len(), out.len(), None) { 4 * blocks } else { 0 }
}

/// A dense layer's rows in whole blocks of four: `out[r] = dot(w[r], x) + b[r]`, then ReLU when `relu`, each product
/// in [`crate::math::dot`]'s order over `x.len()` elements. Returns the number of rows done (the caller does the rest), 0
/// when a length does not fit.
#[inline]
pub(super) fn matvec_bias(w: &[f32], x: &[f32], b: &[f32], relu: bool, out: &mut [f32]) -> usize {
    let cols = x.len();
    let rows = w.len().checked_div(cols).map_or(0, |r| r.min(out.len()).min(b.len()));
    let run = |first: usize, blocks: usize, out: &mut [f32]| -> bool {
        let (Some(w), Some(b), Some(out)) = (w.get(first * cols..), b.get(first..), out.get_mut(first..)) else {
            return false;
        };
        let (Ok(n), Ok(c)) = (u32::try_from(blocks), u32::try_from(cols)) else { return false };
        let args = Blocks {
            w: w.as_ptr(),
            x: x.as_ptr(),
            out: out.as_mut_ptr(),
            bias: b.as_ptr(),
            w2: core::ptr::null(),
            x2: core::ptr::null(),
            zeros: ZEROS.as_ptr(),
            blocks: n,
            cols: c,
            cols2: 0,
            mode: if relu { Mode::BiasRelu } else { Mode::Bias },
        };
        // The bias is read four per block, as in Gates mode: `4 blocks` entries.
        run_blocks(&args, w.len(), x.len(), out.len(), Some((0, 0, b.len())))
    };
    if !run(0, rows / 4, out) {
        return 0;
    }
    // The rows after the last whole block: one more block ending at the last row. It computes again up to three
    // rows of the one before, from scratch (each output is its row's dot product plus bias, then ReLU, never read
    // back), so they get the same bits again.
    if rows >= 4 && !rows.is_multiple_of(4) && run(rows - 4, 1, out) {
        return rows;
    }
    4 * (rows / 4)
}

/// An LSTM's gate pre-activations `z[r] = (dot(w_hh[r], h) + dot(w_ih[r], x)) + bias[r]` for every row of `z`
/// (`z.len()` a multiple of four), each product in [`crate::math::dot`]'s order. False (nothing written) when a length does
/// not fit.
#[inline]
pub(super) fn gates(w_hh: &[f32], h: &[f32], w_ih: &[f32], x: &[f32], bias: &[f32], z: &mut [f32]) -> bool {
    if !z.len().is_multiple_of(4) {
        return false;
    }
    let (Ok(b), Ok(c), Ok(c2)) = (u32::try_from(z.len() / 4), u32::try_from(h.len()), u32::try_from(x.len())) else {
        return false;
    };
    let args = Blocks {
        w: w_hh.as_ptr(),
        x: h.as_ptr(),
        out: z.as_mut_ptr(),
        bias: bias.as_ptr(),
        w2: w_ih.as_ptr(),
        x2: x.as_ptr(),
        zeros: ZEROS.as_ptr(),
        blocks: b,
        cols: c,
        cols2: c2,
        mode: Mode::Gates,
    };
    run_blocks(&args, w_hh.len(), h.len(), z.len(), Some((w_ih.len(), x.len(), bias.len())))
}

unsafe extern "C" {
    /// `v[i] = sigmoid(v[i])` for `n` elements at `v`, with the table's entry of piece 0 at `mid`.
    fn predictor_core_vfp_sigmoid(v: *mut f32, n: usize, mid: *const f32);
    /// `v[i] = tanh(v[i])` likewise.
    fn predictor_core_vfp_tanh(v: *mut f32, n: usize, mid: *const f32);
}

// The gate functions (`crate::math::sigmoid`, `crate::math::tanh`: `cubic_piece(scale x)` on the function's table), the same
// values by the same float operations: `y = x * scale`; the piece `i` as `round(y)` by VCVTR (the FPSCR's
// round-to-nearest-even, saturating), clamped to -128..=127 (SSAT); `f = y - float(round(y))`; Horner's VMLAs on
// the four coefficients loaded by one VLDMIA from `mid + 16 i`. For |y| < 2^22 `round(y)` and `f` are exactly the
// portable `t - 1.5 * 2^23` and `y - (t - 1.5 * 2^23)`; beyond, both pick a flat piece (whose zero coefficients
// make the finite `f` irrelevant), and an infinite `y` gives NaN in both (one instruction fewer per element than
// the portable code's sequence, whose 1.5 * 2^23 shift and QSUB took two). Four elements per pass (one VLDMIA in,
// four stores out), then one at a time. Only s0-s15 and r0-r3 are used (AAPCS scratch registers): nothing to save.
// Registers: r0 elements, r1 count, r2 the table's middle, r3 index; s0-s3 elements, s4 temporary, s5 scale, s7 one,
// s8-s11 coefficients.
core::arch::global_asm!(
    ".syntax unified",
    ".thumb",
    ".fpu fpv4-sp-d16",
    // One element in \r: the result in \c0 (the coefficients in \c0-\c3, four consecutive registers), from the
    // table whose middle entry is at \tab.
    ".macro PIECE r, tab=r2, scale=s5, c0=s8, c1=s9, c2=s10, c3=s11",
    "vmul.f32 \\r, \\r, \\scale",
    "vcvtr.s32.f32 s4, \\r",
    "vmov r3, s4",
    "ssat r3, #8, r3",
    "add r3, \\tab, r3, lsl #4",
    "vcvt.f32.s32 s4, s4",
    "vsub.f32 \\r, \\r, s4",
    "vldmia r3, {{\\c0-\\c3}}",
    "vmla.f32 \\c2, \\r, \\c3",
    "vmla.f32 \\c1, \\r, \\c2",
    "vmla.f32 \\c0, \\r, \\c1",
    ".endm",
    ".macro CUBICS name, scale",
    ".section .text.\\name,\"ax\",%progbits",
    ".global \\name",
    ".type \\name,%function",
    ".thumb_func",
    "\\name:",
    "vmov.f32 s5, #\\scale",
    "lsrs r3, r1, #2",
    "beq 2f",
    "1:",
    "vldmia r0, {{s0-s3}}",
    "PIECE s0",
    "vstmia r0!, {{s8}}",
    "PIECE s1",
    "vstmia r0!, {{s8}}",
    "PIECE s2",
    "vstmia r0!, {{s8}}",
    "PIECE s3",
    "vstmia r0!, {{s8}}",
    "subs r1, r1, #4",
    "cmp r1, #4",
    "bhs 1b",
    "2:",
    "cmp r1, #0",
    "beq 3f",
    "4:",
    "vldmia r0, {{s0}}",
    "PIECE s0",
    "vstmia r0!, {{s8}}",
    "subs r1, r1, #1",
    "bne 4b",
    "3:",
    "bx lr",
    ".size \\name, . - \\name",
    ".endm",
    "CUBICS predictor_core_vfp_sigmoid, 8.0",
    "CUBICS predictor_core_vfp_tanh, 16.0",
    // `crate::lstm::step_shared` in one function (in this block, so that it shares `PIECE`): unit by unit, the
    // gates' pre-activations `r + column` (`r` the recurrent product with the bias, one pointer per gate block; the
    // column read with the matrix's row stride), the gate functions (`PIECE`, sigmoid at scale 8 in s5, tanh at
    // scale 16 in s13), `c = (f * c) + (i * g)`, then in a second pass `h = o * tanh(c)`. No gate buffer: the
    // pre-activations stay in registers. Registers: r0 the tanh table's middle (after the arguments are read), r1, r4
    // and lr r's gates i, f and g (then o), unit j, r2 the sigmoid table's middle, r3 index and column address, r5
    // column (gate i, unit j), r6 stride, r7 4n (bytes between gate blocks of r), r8 n stride (between gate blocks
    // of the column), r9 c (written), r10 h, r11 count, r12 the parent's c (read; r9's start when in place); s0-s2
    // pre-activations, s3 c, s4 temporary, s5 8.0, s8-s11 the g gate's coefficients (and tanh(c)'s), s12-s15
    // column, s16-s19 the f and o gates', s20-s23 the i gate's (s16-s23 saved and restored; each gate's value stays
    // in its first coefficient register, no copy).
    ".section .text.predictor_core_vfp_child,\"ax\",%progbits",
    ".global predictor_core_vfp_child",
    ".type predictor_core_vfp_child,%function",
    ".thumb_func",
    "predictor_core_vfp_child:",
    "push {{r4-r11, lr}}",
    "vpush {{s16-s23}}",
    "ldr r11, [r0, #20]",
    "cmp r11, #0",
    "beq 9f",
    "ldr r1, [r0, #0]",
    "ldr r5, [r0, #4]",
    "ldr r10, [r0, #8]",
    "ldr r9, [r0, #12]",
    "ldr r2, [r0, #16]",
    "ldr r6, [r0, #24]",
    "ldr r12, [r0, #28]",
    "ldr r0, [r0, #32]",
    "lsl r7, r11, #2",
    "mul r8, r11, r6",
    "add r4, r1, r7",
    "add lr, r4, r7",
    "vmov.f32 s5, #8.0",
    "vmov.f32 s13, #16.0",
    // Pass 1: i, f, g and the cell.
    "1:",
    "vldmia r1!, {{s0}}",
    "vldmia r4!, {{s1}}",
    "vldmia lr!, {{s2}}",
    "vldr s12, [r5]",
    "add r3, r5, r8",
    "vldr s14, [r3]",
    "add r3, r3, r8",
    "vldr s15, [r3]",
    "vadd.f32 s0, s0, s12",
    "vadd.f32 s1, s1, s14",
    "vadd.f32 s2, s2, s15",
    "add r5, r5, r6",
    "PIECE s1, r2, s5, s16, s17, s18, s19",
    "PIECE s0, r2, s5, s20, s21, s22, s23",
    "PIECE s2, r0, s13",
    "vldmia r12!, {{s3}}",
    "vmul.f32 s3, s16, s3",
    "vmul.f32 s8, s20, s8",
    "vadd.f32 s3, s3, s8",
    "vstmia r9!, {{s3}}",
    "subs r11, r11, #1",
    "bne 1b",
    // Pass 2: o and the hidden state; gate g's pointer has reached gate o's block, the column moves from gate f's
    // rows to gate o's, and c back to its start.
    "add r5, r5, r8, lsl #1",
    "sub r9, r9, r7",
    "lsr r11, r7, #2",
    "2:",
    "vldmia lr!, {{s0}}",
    "vldr s12, [r5]",
    "vadd.f32 s0, s0, s12",
    "add r5, r5, r6",
    "PIECE s0, r2, s5, s16, s17, s18, s19",
    "vldmia r9!, {{s1}}",
    "PIECE s1, r0, s13",
    "vmul.f32 s8, s16, s8",
    "vstmia r10!, {{s8}}",
    "subs r11, r11, #1",
    "bne 2b",
    "9:",
    "vpop {{s16-s23}}",
    "pop {{r4-r11, pc}}",
    ".size predictor_core_vfp_child, . - predictor_core_vfp_child",
    ".text",
);

/// `v[i] = sigmoid(v[i])` (`TANH`: `tanh(v[i])`) for every element, by the assembly loops above.
#[inline(always)]
pub(super) fn cubics<const TANH: bool>(v: &mut [f32]) {
    let table = if TANH { crate::math::scalar::TANH_CUBICS } else { crate::math::scalar::SIGMOID_CUBICS };
    let mid = table.get(128..).unwrap_or(&[]);
    if mid.is_empty() {
        return;
    }
    // SAFETY: the loops read and write exactly the `v.len()` f32 at `v` (each once, in order), and read four f32 at
    // `mid + 16 i` bytes for `i` in -128..=127 (the saturation guarantees the range), which lie in the function's
    // table (`mid` is its entry 128 of 256). They use only the AAPCS scratch registers (r0-r3, s0-s15, flags).
    unsafe {
        if TANH {
            predictor_core_vfp_tanh(v.as_mut_ptr(), v.len(), mid.as_ptr().cast());
        } else {
            predictor_core_vfp_sigmoid(v.as_mut_ptr(), v.len(), mid.as_ptr().cast());
        }
    }
}

unsafe extern "C" {
    /// 1 when the `n` f32 at `v` are all finite, else 0.
    fn predictor_core_vfp_all_finite(v: *const f32, n: usize) -> u32;
}

// `crate::math::all_finite`: the sum of `x * 0` over the elements (four lanes, then their sum) is zero exactly when every
// element is finite (`x * 0` is NaN for an infinity or a NaN, and NaN absorbs). Four elements per VLDMIA, then one
// at a time; only AAPCS scratch registers (r0-r3, s0-s8).
core::arch::global_asm!(
    ".syntax unified",
    ".thumb",
    ".fpu fpv4-sp-d16",
    ".section .text.predictor_core_vfp_all_finite,\"ax\",%progbits",
    ".global predictor_core_vfp_all_finite",
    ".type predictor_core_vfp_all_finite,%function",
    ".thumb_func",
    "predictor_core_vfp_all_finite:",
    "movs r2, #0",
    "vmov s8, r2",
    "vmov s0, r2",
    "vmov s1, r2",
    "vmov s2, r2",
    "vmov s3, r2",
    "lsrs r3, r1, #2",
    "beq 2f",
    "1:",
    "vldmia r0!, {{s4-s7}}",
    "vmla.f32 s0, s4, s8",
    "vmla.f32 s1, s5, s8",
    "vmla.f32 s2, s6, s8",
    "vmla.f32 s3, s7, s8",
    "subs r3, r3, #1",
    "bne 1b",
    "2:",
    "ands r1, r1, #3",
    "beq 4f",
    "3:",
    "vldmia r0!, {{s4}}",
    "vmla.f32 s0, s4, s8",
    "subs r1, r1, #1",
    "bne 3b",
    "4:",
    "vadd.f32 s0, s0, s1",
    "vadd.f32 s2, s2, s3",
    "vadd.f32 s0, s0, s2",
    "movs r0, #0",
    "vcmp.f32 s0, #0",
    "vmrs APSR_nzcv, fpscr",
    "it eq",
    "moveq r0, #1",
    "bx lr",
    ".size predictor_core_vfp_all_finite, . - predictor_core_vfp_all_finite",
    ".text",
);

/// Whether every element of `v` is finite, by the loop above.
#[inline(always)]
pub(super) fn all_finite(v: &[f32]) -> bool {
    // SAFETY: the loop reads exactly the `v.len()` f32 at `v`, once each, and uses only AAPCS scratch registers.
    unsafe { predictor_core_vfp_all_finite(v.as_ptr(), v.len()) != 0 }
}

unsafe extern "C" {
    /// `v[i] = exp(v[i] - m)` for the `n` f32 at `v`, with `crate::math::scalar::EXP_CONSTANTS` at `c`.
    fn predictor_core_vfp_exp_shifted(v: *mut f32, n: usize, c: *const f32, m: f32);
    /// The sum in index order (from +0) of `exp(v[i] - m)` over the `n` f32 at `v`.
    fn predictor_core_vfp_exp_sum(v: *const f32, n: usize, c: *const f32, m: f32) -> f32;
}

// `crate::math::exp` of `v[i] - m`, the same operations in the same order: the clamp (`mi`: less than and ordered, `gt`:
// greater than and ordered, so NaN stays NaN, as in `f32::clamp`), `t = 1.5 * 2^23 + x log2 e` (VMLA: product
// rounded, then the sum), `n = t - 1.5 * 2^23`, `r = (x - n LN2_HI) - n LN2_LO` (VMLS: product rounded, then the
// difference), Horner's six steps, and `p * 2^n` with `2^n` built from the bits of `t`. Registers: r0 elements, r1
// count, r2 `127 << 23`, r3 bits, r12 bits(1.5 * 2^23); s0 the argument (then r), s1 t, s2 n, s3-s4 Horner, s5 2^n,
// s6 m (the AAPCS passes it in s0), s16-s27 the constants (s16-s27 saved and restored).
core::arch::global_asm!(
    ".syntax unified",
    ".thumb",
    ".fpu fpv4-sp-d16",
    // exp(s0 - s6) into s0.
    // \upper = 0 leaves out the clamp at the top, for arguments known to be at most 0 (or NaN), where it never acts.
    ".macro EXP1 upper=1",
    "vsub.f32 s0, s0, s6",
    "vcmp.f32 s0, s16",
    "vmrs APSR_nzcv, fpscr",
    "it mi",
    "vmovmi.f32 s0, s16",
    ".if \\upper",
    "vcmp.f32 s0, s17",
    "vmrs APSR_nzcv, fpscr",
    "it gt",
    "vmovgt.f32 s0, s17",
    ".endif",
    "vmov.f32 s1, s19",
    "vmla.f32 s1, s0, s18",
    "vsub.f32 s2, s1, s19",
    "vmls.f32 s0, s2, s20",
    "vmls.f32 s0, s2, s21",
    "vmov.f32 s3, s23",
    "vmla.f32 s3, s0, s22",
    "vmov.f32 s4, s24",
    "vmla.f32 s4, s0, s3",
    "vmov.f32 s3, s25",
    "vmla.f32 s3, s0, s4",
    "vmov.f32 s4, s26",
    "vmla.f32 s4, s0, s3",
    "vmov.f32 s3, s27",
    "vmla.f32 s3, s0, s4",
    "vmov.f32 s4, s27",
    "vmla.f32 s4, s0, s3",
    "vmov r3, s1",
    "sub r3, r3, r12",
    "add r3, r2, r3, lsl #23",
    "vmov s5, r3",
    "vmul.f32 s0, s4, s5",
    ".endm",
    ".section .text.predictor_core_vfp_exp_shifted,\"ax\",%progbits",
    ".global predictor_core_vfp_exp_shifted",
    ".type predictor_core_vfp_exp_shifted,%function",
    ".thumb_func",
    "predictor_core_vfp_exp_shifted:",
    "cmp r1, #0",
    "beq 2f",
    "vpush {{s16-s27}}",
    "vmov.f32 s6, s0",
    "vldmia r2, {{s16-s27}}",
    "vmov r12, s19",
    "mov r2, #0x3f800000",
    "1:",
    "vldmia r0, {{s0}}",
    "EXP1",
    "vstmia r0!, {{s0}}",
    "subs r1, r1, #1",
    "bne 1b",
    "vpop {{s16-s27}}",
    "2:",
    "bx lr",
    ".size predictor_core_vfp_exp_shifted, . - predictor_core_vfp_exp_shifted",
    // The sum of the exps in index order from +0 (log-softmax's normaliser), nothing stored; returned in s0. Its
    // arguments `v[i] - m` are at most 0 or NaN (`m` is the largest element by `>`), so the top clamp is left out.
    ".section .text.predictor_core_vfp_exp_sum,\"ax\",%progbits",
    ".global predictor_core_vfp_exp_sum",
    ".type predictor_core_vfp_exp_sum,%function",
    ".thumb_func",
    "predictor_core_vfp_exp_sum:",
    "movs r3, #0",
    "vmov s7, r3",
    "cmp r1, #0",
    "beq 2f",
    "vpush {{s16-s27}}",
    "vmov.f32 s6, s0",
    "vldmia r2, {{s16-s27}}",
    "vmov r12, s19",
    "mov r2, #0x3f800000",
    "1:",
    "vldmia r0!, {{s0}}",
    "EXP1 0",
    "vadd.f32 s7, s7, s0",
    "subs r1, r1, #1",
    "bne 1b",
    "vpop {{s16-s27}}",
    "2:",
    "vmov.f32 s0, s7",
    "bx lr",
    ".size predictor_core_vfp_exp_sum, . - predictor_core_vfp_exp_sum",
    ".text",
);

/// `v[i] = exp(v[i] - m)` for every element, by the loop above.
#[inline(always)]
pub(super) fn exp_shifted(v: &mut [f32], m: f32) {
    // SAFETY: the loop reads and writes exactly the `v.len()` f32 at `v`, once each, and reads the twelve constants of
    // EXP_CONSTANTS; it saves and restores the callee-saved s16-s27 it uses and otherwise uses scratch registers.
    unsafe { predictor_core_vfp_exp_shifted(v.as_mut_ptr(), v.len(), crate::math::scalar::EXP_CONSTANTS.as_ptr(), m) }
}

/// `sum_i exp(v[i] - m)`, summed in index order from +0, by the loop above (log-softmax's normaliser, without a
/// buffer for the exps). `m` must be the largest element by `>` (every `v[i] - m` at most 0 or NaN, where exp's top
/// clamp never acts, so the loop leaves it out).
#[inline(always)]
pub(super) fn exp_sum(v: &[f32], m: f32) -> f32 {
    // SAFETY: the loop reads exactly the `v.len()` f32 at `v`, once each, and the twelve constants of EXP_CONSTANTS;
    // it saves and restores the callee-saved s16-s27 it uses and otherwise uses scratch registers.
    unsafe { predictor_core_vfp_exp_sum(v.as_ptr(), v.len(), crate::math::scalar::EXP_CONSTANTS.as_ptr(), m) }
}

/// The arguments of `predictor_core_vfp_child`, read from memory by offset (the assembly names them).
#[repr(C)]
struct Child {
    /// The recurrent product with the bias, 4n f32 in gate-block order (i, f, g, o).
    r: *const f32,
    /// The input matrix's column: `w_ih + k`, rows `stride` bytes apart.
    col: *const f32,
    /// The n hidden values (written).
    h: *mut f32,
    /// The n cell values (written).
    c: *mut f32,
    /// The sigmoid's table, entry 128 (`SIGMOID_CUBICS`).
    mid: *const f32,
    n: u32,
    stride: u32,
    /// The n cell values of the parent (read; `c` itself for a step in place).
    c_in: *const f32,
    /// The tanh's table, entry 128 (`TANH_CUBICS`).
    mid_tanh: *const f32,
}

const _: () = {
    use core::mem::offset_of;
    assert!(offset_of!(Child, r) == 0 && offset_of!(Child, col) == 4 && offset_of!(Child, h) == 8);
    assert!(offset_of!(Child, c) == 12 && offset_of!(Child, mid) == 16 && offset_of!(Child, n) == 20);
    assert!(offset_of!(Child, stride) == 24 && offset_of!(Child, c_in) == 28 && offset_of!(Child, mid_tanh) == 32);
};

unsafe extern "C" {
    /// One LSTM step for a one-hot input from a recurrent product (`crate::lstm::step_shared`'s operations).
    fn predictor_core_vfp_child(args: *const Child);
}

/// `crate::lstm::step_shared` by the assembly above: the one-hot step with input `k` (rows of `w_ih` of `cols`
/// elements) from the recurrent product with the bias `r` and the cell `c_in` (`c` itself when `None`), into the
/// `h.len()` units of `h` and `c`. An index beyond the matrix reads as a zero column (stride 0 over `ZEROS`:
/// `r + 0`, as the portable code adds its zero). False (nothing written) when a length does not fit.
#[inline]
pub(super) fn child(
    r: &[f32],
    w_ih: &[f32],
    cols: usize,
    k: usize,
    c_in: Option<&[f32]>,
    h: &mut [f32],
    c: &mut [f32],
) -> bool {
    let n = h.len();
    let rows = 4 * n;
    let fits = c.len() == n && c_in.is_none_or(|ci| ci.len() >= n);
    let fits = fits && r.len() >= rows && w_ih.len() >= rows * cols;
    let (Ok(nn), Ok(stride)) = (u32::try_from(n), u32::try_from(cols * 4)) else { return false };
    let (Some(mid), Some(mid_tanh)) =
        (crate::math::scalar::SIGMOID_CUBICS.get(128..), crate::math::scalar::TANH_CUBICS.get(128..))
    else {
        return false;
    };
    if !fits || mid.is_empty() || mid_tanh.is_empty() {
        return false;
    }
    let (col, stride) = match w_ih.get(k..) {
        Some(column) if k < cols => (column.as_ptr(), stride),
        _ => (ZEROS.as_ptr(), 0),
    };
    let args = Child {
        r: r.as_ptr(),
        col,
        h: h.as_mut_ptr(),
        c_in: c_in.map_or(c.as_ptr(), <[f32]>::as_ptr),
        c: c.as_mut_ptr(),
        mid: mid.as_ptr().cast(),
        mid_tanh: mid_tanh.as_ptr().cast(),
        n: nn,
        stride,
    };
    // SAFETY: checked above: `r` holds 4n f32, read once each; the column is read at `k + row cols` for
    // row < 4n, within `w_ih` (4n rows of `cols`, k < cols), or at ZEROS[0] for every row (stride 0); `c_in` is
    // read (element j before `c`'s element j is written, so `c` itself is fine), `c` and `h` written at n f32 each
    // (distinct: two `&mut`, and `c_in` a shared borrow of neither); the tables are read at `mid + 16 i` and
    // `mid_tanh + 16 i` for i in -128..=127 as in `cubics`. The function follows the AAPCS (r4-r11 and s16-s23 saved and restored) and
    // touches no other memory.
    unsafe { predictor_core_vfp_child(&args) };
    true
}

unsafe extern "C" {
    /// `crate::math::dot` of the `n` f32 at `a` and at `b`.
    fn predictor_core_vfp_dot(a: *const f32, b: *const f32, n: usize) -> f32;
}

// `crate::math::dot` for one pair of vectors (the matrix products' tail rows and short inputs): lane `l` takes element `l`
// of every chunk of four (`VMLA`: product rounded, then the sum), the one to three elements after the last chunk go
// to lanes 0.. in order, then `(acc[0] + acc[1]) + (acc[2] + acc[3])`. Only AAPCS scratch registers (r0-r3,
// s0-s11); the result in s0.
core::arch::global_asm!(
    ".syntax unified",
    ".thumb",
    ".fpu fpv4-sp-d16",
    ".section .text.predictor_core_vfp_dot,\"ax\",%progbits",
    ".global predictor_core_vfp_dot",
    ".type predictor_core_vfp_dot,%function",
    ".thumb_func",
    "predictor_core_vfp_dot:",
    "movs r3, #0",
    "vmov d0, r3, r3",
    "vmov d1, r3, r3",
    "lsrs r3, r2, #2",
    "beq 2f",
    "1:",
    "vldmia r0!, {{s4-s7}}",
    "vldmia r1!, {{s8-s11}}",
    "vmla.f32 s0, s4, s8",
    "vmla.f32 s1, s5, s9",
    "vmla.f32 s2, s6, s10",
    "vmla.f32 s3, s7, s11",
    "subs r3, r3, #1",
    "bne 1b",
    "2:",
    "ands r2, r2, #3",
    "beq 4f",
    "vldmia r0!, {{s4}}",
    "vldmia r1!, {{s8}}",
    "vmla.f32 s0, s4, s8",
    "subs r2, r2, #1",
    "beq 4f",
    "vldmia r0!, {{s4}}",
    "vldmia r1!, {{s8}}",
    "vmla.f32 s1, s4, s8",
    "subs r2, r2, #1",
    "beq 4f",
    "vldmia r0!, {{s4}}",
    "vldmia r1!, {{s8}}",
    "vmla.f32 s2, s4, s8",
    "4:",
    "vadd.f32 s4, s0, s1",
    "vadd.f32 s5, s2, s3",
    "vadd.f32 s0, s4, s5",
    "bx lr",
    ".size predictor_core_vfp_dot, . - predictor_core_vfp_dot",
    ".text",
);

/// `crate::math::dot(a, b)` by the loop above, over `min(a.len(), b.len())` elements.
#[inline(always)]
pub(super) fn dot(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    // SAFETY: the loop reads exactly `n` f32 at `a` and at `b` (both at least `n` long), once each, and uses only
    // AAPCS scratch registers.
    unsafe { predictor_core_vfp_dot(a.as_ptr(), b.as_ptr(), n) }
}

unsafe extern "C" {
    /// `out[r] = dot(w[r], x) + bias[r]` for `pairs` pairs of rows of twenty columns.
    fn predictor_core_vfp_rows20(
        w: *const f32,
        x: *const f32,
        out: *mut f32,
        pairs: u32,
        zeros: *const f32,
        bias: *const f32,
    );
}

// The products of twenty columns with the bias (the paper's hidden size: the recurrent product `W_hh h + b` of every
// beam parent) with `x` held in s12-s31 for the whole matrix, two rows per pass: each row's five chunks of four by
// one `VLDMIA` of four weights and four `VMLA`s into its four lanes (lane l takes element l of every chunk, in chunk
// order), then `(acc[0] + acc[1]) + (acc[2] + acc[3])`: `crate::math::dot`'s operations, then `+ bias[r]`. Against the
// four-row block kernel, no reload of `x` and no tail or mode handling per block: 63 instructions per pair of rows.
// Registers: r0 rows (both rows of a pair are consecutive, so one pointer), r1 x, r2 out, r3 pairs left, stack
// arguments zeros (into r12) and bias (into r4, saved and restored); s0-s7 the lanes, s8-s11 weights and sums,
// s12-s31 x (s16-s31 saved and restored).
core::arch::global_asm!(
    ".syntax unified",
    ".thumb",
    ".fpu fpv4-sp-d16",
    ".macro ROW20 p, a0, a1, a2, a3",
    "vldmia \\p!, {{s8-s11}}",
    "vmla.f32 \\a0, s8, s12",
    "vmla.f32 \\a1, s9, s13",
    "vmla.f32 \\a2, s10, s14",
    "vmla.f32 \\a3, s11, s15",
    "vldmia \\p!, {{s8-s11}}",
    "vmla.f32 \\a0, s8, s16",
    "vmla.f32 \\a1, s9, s17",
    "vmla.f32 \\a2, s10, s18",
    "vmla.f32 \\a3, s11, s19",
    "vldmia \\p!, {{s8-s11}}",
    "vmla.f32 \\a0, s8, s20",
    "vmla.f32 \\a1, s9, s21",
    "vmla.f32 \\a2, s10, s22",
    "vmla.f32 \\a3, s11, s23",
    "vldmia \\p!, {{s8-s11}}",
    "vmla.f32 \\a0, s8, s24",
    "vmla.f32 \\a1, s9, s25",
    "vmla.f32 \\a2, s10, s26",
    "vmla.f32 \\a3, s11, s27",
    "vldmia \\p!, {{s8-s11}}",
    "vmla.f32 \\a0, s8, s28",
    "vmla.f32 \\a1, s9, s29",
    "vmla.f32 \\a2, s10, s30",
    "vmla.f32 \\a3, s11, s31",
    ".endm",
    ".section .text.predictor_core_vfp_rows20,\"ax\",%progbits",
    ".global predictor_core_vfp_rows20",
    ".type predictor_core_vfp_rows20,%function",
    ".thumb_func",
    "predictor_core_vfp_rows20:",
    "cmp r3, #0",
    "beq 2f",
    "push {{r4, lr}}",
    "ldr r12, [sp, #8]",
    "ldr r4, [sp, #12]",
    "vpush {{s16-s31}}",
    "vldmia r1, {{s12-s31}}",
    "1:",
    "vldmia r12, {{s0-s7}}",
    "ROW20 r0, s0, s1, s2, s3",
    "ROW20 r0, s4, s5, s6, s7",
    "vadd.f32 s8, s0, s1",
    "vadd.f32 s9, s2, s3",
    "vadd.f32 s8, s8, s9",
    "vadd.f32 s10, s4, s5",
    "vadd.f32 s11, s6, s7",
    "vadd.f32 s9, s10, s11",
    "vldmia r4!, {{s10-s11}}",
    "vadd.f32 s8, s8, s10",
    "vadd.f32 s9, s9, s11",
    "vstmia r2!, {{s8-s9}}",
    "subs r3, r3, #1",
    "bne 1b",
    "vpop {{s16-s31}}",
    "pop {{r4, pc}}",
    "2:",
    "bx lr",
    ".size predictor_core_vfp_rows20, . - predictor_core_vfp_rows20",
    // The decoder's head (`crate::math::dense_log_softmax`): for each row, its lanes from ZEROS, `ROW20`, the lane sum,
    // then `+ bias[r]`, stored, and the largest so far by `>` (`gt`: greater and ordered, so NaN never wins; the
    // first of equal ones stays); then a tail call of `predictor_core_vfp_exp_sum` over the stored logits with that
    // largest one. Registers: r0 args, r1 rows (weights), r2 bias, r3 out, r4 rows left, r12 zeros; s0-s3 lanes,
    // s5 the largest, s8-s11 weights and sums, s12-s31 x (s16-s31 saved and restored).
    ".section .text.predictor_core_vfp_head20,\"ax\",%progbits",
    ".global predictor_core_vfp_head20",
    ".type predictor_core_vfp_head20,%function",
    ".thumb_func",
    "predictor_core_vfp_head20:",
    "push {{r4, lr}}",
    "vpush {{s16-s31}}",
    "ldr r1, [r0, #4]",
    "vldmia r1, {{s12-s31}}",
    "ldr r1, [r0, #0]",
    "ldr r2, [r0, #8]",
    "ldr r3, [r0, #12]",
    "ldr r12, [r0, #16]",
    "ldr r4, [r0, #24]",
    "vldr s5, [r0, #28]",
    "1:",
    "vldmia r12, {{s0-s3}}",
    "ROW20 r1, s0, s1, s2, s3",
    "vadd.f32 s8, s0, s1",
    "vadd.f32 s9, s2, s3",
    "vadd.f32 s8, s8, s9",
    "vldmia r2!, {{s9}}",
    "vadd.f32 s8, s8, s9",
    "vstmia r3!, {{s8}}",
    "vcmp.f32 s8, s5",
    "vmrs APSR_nzcv, fpscr",
    "it gt",
    "vmovgt.f32 s5, s8",
    "subs r4, r4, #1",
    "bne 1b",
    "vstr s5, [r0, #28]",
    "vmov.f32 s0, s5",
    "ldr r1, [r0, #24]",
    "ldr r2, [r0, #20]",
    "ldr r0, [r0, #12]",
    "vpop {{s16-s31}}",
    "pop {{r4, lr}}",
    "b predictor_core_vfp_exp_sum",
    ".size predictor_core_vfp_head20, . - predictor_core_vfp_head20",
    ".text",
);

/// `r[row] = dot(w[row], x) + bias[row]` for the rows of `r` (an even number) of the twenty-column matrix `w`
/// against `x` (twenty f32) by the loop above: the recurrent product with the bias, `crate::lstm::recurrent`. False
/// (nothing written) when a length does not fit.
#[inline]
pub(super) fn rows20_bias(w: &[f32], x: &[f32], bias: &[f32], r: &mut [f32]) -> bool {
    let rows = r.len();
    let Ok(pairs) = u32::try_from(rows / 2) else { return false };
    if x.len() != 20 || rows == 0 || !rows.is_multiple_of(2) || w.len() < rows * 20 || bias.len() < rows {
        return false;
    }
    // SAFETY: checked above: `w` holds `rows` rows of twenty f32, read once each in order; `x` twenty f32, read once;
    // `bias` `rows` f32, read once each; `r` `rows` f32, written once each; `zeros` is ZEROS (the first eight read).
    // The function follows the AAPCS (r4 and s16-s31 saved and restored; r0-r3, r12, s0-s15 scratch) and touches no
    // other memory.
    unsafe { predictor_core_vfp_rows20(w.as_ptr(), x.as_ptr(), r.as_mut_ptr(), pairs, ZEROS.as_ptr(), bias.as_ptr()) };
    true
}

/// The arguments of `predictor_core_vfp_head20`, read from memory by offset (the assembly names them).
#[repr(C)]
struct Head {
    /// `rows` rows of twenty f32.
    w: *const f32,
    /// The twenty inputs.
    x: *const f32,
    /// `rows` biases.
    bias: *const f32,
    /// `rows` logits (written).
    out: *mut f32,
    /// ZEROS.
    zeros: *const f32,
    /// `crate::math::scalar::EXP_CONSTANTS`.
    consts: *const f32,
    rows: u32,
    /// In: `-inf`; out: the largest logit by `>`.
    max: f32,
}

const _: () = {
    use core::mem::offset_of;
    assert!(offset_of!(Head, w) == 0 && offset_of!(Head, x) == 4 && offset_of!(Head, bias) == 8);
    assert!(offset_of!(Head, out) == 12 && offset_of!(Head, zeros) == 16 && offset_of!(Head, consts) == 20);
    assert!(offset_of!(Head, rows) == 24 && offset_of!(Head, max) == 28);
};

unsafe extern "C" {
    /// The logits of a twenty-column dense layer, their largest and the sum of their exps (see the assembly).
    fn predictor_core_vfp_head20(args: *mut Head) -> f32;
}

/// `out[r] = dot(w[r], x) + b[r]` for every row of `out` (twenty columns), then the largest of them by `>` (the
/// first of equal ones; NaN never wins) and `sum_r exp(out[r] - m)` in row order: `crate::math::dense_log_softmax`'s
/// logits, maximum and normaliser by the assembly above, as `(m, sum)`. `None` (nothing written) when a length does
/// not fit or `out` is empty or longer than the vocabulary's capacity (what `crate::math::log_softmax` handles).
#[inline]
pub(super) fn head20(w: &[f32], b: &[f32], x: &[f32], cols: usize, out: &mut [f32]) -> Option<(f32, f32)> {
    let rows = out.len();
    let fits = cols == 20 && x.len() >= 20 && w.len() >= rows * 20 && b.len() >= rows;
    if !fits || rows == 0 || rows > crate::capacity::MAX_VOCAB {
        return None;
    }
    let mut args = Head {
        w: w.as_ptr(),
        x: x.as_ptr(),
        bias: b.as_ptr(),
        out: out.as_mut_ptr(),
        zeros: ZEROS.as_ptr(),
        consts: crate::math::scalar::EXP_CONSTANTS.as_ptr(),
        rows: u32::try_from(rows).ok()?,
        max: f32::NEG_INFINITY,
    };
    // SAFETY: checked above: `w` holds `rows` rows of twenty f32, read once each in order; `x` twenty f32 and `b`
    // `rows` f32, read; `out` `rows` f32, written, then read by the exps' loop; ZEROS (four read) and the twelve
    // EXP_CONSTANTS read; `args.max` written. The functions follow the AAPCS (r4 and s16-s31 saved and restored by
    // the head, s16-s27 by the exps' loop) and touch no other memory.
    let sum = unsafe { predictor_core_vfp_head20(&mut args) };
    Some((args.max, sum))
}
