//! What a hard case is judged by: an observer that records, step by step, the quantities the
//! stability criteria bound — kinetic energy, mass, pressure range, the free-surface level,
//! wall put-backs — and the criteria themselves, each with its measured value.
//!
//! The health check ([`crate::world::World::check_health`]) already stops a run at a
//! non-finite value, a particle outside the domain or through a wall, a collapsing Δt or an
//! energy past its guard; a hard case passes when it also meets the bounds of its
//! [`Criteria`].

use crate::particles::Kind;
use crate::runner::Observer;
use crate::simulation::{Simulation, StepInfo};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Records what the criteria of a hard case need, every `every` steps (and at the first and
/// last step it sees).
#[derive(Debug, Clone, Serialize)]
pub struct StabilityRecorder {
    every: u64,
    /// Fluid mass at the start [kg] (per unit depth in 2D).
    pub initial_mass: f64,
    /// Largest relative change of the fluid mass seen.
    pub mass_drift: f64,
    /// Kinetic energy at the start and its largest value seen [J].
    pub initial_kinetic_energy: f64,
    pub max_kinetic_energy: f64,
    /// Kinetic energy at the last recorded step [J].
    pub final_kinetic_energy: f64,
    /// Smallest and largest fluid pressure seen [Pa].
    pub min_pressure: f64,
    pub max_pressure: f64,
    /// Where and when each was seen: the simulated time [s] and the particle's position [m].
    pub min_pressure_at: Site,
    pub max_pressure_at: Site,
    /// Level of the free surface (mean height of the highest 2 % of the fluid along the last
    /// axis) at the start and its largest departure from it [m].
    pub initial_level: f64,
    pub max_level_drift: f64,
    /// Largest speed seen [m/s].
    pub max_speed: f64,
    /// Smallest Shepard sum `Σ_j V_j W_ij` (self and ghosts included) of a fluid particle
    /// seen, and when and where, if the recorder computes it ([`Self::with_kernel_sum`]):
    /// about 1 inside a fluid that fills its support, lower beside a void.
    pub min_kernel_sum: Option<f64>,
    pub min_kernel_sum_at: Site,
    /// Steps recorded.
    pub samples: u64,
}

/// When and where an extreme value was seen.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Site {
    /// Simulated time [s].
    pub time: f64,
    /// The particle's position [m].
    pub position: Vec<f64>,
}

impl StabilityRecorder {
    /// A recorder that samples every `every` steps (at least 1).
    pub fn new(every: u64) -> Self {
        Self {
            every: every.max(1),
            initial_mass: f64::NAN,
            mass_drift: 0.0,
            initial_kinetic_energy: f64::NAN,
            max_kinetic_energy: 0.0,
            final_kinetic_energy: 0.0,
            min_pressure: f64::INFINITY,
            max_pressure: f64::NEG_INFINITY,
            min_pressure_at: Site::default(),
            max_pressure_at: Site::default(),
            initial_level: f64::NAN,
            max_level_drift: 0.0,
            max_speed: 0.0,
            min_kernel_sum: None,
            min_kernel_sum_at: Site::default(),
            samples: 0,
        }
    }

    /// Also records the smallest Shepard sum of a fluid particle (one more neighbour pass
    /// per recorded step; for the criterion [`Criterion::KernelSumAbove`]).
    pub fn with_kernel_sum(mut self) -> Self {
        self.min_kernel_sum = Some(f64::INFINITY);
        self
    }

    /// The smallest Shepard sum `Σ_j V_j W_ij + V_i W(0)` over the fluid particles, and the
    /// particle. The neighbour list is the step's, so a pair that came within the support
    /// during the step is missed: it would add at most `W` near the support's edge.
    fn smallest_kernel_sum<const D: usize>(simulation: &Simulation<D>) -> Option<(f64, usize)> {
        let world = &simulation.world;
        let particles = &world.particles;
        let sph = world.sph();
        let self_weight = world.kernel.value(0.0);
        let rows = world.neighbours.len().min(particles.range(Kind::Fluid).end);
        (0..rows)
            .into_par_iter()
            .map(|i| (sph.sum(i, 0.0, |j, _, w, _| w * particles.volume[j]) + self_weight * particles.volume[i], i))
            .min_by(|a, b| a.0.total_cmp(&b.0))
    }

    /// Mean height of the highest 2 % of the fluid (at least one particle) [m].
    fn level<const D: usize>(simulation: &Simulation<D>) -> f64 {
        let p = &simulation.world.particles;
        let mut heights: Vec<f64> = p.position[p.range(Kind::Fluid)].iter().map(|x| x[D - 1]).collect();
        let top = (heights.len() / 50).max(1).min(heights.len());
        if top == 0 {
            return f64::NAN;
        }
        let split = heights.len() - top;
        let last = heights.len() - 1;
        heights.select_nth_unstable_by(split.min(last), f64::total_cmp);
        heights[split..].iter().sum::<f64>() / top as f64
    }

    fn record<const D: usize>(&mut self, simulation: &Simulation<D>) {
        let p = &simulation.world.particles;
        let fluid = p.range(Kind::Fluid);
        let mass: f64 = p.mass[fluid.clone()].iter().sum();
        let energy: f64 = fluid.clone().map(|i| 0.5 * p.mass[i] * p.velocity[i].norm_squared()).sum();
        let level = Self::level(simulation);
        if self.samples == 0 {
            self.initial_mass = mass;
            self.initial_kinetic_energy = energy;
            self.initial_level = level;
        }
        self.mass_drift = self.mass_drift.max(((mass - self.initial_mass) / self.initial_mass).abs());
        self.max_kinetic_energy = self.max_kinetic_energy.max(energy);
        self.final_kinetic_energy = energy;
        let site = |i: usize| Site { time: simulation.time, position: p.position[i].iter().copied().collect() };
        for i in fluid.clone() {
            let pressure = p.pressure[i];
            if pressure < self.min_pressure {
                self.min_pressure = pressure;
                self.min_pressure_at = site(i);
            }
            if pressure > self.max_pressure {
                self.max_pressure = pressure;
                self.max_pressure_at = site(i);
            }
        }
        self.max_level_drift = self.max_level_drift.max((level - self.initial_level).abs());
        let speed = p.velocity[fluid].iter().map(|u| u.norm()).fold(0.0, f64::max);
        self.max_speed = self.max_speed.max(speed);
        if let Some(smallest) = self.min_kernel_sum {
            if let Some((sum, i)) = Self::smallest_kernel_sum(simulation) {
                if sum < smallest {
                    self.min_kernel_sum = Some(sum);
                    self.min_kernel_sum_at = site(i);
                }
            }
        }
        self.samples += 1;
    }

    /// Records the end state (call once after the run, the observer sees only steps).
    pub fn finish<const D: usize>(&mut self, simulation: &Simulation<D>) {
        self.record(simulation);
    }
}

impl<const D: usize> Observer<D> for StabilityRecorder {
    fn start(&mut self, simulation: &Simulation<D>) {
        self.record(simulation);
    }
    fn step(&mut self, simulation: &Simulation<D>, info: &StepInfo) {
        if info.step % self.every == 0 {
            self.record(simulation);
        }
    }
}

/// A bound a hard case must meet.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Criterion {
    /// The run reached its end time without a guard stopping it.
    Completed,
    /// The largest RMS speed `√(2 E_k / M)` seen is at most this [m/s] (a bound on the kinetic
    /// energy that does not depend on the resolution).
    RmsSpeedBelow { metres_per_second: f64 },
    /// The kinetic energy at the end is at most this fraction of the largest seen (the flow
    /// calms down rather than heats up).
    FinalKineticEnergyBelow { fraction_of_peak: f64 },
    /// The relative mass change is at most this.
    MassConserved { tolerance: f64 },
    /// Every fluid pressure seen lies in `[min, max]` [Pa].
    PressureWithin { min: f64, max: f64 },
    /// The free-surface level moves by at most this [m].
    LevelDriftBelow { metres: f64 },
    /// No fluid particle had to be put back inside a wall more than this many times.
    PutBacksAtMost { count: u64 },
    /// Every fluid particle's Shepard sum `Σ_j V_j W_ij` stays at least this: no void opens
    /// inside a flow that fills its box (a particle at the edge of a void misses the part of
    /// its support the void takes; the top layer of a free surface on a lattice has 0.76 with
    /// the cubic spline, so this is for internal flows only).
    KernelSumAbove { min: f64 },
}

/// One criterion judged: its bound, the measured value and whether it passed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    pub criterion: Criterion,
    /// What was measured (the quantity the criterion bounds).
    pub measured: f64,
    /// The bound, in the units of `measured`.
    pub bound: String,
    pub passed: bool,
}

impl Criterion {
    /// Judges the criterion on a recorded run; `completed` says whether it reached its end
    /// and `put_backs` is the run's wall put-back count.
    pub fn judge(self, recorder: &StabilityRecorder, completed: bool, put_backs: u64) -> Verdict {
        let (measured, bound, passed) = match self {
            Criterion::Completed => (f64::from(u8::from(completed)), "1 (completed)".to_string(), completed),
            Criterion::RmsSpeedBelow { metres_per_second } => {
                let rms = (2.0 * recorder.max_kinetic_energy / recorder.initial_mass).sqrt();
                (rms, format!("≤ {metres_per_second} m/s"), rms <= metres_per_second)
            }
            Criterion::FinalKineticEnergyBelow { fraction_of_peak } => {
                let ratio = recorder.final_kinetic_energy / recorder.max_kinetic_energy.max(f64::MIN_POSITIVE);
                (ratio, format!("≤ {fraction_of_peak} of the peak"), ratio <= fraction_of_peak)
            }
            Criterion::MassConserved { tolerance } => {
                (recorder.mass_drift, format!("≤ {tolerance:e}"), recorder.mass_drift <= tolerance)
            }
            Criterion::PressureWithin { min, max } => {
                let worst = if recorder.max_pressure - max > min - recorder.min_pressure {
                    recorder.max_pressure
                } else {
                    recorder.min_pressure
                };
                (
                    worst,
                    format!("in [{min:.4e}, {max:.4e}] Pa"),
                    recorder.min_pressure >= min && recorder.max_pressure <= max,
                )
            }
            Criterion::LevelDriftBelow { metres } => {
                (recorder.max_level_drift, format!("≤ {metres} m"), recorder.max_level_drift <= metres)
            }
            Criterion::PutBacksAtMost { count } => (put_backs as f64, format!("≤ {count}"), put_backs <= count),
            Criterion::KernelSumAbove { min } => {
                let smallest = recorder.min_kernel_sum.unwrap_or(f64::NAN);
                (smallest, format!("≥ {min}"), smallest >= min)
            }
        };
        Verdict { criterion: self, measured, bound, passed: passed && measured.is_finite() }
    }

    /// A short name for tables.
    pub fn name(self) -> &'static str {
        match self {
            Criterion::Completed => "completed",
            Criterion::RmsSpeedBelow { .. } => "peak RMS speed [m/s]",
            Criterion::FinalKineticEnergyBelow { .. } => "final / peak kinetic energy",
            Criterion::MassConserved { .. } => "relative mass drift",
            Criterion::PressureWithin { .. } => "extreme pressure [Pa]",
            Criterion::LevelDriftBelow { .. } => "surface level drift [m]",
            Criterion::PutBacksAtMost { .. } => "wall put-backs",
            Criterion::KernelSumAbove { .. } => "smallest kernel sum",
        }
    }
}

/// A resolution and length of run for a hard case.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseSize {
    /// Particle spacing [m] (the scene's when absent).
    #[serde(default)]
    pub dx: Option<f64>,
    /// End time [s] (the scene's when absent).
    #[serde(default)]
    pub end: Option<f64>,
}

/// One hard case of the stability suite: a scene, its sizes and what it must meet.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HardCase {
    /// A short file-name-safe name.
    pub name: String,
    /// What makes the case hard.
    pub about: String,
    /// The scene file, relative to the manifest.
    pub scene: String,
    /// The kernel instead of the scene's (the same case with another kernel).
    #[serde(default)]
    pub kernel: Option<crate::kernel::KernelKind>,
    /// The size the tests run (small and fast).
    pub small: CaseSize,
    /// The size the `hard-cases` study runs.
    pub full: CaseSize,
    /// The bounds the run must meet.
    #[serde(default)]
    pub criteria: Vec<Criterion>,
    /// For a scene that must be refused: a phrase the setup error must contain.
    #[serde(default)]
    pub refused_with: Option<String>,
    /// A criterion this case is known to miss at its small size, and why. The test then
    /// asserts that it still misses it (so a fix shows, and the marker is removed), and the
    /// study reports the miss; it never turns a miss into a pass.
    #[serde(default)]
    pub known_failure: Option<String>,
}

/// The list of hard cases (`studies/scenes/hard/cases.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HardCases {
    pub case: Vec<HardCase>,
}

impl HardCase {
    /// A recorder of every step that records what this case's criteria need (the kernel sum
    /// only when a criterion bounds it).
    pub fn recorder(&self) -> StabilityRecorder {
        let recorder = StabilityRecorder::new(1);
        if self.criteria.iter().any(|c| matches!(c, Criterion::KernelSumAbove { .. })) {
            recorder.with_kernel_sum()
        } else {
            recorder
        }
    }

    /// `scene` resized to `size`, with the case's kernel if it names one.
    pub fn sized(&self, mut scene: crate::config::Scene, size: CaseSize) -> crate::config::Scene {
        if let Some(kernel) = self.kernel {
            scene.kernel = kernel;
        }
        if let Some(dx) = size.dx {
            scene.resolution.dx = dx;
        }
        if let Some(end) = size.end {
            scene.time.end = end;
        }
        scene
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn recorder() -> StabilityRecorder {
        let mut r = StabilityRecorder::new(1);
        r.initial_mass = 2.0;
        r.max_kinetic_energy = 4.0;
        r.final_kinetic_energy = 1.0;
        r.min_pressure = -3.0;
        r.max_pressure = 10.0;
        r.max_level_drift = 0.01;
        r.samples = 5;
        r
    }

    #[test]
    fn each_criterion_passes_and_fails_where_its_bound_says() {
        let r = recorder();
        let judge = |c: Criterion| c.judge(&r, true, 3);
        // RMS speed √(2 · 4 / 2) = 2 m/s.
        assert!(judge(Criterion::RmsSpeedBelow { metres_per_second: 2.0001 }).passed);
        assert!(!judge(Criterion::RmsSpeedBelow { metres_per_second: 1.9999 }).passed);
        assert_eq!(judge(Criterion::FinalKineticEnergyBelow { fraction_of_peak: 0.25 }).measured, 0.25);
        assert!(judge(Criterion::PressureWithin { min: -3.0, max: 10.0 }).passed);
        let low = judge(Criterion::PressureWithin { min: -2.0, max: 10.0 });
        assert!(!low.passed && low.measured == -3.0);
        assert!(!judge(Criterion::LevelDriftBelow { metres: 0.005 }).passed);
        assert!(judge(Criterion::PutBacksAtMost { count: 3 }).passed);
        assert!(!judge(Criterion::PutBacksAtMost { count: 2 }).passed);
        assert!(!Criterion::Completed.judge(&r, false, 0).passed);
    }

    #[test]
    fn the_manifest_of_hard_cases_parses_strictly() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/scenes/hard/cases.toml");
        let cases: HardCases = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        assert!(cases.case.len() >= 8);
        let error = toml::from_str::<HardCases>("[[case]]\nname = \"a\"\nabout = \"\"\nscene = \"x\"\nsmall = {}\nfull = {}\ncriteria = [{ kind = \"rms_speed_below\", metres = 1.0 }]\n").unwrap_err();
        assert!(error.to_string().contains("metres"), "{error}");
    }
}
