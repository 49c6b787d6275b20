//! Validation of a whole scene: every value and every combination, each error naming its key.

use super::*;
use crate::expression::Expression;

/// Where a scene's fluid comes from, as validation sees it: its `fluid.blocks`, or particles
/// made in code ([`crate::simulation::Simulation::from_particles`]) of total volume `volume`
/// [m^D], which then decides whether the fluid fills the domain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FluidSource {
    Blocks,
    Particles { volume: f64 },
}

impl Scene {
    /// Checks every value and combination; the first problem found is returned.
    pub fn validate(&self) -> Result<(), SceneError> {
        self.validate_for(FluidSource::Blocks)
    }

    /// [`validate`](Self::validate) for a fluid from `source`.
    pub fn validate_for(&self, source: FluidSource) -> Result<(), SceneError> {
        let dim = self.dimension;
        if dim != 2 && dim != 3 {
            return Err(invalid("dimension", format!("must be 2 or 3, got {dim}")));
        }
        self.check_vector("domain.min", &self.domain.min)?;
        self.check_vector("domain.max", &self.domain.max)?;
        for a in 0..dim {
            if self.domain.max[a] <= self.domain.min[a] {
                return Err(invalid(
                    format!("domain.max[{a}]"),
                    format!(
                        "must be greater than domain.min[{a}] = {}, got {}",
                        self.domain.min[a], self.domain.max[a]
                    ),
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
        // The neighbour search covers the support plus its skin, and needs every periodic axis
        // to be at least 3 such radii long (`NeighbourError::PeriodicTooShort`).
        let search_radius = (1.0 + crate::world::SKIN_FRACTION) * self.kernel.support_over_h() * h_over_dx * dx;
        for (a, &periodic) in self.periodic().iter().enumerate() {
            let length = self.domain.max[a] - self.domain.min[a];
            if periodic && length < 3.0 * search_radius {
                return Err(invalid(
                    format!("domain.periodic[{a}]"),
                    format!(
                        "a periodic axis must be at least 3 neighbour-search radii (kernel support + skin) long \
                         ({:.4e} m), got {length}",
                        3.0 * search_radius
                    ),
                ));
            }
        }

        if !(self.fluid.density.is_finite() && self.fluid.density > 0.0) {
            return Err(invalid("fluid.density", format!("must be positive, got {}", self.fluid.density)));
        }
        // A scene without blocks is one for particles made in code: whether its fluid fills the
        // domain is known only with them, so the checks that need it wait for them.
        let source = match source {
            FluidSource::Blocks if self.fluid.blocks.is_empty() => None,
            source => Some(source),
        };
        if matches!(source, Some(FluidSource::Particles { .. })) && !self.fluid.blocks.is_empty() {
            return Err(invalid(
                "fluid.blocks",
                "must be empty (`blocks = []`) when the fluid is given as particles made in code",
            ));
        }
        for (b, block) in self.fluid.blocks.iter().enumerate() {
            let key = format!("fluid.blocks[{b}]");
            self.validate_block(&key, block)?;
            let (lo_block, hi_block) = block.bounds(dim).map_err(|e| invalid(key.clone(), e.to_string()))?;
            for a in 0..dim {
                let (lo, hi) = (self.domain.min[a], self.domain.max[a]);
                if let Block::Box { min, max } = block {
                    for (end, value) in [("min", min[a]), ("max", max[a])] {
                        if value < lo || value > hi {
                            return Err(invalid(
                                format!("{key}.{end}[{a}]"),
                                format!("{value} is outside the domain [{lo}, {hi}] on axis {a}"),
                            ));
                        }
                    }
                }
                if lo_block[a] < lo || hi_block[a] > hi {
                    return Err(invalid(
                        key,
                        format!(
                            "reaches [{}, {}] on axis {a}, outside the domain [{lo}, {hi}]",
                            lo_block[a], hi_block[a]
                        ),
                    ));
                }
            }
        }

        if let Some(nu) = self.physics.viscosity {
            if !(nu.is_finite() && nu > 0.0) {
                return Err(invalid(
                    "physics.viscosity",
                    format!("must be positive, got {nu}; omit the key for an inviscid fluid"),
                ));
            }
        }
        if self.physics.viscous_laplacian != LaplacianForm::Morris {
            if self.physics.viscosity.is_none() {
                return Err(invalid("physics.viscous_laplacian", "needs physics.viscosity"));
            }
            if matches!(self.scheme, SchemeSpec::Wcsph(_)) {
                return Err(invalid(
                    "physics.viscous_laplacian",
                    "is implemented for the ISPH schemes only (scheme.kind = \"wcsph\" has its own viscous term)",
                ));
            }
        }
        if let Some(components) = &self.physics.body_force_of_t {
            let key = "physics.body_force_of_t";
            if self.physics.body_force.is_some() {
                return Err(invalid(key, "replaces physics.body_force: give one of them"));
            }
            if components.len() != dim {
                return Err(invalid(
                    key,
                    format!("needs {dim} expressions (dimension = {dim}), got {}", components.len()),
                ));
            }
            let parsed =
                Expression::parse_each(components, &["t"]).map_err(|(a, e)| invalid(format!("{key}[{a}]"), e))?;
            for (a, expression) in parsed.iter().enumerate() {
                expression.eval(&[0.0]).map_err(|e| invalid(format!("{key}[{a}]"), format!("at t = 0: {e}")))?;
            }
        }
        if let Some(force) = &self.physics.body_force {
            self.check_vector("physics.body_force", force)?;
            if force.iter().all(|&f| f == 0.0) {
                return Err(invalid("physics.body_force", "is zero; omit the key for no body force"));
            }
        }
        self.validate_initial_state()?;
        self.validate_walls()?;
        self.validate_free_surface(source)?;
        self.validate_numerics(source)?;
        let layer = search_radius;
        for (k, body) in self.bodies.iter().enumerate() {
            self.validate_body(body, k, layer)?;
        }
        if let Some(zone) = &self.damping_zone {
            self.validate_damping_zone(zone)?;
        }
        self.validate_output()
    }

    /// One block's own values (its extent against the domain is checked by the caller).
    fn validate_block(&self, key: &str, block: &Block) -> Result<(), SceneError> {
        let dim = self.dimension;
        let only_in = |shape: &str, wanted: usize| {
            if dim == wanted {
                Ok(())
            } else {
                Err(invalid(key, format!("a {shape} is a {wanted}D block, and the scene has dimension = {dim}")))
            }
        };
        match block {
            Block::Box { min, max } => {
                self.check_vector(&format!("{key}.min"), min)?;
                self.check_vector(&format!("{key}.max"), max)?;
                if let Some(a) = (0..dim).find(|&a| max[a] <= min[a]) {
                    return Err(invalid(
                        format!("{key}.max[{a}]"),
                        format!("must be greater than min[{a}] = {}", min[a]),
                    ));
                }
            }
            Block::Disc { centre, radius } | Block::Sphere { centre, radius } => {
                let shape = if matches!(block, Block::Disc { .. }) { "disc" } else { "sphere" };
                only_in(shape, if shape == "disc" { 2 } else { 3 })?;
                self.check_vector(&format!("{key}.centre"), centre)?;
                positive(&format!("{key}.radius"), *radius)?;
            }
            Block::Cylinder { from, to, radius } => {
                only_in("cylinder", 3)?;
                self.check_vector(&format!("{key}.from"), from)?;
                self.check_vector(&format!("{key}.to"), to)?;
                positive(&format!("{key}.radius"), *radius)?;
                if from == to {
                    return Err(invalid(format!("{key}.to"), "must differ from `from` (the axis has no length)"));
                }
            }
            Block::Polygon { vertices } => {
                only_in("polygon", 2)?;
                self.check_polygon(&format!("{key}.vertices"), vertices)?;
            }
            Block::Stl { file, scale, offset } => {
                only_in("stl", 3)?;
                self.check_stl(key, file, *scale, offset)?;
            }
            Block::Difference { of, minus } => {
                self.validate_block(&format!("{key}.of"), of)?;
                if minus.is_empty() {
                    return Err(invalid(format!("{key}.minus"), "needs at least one block"));
                }
                for (m, block) in minus.iter().enumerate() {
                    self.validate_block(&format!("{key}.minus[{m}]"), block)?;
                }
            }
        }
        Ok(())
    }

    /// An STL mesh at `key`: a positive scale, a finite offset, and a file that reads and
    /// bounds a solid ([`crate::geometry::stl`]; its error names `key.file`).
    fn check_stl(&self, key: &str, file: &Path, scale: f64, offset: &[f64]) -> Result<(), SceneError> {
        if !(scale.is_finite() && scale > 0.0) {
            return Err(invalid(format!("{key}.scale"), format!("must be positive, got {scale}")));
        }
        if !offset.is_empty() {
            self.check_vector(&format!("{key}.offset"), offset)?;
        }
        crate::geometry::stl::read::<3>(file, scale, offset)
            .map(|_| ())
            .map_err(|e| invalid(format!("{key}.file"), format!("{}: {e}", file.display())))
    }

    /// A polygon's `vertices` (the key `key`): at least 3, each a finite point, the polygon
    /// simple and of non-zero area.
    fn check_polygon(&self, key: &str, vertices: &[Vec<f64>]) -> Result<(), SceneError> {
        if vertices.len() < 3 {
            return Err(invalid(key, format!("needs at least 3 vertices, got {}", vertices.len())));
        }
        for (k, vertex) in vertices.iter().enumerate() {
            self.check_vector(&format!("{key}[{k}]"), vertex)?;
        }
        let points: Vec<_> = vertices.iter().map(|v| nalgebra::Vector2::new(v[0], v[1])).collect();
        if let Some((e, f)) = crate::geometry::polygon_self_intersection(&points) {
            return Err(invalid(
                key,
                format!("cross themselves: the edge from vertex {e} meets the edge from vertex {f}"),
            ));
        }
        if crate::geometry::polygon_area(&points) == 0.0 {
            return Err(invalid(key, "enclose no area"));
        }
        Ok(())
    }

    fn validate_initial_state(&self) -> Result<(), SceneError> {
        match &self.fluid.initial_velocity {
            InitialVelocity::Rest => {}
            InitialVelocity::Uniform { velocity } => self.check_vector("fluid.initial_velocity.velocity", velocity)?,
            InitialVelocity::TaylorGreen { amplitude } => {
                if self.dimension != 2 {
                    return Err(invalid("fluid.initial_velocity", "taylor_green is a 2D field"));
                }
                if !(amplitude.is_finite() && *amplitude > 0.0) {
                    return Err(invalid(
                        "fluid.initial_velocity.amplitude",
                        format!("must be positive, got {amplitude}"),
                    ));
                }
            }
            InitialVelocity::Expression { u } => {
                if u.len() != self.dimension {
                    return Err(invalid(
                        "fluid.initial_velocity.u",
                        format!("needs {0} expressions (dimension = {0}), got {1}", self.dimension, u.len()),
                    ));
                }
                Expression::parse_each(u, self.position_variables())
                    .map_err(|(a, e)| invalid(format!("fluid.initial_velocity.u[{a}]"), e))?;
            }
        }
        match &self.fluid.initial_pressure {
            InitialPressure::Zero => {}
            InitialPressure::Hydrostatic { reference } => {
                self.check_vector("fluid.initial_pressure.reference", reference)?;
                if self.body_force_at_start().is_none() {
                    return Err(invalid("fluid.initial_pressure", "hydrostatic needs physics.body_force"));
                }
            }
            InitialPressure::Expression { p } => {
                Expression::parse(p, self.position_variables()).map_err(|e| invalid("fluid.initial_pressure.p", e))?;
            }
            InitialPressure::TaylorGreen => {
                if !matches!(self.fluid.initial_velocity, InitialVelocity::TaylorGreen { .. }) {
                    return Err(invalid(
                        "fluid.initial_pressure",
                        "taylor_green needs the taylor_green initial velocity",
                    ));
                }
            }
        }
        Ok(())
    }

    fn validate_walls(&self) -> Result<(), SceneError> {
        let periodic = self.periodic();
        for (axis, _, wall, key) in self.walls.faces() {
            if axis >= self.dimension {
                return Err(invalid(key, format!("there is no axis {axis} in a {}D scene", self.dimension)));
            }
            if periodic[axis] {
                return Err(invalid(
                    key,
                    format!("axis {axis} is periodic (domain.periodic[{axis}]): it cannot have a wall"),
                ));
            }
            if let Some(velocity) = &wall.velocity {
                let vkey = format!("{key}.velocity");
                self.check_vector(&vkey, velocity)?;
                if velocity[axis] != 0.0 {
                    return Err(invalid(
                        format!("{vkey}[{axis}]"),
                        format!(
                            "a moving wall slides along itself: the normal component must be 0, got {}",
                            velocity[axis]
                        ),
                    ));
                }
                if self.walls.ghosts == WallGhosts::Fixed && velocity.iter().any(|&c| c != 0.0) {
                    return Err(invalid(
                        vkey,
                        "fixed wall ghosts (walls.ghosts = \"fixed\") hold walls at rest only: a moving wall \
                         needs walls.ghosts = \"mirror\"",
                    ));
                }
            }
        }
        if self.walls.ghosts == WallGhosts::Fixed {
            if let SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig { solver, .. }) = &self.scheme {
                if !matches!(solver, PpeSolver::BiCgStab { .. }) {
                    return Err(invalid(
                        "scheme.solver",
                        "fixed wall ghosts (walls.ghosts = \"fixed\") interpolate their pressure from the fluid: \
                         the PPE matrix is then not symmetric, so conjugate gradient and Cholesky do not apply; \
                         use solver = { kind = \"bicgstab\" }",
                    ));
                }
            }
        }
        Ok(())
    }

    /// The faces that are neither periodic nor a wall, by their `walls.` key.
    pub fn open_faces(&self) -> Vec<&'static str> {
        let periodic = self.periodic();
        let walled: Vec<&str> = self.walls.faces().iter().map(|(_, _, _, key)| *key).collect();
        FACE_KEYS[..2 * self.dimension]
            .iter()
            .enumerate()
            .filter(|(f, key)| !periodic[f / 2] && !walled.contains(key))
            .map(|(_, key)| *key)
            .collect()
    }

    /// Whether the fluid blocks fill the domain (sum of their volumes; blocks do not overlap, and
    /// a difference's volume is exact when what it removes lies inside it).
    pub fn fluid_fills_domain(&self) -> bool {
        self.fluid_fills_domain_for(FluidSource::Blocks)
    }

    fn fluid_fills_domain_for(&self, source: FluidSource) -> bool {
        let volume = |min: &[f64], max: &[f64]| min.iter().zip(max).map(|(lo, hi)| hi - lo).product::<f64>();
        let fluid: f64 = match source {
            FluidSource::Blocks => self
                .fluid
                .blocks
                .iter()
                .map(|block| match self.dimension {
                    2 => block.solid::<2>().map_or(0.0, |s| s.volume()),
                    _ => block.solid::<3>().map_or(0.0, |s| s.volume()),
                })
                .sum(),
            FluidSource::Particles { volume } => volume,
        };
        fluid >= (1.0 - 1e-9) * volume(&self.domain.min, &self.domain.max)
    }

    /// Whether the scene has a free surface: an open face, or fluid that leaves part of the
    /// domain empty.
    pub fn has_free_surface(&self) -> bool {
        self.has_free_surface_for(FluidSource::Blocks)
    }

    fn has_free_surface_for(&self, source: FluidSource) -> bool {
        !self.open_faces().is_empty() || !self.fluid_fills_domain_for(source)
    }

    /// The `kind` of a weakly-compressible scheme (density by the continuity equation, no
    /// PPE), `None` for an ISPH scheme.
    fn weakly_compressible_kind(&self) -> Option<&'static str> {
        match self.scheme {
            SchemeSpec::Wcsph(_) => Some("wcsph"),
            SchemeSpec::RiemannSph(_) => Some("riemann_sph"),
            SchemeSpec::ExplicitIsph(_) | SchemeSpec::SemiImplicitIsph(_) => None,
        }
    }

    /// A weakly-compressible scheme's `scheme.sound_speed` and `scheme.tait_exponent`, and the
    /// ISPH options it does not take.
    fn validate_equation_of_state(&self, sound_speed: Option<f64>, tait_exponent: f64) -> Result<(), SceneError> {
        if let Some(c0) = sound_speed {
            positive("scheme.sound_speed", c0)?;
        }
        if !(tait_exponent.is_finite() && tait_exponent >= 1.0) {
            return Err(invalid("scheme.tait_exponent", format!("must be at least 1, got {tait_exponent}")));
        }
        if self.stabilisation.xsph_eps.is_some() {
            return Err(invalid(
                "stabilisation.xsph_eps",
                format!(
                    "is implemented for the ISPH schemes only, not for {}",
                    self.weakly_compressible_kind().unwrap_or_default()
                ),
            ));
        }
        Ok(())
    }

    fn validate_free_surface(&self, source: Option<FluidSource>) -> Result<(), SceneError> {
        let Some(source) = source else { return Ok(()) };
        let open = self.open_faces();
        let compressible = self.weakly_compressible_kind();
        let isph = compressible.is_none();
        match (&self.free_surface, self.has_free_surface_for(source)) {
            (Some(_), false) => {
                return Err(invalid(
                    "free_surface",
                    "the fluid fills a domain whose faces are all walls or periodic: there is no free surface; \
                     remove the section",
                ))
            }
            (Some(_), true) if !isph => {
                return Err(invalid(
                    "free_surface",
                    format!(
                        "{} treats the free surface intrinsically (the density deficit of the continuity \
                         equation): remove the section",
                        compressible.unwrap_or_default()
                    ),
                ))
            }
            (None, true) if isph => {
                let why = if open.is_empty() {
                    "the fluid blocks leave part of the domain empty".to_string()
                } else {
                    format!(
                        "the domain has open faces ({})",
                        open.iter().map(|k| k.trim_start_matches("walls.")).collect::<Vec<_>>().join(", ")
                    )
                };
                return Err(invalid(
                    "free_surface",
                    format!(
                        "{why}: an ISPH scene must declare its free surface, e.g. \
                         [free_surface] detector = {{ kind = \"marrone\" }}"
                    ),
                ));
            }
            _ => {}
        }
        let Some(free_surface) = &self.free_surface else { return Ok(()) };
        let key = "free_surface.detector";
        match free_surface.detector {
            FreeSurfaceDetector::Density { threshold } => {
                if !(threshold > 0.0 && threshold < 1.0) {
                    return Err(invalid(format!("{key}.threshold"), format!("must be in (0, 1), got {threshold}")));
                }
            }
            FreeSurfaceDetector::PositionDivergence { threshold: Some(threshold) } => {
                let dim = self.dimension as f64;
                if !(threshold > 0.0 && threshold < dim) {
                    return Err(invalid(
                        format!("{key}.threshold"),
                        format!("must be in (0, {dim}) (∇·r = {dim} inside the fluid), got {threshold}"),
                    ));
                }
            }
            FreeSurfaceDetector::Marrone { isolated_below, interior_above, compressed_above } => {
                if compressed_above.is_nan() || compressed_above <= 0.0 {
                    return Err(invalid(
                        format!("{key}.compressed_above"),
                        format!(
                            "must be positive (the Shepard sum is 1 in a full neighbourhood; inf switches the \
                             veto off), got {compressed_above}"
                        ),
                    ));
                }
                if !(isolated_below > 0.0 && isolated_below < interior_above && interior_above <= 1.0) {
                    return Err(invalid(
                        format!("{key}.interior_above"),
                        format!(
                            "needs 0 < isolated_below < interior_above ≤ 1 (λ = 1 inside the fluid), got \
                             isolated_below = {isolated_below}, interior_above = {interior_above}"
                        ),
                    ));
                }
            }
            FreeSurfaceDetector::PositionDivergence { threshold: None } | FreeSurfaceDetector::Intrinsic => {}
        }
        if matches!(self.scheme, SchemeSpec::SemiImplicitIsph(_))
            && free_surface.detector == FreeSurfaceDetector::Intrinsic
        {
            return Err(invalid(
                key,
                "the semi-implicit scheme needs detected surface particles for its Dirichlet condition: \
                 intrinsic is the explicit scheme's treatment",
            ));
        }
        Ok(())
    }

    fn validate_numerics(&self, source: Option<FluidSource>) -> Result<(), SceneError> {
        if let Some(eps) = self.stabilisation.xsph_eps {
            if !(eps.is_finite() && eps > 0.0 && eps <= 1.0) {
                return Err(invalid(
                    "stabilisation.xsph_eps",
                    format!("must be in (0, 1], got {eps}; omit it for no XSPH"),
                ));
            }
        }
        if let Some(p) = self.stabilisation.background_pressure {
            positive("stabilisation.background_pressure", p)?;
        }
        if let Some(a) = self.stabilisation.shifting {
            positive("stabilisation.shifting", a)?;
            let surface = source.is_some_and(|source| self.has_free_surface_for(source));
            if let Some(kind) = self.weakly_compressible_kind().filter(|_| surface) {
                return Err(invalid(
                    "stabilisation.shifting",
                    format!(
                        "with scheme.kind = \"{kind}\" shifts across the free surface: {kind} has no surface \
                         detection to keep the shift tangential there, so the surface particles are pushed out and \
                         the fluid swells (the 3D dam break at A = 2 brings water to P1 0.08 s early, at 93–317 kPa \
                         with wcsph); omit it"
                    ),
                ));
            }
        }
        if self.stabilisation.shift_correction.is_some() {
            if self.stabilisation.shifting.is_none() {
                return Err(invalid("stabilisation.shift_correction", "needs stabilisation.shifting"));
            }
            if let Some(kind) = self.weakly_compressible_kind() {
                return Err(invalid(
                    "stabilisation.shift_correction",
                    format!(
                        "is implemented for the ISPH schemes only (scheme.kind = \"{kind}\" shifts positions only)"
                    ),
                ));
            }
        }
        if self.stabilisation.pressure_gradient != PressureGradientForm::Symmetric {
            if let Some(kind) = self.weakly_compressible_kind() {
                return Err(invalid(
                    "stabilisation.pressure_gradient",
                    format!(
                        "is implemented for the ISPH schemes only (scheme.kind = \"{kind}\" uses the symmetric form)"
                    ),
                ));
            }
            if self.stabilisation.pressure_gradient == PressureGradientForm::Difference
                && self.stabilisation.background_pressure.is_some()
            {
                return Err(invalid(
                    "stabilisation.background_pressure",
                    "cancels in stabilisation.pressure_gradient = \"difference\"; omit it",
                ));
            }
        }
        match &self.scheme {
            SchemeSpec::ExplicitIsph(ExplicitIsphConfig { jacobi_sweeps, density_relaxation }) => {
                if *jacobi_sweeps == 0 {
                    return Err(invalid("scheme.jacobi_sweeps", "must be at least 1"));
                }
                if let Some(gamma) = *density_relaxation {
                    if !(gamma > 0.0 && gamma <= 1.0) {
                        return Err(invalid(
                            "scheme.density_relaxation",
                            format!("must be in (0, 1] (1 is the full density-invariance source), got {gamma}"),
                        ));
                    }
                    if matches!(self.free_surface, Some(FreeSurface { detector: FreeSurfaceDetector::Intrinsic })) {
                        return Err(invalid(
                            "scheme.density_relaxation",
                            "does not go with free_surface.detector = \"intrinsic\": in the tank at rest the pair \
                             oscillated (0.1 √(gH) at γ = 0.001), and the intrinsic treatment does not compact \
                             the column without it",
                        ));
                    }
                }
            }
            SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig { solver, .. }) => match *solver {
                PpeSolver::ConjugateGradient { tolerance, max_iterations }
                | PpeSolver::BiCgStab { tolerance, max_iterations } => {
                    if !(tolerance > 0.0 && tolerance < 1.0) {
                        return Err(invalid(
                            "scheme.solver.tolerance",
                            format!("must be in (0, 1) (a relative residual), got {tolerance}"),
                        ));
                    }
                    if max_iterations == 0 {
                        return Err(invalid("scheme.solver.max_iterations", "must be at least 1"));
                    }
                }
                PpeSolver::Direct => {}
            },
            SchemeSpec::Wcsph(WcsphConfig {
                sound_speed,
                tait_exponent,
                artificial_viscosity,
                density_diffusion,
                ..
            }) => {
                self.validate_equation_of_state(*sound_speed, *tait_exponent)?;
                if let Some(alpha) = artificial_viscosity {
                    positive("scheme.artificial_viscosity", *alpha)?;
                }
                if let Some(delta) = density_diffusion {
                    positive("scheme.density_diffusion", *delta)?;
                }
            }
            SchemeSpec::RiemannSph(RiemannSphConfig { sound_speed, tait_exponent, .. }) => {
                self.validate_equation_of_state(*sound_speed, *tait_exponent)?;
            }
        }
        let t = &self.time;
        positive("time.end", t.end)?;
        positive("time.cfl", t.cfl)?;
        positive("time.cfl_viscous", t.cfl_viscous)?;
        positive("time.cfl_force", t.cfl_force)?;
        if let Some(dt) = t.dt {
            positive("time.dt", dt)?;
        }
        if let Some(v) = t.velocity_floor {
            positive("time.velocity_floor", v)?;
        }
        positive("guards.kinetic_energy_factor", self.guards.kinetic_energy_factor)?;
        positive("guards.speed_factor", self.guards.speed_factor)?;
        let floor = self.guards.dt_floor_fraction;
        if !(floor > 0.0 && floor < 1.0) {
            return Err(invalid("guards.dt_floor_fraction", format!("must be in (0, 1), got {floor}")));
        }
        Ok(())
    }

    fn validate_output(&self) -> Result<(), SceneError> {
        for (key, value) in [
            ("output.snapshot_interval", self.output.snapshot_interval),
            ("output.probe_interval", self.output.probe_interval),
            ("output.checkpoint_interval", self.output.checkpoint_interval),
        ] {
            if let Some(v) = value {
                if !(v.is_finite() && v > 0.0) {
                    return Err(invalid(key, format!("must be positive, got {v}")));
                }
            }
        }
        let inside = |key: String, x: &[f64]| -> Result<(), SceneError> {
            self.check_vector(&key, x)?;
            for (a, &value) in x.iter().enumerate() {
                let (lo, hi) = (self.domain.min[a], self.domain.max[a]);
                if value < lo || value > hi {
                    return Err(invalid(format!("{key}[{a}]"), format!("{value} is outside the domain [{lo}, {hi}]")));
                }
            }
            Ok(())
        };
        let mut names = std::collections::HashSet::new();
        for (k, probe) in self.output.probes.iter().enumerate() {
            let key = format!("output.probes[{k}]");
            let name = probe.name();
            if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-') {
                return Err(invalid(
                    format!("{key}.name"),
                    format!("must be a non-empty file-name-safe word, got {name:?}"),
                ));
            }
            if !names.insert(name.to_string()) {
                return Err(invalid(format!("{key}.name"), format!("{name:?} is used by another probe")));
            }
            match probe {
                Probe::Point { position, .. } => inside(format!("{key}.position"), position)?,
                Probe::Line { from, to, points, .. } => {
                    inside(format!("{key}.from"), from)?;
                    inside(format!("{key}.to"), to)?;
                    if *points < 2 {
                        return Err(invalid(format!("{key}.points"), format!("needs at least 2, got {points}")));
                    }
                }
            }
        }
        Ok(())
    }

    /// Checks body `k` against the scene: shape and dimension; a ball's positive radius larger
    /// than the ghost layer `layer` [m], and the ball with its layer inside the domain, off
    /// every wall; a box's extent; each body off the other bodies. Errors name
    /// `bodies[k].<key>`.
    fn validate_body(&self, body: &BodySpec, k: usize, layer: f64) -> Result<(), SceneError> {
        let key = format!("bodies[{k}]");
        match body {
            BodySpec::Circle { centre, radius, .. } | BodySpec::Sphere { centre, radius, .. } => {
                self.validate_ball(body, &key, centre, *radius, layer)?
            }
            BodySpec::Box { min, max, .. } => self.validate_box(&key, min, max, layer)?,
            BodySpec::Polygon { vertices, .. } => self.validate_polygon_body(&key, vertices, layer)?,
            BodySpec::Stl { file, scale, offset, .. } => self.validate_stl_body(&key, file, *scale, offset, layer)?,
        }
        let (centre, radius) = body.bounding_ball();
        for (other, earlier) in self.bodies.iter().enumerate().take(k) {
            let (c, r) = earlier.bounding_ball();
            let distance = centre.iter().zip(&c).map(|(a, b)| (a - b) * (a - b)).sum::<f64>().sqrt();
            if distance < radius + r + 2.0 * layer {
                return Err(invalid(
                    key,
                    format!("body {k} and body {other} come closer than 2 ghost layers: ghosts of two bodies do not combine"),
                ));
            }
        }
        Ok(())
    }

    fn validate_ball(
        &self,
        body: &BodySpec,
        key: &str,
        centre: &[f64],
        radius: f64,
        layer: f64,
    ) -> Result<(), SceneError> {
        let needs = match body {
            BodySpec::Sphere { .. } => 3,
            _ => 2,
        };
        if self.dimension != needs {
            return Err(invalid(
                format!("{key}.shape"),
                format!("a {} is a {needs}D body, the scene is {}D", body.name(), self.dimension),
            ));
        }
        self.check_vector(&format!("{key}.centre"), centre)?;
        if !(radius.is_finite() && radius > layer) {
            return Err(invalid(
                format!("{key}.radius"),
                format!(
                    "must be larger than the ghost layer (kernel support + skin, {layer:.4e} m): the mirror across \
                     the surface would pass the centre; got {radius}"
                ),
            ));
        }
        let periodic = self.periodic();
        for a in 0..self.dimension {
            for (end, face) in [("min", self.domain.min[a]), ("max", self.domain.max[a])] {
                // On a periodic axis the body must keep its layer off the seam too (ghosts
                // are not wrapped across it); on a walled or open one off the face.
                if (centre[a] - face).abs() < radius + 2.0 * layer {
                    let what = if periodic[a] { "periodic seam" } else { "face" };
                    return Err(invalid(
                        format!("{key}.centre[{a}]"),
                        format!(
                            "the body and its ghost layers come closer than 2 layers ({:.4e} m) to the domain's {end} \
                             {what} on axis {a}",
                            2.0 * layer
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// A box: inside the domain; each face either on a walled domain face (closed) or two
    /// layers off the domain's faces; at least one open face; along an axis with both faces
    /// open, two layers thick, so that the fixed ghosts of the two faces do not overlap; and
    /// with the semi-implicit scheme, the BiCGStab solver (the fixed ghosts' interpolation makes
    /// the PPE matrix non-symmetric).
    fn validate_box(&self, key: &str, min: &[f64], max: &[f64], layer: f64) -> Result<(), SceneError> {
        self.check_vector(&format!("{key}.min"), min)?;
        self.check_vector(&format!("{key}.max"), max)?;
        self.check_fixed_ghost_solver(key, "box")?;
        let walled =
            |a: usize, is_max: bool| self.walls.faces().iter().any(|&(axis, m, _, _)| axis == a && m == is_max);
        let mut open_faces = 0;
        for a in 0..self.dimension {
            if min[a] >= max[a] {
                return Err(invalid(
                    format!("{key}.max[{a}]"),
                    format!("must exceed min[{a}] = {}; got {}", min[a], max[a]),
                ));
            }
            let (lo, hi) = (self.domain.min[a], self.domain.max[a]);
            let tolerance = 1e-9 * (hi - lo);
            let mut open = [false; 2];
            for (end, is_max, value, face) in [("min", false, min[a], lo), ("max", true, max[a], hi)] {
                let at = format!("{key}.{end}[{a}]");
                if (is_max && value > face + tolerance) || (!is_max && value < face - tolerance) {
                    return Err(invalid(
                        at,
                        format!("the box leaves the domain ({lo} to {hi} on axis {a}); got {value}"),
                    ));
                }
                if (value - face).abs() <= tolerance {
                    if !walled(a, is_max) {
                        return Err(invalid(
                            at,
                            format!("the box reaches the domain's {end} face on axis {a}, which has no wall"),
                        ));
                    }
                } else if (value - face).abs() < 2.0 * layer {
                    return Err(invalid(
                        at,
                        format!(
                            "the box's face comes closer than 2 ghost layers ({:.4e} m) to the domain's {end} face on \
                             axis {a}: stand it on the face or move it off",
                            2.0 * layer
                        ),
                    ));
                } else {
                    open[is_max as usize] = true;
                    open_faces += 1;
                }
            }
            if open == [true, true] && max[a] - min[a] < 2.0 * layer {
                return Err(invalid(
                    format!("{key}.max[{a}]"),
                    format!(
                        "the box is thinner than 2 ghost layers ({:.4e} m) on axis {a}: the fixed ghosts of its two faces \
                         would overlap; got {}",
                        2.0 * layer,
                        max[a] - min[a]
                    ),
                ));
            }
        }
        if open_faces == 0 {
            return Err(invalid(key.to_string(), "every face of the box is on a wall: it holds no fluid boundary"));
        }
        Ok(())
    }

    /// A polygon body: 2D, a simple polygon inside the domain; a vertex on a domain face only on
    /// a walled one, and two ghost layers off every face without a wall (its ghosts are not
    /// wrapped across a seam); at least one edge off the walls; standing on a wall, fixed wall
    /// ghosts; with the semi-implicit scheme, the BiCGStab solver (as for a box).
    fn validate_polygon_body(&self, key: &str, vertices: &[Vec<f64>], layer: f64) -> Result<(), SceneError> {
        if self.dimension != 2 {
            return Err(invalid(
                format!("{key}.shape"),
                format!("a polygon is a 2D body, the scene is {}D", self.dimension),
            ));
        }
        self.check_polygon(&format!("{key}.vertices"), vertices)?;
        self.check_fixed_ghost_solver(key, "polygon")?;
        let walled =
            |a: usize, is_max: bool| self.walls.faces().iter().any(|&(axis, m, _, _)| axis == a && m == is_max);
        // Bit 2 a + is_max set: the vertex lies on that walled face.
        let mut on_wall = vec![0u8; vertices.len()];
        for (k, vertex) in vertices.iter().enumerate() {
            for (a, &value) in vertex.iter().enumerate() {
                let (lo, hi) = (self.domain.min[a], self.domain.max[a]);
                let tolerance = 1e-9 * (hi - lo);
                let at = format!("{key}.vertices[{k}][{a}]");
                if value < lo - tolerance || value > hi + tolerance {
                    return Err(invalid(
                        at,
                        format!("the polygon leaves the domain ({lo} to {hi} on axis {a}); got {}", value),
                    ));
                }
                for (end, is_max, face) in [("min", false, lo), ("max", true, hi)] {
                    let gap = (value - face).abs();
                    if gap <= tolerance && walled(a, is_max) {
                        on_wall[k] |= 1 << (2 * a + is_max as usize);
                    } else if !walled(a, is_max) && gap < 2.0 * layer {
                        return Err(invalid(
                            at,
                            format!(
                                "the polygon comes closer than 2 ghost layers ({:.4e} m) to the domain's {end} face on \
                                 axis {a}, which has no wall",
                                2.0 * layer
                            ),
                        ));
                    }
                }
            }
        }
        let n = vertices.len();
        if (0..n).all(|k| on_wall[k] & on_wall[(k + 1) % n] != 0) {
            return Err(invalid(key.to_string(), "every edge of the polygon is on a wall: it holds no fluid boundary"));
        }
        // Mirror ghosts of a wall are the fluid's images, and there is no fluid over the part of
        // the wall the polygon covers: the hole they leave under its edge set a tank at rest
        // with a beach moving (measured: 0.094 √(gH) against 0.009 without the beach).
        if on_wall.iter().any(|&w| w != 0) && self.walls.ghosts != WallGhosts::Fixed {
            return Err(invalid(
                "walls.ghosts",
                format!(
                    "{key} is a polygon standing on a wall: it needs the walls' fixed ghosts, which continue under \
                     it (ghosts = \"fixed\"); mirror ghosts leave a hole there"
                ),
            ));
        }
        Ok(())
    }

    /// An STL body: 3D, a mesh that bounds a solid ([`Scene::check_stl`]), its bounding box
    /// inside the domain; on a domain face only on a walled one, and then with fixed wall
    /// ghosts; two ghost layers off every face without a wall; with the semi-implicit scheme,
    /// BiCGStab.
    fn validate_stl_body(
        &self,
        key: &str,
        file: &Path,
        scale: f64,
        offset: &[f64],
        layer: f64,
    ) -> Result<(), SceneError> {
        if self.dimension != 3 {
            return Err(invalid(
                format!("{key}.shape"),
                format!("an stl body is 3D, the scene is {}D", self.dimension),
            ));
        }
        self.check_stl(key, file, scale, offset)?;
        self.check_fixed_ghost_solver(key, "stl mesh")?;
        let surface = crate::geometry::stl::read::<3>(file, scale, offset)
            .map_err(|e| invalid(format!("{key}.file"), e.to_string()))?;
        let (min, max) = surface.bounds();
        let walled =
            |a: usize, is_max: bool| self.walls.faces().iter().any(|&(axis, m, _, _)| axis == a && m == is_max);
        let mut on_a_wall = false;
        for a in 0..3 {
            let (lo, hi) = (self.domain.min[a], self.domain.max[a]);
            let tolerance = 1e-9 * (hi - lo);
            for (end, is_max, value, face) in [("min", false, min[a], lo), ("max", true, max[a], hi)] {
                let outside = if is_max { value > face + tolerance } else { value < face - tolerance };
                if outside {
                    return Err(invalid(
                        format!("{key}.file"),
                        format!("the mesh leaves the domain ({lo} to {hi} on axis {a}): its {end} is {value}"),
                    ));
                }
                let gap = (value - face).abs();
                if gap <= tolerance && walled(a, is_max) {
                    on_a_wall = true;
                } else if !walled(a, is_max) && gap < 2.0 * layer {
                    return Err(invalid(
                        format!("{key}.file"),
                        format!(
                            "the mesh comes closer than 2 ghost layers ({:.4e} m) to the domain's {end} face on axis \
                             {a}, which has no wall",
                            2.0 * layer
                        ),
                    ));
                }
            }
        }
        if on_a_wall && self.walls.ghosts != WallGhosts::Fixed {
            return Err(invalid(
                "walls.ghosts",
                format!(
                    "{key} is a mesh standing on a wall: it needs the walls' fixed ghosts, which continue under it \
                     (ghosts = \"fixed\"); mirror ghosts leave a hole there"
                ),
            ));
        }
        Ok(())
    }

    /// With the semi-implicit scheme a body with fixed ghosts (a box, a polygon) needs BiCGStab.
    fn check_fixed_ghost_solver(&self, key: &str, what: &str) -> Result<(), SceneError> {
        if let SchemeSpec::SemiImplicitIsph(SemiImplicitIsphConfig { solver, .. }) = &self.scheme {
            if !matches!(solver, PpeSolver::BiCgStab { .. }) {
                return Err(invalid(
                    "scheme.solver",
                    format!(
                        "{key} is a {what}, whose fixed ghosts interpolate their pressure from the fluid: the PPE \
                         matrix is then not symmetric, so conjugate gradient and Cholesky do not apply; use \
                         solver = {{ kind = \"bicgstab\" }}"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Checks the zone against the scene; errors name `damping_zone.<key>`.
    fn validate_damping_zone(&self, zone: &DampingZoneSpec) -> Result<(), SceneError> {
        self.check_vector("damping_zone.velocity", &zone.velocity)?;
        let axis = zone.axis;
        if axis >= self.dimension {
            return Err(invalid("damping_zone.axis", format!("must be below the dimension {}", self.dimension)));
        }
        if !self.periodic()[axis] {
            return Err(invalid(
                "damping_zone.axis",
                format!("the zone restores the stream of a domain periodic along it: domain.periodic[{axis}] is false"),
            ));
        }
        let (lo, hi) = (self.domain.min[axis], self.domain.max[axis]);
        for (key, value) in [("from", zone.from), ("to", zone.to)] {
            if !(value.is_finite() && value >= lo && value <= hi) {
                return Err(invalid(
                    format!("damping_zone.{key}"),
                    format!("{value} is outside the domain [{lo}, {hi}]"),
                ));
            }
        }
        if zone.to <= zone.from {
            return Err(invalid(
                "damping_zone.to",
                format!("must be greater than from = {}, got {}", zone.from, zone.to),
            ));
        }
        if !(zone.relaxation_time.is_finite() && zone.relaxation_time > 0.0) {
            return Err(invalid(
                "damping_zone.relaxation_time",
                format!("must be positive, got {}", zone.relaxation_time),
            ));
        }
        Ok(())
    }
}

/// An error naming `key` unless `value` is finite and positive.
fn positive(key: &str, value: f64) -> Result<(), SceneError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(key, format!("must be positive, got {value}")))
    }
}
