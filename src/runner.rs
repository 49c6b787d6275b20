//! Running a scene end to end: the time loop with snapshots, probes, a run summary and
//! observers (progress displays, study recorders).
//!
//! Everything a run writes goes under one directory: `scene.toml` (the resolved scene),
//! `summary.json`, `stages.txt`, `snapshots/` (VTK, with a `.pvd` collection) and `probes/`
//! (CSV). A run that fails writes a last snapshot (whether or not the scene asked for
//! snapshots) and a summary marked `failed` naming the step, particle and field, so what it
//! wrote stays readable.

use crate::checkpoint::Checkpoint;
use crate::config::Scene;
use crate::output::loads::LoadsCsv;
use crate::output::probes::ProbeSet;
use crate::output::summary::{RunStatus, RunSummary, StageTiming};
use crate::output::vtk::{SnapshotOptions, SnapshotWriter};
use crate::output::OutputError;
use crate::particles::Kind;
use crate::simulation::{Simulation, StepInfo};
use crate::stages::Stage;
use crate::world::SimulationError;
use std::path::{Path, PathBuf};
use std::time::Instant;
use thiserror::Error;

/// Why a run could not be carried out (a failing simulation is not one: see [`RunOutcome`]).
#[derive(Debug, Error)]
pub enum RunError {
    #[error(transparent)]
    Simulation(#[from] SimulationError),
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error("cannot write {path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
}

/// Watches a run step by step (argmin-style observers).
pub trait Observer<const D: usize> {
    /// Called once before the first step.
    fn start(&mut self, _simulation: &Simulation<D>) {}
    /// Called after every step.
    fn step(&mut self, _simulation: &Simulation<D>, _info: &StepInfo) {}
    /// Called at every probe sample (t = 0 included) with the probes just sampled.
    fn sample(&mut self, _simulation: &Simulation<D>, _probes: &ProbeSet<D>) {}
}

/// An observer that does nothing.
pub struct Silent;
impl<const D: usize> Observer<D> for Silent {}

/// Options of one run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Where the run writes its files.
    pub out_dir: PathBuf,
    /// The git revision of the code, if known (the caller finds it).
    pub git_revision: Option<String>,
    /// A checkpoint to continue from (written by a run of the same scene; see
    /// [`Simulation::restore`]).
    pub restart: Option<PathBuf>,
}

/// How many of a run's newest checkpoints are kept in `checkpoints/` (older ones are removed
/// as new ones are written).
pub const CHECKPOINTS_KEPT: usize = 2;

/// The end state of a run: its summary, the simulation as it stopped, and the error that
/// stopped it if it failed.
pub struct RunOutcome<const D: usize> {
    pub summary: RunSummary,
    pub simulation: Simulation<D>,
    pub failure: Option<SimulationError>,
}

impl<const D: usize> RunOutcome<D> {
    pub fn completed(&self) -> bool {
        self.failure.is_none()
    }
}

/// The first multiple of `interval` after `time` (an output falls due once per interval even
/// when a step is longer than the interval).
fn next_output(time: f64, interval: f64) -> f64 {
    ((time / interval * (1.0 + 1e-12)).floor() + 1.0) * interval
}

fn write_text(path: &Path, text: &str) -> Result<(), RunError> {
    std::fs::write(path, text).map_err(|source| RunError::Io { path: path.to_path_buf(), source })
}

/// Runs `scene` to `time.end` (or to its first failure), writing under `options.out_dir`.
pub fn run<const D: usize>(
    scene: &Scene,
    options: &RunOptions,
    observer: &mut dyn Observer<D>,
) -> Result<RunOutcome<D>, RunError> {
    write_scene(scene, options)?;
    let start = Instant::now();
    let (simulation, earlier_wall_seconds) = match &options.restart {
        Some(path) => {
            let checkpoint = Checkpoint::read(path).map_err(SimulationError::from)?;
            (Simulation::<D>::restore(scene, &checkpoint)?, checkpoint.counters.wall_seconds)
        }
        None => (Simulation::<D>::new(scene)?, 0.0),
    };
    run_built(scene, simulation, start, earlier_wall_seconds, options, observer)
}

/// Runs `simulation`, built by the caller (e.g. [`Simulation::from_particles`]), as [`run`]
/// runs a scene: the same files in `options.out_dir` and the same observer calls
/// (`options.restart` is not read).
pub fn run_simulation<const D: usize>(
    simulation: Simulation<D>,
    options: &RunOptions,
    observer: &mut dyn Observer<D>,
) -> Result<RunOutcome<D>, RunError> {
    let scene = simulation.scene.clone();
    write_scene(&scene, options)?;
    run_built(&scene, simulation, Instant::now(), 0.0, options, observer)
}

/// What the scene's snapshots hold and how they are written (`output.snapshot_ghosts`,
/// `output.snapshot_compress`).
fn snapshot_options(scene: &Scene) -> SnapshotOptions {
    SnapshotOptions { ghosts: scene.output.snapshot_ghosts, compress: scene.output.snapshot_compress }
}

/// Creates the run directory and writes the resolved scene into it.
fn write_scene(scene: &Scene, options: &RunOptions) -> Result<(), RunError> {
    let dir = &options.out_dir;
    std::fs::create_dir_all(dir).map_err(|source| RunError::Io { path: dir.clone(), source })?;
    let resolved = toml::to_string(scene).unwrap_or_else(|e| format!("# could not serialise the scene: {e}\n"));
    write_text(&dir.join("scene.toml"), &resolved)
}

fn run_built<const D: usize>(
    scene: &Scene,
    mut simulation: Simulation<D>,
    start: Instant,
    earlier_wall_seconds: f64,
    options: &RunOptions,
    observer: &mut dyn Observer<D>,
) -> Result<RunOutcome<D>, RunError> {
    let dir = &options.out_dir;
    let checkpoint_dir = dir.join("checkpoints");
    let (mut kept_checkpoints, mut checkpoints_written): (Vec<PathBuf>, u64) = (Vec::new(), 0);
    let mut next_checkpoint = scene.output.checkpoint_interval.map(|interval| next_output(simulation.time, interval));
    let mut snapshots = match scene.output.snapshot_interval {
        Some(_) => Some(SnapshotWriter::new(&dir.join("snapshots"))?.with_options(snapshot_options(scene))),
        None => None,
    };
    let mut probes = ProbeSet::<D>::new(&scene.output.probes, &dir.join("probes"))?;
    let probe_interval = scene.output.probe_interval.unwrap_or(scene.time.end / 100.0);
    let mut loads = if scene.bodies.is_empty() { None } else { Some(LoadsCsv::create(&dir.join("loads.csv"), D)?) };
    let (mut next_snapshot, mut next_probe, mut next_loads) = (0.0, 0.0, 0.0);
    observer.start(&simulation);

    let mut failure = None;
    loop {
        let time = simulation.time;
        let due_snapshot = snapshots.is_some() && time >= next_snapshot * (1.0 - 1e-12);
        let due_probe = !probes.is_empty() && time >= next_probe * (1.0 - 1e-12);
        // Loads exist from the first step on, and are sampled at the probes' interval.
        let due_loads = loads.is_some() && !simulation.loads.is_empty() && time >= next_loads * (1.0 - 1e-12);
        if due_snapshot || due_probe || due_loads || simulation.finished() {
            let output_start = Instant::now();
            let world = &simulation.world;
            if let (Some(writer), true) = (&mut snapshots, due_snapshot || simulation.finished()) {
                writer.write(&world.particles, time)?;
                next_snapshot = next_output(time, scene.output.snapshot_interval.unwrap_or(f64::INFINITY));
            }
            if due_probe || (simulation.finished() && !probes.is_empty()) {
                probes.sample(time, &world.particles, &world.domain, &world.kernel)?;
                next_probe = next_output(time, probe_interval);
                observer.sample(&simulation, &probes);
            }
            if let (Some(csv), true) = (&mut loads, due_loads) {
                csv.append(time, &simulation.loads)?;
                next_loads = next_output(time, probe_interval);
            }
            simulation.timer.add(Stage::Output, output_start.elapsed().as_secs_f64());
        }
        if simulation.finished() {
            break;
        }
        if let (Some(due), Some(interval)) = (next_checkpoint, scene.output.checkpoint_interval) {
            if simulation.time >= due * (1.0 - 1e-12) {
                let output_start = Instant::now();
                std::fs::create_dir_all(&checkpoint_dir)
                    .map_err(|source| RunError::Io { path: checkpoint_dir.clone(), source })?;
                let path = checkpoint_dir.join(format!("step{:09}.exck", simulation.step));
                let wall = earlier_wall_seconds + start.elapsed().as_secs_f64();
                simulation.checkpoint(wall).write(&path).map_err(SimulationError::from)?;
                kept_checkpoints.push(path);
                checkpoints_written += 1;
                if kept_checkpoints.len() > CHECKPOINTS_KEPT {
                    let oldest = kept_checkpoints.remove(0);
                    std::fs::remove_file(&oldest).map_err(|source| RunError::Io { path: oldest, source })?;
                }
                next_checkpoint = Some(next_output(simulation.time, interval));
                simulation.timer.add(Stage::Output, output_start.elapsed().as_secs_f64());
            }
        }
        match simulation.advance() {
            Ok(info) => observer.step(&simulation, &info),
            Err(error) => {
                // The state the run failed in, whether or not the scene asked for snapshots.
                let writer = match &mut snapshots {
                    Some(writer) => writer,
                    None => snapshots
                        .insert(SnapshotWriter::new(&dir.join("snapshots"))?.with_options(snapshot_options(scene))),
                };
                writer.write(&simulation.world.particles, simulation.time)?;
                failure = Some(error);
                break;
            }
        }
    }

    let wall_seconds = earlier_wall_seconds + start.elapsed().as_secs_f64();
    let mut summary = RunSummary::new(scene.clone());
    summary.git_revision = options.git_revision.clone();
    summary.status = RunStatus::Completed;
    if let Some(error) = &failure {
        summary.fail(error.to_string());
    }
    summary.wall_seconds = wall_seconds;
    summary.steps = simulation.step;
    summary.simulated_time = simulation.time;
    (summary.mean_dt, summary.min_dt, summary.max_dt) = simulation.dt_stats();
    summary.particles = simulation.world.fluid_count();
    summary.ghosts = simulation.world.particles.count(Kind::Ghost) as f64;
    summary.mean_neighbours = simulation.world.mean_neighbours_within_support();
    summary.threads = rayon::current_num_threads();
    summary.set_throughput();
    summary.scheme = simulation.scheme().name().to_string();
    summary.plan = simulation.stages().iter().map(|s| s.name()).collect();
    summary.stages =
        StageTiming::from_totals(simulation.timer.report().iter().map(|t| (t.stage.name(), t.seconds, t.calls)));
    summary.neighbour_passes_per_step = simulation.passes_per_step();
    summary.wall_put_backs = simulation.world.wall_put_backs;
    summary.ppe_grounded_groups = simulation.world.ppe_grounded_groups;
    summary.restarted_from = options.restart.as_ref().map(|path| path.display().to_string());
    summary.checkpoints_written = checkpoints_written;
    summary.health_check_share =
        simulation.timer.report().iter().find(|t| t.stage == Stage::HealthCheck).map(|t| t.share).unwrap_or(0.0);
    summary.write_json(&dir.join("summary.json"))?;
    write_text(&dir.join("stages.txt"), &simulation.timer.table())?;
    Ok(RunOutcome { summary, simulation, failure })
}

#[cfg(test)]
mod tests {
    use super::next_output;

    #[test]
    fn outputs_fall_due_once_per_interval() {
        assert_eq!(next_output(0.0, 0.5), 0.5);
        assert_eq!(next_output(0.49, 0.5), 0.5);
        assert_eq!(next_output(0.5, 0.5), 1.0);
        // A step that jumps over several intervals schedules the next one after it.
        assert_eq!(next_output(2.3, 0.5), 2.5);
        // A sample taken a rounding error before the multiple counts as that multiple.
        assert_eq!(next_output(3.0 * 0.1 - 1e-16, 0.1), 0.4);
    }
}
