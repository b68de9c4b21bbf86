//! `anticipate`: the host CLI. The logic lives in the library; this only parses, runs and reports.

use clap::Parser;
use host_trainer::cli::{Cli, run};
use std::process::ExitCode;

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
