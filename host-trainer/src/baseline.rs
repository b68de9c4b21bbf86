//! A label-only baseline: a bigram model of the actions. It sees no features, only the last observed action, and
//! predicts the future by following the most probable next action step by step. A learned model that does not beat
//! it has learned nothing beyond the order in which the actions usually follow each other.
//!
//! Fit on the training sequences: for every consecutive pair of actions, and for each sequence's last action followed
//! by END, a count; the next action after `a` is the one with the most counts after `a` (the lowest id on ties;
//! END after END). An action never seen in training is followed by the most frequent successor overall (END
//! excluded).

use crate::data::Dataset;
use crate::eval::PaperCounts;
use crate::train::Windows;
use serde::Serialize;

/// The bigram counts of `labels` actions and END (id `labels`).
#[derive(Clone, Debug, PartialEq)]
pub struct Bigram {
    /// `counts[a][b]`: times `b` followed `a` (END = `labels` as `b`).
    counts: Vec<Vec<u64>>,
    /// Each action's most probable successor.
    next: Vec<u16>,
}

impl Bigram {
    /// The bigram of the sequences `seqs` of `ds`.
    ///
    /// # Panics
    /// If a sequence index or a label id is out of range (a [`Dataset::validate`]d data set has none).
    pub fn fit(ds: &Dataset, seqs: &[usize]) -> Bigram {
        let v = ds.label_names.len();
        let mut counts = vec![vec![0u64; v + 1]; v];
        for &s in seqs {
            let labels = &ds.sequences[s].labels;
            for pair in labels.windows(2) {
                counts[usize::from(pair[0])][usize::from(pair[1])] += 1;
            }
            if let Some(&last) = labels.last() {
                counts[usize::from(last)][v] += 1;
            }
        }
        let best = |row: &[u64]| -> u16 {
            // The first maximum: the lowest id on ties.
            let mut b = 0;
            for (i, &c) in row.iter().enumerate() {
                if c > row[b] {
                    b = i;
                }
            }
            b as u16
        };
        let overall: Vec<u64> = (0..=v).map(|b| counts.iter().map(|r| r[b]).sum()).collect();
        let fallback = best(&overall[..v.max(1)]);
        let next = counts.iter().map(|row| if row.iter().all(|&c| c == 0) { fallback } else { best(row) }).collect();
        Bigram { counts, next }
    }

    /// The `horizon` actions that follow `last` (END once the chain reaches END).
    pub fn predict(&self, last: u16, horizon: usize) -> Vec<u16> {
        let end = self.counts.len() as u16;
        let mut out = Vec::with_capacity(horizon);
        let mut a = last;
        for _ in 0..horizon {
            a = if a >= end { end } else { self.next[usize::from(a)] };
            out.push(a);
        }
        out
    }
}

/// The baseline's scores on one test set: the strict per-step F1 (END targets excluded) and the paper's protocol.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BaselineEval {
    /// Per step: the fraction of windows with a real action there that the bigram names (micro F1).
    pub f1: Vec<f64>,
    /// Per step: windows scored (real action at the step).
    pub support: Vec<u64>,
    /// The paper protocol's counts (greedy and beam are the same decode).
    pub paper: PaperCounts,
}

/// Scores the bigram fit on `train` over the windows of `test` (`window` frames observed, `horizon` steps).
pub fn evaluate_bigram(ds: &Dataset, train: &[usize], test: &[usize], window: usize, horizon: usize) -> BaselineEval {
    let model = Bigram::fit(ds, train);
    let wins = Windows::build(ds, test, window.max(1), horizon);
    let end = wins.end_action;
    let (mut hits, mut support) = (vec![0u64; horizon], vec![0u64; horizon]);
    let mut paper = PaperCounts::new(horizon);
    for i in 0..wins.len() {
        let pred = model.predict(wins.last_observed(ds, i), horizon);
        let targets = wins.target(i);
        for (s, (&t, &p)) in targets.iter().zip(&pred).enumerate() {
            if t < end {
                support[s] += 1;
                hits[s] += u64::from(t == p);
            }
        }
        let as_u8: Vec<u8> = pred.iter().map(|&a| u8::try_from(a).unwrap_or(u8::MAX)).collect();
        paper.add(targets, end, &as_u8, &as_u8);
    }
    let f1 = hits.iter().zip(&support).map(|(&h, &n)| if n == 0 { 0.0 } else { h as f64 / n as f64 }).collect();
    BaselineEval { f1, support, paper }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Sequence;

    fn data() -> Dataset {
        let seq = |id: &str, labels: &[u16]| Sequence {
            id: id.into(),
            group: None,
            features: vec![0.0; labels.len()],
            labels: labels.to_vec(),
            observed: None,
        };
        Dataset {
            name: "t".into(),
            step: crate::data::Step::Segment,
            feature_names: vec!["x".into()],
            label_names: vec!["a".into(), "b".into(), "c".into()],
            sequences: vec![seq("s0", &[0, 1, 2, 0, 1]), seq("s1", &[0, 1, 1, 2]), seq("s2", &[2, 0, 1, 2, 0, 1, 2])],
        }
    }

    #[test]
    fn the_most_frequent_successor_by_hand() {
        let ds = data();
        let m = Bigram::fit(&ds, &[0, 1]);
        // After a: b twice (s0) + once (s1) -> b. After b: c (s0), END (s0 end), b (s1), c (s1) -> c twice.
        // After c: a (s0), END (s1) -> a (lowest id on the tie).
        assert_eq!(m.predict(0, 4), vec![1, 2, 0, 1]);
        assert_eq!(m.predict(1, 2), vec![2, 0]);
        // END stays END.
        assert_eq!(m.predict(3, 2), vec![3, 3]);
    }

    #[test]
    fn both_metrics_by_hand() {
        let ds = data();
        // Train on s0, s1; test s2 = c a b c a b c with W = 1, N = 2: windows after each of the first 6 frames.
        let e = evaluate_bigram(&ds, &[0, 1], &[2], 1, 2);
        // Predictions from the last label: c -> a b; a -> b c; b -> c a.
        // Windows (last, targets): c:[a,b] a:[b,c] b:[c,a] c:[a,b] a:[b,c] b:[c,END]: all right but the last step 2.
        assert_eq!(e.support, vec![6, 5]);
        assert_eq!(e.f1, vec![1.0, 1.0]);
        // The paper keeps windows with two real targets (the first five) and scores them with END as a class.
        assert_eq!(e.paper.windows, 5);
        assert_eq!(e.paper.greedy_hits, vec![5, 5]);
    }
}
