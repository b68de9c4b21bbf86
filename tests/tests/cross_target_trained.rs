#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)]
//! Trained models on the controller, three ways: the models `host-trainer` trains on the built-in CAD-120-like
//! (anticipation) and ACTICIPATE-like (intention) data, as float blobs and quantized to int8 and int16, streamed
//! through the firmware loop on the host, on the Cortex-M4F and on RV32.
//!
//! 1. Every traced value is bit-identical on host and both targets (the whole trace).
//! 2. The trainer's evaluation path (`host_trainer::eval::HostRunner`, which `evaluate` and `cross-validate` use)
//!    gives the same beams, log-probabilities and probabilities, bit for bit, as the firmware loop, at every tick
//!    with a full window; and the same intention distributions.
//! 3. On the RV32 image (software float), nothing the fixed-point path calls is a float routine, while the float
//!    path does call them (the check sees what it claims to).
//! 4. The anticipation streams carry `examples/coop-assembly.json`: the float and the fixed-point planners run after
//!    every prediction, their plans are part of the comparison, and each traced fixed-point plan is what
//!    `predictor_core::plan` over a `QCoopModel` makes of the traced beams.

use firmware_sim::cross::{QemuPolicy, prepare, qemu_policy, run_target};
use firmware_sim::stream::{LoopSettings, Stream};
use firmware_sim::symbols::{call_graph, is_float_routine, reachable};
use firmware_sim::trace::{self, Line};
use firmware_sim::{Target, run_host};
use host_trainer::data::{Dataset, synth};
use host_trainer::eval::{CoreModel, HostRunner};
use host_trainer::export::{AnyModel, OwnedModel};
use host_trainer::meta::{ModelMeta, Recipe};
use host_trainer::quant::quantize;
use host_trainer::train::{TrainConfig, train_anticipation, train_intention};
use predictor_core::fixed::{QIntentionTracker, WeightKind};
use predictor_core::{IntentionTracker, ModelKind};
use std::sync::OnceLock;

/// Anticipation frames per stream (a prediction after each) and intention frames per trial.
const ANTICIPATION_TICKS: usize = 12;
const INTENTION_TICKS: usize = 90;

/// One trained model in the three encodings, and the data it came from.
struct Trained {
    ds: Dataset,
    blobs: Vec<(String, Vec<u8>)>,
}

fn trained(kind: ModelKind) -> Trained {
    let (ds, cfg) = match kind {
        ModelKind::Anticipation => (
            synth::cad120_like(&synth::Cad120LikeConfig::default()),
            TrainConfig { max_epochs: 12, ..TrainConfig::default() },
        ),
        ModelKind::Intention => (
            synth::acticipate_like(&synth::ActicipateLikeConfig { trials: 48, ..Default::default() }),
            TrainConfig { max_epochs: 6, ..TrainConfig::default() },
        ),
    };
    let all: Vec<usize> = (0..ds.sequences.len()).collect();
    let t = match kind {
        ModelKind::Anticipation => train_anticipation(&ds, &all, &cfg, &mut |_| {}),
        ModelKind::Intention => train_intention(&ds, &all, &cfg, &mut |_| {}),
    }
    .unwrap();
    // What `anticipate train` writes: the labels, the feature columns with their names, the recipe and the training
    // record, so the targets' loaders check every kind of section a trained blob carries.
    let recipe = Recipe { source: format!("builtin:{}", ds.name), rate_hz: ds.step.rate_hz(), ..Recipe::default() };
    let meta = ModelMeta::for_training(&ds, &t.dims, recipe, &cfg);
    let owned = OwnedModel { dims: t.dims, params: t.params, meta };
    let mut blobs = vec![("f32".to_string(), owned.to_blob().unwrap())];
    for (name, wk) in [("int8", WeightKind::I8), ("int16", WeightKind::I16)] {
        blobs.push((name.to_string(), quantize(&owned, &ds, &all, wk).unwrap().blob));
    }
    for (name, blob) in &blobs {
        let b = predictor_core::Blob::parse(blob).unwrap();
        let kinds: Vec<u16> = b.sections().map(|s| s.kind).collect();
        assert_eq!(kinds, [1, 2, 3, 4], "{name}: labels, features, recipe and training record");
        assert_eq!(b.labels().unwrap().len(), usize::from(b.header().dims.vocab), "{name}");
        assert_eq!(b.features().unwrap().names.unwrap().len(), ds.feature_names.len(), "{name}");
    }
    Trained { ds, blobs }
}

/// The example scenario's cooperation model as the controller's blob.
fn assembly_coop(ds: &Dataset) -> Vec<u8> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/coop-assembly.json");
    let human = host_trainer::planning::human_vocabulary(&ds.label_names, true);
    host_trainer::planning::read_coop(&path, &human).unwrap().to_blob().unwrap()
}

/// The streams: for each model encoding, two sequences of each data set.
fn streams(ant: &Trained, int: &Trained) -> Vec<(Stream, ModelKind, usize)> {
    let mut out = Vec::new();
    let settings = LoopSettings { predict_every: 1, plan_horizon: 3, ..LoopSettings::CAD120 };
    let coop = assembly_coop(&ant.ds);
    let intention = LoopSettings { predict_every: 1, width: 0, horizon: 0, ..LoopSettings::ACTICIPATE };
    for (t, kind, ticks, st) in [
        (ant, ModelKind::Anticipation, ANTICIPATION_TICKS, settings),
        (int, ModelKind::Intention, INTENTION_TICKS, intention),
    ] {
        let f = t.ds.feature_names.len();
        for (name, blob) in &t.blobs {
            for seq_index in [0usize, 7] {
                let seq = &t.ds.sequences[seq_index];
                let frames: Vec<Vec<f32>> = (0..seq.len().min(ticks)).map(|k| seq.frame(k, f).to_vec()).collect();
                let s = Stream {
                    name: format!("trained {kind:?} {name} on {} {}", t.ds.name, seq.id),
                    blob: blob.clone(),
                    coop: if kind == ModelKind::Anticipation { coop.clone() } else { Vec::new() },
                    frames,
                    settings: st,
                };
                out.push((s, kind, seq_index));
            }
        }
    }
    out
}

struct Runs {
    ant: Trained,
    int: Trained,
    streams: Vec<(Stream, ModelKind, usize)>,
    host: String,
    targets: Vec<(Target, String, std::path::PathBuf)>,
}

/// Trains, builds and runs once per test process; `None` when QEMU is missing outside CI.
fn runs() -> Option<&'static Runs> {
    static RUNS: OnceLock<Option<Runs>> = OnceLock::new();
    RUNS.get_or_init(|| {
        let ant = trained(ModelKind::Anticipation);
        let int = trained(ModelKind::Intention);
        let streams = streams(&ant, &int);
        let plain: Vec<Stream> = streams.iter().map(|(s, _, _)| s.clone()).collect();
        let prepared = prepare("trained-models", &plain).unwrap_or_else(|e| panic!("{e}"));
        let host = prepared.host_trace.clone();
        let mut targets = Vec::new();
        match qemu_policy(&Target::ALL) {
            QemuPolicy::Run => {
                for t in Target::ALL {
                    let run = run_target(&prepared, t).unwrap_or_else(|e| panic!("{e}"));
                    targets.push((t, run.trace, run.elf));
                }
            }
            QemuPolicy::Skip(msg) => {
                eprintln!("{msg}");
                return Some(Runs { ant, int, streams, host, targets });
            }
            QemuPolicy::Fail(msg) => panic!("{msg}"),
        }
        Some(Runs { ant, int, streams, host, targets })
    })
    .as_ref()
}

/// The output lines of scenario `i` with tag `tag` at tick `tick`.
fn lines<'a>(scenario: &'a [Line], tag: &str, tick: usize) -> Vec<&'a Line> {
    scenario
        .iter()
        .filter(|l| l.tag == tag && l.fields.first().map(String::as_str) == Some(&tick.to_string()))
        .collect()
}

fn hex(v: &str) -> u32 {
    u32::from_str_radix(v, 16).unwrap()
}

#[test]
fn trained_models_bit_for_bit_on_every_target() {
    let Some(r) = runs() else { return };
    if r.targets.is_empty() {
        return;
    }
    let compared = r.targets.iter().map(|(t, trace, _)| {
        let n = trace::compare(&r.host, trace).unwrap_or_else(|m| panic!("{}: {m}", t.name()));
        assert!(n > 500, "{}: only {n} lines compared", t.name());
        n
    });
    assert_eq!(compared.count(), 2);
    // The fixed-point scenarios are really there, with beams and distributions.
    assert!(r.host.lines().any(|l| l.starts_with("b ")));
    assert!(r.host.lines().any(|l| l.starts_with("i ")));
    assert!(r.host.lines().any(|l| l.starts_with("B ")));
}

/// The trainer's evaluation path against the firmware loop's trace (host; targets equal it by the test above).
#[test]
fn trainer_evaluation_equals_the_firmware_loop() {
    let Some(r) = runs() else { return };
    let (host, status) = run_host(
        &firmware_sim::stream::encode_suite(&r.streams.iter().map(|(s, _, _)| s.clone()).collect::<Vec<_>>()).unwrap(),
    );
    assert_eq!(status, 0);
    assert_eq!(host, r.host, "the host run is deterministic");
    let mut beams_checked = 0usize;
    let mut dists_checked = 0usize;
    for (i, (s, kind, seq_index)) in r.streams.iter().enumerate() {
        let sc = trace::scenario_lines(&r.host, i);
        let fixed = predictor_core::read_header(&s.blob).unwrap().scalar != predictor_core::ScalarKind::F32;
        let path = std::path::Path::new("stream");
        let loaded = if fixed {
            AnyModel::Fixed(host_trainer::quant::QuantizedModel { blob: s.blob.clone() })
        } else {
            AnyModel::F32(OwnedModel::from_blob(&s.blob, path).unwrap())
        };
        let model = loaded.core(path).unwrap();
        let (beam_tag, dist_tag) = if fixed { ("b", "i") } else { ("B", "I") };
        match kind {
            ModelKind::Anticipation => {
                let ds = &r.ant.ds;
                let seq = &ds.sequences[*seq_index];
                let f = ds.feature_names.len();
                let mut runner = HostRunner::new(model).unwrap();
                for t in 2..s.frames.len() {
                    // As `evaluate` does: reset, the window's W = 3 frames, predict.
                    runner.reset();
                    for k in t - 2..=t {
                        runner.step(seq.frame(k, f)).unwrap();
                    }
                    let p = runner.predict(8, 11, None).unwrap();
                    let traced = lines(&sc, beam_tag, t);
                    assert_eq!(traced.len(), p.beams.len(), "{}: tick {t}: beam count", s.name);
                    for (k, l) in traced.iter().enumerate() {
                        let actions: String = p.beams[k].iter().map(|a| format!("{a:02x}")).collect();
                        assert_eq!(l.fields[2], actions, "{}: tick {t} beam {k} actions", s.name);
                        let (lp, pr) = (hex(&l.fields[3]), hex(&l.fields[4]));
                        let (want_lp, want_pr) = if fixed {
                            ((p.log_probs[k] * 65536.0) as i32 as u32, (p.probs[k] * 1073741824.0) as i32 as u32)
                        } else {
                            ((p.log_probs[k] as f32).to_bits(), (p.probs[k] as f32).to_bits())
                        };
                        assert_eq!(lp, want_lp, "{}: tick {t} beam {k} log_prob", s.name);
                        assert_eq!(pr, want_pr, "{}: tick {t} beam {k} prob", s.name);
                        beams_checked += 1;
                    }
                }
            }
            ModelKind::Intention => {
                let ds = &r.int.ds;
                let seq = &ds.sequences[*seq_index];
                let f = ds.feature_names.len();
                match model {
                    CoreModel::F32(m) => {
                        let mut tr: Box<IntentionTracker<'_, 3>> = Box::new(IntentionTracker::new(m).unwrap());
                        for t in 0..s.frames.len() {
                            let p = tr.step(seq.frame(t, f)).unwrap();
                            let want: Vec<String> = p.iter().map(|x| format!("{:08x}", x.to_bits())).collect();
                            assert_eq!(lines(&sc, dist_tag, t)[0].fields[1..], want[..], "{}: tick {t}", s.name);
                            dists_checked += 1;
                        }
                    }
                    CoreModel::Fixed(m) => {
                        let mut tr: Box<QIntentionTracker<'_, 3>> = Box::new(QIntentionTracker::new(m).unwrap());
                        let mut buf = Vec::new();
                        for t in 0..s.frames.len() {
                            host_trainer::quant::quantize_frame(seq.frame(t, f), m.frac_in(), &mut buf);
                            let p = tr.step(&buf).unwrap();
                            let want: Vec<String> = p.iter().map(|&x| format!("{:08x}", x as u32)).collect();
                            assert_eq!(lines(&sc, dist_tag, t)[0].fields[1..], want[..], "{}: tick {t}", s.name);
                            dists_checked += 1;
                        }
                    }
                }
            }
        }
    }
    // 3 encodings x 2 sequences x 10 ticks x up to 11 beams; 3 x 2 x 90 distributions.
    assert!(beams_checked >= 3 * 2 * 10 * 5, "only {beams_checked} beams checked");
    assert_eq!(dists_checked, 3 * 2 * INTENTION_TICKS);
}

/// The fixed-point path on the RV32 image calls no float routine; the float path calls them.
#[test]
fn fixed_point_path_is_integer_only_on_rv32() {
    let Some(r) = runs() else { return };
    let Some((_, _, elf)) = r.targets.iter().find(|(t, _, _)| *t == Target::Rv32) else { return };
    let graph = call_graph(elf).unwrap_or_else(|e| panic!("{e}"));
    let fixed = reachable(&graph, |n| n.starts_with("fw_common::fixed::calls::"));
    assert!(fixed.len() >= 6, "the fixed-point entry points are in the image: {fixed:?}");
    assert!(fixed.iter().any(|n| n.contains("predictor_core::fixed")), "{fixed:?}");
    let floats: Vec<&String> = fixed.iter().filter(|n| is_float_routine(n)).collect();
    assert!(floats.is_empty(), "the fixed-point path reaches float routines: {floats:?}");
    let float_path = reachable(&graph, |n| {
        let n = firmware_sim::symbols::strip_hash(n);
        n == "fw_common::calls::step" || n == "fw_common::calls::predict"
    });
    assert!(float_path.iter().any(|n| n == "__mulsf3"), "the float path's soft-float calls are seen");
    assert!(float_path.iter().any(|n| n == "__addsf3"));
}

/// No entry point of the core (float and fixed-point paths: load, step, predict, context, intention, planner) can reach
/// the panic machinery in either image's static call graph: the core's "no panics" holds for the compiled code, not
/// only for the source (a bounds check the compiler cannot remove would show up here as a path to
/// `core::panicking`).
#[test]
fn no_core_entry_point_reaches_a_panic() {
    let Some(r) = runs() else { return };
    for (target, _, elf) in &r.targets {
        let graph = call_graph(elf).unwrap_or_else(|e| panic!("{e}"));
        let core =
            reachable(&graph, |n| n.starts_with("fw_common::calls::") || n.starts_with("fw_common::fixed::calls::"));
        assert!(core.iter().any(|n| n.contains("predictor_core::")), "{target:?}: the core is in the image");
        let panics: Vec<&String> =
            core.iter().filter(|n| n.contains("core::panicking") || n.contains("rust_begin_unwind")).collect();
        assert!(panics.is_empty(), "{target:?}: the core reaches {panics:?}");
        // The harness itself does panic (its handler is in the image), so the check can see one.
        let all = reachable(&graph, |n| n == "main" || n.ends_with("::main"));
        assert!(all.iter().any(|n| n.contains("rust_begin_unwind")), "{target:?}: the panic handler is seen");
    }
}

/// Every traced fixed-point plan is the fixed-point planner's choice over the traced beams from the traced state, and
/// the plans follow the predictions (the robot's first action changes along a sequence).
#[test]
fn fixed_point_plans_follow_the_traced_beams() {
    let Some(r) = runs() else { return };
    let coop_blob = assembly_coop(&r.ant.ds);
    let dims = predictor_core::planner::read_coop_header(&coop_blob).unwrap();
    let (mut next, mut reward) = (vec![0u8; dims.table_len()], vec![0i32; dims.table_len()]);
    let coop = predictor_core::fixed::load_coop_q16(&coop_blob, &mut next, &mut reward).unwrap();
    let mut plans = 0usize;
    let mut firsts = std::collections::BTreeSet::new();
    for (i, (s, kind, _)) in r.streams.iter().enumerate() {
        let fixed = predictor_core::read_header(&s.blob).unwrap().scalar != predictor_core::ScalarKind::F32;
        if *kind != ModelKind::Anticipation {
            continue;
        }
        let sc = trace::scenario_lines(&r.host, i);
        let plan_tag = if fixed { "a" } else { "A" };
        assert_eq!(sc.iter().filter(|l| l.tag == plan_tag).count(), s.frames.len(), "{}: a plan per tick", s.name);
        if !fixed {
            continue;
        }
        for t in 0..s.frames.len() {
            let beams: Vec<predictor_core::Beam<8, i32>> = lines(&sc, "b", t)
                .iter()
                .map(|l| {
                    let acts: Vec<u8> = (0..l.fields[2].len() / 2)
                        .map(|k| u8::from_str_radix(&l.fields[2][2 * k..2 * k + 2], 16).unwrap())
                        .collect();
                    predictor_core::Beam {
                        actions: heapless::Vec::from_slice(&acts).unwrap(),
                        log_prob: hex(&l.fields[3]) as i32,
                        prob: hex(&l.fields[4]) as i32,
                    }
                })
                .collect();
            let a = &lines(&sc, "a", t)[0];
            let state: u8 = a.fields[1].parse().unwrap();
            let p = predictor_core::plan(&coop, state, &beams, predictor_core::planner::Candidates::All { horizon: 3 })
                .unwrap();
            assert_eq!(a.fields[2], p.first().to_string(), "{}: tick {t}: first action", s.name);
            assert_eq!(hex(&a.fields[4]) as i32, p.value, "{}: tick {t}: value", s.name);
            assert_eq!(a.fields[5], p.candidate.to_string(), "{}: tick {t}: candidate", s.name);
            firsts.insert(p.first());
            plans += 1;
        }
    }
    assert_eq!(plans, 2 * 2 * ANTICIPATION_TICKS);
    assert!(firsts.len() >= 2, "the robot's first action never changes: {firsts:?}");
}
