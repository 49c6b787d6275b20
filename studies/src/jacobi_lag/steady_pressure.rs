//! The explicit pressure against the semi-implicit one on the same flow at steady state: the
//! lid-driven cavity at Re = 100 run to `t = 20` s by explicit ISPH (one Jacobi sweep per step,
//! the scene as it is) and by semi-implicit ISPH_DF solved directly, everything else equal
//! (Δx, CFL, shifting, background pressure). The paper's Figure 2 compares its explicit
//! pressure with a reference solver's in the same spirit.
//!
//! Both runs sample `p` on the two centre lines (`x = 0.5` and `y = 0.5`, 101 points each,
//! Shepard-interpolated) every [`PROBE_INTERVAL`]; the profiles are averaged over the last
//! [`WINDOW`] seconds (the flow is steady, the average removes the particle noise of one instant).
//! Each scheme fixes the pressure's level its own way, so each profile is compared as `p − p̄`,
//! `p̄` the mean over its own points of both lines; points within 0.05 of a wall are left out
//! (the kernel support reaches the ghosts there, and the pressure's corner singularities are
//! the lid's). The difference is `RMS((p_e − p̄_e) − (p_s − p̄_s)) / (ρ U²)` with `U = 1` m/s
//! the lid speed and `ρ = 1` kg/m³; beside it the semi-implicit profile's own RMS variation
//! `RMS(p_s − p̄_s) / (ρ U²)`, the scale the difference is read against.

use crate::cavity::{averaged_ghia_deviation, AveragedGhiaDeviation};
use crate::common::{run_scene, scene, SceneSets};
use anyhow::{Context, Result};
use exisph::config::{SchemeSpec, SemiImplicitIsphConfig};
use exisph::ppe::{PpeSolver, PpeVariant};
use exisph::runner::Silent;
use exisph_analysis::plot::{line_plot, LinePlotOptions, XySeries};
use exisph_analysis::table::{Cell, Table};
use std::fmt::Write as _;
use std::path::Path;

/// Time between the centre-line samples [s].
const PROBE_INTERVAL: f64 = 0.25;
/// The averaging window at the end of the full runs [s].
const WINDOW: f64 = 5.0;
/// Points closer than this to a wall are left out of the comparison [m].
const WALL_MARGIN: f64 = 0.05;
/// `ρ U²` of the cavity scene (ρ = 1 kg/m³, lid at 1 m/s) [Pa].
const DYNAMIC_PRESSURE: f64 = 1.0;

/// One scheme's run: its centre-line profiles averaged over the window and what it cost.
struct SteadyRun {
    scheme: &'static str,
    deviation: AveragedGhiaDeviation,
    steps: u64,
    wall_seconds: f64,
}

/// `p − p̄` on the interior points of both centre lines of `run` (vertical line first),
/// `p̄` the mean over those points.
fn relative_pressure(run: &AveragedGhiaDeviation) -> (Vec<f64>, Vec<f64>) {
    let interior = |line: &crate::common::Line| -> Vec<(f64, f64)> {
        line.coordinate
            .iter()
            .zip(&line.pressure)
            .filter(|(s, p)| (WALL_MARGIN..=1.0 - WALL_MARGIN).contains(*s) && p.is_finite())
            .map(|(s, p)| (*s, *p))
            .collect()
    };
    let points: Vec<(f64, f64)> = interior(&run.u_line).into_iter().chain(interior(&run.v_line)).collect();
    let mean = points.iter().map(|p| p.1).sum::<f64>() / points.len() as f64;
    points.iter().map(|(s, p)| (*s, p - mean)).unzip()
}

fn rms(values: impl Iterator<Item = f64>) -> f64 {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    (sum / n as f64).sqrt()
}

/// The comparison's headline and its tables.
pub struct SteadyPressure {
    pub dx: f64,
    pub end: f64,
    /// `RMS((p_e − p̄_e) − (p_s − p̄_s)) / (ρ U²)` over both lines.
    pub difference: f64,
    /// `RMS(p_s − p̄_s) / (ρ U²)` over both lines.
    pub semi_implicit_variation: f64,
    /// `RMS(p_e − p̄_e) / (ρ U²)` over both lines.
    pub explicit_variation: f64,
    pub markdown: String,
}

/// Runs both schemes (Δx = 0.01 to t = 20 s; `--quick` Δx = 0.04 to 4 s) under
/// `dir/steady_pressure/`; writes `steady_pressure.{csv,md}`, `steady_pressure_runs.csv` and
/// `plots/steady_pressure_*`.
pub fn compare(quick: bool, sets: &SceneSets, dir: &Path) -> Result<SteadyPressure> {
    let (dx, end, window) = if quick { (0.04, 4.0, 2.0) } else { (0.01, 20.0, WINDOW) };
    let run_one = |name: &'static str, semi_implicit: bool| -> Result<SteadyRun> {
        let mut s = scene("cavity_re100.toml")?;
        s.resolution.dx = dx;
        s.time.end = end;
        s.output.probe_interval = Some(PROBE_INTERVAL);
        s.output.snapshot_interval = None;
        if semi_implicit {
            s.scheme = SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig {
                variant: PpeVariant::DivergenceFree,
                solver: PpeSolver::Direct,
            });
        }
        let s = sets.apply(&s)?;
        let run_dir = dir.join("steady_pressure").join(name);
        let label = format!("steady_pressure_{name}_dx{dx}");
        let outcome = run_scene::<2>(&s, &run_dir, &label, &mut Silent)?;
        let deviation = averaged_ghia_deviation(&run_dir, 100, window)
            .with_context(|| format!("reading the centre lines of {}", run_dir.display()))?;
        Ok(SteadyRun {
            scheme: name,
            deviation,
            steps: outcome.summary.steps,
            wall_seconds: outcome.summary.wall_seconds,
        })
    };
    let explicit = run_one("explicit_k1", false)?;
    let solved = run_one("semi_implicit_solved", true)?;
    let (coordinates, p_explicit) = relative_pressure(&explicit.deviation);
    let (_, p_solved) = relative_pressure(&solved.deviation);
    anyhow::ensure!(
        p_explicit.len() == p_solved.len() && !p_solved.is_empty(),
        "the two runs' centre lines have different interior points ({} and {})",
        p_explicit.len(),
        p_solved.len()
    );
    let vertical =
        explicit.deviation.u_line.coordinate.iter().filter(|s| (WALL_MARGIN..=1.0 - WALL_MARGIN).contains(*s)).count();
    let difference =
        |range: std::ops::Range<usize>| rms(range.clone().map(|i| p_explicit[i] - p_solved[i])) / DYNAMIC_PRESSURE;
    let size = |p: &[f64], range: std::ops::Range<usize>| rms(range.map(|i| p[i])) / DYNAMIC_PRESSURE;
    let n = p_solved.len();
    let mut table = Table::new([
        "line",
        "points",
        "rms_difference_over_rho_u2",
        "rms_semi_implicit_variation_over_rho_u2",
        "rms_explicit_variation_over_rho_u2",
        "difference_over_semi_implicit_variation",
    ]);
    for (line, range) in [("x = 0.5 (vertical)", 0..vertical), ("y = 0.5 (horizontal)", vertical..n), ("both", 0..n)] {
        let d = difference(range.clone());
        let s = size(&p_solved, range.clone());
        table.push_row(vec![
            Cell::text(line),
            Cell::Int(range.len() as i64),
            Cell::sci(d, 3),
            Cell::sci(s, 3),
            Cell::sci(size(&p_explicit, range), 3),
            Cell::fixed(d / s, 3),
        ])?;
    }
    table.write_csv(dir.join("steady_pressure.csv"))?;
    let mut runs_table = Table::new([
        "scheme",
        "dx",
        "t_end",
        "steps",
        "wall_s",
        "averaged_from_s",
        "samples",
        "rms_u_vs_ghia",
        "rms_v_vs_ghia",
    ]);
    for run in [&explicit, &solved] {
        runs_table.push_row(vec![
            Cell::text(run.scheme),
            Cell::sig(dx, 4),
            Cell::sig(end, 4),
            Cell::Int(run.steps as i64),
            Cell::fixed(run.wall_seconds, 1),
            Cell::fixed(run.deviation.from, 2),
            Cell::Int(run.deviation.samples as i64),
            Cell::sci(run.deviation.rms_u, 3),
            Cell::sci(run.deviation.rms_v, 3),
        ])?;
    }
    runs_table.write_csv(dir.join("steady_pressure_runs.csv"))?;
    let plots = dir.join("plots");
    for (name, what, range) in [("vertical", "x = 0.5", 0..vertical), ("horizontal", "y = 0.5", vertical..n)] {
        let x: Vec<f64> = coordinates[range.clone()].to_vec();
        line_plot(
            &plots,
            &format!("steady_pressure_{name}_centreline"),
            &[
                XySeries::new("explicit ISPH, 1 sweep", x.clone(), p_explicit[range.clone()].to_vec()),
                XySeries::new("semi-implicit ISPH_DF, solved", x, p_solved[range].to_vec()),
            ],
            &[],
            &LinePlotOptions::new(
                format!("Cavity Re = 100, Δx = {dx}: p − p̄ on {what}, mean over the last {window} s"),
                if name == "vertical" { "y [m]" } else { "x [m]" },
                "(p − p̄) / (ρ U²)",
            ),
        )?;
    }
    let both = difference(0..n);
    let scale = size(&p_solved, 0..n);
    let mut markdown = String::new();
    let _ = writeln!(
        markdown,
        "Cavity Re = 100 at Δx = {dx} to t = {end} s, both schemes from the same scene; centre-line pressures \
         averaged over the last {window} s, each less its own mean, points within {WALL_MARGIN} m of a wall left \
         out. The explicit pressure differs from the semi-implicit one by {both:.3e} ρU² (RMS over both lines), \
         {:.2} times the semi-implicit profile's own variation ({scale:.3e} ρU²).\n",
        both / scale
    );
    markdown += &table.to_markdown();
    markdown += "\n";
    markdown += &runs_table.to_markdown();
    std::fs::write(dir.join("steady_pressure.md"), &markdown)?;
    Ok(SteadyPressure {
        dx,
        end,
        difference: both,
        semi_implicit_variation: scale,
        explicit_variation: size(&p_explicit, 0..n),
        markdown,
    })
}
