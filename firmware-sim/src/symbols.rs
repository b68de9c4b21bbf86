//! What a firmware image's code can reach: the static call graph from `llvm-objdump` and the float routines in it.
//! The fixed-point path's promise on RV32 (no soft-float routine on it) is checked with [`reachable`] and
//! [`is_float_routine`].

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::process::Command;

/// The LLVM tool `name` of the Rust toolchain (`rustup component add llvm-tools`), if installed.
pub fn llvm_tool(name: &str) -> Option<std::path::PathBuf> {
    let sysroot = Command::new("rustc").args(["--print", "sysroot"]).output().ok()?;
    let vv = Command::new("rustc").arg("-vV").output().ok()?;
    let host =
        String::from_utf8_lossy(&vv.stdout).lines().find_map(|l| l.strip_prefix("host: ").map(str::to_string))?;
    let p = Path::new(String::from_utf8_lossy(&sysroot.stdout).trim())
        .join("lib/rustlib")
        .join(host)
        .join("bin")
        .join(name);
    p.exists().then_some(p)
}

/// Function name -> every symbol its instructions refer to (calls, tail calls, branches, taken addresses).
pub type CallGraph = BTreeMap<String, BTreeSet<String>>;

/// Drops a Rust symbol's `::h<hash>` suffix.
pub fn strip_hash(name: &str) -> &str {
    match name.rfind("::h") {
        Some(i) if name[i + 3..].chars().all(|c| c.is_ascii_hexdigit()) && name.len() - i == 19 => &name[..i],
        _ => name,
    }
}

/// The static call graph of an image (demangled names with their hash suffixes, so that two instances of one generic
/// function stay two nodes; compare with [`strip_hash`] applied). A reference is any `<symbol>` the
/// disassembler annotates on an instruction with the start of a function, so a function whose address is taken counts
/// as reached: the graph over-approximates the calls, which is the safe side for proving a routine is never called.
pub fn call_graph(elf: &Path) -> Result<CallGraph, String> {
    let objdump = llvm_tool("llvm-objdump").ok_or("llvm-objdump not found: rustup component add llvm-tools")?;
    let out = Command::new(objdump)
        .args(["-d", "-C", "--no-show-raw-insn"])
        .arg(elf)
        .output()
        .map_err(|e| format!("llvm-objdump: {e}"))?;
    if !out.status.success() {
        return Err(format!("llvm-objdump failed: {}", String::from_utf8_lossy(&out.stderr)));
    }
    let mut graph = CallGraph::new();
    let mut current: Option<String> = None;
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        // A function starts: `80001234 <name>:`
        if let Some(rest) = line.strip_suffix(">:")
            && let Some(at) = rest.find(" <")
            && rest[..at].chars().all(|c| c.is_ascii_hexdigit())
        {
            let name = rest[at + 2..].to_string();
            graph.entry(name.clone()).or_default();
            current = Some(name);
            continue;
        }
        let (Some(f), Some(open)) = (current.as_ref(), line.rfind('<')) else { continue };
        let Some(close) = line[open..].find('>') else { continue };
        let target = &line[open + 1..open + close];
        // A reference into another function's middle (`<f+0x72>`) is no call: the disassembler decoding a literal
        // pool or padding as an instruction gives those. Calls, tail calls and taken addresses name a start.
        if target.contains('+') {
            continue;
        }
        let target = target.to_string();
        if &target != f {
            graph.entry(f.clone()).or_default().insert(target);
        }
    }
    Ok(graph)
}

/// Every function reachable from the functions whose names satisfy `root` (the roots included).
pub fn reachable(graph: &CallGraph, root: impl Fn(&str) -> bool) -> BTreeSet<String> {
    let mut seen: BTreeSet<String> = graph.keys().filter(|k| root(k)).cloned().collect();
    let mut todo: Vec<String> = seen.iter().cloned().collect();
    while let Some(f) = todo.pop() {
        for callee in graph.get(&f).into_iter().flatten() {
            if seen.insert(callee.clone()) {
                todo.push(callee.clone());
            }
        }
    }
    seen
}

/// True for a floating-point routine: the compiler's soft-float helpers (`__addsf3`, `__mulsf3`, `__ltsf2`,
/// `__fixsfsi`, `__floatsisf`, `__extendsfdf2`, ... and their double versions) and anything of libm.
pub fn is_float_routine(name: &str) -> bool {
    if name.contains("libm::") || name.contains("compiler_builtins::float::") {
        return true;
    }
    let Some(base) = name.strip_prefix("__") else { return false };
    let ops = ["add", "sub", "mul", "div", "neg", "pow", "eq", "ne", "lt", "le", "gt", "ge", "unord", "cmp"];
    let arith = ops.iter().any(|op| {
        base.strip_prefix(op).is_some_and(|r| matches!(r, "sf3" | "df3" | "sf2" | "df2" | "sf" | "df" | "sisf2"))
    });
    let conv = (base.starts_with("fix") && (base.contains("sf") || base.contains("df")))
        || (base.starts_with("float") && (base.ends_with("sf") || base.ends_with("df")))
        || base.starts_with("extend")
        || base.starts_with("trunc");
    arith || conv
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn float_routine_names() {
        for n in ["__addsf3", "__mulsf3", "__divdf3", "__ltsf2", "__unordsf2", "__fixsfsi", "__fixunssfsi"] {
            assert!(is_float_routine(n), "{n}");
        }
        for n in ["__floatsisf", "__floatunsidf", "__extendsfdf2", "__truncdfsf2", "libm::math::expf::expf"] {
            assert!(is_float_routine(n), "{n}");
        }
        for n in ["__aeabi_memcpy4", "memset", "__muldi3", "__udivdi3", "__ashldi3", "predictor_core::fixed::run"] {
            assert!(!is_float_routine(n), "{n}");
        }
    }

    #[test]
    fn reachability_by_hand() {
        let mut g = CallGraph::new();
        g.entry("a".into()).or_default().extend(["b".to_string(), "c".to_string()]);
        g.entry("b".into()).or_default().insert("d".into());
        g.entry("e".into()).or_default().insert("f".into());
        let r = reachable(&g, |n| n == "a");
        assert_eq!(r.into_iter().collect::<Vec<_>>(), vec!["a", "b", "c", "d"]);
        assert_eq!(strip_hash("x::y::h0123456789abcdef"), "x::y");
        assert_eq!(strip_hash("x::hello"), "x::hello");
    }
}
