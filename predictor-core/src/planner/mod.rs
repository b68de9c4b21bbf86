//! Expected-reward planning over the predicted futures (Schydlo et al., ICRA 2018, Eq. 3-4).
//!
//! A finite *cooperation model* ([`CoopModel`]) describes the shared task: world states S, the human actions (the
//! anticipation model's vocabulary, ids as the model's), robot actions, a transition T(S, (a_H, a_R)) -> S' and a
//! reward R(S, (a_H, a_R)). Given the predicted futures (the K beams of a [`crate::Prediction`], each a sequence of
//! human actions b^k with probability p(b^k)) and a start state S_1, the value of a robot action sequence
//! A = (A_1, ..., A_H) is the beam-weighted expected reward
//!
//! ```text
//! V(A) = sum_k p(b^k) [ sum_{i=1..H} R(S_i^k, (b_i^k, A_i)) ] / sum_k p(b^k),   S_1^k = S_1,  S_{i+1}^k = T(S_i^k, (b_i^k, A_i))
//! ```
//!
//! over the first H actions of every future. [`plan`] evaluates every candidate and returns the best, its value and
//! its first action, which the robot executes before planning again after the next prediction (receding horizon).
//!
//! # END
//! When the anticipation model has END (its last action id), END is a human action like any other here: once a
//! beam has ended, every later action of it is END (beam search makes END absorbing), so the cooperation model says
//! what the robot's actions are worth, and where the world goes, after the person has finished. The host's file
//! format gives END its own entries (by default: the state stays, reward 0).
//!
//! # Candidates
//! [`Candidates::All`] enumerates every robot sequence of the horizon, R^H of them (at most
//! [`MAX_PLAN_CANDIDATES`]), in lexicographic order of the action ids (the first action most significant: 0 0 .. 0,
//! 0 0 .. 1, ...). [`Candidates::List`] evaluates a given list of sequences in list order.
//!
//! # Tie-break
//! The candidate with the larger value wins; on equal values the one that comes first in the candidate order (so
//! with [`Candidates::All`] the lexicographically smallest sequence; give the most cautious robot action id 0).
//! Values are finite (checked), so the comparison is total; `-0.0` and `0.0` are equal.
//!
//! # Order of floating-point operations
//! One order, the same on every target (no fused multiply-add; Rust never contracts `a * b + c`):
//! - per future k, in step order: `r_k = ((0 + R_1) + R_2) + ... + R_H`;
//! - in future order: `num = ((0 + p_1 * r_1) + p_2 * r_2) + ...` (each product rounded, then added) and
//!   `den = ((0 + p_1) + p_2) + ...`;
//! - `V = num / den`.
//!
//! Nothing else is computed in floating point, so host, Cortex-M4F and RV32 give the same bits.
//!
//! # Number systems
//! The planner is written once over [`CoopTables`]: over a [`CoopModel`] and f32 futures it is the float planner
//! above; over a [`crate::fixed::QCoopModel`] and the fixed-point beams it runs on integers (Q16 rewards, Q30
//! probabilities, exact sums), whose order of operations `fixed/plan.rs` documents.

pub(crate) mod blob;
mod error;
pub(crate) mod model;
mod tables;

pub use blob::{COOP_FORMAT_VERSION, COOP_MAGIC, load_coop, read_coop_header};
pub use error::{CoopField, CoopLoadError, PlanError};
pub use model::{CoopDims, CoopModel};
pub(crate) use tables::Arith;
pub use tables::CoopTables;

use crate::capacity::{MAX_PLAN_CANDIDATES, MAX_PLAN_HORIZON};
use crate::prediction::{Beam, Score};

/// A predicted future: human actions and their probability (`P`: f32 on the float path, Q30 `i32` on the
/// fixed-point one).
pub trait WeightedFuture<P = f32> {
    /// The human actions, one per step.
    fn actions(&self) -> &[u8];
    /// The probability (any non-negative finite weight: the planner normalises by the sum).
    fn prob(&self) -> P;
}

impl<const N: usize, S: Score> WeightedFuture<S> for Beam<N, S> {
    fn actions(&self) -> &[u8] {
        &self.actions
    }
    fn prob(&self) -> S {
        self.prob
    }
}

impl<A: AsRef<[u8]>> WeightedFuture for (A, f32) {
    fn actions(&self) -> &[u8] {
        self.0.as_ref()
    }
    fn prob(&self) -> f32 {
        self.1
    }
}

/// The robot sequences to choose from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Candidates<'c> {
    /// Every sequence of `horizon` robot actions (R^H, at most [`MAX_PLAN_CANDIDATES`]), lexicographically.
    All {
        /// Plan horizon H.
        horizon: usize,
    },
    /// The given sequences, `horizon` actions each, one after the other in `actions`.
    List {
        /// The sequences, concatenated.
        actions: &'c [u8],
        /// Plan horizon H.
        horizon: usize,
    },
}

impl Candidates<'_> {
    /// The plan horizon H.
    pub fn horizon(&self) -> usize {
        match *self {
            Candidates::All { horizon } | Candidates::List { horizon, .. } => horizon,
        }
    }

    /// Number of candidates for a model with `robot` robot actions (checks horizon, list shape and capacity).
    pub fn count(&self, robot: u8) -> Result<usize, PlanError> {
        let horizon = self.horizon();
        if horizon == 0 || horizon > MAX_PLAN_HORIZON {
            return Err(PlanError::HorizonOutOfRange { horizon, max: MAX_PLAN_HORIZON });
        }
        let count = match *self {
            Candidates::All { .. } => {
                let mut n = 1usize;
                for _ in 0..horizon {
                    n = n.saturating_mul(usize::from(robot));
                }
                n
            }
            Candidates::List { actions, .. } => {
                if actions.is_empty() || actions.len() % horizon != 0 {
                    return Err(PlanError::CandidateList { len: actions.len(), horizon });
                }
                actions.len() / horizon
            }
        };
        if count > MAX_PLAN_CANDIDATES {
            return Err(PlanError::TooManyCandidates { count, max: MAX_PLAN_CANDIDATES });
        }
        Ok(count)
    }
}

/// The chosen robot sequence, with its value `V` (f32, or Q16 `i32` on the fixed-point path).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlanOf<V> {
    actions: [u8; MAX_PLAN_HORIZON],
    len: u8,
    /// Its beam-weighted expected reward.
    pub value: V,
    /// Its index in the candidate order.
    pub candidate: usize,
}

/// The float planner's choice.
pub type Plan = PlanOf<f32>;

impl<V> PlanOf<V> {
    /// The robot actions, H of them.
    pub fn actions(&self) -> &[u8] {
        self.actions.get(..usize::from(self.len)).unwrap_or(&[])
    }

    /// The first action: what the robot does now (receding horizon).
    pub fn first(&self) -> u8 {
        self.actions.first().copied().unwrap_or(0)
    }
}

/// Summed reward of one human sequence against one robot sequence from `state`: `((0 + R_1) + R_2) + ...` over
/// the robot sequence's length (the human sequence may be longer; its first actions are used).
pub fn path_reward(model: &CoopModel<'_>, state: u8, human: &[u8], robot: &[u8]) -> Result<f32, PlanError> {
    let d = model.dims();
    if state >= d.states {
        return Err(PlanError::StateOutOfRange { state, states: d.states });
    }
    if human.len() < robot.len() {
        return Err(PlanError::FutureTooShort { index: 0, len: human.len(), horizon: robot.len() });
    }
    let mut s = state;
    let mut total = 0.0f32;
    for (&h, &r) in human.iter().zip(robot) {
        if h >= d.human {
            return Err(PlanError::HumanActionOutOfRange { index: 0, action: h, actions: d.human });
        }
        if r >= d.robot {
            return Err(PlanError::RobotActionOutOfRange { candidate: 0, action: r, actions: d.robot });
        }
        let (next, reward) = model.step(s, h, r).unwrap_or((s, 0.0));
        total += reward;
        s = next;
    }
    Ok(total)
}

/// Checks the futures against the model and the horizon and returns their total probability (in future order).
fn check_futures<M: CoopTables, F: WeightedFuture<M::Prob>>(
    model: &M,
    futures: &[F],
    horizon: usize,
) -> Result<M::Sum, PlanError> {
    if futures.is_empty() {
        return Err(PlanError::NoFutures);
    }
    let human = model.dims().human;
    let mut den = M::ZERO;
    for (index, f) in futures.iter().enumerate() {
        let p = f.prob();
        if !M::valid_prob(p) {
            return Err(PlanError::BadProbability { index });
        }
        let actions = f.actions();
        if actions.len() < horizon {
            return Err(PlanError::FutureTooShort { index, len: actions.len(), horizon });
        }
        if let Some(&action) = actions.iter().take(horizon).find(|&&a| a >= human) {
            return Err(PlanError::HumanActionOutOfRange { index, action, actions: human });
        }
        den = M::add_prob(den, p).ok_or(PlanError::BadProbability { index })?;
    }
    if !M::positive(den) {
        return Err(PlanError::ZeroTotalProbability);
    }
    Ok(den)
}

/// The rank of the robot sequence `robot` over checked futures (every id in range), in the order of operations of
/// the model's number system; `None` when it is not finite.
fn rank_of<M: CoopTables, F: WeightedFuture<M::Prob>>(
    model: &M,
    state: u8,
    futures: &[F],
    robot: &[u8],
    den: M::Sum,
) -> Option<M::Rank> {
    let mut num = M::ZERO;
    for f in futures {
        let mut s = state;
        let mut r = M::ZERO;
        for (&h, &a) in f.actions().iter().zip(robot) {
            let (next, reward) = model.step(s, h, a).unwrap_or((s, M::NO_REWARD));
            r = M::add_reward(r, reward);
            s = next;
        }
        num = M::weigh(num, f.prob(), r);
    }
    M::rank(num, den)
}

/// The beam-weighted expected reward of one robot sequence (the module's formula, in the order of operations of the
/// model's number system).
pub fn expected_reward<M: CoopTables, F: WeightedFuture<M::Prob>>(
    model: &M,
    state: u8,
    futures: &[F],
    robot: &[u8],
) -> Result<M::Value, PlanError> {
    let d = model.dims();
    if state >= d.states {
        return Err(PlanError::StateOutOfRange { state, states: d.states });
    }
    let list = Candidates::List { actions: robot, horizon: robot.len() };
    list.count(d.robot)?;
    if let Some(&action) = robot.iter().find(|&&a| a >= d.robot) {
        return Err(PlanError::RobotActionOutOfRange { candidate: 0, action, actions: d.robot });
    }
    let den = check_futures(model, futures, robot.len())?;
    let rank = rank_of(model, state, futures, robot, den).ok_or(PlanError::NonFiniteValue { candidate: 0 })?;
    Ok(M::value(rank, den))
}

/// The best candidate over the futures from `state` (tie-break in the module docs): the float planner over a
/// [`CoopModel`] and f32 futures, the fixed-point one over a [`crate::fixed::QCoopModel`] and its beams.
pub fn plan<M: CoopTables, F: WeightedFuture<M::Prob>>(
    model: &M,
    state: u8,
    futures: &[F],
    candidates: Candidates<'_>,
) -> Result<PlanOf<M::Value>, PlanError> {
    plan_with(model, state, futures, candidates, |_, _, _| {})
}

/// [`plan`] on the float path, calling `visit(index, actions, value)` for every candidate in candidate order.
pub fn plan_visit<F: WeightedFuture>(
    model: &CoopModel<'_>,
    state: u8,
    futures: &[F],
    candidates: Candidates<'_>,
    visit: &mut dyn FnMut(usize, &[u8], f32),
) -> Result<Plan, PlanError> {
    plan_with(model, state, futures, candidates, |i, a, v| visit(i, a, v))
}

/// [`plan`], calling `visit(index, actions, rank)` for every candidate in candidate order.
#[inline(always)]
fn plan_with<M: CoopTables, F: WeightedFuture<M::Prob>>(
    model: &M,
    state: u8,
    futures: &[F],
    candidates: Candidates<'_>,
    mut visit: impl FnMut(usize, &[u8], M::Rank),
) -> Result<PlanOf<M::Value>, PlanError> {
    let d = *model.dims();
    let count = check_request(&d, state, candidates)?;
    let horizon = candidates.horizon();
    let den = check_futures(model, futures, horizon)?;
    let (actions, candidate, rank) = choose(d.robot, candidates, count, |index, seq| {
        let rank = rank_of(model, state, futures, seq, den).ok_or(PlanError::NonFiniteValue { candidate: index })?;
        visit(index, seq, rank);
        Ok(rank)
    })?;
    Ok(PlanOf { actions, len: horizon as u8, value: M::value(rank, den), candidate })
}

/// Checks a state and a candidate set against a cooperation model's dimensions; returns the candidate count.
fn check_request(dims: &CoopDims, state: u8, candidates: Candidates<'_>) -> Result<usize, PlanError> {
    if state >= dims.states {
        return Err(PlanError::StateOutOfRange { state, states: dims.states });
    }
    let count = candidates.count(dims.robot)?;
    let horizon = candidates.horizon();
    if let Candidates::List { actions, .. } = candidates
        && let Some((i, &action)) = actions.iter().enumerate().find(|(_, a)| **a >= dims.robot)
    {
        // (`count` has refused a zero horizon; `checked_div` keeps the division's panic path out of the code.)
        return Err(PlanError::RobotActionOutOfRange {
            candidate: i.checked_div(horizon).unwrap_or(0),
            action,
            actions: dims.robot,
        });
    }
    Ok(count)
}

/// Walks the `count` candidates in candidate order, scoring each with `value`, and returns the first one with the
/// largest score (the module's tie-break), its index and its score.
fn choose<V: PartialOrd + Copy>(
    robot: u8,
    candidates: Candidates<'_>,
    count: usize,
    mut value: impl FnMut(usize, &[u8]) -> Result<V, PlanError>,
) -> Result<([u8; MAX_PLAN_HORIZON], usize, V), PlanError> {
    let horizon = candidates.horizon();
    let mut current = [0u8; MAX_PLAN_HORIZON];
    let mut best: Option<([u8; MAX_PLAN_HORIZON], usize, V)> = None;
    for index in 0..count {
        let seq: &[u8] = match candidates {
            Candidates::All { .. } => current.get(..horizon).unwrap_or(&[]),
            Candidates::List { actions, .. } => actions.get(index * horizon..(index + 1) * horizon).unwrap_or(&[]),
        };
        let v = value(index, seq)?;
        if best.as_ref().is_none_or(|b| v > b.2) {
            let mut actions = [0u8; MAX_PLAN_HORIZON];
            if let Some(dst) = actions.get_mut(..horizon) {
                dst.copy_from_slice(seq);
            }
            best = Some((actions, index, v));
        }
        if let Candidates::All { .. } = candidates {
            // Next sequence in lexicographic order: the last action is the least significant digit.
            for digit in current.iter_mut().take(horizon).rev() {
                *digit += 1;
                if *digit < robot {
                    break;
                }
                *digit = 0;
            }
        }
    }
    best.ok_or(PlanError::CandidateList { len: 0, horizon })
}
