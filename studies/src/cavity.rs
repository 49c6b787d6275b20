//! `study cavity`: the lid-driven cavity (paper section 7.1) at Re = 100 and Re = 1000
//! against Ghia, Ghia & Shin (1982): u on the vertical centre line, v on the horizontal one,
//! and the pressure on y = 0.5 (no reference: the paper compares it with a FVM code).
//!
//! The RMS deviation is taken over Ghia's points strictly inside the cavity (the two wall
//! points, where both solutions hold the boundary value exactly, are left out), with the SPH
//! profile linearly interpolated from the 101-point line probe at the end of the run.

use crate::common::{interpolate_linear, read_line_samples, read_reference, run_scene, scene, Line};
use crate::CommonArgs;

use anyhow::{Context, Result};
use exisph::runner::Silent;
use exisph_analysis::plot::{line_plot, LinePlotOptions, XySeries};
use exisph_analysis::table::{Cell, Table};
use std::path::Path;

struct Case {
    reynolds: u32,
    dx: f64,
    end: f64,
    /// The RMS target for the u profile, if the issue sets one at this resolution.
    target: Option<f64>,
}

/// RMS over the interior reference points of `sph(x) − reference(x)`.
fn rms_deviation(sph_x: &[f64], sph_y: &[f64], ref_x: &[f64], ref_y: &[f64]) -> (f64, f64) {
    let interior: Vec<(f64, f64)> =
        ref_x.iter().zip(ref_y).filter(|(x, _)| **x > 1e-9 && **x < 1.0 - 1e-9).map(|(x, y)| (*x, *y)).collect();
    let deviations: Vec<f64> = interior.iter().map(|(x, y)| interpolate_linear(sph_x, sph_y, *x) - y).collect();
    let rms = (deviations.iter().map(|d| d * d).sum::<f64>() / deviations.len() as f64).sqrt();
    (rms, deviations.iter().fold(0.0, |m, d| f64::max(m, d.abs())))
}

/// The centre-line profiles at the end of a cavity run and their deviation from Ghia et al.
pub struct GhiaDeviation {
    pub rms_u: f64,
    pub max_u: f64,
    pub rms_v: f64,
    pub max_v: f64,
    pub u_line: Line,
    pub v_line: Line,
    /// Ghia's `(y, u)` and `(x, v)` columns.
    pub ghia_u: Vec<Vec<f64>>,
    pub ghia_v: Vec<Vec<f64>>,
}

/// Reads the last centre-line samples of the cavity run in `run_dir` and compares them with
/// Ghia et al.'s profiles at `reynolds`.
pub fn ghia_deviation(run_dir: &Path, reynolds: u32) -> Result<GhiaDeviation> {
    let last = |samples: Vec<(f64, Line)>| samples.into_iter().last().map(|s| s.1);
    let u_line =
        last(read_line_samples(&run_dir.join("probes/u_vertical_centreline.csv"), 1, 0)?).context("no u profile")?;
    let v_line =
        last(read_line_samples(&run_dir.join("probes/v_horizontal_centreline.csv"), 0, 1)?).context("no v profile")?;
    let ghia_u = read_reference("ghia1982_u_centerline.csv", &["y", &format!("u_Re{reynolds}")])?;
    let ghia_v = read_reference("ghia1982_v_centerline.csv", &["x", &format!("v_Re{reynolds}")])?;
    let (rms_u, max_u) = rms_deviation(&u_line.coordinate, &u_line.value, &ghia_u[0], &ghia_u[1]);
    let (rms_v, max_v) = rms_deviation(&v_line.coordinate, &v_line.value, &ghia_v[0], &ghia_v[1]);
    Ok(GhiaDeviation { rms_u, max_u, rms_v, max_v, u_line, v_line, ghia_u, ghia_v })
}

/// Options of `study cavity`.
#[derive(clap::Args, Debug, Clone)]
pub struct CavityArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Particle spacing of the full study (the paper's is 0.005: 40,000 particles); the
    /// RMS targets are judged only at 0.005.
    #[arg(long, default_value_t = 0.005)]
    pub dx: f64,
    /// Only this Reynolds number (100 or 1000).
    #[arg(long)]
    pub re: Option<u32>,
}

pub fn run(args: &CavityArgs) -> Result<()> {
    let dir = args.common.results.join("cavity");
    let at_paper_resolution = (args.dx - 0.005).abs() < 1e-12;
    let cases: Vec<Case> = if args.common.quick {
        vec![Case { reynolds: 100, dx: 0.02, end: 10.0, target: None }]
    } else {
        [(100, 30.0, 0.01), (1000, 50.0, 0.02)]
            .into_iter()
            .filter(|(re, _, _)| args.re.is_none_or(|only| only == *re))
            .map(|(reynolds, end, target)| Case {
                reynolds,
                dx: args.dx,
                end,
                target: at_paper_resolution.then_some(target),
            })
            .collect()
    };
    let mut table = Table::new([
        "Re",
        "dx",
        "particles",
        "t_end",
        "steps",
        "wall_s",
        "Mparticle_steps_per_s",
        "rms_u_vs_ghia",
        "max_u_dev",
        "rms_v_vs_ghia",
        "max_v_dev",
        "target_rms_u",
        "meets_target",
    ]);
    for case in &cases {
        let mut s = scene(&format!("cavity_re{}.toml", case.reynolds))?;
        s.resolution.dx = case.dx;
        s.time.end = case.end;
        let label = format!("re{}_dx{}", case.reynolds, case.dx);
        let outcome = run_scene::<2>(&s, &dir.join(&label), &label, &mut Silent)?;
        let GhiaDeviation { rms_u, max_u, rms_v, max_v, u_line, v_line, ghia_u, ghia_v } =
            ghia_deviation(&dir.join(&label), case.reynolds)?;
        table.push_row(vec![
            Cell::Int(case.reynolds as i64),
            Cell::sig(case.dx, 3),
            Cell::Int(outcome.summary.particles as i64),
            Cell::fixed(outcome.summary.simulated_time, 2),
            Cell::Int(outcome.summary.steps as i64),
            Cell::fixed(outcome.summary.wall_seconds, 1),
            Cell::fixed(outcome.summary.particle_steps_per_second / 1e6, 2),
            Cell::fixed(rms_u, 4),
            Cell::fixed(max_u, 4),
            Cell::fixed(rms_v, 4),
            Cell::fixed(max_v, 4),
            Cell::opt(case.target, |t| Cell::fixed(t, 3)),
            Cell::text(match case.target {
                Some(t) if rms_u <= t => "yes",
                Some(_) => "no",
                None => "-",
            }),
        ])?;
        let plots = dir.join("plots");
        let name = format!("re{}", case.reynolds);
        line_plot(
            &plots,
            &format!("{name}_u_vertical_centreline"),
            &[XySeries::new(
                format!("explicit ISPH, Δx = {}", case.dx),
                u_line.coordinate.clone(),
                u_line.value.clone(),
            )],
            &[XySeries::new("Ghia et al. 1982", ghia_u[0].clone(), ghia_u[1].clone())],
            &LinePlotOptions::new(
                format!("Cavity Re = {}: u on x = 0.5 (t = {})", case.reynolds, case.end),
                "y",
                "u / U",
            ),
        )?;
        line_plot(
            &plots,
            &format!("{name}_v_horizontal_centreline"),
            &[XySeries::new(
                format!("explicit ISPH, Δx = {}", case.dx),
                v_line.coordinate.clone(),
                v_line.value.clone(),
            )],
            &[XySeries::new("Ghia et al. 1982", ghia_v[0].clone(), ghia_v[1].clone())],
            &LinePlotOptions::new(
                format!("Cavity Re = {}: v on y = 0.5 (t = {})", case.reynolds, case.end),
                "x",
                "v / U",
            ),
        )?;
        line_plot(
            &plots,
            &format!("{name}_pressure_horizontal_centreline"),
            &[XySeries::new(
                format!("explicit ISPH, Δx = {}", case.dx),
                v_line.coordinate.clone(),
                v_line.pressure.clone(),
            )],
            &[],
            &LinePlotOptions::new(
                format!("Cavity Re = {}: p on y = 0.5 (t = {})", case.reynolds, case.end),
                "x",
                "p / (ρ U²)",
            ),
        )?;
        println!("{label}: RMS deviation from Ghia: u {rms_u:.4}, v {rms_v:.4}");
    }
    // `table.*` holds this invocation; a copy tagged by resolution keeps the paper's Δx
    // table when another Δx is run later.
    let tag = if args.common.quick { "quick".to_string() } else { format!("dx{}", args.dx) };
    for name in ["table".to_string(), format!("table_{tag}")] {
        table.write_csv(dir.join(format!("{name}.csv")))?;
        table.write_markdown(dir.join(format!("{name}.md")))?;
    }
    println!("wrote {}", dir.display());
    Ok(())
}
