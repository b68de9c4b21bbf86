//! Reading traces ([`fw_common::trace`] describes the lines), comparing two of them bit for bit, and taking the
//! costs out of a firmware's trace.

use std::fmt;

/// One trace line: its tag and fields.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Line {
    /// 1-based line number in the trace.
    pub number: usize,
    /// The tag (`S`, `P`, `B`, ...).
    pub tag: String,
    /// The fields after the tag.
    pub fields: Vec<String>,
}

/// Tags of the lines that carry outputs (compared); the others carry costs.
pub const COMPARED_TAGS: &[&str] =
    &["U", "R", "S", "C", "E", "P", "B", "A", "X", "Y", "I", "Z", "F", "D", "p", "b", "x", "y", "i", "a"];

/// Splits a trace into lines.
pub fn parse(trace: &str) -> Vec<Line> {
    trace
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            let mut it = l.split_whitespace().map(str::to_string);
            let tag = it.next().unwrap_or_default();
            Line { number: i + 1, tag, fields: it.collect() }
        })
        .collect()
}

/// The first difference between two traces.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Mismatch {
    /// Index of the scenario in the suite, when inside one.
    pub scenario: Option<usize>,
    /// The tick (frame index), when the line has one.
    pub tick: Option<u64>,
    /// Which value: `beam[3].log_prob`, `context.h[7]`, `intention[2]`, `line kind`, ...
    pub field: String,
    /// The reference (host) value as written, with the float it encodes where it is one.
    pub host: String,
    /// The target's value.
    pub target: String,
    /// Line numbers in the two traces.
    pub lines: (usize, usize),
}

impl fmt::Display for Mismatch {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(s) = self.scenario {
            write!(f, "scenario {s}, ")?;
        }
        if let Some(t) = self.tick {
            write!(f, "tick {t}, ")?;
        }
        write!(
            f,
            "{}: host {} / target {} (trace lines {} / {})",
            self.field, self.host, self.target, self.lines.0, self.lines.1
        )
    }
}

fn is_float_field(tag: &str, i: usize) -> bool {
    match tag {
        "P" => i == 2,
        "B" => i >= 3,
        "A" => i == 4,
        "X" | "Y" | "I" | "R" => i >= 1,
        _ => false,
    }
}

/// A float field shown as bits and value.
fn show(tag: &str, i: usize, v: &str) -> String {
    if is_float_field(tag, i)
        && let Ok(bits) = u32::from_str_radix(v, 16)
    {
        return format!("0x{v} ({:e})", f32::from_bits(bits));
    }
    v.to_string()
}

/// The name of field `i` of a line with this tag.
pub fn field_name(tag: &str, fields: &[String], i: usize) -> String {
    let beam = || fields.get(1).cloned().unwrap_or_default();
    let name: &str = match (tag, i) {
        (_, 0) if !matches!(tag, "S" | "U" | "D" | "F" | "Z" | "R" | "C") => "tick",
        ("C", 0) => "scenario",
        ("C", n) => {
            let names =
                ["states S (or load failure)", "human actions V", "robot actions R", "initial state", "plan horizon H"];
            return format!("cooperation model: {}", names.get(n - 1).copied().unwrap_or("?"));
        }
        ("A" | "a", 1) => "plan.state",
        ("A" | "a", 2) => "plan.first_action",
        ("A" | "a", 3) => "plan.actions",
        ("A", 4) => "plan.value",
        ("a", 4) => "plan.value (Q16)",
        ("A" | "a", 5) => "plan.candidate",
        ("S", 0) | ("Z", 0) => "scenario",
        ("S", 1) => "scenario id",
        ("S", 2) => "model kind (or load failure)",
        ("S", n) => {
            let names = ["F", "E", "H", "V", "W", "K", "N", "M"];
            return format!("setting {}", names.get(n - 3).copied().unwrap_or("?"));
        }
        ("U", _) => "scenario count",
        ("R", 0) => "kernel",
        ("R", _) => return format!("result of kernel {}", fields.first().cloned().unwrap_or_default()),
        ("D", _) => "run status",
        ("F", _) => "suite error",
        ("E", 1) => "failing call",
        ("E", 2) => "error code",
        ("P" | "p", 1) => "number of beams",
        ("P", 2) => "mass",
        ("p", 2) => "mass (Q30)",
        ("B" | "b", 1) => "beam index",
        ("B" | "b", 2) => return format!("beam[{}].actions", beam()),
        ("B", 3) => return format!("beam[{}].log_prob", beam()),
        ("B", 4) => return format!("beam[{}].prob", beam()),
        ("b", 3) => return format!("beam[{}].log_prob (Q16)", beam()),
        ("b", 4) => return format!("beam[{}].prob (Q30)", beam()),
        ("X", n) => return format!("context.h[{}]", n - 1),
        ("Y", n) => return format!("context.c[{}]", n - 1),
        ("I", n) => return format!("intention[{}]", n - 1),
        ("x", n) => return format!("context.h[{}] (Q15)", n - 1),
        ("y", n) => return format!("context.c[{}] (Q24)", n - 1),
        ("i", n) => return format!("intention[{}] (Q30)", n - 1),
        _ => "field",
    };
    name.to_string()
}

fn kind_name(tag: &str) -> &'static str {
    match tag {
        "U" => "suite header",
        "R" => "kernel result",
        "S" => "scenario start",
        "E" => "core error",
        "P" => "prediction",
        "B" => "beam",
        "A" => "plan",
        "a" => "fixed-point plan",
        "C" => "cooperation model",
        "X" => "context h",
        "Y" => "context c",
        "I" => "intention distribution",
        "Z" => "scenario end",
        "F" => "suite error",
        "D" => "end of run",
        "p" => "fixed-point prediction",
        "b" => "fixed-point beam",
        "x" => "fixed-point context h",
        "y" => "fixed-point context c",
        "i" => "fixed-point intention distribution",
        _ => "?",
    }
}

/// Compares every output line of `host` and `target` (cost lines are skipped) and returns the first difference, or
/// the number of lines compared.
pub fn compare(host: &str, target: &str) -> Result<usize, Mismatch> {
    let keep = |l: &Line| COMPARED_TAGS.contains(&l.tag.as_str());
    let h: Vec<Line> = parse(host).into_iter().filter(keep).collect();
    let t: Vec<Line> = parse(target).into_iter().filter(keep).collect();
    compare_lines(&h, &t)
}

/// The output lines of scenario `index`, from its `S` line to its `Z` line (cost lines skipped).
pub fn scenario_lines(trace: &str, index: usize) -> Vec<Line> {
    let key = index.to_string();
    let mut inside = false;
    let mut out = Vec::new();
    for l in parse(trace) {
        if l.tag == "S" {
            inside = l.fields.first() == Some(&key);
        }
        if inside && COMPARED_TAGS.contains(&l.tag.as_str()) {
            out.push(l.clone());
        }
        if inside && l.tag == "Z" {
            break;
        }
    }
    out
}

/// Compares scenario `index` of two traces (a scenario missing from either is a mismatch).
pub fn compare_scenario(host: &str, target: &str, index: usize) -> Result<usize, Mismatch> {
    compare_lines(&scenario_lines(host, index), &scenario_lines(target, index)).map_err(|mut m| {
        m.scenario = Some(index);
        m
    })
}

/// Compares two lists of output lines.
pub fn compare_lines(h: &[Line], t: &[Line]) -> Result<usize, Mismatch> {
    let mut scenario = None;
    for i in 0..h.len().max(t.len()) {
        let (Some(a), Some(b)) = (h.get(i), t.get(i)) else {
            let (a, b) = (h.get(i), t.get(i));
            let describe = |l: Option<&Line>| match l {
                Some(l) => format!("{} `{} {}`", kind_name(&l.tag), l.tag, l.fields.join(" ")),
                None => "end of trace".to_string(),
            };
            return Err(Mismatch {
                scenario,
                tick: None,
                field: "trace length".into(),
                host: describe(a),
                target: describe(b),
                lines: (a.map_or(0, |l| l.number), b.map_or(0, |l| l.number)),
            });
        };
        if a.tag == "S" {
            scenario = a.fields.first().and_then(|s| s.parse().ok());
        }
        let tick = if matches!(a.tag.as_str(), "E" | "P" | "B" | "A" | "X" | "Y" | "I") {
            a.fields.first().and_then(|s| s.parse().ok())
        } else {
            None
        };
        if a.tag != b.tag || a.fields.len() != b.fields.len() {
            return Err(Mismatch {
                scenario,
                tick,
                field: "line kind".into(),
                host: format!("{} `{} {}`", kind_name(&a.tag), a.tag, a.fields.join(" ")),
                target: format!("{} `{} {}`", kind_name(&b.tag), b.tag, b.fields.join(" ")),
                lines: (a.number, b.number),
            });
        }
        if let Some(k) = (0..a.fields.len()).find(|&k| a.fields[k] != b.fields[k]) {
            return Err(Mismatch {
                scenario,
                tick,
                field: field_name(&a.tag, &a.fields, k),
                host: show(&a.tag, k, &a.fields[k]),
                target: show(&b.tag, k, &b.fields[k]),
                lines: (a.number, b.number),
            });
        }
    }
    Ok(h.len())
}

/// One tick's costs in instructions (the counter overhead removed) and the core calls' peak stack.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TickCost {
    /// The tick.
    pub tick: u64,
    /// Instructions of the encoder step (`Anticipator::step` / `IntentionTracker::step`).
    pub step: u64,
    /// Instructions of `predict` (0 on ticks without one).
    pub predict: u64,
    /// Instructions of a separate `context()` call (0 when not made).
    pub context: u64,
    /// Peak stack bytes during step, predict and plan.
    pub stack: u64,
    /// Instructions of the plan (0 on ticks without one).
    pub plan: u64,
}

/// The costs of one scenario.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ScenarioCost {
    /// Index in the suite.
    pub index: usize,
    /// Instructions of `predictor_core::load`.
    pub load: u64,
    /// Per tick.
    pub ticks: Vec<TickCost>,
}

/// A kernel microbenchmark: instructions of `calls` calls.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct KernelCost {
    /// Kernel name (`dot50`, `expf`, ...).
    pub name: String,
    /// Calls measured.
    pub calls: u64,
    /// Instructions of all of them.
    pub instructions: u64,
}

/// Everything a firmware trace says about cost.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Costs {
    /// Counter units of one read pair (already subtracted from every figure).
    pub overhead_units: u64,
    /// Kernel microbenchmarks, when the suite asked for them.
    pub kernels: Vec<KernelCost>,
    /// Per scenario.
    pub scenarios: Vec<ScenarioCost>,
    /// Peak stack bytes of the whole run.
    pub peak_stack: Option<u64>,
    /// `size_of` of the firmware's anticipator and tracker on the target.
    pub state_bytes: Option<(u64, u64)>,
}

/// Takes the cost lines out of a trace.
pub fn costs(trace: &str) -> Costs {
    let mut c = Costs::default();
    let num = |l: &Line, i: usize| l.fields.get(i).and_then(|s| s.parse::<u64>().ok()).unwrap_or(0);
    for l in parse(trace) {
        match l.tag.as_str() {
            "O" => c.overhead_units = num(&l, 0),
            "M" => c.state_bytes = Some((num(&l, 0), num(&l, 1))),
            "T" => c.peak_stack = Some(num(&l, 0)),
            "Q" => c.kernels.push(KernelCost {
                name: l.fields.first().cloned().unwrap_or_default(),
                calls: num(&l, 1),
                instructions: num(&l, 2),
            }),
            "L" => c.scenarios.push(ScenarioCost { index: num(&l, 0) as usize, load: num(&l, 1), ticks: Vec::new() }),
            "K" => {
                if let Some(s) = c.scenarios.last_mut() {
                    s.ticks.push(TickCost {
                        tick: num(&l, 0),
                        step: num(&l, 1),
                        predict: num(&l, 2),
                        context: num(&l, 3),
                        stack: num(&l, 4),
                        plan: num(&l, 5),
                    });
                }
            }
            _ => {}
        }
    }
    c
}
