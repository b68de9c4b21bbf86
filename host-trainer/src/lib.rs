//! Host side of the anticipation workflow: data sets, training, cross-validated evaluation, export and the CLI.

pub mod data;
pub mod rng;
pub mod train;
