//! What the tests of the `anticipate` binary share: running it, scratch folders, and the check of a clean error.
//! Each test binary uses a part of it.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_anticipate"))
}

/// Runs the binary quietly with `args`.
pub fn run(args: &[&str]) -> Output {
    bin().arg("--quiet").args(args).output().expect("the binary runs")
}

/// An empty scratch folder for the test `name` of the suite `suite`, unique to this process.
pub fn scratch(suite: &str, name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("anticipate-{suite}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The run's standard error.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The standard output of a run that must have succeeded.
pub fn stdout(o: &Output) -> String {
    assert!(o.status.success(), "exit {:?}: {}", o.status.code(), stderr(o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A path as a command-line argument.
pub fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// The cooperative-assembly example's cooperation file.
pub fn example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/coop-assembly.json")
}

/// Exit status 1 (bad input), one line on stderr that names the place (each of `must_contain` in it), no panic.
#[track_caller]
pub fn assert_clean_error(o: &Output, must_contain: &[&str]) {
    assert_error_status(o, 1, must_contain);
}

/// Exit status 2 (a command-line error), one line on stderr naming the flag (each of `must_contain` in it), no panic.
#[track_caller]
pub fn assert_usage_error(o: &Output, must_contain: &[&str]) {
    assert_error_status(o, 2, must_contain);
}

/// Exit status `code`, one line on stderr with each of `must_contain` in it, no panic.
#[track_caller]
pub fn assert_error_status(o: &Output, code: i32, must_contain: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(code), "stderr: {e}");
    assert!(!e.contains("panicked"), "{e}");
    assert_eq!(e.trim_end().lines().count(), 1, "{e}");
    for m in must_contain {
        assert!(e.contains(m), "`{m}` not in: {e}");
    }
}
