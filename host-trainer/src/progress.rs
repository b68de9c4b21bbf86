//! Progress of long work, on standard error: bars on a terminal, a plain line at a fixed interval otherwise (a log
//! file, CI, a pipe), a line per epoch when verbose, nothing when quiet. Standard output carries only results.
//!
//! Trainings report their epochs by name ([`Progress::epoch`]); a run appears with its first epoch and ends by the
//! trainer's own rule, which the tracker applies to the epochs it sees: after `max_epochs`, or, with early stopping,
//! `patience` epochs after the best validation loss (a strictly lower one). A bar's length is therefore the epoch at
//! which the run stops if the validation loss does not improve again, and a bar ends exactly where early stopping
//! ends the run.

use crate::train::{EpochStats, TrainConfig};
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How a command reports progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Nothing on standard error but warnings and errors.
    Quiet,
    /// Progress bars (standard error is a terminal).
    Bars,
    /// One status line every interval (standard error is not a terminal).
    Lines,
    /// A line for every epoch of every run, and for every stage.
    Verbose,
}

impl Mode {
    /// The mode for the command-line flags: quiet wins, then verbose, then bars on a terminal, else lines.
    pub fn from_flags(quiet: bool, verbose: bool) -> Mode {
        if quiet {
            Mode::Quiet
        } else if verbose {
            Mode::Verbose
        } else if std::io::stderr().is_terminal() {
            Mode::Bars
        } else {
            Mode::Lines
        }
    }
}

/// One training as the tracker follows it.
struct Run {
    name: String,
    max_epochs: usize,
    patience: usize,
    epoch: usize,
    best_epoch: usize,
    best_val: Option<f64>,
    train_loss: f64,
    val_loss: Option<f64>,
    done: bool,
    bar: Option<ProgressBar>,
}

impl Run {
    /// The epoch at which the run stops if its validation loss does not improve again.
    fn expected_end(&self) -> usize {
        if self.patience > 0 && self.val_loss.is_some() {
            self.max_epochs.min(self.best_epoch + self.patience)
        } else {
            self.max_epochs
        }
    }

    fn status(&self) -> String {
        let val = self.val_loss.map(|v| format!(", val {v:.3}")).unwrap_or_default();
        format!("{} epoch {}/{}, train {:.3}{val}", self.name, self.epoch, self.expected_end(), self.train_loss)
    }
}

#[derive(Default)]
struct State {
    stage: String,
    runs: Vec<Run>,
    finished: usize,
}

struct Shared {
    mode: Mode,
    label: String,
    start: Instant,
    state: Mutex<State>,
    multi: Option<MultiProgress>,
    stop: (Mutex<bool>, Condvar),
}

impl Shared {
    fn state(&self) -> MutexGuard<'_, State> {
        // A thread that panicked while holding the lock left counters at worst stale: keep reporting.
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn elapsed(&self) -> String {
        seconds(self.start.elapsed())
    }

    /// The status line of the lines mode.
    fn line(&self) -> String {
        let st = self.state();
        let mut line = format!("[{}] {}", self.elapsed(), self.label);
        if !st.stage.is_empty() {
            let _ = write!(line, ": {}", st.stage);
        }
        let active: Vec<String> = st.runs.iter().filter(|r| !r.done).map(Run::status).collect();
        if !active.is_empty() {
            let shown = active.iter().take(4).cloned().collect::<Vec<_>>().join("; ");
            let _ = write!(line, "; {shown}");
            if active.len() > 4 {
                let _ = write!(line, "; {} more running", active.len() - 4);
            }
        }
        if st.finished > 0 {
            let _ = write!(line, "; {} trainings done", st.finished);
        }
        line
    }
}

/// A progress tracker shared by the threads of one command. Dropping it stops its ticker and clears its bars.
pub struct Progress {
    shared: Arc<Shared>,
    ticker: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for Progress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Progress").field("mode", &self.shared.mode).field("label", &self.shared.label).finish()
    }
}

/// Formats a duration as people read it: `8.2 s`, `3 min 05 s`.
fn seconds(d: Duration) -> String {
    let s = d.as_secs_f64();
    if s < 60.0 { format!("{s:.1} s") } else { format!("{} min {:02} s", (s / 60.0) as u64, (s as u64) % 60) }
}

impl Progress {
    /// A tracker for the command `label` in `mode`; in the lines mode a status line is printed every `interval`
    /// (the first after one interval, so a command shorter than that prints none).
    pub fn new(mode: Mode, label: &str, interval: Duration) -> Progress {
        let multi = (mode == Mode::Bars).then(|| MultiProgress::with_draw_target(ProgressDrawTarget::stderr()));
        let shared = Arc::new(Shared {
            mode,
            label: label.to_string(),
            start: Instant::now(),
            state: Mutex::new(State::default()),
            multi,
            stop: (Mutex::new(false), Condvar::new()),
        });
        let ticker = (mode == Mode::Lines).then(|| {
            let shared = Arc::clone(&shared);
            std::thread::spawn(move || {
                let (lock, cv) = &shared.stop;
                // The flag is checked before every wait (a tracker dropped before this thread first ran must not
                // leave it waiting a whole interval), and a line is printed with no lock held, so a slow standard
                // error delays only this thread. A late tick waits a whole interval again rather than catching up.
                let mut next = Instant::now() + interval;
                loop {
                    {
                        let mut stopped = lock.lock().unwrap_or_else(|e| e.into_inner());
                        loop {
                            if *stopped {
                                return;
                            }
                            let left = next.saturating_duration_since(Instant::now());
                            if left.is_zero() {
                                break;
                            }
                            stopped = cv.wait_timeout(stopped, left).unwrap_or_else(|e| e.into_inner()).0;
                        }
                    }
                    let line = shared.line();
                    eprintln!("{line}");
                    next = Instant::now() + interval;
                }
            })
        });
        Progress { shared, ticker }
    }

    /// A tracker that reports nothing (for library callers and tests).
    pub fn quiet() -> Progress {
        Progress::new(Mode::Quiet, "", Duration::from_secs(10))
    }

    /// The mode.
    pub fn mode(&self) -> Mode {
        self.shared.mode
    }

    /// Names what the command is doing now (`experiment 3 of 6: prediction-length`); printed at once when verbose
    /// or in the lines mode, and part of every later status line.
    pub fn stage(&self, text: impl Into<String>) {
        let text = text.into();
        match self.shared.mode {
            Mode::Lines | Mode::Verbose => eprintln!("[{}] {}: {text}", self.shared.elapsed(), self.shared.label),
            Mode::Bars => {
                if let Some(m) = &self.shared.multi {
                    let _ = m.println(format!("{}: {text}", self.shared.label));
                }
            }
            Mode::Quiet => {}
        }
        self.shared.state().stage = text;
    }

    /// One finished epoch of the training `name`, which runs with `cfg`'s epoch limit and patience.
    pub fn epoch(&self, name: &str, cfg: &TrainConfig, s: &EpochStats) {
        self.epoch_with(name, cfg.max_epochs, cfg.patience, s);
    }

    /// [`Progress::epoch`] with the limits given directly.
    pub fn epoch_with(&self, name: &str, max_epochs: usize, patience: usize, s: &EpochStats) {
        if self.shared.mode == Mode::Quiet {
            return;
        }
        let mut st = self.shared.state();
        let i = match st.runs.iter().position(|r| r.name == name && !r.done) {
            Some(i) => i,
            None => {
                let bar = self.shared.multi.as_ref().map(|m| {
                    let b = m.add(ProgressBar::new(max_epochs as u64));
                    let style =
                        ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos:>3}/{len} epochs {msg} ({elapsed})")
                            .unwrap_or_else(|_| ProgressStyle::default_bar())
                            .progress_chars("=> ");
                    b.set_style(style);
                    b.set_prefix(name.to_string());
                    b
                });
                st.runs.push(Run {
                    name: name.to_string(),
                    max_epochs,
                    patience,
                    epoch: 0,
                    best_epoch: 0,
                    best_val: None,
                    train_loss: 0.0,
                    val_loss: None,
                    done: false,
                    bar,
                });
                st.runs.len() - 1
            }
        };
        let run = &mut st.runs[i];
        run.epoch = s.epoch;
        run.train_loss = s.train_loss;
        run.val_loss = s.val_loss;
        if let Some(v) = s.val_loss
            && run.best_val.is_none_or(|b| v < b)
        {
            run.best_val = Some(v);
            run.best_epoch = s.epoch;
        }
        let end = run.expected_end();
        let finished = s.epoch >= end;
        if let Some(b) = &run.bar {
            b.set_length(end as u64);
            b.set_position(s.epoch as u64);
            let val = s.val_loss.map(|v| format!(" val {v:.3}")).unwrap_or_default();
            b.set_message(format!("train {:.3}{val}", s.train_loss));
        }
        let mut say = Vec::new();
        if self.shared.mode == Mode::Verbose {
            say.push(format!("[{}] {}", self.shared.elapsed(), run.status()));
        }
        if finished {
            run.done = true;
            if let Some(b) = run.bar.take() {
                b.finish_and_clear();
                if let Some(m) = &self.shared.multi {
                    m.remove(&b);
                }
            }
            if self.shared.mode == Mode::Verbose {
                let kept =
                    if run.best_val.is_some() { format!(", kept epoch {}", run.best_epoch) } else { String::new() };
                say.push(format!("[{}] {}: done after {} epochs{kept}", self.shared.elapsed(), run.name, run.epoch));
            }
            st.finished += 1;
            // Finished runs are kept only as a count: a report trains hundreds of models.
            st.runs.retain(|r| !r.done);
        }
        drop(st);
        for line in say {
            eprintln!("{line}");
        }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        {
            let (lock, cv) = &self.shared.stop;
            *lock.lock().unwrap_or_else(|e| e.into_inner()) = true;
            cv.notify_all();
        }
        if let Some(t) = self.ticker.take() {
            let _ = t.join();
        }
        for r in &mut self.shared.state().runs {
            if let Some(b) = r.bar.take() {
                b.finish_and_clear();
            }
        }
        if let Some(m) = &self.shared.multi {
            let _ = m.clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(epoch: usize, val: Option<f64>) -> EpochStats {
        EpochStats { epoch, train_loss: 1.0, val_loss: val, seconds: 0.0, iterations: epoch as u64 }
    }

    fn runs(p: &Progress) -> Vec<(String, usize, usize)> {
        p.shared.state().runs.iter().map(|r| (r.name.clone(), r.epoch, r.expected_end())).collect()
    }

    #[test]
    fn a_run_ends_where_early_stopping_ends_it() {
        // Lines mode with an interval no test reaches: the state is followed, nothing is printed.
        let p = Progress::new(Mode::Lines, "t", Duration::from_secs(3600));
        // Patience 3: the best validation loss at epoch 2 means the run stops after epoch 5.
        let vals = [3.0, 2.0, 2.5, 2.0, 2.2];
        for (i, &v) in vals.iter().enumerate() {
            p.epoch_with("fold 0", 100, 3, &stats(i + 1, Some(v)));
            if i < 4 {
                assert_eq!(runs(&p), vec![("fold 0".to_string(), i + 1, if i == 0 { 4 } else { 5 })]);
            }
        }
        // An equal loss is not a new best (the trainer's strict rule), so epoch 5 ended the run.
        assert!(runs(&p).is_empty());
        assert_eq!(p.shared.state().finished, 1);
        // Without validation the run goes to the epoch limit.
        p.epoch_with("fold 1", 2, 3, &stats(1, None));
        assert_eq!(runs(&p), vec![("fold 1".to_string(), 1, 2)]);
        p.epoch_with("fold 1", 2, 3, &stats(2, None));
        assert!(runs(&p).is_empty());
        assert_eq!(p.shared.state().finished, 2);
    }

    #[test]
    fn the_status_line_names_the_stage_and_the_runs() {
        let p = Progress::new(Mode::Lines, "report", Duration::from_secs(3600));
        p.shared.state().stage = "beam-mass".into();
        p.epoch_with("N=8 fold 2", 200, 20, &stats(7, Some(1.25)));
        let line = p.shared.line();
        assert!(line.ends_with("] report: beam-mass; N=8 fold 2 epoch 7/27, train 1.000, val 1.250"), "{line}");
        assert_eq!(seconds(Duration::from_secs(185)), "3 min 05 s");
        assert_eq!(seconds(Duration::from_millis(8200)), "8.2 s");
    }

    #[test]
    fn a_bar_is_as_long_as_the_run_can_still_go() {
        // Bars mode (drawn nowhere: the tests' standard error is not a terminal): the bar's length follows the
        // epoch at which early stopping would end the run, and the bar goes when the run ends.
        let p = Progress::new(Mode::Bars, "t", Duration::from_secs(3600));
        let len = |p: &Progress| p.shared.state().runs[0].bar.as_ref().and_then(|b| b.length());
        p.epoch_with("fold 0", 50, 10, &stats(1, Some(2.0)));
        assert_eq!(len(&p), Some(11));
        p.epoch_with("fold 0", 50, 10, &stats(2, Some(1.0)));
        assert_eq!(len(&p), Some(12));
        for e in 3..=12 {
            p.epoch_with("fold 0", 50, 10, &stats(e, Some(1.5)));
        }
        assert!(runs(&p).is_empty(), "the run ended at epoch 12, where its bar did");
    }

    #[test]
    fn quiet_tracks_nothing() {
        let p = Progress::quiet();
        p.epoch_with("x", 5, 0, &stats(1, None));
        assert!(runs(&p).is_empty());
    }
}
