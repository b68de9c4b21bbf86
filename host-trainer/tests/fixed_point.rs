#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)]
//! The fixed-point export end to end: the targets on the built-in data (F1 drop, size), both models, the
//! CLI (`quantize`, `inspect`, `evaluate`, `predict` on a fixed-point blob), and a reader that closes the pipe early.

use host_trainer::crossval::{CvConfig, cross_validate};
use host_trainer::data::synth;
use host_trainer::eval::{CoreModel, evaluate_intention, evaluate_intention_core};
use host_trainer::export::OwnedModel;
use host_trainer::quant::quantize;
use host_trainer::train::{TrainConfig, train_intention};
use predictor_core::fixed::WeightKind;
use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};

/// 4-fold cross-validation on the built-in CAD-120-like data: at every step the int8 and int16 models' greedy and
/// best-beam F1 are within one point of the float model's on the same folds, and the blobs are at least 3.5x (int8)
/// and 1.9x (int16) smaller.
#[test]
fn fixed_point_meets_its_targets_on_the_builtin_data() {
    let ds = synth::cad120_like(&synth::Cad120LikeConfig::default());
    let cfg = CvConfig { fixed: vec![WeightKind::I16, WeightKind::I8], ..CvConfig::default() };
    let report = cross_validate(&ds, &cfg, &|_, _| {}).unwrap();
    assert_eq!(report.fixed.len(), 2);
    for fx in &report.fixed {
        let ratio_target = if fx.weights == "int8" { 3.5 } else { 1.9 };
        assert!(fx.size_ratio >= ratio_target, "{}: only {:.2}x smaller", fx.weights, fx.size_ratio);
        for st in &fx.steps {
            assert!(
                st.greedy_drop.mean.abs() <= 0.01,
                "{} step {}: greedy drop {:?}",
                fx.weights,
                st.step,
                st.greedy_drop
            );
            assert!(st.beam_drop.mean.abs() <= 0.01, "{} step {}: beam drop {:?}", fx.weights, st.step, st.beam_drop);
        }
    }
    // The fixed-point evaluation is a real, different run: its per-fold figures are not the float ones copied.
    let differs = report.per_fold.iter().any(|f| f.fixed.iter().any(|q| q.eval.beam_mass != f.eval.beam_mass));
    assert!(differs, "fixed-point beam masses equal the float ones to the last bit on every fold");
}

/// The intention model quantized to int8 keeps its per-frame accuracy within one point on held-out trials.
#[test]
fn quantized_intention_model_keeps_its_accuracy() {
    let ds = synth::acticipate_like(&synth::ActicipateLikeConfig::default());
    let n = ds.sequences.len();
    let train: Vec<usize> = (0..n).filter(|i| i % 4 != 0).collect();
    let test: Vec<usize> = (0..n).filter(|i| i % 4 == 0).collect();
    // The intention experiments' settings: small batches, no early stopping (the best-validation epoch is kept).
    let cfg = TrainConfig { max_epochs: 40, batch: 8, patience: 0, ..TrainConfig::default() };
    let trained = train_intention(&ds, &train, &cfg, &mut |_| {}).unwrap();
    let owned = OwnedModel { dims: trained.dims, params: trained.params, meta: Default::default() };
    let f32_eval = evaluate_intention(&owned.model().unwrap(), &ds, &test).unwrap();
    for kind in [WeightKind::I8, WeightKind::I16] {
        let q = quantize(&owned, &ds, &train, kind).unwrap();
        let e = evaluate_intention_core(CoreModel::Fixed(q.model().unwrap()), &ds, &test).unwrap();
        assert!(
            (e.accuracy - f32_eval.accuracy).abs() <= 0.01,
            "{kind:?}: accuracy {} against f32 {}",
            e.accuracy,
            f32_eval.accuracy
        );
    }
    assert!(f32_eval.accuracy > 1.5 / 6.0, "the model learned something: {}", f32_eval.accuracy);
}

fn anticipate(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_anticipate")).arg("--quiet").args(args).output().unwrap()
}

#[test]
fn quantize_inspect_evaluate_predict_from_the_cli() {
    let d = std::env::temp_dir().join(format!("anticipate-fixed-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = |name: &str| d.join(name).to_str().unwrap().to_string();
    let o = anticipate(&["train", "--epochs", "5", "--out", &p("m.model")]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for (weights, scalar) in [("int8", "int8"), ("int16", "int16")] {
        let out = p(&format!("m.{weights}.model"));
        let o = anticipate(&["quantize", "--model", &p("m.model"), "--weights", weights, "--out", &out]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let o = anticipate(&["inspect", "--model", &out, "--json"]);
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        assert_eq!(v["scalar"], scalar);
        assert_eq!(v["parameters"], 10201);
        assert_eq!(v["bytes"], std::fs::metadata(&out).unwrap().len());
        assert!(v["fixed"]["frac_in"].as_u64().unwrap() <= 15);
        let o = anticipate(&["evaluate", "--model", &out, "--json"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let mass = v["beam_mass"].as_f64().unwrap();
        assert!(mass > 0.0 && mass <= 1.0 + 1e-6, "mass {mass}");
        let o = anticipate(&["predict", "--model", &out, "--beams", "3"]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(String::from_utf8_lossy(&o.stdout).matches("  beam ").count(), 3);
    }
    // evaluate --fixed: the float model's quantized versions beside it, on the same windows.
    let o = anticipate(&["evaluate", "--model", &p("m.model"), "--fixed", "int8,int16", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let fixed = v["fixed"].as_array().unwrap();
    assert_eq!(fixed.len(), 2);
    assert_eq!(fixed[0]["weights"], "int8");
    assert_eq!(fixed[0]["eval"]["windows"], v["windows"]);
    for f in fixed {
        for (a, b) in f["eval"]["steps"].as_array().unwrap().iter().zip(v["steps"].as_array().unwrap()) {
            let drop = b["greedy_f1"].as_f64().unwrap() - a["greedy_f1"].as_f64().unwrap();
            assert!(drop.abs() <= 0.05, "{}: step drop {drop}", f["weights"]);
        }
    }
    let o = anticipate(&["evaluate", "--model", &p("m.int8.model"), "--fixed", "int8"]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("needs a float model"));
    // A fixed-point blob is not a float model: quantizing it again is refused with the file named.
    let o = anticipate(&["quantize", "--model", &p("m.int8.model"), "--out", &p("again.model")]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("m.int8.model") && err.contains("I8"), "{err}");
    assert!(!err.contains("panicked"));
    assert!(!Path::new(&p("again.model")).exists());
    // Passed: nothing left behind (a failure keeps the files to look at).
    std::fs::remove_dir_all(&d).unwrap();
}

/// `anticipate ... | head -1`: the reader goes away; the program exits quietly with status 0 instead of panicking.
#[test]
fn a_closed_stdout_is_not_a_crash() {
    let out = std::env::temp_dir().join(format!("anticipate-pipe-{}.csv", std::process::id()));
    let mut child = Command::new(env!("CARGO_BIN_EXE_anticipate"))
        .args(["--quiet", "generate", "--dataset", "cad120-like", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    let status = child.wait().unwrap();
    assert!(!err.contains("panicked"), "{err}");
    assert!(status.success(), "{status:?}: {err}");
    assert!(std::fs::metadata(&out).unwrap().len() > 1000, "the data set was written before the pipe closed");
    let _ = std::fs::remove_file(&out);
}

/// `--out /dev/null` discards the output: the device is written to, not replaced by a file.
#[test]
fn writing_to_a_device_keeps_the_device() {
    use std::os::unix::fs::FileTypeExt;
    let o = anticipate(&["generate", "--dataset", "cad120-like", "--out", "/dev/null"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let meta = std::fs::metadata("/dev/null").unwrap();
    assert!(meta.file_type().is_char_device(), "/dev/null is no longer a character device");
}
