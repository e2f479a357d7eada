//! The scene: grid, materials, bodies, walls and solver settings, with the state a step
//! advances: its counters ([`counters`]) and its step-size controller ([`StepSize`]).
//! The step itself, its stages and its plan are in `pipeline`.

use std::collections::HashMap;

use crate::body::Body;
use crate::contact::Contact;
use crate::error::{check_range, Error, Result};
use crate::grid::Grid;
use crate::material::Material;
use crate::math::Vec2;
use crate::mpm::{BodySolver, StepParams};
pub mod counters;
mod step_size;

use crate::settings::SolverSettings;
use crate::wall::Wall;
use counters::{Counters, StepReport};
pub use step_size::{StepSize, DT_GROWTH};

/// Adds `v` to the entry `key` of a list of named totals, or appends it: the lists keep
/// the order in which their keys were first met.
pub(crate) fn tally<T: std::ops::AddAssign>(list: &mut Vec<(String, T)>, key: &str, v: T) {
    match list.iter_mut().find(|(k, _)| k == key) {
        Some((_, t)) => *t += v,
        None => list.push((key.to_string(), v)),
    }
}

/// The automatic θ of the Moreau–Jean scheme for a step h (s) and the explicit step t_e
/// (s): θ = ½ + ½ h/(h + t_e), in (½, 1).
///
/// The θ-scheme multiplies an undamped mode of frequency ω by a factor that tends to
/// −(1 − θ)/θ as ωh → ∞: with θ = ½ the modes the step cannot resolve (ωh ≫ 1: the
/// grid's elastic modes, of ω up to ≈ 2/t_e, and the chatter of contacts) ring at full
/// amplitude, sign alternating each step, forever. At steps of many t_e this pumps
/// spurious motion into a packing; with the straight-line position update x ← x + Δu a
/// body spinning by ωh per step also gains the area fraction (ωh)² per step that no
/// stress resists. With θ(h) the amplification of those modes tends to (1 − θ)/θ = t_e/(2h + t_e), so
/// h ≫ t_e gives backward Euler (θ → 1, L-stable), while as h → 0, θ − ½ ≈ h/(2 t_e)
/// is of the order of h: the numerical damping of a resolved mode, ζ ≈ (θ − ½) ωh/2,
/// vanishes like h², and the scheme stays second-order accurate.
pub fn auto_theta(dt: f64, explicit_step: f64) -> f64 {
    if !(dt.is_finite() && explicit_step.is_finite() && explicit_step > 0.0) {
        return 1.0;
    }
    0.5 + 0.5 * dt / (dt + explicit_step)
}

/// Fewest cells across a body that [`Scene::check`] accepts without a warning.
pub const MIN_CELLS_ACROSS: f64 = 4.0;
/// Most cells a point or wall may travel in one step before [`Scene::check`] warns.
pub const MAX_CELLS_PER_STEP: f64 = 1.0;

/// A complete simulation state.
pub struct Scene {
    pub grid: Grid,
    pub settings: SolverSettings,
    /// Body force per unit mass (m/s²).
    pub gravity: Vec2,
    /// Coulomb coefficient between bodies (-).
    pub friction: f64,
    pub materials: Vec<Material>,
    pub bodies: Vec<Body>,
    pub walls: Vec<Wall>,
    /// Simulated time (s).
    pub time: f64,
    /// Steps taken.
    pub step_count: u64,
    pub counters: Counters,
    pub last: StepReport,
    /// Contacts of the last step with their impulses.
    pub contacts: Vec<Contact>,
    /// Steps whose contact solve hit the iteration cap.
    pub contact_failures: u64,
    /// Relative Newton residuals of the last step, one per residual evaluation after the
    /// first solve (the sequence whose last entry is `last.newton_residual`); empty for a
    /// linear step. For convergence studies and tests.
    pub newton_history: Vec<f64>,
    /// The adaptive step-size controller (see `SolverSettings::dt_min`).
    pub step_size: StepSize,
    pub(crate) solvers: Vec<BodySolver>,
    pub(crate) warm: HashMap<(i64, usize, usize), [f64; 2]>,
}

impl Scene {
    /// An empty scene on a grid of `cell` (m).
    pub fn new(cell: f64, settings: SolverSettings) -> Result<Scene> {
        check_range("cell", cell, Some((0.0, false)), None, "m")?;
        settings.validate()?;
        // Bodies run in parallel with rayon; each factorisation stays sequential.
        faer::set_global_parallelism(faer::Par::Seq);
        Ok(Scene {
            grid: Grid { cell },
            settings,
            gravity: Vec2::zeros(),
            friction: 0.0,
            materials: Vec::new(),
            bodies: Vec::new(),
            walls: Vec::new(),
            time: 0.0,
            step_count: 0,
            counters: Counters::default(),
            last: StepReport::default(),
            contacts: Vec::new(),
            contact_failures: 0,
            newton_history: Vec::new(),
            step_size: StepSize::new(settings.dt),
            solvers: Vec::new(),
            warm: HashMap::new(),
        })
    }

    /// Adds a material, returning its index.
    pub fn add_material(&mut self, m: Material) -> usize {
        self.materials.push(m);
        self.materials.len() - 1
    }

    /// Adds a disc of radius `radius` (m) at `center` (m) with initial `velocity` (m/s).
    pub fn add_disc(
        &mut self,
        center: Vec2,
        radius: f64,
        material: usize,
        velocity: Vec2,
    ) -> Result<usize> {
        let m = self.materials.get(material).ok_or_else(|| {
            Error::range(
                "material",
                material,
                &format!("allowed 0 to {}", self.materials.len().max(1) - 1),
            )
        })?;
        let id = self.bodies.len();
        let b = Body::disc(
            id,
            material,
            m.density(),
            center,
            radius,
            self.grid.cell,
            self.settings.points_per_cell,
            velocity,
        )?;
        self.bodies.push(b);
        self.solvers.push(BodySolver::default());
        Ok(id)
    }

    /// Adds a body built by hand (points placed anywhere, e.g. for tests or imported
    /// geometry), with the solver workspace every body needs. Its `id` is set to its index.
    /// The material must exist and the body must have at least one point; its `surface`
    /// (closed CCW polyline) is what contact detection sees.
    pub fn add_body(&mut self, mut body: Body) -> Result<usize> {
        if body.material >= self.materials.len() {
            return Err(Error::range(
                "material",
                body.material,
                &format!("allowed 0 to {}", self.materials.len().max(1) - 1),
            ));
        }
        if body.points.is_empty() {
            return Err(Error::Scene(
                "a body needs at least one material point".into(),
            ));
        }
        let id = self.bodies.len();
        body.id = id;
        self.bodies.push(body);
        self.solvers.push(BodySolver::default());
        Ok(id)
    }

    /// Adds a rigid wall through `point` with inward `normal`.
    pub fn add_wall(&mut self, point: Vec2, normal: Vec2, friction: f64) -> Result<usize> {
        let id = self.walls.len();
        self.walls.push(Wall::new(id, point, normal, friction)?);
        Ok(id)
    }

    /// The settings every stage of a step of `dt` (s) needs. Public only so that benches
    /// time the stages with the step's own parameters.
    #[doc(hidden)]
    pub fn step_params(&self, dt: f64) -> StepParams {
        StepParams {
            dt,
            theta: self.theta_at(dt),
            flip: self.settings.flip,
            kinematics: self.settings.kinematics,
            gravity: self.gravity,
            ghost_penalty: self.settings.ghost_penalty,
            ghost_hold: self.settings.ghost_hold,
            explicit_step: self.explicit_step(),
        }
    }

    /// θ of a step of `dt` (s): the fixed `settings.theta`, or [`auto_theta`] with the
    /// scene's explicit limit (θ = 1 without materials).
    pub fn theta_at(&self, dt: f64) -> f64 {
        self.settings
            .theta
            .unwrap_or_else(|| auto_theta(dt, self.explicit_step()))
    }

    /// The explicit limit t_e = cell/c_p (s) that θ and the contacts' overlap recovery
    /// scale with; infinite without materials (where [`Scene::explicit_limit`] divides by
    /// a tiny speed instead).
    fn explicit_step(&self) -> f64 {
        if self.max_wave_speed() > 0.0 {
            self.explicit_limit()
        } else {
            f64::INFINITY
        }
    }

    /// Sizes of the per-body systems: (mean unknowns, largest unknowns, mean half-bandwidth).
    pub fn solver_summary(&self) -> String {
        let n = self.solvers.len().max(1) as f64;
        let nd: Vec<usize> = self.solvers.iter().map(|s| s.ndof()).collect();
        let bw: Vec<usize> = self.solvers.iter().map(|s| s.bandwidth()).collect();
        format!(
            "unknowns per body: mean {:.0}, max {}; half-bandwidth: mean {:.0}, max {}",
            nd.iter().sum::<usize>() as f64 / n,
            nd.iter().max().unwrap_or(&0),
            bw.iter().sum::<usize>() as f64 / n,
            bw.iter().max().unwrap_or(&0)
        )
    }

    /// Total number of material points.
    pub fn point_count(&self) -> usize {
        self.bodies.iter().map(|b| b.points.len()).sum()
    }

    /// Largest P-wave speed of the scene's materials (m/s).
    pub fn max_wave_speed(&self) -> f64 {
        self.materials
            .iter()
            .map(|m| m.p_wave_speed())
            .fold(0.0, f64::max)
    }

    /// The explicit stability limit cell/c_p (s), for comparison with the implicit dt.
    pub fn explicit_limit(&self) -> f64 {
        self.grid.cell / self.max_wave_speed().max(1e-300)
    }

    /// Checks the scene before stepping; returns one warning per problem found (empty when
    /// none). The run goes on: these are accuracy warnings, not errors.
    ///
    /// - Resolution: a body less than [`MIN_CELLS_ACROSS`] cells across (diameter of the
    ///   disc of its area) is coarser than the cubic B-spline stencil, which spans 4 cells:
    ///   no node of such a body sees a full support of its own points, so its stiffness,
    ///   its boundary and the node-based contact gaps are all set by partly filled cells.
    /// - Speed: points or walls moving more than [`MAX_CELLS_PER_STEP`] cell in one step of
    ///   `dt` (fastest body point or wall). The step is linearised on the grid and
    ///   contact gaps of the start of the step: the candidates within 0.1 cell plus two
    ///   steps of approach are found, but a point that crosses a cell ends in a different
    ///   stencil and the Signorini condition is imposed with a stale normal and gap.
    pub fn check(&self) -> Vec<String> {
        let mut w = Vec::new();
        let cell = self.grid.cell;
        let smallest = self
            .bodies
            .iter()
            .map(|b| {
                let a: f64 = b.points.volume0.iter().sum();
                (b.id, 2.0 * (a / std::f64::consts::PI).sqrt())
            })
            .min_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((id, d)) = smallest {
            if d / cell < MIN_CELLS_ACROSS {
                w.push(format!(
                    "body {id} is {:.1} cells across (diameter {d:e} m, cell {cell:e} m): \
                     below {MIN_CELLS_ACROSS} cells its stiffness and contacts are not \
                     resolved; use cell ≤ {:e} m",
                    d / cell,
                    d / MIN_CELLS_ACROSS
                ));
            }
        }
        let v_points = self
            .bodies
            .iter()
            .flat_map(|b| b.points.velocity.iter())
            .map(|v| v.norm())
            .fold(0.0, f64::max);
        let v_walls = self
            .walls
            .iter()
            .map(|w| w.velocity.norm())
            .fold(0.0, f64::max);
        let v = v_points.max(v_walls);
        let dt = self.settings.dt;
        if v * dt > MAX_CELLS_PER_STEP * cell {
            w.push(format!(
                "at {v:e} m/s (fastest {}) a step of dt = {dt:e} s moves {:.2} cells; \
                 contact and transfer follow at most {MAX_CELLS_PER_STEP} cell per step: \
                 use dt ≤ {:e} s",
                if v_walls >= v_points { "wall" } else { "point" },
                v * dt / cell,
                MAX_CELLS_PER_STEP * cell / v
            ));
        }
        w
    }

    /// Total linear momentum (kg·m/s per m).
    pub fn momentum(&self) -> Vec2 {
        self.bodies.iter().map(|b| b.momentum()).sum()
    }

    /// Total kinetic energy (J/m).
    pub fn kinetic_energy(&self) -> f64 {
        self.bodies.iter().map(|b| b.kinetic_energy()).sum()
    }
}
