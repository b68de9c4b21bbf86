//! The typed sections after a blob's weights: what the model means (its labels, its feature columns, how the
//! columns are built, how it was trained), readable by a controller without heap and skippable by one that needs
//! none of it.
//!
//! The section area is a sequence of records, each starting at a multiple of 4 bytes from the blob's start:
//!
//! | offset | size | field |
//! |---:|---:|---|
//! | 0 | 2 | kind ([`SectionKind`]; 0 is invalid) |
//! | 2 | 2 | reserved, 0 |
//! | 4 | 4 | body length `L` in bytes |
//! | 8 | 4 | CRC-32 of bytes 0..8 of the record followed by the body |
//! | 12 | `L` | the body |
//! | 12 + `L` | 0-3 | zero bytes up to a multiple of 4 |
//!
//! Kinds: 1-5 are the ones below; 6..=0x7FFF are reserved for later versions of this format and 0x8000..=0xFFFF for
//! a user's own sections. [`crate::format::Blob::parse`], where a reader of the sections starts, skips a kind it does
//! not know (after checking its frame and checksum); a malformed record, a known kind twice, or a known kind whose
//! body breaks its rule is an error ([`crate::LoadError::Section`]). The model loaders read one section, the
//! temperature, since it changes the model's probabilities: they check every record's frame and checksum (damage
//! anywhere in the area is refused rather than read as a blob without a temperature) and the temperature's value,
//! and no other kind's body, so a controller carries none of the other sections' code.
//!
//! | kind | body |
//! |---:|---|
//! | 1, labels | u16 count (= V, END's name last when the model has END), then each name: u16 length (at least 1), UTF-8 bytes; names distinct |
//! | 2, features | u16 count (= F), u8 flags (bit 0: the names follow), u8 0, u64 [`feature_hash`] of the names; then, with bit 0, each name: u16 length (at least 1), UTF-8 bytes (the hash must match them) |
//! | 3, recipe | UTF-8 text: how the feature columns are built from the data (the trainer writes JSON) |
//! | 4, training | UTF-8 text: the training configuration and a fingerprint of the data (the trainer writes JSON) |
//! | 5, temperature | f32 in `2^-6..=2^6`: the temperature of the probabilities ([`crate::temperature`]), applied by the loaders' models |
//!
//! All integers little-endian. Feature names are not checked for distinctness here (the host checks them when it
//! matches columns by name): at F = 4 096 a pairwise check would dominate a controller's load.

use super::bytes::{crc32, u16_at, u32_at};
use super::kinds::{SectionFault, SectionKind};
use crate::error::LoadError;
use crate::model::Dims;
use crate::temperature::Temperature;

/// Bytes of a section record's frame before the body.
pub(crate) const FRAME: usize = 12;
/// Bytes of the features body before the names.
pub(crate) const FEATURES_PREFIX: usize = 12;

/// A section read from a checked blob.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Section<'a> {
    /// The kind code.
    pub kind: u16,
    /// The record's offset from the blob's start.
    pub offset: usize,
    /// The body.
    pub body: &'a [u8],
}

/// The sections of a checked blob, in order.
#[derive(Clone, Debug)]
pub struct Sections<'a> {
    area: &'a [u8],
    at: usize,
    base: usize,
}

impl<'a> Sections<'a> {
    /// The records of `area`, which starts `base` bytes into the blob.
    pub(crate) fn new(area: &'a [u8], base: usize) -> Self {
        Sections { area, at: 0, base }
    }
}

/// The record at `at` of `area`: kind, body range, end (padding included), or why it is malformed.
fn frame(area: &[u8], at: usize) -> Result<(u16, usize, usize, usize), SectionFault> {
    if area.len().saturating_sub(at) < FRAME {
        return Err(SectionFault::Truncated);
    }
    let len = u32_at(area, at + 4) as usize;
    let body = at + FRAME;
    let body_end = body.checked_add(len).ok_or(SectionFault::Truncated)?;
    let end = body_end.checked_next_multiple_of(4).ok_or(SectionFault::Truncated)?;
    if end > area.len() {
        return Err(SectionFault::Truncated);
    }
    Ok((u16_at(area, at), body, body_end, end))
}

impl<'a> Iterator for Sections<'a> {
    type Item = Section<'a>;
    fn next(&mut self) -> Option<Section<'a>> {
        let (kind, body, body_end, end) = frame(self.area, self.at).ok()?;
        let s = Section { kind, offset: self.base + self.at, body: self.area.get(body..body_end)? };
        self.at = end;
        Some(s)
    }
}

/// Checks every record of a section area that starts `base` bytes into the blob.
pub(crate) fn check(area: &[u8], base: usize, dims: &Dims) -> Result<(), LoadError> {
    walk::<true>(area, base, dims).map(|_| ())
}

/// The temperature of a section area that starts `base` bytes into the blob: the one section the loaders read, as it
/// changes what the model computes. Every record's frame, checksum, padding and kind are checked as [`check`] checks
/// them (so damage anywhere in the area is refused, not read as a blob without a temperature), and the
/// temperature's value; the other kinds' bodies are not read, and their rules' code is not in a controller's image.
pub(crate) fn find_temperature(area: &[u8], base: usize, dims: &Dims) -> Result<Option<Temperature>, LoadError> {
    walk::<false>(area, base, dims)
}

/// Checks every record, each known kind's body with `BODIES` (else only the temperature's), and returns the
/// temperature.
fn walk<const BODIES: bool>(area: &[u8], base: usize, dims: &Dims) -> Result<Option<Temperature>, LoadError> {
    let mut seen = 0u32;
    let mut temperature = None;
    let mut at = 0usize;
    while at < area.len() {
        at = record::<BODIES>(area, at, dims, &mut seen, &mut temperature).map_err(|fault| LoadError::Section {
            kind: u16_at(area, at),
            offset: base + at,
            fault,
        })?;
    }
    Ok(temperature)
}

/// Checks the record at `at` (`seen`: the known kinds before it, one bit each) and returns where the next starts;
/// a temperature is checked and kept in `temperature`.
fn record<const BODIES: bool>(
    area: &[u8],
    at: usize,
    dims: &Dims,
    seen: &mut u32,
    temperature: &mut Option<Temperature>,
) -> Result<usize, SectionFault> {
    let (kind, body, body_end, end) = frame(area, at)?;
    let bytes = area.get(body..body_end).unwrap_or(&[]);
    if crc32(crc32(0, area.get(at..at + 8).unwrap_or(&[])), bytes) != u32_at(area, at + 8) {
        return Err(SectionFault::Checksum);
    }
    // The padding bytes are the high end of the record's last word (little-endian): zero when it shifted out.
    let pad = (end - body_end) as u32;
    if u16_at(area, at + 2) != 0 || u32_at(area, end - 4).checked_shr(32 - 8 * pad).is_some_and(|p| p != 0) {
        return Err(SectionFault::Padding);
    }
    if kind == 0 {
        return Err(SectionFault::ZeroKind);
    }
    if let Some(known) = SectionKind::from_code(kind) {
        let bit = 1u32 << known.code();
        if *seen & bit != 0 {
            return Err(SectionFault::Duplicate);
        }
        *seen |= bit;
        if known == SectionKind::Temperature {
            *temperature = Some(temperature_body(bytes)?);
        } else if BODIES {
            check_body(known, bytes, dims)?;
        }
    }
    Ok(end)
}

/// Checks a known kind's body against its rule and the model's dimensions.
fn check_body(kind: SectionKind, body: &[u8], dims: &Dims) -> Result<(), SectionFault> {
    match kind {
        SectionKind::Labels => {
            let count = usize::from(u16_at(body, 0));
            if body.len() < 2 {
                return Err(SectionFault::Body);
            }
            if count != usize::from(dims.vocab) {
                return Err(SectionFault::Count { expected: usize::from(dims.vocab), got: count });
            }
            // V is at most MAX_VOCAB: the pairwise check is a few hundred comparisons.
            check_names(body.get(2..).unwrap_or(&[]), count, true).map(|_| ())
        }
        SectionKind::Features => {
            let (Some(&flags), Some(&zero)) = (body.get(2), body.get(3)) else {
                return Err(SectionFault::Body);
            };
            if body.len() < FEATURES_PREFIX || flags > 1 || zero != 0 {
                return Err(SectionFault::Body);
            }
            let count = usize::from(u16_at(body, 0));
            if count != usize::from(dims.features) {
                return Err(SectionFault::Count { expected: usize::from(dims.features), got: count });
            }
            let rest = body.get(FEATURES_PREFIX..).unwrap_or(&[]);
            if flags == 0 {
                return if rest.is_empty() { Ok(()) } else { Err(SectionFault::Body) };
            }
            if check_names(rest, count, false)? != u64_at(body, 4) {
                return Err(SectionFault::Body);
            }
            Ok(())
        }
        SectionKind::Recipe | SectionKind::Training => text(body, 0).map(|_| ()).ok_or(SectionFault::Body),
        SectionKind::Temperature => temperature_body(body).map(|_| ()),
    }
}

/// The temperature a body holds: 4 bytes, an f32 within the temperature range.
fn temperature_body(body: &[u8]) -> Result<Temperature, SectionFault> {
    match body {
        &[a, b, c, d] => Temperature::new(f32::from_le_bytes([a, b, c, d])).ok_or(SectionFault::Body),
        _ => Err(SectionFault::Body),
    }
}

/// Checks that `list` is exactly `count` names, each a u16 length of at least 1 and that many UTF-8 bytes, none
/// equal to an earlier one when `distinct`, and returns their [`feature_hash`]. One loop for both lists, on the
/// names' bytes: the loader's code is counted in a controller's flash.
#[inline(never)]
fn check_names(list: &[u8], count: usize, distinct: bool) -> Result<u64, SectionFault> {
    let mut at = 0;
    let mut hash = FNV_OFFSET;
    for _ in 0..count {
        let len = usize::from(u16_at(list, at));
        let (Some(name), true) = (list.get(at + 2..at + 2 + len), len > 0) else {
            return Err(SectionFault::Body);
        };
        // The name's bytes, then its terminating zero byte (`h ^ 0` is `h`).
        hash = text(name, hash).ok_or(SectionFault::Body)?.wrapping_mul(FNV_PRIME);
        // The earlier names (none for the features): each is a length and its bytes, as checked above.
        let mut j = if distinct { 0 } else { at };
        while j < at {
            let other = list.get(j + 2..j + 2 + usize::from(u16_at(list, j))).unwrap_or(&[]);
            if other.len() == len && other.iter().zip(name).all(|(x, y)| x == y) {
                return Err(SectionFault::Body);
            }
            j += 2 + other.len();
        }
        at += 2 + len;
    }
    if at == list.len() { Ok(hash) } else { Err(SectionFault::Body) }
}

/// FNV-1a (64-bit) of `b` continued from `hash`, if `b` is UTF-8 as `core::str::from_utf8` defines it (no overlong
/// form, no surrogate, nothing above U+10FFFF: the ranges of table 3-7 of the Unicode standard). One pass, in a
/// fraction of `from_utf8`'s code: the loader needs the answer, not a `str`.
#[inline(never)]
fn text(b: &[u8], mut hash: u64) -> Option<u64> {
    // Continuation bytes still expected, and the range of the next one.
    let (mut need, mut lo, mut hi) = (0u8, 0x80u8, 0xBFu8);
    for &c in b {
        hash = (hash ^ u64::from(c)).wrapping_mul(FNV_PRIME);
        if need > 0 {
            if c < lo || c > hi {
                return None;
            }
            (need, lo, hi) = (need - 1, 0x80, 0xBF);
        } else if c >= 0x80 {
            if !(0xC2..=0xF4).contains(&c) {
                return None;
            }
            need = 1 + u8::from(c >= 0xE0) + u8::from(c >= 0xF0);
            lo = match c {
                0xE0 => 0xA0,
                0xF0 => 0x90,
                _ => 0x80,
            };
            hi = match c {
                0xED => 0x9F,
                0xF4 => 0x8F,
                _ => 0xBF,
            };
        }
    }
    if need == 0 { Some(hash) } else { None }
}

fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from(u32_at(b, at)) | (u64::from(u32_at(b, at + 4)) << 32)
}

/// A list of names borrowed from a checked section, in order.
#[derive(Clone, Debug)]
pub struct Names<'a> {
    rest: &'a [u8],
    left: usize,
}

impl<'a> Names<'a> {
    /// The names of a checked labels body.
    pub(crate) fn of_labels(body: &'a [u8]) -> Self {
        Names { rest: body.get(2..).unwrap_or(&[]), left: usize::from(u16_at(body, 0)) }
    }

    /// The name with id `i`.
    pub fn get(&self, i: usize) -> Option<&'a str> {
        self.clone().nth(i)
    }

    /// The id of `name`.
    pub fn id_of(&self, name: &str) -> Option<usize> {
        Iterator::position(&mut self.clone(), |n| n == name)
    }
}

impl<'a> Iterator for Names<'a> {
    type Item = &'a str;
    fn next(&mut self) -> Option<&'a str> {
        if self.left == 0 {
            return None;
        }
        let len = usize::from(u16_at(self.rest, 0));
        let name = self.rest.get(2..2 + len)?;
        self.rest = self.rest.get(2 + len..).unwrap_or(&[]);
        self.left -= 1;
        core::str::from_utf8(name).ok()
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        (self.left, Some(self.left))
    }
}

impl ExactSizeIterator for Names<'_> {}

/// The feature columns a checked blob records.
#[derive(Clone, Debug)]
pub struct Features<'a> {
    /// The number of columns (the model's F).
    pub count: u16,
    /// [`feature_hash`] of the columns' names: a controller compares it with its own front end's.
    pub hash: u64,
    /// The names, when the blob carries them.
    pub names: Option<Names<'a>>,
}

impl<'a> Features<'a> {
    /// The fields of a checked features body.
    pub(crate) fn of_body(body: &'a [u8]) -> Self {
        let count = u16_at(body, 0);
        let names = (body.get(2) == Some(&1))
            .then(|| Names { rest: body.get(FEATURES_PREFIX..).unwrap_or(&[]), left: usize::from(count) });
        Features { count, hash: u64_at(body, 4), names }
    }
}

/// FNV-1a (64-bit) of the names in order, each followed by a zero byte: the fingerprint of a feature layout that a
/// blob carries even without the names.
pub fn feature_hash<'n>(names: impl IntoIterator<Item = &'n str>) -> u64 {
    let mut h = FNV_OFFSET;
    for name in names {
        for &b in name.as_bytes().iter().chain(&[0u8]) {
            h = (h ^ u64::from(b)).wrapping_mul(FNV_PRIME);
        }
    }
    h
}

/// FNV-1a (64-bit): the offset basis and the prime.
const FNV_OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const FNV_PRIME: u64 = 0x0000_0100_0000_01b3;
