//! Forward and backward passes (backpropagation through time by hand) of both models, on mini-batches.
//!
//! Data are batch-major and stacked time-major: row `t * B + b` (or, for ragged intention batches, row
//! `off[t] + b`) holds sample `b` at step `t`, so every product is one `[rows x in] x [in x out]` GEMM. Products
//! that do not depend on the recurrence (embedding, encoder input, projection, and every weight gradient) run once
//! over all the steps' rows; only the recurrent `h W_hh^T` products run step by step. The parameters and the
//! gradients are flat vectors in `predictor_core::Dims::layout()` order, so the weights PyTorch-style row-major
//! `out x in` matrices are used through transposed views, never copied.
//!
//! All buffers live in the workspaces ([`AnticipationWork`], [`IntentionWork`]) and only grow: after the first
//! batch of the largest size there is no allocation in the training loop (the GEMM library's small packing buffer
//! aside).

use predictor_core::model::Layout;
use predictor_core::{Activation, DecoderStart, Dims};

use super::float::{Float, MatRef, gemm};
use super::windows::Windows;
use crate::data::Dataset;

/// The sizes the passes need, read from [`Dims`] (which is not validated: the trainer supports sizes beyond the
/// controller's capacities).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Net {
    pub f: usize,
    pub e: usize,
    pub h: usize,
    pub v: usize,
    pub act: Activation,
    pub start: DecoderStart,
    pub layout: Layout,
}

impl Net {
    pub fn new(dims: &Dims) -> Net {
        Net {
            f: usize::from(dims.features),
            e: usize::from(dims.embed),
            h: usize::from(dims.hidden),
            v: usize::from(dims.vocab),
            act: dims.activation,
            start: dims.decoder_start,
            layout: dims.layout(),
        }
    }
}

/// What the decoder reads after its first step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Feed {
    /// The previous target.
    Teacher,
    /// The model's own previous argmax.
    Free,
    /// The model's own argmax where the pre-drawn uniform is below this probability, else the target.
    Scheduled(f32),
}

/// Grows `v` to at least `len` elements.
fn ensure<T: Float>(v: &mut Vec<T>, len: usize) {
    if v.len() < len {
        v.resize(len, T::ZERO);
    }
}

fn blk<T>(p: &[T], r: (usize, usize)) -> &[T] {
    &p[r.0..r.1]
}

/// The gradient blocks, split so that several can be borrowed mutably at once.
pub(crate) struct Grads<'a, T> {
    pub embed_w: &'a mut [T],
    pub embed_b: &'a mut [T],
    pub enc_w_ih: &'a mut [T],
    pub enc_w_hh: &'a mut [T],
    pub enc_b: &'a mut [T],
    pub dec_w_ih: &'a mut [T],
    pub dec_w_hh: &'a mut [T],
    pub dec_b: &'a mut [T],
    pub proj_w: &'a mut [T],
    pub proj_b: &'a mut [T],
}

impl<'a, T> Grads<'a, T> {
    pub fn split(g: &'a mut [T], l: &Layout) -> Self {
        let (embed_w, rest) = g.split_at_mut(l.embed_w.1 - l.embed_w.0);
        let (embed_b, rest) = rest.split_at_mut(l.embed_b.1 - l.embed_b.0);
        let (enc_w_ih, rest) = rest.split_at_mut(l.enc_w_ih.1 - l.enc_w_ih.0);
        let (enc_w_hh, rest) = rest.split_at_mut(l.enc_w_hh.1 - l.enc_w_hh.0);
        let (enc_b, rest) = rest.split_at_mut(l.enc_b.1 - l.enc_b.0);
        let (dec_w_ih, rest) = rest.split_at_mut(l.dec_w_ih.1 - l.dec_w_ih.0);
        let (dec_w_hh, rest) = rest.split_at_mut(l.dec_w_hh.1 - l.dec_w_hh.0);
        let (dec_b, rest) = rest.split_at_mut(l.dec_b.1 - l.dec_b.0);
        let (proj_w, proj_b) = rest.split_at_mut(l.proj_w.1 - l.proj_w.0);
        Grads { embed_w, embed_b, enc_w_ih, enc_w_hh, enc_b, dec_w_ih, dec_w_hh, dec_b, proj_w, proj_b }
    }
}

/// `acc[j] += sum_r m[r][j]` over the first `rows` rows of the row-major `m` of width `acc.len()`.
fn add_col_sums<T: Float>(acc: &mut [T], m: &[T], rows: usize) {
    let w = acc.len();
    for row in m[..rows * w].chunks_exact(w) {
        for (a, &x) in acc.iter_mut().zip(row) {
            *a += x;
        }
    }
}

/// Copies `bias` into each of the first `rows` rows of `m`.
fn fill_rows<T: Float>(m: &mut [T], bias: &[T], rows: usize) {
    for row in m[..rows * bias.len()].chunks_exact_mut(bias.len()) {
        row.copy_from_slice(bias);
    }
}

/// Index of the largest entry, the lowest on ties (as `predictor_core::host::argmax`).
fn argmax<T: Float>(xs: &[T]) -> usize {
    let mut best = 0;
    for (i, &x) in xs.iter().enumerate() {
        if x > xs[best] {
            best = i;
        }
    }
    best
}

/// The embedding layer `act(W_e x + b_e)` with inverted dropout on its output.
#[derive(Debug, Default)]
pub(crate) struct Embed<T> {
    /// Inputs, rows x F.
    pub x: Vec<T>,
    /// Activations, rows x E.
    e: Vec<T>,
    /// Dropout multipliers (0 or 1/(1-p)), rows x E; used when `dropout` is set.
    pub mask: Vec<T>,
    /// Dropped activations (the encoder's input) when `dropout` is set.
    ed: Vec<T>,
    /// Gradient with respect to the output, rows x E.
    pub d_out: Vec<T>,
    pub dropout: bool,
    rows: usize,
}

impl<T: Float> Embed<T> {
    fn configure(&mut self, net: &Net, rows: usize) {
        self.rows = rows;
        ensure(&mut self.x, rows * net.f);
        ensure(&mut self.e, rows * net.e);
        ensure(&mut self.mask, rows * net.e);
        ensure(&mut self.ed, rows * net.e);
        ensure(&mut self.d_out, rows * net.e);
    }

    /// The layer's output (after dropout), rows x E.
    fn out(&self, net: &Net) -> &[T] {
        let n = self.rows * net.e;
        if self.dropout { &self.ed[..n] } else { &self.e[..n] }
    }

    fn forward(&mut self, net: &Net, p: &[T]) {
        let (rows, f, e) = (self.rows, net.f, net.e);
        let out = &mut self.e[..rows * e];
        fill_rows(out, blk(p, net.layout.embed_b), rows);
        gemm(T::ONE, MatRef::new(&self.x, rows, f), MatRef::new(blk(p, net.layout.embed_w), e, f).t(), T::ONE, out);
        match net.act {
            Activation::Identity => {}
            Activation::Relu => {
                for v in out.iter_mut() {
                    *v = if *v > T::ZERO { *v } else { T::ZERO };
                }
            }
            Activation::Tanh => T::tanh_in_place(out),
        }
        if self.dropout {
            for ((d, &v), &m) in self.ed[..rows * e].iter_mut().zip(out.iter()).zip(&self.mask) {
                *d = v * m;
            }
        }
    }

    /// Backward from `d_out`; accumulates the weight and bias gradients.
    fn backward(&mut self, net: &Net, g: &mut Grads<'_, T>) {
        let (rows, f, e) = (self.rows, net.f, net.e);
        let d = &mut self.d_out[..rows * e];
        if self.dropout {
            for (d, &m) in d.iter_mut().zip(&self.mask) {
                *d *= m;
            }
        }
        match net.act {
            Activation::Identity => {}
            Activation::Relu => {
                for (d, &y) in d.iter_mut().zip(&self.e) {
                    *d = if y > T::ZERO { *d } else { T::ZERO };
                }
            }
            Activation::Tanh => {
                for (d, &y) in d.iter_mut().zip(&self.e) {
                    *d *= T::ONE - y * y;
                }
            }
        }
        gemm(T::ONE, MatRef::new(d, rows, e).t(), MatRef::new(&self.x, rows, f), T::ONE, g.embed_w);
        add_col_sums(g.embed_b, d, rows);
    }
}

/// One LSTM layer unrolled over a (possibly ragged) sequence of steps: step `t` has `n[t]` active rows, a
/// non-increasing count, stored from row `off[t]`.
#[derive(Debug, Default)]
pub(crate) struct Lstm<T> {
    h: usize,
    off: Vec<usize>,
    n: Vec<usize>,
    /// Gate pre-activations, then activations (i, f, g, o), rows x 4H. The caller fills each step's rows with the
    /// input contribution plus bias before [`Lstm::step`].
    pub gates: Vec<T>,
    c: Vec<T>,
    tc: Vec<T>,
    /// Hidden states, rows x H.
    pub hs: Vec<T>,
    /// The previous hidden state of each row, rows x H (step 0: the initial state).
    hprev: Vec<T>,
    /// The initial cell state, `n[0] x H`.
    c0: Vec<T>,
    zero_init: bool,
    /// 4H multipliers of the gate pre-activations: 2 on the g gate, 1 elsewhere.
    gate_scale: Vec<T>,
    /// Gate pre-activation gradients, rows x 4H.
    pub dz: Vec<T>,
    /// Gradient arriving at each hidden state from outside the recurrence, rows x H.
    pub dh_ext: Vec<T>,
    /// After [`Lstm::backward`]: the gradient with respect to the initial hidden state, `n[0] x H`.
    pub dh_rec: Vec<T>,
    /// After [`Lstm::backward`]: the gradient with respect to the initial cell state, `n[0] x H`.
    pub dc_rec: Vec<T>,
}

impl<T: Float> Lstm<T> {
    /// Sets the step counts and sizes the buffers; `zero_init` when the initial state is zero (else set it with
    /// [`Lstm::initial_mut`]).
    fn configure(&mut self, h: usize, counts: impl IntoIterator<Item = usize>, zero_init: bool) {
        self.h = h;
        self.zero_init = zero_init;
        self.gate_scale.clear();
        self.gate_scale.extend((0..4 * h).map(|j| if (2 * h..3 * h).contains(&j) { T::ONE + T::ONE } else { T::ONE }));
        self.n.clear();
        self.n.extend(counts);
        self.off.clear();
        let mut at = 0;
        for &n in &self.n {
            self.off.push(at);
            at += n;
        }
        self.off.push(at);
        let batch = self.n.first().copied().unwrap_or(0);
        ensure(&mut self.gates, at * 4 * h);
        ensure(&mut self.c, at * h);
        ensure(&mut self.tc, at * h);
        ensure(&mut self.hs, at * h);
        ensure(&mut self.hprev, at * h);
        ensure(&mut self.c0, batch * h);
        ensure(&mut self.dz, at * 4 * h);
        ensure(&mut self.dh_ext, at * h);
        ensure(&mut self.dh_rec, batch * h);
        ensure(&mut self.dc_rec, batch * h);
        if zero_init {
            self.hprev[..batch * h].fill(T::ZERO);
            self.c0[..batch * h].fill(T::ZERO);
        }
    }

    fn rows(&self) -> usize {
        self.off.last().copied().unwrap_or(0)
    }

    /// The rows of step `t`.
    fn step_rows(&self, t: usize) -> (usize, usize) {
        (self.off[t], self.n[t])
    }

    /// The initial hidden and cell states (`n[0] x H` each).
    fn initial_mut(&mut self) -> (&mut [T], &mut [T]) {
        let n = self.n[0] * self.h;
        (&mut self.hprev[..n], &mut self.c0[..n])
    }

    /// The state after step `t`: hidden and cell rows.
    fn state(&self, t: usize) -> (&[T], &[T]) {
        let (o, n) = self.step_rows(t);
        let r = o * self.h..(o + n) * self.h;
        (&self.hs[r.clone()], &self.c[r])
    }

    /// Runs step `t`, whose gate rows already hold `W_ih x + b`.
    fn step(&mut self, t: usize, w_hh: &[T]) {
        let h = self.h;
        let (o, n) = self.step_rows(t);
        if t > 0 {
            let po = self.off[t - 1];
            self.hprev[o * h..(o + n) * h].copy_from_slice(&self.hs[po * h..(po + n) * h]);
        }
        let g = &mut self.gates[o * 4 * h..(o + n) * 4 * h];
        if t > 0 || !self.zero_init {
            gemm(
                T::ONE,
                MatRef::new(&self.hprev[o * h..(o + n) * h], n, h),
                MatRef::new(w_hh, 4 * h, h).t(),
                T::ONE,
                g,
            );
        }
        // One vectorisable pass per row: sigma(s x) with s = 2 on the g gate, then tanh x = 2 sigma(2x) - 1 there.
        for row in g.chunks_exact_mut(4 * h) {
            for (x, &s) in row.iter_mut().zip(&self.gate_scale) {
                *x = T::ONE / (T::ONE + (-(s * *x)).exp());
            }
            for x in &mut row[2 * h..3 * h] {
                *x = *x + *x - T::ONE;
            }
        }
        let (c_done, c_cur) = self.c.split_at_mut(o * h);
        let c_cur = &mut c_cur[..n * h];
        let c_prev = if t == 0 { &self.c0[..n * h] } else { &c_done[self.off[t - 1] * h..][..n * h] };
        for ((row, c), cp) in g.chunks_exact(4 * h).zip(c_cur.chunks_exact_mut(h)).zip(c_prev.chunks_exact(h)) {
            let (i, rest) = row.split_at(h);
            let (f, rest) = rest.split_at(h);
            let gg = &rest[..h];
            for j in 0..h {
                c[j] = f[j] * cp[j] + i[j] * gg[j];
            }
        }
        let tc = &mut self.tc[o * h..(o + n) * h];
        tc.copy_from_slice(c_cur);
        T::tanh_in_place(tc);
        let hs = &mut self.hs[o * h..(o + n) * h];
        for ((hr, row), tcr) in hs.chunks_exact_mut(h).zip(g.chunks_exact(4 * h)).zip(tc.chunks_exact(h)) {
            let og = &row[3 * h..];
            for j in 0..h {
                hr[j] = og[j] * tcr[j];
            }
        }
    }

    /// Backpropagates through every step: fills `dz` and leaves the initial-state gradients in `dh_rec`, `dc_rec`.
    /// `ext` reads `dh_ext`; `final_hc` is the gradient with respect to each row's last state.
    fn backward(&mut self, w_hh: &[T], ext: bool, final_hc: Option<(&[T], &[T])>) {
        let h = self.h;
        let batch = self.n[0] * h;
        match final_hc {
            Some((dh, dc)) => {
                self.dh_rec[..batch].copy_from_slice(&dh[..batch]);
                self.dc_rec[..batch].copy_from_slice(&dc[..batch]);
            }
            None => {
                self.dh_rec[..batch].fill(T::ZERO);
                self.dc_rec[..batch].fill(T::ZERO);
            }
        }
        for t in (0..self.n.len()).rev() {
            let (o, n) = self.step_rows(t);
            let g = &self.gates[o * 4 * h..(o + n) * 4 * h];
            let tc = &self.tc[o * h..(o + n) * h];
            let c_prev = if t == 0 { &self.c0[..n * h] } else { &self.c[self.off[t - 1] * h..][..n * h] };
            let dz = &mut self.dz[o * 4 * h..(o + n) * 4 * h];
            let dh_ext = &self.dh_ext[o * h..(o + n) * h];
            for r in 0..n {
                let row = &g[r * 4 * h..(r + 1) * 4 * h];
                let dzr = &mut dz[r * 4 * h..(r + 1) * 4 * h];
                let dhr = &mut self.dh_rec[r * h..(r + 1) * h];
                let dcr = &mut self.dc_rec[r * h..(r + 1) * h];
                let tcr = &tc[r * h..(r + 1) * h];
                let cpr = &c_prev[r * h..(r + 1) * h];
                let ext_r = &dh_ext[r * h..(r + 1) * h];
                for j in 0..h {
                    let (i, f, gg, og) = (row[j], row[h + j], row[2 * h + j], row[3 * h + j]);
                    let dh = if ext { ext_r[j] + dhr[j] } else { dhr[j] };
                    let tcj = tcr[j];
                    let dc = dcr[j] + dh * og * (T::ONE - tcj * tcj);
                    dcr[j] = dc * f;
                    dzr[j] = dc * gg * i * (T::ONE - i);
                    dzr[h + j] = dc * cpr[j] * f * (T::ONE - f);
                    dzr[2 * h + j] = dc * i * (T::ONE - gg * gg);
                    dzr[3 * h + j] = dh * tcj * og * (T::ONE - og);
                }
            }
            if t > 0 || !self.zero_init {
                gemm(
                    T::ONE,
                    MatRef::new(&self.dz[o * 4 * h..], n, 4 * h),
                    MatRef::new(w_hh, 4 * h, h),
                    T::ZERO,
                    &mut self.dh_rec[..n * h],
                );
            }
        }
    }

    /// `dW_hh += dz^T hprev`, `db += sum dz`.
    fn grad_hh_bias(&self, dw_hh: &mut [T], db: &mut [T]) {
        let h = self.h;
        let rows = self.rows();
        let start = if self.zero_init { self.off.get(1).copied().unwrap_or(rows) } else { 0 };
        let m = rows - start;
        if m > 0 {
            gemm(
                T::ONE,
                MatRef::new(&self.dz[start * 4 * h..], m, 4 * h).t(),
                MatRef::new(&self.hprev[start * h..], m, h),
                T::ONE,
                dw_hh,
            );
        }
        add_col_sums(db, &self.dz, rows);
    }
}

/// Log-softmax cross-entropy of each row: turns `logits` (rows x v) into probabilities and returns
/// `sum_r weight(r) * -log p_r[target_r]` accumulated in f64.
fn softmax_xent<T: Float>(logits: &mut [T], v: usize, targets: &[u16], weight: impl Fn(usize) -> f64) -> f64 {
    let mut loss = 0.0f64;
    for (r, (row, &y)) in logits.chunks_exact_mut(v).zip(targets).enumerate() {
        let mut m = row[0];
        for &z in row.iter() {
            if z > m {
                m = z;
            }
        }
        let zy = row[usize::from(y)];
        let mut sum = T::ZERO;
        for z in row.iter_mut() {
            *z = (*z - m).exp();
            sum += *z;
        }
        let inv = T::ONE / sum;
        for z in row.iter_mut() {
            *z *= inv;
        }
        // -log p_y = log(sum) - (z_y - m).
        loss += weight(r) * (sum.ln() - (zy - m)).to_f64();
    }
    loss
}

/// `d[r] = weight(r) * (p[r] - onehot(target_r))`.
fn xent_grad<T: Float>(probs: &[T], d: &mut [T], v: usize, targets: &[u16], weight: impl Fn(usize) -> T) {
    for (r, ((p, dr), &y)) in probs.chunks_exact(v).zip(d.chunks_exact_mut(v)).zip(targets).enumerate() {
        let w = weight(r);
        for (dz, &pz) in dr.iter_mut().zip(p) {
            *dz = w * pz;
        }
        dr[usize::from(y)] -= w;
    }
}

/// Counts the rows whose argmax equals the target.
fn count_correct<T: Float>(probs: &[T], v: usize, targets: &[u16]) -> usize {
    probs.chunks_exact(v).zip(targets).filter(|(p, y)| argmax(p) == usize::from(**y)).count()
}

/// Workspace of the anticipation model for batches of up to any size (buffers grow to the largest seen).
#[derive(Debug)]
pub(crate) struct AnticipationWork<T> {
    pub net: Net,
    w: usize,
    n: usize,
    b: usize,
    pub emb: Embed<T>,
    enc: Lstm<T>,
    dec: Lstm<T>,
    /// (V+1) x 4H: decoder input column `c` plus the decoder bias, row `c`.
    table: Vec<T>,
    /// Gradient of `table`, (V+1) x 4H.
    dtable: Vec<T>,
    /// N x B decoder inputs fed (step-major).
    tokens: Vec<u16>,
    /// N x B targets (step-major).
    targets: Vec<u16>,
    /// B last observed labels.
    last_obs: Vec<u16>,
    /// N x B uniforms for scheduled sampling.
    pub uniforms: Vec<f32>,
    /// N·B x V logits, probabilities after the forward pass.
    pub probs: Vec<T>,
    dlogits: Vec<T>,
}

impl<T: Float> AnticipationWork<T> {
    pub fn new(net: Net, window: usize, horizon: usize) -> Self {
        AnticipationWork {
            net,
            w: window,
            n: horizon,
            b: 0,
            emb: Embed::default(),
            enc: Lstm::default(),
            dec: Lstm::default(),
            table: vec![T::ZERO; (net.v + 1) * 4 * net.h],
            dtable: vec![T::ZERO; (net.v + 1) * 4 * net.h],
            tokens: Vec::new(),
            targets: Vec::new(),
            last_obs: Vec::new(),
            uniforms: Vec::new(),
            probs: Vec::new(),
            dlogits: Vec::new(),
        }
    }

    /// Current batch size.
    pub fn batch(&self) -> usize {
        self.b
    }

    /// Number of embedding outputs of the batch (the dropout mask's length).
    pub fn mask_len(&self) -> usize {
        self.w * self.b * self.net.e
    }

    /// Loads the windows `ids` of `win` (frames, targets, last labels) as the current batch.
    pub fn load(&mut self, ds: &Dataset, win: &Windows, ids: &[usize]) {
        let (b, w, n, f) = (ids.len(), self.w, self.n, self.net.f);
        self.b = b;
        self.emb.configure(&self.net, w * b);
        self.enc.configure(self.net.h, std::iter::repeat_n(b, w), true);
        self.dec.configure(self.net.h, std::iter::repeat_n(b, n), false);
        self.tokens.resize(n * b, 0);
        self.targets.resize(n * b, 0);
        self.last_obs.resize(b, 0);
        if self.uniforms.len() < n * b {
            self.uniforms.resize(n * b, 0.0);
        }
        ensure(&mut self.probs, n * b * self.net.v);
        ensure(&mut self.dlogits, n * b * self.net.v);
        for (k, &id) in ids.iter().enumerate() {
            for t in 0..w {
                let dst = &mut self.emb.x[(t * b + k) * f..(t * b + k + 1) * f];
                for (d, &s) in dst.iter_mut().zip(win.frame(ds, id, t)) {
                    *d = T::from_f32(s);
                }
            }
            for (s, &y) in win.target(id).iter().enumerate() {
                self.targets[s * b + k] = y;
            }
            self.last_obs[k] = win.last_observed(ds, id);
        }
    }

    /// Forward pass over the loaded batch; returns the mean over the batch of the summed step cross-entropies.
    /// With `emb.dropout` set, `emb.mask` must hold the batch's mask; with [`Feed::Scheduled`], `uniforms` the
    /// batch's N x B draws.
    pub fn forward(&mut self, p: &[T], feed: Feed) -> f64 {
        let net = self.net;
        let (b, w, n, h, v) = (self.b, self.w, self.n, net.h, net.v);
        let l = &net.layout;
        // Embedding and encoder.
        self.emb.forward(&net, p);
        let rows = w * b;
        fill_rows(&mut self.enc.gates, blk(p, l.enc_b), rows);
        gemm(
            T::ONE,
            MatRef::new(self.emb.out(&net), rows, net.e),
            MatRef::new(blk(p, l.enc_w_ih), 4 * h, net.e).t(),
            T::ONE,
            &mut self.enc.gates,
        );
        let enc_hh = blk(p, l.enc_w_hh);
        for t in 0..w {
            self.enc.step(t, enc_hh);
        }
        // Decoder from the encoder's final state.
        {
            let (hw, cw) = self.enc.state(w - 1);
            let (h0, c0) = self.dec.initial_mut();
            h0.copy_from_slice(hw);
            c0.copy_from_slice(cw);
        }
        let dec_ih = blk(p, l.dec_w_ih);
        let dec_b = blk(p, l.dec_b);
        for (c, row) in self.table.chunks_exact_mut(4 * h).enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = dec_ih[j * (v + 1) + c] + dec_b[j];
            }
        }
        let dec_hh = blk(p, l.dec_w_hh);
        let (proj_w, proj_b) = (blk(p, l.proj_w), blk(p, l.proj_b));
        let stepwise = feed != Feed::Teacher;
        for s in 0..n {
            for k in 0..b {
                let tok = if s == 0 {
                    match net.start {
                        DecoderStart::StartToken => v as u16,
                        DecoderStart::LastObserved => self.last_obs[k],
                    }
                } else {
                    let own = || argmax(&self.probs[((s - 1) * b + k) * v..((s - 1) * b + k + 1) * v]) as u16;
                    match feed {
                        Feed::Teacher => self.targets[(s - 1) * b + k],
                        Feed::Free => own(),
                        Feed::Scheduled(prob) => {
                            if self.uniforms[s * b + k] < prob {
                                own()
                            } else {
                                self.targets[(s - 1) * b + k]
                            }
                        }
                    }
                };
                self.tokens[s * b + k] = tok;
                let src = &self.table[usize::from(tok) * 4 * h..(usize::from(tok) + 1) * 4 * h];
                self.dec.gates[(s * b + k) * 4 * h..(s * b + k + 1) * 4 * h].copy_from_slice(src);
            }
            self.dec.step(s, dec_hh);
            if stepwise {
                // Only the logits are needed for the next input; their order (argmax) is the same as the
                // probabilities', which the softmax below computes for all steps at once.
                let out = &mut self.probs[s * b * v..(s + 1) * b * v];
                fill_rows(out, proj_b, b);
                gemm(T::ONE, MatRef::new(&self.dec.hs[s * b * h..], b, h), MatRef::new(proj_w, v, h).t(), T::ONE, out);
            }
        }
        let out = &mut self.probs[..n * b * v];
        if !stepwise {
            fill_rows(out, proj_b, n * b);
            gemm(T::ONE, MatRef::new(&self.dec.hs, n * b, h), MatRef::new(proj_w, v, h).t(), T::ONE, out);
        }
        let inv_b = 1.0 / b as f64;
        softmax_xent(out, v, &self.targets[..n * b], |_| inv_b)
    }

    /// Number of decoder steps whose argmax equals the target, and the number of steps.
    pub fn correct(&self) -> (usize, usize) {
        let m = self.n * self.b;
        (count_correct(&self.probs[..m * self.net.v], self.net.v, &self.targets[..m]), m)
    }

    /// The probabilities of sample `k` at decoder step `s` (after [`AnticipationWork::forward`]).
    #[cfg(test)]
    pub fn step_probs(&self, k: usize, s: usize) -> &[T] {
        let v = self.net.v;
        &self.probs[(s * self.b + k) * v..(s * self.b + k + 1) * v]
    }

    /// Backward pass of the last forward pass; adds the gradient of its loss to `grad`.
    pub fn backward(&mut self, p: &[T], grad: &mut [T]) {
        let net = self.net;
        let (b, w, n, h, v, e) = (self.b, self.w, self.n, net.h, net.v, net.e);
        let l = &net.layout;
        let mut g = Grads::split(grad, l);
        // Projection.
        let m = n * b;
        let inv_b = T::from_f64(1.0 / b as f64);
        xent_grad(&self.probs[..m * v], &mut self.dlogits[..m * v], v, &self.targets[..m], |_| inv_b);
        let dlog = &self.dlogits[..m * v];
        gemm(T::ONE, MatRef::new(dlog, m, v).t(), MatRef::new(&self.dec.hs, m, h), T::ONE, g.proj_w);
        add_col_sums(g.proj_b, dlog, m);
        gemm(T::ONE, MatRef::new(dlog, m, v), MatRef::new(blk(p, l.proj_w), v, h), T::ZERO, &mut self.dec.dh_ext);
        // Decoder.
        self.dec.backward(blk(p, l.dec_w_hh), true, None);
        self.dec.grad_hh_bias(g.dec_w_hh, g.dec_b);
        // The one-hot input product is a column gather, so its gradient is a scatter: sum each step's gate gradient
        // into the row of the token it read (contiguous), then add the transposed table into W_ih's columns.
        self.dtable.fill(T::ZERO);
        for (dzr, &tok) in self.dec.dz[..m * 4 * h].chunks_exact(4 * h).zip(&self.tokens) {
            let dst = &mut self.dtable[usize::from(tok) * 4 * h..(usize::from(tok) + 1) * 4 * h];
            for (d, &x) in dst.iter_mut().zip(dzr) {
                *d += x;
            }
        }
        for (c, row) in self.dtable.chunks_exact(4 * h).enumerate() {
            for (j, &x) in row.iter().enumerate() {
                g.dec_w_ih[j * (v + 1) + c] += x;
            }
        }
        // Encoder, from the decoder's initial-state gradient.
        let dh0 = &self.dec.dh_rec[..b * h];
        let dc0 = &self.dec.dc_rec[..b * h];
        self.enc.backward(blk(p, l.enc_w_hh), false, Some((dh0, dc0)));
        self.enc.grad_hh_bias(g.enc_w_hh, g.enc_b);
        let rows = w * b;
        gemm(
            T::ONE,
            MatRef::new(&self.enc.dz, rows, 4 * h).t(),
            MatRef::new(self.emb.out(&net), rows, e),
            T::ONE,
            g.enc_w_ih,
        );
        gemm(
            T::ONE,
            MatRef::new(&self.enc.dz, rows, 4 * h),
            MatRef::new(blk(p, l.enc_w_ih), 4 * h, e),
            T::ZERO,
            &mut self.emb.d_out,
        );
        self.emb.backward(&net, &mut g);
    }
}

/// Workspace of the intention model: batches of whole sequences, sorted by decreasing length so that the sequences
/// still running at step t are the first `n[t]` rows.
#[derive(Debug)]
pub(crate) struct IntentionWork<T> {
    pub net: Net,
    b: usize,
    pub emb: Embed<T>,
    enc: Lstm<T>,
    /// Labels of the stacked rows.
    labels: Vec<u16>,
    /// Loss weight of each stacked row: 1 / (sequence length x batch size).
    weights: Vec<f64>,
    order: Vec<(usize, usize)>,
    counts: Vec<usize>,
    /// rows x V probabilities after the forward pass.
    pub probs: Vec<T>,
    dlogits: Vec<T>,
}

impl<T: Float> IntentionWork<T> {
    pub fn new(net: Net) -> Self {
        IntentionWork {
            net,
            b: 0,
            emb: Embed::default(),
            enc: Lstm::default(),
            labels: Vec::new(),
            weights: Vec::new(),
            order: Vec::new(),
            counts: Vec::new(),
            probs: Vec::new(),
            dlogits: Vec::new(),
        }
    }

    /// Number of stacked rows (frames) of the batch (the dropout mask has `rows() x E` entries).
    pub fn rows(&self) -> usize {
        self.enc.rows()
    }

    /// Loads the (non-empty) sequences `seqs` of `ds` as the current batch.
    pub fn load(&mut self, ds: &Dataset, seqs: impl IntoIterator<Item = usize>) {
        let f = self.net.f;
        self.order.clear();
        self.order.extend(seqs.into_iter().map(|s| (ds.sequences[s].len(), s)));
        self.b = self.order.len();
        // Longest first; ties keep the given order.
        self.order.sort_by_key(|o| std::cmp::Reverse(o.0));
        let t_max = self.order.first().map_or(0, |o| o.0);
        self.counts.clear();
        for t in 0..t_max {
            self.counts.push(self.order.iter().take_while(|o| o.0 > t).count());
        }
        self.enc.configure(self.net.h, self.counts.iter().copied(), true);
        let rows = self.enc.rows();
        self.emb.configure(&self.net, rows);
        self.labels.resize(rows, 0);
        self.weights.resize(rows, 0.0);
        ensure(&mut self.probs, rows * self.net.v);
        ensure(&mut self.dlogits, rows * self.net.v);
        let mut row = 0;
        for (t, &n) in self.counts.iter().enumerate() {
            for &(len, s) in &self.order[..n] {
                let seq = &ds.sequences[s];
                for (d, &x) in self.emb.x[row * f..(row + 1) * f].iter_mut().zip(seq.frame(t, f)) {
                    *d = T::from_f32(x);
                }
                self.labels[row] = seq.labels[t];
                self.weights[row] = 1.0 / (len as f64 * self.b as f64);
                row += 1;
            }
        }
    }

    /// Forward pass; returns the mean over the batch's sequences of their mean per-frame cross-entropy.
    pub fn forward(&mut self, p: &[T]) -> f64 {
        let net = self.net;
        let (h, v) = (net.h, net.v);
        let l = &net.layout;
        let rows = self.rows();
        self.emb.forward(&net, p);
        fill_rows(&mut self.enc.gates, blk(p, l.enc_b), rows);
        gemm(
            T::ONE,
            MatRef::new(self.emb.out(&net), rows, net.e),
            MatRef::new(blk(p, l.enc_w_ih), 4 * h, net.e).t(),
            T::ONE,
            &mut self.enc.gates,
        );
        let hh = blk(p, l.enc_w_hh);
        for t in 0..self.counts.len() {
            self.enc.step(t, hh);
        }
        let out = &mut self.probs[..rows * v];
        fill_rows(out, blk(p, l.proj_b), rows);
        gemm(T::ONE, MatRef::new(&self.enc.hs, rows, h), MatRef::new(blk(p, l.proj_w), v, h).t(), T::ONE, out);
        let weights = &self.weights;
        softmax_xent(out, v, &self.labels[..rows], |r| weights[r])
    }

    /// Number of frames whose argmax equals the label, and the number of frames.
    pub fn correct(&self) -> (usize, usize) {
        let rows = self.rows();
        (count_correct(&self.probs[..rows * self.net.v], self.net.v, &self.labels[..rows]), rows)
    }

    /// The probabilities after frame `t` of the `k`-th longest sequence of the batch.
    #[cfg(test)]
    pub fn frame_probs(&self, k: usize, t: usize) -> &[T] {
        let (o, n) = self.enc.step_rows(t);
        assert!(k < n);
        let v = self.net.v;
        &self.probs[(o + k) * v..(o + k + 1) * v]
    }

    /// Backward pass of the last forward pass; adds the gradient of its loss to `grad`.
    pub fn backward(&mut self, p: &[T], grad: &mut [T]) {
        let net = self.net;
        let (h, v, e) = (net.h, net.v, net.e);
        let l = &net.layout;
        let mut g = Grads::split(grad, l);
        let rows = self.rows();
        let weights = &self.weights;
        xent_grad(&self.probs[..rows * v], &mut self.dlogits[..rows * v], v, &self.labels[..rows], |r| {
            T::from_f64(weights[r])
        });
        let dlog = &self.dlogits[..rows * v];
        gemm(T::ONE, MatRef::new(dlog, rows, v).t(), MatRef::new(&self.enc.hs, rows, h), T::ONE, g.proj_w);
        add_col_sums(g.proj_b, dlog, rows);
        gemm(T::ONE, MatRef::new(dlog, rows, v), MatRef::new(blk(p, l.proj_w), v, h), T::ZERO, &mut self.enc.dh_ext);
        self.enc.backward(blk(p, l.enc_w_hh), true, None);
        self.enc.grad_hh_bias(g.enc_w_hh, g.enc_b);
        gemm(
            T::ONE,
            MatRef::new(&self.enc.dz, rows, 4 * h).t(),
            MatRef::new(self.emb.out(&net), rows, e),
            T::ONE,
            g.enc_w_ih,
        );
        gemm(
            T::ONE,
            MatRef::new(&self.enc.dz, rows, 4 * h),
            MatRef::new(blk(p, l.enc_w_ih), 4 * h, e),
            T::ZERO,
            &mut self.emb.d_out,
        );
        self.emb.backward(&net, &mut g);
    }
}
