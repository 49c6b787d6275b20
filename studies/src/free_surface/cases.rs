//! Particle sets whose free surface is known exactly, and the scores of a detector on them.
//!
//! Every set lies in the unit box, on a cell-centred lattice of spacing `Δx = 1/n` (optionally
//! perturbed by a seeded uniform offset of up to `0.2 Δx` per axis), with no walls and an open
//! (non-periodic) neighbour-search domain around it; cubic spline, `h = 1.3 Δx`, `V = Δx^D`,
//! `m = ρ0 V` with `ρ0 = 1000 kg/m³`. The shapes:
//!
//! - [`Shape::Box`]: the whole unit square or cube;
//! - [`Shape::Ball`]: the lattice sites within [`BALL_RADIUS`] of the centre (disc, sphere);
//! - [`Shape::BoxWithHole`]: the box without the sites within [`HOLE_RADIUS`] of the centre;
//! - [`Shape::Jets`]: parallel straight jets `thickness` particles thick along axis 0,
//!   `thickness + 4` spacings apart (a gap of 4 Δx, beyond the support of 2.6 Δx, so each jet is
//!   alone), filling the box so that the timing is over many particles.
//!
//! Ground truth: the boundary is the geometric one (the faces of the box or jet, the sphere,
//! the hole), `d_i` the distance of particle `i` to its nearest piece. A particle is *surface* if
//! `d_i < Δx`, *interior* if `d_i ≥ 1.5 Δx` (to within `10⁻⁹ Δx`, so that the second layer of a
//! regular lattice, at exactly `1.5 Δx`, is interior whichever way its coordinates round), and
//! *ambiguous* (excluded from both scores) in between. Its true outward normal is the normalised sum of the outward normals of every piece
//! closer than `Δx` (the face normal on a side, the diagonal at a corner, radial on a sphere,
//! towards the centre on the hole), undefined (and excluded from the angle error) where those
//! cancel, as across a jet one particle thick.

use exisph::domain::{Domain, Vector};
use exisph::free_surface::{unit_or_zero, DensityThreshold, Detector, Marrone, MarroneParams, PositionDivergence};
use exisph::kernel::{Kernel, KernelKind};
use exisph::lattice;
use exisph::neighbours::{NeighbourList, NeighbourSearch};
use exisph::operators::Sph;
use exisph::particles::Flags;

/// `h/Δx` of every set.
pub const H_OVER_DX: f64 = 1.3;
/// Amplitude of the lattice perturbation, in units of Δx.
pub const PERTURBATION: f64 = 0.2;
/// Seed of the perturbation.
pub const SEED: u64 = 2010;
/// Radius of the disc and sphere \[m\] (centred in the unit box).
pub const BALL_RADIUS: f64 = 0.45;
/// Radius of the void in [`Shape::BoxWithHole`] \[m\].
pub const HOLE_RADIUS: f64 = 0.25;
/// Reference density \[kg/m³\].
const RHO0: f64 = 1000.0;

/// The geometry of a set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    Box,
    Ball,
    BoxWithHole,
    Jets { thickness: usize },
}

impl Shape {
    /// A name for tables and files (`square`/`cube`, `disc`/`sphere`, …).
    pub fn name(self, dim: usize) -> String {
        let three = dim == 3;
        match self {
            Shape::Box => (if three { "cube" } else { "square" }).to_string(),
            Shape::Ball => (if three { "sphere" } else { "disc" }).to_string(),
            Shape::BoxWithHole => (if three { "cube_with_hole" } else { "square_with_hole" }).to_string(),
            Shape::Jets { thickness } => format!("jets_{thickness}_thick"),
        }
    }

    /// Centre-to-centre distance of two jets \[m\].
    fn jet_pitch(thickness: usize, dx: f64) -> f64 {
        (thickness + 4) as f64 * dx
    }
}

/// One ground-truth set: a shape at a resolution, regular or perturbed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    pub shape: Shape,
    pub perturbed: bool,
    /// Particles per unit length, `1/Δx`.
    pub per_unit: usize,
}

impl Case {
    /// `regular` or `perturbed`.
    pub fn lattice_name(&self) -> &'static str {
        if self.perturbed {
            "perturbed"
        } else {
            "regular"
        }
    }
}

/// What the truth says of one particle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Truth<const D: usize> {
    /// Distance to the nearest piece of the boundary \[m\].
    pub distance: f64,
    /// True outward unit normal (zero where undefined).
    pub normal: Vector<D>,
}

/// A built set: geometry, neighbour list and truth.
#[derive(Debug, Clone)]
pub struct Set<const D: usize> {
    pub case: Case,
    pub dx: f64,
    pub domain: Domain<D>,
    pub kernel: Kernel<D>,
    pub position: Vec<Vector<D>>,
    pub list: NeighbourList,
    pub volume: Vec<f64>,
    pub mass: Vec<f64>,
    pub truth: Vec<Truth<D>>,
}

/// Accumulates the boundary pieces near a point: the nearest distance and the sum of the
/// normals of the pieces closer than `dx`.
struct Pieces<const D: usize> {
    dx: f64,
    distance: f64,
    normal: Vector<D>,
}

impl<const D: usize> Pieces<D> {
    fn new(dx: f64) -> Self {
        Self { dx, distance: f64::INFINITY, normal: Vector::<D>::zeros() }
    }

    fn add(&mut self, distance: f64, normal: Vector<D>) {
        let distance = distance.abs();
        self.distance = self.distance.min(distance);
        if distance < self.dx {
            self.normal += normal;
        }
    }

    /// The faces of the box `[lo, hi]`.
    fn add_box(&mut self, x: &Vector<D>, lo: &Vector<D>, hi: &Vector<D>) {
        for a in 0..D {
            let e_a = Vector::<D>::from_fn(|k, _| if k == a { 1.0 } else { 0.0 });
            self.add(x[a] - lo[a], -e_a);
            self.add(hi[a] - x[a], e_a);
        }
    }

    /// A sphere of radius `radius` about `centre`, bounding the fluid from outside
    /// (`outward = 1`) or from inside (a hole, `outward = −1`).
    fn add_sphere(&mut self, x: &Vector<D>, centre: &Vector<D>, radius: f64, outward: f64) {
        let offset = x - centre;
        self.add(offset.norm() - radius, unit_or_zero(offset) * outward);
    }

    fn truth(&self) -> Truth<D> {
        Truth { distance: self.distance, normal: unit_or_zero(self.normal) }
    }
}

/// Builds the set of `case` in `D` dimensions.
pub fn build<const D: usize>(case: Case) -> Result<Set<D>, Box<dyn std::error::Error + Send + Sync>> {
    let dx = 1.0 / case.per_unit as f64;
    let centre = Vector::<D>::repeat(0.5);
    let unit = Vector::<D>::repeat(1.0);
    let mut position: Vec<Vector<D>> = match case.shape {
        Shape::Box => lattice::regular(&Vector::<D>::zeros(), &unit, dx),
        Shape::Ball => lattice::regular(&Vector::<D>::zeros(), &unit, dx)
            .into_iter()
            .filter(|x| (x - centre).norm() < BALL_RADIUS)
            .collect(),
        Shape::BoxWithHole => lattice::regular(&Vector::<D>::zeros(), &unit, dx)
            .into_iter()
            .filter(|x| (x - centre).norm() >= HOLE_RADIUS)
            .collect(),
        Shape::Jets { thickness } => {
            let pitch = Shape::jet_pitch(thickness, dx);
            let jets = (1.0 / pitch).round().max(1.0);
            let hi = Vector::<D>::from_fn(|a, _| if a == 0 { 1.0 } else { jets * pitch });
            let width = thickness as f64 * dx;
            lattice::regular(&Vector::<D>::zeros(), &hi, dx)
                .into_iter()
                .filter(|x| (1..D).all(|a| x[a].rem_euclid(pitch) < width))
                .collect()
        }
    };
    let lo = position.iter().fold(Vector::<D>::repeat(f64::INFINITY), |a, x| a.inf(x));
    let hi = position.iter().fold(Vector::<D>::repeat(f64::NEG_INFINITY), |a, x| a.sup(x));
    let pad = Vector::<D>::repeat(4.0 * dx);
    let domain = Domain::new(lo - pad, hi + pad, [false; D])?;
    if case.perturbed {
        lattice::perturb(&mut position, PERTURBATION * dx, SEED, &domain);
    }
    let truth = position
        .iter()
        .map(|x| {
            let mut pieces = Pieces::<D>::new(dx);
            match case.shape {
                Shape::Box => pieces.add_box(x, &Vector::<D>::zeros(), &unit),
                Shape::Ball => pieces.add_sphere(x, &centre, BALL_RADIUS, 1.0),
                Shape::BoxWithHole => {
                    pieces.add_box(x, &Vector::<D>::zeros(), &unit);
                    pieces.add_sphere(x, &centre, HOLE_RADIUS, -1.0);
                }
                Shape::Jets { thickness } => {
                    // The jet of this particle: perturbations (≤ 0.2 Δx) never cross a gap.
                    let pitch = Shape::jet_pitch(thickness, dx);
                    let jet_lo = Vector::<D>::from_fn(|a, _| if a == 0 { 0.0 } else { (x[a] / pitch).floor() * pitch });
                    let extent = Vector::<D>::from_fn(|a, _| if a == 0 { 1.0 } else { thickness as f64 * dx });
                    pieces.add_box(x, &jet_lo, &(jet_lo + extent));
                }
            }
            pieces.truth()
        })
        .collect();
    let kernel = Kernel::new(KernelKind::CubicSpline, H_OVER_DX * dx)?;
    let mut search = NeighbourSearch::new(&domain, kernel.support())?;
    let mut list = NeighbourList::new();
    search.build(&position, position.len(), &mut list)?;
    let volume = vec![dx.powi(D as i32); position.len()];
    let mass = volume.iter().map(|v| RHO0 * v).collect();
    Ok(Set { case, dx, domain, kernel, position, list, volume, mass, truth })
}

/// The three detectors with their standard parameters: `ρ* < 0.99 ρ_full`, Lee et al.'s
/// `∇·r < 1.5` (2D) or `2.4` (3D), and Marrone et al.'s `λ` thresholds 0.2 and 0.75.
pub fn detectors<const D: usize>(kernel: &Kernel<D>, dx: f64) -> Vec<Box<dyn Detector<D>>> {
    vec![
        Box::new(DensityThreshold::new(0.99, kernel, dx)),
        Box::new(PositionDivergence { threshold: PositionDivergence::default_threshold(D) }),
        Box::new(Marrone::<D>::new(MarroneParams::default())),
    ]
}

/// Runs `detector` on every particle of `set`, into `flags` and `normal` (one entry each).
pub fn detect<const D: usize>(
    set: &Set<D>,
    detector: &mut dyn Detector<D>,
    flags: &mut [Flags],
    normal: &mut [Vector<D>],
) {
    let sph = Sph {
        domain: &set.domain,
        kernel: &set.kernel,
        neighbours: &set.list,
        position: &set.position,
        volume: &set.volume,
    };
    detector.detect(&sph, &set.mass, flags, normal);
}

/// Whether the truth calls the particle interior: `d ≥ 1.5 Δx`, to within `10⁻⁹ Δx`.
fn is_interior<const D: usize>(truth: &Truth<D>, dx: f64) -> bool {
    truth.distance >= (1.5 - 1e-9) * dx
}

/// How a particle fares: its truth class against the detector's flag.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Interior or ambiguous, not flagged.
    NotFlagged,
    /// Ambiguous (`Δx ≤ d < 1.5 Δx`), flagged.
    AmbiguousFlagged,
    /// Surface, flagged.
    TruePositive,
    /// Surface, not flagged.
    FalseNegative,
    /// Interior, flagged.
    FalsePositive,
}

impl Outcome {
    /// In drawing order (errors last, on top).
    pub const ALL: [Outcome; 5] = [
        Outcome::NotFlagged,
        Outcome::AmbiguousFlagged,
        Outcome::TruePositive,
        Outcome::FalseNegative,
        Outcome::FalsePositive,
    ];

    pub fn of<const D: usize>(truth: &Truth<D>, flag: Flags, dx: f64) -> Self {
        let flagged = flag.contains(Flags::FREE_SURFACE);
        match (truth.distance < dx, is_interior(truth, dx), flagged) {
            (true, _, true) => Outcome::TruePositive,
            (true, _, false) => Outcome::FalseNegative,
            (false, true, true) => Outcome::FalsePositive,
            (false, false, true) => Outcome::AmbiguousFlagged,
            (false, _, false) => Outcome::NotFlagged,
        }
    }

    pub fn label(self) -> &'static str {
        match self {
            Outcome::NotFlagged => "not flagged (interior or ambiguous)",
            Outcome::AmbiguousFlagged => "flagged, ambiguous band",
            Outcome::TruePositive => "surface, flagged",
            Outcome::FalseNegative => "surface, missed",
            Outcome::FalsePositive => "interior, flagged",
        }
    }
}

/// The scores of one detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Score {
    /// True-surface, true-interior and ambiguous particles.
    pub surface: usize,
    pub interior: usize,
    pub ambiguous: usize,
    pub flagged: usize,
    pub true_positive: usize,
    pub false_positive: usize,
    pub false_negative: usize,
    /// `TP/(TP + FP)`; `None` if nothing outside the ambiguous band was flagged.
    pub precision: Option<f64>,
    /// `TP/(TP + FN)`; `None` without surface particles.
    pub recall: Option<f64>,
    /// Mean and largest angle \[degrees\] between the detector's and the true normal over the
    /// true positives where both are defined.
    pub angle_mean: Option<f64>,
    pub angle_max: Option<f64>,
    /// True positives without a normal from the detector (where the truth has one).
    pub no_normal: usize,
}

/// Scores `flags` and `normal` of `set` against its truth.
pub fn score<const D: usize>(set: &Set<D>, flags: &[Flags], normal: &[Vector<D>]) -> Score {
    let mut s = Score {
        surface: 0,
        interior: 0,
        ambiguous: 0,
        flagged: 0,
        true_positive: 0,
        false_positive: 0,
        false_negative: 0,
        precision: None,
        recall: None,
        angle_mean: None,
        angle_max: None,
        no_normal: 0,
    };
    let (mut angle_sum, mut angle_max, mut angles) = (0.0, 0.0_f64, 0usize);
    for ((truth, &flag), n) in set.truth.iter().zip(flags).zip(normal) {
        let outcome = Outcome::of(truth, flag, set.dx);
        if flag.contains(Flags::FREE_SURFACE) {
            s.flagged += 1;
        }
        match outcome {
            Outcome::TruePositive | Outcome::FalseNegative => s.surface += 1,
            Outcome::FalsePositive => s.interior += 1,
            Outcome::AmbiguousFlagged => s.ambiguous += 1,
            Outcome::NotFlagged if is_interior(truth, set.dx) => s.interior += 1,
            Outcome::NotFlagged => s.ambiguous += 1,
        }
        match outcome {
            Outcome::TruePositive => {
                s.true_positive += 1;
                if truth.normal != Vector::<D>::zeros() {
                    if *n == Vector::<D>::zeros() {
                        s.no_normal += 1;
                    } else {
                        let angle = n.dot(&truth.normal).clamp(-1.0, 1.0).acos().to_degrees();
                        angle_sum += angle;
                        angle_max = angle_max.max(angle);
                        angles += 1;
                    }
                }
            }
            Outcome::FalsePositive => s.false_positive += 1,
            Outcome::FalseNegative => s.false_negative += 1,
            Outcome::AmbiguousFlagged | Outcome::NotFlagged => {}
        }
    }
    let ratio = |a: usize, b: usize| (b > 0).then(|| a as f64 / b as f64);
    s.precision = ratio(s.true_positive, s.true_positive + s.false_positive);
    s.recall = ratio(s.true_positive, s.true_positive + s.false_negative);
    if angles > 0 {
        s.angle_mean = Some(angle_sum / angles as f64);
        s.angle_max = Some(angle_max);
    }
    s
}
