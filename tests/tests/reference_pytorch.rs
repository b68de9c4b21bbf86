//! The trainer against an outside reference: `../shared/data/reference-cad120-like/` holds a data set from a generator
//! we did not write and the per-step F1 a PyTorch implementation of the same model reached on it (4-fold CV by
//! subject, W = 3, N = 8, K = 11). Our cross-validation, with the same protocol and our defaults, must land within a
//! few points of it at every step.

use host_trainer::crossval::{CvConfig, cross_validate};
use host_trainer::data::{CsvOptions, read_csv};
use std::path::PathBuf;

/// PyTorch's mean greedy and best-beam F1 per step, and the K = 11 beam mass (from the reference's README).
const PYTORCH_GREEDY: [f64; 8] = [0.853, 0.689, 0.506, 0.419, 0.342, 0.306, 0.280, 0.250];
const PYTORCH_BEAM: [f64; 8] = [0.851, 0.663, 0.454, 0.380, 0.312, 0.276, 0.263, 0.259];
const PYTORCH_MASS: f64 = 0.384;
/// Allowed distance from PyTorch's mean at each step: about twice the fold-to-fold standard deviation PyTorch itself
/// shows at the late steps (0.025-0.044), so a genuinely worse trainer fails while seed noise passes.
const TOLERANCE: f64 = 0.06;

#[test]
fn cross_validation_matches_the_pytorch_reference() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/reference-cad120-like/data.csv");
    assert!(path.exists(), "the reference data set is missing at {}", path.display());
    let ds = read_csv(&path, &CsvOptions { rate_hz: Some(5.0), ..Default::default() }).unwrap();
    assert_eq!(ds.sequences.len(), 120);
    assert_eq!(ds.num_frames(), 3195);
    let report = cross_validate(&ds, &CvConfig::default(), &|_, _| {}).unwrap();
    for (s, st) in report.steps.iter().enumerate() {
        assert!(
            (st.greedy.mean - PYTORCH_GREEDY[s]).abs() <= TOLERANCE,
            "step {}: greedy {:.3} vs PyTorch {:.3}",
            s + 1,
            st.greedy.mean,
            PYTORCH_GREEDY[s]
        );
        assert!(
            (st.beam.mean - PYTORCH_BEAM[s]).abs() <= TOLERANCE,
            "step {}: best beam {:.3} vs PyTorch {:.3}",
            s + 1,
            st.beam.mean,
            PYTORCH_BEAM[s]
        );
        // Oracle@K is at least the best beam, by definition.
        assert!(st.oracle.mean >= st.beam.mean);
    }
    assert!((report.beam_mass.mean - PYTORCH_MASS).abs() <= 0.08, "mass {:.3}", report.beam_mass.mean);
    // Training windows per fold: about 1 760-1 800 after the 15 % validation split, as the reference reports.
    for f in &report.per_fold {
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
    let owned = OwnedModel { dims: trained.dims, params: trained.params };
    let blob = owned.to_blob().unwrap();
    let mut buf = vec![0.0f32; owned.dims.param_count()];
    let loaded = predictor_core::load(&blob, &mut buf).unwrap();
    let test: Vec<usize> = (0..30).collect();
    let e = evaluate_anticipation(&loaded, &ds, &test, 11, 8).unwrap();

    let wins = Windows::build(&ds, &test, 3, 8);
    let f = ds.feature_names.len();
    let mut ant = Box::new(HostAnticipator::new(loaded).unwrap());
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
