//! What a model means, carried in its blob's sections (`predictor_core::format::sections`): the label names in id
//! order, the feature columns, the recipe that builds the columns from the data, and the training record. And the
//! one place where data meets a model: [`ModelMeta::conform`] matches a data set's labels and feature columns to
//! the model's by name, so a file whose labels or columns come in another order gives the same predictions, and one
//! whose labels or columns the model does not know is refused before any work.

use crate::data::{Dataset, Sequence};
use crate::error::AppError;
use crate::train::TrainConfig;
use predictor_core::format::{Blob, SectionKind, feature_hash};
use predictor_core::host::{
    SectionRef, features_body_len, labels_body_len, write_features_body, write_features_hash_body, write_labels_body,
};
use predictor_core::{Dims, ModelKind};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// The name the host gives the END action (the last id of a model with END).
pub const END_NAME: &str = "END";

/// A model's feature columns as its blob records them.
#[derive(Clone, Debug, PartialEq)]
pub struct FeatureMeta {
    /// The number of columns, F.
    pub count: u16,
    /// `predictor_core::format::feature_hash` of the names.
    pub hash: u64,
    /// The names, when the blob carries them.
    pub names: Option<Vec<String>>,
}

/// How the feature columns were built from the data source: enough to build them again at evaluation.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Recipe {
    /// The data source the model was trained on (`csv`, `builtin:cad120-like`, `cad120-segments`, ...).
    pub source: String,
    /// The frame rate of the data in Hz; `None` when its steps are segments (which have no rate).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rate_hz: Option<f32>,
    /// The `--features` prefixes that selected the columns (empty: every column).
    pub select_prefixes: Vec<String>,
    /// Whether the one-hot of each frame's label was appended as columns `label_<name>` (`--label-onehot`).
    pub label_onehot: bool,
    /// The feature set that built the columns from the data's blocks (`--feature-set`, canonical spec such as
    /// `skel+max(obj)`; [`crate::data::feature_set`]), applied after the prefixes and before the label one-hot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub feature_set: Option<String>,
    /// Fields this host does not know (another version's), kept as they are.
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

/// Everything a blob says about the model beyond its weights.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ModelMeta {
    /// The label names in id order, END's last when the model has END.
    pub labels: Option<Vec<String>>,
    /// The feature columns.
    pub features: Option<FeatureMeta>,
    /// The recipe of the feature columns.
    pub recipe: Option<Recipe>,
    /// The training record (JSON text: the configuration and the data's fingerprint).
    pub training: Option<String>,
    /// The probabilities' temperature, which the core applies (`train --temperature` sets it; kept by `quantize`,
    /// `upgrade`, `export` and `import`).
    pub temperature: Option<f32>,
    /// Sections of kinds this host does not interpret (kind code, body), kept as they are.
    pub other: Vec<(u16, Vec<u8>)>,
}

/// Refuses, before training, a data set the model could not name: a label called like the END action (`END`) in a
/// data set for an anticipation model (which always has END; `source` names the data).
pub fn check_trainable(ds: &Dataset, kind: ModelKind, source: &str) -> Result<(), AppError> {
    if kind == ModelKind::Anticipation && ds.label_names.iter().any(|n| n == END_NAME) {
        return Err(AppError::Input(format!(
            "{source} has a label named `{END_NAME}`, the name the model gives its END action (the end of a \
             sequence): rename that label"
        )));
    }
    Ok(())
}

impl ModelMeta {
    /// The metadata of a model trained on `ds` (labels from the data, END appended for an anticipation model with
    /// END; the feature columns with their names), with the recipe and the training record.
    pub fn for_training(ds: &Dataset, dims: &Dims, recipe: Recipe, cfg: &TrainConfig) -> ModelMeta {
        let mut labels = ds.label_names.clone();
        if dims.kind == ModelKind::Anticipation && dims.has_end {
            labels.push(END_NAME.to_string());
        }
        ModelMeta {
            labels: Some(labels),
            features: Some(FeatureMeta::named(&ds.feature_names)),
            recipe: Some(recipe),
            training: Some(training_record(cfg, ds)),
            temperature: None,
            other: Vec::new(),
        }
    }

    /// Reads the sections of a checked blob.
    pub fn from_blob(blob: &Blob<'_>) -> ModelMeta {
        // A recipe in another shape than this host's (another tool's) is not interpreted: it is kept byte for byte
        // among the other sections.
        let recipe: Option<Recipe> = blob.recipe().and_then(|r| serde_json::from_str(r).ok());
        let kept = |kind: u16| match SectionKind::from_code(kind) {
            None => true,
            Some(SectionKind::Recipe) => recipe.is_none(),
            Some(_) => false,
        };
        ModelMeta {
            labels: blob.labels().map(|n| n.map(str::to_string).collect()),
            features: blob.features().map(|f| FeatureMeta {
                count: f.count,
                hash: f.hash,
                names: f.names.map(|n| n.map(str::to_string).collect()),
            }),
            training: blob.training().map(str::to_string),
            temperature: blob.temperature(),
            other: blob.sections().filter(|s| kept(s.kind)).map(|s| (s.kind, s.body.to_vec())).collect(),
            recipe,
        }
    }

    /// The section bodies, in the order they are written: labels, features, recipe, training, temperature, then the
    /// others. Names that the format cannot hold (empty, over 65 535 bytes) are an error.
    pub fn section_bodies(&self) -> Result<Vec<(u16, Vec<u8>)>, AppError> {
        let bad = |e: predictor_core::Error| AppError::Capacity(format!("cannot write the model's sections: {e}"));
        let mut out = Vec::new();
        if let Some(labels) = &self.labels {
            let mut b = vec![0u8; labels_body_len(labels)];
            write_labels_body(labels, &mut b).map_err(bad)?;
            out.push((SectionKind::Labels.code(), b));
        }
        if let Some(f) = &self.features {
            let b = match &f.names {
                Some(names) => {
                    let mut b = vec![0u8; features_body_len(names, true)];
                    write_features_body(names, true, &mut b).map_err(bad)?;
                    b
                }
                None => {
                    let mut b = vec![0u8; features_body_len::<&str>(&[], false)];
                    write_features_hash_body(f.count, f.hash, &mut b).map_err(bad)?;
                    b
                }
            };
            out.push((SectionKind::Features.code(), b));
        }
        if let Some(r) = &self.recipe {
            let text = serde_json::to_string(r).map_err(|e| AppError::Capacity(format!("recipe: {e}")))?;
            out.push((SectionKind::Recipe.code(), text.into_bytes()));
        }
        if let Some(t) = &self.training {
            out.push((SectionKind::Training.code(), t.clone().into_bytes()));
        }
        if let Some(t) = self.temperature {
            out.push((SectionKind::Temperature.code(), t.to_le_bytes().to_vec()));
        }
        out.extend(self.other.iter().cloned());
        Ok(out)
    }

    /// The real (non-END) label names of a model of `dims`, when the blob names its labels.
    pub fn real_labels(&self, dims: &Dims) -> Option<&[String]> {
        let labels = self.labels.as_deref()?;
        Some(if dims.kind == ModelKind::Anticipation && dims.has_end {
            labels.split_last().map_or(labels, |(_, rest)| rest)
        } else {
            labels
        })
    }

    /// The name of action (or intention) `id`: the model's own, else `#id`.
    pub fn label_name(&self, id: usize) -> String {
        self.labels.as_ref().and_then(|l| l.get(id)).cloned().unwrap_or_else(|| format!("#{id}"))
    }

    /// `ds` as the model of `dims` reads it: labels renumbered to the model's ids by name (the same set in another
    /// order, or a subset), feature columns picked and ordered by the model's names (after the recipe's label
    /// one-hot when the data lacks those columns). Refused, in one line naming `source` (the data) and `model` (the
    /// blob), when a label or a column is unknown or missing, when the data's labels are integer ids without names,
    /// or when the model names no labels.
    pub fn conform(&self, ds: &Dataset, dims: &Dims, source: &str, model: &str) -> Result<Dataset, AppError> {
        let usage = |m: String| AppError::Input(m);
        // The indexing below relies on the data set's invariants; a data set that breaks them is refused, not a panic.
        ds.validate().map_err(|e| usage(format!("{source}: {e}")))?;
        let Some(model_labels) = self.real_labels(dims) else {
            return Err(usage(format!(
                "{model} carries no label names, so the data's labels cannot be matched to its actions: add them \
                 with `anticipate upgrade {model} NEW --labels a,b,...` (in id order{})",
                if dims.has_end { ", END last" } else { "" }
            )));
        };
        let is_id = |n: &str| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit());
        if ds.label_names.iter().all(|n| is_id(n)) && !model_labels.iter().all(|n| is_id(n)) {
            return Err(usage(format!(
                "the labels of {source} are integer ids without names ({}); name them in id order with \
                 --labels a,b,... (the model's: {})",
                ellipsis(&ds.label_names, 8),
                ellipsis(model_labels, 8)
            )));
        }
        let index: HashMap<&str, u16> = model_labels.iter().enumerate().map(|(i, n)| (n.as_str(), i as u16)).collect();
        let mut map = Vec::with_capacity(ds.label_names.len());
        for name in &ds.label_names {
            match index.get(name.as_str()) {
                Some(&id) => map.push(id),
                None => {
                    return Err(usage(format!(
                        "label `{name}` of {source} is not one of the labels of {model} ({})",
                        ellipsis(model_labels, 20)
                    )));
                }
            }
        }
        let mut out = Dataset {
            label_names: model_labels.to_vec(),
            sequences: ds
                .sequences
                .iter()
                .map(|s| {
                    let renumber = |ls: &[u16]| ls.iter().map(|&l| map[usize::from(l)]).collect::<Vec<u16>>();
                    Sequence { labels: renumber(&s.labels), observed: s.observed.as_deref().map(renumber), ..s.clone() }
                })
                .collect(),
            ..ds.clone()
        };
        let f = usize::from(dims.features);
        // Columns the model reads that the data lacks are built as the recipe built them: the feature set from the
        // raw blocks (a model trained on pooled objects reads `objmax_*`, which raw segment data does not have).
        let wants_onehot = self.recipe.as_ref().is_some_and(|r| r.label_onehot);
        // The label columns the one-hot below will add: a model known only by its column count counts them too.
        let onehot_columns = |out: &Dataset| {
            if wants_onehot && !out.feature_names.iter().any(|n| n.starts_with("label_")) {
                out.label_names.len()
            } else {
                0
            }
        };
        let lacks = |out: &Dataset| match self.features.as_ref().and_then(|f| f.names.as_ref()) {
            Some(names) => names.iter().any(|n| !n.starts_with("label_") && !out.feature_names.contains(n)),
            None => out.num_features() + onehot_columns(out) != f,
        };
        if let Some(spec) = self.recipe.as_ref().and_then(|r| r.feature_set.as_deref())
            && lacks(&out)
        {
            let set = crate::data::FeatureSet::parse(spec)
                .map_err(|e| usage(format!("{model}: its recipe's feature set `{spec}` does not parse: {e}")))?;
            out = set.apply(&out).map_err(|e| usage(format!("{source}: {} (as {model} reads it)", e.message)))?;
        }
        if wants_onehot && !out.feature_names.iter().any(|n| n.starts_with("label_")) {
            out = out.with_label_onehot();
        }
        let Some(features) = &self.features else {
            // A blob without a features section: the columns are taken as they come, by count.
            return check_count(out, f, source, model);
        };
        let Some(names) = &features.names else {
            let out = check_count(out, f, source, model)?;
            if feature_hash(out.feature_names.iter().map(String::as_str)) != features.hash {
                return Err(usage(format!(
                    "the {f} feature columns of {source} are not the ones {model} was trained on (their names' hash \
                     differs, and the model carries no names to match them by)"
                )));
            }
            return Ok(out);
        };
        // The core does not check a blob's feature names for repeats (a controller's load would pay for it): a
        // repeated name would feed one data column twice.
        let mut model_columns = std::collections::HashSet::with_capacity(names.len());
        if let Some(n) = names.iter().find(|n| !model_columns.insert(n.as_str())) {
            return Err(usage(format!("{model} names two feature columns `{n}`: it is not a usable model")));
        }
        let mut columns: HashMap<&str, usize> = HashMap::with_capacity(out.feature_names.len());
        for (i, n) in out.feature_names.iter().enumerate() {
            if columns.insert(n.as_str(), i).is_some() {
                return Err(usage(format!("{source} has two feature columns named `{n}`")));
            }
        }
        let missing: Vec<String> = names.iter().filter(|n| !columns.contains_key(n.as_str())).cloned().collect();
        if !missing.is_empty() {
            return Err(usage(format!(
                "{source} lacks {} of the {} feature columns {model} reads: {}",
                missing.len(),
                names.len(),
                ellipsis(&missing, 8)
            )));
        }
        let pick: Vec<usize> = names.iter().map(|n| columns[n.as_str()]).collect();
        let identity = pick.len() == out.feature_names.len() && pick.iter().enumerate().all(|(i, &c)| i == c);
        if identity {
            return Ok(out);
        }
        let width = out.feature_names.len();
        for s in &mut out.sequences {
            let mut picked = Vec::with_capacity(s.len() * pick.len());
            for t in 0..s.len() {
                let row = &s.features[t * width..(t + 1) * width];
                picked.extend(pick.iter().map(|&c| row[c]));
            }
            s.features = picked;
        }
        out.feature_names = names.clone();
        Ok(out)
    }
}

/// A name given in a comma-separated command-line list, without the spaces around it (clap's value parser for the
/// name lists of `upgrade` and `import`, so `a, b` means what it means to `--labels` of the data options).
pub fn trimmed_name(text: &str) -> Result<String, String> {
    Ok(text.trim().to_string())
}

/// The label list of a model of `dims` from `names` given in id order: V names, or, for an anticipation model with
/// END, V - 1 names with END's name ([`END_NAME`]) appended. Another count, an empty or repeated name, or a name over
/// 65 535 bytes is refused with a message that says what was expected (the caller prefixes where the names came from).
pub fn label_list(dims: &Dims, names: &[String]) -> Result<Vec<String>, String> {
    let v = usize::from(dims.vocab);
    let with_end = dims.kind == ModelKind::Anticipation && dims.has_end;
    let mut out = names.to_vec();
    if with_end && names.len() + 1 == v {
        out.push(END_NAME.to_string());
    } else if with_end && names.len() == v && names.last().map(String::as_str) != Some(END_NAME) {
        return Err(format!(
            "the last of {v} label names is END's and must be `{END_NAME}` (or give the {} others and END is appended)",
            v - 1
        ));
    } else if names.len() != v {
        return Err(if with_end {
            format!(
                "{} label names for a model of V = {v} actions with END: give {} in id order (END is appended) or all \
                 {v} (END's last)",
                names.len(),
                v - 1
            )
        } else {
            let what = if dims.kind == ModelKind::Anticipation { "actions" } else { "intentions" };
            format!("{} label names for a model of V = {v} {what}: give {v} in id order", names.len())
        });
    }
    check_names(&out, "label")?;
    Ok(out)
}

/// The feature record of a model of `dims` from the names of its F columns in order. Another count, an empty or
/// repeated name, or a name over 65 535 bytes is refused with a message that says what was expected.
pub fn feature_list(dims: &Dims, names: &[String]) -> Result<FeatureMeta, String> {
    let f = usize::from(dims.features);
    if names.len() != f {
        return Err(format!("{} feature column names for a model of F = {f} columns: give {f} in order", names.len()));
    }
    check_names(names, "feature column")?;
    Ok(FeatureMeta::named(names))
}

/// Refuses an empty name, one the format cannot hold (over 65 535 bytes) and a repeated one.
fn check_names(names: &[String], what: &str) -> Result<(), String> {
    let mut seen = std::collections::HashSet::with_capacity(names.len());
    for (i, n) in names.iter().enumerate() {
        if n.is_empty() {
            return Err(format!("{what} name {} of {} is empty", i + 1, names.len()));
        }
        if n.len() > usize::from(u16::MAX) {
            return Err(format!("{what} name {} is {} bytes long, more than the 65535 a blob holds", i + 1, n.len()));
        }
        if !seen.insert(n.as_str()) {
            return Err(format!("{what} name `{n}` appears twice"));
        }
    }
    Ok(())
}

impl FeatureMeta {
    /// The record of named columns.
    pub fn named(names: &[String]) -> FeatureMeta {
        FeatureMeta {
            count: names.len().min(usize::from(u16::MAX)) as u16,
            hash: feature_hash(names.iter().map(String::as_str)),
            names: Some(names.to_vec()),
        }
    }
}

/// Refuses a data set whose column count is not the model's.
fn check_count(ds: Dataset, f: usize, source: &str, model: &str) -> Result<Dataset, AppError> {
    if ds.num_features() != f {
        return Err(AppError::Input(format!("{model} reads {f} feature columns, {source} has {}", ds.num_features())));
    }
    Ok(ds)
}

/// At most `n` names, comma-separated, then how many more (for messages and reports).
pub fn ellipsis(names: &[String], n: usize) -> String {
    let shown: Vec<&str> = names.iter().take(n).map(String::as_str).collect();
    if names.len() > n { format!("{}, ... ({} more)", shown.join(", "), names.len() - n) } else { shown.join(", ") }
}

/// FNV-1a (64-bit) of a data set's content: every sequence's id, group, labels (by name) and feature bits, and the
/// feature names. The same data in the same order gives the same fingerprint.
pub fn data_fingerprint(ds: &Dataset) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    };
    for n in &ds.feature_names {
        eat(n.as_bytes());
        eat(&[0]);
    }
    for s in &ds.sequences {
        eat(s.id.as_bytes());
        eat(&[0]);
        eat(s.group.as_deref().unwrap_or("").as_bytes());
        eat(&[0]);
        for &l in &s.labels {
            eat(ds.label_names.get(usize::from(l)).map_or(&b""[..], |n| n.as_bytes()));
            eat(&[0]);
        }
        for x in &s.features {
            eat(&x.to_bits().to_le_bytes());
        }
    }
    h
}

/// The training record: the configuration and the data's fingerprint, as JSON.
pub fn training_record(cfg: &TrainConfig, ds: &Dataset) -> String {
    let record = serde_json::json!({
        "tool": format!("anticipate {}", env!("CARGO_PKG_VERSION")),
        "config": {
            "embed": cfg.embed,
            "hidden": cfg.hidden,
            "activation": format!("{:?}", cfg.activation),
            "dropout": cfg.dropout,
            "window": cfg.window,
            "horizon": cfg.horizon,
            "batch": cfg.batch,
            "lr": cfg.lr,
            "beta1": cfg.beta1,
            "beta2": cfg.beta2,
            "adam_eps": cfg.adam_eps,
            "l2": cfg.l2,
            "clip": cfg.clip,
            "pytorch_bias_pair": cfg.pytorch_bias_pair,
            "max_epochs": cfg.max_epochs,
            "patience": cfg.patience,
            "val_fraction": cfg.val_fraction,
            "seed": cfg.seed,
            "decoder_input": format!("{:?}", cfg.decoder_input),
            "decoder_start": format!("{:?}", cfg.decoder_start),
            "val_free_running": cfg.val_free_running,
        },
        "data": {
            "name": ds.name,
            "sequences": ds.sequences.len(),
            "frames": ds.num_frames(),
            "features": ds.num_features(),
            "labels": ds.label_names.len(),
            "fingerprint": format!("{:016x}", data_fingerprint(ds)),
        },
    });
    record.to_string()
}

/// The section references of `bodies`, for the core's writers.
pub fn section_refs(bodies: &[(u16, Vec<u8>)]) -> Vec<SectionRef<'_>> {
    bodies.iter().map(|(kind, body)| SectionRef { kind: *kind, body }).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use predictor_core::{Activation, ContextMode, DecoderStart};

    fn dims(kind: ModelKind, features: u16, vocab: u16, has_end: bool) -> Dims {
        Dims {
            kind,
            features,
            embed: 4,
            hidden: 3,
            vocab,
            activation: Activation::Tanh,
            has_end,
            decoder_start: DecoderStart::StartToken,
            context: ContextMode::Window(2),
        }
    }

    fn names(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    /// Two sequences; frame `t` of sequence `k` has feature `j` equal to `100k + 10t + j`.
    fn data(labels: &[&str], features: &[&str], seqs: &[&[u16]]) -> Dataset {
        let f = features.len();
        Dataset {
            name: "hand".into(),
            step: crate::data::Step::frames(5.0),
            feature_names: names(features),
            label_names: names(labels),
            sequences: seqs
                .iter()
                .enumerate()
                .map(|(k, l)| Sequence {
                    id: format!("s{k}"),
                    group: None,
                    features: (0..l.len() * f).map(|i| (100 * k + 10 * (i / f) + i % f) as f32).collect(),
                    labels: l.to_vec(),
                    observed: None,
                })
                .collect(),
        }
    }

    fn meta(labels: Option<&[&str]>, features: Option<FeatureMeta>, onehot: bool) -> ModelMeta {
        ModelMeta {
            labels: labels.map(names),
            features,
            recipe: Some(Recipe { label_onehot: onehot, ..Recipe::default() }),
            ..ModelMeta::default()
        }
    }

    fn err(r: Result<Dataset, AppError>) -> String {
        match r {
            Ok(_) => panic!("conform accepted the data"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn labels_in_another_order_are_renumbered_by_name() {
        let m = meta(Some(&["a", "b", "c", END_NAME]), Some(FeatureMeta::named(&names(&["x", "y"]))), false);
        let ds = data(&["c", "a", "b"], &["x", "y"], &[&[0, 1, 2, 1], &[2, 2]]);
        let out = m.conform(&ds, &dims(ModelKind::Anticipation, 2, 4, true), "d.csv", "m.model").unwrap();
        assert_eq!(out.label_names, names(&["a", "b", "c"]));
        assert_eq!(out.sequences[0].labels, [2, 0, 1, 0]);
        assert_eq!(out.sequences[1].labels, [1, 1]);
        // The columns are the model's already: untouched.
        assert_eq!(out.feature_names, ds.feature_names);
        assert_eq!(out.sequences[0].features, ds.sequences[0].features);
        assert_eq!(out.sequences[1].id, "s1");
    }

    #[test]
    fn the_recipe_rebuilds_pooled_columns_and_the_onehot_also_for_a_model_known_by_hash() {
        // Trained on `skel+max(obj)` with the labels' one-hot: columns skel_0, objmax_0, label_a.
        let columns = names(&["skel_0", "objmax_0", "label_a"]);
        let recipe = Recipe { label_onehot: true, feature_set: Some("skel+max(obj)".into()), ..Recipe::default() };
        let d = dims(ModelKind::Anticipation, 3, 2, true);
        for features in [FeatureMeta::named(&columns), FeatureMeta { names: None, ..FeatureMeta::named(&columns) }] {
            let m = ModelMeta {
                labels: Some(names(&["a", END_NAME])),
                features: Some(features),
                recipe: Some(recipe.clone()),
                ..ModelMeta::default()
            };
            // Raw blocks: the set is applied, then the one-hot.
            let raw = data(&["a"], &["obj0_0", "obj1_0", "skel_0"], &[&[0, 0]]);
            let out = m.conform(&raw, &d, "d.csv", "m.model").unwrap();
            assert_eq!(out.feature_names, columns);
            // Frame t: obj0_0 = 10t, obj1_0 = 10t + 1, skel_0 = 10t + 2.
            assert_eq!(out.sequences[0].features, [2.0, 1.0, 1.0, 12.0, 11.0, 1.0]);
            // Data pooled already is read as it is, not pooled again.
            let pooled = data(&["a"], &["skel_0", "objmax_0"], &[&[0, 0]]);
            let out = m.conform(&pooled, &d, "d.csv", "m.model").unwrap();
            assert_eq!(out.feature_names, columns);
        }
    }

    #[test]
    fn a_subset_of_the_labels_takes_the_model_ids() {
        let m = meta(Some(&["a", "b", "c", END_NAME]), None, false);
        let ds = data(&["c", "b"], &["x"], &[&[0, 1, 0]]);
        let out = m.conform(&ds, &dims(ModelKind::Anticipation, 1, 4, true), "d.csv", "m.model").unwrap();
        assert_eq!(out.label_names, names(&["a", "b", "c"]));
        assert_eq!(out.sequences[0].labels, [2, 1, 2]);
        out.validate().unwrap();
    }

    #[test]
    fn an_intention_model_has_no_end_to_strip() {
        let m = meta(Some(&["p", "q"]), None, false);
        let ds = data(&["q", "p"], &["x"], &[&[0, 0, 1]]);
        let out = m.conform(&ds, &dims(ModelKind::Intention, 1, 2, false), "d.csv", "m.model").unwrap();
        assert_eq!(out.sequences[0].labels, [1, 1, 0]);
        let ds = data(&["END"], &["x"], &[&[0]]);
        let e = err(m.conform(&ds, &dims(ModelKind::Intention, 1, 2, false), "d.csv", "m.model"));
        assert!(e.contains("label `END` of d.csv"), "{e}");
    }

    #[test]
    fn feature_columns_are_picked_and_ordered_by_name() {
        let m = meta(Some(&["a", END_NAME]), Some(FeatureMeta::named(&names(&["z", "x"]))), false);
        let ds = data(&["a"], &["x", "y", "z"], &[&[0, 0], &[0]]);
        let out = m.conform(&ds, &dims(ModelKind::Anticipation, 2, 2, true), "d.csv", "m.model").unwrap();
        assert_eq!(out.feature_names, names(&["z", "x"]));
        assert_eq!(out.sequences[0].features, [2.0, 0.0, 12.0, 10.0]);
        assert_eq!(out.sequences[1].features, [102.0, 100.0]);
        out.validate().unwrap();
    }

    #[test]
    fn the_recipe_label_onehot_is_built_over_the_model_labels() {
        let cols = names(&["f", "label_a", "label_b", "label_c"]);
        let m = meta(Some(&["a", "b", "c", END_NAME]), Some(FeatureMeta::named(&cols)), true);
        // The data knows only b and c, in another order: the one-hot still has the model's three columns.
        let ds = data(&["c", "b"], &["f"], &[&[0, 1]]);
        let out = m.conform(&ds, &dims(ModelKind::Anticipation, 4, 4, true), "d.csv", "m.model").unwrap();
        assert_eq!(out.feature_names, cols);
        assert_eq!(out.sequences[0].labels, [2, 1]);
        assert_eq!(out.sequences[0].features, [0.0, 0.0, 0.0, 1.0, 10.0, 0.0, 1.0, 0.0]);
    }

    #[test]
    fn columns_without_names_are_checked_by_count_and_hash() {
        let cols = names(&["x", "y"]);
        let hashed = FeatureMeta { names: None, ..FeatureMeta::named(&cols) };
        let m = meta(Some(&["a", END_NAME]), Some(hashed), false);
        let d = dims(ModelKind::Anticipation, 2, 2, true);
        let ds = data(&["a"], &["x", "y"], &[&[0]]);
        assert_eq!(m.conform(&ds, &d, "d.csv", "m.model").unwrap(), ds);
        let e = err(m.conform(&data(&["a"], &["y", "x"], &[&[0]]), &d, "d.csv", "m.model"));
        assert!(e.contains("d.csv") && e.contains("hash"), "{e}");
        let e = err(m.conform(&data(&["a"], &["x"], &[&[0]]), &d, "d.csv", "m.model"));
        assert_eq!(e, "m.model reads 2 feature columns, d.csv has 1");
        // No features section at all: by count only.
        let m = meta(Some(&["a", END_NAME]), None, false);
        assert_eq!(
            m.conform(&data(&["a"], &["q", "r"], &[&[0]]), &d, "d.csv", "m.model").unwrap().feature_names,
            ["q", "r"]
        );
    }

    #[test]
    fn unknown_labels_missing_columns_ids_and_nameless_models_are_refused() {
        let m = meta(Some(&["a", "b", END_NAME]), Some(FeatureMeta::named(&names(&["x", "y"]))), false);
        let d = dims(ModelKind::Anticipation, 2, 3, true);
        let e = err(m.conform(&data(&["a", "jump"], &["x", "y"], &[&[0, 1]]), &d, "d.csv", "m.model"));
        assert_eq!(e, "label `jump` of d.csv is not one of the labels of m.model (a, b)");
        let e = err(m.conform(&data(&["a"], &["x", "w"], &[&[0]]), &d, "d.csv", "m.model"));
        assert_eq!(e, "d.csv lacks 1 of the 2 feature columns m.model reads: y");
        let e = err(m.conform(&data(&["1", "0"], &["x", "y"], &[&[0, 1]]), &d, "d.csv", "m.model"));
        assert!(e.starts_with("the labels of d.csv are integer ids without names (1, 0)") && e.contains("--labels"));
        let nameless = ModelMeta { labels: None, ..m.clone() };
        let e = err(nameless.conform(&data(&["a"], &["x", "y"], &[&[0]]), &d, "d.csv", "m.model"));
        assert!(e.starts_with("m.model carries no label names"), "{e}");
        // A data set that breaks its invariants is refused, not a panic.
        let mut bad = data(&["a"], &["x", "y"], &[&[0]]);
        bad.sequences[0].labels[0] = 7;
        let e = err(m.conform(&bad, &d, "d.csv", "m.model"));
        assert!(e.starts_with("d.csv: ") && e.contains("out of range"), "{e}");
        assert_eq!(e.lines().count(), 1, "{e}");
    }

    #[test]
    fn a_model_trained_on_integer_labels_reads_integer_labels() {
        let m = meta(Some(&["0", "1", END_NAME]), None, false);
        let ds = data(&["1", "0"], &["x"], &[&[0, 1]]);
        let out = m.conform(&ds, &dims(ModelKind::Anticipation, 1, 3, true), "d.csv", "m.model").unwrap();
        assert_eq!(out.sequences[0].labels, [1, 0]);
    }

    #[test]
    fn a_model_naming_a_column_twice_is_refused() {
        let columns = FeatureMeta::named(&names(&["x", "x"]));
        let m = meta(Some(&["a", END_NAME]), Some(columns), false);
        let e = err(m.conform(
            &data(&["a"], &["x", "y"], &[&[0]]),
            &dims(ModelKind::Anticipation, 2, 2, true),
            "d.csv",
            "m.model",
        ));
        assert_eq!(e, "m.model names two feature columns `x`: it is not a usable model");
    }

    #[test]
    fn a_data_label_named_like_end_is_refused_before_training() {
        let ds = data(&["reach", END_NAME], &["x"], &[&[0, 1]]);
        let e = check_trainable(&ds, ModelKind::Anticipation, "d.csv").unwrap_err().to_string();
        assert!(e.starts_with("d.csv has a label named `END`"), "{e}");
        // An intention model has no END action: the name is free.
        assert!(check_trainable(&ds, ModelKind::Intention, "d.csv").is_ok());
        assert!(check_trainable(&data(&["reach"], &["x"], &[&[0]]), ModelKind::Anticipation, "d.csv").is_ok());
    }

    #[test]
    fn label_lists_end_with_end_and_names_are_trimmed() {
        let d = dims(ModelKind::Anticipation, 1, 3, true);
        assert_eq!(label_list(&d, &names(&["a", "b"])).unwrap(), names(&["a", "b", END_NAME]));
        assert_eq!(label_list(&d, &names(&["a", "b", END_NAME])).unwrap(), names(&["a", "b", END_NAME]));
        let e = label_list(&d, &names(&["a", "b", "c"])).unwrap_err();
        assert!(e.contains("must be `END`"), "{e}");
        assert_eq!(trimmed_name("  stop "), Ok("stop".to_string()));
    }

    #[test]
    fn a_recipe_of_another_shape_is_kept_byte_for_byte() {
        use predictor_core::format::Blob;
        use predictor_core::host::SectionRef;
        let d = dims(ModelKind::Anticipation, 1, 2, true);
        let params = vec![0.25f32; d.param_count()];
        let model = predictor_core::Model::new(d, &params).unwrap();
        for recipe in [&b"built by tool X v3"[..], br#"{"source":"csv","rate_hz":2.0,"window_ms":250}"#] {
            let sections = [SectionRef::new(SectionKind::Recipe, recipe)];
            let mut blob = vec![0u8; predictor_core::host::blob_len(&d, &sections)];
            predictor_core::host::encode(&model, &sections, &mut blob).unwrap();
            let meta = ModelMeta::from_blob(&Blob::parse(&blob).unwrap());
            let bodies = meta.section_bodies().unwrap();
            let written: Vec<&[u8]> =
                bodies.iter().filter(|(k, _)| *k == SectionKind::Recipe.code()).map(|(_, b)| &b[..]).collect();
            assert_eq!(written.len(), 1);
            if recipe.starts_with(b"{") {
                // This host's shape with a field it does not know: interpreted, and the field kept.
                let back: serde_json::Value = serde_json::from_slice(written[0]).unwrap();
                assert_eq!(back["window_ms"], 250);
                assert_eq!(meta.recipe.as_ref().unwrap().rate_hz, Some(2.0));
            } else {
                assert_eq!(written[0], recipe);
                assert!(meta.recipe.is_none());
            }
        }
    }
}
