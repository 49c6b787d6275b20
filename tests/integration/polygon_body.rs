//! A polygon used as a wall (`bodies = [{ shape = "polygon", … }]`): a sloped beach on the
//! tank floor against its right wall. Where its fixed ghosts are and the states they take,
//! the hydrostatic load, a tank at rest with the beach in it staying at rest, and bad polygons
//! rejected by key.

use super::box_body::{largest_speed, list, speeds_with_and_without_the_body, tank_text, EXPLICIT};
use exisph::boundary::bodies::reflect;
use exisph::config::Scene;
use exisph::particles::Kind;
use exisph::simulation::Simulation;
use nalgebra::Vector2;

const G: f64 = 9.81;
const RHO: f64 = 1000.0;

/// The beach: from the toe (1.0, 0) on the floor up to (2.0, 0.5) on the right wall of the
/// 2 m × 1.2 m tank.
const BEACH: [[f64; 2]; 3] = [[1.0, 0.0], [2.0, 0.0], [2.0, 0.5]];

fn beach_body() -> String {
    let vertices: Vec<String> = BEACH.iter().map(|v| list(v)).collect();
    format!(r#"{{ shape = "polygon", vertices = [{}], condition = "free_slip" }}"#, vertices.join(", "))
}

/// The tank 1 m deep with the beach, fixed wall ghosts, explicit ISPH, to `end`.
fn beach_tank(dx: f64, end: f64) -> String {
    with_fixed_walls(tank_text(2, dx, &[2.0, 1.2], 1.0, &beach_body(), &format!("{EXPLICIT}\nend = {end}")))
}

/// `text` with fixed wall ghosts, which a polygon on a wall needs.
fn with_fixed_walls(text: String) -> String {
    text.replace("[walls]", "[walls]\nghosts = \"fixed\"")
}

/// The slope's outward unit normal (up the beach and out of it, into the water).
fn slope_normal() -> Vector2<f64> {
    Vector2::new(-0.5, 1.0) / 1.25f64.sqrt()
}

/// The distance from `x` to the slope [m].
fn distance_to_slope(x: &[f64]) -> f64 {
    let (a, b) = (Vector2::new(1.0, 0.0), Vector2::new(2.0, 0.5));
    let x = Vector2::new(x[0], x[1]);
    let t = ((x - a).dot(&(b - a)) / (b - a).norm_squared()).clamp(0.0, 1.0);
    (x - a - (b - a) * t).norm()
}

#[test]
fn the_beach_ghosts_continue_the_fluid_lattice_and_mirror_across_the_slope() {
    let dx = 0.05;
    let mut simulation = Simulation::<2>::new(&Scene::from_toml(&beach_tank(dx, 1.0)).unwrap()).unwrap();
    let u = Vector2::new(0.3, -0.2);
    let n_fluid = simulation.world.fluid_count();
    simulation.world.particles.velocity[..n_fluid].iter_mut().for_each(|v| *v = u);
    simulation.world.update_ghosts();
    let world = &simulation.world;
    let ghosts = world.ghosts.as_ref().unwrap();
    let p = &world.particles;
    let (first, n_mirror) = (p.range(Kind::Ghost).start, ghosts.sources().len());
    let layer = world.kernel.support() * (1.0 + exisph::world::SKIN_FRACTION);
    let n = slope_normal();
    let on_lattice = |x: f64| ((x / dx - 0.5).round() - (x / dx - 0.5)).abs() < 1e-9;
    let mut across_the_face = 0;
    for g in first + n_mirror..p.len() {
        if ghosts.body_of(g - first).is_none() {
            continue; // a wall's fixed ghost
        }
        let x = p.position[g];
        // Inside the beach, within a layer of the slope, on the fluid's lattice.
        let depth = distance_to_slope(x.as_slice());
        assert!(x[1] > 0.0 && x[1] < 0.5 * (x[0] - 1.0) && depth < layer, "ghost at {x:?}, {depth} m in");
        assert!(on_lattice(x[0]) && on_lattice(x[1]), "ghost at {x:?} off the lattice");
        // The hydrostatic pressure continued into the beach, exact.
        let hydrostatic = RHO * G * (1.0 - x[1]);
        assert!((p.pressure[g] - hydrostatic).abs() < 1e-6 * hydrostatic, "p = {} at {x:?}", p.pressure[g]);
        // Where the closest point is inside the slope (not at the toe or the top), the ghost
        // velocity is the uniform flow reflected about the slope's normal.
        let along = (x - Vector2::new(1.0, 0.0)).dot(&Vector2::new(1.0, 0.5)) / 1.25;
        if along > 0.0 && along < 1.0 {
            assert!((p.velocity[g] - reflect(&u, &n)).norm() < 1e-12, "at {x:?}: {:?}", p.velocity[g]);
            across_the_face += 1;
        }
    }
    // Two rows' worth at least along the 1.1 m slope.
    assert!(across_the_face as f64 > 2.0 * 1.25f64.sqrt() / dx, "{across_the_face} ghosts under the slope");
    // Nothing of the fluid starts inside the beach.
    let inside = p.position[..n_fluid].iter().filter(|x| x[0] > 1.0 && x[1] < 0.5 * (x[0] - 1.0)).count();
    assert_eq!(inside, 0);
}

#[test]
fn the_load_on_the_beach_in_water_at_rest_converges_to_the_water_above_it_and_its_push() {
    // Over the slope: the water above it, ρ g × 0.75 m², down, and the horizontal push of
    // the water on the sloped face, ρ g ∫ (1 − y) dy over 0 ≤ y ≤ 0.5 = ρ g × 0.375 m², to +x.
    // Measured at Δx = 0.05, 0.025, 0.0125: −7.94, −3.45, −1.20 % vertical and −3.02, −0.97,
    // +0.04 % horizontal. The error is at the toe, where the fluid also presses on the floor's
    // fixed ghosts under the beach (they stand for the floor in the load), over about one Δx.
    let (down, push) = (RHO * G * 0.75, RHO * G * 0.375);
    let errors: Vec<(f64, f64)> = [0.05, 0.025, 0.0125]
        .iter()
        .map(|&dx| {
            let mut simulation = Simulation::<2>::new(&Scene::from_toml(&beach_tank(dx, 1.0)).unwrap()).unwrap();
            let force = simulation.world.body_loads(None)[0].total();
            let error = (-force[1] / down - 1.0, force[0] / push - 1.0);
            eprintln!(
                "Δx = {dx}: load on the beach {force:?} N/m, {:+.2} % vertical, {:+.2} % horizontal",
                100.0 * error.0,
                100.0 * error.1
            );
            error
        })
        .collect();
    for pair in errors.windows(2) {
        assert!(pair[1].0.abs() < 0.5 * pair[0].0.abs(), "the vertical load does not converge: {errors:?}");
    }
    let (vertical, horizontal) = errors[2];
    assert!(vertical.abs() < 0.02 && horizontal.abs() < 0.02, "{errors:?}");
}

#[test]
fn a_tank_at_rest_with_a_sloped_beach_stays_at_rest() {
    // To 2 s at Δx = 0.05, measured: 9.74e-3 √(gH) anywhere (9.36e-3 without the beach, the
    // surface's noise) and 1.08e-3 within 0.15 m of the slope (1.50e-3 there without it). With
    // the ghosts on a lattice of the beach's own bounding box instead of the fluid's (an earlier
    // draft, Δx = 0.02, 0.5 s), the RMS speed was 3× the flat tank's.
    let text = beach_tank(0.05, 2.0);
    let [(speed, near), (plain, plain_near)] = speeds_with_and_without_the_body::<2>(&text, 1.0, distance_to_slope);
    assert!(speed < 1.1 * plain && speed < 0.01, "largest speed {speed} √(gH), {plain} without the beach");
    assert!(near < 1.5 * plain_near && near < 3e-3, "near the slope {near} √(gH), {plain_near} without it");
}

#[test]
fn a_column_falling_on_the_beach_stays_out_of_it() {
    // A dam break onto the beach: the surge runs up the slope; no particle is left inside it.
    let text = tank_text(2, 0.05, &[2.0, 1.2], 0.6, &beach_body(), &format!("{EXPLICIT}\nend = 1.0"))
        .replace("max = [2.0, 0.6]", "max = [0.5, 0.6]");
    let text = with_fixed_walls(text);
    let scene = Scene::from_toml(&text).unwrap();
    let (speed, _) = largest_speed::<2>(&scene, 0.6, distance_to_slope);
    assert!(speed.is_finite() && speed < 3.0, "largest speed {speed} √(gH)");
}

#[test]
fn bad_polygons_are_rejected_by_key() {
    let with = |vertices: &str| {
        beach_tank(0.05, 1.0).replace(
            &beach_body(),
            &beach_body()
                .replace(&format!("[{}]", BEACH.iter().map(|v| list(v)).collect::<Vec<_>>().join(", ")), vertices),
        )
    };
    let cases = [
        ("[[1.0, 0.0], [2.0, 0.0]]", "bodies[0].vertices", "at least 3"),
        ("[[1.0, 0.0], [2.0, 0.5], [2.0, 0.0], [1.0, 0.5]]", "bodies[0].vertices", "cross themselves"),
        ("[[1.0, 0.0], [2.5, 0.0], [2.0, 0.5]]", "bodies[0].vertices[1][0]", "leaves the domain"),
        ("[[1.0, 0.0], [2.0, 0.0], [2.0, 1.2]]", "bodies[0].vertices[2][1]", "no wall"),
        ("[[1.0, 0.0], [1.5, 0.0], [2.0, 0.0]]", "bodies[0].vertices", "no area"),
    ];
    for (vertices, key, words) in cases {
        let e = Scene::from_toml(&with(vertices)).unwrap_err().to_string();
        assert!(e.contains(&format!("`{key}`")) && e.contains(words), "expected {key} ({words}) in: {e}");
    }
    let semi_implicit = beach_tank(0.05, 1.0) + "\n[scheme]\nkind = \"semi_implicit_isph\"\n";
    let e = Scene::from_toml(&semi_implicit).unwrap_err().to_string();
    assert!(e.contains("`scheme.solver`") && e.contains("bicgstab"), "{e}");
    // On a wall with mirror wall ghosts: refused (they leave the floor under the beach empty).
    let mirror = beach_tank(0.05, 1.0).replace("ghosts = \"fixed\"", "");
    let e = Scene::from_toml(&mirror).unwrap_err().to_string();
    assert!(e.contains("`walls.ghosts`") && e.contains("bodies[0]"), "{e}");
    let three_d = tank_text(3, 0.1, &[2.0, 1.0, 1.2], 1.0, &beach_body(), &format!("{EXPLICIT}\nend = 1.0"));
    let e = Scene::from_toml(&three_d).unwrap_err().to_string();
    assert!(e.contains("`bodies[0].shape`") && e.contains("2D"), "{e}");
}
