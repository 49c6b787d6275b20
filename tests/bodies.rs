//! A cylinder in fluid at rest: its ghosts, and the force on it (zero at uniform pressure,
//! Archimedes' buoyancy in a hydrostatic field).

use exisph::bodies;
use exisph::particles::Kind;
use exisph::scene::Scene;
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
    let loads = bodies::measure(&mut simulation.world, None);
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
    // cylinder up with ρ g π R² per unit length.
    let text = scene_text(
        "[physics]\nbody_force = [0.0, -9.81]\n[fluid.initial_pressure]\nkind = \"hydrostatic\"\nreference = [0.0, 4.0]\n\
         [walls]\ny_min = { condition = \"free_slip\" }\ny_max = { condition = \"free_slip\" }\n",
        "[true, false]",
    );
    let mut simulation = Simulation::<2>::new(&Scene::from_toml(&text).unwrap()).unwrap();
    let loads = bodies::measure(&mut simulation.world, None);
    let buoyancy = 1000.0 * 9.81 * std::f64::consts::PI * 0.25;
    let force = loads[0].total();
    assert!((force[1] - buoyancy).abs() < 0.03 * buoyancy, "force {force:?}, Archimedes {buoyancy}");
    assert!(force[0].abs() < 0.01 * buoyancy, "force {force:?}");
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
