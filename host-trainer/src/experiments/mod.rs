//! The paper's experiments as reproducible computations: each returns an [`Experiment`] (tables, charts, and how it
//! was made), which [`write_outputs`] turns into CSV, JSON, SVG and PNG files and [`report`] into one HTML page.
//!
//! * [`intention_over_time`]: per-frame distribution over the actions for one trial and accuracy against observed
//!   time over the test folds (the paper's "action probability temporal evolution").
//! * [`feature_importance`]: the wrapper method: the intention model trained on each feature-group subset, accuracy
//!   against time for each, and the anticipation lead of one subset over another (the paper's "gaze and pose
//!   accuracy"); on the ACTICIPATE-like data, against the lead planted by the generator.
//! * [`prediction_length`]: per-step F1 against the training prediction length N.
//! * [`beam_mass`]: total probability of the K beams against K and the horizon N.
//! * [`context_size`]: validation loss against training iteration for several context sizes H.
//! * [`decoding`]: greedy, beam and exhaustive decoding side by side.
//!
//! Every run is deterministic: the folds, the training seeds (`seed + fold`, as [`crate::crossval`]) and the data
//! seeds fix every number; threads only run independent trainings at once and each result goes to its own slot.

mod anticipation;
mod intention;
mod real;
pub mod report;

pub use anticipation::{
    BeamMassParams, ContextSizeParams, DecodingParams, MAX_DECODING_HORIZON, PredictionLengthParams, beam_mass,
    context_size, decoding, prediction_length,
};
pub use intention::{
    DecisionStats, FeatureImportanceParams, INTENTION_BATCH, INTENTION_EPOCHS, INTENTION_LR, INTENTION_PATIENCE,
    IntentionBudget, IntentionOverTimeParams, decision_frame, feature_importance, intention_over_time,
};
pub use real::{PAPER_TABLE_I, Prepared, RealCad120Params, RealSetting, prepare, real_cad120, real_settings};

use crate::data::{self, Dataset};
use crate::error::AppError;
use crate::plot::{self, Chart};
use crate::progress::Progress;
use crate::train::{EpochStats, TrainConfig};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// One table cell: a number, a text, or nothing (a value that is undefined, e.g. a mean over no trial).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Cell {
    /// A number (written in full precision in CSV and JSON).
    Num(f64),
    /// A label.
    Text(String),
    /// No value (empty in CSV, `null` in JSON).
    Empty,
}

impl From<f64> for Cell {
    fn from(v: f64) -> Self {
        if v.is_finite() { Cell::Num(v) } else { Cell::Empty }
    }
}

impl From<usize> for Cell {
    fn from(v: usize) -> Self {
        Cell::Num(v as f64)
    }
}

impl From<&str> for Cell {
    fn from(v: &str) -> Self {
        Cell::Text(v.to_string())
    }
}

impl From<String> for Cell {
    fn from(v: String) -> Self {
        Cell::Text(v)
    }
}

impl From<Option<f64>> for Cell {
    fn from(v: Option<f64>) -> Self {
        v.map_or(Cell::Empty, Cell::from)
    }
}

impl Cell {
    /// The number, if the cell holds one.
    pub fn num(&self) -> Option<f64> {
        match self {
            Cell::Num(v) => Some(*v),
            _ => None,
        }
    }

    /// Full-precision text for CSV: the shortest decimal that reads back to the same f64.
    fn csv(&self) -> String {
        match self {
            Cell::Num(v) => format!("{v}"),
            Cell::Text(t) if t.contains([',', '"', '\n']) => format!("\"{}\"", t.replace('"', "\"\"")),
            Cell::Text(t) => t.clone(),
            Cell::Empty => String::new(),
        }
    }

    /// Text for the printed table: integers as such, other numbers to 3 decimals (a value that rounds to zero without
    /// a sign).
    pub fn display(&self) -> String {
        match self {
            Cell::Num(v) if v.fract() == 0.0 && v.abs() < 1e12 => format!("{}", *v as i64),
            Cell::Num(v) => crate::eval::fixed(*v, 3, false),
            Cell::Text(t) => t.clone(),
            Cell::Empty => "-".to_string(),
        }
    }
}

/// A table of results: named columns, rows of cells.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Table {
    /// File stem of its CSV (`<name>.csv`).
    pub name: String,
    /// Heading.
    pub title: String,
    /// Column names, with units.
    pub columns: Vec<String>,
    /// The rows, each as long as `columns`.
    pub rows: Vec<Vec<Cell>>,
}

impl Table {
    /// An empty table.
    pub fn new(name: &str, title: &str, columns: &[&str]) -> Self {
        Table {
            name: name.to_string(),
            title: title.to_string(),
            columns: columns.iter().map(|c| c.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    /// Appends a row.
    pub fn push(&mut self, row: Vec<Cell>) {
        self.rows.push(row);
    }

    /// The table as CSV: a header of the column names, then one line per row.
    pub fn to_csv(&self) -> String {
        let mut s = self.columns.iter().map(|c| Cell::Text(c.clone()).csv()).collect::<Vec<_>>().join(",");
        s.push('\n');
        for r in &self.rows {
            s += &r.iter().map(Cell::csv).collect::<Vec<_>>().join(",");
            s.push('\n');
        }
        s
    }

    /// The table as aligned text; with `max_rows`, evenly spaced rows (always the first and last) stand for a long
    /// table, and a note says so.
    pub fn to_text(&self, max_rows: Option<usize>) -> String {
        let picked = self.shown_rows(max_rows);
        let cells: Vec<Vec<String>> =
            picked.iter().map(|&i| self.rows[i].iter().map(Cell::display).collect()).collect();
        let widths: Vec<usize> = (0..self.columns.len())
            .map(|j| {
                cells.iter().map(|r| r.get(j).map_or(0, |c| c.chars().count())).fold(self.columns[j].len(), usize::max)
            })
            .collect();
        let mut s = format!("{}\n", self.title);
        let line =
            |vals: &[String]| vals.iter().zip(&widths).map(|(v, &w)| format!("{v:>w$}")).collect::<Vec<_>>().join("  ");
        s += &line(&self.columns);
        s.push('\n');
        for r in &cells {
            s += &line(r);
            s.push('\n');
        }
        if picked.len() < self.rows.len() {
            let _ = writeln!(s, "({} of {} rows shown; the CSV has all)", picked.len(), self.rows.len());
        }
        s
    }

    /// Indices of the rows a shortened display keeps.
    pub fn shown_rows(&self, max_rows: Option<usize>) -> Vec<usize> {
        let n = self.rows.len();
        match max_rows {
            Some(m) if m >= 2 && n > m => {
                let mut v: Vec<usize> = (0..m).map(|k| k * (n - 1) / (m - 1)).collect();
                v.dedup();
                v
            }
            _ => (0..n).collect(),
        }
    }

    /// The numbers of column `name` (None for a missing column; non-numbers are skipped).
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let j = self.columns.iter().position(|c| c == name)?;
        Some(self.rows.iter().filter_map(|r| r.get(j).and_then(Cell::num)).collect())
    }
}

/// A named parameter of a run, for the record of how it was made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Param {
    /// Name.
    pub name: String,
    /// Value as text.
    pub value: String,
}

/// The outcome of one experiment.
#[derive(Clone, Debug, Serialize)]
pub struct Experiment {
    /// Identifier and output folder name (`intention-over-time`, ...).
    pub id: String,
    /// Heading.
    pub title: String,
    /// Which result of the paper it reproduces.
    pub paper: String,
    /// How it was made, in prose.
    pub method: String,
    /// The data it ran on.
    pub data: String,
    /// The parameters (seeds, folds, training knobs).
    pub parameters: Vec<Param>,
    /// The headline numbers, one sentence each.
    pub findings: Vec<String>,
    /// Result tables.
    pub tables: Vec<Table>,
    /// Charts (drawn into SVG and PNG; not part of the JSON).
    #[serde(skip)]
    pub charts: Vec<Chart>,
}

impl Experiment {
    /// The table called `name`.
    pub fn table(&self, name: &str) -> Option<&Table> {
        self.tables.iter().find(|t| t.name == name)
    }

    /// The printed form: title, findings and every table (long tables shortened).
    pub fn to_text(&self) -> String {
        let mut s = format!("== {} ==\n{}\n", self.title, self.data);
        for t in &self.tables {
            s.push('\n');
            s += &t.to_text(Some(25));
        }
        if !self.findings.is_empty() {
            s.push('\n');
            for f in &self.findings {
                let _ = writeln!(s, "* {f}");
            }
        }
        s
    }
}

/// What the experiments share: the training configuration, folds and thread count.
#[derive(Clone, Debug)]
pub struct Setup {
    /// Training knobs (an experiment overrides the one it varies: N, H).
    pub train: TrainConfig,
    /// Cross-validation folds (by subject when the data names them).
    pub folds: usize,
    /// Trainings run at once; the results do not depend on it.
    pub threads: usize,
    /// Where the trainings report their epochs (`None`: nowhere).
    pub progress: Option<Arc<Progress>>,
}

impl Default for Setup {
    fn default() -> Self {
        Setup { train: TrainConfig::default(), folds: 4, threads: 2, progress: None }
    }
}

impl Setup {
    /// Reports one epoch of the training `name` (run with `cfg`) to the progress tracker, if there is one.
    pub(crate) fn epoch(&self, name: &str, cfg: &TrainConfig, s: &EpochStats) {
        if let Some(p) = &self.progress {
            p.epoch(name, cfg, s);
        }
    }

    /// The parameters every experiment records.
    fn params(&self) -> Vec<Param> {
        let t = &self.train;
        vec![
            param("folds", self.folds),
            param("training seed", format!("{} (+ fold index)", t.seed)),
            param("embedding E", t.embed),
            param("hidden H", t.hidden),
            param("activation", format!("{:?}", t.activation)),
            param("dropout", t.dropout),
            param("window W", t.window),
            param("horizon N", t.horizon),
            param("batch", t.batch),
            param("learning rate", t.lr),
            param("max epochs", t.max_epochs),
            param("early-stopping patience", t.patience),
            param("validation fraction", t.val_fraction),
        ]
    }
}

/// A parameter record.
pub fn param(name: &str, value: impl ToString) -> Param {
    Param { name: name.to_string(), value: value.to_string() }
}

/// A one-line description of a data set (its feature groups named when there are at most 6).
pub fn describe(ds: &Dataset) -> String {
    let groups = ds.feature_groups();
    let groups =
        if groups.len() <= 6 { format!("groups {}", groups.join(" ")) } else { format!("{} groups", groups.len()) };
    format!(
        "{}: {} sequences, {} {}, {} features ({groups}), {} labels",
        ds.name,
        ds.sequences.len(),
        ds.num_frames(),
        ds.step,
        ds.num_features(),
        ds.label_names.len()
    )
}

/// Maps `f` over `jobs` on up to `threads` threads; results in job order, independent of scheduling.
pub(crate) fn par_map<J: Sync, R: Send>(jobs: &[J], threads: usize, f: &(dyn Fn(&J) -> R + Sync)) -> Vec<R> {
    let threads = threads.clamp(1, jobs.len().max(1));
    let mut slots: Vec<Option<R>> = (0..jobs.len()).map(|_| None).collect();
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|t| {
                scope.spawn(move || (t..jobs.len()).step_by(threads).map(|i| (i, f(&jobs[i]))).collect::<Vec<_>>())
            })
            .collect();
        for h in handles {
            // A worker that panicked leaves its slots empty; the caller reports them.
            if let Ok(done) = h.join() {
                for (i, r) in done {
                    slots[i] = Some(r);
                }
            }
        }
    });
    slots.into_iter().flatten().collect()
}

/// [`par_map`] over fallible jobs: the first error in job order, or every result.
pub(crate) fn par_try<J: Sync, R: Send>(
    jobs: &[J],
    threads: usize,
    f: &(dyn Fn(&J) -> Result<R, AppError> + Sync),
) -> Result<Vec<R>, AppError> {
    let out = par_map(jobs, threads, f);
    if out.len() != jobs.len() {
        return Err(AppError::Internal("a worker thread failed".into()));
    }
    out.into_iter().collect()
}

/// Mean and sample standard deviation, as [`crate::eval::mean_std`].
pub(crate) fn mean_std(xs: &[f64]) -> (f64, f64) {
    crate::eval::mean_std(xs)
}

/// Writes an experiment into `dir/<id>/`: each table as `<table>.csv`, the whole experiment (without charts) as
/// `<id>.json`, each chart as `<chart>.svg` and `<chart>.png`. Every file is written atomically. Returns the paths.
pub fn write_outputs(exp: &Experiment, dir: &Path) -> Result<Vec<PathBuf>, AppError> {
    let out = dir.join(&exp.id);
    std::fs::create_dir_all(&out).map_err(|error| AppError::Io { path: out.clone(), error })?;
    let mut written = Vec::new();
    let mut put = |name: String, bytes: &[u8]| -> Result<(), AppError> {
        let p = out.join(name);
        data::write_atomic(&p, bytes)?;
        written.push(p);
        Ok(())
    };
    for t in &exp.tables {
        put(format!("{}.csv", t.name), t.to_csv().as_bytes())?;
    }
    let json = serde_json::to_vec_pretty(exp).map_err(|e| AppError::Internal(format!("{}: JSON: {e}", exp.id)))?;
    put(format!("{}.json", exp.id), &json)?;
    for c in &exp.charts {
        written.extend(plot::save(c, &out)?);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_writes_full_precision_and_quotes_text() {
        let mut t = Table::new("t", "T", &["a", "b, c"]);
        t.push(vec![Cell::from(0.1 + 0.2), Cell::from("x,\"y\"")]);
        t.push(vec![Cell::from(f64::NAN), Cell::from(3usize)]);
        assert_eq!(t.to_csv(), "a,\"b, c\"\n0.30000000000000004,\"x,\"\"y\"\"\"\n,3\n");
        assert_eq!(t.column("a"), Some(vec![0.30000000000000004]));
        let json = serde_json::to_string(&t.rows).unwrap();
        assert_eq!(json, "[[0.30000000000000004,\"x,\\\"y\\\"\"],[null,3.0]]");
    }

    #[test]
    fn text_shows_evenly_spaced_rows_of_long_tables() {
        let mut t = Table::new("t", "T", &["i"]);
        for i in 0..10 {
            t.push(vec![Cell::from(i as f64 / 4.0)]);
        }
        assert_eq!(t.shown_rows(Some(4)), vec![0, 3, 6, 9]);
        let s = t.to_text(Some(4));
        assert!(s.contains("0.750") && s.contains("2.250") && s.contains("(4 of 10 rows shown"), "{s}");
        assert_eq!(t.shown_rows(None).len(), 10);
    }

    #[test]
    fn par_map_keeps_job_order() {
        let jobs: Vec<u64> = (0..7).collect();
        assert_eq!(par_map(&jobs, 3, &|j| j * j), vec![0, 1, 4, 9, 16, 25, 36]);
    }
}
