//! Guards that stop a failing run cleanly: a blow-up stops at the step it happens with an
//! error naming step, time, particle and field, the run writes a last snapshot and a summary
//! marked failed, and what it wrote before stays readable.

use crate::repository_scene;
use exisph::config::{FreeSurface, FreeSurfaceDetector, Probe, Scene};
use exisph::particles::Kind;
use exisph::runner::{self, RunOptions, Silent};
use exisph::simulation::Simulation;
use exisph::world::SimulationError;

/// The dam break at Δx = 0.05 and CFL 0.1 with the plain detector of Marrone et al. (no
/// compression veto): particles pile up in the far corner after the impact and one is shot out
/// at over 10 u_ref (measured: t ≈ 0.9 s), which the speed guard stops.
fn blowing_up() -> Scene {
    let mut scene = repository_scene("hard/dam_break_8s.toml");
    scene.resolution.dx = 0.05;
    scene.time.cfl = 0.1;
    let plain =
        FreeSurfaceDetector::Marrone { isolated_below: 0.2, interior_above: 0.75, compressed_above: f64::INFINITY };
    scene.free_surface = Some(FreeSurface { detector: plain });
    scene.time.end = 2.0;
    scene.output.probe_interval = Some(0.05);
    scene.output.probes = vec![Probe::Point { name: "p1".into(), position: vec![3.22, 0.16] }];
    scene
}

#[test]
fn a_blow_up_stops_the_run_naming_step_particle_and_speed_and_keeps_what_it_wrote() {
    let dir = std::env::temp_dir().join(format!("exisph-guards-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let scene = blowing_up();
    assert!(scene.output.snapshot_interval.is_none());
    let outcome =
        runner::run::<2>(&scene, &RunOptions { out_dir: dir.clone(), ..Default::default() }, &mut Silent).unwrap();
    let failure = outcome.failure.as_ref().expect("the run must be stopped by a guard");
    assert!(matches!(failure, SimulationError::SpeedBound { .. }), "{failure}");
    let message = failure.to_string();
    for phrase in ["step", "particle", "m/s", "guards.speed_factor"] {
        assert!(message.contains(phrase), "{message}");
    }
    assert!(outcome.simulation.time < 1.5, "stopped at t = {}", outcome.simulation.time);
    // Every state that passed the health check was finite.
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["status"], "failed");
    assert!(summary["failure"].as_str().unwrap().contains("guards.speed_factor"));
    assert!(dir.join("snapshots/snapshot_000000.vtu").exists(), "no last snapshot");
    let probe = std::fs::read_to_string(dir.join("probes/p1.csv")).unwrap();
    let samples = probe.lines().filter(|l| !l.starts_with('#')).skip(1).count();
    assert!(samples >= 10, "{samples} probe samples kept");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_time_step_floor_and_the_energy_bound_stop_a_run() {
    // The first step's Δt is the reference; a floor just below it stops the run as soon as
    // the flow speeds up.
    let mut scene = blowing_up();
    scene.guards.dt_floor_fraction = 0.999;
    let mut simulation = Simulation::<2>::new(&scene).unwrap();
    let error = (0..10_000).find_map(|_| simulation.advance().err()).expect("the floor must stop the run");
    assert!(matches!(error, SimulationError::TimeStepCollapsed { .. }), "{error}");
    assert!(error.to_string().contains("guards.dt_floor_fraction"), "{error}");

    // An energy bound below the energy the falling column gains stops the run.
    let mut scene = blowing_up();
    scene.guards.kinetic_energy_factor = 1e-3;
    let mut simulation = Simulation::<2>::new(&scene).unwrap();
    let error = (0..10_000).find_map(|_| simulation.advance().err()).expect("the bound must stop the run");
    assert!(matches!(error, SimulationError::EnergyBound { .. }), "{error}");
    assert!(error.to_string().contains("guards.kinetic_energy_factor"), "{error}");
}

#[test]
fn a_density_through_zero_or_not_finite_fails_the_health_check_naming_the_particle() {
    // The failure state of the δ-SPH 3D dam break at Δx = 0.025 (t = 0.80 s): two particles
    // on the floor behind the box at −345 and −418 kg/m³, which only the speed bound caught.
    let mut scene = repository_scene("hard/dam_break_8s.toml");
    scene.resolution.dx = 0.1;
    let mut simulation = Simulation::<2>::new(&scene).unwrap();
    simulation.advance().unwrap();
    let world = &mut simulation.world;
    assert!(world.check_health(1, 0.0).is_ok());
    let i = world.particles.range(Kind::Fluid).start + 3;
    world.particles.density[i] = -345.0;
    let error = world.check_health(1, 0.0).unwrap_err();
    assert!(matches!(error, SimulationError::NonPositiveDensity { particle, .. } if particle == i), "{error}");
    assert!(error.to_string().contains("density of -3.45e2 kg/m³"), "{error}");
    world.particles.density[i] = f64::NAN;
    let error = world.check_health(1, 0.0).unwrap_err();
    assert!(matches!(error, SimulationError::NonFinite { particle, field: "density", .. } if particle == i), "{error}");
}
