//! The Jacobi-lag measurement of the explicit scheme: its exact solution is the fixed point of
//! the pinned sweeps (walls included), it is at round-off on the semi-implicit scheme solved
//! directly and at the solver's tolerance solved by CG, switching it on leaves the run
//! unchanged, and bad requests are errors; measuring how far a state is from incompressible
//! (`exisph::incompressibility`) leaves a run unchanged too.

use crate::repository_scene;
use exisph::config::{
    ExplicitIsphConfig, FreeSurface, FreeSurfaceDetector, Scene, SchemeSpec, SemiImplicitIsphConfig, WcsphConfig,
};
use exisph::free_surface::SurfaceCondition;
use exisph::incompressibility::IncompressibilityMeter;
use exisph::ppe::{PpeBoundary, PpeSolver, PpeSource, PpeVariant, PressureSystem};
use exisph::schemes::explicit_isph::{jacobi_sweep, ExplicitIsph};
use exisph::schemes::jacobi_lag::JacobiLagError;
use exisph::simulation::Simulation;

fn small(name: &str, dx: f64, jacobi_sweeps: usize) -> Scene {
    let mut scene = repository_scene(name);
    scene.resolution.dx = dx;
    scene.scheme = SchemeSpec::ExplicitIsph(ExplicitIsphConfig { jacobi_sweeps, density_relaxation: None });
    scene
}

fn explicit(sim: &Simulation<2>) -> &ExplicitIsph<2> {
    sim.scheme().state::<ExplicitIsph<2>>().expect("the explicit scheme")
}

#[test]
fn the_exact_solution_is_the_fixed_point_of_many_pinned_sweeps() {
    // The cavity has walls (own mirrors, where the consistency weights matter); the
    // Taylor–Green vortex is periodic. 20 × 20 particles; the slowest mode of the closed cavity
    // contracts by about 1 − 0.01 per sweep, so 4000 sweeps converge to rounding.
    for name in ["cavity_re100.toml", "taylor_green.toml"] {
        let mut sim = Simulation::<2>::new(&small(name, 0.05, 4000)).unwrap();
        sim.measure_lag(Some(1)).unwrap();
        let info = sim.advance().unwrap();
        let lag = *sim.scheme().last_lag().unwrap();
        assert_eq!((lag.step, lag.sweeps, lag.unknowns), (1, 4000, 400));
        assert!((lag.time - info.time).abs() < 1e-15 && lag.dt == info.dt, "{lag:?} vs {info:?}");
        assert!(lag.relative_l2 < 1e-8 && lag.relative_linf < 1e-8, "{name}: {lag:?}");
        assert!(lag.residual_explicit < 1e-8 && lag.residual_exact < 1e-10, "{name}: {lag:?}");
        assert!(lag.relative_l2_start > 1e-3, "{name}: p^n is not already the solution: {lag:?}");
    }
}

fn semi_implicit(name: &str, dx: f64, variant: PpeVariant, solver: PpeSolver) -> Scene {
    let mut scene = repository_scene(name);
    scene.resolution.dx = dx;
    scene.scheme = SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig { variant, solver });
    scene
}

#[test]
fn the_lag_of_the_semi_implicit_scheme_is_its_solvers_error() {
    // The measure's floor: the semi-implicit pressure solves the PPE the measure solves, so
    // solved directly the lag is round-off, and solved by CG to 10⁻⁶ it is the solver's error,
    // far below the explicit scheme's (above 10⁻⁴ in the test below). 20 × 20 particles.
    for name in ["cavity_re100.toml", "taylor_green.toml"] {
        let direct = semi_implicit(name, 0.05, PpeVariant::DivergenceFree, PpeSolver::Direct);
        let cg = PpeSolver::ConjugateGradient { tolerance: 1e-6, max_iterations: 10_000 };
        let iterative = semi_implicit(name, 0.05, PpeVariant::DivergenceFree, cg);
        let mut lags = Vec::new();
        for scene in [direct, iterative] {
            let mut sim = Simulation::<2>::new(&scene).unwrap();
            sim.measure_lag(Some(2)).unwrap();
            for _ in 0..4 {
                sim.advance().unwrap();
            }
            let lag = *sim.scheme().last_lag().unwrap();
            assert_eq!((lag.step, lag.sweeps, lag.unknowns), (4, 0, 400), "{name}");
            assert!(lag.relative_l2_start > 1e-3, "{name}: p^n is not already the solution: {lag:?}");
            lags.push(lag);
        }
        let (direct, iterative) = (lags[0], lags[1]);
        assert!(direct.relative_l2 < 1e-10 && direct.relative_linf < 1e-10, "{name}, direct: {direct:?}");
        assert!(iterative.relative_l2 < 1e-4, "{name}, CG to 1e-6: {iterative:?}");
        assert!(iterative.relative_l2 > direct.relative_l2, "{name}: CG {iterative:?} against direct {direct:?}");
    }
    let invariant = semi_implicit("cavity_re100.toml", 0.05, PpeVariant::DensityInvariant, PpeSolver::Direct);
    let error = Simulation::<2>::new(&invariant).unwrap().measure_lag(Some(1)).unwrap_err();
    assert_eq!(error, JacobiLagError::DensityInvariant);
}

#[test]
fn the_incremental_problem_of_a_taylor_green_step_is_its_viscous_share() {
    // Taylor–Green in a periodic box (no ghosts), u = (sin kx cos ky, −cos kx sin ky) with
    // k = 2π: ∇²u = −2k²u, so this step's prediction u* − u^n = Δt ν ∇²u^n = −2k²νΔt u^n, and the
    // incremental problem's source is that multiple of the source of u^n. Its exact solution is
    // then c = 2k²νΔt / (1 − 2k²νΔt) of the full one's size, to the error of Morris' Laplacian
    // on the lattice.
    let mut sim = Simulation::<2>::new(&small("taylor_green.toml", 0.05, 4000)).unwrap();
    sim.measure_lag(Some(1)).unwrap();
    sim.advance().unwrap();
    let lag = *sim.scheme().last_lag().unwrap();
    let k = 2.0 * std::f64::consts::PI;
    let share = 2.0 * k * k * 0.01 * lag.dt;
    let expected = share / (1.0 - share);
    assert!(
        (lag.incremental_size / expected - 1.0).abs() < 0.25,
        "{} against {expected}: {lag:?}",
        lag.incremental_size
    );
    // The sweeps converged to the full solution, far from the incremental one.
    assert!(lag.relative_l2 < 1e-8 && lag.relative_l2_incremental > 10.0, "{lag:?}");
}

#[test]
fn measuring_leaves_the_run_unchanged_and_reports_every_interval() {
    let scene = small("cavity_re100.toml", 0.05, 1);
    let mut plain = Simulation::<2>::new(&scene).unwrap();
    let mut measured = Simulation::<2>::new(&scene).unwrap();
    measured.measure_lag(Some(3)).unwrap();
    let mut seen = Vec::new();
    for _ in 0..7 {
        plain.advance().unwrap();
        let info = measured.advance().unwrap();
        if let Some(lag) = measured.scheme().last_lag() {
            if lag.step == info.step {
                seen.push(*lag);
            }
        }
    }
    // Equal up to rounding: parallel reductions (the pinned mean) may sum in another order
    // when the measurement's work changes the scheduling.
    let (a, b) = (&plain.world.particles, &measured.world.particles);
    let largest = |d: &mut dyn Iterator<Item = f64>| d.fold(0.0f64, f64::max);
    let position = largest(&mut a.position.iter().zip(&b.position).map(|(x, y)| (x - y).norm()));
    let velocity = largest(&mut a.velocity.iter().zip(&b.velocity).map(|(u, v)| (u - v).norm()));
    let pressure = largest(&mut a.pressure.iter().zip(&b.pressure).map(|(p, q)| (p - q).abs()));
    assert!(position < 1e-13 && velocity < 1e-11 && pressure < 1e-10, "{position:e} {velocity:e} {pressure:e}");
    assert_eq!(seen.iter().map(|l| l.step).collect::<Vec<_>>(), [3, 6]);
    for lag in &seen {
        // One sweep from p^n: a lag that the sweep has reduced but not removed.
        assert!(lag.relative_l2 > 1e-4 && lag.relative_l2 < lag.relative_l2_start, "{lag:?}");
        assert!(lag.residual_explicit > 1e-4 && lag.residual_exact < 1e-10, "{lag:?}");
        assert!(lag.relative_linf.is_finite() && lag.consistency_change.is_finite(), "{lag:?}");
    }
    assert!(plain.scheme().last_lag().is_none());

    measured.measure_lag(None).unwrap();
    measured.advance().unwrap();
    assert!(measured.scheme().last_lag().is_none(), "switched off, no measurement is kept");
}

#[test]
fn bad_requests_are_errors() {
    let mut sim = Simulation::<2>::new(&small("cavity_re100.toml", 0.05, 1)).unwrap();
    assert_eq!(sim.measure_lag(Some(0)), Err(JacobiLagError::ZeroInterval));
    let mut open = small("cavity_re100.toml", 0.05, 1);
    open.walls.y_max = None;
    open.free_surface = Some(FreeSurface { detector: FreeSurfaceDetector::Density { threshold: 0.99 } });
    let mut sim = Simulation::<2>::new(&open).unwrap();
    let error = sim.measure_lag(Some(1)).unwrap_err();
    assert_eq!(error, JacobiLagError::OpenDomain);
    assert!(error.to_string().contains("closed or periodic"), "{error}");
}

#[test]
fn the_assembled_sweep_is_the_schemes_sweep() {
    // On the PPE of a cavity step (walls, own mirrors), the sweep of the assembled system and
    // the scheme's fused sweep agree exactly (before the mean is pinned), for any pressure.
    let mut sim = Simulation::<2>::new(&small("cavity_re100.toml", 0.05, 1)).unwrap();
    let rebuilds = sim.world.rebuilds;
    let info = sim.advance().unwrap();
    assert_eq!(sim.world.rebuilds, rebuilds, "the list was rebuilt during the step");
    let scheme = explicit(&sim).clone();
    let world = &sim.world;
    let (projection, n) = (scheme.projection(), world.fluid_count());
    let sph = projection.at_star(world);
    let velocity = projection.velocity_star();

    let mut pressure: Vec<f64> = (0..world.particles.len()).map(|i| ((i * 37) % 11) as f64 - 5.0).collect();
    let ghosts = world.ghosts.as_ref().unwrap();
    ghosts.update_pressures(&mut pressure, projection.position_star(), n);
    let mut fused = vec![0.0; n];
    jacobi_sweep(&sph, velocity, &pressure, world.rho0, info.dt, SurfaceCondition::Closed, None, &mut fused);

    let mut system = PressureSystem::new();
    let source = PpeSource::DivergenceFree { velocity, rho0: world.rho0, dt: info.dt };
    system.assemble(&sph, source, PpeBoundary::of_ghosts(Some(ghosts), None), true).unwrap();
    let mut assembled = vec![0.0; n];
    system.jacobi_sweep(&pressure[..n], &mut assembled).unwrap();
    let scale = fused.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    for i in 0..n {
        assert!((fused[i] - assembled[i]).abs() < 1e-12 * scale, "row {i}: {} vs {}", fused[i], assembled[i]);
    }
    assert!(system.jacobi_sweep(&pressure[..n - 1], &mut assembled).is_err(), "a short pressure is an error");
    let short = PpeSource::DivergenceFree { velocity: &velocity[..n], rho0: world.rho0, dt: info.dt };
    let error = system.assemble(&sph, short, PpeBoundary::of_ghosts(Some(ghosts), None), true).unwrap_err();
    assert!(error.to_string().contains("the velocity"), "{error}");
}

#[test]
fn measuring_the_divergence_leaves_every_scheme_unchanged() {
    // The measurement refreshes the ghosts as the next step would; the run must not notice.
    // The cavity (walls, mirror ghosts), 20 × 20 particles, a measurement every other step.
    let delta = SchemeSpec::Wcsph(WcsphConfig { density_diffusion: Some(0.1), ..WcsphConfig::default() });
    let explicit = SchemeSpec::ExplicitIsph(ExplicitIsphConfig { jacobi_sweeps: 1, density_relaxation: None });
    for scheme in [explicit, delta] {
        let mut scene = small("cavity_re100.toml", 0.05, 1);
        scene.scheme = scheme.clone();
        let mut plain = Simulation::<2>::new(&scene).unwrap();
        let mut measured = Simulation::<2>::new(&scene).unwrap();
        let mut meter = IncompressibilityMeter::new();
        let mut seen = Vec::new();
        for step in 0..10 {
            plain.advance().unwrap();
            measured.advance().unwrap();
            if step % 2 == 1 {
                seen.push(meter.measure(&mut measured.world));
            }
        }
        let (a, b) = (&plain.world.particles, &measured.world.particles);
        assert_eq!(
            a.position[..a.count(exisph::Kind::Fluid)],
            b.position[..b.count(exisph::Kind::Fluid)],
            "{scheme:?}"
        );
        assert_eq!(
            a.velocity[..a.count(exisph::Kind::Fluid)],
            b.velocity[..b.count(exisph::Kind::Fluid)],
            "{scheme:?}"
        );
        assert_eq!(
            a.pressure[..a.count(exisph::Kind::Fluid)],
            b.pressure[..b.count(exisph::Kind::Fluid)],
            "{scheme:?}"
        );
        for m in &seen {
            // The lid drives a flow, so the divergence is not zero, and it stays far below U/Δx.
            assert!(m.divergence_rms > 0.0 && m.divergence_rms < 2.0, "{scheme:?}: {m:?}");
            assert!(m.difference_divergence_rms > 0.0 && m.density_error_rms < 0.05, "{scheme:?}: {m:?}");
            assert_eq!(m.unrenormalised, 0, "{scheme:?}: a full cavity is renormalised everywhere");
        }
    }
}
