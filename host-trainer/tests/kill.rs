//! The trainer survives being killed: the real `anticipate train` binary, killed (SIGKILL) while it writes a model
//! over an existing one, leaves the previous model intact and loadable; and a run killed after some checkpointed
//! epochs, started again, ends with the same model, bit for bit, as a run never interrupted.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing, clippy::panic)] // test code: a failure is a test failure

use host_trainer::export::OwnedModel;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The pause `write_atomic` makes between the complete temporary file and the rename when this is set.
const PAUSE_ENV: &str = "ANTICIPATE_PAUSE_BEFORE_RENAME_MS";

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("anticipate-kill-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `anticipate --quiet train` on the built-in data with a small model, `epochs` epochs, `seed`, writing `out`.
fn train(out: &Path, epochs: usize, seed: u64, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_anticipate"));
    c.args(["--quiet", "train", "--builtin", "cad120-like", "--hidden", "8", "--embed", "12", "--patience", "1000"])
        .args(["--epochs", &epochs.to_string(), "--seed", &seed.to_string(), "--out", s(out)])
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::null());
    c
}

fn train_to_end(out: &Path, epochs: usize, seed: u64, extra: &[&str]) {
    let o = train(out, epochs, seed, extra).stderr(Stdio::piped()).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn killed_between_the_complete_temporary_file_and_the_rename_the_old_model_stays() {
    let d = scratch("pause");
    let model = d.join("m.model");
    train_to_end(&model, 2, 1, &[]);
    let before = std::fs::read(&model).unwrap();
    let old = OwnedModel::read(&model).unwrap();

    // A different run over the same file, paused inside write_atomic's window, then killed there.
    let mut child = train(&model, 3, 2, &[]).env(PAUSE_ENV, "60000").stderr(Stdio::piped()).spawn().unwrap();
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    stderr.read_line(&mut line).unwrap();
    assert!(line.starts_with("paused before renaming "), "unexpected output: {line}");
    let tmp =
        PathBuf::from(line.trim_end().strip_prefix("paused before renaming ").unwrap().split(" over ").next().unwrap());
    // The window is real: the new model is complete on disk, only not yet in place.
    let new_blob = std::fs::read(&tmp).unwrap();
    let new = OwnedModel::from_blob(&new_blob, &tmp).unwrap();
    assert_ne!(new.params, old.params, "the interrupted run trains another model");
    child.kill().unwrap();
    child.wait().unwrap();

    assert_eq!(std::fs::read(&model).unwrap(), before, "the previous model changed");
    assert_eq!(OwnedModel::read(&model).unwrap(), old);

    // The killed run left its temporary file; the next write of the same model removes it (its process is dead).
    assert!(tmp.exists(), "the killed run's temporary file is gone already");
    train_to_end(&model, 2, 1, &[]);
    assert!(!tmp.exists(), "the next write left the killed run's temporary file {}", tmp.display());
    assert_eq!(std::fs::read(&model).unwrap(), before);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn killed_at_any_moment_the_model_file_is_the_old_one_or_the_complete_new_one() {
    let d = scratch("anytime");
    let model = d.join("m.model");
    train_to_end(&model, 2, 1, &[]);
    let old = std::fs::read(&model).unwrap();
    let fresh = d.join("fresh.model");
    train_to_end(&fresh, 4, 3, &[]);
    let new = std::fs::read(&fresh).unwrap();
    // How long a whole run takes here, to spread the kills over it and past its end (start-up times vary).
    let start = Instant::now();
    train_to_end(&d.join("timing.model"), 4, 3, &[]);
    let span = start.elapsed();
    let (mut saw_old, mut saw_new) = (0, 0);
    for i in 0..16u32 {
        std::fs::write(&model, &old).unwrap();
        let mut child = train(&model, 4, 3, &[]).stderr(Stdio::null()).spawn().unwrap();
        std::thread::sleep(span.mul_f64(f64::from(i) / 10.0));
        let _ = child.kill();
        child.wait().unwrap();
        let now = std::fs::read(&model).unwrap();
        assert!(
            now == old || now == new,
            "kill {i} after {:?} left a model that is neither",
            span.mul_f64(f64::from(i) / 10.0)
        );
        OwnedModel::from_blob(&now, &model).unwrap();
        if now == old { saw_old += 1 } else { saw_new += 1 }
    }
    println!("run of {span:?}: {saw_old} kills left the old model, {saw_new} found the new one in place");
    assert!(saw_old > 0, "no kill landed before the rename");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_run_killed_after_checkpointed_epochs_resumes_to_the_uninterrupted_model() {
    let d = scratch("resume");
    let epochs = 40;
    let straight = d.join("straight.model");
    train_to_end(&straight, epochs, 5, &[]);

    let ck = d.join("run.ckpt");
    let resumed = d.join("resumed.model");
    let mut child = train(&resumed, epochs, 5, &["--checkpoint", s(&ck)]).stderr(Stdio::null()).spawn().unwrap();
    // Kill as soon as the first checkpoint is in place: some epochs are done, most are not.
    let deadline = Instant::now() + Duration::from_secs(120);
    while !ck.exists() {
        assert!(Instant::now() < deadline, "no checkpoint appeared");
        assert!(child.try_wait().unwrap().is_none(), "the run ended before it could be killed");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let done = host_trainer::train::Checkpoint::load(&ck).unwrap().epoch;
    assert!(done >= 1 && done < epochs, "killed after {done} of {epochs} epochs");
    assert!(!resumed.exists(), "the killed run wrote its model");

    // The same command again resumes from the checkpoint.
    train_to_end(&resumed, epochs, 5, &["--checkpoint", s(&ck)]);
    assert_eq!(std::fs::read(&resumed).unwrap(), std::fs::read(&straight).unwrap(), "resumed after epoch {done}");
    println!("killed after epoch {done} of {epochs}; the resumed run's blob equals the uninterrupted one");
    let _ = std::fs::remove_dir_all(&d);
}
