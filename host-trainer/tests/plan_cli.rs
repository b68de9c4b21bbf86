//! The planning commands end to end: `coop` writes the controller blob, `plan` prints the beams, every candidate's
//! expected reward and the plan, `plan-beams` writes its table as CSV and JSON, and bad inputs give one clear error.

mod common;
use common::{assert_clean_error, assert_usage_error, example, p, run, scratch, stderr};

/// This suite's part of the scratch folders' names.
const SUITE: &str = "plan";

#[test]
fn coop_plan_and_plan_beams() {
    let d = scratch(SUITE, "flow");
    let model = d.join("m.model");
    let o = run(&["train", "--epochs", "3", "--out", p(&model)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let ex = example();

    let blob = d.join("assembly.coop");
    let o = run(&["coop", "--coop", p(&ex), "--model", p(&model), "--out", p(&blob)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let bytes = std::fs::read(&blob).unwrap();
    assert_eq!(&bytes[..4], b"ANTC");
    // 2 states x 11 human actions x 3 robot actions = 66 entries: 20 header + (1 + 66) + (1 + 4 * 66).
    assert_eq!(bytes.len(), 20 + 67 + 265);
    assert_eq!(bytes[6..10], [2, 11, 3, 0]);

    let o = run(&["plan", "--model", p(&model), "--coop", p(&ex), "--frame", "10", "--beams", "4", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["beams"].as_array().unwrap().len(), 4);
    let cands = v["candidates"].as_array().unwrap();
    assert_eq!(cands.len(), 27);
    // The plan is the first candidate of the largest value, and its first action is the plan's first.
    let values: Vec<f64> = cands.iter().map(|c| c["value"].as_f64().unwrap()).collect();
    let best = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let i = values.iter().position(|&x| x == best).unwrap();
    assert_eq!(v["candidate"].as_u64().unwrap() as usize, i);
    assert_eq!(v["plan"], cands[i]["actions"]);
    assert_eq!(v["first_action"], cands[i]["actions"][0]);
    assert_eq!(v["state"], "idle");
    // A candidate list: only those are evaluated, in list order.
    let o = run(&[
        "plan",
        "--model",
        p(&model),
        "--coop",
        p(&ex),
        "--frame",
        "10",
        "--candidates",
        "wait,wait,wait;hold,hold,hold",
        "--state",
        "part_ready",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("(2 candidates)") && text.contains("state part_ready"), "{text}");
    assert!(text.contains("the robot does now:"), "{text}");

    let (csv, json) = (d.join("t.csv"), d.join("t.json"));
    let o = run(&[
        "plan-beams",
        "--model",
        p(&model),
        "--coop",
        p(&ex),
        "--horizon",
        "2",
        "--windows",
        "8",
        "--csv",
        p(&csv),
        "--json-out",
        p(&json),
        "--plot",
        p(&d.join("plots")),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let png = std::fs::read(d.join("plots/beam-estimate.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let svg = std::fs::read_to_string(d.join("plots/beam-estimate.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("regret"), "the plot names its curves");
    let csv_text = std::fs::read_to_string(&csv).unwrap();
    assert!(csv_text.starts_with("beams,mean_mass,mean_abs_error,"), "{csv_text}");
    assert_eq!(csv_text.lines().count(), 1 + 11, "K = 1..=V");
    let t: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    let rows = t["rows"].as_array().unwrap();
    assert_eq!((t["windows"].as_u64(), t["candidates"].as_u64(), rows.len()), (Some(8), Some(9), 11));
    let err = |k: usize| rows[k]["mean_abs_error"].as_f64().unwrap();
    assert!(err(10) < err(0), "{t}");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn bad_planning_inputs_give_one_clear_error() {
    let d = scratch(SUITE, "bad");
    let model = d.join("m.model");
    let o = run(&["train", "--epochs", "1", "--out", p(&model)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let write = |name: &str, text: &str| {
        let f = d.join(name);
        std::fs::write(&f, text).unwrap();
        f
    };
    let bad =
        write("bad.json", r#"{"states": ["a"], "robot_actions": ["w"], "rules": [{"human": "jumping", "reward": 1}]}"#);
    let out = d.join("bad.coop");
    assert_clean_error(
        &run(&["coop", "--coop", p(&bad), "--out", p(&out)]),
        &["bad.json", "rules[0].human", "jumping"],
    );
    assert!(!out.exists());
    let syntax = write("syntax.json", "{\n\"states\": [\"a\"]\n\"robot_actions\": []}");
    assert_clean_error(&run(&["coop", "--coop", p(&syntax), "--out", p(&out)]), &["syntax.json:3"]);
    let ex = example();
    assert_usage_error(
        &run(&["plan", "--model", p(&model), "--coop", p(&ex), "--state", "flying"]),
        &["--state", "flying"],
    );
    assert_usage_error(
        &run(&["plan", "--model", p(&model), "--coop", p(&ex), "--candidates", "wait,jump,wait"]),
        &["--candidates", "jump"],
    );
    assert_usage_error(
        &run(&["plan", "--model", p(&model), "--coop", p(&ex), "--plan-horizon", "9", "--horizon", "8"]),
        &["--plan-horizon 9", "1..=8"],
    );
    assert_usage_error(&run(&["plan-beams", "--model", p(&model), "--coop", p(&ex), "--horizon", "5"]), &["too many"]);
    assert_usage_error(
        &run(&["plan-beams", "--model", p(&model), "--coop", p(&ex), "--horizon", "6"]),
        &["729 candidate plans exceed the capacity 256"],
    );
    // Human actions are the data's labels: the ACTICIPATE-like vocabulary does not know "reaching".
    assert_clean_error(
        &run(&["coop", "--coop", p(&ex), "--builtin", "acticipate-like", "--out", p(&out)]),
        &["coop-assembly.json", "rules[3].human", "unknown human action `placing`"],
    );
    std::fs::remove_dir_all(&d).unwrap();
}
