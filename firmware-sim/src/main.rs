//! `firmware-sim`: the controller loop on the host and on emulated controllers.
//!
//! ```text
//! firmware-sim cost [--json]                         cost and footprint table for both targets
//! firmware-sim run [INPUT] [--target T]              run the loop, print a summary (and the trace)
//! firmware-sim compare [INPUT]                       host versus both targets, bit for bit
//! firmware-sim gen [INPUT] [--out FILE]              write the suite a firmware image builds in
//! INPUT: --blob B --frames F | --seed N... | --paper | --edge, with --preset cad120|acticipate [--coop C]
//! ```

use clap::{Args, Parser, Subcommand};
use firmware_sim::cost::measure;
use firmware_sim::cross::{QemuPolicy, check_streams, qemu_policy, write_if_changed};
use firmware_sim::deadline::{DEFAULT_CLOCK_HZ, check};
use firmware_sim::stream::{LoopSettings, Stream, encode_suite};
use firmware_sim::synth::{edge_streams, paper_stream, random_stream};
use firmware_sim::target::{Target, generated_dir, run_host};
use firmware_sim::trace;
use predictor_core::ContextMode;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "firmware-sim", about = "predictor-core as controller firmware runs it: host and emulated targets")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Measure instructions (QEMU -icount) and footprint on both targets at the paper's size; print a table.
    Cost {
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
        /// Clock for the deadline budgets, MHz.
        #[arg(long, default_value_t = DEFAULT_CLOCK_HZ / 1e6)]
        clock_mhz: f64,
        /// Assumed cycles per instruction for the deadline check.
        #[arg(long, default_value_t = 1.0)]
        cpi: f64,
    },
    /// Run the loop on one platform and summarise it (with --print-trace, the trace itself).
    Run {
        #[command(flatten)]
        input: Input,
        /// host, cortex-m4f or rv32.
        #[arg(long, default_value = "host")]
        target: String,
        /// Print the trace to stdout.
        #[arg(long)]
        print_trace: bool,
        /// Clock for the deadline check, MHz.
        #[arg(long, default_value_t = DEFAULT_CLOCK_HZ / 1e6)]
        clock_mhz: f64,
        /// Assumed cycles per instruction.
        #[arg(long, default_value_t = 1.0)]
        cpi: f64,
    },
    /// Run on the host and on both targets and compare every output bit for bit.
    Compare {
        #[command(flatten)]
        input: Input,
    },
    /// Write the suite file that a firmware image builds in (FW_SUITE, default targets/generated/suite.bin).
    Gen {
        #[command(flatten)]
        input: Input,
        /// Output file.
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

#[derive(Args, Clone)]
struct Input {
    /// A model blob (predictor-core format).
    #[arg(long, requires = "frames")]
    blob: Option<PathBuf>,
    /// Frames for --blob: text (one frame per line; decimal or 0x bits) or raw little-endian f32 (.f32).
    #[arg(long, requires = "blob")]
    frames: Option<PathBuf>,
    /// Synthetic random streams from these seeds (repeat or comma-separate).
    #[arg(long, value_delimiter = ',')]
    seed: Vec<u64>,
    /// A synthetic paper-size stream (F=32 E=50 H=20 V=11 W=3); the default input.
    #[arg(long)]
    paper: bool,
    /// The edge-case streams.
    #[arg(long)]
    edge: bool,
    /// Loop settings: cad120 (5 Hz, predict every tick) or acticipate (120 Hz, every 12th).
    #[arg(long, default_value = "cad120")]
    preset: String,
    /// Frames of the paper stream.
    #[arg(long, default_value_t = 24)]
    ticks: usize,
    /// Beam width K (overrides the preset).
    #[arg(long)]
    width: Option<u8>,
    /// Horizon N.
    #[arg(long)]
    horizon: Option<u8>,
    /// Predict every M ticks.
    #[arg(long)]
    every: Option<u16>,
    /// The last observed action (models that decode from it).
    #[arg(long)]
    last_action: Option<u8>,
    /// A cooperation-model blob (`anticipate coop`): the loop plans after every prediction of --blob or --paper.
    #[arg(long)]
    coop: Option<PathBuf>,
    /// Plan horizon H (overrides the preset's 3).
    #[arg(long)]
    plan_horizon: Option<u8>,
}

impl Input {
    fn settings(&self) -> Result<LoopSettings, String> {
        let mut s = LoopSettings::preset(&self.preset).ok_or_else(|| format!("unknown preset {:?}", self.preset))?;
        if let Some(k) = self.width {
            s.width = k;
        }
        if let Some(n) = self.horizon {
            s.horizon = n;
        }
        if let Some(m) = self.every {
            s.predict_every = m;
        }
        if self.last_action.is_some() {
            s.last_action = self.last_action;
        }
        if let Some(h) = self.plan_horizon {
            s.plan_horizon = h;
        }
        Ok(s)
    }

    fn streams(&self) -> Result<Vec<Stream>, String> {
        let settings = self.settings()?;
        let coop = match &self.coop {
            Some(p) => std::fs::read(p).map_err(|e| format!("{}: {e}", p.display()))?,
            None => Vec::new(),
        };
        let mut out = Vec::new();
        if let (Some(b), Some(f)) = (&self.blob, &self.frames) {
            out.push(Stream::from_files(b, f, settings).map_err(|e| e.to_string())?.with_coop(coop.clone()));
        }
        out.extend(self.seed.iter().map(|&s| random_stream(s)));
        if self.edge {
            out.extend(edge_streams());
        }
        if self.paper || out.is_empty() {
            out.push(paper_stream(1, settings, self.ticks, ContextMode::Window(3)).with_coop(coop));
        }
        Ok(out)
    }
}

fn fail(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("firmware-sim: {msg}");
    ExitCode::FAILURE
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Cmd::Cost { json, clock_mhz, cpi } => {
            match qemu_policy(&Target::ALL) {
                QemuPolicy::Run => {}
                QemuPolicy::Skip(m) | QemuPolicy::Fail(m) => return fail(m),
            }
            match measure(&Target::ALL, clock_mhz * 1e6, cpi) {
                Ok(r) if json => println!("{}", serde_json::to_string_pretty(&r.to_json()).unwrap_or_default()),
                Ok(r) => print!("{}", r.to_table()),
                Err(e) => return fail(e),
            }
            ExitCode::SUCCESS
        }
        Cmd::Run { input, target, print_trace, clock_mhz, cpi } => {
            let streams = match input.streams() {
                Ok(s) => s,
                Err(e) => return fail(e),
            };
            let trace_text = if target == "host" {
                let suite = match encode_suite(&streams) {
                    Ok(s) => s,
                    Err(e) => return fail(e),
                };
                run_host(&suite).0
            } else {
                let Some(t) = Target::from_name(&target) else { return fail(format!("unknown target {target}")) };
                let p = match firmware_sim::cross::prepare("run", &streams) {
                    Ok(p) => p,
                    Err(e) => return fail(e),
                };
                match firmware_sim::cross::run_target(&p, t) {
                    Ok(r) => r.trace,
                    Err(e) => return fail(e),
                }
            };
            if print_trace {
                print!("{trace_text}");
            }
            summarise(&streams, &trace_text, &target, clock_mhz * 1e6, cpi);
            ExitCode::SUCCESS
        }
        Cmd::Compare { input } => {
            let streams = match input.streams() {
                Ok(s) => s,
                Err(e) => return fail(e),
            };
            match qemu_policy(&Target::ALL) {
                QemuPolicy::Run => {}
                QemuPolicy::Skip(m) | QemuPolicy::Fail(m) => return fail(m),
            }
            match check_streams("compare", &streams, &Target::ALL) {
                Ok(runs) => {
                    let lines = trace::parse(&runs[0].trace).len();
                    println!(
                        "identical: {} streams, host = cortex-m4f = rv32 on every output ({lines} trace lines)",
                        streams.len()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => fail(e),
            }
        }
        Cmd::Gen { input, out } => {
            let streams = match input.streams() {
                Ok(s) => s,
                Err(e) => return fail(e),
            };
            let path = out.unwrap_or_else(|| generated_dir().join("suite.bin"));
            match encode_suite(&streams)
                .map_err(|e| e.to_string())
                .and_then(|s| write_if_changed(&path, &s).map_err(|e| e.to_string()).map(|()| s.len()))
            {
                Ok(n) => {
                    println!("{}: {} streams, {n} bytes", path.display(), streams.len());
                    ExitCode::SUCCESS
                }
                Err(e) => fail(e),
            }
        }
    }
}

/// Prints per stream: ticks, predictions, errors, and on a target the deadline check.
fn summarise(streams: &[Stream], trace_text: &str, target: &str, clock_hz: f64, cpi: f64) {
    let lines = trace::parse(trace_text);
    let costs = trace::costs(trace_text);
    for (i, s) in streams.iter().enumerate() {
        let mut in_scenario = false;
        let (mut predictions, mut errors, mut intentions) = (0, 0, 0);
        for l in &lines {
            match l.tag.as_str() {
                "S" => in_scenario = l.fields.first().is_some_and(|f| f == &i.to_string()),
                "P" if in_scenario => predictions += 1,
                "E" if in_scenario => errors += 1,
                "I" if in_scenario => intentions += 1,
                _ => {}
            }
        }
        println!(
            "[{i}] {}: {} frames at {} Hz; {predictions} predictions, {intentions} intention outputs, {errors} core errors",
            s.name,
            s.frames.len(),
            s.settings.tick_hz
        );
        if target != "host"
            && let Some(sc) = costs.scenarios.iter().find(|c| c.index == i)
        {
            let d = check(sc, s.settings.tick_hz, clock_hz, cpi);
            let worst = d.worst.map_or("-".into(), |(t, n)| format!("{n} instructions at tick {t}"));
            println!(
                "    deadline {:.0} cycles/tick at {:.0} MHz, CPI {cpi}: worst {worst} ({:.2}%), {} of {} ticks miss",
                d.budget_cycles,
                clock_hz / 1e6,
                100.0 * d.utilisation(),
                d.misses.len(),
                d.ticks
            );
        }
    }
}
