//! Property tests: random dimensions, weights and inputs never panic, and the invariants of every result hold.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure

mod common;

use common::anticipation_dims;
use predictor_core::format::{Blob, HEADER_LEN, SectionKind, feature_hash};
use predictor_core::host::{SectionRef, features_body_len, labels_body_len, write_features_body, write_labels_body};
use predictor_core::host::{blob_len, encode};
use predictor_core::temperature::{MAX_TEMPERATURE, MIN_TEMPERATURE};
use predictor_core::{
    Activation, Anticipator, ContextMode, DecoderStart, Dims, Error, IntentionTracker, Model, ModelKind, load,
};
use proptest::prelude::*;

fn dims_strategy() -> impl Strategy<Value = Dims> {
    (1u16..8, 1u16..12, 1u16..10, 1u16..12, any::<bool>(), 0u16..5, 0u8..3, any::<bool>(), any::<bool>()).prop_map(
        |(f, e, h, v, end, w, act, intention, last)| {
            let kind = if intention { ModelKind::Intention } else { ModelKind::Anticipation };
            Dims {
                kind,
                features: f,
                embed: e,
                hidden: h,
                vocab: if end { v.max(2) } else { v },
                activation: [Activation::Identity, Activation::Relu, Activation::Tanh][act as usize],
                has_end: end && !intention,
                decoder_start: if last && !intention { DecoderStart::LastObserved } else { DecoderStart::StartToken },
                context: if w == 0 { ContextMode::Streaming } else { ContextMode::Window(w) },
            }
        },
    )
}

/// What a random blob carries after its weights.
#[derive(Clone, Debug)]
struct Meta {
    /// V distinct label names.
    labels: Option<Vec<String>>,
    /// F column names, and whether the blob carries them (else only their count and hash).
    features: Option<(Vec<String>, bool)>,
    /// A recipe and a training record (any UTF-8 text).
    recipe: Option<String>,
    training: Option<String>,
    /// A temperature (within the temperature range).
    temperature: Option<f32>,
    /// User sections (kinds 0x8000 and up), any bytes.
    user: Vec<(u16, Vec<u8>)>,
}

/// A name of 1 to 6 characters, ASCII and not (2-, 3- and 4-byte UTF-8).
fn name() -> impl Strategy<Value = String> {
    prop::collection::vec(
        prop::sample::select(vec!['a', 'b', 'z', '_', '0', '\u{e9}', '\u{df}', '\u{20ac}', '\u{4e2d}', '\u{1f600}']),
        1..7,
    )
    .prop_map(String::from_iter)
}

/// Random sections for a model of `d`: labels of the right count, features with or without names, texts, a
/// temperature, user sections; each present or not.
fn meta(d: Dims) -> impl Strategy<Value = Meta> {
    let (v, f) = (usize::from(d.vocab), usize::from(d.features));
    (
        prop::option::of(prop::collection::btree_set(name(), v..=v).prop_map(Vec::from_iter).prop_shuffle()),
        prop::option::of((prop::collection::vec(name(), f), any::<bool>())),
        prop::option::of(".{0,24}"),
        prop::option::of(".{0,24}"),
        prop::option::of(prop_oneof![Just(MIN_TEMPERATURE), 0.02f32..60.0, Just(MAX_TEMPERATURE)]),
        prop::collection::vec((0x8000u16..=0xFFFF, prop::collection::vec(any::<u8>(), 0..13)), 0..3),
    )
        .prop_map(|(labels, features, recipe, training, temperature, user)| Meta {
            labels,
            features,
            recipe,
            training,
            temperature,
            user,
        })
}

/// Random dimensions and sections for them.
fn dims_and_meta() -> impl Strategy<Value = (Dims, Meta)> {
    dims_strategy().prop_flat_map(|d| (Just(d), meta(d)))
}

impl Meta {
    /// The section bodies, in the order the host writes them.
    fn bodies(&self) -> Vec<(u16, Vec<u8>)> {
        let mut out = Vec::new();
        if let Some(labels) = &self.labels {
            let mut b = vec![0u8; labels_body_len(labels)];
            write_labels_body(labels, &mut b).unwrap();
            out.push((SectionKind::Labels.code(), b));
        }
        if let Some((names, with_names)) = &self.features {
            let mut b = vec![0u8; features_body_len(names, *with_names)];
            write_features_body(names, *with_names, &mut b).unwrap();
            out.push((SectionKind::Features.code(), b));
        }
        for (kind, text) in [(SectionKind::Recipe, &self.recipe), (SectionKind::Training, &self.training)] {
            if let Some(t) = text {
                out.push((kind.code(), t.as_bytes().to_vec()));
            }
        }
        if let Some(t) = self.temperature {
            out.push((SectionKind::Temperature.code(), t.to_le_bytes().to_vec()));
        }
        out.extend(self.user.iter().cloned());
        out
    }

    /// The f32 blob of `model` with these sections.
    fn blob(&self, model: &Model<'_>) -> Vec<u8> {
        let bodies = self.bodies();
        let sections: Vec<SectionRef<'_>> =
            bodies.iter().map(|(kind, body)| SectionRef { kind: *kind, body }).collect();
        let mut blob = vec![0u8; blob_len(model.dims(), &sections)];
        assert_eq!(encode(model, &sections, &mut blob).unwrap(), blob.len());
        blob
    }

    /// The blob's sections read back are these.
    fn check(&self, blob: &[u8]) -> Result<(), TestCaseError> {
        let b = Blob::parse(blob).map_err(|e| TestCaseError::fail(format!("{e}")))?;
        let labels: Option<Vec<&str>> = b.labels().map(Iterator::collect);
        prop_assert_eq!(labels, self.labels.as_ref().map(|l| l.iter().map(String::as_str).collect::<Vec<_>>()));
        match (&self.features, b.features()) {
            (None, None) => {}
            (Some((names, with_names)), Some(f)) => {
                prop_assert_eq!(usize::from(f.count), names.len());
                prop_assert_eq!(f.hash, feature_hash(names.iter().map(String::as_str)));
                let read: Option<Vec<&str>> = f.names.map(Iterator::collect);
                let want: Option<Vec<&str>> = with_names.then(|| names.iter().map(String::as_str).collect());
                prop_assert_eq!(read, want);
            }
            (want, got) => prop_assert!(false, "features {:?} read as {:?}", want, got),
        }
        prop_assert_eq!(b.recipe(), self.recipe.as_deref());
        prop_assert_eq!(b.training(), self.training.as_deref());
        prop_assert_eq!(b.temperature().map(f32::to_bits), self.temperature.map(f32::to_bits));
        let user: Vec<(u16, Vec<u8>)> =
            b.sections().filter(|s| s.kind >= 0x8000).map(|s| (s.kind, s.body.to_vec())).collect();
        prop_assert_eq!(&user, &self.user);
        Ok(())
    }
}

/// A blob of a model with weights `params`, corrupted from byte `first` on: the reader of the sections
/// ([`Blob::parse`]) and the loader, which checks every section record's frame and checksum to read the temperature,
/// refuse it wherever the damage is (in the section area, as a section fault).
fn refused(blob: &[u8], first: usize, params: &[f32]) -> Result<(), TestCaseError> {
    prop_assert!(Blob::parse(blob).is_err(), "corruption from byte {} parsed", first);
    let sections_at = HEADER_LEN + 4 * params.len();
    let mut buf = vec![0.0f32; params.len()];
    match load(blob, &mut buf) {
        Err(e) => prop_assert!(
            first < sections_at || matches!(e, predictor_core::LoadError::Section { .. }),
            "a damaged section at byte {} refused as {:?}",
            first,
            e
        ),
        Ok(_) => prop_assert!(false, "corruption at byte {} loaded", first),
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn random_models_never_panic_and_beams_are_sane(
        d in dims_strategy(),
        seed in any::<u64>(),
        scale in prop_oneof![Just(0.1f32), Just(1.0), Just(30.0), Just(1e18)],
        frames in prop::collection::vec(prop::collection::vec(-1e6f32..1e6, 0..9), 0..6),
        horizon in 0usize..10,
        width in 0usize..10,
        last in prop::option::of(0u8..14),
    ) {
        let mut g = common::Gen(seed);
        let params = g.vec(d.param_count(), scale);
        let model = Model::new(d, &params).unwrap();
        // Blob round trip for every random model.
        let mut blob = vec![0u8; blob_len(&d, &[])];
        encode(&model, &[], &mut blob).unwrap();
        let mut buf = vec![0.0f32; d.param_count()];
        prop_assert_eq!(*load(&blob, &mut buf).unwrap().dims(), d);

        match d.kind {
            ModelKind::Anticipation => {
                let mut ant: Anticipator<'_, 4, 8, 8> = Anticipator::new(model).unwrap();
                for fr in &frames {
                    match ant.step(fr) {
                        Ok(()) => prop_assert_eq!(fr.len(), d.features as usize),
                        Err(Error::FrameLength { .. }) => prop_assert_ne!(fr.len(), d.features as usize),
                        Err(e) => prop_assert_eq!(e, Error::NonFiniteState),
                    }
                }
                if let Ok(pred) = ant.predict(horizon, width, last) {
                        prop_assert!((1..=8).contains(&horizon) && (1..=8).contains(&width));
                        prop_assert!(!pred.beams.is_empty());
                        for w in pred.beams.windows(2) {
                            prop_assert!(w[0].log_prob >= w[1].log_prob);
                        }
                        for b in &pred.beams {
                            prop_assert_eq!(b.actions.len(), horizon);
                            prop_assert!(b.actions.iter().all(|&a| (a as u16) < d.vocab));
                            prop_assert!(b.log_prob <= 0.0 && b.prob >= 0.0 && b.prob <= 1.0);
                        }
                        prop_assert!(pred.mass <= 1.0 + 1e-5);
                }
            }
            ModelKind::Intention => {
                let mut it: IntentionTracker<'_, 4> = IntentionTracker::new(model).unwrap();
                for fr in &frames {
                    if let Ok(p) = it.step(fr) {
                        let s: f32 = p.iter().sum();
                        prop_assert!((s - 1.0).abs() < 1e-4, "sum {}", s);
                        prop_assert!(p.iter().all(|x| x.is_finite() && *x >= 0.0));
                    }
                }
            }
        }
    }

    #[test]
    fn arbitrary_bytes_never_panic_the_loader(bytes in prop::collection::vec(any::<u8>(), 0..200)) {
        let mut buf = vec![0.0f32; 512];
        let _ = load(&bytes, &mut buf);
    }

    #[test]
    fn corrupted_valid_blobs_are_rejected(
        m in meta(anticipation_dims(3, 3, 3, 4, true, ContextMode::Window(2))),
        seed in any::<u64>(),
        at in any::<prop::sample::Index>(),
        x in 1u8..=255,
    ) {
        let d = anticipation_dims(3, 3, 3, 4, true, ContextMode::Window(2));
        let mut g = common::Gen(seed);
        let params = g.vec(d.param_count(), 1.0);
        let model = Model::new(d, &params).unwrap();
        let mut blob = m.blob(&model);
        let i = at.index(blob.len());
        blob[i] ^= x;
        refused(&blob, i, &params)?;
    }

    #[test]
    fn any_truncation_or_bit_flip_of_any_random_models_blob_is_rejected(
        (d, m) in dims_and_meta(),
        seed in any::<u64>(),
        cut in any::<prop::sample::Index>(),
        at in any::<prop::sample::Index>(),
        bit in 0u8..8,
    ) {
        // The fixed-model test in format.rs tries every position; this one draws the model and its sections too (both
        // kinds, every option, any section present or not), so no header value, payload size or section escapes.
        let mut g = common::Gen(seed);
        let params = g.vec(d.param_count(), 1.0);
        let model = Model::new(d, &params).unwrap();
        let mut blob = m.blob(&model);
        m.check(&blob)?;
        let mut buf = vec![0.0f32; d.param_count()];
        prop_assert_eq!(*load(&blob, &mut buf).unwrap().dims(), d);
        let n = cut.index(blob.len());
        prop_assert!(load(&blob[..n], &mut buf).is_err(), "truncation to {} of {} bytes accepted", n, blob.len());
        prop_assert!(Blob::parse(&blob[..n]).is_err(), "truncation to {} of {} bytes parsed", n, blob.len());
        let i = at.index(blob.len());
        blob[i] ^= 1 << bit;
        refused(&blob, i, &params)?;
    }

    #[test]
    fn any_corruption_within_four_consecutive_bytes_is_rejected(
        (d, m) in dims_and_meta(),
        seed in any::<u64>(),
        at in any::<prop::sample::Index>(),
        mask in 1u32..,
    ) {
        // CRC-32 detects every error burst of at most 32 bits, so a corrupted word anywhere (header, weights, a
        // section's frame or body, a checksum) must never load as another model.
        let mut g = common::Gen(seed);
        let params = g.vec(d.param_count(), 2.0);
        let model = Model::new(d, &params).unwrap();
        let mut blob = m.blob(&model);
        let i = at.index(blob.len() - 3);
        for (k, b) in mask.to_le_bytes().into_iter().enumerate() {
            blob[i + k] ^= b;
        }
        refused(&blob, i + mask.trailing_zeros() as usize / 8, &params)?;
    }

    #[test]
    fn log_softmax_normalises_logits_of_any_magnitude(
        mut z in prop::collection::vec(-1e30f32..1e30, 1..15),
        scale in prop_oneof![Just(1.0f32), Just(1e-20), Just(1e8)],
    ) {
        // A tied maximum: the case where a normaliser folded into m vanished (found by fuzzing the loader).
        let top = z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        z.push(top);
        let mut lp: Vec<f32> = z.iter().map(|v| v * scale).collect();
        predictor_core::math::log_softmax(&mut lp);
        prop_assume!(lp.iter().all(|x| x.is_finite()));
        let mass: f64 = lp.iter().map(|&v| f64::from(v).exp()).sum();
        prop_assert!((mass - 1.0).abs() < 1e-5, "probabilities sum to {}", mass);
    }
}
