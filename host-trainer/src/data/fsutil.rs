//! File-system helpers shared by the loaders and writers: bounded reads with located errors (standard input
//! included), atomic writes and deterministic directory listings.

use std::fs;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use super::DataError;

/// The largest input file a loader reads by default: 64 MiB per file (each CSV file, CAD-120 annotation, skeleton or
/// segment file, ACTICIPATE trial file, cooperation file). The biggest published files are a few MiB (a CAD-120
/// skeleton file of a long video is about 3 MiB), so this refuses only what is not one of them: a device such as
/// `/dev/zero`, a pipe that never ends, a wrong file. Every loader's options carry the limit
/// (`max_input_bytes`); the CLI sets it with `--max-input-mib`.
pub const DEFAULT_MAX_INPUT_BYTES: u64 = 64 << 20;

/// What the error of an input over [`DEFAULT_MAX_INPUT_BYTES`] (or the limit given instead) tells the user.
pub(crate) const RAISE_INPUT_LIMIT: &str = "raise it with --max-input-mib";

/// The path that means standard input (for a read) or standard output (for [`write_atomic`]).
pub(crate) const STDIO_PATH: &str = "-";

/// How errors name standard input (a [`DataError`] whose path is `-` prints it so).
pub(crate) const STDIN_NAME: &str = "<stdin>";

/// True when `path` is `-`: standard input for a read, standard output for a write. (`./-` names a file called `-`.)
pub(crate) fn is_stdio(path: &Path) -> bool {
    path.as_os_str() == STDIO_PATH
}

/// `path` as errors show it: [`STDIN_NAME`] for `-`, else the path itself.
pub(crate) fn shown_path(path: &Path) -> PathBuf {
    if is_stdio(path) { PathBuf::from(STDIN_NAME) } else { path.to_path_buf() }
}

/// A byte count for messages: `64 MiB` when it is whole mebibytes, `5.32 MiB (5578772 bytes)` otherwise, and
/// plain bytes below a mebibyte.
pub(crate) fn format_size(bytes: u64) -> String {
    const MIB: u64 = 1 << 20;
    if bytes >= MIB && bytes.is_multiple_of(MIB) {
        format!("{} MiB", bytes / MIB)
    } else if bytes >= MIB {
        format!("{:.2} MiB ({bytes} bytes)", bytes as f64 / MIB as f64)
    } else {
        format!("{bytes} bytes")
    }
}

/// Reads a whole file, or standard input for `-`, refusing more than `limit` bytes; `advice` ends the error of an
/// input over the limit (what the input should be, or how to raise the limit: [`RAISE_INPUT_LIMIT`] for data).
///
/// No allocation ever comes from an unchecked length: a regular file whose length (from its metadata) is over the
/// limit is refused before a byte is read, and anything else (a device such as `/dev/zero`, a pipe, standard input,
/// or a regular file that grows while it is read) is read through [`Read::take`] of `limit + 1` bytes, refused when
/// more than `limit` arrive. Standard input is read once per process: a second read of `-` is refused (two inputs
/// cannot both be standard input). Errors name the file (`<stdin>` for standard input).
pub(crate) fn read_bounded(path: &Path, limit: u64, advice: &str) -> Result<Vec<u8>, DataError> {
    static STDIN_TAKEN: AtomicBool = AtomicBool::new(false);
    let limit_text = format_size(limit);
    let over = |what: String| DataError::new(format!("{what} the limit of {limit_text}: {advice}")).at_path(path);
    let cannot = |e: std::io::Error| DataError::new(format!("cannot read file: {e}")).at_path(path);
    let mut bytes = Vec::new();
    if is_stdio(path) {
        if STDIN_TAKEN.swap(true, Ordering::SeqCst) {
            return Err(DataError::new(
                "standard input is already read by another input of this command: give a file for one of them",
            )
            .at_path(path));
        }
        std::io::stdin()
            .lock()
            .take(limit.saturating_add(1))
            .read_to_end(&mut bytes)
            .map_err(|e| DataError::new(format!("cannot read standard input: {e}")).at_path(path))?;
    } else {
        let file = fs::File::open(path).map_err(cannot)?;
        let meta = file.metadata().map_err(cannot)?;
        if meta.is_dir() {
            return Err(DataError::new("cannot read file: it is a directory").at_path(path));
        }
        if meta.is_file() {
            if meta.len() > limit {
                return Err(over(format!("the file is {}, over", format_size(meta.len()))));
            }
            // The length is known and checked: one allocation of it (plus the byte that shows growth).
            bytes.reserve_exact(usize::try_from(meta.len()).unwrap_or(0).saturating_add(1));
        }
        file.take(limit.saturating_add(1)).read_to_end(&mut bytes).map_err(cannot)?;
    }
    if bytes.len() as u64 > limit {
        return Err(over("the input goes on past".to_string()));
    }
    Ok(bytes)
}

/// Reads a whole UTF-8 text file (standard input for `-`) of at most `limit` bytes ([`read_bounded`], the error of a
/// larger one saying to raise `--max-input-mib`), dropping a leading byte-order mark (spreadsheet exports often
/// write one).
pub(crate) fn read_text(path: &Path, limit: u64) -> Result<String, DataError> {
    let bytes = read_bounded(path, limit, RAISE_INPUT_LIMIT)?;
    text_from_bytes(bytes, path)
}

/// The text of a file's bytes as [`read_text`] gives it (UTF-8 checked, byte-order mark dropped); `path` names the
/// file in errors.
pub(crate) fn text_from_bytes(bytes: Vec<u8>, path: &Path) -> Result<String, DataError> {
    let mut text = String::from_utf8(bytes).map_err(|e| {
        // Report the line of the first bad byte so the user can find it.
        let good = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        let line = 1 + good.iter().filter(|&&b| b == b'\n').count();
        DataError::new("file is not valid UTF-8 text").at_path(path).at_line(line)
    })?;
    if text.starts_with('\u{feff}') {
        text.drain(..'\u{feff}'.len_utf8());
    }
    Ok(text)
}

/// When this environment variable holds a number of milliseconds, [`write_atomic`] prints
/// `paused before renaming <temporary> over <path>` on standard error once the temporary file is complete and synced,
/// then waits that long before the rename. It exists for the tests that kill the process inside that window.
pub(crate) const PAUSE_BEFORE_RENAME_ENV: &str = "ANTICIPATE_PAUSE_BEFORE_RENAME_MS";

/// Writes `contents` to `path` atomically: the bytes go to a fresh temporary file `.{name}.{pid}.{counter}.tmp` in
/// the same directory (so the rename cannot cross file systems), are synced, and the file is then renamed over
/// `path`. A reader therefore sees either the old file or the complete new one, never a truncated one.
///
/// A run killed between the temporary file's creation and the rename leaves it behind; before writing, this removes
/// the temporary files of `path` that such runs left: those whose process id is not a live process (on Linux, no
/// `/proc/<pid>`; elsewhere none is removed), never one of this process.
///
/// `-` writes the bytes to standard output (no temporary file). A path that exists and is not a regular file
/// (`/dev/null`, a named pipe, a terminal) is written to as it is: a rename would replace the device or pipe itself
/// with a regular file.
pub(crate) fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), DataError> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    if is_stdio(path) {
        let mut out = std::io::stdout().lock();
        return out
            .write_all(contents)
            .and_then(|()| out.flush())
            .map_err(|e| DataError::new(format!("cannot write to standard output: {e}")).at_path(path));
    }
    if let Ok(meta) = fs::metadata(path)
        && !meta.is_file()
        && !meta.is_dir()
    {
        return fs::OpenOptions::new()
            .write(true)
            .open(path)
            .and_then(|mut f| f.write_all(contents))
            .map_err(|e| DataError::new(format!("cannot write file: {e}")).at_path(path));
    }
    let file_name = path
        .file_name()
        .ok_or_else(|| DataError::new("output path has no file name").at_path(path))?
        .to_string_lossy()
        .into_owned();
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    remove_dead_temporaries(&dir, &file_name);
    let pid = std::process::id();
    // A leftover of a dead process that had our pid may hold the next name: take another.
    let mut attempts = 0;
    let (tmp, mut file) = loop {
        let tmp = dir.join(format!(".{file_name}.{pid}.{}.tmp", COUNTER.fetch_add(1, Ordering::Relaxed)));
        match fs::OpenOptions::new().write(true).create_new(true).open(&tmp) {
            Ok(f) => break (tmp, f),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists && attempts < 100 => attempts += 1,
            Err(e) => return Err(DataError::new(format!("cannot write file: {e}")).at_path(path)),
        }
    };
    let result = (|| {
        file.write_all(contents)?;
        file.sync_all()?;
        drop(file);
        if let Some(ms) = std::env::var(PAUSE_BEFORE_RENAME_ENV).ok().and_then(|v| v.parse::<u64>().ok()) {
            eprintln!("paused before renaming {} over {}", tmp.display(), path.display());
            std::thread::sleep(std::time::Duration::from_millis(ms));
        }
        fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = fs::remove_file(&tmp);
        DataError::new(format!("cannot write file: {e}")).at_path(path)
    })
}

/// The process id in the name of one of [`write_atomic`]'s temporary files of `file_name`
/// (`.{file_name}.{pid}.{counter}.tmp`), or `None` for any other name.
fn temporary_pid(name: &str, file_name: &str) -> Option<u32> {
    let rest = name.strip_prefix('.')?.strip_prefix(file_name)?.strip_prefix('.')?.strip_suffix(".tmp")?;
    let (pid, counter) = rest.split_once('.')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    (digits(pid) && digits(counter)).then(|| pid.parse().ok()).flatten()
}

/// True when the process `pid` may be running: on Linux, `/proc/<pid>` exists (or `/proc` is not mounted, when
/// nothing can be known); elsewhere always (so no temporary file is ever taken for a dead run's).
fn process_may_be_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        !Path::new("/proc/self").exists() || Path::new("/proc").join(pid.to_string()).exists()
    } else {
        true
    }
}

/// Removes from `dir` the temporary files of `file_name` that [`write_atomic`] runs killed before their rename left:
/// those of processes no longer alive, never this process's. Best effort: a file that cannot be removed stays.
fn remove_dead_temporaries(dir: &Path, file_name: &str) {
    let Ok(entries) = fs::read_dir(dir) else { return };
    let me = std::process::id();
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(|n| temporary_pid(n, file_name)) else { continue };
        if pid != me && !process_may_be_alive(pid) && entry.file_type().is_ok_and(|t| t.is_file()) {
            let _ = fs::remove_file(entry.path());
        }
    }
}

/// The entries of `dir` in sorted file-name order (determinism: `read_dir` order is unspecified).
pub(crate) fn sorted_entries(dir: &Path) -> Result<Vec<PathBuf>, DataError> {
    let err = |e: std::io::Error| DataError::new(format!("cannot list directory: {e}")).at_path(dir);
    let mut entries = Vec::new();
    for entry in fs::read_dir(dir).map_err(err)? {
        entries.push(entry.map_err(err)?.path());
    }
    entries.sort();
    Ok(entries)
}

/// A uniquely named scratch directory under the system temporary directory, removed on drop.
#[cfg(test)]
pub(crate) struct TempDir(PathBuf);

#[cfg(test)]
impl TempDir {
    /// Creates a fresh directory whose name includes `tag`, the process id and a counter.
    pub(crate) fn new(tag: &str) -> Self {
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let dir = std::env::temp_dir().join(format!(
            "host-trainer-{tag}-{}-{}",
            std::process::id(),
            COUNTER.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).expect("create temp dir");
        TempDir(dir)
    }

    /// The directory.
    pub(crate) fn path(&self) -> &Path {
        &self.0
    }
}

#[cfg(test)]
impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temporary() {
        let dir = TempDir::new("fsutil");
        let path = dir.path().join("out.txt");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second").unwrap();
        assert_eq!(fs::read_to_string(&path).unwrap(), "second");
        assert_eq!(sorted_entries(dir.path()).unwrap(), vec![path]);
    }

    #[test]
    fn atomic_write_into_missing_directory_is_an_error() {
        let dir = TempDir::new("fsutil");
        let path = dir.path().join("missing").join("out.txt");
        let err = write_atomic(&path, b"x").unwrap_err();
        assert_eq!(err.path.as_deref(), Some(path.as_path()));
    }

    #[test]
    fn read_text_strips_bom_and_locates_bad_utf8() {
        let dir = TempDir::new("fsutil");
        let path = dir.path().join("a.txt");
        fs::write(&path, b"\xef\xbb\xbfhello\n").unwrap();
        assert_eq!(read_text(&path, DEFAULT_MAX_INPUT_BYTES).unwrap(), "hello\n");
        fs::write(&path, b"ok\nok\nbad \xff\n").unwrap();
        let err = read_text(&path, DEFAULT_MAX_INPUT_BYTES).unwrap_err();
        assert_eq!(err.line, Some(3));
        let err = read_text(&dir.path().join("nope.txt"), DEFAULT_MAX_INPUT_BYTES).unwrap_err();
        assert!(err.message.starts_with("cannot read file"), "{err}");
    }

    #[test]
    fn bounded_reads_take_up_to_the_limit_and_refuse_more_naming_the_file() {
        let dir = TempDir::new("fsutil");
        let path = dir.path().join("data.csv");
        fs::write(&path, [b'x'; 100]).unwrap();
        assert_eq!(read_bounded(&path, 100, RAISE_INPUT_LIMIT).unwrap().len(), 100);
        let err = read_bounded(&path, 99, RAISE_INPUT_LIMIT).unwrap_err();
        assert_eq!(err.path.as_deref(), Some(path.as_path()));
        assert_eq!(
            err.to_string(),
            format!(
                "{}: the file is 100 bytes, over the limit of 99 bytes: raise it with --max-input-mib",
                path.display()
            )
        );
        let err = read_text(&path, 10).unwrap_err().to_string();
        assert!(err.contains("data.csv") && err.contains("--max-input-mib"), "{err}");
        // A device that never ends: refused once the limit has passed (the read terminates).
        if Path::new("/dev/zero").exists() {
            let err = read_bounded(Path::new("/dev/zero"), 1 << 20, RAISE_INPUT_LIMIT).unwrap_err().to_string();
            assert_eq!(err, "/dev/zero: the input goes on past the limit of 1 MiB: raise it with --max-input-mib");
            let err = read_bounded(Path::new("/dev/zero"), DEFAULT_MAX_INPUT_BYTES, "x").unwrap_err().to_string();
            assert!(err.contains("64 MiB"), "{err}");
        }
        // An empty device reads as empty; a directory is refused.
        if Path::new("/dev/null").exists() {
            assert!(read_bounded(Path::new("/dev/null"), 0, "").unwrap().is_empty());
        }
        let err = read_bounded(dir.path(), 10, "").unwrap_err();
        assert!(err.message.contains("directory"), "{err}");
        assert_eq!(format_size(64 << 20), "64 MiB");
        assert_eq!(format_size(1536 << 10), "1.50 MiB (1572864 bytes)");
    }

    #[test]
    fn standard_input_is_named_so_in_errors() {
        assert!(is_stdio(Path::new("-")) && !is_stdio(Path::new("./-")));
        assert_eq!(shown_path(Path::new("-")), Path::new("<stdin>"));
        assert_eq!(DataError::new("bad").at_path("-").at_line(3).to_string(), "<stdin>:3: bad");
        assert_eq!(DataError::new("bad").at_path("./-").to_string(), "./-: bad");
    }

    #[test]
    fn atomic_write_removes_the_temporaries_of_dead_runs_only() {
        let dir = TempDir::new("fsutil");
        let path = dir.path().join("out.txt");
        let me = std::process::id();
        let dead = dir.path().join(".out.txt.999999999.0.tmp");
        let kept = [
            ".out.txt.notes.tmp".to_string(),
            format!(".out.txt.{me}.999999.tmp"),
            ".other.txt.999999999.0.tmp".to_string(),
            ".out.txt.999999999.x.tmp".to_string(),
            "out.txt.999999999.0.tmp".to_string(),
        ];
        fs::write(&dead, b"half").unwrap();
        for k in &kept {
            fs::write(dir.path().join(k), b"keep").unwrap();
        }
        write_atomic(&path, b"new").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"new");
        assert_eq!(dead.exists(), !cfg!(target_os = "linux"), "the dead run's temporary file");
        for k in &kept {
            assert!(dir.path().join(k).exists(), "{k} was removed");
        }
        assert_eq!(temporary_pid(".out.txt.12.3.tmp", "out.txt"), Some(12));
        assert_eq!(temporary_pid(".out.txt.7.12.3.tmp", "out.txt"), None);
        assert_eq!(temporary_pid(".out.txt.7.12.3.tmp", "out.txt.7"), Some(12));
        assert_eq!(temporary_pid(".out.txt..3.tmp", "out.txt"), None);
        assert!(process_may_be_alive(me));
    }
}
