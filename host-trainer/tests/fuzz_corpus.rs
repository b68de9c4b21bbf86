//! Replays the fuzzing corpus on the stable toolchain: every file of `fuzz/corpus/<target>/` and
//! `fuzz/regressions/<target>/` goes through the same entry point the libFuzzer binary calls
//! (`host_trainer::fuzz::run`), and none may panic. Also checks that the targets, their binaries and their corpus
//! folders correspond one to one, so a new target cannot be forgotten here. And the hand-written `model_blob` seeds
//! are blobs of the current format (a seed the loader refuses at its version check seeds nothing behind it), some
//! carrying every kind of section.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure

use host_trainer::data::SUB_ACTIVITIES;
use host_trainer::fuzz::{TARGETS, run};
use predictor_core::format::{Blob, HEADER_LEN, SectionKind};
use predictor_core::host::encode_raw;
use predictor_core::host::{
    SectionRef, features_body_len, labels_body_len, section_len, write_features_body, write_labels_body,
};
use predictor_core::{ModelKind, ScalarKind, fixed, load};
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn fuzz_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fuzz")
}

fn names_in(dir: &Path, strip_rs: bool) -> BTreeSet<String> {
    let Ok(entries) = std::fs::read_dir(dir) else { return BTreeSet::new() };
    entries
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter_map(|n| if strip_rs { n.strip_suffix(".rs").map(String::from) } else { Some(n) })
        .collect()
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else { return Vec::new() };
    let mut v: Vec<PathBuf> = entries.map(|e| e.unwrap().path()).filter(|p| p.is_file()).collect();
    v.sort();
    v
}

#[test]
fn targets_binaries_and_corpora_correspond() {
    let targets: BTreeSet<String> = TARGETS.iter().map(|t| t.name.to_string()).collect();
    assert_eq!(targets.len(), TARGETS.len(), "two targets share a name");
    let template = std::fs::read_to_string(fuzz_dir().join("src/bin/model_blob.rs")).unwrap();
    assert_eq!(names_in(&fuzz_dir().join("src/bin"), true), targets, "fuzz/src/bin/*.rs against TARGETS");
    for t in &targets {
        // Every binary is the same file: the name alone selects the entry.
        let bin = std::fs::read_to_string(fuzz_dir().join(format!("src/bin/{t}.rs"))).unwrap();
        assert_eq!(bin, template, "fuzz/src/bin/{t}.rs differs from the others");
    }
    assert_eq!(names_in(&fuzz_dir().join("corpus"), false), targets, "fuzz/corpus/* against TARGETS");
    for t in &targets {
        assert!(!files(&fuzz_dir().join("corpus").join(t)).is_empty(), "fuzz/corpus/{t} is empty");
    }
    let regressions = names_in(&fuzz_dir().join("regressions"), false);
    assert!(regressions.is_subset(&targets), "fuzz/regressions/* names a target that does not exist");
    assert!(!run("no such target", b""));
}

#[test]
fn every_corpus_and_regression_file_replays_without_a_panic() {
    let mut replayed = 0;
    for t in TARGETS {
        for kind in ["corpus", "regressions"] {
            for path in files(&fuzz_dir().join(kind).join(t.name)) {
                let data = std::fs::read(&path).unwrap();
                let outcome = std::panic::catch_unwind(|| (t.entry)(&data));
                assert!(outcome.is_ok(), "{} panics on {}", t.name, path.display());
                replayed += 1;
            }
        }
    }
    println!("replayed {replayed} inputs");
    assert!(replayed >= TARGETS.len());
}

/// Whether a corpus file was written by hand (named for what it is) rather than kept by libFuzzer (named by the
/// SHA-1 of its content).
fn is_seed(path: &Path) -> bool {
    let name = path.file_name().unwrap().to_string_lossy();
    name.len() != 40 || !name.bytes().all(|b| b.is_ascii_hexdigit())
}

/// Which sections a derived seed adds to its base.
#[derive(Clone, Copy)]
enum Added {
    /// Every known kind (features with their names, a temperature) and a user section with a padded body.
    All,
    /// What `firmware-sim`'s synthetic blobs carry: labels, the features' count and hash without names, a user
    /// section.
    Hashed,
}

/// The seeds derived from the plain ones: (name, base, sections added).
fn derived_seeds() -> Vec<(String, &'static str, Added)> {
    let bases = [
        "anticipation-window",
        "anticipation-window-int8",
        "anticipation-window-int16",
        "anticipation-streaming-last",
        "anticipation-streaming-last-int8",
        "anticipation-streaming-last-int16",
        "intention",
        "intention-int8",
        "intention-int16",
    ];
    let mut out: Vec<_> = bases.iter().map(|&b| (format!("{b}-sections"), b, Added::All)).collect();
    out.push(("anticipation-window-hashed-features".into(), "anticipation-window", Added::Hashed));
    out
}

/// `base` (a blob of any scalar kind, without sections) with the sections of `added`, its weights unchanged.
fn with_sections(base: &[u8], added: Added) -> Vec<u8> {
    let blob = Blob::parse(base).unwrap();
    let h = *blob.header();
    let d = h.dims;
    assert_eq!(h.sections_len, 0, "a base seed has no sections");
    let mut labels: Vec<String> =
        (0..usize::from(d.vocab)).map(|i| SUB_ACTIVITIES[i % SUB_ACTIVITIES.len()].to_string()).collect();
    if d.kind == ModelKind::Anticipation && d.has_end {
        *labels.last_mut().unwrap() = "END".into();
    }
    let columns: Vec<String> =
        (0..d.features).map(|i| format!("joint{}_{}", i / 3, ["x", "y", "z"][usize::from(i % 3)])).collect();
    let with_names = matches!(added, Added::All);
    let mut lb = vec![0u8; labels_body_len(&labels)];
    write_labels_body(&labels, &mut lb).unwrap();
    let mut fb = vec![0u8; features_body_len(&columns, with_names)];
    write_features_body(&columns, with_names, &mut fb).unwrap();
    let temperature = 0.75f32.to_le_bytes();
    let mut sections = vec![SectionRef::new(SectionKind::Labels, &lb), SectionRef::new(SectionKind::Features, &fb)];
    match added {
        Added::All => sections.extend([
            SectionRef::new(
                SectionKind::Recipe,
                br#"{"source":"fuzz-seed","rate_hz":30.0,"select_prefixes":["joint"],"label_onehot":false}"#,
            ),
            SectionRef::new(
                SectionKind::Training,
                br#"{"config":{"seed":1},"data":{"fingerprint":"0123456789abcdef"}}"#,
            ),
            SectionRef::new(SectionKind::Temperature, &temperature),
            SectionRef { kind: 0x8000, body: b"abc" },
        ]),
        Added::Hashed => sections.push(SectionRef { kind: 0x8000, body: b"firmware-sim" }),
    }
    let area: usize = sections.iter().map(|s| section_len(s.body.len())).sum();
    let mut out = vec![0u8; HEADER_LEN + h.weights_len + area];
    let n = encode_raw(&d, h.scalar, blob.weights(), &sections, &mut out).unwrap();
    assert_eq!(n, out.len());
    out
}

/// Every hand-written `model_blob` seed (and the regression whose value is that it loads) parses and loads in the
/// current format; the seeds with sections are their bases with the sections above (`FUZZ_WRITE_SEEDS=1` writes
/// them again, after a format change has rewritten the bases).
#[test]
fn model_blob_seeds_are_blobs_of_the_current_format() {
    let dir = fuzz_dir().join("corpus/model_blob");
    let write = std::env::var_os("FUZZ_WRITE_SEEDS").is_some();
    for (name, base, added) in derived_seeds() {
        let want = with_sections(&std::fs::read(dir.join(base)).unwrap(), added);
        if write {
            std::fs::write(dir.join(&name), &want).unwrap();
        }
        let have = std::fs::read(dir.join(&name)).unwrap_or_default();
        assert!(have == want, "fuzz/corpus/model_blob/{name} is not {base} with its sections (FUZZ_WRITE_SEEDS=1)");
    }
    let regression = fuzz_dir().join("regressions/model_blob/beam-mass-above-one");
    let mut checked = 0;
    for path in files(&dir).into_iter().filter(|p| is_seed(p)).chain([regression]) {
        let data = std::fs::read(&path).unwrap();
        let blob = Blob::parse(&data).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        if blob.header().scalar == ScalarKind::F32 {
            let mut params = vec![0.0f32; blob.header().dims.param_count()];
            load(&data, &mut params).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        } else {
            fixed::load(&data).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        }
        checked += 1;
    }
    assert!(checked >= 2 * derived_seeds().len(), "only {checked} seeds");
}
