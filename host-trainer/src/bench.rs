//! `anticipate bench`: the core's speed on this machine at the paper's sizes (F = 32, E = 50, H = 20, V = 11), and the
//! trainer's epoch time on the built-in CAD-120-like data. Each figure is the best of many repetitions, which
//! is the most repeatable statistic on a shared machine; `cargo bench -p predictor-core` gives criterion's
//! distributions for the core.

use crate::error::AppError;
use crate::eval::HostAnticipator;
use crate::rng::Rng;
use crate::train::{TrainConfig, Trainer};
use predictor_core::{ContextMode, Dims, Model, ModelKind};
use serde::Serialize;
use std::hint::black_box;
use std::time::Instant;

/// The measured figures.
#[derive(Debug, Serialize)]
pub struct BenchReport {
    /// Microseconds per encoder step (embedding + LSTM step, streaming context).
    pub encoder_step_us: f64,
    /// Microseconds for 3 frames then beam search K = 11, N = 8 (window context, as the paper). The model has an END
    /// action, and a beam that has ended is not decoded further, so this depends on how soon beams end.
    pub full_predict_us: f64,
    /// The same without an END action: every beam is decoded at every step (1 + 7 x 11 = 78 decoder steps), the
    /// worst case.
    pub full_predict_all_live_us: f64,
    /// Microseconds for 3 frames then greedy decoding, N = 8.
    pub greedy_predict_us: f64,
    /// Milliseconds per training epoch (best and mean over the timed epochs).
    pub epoch_ms_best: f64,
    /// Mean milliseconds per epoch.
    pub epoch_ms_mean: f64,
    /// Training windows per epoch.
    pub train_windows: usize,
}

fn dims(context: ContextMode) -> Dims {
    Dims { context, ..Dims::paper_anticipation(32, 11) }
}

/// Best microseconds for 3 frames then a prediction of width `k`, N = 8, with the window-context model `model`.
fn predict_us(model: Model<'_>, frames: &[Vec<f32>], k: usize, reps: usize) -> Result<f64, predictor_core::Error> {
    let mut ant = Box::new(HostAnticipator::new(predictor_core::host::host_model(model))?);
    Ok(best_us(100, reps, || {
        ant.reset();
        for f in frames {
            let _ = ant.step(black_box(f));
        }
        let _ = black_box(ant.predict(8, k, None));
    }))
}

/// Best time per call of `f`, over `rounds` rounds of `reps` calls.
fn best_us(rounds: usize, reps: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..rounds {
        let t = Instant::now();
        for _ in 0..reps {
            f();
        }
        best = best.min(t.elapsed().as_secs_f64() / reps as f64);
    }
    best * 1e6
}

/// Runs the benchmarks and prints them.
pub fn run(json: bool, epochs: usize) -> Result<(), AppError> {
    let mut rng = Rng::new(1);
    let frames: Vec<Vec<f32>> = (0..3).map(|_| (0..32).map(|_| rng.uniform(-1.0, 1.0)).collect()).collect();
    let err = |e: predictor_core::LoadError| AppError::Capacity(e.to_string());
    let core = |e: predictor_core::Error| AppError::Internal(format!("predictor-core: {e}"));

    let d = dims(ContextMode::Streaming);
    let p: Vec<f32> = (0..d.param_count()).map(|_| rng.uniform(-0.3, 0.3)).collect();
    let model = Model::new(d, &p).map_err(err)?;
    let mut ant = Box::new(HostAnticipator::new(predictor_core::host::host_model(model)).map_err(core)?);
    let encoder_step_us = best_us(200, 500, || {
        let _ = black_box(ant.step(black_box(&frames[0])));
    });

    let d = dims(ContextMode::Window(3));
    let p: Vec<f32> = (0..d.param_count()).map(|_| rng.uniform(-0.3, 0.3)).collect();
    let model = Model::new(d, &p).map_err(err)?;
    let full_predict_us = predict_us(model, &frames, 11, 20).map_err(core)?;
    let greedy_predict_us = predict_us(model, &frames, 1, 50).map_err(core)?;
    let d_live = Dims { has_end: false, ..d };
    let p: Vec<f32> = (0..d_live.param_count()).map(|_| rng.uniform(-0.3, 0.3)).collect();
    let live = Model::new(d_live, &p).map_err(err)?;
    let full_predict_all_live_us = predict_us(live, &frames, 11, 20).map_err(core)?;

    let ds = crate::data::cad120_like(&Default::default());
    let all: Vec<usize> = (0..ds.sequences.len()).collect();
    let cfg = TrainConfig { max_epochs: epochs.max(1), patience: 0, ..TrainConfig::default() };
    let mut trainer = Trainer::new(ModelKind::Anticipation, &ds, &all, &cfg)?;
    let mut times = Vec::new();
    while let Some(s) = trainer.run_epoch() {
        times.push(s.seconds * 1e3);
    }
    let (train_windows, _) = trainer.example_counts();
    let report = BenchReport {
        encoder_step_us,
        full_predict_us,
        full_predict_all_live_us,
        greedy_predict_us,
        epoch_ms_best: times.iter().copied().fold(f64::INFINITY, f64::min),
        epoch_ms_mean: times.iter().sum::<f64>() / times.len().max(1) as f64,
        train_windows,
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&report).unwrap_or_default());
    } else {
        println!("predictor-core on this machine (F = 32, E = 50, H = 20, V = 11; best of many runs):");
        println!("  encoder step                     {:>9.3} us", report.encoder_step_us);
        println!("  full predict (3 frames, K = 11, N = 8) {:>7.2} us", report.full_predict_us);
        println!("    without END (every beam live)  {:>9.2} us", report.full_predict_all_live_us);
        println!("  greedy predict (3 frames, N = 8) {:>9.2} us", report.greedy_predict_us);
        println!("training, built-in CAD-120-like data ({} training windows, batch 32):", report.train_windows);
        println!(
            "  epoch                            {:>9.1} ms best, {:.1} ms mean",
            report.epoch_ms_best, report.epoch_ms_mean
        );
    }
    Ok(())
}
