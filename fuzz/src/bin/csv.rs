//! libFuzzer target: the entry of `host_trainer::fuzz::TARGETS` named like this file.
//! Every file in this folder is the same; a new target is a copy under the new entry's name.
#![no_main]

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    let name = env!("CARGO_BIN_NAME");
    assert!(host_trainer::fuzz::run(name, data), "no entry named {name} in host_trainer::fuzz::TARGETS");
});
