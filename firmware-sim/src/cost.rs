//! The cost and footprint report: instruction counts from the firmware traces, sizes from the ELF images, deadline
//! budgets for a stated clock.
//!
//! Instruction counts are exact and repeatable (QEMU `-icount`), not cycles: QEMU models no pipeline, FPU latency or
//! flash wait states. A deadline check multiplies instructions by an assumed CPI (default 1.0, which is optimistic
//! for a Cortex-M4F running FPU code from flash) and also prints the largest CPI that would still meet the deadline.

use crate::cross::{CrossError, TargetRun, compare, prepare_with, run_target};
use crate::stream::{LoopSettings, Stream};
use crate::symbols::llvm_tool;
use crate::synth::{
    SplitMix, blob, fixed_stream, paper_dims, paper_intention_stream, paper_stream, random_coop, random_frames,
    random_params,
};
use crate::target::Target;
use crate::trace::TickCost;
use predictor_core::fixed::WeightKind;
use predictor_core::{ContextMode, Dims};
use serde_json::{Value, json};
use std::path::Path;
use std::process::Command;

/// Scenario indices in the cost suite.
const WINDOW: usize = 0;
const STREAMING: usize = 1;
const NO_END: usize = 2;
const INTENTION: usize = 3;
const FIXED8_STREAMING: usize = 4;
const FIXED8_WINDOW: usize = 5;
const FIXED16_STREAMING: usize = 6;
const TEMPERED_WINDOW: usize = 7;
const FIXED8_TEMPERED_WINDOW: usize = 8;
/// The temperature of the tempered cost scenarios.
const COST_TEMPERATURE: f32 = 1.3;
/// Frames per cost scenario.
const TICKS: usize = 6;

/// Shape of the cost suite's cooperation model: that of `examples/coop-assembly.json` (2 states, the 11 actions,
/// 3 robot actions), plans of 3 steps (27 candidates).
pub const COST_COOP: (u8, u8, u8) = (2, 11, 3);

/// The cost suite: the paper-size model (F = 32, E = 50, H = 20, V = 11) in window mode (W = 3) and in streaming
/// mode, the window model without END (every beam decodes every step: the worst case), the paper-size intention
/// model, and the fixed-point path (int8 streaming and window, int16 streaming), each with a prediction after every
/// frame at K = 11, N = 8, and the window model with a temperature (float and int8); the window-mode models (float
/// with and without END, int8) plan after every prediction
/// ([`COST_COOP`], H = 3).
pub fn cost_streams() -> Vec<Stream> {
    let s = LoopSettings::CAD120;
    let mut no_end = {
        let mut rng = SplitMix::new(3);
        let dims = Dims { has_end: false, ..paper_dims() };
        let params = random_params(&dims, &mut rng, 1.0);
        let frames = random_frames(32, TICKS, &mut rng, 1.0);
        Stream { name: String::new(), blob: blob(dims, &params), coop: Vec::new(), frames, settings: s }
    };
    no_end.name = "paper, no END".into();
    let mut rng = SplitMix::new(5);
    let (states, human, robot) = COST_COOP;
    let coop = random_coop(&mut rng, states, human, robot, 3.0);
    let window = paper_stream(1, s, TICKS, ContextMode::Window(3));
    let streaming = paper_stream(2, s, TICKS, ContextMode::Streaming);
    let fixed8_streaming = fixed_stream(&streaming, WeightKind::I8);
    let fixed8_window = fixed_stream(&window, WeightKind::I8);
    let fixed16_streaming = fixed_stream(&streaming, WeightKind::I16);
    // The window model with a temperature (the float head then leaves its fused kernel), and its int8 copy.
    let tempered = {
        let mut params = vec![0.0f32; paper_dims().param_count()];
        let dims = predictor_core::load(&window.blob, &mut params).map_or(paper_dims(), |m| *m.dims());
        let blob = crate::synth::blob_with_temperature(dims, &params, Some(COST_TEMPERATURE));
        Stream { name: format!("{}, T = {COST_TEMPERATURE}", window.name), blob, ..window.clone() }
    };
    let fixed8_tempered = fixed_stream(&tempered, WeightKind::I8);
    vec![
        window.with_coop(coop.clone()),
        streaming,
        no_end.with_coop(coop.clone()),
        paper_intention_stream(4, TICKS),
        fixed8_streaming,
        fixed8_window.with_coop(coop),
        fixed16_streaming,
        tempered,
        fixed8_tempered,
    ]
}

/// Section sizes of an image and where the bytes go.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Footprint {
    /// `.vector_table` + `.text` (and `.init`/`.trap` where separate): code in flash.
    pub code: u64,
    /// `.rodata`: constants, including the built-in suite.
    pub rodata: u64,
    /// `.data` (RAM, with a copy in flash).
    pub data: u64,
    /// `.bss` and `.uninit` (RAM).
    pub bss: u64,
    /// The weight buffer `predictor_core::load` fills (part of `.bss`).
    pub weights_ram: u64,
    /// The cooperation-model tables `load_coop` fills (part of `.bss`; model data, like the weights).
    pub coop_ram: u64,
    /// The built-in suite (part of `.rodata`): blob and frames.
    pub suite: u64,
    /// The model blob alone (what a product keeps in flash).
    pub blob: u64,
    /// Code bytes by the crate a symbol belongs to (after inlining and LTO; the core's calls go through
    /// `fw_common::calls`, counted as `predictor_core`).
    pub code_by_crate: Vec<(String, u64)>,
    /// The vector table (part of `code`).
    pub vector_table: u64,
    /// Code bytes of every function the predictor's entry points can reach in the static call graph
    /// (`fw_common::calls::{load, step, predict, context}`: the blob loader, the encoder and the beam search, with the
    /// libm and compiler-builtins routines they call; not the intention tracker or the planner).
    pub predictor_code: u64,
    /// The same for the whole float path: the predictor's entry points plus the intention tracker and the planner
    /// (`intention_step`, `intention_context`, `load_coop`, `plan`).
    pub float_path_code: u64,
}

impl Footprint {
    /// RAM of the image excluding the weight buffer and the cooperation tables.
    pub fn ram_excluding_weights(&self) -> u64 {
        (self.data + self.bss).saturating_sub(self.weights_ram + self.coop_ram)
    }

    /// Code bytes of a crate (see `code_by_crate`).
    pub fn code_of(&self, krate: &str) -> u64 {
        self.code_by_crate.iter().find(|(c, _)| c == krate).map_or(0, |(_, v)| *v)
    }

    /// The model's code: predictor_core (through `fw_common::calls`), libm and compiler_builtins (soft float,
    /// memcpy): what a product links besides its own firmware.
    pub fn core_code(&self) -> u64 {
        self.code_of("predictor_core") + self.code_of("libm") + self.code_of("compiler_builtins")
    }

    /// Read-only data that is neither the suite nor the blob: the code's constants.
    pub fn rodata_constants(&self) -> u64 {
        self.rodata.saturating_sub(self.suite)
    }
}

fn crate_of(symbol: &str) -> &'static str {
    // The core's assembly kernels are plain symbols (`predictor_core_vfp_*`).
    if symbol.contains("fw_common::calls::") || symbol.starts_with("predictor_core_") {
        return "predictor_core";
    }
    if symbol.contains("fw_common::fixed::calls::") || symbol.contains("predictor_core::fixed::") {
        return "predictor_core_fixed";
    }
    const CRATES: [&str; 9] = [
        "predictor_core",
        "libm",
        "fw_common",
        "semihosting",
        "compiler_builtins",
        "cortex_m",
        "riscv",
        "heapless",
        "core",
    ];
    for c in CRATES {
        if symbol.contains(&format!("{c}::")) {
            return c;
        }
    }
    if symbol.starts_with("__") { "compiler_builtins" } else { "other" }
}

/// Reads the sections and symbols of an image with `llvm-size` and `llvm-nm`.
pub fn footprint(elf: &Path, suite_bytes: u64, blob_bytes: u64) -> Result<Footprint, String> {
    let size = llvm_tool("llvm-size").ok_or("llvm-size not found: rustup component add llvm-tools")?;
    let nm = llvm_tool("llvm-nm").ok_or("llvm-nm not found: rustup component add llvm-tools")?;
    let out = Command::new(size).arg("-A").arg(elf).output().map_err(|e| e.to_string())?;
    let mut f = Footprint { suite: suite_bytes, blob: blob_bytes, ..Footprint::default() };
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let mut it = line.split_whitespace();
        let (Some(name), Some(bytes)) = (it.next(), it.next().and_then(|s| s.parse::<u64>().ok())) else { continue };
        match name {
            ".vector_table" => {
                f.code += bytes;
                f.vector_table = bytes;
            }
            ".text" | ".init" | ".trap" => f.code += bytes,
            ".rodata" => f.rodata += bytes,
            ".data" => f.data += bytes,
            ".bss" | ".uninit" => f.bss += bytes,
            _ => {}
        }
    }
    let out = Command::new(nm).args(["-S", "-C", "--defined-only"]).arg(elf).output().map_err(|e| e.to_string())?;
    let mut by: std::collections::BTreeMap<&'static str, u64> = Default::default();
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let parts: Vec<&str> = line.splitn(4, ' ').collect();
        let [_, size, kind, name] = parts[..] else { continue };
        let Ok(size) = u64::from_str_radix(size, 16) else { continue };
        if name.contains("::PARAMS") {
            f.weights_ram = size;
        }
        if name.contains("::COOP_NEXT") || name.contains("::COOP_REWARD") {
            f.coop_ram += size;
        }
        if matches!(kind, "t" | "T") {
            *by.entry(crate_of(name)).or_default() += size;
        }
    }
    let mut v: Vec<(String, u64)> = by.into_iter().map(|(k, v)| (k.to_string(), v)).collect();
    v.sort_by_key(|e| std::cmp::Reverse(e.1));
    f.code_by_crate = v;
    let sizes: std::collections::BTreeMap<String, u64> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|line| {
            let parts: Vec<&str> = line.splitn(4, ' ').collect();
            let [_, size, kind, name] = parts[..] else { return None };
            let size = u64::from_str_radix(size, 16).ok()?;
            matches!(kind, "t" | "T").then(|| (name.to_string(), size))
        })
        .collect();
    let graph = crate::symbols::call_graph(elf)?;
    let reached = |roots: &[&str]| -> u64 {
        let set = crate::symbols::reachable(&graph, |name| {
            let name = crate::symbols::strip_hash(name);
            roots.iter().any(|r| name.strip_prefix("fw_common::calls::").is_some_and(|rest| rest == *r))
        });
        set.iter().filter_map(|name| sizes.get(name)).sum()
    };
    let predictor = ["load", "step", "predict", "context"];
    f.predictor_code = reached(&predictor);
    f.float_path_code =
        reached(&[&predictor[..], &["intention_step", "intention_context", "load_coop", "plan"]].concat());
    Ok(f)
}

fn median(mut v: Vec<u64>) -> u64 {
    v.sort_unstable();
    v.get(v.len() / 2).copied().unwrap_or(0)
}

/// The measured costs of one target.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TargetCost {
    /// Target name.
    pub target: String,
    /// Streaming encoder step: embedding and one LSTM step (median over ticks).
    pub encoder_step: u64,
    /// MACs of that step (`Dims::encoder_step_macs`).
    pub encoder_step_macs: u64,
    /// Window-mode `step`: the embedding only.
    pub embed_step: u64,
    /// One LSTM step of the encoder (the window's re-encoding divided by 3).
    pub lstm_step: u64,
    /// Full predict in window mode (3 encoder LSTM steps, then beam search), worst tick with a full window.
    pub predict_max: u64,
    /// Its median.
    pub predict_median: u64,
    /// Beam search alone (streaming predict), worst tick.
    pub beam_max: u64,
    /// Beam search without END (78 decoder steps), worst tick.
    pub beam_no_end: u64,
    /// The full predict without END (window mode), worst tick.
    pub predict_no_end: u64,
    /// Intention model step with its distribution.
    pub intention_step: u64,
    /// Fixed point, int8 weights: streaming encoder step (median).
    pub fixed8_encoder_step: u64,
    /// Fixed point, int8: full predict in window mode, worst tick.
    pub fixed8_predict_max: u64,
    /// Fixed point, int16 weights: streaming encoder step (median).
    pub fixed16_encoder_step: u64,
    /// The full predict in window mode with a temperature, worst tick.
    pub predict_tempered_max: u64,
    /// The same on the fixed-point path, int8.
    pub fixed8_predict_tempered_max: u64,
    /// Fixed point, int8: one plan (K = 11 beams, H = 3, 27 candidates), worst tick.
    pub fixed8_plan_max: u64,
    /// One plan (K = 11 beams, H = 3, 27 candidates), worst tick.
    pub plan_max: u64,
    /// Its median.
    pub plan_median: u64,
    /// Blob load.
    pub load: u64,
    /// Peak stack of step + predict + plan.
    pub stack_core: u64,
    /// Peak stack of the whole run.
    pub stack_total: u64,
    /// `size_of` the anticipator and the tracker on this target.
    pub state_bytes: (u64, u64),
    /// Kernel microbenchmarks: name, instructions per call.
    pub kernels: Vec<(String, f64)>,
    /// Image sizes.
    pub footprint: Footprint,
}

impl TargetCost {
    /// Instructions per MAC of the streaming encoder step.
    pub fn per_mac(&self) -> f64 {
        self.encoder_step as f64 / self.encoder_step_macs.max(1) as f64
    }

    /// Instructions per MAC of the fixed-point (int8, int16) streaming encoder steps.
    pub fn fixed_per_mac(&self) -> (f64, f64) {
        let macs = self.encoder_step_macs.max(1) as f64;
        (self.fixed8_encoder_step as f64 / macs, self.fixed16_encoder_step as f64 / macs)
    }
}

fn from_run(run: &TargetRun, footprint: Footprint) -> TargetCost {
    let sc = |i: usize| -> &[TickCost] { run.costs.scenarios.get(i).map_or(&[], |s| &s.ticks) };
    let full = |i: usize| sc(i).iter().filter(|t| t.tick >= 2).copied().collect::<Vec<_>>();
    let max = |v: &[TickCost], f: fn(&TickCost) -> u64| v.iter().map(f).max().unwrap_or(0);
    let w = full(WINDOW);
    let ne = full(NO_END);
    let dims = paper_dims();
    TargetCost {
        target: run.target.name().into(),
        encoder_step: median(sc(STREAMING).iter().map(|t| t.step).collect()),
        encoder_step_macs: dims.encoder_step_macs() as u64,
        embed_step: median(sc(WINDOW).iter().map(|t| t.step).collect()),
        lstm_step: median(w.iter().map(|t| t.context / 3).collect()),
        predict_max: max(&w, |t| t.predict),
        predict_median: median(w.iter().map(|t| t.predict).collect()),
        beam_max: max(sc(STREAMING), |t| t.predict),
        beam_no_end: max(&ne, |t| t.predict.saturating_sub(t.context)),
        predict_no_end: max(&ne, |t| t.predict),
        intention_step: median(sc(INTENTION).iter().map(|t| t.step).collect()),
        fixed8_encoder_step: median(sc(FIXED8_STREAMING).iter().map(|t| t.step).collect()),
        fixed8_predict_max: max(&full(FIXED8_WINDOW), |t| t.predict),
        fixed16_encoder_step: median(sc(FIXED16_STREAMING).iter().map(|t| t.step).collect()),
        predict_tempered_max: max(&full(TEMPERED_WINDOW), |t| t.predict),
        fixed8_predict_tempered_max: max(&full(FIXED8_TEMPERED_WINDOW), |t| t.predict),
        fixed8_plan_max: sc(FIXED8_WINDOW).iter().map(|t| t.plan).max().unwrap_or(0),
        plan_max: [WINDOW, NO_END].iter().flat_map(|&i| sc(i).iter().map(|t| t.plan)).max().unwrap_or(0),
        plan_median: median(
            [WINDOW, NO_END].iter().flat_map(|&i| sc(i).iter().map(|t| t.plan)).filter(|&p| p > 0).collect(),
        ),
        load: run.costs.scenarios.first().map_or(0, |s| s.load),
        stack_core: run.costs.scenarios.iter().flat_map(|s| s.ticks.iter().map(|t| t.stack)).max().unwrap_or(0),
        stack_total: run.costs.peak_stack.unwrap_or(0),
        state_bytes: run.costs.state_bytes.unwrap_or((0, 0)),
        kernels: run
            .costs
            .kernels
            .iter()
            .map(|k| (k.name.clone(), k.instructions as f64 / k.calls.max(1) as f64))
            .collect(),
        footprint,
    }
}

/// The whole report.
#[derive(Clone, Debug, PartialEq)]
pub struct CostReport {
    /// Clock in Hz for the deadlines.
    pub clock_hz: f64,
    /// Assumed cycles per instruction.
    pub cpi: f64,
    /// Per target.
    pub targets: Vec<TargetCost>,
}

/// Builds the cost suite, runs it on the host and on `targets`, checks the outputs agree, and measures.
pub fn measure(targets: &[Target], clock_hz: f64, cpi: f64) -> Result<CostReport, CrossError> {
    let streams = cost_streams();
    let p = prepare_with("cost", &streams, fw_common::input::SUITE_FLAG_KERNELS)?;
    let suite_bytes = std::fs::metadata(&p.suite_path).map(|m| m.len()).unwrap_or(0);
    // The paper-size model's blob as built in: header, weights and the sections `synth::blob` writes.
    let blob_bytes = streams.get(WINDOW).map_or(0, |s| s.blob.len()) as u64;
    let mut out = Vec::new();
    for &t in targets {
        let run = run_target(&p, t)?;
        compare(&p, &run)?;
        let fp = footprint(&run.elf, suite_bytes, blob_bytes).unwrap_or_else(|e| {
            eprintln!("footprint of {}: {e}", t.name());
            Footprint::default()
        });
        out.push(from_run(&run, fp));
    }
    Ok(CostReport { clock_hz, cpi, targets: out })
}

/// Target values of the issue (Cortex-M4F): instructions per MAC of the encoder step.
pub const TARGET_PER_MAC: f64 = 2.0;
/// Instructions of a full predict.
pub const TARGET_PREDICT: u64 = 400_000;
/// Code bytes.
pub const TARGET_CODE: u64 = 16 * 1024;
/// RAM bytes excluding weights.
pub const TARGET_RAM: u64 = 4 * 1024;
/// Stack bytes.
pub const TARGET_STACK: u64 = 2 * 1024;

/// A rate's deadline: per-tick budget in cycles and the worst tick.
fn deadline(r: &CostReport, t: &TargetCost, settings: LoopSettings) -> Value {
    let budget = r.clock_hz / f64::from(settings.tick_hz);
    let worst = t.embed_step + t.predict_max + t.plan_max;
    let worst_no_end = t.embed_step + t.predict_no_end + t.plan_max;
    json!({
        "tick_hz": settings.tick_hz,
        "predict_every": settings.predict_every,
        "budget_cycles": budget,
        "worst_tick_instructions": worst,
        "worst_tick_instructions_no_end": worst_no_end,
        "utilisation_at_cpi": worst_no_end as f64 * r.cpi / budget,
        "max_cpi_meeting_deadline": budget / worst_no_end.max(1) as f64,
        "meets": worst_no_end as f64 * r.cpi <= budget,
    })
}

impl CostReport {
    /// The report as JSON.
    pub fn to_json(&self) -> Value {
        let targets: Vec<Value> = self
            .targets
            .iter()
            .map(|t| {
                let f = &t.footprint;
                json!({
                    "target": t.target,
                    "instructions": {
                        "encoder_step_streaming": t.encoder_step,
                        "encoder_step_macs": t.encoder_step_macs,
                        "instructions_per_mac": t.per_mac(),
                        "embedding_step_window_mode": t.embed_step,
                        "encoder_lstm_step": t.lstm_step,
                        "predict_full_window3_max": t.predict_max,
                        "predict_full_window3_median": t.predict_median,
                        "beam_search_max": t.beam_max,
                        "predict_full_no_end": t.predict_no_end,
                        "beam_search_no_end": t.beam_no_end,
                        "intention_step": t.intention_step,
                        "fixed_int8_encoder_step_streaming": t.fixed8_encoder_step,
                        "fixed_int8_instructions_per_mac": t.fixed_per_mac().0,
                        "fixed_int8_predict_full_window3_max": t.fixed8_predict_max,
                        "predict_full_window3_tempered_max": t.predict_tempered_max,
                        "fixed_int8_predict_full_window3_tempered_max": t.fixed8_predict_tempered_max,
                        "fixed_int16_encoder_step_streaming": t.fixed16_encoder_step,
                        "fixed_int16_instructions_per_mac": t.fixed_per_mac().1,
                        "fixed_int8_plan_k11_h3_max": t.fixed8_plan_max,
                        "plan_k11_h3_max": t.plan_max,
                        "plan_k11_h3_median": t.plan_median,
                        "load": t.load,
                        "kernels_per_call": t.kernels.iter().map(|(k, v)| json!([k, v])).collect::<Vec<_>>(),
                    },
                    "deadlines": {
                        "cad120": deadline(self, t, LoopSettings::CAD120),
                        "acticipate": deadline(self, t, LoopSettings::ACTICIPATE),
                    },
                    "footprint": {
                        "code": f.code,
                        "code_core": f.core_code(),
                        "code_core_fixed_point": f.code_of("predictor_core_fixed"),
                        "vector_table": f.vector_table,
                        "code_by_crate": f.code_by_crate.iter().map(|(k, v)| json!([k, v])).collect::<Vec<_>>(),
                        "predictor_code": f.predictor_code,
                        "float_path_code": f.float_path_code,
                        "rodata": f.rodata,
                        "rodata_suite": f.suite,
                        "rodata_constants": f.rodata_constants(),
                        "weights_blob_flash": f.blob,
                        "data": f.data,
                        "bss": f.bss,
                        "weights_ram": f.weights_ram,
                        "coop_tables_ram": f.coop_ram,
                        "ram_excluding_weights": f.ram_excluding_weights(),
                        "anticipator_state": t.state_bytes.0,
                        "intention_state": t.state_bytes.1,
                        "stack_core_calls": t.stack_core,
                        "stack_whole_run": t.stack_total,
                    },
                    "targets_met": {
                        "instructions_per_mac_le_2": t.per_mac() <= TARGET_PER_MAC,
                        "predict_le_400000": t.predict_max <= TARGET_PREDICT,
                        "fixed_int8_fewer_instructions_per_step_than_f32": t.fixed8_encoder_step < t.encoder_step,
                        "code_le_16k": f.code <= TARGET_CODE,
                        "core_code_le_16k": f.core_code() <= TARGET_CODE,
                        "ram_excluding_weights_with_state_le_4k": f.ram_excluding_weights() + t.state_bytes.0 <= TARGET_RAM,
                        "stack_core_le_2k": t.stack_core <= TARGET_STACK,
                    }
                })
            })
            .collect();
        json!({
            "model": {"F": 32, "E": 50, "H": 20, "V": 11, "window": 3, "K": 11, "N": 8},
            "clock_hz": self.clock_hz,
            "cpi_assumed": self.cpi,
            "note": "instruction counts under QEMU -icount (exact, repeatable); not cycles",
            "targets": targets,
        })
    }

    /// The report as a text table, one column per target.
    pub fn to_table(&self) -> String {
        let mut s = String::new();
        let cols: Vec<&TargetCost> = self.targets.iter().collect();
        let mut row = |label: &str, f: &dyn Fn(&TargetCost) -> String| {
            s.push_str(&format!("{label:<52}"));
            for t in &cols {
                s.push_str(&format!("{:>16}", f(t)));
            }
            s.push('\n');
        };
        let mhz = self.clock_hz / 1e6;
        row("instructions (QEMU -icount; not cycles)", &|t| t.target.clone());
        row("  encoder step, streaming (embed + LSTM)", &|t| t.encoder_step.to_string());
        row(&format!("    per MAC ({} MACs; target <= 2.0)", paper_dims().encoder_step_macs()), &|t| {
            format!("{:.2} {}", t.per_mac(), if t.per_mac() <= TARGET_PER_MAC { "ok" } else { "MISS" })
        });
        row("  window-mode step (embedding only)", &|t| t.embed_step.to_string());
        row("  one encoder LSTM step", &|t| t.lstm_step.to_string());
        row("  full predict, W=3 K=11 N=8, worst (target 400k)", &|t| {
            format!("{} {}", t.predict_max, if t.predict_max <= TARGET_PREDICT { "ok" } else { "MISS" })
        });
        row("    median", &|t| t.predict_median.to_string());
        row("    beam search alone (streaming), worst", &|t| t.beam_max.to_string());
        row("  full predict without END (worst case)", &|t| t.predict_no_end.to_string());
        row("    beam search alone, 78 decoder steps", &|t| t.beam_no_end.to_string());
        row("    per decoder step (1820 MACs + gates)", &|t| (t.beam_no_end / 78).to_string());
        row(&format!("  full predict with a temperature (T = {COST_TEMPERATURE}), worst"), &|t| {
            t.predict_tempered_max.to_string()
        });
        row("  intention step (stream, with distribution)", &|t| t.intention_step.to_string());
        row("  fixed point, int8: encoder step, streaming", &|t| {
            let ok = if t.fixed8_encoder_step < t.encoder_step { "< f32" } else { "MISS" };
            format!("{} {ok}", t.fixed8_encoder_step)
        });
        row("    per MAC", &|t| format!("{:.2}", t.fixed_per_mac().0));
        row("    full predict, W=3 K=11 N=8, worst", &|t| t.fixed8_predict_max.to_string());
        row(&format!("    the same with a temperature (T = {COST_TEMPERATURE})"), &|t| {
            t.fixed8_predict_tempered_max.to_string()
        });
        row("    plan, K=11 H=3, 27 candidates, worst", &|t| t.fixed8_plan_max.to_string());
        row("  fixed point, int16: encoder step, streaming", &|t| t.fixed16_encoder_step.to_string());
        row("    per MAC", &|t| format!("{:.2}", t.fixed_per_mac().1));
        row("  plan: K=11 beams, H=3, 27 candidates, worst", &|t| t.plan_max.to_string());
        row("    median", &|t| t.plan_median.to_string());
        row("  blob load (40 KB: CRCs, weight copy, the temperature)", &|t| t.load.to_string());
        row("kernels (instructions per call)", &|_| String::new());
        let names: Vec<String> =
            cols.first().map(|t| t.kernels.iter().map(|k| k.0.clone()).collect()).unwrap_or_default();
        for n in names {
            row(&format!("  {n}"), &|t| {
                t.kernels.iter().find(|k| k.0 == n).map_or("-".into(), |k| format!("{:.1}", k.1))
            });
        }
        row(&format!("deadline at {mhz} MHz, CPI {} (cycles = instr x CPI)", self.cpi), &|_| String::new());
        for (name, st) in [
            ("CAD-120 5 Hz, predict every tick", LoopSettings::CAD120),
            ("ACTICIPATE 120 Hz, predict every 12", LoopSettings::ACTICIPATE),
        ] {
            let budget = self.clock_hz / f64::from(st.tick_hz);
            row(&format!("  {name}: budget {:.0} cycles/tick", budget), &|_| String::new());
            let worst = |t: &TargetCost| t.embed_step + t.predict_no_end + t.plan_max;
            row("    worst tick (step + predict no END + plan)", &|t| worst(t).to_string());
            row("    utilisation", &|t| format!("{:.2}%", 100.0 * worst(t) as f64 * self.cpi / budget));
            row("    largest CPI meeting the deadline", &|t| format!("{:.1}", budget / worst(t).max(1) as f64));
        }
        row("footprint (bytes; paper model built in)", &|_| String::new());
        row("  code, whole image: .vector_table + .text", &|t| t.footprint.code.to_string());
        row("    predictor code, call graph of load/step/predict (target 16 KiB)", &|t| {
            let c = t.footprint.predictor_code;
            format!("{c} {}", if c <= TARGET_CODE { "ok" } else { "MISS" })
        });
        row("    with the intention tracker and the planner", &|t| t.footprint.float_path_code.to_string());
        row("    model code by crate: core + libm + builtins", &|t| t.footprint.core_code().to_string());
        row("      predictor_core (via fw_common::calls)", &|t| t.footprint.code_of("predictor_core").to_string());
        row("      libm", &|t| t.footprint.code_of("libm").to_string());
        row("      compiler_builtins (soft float, memcpy)", &|t| t.footprint.code_of("compiler_builtins").to_string());
        row("    fixed-point path (fw_common::fixed::calls)", &|t| {
            t.footprint.code_of("predictor_core_fixed").to_string()
        });
        row("    harness: loop, trace, semihosting, runtime", &|t| {
            let f = &t.footprint;
            (f.code - f.core_code() - f.code_of("predictor_core_fixed") - f.vector_table).to_string()
        });
        row("    vector table", &|t| t.footprint.vector_table.to_string());
        row("  model in flash: the blob (weights + sections)", &|t| t.footprint.blob.to_string());
        row("  .rodata: constants (excluding the built-in suite)", &|t| t.footprint.rodata_constants().to_string());
        row("  .rodata: built-in suite (blobs + frames, test input)", &|t| t.footprint.suite.to_string());
        row("  RAM .data + .bss", &|t| (t.footprint.data + t.footprint.bss).to_string());
        row("    weights buffer (load target)", &|t| t.footprint.weights_ram.to_string());
        row("    cooperation tables (load_coop target)", &|t| t.footprint.coop_ram.to_string());
        row("    excluding weights and cooperation tables", &|t| t.footprint.ram_excluding_weights().to_string());
        row("  loop state: Anticipator<3,11,8> (on stack here)", &|t| t.state_bytes.0.to_string());
        row("    static RAM excl. weights + state (target 4 KiB)", &|t| {
            let v = t.footprint.ram_excluding_weights() + t.state_bytes.0;
            format!("{v} {}", if v <= TARGET_RAM { "ok" } else { "MISS" })
        });
        row("  peak stack of step + predict + plan (target 2 KiB)", &|t| {
            format!("{} {}", t.stack_core, if t.stack_core <= TARGET_STACK { "ok" } else { "MISS" })
        });
        row("  peak stack of the whole run (state included)", &|t| t.stack_total.to_string());
        s
    }
}
