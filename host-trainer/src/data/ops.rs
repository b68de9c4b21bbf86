//! Operations on a whole [`Dataset`]: consistency checks, feature selection by group, label one-hot features and
//! cross-validation folds.

use std::collections::{BTreeSet, HashSet};

use super::{DataError, Dataset, Sequence};
use crate::rng::Rng;

impl Dataset {
    /// Number of features per frame.
    pub fn num_features(&self) -> usize {
        self.feature_names.len()
    }

    /// Total number of frames over all sequences.
    pub fn num_frames(&self) -> usize {
        self.sequences.iter().map(Sequence::len).sum()
    }

    /// The id of the label called `name`, if there is one.
    pub fn label_id(&self, name: &str) -> Option<u16> {
        self.label_names.iter().position(|n| n == name).map(|i| i as u16)
    }

    /// Checks the invariants every consumer relies on: at least one feature, label and sequence; unique feature
    /// names and sequence ids; no empty sequence; `features.len() == frames * F`; observed labels, when set, one per frame; every label id below
    /// `label_names.len()`; every feature value finite; a positive, finite frame rate.
    pub fn validate(&self) -> Result<(), DataError> {
        let f = self.num_features();
        if let Some(rate) = self.step.rate_hz().filter(|r| !(r.is_finite() && *r > 0.0)) {
            return Err(
                DataError::new(format!("frame rate must be positive and finite, not {rate}")).at_field("rate_hz")
            );
        }
        if f == 0 {
            return Err(DataError::new("data set has no features"));
        }
        if self.label_names.is_empty() {
            return Err(DataError::new("data set has no label names"));
        }
        if self.label_names.len() > usize::from(u16::MAX) + 1 {
            return Err(DataError::new(format!("{} label names do not fit 16-bit ids", self.label_names.len())));
        }
        if self.sequences.is_empty() {
            return Err(DataError::new("data set has no sequences"));
        }
        let mut names = HashSet::new();
        for name in &self.feature_names {
            if !names.insert(name.as_str()) {
                return Err(DataError::new("duplicate feature name").at_field(name.clone()));
            }
        }
        let mut ids = HashSet::new();
        for seq in &self.sequences {
            if !ids.insert(seq.id.as_str()) {
                return Err(DataError::new(format!("duplicate sequence id `{}`", seq.id)));
            }
            if seq.is_empty() {
                return Err(DataError::new(format!("sequence `{}` has no frames", seq.id)));
            }
            if seq.features.len() != seq.len() * f {
                return Err(DataError::new(format!(
                    "sequence `{}` has {} feature values for {} frames of {f} features",
                    seq.id,
                    seq.features.len(),
                    seq.len()
                )));
            }
            if seq.observed.as_ref().is_some_and(|o| o.len() != seq.len()) {
                return Err(DataError::new(format!(
                    "sequence `{}` has observed labels for {} of its {} frames",
                    seq.id,
                    seq.observed.as_ref().map_or(0, Vec::len),
                    seq.len()
                )));
            }
            for (which, labels) in [("label", Some(&seq.labels)), ("observed label", seq.observed.as_ref())] {
                let out_of_range = |&(_, l): &(usize, &u16)| usize::from(*l) >= self.label_names.len();
                if let Some((t, &l)) = labels.and_then(|ls| ls.iter().enumerate().find(out_of_range)) {
                    return Err(DataError::new(format!(
                        "sequence `{}` frame {t}: {which} id {l} out of range ({} labels)",
                        seq.id,
                        self.label_names.len()
                    )));
                }
            }
            if let Some(i) = seq.features.iter().position(|v| !v.is_finite()) {
                return Err(DataError::new(format!(
                    "sequence `{}` frame {}: value {} is not finite",
                    seq.id,
                    i / f,
                    seq.features[i]
                ))
                .at_field(self.feature_names[i % f].clone()));
            }
        }
        Ok(())
    }

    /// A copy keeping only the feature columns whose name starts with one of `prefixes`, in their original order.
    /// Fails, naming the prefixes, when no column matches.
    pub fn select_features(&self, prefixes: &[String]) -> Result<Dataset, DataError> {
        let keep: Vec<usize> = (0..self.num_features())
            .filter(|&i| prefixes.iter().any(|p| self.feature_names[i].starts_with(p.as_str())))
            .collect();
        if prefixes.is_empty() {
            return Err(DataError::new("no feature prefix given"));
        }
        // A prefix that selects nothing is a typo or a column the data lacks: refused, with the groups the data has
        // (a few of them: real data has thousands of columns).
        if let Some(p) = prefixes.iter().find(|p| !self.feature_names.iter().any(|n| n.starts_with(p.as_str()))) {
            let groups = self.feature_groups();
            return Err(DataError::new(format!(
                "no feature column starts with `{p}` (the data's {} groups: {})",
                groups.len(),
                crate::meta::ellipsis(&groups, 12)
            )));
        }
        let f = self.num_features();
        let sequences = self
            .sequences
            .iter()
            .map(|seq| Sequence {
                features: seq.features.chunks_exact(f).flat_map(|row| keep.iter().map(move |&i| row[i])).collect(),
                ..seq.clone()
            })
            .collect();
        Ok(Dataset {
            feature_names: keep.iter().map(|&i| self.feature_names[i].clone()).collect(),
            sequences,
            ..self.clone_header()
        })
    }

    /// The distinct feature groups in order of first appearance: each feature name's prefix up to and including its
    /// first `_` (`gaze_x` -> `gaze_`); a name without `_` is a group of its own (`f3` -> `f3`).
    pub fn feature_groups(&self) -> Vec<String> {
        let mut groups: Vec<String> = Vec::new();
        for name in &self.feature_names {
            let group = match name.find('_') {
                Some(i) => &name[..=i],
                None => name.as_str(),
            };
            if !groups.iter().any(|g| g == group) {
                groups.push(group.to_string());
            }
        }
        groups
    }

    /// A copy with the one-hot encoding of each frame's label as observed ([`Sequence::observed_labels`]) appended as
    /// features named `label_<name>`, one per label name in id order (useful as decoder input or to check a pipeline
    /// can learn from the labels).
    pub fn with_label_onehot(&self) -> Dataset {
        let f = self.num_features();
        let k = self.label_names.len();
        let sequences = self
            .sequences
            .iter()
            .map(|seq| {
                let mut features = Vec::with_capacity(seq.len() * (f + k));
                for (t, &label) in seq.observed_labels().iter().enumerate() {
                    // `get` rather than indexing: an inconsistent data set yields short rows, not a panic.
                    features.extend_from_slice(seq.features.get(t * f..(t + 1) * f).unwrap_or_default());
                    features.extend((0..k).map(|j| if j == usize::from(label) { 1.0 } else { 0.0 }));
                }
                Sequence { features, ..seq.clone() }
            })
            .collect();
        let mut feature_names = self.feature_names.clone();
        feature_names.extend(self.label_names.iter().map(|n| Dataset::label_column(n)));
        Dataset { feature_names, sequences, ..self.clone_header() }
    }

    /// The name of label `name`'s one-hot column, as [`Dataset::with_label_onehot`] appends it.
    pub fn label_column(name: &str) -> String {
        format!("label_{name}")
    }

    /// The data set of the sequences `seqs` (indices, in that order), with the same header.
    ///
    /// # Panics
    /// If an index is out of range.
    pub fn subset(&self, seqs: &[usize]) -> Dataset {
        Dataset { sequences: seqs.iter().map(|&s| self.sequences[s].clone()).collect(), ..self.clone_header() }
    }

    /// The distinct group names of the sequences that have one, sorted.
    pub fn groups(&self) -> Vec<String> {
        let set: BTreeSet<&str> = self.sequences.iter().filter_map(|s| s.group.as_deref()).collect();
        set.into_iter().map(str::to_string).collect()
    }

    /// The test sequences (indices into [`Dataset::sequences`], ascending) of each of `k` cross-validation folds.
    ///
    /// When every sequence has a group (the subject), folds are by group so no subject is in both training and test
    /// data: the sorted group names are dealt round-robin to the folds (4 subjects and `k = 4` give one subject per
    /// fold), `k` must not exceed the number of groups, and `seed` is not used. Otherwise the sequence indices are
    /// shuffled with `seed` and cut into `k` parts whose sizes differ by at most one (the first parts get the extra
    /// sequences); `k` must not exceed the number of sequences.
    pub fn folds(&self, k: usize, seed: u64) -> Result<Vec<Vec<usize>>, DataError> {
        if k == 0 {
            return Err(DataError::new("the number of folds must be at least 1"));
        }
        let n = self.sequences.len();
        if self.sequences.iter().all(|s| s.group.is_some()) && n > 0 {
            let groups = self.groups();
            if k > groups.len() {
                return Err(DataError::new(format!(
                    "{k} folds requested but the data set has only {} groups ({})",
                    groups.len(),
                    groups.join(", ")
                )));
            }
            let mut folds = vec![Vec::new(); k];
            for (i, seq) in self.sequences.iter().enumerate() {
                let g = groups.binary_search_by(|g| g.as_str().cmp(seq.group.as_deref().unwrap_or_default()));
                folds[g.unwrap_or_default() % k].push(i);
            }
            return Ok(folds);
        }
        if k > n {
            return Err(DataError::new(format!("{k} folds requested but the data set has only {n} sequences")));
        }
        let mut order: Vec<usize> = (0..n).collect();
        Rng::new(seed).shuffle(&mut order);
        let (base, extra) = (n / k, n % k);
        let mut folds = Vec::with_capacity(k);
        let mut start = 0;
        for j in 0..k {
            let size = base + usize::from(j < extra);
            let mut fold = order[start..start + size].to_vec();
            fold.sort_unstable();
            folds.push(fold);
            start += size;
        }
        Ok(folds)
    }

    /// The data set's name, rate, feature and label names without its sequences (for building derived sets).
    fn clone_header(&self) -> Dataset {
        Dataset {
            name: self.name.clone(),
            step: self.step,
            feature_names: self.feature_names.clone(),
            label_names: self.label_names.clone(),
            sequences: Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::Step;

    fn seq(id: &str, group: Option<&str>, features: &[f32], labels: &[u16]) -> Sequence {
        Sequence {
            id: id.into(),
            group: group.map(Into::into),
            features: features.to_vec(),
            labels: labels.to_vec(),
            observed: None,
        }
    }

    fn small() -> Dataset {
        Dataset {
            name: "small".into(),
            step: crate::data::Step::frames(5.0),
            feature_names: vec!["gaze_x".into(), "joint_a_x".into(), "gaze_y".into(), "f0".into()],
            label_names: vec!["reach".into(), "move".into()],
            sequences: vec![
                seq("a", Some("s1"), &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0], &[0, 1]),
                seq("b", Some("s2"), &[9.0, 10.0, 11.0, 12.0], &[1]),
            ],
        }
    }

    #[test]
    fn counts_and_label_lookup() {
        let ds = small();
        assert_eq!(ds.num_features(), 4);
        assert_eq!(ds.num_frames(), 3);
        assert_eq!(ds.label_id("move"), Some(1));
        assert_eq!(ds.label_id("eat"), None);
        ds.validate().unwrap();
    }

    #[test]
    fn validate_rejects_each_inconsistency() {
        let mut ds = small();
        ds.sequences[1].features.pop();
        assert!(ds.validate().unwrap_err().message.contains("3 feature values for 1 frames"));

        let mut ds = small();
        ds.sequences[0].labels[1] = 2;
        assert!(ds.validate().unwrap_err().message.contains("label id 2 out of range"));

        let mut ds = small();
        ds.sequences[0].observed = Some(vec![0]);
        assert!(ds.validate().unwrap_err().message.contains("observed labels for 1 of its"));
        let n = ds.sequences[0].len();
        ds.sequences[0].observed = Some(vec![9; n]);
        assert!(ds.validate().unwrap_err().message.contains("observed label id 9 out of range"));
        ds.sequences[0].observed = Some(vec![0; n]);
        ds.validate().unwrap();

        let mut ds = small();
        ds.sequences[0].features[6] = f32::NAN;
        let err = ds.validate().unwrap_err();
        assert_eq!(err.field.as_deref(), Some("gaze_y"));
        assert!(err.message.contains("sequence `a` frame 1"), "{err}");

        let mut ds = small();
        ds.sequences.clear();
        assert!(ds.validate().is_err());

        let mut ds = small();
        ds.sequences[1].id = "a".into();
        assert!(ds.validate().unwrap_err().message.contains("duplicate sequence id"));

        let mut ds = small();
        ds.feature_names[3] = "gaze_x".into();
        assert_eq!(ds.validate().unwrap_err().field.as_deref(), Some("gaze_x"));

        let mut ds = small();
        ds.step = Step::frames(0.0);
        assert!(ds.validate().is_err());
        ds.step = Step::Segment;
        ds.validate().unwrap();
    }

    #[test]
    fn select_features_keeps_matching_columns_in_order() {
        let ds = small().select_features(&["gaze_".into()]).unwrap();
        assert_eq!(ds.feature_names, ["gaze_x", "gaze_y"]);
        assert_eq!(ds.sequences[0].features, [1.0, 3.0, 5.0, 7.0]);
        assert_eq!(ds.sequences[1].features, [9.0, 11.0]);
        assert_eq!(ds.sequences[0].labels, [0, 1]);
        let ds = small().select_features(&["f".into(), "joint_".into()]).unwrap();
        assert_eq!(ds.feature_names, ["joint_a_x", "f0"]);
        assert_eq!(ds.sequences[1].features, [10.0, 12.0]);
        let err = small().select_features(&["gaze_".into(), "skel_".into()]).unwrap_err();
        assert_eq!(err.message, "no feature column starts with `skel_` (the data's 3 groups: gaze_, joint_, f0)");
        assert!(small().select_features(&[]).is_err());
    }

    #[test]
    fn feature_groups_are_prefixes_through_first_underscore() {
        assert_eq!(small().feature_groups(), ["gaze_", "joint_", "f0"]);
    }

    #[test]
    fn label_onehot_appends_indicator_columns() {
        let ds = small().with_label_onehot();
        assert_eq!(ds.feature_names[4..], ["label_reach", "label_move"]);
        assert_eq!(ds.sequences[0].features, [1.0, 2.0, 3.0, 4.0, 1.0, 0.0, 5.0, 6.0, 7.0, 8.0, 0.0, 1.0]);
        assert_eq!(ds.sequences[1].features, [9.0, 10.0, 11.0, 12.0, 0.0, 1.0]);
        ds.validate().unwrap();
    }

    fn grouped(groups: &[Option<&str>]) -> Dataset {
        let mut ds = small();
        ds.sequences = groups.iter().enumerate().map(|(i, g)| seq(&format!("q{i}"), *g, &[0.0; 4], &[0])).collect();
        ds
    }

    #[test]
    fn folds_by_group_round_robin_in_sorted_order() {
        let ds = grouped(&[Some("s3"), Some("s1"), Some("s2"), Some("s1"), Some("s4"), Some("s3")]);
        assert_eq!(ds.groups(), ["s1", "s2", "s3", "s4"]);
        assert_eq!(ds.folds(4, 99).unwrap(), vec![vec![1, 3], vec![2], vec![0, 5], vec![4]]);
        // s1 and s3 to fold 0, s2 and s4 to fold 1; the seed is irrelevant.
        assert_eq!(ds.folds(2, 1).unwrap(), vec![vec![0, 1, 3, 5], vec![2, 4]]);
        assert_eq!(ds.folds(2, 1), ds.folds(2, 2));
        let err = ds.folds(5, 0).unwrap_err();
        assert!(err.message.contains("only 4 groups"), "{err}");
        assert!(ds.folds(0, 0).is_err());
    }

    #[test]
    fn folds_without_groups_are_a_seeded_near_equal_partition() {
        let ds = grouped(&[None, Some("s1"), None, None, None, None, None]);
        let folds = ds.folds(3, 7).unwrap();
        assert_eq!(folds.iter().map(Vec::len).collect::<Vec<_>>(), [3, 2, 2]);
        let mut all: Vec<usize> = folds.concat();
        all.sort_unstable();
        assert_eq!(all, (0..7).collect::<Vec<_>>());
        assert_eq!(folds, ds.folds(3, 7).unwrap());
        // The partition is exactly the shuffle of 0..7 with seed 7, cut 3/2/2.
        let mut order: Vec<usize> = (0..7).collect();
        Rng::new(7).shuffle(&mut order);
        let mut first = order[..3].to_vec();
        first.sort_unstable();
        assert_eq!(folds[0], first);
        assert!((0..20).any(|s| ds.folds(3, s).unwrap() != folds), "the seed must matter");
        assert!(ds.folds(8, 0).is_err());
    }
}
