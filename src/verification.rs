//! Manufactured solutions for the SPH operators of [`crate::operators`].
//!
//! An operator is applied to a smooth analytic field sampled on a lattice (regular or
//! randomly perturbed), and its result is compared with the exact derivative. Polynomial
//! fields live on the non-periodic unit box and are judged only at particles at least one
//! kernel support from its faces (no truncation of the support); the trigonometric field
//! lives on the periodic unit box and is judged everywhere. The caller computes norms and
//! orders from [`MmsResult`] (the `exisph-analysis` crate does both).

use crate::domain::{Domain, Vector};
use crate::kernel::{Kernel, KernelError, KernelKind};
use crate::lattice;
use crate::neighbours::{NeighbourError, NeighbourList, NeighbourSearch};
use crate::operators::{Matrix, Sph};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use thiserror::Error;

/// Which operator is tested.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OperatorCase {
    /// eq 4 on `f`.
    Interpolation,
    /// eq 6 with `m = ρ0 Δxᴰ`: exact value ρ0 (the field is not used).
    DensitySummation,
    /// eq 8 on `f`, against `∇f`.
    GradientSymmetric,
    /// The difference-form gradient on `f`, against `∇f`.
    GradientDifference,
    /// The renormalised gradient on `f`, against `∇f`.
    GradientRenormalised,
    /// `∇·u` with `u = ∇f`, against `∇²f`.
    Divergence,
    /// Morris' Laplacian (eq 9) on `f`, against `∇²f`.
    Laplacian,
    /// XSPH (eq 23, ε = 0.5) on `u = ∇f`: the exact correction is zero.
    Xsph,
    /// The renormalisation moment `M_i` against the identity (the field is not used).
    RenormalisationMoment,
}

impl OperatorCase {
    pub const ALL: [OperatorCase; 9] = [
        OperatorCase::Interpolation,
        OperatorCase::DensitySummation,
        OperatorCase::GradientSymmetric,
        OperatorCase::GradientDifference,
        OperatorCase::GradientRenormalised,
        OperatorCase::Divergence,
        OperatorCase::Laplacian,
        OperatorCase::Xsph,
        OperatorCase::RenormalisationMoment,
    ];

    pub fn name(self) -> &'static str {
        match self {
            OperatorCase::Interpolation => "interpolation",
            OperatorCase::DensitySummation => "density_summation",
            OperatorCase::GradientSymmetric => "gradient_symmetric",
            OperatorCase::GradientDifference => "gradient_difference",
            OperatorCase::GradientRenormalised => "gradient_renormalised",
            OperatorCase::Divergence => "divergence",
            OperatorCase::Laplacian => "laplacian",
            OperatorCase::Xsph => "xsph",
            OperatorCase::RenormalisationMoment => "renormalisation_moment",
        }
    }

    /// Whether the result depends on the field (density and the moment do not).
    pub fn uses_field(self) -> bool {
        !matches!(self, OperatorCase::DensitySummation | OperatorCase::RenormalisationMoment)
    }
}

/// The analytic field `f`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FieldCase {
    /// `f = 1 + 2x − 3y + 1.5z` on the unit box, interior particles judged.
    Linear,
    /// `f = x² + 2y² + 0.5z² + xy` on the unit box, interior particles judged.
    Quadratic,
    /// `f = sin(2πx) cos(2πy) cos(2πz)` on the periodic unit box.
    Trigonometric,
}

impl FieldCase {
    pub const ALL: [FieldCase; 3] = [FieldCase::Linear, FieldCase::Quadratic, FieldCase::Trigonometric];

    pub fn name(self) -> &'static str {
        match self {
            FieldCase::Linear => "linear",
            FieldCase::Quadratic => "quadratic",
            FieldCase::Trigonometric => "trigonometric",
        }
    }

    fn periodic(self) -> bool {
        self == FieldCase::Trigonometric
    }

    /// `f(x)`, `∇f(x)` and `∇²f(x)`.
    pub fn evaluate<const D: usize>(self, x: &Vector<D>) -> (f64, Vector<D>, f64) {
        const LINEAR: [f64; 3] = [2.0, -3.0, 1.5];
        const SQUARE: [f64; 3] = [1.0, 2.0, 0.5];
        match self {
            FieldCase::Linear => {
                let c = Vector::<D>::from_fn(|a, _| LINEAR[a]);
                (1.0 + c.dot(x), c, 0.0)
            }
            FieldCase::Quadratic => {
                let mut f = x[0] * x[1];
                let mut grad = Vector::<D>::zeros();
                grad[0] = x[1];
                grad[1] = x[0];
                let mut laplacian = 0.0;
                for a in 0..D {
                    f += SQUARE[a] * x[a] * x[a];
                    grad[a] += 2.0 * SQUARE[a] * x[a];
                    laplacian += 2.0 * SQUARE[a];
                }
                (f, grad, laplacian)
            }
            FieldCase::Trigonometric => {
                let k = 2.0 * PI;
                let factors: [(f64, f64); D] = std::array::from_fn(|a| {
                    let (s, c) = (k * x[a]).sin_cos();
                    // Axis 0 carries the sine, the others the cosine: (value, derivative).
                    if a == 0 {
                        (s, k * c)
                    } else {
                        (c, -k * s)
                    }
                });
                let f: f64 = factors.iter().map(|p| p.0).product();
                let grad = Vector::<D>::from_fn(|a, _| {
                    (0..D).map(|b| if b == a { factors[b].1 } else { factors[b].0 }).product()
                });
                (f, grad, -(D as f64) * k * k * f)
            }
        }
    }
}

/// How the particles are placed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LatticeCase {
    /// The cell-centred lattice.
    Regular,
    /// The lattice moved by uniform noise of `amplitude · Δx` per axis.
    Perturbed { amplitude: f64, seed: u64 },
}

impl LatticeCase {
    pub fn name(&self) -> String {
        match self {
            LatticeCase::Regular => "regular".into(),
            LatticeCase::Perturbed { amplitude, .. } => format!("perturbed_{amplitude}"),
        }
    }
}

/// One manufactured-solution evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MmsCase {
    pub operator: OperatorCase,
    pub field: FieldCase,
    pub lattice: LatticeCase,
    pub kernel: KernelKind,
    /// Lattice spacing Δx [m] on the unit box.
    pub dx: f64,
    pub h_over_dx: f64,
}

/// What an operator computed and what it should have, at the judged particles.
#[derive(Debug, Clone, PartialEq)]
pub struct MmsResult {
    /// Computed values, `components` per judged particle (row-major).
    pub computed: Vec<f64>,
    /// Exact values in the same layout.
    pub exact: Vec<f64>,
    /// Values per particle: 1 for scalars, D for vectors, D² for matrices.
    pub components: usize,
    /// Number of judged particles.
    pub judged: usize,
    /// Mean neighbour count (self excluded) over all particles.
    pub mean_neighbours: f64,
    /// Number of particles whose renormalisation matrix was singular.
    pub singular: usize,
}

/// Why a manufactured-solution case could not be evaluated.
#[derive(Debug, Error)]
pub enum MmsError {
    #[error(transparent)]
    Kernel(#[from] KernelError),
    #[error(transparent)]
    Neighbours(#[from] NeighbourError),
    #[error(transparent)]
    Domain(#[from] crate::domain::DomainError),
    #[error("no particle lies a kernel support ({support}) away from the box faces at dx = {dx}")]
    NoInterior { support: f64, dx: f64 },
}

/// Applies the case's operator to its field and returns computed and exact values.
pub fn evaluate<const D: usize>(case: &MmsCase) -> Result<MmsResult, MmsError> {
    let periodic = case.field.periodic();
    let domain = Domain::<D>::new(Vector::<D>::zeros(), Vector::<D>::repeat(1.0), [periodic; D])?;
    let kernel = Kernel::<D>::new(case.kernel, case.h_over_dx * case.dx)?;
    let mut position = lattice::regular(domain.min(), domain.max(), case.dx);
    if let LatticeCase::Perturbed { amplitude, seed } = case.lattice {
        lattice::perturb(&mut position, amplitude * case.dx, seed, &domain);
    }
    let n = position.len();
    let volume = vec![case.dx.powi(D as i32); n];
    let mut neighbours = NeighbourList::new();
    NeighbourSearch::new(&domain, kernel.support())?.build(&position, n, &mut neighbours)?;
    let sph = Sph { domain: &domain, kernel: &kernel, neighbours: &neighbours, position: &position, volume: &volume };

    let support = kernel.support();
    let judged: Vec<usize> = (0..n)
        .filter(|&i| periodic || (0..D).all(|a| position[i][a] >= support && position[i][a] <= 1.0 - support))
        .collect();
    if judged.is_empty() {
        return Err(MmsError::NoInterior { support, dx: case.dx });
    }
    let samples: Vec<(f64, Vector<D>, f64)> = position.iter().map(|x| case.field.evaluate(x)).collect();
    let field: Vec<f64> = samples.iter().map(|s| s.0).collect();
    let gradient: Vec<Vector<D>> = samples.iter().map(|s| s.1).collect();

    let mut singular = 0;
    let (components, computed, exact): (usize, Vec<f64>, Vec<f64>) = match case.operator {
        OperatorCase::Interpolation
        | OperatorCase::DensitySummation
        | OperatorCase::Divergence
        | OperatorCase::Laplacian => {
            let mut out = vec![0.0; n];
            let rho0 = 1000.0;
            let exact_of = |i: usize| match case.operator {
                OperatorCase::Interpolation => samples[i].0,
                OperatorCase::DensitySummation => rho0,
                _ => samples[i].2,
            };
            match case.operator {
                OperatorCase::Interpolation => sph.interpolate(&field, &mut out),
                OperatorCase::DensitySummation => {
                    let mass: Vec<f64> = volume.iter().map(|v| rho0 * v).collect();
                    sph.density_summation(&mass, &mut out)
                }
                OperatorCase::Divergence => sph.divergence(&gradient, &mut out),
                _ => sph.laplacian(&field, &mut out),
            }
            (1, judged.iter().map(|&i| out[i]).collect(), judged.iter().map(|&i| exact_of(i)).collect())
        }
        OperatorCase::GradientSymmetric
        | OperatorCase::GradientDifference
        | OperatorCase::GradientRenormalised
        | OperatorCase::Xsph => {
            let mut out = vec![Vector::<D>::zeros(); n];
            match case.operator {
                OperatorCase::GradientSymmetric => sph.gradient_symmetric(&field, &mut out),
                OperatorCase::GradientDifference => sph.gradient_difference(&field, &mut out),
                OperatorCase::GradientRenormalised => {
                    let mut correction = vec![Matrix::<D>::zeros(); n];
                    singular = sph.renormalisation_matrix(&mut correction);
                    sph.gradient_renormalised(&field, &correction, &mut out)
                }
                _ => {
                    let mass: Vec<f64> = volume.iter().map(|v| 1000.0 * v).collect();
                    let density = vec![1000.0; n];
                    sph.xsph_correction(&gradient, &mass, &density, 0.5, &mut out)
                }
            }
            let exact_of =
                |i: usize| if case.operator == OperatorCase::Xsph { Vector::<D>::zeros() } else { gradient[i] };
            (
                D,
                judged.iter().flat_map(|&i| out[i].iter().copied().collect::<Vec<_>>()).collect(),
                judged.iter().flat_map(|&i| exact_of(i).iter().copied().collect::<Vec<_>>()).collect(),
            )
        }
        OperatorCase::RenormalisationMoment => {
            let mut out = vec![Matrix::<D>::zeros(); n];
            sph.renormalisation_moment(&mut out);
            let identity = Matrix::<D>::identity();
            (
                D * D,
                judged.iter().flat_map(|&i| out[i].iter().copied().collect::<Vec<_>>()).collect(),
                judged.iter().flat_map(|_| identity.iter().copied().collect::<Vec<_>>()).collect(),
            )
        }
    };
    Ok(MmsResult {
        computed,
        exact,
        components,
        judged: judged.len(),
        mean_neighbours: neighbours.mean_count(),
        singular,
    })
}
