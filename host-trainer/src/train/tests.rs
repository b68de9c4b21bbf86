//! Tests of the training module: gradient checks on every parameter tensor of both models, learnable problems,
//! determinism, bit-identical resumption, and agreement with predictor-core's inference.

use predictor_core::{Activation, ContextMode, DecoderStart, Dims, ModelKind};

use super::net::{AnticipationWork, Feed, IntentionWork, Net};
use super::*;
use crate::data::{Dataset, Sequence};
use crate::rng::Rng;

/// A random data set: sequences of segments of labels (2..=6 frames each), features = a label-dependent mean plus
/// noise.
pub(crate) fn random_dataset(seed: u64, n_seq: usize, lens: (usize, usize), f: usize, labels: usize) -> Dataset {
    let mut rng = Rng::new(seed);
    let means: Vec<f32> = (0..labels * f).map(|_| rng.normal() as f32).collect();
    let sequences = (0..n_seq)
        .map(|i| {
            let len = lens.0 + rng.below(lens.1 - lens.0 + 1);
            let mut labels_v = Vec::with_capacity(len);
            let mut y = rng.below(labels) as u16;
            while labels_v.len() < len {
                let d = 2 + rng.below(5);
                for _ in 0..d.min(len - labels_v.len()) {
                    labels_v.push(y);
                }
                y = ((usize::from(y) + 1 + rng.below(labels - 1)) % labels) as u16;
            }
            let features = labels_v
                .iter()
                .flat_map(|&y| (0..f).map(move |j| (usize::from(y), j)))
                .map(|(y, j)| means[y * f + j] + 0.5 * rng.normal() as f32)
                .collect();
            Sequence { id: format!("s{i}"), group: None, features, labels: labels_v, observed: None }
        })
        .collect();
    Dataset {
        name: "random".into(),
        step: crate::data::Step::frames(5.0),
        feature_names: (0..f).map(|j| format!("f{j}")).collect(),
        label_names: (0..labels).map(|l| format!("a{l}")).collect(),
        sequences,
    }
}

fn block_names(l: &predictor_core::model::Layout) -> Vec<(&'static str, (usize, usize))> {
    l.blocks().to_vec()
}

/// Fourth-order central differences (step 1e-4, truncation error ~1e-16) on every parameter against the
/// analytic gradient; every non-empty tensor must have a non-zero gradient and every entry must agree to 1e-6
/// relative (plus 1e-10 absolute, the differences' rounding error).
fn check_gradient(
    layout: &predictor_core::model::Layout,
    p: &mut [f64],
    grad: &[f64],
    mut loss: impl FnMut(&[f64]) -> f64,
) {
    const EPS: f64 = 1e-4;
    let mut checked = 0;
    for (name, (a, b)) in block_names(layout) {
        if a == b {
            continue;
        }
        let norm: f64 = grad[a..b].iter().map(|g| g * g).sum::<f64>().sqrt();
        assert!(norm > 1e-6, "{name}: zero gradient");
        let mut worst = 0.0f64;
        for i in a..b {
            let x = p[i];
            let mut at = |d: f64| {
                p[i] = x + d;
                loss(p)
            };
            let num = (8.0 * (at(EPS) - at(-EPS)) - (at(2.0 * EPS) - at(-2.0 * EPS))) / (12.0 * EPS);
            p[i] = x;
            let err = (num - grad[i]).abs();
            let scale = num.abs().max(grad[i].abs());
            assert!(err <= 1e-6 * scale + 1e-10, "{name}[{}]: numeric {num:e}, analytic {:e}", i - a, grad[i]);
            if scale > 1e-4 {
                worst = worst.max(err / scale);
            }
            checked += 1;
        }
        assert!(worst < 1e-6, "{name}: relative error {worst:e}");
        eprintln!("{name}: worst relative error {worst:.1e}");
    }
    assert_eq!(checked, layout.total);
}

fn tiny_dims(kind: ModelKind, act: Activation, start: DecoderStart) -> Dims {
    let ant = kind == ModelKind::Anticipation;
    Dims {
        kind,
        features: 3,
        embed: 4,
        hidden: 3,
        vocab: if ant { 4 } else { 3 },
        activation: act,
        has_end: ant,
        decoder_start: if ant { start } else { DecoderStart::StartToken },
        context: if ant { ContextMode::Window(2) } else { ContextMode::Streaming },
    }
}

fn random_params(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = Rng::new(seed);
    (0..n).map(|_| rng.next_f64() * 1.6 - 0.8).collect()
}

fn fixed_mask(mask: &mut [f64], seed: u64) {
    let mut rng = Rng::new(seed);
    for m in mask {
        *m = if rng.next_f32() < 0.3 { 0.0 } else { 1.0 / 0.7 };
    }
}

fn gradcheck_anticipation(act: Activation, start: DecoderStart, feed: Feed, dropout: bool) {
    let ds = random_dataset(11, 4, (4, 7), 3, 3);
    let dims = tiny_dims(ModelKind::Anticipation, act, start);
    let win = Windows::build(&ds, &[0, 1, 2, 3], 2, 3);
    // A batch that includes each sequence's last window (targets padded with END).
    let mut ids: Vec<usize> = vec![0, 1];
    let mut at = 0;
    for &(_, n) in &win.counts {
        at += n;
        ids.push(at - 1);
    }
    assert!(ids.iter().any(|&i| win.target(i).contains(&3)), "the batch must include END padding");
    let mut work = AnticipationWork::<f64>::new(Net::new(&dims), 2, 3);
    work.load(&ds, &win, &ids);
    if dropout {
        work.emb.dropout = true;
        fixed_mask(&mut work.emb.mask, 5);
    }
    let mut rng = Rng::new(8);
    work.uniforms.iter_mut().for_each(|u| *u = rng.next_f32());
    let mut p = random_params(dims.param_count(), 3);
    work.forward(&p, feed);
    let mut grad = vec![0.0; p.len()];
    work.backward(&p, &mut grad);
    check_gradient(&dims.layout(), &mut p, &grad, |q| work.forward(q, feed));
}

#[test]
fn gradient_check_anticipation_every_tensor() {
    for act in [Activation::Relu, Activation::Tanh, Activation::Identity] {
        gradcheck_anticipation(act, DecoderStart::StartToken, Feed::Teacher, false);
    }
    gradcheck_anticipation(Activation::Relu, DecoderStart::StartToken, Feed::Teacher, true);
    gradcheck_anticipation(Activation::Tanh, DecoderStart::LastObserved, Feed::Teacher, true);
}

/// Free-running: the argmax that picks the next input is piecewise constant, so its gradient is zero and the
/// finite differences (which do not flip any argmax at this step size) agree with the analytic gradient that
/// treats the fed tokens as constants.
#[test]
fn gradient_check_anticipation_free_running_and_scheduled() {
    gradcheck_anticipation(Activation::Tanh, DecoderStart::StartToken, Feed::Free, false);
    gradcheck_anticipation(Activation::Relu, DecoderStart::LastObserved, Feed::Free, true);
    gradcheck_anticipation(Activation::Tanh, DecoderStart::StartToken, Feed::Scheduled(0.5), true);
}

fn gradcheck_intention(act: Activation, dropout: bool) {
    let mut ds = random_dataset(12, 4, (6, 6), 3, 3);
    // Ragged batch with a tie and a one-frame sequence.
    for (s, len) in ds.sequences.iter_mut().zip([5usize, 3, 3, 1]) {
        s.labels.truncate(len);
        s.features.truncate(len * 3);
    }
    let dims = tiny_dims(ModelKind::Intention, act, DecoderStart::StartToken);
    let mut work = IntentionWork::<f64>::new(Net::new(&dims));
    work.load(&ds, [1, 0, 3, 2]);
    assert_eq!(work.rows(), 12);
    if dropout {
        work.emb.dropout = true;
        fixed_mask(&mut work.emb.mask, 6);
    }
    let mut p = random_params(dims.param_count(), 4);
    work.forward(&p);
    let mut grad = vec![0.0; p.len()];
    work.backward(&p, &mut grad);
    check_gradient(&dims.layout(), &mut p, &grad, |q| work.forward(q));
}

#[test]
fn gradient_check_intention_every_tensor() {
    for act in [Activation::Relu, Activation::Tanh, Activation::Identity] {
        gradcheck_intention(act, false);
    }
    gradcheck_intention(Activation::Tanh, true);
}

/// The intention loss is the mean over sequences of the mean per-frame cross-entropy: check it by hand with a
/// single-frame forward per prefix length.
#[test]
fn intention_loss_is_the_mean_of_sequence_means() {
    let ds = random_dataset(13, 3, (2, 5), 3, 3);
    let dims = tiny_dims(ModelKind::Intention, Activation::Tanh, DecoderStart::StartToken);
    let p = random_params(dims.param_count(), 9);
    let mut work = IntentionWork::<f64>::new(Net::new(&dims));
    work.load(&ds, [0, 1, 2]);
    let batch = work.forward(&p);
    let mut each = 0.0;
    for s in 0..3 {
        let mut one = IntentionWork::<f64>::new(Net::new(&dims));
        one.load(&ds, [s]);
        let l = one.forward(&p);
        // Per-frame cross-entropies recomputed from the probabilities.
        let len = ds.sequences[s].len();
        let manual: f64 =
            (0..len).map(|t| -one.frame_probs(0, t)[usize::from(ds.sequences[s].labels[t])].ln()).sum::<f64>()
                / len as f64;
        assert!((l - manual).abs() < 1e-12);
        each += l / 3.0;
    }
    assert!((batch - each).abs() < 1e-12, "{batch} vs {each}");
}

/// Frames that carry their label (one-hot) and how many frames remain (one-hot, capped): with labels that cycle
/// every frame, every target of every window is a deterministic function of the last frame.
fn deterministic_dataset(n_seq: usize, labels: usize, horizon: usize) -> Dataset {
    let mut rng = Rng::new(99);
    let f = labels + horizon + 1;
    let sequences = (0..n_seq)
        .map(|i| {
            let len = 6 + rng.below(10);
            let first = rng.below(labels);
            let ys: Vec<u16> = (0..len).map(|t| ((first + t) % labels) as u16).collect();
            let mut features = vec![0.0f32; len * f];
            for (t, &y) in ys.iter().enumerate() {
                features[t * f + usize::from(y)] = 1.0;
                features[t * f + labels + (len - 1 - t).min(horizon)] = 1.0;
            }
            Sequence { id: format!("d{i}"), group: None, features, labels: ys, observed: None }
        })
        .collect();
    Dataset {
        name: "deterministic".into(),
        step: crate::data::Step::Segment,
        feature_names: (0..f).map(|j| format!("f{j}")).collect(),
        label_names: (0..labels).map(|l| format!("a{l}")).collect(),
        sequences,
    }
}

#[test]
fn learns_a_deterministic_problem_to_full_accuracy() {
    let ds = deterministic_dataset(30, 4, 4);
    let seqs: Vec<usize> = (0..30).collect();
    let cfg = TrainConfig {
        embed: 16,
        hidden: 16,
        dropout: 0.0,
        horizon: 4,
        lr: 1e-2,
        max_epochs: 150,
        patience: 0,
        val_fraction: 0.0,
        ..TrainConfig::default()
    };
    let model = train_anticipation(&ds, &seqs, &cfg, &mut |_| {}).expect("training runs");
    let first = model.history[0].train_loss;
    let eval = evaluate(&model.dims, &model.params, &ds, &seqs, &cfg).expect("evaluates");
    assert_eq!(eval.accuracy, 1.0, "accuracy {eval:?}");
    assert!(eval.loss < 0.05 * first && eval.loss < 0.2, "loss {} (first epoch {first})", eval.loss);
    // Free-running decoding is then right too.
    let free = evaluate(&model.dims, &model.params, &ds, &seqs, &TrainConfig { val_free_running: true, ..cfg })
        .expect("evaluates");
    assert_eq!(free.accuracy, 1.0);
}

#[test]
fn intention_model_learns_sequence_labels() {
    // One intention per sequence, readable (noisily) from every frame.
    let mut ds = random_dataset(21, 40, (8, 20), 6, 3);
    for seq in &mut ds.sequences {
        let y = seq.labels[0];
        seq.labels.iter_mut().for_each(|l| *l = y);
        for t in 0..seq.len() {
            seq.features[t * 6 + usize::from(y)] += 2.0;
        }
    }
    let seqs: Vec<usize> = (0..40).collect();
    let cfg = TrainConfig { embed: 16, hidden: 12, batch: 8, lr: 5e-3, max_epochs: 40, ..TrainConfig::default() };
    let model = train_intention(&ds, &seqs, &cfg, &mut |_| {}).expect("training runs");
    assert_eq!(model.dims.kind, ModelKind::Intention);
    assert_eq!(model.dims.context, ContextMode::Streaming);
    let h = &model.history;
    assert!(h.last().unwrap().train_loss < 0.5 * h[0].train_loss, "{:?}", h.last());
    let eval = evaluate(&model.dims, &model.params, &ds, &seqs, &cfg).unwrap();
    assert!(eval.accuracy > 0.95, "{eval:?}");
}

#[test]
fn loss_decreases_and_early_stopping_keeps_the_best() {
    let ds = random_dataset(5, 40, (15, 40), 8, 5);
    let seqs: Vec<usize> = (0..40).collect();
    let cfg = TrainConfig { embed: 16, hidden: 12, max_epochs: 25, patience: 3, lr: 5e-3, ..TrainConfig::default() };
    let mut seen = Vec::new();
    let model = train_anticipation(&ds, &seqs, &cfg, &mut |s| seen.push(s.epoch)).expect("training runs");
    let h = &model.history;
    assert_eq!(seen, (1..=h.len()).collect::<Vec<_>>());
    assert!(h[h.len() - 1].train_loss < 0.8 * h[0].train_loss, "{h:?}");
    let vals: Vec<f64> = h.iter().map(|s| s.val_loss.expect("validation")).collect();
    assert!(vals[model.best_epoch - 1] < vals[0]);
    let best = vals.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(vals[model.best_epoch - 1], best);
    // Early stopping: either it ran out of epochs, or `patience` epochs followed the best.
    assert!(h.len() == 25 || h.len() == model.best_epoch + 3, "{} epochs, best {}", h.len(), model.best_epoch);
    // The kept parameters are the best epoch's: their validation loss is the recorded one.
    let (_, val) = split_validation(&seqs, cfg.val_fraction, cfg.seed);
    assert_eq!(val.len(), 6);
    let again = validation_loss(&model.dims, &model.params, &ds, &val, &cfg).unwrap();
    assert!((again - best).abs() < 1e-9, "{again} vs {best}");
    assert_eq!(model.dims.context, ContextMode::Window(3));
    assert!(model.dims.has_end);
    assert_eq!(model.dims.vocab, 6);
    assert_eq!(model.params.len(), model.dims.param_count());
}

#[test]
fn same_seed_gives_identical_bits_whatever_the_threads() {
    let ds = random_dataset(6, 20, (10, 25), 6, 4);
    let seqs: Vec<usize> = (0..20).collect();
    let cfg = TrainConfig {
        embed: 12,
        hidden: 8,
        max_epochs: 4,
        decoder_input: DecoderInput::ScheduledSampling { per_epoch: 0.3 },
        ..TrainConfig::default()
    };
    let a = train_anticipation(&ds, &seqs, &cfg, &mut |_| {}).unwrap();
    let b = train_anticipation(&ds, &seqs, &TrainConfig { threads: 2, ..cfg.clone() }, &mut |_| {}).unwrap();
    let bits = |p: &[f32]| p.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&a.params), bits(&b.params));
    assert_eq!(a.best_epoch, b.best_epoch);
    let c = train_anticipation(&ds, &seqs, &TrainConfig { seed: 1, ..cfg }, &mut |_| {}).unwrap();
    assert_ne!(bits(&a.params), bits(&c.params));
}

/// One Adam step from the same initialisation and batch: with `pytorch_bias_pair` both LSTM biases move twice as far
/// (Adam's first step is `lr * g / (|g| + eps)` per entry, so about `lr` without the pair and `2 lr` with it), for
/// both models, and every other parameter moves exactly as without it; the paired run is deterministic too.
#[test]
fn pytorch_bias_pair_doubles_the_lstm_bias_step() {
    let ds = random_dataset(8, 6, (8, 12), 5, 3);
    let seqs: Vec<usize> = (0..6).collect();
    let cfg = TrainConfig {
        embed: 6,
        hidden: 4,
        max_epochs: 1,
        batch: 1000,
        val_fraction: 0.0,
        clip: None,
        dropout: 0.0,
        lr: 1e-3,
        ..TrainConfig::default()
    };
    let paired = TrainConfig { pytorch_bias_pair: true, ..cfg.clone() };
    for kind in [ModelKind::Anticipation, ModelKind::Intention] {
        let run = |c: &TrainConfig| {
            let mut t = Trainer::new(kind, &ds, &seqs, c).unwrap();
            let init = t.params().to_vec();
            t.run(&mut |_| {});
            assert_eq!(t.history()[0].iterations, 1, "one batch, one step");
            (init, t.into_model())
        };
        let (init, plain) = run(&cfg);
        let (init2, pair) = run(&paired);
        assert_eq!(init, init2);
        assert_eq!(pair.params, run(&paired).1.params);
        let l = plain.dims.layout();
        let biases = [l.enc_b, l.dec_b];
        let mut checked = 0;
        for (name, (a, b)) in block_names(&l) {
            let entries = init[a..b].iter().zip(&plain.params[a..b]).zip(&pair.params[a..b]);
            for (j, ((&p0, &p1), &p2)) in entries.enumerate() {
                let (d1, d2) = (p1 - p0, p2 - p0);
                if biases.contains(&(a, b)) {
                    // Entries with a vanishing gradient move less than lr; the others by about lr, and twice that.
                    if d1.abs() > 0.5e-3 {
                        assert!((d2 - 2.0 * d1).abs() < 1e-6, "{kind:?} {name}[{j}]: {d1} then {d2}");
                        checked += 1;
                    }
                } else {
                    assert_eq!(d1.to_bits(), d2.to_bits(), "{kind:?} {name}[{j}]");
                }
            }
        }
        let n_bias = biases.iter().map(|&(a, b)| b - a).sum::<usize>();
        assert!(checked > n_bias / 2, "{kind:?}: {checked} of {n_bias} bias entries checked");
    }
}

fn temp_path(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("host-trainer-{}-{name}", std::process::id()))
}

#[test]
fn resumed_run_is_bit_identical() {
    let ds = random_dataset(7, 20, (10, 25), 6, 4);
    let seqs: Vec<usize> = (0..20).collect();
    for kind in [ModelKind::Anticipation, ModelKind::Intention] {
        let cfg = TrainConfig { embed: 12, hidden: 8, max_epochs: 6, batch: 16, ..TrainConfig::default() };
        let mut straight = Trainer::new(kind, &ds, &seqs, &cfg).unwrap();
        straight.run(&mut |_| {});
        let straight = straight.into_model();
        assert_eq!(straight.history.len(), 6);
        assert_eq!(straight.resumed_from, None);

        let mut first = Trainer::new(kind, &ds, &seqs, &cfg).unwrap();
        for _ in 0..3 {
            first.run_epoch().unwrap();
        }
        let path = temp_path(&format!("{kind:?}.ckpt"));
        first.checkpoint().save(&path).unwrap();
        drop(first);
        let ckpt = Checkpoint::load(&path).unwrap();
        assert_eq!(ckpt.epoch, 3);
        assert_eq!(ckpt.kind(), kind);
        let mut resumed = Trainer::resume(&ds, &seqs, &cfg, &ckpt).unwrap();
        resumed.run(&mut |_| {});
        let resumed = resumed.into_model();
        assert_eq!(resumed.resumed_from, Some(3));
        let bits = |p: &[f32]| p.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&straight.params), bits(&resumed.params), "{kind:?}");
        assert_eq!(straight.best_epoch, resumed.best_epoch);
        let losses = |m: &TrainedModel| m.history.iter().map(|s| (s.train_loss, s.val_loss)).collect::<Vec<_>>();
        assert_eq!(losses(&straight), losses(&resumed));

        // Another seed's run refuses the checkpoint.
        let other = TrainConfig { seed: 5, ..cfg.clone() };
        assert!(matches!(Trainer::resume(&ds, &seqs, &other, &ckpt), Err(TrainError::Checkpoint { .. })));
        // The file-based driver resumes too (3 epochs done, 3 to go) and leaves no temporary file.
        let resumed2 = train_resumable(kind, &ds, &seqs, &cfg, &path, &mut |_| {}).unwrap();
        assert_eq!(bits(&straight.params), bits(&resumed2.params));
        assert_eq!(resumed2.resumed_from, Some(3));
        assert!(!path.with_file_name(format!("{}.tmp", path.file_name().unwrap().to_string_lossy())).exists());
        std::fs::remove_file(&path).unwrap();
        assert!(matches!(Checkpoint::from_bytes(b"garbage"), Err(TrainError::Checkpoint { .. })));
    }
}

#[test]
fn resumable_runs_refuse_damaged_checkpoints_naming_them_and_ignore_leftover_temporaries() {
    let ds = random_dataset(9, 8, (6, 10), 3, 3);
    let seqs: Vec<usize> = (0..8).collect();
    let cfg = TrainConfig { embed: 4, hidden: 4, max_epochs: 2, batch: 8, ..TrainConfig::default() };
    let kind = ModelKind::Intention;
    let path = temp_path("damaged.ckpt");
    let tmp = Checkpoint::temporary_path(&path);
    let _ = std::fs::remove_file(&path);

    // A leftover temporary file of a killed run, no checkpoint: a fresh run, which replaces the leftover.
    std::fs::write(&tmp, b"HTCKPT\0\x02 the start of a checkpoint a killed run was writing").unwrap();
    let fresh = train_resumable(kind, &ds, &seqs, &cfg, &path, &mut |_| {}).unwrap();
    assert_eq!(fresh.resumed_from, None);
    assert!(!tmp.exists());
    let saved = std::fs::read(&path).unwrap();
    assert_eq!(Checkpoint::load(&path).unwrap().epoch, 2);

    // Complete: resuming runs no epoch and says where it resumed from.
    let more = train_resumable(kind, &ds, &seqs, &cfg, &path, &mut |_| panic!("no epoch is left")).unwrap();
    assert_eq!(more.resumed_from, Some(2));
    assert_eq!(more.params, fresh.params);

    // Damaged (first byte, last byte, a middle one): refused, the message starting with the file.
    for i in [0, saved.len() / 2, saved.len() - 1] {
        let mut bad = saved.clone();
        bad[i] ^= 0x04;
        std::fs::write(&path, &bad).unwrap();
        let e = train_resumable(kind, &ds, &seqs, &cfg, &path, &mut |_| {}).unwrap_err();
        assert!(matches!(&e, TrainError::Checkpoint { path: Some(p), .. } if *p == path), "{e}");
        assert!(e.to_string().starts_with(&format!("{}: checkpoint: ", path.display())), "{e}");
    }
    // Another run's, or the other model kind's: refused naming the file too.
    std::fs::write(&path, &saved).unwrap();
    let other = TrainConfig { seed: 99, ..cfg.clone() };
    let e = train_resumable(kind, &ds, &seqs, &other, &path, &mut |_| {}).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}: checkpoint: the checkpoint belongs to another run", path.display())), "{e}");
    let e = train_resumable(ModelKind::Anticipation, &ds, &seqs, &cfg, &path, &mut |_| {}).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}: checkpoint: the checkpoint is of the Intention model", path.display())), "{e}");
    // Larger than any checkpoint of this model: refused before it is read.
    let n = cfg.intention_dims(3, 3).param_count();
    let f = std::fs::File::options().append(true).open(&path).unwrap();
    f.set_len(Checkpoint::max_len(n) + 1).unwrap();
    drop(f);
    let e = train_resumable(kind, &ds, &seqs, &cfg, &path, &mut |_| {}).unwrap_err().to_string();
    assert!(e.starts_with(&format!("{}: checkpoint: the file is", path.display())), "{e}");
    std::fs::remove_file(&path).unwrap();
    assert!(matches!(
        train_resumable(kind, &ds, &seqs, &cfg, std::path::Path::new("-"), &mut |_| {}),
        Err(TrainError::InvalidConfig(_))
    ));
}

#[test]
fn rejects_bad_inputs() {
    let ds = random_dataset(8, 3, (5, 6), 3, 3);
    let cfg = TrainConfig::default();
    assert!(matches!(train_anticipation(&ds, &[7], &cfg, &mut |_| {}), Err(TrainError::InvalidData(_))));
    let bad = TrainConfig { dropout: 1.0, ..cfg.clone() };
    assert!(matches!(train_anticipation(&ds, &[0], &bad, &mut |_| {}), Err(TrainError::InvalidConfig(_))));
    let long = TrainConfig { window: 10, val_fraction: 0.0, ..cfg };
    assert!(matches!(train_anticipation(&ds, &[0, 1], &long, &mut |_| {}), Err(TrainError::NoTrainingExamples)));
}

/// Large sizes beyond the controller's capacities train (H = 100, E = 128).
#[test]
fn supports_sizes_beyond_the_controller() {
    let ds = random_dataset(9, 6, (10, 15), 8, 3);
    let seqs: Vec<usize> = (0..6).collect();
    let cfg = TrainConfig { embed: 128, hidden: 100, max_epochs: 2, ..TrainConfig::default() };
    let model = train_anticipation(&ds, &seqs, &cfg, &mut |_| {}).unwrap();
    assert_eq!(model.params.len(), model.dims.param_count());
    assert!(model.params.iter().all(|x| x.is_finite()));
    assert!(model.dims.validate().is_err());
}

/// The trainer's forward pass and predictor-core's inference give the same probabilities.
#[test]
fn forward_matches_predictor_core() {
    use predictor_core::capacity::MAX_VOCAB;
    use predictor_core::host::{decoder_step, first_input};
    use predictor_core::{Encoder, IntentionTracker, Model};

    let ds = random_dataset(10, 8, (6, 14), 5, 3);
    let seqs: Vec<usize> = (0..8).collect();
    for start in [DecoderStart::StartToken, DecoderStart::LastObserved] {
        let cfg = TrainConfig {
            embed: 8,
            hidden: 6,
            horizon: 5,
            max_epochs: 3,
            activation: Activation::Tanh,
            decoder_start: start,
            ..TrainConfig::default()
        };
        let trained = train_anticipation(&ds, &seqs, &cfg, &mut |_| {}).unwrap();
        let model = Model::new(trained.dims, &trained.params).expect("valid for the core");
        let win = Windows::build(&ds, &seqs, 3, 5);
        let ids: Vec<usize> = (0..win.len()).collect();
        for feed in [Feed::Teacher, Feed::Free] {
            let mut work = AnticipationWork::<f32>::new(Net::new(&trained.dims), 3, 5);
            work.load(&ds, &win, &ids);
            work.forward(&trained.params, feed);
            let mut worst = 0.0f32;
            for (k, &id) in ids.iter().enumerate() {
                let mut enc: Encoder<'_, 3> = Encoder::new(model).unwrap();
                for t in 0..3 {
                    enc.step(win.frame(&ds, id, t)).unwrap();
                }
                let mut state = enc.context().unwrap();
                let mut input = first_input(&model, Some(win.last_observed(&ds, id) as u8)).unwrap();
                let mut lp = [0.0f32; MAX_VOCAB];
                for s in 0..5 {
                    decoder_step(&model, input, &mut state, &mut lp);
                    let ours = work.step_probs(k, s);
                    for (a, &b) in ours.iter().zip(&lp[..4]) {
                        worst = worst.max((a - b.exp()).abs());
                    }
                    input = match feed {
                        Feed::Free => predictor_core::host::argmax(&lp[..4]).unwrap(),
                        _ => usize::from(win.target(id)[s]),
                    };
                }
            }
            assert!(worst < 1e-5, "{start:?} {feed:?}: max difference {worst:e}");
            eprintln!("anticipation {start:?} {feed:?}: max probability difference {worst:.1e}");
        }
    }

    let cfg = TrainConfig { embed: 8, hidden: 6, max_epochs: 3, batch: 4, ..TrainConfig::default() };
    let trained = train_intention(&ds, &seqs, &cfg, &mut |_| {}).unwrap();
    let model = Model::new(trained.dims, &trained.params).expect("valid for the core");
    let mut work = IntentionWork::<f32>::new(Net::new(&trained.dims));
    work.load(&ds, seqs.iter().copied());
    work.forward(&trained.params);
    // The batch is ordered by decreasing length, ties in the given order.
    let mut order: Vec<usize> = seqs.clone();
    order.sort_by(|&a, &b| ds.sequences[b].len().cmp(&ds.sequences[a].len()));
    let mut worst = 0.0f32;
    for (k, &s) in order.iter().enumerate() {
        let mut tracker: IntentionTracker<'_, 1> = IntentionTracker::new(model).unwrap();
        for t in 0..ds.sequences[s].len() {
            let core = tracker.step(ds.sequences[s].frame(t, 5)).unwrap();
            for (a, b) in work.frame_probs(k, t).iter().zip(core) {
                worst = worst.max((a - b).abs());
            }
        }
    }
    assert!(worst < 1e-5, "intention: max difference {worst:e}");
    eprintln!("intention: max probability difference {worst:.1e}");
}

/// Epoch time of the default configuration on `cad120_like` data (4 subjects x 10 activities x 2 repetitions:
/// about 1 900 windows, F = 32, V = 11). Run with
/// `cargo test -p host-trainer --release --lib train::tests::epoch_time -- --ignored --nocapture`.
#[test]
#[ignore = "timing, run by hand"]
fn epoch_time() {
    use crate::data::synth::{Cad120LikeConfig, cad120_like};
    let ds = cad120_like(&Cad120LikeConfig { repetitions: 2, ..Cad120LikeConfig::default() });
    let seqs: Vec<usize> = (0..ds.sequences.len()).collect();
    let windows = count_windows(&ds, &seqs, 3);
    let median = |m: &TrainedModel| {
        let mut s: Vec<f64> = m.history.iter().map(|s| s.seconds).collect();
        s.sort_by(f64::total_cmp);
        (s[s.len() / 2] * 1e3, s[0] * 1e3)
    };
    let cfg = TrainConfig { max_epochs: 40, patience: 0, val_fraction: 0.0, ..TrainConfig::default() };
    let model = train_anticipation(&ds, &seqs, &cfg, &mut |_| {}).unwrap();
    let (med, min) = median(&model);
    println!(
        "{windows} training windows: median {med:.2} ms/epoch (min {min:.2}); loss {:.3} -> {:.3}",
        model.history[0].train_loss,
        model.history[model.history.len() - 1].train_loss
    );
    let cfg = TrainConfig { max_epochs: 40, patience: 0, ..TrainConfig::default() };
    let model = train_anticipation(&ds, &seqs, &cfg, &mut |_| {}).unwrap();
    let (med, min) = median(&model);
    println!("15 % validation split: median {med:.2} ms/epoch (min {min:.2}), training and validation");
}
