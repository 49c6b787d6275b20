//! Scene files: a TOML description of one simulation — dimension, domain, resolution,
//! kernel, the fluid it starts with and the physics (effects) it calls for.
//!
//! Parsing is strict (`deny_unknown_fields`, tagged enums) and every value is validated
//! before anything runs; an error names the key (`resolution.dx`, `fluid.blocks[1].max[0]`)
//! and says what is allowed. An effect the scene does not declare is absent: it is not a
//! coefficient set to zero, and the solver builds no stage for it.
//!
//! ```toml
//! name = "periodic box"
//! dimension = 2
//! kernel = "cubic_spline"
//!
//! [domain]
//! min = [0.0, 0.0]
//! max = [1.0, 1.0]
//! periodic = [true, true]
//!
//! [resolution]
//! dx = 0.02
//! h_over_dx = 1.3
//!
//! [fluid]
//! density = 1000.0
//! blocks = [{ shape = "box", min = [0.0, 0.0], max = [1.0, 1.0] }]
//!
//! [physics]
//! viscosity = 0.01          # kinematic [m²/s]; omit for an inviscid scene
//! body_force = [0.0, -9.81] # [m/s²]; omit for none
//! ```

use crate::domain::{Domain, Vector};
use crate::kernel::{Kernel, KernelKind};
use crate::lattice;
use crate::particles::{Kind, ParticleInit, Particles};
use serde::{Deserialize, Serialize};
use std::path::Path;
use thiserror::Error;

/// Why a scene was rejected.
#[derive(Debug, Error)]
pub enum SceneError {
    #[error("cannot read scene file {path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("malformed scene{}: {message}", location(.path))]
    Parse { path: Option<String>, message: String },
    #[error("scene key `{key}`: {message}")]
    Invalid { key: String, message: String },
}

fn location(path: &Option<String>) -> String {
    path.as_ref().map(|p| format!(" {p}")).unwrap_or_default()
}

fn invalid(key: impl Into<String>, message: impl Into<String>) -> SceneError {
    SceneError::Invalid { key: key.into(), message: message.into() }
}

/// A whole scene, as read from TOML.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// A human-readable name.
    #[serde(default)]
    pub name: Option<String>,
    /// 2 or 3.
    pub dimension: usize,
    /// The smoothing kernel (default: the paper's cubic spline).
    #[serde(default = "default_kernel")]
    pub kernel: KernelKind,
    pub domain: DomainSpec,
    pub resolution: Resolution,
    pub fluid: FluidSpec,
    /// The effects the scene calls for; absent ones are not simulated.
    #[serde(default)]
    pub physics: Physics,
}

fn default_kernel() -> KernelKind {
    KernelKind::CubicSpline
}

/// The computational box [m].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    pub min: Vec<f64>,
    pub max: Vec<f64>,
    /// One flag per axis (default: none periodic).
    #[serde(default)]
    pub periodic: Option<Vec<bool>>,
}

/// Particle spacing and smoothing length.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Resolution {
    /// Initial particle spacing Δx [m].
    pub dx: f64,
    /// Smoothing length over spacing, `h/Δx` (default 1.3).
    #[serde(default = "default_h_over_dx")]
    pub h_over_dx: f64,
}

fn default_h_over_dx() -> f64 {
    1.3
}

/// The fluid: rest density and the regions it fills at t = 0.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Rest density ρ0 [kg/m³].
    pub density: f64,
    pub blocks: Vec<Block>,
}

/// A region filled with particles on a cell-centred lattice of spacing Δx.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum Block {
    /// An axis-aligned box `[min, max)` [m].
    Box { min: Vec<f64>, max: Vec<f64> },
}

/// The effects a scene declares.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Physics {
    /// Kinematic viscosity ν [m²/s]; absent for an inviscid fluid.
    #[serde(default)]
    pub viscosity: Option<f64>,
    /// A uniform body force per unit mass F [m/s²]; absent for none.
    #[serde(default)]
    pub body_force: Option<Vec<f64>>,
}

/// What a scene builds: the box, the kernel and the initial particles.
#[derive(Debug, Clone)]
pub struct Setup<const D: usize> {
    pub domain: Domain<D>,
    pub kernel: Kernel<D>,
    pub particles: Particles<D>,
}

impl Scene {
    /// Parses and validates a scene from TOML text.
    pub fn from_toml(text: &str) -> Result<Self, SceneError> {
        Self::parse(text, None)
    }

    /// Reads, parses and validates a scene file.
    pub fn from_file(path: &Path) -> Result<Self, SceneError> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| SceneError::Io { path: path.display().to_string(), source })?;
        Self::parse(&text, Some(path.display().to_string()))
    }

    fn parse(text: &str, path: Option<String>) -> Result<Self, SceneError> {
        let scene: Scene =
            toml::from_str(text).map_err(|e| SceneError::Parse { path, message: e.to_string() })?;
        scene.validate()?;
        Ok(scene)
    }

    /// Checks every value and combination; the first problem found is returned.
    pub fn validate(&self) -> Result<(), SceneError> {
        let dim = self.dimension;
        if dim != 2 && dim != 3 {
            return Err(invalid("dimension", format!("must be 2 or 3, got {dim}")));
        }
        let vector = |key: &str, values: &[f64]| -> Result<(), SceneError> {
            if values.len() != dim {
                return Err(invalid(key, format!("needs {dim} components (dimension = {dim}), got {}", values.len())));
            }
            if let Some(a) = values.iter().position(|v| !v.is_finite()) {
                return Err(invalid(format!("{key}[{a}]"), format!("must be finite, got {}", values[a])));
            }
            Ok(())
        };
        vector("domain.min", &self.domain.min)?;
        vector("domain.max", &self.domain.max)?;
        for a in 0..dim {
            if self.domain.max[a] <= self.domain.min[a] {
                return Err(invalid(
                    format!("domain.max[{a}]"),
                    format!("must be greater than domain.min[{a}] = {}, got {}", self.domain.min[a], self.domain.max[a]),
                ));
            }
        }
        if let Some(periodic) = &self.domain.periodic {
            if periodic.len() != dim {
                return Err(invalid("domain.periodic", format!("needs {dim} flags, got {}", periodic.len())));
            }
        }

        let Resolution { dx, h_over_dx } = self.resolution;
        let shortest = (0..dim).map(|a| self.domain.max[a] - self.domain.min[a]).fold(f64::INFINITY, f64::min);
        if !(dx.is_finite() && dx > 0.0) {
            return Err(invalid("resolution.dx", format!("must be positive, got {dx}")));
        }
        if dx > shortest {
            return Err(invalid("resolution.dx", format!("{dx} is larger than the shortest domain edge {shortest}")));
        }
        let min_ratio = self.kernel.min_h_over_dx();
        if !(h_over_dx.is_finite() && h_over_dx >= min_ratio) {
            return Err(invalid(
                "resolution.h_over_dx",
                format!("must be at least {min_ratio:.4} for the {} kernel, got {h_over_dx}", self.kernel.name()),
            ));
        }
        let support = self.kernel.support_over_h() * h_over_dx * dx;
        for (a, &periodic) in self.periodic().iter().enumerate() {
            let length = self.domain.max[a] - self.domain.min[a];
            if periodic && length < 3.0 * support {
                return Err(invalid(
                    format!("domain.periodic[{a}]"),
                    format!("a periodic axis must be at least 3 kernel supports long ({:.4} m), got {length}", 3.0 * support),
                ));
            }
        }

        if !(self.fluid.density.is_finite() && self.fluid.density > 0.0) {
            return Err(invalid("fluid.density", format!("must be positive, got {}", self.fluid.density)));
        }
        if self.fluid.blocks.is_empty() {
            return Err(invalid("fluid.blocks", "needs at least one block"));
        }
        for (b, block) in self.fluid.blocks.iter().enumerate() {
            let Block::Box { min, max } = block;
            let key = format!("fluid.blocks[{b}]");
            vector(&format!("{key}.min"), min)?;
            vector(&format!("{key}.max"), max)?;
            for a in 0..dim {
                if max[a] <= min[a] {
                    return Err(invalid(format!("{key}.max[{a}]"), format!("must be greater than min[{a}] = {}", min[a])));
                }
                let (lo, hi) = (self.domain.min[a], self.domain.max[a]);
                for (end, value) in [("min", min[a]), ("max", max[a])] {
                    if value < lo || value > hi {
                        return Err(invalid(
                            format!("{key}.{end}[{a}]"),
                            format!("{value} is outside the domain [{lo}, {hi}] on axis {a}"),
                        ));
                    }
                }
            }
        }

        if let Some(nu) = self.physics.viscosity {
            if !(nu.is_finite() && nu > 0.0) {
                return Err(invalid("physics.viscosity", format!("must be positive, got {nu}; omit the key for an inviscid fluid")));
            }
        }
        if let Some(force) = &self.physics.body_force {
            vector("physics.body_force", force)?;
            if force.iter().all(|&f| f == 0.0) {
                return Err(invalid("physics.body_force", "is zero; omit the key for no body force"));
            }
        }
        Ok(())
    }

    /// The periodic flags, one per axis.
    pub fn periodic(&self) -> Vec<bool> {
        self.domain.periodic.clone().unwrap_or_else(|| vec![false; self.dimension])
    }

    /// Smoothing length h [m].
    pub fn h(&self) -> f64 {
        self.resolution.h_over_dx * self.resolution.dx
    }

    /// Builds the box, kernel and initial fluid particles in `D` dimensions
    /// (`D` must equal `dimension`).
    pub fn build<const D: usize>(&self) -> Result<Setup<D>, SceneError> {
        if D != self.dimension {
            return Err(invalid("dimension", format!("scene is {}D but was built as {D}D", self.dimension)));
        }
        let to_vector = |v: &[f64]| Vector::<D>::from_iterator(v.iter().copied());
        let periodic = self.periodic();
        let domain = Domain::new(
            to_vector(&self.domain.min),
            to_vector(&self.domain.max),
            std::array::from_fn(|a| periodic[a]),
        )
        .map_err(|e| invalid("domain", e.to_string()))?;
        let kernel = Kernel::new(self.kernel, self.h()).map_err(|e| invalid("resolution", e.to_string()))?;
        let dx = self.resolution.dx;
        let rho0 = self.fluid.density;
        let mass = rho0 * dx.powi(D as i32);
        let mut particles = Particles::new();
        for (b, block) in self.fluid.blocks.iter().enumerate() {
            let Block::Box { min, max } = block;
            let points = lattice::regular(&to_vector(min), &to_vector(max), dx);
            if points.is_empty() {
                return Err(invalid(format!("fluid.blocks[{b}]"), format!("holds no particle at dx = {dx}")));
            }
            for position in points {
                let init = ParticleInit { position, velocity: Vector::<D>::zeros(), mass, density: rho0, pressure: 0.0 };
                particles.push(Kind::Fluid, init).map_err(|e| invalid(format!("fluid.blocks[{b}]"), e.to_string()))?;
            }
        }
        Ok(Setup { domain, kernel, particles })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
        dimension = 2
        [domain]
        min = [0.0, 0.0]
        max = [1.0, 1.0]
        periodic = [true, true]
        [resolution]
        dx = 0.05
        [fluid]
        density = 1000.0
        blocks = [{ shape = "box", min = [0.0, 0.0], max = [1.0, 1.0] }]
    "#;

    fn error_of(text: &str) -> String {
        Scene::from_toml(text).unwrap_err().to_string()
    }

    #[test]
    fn good_scene_builds_its_particles() {
        let scene = Scene::from_toml(GOOD).unwrap();
        assert_eq!(scene.kernel, KernelKind::CubicSpline);
        assert_eq!(scene.resolution.h_over_dx, 1.3);
        assert!(scene.physics.viscosity.is_none());
        let setup = scene.build::<2>().unwrap();
        assert_eq!(setup.particles.count(Kind::Fluid), 400);
        assert!((setup.particles.mass[0] - 1000.0 * 0.05 * 0.05).abs() < 1e-12);
        assert!(scene.build::<3>().is_err());
    }

    #[test]
    fn unknown_key_is_named() {
        let e = error_of(&GOOD.replace("dx = 0.05", "dx = 0.05\nspacing = 2"));
        assert!(e.contains("unknown field `spacing`"), "{e}");
    }

    #[test]
    fn impossible_values_name_their_key() {
        let cases = [
            (GOOD.replace("dx = 0.05", "dx = -0.05"), "resolution.dx"),
            (GOOD.replace("dx = 0.05", "dx = 0.05\nh_over_dx = 0.5"), "resolution.h_over_dx"),
            (GOOD.replace("max = [1.0, 1.0]\n", "max = [1.0, 1.0, 1.0]\n"), "domain.max"),
            (GOOD.replace("max = [1.0, 1.0] }", "max = [1.0, 1.5] }"), "fluid.blocks[0].max[1]"),
            (GOOD.replace("density = 1000.0", "density = 0.0"), "fluid.density"),
            (GOOD.replace("dimension = 2", "dimension = 4"), "dimension"),
            (GOOD.replace("dx = 0.05", "dx = 0.2"), "domain.periodic[0]"),
            (format!("{GOOD}\n[physics]\nviscosity = 0.0"), "physics.viscosity"),
            (format!("{GOOD}\n[physics]\nbody_force = [0.0]"), "physics.body_force"),
        ];
        for (text, key) in cases {
            let e = error_of(&text);
            assert!(e.contains(&format!("`{key}`")), "expected key {key} in: {e}");
        }
    }

    #[test]
    fn malformed_toml_and_unknown_enum_are_errors() {
        assert!(error_of("dimension = ").contains("malformed scene"));
        let e = error_of(&format!("kernel = \"spline9\"\n{GOOD}"));
        assert!(e.contains("unknown variant `spline9`"), "{e}");
        let e = error_of(&GOOD.replace("shape = \"box\"", "shape = \"cone\""));
        assert!(e.contains("cone"), "{e}");
    }
}
