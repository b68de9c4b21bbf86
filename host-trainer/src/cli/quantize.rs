//! `anticipate quantize`: a float blob to a fixed-point one, calibrated on data.

use super::DataArgs;
use crate::error::AppError;
use crate::export::OwnedModel;
use crate::quant::{parse_weight_kind, quantize, weight_kind_name};
use std::path::Path;

/// Quantizes the float model at `model` with `weights` (int8 or int16) and writes the blob, with the float model's
/// sections, to `out` atomically (`out` must not be `model`).
pub fn run(model: &Path, data: &DataArgs, weights: &str, out: &Path) -> Result<(), AppError> {
    let kind = parse_weight_kind(weights)?;
    if super::upgrade::same_file(model, out) {
        return Err(AppError::Usage(format!(
            "--out {} is the --model file itself: write the fixed-point blob to another path",
            out.display()
        )));
    }
    let owned = OwnedModel::read(model)?;
    // Calibrate on the data as the model reads it: its label ids and feature columns, matched by name (conform
    // refuses data without the model's F columns).
    let ds = data.load_for_model(&owned.meta, &owned.dims, model)?;
    let all: Vec<usize> = (0..ds.sequences.len()).collect();
    let q = quantize(&owned, &ds, &all, kind)?;
    let qm = q.model().map_err(|error| AppError::Model { path: out.to_path_buf(), error })?;
    let float_bytes = owned.to_blob()?.len();
    let bytes = q.save(out)?;
    println!(
        "wrote {} ({} weights, {bytes} bytes, {:.2}x smaller than the {float_bytes}-byte f32 blob; input Q{}, \
         embedding Q{}, calibrated on {} frames of {})",
        out.display(),
        weight_kind_name(kind),
        float_bytes as f64 / bytes as f64,
        qm.frac_in(),
        qm.frac_emb(),
        ds.num_frames(),
        ds.name
    );
    Ok(())
}
