//! The cooperation-model blob: a fixed little-endian header and a postcard payload of the two tables, in the style
//! of the model blob ([`crate::format`]).
//!
//! | offset | size | field |
//! |---:|---:|---|
//! | 0 | 4 | magic `b"ANTC"` |
//! | 4 | 2 | format version, [`COOP_FORMAT_VERSION`] |
//! | 6 | 1 | S, world states |
//! | 7 | 1 | V, human actions |
//! | 8 | 1 | R, robot actions |
//! | 9 | 1 | initial state |
//! | 10 | 2 | reserved, 0 |
//! | 12 | 4 | payload length in bytes |
//! | 16 | 4 | CRC-32 (IEEE 802.3) of bytes 0..16 followed by the payload |
//! | 20 | .. | payload: postcard tuple of two sequences, the transition table (varint count, then one byte per next state) and the reward table (varint count, then each f32 as 4 little-endian bytes), both in the layout of [`super::model`] |
//!
//! Loading validates in this order: the framing both blob formats share (length, magic, version, total length,
//! checksum: `format::envelope`), then reserved bytes, dimensions against the
//! capacities, initial state, payload decoding (each table's count checked before its entries are read), trailing
//! bytes, next states, rewards' finiteness. Every truncation and every single-bit flip of a valid blob is rejected.

use super::error::{CoopLoadError, PlanError};
use super::model::{CoopDims, CoopModel};
use crate::format::envelope::Envelope;
use crate::format::{byte_at, put, u16_at};
use serde::de::{DeserializeSeed, SeqAccess, Visitor};

/// The first four bytes of every cooperation blob.
pub const COOP_MAGIC: [u8; 4] = *b"ANTC";
/// The format version this core writes and reads.
pub const COOP_FORMAT_VERSION: u16 = 1;
/// Header length in bytes.
pub const COOP_HEADER_LEN: usize = 20;
/// The cooperation blob's framing: one area, the payload, under the header's checksum.
const ENVELOPE: Envelope<1> =
    Envelope { magic: COOP_MAGIC, version: COOP_FORMAT_VERSION, header_len: COOP_HEADER_LEN, lengths_at: [12] };

/// Reads and checks the header (and the checksum over header and payload) without decoding the tables.
pub fn read_coop_header(blob: &[u8]) -> Result<CoopDims, CoopLoadError> {
    ENVELOPE.open::<CoopLoadError>(blob)?;
    let reserved = u16_at(blob, 10);
    if reserved != 0 {
        return Err(CoopLoadError::Reserved(reserved));
    }
    let dims = CoopDims {
        states: byte_at(blob, 6),
        human: byte_at(blob, 7),
        robot: byte_at(blob, 8),
        initial: byte_at(blob, 9),
    };
    dims.validate()?;
    Ok(dims)
}

/// Fills a caller's buffer from a postcard sequence whose count must be exactly the buffer's length.
struct FillSeed<'b, T> {
    out: &'b mut [T],
}

impl<'de, T: serde::Deserialize<'de>> DeserializeSeed<'de> for FillSeed<'_, T> {
    type Value = Result<(), CoopLoadError>;
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de, T: serde::Deserialize<'de>> Visitor<'de> for FillSeed<'_, T> {
    type Value = Result<(), CoopLoadError>;
    fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("a table")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        // postcard announces the count first: refuse a wrong one before reading an entry.
        let expected = self.out.len();
        match seq.size_hint() {
            Some(n) if n == expected => {}
            got => return Ok(Err(CoopLoadError::TableLength { expected, got: got.unwrap_or(0) })),
        }
        for slot in self.out.iter_mut() {
            match seq.next_element::<T>()? {
                Some(x) => *slot = x,
                None => return Ok(Err(CoopLoadError::Payload)),
            }
        }
        Ok(Ok(()))
    }
}

/// Where the reward table goes: f32 as stored, or Q16 integers for the fixed-point planner.
pub(crate) trait RewardOut {
    /// Entries.
    fn len(&self) -> usize;
    /// Stores entry `index`, read as `value`.
    fn set(&mut self, index: usize, value: f32) -> Result<(), CoopLoadError>;
}

impl RewardOut for [f32] {
    fn len(&self) -> usize {
        <[f32]>::len(self)
    }
    fn set(&mut self, index: usize, value: f32) -> Result<(), CoopLoadError> {
        if let Some(slot) = self.get_mut(index) {
            *slot = value;
        }
        Ok(())
    }
}

impl RewardOut for [i32] {
    fn len(&self) -> usize {
        <[i32]>::len(self)
    }
    fn set(&mut self, index: usize, value: f32) -> Result<(), CoopLoadError> {
        let q = q16_from_f32_bits(value.to_bits()).ok_or(CoopLoadError::NonFiniteReward { index })?;
        if let Some(slot) = self.get_mut(index) {
            *slot = q;
        }
        Ok(())
    }
}

/// `round(x * 2^16)` of the f32 with these bits, from its sign, exponent and mantissa by integer operations only
/// (no float operation runs: the fixed-point path's loader uses it): round to nearest, ties away from zero,
/// saturated to i32; subnormals give 0; `None` for an infinity or NaN.
pub fn q16_from_f32_bits(bits: u32) -> Option<i32> {
    let exp = (bits >> 23) & 0xFF;
    if exp == 0xFF {
        return None;
    }
    if exp == 0 {
        // |x| < 2^-126: far below half a Q16 step.
        return Some(0);
    }
    let mant = i64::from((bits & 0x7F_FFFF) | 0x80_0000);
    // x = mant * 2^(exp - 150), so x * 2^16 = mant * 2^(exp - 134).
    let shift = exp as i32 - 134;
    let mag = if shift >= 0 {
        if shift >= 8 { i64::from(i32::MAX) + 1 } else { mant << shift }
    } else if shift <= -25 {
        0
    } else {
        let s = (-shift) as u32;
        (mant + (1 << (s - 1))) >> s
    };
    let v = if bits >> 31 == 1 { -mag } else { mag };
    Some(v.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32)
}

/// Fills the reward table from its postcard sequence (count checked first).
struct RewardSeed<'b, O: ?Sized> {
    out: &'b mut O,
}

impl<'de, O: RewardOut + ?Sized> DeserializeSeed<'de> for RewardSeed<'_, O> {
    type Value = Result<(), CoopLoadError>;
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de, O: RewardOut + ?Sized> Visitor<'de> for RewardSeed<'_, O> {
    type Value = Result<(), CoopLoadError>;
    fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("a reward table")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let expected = self.out.len();
        match seq.size_hint() {
            Some(n) if n == expected => {}
            got => return Ok(Err(CoopLoadError::TableLength { expected, got: got.unwrap_or(0) })),
        }
        for index in 0..expected {
            match seq.next_element::<f32>()? {
                Some(x) => {
                    if let Err(e) = self.out.set(index, x) {
                        return Ok(Err(e));
                    }
                }
                None => return Ok(Err(CoopLoadError::Payload)),
            }
        }
        Ok(Ok(()))
    }
}

/// Both tables, as a postcard tuple.
struct TablesSeed<'b, O: ?Sized> {
    next: &'b mut [u8],
    reward: &'b mut O,
}

impl<'de, O: RewardOut + ?Sized> DeserializeSeed<'de> for TablesSeed<'_, O> {
    type Value = Result<(), CoopLoadError>;
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_tuple(2, self)
    }
}

impl<'de, O: RewardOut + ?Sized> Visitor<'de> for TablesSeed<'_, O> {
    type Value = Result<(), CoopLoadError>;
    fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("the transition and reward tables")
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        match seq.next_element_seed(FillSeed { out: self.next })? {
            Some(Ok(())) => {}
            Some(Err(e)) => return Ok(Err(e)),
            None => return Ok(Err(CoopLoadError::Payload)),
        }
        match seq.next_element_seed(RewardSeed { out: self.reward })? {
            Some(r) => Ok(r),
            None => Ok(Err(CoopLoadError::Payload)),
        }
    }
}

/// Decodes the payload of a checked blob into the tables.
fn decode_tables<O: RewardOut + ?Sized>(blob: &[u8], next: &mut [u8], reward: &mut O) -> Result<(), CoopLoadError> {
    let payload = blob.get(COOP_HEADER_LEN..).unwrap_or(&[]);
    let mut de = postcard::Deserializer::from_bytes(payload);
    TablesSeed { next, reward }.deserialize(&mut de).map_err(|_| CoopLoadError::Payload)??;
    let rest = de.finalize().map_err(|_| CoopLoadError::Payload)?;
    if !rest.is_empty() {
        return Err(CoopLoadError::TrailingBytes);
    }
    Ok(())
}

/// Loads a blob into the caller's tables (each at least S x V x R entries; see [`read_coop_header`] and
/// [`CoopDims::table_len`]) and returns the validated model borrowing them.
pub fn load_coop<'a>(blob: &[u8], next: &'a mut [u8], reward: &'a mut [f32]) -> Result<CoopModel<'a>, CoopLoadError> {
    let (dims, next, reward) = load_tables(blob, next, reward)?;
    CoopModel::new(dims, next, reward)
}

/// The loaders' common part: the header, the first S x V x R entries of each of the caller's tables, and the
/// payload decoded into them.
pub(crate) fn load_tables<'a, R>(
    blob: &[u8],
    next: &'a mut [u8],
    reward: &'a mut [R],
) -> Result<(CoopDims, &'a [u8], &'a [R]), CoopLoadError>
where
    [R]: RewardOut,
{
    let dims = read_coop_header(blob)?;
    let needed = dims.table_len();
    let got = next.len().min(reward.len());
    let (Some(next), Some(reward)) = (next.get_mut(..needed), reward.get_mut(..needed)) else {
        return Err(CoopLoadError::BufferTooSmall { needed, got });
    };
    decode_tables(blob, &mut *next, &mut *reward)?;
    Ok((dims, next, reward))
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

/// Length of the blob of a cooperation model with these dimensions.
pub fn coop_blob_len(dims: &CoopDims) -> usize {
    let n = dims.table_len();
    COOP_HEADER_LEN + 2 * varint_len(n) + n + 4 * n
}

/// Writes the blob of `model` into `out` and returns its length.
pub fn encode_coop(model: &CoopModel<'_>, out: &mut [u8]) -> Result<usize, PlanError> {
    let dims = *model.dims();
    let needed = coop_blob_len(&dims);
    let got = out.len();
    let Some(out) = out.get_mut(..needed) else {
        return Err(PlanError::BufferTooSmall { needed, got });
    };
    let (head, payload) = out.split_at_mut(COOP_HEADER_LEN);
    let written = postcard::to_slice(&(model.next_table(), model.reward_table()), payload)
        .map_err(|_| PlanError::BufferTooSmall { needed, got })?
        .len();
    let mut h = [0u8; COOP_HEADER_LEN];
    put(&mut h, 6, &[dims.states, dims.human, dims.robot, dims.initial]);
    ENVELOPE.seal(&mut h, [written], payload.get(..written).unwrap_or(&[]));
    head.copy_from_slice(&h);
    Ok(COOP_HEADER_LEN + written)
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn q16_conversion_by_hand() {
        let q = |x: f32| q16_from_f32_bits(x.to_bits());
        assert_eq!(q(1.0), Some(65536));
        assert_eq!(q(-2.5), Some(-163840));
        assert_eq!(q(0.0), Some(0));
        assert_eq!(q(-0.0), Some(0));
        assert_eq!(q(1.0 / 131072.0), Some(1)); // half a step rounds away from zero
        assert_eq!(q(-1.0 / 131072.0), Some(-1));
        assert_eq!(q(1.0 / 262144.0), Some(0));
        assert_eq!(q(3.0e-40), Some(0)); // subnormal
        assert_eq!(q(40000.0), Some(i32::MAX));
        assert_eq!(q(-1.0e30), Some(i32::MIN));
        assert_eq!(q(f32::INFINITY), None);
        assert_eq!(q(f32::NAN), None);
        // Every value round(x * 2^16) for x a multiple of 2^-20 in [-8, 8], against f64.
        for k in -(8 << 20)..=(8 << 20) {
            if k % 97 != 0 {
                continue;
            }
            let x = k as f32 / 1_048_576.0;
            let want = (f64::from(x) * 65536.0).round() as i32;
            assert_eq!(q(x), Some(want), "{x}");
        }
    }

    #[test]
    fn blob_len_matches_postcard() {
        let dims = CoopDims { states: 2, human: 3, robot: 2, initial: 1 };
        let next = [0u8, 1, 1, 0, 0, 0, 1, 1, 1, 1, 0, 1];
        let reward = [0.5f32; 12];
        let m = CoopModel::new(dims, &next, &reward).unwrap();
        let mut out = [0u8; 128];
        assert_eq!(encode_coop(&m, &mut out).unwrap(), coop_blob_len(&dims));
        // 20 header + (1 + 12) transitions + (1 + 48) rewards.
        assert_eq!(coop_blob_len(&dims), 82);
    }
}
