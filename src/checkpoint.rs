//! Restart checkpoints: the state a run needs to continue as if it had not been interrupted.
//!
//! A checkpoint holds the fluid particles (positions, velocities, masses, densities, volumes,
//! pressures, flags and ids, in storage order), the positions the neighbour list was last built at,
//! the clock and the run's counters, and the resolved scene it was written for. Ghosts and the
//! neighbour list are not stored: they are rebuilt from the stored positions, exactly as the
//! interrupted run built them, so that a restarted run repeats the uninterrupted one bit for
//! bit on one thread (with several, rayon's reductions make rounding-level differences).
//!
//! File layout (little-endian): the magic `EXISPHCK` (8 bytes), the format version (`u32`),
//! the body length in bytes (`u64`), the CRC-32 of the body (`u32`), then the body encoded
//! with postcard (a compact serde format; a well-kept crate, so no hand-written encoder).
//! A file that is not a checkpoint, from another format version, truncated or corrupted is an
//! error that says which.

use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The first eight bytes of every checkpoint file.
pub const MAGIC: &[u8; 8] = b"EXISPHCK";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 3;
/// Magic, version, body length and checksum.
const HEADER_LEN: usize = 8 + 4 + 8 + 4;

/// Why a checkpoint could not be written, read or used.
#[derive(Debug, Error)]
pub enum CheckpointError {
    #[error("checkpoint {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path} is not an exisph checkpoint (it does not start with `EXISPHCK`)")]
    NotACheckpoint { path: PathBuf },
    #[error("checkpoint {path} has format version {found}; this build of exisph reads version {expected}")]
    Version { path: PathBuf, found: u32, expected: u32 },
    #[error("checkpoint {path} is truncated: {found} bytes where its header promises {expected}")]
    Truncated { path: PathBuf, found: u64, expected: u64 },
    #[error("checkpoint {path} is corrupted: its checksum does not match its contents")]
    Corrupt { path: PathBuf },
    #[error("checkpoint {path} cannot be decoded: {message}")]
    Decode { path: PathBuf, message: String },
    #[error("checkpoint cannot be restored: {message}")]
    Mismatch { message: String },
}

/// The fluid particles of a run, in storage order; vectors are flattened, `D` values each.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FluidState {
    /// Positions [m].
    pub position: Vec<f64>,
    /// Velocities [m/s].
    pub velocity: Vec<f64>,
    /// Masses [kg].
    pub mass: Vec<f64>,
    /// Densities [kg/m³].
    pub density: Vec<f64>,
    /// Volumes [m³].
    pub volume: Vec<f64>,
    /// Pressures [Pa].
    pub pressure: Vec<f64>,
    /// Flag bits.
    pub flags: Vec<u8>,
    /// Stable ids ([`crate::particles::Particles::id`]).
    pub id: Vec<u32>,
}

/// The run's clock and counters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    pub step: u64,
    /// Simulated time [s].
    pub time: f64,
    /// Sum, smallest and largest Δt so far [s].
    pub dt_sum: f64,
    pub dt_min: f64,
    pub dt_max: f64,
    /// Δt of the first step [s] (the time-step guard's reference).
    pub first_dt: Option<f64>,
    /// Neighbour-list passes, list rebuilds and wall put-backs so far.
    pub passes: u64,
    pub rebuilds: u64,
    pub wall_put_backs: u64,
    /// Groups the semi-implicit PPE grounded so far.
    pub ppe_grounded_groups: u64,
    /// Wall time of the run up to the checkpoint [s] and each stage's seconds and calls (in
    /// the order of `Stage::ALL`).
    pub wall_seconds: f64,
    pub stage_seconds: Vec<f64>,
    pub stage_calls: Vec<u64>,
}

/// Everything a run needs to continue.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The exisph version that wrote it.
    pub exisph_version: String,
    /// 2 or 3.
    pub dimension: usize,
    /// The resolved scene the run was started from (TOML).
    pub scene: String,
    pub counters: Counters,
    pub fluid: FluidState,
    /// Fluid positions when the neighbour list was last built (flattened) [m].
    pub position_at_build: Vec<f64>,
}

impl Checkpoint {
    /// Writes the checkpoint to `path` (through a temporary file renamed into place, so an
    /// interruption while writing never leaves a half-written checkpoint under `path`).
    pub fn write(&self, path: &Path) -> Result<(), CheckpointError> {
        let io = |source| CheckpointError::Io { path: path.to_path_buf(), source };
        let bytes = self.encode(path)?;
        let partial = path.with_extension("partial");
        let mut file = std::fs::File::create(&partial).map_err(io)?;
        file.write_all(&bytes).map_err(io)?;
        file.sync_all().map_err(io)?;
        std::fs::rename(&partial, path).map_err(io)
    }

    /// The bytes of the checkpoint file (`path` names it in errors).
    pub fn encode(&self, path: &Path) -> Result<Vec<u8>, CheckpointError> {
        let body = postcard::to_stdvec(self)
            .map_err(|e| CheckpointError::Decode { path: path.to_path_buf(), message: e.to_string() })?;
        let mut bytes = Vec::with_capacity(HEADER_LEN + body.len());
        bytes.extend_from_slice(MAGIC);
        bytes.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        bytes.extend_from_slice(&(body.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
        bytes.extend_from_slice(&body);
        Ok(bytes)
    }

    /// Reads a checkpoint written by [`Checkpoint::write`].
    pub fn read(path: &Path) -> Result<Self, CheckpointError> {
        let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io { path: path.to_path_buf(), source })?;
        Self::decode(&bytes, path)
    }

    /// Decodes the bytes of a checkpoint file (`path` names it in errors).
    pub fn decode(bytes: &[u8], path: &Path) -> Result<Self, CheckpointError> {
        let path = path.to_path_buf();
        if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
            return Err(CheckpointError::NotACheckpoint { path });
        }
        if bytes.len() < HEADER_LEN {
            return Err(CheckpointError::Truncated { path, found: bytes.len() as u64, expected: HEADER_LEN as u64 });
        }
        let field = |range: std::ops::Range<usize>| &bytes[range];
        let version = u32::from_le_bytes(field(8..12).try_into().expect("4 bytes"));
        if version != FORMAT_VERSION {
            return Err(CheckpointError::Version { path, found: version, expected: FORMAT_VERSION });
        }
        let length = u64::from_le_bytes(field(12..20).try_into().expect("8 bytes"));
        let checksum = u32::from_le_bytes(field(20..24).try_into().expect("4 bytes"));
        let body = &bytes[HEADER_LEN..];
        if body.len() as u64 != length {
            return Err(CheckpointError::Truncated {
                path,
                found: bytes.len() as u64,
                expected: HEADER_LEN as u64 + length,
            });
        }
        if crc32fast::hash(body) != checksum {
            return Err(CheckpointError::Corrupt { path });
        }
        postcard::from_bytes(body).map_err(|e| CheckpointError::Decode { path, message: e.to_string() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Checkpoint {
        Checkpoint {
            exisph_version: "0.1.0".into(),
            dimension: 2,
            scene: "dimension = 2\n".into(),
            counters: Counters {
                step: 7,
                time: 0.25,
                dt_sum: 0.25,
                dt_min: 0.03,
                dt_max: 0.04,
                first_dt: Some(0.04),
                passes: 70,
                rebuilds: 2,
                wall_put_backs: 1,
                ppe_grounded_groups: 3,
                wall_seconds: 1.5,
                stage_seconds: vec![0.1, 0.2],
                stage_calls: vec![7, 7],
            },
            fluid: FluidState {
                position: vec![0.1, 0.2, 0.3, 0.4],
                velocity: vec![1.0, -1.0, 0.5, 0.0],
                mass: vec![0.01, 0.01],
                density: vec![1000.0, 999.5],
                volume: vec![1e-5, 1e-5],
                pressure: vec![12.0, -3.0],
                flags: vec![0, 1],
                id: vec![1, 0],
            },
            position_at_build: vec![0.1, 0.2, 0.3, 0.4],
        }
    }

    fn encoded(checkpoint: &Checkpoint) -> Vec<u8> {
        checkpoint.encode(Path::new("a")).unwrap()
    }

    #[test]
    fn a_checkpoint_reads_back_as_written() {
        let checkpoint = sample();
        let bytes = encoded(&checkpoint);
        assert_eq!(Checkpoint::decode(&bytes, Path::new("a")).unwrap(), checkpoint);
    }

    #[test]
    fn every_truncation_is_an_error_not_a_panic() {
        let bytes = encoded(&sample());
        for length in 0..bytes.len() {
            let error = Checkpoint::decode(&bytes[..length], Path::new("a")).unwrap_err();
            let expected = if length < MAGIC.len() { "not an exisph checkpoint" } else { "truncated" };
            assert!(error.to_string().contains(expected), "length {length}: {error}");
        }
    }

    #[test]
    fn foreign_versioned_and_corrupted_files_are_told_apart() {
        let bytes = encoded(&sample());
        let error = |b: &[u8]| Checkpoint::decode(b, Path::new("f")).unwrap_err().to_string();
        assert!(error(b"dimension = 2\n[domain]\nmin = [0, 0]\nmax = [1, 1]\n").contains("not an exisph checkpoint"));
        let mut versioned = bytes.clone();
        versioned[8] = 9;
        assert!(error(&versioned).contains("format version 9"));
        let mut corrupted = bytes.clone();
        let last = corrupted.len() - 1;
        corrupted[last] ^= 0x55;
        assert!(error(&corrupted).contains("corrupted"));
    }
}
