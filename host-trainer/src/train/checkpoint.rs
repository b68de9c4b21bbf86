//! Resumable training state, saved atomically (temporary file, then rename) as postcard bytes behind a magic tag.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use predictor_core::ModelKind;
use serde::{Deserialize, Serialize};

use super::optim::Adam;
use super::{EpochStats, TrainError};

/// Everything a [`super::Trainer`] needs to continue a run bit-identically.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// [`Checkpoint::FORMAT`] when written.
    pub format: u32,
    /// The intention model (else the anticipation model).
    pub intention: bool,
    /// Hash of the model kind, the trajectory-relevant configuration and the training data.
    pub fingerprint: u64,
    /// Epochs completed.
    pub epoch: usize,
    /// Current parameters.
    pub params: Vec<f32>,
    /// Optimiser state (moments and step count).
    pub adam: Adam,
    /// State of the training random stream.
    pub rng: [u64; 4],
    /// Parameters of the best validation epoch so far.
    pub best_params: Vec<f32>,
    /// Best validation loss so far.
    pub best_val: Option<f64>,
    /// Epoch of `best_params` (0: the initialisation).
    pub best_epoch: usize,
    /// Statistics of every epoch completed.
    pub history: Vec<EpochStats>,
}

const MAGIC: &[u8; 8] = b"HTCKPT\0\x01";

impl Checkpoint {
    /// The current format version.
    pub const FORMAT: u32 = 1;

    /// The model kind.
    pub fn kind(&self) -> ModelKind {
        if self.intention { ModelKind::Intention } else { ModelKind::Anticipation }
    }

    /// The serialised bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = MAGIC.to_vec();
        // Serialising plain vectors and numbers into memory cannot fail.
        out.extend(postcard::to_allocvec(self).unwrap_or_default());
        out
    }

    /// Parses [`Checkpoint::to_bytes`] output.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, TrainError> {
        let body = bytes
            .strip_prefix(MAGIC.as_slice())
            .ok_or_else(|| TrainError::Checkpoint("not a training checkpoint".into()))?;
        let c: Checkpoint =
            postcard::from_bytes(body).map_err(|e| TrainError::Checkpoint(format!("corrupt checkpoint: {e}")))?;
        if c.format != Self::FORMAT {
            return Err(TrainError::Checkpoint(format!("unsupported checkpoint format {}", c.format)));
        }
        Ok(c)
    }

    /// Writes the checkpoint to `path` atomically: to `<path>.tmp`, synced, then renamed over `path`.
    pub fn save(&self, path: &Path) -> Result<(), TrainError> {
        let mut tmp = PathBuf::from(path);
        let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_else(|| "checkpoint".into());
        name.push(".tmp");
        tmp.set_file_name(name);
        {
            let mut f = fs::File::create(&tmp)?;
            f.write_all(&self.to_bytes())?;
            f.sync_all()?;
        }
        fs::rename(&tmp, path)?;
        Ok(())
    }

    /// Reads a checkpoint written by [`Checkpoint::save`].
    pub fn load(path: &Path) -> Result<Self, TrainError> {
        Self::from_bytes(&fs::read(path)?)
    }
}
