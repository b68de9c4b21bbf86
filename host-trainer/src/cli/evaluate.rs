//! `anticipate evaluate`: a saved model (either kind of blob) on data, and optionally its fixed-point versions beside
//! it. The data is matched to the model by name first ([`crate::meta::ModelMeta::conform`]): its labels renumbered
//! to the model's ids, its feature columns picked in the model's order; the fixed-point versions calibrate on that.

use super::DataArgs;
use crate::error::AppError;
use crate::eval::{Calibration, CoreModel, evaluate_anticipation_core, evaluate_intention_core, fixed as fixed_num};
use crate::export::AnyModel;
use crate::quant::{parse_weight_kind, quantize};
use predictor_core::ModelKind;
use serde::Serialize;
use std::path::Path;

/// One evaluation and the fixed-point ones beside it (`fixed` empty unless asked for).
#[derive(Serialize)]
struct WithFixed<E: Serialize> {
    #[serde(flatten)]
    eval: E,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    fixed: Vec<Fixed<E>>,
    /// Sequences of at most W frames: they give no window, so nothing of them is scored.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    short_sequences: Vec<String>,
}

/// A fixed-point model's evaluation.
#[derive(Serialize)]
struct Fixed<E: Serialize> {
    weights: String,
    bytes: usize,
    eval: E,
}

/// Runs `evaluate`.
pub fn run(
    path: &Path,
    data: &DataArgs,
    beams: usize,
    horizon: usize,
    fixed: &[String],
    json: bool,
    plot: Option<&Path>,
) -> Result<(), AppError> {
    let kinds = fixed.iter().map(|w| parse_weight_kind(w)).collect::<Result<Vec<_>, _>>()?;
    super::check::beams("beams", beams)?;
    super::check::horizon("horizon", horizon)?;
    if let Some(dir) = plot {
        super::check::output_folder("plot", dir)?;
    }
    let any = AnyModel::read(path)?;
    let owned = match (&any, kinds.is_empty()) {
        (_, true) => None,
        (AnyModel::F32(o), false) => Some(o),
        (AnyModel::Fixed(_), false) => {
            return Err(AppError::Usage(format!("{}: --fixed needs a float model to quantize", path.display())));
        }
    };
    let m = any.core(path)?;
    if plot.is_some() && m.dims().kind != ModelKind::Anticipation {
        return Err(AppError::Usage(format!(
            "--plot draws the per-action F1 of an anticipation model; {} is an intention model",
            path.display()
        )));
    }
    // The data as the model reads it (its label ids, its feature columns), before any evaluation or calibration.
    let ds = data.load_for_model(&any.meta(path)?, m.dims(), path)?;
    let mut short_sequences = Vec::new();
    if let predictor_core::ContextMode::Window(w) = m.dims().context {
        let w = usize::from(w);
        short_sequences = crate::train::windowless_sequences(&ds, w);
        super::check::DataNotes { short: short_sequences.clone() }.warn(w);
    }
    let all: Vec<usize> = (0..ds.sequences.len()).collect();
    let mut quantized = Vec::new();
    if let Some(o) = owned {
        for &k in &kinds {
            quantized.push((k.name(), quantize(o, &ds, &all, k)?));
        }
    }
    let models = quantized
        .iter()
        .map(|(name, q)| {
            let qm = q.model().map_err(|error| crate::export::model_error(path, error))?;
            Ok((*name, q.blob.len(), CoreModel::Fixed(qm)))
        })
        .collect::<Result<Vec<_>, AppError>>()?;
    match m.dims().kind {
        ModelKind::Anticipation => {
            let e = evaluate_anticipation_core(m, &ds, &all, beams, horizon)?;
            let mut fx = Vec::new();
            for &(name, bytes, qm) in &models {
                let eval = evaluate_anticipation_core(qm, &ds, &all, beams, horizon)?;
                fx.push(Fixed { weights: name.to_string(), bytes, eval });
            }
            if let Some(dir) = plot {
                let title = format!("Per-action F1 of {} on {} (N = {horizon}, K = {beams})", path.display(), ds.name);
                crate::plot::save(&e.classes.chart(&title), dir)?;
                let of = format!("{} on {} (N = {horizon}, K = {beams})", path.display(), ds.name);
                for chart in Calibration::charts(&of, (&e.next_step_calibration, &e.beam_calibration), None) {
                    crate::plot::save(&chart, dir)?;
                }
            }
            if json {
                super::print_json(&WithFixed { eval: e, fixed: fx, short_sequences });
                return Ok(());
            }
            println!("{} windows of {}, K = {beams}, N = {horizon}", e.windows, ds.name);
            let mut head = format!("{:>4}  {:>9}  {:>9}  {:>9}  {:>9}", "step", "greedy", "beam", "oracle", "support");
            for f in &fx {
                head += &format!("  {:>12}  {:>10}", format!("greedy {}", f.weights), "drop");
            }
            println!("{head}");
            for (i, s) in e.steps.iter().enumerate() {
                let mut line = format!(
                    "{:>4}  {:>9.3}  {:>9.3}  {:>9.3}  {:>9}",
                    s.step, s.greedy_f1, s.beam_f1, s.oracle_f1, s.support
                );
                for f in &fx {
                    let q = f.eval.steps[i].greedy_f1;
                    line += &format!("  {:>12.3}  {:>10}", q, fixed_num(s.greedy_f1 - q, 3, true));
                }
                println!("{line}");
            }
            println!("beam probability mass {:.3}", e.beam_mass);
            let ece = |c: &crate::eval::Calibration| format!("next-step calibration error {:.3}", c.ece());
            println!(
                "{} (top label, {} bins); beam calibration error {:.3} (each beam against its whole future)",
                ece(&e.next_step_calibration),
                crate::eval::CALIBRATION_BINS,
                e.beam_calibration.ece()
            );
            for f in &fx {
                println!(
                    "{}: {} bytes, beam probability mass {:.3}, {}",
                    f.weights,
                    f.bytes,
                    f.eval.beam_mass,
                    ece(&f.eval.next_step_calibration)
                );
            }
            println!(
                "  greedy: the most probable action at each step; beam: the most probable of the K beams\n  \
                 oracle: the fraction of windows whose true action at the step is in one of the K beams\n  \
                 support: the windows scored at the step (a future past the sequence's end is not scored)\n"
            );
            print!("{}", e.classes.table());
        }
        ModelKind::Intention => {
            let e = evaluate_intention_core(m, &ds, &all)?;
            let mut fx = Vec::new();
            for &(name, bytes, qm) in &models {
                fx.push(Fixed { weights: name.to_string(), bytes, eval: evaluate_intention_core(qm, &ds, &all)? });
            }
            if json {
                super::print_json(&WithFixed { eval: e, fixed: fx, short_sequences });
                return Ok(());
            }
            println!(
                "{} frames: per-frame accuracy {:.3}, after the last frame {:.3}",
                e.frames, e.accuracy, e.final_accuracy
            );
            println!("\n{:<16}  {:>7}  {:>9}  {:>6}  {:>5}", "intention", "frames", "precision", "recall", "F1");
            for c in &e.classes {
                println!("{:<16}  {:>7}  {:>9.3}  {:>6.3}  {:>5.3}", c.label, c.support, c.precision, c.recall, c.f1);
            }
            println!("confusion over the frames (rows: true intention, columns: the argmax, numbered as the rows)");
            for (r, row) in e.confusion.iter().enumerate() {
                let cells: Vec<String> = row.iter().map(|x| format!("{x:>6}")).collect();
                println!("{r:>3} {:<16}{}", e.classes[r].label, cells.join(""));
            }
            println!();
            for f in &fx {
                println!(
                    "{} ({} bytes): per-frame accuracy {:.3} ({} against f32), after the last frame {:.3}",
                    f.weights,
                    f.bytes,
                    f.eval.accuracy,
                    fixed_num(f.eval.accuracy - e.accuracy, 3, true),
                    f.eval.final_accuracy
                );
            }
        }
    }
    Ok(())
}
