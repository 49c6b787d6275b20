//! `study cylinder`: flow past a circular cylinder (paper section 7.2) at Re = 10, 20, 40 and
//! 100: drag against the literature and the low-Re drag correlations (Tritton's raw points are
//! not available, see `studies/reference/README.md`), Cp(θ) and the separation angle at Re = 40,
//! the recirculation length at Re = 20 and 40, a velocity-field picture, the volume flux into
//! and out of the stream's periodic seam, and the wall time of each run.
//!
//! Measurements, all averaged over the last quarter of the run (the steady cases), with
//! `D` the diameter, `U` the stream speed of the damping zone and θ measured from the front
//! stagnation point:
//! - `Cd = 2 F_x / (ρ U² D)`, `Cl = 2 F_y / (ρ U² D)` with `F` the force of the ghost
//!   interaction ([`exisph::boundary::bodies::loads`]), every step; the damping zone's momentum input,
//!   which balances the drag in a steady state, is reported beside it as a check, with the
//!   rate of change of the fluid's momentum over the window (`Cd_momentum_change`, from `U_b`
//!   below) and what the balance leaves, `momentum_residual = Cd_damping_zone − Cd −
//!   Cd_momentum_change` (the operators conserve momentum, so it is the sampling's error);
//! - `Cp(θ) = (p − p_∞) / (½ ρ U²)` of the fluid particles within Δx of the surface in 5°
//!   bins (both sides folded), `p_∞` the mean pressure of the slab `x ∈ [x_min, x_min + D]`
//!   where the restored stream re-enters;
//! - the separation angle where the mean tangential velocity of those particles changes sign
//!   (linear between bin centres), quoted from the rear stagnation point as the reference is;
//! - the recirculation length `L/D`: from the rear of the cylinder to the first zero of the
//!   mean u on the wake centre line (line probe `wake_centreline`);
//! - the volume flux `Q = Σ V u_x / (4 Δx)` of the particles within 2 Δx of a section, at
//!   `x_min + D` (inflow) and `3 Δx` before the damping zone (outflow); `U H` if mass is
//!   conserved through the domain;
//! - the bulk velocity `U_b = Σ m u_x / Σ m` of the whole fluid [m/s]: in a periodic channel
//!   the volume flux is the same through every section, so `U_b` is the mean stream speed
//!   the cylinder sees (the flux through the blocked section is carried by `H − D`); the
//!   drag referred to it, `Cd_bulk = Cd (U/U_b)²`, is reported beside `Cd`;
//! - at the end, the empty cells of a 2Δx grid over the wake `x ∈ [x_c + R, x_c + R + 4D]`,
//!   `|y − y_c| < 1.5 D` (holes), and the particles put back out of the cylinder over the run
//!   (a particle left inside would have stopped the run).

use crate::common::{read_line_samples, read_reference, read_reference_text, run_scene, scene, SceneSets};
use crate::CommonArgs;
use anyhow::{bail, Context, Result};
use exisph::boundary::bodies::Shape;
use exisph::config::{Block, Probe, Scene};
use exisph::output::probes::ProbeSet;
use exisph::particles::Kind;
use exisph::runner::Observer;
use exisph::simulation::{Simulation, StepInfo};
use exisph_analysis::plot::{line_plot, scatter_plot, LinePlotOptions, ScatterPlotOptions, XySeries};
use exisph_analysis::signal::moving_average;
use exisph_analysis::table::{Cell, Table};
use std::f64::consts::PI;
use std::fmt::Write as _;

/// Options of `study cylinder`.
#[derive(clap::Args, Debug, Clone)]
pub struct CylinderArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Only these Reynolds numbers (default all).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub re: Vec<Reynolds>,
    /// Run the larger-domain scenes `cylinder_re<Re>_large.toml` (where there is one) instead,
    /// as `re<Re>_large`: the check that the result does not move when the domain grows.
    #[arg(long)]
    pub large_domain: bool,
    /// The domain height H [m] instead of the scene's, the cylinder and the wake probe kept at
    /// mid-height (the blockage sweep: D/H).
    #[arg(long)]
    pub height: Option<f64>,
    /// The cylinder's distance from the inflow end x_min [m] instead of the scene's: the domain,
    /// the cylinder, the wake probe and the damping zone move downstream by the change (the
    /// upstream-length check).
    #[arg(long)]
    pub upstream: Option<f64>,
    #[command(flatten)]
    pub sets: SceneSets,
    /// Run nothing: recompute the recirculation lengths from the wake probes of the runs these
    /// options name, already under `--results`, into `wake_lengths.{csv,md}` (the forces are
    /// recorded during a run, so the rest of the table needs the run).
    #[arg(long)]
    pub analyse_only: bool,
}

/// `--re`: the Reynolds numbers of the cylinder scenes.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reynolds {
    #[value(name = "10")]
    Re10,
    #[value(name = "20")]
    Re20,
    #[value(name = "40")]
    Re40,
    #[value(name = "100")]
    Re100,
}

impl Reynolds {
    /// The Reynolds number.
    pub fn number(self) -> u32 {
        match self {
            Reynolds::Re10 => 10,
            Reynolds::Re20 => 20,
            Reynolds::Re40 => 40,
            Reynolds::Re100 => 100,
        }
    }
}

/// `--analyse-only`: the recirculation length of each earlier run found under the results,
/// written to `wake_lengths.{csv,md}` beside the study's table.
fn wake_lengths_of_earlier_runs(args: &CylinderArgs, cases: &[u32]) -> Result<()> {
    let literature = read_reference_text("cylinder_steady_re20_re40_literature.csv", &["source", "Re", "L_over_D"])?;
    let mut table = Table::new(["Re", "t_from", "t_end", "L_over_D", "L_over_D_Wu2009", "dev_pct"]);
    for &re in cases {
        let run_dir = args.common.results.join("cylinder").join(case_label(args, re)?);
        let Ok(s) = Scene::from_file(&run_dir.join("scene.toml")) else { continue };
        let recorder = Recorder::new(&s)?;
        let (diameter, rear) = (2.0 * recorder.radius, recorder.centre[0] + recorder.radius);
        let wake = wake_length(&run_dir, recorder.average_from, rear, diameter)?;
        println!("Re {re}: L/D {wake:?} (mean u over t ≥ {:.2} of {})", recorder.average_from, run_dir.display());
        let wu = literature
            .iter()
            .find(|row| row[0] == "Wu2009" && row[1].parse::<f64>().ok() == Some(re as f64))
            .and_then(|row| row[2].parse::<f64>().ok());
        table.push_row(vec![
            Cell::Int(re as i64),
            Cell::fixed(recorder.average_from, 2),
            Cell::fixed(s.time.end, 2),
            Cell::opt(wake, |v| Cell::fixed(v, 3)),
            Cell::opt(wu, |v| Cell::fixed(v, 2)),
            Cell::opt(wake.zip(wu), |(l, r)| Cell::fixed(100.0 * (l / r - 1.0), 1)),
        ])?;
    }
    let dir = args.common.results.join("cylinder");
    table.write_csv(dir.join("wake_lengths.csv"))?;
    table.write_markdown(dir.join("wake_lengths.md"))?;
    Ok(())
}

/// The cylinder issue's steady drag target: at Re 20 and 40, Cd within 5 % of Wu & Shu
/// (2009), judged from the resolution it was set for (D/Δx = 30, the study's own; the quick
/// study's D/15 has none).
const STEADY_DRAG_TARGET_RE: [u32; 2] = [20, 40];
const STEADY_DRAG_TARGET_PERCENT: f64 = 5.0;
const STEADY_DRAG_TARGET_D_OVER_DX: f64 = 30.0;

const BIN_DEGREES: f64 = 5.0;
const BINS: usize = (180.0 / BIN_DEGREES) as usize;

/// What the recorder gathers from one run.
struct Recorder {
    centre: [f64; 2],
    radius: f64,
    dx: f64,
    speed: f64,
    density: f64,
    x_min: f64,
    outflow_x: f64,
    average_from: f64,
    /// `(t, Fp_x, Fp_y, Fv_x, Fv_y, damping_x, U_b)`.
    forces: Vec<[f64; 7]>,
    /// The fluid's mass [kg/m] (constant: the stream is periodic).
    fluid_mass: f64,
    /// Per θ bin: Σ Cp, Σ u_t, count.
    cp_sum: Vec<f64>,
    ut_sum: Vec<f64>,
    bin_count: Vec<f64>,
    flux: Vec<(f64, f64, f64)>,
}

impl Recorder {
    fn new(simulation_scene: &Scene) -> Result<Self> {
        let Some(exisph::boundary::bodies::BodySpec::Circle { centre, radius, .. }) = simulation_scene.bodies.first()
        else {
            bail!("the cylinder scene has no circle body");
        };
        let zone = simulation_scene.damping_zone.as_ref().context("the cylinder scene has no damping zone")?;
        let dx = simulation_scene.resolution.dx;
        Ok(Recorder {
            centre: [centre[0], centre[1]],
            radius: *radius,
            dx,
            speed: zone.velocity[0],
            density: simulation_scene.fluid.density,
            x_min: simulation_scene.domain.min[0],
            outflow_x: zone.from - 3.0 * dx,
            average_from: 0.75 * simulation_scene.time.end,
            forces: Vec::new(),
            fluid_mass: 0.0,
            cp_sum: vec![0.0; BINS],
            ut_sum: vec![0.0; BINS],
            bin_count: vec![0.0; BINS],
            flux: Vec::new(),
        })
    }

    /// `½ ρ U² D` [N/m].
    fn dynamic_force(&self) -> f64 {
        0.5 * self.density * self.speed * self.speed * 2.0 * self.radius
    }

    fn averaged<'a>(&'a self) -> impl Iterator<Item = &'a [f64; 7]> + 'a {
        self.forces.iter().filter(move |f| f[0] >= self.average_from)
    }

    /// Mean of column `c` of the force record over the averaging window.
    fn mean(&self, c: usize) -> f64 {
        let (sum, n) = self.averaged().fold((0.0, 0usize), |(s, n), f| (s + f[c], n + 1));
        sum / n.max(1) as f64
    }

    /// [`Recorder::mean`] of a force column over `½ρU²D`.
    fn mean_coefficient(&self, c: usize) -> f64 {
        self.mean(c) / self.dynamic_force()
    }

    /// The rate of change of the fluid's stream-wise momentum over the averaging window, over
    /// `½ρU²D`: in a steady flow the damping zone's input equals the body's drag, and otherwise
    /// `Cd_damping_zone = Cd + this`. With the symmetric pressure gradient (eq 8) the operators
    /// conserve momentum and what is left is the sampling's error; with the difference form it
    /// is also the form's non-conservation.
    fn momentum_change_coefficient(&self) -> f64 {
        let mut window = self.averaged();
        let Some(first) = window.next() else { return f64::NAN };
        let Some(last) = window.last() else { return f64::NAN };
        self.fluid_mass * (last[6] - first[6]) / (last[0] - first[0]) / self.dynamic_force()
    }

    /// Half the peak-to-peak total lift coefficient over the averaging window.
    fn lift_amplitude(&self) -> f64 {
        let (lo, hi) = self
            .averaged()
            .map(|f| (f[2] + f[4]) / self.dynamic_force())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), c| (lo.min(c), hi.max(c)));
        0.5 * (hi - lo)
    }

    /// The Strouhal number `f D / U` of the lift over the averaging window: the lift
    /// coefficient smoothed by a centred running mean over `0.5 D/U` (the step-to-step noise;
    /// [`moving_average`]), then its up-crossings of `+A/2` after a visit below `−A/2` counted
    /// (`A` the smoothed amplitude about the mean). `None` for a steady wake (smoothed amplitude
    /// under 0.05), an empty window or fewer than three up-crossings in the window; a record
    /// whose times are not ascending is an error.
    fn strouhal(&self) -> Result<Option<f64>> {
        let (times, lift): (Vec<f64>, Vec<f64>) =
            self.averaged().map(|f| (f[0], (f[2] + f[4]) / self.dynamic_force())).unzip();
        if times.is_empty() {
            return Ok(None);
        }
        let window = 0.5 * 2.0 * self.radius / self.speed;
        let smoothed: Vec<(f64, f64)> =
            times.iter().copied().zip(moving_average(&times, &lift, window).context("smoothing the lift")?).collect();
        let mean = smoothed.iter().map(|s| s.1).sum::<f64>() / smoothed.len().max(1) as f64;
        let amplitude = smoothed.iter().map(|s| (s.1 - mean).abs()).fold(0.0, f64::max);
        if amplitude < 0.05 {
            return Ok(None);
        }
        let mut below = false;
        let mut crossings = Vec::new();
        for &(t, c) in &smoothed {
            if c - mean < -0.5 * amplitude {
                below = true;
            } else if below && c - mean > 0.5 * amplitude {
                below = false;
                crossings.push(t);
            }
        }
        let (Some(first), Some(last)) = (crossings.first(), crossings.last()) else { return Ok(None) };
        Ok((crossings.len() >= 3)
            .then(|| (crossings.len() - 1) as f64 * 2.0 * self.radius / (self.speed * (last - first))))
    }

    fn cp(&self) -> Vec<(f64, f64)> {
        (0..BINS)
            .filter(|&b| self.bin_count[b] > 0.0)
            .map(|b| ((b as f64 + 0.5) * BIN_DEGREES, self.cp_sum[b] / self.bin_count[b]))
            .collect()
    }

    /// The separation angle from the front stagnation point [°]: the first sign change of the
    /// mean tangential velocity from + to − after the front, if any.
    fn separation_from_front(&self) -> Option<f64> {
        let ut: Vec<(f64, f64)> = (0..BINS)
            .filter(|&b| self.bin_count[b] > 0.0)
            .map(|b| ((b as f64 + 0.5) * BIN_DEGREES, self.ut_sum[b] / self.bin_count[b]))
            .collect();
        ut.windows(2).find(|w| w[0].1 > 0.0 && w[1].1 <= 0.0).map(|w| {
            let ((a, ua), (b, ub)) = (w[0], w[1]);
            a + (b - a) * ua / (ua - ub)
        })
    }
}

impl Observer<2> for Recorder {
    fn step(&mut self, simulation: &Simulation<2>, info: &StepInfo) {
        if let Some(load) = simulation.loads.first() {
            let damping = simulation.damping_force[0];
            let p = &simulation.world.particles;
            let (momentum, mass) =
                p.range(Kind::Fluid).fold((0.0, 0.0), |(q, m), i| (q + p.mass[i] * p.velocity[i][0], m + p.mass[i]));
            self.forces.push([
                info.time,
                load.pressure[0],
                load.pressure[1],
                load.viscous[0],
                load.viscous[1],
                damping,
                momentum / mass,
            ]);
            self.fluid_mass = mass;
        }
    }

    fn sample(&mut self, simulation: &Simulation<2>, _probes: &ProbeSet<2>) {
        if simulation.time < self.average_from {
            return;
        }
        let p = &simulation.world.particles;
        let fluid = p.range(Kind::Fluid);
        let (c, r, dx) = (self.centre, self.radius, self.dx);
        let (mut inflow_p, mut inflow_n) = (0.0f64, 0.0f64);
        let (mut q_in, mut q_out) = (0.0, 0.0);
        for i in fluid.clone() {
            let x = p.position[i];
            if x[0] >= self.x_min && x[0] < self.x_min + 2.0 * r {
                inflow_p += p.pressure[i];
                inflow_n += 1.0;
            }
            if (x[0] - (self.x_min + 2.0 * r)).abs() < 2.0 * dx {
                q_in += p.volume[i] * p.velocity[i][0] / (4.0 * dx);
            }
            if (x[0] - self.outflow_x).abs() < 2.0 * dx {
                q_out += p.volume[i] * p.velocity[i][0] / (4.0 * dx);
            }
        }
        self.flux.push((simulation.time, q_in, q_out));
        let p_inf = inflow_p / inflow_n.max(1.0);
        let half_rho_u2 = 0.5 * self.density * self.speed * self.speed;
        for i in fluid {
            let (dx_c, dy_c) = (p.position[i][0] - c[0], p.position[i][1] - c[1]);
            let phi = (dx_c * dx_c + dy_c * dy_c).sqrt() - r;
            if phi > dx {
                continue;
            }
            let theta = dy_c.abs().atan2(-dx_c);
            let side = if dy_c >= 0.0 { 1.0 } else { -1.0 };
            let tangent = [theta.sin(), side * theta.cos()];
            let u = p.velocity[i];
            let b = ((theta.to_degrees() / BIN_DEGREES) as usize).min(BINS - 1);
            self.cp_sum[b] += (p.pressure[i] - p_inf) / half_rho_u2;
            self.ut_sum[b] += u[0] * tangent[0] + u[1] * tangent[1];
            self.bin_count[b] += 1.0;
        }
    }
}

/// The scene and literature values for one Reynolds number.
struct Measured {
    reynolds: u32,
    /// The run's directory name ([`case_label`]).
    label: String,
    /// Diameter D, particle spacing Δx and domain height H [m].
    diameter: f64,
    /// The stream speed U of the damping zone [m/s].
    speed: f64,
    dx: f64,
    height: f64,
    particles: usize,
    end: f64,
    steps: u64,
    wall: f64,
    cd: f64,
    cd_pressure: f64,
    cd_viscous: f64,
    cd_damping: f64,
    /// [`Recorder::momentum_change_coefficient`].
    cd_momentum_change: f64,
    /// Mean `U_b` over the averaging window [m/s].
    bulk_velocity: f64,
    cl_amplitude: f64,
    /// [`Recorder::strouhal`].
    strouhal: Option<f64>,
    wake: Option<f64>,
    separation_from_rear: Option<f64>,
    q_in: f64,
    q_out: f64,
    cp: Vec<(f64, f64)>,
    /// Empty 2Δx cells in the wake at the end, of how many.
    holes: (usize, usize),
    put_backs: u64,
}

/// The empty cells of a 2Δx grid over the wake at the end of the run, and the cells counted.
fn wake_holes(simulation: &Simulation<2>, recorder: &Recorder) -> (usize, usize) {
    let (c, r, cell) = (recorder.centre, recorder.radius, 2.0 * recorder.dx);
    let (nx, ny) = ((4.0 * 2.0 * r / cell).round() as usize, (3.0 * 2.0 * r / cell).round() as usize);
    let (x0, y0) = (c[0] + r, c[1] - 1.5 * 2.0 * r);
    let mut count = vec![0usize; nx * ny];
    let p = &simulation.world.particles;
    for i in p.range(Kind::Fluid) {
        let (x, y) = ((p.position[i][0] - x0) / cell, (p.position[i][1] - y0) / cell);
        if x >= 0.0 && y >= 0.0 && (x as usize) < nx && (y as usize) < ny {
            count[x as usize * ny + y as usize] += 1;
        }
    }
    let fluid_cells: Vec<usize> = (0..nx * ny)
        .filter(|k| {
            let (x, y) = (x0 + (k / ny) as f64 * cell + 0.5 * cell, y0 + (k % ny) as f64 * cell + 0.5 * cell);
            (x - c[0]).hypot(y - c[1]) > r + cell
        })
        .collect();
    (fluid_cells.iter().filter(|&&k| count[k] == 0).count(), fluid_cells.len())
}

/// The closure of the recirculation bubble on the wake centre line — the last zero of the
/// mean u from negative to positive (the first one can be noise at the surface, where u ≈ 0)
/// — as a length from the cylinder's rear over D (0 when u is nowhere negative). A probe
/// point with no particle in its support (NaN) is left out of its mean.
fn wake_length(dir: &std::path::Path, from: f64, rear: f64, diameter: f64) -> Result<Option<f64>> {
    let samples = read_line_samples(&dir.join("probes/wake_centreline.csv"), 0, 0)?;
    let window: Vec<_> = samples.iter().filter(|(t, _)| *t >= from).collect();
    let Some((_, first)) = window.first() else { return Ok(None) };
    let n = first.coordinate.len();
    let mean: Vec<f64> = (0..n)
        .map(|k| {
            let finite: Vec<f64> = window.iter().map(|(_, l)| l.value[k]).filter(|u| u.is_finite()).collect();
            finite.iter().sum::<f64>() / finite.len() as f64
        })
        .collect();
    let x = &first.coordinate;
    if mean.iter().all(|&u| u >= 0.0) {
        return Ok(Some(0.0));
    }
    Ok((1..n).rev().find(|&k| mean[k - 1] < 0.0 && mean[k] >= 0.0).map(|k| {
        let zero = x[k - 1] + (x[k] - x[k - 1]) * (-mean[k - 1]) / (mean[k] - mean[k - 1]);
        (zero - rear) / diameter
    }))
}

/// The scene file of one Reynolds number.
fn scene_name(args: &CylinderArgs, reynolds: u32) -> String {
    format!("cylinder_re{reynolds}{}.toml", if args.large_domain { "_large" } else { "" })
}

/// The scene of one Reynolds number with the command line's overrides applied (and checked).
fn case_scene(args: &CylinderArgs, reynolds: u32) -> Result<Scene> {
    let mut s = scene(&scene_name(args, reynolds))?;
    if let Some(height) = args.height {
        // Every y coordinate of the cylinder scenes moves with the mid-height.
        let (bottom, middle) = (s.domain.min[1], 0.5 * (s.domain.min[1] + s.domain.max[1]));
        let shift = bottom + 0.5 * height - middle;
        extend_and_move_body(&mut s, 1, bottom + height, shift)?;
    }
    if let Some(upstream) = args.upstream {
        let Some(centre) = s.bodies.first().map(|body| body.centre()[0]) else {
            bail!("the cylinder scene has no body")
        };
        let shift = upstream - (centre - s.domain.min[0]);
        let end = s.domain.max[0] + shift;
        extend_and_move_body(&mut s, 0, end, shift)?;
        if let Some(zone) = &mut s.damping_zone {
            zone.from += shift;
            zone.to += shift;
        }
    }
    if args.common.quick {
        // Half the resolution and at most 2 s: about a minute on 2 threads (at the scene's own
        // Δx the quick Re = 40 run took 313 s for 560,867 particles).
        s.resolution.dx *= 2.0;
        s.time.end = s.time.end.min(2.0);
    }
    s.validate().context("the scene with the command line's overrides")?;
    args.sets.apply(&s)
}

/// Sets the domain's (and the fluid blocks') upper end along `axis` to `end` [m], and moves the
/// bodies and the probes by `shift` [m] along it.
fn extend_and_move_body(s: &mut Scene, axis: usize, end: f64, shift: f64) -> Result<()> {
    s.domain.max[axis] = end;
    for block in &mut s.fluid.blocks {
        let Block::Box { max, .. } = block else {
            bail!("the cylinder's domain is stretched with its fluid, which must be boxes");
        };
        max[axis] = end;
    }
    for body in &mut s.bodies {
        body.translate(axis, shift);
    }
    move_probes(&mut s.output.probes, axis, shift);
    Ok(())
}

/// Moves every probe by `shift` [m] along `axis`.
fn move_probes(probes: &mut [Probe], axis: usize, shift: f64) {
    for probe in probes {
        match probe {
            Probe::Point { position, .. } => position[axis] += shift,
            Probe::Line { from, to, .. } => {
                from[axis] += shift;
                to[axis] += shift;
            }
        }
    }
}

/// One `_<key><value>` per command-line override that changes the flow (so the runs of a
/// sweep keep their own directories and tables); empty without overrides.
fn override_suffix(args: &CylinderArgs) -> Result<String> {
    let mut suffix = String::new();
    for (key, value) in [("H", args.height), ("up", args.upstream)] {
        if let Some(v) = value {
            let _ = write!(suffix, "_{key}{v}");
        }
    }
    Ok(suffix + &args.sets.label()?)
}

/// The run's label: `re<Re>`, then `_large`, then the [`override_suffix`].
fn case_label(args: &CylinderArgs, reynolds: u32) -> Result<String> {
    Ok(format!("re{reynolds}{}{}", if args.large_domain { "_large" } else { "" }, override_suffix(args)?))
}

fn run_case(args: &CylinderArgs, reynolds: u32) -> Result<Measured> {
    let dir = args.common.results.join("cylinder");
    let s = case_scene(args, reynolds)?;
    let mut recorder = Recorder::new(&s)?;
    let label = case_label(args, reynolds)?;
    let run_dir = dir.join(&label);
    let outcome = run_scene::<2>(&s, &run_dir, &label, &mut recorder)?;
    let (diameter, rear) = (2.0 * recorder.radius, recorder.centre[0] + recorder.radius);
    let wake = wake_length(&run_dir, recorder.average_from, rear, diameter)?;
    let mut csv = String::from("time,cd_pressure,cl_pressure,cd_viscous,cl_viscous,cd_damping_zone,u_bulk\n");
    let scale = recorder.dynamic_force();
    for f in &recorder.forces {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{},{}",
            f[0],
            f[1] / scale,
            f[2] / scale,
            f[3] / scale,
            f[4] / scale,
            f[5] / scale,
            f[6]
        );
    }
    std::fs::write(run_dir.join("force_coefficients.csv"), csv)?;
    let times: Vec<f64> = recorder.forces.iter().map(|f| f[0]).collect();
    let cd: Vec<f64> = recorder.forces.iter().map(|f| (f[1] + f[3]) / scale).collect();
    let cl: Vec<f64> = recorder.forces.iter().map(|f| (f[2] + f[4]) / scale).collect();
    line_plot(
        dir.join("plots"),
        &format!("{label}_force_coefficients"),
        &[XySeries::new("Cd", times.clone(), cd), XySeries::new("Cl", times, cl)],
        &[],
        &LinePlotOptions::new(format!("Cylinder Re = {reynolds}: force coefficients"), "t U / D", "coefficient"),
    )?;
    if reynolds == 40 {
        velocity_picture(&dir, &label, &outcome.simulation, &recorder)?;
    }
    let n_flux = recorder.flux.len().max(1) as f64;
    let q_in = recorder.flux.iter().map(|f| f.1).sum::<f64>() / n_flux;
    let q_out = recorder.flux.iter().map(|f| f.2).sum::<f64>() / n_flux;
    let (cd_pressure, cd_viscous) = (recorder.mean_coefficient(1), recorder.mean_coefficient(3));
    Ok(Measured {
        reynolds,
        diameter,
        speed: recorder.speed,
        dx: s.resolution.dx,
        height: s.domain.max[1] - s.domain.min[1],
        label,
        particles: outcome.summary.particles,
        end: outcome.summary.simulated_time,
        steps: outcome.summary.steps,
        wall: outcome.summary.wall_seconds,
        cd: cd_pressure + cd_viscous,
        cd_pressure,
        cd_viscous,
        cd_damping: recorder.mean_coefficient(5),
        cd_momentum_change: recorder.momentum_change_coefficient(),
        bulk_velocity: recorder.mean(6),
        cl_amplitude: recorder.lift_amplitude(),
        strouhal: recorder.strouhal()?,
        wake,
        separation_from_rear: recorder.separation_from_front().map(|front| 180.0 - front),
        q_in,
        q_out,
        cp: recorder.cp(),
        holes: wake_holes(&outcome.simulation, &recorder),
        put_backs: outcome.simulation.world.wall_put_backs,
    })
}

/// The fluid around the cylinder at the end of the run, coloured by u/U in bands.
fn velocity_picture(dir: &std::path::Path, label: &str, simulation: &Simulation<2>, recorder: &Recorder) -> Result<()> {
    let p = &simulation.world.particles;
    let c = recorder.centre;
    let bands = [-1.0, 0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 10.0];
    let colors =
        [[40, 40, 160], [60, 120, 220], [90, 190, 230], [120, 210, 140], [230, 220, 90], [240, 150, 60], [200, 40, 40]];
    let mut groups: Vec<XySeries> = (0..bands.len() - 1)
        .map(|k| {
            let label = if k == 0 {
                "u/U < 0".to_string()
            } else if k == bands.len() - 2 {
                format!("u/U ≥ {}", bands[k])
            } else {
                format!("{} ≤ u/U < {}", bands[k], bands[k + 1])
            };
            XySeries::new(label, Vec::new(), Vec::new())
        })
        .collect();
    for i in p.range(Kind::Fluid) {
        let x = p.position[i];
        if x[0] < c[0] - 2.0 || x[0] > c[0] + 6.0 || (x[1] - c[1]).abs() > 2.5 {
            continue;
        }
        let u = p.velocity[i][0] / recorder.speed;
        let k =
            bands.windows(2).position(|w| u >= w[0] && u < w[1]).unwrap_or(if u < 0.0 { 0 } else { bands.len() - 2 });
        groups[k].x.push(x[0]);
        groups[k].y.push(x[1]);
    }
    let shape = Shape::Ball { centre: nalgebra::Vector2::new(c[0], c[1]), radius: recorder.radius };
    let outline: Vec<(f64, f64)> = (0..=180)
        .map(|k| {
            let a = 2.0 * PI * k as f64 / 180.0;
            (shape.centre()[0] + recorder.radius * a.cos(), shape.centre()[1] + recorder.radius * a.sin())
        })
        .collect();
    let mut all_colors = colors.to_vec();
    all_colors.push([0, 0, 0]);
    groups.push(XySeries::from_points("cylinder surface", &outline));
    scatter_plot(
        dir.join("plots"),
        &format!("{label}_velocity_field"),
        &groups,
        &ScatterPlotOptions::new(
            format!("Cylinder Re = 40, t = {:.1}: particles coloured by u/U", simulation.time),
            "x / D",
            "y / D",
        )
        .radius(1.2)
        .equal_aspect(true)
        .colors(&all_colors)
        .size(1400, 900),
    )?;
    Ok(())
}

pub fn run(args: &CylinderArgs) -> Result<()> {
    let dir = args.common.results.join("cylinder");
    // The cases the issue judges most closely first.
    let all = if args.common.quick { vec![40] } else { vec![40, 20, 10, 100] };
    let cases: Vec<u32> = all
        .iter()
        .copied()
        .filter(|re| args.re.is_empty() || args.re.iter().any(|only| only.number() == *re))
        .collect();
    if cases.is_empty() {
        bail!("`--re` selects no case: this run has Re = {all:?}");
    }
    if args.analyse_only {
        return wake_lengths_of_earlier_runs(args, &cases);
    }
    let correlations = read_reference("cylinder_drag_low_re_correlations.csv", &["Re", "Cd_White", "Cd_SB"])?;
    let literature = read_reference_text(
        "cylinder_steady_re20_re40_literature.csv",
        &["source", "Re", "Cd", "L_over_D", "theta_sep_deg"],
    )?;
    let lit = |re: u32, column: usize| -> Vec<(String, f64)> {
        literature
            .iter()
            .filter(|row| row[1].parse::<f64>().ok() == Some(re as f64))
            .filter_map(|row| row[column].parse::<f64>().ok().map(|v| (row[0].clone(), v)))
            .collect()
    };
    let sucker_brauer = |re: f64| correlations[0].iter().position(|r| *r == re).map(|k| correlations[2][k]);
    let mut table = Table::new([
        "Re",
        "run",
        "D_over_dx",
        "H_over_D",
        "particles",
        "t_end",
        "steps",
        "wall_s",
        "Cd",
        "Cd_pressure",
        "Cd_viscous",
        "Cd_damping_zone",
        "Cd_momentum_change",
        "momentum_residual",
        "U_bulk",
        "Cd_bulk",
        "Cd_Wu2009",
        "dev_vs_Wu2009_pct",
        "abs_dev_vs_Wu2009_pct",
        "target_abs_dev_vs_Wu2009_pct",
        "Cd_Sucker_Brauer",
        "dev_vs_SB_pct",
        "Cl_amplitude",
        "St",
        "L_over_D",
        "L_over_D_Wu2009",
        "theta_sep_from_rear_deg",
        "theta_sep_Dennis1970",
        "Q_in",
        "Q_out",
        "empty_2dx_wake_cells",
        "wake_cells",
        "put_backs",
    ]);
    let mut measured = Vec::new();
    let mut failed = Vec::new();
    for &re in &cases {
        let m = match run_case(args, re) {
            Ok(m) => m,
            Err(e) => {
                println!("Re {re}: {e:#}");
                failed.push(format!("Re {re}: {e:#}"));
                continue;
            }
        };
        let wu = lit(re, 2).into_iter().find(|(s, _)| s == "Wu2009").map(|(_, v)| v);
        let wu_wake = lit(re, 3).into_iter().find(|(s, _)| s == "Wu2009").map(|(_, v)| v);
        let dennis_sep = lit(re, 4).into_iter().find(|(s, _)| s == "Dennis1970").map(|(_, v)| v);
        let sb = sucker_brauer(re as f64);
        let deviation = |reference: Option<f64>| Cell::opt(reference, |r| Cell::fixed(100.0 * (m.cd / r - 1.0), 1));
        table.push_row(vec![
            Cell::Int(re as i64),
            Cell::Text(m.label.clone()),
            Cell::fixed(m.diameter / m.dx, 0),
            Cell::fixed(m.height / m.diameter, 0),
            Cell::Int(m.particles as i64),
            Cell::fixed(m.end, 1),
            Cell::Int(m.steps as i64),
            Cell::fixed(m.wall, 0),
            Cell::fixed(m.cd, 3),
            Cell::fixed(m.cd_pressure, 3),
            Cell::fixed(m.cd_viscous, 3),
            Cell::fixed(m.cd_damping, 3),
            Cell::fixed(m.cd_momentum_change, 3),
            Cell::fixed(m.cd_damping - m.cd - m.cd_momentum_change, 3),
            Cell::fixed(m.bulk_velocity, 4),
            Cell::fixed(m.cd * (m.speed / m.bulk_velocity).powi(2), 3),
            Cell::opt(wu, |v| Cell::fixed(v, 3)),
            deviation(wu),
            Cell::opt(wu, |r| Cell::fixed((100.0 * (m.cd / r - 1.0)).abs(), 1)),
            if STEADY_DRAG_TARGET_RE.contains(&re)
                && wu.is_some()
                && (m.diameter / m.dx).round() >= STEADY_DRAG_TARGET_D_OVER_DX
            {
                Cell::fixed(STEADY_DRAG_TARGET_PERCENT, 0)
            } else {
                Cell::Empty
            },
            Cell::opt(sb, |v| Cell::fixed(v, 3)),
            deviation(sb),
            Cell::fixed(m.cl_amplitude, 3),
            Cell::opt(m.strouhal, |v| Cell::fixed(v, 3)),
            Cell::opt(m.wake, |v| Cell::fixed(v, 2)),
            Cell::opt(wu_wake, |v| Cell::fixed(v, 2)),
            Cell::opt(m.separation_from_rear, |v| Cell::fixed(v, 1)),
            Cell::opt(dennis_sep, |v| Cell::fixed(v, 1)),
            Cell::fixed(m.q_in, 3),
            Cell::fixed(m.q_out, 3),
            Cell::Int(m.holes.0 as i64),
            Cell::Int(m.holes.1 as i64),
            Cell::Int(m.put_backs as i64),
        ])?;
        let or_none = |v: Option<f64>, digits: usize| v.map_or_else(|| "none".to_string(), |v| format!("{v:.digits$}"));
        println!(
            "Re {re}: Cd {:.3} (pressure {:.3}, viscous {:.3}; damping zone {:.3}, fluid momentum's change {:.3}), L/D {}, separation {}° from the rear, Q in {:.3} out {:.3}, {} of {} wake cells empty, {} put back",
            m.cd, m.cd_pressure, m.cd_viscous, m.cd_damping, m.cd_momentum_change, or_none(m.wake, 2), or_none(m.separation_from_rear, 1), m.q_in, m.q_out, m.holes.0, m.holes.1, m.put_backs
        );
        if re == 40 {
            let mut csv = String::from("theta_from_front_deg,cp\n");
            for (theta, cp) in &m.cp {
                let _ = writeln!(csv, "{theta},{cp}");
            }
            std::fs::write(dir.join(&m.label).join("pressure_coefficient.csv"), csv)?;
            line_plot(
                dir.join("plots"),
                &format!("{}_pressure_coefficient", m.label),
                &[XySeries::from_points(format!("explicit ISPH, D/Δx = {:.0}", m.diameter / m.dx), &m.cp)],
                &[],
                &LinePlotOptions::new(
                    "Cylinder Re = 40: pressure coefficient on the surface",
                    "θ from the front stagnation point [°]",
                    "Cp",
                ),
            )?;
        }
        measured.push(m);
    }
    let tag = if args.large_domain {
        "large_domain".to_string()
    } else if args.common.quick {
        "quick".to_string()
    } else {
        let chosen: Vec<String> = args.re.iter().map(|r| format!("re{}", r.number())).collect();
        if chosen.is_empty() {
            "all".into()
        } else {
            chosen.join("_")
        }
    };
    // A run with overrides is one point of a sweep: its own table only, not the study's
    // table and drag curve.
    let suffix = override_suffix(args)?;
    let names = if suffix.is_empty() { vec!["table".to_string()] } else { Vec::new() };
    for name in names.into_iter().chain(std::iter::once(format!("table_{tag}{suffix}"))) {
        table.write_csv(dir.join(format!("{name}.csv")))?;
        table.write_markdown(dir.join(format!("{name}.md")))?;
    }
    if !suffix.is_empty() {
        println!("wrote {}", dir.display());
        return if failed.is_empty() {
            Ok(())
        } else {
            bail!("{} case(s) failed: {}", failed.len(), failed.join("; "))
        };
    }
    let mut sph: Vec<(f64, f64)> = measured.iter().map(|m| (m.reynolds as f64, m.cd)).collect();
    sph.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut references = vec![
        XySeries::new(
            "White's fit 1 + 10 Re^(-2/3) (a correlation, not Tritton's raw points)",
            correlations[0].clone(),
            correlations[1].clone(),
        ),
        XySeries::new("Sucker & Brauer correlation (White 1991)", correlations[0].clone(), correlations[2].clone()),
    ];
    for source in ["Wu2009", "Dennis1970", "Fornberg1980"] {
        let points: Vec<(f64, f64)> = literature
            .iter()
            .filter(|row| row[0] == source)
            .filter_map(|row| Some((row[1].parse().ok()?, row[2].parse().ok()?)))
            .collect();
        references.push(XySeries::from_points(format!("{source} (numerical)"), &points));
    }
    for r in &mut references {
        let keep: Vec<usize> = (0..r.x.len()).filter(|&k| r.x[k] >= 5.0 && r.x[k] <= 110.0).collect();
        r.x = keep.iter().map(|&k| r.x[k]).collect();
        r.y = keep.iter().map(|&k| r.y[k]).collect();
    }
    line_plot(
        dir.join("plots"),
        "drag_curve",
        &[XySeries::from_points("explicit ISPH (this code)", &sph)],
        &references,
        &LinePlotOptions::new(
            "Cylinder drag: Tritton's raw points unavailable, correlations fitted to data incl. his",
            "Re",
            "Cd",
        ),
    )?;
    println!("wrote {}", dir.display());
    if !failed.is_empty() {
        bail!("{} case(s) failed: {}", failed.len(), failed.join("; "));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Re = 100 scene's recorder run to t = 100 (averaging over t = 75–100, four shedding
    /// cycles) with a lift record `cl(t)` in coefficient units, sampled every 0.013 s (the
    /// scene's step).
    fn recorder_with_lift(cl: impl Fn(f64) -> f64) -> Recorder {
        let mut s = scene("cylinder_re100.toml").unwrap();
        s.time.end = 100.0;
        let mut recorder = Recorder::new(&s).unwrap();
        let scale = recorder.dynamic_force();
        recorder.forces =
            (0..7693).map(|k| k as f64 * 0.013).map(|t| [t, 0.0, cl(t) * scale, 0.0, 0.0, 0.0, 1.0]).collect();
        recorder
    }

    #[test]
    fn the_strouhal_number_of_a_noisy_periodic_lift_and_none_for_a_steady_one() {
        // St = 0.164 with an amplitude of 0.2 and step-to-step noise of ±0.05 (a deterministic
        // hash standing in for the record's noise).
        let noise = |t: f64| 0.05 * ((t * 7919.0).sin() * 43758.5453).fract();
        let shedding = recorder_with_lift(|t| 0.2 * (2.0 * PI * 0.164 * t).sin() + noise(t));
        let st = shedding.strouhal().unwrap().expect("a shedding wake has a Strouhal number");
        assert!((st - 0.164).abs() < 0.005, "St {st}");
        // Noise alone, as in a steady wake, has none.
        assert_eq!(recorder_with_lift(noise).strouhal().unwrap(), None);
        let mut backwards = recorder_with_lift(noise);
        backwards.forces.reverse();
        assert!(backwards.strouhal().is_err(), "times not ascending");
    }
}
