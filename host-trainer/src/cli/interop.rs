//! `anticipate import` and `anticipate export`: PyTorch weights in `safetensors` files to model blobs and back
//! (see [`crate::interop`] for the names, layouts and conversions), and `inspect` of a safetensors file.

use crate::error::AppError;
use crate::export::OwnedModel;
use crate::interop::{
    self, ActivationName, GivenNames, KindName, LstmNames, MapFile, ModelOptions, NameMap, StartName, TensorListing,
};
use clap::{Args, ValueEnum};
use std::path::{Path, PathBuf};

/// Model kind on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum KindFlag {
    /// The encoder-decoder anticipation model.
    Anticipation,
    /// The per-frame intention-recognition model.
    Intention,
}

/// The options of `import`.
#[derive(Args, Debug)]
pub struct ImportArgs {
    /// The safetensors file (PyTorch tensor names, see the README).
    #[arg(long)]
    pub safetensors: PathBuf,
    /// A JSON name map: module prefixes `embed`, `encoder`, `decoder`, `proj`, any of the options below, and
    /// `labels` and `features` (lists of names).
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Output model blob (written atomically).
    #[arg(long)]
    pub out: PathBuf,
    /// Model kind (default: anticipation when the file has decoder tensors).
    #[arg(long, value_enum)]
    pub kind: Option<KindFlag>,
    /// Embedding activation (default relu).
    #[arg(long, value_enum)]
    pub activation: Option<ActivationName>,
    /// Whether the last action (V - 1) is END (default true for anticipation).
    #[arg(long)]
    pub end: Option<bool>,
    /// The decoder's first input (default start-token).
    #[arg(long, value_enum)]
    pub decoder_start: Option<StartName>,
    /// Context window W in frames, 0 = streaming (default 3).
    #[arg(long)]
    pub window: Option<u16>,
    /// The names to write into the blob.
    #[command(flatten)]
    pub names: super::upgrade::NameArgs,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

impl ImportArgs {
    fn flag_options(&self) -> ModelOptions {
        ModelOptions {
            kind: self.kind.map(|k| match k {
                KindFlag::Anticipation => KindName::Anticipation,
                KindFlag::Intention => KindName::Intention,
            }),
            activation: self.activation,
            end: self.end,
            decoder_start: self.decoder_start,
            window: self.window,
        }
    }
}

/// The options of `export`.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The model blob.
    #[arg(long)]
    pub model: PathBuf,
    /// Output safetensors file (written atomically).
    #[arg(long)]
    pub safetensors: PathBuf,
    /// A JSON name map giving the module prefixes (its model options and names are ignored: the blob has its own).
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// LSTM tensor names: `cell` (nn.LSTMCell: weight_ih, ...) or `lstm` (nn.LSTM: weight_ih_l0, ...).
    #[arg(long, value_enum, default_value_t = LstmNames::Cell)]
    pub lstm_names: LstmNames,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

fn read(path: &Path) -> Result<Vec<u8>, AppError> {
    Ok(interop::read_safetensors_file(path)?)
}

/// Runs `import`: refuses a model that neither `--labels`, the map's `labels` nor the file's metadata names the labels
/// of, before writing anything.
pub fn import(args: &ImportArgs) -> Result<(), AppError> {
    let mut inputs = vec![("safetensors", args.safetensors.as_path())];
    if let Some(m) = &args.map {
        inputs.push(("map", m.as_path()));
    }
    super::check::output_file("out", &args.out, &inputs)?;
    let map = args.map.as_deref().map(MapFile::read).transpose()?.unwrap_or_default();
    let bytes = read(&args.safetensors)?;
    let options = args.flag_options().or(map.options);
    let in_map = |key: &str| match &args.map {
        Some(p) => format!("`{key}` of the name map {}", p.display()),
        None => format!("`{key}` of the name map"),
    };
    let given = GivenNames {
        labels: args
            .names
            .labels
            .clone()
            .map(|l| (l, "--labels".to_string()))
            .or_else(|| map.labels.clone().map(|l| (l, in_map(interop::LABELS_KEY)))),
        features: args
            .names
            .features_names
            .clone()
            .map(|l| (l, "--features-names".to_string()))
            .or_else(|| map.features.clone().map(|l| (l, in_map(interop::FEATURES_KEY)))),
    };
    let model = interop::import_named(&bytes, &args.safetensors, &map.names, &options, &given)?;
    let Some(labels) = &model.meta.labels else {
        return Err(AppError::Usage(format!(
            "{}: no label names for the model's {} ids: give them in id order with --labels a,b,..., as a `labels` \
             list in the --map file, or as a `{}` entry in the file's __metadata__ (a JSON array string or a \
             comma-separated list)",
            args.safetensors.display(),
            model.dims.vocab,
            interop::LABELS_KEY
        )));
    };
    let written = model.save(&args.out)?;
    let d = model.dims;
    let features = match model.meta.features.as_ref().and_then(|f| f.names.as_ref()) {
        Some(n) => format!("{} named feature columns", n.len()),
        None => "feature columns by position".to_string(),
    };
    let kind = match d.kind {
        predictor_core::ModelKind::Anticipation => "anticipation",
        predictor_core::ModelKind::Intention => "intention",
    };
    let value = serde_json::json!({
        "model": args.out.display().to_string(),
        "safetensors": args.safetensors.display().to_string(),
        "kind": kind,
        "features": d.features,
        "embed": d.embed,
        "hidden": d.hidden,
        "vocab": d.vocab,
        "parameters": model.params.len(),
        "labels": labels,
        "feature_names": model.meta.features.as_ref().and_then(|f| f.names.clone()),
        "bytes": written,
    });
    super::emit(args.json, super::is_stdout(&args.out), &value, || {
        format!(
            "imported {}: {kind} model, F = {}, E = {}, H = {}, V = {}, {} weights, labels {}, {features}; wrote {} \
             ({written} bytes)",
            args.safetensors.display(),
            d.features,
            d.embed,
            d.hidden,
            d.vocab,
            model.params.len(),
            labels.join(", "),
            args.out.display()
        )
    });
    Ok(())
}

/// Runs `export`.
pub fn export(args: &ExportArgs) -> Result<(), AppError> {
    let mut inputs = vec![("model", args.model.as_path())];
    if let Some(m) = &args.map {
        inputs.push(("map", m.as_path()));
    }
    super::check::output_file("safetensors", &args.safetensors, &inputs)?;
    let names = match &args.map {
        Some(p) => MapFile::read(p)?.names,
        None => NameMap::default(),
    };
    let model = OwnedModel::read(&args.model)?;
    let bytes = interop::export_safetensors(&model, &names, args.lstm_names).map_err(|message| {
        AppError::Interop(interop::InteropError { path: args.safetensors.clone(), tensor: None, message })
    })?;
    crate::data::write_atomic(&args.safetensors, &bytes)?;
    let value = serde_json::json!({
        "safetensors": args.safetensors.display().to_string(),
        "model": args.model.display().to_string(),
        "bytes": bytes.len(),
        "parameters": model.params.len(),
        "labels": model.meta.labels,
    });
    super::emit(args.json, super::is_stdout(&args.safetensors), &value, || {
        format!(
            "wrote {} ({} bytes, {} weights{})",
            args.safetensors.display(),
            bytes.len(),
            model.params.len(),
            if model.meta.labels.is_some() { ", with the label names" } else { "" }
        )
    });
    Ok(())
}

/// `inspect` of a safetensors file: every tensor, the metadata, and the model it imports as with default names.
pub fn inspect(path: &Path, bytes: &[u8], json: bool) -> Result<(), AppError> {
    let listing: TensorListing = interop::list_tensors(bytes, path)?;
    let imported = interop::import_safetensors(bytes, path, &NameMap::default(), &ModelOptions::default());
    if json {
        let value = serde_json::json!({
            "format": "safetensors",
            "tensors": listing.tensors,
            "metadata": listing.metadata,
            "imports_as": imported.as_ref().ok().map(|m| ModelOptions::of(&m.dims)),
            "import_error": imported.as_ref().err().map(|e| e.to_string()),
        });
        match serde_json::to_string_pretty(&value) {
            Ok(s) => println!("{s}"),
            Err(e) => eprintln!("cannot serialise the report: {e}"),
        }
        return Ok(());
    }
    println!("{}: safetensors, {} tensors", path.display(), listing.tensors.len());
    for t in &listing.tensors {
        println!("  {:<28} {:<5} {:?}", t.name, t.dtype, t.shape);
    }
    for (k, v) in &listing.metadata {
        println!("  metadata {k}: {v}");
    }
    match imported {
        Ok(m) => {
            let d = m.dims;
            println!(
                "  imports with the default names: {:?} model, F = {}, E = {}, H = {}, V = {}, {} weights",
                d.kind,
                d.features,
                d.embed,
                d.hidden,
                d.vocab,
                m.params.len()
            );
        }
        Err(e) => println!("  does not import with the default names: {e}"),
    }
    Ok(())
}
