//! The run summary: what was run (the resolved scene, the code version), how it ended,
//! what it cost (wall time, time steps, stage timings, throughput) and where it ran, as
//! pretty-printed JSON.
//!
//! Non-finite numbers (for example `min_dt` of a run that took no step) are written as
//! JSON `null`.

use super::{write_file_atomically, OutputError};
use crate::config::Scene;
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::Path;

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunStatus {
    Completed,
    Failed,
}

impl RunStatus {
    /// The name `summary.json` gives it.
    pub fn name(self) -> &'static str {
        match self {
            RunStatus::Completed => "completed",
            RunStatus::Failed => "failed",
        }
    }
}

/// The time spent in one stage of the time step.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StageTiming {
    pub stage: String,
    /// Total wall time in the stage [s].
    pub seconds: f64,
    /// `seconds` over the total of all stages (the shares sum to 1).
    pub share: f64,
    /// How many times the stage ran.
    pub calls: u64,
}

impl StageTiming {
    /// Timings from `(stage, seconds, calls)` totals, with each share computed over the sum
    /// of all the stages' seconds (0 when that sum is 0).
    pub fn from_totals<S: Into<String>>(totals: impl IntoIterator<Item = (S, f64, u64)>) -> Vec<StageTiming> {
        let mut stages: Vec<StageTiming> = totals
            .into_iter()
            .map(|(stage, seconds, calls)| StageTiming { stage: stage.into(), seconds, share: 0.0, calls })
            .collect();
        let total: f64 = stages.iter().map(|s| s.seconds).sum();
        if total > 0.0 {
            for s in &mut stages {
                s.share = s.seconds / total;
            }
        }
        stages
    }
}

/// Where a run ran.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Machine {
    /// From `/etc/hostname`, when readable.
    pub hostname: Option<String>,
    /// `std::env::consts::OS` (`linux`, `macos`, …).
    pub os: String,
    /// `std::env::consts::ARCH` (`x86_64`, `aarch64`, …).
    pub arch: String,
    /// Logical CPUs available to the process, when known.
    pub logical_cpus: Option<usize>,
}

impl Machine {
    /// The machine this process runs on.
    pub fn detect() -> Self {
        let hostname = std::fs::read_to_string("/etc/hostname")
            .ok()
            .map(|text| text.trim().to_string())
            .filter(|name| !name.is_empty());
        Machine {
            hostname,
            os: std::env::consts::OS.to_string(),
            arch: std::env::consts::ARCH.to_string(),
            logical_cpus: std::thread::available_parallelism().ok().map(|n| n.get()),
        }
    }
}

/// Everything about one run worth keeping beside its results.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunSummary {
    /// The resolved scene (defaults filled in).
    pub scene: Scene,
    /// This crate's version.
    pub exisph_version: String,
    /// The source revision (e.g. `git rev-parse HEAD`), filled by the caller.
    pub git_revision: Option<String>,
    pub status: RunStatus,
    /// Why the run failed, when it did.
    pub failure: Option<String>,
    /// Wall-clock duration of the run [s].
    pub wall_seconds: f64,
    /// Time steps taken.
    pub steps: u64,
    /// Simulated time reached [s].
    pub simulated_time: f64,
    /// Mean, smallest and largest time step [s].
    pub mean_dt: f64,
    pub min_dt: f64,
    pub max_dt: f64,
    /// Number of fluid particles.
    pub particles: usize,
    /// Number of ghost particles (mean over the steps, or the final count).
    pub ghosts: f64,
    /// Mean number of neighbours of a fluid particle.
    pub mean_neighbours: f64,
    /// Worker threads (`rayon::current_num_threads()`).
    pub threads: usize,
    /// `particles × steps / wall_seconds`.
    pub particle_steps_per_second: f64,
    /// The scheme that stepped the run ([`crate::schemes::Scheme::name`]).
    pub scheme: String,
    /// The stages of one step in the order they ran, the time loop's around the scheme's plan
    /// ([`crate::simulation::Simulation::stages`]).
    pub plan: Vec<&'static str>,
    /// Each stage's wall time and calls over the run.
    pub stages: Vec<StageTiming>,
    /// Passes over the neighbour lists per time step.
    pub neighbour_passes_per_step: f64,
    /// Fluid particles put back inside a wall they had crossed (impermeability, summed over
    /// the steps).
    pub wall_put_backs: u64,
    /// Groups of fluid particles the semi-implicit PPE found without a known pressure (no
    /// detected surface particle among them) and grounded at zero, summed over the steps.
    pub ppe_grounded_groups: u64,
    /// The checkpoint this run continued from, with its step and time.
    pub restarted_from: Option<String>,
    /// Checkpoints this run wrote.
    pub checkpoints_written: u64,
    /// The health check's share of the step (wall time of `health_check` over all stages).
    pub health_check_share: f64,
    pub machine: Machine,
}

impl RunSummary {
    /// A summary of a completed run of `scene` with every measurement at zero (the time-step
    /// statistics NaN), this crate's version, the rayon thread count and this machine.
    pub fn new(scene: Scene) -> Self {
        RunSummary {
            scene,
            exisph_version: env!("CARGO_PKG_VERSION").to_string(),
            git_revision: None,
            status: RunStatus::Completed,
            failure: None,
            wall_seconds: 0.0,
            steps: 0,
            simulated_time: 0.0,
            mean_dt: f64::NAN,
            min_dt: f64::NAN,
            max_dt: f64::NAN,
            particles: 0,
            ghosts: 0.0,
            mean_neighbours: 0.0,
            threads: rayon::current_num_threads(),
            particle_steps_per_second: 0.0,
            scheme: String::new(),
            plan: Vec::new(),
            stages: Vec::new(),
            neighbour_passes_per_step: 0.0,
            wall_put_backs: 0,
            ppe_grounded_groups: 0,
            restarted_from: None,
            checkpoints_written: 0,
            health_check_share: 0.0,
            machine: Machine::detect(),
        }
    }

    /// Marks the run as failed because of `reason`.
    pub fn fail(&mut self, reason: impl Into<String>) {
        self.status = RunStatus::Failed;
        self.failure = Some(reason.into());
    }

    /// Sets `steps`, `mean_dt`, `min_dt` and `max_dt` from the time steps taken [s]
    /// (the statistics are NaN when there were none).
    pub fn set_time_steps(&mut self, dts: impl IntoIterator<Item = f64>) {
        let (mut count, mut sum, mut min, mut max) = (0u64, 0.0, f64::INFINITY, f64::NEG_INFINITY);
        for dt in dts {
            count += 1;
            sum += dt;
            min = min.min(dt);
            max = max.max(dt);
        }
        self.steps = count;
        if count == 0 {
            (self.mean_dt, self.min_dt, self.max_dt) = (f64::NAN, f64::NAN, f64::NAN);
        } else {
            (self.mean_dt, self.min_dt, self.max_dt) = (sum / count as f64, min, max);
        }
    }

    /// Sets `particle_steps_per_second` from `particles`, `steps` and `wall_seconds`
    /// (0 when no wall time was measured).
    pub fn set_throughput(&mut self) {
        self.particle_steps_per_second =
            if self.wall_seconds > 0.0 { self.particles as f64 * self.steps as f64 / self.wall_seconds } else { 0.0 };
    }

    /// Writes the summary as pretty-printed JSON to `path`.
    pub fn write_json(&self, path: &Path) -> Result<(), OutputError> {
        let json =
            serde_json::to_vec_pretty(self).map_err(|source| OutputError::Json { path: path.to_path_buf(), source })?;
        write_file_atomically(path, |w| {
            w.write_all(&json)?;
            writeln!(w)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::output::test_dir;

    const SCENE: &str = r#"
        name = "box"
        dimension = 2
        [domain]
        min = [0.0, 0.0]
        max = [1.0, 1.0]
        periodic = [true, true]
        [resolution]
        dx = 0.05
        [fluid]
        density = 1000.0
        blocks = [{ shape = "box", min = [0.0, 0.0], max = [1.0, 1.0] }]
    "#;

    #[test]
    fn summary_json_has_every_field() {
        let dir = test_dir::unique("summary");
        let path = dir.join("run.json");
        let mut summary = RunSummary::new(Scene::from_toml(SCENE).unwrap());
        summary.git_revision = Some("abc123".into());
        summary.wall_seconds = 2.0;
        summary.particles = 400;
        summary.set_time_steps([0.1, 0.2, 0.3]);
        summary.set_throughput();
        summary.stages = StageTiming::from_totals([("neighbours", 3.0, 3), ("pressure", 1.0, 3)]);
        summary.scheme = "explicit_isph".into();
        summary.plan = vec!["time_step", "predict"];
        summary.write_json(&path).unwrap();

        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(json["scene"]["name"], "box");
        assert_eq!(json["scheme"], "explicit_isph");
        assert_eq!(json["plan"][1], "predict");
        assert_eq!(json["scene"]["kernel"], "cubic_spline");
        assert_eq!(json["exisph_version"], env!("CARGO_PKG_VERSION"));
        assert_eq!(json["git_revision"], "abc123");
        assert_eq!(json["status"], "completed");
        assert!(json["failure"].is_null());
        assert_eq!(json["steps"], 3);
        assert!((json["mean_dt"].as_f64().unwrap() - 0.2).abs() < 1e-15);
        assert_eq!(json["min_dt"], 0.1);
        assert_eq!(json["max_dt"], 0.3);
        assert_eq!(json["particle_steps_per_second"], 600.0);
        assert_eq!(json["threads"], rayon::current_num_threads());
        assert_eq!(json["stages"][0]["stage"], "neighbours");
        assert_eq!(json["stages"][0]["share"], 0.75);
        assert_eq!(json["stages"][1]["calls"], 3);
        assert_eq!(json["machine"]["os"], std::env::consts::OS);
        assert_eq!(json["machine"]["arch"], std::env::consts::ARCH);
        for key in ["simulated_time", "ghosts", "mean_neighbours", "neighbour_passes_per_step", "wall_seconds"] {
            assert!(json[key].is_number(), "{key}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn failed_run_without_steps_writes_nulls() {
        let dir = test_dir::unique("summary-failed");
        let path = dir.join("run.json");
        let mut summary = RunSummary::new(Scene::from_toml(SCENE).unwrap());
        summary.fail("pressure diverged at step 0");
        summary.set_time_steps([]);
        summary.write_json(&path).unwrap();
        let json: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(json["status"], "failed");
        assert_eq!(json["failure"], "pressure diverged at step 0");
        assert!(json["min_dt"].is_null() && json["mean_dt"].is_null());
        assert_eq!(json["steps"], 0);
        let err = summary.write_json(&dir.join("missing").join("run.json")).unwrap_err();
        assert!(err.to_string().contains("run.json"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
