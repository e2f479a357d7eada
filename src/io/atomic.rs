//! Whole-or-nothing file writes and the output directory.
//!
//! Every output file of a run is written through [`write_atomic`]: the bytes go to a
//! temporary file in the same directory, which is flushed to disk (`fsync`) and then
//! renamed over the target. A reader (ParaView following a `.pvd`, a script tailing
//! `history.csv`) therefore sees either the old file or the new one, never half of one,
//! and a run that dies mid-write leaves the previous version in place.

use std::fs::{self, File};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{Error, Result};

/// Marker inside the names of temporary files (`.NAME.mpmcd-tmp.PID.N[.EXT]`).
pub const TEMP_MARKER: &str = ".mpmcd-tmp.";

/// Files at the top of an output directory that a run of mpmcd writes itself; see
/// [`prepare_output_dir`].
pub const KNOWN_OUTPUT_FILES: [&str; 2] = ["run.ron", "history.csv"];

static TEMP_COUNTER: AtomicU64 = AtomicU64::new(0);

/// A fresh temporary path in the directory of `target`, unique within this process and
/// across processes (it carries the process id). `ext`, when given, is appended as the
/// file extension so that encoders choosing the format by extension (PNG) still work.
pub fn temp_path_for(target: &Path, ext: Option<&str>) -> PathBuf {
    let dir = parent_dir(target);
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "file".to_string());
    let n = TEMP_COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut tmp = format!(".{name}{TEMP_MARKER}{}.{n}", std::process::id());
    if let Some(ext) = ext {
        tmp.push('.');
        tmp.push_str(ext);
    }
    dir.join(tmp)
}

/// The directory a file lives in (`.` for a bare file name).
fn parent_dir(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Writes `bytes` to `path` atomically: temporary file in the same directory, `fsync`,
/// rename. On any failure the temporary file is removed and `path` is untouched.
/// The parent directory must exist.
pub fn write_atomic(path: impl AsRef<Path>, bytes: &[u8]) -> Result<()> {
    let path = path.as_ref();
    let tmp = temp_path_for(path, None);
    let written = (|| -> std::io::Result<()> {
        let mut f = File::create(&tmp)?;
        if let Some(room) = full_disk::room(path, bytes.len()) {
            // A simulated full disk: what fits is written, then the write fails.
            f.write_all(&bytes[..room])?;
            if room < bytes.len() {
                return Err(std::io::Error::from_raw_os_error(full_disk::ENOSPC));
            }
        } else {
            f.write_all(bytes)?;
        }
        f.sync_all()
    })();
    if let Err(e) = written {
        let _ = fs::remove_file(&tmp);
        return Err(Error::io(path, e));
    }
    commit_temp(&tmp, path)
}

/// Test support: simulated full disks, so that what a run leaves behind on a full disk
/// can be tested without a small file system (which needs root to mount).
///
/// While a directory is registered with [`full_disk::simulate`], every [`write_atomic`]
/// into it or below it draws on its `free` bytes; a write that needs more than is left
/// writes what fits into its temporary file and then fails as a full disk does (ENOSPC,
/// raw OS error 28), and the temporary file is removed. Other directories are not
/// affected, so tests running in parallel do not disturb each other.
#[doc(hidden)]
pub mod full_disk {
    use std::path::{Path, PathBuf};
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Mutex;

    /// Linux's `ENOSPC`: what a write to a full disk returns.
    pub const ENOSPC: i32 = 28;

    static ARMED: AtomicBool = AtomicBool::new(false);
    static DIRS: Mutex<Vec<(PathBuf, u64)>> = Mutex::new(Vec::new());

    /// From now on, writes below `dir` have `free` bytes in all.
    pub fn simulate(dir: &Path, free: u64) {
        let mut d = DIRS.lock().unwrap_or_else(|e| e.into_inner());
        d.retain(|(p, _)| p != dir);
        d.push((dir.to_path_buf(), free));
        ARMED.store(true, Ordering::SeqCst);
    }

    /// Writes below `dir` are no longer limited.
    pub fn end(dir: &Path) {
        let mut d = DIRS.lock().unwrap_or_else(|e| e.into_inner());
        d.retain(|(p, _)| p != dir);
        ARMED.store(!d.is_empty(), Ordering::SeqCst);
    }

    /// How many of `len` bytes a write to `path` may put on disk (`None`: no simulated
    /// disk holds `path`, write everything).
    pub(super) fn room(path: &Path, len: usize) -> Option<usize> {
        if !ARMED.load(Ordering::Relaxed) {
            return None;
        }
        let mut d = DIRS.lock().unwrap_or_else(|e| e.into_inner());
        let (_, free) = d.iter_mut().find(|(dir, _)| path.starts_with(dir))?;
        let n = (*free).min(len as u64);
        *free -= n;
        Some(n as usize)
    }
}

/// Renames a finished temporary file over `path` and syncs the directory entry.
/// `tmp` must be on the same file system (use [`temp_path_for`]); its contents must
/// already be synced. On failure `tmp` is removed.
pub fn commit_temp(tmp: &Path, path: &Path) -> Result<()> {
    if let Err(e) = fs::rename(tmp, path) {
        let _ = fs::remove_file(tmp);
        return Err(Error::io(path, e));
    }
    sync_dir(&parent_dir(path));
    Ok(())
}

/// Flushes a file that something else (an image encoder) wrote to disk.
pub fn sync_file(path: &Path) -> Result<()> {
    File::open(path)
        .and_then(|f| f.sync_all())
        .map_err(|e| Error::io(path, e))
}

/// Best effort: makes a rename durable by syncing its directory (Unix only; a failure
/// here cannot lose the file's contents, so it is ignored).
fn sync_dir(dir: &Path) {
    #[cfg(unix)]
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
}

/// Creates `dir` and its parents if missing (no error if it exists as a directory).
pub fn ensure_dir(dir: impl AsRef<Path>) -> Result<()> {
    let dir = dir.as_ref();
    fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// Whether `dir` exists and holds at least one entry.
pub fn dir_is_nonempty(dir: impl AsRef<Path>) -> Result<bool> {
    let dir = dir.as_ref();
    match fs::read_dir(dir) {
        Ok(mut it) => Ok(it.next().is_some()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(e) => Err(Error::io(dir, e)),
    }
}

/// Prepares the output directory of a run (docs/design.md: "a non-empty directory is not
/// overwritten without `--force`").
///
/// - Missing: created (with parents).
/// - Empty: used as is.
/// - Not empty, `force == false`: [`Error::Io`] with kind `AlreadyExists`, saying to use
///   `--force`.
/// - Not empty, `force == true`: the files an earlier run of mpmcd wrote are removed so
///   that stale frames cannot mix with new ones: `run.ron`, `history.csv`, every
///   `NAME.pvd` together with the `NAME/step_*.vtu` frames next to it (and `NAME/` if
///   that leaves it empty), and leftover temporary files. Anything else (plots, the
///   user's own files) is left alone; plots are overwritten when the run rewrites them.
pub fn prepare_output_dir(dir: impl AsRef<Path>, force: bool) -> Result<()> {
    let dir = dir.as_ref();
    if dir.exists() && !dir.is_dir() {
        return Err(Error::io(
            dir,
            std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "exists and is not a directory",
            ),
        ));
    }
    if !dir_is_nonempty(dir)? {
        return ensure_dir(dir);
    }
    if !force {
        return Err(Error::io(
            dir,
            std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                "output directory is not empty (use --force to overwrite it)",
            ),
        ));
    }
    clear_known_outputs(dir)
}

/// Writes `value` as pretty RON to `path`, atomically (see [`write_atomic`]).
pub fn write_ron_atomic<T: serde::Serialize>(path: impl AsRef<Path>, value: &T) -> Result<()> {
    let path = path.as_ref();
    let text = ron::ser::to_string_pretty(value, ron::ser::PrettyConfig::default())
        .map_err(|e| Error::Format(format!("{}: {e}", path.display())))?;
    write_atomic(path, text.as_bytes())
}

/// Removes what a previous run wrote into `dir` (see [`prepare_output_dir`]).
pub fn clear_known_outputs(dir: impl AsRef<Path>) -> Result<()> {
    let dir = dir.as_ref();
    let rm = |p: &Path| -> Result<()> {
        match fs::remove_file(p) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
            Err(e) => Err(Error::io(p, e)),
        }
    };
    for name in KNOWN_OUTPUT_FILES {
        rm(&dir.join(name))?;
    }
    remove_temp_files(dir)?;
    let entries = fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let path = entry.path();
        if path.extension().and_then(|e| e.to_str()) != Some("pvd") || !path.is_file() {
            continue;
        }
        if let Some(stem) = path.file_stem() {
            let frames = dir.join(stem);
            if frames.is_dir() {
                remove_temp_files(&frames)?;
                let inner = fs::read_dir(&frames).map_err(|e| Error::io(&frames, e))?;
                for f in inner {
                    let f = f.map_err(|e| Error::io(&frames, e))?;
                    let name = f.file_name().to_string_lossy().into_owned();
                    if name.starts_with("step_") && name.ends_with(".vtu") {
                        rm(&f.path())?;
                    }
                }
                if !dir_is_nonempty(&frames)? {
                    fs::remove_dir(&frames).map_err(|e| Error::io(&frames, e))?;
                }
            }
        }
        rm(&path)?;
    }
    Ok(())
}

/// Removes temporary files left in `dir` by an interrupted write (any process).
/// Returns how many were removed.
pub fn remove_temp_files(dir: impl AsRef<Path>) -> Result<usize> {
    let dir = dir.as_ref();
    let mut n = 0;
    let entries = match fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(0),
        Err(e) => return Err(Error::io(dir, e)),
    };
    for entry in entries {
        let entry = entry.map_err(|e| Error::io(dir, e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') && name.contains(TEMP_MARKER) && entry.path().is_file() {
            fs::remove_file(entry.path()).map_err(|e| Error::io(entry.path(), e))?;
            n += 1;
        }
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn atomic_write_replaces_and_leaves_no_temp_files() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("a.txt");
        write_atomic(&p, b"first").unwrap();
        write_atomic(&p, b"second, longer").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"second, longer");
        assert_eq!(names(tmp.path()), vec!["a.txt".to_string()]);
    }

    #[test]
    fn atomic_write_into_missing_dir_is_an_io_error_naming_the_path() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("missing").join("a.txt");
        let err = write_atomic(&p, b"x").unwrap_err();
        assert!(matches!(err, Error::Io { .. }));
        assert!(err.to_string().contains("a.txt"), "{err}");
        assert!(names(tmp.path()).is_empty());
    }

    #[test]
    fn a_full_disk_fails_the_write_and_keeps_the_old_file() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("history.csv");
        write_atomic(&p, b"step,time\n1,0.1\n").unwrap();
        full_disk::simulate(tmp.path(), 10);
        let err = write_atomic(&p, b"step,time\n1,0.1\n2,0.2\n").unwrap_err();
        full_disk::end(tmp.path());
        let msg = err.to_string();
        assert!(err.is_storage_full(), "{msg}");
        assert!(
            msg.contains("history.csv: no space left on device (os error 28)"),
            "{msg}"
        );
        assert_eq!(fs::read(&p).unwrap(), b"step,time\n1,0.1\n");
        assert_eq!(names(tmp.path()), vec!["history.csv".to_string()]);
        // Other directories, and this one afterwards, are not limited.
        write_atomic(&p, b"x").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"x");
    }

    #[test]
    fn output_dir_rules() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("out").join("run");
        prepare_output_dir(&out, false).unwrap();
        assert!(out.is_dir());
        // Empty: fine again.
        prepare_output_dir(&out, false).unwrap();

        fs::write(out.join("history.csv"), "x").unwrap();
        fs::write(out.join("particles.pvd"), "x").unwrap();
        fs::create_dir(out.join("particles")).unwrap();
        fs::write(out.join("particles").join("step_000001.vtu"), "x").unwrap();
        fs::write(out.join("notes.txt"), "mine").unwrap();
        fs::write(out.join(".history.csv.mpmcd-tmp.1.2"), "x").unwrap();

        let err = prepare_output_dir(&out, false).unwrap_err();
        assert!(err.to_string().contains("--force"), "{err}");
        prepare_output_dir(&out, true).unwrap();
        assert_eq!(names(&out), vec!["notes.txt".to_string()]);
    }
}
