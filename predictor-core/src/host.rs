//! What the host's tools use beyond a controller's surface: the blob writers, the fixed-point quantizer, the
//! exhaustive reference of the beam search, single decoder steps, and the x86-64 AVX2 backend.
//!
//! The trainer (`anticipate`), the firmware simulator, the tests and the benches use these. A controller's
//! application needs none of them: it loads blobs ([`crate::load`], [`crate::fixed::load`],
//! [`crate::planner::load_coop`]), runs the streaming types ([`crate::Anticipator`], [`crate::IntentionTracker`])
//! and plans ([`crate::plan`]). Nothing here is in a controller's image unless the firmware calls it (the firmware
//! simulator's kernel benchmarks time single decoder steps).

#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
pub use crate::columns::{ColumnModel, Columns};
pub use crate::decoder::{decoder_step, first_input};
pub use crate::exhaustive::exhaustive;
pub use crate::fixed::quantize::{QuantizeError, quantize, quantized_len};
pub use crate::format::bytes::crc32;
pub use crate::format::write::{
    SectionRef, area_len, blob_len, encode, encode_raw, features_body_len, header_crc, labels_body_len, section_len,
    write_features_body, write_features_hash_body, write_labels_body,
};
pub use crate::planner::blob::{COOP_HEADER_LEN, coop_blob_len, encode_coop};
pub use crate::prediction::argmax;

use crate::model::Model;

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
