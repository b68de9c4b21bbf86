//! The cooperation file, the example scenario's choices, and the beam estimate against the exact expectation.

use super::*;
use crate::data::Dataset;
use crate::rng::Rng;
use predictor_core::planner::{expected_reward, load_coop};
use predictor_core::{Dims, plan};
use std::path::Path;

const EXAMPLE: &str = include_str!("../../../examples/coop-assembly.json");

fn cad120() -> Dataset {
    crate::cli::builtin(crate::cli::Builtin::Cad120Like, 0)
}

fn example() -> CoopSpec {
    parse_coop(EXAMPLE, Path::new("examples/coop-assembly.json"), &human_vocabulary(&cad120().label_names, true))
        .unwrap()
}

#[test]
fn the_example_file_gives_the_tables_its_rules_say() {
    let c = example();
    assert_eq!(c.states, ["idle", "part_ready"]);
    assert_eq!(c.robot, ["wait", "fetch", "hold"]);
    assert_eq!(c.human.len(), 11);
    assert_eq!(c.human.last().map(String::as_str), Some("END"));
    let m = c.model().unwrap();
    let id = |n: &str| c.human_id(n).unwrap();
    let (wait, fetch, hold) = (0, 1, 2);
    let (idle, ready) = (0, 1);
    // Rules in file order, later ones overriding: each entry worked out from the file by hand.
    assert_eq!(m.step(idle, id("eating"), wait), Some((idle, 0.0)));
    assert_eq!(m.step(idle, id("eating"), fetch), Some((ready, -0.5)));
    assert_eq!(m.step(ready, id("eating"), fetch), Some((ready, -1.0)));
    assert_eq!(m.step(ready, id("eating"), hold), Some((ready, -0.5)));
    assert_eq!(m.step(idle, id("placing"), hold), Some((idle, 3.0)));
    assert_eq!(m.step(ready, id("reaching"), wait), Some((idle, 2.0)));
    assert_eq!(m.step(ready, id("reaching"), fetch), Some((ready, 1.0)));
    assert_eq!(m.step(idle, id("reaching"), wait), Some((idle, -1.0)));
    assert_eq!(m.step(idle, id("reaching"), fetch), Some((ready, -1.5)));
    assert_eq!(m.step(idle, id("END"), fetch), Some((idle, -0.5)));
    assert_eq!(m.step(ready, id("END"), hold), Some((ready, -0.5)));
    assert_eq!(m.step(ready, id("END"), wait), Some((ready, 0.0)));
    // The blob carries exactly these tables.
    let blob = c.to_blob().unwrap();
    let (mut n, mut r) = (vec![0u8; 66], vec![0.0f32; 66]);
    assert_eq!(load_coop(&blob, &mut n, &mut r).unwrap(), m);
}

#[test]
fn the_chosen_plan_follows_the_predicted_futures() {
    let c = example();
    let m = c.model().unwrap();
    let seq = |names: &[&str]| names.iter().map(|n| c.human_id(n).unwrap()).collect::<Vec<u8>>();
    let reach_soon = seq(&["moving", "reaching", "placing"]);
    let place_now = seq(&["placing", "moving", "reaching"]);
    let eat = seq(&["eating", "drinking", "eating"]);
    let all = Candidates::All { horizon: 3 };
    let first = |futures: &[(Vec<u8>, f32)]| {
        let p = plan(&m, c.initial, futures, all).unwrap();
        (c.robot_names(&[p.first()]).concat(), c.robot_names(p.actions()), p.value)
    };
    // A reach is coming: fetch now, let the person take the part, hold while it is placed:
    // -0.5 + 2 + 3 = 4.5.
    let (a, plan_a, v) = first(&[(reach_soon.clone(), 0.6), (place_now.clone(), 0.3)]);
    assert_eq!(a, "fetch");
    assert_eq!(plan_a, ["fetch", "wait", "hold"]);
    // 0.6 * 4.5 + 0.3 * (placing-first: fetch -0.5, wait 0, hold while reaching 1.5 = 1) over 0.9.
    assert_eq!(v, (0.6f32 * 4.5 + 0.3 * 1.0) / (0.6 + 0.3));
    // The person places a part now: hold, fetch for the reach after, hold again (the less likely future places
    // then): placing-first 3 - 0.5 + 1.5 = 4, reach-soon -0.5 - 1.5 + 3 = 1.
    let (b, plan_b, v) = first(&[(reach_soon.clone(), 0.3), (place_now.clone(), 0.6)]);
    assert_eq!(b, "hold");
    assert_eq!(plan_b, ["hold", "fetch", "hold"]);
    assert_eq!(v, (0.3f32 * 1.0 + 0.6 * 4.0) / (0.3 + 0.6));
    // Eating and drinking: nothing to help with; waiting costs nothing.
    // Mostly eating, a small chance of a reach: waiting throughout loses only the unassisted reach (-1), while
    // fetching for it costs effort in the likely future.
    let (w, plan_w, v) = first(&[(eat.clone(), 0.7), (reach_soon.clone(), 0.05)]);
    assert_eq!((w.as_str(), plan_w.concat()), ("wait", "waitwaitwait".to_string()));
    assert_eq!(v, -0.05f32 / (0.7 + 0.05)); // 0.05 x -1 over 0.75
    let (w, plan_w, v) = first(&[(eat, 1.0)]);
    assert_eq!((w, plan_w, v), ("wait".to_string(), vec!["wait".to_string(); 3], 0.0));
    // The value of the chosen plan is its expected reward.
    let ids: Vec<u8> = plan_a.iter().map(|n| c.robot_id(n).unwrap()).collect();
    let futures = [(reach_soon, 0.6f32), (place_now, 0.3)];
    assert_eq!(plan(&m, 0, &futures, all).unwrap().value, expected_reward(&m, 0, &futures, &ids).unwrap());
}

fn err(text: &str) -> String {
    parse_coop(text, Path::new("c.json"), &human_vocabulary(&cad120().label_names, true)).unwrap_err().to_string()
}

#[test]
fn bad_files_give_one_error_naming_the_file_and_field() {
    let base =
        |rules: &str| format!(r#"{{"states": ["a", "b"], "robot_actions": ["wait", "go"], "rules": [{rules}]}}"#);
    let cases: Vec<(String, &[&str])> = vec![
        (base(r#"{"human": "reachin", "reward": 1}"#), &["c.json", "rules[0].human", "reachin", "reaching"]),
        (base(r#"{"reward": 1}, {"next": "c"}"#), &["rules[1].next", "unknown state `c`"]),
        (base(r#"{"state": "z", "reward": 1}"#), &["rules[0].state", "`z`"]),
        (base(r#"{"robot": ["go", "run"], "reward": 1}"#), &["rules[0].robot", "`run`"]),
        (base(r#"{"robot": [], "reward": 1}"#), &["rules[0].robot", "empty list"]),
        (base(r#"{"robot": "go"}"#), &["rules[0]", "neither"]),
        (base(r#"{"reward": 1e39}"#), &["rules[0].reward", "finite"]),
        (base(r#"{"rewrd": 1}"#), &["c.json:1:", "unknown field `rewrd`"]),
        ("{\n  \"states\": [\"a\"],\n  \"robot_actions\": [\"w\"],\n  \"rules\": [,]\n}".into(), &["c.json:4:"]),
        (r#"{"states": [], "robot_actions": ["w"]}"#.into(), &["field `states`", "at least one"]),
        (r#"{"states": ["a", "a"], "robot_actions": ["w"]}"#.into(), &["states[1]", "twice"]),
        (r#"{"states": ["a"], "robot_actions": ["w", "*"]}"#.into(), &["robot_actions[1]"]),
        (
            r#"{"states": ["a"], "robot_actions": ["1","2","3","4","5","6","7","8","9"]}"#.into(),
            &["robot_actions", "capacity of 8"],
        ),
        (r#"{"states": ["a"], "initial": "b", "robot_actions": ["w"]}"#.into(), &["field `initial`", "`b`"]),
        (r#"{"states": ["a"], "robot_actions": ["w"], "default_reward": 1e300}"#.into(), &["default_reward"]),
        (r#"{"robot_actions": ["w"]}"#.into(), &["missing field `states`"]),
    ];
    for (text, want) in cases {
        let e = err(&text);
        for w in want {
            assert!(e.contains(w), "{text}\n  -> {e}\n  (wanted {w})");
        }
        assert_eq!(e.lines().count(), 1, "{e}");
    }
    // A missing file names the file.
    let e = read_coop(Path::new("/nonexistent/coop.json"), &["a".into()]).unwrap_err().to_string();
    assert!(e.contains("/nonexistent/coop.json"), "{e}");
}

/// A paper-size anticipation model with seeded random weights over the cad120-like data's 32 features.
fn random_model(seed: u64) -> (Dims, Vec<f32>) {
    let dims = Dims::paper_anticipation(32, 11);
    let mut rng = Rng::new(seed);
    let params = (0..dims.param_count()).map(|_| rng.uniform(-0.5, 0.5)).collect();
    (dims, params)
}

#[test]
fn the_beam_estimate_is_exact_once_the_beams_hold_every_future_and_improves_with_k() {
    let ds = cad120();
    let coop = example();
    let (dims, params) = random_model(5);
    let model = Model::new(dims, &params).unwrap();
    // N = 1: the 11 beams of K = 11 are all 11 futures, so the estimate is the exact expectation (up to f32
    // rounding) and the plans agree.
    let t1 =
        beam_error_table(&model, &ds, &coop, &BeamErrorConfig { horizon: 1, max_beams: 11, windows: 12, state: 0 })
            .unwrap();
    assert_eq!(t1.rows.len(), 11);
    assert_eq!(t1.mean_sequences, 11.0);
    let full = &t1.rows[10];
    assert!(full.max_abs_error < 1e-5, "{full:?}");
    assert!((full.mean_mass - 1.0).abs() < 1e-5, "{full:?}");
    assert_eq!((full.plan_agreement, full.mean_regret), (1.0, 0.0));
    // N = 2 (111 futures with END absorbing): the error at K = 11 is well below the greedy one.
    let t2 =
        beam_error_table(&model, &ds, &coop, &BeamErrorConfig { horizon: 2, max_beams: 11, windows: 12, state: 1 })
            .unwrap();
    assert_eq!(t2.mean_sequences, 111.0);
    assert_eq!(t2.candidates, 9);
    let (k1, k11) = (&t2.rows[0], &t2.rows[10]);
    assert!(k11.mean_abs_error < 0.6 * k1.mean_abs_error, "{}", t2.to_text());
    assert!(t2.rows.windows(2).all(|w| w[1].mean_abs_error <= w[0].mean_abs_error), "{}", t2.to_text());
    assert!(k11.mean_mass > k1.mean_mass);
    assert!(t2.rows.iter().all(|r| r.mean_regret >= -1e-9 && r.max_abs_error >= r.mean_abs_error));
    // The CSV has a header and one row per K; the same table twice is the same bits.
    assert_eq!(t2.to_csv().lines().count(), 12);
    let again =
        beam_error_table(&model, &ds, &coop, &BeamErrorConfig { horizon: 2, max_beams: 11, windows: 12, state: 1 })
            .unwrap();
    assert_eq!(again, t2);
}

#[test]
fn exact_values_match_a_direct_sum_over_enumerated_sequences() {
    // The exact expectation for N = 1 by hand: sum over the 11 actions of softmax probability times reward.
    let ds = cad120();
    let coop = example();
    let (dims, params) = random_model(8);
    let model = Model::new(dims, &params).unwrap();
    let (mut ant, last) = observe(model, &ds, 3, 6).unwrap();
    let cands = all_sequences(3, 1);
    assert_eq!(cands, [vec![0], vec![1], vec![2]]);
    let (exact, n) = exact_values(&ant, last, &coop, 1, 1, &cands).unwrap();
    assert_eq!(n, 11);
    let pred = ant.predict(1, 11, last).unwrap();
    let m = coop.model().unwrap();
    for (c, x) in cands.iter().zip(&exact) {
        let (mut num, mut den) = (0.0f64, 0.0f64);
        for b in &pred.beams {
            let p = f64::from(b.log_prob).exp();
            num += p * f64::from(m.step(1, b.actions[0], c[0]).unwrap().1);
            den += p;
        }
        assert!((num / den - x).abs() < 1e-12, "{c:?}: {} vs {x}", num / den);
    }
    assert_eq!(all_sequences(2, 3).len(), 8);
    assert_eq!(all_sequences(2, 3)[3], [0, 1, 1]);
}
