//! A box on the tank floor with fixed ghosts (`bodies = [{ shape = "box", … }]`): where its
//! ghosts are, the states they take from the fluid, the hydrostatic load, and a tank at rest
//! with the box in it staying at rest in 2D and 3D (the case mirror ghosts failed at the
//! box's convex corners).

use exisph::config::Scene;
use exisph::particles::Kind;
use exisph::ppe::PressureSolveError;
use exisph::simulation::Simulation;
use exisph::world::SimulationError;
use nalgebra::Vector2;

const G: f64 = 9.81;
const RHO: f64 = 1000.0;

/// Explicit ISPH with Marrone's detector and XSPH: the treatment of most of these tanks.
pub(crate) const EXPLICIT: &str = r#"
        [free_surface]
        detector = { kind = "marrone" }
        [stabilisation]
        xsph_eps = 0.5
        [time]
        cfl = 0.1"#;

/// δ-SPH (Marrone et al. 2011), the reference scheme run beside the explicit one on the 3D
/// dam break: the surface is intrinsic, and its artificial viscosity replaces XSPH.
const DELTA_SPH: &str = r#"
        [scheme]
        kind = "wcsph"
        artificial_viscosity = 0.02
        density_diffusion = 0.1
        [time]
        cfl = 0.2"#;

/// Semi-implicit ISPH with Marrone's detector and XSPH, its PPE solved by BiCGStab (a box's
/// fixed ghosts make the matrix non-symmetric, so conjugate gradient and Cholesky are refused).
/// Without the compression veto: the tank's top layer sinks towards the second (measured at
/// Δx = 0.05, without the box too: 0.027 m apart at t = 1.04 s, 0.023 m below its place), its
/// Shepard sum reaches 1.0001, the veto takes every surface particle at once, and with no
/// Dirichlet row the fixed ghosts' PPE is singular (an error, not a diverging solve).
const SEMI_IMPLICIT: &str = r#"
        [free_surface]
        detector = { kind = "marrone", compressed_above = inf }
        [stabilisation]
        xsph_eps = 0.5
        [scheme]
        kind = "semi_implicit_isph"
        solver = { kind = "bicgstab", tolerance = 1e-8 }
        [time]
        cfl = 0.1"#;

/// A tank of `extent` with a free surface at `depth`, Marrone's detector, and a box of
/// `box_min`–`box_max` standing on its floor.
fn tank(dimension: usize, dx: f64, extent: &[f64], depth: f64, box_min: &[f64], box_max: &[f64], extra: &str) -> Scene {
    let body = box_body(box_min, box_max);
    Scene::from_toml(&tank_text(dimension, dx, extent, depth, &body, &format!("{EXPLICIT}\n{extra}"))).unwrap()
}

/// `[a, b, …]`.
pub(crate) fn list(v: &[f64]) -> String {
    format!("[{}]", v.iter().map(|x| format!("{x}")).collect::<Vec<_>>().join(", "))
}

/// The body table of a free-slip box `box_min`–`box_max`.
fn box_body(box_min: &[f64], box_max: &[f64]) -> String {
    format!(r#"{{ shape = "box", min = {}, max = {}, condition = "free_slip" }}"#, list(box_min), list(box_max))
}

/// The distance from `x` to the box `box_min`–`box_max` (zero inside) [m].
fn distance_to_box(x: &[f64], box_min: &[f64], box_max: &[f64]) -> f64 {
    (0..x.len()).map(|a| (box_min[a] - x[a]).max(x[a] - box_max[a]).max(0.0).powi(2)).sum::<f64>().sqrt()
}

/// The scene text of [`tank`] with the body table `body`, and `treatment` ([`EXPLICIT`] or
/// [`DELTA_SPH`], which end in the `[time]` table, and the run's `end` after it).
pub(crate) fn tank_text(dimension: usize, dx: f64, extent: &[f64], depth: f64, body: &str, treatment: &str) -> String {
    let up = dimension - 1;
    let mut fluid_max = extent.to_vec();
    fluid_max[up] = depth;
    let mut reference = vec![0.0; dimension];
    reference[up] = depth;
    let mut force = vec![0.0; dimension];
    force[up] = -G;
    let axes = ["x", "y", "z"];
    let mut walls: Vec<String> =
        (0..dimension).map(|a| format!("{}_min = {{ condition = \"free_slip\" }}", axes[a])).collect();
    walls.extend((0..up).map(|a| format!("{}_max = {{ condition = \"free_slip\" }}", axes[a])));
    let text = format!(
        r#"
        dimension = {dimension}
        bodies = [{body}]
        [domain]
        min = {zero}
        max = {extent}
        [resolution]
        dx = {dx}
        [fluid]
        density = {RHO}
        blocks = [{{ shape = "box", min = {zero}, max = {fluid_max} }}]
        initial_pressure = {{ kind = "hydrostatic", reference = {reference} }}
        [physics]
        body_force = {force}
        [walls]
        {walls}
        {treatment}
        "#,
        zero = list(&vec![0.0; dimension]),
        extent = list(extent),
        fluid_max = list(&fluid_max),
        reference = list(&reference),
        force = list(&force),
        walls = walls.join("\n"),
    );
    text
}

/// The 2D tank: 2 m × 1.2 m, water 1 m deep, a 0.4 m × 0.3 m box on the floor at x = 0.8 m.
fn tank_2d(dx: f64, extra: &str) -> Scene {
    tank(2, dx, &[2.0, 1.2], 1.0, &[0.8, 0.0], &[1.2, 0.3], extra)
}

#[test]
fn the_fixed_ghosts_fill_the_layer_inside_the_box_and_their_images_lie_in_the_fluid() {
    let simulation = Simulation::<2>::new(&tank_2d(0.05, "end = 1.0")).unwrap();
    let world = &simulation.world;
    let ghosts = world.ghosts.as_ref().unwrap();
    let p = &world.particles;
    let (first, n_mirror) = (p.range(Kind::Ghost).start, ghosts.sources().len());
    let fixed: Vec<_> = (first + n_mirror..p.len()).collect();
    assert!(!fixed.is_empty());
    // The ghost layer: the kernel support plus the neighbour-list skin.
    let layer = world.kernel.support() * (1.0 + exisph::world::SKIN_FRACTION);
    // Every fixed ghost is in the box's column, at most a ghost layer below the floor, and
    // within the ghost layer of an open face.
    for &g in &fixed {
        let x = p.position[g];
        assert!(x[0] > 0.8 && x[0] < 1.2 && x[1] < 0.3 && x[1] > -layer - 0.05, "ghost at {x:?}");
        let depth = (x[0] - 0.8).min(1.2 - x[0]).min(0.3 - x[1]);
        assert!(depth < layer, "ghost at {x:?} is {depth} m inside");
        let expect = if x[1] > 0.0 { Some(0) } else { None };
        assert_eq!(ghosts.body_of(g - first), expect, "the ghost at {x:?} stands for the box, or the floor below");
    }
    // They fill the layer once: the ghosts of the top face's middle (away from the corners)
    // number its area over Δx².
    let top_middle = fixed.iter().filter(|&&g| (0.95..1.05).contains(&p.position[g][0])).count();
    let rows = fixed.iter().filter(|&&g| (p.position[g][0] - 1.0).abs() < 0.025 && p.position[g][1] > 0.15).count();
    assert_eq!(top_middle, 2 * rows, "two columns of the lattice, {rows} rows each");
    // A fluid particle in the box's corner support sees ghosts on both sides of the corner.
    let corner = Vector2::new(1.225, 0.325);
    let near = fixed.iter().filter(|&&g| (p.position[g] - corner).norm() < world.kernel.support()).count();
    assert!(near >= 3, "{near} fixed ghosts within the support of the corner particle");
}

#[test]
fn the_fixed_ghosts_take_the_hydrostatic_pressure_and_the_mirrored_velocity() {
    let mut simulation = Simulation::<2>::new(&tank_2d(0.05, "end = 1.0")).unwrap();
    // A uniform flow: the top face's ghosts reverse its vertical part, the side faces' its
    // horizontal part, and the ghosts below the floor both.
    let u = Vector2::new(0.3, -0.2);
    let n_fluid = simulation.world.fluid_count();
    simulation.world.particles.velocity[..n_fluid].iter_mut().for_each(|v| *v = u);
    simulation.world.update_ghosts();
    let world = &simulation.world;
    let p = &world.particles;
    let first = p.range(Kind::Ghost).start + world.ghosts.as_ref().unwrap().sources().len();
    let mut checked = [0; 3];
    for g in first..p.len() {
        let x = p.position[g];
        // The hydrostatic pressure continued into the box: ρ g (H − y), exact.
        let hydrostatic = RHO * G * (1.0 - x[1]);
        assert!((p.pressure[g] - hydrostatic).abs() < 1e-6 * hydrostatic, "p = {} at {x:?}", p.pressure[g]);
        let v = p.velocity[g];
        let (side, top) = ((x[0] - 0.8).min(1.2 - x[0]), 0.3 - x[1]);
        if x[1] < 0.0 {
            assert!((v + u).norm() < 1e-12, "below the floor at {x:?}: {v:?}");
            checked[0] += 1;
        } else if top < side {
            assert!((v - Vector2::new(u[0], -u[1])).norm() < 1e-12, "under the top at {x:?}: {v:?}");
            checked[1] += 1;
        } else if side < top {
            assert!((v - Vector2::new(-u[0], u[1])).norm() < 1e-12, "inside a side at {x:?}: {v:?}");
            checked[2] += 1;
        }
    }
    assert!(checked.iter().all(|&n| n > 0), "{checked:?}");
}

#[test]
fn the_load_on_a_box_in_water_at_rest_is_the_weight_of_the_water_above_it() {
    let mut simulation = Simulation::<2>::new(&tank_2d(0.025, "end = 1.0")).unwrap();
    let loads = simulation.world.body_loads(None);
    // The top face, 0.4 m wide at 0.7 m depth, carries ρ g 0.7 × 0.4 down; the sides cancel
    // (measured: +1.05 %, as the cylinder's buoyancy at R/Δx = 10; the fixed ghosts below the
    // floor stand for the floor and are not counted).
    let weight = RHO * G * 0.7 * 0.4;
    let force = loads[0].total();
    eprintln!("load on the box {force:?} N/m, {:+.2} % off the water above", 100.0 * (-force[1] / weight - 1.0));
    assert!((force[1] + weight).abs() < 0.02 * weight, "force {force:?}, water above {weight}");
    assert!(force[0].abs() < 0.01 * weight, "force {force:?}");
}

/// Runs `scene` to its end: the largest fluid speed over the run, and the largest within 0.15 m
/// of the body (`distance` from it), over √(g H).
pub(crate) fn largest_speed<const D: usize>(scene: &Scene, depth: f64, distance: impl Fn(&[f64]) -> f64) -> (f64, f64) {
    let mut simulation = Simulation::<D>::new(scene).unwrap();
    let (mut largest, mut near): (f64, f64) = (0.0, 0.0);
    while !simulation.finished() {
        simulation.advance().unwrap();
        largest = largest.max(simulation.max_speed());
        let p = &simulation.world.particles;
        for i in p.range(Kind::Fluid) {
            if distance(p.position[i].as_slice()) < 0.15 {
                near = near.max(p.velocity[i].norm());
            }
        }
    }
    let ghosts = simulation.world.ghosts.as_ref().unwrap();
    assert!(ghosts.penetration(&simulation.world.particles.position[..simulation.world.fluid_count()]).is_none());
    let scale = (G * depth).sqrt();
    (largest / scale, near / scale)
}

/// The largest speeds of [`largest_speed`] in the tank `text` with its body and without it.
pub(crate) fn speeds_with_and_without_the_body<const D: usize>(
    text: &str,
    depth: f64,
    distance: impl Fn(&[f64]) -> f64 + Copy,
) -> [(f64, f64); 2] {
    let with = largest_speed::<D>(&Scene::from_toml(text).unwrap(), depth, distance);
    let i = text.find("bodies =").unwrap();
    let j = i + text[i..].find('\n').unwrap();
    let scene = Scene::from_toml(&format!("{}{}", &text[..i], &text[j..])).unwrap();
    let without = largest_speed::<D>(&scene, depth, distance);
    eprintln!("largest speed (anywhere, near the body) / √(gH): with the body {with:?}, without {without:?}");
    [with, without]
}

#[test]
fn a_tank_at_rest_with_a_box_on_its_floor_stays_at_rest_in_2d() {
    // Mirror ghosts let the fluid flow off the box's top corners: 5 % of √(gH) at 0.5 s
    // (measured on an earlier branch at Δx = 0.025). With fixed ghosts, to 2 s at Δx = 0.05,
    // measured: 9.04e-3 √(gH) anywhere (8.96e-3 without the box, the surface's noise) and
    // 1.30e-3 within 0.15 m of the box (1.30e-3 in the same place without it).
    let (min, max) = ([0.8, 0.0], [1.2, 0.3]);
    let text = tank_text(2, 0.05, &[2.0, 1.2], 1.0, &box_body(&min, &max), &format!("{EXPLICIT}\nend = 2.0"));
    let [(speed, near), (plain, plain_near)] =
        speeds_with_and_without_the_body::<2>(&text, 1.0, |x| distance_to_box(x, &min, &max));
    assert!(speed < 1.1 * plain && speed < 0.01, "largest speed {speed} √(gH), {plain} without the box");
    assert!(near < 1.5 * plain_near && near < 3e-3, "near the box {near} √(gH), {plain_near} without it");
}

#[test]
fn a_tank_at_rest_with_a_box_on_its_floor_stays_at_rest_in_3d() {
    let (min, max) = ([0.5, 0.3, 0.0], [0.9, 0.7, 0.2]);
    // To 0.5 s at Δx = 0.05, measured: 1.59e-2 √(gH) anywhere (1.59e-2 without the box) and
    // 1.63e-3 within 0.15 m of the box (1.38e-3 in the same place without it).
    let text = tank_text(3, 0.05, &[1.4, 1.0, 0.7], 0.5, &box_body(&min, &max), &format!("{EXPLICIT}\nend = 0.5"));
    let [(speed, near), (plain, plain_near)] =
        speeds_with_and_without_the_body::<3>(&text, 0.5, |x| distance_to_box(x, &min, &max));
    assert!(speed < 1.1 * plain && speed < 0.02, "largest speed {speed} √(gH), {plain} without the box");
    assert!(near < 1.5 * plain_near && near < 3e-3, "near the box {near} √(gH), {plain_near} without it");
}

#[test]
fn a_tank_at_rest_with_a_box_on_its_floor_stays_near_rest_with_delta_sph() {
    // δ-SPH reads the fixed ghosts' density from their interpolated pressure. Its square
    // lattice at rest is only metastable: the plain tank (no box) keeps 3.6e-4 √(gH) to 2 s
    // but, seeded by round-off, rearranges from t ≈ 5.5 s: 2.1e-2 √(gH) at 6.5 s and 2.6e-2
    // at 7.5 s (snapshot speeds, `study run` on this tank to 8 s). The box seeds that
    // rearrangement earlier, so the comparison is with that level, not with the unseeded 2 s:
    // measured at 2 s, 1.11e-2 √(gH) anywhere and 8.1e-3 within 0.15 m of the box. With
    // mirror ghosts (an earlier branch, Δx = 0.025) δ-SPH reached 4e-2 √(gH) by 0.5 s here.
    let (min, max) = ([0.8, 0.0], [1.2, 0.3]);
    let scene = Scene::from_toml(&tank_text(
        2,
        0.05,
        &[2.0, 1.2],
        1.0,
        &box_body(&min, &max),
        &format!("{DELTA_SPH}\nend = 2.0"),
    ))
    .unwrap();
    let (speed, near) = largest_speed::<2>(&scene, 1.0, |x| distance_to_box(x, &min, &max));
    eprintln!("δ-SPH, largest speed (anywhere, near the box) / √(gH): {speed}, {near}");
    assert!(speed < 0.02 && near < 0.02, "largest speed {speed} √(gH), {near} near the box");
}

#[test]
fn a_tank_at_rest_with_a_box_on_its_floor_stays_at_rest_with_semi_implicit_isph() {
    // The fixed ghosts enter the PPE matrix through their interpolation stencils. To 2 s at
    // Δx = 0.05, measured: 8.60e-3 √(gH) anywhere (8.60e-3 without the box) and 2.12e-4
    // within 0.15 m of the box (2.11e-4 without it).
    let (min, max) = ([0.8, 0.0], [1.2, 0.3]);
    let text = tank_text(2, 0.05, &[2.0, 1.2], 1.0, &box_body(&min, &max), &format!("{SEMI_IMPLICIT}\nend = 2.0"));
    let [(speed, near), (plain, plain_near)] =
        speeds_with_and_without_the_body::<2>(&text, 1.0, |x| distance_to_box(x, &min, &max));
    assert!(speed < 1.1 * plain && speed < 0.01, "largest speed {speed} √(gH), {plain} without the box");
    assert!(near < 1.5 * plain_near && near < 3e-3, "near the box {near} √(gH), {plain_near} without it");
}

#[test]
fn a_box_ppe_left_without_a_surface_is_an_error_not_a_diverging_solve() {
    // With the compression veto the tank's sunken top layer is vetoed all at once (measured:
    // at step 711, t = 1.04 s; see [`SEMI_IMPLICIT`]): no Dirichlet row is left, and BiCGStab
    // on the singular, non-symmetric system broke down after 3,051 iterations. (Should the top
    // layer stop sinking, this run completes and the test needs another surface-free case.)
    let (min, max) = ([0.8, 0.0], [1.2, 0.3]);
    let treatment = SEMI_IMPLICIT.replace("compressed_above = inf", "compressed_above = 1.0");
    let text = tank_text(2, 0.05, &[2.0, 1.2], 1.0, &box_body(&min, &max), &format!("{treatment}\nend = 2.0"));
    let mut simulation = Simulation::<2>::new(&Scene::from_toml(&text).unwrap()).unwrap();
    while !simulation.finished() {
        if let Err(error) = simulation.advance() {
            eprintln!("{error}");
            assert!(
                matches!(
                    error,
                    SimulationError::PressureSolve { source: PressureSolveError::FixedGhostsWithoutSurface, .. }
                ),
                "{error}"
            );
            return;
        }
    }
    panic!("the run completed: no step was left without a surface particle");
}

#[test]
fn bad_boxes_are_rejected_by_key() {
    let text = |box_min: &[f64], box_max: &[f64]| {
        tank_text(2, 0.05, &[2.0, 1.2], 1.0, &box_body(box_min, box_max), &format!("{EXPLICIT}\nend = 1.0"))
    };
    let cases: [(&[f64], &[f64], &str); 5] = [
        // min ≥ max
        (&[0.8, 0.0], &[0.7, 0.3], "bodies[0].max[0]"),
        // out of the domain
        (&[0.8, 0.0], &[1.2, 1.3], "bodies[0].max[1]"),
        // on the open roof
        (&[0.8, 0.0], &[1.2, 1.2], "bodies[0].max[1]"),
        // a face within 2 layers of a wall it does not stand on
        (&[0.05, 0.0], &[0.5, 0.3], "bodies[0].min[0]"),
        // thinner than 2 layers between two open faces
        (&[0.8, 0.0], &[0.9, 0.3], "bodies[0].max[0]"),
    ];
    for (min, max, key) in cases {
        let e = Scene::from_toml(&text(min, max)).unwrap_err().to_string();
        assert!(e.contains(&format!("`{key}`")), "expected {key} in: {e}");
    }
    // The semi-implicit scheme takes a box with BiCGStab only.
    let semi_implicit =
        |solver: &str| text(&[0.8, 0.0], &[1.2, 0.3]) + &format!("\n[scheme]\nkind = \"semi_implicit_isph\"\n{solver}");
    for solver in ["", "solver = { kind = \"direct\" }\n"] {
        let e = Scene::from_toml(&semi_implicit(solver)).unwrap_err().to_string();
        assert!(e.contains("`scheme.solver`") && e.contains("bicgstab"), "{e}");
    }
    Scene::from_toml(&semi_implicit("solver = { kind = \"bicgstab\" }\n")).unwrap();
}
