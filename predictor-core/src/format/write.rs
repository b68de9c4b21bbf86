//! Writing blobs: the f32 blob ([`encode`]), a blob around weights encoded elsewhere ([`encode_raw`], the
//! fixed-point writer's), the section records and the bodies of the kinds this core knows. The host's tools write
//! blobs; a controller only reads them ([`crate::format`]), so none of this is in a controller's image. Re-exported
//! by [`crate::host`].

use super::bytes::{crc32, put};
use super::kinds::{SectionFault, SectionKind};
use super::sections::{FEATURES_PREFIX, FRAME, feature_hash};
use super::{ENVELOPE, HEADER_LEN, ScalarKind};
use crate::error::{Error, LoadError};
use crate::model::{Activation, ContextMode, DecoderStart, Dims, Model, ModelKind};

/// A section to write: its kind code (a [`SectionKind::code`] or a user kind from 0x8000) and its body.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SectionRef<'a> {
    /// The kind code.
    pub kind: u16,
    /// The body.
    pub body: &'a [u8],
}

impl<'a> SectionRef<'a> {
    /// A section of a known kind.
    pub const fn new(kind: SectionKind, body: &'a [u8]) -> Self {
        SectionRef { kind: kind.code(), body }
    }
}

/// Bytes a section record with a body of `body_len` bytes takes, padding included.
pub const fn section_len(body_len: usize) -> usize {
    FRAME + body_len.next_multiple_of(4)
}

/// Bytes of the section area for `sections` (each record with its padding): what a writer adds after the weights.
pub fn area_len(sections: &[SectionRef<'_>]) -> usize {
    sections.iter().map(|s| section_len(s.body.len())).sum()
}

/// Writes the records of `sections` into `area` (exactly [`area_len`] bytes).
pub(crate) fn write_area(sections: &[SectionRef<'_>], area: &mut [u8]) {
    let mut at = 0usize;
    for s in sections {
        let end = at + section_len(s.body.len());
        if let Some(rec) = area.get_mut(at..end) {
            rec.fill(0);
        }
        let len = (s.body.len() as u32).to_le_bytes();
        let frame = [s.kind.to_le_bytes()[0], s.kind.to_le_bytes()[1], 0, 0, len[0], len[1], len[2], len[3]];
        put(area, at, &frame);
        put(area, at + 8, &crc32(crc32(0, &frame), s.body).to_le_bytes());
        put(area, at + FRAME, s.body);
        at = end;
    }
}

/// Bytes of `names` as a name list (each a u16 length and the bytes).
fn names_len<S: AsRef<str>>(names: &[S]) -> usize {
    names.iter().map(|n| 2 + n.as_ref().len()).sum()
}

/// Writes `names` as a name list into `out` from `at`; an empty or over-long name is refused.
fn write_names<S: AsRef<str>>(kind: SectionKind, names: &[S], out: &mut [u8], mut at: usize) -> Result<(), Error> {
    for n in names {
        let b = n.as_ref().as_bytes();
        let len = u16::try_from(b.len()).ok().filter(|&l| l > 0).ok_or(body_error(kind))?;
        put(out, at, &len.to_le_bytes());
        put(out, at + 2, b);
        at += 2 + b.len();
    }
    Ok(())
}

fn body_error(kind: SectionKind) -> Error {
    Error::Load(LoadError::Section { kind: kind.code(), offset: 0, fault: SectionFault::Body })
}

/// Bytes of the labels body for `names`.
pub fn labels_body_len<S: AsRef<str>>(names: &[S]) -> usize {
    2 + names_len(names)
}

/// Writes the labels body for `names` (in id order) into `out` and returns its length. More than 65 535 names, an
/// empty name or one over 65 535 bytes is an error; so is a buffer shorter than [`labels_body_len`].
pub fn write_labels_body<S: AsRef<str>>(names: &[S], out: &mut [u8]) -> Result<usize, Error> {
    let needed = labels_body_len(names);
    let got = out.len();
    let out = out.get_mut(..needed).ok_or(Error::BufferTooSmall { needed, got })?;
    let count = u16::try_from(names.len()).map_err(|_| body_error(SectionKind::Labels))?;
    put(out, 0, &count.to_le_bytes());
    write_names(SectionKind::Labels, names, out, 2)?;
    Ok(needed)
}

/// Bytes of the features body for `names`, with or without the names themselves.
pub fn features_body_len<S: AsRef<str>>(names: &[S], with_names: bool) -> usize {
    FEATURES_PREFIX + if with_names { names_len(names) } else { 0 }
}

/// Writes the features body for the columns `names` (count and hash always, the names when `with_names`) into
/// `out` and returns its length. More than 65 535 names is an error, and, when the names are written, an empty name
/// or one over 65 535 bytes; so is a buffer shorter than [`features_body_len`].
pub fn write_features_body<S: AsRef<str>>(names: &[S], with_names: bool, out: &mut [u8]) -> Result<usize, Error> {
    let needed = features_body_len(names, with_names);
    let got = out.len();
    let out = out.get_mut(..needed).ok_or(Error::BufferTooSmall { needed, got })?;
    let count = u16::try_from(names.len()).map_err(|_| body_error(SectionKind::Features))?;
    write_prefix(count, with_names, feature_hash(names.iter().map(AsRef::as_ref)), out);
    if with_names {
        write_names(SectionKind::Features, names, out, FEATURES_PREFIX)?;
    }
    Ok(needed)
}

/// Writes the features body of `count` columns known only by their names' hash (no names) into `out` and returns
/// its length ([`features_body_len`] without names); a buffer shorter than that is an error.
pub fn write_features_hash_body(count: u16, hash: u64, out: &mut [u8]) -> Result<usize, Error> {
    let got = out.len();
    let out = out.get_mut(..FEATURES_PREFIX).ok_or(Error::BufferTooSmall { needed: FEATURES_PREFIX, got })?;
    write_prefix(count, false, hash, out);
    Ok(FEATURES_PREFIX)
}

/// The features body's prefix: the count, the flags (bit 0: the names follow), a zero byte and the hash.
fn write_prefix(count: u16, with_names: bool, hash: u64, out: &mut [u8]) {
    put(out, 0, &count.to_le_bytes());
    put(out, 2, &[u8::from(with_names), 0]);
    put(out, 4, &hash.to_le_bytes());
}

/// The checksum a blob's header should hold: CRC-32 of its first 28 bytes and of the weights its header announces
/// (as far as the blob holds them). For tools that edit a header on purpose (tests, fuzzing) and reseal it.
pub fn header_crc(blob: &[u8]) -> u32 {
    ENVELOPE.crc(blob)
}

/// Length of an f32 blob for a model with these dimensions and sections.
pub fn blob_len(dims: &Dims, sections: &[SectionRef<'_>]) -> usize {
    HEADER_LEN + 4 * dims.param_count() + area_len(sections)
}

/// Writes the f32 blob of `model` with `sections` into `out` and returns its length. The sections' bodies are
/// written as given: a reader checks them ([`crate::format::Blob::parse`]), so a writer should parse what it wrote. The model's own
/// temperature ([`Model::temperature`]) is not written unless `sections` holds it: the blob's temperature is its
/// temperature section's.
pub fn encode(model: &Model<'_>, sections: &[SectionRef<'_>], out: &mut [u8]) -> Result<usize, Error> {
    let dims = model.dims();
    let weights_len = 4 * dims.param_count();
    let needed = blob_len(dims, sections);
    let got = out.len();
    let Some(out) = out.get_mut(..needed) else {
        return Err(Error::BufferTooSmall { needed, got });
    };
    let (head, rest) = out.split_at_mut(HEADER_LEN);
    let (weights, area) = rest.split_at_mut(weights_len);
    for (bytes, w) in weights.chunks_exact_mut(4).zip(model.params()) {
        bytes.copy_from_slice(&w.to_le_bytes());
    }
    write_area(sections, area);
    head.copy_from_slice(&header_bytes(dims, ScalarKind::F32, weights, area.len()));
    Ok(needed)
}

/// Writes a blob of the given scalar kind around already-encoded `weights` and `sections`, and returns its length
/// (the fixed-point writer, [`crate::host::quantize()`], builds its weights in place and shares the rest). The
/// weights are not checked here; [`crate::load`] and [`crate::fixed::load`] check them.
pub fn encode_raw(
    dims: &Dims,
    scalar: ScalarKind,
    weights: &[u8],
    sections: &[SectionRef<'_>],
    out: &mut [u8],
) -> Result<usize, Error> {
    let area_len = area_len(sections);
    let needed = HEADER_LEN + weights.len() + area_len;
    let got = out.len();
    let Some(out) = out.get_mut(..needed) else {
        return Err(Error::BufferTooSmall { needed, got });
    };
    if let Some(body) = out.get_mut(HEADER_LEN..HEADER_LEN + weights.len()) {
        body.copy_from_slice(weights);
    }
    finish_in_place(dims, scalar, weights.len(), sections, out);
    Ok(needed)
}

/// Completes a blob whose `weights_len` bytes of weights already follow the header's place in `out` (the blob's
/// exact length): writes the section area, then the header with its checksum. The fixed-point writer
/// ([`crate::host::quantize()`]) builds the weights in place and calls this.
pub(crate) fn finish_in_place(
    dims: &Dims,
    scalar: ScalarKind,
    weights_len: usize,
    sections: &[SectionRef<'_>],
    out: &mut [u8],
) {
    let (head, rest) = out.split_at_mut(HEADER_LEN.min(out.len()));
    let (weights, area) = rest.split_at_mut(weights_len.min(rest.len()));
    write_area(sections, area);
    let header = header_bytes(dims, scalar, weights, area.len());
    if head.len() == HEADER_LEN {
        head.copy_from_slice(&header);
    }
}

/// The header for `dims`, `scalar`, `weights` and a section area of `sections_len` bytes, checksum included.
fn header_bytes(dims: &Dims, scalar: ScalarKind, weights: &[u8], sections_len: usize) -> [u8; HEADER_LEN] {
    let window = match dims.context {
        ContextMode::Streaming => 0,
        ContextMode::Window(w) => w,
    };
    let flags = u8::from(dims.has_end) | (u8::from(dims.decoder_start == DecoderStart::LastObserved) << 1);
    let mut h = [0u8; HEADER_LEN];
    let fields: [(usize, &[u8]); 9] = [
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
    ];
    for (at, bytes) in fields {
        put(&mut h, at, bytes);
    }
    ENVELOPE.seal(&mut h, [weights.len(), sections_len], weights);
    h
}
