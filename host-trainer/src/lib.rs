//! Host side of the anticipation workflow: data sets, training, cross-validated evaluation, export and the CLI.

pub mod baseline;
pub mod bench;
pub mod calibrate;
pub mod cli;
pub mod crossval;
pub mod data;
pub mod error;
pub mod eval;
pub mod experiments;
pub mod export;
pub mod fuzz;
pub mod interop;
pub mod meta;
pub mod planning;
pub mod plot;
pub mod progress;
pub mod quant;
pub mod recognize;
pub mod rng;
pub mod train;
pub mod tune;
