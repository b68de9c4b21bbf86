//! The model blob, format version 2: a fixed little-endian header, the weights, then optional typed sections.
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
//! | 14 | 2 | V, vocabulary (END included when the model has one) |
//! | 16 | 1 | embedding activation: 0 = identity, 1 = ReLU, 2 = tanh |
//! | 17 | 1 | flags: bit 0 = last action is END, bit 1 = decoder starts from the last observed action |
//! | 18 | 2 | W, window (0 = streaming context) |
//! | 20 | 4 | weights length in bytes |
//! | 24 | 4 | sections length in bytes, a multiple of 4 (0: no sections) |
//! | 28 | 4 | CRC-32 (IEEE 802.3) of bytes 0..28 followed by the weights |
//! | 32 | .. | the weights: for f32, each weight as 4 little-endian bytes in the flat layout of [`crate::model`], nothing else; for the fixed-point kinds, the layout of [`crate::fixed::model`] |
//! | 32 + weights length | .. | the sections ([`sections`]): labels, feature columns, recipe, training record, ... |
//!
//! Every weight matrix of every scalar kind starts at a multiple of 4 bytes from the blob's start (the header is 32
//! bytes, an f32 takes 4, the fixed-point blocks are padded to 4), so in a blob that lies on a 4-byte boundary, in
//! flash or in RAM, the f32 weights are a `&[f32]` of the blob itself: [`load_in_place`] returns them without a
//! copy. [`load`] copies them into a caller-provided buffer instead, for a blob at any address.
//!
//! The header's checksum covers the header and the weights, so a flipped dimension bit is caught even when the
//! weight count still matches; each section carries a checksum of its own. The two are checked by whoever needs
//! them, so a controller pays only for what it reads:
//! - [`read_header`] checks, in this order: length, magic, version, total length (header, weights and the section
//!   area the checked header announces), checksum, header values, dimensions against the capacities, the weights'
//!   length (exactly 4 bytes a weight for f32, a multiple of 4 for fixed point);
//! - the loaders ([`load`], [`load_in_place`], [`crate::fixed::load`]) check the same, then the weights themselves
//!   (finiteness; the fixed-point layout), and one section, the temperature, which changes the model's
//!   probabilities: every record's frame, checksum and padding (so damage in the section area is refused, not
//!   read as a blob without its temperature) and the temperature's value. No other kind's body is read, and none
//!   of their rules' code is in a controller's image;
//! - [`Blob::parse`] checks what [`read_header`] checks and every section ([`sections`]: frame, checksum, padding,
//!   and the rules of the kinds this core knows), not the weights' values; a reader of the sections starts there,
//!   and the host's tools call it (and a loader) on every blob, so a blob whose sections are damaged is refused
//!   before it reaches a robot.
//!
//! Version 1 (a 28-byte header and a postcard sequence of the weights, no sections) is refused with
//! [`LoadError::UnsupportedVersion`]; the host's `anticipate upgrade OLD NEW` converts such a blob.

pub(crate) mod bytes;
pub(crate) mod envelope;
pub(crate) mod kinds;
pub mod sections;
pub(crate) mod write;

pub(crate) use bytes::{byte_at, put, u16_at};
pub use kinds::{FORMAT_VERSION, MAGIC, ScalarKind, SectionFault, SectionKind};
pub use sections::{Features, Names, Section, Sections, feature_hash};

use crate::error::{Field, LoadError};
use crate::model::{Activation, ContextMode, DecoderStart, Dims, Model, ModelKind};
use envelope::Envelope;

/// Header length in bytes (a multiple of 4: the weights after it stay word-aligned).
pub const HEADER_LEN: usize = 32;
/// The model blob's framing: two areas, the weights (under the header's checksum) and the sections.
pub(crate) const ENVELOPE: Envelope<2> =
    Envelope { magic: MAGIC, version: FORMAT_VERSION, header_len: HEADER_LEN, lengths_at: [20, 24] };

/// A decoded, checked header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    /// Scalar kind of the weights.
    pub scalar: ScalarKind,
    /// The model's dimensions.
    pub dims: Dims,
    /// Length of the weights in bytes.
    pub weights_len: usize,
    /// Length of the section area in bytes.
    pub sections_len: usize,
    /// The stored checksum.
    pub crc: u32,
}

/// A checked blob: its header, its weight bytes and its sections, all borrowed from the blob.
#[derive(Clone, Copy, Debug)]
pub struct Blob<'a> {
    header: Header,
    weights: &'a [u8],
    sections: &'a [u8],
}

/// Reads and checks the header and the checksum over header and weights, without touching the weights' values or
/// the sections ([`Blob::parse`] checks those too).
pub fn read_header(blob: &[u8]) -> Result<Header, LoadError> {
    Blob::unchecked_sections(blob).map(|b| b.header)
}

impl<'a> Blob<'a> {
    /// Checks a blob: header, checksum, dimensions, and every section's frame, checksum and (for the kinds this
    /// core knows) body. The weights' count and values are checked by the loaders.
    pub fn parse(blob: &'a [u8]) -> Result<Blob<'a>, LoadError> {
        let b = Self::unchecked_sections(blob)?;
        sections::check(b.sections, HEADER_LEN + b.header.weights_len, &b.header.dims)?;
        Ok(b)
    }

    /// [`Blob::parse`] without the sections' checks: what the loaders need. Crate-private, so a `Blob` whose
    /// sections can be read was always checked whole.
    pub(crate) fn unchecked_sections(blob: &'a [u8]) -> Result<Blob<'a>, LoadError> {
        let envelope = ENVELOPE.open::<LoadError>(blob)?;
        let [weights_len, sections_len] = envelope.lengths;
        let scalar = match byte_at(blob, 6) {
            0 => ScalarKind::F32,
            1 => ScalarKind::I8,
            2 => ScalarKind::I16,
            value => return Err(LoadError::UnknownValue { field: Field::ScalarKind, value }),
        };
        let dims = header_dims(blob)?;
        // The weights' length: 4 bytes a weight for f32; for fixed point a multiple of 4 (`fixed::load` checks the
        // layout), so the sections after them start on a 4-byte boundary.
        let expected = match scalar {
            ScalarKind::F32 => 4 * dims.param_count(),
            ScalarKind::I8 | ScalarKind::I16 => weights_len.next_multiple_of(4),
        };
        if weights_len != expected {
            return Err(LoadError::PayloadLength { expected, got: weights_len });
        }
        let weights_end = HEADER_LEN + weights_len;
        let weights = blob.get(HEADER_LEN..weights_end).unwrap_or(&[]);
        let sections = blob.get(weights_end..).unwrap_or(&[]);
        Ok(Blob { header: Header { scalar, dims, weights_len, sections_len, crc: envelope.crc }, weights, sections })
    }

    /// The checked header.
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// The weight bytes (their layout depends on the scalar kind).
    pub fn weights(&self) -> &'a [u8] {
        self.weights
    }

    /// Every section, in blob order (each already checked by [`Blob::parse`]).
    pub fn sections(&self) -> Sections<'a> {
        Sections::new(self.sections, HEADER_LEN + self.header.weights_len)
    }

    /// The body of the section of `kind`, if the blob has one.
    pub fn section(&self, kind: SectionKind) -> Option<&'a [u8]> {
        self.sections().find(|s| s.kind == kind.code()).map(|s| s.body)
    }

    /// The label names in id order (END's name last when the model has END), if the blob carries them.
    pub fn labels(&self) -> Option<Names<'a>> {
        self.section(SectionKind::Labels).map(Names::of_labels)
    }

    /// The feature columns' count, hash and (optionally) names, if the blob carries them.
    pub fn features(&self) -> Option<Features<'a>> {
        self.section(SectionKind::Features).map(Features::of_body)
    }

    /// The recipe that builds the feature columns from the data (UTF-8 text, the trainer writes JSON).
    pub fn recipe(&self) -> Option<&'a str> {
        self.section(SectionKind::Recipe).and_then(|b| core::str::from_utf8(b).ok())
    }

    /// The training record: configuration and data fingerprint (UTF-8 text, the trainer writes JSON).
    pub fn training(&self) -> Option<&'a str> {
        self.section(SectionKind::Training).and_then(|b| core::str::from_utf8(b).ok())
    }

    /// The probabilities' temperature, which the loaders apply ([`crate::temperature`]).
    pub fn temperature(&self) -> Option<f32> {
        match self.section(SectionKind::Temperature) {
            Some(&[a, b, c, d]) => Some(f32::from_le_bytes([a, b, c, d])),
            _ => None,
        }
    }

    /// The temperature section, as the loaders read it (`sections::find_temperature`).
    pub(crate) fn temperature_section(&self) -> Result<Option<crate::temperature::Temperature>, LoadError> {
        sections::find_temperature(self.sections, HEADER_LEN + self.header.weights_len, &self.header.dims)
    }

    /// The number of f32 weights, checked: the blob holds f32 weights, exactly as many as its dimensions imply.
    fn f32_count(&self) -> Result<usize, LoadError> {
        if self.header.scalar != ScalarKind::F32 {
            return Err(LoadError::ScalarKindMismatch { found: self.header.scalar });
        }
        // The weights' length was checked with the header.
        Ok(self.header.dims.param_count())
    }
}

/// The dimensions in a header whose length and checksum were checked. Out of line: one copy for every loader.
#[inline(never)]
fn header_dims(blob: &[u8]) -> Result<Dims, LoadError> {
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
    Ok(dims)
}

/// Loads an f32 blob by copying its weights into `params` (which must hold at least the model's weight count; see
/// [`read_header`] and [`Dims::param_count`]) and returns the validated model borrowing it. Works for a blob at any
/// address; [`load_in_place`] avoids the copy for a word-aligned one.
pub fn load<'a>(blob: &[u8], params: &'a mut [f32]) -> Result<Model<'a>, LoadError> {
    let b = Blob::unchecked_sections(blob)?;
    let needed = b.f32_count()?;
    let got = params.len();
    let Some(buf) = params.get_mut(..needed) else {
        return Err(LoadError::BufferTooSmall { needed, got });
    };
    // On a little-endian target the weights' bytes are the f32s' own: one copy. (`get_mut` to the source's length
    // lets the compiler see the lengths agree, so the copy has no panic path.)
    #[cfg(target_endian = "little")]
    if let Some(dst) = bytemuck::try_cast_slice_mut::<f32, u8>(buf).ok().and_then(|d| d.get_mut(..b.weights.len())) {
        dst.copy_from_slice(b.weights);
    }
    #[cfg(not(target_endian = "little"))]
    for (w, bytes) in buf.iter_mut().zip(b.weights.chunks_exact(4)) {
        *w = f32::from_le_bytes(<[u8; 4]>::try_from(bytes).unwrap_or([0; 4]));
    }
    let temperature = b.temperature_section()?;
    Ok(Model::of_valid(b.header.dims, params.get(..needed).unwrap_or(&[]))?.with(temperature))
}

/// Loads an f32 blob in place: the model's weights are a slice of `blob` itself (no copy, no buffer), so a blob in
/// flash is run from flash. The blob must start on a 4-byte boundary ([`LoadError::Misaligned`] otherwise; [`load`]
/// reads a blob at any address).
///
/// Only on little-endian targets (every target of this project): the weights are stored little-endian, and the cast
/// of their bytes to `f32` (by `bytemuck`, checked for alignment and length) reads them in the target's own order.
#[cfg(target_endian = "little")]
pub fn load_in_place(blob: &[u8]) -> Result<Model<'_>, LoadError> {
    let b = Blob::unchecked_sections(blob)?;
    b.f32_count()?;
    let weights: &[f32] = bytemuck::try_cast_slice(b.weights).map_err(|_| LoadError::Misaligned)?;
    let temperature = b.temperature_section()?;
    Ok(Model::of_valid(b.header.dims, weights)?.with(temperature))
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::bytes::crc32;

    #[test]
    fn crc32_check_value() {
        // The standard check value of CRC-32/ISO-HDLC.
        assert_eq!(crc32(0, b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(crc32(0, b"1234"), b"56789"), 0xCBF4_3926);
    }
}
