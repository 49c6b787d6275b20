//! The wall models (`walls.ghosts`): what a pressure sensor on a wall reads in a tank at rest,
//! a column of water falling onto the floor, with mirror and with fixed ghosts, and the dam
//! break's p1 against a published δ-SPH run.

use exisph::config::{Scene, SemiImplicitIsphConfig, WallGhosts, WcsphConfig};
use exisph::output::probes::interpolate;
use exisph::simulation::Simulation;
use exisph::Vector;

/// A closed 1 m × 1 m tank at Δx = 0.02 m with water `depth` deep between `x_from` and `x_to`
/// at `y_from`, δ-SPH (no detector: the surface is intrinsic), walls with `ghosts`.
fn tank(ghosts: &str, x_from: f64, x_to: f64, y_from: f64, depth: f64, end: f64) -> Scene {
    let text = format!(
        r#"
        dimension = 2
        [domain]
        min = [0.0, 0.0]
        max = [1.0, 1.0]
        [resolution]
        dx = 0.02
        [fluid]
        density = 1000.0
        blocks = [{{ shape = "box", min = [{x_from}, {y_from}], max = [{x_to}, {top}] }}]
        initial_pressure = {{ kind = "hydrostatic", reference = [0.0, {top}] }}
        [physics]
        body_force = [0.0, -9.81]
        [walls]
        x_min = {{ condition = "free_slip" }}
        x_max = {{ condition = "free_slip" }}
        y_min = {{ condition = "free_slip" }}
        y_max = {{ condition = "free_slip" }}
        ghosts = "{ghosts}"
        [scheme]
        kind = "wcsph"
        artificial_viscosity = 0.02
        density_diffusion = 0.1
        [time]
        end = {end}
        cfl = 0.2
        "#,
        top = y_from + depth
    );
    Scene::from_toml(&text).unwrap()
}

/// The sensor of `study dam-break` at `y` on the right wall, `Σ_j p_j W_j V_j` over the fluid and
/// the ghosts (the Shepard weight not divided out) [Pa].
fn wall_sensor(sim: &Simulation<2>, y: f64) -> f64 {
    wall_sensor_at(sim, 1.0, y)
}

/// The same sensor at `(x, y)` [Pa].
fn wall_sensor_at(sim: &Simulation<2>, x: f64, y: f64) -> f64 {
    let w = &sim.world;
    let sample = interpolate(&Vector::<2>::new(x, y), &w.particles, &w.domain, &w.kernel);
    if sample.support_count == 0 {
        return 0.0;
    }
    sample.pressure * sample.weight
}

#[test]
fn a_wall_sensor_reads_the_hydrostatic_pressure_of_a_tank_at_rest() {
    let (rho, g, depth) = (1000.0, 9.81, 0.6);
    for ghosts in ["mirror", "fixed"] {
        let mut sim = Simulation::<2>::new(&tank(ghosts, 0.0, 1.0, 0.0, depth, 0.3)).unwrap();
        let heights = [0.1, 0.16, 0.3, 0.45];
        let read = |sim: &Simulation<2>| heights.map(|y| wall_sensor(sim, y) / (rho * g * (depth - y)) - 1.0);
        let start = read(&sim);
        while !sim.finished() {
            sim.advance().unwrap();
        }
        let end = read(&sim);
        for (k, y) in heights.iter().enumerate() {
            assert!(
                start[k].abs() < 0.01,
                "{ghosts}, y = {y}: the sensor reads ρg(H − y) × (1 {:+.4}) at rest",
                start[k]
            );
            assert!(end[k].abs() < 0.01, "{ghosts}, y = {y}: after 0.3 s ρg(H − y) × (1 {:+.4})", end[k]);
        }
        assert_eq!(sim.world.wall_put_backs, 0, "{ghosts}: a tank at rest needed put-backs");
    }
}

#[test]
fn fixed_wall_ghosts_hold_a_falling_column_with_far_fewer_put_backs_than_mirrors() {
    // A 0.2 m square column released 0.1 m above the floor lands at 1.4 m/s and spreads to both
    // walls. With mirror ghosts the spreading film lies on the floor, where a particle's own
    // image no longer repels it: measured 21,650 put-backs in 0.6 s, against 262 with fixed
    // ghosts (all in films on the floor and on the walls they run up).
    let mut put_backs = Vec::new();
    for ghosts in ["mirror", "fixed"] {
        let scene = tank(ghosts, 0.4, 0.6, 0.1, 0.2, 0.6);
        assert_eq!(scene.walls.ghosts, if ghosts == "fixed" { WallGhosts::Fixed } else { WallGhosts::Mirror });
        let mut sim = Simulation::<2>::new(&scene).unwrap();
        while !sim.finished() {
            sim.advance().unwrap();
        }
        put_backs.push(sim.world.wall_put_backs);
    }
    let (mirror, fixed) = (put_backs[0], put_backs[1]);
    assert!(
        mirror > 1000,
        "the mirror walls held the column with {mirror} put-backs: the test no longer shows the leak"
    );
    assert!(50 * fixed < mirror, "fixed ghosts needed {fixed} put-backs against the mirrors' {mirror}");
}

/// `values` at `t` by linear interpolation in the increasing `time` (held at the ends).
fn at(time: &[f64], values: &[f64], t: f64) -> f64 {
    let k = time.partition_point(|&s| s < t).clamp(1, time.len() - 1);
    let w = ((t - time[k - 1]) / (time[k] - time[k - 1])).clamp(0.0, 1.0);
    values[k - 1] + w * (values[k] - values[k - 1])
}

#[test]
fn a_coarse_delta_sph_dam_break_follows_trixiparticles_delta_sph_at_p1() {
    // Code to code: the study's δ-SPH case (α = 0.02, δ = 0.1, CFL 0.2, fixed wall ghosts) at
    // Δx = 0.03 (H/20) against TrixiParticles' δ-SPH run of Marrone et al.'s set-up at H/400, p1
    // averaged over 0.1 in t √(g/H) as the study does, over the first impact t √(g/H) ∈ [2, 3.6].
    // Measured: RMS 0.034 with fixed wall ghosts, 0.136 with mirror ghosts.
    let (g, height, rho): (f64, f64, f64) = (9.81, 0.6, 1000.0);
    let mut scene = crate::repository_scene("dam_break_2d.toml");
    scene.resolution.dx = 0.03;
    scene.free_surface = None;
    scene.stabilisation.xsph_eps = None;
    scene.scheme = exisph::config::SchemeSpec::Wcsph(WcsphConfig {
        sound_speed: None,
        tait_exponent: 7.0,
        integrator: Default::default(),
        artificial_viscosity: Some(0.02),
        density_diffusion: Some(0.1),
    });
    scene.walls.ghosts = WallGhosts::Fixed;
    scene.time.cfl = 0.2;
    scene.time.end = 3.6 * (height / g).sqrt();
    scene.validate().unwrap();
    let mut sim = Simulation::<2>::new(&scene).unwrap();
    let (mut time, mut p1) = (vec![0.0], vec![0.0]);
    while !sim.finished() {
        sim.advance().unwrap();
        time.push(sim.time * (g / height).sqrt());
        p1.push(wall_sensor_at(&sim, 3.22, 0.16) / (rho * g * height));
    }
    let p1 = exisph_analysis::signal::moving_average(&time, &p1, 0.1).unwrap();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("studies/reference/dambreak2d_trixiparticles_dsph_y160mm.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let (mut t_ref, mut p_ref) = (Vec::new(), Vec::new());
    for line in text.lines().filter(|l| !l.starts_with('#')).skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        if v[0] == 400.0 {
            t_ref.push(v[1]);
            p_ref.push(v[2]);
        }
    }
    let p_ref = exisph_analysis::signal::moving_average(&t_ref, &p_ref, 0.1).unwrap();
    let deviations: Vec<f64> = t_ref
        .iter()
        .zip(&p_ref)
        .filter(|(t, _)| (2.0..=3.6).contains(*t))
        .map(|(&t, &p)| at(&time, &p1, t) - p)
        .collect();
    let rms = (deviations.iter().map(|d| d * d).sum::<f64>() / deviations.len() as f64).sqrt();
    assert!(deviations.len() > 100, "{} reference points in [2, 3.6]", deviations.len());
    assert!(rms < 0.06, "p1 is {rms:.3} RMS from TrixiParticles' δ-SPH over the first impact");
}

#[test]
fn fixed_wall_ghosts_refuse_a_moving_wall_and_a_symmetric_ppe_solver_naming_the_key() {
    let mut cavity = crate::repository_scene("cavity_re100.toml");
    cavity.walls.ghosts = WallGhosts::Fixed;
    let error = cavity.validate().unwrap_err().to_string();
    assert!(error.contains("walls.y_max.velocity") && error.contains("at rest"), "{error}");
    let mut tank = tank("fixed", 0.0, 1.0, 0.0, 0.6, 0.1);
    tank.scheme = exisph::config::SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig {
        variant: Default::default(),
        solver: exisph::config::PpeSolver::ConjugateGradient { tolerance: 1e-8, max_iterations: 1000 },
    });
    tank.free_surface = Some(exisph::config::FreeSurface {
        detector: exisph::config::FreeSurfaceDetector::Density { threshold: 0.99 },
    });
    let error = tank.validate().unwrap_err().to_string();
    assert!(error.contains("scheme.solver") && error.contains("bicgstab"), "{error}");
    tank.scheme = exisph::config::SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig {
        variant: Default::default(),
        solver: exisph::config::PpeSolver::bicgstab(),
    });
    tank.validate().unwrap();
}
