//! PyTorch interoperability: model weights in and out of `safetensors` files, with PyTorch's own tensor names and
//! layouts.
//!
//! A model trained in PyTorch is four modules, found under four name prefixes ([`NameMap`], by default `embed`,
//! `encoder`, `decoder`, `proj`):
//!
//! | prefix | PyTorch module | tensors read | shape |
//! |---|---|---|---|
//! | `embed` | `nn.Linear(F, E)` | `weight`, `bias` | E x F, E |
//! | `encoder` | `nn.LSTMCell(E, H)` or one-layer `nn.LSTM(E, H)` | `weight_ih`, `weight_hh`, `bias_ih`, `bias_hh` (`nn.LSTM`: `..._l0`) | 4H x E, 4H x H, 4H, 4H |
//! | `decoder` | `nn.LSTMCell(V + 1, H)` or `nn.LSTM(V + 1, H)`, anticipation only | as the encoder; input column V is START | 4H x (V+1), 4H x H, 4H, 4H |
//! | `proj` | `nn.Linear(H, V)` | `weight`, `bias` | V x H, V |
//!
//! Gate rows are in PyTorch's order i, f, g, o, which is the core's, so matrices are copied as they are. The core
//! holds one bias per cell: importing adds `bias_ih + bias_hh` once in f32; exporting writes that combined bias as
//! `bias_ih` and zeros as `bias_hh` (negative zeros, which leave every sum unchanged, so export then import gives back
//! the same bits; PyTorch computes the same gates from them). A module built with `bias=False` has
//! no bias tensors: they read as zeros. F, E, H and V come from the shapes, and every shape is checked against them.
//! `nn.LSTM` with more than one layer, `bidirectional=True` or `proj_size` is refused.
//!
//! Weights may be stored as F32, F16 or BF16 (converted exactly) or F64 (rounded to the nearest f32, as PyTorch's
//! `.float()` does); any other dtype, a non-finite value, a missing tensor, a tensor no prefix claims, or a shape that
//! disagrees is an error naming the file and the tensor.
//!
//! What the file cannot carry as shapes ([`ModelOptions`]: model kind, embedding activation, END flag, decoder start,
//! window) comes from, in order of precedence: command-line flags, the name-map file, the file's own
//! `__metadata__` entry `anticipate` (which [`export_safetensors`] writes), and the defaults of the paper's model.
//!
//! The label names (in id order: V names, or, for an anticipation model with END, V - 1 names with `END` appended)
//! and the feature column names (F names, in column order) come, in order of precedence, from `--labels` and
//! `--features-names`, from the name map's `labels` and `features`, and from the file's `__metadata__` entries
//! [`LABELS_KEY`] (`labels`) and [`FEATURES_KEY`] (`features`). Each entry is a string (safetensors metadata values
//! are strings): a JSON array of strings, `["reach", "move", "END"]` (what [`export_safetensors`] writes, and the
//! form for names with commas), or a comma-separated list, `reach,move,END` (spaces around each name are ignored).
//! In a name map either form is accepted, or a JSON array itself. In Python:
//! `save_file(tensors, path, metadata={"labels": json.dumps(names)})`. `anticipate import` refuses a model that
//! none of them names the labels of.
//!
//! The probabilities' temperature travels in the entry [`TEMPERATURE_KEY`] (`temperature`, a number as text, in
//! the core's range), which [`export_safetensors`] writes for a model that has one.

use crate::export::OwnedModel;
use predictor_core::{Activation, ContextMode, DecoderStart, Dims, ModelKind};
use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::{Path, PathBuf};

/// The largest safetensors file a read accepts, in bytes: the 8-byte header length, then the weights of the
/// largest model within the core's capacities ([`crate::export::MAX_PARAMS`]) stored as F64 (8 bytes a weight, the
/// widest dtype this importer reads) with both PyTorch biases of each of the two LSTM cells (`bias_ih` and
/// `bias_hh`: 4H more values per cell than the core keeps), and the header (tensor index and metadata) within
/// [`crate::export::SECTIONS_ALLOWANCE`]: 10 643 080 bytes (10.15 MiB) at this core's capacities.
pub const MAX_SAFETENSORS_BYTES: u64 = (8
    + 8 * (crate::export::MAX_PARAMS + 2 * 4 * predictor_core::capacity::MAX_HIDDEN)
    + crate::export::SECTIONS_ALLOWANCE) as u64;

/// The largest name-map file [`MapFile::read`] accepts, in bytes: [`crate::export::SECTIONS_ALLOWANCE`] (8 MiB),
/// as the names it may carry are those of a blob's sections.
pub const MAX_NAME_MAP_BYTES: u64 = crate::export::SECTIONS_ALLOWANCE as u64;

/// Reads a safetensors file whole (standard input for `-`), refusing one over [`MAX_SAFETENSORS_BYTES`] (a regular
/// file by its length, before reading it; a device, a pipe or standard input once more than that has arrived).
/// Errors name the file (`<stdin>` for standard input).
pub fn read_safetensors_file(path: &Path) -> Result<Vec<u8>, InteropError> {
    read_bounded(
        path,
        MAX_SAFETENSORS_BYTES,
        "no safetensors file of a model within the controller's capacities is this large",
    )
}

/// [`crate::data::read_bounded`] with its error as an [`InteropError`].
fn read_bounded(path: &Path, limit: u64, advice: &str) -> Result<Vec<u8>, InteropError> {
    crate::data::read_bounded(path, limit, advice).map_err(|e| InteropError {
        path: crate::data::shown_path(path),
        tensor: None,
        message: e.message,
    })
}

/// The `__metadata__` key under which an exported file records its [`ModelOptions`] (as one JSON object; the
/// exporter writes the metadata entries in key order, so the file's bytes do not depend on a hash map's order).
pub const METADATA_KEY: &str = "anticipate";

/// The `__metadata__` key of the label names in id order (END's last when the model has END), a JSON array of
/// strings or a comma-separated list (see the module documentation).
pub const LABELS_KEY: &str = "labels";

/// The `__metadata__` key of the feature column names in order, in the same forms as [`LABELS_KEY`].
pub const FEATURES_KEY: &str = "features";

/// The `__metadata__` key of the probabilities' temperature ([`predictor_core::temperature`]), a number as text
/// (`"1.25"`): an exported model that has one keeps it through an import.
pub const TEMPERATURE_KEY: &str = "temperature";

/// The names of a metadata entry or name-map string: a JSON array of strings when the text starts with `[`, else a
/// comma-separated list, each name trimmed of surrounding whitespace. The message of an error says which form failed.
pub fn parse_name_list(text: &str) -> Result<Vec<String>, String> {
    let trimmed = text.trim();
    if trimmed.starts_with('[') {
        return serde_json::from_str::<Vec<String>>(trimmed)
            .map_err(|e| format!("not a JSON array of strings ({e}); or give a comma-separated list"));
    }
    if trimmed.is_empty() {
        return Err("empty: give a JSON array of strings or a comma-separated list".into());
    }
    Ok(trimmed.split(',').map(|n| n.trim().to_string()).collect())
}

/// An import or export failure, naming the file and, when there is one, the tensor or field.
#[derive(Clone, Debug, PartialEq)]
pub struct InteropError {
    /// The safetensors or name-map file.
    pub path: PathBuf,
    /// The tensor (or map field) concerned.
    pub tensor: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for InteropError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.path.display())?;
        if let Some(t) = &self.tensor {
            write!(f, "tensor `{t}`: ")?;
        }
        f.write_str(&self.message)
    }
}

impl std::error::Error for InteropError {}

/// The module prefixes under which the four modules' tensors are found (`<prefix>.weight`, ...). An empty prefix
/// means top-level names (`weight_ih`, ...).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NameMap {
    /// The embedding `nn.Linear(F, E)`.
    pub embed: String,
    /// The encoder `nn.LSTMCell(E, H)` or `nn.LSTM(E, H)`.
    pub encoder: String,
    /// The decoder `nn.LSTMCell(V + 1, H)` or `nn.LSTM(V + 1, H)` (anticipation only).
    pub decoder: String,
    /// The projection `nn.Linear(H, V)`.
    pub proj: String,
}

impl Default for NameMap {
    fn default() -> Self {
        NameMap { embed: "embed".into(), encoder: "encoder".into(), decoder: "decoder".into(), proj: "proj".into() }
    }
}

impl NameMap {
    fn name(prefix: &str, tensor: &str) -> String {
        if prefix.is_empty() { tensor.to_string() } else { format!("{prefix}.{tensor}") }
    }
}

/// The model kind, as written in map files and metadata.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KindName {
    /// The encoder-decoder anticipation model.
    Anticipation,
    /// The per-frame intention-recognition model.
    Intention,
}

/// The embedding activation, as written in map files and metadata.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum ActivationName {
    /// No activation.
    Identity,
    /// max(0, x).
    Relu,
    /// tanh(x).
    Tanh,
}

/// The decoder's first input, as written in map files and metadata.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum StartName {
    /// The START token (decoder input column V).
    StartToken,
    /// The last observed action, given with each prediction.
    LastObserved,
}

/// The model options a safetensors file does not carry as tensor shapes. `None` = not given here.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ModelOptions {
    /// Model kind (default: anticipation when the decoder's tensors are present, else intention).
    pub kind: Option<KindName>,
    /// Embedding activation (default ReLU).
    pub activation: Option<ActivationName>,
    /// Anticipation: the last action (V - 1) is END (default true).
    pub end: Option<bool>,
    /// Anticipation: the decoder's first input (default the START token).
    pub decoder_start: Option<StartName>,
    /// Context window W in frames; 0 = streaming (default 3).
    pub window: Option<u16>,
}

impl ModelOptions {
    /// Each option from `self`, else from `other`.
    pub fn or(self, other: ModelOptions) -> ModelOptions {
        ModelOptions {
            kind: self.kind.or(other.kind),
            activation: self.activation.or(other.activation),
            end: self.end.or(other.end),
            decoder_start: self.decoder_start.or(other.decoder_start),
            window: self.window.or(other.window),
        }
    }

    /// Every option of `dims`.
    pub fn of(dims: &Dims) -> ModelOptions {
        ModelOptions {
            kind: Some(match dims.kind {
                ModelKind::Anticipation => KindName::Anticipation,
                ModelKind::Intention => KindName::Intention,
            }),
            activation: Some(match dims.activation {
                Activation::Identity => ActivationName::Identity,
                Activation::Relu => ActivationName::Relu,
                Activation::Tanh => ActivationName::Tanh,
            }),
            end: Some(dims.has_end),
            decoder_start: Some(match dims.decoder_start {
                DecoderStart::StartToken => StartName::StartToken,
                DecoderStart::LastObserved => StartName::LastObserved,
            }),
            window: Some(match dims.context {
                ContextMode::Streaming => 0,
                ContextMode::Window(w) => w,
            }),
        }
    }
}

/// A name-map file: the module prefixes, any model options, and the label and feature column names, all optional,
/// e.g. `{"embed": "net.embed", "encoder": "net.enc", "decoder": "net.dec", "proj": "net.out", "window": 3,
/// "labels": ["reach", "move", "END"]}`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct MapFile {
    /// The module prefixes.
    pub names: NameMap,
    /// The model options.
    pub options: ModelOptions,
    /// The label names in id order (key `labels`: a JSON array of strings, or a string as [`parse_name_list`] reads).
    pub labels: Option<Vec<String>>,
    /// The feature column names in order (key `features`, in the same forms).
    pub features: Option<Vec<String>>,
}

/// The keys of a map file that are module prefixes.
const PREFIX_KEYS: [&str; 4] = ["embed", "encoder", "decoder", "proj"];
/// The keys of a map file that are [`ModelOptions`] fields.
const OPTION_KEYS: [&str; 5] = ["kind", "activation", "end", "decoder_start", "window"];

impl MapFile {
    /// Reads a map file (standard input for `-`) of at most [`MAX_NAME_MAP_BYTES`]; errors name the file (and
    /// serde's line and column).
    pub fn read(path: &Path) -> Result<MapFile, InteropError> {
        let err = |message: String| InteropError { path: crate::data::shown_path(path), tensor: None, message };
        let bytes = read_bounded(path, MAX_NAME_MAP_BYTES, "no name map needs to be this large")?;
        let text =
            String::from_utf8(bytes).map_err(|e| err(format!("cannot read the name map: not UTF-8 text ({e})")))?;
        Self::parse(&text).map_err(err)
    }

    /// Parses map-file JSON: one object whose keys are the prefixes and the [`ModelOptions`] fields.
    pub fn parse(text: &str) -> Result<MapFile, String> {
        let value: serde_json::Value = serde_json::from_str(text).map_err(|e| format!("not a name map: {e}"))?;
        let serde_json::Value::Object(mut all) = value else {
            return Err("not a name map: expected a JSON object".into());
        };
        let mut list = |key: &str| -> Result<Option<Vec<String>>, String> {
            let bad = |why: String| format!("name map: `{key}`: {why}");
            match all.remove(key) {
                None => Ok(None),
                Some(serde_json::Value::String(text)) => parse_name_list(&text).map(Some).map_err(bad),
                Some(v @ serde_json::Value::Array(_)) => {
                    serde_json::from_value(v).map(Some).map_err(|e| bad(format!("expected a list of strings ({e})")))
                }
                Some(_) => Err(bad("expected a list of strings or a comma-separated string".into())),
            }
        };
        let labels = list(LABELS_KEY)?;
        let features = list(FEATURES_KEY)?;
        // An unknown key is refused with every key a map may have: serde would list only the half it was
        // deserializing (the model options or the prefixes).
        if let Some(k) = all.keys().find(|k| !PREFIX_KEYS.contains(&k.as_str()) && !OPTION_KEYS.contains(&k.as_str())) {
            return Err(format!(
                "name map: unknown key `{k}`; the keys are {}, {}, `{LABELS_KEY}` and `{FEATURES_KEY}`",
                PREFIX_KEYS.map(|k| format!("`{k}`")).join(", "),
                OPTION_KEYS.map(|k| format!("`{k}`")).join(", ")
            ));
        }
        let (prefixes, options): (serde_json::Map<_, _>, serde_json::Map<_, _>) =
            all.into_iter().partition(|(k, _)| PREFIX_KEYS.contains(&k.as_str()));
        let names =
            serde_json::from_value(serde_json::Value::Object(prefixes)).map_err(|e| format!("name map: {e}"))?;
        let options =
            serde_json::from_value(serde_json::Value::Object(options)).map_err(|e| format!("name map: {e}"))?;
        Ok(MapFile { names, options, labels, features })
    }
}

/// How exported LSTM tensors are named.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum LstmNames {
    /// `nn.LSTMCell`: `weight_ih`, `weight_hh`, `bias_ih`, `bias_hh`.
    #[default]
    Cell,
    /// One-layer `nn.LSTM`: `weight_ih_l0`, `weight_hh_l0`, `bias_ih_l0`, `bias_hh_l0`.
    Lstm,
}

impl LstmNames {
    fn suffix(self) -> &'static str {
        match self {
            LstmNames::Cell => "",
            LstmNames::Lstm => "_l0",
        }
    }
}

/// One tensor converted to f32.
struct Tensor {
    name: String,
    shape: Vec<usize>,
    values: Vec<f32>,
}

/// Reads the tensors of one file, remembering which were used.
struct Reader<'a> {
    st: SafeTensors<'a>,
    path: &'a Path,
    used: BTreeSet<String>,
}

impl<'a> Reader<'a> {
    fn err(&self, tensor: &str, message: impl Into<String>) -> InteropError {
        InteropError { path: self.path.to_path_buf(), tensor: Some(tensor.to_string()), message: message.into() }
    }

    fn has(&self, name: &str) -> bool {
        self.st.tensor(name).is_ok()
    }

    /// The tensor called `name` as f32, or `None` when the file has none.
    fn get(&mut self, name: &str) -> Result<Option<Tensor>, InteropError> {
        let Ok(view) = self.st.tensor(name) else { return Ok(None) };
        self.used.insert(name.to_string());
        let values = to_f32(&view).map_err(|m| self.err(name, m))?;
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(self.err(name, format!("value {i} is not finite ({})", values[i])));
        }
        Ok(Some(Tensor { name: name.to_string(), shape: view.shape().to_vec(), values }))
    }

    fn require(&mut self, name: &str, what: &str) -> Result<Tensor, InteropError> {
        self.get(name)?.ok_or_else(|| self.err(name, format!("missing: the {what} is not in the file")))
    }

    /// Checks `t`'s shape against `expected`, explaining where the expected sizes came from.
    fn expect_shape(&self, t: &Tensor, expected: &[usize], why: &str) -> Result<(), InteropError> {
        if t.shape == expected {
            Ok(())
        } else {
            Err(self.err(&t.name, format!("shape {:?}, expected {expected:?} ({why})", t.shape)))
        }
    }

    /// A 2-D tensor's (rows, columns).
    fn matrix(&self, t: &Tensor) -> Result<(usize, usize), InteropError> {
        match t.shape[..] {
            [r, c] if r > 0 && c > 0 => Ok((r, c)),
            _ => Err(self.err(&t.name, format!("shape {:?}, expected a non-empty matrix", t.shape))),
        }
    }

    /// The cell under `prefix`, in `nn.LSTMCell` or one-layer `nn.LSTM` naming, or `None` when neither is there.
    fn lstm(&mut self, prefix: &str) -> Result<Option<Cell>, InteropError> {
        let suffix = if self.has(&NameMap::name(prefix, "weight_ih")) {
            ""
        } else if self.has(&NameMap::name(prefix, "weight_ih_l0")) {
            for (extra, why) in [
                ("weight_ih_l1", "an nn.LSTM with more than one layer"),
                ("weight_ih_l0_reverse", "a bidirectional nn.LSTM"),
                ("weight_hr_l0", "an nn.LSTM with proj_size"),
            ] {
                let name = NameMap::name(prefix, extra);
                if self.has(&name) {
                    return Err(self.err(&name, format!("{why} is not supported (one layer, one direction)")));
                }
            }
            "_l0"
        } else {
            return Ok(None);
        };
        let n = |t: &str| NameMap::name(prefix, &format!("{t}{suffix}"));
        let w_ih = self.require(&n("weight_ih"), "input-hidden weight")?;
        let w_hh = self.require(&n("weight_hh"), "hidden-hidden weight")?;
        let b_ih = self.get(&n("bias_ih"))?;
        let b_hh = self.get(&n("bias_hh"))?;
        Ok(Some(Cell { w_ih, w_hh, b_ih, b_hh }))
    }
}

/// One LSTM's tensors as read.
struct Cell {
    w_ih: Tensor,
    w_hh: Tensor,
    b_ih: Option<Tensor>,
    b_hh: Option<Tensor>,
}

/// The values of a tensor view as f32.
fn to_f32(view: &TensorView<'_>) -> Result<Vec<f32>, String> {
    let data = view.data();
    let values = match view.dtype() {
        Dtype::F32 => data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect(),
        Dtype::F64 => data
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f32)
            .collect(),
        Dtype::F16 => data.chunks_exact(2).map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32()).collect(),
        Dtype::BF16 => data.chunks_exact(2).map(|b| half::bf16::from_le_bytes([b[0], b[1]]).to_f32()).collect(),
        other => return Err(format!("dtype {other:?} is not supported (F32, F64, F16 or BF16)")),
    };
    Ok(values)
}

fn dim(r: &Reader<'_>, t: &Tensor, value: usize, what: &str) -> Result<u16, InteropError> {
    u16::try_from(value).map_err(|_| r.err(&t.name, format!("{what} = {value} is beyond any model this core runs")))
}

/// Label and feature column names given beside a safetensors file (on the command line, in the name map), each with
/// where it came from, which errors name (`--labels`, "the name map m.json"). A list given here is used instead of
/// the file's own metadata entry, which is then not read.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GivenNames {
    /// The label names in id order, and their source.
    pub labels: Option<(Vec<String>, String)>,
    /// The feature column names in order, and their source.
    pub features: Option<(Vec<String>, String)>,
}

/// Imports a model from the bytes of a safetensors file (`path` names it in errors). `options` are the caller's
/// (flags, map file); the file's own metadata and then the defaults fill what they leave open. The model's label and
/// feature column names are the file's metadata entries [`LABELS_KEY`] and [`FEATURES_KEY`], when it has them.
pub fn import_safetensors(
    bytes: &[u8],
    path: &Path,
    names: &NameMap,
    options: &ModelOptions,
) -> Result<OwnedModel, InteropError> {
    import_named(bytes, path, names, options, &GivenNames::default())
}

/// [`import_safetensors`] with label and feature column names given beside the file, which win over its metadata.
/// Names of another count than the model's (V labels, or V - 1 with END appended for an anticipation model with END;
/// F feature columns), empty or repeated are an error naming the file and where the names came from. A model that
/// nothing names the labels of is returned without them (the CLI refuses it).
pub fn import_named(
    bytes: &[u8],
    path: &Path,
    names: &NameMap,
    options: &ModelOptions,
    given: &GivenNames,
) -> Result<OwnedModel, InteropError> {
    let file_err = |message: String| InteropError { path: path.to_path_buf(), tensor: None, message };
    let prefixes = [&names.embed, &names.encoder, &names.decoder, &names.proj];
    if let Some(p) = prefixes.iter().enumerate().find_map(|(i, p)| prefixes[..i].contains(p).then_some(p)) {
        return Err(file_err(format!("two modules share the prefix `{p}`: each needs its own")));
    }
    let st = SafeTensors::deserialize(bytes).map_err(|e| file_err(format!("not a safetensors file: {e}")))?;
    let (_, header) =
        SafeTensors::read_metadata(bytes).map_err(|e| file_err(format!("not a safetensors file: {e}")))?;
    let stored = match header.metadata().as_ref().and_then(|m| m.get(METADATA_KEY)) {
        Some(text) => serde_json::from_str::<ModelOptions>(text).map_err(|e| InteropError {
            path: path.to_path_buf(),
            tensor: None,
            message: format!("metadata `{METADATA_KEY}`: {e}"),
        })?,
        None => ModelOptions::default(),
    };
    let mut r = Reader { st, path, used: BTreeSet::new() };

    let embed_w = r.require(&NameMap::name(&names.embed, "weight"), "embedding (nn.Linear) weight")?;
    let (e, f) = r.matrix(&embed_w)?;
    let embed_b = r.get(&NameMap::name(&names.embed, "bias"))?;
    if let Some(b) = &embed_b {
        r.expect_shape(b, &[e], &format!("E = {e} from {}", embed_w.name))?;
    }
    let encoder = r.lstm(&names.encoder)?.ok_or_else(|| {
        r.err(&NameMap::name(&names.encoder, "weight_ih"), "missing: no encoder LSTMCell or LSTM under this prefix")
    })?;
    let (rows, h) = r.matrix(&encoder.w_hh)?;
    if rows != 4 * h {
        return Err(r.err(&encoder.w_hh.name, format!("shape [{rows}, {h}], expected [4H, H] (4 gates i, f, g, o)")));
    }
    let proj_w = r.require(&NameMap::name(&names.proj, "weight"), "projection (nn.Linear) weight")?;
    let (v, proj_in) = r.matrix(&proj_w)?;
    if proj_in != h {
        r.expect_shape(&proj_w, &[v, h], &format!("V x H with H = {h} from {}", encoder.w_hh.name))?;
    }
    let proj_b = r.get(&NameMap::name(&names.proj, "bias"))?;
    if let Some(b) = &proj_b {
        r.expect_shape(b, &[v], &format!("V = {v} from {}", proj_w.name))?;
    }
    let decoder = r.lstm(&names.decoder)?;

    let opts = options.or(stored);
    let kind = match opts.kind {
        Some(KindName::Anticipation) => ModelKind::Anticipation,
        Some(KindName::Intention) => ModelKind::Intention,
        None if decoder.is_some() => ModelKind::Anticipation,
        None => ModelKind::Intention,
    };
    let anticipation = kind == ModelKind::Anticipation;
    if !anticipation && let Some(dec) = &decoder {
        return Err(r.err(&dec.w_ih.name, "the intention model has no decoder, but the file has one"));
    }
    if anticipation && decoder.is_none() {
        return Err(r.err(
            &NameMap::name(&names.decoder, "weight_ih"),
            "missing: an anticipation model needs a decoder LSTMCell or LSTM under this prefix",
        ));
    }
    let dims = Dims {
        kind,
        features: dim(&r, &embed_w, f, "F")?,
        embed: dim(&r, &embed_w, e, "E")?,
        hidden: dim(&r, &encoder.w_hh, h, "H")?,
        vocab: dim(&r, &proj_w, v, "V")?,
        activation: match opts.activation.unwrap_or(ActivationName::Relu) {
            ActivationName::Identity => Activation::Identity,
            ActivationName::Relu => Activation::Relu,
            ActivationName::Tanh => Activation::Tanh,
        },
        has_end: anticipation && opts.end.unwrap_or(true),
        decoder_start: match (anticipation, opts.decoder_start.unwrap_or(StartName::StartToken)) {
            (true, StartName::LastObserved) => DecoderStart::LastObserved,
            _ => DecoderStart::StartToken,
        },
        context: match opts.window.unwrap_or(3) {
            0 => ContextMode::Streaming,
            w => ContextMode::Window(w),
        },
    };

    let mut params = Vec::with_capacity(dims.param_count());
    params.extend_from_slice(&embed_w.values);
    match &embed_b {
        Some(b) => params.extend_from_slice(&b.values),
        None => params.extend(std::iter::repeat_n(0.0, e)),
    }
    let hsrc = format!("H = {h} from {}", encoder.w_hh.name);
    push_cell(&r, &mut params, &encoder, e, h, &format!("4H x E with {hsrc}, E = {e} from {}", embed_w.name))?;
    if anticipation && let Some(dec) = &decoder {
        push_cell(&r, &mut params, dec, v + 1, h, &format!("4H x (V + 1) with {hsrc}, V = {v} from {}", proj_w.name))?;
    }
    params.extend_from_slice(&proj_w.values);
    match &proj_b {
        Some(b) => params.extend_from_slice(&b.values),
        None => params.extend(std::iter::repeat_n(0.0, v)),
    }

    let unused: Vec<String> = r.st.names().into_iter().filter(|n| !r.used.contains(*n)).map(String::from).collect();
    if let Some(first) = unused.first() {
        let why = format!(
            "it is under none of the prefixes embed = `{}`, encoder = `{}`, decoder = `{}`, proj = `{}` \
                 ({} unused tensor(s) in all)",
            names.embed,
            names.encoder,
            names.decoder,
            names.proj,
            unused.len()
        );
        return Err(r.err(first, format!("not part of the model: {why}")));
    }
    debug_assert_eq!(params.len(), dims.param_count());

    // The names: the caller's, else the file's metadata entry.
    let entry =
        |given: &Option<(Vec<String>, String)>, key: &str| -> Result<Option<(Vec<String>, String)>, InteropError> {
            if let Some(g) = given {
                return Ok(Some(g.clone()));
            }
            let Some(text) = header.metadata().as_ref().and_then(|m| m.get(key)) else { return Ok(None) };
            let source = format!("metadata `{key}`");
            let list = parse_name_list(text).map_err(|m| file_err(format!("{source}: {m}")))?;
            Ok(Some((list, source)))
        };
    let mut meta = crate::meta::ModelMeta::default();
    if let Some((list, source)) = entry(&given.labels, LABELS_KEY)? {
        meta.labels = Some(crate::meta::label_list(&dims, &list).map_err(|m| file_err(format!("{source}: {m}")))?);
    }
    if let Some((list, source)) = entry(&given.features, FEATURES_KEY)? {
        meta.features = Some(crate::meta::feature_list(&dims, &list).map_err(|m| file_err(format!("{source}: {m}")))?);
    }
    if let Some(text) = header.metadata().as_ref().and_then(|m| m.get(TEMPERATURE_KEY)) {
        let t = text.trim().parse::<f32>().ok().filter(|&t| predictor_core::temperature::Temperature::new(t).is_some());
        let Some(t) = t else {
            return Err(file_err(format!(
                "metadata `{TEMPERATURE_KEY}`: `{text}` is not a temperature in {}..={}",
                predictor_core::temperature::MIN_TEMPERATURE,
                predictor_core::temperature::MAX_TEMPERATURE
            )));
        };
        meta.temperature = Some(t);
    }
    Ok(OwnedModel { dims, params, meta })
}

/// Appends one cell's `weight_ih`, `weight_hh` and combined bias, checking their shapes.
fn push_cell(
    r: &Reader<'_>,
    params: &mut Vec<f32>,
    cell: &Cell,
    input: usize,
    h: usize,
    why_ih: &str,
) -> Result<(), InteropError> {
    r.expect_shape(&cell.w_ih, &[4 * h, input], why_ih)?;
    r.expect_shape(&cell.w_hh, &[4 * h, h], &format!("4H x H with H = {h}"))?;
    for b in [&cell.b_ih, &cell.b_hh].into_iter().flatten() {
        r.expect_shape(b, &[4 * h], &format!("4H with H = {h}"))?;
    }
    params.extend_from_slice(&cell.w_ih.values);
    params.extend_from_slice(&cell.w_hh.values);
    let zeros = vec![0.0f32; 4 * h];
    let b_ih = cell.b_ih.as_ref().map_or(&zeros[..], |b| &b.values[..]);
    let b_hh = cell.b_hh.as_ref().map_or(&zeros[..], |b| &b.values[..]);
    // The core's single bias, added once in f32 (what PyTorch adds per step, up to rounding).
    params.extend(b_ih.iter().zip(b_hh).map(|(a, b)| a + b));
    Ok(())
}

/// The bytes of a safetensors file holding `model` under `names`, LSTM tensors named per `style`: the combined bias as
/// `bias_ih`, zeros (-0.0) as `bias_hh`, the model's options as JSON in the metadata entry [`METADATA_KEY`], and its
/// label and feature column names (when it has them) as JSON arrays in [`LABELS_KEY`] and [`FEATURES_KEY`], and its
/// temperature (when it has one) in [`TEMPERATURE_KEY`], so that [`import_safetensors`] gives back the same model,
/// names and temperature included. The same model gives the same bytes (the
/// metadata entries in key order).
pub fn export_safetensors(model: &OwnedModel, names: &NameMap, style: LstmNames) -> Result<Vec<u8>, String> {
    let d = &model.dims;
    let l = d.layout();
    if model.params.len() != l.total {
        return Err(format!("the model holds {} weights, its dimensions need {}", model.params.len(), l.total));
    }
    let (f, e, h, v) = (usize::from(d.features), usize::from(d.embed), usize::from(d.hidden), usize::from(d.vocab));
    let block =
        |r: (usize, usize)| -> Vec<u8> { model.params[r.0..r.1].iter().flat_map(|x| x.to_le_bytes()).collect() };
    // Negative zeros: `b + -0.0` is `b` for every f32 b, -0.0 included, so importing (which adds the two biases)
    // gives back the exported bits; +0.0 would turn a -0.0 bias into +0.0.
    let zeros: Vec<u8> = std::iter::repeat_n((-0.0f32).to_le_bytes(), 4 * h).flatten().collect();
    let sfx = style.suffix();
    let mut tensors: Vec<(String, Vec<usize>, Vec<u8>)> = vec![
        (NameMap::name(&names.embed, "weight"), vec![e, f], block(l.embed_w)),
        (NameMap::name(&names.embed, "bias"), vec![e], block(l.embed_b)),
        (NameMap::name(&names.proj, "weight"), vec![v, h], block(l.proj_w)),
        (NameMap::name(&names.proj, "bias"), vec![v], block(l.proj_b)),
    ];
    let mut cell = |prefix: &str, input: usize, w_ih: (usize, usize), w_hh: (usize, usize), b: (usize, usize)| {
        let n = |t: &str| NameMap::name(prefix, &format!("{t}{sfx}"));
        tensors.push((n("weight_ih"), vec![4 * h, input], block(w_ih)));
        tensors.push((n("weight_hh"), vec![4 * h, h], block(w_hh)));
        tensors.push((n("bias_ih"), vec![4 * h], block(b)));
        tensors.push((n("bias_hh"), vec![4 * h], zeros.clone()));
    };
    cell(&names.encoder, e, l.enc_w_ih, l.enc_w_hh, l.enc_b);
    if d.kind == ModelKind::Anticipation {
        cell(&names.decoder, v + 1, l.dec_w_ih, l.dec_w_hh, l.dec_b);
    }
    let mut seen = BTreeSet::new();
    if let Some((dup, _, _)) = tensors.iter().find(|(n, _, _)| !seen.insert(n.clone())) {
        return Err(format!("two tensors would both be named `{dup}`: give the modules distinct prefixes"));
    }
    let views = tensors
        .iter()
        .map(|(n, shape, data)| TensorView::new(Dtype::F32, shape.clone(), data).map(|t| (n.clone(), t)))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| format!("cannot build the tensors: {e}"))?;
    let mut metadata = BTreeMap::from([(METADATA_KEY.to_string(), json(&ModelOptions::of(d))?)]);
    if let Some(labels) = &model.meta.labels {
        metadata.insert(LABELS_KEY.to_string(), json(labels)?);
    }
    if let Some(features) = model.meta.features.as_ref().and_then(|f| f.names.as_ref()) {
        metadata.insert(FEATURES_KEY.to_string(), json(features)?);
    }
    if let Some(t) = model.meta.temperature {
        // Rust's shortest text of an f32 reads back as the same f32.
        metadata.insert(TEMPERATURE_KEY.to_string(), t.to_string());
    }
    let bytes = safetensors::serialize(views, None).map_err(|e| format!("cannot write the safetensors file: {e}"))?;
    with_metadata(&bytes, &metadata)
}

/// The compact JSON text of a metadata value.
fn json<T: Serialize + ?Sized>(value: &T) -> Result<String, String> {
    serde_json::to_string(value).map_err(|e| format!("cannot write the metadata: {e}"))
}

/// `file` (a safetensors file without metadata) with `metadata` as its `__metadata__`, entries in key order: the
/// safetensors writer takes a `HashMap`, whose order differs from run to run, so the entry is put in its header
/// here. The header stays padded to a multiple of 8 bytes; the result is checked by parsing it.
fn with_metadata(file: &[u8], metadata: &BTreeMap<String, String>) -> Result<Vec<u8>, String> {
    let bad = || "cannot write the safetensors file: the writer's header is not the expected JSON object".to_string();
    let n = file.get(..8).and_then(|b| <[u8; 8]>::try_from(b).ok()).map(u64::from_le_bytes).ok_or_else(bad)?;
    let n = usize::try_from(n).map_err(|_| bad())?;
    let header = file.get(8..8usize.saturating_add(n)).and_then(|h| std::str::from_utf8(h).ok()).ok_or_else(bad)?;
    let rest = header.trim_end().strip_prefix('{').ok_or_else(bad)?;
    let entries = serde_json::to_string(metadata).map_err(|e| format!("cannot write the metadata: {e}"))?;
    let mut text = format!("{{\"__metadata__\":{entries}");
    if !rest.trim_start().starts_with('}') {
        text.push(',');
    }
    text.push_str(rest);
    while !text.len().is_multiple_of(8) {
        text.push(' ');
    }
    let mut out = Vec::with_capacity(8 + text.len() + file.len() - 8 - n);
    out.extend_from_slice(&(text.len() as u64).to_le_bytes());
    out.extend_from_slice(text.as_bytes());
    out.extend_from_slice(&file[8 + n..]);
    let (_, read) = SafeTensors::read_metadata(&out).map_err(|e| format!("cannot write the safetensors file: {e}"))?;
    let back: Option<BTreeMap<String, String>> = read.metadata().as_ref().map(|m| m.clone().into_iter().collect());
    if back.as_ref() != Some(metadata) {
        return Err("cannot write the safetensors file: its metadata does not read back".into());
    }
    Ok(out)
}

/// True when `bytes` look like a safetensors file (an 8-byte header length, then a JSON object) rather than a
/// model blob.
pub fn looks_like_safetensors(bytes: &[u8]) -> bool {
    bytes.len() > 8 && bytes.get(8) == Some(&b'{') && !bytes.starts_with(&predictor_core::format::MAGIC)
}

/// Name, dtype and shape of every tensor of a safetensors file, in file order, and its metadata.
pub fn list_tensors(bytes: &[u8], path: &Path) -> Result<TensorListing, InteropError> {
    let err = |e: safetensors::SafeTensorError| InteropError {
        path: path.to_path_buf(),
        tensor: None,
        message: format!("not a safetensors file: {e}"),
    };
    let (_, header) = SafeTensors::read_metadata(bytes).map_err(err)?;
    SafeTensors::deserialize(bytes).map_err(err)?;
    let mut tensors: Vec<TensorEntry> = header
        .tensors()
        .into_iter()
        .map(|(name, info)| TensorEntry {
            name,
            dtype: format!("{:?}", info.dtype),
            shape: info.shape.clone(),
            offset: info.data_offsets.0,
        })
        .collect();
    tensors.sort_by_key(|t| t.offset);
    let mut metadata: Vec<(String, String)> =
        header.metadata().as_ref().map(|m| m.iter().map(|(k, v)| (k.clone(), v.clone())).collect()).unwrap_or_default();
    metadata.sort();
    Ok(TensorListing { tensors, metadata })
}

/// The tensors and metadata of a safetensors file.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct TensorListing {
    /// Every tensor, in file order.
    pub tensors: Vec<TensorEntry>,
    /// The `__metadata__` entries, sorted by key.
    pub metadata: Vec<(String, String)>,
}

/// One tensor of a [`TensorListing`].
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct TensorEntry {
    /// Tensor name.
    pub name: String,
    /// Stored dtype.
    pub dtype: String,
    /// Shape.
    pub shape: Vec<usize>,
    /// Byte offset of its data.
    pub offset: usize,
}

#[cfg(test)]
mod tests {
    use super::*;
    use predictor_core::capacity::{MAX_EMBED, MAX_FEATURES, MAX_HIDDEN, MAX_VOCAB};
    use std::collections::HashMap;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("host-trainer-interop-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn an_unknown_map_key_lists_every_key() {
        let e = MapFile::parse(r#"{"embed": "x", "nosuch": 1}"#).unwrap_err();
        assert_eq!(
            e,
            "name map: unknown key `nosuch`; the keys are `embed`, `encoder`, `decoder`, `proj`, `kind`, `activation`, \
             `end`, `decoder_start`, `window`, `labels` and `features`"
        );
        // Every listed key is one the map reads.
        let all = r#"{"embed": "a", "encoder": "b", "decoder": "c", "proj": "d", "kind": "anticipation",
            "activation": "relu", "end": true, "decoder_start": "start-token", "window": 3, "labels": ["x"],
            "features": "f"}"#;
        assert!(MapFile::parse(all).is_ok());
    }

    #[test]
    fn the_largest_f64_model_with_both_biases_and_long_names_reads_and_larger_files_do_not() {
        let (f, e, h, v) = (MAX_FEATURES, MAX_EMBED, MAX_HIDDEN, MAX_VOCAB);
        let shapes: Vec<(&str, Vec<usize>)> = vec![
            ("embed.weight", vec![e, f]),
            ("embed.bias", vec![e]),
            ("encoder.weight_ih_l0", vec![4 * h, e]),
            ("encoder.weight_hh_l0", vec![4 * h, h]),
            ("encoder.bias_ih_l0", vec![4 * h]),
            ("encoder.bias_hh_l0", vec![4 * h]),
            ("decoder.weight_ih_l0", vec![4 * h, v + 1]),
            ("decoder.weight_hh_l0", vec![4 * h, h]),
            ("decoder.bias_ih_l0", vec![4 * h]),
            ("decoder.bias_hh_l0", vec![4 * h]),
            ("proj.weight", vec![v, h]),
            ("proj.bias", vec![v]),
        ];
        let data: Vec<Vec<u8>> = shapes.iter().map(|(_, s)| vec![0u8; 8 * s.iter().product::<usize>()]).collect();
        let views: Vec<(String, TensorView<'_>)> = shapes
            .iter()
            .zip(&data)
            .map(|((n, s), d)| (n.to_string(), TensorView::new(Dtype::F64, s.clone(), d).unwrap()))
            .collect();
        // 1 KiB names, as the blob's allowance.
        let name = |prefix: &str, i: usize| format!("{prefix}{i:04}_{}", "x".repeat(1019 - prefix.len()));
        let labels: Vec<String> = (0..v - 1).map(|i| name("label", i)).collect();
        let features: Vec<String> = (0..f).map(|i| name("f", i)).collect();
        let metadata = HashMap::from([
            (LABELS_KEY.to_string(), serde_json::to_string(&labels).unwrap()),
            (FEATURES_KEY.to_string(), serde_json::to_string(&features).unwrap()),
        ]);
        let bytes = safetensors::serialize(views, Some(metadata)).unwrap();
        assert!(bytes.len() as u64 <= MAX_SAFETENSORS_BYTES, "{} bytes", bytes.len());
        let d = scratch("largest");
        let path = d.join("largest.safetensors");
        std::fs::write(&path, &bytes).unwrap();
        let read = read_safetensors_file(&path).unwrap();
        let model = import_safetensors(&read, &path, &NameMap::default(), &ModelOptions::default()).unwrap();
        assert_eq!(model.dims.param_count(), crate::export::MAX_PARAMS);
        assert_eq!(model.meta.features.as_ref().and_then(|m| m.names.as_ref()), Some(&features));
        // `inspect`'s read takes it too.
        assert_eq!(crate::export::read_file(&path).unwrap(), bytes);

        // One byte over, and a device that never ends: refused naming the file.
        let over = d.join("over.safetensors");
        std::fs::File::create(&over).unwrap().set_len(MAX_SAFETENSORS_BYTES + 1).unwrap();
        let e = read_safetensors_file(&over).unwrap_err();
        assert_eq!(e.path, over);
        assert!(e.to_string().starts_with(&format!("{}: the file is ", over.display())), "{e}");
        assert!(crate::export::read_file(&over).is_err());
        if Path::new("/dev/zero").exists() {
            let e = read_safetensors_file(Path::new("/dev/zero")).unwrap_err().to_string();
            assert!(e.starts_with("/dev/zero: the input goes on past the limit of 10.15 MiB"), "{e}");
            let e = MapFile::read(Path::new("/dev/zero")).unwrap_err().to_string();
            assert!(e.starts_with("/dev/zero: the input goes on past the limit of 8 MiB"), "{e}");
        }
        let map = d.join("map.json");
        std::fs::write(&map, br#"{"embed": "net.embed"}"#).unwrap();
        assert_eq!(MapFile::read(&map).unwrap().names.embed, "net.embed");
        let e = MapFile::read(&d.join("missing.json")).unwrap_err().to_string();
        assert!(e.contains("missing.json") && e.contains("cannot read"), "{e}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
