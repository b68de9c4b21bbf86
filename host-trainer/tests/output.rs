//! What the binary says, for people and for programs: progress on standard error with and without a terminal, the
//! JSON of every result, the per-action view against its own per-step figures, and `-` as standard output.

mod common;
use common::{bin, p, scratch, stderr, stdout};
use serde_json::Value;
use std::io::Write;
use std::process::Stdio;

/// This suite's part of the scratch folders' names.
const SUITE: &str = "output";

fn json(o: &std::process::Output) -> Value {
    serde_json::from_str(&stdout(o)).unwrap_or_else(|e| panic!("not JSON ({e}): {}", stdout(o)))
}

#[test]
fn progress_goes_to_stderr_in_lines_without_a_terminal_and_ends_with_early_stopping() {
    // Verbose: one line per epoch of every fold, then the end of each fold, agreeing with the report's epochs.
    let o = bin()
        .args(["-v", "cross-validate", "--epochs", "40", "--patience", "3", "--folds", "2", "--json"])
        .output()
        .unwrap();
    let report = json(&o);
    let err = stderr(&o);
    for f in report["per_fold"].as_array().unwrap() {
        let (fold, epochs, best) =
            (f["fold"].as_u64().unwrap(), f["epochs"].as_u64().unwrap(), f["best_epoch"].as_u64().unwrap());
        let lines = err.lines().filter(|l| l.contains(&format!("] fold {fold} epoch "))).count() as u64;
        assert_eq!(lines, epochs, "{err}");
        assert!(epochs < 40, "patience 3 should stop early: {epochs}");
        // The last epoch line shows the run's end as its length: early stopping ended it there.
        let last = err.lines().rfind(|l| l.contains(&format!("] fold {fold} epoch "))).unwrap();
        assert!(last.contains(&format!("epoch {epochs}/{epochs},")), "{last}");
        let done = format!("] fold {fold}: done after {epochs} epochs, kept epoch {best}");
        assert!(err.contains(&done), "`{done}` not in {err}");
    }
    // Without a terminal and not verbose: a status line per interval, naming the command and the folds running.
    let o = bin()
        .args(["--progress-every", "0.05", "cross-validate", "--epochs", "60", "--patience", "0", "--folds", "2"])
        .output()
        .unwrap();
    let err = stderr(&o);
    let lines: Vec<&str> = err.lines().collect();
    assert!(lines.len() >= 2, "{err}");
    assert!(lines.iter().all(|l| l.starts_with('[') && l.contains("] cross-validation")), "{err}");
    assert!(lines.iter().any(|l| l.contains("fold 0 epoch ")), "{err}");
    // Quiet: nothing at all on standard error.
    let o = bin()
        .args(["-q", "--progress-every", "0.05", "cross-validate", "--epochs", "20", "--folds", "2"])
        .output()
        .unwrap();
    assert!(o.stderr.is_empty(), "{}", stderr(&o));
    let text = stdout(&o);
    assert!(text.contains("oracle@11: the fraction of windows"), "the legend is under the table: {text}");
    assert!(text.contains("confusion of greedy decoding"), "{text}");
    assert!(!text.contains("-0.000"), "{text}");
}

#[test]
fn every_result_has_json_and_the_per_action_view_adds_up() {
    let d = scratch(SUITE, "json");
    let model = d.join("m.model");
    let run = |args: &[&str]| bin().arg("-q").args(args).output().unwrap();
    let t = json(&run(&["train", "--epochs", "4", "--out", p(&model), "--json"]));
    assert_eq!(t["kind"], "anticipation");
    assert_eq!(t["epochs"], 4);
    assert_eq!(t["history"].as_array().unwrap().len(), 4);
    assert_eq!(t["bytes"].as_u64().unwrap(), std::fs::metadata(&model).unwrap().len());
    assert!(t["resumed_from"].is_null());

    let i = json(&run(&["inspect", "--model", p(&model), "--json"]));
    assert_eq!((i["kind"].as_str(), i["activation"].as_str()), (Some("anticipation"), Some("relu")));
    assert_eq!(
        (i["decoder_start"].as_str(), i["context"].as_str(), i["window"].as_u64()),
        (Some("start-token"), Some("window"), Some(3))
    );
    assert_eq!(i["blocks"][0]["name"], "embed.weight");

    let pr = json(&run(&["predict", "--model", p(&model), "--beams", "3", "--horizon", "4", "--json"]));
    let beams = pr["beams"].as_array().unwrap();
    assert_eq!(beams.len(), 3);
    assert!(beams.iter().all(|b| b["actions"].as_array().unwrap().len() == 4));
    let mass: f64 = beams.iter().map(|b| b["probability"].as_f64().unwrap()).sum();
    // The mass is the core's f32 sum of the same probabilities.
    assert!((mass - pr["mass"].as_f64().unwrap()).abs() < 1e-6, "{pr}");

    // The per-action view of an evaluation against its per-step figures: the same scored steps, the same hits.
    let e = json(&run(&["evaluate", "--model", p(&model), "--json"]));
    let steps = e["steps"].as_array().unwrap();
    let support: u64 = steps.iter().map(|s| s["support"].as_u64().unwrap()).sum();
    let hits: f64 = steps.iter().map(|s| s["greedy_f1"].as_f64().unwrap() * s["support"].as_f64().unwrap()).sum();
    let c = &e["classes"];
    let conf: Vec<Vec<u64>> = serde_json::from_value(c["greedy_confusion"].clone()).unwrap();
    assert_eq!(conf.iter().flatten().sum::<u64>(), support);
    let diagonal: u64 = (0..conf.len()).map(|i| conf[i][i]).sum();
    assert_eq!(diagonal as f64, hits.round());
    for (k, cl) in c["greedy"].as_array().unwrap().iter().enumerate() {
        assert_eq!(cl["support"].as_u64().unwrap(), conf[k].iter().sum::<u64>());
        assert_eq!(cl["predicted"].as_u64().unwrap(), conf.iter().map(|r| r[k]).sum::<u64>());
        let (pr, re, f1) =
            (cl["precision"].as_f64().unwrap(), cl["recall"].as_f64().unwrap(), cl["f1"].as_f64().unwrap());
        if pr + re > 0.0 {
            assert!((f1 - 2.0 * pr * re / (pr + re)).abs() < 1e-12, "{cl}");
        }
    }
    assert_eq!(c["labels"].as_array().unwrap().last().unwrap(), "END");

    // An intention model's per-frame view: every frame in the confusion, the supports its rows.
    let it = d.join("i.model");
    let args = ["train", "--kind", "intention", "--builtin", "acticipate-like", "--epochs", "1", "--out", p(&it)];
    stdout(&run(&args));
    let ie = json(&run(&["evaluate", "--model", p(&it), "--builtin", "acticipate-like", "--json"]));
    let conf: Vec<Vec<u64>> = serde_json::from_value(ie["confusion"].clone()).unwrap();
    assert_eq!(conf.iter().flatten().sum::<u64>(), ie["frames"].as_u64().unwrap());
    let right: u64 = (0..conf.len()).map(|i| conf[i][i]).sum();
    assert!((right as f64 / ie["frames"].as_f64().unwrap() - ie["accuracy"].as_f64().unwrap()).abs() < 1e-12);
    for (k, cl) in ie["classes"].as_array().unwrap().iter().enumerate() {
        assert_eq!(cl["support"].as_u64().unwrap(), conf[k].iter().sum::<u64>());
    }

    let q = d.join("q.model");
    let qj = json(&run(&["quantize", "--model", p(&model), "--out", p(&q), "--json"]));
    assert_eq!(qj["weights"], "int8");
    assert_eq!(qj["bytes"].as_u64().unwrap(), std::fs::metadata(&q).unwrap().len());
    let st = d.join("m.safetensors");
    let x = json(&run(&["export", "--model", p(&model), "--safetensors", p(&st), "--json"]));
    assert_eq!(x["bytes"].as_u64().unwrap(), std::fs::metadata(&st).unwrap().len());
    let back = d.join("back.model");
    let im = json(&run(&["import", "--safetensors", p(&st), "--out", p(&back), "--json"]));
    assert_eq!(im["vocab"], 11);
    let up = d.join("up.model");
    let u = json(&run(&["upgrade", p(&model), p(&up), "--json"]));
    assert_eq!(u["new_version"], 2);
    let coop = d.join("c.coop");
    let example = common::example();
    let cj = json(&run(&["coop", "--coop", p(&example), "--model", p(&model), "--out", p(&coop), "--json"]));
    assert_eq!(cj["bytes"].as_u64().unwrap(), std::fs::metadata(&coop).unwrap().len());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_dash_is_standard_output_and_the_summary_moves_to_standard_error() {
    let d = scratch(SUITE, "dash");
    let model = d.join("m.model");
    let run = |args: &[&str]| bin().arg("-q").args(args).output().unwrap();
    stdout(&run(&["train", "--epochs", "2", "--out", p(&model)]));
    let q = d.join("q.model");
    stdout(&run(&["quantize", "--model", p(&model), "--out", p(&q)]));
    let o = run(&["quantize", "--model", p(&model), "--out", "-"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(o.stdout, std::fs::read(&q).unwrap(), "the blob on standard output is the file's");
    assert!(stderr(&o).starts_with("wrote - (int8 weights"), "{}", stderr(&o));
    // Data through a pipe: the CSV on standard input reads as the file does.
    let csv = d.join("d.csv");
    stdout(&run(&["generate", "--out", p(&csv)]));
    let from_file = stdout(&run(&["evaluate", "--model", p(&model), "--data", p(&csv), "--json"]));
    let mut child = bin()
        .args(["-q", "evaluate", "--model", p(&model), "--data", "-", "--json"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child.stdin.take().unwrap().write_all(&std::fs::read(&csv).unwrap()).unwrap();
    let o = child.wait_with_output().unwrap();
    assert_eq!(stdout(&o), from_file);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn tune_writes_the_configuration_that_train_reads() {
    let d = scratch(SUITE, "tune");
    let grid = d.join("grid.json");
    std::fs::write(&grid, r#"{"lr": [0.003], "hidden": [8, 12], "embed": [16], "dropout": [0.0]}"#).unwrap();
    let out = d.join("tuned.json");
    let run = |args: &[&str]| bin().arg("-q").args(args).output().unwrap();
    let args = ["tune", "--epochs", "3", "--patience", "0", "--horizon", "2", "--outer", "2", "--inner", "2"];
    let o = run(&[&args[..], &["--grid", p(&grid), "--out", p(&out), "--json"]].concat());
    let r = json(&o);
    assert_eq!(r["candidates"].as_array().unwrap().len(), 2);
    // 2 candidates x 2 outer x 2 inner folds x 3 seeds (the default --inner-seeds), then one per outer fold.
    assert_eq!(r["trainings"], 2 * 2 * 2 * 3 + 2);
    let folds = r["folds"].as_array().unwrap();
    assert_eq!(folds.len(), 2);
    for f in folds {
        let scores: Vec<f64> = serde_json::from_value(f["scores"].clone()).unwrap();
        let chosen = f["chosen"].as_u64().unwrap() as usize;
        assert!(scores.iter().all(|&s| s <= scores[chosen]), "{f}");
    }
    let selected = r["selected"]["hidden"].as_u64().unwrap();
    let model = d.join("m.model");
    stdout(&run(&["train", "--epochs", "1", "--config", p(&out), "--out", p(&model)]));
    let i = json(&run(&["inspect", "--model", p(&model), "--json"]));
    assert_eq!(i["hidden"].as_u64().unwrap(), selected);
    assert_eq!(i["embed"], 16);
    std::fs::remove_dir_all(&d).unwrap();
}
