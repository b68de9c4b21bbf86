#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure
//! The experiments on small configurations: each asserts values that follow from how it is defined (probabilities
//! that sum to one, mass that grows with K and reaches 1, beam search equal to enumeration when K >= V^N), that
//! learning happened (accuracy rises above chance, validation loss falls), that the wrapper method recovers the
//! lead the ACTICIPATE-like generator plants, and that the files written read back to the same numbers.

use host_trainer::data::synth::{ActicipateLikeConfig, Cad120LikeConfig, acticipate_like, cad120_like};
use host_trainer::experiments::{
    self, BeamMassParams, Cell, ContextSizeParams, DecodingParams, Experiment, FeatureImportanceParams,
    IntentionBudget, IntentionOverTimeParams, PredictionLengthParams, Setup, Table,
};
use host_trainer::train::TrainConfig;
use std::path::PathBuf;

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("anticipate-exp-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small CAD-120-like set: 4 subjects x 10 activities x 1, short sequences.
fn small_cad() -> host_trainer::data::Dataset {
    cad120_like(&Cad120LikeConfig { repetitions: 1, max_steps: 25, ..Cad120LikeConfig::default() })
}

fn setup(epochs: usize, folds: usize) -> Setup {
    Setup {
        train: TrainConfig { max_epochs: epochs, patience: 0, ..TrainConfig::default() },
        folds,
        threads: 2,
        progress: None,
    }
}

fn col(t: &Table, name: &str) -> Vec<f64> {
    t.column(name).unwrap_or_else(|| panic!("no column `{name}` in {:?}", t.columns))
}

#[test]
fn intention_accuracy_rises_above_chance_and_distributions_sum_to_one() {
    let ds = acticipate_like(&ActicipateLikeConfig { trials: 48, subjects: 4, ..ActicipateLikeConfig::default() });
    let s = Setup { train: TrainConfig::default(), folds: 2, threads: 2, progress: None };
    // A short budget: the test asks for learning, not for convergence.
    let p =
        IntentionOverTimeParams { budget: IntentionBudget { epochs: 60, ..IntentionBudget::default() }, trial: None };
    let e = experiments::intention_over_time(&ds, &s, &p).unwrap();
    let acc = e.table("accuracy-over-time").unwrap();
    let a = col(acc, "accuracy mean");
    let shortest = ds.sequences.iter().map(|q| q.len()).min().unwrap();
    assert_eq!(a.len(), shortest);
    // At the first frame nothing has moved: about chance (1/6). After the reach, far above.
    assert!(a[0] < 0.4, "first-frame accuracy {}", a[0]);
    let last = *a.last().unwrap();
    assert!(last > 0.9 && last > a[0] + 0.5, "accuracy {} -> {last}", a[0]);
    // Time axis: n frames at 120 Hz.
    assert_eq!(col(acc, "time (ms)")[11], 100.0);
    let dist = e.table("trial-distribution").unwrap();
    for r in &dist.rows {
        let sum: f64 = r[3..].iter().map(|c| c.num().unwrap()).sum();
        assert!((sum - 1.0).abs() < 1e-5, "row sums to {sum}");
    }
}

#[test]
fn the_wrapper_method_recovers_the_planted_gaze_lead() {
    // The default generator (120 trials by 8 subjects) on one data seed and 3 folds (80 training trials per fold,
    // near the default run's 90), with the experiment's default training budget. Tolerance: two frames at 120 Hz
    // (16.7 ms); the default run's lead varies by about 7 ms between data seeds.
    let s = Setup { train: TrainConfig::default(), folds: 3, threads: 2, progress: None };
    let p = FeatureImportanceParams { data_seeds: vec![7], ..FeatureImportanceParams::default() };
    let e = experiments::feature_importance(None, &s, &p).unwrap();
    let lead = e.table("lead").unwrap();
    let pair = |a: &str, b: &str| {
        lead.rows
            .iter()
            .find(|r| r[0] == Cell::from(a) && r[1] == Cell::from(b))
            .unwrap_or_else(|| panic!("{a} over {b}"))
    };
    let frame = 1000.0 / 120.0;
    let planted = 11.0 * frame;
    let tolerance = 2.0 * frame;
    let measured = |a: &str, b: &str| pair(a, b)[2].num().unwrap();
    // The planted lead is the generator's onset lead for a subset with the gaze over one without it, 0 otherwise.
    assert!((pair("gaze", "joint")[5].num().unwrap() - planted).abs() < 1e-9);
    assert!((pair("joint+gaze", "joint")[5].num().unwrap() - planted).abs() < 1e-9);
    assert_eq!(pair("joint+gaze", "gaze")[5].num(), Some(0.0));
    // The gaze alone against the body alone, and (the paper's comparison) the gaze added to the body against the body
    // alone: both the planted lead, within the tolerance.
    for (a, b) in [("gaze", "joint"), ("joint+gaze", "joint")] {
        let m = measured(a, b);
        assert!(
            (m - planted).abs() < tolerance,
            "{a} over {b}: measured {m:.1} ms, planted {planted:.1} ms\n{}",
            e.to_text()
        );
    }
    // The model given both groups reads the gaze as early as the model given only the gaze.
    let both = measured("joint+gaze", "gaze");
    assert!(both.abs() < tolerance, "joint+gaze over gaze: {both:.1} ms\n{}", e.to_text());
    // The median of the per-trial leads agrees with the mean of the per-fold means.
    let median = pair("joint+gaze", "joint")[8].num().unwrap();
    assert!((median - planted).abs() < tolerance, "median per-trial lead {median:.1} ms\n{}", e.to_text());
    // Every subset, and per-fold rows for every pair; every test trial is decided.
    let dec = e.table("decision-times").unwrap();
    assert_eq!(dec.rows.iter().map(|r| r[0].display()).collect::<Vec<_>>(), ["joint", "gaze", "joint+gaze"]);
    assert_eq!(e.table("lead-per-fold").unwrap().rows.len(), 3 * 3);
    // The distribution rows: per subset, from the trial start and from both planted onsets, each over the decided
    // trials, quantiles in order, the hand onset 11 frames after the gaze onset.
    let dist = e.table("decision-distribution").unwrap();
    assert_eq!(dist.rows.len(), 3 * 3);
    for r in &dist.rows {
        let q: Vec<f64> = r[5..10].iter().map(|c| c.num().unwrap()).collect();
        assert!(q.windows(2).all(|w| w[0] <= w[1]), "{r:?}");
    }
    for subset in ["joint", "gaze", "joint+gaze"] {
        let from = |reference: &str| {
            dist.rows.iter().find(|r| r[0] == Cell::from(subset) && r[1] == Cell::from(reference)).unwrap()[3]
                .num()
                .unwrap()
        };
        assert!((from("gaze onset") - from("hand onset") - planted).abs() < 1e-9, "{subset}");
    }
}

#[test]
fn f1_is_above_chance_for_every_training_length() {
    let ds = small_cad();
    let e =
        experiments::prediction_length(&ds, &setup(15, 2), &PredictionLengthParams { horizons: vec![1, 3], beams: 4 })
            .unwrap();
    let t = e.table("f1-by-step").unwrap();
    assert_eq!(col(t, "training N"), [1.0, 3.0, 3.0, 3.0]);
    assert_eq!(col(t, "step"), [1.0, 1.0, 2.0, 3.0]);
    for (i, f) in col(t, "greedy F1").iter().enumerate() {
        assert!((0.0..=1.0).contains(f));
        if col(t, "step")[i] == 1.0 {
            // 10 sub-activities: chance is 0.1.
            assert!(*f > 0.3, "step-1 F1 {f}");
        }
    }
    for (o, b) in col(t, "oracle F1").iter().zip(col(t, "best-beam F1")) {
        assert!(*o >= b - 1e-12, "oracle@K {o} below the best beam {b}");
    }
}

#[test]
fn beam_mass_grows_with_k_shrinks_with_n_and_is_one_when_every_future_is_kept() {
    let ds = small_cad();
    let p = BeamMassParams { beams: vec![1, 2, 4, 11], horizons: vec![1, 2, 4] };
    let e = experiments::beam_mass(&ds, &setup(10, 2), &p).unwrap();
    let t = e.table("beam-mass").unwrap();
    let mass = |n: f64, k: f64| {
        t.rows.iter().find(|r| r[0].num() == Some(n) && r[1].num() == Some(k)).unwrap()[2].num().unwrap()
    };
    for n in [1.0, 2.0, 4.0] {
        let ms: Vec<f64> = [1.0, 2.0, 4.0, 11.0].iter().map(|&k| mass(n, k)).collect();
        assert!(ms.windows(2).all(|w| w[1] >= w[0] - 1e-6), "N = {n}: {ms:?}");
        assert!(ms.iter().all(|&m| m > 0.0 && m <= 1.0 + 1e-5), "{ms:?}");
    }
    // V = 11 (10 labels + END): 11 beams over one step hold every future.
    assert!((mass(1.0, 11.0) - 1.0).abs() < 1e-5, "{}", mass(1.0, 11.0));
    // A longer future is split over more sequences: the same K holds less.
    for k in [1.0, 2.0, 4.0, 11.0] {
        assert!(mass(2.0, k) <= mass(1.0, k) + 1e-6 && mass(4.0, k) <= mass(2.0, k) + 1e-6);
    }
}

#[test]
fn validation_loss_falls_for_every_context_size() {
    let ds = small_cad();
    let e =
        experiments::context_size(&ds, &setup(0, 2), &ContextSizeParams { hidden: vec![5, 40], epochs: 6 }).unwrap();
    let t = e.table("validation-loss").unwrap();
    assert_eq!(t.rows.len(), 2 * 7);
    for h in [5.0, 40.0] {
        let rows: Vec<&Vec<Cell>> = t.rows.iter().filter(|r| r[0].num() == Some(h)).collect();
        let it: Vec<f64> = rows.iter().map(|r| r[2].num().unwrap()).collect();
        assert_eq!(it[0], 0.0);
        assert!(it.windows(2).all(|w| w[1] > w[0]));
        let first = rows[0][4].num().unwrap();
        let last = rows.last().unwrap()[4].num().unwrap();
        assert!(last < first - 0.5, "H = {h}: {first} -> {last}");
        // The untrained model is near uniform over V = 11 at each of the N = 8 steps: 8 ln 11 = 19.2.
        assert!((first - 8.0 * 11f64.ln()).abs() < 1.5, "{first}");
        assert_eq!(rows[0][3], Cell::Empty);
    }
    // H = 40 exceeds the controller's capacity: the trainer computes it anyway.
    const { assert!(40 > predictor_core::capacity::MAX_HIDDEN) };
}

#[test]
fn decoders_agree_with_enumeration_where_they_must() {
    let ds = small_cad();
    // One step: greedy, 11 beams (= V) and enumeration all return the most probable action.
    let e = experiments::decoding(&ds, &setup(10, 2), &DecodingParams { horizon: 1, beams: 11 }).unwrap();
    let a = e.table("agreement").unwrap();
    for r in &a.rows[..3] {
        assert_eq!(r[1].num(), Some(1.0), "{}", r[0].display());
    }
    let f = e.table("f1-by-step").unwrap();
    assert_eq!(col(f, "greedy"), col(f, "exhaustive"));
    assert_eq!(col(f, "beam"), col(f, "exhaustive"));
    assert!(e.findings.iter().any(|s| s.contains("11 futures per window")), "{:?}", e.findings);
    // Three steps: nothing beats the exact optimum, and the enumerated probabilities sum to 1.
    let e = experiments::decoding(&ds, &setup(10, 2), &DecodingParams { horizon: 3, beams: 4 }).unwrap();
    let a = e.table("agreement").unwrap();
    for r in &a.rows[3..] {
        let ratio = r[1].num().unwrap();
        assert!(ratio > 0.0 && ratio <= 1.0 + 1e-5, "{}: {ratio}", r[0].display());
    }
    let summed = e.findings.iter().find(|s| s.contains("sum to 1 within")).unwrap();
    let err: f64 = summed.rsplit(' ').next().unwrap().parse().unwrap();
    assert!(err < 1e-4, "{summed}");
    assert!(experiments::decoding(&ds, &setup(1, 2), &DecodingParams { horizon: 5, beams: 4 }).is_err());
}

/// Reads a CSV written by the experiments (no quoted commas in these tables).
fn read_csv(path: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(str::to_string).collect();
    (header, lines.map(|l| l.split(',').map(str::to_string).collect()).collect())
}

fn small_experiment() -> Experiment {
    experiments::beam_mass(&small_cad(), &setup(3, 2), &BeamMassParams { beams: vec![1, 3], horizons: vec![1, 2] })
        .unwrap()
}

#[test]
fn files_read_back_to_the_printed_numbers() {
    let e = small_experiment();
    let dir = scratch("files");
    let files = experiments::write_outputs(&e, &dir).unwrap();
    assert_eq!(files.len(), 1 + 1 + 2);
    let t = e.table("beam-mass").unwrap();
    // CSV: the same f64 bits as the table.
    let (header, rows) = read_csv(&dir.join("beam-mass/beam-mass.csv"));
    assert_eq!(header, t.columns);
    assert_eq!(rows.len(), t.rows.len());
    for (r, want) in rows.iter().zip(&t.rows) {
        for (c, w) in r.iter().zip(want) {
            assert_eq!(c.parse::<f64>().unwrap().to_bits(), w.num().unwrap().to_bits());
        }
    }
    // JSON: the tables again, and the record of how it was made.
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("beam-mass/beam-mass.json")).unwrap()).unwrap();
    let tables: Vec<Table> = serde_json::from_value(json["tables"].clone()).unwrap();
    assert_eq!(&tables, &e.tables);
    assert_eq!(json["id"], "beam-mass");
    assert!(json["parameters"].as_array().unwrap().iter().any(|p| p["name"] == "training seed"));
    // Printed: every number of the table, to 3 decimals.
    let printed = e.to_text();
    for r in &t.rows {
        assert!(printed.contains(&format!("{:.3}", r[2].num().unwrap())), "{printed}");
    }
    // PNG: decodes to the default size, with white background, black text and coloured lines.
    let png = std::fs::read(dir.join("beam-mass/beam-mass.png")).unwrap();
    let mut reader = png::Decoder::new(png.as_slice()).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height), host_trainer::plot::DEFAULT_SIZE);
    let px: Vec<&[u8]> = buf[..info.buffer_size()].chunks_exact(3).collect();
    let white = px.iter().filter(|p| p.iter().all(|&v| v == 255)).count();
    let dark = px.iter().filter(|p| p.iter().all(|&v| v < 60)).count();
    assert!(white > px.len() / 2 && dark > 2000 && white + dark < px.len() - 1000, "{white} white, {dark} dark");
    let svg = std::fs::read_to_string(dir.join("beam-mass/beam-mass.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("Beam cumulative probability") && svg.contains("number of beams K")
    );
    // Same seeds, same bytes.
    let again = scratch("files-again");
    experiments::write_outputs(&small_experiment(), &again).unwrap();
    for name in ["beam-mass/beam-mass.csv", "beam-mass/beam-mass.json", "beam-mass/beam-mass.png"] {
        assert_eq!(std::fs::read(dir.join(name)).unwrap(), std::fs::read(again.join(name)).unwrap(), "{name}");
    }
    // Passed: nothing left behind (a failure keeps the files to look at).
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_dir_all(&again).unwrap();
}

#[test]
fn the_report_holds_every_table_chart_and_record() {
    let ds = small_cad();
    let a = small_experiment();
    let b = experiments::decoding(&ds, &setup(2, 2), &DecodingParams { horizon: 2, beams: 3 }).unwrap();
    let html = experiments::report::html("Report <test>", "made by a test", &[a.clone(), b.clone()]).unwrap();
    assert!(html.starts_with("<!DOCTYPE html>") && html.contains("Report &lt;test&gt;"));
    // Self-contained: no external resources.
    assert!(!html.contains("src=") && !html.contains("href=\"http"));
    assert_eq!(html.matches("<svg").count(), a.charts.len() + b.charts.len());
    for e in [&a, &b] {
        assert!(html.contains(&format!("id=\"{}\"", e.id)));
        assert!(html.contains(&experiments::report::escape(&e.method)));
        for p in &e.parameters {
            assert!(html.contains(&format!("<td>{}</td><td>{}</td>", p.name, experiments::report::escape(&p.value))));
        }
        for t in &e.tables {
            assert!(html.contains(&experiments::report::escape(&t.title)), "{}", t.title);
            for r in &t.rows {
                let row: String = r
                    .iter()
                    .map(|c| {
                        let class = if matches!(c, Cell::Text(_)) { " class=\"t\"" } else { "" };
                        format!("<td{class}>{}</td>", experiments::report::escape(&c.display()))
                    })
                    .collect();
                assert!(html.contains(&row), "row {row} of {}", t.name);
            }
        }
    }
}
