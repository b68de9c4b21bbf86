//! Host versus controller: run the same streams on the host and on each emulated target and compare every output
//! bit for bit. [`check_streams`] is the hook for any model: give it blobs and frames (synthetic today, trained by
//! `host-trainer` later) and it builds the firmware with them, runs it and reports the first differing value.

use crate::stream::{Stream, StreamError, encode_suite_with};
use crate::target::{Target, TargetError, generated_dir, run_host};
use crate::trace::{self, Costs, Mismatch};
use std::fmt;
use std::path::{Path, PathBuf};

/// What to do when QEMU is missing.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum QemuPolicy {
    /// Every emulator is there: run.
    Run,
    /// Missing and `CI` is not `true`: skip, with this message.
    Skip(String),
    /// Missing and `CI=true`: fail, with this message.
    Fail(String),
}

/// Whether the cross-target comparison can run here ([`QemuPolicy`]).
pub fn qemu_policy(targets: &[Target]) -> QemuPolicy {
    let missing: Vec<&str> = targets.iter().filter(|t| !t.qemu_available()).map(|t| t.qemu()).collect();
    if missing.is_empty() {
        return QemuPolicy::Run;
    }
    let msg = format!(
        "{} not installed: cross-target comparison not run (install with `bash firmware-sim/ci.sh --install`)",
        missing.join(" and ")
    );
    if std::env::var("CI").is_ok_and(|v| v == "true" || v == "1") {
        QemuPolicy::Fail(format!("CI=true and {msg}"))
    } else {
        QemuPolicy::Skip(format!("SKIPPED: {msg}"))
    }
}

/// Why a comparison failed.
#[derive(Debug)]
pub enum CrossError {
    /// The streams are not valid input.
    Stream(StreamError),
    /// The host run did not complete (status).
    Host(u8),
    /// A firmware did not build or run.
    Target(Target, TargetError),
    /// A value differs.
    Mismatch {
        /// On which target.
        target: Target,
        /// The first difference.
        mismatch: Box<Mismatch>,
        /// The name of the scenario it is in.
        scenario_name: String,
    },
    /// I/O on the generated files.
    Io(PathBuf, std::io::Error),
}

impl fmt::Display for CrossError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CrossError::Stream(e) => write!(f, "{e}"),
            CrossError::Host(s) => write!(f, "host run ended with status {s}"),
            CrossError::Target(t, e) => write!(f, "{}: {e}", t.name()),
            CrossError::Mismatch { target, mismatch, scenario_name } => {
                write!(f, "{} differs from the host in \"{scenario_name}\": {mismatch}", target.name())
            }
            CrossError::Io(p, e) => write!(f, "{}: {e}", p.display()),
        }
    }
}

impl std::error::Error for CrossError {}

/// A suite on disk with its host trace.
#[derive(Clone, Debug)]
pub struct Prepared {
    /// The suite file.
    pub suite_path: PathBuf,
    /// The streams, in suite order.
    pub names: Vec<String>,
    /// The host's trace.
    pub host_trace: String,
}

/// What one target produced.
#[derive(Clone, Debug)]
pub struct TargetRun {
    /// The target.
    pub target: Target,
    /// Its image.
    pub elf: PathBuf,
    /// Its trace.
    pub trace: String,
    /// The costs in the trace.
    pub costs: Costs,
}

/// Writes `bytes` unless the file already holds exactly them (so the firmware is not rebuilt for nothing).
pub fn write_if_changed(path: &Path, bytes: &[u8]) -> Result<(), CrossError> {
    if std::fs::read(path).is_ok_and(|old| old == bytes) {
        return Ok(());
    }
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(|e| CrossError::Io(dir.into(), e))?;
    }
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).map_err(|e| CrossError::Io(tmp.clone(), e))?;
    std::fs::rename(&tmp, path).map_err(|e| CrossError::Io(path.into(), e))
}

/// Encodes the streams into `generated/<name>.bin` and runs them on the host.
pub fn prepare(name: &str, streams: &[Stream]) -> Result<Prepared, CrossError> {
    prepare_with(name, streams, 0)
}

/// [`prepare`] with suite flags ([`fw_common::input::SUITE_FLAG_KERNELS`]).
pub fn prepare_with(name: &str, streams: &[Stream], flags: u32) -> Result<Prepared, CrossError> {
    let suite = encode_suite_with(streams, flags).map_err(CrossError::Stream)?;
    let suite_path = generated_dir().join(format!("{name}.bin"));
    write_if_changed(&suite_path, &suite)?;
    let (host_trace, status) = run_host(&suite);
    if status != fw_common::suite::STATUS_OK {
        return Err(CrossError::Host(status));
    }
    let _ = std::fs::write(suite_path.with_extension("host.trace"), &host_trace);
    Ok(Prepared { suite_path, names: streams.iter().map(|s| s.name.clone()).collect(), host_trace })
}

/// Builds and runs a prepared suite on `target`; keeps its trace next to the suite.
pub fn run_target(p: &Prepared, target: Target) -> Result<TargetRun, CrossError> {
    let elf = target.build(&p.suite_path).map_err(|e| CrossError::Target(target, e))?;
    let trace = target.run(&elf, 300).map_err(|e| CrossError::Target(target, e))?;
    let _ = std::fs::write(p.suite_path.with_extension(format!("{}.trace", target.name())), &trace);
    let costs = trace::costs(&trace);
    Ok(TargetRun { target, elf, trace, costs })
}

/// Compares a target's trace with the host's.
pub fn compare(p: &Prepared, run: &TargetRun) -> Result<usize, CrossError> {
    trace::compare(&p.host_trace, &run.trace).map_err(|mismatch| CrossError::Mismatch {
        target: run.target,
        scenario_name: mismatch
            .scenario
            .and_then(|i| p.names.get(i).cloned())
            .unwrap_or_else(|| "(outside any scenario)".into()),
        mismatch: Box::new(mismatch),
    })
}

/// The hook: runs `streams` on the host and on each target and compares every recorded value. Returns each
/// target's run (with its costs); the first difference is an error naming scenario, tick, field and both values.
pub fn check_streams(name: &str, streams: &[Stream], targets: &[Target]) -> Result<Vec<TargetRun>, CrossError> {
    let p = prepare(name, streams)?;
    let mut runs = Vec::new();
    for &t in targets {
        let run = run_target(&p, t)?;
        compare(&p, &run)?;
        runs.push(run);
    }
    Ok(runs)
}
