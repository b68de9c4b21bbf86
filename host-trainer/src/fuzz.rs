//! Entry points for fuzzing: every parser of outside input, fed arbitrary bytes.
//!
//! Each entry takes the bytes of one input file and must return, whatever they are: a malformed input is an error
//! value, never a panic, an abort or an endless loop. Where a parse succeeds, the entry also checks what a successful
//! result promises (a loaded model runs and its beams are ordered with mass <= 1, a data set validates, ...), so a
//! wrong result is a finding too, not only a crash.
//!
//! The libFuzzer binaries in `fuzz/src/bin/` call [`run`] with their own name, and the corpus replay test
//! (`host-trainer/tests/fuzz_corpus.rs`) calls it on every file of `fuzz/corpus/<name>/`, so the fuzzer and the
//! stable test exercise the same code. A new target is one entry in [`TARGETS`], a copy of any file in
//! `fuzz/src/bin/` under the new name, and a seed file or two in `fuzz/corpus/<name>/`.

use crate::data::{self, CsvOptions};
use crate::interop::{self, ModelOptions, NameMap};
use predictor_core::format::{HEADER_LEN, crc32};
use predictor_core::{Anticipator, IntentionTracker, ModelKind};
use std::collections::HashMap;
use std::path::Path;

/// One fuzz target: its name (the binary's and the corpus folder's) and its entry point.
pub struct Target {
    /// Name of the fuzz binary and of its corpus folder.
    pub name: &'static str,
    /// What the target parses.
    pub about: &'static str,
    /// The entry point.
    pub entry: fn(&[u8]),
}

/// Every fuzz target.
pub const TARGETS: &[Target] = &[
    Target { name: "model_blob", about: "predictor_core::format::load, then a prediction", entry: model_blob },
    Target { name: "csv", about: "the CSV interchange format", entry: csv },
    Target { name: "cad120_skeleton", about: "a CAD-120 skeleton file", entry: cad120_skeleton },
    Target { name: "cad120_labels", about: "CAD-120 labeling.txt and activityLabel.txt", entry: cad120_labels },
    Target { name: "cad120_segments", about: "a CAD-120 segment feature (SVM) file", entry: cad120_segments },
    Target { name: "safetensors_import", about: "PyTorch weights from a safetensors file", entry: safetensors_import },
    Target {
        name: "coop_blob",
        about: "predictor_core::planner::load_coop and load_coop_q16, then a plan on both paths",
        entry: coop_blob,
    },
];

/// Runs the target called `name` on `data`; false when there is no such target.
pub fn run(name: &str, data: &[u8]) -> bool {
    match TARGETS.iter().find(|t| t.name == name) {
        Some(t) => {
            (t.entry)(data);
            true
        }
        None => false,
    }
}

/// The text of `data` as the loaders read a file (UTF-8 checked, byte-order mark dropped), or `None`.
fn text(data: &[u8]) -> Option<String> {
    data::text_from_bytes(data.to_vec(), Path::new("fuzz-input")).ok()
}

/// The model loader on arbitrary bytes, as they are and with the checksum rewritten to match (so that mutations reach
/// the checks behind it): see [`model_blob_as_is`].
pub fn model_blob(data: &[u8]) {
    model_blob_as_is(data);
    if data.len() >= HEADER_LEN {
        let mut sealed = data.to_vec();
        let crc = crc32(crc32(0, &sealed[..24]), &sealed[HEADER_LEN..]);
        sealed[24..28].copy_from_slice(&crc.to_le_bytes());
        model_blob_as_is(&sealed);
    }
}

/// The header first (as the host sizes its buffer), then `load` into a buffer of that size and into one too small; a
/// model that loads is stepped over a few frames and asked for a prediction, whose invariants are checked.
fn model_blob_as_is(data: &[u8]) {
    if let Ok(h) = predictor_core::read_header(data)
        && h.scalar != predictor_core::ScalarKind::F32
    {
        return fixed_blob(data, h.dims);
    }
    let Ok(header) = predictor_core::read_header(data) else {
        let mut buf = [0.0f32; 64];
        assert!(predictor_core::load(data, &mut buf).is_err(), "load accepted a blob whose header read_header rejects");
        return;
    };
    let needed = header.dims.param_count();
    if needed > 0 {
        let mut small = vec![0.0f32; needed - 1];
        assert!(predictor_core::load(data, &mut small).is_err(), "load filled a buffer smaller than the model");
    }
    let mut params = vec![0.0f32; needed];
    let Ok(model) = predictor_core::load(data, &mut params) else { return };
    assert_eq!(*model.dims(), header.dims);
    let f = usize::from(header.dims.features);
    let frames: [Vec<f32>; 3] = [vec![0.0; f], vec![1.0; f], (0..f).map(|i| (i as f32 * 0.37).sin()).collect()];
    match header.dims.kind {
        ModelKind::Anticipation => {
            let Ok(mut ant) = Anticipator::<'_, 3, 4, 4>::new(model).map(Box::new) else { return };
            for fr in &frames {
                if ant.step(fr).is_err() {
                    return;
                }
            }
            if let Ok(p) = ant.predict(4, 4, Some(0)) {
                assert!(p.beams.windows(2).all(|w| w[0].log_prob >= w[1].log_prob), "beams out of order");
                assert!(p.mass <= 1.0 + 1e-5, "beam mass {} above 1", p.mass);
                for b in p.beams.iter() {
                    assert!(b.actions.iter().all(|&a| u16::from(a) < header.dims.vocab), "action beyond V");
                }
            }
        }
        ModelKind::Intention => {
            let Ok(mut it) = IntentionTracker::<'_, 3>::new(model).map(Box::new) else { return };
            for fr in &frames {
                if let Ok(p) = it.step(fr) {
                    let sum: f32 = p.iter().sum();
                    assert!((sum - 1.0).abs() < 1e-4, "intention distribution sums to {sum}");
                }
            }
        }
    }
}

/// A fixed-point blob (the header read): `fixed::load` in place, then frames at the i16 limits and a prediction (or
/// intention steps), whose invariants are checked in the fixed formats.
fn fixed_blob(data: &[u8], dims: predictor_core::Dims) {
    let mut buf = [0.0f32; 64];
    assert!(predictor_core::load(data, &mut buf).is_err(), "the float loader accepted a fixed-point blob");
    let Ok(model) = predictor_core::fixed::load(data) else { return };
    assert_eq!(*model.dims(), dims);
    let f = usize::from(dims.features);
    let frames: [Vec<i16>; 3] =
        [vec![0; f], vec![i16::MAX; f], (0..f).map(|i| if i % 2 == 0 { i16::MIN } else { 77 }).collect()];
    let one = 1i64 << predictor_core::fixed::arith::P_FRAC;
    match dims.kind {
        ModelKind::Anticipation => {
            let Ok(mut ant) = predictor_core::fixed::QAnticipator::<'_, 3, 4, 4>::new(model).map(Box::new) else {
                return;
            };
            for fr in &frames {
                assert!(ant.step(fr).is_ok(), "a frame of the right length was refused");
            }
            if let Ok(p) = ant.predict(4, 4, Some(0)) {
                assert!(p.beams.windows(2).all(|w| w[0].log_prob >= w[1].log_prob), "beams out of order");
                // Each probability is exp of a score <= 0 (at most 1.0 in Q30); the approximations allow a little over.
                assert!(i64::from(p.mass) <= one + one / 1000, "beam mass {} above 1", p.mass);
                for b in p.beams.iter() {
                    assert!(b.log_prob <= 0 && b.prob >= 0, "a beam's score or probability out of range");
                    assert!(b.actions.iter().all(|&a| u16::from(a) < dims.vocab), "action beyond V");
                }
            }
        }
        ModelKind::Intention => {
            let Ok(mut it) = predictor_core::fixed::QIntentionTracker::<'_, 3>::new(model).map(Box::new) else {
                return;
            };
            for fr in &frames {
                let p = it.step(fr);
                assert!(p.is_ok(), "a frame of the right length was refused");
                if let Ok(p) = p {
                    let sum: i64 = p.iter().map(|&x| i64::from(x)).sum();
                    assert!((sum - one).abs() <= one / 1000, "intention distribution sums to {sum} (Q30)");
                }
            }
        }
    }
}

/// The cooperation-model loaders on arbitrary bytes (as they are and with the checksum rewritten), into tables of the
/// header's size and one too small; a model that loads on both paths plans over a few futures, and the two paths
/// agree on what is valid.
pub fn coop_blob(data: &[u8]) {
    use predictor_core::planner::{COOP_HEADER_LEN, Candidates, load_coop, load_coop_q16, read_coop_header};
    let mut inputs = vec![data.to_vec()];
    if data.len() >= COOP_HEADER_LEN {
        let mut sealed = data.to_vec();
        let crc = crc32(crc32(0, &sealed[..16]), &sealed[COOP_HEADER_LEN..]);
        sealed[16..20].copy_from_slice(&crc.to_le_bytes());
        inputs.push(sealed);
    }
    for blob in &inputs {
        let Ok(dims) = read_coop_header(blob) else {
            assert!(load_coop(blob, &mut [0; 64], &mut [0.0; 64]).is_err(), "load_coop accepted a bad header");
            continue;
        };
        let n = dims.table_len();
        if n > 0 {
            let (mut next, mut reward) = (vec![0u8; n - 1], vec![0.0f32; n - 1]);
            assert!(load_coop(blob, &mut next, &mut reward).is_err(), "load_coop filled tables smaller than S x V x R");
        }
        let (mut next, mut reward, mut next_q, mut reward_q) =
            (vec![0u8; n], vec![0.0f32; n], vec![0u8; n], vec![0i32; n]);
        let float = load_coop(blob, &mut next, &mut reward);
        let fixed = load_coop_q16(blob, &mut next_q, &mut reward_q);
        assert_eq!(float.is_ok(), fixed.is_ok(), "the float and fixed-point loaders disagree on {blob:?}");
        let (Ok(fm), Ok(qm)) = (float, fixed) else { continue };
        for (s, h, r) in [(0u8, 0u8, 0u8), (dims.states - 1, dims.human - 1, dims.robot - 1)] {
            let (a, b) = (fm.step(s, h, r).map(|x| x.0), qm.step(s, h, r).map(|x| x.0));
            assert_eq!(a, b, "the two loaders read different transitions");
        }
        let v = dims.human.max(1);
        let futures: Vec<(Vec<u8>, f32)> =
            (0..3u8).map(|k| (vec![k % v, (k + 1) % v, (2 * k + 1) % v], 0.25 + f32::from(k) * 0.125)).collect();
        let horizon = if usize::from(dims.robot).pow(3) <= 256 { 3 } else { 1 };
        let state = dims.initial;
        let all = Candidates::All { horizon };
        if let Ok(p) = predictor_core::plan(&fm, state, &futures, all) {
            assert!(p.value.is_finite() && p.actions().len() == horizon && p.first() < dims.robot);
        }
        let beams: Vec<predictor_core::Beam<3, i32>> = futures
            .iter()
            .map(|(a, p)| predictor_core::Beam {
                actions: heapless::Vec::from_slice(a).unwrap_or_default(),
                log_prob: 0,
                prob: (*p * 1_073_741_824.0) as i32,
            })
            .collect();
        if let Ok(p) = predictor_core::fixed::plan::plan(&qm, state, &beams, all) {
            assert!(p.actions().len() == horizon && p.first() < dims.robot);
        }
    }
}

/// The CSV interchange parser, with the file's own metadata and with the rate given; a data set it returns
/// validates.
pub fn csv(data: &[u8]) {
    let Some(text) = text(data) else { return };
    for opts in [CsvOptions::default(), CsvOptions { rate_hz: Some(5.0), ..CsvOptions::default() }] {
        if let Ok(ds) = data::parse_csv(&text, Path::new("fuzz.csv"), &opts) {
            assert!(ds.validate().is_ok(), "parse_csv returned a data set that does not validate");
        }
    }
}

/// The CAD-120 skeleton-file parser; the frames it returns are strictly increasing.
pub fn cad120_skeleton(data: &[u8]) {
    let Some(text) = text(data) else { return };
    if let Ok(poses) = data::cad120::parse_skeleton_text(&text, Path::new("fuzz.txt")) {
        assert!(!poses.is_empty(), "a skeleton file without frames parsed");
        assert!(poses.windows(2).all(|w| w[0].frame < w[1].frame), "skeleton frames out of order");
        assert!(poses.iter().all(|p| p.positions.iter().flatten().all(|v| v.is_finite())), "non-finite position");
    }
}

/// The CAD-120 `labeling.txt` and `activityLabel.txt` parsers (both read comma-separated lines, so one input
/// feeds both); segments they return are well-formed.
pub fn cad120_labels(data: &[u8]) {
    let Some(text) = text(data) else { return };
    if let Ok(videos) = data::cad120::parse_labeling_text(&text, Path::new("labeling.txt")) {
        for (_, segments) in &videos {
            assert!(segments.iter().all(|s| 1 <= s.start && s.start <= s.end), "segment with a bad range");
            assert!(segments.iter().all(|s| usize::from(s.label) < data::SUB_ACTIVITIES.len()), "bad label");
        }
    }
    let mut subjects = HashMap::new();
    let _ = data::cad120::parse_activity_labels_text(&text, Path::new("activityLabel.txt"), &mut subjects);
}

/// The CAD-120 segment feature-file parser; a parsed file's blocks have their documented sizes.
pub fn cad120_segments(data: &[u8]) {
    let Some(text) = text(data) else { return };
    if let Ok(seg) = data::cad120::parse_segment_file(&text, Path::new("v_1.txt")) {
        assert!(usize::from(seg.label) < data::SUB_ACTIVITIES.len(), "sub-activity out of range");
        assert_eq!(seg.skeleton.len(), data::cad120::SKELETON_FEATURES);
        assert!(seg.objects.iter().all(|(_, o)| o.len() == data::cad120::OBJECT_FEATURES), "object block size");
    }
}

/// The safetensors importer, with the default names and with top-level embedding names; a model it returns has the weight count
/// of its dimensions, all finite, and exports and imports back to the same bits.
pub fn safetensors_import(data: &[u8]) {
    let path = Path::new("fuzz.safetensors");
    let top = NameMap { embed: String::new(), encoder: "rnn".into(), decoder: "dec".into(), proj: "out".into() };
    let _ = interop::list_tensors(data, path);
    for names in [NameMap::default(), top] {
        let Ok(m) = interop::import_safetensors(data, path, &names, &ModelOptions::default()) else { continue };
        assert_eq!(m.params.len(), m.dims.param_count(), "weight count");
        assert!(m.params.iter().all(|w| w.is_finite()), "non-finite weight imported");
        if let Ok(bytes) = interop::export_safetensors(&m, &names, interop::LstmNames::Cell) {
            let back = interop::import_safetensors(&bytes, path, &names, &ModelOptions::default());
            let back = back.unwrap_or_else(|e| panic!("an exported model does not import: {e}"));
            assert_eq!(back.dims, m.dims);
            assert!(back.params.iter().zip(&m.params).all(|(a, b)| a.to_bits() == b.to_bits()), "round trip");
        }
    }
}
