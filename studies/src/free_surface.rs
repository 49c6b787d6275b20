//! `study free-surface`: the three free-surface detectors against sets whose surface is known.
//!
//! For every ground-truth set of [`cases`] (square, disc, square with a hole, jets one and two
//! particles thick in 2D; cube and sphere in 3D; each on a regular and a perturbed lattice) and
//! every detector (density threshold, position divergence, Marrone), writes to
//! `results/free-surface/`:
//!
//! - `table.csv`, `table.md`: particles, the truth classes (surface, interior, ambiguous), the
//!   precision and recall of the `FREE_SURFACE` flag, the mean and largest normal error over the
//!   flagged surface particles, and the detection time per particle (median of several calls,
//!   neighbour list built beforehand);
//! - `best.csv`, `best.md`: the detector with the highest F1 score `2PR/(P + R)` on each set;
//! - `plots/<dim>d_<shape>_<lattice>_<detector>.{png,svg}`: particles coloured by outcome at the
//!   coarsest resolution (3D: the slice `|z − ½| < ½ Δx`).
//!
//! `--quick` runs one resolution (about 5,000 particles per 2D set, 17³ lattice in 3D); the full
//! study adds 200 particles per unit length in 2D (40,000 in the square) and 50 in 3D (125,000 in
//! the cube).
//!
//! Measured (full study, 2 threads; see `notes.md` for the mechanisms): on regular lattices
//! the three detectors find every particle of the square's and cube's outer layer, the density
//! test with a few second-layer corner particles more (precision 0.995 in 2D, 0.963 in 3D). On
//! perturbed lattices (0.2 Δx) the density test collapses (precision 0.05–0.09 in 2D, 0.3 in
//! 3D) while the position divergence and Marrone keep precision 1; Marrone has the best F1 on
//! the perturbed 2D square, disc and square with hole (1.000, 0.950, 0.988 at 1/Δx = 200), but
//! not on the perturbed sphere (recall 0.902 against the divergence's 0.920 at 1/Δx = 50; 0.923
//! against 0.977 at 17): its misses there are second-layer particles of the lattice staircase,
//! within Δx of the true sphere but covered by an outer particle inside their umbrella, which
//! the scan rejects by construction. Marrone's normals are the most accurate wherever M is
//! well conditioned (mean error 4.1° against 6.2° on the perturbed square); in the jets and drops
//! (set E) it uses the plain colour gradient, since there M⁻¹ amplified λ ≈ 5·10⁻³ into 79° errors
//! at the ends of a perturbed one-particle jet. Cost per
//! particle: 105–430 ns in 2D and 0.9–2.4 µs in 3D; Marrone 1.1–1.5× the divergence in 2D and
//! 1.7–2.3× in 3D (the eigenvalue, the inverse and the scan of the B set).

pub mod cases;

use crate::CommonArgs;
use anyhow::{Context, Result};
use cases::{Case, Outcome, Score, Shape};
use exisph::domain::Vector;
use exisph::particles::Flags;
use exisph_analysis::plot::{scatter_plot, ScatterPlotOptions, XySeries};
use exisph_analysis::table::{Cell, Table};
use std::path::Path;
use std::time::Instant;

/// The 2D shapes and the 3D shapes.
const SHAPES_2D: [Shape; 5] =
    [Shape::Box, Shape::Ball, Shape::BoxWithHole, Shape::Jets { thickness: 1 }, Shape::Jets { thickness: 2 }];
const SHAPES_3D: [Shape; 2] = [Shape::Box, Shape::Ball];

/// Particles per unit length in `dim` dimensions; the first is the pictured one.
fn resolutions(dim: usize, quick: bool) -> Vec<usize> {
    match (dim, quick) {
        (2, true) => vec![70],
        (2, false) => vec![70, 200],
        (_, true) => vec![17],
        (_, false) => vec![17, 50],
    }
}

/// One row of the table.
struct Row {
    dim: usize,
    case: Case,
    detector: &'static str,
    particles: usize,
    score: Score,
    /// Median detection time per particle \[ns\].
    ns_per_particle: f64,
}

/// Colours of [`Outcome::ALL`]: grey, light blue, blue, orange, red.
const OUTCOME_COLOURS: [[u8; 3]; 5] = [[205, 205, 205], [158, 202, 225], [31, 119, 180], [255, 127, 14], [214, 39, 40]];

/// Particles by outcome (2D: all; 3D: the slice `|z − ½| < ½ Δx`), one picture.
fn picture<const D: usize>(set: &cases::Set<D>, flags: &[Flags], detector: &str, dir: &Path) -> Result<()> {
    let mut groups: Vec<XySeries> = Outcome::ALL.iter().map(|o| XySeries::new(o.label(), vec![], vec![])).collect();
    for ((x, truth), &flag) in set.position.iter().zip(&set.truth).zip(flags) {
        if D == 3 && (x[2] - 0.5).abs() >= 0.5 * set.dx {
            continue;
        }
        let k = Outcome::ALL.iter().position(|&o| o == Outcome::of(truth, flag, set.dx)).unwrap_or(0);
        groups[k].x.push(x[0]);
        groups[k].y.push(x[1]);
    }
    let shape = set.case.shape.name(D);
    let slice = if D == 3 { ", slice z = 0.5" } else { "" };
    let title =
        format!("{shape}, {} lattice, 1/Δx = {}: {detector}{slice}", set.case.lattice_name(), set.case.per_unit);
    let options = ScatterPlotOptions::new(title, "x", "y")
        .equal_aspect(true)
        .colors(&OUTCOME_COLOURS)
        .radius(if D == 3 { 5.0 } else { 3.0 })
        .legend(exisph_analysis::plot::LegendPosition::Auto)
        .size(1000, 900);
    let name = format!("{D}d_{shape}_{}_{detector}", set.case.lattice_name());
    scatter_plot(dir, &name, &groups, &options)?;
    Ok(())
}

/// Runs every detector on every case in `D` dimensions.
fn sweep<const D: usize>(quick: bool, shapes: &[Shape], dir: &Path, rows: &mut Vec<Row>) -> Result<()> {
    let repetitions = if quick { 5 } else { 9 };
    let levels = resolutions(D, quick);
    for &shape in shapes {
        for perturbed in [false, true] {
            for (level, &per_unit) in levels.iter().enumerate() {
                let case = Case { shape, perturbed, per_unit };
                let set = cases::build::<D>(case).map_err(anyhow::Error::msg).with_context(|| format!("{case:?}"))?;
                let n = set.position.len();
                let mut flags = vec![Flags::empty(); n];
                let mut normal = vec![Vector::<D>::zeros(); n];
                for mut detector in cases::detectors::<D>(&set.kernel, set.dx) {
                    // The first call sizes the detector's scratch; the timed calls repeat it.
                    cases::detect(&set, detector.as_mut(), &mut flags, &mut normal);
                    let mut seconds: Vec<f64> = (0..repetitions)
                        .map(|_| {
                            let start = Instant::now();
                            cases::detect(&set, detector.as_mut(), &mut flags, &mut normal);
                            start.elapsed().as_secs_f64()
                        })
                        .collect();
                    seconds.sort_by(f64::total_cmp);
                    let score = cases::score(&set, &flags, &normal);
                    if level == 0 {
                        picture(&set, &flags, detector.name(), &dir.join("plots"))?;
                    }
                    rows.push(Row {
                        dim: D,
                        case,
                        detector: detector.name(),
                        particles: n,
                        score,
                        ns_per_particle: 1e9 * seconds[repetitions / 2] / n as f64,
                    });
                }
            }
        }
    }
    Ok(())
}

fn fraction(v: Option<f64>) -> Cell {
    Cell::opt(v, |v| Cell::fixed(v, 3))
}

fn degrees(v: Option<f64>) -> Cell {
    Cell::opt(v, |v| Cell::fixed(v, 1))
}

fn f1(score: &Score) -> Option<f64> {
    match (score.precision, score.recall) {
        (Some(p), Some(r)) if p + r > 0.0 => Some(2.0 * p * r / (p + r)),
        _ => None,
    }
}

fn tables(rows: &[Row], dir: &Path) -> Result<()> {
    let mut table = Table::new([
        "dim",
        "shape",
        "lattice",
        "1/dx",
        "detector",
        "particles",
        "surface",
        "interior",
        "ambiguous",
        "flagged",
        "TP",
        "FP",
        "FN",
        "precision",
        "recall",
        "angle_mean_deg",
        "angle_max_deg",
        "no_normal",
        "ns_per_particle",
    ]);
    for r in rows {
        let s = &r.score;
        table.push_row(vec![
            Cell::Int(r.dim as i64),
            Cell::text(r.case.shape.name(r.dim)),
            Cell::text(r.case.lattice_name()),
            Cell::Int(r.case.per_unit as i64),
            Cell::text(r.detector),
            Cell::Int(r.particles as i64),
            Cell::Int(s.surface as i64),
            Cell::Int(s.interior as i64),
            Cell::Int(s.ambiguous as i64),
            Cell::Int(s.flagged as i64),
            Cell::Int(s.true_positive as i64),
            Cell::Int(s.false_positive as i64),
            Cell::Int(s.false_negative as i64),
            fraction(s.precision),
            fraction(s.recall),
            degrees(s.angle_mean),
            degrees(s.angle_max),
            Cell::Int(s.no_normal as i64),
            Cell::fixed(r.ns_per_particle, 1),
        ])?;
    }
    table.write_csv(dir.join("table.csv"))?;
    table.write_markdown(dir.join("table.md"))?;

    let mut best = Table::new(["dim", "shape", "lattice", "1/dx", "best (F1)", "F1", "runner-up", "runner-up F1"]);
    for group in rows.chunk_by(|a, b| a.dim == b.dim && a.case == b.case) {
        let mut ranked: Vec<(&Row, f64)> = group.iter().map(|r| (r, f1(&r.score).unwrap_or(0.0))).collect();
        ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
        let first = ranked[0];
        // Equal scores (to the three decimals shown) are a tie, not a ranking.
        let tied: Vec<&str> = ranked.iter().filter(|r| (r.1 - first.1).abs() < 5e-4).map(|r| r.0.detector).collect();
        let second = ranked.iter().find(|r| !tied.contains(&r.0.detector)).copied();
        let winner = if tied.len() > 1 { format!("tie: {}", tied.join(", ")) } else { first.0.detector.to_string() };
        best.push_row(vec![
            Cell::Int(first.0.dim as i64),
            Cell::text(first.0.case.shape.name(first.0.dim)),
            Cell::text(first.0.case.lattice_name()),
            Cell::Int(first.0.case.per_unit as i64),
            Cell::Text(winner),
            Cell::fixed(first.1, 3),
            Cell::opt(second, |s| Cell::text(s.0.detector)),
            Cell::opt(second, |s| Cell::fixed(s.1, 3)),
        ])?;
    }
    best.write_csv(dir.join("best.csv"))?;
    best.write_markdown(dir.join("best.md"))?;
    std::fs::write(dir.join("notes.md"), NOTES).with_context(|| format!("writing {}/notes.md", dir.display()))?;
    Ok(())
}

/// `notes.md`: how to read the tables (the mechanisms behind the scores; the numbers are in
/// the tables).
const NOTES: &str = "# Free-surface detectors against known surfaces: notes

- Truth: distance d to the geometric boundary; surface if d < dx, interior if d >= 1.5 dx,
  ambiguous in between (not scored; `flagged, ambiguous band` in the pictures). Precision and
  recall are those of the FREE_SURFACE flag over the scored particles; angles are between the
  detector's normal and the true one over the flagged surface particles where both exist (the
  true normal cancels across a jet one particle thick, so only its ends count there).
- Density threshold (rho* < 0.99 rho_full): a perturbation of 0.2 dx moves rho* by more than 1 %
  throughout the interior, so on perturbed lattices it flags much of the interior (low
  precision). It is a test of the lattice as much as of the surface.
- Marrone on curved lattice surfaces (disc, sphere, hole): its misses are second-layer particles
  of the staircase, within dx of the true circle or sphere (so `surface` by the distance rule)
  but with an outer particle inside their umbrella; the scan rejects them by construction,
  although their eigenvalue (B set) and normal are fine. A truth based on exposure rather than
  distance would not count them. This is what costs Marrone recall on the sphere, where the
  staircase is coarsest relative to the radius.
- Marrone's normal in set E is the plain colour gradient: on a perturbed jet one particle thick
  the smallest eigenvalue of M is small (about 5e-3) and L = M^-1 amplified the transverse
  component by 1/lambda, putting the renormalised normals at the jet ends nearly perpendicular
  to the truth (79 degrees).
- Timing: one detect() call on the whole set, neighbour list built beforehand, median of the
  repetitions, divided by the number of particles; rayon over the machine's threads.
";

pub fn run(args: &CommonArgs) -> Result<()> {
    let dir = args.results.join("free-surface");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let start = Instant::now();
    let mut rows = Vec::new();
    sweep::<2>(args.quick, &SHAPES_2D, &dir, &mut rows)?;
    sweep::<3>(args.quick, &SHAPES_3D, &dir, &mut rows)?;
    tables(&rows, &dir)?;
    println!(
        "free-surface: {} detections on {} threads in {:.1} s; wrote {}",
        rows.len(),
        rayon::current_num_threads(),
        start.elapsed().as_secs_f64(),
        dir.display()
    );
    Ok(())
}
