//! Links with cortex-m-rt's `link.x` and this crate's `memory.x`, and builds in the suite named by `FW_SUITE`
//! (default `../generated/suite.bin`, written by `cargo run -p firmware-sim --release -- gen`).

use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").unwrap_or_default());
    let manifest = PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    if let Err(e) = fs::write(out.join("memory.x"), include_bytes!("memory.x")) {
        panic!("cannot write memory.x: {e}");
    }
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rustc-link-arg=-Tlink.x");
    suite(&manifest, &out);
}

/// Writes `suite.rs`: the weight and cooperation-table buffers' capacities (read from the suite header) and the
/// suite's bytes.
fn suite(manifest: &std::path::Path, out: &std::path::Path) {
    println!("cargo:rerun-if-env-changed=FW_SUITE");
    let path = match env::var_os("FW_SUITE") {
        Some(p) => PathBuf::from(p),
        None => manifest.join("../generated/suite.bin"),
    };
    let path = fs::canonicalize(&path).unwrap_or_else(|e| {
        panic!("suite {}: {e}; write one with `cargo run -p firmware-sim --release -- gen`", path.display())
    });
    println!("cargo:rerun-if-changed={}", path.display());
    let bytes = fs::read(&path).unwrap_or_else(|e| panic!("suite {}: {e}", path.display()));
    let cap = match bytes.get(8..12) {
        Some(&[a, b, c, d]) if bytes.starts_with(b"FWSU") => u32::from_le_bytes([a, b, c, d]),
        _ => panic!("{} is not a firmware-sim suite", path.display()),
    };
    // Version 2 added the cooperation-table capacity at 16..20; an older suite file must be regenerated.
    if bytes.get(4..6) != Some(&[2, 0][..]) {
        panic!(
            "suite {} has another format version; write it again with `cargo run -p firmware-sim --release -- gen`",
            path.display()
        );
    }
    let coop = match bytes.get(16..20) {
        Some(&[a, b, c, d]) => u32::from_le_bytes([a, b, c, d]),
        _ => panic!("{} is not a firmware-sim suite", path.display()),
    };
    let code = format!(
        "/// Weights of the largest model in the suite.\npub const PARAM_CAP: usize = {cap};\n\
         /// Entries of the largest cooperation-model table in the suite.\npub const COOP_CAP: usize = {coop};\n\
         /// Word alignment for the suite, so the fixed-point weights in it are word-aligned (the suite keeps\n\
         /// every blob at a multiple of 4 bytes) and the core's word-load kernels read them.\n\
         #[repr(C, align(4))]\nstruct Aligned<T: ?Sized>(T);\n\
         static SUITE_WORDS: &Aligned<[u8]> = &Aligned(*include_bytes!({:?}));\n\
         /// The suite built into the image.\npub static SUITE: &[u8] = &SUITE_WORDS.0;\n",
        path.display().to_string()
    );
    if let Err(e) = fs::write(out.join("suite.rs"), code) {
        panic!("cannot write suite.rs: {e}");
    }
}
