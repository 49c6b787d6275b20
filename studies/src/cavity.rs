//! `study cavity`: the lid-driven cavity (paper section 7.1) at Re = 100 and Re = 1000
//! against Ghia, Ghia & Shin (1982): u on the vertical centre line, v on the horizontal one,
//! and the pressure on y = 0.5 (no reference: the paper compares it with a FVM code).
//!
//! The RMS deviation is taken over Ghia's points strictly inside the cavity (the two wall
//! points, where both solutions hold the boundary value exactly, are left out), with the SPH
//! profile linearly interpolated from the 101-point line probe at the end of the run.

use crate::common::{interpolate_linear, read_line_samples, read_reference, run_scene, scene, Line, SceneSets};
use crate::CommonArgs;

use anyhow::{bail, Context, Result};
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

/// The centre-line profiles averaged over the probe samples of the last `window` seconds of
/// a cavity run (Ghia's solution is steady: the average keeps the steady profile and damps
/// the particle noise of one instant), their deviation from Ghia et al., and how steady they
/// are.
pub struct AveragedGhiaDeviation {
    pub rms_u: f64,
    pub rms_v: f64,
    /// The probe samples averaged, and the first and last of their times [s].
    pub samples: usize,
    pub from: f64,
    pub to: f64,
    /// RMS difference of the last sample's u profile from the average: the noise of one instant.
    pub instant_noise_u: f64,
    /// RMS difference between the u profile averaged over the window and over the window
    /// before it: how far the flow still is from steady (NaN if the run is shorter than two
    /// windows).
    pub drift_u: f64,
    pub u_line: Line,
    pub v_line: Line,
}

/// The probe samples of one line probe in `run_dir` as `(time, line)` pairs.
fn line_samples(run_dir: &Path, probe: &str, axis: usize, component: usize) -> Result<Vec<(f64, Line)>> {
    let samples = read_line_samples(&run_dir.join(format!("probes/{probe}.csv")), axis, component)?;
    anyhow::ensure!(!samples.is_empty(), "{}: no samples of probe {probe}", run_dir.display());
    Ok(samples)
}

/// The pointwise mean of the samples with time in `[from, to]` (the probe's points are fixed).
fn mean_line(samples: &[(f64, Line)], from: f64, to: f64) -> Option<(usize, Line)> {
    let chosen: Vec<&Line> = samples.iter().filter(|(t, _)| *t >= from && *t <= to).map(|(_, l)| l).collect();
    let first = chosen.first()?;
    let n = chosen.len() as f64;
    let mean = |field: fn(&Line) -> &Vec<f64>| -> Vec<f64> {
        (0..field(first).len()).map(|i| chosen.iter().map(|l| field(l)[i]).sum::<f64>() / n).collect()
    };
    Some((
        chosen.len(),
        Line { coordinate: first.coordinate.clone(), value: mean(|l| &l.value), pressure: mean(|l| &l.pressure) },
    ))
}

/// RMS over the points of the difference of two samples of one line probe.
fn rms_difference(a: &[f64], b: &[f64]) -> f64 {
    (a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / a.len() as f64).sqrt()
}

/// Columns of a reference table, one `Vec` per column.
type Columns = Vec<Vec<f64>>;

/// Ghia et al.'s `(y, u)` and `(x, v)` columns at `reynolds`.
fn ghia_columns(reynolds: u32) -> Result<(Columns, Columns)> {
    Ok((
        read_reference("ghia1982_u_centerline.csv", &["y", &format!("u_Re{reynolds}")])?,
        read_reference("ghia1982_v_centerline.csv", &["x", &format!("v_Re{reynolds}")])?,
    ))
}

/// Reads the last centre-line samples of the cavity run in `run_dir` and compares them with
/// Ghia et al.'s profiles at `reynolds`.
pub fn ghia_deviation(run_dir: &Path, reynolds: u32) -> Result<GhiaDeviation> {
    let last = |samples: Vec<(f64, Line)>| samples.into_iter().last().map(|s| s.1);
    let u_line = last(line_samples(run_dir, "u_vertical_centreline", 1, 0)?).context("no u profile")?;
    let v_line = last(line_samples(run_dir, "v_horizontal_centreline", 0, 1)?).context("no v profile")?;
    let (ghia_u, ghia_v) = ghia_columns(reynolds)?;
    let (rms_u, max_u) = rms_deviation(&u_line.coordinate, &u_line.value, &ghia_u[0], &ghia_u[1]);
    let (rms_v, max_v) = rms_deviation(&v_line.coordinate, &v_line.value, &ghia_v[0], &ghia_v[1]);
    Ok(GhiaDeviation { rms_u, max_u, rms_v, max_v, u_line, v_line, ghia_u, ghia_v })
}

/// The centre-line profiles of the cavity run in `run_dir` averaged over its last `window`
/// seconds of probe samples, compared with Ghia et al.'s at `reynolds`.
pub fn averaged_ghia_deviation(run_dir: &Path, reynolds: u32, window: f64) -> Result<AveragedGhiaDeviation> {
    let u_samples = line_samples(run_dir, "u_vertical_centreline", 1, 0)?;
    let v_samples = line_samples(run_dir, "v_horizontal_centreline", 0, 1)?;
    let end = u_samples.last().expect("not empty").0;
    let from = end - window;
    let (samples, u_line) = mean_line(&u_samples, from, end).expect("the last sample is in the window");
    let (_, v_line) = mean_line(&v_samples, from, end).context("no v samples in the averaging window")?;
    let first_time = u_samples.iter().find(|(t, _)| *t >= from).expect("the last sample is in the window").0;
    let drift_u = match mean_line(&u_samples, from - window, from - 1e-9 * window) {
        Some((_, before)) if u_samples[0].0 <= from - window => rms_difference(&before.value, &u_line.value),
        _ => f64::NAN,
    };
    let instant_noise_u = rms_difference(&u_samples.last().expect("not empty").1.value, &u_line.value);
    let (ghia_u, ghia_v) = ghia_columns(reynolds)?;
    let (rms_u, _) = rms_deviation(&u_line.coordinate, &u_line.value, &ghia_u[0], &ghia_u[1]);
    let (rms_v, _) = rms_deviation(&v_line.coordinate, &v_line.value, &ghia_v[0], &ghia_v[1]);
    Ok(AveragedGhiaDeviation {
        rms_u,
        rms_v,
        samples,
        from: first_time,
        to: end,
        instant_noise_u,
        drift_u,
        u_line,
        v_line,
    })
}

/// Options of `study cavity`.
#[derive(clap::Args, Debug, Clone)]
pub struct CavityArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Particle spacings of the full study [m], each a run at each Reynolds number (the
    /// paper's is 0.005: 40,000 particles); the RMS targets are judged only at 0.005.
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.005])]
    pub dx: Vec<f64>,
    /// Only these Reynolds numbers (default both).
    #[arg(long, value_enum, value_delimiter = ',')]
    pub re: Vec<Reynolds>,
    #[command(flatten)]
    pub sets: SceneSets,
    /// The centre-line profiles are also averaged over the probe samples of the run's last
    /// this many seconds [s] and compared with Ghia's (beside the last instant's).
    #[arg(long, default_value_t = 5.0)]
    pub average_window: f64,
    /// Run nothing: recompute the tables and plots from the runs these options name, already
    /// under `--results`.
    #[arg(long)]
    pub analyse_only: bool,
}

/// `--re`: the Reynolds numbers of the cavity scenes.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reynolds {
    /// `cavity_re100.toml`, to 30 s.
    #[value(name = "100")]
    Re100,
    /// `cavity_re1000.toml`, to 50 s.
    #[value(name = "1000")]
    Re1000,
}

impl Reynolds {
    /// The Reynolds number.
    pub fn number(self) -> u32 {
        match self {
            Reynolds::Re100 => 100,
            Reynolds::Re1000 => 1000,
        }
    }
}

pub fn run(args: &CavityArgs) -> Result<()> {
    if !(args.average_window.is_finite() && args.average_window >= 0.0) {
        bail!("`--average-window` must be a time of at least 0 s, got {}", args.average_window);
    }
    if let Some(dx) = args.dx.iter().find(|dx| !(dx.is_finite() && **dx > 0.0)) {
        bail!("`--dx` must be positive spacings [m], got {dx}");
    }
    let dir = args.common.results.join("cavity");
    let suffix = args.sets.label()?;
    let cases: Vec<Case> = if args.common.quick {
        vec![Case { reynolds: 100, dx: 0.02, end: 10.0, target: None }]
    } else {
        let mut cases = Vec::new();
        for &dx in &args.dx {
            let at_paper_resolution = (dx - 0.005).abs() < 1e-12;
            cases.extend(
                [(Reynolds::Re100, 30.0, 0.01), (Reynolds::Re1000, 50.0, 0.02)]
                    .into_iter()
                    .filter(|(re, _, _)| args.re.is_empty() || args.re.contains(re))
                    .map(|(re, end, target)| Case {
                        reynolds: re.number(),
                        dx,
                        end,
                        target: at_paper_resolution.then_some(target),
                    }),
            );
        }
        cases
    };
    let mut table = Table::new([
        "run",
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
        "average_from_s",
        "average_samples",
        "rms_u_averaged",
        "rms_v_averaged",
        "instant_noise_u",
        "drift_u_between_windows",
        "target_rms_u",
        "meets_target",
        "meets_target_averaged",
    ]);
    for case in &cases {
        let mut s = scene(&format!("cavity_re{}.toml", case.reynolds))?;
        s.resolution.dx = case.dx;
        s.time.end = case.end;
        let s = args.sets.apply(&s)?;
        let label = format!("re{}_dx{}{suffix}", case.reynolds, case.dx);
        let run_dir = dir.join(&label);
        if !args.analyse_only {
            run_scene::<2>(&s, &run_dir, &label, &mut Silent)?;
        }
        let run = crate::common::SummaryFigures::read(&run_dir)?;
        let GhiaDeviation { rms_u, max_u, rms_v, max_v, u_line, v_line, ghia_u, ghia_v } =
            ghia_deviation(&run_dir, case.reynolds)?;
        let averaged = averaged_ghia_deviation(&run_dir, case.reynolds, args.average_window)?;
        let verdict = |rms: f64| {
            Cell::text(match case.target {
                Some(t) if rms <= t => "yes",
                Some(_) => "no",
                None => "-",
            })
        };
        table.push_row(vec![
            Cell::text(&label),
            Cell::Int(case.reynolds as i64),
            Cell::sig(case.dx, 3),
            Cell::Int(run.particles as i64),
            Cell::fixed(run.simulated_time, 2),
            Cell::Int(run.steps as i64),
            Cell::fixed(run.wall_seconds, 1),
            Cell::fixed(run.particle_steps_per_second / 1e6, 2),
            Cell::fixed(rms_u, 4),
            Cell::fixed(max_u, 4),
            Cell::fixed(rms_v, 4),
            Cell::fixed(max_v, 4),
            Cell::fixed(averaged.from, 2),
            Cell::Int(averaged.samples as i64),
            Cell::fixed(averaged.rms_u, 4),
            Cell::fixed(averaged.rms_v, 4),
            Cell::fixed(averaged.instant_noise_u, 4),
            Cell::fixed(averaged.drift_u, 4),
            Cell::opt(case.target, |t| Cell::fixed(t, 3)),
            verdict(rms_u),
            verdict(averaged.rms_u),
        ])?;
        let plots = dir.join("plots");
        let name = &label;
        let profiles = [
            ("u_vertical_centreline", "u on x = 0.5", "y", "u / U", &u_line, &averaged.u_line, &ghia_u),
            ("v_horizontal_centreline", "v on y = 0.5", "x", "v / U", &v_line, &averaged.v_line, &ghia_v),
        ];
        for (probe, what, axis, value, instant, mean, ghia) in profiles {
            line_plot(
                &plots,
                &format!("{name}_{probe}"),
                &[
                    XySeries::new(
                        format!("explicit ISPH, Δx = {}, t = {}", case.dx, s.time.end),
                        instant.coordinate.clone(),
                        instant.value.clone(),
                    ),
                    XySeries::new(
                        format!("mean over t = {:.1}–{:.1}", averaged.from, averaged.to),
                        mean.coordinate.clone(),
                        mean.value.clone(),
                    ),
                ],
                &[XySeries::new("Ghia et al. 1982", ghia[0].clone(), ghia[1].clone())],
                &LinePlotOptions::new(
                    format!("Cavity Re = {}: {what} (t = {})", case.reynolds, s.time.end),
                    axis,
                    value,
                ),
            )?;
        }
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
                format!("Cavity Re = {}: p on y = 0.5 (t = {})", case.reynolds, s.time.end),
                "x",
                "p / (ρ U²)",
            ),
        )?;
        println!(
            "{label}: RMS deviation from Ghia: u {rms_u:.4}, v {rms_v:.4}; averaged over t = {:.1}–{:.1}: u {:.4}, v {:.4}",
            averaged.from, averaged.to, averaged.rms_u, averaged.rms_v
        );
    }
    // `table.*` holds this invocation; a copy tagged by resolution keeps the paper's Δx
    // table when another Δx is run later.
    let spacings: Vec<String> = args.dx.iter().map(f64::to_string).collect();
    let tag = if args.common.quick { "quick".to_string() } else { format!("dx{}{suffix}", spacings.join(",")) };
    for name in ["table".to_string(), format!("table_{tag}")] {
        table.write_csv(dir.join(format!("{name}.csv")))?;
        table.write_markdown(dir.join(format!("{name}.md")))?;
    }
    println!("wrote {}", dir.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(values: &[f64]) -> Line {
        Line {
            coordinate: (0..values.len()).map(|i| i as f64).collect(),
            value: values.to_vec(),
            pressure: values.iter().map(|v| 2.0 * v).collect(),
        }
    }

    #[test]
    fn the_mean_line_averages_only_the_samples_in_the_window() {
        let samples = vec![(1.0, line(&[100.0, 100.0])), (2.0, line(&[1.0, 2.0])), (3.0, line(&[3.0, 6.0]))];
        let (n, mean) = mean_line(&samples, 1.5, 3.0).unwrap();
        assert_eq!(n, 2);
        assert_eq!(mean.value, vec![2.0, 4.0]);
        assert_eq!(mean.pressure, vec![4.0, 8.0]);
        assert!(mean_line(&samples, 3.5, 4.0).is_none());
        assert!((rms_difference(&[1.0, 1.0], &[2.0, 0.0]) - 1.0).abs() < 1e-15);
    }
}
