//! The manufactured solution of the PPE: `p = sin(πx) sin(πy)` on the unit square with
//! Dirichlet values on a layer of particles outside it. The direct solve reproduces `p` to the
//! operator's truncation error, converges when `h/Δx` grows, repeated Jacobi sweeps converge to
//! the direct solution, and the Jacobi iteration's spectral radius approaches 1 as `1 − c Δx²`.

use exisph::verification::{DirichletPpe, DirichletPpeCase, MmsError};
use exisph::KernelKind;
use exisph_analysis::convergence::fit_order;

fn problem(cells: usize, h_over_dx: f64) -> DirichletPpe<2> {
    let case = DirichletPpeCase { kernel: KernelKind::CubicSpline, dx: 1.0 / cells as f64, h_over_dx };
    DirichletPpe::<2>::new(&case).unwrap()
}

#[test]
fn the_direct_solve_reproduces_the_pressure_to_the_operators_truncation_error() {
    // At fixed h/Δx Morris' Laplacian carries a lattice error of about 1% (cubic spline,
    // h/Δx = 1.3) that does not fall with Δx; the solve error must follow the operator's.
    for cells in [10, 20, 40] {
        let mut mms = problem(cells, 1.3);
        let truncation = mms.truncation_error().unwrap();
        let solution = mms.solve_direct().unwrap();
        let residual = mms.relative_residual(&solution).unwrap();
        assert!(residual < 1e-10, "Δx = 1/{cells}: direct residual {residual:e}");
        let (l2, linf) = mms.relative_error(&solution);
        let ratio = l2 / truncation;
        assert!(
            (0.9..1.4).contains(&ratio),
            "Δx = 1/{cells}: solve error {l2:e} vs truncation error {truncation:e} (ratio {ratio})"
        );
        assert!(l2 < 0.025 && linf < 0.025, "Δx = 1/{cells}: errors L2 {l2:e}, L∞ {linf:e}");
    }
}

#[test]
fn with_h_growing_as_the_root_of_dx_the_solve_error_falls_at_first_order() {
    // h ∝ Δx^½ (h/Δx = 1.3 at Δx = 1/10): the kernel's O(h²) error falls as Δx and the lattice
    // error faster. Measured 2.20e-2, 8.99e-3, 4.07e-3 at Δx = 1/20, 1/40, 1/80 (order 1.2).
    let cells = [20, 40, 80];
    let mut dx = Vec::new();
    let mut errors = Vec::new();
    for n in cells {
        let h_over_dx = 1.3 * (n as f64 / 10.0).sqrt();
        let mut mms = problem(n, h_over_dx);
        let solution = mms.solve_direct().unwrap();
        dx.push(1.0 / n as f64);
        errors.push(mms.relative_error(&solution).0);
    }
    let fit = fit_order(&dx, &errors).unwrap();
    assert!((0.8..1.6).contains(&fit.order), "order {} from errors {errors:?}", fit.order);
    assert!(errors.windows(2).all(|e| e[1] < e[0]), "errors {errors:?} must fall");
}

#[test]
fn jacobi_sweeps_converge_to_the_direct_solution() {
    let mut mms = problem(20, 1.3);
    let direct = mms.solve_direct().unwrap();
    let spectrum = mms.jacobi_spectrum(1e-3, 100_000).unwrap();
    // ρ^k ≤ 1e-13 of the initial error.
    let sweeps = (13.0 * std::f64::consts::LN_10 / (1.0 - spectrum.radius)).ceil() as usize;
    let (jacobi, run) = mms.jacobi(sweeps).unwrap();
    let difference = jacobi.iter().zip(&direct).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt()
        / direct.iter().map(|a| a * a).sum::<f64>().sqrt();
    assert!(difference < 1e-10, "{sweeps} sweeps are {difference:e} (relative) from the direct solution");
    assert!(run.relative_residual < 1e-10, "{run:?}");
}

#[test]
fn the_jacobi_spectral_radius_approaches_one_as_dx_squared() {
    // Measured (1 − ρ)/Δx² = 6.16, 6.93, 7.35 at Δx = 1/10, 1/20, 1/40 (7.56 at 1/80): the
    // slowest error mode, the smooth one, loses a fraction ≈ 2π²/W ∝ Δx² per sweep.
    let mut last = 0.0;
    for cells in [10, 20, 40] {
        let dx = 1.0 / cells as f64;
        let mms = problem(cells, 1.3);
        let spectrum = mms.jacobi_spectrum(1e-3, 100_000).unwrap();
        let rho = spectrum.radius;
        assert!(rho < 1.0 && rho > last, "Δx = 1/{cells}: ρ = {rho} (coarser: {last})");
        assert_eq!(rho, spectrum.largest, "the smooth mode sets the radius: {spectrum:?}");
        assert!(spectrum.smallest > -0.5, "{spectrum:?}");
        let scaled = (1.0 - rho) / (dx * dx);
        assert!((5.0..9.0).contains(&scaled), "Δx = 1/{cells}: (1 − ρ)/Δx² = {scaled}");
        // The continuum estimate 1 − ρ ≈ 2π²/W (W the mean Jacobi denominator).
        let estimate = 2.0 * std::f64::consts::PI.powi(2) / mms.mean_sweep_diagonal();
        assert!(((1.0 - rho) / estimate - 1.0).abs() < 0.25, "1 − ρ = {} vs 2π²/W = {estimate}", 1.0 - rho);
        // Sweeps from zero contract the residual at the same rate.
        let (_, run) = mms.jacobi((3.0 / (1.0 - rho)) as usize).unwrap();
        assert!(
            ((1.0 - run.contraction) / (1.0 - rho) - 1.0).abs() < 0.02,
            "Δx = 1/{cells}: observed contraction {} vs ρ = {rho}",
            run.contraction
        );
        last = rho;
    }
}

#[test]
fn a_spacing_that_does_not_tile_the_box_is_an_error() {
    let case = DirichletPpeCase { kernel: KernelKind::CubicSpline, dx: 0.03, h_over_dx: 1.3 };
    match DirichletPpe::<2>::new(&case) {
        Err(e @ MmsError::NotAligned { .. }) => assert!(e.to_string().contains("0.03"), "{e}"),
        other => panic!("expected NotAligned, got {other:?}"),
    }
    let case = DirichletPpeCase { kernel: KernelKind::CubicSpline, dx: 0.1, h_over_dx: -1.0 };
    assert!(DirichletPpe::<2>::new(&case).is_err());
}
