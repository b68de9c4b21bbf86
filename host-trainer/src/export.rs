//! Model blobs on disk: export a trained model with its metadata sections (checked against the controller's
//! capacities, written atomically) and load one back with errors that name the file.
//!
//! A read takes at most [`MAX_BLOB_BYTES`], the largest blob the core's capacities allow with generous sections,
//! so `/dev/zero` or a wrong file given as a model is refused at once instead of filling the memory. The path `-`
//! reads the blob from standard input (errors call it `<stdin>`).

use crate::error::AppError;
use crate::meta::{ModelMeta, section_refs};
use predictor_core::capacity::{MAX_EMBED, MAX_FEATURES, MAX_HIDDEN, MAX_VOCAB};
use predictor_core::format::{Blob, HEADER_LEN};
use predictor_core::host::{blob_len, encode};
use predictor_core::{Dims, LoadError, Model, load};
use std::path::Path;

/// The most weights a model within the core's capacities has: [`Dims::param_count`] of the anticipation model
/// (which has a decoder the intention model lacks) at F = `MAX_FEATURES`, E = `MAX_EMBED`, H = `MAX_HIDDEN`,
/// V = `MAX_VOCAB`, from the layout of `predictor_core::model`: the embedding E x F + E, two LSTM cells
/// 4H x (input + H) + 4H with inputs E and V + 1 (START), the projection V x H + V. 281 552 at the capacities of
/// this core.
pub const MAX_PARAMS: usize = {
    let (f, e, h, v) = (MAX_FEATURES, MAX_EMBED, MAX_HIDDEN, MAX_VOCAB);
    (e * f + e) + (4 * h * (e + h) + 4 * h) + (4 * h * (v + 1 + h) + 4 * h) + (v * h + v)
};

/// What a model file may hold beyond its header and weights, for the bound of a read: 8 MiB. The sections are
/// `MAX_FEATURES` feature names (4 096 names of up to 1 KiB each with their 2-byte lengths: 4 MiB and 8 KiB; the
/// names of real data are column headers of a few dozen bytes), `MAX_VOCAB` label names (16 names at the format's
/// limit of 65 535 bytes each: 1 MiB and 32 bytes), and 3 MiB for the recipe and the training record (JSON of a few
/// KiB), the temperature (4 bytes), the 12-byte frames and paddings, and a user's own sections. A safetensors file's
/// header (the tensor index, a few KiB, and the same names in its metadata) gets the same allowance.
pub const SECTIONS_ALLOWANCE: usize = 8 << 20;

/// The largest model blob a read accepts, in bytes: the 32-byte header, 4 bytes an f32 weight for [`MAX_PARAMS`]
/// weights (the fixed-point kinds take at most 2 bytes a weight plus a few per row, less), and
/// [`SECTIONS_ALLOWANCE`]: 9 514 848 bytes (9.07 MiB) at this core's capacities. No blob the core loads is larger
/// unless its sections are beyond that allowance.
pub const MAX_BLOB_BYTES: u64 = (HEADER_LEN + 4 * MAX_PARAMS + SECTIONS_ALLOWANCE) as u64;

/// The largest model file [`read_file`] accepts (a blob or a safetensors file): the larger of [`MAX_BLOB_BYTES`]
/// and [`crate::interop::MAX_SAFETENSORS_BYTES`].
pub const MAX_MODEL_FILE_BYTES: u64 = if MAX_BLOB_BYTES > crate::interop::MAX_SAFETENSORS_BYTES {
    MAX_BLOB_BYTES
} else {
    crate::interop::MAX_SAFETENSORS_BYTES
};

/// A model the host owns: dimensions, weights and what they mean.
#[derive(Clone, Debug, PartialEq)]
pub struct OwnedModel {
    /// Dimensions.
    pub dims: Dims,
    /// Weights in the core's layout.
    pub params: Vec<f32>,
    /// Labels, feature columns, recipe and training record (written as the blob's sections).
    pub meta: ModelMeta,
}

impl OwnedModel {
    /// The core's validated view (fails when a dimension is beyond the controller's capacities), with the
    /// metadata's temperature applied as a loader applies the blob's.
    pub fn model(&self) -> Result<Model<'_>, LoadError> {
        let model = Model::new(self.dims, &self.params)?;
        match self.meta.temperature {
            Some(t) => model.with_temperature(t),
            None => Ok(model),
        }
    }

    /// The blob bytes, sections included; the blob is read back through the core before it is returned.
    pub fn to_blob(&self) -> Result<Vec<u8>, AppError> {
        let model = self
            .model()
            .map_err(|e| AppError::Capacity(format!("the model does not fit the controller's capacities: {e}")))?;
        let bodies = self.meta.section_bodies()?;
        let sections = section_refs(&bodies);
        let mut out = vec![0u8; blob_len(&self.dims, &sections)];
        let n = encode(&model, &sections, &mut out)
            .map_err(|e| AppError::Capacity(format!("cannot encode the model: {e}")))?;
        out.truncate(n);
        // The sections' bodies are checked against the dimensions only by a reader: a label list of another length
        // than V is a writer's bug, refused here rather than written.
        Blob::parse(&out).map_err(|e| AppError::Capacity(format!("the model's sections do not check: {e}")))?;
        Ok(out)
    }

    /// Decodes a blob (the source named in errors is `path`).
    pub fn from_blob(bytes: &[u8], path: &Path) -> Result<Self, AppError> {
        let err = |error| model_error(path, error);
        let blob = Blob::parse(bytes).map_err(err)?;
        let mut params = vec![0.0f32; blob.header().dims.param_count()];
        let dims = *load(bytes, &mut params).map_err(err)?.dims();
        Ok(OwnedModel { dims, params, meta: ModelMeta::from_blob(&blob) })
    }

    /// Writes the blob to `path` atomically (temporary file, then rename).
    pub fn save(&self, path: &Path) -> Result<usize, AppError> {
        let blob = self.to_blob().map_err(|e| match e {
            AppError::Capacity(m) => AppError::Capacity(format!("{}: {m}", path.display())),
            other => other,
        })?;
        crate::data::write_atomic(path, &blob)?;
        Ok(blob.len())
    }

    /// Reads a blob file (standard input for `-`) of at most [`MAX_BLOB_BYTES`].
    pub fn read(path: &Path) -> Result<Self, AppError> {
        let bytes = read_model_file(path)?;
        Self::from_blob(&bytes, path)
    }
}

/// The error for a blob that does not load (`path` `-` is shown as `<stdin>`).
pub fn model_error(path: &Path, error: LoadError) -> AppError {
    AppError::Model { path: crate::data::shown_path(path), error }
}

/// Reads a model blob file whole (standard input for `-`), refusing one over [`MAX_BLOB_BYTES`] (a regular file by
/// its length, before reading it; a device, a pipe or standard input once more than that has arrived). Errors name
/// the file (`<stdin>` for standard input).
pub fn read_model_file(path: &Path) -> Result<Vec<u8>, AppError> {
    read_limited(path, MAX_BLOB_BYTES, "no model blob within the controller's capacities is this large")
}

/// Reads a model file that may be a blob or a safetensors file (what `inspect` takes) whole, like
/// [`read_model_file`] but with the bound [`MAX_MODEL_FILE_BYTES`], which admits either.
pub fn read_file(path: &Path) -> Result<Vec<u8>, AppError> {
    read_limited(
        path,
        MAX_MODEL_FILE_BYTES,
        "no model blob or safetensors file within the controller's capacities is this large",
    )
}

/// [`crate::data::read_bounded`] with `advice` in the error of a file over `limit`, as an [`AppError`].
pub(crate) fn read_limited(path: &Path, limit: u64, advice: &str) -> Result<Vec<u8>, AppError> {
    crate::data::read_bounded(path, limit, advice).map_err(AppError::Data)
}

/// A model blob of either path, as read from a file.
#[derive(Clone, Debug, PartialEq)]
// One value per command, read once: boxing the larger variant would save nothing worth an indirection.
#[allow(clippy::large_enum_variant)]
pub enum AnyModel {
    /// f32 weights.
    F32(OwnedModel),
    /// A fixed-point blob (int8 or int16 weights).
    Fixed(crate::quant::QuantizedModel),
}

impl AnyModel {
    /// Reads a blob file of any scalar kind (standard input for `-`) of at most [`MAX_BLOB_BYTES`], with errors
    /// naming the file.
    pub fn read(path: &Path) -> Result<Self, AppError> {
        let bytes = read_model_file(path)?;
        Self::from_blob(bytes, path)
    }

    /// Decodes blob bytes of any scalar kind (`path` is named in errors).
    pub fn from_blob(bytes: Vec<u8>, path: &Path) -> Result<Self, AppError> {
        // The whole blob, sections included (the core's loaders check only the header and the weights).
        let header = *Blob::parse(&bytes).map_err(|error| model_error(path, error))?.header();
        match header.scalar {
            predictor_core::ScalarKind::F32 => Ok(AnyModel::F32(OwnedModel::from_blob(&bytes, path)?)),
            _ => {
                predictor_core::fixed::load(&bytes).map_err(|error| model_error(path, error))?;
                Ok(AnyModel::Fixed(crate::quant::QuantizedModel { blob: bytes }))
            }
        }
    }

    /// The core's view (`path` is named in errors).
    pub fn core(&self, path: &Path) -> Result<crate::eval::CoreModel<'_>, AppError> {
        let err = |error| model_error(path, error);
        Ok(match self {
            AnyModel::F32(m) => crate::eval::CoreModel::F32(m.model().map_err(err)?),
            AnyModel::Fixed(q) => crate::eval::CoreModel::Fixed(q.model().map_err(err)?),
        })
    }

    /// The model's metadata sections (`path` is named in errors).
    pub fn meta(&self, path: &Path) -> Result<ModelMeta, AppError> {
        match self {
            AnyModel::F32(m) => Ok(m.meta.clone()),
            AnyModel::Fixed(q) => q.meta().map_err(|error| model_error(path, error)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use predictor_core::{Activation, ContextMode, DecoderStart, ModelKind};

    fn dims() -> Dims {
        Dims {
            kind: ModelKind::Anticipation,
            features: 3,
            embed: 4,
            hidden: 2,
            vocab: 3,
            activation: Activation::Tanh,
            has_end: true,
            decoder_start: DecoderStart::StartToken,
            context: ContextMode::Window(3),
        }
    }

    #[test]
    fn save_and_read_round_trip_and_errors_name_the_file() {
        let dir = std::env::temp_dir().join(format!("anticipate-export-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let d = dims();
        let m = OwnedModel {
            dims: d,
            params: (0..d.param_count()).map(|i| i as f32 * 0.01).collect(),
            meta: ModelMeta::default(),
        };
        let path = dir.join("m.bin");
        let n = m.save(&path).unwrap();
        assert_eq!(n, blob_len(&d, &[]));
        assert_eq!(OwnedModel::read(&path).unwrap(), m);
        // A corrupt blob: one error naming the file.
        let mut bytes = std::fs::read(&path).unwrap();
        bytes[40] ^= 0xFF;
        std::fs::write(&path, &bytes).unwrap();
        let e = OwnedModel::read(&path).unwrap_err().to_string();
        assert!(e.contains("m.bin") && e.contains("checksum"), "{e}");
        let e = OwnedModel::read(&dir.join("missing.bin")).unwrap_err().to_string();
        assert!(e.contains("missing.bin"), "{e}");
        // Beyond the controller's capacity: refused at export, nothing written.
        let mut big = d;
        big.hidden = 100;
        let m = OwnedModel { dims: big, params: vec![0.0; big.param_count()], meta: ModelMeta::default() };
        assert!(matches!(m.save(&dir.join("big.bin")), Err(AppError::Capacity(_))));
        assert!(!dir.join("big.bin").exists());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// The largest model the core accepts.
    fn max_dims(kind: ModelKind) -> Dims {
        let intention = kind == ModelKind::Intention;
        Dims {
            kind,
            features: MAX_FEATURES as u16,
            embed: MAX_EMBED as u16,
            hidden: MAX_HIDDEN as u16,
            vocab: MAX_VOCAB as u16,
            activation: Activation::Relu,
            has_end: !intention,
            decoder_start: DecoderStart::StartToken,
            context: if intention { ContextMode::Streaming } else { ContextMode::Window(3) },
        }
    }

    #[test]
    fn the_read_bound_is_the_largest_model_of_the_core_with_its_sections() {
        use predictor_core::fixed::{WeightKind, payload_len};
        let big = max_dims(ModelKind::Anticipation);
        big.validate().unwrap();
        assert_eq!(big.param_count(), MAX_PARAMS);
        assert_eq!(MAX_PARAMS, 281_552);
        assert!(max_dims(ModelKind::Intention).param_count() < MAX_PARAMS);
        // The fixed-point kinds are smaller than f32.
        for kind in [WeightKind::I8, WeightKind::I16] {
            for per_matrix in [false, true] {
                assert!(payload_len(&big, kind, per_matrix) <= 4 * MAX_PARAMS, "{kind:?}");
            }
        }
        // The figures the documentation gives.
        assert_eq!(MAX_BLOB_BYTES, 9_514_848);
        assert_eq!(crate::interop::MAX_SAFETENSORS_BYTES, 10_643_080);
        assert_eq!(MAX_MODEL_FILE_BYTES, crate::interop::MAX_SAFETENSORS_BYTES);
    }

    #[test]
    fn the_largest_blob_with_generous_sections_reads_and_larger_files_do_not() {
        let dir = std::env::temp_dir().join(format!("anticipate-export-bound-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let d = max_dims(ModelKind::Anticipation);
        // Every feature name 1 KiB long, every label 1 KiB, a 64 KiB training record.
        let name = |prefix: &str, i: usize| format!("{prefix}{i:04}_{}", "x".repeat(1019 - prefix.len()));
        let features: Vec<String> = (0..MAX_FEATURES).map(|i| name("f", i)).collect();
        let labels: Vec<String> = (0..MAX_VOCAB - 1).map(|i| name("label", i)).collect();
        let meta = ModelMeta {
            labels: Some(crate::meta::label_list(&d, &labels).unwrap()),
            features: Some(crate::meta::feature_list(&d, &features).unwrap()),
            training: Some(format!("{{\"notes\": \"{}\"}}", "t".repeat(64 << 10))),
            ..ModelMeta::default()
        };
        let m = OwnedModel { dims: d, params: (0..MAX_PARAMS).map(|i| (i % 7) as f32 * 0.125).collect(), meta };
        let path = dir.join("largest.bin");
        let n = m.save(&path).unwrap() as u64;
        assert!(n > 5 << 20 && n <= MAX_BLOB_BYTES, "{n} bytes");
        assert_eq!(OwnedModel::read(&path).unwrap(), m);
        assert!(matches!(AnyModel::read(&path).unwrap(), AnyModel::F32(_)));

        // One byte over the bound: refused by its length, before a byte is read, naming the file.
        let over = dir.join("over.bin");
        std::fs::File::create(&over).unwrap().set_len(MAX_BLOB_BYTES + 1).unwrap();
        for e in [OwnedModel::read(&over).unwrap_err(), AnyModel::read(&over).unwrap_err()] {
            let e = e.to_string();
            assert!(e.starts_with(&format!("{}: the file is ", over.display())), "{e}");
            assert!(e.contains("no model blob within the controller's capacities is this large"), "{e}");
        }
        // A device that never ends: refused once the bound has passed.
        if Path::new("/dev/zero").exists() {
            for e in [
                OwnedModel::read(Path::new("/dev/zero")).unwrap_err(),
                AnyModel::read(Path::new("/dev/zero")).unwrap_err(),
                read_file(Path::new("/dev/zero")).unwrap_err(),
            ] {
                let e = e.to_string();
                assert!(e.starts_with("/dev/zero: the input goes on past the limit of "), "{e}");
                assert_eq!(e.lines().count(), 1);
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
