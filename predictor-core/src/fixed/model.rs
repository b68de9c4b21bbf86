//! The fixed-point model: weights read in place from the blob (flash), validated once at load.
//!
//! # Payload of a fixed-point blob (scalar kind 1 = int8, 2 = int16)
//! Fixed-width little-endian, so the controller reads the weights where they lie, without a RAM copy:
//!
//! | bytes | content |
//! |---|---|
//! | 4 | `frac_in` (u8, fractional bits of the input frame, 0..=15), `frac_emb` (u8, of the embedding, 0..=15), scale granularity (u8: 0 = one scale per row, 1 = one per matrix), a zero byte |
//! | per matrix | `rows` requantization factors (one with per-matrix scales) of 3 bytes (`m` as i16, `shift` as u8; see [`Requant`]), then `rows * cols` weights (1 byte for int8, 2 for int16), row-major |
//! | per bias | a shift `s` (u8, 0..=16), then `rows` i16 values `b`: the bias in the layer's output format is `b * 2^s` |
//!
//! The intention model has no decoder blocks: they take no bytes.
//!
//! Blocks in the order of the float layout ([`crate::model`]): `embed.weight`, `embed.bias`, `encoder.weight_ih`,
//! `encoder.weight_hh`, `encoder.bias`, then for the anticipation model `decoder.weight_ih`, `decoder.weight_hh`,
//! `decoder.bias`, then `proj.weight`, `proj.bias`.
//!
//! Each matrix's requantization factor maps its integer dot product to the layer's output format: for row `r` with
//! weight scale `s_r` (real weight = `s_r * q`), input format `2^-f_in` and output format `2^-f_out`,
//! `m_r * 2^-shift_r ~= s_r * 2^(f_out - f_in)`. Input formats: `frac_in` for `embed.weight`, `frac_emb` for
//! `encoder.weight_ih`, 15 for every `weight_hh`, `proj.weight` and `decoder.weight_ih` (a one-hot input is 1.0 in
//! Q15, `2^15`). Output formats: `frac_emb` for the embedding, 24 for gates and logits.

use super::arith::Requant;
use crate::error::LoadError;
use crate::format::{HEADER_LEN, ScalarKind, read_header};
use crate::model::{Dims, ModelKind};

/// The width of the stored weights.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WeightKind {
    /// One signed byte per weight.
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

    /// The blob's scalar kind for these weights.
    pub const fn scalar(self) -> ScalarKind {
        match self {
            WeightKind::I8 => ScalarKind::I8,
            WeightKind::I16 => ScalarKind::I16,
        }
    }
}

/// One quantized matrix: per-row requantization factors and the weights, both borrowed from the blob.
#[derive(Clone, Copy, Debug)]
pub struct QMatrix<'a> {
    kind: WeightKind,
    per_matrix: bool,
    rows: usize,
    cols: usize,
    requant: &'a [u8],
    weights: &'a [u8],
}

/// Bytes of one requantization record.
pub const REQUANT_BYTES: usize = 3;
/// Largest bias shift: an i16 shifted by at most 16 fits i32, so a bias is applied with one 32-bit shift.
pub const MAX_BIAS_SHIFT: u8 = 16;

/// Reads the requantization record of `row`.
fn requant_at(bytes: &[u8], row: usize) -> Requant {
    let at = REQUANT_BYTES * row;
    match bytes.get(at..at + REQUANT_BYTES) {
        Some(&[lo, hi, shift]) => Requant { m: i32::from(i16::from_le_bytes([lo, hi])), shift: u32::from(shift) },
        _ => Requant { m: 0, shift: 1 },
    }
}

impl<'a> QMatrix<'a> {
    /// Rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// The requantization factor of row `r`.
    pub fn requant(&self, r: usize) -> Requant {
        requant_at(self.requant, if self.per_matrix { 0 } else { r })
    }

    /// The stored integer weight at (`r`, `c`) (0 out of range).
    pub fn weight(&self, r: usize, c: usize) -> i32 {
        let k = r * self.cols + c;
        match self.kind {
            WeightKind::I8 => self.weights.get(k).map_or(0, |&b| i32::from(b as i8)),
            WeightKind::I16 => match self.weights.get(2 * k..2 * k + 2) {
                Some(&[lo, hi]) => i32::from(i16::from_le_bytes([lo, hi])),
                _ => 0,
            },
        }
    }

    /// `requant_r(sum_c w[r][c] * x[c])` for row `r` (see [`RowCursor::next_row`]; 0 for a row out of range).
    pub fn row(&self, r: usize, x: &[i16]) -> i64 {
        let mut c = self.cursor();
        for _ in 0..r {
            c.skip_row();
        }
        c.next_row(x)
    }

    /// A cursor over the rows, first row first: the loops of the LSTM step and the dense layers walk the weights with
    /// it, so a row costs a few pointer bumps besides its multiply-accumulates.
    #[inline]
    pub fn cursor(&self) -> RowCursor<'a> {
        RowCursor {
            kind: self.kind,
            per_matrix: self.per_matrix,
            cols: self.cols,
            weights: self.weights,
            requant: self.requant,
            first: requant_at(self.requant, 0),
        }
    }
    /// `requant_r(w[r][k] * 2^15)`: row `r`'s product with the one-hot input `k` (1.0 in Q15), a column gather.
    #[inline]
    pub fn column_entry(&self, r: usize, k: usize) -> i64 {
        let w = if k < self.cols { self.weight(r, k) } else { 0 };
        self.requant(r).apply(i64::from(w) << 15)
    }
}

/// Walks a [`QMatrix`] row by row.
#[derive(Clone, Copy, Debug)]
pub struct RowCursor<'a> {
    kind: WeightKind,
    per_matrix: bool,
    cols: usize,
    weights: &'a [u8],
    requant: &'a [u8],
    first: Requant,
}

impl RowCursor<'_> {
    /// Takes the next row's weights and requantization factor (empty and zero past the last row).
    #[inline]
    fn take(&mut self) -> (&[u8], Requant) {
        let n = self.cols * self.kind.bytes();
        let (row, rest) = self.weights.split_at(n.min(self.weights.len()));
        self.weights = rest;
        let q = if self.per_matrix {
            self.first
        } else {
            let q = requant_at(self.requant, 0);
            self.requant = self.requant.get(REQUANT_BYTES..).unwrap_or(&[]);
            q
        };
        (row, q)
    }

    /// Skips a row.
    pub fn skip_row(&mut self) {
        let _ = self.take();
    }

    /// `requant(sum_c w[c] * x[c])` of the next row. The sum is exact: int8 products (below 2^22) accumulate in
    /// i32 over runs of at most 512 columns, one multiply-accumulate each on a 32-bit core, widened to i64 between
    /// runs; int16 products (at most 2^30) accumulate in i64. A shorter `x` reads as zero-padded.
    #[inline(always)]
    pub fn next_row(&mut self, x: &[i16]) -> i64 {
        let kind = self.kind;
        let (row, q) = self.take();
        let mut acc = 0i64;
        match kind {
            WeightKind::I8 => {
                if row.len() <= 512 {
                    acc = i64::from(dot_i8(row, x));
                } else {
                    for (wc, xc) in row.chunks(512).zip(x.chunks(512)) {
                        acc += i64::from(dot_i8(wc, xc));
                    }
                }
            }
            WeightKind::I16 => {
                // Two products a step (each fits i32, the sum is taken in i64): the shape of a dual 16-bit
                // multiply-accumulate.
                let n = (row.len() / 4 * 4).min(2 * (x.len() / 2));
                let (wh, wt) = row.split_at(n);
                let (xh, xt) = x.split_at(n / 2);
                for (w4, x2) in wh.chunks_exact(4).zip(xh.chunks_exact(2)) {
                    if let (&[a, b, c, d], &[x0, x1]) = (w4, x2) {
                        let w0 = i32::from(i16::from_le_bytes([a, b]));
                        let w1 = i32::from(i16::from_le_bytes([c, d]));
                        acc += i64::from(w0 * i32::from(x0)) + i64::from(w1 * i32::from(x1));
                    }
                }
                for (w, &xi) in wt.chunks_exact(2).zip(xt) {
                    if let &[lo, hi] = w {
                        acc += i64::from(i32::from(i16::from_le_bytes([lo, hi])) * i32::from(xi));
                    }
                }
            }
        }
        q.apply(acc)
    }
}

/// `sum w[c] * x[c]` over at most 512 int8 weights (the sum fits i32: each product is below 2^22). Four weights are
/// read at a time and sign-extended from one 32-bit word; the order of the additions does not matter, integer
/// addition being exact.
#[inline(always)]
fn dot_i8(w: &[u8], x: &[i16]) -> i32 {
    let mut part = 0i32;
    if x.len() < w.len() {
        // A shorter input reads as zero-padded.
        for (&wi, &xi) in w.iter().zip(x) {
            part += i32::from(wi as i8) * i32::from(xi);
        }
        return part;
    }
    let n4 = w.len() / 4 * 4;
    let (wh, wt) = w.split_at(n4);
    let (xh, xt) = x.split_at(n4);
    for (w4, x4) in wh.chunks_exact(4).zip(xh.chunks_exact(4)) {
        if let (&[a, b, c, d], &[x0, x1, x2, x3]) = (w4, x4) {
            let word = i32::from_le_bytes([a, b, c, d]);
            part += ((word << 24) >> 24) * i32::from(x0)
                + ((word << 16) >> 24) * i32::from(x1)
                + ((word << 8) >> 24) * i32::from(x2)
                + (word >> 24) * i32::from(x3);
        }
    }
    for (&wi, &xi) in wt.iter().zip(xt) {
        part += i32::from(wi as i8) * i32::from(xi);
    }
    part
}

/// A bias vector borrowed from the blob: a shift byte, then i16 values.
#[derive(Clone, Copy, Debug)]
pub struct QBias<'a>(&'a [u8]);

impl QBias<'_> {
    /// The value at `r` in the layer's output format (0 out of range).
    pub fn get(&self, r: usize) -> i64 {
        // The shift is at most 16 (checked at load): the result fits i32.
        let shift = u32::from(self.0.first().copied().unwrap_or(0)).min(u32::from(MAX_BIAS_SHIFT));
        match self.0.get(1 + 2 * r..3 + 2 * r) {
            Some(&[lo, hi]) => i64::from(i32::from(i16::from_le_bytes([lo, hi])) << shift),
            _ => 0,
        }
    }
}

/// The weights of one quantized LSTM cell.
#[derive(Clone, Copy, Debug)]
pub struct QLstm<'a> {
    /// 4H x input.
    pub w_ih: QMatrix<'a>,
    /// 4H x H.
    pub w_hh: QMatrix<'a>,
    /// 4H, Q24.
    pub bias: QBias<'a>,
    /// Hidden size H.
    pub hidden: usize,
}

/// A validated fixed-point model borrowing its blob.
#[derive(Clone, Copy, Debug)]
pub struct QModel<'a> {
    dims: Dims,
    kind: WeightKind,
    frac_in: u32,
    frac_emb: u32,
    pub(crate) embed_w: QMatrix<'a>,
    pub(crate) embed_b: QBias<'a>,
    pub(crate) encoder: QLstm<'a>,
    pub(crate) decoder: QLstm<'a>,
    pub(crate) proj_w: QMatrix<'a>,
    pub(crate) proj_b: QBias<'a>,
}

/// How many requantization records a matrix of `rows` rows carries.
pub const fn requant_records(rows: usize, per_matrix: bool) -> usize {
    if per_matrix && rows > 0 { 1 } else { rows }
}

/// Byte length of the fixed-point payload for these dimensions, weight width and scale granularity (the dimensions
/// validated).
pub fn payload_len(dims: &Dims, kind: WeightKind, per_matrix: bool) -> usize {
    let mut total = 4;
    for (rows, cols, is_matrix) in blocks(dims) {
        total += if is_matrix {
            REQUANT_BYTES * requant_records(rows, per_matrix) + rows * cols * kind.bytes()
        } else if rows == 0 {
            // The intention model's absent decoder bias takes no bytes.
            0
        } else {
            1 + 2 * rows
        };
    }
    total
}

/// The blocks in payload order: (rows, cols, is a matrix). Absent decoder blocks have zero rows.
pub(crate) fn blocks(dims: &Dims) -> [(usize, usize, bool); 10] {
    let f = usize::from(dims.features);
    let e = usize::from(dims.embed);
    let h = usize::from(dims.hidden);
    let v = usize::from(dims.vocab);
    let dec = if dims.kind == ModelKind::Anticipation { 4 * h } else { 0 };
    [
        (e, f, true),
        (e, 1, false),
        (4 * h, e, true),
        (4 * h, h, true),
        (4 * h, 1, false),
        (dec, v + 1, true),
        (dec, h, true),
        (dec, 1, false),
        (v, h, true),
        (v, 1, false),
    ]
}

/// Loads a fixed-point blob in place: checks the header, checksum, payload length and every requantization record.
/// The returned model borrows `blob`.
pub fn load(blob: &[u8]) -> Result<QModel<'_>, LoadError> {
    let header = read_header(blob)?;
    let kind = match header.scalar {
        ScalarKind::I8 => WeightKind::I8,
        ScalarKind::I16 => WeightKind::I16,
        ScalarKind::F32 => return Err(LoadError::ScalarKindMismatch { found: ScalarKind::F32 }),
    };
    let dims = header.dims;
    let payload = blob.get(HEADER_LEN..).unwrap_or(&[]);
    let (frac_in, frac_emb, per_matrix) = match payload.get(..4) {
        Some(&[fi, fe, g, 0]) if fi <= 15 && fe <= 15 && g <= 1 => (u32::from(fi), u32::from(fe), g == 1),
        _ => return Err(LoadError::Payload),
    };
    let expected = payload_len(&dims, kind, per_matrix);
    if payload.len() != expected {
        return Err(LoadError::PayloadLength { expected, got: payload.len() });
    }
    let mut at = 4usize;
    let mut mats = [QMatrix { kind, per_matrix, rows: 0, cols: 0, requant: &[], weights: &[] }; 6];
    let mut biases = [QBias(&[]); 4];
    let (mut mi, mut bi) = (0usize, 0usize);
    for (rows, cols, is_matrix) in blocks(&dims) {
        if is_matrix {
            let records = requant_records(rows, per_matrix);
            let requant = payload.get(at..at + REQUANT_BYTES * records).unwrap_or(&[]);
            at += REQUANT_BYTES * records;
            let weights = payload.get(at..at + rows * cols * kind.bytes()).unwrap_or(&[]);
            at += rows * cols * kind.bytes();
            for r in 0..records {
                let q = requant_at(requant, r);
                if !q.is_valid() {
                    return Err(LoadError::BadRequant { block: mi as u8, row: r });
                }
            }
            if let Some(m) = mats.get_mut(mi) {
                *m = QMatrix { kind, per_matrix, rows, cols, requant, weights };
            }
            mi += 1;
        } else if rows == 0 {
            bi += 1;
        } else {
            let bytes = payload.get(at..at + 1 + 2 * rows).unwrap_or(&[]);
            if bytes.first().is_none_or(|&s| s > MAX_BIAS_SHIFT) {
                return Err(LoadError::BadBiasShift { block: bi as u8 });
            }
            if let Some(b) = biases.get_mut(bi) {
                *b = QBias(bytes);
            }
            at += 1 + 2 * rows;
            bi += 1;
        }
    }
    let [embed_w, enc_ih, enc_hh, dec_ih, dec_hh, proj_w] = mats;
    let [embed_b, enc_b, dec_b, proj_b] = biases;
    let h = usize::from(dims.hidden);
    Ok(QModel {
        dims,
        kind,
        frac_in,
        frac_emb,
        embed_w,
        embed_b,
        encoder: QLstm { w_ih: enc_ih, w_hh: enc_hh, bias: enc_b, hidden: h },
        decoder: QLstm { w_ih: dec_ih, w_hh: dec_hh, bias: dec_b, hidden: h },
        proj_w,
        proj_b,
    })
}

impl QModel<'_> {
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
}

/// The matrices in payload order, as fixed-point load errors number them.
pub const MATRIX_NAMES: [&str; 6] =
    ["embed.weight", "encoder.weight_ih", "encoder.weight_hh", "decoder.weight_ih", "decoder.weight_hh", "proj.weight"];
/// The bias vectors in payload order, as fixed-point load errors number them.
pub const BIAS_NAMES: [&str; 4] = ["embed.bias", "encoder.bias", "decoder.bias", "proj.bias"];

/// A sensor value in a model's input format: `round(x * 2^frac_in)` (ties away from zero), saturated to i16, NaN to 0.
/// This is the controller's front end, where readings arrive as floats; the fixed-point path itself never executes a
/// float operation, and a controller without an FPU produces its i16 readings directly.
pub fn quantize_input(x: f32, frac_in: u32) -> i16 {
    // Scaling by a power of two is exact in f32 (short of overflow, which saturates below).
    let scaled = x * (1u32 << frac_in.min(15)) as f32;
    libm::roundf(scaled) as i16
}
