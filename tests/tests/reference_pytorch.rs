//! The trainer against an outside reference: `data/reference-cad120-like/` (in this repository, so the test runs on any
//! clone) holds a data set from a generator we did not write and, in its README, the per-step F1 a PyTorch
//! implementation of the same model reached on it (4-fold CV by subject, W = 3, N = 8, K = 11, one training seed). Our
//! cross-validation with the reference's setup (no gradient clipping, PyTorch's pair of LSTM biases) must be at least
//! as good at every step, up to a margin for seed noise, as that run and as the 10-seed mean of the same setup in
//! PyTorch on this machine type.

use host_trainer::crossval::{CvConfig, CvReport, cross_validate};
use host_trainer::data::{CsvOptions, read_csv};
use host_trainer::train::TrainConfig;
use std::path::PathBuf;

/// PyTorch's mean greedy and best-beam F1 per step, its oracle@11 and the K = 11 beam mass (the reference's README).
const PYTORCH_GREEDY: [f64; 8] = [0.853, 0.689, 0.506, 0.419, 0.342, 0.306, 0.280, 0.250];
const PYTORCH_BEAM: [f64; 8] = [0.851, 0.663, 0.454, 0.380, 0.312, 0.276, 0.263, 0.259];
const PYTORCH_ORACLE: [f64; 8] = [0.923, 0.839, 0.750, 0.711, 0.697, 0.667, 0.658, 0.615];
const PYTORCH_MASS: f64 = 0.384;
/// The same setup trained in PyTorch 2.15 on this machine type by `scripts/pytorch_train_reference.py --seeds 0-9`:
/// the mean over its 10 seeds of the greedy and best-beam F1 per step (the README's comparison), a reference with far
/// less seed noise than the one-seed run above.
const TORCH_HERE_GREEDY: [f64; 8] = [0.847, 0.688, 0.517, 0.426, 0.355, 0.302, 0.273, 0.247];
const TORCH_HERE_BEAM: [f64; 8] = [0.838, 0.656, 0.463, 0.384, 0.310, 0.269, 0.249, 0.238];
/// How far below the 10-seed PyTorch means our 4-seed mean may be at a step: both trainers' seed standard deviations
/// are 0.004-0.014 per step, so the difference of a 4-seed and a 10-seed mean has one of about 0.003-0.008; 0.015 is
/// about two of them at the noisier steps.
const TORCH_HERE_MARGIN: f64 = 0.015;
/// Training seeds whose cross-validations are averaged (each fold adds its index to the seed).
const SEEDS: [u64; 4] = [0, 1000, 2000, 3000];
/// How far below PyTorch our 4-seed mean may be at a step. PyTorch's figure is one seed's 4-fold mean; over 10 seeds
/// ours moves by a standard deviation of 0.006-0.014 per step, so the difference of a one-seed figure and a 4-seed
/// mean has a standard deviation of about 0.007-0.016, and 0.025 is about two of them at the noisier steps. Measured
/// when this was written: greedy at most 0.006 below (step 1), best beam at most 0.020 below (step 8).
const MARGIN: f64 = 0.025;

/// Mean over the seeds of a per-step figure of the reports.
fn mean(reports: &[CvReport], f: impl Fn(&CvReport, usize) -> f64) -> Vec<f64> {
    (0..8).map(|s| reports.iter().map(|r| f(r, s)).sum::<f64>() / reports.len() as f64).collect()
}

#[test]
fn cross_validation_is_at_least_as_good_as_the_pytorch_reference() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../data/reference-cad120-like/data.csv");
    assert!(path.exists(), "the reference data set is missing at {}", path.display());
    let ds = read_csv(&path, &CsvOptions { rate_hz: Some(5.0), ..Default::default() }).unwrap();
    assert_eq!(ds.sequences.len(), 120);
    assert_eq!(ds.num_frames(), 3195);
    let reports: Vec<CvReport> = SEEDS
        .iter()
        .map(|&seed| {
            let train = TrainConfig { seed, clip: None, pytorch_bias_pair: true, ..TrainConfig::default() };
            let cfg = CvConfig { train, fixed: Vec::new(), ..CvConfig::default() };
            cross_validate(&ds, &cfg, &|_, _| {}).unwrap()
        })
        .collect();
    let greedy = mean(&reports, |r, s| r.steps[s].greedy.mean);
    let beam = mean(&reports, |r, s| r.steps[s].beam.mean);
    let hindsight = mean(&reports, |r, s| r.steps[s].hindsight.mean);
    eprintln!("step  greedy (PyTorch, PyTorch here)  best beam (PyTorch, PyTorch here)  hindsight (PyTorch oracle@11)");
    for s in 0..8 {
        eprintln!(
            "{:>4}  {:.3} ({:.3}, {:.3})     {:.3} ({:.3}, {:.3})        {:.3} ({:.3})",
            s + 1,
            greedy[s],
            PYTORCH_GREEDY[s],
            TORCH_HERE_GREEDY[s],
            beam[s],
            PYTORCH_BEAM[s],
            TORCH_HERE_BEAM[s],
            hindsight[s],
            PYTORCH_ORACLE[s]
        );
    }
    for s in 0..8 {
        assert!(
            greedy[s] >= PYTORCH_GREEDY[s] - MARGIN,
            "step {}: greedy {:.3} vs PyTorch {:.3}",
            s + 1,
            greedy[s],
            PYTORCH_GREEDY[s]
        );
        assert!(
            beam[s] >= PYTORCH_BEAM[s] - MARGIN,
            "step {}: best beam {:.3} vs PyTorch {:.3}",
            s + 1,
            beam[s],
            PYTORCH_BEAM[s]
        );
        assert!(
            greedy[s] >= TORCH_HERE_GREEDY[s] - TORCH_HERE_MARGIN && beam[s] >= TORCH_HERE_BEAM[s] - TORCH_HERE_MARGIN,
            "step {}: greedy {:.3}, best beam {:.3} vs PyTorch here {:.3}, {:.3}",
            s + 1,
            greedy[s],
            beam[s],
            TORCH_HERE_GREEDY[s],
            TORCH_HERE_BEAM[s]
        );
        // PyTorch's oracle@11 is the sequence-level oracle (one beam per window, the one with the most right steps):
        // ours by that definition lands within 0.025 of it (measured: at most 0.022 apart, step 7), while our
        // per-step oracle@K (any beam right at the step) is well above it from step 2 on.
        assert!((hindsight[s] - PYTORCH_ORACLE[s]).abs() <= 0.035, "step {}: hindsight {:.3}", s + 1, hindsight[s]);
        for r in &reports {
            let st = &r.steps[s];
            // Oracle@K is at least the best beam and the best beam in hindsight, by definition.
            assert!(st.oracle.mean >= st.beam.mean && st.oracle.mean >= st.hindsight.mean);
        }
    }
    let oracle = mean(&reports, |r, s| r.steps[s].oracle.mean);
    assert!((2..8).all(|s| oracle[s] > PYTORCH_ORACLE[s] + 0.02), "per-step oracle {oracle:?}");
    let mass = reports.iter().map(|r| r.beam_mass.mean).sum::<f64>() / reports.len() as f64;
    assert!((mass - PYTORCH_MASS).abs() <= 0.03, "mass {mass:.3}");
    // Training windows per fold after the 15 % validation split: about 1 760-1 800, as the reference reports.
    for f in &reports[0].per_fold {
        let after_split = f.train_windows as f64 * 0.85;
        assert!((1650.0..1900.0).contains(&after_split), "fold {}: {} windows", f.fold, f.train_windows);
    }
}

/// The trainer's evaluation is predictor-core's inference: rerunning the exported blob window by window through a
/// freshly loaded core model reproduces the reported best-beam F1 exactly.
#[test]
fn evaluation_is_the_controllers_inference() {
    use host_trainer::eval::{HostAnticipator, evaluate_anticipation};
    use host_trainer::export::OwnedModel;
    use host_trainer::train::{TrainConfig, Windows, train_anticipation};

    let ds = host_trainer::data::cad120_like(&Default::default());
    let all: Vec<usize> = (0..ds.sequences.len()).collect();
    let cfg = TrainConfig { max_epochs: 3, patience: 0, ..Default::default() };
    let trained = train_anticipation(&ds, &all, &cfg, &mut |_| {}).unwrap();
    let owned = OwnedModel { dims: trained.dims, params: trained.params, meta: Default::default() };
    let blob = owned.to_blob().unwrap();
    let mut buf = vec![0.0f32; owned.dims.param_count()];
    let loaded = predictor_core::load(&blob, &mut buf).unwrap();
    let test: Vec<usize> = (0..30).collect();
    let e = evaluate_anticipation(&loaded, &ds, &test, 11, 8).unwrap();

    let wins = Windows::build(&ds, &test, 3, 8);
    let f = ds.feature_names.len();
    let mut ant = Box::new(HostAnticipator::new(predictor_core::host::host_model(loaded)).unwrap());
    let (mut hits, mut support) = (0u64, 0u64);
    for (k, w) in wins.items.iter().enumerate() {
        ant.reset();
        for t in w.last + 1 - 3..=w.last {
            ant.step(ds.sequences[w.seq].frame(t, f)).unwrap();
        }
        let p = ant.predict(8, 11, None).unwrap();
        let truth = wins.targets[k * 8];
        if truth != wins.end_action {
            support += 1;
            hits += u64::from(u16::from(p.beams[0].actions[0]) == truth);
        }
    }
    assert_eq!(e.steps[0].support, support);
    assert_eq!(e.steps[0].beam_f1, hits as f64 / support as f64);
}
