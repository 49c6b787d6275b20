//! Weakly-compressible SPH and δ-SPH: the paper's other references (section 8, Table 1).
//!
//! The fluid is slightly compressible: the density follows the continuity equation and the
//! pressure Tait's equation of state,
//! `p = B ((ρ/ρ0)^γ − 1)`, `B = ρ0 c0² / γ` [Pa],
//! with the speed of sound `c0` about ten times the flow's largest speed (Mach ≤ 0.1, density
//! variations ≤ 1 %). The rates, in one fused pass over the neighbour list per evaluation
//! (`∇W_ij = ∇_i W(|r_i − r_j|)`, `V_j = m_j/ρ_j`, `u_ji = u_j − u_i`):
//!
//! - continuity, with Antuono et al.'s (2010) diffusive term when δ is declared (δ-SPH,
//!   Marrone et al. 2011):
//!   `dρ_i/dt = −ρ_i Σ_j V_j u_ji·∇W_ij + δ h c0 Σ_j V_j ψ_ij·∇W_ij`,
//!   `ψ_ij = 2 (ρ_j − ρ_i) r_ji/|r_ij|² − (⟨∇ρ⟩_i + ⟨∇ρ⟩_j)` [kg/(m³ s)],
//!   with the renormalised density gradient `⟨∇ρ⟩_i = L_iᵀ Σ_j V_j (ρ_j − ρ_i) ∇W_ij` (the
//!   second term removes the first-order part of the first, so hydrostatic pressure is not
//!   diffused away), not renormalised in jets, drops and films (`λ_i ≤ 0.2`, see
//!   [`renormalised_density_gradient`]). Since `r_ij·∇W_ij/|r_ij|² = F_ij`, the first part
//!   is `−2 (ρ_j − ρ_i) F_ij` exactly, with no regulariser;
//! - momentum:
//!   `du_i/dt = −(1/ρ_i) Σ_j V_j (p_i + p_j + 2 p_b) ∇W_ij + α h c0 (ρ0/ρ_i) Σ_j V_j π_ij ∇W_ij +
//!   ν Σ_j V_j (1 + ρ_j/ρ_i) F_ij (u_i − u_j) + F` [m/s²],
//!   `π_ij = u_ji·r_ji/(|r_ij|² + 0.01 h²)`: the pressure gradient (eq 8's symmetric form,
//!   with the background pressure `p_b` if declared), the artificial viscosity in Marrone et
//!   al.'s form if α is declared, Morris' viscous term in its momentum-conserving form
//!   `Σ_j m_j (μ_i + μ_j)/(ρ_i ρ_j) F_ij (u_i − u_j)`, `μ = ρν`, if the scene is viscous (it is
//!   eq 7 where the density is uniform), and the body force.
//!
//! Every pairwise force is antisymmetric (`m_i` times each term is odd under `i ↔ j`), so
//! the total momentum of a periodic box is conserved to round-off; the mass of each
//! particle is fixed, so mass is conserved exactly.
//!
//! Walls are the same ghosts as the ISPH schemes': position and (free-slip) velocity
//! mirrored for the continuity, pressure and artificial-viscosity terms, no-slip velocity in
//! the viscous term, the pressure by the hydrostatic mirror, the ghost density from that
//! pressure by the inverse equation of state, and its density gradient mirrored about the
//! hydrostatic gradient `ρ0 F/c0²`.
//!
//! Integrators (rates `y' = f(y)`, `y = (r, u, ρ)`):
//! - symplectic (Monaghan 2005; as in DualSPHysics): `y^{n+½} = y^n + (Δt/2) f(y^n)`, then
//!   `u^{n+1} = u^n + Δt u'^{n+½}`, `r^{n+1} = r^n + Δt (u^{n+1} + u^n)/2`,
//!   `ρ^{n+1} = ρ^n (2 − ε)/(2 + ε)`, `ε = −Δt ρ'^{n+½}/ρ^{n+½}`: two evaluations per step;
//! - the classical fourth-order Runge–Kutta: four evaluations per step.
//!
//! The time step is `Δt = CFL h/(c0 + u_max)` (with the viscous and body-force limits), see
//! [`crate::simulation::Simulation::time_step`].

use crate::domain::Vector;
use crate::operators::{renormalisation_inverse, RENORMALISABLE_ABOVE};
use crate::operators::{Matrix, Sph};
use crate::particles::Kind;
use crate::schemes::projection::mirror_ghosts;
use crate::schemes::{Plan, Planned, Scheme, SchemeConfig, Shared, StageFn, StepContext, Steps};
use crate::stabilisation::Shifting;
use crate::stages::Stage;
use crate::world::{SimulationError, World};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Weakly-compressible SPH's `[scheme]` section (`kind = "wcsph"`): density by the continuity
/// equation, pressure from Tait's equation of state. With `density_diffusion` it is the δ-SPH
/// of Marrone et al. (2011) (Antuono et al.'s diffusive term), the enhanced WCSPH of the
/// paper's Table 1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WcsphConfig {
    /// Speed of sound c0 [m/s] (default: 10 times the reference speed, the largest of the
    /// initial speed, the wall speeds and `√(|F| L)`, so the Mach number is ≤ 0.1).
    #[serde(default)]
    pub sound_speed: Option<f64>,
    /// Tait exponent γ (default 7, water).
    #[serde(default = "default_tait_exponent")]
    pub tait_exponent: f64,
    /// Time integrator (default: symplectic).
    #[serde(default)]
    pub integrator: WcsphIntegrator,
    /// Artificial viscosity α of Monaghan's term in Marrone et al.'s form,
    /// `α h c0 (ρ0/ρ_i) Σ_j V_j π_ij ∇W_ij`; absent for none.
    #[serde(default)]
    pub artificial_viscosity: Option<f64>,
    /// δ of Antuono et al.'s density-diffusion term (δ-SPH; 0.1 is the usual value); absent
    /// for plain WCSPH.
    #[serde(default)]
    pub density_diffusion: Option<f64>,
}

fn default_tait_exponent() -> f64 {
    7.0
}

impl Default for WcsphConfig {
    fn default() -> Self {
        Self {
            sound_speed: None,
            tait_exponent: default_tait_exponent(),
            integrator: WcsphIntegrator::default(),
            artificial_viscosity: None,
            density_diffusion: None,
        }
    }
}

impl SchemeConfig for WcsphConfig {
    fn build<const D: usize>(
        &self,
        world: &mut World<D>,
        shared: &Shared,
    ) -> Result<Box<dyn Scheme<D>>, SimulationError> {
        let Some(sound_speed) = self.sound_speed.or(shared.velocity_floor.map(|speed| 10.0 * speed)) else {
            return Err(SimulationError::Setup {
                key: "scheme.sound_speed",
                message: "the fluid starts at rest with no wall speed or body force to scale c0 = 10 u_ref by: give \
                          scheme.sound_speed"
                    .into(),
            });
        };
        let options = WcsphOptions {
            equation_of_state: Tait { rest_density: world.rho0, sound_speed, exponent: self.tait_exponent },
            integrator: self.integrator,
            artificial_viscosity: self.artificial_viscosity,
            density_diffusion: self.density_diffusion,
            background_pressure: shared.background_pressure,
            shifting: shared.shifting,
        };
        let state = Wcsph::new(options, world);
        Ok(Box::new(Planned::new(state, world)))
    }
}

/// Tait's equation of state `p = B ((ρ/ρ0)^γ − 1)`, `B = ρ0 c0²/γ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tait {
    /// Rest density ρ0 [kg/m³].
    pub rest_density: f64,
    /// Speed of sound c0 [m/s].
    pub sound_speed: f64,
    /// Exponent γ (7 for water).
    pub exponent: f64,
}

impl Tait {
    /// The stiffness `B = ρ0 c0²/γ` [Pa].
    pub fn stiffness(&self) -> f64 {
        self.rest_density * self.sound_speed * self.sound_speed / self.exponent
    }

    /// Pressure at density `density` [Pa].
    #[inline]
    pub fn pressure(&self, density: f64) -> f64 {
        self.stiffness() * ((density / self.rest_density).powf(self.exponent) - 1.0)
    }

    /// Sets each `pressure[i]` from `density[i]` (the shorter length of the two).
    pub fn pressures(&self, density: &[f64], pressure: &mut [f64]) {
        pressure.par_iter_mut().zip(density.par_iter()).for_each(|(p, &rho)| *p = self.pressure(rho));
    }

    /// Density at pressure `pressure` [kg/m³], the inverse of [`Tait::pressure`]; a pressure
    /// at or below the cavitation limit `−B` maps to the density of `−B (1 − 10⁻⁹)`.
    #[inline]
    pub fn density(&self, pressure: f64) -> f64 {
        let ratio = (1.0 + pressure / self.stiffness()).max(1e-9);
        self.rest_density * ratio.powf(1.0 / self.exponent)
    }
}

/// δ-SPH's density gradient `⟨∇ρ⟩_i = L_iᵀ g_i` from the moment `M_i = Σ_j V_j r_ji ⊗ ∇W_ij`
/// and the plain gradient `g_i = Σ_j V_j (ρ_j − ρ_i) ∇W_ij` [kg/m⁴]: renormalised only where
/// the smallest eigenvalue of `M_i`'s symmetric part exceeds Marrone's bound of jets and drops
/// ([`RENORMALISABLE_ABOVE`]), `g_i` elsewhere. A particle of a film one layer thick on the floor
/// has `M_zz ≈ 0`: in the 3D dam break (Δx = 0.025) such films behind the box had
/// `‖L_i‖ ~ 10¹⁰` and vertical gradients up to 10⁹ kg/m⁴, and the first fluid to land on
/// them took its density through zero in two steps (t = 0.80 s).
fn renormalised_density_gradient<const D: usize>(moment: &Matrix<D>, plain: Vector<D>) -> Vector<D> {
    match renormalisation_inverse(moment, RENORMALISABLE_ABOVE) {
        Some(inverse) => inverse.transpose() * plain,
        None => plain,
    }
}

/// The options of the weakly-compressible scheme (from `scheme.wcsph` and `stabilisation`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WcsphOptions {
    pub equation_of_state: Tait,
    pub integrator: WcsphIntegrator,
    /// Artificial viscosity α; `None` for none.
    pub artificial_viscosity: Option<f64>,
    /// δ of the density-diffusion term; `None` for plain WCSPH.
    pub density_diffusion: Option<f64>,
    /// Background pressure `p_b` in the pressure gradient [Pa]; `None` for none.
    pub background_pressure: Option<f64>,
    /// Lind et al.'s particle shifting (with δ-SPH this is the δ⁺-SPH of Sun et al. 2017);
    /// `None` for none.
    pub shifting: Option<Shifting>,
}

/// One state `(r, u, ρ)` of every particle (fluid, then ghosts) and what follows from it.
#[derive(Debug, Clone, Default)]
struct State<const D: usize> {
    position: Vec<Vector<D>>,
    velocity: Vec<Vector<D>>,
    density: Vec<f64>,
    /// `V = m/ρ` [m³].
    volume: Vec<f64>,
    pressure: Vec<f64>,
    /// δ-SPH's renormalised density gradient [kg/m⁴].
    density_gradient: Vec<Vector<D>>,
}

impl<const D: usize> State<D> {
    fn resize(&mut self, n_all: usize) {
        let zero = Vector::<D>::zeros();
        self.position.resize(n_all, zero);
        self.velocity.resize(n_all, zero);
        self.density.resize(n_all, 0.0);
        self.volume.resize(n_all, 0.0);
        self.pressure.resize(n_all, 0.0);
        self.density_gradient.resize(n_all, zero);
    }
}

/// The rates `(du/dt, dρ/dt)` of the fluid at one state.
#[derive(Debug, Clone, Default)]
struct Rates<const D: usize> {
    acceleration: Vec<Vector<D>>,
    density_rate: Vec<f64>,
}

/// The weakly-compressible scheme (WCSPH, or δ-SPH with density diffusion).
#[derive(Debug, Clone)]
pub struct Wcsph<const D: usize> {
    options: WcsphOptions,
    /// The state the rates are evaluated at.
    state: State<D>,
    rates: Rates<D>,
    /// `(r^n, u^n, ρ^n)` of the fluid.
    start: State<D>,
    /// Runge–Kutta sums `Σ b_k k_k` of the velocity, acceleration and density rate.
    sum: State<D>,
    sum_acceleration: Vec<Vector<D>>,
    /// Shifting's concentration gradient `∇C_i` at the last evaluation [1/m].
    concentration_gradient: Vec<Vector<D>>,
    /// The evaluation of the rates the step is at (0 at its start).
    evaluation: usize,
}

impl<const D: usize> Wcsph<D> {
    /// The scheme with `options`; sets the fluid density of `world` from its initial pressure
    /// by the inverse equation of state (so a hydrostatic start is in equilibrium).
    pub fn new(options: WcsphOptions, world: &mut World<D>) -> Self {
        let particles = &mut world.particles;
        let eos = options.equation_of_state;
        for i in particles.range(Kind::Fluid) {
            particles.density[i] = eos.density(particles.pressure[i]);
            particles.volume[i] = particles.mass[i] / particles.density[i];
        }
        Self {
            options,
            state: State::default(),
            rates: Rates::default(),
            start: State::default(),
            sum: State::default(),
            sum_acceleration: Vec::new(),
            concentration_gradient: Vec::new(),
            evaluation: 0,
        }
    }

    pub fn options(&self) -> &WcsphOptions {
        &self.options
    }

    /// Evaluations of the rates per step: two (symplectic) or four (Runge–Kutta).
    fn evaluations(&self) -> usize {
        match self.options.integrator {
            WcsphIntegrator::Symplectic => 2,
            WcsphIntegrator::RungeKutta4 => 4,
        }
    }

    /// Time of the current evaluation's state [s] (for the messages of a failed rebuild).
    fn evaluation_time(&self, context: &StepContext) -> f64 {
        let offset = match self.options.integrator {
            WcsphIntegrator::Symplectic => [0.0, 0.5][self.evaluation],
            WcsphIntegrator::RungeKutta4 => [0.0, 0.5, 0.5, 1.0][self.evaluation],
        };
        context.time + context.dt * offset
    }

    /// The neighbour list (and ghosts) rebuilt at the evaluation state if it used the skin up.
    fn rebuild_if_beyond_skin(&mut self, world: &mut World<D>, context: &StepContext) -> Result<u32, SimulationError> {
        let n_fluid = world.fluid_count();
        if !world.list_valid_for(&self.state.position[..n_fluid]) {
            let time = self.evaluation_time(context);
            world.rebuild_at(&mut self.state.position, context.step, time)?;
            self.state.resize(world.particles.len());
        }
        Ok(0)
    }

    /// The fluid pressures of the evaluation state by Tait's equation, and its volumes `m/ρ`.
    fn state_pressures(&mut self, world: &mut World<D>, _: &StepContext) -> Result<u32, SimulationError> {
        let n_fluid = world.fluid_count();
        let (mass, state) = (&world.particles.mass, &mut self.state);
        self.options.equation_of_state.pressures(&state.density[..n_fluid], &mut state.pressure[..n_fluid]);
        let density = &state.density;
        state.volume[..n_fluid].par_iter_mut().enumerate().for_each(|(i, v)| *v = mass[i] / density[i]);
        Ok(0)
    }

    /// The ghosts of the evaluation state: positions, velocities and pressures mirrored, their
    /// density from their pressure by the inverse equation of state, and their volumes `m/ρ`.
    fn ghosts_of_state(&mut self, world: &mut World<D>, _: &StepContext) -> Result<u32, SimulationError> {
        let n_fluid = world.fluid_count();
        let (eos, state) = (self.options.equation_of_state, &mut self.state);
        if let Some(ghosts) = &mut world.ghosts {
            ghosts.update_positions(&mut state.position, n_fluid);
            ghosts.update_velocities(&mut state.velocity, n_fluid);
            ghosts.update_pressures(&mut state.pressure, &state.position, n_fluid);
            let ghost_density = state.density[n_fluid..].iter_mut();
            ghost_density.zip(&state.pressure[n_fluid..]).for_each(|(rho, &p)| *rho = eos.density(p));
            let (mass, density) = (&world.particles.mass, &state.density);
            let volume = state.volume[n_fluid..].par_iter_mut().enumerate();
            volume.for_each(|(k, v)| *v = mass[n_fluid + k] / density[n_fluid + k]);
        }
        Ok(0)
    }

    /// δ-SPH's renormalised density gradient at the evaluation state, mirrored onto the ghosts
    /// about the hydrostatic gradient `ρ0 F/c0²`. One pass.
    fn density_gradient(&mut self, world: &mut World<D>, _: &StepContext) -> Result<u32, SimulationError> {
        let n_fluid = world.fluid_count();
        let state = &mut self.state;
        let sph = Sph {
            domain: &world.domain,
            kernel: &world.kernel,
            neighbours: &world.neighbours,
            position: &state.position,
            volume: &state.volume,
        };
        let density = &state.density;
        state.density_gradient[..n_fluid].par_iter_mut().enumerate().for_each(|(i, gradient)| {
            let rho_i = density[i];
            let (mut moment, mut raw) = (Matrix::<D>::zeros(), Vector::<D>::zeros());
            sph.for_each_neighbour(i, |j, r_ij, _, f| {
                let grad_w = r_ij * (sph.volume[j] * f);
                moment -= r_ij * grad_w.transpose();
                raw += grad_w * (density[j] - rho_i);
            });
            *gradient = renormalised_density_gradient(&moment, raw);
        });
        if let Some(ghosts) = &world.ghosts {
            let c0 = self.options.equation_of_state.sound_speed;
            let hydrostatic = ghosts.hydrostatic_gradient().map(|g| g / (c0 * c0)).unwrap_or_else(Vector::<D>::zeros);
            ghosts.mirror_vectors(&mut state.density_gradient, n_fluid, &hydrostatic);
        }
        Ok(1)
    }

    /// The fused interaction pass at the evaluation state into the rates: continuity (with
    /// δ-SPH's diffusive term), pressure gradient, artificial and physical viscosity and body
    /// force, and on the last evaluation shifting's concentration gradient. One pass.
    fn interactions(&mut self, world: &mut World<D>, _: &StepContext) -> Result<u32, SimulationError> {
        let n_fluid = world.fluid_count();
        let last = self.evaluation + 1 == self.evaluations();
        let eos = self.options.equation_of_state;
        let state = &self.state;
        let sph = Sph {
            domain: &world.domain,
            kernel: &world.kernel,
            neighbours: &world.neighbours,
            position: &state.position,
            volume: &state.volume,
        };
        let h = world.kernel.h();
        let c0 = eos.sound_speed;
        let rho0 = eos.rest_density;
        let diffusion = self.options.density_diffusion.map(|delta| delta * h * c0);
        let artificial = self.options.artificial_viscosity.map(|alpha| alpha * h * c0 * rho0);
        let background = 2.0 * self.options.background_pressure.unwrap_or(0.0);
        let viscosity = world.viscosity;
        let body_force = world.body_force.unwrap_or_else(Vector::<D>::zeros);
        let viscous_ghosts = world.ghosts.as_ref().map(|g| g.viscous_velocity()).unwrap_or(&[]);
        let eta_sq = 0.01 * h * h;
        let shifting = self.options.shifting.filter(|_| last);
        let inverse_w_dx = shifting.map(|s| 1.0 / world.kernel.value(s.dx)).unwrap_or(0.0);
        let concentration_gradient = &mut self.concentration_gradient;
        let (velocity, density, pressure, gradient) =
            (&state.velocity, &state.density, &state.pressure, &state.density_gradient);
        let rates = (&mut self.rates.acceleration[..n_fluid], &mut self.rates.density_rate[..n_fluid]);
        let interact = |i: usize, acceleration: &mut Vector<D>, density_rate: &mut f64| {
            let (u_i, rho_i, p_i) = (velocity[i], density[i], pressure[i] + background);
            let mut divergence = 0.0;
            let mut diffused = 0.0;
            let mut pressure_sum = Vector::<D>::zeros();
            let mut artificial_sum = Vector::<D>::zeros();
            let mut viscous_sum = Vector::<D>::zeros();
            let mut concentration = Vector::<D>::zeros();
            sph.for_each_neighbour(i, |j, r_ij, w, f| {
                let v_j = state.volume[j];
                let grad_w = r_ij * f;
                let u_ji = velocity[j] - u_i;
                divergence += v_j * u_ji.dot(&grad_w);
                if diffusion.is_some() {
                    diffused += v_j * (-2.0 * (density[j] - rho_i) * f - (gradient[i] + gradient[j]).dot(&grad_w));
                }
                pressure_sum += grad_w * (v_j * (p_i + pressure[j]));
                if artificial.is_some() {
                    let pi_ij = -u_ji.dot(&r_ij) / (r_ij.norm_squared() + eta_sq);
                    artificial_sum += grad_w * (v_j * pi_ij);
                }
                if viscosity.is_some() {
                    let u_j = if j < n_fluid { velocity[j] } else { viscous_ghosts[j - n_fluid] };
                    viscous_sum += (u_i - u_j) * (v_j * (1.0 + density[j] / rho_i) * f);
                }
                if shifting.is_some() {
                    let tensile = w * inverse_w_dx;
                    concentration += grad_w * (v_j * (1.0 + 0.2 * tensile * tensile * tensile * tensile));
                }
            });
            let mut rate = -rho_i * divergence;
            if let Some(coefficient) = diffusion {
                rate += coefficient * diffused;
            }
            *density_rate = rate;
            let mut a = body_force - pressure_sum / rho_i;
            if let Some(coefficient) = artificial {
                a += artificial_sum * (coefficient / rho_i);
            }
            if let Some(nu) = viscosity {
                a += viscous_sum * nu;
            }
            *acceleration = a;
            concentration
        };
        match shifting {
            None => rates.into_par_iter().enumerate().for_each(|(i, (a, rate))| {
                interact(i, a, rate);
            }),
            Some(_) => (rates.0, rates.1, &mut concentration_gradient[..n_fluid])
                .into_par_iter()
                .enumerate()
                .for_each(|(i, (a, rate, c))| *c = interact(i, a, rate)),
        }
        Ok(1)
    }

    /// Symplectic, first half: `y^{n+½} = y^n + (Δt/2) f(y^n)`.
    fn half_step(&mut self, world: &mut World<D>, context: &StepContext) -> Result<u32, SimulationError> {
        let n_fluid = world.fluid_count();
        let half = 0.5 * context.dt;
        let (start, rates, domain) = (&self.start, &self.rates, &world.domain);
        let state = &mut self.state;
        (&mut state.position[..n_fluid], &mut state.velocity[..n_fluid], &mut state.density[..n_fluid])
            .into_par_iter()
            .enumerate()
            .for_each(|(i, (r, u, rho))| {
                *r = domain.wrap(&(start.position[i] + start.velocity[i] * half));
                *u = start.velocity[i] + rates.acceleration[i] * half;
                *rho = start.density[i] + rates.density_rate[i] * half;
            });
        self.evaluation += 1;
        Ok(0)
    }

    /// Symplectic, second half: `u^{n+1} = u^n + Δt u'^{n+½}`, `r^{n+1} = r^n + Δt (u^{n+1} +
    /// u^n)/2`, `ρ^{n+1} = ρ^n (2 − ε)/(2 + ε)`, `ε = −Δt ρ'^{n+½}/ρ^{n+½}`.
    fn symplectic_update(&mut self, world: &mut World<D>, context: &StepContext) -> Result<u32, SimulationError> {
        let n_fluid = world.fluid_count();
        let (dt, half) = (context.dt, 0.5 * context.dt);
        let (start, rates, state, domain) = (&self.start, &self.rates, &self.state, &world.domain);
        let p = &mut world.particles;
        (&mut p.position[..n_fluid], &mut p.velocity[..n_fluid], &mut p.density[..n_fluid])
            .into_par_iter()
            .enumerate()
            .for_each(|(i, (r, u, rho))| {
                let velocity = start.velocity[i] + rates.acceleration[i] * dt;
                *r = domain.wrap(&(start.position[i] + (velocity + start.velocity[i]) * half));
                *u = velocity;
                let epsilon = -rates.density_rate[i] / state.density[i] * dt;
                *rho = start.density[i] * (2.0 - epsilon) / (2.0 + epsilon);
            });
        self.evaluation += 1;
        Ok(0)
    }

    /// One stage of the classical fourth-order Runge–Kutta: this evaluation's rates added to
    /// the sums, the next stage's state from them, and after the fourth the step's result.
    fn runge_kutta_stage(&mut self, world: &mut World<D>, context: &StepContext) -> Result<u32, SimulationError> {
        let n_fluid = world.fluid_count();
        let dt = context.dt;
        let k = self.evaluation;
        // (weight of this stage's rates in the final sum, offset of the next stage).
        let (weight, next) = [(1.0 / 6.0, 0.5), (1.0 / 3.0, 0.5), (1.0 / 3.0, 1.0), (1.0 / 6.0, 0.0)][k];
        let (first, last) = (k == 0, k == 3);
        let (start, rates, domain) = (&self.start, &self.rates, &world.domain);
        let state = &mut self.state;
        let sum = &mut self.sum;
        (
            &mut sum.velocity[..n_fluid],
            &mut self.sum_acceleration[..n_fluid],
            &mut sum.density[..n_fluid],
            &mut state.position[..n_fluid],
            &mut state.velocity[..n_fluid],
            &mut state.density[..n_fluid],
        )
            .into_par_iter()
            .enumerate()
            .for_each(|(i, (sum_u, sum_a, sum_rho, r, u, rho))| {
                let (a, drho) = (rates.acceleration[i], rates.density_rate[i]);
                if first {
                    *sum_u = *u * weight;
                    *sum_a = a * weight;
                    *sum_rho = drho * weight;
                } else {
                    *sum_u += *u * weight;
                    *sum_a += a * weight;
                    *sum_rho += drho * weight;
                }
                if last {
                    *r = domain.wrap(&(start.position[i] + *sum_u * dt));
                    *u = start.velocity[i] + *sum_a * dt;
                    *rho = start.density[i] + *sum_rho * dt;
                } else {
                    // The stage velocity `u` is this stage's position rate: advance from it.
                    *r = domain.wrap(&(start.position[i] + *u * (next * dt)));
                    *u = start.velocity[i] + a * (next * dt);
                    *rho = start.density[i] + drho * (next * dt);
                }
            });
        if last {
            let p = &mut world.particles;
            p.position[..n_fluid].copy_from_slice(&self.state.position[..n_fluid]);
            p.velocity[..n_fluid].copy_from_slice(&self.state.velocity[..n_fluid]);
            p.density[..n_fluid].copy_from_slice(&self.state.density[..n_fluid]);
        }
        self.evaluation += 1;
        Ok(0)
    }

    /// Lind et al.'s shift with the concentration gradient of the last evaluation.
    fn shift(&mut self, world: &mut World<D>, context: &StepContext) -> Result<u32, SimulationError> {
        let Some(shifting) = self.options.shifting else { return Ok(0) };
        let n_fluid = world.fluid_count();
        let particles = &mut world.particles;
        shifting.apply(
            &world.domain,
            world.kernel.h() * context.dt,
            &particles.velocity[..n_fluid],
            &self.concentration_gradient,
            None,
            &mut particles.position[..n_fluid],
        );
        Ok(0)
    }

    /// The step's pressures by Tait's equation and volumes `V = m/ρ`.
    fn pressures_and_volumes(&mut self, world: &mut World<D>, _: &StepContext) -> Result<u32, SimulationError> {
        let n_fluid = world.fluid_count();
        let eos = self.options.equation_of_state;
        let p = &mut world.particles;
        let (mass, density) = (&p.mass, &p.density);
        eos.pressures(&density[..n_fluid], &mut p.pressure[..n_fluid]);
        p.volume[..n_fluid]
            .par_iter_mut()
            .zip(mass.par_iter().zip(density.par_iter()))
            .for_each(|(v, (&m, &rho))| *v = m / rho);
        Ok(0)
    }
}

impl<const D: usize> Steps<D> for Wcsph<D> {
    const NAME: &'static str = "wcsph";

    /// Two (symplectic) or four (Runge–Kutta) evaluations of the rates, each followed by the
    /// integrator's update; then shifting and the equation of state.
    fn plan(&self, world: &World<D>) -> Plan<Self, D> {
        let walls = world.ghosts.is_some();
        let diffusion = self.options.density_diffusion.is_some();
        let mut plan = Plan::new().then_if(walls, Stage::Ghosts, mirror_ghosts);
        for k in 0..self.evaluations() {
            let update: StageFn<Self, D> = match (self.options.integrator, k) {
                (WcsphIntegrator::Symplectic, 0) => Self::half_step,
                (WcsphIntegrator::Symplectic, _) => Self::symplectic_update,
                (WcsphIntegrator::RungeKutta4, _) => Self::runge_kutta_stage,
            };
            plan = plan
                .then(Stage::NeighbourSearch, Self::rebuild_if_beyond_skin)
                .then(Stage::EquationOfState, Self::state_pressures)
                .then_if(walls, Stage::Ghosts, Self::ghosts_of_state)
                .then_if(diffusion, Stage::DensityGradient, Self::density_gradient)
                .then(Stage::Interactions, Self::interactions)
                .then(Stage::Integrate, update);
        }
        plan.then_if(self.options.shifting.is_some(), Stage::Shifting, Self::shift)
            .then(Stage::EquationOfState, Self::pressures_and_volumes)
    }

    /// Work arrays sized, and the step's start state `(r^n, u^n, ρ^n)` copied.
    fn prepare(&mut self, world: &World<D>) {
        let n_fluid = world.fluid_count();
        self.evaluation = 0;
        self.state.resize(world.particles.len());
        self.start.resize(n_fluid);
        self.rates.acceleration.resize(n_fluid, Vector::<D>::zeros());
        self.rates.density_rate.resize(n_fluid, 0.0);
        let p = &world.particles;
        for state in [&mut self.start, &mut self.state] {
            state.position[..n_fluid].copy_from_slice(&p.position[..n_fluid]);
            state.velocity[..n_fluid].copy_from_slice(&p.velocity[..n_fluid]);
            state.density[..n_fluid].copy_from_slice(&p.density[..n_fluid]);
        }
        if self.options.shifting.is_some() {
            self.concentration_gradient.resize(n_fluid, Vector::<D>::zeros());
        }
        if self.options.integrator == WcsphIntegrator::RungeKutta4 {
            self.sum.resize(n_fluid);
            self.sum_acceleration.resize(n_fluid, Vector::<D>::zeros());
        }
    }

    fn sound_speed(&self) -> Option<f64> {
        Some(self.options.equation_of_state.sound_speed)
    }
}

/// The time integrator of the weakly-compressible scheme.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WcsphIntegrator {
    /// The symplectic predictor–corrector of Monaghan (2005) as in DualSPHysics: two
    /// evaluations of the rates per step.
    #[default]
    Symplectic,
    /// The classical fourth-order Runge–Kutta of the paper's comparisons: four evaluations.
    #[serde(rename = "rk4")]
    RungeKutta4,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_density_gradient_is_renormalised_only_where_the_moment_is_well_conditioned() {
        let plain = Vector::<3>::new(3.0, -2.0, 0.5);
        // A truncated support (a free surface above): renormalised, exactly L_iᵀ g_i.
        let surface = Matrix::<3>::from_diagonal(&Vector::<3>::new(1.0, 1.0, 0.5));
        let renormalised = renormalised_density_gradient(&surface, plain);
        assert!((renormalised - Vector::<3>::new(3.0, -2.0, 1.0)).norm() < 1e-12, "{renormalised}");
        // A film one layer thick (M_zz ≈ 0, invertible in floating point): the plain gradient,
        // not one amplified 10¹⁰ times.
        let film = Matrix::<3>::from_diagonal(&Vector::<3>::new(1.0, 1.0, 1e-10));
        assert_eq!(renormalised_density_gradient(&film, plain), plain);
        // Just inside and just outside Marrone's bound of jets and drops.
        let near = |lambda: f64| Matrix::<3>::from_diagonal(&Vector::<3>::new(1.0, lambda, 1.0));
        assert_eq!(renormalised_density_gradient(&near(0.9999 * RENORMALISABLE_ABOVE), plain), plain);
        let kept = renormalised_density_gradient(&near(1.0001 * RENORMALISABLE_ABOVE), plain);
        assert!((kept.y - plain.y / (1.0001 * RENORMALISABLE_ABOVE)).abs() < 1e-9, "{kept}");
        // A non-symmetric moment with a small singular value is refused by its symmetric part.
        let sheared = Matrix::<3>::new(1.0, 4.0, 0.0, 0.0, 0.05, 0.0, 0.0, 0.0, 1.0);
        assert_eq!(renormalised_density_gradient(&sheared, plain), plain);
    }
}
