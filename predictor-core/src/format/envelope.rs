//! The framing both blob formats share (the model's, [`crate::format`], and the cooperation model's,
//! [`crate::planner`]): a header that starts with a four-byte magic and a little-endian u16 format version, holds
//! the lengths of the areas after it as little-endian u32 fields and ends with a CRC-32 ([`crc32`]) of the header
//! before it followed by the first area. A blob is exactly its header and its areas.
//!
//! [`Envelope::open`] checks, in this order: that the header is there, the magic, the version, the total length
//! (short, then long), the checksum. Each format then checks its own fields. The writers fill their own fields and
//! [`Envelope::seal`] the rest, so the framing is read and written in one place.

use super::bytes::{crc32, put, u16_at, u32_at};

/// A blob format's framing: its magic, version, header length and where the header holds the areas' lengths.
pub(crate) struct Envelope<const AREAS: usize> {
    /// The first four bytes.
    pub(crate) magic: [u8; 4],
    /// The format version, at offset 4.
    pub(crate) version: u16,
    /// Header length in bytes; its last four hold the checksum.
    pub(crate) header_len: usize,
    /// The offsets of the areas' u32 lengths in the header, in the areas' order. The checksum covers the first area.
    pub(crate) lengths_at: [usize; AREAS],
}

/// Why a blob's framing was refused: the variants both formats' load errors share, converted into theirs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum EnvelopeError {
    /// Shorter than the header, or than the areas the header announces.
    Truncated {
        /// Bytes needed.
        needed: usize,
        /// Bytes present.
        got: usize,
    },
    /// Not the format's magic.
    BadMagic,
    /// A format version this core does not read.
    UnsupportedVersion(u16),
    /// Bytes after the areas the header announces.
    TrailingBytes,
    /// The stored checksum is not the computed one.
    Checksum {
        /// Stored in the header.
        stored: u32,
        /// Computed over the bytes.
        computed: u32,
    },
}

/// A blob whose framing was checked: the areas' lengths (the blob holds exactly them) and the stored checksum.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Opened<const AREAS: usize> {
    /// The areas' lengths in bytes, in blob order.
    pub(crate) lengths: [usize; AREAS],
    /// The checksum, as stored (and as computed).
    pub(crate) crc: u32,
}

impl<const AREAS: usize> Envelope<AREAS> {
    /// The offset of the stored checksum: the header's last four bytes.
    const fn crc_at(&self) -> usize {
        self.header_len.saturating_sub(4)
    }

    /// Checks the framing of `blob` (the module's order) and returns the areas' lengths, or the format's own error
    /// (each made where it is found, so that no conversion between the two enums runs).
    #[inline(always)]
    pub(crate) fn open<E: From<EnvelopeError>>(&self, blob: &[u8]) -> Result<Opened<AREAS>, E> {
        if blob.len() < self.header_len {
            return Err(EnvelopeError::Truncated { needed: self.header_len, got: blob.len() }.into());
        }
        if blob.get(0..4) != Some(&self.magic[..]) {
            return Err(EnvelopeError::BadMagic.into());
        }
        let version = u16_at(blob, 4);
        if version != self.version {
            return Err(EnvelopeError::UnsupportedVersion(version).into());
        }
        let lengths = self.lengths_at.map(|at| u32_at(blob, at) as usize);
        let total = lengths.iter().fold(self.header_len, |n, &len| n.saturating_add(len));
        if blob.len() < total {
            return Err(EnvelopeError::Truncated { needed: total, got: blob.len() }.into());
        }
        if blob.len() > total {
            return Err(EnvelopeError::TrailingBytes.into());
        }
        let stored = u32_at(blob, self.crc_at());
        let computed = self.crc_over(blob, lengths.first().copied().unwrap_or(0));
        if stored != computed {
            return Err(EnvelopeError::Checksum { stored, computed }.into());
        }
        Ok(Opened { lengths, crc: stored })
    }

    /// The checksum `blob`'s header should hold: CRC-32 of the header before the checksum, then of the first area
    /// its header announces (as far as the blob holds it).
    pub(crate) fn crc(&self, blob: &[u8]) -> u32 {
        self.crc_over(blob, self.lengths_at.first().map_or(0, |&at| u32_at(blob, at) as usize))
    }

    /// [`Envelope::crc`] for a first area of `first` bytes.
    #[inline(always)]
    fn crc_over(&self, blob: &[u8], first: usize) -> u32 {
        let end = self.header_len.saturating_add(first).min(blob.len());
        let head = crc32(0, blob.get(..self.crc_at()).unwrap_or(&[]));
        crc32(head, blob.get(self.header_len..end).unwrap_or(&[]))
    }

    /// Completes `header` (`header_len` bytes, the format's own fields already written) for areas of `lengths`
    /// whose first is `first`: the magic, the version, the lengths and the checksum.
    pub(crate) fn seal(&self, header: &mut [u8], lengths: [usize; AREAS], first: &[u8]) {
        put(header, 0, &self.magic);
        put(header, 4, &self.version.to_le_bytes());
        for (&at, len) in self.lengths_at.iter().zip(lengths) {
            put(header, at, &(len as u32).to_le_bytes());
        }
        let crc = crc32(crc32(0, header.get(..self.crc_at()).unwrap_or(&[])), first);
        put(header, self.crc_at(), &crc.to_le_bytes());
    }
}

#[cfg(test)]
#[allow(clippy::indexing_slicing, clippy::unwrap_used)]
mod tests {
    use super::*;

    /// A format of two areas: a 20-byte header with their lengths at 8 and 12 and the checksum in its last four
    /// bytes.
    const TWO: Envelope<2> = Envelope { magic: *b"TEST", version: 7, header_len: 20, lengths_at: [8, 12] };

    fn open(blob: &[u8]) -> Result<Opened<2>, EnvelopeError> {
        TWO.open(blob)
    }

    fn sealed(first: &[u8], second: &[u8]) -> [u8; 64] {
        let mut b = [0u8; 64];
        let n = 20 + first.len() + second.len();
        b[20..20 + first.len()].copy_from_slice(first);
        b[20 + first.len()..n].copy_from_slice(second);
        let (head, _) = b.split_at_mut(20);
        TWO.seal(head, [first.len(), second.len()], first);
        b
    }

    /// A sealed blob opens, with its lengths and the checksum computed by hand (CRC-32 of the header's first 16
    /// bytes, then of the first area); every check fires in the module's order.
    #[test]
    fn seal_then_open_and_each_refusal() {
        let b = sealed(b"abcd", b"xy");
        let blob = &b[..26];
        assert_eq!(&blob[0..4], b"TEST");
        assert_eq!(&blob[4..6], &[7, 0]);
        assert_eq!(&blob[6..8], &[0, 0]);
        assert_eq!(&blob[8..12], &[4, 0, 0, 0]);
        assert_eq!(&blob[12..16], &[2, 0, 0, 0]);
        let want = crc32(crc32(0, &blob[..16]), b"abcd");
        assert_eq!(&blob[16..20], &want.to_le_bytes());
        let opened = open(blob).unwrap();
        assert_eq!(opened.lengths, [4, 2]);
        assert_eq!(opened.crc, want);
        assert_eq!(TWO.crc(blob), want);
        // The second area is outside the checksum: a change there still opens.
        let mut other = b;
        other[25] ^= 1;
        assert!(open(&other[..26]).is_ok());

        assert_eq!(open(&blob[..19]), Err(EnvelopeError::Truncated { needed: 20, got: 19 }));
        let mut bad = b;
        bad[0] = b'X';
        assert_eq!(open(&bad[..26]), Err(EnvelopeError::BadMagic));
        let mut bad = b;
        bad[4] = 8;
        assert_eq!(open(&bad[..26]), Err(EnvelopeError::UnsupportedVersion(8)));
        assert_eq!(open(&blob[..25]), Err(EnvelopeError::Truncated { needed: 26, got: 25 }));
        assert_eq!(open(&b[..27]), Err(EnvelopeError::TrailingBytes));
        let mut bad = b;
        bad[21] ^= 0x40;
        let computed = crc32(crc32(0, &bad[..16]), &bad[20..24]);
        assert_eq!(open(&bad[..26]), Err(EnvelopeError::Checksum { stored: want, computed }));
        // The header's other bytes and its length fields are under the checksum too.
        let mut bad = b;
        bad[6] = 1;
        assert!(matches!(open(&bad[..26]), Err(EnvelopeError::Checksum { .. })));
        let mut bad = b;
        bad[12] = 1;
        assert!(matches!(open(&bad[..25]), Err(EnvelopeError::Checksum { .. })));
    }
}
