//! Named feature sets: which blocks of columns a model reads, and which of them are pooled over their slots on the
//! host, so that an input too wide for the controller (CAD-120's 7 530 segment features) becomes one it holds.
//!
//! Columns are named `<family><slot>_<index>` (`obj3_17`: object slot 3, feature 17) or `<family>_<index>`
//! (`skel_5`). A set is a `+`-separated list of items:
//! - `family`: every column of the family, slots and indices in the data's order (`skel`, `obj`);
//! - `max(family)` / `mean(family)`: one column per index, `<family>max_<index>` (or `mean`), the maximum (or mean) of
//!   that index over the family's slots, in index order. On binary features the maximum says "some object has it",
//!   the mean "the fraction of the slots that have it" (empty slots count as zeros).
//!
//! The named sets, on CAD-120 segment data as `../shared/data/cad120-real/segments.csv` holds it (0-based names, all
//! four blocks; the release's own folder read by `--cad120-segments` gives only the skeleton and the objects, with
//! 1-based names, so `skeleton` and `skeleton+objects` work on it and `paper` does not, and a model trained on one
//! of the two sources does not read the other):
//!
//! | name | spec | columns |
//! |---|---|---|
//! | `skeleton` | `skel` | the human's 630 skeleton features |
//! | `skeleton+objects` | `skel+max(obj)` | 630 + 180: the skeleton, and each object feature pooled over the 5 slots |
//! | `paper` | `skel+max(obj)+max(skelobj)+max(objobj)` | 630 + 180 + 400 + 200 = 1 410 |
//!
//! `paper` is the closest reconstruction of the authors' inputs from the released blocks: their human input (790
//! values) is the skeleton plus 160 temporal features, each of their 5 object slots (1 020 values) the object's
//! features, its relations to the human and to the other objects, and temporal features. The temporal features
//! (human and object: how a segment relates to the one before) are not in the released segment features, so they
//! are missing here; and the 5 object slots are pooled into one (the controller reads at most 4 096 columns, and a
//! 5-slot input would exceed the blob budget many times over).
//!
//! Blob sizes with the column names (`host-trainer/tests/feature_sets.rs` checks them against the controller's
//! budgets, f32 <= 256 KiB and int8 <= 64 KiB): `skeleton` and `skeleton+objects` fit at the default E = 50, H = 20
//! (`skeleton+objects`: 206 KB f32, 61 KB int8); `paper` fits at E <= 20 with H = 10 (its 1 410 names take 18 KB).
//!
//! The set is stored in the model's recipe, so `evaluate`, `predict` and a controller's front end build the same
//! columns from the same raw blocks.

use super::{DataError, Dataset, Sequence};
use std::collections::BTreeMap;
use std::fmt;

/// How an item's slots are combined.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pool {
    /// The maximum over the slots.
    Max,
    /// The mean over the slots (empty slots count as zeros).
    Mean,
}

impl Pool {
    fn name(self) -> &'static str {
        match self {
            Pool::Max => "max",
            Pool::Mean => "mean",
        }
    }
}

/// One item of a feature set: a family of columns, whole or pooled over its slots.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Item {
    /// The family (`skel`, `obj`, `objobj`, `skelobj`).
    pub family: String,
    /// `None`: every column as it is.
    pub pool: Option<Pool>,
}

/// A feature set: the items in order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FeatureSet {
    /// The items.
    pub items: Vec<Item>,
}

/// The named feature sets: (name, spec, what it is).
pub const NAMED: [(&str, &str, &str); 3] = [
    ("skeleton", "skel", "the human's skeleton features"),
    ("skeleton+objects", "skel+max(obj)", "the skeleton and the object features pooled over the object slots"),
    (
        "paper",
        "skel+max(obj)+max(skelobj)+max(objobj)",
        "the closest reconstruction of the paper's inputs: skeleton, objects, human-object and object-object \
         relations, pooled over the objects (the temporal features are missing)",
    ),
];

/// A column name's family, slot and index: `obj3_17` -> (`obj`, Some(3), 17), `skel_5` -> (`skel`, None, 5).
fn split(name: &str) -> Option<(&str, Option<u32>, u32)> {
    let (head, index) = name.rsplit_once('_')?;
    let index: u32 = index.parse().ok()?;
    let digits = head.len() - head.bytes().rev().take_while(u8::is_ascii_digit).count();
    let (family, slot) = head.split_at(digits);
    if family.is_empty() || !family.bytes().all(|b| b.is_ascii_lowercase()) {
        return None;
    }
    let slot = if slot.is_empty() { None } else { Some(slot.parse().ok()?) };
    Some((family, slot, index))
}

impl FeatureSet {
    /// A named set (`skeleton`, ...) or a spec (`skel+max(obj)`).
    pub fn parse(text: &str) -> Result<FeatureSet, String> {
        let spec = NAMED.iter().find(|(n, _, _)| *n == text).map_or(text, |(_, s, _)| s);
        let mut items = Vec::new();
        for part in spec.split('+') {
            let part = part.trim();
            let (family, pool) = match part.split_once('(') {
                Some((f, rest)) => {
                    let inner = rest.strip_suffix(')').ok_or_else(|| format!("`{part}`: a `)` is missing"))?;
                    let pool = match f {
                        "max" => Pool::Max,
                        "mean" => Pool::Mean,
                        other => return Err(format!("`{part}`: unknown pooling `{other}` (max or mean)")),
                    };
                    (inner.trim(), Some(pool))
                }
                None => (part, None),
            };
            if family.is_empty() || !family.bytes().all(|b| b.is_ascii_lowercase()) {
                let names: Vec<&str> = NAMED.iter().map(|(n, _, _)| *n).collect();
                return Err(format!(
                    "`{part}` is neither a named set ({}) nor an item `family`, `max(family)` or `mean(family)`",
                    names.join(", ")
                ));
            }
            let item = Item { family: family.to_string(), pool };
            if items.contains(&item) {
                return Err(format!("`{part}` is given twice"));
            }
            items.push(item);
        }
        Ok(FeatureSet { items })
    }

    /// The columns of `ds` this set builds, and the data set with exactly those columns. Refused when an item's
    /// family has no column in `ds`, or a pooled family's slots do not all have the same indices.
    pub fn apply(&self, ds: &Dataset) -> Result<Dataset, DataError> {
        // Family -> index -> the columns of that index, one per slot in the data's order.
        let mut families: BTreeMap<&str, BTreeMap<u32, Vec<usize>>> = BTreeMap::new();
        let mut order: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
        for (c, name) in ds.feature_names.iter().enumerate() {
            if let Some((family, _slot, index)) = split(name) {
                families.entry(family).or_default().entry(index).or_default().push(c);
                order.entry(family).or_default().push(c);
            }
        }
        let known = || {
            let names = families.keys().copied().collect::<Vec<_>>().join(", ");
            if names.is_empty() {
                "none: no column is named `<family><slot>_<index>` or `<family>_<index>`".into()
            } else {
                names
            }
        };
        // Each output column: the input columns it reads and how.
        let mut plan: Vec<(String, Vec<usize>, Option<Pool>)> = Vec::new();
        for item in &self.items {
            let Some(by_index) = families.get(item.family.as_str()) else {
                return Err(DataError::new(format!(
                    "feature set `{self}`: no column of family `{}` (the data's families: {})",
                    item.family,
                    known()
                )));
            };
            match item.pool {
                None => plan
                    .extend(order[item.family.as_str()].iter().map(|&c| (ds.feature_names[c].clone(), vec![c], None))),
                Some(pool) => {
                    let slots = by_index.values().next().map_or(0, Vec::len);
                    for (index, cols) in by_index {
                        if cols.len() != slots {
                            return Err(DataError::new(format!(
                                "feature set `{self}`: family `{}` has {} slots of feature {index} but {slots} of others",
                                item.family,
                                cols.len()
                            )));
                        }
                        let name = format!("{}{}_{index}", item.family, pool.name());
                        plan.push((name, cols.clone(), Some(pool)));
                    }
                }
            }
        }
        let f = ds.num_features();
        let sequences = ds
            .sequences
            .iter()
            .map(|seq| {
                let mut features = Vec::with_capacity(seq.len() * plan.len());
                for row in seq.features.chunks_exact(f.max(1)) {
                    features.extend(plan.iter().map(|(_, cols, pool)| match pool {
                        None => row[cols[0]],
                        // The same order of operations everywhere: left to right over the slots.
                        Some(Pool::Max) => cols.iter().map(|&c| row[c]).fold(f32::NEG_INFINITY, f32::max),
                        Some(Pool::Mean) => cols.iter().map(|&c| row[c]).sum::<f32>() / cols.len() as f32,
                    }));
                }
                Sequence { features, ..seq.clone() }
            })
            .collect();
        Ok(Dataset {
            name: ds.name.clone(),
            step: ds.step,
            feature_names: plan.into_iter().map(|(n, _, _)| n).collect(),
            label_names: ds.label_names.clone(),
            sequences,
        })
    }
}

impl fmt::Display for FeatureSet {
    /// The canonical spec (`skel+max(obj)`), as stored in a model's recipe.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, item) in self.items.iter().enumerate() {
            if i > 0 {
                f.write_str("+")?;
            }
            match item.pool {
                None => f.write_str(&item.family)?,
                Some(p) => write!(f, "{}({})", p.name(), item.family)?,
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two frames of a CAD-120-like layout: 2 object slots of 3 features, a skeleton of 2, one pair of 2.
    fn data() -> Dataset {
        let mut names = Vec::new();
        for k in 0..2 {
            names.extend((0..3).map(|i| format!("obj{k}_{i}")));
        }
        names.extend((0..2).map(|i| format!("skel_{i}")));
        names.extend((0..2).map(|i| format!("objobj0_{i}")));
        #[rustfmt::skip]
        let features = vec![
            1.0, 0.0, 0.0,  0.0, 0.0, 1.0,  0.5, 0.25,  1.0, 0.0,
            0.0, 0.0, 0.0,  1.0, 1.0, 1.0,  0.75, 0.0,  0.0, 1.0,
        ];
        Dataset {
            name: "t".into(),
            step: crate::data::Step::Segment,
            feature_names: names,
            label_names: vec!["a".into()],
            sequences: vec![Sequence { id: "v".into(), group: None, features, labels: vec![0, 0], observed: None }],
        }
    }

    #[test]
    fn named_sets_and_specs_parse_to_the_same_items() {
        let p = FeatureSet::parse("paper").unwrap();
        assert_eq!(p.to_string(), "skel+max(obj)+max(skelobj)+max(objobj)");
        assert_eq!(FeatureSet::parse("skeleton+objects").unwrap(), FeatureSet::parse("skel + max(obj)").unwrap());
        assert!(FeatureSet::parse("skel+skel").unwrap_err().contains("twice"));
        assert!(FeatureSet::parse("median(obj)").unwrap_err().contains("unknown pooling"));
        assert!(FeatureSet::parse("max(obj").unwrap_err().contains("`)` is missing"));
        assert!(FeatureSet::parse("Skel").unwrap_err().contains("neither a named set"));
        assert_eq!(split("obj3_17"), Some(("obj", Some(3), 17)));
        assert_eq!(split("skel_5"), Some(("skel", None, 5)));
        assert_eq!(split("objobj12_0"), Some(("objobj", Some(12), 0)));
        assert_eq!(split("f3"), None);
    }

    #[test]
    fn pooling_by_hand() {
        let out = FeatureSet::parse("skel+max(obj)+mean(obj)").unwrap().apply(&data()).unwrap();
        assert_eq!(
            out.feature_names,
            ["skel_0", "skel_1", "objmax_0", "objmax_1", "objmax_2", "objmean_0", "objmean_1", "objmean_2"]
        );
        #[rustfmt::skip]
        let want = [
            0.5, 0.25,  1.0, 0.0, 1.0,  0.5, 0.0, 0.5,
            0.75, 0.0,  1.0, 1.0, 1.0,  0.5, 0.5, 0.5,
        ];
        assert_eq!(out.sequences[0].features, want);
        let whole = FeatureSet::parse("obj").unwrap().apply(&data()).unwrap();
        assert_eq!(whole.feature_names, ["obj0_0", "obj0_1", "obj0_2", "obj1_0", "obj1_1", "obj1_2"]);
        let e = FeatureSet::parse("skelobj").unwrap().apply(&data()).unwrap_err();
        assert!(e.message.contains("no column of family `skelobj` (the data's families: obj, objobj, skel)"), "{e}");
    }
}
