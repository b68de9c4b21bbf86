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
use predictor_core::format::{HEADER_LEN, feature_hash};
use predictor_core::host::{crc32, header_crc, section_len};
use predictor_core::{
    Anticipator, Blob, Header, IntentionTracker, LoadError, ModelKind, ScalarKind, SectionKind, fixed, load,
    load_in_place, read_header,
};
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
    Target {
        name: "model_blob",
        about: "predictor_core::format::Blob::parse, its sections, load, load_in_place and fixed::load, then a prediction",
        entry: model_blob,
    },
    Target { name: "csv", about: "the CSV interchange format", entry: csv },
    Target { name: "cad120_skeleton", about: "a CAD-120 skeleton file", entry: cad120_skeleton },
    Target { name: "cad120_labels", about: "CAD-120 labeling.txt and activityLabel.txt", entry: cad120_labels },
    Target { name: "cad120_segments", about: "a CAD-120 segment feature (SVM) file", entry: cad120_segments },
    Target { name: "safetensors_import", about: "PyTorch weights from a safetensors file", entry: safetensors_import },
    Target {
        name: "coop_blob",
        about: "predictor_core::planner::load_coop and fixed::load_coop_q16, then a plan on both paths",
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

/// The model loaders on arbitrary bytes, as they are and resealed ([`reseal_model_blob`]: the checksums rewritten
/// so that mutations reach the checks behind them): see `model_blob_as_is`.
pub fn model_blob(data: &[u8]) {
    model_blob_as_is(data);
    if let Some(sealed) = reseal_model_blob(data)
        && sealed != data
    {
        model_blob_as_is(&sealed);
    }
}

/// Little-endian u32 at `at` of `b` (0 past its end).
fn le32(b: &[u8], at: usize) -> u32 {
    b.get(at..at + 4).map_or(0, |w| u32::from_le_bytes([w[0], w[1], w[2], w[3]]))
}

/// `data` made consistent where a checksum or a length would stop a mutation before the checks behind it: when the
/// weights the header announces fit, the header's sections length becomes the rest of the data and every section
/// record whose frame lies in it gets the CRC of its frame and body (as far as the data holds the body); then the
/// header gets its own ([`header_crc`]). `None` for data shorter than a header.
pub fn reseal_model_blob(data: &[u8]) -> Option<Vec<u8>> {
    if data.len() < HEADER_LEN {
        return None;
    }
    let mut b = data.to_vec();
    let area = HEADER_LEN.saturating_add(le32(&b, 20) as usize);
    if area <= b.len() {
        let rest = u32::try_from(b.len() - area).unwrap_or(u32::MAX);
        b[24..28].copy_from_slice(&rest.to_le_bytes());
        // Records start at multiples of 4 from the area's start: 12 bytes of frame, the body, padding.
        let mut at = area;
        while at + 12 <= b.len() {
            let len = le32(&b, at + 4) as usize;
            let body_end = (at + 12).saturating_add(len).min(b.len());
            let crc = crc32(crc32(0, &b[at..at + 8]), &b[at + 12..body_end]);
            b[at + 8..at + 12].copy_from_slice(&crc.to_le_bytes());
            at = at.saturating_add(section_len(len));
        }
    }
    let crc = header_crc(&b);
    b[28..32].copy_from_slice(&crc.to_le_bytes());
    Some(b)
}

/// A copy of `data` that starts `misalign` bytes past a 4-byte boundary (a `Vec<u8>` is aligned for `u8` only), and
/// the copy's offset in the returned buffer.
fn copy_at(data: &[u8], misalign: usize) -> (Vec<u8>, usize) {
    let mut buf = vec![0u8; data.len() + 8];
    let off = (4 - buf.as_ptr().addr() % 4) % 4 + misalign % 4;
    buf[off..off + data.len()].copy_from_slice(data);
    (buf, off)
}

/// Every loader on `data`: `Blob::parse`, `read_header`, then by scalar kind the float loaders (`load`,
/// `load_in_place` on an aligned and on a misaligned copy) or the fixed-point one. The loaders and `read_header` check
/// the header and the weights, not the sections: they agree with the parser on every blob whose sections are sound,
/// and refuse what it refuses with its error unless that error is a section's, in which case they read the header
/// and weights as if the sections were not there. A blob that parses keeps what the parser promises
/// ([`blob_invariants`]); a model that loads is stepped over a few frames and asked for a prediction, whose
/// invariants are checked.
fn model_blob_as_is(data: &[u8]) {
    let parsed = Blob::parse(data);
    let header = read_header(data);
    match (&parsed, &header) {
        (Ok(b), Ok(h)) => assert_eq!(b.header(), h, "read_header and Blob::parse read other headers"),
        (Err(LoadError::Section { .. }), Ok(_)) => {}
        (Err(e), Err(h)) => assert_eq!(e, h, "read_header and Blob::parse refuse for other reasons"),
        (p, h) => panic!("read_header {h:?} against Blob::parse {p:?}"),
    }
    match parsed {
        Ok(b) => blob_invariants(data, &b),
        Err(LoadError::Section { .. }) => {}
        Err(e) => {
            // The header or the weights are refused: every loader refuses the blob with the parser's error.
            let (copy, off) = copy_at(data, 0);
            let mut buf = [0.0f32; 64];
            assert_eq!(load(data, &mut buf).err(), Some(e), "load and Blob::parse disagree");
            assert_eq!(load_in_place(&copy[off..off + data.len()]).err(), Some(e), "load_in_place and Blob::parse");
            assert_eq!(fixed::load(data).err(), Some(e), "fixed::load and Blob::parse disagree");
            return;
        }
    }
    let Ok(h) = header else { return };
    if h.scalar == ScalarKind::F32 {
        float_blob(data, h);
    } else {
        fixed_blob(data, h);
    }
}

/// What a successful `Blob::parse` promises: the lengths add up, the sections tile the area after the weights with
/// well-framed records (a known kind at most once), and the accessors return what the records hold, each known kind
/// within its rule (labels: exactly V distinct non-empty names; features: F columns, the hash of the names when
/// they are there; recipe and training: the body as text; temperature: within the temperature range).
fn blob_invariants(data: &[u8], b: &Blob<'_>) {
    let h = *b.header();
    let (f, v) = (usize::from(h.dims.features), usize::from(h.dims.vocab));
    assert_eq!(data.len(), HEADER_LEN + h.weights_len + h.sections_len, "the blob's length against its header");
    assert_eq!(b.weights(), &data[HEADER_LEN..HEADER_LEN + h.weights_len], "the weights are not the header's");
    assert_eq!(h.crc, header_crc(data), "a header whose checksum does not match parsed");
    let mut at = HEADER_LEN + h.weights_len;
    let mut known = Vec::new();
    for s in b.sections() {
        assert_eq!(s.offset, at, "the section records do not follow each other");
        assert!(s.kind != 0 && le32(data, at) == u32::from(s.kind), "a record's kind (reserved half zero)");
        assert_eq!(le32(data, at + 4) as usize, s.body.len(), "a record's length");
        assert_eq!(s.body, &data[at + 12..at + 12 + s.body.len()], "a record's body is not where its frame says");
        if let Some(k) = SectionKind::from_code(s.kind) {
            assert!(!known.contains(&k), "the known kind {} twice", k.name());
            known.push(k);
        }
        at += section_len(s.body.len());
    }
    assert_eq!(at, data.len(), "the sections do not cover the section area");
    for k in SectionKind::ALL {
        assert_eq!(b.section(k), b.sections().find(|s| s.kind == k.code()).map(|s| s.body), "section({k:?})");
    }
    let names_ok = |names: &[&str]| names.iter().all(|n| !n.is_empty());
    match b.labels() {
        Some(labels) => {
            assert_eq!(labels.len(), v, "the labels iterator's length is not V");
            let all: Vec<&str> = labels.clone().collect();
            assert_eq!(all.len(), v, "the labels iterator does not yield V names");
            assert!(names_ok(&all), "an empty label name");
            for (i, name) in all.iter().enumerate() {
                assert_eq!(labels.get(i), Some(*name), "labels.get({i})");
                assert_eq!(labels.id_of(name), Some(i), "label names are not distinct: {all:?}");
            }
            assert_eq!(labels.get(v), None);
        }
        None => assert!(b.section(SectionKind::Labels).is_none(), "a labels section without labels"),
    }
    match b.features() {
        Some(feat) => {
            assert_eq!(usize::from(feat.count), f, "the features' count is not F");
            match feat.names {
                Some(names) => {
                    assert_eq!(names.len(), f);
                    let all: Vec<&str> = names.collect();
                    assert_eq!(all.len(), f, "the features iterator does not yield F names");
                    assert!(names_ok(&all), "an empty feature name");
                    assert_eq!(feature_hash(all.iter().copied()), feat.hash, "the feature hash does not match");
                }
                None => assert_eq!(b.section(SectionKind::Features).map(<[u8]>::len), Some(12), "features body"),
            }
        }
        None => assert!(b.section(SectionKind::Features).is_none(), "a features section without features"),
    }
    assert_eq!(b.recipe().map(str::as_bytes), b.section(SectionKind::Recipe), "the recipe is not its section");
    assert_eq!(b.training().map(str::as_bytes), b.section(SectionKind::Training), "the training record");
    match b.temperature() {
        Some(t) => assert!(predictor_core::temperature::Temperature::new(t).is_some(), "temperature {t}"),
        None => assert!(b.section(SectionKind::Temperature).is_none(), "a temperature section without temperature"),
    }
}

/// A float blob (its header read): `load` into a buffer of the header's size and into one too small, `load_in_place` on an
/// aligned copy (the same result as `load`: the same error, or the same dimensions and weight bits) and on a
/// misaligned one (refused as such when `load` accepts), the fixed-point loader (refused by name); a model that loads
/// is stepped over a few frames and asked for a prediction, whose invariants are checked.
fn float_blob(data: &[u8], header: Header) {
    assert_eq!(fixed::load(data).err(), Some(LoadError::ScalarKindMismatch { found: ScalarKind::F32 }));
    let needed = header.dims.param_count();
    if needed > 0 {
        let mut small = vec![0.0f32; needed - 1];
        assert!(load(data, &mut small).is_err(), "load filled a buffer smaller than the model");
    }
    let mut params = vec![0.0f32; needed];
    let loaded = load(data, &mut params);
    let (copy, off) = copy_at(data, 0);
    let in_place = load_in_place(&copy[off..off + data.len()]);
    match (&loaded, &in_place) {
        (Ok(a), Ok(b)) => {
            assert_eq!(a.dims(), b.dims(), "load and load_in_place read other dimensions");
            let bits = |m: &predictor_core::Model<'_>| m.params().iter().map(|w| w.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(a), bits(b), "load and load_in_place read other weights");
            let (odd, off) = copy_at(data, 1);
            let misaligned = load_in_place(&odd[off..off + data.len()]);
            assert_eq!(misaligned.err(), Some(LoadError::Misaligned), "load_in_place took a misaligned blob");
        }
        (Err(a), Err(b)) => assert_eq!(a, b, "load and load_in_place refuse for other reasons"),
        _ => panic!("load ({:?}) and load_in_place ({:?}) disagree", loaded.err(), in_place.err()),
    }
    let Ok(model) = loaded else { return };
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

/// A fixed-point blob (parsed): the float loaders refuse it by name, `fixed::load` reads it where it lies (the same
/// result from an aligned copy), then frames at the i16 limits and a prediction (or intention steps), whose
/// invariants are checked in the fixed formats.
fn fixed_blob(data: &[u8], header: Header) {
    let dims = header.dims;
    let refused = Some(LoadError::ScalarKindMismatch { found: header.scalar });
    let mut buf = [0.0f32; 64];
    assert_eq!(load(data, &mut buf).err(), refused, "the float loader and a fixed-point blob");
    let (copy, off) = copy_at(data, 0);
    let aligned = &copy[off..off + data.len()];
    assert_eq!(load_in_place(aligned).err(), refused, "load_in_place and a fixed-point blob");
    let loaded = fixed::load(data);
    assert_eq!(loaded.as_ref().err(), fixed::load(aligned).as_ref().err(), "fixed::load depends on the address");
    let Ok(model) = loaded else { return };
    assert_eq!(*model.dims(), dims);
    let f = usize::from(dims.features);
    let frames: [Vec<i16>; 3] =
        [vec![0; f], vec![i16::MAX; f], (0..f).map(|i| if i % 2 == 0 { i16::MIN } else { 77 }).collect()];
    let one = 1i64 << predictor_core::fixed::P_FRAC;
    match dims.kind {
        ModelKind::Anticipation => {
            let Ok(mut ant) = fixed::QAnticipator::<'_, 3, 4, 4>::new(model).map(Box::new) else {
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
            let Ok(mut it) = fixed::QIntentionTracker::<'_, 3>::new(model).map(Box::new) else {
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
    use predictor_core::fixed::load_coop_q16;
    use predictor_core::host::COOP_HEADER_LEN;
    use predictor_core::planner::{Candidates, load_coop, read_coop_header};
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
        if let Ok(p) = predictor_core::plan(&qm, state, &beams, all) {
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
    cad120_annotations(&text);
}

/// The annotation-tree reader on `text` as an `activityLabel.txt`, as a `labeling.txt` and as both: its videos are
/// sorted and well-formed, and the cross-check of a data set built from them finds no difference but videos without
/// segments.
fn cad120_annotations(text: &str) {
    let file = |name: &str| vec![(Path::new(name).to_path_buf(), text.to_string())];
    for (activity, labeling) in [(true, false), (false, true), (true, true)] {
        let activity = if activity { file("activityLabel.txt") } else { Vec::new() };
        let labeling = if labeling { file("labeling.txt") } else { Vec::new() };
        if let Ok(ann) = data::cad120::annotations_from_texts(Path::new("."), &activity, &labeling) {
            cad120_annotations_hold(&ann);
        }
    }
}

/// What [`cad120_annotations`] checks of annotations that were read.
fn cad120_annotations_hold(ann: &data::cad120::Cad120Annotations) {
    assert!(ann.videos.windows(2).all(|w| w[0].id < w[1].id), "videos not sorted and unique");
    for v in &ann.videos {
        assert_eq!(v.segments.len(), v.affordances.len(), "affordances not one per segment");
        assert!(v.segments.iter().all(|s| 1 <= s.start && s.start <= s.end), "segment with a bad range");
        assert!(v.segments.windows(2).all(|w| w[0].start < w[1].start && w[0].end <= w[1].start), "segments overlap");
        assert!(v.segments.iter().all(|s| usize::from(s.label) < data::SUB_ACTIVITIES.len()), "bad label");
    }
    let ds = data::Dataset {
        name: "fuzz".into(),
        step: data::Step::Segment,
        feature_names: vec!["f".into()],
        label_names: data::SUB_ACTIVITIES.iter().map(|s| s.to_string()).collect(),
        sequences: ann
            .videos
            .iter()
            .filter(|v| !v.segments.is_empty())
            .map(|v| data::Sequence {
                id: v.id.clone(),
                group: v.subject.clone(),
                features: vec![0.0; v.segments.len()],
                labels: v.segments.iter().map(|s| s.label).collect(),
                observed: None,
            })
            .collect(),
    };
    let check = data::cad120::cross_check_segments(&ds, ann);
    assert_eq!(check.segments_matched, ann.num_segments(), "a data set of the annotations' own labels differs");
    assert!(
        check
            .differences
            .iter()
            .all(|d| d.differences == [data::cad120::SegmentDifference::AnnotationsOnly { segments: 0 }]),
        "{}",
        check.report()
    );
    let _ = (ann.to_string(), check.report());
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
