#![no_std]
#![deny(missing_docs)]
#![deny(unsafe_code)]
//! `predictor-core`: the anticipation model as a robot controller runs it.
//!
//! An encoder LSTM condenses the last observed frames (body pose, gaze) into a context; a decoder LSTM unrolls
//! future actions from it and beam search returns the K most probable futures with their probabilities, for a
//! horizon chosen at run time (Schydlo et al., "Anticipation in Human-Robot Cooperation", ICRA 2018). The intention
//! model gives a distribution over intentions after every frame.
//!
//! No heap, no `std`, no panics on the API (the firmware images' call graphs hold no path from the core to a panic:
//! tested), and no `unsafe` outside the measured kernels: `math`'s f32 matrix products, gate functions and
//! finiteness checks in VFP assembly on ARM hard-float targets and with AVX2 intrinsics on x86-64 (the same
//! operations as the portable code), and the Cortex-M4 kernels of the fixed-point path ([`fixed::kernel`]), each with
//! its reason measured and documented at the site. Every buffer has a
//! compile-time capacity ([`capacity`]) and every failure is an [`Error`] or [`LoadError`] value. One order of
//! floating-point operations, documented in [`math`] and [`lstm`], holds on every target, which is what makes host and
//! controller outputs bit-identical.
//!
//! The [`planner`] chooses the robot's actions by their expected reward over the predicted futures.
//!
//! ```
//! use predictor_core::{Anticipator, Dims, Model};
//! let dims = Dims::paper_anticipation(4, 3);
//! let params = [0.01f32; 8192];
//! let model = Model::new(dims, &params[..dims.param_count()]).unwrap();
//! let mut anticipator: Anticipator<'_, 3, 4, 8> = Anticipator::new(model).unwrap();
//! anticipator.step(&[0.1, 0.2, 0.3, 0.4]).unwrap();
//! let prediction = anticipator.predict(8, 4, None).unwrap();
//! assert_eq!(prediction.beams.len(), 4);
//! assert!(prediction.mass <= 1.0);
//! ```

pub mod anticipator;
pub mod backend;
pub mod beam;
pub mod capacity;
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
mod columns;
pub mod decoder;
pub mod encoder;
pub mod error;
pub mod exhaustive;
pub mod fixed;
pub mod format;
pub mod intention;
pub mod lstm;
pub mod math;
pub mod model;
pub mod planner;
pub mod prediction;
pub mod temperature;

pub use anticipator::{Anticipator, AnticipatorOf};
pub use backend::Backend;
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
pub use columns::{ColumnModel, Columns};
/// The fastest float backend of this build, for hosts: [`ColumnModel`] on x86-64 with AVX2, [`Model`] elsewhere
/// (the same outputs, bit for bit). [`host_model`] makes one.
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
pub type HostModel<'m> = ColumnModel<'m>;
/// The fastest float backend of this build, for hosts: `ColumnModel` on x86-64 with AVX2, [`Model`] elsewhere
/// (the same outputs, bit for bit). [`host_model`] makes one.
#[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
pub type HostModel<'m> = Model<'m>;

/// The [`HostModel`] of a model: its fastest float backend on this build.
pub fn host_model(model: Model<'_>) -> HostModel<'_> {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    {
        ColumnModel(model)
    }
    #[cfg(not(all(target_arch = "x86_64", target_feature = "avx2")))]
    {
        model
    }
}
pub use beam::beam_search;
pub use decoder::Decoder;
pub use encoder::{Encoder, EncoderOf, Window};
pub use error::{Error, Field, LoadError};
pub use exhaustive::exhaustive;
#[cfg(target_endian = "little")]
pub use format::load_in_place;
pub use format::{Blob, Header, ScalarKind, SectionKind, SectionRef, blob_len, encode, encode_raw, load, read_header};
pub use intention::{IntentionTracker, IntentionTrackerOf};
pub use lstm::{CellInput, LstmState, lstm_step};
pub use model::{Activation, ContextMode, DecoderStart, Dims, Layout, LstmWeights, Model, ModelKind};
pub use planner::{Candidates, CoopDims, CoopLoadError, CoopModel, Plan, PlanError, WeightedFuture, plan};
pub use prediction::{Beam, Prediction, Score, argmax};
pub use temperature::Temperature;
