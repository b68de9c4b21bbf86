//! Quantization of a trained float model into predictor-core's fixed-point blob (scalar kind int8 or int16): the
//! core's writer ([`predictor_core::host::quantize()`], whose documentation states the formats), fed with the
//! host's model, its calibration frames and its metadata sections.

use crate::data::Dataset;
use crate::error::AppError;
use crate::export::OwnedModel;
use predictor_core::LoadError;
use predictor_core::fixed::{self, QModel, WeightKind};
use std::path::Path;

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

/// A frame in the model's input format ([`predictor_core::fixed::quantize_input`] of each value).
pub fn quantize_frame(frame: &[f32], frac_in: u32, out: &mut Vec<i16>) {
    out.clear();
    out.extend(frame.iter().map(|&x| fixed::quantize_input(x, frac_in)));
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

/// [`quantize`] calibrated on any frames (each of the model's F features). The float model's sections (labels,
/// features, recipe, training record, temperature) carry over unchanged.
pub fn quantize_with_frames<'f>(
    model: &OwnedModel,
    frames: impl Iterator<Item = &'f [f32]>,
    kind: WeightKind,
) -> Result<QuantizedModel, AppError> {
    let m = model
        .model()
        .map_err(|e| AppError::Capacity(format!("the model does not fit the controller's capacities: {e}")))?;
    let bodies = model.meta.section_bodies()?;
    let sections = crate::meta::section_refs(&bodies);
    let mut blob = vec![0u8; predictor_core::host::quantized_len(&m, kind, &sections)];
    let n = predictor_core::host::quantize(&m, frames, kind, &sections, &mut blob)
        .map_err(|e| AppError::Capacity(e.to_string()))?;
    blob.truncate(n);
    let q = QuantizedModel { blob };
    // The core validates what it wrote; a failure here is a quantizer bug, reported rather than shipped.
    q.model().map_err(|e| AppError::Capacity(format!("the quantized model does not load: {e}")))?;
    predictor_core::format::Blob::parse(&q.blob)
        .map_err(|e| AppError::Capacity(format!("the quantized model's sections do not check: {e}")))?;
    Ok(q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use predictor_core::Dims;

    /// The stored column count of a part: rounded up to an even number.
    fn even(n: usize) -> usize {
        n.next_multiple_of(2)
    }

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
    fn frames_in_the_input_format_by_hand() {
        let mut q = Vec::new();
        quantize_frame(&[0.5, -1.25, 100.0, -100.0], 13, &mut q);
        assert_eq!(q, vec![4096, -10240, 32767, -32768]);
    }
}
