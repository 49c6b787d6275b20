//! The explicit ISPH solver at small sizes: the Jacobi update against a hand-computed
//! system, the stage list a scene assembles, and short runs that must stay bounded.

use crate::repository_scene;
use exisph::config::{PressureGradientForm, Scene, ShiftCorrection};
use exisph::free_surface::SurfaceCondition;
use exisph::neighbours::brute_force;
use exisph::operators::Sph;
use exisph::schemes::explicit_isph::{jacobi_sweep, DensityRelaxation};
use exisph::simulation::Simulation;
use exisph::stages::Stage;
use exisph::{Domain, Kernel, KernelKind, Vector};

/// Three particles on a line at spacing `delta` = 0.1 m, volumes 0.01 m², cubic spline with
/// h = 1.3 Δ: the middle one sees both others at r = Δ, each end one sees the middle at Δ and the
/// other end at 2Δ (within the 2.6Δ support).
struct ThreeParticles {
    delta: f64,
    kernel: Kernel<2>,
    domain: Domain<2>,
    position: Vec<Vector<2>>,
    volume: Vec<f64>,
}

impl ThreeParticles {
    fn new() -> Self {
        let delta = 0.1;
        Self {
            delta,
            kernel: Kernel::<2>::new(KernelKind::CubicSpline, 1.3 * delta).unwrap(),
            domain: Domain::<2>::new(Vector::<2>::new(-1.0, -1.0), Vector::<2>::new(1.0, 1.0), [false; 2]).unwrap(),
            position: (0..3).map(|k| Vector::<2>::new(k as f64 * delta, 0.0)).collect(),
            volume: vec![0.01; 3],
        }
    }
}

#[test]
fn jacobi_update_matches_a_hand_computed_three_particle_system() {
    // The three particles of [`ThreeParticles`], moving, with pressures.
    let ThreeParticles { delta, kernel, domain, position, volume } = ThreeParticles::new();
    let velocity = vec![Vector::<2>::new(0.3, 0.0), Vector::<2>::new(-0.1, 0.2), Vector::<2>::new(0.5, -0.4)];
    let pressure = [2.0, 5.0, -1.0];
    let (rho0, dt) = (1000.0, 1e-3);
    let neighbours = brute_force(&domain, &position, 3, kernel.support());
    let sph = Sph { domain: &domain, kernel: &kernel, neighbours: &neighbours, position: &position, volume: &volume };
    let mut out = vec![0.0; 3];
    jacobi_sweep(&sph, &velocity, &pressure, rho0, dt, SurfaceCondition::Closed, None, &mut out);

    // By hand: F(r) = (dW/dr)/r, A = −2 V F, ∇·u_i = Σ_j V F (u_j − u_i) · (x_i − x_j).
    let (f1, f2) = (kernel.derivative(delta) / delta, kernel.derivative(2.0 * delta) / (2.0 * delta));
    let (a1, a2) = (-2.0 * 0.01 * f1, -2.0 * 0.01 * f2);
    let u = |k: usize| velocity[k][0];
    let div0 = 0.01 * f1 * (u(1) - u(0)) * (-delta) + 0.01 * f2 * (u(2) - u(0)) * (-2.0 * delta);
    let div1 = 0.01 * f1 * (u(0) - u(1)) * delta + 0.01 * f1 * (u(2) - u(1)) * (-delta);
    let div2 = 0.01 * f1 * (u(1) - u(2)) * delta + 0.01 * f2 * (u(0) - u(2)) * (2.0 * delta);
    let expect = [
        (a1 * pressure[1] + a2 * pressure[2] - rho0 / dt * div0) / (a1 + a2),
        (a1 * pressure[0] + a1 * pressure[2] - rho0 / dt * div1) / (2.0 * a1),
        (a1 * pressure[1] + a2 * pressure[0] - rho0 / dt * div2) / (a1 + a2),
    ];
    for k in 0..3 {
        assert!(
            (out[k] - expect[k]).abs() < 1e-9 * expect[k].abs().max(1.0),
            "particle {k}: {} vs {}",
            out[k],
            expect[k]
        );
    }
    // The y velocities are normal to every r_ij and do not enter the divergence: the sum
    // above used only u_x, and it matched.
}

#[test]
fn the_density_term_adds_gamma_times_the_density_deviation_to_the_hand_computed_source() {
    // The same three particles at rest (no divergence, zero pressure), masses 30 kg each
    // (kernel sums 1,193 and 1,540 kg/m³, above ρ0 = 1,000): the sweep gives
    // p_i = −γ (ρ0 − ρ*_i) / (Δt² Σ_j A_ij) with ρ*_i = Σ_j m_j W_ij + m_i W(0).
    let ThreeParticles { delta, kernel, domain, position, volume } = ThreeParticles::new();
    let neighbours = brute_force(&domain, &position, 3, kernel.support());
    let sph = Sph { domain: &domain, kernel: &kernel, neighbours: &neighbours, position: &position, volume: &volume };
    let (rho0, dt, gamma) = (1000.0, 1e-3, 0.01);
    let rest = vec![Vector::<2>::zeros(); 3];
    let density_of = |mass: f64| {
        let (w0, w1, w2) = (kernel.value(0.0), kernel.value(delta), kernel.value(2.0 * delta));
        [mass * (w0 + w1 + w2), mass * (w0 + 2.0 * w1), mass * (w0 + w1 + w2)]
    };
    let (f1, f2) = (kernel.derivative(delta) / delta, kernel.derivative(2.0 * delta) / (2.0 * delta));
    let (a1, a2) = (-2.0 * 0.01 * f1, -2.0 * 0.01 * f2);
    let sum_a = [a1 + a2, 2.0 * a1, a1 + a2];
    let sweep = |mass: f64, compression_only: bool| {
        let masses = vec![mass; 3];
        let density = DensityRelaxation { factor: gamma, mass: &masses, compression_only };
        let mut out = vec![0.0; 3];
        jacobi_sweep(&sph, &rest, &[0.0; 3], rho0, dt, SurfaceCondition::Closed, Some(density), &mut out);
        out
    };
    // Compressed: positive pressures, with or without the clamp.
    let density = density_of(30.0);
    assert!(density.iter().all(|&rho| rho > rho0), "{density:?}");
    for compression_only in [false, true] {
        let out = sweep(30.0, compression_only);
        for k in 0..3 {
            let expect = -gamma * (rho0 - density[k]) / (dt * dt * sum_a[k]);
            assert!(expect > 0.0);
            assert!((out[k] - expect).abs() < 1e-9 * expect, "particle {k}: {} vs {expect}", out[k]);
        }
    }
    // Expanded (masses 2 kg: kernel sums below ρ0): negative pressures, or none with the clamp.
    let density = density_of(2.0);
    let out = sweep(2.0, false);
    for k in 0..3 {
        let expect = -gamma * (rho0 - density[k]) / (dt * dt * sum_a[k]);
        assert!(expect < 0.0);
        assert!((out[k] - expect).abs() < 1e-9 * expect.abs(), "particle {k}: {} vs {expect}", out[k]);
    }
    assert_eq!(sweep(2.0, true), vec![0.0; 3]);
}

#[test]
fn the_step_holds_only_the_stages_the_scene_calls_for() {
    let tgv = repository_scene("taylor_green.toml");
    let sim = Simulation::<2>::new(&tgv).unwrap();
    let stages = sim.stages();
    assert!(stages.contains(&Stage::Viscosity));
    assert!(stages.contains(&Stage::Shifting));
    for absent in [Stage::BodyForce, Stage::Ghosts, Stage::Xsph] {
        assert!(!stages.contains(&absent), "{absent:?} in a periodic viscous scene without gravity: {stages:?}");
    }

    let mut inviscid = tgv.clone();
    inviscid.physics.viscosity = None;
    inviscid.stabilisation.shifting = None;
    inviscid.resolution.dx = 0.05;
    let sim = Simulation::<2>::new(&inviscid).unwrap();
    assert!(!sim.stages().contains(&Stage::Viscosity));
    assert!(!sim.stages().contains(&Stage::Shifting));

    let mut boxed = repository_scene("box_at_rest.toml");
    boxed.resolution.dx = 0.05;
    let sim = Simulation::<2>::new(&boxed).unwrap();
    for present in [Stage::Ghosts, Stage::BodyForce, Stage::Xsph] {
        assert!(sim.stages().contains(&present), "{present:?} missing: {:?}", sim.stages());
    }
    assert!(!sim.stages().contains(&Stage::Viscosity));
}

#[test]
fn a_short_cavity_run_stays_bounded() {
    let mut cavity = repository_scene("cavity_re100.toml");
    cavity.resolution.dx = 0.04;
    cavity.time.end = 2.0;
    let mut sim = Simulation::<2>::new(&cavity).unwrap();
    while !sim.finished() {
        let info = sim.advance().unwrap();
        assert!(info.max_speed < 1.5, "step {}: max speed {} above 1.5 × lid speed", info.step, info.max_speed);
    }
    let p = &sim.world.particles;
    for i in 0..sim.world.fluid_count() {
        let x = p.position[i];
        assert!(x.iter().all(|c| (0.0..=1.0).contains(c)), "particle {i} at {x:?} outside the cavity");
    }
}

#[test]
fn a_box_at_rest_stays_at_rest_with_a_hydrostatic_pressure() {
    let mut boxed = repository_scene("box_at_rest.toml");
    boxed.resolution.dx = 0.05;
    boxed.time.end = 2.0;
    let mut sim = Simulation::<2>::new(&boxed).unwrap();
    let bound = 0.01 * (9.81f64 * 1.0).sqrt();
    while !sim.finished() {
        let info = sim.advance().unwrap();
        assert!(info.max_speed < bound, "step {}: spurious speed {} above 1% of √(gH)", info.step, info.max_speed);
    }
    let p = &sim.world.particles;
    let n = sim.world.fluid_count();
    let deviation: Vec<f64> = (0..n).map(|i| p.pressure[i] - 1000.0 * 9.81 * (1.0 - p.position[i][1])).collect();
    let mean = deviation.iter().sum::<f64>() / n as f64;
    let worst = deviation.iter().map(|d| (d - mean).abs()).fold(0.0, f64::max);
    assert!(worst < 0.02 * 1000.0 * 9.81, "pressure off ρg(H − y) by {worst} Pa (more than 2% of ρgH)");
}

#[test]
fn couette_start_up_reaches_half_the_plate_speed() {
    let mut couette = repository_scene("couette.toml");
    couette.resolution.dx = 5e-5;
    couette.domain.max[0] = 0.6e-3;
    couette.fluid.blocks = vec![exisph::config::Block::Box { min: vec![0.0, 0.0], max: vec![0.6e-3, 1.0e-3] }];
    couette.output.probes.clear();
    couette.time.end = 0.6;
    let mut sim = Simulation::<2>::new(&couette).unwrap();
    while !sim.finished() {
        sim.advance().unwrap();
    }
    // Mean x velocity of the particles within 0.05 L of the centre line.
    let p = &sim.world.particles;
    let centre: Vec<f64> = (0..sim.world.fluid_count())
        .filter(|&i| (p.position[i][1] - 0.5e-3).abs() < 0.5e-4)
        .map(|i| p.velocity[i][0])
        .collect();
    let u = centre.iter().sum::<f64>() / centre.len() as f64;
    // The series at t = 0.6 s is within 0.3% of the steady 1.25e-5 m/s.
    assert!((u - 1.25e-5).abs() < 0.02 * 1.25e-5, "centre-line speed {u}");
}

#[test]
fn particles_that_start_outside_a_wall_are_an_error() {
    let mut cavity = repository_scene("cavity_re100.toml");
    cavity.resolution.dx = 0.05;
    cavity.domain.max[0] = 0.9;
    match Simulation::<2>::new(&cavity) {
        Err(e) => assert!(e.to_string().contains("fluid.blocks") || e.to_string().contains("outside"), "{e}"),
        Ok(_) => panic!("a block reaching beyond the domain must be rejected"),
    }
}

#[test]
fn a_3d_box_at_rest_stays_at_rest() {
    // The same code path in 3D: six free-slip walls, corners by triple mirrors.
    let scene = Scene::from_toml(
        r#"
        dimension = 3
        [domain]
        min = [0.0, 0.0, 0.0]
        max = [0.6, 0.6, 0.6]
        [resolution]
        dx = 0.05
        [fluid]
        density = 1000.0
        blocks = [{ shape = "box", min = [0.0, 0.0, 0.0], max = [0.6, 0.6, 0.6] }]
        initial_pressure = { kind = "hydrostatic", reference = [0.0, 0.0, 0.6] }
        [physics]
        body_force = [0.0, 0.0, -9.81]
        [walls]
        x_min = { condition = "free_slip" }
        x_max = { condition = "free_slip" }
        y_min = { condition = "free_slip" }
        y_max = { condition = "free_slip" }
        z_min = { condition = "free_slip" }
        z_max = { condition = "free_slip" }
        [stabilisation]
        background_pressure = 600.0
        xsph_eps = 0.5
        [time]
        end = 0.5
        "#,
    )
    .unwrap();
    let mut sim = Simulation::<3>::new(&scene).unwrap();
    // A corner particle has 7 images; every fluid particle here is within the ghost layer of
    // at least one wall.
    assert!(sim.world.particles.count(exisph::Kind::Ghost) > sim.world.fluid_count());
    let bound = 0.01 * (9.81f64 * 0.6).sqrt();
    while !sim.finished() {
        let info = sim.advance().unwrap();
        assert!(info.max_speed < bound, "step {}: spurious speed {}", info.step, info.max_speed);
    }
}

#[test]
fn a_run_ends_exactly_at_its_end_without_a_sliver_of_a_step() {
    let mut scene = repository_scene("cavity_re100.toml");
    scene.resolution.dx = 0.05;
    scene.time.dt = Some(0.003);
    scene.time.end = 0.01;
    let mut sim = Simulation::<2>::new(&scene).unwrap();
    let mut steps = Vec::new();
    while !sim.finished() {
        steps.push(sim.advance().unwrap().dt);
    }
    // 0.003 + 0.003, then the remaining 0.004 (less than two steps) as two equal halves.
    let expected = [0.003, 0.003, 0.002, 0.002];
    assert_eq!(steps.len(), expected.len(), "{steps:?}");
    for (dt, want) in steps.iter().zip(expected) {
        assert!((dt - want).abs() < 1e-12, "{steps:?}");
    }
    assert!((sim.time - 0.01).abs() < 1e-15, "ends at {}", sim.time);
}

#[test]
fn the_shift_correction_costs_one_neighbour_pass_and_only_when_declared() {
    let mut vortex = repository_scene("taylor_green.toml");
    vortex.resolution.dx = 0.05;
    vortex.time.end = 0.05;
    let passes = |correction: Option<ShiftCorrection>| {
        let mut scene = vortex.clone();
        scene.stabilisation.shift_correction = correction;
        let mut sim = Simulation::<2>::new(&scene).unwrap();
        while !sim.finished() {
            sim.advance().unwrap();
        }
        sim.passes_per_step()
    };
    let (plain, corrected) = (passes(None), passes(Some(ShiftCorrection::TaylorSeries)));
    assert_eq!(corrected, plain + 1.0, "passes per step: {corrected} with the correction, {plain} without");
}

#[test]
fn the_tensile_control_is_the_symmetric_form_while_every_pressure_is_positive() {
    // The Taylor–Green pressure ranges over ±ρ0 U²/2 = ±0.5 Pa: a background pressure of 10 Pa
    // keeps every P_i = p_i + p_b positive, so the control never switches; without one, the
    // negative half of the field switches to the difference form and the flow changes.
    let mut vortex = repository_scene("taylor_green.toml");
    vortex.resolution.dx = 0.05;
    vortex.time.end = 0.1;
    let run = |form: PressureGradientForm, background: Option<f64>| {
        let mut scene = vortex.clone();
        scene.stabilisation.pressure_gradient = form;
        scene.stabilisation.background_pressure = background;
        let mut sim = Simulation::<2>::new(&scene).unwrap();
        while !sim.finished() {
            sim.advance().unwrap();
        }
        sim.world.particles.velocity[..sim.world.fluid_count()].to_vec()
    };
    // Two runs agree only to rounding: the parallel reductions (the pinned mean pressure) add
    // in an order that depends on the threads.
    let largest_change =
        |a: &[Vector<2>], b: &[Vector<2>]| a.iter().zip(b).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max);
    let positive = Some(10.0);
    let same = largest_change(
        &run(PressureGradientForm::TensileControl, positive),
        &run(PressureGradientForm::Symmetric, positive),
    );
    assert!(same < 1e-9, "the control moved a velocity by {same} m/s with every pressure positive");
    let (control, symmetric) =
        (run(PressureGradientForm::TensileControl, None), run(PressureGradientForm::Symmetric, None));
    let change = largest_change(&control, &symmetric);
    assert!(change > 1e-6, "the control changed no velocity by more than {change} m/s");
    let difference = run(PressureGradientForm::Difference, None);
    let change = largest_change(&difference, &symmetric);
    assert!(change > 1e-6, "the difference form changed no velocity by more than {change} m/s");
}
