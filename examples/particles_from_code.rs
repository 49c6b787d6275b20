//! Particles made in code: a disc of water given a linear velocity field (Monaghan's elliptical
//! drop), built here rather than by the scene's `fluid.blocks`, run with
//! `Simulation::from_particles`, and its semi-axis compared with the exact one.
//!
//! `cargo run --release --example particles_from_code`

use exisph::config::Scene;
use exisph::setup::FluidParticles;
use exisph::simulation::Simulation;
use exisph::Vector;

/// Everything but the fluid: an open box, no gravity, Marrone's detector, Lind's shift.
const SCENE: &str = r#"
    dimension = 2
    [domain]
    min = [-1.5, -2.5]
    max = [1.5, 2.5]
    [resolution]
    dx = 0.05
    [fluid]
    density = 1000.0
    blocks = []
    [free_surface]
    detector = { kind = "marrone" }
    [stabilisation]
    shifting = 6.0
    [time]
    end = 0.0076
    cfl = 0.1
"#;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scene = Scene::from_toml(SCENE)?;
    let (dx, rate, rho) = (scene.resolution.dx, 100.0, scene.fluid.density);
    // The lattice points of the unit disc, with u = −A x, v = A y and the pressure that keeps
    // the field linear, p = ρ A²/2 (1 − x² − y²).
    let mut fluid = FluidParticles::<2>::default();
    let n = (1.0 / dx).round() as i64;
    for i in -n..n {
        for j in -n..n {
            let x = Vector::<2>::new((i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx);
            if x.norm() < 1.0 {
                fluid.position.push(x);
                fluid.velocity.push(Vector::<2>::new(-rate * x[0], rate * x[1]));
                fluid.volume.push(dx * dx);
                fluid.pressure.push(0.5 * rho * rate * rate * (1.0 - x.norm_squared()));
            }
        }
    }
    let mut sim = Simulation::<2>::from_particles(&scene, &fluid)?;
    let width = |sim: &Simulation<2>| {
        let p = &sim.world.particles;
        let xs = || p.position.iter().take(fluid.position.len()).map(|x| x[0]);
        let mean = xs().sum::<f64>() / fluid.position.len() as f64;
        (xs().map(|x| (x - mean).powi(2)).sum::<f64>() / fluid.position.len() as f64).sqrt()
    };
    let start = width(&sim);
    while !sim.finished() {
        sim.advance()?;
    }
    // Monaghan's semi-axis: da/dt = −A a, dA/dt = A² (a⁴ − 1)/(a⁴ + 1), from a = 1, A = 100 s⁻¹.
    let (mut a, mut big_a, steps) = (1.0f64, rate, 100_000);
    let h = sim.time / steps as f64;
    for _ in 0..steps {
        let (da, dbig) = (-a * big_a, big_a * big_a * (a.powi(4) - 1.0) / (a.powi(4) + 1.0));
        (a, big_a) = (a + h * da, big_a + h * dbig);
    }
    let measured = width(&sim) / start;
    println!(
        "{} particles made in code, {} steps to t = {:.4} s: a/a0 = {measured:.4}, exact {a:.4} ({:+.2} %)",
        fluid.position.len(),
        sim.step,
        sim.time,
        100.0 * (measured / a - 1.0)
    );
    if (measured / a - 1.0).abs() > 0.02 {
        return Err(format!("a/a0 = {measured:.4} is more than 2 % from the exact {a:.4}").into());
    }
    Ok(())
}

#[cfg(test)]
#[test]
fn runs() {
    main().unwrap();
}
