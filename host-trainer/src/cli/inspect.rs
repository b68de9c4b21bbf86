//! `anticipate inspect --model M [--json]`: a model blob's header (dimensions, parameter counts, sizes, checksum) and
//! every section (labels, feature columns, recipe, training record, temperature, sections of unknown kinds), or a
//! safetensors file's tensors.

use super::{interop, print_json};
use crate::error::AppError;
use crate::export::{AnyModel, model_error, read_file};
use predictor_core::format::{Blob, HEADER_LEN, SectionKind};
use serde::Serialize;
use serde_json::Value;
use std::path::Path;

/// Feature names shown in the text output before the rest are counted.
const SHOWN_FEATURES: usize = 8;

/// What `inspect` reports.
#[derive(Serialize)]
struct Inspection {
    format_version: u16,
    kind: String,
    scalar: String,
    features: u16,
    embed: u16,
    hidden: u16,
    vocab: u16,
    activation: String,
    has_end: bool,
    /// `start-token`, or `last-observed` (trained with `--start-from-last`).
    decoder_start: String,
    /// `window` (the encoder runs over the last `window` frames) or `streaming`.
    context: String,
    /// W, for a window context.
    #[serde(skip_serializing_if = "Option::is_none")]
    window: Option<u16>,
    parameters: usize,
    blocks: Vec<Block>,
    /// The blob's length: `header_bytes + weights_bytes + sections_bytes`.
    bytes: usize,
    header_bytes: usize,
    weights_bytes: usize,
    sections_bytes: usize,
    crc32: String,
    /// Fixed point only: fractional bits of the input frame and of the embedding, and the scale granularity.
    #[serde(skip_serializing_if = "Option::is_none")]
    fixed: Option<FixedInfo>,
    /// The label names in id order (END's last when the model has END), null without a labels section.
    labels: Option<Vec<String>>,
    /// The feature columns' record, null without a features section.
    feature_columns: Option<FeatureColumns>,
    /// The recipe (JSON as written; a text that is not JSON as a string), null without one.
    recipe: Option<Value>,
    /// The training record (as the recipe).
    training: Option<Value>,
    /// The recipe and the training record as stored, for the text report.
    #[serde(skip)]
    texts: [Option<String>; 2],
    /// The probabilities' temperature, null without one.
    temperature: Option<f32>,
    /// Every section record in blob order.
    sections: Vec<SectionInfo>,
    /// The records of kinds this host does not know.
    unknown_sections: Vec<SectionInfo>,
}

/// One weight block: its PyTorch-style name and size.
#[derive(Serialize)]
struct Block {
    name: String,
    parameters: usize,
}

/// The fixed-point formats of a blob.
#[derive(Serialize)]
struct FixedInfo {
    frac_in: u32,
    frac_emb: u32,
}

/// A features section.
#[derive(Serialize)]
struct FeatureColumns {
    count: u16,
    /// The FNV-1a hash of the names, 16 hex digits.
    hash: String,
    /// The names, null when the blob carries only the count and hash.
    names: Option<Vec<String>>,
}

/// One section record.
#[derive(Serialize)]
struct SectionInfo {
    /// The kind code.
    kind: u16,
    /// The kind's name, null for an unknown kind.
    name: Option<&'static str>,
    /// The record's offset from the blob's start.
    offset: usize,
    /// The body's length.
    bytes: usize,
}

/// Runs `inspect` on a model blob or (by its first bytes) a safetensors file.
pub fn run(path: &Path, json: bool) -> Result<(), AppError> {
    let bytes = read_file(path)?;
    if crate::interop::looks_like_safetensors(&bytes) {
        return interop::inspect(&crate::data::shown_path(path), &bytes, json);
    }
    let any = AnyModel::from_blob(bytes.clone(), path)?;
    let blob = Blob::parse(&bytes).map_err(|error| model_error(path, error))?;
    let header = *blob.header();
    let d = header.dims;
    let l = d.layout();
    let fixed = match any.core(path)? {
        crate::eval::CoreModel::Fixed(q) => Some(FixedInfo { frac_in: q.frac_in(), frac_emb: q.frac_emb() }),
        crate::eval::CoreModel::F32(_) => None,
    };
    let blocks: Vec<Block> = l
        .blocks()
        .into_iter()
        .filter(|(_, r)| r.1 > r.0)
        .map(|(n, r)| Block { name: n.to_string(), parameters: r.1 - r.0 })
        .collect();
    // The spellings of the CLI's own flags (`--kind`, `--activation`, `--start-from-last`, `--window`), so a script
    // can pass what it reads back to `train`.
    let kind = match d.kind {
        predictor_core::ModelKind::Anticipation => "anticipation",
        predictor_core::ModelKind::Intention => "intention",
    };
    let activation = match d.activation {
        predictor_core::Activation::Identity => "identity",
        predictor_core::Activation::Relu => "relu",
        predictor_core::Activation::Tanh => "tanh",
    };
    let decoder_start = match d.decoder_start {
        predictor_core::DecoderStart::StartToken => "start-token",
        predictor_core::DecoderStart::LastObserved => "last-observed",
    };
    let (context, window) = match d.context {
        predictor_core::ContextMode::Window(w) => ("window", Some(w)),
        predictor_core::ContextMode::Streaming => ("streaming", None),
    };
    let scalar = match header.scalar {
        predictor_core::ScalarKind::F32 => "f32",
        predictor_core::ScalarKind::I8 => "int8",
        predictor_core::ScalarKind::I16 => "int16",
    };
    let as_json = |text: &str| serde_json::from_str(text).unwrap_or_else(|_| Value::String(text.to_string()));
    let sections: Vec<SectionInfo> = blob
        .sections()
        .map(|s| SectionInfo {
            kind: s.kind,
            name: SectionKind::from_code(s.kind).map(SectionKind::name),
            offset: s.offset,
            bytes: s.body.len(),
        })
        .collect();
    let unknown_sections = sections
        .iter()
        .filter(|s| s.name.is_none())
        .map(|s| SectionInfo { kind: s.kind, name: None, offset: s.offset, bytes: s.bytes })
        .collect();
    let info = Inspection {
        format_version: u16::from_le_bytes([bytes[4], bytes[5]]),
        kind: kind.to_string(),
        scalar: scalar.to_string(),
        features: d.features,
        embed: d.embed,
        hidden: d.hidden,
        vocab: d.vocab,
        activation: activation.to_string(),
        has_end: d.has_end,
        decoder_start: decoder_start.to_string(),
        context: context.to_string(),
        window,
        parameters: l.total,
        blocks,
        bytes: bytes.len(),
        header_bytes: HEADER_LEN,
        weights_bytes: header.weights_len,
        sections_bytes: header.sections_len,
        crc32: format!("{:08x}", header.crc),
        fixed,
        labels: blob.labels().map(|n| n.map(str::to_string).collect()),
        feature_columns: blob.features().map(|f| FeatureColumns {
            count: f.count,
            hash: format!("{:016x}", f.hash),
            names: f.names.map(|n| n.map(str::to_string).collect()),
        }),
        recipe: blob.recipe().map(as_json),
        training: blob.training().map(as_json),
        texts: [blob.recipe().map(str::to_string), blob.training().map(str::to_string)],
        temperature: blob.temperature(),
        sections,
        unknown_sections,
    };
    if json {
        print_json(&info);
        return Ok(());
    }
    print_text(path, &info);
    Ok(())
}

/// The text report.
fn print_text(path: &Path, info: &Inspection) {
    println!("{}: {} model, {} weights, format v{}", path.display(), info.kind, info.scalar, info.format_version);
    println!(
        "  F = {}, E = {}, H = {}, V = {}{}, activation {}, decoder start {}, context {}",
        info.features,
        info.embed,
        info.hidden,
        info.vocab,
        if info.has_end { " (incl. END)" } else { "" },
        info.activation,
        info.decoder_start,
        match info.window {
            Some(w) => format!("window of {w} frames"),
            None => info.context.clone(),
        }
    );
    if let Some(fx) = &info.fixed {
        println!("  fixed point: input Q{}, embedding Q{}, states Q15/Q24, scores Q16", fx.frac_in, fx.frac_emb);
    }
    for b in &info.blocks {
        println!("  {:<20} {:>7}", b.name, b.parameters);
    }
    println!("  {:<20} {:>7}", "parameters", info.parameters);
    match &info.labels {
        Some(l) => println!("  labels ({}): {}", l.len(), l.join(", ")),
        None => println!(
            "  labels: none (evaluate and predict refuse this model until they are added: anticipate upgrade {} NEW \
             --labels a,b,...)",
            path.display()
        ),
    }
    match &info.feature_columns {
        Some(f) => {
            let names = match &f.names {
                None => "no names".to_string(),
                Some(n) => crate::meta::ellipsis(n, SHOWN_FEATURES),
            };
            println!("  features ({} columns, hash {}): {names}", f.count, f.hash);
        }
        None => println!("  features: none (data columns are taken in order, by count)"),
    }
    let [recipe, training] = &info.texts;
    println!("  recipe: {}", recipe.as_deref().unwrap_or("none"));
    println!("  training: {}", training.as_deref().unwrap_or("none"));
    match info.temperature {
        Some(t) => println!("  temperature: {t}"),
        None => println!("  temperature: none"),
    }
    for s in &info.unknown_sections {
        println!("  section of unknown kind {} (0x{:04x}): {} bytes at byte {}", s.kind, s.kind, s.bytes, s.offset);
    }
    println!(
        "  {} bytes ({} header + {} weights + {} sections in {} record{}), CRC-32 {}",
        info.bytes,
        info.header_bytes,
        info.weights_bytes,
        info.sections_bytes,
        info.sections.len(),
        if info.sections.len() == 1 { "" } else { "s" },
        info.crc32
    );
}
