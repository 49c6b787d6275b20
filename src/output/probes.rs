//! Probes: velocity and pressure sampled at points and along lines by Shepard-normalised
//! SPH interpolation,
//!
//! `f(x) = Σ_j f_j W(|x − x_j|) V_j / Σ_j W(|x − x_j|) V_j`,
//!
//! over the fluid and ghost particles (ghosts complete the support near walls), with the
//! minimum-image displacement on periodic axes. The denominator `Σ_j W V_j` is reported
//! as `weight`: about 1 inside the fluid, smaller near a free surface, and 0 for a probe
//! with no particle in its support (then the values are NaN: a probe in air, not an
//! error).
//!
//! Each probe appends to its own CSV file in a directory, created with its header when the
//! [`ProbeSet`] is built and flushed after every sample, so the files stay readable if a
//! run stops early:
//!
//! - a point probe, `<name>.csv`: `time,x,y[,z],u,v[,w],p,weight,support_count`, one row
//!   per sample;
//! - a line probe, `<name>.csv`: `time,s,x,y[,z],u,v[,w],p,weight,support_count`, `points`
//!   rows per sample, `s` being the distance from `from` along the line.
//!
//! Sampling is a brute-force loop over the particles for each probe point (probes run at an
//! output interval, not every step), parallel over the probe points.

use super::{create_dir, io_error, OutputError};
use crate::config::Probe;
use crate::domain::{Domain, Vector};
use crate::kernel::Kernel;
use crate::particles::{Kind, Particles};
use rayon::prelude::*;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// The interpolated state at one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeSample<const D: usize> {
    /// Where it was sampled [m].
    pub position: Vector<D>,
    /// Velocity [m/s] (NaN when `support_count == 0`).
    pub velocity: Vector<D>,
    /// Pressure [Pa] (NaN when `support_count == 0`).
    pub pressure: f64,
    /// The Shepard denominator `Σ_j W_j V_j` (dimensionless).
    pub weight: f64,
    /// Number of particles within the kernel support.
    pub support_count: usize,
}

/// One point of a line profile.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineSample<const D: usize> {
    /// Distance from the line's start [m].
    pub s: f64,
    /// Where it was sampled [m].
    pub position: Vector<D>,
    /// Velocity [m/s] (NaN when `support_count == 0`).
    pub velocity: Vector<D>,
    /// Pressure [Pa] (NaN when `support_count == 0`).
    pub pressure: f64,
    /// The Shepard denominator `Σ_j W_j V_j` (dimensionless).
    pub weight: f64,
    /// Number of particles within the kernel support.
    pub support_count: usize,
}

impl<const D: usize> LineSample<D> {
    fn new(s: f64, sample: ProbeSample<D>) -> Self {
        let ProbeSample { position, velocity, pressure, weight, support_count } = sample;
        Self { s, position, velocity, pressure, weight, support_count }
    }
}

/// Shepard-normalised SPH interpolation of velocity and pressure at `x` over the fluid
/// and ghost particles.
pub fn interpolate<const D: usize>(
    x: &Vector<D>,
    particles: &Particles<D>,
    domain: &Domain<D>,
    kernel: &Kernel<D>,
) -> ProbeSample<D> {
    let wrapped = domain.wrap(x);
    let support = kernel.support();
    let mut weight = 0.0;
    let mut velocity = Vector::<D>::zeros();
    let mut pressure = 0.0;
    let mut support_count = 0;
    for j in particles.range(Kind::Fluid).chain(particles.range(Kind::Ghost)) {
        let r = domain.displacement(&wrapped, &particles.position[j]).norm();
        if r < support {
            let w = kernel.value(r) * particles.volume[j];
            weight += w;
            velocity += particles.velocity[j] * w;
            pressure += particles.pressure[j] * w;
            support_count += 1;
        }
    }
    if support_count == 0 || weight <= 0.0 {
        return ProbeSample {
            position: *x,
            velocity: Vector::<D>::repeat(f64::NAN),
            pressure: f64::NAN,
            weight: 0.0,
            support_count,
        };
    }
    ProbeSample { position: *x, velocity: velocity / weight, pressure: pressure / weight, weight, support_count }
}

/// What a probe samples.
#[derive(Debug, Clone)]
enum Shape {
    Point,
    /// The distance along the line of each of its points [m].
    Line {
        s: Vec<f64>,
    },
}

#[derive(Debug)]
struct ProbeFile<const D: usize> {
    name: String,
    shape: Shape,
    /// This probe's points are `points[first..first + count]` of the set.
    first: usize,
    count: usize,
    path: PathBuf,
    writer: BufWriter<File>,
    last: Vec<LineSample<D>>,
}

/// The probes of a scene, each with its CSV file.
#[derive(Debug)]
pub struct ProbeSet<const D: usize> {
    dir: PathBuf,
    probes: Vec<ProbeFile<D>>,
    /// Every probe point, probe after probe.
    points: Vec<Vector<D>>,
    last_time: Option<f64>,
}

fn csv_header(dim: usize, line: bool) -> String {
    let mut columns = vec!["time"];
    if line {
        columns.push("s");
    }
    columns.extend(&["x", "y", "z"][..dim]);
    columns.extend(&["u", "v", "w"][..dim]);
    columns.extend(["p", "weight", "support_count"]);
    columns.join(",")
}

impl<const D: usize> ProbeSet<D> {
    /// Builds the probes and creates `dir` and one CSV file per probe in it, with its header
    /// (an existing file of that name is replaced).
    pub fn new(probes: &[Probe], dir: &Path) -> Result<Self, OutputError> {
        let mut set = Self { dir: dir.to_path_buf(), probes: Vec::new(), points: Vec::new(), last_time: None };
        if !probes.is_empty() {
            create_dir(dir)?;
        }
        for probe in probes {
            let name = probe.name();
            let path = dir.join(format!("{name}.csv"));
            let fail = |message: String| OutputError::Probe { name: name.to_string(), path: path.clone(), message };
            if !(1..=3).contains(&D) {
                return Err(fail(format!("probes are sampled in 1 to 3 dimensions, not {D}")));
            }
            if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
                return Err(fail(format!("the name must be a non-empty file-name-safe word, got {name:?}")));
            }
            if set.probes.iter().any(|p| p.name == name) {
                return Err(fail("the name is used by another probe".to_string()));
            }
            let vector = |key: &str, values: &[f64]| -> Result<Vector<D>, OutputError> {
                if values.len() != D {
                    return Err(fail(format!("`{key}` needs {D} components, got {}", values.len())));
                }
                if values.iter().any(|v| !v.is_finite()) {
                    return Err(fail(format!("`{key}` must be finite, got {values:?}")));
                }
                Ok(Vector::<D>::from_column_slice(values))
            };
            let first = set.points.len();
            let shape = match probe {
                Probe::Point { position, .. } => {
                    set.points.push(vector("position", position)?);
                    Shape::Point
                }
                Probe::Line { from, to, points, .. } => {
                    let (from, to) = (vector("from", from)?, vector("to", to)?);
                    if *points < 2 {
                        return Err(fail(format!("a line needs at least 2 points, got {points}")));
                    }
                    let length = (to - from).norm();
                    let mut s = Vec::with_capacity(*points);
                    for k in 0..*points {
                        let t = k as f64 / (*points - 1) as f64;
                        set.points.push(from + (to - from) * t);
                        s.push(length * t);
                    }
                    Shape::Line { s }
                }
            };
            let count = set.points.len() - first;
            let file = File::create(&path).map_err(io_error(&path, "create"))?;
            let mut writer = BufWriter::new(file);
            writeln!(writer, "{}", csv_header(D, matches!(shape, Shape::Line { .. })))
                .and_then(|()| writer.flush())
                .map_err(io_error(&path, "write the header of"))?;
            set.probes.push(ProbeFile { name: name.to_string(), shape, first, count, path, writer, last: Vec::new() });
        }
        Ok(set)
    }

    /// The directory holding the CSV files.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Number of probes.
    pub fn len(&self) -> usize {
        self.probes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.probes.is_empty()
    }

    /// The probe names, in scene order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.probes.iter().map(|p| p.name.as_str())
    }

    /// The CSV file of probe `name`.
    pub fn csv_path(&self, name: &str) -> Option<&Path> {
        self.find(name).map(|p| p.path.as_path())
    }

    /// The time of the last sample, if any.
    pub fn last_time(&self) -> Option<f64> {
        self.last_time
    }

    /// The last sample of point probe `name` (`None` for an unknown name, a line probe, or
    /// before the first sample).
    pub fn last_point(&self, name: &str) -> Option<ProbeSample<D>> {
        let probe = self.find(name)?;
        match probe.shape {
            Shape::Point => probe.last.first().map(|l| ProbeSample {
                position: l.position,
                velocity: l.velocity,
                pressure: l.pressure,
                weight: l.weight,
                support_count: l.support_count,
            }),
            Shape::Line { .. } => None,
        }
    }

    /// The last profile of line probe `name` (`None` for an unknown name, a point probe, or
    /// before the first sample).
    pub fn last_line(&self, name: &str) -> Option<&[LineSample<D>]> {
        let probe = self.find(name)?;
        match probe.shape {
            Shape::Line { .. } if !probe.last.is_empty() => Some(&probe.last),
            _ => None,
        }
    }

    fn find(&self, name: &str) -> Option<&ProbeFile<D>> {
        self.probes.iter().find(|p| p.name == name)
    }

    /// Samples every probe at simulated time `time` [s], appends the rows to the CSV files
    /// (flushed) and keeps the values for [`last_point`](Self::last_point) and
    /// [`last_line`](Self::last_line).
    pub fn sample(
        &mut self,
        time: f64,
        particles: &Particles<D>,
        domain: &Domain<D>,
        kernel: &Kernel<D>,
    ) -> Result<(), OutputError> {
        let samples: Vec<ProbeSample<D>> =
            self.points.par_iter().map(|x| interpolate(x, particles, domain, kernel)).collect();
        self.last_time = Some(time);
        for probe in &mut self.probes {
            let mine = &samples[probe.first..probe.first + probe.count];
            probe.last = match &probe.shape {
                Shape::Point => vec![LineSample::new(0.0, mine[0])],
                Shape::Line { s } => s.iter().zip(mine).map(|(&s, &sample)| LineSample::new(s, sample)).collect(),
            };
            let line = matches!(probe.shape, Shape::Line { .. });
            let mut row = String::new();
            for l in &probe.last {
                row.push_str(&time.to_string());
                if line {
                    row.push_str(&format!(",{}", l.s));
                }
                for value in l.position.iter().chain(l.velocity.iter()) {
                    row.push_str(&format!(",{value}"));
                }
                row.push_str(&format!(",{},{},{}\n", l.pressure, l.weight, l.support_count));
            }
            probe
                .writer
                .write_all(row.as_bytes())
                .and_then(|()| probe.writer.flush())
                .map_err(io_error(&probe.path, "append to"))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::KernelKind;
    use crate::lattice;
    use crate::output::test_dir;
    use crate::particles::ParticleInit;

    /// A 2D lattice of spacing `dx` filling `[0, 1] × [0, 0.5]` with `p = 2x + 1` and
    /// `u = (y, −x)`.
    fn linear_field(dx: f64) -> (Particles<2>, Domain<2>, Kernel<2>) {
        let domain = Domain::new(Vector::<2>::zeros(), Vector::<2>::new(1.0, 1.0), [false; 2]).unwrap();
        let kernel = Kernel::new(KernelKind::CubicSpline, 1.3 * dx).unwrap();
        let mut particles = Particles::new();
        for position in lattice::regular(&Vector::<2>::zeros(), &Vector::<2>::new(1.0, 0.5), dx) {
            let init = ParticleInit {
                position,
                velocity: Vector::<2>::new(position[1], -position[0]),
                mass: 1000.0 * dx * dx,
                density: 1000.0,
                pressure: 2.0 * position[0] + 1.0,
            };
            particles.push(Kind::Fluid, init).unwrap();
        }
        (particles, domain, kernel)
    }

    fn probes() -> Vec<Probe> {
        vec![
            Probe::Point { name: "inside".into(), position: vec![0.437, 0.25] },
            Probe::Point { name: "air".into(), position: vec![0.5, 0.9] },
            Probe::Line { name: "vertical".into(), from: vec![0.3, 0.1], to: vec![0.3, 0.9], points: 5 },
        ]
    }

    #[test]
    fn linear_field_is_interpolated_and_air_is_nan() {
        let dir = test_dir::unique("probes");
        let (particles, domain, kernel) = linear_field(0.02);
        let mut set = ProbeSet::<2>::new(&probes(), &dir).unwrap();
        assert!(set.last_point("inside").is_none());
        set.sample(0.5, &particles, &domain, &kernel).unwrap();

        let inside = set.last_point("inside").unwrap();
        assert!((inside.pressure - (2.0 * 0.437 + 1.0)).abs() < 1e-3, "{inside:?}");
        assert!((inside.velocity[0] - 0.25).abs() < 1e-3 && (inside.velocity[1] + 0.437).abs() < 1e-3);
        assert!((inside.weight - 1.0).abs() < 0.05, "{inside:?}");
        assert!(inside.support_count > 10);

        let air = set.last_point("air").unwrap();
        assert!(air.pressure.is_nan() && air.velocity.iter().all(|v| v.is_nan()));
        assert_eq!((air.weight, air.support_count), (0.0, 0));

        let line = set.last_line("vertical").unwrap();
        assert_eq!(line.len(), 5);
        let s: Vec<f64> = line.iter().map(|l| l.s).collect();
        assert_eq!(s, [0.0, 0.2, 0.4, 0.6000000000000001, 0.8]);
        assert!((line[1].pressure - 1.6).abs() < 1e-3, "{:?}", line[1]);
        assert_eq!(line[4].support_count, 0);
        assert!(set.last_line("inside").is_none() && set.last_point("vertical").is_none());
        assert_eq!(set.last_time(), Some(0.5));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn csv_files_have_headers_and_grow_by_one_sample() {
        let dir = test_dir::unique("probes-csv");
        let (particles, domain, kernel) = linear_field(0.05);
        let mut set = ProbeSet::<2>::new(&probes(), &dir).unwrap();
        let read = |name: &str| std::fs::read_to_string(dir.join(format!("{name}.csv"))).unwrap();
        assert_eq!(read("inside"), "time,x,y,u,v,p,weight,support_count\n");
        assert_eq!(read("vertical"), "time,s,x,y,u,v,p,weight,support_count\n");

        set.sample(0.0, &particles, &domain, &kernel).unwrap();
        set.sample(0.125, &particles, &domain, &kernel).unwrap();
        let inside = read("inside");
        let rows: Vec<&str> = inside.lines().collect();
        assert_eq!(rows.len(), 3);
        assert!(rows[2].starts_with("0.125,0.437,0.25,"), "{}", rows[2]);
        assert_eq!(rows[1].split(',').count(), 8);
        assert!(read("air").lines().nth(1).unwrap().ends_with(",NaN,NaN,NaN,0,0"), "{}", read("air"));
        let vertical = read("vertical");
        assert_eq!(vertical.lines().count(), 1 + 2 * 5);
        assert!(vertical.lines().nth(7).unwrap().starts_with("0.125,0.2,0.3,0.30000000000000004,"), "{vertical}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn periodic_axes_use_the_minimum_image_and_3d_has_z_columns() {
        let dir = test_dir::unique("probes-3d");
        let dx = 0.1;
        let domain = Domain::new(Vector::<3>::zeros(), Vector::<3>::repeat(1.0), [true; 3]).unwrap();
        let kernel = Kernel::new(KernelKind::WendlandC2, 1.3 * dx).unwrap();
        let mut particles = Particles::<3>::new();
        for position in lattice::regular(&Vector::<3>::zeros(), &Vector::<3>::repeat(1.0), dx) {
            let init = ParticleInit {
                position,
                velocity: Vector::<3>::new(1.0, 2.0, 3.0),
                mass: dx * dx * dx,
                density: 1.0,
                pressure: 7.0,
            };
            particles.push(Kind::Fluid, init).unwrap();
        }
        let probes = vec![Probe::Point { name: "corner".into(), position: vec![1.0, 0.0, 1.0] }];
        let mut set = ProbeSet::<3>::new(&probes, &dir).unwrap();
        set.sample(1.0, &particles, &domain, &kernel).unwrap();
        let corner = set.last_point("corner").unwrap();
        assert!((corner.pressure - 7.0).abs() < 1e-12, "{corner:?}");
        assert!((corner.velocity - Vector::<3>::new(1.0, 2.0, 3.0)).norm() < 1e-12);
        // The full support is found across the periodic faces.
        assert!((corner.weight - 1.0).abs() < 0.05, "{corner:?}");
        let csv = std::fs::read_to_string(set.csv_path("corner").unwrap()).unwrap();
        assert!(csv.starts_with("time,x,y,z,u,v,w,p,weight,support_count\n1,1,0,1,"), "{csv}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn bad_probes_are_errors_naming_the_probe() {
        let dir = test_dir::unique("probes-bad");
        let wrong_dim = vec![Probe::Point { name: "a".into(), position: vec![0.0, 0.0, 0.0] }];
        let err = ProbeSet::<2>::new(&wrong_dim, &dir).unwrap_err();
        assert!(err.to_string().contains("probe `a`") && err.to_string().contains("2 components"), "{err}");
        let short = vec![Probe::Line { name: "l".into(), from: vec![0.0, 0.0], to: vec![1.0, 0.0], points: 1 }];
        assert!(ProbeSet::<2>::new(&short, &dir).is_err());
        let twice = vec![
            Probe::Point { name: "a".into(), position: vec![0.0, 0.0] },
            Probe::Point { name: "a".into(), position: vec![0.0, 0.0] },
        ];
        assert!(ProbeSet::<2>::new(&twice, &dir).is_err());
        let unsafe_name = vec![Probe::Point { name: "../x".into(), position: vec![0.0, 0.0] }];
        assert!(ProbeSet::<2>::new(&unsafe_name, &dir).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
