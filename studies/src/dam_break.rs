//! `study dam-break`: the 2D dam break against a wall (paper section 8.1, Figure 6–9) against
//! Buchner's (2002) wall pressures, and the collapse of an n² = 2 column against Martin & Moyce's
//! (1952) surge front; explicit ISPH with each free-surface detector, semi-implicit ISPH and
//! δ-SPH for comparison.
//!
//! Pressure sensors: point probes on the downstream wall at the sensor centres, each an SPH
//! average over the kernel support around the point, fluid and ghosts (`Σ_j p_j W_ij V_j`, the
//! Shepard weight not divided out so that a sensor only partly wetted reads less). The first
//! impact is the largest value for `t √(g/H)` in [2, 4] of the signal averaged over a centred
//! window of 0.1 in `t √(g/H)` (≈ 25 ms, to compare with the digitised record, which is smooth on
//! that scale); the raw maximum is reported beside it. The RMS error is over the experimental
//! record (TrixiParticles' digitisation, the one with both sensors) of the averaged signal.
//!
//! p1 is also compared, as the RMS of the difference of the averaged signals, with numerical
//! cross-checks (`studies/reference/`): the code-to-code reference, TrixiParticles' δ-SPH run of
//! Marrone et al.'s (2011) set-up at H/Δx = 400 at the same sensor (`p1_rms_vs_dsph`), and
//! Marrone et al.'s published δ-SPH curve at H/Δx = 40 (`p1_rms_vs_marrone`); De Courcy et
//! al.'s (2024) SPH at the same place is plotted beside them. At 0.16 m TrixiParticles, De
//! Courcy and exisph agree (first impacts 0.21–0.26 at 3.3) and Marrone's figure (0.67 at 2.9)
//! is reproduced by none of them: `docs/dam-break-2d.md` records the comparison.
//!
//! The δ-SPH case is Marrone et al.'s scheme with their walls, fixed ghosts
//! (`walls.ghosts = "fixed"`); the ISPH cases keep the scene's mirror ghosts (the paper's,
//! section 6.1). Every run directory holds `sensors.csv` (`t_nd,p1,p2`: `t √(g/H)` and
//! `p/(ρ g H)`, unsmoothed) beside its `scene.toml`. The quick version runs explicit ISPH with
//! Marrone's detector and δ-SPH at Δx = 0.01 to `t √(g/H)` = 4.
//!
//! Semi-implicit ISPH needs `--shifting` to pass the impact (with mirror walls, at Δx = 0.01 it
//! is stopped by the speed guard at the floor–wall corner as the surge arrives, t = 0.686 s);
//! `docs/dam-break-2d.md` records those runs.
//!
//! Surge front: Buchner's column is twice as wide as high (n² = 0.5), for which Martin & Moyce
//! give no series, so the front is measured on a separate column a = 0.3 m wide and 0.6 m high
//! (n² = 2) in the same tank, against their a = 2.25 in series (PySPH's transcription), up to
//! `T = t √(2g/a) = 6.5`, before the front reaches the far wall, and against Koshizuka & Oka's
//! (1996) MPS simulation of the same collapse as a numerical cross-check. The front is the largest x of a fluid
//! particle; `surge_front_<case>.csv` holds the SPH front at every reference time with its error,
//! as it is and with the simulated time shifted by the gate-opening correction of Lethe's
//! dam-break example (+0.175 in `T`, [`GATE_SHIFT_LETHE`]); the table also gives the shift that
//! fits the run best.

use crate::common::{interpolate_linear, read_reference, read_reference_text, run_scene, scene, SceneSets};
use crate::CommonArgs;

use anyhow::{bail, Context, Result};
use exisph::config::{
    ExplicitIsphConfig, FreeSurface, FreeSurfaceDetector, Scene, SchemeSpec, SemiImplicitIsphConfig, WallGhosts,
    WcsphConfig,
};
use exisph::output::probes::ProbeSet;
use exisph::particles::Kind;
use exisph::runner::Observer;
use exisph::simulation::Simulation;
use exisph::stages::Stage;
use exisph_analysis::plot::{line_plot, LinePlotOptions, XySeries};
use exisph_analysis::signal::{first_impact, moving_average, peak_in, FirstImpact};
use exisph_analysis::table::{Cell, Table};
use rayon::prelude::*;
use std::path::Path;

pub(crate) const GRAVITY: f64 = 9.81;
/// Column height H [m].
pub(crate) const HEIGHT: f64 = 0.6;
/// Averaging window of the pressure signals, in `t √(g/H)`.
pub(crate) const WINDOW: f64 = 0.1;
/// Where the first impact is looked for, in `t √(g/H)`.
pub(crate) const IMPACT_WINDOW: (f64, f64) = (2.0, 4.0);
/// The pressure that marks the surge's arrival at a sensor, in `ρ g H`.
pub(crate) const ARRIVAL_PRESSURE: f64 = 0.1;
/// How long after the arrival the first-impact peak is looked for, in `t √(g/H)`: Buchner's P1
/// arrives at 2.49 and peaks at 2.74–2.79 in the three digitisations, then settles on a
/// plateau near 0.54 that an SPH record can exceed later in [`IMPACT_WINDOW`] (the run-up
/// falling back), which is not the impact.
pub(crate) const IMPACT_DURATION: f64 = 0.5;

/// The first impact of a pressure record in `(t √(g/H), p/(ρ g H))`: its arrival and peak
/// ([`exisph_analysis::signal::first_impact`] with [`ARRIVAL_PRESSURE`] and [`IMPACT_DURATION`]
/// within [`IMPACT_WINDOW`]).
pub(crate) fn impact_of(time: &[f64], pressure: &[f64]) -> Option<FirstImpact> {
    first_impact(time, pressure, IMPACT_WINDOW, ARRIVAL_PRESSURE, IMPACT_DURATION)
}
/// The particle spacing of the quick version [m]: the paper's coarser one (H/60), at which the
/// quick version runs explicit ISPH with Marrone's detector (or the `--detector`s given) and
/// δ-SPH to `t √(g/H)` = 4.
const QUICK_DX: f64 = 0.01;
/// Width of the n² = 2 column of the surge-front runs [m].
const FRONT_COLUMN: f64 = 0.3;
/// The end of the surge-front runs, in `T = t √(2g/a)`: before the SPH front (ahead of Martin &
/// Moyce's by ~5 %) reaches the far wall (3.22 m, Z = 10.7); at Δx = 0.005 a run to T = 7 blew
/// up there at T = 6.81.
const FRONT_END: f64 = 6.5;
/// The gate-opening correction of the surge front in `T = t √(2g/a)`, added to the simulated
/// time: Lethe's dam-break example (chaos-polymtl/lethe, `examples/multiphysics/dam-break/
/// dam-break-2d.py`, `time_correction = 0.175`, commit 129b71aa). It is a convention of that
/// example, unsourced there; no published paper stating a value was found, so the study also
/// reports the shift that fits its own run best.
const GATE_SHIFT_LETHE: f64 = 0.175;
/// The range and step of the best-fitting shift searched, in `T`.
const SHIFT_SEARCH: (f64, f64, f64) = (-0.5, 0.5, 0.005);

/// Options of `study dam-break`.
#[derive(clap::Args, Debug, Clone)]
pub struct DamBreakArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Particle spacings of the full study [m] (the paper's: 0.01 and 0.005; the targets are
    /// judged at 0.005).
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.01, 0.005])]
    pub dx: Vec<f64>,
    /// Leave out the semi-implicit ISPH and δ-SPH runs.
    #[arg(long)]
    pub explicit_only: bool,
    /// Only these free-surface treatments (default all).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub detector: Vec<Detector>,
    /// Only these parts of the study (default all).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub part: Vec<Part>,
    /// Also run each ISPH case of the pressure part with Lind et al.'s particle shifting of
    /// this coefficient `A` (tangential at the detected surface; not in the paper).
    #[arg(long)]
    pub shifting: Option<f64>,
    /// End the pressure runs at this nondimensional time `t √(g/H)` (H = 0.6 m: 1 is 0.247 s)
    /// instead of the scene's 8 (4 covers the first impact; the quick version's). The other
    /// parts keep their ends; `--set time.end=T` [s] would change every run's.
    #[arg(long, value_name = "T_SQRT_G_OVER_H")]
    pub end_tsqrtgh: Option<f64>,
    /// Jacobi sweeps of the PPE per step of the explicit cases (each value a run; 1 is the
    /// paper's scheme).
    #[arg(long, value_delimiter = ',', default_values_t = vec![1])]
    pub jacobi_sweeps: Vec<usize>,
    /// The convective CFL of eq 24 of the explicit cases instead of the scene's 0.1 (each value
    /// a run). δ-SPH's acoustic step, which the paper gives every scheme, is
    /// `0.2 h / (c0 + u_max)` with `c0 = 10 √(g L)` = 56 m/s: about CFL 0.02 of eq 24.
    #[arg(long, value_delimiter = ',')]
    pub cfl: Vec<f64>,
    /// The relaxation factor γ of the density-invariance term in the explicit scheme's PPE
    /// source (`scheme.density_relaxation`, not in the paper), each value a run of the explicit
    /// pressure and tank cases; default none (the paper's ISPH_DF).
    #[arg(long, value_delimiter = ',')]
    pub density_relaxation: Vec<f64>,
    /// Marrone's compression veto (`compressed_above`: the Shepard sum from which a candidate
    /// is interior) instead of 1; `inf` switches it off.
    #[arg(long, default_value_t = 1.0)]
    pub marrone_veto: f64,
    #[command(flatten)]
    pub sets: SceneSets,
}

/// The parts of `study dam-break`.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Part {
    /// The dam break against a wall: pressure at the sensors.
    Pressure,
    /// The n² = 2 column's surge front.
    Front,
    /// The free-surface tank at rest.
    Tank,
}

/// A free-surface treatment chosen on the command line.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
#[value(rename_all = "snake_case")]
pub enum Detector {
    /// Marrone et al. (2010): the renormalisation moment's eigenvalue, then a geometric scan.
    Marrone,
    /// The kernel sum below a fraction of the full lattice's.
    Density,
    /// Lee et al. (2008): the divergence of the position.
    PositionDivergence,
    /// No detection: the intrinsic condition of the PPE's denominator.
    Intrinsic,
}

/// The detectors `chosen` selects (all when empty).
pub(crate) fn selected(chosen: &[Detector], veto: f64) -> Vec<FreeSurfaceDetector> {
    detectors(veto).into_iter().filter(|d| chosen.is_empty() || chosen.contains(&detector_choice(*d))).collect()
}

/// The command-line choice of `detector`.
fn detector_choice(detector: FreeSurfaceDetector) -> Detector {
    match detector {
        FreeSurfaceDetector::Density { .. } => Detector::Density,
        FreeSurfaceDetector::PositionDivergence { .. } => Detector::PositionDivergence,
        FreeSurfaceDetector::Marrone { .. } => Detector::Marrone,
        FreeSurfaceDetector::Intrinsic => Detector::Intrinsic,
    }
}

/// One run of the study.
#[derive(Debug, Clone)]
struct Case {
    dx: f64,
    scheme: SchemeCase,
    /// Lind's shifting coefficient `A`, if the case shifts.
    shifting: Option<f64>,
    /// Jacobi sweeps per step (explicit ISPH; 1 for the other schemes).
    jacobi_sweeps: usize,
    /// The convective CFL instead of the scene's.
    cfl: Option<f64>,
    /// γ of the explicit scheme's density-invariance term, if any.
    density_relaxation: Option<f64>,
}

#[derive(Debug, Clone, Copy)]
enum SchemeCase {
    Explicit(FreeSurfaceDetector),
    SemiImplicit(FreeSurfaceDetector),
    DeltaSph,
}

impl SchemeCase {
    fn scheme_name(self) -> &'static str {
        match self {
            SchemeCase::Explicit(_) => "explicit_isph",
            SchemeCase::SemiImplicit(_) => "semi_implicit_isph",
            SchemeCase::DeltaSph => "delta_sph",
        }
    }

    fn detector_name(self) -> String {
        match self {
            SchemeCase::Explicit(d) | SchemeCase::SemiImplicit(d) => detector_name(d),
            SchemeCase::DeltaSph => "-".into(),
        }
    }
}

/// The detector's kind, as `--detector` names it.
fn detector_kind(detector: FreeSurfaceDetector) -> &'static str {
    match detector {
        FreeSurfaceDetector::Density { .. } => "density",
        FreeSurfaceDetector::PositionDivergence { .. } => "position_divergence",
        FreeSurfaceDetector::Marrone { .. } => "marrone",
        FreeSurfaceDetector::Intrinsic => "intrinsic",
    }
}

/// The detector's name in labels and tables: its kind, and Marrone's compression veto where it is
/// not the default 1 (`marrone_veto<c>`, `marrone_no_veto` for none).
pub(crate) fn detector_name(detector: FreeSurfaceDetector) -> String {
    match detector {
        FreeSurfaceDetector::Marrone { compressed_above, .. } if compressed_above.is_infinite() => {
            "marrone_no_veto".into()
        }
        FreeSurfaceDetector::Marrone { compressed_above, .. } if compressed_above != 1.0 => {
            format!("marrone_veto{compressed_above}")
        }
        _ => detector_kind(detector).into(),
    }
}

/// The four treatments, Marrone's with the compression veto `veto`.
fn detectors(veto: f64) -> [FreeSurfaceDetector; 4] {
    [
        FreeSurfaceDetector::Marrone { isolated_below: 0.2, interior_above: 0.75, compressed_above: veto },
        FreeSurfaceDetector::Density { threshold: 0.99 },
        FreeSurfaceDetector::PositionDivergence { threshold: None },
        FreeSurfaceDetector::Intrinsic,
    ]
}

impl Case {
    fn label(&self) -> String {
        let shift = self.shifting.map(|a| format!("_shift{a}")).unwrap_or_default();
        let sweeps = if self.jacobi_sweeps == 1 { String::new() } else { format!("_k{}", self.jacobi_sweeps) };
        let cfl = self.cfl.map(|c| format!("_cfl{c}")).unwrap_or_default();
        let relaxation = self.density_relaxation.map(|g| format!("_di{g}")).unwrap_or_default();
        format!(
            "{}_{}{shift}{sweeps}{cfl}{relaxation}_dx{}",
            self.scheme.scheme_name(),
            self.scheme.detector_name(),
            self.dx
        )
    }

    /// The scheme's name with `+shifting` when the case shifts (tables and plots).
    fn scheme_label(&self) -> String {
        let shift = self.shifting.map(|a| format!("+shifting {a}")).unwrap_or_default();
        let sweeps = if self.jacobi_sweeps == 1 { String::new() } else { format!(", {} sweeps", self.jacobi_sweeps) };
        let cfl = self.cfl.map(|c| format!(", CFL {c}")).unwrap_or_default();
        let relaxation = self.density_relaxation.map(|g| format!(", DI γ {g}")).unwrap_or_default();
        format!("{}{shift}{sweeps}{cfl}{relaxation}", self.scheme.scheme_name())
    }

    /// The scene of this case, from `base`.
    fn scene(&self, base: &Scene) -> Scene {
        let mut s = base.clone();
        s.resolution.dx = self.dx;
        s.stabilisation.shifting = self.shifting;
        if let Some(cfl) = self.cfl {
            s.time.cfl = cfl;
        }
        match self.scheme {
            SchemeCase::Explicit(detector) => {
                s.free_surface = Some(FreeSurface { detector });
                s.scheme = SchemeSpec::ExplicitIsph(ExplicitIsphConfig {
                    jacobi_sweeps: self.jacobi_sweeps,
                    density_relaxation: self.density_relaxation,
                });
            }
            SchemeCase::SemiImplicit(detector) => {
                s.free_surface = Some(FreeSurface { detector });
                s.scheme = SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig {
                    variant: Default::default(),
                    solver: Default::default(),
                });
            }
            SchemeCase::DeltaSph => delta_sph(&mut s),
        }
        s
    }
}

/// Makes `s` a δ-SPH case (Marrone et al. 2011), the dam breaks' weakly-compressible
/// reference: the surface is intrinsic and its artificial viscosity (α = 0.02) replaces XSPH;
/// Δt from c0 = 10 √(g L) with CFL 0.2 (its usual acoustic limit); the walls have fixed
/// ghosts, as Marrone et al.'s (with mirror ghosts the run-up climbs the wall as particles
/// lying on it: 10,357 put-backs at Δx = 0.02 against 1,715).
pub(crate) fn delta_sph(s: &mut Scene) {
    s.free_surface = None;
    s.walls.ghosts = WallGhosts::Fixed;
    s.stabilisation.xsph_eps = None;
    s.scheme = SchemeSpec::Wcsph(WcsphConfig {
        sound_speed: None,
        tait_exponent: 7.0,
        integrator: Default::default(),
        artificial_viscosity: Some(0.02),
        density_diffusion: Some(0.1),
    });
    s.time.cfl = 0.2;
}

/// Records the sensors and the front at every probe sample.
///
/// Every run directory gets `sensors.csv`, header `t_nd,p1,p2`: `t √(g/H)` and `p/(ρ g H)` at p1
/// and p2, unsmoothed — the signals the study averages and compares ([`Recorder::write_sensors`]).
#[derive(Default)]
pub(crate) struct Recorder {
    /// `t √(g/H)`.
    pub(crate) time: Vec<f64>,
    /// `p/(ρ g H)` at p1 and p2.
    pub(crate) p1: Vec<f64>,
    p2: Vec<f64>,
    /// Largest fluid x [m].
    front: Vec<f64>,
    rho0: f64,
}

impl Recorder {
    /// Writes `sensors.csv` into `run_dir` (also for a run that failed: the record up to its
    /// failure).
    pub(crate) fn write_sensors(&self, run_dir: &Path) -> Result<()> {
        std::fs::create_dir_all(run_dir).with_context(|| format!("creating {}", run_dir.display()))?;
        let path = run_dir.join("sensors.csv");
        let mut text = String::from("t_nd,p1,p2\n");
        for ((t, p1), p2) in self.time.iter().zip(&self.p1).zip(&self.p2) {
            text.push_str(&format!("{t},{p1},{p2}\n"));
        }
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
    }

    /// p1 averaged over [`WINDOW`], and its first impact ([`impact_of`]) if it has one.
    pub(crate) fn p1_impact(&self) -> Result<(Vec<f64>, Option<FirstImpact>)> {
        let smooth = moving_average(&self.time, &self.p1, WINDOW)?;
        let impact = impact_of(&self.time, &smooth);
        Ok((smooth, impact))
    }
}

impl Observer<2> for Recorder {
    fn start(&mut self, simulation: &Simulation<2>) {
        self.rho0 = simulation.world.rho0;
    }

    fn sample(&mut self, simulation: &Simulation<2>, probes: &ProbeSet<2>) {
        let scale = self.rho0 * GRAVITY * HEIGHT;
        let sensor = |name: &str| {
            probes
                .last_point(name)
                .map(|s| if s.support_count > 0 { s.pressure * s.weight / scale } else { 0.0 })
                .unwrap_or(f64::NAN)
        };
        let particles = &simulation.world.particles;
        let front = particles.position[particles.range(Kind::Fluid)]
            .par_iter()
            .map(|x| x[0])
            .reduce(|| f64::NEG_INFINITY, f64::max);
        self.time.push(simulation.time * (GRAVITY / HEIGHT).sqrt());
        self.p1.push(sensor("p1"));
        self.p2.push(sensor("p2"));
        self.front.push(front);
    }
}

/// The experimental pressure record of `sensor` in TrixiParticles' digitisation, and the
/// first-impact peak of P1 in all three, as `(t √(g/H), p/(ρ g H))`.
pub(crate) struct Experiment {
    pub(crate) p1: (Vec<f64>, Vec<f64>),
    pub(crate) p2: (Vec<f64>, Vec<f64>),
    /// The P1 first-impact peak of each digitisation: `(source, t, p)`.
    p1_peaks: Vec<(String, f64, f64)>,
}

impl Experiment {
    /// The P1 first impact `(t √(g/H), p/(ρ g H))` the runs are compared with: TrixiParticles'
    /// digitisation's, the first of [`Experiment::p1_peaks`].
    pub(crate) fn p1_first_impact(&self) -> (f64, f64) {
        let (_, t, p) = &self.p1_peaks[0];
        (*t, *p)
    }
}

/// The numerical cross-checks of p1, not experiment, each averaged over [`WINDOW`] as the runs
/// are: the code-to-code reference, TrixiParticles' δ-SPH run of Marrone et al.'s set-up at
/// H/Δx = 400 at the same sensor (`dambreak2d_trixiparticles_dsph_y160mm.csv`, to
/// `t √(g/H)` = 7); De Courcy et al.'s (2024) SPH at H/Δx = 400 there
/// (`dambreak2d_decourcy2024_sph_y160mm.csv`, to 4; the digitisation interleaves two curves
/// about 0.03 apart); and Marrone et al.'s (2011) published δ-SPH curve at H/Δx = 40
/// (`dambreak2d_marrone2011_dsph_p1.csv`), which neither of the others nor exisph reproduces
/// at 0.16 m (see the module documentation).
struct SphReference {
    p1: (Vec<f64>, Vec<f64>),
    /// Its first impact by the runs' metric ([`impact_of`] of the averaged record).
    impact: Option<FirstImpact>,
    de_courcy: (Vec<f64>, Vec<f64>),
    marrone: (Vec<f64>, Vec<f64>),
}

/// Reads [`SphReference`] (its rows are in time order; [`moving_average`] refuses them if not).
fn sph_reference() -> Result<SphReference> {
    let pair = |columns: Vec<Vec<f64>>| -> Result<(Vec<f64>, Vec<f64>)> {
        let [t, p]: [Vec<f64>; 2] = columns.try_into().map_err(|_| anyhow::anyhow!("two columns were asked for"))?;
        let p = moving_average(&t, &p, WINDOW)?;
        Ok((t, p))
    };
    let trixi = read_reference("dambreak2d_trixiparticles_dsph_y160mm.csv", &["resolution", "t_nd", "p_nd"])?;
    let finest = trixi[0].iter().copied().fold(0.0, f64::max);
    let rows = |k: usize| trixi[k].iter().zip(&trixi[0]).filter(|(_, r)| **r == finest).map(|(v, _)| *v).collect();
    let p1 = pair(vec![rows(1), rows(2)])?;
    let impact = impact_of(&p1.0, &p1.1);
    let de_courcy = pair(read_reference("dambreak2d_decourcy2024_sph_y160mm.csv", &["t_nd", "p_nd"])?)?;
    let marrone = pair(read_reference("dambreak2d_marrone2011_dsph_p1.csv", &["t_nd", "h40"])?)?;
    Ok(SphReference { p1, impact, de_courcy, marrone })
}

pub(crate) fn experiment() -> Result<Experiment> {
    let rows = read_reference_text("dambreak2d_buchner2002_pressure.csv", &["source", "sensor", "t_nd", "p_nd"])?;
    let series = |source: &str, sensor: &str| -> Result<(Vec<f64>, Vec<f64>)> {
        let mut points: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r[0] == source && r[1] == sensor)
            .map(|r| Ok((r[2].parse::<f64>()?, r[3].parse::<f64>()?)))
            .collect::<Result<_>>()?;
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        Ok(points.into_iter().unzip())
    };
    let mut p1_peaks = Vec::new();
    for source in ["Buchner2002_Trixi", "Buchner2002_PySPH", "Buchner2002_JAXSPH"] {
        let (t, p) = series(source, "P1")?;
        let impact = impact_of(&t, &p).context("no P1 impact in the impact window")?;
        p1_peaks.push((source.to_string(), impact.time, impact.peak));
    }
    Ok(Experiment { p1: series("Buchner2002_Trixi", "P1")?, p2: series("Buchner2002_Trixi", "P2")?, p1_peaks })
}

/// RMS of `model(t) − reference(t)` over the reference points within the model's time range.
pub(crate) fn rms_against(model_t: &[f64], model_p: &[f64], reference: &(Vec<f64>, Vec<f64>)) -> f64 {
    let end = model_t.last().copied().unwrap_or(0.0);
    let deviations: Vec<f64> = reference
        .0
        .iter()
        .zip(&reference.1)
        .filter(|(t, _)| **t <= end)
        .map(|(t, p)| interpolate_linear(model_t, model_p, *t) - p)
        .collect();
    (deviations.iter().map(|d| d * d).sum::<f64>() / deviations.len().max(1) as f64).sqrt()
}

fn stage_share(outcome: &exisph::runner::RunOutcome<2>, stage: Stage) -> f64 {
    outcome.summary.stages.iter().find(|s| s.stage == stage.name()).map(|s| s.share).unwrap_or(0.0)
}

pub fn run(args: &DamBreakArgs) -> Result<()> {
    let base = scene("dam_break_2d.toml")?;
    let dir = args.sets.study_dir(&args.common.results, "dam-break")?;
    let quick = args.common.quick;
    if let Some(end) = args.end_tsqrtgh.filter(|end| !(end.is_finite() && *end > 0.0)) {
        bail!("`--end-tsqrtgh` must be a positive t √(g/H), got {end}");
    }
    let spacings = if quick { vec![QUICK_DX] } else { args.dx.clone() };
    let wanted = |part: Part| args.part.is_empty() || args.part.contains(&part);
    if wanted(Part::Pressure) {
        pressure_study(args, &dir, &base, &spacings)?;
    }
    if wanted(Part::Front) {
        let front_detector =
            selected(&args.detector, args.marrone_veto).first().copied().unwrap_or(detectors(args.marrone_veto)[0]);
        surge_front(&dir, &base, &spacings, quick, front_detector, &args.sets)?;
    }
    if wanted(Part::Tank) {
        tank_at_rest(&dir, args)?;
    }
    println!("wrote {}", dir.display());
    Ok(())
}

/// Each of `given` as a run's override, or one run without (`None`) when none is given.
fn each_or_none(given: &[f64]) -> Vec<Option<f64>> {
    if given.is_empty() {
        vec![None]
    } else {
        given.iter().copied().map(Some).collect()
    }
}

/// The density-relaxation factors of the explicit runs with `detector`: [`each_or_none`] of
/// `given`; the intrinsic treatment runs without (the scene refuses the pair, measured unstable).
fn relaxations(given: &[f64], detector: FreeSurfaceDetector) -> Vec<Option<f64>> {
    if detector == FreeSurfaceDetector::Intrinsic {
        vec![None]
    } else {
        each_or_none(given)
    }
}

/// The dam break against a wall with each case: sensor pressures against Buchner's record.
fn pressure_study(args: &DamBreakArgs, dir: &Path, base: &Scene, spacings: &[f64]) -> Result<()> {
    let experiment = experiment()?;
    let sph = sph_reference()?;
    let quick = args.common.quick;
    let mut cases = Vec::new();
    let detectors_run = match (quick, args.detector.is_empty()) {
        (true, true) => vec![detectors(args.marrone_veto)[0]],
        _ => selected(&args.detector, args.marrone_veto),
    };
    for &dx in spacings {
        for &d in &detectors_run {
            for cfl in each_or_none(&args.cfl) {
                for density_relaxation in relaxations(&args.density_relaxation, d) {
                    cases.extend(args.jacobi_sweeps.iter().map(|&jacobi_sweeps| Case {
                        dx,
                        scheme: SchemeCase::Explicit(d),
                        shifting: None,
                        jacobi_sweeps,
                        cfl,
                        density_relaxation,
                    }));
                }
            }
        }
    }
    if !args.explicit_only {
        let dx = spacings.iter().copied().fold(0.0, f64::max);
        let marrone = detectors(args.marrone_veto)[0];
        let reference =
            |scheme| Case { dx, scheme, shifting: None, jacobi_sweeps: 1, cfl: None, density_relaxation: None };
        if !quick {
            cases.push(reference(SchemeCase::SemiImplicit(marrone)));
        }
        cases.push(reference(SchemeCase::DeltaSph));
    }
    if let Some(coefficient) = args.shifting {
        let isph: Vec<Case> = cases.iter().filter(|c| !matches!(c.scheme, SchemeCase::DeltaSph)).cloned().collect();
        cases.extend(isph.into_iter().map(|c| Case { shifting: Some(coefficient), ..c }));
    }
    // The quick version stops after the first impact.
    let end = match (args.end_tsqrtgh, quick) {
        (Some(end), _) => end * (HEIGHT / GRAVITY).sqrt(),
        (None, true) => 4.0 * (HEIGHT / GRAVITY).sqrt(),
        (None, false) => base.time.end,
    };

    let (exp_t, exp_p) = experiment.p1_first_impact();
    for (source, t, p) in &experiment.p1_peaks {
        println!("experiment {source}: P1 first impact {p:.3} at t√(g/H) = {t:.3}");
    }
    match sph.impact {
        Some(i) => println!(
            "TrixiParticles δ-SPH (H/Δx = 400, not experiment) at p1: arrives at t√(g/H) = {:.3}, first impact \
             {:.3} at {:.3}",
            i.arrival, i.peak, i.time
        ),
        None => println!("TrixiParticles δ-SPH (H/Δx = 400) at p1: no first impact in t√(g/H) ∈ [2, 4]"),
    }
    let mut table = Table::new([
        "scheme",
        "detector",
        "dx",
        "particles",
        "t_end_nd",
        "steps",
        "wall_s",
        "free_surface_share",
        "p1_arrival",
        "p1_peak_raw",
        "p1_peak",
        "t_peak",
        "p1_max_2_4",
        "peak_error_pct",
        "t_peak_error",
        "p1_rms",
        "p2_rms",
        "p1_rms_vs_dsph",
        "p1_rms_vs_marrone",
        "wall_put_backs",
        "meets_target",
    ]);
    let mut series: Vec<(Case, Recorder)> = Vec::new();
    for case in &cases {
        let mut s = case.scene(base);
        s.time.end = end;
        let s = args.sets.apply(&s)?;
        let label = case.label();
        let mut recorder = Recorder::default();
        let run_dir = dir.join(&label);
        let outcome = run_scene::<2>(&s, &run_dir, &label, &mut recorder);
        recorder.write_sensors(&run_dir)?;
        let outcome = match outcome {
            Ok(outcome) => outcome,
            Err(e) => {
                // A failing case is reported in the table and the study goes on.
                println!("{label}: {e:#}");
                let mut row = vec![
                    Cell::text(case.scheme_label()),
                    Cell::text(case.scheme.detector_name()),
                    Cell::sig(case.dx, 3),
                    Cell::Empty,
                    Cell::opt(recorder.time.last().copied(), |t| Cell::fixed(t, 2)),
                ];
                row.resize(table.n_cols() - 1, Cell::Empty);
                row.push(Cell::text("failed"));
                table.push_row(row)?;
                continue;
            }
        };
        // The arrival and the impact window from the averaged signal; the raw peak in the same
        // window.
        let (smooth_p1, impact) = recorder.p1_impact()?;
        let smooth_p2 = moving_average(&recorder.time, &recorder.p2, WINDOW)?;
        let (arrival, t_peak, p_peak) = impact.map_or((f64::NAN, f64::NAN, 0.0), |i| (i.arrival, i.time, i.peak));
        let raw_p = impact
            .and_then(|i| peak_in(&recorder.time, &recorder.p1, i.arrival, i.arrival + IMPACT_DURATION))
            .map_or(0.0, |(_, p)| p);
        let (_, max_p) = peak_in(&recorder.time, &smooth_p1, IMPACT_WINDOW.0, IMPACT_WINDOW.1).unwrap_or((0.0, 0.0));
        let peak_error = (p_peak - exp_p) / exp_p;
        let t_error = t_peak - exp_t;
        let sph_rms = rms_against(&recorder.time, &smooth_p1, &sph.p1);
        let marrone_rms = rms_against(&recorder.time, &smooth_p1, &sph.marrone);
        let judged = (case.dx - 0.005).abs() < 1e-12 && matches!(case.scheme, SchemeCase::Explicit(_));
        let meets = peak_error.abs() <= 0.15 && t_error.abs() <= 0.1;
        table.push_row(vec![
            Cell::text(case.scheme_label()),
            Cell::text(case.scheme.detector_name()),
            Cell::sig(case.dx, 3),
            Cell::Int(outcome.summary.particles as i64),
            Cell::fixed(recorder.time.last().copied().unwrap_or(0.0), 2),
            Cell::Int(outcome.summary.steps as i64),
            Cell::fixed(outcome.summary.wall_seconds, 1),
            Cell::fixed(stage_share(&outcome, Stage::FreeSurface), 3),
            Cell::fixed(arrival, 3),
            Cell::fixed(raw_p, 3),
            Cell::fixed(p_peak, 3),
            Cell::fixed(t_peak, 3),
            Cell::fixed(max_p, 3),
            Cell::fixed(100.0 * peak_error, 1),
            Cell::fixed(t_error, 3),
            Cell::fixed(rms_against(&recorder.time, &smooth_p1, &experiment.p1), 3),
            Cell::fixed(rms_against(&recorder.time, &smooth_p2, &experiment.p2), 3),
            Cell::fixed(sph_rms, 3),
            Cell::fixed(marrone_rms, 3),
            Cell::Int(outcome.summary.wall_put_backs as i64),
            Cell::text(match (judged, meets) {
                (true, true) => "yes",
                (true, false) => "no",
                (false, _) => "-",
            }),
        ])?;
        println!(
            "{label}: p1 arrives at t√(g/H) = {arrival:.3}, first impact {p_peak:.3} at {t_peak:.3} (raw \
             {raw_p:.3}; largest in [2, 4] {max_p:.3}; experiment {exp_p:.3} at {exp_t:.3}); RMS from \
             TrixiParticles' δ-SPH {sph_rms:.3}, from Marrone et al.'s figure {marrone_rms:.3}; {} wall put-backs",
            outcome.summary.wall_put_backs
        );
        recorder.p1 = smooth_p1;
        recorder.p2 = smooth_p2;
        series.push((case.clone(), recorder));
    }
    let tag = if quick { "quick".to_string() } else { "full".to_string() };
    for name in ["table".to_string(), format!("table_{tag}")] {
        table.write_csv(dir.join(format!("{name}.csv")))?;
        table.write_markdown(dir.join(format!("{name}.md")))?;
    }
    pressure_plots(&dir.join("plots"), &series, &experiment, &sph)
}

fn pressure_plots(
    plots: &Path,
    series: &[(Case, Recorder)],
    experiment: &Experiment,
    sph: &SphReference,
) -> Result<()> {
    let mut spacings: Vec<f64> = series.iter().map(|(c, _)| c.dx).collect();
    spacings.sort_by(f64::total_cmp);
    spacings.dedup();
    for dx in spacings {
        for (sensor, reference) in [("p1", &experiment.p1), ("p2", &experiment.p2)] {
            let lines: Vec<XySeries> = series
                .iter()
                .filter(|(c, _)| c.dx == dx)
                .map(|(c, r)| {
                    let values = if sensor == "p1" { &r.p1 } else { &r.p2 };
                    XySeries::new(
                        format!("{} ({})", c.scheme_label(), c.scheme.detector_name()),
                        r.time.clone(),
                        values.clone(),
                    )
                })
                .collect();
            let mut references = vec![XySeries::new(
                "Buchner 2002 (TrixiParticles digitisation)",
                reference.0.clone(),
                reference.1.clone(),
            )];
            if sensor == "p1" {
                for (name, curve) in [
                    ("TrixiParticles δ-SPH H/400 (numerical)", &sph.p1),
                    ("De Courcy et al. 2024, SPH H/400 (numerical)", &sph.de_courcy),
                    ("Marrone et al. 2011 figure, δ-SPH H/40", &sph.marrone),
                ] {
                    references.push(XySeries::new(name, curve.0.clone(), curve.1.clone()));
                }
            }
            line_plot(
                plots,
                &format!("{sensor}_dx{dx}"),
                &lines,
                &references,
                &LinePlotOptions::new(
                    format!("Dam break, sensor {sensor}, Δx = {dx} m (SPH averaged over Δt √(g/H) = {WINDOW})"),
                    "t √(g/H)",
                    "p / (ρ g H)",
                ),
            )?;
        }
    }
    Ok(())
}

/// The n² = 2 column's surge front against Martin & Moyce, one run per spacing (explicit
/// ISPH with `detector`, Marrone's unless the study is restricted to others).
fn surge_front(
    dir: &Path,
    base: &Scene,
    spacings: &[f64],
    quick: bool,
    detector: FreeSurfaceDetector,
    sets: &SceneSets,
) -> Result<()> {
    let reference = read_reference_text("dambreak2d_martin_moyce_surge_front.csv", &["series", "T", "Z"])?;
    let reference_series = |name: &str| -> Result<(Vec<f64>, Vec<f64>)> {
        let points: Vec<(f64, f64)> = reference
            .iter()
            .filter(|r| r[0] == name)
            .map(|r| Ok((r[1].parse::<f64>()?, r[2].parse::<f64>()?)))
            .collect::<Result<_>>()?;
        Ok(points.into_iter().unzip())
    };
    let (ref_t, ref_z) = reference_series("MM1952_n2_a2.25in_PySPH")?;
    // Koshizuka & Oka's MPS simulation of the same collapse: a numerical cross-check.
    let (mps_t, mps_z) = reference_series("KO1996_MPS_numerical_PySPH")?;
    let time_scale = (2.0 * GRAVITY / FRONT_COLUMN).sqrt();
    let mut table = Table::new([
        "dx",
        "particles",
        "steps",
        "wall_s",
        "T_end",
        "max_rel_error",
        "mean_rel_error",
        "max_rel_error_vs_mps",
        "max_rel_error_gate_shift",
        "best_shift",
        "max_rel_error_best_shift",
        "meets_5pct",
        "meets_5pct_gate_shift",
    ]);
    let mut lines = Vec::new();
    for &dx in spacings {
        let mut s = base.clone();
        s.name = Some("surge-front".into());
        s.resolution.dx = dx;
        s.free_surface = Some(FreeSurface { detector });
        let exisph::config::Block::Box { min, max } = &mut s.fluid.blocks[0] else {
            anyhow::bail!("the surge front needs the scene's first fluid block to be a box (the column)");
        };
        max[0] = min[0] + FRONT_COLUMN;
        s.time.end = FRONT_END / time_scale;
        s.output.snapshot_interval = None;
        let s = sets.apply(&s)?;
        let label = format!("surge_front_{}_dx{dx}", detector_name(detector));
        let mut recorder = Recorder::default();
        // A run that fails is compared up to where it stopped, and marked.
        let outcome =
            run_scene::<2>(&s, &dir.join(&label), &label, &mut recorder).map_err(|e| println!("{label}: {e:#}")).ok();
        // Recorder time is t √(g/H) with H = 0.6: back to t, then T = t √(2g/a).
        let t: Vec<f64> = recorder.time.iter().map(|t| t / (GRAVITY / HEIGHT).sqrt() * time_scale).collect();
        let z: Vec<f64> = recorder.front.iter().map(|x| x / FRONT_COLUMN).collect();
        // The reference points the run covers, before the front reaches the far wall.
        let far_wall = (s.domain.max[0] - s.domain.min[0]) / FRONT_COLUMN;
        let simulated = t.last().copied().unwrap_or(0.0);
        let mut points =
            Table::new(["T", "Z_reference", "Z_sph", "rel_error", "Z_sph_gate_shift", "rel_error_gate_shift"]);
        let covered = |tr: f64, zr: f64| tr <= simulated && zr < far_wall;
        let mut errors = Vec::new();
        for (tr, zr) in ref_t.iter().zip(&ref_z).filter(|(tr, zr)| covered(**tr, **zr)) {
            let z_sph = interpolate_linear(&t, &z, *tr);
            let error = (z_sph - zr) / zr;
            // The shifted run at this reference time (the column at rest before its start).
            let z_shifted = interpolate_linear(&t, &z, *tr - GATE_SHIFT_LETHE);
            points.push_row(vec![
                Cell::fixed(*tr, 3),
                Cell::fixed(*zr, 3),
                Cell::fixed(z_sph, 3),
                Cell::fixed(error, 3),
                Cell::fixed(z_shifted, 3),
                Cell::fixed((z_shifted - zr) / zr, 3),
            ])?;
            errors.push(error.abs());
        }
        points.write_csv(dir.join(format!("{label}.csv")))?;
        points.write_markdown(dir.join(format!("{label}.md")))?;
        let max_error = errors.iter().copied().fold(0.0, f64::max);
        // The largest relative error with the simulated time shifted by `shift` (the SPH front
        // at reference time T is the run's at T − shift; T − shift below 0 is the column at rest).
        let shifted_error = |shift: f64| {
            ref_t
                .iter()
                .zip(&ref_z)
                .filter(|(tr, zr)| covered(**tr - shift, **zr))
                .map(|(tr, zr)| ((interpolate_linear(&t, &z, tr - shift) - zr) / zr).abs())
                .fold(0.0, f64::max)
        };
        let gate_error = shifted_error(GATE_SHIFT_LETHE);
        let (lo, hi, step) = SHIFT_SEARCH;
        let (best_shift, best_error) = (0..=((hi - lo) / step).round() as usize)
            .map(|k| lo + k as f64 * step)
            .map(|shift| (shift, shifted_error(shift)))
            .fold((0.0, f64::INFINITY), |best, candidate| if candidate.1 < best.1 { candidate } else { best });
        let mps_error = mps_t
            .iter()
            .zip(&mps_z)
            .filter(|(tm, zm)| **tm > 0.0 && **tm <= simulated && **zm < far_wall)
            .map(|(tm, zm)| ((interpolate_linear(&t, &z, *tm) - zm) / zm).abs())
            .fold(0.0, f64::max);
        let mean_error = errors.iter().sum::<f64>() / errors.len().max(1) as f64;
        let summary = outcome.as_ref().map(|o| &o.summary);
        table.push_row(vec![
            Cell::sig(dx, 3),
            Cell::opt(summary, |s| Cell::Int(s.particles as i64)),
            Cell::opt(summary, |s| Cell::Int(s.steps as i64)),
            Cell::opt(summary, |s| Cell::fixed(s.wall_seconds, 1)),
            Cell::fixed(simulated, 3),
            Cell::fixed(max_error, 3),
            Cell::fixed(mean_error, 3),
            Cell::fixed(mps_error, 3),
            Cell::fixed(gate_error, 3),
            Cell::fixed(best_shift, 3),
            Cell::fixed(best_error, 3),
            verdict(outcome.is_some(), max_error <= 0.05),
            verdict(outcome.is_some(), gate_error <= 0.05),
        ])?;
        println!(
            "{label}: surge front within {:.1} % of Martin & Moyce (mean {:.1} %), within {:.1} % of Koshizuka & \
             Oka's MPS; with the gate shift +{GATE_SHIFT_LETHE} in T within {:.1} %; best shift {best_shift:+.3} \
             gives {:.1} %",
            100.0 * max_error,
            100.0 * mean_error,
            100.0 * mps_error,
            100.0 * gate_error,
            100.0 * best_error
        );
        lines.push(XySeries::new(format!("explicit ISPH ({}), Δx = {dx}", detector_name(detector)), t, z));
    }
    let mut references = vec![
        XySeries::new("Martin & Moyce 1952, a = 2.25 in", ref_t, ref_z),
        XySeries::new("Koshizuka & Oka 1996, MPS (numerical)", mps_t, mps_z),
    ];
    if !quick {
        let (t, z) = reference_series("MM1952_n2_a1.125in_PySPH")?;
        references.push(XySeries::new("Martin & Moyce 1952, a = 1.125 in", t, z));
    }
    line_plot(
        dir.join("plots"),
        "surge_front",
        &lines,
        &references,
        &LinePlotOptions::new("Collapse of an n² = 2 column: surge front", "T = t √(2g/a)", "Z = x / a"),
    )?;
    table.write_csv(dir.join("surge_front.csv"))?;
    table.write_markdown(dir.join("surge_front.md"))?;
    Ok(())
}

/// "yes" / "no" for a run that finished, "failed" for one that did not.
fn verdict(finished: bool, met: bool) -> Cell {
    Cell::text(match (finished, met) {
        (false, _) => "failed",
        (true, true) => "yes",
        (true, false) => "no",
    })
}

/// Watches a tank at rest: the largest speed, and the number of surface particles at each
/// probe sample (with how many changed flag since the previous one).
#[derive(Default)]
struct TankRecorder {
    fastest: f64,
    surface_counts: Vec<usize>,
    flag_changes: Vec<usize>,
    last_flags: Vec<bool>,
}

impl Observer<2> for TankRecorder {
    fn step(&mut self, _simulation: &Simulation<2>, info: &exisph::simulation::StepInfo) {
        self.fastest = self.fastest.max(info.max_speed);
    }

    fn sample(&mut self, simulation: &Simulation<2>, _probes: &ProbeSet<2>) {
        let p = &simulation.world.particles;
        // The store is re-sorted by cell whenever the list is rebuilt, so flags are compared
        // particle by particle through the lattice cell each particle sits in (a tank at rest
        // moves by far less than Δx/2).
        let fluid = p.range(Kind::Fluid);
        let dx = simulation.scene.resolution.dx;
        let mut flags: Vec<(i64, i64, bool)> = fluid
            .map(|i| {
                let key = |c: f64| (c / dx).floor() as i64;
                (
                    key(p.position[i][0]),
                    key(p.position[i][1]),
                    p.flags[i].contains(exisph::particles::Flags::FREE_SURFACE),
                )
            })
            .collect();
        flags.sort_unstable();
        let current: Vec<bool> = flags.into_iter().map(|f| f.2).collect();
        self.surface_counts.push(current.iter().filter(|&&f| f).count());
        if self.last_flags.len() == current.len() {
            self.flag_changes.push(current.iter().zip(&self.last_flags).filter(|(a, b)| a != b).count());
        }
        self.last_flags = current;
    }
}

/// The tank of `tank_at_rest.toml` (20 s at rest) with each detector and each factor of the
/// explicit scheme's density term (none by default): spurious speed, the
/// pressure against ρ g (H − y), particles put back by a wall, and the surface flags over time.
fn tank_at_rest(dir: &Path, args: &DamBreakArgs) -> Result<()> {
    let quick = args.common.quick;
    let base = scene("tank_at_rest.toml")?;
    let (g, rho) = (GRAVITY, base.fluid.density);
    let depth = base.fluid.blocks[0].bounds(base.dimension)?.1[1];
    let mut table = Table::new([
        "detector",
        "density_relaxation",
        "dx",
        "particles",
        "t_end",
        "steps",
        "wall_s",
        "free_surface_share",
        "max_speed_over_sqrt_gH",
        "max_pressure_dev",
        "mean_pressure_dev",
        "wall_put_backs",
        "surface_count_min",
        "surface_count_max",
        "max_flag_changes",
        "flags_steady",
        "meets",
    ]);
    let runs = selected(&args.detector, args.marrone_veto)
        .into_iter()
        .flat_map(|d| relaxations(&args.density_relaxation, d).into_iter().map(move |g| (d, g)));
    for (detector, relaxation) in runs {
        let mut s = base.clone();
        s.free_surface = Some(FreeSurface { detector });
        if let SchemeSpec::ExplicitIsph(ExplicitIsphConfig { density_relaxation, .. }) = &mut s.scheme {
            *density_relaxation = relaxation;
        }
        if quick {
            s.time.end = 2.0;
        }
        let s = args.sets.apply(&s)?;
        let suffix = relaxation.map(|g| format!("_di{g}")).unwrap_or_default();
        let label = format!("tank_at_rest_{}{suffix}", detector_name(detector));
        let mut recorder = TankRecorder::default();
        let outcome = run_scene::<2>(&s, &dir.join(&label), &label, &mut recorder)?;
        let p = &outcome.simulation.world.particles;
        let deviations: Vec<f64> = p
            .range(Kind::Fluid)
            .filter(|&i| p.position[i][1] < 0.9 * depth)
            .map(|i| (p.pressure[i] - rho * g * (depth - p.position[i][1])) / (rho * g * depth))
            .collect();
        let max_dev = deviations.iter().fold(0.0, |m: f64, d| m.max(d.abs()));
        let mean_dev = deviations.iter().sum::<f64>() / deviations.len().max(1) as f64;
        let speed = recorder.fastest / (g * depth).sqrt();
        // Flags after the first second (the initial transient).
        let settled = recorder.surface_counts.len().min(2);
        let counts = &recorder.surface_counts[settled..];
        let changes = recorder.flag_changes.iter().skip(settled).copied().max().unwrap_or(0);
        // Steady flags: after the first second the count never falls below 90 % of its largest
        // value and no sample changes more than a tenth of that many flags (the intrinsic
        // treatment flags nothing and is steady).
        let (count_min, count_max) =
            (counts.iter().copied().min().unwrap_or(0), counts.iter().copied().max().unwrap_or(0));
        let flags_steady = 10 * count_min >= 9 * count_max && 10 * changes <= count_max;
        let meets = speed < 0.01 && max_dev <= 0.02 && outcome.summary.wall_put_backs == 0 && flags_steady;
        table.push_row(vec![
            Cell::text(detector_name(detector)),
            relaxation.map(|g| Cell::sig(g, 3)).unwrap_or_else(|| Cell::text("-")),
            Cell::sig(s.resolution.dx, 3),
            Cell::Int(outcome.summary.particles as i64),
            Cell::fixed(outcome.summary.simulated_time, 1),
            Cell::Int(outcome.summary.steps as i64),
            Cell::fixed(outcome.summary.wall_seconds, 1),
            Cell::fixed(stage_share(&outcome, Stage::FreeSurface), 3),
            Cell::sci(speed, 2),
            Cell::fixed(max_dev, 4),
            Cell::fixed(mean_dev, 4),
            Cell::Int(outcome.summary.wall_put_backs as i64),
            Cell::Int(count_min as i64),
            Cell::Int(count_max as i64),
            Cell::Int(changes as i64),
            Cell::text(if flags_steady { "yes" } else { "no" }),
            Cell::text(if meets { "yes" } else { "no" }),
        ])?;
        println!("{label}: speed {speed:.2e} √(gH), pressure within {max_dev:.4} ρgH (mean {mean_dev:+.4})");
    }
    table.write_csv(dir.join("tank_at_rest.csv"))?;
    table.write_markdown(dir.join("tank_at_rest.md"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The cross-check's record reads in time order and the runs' metric finds its first impact
    /// where the figure has it: an arrival at 0.1 ρgH after the experiment's (2.47) and a peak
    /// well below the experiment's 0.69.
    #[test]
    fn the_sph_cross_check_reads_and_its_first_impact_is_found_by_the_runs_metric() {
        let sph = sph_reference().unwrap();
        assert!(sph.p1.0.windows(2).all(|w| w[0] <= w[1]));
        assert!(sph.p1.0.len() > 90 && sph.p1.1.iter().all(|p| p.is_finite()));
        let impact = sph.impact.expect("a first impact");
        assert!(impact.arrival > 2.7 && impact.arrival < 3.0, "arrival {}", impact.arrival);
        assert!(impact.peak > 0.1 && impact.peak < 0.35, "peak {}", impact.peak);
    }
}
