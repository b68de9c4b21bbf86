//! Quantization of a trained float model into predictor-core's fixed-point blob (scalar kind int8 or int16).
//!
//! - Layers: the embedding, each LSTM cell with its input and recurrent weights side by side (`[W_ih | W_hh]`,
//!   one row of the blob per gate row, in unit order) and the projection; see `predictor_core::fixed::model` for
//!   the layout.
//! - Input formats: `frac_in` is the largest number of fractional bits (at most 15) for which the largest `|x|` of
//!   the calibration frames fits i16; a frame is passed to the controller as `round(x * 2^frac_in)`, saturated.
//!   The embedding's `frac_emb` likewise from the largest embedding `|act(W x + b)|` over the calibration frames
//!   (15 for tanh, whose range is (-1, 1)). The encoder cell reads the embedding and the hidden state both in
//!   `frac_emb` (the core rounds h to it), so the weights of a gate row share one scale; the decoder reads the
//!   one-hot action and h in Q15.
//! - Weights: symmetric, `s_r = max |w| / Q` over the row (int8, `Q = 127`) or over the layer (int16,
//!   `Q = 32767`), `q = round(w / s_r)` (ties away from zero). A row of zeros has scale 0 and mantissa 0.
//! - Requantization of row `r`: `M_r = s_r * 2^(f_out - f_in)` (input format `f_in`, output format `f_out`) as
//!   `m_r * 2^(L - S)`, with the layer's `S` and `L` chosen so that the largest `m` is in [2^15, 2^16) (`L = 0`
//!   unless the largest `M` is 2^-1 or more, `S` at most 32).
//! - Biases: i16 with the most fractional bits the layer's largest bias allows, relative to the requantized format
//!   (`f_out - L` fractional bits), and the shift `bs` back to it.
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

    /// The model's metadata sections.
    pub fn meta(&self) -> Result<crate::meta::ModelMeta, LoadError> {
        predictor_core::format::Blob::parse(&self.blob).map(|b| crate::meta::ModelMeta::from_blob(&b))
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

/// One layer to quantize: its name (for errors), weight parts side by side (each row-major, `rows x cols`), bias,
/// input and output formats, and the order its rows are stored in (`order[k]` is the source row of stored row `k`).
struct Layer<'a> {
    name: &'a str,
    rows: usize,
    parts: &'a [(&'a [f32], usize)],
    bias: &'a [f32],
    f_in: i32,
    f_out: i32,
    order: Vec<usize>,
}

/// The stored order of a cell's rows: unit by unit, gates i, f, g, o (the float layout has the gates in blocks of
/// H).
fn unit_order(h: usize) -> Vec<usize> {
    (0..4 * h).map(|k| (k % 4) * h + k / 4).collect()
}

/// The layer's shifts `(L, S)` for its largest requantization factor `max_mult` (0 for none), or `None` when even
/// `L` = 18 cannot hold it.
fn layer_shifts(max_mult: f64) -> Option<(i32, i32)> {
    if !max_mult.is_finite() {
        return None;
    }
    if max_mult <= 0.0 {
        return Some((0, i32::from(fixed::model::MAX_SHIFT)));
    }
    // The exponent e = S - L that puts the largest mantissa in [2^15, 2^16).
    let mut e = 15 - max_mult.log2().floor() as i32;
    if (max_mult * 2f64.powi(e)).round() >= 65536.0 {
        e -= 1;
    }
    let (min_s, max_s) = (i32::from(fixed::model::MIN_SHIFT), i32::from(fixed::model::MAX_SHIFT));
    let (l, s) = if e > max_s {
        (0, max_s)
    } else if e >= min_s {
        (0, e)
    } else {
        (min_s - e, min_s)
    };
    (l <= i32::from(fixed::model::MAX_PRE_SHIFT)).then_some((l, s))
}

/// Appends one layer: header (`L`, `bs`, `S`), bias, requantization mantissas, weights (int8 rows in pairs).
fn push_layer(out: &mut Vec<u8>, layer: Layer<'_>, kind: WeightKind, per_matrix: bool) -> Result<(), AppError> {
    let Layer { name, rows, parts, bias, f_in, f_out, order } = layer;
    let qmax = match kind {
        WeightKind::I8 => 127.0,
        WeightKind::I16 => 32767.0,
    };
    let row_max = |r: usize| {
        parts
            .iter()
            .fold(0f64, |m, &(w, cols)| w[r * cols..(r + 1) * cols].iter().fold(m, |m, &x| m.max(f64::from(x).abs())))
    };
    let layer_max = (0..rows).map(row_max).fold(0f64, f64::max);
    // Stored row k holds source row order[k].
    let scale = |k: usize| if per_matrix { layer_max } else { row_max(order[k]) } / qmax;
    let mult = |r: usize| scale(r) * 2f64.powi(f_out - f_in);
    let max_mult = (0..rows).map(mult).fold(0f64, f64::max);
    let Some((l, s)) = layer_shifts(max_mult) else {
        return Err(AppError::Capacity(format!(
            "{name}: weights up to {layer_max} are beyond the fixed-point formats (requantization factor \
             {max_mult:e})"
        )));
    };
    // The bias in the requantized format (f_out - L fractional bits), as b * 2^bs.
    let bias_max = bias.iter().fold(0f64, |m, &x| m.max(f64::from(x).abs()));
    let mut bs = 0;
    while bs < i32::from(fixed::model::MAX_BIAS_SHIFT) && bias_max * 2f64.powi(f_out - l - bs) > 32767.0 {
        bs += 1;
    }
    out.extend_from_slice(&[l as u8, bs as u8, s as u8, 0]);
    // Rows are stored up to a multiple of 4; the padding rows are zeros.
    let stored = fixed::model::stored_rows(rows);
    for k in 0..stored {
        let b = order.get(k).map_or(0.0, |&src| f64::from(bias[src]));
        let q = (b * 2f64.powi(f_out - l - bs)).round().clamp(-32768.0, 32767.0) as i16;
        out.extend_from_slice(&q.to_le_bytes());
    }
    for k in 0..fixed::model::requant_records(rows, per_matrix) {
        let m = if k < rows { (mult(k) * 2f64.powi(s - l)).round().clamp(0.0, 65535.0) as u16 } else { 0 };
        out.extend_from_slice(&m.to_le_bytes());
    }
    pad4(out);
    // The quantized rows, each part rounded up to an even number of columns.
    let stride: usize = parts.iter().map(|&(_, cols)| fixed::model::even(cols)).sum();
    let q_row = |k: usize| -> Vec<i32> {
        let mut v = vec![0i32; stride];
        if k >= rows {
            return v;
        }
        let (sc, r) = (scale(k), order[k]);
        let mut at = 0;
        for &(w, cols) in parts {
            for (c, &x) in w[r * cols..(r + 1) * cols].iter().enumerate() {
                v[at + c] = if sc > 0.0 { (f64::from(x) / sc).round().clamp(-qmax, qmax) as i32 } else { 0 };
            }
            at += fixed::model::even(cols);
        }
        v
    };
    match kind {
        WeightKind::I8 => {
            for p in 0..stored / 2 {
                let (a, b) = (q_row(2 * p), q_row(2 * p + 1));
                for (qa, qb) in a.iter().zip(&b) {
                    out.extend_from_slice(&((qa + 256 * qb) as i16).to_le_bytes());
                }
            }
        }
        WeightKind::I16 => {
            for k in 0..stored {
                for q in q_row(k) {
                    out.extend_from_slice(&(q as i16).to_le_bytes());
                }
            }
        }
    }
    Ok(())
}

/// Zero bytes up to the next multiple of 4 (the payload starts at a multiple of 4 in the blob).
fn pad4(out: &mut Vec<u8>) {
    while !out.len().is_multiple_of(4) {
        out.push(0);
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
    payload.extend_from_slice(&[frac_in, frac_emb, u8::from(per_matrix), fixed::model::LAYOUT]);
    let embed_parts = [(p(l.embed_w), f)];
    fn layer<'a>(
        name: &'a str,
        rows: usize,
        parts: &'a [(&'a [f32], usize)],
        bias: &'a [f32],
        f_in: i32,
        f_out: i32,
    ) -> Layer<'a> {
        Layer { name, rows, parts, bias, f_in, f_out, order: (0..rows).collect() }
    }
    push_layer(&mut payload, layer("embed", e, &embed_parts, p(l.embed_b), fi, fe), kind, per_matrix)?;
    // The encoder cell reads the embedding and its hidden state both in the embedding's format.
    let enc_parts = [(p(l.enc_w_ih), e), (p(l.enc_w_hh), h)];
    let enc = Layer { order: unit_order(h), ..layer("encoder", 4 * h, &enc_parts, p(l.enc_b), fe, Z_FRAC) };
    push_layer(&mut payload, enc, kind, per_matrix)?;
    if d.kind == ModelKind::Anticipation {
        // The one-hot input is 1.0 in Q15, as is h.
        let dec_parts = [(p(l.dec_w_ih), v + 1), (p(l.dec_w_hh), h)];
        let dec = Layer { order: unit_order(h), ..layer("decoder", 4 * h, &dec_parts, p(l.dec_b), H_FRAC, Z_FRAC) };
        push_layer(&mut payload, dec, kind, per_matrix)?;
    }
    let proj_parts = [(p(l.proj_w), h)];
    push_layer(&mut payload, layer("proj", v, &proj_parts, p(l.proj_b), H_FRAC, Z_FRAC), kind, per_matrix)?;
    // The float model's sections (labels, features, recipe, training record) carry over unchanged.
    let bodies = model.meta.section_bodies()?;
    let sections = crate::meta::section_refs(&bodies);
    let area = predictor_core::format::area_len(&sections);
    let mut blob = vec![0u8; HEADER_LEN + payload.len() + area];
    let n = encode_raw(&d, kind.scalar(), &payload, &sections, &mut blob)
        .map_err(|e| AppError::Capacity(format!("cannot encode the fixed-point model: {e}")))?;
    blob.truncate(n);
    let q = QuantizedModel { blob };
    // The core validates what the host wrote; a failure here is a quantizer bug, reported rather than shipped.
    q.model().map_err(|e| AppError::Capacity(format!("the quantized model does not load: {e}")))?;
    predictor_core::format::Blob::parse(&q.blob)
        .map_err(|e| AppError::Capacity(format!("the quantized model's sections do not check: {e}")))?;
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use predictor_core::Dims;
    use predictor_core::fixed::model::even;

    /// The stored layout read back through the core: int8 rows in pairs, the cells' rows in unit order with
    /// `[W_ih | W_hh]` under one scale per row, padding rows and columns zero, the biases in the same order.
    #[test]
    fn stored_rows_follow_the_float_model() {
        // E and H odd, V + 1 odd: every part needs a padding column, 4H is a multiple of 4, E and V are not.
        let dims = Dims { features: 3, embed: 5, hidden: 3, vocab: 2, ..Dims::paper_anticipation(3, 2) };
        let params: Vec<f32> = (0..dims.param_count()).map(|i| ((i * 37 % 23) as f32 - 11.0) / 16.0).collect();
        let owned = OwnedModel { dims, params, meta: Default::default() };
        let frames = [[0.5f32, -0.25, 1.0]; 4];
        let q = quantize_with_frames(&owned, frames.iter().map(|f| &f[..]), WeightKind::I8).unwrap();
        let model = q.model().unwrap();
        let [embed, enc, dec, proj] = model.layers();
        let l = dims.layout();
        let p = &owned.params;
        let (e, h, v) = (5usize, 3usize, 2usize);
        // A cell: stored row 4j + k is gate k of unit j, source row k H + j.
        for (layer, ih, hh, b, inputs) in
            [(enc, l.enc_w_ih, l.enc_w_hh, l.enc_b, e), (dec, l.dec_w_ih, l.dec_w_hh, l.dec_b, v + 1)]
        {
            assert_eq!(layer.stride(), even(inputs) + even(h));
            for j in 0..h {
                for k in 0..4 {
                    let (stored, src) = (4 * j + k, k * h + j);
                    let w_ih = &p[ih.0 + src * inputs..ih.0 + (src + 1) * inputs];
                    let w_hh = &p[hh.0 + src * h..hh.0 + (src + 1) * h];
                    let max = w_ih.iter().chain(w_hh).fold(0f32, |m, &w| m.max(w.abs()));
                    let q = |w: f32| (f64::from(w) / (f64::from(max) / 127.0)).round() as i32;
                    for (c, &w) in w_ih.iter().enumerate() {
                        assert_eq!(layer.weight(stored, c), q(w), "row {stored} column {c}");
                    }
                    for (c, &w) in w_hh.iter().enumerate() {
                        assert_eq!(layer.weight(stored, even(inputs) + c), q(w), "row {stored} h column {c}");
                    }
                    assert_eq!(layer.weight(stored, inputs), 0, "padding column");
                    // The bias, in the requantized format: i16 steps of the layer's largest bias / 2^15.
                    let scale = 2f64.powi(24 - layer.pre_shift() as i32);
                    let largest = p[b.0..b.1].iter().fold(0f64, |m, &x| m.max(f64::from(x).abs())) * scale;
                    let want = f64::from(p[b.0 + src]) * scale;
                    let got = f64::from(layer.bias(stored));
                    assert!((got - want).abs() <= largest / 32767.0, "bias {stored}: {got} against {want}");
                }
            }
        }
        // The embedding and the projection keep their row order; their padding rows are zero.
        for (layer, w, rows, cols) in [(embed, l.embed_w, e, 3), (proj, l.proj_w, v, h)] {
            for r in 0..rows {
                let row = &p[w.0 + r * cols..w.0 + (r + 1) * cols];
                let max = row.iter().fold(0f32, |m, &x| m.max(x.abs()));
                for (c, &x) in row.iter().enumerate() {
                    assert_eq!(layer.weight(r, c), (f64::from(x) / (f64::from(max) / 127.0)).round() as i32);
                }
            }
            for r in rows..rows.next_multiple_of(4) {
                assert!((0..layer.stride()).all(|c| layer.weight(r, c) == 0), "padding row {r}");
                assert_eq!((layer.m(r), layer.bias(r)), (0, 0));
            }
        }
    }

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
        let mut q = Vec::new();
        quantize_frame(&[0.5, -1.25, 100.0, -100.0], 13, &mut q);
        assert_eq!(q, vec![4096, -10240, 32767, -32768]);
    }
}
