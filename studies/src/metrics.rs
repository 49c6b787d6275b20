//! What a study measures on each case, named in its spec by kind
//! (`metrics = [{ kind = "ghia_rms", reynolds = 100 }]`). Each metric gives one or more
//! columns of the results table; they are evaluated once, when the run completes (from its
//! final state and its probe files), and kept in the case's `metrics.toml` so that a resumed
//! study reads them back instead of running the case again.

use crate::cavity::ghia_deviation;
use crate::channel_flows::Flow;
use crate::common::read_line_samples;
use crate::dam_break;
use anyhow::{bail, Context, Result};
use exisph::config::{InitialVelocity, Probe, Scene};
use exisph::particles::Kind;
use exisph::simulation::Simulation;
use exisph::stages::Stage;
use exisph_analysis::signal::{high_pass_rms, moving_average};
use serde::Deserialize;
use std::f64::consts::PI;
use std::path::Path;

/// One measurement on a finished run.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Metric {
    /// Lid-driven cavity against Ghia et al. (1982) at `reynolds` (100 or 1000): RMS
    /// deviation of u on x = 0.5 and of v on y = 0.5 over Ghia's interior points
    /// (`ghia_rms_u`, `ghia_rms_v`), and the smallest u on x = 0.5 (`u_centre_min`, Ghia:
    /// −0.2109 at Re = 100), all at the end of the run.
    GhiaRms { reynolds: u32 },
    /// Taylor–Green vortex against the exact solution at the end of the run: relative L2
    /// velocity error over the particles (`tg_l2_error`) and the largest speed over the exact
    /// one (`tg_umax_ratio`).
    TaylorGreen,
    /// Start-up Poiseuille or Couette flow against its series solution on the line probe
    /// `profile` at the end of the run: the largest deviation over the interior points in
    /// per cent of the steady centre-line speed (`profile_error_pct`) and the centre-line
    /// speed (`u_centre`).
    ChannelProfile,
    /// The dam break's wall pressure at the point probe `sensor` (`p1` or `p2`) against
    /// Buchner (2002), as `p/(ρ g H)` averaged over 0.1 in `t √(g/H)`: the first-impact peak
    /// and its time (`<sensor>_peak`, `<sensor>_peak_time`: the largest value within 0.5 of the
    /// first time in [2, 4] the averaged signal reaches 0.1, `dam_break::impact_of`) and the
    /// RMS deviation over the experimental record the run covers (`<sensor>_rms`).
    WallPressure { sensor: String },
    /// The largest x of a fluid particle at the end [m] (`front_x`).
    SurgeFront,
    /// Particle disorder at the end: the spread (standard deviation over mean) of the
    /// nearest-neighbour distances of the fluid particles (`nn_spread`; 0 on a lattice), the
    /// smallest of them over Δx (`nn_min_over_dx`, clumping) and the largest (`nn_max_over_dx`,
    /// voids).
    ParticleDisorder,
    /// The volume-weighted mean and the smallest fluid pressure at the end [Pa] (`p_mean`,
    /// `p_min`).
    Pressure,
    /// The largest fluid speed at the end [m/s] (`u_max`).
    MaxSpeed,
    /// Pressure noise at the point probe `probe`: the RMS of the high-pass part of its
    /// pressure (the signal minus its centred moving average over `window` [s], with
    /// `exisph_analysis::signal::high_pass_rms`) over the samples at `t ≥ from` [s], in units
    /// of `ρ0 |g| H`, H the height of the fluid blocks (`<probe>_noise`). The probe reads
    /// `Σ_j p_j W_ij V_j` (the Shepard weight not divided out), as `wall_pressure` does.
    PressureNoise {
        probe: String,
        window: f64,
        #[serde(default)]
        from: f64,
    },
    /// Fluid at rest under gravity, from the particles at the end: the largest and the mean
    /// deviation of the pressure from `ρ0 |g| (H − y)` over the particles below `0.9 H`, in
    /// units of `ρ0 |g| H` (`hydrostatic_max_dev`, `hydrostatic_mean_dev`), and the largest
    /// fluid speed over `√(|g| H)` (`speed_over_sqrt_gh`); H the top of the fluid blocks, y
    /// measured along the last axis from the bottom of the blocks.
    Hydrostatic,
    /// The share of the step spent in the stage named `stage` (a name of
    /// `exisph::stages::Stage`, e.g. `free_surface`): its wall time over that of every stage
    /// but `output` and `measurement`, which are not part of the scheme's step
    /// (`<stage>_share`).
    StageShare { stage: String },
}

/// The versions of the metrics' definitions, one per kind: bump a metric's when what it
/// computes changes (its formula, its window, the reference data or the probe reading it
/// relies on), so that the finished sweep cases it measured are run and measured again
/// (`crate::sweep` keeps each case's metrics with their versions in its `metrics.spec`). A
/// record written before metrics had versions counts as version 1 of each.
pub mod version {
    /// [`super::Metric::GhiaRms`] (with `crate::cavity::ghia_deviation`).
    pub const GHIA_RMS: u32 = 1;
    /// [`super::Metric::TaylorGreen`].
    pub const TAYLOR_GREEN: u32 = 1;
    /// [`super::Metric::ChannelProfile`].
    pub const CHANNEL_PROFILE: u32 = 1;
    /// [`super::Metric::WallPressure`] (with `crate::dam_break::impact_of`).
    pub const WALL_PRESSURE: u32 = 1;
    /// [`super::Metric::SurgeFront`].
    pub const SURGE_FRONT: u32 = 1;
    /// [`super::Metric::ParticleDisorder`].
    pub const PARTICLE_DISORDER: u32 = 1;
    /// [`super::Metric::Pressure`].
    pub const PRESSURE: u32 = 1;
    /// [`super::Metric::MaxSpeed`].
    pub const MAX_SPEED: u32 = 1;
    /// [`super::Metric::PressureNoise`].
    pub const PRESSURE_NOISE: u32 = 1;
    /// [`super::Metric::Hydrostatic`].
    pub const HYDROSTATIC: u32 = 1;
    /// [`super::Metric::StageShare`].
    pub const STAGE_SHARE: u32 = 1;
}

impl Metric {
    /// The version of this metric's definition ([`version`]).
    pub fn version(&self) -> u32 {
        match self {
            Metric::GhiaRms { .. } => version::GHIA_RMS,
            Metric::TaylorGreen => version::TAYLOR_GREEN,
            Metric::ChannelProfile => version::CHANNEL_PROFILE,
            Metric::WallPressure { .. } => version::WALL_PRESSURE,
            Metric::SurgeFront => version::SURGE_FRONT,
            Metric::ParticleDisorder => version::PARTICLE_DISORDER,
            Metric::Pressure => version::PRESSURE,
            Metric::MaxSpeed => version::MAX_SPEED,
            Metric::PressureNoise { .. } => version::PRESSURE_NOISE,
            Metric::Hydrostatic => version::HYDROSTATIC,
            Metric::StageShare { .. } => version::STAGE_SHARE,
        }
    }

    /// The table columns this metric fills, in the order [`Metric::evaluate`] returns them.
    pub fn columns(&self) -> Vec<String> {
        let names: Vec<String> = match self {
            Metric::GhiaRms { .. } => vec!["ghia_rms_u".into(), "ghia_rms_v".into(), "u_centre_min".into()],
            Metric::TaylorGreen => vec!["tg_l2_error".into(), "tg_umax_ratio".into()],
            Metric::ChannelProfile => vec!["profile_error_pct".into(), "u_centre".into()],
            Metric::WallPressure { sensor } => {
                vec![format!("{sensor}_peak"), format!("{sensor}_peak_time"), format!("{sensor}_rms")]
            }
            Metric::SurgeFront => vec!["front_x".into()],
            Metric::ParticleDisorder => vec!["nn_spread".into(), "nn_min_over_dx".into(), "nn_max_over_dx".into()],
            Metric::Pressure => vec!["p_mean".into(), "p_min".into()],
            Metric::MaxSpeed => vec!["u_max".into()],
            Metric::PressureNoise { probe, .. } => vec![format!("{probe}_noise")],
            Metric::Hydrostatic => {
                vec!["hydrostatic_max_dev".into(), "hydrostatic_mean_dev".into(), "speed_over_sqrt_gh".into()]
            }
            Metric::StageShare { stage } => vec![format!("{stage}_share")],
        };
        names
    }

    /// Whether the metric can be measured on `scene` (its probes, its reference data).
    pub fn check(&self, scene: &Scene) -> Result<(), String> {
        let has_probe = |name: &str| scene.output.probes.iter().any(|p| p.name() == name);
        let need_probe = |name: &str| {
            if has_probe(name) {
                Ok(())
            } else {
                Err(format!("{self:?} needs the probe `{name}` in the scene"))
            }
        };
        match self {
            Metric::GhiaRms { reynolds } => {
                if ![100, 1000].contains(reynolds) {
                    return Err(format!("Ghia et al.'s profiles are read at Re = 100 or 1000, not {reynolds}"));
                }
                need_probe("u_vertical_centreline")?;
                need_probe("v_horizontal_centreline")
            }
            Metric::TaylorGreen => match (scene.dimension, &scene.fluid.initial_velocity) {
                (2, InitialVelocity::TaylorGreen { .. }) => Ok(()),
                _ => Err("taylor_green needs a 2D scene with the Taylor–Green initial velocity".into()),
            },
            Metric::ChannelProfile => {
                Flow::of_scene(scene).map_err(|e| e.to_string())?;
                need_probe("profile")
            }
            Metric::WallPressure { sensor } => {
                if !["p1", "p2"].contains(&sensor.as_str()) {
                    return Err(format!("Buchner's sensors are p1 and p2, not `{sensor}`"));
                }
                match scene.output.probes.iter().find(|p| p.name() == sensor) {
                    Some(Probe::Point { .. }) => Ok(()),
                    _ => Err(format!("wall_pressure needs the point probe `{sensor}` in the scene")),
                }
            }
            Metric::PressureNoise { probe, window, from } => {
                if !(window.is_finite() && *window > 0.0 && from.is_finite()) {
                    return Err(format!(
                        "pressure_noise needs a window > 0 and a finite `from`, got {window} and {from}"
                    ));
                }
                gravity_and_depth(scene)?;
                match scene.output.probes.iter().find(|p| p.name() == probe) {
                    Some(Probe::Point { .. }) => Ok(()),
                    _ => Err(format!("pressure_noise needs the point probe `{probe}` in the scene")),
                }
            }
            Metric::Hydrostatic => gravity_and_depth(scene).map(|_| ()),
            Metric::StageShare { stage } => {
                if Stage::ALL.iter().any(|s| s.name() == stage) {
                    Ok(())
                } else {
                    let names: Vec<&str> = Stage::ALL.iter().map(|s| s.name()).collect();
                    Err(format!("no stage `{stage}` (the stages: {})", names.join(", ")))
                }
            }
            Metric::SurgeFront | Metric::ParticleDisorder | Metric::Pressure | Metric::MaxSpeed => Ok(()),
        }
    }

    /// The metric's values on the completed run in `dir` whose final state is `simulation`.
    pub fn evaluate<const D: usize>(&self, dir: &Path, simulation: &Simulation<D>) -> Result<Vec<f64>> {
        let world = &simulation.world;
        let p = &world.particles;
        let fluid = p.range(Kind::Fluid);
        Ok(match self {
            Metric::GhiaRms { reynolds } => {
                let deviation = ghia_deviation(dir, *reynolds)?;
                let u_min = deviation.u_line.value.iter().copied().fold(f64::INFINITY, f64::min);
                vec![deviation.rms_u, deviation.rms_v, u_min]
            }
            Metric::TaylorGreen => taylor_green(simulation)?.to_vec(),
            Metric::ChannelProfile => channel_profile(dir, &simulation.scene)?.to_vec(),
            Metric::WallPressure { sensor } => wall_pressure(dir, sensor, world.rho0)?.to_vec(),
            Metric::SurgeFront => vec![p.position[fluid].iter().map(|x| x[0]).fold(f64::NEG_INFINITY, f64::max)],
            Metric::ParticleDisorder => disorder(simulation).to_vec(),
            Metric::Pressure => {
                vec![world.mean_fluid_pressure(), p.pressure[fluid].iter().copied().fold(f64::INFINITY, f64::min)]
            }
            Metric::MaxSpeed => vec![simulation.max_speed()],
            Metric::PressureNoise { probe, window, from } => {
                let (g, depth) = gravity_and_depth(&simulation.scene).map_err(anyhow::Error::msg)?;
                let (time, pressure) = point_pressure(dir, probe)?;
                let first = time.iter().position(|t| *t >= *from).unwrap_or(time.len());
                if first == time.len() {
                    bail!("the probe `{probe}` has no sample at t ≥ {from} s");
                }
                let scale = world.rho0 * g * depth;
                let scaled: Vec<f64> = pressure[first..].iter().map(|p| p / scale).collect();
                vec![high_pass_rms(&time[first..], &scaled, *window)?]
            }
            Metric::Hydrostatic => hydrostatic(simulation)?.to_vec(),
            Metric::StageShare { stage } => {
                let report = simulation.timer.report();
                let step: f64 = report
                    .iter()
                    .filter(|t| !matches!(t.stage, Stage::Output | Stage::Measurement))
                    .map(|t| t.seconds)
                    .sum();
                let seconds = report.iter().find(|t| t.stage.name() == stage).map(|t| t.seconds).unwrap_or(0.0);
                vec![if step > 0.0 { seconds / step } else { f64::NAN }]
            }
        })
    }
}

/// `[tg_l2_error, tg_umax_ratio]` of a 2D Taylor–Green run.
fn taylor_green<const D: usize>(simulation: &Simulation<D>) -> Result<[f64; 2]> {
    let scene = &simulation.scene;
    let InitialVelocity::TaylorGreen { amplitude } = scene.fluid.initial_velocity else {
        bail!("not a Taylor–Green scene");
    };
    if D != 2 {
        bail!("the Taylor–Green metric is 2D");
    }
    let nu = scene.physics.viscosity.unwrap_or(0.0);
    let length = scene.domain.max[0] - scene.domain.min[0];
    let decay = amplitude * (-8.0 * PI * PI * nu / (length * length) * simulation.time).exp();
    let k = 2.0 * PI / length;
    let p = &simulation.world.particles;
    let (mut error, mut norm) = (0.0, 0.0);
    for i in p.range(Kind::Fluid) {
        let (x, y) = (p.position[i][0] - scene.domain.min[0], p.position[i][1] - scene.domain.min[1]);
        let exact = [-decay * (k * x).cos() * (k * y).sin(), decay * (k * x).sin() * (k * y).cos()];
        error += (p.velocity[i][0] - exact[0]).powi(2) + (p.velocity[i][1] - exact[1]).powi(2);
        norm += exact[0].powi(2) + exact[1].powi(2);
    }
    Ok([(error / norm).sqrt(), simulation.max_speed() / decay])
}

/// `[profile_error_pct, u_centre]` from the last sample of the line probe `profile`.
fn channel_profile(dir: &Path, scene: &Scene) -> Result<[f64; 2]> {
    let flow = Flow::of_scene(scene)?;
    let nu = scene.physics.viscosity.context("channel flows are viscous")?;
    let height = scene.domain.max[1] - scene.domain.min[1];
    let samples = read_line_samples(&dir.join("probes/profile.csv"), 1, 0)?;
    let (t, line) = samples.last().context("no profile sample")?;
    let steady = flow.velocity(0.5 * height, f64::INFINITY, height, nu);
    let interior: Vec<usize> =
        (0..line.coordinate.len()).filter(|&k| line.coordinate[k] > 0.0 && line.coordinate[k] < height).collect();
    let worst = interior
        .iter()
        .map(|&k| (line.value[k] - flow.velocity(line.coordinate[k], *t, height, nu)).abs())
        .fold(0.0, f64::max);
    let centre = interior
        .iter()
        .copied()
        .min_by(|&a, &b| {
            (line.coordinate[a] - 0.5 * height).abs().total_cmp(&(line.coordinate[b] - 0.5 * height).abs())
        })
        .context("no interior probe point")?;
    Ok([100.0 * worst / steady, line.value[centre]])
}

/// The time [s] and the pressure `Σ_j p_j W_ij V_j` [Pa] (0 where the probe's support holds
/// no particle) of every sample of the point probe `probe` of the run in `dir`.
fn point_pressure(dir: &Path, probe: &str) -> Result<(Vec<f64>, Vec<f64>)> {
    let path = dir.join("probes").join(format!("{probe}.csv"));
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().context("empty probe file")?.split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).with_context(|| format!("no column {name}"));
    let (ct, cp, cw, cs) = (col("time")?, col("p")?, col("weight")?, col("support_count")?);
    let (mut time, mut pressure) = (Vec::new(), Vec::new());
    for (n, row) in lines.enumerate() {
        let cells: Vec<f64> = row.split(',').map(|c| c.parse().unwrap_or(f64::NAN)).collect();
        if cells.len() != header.len() {
            bail!("{}: row {n} has {} cells, the header {}", path.display(), cells.len(), header.len());
        }
        time.push(cells[ct]);
        pressure.push(if cells[cs] > 0.0 { cells[cp] * cells[cw] } else { 0.0 });
    }
    Ok((time, pressure))
}

/// `[peak, peak_time, rms]` of a dam-break wall sensor against Buchner's record.
fn wall_pressure(dir: &Path, sensor: &str, rho0: f64) -> Result<[f64; 3]> {
    let (time, pressure) = point_pressure(dir, sensor)?;
    let scale = rho0 * dam_break::GRAVITY * dam_break::HEIGHT;
    let time: Vec<f64> = time.iter().map(|t| t * (dam_break::GRAVITY / dam_break::HEIGHT).sqrt()).collect();
    let pressure: Vec<f64> = pressure.iter().map(|p| p / scale).collect();
    let smooth = moving_average(&time, &pressure, dam_break::WINDOW)?;
    let (t_peak, p_peak) = dam_break::impact_of(&time, &smooth).map_or((f64::NAN, f64::NAN), |i| (i.time, i.peak));
    let experiment = dam_break::experiment()?;
    let record = if sensor == "p1" { &experiment.p1 } else { &experiment.p2 };
    Ok([p_peak, t_peak, dam_break::rms_against(&time, &smooth, record)])
}

/// `(|g|, H)` of a scene under gravity: the body force's magnitude and the height of its
/// fluid blocks along the last axis (from the lowest bottom to the highest top).
fn gravity_and_depth(scene: &Scene) -> Result<(f64, f64), String> {
    let g = scene.physics.body_force.as_ref().map(|f| f.iter().map(|c| c * c).sum::<f64>().sqrt()).unwrap_or(0.0);
    if g <= 0.0 {
        return Err("the metric needs a body force (gravity)".into());
    }
    let (bottom, top) = fluid_extent(scene)?;
    if top <= bottom {
        return Err("the metric needs fluid blocks of positive height".into());
    }
    Ok((g, top - bottom))
}

/// The lowest bottom and the highest top of the fluid blocks along the last axis.
fn fluid_extent(scene: &Scene) -> Result<(f64, f64), String> {
    let last = scene.dimension - 1;
    scene.fluid.blocks.iter().try_fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), block| {
        let (min, max) = block.bounds(scene.dimension).map_err(|e| e.to_string())?;
        Ok((lo.min(min[last]), hi.max(max[last])))
    })
}

/// `[hydrostatic_max_dev, hydrostatic_mean_dev, speed_over_sqrt_gh]` at the end of a run.
fn hydrostatic<const D: usize>(simulation: &Simulation<D>) -> Result<[f64; 3]> {
    let scene = &simulation.scene;
    let (g, depth) = gravity_and_depth(scene).map_err(anyhow::Error::msg)?;
    let (bottom, top) = fluid_extent(scene).map_err(anyhow::Error::msg)?;
    let rho0 = simulation.world.rho0;
    let p = &simulation.world.particles;
    let deviations: Vec<f64> = p
        .range(Kind::Fluid)
        .filter(|&i| p.position[i][D - 1] - bottom < 0.9 * depth)
        .map(|i| (p.pressure[i] - rho0 * g * (top - p.position[i][D - 1])) / (rho0 * g * depth))
        .collect();
    if deviations.is_empty() {
        bail!("no fluid particle below 0.9 H");
    }
    let max = deviations.iter().fold(0.0, |m: f64, d| m.max(d.abs()));
    let mean = deviations.iter().sum::<f64>() / deviations.len() as f64;
    Ok([max, mean, simulation.max_speed() / (g * depth).sqrt()])
}

/// `[nn_spread, nn_min_over_dx, nn_max_over_dx]`: nearest fluid neighbour of each fluid
/// particle (minimum image on periodic axes), from the run's neighbour list.
fn disorder<const D: usize>(simulation: &Simulation<D>) -> [f64; 3] {
    let world = &simulation.world;
    let p = &world.particles.position;
    let fluid = world.particles.range(Kind::Fluid);
    let n = world.neighbours.len().min(fluid.end);
    let nearest: Vec<f64> = (0..n)
        .filter_map(|i| {
            world
                .neighbours
                .of(i)
                .iter()
                .map(|&j| j as usize)
                .filter(|&j| j != i && j < fluid.end)
                .map(|j| world.domain.displacement(&p[i], &p[j]).norm())
                .min_by(f64::total_cmp)
        })
        .collect();
    let dx = simulation.scene.resolution.dx;
    if nearest.is_empty() {
        return [f64::NAN; 3];
    }
    let mean = nearest.iter().sum::<f64>() / nearest.len() as f64;
    let variance = nearest.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / nearest.len() as f64;
    let min = nearest.iter().copied().fold(f64::INFINITY, f64::min);
    let max = nearest.iter().copied().fold(0.0, f64::max);
    [variance.sqrt() / mean, min / dx, max / dx]
}
