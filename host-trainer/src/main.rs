//! `anticipate`: the host CLI. The logic lives in the library; this only parses, runs and reports.

use clap::Parser;
use host_trainer::cli::{Cli, run};
use std::process::ExitCode;

fn main() -> ExitCode {
    quiet_on_broken_pipe();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::from(host_trainer::error::EXIT_OK),
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// `anticipate ... | head` closes stdout early; Rust's `println!` then panics with "failed printing to stdout:
/// Broken pipe". A reader that stopped reading is not an error of this program: exit quietly, as Unix tools do when
/// SIGPIPE ends them, and leave every other panic to the default hook.
fn quiet_on_broken_pipe() {
    let default = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if message.starts_with("failed printing to stdout") && message.contains("Broken pipe") {
            std::process::exit(0);
        }
        default(info);
    }));
}
