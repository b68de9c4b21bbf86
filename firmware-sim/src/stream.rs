//! Input streams: a model blob, its frames and the loop's settings; suites of them as the firmware reads them.
//!
//! A stream is what a controller sees: the model it was flashed with ([`Stream::blob`], the `predictor_core`
//! format, e.g. exported by `host-trainer`), optionally a cooperation model for the planner ([`Stream::coop`],
//! e.g. written by `anticipate coop`), and the frames that arrive, one per tick. On disk a stream is two files:
//! the blob, and the frames as text (one frame per line, values separated by spaces or commas, each a decimal float
//! or `0x` and the 8 hex digits of its bits; `#` starts a comment) or as raw little-endian f32 (`.f32`).

use fw_common::input::{FLAG_LAST_ACTION, SCENARIO_HEADER_LEN, SCENARIO_MAGIC, SUITE_HEADER_LEN, SUITE_MAGIC, VERSION};
use predictor_core::{Dims, read_header};
use std::fmt;
use std::path::Path;

/// How the loop runs a stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LoopSettings {
    /// Tick rate in Hz: one frame per tick.
    pub tick_hz: u16,
    /// A prediction every this many ticks (anticipation models).
    pub predict_every: u16,
    /// Beam width K (at most [`fw_common::BEAMS_CAP`] on the firmware).
    pub width: u8,
    /// Horizon N (at most [`fw_common::HORIZON_CAP`]).
    pub horizon: u8,
    /// The last observed action, for models that decode from it.
    pub last_action: Option<u8>,
    /// Plan horizon H of the planner (used when the stream has a cooperation model; at most
    /// `predictor_core::capacity::MAX_PLAN_HORIZON` and N).
    pub plan_horizon: u8,
}

impl LoopSettings {
    /// CAD-120-like: 5 Hz frames, a prediction after every frame, K = 11, N = 8.
    pub const CAD120: LoopSettings =
        LoopSettings { tick_hz: 5, predict_every: 1, width: 11, horizon: 8, last_action: None, plan_horizon: 3 };
    /// ACTICIPATE-like: 120 Hz frames, a prediction every 12 frames (10 Hz), K = 11, N = 8.
    pub const ACTICIPATE: LoopSettings =
        LoopSettings { tick_hz: 120, predict_every: 12, width: 11, horizon: 8, last_action: None, plan_horizon: 3 };

    /// A preset by name: `cad120` or `acticipate`.
    pub fn preset(name: &str) -> Option<LoopSettings> {
        match name {
            "cad120" => Some(Self::CAD120),
            "acticipate" => Some(Self::ACTICIPATE),
            _ => None,
        }
    }
}

/// One stream: a model blob, frames, settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Stream {
    /// A name for reports.
    pub name: String,
    /// The model blob (`predictor_core::format`).
    pub blob: Vec<u8>,
    /// The cooperation-model blob (`predictor_core::planner`; empty: no planner).
    pub coop: Vec<u8>,
    /// The frames, each of the model's F features.
    pub frames: Vec<Vec<f32>>,
    /// How the loop runs it.
    pub settings: LoopSettings,
}

/// Why a stream or suite could not be built or read.
#[derive(Debug)]
pub enum StreamError {
    /// An I/O error on a file.
    Io(String, std::io::Error),
    /// A frames file that does not parse.
    Parse {
        /// The file.
        file: String,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// The blob does not load.
    Blob(predictor_core::LoadError),
    /// Frames of the wrong length or too wide for the firmware.
    Frames(String),
}

impl fmt::Display for StreamError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StreamError::Io(file, e) => write!(f, "{file}: {e}"),
            StreamError::Parse { file, line, message } => write!(f, "{file}:{line}: {message}"),
            StreamError::Blob(e) => write!(f, "model blob: {e}"),
            StreamError::Frames(m) => write!(f, "frames: {m}"),
        }
    }
}

impl std::error::Error for StreamError {}

impl Stream {
    /// The model's dimensions, from the blob header.
    pub fn dims(&self) -> Result<Dims, StreamError> {
        read_header(&self.blob).map(|h| h.dims).map_err(StreamError::Blob)
    }

    /// Checks what the firmware's loop needs: a loadable header and frames of F <= [`fw_common::FRAME_CAP`]
    /// features. (A blob that fails later, in `load`, is a legitimate input: its error is part of the trace.)
    pub fn check(&self) -> Result<(), StreamError> {
        let f = match read_header(&self.blob) {
            Ok(h) => usize::from(h.dims.features),
            Err(_) => self.frames.first().map_or(0, Vec::len),
        };
        if f > fw_common::FRAME_CAP {
            return Err(StreamError::Frames(format!("{f} features; the firmware holds {}", fw_common::FRAME_CAP)));
        }
        if let Some((i, fr)) = self.frames.iter().enumerate().find(|(_, fr)| fr.len() != f) {
            return Err(StreamError::Frames(format!("frame {i} has {} values, the model has {f} features", fr.len())));
        }
        Ok(())
    }

    /// The stream with a cooperation model for the planner.
    pub fn with_coop(mut self, coop: Vec<u8>) -> Stream {
        self.coop = coop;
        self
    }

    /// Reads a stream from a blob file and a frames file (text, or raw little-endian f32 when it ends in `.f32`).
    pub fn from_files(blob: &Path, frames: &Path, settings: LoopSettings) -> Result<Stream, StreamError> {
        let blob_bytes = std::fs::read(blob).map_err(|e| StreamError::Io(blob.display().to_string(), e))?;
        let f = read_header(&blob_bytes).map_err(StreamError::Blob)?.dims.features;
        let raw = std::fs::read(frames).map_err(|e| StreamError::Io(frames.display().to_string(), e))?;
        let values = if frames.extension().is_some_and(|e| e == "f32") {
            if raw.len() % (4 * usize::from(f)) != 0 {
                return Err(StreamError::Frames(format!("{} bytes is not a whole number of frames", raw.len())));
            }
            raw.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect::<Vec<_>>()
        } else {
            parse_frames_text(&String::from_utf8_lossy(&raw), &frames.display().to_string())?.concat()
        };
        let name = blob.file_stem().map_or_else(|| "stream".into(), |s| s.to_string_lossy().into_owned());
        let stream = Stream {
            name,
            blob: blob_bytes,
            coop: Vec::new(),
            frames: values.chunks(usize::from(f)).map(<[f32]>::to_vec).collect(),
            settings,
        };
        stream.check()?;
        Ok(stream)
    }
}

/// Parses frames text: one frame per line; values separated by whitespace or commas; decimal or `0x` + 8 hex digits
/// of the bits; `#` to the end of the line is a comment; blank lines are skipped.
pub fn parse_frames_text(text: &str, file: &str) -> Result<Vec<Vec<f32>>, StreamError> {
    let mut frames = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("");
        let mut frame = Vec::new();
        for tok in line.split(|c: char| c.is_whitespace() || c == ',').filter(|t| !t.is_empty()) {
            let v = match tok.strip_prefix("0x") {
                Some(hex) => u32::from_str_radix(hex, 16).map(f32::from_bits).map_err(|e| e.to_string()),
                None => tok.parse::<f32>().map_err(|e| e.to_string()),
            };
            let v = v.map_err(|message| StreamError::Parse {
                file: file.into(),
                line: n + 1,
                message: format!("{tok:?}: {message}"),
            })?;
            frame.push(v);
        }
        if !frame.is_empty() {
            frames.push(frame);
        }
    }
    Ok(frames)
}

/// Writes frames as text with exact bits (`0x` + hex), one frame per line.
pub fn frames_to_text(frames: &[Vec<f32>]) -> String {
    let mut s = String::new();
    for fr in frames {
        let line: Vec<String> = fr.iter().map(|v| format!("0x{:08x}", v.to_bits())).collect();
        s.push_str(&line.join(" "));
        s.push('\n');
    }
    s
}

/// Encodes streams as a suite ([`fw_common::input`]). The weight capacity is the largest model's weight count
/// (at least 1). Scenario ids are the indices.
pub fn encode_suite(streams: &[Stream]) -> Result<Vec<u8>, StreamError> {
    encode_suite_with(streams, 0)
}

/// [`encode_suite`] with suite flags (e.g. [`fw_common::input::SUITE_FLAG_KERNELS`]).
pub fn encode_suite_with(streams: &[Stream], flags: u32) -> Result<Vec<u8>, StreamError> {
    let mut max_params = 1usize;
    let mut max_coop = 1usize;
    let mut body = Vec::new();
    for (id, s) in streams.iter().enumerate() {
        s.check()?;
        if let Ok(h) = read_header(&s.blob) {
            max_params = max_params.max(h.dims.param_count());
        }
        if let Ok(d) = predictor_core::planner::read_coop_header(&s.coop) {
            max_coop = max_coop.max(d.table_len());
        }
        let f = s.frames.first().map_or_else(|| s.dims().map_or(0, |d| usize::from(d.features)), Vec::len);
        let st = &s.settings;
        let mut h = Vec::with_capacity(SCENARIO_HEADER_LEN);
        h.extend_from_slice(&SCENARIO_MAGIC);
        h.extend_from_slice(&st.tick_hz.to_le_bytes());
        h.extend_from_slice(&st.predict_every.to_le_bytes());
        h.push(st.width);
        h.push(st.horizon);
        h.push(if st.last_action.is_some() { FLAG_LAST_ACTION } else { 0 });
        h.push(st.last_action.unwrap_or(0));
        h.extend_from_slice(&(f as u16).to_le_bytes());
        h.push(st.plan_horizon);
        h.push(0);
        h.extend_from_slice(&(s.frames.len() as u32).to_le_bytes());
        h.extend_from_slice(&(s.blob.len() as u32).to_le_bytes());
        h.extend_from_slice(&(id as u32).to_le_bytes());
        h.extend_from_slice(&(s.coop.len() as u32).to_le_bytes());
        debug_assert_eq!(h.len(), SCENARIO_HEADER_LEN);
        body.extend_from_slice(&h);
        body.extend_from_slice(&s.blob);
        body.resize(body.len() + fw_common::input::padding(s.blob.len()), 0);
        body.extend_from_slice(&s.coop);
        body.resize(body.len() + fw_common::input::padding(s.coop.len()), 0);
        // A fixed-point model reads i16 readings in its input format (sign-extended to i32 in the suite).
        let frac_in = match read_header(&s.blob) {
            Ok(h) if h.scalar != predictor_core::ScalarKind::F32 => {
                predictor_core::fixed::load(&s.blob).ok().map(|m| m.frac_in()).or(Some(0))
            }
            _ => None,
        };
        for fr in &s.frames {
            for &v in fr {
                match frac_in {
                    Some(fi) => {
                        body.extend_from_slice(&i32::from(predictor_core::fixed::quantize_input(v, fi)).to_le_bytes())
                    }
                    None => body.extend_from_slice(&v.to_le_bytes()),
                }
            }
        }
    }
    let mut out = Vec::with_capacity(SUITE_HEADER_LEN + body.len());
    out.extend_from_slice(&SUITE_MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&(streams.len() as u16).to_le_bytes());
    out.extend_from_slice(&(max_params as u32).to_le_bytes());
    out.extend_from_slice(&flags.to_le_bytes());
    out.extend_from_slice(&(max_coop as u32).to_le_bytes());
    debug_assert_eq!(out.len(), SUITE_HEADER_LEN);
    out.extend_from_slice(&body);
    Ok(out)
}
