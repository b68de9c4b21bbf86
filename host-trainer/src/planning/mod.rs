//! Expected-reward planning on the host: the cooperation-model file ([`coop_file`]), one plan after a frame of a
//! recorded sequence ([`plan_at`]), and the beam estimate against the exact expectation ([`beam_error_table`]).
//!
//! Every value comes from `predictor_core::planner`, the code the controller runs; the exact expectation is the
//! only computation of the host's own: over every human sequence of N actions (the core's exhaustive
//! enumeration, each with its probability under the model), `sum_b p(b) sum_i R(S_i, (b_i, A_i)) / sum_b p(b)`,
//! the per-sequence reward sums from the core and the outer sum in f64.

pub mod coop_file;

pub use coop_file::{CoopSpec, END_NAME, human_vocabulary, parse_coop, read_coop, read_coop_limited};

use crate::data::Dataset;
use crate::error::AppError;
use crate::eval::{EvalError, HostAnticipator};
use predictor_core::host::exhaustive;
use predictor_core::host::first_input;
use predictor_core::planner::{path_reward, plan_visit};
use predictor_core::{Candidates, ContextMode, Model, Plan, PlanError, Prediction};
use serde::Serialize;

/// Largest number of human sequences the exact expectation enumerates (V^N).
pub const MAX_EXACT_SEQUENCES: usize = 20_000;

fn plan_error(e: PlanError) -> AppError {
    AppError::Usage(format!("planner: {e}"))
}

fn core(e: predictor_core::Error) -> AppError {
    AppError::Eval(EvalError::Core(e))
}

/// Checks that the model is an anticipation model over the data's features and the cooperation model's vocabulary.
pub fn check_models(model: &Model<'_>, ds: &Dataset, coop: &CoopSpec) -> Result<(), AppError> {
    let d = model.dims();
    if d.kind != predictor_core::ModelKind::Anticipation {
        return Err(AppError::Input("planning needs an anticipation model".into()));
    }
    if usize::from(d.features) != ds.feature_names.len() {
        return Err(AppError::Eval(EvalError::Mismatch(format!(
            "the model reads {} features, the data has {}",
            d.features,
            ds.feature_names.len()
        ))));
    }
    let m = coop.model().map_err(|e| AppError::Input(format!("cooperation model: {e}")))?;
    m.check_vocabulary(d).map_err(plan_error)
}

/// A fresh anticipator that has observed what a prediction after frame `t` of sequence `seq` sees, and the last
/// observed action.
pub fn observe<'m>(
    model: Model<'m>,
    ds: &Dataset,
    seq: usize,
    t: usize,
) -> Result<(Box<HostAnticipator<'m>>, Option<u8>), AppError> {
    let s = ds.sequences.get(seq).ok_or_else(|| AppError::Usage(format!("no sequence {seq}")))?;
    if t >= s.len() {
        return Err(AppError::Usage(format!(
            "--frame {t}: sequence `{}` has {} frames (0..={})",
            s.id,
            s.len(),
            s.len().saturating_sub(1)
        )));
    }
    let f = ds.feature_names.len();
    let mut ant = Box::new(HostAnticipator::new(predictor_core::host::host_model(model)).map_err(core)?);
    let first = match model.dims().context {
        ContextMode::Window(w) => (t + 1).saturating_sub(usize::from(w)),
        ContextMode::Streaming => 0,
    };
    for k in first..=t {
        ant.step(s.frame(k, f)).map_err(core)?;
    }
    Ok((ant, s.observed_labels().get(t).and_then(|&l| u8::try_from(l).ok())))
}

/// Every robot sequence of `horizon` actions out of `robot`, in the planner's lexicographic order.
pub fn all_sequences(robot: u8, horizon: usize) -> Vec<Vec<u8>> {
    let mut out = vec![Vec::new()];
    for _ in 0..horizon {
        out = out.into_iter().flat_map(|p| (0..robot).map(move |a| [p.clone(), vec![a]].concat())).collect();
    }
    out
}

/// The exact expected reward of each candidate (in `candidates` order) from `state`, over every human sequence of
/// `horizon` actions after what `ant` observed; also returns the number of sequences.
pub fn exact_values(
    ant: &HostAnticipator<'_>,
    last: Option<u8>,
    coop: &CoopSpec,
    state: u8,
    horizon: usize,
    candidates: &[Vec<u8>],
) -> Result<(Vec<f64>, usize), AppError> {
    let model = *ant.model();
    let v = usize::from(model.dims().vocab);
    if v.checked_pow(horizon as u32).is_none_or(|n| n > MAX_EXACT_SEQUENCES) {
        return Err(AppError::Usage(format!(
            "{v}^{horizon} human sequences are too many to enumerate exactly (at most {MAX_EXACT_SEQUENCES})"
        )));
    }
    let cm = coop.model().map_err(|e| AppError::Input(format!("cooperation model: {e}")))?;
    let context = ant.context().map_err(core)?;
    let first = first_input(&model, last).map_err(core)?;
    let mut num = vec![0.0f64; candidates.len()];
    let mut den = 0.0f64;
    let mut count = 0usize;
    let mut failure = None;
    exhaustive(&model, &context, first, horizon, &mut |actions, log_prob| {
        let p = f64::from(log_prob).exp();
        den += p;
        count += 1;
        for (n, c) in num.iter_mut().zip(candidates) {
            match path_reward(&cm, state, actions, c) {
                Ok(r) => *n += p * f64::from(r),
                Err(e) => failure = Some(e),
            }
        }
    })
    .map_err(core)?;
    if let Some(e) = failure {
        return Err(plan_error(e));
    }
    Ok((num.into_iter().map(|n| n / den).collect(), count))
}

/// Evenly spaced windows (sequence index, last observed frame) over the data, `count` of them at most; a frame
/// qualifies once a window-mode model has its full window.
pub fn window_positions(ds: &Dataset, model: &Model<'_>, count: usize) -> Vec<(usize, usize)> {
    let w = match model.dims().context {
        ContextMode::Window(w) => usize::from(w),
        ContextMode::Streaming => 1,
    };
    let all: Vec<(usize, usize)> = ds
        .sequences
        .iter()
        .enumerate()
        .flat_map(|(i, s)| (w.saturating_sub(1)..s.len()).map(move |t| (i, t)))
        .collect();
    if all.len() <= count {
        return all;
    }
    (0..count).map(|i| all[i * all.len() / count]).collect()
}

/// One row of the beam-estimate table: K beams against the exact expectation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BeamErrorRow {
    /// Beam width K.
    pub beams: usize,
    /// Mean total probability of the K beams.
    pub mean_mass: f64,
    /// Mean over windows and candidates of |beam estimate - exact value|.
    pub mean_abs_error: f64,
    /// Largest |beam estimate - exact value| over windows and candidates.
    pub max_abs_error: f64,
    /// Share of windows where the beam plan is the exact optimum (its first sequence on ties).
    pub plan_agreement: f64,
    /// Share of windows where the beam plan's first action is the exact optimum's.
    pub first_action_agreement: f64,
    /// Mean exact value lost by following the beam plan: exact(optimum) - exact(beam plan).
    pub mean_regret: f64,
}

/// The beam estimate of the expected reward against the exact expectation, for K = 1..=max.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BeamErrorTable {
    /// The cooperation model's name.
    pub coop: String,
    /// Horizon N of the futures and of the plans.
    pub horizon: usize,
    /// Windows evaluated.
    pub windows: usize,
    /// Candidate robot sequences per window (R^N).
    pub candidates: usize,
    /// Human sequences the exact expectation enumerates per window (mean; END shortens the count).
    pub mean_sequences: f64,
    /// The start state's name.
    pub state: String,
    /// One row per K.
    pub rows: Vec<BeamErrorRow>,
}

/// What [`beam_error_table`] evaluates.
#[derive(Clone, Debug, PartialEq)]
pub struct BeamErrorConfig {
    /// Horizon N of the futures and of the plans.
    pub horizon: usize,
    /// Largest beam width (rows K = 1..=this).
    pub max_beams: usize,
    /// Windows of the data, evenly spaced.
    pub windows: usize,
    /// The start state of every plan.
    pub state: u8,
}

/// Builds the table: for each window, the exact value of every candidate and, for each K, the planner's beam
/// estimate of each and its choice.
pub fn beam_error_table(
    model: &Model<'_>,
    ds: &Dataset,
    coop: &CoopSpec,
    cfg: &BeamErrorConfig,
) -> Result<BeamErrorTable, AppError> {
    check_models(model, ds, coop)?;
    if cfg.max_beams == 0 || cfg.max_beams > crate::eval::HOST_BEAMS {
        return Err(AppError::Usage(format!("--max-beams must be in 1..={}", crate::eval::HOST_BEAMS)));
    }
    let cm = coop.model().map_err(|e| AppError::Input(format!("cooperation model: {e}")))?;
    let candidates = all_sequences(cm.dims().robot, cfg.horizon);
    Candidates::All { horizon: cfg.horizon }.count(cm.dims().robot).map_err(plan_error)?;
    let positions = window_positions(ds, model, cfg.windows);
    if positions.is_empty() {
        return Err(AppError::Eval(EvalError::Empty));
    }
    let ks = cfg.max_beams;
    let mut sum_err = vec![0.0f64; ks];
    let mut max_err = vec![0.0f64; ks];
    let mut mass = vec![0.0f64; ks];
    let mut agree = vec![0usize; ks];
    let mut agree_first = vec![0usize; ks];
    let mut regret = vec![0.0f64; ks];
    let mut sequences = 0usize;
    for &(seq, t) in &positions {
        let (mut ant, last) = observe(*model, ds, seq, t)?;
        let (exact, n) = exact_values(&ant, last, coop, cfg.state, cfg.horizon, &candidates)?;
        sequences += n;
        let best = (0..exact.len()).fold(0, |b, i| if exact[i] > exact[b] { i } else { b });
        for k in 1..=ks {
            let pred = ant.predict(cfg.horizon, k, last).map_err(core)?;
            let mut est = vec![0.0f64; candidates.len()];
            let p =
                plan_visit(&cm, cfg.state, &pred.beams, Candidates::All { horizon: cfg.horizon }, &mut |i, _, v| {
                    est[i] = f64::from(v)
                })
                .map_err(plan_error)?;
            let i = k - 1;
            mass[i] += f64::from(pred.mass);
            for (e, x) in est.iter().zip(&exact) {
                let d = (e - x).abs();
                sum_err[i] += d;
                max_err[i] = max_err[i].max(d);
            }
            agree[i] += usize::from(p.candidate == best);
            agree_first[i] += usize::from(candidates[p.candidate].first() == candidates[best].first());
            regret[i] += exact[best] - exact[p.candidate];
        }
    }
    let w = positions.len() as f64;
    let rows = (0..ks)
        .map(|i| BeamErrorRow {
            beams: i + 1,
            mean_mass: mass[i] / w,
            mean_abs_error: sum_err[i] / (w * candidates.len() as f64),
            max_abs_error: max_err[i],
            plan_agreement: agree[i] as f64 / w,
            first_action_agreement: agree_first[i] as f64 / w,
            mean_regret: regret[i] / w,
        })
        .collect();
    Ok(BeamErrorTable {
        coop: coop.name.clone(),
        horizon: cfg.horizon,
        windows: positions.len(),
        candidates: candidates.len(),
        mean_sequences: sequences as f64 / w,
        state: coop.states.get(usize::from(cfg.state)).cloned().unwrap_or_default(),
        rows,
    })
}

impl BeamErrorTable {
    /// The table as text.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "{}: beam estimate vs exact expectation over {:.0} human sequences, N = {}, {} candidates, {} windows, \
             start state {}\n",
            self.coop, self.mean_sequences, self.horizon, self.candidates, self.windows, self.state
        );
        s.push_str(&format!(
            "{:>3}  {:>8}  {:>13}  {:>13}  {:>8}  {:>12}  {:>10}\n",
            "K", "mass", "mean |error|", "max |error|", "same plan", "same first", "regret"
        ));
        for r in &self.rows {
            s.push_str(&format!(
                "{:>3}  {:>8.4}  {:>13.6}  {:>13.6}  {:>8.3}  {:>12.3}  {:>10.6}\n",
                r.beams,
                r.mean_mass,
                r.mean_abs_error,
                r.max_abs_error,
                r.plan_agreement,
                r.first_action_agreement,
                r.mean_regret
            ));
        }
        s
    }

    /// The table as CSV, one row per K.
    pub fn to_csv(&self) -> String {
        let mut s = String::from(
            "beams,mean_mass,mean_abs_error,max_abs_error,plan_agreement,first_action_agreement,mean_regret\n",
        );
        for r in &self.rows {
            s.push_str(&format!(
                "{},{},{},{},{},{},{}\n",
                r.beams,
                r.mean_mass,
                r.mean_abs_error,
                r.max_abs_error,
                r.plan_agreement,
                r.first_action_agreement,
                r.mean_regret
            ));
        }
        s
    }
}

/// A predicted future by name.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct NamedBeam {
    /// Human actions.
    pub actions: Vec<String>,
    /// Probability.
    pub prob: f32,
}

/// A candidate robot sequence and its expected reward.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CandidateValue {
    /// Robot actions.
    pub actions: Vec<String>,
    /// Beam-weighted expected reward.
    pub value: f32,
}

/// One plan after a frame of a recorded sequence.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PlanReport {
    /// Sequence id.
    pub sequence: String,
    /// The last observed frame.
    pub frame: usize,
    /// The action observed at that frame.
    pub observed: String,
    /// What the person really did next (END past the end of the recording).
    pub truth: Vec<String>,
    /// The start state.
    pub state: String,
    /// The beams.
    pub beams: Vec<NamedBeam>,
    /// Their total probability.
    pub mass: f32,
    /// Every candidate in candidate order.
    pub candidates: Vec<CandidateValue>,
    /// The chosen sequence.
    pub plan: Vec<String>,
    /// Its value.
    pub value: f32,
    /// What the robot does now.
    pub first_action: String,
    /// The chosen sequence's index in candidate order.
    pub candidate: usize,
}

/// What [`plan_at`] does.
#[derive(Clone, Debug, PartialEq)]
pub struct PlanRequest {
    /// Sequence index.
    pub sequence: usize,
    /// Last observed frame.
    pub frame: usize,
    /// Beam width K.
    pub beams: usize,
    /// Prediction horizon N.
    pub horizon: usize,
    /// Plan horizon H (at most N).
    pub plan_horizon: usize,
    /// Start state.
    pub state: u8,
    /// A candidate list (`None`: every sequence of H actions).
    pub candidates: Option<Vec<u8>>,
}

/// The beams after one frame, every candidate's expected reward and the chosen plan.
pub fn plan_at(model: &Model<'_>, ds: &Dataset, coop: &CoopSpec, req: &PlanRequest) -> Result<PlanReport, AppError> {
    check_models(model, ds, coop)?;
    let cm = coop.model().map_err(|e| AppError::Input(format!("cooperation model: {e}")))?;
    let (mut ant, last) = observe(*model, ds, req.sequence, req.frame)?;
    let pred: Prediction<{ crate::eval::HOST_BEAMS }, { crate::eval::HOST_HORIZON }> =
        ant.predict(req.horizon, req.beams, last).map_err(core)?;
    let cands = match &req.candidates {
        Some(list) => Candidates::List { actions: list, horizon: req.plan_horizon },
        None => Candidates::All { horizon: req.plan_horizon },
    };
    let mut values = Vec::new();
    let p: Plan = plan_visit(&cm, req.state, &pred.beams, cands, &mut |_, a, v| {
        values.push(CandidateValue { actions: coop.robot_names(a), value: v })
    })
    .map_err(plan_error)?;
    let s = &ds.sequences[req.sequence];
    let name = |l: u16| coop.human.get(usize::from(l)).cloned().unwrap_or_else(|| END_NAME.into());
    Ok(PlanReport {
        sequence: s.id.clone(),
        frame: req.frame,
        observed: name(s.labels[req.frame]),
        truth: (1..=req.horizon)
            .map(|k| s.labels.get(req.frame + k).map_or_else(|| END_NAME.to_string(), |&l| name(l)))
            .collect(),
        state: coop.states.get(usize::from(req.state)).cloned().unwrap_or_default(),
        beams: pred.beams.iter().map(|b| NamedBeam { actions: coop.human_names(&b.actions), prob: b.prob }).collect(),
        mass: pred.mass,
        candidates: values,
        plan: coop.robot_names(p.actions()),
        value: p.value,
        first_action: coop.robot_names(&[p.first()]).concat(),
        candidate: p.candidate,
    })
}

#[cfg(test)]
mod tests;
