//! Resumable training state, saved atomically (temporary file, then rename) as postcard bytes behind a magic tag and
//! a checksum.
//!
//! A checkpoint file is [`Checkpoint::FORMAT`] 2: the 8-byte magic `HTCKPT\0\x02`, the 64-bit FNV-1a checksum of the
//! body (little-endian), then the body, the postcard serialisation of the [`Checkpoint`]. A flipped or lost byte
//! anywhere is refused on load (FNV-1a changes with any single changed byte: each step is a bijection of the
//! state), so a damaged file cannot resume a run from wrong numbers.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use predictor_core::ModelKind;
use serde::{Deserialize, Serialize};

use super::optim::Adam;
use super::trainer::fnv1a;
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

/// The magic of format 2 (with the checksum).
const MAGIC: &[u8; 8] = b"HTCKPT\0\x02";
/// The magic of format 1 (no checksum), recognised to say so.
const MAGIC_V1: &[u8; 8] = b"HTCKPT\0\x01";
/// Bytes before the body: the magic and the checksum.
const PREFIX: usize = MAGIC.len() + 8;

/// Most bytes the postcard form of one `usize`, `u64` or vector length takes (a varint).
const VARINT: usize = 10;
/// Most bytes one [`EpochStats`] takes: epoch and iterations as varints, the three f64 and the option's tag.
const EPOCH_STATS: usize = 2 * VARINT + 3 * 8 + 1;
/// The epochs of history [`Checkpoint::max_len`] allows for: a million, far beyond any run (a run's history has one
/// entry per epoch, and a resumed run may raise its epoch budget, so the count is not known from the configuration).
const MAX_HISTORY: usize = 1_000_000;

impl Checkpoint {
    /// The current format version: 2, with the body's checksum (format 1 had none and is refused).
    pub const FORMAT: u32 = 2;

    /// The largest checkpoint [`Checkpoint::load`] reads when the model's size is not known: 1 GiB, the state of a
    /// model of about 60 million parameters (four f32 vectors of its size: the parameters, the best ones and Adam's
    /// two moments). [`Checkpoint::max_len`] gives the bound for a known model.
    pub const MAX_BYTES: u64 = 1 << 30;

    /// The largest checkpoint of a model with `params` parameters: the magic, the checksum, the fixed fields, four
    /// vectors of `params` f32 and the history of up to a million epochs (about 45 MB).
    pub fn max_len(params: usize) -> u64 {
        let fixed = PREFIX + 16 * VARINT + 4 * 8 + 5 * 4 + 9;
        let vectors = 4 * (VARINT + 4 * params);
        let history = VARINT + MAX_HISTORY * EPOCH_STATS;
        (fixed + vectors + history) as u64
    }

    /// The model kind.
    pub fn kind(&self) -> ModelKind {
        if self.intention { ModelKind::Intention } else { ModelKind::Anticipation }
    }

    /// The serialised bytes: magic, the FNV-1a checksum of the body, the body.
    pub fn to_bytes(&self) -> Vec<u8> {
        // Serialising plain vectors and numbers into memory cannot fail.
        let body = postcard::to_allocvec(self).unwrap_or_default();
        let mut out = Vec::with_capacity(PREFIX + body.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&fnv1a(&body).to_le_bytes());
        out.extend_from_slice(&body);
        out
    }

    /// Parses [`Checkpoint::to_bytes`] output, checking the magic, the checksum, that the body is exactly one
    /// checkpoint, and the format. Errors carry no path ([`TrainError::at_checkpoint`] adds one).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, TrainError> {
        let bad = |m: String| Err(TrainError::checkpoint(m));
        if bytes.starts_with(MAGIC_V1) {
            return bad(
                "a checkpoint of format 1 (without a checksum), which this version no longer reads: delete it \
                        to start the run over"
                    .into(),
            );
        }
        let Some(rest) = bytes.strip_prefix(MAGIC.as_slice()) else {
            return bad("not a training checkpoint (no checkpoint magic at its start)".into());
        };
        let Some((sum, body)) = rest.split_first_chunk::<8>() else {
            return bad(format!("truncated: {} bytes, shorter than a checkpoint's header", bytes.len()));
        };
        let (stored, computed) = (u64::from_le_bytes(*sum), fnv1a(body));
        if stored != computed {
            return bad(format!(
                "checksum mismatch (stored {stored:016x}, computed {computed:016x}): the file is damaged or \
                 truncated; delete it to start the run over"
            ));
        }
        let (c, extra): (Checkpoint, &[u8]) =
            postcard::take_from_bytes(body).map_err(|e| TrainError::checkpoint(format!("corrupt checkpoint: {e}")))?;
        if !extra.is_empty() {
            return bad(format!("corrupt checkpoint: {} bytes after its end", extra.len()));
        }
        if c.format != Self::FORMAT {
            return bad(format!("unsupported checkpoint format {} (this version reads {})", c.format, Self::FORMAT));
        }
        Ok(c)
    }

    /// The temporary file [`Checkpoint::save`] writes before the rename: `<path>.tmp`. A run killed before the rename
    /// leaves it; the next save overwrites it, and a load never reads it.
    pub fn temporary_path(path: &Path) -> PathBuf {
        let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_else(|| "checkpoint".into());
        name.push(".tmp");
        path.with_file_name(name)
    }

    /// Writes the checkpoint to `path` atomically: to `<path>.tmp` ([`Checkpoint::temporary_path`]), synced, then
    /// renamed over `path`. Errors name `path`.
    pub fn save(&self, path: &Path) -> Result<(), TrainError> {
        let tmp = Self::temporary_path(path);
        let write = || -> std::io::Result<()> {
            let mut f = fs::File::create(&tmp)?;
            f.write_all(&self.to_bytes())?;
            f.sync_all()?;
            drop(f);
            fs::rename(&tmp, path)
        };
        write().map_err(|e| TrainError::checkpoint(format!("cannot write: {e}")).at_checkpoint(path))
    }

    /// Reads a checkpoint written by [`Checkpoint::save`], of at most [`Checkpoint::MAX_BYTES`]; errors name `path`.
    pub fn load(path: &Path) -> Result<Self, TrainError> {
        Self::load_limited(path, Self::MAX_BYTES)
    }

    /// [`Checkpoint::load`] refusing a file over `max_bytes` (by its length, before reading it; a device or pipe
    /// once more than that has arrived), e.g. [`Checkpoint::max_len`] of the model being trained. Only `path` is read,
    /// never its temporary file.
    pub fn load_limited(path: &Path, max_bytes: u64) -> Result<Self, TrainError> {
        let bytes = crate::data::read_bounded(
            path,
            max_bytes,
            "no checkpoint of this model is this large: it is not one of this run's checkpoints",
        )
        .map_err(|e| TrainError::checkpoint(e.message).at_checkpoint(path))?;
        Self::from_bytes(&bytes).map_err(|e| e.at_checkpoint(path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::format_size;

    fn small() -> Checkpoint {
        Checkpoint {
            format: Checkpoint::FORMAT,
            intention: false,
            fingerprint: 0x0123_4567_89ab_cdef,
            epoch: 2,
            params: vec![0.5, -1.25, 3.0],
            adam: Adam::new(3, 0.01, 0.9, 0.999, 1e-8, 0.0),
            rng: [1, 2, 3, 4],
            best_params: vec![0.25, -1.0, 2.0],
            best_val: Some(0.75),
            best_epoch: 1,
            history: vec![
                EpochStats { epoch: 1, train_loss: 1.5, val_loss: Some(0.75), seconds: 0.01, iterations: 4 },
                EpochStats { epoch: 2, train_loss: 1.25, val_loss: None, seconds: 0.02, iterations: 8 },
            ],
        }
    }

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("host-trainer-ckpt-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn round_trip_and_every_flipped_byte_is_refused() {
        let c = small();
        let bytes = c.to_bytes();
        assert_eq!(Checkpoint::from_bytes(&bytes).unwrap(), c);
        assert!(bytes.len() < 400, "{} bytes", bytes.len());
        for i in 0..bytes.len() {
            for flip in [0x01u8, 0x80, 0xFF] {
                let mut b = bytes.clone();
                b[i] ^= flip;
                let e = Checkpoint::from_bytes(&b).expect_err(&format!("byte {i} ^ {flip:#x} accepted"));
                assert!(matches!(e, TrainError::Checkpoint { path: None, .. }), "{e}");
            }
        }
        // Truncated anywhere, or with bytes appended: refused.
        for n in 0..bytes.len() {
            assert!(Checkpoint::from_bytes(&bytes[..n]).is_err(), "truncated to {n}");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(Checkpoint::from_bytes(&longer).is_err());
        // A format-1 file is named as such.
        let mut v1 = MAGIC_V1.to_vec();
        v1.extend_from_slice(&bytes[PREFIX..]);
        let e = Checkpoint::from_bytes(&v1).unwrap_err().to_string();
        assert!(e.contains("format 1"), "{e}");
        let e = Checkpoint::from_bytes(b"garbage").unwrap_err().to_string();
        assert!(e.starts_with("checkpoint: not a training checkpoint"), "{e}");
    }

    #[test]
    fn load_errors_name_the_file_and_reads_are_bounded() {
        let d = scratch("load");
        let path = d.join("run.ckpt");
        let c = small();
        c.save(&path).unwrap();
        assert!(!Checkpoint::temporary_path(&path).exists());
        assert_eq!(Checkpoint::load(&path).unwrap(), c);
        let len = fs::metadata(&path).unwrap().len();
        assert!(len <= Checkpoint::max_len(3), "{len} > {}", Checkpoint::max_len(3));
        assert_eq!(Checkpoint::load_limited(&path, len).unwrap(), c);

        // A damaged file: the message starts with its path.
        let mut bytes = fs::read(&path).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 0x10;
        fs::write(&path, &bytes).unwrap();
        let e = Checkpoint::load(&path).unwrap_err().to_string();
        assert!(e.starts_with(&format!("{}: checkpoint: checksum mismatch", path.display())), "{e}");

        // One byte over the limit, and a device that never ends: refused, naming the file and the limit.
        c.save(&path).unwrap();
        let e = Checkpoint::load_limited(&path, len - 1).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("{}: checkpoint: ", path.display())) && e.contains(&format_size(len - 1)),
            "{e}"
        );
        if Path::new("/dev/zero").exists() {
            let e = Checkpoint::load_limited(Path::new("/dev/zero"), 1 << 16).unwrap_err().to_string();
            assert!(e.starts_with("/dev/zero: checkpoint: "), "{e}");
        }
        let e = Checkpoint::load(&d.join("missing.ckpt")).unwrap_err().to_string();
        assert!(e.contains("missing.ckpt") && e.contains("cannot read"), "{e}");

        // Only the checkpoint itself is read: a leftover temporary file is ignored, and the next save replaces it.
        let tmp = Checkpoint::temporary_path(&path);
        fs::write(&tmp, b"half a checkpoint").unwrap();
        assert_eq!(Checkpoint::load(&path).unwrap(), c);
        c.save(&path).unwrap();
        assert!(!tmp.exists());
        let _ = fs::remove_dir_all(&d);
    }
}
