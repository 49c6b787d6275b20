//! The semi-implicit ISPH reference scheme at small sizes: the PPE it solves, checked against
//! an independent brute-force assembly; the solvers against each other; the explicit scheme's
//! Jacobi sweeps against it; bad input; and a short run that must stay bounded.

use crate::repository_scene;
use exisph::config::{PpeSolver, PpeVariant, Scene, SchemeSpec, SemiImplicitIsphConfig};
use exisph::free_surface::SurfaceCondition;
use exisph::neighbours::brute_force;
use exisph::operators::Sph;
use exisph::particles::Kind;
use exisph::schemes::explicit_isph::jacobi_sweep;
use exisph::schemes::projection::pin_mean_pressure;
use exisph::schemes::semi_implicit_isph::SemiImplicitIsph;
use exisph::schemes::Steps;
use exisph::simulation::Simulation;
use exisph::world::SimulationError;

fn small(name: &str, variant: PpeVariant, solver: PpeSolver) -> Scene {
    let mut scene = repository_scene(name);
    scene.resolution.dx = 0.05;
    scene.scheme = SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig { variant, solver });
    scene
}

fn cg(tolerance: f64) -> PpeSolver {
    PpeSolver::ConjugateGradient { tolerance, max_iterations: 5000 }
}

fn semi_implicit(sim: &Simulation<2>) -> &SemiImplicitIsph<2> {
    sim.scheme().state::<SemiImplicitIsph<2>>().expect("the semi-implicit scheme")
}

/// One step; fails the test if the list was rebuilt at the end of it (then the scheme's `r*`
/// no longer matches the particle order).
fn one_step(scene: &Scene) -> (Simulation<2>, f64) {
    let mut sim = Simulation::<2>::new(scene).unwrap();
    let rebuilds = sim.world.rebuilds;
    let info = sim.advance().unwrap();
    assert_eq!(sim.world.rebuilds, rebuilds, "the list was rebuilt during the step");
    (sim, info.dt)
}

/// The relative residual of the PPE the last step solved, assembled independently: brute-force
/// neighbours at `r*`, the kernel, the ghost pressures as the step left them
/// (`p_g = p_s + ρ0 F · (x_g − x_s)`), and the same consistency correction of the right-hand side.
fn independent_residual(sim: &Simulation<2>, dt: f64, variant: PpeVariant) -> f64 {
    let scheme = semi_implicit(sim);
    let (position, velocity) = (scheme.projection().position_star(), scheme.projection().velocity_star());
    let world = &sim.world;
    let p = &world.particles;
    let n = world.fluid_count();
    assert_eq!(position.len(), p.len());
    let kernel = &world.kernel;
    let neighbours = brute_force(&world.domain, position, n, kernel.support());
    let sources: &[u32] = world.ghosts.as_ref().map(|g| g.sources()).unwrap_or(&[]);
    let hydrostatic = world.body_force.map(|f| f * world.rho0);
    let source_of = |j: usize| if j < n { j } else { sources[j - n] as usize };

    // Per row: source b_i, Laplacian of p (ghosts included), hydrostatic ghost terms, diagonal.
    let mut rows = Vec::with_capacity(n);
    for i in 0..n {
        let (mut b, mut laplacian, mut ghost_terms, mut diagonal, mut density) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for &j in neighbours.of(i) {
            let j = j as usize;
            let r_ij = world.domain.displacement(&position[i], &position[j]);
            let r = r_ij.norm();
            let f = kernel.gradient_factor(r);
            let a = -2.0 * p.volume[j] * f;
            laplacian += a * (p.pressure[j] - p.pressure[i]);
            b += p.volume[j] * f * (velocity[j] - velocity[i]).dot(&r_ij);
            density += p.mass[j] * kernel.value(r);
            if j >= n {
                if let Some(gradient) = hydrostatic {
                    ghost_terms += a * gradient.dot(&(position[j] - position[source_of(j)]));
                }
            }
            if source_of(j) != i {
                diagonal += a;
            }
        }
        let b = match variant {
            PpeVariant::DivergenceFree => world.rho0 / dt * b,
            PpeVariant::DensityInvariant => (world.rho0 - (density + p.mass[i] * kernel.value(0.0))) / (dt * dt),
        };
        rows.push((b, laplacian, ghost_terms, diagonal));
    }
    // Row form N p = g with g = Σ A c − b, made consistent by g − λ N_ii.
    let g: Vec<f64> = rows.iter().map(|(b, _, c, _)| c - b).collect();
    let weighted: f64 = (0..n).map(|i| p.volume[i] * g[i]).sum();
    let weight: f64 = (0..n).map(|i| p.volume[i] * rows[i].3).sum();
    let lambda = weighted / weight;
    let (mut residual, mut norm) = (0.0, 0.0);
    for (i, (_, laplacian, ghost_terms, diagonal)) in rows.iter().enumerate() {
        let g = g[i] - lambda * diagonal;
        // N p = −(Laplacian without the ghost terms) = ghost_terms − laplacian.
        let e = g - (ghost_terms - laplacian);
        residual += e * e;
        norm += g * g;
    }
    (residual / norm).sqrt()
}

#[test]
fn the_assembled_system_is_solved() {
    let scenes = ["taylor_green.toml", "cavity_re100.toml", "box_at_rest.toml"];
    for name in scenes {
        for variant in [PpeVariant::DivergenceFree, PpeVariant::DensityInvariant] {
            for (solver, bound) in [
                (cg(1e-8), 1e-7),
                (PpeSolver::BiCgStab { tolerance: 1e-8, max_iterations: 5000 }, 1e-7),
                (PpeSolver::Direct, 1e-10),
            ] {
                let (sim, dt) = one_step(&small(name, variant, solver));
                let info = *semi_implicit(&sim).last_solve().unwrap();
                let residual = independent_residual(&sim, dt, variant);
                assert!(
                    residual <= bound,
                    "{name} {variant:?} {solver:?}: independent residual {residual:e} above {bound:e} ({info:?})"
                );
                assert!(info.relative_residual <= bound, "{name} {variant:?}: reported {info:?}");
                if !matches!(solver, PpeSolver::Direct) {
                    // The reported residual is the same quantity (rounding apart).
                    let ratio = residual / info.relative_residual;
                    assert!((0.5..2.0).contains(&ratio), "{name} {variant:?}: {residual:e} vs {info:?}");
                    assert!(info.iterations > 0);
                }
                assert_eq!(info.unknowns, sim.world.fluid_count());
            }
        }
    }
}

#[test]
fn direct_and_conjugate_gradient_agree() {
    for name in ["taylor_green.toml", "cavity_re100.toml", "box_at_rest.toml"] {
        for variant in [PpeVariant::DivergenceFree, PpeVariant::DensityInvariant] {
            let pressure = |solver| {
                let (sim, _) = one_step(&small(name, variant, solver));
                let n = sim.world.fluid_count();
                let p = sim.world.particles.pressure[..n].to_vec();
                let mean = p.iter().sum::<f64>() / n as f64;
                p.iter().map(|p| p - mean).collect::<Vec<f64>>()
            };
            let exact = pressure(PpeSolver::Direct);
            let iterative = pressure(cg(1e-11));
            let difference: f64 = exact.iter().zip(&iterative).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
            let size: f64 = exact.iter().map(|a| a * a).sum::<f64>().sqrt();
            assert!(
                difference <= 1e-6 * size,
                "{name} {variant:?}: CG and direct differ by {:e} (relative)",
                difference / size
            );
        }
    }
}

#[test]
fn jacobi_sweeps_converge_to_the_direct_solution() {
    // A tiny periodic Taylor–Green vortex, inviscid so that u* = u^n, r* = r^n + u^n Δt.
    let mut scene = repository_scene("taylor_green.toml");
    scene.resolution.dx = 0.1;
    scene.physics.viscosity = None;
    scene.stabilisation.shifting = None;
    scene.time.dt = Some(0.01);
    scene.scheme = SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig {
        variant: PpeVariant::DivergenceFree,
        solver: PpeSolver::Direct,
    });
    let start = Simulation::<2>::new(&scene).unwrap();
    let n = start.world.fluid_count();
    assert_eq!(n, 100);
    let target = start.world.mean_fluid_pressure();
    let (sim, dt) = one_step(&scene);
    let exact = &sim.world.particles.pressure[..n];

    let scheme = semi_implicit(&sim);
    let (position, velocity) = (scheme.projection().position_star(), scheme.projection().velocity_star());
    let world = &sim.world;
    let neighbours = brute_force(&world.domain, position, n, world.kernel.support());
    let volume = &world.particles.volume;
    let sph = Sph { domain: &world.domain, kernel: &world.kernel, neighbours: &neighbours, position, volume };
    let mut pressure = start.world.particles.pressure[..n].to_vec();
    let mut next = vec![0.0; n];
    let size = exact.iter().map(|p| (p - target).powi(2)).sum::<f64>().sqrt();
    let difference = |p: &[f64]| p.iter().zip(exact).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt() / size;
    let initial = difference(&pressure);
    for _ in 0..5000 {
        jacobi_sweep(&sph, velocity, &pressure, world.rho0, dt, SurfaceCondition::Closed, None, &mut next);
        pin_mean_pressure(&mut next, &volume[..n], target);
        std::mem::swap(&mut pressure, &mut next);
    }
    let last = difference(&pressure);
    assert!(
        last < 1e-9,
        "5000 pinned Jacobi sweeps are {last:e} (relative) from the direct solution (start {initial:e})"
    );
}

fn scheme_error(scheme: &str) -> String {
    let base = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/scenes/taylor_green.toml"),
    )
    .unwrap();
    let text = format!("{base}\n[scheme]\n{scheme}\n");
    match Scene::from_toml(&text) {
        Err(e) => e.to_string(),
        Ok(scene) => panic!("accepted: {:?}", scene.scheme),
    }
}

#[test]
fn scene_keys_parse_with_defaults_and_bad_values_name_their_key() {
    let base = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/scenes/taylor_green.toml"),
    )
    .unwrap();
    let parse = |scheme: &str| Scene::from_toml(&format!("{base}\n[scheme]\n{scheme}\n")).unwrap().scheme;
    assert_eq!(
        parse("kind = \"semi_implicit_isph\""),
        SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig {
            variant: PpeVariant::DivergenceFree,
            solver: PpeSolver::ConjugateGradient { tolerance: 1e-8, max_iterations: 5000 }
        })
    );
    assert_eq!(
        parse(
            "kind = \"semi_implicit_isph\"\nvariant = \"density_invariant\"\n\
             solver = { kind = \"bicgstab\", tolerance = 1e-6 }"
        ),
        SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig {
            variant: PpeVariant::DensityInvariant,
            solver: PpeSolver::BiCgStab { tolerance: 1e-6, max_iterations: 5000 }
        })
    );
    assert_eq!(
        parse("kind = \"semi_implicit_isph\"\nsolver = { kind = \"direct\" }"),
        SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig {
            variant: PpeVariant::DivergenceFree,
            solver: PpeSolver::Direct
        })
    );

    let kind = "kind = \"semi_implicit_isph\"\n";
    for (solver, key) in [
        ("{ kind = \"conjugate_gradient\", tolerance = 0.0 }", "scheme.solver.tolerance"),
        ("{ kind = \"conjugate_gradient\", tolerance = 2.0 }", "scheme.solver.tolerance"),
        ("{ kind = \"bicgstab\", tolerance = nan }", "scheme.solver.tolerance"),
        ("{ kind = \"conjugate_gradient\", max_iterations = 0 }", "scheme.solver.max_iterations"),
        ("{ kind = \"bicgstab\", max_iterations = 0 }", "scheme.solver.max_iterations"),
    ] {
        let e = scheme_error(&format!("{kind}solver = {solver}"));
        assert!(e.contains(&format!("`{key}`")), "expected key {key} in: {e}");
    }
    let e = scheme_error(&format!("{kind}solver = {{ kind = \"conjugate_gradient\", tolerence = 1e-6 }}"));
    assert!(e.contains("tolerence"), "{e}");
    let e = scheme_error(&format!("{kind}solver = {{ kind = \"gmres\" }}"));
    assert!(e.contains("gmres"), "{e}");
    let e = scheme_error(&format!("{kind}variant = \"weakly_compressible\""));
    assert!(e.contains("weakly_compressible"), "{e}");
}

#[test]
fn a_solver_that_cannot_converge_is_an_error_naming_the_step() {
    let scene = small(
        "cavity_re100.toml",
        PpeVariant::DivergenceFree,
        PpeSolver::ConjugateGradient { tolerance: 1e-10, max_iterations: 1 },
    );
    let mut sim = Simulation::<2>::new(&scene).unwrap();
    match sim.advance() {
        Err(e @ SimulationError::PressureSolve { step: 1, .. }) => {
            let message = e.to_string();
            assert!(message.contains("step 1"), "{message}");
            assert!(message.contains("conjugate_gradient") && message.contains("1 iterations"), "{message}");
        }
        other => panic!("expected a pressure-solve error at step 1, got {other:?}"),
    }
}

#[test]
fn an_open_domain_without_a_free_surface_is_refused() {
    let mut scene = small("cavity_re100.toml", PpeVariant::DivergenceFree, cg(1e-8));
    scene.walls.y_max = None;
    match Simulation::<2>::new(&scene) {
        Err(e) => assert!(e.to_string().contains("`free_surface`") && e.to_string().contains("y_max"), "{e}"),
        Ok(_) => panic!("an open top needs a declared free surface"),
    }
}

#[test]
fn a_short_cavity_run_stays_bounded() {
    let mut cavity = small("cavity_re100.toml", PpeVariant::DivergenceFree, cg(1e-8));
    cavity.time.end = 1.0;
    let mut sim = Simulation::<2>::new(&cavity).unwrap();
    while !sim.finished() {
        let info = sim.advance().unwrap();
        assert!(info.max_speed < 1.5, "step {}: max speed {} above 1.5 × lid speed", info.step, info.max_speed);
        let solve = sim.scheme().last_solve().unwrap();
        assert!(solve.relative_residual <= 1e-8, "step {}: {solve:?}", info.step);
    }
    let p = &sim.world.particles;
    for i in p.range(Kind::Fluid) {
        let x = p.position[i];
        assert!(x.iter().all(|c| (0.0..=1.0).contains(c)), "particle {i} at {x:?} outside the cavity");
    }
    assert!(sim.passes_per_step() >= 3.0, "viscosity, PPE assembly and gradient: {}", sim.passes_per_step());
}

#[test]
fn the_pattern_and_factorisation_kept_between_rebuilds_still_solve() {
    // The matrix pattern (and the symbolic Cholesky factorisation) is rebuilt only with the
    // neighbour list; the steps in between rewrite the values only and must solve as well.
    let mut cavity = small("cavity_re100.toml", PpeVariant::DivergenceFree, PpeSolver::Direct);
    cavity.time.end = 0.5;
    let mut sim = Simulation::<2>::new(&cavity).unwrap();
    // (rebuild count before the previous step, its nonzeros): no rebuild from the start of the
    // previous step to the end of this one means both solved on the same list.
    let (mut kept, mut previous) = (0, None);
    while !sim.finished() {
        let before = sim.world.rebuilds;
        let info = sim.advance().unwrap();
        let solve = *sim.scheme().last_solve().unwrap();
        assert!(solve.relative_residual <= 1e-10, "step {}: {solve:?}", info.step);
        if let Some((rebuilds, nonzeros)) = previous {
            if rebuilds == sim.world.rebuilds {
                assert_eq!(solve.nonzeros, nonzeros, "step {}: the pattern changed without a rebuild", info.step);
                kept += 1;
            }
        }
        previous = Some((before, solve.nonzeros));
    }
    assert!(kept > 10, "only {kept} steps reused the pattern");
}
