//! Replays the fuzzing corpus on the stable toolchain: every file of `fuzz/corpus/<target>/` and
//! `fuzz/regressions/<target>/` goes through the same entry point the libFuzzer binary calls
//! (`host_trainer::fuzz::run`), and none may panic. Also checks that the targets, their binaries and their corpus
//! folders correspond one to one, so a new target cannot be forgotten here.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure

use host_trainer::fuzz::{TARGETS, run};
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
