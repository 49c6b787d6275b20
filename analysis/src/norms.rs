//! Discrete error norms of scalar and vector fields.
//!
//! For a per-point error `eᵢ` (for scalars `eᵢ = |computedᵢ − exactᵢ|`, for vectors the
//! Euclidean length `eᵢ = ‖computedᵢ − exactᵢ‖₂`) and optional non-negative weights `wᵢ`
//! (typically particle volumes):
//!
//! | norm | unweighted            | weighted                     |
//! |------|-----------------------|------------------------------|
//! | L1   | `Σ eᵢ / n`            | `Σ wᵢ eᵢ / Σ wᵢ`             |
//! | L2   | `sqrt(Σ eᵢ² / n)`     | `sqrt(Σ wᵢ eᵢ² / Σ wᵢ)`      |
//! | L∞   | `max eᵢ`              | `max eᵢ` over points `wᵢ > 0`|
//!
//! The norms are *means* (L1 is the mean absolute error, L2 the RMS error), so they do not
//! grow with the number of points and are directly comparable across resolutions. With weights
//! that are cell volumes, they approximate `‖e‖_p / |Ω|^{1/p}` of the continuous error.
//! Points of zero weight are ignored entirely (also by L∞).
//!
//! The *relative* versions divide each norm of the error by the same norm of the exact field
//! (same weights); they fail with [`AnalysisError::ZeroReference`] if the exact field is zero.
//!
//! All inputs must be finite: a NaN in a diverged run is reported as
//! [`AnalysisError::NonFinite`] rather than silently propagated (or, worse, silently skipped by
//! a `max`).

use serde::{Deserialize, Serialize};

use crate::error::{check_finite, check_len, AnalysisError, Result};

/// Which discrete norm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Norm {
    /// Mean absolute value.
    L1,
    /// Root mean square.
    L2,
    /// Maximum absolute value.
    Linf,
}

impl Norm {
    /// All three norms, in the order L1, L2, L∞.
    pub const ALL: [Norm; 3] = [Norm::L1, Norm::L2, Norm::Linf];

    /// Display name: `"L1"`, `"L2"` or `"L∞"`.
    pub fn name(self) -> &'static str {
        match self {
            Norm::L1 => "L1",
            Norm::L2 => "L2",
            Norm::Linf => "L∞",
        }
    }

    /// ASCII name suitable for file names and CSV headers: `"l1"`, `"l2"` or `"linf"`.
    pub fn ascii_name(self) -> &'static str {
        match self {
            Norm::L1 => "l1",
            Norm::L2 => "l2",
            Norm::Linf => "linf",
        }
    }
}

impl std::fmt::Display for Norm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The three error norms of one field (absolute or relative, depending on how it was built).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorNorms {
    /// Mean absolute error (weighted mean if weights were given).
    pub l1: f64,
    /// Root-mean-square error (weighted if weights were given).
    pub l2: f64,
    /// Maximum absolute error.
    pub linf: f64,
}

impl ErrorNorms {
    /// Builds the struct from the three values.
    pub const fn new(l1: f64, l2: f64, linf: f64) -> Self {
        ErrorNorms { l1, l2, linf }
    }

    /// The value of one norm.
    pub fn get(&self, norm: Norm) -> f64 {
        match norm {
            Norm::L1 => self.l1,
            Norm::L2 => self.l2,
            Norm::Linf => self.linf,
        }
    }
}

/// Validates the weights (if any) against `n` points.
fn check_weights(n: usize, weights: Option<&[f64]>) -> Result<()> {
    let Some(w) = weights else { return Ok(()) };
    check_len("weights", n, w.len())?;
    check_finite("weights", w)?;
    if let Some(i) = w.iter().position(|&x| x < 0.0) {
        return Err(AnalysisError::InvalidArgument(format!("weights must be non-negative, weights[{i}] = {}", w[i])));
    }
    if w.iter().sum::<f64>() <= 0.0 {
        return Err(AnalysisError::InvalidArgument("the weights sum to zero".to_string()));
    }
    Ok(())
}

/// Norms of non-negative per-point magnitudes `mag(i)`, `i in 0..n` (inputs already validated).
fn norms_of(n: usize, mag: impl Fn(usize) -> f64, weights: Option<&[f64]>) -> ErrorNorms {
    let (mut s1, mut s2, mut sw, mut max) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    for i in 0..n {
        let w = weights.map_or(1.0, |w| w[i]);
        if w == 0.0 {
            continue;
        }
        let e = mag(i);
        s1 += w * e;
        s2 += w * e * e;
        sw += w;
        max = max.max(e);
    }
    ErrorNorms::new(s1 / sw, (s2 / sw).sqrt(), max)
}

/// Divides error norms by the reference norms, failing if the reference is zero.
fn relative(err: ErrorNorms, reference: ErrorNorms) -> Result<ErrorNorms> {
    // All three reference norms vanish together (iff the exact field is zero at every point of
    // positive weight), but check each for clarity.
    for norm in Norm::ALL {
        if reference.get(norm) == 0.0 {
            return Err(AnalysisError::ZeroReference { norm: norm.name() });
        }
    }
    Ok(ErrorNorms::new(err.l1 / reference.l1, err.l2 / reference.l2, err.linf / reference.linf))
}

fn check_scalar(computed: &[f64], exact: &[f64], weights: Option<&[f64]>) -> Result<()> {
    if exact.is_empty() {
        return Err(AnalysisError::Empty("exact field".to_string()));
    }
    check_len("computed field", exact.len(), computed.len())?;
    check_finite("computed field", computed)?;
    check_finite("exact field", exact)?;
    check_weights(exact.len(), weights)
}

fn check_flat(computed: &[f64], exact: &[f64], components: usize, weights: Option<&[f64]>) -> Result<usize> {
    if components == 0 {
        return Err(AnalysisError::InvalidArgument("the number of vector components must be at least 1".to_string()));
    }
    if exact.is_empty() {
        return Err(AnalysisError::Empty("exact field".to_string()));
    }
    if exact.len() % components != 0 {
        return Err(AnalysisError::InvalidArgument(format!(
            "exact field has {} values, not a multiple of {components} components",
            exact.len()
        )));
    }
    check_len("computed field", exact.len(), computed.len())?;
    check_finite("computed field", computed)?;
    check_finite("exact field", exact)?;
    let n = exact.len() / components;
    check_weights(n, weights)?;
    Ok(n)
}

fn euclid(v: impl Iterator<Item = f64>) -> f64 {
    v.map(|x| x * x).sum::<f64>().sqrt()
}

/// L1, L2 and L∞ norms of a scalar field itself (not of an error), e.g. to normalise by hand.
pub fn field_norms(values: &[f64], weights: Option<&[f64]>) -> Result<ErrorNorms> {
    if values.is_empty() {
        return Err(AnalysisError::Empty("field".to_string()));
    }
    check_finite("field", values)?;
    check_weights(values.len(), weights)?;
    Ok(norms_of(values.len(), |i| values[i].abs(), weights))
}

/// L1, L2 and L∞ norms of `computed − exact` for a scalar field.
///
/// `weights` (e.g. particle volumes) must be finite, non-negative, of the same length, and not
/// all zero.
pub fn error_norms(computed: &[f64], exact: &[f64], weights: Option<&[f64]>) -> Result<ErrorNorms> {
    check_scalar(computed, exact, weights)?;
    Ok(norms_of(exact.len(), |i| (computed[i] - exact[i]).abs(), weights))
}

/// Relative error norms of a scalar field: each norm of `computed − exact` divided by the same
/// norm of `exact`. Fails with [`AnalysisError::ZeroReference`] if `exact` is identically zero.
pub fn relative_error_norms(computed: &[f64], exact: &[f64], weights: Option<&[f64]>) -> Result<ErrorNorms> {
    let err = error_norms(computed, exact, weights)?;
    let reference = norms_of(exact.len(), |i| exact[i].abs(), weights);
    relative(err, reference)
}

/// Mean absolute error (unweighted L1) of a scalar field.
pub fn l1_error(computed: &[f64], exact: &[f64]) -> Result<f64> {
    Ok(error_norms(computed, exact, None)?.l1)
}

/// Root-mean-square error (unweighted L2) of a scalar field.
pub fn l2_error(computed: &[f64], exact: &[f64]) -> Result<f64> {
    Ok(error_norms(computed, exact, None)?.l2)
}

/// Maximum absolute error (L∞) of a scalar field.
pub fn linf_error(computed: &[f64], exact: &[f64]) -> Result<f64> {
    Ok(error_norms(computed, exact, None)?.linf)
}

/// Error norms of a vector field given as one `[f64; N]` per point; the per-point error is the
/// Euclidean length of `computed[i] − exact[i]`.
pub fn vector_error_norms<const N: usize>(
    computed: &[[f64; N]],
    exact: &[[f64; N]],
    weights: Option<&[f64]>,
) -> Result<ErrorNorms> {
    vector_error_norms_flat(computed.as_flattened(), exact.as_flattened(), N, weights)
}

/// Relative error norms of a vector field given as one `[f64; N]` per point: each norm of the
/// error magnitude divided by the same norm of `‖exact[i]‖₂`.
pub fn relative_vector_error_norms<const N: usize>(
    computed: &[[f64; N]],
    exact: &[[f64; N]],
    weights: Option<&[f64]>,
) -> Result<ErrorNorms> {
    relative_vector_error_norms_flat(computed.as_flattened(), exact.as_flattened(), N, weights)
}

/// Error norms of a vector field stored flat, point-major: point `i` is
/// `values[i*components .. (i+1)*components]` (e.g. `[u0, v0, u1, v1, …]` for 2-D velocity).
/// `weights` has one entry per point.
pub fn vector_error_norms_flat(
    computed: &[f64],
    exact: &[f64],
    components: usize,
    weights: Option<&[f64]>,
) -> Result<ErrorNorms> {
    let n = check_flat(computed, exact, components, weights)?;
    let c = components;
    Ok(norms_of(n, |i| euclid((i * c..(i + 1) * c).map(|k| computed[k] - exact[k])), weights))
}

/// Relative version of [`vector_error_norms_flat`].
pub fn relative_vector_error_norms_flat(
    computed: &[f64],
    exact: &[f64],
    components: usize,
    weights: Option<&[f64]>,
) -> Result<ErrorNorms> {
    let err = vector_error_norms_flat(computed, exact, components, weights)?;
    let n = exact.len() / components;
    let c = components;
    let reference = norms_of(n, |i| euclid(exact[i * c..(i + 1) * c].iter().copied()), weights);
    relative(err, reference)
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn scalar_norms_by_hand() {
        let exact = [1.0, 2.0, 3.0, 4.0];
        let computed = [1.5, 2.0, 2.0, 4.0]; // errors 0.5, 0, 1, 0
        let n = error_norms(&computed, &exact, None).unwrap();
        assert_relative_eq!(n.l1, 1.5 / 4.0, epsilon = 1e-15);
        assert_relative_eq!(n.l2, (1.25_f64 / 4.0).sqrt(), epsilon = 1e-15);
        assert_relative_eq!(n.linf, 1.0, epsilon = 1e-15);
        assert_eq!(l1_error(&computed, &exact).unwrap(), n.l1);
        assert_eq!(l2_error(&computed, &exact).unwrap(), n.l2);
        assert_eq!(linf_error(&computed, &exact).unwrap(), n.linf);
        assert_eq!(n.get(Norm::L2), n.l2);
    }

    #[test]
    fn weighted_norms_by_hand() {
        let exact = [0.0, 0.0, 0.0];
        let computed = [1.0, -2.0, 10.0];
        let w = [1.0, 3.0, 0.0]; // the third point does not count, not even for L∞
        let n = error_norms(&computed, &exact, Some(&w)).unwrap();
        assert_relative_eq!(n.l1, (1.0 + 6.0) / 4.0, epsilon = 1e-15);
        assert_relative_eq!(n.l2, ((1.0 + 12.0) / 4.0_f64).sqrt(), epsilon = 1e-15);
        assert_relative_eq!(n.linf, 2.0, epsilon = 1e-15);
        // Uniform weights reproduce the unweighted norms.
        let u = error_norms(&computed, &exact, Some(&[2.0; 3])).unwrap();
        let plain = error_norms(&computed, &exact, None).unwrap();
        assert_relative_eq!(u.l1, plain.l1, epsilon = 1e-15);
        assert_relative_eq!(u.l2, plain.l2, epsilon = 1e-15);
        assert_relative_eq!(u.linf, plain.linf, epsilon = 1e-15);
    }

    #[test]
    fn relative_norms_by_hand() {
        let exact = [2.0, -2.0];
        let computed = [2.2, -2.0]; // errors 0.2, 0
        let r = relative_error_norms(&computed, &exact, None).unwrap();
        assert_relative_eq!(r.l1, 0.1 / 2.0, epsilon = 1e-15);
        assert_relative_eq!(r.l2, (0.02_f64).sqrt() / 2.0, epsilon = 1e-15);
        assert_relative_eq!(r.linf, 0.2 / 2.0, epsilon = 1e-15);
        let err = relative_error_norms(&[1.0, 1.0], &[0.0, 0.0], None).unwrap_err();
        assert!(matches!(err, AnalysisError::ZeroReference { .. }), "{err}");
        // Zero exact field only where it carries no weight: still zero reference.
        let err = relative_error_norms(&[1.0, 1.0], &[0.0, 5.0], Some(&[1.0, 0.0])).unwrap_err();
        assert!(matches!(err, AnalysisError::ZeroReference { .. }), "{err}");
    }

    #[test]
    fn vector_norms_by_hand() {
        let exact = [[0.0, 0.0], [1.0, 1.0]];
        let computed = [[3.0, 4.0], [1.0, 1.0]]; // error magnitudes 5, 0
        let n = vector_error_norms(&computed, &exact, None).unwrap();
        assert_relative_eq!(n.l1, 2.5, epsilon = 1e-15);
        assert_relative_eq!(n.l2, (12.5_f64).sqrt(), epsilon = 1e-15);
        assert_relative_eq!(n.linf, 5.0, epsilon = 1e-15);
        let flat = vector_error_norms_flat(&[3.0, 4.0, 1.0, 1.0], &[0.0, 0.0, 1.0, 1.0], 2, None).unwrap();
        assert_eq!(flat, n);
        // Relative: reference magnitudes 0 and sqrt 2.
        let r = relative_vector_error_norms(&computed, &exact, None).unwrap();
        let s2 = 2.0_f64.sqrt();
        assert_relative_eq!(r.l1, 2.5 / (s2 / 2.0), epsilon = 1e-14);
        assert_relative_eq!(r.l2, (12.5_f64).sqrt() / (1.0_f64).sqrt(), epsilon = 1e-14);
        assert_relative_eq!(r.linf, 5.0 / s2, epsilon = 1e-14);
        let w = [1.0, 1.0];
        let rf = relative_vector_error_norms_flat(&[3.0, 4.0, 1.0, 1.0], &[0.0, 0.0, 1.0, 1.0], 2, Some(&w)).unwrap();
        assert_relative_eq!(rf.l1, r.l1, epsilon = 1e-14);
        // 3-D
        let n3 = vector_error_norms(&[[1.0, 2.0, 2.0]], &[[0.0; 3]], None).unwrap();
        assert_relative_eq!(n3.linf, 3.0, epsilon = 1e-15);
    }

    #[test]
    fn field_norms_by_hand() {
        let n = field_norms(&[-3.0, 4.0], None).unwrap();
        assert_relative_eq!(n.l1, 3.5, epsilon = 1e-15);
        assert_relative_eq!(n.l2, (12.5_f64).sqrt(), epsilon = 1e-15);
        assert_relative_eq!(n.linf, 4.0, epsilon = 1e-15);
    }

    #[test]
    fn bad_inputs_are_errors() {
        use AnalysisError as E;
        assert!(matches!(error_norms(&[], &[], None), Err(E::Empty(_))));
        assert!(matches!(error_norms(&[1.0], &[1.0, 2.0], None), Err(E::LengthMismatch { .. })));
        assert!(matches!(error_norms(&[f64::NAN, 1.0], &[1.0, 2.0], None), Err(E::NonFinite { index: 0, .. })));
        assert!(matches!(error_norms(&[1.0, 1.0], &[1.0, 2.0], Some(&[1.0])), Err(E::LengthMismatch { .. })));
        assert!(matches!(error_norms(&[1.0, 1.0], &[1.0, 2.0], Some(&[1.0, -1.0])), Err(E::InvalidArgument(_))));
        assert!(matches!(error_norms(&[1.0, 1.0], &[1.0, 2.0], Some(&[0.0, 0.0])), Err(E::InvalidArgument(_))));
        assert!(matches!(vector_error_norms_flat(&[1.0; 3], &[1.0; 3], 2, None), Err(E::InvalidArgument(_))));
        assert!(matches!(vector_error_norms_flat(&[1.0; 4], &[1.0; 4], 0, None), Err(E::InvalidArgument(_))));
        assert!(matches!(field_norms(&[], None), Err(E::Empty(_))));
    }
}
