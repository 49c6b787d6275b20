//! `study jacobi-lag`: how far the explicit scheme's pressure `p^{n+1}` (`k` Jacobi sweeps of
//! the PPE per step, eq 21–22) lags the exact solution of the PPE the sweeps approximate, on
//! the lid-driven cavity (Re = 100) and the Taylor–Green vortex, against CFL, Δx and `k`; and
//! the manufactured solution of the PPE with a Dirichlet boundary, which measures the direct
//! solve's error and the spectral radius of the Jacobi iteration against Δx.
//!
//! The CFL number scales both time-step limits (eq 24–25): `cfl` as given and
//! `cfl_viscous = 1.25 cfl` (the scenes' 0.125 at CFL 0.1), so that Δt halves with the CFL
//! at every resolution (at Δx = 0.005 the viscous limit binds). CFL 0.1 is the scenes' value
//! and the largest the cavity runs at (at 0.15 and 0.2 a particle crosses the lid within
//! 0.2 s, Δx = 0.02). The lag is measured every `M` steps, `M` chosen for about 30
//! measurements per run; "late" statistics are medians over the measurements in the second
//! half of the run, past the impulsive start (the lag of a run fluctuates by factors of ten from
//! one measurement to the next, and the median is not carried by a few). The runs are short (0.5 s) so that the full study stays
//! near ten minutes on two cores; the lag settles within the first tenth of a second.
//!
//! The measure itself is checked on the semi-implicit scheme solved directly at the sweeps'
//! resolution and CFL: its pressure solves the PPE the measure solves, so its lag must be
//! round-off.
//!
//! Writes `results/jacobi-lag/`: `table.{csv,md}` (every explicit run), `floor.{csv,md}` (the
//! semi-implicit runs), `cavity_lag_table.{csv,md}` and
//! `taylor_green_lag_table.{csv,md}` (late lag by Δx and CFL, with the fitted exponents; the
//! Markdown also holds the explicit residual, `*_residual_table.csv`),
//! `sweeps_table.{csv,md}` (by `k`, and solved), `divergence_table.{csv,md}` (the divergence
//! and density error each scheme leaves, δ-SPH included), `steady_pressure.{csv,md}` and
//! `steady_pressure_runs.csv` (the explicit pressure against the semi-implicit one on the cavity
//! at steady state, [`steady_pressure`]), `ppe_mms.{csv,md}` (the manufactured PPE),
//! `lag_series.csv` (every measurement) and `plots/`.

mod steady_pressure;

use crate::common::{scene, Progress, SceneSets};
use crate::SceneArgs;
use anyhow::{Context, Result};
use exisph::config::{ExplicitIsphConfig, SchemeSpec, SemiImplicitIsphConfig, WcsphConfig, WcsphIntegrator};
use exisph::incompressibility::{Incompressibility, IncompressibilityMeter};
use exisph::ppe::{PpeSolver, PpeVariant};
use exisph::runner::Observer;
use exisph::schemes::jacobi_lag::JacobiLag;
use exisph::simulation::Simulation;
use exisph::stages::Stage;
use exisph::verification::{DirichletPpe, DirichletPpeCase};
use exisph::KernelKind;
use exisph_analysis::convergence::{fit_order, pairwise_orders, OrderFit};
use exisph_analysis::plot::{
    line_plot, loglog_convergence, ConvergencePlotOptions, ConvergenceSeries, LinePlotOptions, XySeries,
};
use exisph_analysis::table::{Cell, Table};
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;
use steady_pressure::SteadyPressure;

/// Measurements per run.
const MEASUREMENTS: f64 = 30.0;
/// The acoustic CFL of the δ-SPH runs (as `study scheme-cost`'s).
const DELTA_SPH_CFL: f64 = 0.2;
/// `cfl_viscous / cfl` (the scenes' 0.125 / 0.1).
const VISCOUS_OVER_CONVECTIVE: f64 = 1.25;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Flow {
    Cavity,
    TaylorGreen,
}

impl Flow {
    fn name(self) -> &'static str {
        match self {
            Flow::Cavity => "cavity",
            Flow::TaylorGreen => "taylor_green",
        }
    }
    fn title(self) -> &'static str {
        match self {
            Flow::Cavity => "Cavity Re = 100",
            Flow::TaylorGreen => "Taylor–Green Re = 100",
        }
    }
    fn scene_file(self) -> &'static str {
        match self {
            Flow::Cavity => "cavity_re100.toml",
            Flow::TaylorGreen => "taylor_green.toml",
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Case {
    flow: Flow,
    dx: f64,
    cfl: f64,
    pressure: Pressure,
    end: f64,
}

/// How a case's pressure is made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pressure {
    /// The explicit scheme with this many Jacobi sweeps per step.
    Sweeps(usize),
    /// The semi-implicit scheme (ISPH_DF) solved directly: its lag is the measure's floor.
    Solved,
    /// δ-SPH (δ = 0.1, no artificial viscosity, c0 = 10 U): no PPE, so no lag; its
    /// divergence is measured.
    DeltaSph,
}

impl Pressure {
    /// `k<sweeps>`, `solved` or `delta_sph`.
    fn label(self) -> String {
        match self {
            Pressure::Sweeps(k) => format!("k{k}"),
            Pressure::Solved => "solved".to_string(),
            Pressure::DeltaSph => "delta_sph".to_string(),
        }
    }

    /// The order of the sweeps table: by sweeps, then solved, then δ-SPH.
    fn order(self) -> usize {
        match self {
            Pressure::Sweeps(k) => k,
            Pressure::Solved => usize::MAX - 1,
            Pressure::DeltaSph => usize::MAX,
        }
    }

    /// Jacobi sweeps per step as [`JacobiLag::sweeps`] counts them (0 solved); none for δ-SPH.
    fn sweeps(self) -> Option<usize> {
        match self {
            Pressure::Sweeps(k) => Some(k),
            Pressure::Solved => Some(0),
            Pressure::DeltaSph => None,
        }
    }
}

impl Case {
    fn label(&self) -> String {
        format!("{}_dx{}_cfl{}_{}", self.flow.name(), self.dx, self.cfl, self.pressure.label())
    }
}

/// One run and its measurements.
struct Run {
    case: Case,
    particles: usize,
    steps: u64,
    mean_dt: f64,
    every: u64,
    /// Wall time of the run, the incompressibility measurements left out [s].
    wall_seconds: f64,
    measurement_seconds: f64,
    series: Vec<JacobiLag>,
    /// `(t, measurement)` at every lag interval, for every scheme.
    incompressibility: Vec<(f64, Incompressibility)>,
    failure: Option<String>,
}

/// Medians over the measurements in the second half of the run (the largest exact residual).
struct Late {
    relative_l2: f64,
    relative_linf: f64,
    relative_l2_start: f64,
    relative_size: f64,
    residual_explicit: f64,
    max_residual_exact: f64,
    consistency_change: f64,
    relative_l2_incremental: f64,
    incremental_size: f64,
}

impl Run {
    fn late(&self) -> Option<Late> {
        let late: Vec<&JacobiLag> = self.series.iter().filter(|l| l.time >= 0.5 * self.case.end).collect();
        if late.is_empty() {
            return None;
        }
        // `late` is not empty, so every median is a number.
        let late_median = |f: fn(&JacobiLag) -> f64| median(late.iter().map(|l| f(l)).collect()).unwrap_or(f64::NAN);
        Some(Late {
            relative_l2: late_median(|l| l.relative_l2),
            relative_linf: late_median(|l| l.relative_linf),
            relative_l2_start: late_median(|l| l.relative_l2_start),
            relative_size: late_median(|l| l.relative_size),
            residual_explicit: late_median(|l| l.residual_explicit),
            max_residual_exact: late.iter().map(|l| l.residual_exact).fold(0.0, f64::max),
            consistency_change: late_median(|l| l.consistency_change),
            relative_l2_incremental: late_median(|l| l.relative_l2_incremental),
            incremental_size: late_median(|l| l.incremental_size),
        })
    }
}

/// Runs `case` with the scene changes `sets` made last.
fn run_case(case: Case, sets: &SceneSets) -> Result<Run> {
    let mut s = scene(case.flow.scene_file())?;
    s.resolution.dx = case.dx;
    s.time.end = case.end;
    s.time.cfl = case.cfl;
    s.time.cfl_viscous = VISCOUS_OVER_CONVECTIVE * case.cfl;
    s.scheme = match case.pressure {
        Pressure::Sweeps(jacobi_sweeps) => {
            SchemeSpec::ExplicitIsph(ExplicitIsphConfig { jacobi_sweeps, density_relaxation: None })
        }
        Pressure::Solved => SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig {
            variant: PpeVariant::DivergenceFree,
            solver: PpeSolver::Direct,
        }),
        Pressure::DeltaSph => SchemeSpec::Wcsph(WcsphConfig {
            sound_speed: None,
            tait_exponent: 7.0,
            integrator: WcsphIntegrator::Symplectic,
            artificial_viscosity: None,
            density_diffusion: Some(0.1),
        }),
    };
    let s = sets.apply(&s)?;
    let label = case.label();
    let mut sim = Simulation::<2>::new(&s).with_context(|| format!("setting up {label}"))?;
    let every = (s.time.end / sim.time_step() / MEASUREMENTS).ceil().max(1.0) as u64;
    if case.pressure != Pressure::DeltaSph {
        sim.measure_lag(Some(every)).with_context(|| format!("{label}: switching the Jacobi-lag measurement on"))?;
    }
    let mut progress = Progress::new(&label, s.time.end);
    let start = Instant::now();
    let (mut series, mut failure) = (Vec::new(), None);
    let (mut meter, mut incompressibility, mut divergence_seconds) = (IncompressibilityMeter::new(), Vec::new(), 0.0);
    while !sim.finished() {
        match sim.advance() {
            Ok(info) => {
                progress.step(&sim, &info);
                if let Some(lag) = sim.scheme().last_lag().filter(|lag| lag.step == info.step) {
                    series.push(*lag);
                }
                if info.step % every == 0 {
                    let measuring = Instant::now();
                    incompressibility.push((info.time, meter.measure(&mut sim.world)));
                    divergence_seconds += measuring.elapsed().as_secs_f64();
                }
            }
            Err(error) => {
                failure = Some(error.to_string());
                break;
            }
        }
    }
    drop(progress);
    let measurement_seconds =
        sim.timer.report().iter().filter(|t| t.stage == Stage::Measurement).map(|t| t.seconds).sum();
    let run = Run {
        case,
        particles: sim.world.fluid_count(),
        steps: sim.step,
        mean_dt: sim.dt_stats().0,
        every,
        wall_seconds: start.elapsed().as_secs_f64() - divergence_seconds,
        measurement_seconds,
        series,
        incompressibility,
        failure,
    };
    let late = run.late();
    println!(
        "{label}: {} particles, {} steps (lag every {every}), {:.1} s wall ({:.1} s measuring); late lag L2 {}{}",
        run.particles,
        run.steps,
        run.wall_seconds,
        run.measurement_seconds,
        late.map(|l| format!("{:.3e}", l.relative_l2)).unwrap_or_else(|| "-".into()),
        run.failure.as_ref().map(|f| format!("; FAILED: {f}")).unwrap_or_default()
    );
    Ok(run)
}

fn runs_table(runs: &[&Run]) -> Result<Table> {
    let mut table = Table::new([
        "case",
        "flow",
        "dx",
        "cfl",
        "sweeps",
        "particles",
        "steps",
        "mean_dt",
        "every",
        "measurements",
        "late_lag_l2",
        "late_lag_linf",
        "late_lag_incremental_l2",
        "late_incremental_size",
        "late_start_l2",
        "sweep_reduction",
        "late_relative_size",
        "late_residual_explicit",
        "max_residual_exact",
        "late_consistency_change",
        "max_lag_l2",
        "wall_s",
        "measurement_s",
        "status",
    ]);
    for run in runs {
        let late = run.late();
        let max = run.series.iter().map(|l| l.relative_l2).fold(f64::NAN, f64::max);
        let c = &run.case;
        table.push_row(vec![
            Cell::text(c.label()),
            Cell::text(c.flow.name()),
            Cell::sig(c.dx, 4),
            Cell::sig(c.cfl, 3),
            Cell::opt(c.pressure.sweeps(), |k| Cell::Int(k as i64)),
            Cell::Int(run.particles as i64),
            Cell::Int(run.steps as i64),
            Cell::sci(run.mean_dt, 3),
            Cell::Int(run.every as i64),
            Cell::Int(run.series.len() as i64),
            Cell::opt(late.as_ref(), |l| Cell::sci(l.relative_l2, 3)),
            Cell::opt(late.as_ref(), |l| Cell::sci(l.relative_linf, 3)),
            Cell::opt(late.as_ref(), |l| Cell::sci(l.relative_l2_incremental, 3)),
            Cell::opt(late.as_ref(), |l| Cell::sci(l.incremental_size, 3)),
            Cell::opt(late.as_ref(), |l| Cell::sci(l.relative_l2_start, 3)),
            Cell::opt(late.as_ref(), |l| Cell::fixed(l.relative_l2 / l.relative_l2_start, 4)),
            Cell::opt(late.as_ref(), |l| Cell::fixed(l.relative_size, 3)),
            Cell::opt(late.as_ref(), |l| Cell::sci(l.residual_explicit, 3)),
            Cell::opt(late.as_ref(), |l| Cell::sci(l.max_residual_exact, 2)),
            Cell::opt(late.as_ref(), |l| Cell::sci(l.consistency_change, 2)),
            if max.is_nan() { Cell::Empty } else { Cell::sci(max, 3) },
            Cell::fixed(run.wall_seconds, 1),
            Cell::fixed(run.measurement_seconds, 1),
            Cell::text(run.failure.as_ref().map_or("completed".to_string(), |f| format!("failed: {f}"))),
        ])?;
    }
    Ok(table)
}

/// The late L2 lag of `flow` (one sweep per step) by Δx (rows) and CFL (columns), with the
/// exponents of `lag ∝ Δx^a` per CFL and `lag ∝ CFL^b` per Δx; and the late explicit residual in
/// the same layout. Returns the Markdown (both tables and the fits).
fn lag_by_dx_and_cfl(runs: &[Run], flow: Flow, dxs: &[f64], cfls: &[f64], dir: &Path) -> Result<String> {
    let find = |dx: f64, cfl: f64| {
        runs.iter().find(|r| {
            r.case.flow == flow && r.case.pressure == Pressure::Sweeps(1) && r.case.dx == dx && r.case.cfl == cfl
        })
    };
    let value = |dx: f64, cfl: f64, f: fn(&Late) -> f64| find(dx, cfl).and_then(|r| r.late()).map(|l| f(&l));
    let mut markdown = String::new();
    let mut fits_over_dx = Vec::new();
    for (name, what, f) in [
        ("lag", "relative L2 lag ‖p^{n+1} − p_exact‖/‖p_exact − p̄‖", (|l: &Late| l.relative_l2) as fn(&Late) -> f64),
        ("residual", "relative residual ‖g − N p^{n+1}‖/‖g‖ of the explicit pressure", |l: &Late| {
            l.residual_explicit
        }),
    ] {
        let mut headers = vec!["dx".to_string(), "particles".to_string()];
        headers.extend(cfls.iter().map(|c| format!("CFL {c}")));
        headers.push("exponent b (∝ CFL^b)".into());
        let mut table = Table::new(headers);
        for &dx in dxs {
            let particles = cfls.iter().find_map(|&c| find(dx, c)).map(|r| r.particles as i64);
            let mut row = vec![Cell::sig(dx, 4), Cell::opt(particles, Cell::Int)];
            let values: Vec<Option<f64>> = cfls.iter().map(|&c| value(dx, c, f)).collect();
            row.extend(values.iter().map(|v| Cell::opt(*v, |v| Cell::sci(v, 3))));
            let points: Vec<(f64, f64)> = cfls.iter().zip(&values).filter_map(|(c, v)| v.map(|v| (*c, v))).collect();
            let fit = fit_points(&points);
            row.push(Cell::opt(fit, |f| Cell::fixed(f.order, 2)));
            table.push_row(row)?;
        }
        let mut row = vec![Cell::text("exponent a (∝ Δx^a)"), Cell::Empty];
        for &cfl in cfls {
            let points: Vec<(f64, f64)> = dxs.iter().filter_map(|&dx| value(dx, cfl, f).map(|v| (dx, v))).collect();
            let fit = fit_points(&points);
            if name == "lag" {
                fits_over_dx.push((cfl, points, fit));
            }
            row.push(Cell::opt(fit, |f| Cell::fixed(f.order, 2)));
        }
        row.push(Cell::Empty);
        table.push_row(row)?;
        table.write_csv(dir.join(format!("{}_{name}_table.csv", flow.name())))?;
        let _ = writeln!(
            markdown,
            "### {}: late (median over the second half) {what}\n\n{}",
            flow.title(),
            table.to_markdown()
        );
    }
    let plots = dir.join("plots");
    let series: Vec<ConvergenceSeries> = fits_over_dx
        .iter()
        .filter(|(_, points, _)| points.len() >= 2)
        .map(|(cfl, points, _)| {
            let (x, y): (Vec<f64>, Vec<f64>) = points.iter().copied().unzip();
            ConvergenceSeries::new(format!("CFL {cfl}"), x, y)
        })
        .collect();
    if !series.is_empty() {
        loglog_convergence(
            &plots,
            &format!("{}_lag_vs_dx", flow.name()),
            &series,
            &ConvergencePlotOptions::new(format!("{}: late Jacobi lag (1 sweep per step)", flow.title()))
                .labels("particle spacing Δx [m]", "relative L2 lag"),
        )?;
    }
    let by_cfl: Vec<ConvergenceSeries> = dxs
        .iter()
        .filter_map(|&dx| {
            let points: Vec<(f64, f64)> =
                cfls.iter().filter_map(|&c| value(dx, c, |l| l.relative_l2).map(|v| (c, v))).collect();
            (points.len() >= 2).then(|| {
                let (x, y): (Vec<f64>, Vec<f64>) = points.into_iter().unzip();
                ConvergenceSeries::new(format!("Δx = {dx}"), x, y)
            })
        })
        .collect();
    if !by_cfl.is_empty() {
        loglog_convergence(
            &plots,
            &format!("{}_lag_vs_cfl", flow.name()),
            &by_cfl,
            &ConvergencePlotOptions::new(format!("{}: late Jacobi lag against CFL (1 sweep per step)", flow.title()))
                .labels("CFL (cfl_viscous = 1.25 CFL)", "relative L2 lag")
                .reference_slopes(&[1.0]),
        )?;
    }
    let sizes: Vec<f64> = runs
        .iter()
        .filter(|r| r.case.flow == flow && r.case.pressure == Pressure::Sweeps(1))
        .filter_map(|r| r.late().map(|l| l.relative_size))
        .collect();
    if !sizes.is_empty() {
        let (low, high) = sizes.iter().fold((f64::INFINITY, 0.0f64), |(a, b), s| (a.min(*s), b.max(*s)));
        let _ = writeln!(
            markdown,
            "Size of the explicit pressure against the exact one, ‖p^{{n+1}} − p̄‖/‖p_exact − p̄‖ (late median): \
             {low:.3} to {high:.3} over these runs.\n"
        );
    }
    std::fs::write(dir.join(format!("{}_lag_table.md", flow.name())), &markdown)?;
    Ok(markdown)
}

fn fit_points(points: &[(f64, f64)]) -> Option<OrderFit> {
    if points.len() < 2 || points.iter().any(|p| p.1.is_nan() || p.1 <= 0.0) {
        return None;
    }
    let (x, y): (Vec<f64>, Vec<f64>) = points.iter().copied().unzip();
    fit_order(&x, &y).ok()
}

fn sweeps_table(runs: &[Run], dir: &Path) -> Result<String> {
    let mut table = Table::new([
        "flow",
        "dx",
        "cfl",
        "pressure",
        "late_lag_l2",
        "lag / lag(k=1)",
        "late_residual_explicit",
        "sweep_reduction",
        "late_relative_size",
        "wall_s",
    ]);
    for flow in [Flow::Cavity, Flow::TaylorGreen] {
        let Some(reference) = runs
            .iter()
            .filter(|r| r.case.flow == flow && matches!(r.case.pressure, Pressure::Sweeps(k) if k > 1))
            .map(|r| (r.case.dx, r.case.cfl))
            .next()
        else {
            continue;
        };
        let mut group: Vec<&Run> =
            runs.iter().filter(|r| r.case.flow == flow && (r.case.dx, r.case.cfl) == reference).collect();
        group.retain(|r| r.case.pressure != Pressure::DeltaSph);
        group.sort_by_key(|r| r.case.pressure.order());
        let base =
            group.iter().find(|r| r.case.pressure == Pressure::Sweeps(1)).and_then(|r| r.late()).map(|l| l.relative_l2);
        for run in &group {
            let late = run.late();
            table.push_row(vec![
                Cell::text(flow.name()),
                Cell::sig(run.case.dx, 4),
                Cell::sig(run.case.cfl, 3),
                Cell::text(run.case.pressure.label()),
                Cell::opt(late.as_ref(), |l| Cell::sci(l.relative_l2, 3)),
                Cell::opt(late.as_ref().zip(base), |(l, b)| Cell::fixed(l.relative_l2 / b, 3)),
                Cell::opt(late.as_ref(), |l| Cell::sci(l.residual_explicit, 3)),
                Cell::opt(late.as_ref(), |l| Cell::fixed(l.relative_l2 / l.relative_l2_start, 4)),
                Cell::opt(late.as_ref(), |l| Cell::fixed(l.relative_size, 3)),
                Cell::fixed(run.wall_seconds, 1),
            ])?;
        }
        // The solved run's lag is round-off, or exactly 0, off a logarithmic axis.
        let series: Vec<XySeries> = group
            .iter()
            .filter(|r| !r.series.is_empty() && matches!(r.case.pressure, Pressure::Sweeps(_)))
            .map(|r| {
                XySeries::new(
                    format!("k = {}", r.case.pressure.order()),
                    r.series.iter().map(|l| l.time).collect::<Vec<_>>(),
                    r.series.iter().map(|l| l.relative_l2).collect::<Vec<_>>(),
                )
            })
            .collect();
        line_plot(
            dir.join("plots"),
            &format!("{}_sweeps_lag_over_time", flow.name()),
            &series,
            &[],
            &LinePlotOptions::new(
                format!("{}: lag by sweeps per step (Δx = {}, CFL {})", flow.title(), reference.0, reference.1),
                "t [s]",
                "relative L2 lag",
            )
            .log_y(true),
        )?;
    }
    table.write_csv(dir.join("sweeps_table.csv"))?;
    table.write_markdown(dir.join("sweeps_table.md"))?;
    Ok(table.to_markdown())
}

/// The late median of `f` over the second half of `run`'s incompressibility measurements.
fn late_incompressibility(run: &Run, f: fn(&Incompressibility) -> f64) -> Option<f64> {
    median(run.incompressibility.iter().filter(|(t, _)| *t >= 0.5 * run.case.end).map(|(_, m)| f(m)).collect())
}

/// The paragraph `summary.md` opens with, computed from the runs: what the lag is on each
/// flow, that the measure passes on the exactly-solved scheme, and how the divergence the
/// explicit scheme leaves compares with the exactly-solved scheme's and δ-SPH's.
fn reading(runs: &[Run], steady: &SteadyPressure) -> String {
    let mut text = String::new();
    for flow in [Flow::Cavity, Flow::TaylorGreen] {
        let of = |p: Pressure| runs.iter().filter(move |r| r.case.flow == flow && r.case.pressure == p);
        let one: Vec<f64> = of(Pressure::Sweeps(1)).filter_map(|r| r.late()).map(|l| l.relative_l2).collect();
        if one.is_empty() {
            continue;
        }
        let (lo, hi) = one.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
        let _ = write!(
            text,
            "**{}.** The late lag of one sweep per step is {lo:.2}–{hi:.2} over every Δx and CFL run",
            flow.title()
        );
        let most = runs
            .iter()
            .filter(|r| r.case.flow == flow && matches!(r.case.pressure, Pressure::Sweeps(k) if k > 1))
            .max_by_key(|r| r.case.pressure.order());
        if let Some((k, lag)) = most.and_then(|r| r.late().map(|l| (r.case.pressure.order(), l.relative_l2))) {
            let _ = write!(text, ", and {lag:.2} with {k} sweeps");
        }
        let incremental: Vec<(f64, f64)> = of(Pressure::Sweeps(1))
            .filter_map(|r| r.late())
            .map(|l| (l.incremental_size, l.relative_l2_incremental))
            .collect();
        if let Some(&(size, behind)) =
            incremental.iter().max_by(|a, b| a.0.total_cmp(&b.0)).filter(|_| !incremental.is_empty())
        {
            let smallest = incremental.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
            let _ = write!(
                text,
                ". This step's prediction alone (the incremental problem, source ∇·(u* − u^n)) asks for \
                 {smallest:.3}–{size:.3} of the exact solution's variation; the rest answers the divergence of u^n \
                 itself at r* (what the flow carried into the step, and what moving the particles to r* made of it). \
                 Against the incremental solution the sweep's lag is {behind:.2} at the largest share"
            );
        }
        let solved = of(Pressure::Solved).next();
        if let Some(floor) = solved.and_then(|r| r.late()).map(|l| l.relative_l2) {
            let floor = if floor == 0.0 { "exactly 0".to_string() } else { format!("{floor:.1e}") };
            let _ =
                write!(text, ". The measure itself passes: on the semi-implicit scheme solved directly it is {floor}");
        }
        let reference = solved.map(|r| (r.case.dx, r.case.cfl));
        let explicit =
            reference.and_then(|(dx, cfl)| of(Pressure::Sweeps(1)).find(|r| r.case.dx == dx && r.case.cfl == cfl));
        let divergence = |r: Option<&Run>| r.and_then(|r| late_incompressibility(r, |m| m.divergence_rms));
        let delta = reference.and_then(|(dx, _)| of(Pressure::DeltaSph).find(|r| r.case.dx == dx));
        if let (Some(e), Some(x), Some((dx, cfl))) = (divergence(explicit), divergence(solved), reference) {
            let verdict = if e / x <= 1.25 {
                "One sweep leaves about the divergence an exact solve leaves"
            } else {
                "One sweep leaves more divergence than an exact solve"
            };
            let _ = write!(
                text,
                ". {verdict}: at Δx = {dx}, CFL {cfl}, the RMS renormalised ∇·u is {e:.3} 1/s with one sweep \
                 against {x:.3} 1/s solved exactly ({:.2} times)",
                e / x
            );
            if let Some(d) = divergence(delta) {
                let _ = write!(text, " and {d:.3} 1/s for δ-SPH");
            }
            if let Some(size) = explicit.and_then(|r| r.late()).map(|l| l.relative_size) {
                let _ = write!(text, "; the explicit pressure's variation is {size:.2} of the exact one's");
                if size < 0.5 && e / x <= 1.25 {
                    text += ", so the part of the exact solution the sweep misses is not what holds the divergence \
                             at the exact solve's level";
                }
            }
        }
        text += ".\n\n";
    }
    let share = steady.difference / steady.semi_implicit_variation;
    let _ = write!(
        text,
        "**The flow's pressure.** Run to steady state on the cavity (Δx = {}, t = {} s), the explicit scheme's \
         centre-line pressure differs from the semi-implicit scheme's by {:.4} ρU² (RMS of p − p̄ over both centre \
         lines), {share:.2} of the semi-implicit profile's own variation; the explicit profile's variation is {:.2} of \
         the semi-implicit one's. ",
        steady.dx,
        steady.end,
        steady.difference,
        steady.explicit_variation / steady.semi_implicit_variation
    );
    text += if share <= 0.5 {
        "A lag of 1 would be a difference of the whole variation: the lag measured during the run is the distance to a \
         projection of the step's whole accumulated divergence, at least twice the error of the pressure the flow \
         settles to.\n\n"
    } else {
        "The explicit pressure is not the semi-implicit one even when the flow has stopped changing: the lag is, in \
         large part, an error of the pressure the flow feels.\n\n"
    };
    text
}

/// The median of `values` (`None` when empty).
fn median(mut values: Vec<f64>) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let mid = values.len() / 2;
    Some(if values.len() % 2 == 1 { values[mid] } else { 0.5 * (values[mid - 1] + values[mid]) })
}

/// The divergence each scheme leaves, at the sweeps' Δx (the explicit scheme with each `k`,
/// the semi-implicit one solved directly, δ-SPH): medians over the second half of the run of
/// the RMS renormalised divergence and of the RMS Shepard density error
/// ([`exisph::incompressibility`]), with a plot of the divergence over time per flow.
/// Writes `divergence_table.{csv,md}`; returns the Markdown.
fn divergence_table(runs: &[Run], dir: &Path) -> Result<String> {
    let mut table = Table::new([
        "flow",
        "dx",
        "scheme",
        "cfl",
        "late_divergence_rms_per_s",
        "max_divergence_rms_per_s",
        "late_difference_divergence_rms_per_s",
        "late_density_error_rms",
        "late_lag_l2",
        "steps",
        "wall_s",
    ]);
    for flow in [Flow::Cavity, Flow::TaylorGreen] {
        let Some(dx) =
            runs.iter().find(|r| r.case.flow == flow && r.case.pressure == Pressure::Solved).map(|r| r.case.dx)
        else {
            continue;
        };
        let mut group: Vec<&Run> = runs
            .iter()
            .filter(|r| {
                r.case.flow == flow
                    && r.case.dx == dx
                    && (r.case.cfl == 0.1 || r.case.pressure == Pressure::DeltaSph)
                    && !r.incompressibility.is_empty()
            })
            .collect();
        group.sort_by_key(|r| r.case.pressure.order());
        let name = |p: Pressure| match p {
            Pressure::Sweeps(k) => format!("explicit ISPH, k = {k}"),
            Pressure::Solved => "semi-implicit ISPH (direct)".to_string(),
            Pressure::DeltaSph => "δ-SPH".to_string(),
        };
        for run in &group {
            let late: Vec<&Incompressibility> =
                run.incompressibility.iter().filter(|(t, _)| *t >= 0.5 * run.case.end).map(|(_, m)| m).collect();
            let largest = run.incompressibility.iter().map(|(_, m)| m.divergence_rms).fold(0.0, f64::max);
            table.push_row(vec![
                Cell::text(flow.name()),
                Cell::sig(dx, 4),
                Cell::text(name(run.case.pressure)),
                Cell::sig(run.case.cfl, 3),
                Cell::opt(median(late.iter().map(|m| m.divergence_rms).collect()), |v| Cell::sci(v, 3)),
                Cell::sci(largest, 3),
                Cell::opt(median(late.iter().map(|m| m.difference_divergence_rms).collect()), |v| Cell::sci(v, 3)),
                Cell::opt(median(late.iter().map(|m| m.density_error_rms).collect()), |v| Cell::sci(v, 3)),
                Cell::opt(run.late(), |l| Cell::sci(l.relative_l2, 3)),
                Cell::Int(run.steps as i64),
                Cell::fixed(run.wall_seconds, 1),
            ])?;
        }
        let series: Vec<XySeries> = group
            .iter()
            .map(|r| {
                XySeries::new(
                    name(r.case.pressure),
                    r.incompressibility.iter().map(|(t, _)| *t).collect::<Vec<_>>(),
                    r.incompressibility
                        .iter()
                        .map(|(_, m)| m.divergence_rms.max(f64::MIN_POSITIVE))
                        .collect::<Vec<_>>(),
                )
            })
            .collect();
        line_plot(
            dir.join("plots"),
            &format!("{}_divergence_over_time", flow.name()),
            &series,
            &[],
            &LinePlotOptions::new(
                format!("{}: RMS of the renormalised ∇·u (Δx = {dx})", flow.title()),
                "t [s]",
                "RMS ∇·u [1/s]",
            )
            .log_y(true),
        )?;
    }
    table.write_csv(dir.join("divergence_table.csv"))?;
    table.write_markdown(dir.join("divergence_table.md"))?;
    Ok(table.to_markdown())
}

fn series_csv(runs: &[Run], path: &Path) -> Result<()> {
    let mut table = Table::new([
        "case",
        "step",
        "time",
        "dt",
        "sweeps",
        "relative_l2",
        "relative_linf",
        "relative_l2_start",
        "relative_size",
        "residual_explicit",
        "residual_exact",
        "consistency_change",
        "relative_l2_incremental",
        "incremental_size",
    ]);
    for run in runs {
        for l in &run.series {
            table.push_row(vec![
                Cell::text(run.case.label()),
                Cell::Int(l.step as i64),
                Cell::sig(l.time, 8),
                Cell::sci(l.dt, 6),
                Cell::Int(l.sweeps as i64),
                Cell::sci(l.relative_l2, 6),
                Cell::sci(l.relative_linf, 6),
                Cell::sci(l.relative_l2_start, 6),
                Cell::sci(l.relative_size, 6),
                Cell::sci(l.residual_explicit, 6),
                Cell::sci(l.residual_exact, 3),
                Cell::sci(l.consistency_change, 4),
                Cell::sci(l.relative_l2_incremental, 6),
                Cell::sci(l.incremental_size, 6),
            ])?;
        }
    }
    table.write_csv(path)?;
    Ok(())
}

fn lag_over_time(runs: &[Run], flow: Flow, dir: &Path) -> Result<()> {
    let series: Vec<XySeries> = runs
        .iter()
        .filter(|r| r.case.flow == flow && r.case.pressure == Pressure::Sweeps(1) && !r.series.is_empty())
        .map(|r| {
            XySeries::new(
                format!("Δx = {}, CFL {}", r.case.dx, r.case.cfl),
                r.series.iter().map(|l| l.time).collect::<Vec<_>>(),
                r.series.iter().map(|l| l.relative_l2).collect::<Vec<_>>(),
            )
        })
        .collect();
    if series.is_empty() {
        return Ok(());
    }
    line_plot(
        dir.join("plots"),
        &format!("{}_lag_over_time", flow.name()),
        &series,
        &[],
        &LinePlotOptions::new(
            format!("{}: Jacobi lag, 1 sweep per step", flow.title()),
            "t [s]",
            "‖p^(n+1) − p_exact‖ / ‖p_exact − p̄‖",
        )
        .log_y(true),
    )?;
    Ok(())
}

/// One resolution of the manufactured PPE.
struct MmsPoint {
    dx: f64,
    h_over_dx: f64,
    unknowns: usize,
    truncation: f64,
    error_l2: f64,
    error_linf: f64,
    radius: f64,
    smallest: f64,
    contraction: f64,
    mean_sweep_diagonal: f64,
    /// Relative distance of converged Jacobi sweeps from the direct solution, and their count.
    jacobi_converged: Option<(f64, usize)>,
    seconds: f64,
}

/// The manufactured PPE at `cells` cells per side; Jacobi is run to convergence only while the
/// sweeps it needs stay below `converge_below`.
fn mms_point(cells: usize, h_over_dx: f64, converge_below: usize) -> Result<MmsPoint> {
    let start = Instant::now();
    let case = DirichletPpeCase { kernel: KernelKind::CubicSpline, dx: 1.0 / cells as f64, h_over_dx };
    let mut mms = DirichletPpe::<2>::new(&case)?;
    let truncation = mms.truncation_error()?;
    let direct = mms.solve_direct()?;
    let (error_l2, error_linf) = mms.relative_error(&direct);
    let spectrum = mms.jacobi_spectrum(1e-3, 1_000_000)?;
    let (_, run) = mms.jacobi((3.0 / (1.0 - spectrum.radius)).ceil() as usize)?;
    let converge = (13.0 * std::f64::consts::LN_10 / (1.0 - spectrum.radius)).ceil() as usize;
    let jacobi_converged = if converge <= converge_below {
        let (jacobi, _) = mms.jacobi(converge)?;
        let difference = jacobi.iter().zip(&direct).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt()
            / direct.iter().map(|a| a * a).sum::<f64>().sqrt();
        Some((difference, converge))
    } else {
        None
    };
    Ok(MmsPoint {
        dx: case.dx,
        h_over_dx,
        unknowns: mms.unknowns(),
        truncation,
        error_l2,
        error_linf,
        radius: spectrum.radius,
        smallest: spectrum.smallest,
        contraction: run.contraction,
        mean_sweep_diagonal: mms.mean_sweep_diagonal(),
        jacobi_converged,
        seconds: start.elapsed().as_secs_f64(),
    })
}

fn ppe_mms(quick: bool, dir: &Path) -> Result<String> {
    let (fixed_cells, growing_cells, converge_below): (Vec<usize>, Vec<usize>, usize) = if quick {
        (vec![10, 20, 40], vec![10, 20, 40], 20_000)
    } else {
        (vec![10, 20, 40, 80, 160], vec![10, 20, 40, 80], 50_000)
    };
    let mut series = Vec::new();
    for (name, cells) in [("h/dx = 1.3", &fixed_cells), ("h/dx = 1.3 (dx/0.1)^-1/2", &growing_cells)] {
        let growing = name != "h/dx = 1.3";
        let points = cells
            .iter()
            .map(|&n| mms_point(n, if growing { 1.3 * (n as f64 / 10.0).sqrt() } else { 1.3 }, converge_below))
            .collect::<Result<Vec<_>>>()?;
        series.push((name, points));
    }
    let mut table = Table::new([
        "series",
        "dx",
        "h/dx",
        "unknowns",
        "truncation_error",
        "solve_error_l2",
        "solve_error_linf",
        "solve / truncation",
        "local_order",
        "jacobi_rho",
        "smallest_eigenvalue",
        "1 - rho",
        "(1 - rho)/dx^2",
        "2 pi^2 / W",
        "observed_contraction",
        "sweeps_per_decade",
        "tau_cfl0.1 [s]",
        "jacobi_vs_direct",
        "jacobi_sweeps",
        "seconds",
    ]);
    for (name, points) in &series {
        let dx: Vec<f64> = points.iter().map(|p| p.dx).collect();
        let errors: Vec<f64> = points.iter().map(|p| p.error_l2).collect();
        let orders = pairwise_orders(&dx, &errors)?;
        for (k, p) in points.iter().enumerate() {
            let gap = 1.0 - p.radius;
            // The slowest mode's relaxation time with one sweep per step of Δt = 0.1 h / (1 m/s).
            let tau = 0.1 * p.h_over_dx * p.dx / -p.radius.ln();
            table.push_row(vec![
                Cell::text(*name),
                Cell::sig(p.dx, 4),
                Cell::fixed(p.h_over_dx, 3),
                Cell::Int(p.unknowns as i64),
                Cell::sci(p.truncation, 3),
                Cell::sci(p.error_l2, 3),
                Cell::sci(p.error_linf, 3),
                Cell::fixed(p.error_l2 / p.truncation, 3),
                if k == 0 { Cell::Empty } else { Cell::fixed(orders[k - 1], 2) },
                Cell::fixed(p.radius, 6),
                Cell::fixed(p.smallest, 4),
                Cell::sci(gap, 3),
                Cell::fixed(gap / (p.dx * p.dx), 3),
                Cell::sci(2.0 * PI * PI / p.mean_sweep_diagonal, 3),
                Cell::fixed(p.contraction, 6),
                Cell::Int((std::f64::consts::LN_10 / -p.radius.ln()).ceil() as i64),
                Cell::sig(tau, 3),
                Cell::opt(p.jacobi_converged, |(d, _)| Cell::sci(d, 2)),
                Cell::opt(p.jacobi_converged, |(_, n)| Cell::Int(n as i64)),
                Cell::fixed(p.seconds, 2),
            ])?;
        }
    }
    table.write_csv(dir.join("ppe_mms.csv"))?;
    let fit_of = |points: &[MmsPoint], skip: usize, f: fn(&MmsPoint) -> f64| {
        let dx: Vec<f64> = points.iter().skip(skip).map(|p| p.dx).collect();
        let y: Vec<f64> = points.iter().skip(skip).map(f).collect();
        fit_order(&dx, &y)
    };
    let mut markdown = table.to_markdown();
    for (name, points) in &series {
        let error = fit_of(points, 1, |p| p.error_l2)?;
        let gap = fit_of(points, 0, |p| 1.0 - p.radius)?;
        let _ = writeln!(
            markdown,
            "\n{name}: solve error order {:.2} (fitted from Δx = {} down); 1 − ρ ∝ Δx^{:.2} (all Δx).",
            error.order, points[1].dx, gap.order
        );
    }
    markdown.push_str(
        "\nThe solve error follows the operator's truncation error (`solve / truncation` ≈ 1): at fixed h/Δx it \
         levels off at Morris' lattice error (≈ 1 % for the cubic spline at h/Δx = 1.3, zeroth order), with h ∝ Δx^½ \
         it falls at first order. The Jacobi iteration's slowest mode is the smooth one (ρ = largest eigenvalue; the \
         most oscillatory sits near −0.33 at h/Δx = 1.3) with 1 − ρ ≈ 2π²/W ∝ h² (Δx² at fixed h/Δx): \
         `sweeps_per_decade` is what one decade of error reduction costs, and `tau_cfl0.1` the time over which one sweep per step of Δt = 0.1 h/U (U = 1 m/s) relaxes \
         that mode by e — it grows as 1/Δx, and as the CFL number, which is why one sweep per step keeps up with the \
         flow only when Δt is small.\n",
    );
    std::fs::write(dir.join("ppe_mms.md"), &markdown)?;

    let plots = dir.join("plots");
    let convergence: Vec<ConvergenceSeries> = series
        .iter()
        .flat_map(|(name, points)| {
            let dx: Vec<f64> = points.iter().map(|p| p.dx).collect();
            [
                ConvergenceSeries::new(
                    format!("direct solve, {name}"),
                    dx.clone(),
                    points.iter().map(|p| p.error_l2).collect::<Vec<_>>(),
                ),
                ConvergenceSeries::new(
                    format!("truncation, {name}"),
                    dx,
                    points.iter().map(|p| p.truncation).collect::<Vec<_>>(),
                )
                .without_fit(),
            ]
        })
        .collect();
    loglog_convergence(
        &plots,
        "ppe_mms_convergence",
        &convergence,
        &ConvergencePlotOptions::new("PPE with Dirichlet layer, p = sin πx sin πy: relative L2 error")
            .labels("particle spacing Δx [m]", "relative L2 error")
            .reference_slopes(&[1.0, 2.0]),
    )?;
    let gaps: Vec<ConvergenceSeries> = series
        .iter()
        .map(|(name, points)| {
            ConvergenceSeries::new(
                format!("1 − ρ, {name}"),
                points.iter().map(|p| p.dx).collect::<Vec<_>>(),
                points.iter().map(|p| 1.0 - p.radius).collect::<Vec<_>>(),
            )
        })
        .collect();
    loglog_convergence(
        &plots,
        "jacobi_spectral_gap",
        &gaps,
        &ConvergencePlotOptions::new("Jacobi iteration of the PPE: 1 − spectral radius")
            .labels("particle spacing Δx [m]", "1 − ρ")
            .reference_slopes(&[2.0]),
    )?;
    println!(
        "ppe-mms: {} resolutions in {:.1} s",
        fixed_cells.len() + growing_cells.len(),
        series.iter().flat_map(|s| &s.1).map(|p| p.seconds).sum::<f64>()
    );
    Ok(markdown)
}

/// Runs the study; with `--set`/`--unset` into `jacobi-lag_<changes>/` ([`crate::common::SceneSets`]).
pub fn run(args: &SceneArgs) -> Result<()> {
    let dir = args.sets.study_dir(&args.common.results, "jacobi-lag")?;
    std::fs::create_dir_all(dir.join("plots")).with_context(|| format!("creating {}", dir.display()))?;
    let cfls = [0.025, 0.05, 0.1];
    let end = 0.5;
    let (cavity_dx, tgv_dx, sweeps): (Vec<f64>, Vec<f64>, Vec<usize>) = if args.common.quick {
        (vec![0.04, 0.02], vec![1.0 / 25.0, 1.0 / 50.0], vec![2, 4])
    } else {
        (vec![0.02, 0.01, 0.005], vec![1.0 / 25.0, 1.0 / 50.0, 1.0 / 100.0], vec![2, 4, 8])
    };
    let mut cases = Vec::new();
    for (flow, dxs) in [(Flow::Cavity, &cavity_dx), (Flow::TaylorGreen, &tgv_dx)] {
        for &dx in dxs.iter() {
            for &cfl in &cfls {
                cases.push(Case { flow, dx, cfl, pressure: Pressure::Sweeps(1), end });
            }
        }
        // Sweeps per step at the middle resolution (the coarser one in --quick), CFL 0.1, the
        // semi-implicit scheme solved directly there (the measure's floor) and δ-SPH at its
        // acoustic CFL 0.2 (the divergence it leaves).
        let dx = dxs[(dxs.len() - 1) / 2];
        cases.extend(sweeps.iter().map(|&k| Case { flow, dx, cfl: 0.1, pressure: Pressure::Sweeps(k), end }));
        cases.push(Case { flow, dx, cfl: 0.1, pressure: Pressure::Solved, end });
        cases.push(Case { flow, dx, cfl: DELTA_SPH_CFL, pressure: Pressure::DeltaSph, end });
    }
    let runs = cases.into_iter().map(|case| run_case(case, &args.sets)).collect::<Result<Vec<_>>>()?;

    // The explicit runs in `table`, the semi-implicit ones (the measure's floor) in `floor`.
    let explicit: Vec<&Run> = runs.iter().filter(|r| matches!(r.case.pressure, Pressure::Sweeps(_))).collect();
    let solved: Vec<&Run> = runs.iter().filter(|r| r.case.pressure == Pressure::Solved).collect();
    let table = runs_table(&explicit)?;
    table.write_csv(dir.join("table.csv"))?;
    table.write_markdown(dir.join("table.md"))?;
    let floor = runs_table(&solved)?;
    floor.write_csv(dir.join("floor.csv"))?;
    floor.write_markdown(dir.join("floor.md"))?;
    series_csv(&runs, &dir.join("lag_series.csv"))?;
    let steady = steady_pressure::compare(args.common.quick, &args.sets, &dir)?;
    let mut summary = String::from("# Jacobi lag of the explicit ISPH\n\n");
    summary += &reading(&runs, &steady);
    summary += "\n";
    for (flow, dxs) in [(Flow::Cavity, &cavity_dx), (Flow::TaylorGreen, &tgv_dx)] {
        summary += &lag_by_dx_and_cfl(&runs, flow, dxs, &cfls, &dir)?;
        lag_over_time(&runs, flow, &dir)?;
    }
    summary += "### Sweeps per step\n\n";
    summary += &sweeps_table(&runs, &dir)?;
    summary += "\n### The measure's floor: semi-implicit ISPH solved directly\n\n";
    summary += &floor.to_markdown();
    summary += "\n### The divergence each scheme leaves\n\n";
    summary += "RMS over the fluid of the renormalised velocity divergence `Σ_j V_j (u_j − u_i)·(L_iᵀ ∇W_ij)` (exact for \
                linear fields) at the end of a step, the same with the difference divergence `Σ_j V_j (u_j − u_i)·∇W_ij` \
                (the PPE source's form, eq 13), and of the Shepard density error `Σ_j m_j W_ij/ρ0 − 1`; medians over \
                the second half of each run (U = 1 m/s, L = 1 m in both flows).\n\n";
    summary += &divergence_table(&runs, &dir)?;
    summary += "\n### The explicit pressure against the semi-implicit one at steady state\n\n";
    summary += &steady.markdown;
    summary += "\n## Manufactured PPE with a Dirichlet layer\n\n";
    summary += &ppe_mms(args.common.quick, &dir)?;
    std::fs::write(dir.join("summary.md"), &summary)?;
    println!("{summary}");
    println!("wrote {}", dir.display());
    Ok(())
}
