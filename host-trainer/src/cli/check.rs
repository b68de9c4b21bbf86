//! What every command checks before it starts working: each option against its range, the core's capacities, the
//! data's shape against the training plan, and every output path. A command calls these first, so a bad request is
//! refused in one line naming the flag, before any epoch, progress line or output file.
//!
//! Option errors are [`AppError::Usage`] (exit status 2); problems of the data or model files themselves keep their
//! own error kinds (exit status 1).

use crate::data::Dataset;
use crate::error::AppError;
use crate::eval::{HOST_BEAMS, HOST_HORIZON};
use crate::train::{TrainConfig, split_validation, window_count};
use predictor_core::ModelKind;
use predictor_core::capacity::{MAX_EMBED, MAX_FEATURES, MAX_HIDDEN, MAX_VOCAB, MAX_WINDOW};
use std::fmt::Display;
use std::path::{Path, PathBuf};

/// An option error: `--flag VALUE: why`.
pub(crate) fn bad_flag(flag: &str, value: impl Display, why: impl Display) -> AppError {
    AppError::Usage(format!("--{flag} {value}: {why}"))
}

/// An integer option in `lo..=hi`; `why` says where the upper bound comes from.
pub(crate) fn count(flag: &str, value: usize, lo: usize, hi: usize, why: &str) -> Result<usize, AppError> {
    if (lo..=hi).contains(&value) {
        Ok(value)
    } else if why.is_empty() {
        Err(bad_flag(flag, value, format!("must be in {lo}..={hi}")))
    } else {
        Err(bad_flag(flag, value, format!("must be in {lo}..={hi} ({why})")))
    }
}

/// An integer option of at least `lo` (no upper bound but the machine's).
pub(crate) fn at_least(flag: &str, value: usize, lo: usize) -> Result<usize, AppError> {
    if value >= lo { Ok(value) } else { Err(bad_flag(flag, value, format!("must be at least {lo}"))) }
}

/// A real option in the half-open unit interval `[0, 1)` (a probability or fraction that must leave something).
pub(crate) fn fraction(flag: &str, value: f32) -> Result<f32, AppError> {
    if (0.0..1.0).contains(&value) { Ok(value) } else { Err(bad_flag(flag, value, "must be in [0, 1)")) }
}

/// A finite real option above zero.
pub(crate) fn positive(flag: &str, value: f32) -> Result<f32, AppError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(bad_flag(flag, value, "must be a finite number above 0"))
    }
}

/// A finite real option of at least zero.
pub(crate) fn non_negative(flag: &str, value: f32) -> Result<f32, AppError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(bad_flag(flag, value, "must be a finite number of at least 0"))
    }
}

/// A beam width the host's predictor holds.
pub(crate) fn beams(flag: &str, k: usize) -> Result<usize, AppError> {
    count(flag, k, 1, HOST_BEAMS, "the host predictor's beam capacity")
}

/// A decoding horizon the host's predictor holds.
pub(crate) fn horizon(flag: &str, n: usize) -> Result<usize, AppError> {
    count(flag, n, 1, HOST_HORIZON, "the host predictor's horizon capacity")
}

/// Every value of a list option through `check`; an empty list is refused.
pub(crate) fn each<T: Copy>(
    flag: &str,
    values: &[T],
    check: impl Fn(&str, T) -> Result<T, AppError>,
) -> Result<(), AppError> {
    if values.is_empty() {
        return Err(AppError::Usage(format!("--{flag}: give at least one value")));
    }
    values.iter().try_for_each(|&v| check(flag, v).map(drop))
}

/// True when `a` and `b` name the same file (the same path, or the same device and inode on Unix).
pub(crate) fn same_file(a: &Path, b: &Path) -> bool {
    if a == b {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    matches!((std::fs::canonicalize(a), std::fs::canonicalize(b)), (Ok(x), Ok(y)) if x == y)
}

/// The folder a file path is written into (`.` for a bare file name).
fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Whether this process can create a file in `dir`: by creating and removing one, the only test that sees
/// permissions, read-only mounts and ACLs alike.
fn writable(dir: &Path) -> Result<(), std::io::Error> {
    let probe = dir.join(format!(".anticipate-probe-{}", std::process::id()));
    std::fs::OpenOptions::new().write(true).create_new(true).open(&probe)?;
    std::fs::remove_file(&probe)
}

/// An output file: `-` (standard output), or a path whose folder exists and is writable, that is not a folder and
/// not one of the command's `inputs` (`(flag, path)`), which a failed run would otherwise destroy.
pub(crate) fn output_file(flag: &str, path: &Path, inputs: &[(&str, &Path)]) -> Result<(), AppError> {
    if path == Path::new("-") {
        return Ok(());
    }
    let shown = path.display();
    if path.is_dir() {
        return Err(bad_flag(flag, shown, "is a folder; name the file to write"));
    }
    // A device or pipe (`/dev/null`, `/dev/stdout`, a FIFO) is written as it is, not replaced: it must open for
    // writing, its folder need not be writable.
    if path.exists() && !path.is_file() {
        return std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map(drop)
            .map_err(|e| bad_flag(flag, shown, format!("cannot be written: {e}")));
    }
    for (input, p) in inputs {
        if same_file(path, p) {
            return Err(bad_flag(flag, shown, format!("is the --{input} file itself: write to another path")));
        }
    }
    let dir = folder_of(path);
    if !dir.is_dir() {
        return Err(bad_flag(flag, shown, format!("the folder {} does not exist", dir.display())));
    }
    writable(&dir).map_err(|e| bad_flag(flag, shown, format!("cannot write into the folder {}: {e}", dir.display())))
}

/// An output folder: one that exists and is writable, or one that can be created (its nearest existing ancestor is
/// a writable folder). Nothing is created here.
pub(crate) fn output_folder(flag: &str, path: &Path) -> Result<(), AppError> {
    let shown = path.display();
    let mut probe = path.to_path_buf();
    loop {
        if probe.as_os_str().is_empty() {
            probe = PathBuf::from(".");
        }
        if probe.exists() {
            if !probe.is_dir() {
                let why = if probe == path {
                    "is a file, not a folder".to_string()
                } else {
                    format!("{} is a file, not a folder", probe.display())
                };
                return Err(bad_flag(flag, shown, why));
            }
            return writable(&probe)
                .map_err(|e| bad_flag(flag, shown, format!("cannot write into {}: {e}", probe.display())));
        }
        match probe.parent() {
            Some(p) => probe = p.to_path_buf(),
            None => return Err(bad_flag(flag, shown, "no folder of it exists")),
        }
    }
}

/// The training options checked against the core's capacities for a model the controller runs: E, H and W within
/// the core's, and a horizon the host's predictor can evaluate.
pub(crate) fn controller_config(cfg: &TrainConfig) -> Result<(), AppError> {
    count("embed", cfg.embed, 1, MAX_EMBED, "the controller's MAX_EMBED")?;
    count("hidden", cfg.hidden, 1, MAX_HIDDEN, "the controller's MAX_HIDDEN")?;
    count("window", cfg.window, 1, MAX_WINDOW, "the controller's MAX_WINDOW")?;
    horizon("horizon", cfg.horizon)?;
    Ok(())
}

/// What the data-shape check found that is worth a warning: the sequences too short to give any window.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub(crate) struct DataNotes {
    /// Ids of the sequences of at most W frames (an anticipation window needs W observed frames and one to come).
    pub short: Vec<String>,
}

impl DataNotes {
    /// Prints the warning on standard error (nothing when there is nothing to say).
    pub fn warn(&self, window: usize) {
        if !self.short.is_empty() {
            eprintln!(
                "warning: {} sequences have at most {window} steps (--window {window}) and give no window: {}",
                self.short.len(),
                crate::meta::ellipsis(&self.short, 8)
            );
        }
    }
}

/// The data `ds` (named `source` in messages) against a training plan, before any training: its columns and labels
/// within the controller's capacities, at least one example for every training set, and, for cross-validation
/// (`folds`), a fold count the data can be split into. Returns the notes worth a warning.
pub(crate) fn training_data(
    ds: &Dataset,
    cfg: &TrainConfig,
    kind: ModelKind,
    folds: Option<usize>,
    source: &str,
) -> Result<DataNotes, AppError> {
    let f = ds.num_features();
    if f > MAX_FEATURES {
        return Err(AppError::Usage(format!(
            "{source} has {f} feature columns; the controller reads at most {MAX_FEATURES} (MAX_FEATURES): keep fewer \
             with --features PREFIX,... (groups: {})",
            crate::meta::ellipsis(&ds.feature_groups(), 12)
        )));
    }
    let labels = ds.label_names.len();
    let (v, what) = match kind {
        ModelKind::Anticipation => (labels + 1, format!("{labels} labels and END")),
        ModelKind::Intention => (labels, format!("{labels} labels")),
    };
    if v > MAX_VOCAB {
        return Err(AppError::Usage(format!(
            "{source} has {what}, a vocabulary of {v}; the controller holds at most {MAX_VOCAB} (MAX_VOCAB)"
        )));
    }
    let mut notes = DataNotes::default();
    let all: Vec<usize> = (0..ds.sequences.len()).collect();
    // The windows a training set gives once the trainer has held out its validation split (drawn with the run's
    // seed, as the trainer draws it): a split that takes the only long sequences leaves nothing to train on.
    let trained_part = |seqs: &[usize], seed: u64| -> Vec<usize> { split_validation(seqs, cfg.val_fraction, seed).0 };
    let examples = |seqs: &[usize]| -> usize {
        match kind {
            ModelKind::Anticipation => seqs.iter().map(|&s| window_count(ds.sequences[s].len(), cfg.window)).sum(),
            ModelKind::Intention => seqs.iter().filter(|&&s| !ds.sequences[s].is_empty()).count(),
        }
    };
    if kind == ModelKind::Anticipation {
        notes.short = crate::train::windowless_sequences(ds, cfg.window);
    }
    let no_example = |set: &str| -> AppError {
        match kind {
            ModelKind::Anticipation => bad_flag(
                "window",
                cfg.window,
                format!(
                    "{set} gives no training window: every sequence there (after the validation split) has at most \
                     {} frames (the longest of {source} has {})",
                    cfg.window,
                    ds.sequences.iter().map(|s| s.len()).max().unwrap_or(0)
                ),
            ),
            ModelKind::Intention => AppError::Usage(format!("{set} has no non-empty sequence")),
        }
    };
    let val_needs_two = |set: &str, n: usize| -> Result<(), AppError> {
        if cfg.val_fraction > 0.0 && n < 2 {
            return Err(bad_flag(
                "val-fraction",
                cfg.val_fraction,
                format!("{set} has {n} sequence(s); a validation split needs at least 2 (or --val-fraction 0)"),
            ));
        }
        Ok(())
    };
    match folds {
        None => {
            val_needs_two(source, all.len())?;
            if examples(&trained_part(&all, cfg.seed)) == 0 {
                return Err(no_example(source));
            }
        }
        Some(k) => {
            let groups = ds.groups();
            let by_group = !ds.sequences.is_empty() && ds.sequences.iter().all(|s| s.group.is_some());
            let (units, unit) = if by_group { (groups.len(), "groups") } else { (ds.sequences.len(), "sequences") };
            if k < 2 {
                return Err(bad_flag("folds", k, "must be at least 2 (one fold to test, the others to train)"));
            }
            if k > units {
                let named = if by_group { format!(": {}", crate::meta::ellipsis(&groups, 8)) } else { String::new() };
                return Err(bad_flag("folds", k, format!("{source} has only {units} {unit}{named}")));
            }
            let split = ds.folds(k, cfg.seed)?;
            for (i, test) in split.iter().enumerate() {
                let train: Vec<usize> = all.iter().copied().filter(|s| !test.contains(s)).collect();
                let set = format!("the training set of fold {i}");
                val_needs_two(&set, train.len())?;
                // Each fold trains with the seed `seed + fold` (as cross-validation and the experiments do).
                if examples(&trained_part(&train, cfg.seed.wrapping_add(i as u64))) == 0 {
                    return Err(no_example(&set));
                }
                if kind == ModelKind::Anticipation && examples(test) == 0 {
                    return Err(bad_flag(
                        "window",
                        cfg.window,
                        format!("the test set of fold {i} gives no window to evaluate"),
                    ));
                }
            }
        }
    }
    Ok(notes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::{Dataset, Sequence};

    fn data(lens: &[(usize, Option<&str>)]) -> Dataset {
        Dataset {
            name: "t".into(),
            step: crate::data::Step::frames(5.0),
            feature_names: vec!["a".into()],
            label_names: vec!["x".into(), "y".into()],
            sequences: lens
                .iter()
                .enumerate()
                .map(|(i, &(n, g))| Sequence {
                    id: format!("s{i}"),
                    group: g.map(Into::into),
                    features: vec![0.0; n],
                    labels: vec![0; n],
                    observed: None,
                })
                .collect(),
        }
    }

    fn message(r: Result<impl std::fmt::Debug, AppError>) -> String {
        match r {
            Err(AppError::Usage(m)) => m,
            other => panic!("expected a usage error, got {other:?}"),
        }
    }

    #[test]
    fn ranges_name_the_flag_and_the_range() {
        assert_eq!(message(count("beams", 0, 1, 32, "cap")), "--beams 0: must be in 1..=32 (cap)");
        assert_eq!(message(fraction("dropout", 1.0)), "--dropout 1: must be in [0, 1)");
        assert_eq!(message(positive("lr", f32::NAN)), "--lr NaN: must be a finite number above 0");
        assert_eq!(message(non_negative("clip", -1.0)), "--clip -1: must be a finite number of at least 0");
        assert_eq!(
            message(horizon("horizon", 17)),
            "--horizon 17: must be in 1..=16 (the host predictor's horizon capacity)"
        );
        assert!(each("horizons", &[1usize, 4], horizon).is_ok());
        assert_eq!(message(each::<usize>("horizons", &[], horizon)), "--horizons: give at least one value");
        assert_eq!(beams("beams", 32).ok(), Some(32));
        assert_eq!(at_least("epochs", 1, 1).ok(), Some(1));
        assert!(message(at_least("epochs", 0, 1)).starts_with("--epochs 0:"));
    }

    #[test]
    fn capacities_of_the_controller() {
        let ok = TrainConfig::default();
        assert!(controller_config(&ok).is_ok());
        let m = message(controller_config(&TrainConfig { hidden: 64, ..ok.clone() }));
        assert_eq!(m, "--hidden 64: must be in 1..=32 (the controller's MAX_HIDDEN)");
        let m = message(controller_config(&TrainConfig { window: 65, ..ok.clone() }));
        assert!(m.starts_with("--window 65: must be in 1..=64"), "{m}");
    }

    #[test]
    fn folds_and_windows_are_checked_against_the_data() {
        let cfg = TrainConfig { window: 3, ..TrainConfig::default() };
        let ds = data(&[(5, Some("a")), (2, Some("a")), (6, Some("b")), (4, Some("b")), (9, Some("c"))]);
        let notes = training_data(&ds, &cfg, ModelKind::Anticipation, Some(3), "d.csv").unwrap();
        assert_eq!(notes.short, vec!["s1".to_string()]);
        let m = message(training_data(&ds, &cfg, ModelKind::Anticipation, Some(1), "d.csv"));
        assert!(m.starts_with("--folds 1: must be at least 2"), "{m}");
        let m = message(training_data(&ds, &cfg, ModelKind::Anticipation, Some(4), "d.csv"));
        assert_eq!(m, "--folds 4: d.csv has only 3 groups: a, b, c");
        let wide = TrainConfig { window: 9, ..cfg.clone() };
        let m = message(training_data(&ds, &wide, ModelKind::Anticipation, None, "d.csv"));
        assert!(m.starts_with("--window 9: d.csv gives no training window"), "{m}");
        // Only one sequence gives a window: the folds testing on the others have nothing to evaluate...
        let eight = TrainConfig { window: 8, ..cfg.clone() };
        let m = message(training_data(&ds, &eight, ModelKind::Anticipation, Some(3), "d.csv"));
        assert_eq!(m, "--window 8: the test set of fold 0 gives no window to evaluate");
        // ... and the fold testing on it trains on nothing.
        let lone = data(&[(9, Some("a")), (2, Some("b")), (2, Some("c"))]);
        let m = message(training_data(&lone, &eight, ModelKind::Anticipation, Some(3), "d.csv"));
        assert!(m.starts_with("--window 8: the training set of fold 0 gives no training window"), "{m}");
        // One sequence cannot be split for validation.
        let one = data(&[(5, None)]);
        let m = message(training_data(&one, &cfg, ModelKind::Anticipation, None, "d.csv"));
        assert!(m.starts_with("--val-fraction 0.15: d.csv has 1 sequence(s)"), "{m}");
        assert!(
            training_data(&one, &TrainConfig { val_fraction: 0.0, ..cfg }, ModelKind::Anticipation, None, "d").is_ok()
        );
    }

    #[test]
    fn outputs_are_checked_before_the_work() {
        let dir = std::env::temp_dir().join(format!("check-outputs-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let input = dir.join("in.csv");
        std::fs::write(&input, "x").unwrap();
        assert!(output_file("out", &dir.join("m.model"), &[("data", &input)]).is_ok());
        assert!(output_file("out", Path::new("-"), &[]).is_ok());
        let m = message(output_file("out", &input, &[("data", &input)]));
        assert!(m.ends_with("is the --data file itself: write to another path"), "{m}");
        let m = message(output_file("out", &dir.join("no/such/m.model"), &[]));
        assert!(m.contains("does not exist"), "{m}");
        let m = message(output_file("out", &dir, &[]));
        assert!(m.ends_with("is a folder; name the file to write"), "{m}");
        assert!(output_folder("out", &dir.join("new/deeper")).is_ok());
        let m = message(output_folder("out", &input.join("sub")));
        assert!(m.contains("is a file, not a folder"), "{m}");
        // The probe leaves nothing behind.
        let left: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(left.len(), 1, "{left:?}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
