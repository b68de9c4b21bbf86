//! The model blob: round trip, every loader error, and every truncation and bit flip of a valid blob rejected.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure

mod common;

use common::{Gen, anticipation_dims, intention_dims};
use predictor_core::format::{HEADER_LEN, crc32};
use predictor_core::{ContextMode, Dims, Field, LoadError, Model, blob_len, encode, load, read_header};

fn blob_of(d: Dims, params: &[f32]) -> Vec<u8> {
    let model = Model::new(d, params).unwrap();
    let mut out = vec![0u8; blob_len(&d)];
    let n = encode(&model, &mut out).unwrap();
    assert_eq!(n, out.len());
    out
}

/// Rewrites the checksum after a deliberate header edit, so the check under test is the one reached.
fn reseal(b: &mut [u8]) {
    let crc = crc32(crc32(0, &b[..24]), &b[HEADER_LEN..]);
    b[24..28].copy_from_slice(&crc.to_le_bytes());
}

fn small() -> (Dims, Vec<f32>) {
    let d = anticipation_dims(3, 4, 3, 4, true, ContextMode::Window(3));
    let mut g = Gen(7);
    let p = g.vec(d.param_count(), 1.0);
    (d, p)
}

#[test]
fn round_trip_is_exact_and_header_is_as_documented() {
    for d in [anticipation_dims(3, 4, 3, 4, true, ContextMode::Window(3)), intention_dims(5, 6, 4, 6)] {
        let mut g = Gen(1);
        let p = g.vec(d.param_count(), 3.0);
        let b = blob_of(d, &p);
        assert_eq!(&b[0..4], b"ANTM");
        assert_eq!(u16::from_le_bytes([b[4], b[5]]), 1);
        assert_eq!(u16::from_le_bytes([b[8], b[9]]), d.features);
        assert_eq!(u32::from_le_bytes(b[20..24].try_into().unwrap()) as usize, b.len() - HEADER_LEN);
        let mut buf = vec![0.0f32; d.param_count() + 3];
        let m = load(&b, &mut buf).unwrap();
        assert_eq!(*m.dims(), d);
        assert_eq!(
            m.params().iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            p.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(read_header(&b).unwrap().dims, d);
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
    // A larger hidden size than the payload holds: the count disagrees.
    let mut b = good.clone();
    b[12] = 4;
    reseal(&mut b);
    let needed4 = {
        let mut d4 = d;
        d4.hidden = 4;
        d4.param_count()
    };
    let mut big = vec![0.0f32; needed4];
    assert_eq!(load(&b, &mut big).err(), Some(LoadError::ParamCount { expected: needed4, got: d.param_count() }));
    // Caller's buffer too small.
    let mut tiny = vec![0.0f32; 3];
    assert_eq!(load(&good, &mut tiny).err(), Some(LoadError::BufferTooSmall { needed: d.param_count(), got: 3 }));
    // Non-finite weight: write NaN bits into the payload (after the 2-byte varint count).
    let mut b = good.clone();
    b[HEADER_LEN + 2 + 4 * 5..HEADER_LEN + 2 + 4 * 6].copy_from_slice(&f32::NAN.to_le_bytes());
    reseal(&mut b);
    assert_eq!(load(&b, &mut buf).err(), Some(LoadError::NonFinite { index: 5 }));
    // Payload that is not a sequence: a varint that never ends.
    let mut b = good.clone();
    for x in &mut b[HEADER_LEN..] {
        *x = 0xFF;
    }
    reseal(&mut b);
    assert_eq!(load(&b, &mut buf).err(), Some(LoadError::Payload));
    // Trailing bytes beyond the announced payload.
    let mut b = good.clone();
    b.push(0);
    assert_eq!(load(&b, &mut buf).err(), Some(LoadError::TrailingBytes));
    // Trailing bytes inside the announced payload (payload length grown by one, checksum redone).
    let mut b = good.clone();
    b.push(0);
    let len = (b.len() - HEADER_LEN) as u32;
    b[20..24].copy_from_slice(&len.to_le_bytes());
    reseal(&mut b);
    assert_eq!(load(&b, &mut buf).err(), Some(LoadError::TrailingBytes));
    // Model::new rejects a wrong weight count directly.
    assert_eq!(Model::new(d, &p[1..]).err(), Some(LoadError::ParamCount { expected: p.len(), got: p.len() - 1 }));
}

#[test]
fn every_truncation_and_single_bit_flip_is_rejected() {
    let (d, p) = small();
    let good = blob_of(d, &p);
    let mut buf = vec![0.0f32; 4096];
    for n in 0..good.len() {
        assert!(load(&good[..n], &mut buf).is_err(), "truncation to {n} accepted");
    }
    for byte in 0..good.len() {
        for bit in 0..8 {
            let mut b = good.clone();
            b[byte] ^= 1 << bit;
            assert!(load(&b, &mut buf).is_err(), "flip of byte {byte} bit {bit} accepted");
        }
    }
}
