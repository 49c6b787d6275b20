//! Restart: a run continued from a checkpoint repeats the uninterrupted run bit for bit on one
//! thread, for every scheme (so no state a step depends on is missing from the checkpoint);
//! with two threads it agrees to rounding; the runner writes and continues from checkpoints;
//! a checkpoint of another scene, truncated or foreign is a clear error.

use crate::repository_scene;
use exisph::checkpoint::Checkpoint;
use exisph::config::{
    ExplicitIsphConfig, PpeSolver, PpeVariant, Scene, SchemeSpec, SemiImplicitIsphConfig, WcsphConfig, WcsphIntegrator,
};
use exisph::runner::{self, RunOptions, Silent};
use exisph::simulation::Simulation;

/// The 2D dam break at Δx = 0.1 (72 particles, Marrone's detector, walls on every face): a
/// flow that moves, with ghosts, a free surface, list rebuilds and wall put-backs.
fn dam_break(scheme: SchemeSpec) -> Scene {
    let mut scene = repository_scene("dam_break_2d.toml");
    scene.resolution.dx = 0.1;
    if matches!(scheme, SchemeSpec::Wcsph(_)) {
        scene.free_surface = None;
    }
    scene.scheme = scheme;
    scene.output.probes.clear();
    scene.output.snapshot_interval = None;
    scene
}

const EXPLICIT: SchemeSpec =
    SchemeSpec::ExplicitIsph(ExplicitIsphConfig { jacobi_sweeps: 1, density_relaxation: None });
const SEMI_IMPLICIT: SchemeSpec = SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig {
    variant: PpeVariant::DivergenceFree,
    solver: PpeSolver::Direct,
});
const DELTA_SPH: SchemeSpec = SchemeSpec::Wcsph(WcsphConfig {
    sound_speed: None,
    tait_exponent: 7.0,
    integrator: WcsphIntegrator::Symplectic,
    artificial_viscosity: Some(0.01),
    density_diffusion: Some(0.1),
});

/// The fluid state as bits: positions, velocities, pressures, densities and ids (in storage
/// order).
fn state_bits(simulation: &Simulation<2>) -> Vec<u64> {
    let p = &simulation.world.particles;
    let fluid = p.range(exisph::particles::Kind::Fluid);
    let mut bits = Vec::new();
    for i in fluid {
        bits.extend(p.position[i].iter().chain(p.velocity[i].iter()).map(|v| v.to_bits()));
        bits.extend([p.pressure[i].to_bits(), p.density[i].to_bits(), simulation.time.to_bits(), u64::from(p.id[i])]);
    }
    bits
}

fn scratch_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("exisph-restart-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `steps` steps uninterrupted, and `first` steps, a checkpoint through a file, and the rest.
fn uninterrupted_and_restarted(scene: &Scene, first: u64, steps: u64, dir: &std::path::Path) -> [Simulation<2>; 2] {
    let mut whole = Simulation::<2>::new(scene).unwrap();
    for _ in 0..steps {
        whole.advance().unwrap();
    }
    let mut before = Simulation::<2>::new(scene).unwrap();
    for _ in 0..first {
        before.advance().unwrap();
    }
    let path = dir.join("checkpoint.exck");
    before.checkpoint(0.0).write(&path).unwrap();
    drop(before);
    let mut after = Simulation::<2>::restore(scene, &Checkpoint::read(&path).unwrap()).unwrap();
    assert_eq!(after.step, first);
    for _ in first..steps {
        after.advance().unwrap();
    }
    [whole, after]
}

#[test]
fn a_restarted_run_repeats_the_uninterrupted_one_bit_for_bit_on_one_thread() {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    pool.install(|| {
        // δ-SPH's acoustic time step is several times shorter: more steps for as many rebuilds.
        for (name, scheme, steps) in
            [("explicit", EXPLICIT, 80), ("semi-implicit", SEMI_IMPLICIT, 80), ("delta-sph", DELTA_SPH, 600)]
        {
            let dir = scratch_dir(name);
            let scene = dam_break(scheme);
            let [whole, after] = uninterrupted_and_restarted(&scene, steps / 2 - 3, steps, &dir);
            assert!(whole.world.rebuilds > 2, "{name}: the list was rebuilt only {} times", whole.world.rebuilds);
            assert_eq!(whole.step, after.step, "{name}");
            assert_eq!(whole.world.rebuilds, after.world.rebuilds, "{name}: rebuilds");
            assert_eq!(whole.world.wall_put_backs, after.world.wall_put_backs, "{name}: put-backs");
            assert_eq!(whole.dt_stats(), after.dt_stats(), "{name}: time steps");
            assert!(state_bits(&whole) == state_bits(&after), "{name}: the restarted run differs");
            std::fs::remove_dir_all(&dir).unwrap();
        }
    });
}

#[test]
fn with_two_threads_a_restarted_run_agrees_to_rounding() {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let dir = scratch_dir("two-threads");
    let scene = dam_break(EXPLICIT);
    let [whole, after] = pool.install(|| uninterrupted_and_restarted(&scene, 37, 80, &dir));
    let (a, b) = (&whole.world.particles, &after.world.particles);
    let fluid = a.range(exisph::particles::Kind::Fluid);
    let position = fluid.clone().map(|i| (a.position[i] - b.position[i]).norm()).fold(0.0, f64::max);
    let pressure_scale = fluid.clone().map(|i| a.pressure[i].abs()).fold(0.0, f64::max);
    let pressure = fluid.map(|i| (a.pressure[i] - b.pressure[i]).abs()).fold(0.0, f64::max);
    eprintln!("two threads: positions differ by {position:e} m, pressures by {pressure:e} Pa of {pressure_scale:e}");
    // Stated tolerance: 1e-9 of the spacing in position, 1e-9 of the largest pressure.
    assert!(position <= 1e-9 * scene.resolution.dx, "positions differ by {position:e} m");
    assert!(pressure <= 1e-9 * pressure_scale, "pressures differ by {pressure:e} Pa of {pressure_scale:e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_runner_writes_checkpoints_and_continues_from_one() {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    pool.install(|| {
        let dir = scratch_dir("runner");
        let mut scene = dam_break(EXPLICIT);
        scene.time.end = 0.3;
        scene.output.checkpoint_interval = Some(0.05);
        let options = RunOptions { out_dir: dir.join("whole"), ..Default::default() };
        let whole = runner::run::<2>(&scene, &options, &mut Silent).unwrap();
        assert!(whole.completed());
        assert!(whole.summary.checkpoints_written >= 5, "{}", whole.summary.checkpoints_written);
        let mut kept: Vec<_> = std::fs::read_dir(dir.join("whole/checkpoints"))
            .unwrap()
            .map(|entry| entry.unwrap().path())
            .filter(|path| path.extension().is_some_and(|e| e == "exck"))
            .collect();
        kept.sort();
        assert_eq!(kept.len(), runner::CHECKPOINTS_KEPT, "{kept:?}");
        let checkpoint = Checkpoint::read(&kept[0]).unwrap();
        assert!(checkpoint.counters.time > 0.1 && checkpoint.counters.time < 0.3, "{}", checkpoint.counters.time);
        let options =
            RunOptions { out_dir: dir.join("restarted"), restart: Some(kept[0].clone()), ..Default::default() };
        let restarted = runner::run::<2>(&scene, &options, &mut Silent).unwrap();
        assert!(restarted.completed());
        assert_eq!(restarted.summary.steps, whole.summary.steps);
        assert!(restarted.summary.restarted_from.is_some());
        assert!(state_bits(&restarted.simulation) == state_bits(&whole.simulation));
        std::fs::remove_dir_all(&dir).unwrap();
    });
}

#[test]
fn a_checkpoint_of_another_scene_or_dimension_is_refused_by_name() {
    let dir = scratch_dir("mismatch");
    let scene = dam_break(EXPLICIT);
    let mut simulation = Simulation::<2>::new(&scene).unwrap();
    simulation.advance().unwrap();
    let checkpoint = simulation.checkpoint(0.0);

    let mut longer = scene.clone();
    longer.time.end = 10.0;
    assert!(Simulation::<2>::restore(&longer, &checkpoint).is_ok(), "a later end time is allowed");

    let mut other = scene.clone();
    other.resolution.dx = 0.05;
    let error = Simulation::<2>::restore(&other, &checkpoint).unwrap_err().to_string();
    assert!(error.contains("another scene") && error.contains("resolution"), "{error}");

    let error = Simulation::<3>::restore(&scene, &checkpoint).unwrap_err().to_string();
    assert!(error.contains("2D"), "{error}");

    let path = dir.join("c.exck");
    checkpoint.write(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let error = Checkpoint::read(&path).unwrap_err().to_string();
    assert!(error.contains("truncated"), "{error}");
    std::fs::write(&path, "dimension = 2\n").unwrap();
    let error = Checkpoint::read(&path).unwrap_err().to_string();
    assert!(error.contains("not an exisph checkpoint"), "{error}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn ids_follow_the_particles_through_every_reordering() {
    let mut sim = Simulation::<2>::new(&dam_break(EXPLICIT)).unwrap();
    let fluid = sim.world.particles.range(exisph::particles::Kind::Fluid);
    let by_id = |sim: &Simulation<2>| {
        let p = &sim.world.particles;
        let mut positions = vec![None; fluid.len()];
        for i in fluid.clone() {
            assert!(positions[p.id[i] as usize].replace(p.position[i]).is_none(), "id {} twice", p.id[i]);
        }
        positions.into_iter().map(Option::unwrap).collect::<Vec<_>>()
    };
    let mut last = by_id(&sim);
    let mut reordered = 0;
    for _ in 0..60 {
        let (rebuilds, time) = (sim.world.rebuilds, sim.time);
        sim.advance().unwrap();
        let now = by_id(&sim);
        let reach = sim.max_speed() * (sim.time - time) * 1.5 + 1e-12;
        for (k, (a, b)) in last.iter().zip(&now).enumerate() {
            assert!((a - b).norm() <= reach, "id {k} jumped {} m in a step (reach {reach})", (a - b).norm());
        }
        reordered += usize::from(sim.world.rebuilds > rebuilds);
        last = now;
    }
    let p = &sim.world.particles;
    assert!(reordered > 0 && p.id[fluid.clone()].iter().enumerate().any(|(i, &id)| id as usize != i), "no reordering");
}
