//! Model blobs on disk: export a trained model with its metadata sections (checked against the controller's
//! capacities, written atomically) and load one back with errors that name the file.

use crate::error::AppError;
use crate::meta::{ModelMeta, section_refs};
use predictor_core::format::Blob;
use predictor_core::{Dims, LoadError, Model, blob_len, encode, load};
use std::path::Path;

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
    /// The core's validated view (fails when a dimension is beyond the controller's capacities).
    pub fn model(&self) -> Result<Model<'_>, LoadError> {
        Model::new(self.dims, &self.params)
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

    /// Reads a blob file.
    pub fn read(path: &Path) -> Result<Self, AppError> {
        let bytes = read_file(path)?;
        Self::from_blob(&bytes, path)
    }
}

/// The error for a blob that does not load.
pub fn model_error(path: &Path, error: LoadError) -> AppError {
    AppError::Model { path: path.to_path_buf(), error }
}

/// Reads a model file whole (errors name the file).
pub fn read_file(path: &Path) -> Result<Vec<u8>, AppError> {
    std::fs::read(path).map_err(|error| AppError::Io { path: path.to_path_buf(), error })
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
    /// Reads a blob file of any scalar kind, with errors naming the file.
    pub fn read(path: &Path) -> Result<Self, AppError> {
        let bytes = read_file(path)?;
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
}
