//! File-system helpers shared by the loaders and writers: reading text with located errors, atomic writes and
//! deterministic directory listings.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use super::DataError;

/// Reads a whole UTF-8 text file, dropping a leading byte-order mark (spreadsheet exports often write one).
pub(crate) fn read_text(path: &Path) -> Result<String, DataError> {
    let bytes = fs::read(path).map_err(|e| DataError::new(format!("cannot read file: {e}")).at_path(path))?;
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

/// Writes `contents` to `path` atomically: the bytes go to a fresh temporary file in the same directory (so the
/// rename cannot cross file systems), are synced, and the file is then renamed over `path`. A reader therefore sees
/// either the old file or the complete new one, never a truncated one.
///
/// A path that exists and is not a regular file (`/dev/null`, a named pipe, a terminal) is written to as it is: a
/// rename would replace the device or pipe itself with a regular file.
pub(crate) fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), DataError> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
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
    let tmp = dir.join(format!(".{file_name}.{}.{}.tmp", std::process::id(), COUNTER.fetch_add(1, Ordering::Relaxed)));
    let result = (|| {
        let mut file = fs::OpenOptions::new().write(true).create_new(true).open(&tmp)?;
        file.write_all(contents)?;
        file.sync_all()?;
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
        assert_eq!(read_text(&path).unwrap(), "hello\n");
        fs::write(&path, b"ok\nok\nbad \xff\n").unwrap();
        let err = read_text(&path).unwrap_err();
        assert_eq!(err.line, Some(3));
        let err = read_text(&dir.path().join("nope.txt")).unwrap_err();
        assert!(err.message.starts_with("cannot read file"), "{err}");
    }
}
