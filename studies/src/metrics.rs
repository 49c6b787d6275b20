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
use exisph::particles::Kind;
use exisph::scene::{InitialVelocity, Probe, Scene};
use exisph::simulation::Simulation;
use exisph_analysis::signal::{moving_average, peak_in};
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
    /// and its time (`<sensor>_peak`, `<sensor>_peak_time`, for `t √(g/H)` in [2, 4]) and the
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
}

impl Metric {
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

/// `[peak, peak_time, rms]` of a dam-break wall sensor against Buchner's record.
fn wall_pressure(dir: &Path, sensor: &str, rho0: f64) -> Result<[f64; 3]> {
    let path = dir.join("probes").join(format!("{sensor}.csv"));
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().context("empty probe file")?.split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).with_context(|| format!("no column {name}"));
    let (ct, cp, cw, cs) = (col("time")?, col("p")?, col("weight")?, col("support_count")?);
    let (mut time, mut pressure) = (Vec::new(), Vec::new());
    let scale = rho0 * dam_break::GRAVITY * dam_break::HEIGHT;
    for (n, row) in lines.enumerate() {
        let cells: Vec<f64> = row.split(',').map(|c| c.parse().unwrap_or(f64::NAN)).collect();
        if cells.len() != header.len() {
            bail!("{}: row {n} has {} cells, the header {}", path.display(), cells.len(), header.len());
        }
        let value = if cells[cs] > 0.0 { cells[cp] * cells[cw] / scale } else { 0.0 };
        time.push(cells[ct] * (dam_break::GRAVITY / dam_break::HEIGHT).sqrt());
        pressure.push(value);
    }
    let smooth = moving_average(&time, &pressure, dam_break::WINDOW)?;
    let (from, to) = dam_break::IMPACT_WINDOW;
    let (t_peak, p_peak) = peak_in(&time, &smooth, from, to).unwrap_or((f64::NAN, f64::NAN));
    let experiment = dam_break::experiment()?;
    let record = if sensor == "p1" { &experiment.p1 } else { &experiment.p2 };
    Ok([p_peak, t_peak, dam_break::rms_against(&time, &smooth, record)])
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
