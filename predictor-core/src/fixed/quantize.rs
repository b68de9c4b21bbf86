//! The writer of the fixed-point layout: a float model quantized into a blob of scalar kind int8 or int16, next to
//! its reader ([`super::model`]). Host arithmetic in f64 (libm's), run once at export; nothing here is on a
//! controller's path, and it needs no heap: the blob goes into the caller's buffer ([`quantized_len`] bytes).
//!
//! - Layers: the embedding, each LSTM cell with its input and recurrent weights side by side (`[W_ih | W_hh]`, one
//!   row of the blob per gate row, in unit order) and the projection; see [`super::model`] for the layout.
//! - Input formats: `frac_in` is the largest number of fractional bits (at most 15) for which the largest `|x|` of
//!   the calibration frames fits i16; a frame is passed to the controller as `round(x * 2^frac_in)`, saturated
//!   ([`super::quantize_input`]). The embedding's `frac_emb` likewise from the largest embedding `|act(W x + b)|`
//!   over the calibration frames (15 for tanh, whose range is (-1, 1)). The encoder cell reads the embedding and the
//!   hidden state both in `frac_emb` (the core rounds h to it), so the weights of a gate row share one scale; the
//!   decoder reads the one-hot action and h in Q15.
//! - Weights: symmetric, `s_r = max |w| / Q` over the row (int8, `Q = 127`) or over the layer (int16,
//!   `Q = 32767`), `q = round(w / s_r)` (ties away from zero). A row of zeros has scale 0 and mantissa 0.
//! - Requantization of row `r`: `M_r = s_r * 2^(f_out - f_in)` (input format `f_in`, output format `f_out`) as
//!   `m_r * 2^(L - S)`, with the layer's `S` and `L` chosen so that the largest `m` is in [2^15, 2^16) (`L = 0`
//!   unless the largest `M` is 2^-1 or more, `S` at most 32).
//! - Biases: i16 with the most fractional bits the layer's largest bias allows, relative to the requantized format
//!   (`f_out - L` fractional bits), and the shift `bs` back to it.

use super::arith::{H_FRAC, Z_FRAC};
use super::layout::{LAYOUT, MAX_BIAS_SHIFT, MAX_PRE_SHIFT, MAX_SHIFT, MIN_SHIFT};
use super::model::{WeightKind, even, payload_len, requant_records, stored_rows};
use crate::format::HEADER_LEN;
use crate::format::write::{SectionRef, area_len, finish_in_place};
use crate::math::Activation;
use crate::model::{Model, ModelKind};

/// Why a model could not be quantized.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum QuantizeError {
    /// A layer whose weights are beyond the fixed-point formats: its largest requantization factor needs a
    /// pre-activation shift beyond [`MAX_PRE_SHIFT`] (or is not finite).
    Range {
        /// The layer: `embed`, `encoder`, `decoder` or `proj`.
        layer: &'static str,
        /// Its largest `|w|`.
        max_abs: f64,
        /// Its largest requantization factor.
        factor: f64,
    },
    /// The payload written differs in length from [`payload_len`]'s: a bug in this writer, reported rather than
    /// shipped.
    Layout {
        /// Bytes [`payload_len`] gives.
        expected: usize,
        /// Bytes written.
        written: usize,
    },
    /// The output buffer is shorter than the blob.
    BufferTooSmall {
        /// Bytes the blob needs.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
}

impl core::fmt::Display for QuantizeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            QuantizeError::Range { layer, max_abs, factor } => write!(
                f,
                "{layer}: weights up to {max_abs} are beyond the fixed-point formats (requantization factor \
                 {factor:e})"
            ),
            QuantizeError::Layout { expected, written } => {
                write!(f, "the quantizer wrote {written} payload bytes where the layout has {expected}")
            }
            QuantizeError::BufferTooSmall { needed, got } => {
                write!(f, "the quantized blob needs {needed} bytes, the buffer holds {got}")
            }
        }
    }
}

/// The scale granularity for a weight width: one scale per row for int8 (where a row of small weights would
/// otherwise lose most of its 8 bits), one per matrix for int16 (16 bits leave room, and it saves a record per row).
pub const fn per_matrix_scales(kind: WeightKind) -> bool {
    matches!(kind, WeightKind::I16)
}

/// The length of the blob [`quantize`] writes for `model` with `sections`.
pub fn quantized_len(model: &Model<'_>, kind: WeightKind, sections: &[SectionRef<'_>]) -> usize {
    HEADER_LEN + payload_len(model.dims(), kind, per_matrix_scales(kind)) + area_len(sections)
}

/// The largest number of fractional bits (0..=15) that keeps `max_abs` within i16.
pub fn frac_bits_for(max_abs: f64) -> u8 {
    let mut f = 15u8;
    while f > 0 && max_abs * f64::from(1u32 << f) > 32767.0 {
        f -= 1;
    }
    f
}

/// `2^n`, exactly.
fn pow2(n: i32) -> f64 {
    libm::ldexp(1.0, n)
}

/// The layer's shifts `(L, S)` for its largest requantization factor `max_mult` (0 for none), or `None` when even
/// `L` = [`MAX_PRE_SHIFT`] cannot hold it.
pub fn layer_shifts(max_mult: f64) -> Option<(i32, i32)> {
    if !max_mult.is_finite() {
        return None;
    }
    if max_mult <= 0.0 {
        return Some((0, i32::from(MAX_SHIFT)));
    }
    // The exponent e = S - L that puts the largest mantissa in [2^15, 2^16).
    let mut e = 15 - libm::floor(libm::log2(max_mult)) as i32;
    if libm::round(max_mult * pow2(e)) >= 65536.0 {
        e -= 1;
    }
    let (min_s, max_s) = (i32::from(MIN_SHIFT), i32::from(MAX_SHIFT));
    let (l, s) = if e > max_s {
        (0, max_s)
    } else if e >= min_s {
        (0, e)
    } else {
        (min_s - e, min_s)
    };
    (l <= i32::from(MAX_PRE_SHIFT)).then_some((l, s))
}

/// One layer to quantize: its name (for errors), weight parts side by side (each row-major, `rows x cols`), bias,
/// input and output formats, and whether its rows are stored in unit order (an LSTM cell: stored row `4 j + k` is
/// gate `k` of unit `j`, source row `k H + j`).
struct Layer<'a> {
    name: &'static str,
    rows: usize,
    parts: &'a [(&'a [f32], usize)],
    bias: &'a [f32],
    f_in: i32,
    f_out: i32,
    units: bool,
}

impl Layer<'_> {
    /// The source row of stored row `k`.
    fn source(&self, k: usize) -> usize {
        if self.units { (k % 4) * (self.rows / 4) + k / 4 } else { k }
    }

    /// The largest `|w|` of source row `r` over every part.
    fn row_max(&self, r: usize) -> f64 {
        self.parts.iter().fold(0f64, |m, &(w, cols)| {
            w.get(r * cols..(r + 1) * cols).unwrap_or(&[]).iter().fold(m, |m, &x| m.max(f64::from(x).abs()))
        })
    }
}

/// A cursor over the payload's bytes: every write past the end is dropped and counted, so one check at the end
/// says whether the buffer held the payload.
struct Cursor<'o> {
    out: &'o mut [u8],
    at: usize,
}

impl Cursor<'_> {
    fn put(&mut self, bytes: &[u8]) {
        crate::format::put(self.out, self.at, bytes);
        self.at += bytes.len();
    }

    fn pad4(&mut self) {
        while !self.at.is_multiple_of(4) {
            self.put(&[0]);
        }
    }
}

/// Appends one layer: header (`L`, `bs`, `S`), bias, requantization mantissas, weights (int8 rows in pairs).
fn push_layer(
    out: &mut Cursor<'_>,
    layer: &Layer<'_>,
    kind: WeightKind,
    per_matrix: bool,
) -> Result<(), QuantizeError> {
    let rows = layer.rows;
    let qmax = match kind {
        WeightKind::I8 => 127.0,
        WeightKind::I16 => 32767.0,
    };
    let layer_max = (0..rows).map(|r| layer.row_max(r)).fold(0f64, f64::max);
    // Stored row k holds source row `source(k)`.
    let scale = |k: usize| if per_matrix { layer_max } else { layer.row_max(layer.source(k)) } / qmax;
    let mult = |r: usize| scale(r) * pow2(layer.f_out - layer.f_in);
    let max_mult = (0..rows).map(mult).fold(0f64, f64::max);
    let Some((l, s)) = layer_shifts(max_mult) else {
        return Err(QuantizeError::Range { layer: layer.name, max_abs: layer_max, factor: max_mult });
    };
    // The bias in the requantized format (f_out - L fractional bits), as b * 2^bs.
    let bias_max = layer.bias.iter().fold(0f64, |m, &x| m.max(f64::from(x).abs()));
    let mut bs = 0;
    while bs < i32::from(MAX_BIAS_SHIFT) && bias_max * pow2(layer.f_out - l - bs) > 32767.0 {
        bs += 1;
    }
    out.put(&[l as u8, bs as u8, s as u8, 0]);
    // Rows are stored up to a multiple of 4; the padding rows are zeros.
    let stored = stored_rows(rows);
    for k in 0..stored {
        let b = if k < rows { layer.bias.get(layer.source(k)).map_or(0.0, |&b| f64::from(b)) } else { 0.0 };
        let q = libm::round(b * pow2(layer.f_out - l - bs)).clamp(-32768.0, 32767.0) as i16;
        out.put(&q.to_le_bytes());
    }
    for k in 0..requant_records(rows, per_matrix) {
        let m = if k < rows { libm::round(mult(k) * pow2(s - l)).clamp(0.0, 65535.0) as u16 } else { 0 };
        out.put(&m.to_le_bytes());
    }
    out.pad4();
    // The quantized weight of stored row k, of scale `sc`, at stored column c (each part rounded up to an even
    // number of columns).
    let q = |k: usize, sc: f64, c: usize| -> i32 {
        if k >= rows {
            return 0;
        }
        let r = layer.source(k);
        let mut at = 0;
        for &(w, cols) in layer.parts {
            if c < at + cols {
                let x = w.get(r * cols + (c - at)).copied().unwrap_or(0.0);
                return if sc > 0.0 { libm::round(f64::from(x) / sc).clamp(-qmax, qmax) as i32 } else { 0 };
            }
            if c < at + even(cols) {
                return 0;
            }
            at += even(cols);
        }
        0
    };
    // A row's scale once per row: a per-row scale scans the whole row.
    let row_scale = |k: usize| if k < rows { scale(k) } else { 0.0 };
    let stride: usize = layer.parts.iter().map(|&(_, cols)| even(cols)).sum();
    match kind {
        WeightKind::I8 => {
            for p in 0..stored / 2 {
                let (sa, sb) = (row_scale(2 * p), row_scale(2 * p + 1));
                for c in 0..stride {
                    out.put(&((q(2 * p, sa, c) + 256 * q(2 * p + 1, sb, c)) as i16).to_le_bytes());
                }
            }
        }
        WeightKind::I16 => {
            for k in 0..stored {
                let sk = row_scale(k);
                for c in 0..stride {
                    out.put(&(q(k, sk, c) as i16).to_le_bytes());
                }
            }
        }
    }
    Ok(())
}

/// The largest `|x|` and `|act(W x + b)|` over the calibration frames (each of F features).
fn calibrate<'f>(model: &Model<'_>, frames: impl IntoIterator<Item = &'f [f32]>) -> (f64, f64) {
    let d = model.dims();
    let (f, e) = (usize::from(d.features), usize::from(d.embed));
    let layout = d.layout();
    let params = model.params();
    let w = params.get(layout.embed_w.0..layout.embed_w.1).unwrap_or(&[]);
    let b = params.get(layout.embed_b.0..layout.embed_b.1).unwrap_or(&[]);
    let (mut max_x, mut max_e) = (0f64, 0f64);
    for x in frames {
        max_x = x.iter().fold(max_x, |m, &v| m.max(f64::from(v).abs()));
        for (r, &br) in b.iter().enumerate().take(e) {
            let mut z = f64::from(br);
            for (wc, xc) in w.get(r * f..(r + 1) * f).unwrap_or(&[]).iter().zip(x) {
                z += f64::from(*wc) * f64::from(*xc);
            }
            let a = match d.activation {
                Activation::Identity => z,
                Activation::Relu => z.max(0.0),
                Activation::Tanh => libm::tanh(z),
            };
            max_e = max_e.max(a.abs());
        }
    }
    (max_x, max_e)
}

/// Quantizes `model` with weights of width `kind` into `out`, the input and embedding formats calibrated on
/// `frames` (each of the model's F features, normally the training data's), with `sections` after the payload (a
/// float model's sections carry over unchanged). Returns the blob's length; [`super::load`] reads it.
pub fn quantize<'f>(
    model: &Model<'_>,
    frames: impl IntoIterator<Item = &'f [f32]>,
    kind: WeightKind,
    sections: &[SectionRef<'_>],
    out: &mut [u8],
) -> Result<usize, QuantizeError> {
    let d = *model.dims();
    let needed = quantized_len(model, kind, sections);
    let got = out.len();
    let Some(out) = out.get_mut(..needed) else {
        return Err(QuantizeError::BufferTooSmall { needed, got });
    };
    let (max_x, max_e) = calibrate(model, frames);
    let frac_in = frac_bits_for(max_x);
    let frac_emb = if d.activation == Activation::Tanh { 15 } else { frac_bits_for(max_e) };
    let (fi, fe) = (i32::from(frac_in), i32::from(frac_emb));
    let (f, e, h, v) = (usize::from(d.features), usize::from(d.embed), usize::from(d.hidden), usize::from(d.vocab));
    let l = d.layout();
    let params = model.params();
    let p = |r: (usize, usize)| params.get(r.0..r.1).unwrap_or(&[]);
    let per_matrix = per_matrix_scales(kind);
    let weights_len = payload_len(&d, kind, per_matrix);
    let (z, hf) = (Z_FRAC as i32, H_FRAC as i32);
    {
        let mut c = Cursor { out: out.get_mut(HEADER_LEN..HEADER_LEN + weights_len).unwrap_or(&mut []), at: 0 };
        c.put(&[frac_in, frac_emb, u8::from(per_matrix), LAYOUT]);
        let embed_parts = [(p(l.embed_w), f)];
        push_layer(
            &mut c,
            &Layer {
                name: "embed",
                rows: e,
                parts: &embed_parts,
                bias: p(l.embed_b),
                f_in: fi,
                f_out: fe,
                units: false,
            },
            kind,
            per_matrix,
        )?;
        // The encoder cell reads the embedding and its hidden state both in the embedding's format.
        let enc_parts = [(p(l.enc_w_ih), e), (p(l.enc_w_hh), h)];
        push_layer(
            &mut c,
            &Layer {
                name: "encoder",
                rows: 4 * h,
                parts: &enc_parts,
                bias: p(l.enc_b),
                f_in: fe,
                f_out: z,
                units: true,
            },
            kind,
            per_matrix,
        )?;
        if d.kind == ModelKind::Anticipation {
            // The one-hot input is 1.0 in Q15, as is h.
            let dec_parts = [(p(l.dec_w_ih), v + 1), (p(l.dec_w_hh), h)];
            push_layer(
                &mut c,
                &Layer {
                    name: "decoder",
                    rows: 4 * h,
                    parts: &dec_parts,
                    bias: p(l.dec_b),
                    f_in: hf,
                    f_out: z,
                    units: true,
                },
                kind,
                per_matrix,
            )?;
        }
        let proj_parts = [(p(l.proj_w), h)];
        push_layer(
            &mut c,
            &Layer { name: "proj", rows: v, parts: &proj_parts, bias: p(l.proj_b), f_in: hf, f_out: z, units: false },
            kind,
            per_matrix,
        )?;
        // The payload's length is payload_len's by construction; a mismatch would be a writer bug.
        if c.at != weights_len {
            return Err(QuantizeError::Layout { expected: weights_len, written: c.at });
        }
    }
    finish_in_place(&d, kind.scalar(), weights_len, sections, out);
    Ok(needed)
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn layer_shifts_by_hand() {
        // 1.0: m = 2^15 at e = 15, below the smallest S: S = 17, L = 2.
        assert_eq!(layer_shifts(1.0), Some((2, 17)));
        // 2^-3: e = 18 -> S = 18, L = 0 (m = 2^15).
        assert_eq!(layer_shifts(0.125), Some((0, 18)));
        // 0.75 * 2^-10: e = 26, m = 0.75 * 2^16 = 49152.
        assert_eq!(layer_shifts(0.75 / 1024.0), Some((0, 26)));
        // Tiny factors: S = 32 (the mantissa below 2^15).
        assert_eq!(layer_shifts(1e-12), Some((0, 32)));
        assert_eq!(layer_shifts(0.0), Some((0, 32)));
        // Rounding up to 2^16 renormalises: (2 - 2^-20) * 2^15 rounds to 2^16, so e = 14 (m = 2^15).
        assert_eq!(layer_shifts(2.0 - 1.0 / 1048576.0), Some((3, 17)));
        // The largest factor L = 18 holds: 2^16 * 1.5 needs e = -1.
        assert_eq!(layer_shifts(65536.0 * 1.5), Some((18, 17)));
        assert_eq!(layer_shifts(131072.0 * 1.5), None);
        assert_eq!(layer_shifts(f64::NAN), None);
    }

    #[test]
    fn frac_bits_by_hand() {
        assert_eq!(frac_bits_for(0.0), 15);
        assert_eq!(frac_bits_for(0.99), 15);
        assert_eq!(frac_bits_for(1.0), 14); // 32768 does not fit
        assert_eq!(frac_bits_for(3.5), 13);
        assert_eq!(frac_bits_for(1e9), 0);
    }

    #[test]
    fn a_short_buffer_is_an_error_value() {
        let dims = crate::Dims::paper_anticipation(3, 2);
        let params = [0.25f32; 16384];
        let model = Model::new(dims, &params[..dims.param_count()]).unwrap();
        let needed = quantized_len(&model, WeightKind::I8, &[]);
        let mut out = [0u8; 64];
        let frames = [[0.5f32; 3]];
        assert_eq!(
            quantize(&model, frames.iter().map(|f| &f[..]), WeightKind::I8, &[], &mut out),
            Err(QuantizeError::BufferTooSmall { needed, got: 64 })
        );
        let mut out = [0u8; 16384];
        let n = quantize(&model, frames.iter().map(|f| &f[..]), WeightKind::I8, &[], &mut out).unwrap();
        assert_eq!(n, needed);
        assert!(super::super::load(&out[..n]).is_ok());
    }
}
