//! The `anticipate` binary end to end: outputs, determinism of the exported blob, and one clear error (naming the
//! file and line or field) with a non-zero exit for each kind of bad input.

use std::path::PathBuf;

mod common;
use common::{assert_clean_error, assert_usage_error, p, run, scratch, stderr};

/// This suite's part of the scratch folders' names.
const SUITE: &str = "cli";

#[test]
fn generate_train_inspect_evaluate_predict() {
    let d = scratch(SUITE, "flow");
    let csv = d.join("cad.csv");
    let o = run(&["generate", "--dataset", "cad120-like", "--out", p(&csv)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.lines().any(|l| l.starts_with("sequence,frame,label,group,f0,")));
    let model = d.join("m.model");
    let o = run(&["train", "--data", p(&csv), "--epochs", "3", "--out", p(&model)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let blob = std::fs::read(&model).unwrap();
    assert_eq!(&blob[..4], b"ANTM");

    let o = run(&["inspect", "--model", p(&model), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["features"], 32);
    assert_eq!(v["vocab"], 11);
    assert_eq!(v["bytes"], blob.len());
    // 32*50+50 + 80*50+80*20+80 + 80*12+80*20+80 + 11*20+11
    assert_eq!(v["parameters"], 1650 + 5680 + 2640 + 231);

    let o = run(&["evaluate", "--model", p(&model), "--data", p(&csv), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["steps"].as_array().unwrap().len(), 8);
    let f1 = v["steps"][0]["greedy_f1"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&f1));
    let mass = v["beam_mass"].as_f64().unwrap();
    assert!(mass > 0.0 && mass <= 1.0 + 1e-6);

    let o = run(&["predict", "--model", p(&model), "--data", p(&csv), "--beams", "3"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(out.lines().filter(|l| l.trim_start().starts_with("beam")).count(), 3, "{out}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn same_seed_same_blob_bit_for_bit() {
    let d = scratch(SUITE, "det");
    let (a, b) = (d.join("a.model"), d.join("b.model"));
    for m in [&a, &b] {
        let o = run(&["train", "--epochs", "4", "--seed", "7", "--out", p(m)]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let c = d.join("c.model");
    let o = run(&["train", "--epochs", "4", "--seed", "8", "--out", p(&c)]);
    assert!(o.status.success());
    assert_ne!(std::fs::read(&a).unwrap(), std::fs::read(&c).unwrap());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn bad_inputs_give_one_clear_error() {
    let d = scratch(SUITE, "bad");
    let write = |name: &str, text: &str| {
        let f = d.join(name);
        std::fs::write(&f, text).unwrap();
        f
    };
    let header = "# rate_hz: 5\nsequence,frame,label,f0,f1\n";
    let cases: Vec<(PathBuf, Vec<&str>)> = vec![
        (write("cols.csv", &format!("{header}s,0,a,1.0,2.0\ns,1,a,1.0\n")), vec!["cols.csv:4"]),
        (write("num.csv", &format!("{header}s,0,a,1.0,x\n")), vec!["num.csv:3", "f1"]),
        (write("nan.csv", &format!("{header}s,0,a,1.0,NaN\n")), vec!["nan.csv:3"]),
        (write("inf.csv", &format!("{header}s,0,a,inf,1\n")), vec!["inf.csv:3"]),
        (write("empty.csv", header), vec!["empty.csv"]),
    ];
    for (file, needles) in &cases {
        let o = run(&["cross-validate", "--data", p(file), "--epochs", "1"]);
        assert_clean_error(&o, needles);
    }
    // Missing file.
    let o = run(&["cross-validate", "--data", p(&d.join("nope.csv"))]);
    assert_clean_error(&o, &["nope.csv"]);
    // Sequences shorter than the window give no training example.
    let short = write("short.csv", &format!("{header}s,0,a,1,2\ns,1,b,1,2\nt,0,a,1,2\n"));
    let o = run(&["train", "--data", p(&short), "--out", p(&d.join("x.model"))]);
    assert_usage_error(&o, &["--window 3", "short.csv", "no training window", "has 2"]);
    assert!(!d.join("x.model").exists());
    // Corrupt blob, and a blob of another format version.
    let model = d.join("m.model");
    let o = run(&["train", "--epochs", "1", "--out", p(&model)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut blob = std::fs::read(&model).unwrap();
    blob[100] ^= 0x10;
    let corrupt = d.join("corrupt.model");
    std::fs::write(&corrupt, &blob).unwrap();
    assert_clean_error(&run(&["inspect", "--model", p(&corrupt)]), &["corrupt.model", "checksum"]);
    let mut blob = std::fs::read(&model).unwrap();
    blob[4] = 3;
    let v3 = d.join("v3.model");
    std::fs::write(&v3, &blob).unwrap();
    assert_clean_error(&run(&["evaluate", "--model", p(&v3)]), &["v3.model", "version 3"]);
    // A version-1 blob: refused with the command that converts it.
    blob[4] = 1;
    let v1 = d.join("v1.model");
    std::fs::write(&v1, &blob).unwrap();
    assert_clean_error(&run(&["evaluate", "--model", p(&v1)]), &["v1.model", "version 1", "anticipate upgrade"]);
    // A model that does not match the data: its labels are matched by name first, and these are not the model's.
    let acti = run(&["evaluate", "--model", p(&model), "--builtin", "acticipate-like"]);
    assert_clean_error(&acti, &["--builtin acticipate-like", "is not one of the labels of", "m.model"]);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn main_job_writes_model_and_report() {
    let d = scratch(SUITE, "main");
    let o = run(&["run", "--epochs", "2", "--folds", "2", "--out", p(&d)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("oracle@11") && out.contains("probability mass"), "{out}");
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(d.join("cad120-like-cv.json")).unwrap()).unwrap();
    assert_eq!(v["folds"], 2);
    assert_eq!(v["steps"].as_array().unwrap().len(), 8);
    assert!(d.join("cad120-like.model").exists());
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn experiment_prints_its_tables_and_writes_its_files() {
    let d = scratch(SUITE, "experiment");
    let out = d.join("exp");
    let o = run(&[
        "experiment",
        "decoding",
        "--epochs",
        "2",
        "--folds",
        "2",
        "--decode-horizon",
        "2",
        "--beams",
        "3",
        "--out",
        p(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("Agreement of the decoders (N = 2, K = 3"), "{text}");
    assert!(text.contains("greedy = exhaustive optimum"), "{text}");
    for f in ["agreement.csv", "f1-by-step.csv", "decoding.json", "f1-by-step.svg", "f1-by-step.png"] {
        let path = out.join("decoding").join(f);
        assert!(std::fs::metadata(&path).map(|m| m.len() > 100).unwrap_or(false), "{}", path.display());
    }
    // Bad requests: one line naming the problem, exit status 2 for an option, 1 for a file.
    let o = run(&["experiment", "decoding", "--decode-horizon", "9", "--out", p(&out)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--decode-horizon 9: must be in 1..=4"), "{}", stderr(&o));
    let missing = d.join("missing.csv");
    let o = run(&["experiment", "beam-mass", "--data", p(&missing), "--out", p(&out)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("missing.csv"), "{}", stderr(&o));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn cad120_segments_load_objects_and_fold_by_subject_and_check_against_the_annotations() {
    let d = scratch(SUITE, "segments");
    let segs = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/cad120/segments");
    let model = d.join("m.model");
    let base = ["--cad120-segments", p(&segs), "--window", "1", "--epochs", "1", "--val-fraction", "0"];
    let o = run(&[&["train"][..], &base, &["--out", p(&model)]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&["inspect", "--model", p(&model), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    // The skeleton's 630 and 5 object slots of 180, found beside the segments with the subjects.
    assert_eq!(v["features"], 630 + 5 * 180);
    let o = run(&[&["cross-validate"][..], &base, &["--folds", "2", "--horizon", "1", "--json"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let groups: Vec<String> = r["per_fold"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f["test_groups"][0].as_str().unwrap().to_lowercase())
        .collect();
    assert_eq!(groups, ["subject1", "subject3"]);
    // A model of pooled columns and the labels' one-hot reads the raw segments: its recipe rebuilds both.
    let pooled = d.join("pooled.model");
    let o =
        run(&[&["train"][..], &base, &["--feature-set", "skeleton+objects", "--label-onehot", "--out", p(&pooled)]]
            .concat());
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&["inspect", "--model", p(&pooled), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["features"], 630 + 180 + 10);
    let o = run(&["evaluate", "--model", p(&pooled), "--cad120-segments", p(&segs), "--horizon", "1", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let e: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(e["windows"].as_u64().unwrap() > 0, "{e}");
    // The cross-check names the two fixture videos and what differs in each.
    let o = run(&["check-data", "--cad120-segments", p(&segs)]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("2 videos differ"), "{text}");
    assert!(text.contains("1130144242: 3 segments annotated, 2 with features"), "{text}");
    assert!(text.contains("segment 2 is eating in the annotations, drinking in the segment data"), "{text}");
    let o = run(&["check-data", "--cad120-segments", p(&segs), "--strict"]);
    assert_clean_error(&o, &["2 videos differ"]);
    std::fs::remove_dir_all(&d).unwrap();
}
