//! What the float planner and the fixed-point one differ in: the numbers of a cooperation model and of the futures,
//! and the order of operations that combines them ([`CoopTables`]). The planner is written once over it.

use super::model::{CoopDims, CoopModel};

mod sealed {
    use super::CoopDims;

    /// The planner's arithmetic over a cooperation model ([`super::CoopTables`]): in a private module, so that only
    /// the crate implements it and only the crate's planner calls it.
    pub trait Arith {
        /// A reward in the table.
        type Reward: Copy;
        /// A future's probability.
        type Prob: Copy;
        /// A future's summed reward, the weighted sum over the futures, and their total probability.
        type Sum: Copy;
        /// What the candidates are ranked by (the larger wins).
        type Rank: Copy + PartialOrd;
        /// A plan's value.
        type Value: Copy;
        /// The empty sum.
        const ZERO: Self::Sum;
        /// The reward of an id out of range (there is none: the planner checks every id first).
        const NO_REWARD: Self::Reward;
        /// The dimensions.
        fn dims(&self) -> &CoopDims;
        /// T(s, (h, r)) and R(s, (h, r)); `None` when an id is out of range.
        fn step(&self, s: u8, h: u8, r: u8) -> Option<(u8, Self::Reward)>;
        /// Whether a probability is one the planner takes (non-negative, and finite).
        fn valid_prob(p: Self::Prob) -> bool;
        /// `den + p`, `None` when the sum is no longer finite.
        fn add_prob(den: Self::Sum, p: Self::Prob) -> Option<Self::Sum>;
        /// Whether a total probability is above zero.
        fn positive(den: Self::Sum) -> bool;
        /// `sum + r`: a future's reward one step further.
        fn add_reward(sum: Self::Sum, r: Self::Reward) -> Self::Sum;
        /// `num + p r`: the weighted sum one future further.
        fn weigh(num: Self::Sum, p: Self::Prob, r: Self::Sum) -> Self::Sum;
        /// The rank of a candidate whose weighted sum is `num`, `None` when it is not finite.
        fn rank(num: Self::Sum, den: Self::Sum) -> Option<Self::Rank>;
        /// The value of the candidate of rank `rank`.
        fn value(rank: Self::Rank, den: Self::Sum) -> Self::Value;
    }
}
pub(crate) use sealed::Arith;

/// A cooperation model as the planner uses it: [`CoopModel`] (f32 rewards, the float beams) or
/// [`crate::fixed::QCoopModel`] (Q16 rewards, the fixed-point beams' Q30 probabilities). Sealed: its arithmetic
/// is the crate's own.
pub trait CoopTables: Arith {}

impl CoopTables for CoopModel<'_> {}

/// The float planner: the module's order of floating-point operations, each candidate ranked by its value
/// `num / den`.
impl Arith for CoopModel<'_> {
    type Reward = f32;
    type Prob = f32;
    type Sum = f32;
    type Rank = f32;
    type Value = f32;
    const ZERO: f32 = 0.0;
    const NO_REWARD: f32 = 0.0;

    #[inline(always)]
    fn dims(&self) -> &CoopDims {
        CoopModel::dims(self)
    }
    #[inline(always)]
    fn step(&self, s: u8, h: u8, r: u8) -> Option<(u8, f32)> {
        CoopModel::step(self, s, h, r)
    }
    #[inline(always)]
    fn valid_prob(p: f32) -> bool {
        p.is_finite() && p >= 0.0
    }
    #[inline(always)]
    fn add_prob(den: f32, p: f32) -> Option<f32> {
        let sum = den + p;
        sum.is_finite().then_some(sum)
    }
    #[inline(always)]
    fn positive(den: f32) -> bool {
        den > 0.0
    }
    #[inline(always)]
    fn add_reward(sum: f32, r: f32) -> f32 {
        sum + r
    }
    #[inline(always)]
    fn weigh(num: f32, p: f32, r: f32) -> f32 {
        num + p * r
    }
    #[inline(always)]
    fn rank(num: f32, den: f32) -> Option<f32> {
        let v = num / den;
        v.is_finite().then_some(v)
    }
    #[inline(always)]
    fn value(rank: f32, _: f32) -> f32 {
        rank
    }
}
