//! Expected-reward planning on integers: [`crate::planner`]'s formula, candidates and tie-break over the fixed-point
//! beams (Q16 log-probabilities, Q30 probabilities) and a cooperation model with Q16 rewards. The planner is
//! [`crate::plan`] itself, over a [`QCoopModel`]; this is its arithmetic.
//!
//! For a robot sequence A, per beam k in step order `r_k = R_1 + ... + R_H` (Q16, exact in i64), then in beam order
//! `num(A) = p_1 r_1 + p_2 r_2 + ...` (Q46, i64, saturating) and `den = p_1 + p_2 + ...` (Q30). `den` is the same
//! for every candidate, so the best candidate is the one with the largest `num` (the first one on ties: the float
//! planner's tie-break), found without a division; its value `num / den` (Q16, the quotient truncated toward zero)
//! is computed once. Integer arithmetic is exact, so every target agrees bit for bit; no float operation runs.

use crate::planner::blob::load_tables;
use crate::planner::{Arith, CoopDims, CoopLoadError, CoopTables, PlanOf};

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
        let i = self.dims.index(s, h, r)?;
        Some((*self.next.get(i)?, *self.reward.get(i)?))
    }
}

/// The fixed-point planner's choice: its value in Q16.
pub type QPlan = PlanOf<i32>;

impl CoopTables for QCoopModel<'_> {}

/// The fixed-point planner: exact integer sums, the candidates ranked by `num` (the same order as `num / den`,
/// without a division), the value `num / den` computed once for the chosen one.
impl Arith for QCoopModel<'_> {
    type Reward = i32;
    type Prob = i32;
    type Sum = i64;
    type Rank = i64;
    type Value = i32;
    const ZERO: i64 = 0;
    const NO_REWARD: i32 = 0;

    #[inline(always)]
    fn dims(&self) -> &CoopDims {
        QCoopModel::dims(self)
    }
    #[inline(always)]
    fn step(&self, s: u8, h: u8, r: u8) -> Option<(u8, i32)> {
        QCoopModel::step(self, s, h, r)
    }
    #[inline(always)]
    fn valid_prob(p: i32) -> bool {
        p >= 0
    }
    #[inline(always)]
    fn add_prob(den: i64, p: i32) -> Option<i64> {
        // Each probability is below 2^31, so the sum of 2^32 of them fits: more futures than a 32-bit target can
        // address (a checked addition costs RV32 five instructions a future).
        Some(den + i64::from(p))
    }
    #[inline(always)]
    fn positive(den: i64) -> bool {
        den > 0
    }
    #[inline(always)]
    fn add_reward(sum: i64, r: i32) -> i64 {
        sum + i64::from(r)
    }
    #[inline(always)]
    fn weigh(num: i64, p: i32, r: i64) -> i64 {
        num.saturating_add(r.saturating_mul(i64::from(p)))
    }
    #[inline(always)]
    fn rank(num: i64, _: i64) -> Option<i64> {
        Some(num)
    }
    #[inline(always)]
    fn value(num: i64, den: i64) -> i32 {
        (num / den).clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32
    }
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
