//! The probabilities' temperature end to end: `train --temperature` stores it in the blob, `inspect` shows it, the
//! core applies it to what `predict` returns, and `cross-validate --temperature` reports what it changed and draws
//! the reliability diagrams.

mod common;
use common::{bin, p, scratch, stdout};
use serde_json::Value;

/// This suite's part of the scratch folders' names.
const SUITE: &str = "temperature";

fn json(o: &std::process::Output) -> Value {
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&stdout(o)).unwrap_or_else(|e| panic!("not JSON ({e}): {}", stdout(o)))
}

#[test]
fn a_trained_temperature_reaches_the_blob_and_the_predictions() {
    let d = scratch(SUITE, "train");
    let run = |args: &[&str]| bin().arg("-q").args(args).output().unwrap();
    let (plain, hot, fitted) = (d.join("plain.model"), d.join("hot.model"), d.join("fit.model"));
    let t0 = json(&run(&["train", "--epochs", "5", "--out", p(&plain), "--json"]));
    assert!(t0["temperature"].is_null() && t0["temperature_fit"].is_null());
    json(&run(&["train", "--epochs", "5", "--out", p(&hot), "--temperature", "2", "--json"]));
    let t2 = json(&run(&["train", "--epochs", "5", "--out", p(&fitted), "--temperature", "fit", "--json"]));
    // The fit is stored as fitted, and it never raises the held-out likelihood's loss.
    let fit = &t2["temperature_fit"];
    assert_eq!(t2["temperature"], fit["temperature"]);
    assert!(fit["nll_after"].as_f64().unwrap() <= fit["nll_before"].as_f64().unwrap());
    assert!(fit["steps"].as_u64().unwrap() > 0);
    for (model, want) in [(&plain, Value::Null), (&hot, Value::from(2.0))] {
        assert_eq!(json(&run(&["inspect", "--model", p(model), "--json"]))["temperature"], want);
    }
    // The same weights (same seed and data): the next action's top probability softens at T = 2, and is
    // softmax(z / 2) of the untempered one's logits, which the full next-step distributions pin down.
    let next = |model: &std::path::Path| {
        let v = json(&run(&["predict", "--model", p(model), "--horizon", "1", "--beams", "11", "--json"]));
        let mut probs: Vec<f64> =
            v["beams"].as_array().unwrap().iter().map(|b| b["probability"].as_f64().unwrap()).collect();
        probs.sort_by(|a, b| b.total_cmp(a));
        probs
    };
    let (p1, p2) = (next(&plain), next(&hot));
    assert_eq!(p1.len(), p2.len());
    assert!(p2[0] < p1[0], "{p2:?} against {p1:?}");
    // With every action a beam, p2 = softmax(ln p1 / 2): the ranks agree and the values follow.
    let z: f64 = p1.iter().map(|p| p.sqrt()).sum();
    for (a, b) in p1.iter().zip(&p2) {
        assert!((a.sqrt() / z - b).abs() < 1e-5, "{a} -> {b}");
    }
}

#[test]
fn cross_validation_reports_the_temperatures_effects_and_draws_reliability() {
    let d = scratch(SUITE, "cv");
    let plots = d.join("plots");
    let o = bin()
        .args(["-q", "cross-validate", "--epochs", "4", "--folds", "2", "--temperature", "1.5", "--json", "--plot"])
        .arg(&plots)
        .output()
        .unwrap();
    let r = json(&o);
    let t = &r["temperature"];
    assert_eq!(t["source"], "given");
    assert_eq!(t["per_fold"], serde_json::json!([1.5, 1.5]));
    assert!(t["validation_nll"].is_null());
    for f in r["per_fold"].as_array().unwrap() {
        assert_eq!(f["temperature"], 1.5);
    }
    // The temperature changes the beams' probabilities (flatter steps also make END's short futures likelier, so
    // the beams' mass may move either way).
    let (before, after) =
        (t["untempered_beam_mass"]["mean"].as_f64().unwrap(), r["beam_mass"]["mean"].as_f64().unwrap());
    assert!(before != after && (0.0..=1.0).contains(&before) && (0.0..=1.0).contains(&after), "{before} {after}");
    assert_eq!(t["untempered_beam"].as_array().unwrap().len(), r["steps"].as_array().unwrap().len());
    for name in ["per-action-f1", "reliability-next-step", "reliability-beams"] {
        for ext in ["svg", "png"] {
            assert!(plots.join(format!("{name}.{ext}")).is_file(), "{name}.{ext}");
        }
    }
    // Without a temperature the report has no such part.
    let o = bin().args(["-q", "cross-validate", "--epochs", "2", "--folds", "2", "--json"]).output().unwrap();
    assert!(json(&o).get("temperature").is_none());
}
