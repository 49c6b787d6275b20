//! The fully-explicit divergence-free ISPH of section 5 (Barcarolo, Le Touzé & de Vuyst).
//!
//! One step from `(r^n, u^n, p^n)`:
//! 1. prediction `u* = u^n + (ν ∇²u^n + F) Δt` (eq 10) with Morris' Laplacian (eq 7) at `r^n`,
//!    and `r* = r^n + u* Δt` (eq 11);
//! 2. `k` Jacobi sweeps of the PPE at `r*` (eq 19–22), starting from `p^n`:
//!    `p_i ← (B_i + Σ_j A_ij p_j) / Σ_j A_ij` with `A_ij = −2 V_j F_ij ≥ 0` (Morris' Laplacian,
//!    eq 9, written as `∇²p_i = Σ_j A_ij (p_j − p_i)`) and `B_i = −(ρ0/Δt) ∇·u*_i`; `k = 1` is
//!    the paper's scheme. Each sweep is one fused pass over the neighbour list computing
//!    `∇·u*_i`, `Σ_j A_ij` and `Σ_j A_ij p_j` together. With `scheme.density_relaxation` = γ
//!    (not in the paper) the source gains `γ (ρ0 − ρ*_i)/Δt²`, eq 16's density-invariance
//!    term, with the kernel sum `ρ*_i` in the same pass ([`DensityRelaxation`]);
//! 3. correction `u^{n+1} = u* − (Δt/ρ0) ∇p^{n+1}` (eq 12) with the symmetric gradient of eq 8
//!    at `r*`, `Σ_j V_j (p_i + p_j + 2 p_b) ∇W_ij` when a background pressure `p_b` is declared
//!    (or, as the scene chooses, the difference form or Sun et al.'s tensile control,
//!    [`crate::scene::PressureGradientForm`]);
//! 4. if XSPH is declared, `Δu_i` of eq 23 from `u^{n+1}` at `r*`, added either to the
//!    velocity, `u^{n+1} ← u^{n+1} + Δu_i` (the paper's smoothing of the velocities, the
//!    default), or to the advection velocity only (Monaghan's form);
//! 5. `r^{n+1} = r^n + Δt ((u^{n+1} + u^n)/2)` (eq 14), plus `Δt Δu_i` for advection XSPH;
//! 6. if shifting is declared (not in the paper), Lind et al.'s (2012) shift
//!    `δr_i = −A h |u_i| Δt ∇C_i` with `∇C_i = Σ_j V_j ∇W_ij (1 + 0.2 (W_ij/W(Δx))⁴)`, summed at
//!    `r*` in the pressure-gradient pass (no extra pass over the neighbour list), each shift
//!    capped at 0.2 Δx (without the cap the cavity at Re = 1000, Δx = 0.005 lost a particle
//!    through the lid at t = 2.7 s; with it, it ran on past t = 4 s); at a detected free
//!    surface the shift is tangential ([`Shifting::apply`]). With
//!    `stabilisation.shift_correction = "taylor_series"`, a shifted particle's velocity and
//!    pressure take their first-order Taylor values at its new place (as Lind et al. do,
//!    [`Shifting::correct_by_taylor_series`]), one more pass over the neighbour list.
//!
//! Walls are impermeable: a predicted position `r*` or an end-of-step position past a wall is
//! put back at its mirror image with its normal velocity zeroed
//! ([`crate::ghosts::GhostWalls::put_back`]); a predicted position left past a wall would put
//! its ghost on the fluid side (the 2D dam break at Δx = 0.02 with Marrone's detector blew up
//! that way where the surge hits the far wall).
//!
//! Steps 1 and 3–6 are [`Projection::predict`] and [`Projection::correct`], shared with the
//! semi-implicit reference scheme ([`crate::schemes::semi_implicit_isph`]), which differs only in
//! step 2. [`ExplicitIsph::measure_lag`] switches on the Jacobi-lag measurement
//! ([`crate::schemes::jacobi_lag`]): how far step 2's pressure is from the exact solution of its
//! PPE.
//!
//! Units: SI; `ρ0` kg/m³, `p` Pa, `V` m³ (m² in 2D).

use crate::domain::Vector;
use crate::free_surface::SurfaceCondition;
use crate::operators::{PressurePairs, Sph};
use crate::particles::Flags;
use crate::scene::XsphTarget;
use crate::schemes::jacobi_lag::{JacobiLag, JacobiLagError, LagMeter};
use crate::simulation::{SimulationError, World};
use crate::stages::{Stage, StageTimer};
use nalgebra::{Vector3, Vector4};
use rayon::prelude::*;

/// The density-invariance term of the explicit PPE's source (`scheme.density_relaxation`):
/// `γ (ρ0 − ρ*_i)/Δt²`, with `ρ*_i = Σ_j m_j W_ij + m_i W(0)` the summation density at `r*`
/// (eq 16's source, relaxed by γ as in Asai et al. 2012) [kg/(m³ s²)].
#[derive(Debug, Clone, Copy)]
pub struct DensityRelaxation<'a> {
    /// The relaxation factor γ in (0, 1].
    pub factor: f64,
    /// Particle masses, fluid then ghosts [kg] (kg/m in 2D).
    pub mass: &'a [f64],
    /// Only a compression (`ρ* > ρ0`) drives the term: set with a free surface, where the
    /// kernel sums of the particles near the surface are truncated and would read as expansion.
    pub compression_only: bool,
}

impl DensityRelaxation<'_> {
    /// The term's share of the source at `kernel_sum` = `ρ*_i` [kg/(m³ s²)].
    fn source(&self, kernel_sum: f64, rho0: f64, dt: f64) -> f64 {
        let deviation = rho0 - kernel_sum;
        let deviation = if self.compression_only { deviation.min(0.0) } else { deviation };
        self.factor * deviation / (dt * dt)
    }
}

/// One Jacobi sweep of the PPE (eq 22) for the rows of `sph.neighbours`, fused in one pass:
/// `p_i ← (Σ_j A_ij p_j − S_i) / Σ_j A_ij` with `A_ij = −2 V_j F_ij`, the divergence-free source
/// `S_i = (ρ0/Δt) ∇·u_i` and `∇·u_i = Σ_j V_j F_ij (u_j − u_i) · r_ij`; with `density`, `S_i`
/// gains the density-invariance term [`DensityRelaxation`] (the kernel sum in the same pass).
/// A particle with no neighbour (no PPE row) gets zero pressure. Pairs beyond the kernel
/// support (the list's skin) are skipped. At a free surface, `surface` gives the dynamic
/// condition: `p_i = 0` on detected surface particles (no pass over their neighbours), or the
/// intrinsic denominator `max(Σ_j A_ij, A_full)`.
#[allow(clippy::too_many_arguments)]
pub fn jacobi_sweep<const D: usize>(
    sph: &Sph<'_, D>,
    velocity: &[Vector<D>],
    pressure: &[f64],
    rho0: f64,
    dt: f64,
    surface: SurfaceCondition<'_>,
    density: Option<DensityRelaxation<'_>>,
    out: &mut [f64],
) {
    let volume = sph.volume;
    let floor = match surface {
        SurfaceCondition::Intrinsic { full_diagonal } => full_diagonal,
        SurfaceCondition::Closed | SurfaceCondition::Dirichlet(_) => 0.0,
    };
    let self_weight = sph.kernel.value(0.0);
    out[..sph.neighbours.len()].par_iter_mut().enumerate().for_each(|(i, out)| {
        if let SurfaceCondition::Dirichlet(flags) = surface {
            if flags[i].contains(Flags::FREE_SURFACE) {
                *out = 0.0;
                return;
            }
        }
        let u_i = velocity[i];
        // (∇·u_i, Σ_j A_ij, Σ_j A_ij p_j) in one pass, and Σ_j m_j W_ij with the density term.
        let (divergence, sum_a, sum_ap, density_source) = match density {
            None => {
                let sums = sph.sum(i, Vector3::zeros(), |j, r_ij, _, f| {
                    let vf = volume[j] * f;
                    Vector3::new(vf * (velocity[j] - u_i).dot(&r_ij), -2.0 * vf, -2.0 * vf * pressure[j])
                });
                (sums[0], sums[1], sums[2], 0.0)
            }
            Some(relaxation) => {
                let mass = relaxation.mass;
                let sums = sph.sum(i, Vector4::zeros(), |j, r_ij, w, f| {
                    let vf = volume[j] * f;
                    Vector4::new(vf * (velocity[j] - u_i).dot(&r_ij), -2.0 * vf, -2.0 * vf * pressure[j], mass[j] * w)
                });
                let kernel_sum = sums[3] + mass[i] * self_weight;
                (sums[0], sums[1], sums[2], relaxation.source(kernel_sum, rho0, dt))
            }
        };
        let source = rho0 / dt * divergence + density_source;
        *out = if sum_a > 0.0 { (sum_ap - source) / sum_a.max(floor) } else { 0.0 };
    });
}

/// Lind et al.'s particle shifting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shifting {
    /// The coefficient `A` of `δr = −A h |u| Δt ∇C`.
    pub coefficient: f64,
    /// Initial particle spacing Δx [m], for the tensile term `W_ij / W(Δx)`.
    pub dx: f64,
    /// Whether a shifted particle's velocity and pressure take their Taylor values at its new
    /// place ([`Shifting::correct_by_taylor_series`]); ISPH schemes only.
    pub taylor_correction: bool,
}

impl Shifting {
    /// The largest shift of one step, as a fraction of Δx.
    pub const MAX_SHIFT: f64 = 0.2;

    /// Applies `δr_i = −A h |u_i| Δt ∇C_i` (`h_dt` = `h Δt` [m s]), each shift capped at [`Shifting::MAX_SHIFT`] Δx,
    /// to the fluid `position` (wrapped into a periodic domain). The cap keeps a particle
    /// next to a void or a wall, where `∇C` is largest, from being carried across it in one
    /// step.
    ///
    /// With a free surface, `surface` holds the detector's outward normals and flags of the
    /// fluid rows. At the surface `∇C` points into the fluid (the support is truncated), so the
    /// plain shift pushes the surface particles out and the fluid swells; as Lind et al.
    /// (2012, section 3.3) do, a particle with a normal `n_i` is shifted along the surface
    /// only, `δr_i ← δr_i − (δr_i·n_i) n_i`, and a particle flagged `ISOLATED` (Marrone's set
    /// `E`: jets and drops) not at all (Sun et al. 2017). Marrone's detector gives a normal to
    /// its whole near-surface set `B`, flagged or not, so the band where the shift is
    /// tangential is the layer of truncated supports; the two simple detectors give one to the
    /// flagged particles only.
    pub fn apply<const D: usize>(
        &self,
        domain: &crate::domain::Domain<D>,
        h_dt: f64,
        velocity: &[Vector<D>],
        concentration_gradient: &[Vector<D>],
        surface: Option<(&[Vector<D>], &[Flags])>,
        position: &mut [Vector<D>],
    ) {
        position.par_iter_mut().enumerate().for_each(|(i, x)| {
            *x = domain.wrap(&(*x + self.shift_of(i, h_dt, velocity, concentration_gradient, surface)));
        });
    }

    /// The shift `δr_i` that [`Shifting::apply`] gives fluid particle `i` [m].
    fn shift_of<const D: usize>(
        &self,
        i: usize,
        h_dt: f64,
        velocity: &[Vector<D>],
        concentration_gradient: &[Vector<D>],
        surface: Option<(&[Vector<D>], &[Flags])>,
    ) -> Vector<D> {
        let mut shift = concentration_gradient[i] * (-self.coefficient * h_dt * velocity[i].norm());
        if let Some((normal, flags)) = surface {
            if flags[i].contains(Flags::ISOLATED) {
                return Vector::<D>::zeros();
            }
            let n = &normal[i];
            shift -= n * n.dot(&shift);
        }
        let (length, limit) = (shift.norm(), Self::MAX_SHIFT * self.dx);
        if length > limit {
            shift * (limit / length)
        } else {
            shift
        }
    }

    /// Lind et al.'s (2012) correction of the state carried by a shifted particle: a
    /// particle moved by `δr_i` takes the first-order Taylor value of the field at its new
    /// place, `φ_i ← φ_i + δr_i · ∇φ_i`, for the velocity and the pressure, with the
    /// difference gradient `∇φ_i = Σ_j V_j (φ_j − φ_i) ∇W_ij` at the positions of `sph` (the
    /// shifts are those [`Shifting::apply`] gives with the same arguments). Without it a
    /// shift carries a particle's velocity across the velocity gradient unchanged. Each
    /// corrected value is bounded by the field's range over the support (self included): the
    /// unbounded extrapolation blew up the small cavities of the hard cases near the lid.
    ///
    /// `velocity` and `pressure` hold all particles (ghosts mirrored as the gradient needs:
    /// no-slip ghosts antisymmetric); the corrected fluid values go to `velocity_out` and
    /// `pressure_out`. A detected surface particle keeps its pressure (the dynamic condition
    /// `p = 0`) and a jet particle is not shifted, so it keeps both.
    #[allow(clippy::too_many_arguments)]
    pub fn correct_by_taylor_series<const D: usize>(
        &self,
        sph: &Sph<'_, D>,
        h_dt: f64,
        concentration_gradient: &[Vector<D>],
        surface: Option<(&[Vector<D>], &[Flags])>,
        velocity: &[Vector<D>],
        pressure: &[f64],
        velocity_out: &mut [Vector<D>],
        pressure_out: &mut [f64],
    ) {
        velocity_out.par_iter_mut().zip(pressure_out.par_iter_mut()).enumerate().for_each(|(i, (u_out, p_out))| {
            let shift = self.shift_of(i, h_dt, velocity, concentration_gradient, surface);
            let (u_i, p_i) = (velocity[i], pressure[i]);
            let (mut du, mut dp) = (Vector::<D>::zeros(), 0.0);
            // The range of each field over the support, self included, bounds the corrected value.
            let (mut u_min, mut u_max, mut p_min, mut p_max) = (u_i, u_i, p_i, p_i);
            if shift != Vector::<D>::zeros() {
                sph.for_each_neighbour(i, |j, r_ij, _, f| {
                    let along = sph.volume[j] * f * r_ij.dot(&shift);
                    du += (velocity[j] - u_i) * along;
                    dp += (pressure[j] - p_i) * along;
                    u_min = u_min.inf(&velocity[j]);
                    u_max = u_max.sup(&velocity[j]);
                    p_min = p_min.min(pressure[j]);
                    p_max = p_max.max(pressure[j]);
                });
            }
            let (du, dp) = ((u_i + du).sup(&u_min).inf(&u_max) - u_i, (p_i + dp).clamp(p_min, p_max) - p_i);
            let keeps_pressure = surface.is_some_and(|(_, flags)| flags[i].contains(Flags::FREE_SURFACE));
            *u_out = u_i + du;
            *p_out = if keeps_pressure { p_i } else { p_i + dp };
        });
    }
}

/// Shifts `pressure` so that its volume-weighted mean is `target` (the pressure level of a
/// closed or periodic domain, which the PPE leaves free).
pub fn pin_mean_pressure(pressure: &mut [f64], volume: &[f64], target: f64) {
    let (weighted, total) = pressure
        .par_iter()
        .zip(volume.par_iter())
        .map(|(p, v)| (p * v, *v))
        .reduce(|| (0.0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
    let shift = target - weighted / total;
    pressure.par_iter_mut().for_each(|p| *p += shift);
}

/// The parts of a projection step every ISPH scheme here shares: the prediction (step 1, eq
/// 10–11, with the ghosts at `r*`) and the correction (steps 3–6: eq 12 with eq 8, XSPH, eq 14,
/// shifting), with their options and work arrays (no allocation once sized). A scheme calls
/// [`Projection::predict`], sets the fluid pressures `p^{n+1}` (and the ghosts') at `r*`, then
/// calls [`Projection::correct`].
#[derive(Debug, Clone)]
pub struct Projection<const D: usize> {
    xsph: Option<(f64, XsphTarget)>,
    pressure_pairs: PressurePairs,
    shifting: Option<Shifting>,
    /// Concentration gradient `∇C_i` for shifting [1/m].
    concentration_gradient: Vec<Vector<D>>,
    /// The fluid pressures corrected for the shift [Pa].
    pressure_scratch: Vec<f64>,
    position_star: Vec<Vector<D>>,
    velocity_star: Vec<Vector<D>>,
    /// `ν ∇²u + F` of the fluid [m/s²].
    acceleration: Vec<Vector<D>>,
    xsph_correction: Vec<Vector<D>>,
    velocity_old: Vec<Vector<D>>,
    /// Velocities of all particles as one stage needs them (viscous or XSPH ghosts).
    scratch: Vec<Vector<D>>,
}

impl<const D: usize> Projection<D> {
    /// The shared steps with the scene's stabilisation options.
    pub fn new(xsph: Option<(f64, XsphTarget)>, pressure_pairs: PressurePairs, shifting: Option<Shifting>) -> Self {
        Self {
            xsph,
            pressure_pairs,
            shifting,
            concentration_gradient: Vec::new(),
            pressure_scratch: Vec::new(),
            position_star: Vec::new(),
            velocity_star: Vec::new(),
            acceleration: Vec::new(),
            xsph_correction: Vec::new(),
            velocity_old: Vec::new(),
            scratch: Vec::new(),
        }
    }

    fn size_arrays(&mut self, n_fluid: usize, n_all: usize) {
        let zero = Vector::<D>::zeros();
        self.position_star.resize(n_all, zero);
        self.velocity_star.resize(n_all, zero);
        self.scratch.resize(n_all, zero);
        self.acceleration.resize(n_fluid, zero);
        self.xsph_correction.resize(n_fluid, zero);
        self.velocity_old.resize(n_fluid, zero);
        if self.shifting.is_some() {
            self.concentration_gradient.resize(n_fluid, zero);
        }
        if self.shifting.is_some_and(|s| s.taylor_correction) {
            self.pressure_scratch.resize(n_fluid, 0.0);
        }
    }

    /// Predicted positions `r*` of all particles (fluid, then ghosts mirrored at `r*`) [m],
    /// valid from [`Projection::predict`] to the next step.
    pub fn position_star(&self) -> &[Vector<D>] {
        &self.position_star
    }

    /// Predicted velocities `u*` of all particles (ghosts mirrored for the PPE) [m/s].
    pub fn velocity_star(&self) -> &[Vector<D>] {
        &self.velocity_star
    }

    /// The operator context at `r*`.
    pub fn at_star<'a>(&'a self, world: &'a World<D>) -> Sph<'a, D> {
        Sph {
            domain: &world.domain,
            kernel: &world.kernel,
            neighbours: &world.neighbours,
            position: &self.position_star,
            volume: &world.particles.volume,
        }
    }

    /// Step 1: ghosts refreshed at `r^n`, the viscous term and body force, `u*` and `r*` (eq
    /// 10–11), the list rebuilt at `r*` if `r*` used the skin up, and the ghost positions,
    /// velocities and pressures mirrored at `r*`. Returns the passes over the neighbour list.
    pub fn predict(
        &mut self,
        world: &mut World<D>,
        timer: &mut StageTimer,
        dt: f64,
        step: u64,
        time: f64,
    ) -> Result<u32, SimulationError> {
        let n_fluid = world.fluid_count();
        self.size_arrays(n_fluid, world.particles.len());
        let mut passes = 0;
        if world.ghosts.is_some() {
            timer.time(Stage::Ghosts, || world.update_ghosts());
        }

        // Viscous term at r^n (eq 7), no-slip ghosts antisymmetric.
        let mut accelerated = false;
        if let Some(nu) = world.viscosity {
            timer.time(Stage::Viscosity, || {
                let n_all = world.particles.len();
                self.scratch[..n_fluid].copy_from_slice(&world.particles.velocity[..n_fluid]);
                if let Some(ghosts) = &world.ghosts {
                    self.scratch[n_fluid..n_all].copy_from_slice(ghosts.viscous_velocity());
                }
                let w = &*world;
                let at_rn = Sph {
                    domain: &w.domain,
                    kernel: &w.kernel,
                    neighbours: &w.neighbours,
                    position: &w.particles.position,
                    volume: &w.particles.volume,
                };
                at_rn.laplacian_vector(&self.scratch, &mut self.acceleration);
                self.acceleration.par_iter_mut().for_each(|a| *a *= nu);
            });
            passes += 1;
            accelerated = true;
        }
        if let Some(force) = world.body_force {
            timer.time(Stage::BodyForce, || {
                if accelerated {
                    self.acceleration.par_iter_mut().for_each(|a| *a += force);
                } else {
                    self.acceleration.par_iter_mut().for_each(|a| *a = force);
                }
            });
            accelerated = true;
        }

        // Prediction (eq 10–11).
        timer.time(Stage::Predict, || {
            let particles = &world.particles;
            self.velocity_old.copy_from_slice(&particles.velocity[..n_fluid]);
            let acceleration = &self.acceleration;
            self.velocity_star[..n_fluid].par_iter_mut().enumerate().for_each(|(i, u_star)| {
                *u_star =
                    if accelerated { particles.velocity[i] + acceleration[i] * dt } else { particles.velocity[i] };
            });
            let (domain, velocity_star) = (&world.domain, &self.velocity_star);
            self.position_star[..n_fluid].par_iter_mut().enumerate().for_each(|(i, r_star)| {
                *r_star = domain.wrap(&(particles.position[i] + velocity_star[i] * dt));
            });
        });
        // A predicted position past a wall would put its ghost on the fluid side: it is put
        // back (and its normal velocity zeroed) as the end-of-step positions are.
        if let Some(ghosts) = &world.ghosts {
            let put_back = timer.time(Stage::Predict, || {
                ghosts.put_back(&mut self.position_star[..n_fluid], &mut self.velocity_star[..n_fluid])
            });
            world.wall_put_backs += put_back as u64;
        }
        if !world.list_valid_for(&self.position_star[..n_fluid]) {
            timer.time(Stage::NeighbourSearch, || world.rebuild_at(&mut self.position_star, step, time))?;
            self.size_arrays(n_fluid, world.particles.len());
        }
        if let Some(ghosts) = &mut world.ghosts {
            timer.time(Stage::Ghosts, || {
                ghosts.update_positions(&mut self.position_star, n_fluid);
                let offset = world.body_force.map(|force| force * dt).unwrap_or_else(Vector::<D>::zeros);
                ghosts.update_velocities_with_offset(&mut self.velocity_star, n_fluid, &offset);
                ghosts.update_pressures(&mut world.particles.pressure, &self.position_star, n_fluid);
            });
        }

        Ok(passes)
    }

    /// Detects the free surface at `r*` into the fluid flags, if the scene has one and its
    /// treatment detects. Returns the passes over the neighbour list (the detector's).
    pub fn detect_free_surface(&self, world: &mut World<D>, timer: &mut StageTimer) -> u32 {
        let Some(treatment) = world.free_surface.as_mut().filter(|t| t.detects()) else { return 0 };
        timer.time(Stage::FreeSurface, || {
            let particles = &mut world.particles;
            let sph = Sph {
                domain: &world.domain,
                kernel: &world.kernel,
                neighbours: &world.neighbours,
                position: &self.position_star,
                volume: &particles.volume,
            };
            treatment.detect(&sph, &particles.mass, &mut particles.flags);
        });
        treatment.passes()
    }

    /// Steps 3–6 from the pressures `p^{n+1}` now in `world` (fluid and ghosts, at `r*`): the
    /// correction (eq 12 with eq 8), XSPH, the position update (eq 14) and shifting. Returns the
    /// passes over the neighbour list.
    pub fn correct(&mut self, world: &mut World<D>, timer: &mut StageTimer, dt: f64) -> u32 {
        let n_fluid = world.fluid_count();
        let rho0 = world.rho0;
        let mut passes = 0;
        // Pressure gradient (eq 8) and correction (eq 12) at r*.
        let pairs = self.pressure_pairs;
        let inverse_w_dx = self.shifting.map(|s| 1.0 / world.kernel.value(s.dx)).unwrap_or(0.0);
        timer.time(Stage::PressureGradient, || {
            let particles = &mut world.particles;
            let (pressure, volume, flags) = (&particles.pressure, &particles.volume, &particles.flags);
            let (domain, kernel, neighbours) = (&world.domain, &world.kernel, &world.neighbours);
            let (position, velocity_star) = (&self.position_star, &self.velocity_star);
            let at_star = Sph { domain, kernel, neighbours, position, volume };
            let gradient_of = |i: usize, with_concentration: bool| {
                let p_i = pairs.own(pressure[i], flags[i].contains(Flags::FREE_SURFACE));
                let mut gradient = Vector::<D>::zeros();
                let mut concentration = Vector::<D>::zeros();
                at_star.for_each_neighbour(i, |j, r_ij, w, f| {
                    let grad_w = r_ij * (volume[j] * f);
                    gradient += grad_w * (p_i + pressure[j]);
                    if with_concentration {
                        let tensile = w * inverse_w_dx;
                        concentration += grad_w * (1.0 + 0.2 * tensile * tensile * tensile * tensile);
                    }
                });
                (gradient, concentration)
            };
            match self.shifting {
                None => particles.velocity[..n_fluid].par_iter_mut().enumerate().for_each(|(i, u_new)| {
                    *u_new = velocity_star[i] - gradient_of(i, false).0 * (dt / rho0);
                }),
                Some(_) => particles.velocity[..n_fluid]
                    .par_iter_mut()
                    .zip(self.concentration_gradient.par_iter_mut())
                    .enumerate()
                    .for_each(|(i, (u_new, c))| {
                        let (gradient, concentration) = gradient_of(i, true);
                        *u_new = velocity_star[i] - gradient * (dt / rho0);
                        *c = concentration;
                    }),
            }
        });
        passes += 1;

        // XSPH (eq 23) from u^{n+1}, ghosts mirrored as for the PPE.
        if let Some((epsilon, target)) = self.xsph {
            timer.time(Stage::Xsph, || {
                let n_all = world.particles.len();
                self.scratch[..n_all].copy_from_slice(&world.particles.velocity[..n_all]);
                if let Some(ghosts) = &mut world.ghosts {
                    ghosts.update_velocities(&mut self.scratch, n_fluid);
                }
                let w = &*world;
                let at_star = Sph {
                    domain: &w.domain,
                    kernel: &w.kernel,
                    neighbours: &w.neighbours,
                    position: &self.position_star,
                    volume: &w.particles.volume,
                };
                let (mass, density) = (&w.particles.mass, &w.particles.density);
                at_star.xsph_correction(&self.scratch, mass, density, epsilon, &mut self.xsph_correction);
                if target == XsphTarget::Velocity {
                    let correction = &self.xsph_correction;
                    world.particles.velocity[..n_fluid]
                        .par_iter_mut()
                        .zip(correction.par_iter())
                        .for_each(|(u, du)| *u += du);
                }
            });
            passes += 1;
        }

        // Position update (eq 14).
        timer.time(Stage::Integrate, || {
            let particles = &mut world.particles;
            let (velocity, old, xsph, domain) =
                (&particles.velocity, &self.velocity_old, &self.xsph_correction, &world.domain);
            let with_xsph = matches!(self.xsph, Some((_, XsphTarget::Advection)));
            particles.position[..n_fluid].par_iter_mut().enumerate().for_each(|(i, x)| {
                let mut advection = (velocity[i] + old[i]) * 0.5;
                if with_xsph {
                    advection += xsph[i];
                }
                *x = domain.wrap(&(*x + advection * dt));
            });
        });
        if let Some(shifting) = self.shifting {
            timer.time(Stage::Shifting, || {
                if shifting.taylor_correction {
                    // u^{n+1} of every particle before the correction (the shifts' size and
                    // the gradient), the ghosts mirrored as in the viscous term.
                    let n_all = world.particles.len();
                    self.scratch[..n_all].copy_from_slice(&world.particles.velocity[..n_all]);
                    if let Some(ghosts) = &mut world.ghosts {
                        ghosts.update_velocities(&mut self.scratch, n_fluid);
                        self.scratch[n_fluid..n_all].copy_from_slice(ghosts.viscous_velocity());
                    }
                }
                let particles = &mut world.particles;
                let surface = world
                    .free_surface
                    .as_ref()
                    .filter(|t| t.detects())
                    .map(|t| (&t.normal()[..n_fluid], &particles.flags[..n_fluid]));
                let h_dt = world.kernel.h() * dt;
                if shifting.taylor_correction {
                    let at_star = Sph {
                        domain: &world.domain,
                        kernel: &world.kernel,
                        neighbours: &world.neighbours,
                        position: &self.position_star,
                        volume: &particles.volume,
                    };
                    shifting.correct_by_taylor_series(
                        &at_star,
                        h_dt,
                        &self.concentration_gradient,
                        surface,
                        &self.scratch,
                        &particles.pressure,
                        &mut particles.velocity[..n_fluid],
                        &mut self.pressure_scratch,
                    );
                    particles.pressure[..n_fluid].copy_from_slice(&self.pressure_scratch);
                }
                let velocity =
                    if shifting.taylor_correction { &self.scratch[..n_fluid] } else { &particles.velocity[..n_fluid] };
                shifting.apply(
                    &world.domain,
                    h_dt,
                    velocity,
                    &self.concentration_gradient,
                    surface,
                    &mut particles.position[..n_fluid],
                );
            });
            if shifting.taylor_correction {
                passes += 1;
            }
        }
        passes
    }
}

/// The explicit ISPH scheme: [`Projection`] around `k` Jacobi sweeps of the PPE.
#[derive(Debug, Clone)]
pub struct ExplicitIsph<const D: usize> {
    jacobi_sweeps: usize,
    /// γ of the density-invariance term of the source (`scheme.density_relaxation`), if any.
    density_relaxation: Option<f64>,
    /// In a closed or periodic domain the PPE fixes the pressure only up to a constant, and
    /// the Jacobi sweeps let its mean drift; the volume-weighted mean is then held here [Pa].
    mean_pressure: Option<f64>,
    pressure_new: Vec<f64>,
    projection: Projection<D>,
    /// The Jacobi-lag measurement, when switched on (boxed: it holds a whole PPE system).
    lag: Option<Box<LagMeter>>,
}

impl<const D: usize> ExplicitIsph<D> {
    /// The scheme with `jacobi_sweeps` sweeps per step and, with `density_relaxation` = γ, the
    /// density-invariance term in the source ([`DensityRelaxation`]); `mean_pressure` pins the
    /// mean pressure of a closed or periodic domain (no Dirichlet boundary).
    pub fn new(
        jacobi_sweeps: usize,
        density_relaxation: Option<f64>,
        xsph: Option<(f64, XsphTarget)>,
        pressure_pairs: PressurePairs,
        shifting: Option<Shifting>,
        mean_pressure: Option<f64>,
    ) -> Self {
        Self {
            jacobi_sweeps,
            density_relaxation,
            mean_pressure,
            pressure_new: Vec::new(),
            projection: Projection::new(xsph, pressure_pairs, shifting),
            lag: None,
        }
    }

    /// Switches the Jacobi-lag measurement on, every `every` steps, or off (`None`, the default:
    /// then it costs nothing). A measured step also assembles the PPE its sweeps approximate
    /// and solves it by sparse Cholesky (timed as [`Stage::Measurement`]); the step itself is
    /// unchanged. Needs a closed or periodic domain (a pinned mean pressure).
    pub fn measure_lag(&mut self, every: Option<u64>) -> Result<(), JacobiLagError> {
        if every.is_some() && self.density_relaxation.is_some() {
            return Err(JacobiLagError::DensityRelaxation);
        }
        self.lag = match (every, self.mean_pressure) {
            (None, _) => None,
            (Some(_), None) => return Err(JacobiLagError::OpenDomain),
            (Some(every), Some(mean)) => Some(Box::new(LagMeter::new(every, self.jacobi_sweeps, mean)?)),
        };
        Ok(())
    }

    /// The last Jacobi lag measured (`None` when off or before the first measured step).
    pub fn last_lag(&self) -> Option<&JacobiLag> {
        self.lag.as_ref().and_then(|meter| meter.last())
    }

    /// The shared prediction and correction, with `r*` and `u*` of the last step.
    pub fn projection(&self) -> &Projection<D> {
        &self.projection
    }

    /// Advances `world` by `dt`; returns the number of passes over the neighbour list.
    pub fn step(
        &mut self,
        world: &mut World<D>,
        timer: &mut StageTimer,
        dt: f64,
        step: u64,
        time: f64,
    ) -> Result<u32, SimulationError> {
        let mut passes = self.projection.predict(world, timer, dt, step, time)?;
        let n_fluid = world.fluid_count();
        self.pressure_new.resize(n_fluid, 0.0);
        let measured = match &mut self.lag {
            Some(meter) if meter.due(step) => {
                meter.record_start(&world.particles.pressure[..n_fluid]);
                Some(meter)
            }
            _ => None,
        };

        // Free-surface detection at r*, then k fused Jacobi sweeps at r* (eq 22).
        passes += self.projection.detect_free_surface(world, timer);
        let rho0 = world.rho0;
        timer.time(Stage::PressurePoisson, || {
            for _ in 0..self.jacobi_sweeps {
                let sph = self.projection.at_star(world);
                let velocity_star = self.projection.velocity_star();
                let surface = match &world.free_surface {
                    Some(treatment) => treatment.condition(&world.particles.flags),
                    None => SurfaceCondition::Closed,
                };
                let density = self.density_relaxation.map(|factor| DensityRelaxation {
                    factor,
                    mass: &world.particles.mass,
                    compression_only: world.free_surface.is_some(),
                });
                let pressure = &world.particles.pressure;
                jacobi_sweep(&sph, velocity_star, pressure, rho0, dt, surface, density, &mut self.pressure_new);
                if let Some(target) = self.mean_pressure {
                    pin_mean_pressure(&mut self.pressure_new, &world.particles.volume[..n_fluid], target);
                }
                world.particles.pressure[..n_fluid].copy_from_slice(&self.pressure_new);
                if let Some(ghosts) = &world.ghosts {
                    ghosts.update_pressures(&mut world.particles.pressure, self.projection.position_star(), n_fluid);
                }
            }
        });
        passes += self.jacobi_sweeps as u32;
        if let Some(meter) = measured {
            let projection = &self.projection;
            timer
                .time(Stage::Measurement, || meter.measure(world, projection, dt, step, time + dt))
                .map_err(|e| e.at(step, time))?;
        }

        passes += self.projection.correct(world, timer, dt);
        Ok(passes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;

    #[test]
    fn a_shift_is_capped_at_a_fifth_of_the_spacing() {
        let domain = Domain::<2>::new(Vector::<2>::new(0.0, 0.0), Vector::<2>::new(1.0, 1.0), [false; 2]).unwrap();
        let shifting = Shifting { coefficient: 2.0, dx: 0.01, taylor_correction: false };
        let (h, dt) = (0.013, 1e-3);
        let velocity = vec![Vector::<2>::new(1.0, 0.0); 2];
        // A gentle gradient is applied as it is; a steep one is cut to 0.2 Δx along itself.
        let gradient = vec![Vector::<2>::new(0.0, 10.0), Vector::<2>::new(3e4, -4e4)];
        let mut position = vec![Vector::<2>::new(0.5, 0.5); 2];
        shifting.apply(&domain, h * dt, &velocity, &gradient, None, &mut position);
        let gentle = position[0] - Vector::<2>::new(0.5, 0.5);
        assert!((gentle - Vector::<2>::new(0.0, -2.0 * h * dt * 10.0)).norm() < 1e-15);
        let steep = position[1] - Vector::<2>::new(0.5, 0.5);
        assert!((steep - Vector::<2>::new(-0.6, 0.8) * (0.2 * 0.01)).norm() < 1e-15, "{steep:?}");
    }

    #[test]
    fn a_shifted_particle_takes_the_linear_fields_value_at_its_new_place() {
        use crate::kernel::{Kernel, KernelKind};
        use crate::neighbours::{NeighbourList, NeighbourSearch};
        // A regular 20 × 20 lattice in a shear flow u = (3 y, 0) with p = 2 x − y; the centre
        // particle is shifted by ∇C = (1, 3) (away from the lattice's symmetry axes).
        let dx = 0.05;
        let domain = Domain::<2>::new(Vector::<2>::new(-0.5, -0.5), Vector::<2>::new(1.5, 1.5), [false; 2]).unwrap();
        let kernel = Kernel::new(KernelKind::CubicSpline, 1.3 * dx).unwrap();
        let position = crate::lattice::regular(&Vector::<2>::zeros(), &Vector::<2>::new(1.0, 1.0), dx);
        let mut search = NeighbourSearch::new(&domain, kernel.support()).unwrap();
        let mut list = NeighbourList::new();
        search.build(&position, position.len(), &mut list).unwrap();
        let volume = vec![dx * dx; position.len()];
        let sph = Sph { domain: &domain, kernel: &kernel, neighbours: &list, position: &position, volume: &volume };
        let velocity: Vec<_> = position.iter().map(|x| Vector::<2>::new(3.0 * x.y, 0.0)).collect();
        let pressure: Vec<_> = position.iter().map(|x| 2.0 * x.x - x.y).collect();
        let centre = position.iter().position(|x| (x - Vector::<2>::new(0.525, 0.525)).norm() < 1e-9).unwrap();
        let mut gradient = vec![Vector::<2>::zeros(); position.len()];
        gradient[centre] = Vector::<2>::new(1.0, 3.0);
        let shifting = Shifting { coefficient: 2.0, dx, taylor_correction: true };
        let h_dt = kernel.h() * 1e-3;
        let mut velocity_out = vec![Vector::<2>::zeros(); position.len()];
        let mut pressure_out = vec![0.0; position.len()];
        shifting.correct_by_taylor_series(
            &sph,
            h_dt,
            &gradient,
            None,
            &velocity,
            &pressure,
            &mut velocity_out,
            &mut pressure_out,
        );
        let mut moved = position.clone();
        shifting.apply(&domain, h_dt, &velocity, &gradient, None, &mut moved);
        let shift = moved[centre] - position[centre];
        assert!(shift.norm() > 1e-3 * dx, "{shift:?}");
        // The difference gradient of a linear field on a full regular lattice is exact up to
        // the kernel's lattice moment Σ_j V_j (x_j − x_i) ⊗ ∇W_ij − I (a few per cent at h = 1.3 Δx).
        let (u_new, p_new) = (velocity_out[centre], pressure_out[centre]);
        let (du_exact, dp_exact) = (3.0 * shift.y, 2.0 * shift.x - shift.y);
        assert!((u_new.x - velocity[centre].x - du_exact).abs() < 0.05 * du_exact.abs(), "{u_new:?} {du_exact}");
        assert!(u_new.y.abs() < 1e-12, "{u_new:?}");
        assert!((p_new - pressure[centre] - dp_exact).abs() < 0.05 * dp_exact.abs(), "{p_new} {dp_exact}");
        // Particles that are not shifted keep their state exactly.
        assert_eq!(velocity_out[0], velocity[0]);
        assert_eq!(pressure_out[0], pressure[0]);
    }

    #[test]
    fn at_a_free_surface_the_shift_is_tangential_and_jets_are_not_shifted() {
        let domain = Domain::<2>::new(Vector::<2>::new(0.0, 0.0), Vector::<2>::new(1.0, 1.0), [false; 2]).unwrap();
        let shifting = Shifting { coefficient: 2.0, dx: 0.01, taylor_correction: false };
        let (h, dt) = (0.013, 1e-3);
        let velocity = vec![Vector::<2>::new(1.0, 0.0); 3];
        // ∇C pointing into the fluid below and along it: the plain shift is (+2, +1) × scale.
        let gradient = vec![Vector::<2>::new(-1.0, -2.0); 3];
        let up = Vector::<2>::new(0.0, 1.0);
        // An interior particle (no normal), a surface one (outward normal +y), a jet particle.
        let normal = [Vector::<2>::zeros(), up, up];
        let flags = [
            Flags::empty(),
            Flags::FREE_SURFACE,
            Flags::from_bits(Flags::FREE_SURFACE.bits() | Flags::ISOLATED.bits()),
        ];
        let start = Vector::<2>::new(0.5, 0.5);
        let mut position = vec![start; 3];
        shifting.apply(&domain, h * dt, &velocity, &gradient, Some((&normal, &flags)), &mut position);
        let scale = 2.0 * h * dt;
        assert!((position[0] - start - Vector::<2>::new(1.0, 2.0) * scale).norm() < 1e-15);
        assert!((position[1] - start - Vector::<2>::new(1.0, 0.0) * scale).norm() < 1e-15, "{:?}", position[1]);
        assert_eq!(position[2], start);
    }
}
