//! The stability suite at small size: every hard case of `studies/scenes/hard/cases.toml` runs
//! at its `small` size and must meet each of its criteria (bounded energy, no NaN, no particle
//! out of the domain or through a wall, mass kept, pressure within its band), or, for a scene
//! that must be refused, fail at setup with the stated error. `study hard-cases` runs the same
//! cases at full size.

use exisph::config::Scene;
use exisph::runner::Observer;
use exisph::simulation::Simulation;
use exisph::stability::{HardCase, HardCases, StabilityRecorder};
use std::path::{Path, PathBuf};

fn manifest_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("studies/scenes/hard")
}

fn case(name: &str) -> HardCase {
    let text = std::fs::read_to_string(manifest_dir().join("cases.toml")).unwrap();
    let cases: HardCases = toml::from_str(&text).unwrap();
    cases.case.into_iter().find(|c| c.name == name).unwrap_or_else(|| panic!("no hard case {name}"))
}

/// Runs `name` at its small size and asserts every criterion.
fn check(name: &str) {
    let case = case(name);
    let scene = Scene::from_file(&manifest_dir().join(&case.scene)).unwrap();
    let scene = case.sized(scene, case.small);
    if let Some(phrase) = &case.refused_with {
        let error = Simulation::<2>::new(&scene).expect_err("the scene must be refused").to_string();
        assert!(error.contains(phrase.as_str()), "{name}: {error}");
        return;
    }
    let mut simulation = Simulation::<2>::new(&scene).unwrap();
    let mut recorder = case.recorder();
    recorder.start(&simulation);
    let mut failure = None;
    while !simulation.finished() {
        match simulation.advance() {
            Ok(info) => recorder.step(&simulation, &info),
            Err(error) => {
                failure = Some(error.to_string());
                break;
            }
        }
    }
    recorder.finish(&simulation);
    for (extreme, site) in [("min", &recorder.min_pressure_at), ("max", &recorder.max_pressure_at)] {
        assert_eq!(site.position.len(), 2, "{name}: the {extreme} pressure's particle position");
        assert!((0.0..=simulation.time).contains(&site.time), "{name}: the {extreme} pressure at t = {}", site.time);
    }
    let verdicts: Vec<_> =
        case.criteria.iter().map(|c| c.judge(&recorder, failure.is_none(), simulation.world.wall_put_backs)).collect();
    let failed: Vec<String> = verdicts
        .iter()
        .filter(|v| !v.passed)
        .map(|v| format!("{}: measured {:e}, bound {}", v.criterion.name(), v.measured, v.bound))
        .collect();
    let stopped = failure.as_ref().map(|f| format!(", stopped: {f}")).unwrap_or_default();
    if let Some(reason) = &case.known_failure {
        assert!(
            !failed.is_empty(),
            "{name} now meets every criterion: remove its known_failure ({reason}) from cases.toml"
        );
        eprintln!("{name}: known failure ({reason}): {}{stopped}", failed.join("; "));
        return;
    }
    assert!(
        failed.is_empty(),
        "{name} after {} steps (t = {:.3} s){}: {}",
        simulation.step,
        simulation.time,
        stopped,
        failed.join("; ")
    );
}

macro_rules! hard_cases {
    ($($test:ident => $name:literal),* $(,)?) => {
        $(#[test]
        fn $test() {
            check($name);
        })*

        #[test]
        fn every_case_of_the_manifest_has_a_test() {
            let text = std::fs::read_to_string(manifest_dir().join("cases.toml")).unwrap();
            let cases: HardCases = toml::from_str(&text).unwrap();
            let tested = [$($name),*];
            for case in &cases.case {
                assert!(tested.contains(&case.name.as_str()), "hard case {} has no test", case.name);
            }
        }
    };
}

hard_cases! {
    tank_at_rest_for_a_hundred_thousand_steps => "tank-long",
    tank_at_rest_with_the_quintic_spline => "tank-long-quintic",
    dam_break_through_impact_to_eight_seconds => "dam-break-8s",
    cavity_re1000_with_background_pressure => "cavity-re1000-background",
    cavity_re1000_without_background_pressure => "cavity-re1000-no-background",
    cavity_re3200 => "cavity-re3200",
    taylor_green_with_xsph => "taylor-green-xsph",
    taylor_green_without_xsph => "taylor-green-no-xsph",
    taylor_green_with_shifting => "taylor-green-shifting",
    falling_drop => "falling-drop",
    thin_jet => "thin-jet",
    corner_impact => "corner-impact",
    dam_break_over_a_step => "dam-break-step",
    particle_started_on_a_wall => "particle-on-wall",
    particle_started_on_a_wall_with_the_quintic_spline => "particle-on-wall-quintic",
    coincident_particles_are_refused_at_setup => "coincident-particles",
}

/// A closed box with walls on every side, its fluid filling the box up to `fill` [m] of its
/// 1 m height (with a free surface if below), at rest without gravity.
fn box_filled_to(fill: f64) -> Scene {
    let surface = if fill < 1.0 { "[free_surface]\ndetector = { kind = \"marrone\" }" } else { "" };
    Scene::from_toml(&format!(
        r#"
name = "kernel-sum-check"
dimension = 2
kernel = "cubic_spline"
[domain]
min = [0.0, 0.0]
max = [1.0, 1.0]
[resolution]
dx = 0.05
h_over_dx = 1.3
[fluid]
density = 1.0
blocks = [{{ shape = "box", min = [0.0, 0.0], max = [1.0, {fill}] }}]
[walls]
x_min = {{ condition = "free_slip" }}
x_max = {{ condition = "free_slip" }}
y_min = {{ condition = "free_slip" }}
y_max = {{ condition = "free_slip" }}
[time]
end = 0.01
dt = 0.001
{surface}
"#
    ))
    .unwrap()
}

#[test]
fn the_kernel_sum_criterion_sees_a_void_and_passes_a_full_box() {
    let criterion = exisph::stability::Criterion::KernelSumAbove { min: 0.8 };
    let measure = |fill: f64| {
        let simulation = Simulation::<2>::new(&box_filled_to(fill)).unwrap();
        let mut recorder = StabilityRecorder::new(1).with_kernel_sum();
        recorder.start(&simulation);
        recorder
    };
    let full = measure(1.0);
    let verdict = criterion.judge(&full, true, 0);
    assert!(verdict.passed, "a box full of fluid on a lattice: {verdict:?}");
    assert!((full.min_kernel_sum.unwrap() - 1.0).abs() < 0.05, "{:?}", full.min_kernel_sum);
    // The top layer of a half-full box, Δx/2 below the empty half, misses the kernel's weight
    // beyond a line 0.38 h away: about a quarter for the cubic spline (0.763 on this lattice).
    let half = measure(0.5);
    let verdict = criterion.judge(&half, true, 0);
    assert!(!verdict.passed, "the particles beside the empty half: {verdict:?}");
    let (smallest, site) = (half.min_kernel_sum.unwrap(), &half.min_kernel_sum_at);
    assert!((0.7..0.8).contains(&smallest), "{smallest}");
    assert!(site.position[1] > 0.45, "the smallest sum is on the top layer, not at {:?}", site.position);
    // Without `with_kernel_sum` nothing is recorded, and the criterion cannot pass.
    let mut plain = StabilityRecorder::new(1);
    plain.start(&Simulation::<2>::new(&box_filled_to(1.0)).unwrap());
    assert!(!criterion.judge(&plain, true, 0).passed);
}
