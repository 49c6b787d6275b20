//! Convergence orders: least-squares fits, pairwise orders, Richardson extrapolation and
//! Roache's grid-convergence index.
//!
//! All logarithms are natural logarithms; the fitted model is
//! `ln(error) = ln(C) + p · ln(dx)`, i.e. `error ≈ C · dxᵖ`.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

use crate::error::{check_finite, check_len, check_positive, AnalysisError, Result};

/// Roache's safety factor for a grid-convergence index computed from three (or more) grids.
pub const GCI_SAFETY_FACTOR_THREE_GRIDS: f64 = 1.25;

/// A least-squares fit of `ln(error) = log_constant + order · ln(dx)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OrderFit {
    /// The fitted order of convergence `p` (the slope in log–log space).
    pub order: f64,
    /// The fitted intercept `ln(C)` (natural logarithm), so `error ≈ exp(log_constant) · dxᵖ`.
    pub log_constant: f64,
    /// Standard error of the fitted order. `None` for a two-point fit, which has no residual
    /// degrees of freedom (the line passes through both points). `Some(0.0)` (up to round-off)
    /// for data lying exactly on a power law.
    pub order_std_error: Option<f64>,
    /// Coefficient of determination of the fit in log–log space (1 for an exact fit, including
    /// every two-point fit and the degenerate case of all errors equal).
    pub r_squared: f64,
    /// Number of (dx, error) points used.
    pub n_points: usize,
}

impl OrderFit {
    /// The fitted constant `C = exp(log_constant)`.
    pub fn constant(&self) -> f64 {
        self.log_constant.exp()
    }

    /// The fitted error at spacing `dx`: `C · dxᵖ`.
    pub fn predict(&self, dx: f64) -> f64 {
        (self.log_constant + self.order * dx.ln()).exp()
    }

    /// Residual degrees of freedom, `n_points − 2`.
    pub fn degrees_of_freedom(&self) -> usize {
        self.n_points.saturating_sub(2)
    }

    /// Half-width of the two-sided confidence interval for the order at confidence `level`
    /// (e.g. `0.95`), from the Student t distribution with `n_points − 2` degrees of freedom:
    /// `t_{(1+level)/2, n−2} · order_std_error`.
    ///
    /// `None` if there is no standard error (two points) or `level` is not in `(0, 1)`.
    pub fn confidence_half_width(&self, level: f64) -> Option<f64> {
        let se = self.order_std_error?;
        if !(level > 0.0 && level < 1.0) || self.n_points < 3 {
            return None;
        }
        let dof = self.degrees_of_freedom() as f64;
        let t = StudentsT::new(0.0, 1.0, dof).ok()?;
        Some(t.inverse_cdf(0.5 * (1.0 + level)) * se)
    }

    /// Half-width of the 95 % confidence interval for the order (see
    /// [`confidence_half_width`](Self::confidence_half_width)); `None` for two points.
    pub fn ci95_half_width(&self) -> Option<f64> {
        self.confidence_half_width(0.95)
    }

    /// The 95 % confidence interval `(order − h, order + h)`; `None` for two points.
    pub fn ci95(&self) -> Option<(f64, f64)> {
        self.ci95_half_width().map(|h| (self.order - h, self.order + h))
    }
}

fn check_series(dx: &[f64], err: &[f64], what: &str, needed: usize) -> Result<()> {
    check_len("error values", dx.len(), err.len())?;
    if dx.len() < needed {
        return Err(AnalysisError::TooFewPoints { what: what.to_string(), needed, got: dx.len() });
    }
    check_positive("dx", dx)?;
    check_positive("error values", err)
}

/// Least-squares fit of `ln(err) = ln(C) + p · ln(dx)`.
///
/// Needs at least two points with at least two distinct `dx`; with exactly two points
/// `order_std_error` is `None`. All `dx` and `err` must be finite and strictly positive (a zero
/// error cannot be placed on a log scale: it is reported as [`AnalysisError::NonPositive`]).
/// The order of the points does not matter.
pub fn fit_order(dx: &[f64], err: &[f64]) -> Result<OrderFit> {
    check_series(dx, err, "an order fit", 2)?;
    let n = dx.len();
    let x: Vec<f64> = dx.iter().map(|v| v.ln()).collect();
    let y: Vec<f64> = err.iter().map(|v| v.ln()).collect();
    let nf = n as f64;
    let xm = x.iter().sum::<f64>() / nf;
    let ym = y.iter().sum::<f64>() / nf;
    let sxx: f64 = x.iter().map(|xi| (xi - xm).powi(2)).sum();
    let sxy: f64 = x.iter().zip(&y).map(|(xi, yi)| (xi - xm) * (yi - ym)).sum();
    let syy: f64 = y.iter().map(|yi| (yi - ym).powi(2)).sum();
    // Relative test: all ln(dx) equal up to round-off.
    let scale = x.iter().fold(1.0_f64, |m, v| m.max(v.abs()));
    if sxx <= (1e-12 * scale).powi(2) * nf {
        return Err(AnalysisError::Degenerate(
            "all dx are equal: the order of convergence is undetermined".to_string(),
        ));
    }
    let order = sxy / sxx;
    let log_constant = ym - order * xm;
    let ss_res: f64 = x.iter().zip(&y).map(|(xi, yi)| (yi - (log_constant + order * xi)).powi(2)).sum();
    let r_squared = if syy > 0.0 { (1.0 - ss_res / syy).clamp(0.0, 1.0) } else { 1.0 };
    let order_std_error = (n >= 3).then(|| (ss_res / (nf - 2.0) / sxx).sqrt());
    Ok(OrderFit { order, log_constant, order_std_error, r_squared, n_points: n })
}

/// Local orders between successive resolutions:
/// `p_i = ln(err[i+1]/err[i]) / ln(dx[i+1]/dx[i])` for `i in 0..n−1`.
///
/// Works for either ordering (coarse→fine or fine→coarse). Needs at least two points, all
/// values finite and strictly positive, and successive `dx` distinct.
pub fn pairwise_orders(dx: &[f64], err: &[f64]) -> Result<Vec<f64>> {
    check_series(dx, err, "pairwise orders", 2)?;
    dx.windows(2)
        .zip(err.windows(2))
        .enumerate()
        .map(|(i, (h, e))| {
            let lr = (h[1] / h[0]).ln();
            if lr == 0.0 {
                return Err(AnalysisError::Degenerate(format!(
                    "dx[{i}] == dx[{}]: no order between equal spacings",
                    i + 1
                )));
            }
            Ok((e[1] / e[0]).ln() / lr)
        })
        .collect()
}

/// Richardson extrapolation from two grids with a known (or assumed) order `p`:
/// `f_fine + (f_fine − f_coarse) / (rᵖ − 1)`, with `ratio = h_coarse / h_fine > 1` and `p > 0`.
pub fn richardson_extrapolate(f_fine: f64, f_coarse: f64, ratio: f64, order: f64) -> Result<f64> {
    check_finite("values", &[f_fine, f_coarse])?;
    if !(ratio.is_finite() && ratio > 1.0) {
        return Err(AnalysisError::InvalidArgument(format!("refinement ratio must be finite and > 1, got {ratio}")));
    }
    if !(order.is_finite() && order > 0.0) {
        return Err(AnalysisError::InvalidArgument(format!("order must be finite and > 0, got {order}")));
    }
    Ok(f_fine + (f_fine - f_coarse) / (ratio.powf(order) - 1.0))
}

/// Result of a three-grid study (Roache 1998; Celik et al. 2008, with constant ratio).
///
/// Index 0 is the finest grid, 2 the coarsest. `f1, f2, f3` below are the fine, medium and
/// coarse values, `r = h2/h1 = h3/h2`, `Fs` the safety factor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GridConvergence {
    /// Grid spacings, fine → coarse.
    pub spacings: [f64; 3],
    /// The quantity on each grid, fine → coarse.
    pub values: [f64; 3],
    /// The constant refinement ratio `r` (> 1).
    pub refinement_ratio: f64,
    /// Observed order `p = ln((f3 − f2)/(f2 − f1)) / ln(r)`.
    pub observed_order: f64,
    /// Richardson-extrapolated value `f1 + (f1 − f2)/(rᵖ − 1)`.
    pub extrapolated: f64,
    /// The safety factor `Fs` used for the GCIs ([`GCI_SAFETY_FACTOR_THREE_GRIDS`]).
    pub safety_factor: f64,
    /// Fine-grid GCI as a fraction of `|f1|`: `Fs · |(f1 − f2)/f1| / (rᵖ − 1)`.
    /// `None` if `f1 = 0` (use [`gci_fine_absolute`](Self::gci_fine_absolute)).
    pub gci_fine: Option<f64>,
    /// Medium-grid (coarse pair) GCI as a fraction of `|f2|`: `Fs · |(f2 − f3)/f2| / (rᵖ − 1)`.
    /// `None` if `f2 = 0`.
    pub gci_coarse: Option<f64>,
    /// Fine-grid GCI in the units of `f`: `Fs · |f1 − f2| / (rᵖ − 1)`; the error band
    /// `f1 ± gci_fine_absolute` is expected to contain the exact value.
    pub gci_fine_absolute: f64,
    /// Asymptotic-range indicator `gci_coarse / (rᵖ · gci_fine)`; close to 1 when the grids
    /// are in the asymptotic range. `None` when either relative GCI is undefined.
    pub asymptotic_ratio: Option<f64>,
}

/// Observed order, Richardson extrapolation and grid-convergence indices from three grids with
/// a constant refinement ratio.
///
/// `h` are the grid spacings and `f` the corresponding values, both ordered **fine → coarse**
/// (`h[0] < h[1] < h[2]`), with `h[1]/h[0] = h[2]/h[1]` to a relative tolerance of 1e-6.
///
/// Errors:
/// * [`AnalysisError::OscillatoryConvergence`] if `(f3 − f2)/(f2 − f1) < 0`;
/// * [`AnalysisError::NotConverging`] if that ratio is in `(0, 1]` (differences do not shrink);
/// * [`AnalysisError::Degenerate`] if two successive values are equal (ratio 0 or undefined);
/// * [`AnalysisError::InvalidArgument`] for unordered spacings or a non-constant ratio.
pub fn richardson_three_grids(h: [f64; 3], f: [f64; 3]) -> Result<GridConvergence> {
    check_positive("grid spacings", &h)?;
    check_finite("grid values", &f)?;
    if !(h[0] < h[1] && h[1] < h[2]) {
        return Err(AnalysisError::InvalidArgument(format!(
            "grid spacings must be ordered fine to coarse (strictly increasing), got {h:?}"
        )));
    }
    let r21 = h[1] / h[0];
    let r32 = h[2] / h[1];
    if ((r21 - r32) / r21).abs() > 1e-6 {
        return Err(AnalysisError::InvalidArgument(format!(
            "refinement ratio is not constant: h2/h1 = {r21}, h3/h2 = {r32}"
        )));
    }
    let r = 0.5 * (r21 + r32);
    let [f1, f2, f3] = f;
    let e21 = f2 - f1;
    let e32 = f3 - f2;
    if e21 == 0.0 || e32 == 0.0 {
        return Err(AnalysisError::Degenerate(format!(
            "successive grid values are equal (f2 - f1 = {e21:e}, f3 - f2 = {e32:e}): \
             the observed order is undefined"
        )));
    }
    let s = e32 / e21;
    if s < 0.0 {
        return Err(AnalysisError::OscillatoryConvergence { ratio: s });
    }
    if s <= 1.0 {
        return Err(AnalysisError::NotConverging { ratio: s });
    }
    let observed_order = s.ln() / r.ln();
    // r^p = s exactly; using s avoids the round-off of exp(p ln r).
    let rp1 = s - 1.0;
    let extrapolated = f1 - e21 / rp1;
    let fs = GCI_SAFETY_FACTOR_THREE_GRIDS;
    let gci_fine_absolute = fs * e21.abs() / rp1;
    let gci_fine = (f1 != 0.0).then(|| fs * (e21 / f1).abs() / rp1);
    let gci_coarse = (f2 != 0.0).then(|| fs * (e32 / f2).abs() / rp1);
    let asymptotic_ratio = match (gci_fine, gci_coarse) {
        (Some(g12), Some(g23)) if g12 > 0.0 => Some(g23 / (s * g12)),
        _ => None,
    };
    Ok(GridConvergence {
        spacings: h,
        values: f,
        refinement_ratio: r,
        observed_order,
        extrapolated,
        safety_factor: fs,
        gci_fine,
        gci_coarse,
        gci_fine_absolute,
        asymptotic_ratio,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn exact_power_law_fit() {
        let dx = [0.1, 0.05, 0.025, 0.0125, 0.00625];
        let err: Vec<f64> = dx.iter().map(|h: &f64| 3.0 * h * h).collect();
        let fit = fit_order(&dx, &err).unwrap();
        assert!((fit.order - 2.0).abs() < 1e-12, "order {}", fit.order);
        assert!((fit.constant() - 3.0).abs() < 1e-10);
        assert!(fit.order_std_error.unwrap() < 1e-12);
        assert!(fit.ci95_half_width().unwrap() < 1e-11);
        assert!((fit.r_squared - 1.0).abs() < 1e-12);
        assert_eq!(fit.n_points, 5);
        assert_relative_eq!(fit.predict(0.2), 3.0 * 0.04, max_relative = 1e-10);
    }

    #[test]
    fn two_point_fit_has_no_std_error() {
        let fit = fit_order(&[0.1, 0.2], &[1e-3, 4e-3]).unwrap();
        assert_relative_eq!(fit.order, 2.0, epsilon = 1e-12);
        assert_eq!(fit.order_std_error, None);
        assert_eq!(fit.ci95_half_width(), None);
        assert_eq!(fit.r_squared, 1.0);
    }

    #[test]
    fn noisy_fit() {
        // err = 0.7 dx^1.5 times fixed multiplicative "noise" of a few per cent.
        let dx = [0.08, 0.04, 0.02, 0.01, 0.005, 0.0025];
        let noise = [1.04, 0.97, 1.03, 0.95, 1.02, 0.99];
        let err: Vec<f64> = dx.iter().zip(noise).map(|(h, z): (&f64, f64)| 0.7 * h.powf(1.5) * z).collect();
        let fit = fit_order(&dx, &err).unwrap();
        let se = fit.order_std_error.unwrap();
        assert!((fit.order - 1.5).abs() < 0.05, "order {}", fit.order);
        assert!(se > 1e-4 && se < 0.05, "stderr {se}");
        let (lo, hi) = fit.ci95().unwrap();
        assert!(lo < 1.5 && 1.5 < hi, "CI [{lo}, {hi}]");
        // t_{0.975, 4} = 2.776445105...
        assert_relative_eq!(fit.ci95_half_width().unwrap() / se, 2.7764451, epsilon = 1e-6);
        assert!(fit.r_squared > 0.99 && fit.r_squared < 1.0);
        // A wider level gives a wider interval; nonsense levels give None.
        assert!(fit.confidence_half_width(0.99).unwrap() > fit.ci95_half_width().unwrap());
        assert_eq!(fit.confidence_half_width(1.0), None);
        assert_eq!(fit.confidence_half_width(f64::NAN), None);
    }

    #[test]
    fn fit_errors() {
        use AnalysisError as E;
        assert!(matches!(fit_order(&[0.1], &[1.0]), Err(E::TooFewPoints { needed: 2, got: 1, .. })));
        assert!(matches!(fit_order(&[0.1, 0.2], &[1.0]), Err(E::LengthMismatch { .. })));
        assert!(matches!(fit_order(&[0.1, 0.2], &[1.0, 0.0]), Err(E::NonPositive { index: 1, .. })));
        assert!(matches!(fit_order(&[0.1, -0.2], &[1.0, 1.0]), Err(E::NonPositive { .. })));
        assert!(matches!(fit_order(&[0.1, 0.2], &[1.0, f64::NAN]), Err(E::NonFinite { .. })));
        assert!(matches!(fit_order(&[0.1, 0.1, 0.1], &[1.0, 2.0, 3.0]), Err(E::Degenerate(_))));
    }

    #[test]
    fn pairwise() {
        let dx = [0.4, 0.2, 0.1, 0.05];
        let err = [1.6, 0.4, 0.1, 0.05];
        let p = pairwise_orders(&dx, &err).unwrap();
        assert_eq!(p.len(), 3);
        assert_relative_eq!(p[0], 2.0, epsilon = 1e-12);
        assert_relative_eq!(p[1], 2.0, epsilon = 1e-12);
        assert_relative_eq!(p[2], 1.0, epsilon = 1e-12);
        assert!(matches!(pairwise_orders(&[0.1, 0.1], &[1.0, 2.0]), Err(AnalysisError::Degenerate(_))));
        assert!(matches!(pairwise_orders(&[0.1], &[1.0]), Err(AnalysisError::TooFewPoints { .. })));
    }

    #[test]
    fn richardson_on_exact_quadratic() {
        let f = |h: f64| 1.0 + 0.5 * h * h;
        let h = [0.1, 0.2, 0.4];
        let g = richardson_three_grids(h, h.map(f)).unwrap();
        assert_relative_eq!(g.extrapolated, 1.0, epsilon = 1e-14);
        assert_relative_eq!(g.observed_order, 2.0, epsilon = 1e-12);
        assert_relative_eq!(g.refinement_ratio, 2.0, epsilon = 1e-15);
        assert_eq!(g.safety_factor, 1.25);
        // GCI_fine = 1.25 * |f1 - f2| / (r^p - 1) = 1.25 * 0.015 / 3.
        assert_relative_eq!(g.gci_fine_absolute, 0.00625, epsilon = 1e-14);
        assert_relative_eq!(g.gci_fine.unwrap(), 0.00625 / 1.005, epsilon = 1e-14);
        assert_relative_eq!(g.gci_coarse.unwrap(), 1.25 * 0.06 / 3.0 / 1.02, epsilon = 1e-14);
        assert_relative_eq!(g.asymptotic_ratio.unwrap(), 1.005 / 1.02, epsilon = 1e-12);
        // The error band contains the exact value.
        assert!((f(0.1) - 1.0).abs() <= g.gci_fine_absolute);
        // Two-grid extrapolation with the known order agrees.
        let e2 = richardson_extrapolate(f(0.1), f(0.2), 2.0, 2.0).unwrap();
        assert_relative_eq!(e2, 1.0, epsilon = 1e-14);
        // Decreasing sequences work too (first-order, from below).
        let g = richardson_three_grids([0.01, 0.02, 0.04], [2.0 - 0.01, 2.0 - 0.02, 2.0 - 0.04]).unwrap();
        assert_relative_eq!(g.observed_order, 1.0, epsilon = 1e-9);
        assert_relative_eq!(g.extrapolated, 2.0, epsilon = 1e-12);
    }

    #[test]
    fn richardson_errors() {
        use AnalysisError as E;
        let h = [0.1, 0.2, 0.4];
        assert!(matches!(richardson_three_grids(h, [1.0, 1.1, 1.05]), Err(E::OscillatoryConvergence { .. })));
        assert!(matches!(richardson_three_grids(h, [1.0, 1.1, 1.15]), Err(E::NotConverging { .. })));
        assert!(matches!(richardson_three_grids(h, [1.0, 1.0, 1.1]), Err(E::Degenerate(_))));
        assert!(matches!(richardson_three_grids([0.4, 0.2, 0.1], [1.0, 1.1, 1.5]), Err(E::InvalidArgument(_))));
        assert!(matches!(richardson_three_grids([0.1, 0.2, 0.5], [1.0, 1.1, 1.5]), Err(E::InvalidArgument(_))));
        assert!(matches!(richardson_three_grids([0.1, 0.2, 0.4], [1.0, f64::INFINITY, 1.5]), Err(E::NonFinite { .. })));
        assert!(richardson_extrapolate(1.0, 1.1, 1.0, 2.0).is_err());
        assert!(richardson_extrapolate(1.0, 1.1, 2.0, 0.0).is_err());
    }
}
