//! Nested cross-validation of the training settings: a search over a grid of configurations, scored by
//! cross-validation by subject inside each outer training fold, and the outer folds' results of the configuration
//! each chose. The outer figures estimate what the whole procedure (search, then train) gives on unseen subjects;
//! no test subject ever takes part in choosing the configuration it is scored with.
//!
//! - Outer folds: [`Dataset::folds`] (by subject when every sequence has one), seed = the base seed.
//! - Inner folds: the same, over the outer fold's training sequences only, each trained with [`Plan::inner_seeds`]
//!   seeds. A configuration's score is the mean over the inner folds, the seeds and the horizon's steps of the
//!   strict greedy micro F1 ([`crate::eval`]); the highest score wins, the first in grid order on ties.
//! - Every training is single-threaded and seeded from the base seed: the outer fold o's with `seed + o` (as in
//!   cross-validation), inner fold i's r-th seed with `seed + i + r * inner`. The jobs land in their own slots, so the
//!   result is the same for any `threads`.
//! - The configuration written for `train` is the one with the best mean inner score over all outer folds: every
//!   subject took part in choosing it, so the outer figures are the honest estimate of the procedure, not of that
//!   configuration once chosen (labelled so in the report).

use crate::data::Dataset;
use crate::error::AppError;
use crate::eval::{Evaluation, PaperCounts, evaluate_anticipation};
use crate::experiments::par_map;
use crate::export::OwnedModel;
use crate::progress::Progress;
use crate::train::{EpochStats, TrainConfig, train_anticipation};
use serde::{Deserialize, Serialize};

/// The values searched for each setting; every combination is one configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Grid {
    /// Adam learning rates.
    pub lr: Vec<f32>,
    /// LSTM hidden sizes H.
    pub hidden: Vec<usize>,
    /// Embedding sizes E.
    pub embed: Vec<usize>,
    /// Mini-batch sizes.
    pub batch: Vec<usize>,
    /// Dropout on the embedding.
    pub dropout: Vec<f32>,
    /// L2 weight decay.
    pub l2: Vec<f32>,
    /// Early-stopping patience.
    pub patience: Vec<usize>,
}

impl Default for Grid {
    /// The default search, 16 configurations: the learning rate, H, E and dropout at two values each, which on
    /// CAD-120 move the per-step F1 more than the batch, L2 and patience (kept at one value).
    fn default() -> Self {
        Grid {
            lr: vec![1e-3, 3e-3],
            hidden: vec![10, 20],
            embed: vec![20, 50],
            batch: vec![32],
            dropout: vec![0.0, 0.2],
            l2: vec![0.0],
            patience: vec![20],
        }
    }
}

/// One configuration of the grid: the settings it changes.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Learning rate.
    pub lr: f32,
    /// Hidden size.
    pub hidden: usize,
    /// Embedding size.
    pub embed: usize,
    /// Batch size.
    pub batch: usize,
    /// Dropout.
    pub dropout: f32,
    /// L2.
    pub l2: f32,
    /// Patience.
    pub patience: usize,
}

impl Candidate {
    /// `base` with this candidate's settings.
    pub fn apply(&self, base: &TrainConfig) -> TrainConfig {
        TrainConfig {
            lr: self.lr,
            hidden: self.hidden,
            embed: self.embed,
            batch: self.batch,
            dropout: self.dropout,
            l2: self.l2,
            patience: self.patience,
            ..base.clone()
        }
    }

    /// The command-line flags that give this candidate to `train` or `cross-validate`.
    pub fn flags(&self) -> String {
        format!(
            "--lr {} --hidden {} --embed {} --batch {} --dropout {} --l2 {} --patience {}",
            self.lr, self.hidden, self.embed, self.batch, self.dropout, self.l2, self.patience
        )
    }
}

impl Grid {
    /// Every combination, in a fixed order (the last setting varies fastest).
    pub fn candidates(&self) -> Vec<Candidate> {
        let mut out = Vec::new();
        for &lr in &self.lr {
            for &hidden in &self.hidden {
                for &embed in &self.embed {
                    for &batch in &self.batch {
                        for &dropout in &self.dropout {
                            for &l2 in &self.l2 {
                                for &patience in &self.patience {
                                    out.push(Candidate { lr, hidden, embed, batch, dropout, l2, patience });
                                }
                            }
                        }
                    }
                }
            }
        }
        out
    }
}

/// One outer fold's search and result.
#[derive(Clone, Debug, Serialize)]
pub struct OuterFold {
    /// Fold index.
    pub fold: usize,
    /// Its test groups.
    pub test_groups: Vec<String>,
    /// Each candidate's mean inner score, in grid order.
    pub scores: Vec<f64>,
    /// The chosen candidate's index in the grid.
    pub chosen: usize,
    /// The chosen candidate.
    pub config: Candidate,
    /// Per step: the strict greedy micro F1 on the outer test fold, of the chosen configuration trained on the
    /// outer training fold.
    pub greedy: Vec<f64>,
    /// Per step: the same for the most probable beam.
    pub beam: Vec<f64>,
    /// The paper protocol's counts on the outer test fold ([`PaperCounts`]).
    pub paper: PaperCounts,
}

/// The whole nested search.
#[derive(Clone, Debug, Serialize)]
pub struct TuneReport {
    /// The grid's candidates.
    pub candidates: Vec<Candidate>,
    /// Outer and inner fold counts.
    pub outer: usize,
    /// Inner folds.
    pub inner: usize,
    /// Training seeds per inner fold.
    pub inner_seeds: usize,
    /// The outer folds.
    pub folds: Vec<OuterFold>,
    /// Per step: mean and std over the outer folds of the greedy F1 (the nested estimate).
    pub greedy: Vec<crate::crossval::MeanStd>,
    /// The same for the best beam.
    pub beam: Vec<crate::crossval::MeanStd>,
    /// Per step: the greedy and best-beam F1 of the paper's protocol, pooled over the outer test folds.
    pub paper_greedy: Vec<f64>,
    /// See `paper_greedy`.
    pub paper_beam: Vec<f64>,
    /// The configuration written for `train`: the best mean inner score over all outer folds (chosen with every
    /// subject, so optimistic for it; the nested figures above estimate the procedure).
    pub selected: Candidate,
    /// Its index in the grid.
    pub selected_index: usize,
    /// Trainings run.
    pub trainings: usize,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// Trains `cfg` on `train` of `ds` and scores it on `test`.
fn fit_and_score(
    ds: &Dataset,
    train: &[usize],
    test: &[usize],
    cfg: &TrainConfig,
    beams: usize,
    progress: &(dyn Fn(&EpochStats) + Sync),
) -> Result<Evaluation, AppError> {
    let trained = train_anticipation(ds, train, cfg, &mut |s| progress(s))?;
    let owned = OwnedModel { dims: trained.dims, params: trained.params, meta: Default::default() };
    let model =
        owned.model().map_err(|e| AppError::Capacity(format!("a tuned model is beyond the controller: {e}")))?;
    Ok(evaluate_anticipation(&model, ds, test, beams, cfg.horizon)?)
}

/// Per step greedy and best-beam strict F1 of an evaluation.
fn f1s(e: &Evaluation) -> (Vec<f64>, Vec<f64>) {
    (e.steps.iter().map(|s| s.greedy_f1).collect(), e.steps.iter().map(|s| s.beam_f1).collect())
}

fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() { 0.0 } else { xs.iter().sum::<f64>() / xs.len() as f64 }
}

/// The first index of the highest score.
fn best(scores: &[f64]) -> usize {
    let mut b = 0;
    for (i, &s) in scores.iter().enumerate() {
        if s > scores[b] {
            b = i;
        }
    }
    b
}

/// The shape of a nested search.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Plan {
    /// Outer folds.
    pub outer: usize,
    /// Inner folds within each outer training fold.
    pub inner: usize,
    /// Training seeds per inner fold: a configuration's score is the mean over the inner folds and these seeds, so
    /// that one lucky or unlucky initialisation does not decide the choice.
    pub inner_seeds: usize,
    /// Beam width K of the evaluations.
    pub beams: usize,
    /// Trainings run at once (the result does not depend on it).
    pub threads: usize,
}

/// Runs the nested search of `grid` on `ds` around `base` as `plan` says, reporting epochs to `progress`.
pub fn nested(
    ds: &Dataset,
    base: &TrainConfig,
    grid: &Grid,
    plan: &Plan,
    progress: &Progress,
) -> Result<TuneReport, AppError> {
    let Plan { outer, inner, inner_seeds, beams, threads } = *plan;
    let inner_seeds = inner_seeds.max(1);
    let start = std::time::Instant::now();
    ds.validate()?;
    let candidates = grid.candidates();
    if candidates.is_empty() {
        return Err(AppError::Usage("the grid has no configuration (a setting with no value)".into()));
    }
    let outer_folds = ds.folds(outer, base.seed)?;
    let mut inner_sets = Vec::with_capacity(outer_folds.len());
    for test in &outer_folds {
        let train: Vec<usize> = (0..ds.sequences.len()).filter(|i| !test.contains(i)).collect();
        let sub = ds.subset(&train);
        let folds = sub.folds(inner, base.seed)?;
        inner_sets.push((train, sub, folds));
    }
    // Every inner training: (outer, candidate, inner fold, seed index). Seed index r trains inner fold i with
    // `seed + i + r * inner`, so the first seed is cross-validation's and no two trainings of a fold share a seed.
    let jobs: Vec<(usize, usize, usize, usize)> = (0..outer_folds.len())
        .flat_map(|o| {
            (0..candidates.len())
                .flat_map(move |c| (0..inner).flat_map(move |i| (0..inner_seeds).map(move |r| (o, c, i, r))))
        })
        .collect();
    let inner_scores = par_map(&jobs, threads, &|&(o, c, i, r)| -> Result<f64, AppError> {
        let (_, sub, folds) = &inner_sets[o];
        let test = &folds[i];
        let train: Vec<usize> = (0..sub.sequences.len()).filter(|s| !test.contains(s)).collect();
        let seed = base.seed.wrapping_add((i + r * inner) as u64);
        let cfg = TrainConfig { seed, ..candidates[c].apply(base) };
        let name = format!("outer {o} config {c} inner {i} seed {r}");
        let e = fit_and_score(sub, &train, test, &cfg, beams, &|s| progress.epoch(&name, &cfg, s))?;
        Ok(mean(&f1s(&e).0))
    });
    if inner_scores.len() != jobs.len() {
        return Err(AppError::Internal("a worker thread of the search failed".into()));
    }
    let mut scores = vec![vec![0.0; candidates.len()]; outer_folds.len()];
    for (&(o, c, _, _), r) in jobs.iter().zip(inner_scores) {
        scores[o][c] += r? / (inner * inner_seeds) as f64;
    }
    let chosen: Vec<usize> = scores.iter().map(|s| best(s)).collect();
    let outer_jobs: Vec<usize> = (0..outer_folds.len()).collect();
    let outer_results = par_map(&outer_jobs, threads, &|&o| {
        let (train, _, _) = &inner_sets[o];
        let cfg = TrainConfig { seed: base.seed.wrapping_add(o as u64), ..candidates[chosen[o]].apply(base) };
        let name = format!("outer {o} chosen config {}", chosen[o]);
        fit_and_score(ds, train, &outer_folds[o], &cfg, beams, &|s| progress.epoch(&name, &cfg, s))
    });
    if outer_results.len() != outer_jobs.len() {
        return Err(AppError::Internal("a worker thread of the search failed".into()));
    }
    let mut folds = Vec::with_capacity(outer_folds.len());
    for (o, r) in outer_results.into_iter().enumerate() {
        let e = r?;
        let (greedy, beam) = f1s(&e);
        let mut test_groups: Vec<String> =
            outer_folds[o].iter().filter_map(|&i| ds.sequences[i].group.clone()).collect();
        test_groups.sort();
        test_groups.dedup();
        folds.push(OuterFold {
            fold: o,
            test_groups,
            scores: scores[o].clone(),
            chosen: chosen[o],
            config: candidates[chosen[o]],
            greedy,
            beam,
            paper: e.paper,
        });
    }
    let horizon = base.horizon;
    let col = |f: &dyn Fn(&OuterFold) -> f64| {
        let (mean, std) = crate::eval::mean_std(&folds.iter().map(f).collect::<Vec<_>>());
        crate::crossval::MeanStd { mean, std }
    };
    let greedy = (0..horizon).map(|s| col(&|f| f.greedy[s])).collect();
    let beam = (0..horizon).map(|s| col(&|f| f.beam[s])).collect();
    let overall: Vec<f64> =
        (0..candidates.len()).map(|c| mean(&scores.iter().map(|s| s[c]).collect::<Vec<_>>())).collect();
    let selected_index = best(&overall);
    let (paper_greedy, paper_beam) = PaperCounts::pooled(folds.iter().map(|f| &f.paper)).f1();
    Ok(TuneReport {
        paper_greedy,
        paper_beam,
        selected: candidates[selected_index],
        selected_index,
        trainings: jobs.len() + outer_jobs.len(),
        candidates,
        outer: outer_folds.len(),
        inner,
        inner_seeds,
        folds,
        greedy,
        beam,
        seconds: start.elapsed().as_secs_f64(),
    })
}

impl TuneReport {
    /// The text report.
    pub fn table(&self) -> String {
        let num = |x: f64| crate::eval::fixed(x, 3, false);
        let mut s = format!(
            "nested cross-validation: {} configurations, {} outer x {} inner folds x {} seeds, {} trainings, {:.0} s\n\n",
            self.candidates.len(),
            self.outer,
            self.inner,
            self.inner_seeds,
            self.trainings,
            self.seconds
        );
        for f in &self.folds {
            s += &format!(
                "outer fold {} (test {}): chose config {} ({}), inner score {}; outer greedy F1 {}\n",
                f.fold,
                if f.test_groups.is_empty() { "-".to_string() } else { f.test_groups.join(",") },
                f.chosen,
                f.config.flags(),
                num(f.scores[f.chosen]),
                f.greedy.iter().map(|&x| num(x)).collect::<Vec<_>>().join(" ")
            );
        }
        s += "\nthe nested estimate (outer folds: strict F1 mean ± std; the paper's protocol pooled over them):\n\
              step        greedy F1     best beam F1  paper greedy    paper beam\n";
        for (i, (g, b)) in self.greedy.iter().zip(&self.beam).enumerate() {
            let at = |v: &[f64]| v.get(i).map_or_else(|| "-".to_string(), |&x| num(x));
            s += &format!(
                "{:>4}  {:>15}  {:>15}  {:>12}  {:>12}\n",
                i + 1,
                format!("{} ± {}", num(g.mean), num(g.std)),
                format!("{} ± {}", num(b.mean), num(b.std)),
                at(&self.paper_greedy),
                at(&self.paper_beam)
            );
        }
        s += &format!(
            "\nselected for train (the best mean inner score over all outer folds; chosen with every subject, so its own \
             figure would be optimistic): config {}: {}\n",
            self.selected_index,
            self.selected.flags()
        );
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_is_every_combination_in_a_fixed_order() {
        let g = Grid { lr: vec![1.0, 2.0], hidden: vec![3, 4, 5], ..Grid::default() };
        let c = g.candidates();
        assert_eq!(c.len(), 2 * 3 * 2 * 2);
        assert_eq!((c[0].lr, c[0].hidden, c[0].embed, c[0].dropout), (1.0, 3, 20, 0.0));
        assert_eq!((c[1].lr, c[1].hidden, c[1].embed, c[1].dropout), (1.0, 3, 20, 0.2));
        assert_eq!((c[23].lr, c[23].hidden, c[23].embed), (2.0, 5, 50));
        assert_eq!(Grid::default().candidates().len(), 16);
        assert_eq!(best(&[0.1, 0.3, 0.3, 0.2]), 1);
        let flags = c[0].flags();
        assert_eq!(flags, "--lr 1 --hidden 3 --embed 20 --batch 32 --dropout 0 --l2 0 --patience 20");
    }

    #[test]
    fn nested_search_is_deterministic_and_independent_of_threads() {
        let ds = crate::data::cad120_like(&crate::data::Cad120LikeConfig::default());
        let base = TrainConfig { max_epochs: 2, patience: 0, horizon: 2, ..TrainConfig::default() };
        let grid =
            Grid { lr: vec![1e-3, 1e-2], hidden: vec![8], embed: vec![8], dropout: vec![0.0], ..Grid::default() };
        let p = Progress::quiet();
        let plan = Plan { outer: 2, inner: 2, inner_seeds: 1, beams: 3, threads: 1 };
        let a = nested(&ds, &base, &grid, &plan, &p).unwrap();
        let b = nested(&ds, &base, &grid, &Plan { threads: 2, ..plan }, &p).unwrap();
        assert_eq!(a.trainings, 2 * 2 * 2 + 2);
        for (x, y) in a.folds.iter().zip(&b.folds) {
            assert_eq!((x.chosen, &x.scores, &x.greedy), (y.chosen, &y.scores, &y.greedy));
        }
        // Two seeds per inner fold: twice the inner trainings, the same for any thread count, and each score the
        // mean of the first seed's (the one-seed search's) and the second's, so it moves off the one-seed score.
        let two = Plan { inner_seeds: 2, ..plan };
        let c = nested(&ds, &base, &grid, &two, &p).unwrap();
        let d = nested(&ds, &base, &grid, &Plan { threads: 2, ..two }, &p).unwrap();
        assert_eq!(c.trainings, 2 * 2 * 2 * 2 + 2);
        for (x, y) in c.folds.iter().zip(&d.folds) {
            assert_eq!((x.chosen, &x.scores, &x.greedy), (y.chosen, &y.scores, &y.greedy));
        }
        assert_ne!(c.folds[0].scores, a.folds[0].scores);
        // The chosen candidate is the best of its fold's inner scores.
        for f in &a.folds {
            assert!(f.scores.iter().all(|&s| s <= f.scores[f.chosen]));
            assert_eq!(f.greedy.len(), 2);
        }
    }
}
