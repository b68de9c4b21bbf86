//! Little-endian fields and the CRC-32 that both blob formats (the model's and the cooperation model's) are built
//! from.

/// The CRC's nibble table: 64 bytes of flash instead of 1 KiB, fast enough for a load-time check.
// Indexing in a const initialiser is checked at compile time.
#[allow(clippy::indexing_slicing)]
const CRC_NIBBLES: [u32; 16] = {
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

/// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320), continued from `crc` (start with 0). Out of line: the
/// loader calls it for the header, the weights and every section, and one copy of its loop is enough.
#[inline(never)]
pub fn crc32(crc: u32, bytes: &[u8]) -> u32 {
    let mut c = !crc;
    // Four bytes at a time: the reflected register takes a little-endian word as it takes its four bytes in order
    // (one load and one XOR instead of four), then eight nibble steps.
    let mut words = bytes.chunks_exact(4);
    for w in &mut words {
        if let &[a, b, d, e] = w {
            c = crc_nibbles::<8>(c ^ u32::from_le_bytes([a, b, d, e]));
        }
    }
    for &b in words.remainder() {
        c = crc_nibbles::<2>(c ^ u32::from(b));
    }
    !c
}

/// `STEPS` steps of the nibble-table CRC on the register `c`. Out of line: one copy of the word's eight steps
/// (the loop around the call is what the compiler repeats when it unrolls).
#[inline(never)]
fn crc_nibbles<const STEPS: usize>(mut c: u32) -> u32 {
    for _ in 0..STEPS {
        c = (c >> 4) ^ CRC_NIBBLES.get((c & 0xF) as usize).copied().unwrap_or(0);
    }
    c
}

/// Copies `bytes` into `out` at `at`: the writers' counterpart of the field readers (nothing when out of range: the
/// writers compute their lengths before they write).
pub(crate) fn put(out: &mut [u8], at: usize, bytes: &[u8]) {
    if let Some(dst) = out.get_mut(at..at + bytes.len()) {
        dst.copy_from_slice(bytes);
    }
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
