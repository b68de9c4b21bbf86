//! Expected-reward planning on integers: [`crate::planner`]'s formula, candidates and tie-break over the fixed-point
//! beams (Q16 log-probabilities, Q30 probabilities) and a cooperation model with Q16 rewards.
//!
//! For a robot sequence A, per beam k in step order `r_k = R_1 + ... + R_H` (Q16, exact in i64), then in beam order
//! `num(A) = p_1 r_1 + p_2 r_2 + ...` (Q46, i64, saturating) and `den = p_1 + p_2 + ...` (Q30). `den` is the same
//! for every candidate, so the best candidate is the one with the largest `num` (the first one on ties: the float
//! planner's tie-break), found without a division; its value `num / den` (Q16, the quotient truncated toward zero)
//! is computed once. Integer arithmetic is exact, so every target agrees bit for bit; no float operation runs.

use crate::capacity::MAX_PLAN_HORIZON;
use crate::planner::blob::load_tables;
use crate::planner::{Candidates, CoopDims, CoopLoadError, PlanError, check_request, choose};
use crate::prediction::Beam;

/// A validated cooperation model with rewards in Q16 (`round(R * 2^16)`), over borrowed tables laid out as
/// [`crate::planner::CoopModel`]'s: index `(s * V + h) * R + r`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct QCoopModel<'a> {
    dims: CoopDims,
    next: &'a [u8],
    reward: &'a [i32],
}

impl<'a> QCoopModel<'a> {
    /// Checks the dimensions, the table lengths (exactly S x V x R each) and every next state.
    pub fn new(dims: CoopDims, next: &'a [u8], reward: &'a [i32]) -> Result<Self, CoopLoadError> {
        crate::planner::model::check_tables(&dims, next, reward.len())?;
        Ok(QCoopModel { dims, next, reward })
    }

    /// The dimensions.
    pub fn dims(&self) -> &CoopDims {
        &self.dims
    }

    /// T(s, (h, r)) and R(s, (h, r)) in Q16; `None` when an id is out of range.
    pub fn step(&self, s: u8, h: u8, r: u8) -> Option<(u8, i32)> {
        let d = &self.dims;
        if s >= d.states || h >= d.human || r >= d.robot {
            return None;
        }
        let i = (usize::from(s) * usize::from(d.human) + usize::from(h)) * usize::from(d.robot) + usize::from(r);
        Some((*self.next.get(i)?, *self.reward.get(i)?))
    }
}

/// The chosen robot sequence of the fixed-point planner.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct QPlan {
    actions: [u8; MAX_PLAN_HORIZON],
    len: u8,
    /// Its beam-weighted expected reward, Q16.
    pub value: i32,
    /// Its index in the candidate order.
    pub candidate: usize,
}

impl QPlan {
    /// The robot actions, H of them.
    pub fn actions(&self) -> &[u8] {
        self.actions.get(..usize::from(self.len)).unwrap_or(&[])
    }

    /// The first action: what the robot does now.
    pub fn first(&self) -> u8 {
        self.actions.first().copied().unwrap_or(0)
    }
}

/// The best candidate over the fixed-point beams from `state` (the module's order; tie-break as the float planner).
pub fn plan<const N: usize>(
    model: &QCoopModel<'_>,
    state: u8,
    beams: &[Beam<N, i32>],
    candidates: Candidates<'_>,
) -> Result<QPlan, PlanError> {
    let d = *model.dims();
    let count = check_request(&d, state, candidates)?;
    let horizon = candidates.horizon();
    if beams.is_empty() {
        return Err(PlanError::NoFutures);
    }
    let mut den = 0i64;
    for (index, b) in beams.iter().enumerate() {
        if b.prob < 0 {
            return Err(PlanError::BadProbability { index });
        }
        if b.actions.len() < horizon {
            return Err(PlanError::FutureTooShort { index, len: b.actions.len(), horizon });
        }
        if let Some(&action) = b.actions.iter().take(horizon).find(|&&a| a >= d.human) {
            return Err(PlanError::HumanActionOutOfRange { index, action, actions: d.human });
        }
        den += i64::from(b.prob);
    }
    if den <= 0 {
        return Err(PlanError::ZeroTotalProbability);
    }
    let (actions, candidate, num) = choose(d.robot, candidates, count, |_, seq| {
        let mut num = 0i64;
        for b in beams {
            let mut s = state;
            let mut r = 0i64;
            for (&h, &a) in b.actions.iter().zip(seq) {
                let (next, reward) = model.step(s, h, a).unwrap_or((s, 0));
                r += i64::from(reward);
                s = next;
            }
            num = num.saturating_add(r.saturating_mul(i64::from(b.prob)));
        }
        Ok(num)
    })?;
    let value = (num / den).clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32;
    Ok(QPlan { actions, len: horizon as u8, value, candidate })
}

/// Loads a blob for the fixed-point planner: the same blob as [`crate::planner::load_coop`], its rewards converted to
/// Q16 (`round(x 2^16)`, ties away from zero, by integer operations only) into the caller's `reward` table.
pub fn load_coop_q16<'a>(
    blob: &[u8],
    next: &'a mut [u8],
    reward: &'a mut [i32],
) -> Result<QCoopModel<'a>, CoopLoadError> {
    let (dims, next, reward) = load_tables(blob, next, reward)?;
    QCoopModel::new(dims, next, reward)
}
