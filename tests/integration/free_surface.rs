//! Free-surface flows at small sizes: the dynamic condition `p = 0` on detected particles
//! (explicit and semi-implicit schemes), the stage a detector adds, a tank at rest that stays
//! at rest, and a short dam break that stays bounded and keeps its mass.

use crate::repository_scene;
use exisph::config::{ExplicitIsphConfig, FreeSurface, FreeSurfaceDetector, Scene, SchemeSpec, SemiImplicitIsphConfig};
use exisph::operators::Sph;
use exisph::particles::{Flags, Kind};
use exisph::simulation::Simulation;
use exisph::stages::Stage;

fn with_detector(mut scene: Scene, detector: FreeSurfaceDetector) -> Scene {
    scene.free_surface = Some(FreeSurface { detector });
    scene
}

const DENSITY: FreeSurfaceDetector = FreeSurfaceDetector::Density { threshold: 0.99 };
const DIVERGENCE: FreeSurfaceDetector = FreeSurfaceDetector::PositionDivergence { threshold: None };

/// The tank of `tank_at_rest.toml` at spacing `dx`, run to `end`.
fn tank(dx: f64, end: f64, detector: FreeSurfaceDetector) -> Scene {
    let mut scene = with_detector(repository_scene("tank_at_rest.toml"), detector);
    scene.resolution.dx = dx;
    scene.time.end = end;
    scene.output.probes.clear();
    scene
}

#[test]
fn detected_surface_particles_get_zero_pressure_in_both_isph_schemes() {
    for semi_implicit in [false, true] {
        let mut scene = tank(0.05, 1.0, DIVERGENCE);
        if semi_implicit {
            scene.scheme = SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig {
                variant: Default::default(),
                solver: Default::default(),
            });
        }
        let mut sim = Simulation::<2>::new(&scene).unwrap();
        assert!(sim.stages().contains(&Stage::FreeSurface), "{:?}", sim.stages());
        for _ in 0..3 {
            sim.advance().unwrap();
        }
        let p = &sim.world.particles;
        let fluid = p.range(Kind::Fluid);
        let surface: Vec<usize> = fluid.clone().filter(|&i| p.flags[i].contains(Flags::FREE_SURFACE)).collect();
        assert!(!surface.is_empty(), "semi-implicit {semi_implicit}: nothing detected");
        // The top layer (centre 0.475) is surface, the bottom half of the tank is not.
        for i in fluid.clone() {
            let y = p.position[i][1];
            if y > 0.47 {
                assert!(p.flags[i].contains(Flags::FREE_SURFACE), "semi-implicit {semi_implicit}: {i} at y = {y}");
            }
            if y < 0.25 {
                assert!(!p.flags[i].contains(Flags::FREE_SURFACE), "semi-implicit {semi_implicit}: {i} at y = {y}");
                assert!(p.pressure[i] > 0.0, "semi-implicit {semi_implicit}: interior pressure {}", p.pressure[i]);
            }
        }
        // The PPE ran after the detection, so the flagged particles hold p = 0 exactly.
        for i in surface {
            assert_eq!(p.pressure[i], 0.0, "semi-implicit {semi_implicit}: surface particle {i}");
        }
    }
}

#[test]
fn the_intrinsic_treatment_detects_nothing_and_adds_no_stage() {
    let sim = Simulation::<2>::new(&tank(0.05, 1.0, FreeSurfaceDetector::Intrinsic)).unwrap();
    assert!(!sim.stages().contains(&Stage::FreeSurface), "{:?}", sim.stages());
    let sim = Simulation::<2>::new(&tank(0.05, 1.0, DENSITY)).unwrap();
    assert!(sim.stages().contains(&Stage::FreeSurface));
}

/// Runs a tank at rest and returns (largest speed over the run / √(gH), largest pressure
/// deviation from ρ g (H − y) at the end over the particles below 0.9 H / ρ g H).
fn tank_at_rest(detector: FreeSurfaceDetector) -> (f64, f64) {
    let (g, depth, rho) = (9.81, 0.5, 1000.0);
    let mut sim = Simulation::<2>::new(&tank(0.025, 2.0, detector)).unwrap();
    let mut fastest: f64 = 0.0;
    while !sim.finished() {
        let info = sim.advance().unwrap();
        fastest = fastest.max(info.max_speed);
    }
    let p = &sim.world.particles;
    let deviation = p
        .range(Kind::Fluid)
        .filter(|&i| p.position[i][1] < 0.9 * depth)
        .map(|i| (p.pressure[i] - rho * g * (depth - p.position[i][1])).abs() / (rho * g * depth))
        .fold(0.0, f64::max);
    (fastest / (g * depth).sqrt(), deviation)
}

// At this small size (Δx = 0.025, 20 particles deep, 2 s) the measured values were: intrinsic,
// speed 0.0035 √(gH) and pressure 0.023 ρgH below hydrostatic at the bottom (a slope error that
// grows with depth); position divergence, 0.009 √(gH) and 0.020 ρgH (p = 0 on the top layer,
// Δx/2 below the true surface: 0.025 ρgH of offset). The 2 % is judged on the 20 s
// full-size tank of `study dam-break`; these bounds guard the small case against regressions.
#[test]
fn a_tank_at_rest_stays_at_rest_with_the_intrinsic_treatment() {
    let (speed, deviation) = tank_at_rest(FreeSurfaceDetector::Intrinsic);
    assert!(speed < 0.01, "largest speed {speed} √(gH)");
    assert!(deviation < 0.03, "pressure off hydrostatic by {deviation} ρgH");
}

#[test]
fn a_tank_at_rest_stays_at_rest_with_the_position_divergence_detector() {
    let (speed, deviation) = tank_at_rest(DIVERGENCE);
    assert!(speed < 0.01, "largest speed {speed} √(gH)");
    assert!(deviation < 0.03, "pressure off hydrostatic by {deviation} ρgH");
}

/// Runs the small tank (Δx = 0.025) with Marrone's detector to `end` and returns the mean
/// kernel sum `Σ_j V_j W_ij` (self included; 1 on the initial lattice to 5e-5) of the particles
/// well inside it (0.15 m from the walls and the bottom, 0.15 m below the surface).
fn interior_kernel_sum(density_relaxation: Option<f64>, end: f64) -> f64 {
    let marrone = FreeSurfaceDetector::Marrone { isolated_below: 0.2, interior_above: 0.75, compressed_above: 1.0 };
    let mut scene = tank(0.025, end, marrone);
    scene.scheme = SchemeSpec::ExplicitIsph(ExplicitIsphConfig { jacobi_sweeps: 1, density_relaxation });
    let mut sim = Simulation::<2>::new(&scene).unwrap();
    while !sim.finished() {
        sim.advance().unwrap();
    }
    let w = &sim.world;
    let p = &w.particles;
    let sph = Sph {
        domain: &w.domain,
        kernel: &w.kernel,
        neighbours: &w.neighbours,
        position: &p.position,
        volume: &p.volume,
    };
    let self_weight = w.kernel.value(0.0);
    let inside: Vec<f64> = p
        .range(Kind::Fluid)
        .filter(|&i| {
            let x = p.position[i];
            x[0] > 0.15 && x[0] < 0.85 && x[1] > 0.15 && x[1] < 0.35
        })
        .map(|i| sph.sum(i, 0.0, |j, _, w_ij, _| p.volume[j] * w_ij) + p.volume[i] * self_weight)
        .collect();
    inside.iter().sum::<f64>() / inside.len() as f64
}

// The divergence-free source of the paper does not see an accumulated density error: the
// full-size tank lost 8 % of its volume over 20 s that way (`study dam-break --part tank`). At
// this size over 5 s the interior's kernel sum rose by 2.4 % without the density term and by
// 0.18 % with γ = 0.001 (measured when this test was written).
#[test]
fn the_density_invariance_term_keeps_a_tank_at_rest_from_compacting() {
    let plain = interior_kernel_sum(None, 5.0);
    let relaxed = interior_kernel_sum(Some(0.001), 5.0);
    assert!(plain > 1.01, "without the term the interior's kernel sum is {plain}");
    assert!((relaxed - 1.0).abs() < 0.003, "with γ = 0.001 the interior's kernel sum is {relaxed}");
}

#[test]
fn a_short_dam_break_stays_bounded_and_keeps_its_mass() {
    let marrone = FreeSurfaceDetector::Marrone { isolated_below: 0.2, interior_above: 0.75, compressed_above: 1.0 };
    for detector in [marrone, DENSITY, DIVERGENCE, FreeSurfaceDetector::Intrinsic] {
        let mut scene = with_detector(repository_scene("dam_break_2d.toml"), detector);
        scene.resolution.dx = 0.04;
        scene.time.end = 0.4;
        scene.output.probes.clear();
        let mut sim = Simulation::<2>::new(&scene).unwrap();
        let n = sim.world.fluid_count();
        let mass: f64 = sim.world.particles.mass[..n].iter().sum();
        // The surge front cannot outrun the shallow-water bound 2 √(gH) by much.
        let bound = 2.0 * 1.5 * (9.81f64 * 0.6).sqrt();
        while !sim.finished() {
            let info = sim.advance().unwrap_or_else(|e| panic!("{detector:?}: {e}"));
            assert!(info.max_speed < bound, "{detector:?}: step {} speed {}", info.step, info.max_speed);
        }
        assert_eq!(sim.world.fluid_count(), n);
        let after: f64 = sim.world.particles.mass[..n].iter().sum();
        assert_eq!(after, mass, "{detector:?}: the mass changed");
        // The front has left the column (1.2 m) and not reached the far wall.
        let p = &sim.world.particles;
        let front = p.position[..n].iter().map(|x| x[0]).fold(f64::MIN, f64::max);
        assert!(front > 1.5 && front < 3.22, "{detector:?}: front at {front}");
    }
}

/// The largest number of fluid particles found at once within Δx/10 of the dam-break tank's
/// far bottom corner, over the run to 2 s at Δx = 0.05 and CFL 0.1 with `detector` (a run
/// stopped by a guard ends the count), and whether the run completed.
fn corner_pile(detector: FreeSurfaceDetector) -> (usize, bool) {
    let mut scene = with_detector(repository_scene("dam_break_2d.toml"), detector);
    scene.resolution.dx = 0.05;
    scene.time.end = 2.0;
    scene.output.probes.clear();
    let mut sim = Simulation::<2>::new(&scene).unwrap();
    let reach = 0.1 * scene.resolution.dx;
    let mut pile = 0;
    while !sim.finished() {
        if sim.advance().is_err() {
            return (pile, false);
        }
        let p = &sim.world.particles;
        let here =
            p.range(Kind::Fluid).filter(|&i| p.position[i][0] > 3.22 - reach && p.position[i][1] < reach).count();
        pile = pile.max(here);
    }
    (pile, true)
}

/// Marrone's moment cannot see particles piled on each other: without the compression veto
/// the surge's front particles (flagged `E`, at p = 0) pile up in the far corner until the run
/// blows up (measured: 22 in the pile, then the speed guard at t ≈ 0.9 s); with it the corner
/// particles keep a pressure and the run completes (measured: none within Δx/10 of the corner).
#[test]
fn the_compression_veto_keeps_particles_from_piling_up_in_a_corner() {
    let veto = FreeSurfaceDetector::Marrone { isolated_below: 0.2, interior_above: 0.75, compressed_above: 1.0 };
    let (pile, completed) = corner_pile(veto);
    assert!(completed && pile <= 1, "with the veto: {pile} particles in the corner, completed: {completed}");
    let plain =
        FreeSurfaceDetector::Marrone { isolated_below: 0.2, interior_above: 0.75, compressed_above: f64::INFINITY };
    let (pile, completed) = corner_pile(plain);
    assert!(!completed && pile >= 5, "without the veto: {pile} particles in the corner, completed: {completed}");
}

/// The 2D dam break at Δx = 0.04 to t = 0.6 s (the column collapsing, before the impact),
/// with Lind's shifting (`A = 2`) or without: the number of fluid particles closer than Δx/2
/// to another, and the water height at the upstream wall [m].
fn collapsing_column(shifting: Option<f64>) -> (usize, f64) {
    let mut scene = repository_scene("dam_break_2d.toml");
    scene.resolution.dx = 0.04;
    scene.time.end = 0.6;
    scene.output.probes.clear();
    scene.stabilisation.shifting = shifting;
    let mut sim = Simulation::<2>::new(&scene).unwrap();
    while !sim.finished() {
        sim.advance().unwrap();
    }
    let p = &sim.world.particles;
    let x: Vec<_> = p.range(Kind::Fluid).map(|i| p.position[i]).collect();
    let paired = x
        .iter()
        .enumerate()
        .filter(|&(i, a)| x.iter().enumerate().any(|(j, b)| j != i && (a - b).norm() < 0.02))
        .count();
    let height = x.iter().filter(|a| a[0] < 0.1).map(|a| a[1]).fold(0.0, f64::max);
    (paired, height)
}

/// Without shifting the collapsing column's particles pair up (measured: 164 of 450 closer than
/// Δx/2). Lind's shift keeps them apart, and at the free surface it is tangential: the plain
/// shift pushed the surface out and the column swelled (measured: 0.523 m at the wall against
/// 0.432 m unshifted, 2.3 Δx); the tangential one keeps the height (measured: 0.432 m).
#[test]
fn shifting_keeps_the_collapsing_column_ordered_without_swelling_it() {
    let (paired_plain, height_plain) = collapsing_column(None);
    let (paired, height) = collapsing_column(Some(2.0));
    assert!(paired_plain > 50, "{paired_plain} paired particles without shifting");
    assert_eq!(paired, 0, "{paired} paired particles with shifting");
    assert!((height - height_plain).abs() < 0.25 * 0.04, "height {height} m with shifting, {height_plain} m without");
}
