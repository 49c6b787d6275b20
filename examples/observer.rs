//! An observer of a run: the kinetic energy of the repository's Taylor–Green scene recorded
//! after every step through `runner::Observer`, its decay rate fitted and compared with the
//! exact `−16π²ν/L²` (the energy decays at twice the velocity's rate). The run writes its
//! usual files to a temporary directory.
//!
//! `cargo run --release --example observer`

use exisph::config::Scene;
use exisph::particles::Kind;
use exisph::runner::{self, Observer, RunOptions};
use exisph::simulation::Simulation;
use exisph::simulation::StepInfo;

/// `(t, E)` after every step.
#[derive(Default)]
struct Energy(Vec<(f64, f64)>);

impl Observer<2> for Energy {
    fn step(&mut self, simulation: &Simulation<2>, _info: &StepInfo) {
        let p = &simulation.world.particles;
        let energy: f64 = p.range(Kind::Fluid).map(|i| 0.5 * p.mass[i] * p.velocity[i].norm_squared()).sum();
        self.0.push((simulation.time, energy));
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/scenes/taylor_green.toml");
    let mut scene = Scene::from_file(&path)?;
    scene.resolution.dx = 0.04;
    scene.time.end = 0.5;
    scene.output.snapshot_interval = None;
    let options = RunOptions {
        out_dir: std::env::temp_dir().join(format!("exisph-example-observer-{}", std::process::id())),
        git_revision: None,
        restart: None,
    };
    let mut energy = Energy::default();
    let outcome = runner::run::<2>(&scene, &options, &mut energy)?;
    if let Some(failure) = outcome.failure {
        return Err(failure.into());
    }
    // Least-squares slope of ln E against t.
    let n = energy.0.len() as f64;
    let (mt, ml) = energy.0.iter().fold((0.0, 0.0), |(a, b), &(t, e)| (a + t / n, b + e.ln() / n));
    let (stl, stt) =
        energy.0.iter().fold((0.0, 0.0), |(a, b), &(t, e)| (a + (t - mt) * (e.ln() - ml), b + (t - mt).powi(2)));
    let fitted = stl / stt;
    let nu = scene.physics.viscosity.unwrap_or(0.0);
    let length = scene.domain.max[0] - scene.domain.min[0];
    let exact = -16.0 * std::f64::consts::PI.powi(2) * nu / (length * length);
    println!(
        "{} steps observed: kinetic energy decays at {fitted:.4} s⁻¹, exact {exact:.4} s⁻¹ ({:+.1} %); files in {}",
        energy.0.len(),
        100.0 * (fitted / exact - 1.0),
        options.out_dir.display()
    );
    let _ = std::fs::remove_dir_all(&options.out_dir);
    if (fitted / exact - 1.0).abs() > 0.2 {
        return Err(format!("the decay rate {fitted:.4} is more than 20 % from the exact {exact:.4}").into());
    }
    Ok(())
}

#[cfg(test)]
#[test]
fn runs() {
    main().unwrap();
}
