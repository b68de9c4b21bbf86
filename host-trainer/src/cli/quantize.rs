//! `anticipate quantize`: a float blob to a fixed-point one, calibrated on data.

use super::DataArgs;
use crate::error::AppError;
use crate::export::OwnedModel;
use crate::quant::{parse_weight_kind, quantize};
use std::path::Path;

/// Quantizes the float model at `model` with `weights` (int8 or int16) and writes the blob, with the float model's
/// sections, to `out` atomically (`out` must not be `model`).
pub fn run(model: &Path, data: &DataArgs, weights: &str, out: &Path, json: bool) -> Result<(), AppError> {
    let kind = parse_weight_kind(weights)?;
    let mut inputs = data.input_paths();
    inputs.push(("model", model));
    super::check::output_file("out", out, &inputs)?;
    let owned = OwnedModel::read(model)?;
    // Calibrate on the data as the model reads it: its label ids and feature columns, matched by name (conform
    // refuses data without the model's F columns).
    let ds = data.load_for_model(&owned.meta, &owned.dims, model)?;
    let all: Vec<usize> = (0..ds.sequences.len()).collect();
    let q = quantize(&owned, &ds, &all, kind)?;
    let qm = q.model().map_err(|error| AppError::Model { path: out.to_path_buf(), error })?;
    let float_bytes = owned.to_blob()?.len();
    let bytes = q.save(out)?;
    let value = serde_json::json!({
        "model": out.display().to_string(),
        "weights": kind.name(),
        "bytes": bytes,
        "float_bytes": float_bytes,
        "frac_in": qm.frac_in(),
        "frac_emb": qm.frac_emb(),
        "calibration_frames": ds.num_frames(),
        "calibration_data": ds.name,
    });
    super::emit(json, super::is_stdout(out), &value, || {
        format!(
            "wrote {} ({} weights, {bytes} bytes, {:.2}x smaller than the {float_bytes}-byte f32 blob; input Q{}, \
             embedding Q{}, calibrated on {} frames of {})",
            out.display(),
            kind.name(),
            float_bytes as f64 / bytes as f64,
            qm.frac_in(),
            qm.frac_emb(),
            ds.num_frames(),
            ds.name
        )
    });
    Ok(())
}
