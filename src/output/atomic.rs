//! Atomic file writes: write beside the target under a temporary name, sync, rename into place.
//!
//! A reader (or a resumed run) therefore sees either the old file, no file, or the complete new
//! file, never a half-written one. The temporary name is `.<file>.tmp-<pid>-<counter>` in the
//! target's directory, so the rename never crosses a file system.
//!
//! [`write_all`] does the same for a frame's files together: every temporary is written and
//! synced before any is renamed, and each folder is synced once, after its renames. A file's
//! sync waits on the disk, so `render`'s writer thread calls it, not the worker threads that
//! encode.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Error, Result};

/// Distinguishes temporary files of concurrent writers in one process.
static COUNTER: AtomicU64 = AtomicU64::new(0);

/// Writes `bytes` to `path` atomically, creating parent directories as needed.
pub fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    write_with(path, |w| w.write_all(bytes))
}

/// Writes to `path` atomically through `f`, creating parent directories as needed.
///
/// If `f` fails (or flushing, syncing or renaming does), the temporary file is removed, the
/// target is left as it was (absent or with its old content) and the error names `path`.
pub fn write_with(path: &Path, f: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>) -> Result<()> {
    let (dir, file_name) = folder_and_name(path)?;
    fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;

    let tmp = temporary(&dir, file_name);
    let file = OpenOptions::new().write(true).create_new(true).open(&tmp).map_err(|e| Error::io(path, e))?;
    match fill_and_rename(file, &tmp, path, f) {
        Ok(()) => {
            sync_dir(&dir);
            Ok(())
        }
        Err(e) => {
            // Best effort: the temporary may already be gone (rename half-succeeded) or be
            // undeletable; the error that matters is the original one.
            let _ = fs::remove_file(&tmp);
            Err(Error::io(path, e))
        }
    }
}

/// The folder `path` is in (`.` for a bare name) and its file name; an error for a path
/// without one.
fn folder_and_name(path: &Path) -> Result<(PathBuf, &std::ffi::OsStr)> {
    let file_name = path
        .file_name()
        .ok_or_else(|| Error::io(path, io::Error::new(io::ErrorKind::InvalidInput, "not a file path")))?;
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    Ok((dir, file_name))
}

/// A fresh temporary name in `dir` for a file named `file_name`.
fn temporary(dir: &Path, file_name: &std::ffi::OsStr) -> PathBuf {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(file_name);
    tmp_name.push(format!(".tmp-{}-{n}", std::process::id()));
    dir.join(tmp_name)
}

/// Writes every `(path, bytes)` of `files` atomically, as [`write`] does one: all are written
/// under temporary names and synced, then renamed into place, then their folders synced once
/// each. On an error no temporary is left, the files not yet renamed keep their old content
/// (or stay absent), and the error names the file.
pub fn write_all(files: &[(PathBuf, Vec<u8>)]) -> Result<()> {
    // Each temporary, its target and its open file (synced through it); the first `renamed`
    // are in place.
    let mut staged: Vec<(PathBuf, &Path, File)> = Vec::with_capacity(files.len());
    let mut dirs: Vec<PathBuf> = Vec::new();
    let mut renamed = 0;
    let result = (|| -> Result<()> {
        for (path, bytes) in files {
            let (dir, file_name) = folder_and_name(path)?;
            if !dirs.contains(&dir) {
                fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
                dirs.push(dir.clone());
            }
            let tmp = temporary(&dir, file_name);
            let file = OpenOptions::new().write(true).create_new(true).open(&tmp).map_err(|e| Error::io(path, e))?;
            // Staged before it is written, so that a failed write still removes it.
            staged.push((tmp, path, file));
            if let Some((_, _, file)) = staged.last_mut() {
                file.write_all(bytes).map_err(|e| Error::io(path, e))?;
            }
        }
        for (_, path, file) in &staged {
            file.sync_all().map_err(|e| Error::io(path, e))?;
        }
        for (tmp, path, _) in &staged {
            fs::rename(tmp, path).map_err(|e| Error::io(path, e))?;
            renamed += 1;
        }
        Ok(())
    })();
    for (tmp, _, _) in &staged[renamed..] {
        let _ = fs::remove_file(tmp);
    }
    if result.is_ok() {
        for dir in &dirs {
            sync_dir(dir);
        }
    }
    result
}

/// Runs the writer, flushes and syncs the temporary, then renames it over the target.
fn fill_and_rename(
    file: File,
    tmp: &Path,
    target: &Path,
    f: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> io::Result<()> {
    let mut w = BufWriter::new(file);
    f(&mut w)?;
    let file = w.into_inner().map_err(|e| e.into_error())?;
    file.sync_all()?;
    drop(file);
    fs::rename(tmp, target)
}

/// Makes the rename durable where the platform allows (Unix); failures are ignored because the
/// data itself is already complete and synced.
fn sync_dir(dir: &Path) {
    #[cfg(unix)]
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Names in `dir` other than `keep`.
    fn others(dir: &Path, keep: &str) -> Vec<String> {
        fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n != keep)
            .collect()
    }

    #[test]
    fn writes_and_creates_parents_without_leftovers() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a/b/out.bin");
        write(&path, b"hello").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"hello");
        write(&path, b"again").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"again");
        assert!(others(&dir.path().join("a/b"), "out.bin").is_empty());
    }

    #[test]
    fn failing_closure_leaves_no_target_and_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bin");
        let err = write_with(&path, |w| {
            w.write_all(&[7u8; 100_000])?;
            Err(io::Error::other("boom"))
        })
        .unwrap_err();
        assert!(err.to_string().contains("out.bin"), "{err}");
        assert!(err.to_string().contains("boom"), "{err}");
        assert!(!path.exists());
        assert!(others(dir.path(), "").is_empty());
    }

    #[test]
    fn failing_closure_keeps_old_content() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.txt");
        write(&path, b"old").unwrap();
        let res = write_with(&path, |w| {
            w.write_all(b"new partial")?;
            Err(io::Error::other("boom"))
        });
        assert!(res.is_err());
        assert_eq!(fs::read(&path).unwrap(), b"old");
        assert!(others(dir.path(), "out.txt").is_empty());
    }

    #[test]
    fn writes_a_batch_and_replaces_old_files() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("x/a.bin"), dir.path().join("y/b.txt"));
        write(&b, b"old").unwrap();
        write_all(&[(a.clone(), b"first".to_vec()), (b.clone(), b"second".to_vec())]).unwrap();
        assert_eq!(fs::read(&a).unwrap(), b"first");
        assert_eq!(fs::read(&b).unwrap(), b"second");
        assert!(others(&dir.path().join("x"), "a.bin").is_empty());
        assert!(others(&dir.path().join("y"), "b.txt").is_empty());
    }

    #[test]
    fn a_failing_batch_renames_nothing_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let (a, blocked) = (dir.path().join("a.bin"), dir.path().join("file/b.bin"));
        write(&a, b"old").unwrap();
        // A file where the second target's folder should be: it cannot be created.
        write(&dir.path().join("file"), b"in the way").unwrap();
        let err = write_all(&[(a.clone(), b"new".to_vec()), (blocked, b"never".to_vec())]).unwrap_err();
        assert!(err.to_string().contains("file"), "{err}");
        assert_eq!(fs::read(&a).unwrap(), b"old", "nothing is renamed before every file is written");
        let mut left = others(dir.path(), "");
        left.sort();
        assert_eq!(left, ["a.bin", "file"]);
    }

    #[test]
    fn rejects_path_without_file_name() {
        assert!(write(Path::new("/"), b"x").is_err());
    }
}
