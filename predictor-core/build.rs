//! Sets `cfg(arm_dsp)` when building for an ARMv7E-M core (`thumbv7em-*`: Cortex-M4 and M7), whose DSP instructions
//! the fixed-point kernels use (`fixed::kernel`). Stable Rust exposes no `target_feature` cfg for them.

fn main() {
    println!("cargo::rustc-check-cfg=cfg(arm_dsp)");
    println!("cargo::rerun-if-changed=build.rs");
    let target = std::env::var("TARGET").unwrap_or_default();
    if target.starts_with("thumbv7em") {
        println!("cargo::rustc-cfg=arm_dsp");
    }
}
