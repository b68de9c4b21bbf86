//! What a model means, carried in its blob's sections (`predictor_core::format::sections`): the label names in id
//! order, the feature columns, the recipe that builds the columns from the data, and the training record. And the
//! one place where data meets a model: [`ModelMeta::conform`] matches a data set's labels and feature columns to
//! the model's by name, so a file whose labels or columns come in another order gives the same predictions, and one
//! whose labels or columns the model does not know is refused before any work.

use crate::data::{Dataset, Sequence};
use crate::error::AppError;
use crate::train::TrainConfig;
use predictor_core::format::{
    Blob, SectionKind, SectionRef, feature_hash, features_body_len, labels_body_len, write_features_body,
    write_labels_body,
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
    /// The frame rate of the data in Hz.
    pub rate_hz: f32,
    /// The `--features` prefixes that selected the columns (empty: every column).
    pub select_prefixes: Vec<String>,
    /// Whether the one-hot of each frame's label was appended as columns `label_<name>` (`--label-onehot`).
    pub label_onehot: bool,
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
    /// The probabilities' temperature (a reserved section, kept as it is).
    pub temperature: Option<f32>,
    /// Sections of kinds this host does not interpret (kind code, body), kept as they are.
    pub other: Vec<(u16, Vec<u8>)>,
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
        let known: Vec<u16> = SectionKind::ALL.iter().map(|k| k.code()).collect();
        ModelMeta {
            labels: blob.labels().map(|n| n.map(str::to_string).collect()),
            features: blob.features().map(|f| FeatureMeta {
                count: f.count,
                hash: f.hash,
                names: f.names.map(|n| n.map(str::to_string).collect()),
            }),
            // A recipe another tool wrote in another shape is kept as the default recipe rather than refused.
            recipe: blob.recipe().map(|r| serde_json::from_str(r).unwrap_or_default()),
            training: blob.training().map(str::to_string),
            temperature: blob.temperature(),
            other: blob.sections().filter(|s| !known.contains(&s.kind)).map(|s| (s.kind, s.body.to_vec())).collect(),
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
                    let mut b = Vec::with_capacity(12);
                    b.extend_from_slice(&f.count.to_le_bytes());
                    b.extend_from_slice(&[0, 0]);
                    b.extend_from_slice(&f.hash.to_le_bytes());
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
        let usage = |m: String| AppError::Usage(m);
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
                .map(|s| Sequence { labels: s.labels.iter().map(|&l| map[usize::from(l)]).collect(), ..s.clone() })
                .collect(),
            ..ds.clone()
        };
        let f = usize::from(dims.features);
        let Some(features) = &self.features else {
            // A blob without a features section: the columns are taken as they come, by count.
            return check_count(out, f, source, model);
        };
        let wants_onehot = self.recipe.as_ref().is_some_and(|r| r.label_onehot);
        if wants_onehot && !out.feature_names.iter().any(|n| n.starts_with("label_")) {
            out = out.with_label_onehot();
        }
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
        return Err(AppError::Usage(format!("{model} reads {f} feature columns, {source} has {}", ds.num_features())));
    }
    Ok(ds)
}

/// At most `n` names, comma-separated, then how many more.
fn ellipsis(names: &[String], n: usize) -> String {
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
