//! The fixed-point model: weights read in place from the blob (flash), validated once at load.
//!
//! # Payload of a fixed-point blob (scalar kind 1 = int8, 2 = int16)
//! Fixed-width little-endian, so the controller reads the weights where they lie, without a RAM copy. Every block
//! starts at a multiple of 4 bytes from the start of the blob (the header is 32 bytes), so the weights of a
//! word-aligned blob are word-aligned.
//!
//! | bytes | content |
//! |---|---|
//! | 4 | `frac_in` (u8, fractional bits of the input frame, 0..=15), `frac_emb` (u8, of the embedding, 0..=15), scale granularity (u8: 0 = one `m` per row, 1 = one per layer), payload layout (u8, [`LAYOUT`]) |
//! | per layer | the layer (below) |
//!
//! Layers in this order: the embedding, the encoder cell, for the anticipation model the decoder cell (the
//! intention model has none: it takes no bytes), the projection. A layer of `rows` rows and `stride` stored columns
//! stores `R` = `rows` rounded up to a multiple of 4 rows (the rows past `rows` are padding, ignored), so the
//! kernels always take four rows at a time:
//!
//! | bytes | content |
//! |---|---|
//! | 4 | `L` (u8, 0..=[`MAX_PRE_SHIFT`]), bias shift `bs` (u8, 0..=[`MAX_BIAS_SHIFT`]), requantization shift `S` (u8, [`MIN_SHIFT`]..=[`MAX_SHIFT`]), a zero byte |
//! | `2 R` | the bias: an i16 `b` per row |
//! | `2 R` (or 2), padded to 4 | the requantization mantissas: a u16 `m` per row (one for the layer with scale granularity 1) |
//! | weights | int8: the rows in pairs `(2p, 2p + 1)`, each pair `stride` little-endian i16 `h`, one per column, that hold both weights: `w[2p] = h mod 256` (the low byte as i8) and `w[2p + 1] = (h - w[2p]) / 256`. int16: the rows, each `stride` i16. |
//!
//! Stored columns (`stride`, always even; padding columns are ignored): the embedding F, the encoder
//! `[weight_ih (E) | weight_hh (H)]`, the decoder `[weight_ih (V + 1) | weight_hh (H)]`, the projection H, each
//! part rounded up to an even number of columns. A cell's 4H rows (and their biases and mantissas) are in unit
//! order: row `4j + k` is gate `k` (i, f, g, o) of unit `j`, so four consecutive rows make one unit's update.
//!
//! # Arithmetic of a layer
//! Its input `x`: the frame (`frac_in` fractional bits) for the embedding; `[input ; h_x]` for a cell, laid out
//! as its columns, where the encoder's input is the embedding and `h_x = rs(h, 15 - frac_emb)` (the hidden state in
//! the embedding's format, so one scale serves the whole row), and the decoder's input is the one-hot action
//! (1.0 = 2^15) and `h_x = h` (Q15); `h` (Q15) for the projection. For each row `r`, exactly:
//!
//! `A_r = sum_c w[r][c] x[c]`, `z_r = b_r 2^bs + rs(A_r m_r, S)`,
//!
//! and the row's pre-activation in the layer's output format (`frac_emb` for the embedding, Q24 for gates and
//! logits) is `z_r 2^L`, saturated as the layer's output. `rs` is the rounding shift
//! (to nearest, ties toward +infinity, as [`super`] documents). With `s_r` the row's weight scale (real weight = `s_r w`), input format
//! `2^-f_x` and output format `2^-f_out`: `m_r 2^(L - S) ~= s_r 2^(f_out - f_x)`. Since `m < 2^16 <= 2^(S - 1)`,
//! `rs(A m, S)` is the rounded high word of `A * (m 2^(32 - S))`, a 32-bit multiplier below 2^31.

pub use super::layout::{BIAS_NAMES, LAYOUT, MATRIX_NAMES, MAX_BIAS_SHIFT, MAX_PRE_SHIFT, MAX_SHIFT, MIN_SHIFT};
use crate::error::LoadError;
use crate::format::{Blob, ScalarKind};
use crate::model::{Dims, ModelKind};
use crate::temperature::Temperature;

/// The width of the stored weights.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightKind {
    /// One signed byte per weight (stored two rows to an i16).
    I8,
    /// Two bytes (little-endian i16) per weight.
    I16,
}

impl WeightKind {
    /// Bytes per weight.
    pub const fn bytes(self) -> usize {
        match self {
            WeightKind::I8 => 1,
            WeightKind::I16 => 2,
        }
    }

    /// The width's name in the tools and reports: `int8` or `int16`.
    pub const fn name(self) -> &'static str {
        match self {
            WeightKind::I8 => "int8",
            WeightKind::I16 => "int16",
        }
    }

    /// The blob's scalar kind for these weights.
    pub const fn scalar(self) -> ScalarKind {
        match self {
            WeightKind::I8 => ScalarKind::I8,
            WeightKind::I16 => ScalarKind::I16,
        }
    }
}

/// `n` rounded up to even.
pub(crate) const fn even(n: usize) -> usize {
    n + (n & 1)
}

/// `n` rounded up to a multiple of 4.
const fn pad4(n: usize) -> usize {
    (n + 3) & !3
}

/// The rows a layer of `rows` rows stores: a multiple of 4 (the padding rows are ignored).
pub(crate) const fn stored_rows(rows: usize) -> usize {
    rows.next_multiple_of(4)
}

/// Bytes of the weights of a layer (its stored rows).
pub(crate) const fn weight_bytes(kind: WeightKind, rows: usize, stride: usize) -> usize {
    stored_rows(rows) * stride * kind.bytes()
}

/// How many requantization mantissas a layer of `rows` rows carries: one per stored row, or one.
pub(crate) const fn requant_records(rows: usize, per_matrix: bool) -> usize {
    if per_matrix && rows > 0 { 1 } else { stored_rows(rows) }
}

/// Bytes of a layer of `rows` rows and `stride` stored columns (0 for an absent layer).
pub(crate) const fn layer_len(kind: WeightKind, per_matrix: bool, rows: usize, stride: usize) -> usize {
    if rows == 0 {
        return 0;
    }
    4 + 2 * stored_rows(rows) + pad4(2 * requant_records(rows, per_matrix)) + weight_bytes(kind, rows, stride)
}

/// One layer: header values, bias, mantissas and weights, all borrowed from the blob.
#[derive(Clone, Copy, Debug)]
pub struct QLayer<'a> {
    kind: WeightKind,
    per_matrix: bool,
    rows: usize,
    stride: usize,
    pre_shift: u32,
    bias_shift: u32,
    shift: u32,
    bias: &'a [u8],
    m: &'a [u8],
    weights: &'a [u8],
}

#[inline(always)]
fn u16_at(b: &[u8], i: usize) -> u16 {
    match b.get(2 * i..2 * i + 2) {
        Some(&[lo, hi]) => u16::from_le_bytes([lo, hi]),
        _ => 0,
    }
}

impl<'a> QLayer<'a> {
    const EMPTY: QLayer<'static> = QLayer {
        kind: WeightKind::I8,
        per_matrix: false,
        rows: 0,
        stride: 0,
        pre_shift: 0,
        bias_shift: 0,
        shift: 32,
        bias: &[],
        m: &[],
        weights: &[],
    };

    /// The weight width.
    pub fn kind(&self) -> WeightKind {
        self.kind
    }

    /// Rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Stored columns per row (even).
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// `L`: the pre-activation is `z 2^L`.
    pub fn pre_shift(&self) -> u32 {
        self.pre_shift
    }

    /// `S`, the requantization shift.
    pub fn shift(&self) -> u32 {
        self.shift
    }

    /// The requantization mantissa `m` of row `r` (0 out of range).
    #[inline(always)]
    pub fn m(&self, r: usize) -> u32 {
        u32::from(u16_at(self.m, if self.per_matrix { 0 } else { r }))
    }

    /// Row `r`'s 32-bit multiplier `m 2^(32 - S)` (below 2^31): `rs(A m, S)` is `rs(A M, 32)`.
    #[inline(always)]
    pub fn multiplier(&self, r: usize) -> i32 {
        (self.m(r) << (32 - self.shift)) as i32
    }

    /// Row `r`'s bias in the layer's requantized format, `b 2^bs` (within +-2^30; 0 out of range).
    #[inline(always)]
    pub fn bias(&self, r: usize) -> i32 {
        i32::from(u16_at(self.bias, r) as i16) << self.bias_shift
    }

    /// True with one mantissa for the whole layer.
    pub(crate) fn per_matrix(&self) -> bool {
        self.per_matrix
    }

    /// The bias shift `bs`.
    pub(crate) fn bias_shift(&self) -> u32 {
        self.bias_shift
    }

    /// The bias bytes (an i16 per row).
    pub(crate) fn bias_bytes(&self) -> &'a [u8] {
        self.bias
    }

    /// The mantissa bytes (a u16 per row, or one).
    pub(crate) fn m_bytes(&self) -> &'a [u8] {
        self.m
    }

    /// The weight bytes.
    pub(crate) fn weight_bytes(&self) -> &'a [u8] {
        self.weights
    }

    /// The stored integer weight at (`r`, `c`), `c < stride` (0 out of range).
    pub fn weight(&self, r: usize, c: usize) -> i32 {
        if c >= self.stride {
            return 0;
        }
        match self.kind {
            WeightKind::I8 => {
                let h = i32::from(u16_at(self.weights, (r / 2) * self.stride + c) as i16);
                let lo = i32::from(h as u8 as i8);
                if r.is_multiple_of(2) { lo } else { (h - lo) >> 8 }
            }
            WeightKind::I16 => i32::from(u16_at(self.weights, r * self.stride + c) as i16),
        }
    }
}

/// A cell: its layer and the layout of its input.
#[derive(Clone, Copy, Debug)]
pub(crate) struct QLstm<'a> {
    /// 4H rows over `[input | h_x]`.
    pub layer: QLayer<'a>,
    /// Input columns (E, or V + 1 for the one-hot decoder input).
    pub inputs: usize,
    /// Hidden size H.
    pub hidden: usize,
    /// `15 - f_x`: `h_x = rs(h, h_shift)`.
    pub h_shift: u32,
}

impl QLstm<'_> {
    /// The first stored column of the recurrent part.
    pub fn h_col(&self) -> usize {
        even(self.inputs)
    }
}

/// A validated fixed-point model borrowing its blob.
#[derive(Clone, Copy, Debug)]
pub struct QModel<'a> {
    dims: Dims,
    kind: WeightKind,
    frac_in: u32,
    frac_emb: u32,
    pub(crate) embed: QLayer<'a>,
    pub(crate) encoder: QLstm<'a>,
    pub(crate) decoder: QLstm<'a>,
    pub(crate) proj: QLayer<'a>,
    /// The probabilities' temperature and its Q24 scale of the logits (`None`: T = 1, nothing applied).
    pub(crate) temperature: Option<(Temperature, i32)>,
}

/// The layers in payload order: (rows, stride). An absent decoder has zero rows.
pub(crate) fn layers(dims: &Dims) -> [(usize, usize); 4] {
    let f = usize::from(dims.features);
    let e = usize::from(dims.embed);
    let h = usize::from(dims.hidden);
    let v = usize::from(dims.vocab);
    let dec = if dims.kind == ModelKind::Anticipation { 4 * h } else { 0 };
    [(e, even(f)), (4 * h, even(e) + even(h)), (dec, even(v + 1) + even(h)), (v, even(h))]
}

/// Byte length of the fixed-point payload for these dimensions, weight width and scale granularity (the dimensions
/// validated).
pub fn payload_len(dims: &Dims, kind: WeightKind, per_matrix: bool) -> usize {
    4 + layers(dims).iter().map(|&(rows, stride)| layer_len(kind, per_matrix, rows, stride)).sum::<usize>()
}

/// Loads a fixed-point blob in place: checks the header, checksum, payload length and every layer header (not the
/// sections: [`crate::format::Blob::parse`] checks those). The returned model borrows `blob`.
pub fn load(blob: &[u8]) -> Result<QModel<'_>, LoadError> {
    let blob = Blob::unchecked_sections(blob)?;
    let header = *blob.header();
    let kind = match header.scalar {
        ScalarKind::I8 => WeightKind::I8,
        ScalarKind::I16 => WeightKind::I16,
        ScalarKind::F32 => return Err(LoadError::ScalarKindMismatch { found: ScalarKind::F32 }),
    };
    let dims = header.dims;
    let payload = blob.weights();
    let (frac_in, frac_emb, per_matrix) = match payload.get(..4) {
        Some(&[fi, fe, g, LAYOUT]) if fi <= 15 && fe <= 15 && g <= 1 => (u32::from(fi), u32::from(fe), g == 1),
        _ => return Err(LoadError::Payload),
    };
    let expected = payload_len(&dims, kind, per_matrix);
    if payload.len() != expected {
        return Err(LoadError::PayloadLength { expected, got: payload.len() });
    }
    let mut at = 4usize;
    let mut out = [QLayer::EMPTY; 4];
    for (i, (&(rows, stride), slot)) in layers(&dims).iter().zip(out.iter_mut()).enumerate() {
        if rows == 0 {
            continue;
        }
        let (pre_shift, bias_shift, shift) = match payload.get(at..at + 4) {
            Some(&[l, bs, s, z]) => {
                if bs > MAX_BIAS_SHIFT {
                    return Err(LoadError::BadBiasShift { block: i as u8 });
                }
                if l > MAX_PRE_SHIFT || !(MIN_SHIFT..=MAX_SHIFT).contains(&s) || z != 0 {
                    return Err(LoadError::BadRequant { block: i as u8, row: 0 });
                }
                (u32::from(l), u32::from(bs), u32::from(s))
            }
            _ => return Err(LoadError::Payload),
        };
        at += 4;
        let bias = payload.get(at..at + 2 * stored_rows(rows)).unwrap_or(&[]);
        at += 2 * stored_rows(rows);
        let records = requant_records(rows, per_matrix);
        let m = payload.get(at..at + 2 * records).unwrap_or(&[]);
        at += pad4(2 * records);
        let n = weight_bytes(kind, rows, stride);
        let weights = payload.get(at..at + n).unwrap_or(&[]);
        at += n;
        *slot = QLayer { kind, per_matrix, rows, stride, pre_shift, bias_shift, shift, bias, m, weights };
    }
    let [embed, enc, dec, proj] = out;
    let (e, h, v) = (usize::from(dims.embed), usize::from(dims.hidden), usize::from(dims.vocab));
    Ok(QModel {
        dims,
        kind,
        frac_in,
        frac_emb,
        embed,
        encoder: QLstm { layer: enc, inputs: e, hidden: h, h_shift: 15 - frac_emb },
        decoder: QLstm { layer: dec, inputs: v + 1, hidden: h, h_shift: 0 },
        proj,
        temperature: None,
    }
    .with(blob.temperature_section()?))
}

impl<'a> QModel<'a> {
    /// The model's dimensions.
    pub fn dims(&self) -> &Dims {
        &self.dims
    }

    /// The weight width.
    pub fn weight_kind(&self) -> WeightKind {
        self.kind
    }

    /// Fractional bits of the input frame: a feature `x` is passed as `round(x * 2^frac_in)`, saturated to i16
    /// (see [`quantize_input`]).
    pub fn frac_in(&self) -> u32 {
        self.frac_in
    }

    /// Fractional bits of the embedding.
    pub fn frac_emb(&self) -> u32 {
        self.frac_emb
    }

    /// The layers in payload order: embedding, encoder, decoder (zero rows in an intention model), projection.
    pub fn layers(&self) -> [QLayer<'a>; 4] {
        [self.embed, self.encoder.layer, self.decoder.layer, self.proj]
    }

    /// The model with the probabilities' temperature `t` ([`crate::temperature`]): every distribution it gives is
    /// the log-softmax of its Q24 logits scaled by `round(2^24 / t)`. `t = 1` applies none. The loader sets the
    /// blob's own; this replaces it. Fails, leaving nothing changed, when `t` is outside
    /// [`crate::temperature::MIN_TEMPERATURE`]`..=`[`crate::temperature::MAX_TEMPERATURE`]. No float operation.
    pub fn with_temperature(self, t: f32) -> Result<Self, LoadError> {
        Ok(self.with(Some(Temperature::new(t).ok_or(LoadError::Temperature)?)))
    }

    /// The model with a checked temperature (none, or T = 1: nothing applied).
    pub(crate) fn with(self, temperature: Option<Temperature>) -> Self {
        let temperature = temperature.filter(|t| !t.is_one()).map(|t| (t, t.scale_q24()));
        QModel { temperature, ..self }
    }

    /// The probabilities' temperature T (1 when none is applied).
    pub fn temperature(&self) -> f32 {
        self.temperature.map_or(1.0, |(t, _)| t.value())
    }

    /// Scales Q24 logits by the temperature, when the model has one.
    #[inline]
    pub(crate) fn temper(&self, z: &mut [i32]) {
        if let Some((_, s)) = self.temperature {
            crate::temperature::scale_q24(z, s);
        }
    }
}

/// A sensor value in a model's input format: `round(x * 2^frac_in)` (ties away from zero), saturated to i16, NaN to 0.
/// This is the controller's front end, where readings arrive as floats; the fixed-point path itself never executes a
/// float operation, and a controller without an FPU produces its i16 readings directly.
pub fn quantize_input(x: f32, frac_in: u32) -> i16 {
    // Scaling by a power of two is exact in f32 (short of overflow, which saturates below).
    let scaled = x * (1u32 << frac_in.min(15)) as f32;
    libm::roundf(scaled) as i16
}
