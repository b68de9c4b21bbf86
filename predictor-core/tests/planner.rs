//! The expected-reward planner: hand-derived values on a tiny model, an independent f64 reference, the tie-break,
//! every error variant, the cooperation blob (round trip, every truncation and bit flip rejected), and random inputs
//! that never panic.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure

mod common;

use common::{Gen, anticipation_dims};
use predictor_core::capacity::{MAX_PLAN_CANDIDATES, MAX_PLAN_HORIZON};
use predictor_core::host::crc32;
use predictor_core::host::{COOP_HEADER_LEN, coop_blob_len, encode_coop};
use predictor_core::planner::{CoopField, expected_reward, load_coop, path_reward, plan_visit, read_coop_header};
use predictor_core::{
    Anticipator, Candidates, ContextMode, CoopDims, CoopLoadError, CoopModel, Model, PlanError, plan,
};
use proptest::prelude::*;

/// Two states, two human actions (0, 1), two robot actions (0 wait, 1 help). Entry (s, h, r) at (s*2 + h)*2 + r.
fn tiny() -> (CoopDims, Vec<u8>, Vec<f32>) {
    let dims = CoopDims { states: 2, human: 2, robot: 2, initial: 0 };
    #[rustfmt::skip]
    let next = vec![
        0, 1, // s0 h0: wait stays, help goes to s1
        0, 1, // s0 h1
        1, 0, // s1 h0
        0, 1, // s1 h1
    ];
    #[rustfmt::skip]
    let reward = vec![
        0.0, 1.0,
        0.5, -1.0,
        2.0, 0.25,
        -0.5, 3.0,
    ];
    (dims, next, reward)
}

#[test]
fn hand_derived_expected_rewards() {
    let (d, n, r) = tiny();
    let m = CoopModel::new(d, &n, &r).unwrap();
    // Beam A = (0, 1) with p 0.5, beam B = (1, 1) with p 0.25.
    // Path rewards (worked by hand from the tables):
    //   A: [0,0] 0 + 0.5 = 0.5    [0,1] 0 - 1 = -1    [1,0] 1 - 0.5 = 0.5    [1,1] 1 + 3 = 4
    //   B: [0,0] 0.5 + 0.5 = 1    [0,1] 0.5 - 1 = -0.5 [1,0] -1 - 0.5 = -1.5  [1,1] -1 + 3 = 2
    // V = (0.5 r_A + 0.25 r_B) / 0.75.
    let futures = [(vec![0u8, 1], 0.5f32), (vec![1u8, 1], 0.25f32)];
    assert_eq!(path_reward(&m, 0, &[0, 1], &[1, 1]).unwrap(), 4.0);
    assert_eq!(path_reward(&m, 0, &[1, 1], &[1, 0]).unwrap(), -1.5);
    let mut seen = Vec::new();
    let p = plan_visit(&m, 0, &futures, Candidates::All { horizon: 2 }, &mut |i, a, v| seen.push((i, a.to_vec(), v)))
        .unwrap();
    let expected = [
        (vec![0u8, 0], 0.5f32 / 0.75, 2.0 / 3.0),
        (vec![0, 1], -0.625 / 0.75, -5.0 / 6.0),
        (vec![1, 0], -0.125 / 0.75, -1.0 / 6.0),
        (vec![1, 1], 2.5 / 0.75, 10.0 / 3.0),
    ];
    assert_eq!(seen.len(), 4);
    for ((i, a, v), (ea, ev, exact)) in seen.iter().zip(&expected) {
        assert_eq!(a, ea, "candidate {i}: enumeration order");
        assert_eq!(v.to_bits(), ev.to_bits(), "candidate {i}: {v} vs {ev}");
        assert!((f64::from(*v) - exact).abs() < 1e-6);
        assert_eq!(expected_reward(&m, 0, &futures, a).unwrap().to_bits(), v.to_bits());
    }
    assert_eq!(p.actions(), &[1, 1]);
    assert_eq!(p.first(), 1);
    assert_eq!(p.candidate, 3);
    assert_eq!(p.value.to_bits(), (2.5f32 / 0.75).to_bits());
    // From state 1 the same futures: A [0,0] 2 + (s1 h1 r0: -0.5) = 1.5; the table gives a different best.
    let from1 = plan(&m, 1, &futures, Candidates::All { horizon: 2 }).unwrap();
    let refs: Vec<f64> =
        [[0u8, 0], [0, 1], [1, 0], [1, 1]].iter().map(|a| reference(&d, &n, &r, 1, &futures, a)).collect();
    let best = (0..4).fold(0, |b, i| if refs[i] > refs[b] { i } else { b });
    assert_eq!(from1.candidate, best);
    // Horizon 1 uses the first action of every future only: [0] = (0.5*0 + 0.25*0.5)/0.75, [1] = (0.5*1 - 0.25)/0.75.
    let h1 = plan(&m, 0, &futures, Candidates::All { horizon: 1 }).unwrap();
    assert_eq!(h1.actions(), &[1]);
    assert_eq!(h1.value.to_bits(), (0.25f32 / 0.75).to_bits());
}

/// The independent reference: plain f64 loops over the tables, indexed directly.
fn reference(d: &CoopDims, next: &[u8], reward: &[f32], state: u8, futures: &[(Vec<u8>, f32)], robot: &[u8]) -> f64 {
    let (v, r) = (d.human as usize, d.robot as usize);
    let mut num = 0.0f64;
    let mut den = 0.0f64;
    for (h, p) in futures {
        let mut s = state as usize;
        let mut total = 0.0f64;
        for (i, &a) in robot.iter().enumerate() {
            let k = (s * v + h[i] as usize) * r + a as usize;
            total += f64::from(reward[k]);
            s = next[k] as usize;
        }
        num += f64::from(*p) * total;
        den += f64::from(*p);
    }
    num / den
}

/// The documented f32 order, written out once more: must give the same bits as the core.
fn documented_f32(
    d: &CoopDims,
    next: &[u8],
    reward: &[f32],
    state: u8,
    futures: &[(Vec<u8>, f32)],
    robot: &[u8],
) -> f32 {
    let (v, r) = (d.human as usize, d.robot as usize);
    let (mut num, mut den) = (0.0f32, 0.0f32);
    for (_, p) in futures {
        den += *p;
    }
    for (h, p) in futures {
        let mut s = state as usize;
        let mut total = 0.0f32;
        for (i, &a) in robot.iter().enumerate() {
            let k = (s * v + h[i] as usize) * r + a as usize;
            total += reward[k];
            s = next[k] as usize;
        }
        num += *p * total;
    }
    num / den
}

fn random_coop(g: &mut Gen, states: u8, human: u8, robot: u8) -> (CoopDims, Vec<u8>, Vec<f32>) {
    let d = CoopDims { states, human, robot, initial: g.below(u64::from(states)) as u8 };
    let n = d.table_len();
    let next = (0..n).map(|_| g.below(u64::from(states)) as u8).collect();
    let reward = g.vec(n, 5.0);
    (d, next, reward)
}

fn random_futures(g: &mut Gen, k: usize, len: usize, human: u8) -> Vec<(Vec<u8>, f32)> {
    (0..k).map(|_| ((0..len).map(|_| g.below(u64::from(human)) as u8).collect(), g.f(0.5) + 0.5)).collect()
}

#[test]
fn matches_an_independent_f64_reference_and_the_documented_order_bit_for_bit() {
    let mut g = Gen(42);
    let mut compared = 0;
    for trial in 0..200 {
        let (states, human, robot) = (1 + g.below(8) as u8, 1 + g.below(12) as u8, 1 + g.below(4) as u8);
        let (d, n, r) = random_coop(&mut g, states, human, robot);
        let m = CoopModel::new(d, &n, &r).unwrap();
        let horizon = 1 + g.below(4) as usize;
        let (k, len) = (1 + g.below(11) as usize, horizon + g.below(3) as usize);
        let futures = random_futures(&mut g, k, len, human);
        let state = g.below(u64::from(states)) as u8;
        let mut values = Vec::new();
        let p =
            plan_visit(&m, state, &futures, Candidates::All { horizon }, &mut |_, a, v| values.push((a.to_vec(), v)))
                .unwrap();
        assert_eq!(values.len(), (robot as usize).pow(horizon as u32), "trial {trial}");
        for (a, v) in &values {
            let exact = reference(&d, &n, &r, state, &futures, a);
            assert!((f64::from(*v) - exact).abs() <= 1e-5 * (1.0 + exact.abs()), "trial {trial} {a:?}: {v} vs {exact}");
            assert_eq!(v.to_bits(), documented_f32(&d, &n, &r, state, &futures, a).to_bits(), "trial {trial} {a:?}");
            compared += 1;
        }
        // The plan is the first candidate with the largest value.
        let best = values.iter().map(|x| x.1).fold(f32::NEG_INFINITY, f32::max);
        let first = values.iter().position(|x| x.1 == best).unwrap();
        assert_eq!(p.candidate, first);
        assert_eq!(p.actions(), &values[first].0[..]);
        assert_eq!(p.value.to_bits(), best.to_bits());
    }
    assert!(compared > 2000, "{compared}");
}

#[test]
fn ties_go_to_the_first_candidate_in_candidate_order() {
    // One state that records whether the robot has helped: helping once earns 1, helping twice costs 5.
    let d = CoopDims { states: 2, human: 1, robot: 2, initial: 0 };
    let next = [0u8, 1, 1, 1];
    let reward = [0.0f32, 1.0, 0.0, -5.0];
    let m = CoopModel::new(d, &next, &reward).unwrap();
    let futures = [(vec![0u8, 0], 1.0f32)];
    // [0,0] = 0, [0,1] = 1, [1,0] = 1, [1,1] = -4: [0,1] and [1,0] tie; [0,1] comes first.
    let p = plan(&m, 0, &futures, Candidates::All { horizon: 2 }).unwrap();
    assert_eq!((p.actions(), p.candidate, p.value), (&[0u8, 1][..], 1, 1.0));
    // In a list, list order decides.
    let p = plan(&m, 0, &futures, Candidates::List { actions: &[1, 1, 1, 0, 0, 1], horizon: 2 }).unwrap();
    assert_eq!((p.actions(), p.candidate), (&[1u8, 0][..], 1));
    // All values equal (zero rewards): the first candidate, all waits.
    let zero = [0.0f32; 4];
    let m = CoopModel::new(d, &next, &zero).unwrap();
    let p = plan(&m, 0, &futures, Candidates::All { horizon: 2 }).unwrap();
    assert_eq!((p.actions(), p.candidate), (&[0u8, 0][..], 0));
    // -0.0 and 0.0 are equal: the first stays.
    let signed = [-0.0f32, 0.0, 0.0, 0.0];
    let m = CoopModel::new(CoopDims { states: 1, human: 1, robot: 2, initial: 0 }, &[0, 0], &signed[..2]).unwrap();
    let p = plan(&m, 0, &[(vec![0u8], 1.0f32)], Candidates::All { horizon: 1 }).unwrap();
    assert_eq!(p.candidate, 0);
}

#[test]
fn beams_of_a_real_prediction_plan_like_their_actions_and_probabilities() {
    let dims = anticipation_dims(3, 4, 5, 3, true, ContextMode::Window(2));
    let mut g = Gen(9);
    let params = g.vec(dims.param_count(), 1.0);
    let model = Model::new(dims, &params).unwrap();
    let mut a: Anticipator<'_, 2, 4, 3> = Anticipator::new(model).unwrap();
    a.step(&[0.3, -0.2, 0.9]).unwrap();
    let pred = a.predict(3, 4, None).unwrap();
    let (d, n, r) = random_coop(&mut g, 4, 3, 2);
    let m = CoopModel::new(d, &n, &r).unwrap();
    m.check_vocabulary(&dims).unwrap();
    let tuples: Vec<(Vec<u8>, f32)> = pred.beams.iter().map(|b| (b.actions.to_vec(), b.prob)).collect();
    let from_beams = plan(&m, 0, &pred.beams, Candidates::All { horizon: 3 }).unwrap();
    let from_tuples = plan(&m, 0, &tuples, Candidates::All { horizon: 3 }).unwrap();
    assert_eq!(from_beams, from_tuples);
    // The mismatch check: a cooperation model over 2 human actions for a 3-action vocabulary.
    let (d2, n2, r2) = random_coop(&mut g, 2, 2, 2);
    let m2 = CoopModel::new(d2, &n2, &r2).unwrap();
    assert_eq!(m2.check_vocabulary(&dims), Err(PlanError::VocabularyMismatch { model: 3, coop: 2 }));
}

#[test]
fn every_plan_error_is_reachable() {
    let (d, n, r) = tiny();
    let m = CoopModel::new(d, &n, &r).unwrap();
    let f = [(vec![0u8, 1], 0.5f32)];
    let all2 = Candidates::All { horizon: 2 };
    assert_eq!(plan(&m, 2, &f, all2), Err(PlanError::StateOutOfRange { state: 2, states: 2 }));
    assert_eq!(path_reward(&m, 5, &[0], &[0]), Err(PlanError::StateOutOfRange { state: 5, states: 2 }));
    for h in [0, MAX_PLAN_HORIZON + 1] {
        assert_eq!(
            plan(&m, 0, &f, Candidates::All { horizon: h }),
            Err(PlanError::HorizonOutOfRange { horizon: h, max: MAX_PLAN_HORIZON })
        );
    }
    assert_eq!(
        expected_reward(&m, 0, &f, &[]),
        Err(PlanError::HorizonOutOfRange { horizon: 0, max: MAX_PLAN_HORIZON })
    );
    let none: [(Vec<u8>, f32); 0] = [];
    assert_eq!(plan(&m, 0, &none, all2), Err(PlanError::NoFutures));
    let short = [(vec![0u8, 1], 0.5f32), (vec![1u8], 0.5)];
    assert_eq!(plan(&m, 0, &short, all2), Err(PlanError::FutureTooShort { index: 1, len: 1, horizon: 2 }));
    assert_eq!(path_reward(&m, 0, &[0], &[0, 0]), Err(PlanError::FutureTooShort { index: 0, len: 1, horizon: 2 }));
    let alien = [(vec![0u8, 1], 0.5f32), (vec![1u8, 2], 0.5)];
    assert_eq!(plan(&m, 0, &alien, all2), Err(PlanError::HumanActionOutOfRange { index: 1, action: 2, actions: 2 }));
    assert_eq!(
        path_reward(&m, 0, &[3], &[0]),
        Err(PlanError::HumanActionOutOfRange { index: 0, action: 3, actions: 2 })
    );
    // An action past the horizon is not read, so it is not an error.
    assert!(plan(&m, 0, &[(vec![0u8, 1, 9], 1.0f32)], all2).is_ok());
    assert_eq!(
        plan(&m, 0, &f, Candidates::List { actions: &[0, 1, 1, 2], horizon: 2 }),
        Err(PlanError::RobotActionOutOfRange { candidate: 1, action: 2, actions: 2 })
    );
    assert_eq!(
        path_reward(&m, 0, &[0], &[7]),
        Err(PlanError::RobotActionOutOfRange { candidate: 0, action: 7, actions: 2 })
    );
    assert_eq!(
        expected_reward(&m, 0, &f, &[0, 4]),
        Err(PlanError::RobotActionOutOfRange { candidate: 0, action: 4, actions: 2 })
    );
    for bad in [-0.1f32, f32::NAN, f32::INFINITY] {
        let b = [(vec![0u8, 1], 0.5f32), (vec![0u8, 1], bad)];
        assert_eq!(plan(&m, 0, &b, all2), Err(PlanError::BadProbability { index: 1 }), "{bad}");
    }
    // Finite probabilities whose sum overflows.
    let huge = [(vec![0u8, 1], f32::MAX), (vec![0u8, 1], f32::MAX)];
    assert_eq!(plan(&m, 0, &huge, all2), Err(PlanError::BadProbability { index: 1 }));
    let zero = [(vec![0u8, 1], 0.0f32), (vec![1u8, 1], 0.0)];
    assert_eq!(plan(&m, 0, &zero, all2), Err(PlanError::ZeroTotalProbability));
    // 8 robot actions over 3 steps: 512 candidates.
    let wide = CoopDims { states: 1, human: 1, robot: 8, initial: 0 };
    let wm = CoopModel::new(wide, &[0; 8], &[0.0; 8]).unwrap();
    let wf = [(vec![0u8; 3], 1.0f32)];
    assert_eq!(
        plan(&wm, 0, &wf, Candidates::All { horizon: 3 }),
        Err(PlanError::TooManyCandidates { count: 512, max: MAX_PLAN_CANDIDATES })
    );
    assert!(plan(&wm, 0, &wf, Candidates::All { horizon: 2 }).is_ok());
    let long = vec![0u8; 2 * (MAX_PLAN_CANDIDATES + 1)];
    assert_eq!(
        plan(&m, 0, &f, Candidates::List { actions: &long, horizon: 2 }),
        Err(PlanError::TooManyCandidates { count: MAX_PLAN_CANDIDATES + 1, max: MAX_PLAN_CANDIDATES })
    );
    for list in [&[][..], &[0, 1, 1][..]] {
        assert_eq!(
            plan(&m, 0, &f, Candidates::List { actions: list, horizon: 2 }),
            Err(PlanError::CandidateList { len: list.len(), horizon: 2 })
        );
    }
    // Rewards of f32::MAX: [0,1] and [1,0] are f32::MAX, [1,1] overflows to infinity.
    let big = CoopDims { states: 1, human: 1, robot: 2, initial: 0 };
    let bm = CoopModel::new(big, &[0, 0], &[0.0, f32::MAX]).unwrap();
    let bf = [(vec![0u8, 0], 1.0f32)];
    assert_eq!(plan(&bm, 0, &bf, Candidates::All { horizon: 2 }), Err(PlanError::NonFiniteValue { candidate: 3 }));
    assert_eq!(expected_reward(&bm, 0, &bf, &[1, 1]), Err(PlanError::NonFiniteValue { candidate: 0 }));
    let dims = anticipation_dims(2, 2, 2, 3, false, ContextMode::Streaming);
    assert_eq!(m.check_vocabulary(&dims), Err(PlanError::VocabularyMismatch { model: 3, coop: 2 }));
    let mut small = [0u8; 10];
    assert_eq!(encode_coop(&m, &mut small), Err(PlanError::BufferTooSmall { needed: coop_blob_len(&d), got: 10 }));
    // Every variant prints a message.
    assert!(PlanError::ZeroTotalProbability.to_string().contains("zero"));
}

fn blob_of(d: CoopDims, n: &[u8], r: &[f32]) -> Vec<u8> {
    let m = CoopModel::new(d, n, r).unwrap();
    let mut out = vec![0u8; coop_blob_len(&d)];
    assert_eq!(encode_coop(&m, &mut out).unwrap(), out.len());
    out
}

/// Rewrites the checksum after a deliberate edit, so the check under test is the one reached.
fn reseal(b: &mut [u8]) {
    let crc = crc32(crc32(0, &b[..16]), &b[COOP_HEADER_LEN..]);
    b[16..20].copy_from_slice(&crc.to_le_bytes());
}

#[test]
fn blob_round_trip_is_exact_and_header_is_as_documented() {
    let mut g = Gen(3);
    for (s, h, r) in [(1u8, 1u8, 1u8), (2, 2, 2), (9, 11, 3), (64, 16, 8)] {
        let (d, n, rw) = random_coop(&mut g, s, h, r);
        let b = blob_of(d, &n, &rw);
        assert_eq!(&b[0..4], b"ANTC");
        assert_eq!(u16::from_le_bytes([b[4], b[5]]), 1);
        assert_eq!(b[6..10], [d.states, d.human, d.robot, d.initial]);
        assert_eq!(u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize, b.len() - COOP_HEADER_LEN);
        assert_eq!(read_coop_header(&b).unwrap(), d);
        let (mut nb, mut rb) = (vec![0u8; d.table_len() + 5], vec![0.0f32; d.table_len() + 2]);
        let m = load_coop(&b, &mut nb, &mut rb).unwrap();
        assert_eq!(*m.dims(), d);
        assert_eq!(m.next_table(), &n[..]);
        assert_eq!(
            m.reward_table().iter().map(|x| x.to_bits()).collect::<Vec<_>>(),
            rw.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
    }
}

#[test]
fn every_coop_load_error_is_reachable() {
    let (d, n, r) = tiny();
    let good = blob_of(d, &n, &r);
    let (mut nb, mut rb) = (vec![0u8; 64], vec![0.0f32; 64]);
    let mut load = |b: &[u8]| load_coop(b, &mut nb, &mut rb).map(|m| *m.dims());
    assert_eq!(load(&good[..7]), Err(CoopLoadError::Truncated { needed: COOP_HEADER_LEN, got: 7 }));
    assert_eq!(
        load(&good[..good.len() - 1]),
        Err(CoopLoadError::Truncated { needed: good.len(), got: good.len() - 1 })
    );
    let edit = |at: usize, v: u8| {
        let mut b = good.clone();
        b[at] = v;
        reseal(&mut b);
        b
    };
    let mut b = good.clone();
    b[1] = b'X';
    assert_eq!(load(&b), Err(CoopLoadError::BadMagic));
    assert_eq!(load(&edit(4, 7)), Err(CoopLoadError::UnsupportedVersion(7)));
    let mut b = good.clone();
    b[COOP_HEADER_LEN + 3] ^= 0x10;
    assert!(matches!(load(&b), Err(CoopLoadError::Checksum { .. })));
    assert_eq!(load(&edit(11, 1)), Err(CoopLoadError::Reserved(0x0100)));
    for (at, field) in [(6, CoopField::States), (7, CoopField::HumanActions), (8, CoopField::RobotActions)] {
        assert_eq!(load(&edit(at, 0)), Err(CoopLoadError::ZeroDimension(field)));
    }
    for (at, field, cap) in
        [(6, CoopField::States, 64), (7, CoopField::HumanActions, 16), (8, CoopField::RobotActions, 8)]
    {
        assert_eq!(load(&edit(at, 200)), Err(CoopLoadError::DimensionTooLarge { field, value: 200, capacity: cap }));
    }
    assert_eq!(load(&edit(9, 2)), Err(CoopLoadError::InitialState { state: 2, states: 2 }));
    // The payload's transition count (first varint) disagrees with the dimensions.
    assert_eq!(load(&edit(COOP_HEADER_LEN, 5)), Err(CoopLoadError::TableLength { expected: 8, got: 5 }));
    // The reward count (varint after the 8 transitions).
    assert_eq!(load(&edit(COOP_HEADER_LEN + 9, 9)), Err(CoopLoadError::TableLength { expected: 8, got: 9 }));
    // A varint that never ends.
    let mut b = good.clone();
    for x in &mut b[COOP_HEADER_LEN..] {
        *x = 0xFF;
    }
    reseal(&mut b);
    assert_eq!(load(&b), Err(CoopLoadError::Payload));
    // The payload ends inside the reward table (payload length shortened, checksum redone).
    let mut b = good[..good.len() - 4].to_vec();
    let len = (b.len() - COOP_HEADER_LEN) as u32;
    b[12..16].copy_from_slice(&len.to_le_bytes());
    reseal(&mut b);
    assert_eq!(load(&b), Err(CoopLoadError::Payload));
    assert_eq!(load(&edit(COOP_HEADER_LEN + 1 + 3, 2)), Err(CoopLoadError::NextState { index: 3, state: 2 }));
    let mut b = good.clone();
    let at = COOP_HEADER_LEN + 1 + 8 + 1 + 4 * 6;
    b[at..at + 4].copy_from_slice(&f32::INFINITY.to_le_bytes());
    reseal(&mut b);
    assert_eq!(load(&b), Err(CoopLoadError::NonFiniteReward { index: 6 }));
    let mut b = good.clone();
    b.push(0);
    assert_eq!(load(&b), Err(CoopLoadError::TrailingBytes));
    // Trailing bytes inside the announced payload.
    let mut b = good.clone();
    b.push(0);
    let len = (b.len() - COOP_HEADER_LEN) as u32;
    b[12..16].copy_from_slice(&len.to_le_bytes());
    reseal(&mut b);
    assert_eq!(load(&b), Err(CoopLoadError::TrailingBytes));
    let (mut tiny_n, mut tiny_r) = (vec![0u8; 3], vec![0.0f32; 64]);
    assert_eq!(
        load_coop(&good, &mut tiny_n, &mut tiny_r).map(|m| *m.dims()),
        Err(CoopLoadError::BufferTooSmall { needed: 8, got: 3 })
    );
    // CoopModel::new checks the same things on tables given directly.
    assert_eq!(CoopModel::new(d, &n[1..], &r).err(), Some(CoopLoadError::TableLength { expected: 8, got: 7 }));
    assert_eq!(CoopModel::new(d, &n, &r[..7]).err(), Some(CoopLoadError::TableLength { expected: 8, got: 7 }));
    let mut nan = r.clone();
    nan[2] = f32::NAN;
    assert_eq!(CoopModel::new(d, &n, &nan).err(), Some(CoopLoadError::NonFiniteReward { index: 2 }));
    assert!(CoopLoadError::Payload.to_string().contains("tables"));
}

#[test]
fn every_truncation_and_single_bit_flip_is_rejected() {
    let (d, n, r) = tiny();
    let good = blob_of(d, &n, &r);
    let (mut nb, mut rb) = (vec![0u8; 4096], vec![0.0f32; 4096]);
    for len in 0..good.len() {
        assert!(load_coop(&good[..len], &mut nb, &mut rb).is_err(), "truncation to {len} accepted");
    }
    for byte in 0..good.len() {
        for bit in 0..8 {
            let mut b = good.clone();
            b[byte] ^= 1 << bit;
            assert!(load_coop(&b, &mut nb, &mut rb).is_err(), "flip of byte {byte} bit {bit} accepted");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn random_inputs_never_panic_and_the_plan_is_the_best_visited(
        seed in any::<u64>(),
        states in 0u8..10,
        human in 0u8..20,
        robot in 0u8..10,
        state in 0u8..12,
        horizon in 0usize..10,
        k in 0usize..6,
        len in 0usize..10,
        list in prop::option::of(prop::collection::vec(0u8..10, 0..20)),
        probs in prop::collection::vec(prop_oneof![Just(0.0f32), Just(-1.0), Just(f32::NAN), 0.0f32..1.0, Just(f32::MAX)], 6),
        reward_scale in prop_oneof![Just(1.0f32), Just(1e38)],
    ) {
        let mut g = Gen(seed);
        let d = CoopDims { states, human, robot, initial: state.min(states.saturating_sub(1)) };
        let mut n: Vec<u8> = (0..d.table_len()).map(|_| g.below(u64::from(states.max(1))) as u8).collect();
        if seed % 8 == 0 && !n.is_empty() {
            n[0] = states; // one transition out of range: rejected
        }
        let r = g.vec(d.table_len(), reward_scale);
        let Ok(m) = CoopModel::new(d, &n, &r) else { return Ok(()) };
        // The blob of every valid random model round-trips.
        let mut blob = vec![0u8; coop_blob_len(&d)];
        encode_coop(&m, &mut blob).unwrap();
        let (mut nb, mut rb) = (vec![0u8; d.table_len()], vec![0.0f32; d.table_len()]);
        prop_assert_eq!(load_coop(&blob, &mut nb, &mut rb).unwrap(), m);
        let futures: Vec<(Vec<u8>, f32)> =
            (0..k).map(|i| ((0..len).map(|_| g.below(u64::from(human) + 2) as u8).collect(), probs[i])).collect();
        let candidates = match &list {
            Some(l) => Candidates::List { actions: l, horizon },
            None => Candidates::All { horizon },
        };
        let mut best = f32::NEG_INFINITY;
        let mut count = 0;
        match plan_visit(&m, state, &futures, candidates, &mut |_, a, v| {
            assert_eq!(a.len(), horizon);
            best = best.max(v);
            count += 1;
        }) {
            Ok(p) => {
                prop_assert!(p.value.is_finite());
                prop_assert_eq!(p.value, best);
                prop_assert_eq!(p.actions().len(), horizon);
                prop_assert!(p.candidate < count);
            }
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }

    #[test]
    fn arbitrary_bytes_never_panic_the_coop_loader(bytes in prop::collection::vec(any::<u8>(), 0..120)) {
        let (mut nb, mut rb) = (vec![0u8; 256], vec![0.0f32; 256]);
        let _ = load_coop(&bytes, &mut nb, &mut rb);
    }
}
