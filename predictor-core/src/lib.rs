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
//! operations as the portable code), and the Cortex-M4 kernels of the fixed-point path (`fixed/kernel.rs`), each with
//! its reason measured and documented at the site. Every buffer has a
//! compile-time capacity ([`capacity`]) and every failure is an [`Error`] or [`LoadError`] value. One order of
//! floating-point operations, documented in [`math`] and [`lstm`], holds on every target, which is what makes host and
//! controller outputs bit-identical.
//!
//! The [`planner`] chooses the robot's actions by their expected reward over the predicted futures.
//!
//! A controller needs what the crate root, [`fixed`], [`planner`], [`format`], [`capacity`] and [`temperature`]
//! export; [`beam`], [`lstm`] and [`math`] document the arithmetic every target follows. The host's tools (the
//! trainer, the simulator, tests and benches) also use [`host`]: the blob writers, the quantizer, the reference
//! search.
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

mod anticipator;
mod backend;
pub mod beam;
pub mod capacity;
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
mod columns;
mod decoder;
mod encoder;
mod error;
mod exhaustive;
pub mod fixed;
pub mod format;
pub mod host;
mod intention;
pub mod lstm;
pub mod math;
pub mod model;
pub mod planner;
mod prediction;
pub mod temperature;

pub use anticipator::{Anticipator, AnticipatorOf};
pub use backend::Backend;
pub use decoder::Decoder;
pub use encoder::{Encoder, EncoderOf};
pub use error::{Error, Field, LoadError};
#[cfg(target_endian = "little")]
pub use format::load_in_place;
pub use format::{Blob, Header, ScalarKind, SectionKind, load, read_header};
pub use intention::{IntentionTracker, IntentionTrackerOf};
pub use lstm::LstmState;
pub use model::{Activation, ContextMode, DecoderStart, Dims, Model, ModelKind};
pub use planner::{Candidates, CoopDims, CoopLoadError, CoopModel, Plan, PlanError, WeightedFuture, plan};
pub use prediction::{Beam, Prediction, Score};
