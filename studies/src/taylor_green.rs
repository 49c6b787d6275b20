//! `study taylor-green`: the 2D Taylor–Green vortex at Re = 100 against the exact solution
//! (`studies/reference/analytic_cases.md` §1): decay of the maximum speed, L2 velocity error
//! over time, and the L2 error at t = 1 against resolution with its fitted order.

use crate::common::{run_scene, scene};
use crate::SceneArgs;
use anyhow::Result;
use exisph::config::Scene;
use exisph::output::probes::ProbeSet;
use exisph::runner::Observer;
use exisph::simulation::Simulation;
use exisph_analysis::convergence::fit_order;
use exisph_analysis::plot::{
    line_plot, loglog_convergence, ConvergencePlotOptions, ConvergenceSeries, LinePlotOptions, XySeries,
};
use exisph_analysis::table::{Cell, Table};
use std::f64::consts::PI;

/// Records `u_max/U`, the exact decay and the relative L2 velocity error at each probe sample.
#[derive(Default)]
struct Recorder {
    decay_rate: f64,
    amplitude: f64,
    length: f64,
    time: Vec<f64>,
    max_speed: Vec<f64>,
    l2_error: Vec<f64>,
}

impl Recorder {
    fn for_scene(scene: &Scene) -> Self {
        let nu = scene.physics.viscosity.unwrap_or(0.0);
        let length = scene.domain.max[0] - scene.domain.min[0];
        let amplitude = match scene.fluid.initial_velocity {
            exisph::config::InitialVelocity::TaylorGreen { amplitude } => amplitude,
            _ => 1.0,
        };
        Recorder { decay_rate: -8.0 * PI * PI * nu / (length * length), amplitude, length, ..Default::default() }
    }
    fn exact_max(&self, t: f64) -> f64 {
        self.amplitude * (self.decay_rate * t).exp()
    }
}

impl Observer<2> for Recorder {
    fn sample(&mut self, simulation: &Simulation<2>, _probes: &ProbeSet<2>) {
        self.record(simulation);
    }
    fn start(&mut self, simulation: &Simulation<2>) {
        self.record(simulation);
    }
}

impl Recorder {
    fn record(&mut self, simulation: &Simulation<2>) {
        let t = simulation.time;
        if self.time.last() == Some(&t) {
            return;
        }
        let p = &simulation.world.particles;
        let k = 2.0 * PI / self.length;
        let decay = (self.decay_rate * t).exp();
        let (mut error, mut norm) = (0.0, 0.0);
        for i in p.range(exisph::Kind::Fluid) {
            let (x, y) = (p.position[i][0], p.position[i][1]);
            let exact = [-decay * (k * x).cos() * (k * y).sin(), decay * (k * x).sin() * (k * y).cos()];
            let u = p.velocity[i];
            error += (u[0] - exact[0]).powi(2) + (u[1] - exact[1]).powi(2);
            norm += exact[0].powi(2) + exact[1].powi(2);
        }
        self.time.push(t);
        self.max_speed.push(simulation.max_speed() / self.amplitude);
        self.l2_error.push((error / norm).sqrt());
    }
}

struct Case {
    label: String,
    cells: usize,
    shifting: bool,
}

/// Runs the study; with `--set`/`--unset` into `taylor-green_<changes>/` ([`crate::common::SceneSets`]).
pub fn run(args: &SceneArgs) -> Result<()> {
    let dir = args.sets.study_dir(&args.common.results, "taylor-green")?;
    let base = scene("taylor_green.toml")?;
    let (levels, end): (Vec<usize>, f64) =
        if args.common.quick { (vec![25, 50], 1.0) } else { (vec![25, 50, 100, 200], 1.0) };
    let mut cases: Vec<Case> =
        levels.iter().map(|&n| Case { label: format!("shifting_{n}x{n}"), cells: n, shifting: true }).collect();
    let unshifted = if args.common.quick { 50 } else { 100 };
    cases.push(Case { label: format!("no_shifting_{unshifted}x{unshifted}"), cells: unshifted, shifting: false });

    let mut table = Table::new([
        "case",
        "particles",
        "dx",
        "t_end",
        "steps",
        "wall_s",
        "Mparticle_steps_per_s",
        "umax/exact at t_end",
        "decay error %",
        "L2 rel error at t_end",
    ]);
    let (mut decay_lines, mut error_lines) = (Vec::new(), Vec::new());
    let (mut dxs, mut errors) = (Vec::new(), Vec::new());
    for case in &cases {
        let mut s = base.clone();
        s.resolution.dx = 1.0 / case.cells as f64;
        s.time.end = end;
        if !case.shifting {
            s.stabilisation.shifting = None;
        }
        let s = args.sets.apply(&s)?;
        let mut recorder = Recorder::for_scene(&s);
        let outcome = run_scene::<2>(&s, &dir.join(&case.label), &case.label, &mut recorder)?;
        let last = recorder.time.len() - 1;
        let ratio = recorder.max_speed[last] / (recorder.exact_max(recorder.time[last]) / recorder.amplitude);
        table.push_row(vec![
            Cell::text(&case.label),
            Cell::Int(outcome.summary.particles as i64),
            Cell::sig(s.resolution.dx, 4),
            Cell::fixed(recorder.time[last], 3),
            Cell::Int(outcome.summary.steps as i64),
            Cell::fixed(outcome.summary.wall_seconds, 1),
            Cell::fixed(outcome.summary.particle_steps_per_second / 1e6, 2),
            Cell::fixed(ratio, 4),
            Cell::fixed(100.0 * (ratio - 1.0), 2),
            Cell::sci(recorder.l2_error[last], 3),
        ])?;
        let exact: Vec<f64> = recorder.time.iter().map(|&t| recorder.exact_max(t) / recorder.amplitude).collect();
        if decay_lines.is_empty() {
            decay_lines.push(XySeries::new("exact", recorder.time.clone(), exact));
        }
        decay_lines.push(XySeries::new(&case.label, recorder.time.clone(), recorder.max_speed.clone()));
        error_lines.push(XySeries::new(&case.label, recorder.time[1..].to_vec(), recorder.l2_error[1..].to_vec()));
        if case.shifting {
            dxs.push(s.resolution.dx);
            errors.push(recorder.l2_error[last]);
        }
    }
    let fit = fit_order(&dxs, &errors)?;
    println!(
        "taylor-green: L2 error at t = {end} falls with order {:.2}{} over {} resolutions",
        fit.order,
        fit.order_std_error.map(|e| format!(" ± {e:.2} (std. error)")).unwrap_or_default(),
        dxs.len()
    );
    table.write_csv(dir.join("table.csv"))?;
    let mut markdown = table.to_markdown();
    markdown += &format!(
        "\nObserved order of the L2 velocity error at t = {end} (cases with shifting): {:.2}{}\n",
        fit.order,
        fit.order_std_error.map(|e| format!(" ± {e:.2}")).unwrap_or_default()
    );
    std::fs::write(dir.join("table.md"), markdown)?;
    let plots = dir.join("plots");
    line_plot(
        &plots,
        "decay",
        &decay_lines,
        &[],
        &LinePlotOptions::new("Taylor–Green Re = 100: maximum speed", "t [s]", "u_max / U").log_y(true),
    )?;
    line_plot(
        &plots,
        "l2_error",
        &error_lines,
        &[],
        &LinePlotOptions::new("Taylor–Green Re = 100: relative L2 velocity error", "t [s]", "L2 error").log_y(true),
    )?;
    loglog_convergence(
        &plots,
        "convergence",
        &[ConvergenceSeries::new("explicit ISPH + shifting", dxs, errors).with_fit(fit)],
        &ConvergencePlotOptions::new(format!("Taylor–Green: L2 velocity error at t = {end}"))
            .labels("particle spacing Δx [m]", "relative L2 error")
            .reference_slopes(&[1.0, 2.0]),
    )?;
    println!("wrote {}", dir.display());
    Ok(())
}
