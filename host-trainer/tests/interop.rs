//! PyTorch interoperability: safetensors files made by `scripts/pytorch_reference.py` import to models whose
//! predictor-core outputs equal the reference's to float32 rounding; export and import round-trip bit for bit; every
//! bad file is one error naming the file and the tensor; and the `import`, `export` and `inspect` commands end to end.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure

use host_trainer::export::OwnedModel;
use host_trainer::interop::{
    FEATURES_KEY, GivenNames, LABELS_KEY, LstmNames, MapFile, ModelOptions, NameMap, TEMPERATURE_KEY,
    export_safetensors, import_named, import_safetensors, list_tensors,
};
use host_trainer::meta::FeatureMeta;
use predictor_core::capacity::MAX_VOCAB;
use predictor_core::host::{decoder_step, first_input};
use predictor_core::{Activation, Anticipator, ContextMode, DecoderStart, IntentionTracker, ModelKind};
use safetensors::{Dtype, SafeTensors, tensor::TensorView};
use serde_json::Value;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Largest allowed |core - reference| for every probability, log-probability and context value. The reference is
/// float64 (exact up to 1e-16); the core computes in float32 (unit roundoff 6e-8) through at most 9 recurrent steps
/// of dot products of length <= 8, its own exp (<= 3 ulp) and logf. The measured worst case over the fixtures is
/// printed by the test (5.3e-7); 1e-5 leaves a margin of almost twenty while any wrong weight, gate order or bias (errors of
/// 1e-2 and more) fails.
const TOLERANCE: f64 = 1e-5;

fn fixtures() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/pytorch")
}

fn reference(name: &str) -> Value {
    serde_json::from_slice(&std::fs::read(fixtures().join(format!("{name}.json"))).unwrap()).unwrap()
}

/// A fixture imported with its name map: prefixes, options and label names.
fn import_fixture(name: &str) -> OwnedModel {
    let map = MapFile::read(&fixtures().join(format!("{name}.map.json"))).unwrap();
    let path = fixtures().join(format!("{name}.safetensors"));
    let given = GivenNames { labels: map.labels.clone().map(|l| (l, "map".to_string())), features: None };
    let m = import_named(&std::fs::read(&path).unwrap(), &path, &map.names, &map.options, &given).unwrap();
    assert_eq!(m.meta.labels, map.labels, "{name}: the map's labels");
    m
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

fn frames(r: &Value) -> Vec<Vec<f32>> {
    r["frames"].as_array().unwrap().iter().map(|f| f64s(f).into_iter().map(|x| x as f32).collect()).collect()
}

/// Tracks the worst difference seen and fails beyond the tolerance.
#[derive(Default)]
struct Worst(f64);

impl Worst {
    fn check(&mut self, what: &str, got: f32, want: f64) {
        let d = (f64::from(got) - want).abs();
        assert!(d <= TOLERANCE, "{what}: core {got}, reference {want}, difference {d:e}");
        self.0 = self.0.max(d);
    }
}

fn check_anticipation(name: &str, worst: &mut Worst) {
    let r = reference(name);
    let case = &r["case"];
    let owned = import_fixture(name);
    let d = owned.dims;
    let u = |k: &str| case[k].as_u64().unwrap() as u16;
    assert_eq!((d.features, d.embed, d.hidden, d.vocab), (u("F"), u("E"), u("H"), u("V")), "{name}");
    assert_eq!(d.kind, ModelKind::Anticipation);
    assert_eq!(d.has_end, case["end"].as_bool().unwrap());
    let model = owned.model().unwrap();
    let mut ant: Box<Anticipator<'_, 8, 8, 8>> = Box::new(Anticipator::new(model).unwrap());
    for f in frames(&r) {
        ant.step(&f).unwrap();
    }
    let ctx = ant.context().unwrap();
    let h = usize::from(d.hidden);
    for (i, (&got, want)) in ctx.h[..h].iter().zip(f64s(&r["context"]["h"])).enumerate() {
        worst.check(&format!("{name} context.h[{i}]"), got, want);
    }
    for (i, (&got, want)) in ctx.c[..h].iter().zip(f64s(&r["context"]["c"])).enumerate() {
        worst.check(&format!("{name} context.c[{i}]"), got, want);
    }

    // Greedy decoding, the whole distribution at every step.
    let last = case["last_action"].as_u64().map(|a| a as u8);
    let v = usize::from(d.vocab);
    let mut state = ctx;
    let mut input = first_input(&model, last).unwrap();
    let want_actions: Vec<u64> = r["greedy_actions"].as_array().unwrap().iter().map(|a| a.as_u64().unwrap()).collect();
    let mut lp = [0.0f32; MAX_VOCAB];
    for (t, dist) in r["greedy_distributions"].as_array().unwrap().iter().enumerate() {
        if dist.is_null() {
            break; // after END
        }
        decoder_step(&model, input, &mut state, &mut lp);
        for (a, want) in f64s(dist).into_iter().enumerate() {
            worst.check(&format!("{name} greedy step {} p({a})", t + 1), libm::expf(lp[a]), want);
        }
        let best = predictor_core::host::argmax(&lp[..v]).unwrap();
        assert_eq!(best as u64, want_actions[t], "{name}: greedy action at step {}", t + 1);
        input = best;
    }

    // Beam search: the same K sequences in the same order, log-probabilities to rounding.
    let k = case["K"].as_u64().unwrap() as usize;
    let n = case["N"].as_u64().unwrap() as usize;
    let p = ant.predict(n, k, last).unwrap();
    let beams = r["beams"].as_array().unwrap();
    assert_eq!(p.beams.len(), beams.len(), "{name}");
    let mut mass = 0.0f64;
    for (i, (got, want)) in p.beams.iter().zip(beams).enumerate() {
        let acts: Vec<u64> = want["actions"].as_array().unwrap().iter().map(|a| a.as_u64().unwrap()).collect();
        assert_eq!(got.actions.iter().map(|&a| u64::from(a)).collect::<Vec<_>>(), acts, "{name} beam {i}");
        let lp = want["log_prob"].as_f64().unwrap();
        worst.check(&format!("{name} beam {i} log_prob"), got.log_prob, lp);
        worst.check(&format!("{name} beam {i} prob"), got.prob, lp.exp());
        mass += lp.exp();
    }
    worst.check(&format!("{name} mass"), p.mass, mass);
}

#[test]
fn imported_models_match_the_reference_to_float_rounding() {
    let mut worst = Worst::default();
    check_anticipation("anticipation_window", &mut worst);
    check_anticipation("anticipation_streaming_lstm", &mut worst);

    let name = "intention_identity";
    let r = reference(name);
    let owned = import_fixture(name);
    assert_eq!(owned.dims.kind, ModelKind::Intention);
    assert_eq!(owned.dims.activation, Activation::Identity);
    assert_eq!(owned.dims.context, ContextMode::Window(2));
    let model = owned.model().unwrap();
    let mut it: Box<IntentionTracker<'_, 8>> = Box::new(IntentionTracker::new(model).unwrap());
    for (t, (f, want)) in frames(&r).iter().zip(r["intention"].as_array().unwrap()).enumerate() {
        let got = it.step(f).unwrap();
        for (a, w) in f64s(want).into_iter().enumerate() {
            worst.check(&format!("{name} frame {t} p({a})"), got[a], w);
        }
    }
    println!("largest difference from the float64 reference: {:e} (tolerance {TOLERANCE:e})", worst.0);
    assert!(worst.0 > 0.0, "bit-identical to a float64 reference is not plausible for float32 arithmetic");
}

fn tensor_f32(st: &SafeTensors<'_>, name: &str) -> Vec<f32> {
    let t = st.tensor(name).unwrap();
    assert_eq!(t.dtype(), Dtype::F32, "{name}");
    t.data().chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().unwrap())).collect()
}

#[test]
fn import_adds_the_two_biases_and_export_writes_them_as_bias_ih_with_zero_bias_hh() {
    let path = fixtures().join("anticipation_window.safetensors");
    let bytes = std::fs::read(&path).unwrap();
    let st = SafeTensors::deserialize(&bytes).unwrap();
    let owned = import_fixture("anticipation_window");
    let l = owned.dims.layout();
    let b_ih = tensor_f32(&st, "encoder.bias_ih");
    let b_hh = tensor_f32(&st, "encoder.bias_hh");
    let combined: Vec<f32> = b_ih.iter().zip(&b_hh).map(|(a, b)| a + b).collect();
    assert_eq!(&owned.params[l.enc_b.0..l.enc_b.1], &combined[..]);
    assert_eq!(&owned.params[l.dec_w_ih.0..l.dec_w_ih.1], &tensor_f32(&st, "decoder.weight_ih")[..]);
    assert_eq!(&owned.params[l.proj_w.0..l.proj_w.1], &tensor_f32(&st, "proj.weight")[..]);

    let out = export_safetensors(&owned, &NameMap::default(), LstmNames::Cell).unwrap();
    let ex = SafeTensors::deserialize(&out).unwrap();
    assert_eq!(tensor_f32(&ex, "encoder.bias_ih"), combined);
    // Zeros, negative so that adding them back on import keeps every bit (a -0.0 bias included).
    assert!(tensor_f32(&ex, "encoder.bias_hh").iter().all(|&x| x == 0.0 && x.is_sign_negative()));
    assert_eq!(ex.tensor("decoder.weight_ih").unwrap().shape(), &[20, 6]);
    for name in ["embed.weight", "embed.bias", "encoder.weight_ih", "encoder.weight_hh", "proj.weight", "proj.bias"] {
        assert_eq!(tensor_f32(&ex, name), tensor_f32(&st, name), "{name}");
        assert_eq!(ex.tensor(name).unwrap().shape(), st.tensor(name).unwrap().shape(), "{name}");
    }
    // The same model gives the same bytes.
    assert_eq!(out, export_safetensors(&owned, &NameMap::default(), LstmNames::Cell).unwrap());
}

#[test]
fn export_then_import_is_bit_identical_for_every_option() {
    for name in ["anticipation_window", "anticipation_streaming_lstm", "intention_identity"] {
        let mut owned = import_fixture(name);
        // A negative-zero bias must survive the bias_ih + bias_hh of the import too.
        let enc_b = owned.dims.layout().enc_b.0;
        owned.params[enc_b] = -0.0;
        for style in [LstmNames::Cell, LstmNames::Lstm] {
            let names = NameMap {
                embed: "net.emb".into(),
                encoder: "net.enc".into(),
                decoder: "net.dec".into(),
                proj: String::new(),
            };
            let bytes = export_safetensors(&owned, &names, style).unwrap();
            // Options from the file's metadata alone: no map, no flags.
            let back =
                import_safetensors(&bytes, Path::new("x.safetensors"), &names, &ModelOptions::default()).unwrap();
            assert_eq!(back.dims, owned.dims, "{name} {style:?}");
            let bits = |p: &[f32]| p.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&back.params), bits(&owned.params), "{name} {style:?}");
            let st = SafeTensors::deserialize(&bytes).unwrap();
            let suffix = if style == LstmNames::Lstm { "_l0" } else { "" };
            assert!(st.tensor(&format!("net.enc.weight_hh{suffix}")).is_ok());
            assert!(st.tensor("weight").is_ok() && st.tensor("bias").is_ok(), "empty prefix: top-level names");
        }
    }
}

/// One tensor to write: name, dtype, shape, little-endian bytes.
type Spec = (&'static str, Dtype, Vec<usize>, Vec<u8>);

/// A safetensors file of the given tensors.
fn file(tensors: &[Spec]) -> Vec<u8> {
    let views: Vec<(String, TensorView<'_>)> = tensors
        .iter()
        .map(|(n, dt, shape, data)| (n.to_string(), TensorView::new(*dt, shape.clone(), data).unwrap()))
        .collect();
    safetensors::serialize(views, None).unwrap()
}

fn f32_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The tensors of a small intention model (F = 2, E = 3, H = 1, V = 2) with every weight 0.5.
fn intention_tensors() -> Vec<Spec> {
    let t = |name, shape: Vec<usize>| {
        let n: usize = shape.iter().product();
        (name, Dtype::F32, shape, f32_bytes(&vec![0.5; n]))
    };
    vec![
        t("embed.weight", vec![3, 2]),
        t("embed.bias", vec![3]),
        t("encoder.weight_ih", vec![4, 3]),
        t("encoder.weight_hh", vec![4, 1]),
        t("encoder.bias_ih", vec![4]),
        t("encoder.bias_hh", vec![4]),
        t("proj.weight", vec![2, 1]),
        t("proj.bias", vec![2]),
    ]
}

fn import_err(bytes: &[u8]) -> String {
    import_safetensors(bytes, Path::new("bad.safetensors"), &NameMap::default(), &ModelOptions::default())
        .unwrap_err()
        .to_string()
}

#[test]
fn dtypes_are_converted_and_missing_biases_read_as_zeros() {
    let base = intention_tensors();
    let good = import_safetensors(&file(&base), Path::new("a"), &NameMap::default(), &ModelOptions::default()).unwrap();
    assert_eq!(good.dims.kind, ModelKind::Intention);
    assert!(good.params.iter().all(|&x| x == 0.5 || x == 1.0)); // combined biases are 0.5 + 0.5
    // 0.1 in each dtype: F64 rounds to the nearest f32, F16 and BF16 convert exactly.
    let cases: [(Dtype, Vec<u8>, f32); 3] = [
        (Dtype::F64, 0.1f64.to_le_bytes().repeat(6), 0.1f32),
        (Dtype::F16, half::f16::from_f32(0.1).to_le_bytes().repeat(6), half::f16::from_f32(0.1).to_f32()),
        (Dtype::BF16, half::bf16::from_f32(0.1).to_le_bytes().repeat(6), half::bf16::from_f32(0.1).to_f32()),
    ];
    for (dt, data, want) in cases {
        let mut t = base.clone();
        t[0] = ("embed.weight", dt, vec![3, 2], data);
        let m = import_safetensors(&file(&t), Path::new("a"), &NameMap::default(), &ModelOptions::default()).unwrap();
        assert!(m.params[..6].iter().all(|&x| x.to_bits() == want.to_bits()), "{dt:?}: {:?}", &m.params[..6]);
    }
    // bias=False modules: no bias tensors, zeros in the core.
    let t: Vec<_> = base.iter().filter(|t| !t.0.contains("bias")).cloned().collect();
    let m = import_safetensors(&file(&t), Path::new("a"), &NameMap::default(), &ModelOptions::default()).unwrap();
    let l = m.dims.layout();
    assert!(m.params[l.embed_b.0..l.embed_b.1].iter().chain(&m.params[l.enc_b.0..l.enc_b.1]).all(|&x| x == 0.0));
}

#[test]
fn every_bad_file_is_one_error_naming_the_file_and_the_tensor() {
    let base = intention_tensors();
    let with = |f: &dyn Fn(&mut Vec<Spec>)| {
        let mut t = base.clone();
        f(&mut t);
        import_err(&file(&t))
    };
    let expect = |e: String, parts: &[&str]| {
        assert!(e.starts_with("bad.safetensors: "), "{e}");
        for p in parts {
            assert!(e.contains(p), "`{p}` not in: {e}");
        }
    };
    expect(with(&|t| t.retain(|x| x.0 != "proj.weight")), &["tensor `proj.weight`", "missing"]);
    expect(
        with(&|t| t[2] = ("encoder.weight_ih", Dtype::F32, vec![4, 2], f32_bytes(&[0.0; 8]))),
        &["tensor `encoder.weight_ih`", "shape [4, 2], expected [4, 3]", "E = 3 from embed.weight"],
    );
    expect(
        with(&|t| t[3] = ("encoder.weight_hh", Dtype::F32, vec![3, 1], f32_bytes(&[0.0; 3]))),
        &["tensor `encoder.weight_hh`", "expected [4H, H]"],
    );
    expect(
        with(&|t| t[6] = ("proj.weight", Dtype::F32, vec![2, 2], f32_bytes(&[0.0; 4]))),
        &["tensor `proj.weight`", "shape [2, 2], expected [2, 1]"],
    );
    expect(with(&|t| t[7] = ("proj.bias", Dtype::F32, vec![3], f32_bytes(&[0.0; 3]))), &["tensor `proj.bias`"]);
    expect(
        with(&|t| t[1] = ("embed.bias", Dtype::I64, vec![3], vec![0; 24])),
        &["tensor `embed.bias`", "dtype I64 is not supported"],
    );
    expect(
        with(&|t| t[1] = ("embed.bias", Dtype::F32, vec![3], f32_bytes(&[0.0, f32::NAN, 0.0]))),
        &["tensor `embed.bias`", "value 1 is not finite"],
    );
    expect(
        with(&|t| {
            t[1] =
                ("embed.bias", Dtype::F64, vec![3], [0.0, 0.0, 1e300f64].iter().flat_map(|x| x.to_le_bytes()).collect())
        }),
        &["tensor `embed.bias`", "value 2 is not finite"],
    );
    expect(
        with(&|t| t.push(("head.weight", Dtype::F32, vec![1], f32_bytes(&[0.0])))),
        &["tensor `head.weight`", "not part of the model"],
    );
    // nn.LSTM naming with a second layer.
    let lstm = |t: &mut Vec<Spec>| {
        for x in t.iter_mut() {
            x.0 = match x.0 {
                "encoder.weight_ih" => "encoder.weight_ih_l0",
                "encoder.weight_hh" => "encoder.weight_hh_l0",
                "encoder.bias_ih" => "encoder.bias_ih_l0",
                "encoder.bias_hh" => "encoder.bias_hh_l0",
                n => n,
            };
        }
    };
    let m = {
        let mut t = base.clone();
        lstm(&mut t);
        import_safetensors(&file(&t), Path::new("a"), &NameMap::default(), &ModelOptions::default()).unwrap()
    };
    assert_eq!(m.dims.hidden, 1);
    expect(
        with(&|t| {
            lstm(t);
            t.push(("encoder.weight_ih_l1", Dtype::F32, vec![4, 1], f32_bytes(&[0.0; 4])));
        }),
        &["tensor `encoder.weight_ih_l1`", "more than one layer"],
    );
    // An anticipation model asked of a file without a decoder.
    let e = import_safetensors(
        &file(&base),
        Path::new("bad.safetensors"),
        &NameMap::default(),
        &ModelOptions { kind: Some(host_trainer::interop::KindName::Anticipation), ..ModelOptions::default() },
    )
    .unwrap_err()
    .to_string();
    expect(e, &["tensor `decoder.weight_ih`", "needs a decoder"]);
    // An intention model asked of a file with a decoder: refused, not silently dropped.
    let st = fixtures().join("anticipation_window.safetensors");
    let e = import_safetensors(
        &std::fs::read(&st).unwrap(),
        &st,
        &NameMap::default(),
        &ModelOptions { kind: Some(host_trainer::interop::KindName::Intention), ..ModelOptions::default() },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("tensor `decoder.weight_ih`") && e.contains("no decoder"), "{e}");
    // Two modules under one prefix.
    let same = NameMap { proj: "embed".into(), ..NameMap::default() };
    let e = import_safetensors(&file(&base), Path::new("bad.safetensors"), &same, &ModelOptions::default());
    expect(e.unwrap_err().to_string(), &["share the prefix `embed`"]);
    // Not a safetensors file at all, and a truncated one.
    expect(import_err(b"ANTM not this"), &["not a safetensors file"]);
    let good = file(&base);
    expect(import_err(&good[..good.len() - 3]), &["not a safetensors file"]);
    // A map file with an unknown key or a bad value: named, with the key.
    let e = MapFile::parse("{\"windw\": 3}").unwrap_err();
    assert!(e.contains("windw"), "{e}");
    let e = MapFile::parse("{\"activation\": \"sigmoid\"}").unwrap_err();
    assert!(e.contains("sigmoid"), "{e}");
    let m = MapFile::parse("{\"encoder\": \"rnn\", \"decoder_start\": \"last-observed\", \"window\": 0}").unwrap();
    assert_eq!(m.names.encoder, "rnn");
    assert_eq!(m.names.embed, "embed");
    assert_eq!(m.options.window, Some(0));
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_anticipate"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("anticipate-interop-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn cli_import_inspect_export_round_trip() {
    let d = scratch("cli");
    let st = fixtures().join("anticipation_streaming_lstm.safetensors");
    let map = fixtures().join("anticipation_streaming_lstm.map.json");
    let blob = d.join("m.model");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let o = bin().args(["import", "--safetensors", &s(&st), "--map", &s(&map), "--out", &s(&blob)]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let imported = OwnedModel::read(&blob).unwrap();
    assert_eq!(imported, import_fixture("anticipation_streaming_lstm"));
    assert_eq!(imported.dims.decoder_start, DecoderStart::LastObserved);

    let o = bin().args(["inspect", "--model", &s(&st), "--json"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["format"], "safetensors");
    assert_eq!(v["tensors"].as_array().unwrap().len(), 12);
    let listing = list_tensors(&std::fs::read(&st).unwrap(), &st).unwrap();
    assert!(listing.tensors.iter().any(|t| t.name == "decoder.weight_ih_l0" && t.shape == [28, 7]));

    let out = d.join("out.safetensors");
    let o = bin()
        .args(["export", "--model", &s(&blob), "--safetensors", &s(&out), "--lstm-names", "lstm"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Re-import with no map: the options come from the exported file's metadata.
    let blob2 = d.join("m2.model");
    let o = bin().args(["import", "--safetensors", &s(&out), "--out", &s(&blob2)]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read(&blob).unwrap(), std::fs::read(&blob2).unwrap());
    // Flags win over the metadata.
    let o = bin()
        .args(["import", "--safetensors", &s(&out), "--out", &s(&blob2), "--window", "2", "--activation", "relu"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m2 = OwnedModel::read(&blob2).unwrap();
    assert_eq!((m2.dims.context, m2.dims.activation), (ContextMode::Window(2), Activation::Relu));

    // A bad file: one line naming file and tensor, exit 1, the previous blob untouched.
    let before = std::fs::read(&blob).unwrap();
    let bad = d.join("bad.safetensors");
    let mut tensors = HashMap::new();
    tensors.insert("embed.weight".to_string(), TensorView::new(Dtype::F32, vec![1, 1], &[0u8; 4]).unwrap());
    std::fs::write(&bad, safetensors::serialize(tensors, None).unwrap()).unwrap();
    let o = bin().args(["import", "--safetensors", &s(&bad), "--out", &s(&blob)]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("bad.safetensors") && err.contains("tensor `encoder.weight_ih`"), "{err}");
    assert_eq!(std::fs::read(&blob).unwrap(), before);
    let _ = std::fs::remove_dir_all(&d);
}

/// The `__metadata__` entries of a safetensors file.
fn metadata(bytes: &[u8]) -> HashMap<String, String> {
    SafeTensors::read_metadata(bytes).unwrap().1.metadata().clone().unwrap_or_default()
}

#[test]
fn export_then_import_round_trips_the_label_and_feature_names() {
    for name in ["anticipation_window", "anticipation_streaming_lstm", "intention_identity"] {
        let mut owned = import_fixture(name);
        let f = usize::from(owned.dims.features);
        // Names with a comma and a space: the JSON array form keeps them exactly.
        let columns: Vec<String> = (0..f).map(|i| format!("joint {i},x")).collect();
        owned.meta.features = Some(FeatureMeta::named(&columns));
        let bytes = export_safetensors(&owned, &NameMap::default(), LstmNames::Cell).unwrap();
        let meta = metadata(&bytes);
        let labels: Vec<String> = serde_json::from_str(&meta[LABELS_KEY]).unwrap();
        assert_eq!(Some(labels), owned.meta.labels, "{name}");
        let features: Vec<String> = serde_json::from_str(&meta[FEATURES_KEY]).unwrap();
        assert_eq!(features, columns, "{name}");
        assert!(meta.contains_key("anticipate"), "{name}");
        let back =
            import_safetensors(&bytes, Path::new("x.safetensors"), &NameMap::default(), &ModelOptions::default())
                .unwrap();
        assert_eq!(back, owned, "{name}: dims, weights, labels and feature names");
        // The metadata entries are written in key order: the same model gives the same bytes, every time.
        assert_eq!(bytes, export_safetensors(&back, &NameMap::default(), LstmNames::Cell).unwrap());
        let n = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        let text = String::from_utf8_lossy(&bytes[8..8 + n]).into_owned();
        let (a, l, f) =
            (text.find("\"anticipate\"").unwrap(), text.find("\"labels\"").unwrap(), text.find("\"features\""));
        assert!(a < f.unwrap() && f.unwrap() < l, "{text}");
    }
    // A model without names exports no name entries and imports back without them.
    let mut owned = import_fixture("intention_identity");
    owned.meta = Default::default();
    let bytes = export_safetensors(&owned, &NameMap::default(), LstmNames::Cell).unwrap();
    assert_eq!(metadata(&bytes).keys().collect::<Vec<_>>(), ["anticipate"]);
    let back = import_safetensors(&bytes, Path::new("x"), &NameMap::default(), &ModelOptions::default()).unwrap();
    assert_eq!(back.meta.labels, None);
    assert_eq!(back.meta.temperature, None);
    // A temperature goes out as text and comes back as the same f32; a bad one is refused naming the entry.
    for t in [1.3f32, 0.015625, 0.7123457] {
        owned.meta.temperature = Some(t);
        let bytes = export_safetensors(&owned, &NameMap::default(), LstmNames::Cell).unwrap();
        assert_eq!(metadata(&bytes)[TEMPERATURE_KEY].parse::<f32>().unwrap().to_bits(), t.to_bits());
        let back = import_safetensors(&bytes, Path::new("x"), &NameMap::default(), &ModelOptions::default()).unwrap();
        assert_eq!(back, owned);
    }
    for bad in ["100", "hot", "-1"] {
        let e = import_named(
            &with_metadata(&[("temperature", bad)]),
            Path::new("m.safetensors"),
            &NameMap::default(),
            &ModelOptions::default(),
            &GivenNames::default(),
        )
        .unwrap_err();
        assert!(e.to_string().contains("metadata `temperature`"), "{e}");
    }
}

/// A safetensors file of the intention tensors with the given metadata.
fn with_metadata(entries: &[(&str, &str)]) -> Vec<u8> {
    let tensors = intention_tensors();
    let views: Vec<(String, TensorView<'_>)> = tensors
        .iter()
        .map(|(n, dt, shape, data)| (n.to_string(), TensorView::new(*dt, shape.clone(), data).unwrap()))
        .collect();
    let meta: HashMap<String, String> = entries.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
    safetensors::serialize(views, Some(meta)).unwrap()
}

#[test]
fn label_names_come_from_the_metadata_the_map_or_the_caller() {
    let import = |bytes: &[u8], given: &GivenNames| {
        import_named(bytes, Path::new("m.safetensors"), &NameMap::default(), &ModelOptions::default(), given)
    };
    // The intention model has V = 2: two names, as a comma-separated list (spaces trimmed) or a JSON array.
    let m = import(&with_metadata(&[("labels", " sit , stand ")]), &GivenNames::default()).unwrap();
    assert_eq!(m.meta.labels, Some(vec!["sit".to_string(), "stand".to_string()]));
    let m =
        import(&with_metadata(&[("labels", "[\"a,1\", \"b\"]"), ("features", "x,y")]), &GivenNames::default()).unwrap();
    assert_eq!(m.meta.labels, Some(vec!["a,1".to_string(), "b".to_string()]));
    assert_eq!(m.meta.features, Some(FeatureMeta::named(&["x".to_string(), "y".to_string()])));
    // No entry: no labels (the CLI refuses such a model, the library returns it).
    assert_eq!(import(&with_metadata(&[]), &GivenNames::default()).unwrap().meta.labels, None);
    // A bad entry: one error naming the file and the entry.
    let e = import(&with_metadata(&[("labels", "a,b,c")]), &GivenNames::default()).unwrap_err().to_string();
    assert!(e.starts_with("m.safetensors: metadata `labels`: 3 label names") && e.contains("V = 2"), "{e}");
    let e = import(&with_metadata(&[("labels", "[\"a\", 3]")]), &GivenNames::default()).unwrap_err().to_string();
    assert!(e.contains("metadata `labels`: not a JSON array of strings"), "{e}");
    let e = import(&with_metadata(&[("labels", "a,a")]), &GivenNames::default()).unwrap_err().to_string();
    assert!(e.contains("`a` appears twice"), "{e}");
    let e = import(&with_metadata(&[("features", "x")]), &GivenNames::default()).unwrap_err().to_string();
    assert!(e.contains("metadata `features`: 1 feature column names for a model of F = 2"), "{e}");
    // Given names win, and the metadata entry they replace is not read (even a bad one).
    let given = GivenNames { labels: Some((vec!["p".into(), "q".into()], "--labels".into())), features: None };
    let m = import(&with_metadata(&[("labels", "a,b,c")]), &given).unwrap();
    assert_eq!(m.meta.labels, Some(vec!["p".to_string(), "q".to_string()]));
    let given = GivenNames { labels: Some((vec!["p".into()], "--labels".into())), features: None };
    let e = import(&with_metadata(&[]), &given).unwrap_err().to_string();
    assert!(e.starts_with("m.safetensors: --labels: 1 label names for a model of V = 2 intentions"), "{e}");
    // An anticipation model with END takes V - 1 names and appends END (anticipation_window: V = 5).
    let st = fixtures().join("anticipation_window.safetensors");
    let given =
        GivenNames { labels: Some((vec!["a".into(), "b".into(), "c".into(), "d".into()], "x".into())), features: None };
    let m =
        import_named(&std::fs::read(&st).unwrap(), &st, &NameMap::default(), &ModelOptions::default(), &given).unwrap();
    assert_eq!(m.meta.labels, Some(["a", "b", "c", "d", "END"].map(String::from).to_vec()));
    // A map file's `labels` and `features`: a JSON array or a comma-separated string.
    let map = MapFile::parse("{\"labels\": [\"a\", \"b\"], \"features\": \"x, y\", \"window\": 2}").unwrap();
    assert_eq!(map.labels, Some(vec!["a".to_string(), "b".to_string()]));
    assert_eq!(map.features, Some(vec!["x".to_string(), "y".to_string()]));
    assert_eq!(map.options.window, Some(2));
    let e = MapFile::parse("{\"labels\": 3}").unwrap_err();
    assert!(e.contains("`labels`"), "{e}");
}

#[test]
fn cli_import_takes_the_labels_from_flags_map_or_metadata_and_refuses_none() {
    let d = scratch("labels");
    let s = |p: &Path| p.to_str().unwrap().to_string();
    let st = fixtures().join("anticipation_window.safetensors");
    let blob = d.join("m.model");
    // No labels anywhere: one line naming the three ways, exit 2 (a flag is missing), nothing written.
    let o = bin().args(["import", "--safetensors", &s(&st), "--out", &s(&blob)]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    for part in ["anticipation_window.safetensors", "no label names", "--labels", "--map", "__metadata__"] {
        assert!(err.contains(part), "`{part}` not in: {err}");
    }
    assert!(!blob.exists());
    // --labels: V - 1 = 4 names, END appended.
    let o =
        bin().args(["import", "--safetensors", &s(&st), "--out", &s(&blob), "--labels", "r,m,p,e"]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        OwnedModel::read(&blob).unwrap().meta.labels,
        Some(["r", "m", "p", "e", "END"].map(String::from).to_vec())
    );
    // A wrong count: named by its flag.
    let o = bin().args(["import", "--safetensors", &s(&st), "--out", &s(&blob), "--labels", "r,m"]).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--labels: 2 label names for a model of V = 5") && err.trim_end().lines().count() == 1,
        "{err}"
    );
    // The map's labels, and --labels over them.
    let map = fixtures().join("anticipation_window.map.json");
    let o = bin().args(["import", "--safetensors", &s(&st), "--map", &s(&map), "--out", &s(&blob)]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(OwnedModel::read(&blob).unwrap().meta.labels, MapFile::read(&map).unwrap().labels);
    let o = bin()
        .args(["import", "--safetensors", &s(&st), "--map", &s(&map), "--out", &s(&blob), "--labels", "w,x,y,z,END"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let labelled = OwnedModel::read(&blob).unwrap();
    assert_eq!(labelled.meta.labels, Some(["w", "x", "y", "z", "END"].map(String::from).to_vec()));
    // export writes them into the metadata; a plain import reads them back, and export is the same bytes every run.
    let out = d.join("out.safetensors");
    let out2 = d.join("out2.safetensors");
    for o in [&out, &out2] {
        let r = bin().args(["export", "--model", &s(&blob), "--safetensors", &s(o)]).output().unwrap();
        assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    }
    assert_eq!(std::fs::read(&out).unwrap(), std::fs::read(&out2).unwrap());
    let blob2 = d.join("m2.model");
    let o = bin().args(["import", "--safetensors", &s(&out), "--out", &s(&blob2)]).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read(&blob).unwrap(), std::fs::read(&blob2).unwrap());
    // --features-names on import.
    let cols = "a,b,c,d,e,f";
    let o = bin()
        .args(["import", "--safetensors", &s(&out), "--out", &s(&blob2), "--features-names", cols])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let names: Vec<String> = cols.split(',').map(String::from).collect();
    assert_eq!(OwnedModel::read(&blob2).unwrap().meta.features, Some(FeatureMeta::named(&names)));
    let _ = std::fs::remove_dir_all(&d);
}
