//! The model blob, version 2: round trip, the documented layout, every loader error, the sections, loading in place,
//! and every truncation and bit flip of a valid blob rejected.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure

mod common;

use common::{Gen, anticipation_dims, intention_dims};
use predictor_core::format::{Blob, HEADER_LEN, SectionFault, SectionKind, feature_hash};
use predictor_core::host::{
    SectionRef, blob_len, crc32, encode, features_body_len, header_crc, labels_body_len, section_len,
    write_features_body, write_features_hash_body, write_labels_body,
};
use predictor_core::{ContextMode, Dims, Field, LoadError, Model, fixed, load, load_in_place, read_header};

fn blob_with(d: Dims, params: &[f32], sections: &[SectionRef<'_>]) -> Vec<u8> {
    let model = Model::new(d, params).unwrap();
    let mut out = vec![0u8; blob_len(&d, sections)];
    let n = encode(&model, sections, &mut out).unwrap();
    assert_eq!(n, out.len());
    out
}

fn blob_of(d: Dims, params: &[f32]) -> Vec<u8> {
    blob_with(d, params, &[])
}

/// Rewrites the header's checksum after a deliberate header edit, so the check under test is the one reached.
fn reseal(b: &mut [u8]) {
    let crc = header_crc(b);
    b[28..32].copy_from_slice(&crc.to_le_bytes());
}

/// Rewrites the checksum of the section record at `at` after a deliberate edit of its body.
fn reseal_section(b: &mut [u8], at: usize) {
    let len = u32::from_le_bytes(b[at + 4..at + 8].try_into().unwrap()) as usize;
    let crc = crc32(crc32(0, &b[at..at + 8]), &b[at + 12..at + 12 + len]);
    b[at + 8..at + 12].copy_from_slice(&crc.to_le_bytes());
}

fn small() -> (Dims, Vec<f32>) {
    let d = anticipation_dims(3, 4, 3, 4, true, ContextMode::Window(3));
    let mut g = Gen(7);
    let p = g.vec(d.param_count(), 1.0);
    (d, p)
}

fn labels_body(names: &[&str]) -> Vec<u8> {
    let mut b = vec![0u8; labels_body_len(names)];
    assert_eq!(write_labels_body(names, &mut b).unwrap(), b.len());
    b
}

fn features_body(names: &[&str], with_names: bool) -> Vec<u8> {
    let mut b = vec![0u8; features_body_len(names, with_names)];
    assert_eq!(write_features_body(names, with_names, &mut b).unwrap(), b.len());
    b
}

/// The small model's blob with every known section and a user section, and the offset of each record.
fn full_blob() -> (Dims, Vec<f32>, Vec<u8>) {
    let (d, p) = small();
    let labels = labels_body(&["reach", "move", "pour", "END"]);
    let features = features_body(&["x", "y", "gaze_x"], true);
    let t = 1.25f32.to_le_bytes();
    let sections = [
        SectionRef::new(SectionKind::Labels, &labels),
        SectionRef::new(SectionKind::Features, &features),
        SectionRef::new(SectionKind::Recipe, br#"{"source":"csv"}"#),
        SectionRef::new(SectionKind::Training, br#"{"seed":0}"#),
        SectionRef::new(SectionKind::Temperature, &t),
        SectionRef { kind: 0x8001, body: b"vendor data" },
    ];
    let b = blob_with(d, &p, &sections);
    (d, p, b)
}

#[test]
fn round_trip_is_exact_and_header_is_as_documented() {
    for d in [anticipation_dims(3, 4, 3, 4, true, ContextMode::Window(3)), intention_dims(5, 6, 4, 6)] {
        let mut g = Gen(1);
        let p = g.vec(d.param_count(), 3.0);
        let b = blob_of(d, &p);
        assert_eq!(&b[0..4], b"ANTM");
        assert_eq!(u16::from_le_bytes([b[4], b[5]]), 2);
        assert_eq!(u16::from_le_bytes([b[8], b[9]]), d.features);
        assert_eq!(u32::from_le_bytes(b[20..24].try_into().unwrap()) as usize, 4 * d.param_count());
        assert_eq!(u32::from_le_bytes(b[24..28].try_into().unwrap()), 0);
        assert_eq!(b.len(), HEADER_LEN + 4 * d.param_count());
        // The weights follow the header, each as 4 little-endian bytes, in the flat layout: nothing else.
        for (i, w) in p.iter().enumerate() {
            assert_eq!(b[HEADER_LEN + 4 * i..HEADER_LEN + 4 * i + 4], w.to_le_bytes(), "weight {i}");
        }
        // The checksum is CRC-32 of bytes 0..28 and the weights.
        let crc = crc32(crc32(0, &b[..28]), &b[HEADER_LEN..]);
        assert_eq!(b[28..32], crc.to_le_bytes());
        let mut buf = vec![0.0f32; d.param_count() + 3];
        let m = load(&b, &mut buf).unwrap();
        assert_eq!(*m.dims(), d);
        assert_eq!(
            m.params().iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            p.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(read_header(&b).unwrap().dims, d);
        // Every weight block starts on a 4-byte boundary from the blob's start.
        let l = d.layout();
        for (start, _) in [l.embed_w, l.embed_b, l.enc_w_ih, l.enc_w_hh, l.enc_b, l.dec_w_ih, l.proj_w, l.proj_b] {
            assert_eq!((HEADER_LEN + 4 * start) % 4, 0);
        }
    }
}

/// A `Vec<u8>`'s buffer is aligned for its element only; this gives a blob copy at a chosen address modulo 4.
fn at_offset(blob: &[u8], misalign: usize) -> (Vec<u32>, usize) {
    let mut words = vec![0u32; blob.len() / 4 + 2];
    let bytes: &mut [u8] = bytemuck::cast_slice_mut(&mut words);
    bytes[misalign..misalign + blob.len()].copy_from_slice(blob);
    (words, misalign)
}

#[test]
fn f32_weights_load_in_place_as_a_slice_of_the_blob() {
    let (_, p, b) = full_blob();
    let (words, _) = at_offset(&b, 0);
    let bytes: &[u8] = &bytemuck::cast_slice(&words)[..b.len()];
    let m = load_in_place(bytes).unwrap();
    // The weights are the blob's own bytes, at the documented offset: no copy.
    let start = bytes.as_ptr() as usize;
    let w = m.params().as_ptr() as usize;
    assert_eq!(w, start + HEADER_LEN);
    assert!(w + 4 * m.params().len() <= start + bytes.len());
    assert_eq!(
        m.params().iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
        p.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
    );
    // The blocks the model borrows lie in the blob too.
    let enc = m.encoder().w_hh.as_ptr() as usize;
    assert!(enc > start && enc < start + bytes.len());
    // At every other address modulo 4, in place is refused and the copying loader gives the same bits.
    for misalign in 1..4 {
        let (words, off) = at_offset(&b, misalign);
        let bytes: &[u8] = &bytemuck::cast_slice(&words)[off..off + b.len()];
        assert_eq!(load_in_place(bytes).err(), Some(LoadError::Misaligned));
        let mut buf = vec![0.0f32; p.len()];
        let copied = load(bytes, &mut buf).unwrap();
        assert_eq!(
            copied.params().iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            p.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
    }
    // In place, a fixed-point blob is the fixed loader's.
    assert!(matches!(load_in_place(&b[..10]), Err(LoadError::Truncated { .. })));
}

#[test]
fn sections_round_trip_and_unknown_kinds_are_skipped() {
    let (d, _, b) = full_blob();
    let blob = Blob::parse(&b).unwrap();
    let h = *blob.header();
    assert_eq!(h.dims, d);
    assert_eq!(h.weights_len, 4 * d.param_count());
    assert_eq!(b.len(), HEADER_LEN + h.weights_len + h.sections_len);
    assert_eq!(u32::from_le_bytes(b[24..28].try_into().unwrap()) as usize, h.sections_len);
    assert_eq!(blob.labels().unwrap().collect::<Vec<_>>(), ["reach", "move", "pour", "END"]);
    assert_eq!(blob.labels().unwrap().len(), 4);
    assert_eq!(blob.labels().unwrap().id_of("pour"), Some(2));
    assert_eq!(blob.labels().unwrap().get(3), Some("END"));
    let f = blob.features().unwrap();
    assert_eq!(f.count, 3);
    assert_eq!(f.hash, feature_hash(["x", "y", "gaze_x"]));
    assert_eq!(f.names.unwrap().collect::<Vec<_>>(), ["x", "y", "gaze_x"]);
    assert_eq!(blob.recipe(), Some(r#"{"source":"csv"}"#));
    assert_eq!(blob.training(), Some(r#"{"seed":0}"#));
    assert_eq!(blob.temperature(), Some(1.25));
    // Each record starts at a multiple of 4 from the blob's start, in the order written, the user's one included.
    let kinds: Vec<(u16, usize, usize)> = blob.sections().map(|s| (s.kind, s.offset, s.body.len())).collect();
    assert_eq!(kinds.iter().map(|k| k.0).collect::<Vec<_>>(), [1, 2, 3, 4, 5, 0x8001]);
    let mut at = HEADER_LEN + h.weights_len;
    for &(_, offset, len) in &kinds {
        assert_eq!(offset, at);
        assert_eq!(offset % 4, 0);
        at += section_len(len);
    }
    assert_eq!(at, b.len());
    // A record of a kind this core does not know (reserved for later versions) is skipped.
    let (d, p) = small();
    let b2 = blob_with(d, &p, &[SectionRef { kind: 77, body: &[1, 2, 3] }]);
    let blob2 = Blob::parse(&b2).unwrap();
    assert!(blob2.labels().is_none() && blob2.features().is_none() && blob2.recipe().is_none());
    assert_eq!(blob2.sections().count(), 1);
    // Features without names: the count and hash only.
    let fb = features_body(&["x", "y", "gaze_x"], false);
    assert_eq!(fb.len(), 12);
    // Known only by the hash (a host that never had the names writes it so): the same bytes.
    let mut hashed = [0u8; 12];
    assert_eq!(write_features_hash_body(3, feature_hash(["x", "y", "gaze_x"]), &mut hashed), Ok(12));
    assert_eq!(hashed[..], fb[..]);
    assert!(write_features_hash_body(3, 0, &mut [0u8; 11]).is_err());
    let b3 = blob_with(d, &p, &[SectionRef::new(SectionKind::Features, &fb)]);
    let f3 = Blob::parse(&b3).unwrap().features().unwrap();
    assert!(f3.names.is_none());
    assert_eq!(f3.hash, feature_hash(["x", "y", "gaze_x"]));
    // Sections change nothing of the model.
    let mut buf = vec![0.0f32; d.param_count()];
    let m = load(&b, &mut buf).unwrap();
    assert_eq!(m.params(), &p[..]);
}

#[test]
fn feature_hash_is_fnv1a_of_the_names_each_ended_by_zero() {
    // FNV-1a 64 of the empty input is its offset basis; of "a\0", by hand: ((basis ^ 0x61) * P ^ 0) * P.
    assert_eq!(feature_hash([]), 0xcbf2_9ce4_8422_2325);
    let p = 0x0000_0100_0000_01b3u64;
    let a = ((0xcbf2_9ce4_8422_2325u64 ^ 0x61).wrapping_mul(p)).wrapping_mul(p);
    assert_eq!(feature_hash(["a"]), a);
    // Order and boundaries matter.
    assert_ne!(feature_hash(["ab", "c"]), feature_hash(["a", "bc"]));
    assert_ne!(feature_hash(["x", "y"]), feature_hash(["y", "x"]));
}

#[test]
fn malformed_sections_are_refused_with_their_kind_and_offset() {
    let (d, p) = small();
    let base = HEADER_LEN + 4 * d.param_count();
    let one = |kind: u16, body: &[u8]| blob_with(d, &p, &[SectionRef { kind, body }]);
    // The reader of the sections refuses each blob below. The loaders, which check every record's frame, checksum
    // and padding and the temperature's value, refuse it with the same error, except when only another kind's body
    // breaks its rule: they do not read those bodies, and load the same weights.
    let err = |b: &[u8]| {
        let parsed = Blob::parse(b).err();
        let mut buf = vec![0.0f32; d.param_count()];
        let loaded = load(b, &mut buf).map(|m| m.params().to_vec());
        match parsed {
            Some(LoadError::Section { kind, fault: SectionFault::Body | SectionFault::Count { .. }, .. })
                if kind != SectionKind::Temperature.code() =>
            {
                assert_eq!(loaded.ok().as_deref(), Some(&p[..]), "the loader")
            }
            _ => assert_eq!(loaded.err(), parsed, "the loader"),
        }
        parsed
    };
    let fault = |kind: u16, fault| Some(LoadError::Section { kind, offset: base, fault });

    // Labels: another count than V, an empty name, a repeated name, bytes after the names, bad UTF-8.
    assert_eq!(err(&one(1, &labels_body(&["a", "b", "c"]))), fault(1, SectionFault::Count { expected: 4, got: 3 }));
    let mut empty = labels_body(&["a", "b", "c", "d"]);
    empty[2] = 0; // first name's length 0 ...
    empty.remove(4); // ... and its byte gone
    assert_eq!(err(&one(1, &empty)), fault(1, SectionFault::Body));
    assert_eq!(err(&one(1, &labels_body(&["a", "b", "a", "END"]))), fault(1, SectionFault::Body));
    let mut extra = labels_body(&["a", "b", "c", "d"]);
    extra.push(0);
    assert_eq!(err(&one(1, &extra)), fault(1, SectionFault::Body));
    let mut utf = labels_body(&["a", "b", "c", "d"]);
    utf[4] = 0xFF;
    assert_eq!(err(&one(1, &utf)), fault(1, SectionFault::Body));
    assert_eq!(err(&one(1, &[4])), fault(1, SectionFault::Body));
    // Features: another count than F, a hash that does not match the names, unknown flags, names missing.
    assert_eq!(err(&one(2, &features_body(&["x", "y"], true))), fault(2, SectionFault::Count { expected: 3, got: 2 }));
    let mut hash = features_body(&["x", "y", "z"], true);
    hash[5] ^= 1;
    assert_eq!(err(&one(2, &hash)), fault(2, SectionFault::Body));
    let mut flags = features_body(&["x", "y", "z"], false);
    flags[2] = 2;
    assert_eq!(err(&one(2, &flags)), fault(2, SectionFault::Body));
    let mut cut = features_body(&["x", "y", "z"], true);
    cut.truncate(cut.len() - 3);
    assert_eq!(err(&one(2, &cut)), fault(2, SectionFault::Body));
    assert_eq!(err(&one(2, &[3, 0, 0])), fault(2, SectionFault::Body));
    // Text sections must be UTF-8; the temperature finite and positive, 4 bytes.
    assert_eq!(err(&one(3, &[0xC3])), fault(3, SectionFault::Body));
    assert_eq!(err(&one(4, &[0xFF, 0xFE])), fault(4, SectionFault::Body));
    for t in [0.0f32, -1.0, f32::NAN, f32::INFINITY] {
        assert_eq!(err(&one(5, &t.to_le_bytes())), fault(5, SectionFault::Body), "temperature {t}");
    }
    assert_eq!(err(&one(5, &[0, 0, 128])), fault(5, SectionFault::Body));
    // Kind 0, a known kind twice.
    assert_eq!(err(&one(0, b"x")), fault(0, SectionFault::ZeroKind));
    let twice = blob_with(d, &p, &[SectionRef { kind: 3, body: b"a" }, SectionRef { kind: 3, body: b"b" }]);
    assert_eq!(err(&twice), Some(LoadError::Section { kind: 3, offset: base + 16, fault: SectionFault::Duplicate }));
    // The record's own checksum, reserved field and padding.
    let mut b = one(0x9000, b"abcde");
    b[base + 12] ^= 1;
    assert_eq!(err(&b), fault(0x9000, SectionFault::Checksum));
    let mut b = one(0x9000, b"abcde");
    b[base + 2] = 1;
    reseal_section(&mut b, base);
    assert_eq!(err(&b), fault(0x9000, SectionFault::Padding));
    let mut b = one(0x9000, b"abcde");
    b[base + 12 + 6] = 1; // a padding byte after the 5-byte body
    assert_eq!(err(&b), fault(0x9000, SectionFault::Padding));
    // A body length that runs past the area (the record's checksum cannot even be computed).
    let mut b = one(0x9000, b"abcde");
    b[base + 4] = 9;
    assert_eq!(err(&b), fault(0x9000, SectionFault::Truncated));
    // A section area that ends inside a record frame: the header's section length shortened and resealed.
    let mut b = one(0x9000, b"abcde");
    let short = (section_len(5) - 4) as u32;
    b[24..28].copy_from_slice(&short.to_le_bytes());
    b.truncate(b.len() - 4);
    reseal(&mut b);
    assert_eq!(err(&b), fault(0x9000, SectionFault::Truncated));
}

#[test]
fn every_padding_byte_is_checked_and_no_body_byte_is_taken_for_one() {
    let (d, p) = small();
    let base = HEADER_LEN + 4 * d.param_count();
    let err = |b: &[u8]| Blob::parse(b).err();
    for len in 0..=9usize {
        // Body bytes all 0xFF: a record ending on a word boundary has no padding to refuse.
        let body = vec![0xFFu8; len];
        let good = blob_with(d, &p, &[SectionRef { kind: 0x8000, body: &body }]);
        assert_eq!(err(&good), None, "a {len}-byte body");
        for pad in base + 12 + len..base + section_len(len) {
            for bit in 0..8 {
                let mut b = good.clone();
                b[pad] ^= 1 << bit;
                reseal_section(&mut b, base);
                let want = LoadError::Section { kind: 0x8000, offset: base, fault: SectionFault::Padding };
                assert_eq!(err(&b), Some(want), "padding byte {} of a {len}-byte body", pad - base - 12 - len);
            }
        }
    }
}

#[test]
fn text_sections_and_names_accept_exactly_the_utf8_of_from_utf8() {
    // The loader checks UTF-8 with its own loop: it must agree with `core::str::from_utf8` on every 1- and 2-byte
    // string, on every 3- and 4-byte one whose later bytes are at the edges of the continuation ranges, after
    // another character, and inside a label name.
    let d = anticipation_dims(1, 1, 1, 2, true, ContextMode::Streaming);
    let p = vec![0.5f32; d.param_count()];
    let base = HEADER_LEN + 4 * d.param_count();
    // One blob per kind and body length, its body rewritten and its record resealed for each string.
    let mut blobs = std::collections::HashMap::new();
    let mut accepted = |kind: u16, body: &[u8]| {
        let b = blobs
            .entry((kind, body.len()))
            .or_insert_with(|| blob_with(d, &p, &[SectionRef { kind, body: &vec![b'a'; body.len()] }]));
        b[base + 12..base + 12 + body.len()].copy_from_slice(body);
        reseal_section(b, base);
        Blob::parse(b).is_ok()
    };
    let edges = [0x00u8, 0x7F, 0x80, 0x8F, 0x90, 0x9F, 0xA0, 0xBF, 0xC0, 0xFF];
    let mut strings: Vec<Vec<u8>> = (0..=255u8).map(|a| vec![a]).collect();
    for a in 0..=255u8 {
        strings.extend((0..=255u8).map(|b| vec![a, b]));
    }
    for a in (0xE0..=0xF8u8).chain([0xFF]) {
        for b in 0..=255u8 {
            strings.extend(edges.iter().map(|&c| vec![a, b, c]));
            if a >= 0xF0 {
                strings.extend([[0x80, 0x80], [0xBF, 0xBF], [0x7F, 0x80], [0x80, 0xC0]].map(|[c, e]| vec![a, b, c, e]));
            }
        }
    }
    for s in &strings {
        let utf8 = core::str::from_utf8(s).is_ok();
        assert_eq!(accepted(SectionKind::Recipe.code(), s), utf8, "recipe {s:02x?}");
        if s.len() <= 2 {
            let mut text = "\u{e9}".as_bytes().to_vec();
            text.extend_from_slice(s);
            assert_eq!(accepted(SectionKind::Training.code(), &text), utf8, "training {text:02x?}");
        }
    }
    for s in strings.iter().filter(|s| s.len() == 2 && s[0] >= 0x80) {
        let mut body = 2u16.to_le_bytes().to_vec();
        for name in [&s[..], b"END"] {
            body.extend_from_slice(&(name.len() as u16).to_le_bytes());
            body.extend_from_slice(name);
        }
        let want = core::str::from_utf8(s).is_ok();
        assert_eq!(accepted(SectionKind::Labels.code(), &body), want, "label {s:02x?}");
    }
}

#[test]
fn every_load_error_is_reachable() {
    let (d, p) = small();
    let good = blob_of(d, &p);
    let mut buf = vec![0.0f32; d.param_count()];

    assert_eq!(load(&good[..10], &mut buf).err(), Some(LoadError::Truncated { needed: HEADER_LEN, got: 10 }));
    assert_eq!(
        load(&good[..good.len() - 1], &mut buf).err(),
        Some(LoadError::Truncated { needed: good.len(), got: good.len() - 1 })
    );
    let mut b = good.clone();
    b[0] = b'X';
    assert_eq!(load(&b, &mut buf).err(), Some(LoadError::BadMagic));
    let mut b = good.clone();
    b[4] = 9;
    assert_eq!(load(&b, &mut buf).err(), Some(LoadError::UnsupportedVersion(9)));
    // A version-1 blob is refused by its version before anything else is read.
    let mut b = good.clone();
    b[4] = 1;
    assert_eq!(load(&b, &mut buf).err(), Some(LoadError::UnsupportedVersion(1)));
    let mut b = good.clone();
    b[40] ^= 1;
    assert!(matches!(load(&b, &mut buf).err(), Some(LoadError::Checksum { .. })));
    for (at, field) in [(6, Field::ScalarKind), (7, Field::ModelKind), (16, Field::Activation), (17, Field::Flags)] {
        let mut b = good.clone();
        b[at] = 0x40;
        reseal(&mut b);
        assert_eq!(load(&b, &mut buf).err(), Some(LoadError::UnknownValue { field, value: 0x40 }), "{field:?}");
    }
    let mut b = good.clone();
    b[12] = 0;
    b[13] = 0;
    reseal(&mut b);
    assert_eq!(load(&b, &mut buf).err(), Some(LoadError::ZeroDimension(Field::Hidden)));
    let mut b = good.clone();
    b[12] = 200;
    reseal(&mut b);
    assert_eq!(
        load(&b, &mut buf).err(),
        Some(LoadError::DimensionTooLarge { field: Field::Hidden, value: 200, capacity: 32 })
    );
    // END in a one-action vocabulary.
    let mut b = good.clone();
    b[14] = 1;
    reseal(&mut b);
    assert_eq!(load(&b, &mut buf).err(), Some(LoadError::InconsistentDimensions(Field::Vocab)));
    // A larger hidden size than the weights hold: their length disagrees.
    let mut b = good.clone();
    b[12] = 4;
    reseal(&mut b);
    let needed4 = {
        let mut d4 = d;
        d4.hidden = 4;
        d4.param_count()
    };
    let mut big = vec![0.0f32; needed4];
    assert_eq!(
        load(&b, &mut big).err(),
        Some(LoadError::PayloadLength { expected: 4 * needed4, got: 4 * d.param_count() })
    );
    // Caller's buffer too small.
    let mut tiny = vec![0.0f32; 3];
    assert_eq!(load(&good, &mut tiny).err(), Some(LoadError::BufferTooSmall { needed: d.param_count(), got: 3 }));
    // Non-finite weight: NaN bits in the weights, in place and copied.
    let mut b = good.clone();
    b[HEADER_LEN + 4 * 5..HEADER_LEN + 4 * 6].copy_from_slice(&f32::NAN.to_le_bytes());
    reseal(&mut b);
    assert_eq!(load(&b, &mut buf).err(), Some(LoadError::NonFinite { index: 5 }));
    let (words, _) = at_offset(&b, 0);
    assert_eq!(load_in_place(&bytemuck::cast_slice(&words)[..b.len()]).err(), Some(LoadError::NonFinite { index: 5 }));
    // Trailing bytes beyond the announced lengths.
    let mut b = good.clone();
    b.push(0);
    assert_eq!(load(&b, &mut buf).err(), Some(LoadError::TrailingBytes));
    // A weight area of another length (the header's weights length grown by 4, checksum redone).
    let mut b = good.clone();
    b.extend_from_slice(&[0; 4]);
    let len = (4 * d.param_count() + 4) as u32;
    b[20..24].copy_from_slice(&len.to_le_bytes());
    reseal(&mut b);
    assert_eq!(
        load(&b, &mut buf).err(),
        Some(LoadError::PayloadLength { expected: 4 * d.param_count(), got: 4 * d.param_count() + 4 })
    );
    // The float loader refuses a fixed-point blob and the fixed loader a float one.
    let mut b = good.clone();
    b[6] = 1;
    reseal(&mut b);
    assert_eq!(load(&b, &mut buf).err(), Some(LoadError::ScalarKindMismatch { found: predictor_core::ScalarKind::I8 }));
    assert_eq!(
        fixed::load(&good).err(),
        Some(LoadError::ScalarKindMismatch { found: predictor_core::ScalarKind::F32 })
    );
    // Model::new rejects a wrong weight count directly.
    assert_eq!(Model::new(d, &p[1..]).err(), Some(LoadError::ParamCount { expected: p.len(), got: p.len() - 1 }));
}

#[test]
fn every_truncation_and_single_bit_flip_is_rejected() {
    let (d, _, good) = full_blob();
    let sections_at = HEADER_LEN + 4 * d.param_count();
    let mut buf = vec![0.0f32; 4096];
    assert!(load(&good, &mut buf).is_ok());
    for n in 0..good.len() {
        assert!(load(&good[..n], &mut buf).is_err(), "truncation to {n} accepted");
        assert!(Blob::parse(&good[..n]).is_err(), "truncation to {n} parsed");
    }
    for byte in 0..good.len() {
        for bit in 0..8 {
            let mut b = good.clone();
            b[byte] ^= 1 << bit;
            // The reader of the sections and the loaders refuse every flip (the loaders check every section
            // record's frame and checksum to read the temperature): a damaged section is a section fault.
            let parsed = Blob::parse(&b).err();
            assert!(parsed.is_some(), "flip of byte {byte} bit {bit} parsed");
            let (words, _) = at_offset(&b, 0);
            let aligned = &bytemuck::cast_slice::<u32, u8>(&words)[..b.len()];
            for (how, loaded) in [("copy", load(&b, &mut buf).err()), ("in place", load_in_place(aligned).err())] {
                let e = loaded.unwrap_or_else(|| panic!("flip of byte {byte} bit {bit}: loaded ({how})"));
                if byte >= sections_at {
                    assert_eq!(Some(e), parsed, "flip of byte {byte} bit {bit} ({how})");
                }
            }
        }
    }
}
