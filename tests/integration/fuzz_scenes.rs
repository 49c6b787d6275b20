//! Fuzzing the inputs (proptest): random valid scenes of a few hundred particles run 20 steps
//! and either stay finite or stop with a guard error, never a panic; random byte-mangled
//! scene files give a parse or validation error, never a panic. Each test prints how many
//! cases ran and how they ended (`cargo test --test integration fuzz_scenes -- --nocapture`).

use exisph::config::Scene;
use exisph::particles::Kind;
use exisph::simulation::Simulation;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRunner};
use std::collections::BTreeMap;

/// A random scene as TOML: a box of `cells` particles per axis and spacing `dx`, some faces
/// walls (free- or no-slip, a lid moving), others periodic or open, gravity, viscosity,
/// stabilisation, a scheme and a kernel each drawn at random, a column filling part or all
/// of the box.
#[derive(Debug, Clone)]
struct RandomScene {
    dimension: usize,
    cells: Vec<usize>,
    dx: f64,
    h_over_dx: f64,
    kernel: &'static str,
    /// Per axis: walls on both faces (and their condition), periodic, or open (top only).
    faces: Vec<u8>,
    lid_speed: Option<f64>,
    fill: Vec<f64>,
    gravity: bool,
    viscosity: Option<f64>,
    xsph: Option<f64>,
    shifting: Option<f64>,
    background_pressure: Option<f64>,
    scheme: u8,
    detector: u8,
    cfl: f64,
    initial_speed: Option<f64>,
}

fn random_scene() -> impl Strategy<Value = RandomScene> {
    (
        (2usize..=3),
        prop::collection::vec(4usize..12, 3),
        (0.01f64..0.2, 1.0f64..1.6),
        prop::sample::select(vec!["cubic_spline", "wendland_c2", "quintic_spline", "truncated_gaussian"]),
        prop::collection::vec(0u8..4, 3),
        prop::option::of(0.1f64..2.0),
        prop::collection::vec(0.4f64..1.0, 3),
        (any::<bool>(), prop::option::of(1e-4f64..1e-1)),
        (prop::option::of(0.05f64..1.0), prop::option::of(0.5f64..6.0), prop::option::of(0.01f64..10.0)),
        (0u8..5, 0u8..4, 0.02f64..1.0, prop::option::of(0.01f64..3.0)),
    )
        .prop_map(
            |(
                dimension,
                cells,
                (dx, h_over_dx),
                kernel,
                faces,
                lid_speed,
                fill,
                (gravity, viscosity),
                (xsph, shifting, background_pressure),
                (scheme, detector, cfl, initial_speed),
            )| {
                // A periodic axis needs three search radii (support up to 3 h, plus the 15 % skin).
                let support_cells = (3.0 * (1.0 + exisph::world::SKIN_FRACTION) * 3.0 * h_over_dx).ceil() as usize + 1;
                let cells = cells[..dimension]
                    .iter()
                    .zip(&faces)
                    .map(|(&n, &face)| {
                        let n = if dimension == 3 { n.min(7) } else { n * 2 };
                        if face == 2 {
                            n.max(support_cells)
                        } else {
                            n
                        }
                    })
                    .collect();
                RandomScene {
                    dimension,
                    cells,
                    dx,
                    h_over_dx,
                    kernel,
                    faces: faces[..dimension].to_vec(),
                    lid_speed,
                    fill: fill[..dimension].to_vec(),
                    gravity,
                    viscosity,
                    xsph,
                    shifting,
                    background_pressure,
                    scheme,
                    detector,
                    cfl,
                    initial_speed,
                }
            },
        )
}

impl RandomScene {
    fn vector(values: impl IntoIterator<Item = f64>) -> String {
        let items: Vec<String> = values.into_iter().map(|v| format!("{v:?}")).collect();
        format!("[{}]", items.join(", "))
    }

    /// The scene's TOML text; the free-surface section is added when the scene has one and
    /// the scheme is an ISPH scheme.
    fn toml(&self) -> String {
        let d = self.dimension;
        let max: Vec<f64> = self.cells.iter().map(|&n| n as f64 * self.dx).collect();
        let vertical = d - 1;
        let mut text = format!(
            "dimension = {d}\nkernel = \"{}\"\n[domain]\nmin = {}\nmax = {}\n",
            self.kernel,
            Self::vector(vec![0.0; d]),
            Self::vector(max.clone())
        );
        let periodic: Vec<bool> = self.faces.iter().map(|&f| f == 2).collect();
        if periodic.iter().any(|&p| p) {
            text +=
                &format!("periodic = [{}]\n", periodic.iter().map(|p| p.to_string()).collect::<Vec<_>>().join(", "));
        }
        text += &format!("[resolution]\ndx = {:?}\nh_over_dx = {:?}\n", self.dx, self.h_over_dx);
        // A column from the origin; along periodic axes it must fill the period.
        let column: Vec<f64> = (0..d)
            .map(|a| {
                if periodic[a] {
                    max[a]
                } else {
                    let cells = (self.fill[a] * self.cells[a] as f64).ceil().max(2.0);
                    cells.min(self.cells[a] as f64) * self.dx
                }
            })
            .collect();
        text += &format!(
            "[fluid]\ndensity = 1000.0\nblocks = [{{ shape = \"box\", min = {}, max = {} }}]\n",
            Self::vector(vec![0.0; d]),
            Self::vector(column)
        );
        if let Some(speed) = self.initial_speed {
            let mut velocity = vec![0.0; d];
            velocity[0] = speed;
            text += &format!("initial_velocity = {{ kind = \"uniform\", velocity = {} }}\n", Self::vector(velocity));
        }
        text += "[physics]\n";
        if self.gravity {
            let mut g = vec![0.0; d];
            g[vertical] = -9.81;
            text += &format!("body_force = {}\n", Self::vector(g));
        }
        if let Some(nu) = self.viscosity {
            text += &format!("viscosity = {nu:?}\n");
        }
        text += "[walls]\n";
        let axis_name = ["x", "y", "z"];
        for (a, &face) in self.faces.iter().enumerate() {
            let condition = if face == 1 { "no_slip" } else { "free_slip" };
            match face {
                0 | 1 => {
                    text += &format!("{}_min = {{ condition = \"{condition}\" }}\n", axis_name[a]);
                    let lid = match (a == vertical, self.lid_speed) {
                        (true, Some(speed)) => {
                            let mut velocity = vec![0.0; d];
                            velocity[0] = speed;
                            format!(", velocity = {}", Self::vector(velocity))
                        }
                        _ => String::new(),
                    };
                    text += &format!("{}_max = {{ condition = \"{condition}\"{lid} }}\n", axis_name[a]);
                }
                3 => text += &format!("{}_min = {{ condition = \"{condition}\" }}\n", axis_name[a]),
                _ => {}
            }
        }
        text += "[stabilisation]\n";
        let wcsph = self.scheme == 4;
        if let (Some(eps), false) = (self.xsph, wcsph) {
            text += &format!("xsph_eps = {eps:?}\n");
        }
        if let Some(a) = self.shifting {
            text += &format!("shifting = {a:?}\n");
        }
        if let Some(p) = self.background_pressure {
            text += &format!("background_pressure = {p:?}\n");
        }
        text += &match self.scheme {
            0 => "[scheme]\nkind = \"explicit_isph\"\n".to_string(),
            1 => "[scheme]\nkind = \"explicit_isph\"\njacobi_sweeps = 3\n".to_string(),
            2 => "[scheme]\nkind = \"semi_implicit_isph\"\nsolver = { kind = \"direct\" }\n".to_string(),
            3 => "[scheme]\nkind = \"semi_implicit_isph\"\nvariant = \"density_invariant\"\n".to_string(),
            _ => {
                "[scheme]\nkind = \"wcsph\"\nsound_speed = 40.0\ndensity_diffusion = 0.1\nartificial_viscosity = 0.02\n"
                    .to_string()
            }
        };
        text += &format!("[time]\nend = 10.0\ncfl = {:?}\nvelocity_floor = 1.0\n", self.cfl);
        text
    }

    /// The TOML with a free-surface section when the scene needs one (ISPH schemes; a WCSPH
    /// scene with a free surface has no shifting instead).
    fn complete_toml(&self) -> String {
        let text = self.toml();
        let Ok(scene) = toml::from_str::<Scene>(&text) else {
            return text;
        };
        if !scene.has_free_surface() {
            return text;
        }
        if self.scheme == 4 {
            // WCSPH detects no surface to keep a shift tangential: the scene check refuses
            // shifting there, so a valid scene has none.
            return RandomScene { shifting: None, ..self.clone() }.toml();
        }
        let detector = match (self.detector, self.scheme) {
            (0, _) => "marrone",
            (1, _) => "density",
            (2, _) => "position_divergence",
            (_, 0 | 1) => "intrinsic",
            _ => "marrone",
        };
        format!("{text}[free_surface]\ndetector = {{ kind = \"{detector}\" }}\n")
    }
}

/// Runs up to 20 steps of `scene`; how it ended.
fn twenty_steps<const D: usize>(scene: &Scene) -> Result<String, String> {
    let mut simulation = match Simulation::<D>::new(scene) {
        Ok(simulation) => simulation,
        Err(error) => return Ok(format!("refused at setup: {}", guard_name(&error))),
    };
    for _ in 0..20 {
        if let Err(error) = simulation.advance() {
            return Ok(format!("stopped by a guard: {}", guard_name(&error)));
        }
    }
    let p = &simulation.world.particles;
    for i in p.range(Kind::Fluid) {
        let finite =
            p.position[i].iter().chain(p.velocity[i].iter()).all(|v| v.is_finite()) && p.pressure[i].is_finite();
        if !finite {
            return Err(format!("particle {i} is not finite after 20 steps and no guard stopped the run"));
        }
    }
    Ok("ran 20 steps".to_string())
}

/// The kind of error that stopped a run (its variant's name).
fn guard_name(error: &exisph::world::SimulationError) -> String {
    format!("{error:?}").split([' ', '(', '{']).next().unwrap_or("?").to_string()
}

#[test]
fn random_valid_scenes_stay_finite_or_stop_with_a_guard_error() {
    let mut runner = TestRunner::new(Config { cases: 120, failure_persistence: None, ..Config::default() });
    let outcomes = std::cell::RefCell::new(BTreeMap::<String, usize>::new());
    runner
        .run(&random_scene(), |random| {
            let text = random.complete_toml();
            let outcome = match Scene::from_toml(&text) {
                Err(error) => {
                    // The generator only writes valid scenes: a refusal must name a key.
                    prop_assert!(error.to_string().contains('`') || error.to_string().contains("malformed"), "{error}");
                    let message = error.to_string();
                    let key = message.split('`').nth(1).unwrap_or("?").to_string();
                    format!("refused by validation: {key}")
                }
                Ok(scene) => {
                    let outcome =
                        if scene.dimension == 2 { twenty_steps::<2>(&scene) } else { twenty_steps::<3>(&scene) };
                    prop_assert!(outcome.is_ok(), "{}\n{text}", outcome.unwrap_err());
                    outcome.unwrap()
                }
            };
            *outcomes.borrow_mut().entry(outcome).or_default() += 1;
            Ok(())
        })
        .unwrap();
    let outcomes = outcomes.into_inner();
    eprintln!("random scenes: {outcomes:?}");
    let ran = outcomes.get("ran 20 steps").copied().unwrap_or(0);
    let refused: usize = outcomes.iter().filter(|(k, _)| k.starts_with("refused")).map(|(_, n)| n).sum();
    assert!(ran >= 60, "only {ran} of 120 random scenes ran: the generator is not making valid scenes ({outcomes:?})");
    assert!(refused <= 12, "{refused} of 120 random scenes were refused: the generator is not making valid scenes");
}

/// A byte-level mutation of a scene file.
#[derive(Debug, Clone)]
enum Mutation {
    Replace { at: usize, byte: u8 },
    Insert { at: usize, byte: u8 },
    Delete { at: usize },
    Truncate { at: usize },
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let byte = prop::sample::select(b"=[]{}\",.0123456789-+eE#\n abcxyz_\x00\xff".to_vec());
    prop_oneof![
        (any::<usize>(), byte.clone()).prop_map(|(at, byte)| Mutation::Replace { at, byte }),
        (any::<usize>(), byte).prop_map(|(at, byte)| Mutation::Insert { at, byte }),
        any::<usize>().prop_map(|at| Mutation::Delete { at }),
        any::<usize>().prop_map(|at| Mutation::Truncate { at }),
    ]
}

fn mangle(text: &str, mutations: &[Mutation]) -> Vec<u8> {
    let mut bytes = text.as_bytes().to_vec();
    for m in mutations {
        let len = bytes.len().max(1);
        match *m {
            Mutation::Replace { at, byte } if !bytes.is_empty() => bytes[at % len] = byte,
            Mutation::Insert { at, byte } => bytes.insert(at % (bytes.len() + 1), byte),
            Mutation::Delete { at } if !bytes.is_empty() => {
                bytes.remove(at % len);
            }
            Mutation::Truncate { at } => bytes.truncate(at % (bytes.len() + 1)),
            _ => {}
        }
    }
    bytes
}

#[test]
fn byte_mangled_scene_files_give_an_error_never_a_panic() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/scenes/dam_break_2d.toml");
    let original = std::fs::read_to_string(path).unwrap();
    let mut runner = TestRunner::new(Config { cases: 2000, failure_persistence: None, ..Config::default() });
    let outcomes = std::cell::RefCell::new(BTreeMap::<&str, usize>::new());
    runner
        .run(&prop::collection::vec(mutation(), 1..6), |mutations| {
            let bytes = mangle(&original, &mutations);
            let outcome = match std::str::from_utf8(&bytes) {
                Err(_) => "not UTF-8",
                Ok(text) => match Scene::from_toml(text) {
                    Ok(_) => "still a valid scene",
                    Err(error) => {
                        let message = error.to_string();
                        prop_assert!(!message.is_empty());
                        if message.starts_with("malformed scene") {
                            "parse error"
                        } else {
                            "validation error"
                        }
                    }
                },
            };
            *outcomes.borrow_mut().entry(outcome).or_default() += 1;
            Ok(())
        })
        .unwrap();
    let outcomes = outcomes.into_inner();
    eprintln!("mangled scene files: {outcomes:?}");
    assert!(outcomes.values().sum::<usize>() == 2000);
    assert!(outcomes.get("parse error").copied().unwrap_or(0) > 500, "{outcomes:?}");
}
