//! A run gives the same bits on every repetition and on any number of threads: every parallel
//! reduction is summed in a fixed order (`exisph::parallel`), so two runs of a study differ only
//! when the code or the scene does.

use crate::repository_scene;
use exisph::config::{Scene, SemiImplicitIsphConfig};
use exisph::simulation::Simulation;

/// Positions, velocities and pressures of the fluid after `steps` steps on `threads` threads,
/// as bits.
fn state_after(scene: &Scene, steps: usize, threads: usize) -> Vec<u64> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut sim = Simulation::<2>::new(scene).unwrap();
        for _ in 0..steps {
            sim.advance().unwrap();
        }
        let p = &sim.world.particles;
        let n = sim.world.fluid_count();
        let vectors = p.position[..n].iter().chain(&p.velocity[..n]).flat_map(|v| v.iter().copied());
        vectors.chain(p.pressure[..n].iter().copied()).map(f64::to_bits).collect()
    })
}

#[test]
fn the_cavity_and_the_semi_implicit_tank_give_the_same_bits_on_one_two_and_three_threads() {
    // 10,000 particles: enough for rayon to split every reduction (its chunks are 1024 long);
    // the cavity's mean pressure is pinned every step (a sum over the fluid), the semi-implicit
    // tank's conjugate gradient is all dot products.
    let mut cavity = repository_scene("cavity_re100.toml");
    cavity.resolution.dx = 0.01;
    let mut tank = repository_scene("box_at_rest.toml");
    tank.resolution.dx = 0.01;
    tank.scheme = exisph::config::SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig {
        variant: Default::default(),
        solver: Default::default(),
    });
    for (name, scene) in [("cavity", &cavity), ("semi-implicit box", &tank)] {
        let one = state_after(scene, 10, 1);
        for threads in [2, 3] {
            for repetition in 0..2 {
                let other = state_after(scene, 10, threads);
                let differing = one.iter().zip(&other).filter(|(a, b)| a != b).count();
                assert_eq!(
                    differing, 0,
                    "{name}: {differing} values differ on {threads} threads (repetition {repetition})"
                );
            }
        }
    }
}
