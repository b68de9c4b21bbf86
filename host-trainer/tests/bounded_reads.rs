//! Every input the `anticipate` binary reads is bounded: a device that never ends (`/dev/zero`) given as a model,
//! data or checkpoint file is refused quickly with one error line naming it, never read until the memory runs out;
//! and `-` reads a CSV file or a model from standard input with the same result as the file itself.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure

use std::io::Write;
use std::path::Path;
use std::process::{Output, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{bin, p, scratch, stderr, stdout};

/// This suite's part of the scratch folders' names.
const SUITE: &str = "bounded";

/// How long one run may take: a bounded read of `/dev/zero` ends in well under a second; a run that reads it whole
/// would not end at all.
const DEADLINE: Duration = Duration::from_secs(120);

/// Runs the binary quietly with `args`, `input` on its standard input, killing it past [`DEADLINE`] (a failure).
fn run_with(args: &[&str], input: Option<&[u8]>) -> Output {
    let mut child = bin()
        .arg("--quiet")
        .args(args)
        .stdin(if input.is_some() { Stdio::piped() } else { Stdio::null() })
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    // Both outputs are drained while the run goes on: a report larger than a pipe's buffer would block it.
    let drain = |mut r: Box<dyn std::io::Read + Send>| {
        std::thread::spawn(move || {
            let mut bytes = Vec::new();
            r.read_to_end(&mut bytes).unwrap();
            bytes
        })
    };
    let out = drain(Box::new(child.stdout.take().unwrap()));
    let err = drain(Box::new(child.stderr.take().unwrap()));
    let writer = input.map(|bytes| {
        let mut stdin = child.stdin.take().unwrap();
        let bytes = bytes.to_vec();
        // The binary may stop reading early (an error): a broken pipe here is not the test's concern.
        std::thread::spawn(move || {
            let _ = stdin.write_all(&bytes);
        })
    });
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > DEADLINE {
            let _ = child.kill();
            let _ = child.wait();
            panic!("`anticipate {}` did not finish within {DEADLINE:?}", args.join(" "));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    if let Some(w) = writer {
        w.join().unwrap();
    }
    Output { status, stdout: out.join().unwrap(), stderr: err.join().unwrap() }
}

/// A failed run: a non-zero exit, no panic, and one line on standard error, `error: ...`, naming `file` and holding
/// each of `also`.
#[track_caller]
fn assert_one_error_naming(o: &Output, file: &str, also: &[&str]) {
    let e = stderr(o);
    assert!(!o.status.success(), "the run succeeded: {e}");
    assert_eq!(o.status.code(), Some(1), "an input file's error exits 1 (not killed, not a usage error): {e}");
    assert!(!e.contains("panicked"), "{e}");
    let lines: Vec<&str> = e.trim_end().lines().collect();
    assert_eq!(lines.len(), 1, "{e}");
    assert!(lines[0].starts_with("error: "), "{e}");
    assert!(lines[0].contains(file), "`{file}` not named: {e}");
    for a in also {
        assert!(lines[0].contains(a), "`{a}` not in: {e}");
    }
}

#[test]
fn a_device_that_never_ends_is_refused_as_a_model_data_or_checkpoint_file() {
    if !Path::new("/dev/zero").exists() {
        return;
    }
    let d = scratch(SUITE, "zero");
    let start = Instant::now();
    let o = run_with(&["inspect", "--model", "/dev/zero"], None);
    assert_one_error_naming(&o, "/dev/zero", &["the input goes on past the limit"]);
    let o = run_with(&["inspect", "--model", "/dev/zero", "--json"], None);
    assert_one_error_naming(&o, "/dev/zero", &[]);
    let o = run_with(&["evaluate", "--model", "/dev/zero"], None);
    assert_one_error_naming(&o, "/dev/zero", &["no model blob within the controller's capacities is this large"]);
    let o = run_with(&["cross-validate", "--data", "/dev/zero", "--epochs", "1", "--folds", "2"], None);
    assert_one_error_naming(&o, "/dev/zero", &["64 MiB", "--max-input-mib"]);
    let o = run_with(&["evaluate", "--model", "/dev/zero", "--data", "/dev/zero"], None);
    assert_one_error_naming(&o, "/dev/zero", &[]);
    let out = d.join("m.model");
    let o = run_with(&["train", "--data", "/dev/zero", "--epochs", "1", "--out", p(&out)], None);
    assert_one_error_naming(&o, "/dev/zero", &["--max-input-mib"]);
    assert!(!out.exists());
    let st = d.join("m.safetensors");
    let o = run_with(&["export", "--model", "/dev/zero", "--safetensors", p(&st)], None);
    assert_one_error_naming(&o, "/dev/zero", &[]);
    assert!(!st.exists());
    // A checkpoint that exists is read back: bounded by what a checkpoint of this model can hold.
    let o = run_with(
        &["train", "--epochs", "1", "--hidden", "4", "--embed", "4", "--checkpoint", "/dev/zero", "--out", p(&out)],
        None,
    );
    assert_one_error_naming(&o, "/dev/zero", &["checkpoint"]);
    assert!(!out.exists());
    println!("eight refusals of /dev/zero in {:?}", start.elapsed());
    let _ = std::fs::remove_dir_all(&d);
}

/// Under an address-space limit far below what reading a device to its end would take, the refusals still come as
/// one clean error: the reads never allocate past their bound (64 MiB for data, the blob bound for a model).
#[test]
#[cfg(target_os = "linux")]
fn refusals_stay_within_a_memory_limit() {
    if !Path::new("/dev/zero").exists() || !Path::new("/bin/sh").exists() {
        return;
    }
    for args in
        ["inspect --model /dev/zero", "cross-validate --data /dev/zero --epochs 1", "evaluate --model /dev/zero"]
    {
        // 512 MiB of address space: the binary, its threads' stacks and one bounded read fit; an unbounded read of
        // /dev/zero would fail to allocate.
        let o = std::process::Command::new("/bin/sh")
            .arg("-c")
            .arg(format!("ulimit -v 524288 && exec \"$0\" -q {args}"))
            .arg(env!("CARGO_BIN_EXE_anticipate"))
            .output()
            .unwrap();
        // The bound's own refusal, not an allocation that failed (Rust reports that as "out of memory").
        assert_one_error_naming(&o, "/dev/zero", &["past the limit"]);
    }
}

#[test]
fn a_model_file_one_byte_over_the_bound_is_refused_before_it_is_read() {
    let d = scratch(SUITE, "over");
    let sparse = |name: &str, len: u64| {
        let path = d.join(name);
        std::fs::File::create(&path).unwrap().set_len(len).unwrap();
        path
    };
    // `inspect` takes a blob or a safetensors file, `evaluate` a blob.
    let over = sparse("huge.model", host_trainer::export::MAX_MODEL_FILE_BYTES + 1);
    let o = run_with(&["inspect", "--model", p(&over)], None);
    assert_one_error_naming(&o, p(&over), &["the file is"]);
    let over = sparse("over.model", host_trainer::export::MAX_BLOB_BYTES + 1);
    let o = run_with(&["evaluate", "--model", p(&over)], None);
    assert_one_error_naming(&o, p(&over), &["the file is", "no model blob within the controller's capacities"]);
    let _ = std::fs::remove_dir_all(&d);
}

/// A JSON report without its timings (every key that starts with `seconds`).
fn untimed(json: &str) -> serde_json::Value {
    fn strip(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.retain(|k, _| !k.starts_with("seconds"));
                m.values_mut().for_each(strip);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let mut v: serde_json::Value = serde_json::from_str(json).unwrap();
    strip(&mut v);
    v
}

#[test]
fn standard_input_gives_what_the_file_gives() {
    let d = scratch(SUITE, "stdin");
    let csv = d.join("data.csv");
    stdout(&run_with(&["generate", "--dataset", "cad120-like", "--out", p(&csv)], None));
    let text = std::fs::read(&csv).unwrap();
    // `-` as an output is standard output: the same bytes as the file (whatever the command prints after them).
    let to_stdout = run_with(&["generate", "--dataset", "cad120-like", "--out", "-"], None);
    assert!(to_stdout.status.success(), "{}", stderr(&to_stdout));
    assert!(to_stdout.stdout.starts_with(&text), "`generate --out -` wrote another text");
    assert!(!Path::new("-").exists());
    let model = d.join("m.model");
    stdout(&run_with(&["train", "--data", p(&csv), "--epochs", "1", "--hidden", "8", "--out", p(&model)], None));

    // The data on standard input.
    let from_file = stdout(&run_with(&["evaluate", "--model", p(&model), "--data", p(&csv), "--json"], None));
    let from_stdin = stdout(&run_with(&["evaluate", "--model", p(&model), "--data", "-", "--json"], Some(&text)));
    assert_eq!(from_stdin, from_file);
    // The model on standard input.
    let blob = std::fs::read(&model).unwrap();
    let from_stdin = stdout(&run_with(&["evaluate", "--model", "-", "--data", p(&csv), "--json"], Some(&blob)));
    assert_eq!(from_stdin, from_file);
    let inspected = stdout(&run_with(&["inspect", "--model", p(&model), "--json"], None));
    assert_eq!(stdout(&run_with(&["inspect", "--model", "-", "--json"], Some(&blob))), inspected);
    // Cross-validation of the data on standard input.
    let cv = ["cross-validate", "--epochs", "1", "--folds", "2", "--hidden", "4", "--embed", "4", "--json"];
    let from_file = untimed(&stdout(&run_with(&[&cv[..], &["--data", p(&csv)]].concat(), None)));
    let from_stdin = untimed(&stdout(&run_with(&[&cv[..], &["--data", "-"]].concat(), Some(&text))));
    assert_eq!(from_stdin, from_file);

    // Bad data on standard input: named `<stdin>`, with the line.
    let o = run_with(&["evaluate", "--model", p(&model), "--data", "-"], Some(b"# rate_hz: 5\nsequence,frame\n"));
    assert_one_error_naming(&o, "<stdin>:2", &[]);
    // Two inputs cannot both be standard input.
    let o = run_with(&["evaluate", "--model", "-", "--data", "-"], Some(&blob));
    assert_one_error_naming(&o, "<stdin>", &["standard input is already read"]);
    // Empty standard input as a model.
    let o = run_with(&["inspect", "--model", "-"], Some(b""));
    assert_one_error_naming(&o, "<stdin>", &[]);
    let _ = std::fs::remove_dir_all(&d);
}

/// `import` reads its safetensors file through the bounded reader: a device that never ends is refused, not read.
#[test]
fn a_device_that_never_ends_is_refused_as_a_safetensors_file() {
    if !Path::new("/dev/zero").exists() {
        return;
    }
    let d = scratch(SUITE, "zero-safetensors");
    let out = d.join("m.model");
    let o = run_with(&["import", "--safetensors", "/dev/zero", "--out", p(&out)], None);
    assert_one_error_naming(&o, "/dev/zero", &["no safetensors file of a model within the controller's capacities"]);
    assert!(!out.exists());
    let _ = std::fs::remove_dir_all(&d);
}
