//! A cylinder in fluid at rest: its ghosts, and the force on it (zero at uniform pressure,
//! Archimedes' buoyancy in a hydrostatic field), and the force integration against fields
//! whose surface integrals are exact.

use exisph::config::Scene;
use exisph::particles::Kind;
use exisph::simulation::Simulation;

/// A periodic 4 × 4 m box of water at Δx = 0.05 m with a no-slip cylinder of radius 0.5 m
/// off the lattice's symmetry points; `extra` is appended.
fn scene(extra: &str) -> Scene {
    Scene::from_toml(&scene_text(extra, "[true, true]")).unwrap()
}

fn scene_text(extra: &str, periodic: &str) -> String {
    format!(
        r#"
        dimension = 2
        bodies = [{{ shape = "circle", centre = [2.013, 1.968], radius = 0.5, condition = "no_slip" }}]
        [domain]
        min = [0.0, 0.0]
        max = [4.0, 4.0]
        periodic = {periodic}
        [resolution]
        dx = 0.05
        [fluid]
        density = 1000.0
        blocks = [{{ shape = "box", min = [0.0, 0.0], max = [4.0, 4.0] }}]
        {extra}
        "#
    )
}

#[test]
fn no_particle_starts_inside_and_every_near_particle_has_a_ghost_inside() {
    let simulation = Simulation::<2>::new(&scene("[physics]\nviscosity = 0.01")).unwrap();
    let p = &simulation.world.particles;
    let centre = nalgebra::Vector2::new(2.013, 1.968);
    assert!(p.range(Kind::Fluid).all(|i| (p.position[i] - centre).norm() > 0.5));
    // The fluid fills the box less the disc: (16 − π/4) m² at Δx² = 0.0025 m² a particle.
    let area = p.count(Kind::Fluid) as f64 * 0.05 * 0.05;
    let expect = 16.0 - std::f64::consts::PI * 0.25;
    assert!((area - expect).abs() < 0.005 * expect, "{area} m² of fluid, expected {expect}");
    let ghosts = p.range(Kind::Ghost);
    assert!(!ghosts.is_empty());
    for g in ghosts {
        let r = (p.position[g] - centre).norm();
        assert!(r < 0.5 && r > 0.5 - 0.2, "ghost at r = {r}");
        // Ghost cells are thinner than their sources' by (R − φ)/(R + φ) < 1.
        assert!(p.volume[g] < 0.05 * 0.05);
    }
}

#[test]
fn force_on_a_body_in_a_fluid_at_rest_is_zero() {
    let mut simulation = Simulation::<2>::new(&scene("[physics]\nviscosity = 0.01\n[time]\ndt = 1e-3")).unwrap();
    let p0 = 1.0e4;
    simulation.world.particles.pressure.iter_mut().for_each(|p| *p = p0);
    let loads = simulation.world.body_loads(None);
    assert_eq!(loads.len(), 1);
    // The pressure on one half of the cylinder is p0 D = 1e4 N/m; the net force is a
    // quadrature error of the kernel sums around the closed surface.
    let force = loads[0].total();
    assert!(force.norm() < 1e-3 * p0, "force {force:?}");
    assert_eq!(loads[0].viscous.norm(), 0.0, "no velocity, no viscous force");
    // At rest it stays at rest: a few steps leave the force negligible.
    for _ in 0..5 {
        simulation.advance().unwrap();
    }
    let force = simulation.loads[0].total();
    assert!(force.norm() < 1e-3 * p0, "force after 5 steps {force:?}");
}

#[test]
fn a_hydrostatic_field_gives_archimedes_buoyancy() {
    // Walls above and below, gravity down: the hydrostatic pressure field pushes the
    // cylinder up with ρ g π R² per unit length (measured +1.0 % at R/Δx = 10, +1.2 % at 20:
    // the kernel normalisation of the tests below; +3.5 % at R/Δx = 5).
    let text = scene_text(
        "[physics]\nbody_force = [0.0, -9.81]\n[fluid.initial_pressure]\nkind = \"hydrostatic\"\nreference = [0.0, 4.0]\n\
         [walls]\ny_min = { condition = \"free_slip\" }\ny_max = { condition = \"free_slip\" }\n",
        "[true, false]",
    );
    let mut simulation = Simulation::<2>::new(&Scene::from_toml(&text).unwrap()).unwrap();
    let loads = simulation.world.body_loads(None);
    let buoyancy = 1000.0 * 9.81 * std::f64::consts::PI * 0.25;
    let force = loads[0].total();
    assert!((force[1] - buoyancy).abs() < 0.015 * buoyancy, "force {force:?}, Archimedes {buoyancy}");
    assert!(force[0].abs() < 0.01 * buoyancy, "force {force:?}");
}

/// The cylinder's centre in [`scene`] and its radius [m].
const CENTRE: [f64; 2] = [2.013, 1.968];
const RADIUS: f64 = 0.5;

/// Polar coordinates `(r, cos θ, sin θ)` of `x` about the cylinder's centre.
fn polar(x: &nalgebra::Vector2<f64>) -> (f64, f64, f64) {
    let (dx, dy) = (x[0] - CENTRE[0], x[1] - CENTRE[1]);
    let r = dx.hypot(dy);
    (r, dx / r, dy / r)
}

#[test]
fn a_pressure_field_even_across_the_surface_gives_its_surface_integral() {
    // p = p0 cos θ, independent of r, is its own mirror image (the ghosts' p_g = p_s is its exact
    // continuation), so the pair sums should give F = −∮ p n dS = (−π R p0, 0). The measured
    // excess, +0.8 % at R/Δx = 10 (+1.1 % at 20), is the lattice's kernel normalisation at
    // h/Δx = 1.3, the 1.05 % of the gradient and Laplacian on a regular lattice in `study
    // operators`.
    let mut simulation = Simulation::<2>::new(&scene("[physics]\nviscosity = 0.01")).unwrap();
    let p0 = 100.0;
    let particles = &mut simulation.world.particles;
    for i in particles.range(Kind::Fluid) {
        particles.pressure[i] = p0 * polar(&particles.position[i]).1;
    }
    let force = simulation.world.body_loads(None)[0].pressure;
    let exact = -std::f64::consts::PI * RADIUS * p0;
    assert!((force[0] / exact - 1.0).abs() < 0.015, "F_x = {} N/m, exact {exact}", force[0]);
    assert!(force[1].abs() < 1e-9 * p0, "F_y = {}", force[1]);
}

#[test]
fn the_viscous_force_of_a_wall_shear_gives_its_surface_integral() {
    // u_θ = −U sin θ (r − R)/R, u_r = 0: no slip at r = R, wall shear τ = −μ U sin θ / R, so
    // F_x = ∮ τ (e_θ · e_x) dS = π μ U (ρ = 1000 kg/m³, ν = 0.01 m²/s: 31.42 N/m). The
    // no-slip ghosts u_g = −u_s are the linear field's exact continuation; measured +0.9 % at
    // R/Δx = 10 (+1.1 % at 20), the kernel normalisation again.
    let mut simulation = Simulation::<2>::new(&scene("[physics]\nviscosity = 0.01")).unwrap();
    let speed = 1.0;
    let particles = &mut simulation.world.particles;
    for i in particles.range(Kind::Fluid) {
        let (r, cos, sin) = polar(&particles.position[i]);
        let u_theta = -speed * sin * (r - RADIUS) / RADIUS;
        particles.velocity[i] = nalgebra::Vector2::new(-sin * u_theta, cos * u_theta);
    }
    let load = simulation.world.body_loads(None)[0];
    let exact = std::f64::consts::PI * 1000.0 * 0.01 * speed;
    assert!((load.viscous[0] / exact - 1.0).abs() < 0.015, "F_x = {} N/m, exact {exact}", load.viscous[0]);
    assert!(load.viscous[1].abs() < 1e-9 * exact, "F_y = {}", load.viscous[1]);
    assert_eq!(load.pressure.norm(), 0.0, "no pressure, no pressure force");
}

#[test]
fn bad_bodies_are_rejected_by_key() {
    let good = scene_text("", "[true, true]");
    let cases = [
        (good.replace("radius = 0.5", "radius = 0.1"), "bodies[0].radius"),
        (good.replace("shape = \"circle\"", "shape = \"sphere\""), "bodies[0].shape"),
        (good.replace("centre = [2.013, 1.968]", "centre = [0.7, 1.968]"), "bodies[0].centre[0]"),
        (good.replace("centre = [2.013, 1.968]", "centre = [2.0]"), "bodies[0].centre"),
    ];
    for (text, key) in cases {
        let e = Scene::from_toml(&text).unwrap_err().to_string();
        assert!(e.contains(&format!("`{key}`")), "expected {key} in: {e}");
    }
}
