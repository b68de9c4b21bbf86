//! The cooperation-model file (JSON): states, robot actions and rules that fill the transition and reward tables,
//! with human actions named by the anticipation model's labels. Validated with errors that name the file and the
//! field, and converted to the controller's blob ([`predictor_core::planner`]).
//!
//! ```json
//! {
//!   "name": "coop-assembly",
//!   "states": ["idle", "part_ready"],
//!   "initial": "idle",
//!   "robot_actions": ["wait", "fetch", "hold"],
//!   "default_reward": 0.0,
//!   "rules": [
//!     { "robot": "fetch", "reward": -0.5, "next": "part_ready" },
//!     { "state": "part_ready", "human": "reaching", "robot": ["wait", "hold"], "reward": 2.0, "next": "idle" }
//!   ]
//! }
//! ```
//!
//! - `states`, `robot_actions`: names, unique; ids are the positions (give the most cautious robot action first:
//!   ties go to the lowest ids). `initial` (default: the first state) is where the world starts.
//! - Human actions are the anticipation model's vocabulary: the label names its blob carries, in id order, then
//!   `END` when the model has one (without a model, `anticipate coop` takes the data set's labels, then `END`), so a
//!   plan is over the model's actions whatever order a data file lists its labels in. The file does not list them;
//!   rules name them, and a name the model does not know is an error.
//! - Every entry (state, human, robot) starts as "stay in the same state, reward `default_reward`". The rules are
//!   applied in file order, a later rule overriding an earlier one where both match. A rule matches the states,
//!   human actions and robot actions its `state`, `human`, `robot` name (a name, a list of names, or `"*"`; a
//!   missing selector is `"*"`, and `"*"` includes `END`), and sets `next` (a state), `reward` (a finite number),
//!   or both. `note` is free text. Unknown fields are errors.

use crate::data::DataError;
use predictor_core::capacity::{MAX_COOP_STATES, MAX_ROBOT_ACTIONS, MAX_VOCAB};
use predictor_core::host::{coop_blob_len, encode_coop};
use predictor_core::{CoopDims, CoopModel};
use serde::Deserialize;
use std::path::Path;

/// The name of the END action in the vocabulary.
pub const END_NAME: &str = "END";

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CoopFile {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    #[allow(dead_code)]
    description: Option<String>,
    states: Vec<String>,
    #[serde(default)]
    initial: Option<String>,
    robot_actions: Vec<String>,
    #[serde(default)]
    default_reward: f64,
    #[serde(default)]
    rules: Vec<Rule>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Rule {
    #[serde(default)]
    #[allow(dead_code)]
    note: Option<String>,
    #[serde(default)]
    state: Option<Selector>,
    #[serde(default)]
    human: Option<Selector>,
    #[serde(default)]
    robot: Option<Selector>,
    #[serde(default)]
    next: Option<String>,
    #[serde(default)]
    reward: Option<f64>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum Selector {
    One(String),
    Many(Vec<String>),
}

/// A validated cooperation model with its names: what the file describes, in the core's dense layout.
#[derive(Clone, Debug, PartialEq)]
pub struct CoopSpec {
    /// A name for reports (the file's `name`, or its stem).
    pub name: String,
    /// State names, by id.
    pub states: Vec<String>,
    /// Human action names, by id (the vocabulary).
    pub human: Vec<String>,
    /// Robot action names, by id.
    pub robot: Vec<String>,
    /// The initial state.
    pub initial: u8,
    /// Transition table, `(s * V + h) * R + r`.
    pub next: Vec<u8>,
    /// Reward table, same layout.
    pub reward: Vec<f32>,
}

/// The anticipation model's vocabulary by name: `labels` (the model's label names in id order, without END), then
/// END when the model has one.
pub fn human_vocabulary(labels: &[String], has_end: bool) -> Vec<String> {
    let mut v = labels.to_vec();
    if has_end {
        v.push(END_NAME.to_string());
    }
    v
}

fn unique(names: &[String], what: &str, cap: usize, path: &Path) -> Result<(), DataError> {
    let err = |field: String, msg: String| DataError::new(msg).at_path(path).at_field(field);
    if names.is_empty() {
        return Err(err(what.into(), "must list at least one name".into()));
    }
    if names.len() > cap {
        return Err(err(what.into(), format!("{} names exceed the controller's capacity of {cap}", names.len())));
    }
    for (i, n) in names.iter().enumerate() {
        if n.is_empty() || n == "*" {
            return Err(err(format!("{what}[{i}]"), format!("`{n}` is not a usable name")));
        }
        if names[..i].contains(n) {
            return Err(err(format!("{what}[{i}]"), format!("`{n}` is listed twice")));
        }
    }
    Ok(())
}

/// The ids a selector names (`None` or `"*"`: all).
fn select(
    sel: &Option<Selector>,
    names: &[String],
    kind: &str,
    field: &str,
    path: &Path,
) -> Result<Vec<usize>, DataError> {
    let list: Vec<&String> = match sel {
        None => return Ok((0..names.len()).collect()),
        Some(Selector::One(s)) if s == "*" => return Ok((0..names.len()).collect()),
        Some(Selector::One(s)) => vec![s],
        Some(Selector::Many(v)) => v.iter().collect(),
    };
    if list.is_empty() {
        return Err(DataError::new("an empty list matches nothing (leave the selector out to match all)")
            .at_path(path)
            .at_field(field));
    }
    list.into_iter()
        .map(|n| {
            names.iter().position(|x| x == n).ok_or_else(|| {
                DataError::new(format!("unknown {kind} `{n}` (known: {})", names.join(", ")))
                    .at_path(path)
                    .at_field(field)
            })
        })
        .collect()
}

fn finite_f32(v: f64, field: &str, path: &Path) -> Result<f32, DataError> {
    let x = v as f32;
    if !x.is_finite() {
        return Err(DataError::new(format!("{v} is not a finite f32")).at_path(path).at_field(field));
    }
    Ok(x)
}

/// Parses and validates a cooperation file's text for the vocabulary `human` (`path` names the source in errors).
pub fn parse_coop(text: &str, path: &Path, human: &[String]) -> Result<CoopSpec, DataError> {
    let file: CoopFile = serde_json::from_str(text).map_err(|e| {
        let msg = e.to_string();
        // serde_json appends " at line L column C"; the line goes to the error's place instead.
        let msg = msg.split(" at line ").next().unwrap_or(&msg).to_string();
        DataError::new(format!("{msg} (column {})", e.column())).at_path(path).at_line(e.line())
    })?;
    unique(&file.states, "states", MAX_COOP_STATES, path)?;
    unique(&file.robot_actions, "robot_actions", MAX_ROBOT_ACTIONS, path)?;
    if human.is_empty() || human.len() > MAX_VOCAB {
        return Err(DataError::new(format!(
            "the vocabulary has {} human actions; the controller holds 1..={MAX_VOCAB}",
            human.len()
        ))
        .at_path(path));
    }
    let initial = match &file.initial {
        None => 0,
        Some(n) => file.states.iter().position(|s| s == n).ok_or_else(|| {
            DataError::new(format!("unknown state `{n}` (known: {})", file.states.join(", ")))
                .at_path(path)
                .at_field("initial")
        })?,
    };
    let (s_n, v_n, r_n) = (file.states.len(), human.len(), file.robot_actions.len());
    let default = finite_f32(file.default_reward, "default_reward", path)?;
    let mut next = Vec::with_capacity(s_n * v_n * r_n);
    for s in 0..s_n {
        next.extend(std::iter::repeat_n(s as u8, v_n * r_n));
    }
    let mut reward = vec![default; s_n * v_n * r_n];
    for (i, rule) in file.rules.iter().enumerate() {
        let field = |f: &str| format!("rules[{i}].{f}");
        let states = select(&rule.state, &file.states, "state", &field("state"), path)?;
        let humans = select(&rule.human, human, "human action", &field("human"), path)?;
        let robots = select(&rule.robot, &file.robot_actions, "robot action", &field("robot"), path)?;
        let to = match &rule.next {
            None => None,
            Some(n) => Some(file.states.iter().position(|s| s == n).ok_or_else(|| {
                DataError::new(format!("unknown state `{n}` (known: {})", file.states.join(", ")))
                    .at_path(path)
                    .at_field(field("next"))
            })?),
        };
        let r = rule.reward.map(|v| finite_f32(v, &field("reward"), path)).transpose()?;
        if to.is_none() && r.is_none() {
            return Err(DataError::new("sets neither `next` nor `reward`")
                .at_path(path)
                .at_field(format!("rules[{i}]")));
        }
        for &s in &states {
            for &h in &humans {
                for &a in &robots {
                    let k = (s * v_n + h) * r_n + a;
                    if let Some(t) = to {
                        next[k] = t as u8;
                    }
                    if let Some(r) = r {
                        reward[k] = r;
                    }
                }
            }
        }
    }
    let name = file.name.clone().unwrap_or_else(|| {
        path.file_stem().map_or_else(|| "cooperation model".into(), |s| s.to_string_lossy().into_owned())
    });
    let spec = CoopSpec {
        name,
        states: file.states,
        human: human.to_vec(),
        robot: file.robot_actions,
        initial: initial as u8,
        next,
        reward,
    };
    spec.model().map_err(|e| DataError::new(format!("the controller's planner refuses it: {e}")).at_path(path))?;
    Ok(spec)
}

/// Reads and validates a cooperation file (standard input for `-`) of at most
/// [`crate::data::DEFAULT_MAX_INPUT_BYTES`] ([`read_coop_limited`] with that limit).
pub fn read_coop(path: &Path, human: &[String]) -> Result<CoopSpec, DataError> {
    read_coop_limited(path, human, crate::data::DEFAULT_MAX_INPUT_BYTES)
}

/// Reads and validates a cooperation file (standard input for `-`), refusing one over `max_bytes` (a regular file
/// by its length, before reading it; a device or pipe once more than that has arrived) with an error naming it.
pub fn read_coop_limited(path: &Path, human: &[String], max_bytes: u64) -> Result<CoopSpec, DataError> {
    let bytes = crate::data::read_bounded(path, max_bytes, crate::data::RAISE_INPUT_LIMIT)?;
    let text = crate::data::text_from_bytes(bytes, path)?;
    parse_coop(&text, path, human)
}

impl CoopSpec {
    /// The core's dimensions.
    pub fn dims(&self) -> CoopDims {
        CoopDims {
            states: self.states.len() as u8,
            human: self.human.len() as u8,
            robot: self.robot.len() as u8,
            initial: self.initial,
        }
    }

    /// The core's validated view.
    pub fn model(&self) -> Result<CoopModel<'_>, predictor_core::CoopLoadError> {
        CoopModel::new(self.dims(), &self.next, &self.reward)
    }

    /// The controller blob.
    pub fn to_blob(&self) -> Result<Vec<u8>, DataError> {
        let model = self.model().map_err(|e| DataError::new(format!("cooperation model: {e}")))?;
        let mut out = vec![0u8; coop_blob_len(&self.dims())];
        let n = encode_coop(&model, &mut out).map_err(|e| DataError::new(format!("cooperation model: {e}")))?;
        out.truncate(n);
        Ok(out)
    }

    /// Writes the blob to `path` atomically; returns its length.
    pub fn save(&self, path: &Path) -> Result<usize, DataError> {
        let blob = self.to_blob()?;
        crate::data::write_atomic(path, &blob)?;
        Ok(blob.len())
    }

    /// A state id by name.
    pub fn state_id(&self, name: &str) -> Option<u8> {
        self.states.iter().position(|s| s == name).map(|i| i as u8)
    }

    /// A robot action id by name.
    pub fn robot_id(&self, name: &str) -> Option<u8> {
        self.robot.iter().position(|s| s == name).map(|i| i as u8)
    }

    /// A human action id by name.
    pub fn human_id(&self, name: &str) -> Option<u8> {
        self.human.iter().position(|s| s == name).map(|i| i as u8)
    }

    /// Names of robot action ids.
    pub fn robot_names(&self, ids: &[u8]) -> Vec<String> {
        ids.iter().map(|&a| self.robot.get(usize::from(a)).cloned().unwrap_or_else(|| format!("#{a}"))).collect()
    }

    /// Names of human action ids.
    pub fn human_names(&self, ids: &[u8]) -> Vec<String> {
        ids.iter().map(|&a| self.human.get(usize::from(a)).cloned().unwrap_or_else(|| format!("#{a}"))).collect()
    }
}
