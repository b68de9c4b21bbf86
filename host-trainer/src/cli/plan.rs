//! The planning commands: `plan` (one plan after a frame), `plan-beams` (beam estimate against the exact
//! expectation) and `coop` (cooperation file to controller blob).

use super::DataArgs;
use super::check;
use crate::data::write_atomic;
use crate::error::AppError;
use crate::eval::fixed;
use crate::export::OwnedModel;
use crate::planning::{
    BeamErrorConfig, CoopSpec, PlanRequest, beam_error_table, human_vocabulary, plan_at, read_coop_limited,
};
use clap::Args;
use predictor_core::capacity::MAX_PLAN_HORIZON;
use std::path::{Path, PathBuf};

/// `plan`: the beams after one frame, every candidate robot sequence's expected reward, the chosen plan.
#[derive(Args, Debug)]
pub struct PlanArgs {
    /// The anticipation model blob.
    #[arg(long)]
    pub model: PathBuf,
    /// The cooperation model (JSON; README "Cooperation-model file").
    #[arg(long)]
    pub coop: PathBuf,
    /// Data source.
    #[command(flatten)]
    pub data: DataArgs,
    /// Sequence id (default: the first).
    #[arg(long)]
    pub sequence: Option<String>,
    /// The last observed frame, 0-based (default: the middle of the sequence).
    #[arg(long)]
    pub frame: Option<usize>,
    /// Beam width K.
    #[arg(long, default_value_t = 11)]
    pub beams: usize,
    /// Prediction horizon N.
    #[arg(long, default_value_t = 8)]
    pub horizon: usize,
    /// Plan horizon H (robot actions per candidate; at most N).
    #[arg(long, default_value_t = 3)]
    pub plan_horizon: usize,
    /// Start state by name (default: the file's initial state).
    #[arg(long)]
    pub state: Option<String>,
    /// Candidate robot sequences instead of all: `wait,fetch,hold;hold,hold,wait` (H actions each).
    #[arg(long)]
    pub candidates: Option<String>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `plan-beams`: the beam estimate of every candidate's expected reward against the exact expectation over all
/// V^N human sequences, for K = 1..=max.
#[derive(Args, Debug)]
pub struct PlanBeamsArgs {
    /// The anticipation model blob.
    #[arg(long)]
    pub model: PathBuf,
    /// The cooperation model (JSON).
    #[arg(long)]
    pub coop: PathBuf,
    /// Data source.
    #[command(flatten)]
    pub data: DataArgs,
    /// Horizon N of the futures and the plans (V^N sequences are enumerated).
    #[arg(long, default_value_t = 3)]
    pub horizon: usize,
    /// Largest beam width (default: the vocabulary size V).
    #[arg(long)]
    pub max_beams: Option<usize>,
    /// Windows of the data, evenly spaced.
    #[arg(long, default_value_t = 40)]
    pub windows: usize,
    /// Start state by name (default: the file's initial state).
    #[arg(long)]
    pub state: Option<String>,
    /// Also write the table as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Also write the table as JSON.
    #[arg(long)]
    pub json_out: Option<PathBuf>,
    /// Also draw the error and the regret against K into this folder (`beam-estimate.svg` and `.png`).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print JSON instead of the table.
    #[arg(long)]
    pub json: bool,
}

/// `coop`: validates a cooperation file and writes the controller blob.
#[derive(Args, Debug)]
pub struct CoopArgs {
    /// The cooperation model (JSON).
    #[arg(long)]
    pub coop: PathBuf,
    /// Data source: without --model its labels are the human actions (then END); with --model, a named source is
    /// only checked against the model.
    #[command(flatten)]
    pub data: DataArgs,
    /// An anticipation model blob: its label names (from the blob, END last when it has one) are the human actions.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Output blob (`-`: standard output).
    #[arg(long)]
    pub out: PathBuf,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

fn load_model(path: &Path) -> Result<OwnedModel, AppError> {
    let owned = OwnedModel::read(path)?;
    if owned.dims.kind != predictor_core::ModelKind::Anticipation {
        return Err(AppError::Input(format!("{}: planning needs an anticipation model", path.display())));
    }
    Ok(owned)
}

/// The human actions of a model by name, from its blob: its labels in id order, then END when it has one. A plan is
/// over the model's actions whatever order the data lists its labels in.
fn model_vocabulary(owned: &OwnedModel, path: &Path) -> Result<Vec<String>, AppError> {
    let labels = owned.meta.real_labels(&owned.dims).ok_or_else(|| {
        AppError::Input(format!(
            "{} carries no label names, so a cooperation file cannot name its human actions: add them with \
             `anticipate upgrade {} NEW --labels a,b,...` (in id order)",
            path.display(),
            path.display()
        ))
    })?;
    Ok(human_vocabulary(labels, owned.dims.has_end))
}

fn coop_for(path: &Path, owned: &OwnedModel, model: &Path, data: &DataArgs) -> Result<CoopSpec, AppError> {
    Ok(read_coop_limited(path, &model_vocabulary(owned, model)?, data.max_input_bytes()?)?)
}

fn state_of(coop: &CoopSpec, name: Option<&str>) -> Result<u8, AppError> {
    match name {
        None => Ok(coop.initial),
        Some(n) => coop.state_id(n).ok_or_else(|| {
            AppError::Usage(format!("--state: unknown state `{n}` (known: {})", coop.states.join(", ")))
        }),
    }
}

fn print_json<T: serde::Serialize>(v: &T) -> Result<(), AppError> {
    let s = serde_json::to_string_pretty(v).map_err(|e| AppError::Internal(format!("cannot serialise: {e}")))?;
    println!("{s}");
    Ok(())
}

/// Parses `--candidates`: sequences separated by `;`, actions by `,`, each by robot action name.
fn parse_candidates(text: &str, coop: &CoopSpec, horizon: usize) -> Result<Vec<u8>, AppError> {
    let mut out = Vec::new();
    for (i, seq) in text.split(';').enumerate() {
        let names: Vec<&str> = seq.split(',').map(str::trim).collect();
        if names.len() != horizon {
            return Err(AppError::Usage(format!(
                "--candidates: sequence {} has {} actions, the plan horizon is {horizon}",
                i + 1,
                names.len()
            )));
        }
        for n in names {
            out.push(coop.robot_id(n).ok_or_else(|| {
                AppError::Usage(format!("--candidates: unknown robot action `{n}` (known: {})", coop.robot.join(", ")))
            })?);
        }
    }
    Ok(out)
}

/// Runs `plan`.
pub fn plan(a: &PlanArgs) -> Result<(), AppError> {
    check::beams("beams", a.beams)?;
    check::horizon("horizon", a.horizon)?;
    check::count(
        "plan-horizon",
        a.plan_horizon,
        1,
        a.horizon.min(MAX_PLAN_HORIZON),
        "at most --horizon and the controller's MAX_PLAN_HORIZON",
    )?;
    let owned = load_model(&a.model)?;
    let ds = a.data.load_for_model(&owned.meta, &owned.dims, &a.model)?;
    let model = owned.model().map_err(|error| AppError::Model { path: a.model.clone(), error })?;
    let coop = coop_for(&a.coop, &owned, &a.model, &a.data)?;
    let sequence = match &a.sequence {
        Some(id) => ds
            .sequences
            .iter()
            .position(|s| &s.id == id)
            .ok_or_else(|| check::bad_flag("sequence", id, format!("no such sequence in {}", ds.name)))?,
        None => 0,
    };
    let len = ds.sequences.get(sequence).map_or(0, |s| s.len());
    if len == 0 {
        return Err(AppError::Input("the data set is empty".into()));
    }
    let candidates = a.candidates.as_deref().map(|c| parse_candidates(c, &coop, a.plan_horizon)).transpose()?;
    let req = PlanRequest {
        sequence,
        frame: a.frame.unwrap_or(len / 2),
        beams: a.beams,
        horizon: a.horizon,
        plan_horizon: a.plan_horizon,
        state: state_of(&coop, a.state.as_deref())?,
        candidates,
    };
    let r = plan_at(&model, &ds, &coop, &req)?;
    if a.json {
        return print_json(&r);
    }
    println!("sequence {} after frame {} (observed: {}), state {}:", r.sequence, r.frame, r.observed, r.state);
    println!("  truth            {}", r.truth.join(" "));
    for (i, b) in r.beams.iter().enumerate() {
        println!("  beam {:>2}  p={:.4}  {}", i + 1, b.prob, b.actions.join(" "));
    }
    println!("  mass of the {} beams: {:.4}", r.beams.len(), r.mass);
    println!("expected reward of each robot sequence ({} candidates):", r.candidates.len());
    for (i, c) in r.candidates.iter().enumerate() {
        let mark = if i == r.candidate { "  <- plan" } else { "" };
        println!("  {:>9}  {}{mark}", fixed(f64::from(c.value), 4, false), c.actions.join(" "));
    }
    println!(
        "plan: {} (expected reward {}); the robot does now: {}",
        r.plan.join(" "),
        fixed(f64::from(r.value), 4, false),
        r.first_action
    );
    Ok(())
}

/// Runs `plan-beams`.
pub fn plan_beams(a: &PlanBeamsArgs) -> Result<(), AppError> {
    check::count("horizon", a.horizon, 1, MAX_PLAN_HORIZON, "the controller's MAX_PLAN_HORIZON")?;
    if let Some(k) = a.max_beams {
        check::beams("max-beams", k)?;
    }
    check::at_least("windows", a.windows, 1)?;
    let to_stdout = [&a.csv, &a.json_out].into_iter().flatten().filter(|p| super::is_stdout(p)).count();
    if to_stdout + usize::from(a.json) > 1 {
        return Err(AppError::Usage(
            "--csv -, --json-out - and --json each write standard output: choose one of them".into(),
        ));
    }
    let mut inputs = a.data.input_paths();
    inputs.extend([("model", a.model.as_path()), ("coop", a.coop.as_path())]);
    if let Some(p) = &a.csv {
        check::output_file("csv", p, &inputs)?;
    }
    if let Some(p) = &a.json_out {
        check::output_file("json-out", p, &inputs)?;
    }
    if let Some(p) = &a.plot {
        check::output_folder("plot", p)?;
    }
    let owned = load_model(&a.model)?;
    let ds = a.data.load_for_model(&owned.meta, &owned.dims, &a.model)?;
    let model = owned.model().map_err(|error| AppError::Model { path: a.model.clone(), error })?;
    let coop = coop_for(&a.coop, &owned, &a.model, &a.data)?;
    let cfg = BeamErrorConfig {
        horizon: a.horizon,
        max_beams: a.max_beams.unwrap_or(usize::from(owned.dims.vocab)),
        windows: a.windows,
        state: state_of(&coop, a.state.as_deref())?,
    };
    let table = beam_error_table(&model, &ds, &coop, &cfg)?;
    if let Some(p) = &a.csv {
        write_atomic(p, table.to_csv().as_bytes())?;
    }
    if let Some(p) = &a.json_out {
        let bytes =
            serde_json::to_vec_pretty(&table).map_err(|e| AppError::Internal(format!("cannot serialise: {e}")))?;
        write_atomic(p, &bytes)?;
    }
    if let Some(dir) = &a.plot {
        crate::plot::save(&beam_estimate_chart(&table), dir)?;
    }
    if a.json {
        return print_json(&table);
    }
    // A table written to standard output (`--csv -`, `--json-out -`) keeps it to itself.
    if [&a.csv, &a.json_out].into_iter().flatten().any(|p| super::is_stdout(p)) {
        eprint!("{}", table.to_text());
    } else {
        print!("{}", table.to_text());
    }
    Ok(())
}

/// Runs `coop`.
pub fn coop(a: &CoopArgs) -> Result<(), AppError> {
    let mut inputs = a.data.input_paths();
    inputs.push(("coop", a.coop.as_path()));
    if let Some(m) = &a.model {
        inputs.push(("model", m.as_path()));
    }
    check::output_file("out", &a.out, &inputs)?;
    let human = match &a.model {
        Some(p) => {
            let owned = load_model(p)?;
            a.data.label_list()?;
            if !a.data.names_no_source() {
                // A named data source must be one the model reads (its labels by name, its columns).
                a.data.load_for_model(&owned.meta, &owned.dims, p)?;
            }
            model_vocabulary(&owned, p)?
        }
        // No model: the data's labels, then END (as trained anticipation models have).
        None => human_vocabulary(&a.data.load()?.label_names, true),
    };
    let coop = read_coop_limited(&a.coop, &human, a.data.max_input_bytes()?)?;
    let bytes = coop.save(&a.out)?;
    let initial = coop.states.get(usize::from(coop.initial)).map_or("?", String::as_str);
    let value = serde_json::json!({
        "name": coop.name,
        "out": a.out.display().to_string(),
        "bytes": bytes,
        "states": coop.states,
        "human_actions": coop.human,
        "robot_actions": coop.robot,
        "initial_state": initial,
    });
    super::emit(a.json, super::is_stdout(&a.out), &value, || {
        format!(
            "{}: {} states, {} human actions, {} robot actions, initial state {initial}; wrote {} ({bytes} bytes)",
            coop.name,
            coop.states.len(),
            coop.human.len(),
            coop.robot.len(),
            a.out.display()
        )
    });
    Ok(())
}

/// The beam estimate's error and the planner's regret against the number of beams K.
pub fn beam_estimate_chart(table: &crate::planning::BeamErrorTable) -> crate::plot::Chart {
    use crate::plot::{Chart, Series};
    let pts = |f: fn(&crate::planning::BeamErrorRow) -> f64| -> Vec<(f64, f64)> {
        table.rows.iter().map(|r| (r.beams as f64, f(r))).collect()
    };
    Chart::line(
        "beam-estimate",
        format!("Beam estimate against the exact expectation ({}, N = {})", table.coop, table.horizon),
        "number of beams K",
        "reward (mean over windows)",
        vec![
            Series::new("mean |estimate - exact| over the candidates", pts(|r| r.mean_abs_error)),
            Series::new("regret of the chosen plan", pts(|r| r.mean_regret)),
        ],
    )
    .with_legend(crate::plot::LegendAt::UpperRight)
}
