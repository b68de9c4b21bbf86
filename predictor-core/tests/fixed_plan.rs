#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)]
//! The fixed-point planner against a plain i128 reference of its formula, against the float planner on models whose
//! rewards and probabilities both paths represent exactly, by hand, and on every error.

use heapless::Vec as HVec;
use predictor_core::Beam;
use predictor_core::fixed::{QCoopModel, QPlan};
use predictor_core::plan;
use predictor_core::planner::{self, Candidates, CoopDims, CoopModel, PlanError};

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

fn beam(actions: &[u8], prob: i32) -> Beam<8, i32> {
    Beam { actions: HVec::from_slice(actions).unwrap(), log_prob: 0, prob }
}

/// The reference: every candidate of the horizon in lexicographic order, num in i128, first maximum, value = num/den.
fn reference(
    dims: CoopDims,
    next: &[u8],
    reward: &[i32],
    state: u8,
    beams: &[Beam<8, i32>],
    horizon: usize,
) -> (Vec<u8>, i32) {
    let (v, r) = (usize::from(dims.human), usize::from(dims.robot));
    let count = r.pow(horizon as u32);
    let den: i128 = beams.iter().map(|b| i128::from(b.prob)).sum();
    let mut best: Option<(Vec<u8>, i128)> = None;
    for c in 0..count {
        // Candidate c in base R, most significant action first.
        let seq: Vec<u8> = (0..horizon).map(|i| ((c / r.pow((horizon - 1 - i) as u32)) % r) as u8).collect();
        let mut num = 0i128;
        for b in beams {
            let mut s = usize::from(state);
            let mut total = 0i128;
            for (i, &a) in seq.iter().enumerate() {
                let idx = (s * v + usize::from(b.actions[i])) * r + usize::from(a);
                total += i128::from(reward[idx]);
                s = usize::from(next[idx]);
            }
            num += total * i128::from(b.prob);
        }
        if best.as_ref().is_none_or(|(_, n)| num > *n) {
            best = Some((seq, num));
        }
    }
    let (seq, num) = best.unwrap();
    (seq, (num / den) as i32)
}

#[test]
fn matches_an_independent_reference_on_random_models() {
    let mut rng = Rng(0x1234_5678_9abc_def1);
    for _ in 0..300 {
        let dims = CoopDims {
            states: 1 + rng.below(5) as u8,
            human: 2 + rng.below(10) as u8,
            robot: 1 + rng.below(4) as u8,
            initial: 0,
        };
        let n = dims.table_len();
        let next: Vec<u8> = (0..n).map(|_| rng.below(u64::from(dims.states)) as u8).collect();
        let reward: Vec<i32> = (0..n).map(|_| (rng.below(1 << 22) as i32) - (1 << 21)).collect();
        let model = QCoopModel::new(dims, &next, &reward).unwrap();
        let horizon = 1 + rng.below(3) as usize;
        let k = 1 + rng.below(11) as usize;
        let beams: Vec<Beam<8, i32>> = (0..k)
            .map(|_| {
                let acts: Vec<u8> = (0..horizon).map(|_| rng.below(u64::from(dims.human)) as u8).collect();
                beam(&acts, rng.below(1 << 30) as i32 + 1)
            })
            .collect();
        let state = rng.below(u64::from(dims.states)) as u8;
        let got: QPlan = plan(&model, state, &beams, Candidates::All { horizon }).unwrap();
        let (seq, value) = reference(dims, &next, &reward, state, &beams, horizon);
        assert_eq!(got.actions(), &seq[..]);
        assert_eq!(got.value, value);
        assert_eq!(got.first(), seq[0]);
    }
}

/// Rewards that are multiples of 2^-4 and probabilities that are multiples of 2^-8: both planners compute exactly, so
/// they choose the same plan and report the same value.
#[test]
fn agrees_with_the_float_planner_where_both_are_exact() {
    let mut rng = Rng(99);
    for _ in 0..200 {
        let dims = CoopDims { states: 3, human: 4, robot: 3, initial: 0 };
        let n = dims.table_len();
        let next: Vec<u8> = (0..n).map(|_| rng.below(3) as u8).collect();
        let sixteenths: Vec<i32> = (0..n).map(|_| rng.below(161) as i32 - 80).collect();
        let rf: Vec<f32> = sixteenths.iter().map(|&q| q as f32 / 16.0).collect();
        let rq: Vec<i32> = sixteenths.iter().map(|&q| q << 12).collect();
        let fm = CoopModel::new(dims, &next, &rf).unwrap();
        let qm = QCoopModel::new(dims, &next, &rq).unwrap();
        let beams_q: Vec<Beam<8, i32>> = (0..4)
            .map(|_| {
                let acts = [rng.below(4) as u8, rng.below(4) as u8];
                beam(&acts, (rng.below(64) as i32 + 1) << 22)
            })
            .collect();
        let beams_f: Vec<(Vec<u8>, f32)> =
            beams_q.iter().map(|b| (b.actions.to_vec(), b.prob as f32 / 1073741824.0)).collect();
        let q = plan(&qm, 1, &beams_q, Candidates::All { horizon: 2 }).unwrap();
        let f = planner::plan(&fm, 1, &beams_f, Candidates::All { horizon: 2 }).unwrap();
        assert_eq!(q.actions(), f.actions());
        assert_eq!(q.candidate, f.candidate);
        // The float value is exact here up to one rounding of the final division; the fixed one truncates in Q16.
        assert!((f64::from(q.value) / 65536.0 - f64::from(f.value)).abs() <= 1.0 / 65536.0);
    }
}

/// One state, two human actions (0: reach, 1: rest), two robot actions (0: wait, 1: fetch): fetching pays 3 when the
/// person reaches and costs 1 otherwise; waiting is worth 0. The plan follows the predicted futures.
#[test]
fn the_plan_follows_the_prediction_by_hand() {
    let dims = CoopDims { states: 1, human: 2, robot: 2, initial: 0 };
    let next = [0u8; 4];
    // index (h * 2 + r): (reach, wait) 0, (reach, fetch) 3, (rest, wait) 0, (rest, fetch) -1.
    let reward = [0, 3 << 16, 0, -(1 << 16)];
    let m = QCoopModel::new(dims, &next, &reward).unwrap();
    let h1 = Candidates::All { horizon: 1 };
    // P(reach) = 0.5: 0.5 * 3 - 0.5 = 1 > 0: fetch, value 1.0.
    let p = plan(&m, 0, &[beam(&[0], 1 << 29), beam(&[1], 1 << 29)], h1).unwrap();
    assert_eq!((p.first(), p.value), (1, 1 << 16));
    // P(reach) = 0.2: 0.6 - 0.8 < 0: wait, value 0.
    let p = plan(&m, 0, &[beam(&[0], 2 << 27), beam(&[1], 8 << 27)], h1).unwrap();
    assert_eq!((p.first(), p.value), (0, 0));
    // P(reach) = 0.25 exactly: 0.75 - 0.75 = 0, a tie: the first candidate (wait) wins.
    let p = plan(&m, 0, &[beam(&[0], 1 << 28), beam(&[1], 3 << 28)], h1).unwrap();
    assert_eq!((p.first(), p.value, p.candidate), (0, 0, 0));
}

#[test]
fn every_error_is_reported() {
    let dims = CoopDims { states: 2, human: 3, robot: 2, initial: 0 };
    let next = [0u8; 12];
    let reward = [0i32; 12];
    let m = QCoopModel::new(dims, &next, &reward).unwrap();
    let ok = [beam(&[0, 1], 1 << 29)];
    let h2 = Candidates::All { horizon: 2 };
    assert_eq!(plan(&m, 2, &ok, h2).unwrap_err(), PlanError::StateOutOfRange { state: 2, states: 2 });
    assert_eq!(plan::<_, Beam<8, i32>>(&m, 0, &[], h2).unwrap_err(), PlanError::NoFutures);
    assert_eq!(plan(&m, 0, &[beam(&[0, 1], 0)], h2).unwrap_err(), PlanError::ZeroTotalProbability);
    assert_eq!(plan(&m, 0, &[beam(&[0, 1], -1)], h2).unwrap_err(), PlanError::BadProbability { index: 0 });
    assert_eq!(
        plan(&m, 0, &[beam(&[0], 1)], h2).unwrap_err(),
        PlanError::FutureTooShort { index: 0, len: 1, horizon: 2 }
    );
    assert_eq!(
        plan(&m, 0, &[beam(&[0, 3], 1)], h2).unwrap_err(),
        PlanError::HumanActionOutOfRange { index: 0, action: 3, actions: 3 }
    );
    let list = Candidates::List { actions: &[0, 1, 1, 2], horizon: 2 };
    assert_eq!(
        plan(&m, 0, &ok, list).unwrap_err(),
        PlanError::RobotActionOutOfRange { candidate: 1, action: 2, actions: 2 }
    );
    assert!(matches!(plan(&m, 0, &ok, Candidates::All { horizon: 0 }), Err(PlanError::HorizonOutOfRange { .. })));
    assert_eq!(
        QCoopModel::new(dims, &next[..11], &reward).unwrap_err(),
        predictor_core::planner::CoopLoadError::TableLength { expected: 12, got: 11 }
    );
    let mut bad = next;
    bad[5] = 2;
    assert_eq!(
        QCoopModel::new(dims, &bad, &reward).unwrap_err(),
        predictor_core::planner::CoopLoadError::NextState { index: 5, state: 2 }
    );
    // A candidate list is evaluated in list order and a tie keeps the first.
    let p = plan(&m, 0, &ok, Candidates::List { actions: &[1, 1, 0, 0], horizon: 2 }).unwrap();
    assert_eq!((p.actions(), p.candidate), (&[1u8, 1][..], 0));
}
