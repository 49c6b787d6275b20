//! What a run leaves behind: VTK snapshots for ParaView, probe time series as CSV, and a
//! JSON summary of the run.
//!
//! - [`vtk`]: one `.vtu` file per snapshot (every particle, every kind) and a `.pvd`
//!   collection listing them with their times, rewritten after each snapshot;
//! - [`probes`]: velocity and pressure sampled at points and along lines by
//!   Shepard-normalised SPH interpolation, appended to one CSV file per probe;
//! - [`loads`]: the force on every body at each probe sample, appended to `loads.csv`;
//! - [`summary`]: the resolved scene, timings and machine of a run, as pretty JSON.
//!
//! Every file is written through a buffered writer, and whole files (snapshots, the
//! collection, the summary) are written to a temporary name and renamed into place, so a
//! run that stops early never leaves a half-written file under the final name. I/O
//! failures are returned as [`OutputError`], naming the file and what failed; nothing
//! here panics on them.

pub mod loads;
pub mod probes;
pub mod summary;
pub mod vtk;

pub use probes::{interpolate, LineSample, ProbeSample, ProbeSet};
pub use summary::{Machine, RunStatus, RunSummary, StageTiming};
pub use vtk::{write_vtu, write_vtu_with, PvdCollection, SnapshotOptions, SnapshotWriter};

use std::ffi::OsString;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why an output file could not be written.
#[derive(Debug, Error)]
pub enum OutputError {
    /// An I/O operation on `path` failed.
    #[error("cannot {action} {}: {source}", path.display())]
    Io { path: PathBuf, action: &'static str, source: io::Error },
    /// A value could not be serialised as JSON for `path`.
    #[error("cannot serialise JSON for {}: {source}", path.display())]
    Json { path: PathBuf, source: serde_json::Error },
    /// A probe cannot be built (its CSV file would be `path`).
    #[error("probe `{name}` ({}): {message}", path.display())]
    Probe { name: String, path: PathBuf, message: String },
}

impl OutputError {
    /// The file the error is about.
    pub fn path(&self) -> &Path {
        match self {
            OutputError::Io { path, .. } | OutputError::Json { path, .. } | OutputError::Probe { path, .. } => path,
        }
    }
}

/// A closure turning an `io::Error` into an [`OutputError::Io`] about `path`.
pub(crate) fn io_error<'a>(path: &'a Path, action: &'static str) -> impl FnOnce(io::Error) -> OutputError + 'a {
    move |source| OutputError::Io { path: path.to_path_buf(), action, source }
}

/// Creates `dir` and its parents if needed.
pub(crate) fn create_dir(dir: &Path) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(io_error(dir, "create directory"))
}

/// Writes a whole file: into `<path>.tmp` through a buffered writer, then renamed onto
/// `path`, so `path` is either its old content or complete new content.
pub(crate) fn write_file_atomically(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> Result<(), OutputError> {
    let mut tmp_name: OsString = path.as_os_str().to_owned();
    tmp_name.push(".tmp");
    let tmp = PathBuf::from(tmp_name);
    let result = (|| {
        let file = File::create(&tmp).map_err(io_error(&tmp, "create"))?;
        let mut writer = BufWriter::new(file);
        write(&mut writer).and_then(|()| writer.flush()).map_err(io_error(&tmp, "write"))?;
        drop(writer);
        std::fs::rename(&tmp, path).map_err(io_error(path, "move the finished file into place as"))
    })();
    if result.is_err() {
        // Best effort: do not leave the partial temporary file behind.
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
pub(crate) mod test_dir {
    use std::path::PathBuf;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A fresh, empty directory under the system temporary directory, unique to this
    /// process and call.
    pub fn unique(label: &str) -> PathBuf {
        static COUNTER: AtomicUsize = AtomicUsize::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("exisph-output-{label}-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create test directory");
        dir
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_and_leaves_no_temporary() {
        let dir = test_dir::unique("atomic");
        let path = dir.join("a.txt");
        write_file_atomically(&path, |w| w.write_all(b"one")).unwrap();
        write_file_atomically(&path, |w| w.write_all(b"two")).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "two");
        assert!(!dir.join("a.txt.tmp").exists());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn io_failure_names_the_file() {
        let dir = test_dir::unique("missing");
        let path = dir.join("no-such-dir").join("a.txt");
        let err = write_file_atomically(&path, |w| w.write_all(b"x")).unwrap_err();
        let message = err.to_string();
        assert!(message.contains("cannot create") && message.contains("a.txt.tmp"), "{message}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
