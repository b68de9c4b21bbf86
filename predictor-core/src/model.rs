//! Model dimensions, the flat weight layout, and a validated view of a model's weights.
//!
//! Both models share one flat layout of `f32` weights, every matrix row-major and every LSTM in the layout of
//! PyTorch's `nn.LSTMCell` (gate rows in the order i, f, g, o), so PyTorch weights map one to one:
//!
//! | block | shape | PyTorch |
//! |---|---|---|
//! | `embed.weight` | E x F | `nn.Linear(F, E).weight` |
//! | `embed.bias` | E | `.bias` |
//! | `encoder.weight_ih` | 4H x E | `nn.LSTMCell(E, H).weight_ih` |
//! | `encoder.weight_hh` | 4H x H | `.weight_hh` |
//! | `encoder.bias` | 4H | `.bias_ih + .bias_hh` (added once, in f32) |
//! | `decoder.weight_ih` | 4H x (V+1) | `nn.LSTMCell(V+1, H).weight_ih`; column V is START (anticipation only) |
//! | `decoder.weight_hh` | 4H x H | `.weight_hh` (anticipation only) |
//! | `decoder.bias` | 4H | `.bias_ih + .bias_hh` (anticipation only) |
//! | `proj.weight` | V x H | `nn.Linear(H, V).weight` |
//! | `proj.bias` | V | `.bias` |
//!
//! The intention-recognition model has no decoder blocks: embedding, encoder, projection.

use crate::capacity::{MAX_EMBED, MAX_FEATURES, MAX_HIDDEN, MAX_VOCAB, MAX_WINDOW};
use crate::error::{Field, LoadError};
pub use crate::math::Activation;
use crate::temperature::Temperature;

/// Which of the two models.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ModelKind {
    /// Encoder-decoder anticipation model: observed frames in, future action sequences out.
    Anticipation,
    /// Intention recognition: a distribution over intentions after every frame.
    Intention,
}

/// What the decoder reads at its first step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum DecoderStart {
    /// The START token (input column V).
    StartToken,
    /// The last observed action, which the caller passes to `predict` (the authors' code does this).
    LastObserved,
}

/// How observed frames become the context.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ContextMode {
    /// The encoder state carries over every frame since the last reset; the context is that state.
    Streaming,
    /// The context is the encoding, from the zero state, of the last `W` frames (the paper: W = 3). Fewer frames
    /// than W since a reset are encoded as they are.
    Window(u16),
}

/// Every dimension and option of a model.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Dims {
    /// Which model.
    pub kind: ModelKind,
    /// Input features per frame, F.
    pub features: u16,
    /// Embedding size, E.
    pub embed: u16,
    /// LSTM hidden size, H (encoder and decoder).
    pub hidden: u16,
    /// Number of actions (anticipation, END included) or intentions, V.
    pub vocab: u16,
    /// Embedding activation.
    pub activation: Activation,
    /// Anticipation only: the last action id (V - 1) is END, which is absorbing.
    pub has_end: bool,
    /// Anticipation only: the decoder's first input.
    pub decoder_start: DecoderStart,
    /// How frames become the context.
    pub context: ContextMode,
}

/// Ranges of each block in the flat weight vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Layout {
    /// `embed.weight`, E x F.
    pub embed_w: (usize, usize),
    /// `embed.bias`, E.
    pub embed_b: (usize, usize),
    /// `encoder.weight_ih`, 4H x E.
    pub enc_w_ih: (usize, usize),
    /// `encoder.weight_hh`, 4H x H.
    pub enc_w_hh: (usize, usize),
    /// `encoder.bias`, 4H.
    pub enc_b: (usize, usize),
    /// `decoder.weight_ih`, 4H x (V+1); empty for the intention model.
    pub dec_w_ih: (usize, usize),
    /// `decoder.weight_hh`, 4H x H; empty for the intention model.
    pub dec_w_hh: (usize, usize),
    /// `decoder.bias`, 4H; empty for the intention model.
    pub dec_b: (usize, usize),
    /// `proj.weight`, V x H.
    pub proj_w: (usize, usize),
    /// `proj.bias`, V.
    pub proj_b: (usize, usize),
    /// Total number of weights.
    pub total: usize,
}

impl Layout {
    /// Every block with its name (the table above; PyTorch's tensor names without their module prefix variants),
    /// in layout order; an intention model's decoder blocks are empty ranges.
    pub fn blocks(&self) -> [(&'static str, (usize, usize)); 10] {
        [
            ("embed.weight", self.embed_w),
            ("embed.bias", self.embed_b),
            ("encoder.weight_ih", self.enc_w_ih),
            ("encoder.weight_hh", self.enc_w_hh),
            ("encoder.bias", self.enc_b),
            ("decoder.weight_ih", self.dec_w_ih),
            ("decoder.weight_hh", self.dec_w_hh),
            ("decoder.bias", self.dec_b),
            ("proj.weight", self.proj_w),
            ("proj.bias", self.proj_b),
        ]
    }
}

impl Dims {
    /// The paper's anticipation model: F features, E = 50, H = 20, V actions with END, ReLU, window of 3.
    pub fn paper_anticipation(features: u16, vocab: u16) -> Dims {
        Dims {
            kind: ModelKind::Anticipation,
            features,
            embed: 50,
            hidden: 20,
            vocab,
            activation: Activation::Relu,
            has_end: true,
            decoder_start: DecoderStart::StartToken,
            context: ContextMode::Window(3),
        }
    }

    /// Checks every dimension against the capacities and against each other. Out of line: the loaders and
    /// [`Model::new`] share one copy.
    #[inline(never)]
    pub fn validate(&self) -> Result<(), LoadError> {
        let check = |field: Field, value: u16, capacity: usize| {
            if value == 0 {
                Err(LoadError::ZeroDimension(field))
            } else if usize::from(value) > capacity {
                Err(LoadError::DimensionTooLarge { field, value: usize::from(value), capacity })
            } else {
                Ok(())
            }
        };
        check(Field::Features, self.features, MAX_FEATURES)?;
        check(Field::Embed, self.embed, MAX_EMBED)?;
        check(Field::Hidden, self.hidden, MAX_HIDDEN)?;
        check(Field::Vocab, self.vocab, MAX_VOCAB)?;
        if let ContextMode::Window(w) = self.context {
            check(Field::Window, w, MAX_WINDOW)?;
        }
        match self.kind {
            ModelKind::Anticipation => {
                // END must leave at least one real action.
                if self.has_end && self.vocab < 2 {
                    return Err(LoadError::InconsistentDimensions(Field::Vocab));
                }
            }
            ModelKind::Intention => {
                if self.has_end || self.decoder_start != DecoderStart::StartToken {
                    return Err(LoadError::InconsistentDimensions(Field::Flags));
                }
            }
        }
        Ok(())
    }

    /// The END action's id, when the model has one.
    pub fn end_action(&self) -> Option<u8> {
        if self.has_end { u8::try_from(self.vocab - 1).ok() } else { None }
    }

    /// The ranges of each weight block. Meaningful for validated dimensions (no overflow is possible then).
    pub fn layout(&self) -> Layout {
        let f = usize::from(self.features);
        let e = usize::from(self.embed);
        let h = usize::from(self.hidden);
        let v = usize::from(self.vocab);
        let mut at = 0usize;
        let mut block = |len: usize| {
            let r = (at, at + len);
            at += len;
            r
        };
        let embed_w = block(e * f);
        let embed_b = block(e);
        let enc_w_ih = block(4 * h * e);
        let enc_w_hh = block(4 * h * h);
        let enc_b = block(4 * h);
        let dec = self.kind == ModelKind::Anticipation;
        let dec_w_ih = block(if dec { 4 * h * (v + 1) } else { 0 });
        let dec_w_hh = block(if dec { 4 * h * h } else { 0 });
        let dec_b = block(if dec { 4 * h } else { 0 });
        let proj_w = block(v * h);
        let proj_b = block(v);
        Layout { embed_w, embed_b, enc_w_ih, enc_w_hh, enc_b, dec_w_ih, dec_w_hh, dec_b, proj_w, proj_b, total: at }
    }

    /// Number of weights.
    pub fn param_count(&self) -> usize {
        self.layout().total
    }

    /// Multiply-accumulates in one encoder step (embedding and LSTM gates).
    pub fn encoder_step_macs(&self) -> usize {
        let (f, e, h) = (usize::from(self.features), usize::from(self.embed), usize::from(self.hidden));
        e * f + 4 * h * (e + h)
    }
}

/// Weights of one LSTM cell.
#[derive(Clone, Copy, Debug)]
pub struct LstmWeights<'a> {
    /// 4H x in, row-major.
    pub w_ih: &'a [f32],
    /// 4H x H, row-major.
    pub w_hh: &'a [f32],
    /// 4H.
    pub bias: &'a [f32],
    /// Input width.
    pub input: usize,
    /// Hidden size H.
    pub hidden: usize,
}

/// A validated model: dimensions and a borrowed weight vector of exactly the right length, all finite.
#[derive(Clone, Copy, Debug)]
pub struct Model<'a> {
    dims: Dims,
    params: &'a [f32],
    /// `embed.weight`.
    pub(crate) embed_w: &'a [f32],
    /// `embed.bias`.
    pub(crate) embed_b: &'a [f32],
    /// The encoder cell.
    pub(crate) encoder: LstmWeights<'a>,
    /// The decoder cell (empty slices for the intention model).
    pub(crate) decoder: LstmWeights<'a>,
    /// `proj.weight`.
    pub(crate) proj_w: &'a [f32],
    /// `proj.bias`.
    pub(crate) proj_b: &'a [f32],
    /// The probabilities' temperature and its reciprocal, the logits' scale (`None`: T = 1, nothing applied).
    pub(crate) temperature: Option<(Temperature, f32)>,
}

fn block(params: &[f32], r: (usize, usize)) -> &[f32] {
    params.get(r.0..r.1).unwrap_or(&[])
}

impl<'a> Model<'a> {
    /// Validates `dims` and wraps `params`, which must hold exactly `dims.param_count()` finite values.
    pub fn new(dims: Dims, params: &'a [f32]) -> Result<Self, LoadError> {
        dims.validate()?;
        Self::of_valid(dims, params)
    }

    /// [`Model::new`] for dimensions already validated (the loaders validate the header's): the second check would
    /// only add code to a controller's load.
    pub(crate) fn of_valid(dims: Dims, params: &'a [f32]) -> Result<Self, LoadError> {
        let layout = dims.layout();
        if params.len() != layout.total {
            return Err(LoadError::ParamCount { expected: layout.total, got: params.len() });
        }
        if let Some(index) = params.iter().position(|w| !w.is_finite()) {
            return Err(LoadError::NonFinite { index });
        }
        let h = usize::from(dims.hidden);
        Ok(Model {
            dims,
            params,
            embed_w: block(params, layout.embed_w),
            embed_b: block(params, layout.embed_b),
            encoder: LstmWeights {
                w_ih: block(params, layout.enc_w_ih),
                w_hh: block(params, layout.enc_w_hh),
                bias: block(params, layout.enc_b),
                input: usize::from(dims.embed),
                hidden: h,
            },
            decoder: LstmWeights {
                w_ih: block(params, layout.dec_w_ih),
                w_hh: block(params, layout.dec_w_hh),
                bias: block(params, layout.dec_b),
                input: usize::from(dims.vocab) + 1,
                hidden: h,
            },
            proj_w: block(params, layout.proj_w),
            proj_b: block(params, layout.proj_b),
            temperature: None,
        })
    }

    /// The model with the probabilities' temperature `t` ([`crate::temperature`]): every distribution it gives is
    /// `softmax(z / t)`. `t = 1` applies none. The loaders set the blob's own; this replaces it (and
    /// [`crate::host::encode`] writes a temperature only as a section it is given). Fails, leaving
    /// nothing changed, when `t` is outside [`crate::temperature::MIN_TEMPERATURE`]`..=`
    /// [`crate::temperature::MAX_TEMPERATURE`].
    pub fn with_temperature(self, t: f32) -> Result<Self, LoadError> {
        let temperature = Temperature::new(t).ok_or(LoadError::Temperature)?;
        Ok(self.with(Some(temperature)))
    }

    /// The model with a checked temperature (none, or T = 1: nothing applied).
    pub(crate) fn with(self, temperature: Option<Temperature>) -> Self {
        let temperature = temperature.filter(|t| !t.is_one()).map(|t| (t, t.inverse()));
        Model { temperature, ..self }
    }

    /// The probabilities' temperature T (1 when none is applied).
    pub fn temperature(&self) -> f32 {
        self.temperature.map_or(1.0, |(t, _)| t.value())
    }

    /// The model's dimensions.
    pub fn dims(&self) -> &Dims {
        &self.dims
    }

    /// The flat weight vector.
    pub fn params(&self) -> &'a [f32] {
        self.params
    }

    /// The encoder cell's weights.
    pub fn encoder(&self) -> &LstmWeights<'a> {
        &self.encoder
    }

    /// The decoder cell's weights (empty for the intention model).
    pub fn decoder(&self) -> &LstmWeights<'a> {
        &self.decoder
    }
}
