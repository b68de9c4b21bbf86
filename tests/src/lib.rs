//! Cross-crate and cross-target consistency tests live in `tests/`; this library holds what several of them use.
//!
//! Data the repository does not carry (such as the real CAD-120 release) lives in the folder `shared/` beside the
//! repository root. CI has it, read-only; a fresh clone does not. A test that needs it asks [`shared`] for its file
//! and returns early when it gets `None`:
//!
//! ```no_run
//! let Some(csv) = consistency_tests::shared("real CAD-120 segments", "data/cad120-real/segments.csv") else {
//!     return;
//! };
//! # let _ = csv;
//! ```
#![deny(missing_docs)]

use std::io::Write;
use std::path::{Path, PathBuf};

/// The repository root: the parent folder of this crate's manifest directory (`tests/`).
pub fn repo_root() -> PathBuf {
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    manifest.parent().map_or_else(|| manifest.join(".."), Path::to_path_buf)
}

/// The folder `shared/` beside the repository root (`<repo root>/../shared`), whether or not it exists.
pub fn shared_root() -> PathBuf {
    let root = repo_root();
    root.parent().map_or_else(|| root.join(".."), Path::to_path_buf).join("shared")
}

/// True when the environment variable `CI` is `true` (in any letter case), as CI services and `.ci/run` set it.
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v.eq_ignore_ascii_case("true"))
}

/// The path of `rel` (a relative path such as `data/cad120-real/segments.csv`) inside [`shared_root`], when it exists.
///
/// When it is absent:
/// * in CI ([`in_ci`]) this panics with a message naming the missing path, since CI has the shared folder and its
///   absence there is a failure, not a reason to skip;
/// * otherwise it prints `SKIPPED: <context>: <path> is absent` to stderr (past the test harness's capture, so it
///   shows in a plain `cargo test`) and returns `None`, and the calling test returns early (and passes). `context`
///   names the test or check, for the reader of the output.
///
/// # Panics
/// In CI when the path is absent, and always when `rel` is absolute (it would not be inside the shared folder).
pub fn shared(context: &str, rel: &str) -> Option<PathBuf> {
    assert!(Path::new(rel).is_relative(), "{context}: `{rel}` must be relative to the shared folder");
    // Straight to the process's stderr rather than through `eprintln!`, which the test harness captures and hides
    // for a passing test: a skip must show in the output of a plain `cargo test`.
    resolve(shared_root().join(rel), context, in_ci(), &mut std::io::stderr())
}

/// [`shared`]'s decision for a resolved `path`, with the CI flag given and the skip notice written to `out`.
fn resolve(path: PathBuf, context: &str, ci: bool, out: &mut dyn Write) -> Option<PathBuf> {
    if path.exists() {
        Some(path)
    } else if ci {
        panic!("{context}: {} is absent, and CI (CI=true) must have the shared folder", path.display());
    } else {
        let _ = writeln!(out, "SKIPPED: {context}: {} is absent", path.display());
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shared_folder_is_beside_the_repository_root() {
        assert!(repo_root().join("Cargo.toml").is_file());
        assert!(repo_root().join("tests/src/lib.rs").is_file());
        assert_eq!(shared_root().parent(), repo_root().parent());
        assert_eq!(shared_root().file_name(), Some("shared".as_ref()));
    }

    #[test]
    fn a_present_path_is_returned() {
        let here = repo_root().join("Cargo.toml");
        let mut out = Vec::new();
        assert_eq!(resolve(here.clone(), "present", false, &mut out), Some(here.clone()));
        assert_eq!(resolve(here.clone(), "present", true, &mut out), Some(here));
        assert!(out.is_empty());
    }

    #[test]
    fn an_absent_path_is_skipped_outside_ci() {
        let (path, mut out) = (repo_root().join("no such file"), Vec::new());
        assert_eq!(resolve(path.clone(), "absent", false, &mut out), None);
        assert_eq!(String::from_utf8(out).unwrap(), format!("SKIPPED: absent: {} is absent\n", path.display()));
    }

    #[test]
    #[should_panic(expected = "no such file is absent")]
    fn an_absent_path_fails_in_ci() {
        resolve(repo_root().join("no such file"), "absent in CI", true, &mut Vec::new());
    }

    #[test]
    #[should_panic(expected = "must be relative")]
    fn an_absolute_path_is_refused() {
        shared("absolute", "/etc");
    }
}
