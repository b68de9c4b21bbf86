//! Training examples of the anticipation model: windows of observed frames and the actions that follow them.
//!
//! For a sequence of length T with labels y, every t in `[W-1, T-2]` gives one window: frames `t-W+1..=t`, targets
//! `y[t+1..=t+N]` padded with END past the end of the sequence, and the last observed label `y[t]`. A sequence of
//! fewer than W + 1 frames gives no window. Action ids are the data set's label ids, END is the id just after the
//! last label.

use crate::data::Dataset;

/// One window: the sequence it comes from and its last observed frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct WindowRef {
    /// Index of the sequence in the data set.
    pub seq: usize,
    /// Index of the last observed frame, `t`.
    pub last: usize,
}

/// The windows of a set of sequences, with their targets.
#[derive(Clone, Debug, PartialEq)]
pub struct Windows {
    /// Frames per window, W.
    pub window: usize,
    /// Targets per window, N.
    pub horizon: usize,
    /// The END action id (the number of labels).
    pub end_action: u16,
    /// The windows, sequence by sequence in the order given, and by time within each.
    pub items: Vec<WindowRef>,
    /// `items.len() x horizon` target action ids, row-major.
    pub targets: Vec<u16>,
    /// `(sequence index, number of windows)` for each sequence given, in order.
    pub counts: Vec<(usize, usize)>,
}

/// Number of windows a sequence of `len` frames gives: `len - window` when `len > window`, else 0.
pub fn window_count(len: usize, window: usize) -> usize {
    len.saturating_sub(window.max(1))
}

/// The ids of the sequences of `ds` that give no window of `window` frames (at most `window` frames long), in order.
pub fn windowless_sequences(ds: &Dataset, window: usize) -> Vec<String> {
    ds.sequences.iter().filter(|s| window_count(s.len(), window) == 0).map(|s| s.id.clone()).collect()
}

/// Number of windows the sequences `seqs` of `ds` give.
///
/// # Panics
/// If an index is out of range.
pub fn count_windows(ds: &Dataset, seqs: &[usize], window: usize) -> usize {
    seqs.iter().map(|&s| window_count(ds.sequences[s].len(), window)).sum()
}

impl Windows {
    /// Builds the windows of the sequences `seqs` (indices into `ds.sequences`), in that order. END is
    /// `ds.label_names.len()`.
    ///
    /// # Panics
    /// If an index is out of range or `window` is 0 (the trainer checks both first).
    pub fn build(ds: &Dataset, seqs: &[usize], window: usize, horizon: usize) -> Windows {
        assert!(window > 0, "window must be positive");
        let end = u16::try_from(ds.label_names.len()).unwrap_or(u16::MAX);
        let total = count_windows(ds, seqs, window);
        let mut items = Vec::with_capacity(total);
        let mut targets = Vec::with_capacity(total * horizon);
        let mut counts = Vec::with_capacity(seqs.len());
        for &s in seqs {
            let labels = &ds.sequences[s].labels;
            let n = window_count(labels.len(), window);
            for last in window - 1..window - 1 + n {
                items.push(WindowRef { seq: s, last });
                targets.extend((1..=horizon).map(|k| labels.get(last + k).copied().unwrap_or(end)));
            }
            counts.push((s, n));
        }
        Windows { window, horizon, end_action: end, items, targets, counts }
    }

    /// Number of windows.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// True when there is no window.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// The N targets of window `i`.
    pub fn target(&self, i: usize) -> &[u16] {
        &self.targets[i * self.horizon..(i + 1) * self.horizon]
    }

    /// The label of the last observed frame of window `i`, as observed ([`crate::data::Sequence::observed_labels`]).
    pub fn last_observed(&self, ds: &Dataset, i: usize) -> u16 {
        let w = self.items[i];
        ds.sequences[w.seq].observed_labels()[w.last]
    }

    /// The features of frame `k` (0..W) of window `i`.
    pub fn frame<'d>(&self, ds: &'d Dataset, i: usize, k: usize) -> &'d [f32] {
        let w = self.items[i];
        ds.sequences[w.seq].frame(w.last + 1 + k - self.window, ds.feature_names.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Sequence;

    fn dataset(lens: &[usize]) -> Dataset {
        Dataset {
            name: "t".into(),
            step: crate::data::Step::Segment,
            feature_names: vec!["a".into()],
            label_names: vec!["x".into(), "y".into(), "z".into()],
            sequences: lens
                .iter()
                .enumerate()
                .map(|(i, &n)| Sequence {
                    id: format!("s{i}"),
                    group: None,
                    features: (0..n).map(|t| (100 * i + t) as f32).collect(),
                    labels: (0..n).map(|t| (t % 3) as u16).collect(),
                    observed: None,
                })
                .collect(),
        }
    }

    #[test]
    fn end_padding_and_counts_are_exact() {
        // Sequence 0: labels 0 1 2 0 1 (5 frames); W = 2, N = 3 -> t in [1, 3], 3 windows.
        let ds = dataset(&[5, 2, 3]);
        let w = Windows::build(&ds, &[0, 1, 2], 2, 3);
        assert_eq!(w.end_action, 3);
        assert_eq!(w.counts, vec![(0, 3), (1, 0), (2, 1)]);
        assert_eq!(w.len(), 4);
        assert_eq!(count_windows(&ds, &[0, 1, 2], 2), 4);
        assert_eq!(
            w.items,
            vec![
                WindowRef { seq: 0, last: 1 },
                WindowRef { seq: 0, last: 2 },
                WindowRef { seq: 0, last: 3 },
                WindowRef { seq: 2, last: 1 },
            ]
        );
        assert_eq!(w.target(0), &[2, 0, 1]);
        assert_eq!(w.target(1), &[0, 1, 3]);
        assert_eq!(w.target(2), &[1, 3, 3]);
        assert_eq!(w.target(3), &[2, 3, 3]);
        assert_eq!(w.last_observed(&ds, 0), 1);
        assert_eq!(w.last_observed(&ds, 3), 1);
        assert_eq!(w.frame(&ds, 0, 0), &[0.0]);
        assert_eq!(w.frame(&ds, 2, 1), &[3.0]);
        assert_eq!(w.frame(&ds, 3, 0), &[200.0]);
    }

    #[test]
    fn default_window_and_subset_order() {
        let ds = dataset(&[10, 4, 3]);
        assert_eq!(window_count(10, 3), 7);
        assert_eq!(window_count(3, 3), 0);
        let w = Windows::build(&ds, &[1, 0], 3, 8);
        assert_eq!(w.counts, vec![(1, 1), (0, 7)]);
        assert_eq!(w.items[0], WindowRef { seq: 1, last: 2 });
        // Sequence 1 has labels 0 1 2 0: only y[3] = 0 is real, then END (3) seven times.
        assert_eq!(w.target(0), &[0, 3, 3, 3, 3, 3, 3, 3]);
        assert_eq!(w.targets.len(), 8 * 8);
    }
}
