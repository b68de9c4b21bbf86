//! The trace: what the loop outputs, as lines of ASCII, every float as the 8 hex digits of its raw bits.
//!
//! Lines (fields separated by one space; `<f>` is an f32 as `{:08x}` of `f32::to_bits`, `<n>` a decimal integer):
//!
//! | line | meaning | compared |
//! |---|---|---|
//! | `O <n>` | counter units taken by one pair of counter reads (subtracted from every cost) | no |
//! | `M <n> <n>` | bytes of the loop's state: `size_of` the anticipator and the intention tracker | no |
//! | `U <n>` | the suite holds n scenarios | yes |
//! | `Q <kernel> <calls> <n>` | instructions of `calls` calls of a kernel ([`crate::bench`]) | no |
//! | `R <kernel> <f>` | the kernel's last result | yes |
//! | `S <idx> <id> a <F> <E> <H> <V> <W> <K> <N> <M>` | an anticipation scenario starts (W = 0: streaming) | yes |
//! | `S <idx> <id> i <F> <E> <H> <V> <W> 0 0 1` | an intention scenario starts | yes |
//! | `S <idx> <id> load <code>` | the scenario's blob did not load ([`load_error_code`]) | yes |
//! | `S <idx> <id> qa\|qi ...` | a fixed-point anticipation or intention scenario starts (settings as above) | yes |
//! | `p`, `b`, `x`, `y`, `i`, `a` | the fixed-point path's `P`, `B`, `X`, `Y`, `I`, `A`, values as 8 hex digits of their bits ([`crate::fixed`]) | yes |
//! | `L <idx> <n>` | instructions spent in `predictor_core::load` | no |
//! | `C <idx> <S> <V> <R> <initial> <H>` | the scenario's cooperation model loaded: the planner runs with horizon H | yes |
//! | `C <idx> load <code>` | the cooperation blob did not load ([`coop_load_error_code`]) | yes |
//! | `E <tick> <step\|predict\|context\|new> <code>` | a core call failed ([`error_code`]) | yes |
//! | `E <tick> <plan\|coop> <code>` | the planner failed, or the cooperation model does not fit the anticipation model (tick 0) ([`plan_error_code`]) | yes |
//! | `A <tick> <state> <first> <actions> <value f> <candidate>` | the plan after the prediction of frame `tick`: the world state it planned from, the first robot action, the H robot actions (two hex digits each), the expected reward, the candidate index | yes |
//! | `P <tick> <beams> <mass f>` | a prediction after frame `tick` | yes |
//! | `B <tick> <i> <actions> <log_prob f> <prob f>` | beam i; actions as two hex digits each | yes |
//! | `X <tick> <f>...` | context h (H values) | yes |
//! | `Y <tick> <f>...` | context c (H values) | yes |
//! | `I <tick> <f>...` | intention probabilities (V values) | yes |
//! | `K <tick> <step n> <predict n> <context n> <stack n> <plan n>` | instructions of step, predict (0: none) and a separate `context()`; peak stack bytes of step + predict + plan; instructions of the plan (0: none) | no |
//! | `Z <idx>` | the scenario ends | yes |
//! | `F <code>` | the suite is malformed ([`crate::input::InputError::code`]) | yes |
//! | `T <n>` | peak stack bytes of the whole run (firmware only) | no |
//! | `D <status>` | the run ends, status 0 = every scenario ran | yes |
//!
//! Costs are instructions: counter deltas less the cost of one pair of counter reads, rounded from counter units
//! (1/1024 instruction, [`crate::COUNTER_UNITS_PER_INSTRUCTION`]). The host's platform has no counter and writes 0.
//! Ticks count frames from 0.

use crate::Platform;
use predictor_core::{CoopLoadError, Error, LoadError, PlanError};

/// Buffers trace bytes and hands them to the platform in chunks.
pub struct Writer<'p, P: Platform> {
    p: &'p mut P,
    buf: [u8; 256],
    len: usize,
}

const HEX: &[u8; 16] = b"0123456789abcdef";

impl<'p, P: Platform> Writer<'p, P> {
    /// A writer over the platform.
    pub fn new(p: &'p mut P) -> Self {
        Writer { p, buf: [0; 256], len: 0 }
    }

    /// The platform.
    pub fn platform(&mut self) -> &mut P {
        self.p
    }

    /// Writes one byte.
    pub fn byte(&mut self, b: u8) {
        if self.len == self.buf.len() {
            self.flush();
        }
        if let Some(slot) = self.buf.get_mut(self.len) {
            *slot = b;
            self.len += 1;
        }
    }

    /// Writes ASCII text.
    pub fn text(&mut self, s: &str) {
        for &b in s.as_bytes() {
            self.byte(b);
        }
    }

    /// Writes a space and a decimal number (32-bit: no 64-bit division on the 32-bit targets).
    pub fn dec(&mut self, mut n: u32) {
        self.byte(b' ');
        let mut digits = [0u8; 10];
        let mut k = 0;
        loop {
            if let Some(d) = digits.get_mut(k) {
                *d = b'0' + (n % 10) as u8;
            }
            k += 1;
            n /= 10;
            if n == 0 {
                break;
            }
        }
        for i in (0..k).rev() {
            self.byte(digits.get(i).copied().unwrap_or(b'?'));
        }
    }

    /// Writes a space and the raw bits of `x` as 8 hex digits.
    pub fn f32(&mut self, x: f32) {
        self.word(x.to_bits());
    }

    /// Writes a space and `bits` as 8 hex digits (fixed-point values as their two's-complement bits).
    pub fn word(&mut self, bits: u32) {
        self.byte(b' ');
        for shift in (0..8).rev() {
            self.byte(HEX.get(((bits >> (4 * shift)) & 0xF) as usize).copied().unwrap_or(b'?'));
        }
    }

    /// Writes a space and each byte as two hex digits, no separator (beam actions).
    pub fn hex_bytes(&mut self, bytes: &[u8]) {
        self.byte(b' ');
        if bytes.is_empty() {
            self.byte(b'-');
        }
        for &b in bytes {
            self.byte(HEX.get(usize::from(b >> 4)).copied().unwrap_or(b'?'));
            self.byte(HEX.get(usize::from(b & 0xF)).copied().unwrap_or(b'?'));
        }
    }

    /// Starts a line with its tag and tick.
    pub fn start(&mut self, tag: &str, tick: u32) {
        self.text(tag);
        self.dec(tick);
    }

    /// Ends a line.
    pub fn end(&mut self) {
        self.byte(b'\n');
    }

    /// A line `tag tick` followed by each value's bits.
    pub fn floats(&mut self, tag: &str, tick: u32, values: &[f32]) {
        self.start(tag, tick);
        for &v in values {
            self.f32(v);
        }
        self.end();
    }

    /// Hands every buffered byte to the platform.
    pub fn flush(&mut self) {
        if self.len > 0 {
            self.p.write(self.buf.get(..self.len).unwrap_or(&[]));
            self.len = 0;
        }
    }
}

/// A stable code for a load error (the trace records codes, not messages, to keep the firmware small).
pub fn load_error_code(e: &LoadError) -> u32 {
    match e {
        LoadError::Truncated { .. } => 1,
        LoadError::BadMagic => 2,
        LoadError::UnsupportedVersion(_) => 3,
        LoadError::UnknownValue { .. } => 4,
        LoadError::ZeroDimension(_) => 5,
        LoadError::DimensionTooLarge { .. } => 6,
        LoadError::InconsistentDimensions(_) => 7,
        LoadError::Checksum { .. } => 8,
        LoadError::Payload => 9,
        LoadError::ParamCount { .. } => 10,
        LoadError::NonFinite { .. } => 11,
        LoadError::BufferTooSmall { .. } => 12,
        LoadError::TrailingBytes => 13,
        LoadError::ScalarKindMismatch { .. } => 14,
        LoadError::PayloadLength { .. } => 15,
        LoadError::BadBiasShift { .. } => 16,
        LoadError::BadRequant { .. } => 17,
        LoadError::Section { .. } => 18,
        LoadError::Misaligned => 19,
        LoadError::Temperature => 20,
    }
}

/// A stable code for a core error; load errors map to 100 + [`load_error_code`].
pub fn error_code(e: &Error) -> u32 {
    match e {
        Error::FrameLength { .. } => 10,
        Error::NonFiniteFrame { .. } => 11,
        Error::OutOfRange { .. } => 12,
        Error::WrongModelKind => 13,
        Error::ActionOutOfRange { .. } => 14,
        Error::MissingFirstAction => 15,
        Error::NonFiniteState => 16,
        Error::BufferTooSmall { .. } => 17,
        Error::Load(l) => 100 + load_error_code(l),
    }
}

/// A stable code for a cooperation-model load error.
pub fn coop_load_error_code(e: &CoopLoadError) -> u32 {
    match e {
        CoopLoadError::Truncated { .. } => 1,
        CoopLoadError::BadMagic => 2,
        CoopLoadError::UnsupportedVersion(_) => 3,
        CoopLoadError::Reserved(_) => 4,
        CoopLoadError::ZeroDimension(_) => 5,
        CoopLoadError::DimensionTooLarge { .. } => 6,
        CoopLoadError::InitialState { .. } => 7,
        CoopLoadError::Checksum { .. } => 8,
        CoopLoadError::Payload => 9,
        CoopLoadError::TableLength { .. } => 10,
        CoopLoadError::NextState { .. } => 11,
        CoopLoadError::NonFiniteReward { .. } => 12,
        CoopLoadError::BufferTooSmall { .. } => 13,
        CoopLoadError::TrailingBytes => 14,
    }
}

/// A stable code for a planner error (200 and up, apart from the core's other codes).
pub fn plan_error_code(e: &PlanError) -> u32 {
    match e {
        PlanError::StateOutOfRange { .. } => 200,
        PlanError::HorizonOutOfRange { .. } => 201,
        PlanError::NoFutures => 202,
        PlanError::FutureTooShort { .. } => 203,
        PlanError::HumanActionOutOfRange { .. } => 204,
        PlanError::RobotActionOutOfRange { .. } => 205,
        PlanError::BadProbability { .. } => 206,
        PlanError::ZeroTotalProbability => 207,
        PlanError::TooManyCandidates { .. } => 208,
        PlanError::CandidateList { .. } => 209,
        PlanError::NonFiniteValue { .. } => 210,
        PlanError::VocabularyMismatch { .. } => 211,
        PlanError::BufferTooSmall { .. } => 212,
    }
}
