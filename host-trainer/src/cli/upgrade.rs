//! `anticipate upgrade OLD NEW`: a model blob of format version 1 (or 2) rewritten as version 2, with the same
//! weights bit for bit and the label names (and feature column names) the version-1 format had no room for.
//!
//! Version 1, which the core no longer reads, is read here, on the host, exactly as the version-1 core read it: a
//! 28-byte header (magic `ANTM`, u16 version 1, then the fields of offsets 6..20 that version 2 keeps where they
//! were, the u32 payload length at 20 and a CRC-32 at 24 over bytes 0..24 followed by the payload), then the
//! payload at 28. For f32 weights the payload is a postcard sequence (a varint count, then each weight as 4
//! little-endian bytes), which are exactly version 2's weight bytes once the count is dropped; for the fixed-point
//! kinds it is the layout of `predictor_core::fixed::model`, which version 2 keeps unchanged.

use super::check::same_file;
use crate::error::AppError;
use crate::export::read_model_file;
use crate::meta::{ModelMeta, feature_list, label_list, section_refs};
use clap::Args;
use predictor_core::format::{Blob, FORMAT_VERSION, HEADER_LEN, MAGIC, SectionKind};
use predictor_core::host::{crc32, encode_raw, header_crc};
use predictor_core::{Dims, Field, LoadError, ScalarKind};
use std::path::{Path, PathBuf};

/// The options of `upgrade`.
#[derive(Args, Debug)]
pub struct UpgradeArgs {
    /// The blob to convert: format version 1 (f32 or fixed-point weights) or 2.
    #[arg(value_name = "OLD")]
    pub old: PathBuf,
    /// The version-2 blob to write (atomically: a temporary file, then a rename); must not be OLD itself.
    #[arg(value_name = "NEW")]
    pub new: PathBuf,
    /// The names to write into NEW.
    #[command(flatten)]
    pub names: NameArgs,
    /// Print the result as JSON.
    #[arg(long)]
    pub json: bool,
}

/// The names a command writes into a blob (`upgrade`, `import`), each list comma-separated with the spaces around
/// a name trimmed.
#[derive(Args, Debug, Clone, Default)]
pub struct NameArgs {
    /// The label names in id order: V names, or, for an anticipation model with END, V - 1 names with END appended
    /// (so for V = 4 with END `a,b,c` and `a,b,c,END` are the same). `upgrade`: replaces a version-2 blob's labels
    /// (without it a version-1 blob is written without label names, which `evaluate` and `predict` refuse until
    /// they are added); `import`: wins over the name map's `labels` and the file's `__metadata__` entry `labels`
    /// (a JSON array string or a comma-separated list), one of which must name the labels.
    #[arg(long, value_delimiter = ',', value_name = "a,b,...", value_parser = crate::meta::trimmed_name)]
    pub labels: Option<Vec<String>>,
    /// The feature column names in order (F names): data columns are then matched to the model's by name.
    /// `upgrade`: replaces a version-2 blob's names, refused when the blob records only the hash of its columns'
    /// names and these do not hash to it; `import`: wins over the map's `features` and the file's `__metadata__`
    /// entry `features` (without any, data columns are taken in order).
    #[arg(
        long = "features-names",
        alias = "feature-names",
        value_delimiter = ',',
        value_name = "a,b,...",
        value_parser = crate::meta::trimmed_name
    )]
    pub features_names: Option<Vec<String>>,
}

/// Length of a version-1 header.
const V1_HEADER_LEN: usize = 28;

/// A blob read for upgrading: its version, dimensions, scalar kind, weight bytes (in version 2's layout, which for
/// every scalar kind is version 1's without the postcard count), its sections as they are (kind, body; none for
/// version 1) and what they say.
#[derive(Debug)]
struct Source {
    version: u16,
    dims: Dims,
    scalar: ScalarKind,
    weights: Vec<u8>,
    sections: Vec<(u16, Vec<u8>)>,
    meta: ModelMeta,
}

/// Runs `upgrade`.
pub fn run(args: &UpgradeArgs) -> Result<(), AppError> {
    let piped = args.old == Path::new("-") && args.new == Path::new("-");
    if !piped && same_file(&args.old, &args.new) {
        return Err(AppError::Usage(format!(
            "upgrade: NEW ({}) is OLD itself: write the upgraded blob to another path (and rename it afterwards if \
             you want it under the old name)",
            args.new.display()
        )));
    }
    super::check::output_file("new", &args.new, &[("old", &args.old)]).map_err(|e| match e {
        AppError::Usage(m) => AppError::Usage(m.replacen("--new ", "NEW ", 1).replace("the --old file", "OLD")),
        other => other,
    })?;
    let bytes = read_model_file(&args.old)?;
    let src = read_source(&bytes, &args.old)?;
    // Only the sections named on the command line are rewritten; every other one is kept byte for byte.
    let mut meta =
        ModelMeta { labels: src.meta.labels.clone(), features: src.meta.features.clone(), ..ModelMeta::default() };
    if let Some(names) = &args.names.labels {
        meta.labels = Some(label_list(&src.dims, names).map_err(|m| AppError::Usage(format!("--labels: {m}")))?);
    }
    if let Some(names) = &args.names.features_names {
        let features = feature_list(&src.dims, names).map_err(|m| AppError::Usage(format!("--features-names: {m}")))?;
        if let Some(old) = src.meta.features.as_ref().filter(|f| f.names.is_none() && f.hash != features.hash) {
            return Err(AppError::Usage(format!(
                "--features-names: these names hash to {:016x}, but {} records the hash {:016x} of the columns it \
                 was trained on: they are not its columns' names",
                features.hash,
                args.old.display(),
                old.hash
            )));
        }
        meta.features = Some(features);
    }
    let named = [SectionKind::Labels.code(), SectionKind::Features.code()];
    let mut sections = meta.section_bodies()?;
    sections.extend(src.sections.iter().filter(|(kind, _)| !named.contains(kind)).cloned());
    let blob = write_v2(&src.dims, src.scalar, &src.weights, &sections, meta.labels.as_deref(), &args.new)?;
    crate::data::write_atomic(&args.new, &blob)?;
    let scalar = match src.scalar {
        ScalarKind::F32 => "f32",
        ScalarKind::I8 => "int8",
        ScalarKind::I16 => "int16",
    };
    let value = serde_json::json!({
        "old": args.old.display().to_string(),
        "old_version": src.version,
        "old_bytes": bytes.len(),
        "new": args.new.display().to_string(),
        "new_version": FORMAT_VERSION,
        "new_bytes": blob.len(),
        "weights": scalar,
        "weight_bytes": src.weights.len(),
        "labels": meta.labels,
    });
    super::emit(args.json, super::is_stdout(&args.new), &value, || {
        format!(
            "upgraded {} (format v{}, {scalar} weights, {} bytes) to {} (format v{FORMAT_VERSION}, {} bytes, the \
             same {} weight bytes){}",
            args.old.display(),
            src.version,
            bytes.len(),
            args.new.display(),
            blob.len(),
            src.weights.len(),
            match &meta.labels {
                Some(l) => format!("; labels {}", l.join(", ")),
                None => String::new(),
            }
        )
    });
    if meta.labels.is_none() {
        eprintln!(
            "warning: {} carries no label names: evaluate and predict refuse it until they are added with \
             `anticipate upgrade {} NEWER --labels a,b,...` (in id order{})",
            args.new.display(),
            args.new.display(),
            if src.dims.has_end { ", END last or left out" } else { "" }
        );
    }
    Ok(())
}

/// Reads a blob of format version 1 or 2 (`path` is named in errors) and checks it whole: header, checksum,
/// dimensions, sections, the weights' length, layout and finiteness.
fn read_source(bytes: &[u8], path: &Path) -> Result<Source, AppError> {
    let model_err = |error| AppError::Model { path: path.to_path_buf(), error };
    let version = match bytes.get(4..6) {
        Some(&[a, b]) if bytes.starts_with(&MAGIC) => u16::from_le_bytes([a, b]),
        _ => {
            // Too short or not a blob: the core's own error says which.
            return Err(model_err(Blob::parse(bytes).err().unwrap_or(LoadError::BadMagic)));
        }
    };
    if version == 1 {
        return read_v1(bytes, path);
    }
    let blob = Blob::parse(bytes).map_err(model_err)?;
    let header = *blob.header();
    check_weights(bytes, header.scalar, header.dims.param_count()).map_err(model_err)?;
    Ok(Source {
        version,
        dims: header.dims,
        scalar: header.scalar,
        weights: blob.weights().to_vec(),
        sections: blob.sections().map(|s| (s.kind, s.body.to_vec())).collect(),
        meta: ModelMeta::from_blob(&blob),
    })
}

/// Loads a checked version-2 blob's weights through the core: f32 count and finiteness, or the fixed-point layout.
fn check_weights(blob: &[u8], scalar: ScalarKind, params: usize) -> Result<(), LoadError> {
    match scalar {
        ScalarKind::F32 => predictor_core::load(blob, &mut vec![0.0f32; params]).map(|_| ()),
        ScalarKind::I8 | ScalarKind::I16 => predictor_core::fixed::load(blob).map(|_| ()),
    }
}

/// Reads a version-1 blob, checking what the version-1 core checked, in its order: length, magic, version, total
/// length, checksum, header values, dimensions against the capacities, the weights' count and values.
fn read_v1(bytes: &[u8], path: &Path) -> Result<Source, AppError> {
    let err = |message: String| {
        AppError::Input(format!("{}: not a usable model blob (format version 1): {message}", path.display()))
    };
    let load_err = |e: LoadError| err(e.to_string());
    if bytes.len() < V1_HEADER_LEN {
        return Err(load_err(LoadError::Truncated { needed: V1_HEADER_LEN, got: bytes.len() }));
    }
    let u32_at = |at: usize| u32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]);
    let payload_len = u32_at(20) as usize;
    let total = V1_HEADER_LEN.saturating_add(payload_len);
    if bytes.len() < total {
        return Err(load_err(LoadError::Truncated { needed: total, got: bytes.len() }));
    }
    if bytes.len() > total {
        return Err(load_err(LoadError::TrailingBytes));
    }
    let (header, payload) = bytes.split_at(V1_HEADER_LEN);
    let stored = u32_at(24);
    let computed = crc32(crc32(0, &header[..24]), payload);
    if stored != computed {
        return Err(load_err(LoadError::Checksum { stored, computed }));
    }
    let scalar = match header[6] {
        0 => ScalarKind::F32,
        1 => ScalarKind::I8,
        2 => ScalarKind::I16,
        value => return Err(load_err(LoadError::UnknownValue { field: Field::ScalarKind, value })),
    };
    let (weights, count) = match scalar {
        ScalarKind::F32 => {
            let (count, at) = varint(payload)
                .ok_or_else(|| err("the payload does not start with a weight count (a postcard varint)".to_string()))?;
            let weights = &payload[at..];
            let implied = u64::try_from(weights.len() / 4).unwrap_or(u64::MAX);
            if !weights.len().is_multiple_of(4) || implied != count {
                return Err(err(format!(
                    "the payload announces {count} weights but holds {} bytes of them ({} weights)",
                    weights.len(),
                    weights.len() as f64 / 4.0
                )));
            }
            (weights, Some(count))
        }
        ScalarKind::I8 | ScalarKind::I16 => (payload, None),
    };
    // The same header fields at offsets 6..20 in a version-2 header around the same weights: the core checks the
    // header values, the dimensions and the weights as it checks any blob.
    let mut v2 = Vec::with_capacity(HEADER_LEN + weights.len());
    v2.extend_from_slice(&MAGIC);
    v2.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    v2.extend_from_slice(&header[6..20]);
    v2.extend_from_slice(&(weights.len() as u32).to_le_bytes());
    v2.extend_from_slice(&[0; 8]);
    v2.extend_from_slice(weights);
    let crc = header_crc(&v2);
    v2[28..32].copy_from_slice(&crc.to_le_bytes());
    let dims = Blob::parse(&v2).map_err(load_err)?.header().dims;
    if let Some(count) = count {
        let expected = dims.param_count();
        if count != expected as u64 {
            return Err(load_err(LoadError::ParamCount { expected, got: count as usize }));
        }
    }
    check_weights(&v2, scalar, dims.param_count()).map_err(load_err)?;
    Ok(Source { version: 1, dims, scalar, weights: weights.to_vec(), sections: Vec::new(), meta: ModelMeta::default() })
}

/// A postcard varint (LEB128, at most 10 bytes for a u64) at the start of `bytes`: its value and length.
fn varint(bytes: &[u8]) -> Option<(u64, usize)> {
    let mut value = 0u64;
    for (i, &b) in bytes.iter().take(10).enumerate() {
        let part = u64::from(b & 0x7F);
        if i == 9 && part > 1 {
            return None;
        }
        value |= part << (7 * i);
        if b & 0x80 == 0 {
            return Some((value, i + 1));
        }
    }
    None
}

/// The version-2 blob of `weights` (in the layout of `scalar`) with `sections` (kind, body), checked before it is
/// returned: the core parses it and loads its weights, which must be the given bytes, and its labels must read back
/// as `labels` (`path` is the output, named in errors).
fn write_v2(
    dims: &Dims,
    scalar: ScalarKind,
    weights: &[u8],
    sections: &[(u16, Vec<u8>)],
    labels: Option<&[String]>,
    path: &Path,
) -> Result<Vec<u8>, AppError> {
    let refs = section_refs(sections);
    let area = predictor_core::host::area_len(&refs);
    let mut out = vec![0u8; HEADER_LEN + weights.len() + area];
    let n = encode_raw(dims, scalar, weights, &refs, &mut out)
        .map_err(|e| AppError::Capacity(format!("{}: cannot encode the upgraded model: {e}", path.display())))?;
    out.truncate(n);
    let fail = |why: String| {
        AppError::Capacity(format!("{}: the upgraded blob does not check ({why}); nothing was written", path.display()))
    };
    let blob = Blob::parse(&out).map_err(|e| fail(e.to_string()))?;
    if blob.weights() != weights || blob.header().dims != *dims || blob.header().scalar != scalar {
        return Err(fail("its header or weights differ from the old blob's".into()));
    }
    check_weights(&out, scalar, dims.param_count()).map_err(|e| fail(e.to_string()))?;
    let read: Option<Vec<&str>> = blob.labels().map(Iterator::collect);
    if read != labels.map(|l| l.iter().map(String::as_str).collect()) {
        return Err(fail("its labels do not read back as given".into()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn varints_as_postcard_writes_them() {
        assert_eq!(varint(&[0]), Some((0, 1)));
        assert_eq!(varint(&[0x7F, 9]), Some((127, 1)));
        assert_eq!(varint(&[0x80, 0x01]), Some((128, 2)));
        assert_eq!(varint(&[0xB9, 0x4F]), Some((10169, 2)));
        assert_eq!(varint(&[0x80, 0x80]), None, "runs off the end");
        assert_eq!(varint(&[]), None);
        let max = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0x01];
        assert_eq!(varint(&max), Some((u64::MAX, 10)));
        let over = [0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0x02];
        assert_eq!(varint(&over), None, "beyond u64");
    }

    #[test]
    fn the_same_path_is_the_same_file() {
        let d = std::env::temp_dir().join(format!("anticipate-same-file-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let a = d.join("a.model");
        std::fs::write(&a, b"x").unwrap();
        assert!(same_file(&a, &a));
        assert!(same_file(&a, &d.join(".").join("a.model")));
        assert!(!same_file(&a, &d.join("b.model")));
        std::fs::remove_dir_all(&d).unwrap();
    }
}
