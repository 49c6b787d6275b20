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

/// A CRC-32 of the bits of [`state_after`] on one thread.
fn digest(scene: &Scene, steps: usize) -> u32 {
    let bits = state_after(scene, steps, 1);
    let mut hasher = crc32fast::Hasher::new();
    bits.iter().for_each(|b| hasher.update(&b.to_le_bytes()));
    hasher.finalize()
}

/// The repository's scene `name` with each `(from, to)` of `edits` made to its text.
fn edited_scene(name: &str, edits: &[(&str, &str)]) -> Scene {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/scenes").join(name);
    let text = edits.iter().fold(std::fs::read_to_string(path).unwrap(), |text, (from, to)| {
        assert!(text.contains(from), "{name} holds no {from:?}");
        text.replacen(from, to, 1)
    });
    Scene::from_toml(&text).unwrap()
}

#[test]
fn scenes_without_the_new_keys_give_the_bits_of_revision_a66a37a() {
    // The digests of 30 steps of each scene at revision a66a37a, before the scene keys and the
    // geometry of issue 29 (shapes, expressions, particles from code, ids, polygon and STL
    // bodies), printed by this same test there. A change that moves any of these bits changes
    // the results of every study; make it on purpose, and record the new digests with why.
    let cases = [
        ("dam break, explicit ISPH, mirror walls", edited_scene("dam_break_2d.toml", &[("dx = 0.01", "dx = 0.04")])),
        (
            "dam break, explicit ISPH, fixed walls",
            edited_scene(
                "dam_break_2d.toml",
                &[("dx = 0.01", "dx = 0.04"), ("[walls]", "[walls]\nghosts = \"fixed\"")],
            ),
        ),
        ("tank with a box", edited_scene("box_at_rest.toml", &[("dx = 0.02", "dx = 0.05")])),
        ("Taylor-Green", edited_scene("taylor_green.toml", &[("dx = 0.01", "dx = 0.05")])),
    ];
    let digests: Vec<u32> = cases.iter().map(|(_, scene)| digest(scene, 30)).collect();
    for ((name, _), d) in cases.iter().zip(&digests) {
        eprintln!("{name}: {d:#010x}");
    }
    let recorded: [u32; 4] = [0x8d632e18, 0xd507a7b3, 0x2c7f81ce, 0x615ca8be];
    assert_eq!(digests, recorded);
}
