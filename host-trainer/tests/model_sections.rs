//! The blob's sections end to end: `anticipate upgrade` turns hand-built version-1 blobs (f32 and fixed point) into
//! version-2 blobs with the same weights bit for bit and the given labels, and refuses bad input in one line;
//! `inspect` shows every section; `quantize` keeps the float model's sections and refuses to overwrite its input.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure

use host_trainer::export::OwnedModel;
use host_trainer::meta::{FeatureMeta, ModelMeta, Recipe};
use host_trainer::quant::quantize_with_frames;
use predictor_core::fixed::WeightKind;
use predictor_core::format::{Blob, SectionKind, feature_hash};
use predictor_core::host::crc32;
use predictor_core::{Activation, ContextMode, DecoderStart, Dims, ModelKind};
use serde_json::Value;
use std::path::Path;

mod common;
use common::{assert_clean_error, assert_usage_error, p, run, scratch, stderr};

/// This suite's part of the scratch folders' names.
const SUITE: &str = "sections";

fn names(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

/// An anticipation model with END: F = 3, E = 4, H = 2, V = 4.
fn dims() -> Dims {
    Dims {
        kind: ModelKind::Anticipation,
        features: 3,
        embed: 4,
        hidden: 2,
        vocab: 4,
        activation: Activation::Tanh,
        has_end: true,
        decoder_start: DecoderStart::StartToken,
        context: ContextMode::Window(3),
    }
}

/// Weights whose bits a float round trip could change: -0.0, a subnormal, values that are not short decimals.
fn model(dims: Dims) -> OwnedModel {
    let params = (0..dims.param_count())
        .map(|i| match i % 7 {
            0 => -0.0,
            1 => 1.0e-40,
            _ => ((i * 7919 % 1013) as f32 - 506.0) / 337.0,
        })
        .collect();
    OwnedModel { dims, params, meta: ModelMeta::default() }
}

/// A version-1 blob as the version-1 core wrote it: the 28-byte header (magic, version 1, the fields of offsets
/// 6..20 of the version-2 header, the payload length, the CRC-32 of bytes 0..24 and the payload), then `payload`.
fn v1_blob(v2: &[u8], payload: &[u8]) -> Vec<u8> {
    let mut b = Vec::new();
    b.extend_from_slice(b"ANTM");
    b.extend_from_slice(&1u16.to_le_bytes());
    b.extend_from_slice(&v2[6..20]);
    b.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    b.extend_from_slice(&[0; 4]);
    b.extend_from_slice(payload);
    reseal_v1(&mut b);
    b
}

fn reseal_v1(b: &mut [u8]) {
    let crc = crc32(crc32(0, &b[..24]), &b[28..]);
    b[24..28].copy_from_slice(&crc.to_le_bytes());
}

/// The postcard sequence of f32: a varint count, then each weight as 4 little-endian bytes.
fn postcard_f32(params: &[f32]) -> Vec<u8> {
    let mut out = Vec::new();
    let mut n = params.len();
    while n >= 0x80 {
        out.push((n as u8 & 0x7F) | 0x80);
        n >>= 7;
    }
    out.push(n as u8);
    for w in params {
        out.extend_from_slice(&w.to_le_bytes());
    }
    out
}

/// The version-1 blob of an f32 model.
fn v1_f32(m: &OwnedModel) -> Vec<u8> {
    v1_blob(&m.to_blob().unwrap(), &postcard_f32(&m.params))
}

/// The version-1 blob of a fixed-point one: its version-2 header's fields and its weight bytes (the fixed-point
/// layout did not change).
fn v1_fixed(v2: &[u8]) -> Vec<u8> {
    v1_blob(v2, Blob::parse(v2).unwrap().weights())
}

fn bits(p: &[f32]) -> Vec<u32> {
    p.iter().map(|x| x.to_bits()).collect()
}

fn inspect_json(path: &Path) -> Value {
    let o = run(&["inspect", "--model", p(path), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn upgrade_keeps_f32_weights_bit_for_bit_and_adds_the_labels() {
    let d = scratch(SUITE, "f32");
    let m = model(dims());
    let old = d.join("old.model");
    let v1 = v1_f32(&m);
    assert_eq!(v1.len(), 28 + 2 + 4 * m.params.len(), "a 2-byte varint count: {} weights", m.params.len());
    std::fs::write(&old, &v1).unwrap();
    // The core refuses it, naming the command that converts it.
    let o = run(&["inspect", "--model", p(&old)]);
    assert_clean_error(&o, &["old.model", "format version 1", "anticipate upgrade"]);

    // V - 1 names: END appended.
    let new = d.join("new.model");
    let o = run(&["upgrade", p(&old), p(&new), "--labels", "reach,move,pour"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).is_empty(), "no warning with labels: {}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("format v1") && out.contains("format v2") && out.contains("reach, move, pour, END"), "{out}");
    let up = OwnedModel::read(&new).unwrap();
    assert_eq!(up.dims, m.dims);
    assert_eq!(bits(&up.params), bits(&m.params));
    assert_eq!(up.meta.labels, Some(names(&["reach", "move", "pour", "END"])));
    assert_eq!(up.meta.features, None);
    let bytes = std::fs::read(&new).unwrap();
    assert_eq!(u16::from_le_bytes([bytes[4], bytes[5]]), 2);
    // The same weight bytes as the v1 payload after its count.
    assert_eq!(Blob::parse(&bytes).unwrap().weights(), &v1[30..]);
    let v = inspect_json(&new);
    assert_eq!(v["format_version"], 2);
    assert_eq!(v["labels"], serde_json::json!(["reach", "move", "pour", "END"]));

    // All V names is the same blob; feature names too.
    let new2 = d.join("new2.model");
    let o = run(&["upgrade", p(&old), p(&new2), "--labels", "reach,move,pour,END"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read(&new2).unwrap(), bytes);
    let o = run(&["upgrade", p(&old), p(&new2), "--labels", "reach,move,pour", "--features-names", "gx,gy,hand"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let up = OwnedModel::read(&new2).unwrap();
    assert_eq!(up.meta.features, Some(FeatureMeta::named(&names(&["gx", "gy", "hand"]))));
    assert_eq!(bits(&up.params), bits(&m.params));

    // Without --labels: written, with a warning line that evaluate and predict refuse it.
    let bare = d.join("bare.model");
    let o = run(&["upgrade", p(&old), p(&bare)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let warning = stderr(&o);
    assert_eq!(warning.trim_end().lines().count(), 1, "{warning}");
    assert!(warning.starts_with("warning: ") && warning.contains("evaluate and predict refuse"), "{warning}");
    let up = OwnedModel::read(&bare).unwrap();
    assert_eq!(up.meta, ModelMeta::default());
    assert_eq!(bits(&up.params), bits(&m.params));
    // ... and the labels added afterwards, from the version-2 blob.
    let o = run(&["upgrade", p(&bare), p(&new2), "--labels", "reach,move,pour"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read(&new2).unwrap(), bytes);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn upgrade_keeps_fixed_point_weights_byte_for_byte() {
    let d = scratch(SUITE, "fixed");
    let m = model(dims());
    let frames = [[0.5f32, -0.25, 1.0], [1.5, 0.0, -2.0], [0.1, 0.2, 0.3]];
    for (kind, name) in [(WeightKind::I8, "int8"), (WeightKind::I16, "int16")] {
        let q = quantize_with_frames(&m, frames.iter().map(|f| &f[..]), kind).unwrap();
        let old = d.join(format!("{name}.v1.model"));
        std::fs::write(&old, v1_fixed(&q.blob)).unwrap();
        let new = d.join(format!("{name}.model"));
        let o = run(&["upgrade", p(&old), p(&new), "--labels", "a,b,c"]);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let bytes = std::fs::read(&new).unwrap();
        let (want, got) = (Blob::parse(&q.blob).unwrap(), Blob::parse(&bytes).unwrap());
        assert_eq!(got.header().scalar, want.header().scalar, "{name}");
        assert_eq!(got.header().dims, want.header().dims, "{name}");
        assert_eq!(got.weights(), want.weights(), "{name}: the fixed-point payload");
        assert_eq!(got.labels().unwrap().collect::<Vec<_>>(), ["a", "b", "c", "END"], "{name}");
        predictor_core::fixed::load(&bytes).unwrap();
        let v = inspect_json(&new);
        assert_eq!(v["scalar"], name);
        assert_eq!(v["labels"][3], "END");
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn upgrade_refuses_bad_labels_corrupt_blobs_and_its_own_input() {
    let d = scratch(SUITE, "bad");
    let m = model(dims());
    let v1 = v1_f32(&m);
    let old = d.join("old.model");
    std::fs::write(&old, &v1).unwrap();
    let new = d.join("new.model");
    let up = |args: &[&str]| {
        let mut all = vec!["upgrade"];
        all.extend_from_slice(args);
        run(&all)
    };
    // Label counts: V = 4 with END takes 3 or 4 names.
    assert_usage_error(&up(&[p(&old), p(&new), "--labels", "a,b"]), &["--labels", "2 label names", "V = 4", "give 3"]);
    assert_usage_error(&up(&[p(&old), p(&new), "--labels", "a,b,c,d,e"]), &["--labels", "5 label names"]);
    assert_usage_error(&up(&[p(&old), p(&new), "--labels", "a,a,b"]), &["--labels", "`a` appears twice"]);
    assert_usage_error(&up(&[p(&old), p(&new), "--labels", "a,,b"]), &["--labels", "empty"]);
    assert_usage_error(&up(&[p(&old), p(&new), "--labels", "a,END,b"]), &["--labels", "`END` appears twice"]);
    assert_usage_error(
        &up(&[p(&old), p(&new), "--labels", "a,b,c", "--features-names", "x"]),
        &["--features-names", "F = 3"],
    );
    // An intention model has no END: exactly V names.
    let intention = Dims { kind: ModelKind::Intention, has_end: false, ..dims() };
    let it = d.join("intention.model");
    std::fs::write(&it, v1_f32(&model(intention))).unwrap();
    assert_usage_error(&up(&[p(&it), p(&new), "--labels", "a,b,c"]), &["--labels", "V = 4 intentions", "give 4"]);
    assert!(!new.exists(), "nothing written for a refused request");

    // NEW is OLD: refused by path and through another spelling of it, the file untouched.
    assert_usage_error(&up(&[p(&old), p(&old), "--labels", "a,b,c"]), &["NEW", "old.model", "OLD itself"]);
    let dotted = d.join(".").join("old.model");
    assert_usage_error(&up(&[p(&old), p(&dotted), "--labels", "a,b,c"]), &["NEW", "OLD itself"]);
    assert_eq!(std::fs::read(&old).unwrap(), v1);

    // Corrupt version-1 blobs, each one line naming the file.
    let write = |name: &str, bytes: &[u8]| {
        let f = d.join(name);
        std::fs::write(&f, bytes).unwrap();
        f
    };
    let mut flipped = v1.clone();
    flipped[40] ^= 0x10;
    let f = write("flipped.model", &flipped);
    assert_clean_error(&up(&[p(&f), p(&new)]), &["flipped.model", "format version 1", "checksum mismatch"]);
    let f = write("truncated.model", &v1[..v1.len() - 1]);
    assert_clean_error(&up(&[p(&f), p(&new)]), &["truncated.model", "truncated"]);
    let f = write("short.model", &v1[..20]);
    assert_clean_error(&up(&[p(&f), p(&new)]), &["short.model", "needs 28 bytes"]);
    let mut trailing = v1.clone();
    trailing.push(0);
    let f = write("trailing.model", &trailing);
    assert_clean_error(&up(&[p(&f), p(&new)]), &["trailing.model", "bytes after the payload"]);
    // A dimension bit flipped and the checksum resealed: the header values are checked after the checksum.
    let mut hidden = v1.clone();
    hidden[12] = 200;
    reseal_v1(&mut hidden);
    let f = write("hidden.model", &hidden);
    assert_clean_error(&up(&[p(&f), p(&new)]), &["hidden.model", "hidden"]);
    // A payload whose count disagrees with its bytes, or with the dimensions.
    let mut count = v1.clone();
    count[28] ^= 1;
    reseal_v1(&mut count);
    let f = write("count.model", &count);
    assert_clean_error(&up(&[p(&f), p(&new)]), &["count.model", "announces"]);
    let fewer = {
        let mut params = m.params.clone();
        params.pop();
        v1_blob(&m.to_blob().unwrap(), &postcard_f32(&params))
    };
    let f = write("fewer.model", &fewer);
    assert_clean_error(&up(&[p(&f), p(&new)]), &["fewer.model", "dimensions imply"]);
    let mut nan = m.clone();
    nan.params[5] = f32::NAN;
    let f = write("nan.model", &v1_blob(&m.to_blob().unwrap(), &postcard_f32(&nan.params)));
    assert_clean_error(&up(&[p(&f), p(&new)]), &["nan.model", "weight 5 is not finite"]);
    let mut scalar = v1.clone();
    scalar[6] = 7;
    reseal_v1(&mut scalar);
    let f = write("scalar.model", &scalar);
    assert_clean_error(&up(&[p(&f), p(&new)]), &["scalar.model", "unknown scalar kind value 7"]);
    let mut version = v1.clone();
    version[4] = 3;
    let f = write("v3.model", &version);
    assert_clean_error(&up(&[p(&f), p(&new)]), &["v3.model", "unsupported format version 3"]);
    let f = write("text.model", b"not a model blob at all, just text");
    assert_clean_error(&up(&[p(&f), p(&new)]), &["text.model", "bad magic"]);
    assert_clean_error(&up(&[p(&d.join("missing.model")), p(&new)]), &["missing.model"]);
    assert!(!new.exists(), "nothing written for a refused blob");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn upgrade_of_a_version_2_blob_keeps_its_sections_and_replaces_the_labels() {
    let d = scratch(SUITE, "v2");
    let mut m = model(dims());
    let recipe =
        Recipe { source: "csv".into(), rate_hz: Some(7.5), select_prefixes: names(&["gaze_"]), ..Recipe::default() };
    m.meta = ModelMeta {
        labels: Some(names(&["a", "b", "c", "END"])),
        features: Some(FeatureMeta { count: 3, hash: feature_hash(["x", "y", "z"]), names: None }),
        recipe: Some(recipe),
        training: Some("{\"seed\":3}".into()),
        temperature: Some(1.5),
        other: vec![(0x8001, vec![1, 2, 3, 4, 5])],
    };
    let old = d.join("old.model");
    m.save(&old).unwrap();
    let new = d.join("new.model");
    let o = run(&["upgrade", p(&old), p(&new), "--labels", "p,q,r"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let up = OwnedModel::read(&new).unwrap();
    assert_eq!(bits(&up.params), bits(&m.params));
    assert_eq!(up.meta, ModelMeta { labels: Some(names(&["p", "q", "r", "END"])), ..m.meta.clone() });
    // Every section but the labels byte for byte.
    let (a, b) = (std::fs::read(&old).unwrap(), std::fs::read(&new).unwrap());
    let others = |bytes: &[u8]| -> Vec<(u16, Vec<u8>)> {
        Blob::parse(bytes)
            .unwrap()
            .sections()
            .filter(|s| s.kind != SectionKind::Labels.code())
            .map(|s| (s.kind, s.body.to_vec()))
            .collect()
    };
    assert_eq!(others(&a), others(&b));
    assert_eq!(others(&b).len(), 5);
    // Feature names that do not match the hash the blob records: refused; the right ones are taken.
    assert_usage_error(
        &run(&["upgrade", p(&old), p(&new), "--features-names", "x,y,w"]),
        &["--features-names", "old.model", "not its columns' names"],
    );
    let o = run(&["upgrade", p(&old), p(&new), "--features-names", "x,y,z"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let up = OwnedModel::read(&new).unwrap();
    assert_eq!(up.meta.features, Some(FeatureMeta::named(&names(&["x", "y", "z"]))));
    assert_eq!(up.meta.labels, m.meta.labels, "labels kept without --labels");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn inspect_shows_every_section() {
    let d = scratch(SUITE, "inspect");
    let mut m = model(dims());
    let columns: Vec<String> = (0..3).map(|i| format!("col{i}")).collect();
    m.meta = ModelMeta {
        labels: Some(names(&["a", "b", "c", "END"])),
        features: Some(FeatureMeta::named(&columns)),
        recipe: Some(Recipe { source: "csv".into(), rate_hz: Some(5.0), ..Recipe::default() }),
        training: Some("{\"seed\":3}".into()),
        temperature: Some(2.0),
        other: vec![(0x8001, vec![9; 5])],
    };
    let path = d.join("m.model");
    let n = m.save(&path).unwrap();
    let v = inspect_json(&path);
    assert_eq!(v["format_version"], 2);
    assert_eq!(v["features"], 3);
    assert_eq!(v["labels"], serde_json::json!(["a", "b", "c", "END"]));
    assert_eq!(v["feature_columns"]["count"], 3);
    assert_eq!(v["feature_columns"]["names"], serde_json::json!(["col0", "col1", "col2"]));
    let hash = feature_hash(columns.iter().map(String::as_str));
    assert_eq!(v["feature_columns"]["hash"], format!("{hash:016x}"));
    assert_eq!(v["recipe"]["source"], "csv");
    assert_eq!(v["recipe"]["rate_hz"], 5.0);
    assert_eq!(v["training"]["seed"], 3);
    assert_eq!(v["temperature"], 2.0);
    assert_eq!(
        v["unknown_sections"],
        serde_json::json!([{"kind": 32769, "name": null, "offset": v["unknown_sections"][0]["offset"], "bytes": 5}])
    );
    assert_eq!(v["sections"].as_array().unwrap().len(), 6);
    assert_eq!(v["sections"][0]["name"], "labels");
    let (h, w, s) = (
        v["header_bytes"].as_u64().unwrap(),
        v["weights_bytes"].as_u64().unwrap(),
        v["sections_bytes"].as_u64().unwrap(),
    );
    assert_eq!((h, w), (32, 4 * m.params.len() as u64));
    assert_eq!(h + w + s, n as u64);
    assert_eq!(v["bytes"], n);

    let o = run(&["inspect", "--model", p(&path)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    for line in [
        "format v2",
        "labels (4): a, b, c, END",
        &format!("features (3 columns, hash {hash:016x}): col0, col1, col2"),
        "recipe: {\"source\":\"csv\",\"rate_hz\":5.0,\"select_prefixes\":[],\"label_onehot\":false}",
        "training: {\"seed\":3}",
        "temperature: 2",
        "section of unknown kind 32769 (0x8001): 5 bytes",
        &format!("{n} bytes (32 header + {w} weights + {s} sections in 6 records)"),
    ] {
        assert!(text.contains(line), "`{line}` not in:\n{text}");
    }

    // Many feature columns: the first few names; a hash alone: "no names"; no sections: said so.
    let wide = Dims { features: 20, ..dims() };
    let mut m = model(wide);
    let columns: Vec<String> = (0..20).map(|i| format!("c{i}")).collect();
    m.meta.features = Some(FeatureMeta::named(&columns));
    m.save(&path).unwrap();
    let text = String::from_utf8_lossy(&run(&["inspect", "--model", p(&path)]).stdout).into_owned();
    assert!(text.contains("c0, c1, c2, c3, c4, c5, c6, c7, ... (12 more)"), "{text}");
    assert!(text.contains("labels: none (evaluate and predict refuse this model"), "{text}");
    m.meta.features = Some(FeatureMeta { count: 20, hash: 0xabc, names: None });
    m.save(&path).unwrap();
    let text = String::from_utf8_lossy(&run(&["inspect", "--model", p(&path)]).stdout).into_owned();
    assert!(text.contains("features (20 columns, hash 0000000000000abc): no names"), "{text}");
    let v = inspect_json(&path);
    assert_eq!(v["feature_columns"]["names"], Value::Null);
    assert_eq!(
        (v["labels"].clone(), v["recipe"].clone(), v["temperature"].clone()),
        (Value::Null, Value::Null, Value::Null)
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn quantize_keeps_the_sections_and_refuses_to_overwrite_its_input() {
    let d = scratch(SUITE, "quantize");
    let float = d.join("m.model");
    let o = run(&["train", "--epochs", "1", "--out", p(&float)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let before = std::fs::read(&float).unwrap();
    assert_usage_error(&run(&["quantize", "--model", p(&float), "--out", p(&float)]), &["--out", "--model", "m.model"]);
    let dotted = d.join(".").join("m.model");
    assert_usage_error(&run(&["quantize", "--model", p(&float), "--out", p(&dotted)]), &["--out", "--model"]);
    assert_eq!(std::fs::read(&float).unwrap(), before, "the float model untouched");

    let fixed = d.join("m.int8.model");
    let o = run(&["quantize", "--model", p(&float), "--out", p(&fixed)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (a, b) = (inspect_json(&float), inspect_json(&fixed));
    assert_eq!(b["scalar"], "int8");
    assert_eq!(b["format_version"], 2);
    for key in ["labels", "feature_columns", "recipe", "training", "temperature", "unknown_sections"] {
        assert_eq!(a[key], b[key], "{key}");
    }
    // Real values, not two nulls: the trained model's labels (END last) and named columns.
    assert_eq!(a["labels"].as_array().unwrap().len(), 11);
    assert_eq!(a["labels"][10], "END");
    assert_eq!(a["feature_columns"]["names"].as_array().unwrap().len(), 32);
    assert_eq!(a["recipe"]["source"], "builtin:cad120-like:seed=0");
    assert_eq!(a["training"]["config"]["max_epochs"], 1);
    assert_eq!(a["sections_bytes"], b["sections_bytes"]);
    std::fs::remove_dir_all(&d).unwrap();
}
