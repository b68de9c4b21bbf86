//! The finite cooperation model: world states, human and robot actions, transition and reward tables.
//!
//! Both tables are dense and flat, one entry per (state, human action, robot action), at index
//! `(s * V + h) * R + r` (S states, V human actions, R robot actions): `next[i]` is the state T(s, (h, r)) leads
//! to, `reward[i]` is R(s, (h, r)). The tables live in caller-provided buffers; [`CoopModel`] borrows them.

use super::error::{CoopField, CoopLoadError, PlanError};
use crate::capacity::{MAX_COOP_STATES, MAX_ROBOT_ACTIONS, MAX_VOCAB};
use crate::model::Dims;

/// The dimensions of a cooperation model and its initial state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct CoopDims {
    /// World states S (ids `0..S`).
    pub states: u8,
    /// Human actions V: the anticipation model's vocabulary, END included when it has one (ids as the model's).
    pub human: u8,
    /// Robot actions R (ids `0..R`).
    pub robot: u8,
    /// The state the world starts in.
    pub initial: u8,
}

impl CoopDims {
    /// The tables' flat index of (s, h, r), `(s * V + h) * R + r`; `None` when any is out of range.
    pub(crate) fn index(&self, s: u8, h: u8, r: u8) -> Option<usize> {
        if s >= self.states || h >= self.human || r >= self.robot {
            return None;
        }
        Some((usize::from(s) * usize::from(self.human) + usize::from(h)) * usize::from(self.robot) + usize::from(r))
    }

    /// Entries of each table, S x V x R.
    pub fn table_len(&self) -> usize {
        usize::from(self.states) * usize::from(self.human) * usize::from(self.robot)
    }

    /// Checks every dimension against zero and the capacities, and the initial state.
    pub fn validate(&self) -> Result<(), CoopLoadError> {
        for (field, value, capacity) in [
            (CoopField::States, self.states, MAX_COOP_STATES),
            (CoopField::HumanActions, self.human, MAX_VOCAB),
            (CoopField::RobotActions, self.robot, MAX_ROBOT_ACTIONS),
        ] {
            if value == 0 {
                return Err(CoopLoadError::ZeroDimension(field));
            }
            if usize::from(value) > capacity {
                return Err(CoopLoadError::DimensionTooLarge { field, value: usize::from(value), capacity });
            }
        }
        if self.initial >= self.states {
            return Err(CoopLoadError::InitialState { state: self.initial, states: self.states });
        }
        Ok(())
    }
}

/// Checks the dimensions, the two table lengths (exactly S x V x R each) and every next state; shared by the float
/// and the fixed-point cooperation models.
pub(crate) fn check_tables(dims: &CoopDims, next: &[u8], reward_len: usize) -> Result<(), CoopLoadError> {
    dims.validate()?;
    let expected = dims.table_len();
    for got in [next.len(), reward_len] {
        if got != expected {
            return Err(CoopLoadError::TableLength { expected, got });
        }
    }
    if let Some((index, &state)) = next.iter().enumerate().find(|(_, s)| **s >= dims.states) {
        return Err(CoopLoadError::NextState { index, state });
    }
    Ok(())
}

/// A validated cooperation model over borrowed tables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoopModel<'a> {
    dims: CoopDims,
    next: &'a [u8],
    reward: &'a [f32],
}

impl<'a> CoopModel<'a> {
    /// Checks the dimensions, the table lengths (exactly S x V x R each), every next state and every reward.
    pub fn new(dims: CoopDims, next: &'a [u8], reward: &'a [f32]) -> Result<Self, CoopLoadError> {
        check_tables(&dims, next, reward.len())?;
        if let Some(index) = reward.iter().position(|r| !r.is_finite()) {
            return Err(CoopLoadError::NonFiniteReward { index });
        }
        Ok(CoopModel { dims, next, reward })
    }

    /// The dimensions.
    pub fn dims(&self) -> &CoopDims {
        &self.dims
    }

    /// The transition table.
    pub fn next_table(&self) -> &'a [u8] {
        self.next
    }

    /// The reward table.
    pub fn reward_table(&self) -> &'a [f32] {
        self.reward
    }

    /// T(s, (h, r)) and R(s, (h, r)); `None` when an id is out of range.
    pub fn step(&self, s: u8, h: u8, r: u8) -> Option<(u8, f32)> {
        let i = self.dims.index(s, h, r)?;
        Some((*self.next.get(i)?, *self.reward.get(i)?))
    }

    /// Checks that the human actions are the vocabulary of the anticipation model with dimensions `dims`.
    pub fn check_vocabulary(&self, dims: &Dims) -> Result<(), PlanError> {
        let (model, coop) = (usize::from(dims.vocab), usize::from(self.dims.human));
        if model != coop {
            return Err(PlanError::VocabularyMismatch { model, coop });
        }
        Ok(())
    }
}
