//! The input a firmware image is built with: a *suite* of scenarios, each a model blob, a stream of frames and the
//! loop's settings. All integers are little-endian.
//!
//! Suite header ([`SUITE_HEADER_LEN`] bytes):
//!
//! | offset | size | field |
//! |---:|---:|---|
//! | 0 | 4 | magic `b"FWSU"` |
//! | 4 | 2 | version, [`VERSION`] |
//! | 6 | 2 | number of scenarios |
//! | 8 | 4 | largest weight count of any scenario's model (sizes the firmware's weight buffer) |
//! | 12 | 4 | flags: bit 0 = run the kernel microbenchmarks first ([`SUITE_FLAG_KERNELS`]) |
//! | 16 | 4 | largest cooperation-model table of any scenario, S x V x R entries (sizes the firmware's table buffers) |
//!
//! Then each scenario: a header of [`SCENARIO_HEADER_LEN`] bytes, the model blob, zero padding to a multiple of 4,
//! the cooperation-model blob (`predictor_core::planner`, may be empty), zero padding to a multiple of 4, and
//! `frames * features` values of 4 bytes, frame after frame: f32 for a float model, and for a fixed-point model
//! (the blob's scalar kind) the i16 readings in the model's input format, sign-extended to i32.
//!
//! | offset | size | field |
//! |---:|---:|---|
//! | 0 | 4 | magic `b"FWSC"` |
//! | 4 | 2 | tick rate in Hz (recorded for the deadline check; the loop itself runs on virtual time) |
//! | 6 | 2 | M: a prediction every M ticks (after frames M, 2M, ...) |
//! | 8 | 1 | K: beam width asked for |
//! | 9 | 1 | N: horizon asked for |
//! | 10 | 1 | flags: bit 0 = `last_action` is given |
//! | 11 | 1 | the last observed action passed to `predict` |
//! | 12 | 2 | F: features per frame |
//! | 14 | 1 | H: plan horizon of the planner (0 = no planner) |
//! | 15 | 1 | reserved, 0 |
//! | 16 | 4 | number of frames |
//! | 20 | 4 | blob length in bytes |
//! | 24 | 4 | scenario id (free for the host; echoed in the trace) |
//! | 28 | 4 | cooperation-model blob length in bytes (0 = no planner) |

/// First bytes of a suite.
pub const SUITE_MAGIC: [u8; 4] = *b"FWSU";
/// First bytes of each scenario.
pub const SCENARIO_MAGIC: [u8; 4] = *b"FWSC";
/// The suite format version.
pub const VERSION: u16 = 2;
/// Bytes of the suite header.
pub const SUITE_HEADER_LEN: usize = 20;
/// Bytes of a scenario header.
pub const SCENARIO_HEADER_LEN: usize = 32;
/// Suite flag: run the kernel microbenchmarks ([`crate::bench`]) before the scenarios.
pub const SUITE_FLAG_KERNELS: u32 = 1;
/// Scenario flag: the last observed action is given.
pub const FLAG_LAST_ACTION: u8 = 1;

/// Why a suite could not be read.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum InputError {
    /// Shorter than a header or than the lengths it announces.
    Truncated,
    /// A magic number is wrong.
    BadMagic,
    /// A version this firmware does not read.
    Version,
    /// A scenario's settings are out of range (zero rate, zero M, more features than the frame buffer).
    BadSettings,
}

impl InputError {
    /// A stable numeric code for the trace.
    pub fn code(self) -> u32 {
        match self {
            InputError::Truncated => 1,
            InputError::BadMagic => 2,
            InputError::Version => 3,
            InputError::BadSettings => 4,
        }
    }
}

fn u16_at(b: &[u8], at: usize) -> Result<u16, InputError> {
    match b.get(at..at + 2) {
        Some(&[x, y]) => Ok(u16::from_le_bytes([x, y])),
        _ => Err(InputError::Truncated),
    }
}

fn u32_at(b: &[u8], at: usize) -> Result<u32, InputError> {
    match b.get(at..at + 4) {
        Some(&[a, b1, c, d]) => Ok(u32::from_le_bytes([a, b1, c, d])),
        _ => Err(InputError::Truncated),
    }
}

fn byte_at(b: &[u8], at: usize) -> Result<u8, InputError> {
    b.get(at).copied().ok_or(InputError::Truncated)
}

/// A parsed suite header over the suite's bytes.
#[derive(Clone, Copy, Debug)]
pub struct Suite<'a> {
    /// Number of scenarios.
    pub count: u16,
    /// Largest weight count of any scenario's model.
    pub max_params: u32,
    /// Suite flags ([`SUITE_FLAG_KERNELS`]).
    pub flags: u32,
    /// Largest cooperation-model table (S x V x R) of any scenario.
    pub max_coop: u32,
    body: &'a [u8],
}

impl<'a> Suite<'a> {
    /// Reads the suite header.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, InputError> {
        if bytes.get(0..4) != Some(&SUITE_MAGIC[..]) {
            return Err(if bytes.len() < 4 { InputError::Truncated } else { InputError::BadMagic });
        }
        if u16_at(bytes, 4)? != VERSION {
            return Err(InputError::Version);
        }
        let count = u16_at(bytes, 6)?;
        let max_params = u32_at(bytes, 8)?;
        let flags = u32_at(bytes, 12)?;
        let max_coop = u32_at(bytes, 16)?;
        let body = bytes.get(SUITE_HEADER_LEN..).ok_or(InputError::Truncated)?;
        Ok(Suite { count, max_params, flags, max_coop, body })
    }

    /// The scenarios in order. After an error the iterator ends.
    pub fn scenarios(&self) -> Scenarios<'a> {
        Scenarios { rest: self.body, left: self.count }
    }
}

/// Iterator over a suite's scenarios.
#[derive(Clone, Debug)]
pub struct Scenarios<'a> {
    rest: &'a [u8],
    left: u16,
}

impl<'a> Iterator for Scenarios<'a> {
    type Item = Result<Scenario<'a>, InputError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.left == 0 {
            return None;
        }
        self.left -= 1;
        match Scenario::parse(self.rest) {
            Ok((s, used)) => {
                self.rest = self.rest.get(used..).unwrap_or(&[]);
                Some(Ok(s))
            }
            Err(e) => {
                self.left = 0;
                Some(Err(e))
            }
        }
    }
}

/// One scenario: a model blob, its frames and the loop's settings.
#[derive(Clone, Copy, Debug)]
pub struct Scenario<'a> {
    /// Tick rate in Hz.
    pub tick_hz: u16,
    /// A prediction every this many ticks.
    pub predict_every: u16,
    /// Beam width K asked for.
    pub width: u8,
    /// Horizon N asked for.
    pub horizon: u8,
    /// The last observed action, when given.
    pub last_action: Option<u8>,
    /// Features per frame.
    pub features: u16,
    /// Number of frames.
    pub frames: u32,
    /// Scenario id.
    pub id: u32,
    /// The model blob.
    pub blob: &'a [u8],
    /// Plan horizon H of the planner (0: no planner).
    pub plan_horizon: u8,
    /// The cooperation-model blob (empty: no planner).
    pub coop: &'a [u8],
    frame_bytes: &'a [u8],
}

/// Bytes of zero padding after a blob of `len` bytes.
pub fn padding(len: usize) -> usize {
    (4 - len % 4) % 4
}

impl<'a> Scenario<'a> {
    /// Parses one scenario at the start of `b`; returns it and the bytes it spans.
    pub fn parse(b: &'a [u8]) -> Result<(Self, usize), InputError> {
        if b.get(0..4) != Some(&SCENARIO_MAGIC[..]) {
            return Err(if b.len() < 4 { InputError::Truncated } else { InputError::BadMagic });
        }
        let tick_hz = u16_at(b, 4)?;
        let predict_every = u16_at(b, 6)?;
        let width = byte_at(b, 8)?;
        let horizon = byte_at(b, 9)?;
        let flags = byte_at(b, 10)?;
        let action = byte_at(b, 11)?;
        let features = u16_at(b, 12)?;
        let plan_horizon = byte_at(b, 14)?;
        let frames = u32_at(b, 16)?;
        let blob_len = u32_at(b, 20)? as usize;
        let id = u32_at(b, 24)?;
        let coop_len = u32_at(b, 28)? as usize;
        if tick_hz == 0 || predict_every == 0 || usize::from(features) > crate::FRAME_CAP || byte_at(b, 15)? != 0 {
            return Err(InputError::BadSettings);
        }
        let blob_end = SCENARIO_HEADER_LEN.checked_add(blob_len).ok_or(InputError::Truncated)?;
        let coop_at = blob_end.checked_add(padding(blob_len)).ok_or(InputError::Truncated)?;
        let coop_end = coop_at.checked_add(coop_len).ok_or(InputError::Truncated)?;
        let frames_at = coop_end.checked_add(padding(coop_len)).ok_or(InputError::Truncated)?;
        let frames_len = (frames as usize)
            .checked_mul(usize::from(features))
            .and_then(|n| n.checked_mul(4))
            .ok_or(InputError::Truncated)?;
        let end = frames_at.checked_add(frames_len).ok_or(InputError::Truncated)?;
        let blob = b.get(SCENARIO_HEADER_LEN..blob_end).ok_or(InputError::Truncated)?;
        let coop = b.get(coop_at..coop_end).ok_or(InputError::Truncated)?;
        let frame_bytes = b.get(frames_at..end).ok_or(InputError::Truncated)?;
        let last_action = if flags & FLAG_LAST_ACTION != 0 { Some(action) } else { None };
        let s = Scenario {
            tick_hz,
            predict_every,
            width,
            horizon,
            last_action,
            features,
            frames,
            id,
            blob,
            plan_horizon,
            coop,
            frame_bytes,
        };
        Ok((s, end))
    }

    /// Copies frame `i` of a fixed-point scenario into `out` (each i32 saturated to i16) and returns it; `None` past
    /// the last frame.
    pub fn frame_i16<'o>(&self, i: usize, out: &'o mut [i16; crate::FRAME_CAP]) -> Option<&'o [i16]> {
        let f = usize::from(self.features);
        let bytes = self.frame_bytes.get(i.checked_mul(4 * f)?..(i + 1).checked_mul(4 * f)?)?;
        for (o, c) in out.iter_mut().zip(bytes.chunks_exact(4)) {
            if let &[a, b, c, d] = c {
                let v = i32::from_le_bytes([a, b, c, d]);
                *o = v.clamp(i32::from(i16::MIN), i32::from(i16::MAX)) as i16;
            }
        }
        out.get(..f)
    }

    /// Copies frame `i` into `out` and returns it (`features` values); `None` past the last frame.
    pub fn frame<'o>(&self, i: usize, out: &'o mut [f32; crate::FRAME_CAP]) -> Option<&'o [f32]> {
        let f = usize::from(self.features);
        let bytes = self.frame_bytes.get(i.checked_mul(4 * f)?..(i + 1).checked_mul(4 * f)?)?;
        for (o, c) in out.iter_mut().zip(bytes.chunks_exact(4)) {
            if let &[a, b, c, d] = c {
                *o = f32::from_le_bytes([a, b, c, d]);
            }
        }
        out.get(..f)
    }
}
