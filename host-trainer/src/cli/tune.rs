//! `anticipate tune`: the nested search of the training settings ([`crate::tune`]) on the command line.

use super::{DataArgs, Reporting, TrainArgs, check};
use crate::error::AppError;
use crate::tune::{Candidate, Grid, Plan, TuneReport, nested};
use clap::Args;
use predictor_core::ModelKind;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// The options of `tune`.
#[derive(Args, Debug)]
pub struct TuneArgs {
    /// Data source.
    #[command(flatten)]
    pub data: DataArgs,
    /// The settings that are not searched (the searched ones are replaced by the grid's values).
    #[command(flatten)]
    pub train: TrainArgs,
    /// Outer folds (by subject when the data names subjects).
    #[arg(long, default_value_t = 4)]
    pub outer: usize,
    /// Inner folds, within each outer training fold.
    #[arg(long, default_value_t = 3)]
    pub inner: usize,
    /// Training seeds per inner fold; a configuration's inner score is the mean over the folds and the seeds (one
    /// seed's score moves with the initialisation as much as with the configuration).
    #[arg(long, default_value_t = 3)]
    pub inner_seeds: usize,
    /// Beam width K of the evaluation.
    #[arg(long, default_value_t = 11)]
    pub beams: usize,
    /// Trainings run at once; the result does not depend on it.
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
    /// A JSON grid (`{"lr": [0.001, 0.003], "hidden": [10, 20], ...}`: lr, hidden, embed, batch, dropout, l2,
    /// patience; a setting left out keeps the default grid's values).
    #[arg(long, value_name = "FILE")]
    pub grid: Option<PathBuf>,
    /// Write the whole report as JSON here; its `selected` configuration is what `--config` reads.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Print the report as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// Reads a grid file (bounded; errors name it).
fn read_grid(path: &Path) -> Result<Grid, AppError> {
    let bytes = crate::data::read_bounded(path, 1 << 20, "no grid needs to be this large")?;
    let grid: Grid = serde_json::from_slice(&bytes)
        .map_err(|e| AppError::Input(format!("{}: not a grid: {e}", crate::data::shown_path(path).display())))?;
    Ok(grid)
}

/// Checks every value of a grid as the flags it stands for are checked.
fn check_grid(grid: &Grid) -> Result<(), AppError> {
    let named = |key: &str, r: Result<(), AppError>| {
        r.map_err(|e| match e {
            AppError::Usage(m) => AppError::Usage(format!("grid `{key}`: {m}")),
            other => other,
        })
    };
    named("lr", check::each("lr", &grid.lr, check::positive))?;
    named(
        "hidden",
        check::each("hidden", &grid.hidden, |f, v| {
            check::count(f, v, 1, predictor_core::capacity::MAX_HIDDEN, "the controller's MAX_HIDDEN")
        }),
    )?;
    named(
        "embed",
        check::each("embed", &grid.embed, |f, v| {
            check::count(f, v, 1, predictor_core::capacity::MAX_EMBED, "the controller's MAX_EMBED")
        }),
    )?;
    named("batch", check::each("batch", &grid.batch, |f, v| check::at_least(f, v, 1)))?;
    named("dropout", check::each("dropout", &grid.dropout, check::fraction))?;
    named("l2", check::each("l2", &grid.l2, check::non_negative))?;
    named("patience", check::each("patience", &grid.patience, |_, v| Ok(v)))?;
    Ok(())
}

/// Runs `tune`: every option, the grid and the data checked before the first training.
pub fn run(a: &TuneArgs, report: &Reporting) -> Result<(), AppError> {
    let base = a.train.controller_config()?;
    check::at_least("outer", a.outer, 2)?;
    check::at_least("inner", a.inner, 2)?;
    check::count("inner-seeds", a.inner_seeds, 1, 100, "")?;
    check::beams("beams", a.beams)?;
    check::at_least("threads", a.threads, 1)?;
    let data = a.train.preset_data(&a.data)?;
    let grid = match (&a.grid, a.train.preset) {
        (Some(p), _) => read_grid(p)?,
        // A preset fixes the architecture: the search is over the training settings only.
        (None, Some(super::train_args::PresetArg::Paper)) => Grid {
            lr: vec![1e-3, 3e-3, 1e-2],
            hidden: vec![base.hidden],
            embed: vec![base.embed],
            batch: vec![16, 32],
            dropout: vec![0.0, 0.2],
            l2: vec![0.0],
            patience: vec![20],
        },
        (None, None) => Grid::default(),
    };
    // A preset fixes the architecture: a grid file searches the training settings only.
    let grid = if a.train.preset.is_some() {
        Grid { hidden: vec![base.hidden], embed: vec![base.embed], ..grid }
    } else {
        grid
    };
    check_grid(&grid)?;
    if let Some(p) = &a.out {
        let mut inputs = data.input_paths();
        if let Some(g) = &a.grid {
            inputs.push(("grid", g.as_path()));
        }
        check::output_file("out", p, &inputs)?;
    }
    let ds = data.load()?;
    crate::meta::check_trainable(&ds, ModelKind::Anticipation, &data.source_name())?;
    check::training_data(&ds, &base, ModelKind::Anticipation, Some(a.outer), &data.source_name())?.warn(base.window);
    let progress = report.progress("tune");
    let plan = Plan { outer: a.outer, inner: a.inner, inner_seeds: a.inner_seeds, beams: a.beams, threads: a.threads };
    let r: TuneReport = nested(&ds, &base, &grid, &plan, &progress)?;
    drop(progress);
    if let Some(p) = &a.out {
        let bytes = serde_json::to_vec_pretty(&r).map_err(|e| AppError::Internal(format!("tune report: {e}")))?;
        crate::data::write_atomic(p, &bytes)?;
    }
    if a.train.preset.is_some() {
        eprintln!(
            "note: --preset paper feeds the ground-truth labels and segmentation of the observed segments, which a \
             robot has neither of"
        );
    }
    if a.json {
        super::print_json(&r);
    } else {
        print!("{}", r.table());
        if let Some(p) = &a.out {
            println!("wrote {} (train with --config {})", p.display(), p.display());
        }
    }
    Ok(())
}

/// A `--config` file: a tune report (its `selected` configuration) or one configuration.
#[derive(Deserialize)]
#[serde(untagged)]
enum ConfigFile {
    Report { selected: Candidate },
    One(Candidate),
}

/// Reads the configuration of a `--config` file, checked as the flags it replaces.
pub(crate) fn read_config(path: &Path) -> Result<Candidate, AppError> {
    let shown = crate::data::shown_path(path).display().to_string();
    let bytes = crate::data::read_bounded(path, 64 << 20, "a tune report is far smaller")?;
    let c = match serde_json::from_slice::<ConfigFile>(&bytes) {
        Ok(ConfigFile::Report { selected }) => selected,
        Ok(ConfigFile::One(c)) => c,
        Err(e) => {
            return Err(AppError::Input(format!(
                "{shown}: not a configuration (a tune report or {{lr, hidden, embed, batch, dropout, l2, patience}}): {e}"
            )));
        }
    };
    let grid = Grid {
        lr: vec![c.lr],
        hidden: vec![c.hidden],
        embed: vec![c.embed],
        batch: vec![c.batch],
        dropout: vec![c.dropout],
        l2: vec![c.l2],
        patience: vec![c.patience],
    };
    check_grid(&grid).map_err(|e| match e {
        AppError::Usage(m) => AppError::Input(format!("{shown}: {m}")),
        other => other,
    })?;
    Ok(c)
}
