//! Quantization of a trained float model into predictor-core's fixed-point blob (scalar kind int8 or int16).
//!
//! - Weights: symmetric, `s_r = max |w| / Q` over the row (int8, `Q = 127`) or over the matrix (int16,
//!   `Q = 32767`), `q = round(w / s_r)` (ties away from zero). A row of zeros has scale 0 and requantization factor 0.
//! - Input format: `frac_in` is the largest number of fractional bits (at most 15) for which the largest `|x|` of
//!   the calibration frames fits i16; a frame is passed to the controller as `round(x * 2^frac_in)`, saturated.
//! - Embedding format: `frac_emb` likewise from the largest embedding `|act(W x + b)|` over the calibration frames
//!   (15 for tanh, whose range is (-1, 1)).
//! - Requantization factor of row `r` (see `predictor_core::fixed::model`): `M = s_r * 2^(f_out - f_in)`, written as
//!   `m * 2^-shift` with `m = round(M * 2^shift)` in [2^14, 2^15).
//! - Biases: i16 with the most fractional bits (at most the output format's `f_out`: `frac_emb` for the embedding,
//!   24 for gates and logits) that hold the block's largest bias, and a shift byte back to `f_out`.
//!
//! All of this is host arithmetic in f64 and runs once, at export; the controller's path is integer only.

use crate::data::Dataset;
use crate::error::AppError;
use crate::export::OwnedModel;
use predictor_core::fixed::{self, QModel, WeightKind};
use predictor_core::{Activation, LoadError, ModelKind, encode_raw, format::HEADER_LEN};
use std::path::Path;

/// Fractional bits of gate pre-activations and logits in the core (`predictor_core::fixed::arith::Z_FRAC`).
const Z_FRAC: i32 = predictor_core::fixed::arith::Z_FRAC as i32;
/// Fractional bits of the hidden state.
const H_FRAC: i32 = predictor_core::fixed::arith::H_FRAC as i32;

/// A quantized model: its blob, which the core reads in place.
#[derive(Clone, Debug, PartialEq)]
pub struct QuantizedModel {
    /// The blob (header and fixed-point payload).
    pub blob: Vec<u8>,
}

impl QuantizedModel {
    /// The core's validated view of the blob.
    pub fn model(&self) -> Result<QModel<'_>, LoadError> {
        fixed::load(&self.blob)
    }

    /// Writes the blob to `path` atomically.
    pub fn save(&self, path: &Path) -> Result<usize, AppError> {
        crate::data::write_atomic(path, &self.blob)?;
        Ok(self.blob.len())
    }
}

/// The weight width by its CLI name (`int8`, `int16`).
pub fn parse_weight_kind(name: &str) -> Result<WeightKind, AppError> {
    match name {
        "int8" | "i8" => Ok(WeightKind::I8),
        "int16" | "i16" => Ok(WeightKind::I16),
        other => Err(AppError::Usage(format!("unknown fixed-point weight width {other:?} (int8 or int16)"))),
    }
}

/// The CLI name of a weight width.
pub fn weight_kind_name(kind: WeightKind) -> &'static str {
    match kind {
        WeightKind::I8 => "int8",
        WeightKind::I16 => "int16",
    }
}

/// The largest number of fractional bits (0..=15) that keeps `max_abs` within i16.
fn frac_bits_for(max_abs: f64) -> u8 {
    let mut f = 15u8;
    while f > 0 && max_abs * f64::from(1u32 << f) > 32767.0 {
        f -= 1;
    }
    f
}

/// A frame in the model's input format ([`predictor_core::fixed::quantize_input`] of each value).
pub fn quantize_frame(frame: &[f32], frac_in: u32, out: &mut Vec<i16>) {
    out.clear();
    out.extend(frame.iter().map(|&x| fixed::quantize_input(x, frac_in)));
}

/// One matrix to quantize: its name (for errors), weights, shape, and input and output formats.
struct Block<'a> {
    name: &'a str,
    w: &'a [f32],
    rows: usize,
    cols: usize,
    f_in: i32,
    f_out: i32,
}

/// Appends one matrix block: requantization records (one per row, or one for the matrix), then the weights.
fn push_matrix(out: &mut Vec<u8>, b: Block<'_>, kind: WeightKind, per_matrix: bool) -> Result<(), AppError> {
    let Block { name, w, rows, cols, f_in, f_out } = b;
    let qmax = match kind {
        WeightKind::I8 => 127.0,
        WeightKind::I16 => 32767.0,
    };
    let abs_max = |xs: &[f32]| xs.iter().fold(0f64, |m, &x| m.max(f64::from(x).abs()));
    let matrix_max = abs_max(w);
    let mut weights = Vec::with_capacity(rows * cols * kind.bytes());
    for r in 0..rows {
        let row = &w[r * cols..(r + 1) * cols];
        let max = if per_matrix { matrix_max } else { abs_max(row) };
        let scale = max / qmax;
        let Some((m, shift)) = requant_factor(scale * 2f64.powi(f_out - f_in)) else {
            return Err(AppError::Capacity(format!(
                "{name} row {r}: weights up to {max} are beyond the fixed-point formats (gates and logits are limited \
                 to +-128)"
            )));
        };
        if !per_matrix || r == 0 {
            out.extend_from_slice(&(m as i16).to_le_bytes());
            out.push(shift as u8);
        }
        for &x in row {
            let q = if scale > 0.0 { (f64::from(x) / scale).round().clamp(-qmax, qmax) } else { 0.0 };
            match kind {
                WeightKind::I8 => weights.push(q as i8 as u8),
                WeightKind::I16 => weights.extend_from_slice(&(q as i16).to_le_bytes()),
            }
        }
    }
    out.extend_from_slice(&weights);
    Ok(())
}

/// `M` as `m * 2^-shift` with `m` in [2^14, 2^15) and `shift` in 1..=62; (0, 1) for `M` = 0 or below 2^-48;
/// `None` when `M` is 2^14 or more (or not finite), which the format cannot hold.
fn requant_factor(mult: f64) -> Option<(i32, u32)> {
    if !mult.is_finite() {
        return None;
    }
    if mult <= 0.0 {
        return Some((0, 1));
    }
    let mut shift = 14 - mult.log2().floor() as i32;
    let mut m = (mult * 2f64.powi(shift)).round();
    if m >= 32768.0 {
        m /= 2.0;
        shift -= 1;
    }
    if shift > 62 {
        return Some((0, 1));
    }
    if shift < 1 {
        return None;
    }
    Some((m as i32, shift as u32))
}

/// Appends a bias block for an output format of `f_out` fractional bits: the i16 values carry the most fractional
/// bits `bf <= f_out` that hold the largest bias, and the shift byte is `f_out - bf`.
fn push_bias(out: &mut Vec<u8>, b: &[f32], f_out: i32) {
    let max = b.iter().fold(0f64, |m, &x| m.max(f64::from(x).abs()));
    let mut bf = f_out;
    while bf > f_out - i32::from(predictor_core::fixed::model::MAX_BIAS_SHIFT) && max * 2f64.powi(bf) > 32767.0 {
        bf -= 1;
    }
    out.push((f_out - bf) as u8);
    for &x in b {
        let q = (f64::from(x) * 2f64.powi(bf)).round().clamp(-32768.0, 32767.0) as i16;
        out.extend_from_slice(&q.to_le_bytes());
    }
}

/// The largest `|x|` and `|act(W x + b)|` over the calibration frames (each of F features).
fn calibrate<'f>(model: &OwnedModel, frames: impl Iterator<Item = &'f [f32]>) -> (f64, f64) {
    let d = model.dims;
    let (f, e) = (usize::from(d.features), usize::from(d.embed));
    let layout = d.layout();
    let w = &model.params[layout.embed_w.0..layout.embed_w.1];
    let b = &model.params[layout.embed_b.0..layout.embed_b.1];
    let (mut max_x, mut max_e) = (0f64, 0f64);
    for x in frames {
        max_x = x.iter().fold(max_x, |m, &v| m.max(f64::from(v).abs()));
        for r in 0..e {
            let mut z = f64::from(b[r]);
            for (wc, xc) in w[r * f..(r + 1) * f].iter().zip(x) {
                z += f64::from(*wc) * f64::from(*xc);
            }
            let a = match d.activation {
                Activation::Identity => z,
                Activation::Relu => z.max(0.0),
                Activation::Tanh => z.tanh(),
            };
            max_e = max_e.max(a.abs());
        }
    }
    (max_x, max_e)
}

/// The scale granularity the quantizer uses for a weight width: one scale per row for int8 (where a row of small
/// weights would otherwise lose most of its 8 bits), one per matrix for int16 (16 bits leave room, and it saves a
/// record per row).
pub fn per_matrix_scales(kind: WeightKind) -> bool {
    kind == WeightKind::I16
}

/// Quantizes `model` with weights of width `kind`, calibrating the input and embedding formats on the frames of
/// `calib` (sequence indices of `ds`, normally the training sequences).
pub fn quantize(
    model: &OwnedModel,
    ds: &Dataset,
    calib: &[usize],
    kind: WeightKind,
) -> Result<QuantizedModel, AppError> {
    let f = ds.feature_names.len();
    let frames = calib.iter().flat_map(|&s| {
        let seq = &ds.sequences[s];
        (0..seq.len()).map(move |t| seq.frame(t, f))
    });
    quantize_with_frames(model, frames, kind)
}

/// [`quantize`] calibrated on any frames (each of the model's F features).
pub fn quantize_with_frames<'f>(
    model: &OwnedModel,
    frames: impl Iterator<Item = &'f [f32]>,
    kind: WeightKind,
) -> Result<QuantizedModel, AppError> {
    model
        .model()
        .map_err(|e| AppError::Capacity(format!("the model does not fit the controller's capacities: {e}")))?;
    let d = model.dims;
    let (max_x, max_e) = calibrate(model, frames);
    let frac_in = frac_bits_for(max_x);
    let frac_emb = if d.activation == Activation::Tanh { 15 } else { frac_bits_for(max_e) };
    let (fi, fe) = (i32::from(frac_in), i32::from(frac_emb));
    let (f, e, h, v) = (usize::from(d.features), usize::from(d.embed), usize::from(d.hidden), usize::from(d.vocab));
    let l = d.layout();
    let p = |r: (usize, usize)| &model.params[r.0..r.1];
    let per_matrix = per_matrix_scales(kind);
    let mut payload = Vec::with_capacity(fixed::payload_len(&d, kind, per_matrix));
    payload.extend_from_slice(&[frac_in, frac_emb, u8::from(per_matrix), 0]);
    let blk = |name, r, rows, cols, f_in, f_out| Block { name, w: p(r), rows, cols, f_in, f_out };
    push_matrix(&mut payload, blk("embed.weight", l.embed_w, e, f, fi, fe), kind, per_matrix)?;
    push_bias(&mut payload, p(l.embed_b), fe);
    push_matrix(&mut payload, blk("encoder.weight_ih", l.enc_w_ih, 4 * h, e, fe, Z_FRAC), kind, per_matrix)?;
    push_matrix(&mut payload, blk("encoder.weight_hh", l.enc_w_hh, 4 * h, h, H_FRAC, Z_FRAC), kind, per_matrix)?;
    push_bias(&mut payload, p(l.enc_b), Z_FRAC);
    if d.kind == ModelKind::Anticipation {
        // The one-hot input is 1.0 in Q15.
        push_matrix(
            &mut payload,
            blk("decoder.weight_ih", l.dec_w_ih, 4 * h, v + 1, H_FRAC, Z_FRAC),
            kind,
            per_matrix,
        )?;
        push_matrix(&mut payload, blk("decoder.weight_hh", l.dec_w_hh, 4 * h, h, H_FRAC, Z_FRAC), kind, per_matrix)?;
        push_bias(&mut payload, p(l.dec_b), Z_FRAC);
    }
    push_matrix(&mut payload, blk("proj.weight", l.proj_w, v, h, H_FRAC, Z_FRAC), kind, per_matrix)?;
    push_bias(&mut payload, p(l.proj_b), Z_FRAC);
    let mut blob = vec![0u8; HEADER_LEN + payload.len()];
    let n = encode_raw(&d, kind.scalar(), &payload, &mut blob)
        .map_err(|e| AppError::Capacity(format!("cannot encode the fixed-point model: {e}")))?;
    blob.truncate(n);
    let q = QuantizedModel { blob };
    // The core validates what the host wrote; a failure here is a quantizer bug, reported rather than shipped.
    q.model().map_err(|e| AppError::Capacity(format!("the quantized model does not load: {e}")))?;
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requant_factor_by_hand() {
        // 1.0 = 2^14 * 2^-14.
        assert_eq!(requant_factor(1.0), Some((16384, 14)));
        // 0.75 = 24576 * 2^-15.
        assert_eq!(requant_factor(0.75), Some((24576, 15)));
        // 3.0 = 24576 * 2^-13.
        assert_eq!(requant_factor(3.0), Some((24576, 13)));
        assert_eq!(requant_factor(0.0), Some((0, 1)));
        assert_eq!(requant_factor(1e-30), Some((0, 1)));
        // Rounding up to 2^15 renormalises: (2 - 2^-20) rounds to 2^15 * 2^-14 -> 2^14 * 2^-13.
        assert_eq!(requant_factor(2.0 - 1.0 / 1048576.0), Some((16384, 13)));
        // 2^13 * 1.5 needs shift 1; 2^14 would need shift 0.
        assert_eq!(requant_factor(12288.0), Some((24576, 1)));
        assert_eq!(requant_factor(16384.0), None);
        assert_eq!(requant_factor(f64::NAN), None);
    }

    #[test]
    fn frac_bits_by_hand() {
        assert_eq!(frac_bits_for(0.0), 15);
        assert_eq!(frac_bits_for(0.99), 15);
        assert_eq!(frac_bits_for(1.0), 14); // 32768 does not fit
        assert_eq!(frac_bits_for(3.5), 13);
        assert_eq!(frac_bits_for(1e9), 0);
        let mut q = Vec::new();
        quantize_frame(&[0.5, -1.25, 100.0, -100.0], 13, &mut q);
        assert_eq!(q, vec![4096, -10240, 32767, -32768]);
    }
}
