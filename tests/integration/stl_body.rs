//! Triangle meshes from STL files: a cube and a sphere read from binary and ASCII files and the
//! lattice inside them, every bad mesh named by its key, an STL box on a tank floor against the
//! `box` body (code to code), and the pier example.

use super::box_body::{list, tank_text, EXPLICIT};
use exisph::config::Scene;
use exisph::geometry::{stl, Solid};
use exisph::particles::Kind;
use exisph::simulation::Simulation;
use nalgebra::Vector3;
use std::path::PathBuf;
use std::sync::Arc;

type Triangle = [[f64; 3]; 3];

/// The 12 triangles of the box `lo`–`hi`, outward.
fn box_triangles(lo: [f64; 3], hi: [f64; 3]) -> Vec<Triangle> {
    let corner = |i: usize| std::array::from_fn(|a| if i >> a & 1 == 1 { hi[a] } else { lo[a] });
    let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
    quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).map(|t| t.map(corner)).collect()
}

/// A path in the temporary directory unique to this test process and `name`.
fn temporary(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("exisph-stl-{}-{name}", std::process::id()))
}

/// Writes `triangles` as a binary STL file.
fn write_binary(name: &str, triangles: &[Triangle]) -> PathBuf {
    let vertex = |p: [f64; 3]| stl_io::Vertex::new(p.map(|c| c as f32));
    let mesh: Vec<stl_io::Triangle> = triangles
        .iter()
        .map(|t| stl_io::Triangle { normal: stl_io::Normal::new([0.0; 3]), vertices: t.map(vertex) })
        .collect();
    let path = temporary(name);
    let mut file = std::fs::File::create(&path).unwrap();
    stl_io::write_stl(&mut file, mesh.iter()).unwrap();
    path
}

/// Writes `triangles` as an ASCII STL file.
fn write_ascii(name: &str, triangles: &[Triangle]) -> PathBuf {
    let mut text = String::from("solid test\n");
    for t in triangles {
        text += "  facet normal 0 0 0\n    outer loop\n";
        for p in t {
            text += &format!("      vertex {} {} {}\n", p[0], p[1], p[2]);
        }
        text += "    endloop\n  endfacet\n";
    }
    text += "endsolid test\n";
    let path = temporary(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_cube_and_a_sphere_read_from_binary_and_ascii_stl_hold_the_lattice_inside_them() {
    let cube = box_triangles([0.1, 0.2, 0.3], [0.7, 0.6, 0.9]);
    let icosphere = exisph::geometry::surface::Surface::icosphere(&Vector3::repeat(0.5), 0.4, 3);
    let sphere: Vec<Triangle> = icosphere.facets().iter().map(|f| f.map(|v| [v[0], v[1], v[2]])).collect();
    let lattice = exisph::lattice::regular(&Vector3::repeat(0.0), &Vector3::repeat(1.0), 1.0 / 40.0);
    for (name, path) in [("binary", write_binary("cube.stl", &cube)), ("ascii", write_ascii("cube-ascii.stl", &cube))] {
        let solid = Solid::Surface(Arc::new(stl::read::<3>(&path, 1.0, &[]).unwrap()));
        for x in &lattice {
            let exact = (0.1..0.7).contains(&x[0]) && (0.2..0.6).contains(&x[1]) && (0.3..0.9).contains(&x[2]);
            assert_eq!(solid.contains(x), exact, "{name} cube at {x:?}");
        }
        assert!((solid.volume() - 0.6 * 0.4 * 0.6).abs() < 1e-7, "{name}: {}", solid.volume());
    }
    // The icosphere of 1,280 triangles lies between the sphere of its vertices and that of its
    // faces' nearest points; the lattice inside it is the exact set outside that band.
    for (name, path) in
        [("binary", write_binary("sphere.stl", &sphere)), ("ascii", write_ascii("sphere-ascii.stl", &sphere))]
    {
        let surface = stl::read::<3>(&path, 1.0, &[]).unwrap();
        assert_eq!(surface.facets().len(), 1280);
        let solid = Solid::Surface(Arc::new(surface));
        let band = 0.4 * (1.0 - (std::f64::consts::PI / 5.0 / 8.0).cos()) * 2.0;
        let mut checked = 0;
        for x in &lattice {
            let r = (x - Vector3::repeat(0.5)).norm();
            if (r - 0.4).abs() > band {
                assert_eq!(solid.contains(x), r < 0.4, "{name} sphere at {x:?}, r = {r}");
                checked += 1;
            }
        }
        assert!(checked > 60_000, "{checked} of {} points outside the band", lattice.len());
        let exact = 4.0 / 3.0 * std::f64::consts::PI * 0.4f64.powi(3);
        assert!((solid.volume() / exact - 1.0).abs() < 0.01, "{name} sphere volume {} against {exact}", solid.volume());
    }
}

/// A 3D tank 1.4 × 1.0 × 0.7 m, water 0.5 m deep, with `body` (a body table) on its floor.
fn tank(body: &str, end: f64) -> String {
    tank_text(3, 0.05, &[1.4, 1.0, 0.7], 0.5, body, &format!("{EXPLICIT}\nend = {end}"))
        .replace("[walls]", "[walls]\nghosts = \"fixed\"")
}

fn stl_body(path: &std::path::Path, extra: &str) -> String {
    format!(r#"{{ shape = "stl", file = "{}", condition = "free_slip"{extra} }}"#, path.display())
}

#[test]
fn every_bad_mesh_is_named_by_its_key() {
    let cube = box_triangles([0.5, 0.3, 0.0], [0.9, 0.7, 0.2]);
    let error = |body: String| Scene::from_toml(&tank(&body, 1.0)).unwrap_err().to_string();
    let open = write_binary("open.stl", &cube[1..]);
    let e = error(stl_body(&open, ""));
    assert!(e.contains("`bodies[0].file`") && e.contains("not watertight"), "{e}");
    let mut flipped = cube.clone();
    flipped[4] = [flipped[4][0], flipped[4][2], flipped[4][1]];
    let e = error(stl_body(&write_binary("flipped.stl", &flipped), ""));
    assert!(e.contains("`bodies[0].file`") && e.contains("consistently oriented"), "{e}");
    let mut crossing = cube.clone();
    crossing.extend(box_triangles([0.6, 0.4, 0.05], [1.0, 0.8, 0.25]));
    let e = error(stl_body(&write_binary("crossing.stl", &crossing), ""));
    assert!(e.contains("`bodies[0].file`") && e.contains("intersects itself"), "{e}");
    let e = error(stl_body(&temporary("missing.stl"), ""));
    assert!(e.contains("`bodies[0].file`") && e.contains("cannot read"), "{e}");
    let good = write_binary("good.stl", &cube);
    let e = error(stl_body(&good, ", offset = [1.0, 0.0, 0.0]"));
    assert!(e.contains("`bodies[0].file`") && e.contains("leaves the domain"), "{e}");
    let e = error(stl_body(&good, ", scale = -1.0"));
    assert!(e.contains("`bodies[0].scale`"), "{e}");
    // On the floor with mirror wall ghosts; in a 2D scene; as a fluid block in 2D.
    let e = Scene::from_toml(&tank(&stl_body(&good, ""), 1.0).replace("ghosts = \"fixed\"", "")).unwrap_err();
    assert!(e.to_string().contains("`walls.ghosts`"), "{e}");
    let two_d = tank_text(2, 0.05, &[2.0, 1.2], 1.0, &stl_body(&good, ""), &format!("{EXPLICIT}\nend = 1.0"));
    let e = Scene::from_toml(&two_d).unwrap_err().to_string();
    assert!(e.contains("`bodies[0].shape`") && e.contains("3D"), "{e}");
    let block =
        tank_text(2, 0.05, &[2.0, 1.2], 1.0, "", &format!("{EXPLICIT}\nend = 1.0")).replace("bodies = []", "").replace(
            r#"blocks = [{ shape = "box", min = [0, 0], max = [2, 1] }]"#,
            &format!(r#"blocks = [{{ shape = "stl", file = "{}" }}]"#, good.display()),
        );
    let e = Scene::from_toml(&block).unwrap_err().to_string();
    assert!(e.contains("`fluid.blocks[0]`") && e.contains("3D"), "{e}");
}

#[test]
fn an_stl_box_on_the_floor_has_the_box_bodys_ghosts_and_load() {
    let (min, max) = ([0.5, 0.3, 0.0], [0.9, 0.7, 0.2]);
    let path = write_binary("floor-box.stl", &box_triangles(min, max));
    let box_table =
        format!(r#"{{ shape = "box", min = {}, max = {}, condition = "free_slip" }}"#, list(&min), list(&max));
    // The hydrostatic load: the water above the box's top, 0.3 m deep over 0.4 × 0.4 m.
    // Measured: −467.81 N from both, −0.65 % off it. The STL box's fixed ghosts are the box
    // body's (the fluid's lattice inside it, the same images), so a run with one is a run with
    // the other: to 0.5 s at rest (an earlier form of this test), 1.73e-2 √(gH) anywhere with
    // either and without the box, and 1.72e-3 near it (1.71e-3 there without it).
    let weight = 1000.0 * 9.81 * 0.3 * 0.16;
    let mut runs = Vec::new();
    for body in [stl_body(&path, ""), box_table] {
        let mut simulation = Simulation::<3>::new(&Scene::from_toml(&tank(&body, 0.5)).unwrap()).unwrap();
        let force = simulation.world.body_loads(None)[0].total();
        eprintln!("{body}: load {force:?} N, {:+.2} % off the water above", 100.0 * (-force[2] / weight - 1.0));
        let world = &simulation.world;
        let ghosts = world.ghosts.as_ref().unwrap();
        let p = &world.particles;
        let first = p.range(Kind::Ghost).start;
        let mut body_ghosts: Vec<[f64; 3]> = (first..p.len())
            .filter(|&g| ghosts.body_of(g - first).is_some())
            .map(|g| [p.position[g][0], p.position[g][1], p.position[g][2]])
            .collect();
        body_ghosts.sort_by(|a, b| a.partial_cmp(b).unwrap());
        runs.push((force, body_ghosts));
    }
    let ((stl_load, stl_ghosts), (box_load, box_ghosts)) = (&runs[0], &runs[1]);
    assert_eq!(stl_ghosts.len(), box_ghosts.len(), "as many ghosts stand for the STL box as for the box");
    let furthest = stl_ghosts
        .iter()
        .zip(box_ghosts)
        .map(|(a, b)| (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    assert!(furthest < 1e-9, "the STL box's ghosts are {furthest} m from the box's");
    assert!((stl_load[2] + weight).abs() < 0.03 * weight, "STL box: {stl_load:?} against {weight}");
    assert!((stl_load[2] - box_load[2]).abs() < 1e-9 * weight, "STL {stl_load:?}, box {box_load:?}");
    assert!(stl_load[0].abs() < 0.01 * weight && stl_load[1].abs() < 0.01 * weight, "{stl_load:?}");
}

#[test]
fn a_dam_break_parts_around_the_stl_pier() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/scenes/examples/dam_break_pier.toml");
    let mut scene = Scene::from_file(&path).unwrap();
    scene.resolution.dx = 0.04;
    scene.time.end = 0.5;
    let mut sim = Simulation::<3>::new(&scene).unwrap();
    let mut push: (f64, f64) = (0.0, 0.0);
    while !sim.finished() {
        sim.advance().unwrap();
        let n = sim.world.fluid_count();
        let inside = sim.world.ghosts.as_ref().unwrap().penetration(&sim.world.particles.position[..n]);
        assert!(inside.is_none(), "a particle inside at step {}: {inside:?}", sim.step);
        let fx = sim.world.body_loads(None)[0].total()[0];
        if fx > push.1 {
            push = (sim.time, fx);
        }
    }
    // Fluid on both sides of the pier, downstream of it. Measured at Δx = 0.04: 10.3 N
    // downstream at t = 0.369 s, 63 and 64 particles past the pier on either side, and 6,909
    // wall put-backs in 381 steps (the surge's toe on the floor, issue 27).
    let p = &sim.world.particles;
    let beside =
        |side: f64| p.range(Kind::Fluid).filter(|&i| p.position[i][0] > 1.1 && p.position[i][1] * side > 0.05).count();
    println!(
        "the pier's largest downstream load {:.1} N at t = {:.3} s; {} and {} particles downstream on either side; \
         {} wall put-backs in {} steps",
        push.1,
        push.0,
        beside(1.0),
        beside(-1.0),
        sim.world.wall_put_backs,
        sim.step
    );
    assert!(push.1 > 1.0, "the surge did not push the pier downstream: {push:?}");
    assert!(beside(1.0) > 10 && beside(-1.0) > 10);
}
