//! The named feature sets on CAD-120's segment layout: their widths, and the controller's budgets for the blobs of
//! the models that read them (f32 <= 256 KiB, int8 <= 64 KiB, with the feature names in the blob).

use host_trainer::data::{Dataset, FeatureSet, Sequence, Step};
use host_trainer::export::OwnedModel;
use host_trainer::meta::{ModelMeta, Recipe};
use host_trainer::train::TrainConfig;
use predictor_core::fixed::WeightKind;

/// CAD-120's released segment layout (`../shared/data/cad120-real/README.md`): 5 object slots of 180, the skeleton's
/// 630, 20 object pairs of 200, 5 human-object relations of 400; two videos of 6 segments with varied values.
fn cad120_layout() -> Dataset {
    let mut names = Vec::new();
    names.extend((0..5).flat_map(|k| (0..180).map(move |i| format!("obj{k}_{i}"))));
    names.extend((0..630).map(|i| format!("skel_{i}")));
    names.extend((0..20).flat_map(|p| (0..200).map(move |i| format!("objobj{p}_{i}"))));
    names.extend((0..5).flat_map(|k| (0..400).map(move |i| format!("skelobj{k}_{i}"))));
    assert_eq!(names.len(), 7530);
    let f = names.len();
    let seq = |id: &str, salt: usize| Sequence {
        id: id.into(),
        group: Some(format!("subject{salt}")),
        features: (0..6 * f).map(|j| f32::from(u8::from((j * 7 + salt).is_multiple_of(3)))).collect(),
        labels: vec![0, 1, 2, 1, 0, 2],
        observed: None,
    };
    Dataset {
        name: "cad120-layout".into(),
        step: Step::Segment,
        feature_names: names,
        label_names: vec!["reaching".into(), "moving".into(), "placing".into()],
        sequences: vec![seq("v1", 1), seq("v2", 2)],
    }
}

/// The f32 and int8 blob sizes of an anticipation model of `embed` x `hidden` on `ds` (10 labels + END, as CAD-120).
fn blob_sizes(ds: &Dataset, embed: usize, hidden: usize) -> (usize, usize) {
    let cfg = TrainConfig { embed, hidden, ..TrainConfig::default() };
    let dims = cfg.anticipation_dims(ds.num_features(), 10);
    let params: Vec<f32> = (0..dims.param_count()).map(|i| ((i % 17) as f32 - 8.0) * 0.01).collect();
    let mut named = ds.clone();
    named.label_names = (0..10).map(|i| format!("sub-activity-{i}")).collect();
    let meta = ModelMeta::for_training(&named, &dims, Recipe::default(), &cfg);
    let owned = OwnedModel { dims, params, meta };
    let f32_bytes = owned.to_blob().unwrap().len();
    let all: Vec<usize> = (0..ds.sequences.len()).collect();
    let int8 = host_trainer::quant::quantize(&owned, &named, &all, WeightKind::I8).unwrap();
    (f32_bytes, int8.blob.len())
}

#[test]
fn the_named_sets_have_their_documented_widths_and_fit_the_budgets() {
    let ds = cad120_layout();
    // (set, columns, E, H): the first two at the default architecture; `paper` at E = 20, H = 10: its 1 410 column
    // names alone take 18 KB of the int8 blob's 64 KiB.
    for (name, width, embed, hidden) in
        [("skeleton", 630, 50, 20), ("skeleton+objects", 810, 50, 20), ("paper", 1410, 20, 10)]
    {
        let out = FeatureSet::parse(name).unwrap().apply(&ds).unwrap();
        assert_eq!(out.num_features(), width, "{name}");
        assert!(out.validate().is_ok());
        let (f32_bytes, int8_bytes) = blob_sizes(&out, embed, hidden);
        eprintln!(
            "{name}: {width} columns, f32 {f32_bytes} bytes, int8 {int8_bytes} bytes (E = {embed}, H = {hidden})"
        );
        assert!(f32_bytes <= 256 << 10, "{name}: f32 blob {f32_bytes} bytes");
        assert!(int8_bytes <= 64 << 10, "{name}: int8 blob {int8_bytes} bytes");
    }
    // The pooled columns are the maxima over the slots: objmax_i is 1 exactly when some obj{k}_i is.
    let out = FeatureSet::parse("skeleton+objects").unwrap().apply(&ds).unwrap();
    let (f_in, f_out) = (ds.num_features(), out.num_features());
    for (s_in, s_out) in ds.sequences.iter().zip(&out.sequences) {
        for t in 0..s_in.len() {
            let row = &s_in.features[t * f_in..(t + 1) * f_in];
            let pooled = &s_out.features[t * f_out + 630..(t + 1) * f_out];
            for (i, &p) in pooled.iter().enumerate() {
                let any = (0..5).any(|k| row[k * 180 + i] == 1.0);
                assert_eq!(p, f32::from(u8::from(any)));
            }
        }
    }
}
