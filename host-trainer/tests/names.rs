//! Data meets a model by name, end to end through the `anticipate` binary: a CSV whose labels come in another order
//! (or as integer ids named by `--labels`, or as a subset) or whose feature columns are permuted gives exactly the
//! model's outputs on the original file, in `evaluate`, `quantize`, `predict`, `plan`, `plan-beams` and `coop`; data
//! the model cannot read by name is refused with one line naming the file or the flag.

use host_trainer::export::OwnedModel;
use std::path::{Path, PathBuf};

mod common;
use common::{assert_clean_error, assert_usage_error, example, p, run, scratch, stdout};

/// This suite's part of the scratch folders' names.
const SUITE: &str = "names";

/// A CSV written by `anticipate generate`, split into its parts (the generator quotes nothing).
struct Csv {
    /// `# name:` and `# rate_hz:` lines.
    head: Vec<String>,
    /// The `# labels:` names.
    labels: Vec<String>,
    /// Header cells.
    columns: Vec<String>,
    /// Data rows, cells.
    rows: Vec<Vec<String>>,
}

impl Csv {
    fn read(path: &Path) -> Csv {
        let text = std::fs::read_to_string(path).unwrap();
        let mut head = Vec::new();
        let mut labels = Vec::new();
        let mut lines = text.lines();
        let columns = loop {
            let l = lines.next().unwrap();
            match l.strip_prefix("# labels: ") {
                Some(list) => labels = list.split(',').map(str::to_string).collect(),
                None if l.starts_with('#') => head.push(l.to_string()),
                None => break l.split(',').map(str::to_string).collect::<Vec<_>>(),
            }
        };
        let rows = lines.filter(|l| !l.is_empty()).map(|l| l.split(',').map(str::to_string).collect()).collect();
        assert!(!labels.is_empty(), "the generator writes a `# labels:` line");
        Csv { head, labels, columns, rows }
    }

    fn col(&self, name: &str) -> usize {
        self.columns.iter().position(|c| c == name).unwrap()
    }

    /// Writes the file, with a `# labels:` line when `labels` is given.
    fn write(&self, path: &Path, labels: Option<&[String]>) {
        let mut out = self.head.join("\n") + "\n";
        if let Some(l) = labels {
            out += &format!("# labels: {}\n", l.join(","));
        }
        out += &(self.columns.join(",") + "\n");
        for r in &self.rows {
            out += &(r.join(",") + "\n");
        }
        std::fs::write(path, out).unwrap();
    }

    /// The distinct labels in order of first appearance.
    fn first_appearance(&self) -> Vec<String> {
        let c = self.col("label");
        let mut seen: Vec<String> = Vec::new();
        for r in &self.rows {
            if !seen.contains(&r[c]) {
                seen.push(r[c].clone());
            }
        }
        seen
    }
}

/// A generated CAD-120-like CSV and a model trained on it for a few epochs.
fn fixture(name: &str) -> (PathBuf, PathBuf, PathBuf) {
    let d = scratch(SUITE, name);
    let csv = d.join("data.csv");
    stdout(&run(&["generate", "--dataset", "cad120-like", "--out", p(&csv)]));
    let model = d.join("m.model");
    stdout(&run(&["train", "--data", p(&csv), "--epochs", "3", "--out", p(&model)]));
    (d, csv, model)
}

/// The label list in another order: rotated by a third, so no name keeps its id.
fn reordered(labels: &[String]) -> Vec<String> {
    let mut r = labels.to_vec();
    r.rotate_left(labels.len().div_ceil(3));
    assert!(r.iter().zip(labels).all(|(a, b)| a != b));
    r
}

#[test]
fn label_order_ids_and_column_order_give_identical_outputs() {
    let (d, csv, model) = fixture("same");
    let orig = Csv::read(&csv);

    // The `# labels:` line in another order; the cells are names, so each frame keeps its label.
    let other = d.join("reordered.csv");
    orig.write(&other, Some(&reordered(&orig.labels)));

    // Integer ids (of the original order) without a `# labels:` line; --labels names them.
    let ids = d.join("ids.csv");
    let mut as_ids = Csv { rows: orig.rows.clone(), ..Csv::read(&csv) };
    let lc = orig.col("label");
    for r in &mut as_ids.rows {
        r[lc] = orig.labels.iter().position(|l| *l == r[lc]).unwrap().to_string();
    }
    as_ids.write(&ids, None);
    let names = orig.labels.join(",");

    // The feature columns permuted (header and values together): reversed, then rotated.
    let permuted = d.join("permuted.csv");
    let first = orig.col("f0");
    let mut order: Vec<usize> = (0..orig.columns.len()).collect();
    order[first..].reverse();
    order[first..].rotate_left(3);
    let perm = Csv {
        head: orig.head.clone(),
        labels: orig.labels.clone(),
        columns: order.iter().map(|&i| orig.columns[i].clone()).collect(),
        rows: orig.rows.iter().map(|r| order.iter().map(|&i| r[i].clone()).collect()).collect(),
    };
    assert_ne!(perm.columns, orig.columns);
    perm.write(&permuted, Some(&orig.labels));

    let eval = |data: &Path, extra: &[&str]| {
        let mut args = vec!["evaluate", "--model", p(&model), "--data", p(data), "--json", "--fixed", "int8"];
        args.extend_from_slice(extra);
        stdout(&run(&args))
    };
    let want = eval(&csv, &[]);
    let v: serde_json::Value = serde_json::from_str(&want).unwrap();
    let f1 = v["steps"][0]["greedy_f1"].as_f64().unwrap();
    assert!(f1 > 0.2, "the model learned something to lose: {f1}");
    assert_eq!(v["fixed"].as_array().unwrap().len(), 1);
    assert_eq!(eval(&other, &[]), want, "labels listed in another order");
    assert_eq!(eval(&ids, &["--labels", &names]), want, "integer ids named by --labels");
    assert_eq!(eval(&permuted, &[]), want, "feature columns permuted");

    // Quantization calibrates on the data as the model reads it: the same blob from every copy.
    let q = |data: &Path, out: &str, extra: &[&str]| {
        let out = d.join(out);
        let mut args = vec!["quantize", "--model", p(&model), "--data", p(data), "--out", p(&out)];
        args.extend_from_slice(extra);
        stdout(&run(&args));
        std::fs::read(out).unwrap()
    };
    let blob = q(&csv, "a.int8", &[]);
    assert_eq!(q(&other, "b.int8", &[]), blob);
    assert_eq!(q(&ids, "c.int8", &["--labels", &names]), blob);
    assert_eq!(q(&permuted, "d.int8", &[]), blob);
    // And the fixed-point blob reads the reordered copy by name as well.
    let fixed = d.join("a.int8");
    let fx = |data: &Path| stdout(&run(&["evaluate", "--model", p(&fixed), "--data", p(data), "--json"]));
    assert_eq!(fx(&other), fx(&csv));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn a_subset_of_the_labels_is_remapped_and_evaluates() {
    let (d, csv, model) = fixture("subset");
    let orig = Csv::read(&csv);
    let (sc, lc) = (orig.col("sequence"), orig.col("label"));
    // Drop every sequence that uses one of the three labels the fewest sequences use: the rest use only some labels.
    let mut uses: Vec<(usize, &String)> = orig
        .labels
        .iter()
        .map(|l| {
            let seqs: std::collections::HashSet<&String> =
                orig.rows.iter().filter(|r| r[lc] == *l).map(|r| &r[sc]).collect();
            (seqs.len(), l)
        })
        .collect();
    uses.sort();
    let dropped: Vec<&String> = uses.iter().take(3).map(|&(_, l)| l).collect();
    let bad: std::collections::HashSet<&String> =
        orig.rows.iter().filter(|r| dropped.contains(&&r[lc])).map(|r| &r[sc]).collect();
    let rows: Vec<Vec<String>> = orig.rows.iter().filter(|r| !bad.contains(&r[sc])).cloned().collect();
    assert!(!rows.is_empty() && rows.len() < orig.rows.len());
    let subset = Csv { rows, ..Csv::read(&csv) };
    let seen = subset.first_appearance();
    assert!(seen.len() < orig.labels.len(), "{seen:?}");
    let in_model_order: Vec<&String> = orig.labels.iter().filter(|l| seen.contains(l)).collect();
    assert_ne!(seen.iter().collect::<Vec<_>>(), in_model_order, "first appearance is another numbering");

    // Without a `# labels:` line the labels are numbered by first appearance; with the full line, by the model's.
    let (open, full) = (d.join("open.csv"), d.join("full.csv"));
    subset.write(&open, None);
    subset.write(&full, Some(&orig.labels));
    let eval = |data: &Path| stdout(&run(&["evaluate", "--model", p(&model), "--data", p(data), "--json"]));
    let want = eval(&full);
    assert_eq!(eval(&open), want);
    // The subset listed by --labels in yet another order, cells as names.
    let listed = reordered(&seen).join(",");
    assert_eq!(
        stdout(&run(&["evaluate", "--model", p(&model), "--data", p(&open), "--labels", &listed, "--json"])),
        want
    );
    let v: serde_json::Value = serde_json::from_str(&want).unwrap();
    assert!(v["windows"].as_u64().unwrap() > 0);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn predict_prints_the_model_names_whatever_the_data_order() {
    let (d, csv, model) = fixture("predict");
    let orig = Csv::read(&csv);
    let other = d.join("reordered.csv");
    orig.write(&other, Some(&reordered(&orig.labels)));
    let predict = |data: &Path| {
        stdout(&run(&["predict", "--model", p(&model), "--data", p(data), "--beams", "4", "--frame", "6"]))
    };
    let want = predict(&csv);
    assert_eq!(predict(&other), want);
    // The observed action is frame 6's label by name, every printed action one of the model's (or END).
    let first = &orig.rows[6];
    assert!(want.contains(&format!("(observed: {})", first[orig.col("label")])), "{want}");
    let beams: Vec<&str> = want.lines().filter(|l| l.trim_start().starts_with("beam")).collect();
    assert_eq!(beams.len(), 4, "{want}");
    for line in want.lines().filter(|l| l.trim_start().starts_with("beam") || l.trim_start().starts_with("truth")) {
        let acts = line.split_whitespace().skip_while(|w| !w.starts_with("p=") && *w != "truth").skip(1);
        for a in acts {
            assert!(orig.labels.iter().any(|l| l == a) || a == "END", "`{a}` in {line}");
        }
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn plans_are_over_the_model_actions_whatever_the_data_order() {
    let (d, csv, model) = fixture("plan");
    let orig = Csv::read(&csv);
    let other = d.join("reordered.csv");
    orig.write(&other, Some(&reordered(&orig.labels)));
    let ex = example();
    let plan = |data: &Path, json: bool| {
        let mut args =
            vec!["plan", "--model", p(&model), "--coop", p(&ex), "--data", p(data), "--frame", "10", "--beams", "4"];
        if json {
            args.push("--json");
        }
        stdout(&run(&args))
    };
    assert_eq!(plan(&other, true), plan(&csv, true));
    assert_eq!(plan(&other, false), plan(&csv, false));
    let v: serde_json::Value = serde_json::from_str(&plan(&other, true)).unwrap();
    assert_eq!(v["observed"], orig.rows[10][orig.col("label")]);

    let beams = |data: &Path| {
        stdout(&run(&[
            "plan-beams",
            "--model",
            p(&model),
            "--coop",
            p(&ex),
            "--data",
            p(data),
            "--horizon",
            "2",
            "--windows",
            "4",
            "--json",
        ]))
    };
    assert_eq!(beams(&other), beams(&csv));

    // The controller blob is the model's: the same with the reordered data, with the original, or with none.
    let coop = |data: Option<&Path>, out: &str| {
        let out = d.join(out);
        let mut args = vec!["coop", "--coop", p(&ex), "--model", p(&model), "--out", p(&out)];
        if let Some(data) = data {
            args.extend_from_slice(&["--data", p(data)]);
        }
        stdout(&run(&args));
        std::fs::read(out).unwrap()
    };
    let blob = coop(None, "a.coop");
    assert_eq!(coop(Some(&other), "b.coop"), blob);
    assert_eq!(coop(Some(&csv), "c.coop"), blob);

    // A cooperation file naming an action the model does not know is refused.
    let jump = d.join("jump.json");
    std::fs::write(&jump, r#"{"states": ["a"], "robot_actions": ["w"], "rules": [{"human": "jumping", "reward": 1}]}"#)
        .unwrap();
    let out = d.join("jump.coop");
    assert_clean_error(
        &run(&["coop", "--coop", p(&jump), "--model", p(&model), "--out", p(&out)]),
        &["jump.json", "rules[0].human", "unknown human action `jumping`"],
    );
    assert!(!out.exists());
    assert_clean_error(
        &run(&["plan", "--model", p(&model), "--coop", p(&jump), "--data", p(&other)]),
        &["jump.json", "unknown human action `jumping`"],
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn data_the_model_cannot_read_by_name_is_refused() {
    let (d, csv, model) = fixture("refused");
    let orig = Csv::read(&csv);
    let lc = orig.col("label");

    // A label the model does not know.
    let unknown = d.join("unknown.csv");
    let mut u = Csv { rows: orig.rows.clone(), ..Csv::read(&csv) };
    u.rows[5][lc] = "juggling".into();
    u.write(&unknown, None);
    // Integer ids without names.
    let ids = d.join("ids.csv");
    let mut i = Csv { rows: orig.rows.clone(), ..Csv::read(&csv) };
    for r in &mut i.rows {
        r[lc] = orig.labels.iter().position(|l| *l == r[lc]).unwrap().to_string();
    }
    i.write(&ids, None);
    // A missing feature column.
    let missing = d.join("missing.csv");
    let gone = orig.col("f7");
    let m = Csv {
        head: orig.head.clone(),
        labels: orig.labels.clone(),
        columns: orig.columns.iter().enumerate().filter(|&(c, _)| c != gone).map(|(_, x)| x.clone()).collect(),
        rows: orig
            .rows
            .iter()
            .map(|r| r.iter().enumerate().filter(|&(c, _)| c != gone).map(|(_, x)| x.clone()).collect())
            .collect(),
    };
    m.write(&missing, Some(&orig.labels));
    // A model blob without label names.
    let nameless = d.join("nameless.model");
    let mut owned = OwnedModel::read(&model).unwrap();
    owned.meta.labels = None;
    owned.save(&nameless).unwrap();

    for cmd in ["evaluate", "predict", "quantize"] {
        let q = d.join("q.model");
        let args = |data: &Path, extra: &[&'static str]| {
            let mut a = vec![cmd.to_string(), "--model".into(), p(&model).into(), "--data".into(), p(data).into()];
            if cmd == "quantize" {
                a.extend(["--out".to_string(), p(&q).to_string()]);
            }
            a.extend(extra.iter().map(|s| s.to_string()));
            a
        };
        let go = |a: Vec<String>| run(&a.iter().map(String::as_str).collect::<Vec<_>>());
        assert_clean_error(
            &go(args(&unknown, &[])),
            &["label `juggling` of", "unknown.csv", "is not one of the labels of", "m.model"],
        );
        assert_clean_error(&go(args(&ids, &[])), &["ids.csv", "integer ids without names", "--labels"]);
        assert_clean_error(&go(args(&missing, &[])), &["missing.csv", "lacks 1 of the 32 feature columns", "f7"]);
        assert_usage_error(&go(args(&csv, &["--labels", "a,b,a"])), &["--labels", "`a` is listed twice"]);
        // --labels naming other labels than the file's cells: the cell is unknown, at its line.
        assert_clean_error(&go(args(&ids, &["--labels", "a,b"])), &["ids.csv:", "field `label`", "out of range"]);
        let mut nl = args(&csv, &[]);
        nl[2] = p(&nameless).into();
        assert_clean_error(&go(nl), &["nameless.model", "carries no label names"]);
        assert!(!q.exists());
    }
    let ex = example();
    for cmd in ["plan", "plan-beams"] {
        let base = [cmd, "--coop", p(&ex), "--model"];
        let with = |model: &Path, data: &Path| {
            let mut a: Vec<String> = base.iter().map(|s| s.to_string()).collect();
            a.extend([p(model).to_string(), "--data".into(), p(data).to_string()]);
            a
        };
        let run = |a: Vec<String>| run(&a.iter().map(String::as_str).collect::<Vec<_>>());
        assert_clean_error(&run(with(&model, &unknown)), &["unknown.csv", "juggling"]);
        assert_clean_error(&run(with(&model, &ids)), &["ids.csv", "--labels"]);
        assert_clean_error(&run(with(&nameless, &csv)), &["nameless.model", "carries no label names"]);
    }
    let out = d.join("x.coop");
    assert_clean_error(
        &run(&["coop", "--coop", p(&ex), "--model", p(&nameless), "--out", p(&out)]),
        &["nameless.model", "carries no label names"],
    );
    assert_clean_error(
        &run(&["coop", "--coop", p(&ex), "--model", p(&model), "--data", p(&unknown), "--out", p(&out)]),
        &["unknown.csv", "juggling"],
    );
    assert!(!out.exists());
    // --labels where the source names its own labels.
    assert_usage_error(
        &run(&["evaluate", "--model", p(&model), "--builtin", "cad120-like", "--labels", "a,b"]),
        &["--labels", "--builtin cad120-like"],
    );
    assert_usage_error(&run(&["evaluate", "--model", p(&model), "--labels", "a,b"]), &["--labels", "--data"]);
    std::fs::remove_dir_all(&d).unwrap();
}
