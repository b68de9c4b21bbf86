//! Host versus controller, bit for bit: the same streams through the same loop (`fw-common`) on the host, on a
//! Cortex-M4F (hardware float, QEMU mps2-an386) and on an RV32IMAC (software float, QEMU virt). Every recorded value
//! (beams: actions, log_prob, prob; mass; context h and c; intention probabilities; error codes) must have the same
//! bits. A difference fails with the scenario, tick, field and both values.
//!
//! One suite holds every stream, so each firmware image is built once (about 30 s from clean, a relink after) and
//! run once; each test checks its part. Without QEMU the tests print a skip message, unless `CI=true`, where they
//! fail (`bash firmware-sim/ci.sh --install` installs it).
//!
//! The planner runs after every prediction of an anticipation scenario that has a cooperation model (the random
//! streams, the planner's edge cases, and the paper-size model with `examples/coop-assembly.json`); its plans (world
//! state, actions, value bits, candidate) are compared like every other output.
//!
//! Trained models: add `Stream::from_files(blob, frames, settings)` to [`streams`] (see [`recorded_stream`]) or
//! call `firmware_sim::check_streams` with any blobs and frames.

use firmware_sim::cross::{Prepared, QemuPolicy, TargetRun, prepare, qemu_policy, run_target};
use firmware_sim::stream::{LoopSettings, Stream, frames_to_text};
use firmware_sim::synth::{self, SplitMix};
use firmware_sim::trace::{self, compare_scenario};
use firmware_sim::{Target, run_host};
use predictor_core::ContextMode;
use std::io::Write;
use std::ops::Range;
use std::sync::OnceLock;

/// Number of random seeds.
const SEEDS: u64 = 32;

/// Where each part of the suite is.
struct Parts {
    random: Range<usize>,
    edge: Range<usize>,
    paper: Range<usize>,
    recorded: Range<usize>,
    planner: Range<usize>,
    fixed: Range<usize>,
}

/// The example scenario's cooperation model, read through host-trainer's file format, as the controller's blob.
fn assembly_coop() -> (host_trainer::planning::CoopSpec, Vec<u8>) {
    let ds = host_trainer::cli::builtin(host_trainer::cli::Builtin::Cad120Like, 0);
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/coop-assembly.json");
    let spec =
        host_trainer::planning::read_coop(&path, &host_trainer::planning::human_vocabulary(&ds.label_names, true))
            .unwrap();
    let blob = spec.to_blob().unwrap();
    (spec, blob)
}

/// A model trained briefly on the built-in CAD-120-like data, its frames of `subject1_stacking_objects_1` at 5 Hz,
/// planning with the assembly scenario after every prediction: the plans fetch, hold and wait as the predicted
/// futures change.
fn assembly_stream() -> Stream {
    static STREAM: OnceLock<Stream> = OnceLock::new();
    STREAM
        .get_or_init(|| {
            let ds = host_trainer::cli::builtin(host_trainer::cli::Builtin::Cad120Like, 0);
            let all: Vec<usize> = (0..ds.sequences.len()).collect();
            let cfg = host_trainer::train::TrainConfig { max_epochs: 8, ..Default::default() };
            let trained = host_trainer::train::train_anticipation(&ds, &all, &cfg, &mut |_| {}).unwrap();
            let blob = synth::blob(trained.dims, &trained.params);
            let seq = ds.sequences.iter().find(|s| s.id == "subject1_stacking_objects_1").unwrap();
            let f = ds.feature_names.len();
            let frames: Vec<Vec<f32>> = (0..24).map(|t| seq.frame(t, f).to_vec()).collect();
            Stream {
                name: "trained model, subject1_stacking_objects_1, coop-assembly".into(),
                blob,
                coop: assembly_coop().1,
                frames,
                settings: LoopSettings::CAD120,
            }
        })
        .clone()
}

/// A stream read back from files, as a trained model and a recorded stream will be: the blob and a frames text
/// file written to disk, then loaded with `Stream::from_files` (the hook for `host-trainer`'s exports).
fn recorded_stream() -> Stream {
    let mut rng = SplitMix::new(77);
    let dims = synth::random_dims(&mut rng, predictor_core::ModelKind::Anticipation);
    let dims = predictor_core::Dims { features: 12, decoder_start: predictor_core::DecoderStart::StartToken, ..dims };
    let params = synth::random_params(&dims, &mut rng, 1.0);
    let frames = synth::random_frames(12, 10, &mut rng, 2.0);
    let dir = firmware_sim::target::generated_dir().join("recorded");
    std::fs::create_dir_all(&dir).unwrap();
    let (blob_path, frames_path) = (dir.join("model.antm"), dir.join("frames.txt"));
    std::fs::write(&blob_path, synth::blob(dims, &params)).unwrap();
    std::fs::write(&frames_path, format!("# 10 frames of 12 features, exact bits\n{}", frames_to_text(&frames)))
        .unwrap();
    let settings = LoopSettings { predict_every: 2, ..LoopSettings::CAD120 };
    let s = Stream::from_files(&blob_path, &frames_path, settings).unwrap();
    assert_eq!(s.frames, frames, "frames text round trip");
    s
}

/// Every stream of the suite, and where each part is.
fn streams() -> (Vec<Stream>, Parts) {
    let mut v: Vec<Stream> = (0..SEEDS).map(synth::random_stream).collect();
    let random = 0..v.len();
    v.extend(synth::edge_streams());
    let edge = random.end..v.len();
    v.push(synth::paper_stream(11, LoopSettings::ACTICIPATE, 24, ContextMode::Window(3)));
    v.push(synth::paper_intention_stream(12, 10));
    let paper = edge.end..v.len();
    v.push(recorded_stream());
    let recorded = paper.end..v.len();
    v.push(assembly_stream());
    let planner = recorded.end..v.len();
    v.extend(fixed_streams());
    let fixed = planner.end..v.len();
    (v, Parts { random, edge, paper, recorded, planner, fixed })
}

/// The random streams' models quantized to int8 and to int16: sizes odd and even, so on the Cortex-M4 the layers
/// run the DSP kernels where rows and inputs are word-aligned and the portable ones where a frame has an odd length.
fn fixed_streams() -> Vec<Stream> {
    use predictor_core::fixed::WeightKind;
    (0..SEEDS)
        .flat_map(|seed| {
            let s = synth::random_stream(seed);
            [WeightKind::I8, WeightKind::I16].map(|kind| synth::fixed_stream(&s, kind))
        })
        .collect()
}

struct Runs {
    streams: Vec<Stream>,
    parts: Parts,
    prepared: Prepared,
    targets: Vec<TargetRun>,
}

/// Builds and runs the suite once per test process. `None`: QEMU is missing and CI is not set (skip).
fn runs() -> Option<&'static Runs> {
    static RUNS: OnceLock<Result<Option<Runs>, String>> = OnceLock::new();
    let r = RUNS.get_or_init(|| {
        match qemu_policy(&Target::ALL) {
            QemuPolicy::Run => {}
            QemuPolicy::Skip(msg) => {
                // Straight to stderr: libtest captures `eprintln!` of passing tests, and a skip must be seen.
                let _ = writeln!(std::io::stderr(), "\n{msg}\n");
                return Ok(None);
            }
            QemuPolicy::Fail(msg) => return Err(msg),
        }
        let (streams, parts) = streams();
        let prepared = prepare("cross-target-tests", &streams).map_err(|e| e.to_string())?;
        let mut targets = Vec::new();
        for t in Target::ALL {
            targets.push(run_target(&prepared, t).map_err(|e| e.to_string())?);
        }
        Ok(Some(Runs { streams, parts, prepared, targets }))
    });
    match r {
        Ok(Some(runs)) => Some(runs),
        Ok(None) => None,
        Err(e) => panic!("cross-target runs failed: {e}"),
    }
}

/// Compares each scenario in `range` on both targets; panics with the first difference.
fn check_range(runs: &Runs, range: Range<usize>) -> usize {
    let mut lines = 0;
    for run in &runs.targets {
        for i in range.clone() {
            match compare_scenario(&runs.prepared.host_trace, &run.trace, i) {
                Ok(n) => lines += n,
                Err(m) => panic!("{} differs from the host in \"{}\": {m}", run.target.name(), runs.streams[i].name),
            }
        }
    }
    lines
}

#[test]
fn cross_target_random_models_bit_for_bit() {
    let Some(runs) = runs() else { return };
    let n = check_range(runs, runs.parts.random.clone());
    assert!(n > 500, "too little compared: {n} lines");
}

#[test]
fn cross_target_fixed_point_random_models_bit_for_bit() {
    let Some(runs) = runs() else { return };
    let n = check_range(runs, runs.parts.fixed.clone());
    assert!(n > 1000, "too little compared: {n} lines");
    // Both kinds of input reach the M4's layers: frames of odd and of even length.
    let odd =
        runs.streams[runs.parts.fixed.clone()].iter().filter(|s| s.frames.first().is_some_and(|f| f.len() % 2 == 1));
    assert!(odd.count() > 0 && runs.parts.fixed.len() > 10, "the fixed-point streams cover odd frame lengths");
}

#[test]
fn cross_target_edge_inputs_bit_for_bit() {
    let Some(runs) = runs() else { return };
    check_range(runs, runs.parts.edge.clone());
}

#[test]
fn cross_target_paper_size_and_intention_bit_for_bit() {
    let Some(runs) = runs() else { return };
    check_range(runs, runs.parts.paper.clone());
    // The intention scenarios really output distributions (`I`, or `i` from a fixed-point model).
    let intention: Vec<usize> = (0..runs.streams.len())
        .filter(|&i| runs.streams[i].dims().is_ok_and(|d| d.kind == predictor_core::ModelKind::Intention))
        .collect();
    assert!(intention.len() >= 5, "intention scenarios: {intention:?}");
    for &i in &intention {
        let lines = trace::scenario_lines(&runs.prepared.host_trace, i);
        assert!(lines.iter().any(|l| l.tag == "I" || l.tag == "i"), "scenario {i} output no distribution");
    }
}

#[test]
fn cross_target_recorded_stream_from_files_bit_for_bit() {
    let Some(runs) = runs() else { return };
    check_range(runs, runs.parts.recorded.clone());
}

#[test]
fn cross_target_planner_bit_for_bit() {
    let Some(runs) = runs() else { return };
    check_range(runs, runs.parts.planner.clone());
    // Plans were made and compared: in the assembly scenario, after every prediction.
    let lines = trace::scenario_lines(&runs.prepared.host_trace, runs.parts.planner.start);
    let (p, a) = (lines.iter().filter(|l| l.tag == "P").count(), lines.iter().filter(|l| l.tag == "A").count());
    assert_eq!((p, a), (24, 24));
    // The plans differ as the futures do: the robot waits, fetches and holds along the sequence.
    let firsts: std::collections::BTreeSet<&str> =
        lines.iter().filter(|l| l.tag == "A").map(|l| l.fields[2].as_str()).collect();
    assert_eq!(firsts.len(), 3, "first actions {firsts:?}");
    let random_plans: usize = runs
        .parts
        .random
        .clone()
        .map(|i| trace::scenario_lines(&runs.prepared.host_trace, i).iter().filter(|l| l.tag == "A").count())
        .sum();
    assert!(random_plans > 50, "random scenarios made {random_plans} plans");
}

#[test]
fn cross_target_whole_traces_identical() {
    let Some(runs) = runs() else { return };
    for run in &runs.targets {
        if let Err(m) = trace::compare(&runs.prepared.host_trace, &run.trace) {
            panic!("{} differs from the host: {m}", run.target.name());
        }
        // Every scenario ran on the target and reported costs.
        assert_eq!(run.costs.scenarios.len(), runs.streams.len() - 1, "one blob fails to load by design");
        assert!(
            run.costs.scenarios.iter().flat_map(|s| &s.ticks).all(|t| t.step > 0),
            "{}: zero-cost step",
            run.target.name()
        );
    }
}

/// Host only, no QEMU: the edge cases exercise what they claim, so that agreeing on them means something.
#[test]
fn edge_cases_exercise_what_they_claim() {
    let edges = synth::edge_streams();
    let suite = firmware_sim::stream::encode_suite(&edges).unwrap();
    let (host, status) = run_host(&suite);
    assert_eq!(status, 0);
    let find = |name: &str| edges.iter().position(|s| s.name.contains(name)).unwrap_or_else(|| panic!("no {name}"));
    let lines = |name: &str| trace::scenario_lines(&host, find(name));
    // Ties: without END every beam of the all-zero projection has the same log-probability (8 ln 1/5), so the
    // tie-break alone picks the 11 of 5^8 sequences; with END, beams that ended at the same step tie.
    let tied = lines("ties, no END: all 11 beams equal");
    for l in tied.iter().filter(|l| l.tag == "P") {
        let tick = &l.fields[0];
        let lps: Vec<&String> =
            tied.iter().filter(|b| b.tag == "B" && &b.fields[0] == tick).map(|b| &b.fields[3]).collect();
        assert_eq!(lps.len(), 11);
        assert!(lps.iter().all(|x| x == &lps[0]), "tick {tick}: {lps:?}");
    }
    let with_end = lines("ties: all-zero projection");
    let lps: Vec<&String> =
        with_end.iter().filter(|b| b.tag == "B" && b.fields[0] == "0").map(|b| &b.fields[3]).collect();
    assert!(lps.windows(2).any(|w| w[0] == w[1]), "{lps:?}");
    // Overflow with the identity activation is an error value (NonFiniteState = 16), not NaN in the outputs.
    let over = lines("overflow to infinity, identity");
    assert!(over.iter().any(|l| l.tag == "E" && l.fields[2] == "16"), "{over:?}");
    // Requests out of range and a corrupted blob are recorded as errors.
    for (name, code) in [
        ("last action out of range", "14"),
        ("last action missing", "15"),
        ("width beyond", "12"),
        ("horizon beyond", "12"),
    ] {
        assert!(lines(name).iter().any(|l| l.tag == "E" && l.fields[2] == code), "{name}");
    }
    assert_eq!(lines("corrupted blob")[0].fields[2..], ["load".to_string(), "8".to_string()]);
    // Denormal frames reach the model as denormals (the frames are exact in the suite).
    let d = &edges[find("denormal frames")];
    assert!(d.frames.iter().flatten().all(|x| x.is_subnormal()));
    // ±1e30 frames give finite outputs.
    assert!(lines("frames of ±1e30").iter().any(|l| l.tag == "P"));
}

fn hex_actions(field: &str) -> Vec<u8> {
    if field == "-" {
        return Vec::new();
    }
    (0..field.len()).step_by(2).map(|i| u8::from_str_radix(&field[i..i + 2], 16).unwrap()).collect()
}

/// Host only: the loop's plans are what `predictor_core::plan` makes of the traced beams, from the traced state, and
/// the state follows the most probable beam's first action and the plan's first action.
#[test]
fn traced_plans_are_the_planner_on_the_traced_beams() {
    let (spec, _) = assembly_coop();
    let coop = spec.model().unwrap();
    let stream = assembly_stream();
    let suite = firmware_sim::stream::encode_suite(std::slice::from_ref(&stream)).unwrap();
    let (host, status) = run_host(&suite);
    assert_eq!(status, 0);
    let lines = trace::scenario_lines(&host, 0);
    assert_eq!(lines[1].tag, "C");
    assert_eq!(lines[1].fields, ["0", "2", "11", "3", "0", "3"]);
    let mut state = spec.initial;
    let mut firsts = Vec::new();
    for a in lines.iter().filter(|l| l.tag == "A") {
        let tick = &a.fields[0];
        let beams: Vec<(Vec<u8>, f32)> = lines
            .iter()
            .filter(|b| b.tag == "B" && &b.fields[0] == tick)
            .map(|b| (hex_actions(&b.fields[2]), f32::from_bits(u32::from_str_radix(&b.fields[4], 16).unwrap())))
            .collect();
        assert_eq!(beams.len(), 11);
        assert_eq!(a.fields[1], state.to_string(), "tick {tick}: world state");
        let p = predictor_core::plan(&coop, state, &beams, predictor_core::Candidates::All { horizon: 3 }).unwrap();
        assert_eq!(a.fields[2], p.first().to_string(), "tick {tick}");
        assert_eq!(hex_actions(&a.fields[3]), p.actions(), "tick {tick}");
        assert_eq!(a.fields[4], format!("{:08x}", p.value.to_bits()), "tick {tick}");
        assert_eq!(a.fields[5], p.candidate.to_string(), "tick {tick}");
        state = coop.step(state, beams[0].0[0], p.first()).unwrap().0;
        firsts.push(p.first());
    }
    assert_eq!(firsts.len(), 24);
}

/// Host only: the planner's edge cases produce what they claim.
#[test]
fn planner_edge_cases_exercise_what_they_claim() {
    let edges = synth::edge_streams();
    let suite = firmware_sim::stream::encode_suite(&edges).unwrap();
    let (host, status) = run_host(&suite);
    assert_eq!(status, 0);
    let find = |name: &str| edges.iter().position(|s| s.name.contains(name)).unwrap_or_else(|| panic!("no {name}"));
    let lines = |name: &str| trace::scenario_lines(&host, find(name));
    let plans = |name: &str| lines(name).into_iter().filter(|l| l.tag == "A").collect::<Vec<_>>();
    // Zero rewards: every plan is candidate 0 (all waits) with value +0.
    let tied = plans("ties: tied beams, zero rewards");
    assert!(!tied.is_empty());
    assert!(tied.iter().all(|a| a.fields[2..] == ["0", "000000", "00000000", "0"]), "{tied:?}");
    // [0,1] and [1,0] tie at 1.0: the tie-break picks [0,1], candidate 1; the state stays 0 (first action 0).
    let two = plans("two tied best plans");
    assert!(!two.is_empty());
    assert!(two.iter().all(|a| a.fields[1..] == ["0", "0", "0001", "3f800000", "1"]), "{two:?}");
    for (name, call, code) in [
        ("rewards overflow", "plan", "210"),
        ("too many candidates", "plan", "208"),
        ("plan horizon beyond", "plan", "203"),
        ("another vocabulary", "coop", "211"),
    ] {
        let l = lines(name);
        assert!(l.iter().any(|e| e.tag == "E" && e.fields[1] == call && e.fields[2] == code), "{name}: {l:?}");
        assert!(l.iter().all(|e| e.tag != "A"), "{name}");
    }
    let corrupt = lines("corrupted cooperation blob");
    assert!(corrupt.iter().any(|c| c.tag == "C" && c.fields[1..] == ["load", "8"]), "{corrupt:?}");
    // Every second tick predicts, and plans.
    let m2 = lines("random model, M = 2");
    assert_eq!(m2.iter().filter(|l| l.tag == "A").count(), m2.iter().filter(|l| l.tag == "P").count());
    assert!(m2.iter().any(|l| l.tag == "A"));
}
