//! The three free-surface detectors on small ground-truth sets (the cases of
//! `study free-surface`): precision and recall of the `FREE_SURFACE` flag against the known
//! surface, with the bounds measured on these very sets (so a change of behaviour shows).

// The study's case builder and scorer, shared so that the test judges what the study reports
// (the study uses parts of it this test does not).
#[allow(dead_code)]
#[path = "../../studies/src/free_surface/cases.rs"]
mod cases;

use cases::{Case, Score, Shape};
use exisph::particles::Flags;
use exisph::Vector;

/// Every detector's score on `case`, by detector name.
fn scores<const D: usize>(case: Case) -> Vec<(&'static str, Score)> {
    let set = cases::build::<D>(case).unwrap();
    let n = set.position.len();
    let mut flags = vec![Flags::empty(); n];
    let mut normal = vec![Vector::<D>::zeros(); n];
    cases::detectors::<D>(&set.kernel, set.dx)
        .into_iter()
        .map(|mut detector| {
            cases::detect(&set, detector.as_mut(), &mut flags, &mut normal);
            (detector.name(), cases::score(&set, &flags, &normal))
        })
        .collect()
}

/// One expectation: the case (`1/Δx = 40` in 2D, 12 in 3D), the detector, and the least
/// precision, least recall and largest mean normal error [degrees] accepted. The bounds are the
/// values measured on these seeded sets, rounded down (precision, recall) or up (angle) at the
/// second decimal; 1.0 means every particle.
struct Expect {
    dim: usize,
    shape: Shape,
    perturbed: bool,
    detector: &'static str,
    precision: f64,
    recall: f64,
    angle_mean: f64,
}

const fn expect(
    dim: usize,
    shape: Shape,
    perturbed: bool,
    detector: &'static str,
    precision: f64,
    recall: f64,
    angle_mean: f64,
) -> Expect {
    Expect { dim, shape, perturbed, detector, precision, recall, angle_mean }
}

const DENSITY: &str = "density";
const DIVERGENCE: &str = "position_divergence";
const MARRONE: &str = "marrone";

/// Measured (precision, recall, mean angle): see each line.
const EXPECTED: [Expect; 18] = [
    // Regular square: everything exact except the density test's 4 corner particles of the
    // second layer (0.975, 1, 0.3°); Marrone's normal 0.2°.
    expect(2, Shape::Box, false, DENSITY, 0.97, 1.0, 0.5),
    expect(2, Shape::Box, false, DIVERGENCE, 1.0, 1.0, 0.5),
    expect(2, Shape::Box, false, MARRONE, 1.0, 1.0, 0.5),
    // Perturbed square: ρ* < 0.99 ρ_full floods the interior (0.235, 1, 5.9°); the divergence
    // misses one particle (1, 0.994, 5.9°); Marrone is exact (1, 1, 4.0°).
    expect(2, Shape::Box, true, DENSITY, 0.23, 1.0, 6.0),
    expect(2, Shape::Box, true, DIVERGENCE, 1.0, 0.99, 6.0),
    expect(2, Shape::Box, true, MARRONE, 1.0, 1.0, 4.1),
    // Regular disc: the staircase's inner steps lie within Δx of the circle but behind an
    // outer particle; the divergence and Marrone leave them (1, 0.926, 5.9° and 6.1°), the
    // density test takes them and some more (0.931, 1, 5.8°).
    expect(2, Shape::Ball, false, DENSITY, 0.93, 1.0, 5.8),
    expect(2, Shape::Ball, false, DIVERGENCE, 1.0, 0.92, 6.0),
    expect(2, Shape::Ball, false, MARRONE, 1.0, 0.92, 6.1),
    // Perturbed disc: (0.263, 0.972, 9.7°), (1, 0.852, 8.9°), (1, 0.907, 7.5°).
    expect(2, Shape::Ball, true, DENSITY, 0.26, 0.97, 9.7),
    expect(2, Shape::Ball, true, DIVERGENCE, 1.0, 0.85, 9.0),
    expect(2, Shape::Ball, true, MARRONE, 1.0, 0.90, 7.6),
    // Regular sphere: (0.929, 1, 7.8°), (1, 1, 7.8°), (1, 1, 8.3°).
    expect(3, Shape::Ball, false, DENSITY, 0.92, 1.0, 7.8),
    expect(3, Shape::Ball, false, DIVERGENCE, 1.0, 1.0, 7.8),
    expect(3, Shape::Ball, false, MARRONE, 1.0, 1.0, 8.4),
    // Perturbed sphere: (0.761, 0.997, 10.5°), (1, 0.964, 10.4°), (1, 0.912, 9.4°).
    expect(3, Shape::Ball, true, DENSITY, 0.76, 0.99, 10.6),
    expect(3, Shape::Ball, true, DIVERGENCE, 1.0, 0.96, 10.4),
    expect(3, Shape::Ball, true, MARRONE, 1.0, 0.91, 9.5),
];

#[test]
fn detectors_score_as_measured_on_discs_squares_and_spheres() {
    let mut failures = Vec::new();
    for e in &EXPECTED {
        let case = Case { shape: e.shape, perturbed: e.perturbed, per_unit: if e.dim == 2 { 40 } else { 12 } };
        let all = if e.dim == 2 { scores::<2>(case) } else { scores::<3>(case) };
        let (_, s) = all.iter().find(|(name, _)| *name == e.detector).expect("detector present");
        let (precision, recall) = (s.precision.unwrap(), s.recall.unwrap());
        let angle = s.angle_mean.unwrap();
        if precision < e.precision || recall < e.recall || angle > e.angle_mean {
            failures.push(format!(
                "{}D {:?} {} {}: precision {precision:.4} (≥ {}), recall {recall:.4} (≥ {}), mean angle {angle:.2}° (≤ {})",
                e.dim,
                e.shape,
                case.lattice_name(),
                e.detector,
                e.precision,
                e.recall,
                e.angle_mean
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
