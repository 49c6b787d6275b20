//! The example scenes of `studies/scenes/examples/` at small size, each against what it must
//! show.

use exisph::config::Scene;
use exisph::particles::Kind;
use exisph::simulation::Simulation;
use nalgebra::{Matrix2, Matrix3, Vector3};

fn example(name: &str) -> Scene {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/scenes/examples").join(name);
    Scene::from_file(&path).unwrap()
}

/// The semi-axes `(a, b)` (a ≤ b) of the uniform ellipse with the particles' second moments
/// (a uniform ellipse's covariance has eigenvalues a²/4 and b²/4) [m].
fn semi_axes(sim: &Simulation<2>) -> (f64, f64) {
    let p = &sim.world.particles;
    let fluid = p.range(Kind::Fluid);
    let n = fluid.len() as f64;
    let mean = p.position[fluid.clone()].iter().sum::<nalgebra::Vector2<f64>>() / n;
    let covariance = p.position[fluid].iter().map(|x| (x - mean) * (x - mean).transpose()).sum::<Matrix2<f64>>() / n;
    let eigen = covariance.symmetric_eigenvalues();
    let (small, large) = (eigen.min(), eigen.max());
    (2.0 * small.sqrt(), 2.0 * large.sqrt())
}

/// The RMS over the particles of the velocity's departure from its least-squares linear fit
/// `u ≈ G x + c`, over the RMS speed.
fn departure_from_linear(sim: &Simulation<2>) -> f64 {
    let p = &sim.world.particles;
    let fluid = p.range(Kind::Fluid);
    let rows = || p.position[fluid.clone()].iter().map(|x| Vector3::new(x[0], x[1], 1.0));
    let normal: Matrix3<f64> = rows().map(|r| r * r.transpose()).sum();
    let inverse = normal.try_inverse().unwrap();
    let (mut residual, mut speed) = (0.0, 0.0);
    for component in 0..2 {
        let rhs: Vector3<f64> = rows().zip(&p.velocity[fluid.clone()]).map(|(r, u)| r * u[component]).sum();
        let coefficients = inverse * rhs;
        for (r, u) in rows().zip(&p.velocity[fluid.clone()]) {
            residual += (u[component] - coefficients.dot(&r)).powi(2);
            speed += u[component].powi(2);
        }
    }
    (residual / speed).sqrt()
}

/// Monaghan's semi-axis `a(t)` of the elliptical drop: `da/dt = −A a`,
/// `dA/dt = A² (a⁴ − 1)/(a⁴ + 1)` from `a = 1`, `A = A0`, by RK4 in 10⁴ steps.
fn exact_semi_axis(a0_rate: f64, t: f64) -> f64 {
    let rate = |(a, big_a): (f64, f64)| (-a * big_a, big_a * big_a * (a.powi(4) - 1.0) / (a.powi(4) + 1.0));
    let (mut state, steps) = ((1.0, a0_rate), 10_000);
    let h = t / steps as f64;
    let add = |(a, b): (f64, f64), (c, d): (f64, f64), s: f64| (a + s * c, b + s * d);
    for _ in 0..steps {
        let k1 = rate(state);
        let k2 = rate(add(state, k1, h / 2.0));
        let k3 = rate(add(state, k2, h / 2.0));
        let k4 = rate(add(state, k3, h));
        state = (
            state.0 + h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0),
            state.1 + h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1),
        );
    }
    state.0
}

#[test]
fn a_disc_given_a_linear_velocity_stays_a_linear_ellipse_of_constant_area() {
    let scene = example("drop_linear_velocity.toml");
    let mut sim = Simulation::<2>::new(&scene).unwrap();
    let (a0, b0) = semi_axes(&sim);
    assert!(departure_from_linear(&sim) < 1e-12, "the expression gives the linear field exactly");
    let mut worst_linear: f64 = 0.0;
    while !sim.finished() {
        sim.advance().unwrap();
        worst_linear = worst_linear.max(departure_from_linear(&sim));
    }
    let (a, b) = semi_axes(&sim);
    let area_change = a * b / (a0 * b0) - 1.0;
    let exact = exact_semi_axis(100.0, sim.time);
    let axis_error = a / a0 / exact - 1.0;
    println!(
        "t = {:.4} s, {} steps: a/a0 = {:.4} (exact {exact:.4}, {:+.2} %), b/b0 = {:.4}, area {:+.3} %, \
         largest departure from linear {:.4}",
        sim.time,
        sim.step,
        a / a0,
        100.0 * axis_error,
        b / b0,
        100.0 * area_change,
        worst_linear
    );
    assert!(area_change.abs() < 0.01, "the area changed by {:+.3} %", 100.0 * area_change);
    assert!(axis_error.abs() < 0.01, "a/a0 = {:.4} against Monaghan's {exact:.4}", a / a0);
    assert!(worst_linear < 0.05, "the velocity departed from linear by {worst_linear:.4} (RMS over RMS speed)");
}

/// A 2D tank of `blocks` (TOML) with walls on every face, at Δx = 0.05.
fn tank_of(blocks: &str, extra: &str) -> String {
    format!(
        r#"
        dimension = 2
        [domain]
        min = [0.0, 0.0]
        max = [2.0, 2.0]
        [resolution]
        dx = 0.05
        [fluid]
        density = 1000.0
        blocks = [{blocks}]
        {extra}
        [physics]
        body_force = [0.0, -9.81]
        [walls]
        x_min = {{ condition = "free_slip" }}
        x_max = {{ condition = "free_slip" }}
        y_min = {{ condition = "free_slip" }}
        y_max = {{ condition = "free_slip" }}
        [free_surface]
        detector = {{ kind = "marrone" }}
        "#
    )
}

fn error_naming(text: &str, key: &str, words: &str) {
    match Scene::from_toml(text) {
        Err(e) => {
            let e = e.to_string();
            assert!(e.contains(&format!("`{key}`")) && e.contains(words), "expected `{key}` and {words:?} in: {e}");
        }
        Ok(_) => panic!("accepted a scene that should fail on `{key}`"),
    }
}

#[test]
fn fluid_with_a_hole_is_the_lattice_outside_the_hole() {
    let holed = r#"{ shape = "difference", of = { shape = "box", min = [0.0, 0.0], max = [1.0, 1.0] },
                     minus = [{ shape = "disc", centre = [0.5, 0.5], radius = 0.25 }] }"#;
    let scene = Scene::from_toml(&tank_of(holed, "")).unwrap();
    let sim = Simulation::<2>::new(&scene).unwrap();
    let p = &sim.world.particles;
    let fluid = p.range(Kind::Fluid);
    // 20 × 20 lattice points, less those with centres inside the disc.
    let inside_hole = (0..400)
        .filter(|k| {
            let (x, y) = (0.025 + 0.05 * (k % 20) as f64, 0.025 + 0.05 * (k / 20) as f64);
            (x - 0.5f64).powi(2) + (y - 0.5f64).powi(2) < 0.0625
        })
        .count();
    assert_eq!(fluid.len(), 400 - inside_hole);
    assert!(p.position[fluid].iter().all(|x| (x - nalgebra::Vector2::new(0.5, 0.5)).norm() >= 0.25));
    // A sloped polygon (a wedge of water on the floor) fills only under its slope.
    let wedge = r#"{ shape = "polygon", vertices = [[0.0, 0.0], [1.5, 0.0], [0.0, 0.75]] }"#;
    let sim = Simulation::<2>::new(&Scene::from_toml(&tank_of(wedge, "")).unwrap()).unwrap();
    let p = &sim.world.particles;
    assert!(p.position[p.range(Kind::Fluid)].iter().all(|x| x[0] + 2.0 * x[1] < 1.5));
    let area = p.count(Kind::Fluid) as f64 * 0.05 * 0.05;
    assert!((area / (0.5 * 1.5 * 0.75) - 1.0).abs() < 0.05, "the wedge holds {area} m² of 0.5625");
}

#[test]
fn every_bad_geometry_and_expression_names_its_key() {
    let disc = |centre: &str, radius: &str| format!("{{ shape = \"disc\", centre = {centre}, radius = {radius} }}");
    Scene::from_toml(&tank_of(&disc("[1.0, 1.0]", "0.5"), "")).unwrap();
    error_naming(&tank_of(&disc("[1.0, 1.0]", "-0.5"), ""), "fluid.blocks[0].radius", "positive");
    error_naming(&tank_of(&disc("[1.0]", "0.5"), ""), "fluid.blocks[0].centre", "2 components");
    error_naming(&tank_of(&disc("[1.8, 1.0]", "0.5"), ""), "fluid.blocks[0]", "outside the domain");
    let sphere = r#"{ shape = "sphere", centre = [1.0, 1.0], radius = 0.5 }"#;
    error_naming(&tank_of(sphere, ""), "fluid.blocks[0]", "3D block");
    let two_points = r#"{ shape = "polygon", vertices = [[0.0, 0.0], [1.0, 0.0]] }"#;
    error_naming(&tank_of(two_points, ""), "fluid.blocks[0].vertices", "at least 3 vertices");
    let bow_tie = r#"{ shape = "polygon", vertices = [[0.0, 0.0], [1.0, 1.0], [1.0, 0.0], [0.0, 1.0]] }"#;
    error_naming(&tank_of(bow_tie, ""), "fluid.blocks[0].vertices", "cross themselves");
    let flat = r#"{ shape = "polygon", vertices = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]] }"#;
    error_naming(&tank_of(flat, ""), "fluid.blocks[0].vertices", "no area");
    let empty_difference =
        r#"{ shape = "difference", of = { shape = "box", min = [0.0, 0.0], max = [1.0, 1.0] }, minus = [] }"#;
    error_naming(&tank_of(empty_difference, ""), "fluid.blocks[0].minus", "at least one");
    let bad_hole = r#"{ shape = "difference", of = { shape = "box", min = [0.0, 0.0], max = [1.0, 1.0] },
                        minus = [{ shape = "disc", centre = [0.5, 0.5], radius = 0.0 }] }"#;
    error_naming(&tank_of(bad_hole, ""), "fluid.blocks[0].minus[0].radius", "positive");
    // A block that ends up with no particle (a disc between lattice points) names itself.
    let tiny = Scene::from_toml(&tank_of(&disc("[1.0, 1.0]", "0.01"), "")).unwrap();
    let e = Simulation::<2>::new(&tiny).unwrap_err().to_string();
    assert!(e.contains("fluid.blocks[0]") && e.contains("no particle"), "{e}");

    let square = r#"{ shape = "box", min = [0.0, 0.0], max = [1.0, 1.0] }"#;
    let field = |u: &str| format!("initial_velocity = {{ kind = \"expression\", u = {u} }}");
    Scene::from_toml(&tank_of(square, &field(r#"["y", "-x"]"#))).unwrap();
    error_naming(&tank_of(square, &field(r#"["y"]"#)), "fluid.initial_velocity.u", "2 expressions");
    error_naming(&tank_of(square, &field(r#"["y", "-z"]"#)), "fluid.initial_velocity.u[1]", "`z`");
    error_naming(&tank_of(square, &field(r#"["y *", "x"]"#)), "fluid.initial_velocity.u[0]", "does not parse");
    let pressure = "initial_pressure = { kind = \"expression\", p = \"1000 * t\" }";
    error_naming(&tank_of(square, pressure), "fluid.initial_pressure.p", "`t`");
    // A value that is not finite where a particle sits names the key and the place.
    let log = "initial_pressure = { kind = \"expression\", p = \"log(x - 0.5)\" }";
    let e = Simulation::<2>::new(&Scene::from_toml(&tank_of(square, log)).unwrap()).unwrap_err().to_string();
    assert!(e.contains("fluid.initial_pressure.p") && e.contains("NaN"), "{e}");
}

#[test]
fn a_column_with_a_hole_closes_the_hole_as_it_falls() {
    let mut scene = example("column_with_hole.toml");
    scene.resolution.dx = 0.02;
    scene.time.end = 0.25;
    let mut sim = Simulation::<2>::new(&scene).unwrap();
    let (centre, radius) = (nalgebra::Vector2::new(0.3, 0.3), 0.15);
    // The particles lining the hole at the start, by id.
    let p = &sim.world.particles;
    let ring: Vec<u32> =
        p.range(Kind::Fluid).filter(|&i| (p.position[i] - centre).norm() < radius + 0.03).map(|i| p.id[i]).collect();
    let on_a_surface = |sim: &Simulation<2>| {
        let p = &sim.world.particles;
        p.range(Kind::Fluid)
            .filter(|&i| ring.contains(&p.id[i]) && p.flags[i].contains(exisph::particles::Flags::FREE_SURFACE))
            .count()
    };
    sim.advance().unwrap();
    let lining = on_a_surface(&sim);
    while !sim.finished() {
        sim.advance().unwrap();
    }
    let left = on_a_surface(&sim);
    println!(
        "{} particles around the hole: {lining} on its surface after the first step, {left} on a free surface at \
         t = {:.3} s; {} wall put-backs in {} steps",
        ring.len(),
        sim.time,
        sim.world.wall_put_backs,
        sim.step
    );
    assert!(lining >= 20, "the hole's surface is flagged from the start ({lining} of {})", ring.len());
    assert!(left * 4 < lining, "{left} of the {lining} particles that lined the hole are still on a free surface");
}

/// The least-squares slope `dy/dx` of the free-surface particles more than 0.1 m from the side
/// walls of a 1 m tank.
fn surface_slope(sim: &Simulation<2>) -> f64 {
    let p = &sim.world.particles;
    let surface: Vec<_> = p
        .range(Kind::Fluid)
        .filter(|&i| p.flags[i].contains(exisph::particles::Flags::FREE_SURFACE))
        .map(|i| p.position[i])
        .filter(|x| x[0] > 0.1 && x[0] < 0.9)
        .collect();
    let n = surface.len() as f64;
    let (mx, my) = (surface.iter().map(|x| x[0]).sum::<f64>() / n, surface.iter().map(|x| x[1]).sum::<f64>() / n);
    let sxy: f64 = surface.iter().map(|x| (x[0] - mx) * (x[1] - my)).sum();
    let sxx: f64 = surface.iter().map(|x| (x[0] - mx).powi(2)).sum();
    sxy / sxx
}

#[test]
fn a_shaken_tank_sloshes_and_a_held_sideways_force_tilts_its_surface_by_f_over_g() {
    let mut scene = example("tank_shaken.toml");
    scene.resolution.dx = 0.025;
    scene.time.end = 2.0;
    let mut sim = Simulation::<2>::new(&scene).unwrap();
    let mut highest: f64 = 0.0;
    while !sim.finished() {
        sim.advance().unwrap();
        let p = &sim.world.particles;
        highest = p.position[p.range(Kind::Fluid)].iter().map(|x| x[1]).fold(highest, f64::max);
    }
    println!("shaken: {} steps, highest particle {highest:.4} m, {} put-backs", sim.step, sim.world.wall_put_backs);
    assert!(highest < 0.55, "the sway of 5 mm at 0.85 ω1 threw fluid to {highest} m");

    // 0.2 g sideways, ramped in over about 1.5 s and held: the surface settles to the slope
    // −F_x/g = 0.2 (rising towards x = 0).
    scene.physics.body_force_of_t = Some(vec!["-0.2 * 9.81 * (1 - exp(-((t / 1.5)^2)))".into(), "-9.81".into()]);
    scene.time.end = 5.0;
    let mut sim = Simulation::<2>::new(&scene).unwrap();
    while !sim.finished() {
        sim.advance().unwrap();
    }
    let slope = surface_slope(&sim);
    println!(
        "held: {} steps, surface slope {slope:.4} (hydrostatics −0.2), {} put-backs",
        sim.step, sim.world.wall_put_backs
    );
    assert!((slope + 0.2).abs() < 0.02, "surface slope {slope:.4}, hydrostatics −0.2");
}

/// A column of water made in code: 10 particles wide and `rows` high at Δx = 0.05 from the
/// origin, at rest, with the hydrostatic pressure below a surface at `surface` [m] if given.
fn column_of_particles(rows: usize, surface: Option<f64>) -> exisph::setup::FluidParticles<2> {
    let mut fluid = exisph::setup::FluidParticles::<2>::default();
    for k in 0..10 * rows {
        let x = nalgebra::Vector2::new(0.025 + 0.05 * (k % 10) as f64, 0.025 + 0.05 * (k / 10) as f64);
        fluid.position.push(x);
        fluid.velocity.push(nalgebra::Vector2::zeros());
        fluid.volume.push(0.0025);
        if let Some(top) = surface {
            fluid.pressure.push(1000.0 * 9.81 * (top - x[1]));
        }
    }
    fluid
}

#[test]
fn particles_made_in_code_are_checked_field_by_field() {
    let text = tank_of(r#"{ shape = "box", min = [0.0, 0.0], max = [1.0, 1.0] }"#, "");
    let without_blocks =
        text.replace(r#"blocks = [{ shape = "box", min = [0.0, 0.0], max = [1.0, 1.0] }]"#, "blocks = []");
    let scene = Scene::from_toml(&without_blocks).unwrap();
    let e = Simulation::<2>::new(&scene).unwrap_err().to_string();
    assert!(e.contains("fluid.blocks") && e.contains("from_particles"), "{e}");
    let column = || column_of_particles(10, None);
    let sim = Simulation::<2>::from_particles(&scene, &column()).unwrap();
    assert_eq!(sim.world.particles.count(Kind::Fluid), 100);
    let message = |fluid: &exisph::setup::FluidParticles<2>, scene: &Scene| {
        Simulation::<2>::from_particles(scene, fluid).unwrap_err().to_string()
    };
    let mut short = column();
    short.velocity.pop();
    assert!(message(&short, &scene).contains("`particles.velocity`"));
    let mut outside = column();
    outside.position[7][0] = 2.5;
    assert!(message(&outside, &scene).contains("`particles.position[7]`"));
    let mut empty = column();
    empty.volume[3] = 0.0;
    assert!(message(&empty, &scene).contains("`particles.volume[3]`"));
    let with_blocks = Scene::from_toml(&text).unwrap();
    assert!(message(&column(), &with_blocks).contains("`fluid.blocks`"));
}

#[test]
fn a_run_of_particles_made_in_code_restarts_bit_for_bit() {
    use exisph::checkpoint::Checkpoint;
    let scene = Scene::from_toml(&tank_of("", "")).unwrap();
    let fluid = column_of_particles(20, Some(1.0));
    let state = |sim: &Simulation<2>| {
        let p = &sim.world.particles;
        p.range(Kind::Fluid)
            .flat_map(|i| [p.position[i][0], p.position[i][1], p.velocity[i][0], p.pressure[i], f64::from(p.id[i])])
            .map(f64::to_bits)
            .collect::<Vec<_>>()
    };
    let mut whole = Simulation::<2>::from_particles(&scene, &fluid).unwrap();
    let mut before = Simulation::<2>::from_particles(&scene, &fluid).unwrap();
    for _ in 0..30 {
        whole.advance().unwrap();
    }
    for _ in 0..12 {
        before.advance().unwrap();
    }
    let path = std::env::temp_dir().join(format!("exisph-particles-restart-{}.exck", std::process::id()));
    before.checkpoint(0.0).write(&path).unwrap();
    let checkpoint = Checkpoint::read(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    let mut after = Simulation::<2>::restore(&scene, &checkpoint).unwrap();
    for _ in 12..30 {
        after.advance().unwrap();
    }
    assert_eq!(state(&whole), state(&after));
}

#[test]
fn study_run_writes_every_bodys_loads() {
    use exisph::runner::{self, RunOptions, Silent};
    // A column released beside a box standing on the floor, a disc above the box.
    let column = r#"{ shape = "box", min = [0.0, 0.0], max = [1.0, 1.0] }"#;
    let bodies = r#"bodies = [{ shape = "circle", centre = [1.5, 1.1], radius = 0.15, condition = "free_slip" },
                               { shape = "box", min = [1.2, 0.0], max = [1.6, 0.4], condition = "free_slip" }]
"#;
    let mut scene = Scene::from_toml(&format!("{bodies}{}", tank_of(column, ""))).unwrap();
    scene.time.end = 0.05;
    scene.output.probe_interval = Some(0.01);
    let dir = std::env::temp_dir().join(format!("exisph-loads-{}", std::process::id()));
    let options = RunOptions { out_dir: dir.clone(), git_revision: None, restart: None };
    let outcome = runner::run::<2>(&scene, &options, &mut Silent).unwrap();
    assert!(outcome.completed());
    let text = std::fs::read_to_string(dir.join("loads.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,body,fx_pressure,fy_pressure,fx_viscous,fy_viscous,fx,fy"));
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    // Both bodies at every sample from the first step on (five or six samples to 0.05 s).
    assert!(rows.len() >= 10 && rows.len() % 2 == 0, "{} rows", rows.len());
    assert!(rows.chunks(2).all(|pair| pair[0][1] == 0.0 && pair[1][1] == 1.0 && pair[0][0] == pair[1][0]));
    let last = &outcome.simulation.loads;
    let tail = &rows[rows.len() - 2..];
    for (body, row) in tail.iter().enumerate() {
        assert_eq!(row[6], last[body].total()[0], "body {body}: fx as the simulation has it");
        assert!(row.iter().all(|v| v.is_finite()));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The fluid's energy, kinetic plus potential above the floor, `Σ m (|u|²/2 + g y)` [J/m].
fn energy(sim: &Simulation<2>) -> f64 {
    let p = &sim.world.particles;
    p.range(Kind::Fluid).map(|i| p.mass[i] * (0.5 * p.velocity[i].norm_squared() + 9.81 * p.position[i][1])).sum()
}

/// Runs `sim` to its end, calling `each` after every step, and checks that the fluid's energy
/// stays within 1 % of its start (a dam break only loses energy; the explicit scheme gains a
/// few tenths of a per cent, the tank without its body as much) and that no particle is inside a
/// wall or body after any step. Returns the largest energy over the start's, and when.
fn run_bounded(sim: &mut Simulation<2>, mut each: impl FnMut(&mut Simulation<2>)) -> (f64, f64) {
    let start = energy(sim);
    let mut largest: (f64, f64) = (0.0, 0.0);
    while !sim.finished() {
        sim.advance().unwrap();
        if energy(sim) / start > largest.0 {
            largest = (energy(sim) / start, sim.time);
        }
        let n = sim.world.fluid_count();
        let ghosts = sim.world.ghosts.as_ref().unwrap();
        assert!(
            ghosts.penetration(&sim.world.particles.position[..n]).is_none(),
            "a particle inside at step {}",
            sim.step
        );
        each(sim);
    }
    assert!(largest.0 <= 1.01, "the energy rose to {largest:?} of its start");
    largest
}

#[test]
fn a_dam_break_runs_up_a_sloped_beach_and_stays_out_of_it() {
    let mut scene = example("sloped_beach.toml");
    scene.resolution.dx = 0.025;
    scene.time.end = 1.2;
    let mut sim = Simulation::<2>::new(&scene).unwrap();
    // The run-up: the highest fluid particle over the slope, away from the right wall's jet.
    let mut run_up: f64 = 0.0;
    let largest = run_bounded(&mut sim, |sim| {
        let p = &sim.world.particles;
        let over_the_slope = p.range(Kind::Fluid).map(|i| p.position[i]).filter(|x| x[0] > 1.0 && x[0] < 1.9);
        run_up = over_the_slope.fold(run_up, |top, x| top.max(x[1]));
    });
    let final_energy = energy(&sim);
    println!(
        "run-up {run_up:.3} m over the slope; energy at most {largest:?} of its start; {} wall put-backs in {} steps",
        sim.world.wall_put_backs, sim.step
    );
    // The slope reaches 0.45 m at x = 1.9 m: the surge climbs to the right wall. Measured at
    // revision 4b34d6d + the polygon body: run-up 0.569 m; the energy at most 1.0027 of its
    // start, at t = 0.035 s, the same with and without the beach (the explicit scheme's start);
    // 5,934 wall put-backs in 1,636 steps (2,714 in 2,350 at Δx = 0.02 with shifting, 1,999 of
    // them on the beach: the surge's toe and the splash, as on the planar walls, issue 27).
    assert!(run_up > 0.4, "the surge reached {run_up} m up the beach");
    assert!(final_energy.is_finite());
}

#[test]
fn a_dam_break_in_an_l_shaped_tank_strikes_the_overhang_from_below() {
    let mut scene = example("l_tank.toml");
    scene.resolution.dx = 0.025;
    scene.time.end = 1.2;
    let mut sim = Simulation::<2>::new(&scene).unwrap();
    // The overhang's load, upward when the surge strikes its underside [N/m].
    let mut strike: (f64, f64) = (0.0, 0.0);
    let largest = run_bounded(&mut sim, |sim| {
        let up = sim.world.body_loads(None)[0].total()[1];
        if up > strike.1 {
            strike = (sim.time, up);
        }
    });
    println!(
        "the overhang's largest upward load {:.1} N/m at t = {:.3} s; energy at most {largest:?} of its start; {} \
         wall put-backs in {} steps",
        strike.1, strike.0, sim.world.wall_put_backs, sim.step
    );
    // The column's weight is 1000 × 9.81 × 0.32 = 3139 N/m. Measured: 3,386 N/m upward at
    // t = 0.508 s; the energy at most 1.0054 of its start, at t = 0.021 s; 4,058 wall put-backs
    // in 1,918 steps (most under the overhang, where the surge's splash meets it).
    assert!(strike.1 > 0.3 * 3139.0, "the overhang's largest upward load was {} N/m", strike.1);
}
