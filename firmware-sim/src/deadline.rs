//! The per-tick deadline check: every tick's instructions against the budget of a clock at the stream's tick rate.

use crate::trace::ScenarioCost;

/// The default clock, 168 MHz (STM32F4-class Cortex-M4F).
pub const DEFAULT_CLOCK_HZ: f64 = 168e6;

/// The outcome of checking one scenario's ticks.
#[derive(Clone, Debug, PartialEq)]
pub struct DeadlineCheck {
    /// Cycles available per tick: clock / tick rate.
    pub budget_cycles: f64,
    /// The assumed cycles per instruction.
    pub cpi: f64,
    /// Ticks checked.
    pub ticks: usize,
    /// The most expensive tick and its instructions (step + predict + plan).
    pub worst: Option<(u64, u64)>,
    /// Ticks whose estimated cycles exceed the budget.
    pub misses: Vec<u64>,
}

impl DeadlineCheck {
    /// Worst tick's share of the budget.
    pub fn utilisation(&self) -> f64 {
        self.worst.map_or(0.0, |(_, i)| i as f64 * self.cpi / self.budget_cycles)
    }
}

/// Checks every tick of `costs` (instructions of step + predict + plan) at `tick_hz` on a `clock_hz` clock, assuming `cpi`.
pub fn check(costs: &ScenarioCost, tick_hz: u16, clock_hz: f64, cpi: f64) -> DeadlineCheck {
    let budget_cycles = clock_hz / f64::from(tick_hz.max(1));
    let mut worst: Option<(u64, u64)> = None;
    let mut misses = Vec::new();
    for t in &costs.ticks {
        let instr = t.step + t.predict + t.plan;
        if worst.is_none_or(|(_, w)| instr > w) {
            worst = Some((t.tick, instr));
        }
        if instr as f64 * cpi > budget_cycles {
            misses.push(t.tick);
        }
    }
    DeadlineCheck { budget_cycles, cpi, ticks: costs.ticks.len(), worst, misses }
}
