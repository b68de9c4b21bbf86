//! The model blob: a fixed little-endian header and a postcard payload of the weights.
//!
//! | offset | size | field |
//! |---:|---:|---|
//! | 0 | 4 | magic `b"ANTM"` |
//! | 4 | 2 | format version, [`FORMAT_VERSION`] |
//! | 6 | 1 | scalar kind: 0 = f32, 1 = fixed point with int8 weights, 2 = with int16 weights ([`crate::fixed`]) |
//! | 7 | 1 | model kind: 0 = anticipation, 1 = intention |
//! | 8 | 2 | F, features |
//! | 10 | 2 | E, embedding |
//! | 12 | 2 | H, hidden |
//! | 14 | 2 | V, vocabulary |
//! | 16 | 1 | embedding activation: 0 = identity, 1 = ReLU, 2 = tanh |
//! | 17 | 1 | flags: bit 0 = last action is END, bit 1 = decoder starts from the last observed action |
//! | 18 | 2 | W, window (0 = streaming context) |
//! | 20 | 4 | payload length in bytes |
//! | 24 | 4 | CRC-32 (IEEE 802.3) of bytes 0..24 followed by the payload |
//! | 28 | .. | payload: for f32, a postcard sequence of f32 (varint count, then each value as 4 little-endian bytes) in the layout of [`crate::model`]; for the fixed-point kinds, the fixed-width layout of [`crate::fixed::model`] |
//!
//! The checksum covers the header as well, so a flipped dimension bit is caught even when the weight count still
//! matches. Loading validates in this order: length, magic, version, checksum, header values, dimensions against the
//! capacities, payload decoding, weight count, finiteness.

use crate::error::{Error, Field, LoadError};
use crate::model::{Activation, ContextMode, DecoderStart, Dims, Model, ModelKind};
use serde::de::{DeserializeSeed, SeqAccess, Visitor};

/// The first four bytes of every blob.
pub const MAGIC: [u8; 4] = *b"ANTM";
/// The format version this core writes and reads.
pub const FORMAT_VERSION: u16 = 1;
/// Header length in bytes.
pub const HEADER_LEN: usize = 28;

/// The kind of scalar the weights are stored as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ScalarKind {
    /// IEEE-754 binary32.
    F32,
    /// Fixed point with int8 weights (see [`crate::fixed`]).
    I8,
    /// Fixed point with int16 weights (see [`crate::fixed`]).
    I16,
}

impl ScalarKind {
    /// The header byte.
    pub const fn byte(self) -> u8 {
        match self {
            ScalarKind::F32 => 0,
            ScalarKind::I8 => 1,
            ScalarKind::I16 => 2,
        }
    }
}

/// A decoded, checked header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    /// Scalar kind of the payload.
    pub scalar: ScalarKind,
    /// The model's dimensions.
    pub dims: Dims,
    /// Payload length in bytes.
    pub payload_len: usize,
    /// The stored checksum.
    pub crc: u32,
}

/// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320), continued from `crc` (start with 0). Out of line: the
/// loader calls it twice (header, payload), and one copy of its loop is enough.
#[inline(never)]
pub fn crc32(crc: u32, bytes: &[u8]) -> u32 {
    // Nibble table: 64 bytes of flash instead of 1 KiB, fast enough for a load-time check.
    // Indexing in a const initialiser is checked at compile time.
    #[allow(clippy::indexing_slicing)]
    const TABLE: [u32; 16] = {
        let mut t = [0u32; 16];
        let mut i = 0;
        while i < 16 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 4 {
                c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
                k += 1;
            }
            t[i] = c;
            i += 1;
        }
        t
    };
    let mut c = !crc;
    for &b in bytes {
        c ^= u32::from(b);
        for _ in 0..2 {
            let idx = (c & 0xF) as usize;
            c = (c >> 4) ^ TABLE.get(idx).copied().unwrap_or(0);
        }
    }
    !c
}

/// Little-endian field at `at` (0 when out of range: lengths are checked before fields are read).
pub(crate) fn u16_at(b: &[u8], at: usize) -> u16 {
    match b.get(at..at + 2) {
        Some(&[x, y]) => u16::from_le_bytes([x, y]),
        _ => 0,
    }
}

/// Little-endian field at `at` (0 when out of range: lengths are checked before fields are read).
pub(crate) fn u32_at(b: &[u8], at: usize) -> u32 {
    match b.get(at..at + 4) {
        Some(&[a, b1, c, d]) => u32::from_le_bytes([a, b1, c, d]),
        _ => 0,
    }
}

/// Little-endian field at `at` (0 when out of range: lengths are checked before fields are read).
pub(crate) fn byte_at(b: &[u8], at: usize) -> u8 {
    b.get(at).copied().unwrap_or(0)
}

/// Reads and checks the header (and the checksum over header and payload) without decoding the weights.
pub fn read_header(blob: &[u8]) -> Result<Header, LoadError> {
    if blob.len() < HEADER_LEN {
        return Err(LoadError::Truncated { needed: HEADER_LEN, got: blob.len() });
    }
    if blob.get(0..4) != Some(&MAGIC[..]) {
        return Err(LoadError::BadMagic);
    }
    let version = u16_at(blob, 4);
    if version != FORMAT_VERSION {
        return Err(LoadError::UnsupportedVersion(version));
    }
    let payload_len = u32_at(blob, 20) as usize;
    let total = HEADER_LEN.saturating_add(payload_len);
    if blob.len() < total {
        return Err(LoadError::Truncated { needed: total, got: blob.len() });
    }
    if blob.len() > total {
        return Err(LoadError::TrailingBytes);
    }
    let stored = u32_at(blob, 24);
    let computed = crc32(crc32(0, blob.get(..24).unwrap_or(&[])), blob.get(HEADER_LEN..).unwrap_or(&[]));
    if stored != computed {
        return Err(LoadError::Checksum { stored, computed });
    }
    let scalar = match byte_at(blob, 6) {
        0 => ScalarKind::F32,
        1 => ScalarKind::I8,
        2 => ScalarKind::I16,
        value => return Err(LoadError::UnknownValue { field: Field::ScalarKind, value }),
    };
    let kind = match byte_at(blob, 7) {
        0 => ModelKind::Anticipation,
        1 => ModelKind::Intention,
        value => return Err(LoadError::UnknownValue { field: Field::ModelKind, value }),
    };
    let activation = match byte_at(blob, 16) {
        0 => Activation::Identity,
        1 => Activation::Relu,
        2 => Activation::Tanh,
        value => return Err(LoadError::UnknownValue { field: Field::Activation, value }),
    };
    let flags = byte_at(blob, 17);
    if flags & !0b11 != 0 {
        return Err(LoadError::UnknownValue { field: Field::Flags, value: flags });
    }
    let window = u16_at(blob, 18);
    let dims = Dims {
        kind,
        features: u16_at(blob, 8),
        embed: u16_at(blob, 10),
        hidden: u16_at(blob, 12),
        vocab: u16_at(blob, 14),
        activation,
        has_end: flags & 1 != 0,
        decoder_start: if flags & 2 != 0 { DecoderStart::LastObserved } else { DecoderStart::StartToken },
        context: if window == 0 { ContextMode::Streaming } else { ContextMode::Window(window) },
    };
    dims.validate()?;
    Ok(Header { scalar, dims, payload_len, crc: stored })
}

/// Writes the postcard sequence into a caller-provided buffer, counting what it sees.
struct WeightsSeed<'b> {
    out: &'b mut [f32],
}

impl<'de> DeserializeSeed<'de> for WeightsSeed<'_> {
    type Value = Result<usize, LoadError>;
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for WeightsSeed<'_> {
    type Value = Result<usize, LoadError>;
    fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("a sequence of f32")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        // postcard announces the count first; refuse it before reading a byte of weights when it is wrong.
        if let Some(n) = seq.size_hint()
            && n != self.out.len()
        {
            return Ok(Err(LoadError::ParamCount { expected: self.out.len(), got: n }));
        }
        let mut count = 0usize;
        for slot in self.out.iter_mut() {
            match seq.next_element::<f32>()? {
                Some(w) => *slot = w,
                None => return Ok(Err(LoadError::ParamCount { expected: count, got: count })),
            }
            count += 1;
        }
        Ok(Ok(count))
    }
}

/// Loads a blob into `params` (which must hold at least the model's weight count; see [`read_header`] and
/// [`Dims::param_count`]) and returns the validated model borrowing it.
pub fn load<'a>(blob: &[u8], params: &'a mut [f32]) -> Result<Model<'a>, LoadError> {
    let header = read_header(blob)?;
    if header.scalar != ScalarKind::F32 {
        return Err(LoadError::ScalarKindMismatch { found: header.scalar });
    }
    let needed = header.dims.param_count();
    let got = params.len();
    let Some(buf) = params.get_mut(..needed) else {
        return Err(LoadError::BufferTooSmall { needed, got });
    };
    let payload = blob.get(HEADER_LEN..).unwrap_or(&[]);
    let mut de = postcard::Deserializer::from_bytes(payload);
    let counted = WeightsSeed { out: buf }.deserialize(&mut de).map_err(|_| LoadError::Payload)??;
    if counted != needed {
        return Err(LoadError::ParamCount { expected: needed, got: counted });
    }
    let rest = de.finalize().map_err(|_| LoadError::Payload)?;
    if !rest.is_empty() {
        return Err(LoadError::TrailingBytes);
    }
    let buf = params.get(..needed).unwrap_or(&[]);
    Model::new(header.dims, buf)
}

/// Bytes of a postcard varint holding `n`.
fn varint_len(mut n: usize) -> usize {
    let mut len = 1;
    while n >= 0x80 {
        n >>= 7;
        len += 1;
    }
    len
}

/// Length of the blob for a model with these dimensions.
pub fn blob_len(dims: &Dims) -> usize {
    let n = dims.param_count();
    HEADER_LEN + varint_len(n) + 4 * n
}

/// Writes the blob of `model` into `out` and returns its length.
pub fn encode(model: &Model<'_>, out: &mut [u8]) -> Result<usize, Error> {
    let dims = model.dims();
    let needed = blob_len(dims);
    let got = out.len();
    let Some(out) = out.get_mut(..needed) else {
        return Err(Error::BufferTooSmall { needed, got });
    };
    let (head, payload) = out.split_at_mut(HEADER_LEN);
    let written = postcard::to_slice(model.params(), payload).map_err(|_| Error::Load(LoadError::Payload))?.len();
    head.copy_from_slice(&header_bytes(dims, ScalarKind::F32, payload.get(..written).unwrap_or(&[])));
    Ok(HEADER_LEN + written)
}

/// Writes a blob of the given scalar kind around an already-encoded `payload` (the fixed-point writer on the host
/// builds the payload of [`crate::fixed::model`] and calls this) and returns its length. The payload is not checked
/// here; [`load`] and [`crate::fixed::load`] check it.
pub fn encode_raw(dims: &Dims, scalar: ScalarKind, payload: &[u8], out: &mut [u8]) -> Result<usize, Error> {
    let needed = HEADER_LEN + payload.len();
    let got = out.len();
    let Some(out) = out.get_mut(..needed) else {
        return Err(Error::BufferTooSmall { needed, got });
    };
    let (head, body) = out.split_at_mut(HEADER_LEN);
    body.copy_from_slice(payload);
    head.copy_from_slice(&header_bytes(dims, scalar, payload));
    Ok(needed)
}

/// The header for `dims`, `scalar` and `payload`, checksum included.
fn header_bytes(dims: &Dims, scalar: ScalarKind, payload: &[u8]) -> [u8; HEADER_LEN] {
    let window = match dims.context {
        ContextMode::Streaming => 0,
        ContextMode::Window(w) => w,
    };
    let flags = u8::from(dims.has_end) | (u8::from(dims.decoder_start == DecoderStart::LastObserved) << 1);
    let mut h = [0u8; HEADER_LEN];
    let fields: [(usize, &[u8]); 13] = [
        (0, &MAGIC),
        (4, &FORMAT_VERSION.to_le_bytes()),
        (6, &[scalar.byte()]),
        (7, &[if dims.kind == ModelKind::Anticipation { 0 } else { 1 }]),
        (8, &dims.features.to_le_bytes()),
        (10, &dims.embed.to_le_bytes()),
        (12, &dims.hidden.to_le_bytes()),
        (14, &dims.vocab.to_le_bytes()),
        (
            16,
            &[match dims.activation {
                Activation::Identity => 0,
                Activation::Relu => 1,
                Activation::Tanh => 2,
            }],
        ),
        (17, &[flags]),
        (18, &window.to_le_bytes()),
        (20, &(payload.len() as u32).to_le_bytes()),
        (24, &[0, 0, 0, 0]),
    ];
    for (at, bytes) in fields {
        if let Some(dst) = h.get_mut(at..at + bytes.len()) {
            dst.copy_from_slice(bytes);
        }
    }
    let crc = crc32(crc32(0, h.get(..24).unwrap_or(&[])), payload);
    if let Some(dst) = h.get_mut(24..28) {
        dst.copy_from_slice(&crc.to_le_bytes());
    }
    h
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn crc32_check_value() {
        // The standard check value of CRC-32/ISO-HDLC.
        assert_eq!(crc32(0, b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(crc32(0, b"1234"), b"56789"), 0xCBF4_3926);
    }

    #[test]
    fn varint_lengths() {
        assert_eq!(varint_len(0), 1);
        assert_eq!(varint_len(127), 1);
        assert_eq!(varint_len(128), 2);
        assert_eq!(varint_len(16_383), 2);
        assert_eq!(varint_len(16_384), 3);
    }
}
