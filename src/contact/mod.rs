//! Contact Dynamics between bodies and with rigid walls (DESIGN step 3).
//!
//! Candidate contacts are grid nodes: a node shared by two bodies, or a body node near a
//! wall. The gap is measured between the bodies' boundaries (signed distances of the node
//! to each boundary, summed), so contact does not switch on while the bodies are still a
//! spline support apart. Local velocities u = Hᵀv, the Delassus operator W = HᵀM̂⁻¹H is
//! built by back-substitution with each body's factor, and Signorini + Coulomb are solved
//! by nonlinear Gauss–Seidel (as in LMGC90/Siconos), then v = v_free + M̂⁻¹H r.

pub mod delassus;
pub mod detect;
pub mod law;
pub mod nlgs;

use crate::math::Vec2;

/// The first partner of a contact: another body (at one of its active nodes) or a wall.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Partner {
    Body { body: usize, slot: usize },
    Wall { wall: usize },
}

/// One node-based contact between partner `a` and body `b`. The impulse r = (r_n, r_t)
/// (N·s/m) acts on `b` as r_n n + r_t t and on `a` as the opposite; the local velocity is
/// that of `b` relative to `a` at the node.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Contact {
    pub a: Partner,
    pub b: usize,
    /// Active-node index of the node in body `b`.
    pub slot_b: usize,
    /// Global grid node (integer coordinates).
    pub node: [i64; 2],
    /// Unit normal, from `a` to `b` (m).
    pub normal: Vec2,
    /// Gap between the boundaries at the start of the step (m); negative = overlap.
    pub gap: f64,
    /// Coulomb coefficient.
    pub friction: f64,
    /// Signorini bias: the condition is u_n + bias ≥ 0, with bias = g*/(hθ) and
    /// g* = g + h(1−θ)u_nⁿ, so that an open gap is ≥ 0 at the end of the step; a closed
    /// contact (g* < 0) gets bias 0 (no further approach) until its overlap exceeds
    /// `ContactSettings::slop_cells`, beyond which it is pushed back (see `detect::bias`).
    pub bias: f64,
    /// Velocity of partner `a` when it is a wall (m/s).
    pub wall_velocity: Vec2,
    /// Impulse (normal, tangential) (N·s/m).
    pub impulse: [f64; 2],
    /// Local velocity of the free motion (normal, tangential) (m/s).
    pub u_free: [f64; 2],
}

impl Contact {
    /// Unit tangent t = n rotated by +90°.
    pub fn tangent(&self) -> Vec2 {
        Vec2::new(-self.normal.y, self.normal.x)
    }

    /// Key identifying the same contact from one step to the next (warm start).
    pub fn key(&self) -> (i64, usize, [i64; 2]) {
        let a = match self.a {
            Partner::Body { body, .. } => body as i64,
            Partner::Wall { wall } => -1 - wall as i64,
        };
        (a, self.b, self.node)
    }
}

/// Settings of the contact solver (script-visible).
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct ContactSettings {
    /// Convergence tolerance on ‖Δr‖/‖r‖ over one sweep (-).
    pub tolerance: f64,
    /// Iteration cap of the Gauss–Seidel sweeps.
    pub max_iterations: usize,
    /// Relaxation ω ∈ (0, 2) of the local updates (-).
    pub relaxation: f64,
    /// Nodes whose gap exceeds this many cells (plus what they can close in two steps at
    /// their approach speed) are not candidates (-).
    pub gap_cells: f64,
    /// Overlap of the boundaries that a contact tolerates without pushing the bodies
    /// apart (cells). Larger values damp resting contacts better; the tolerated overlap
    /// shows up as extra approach (about one slop per contact).
    #[serde(default = "default_slop_cells")]
    pub slop_cells: f64,
}

fn default_slop_cells() -> f64 {
    1e-3
}

impl Default for ContactSettings {
    fn default() -> Self {
        ContactSettings {
            tolerance: 1e-6,
            max_iterations: 2000,
            relaxation: 1.0,
            gap_cells: 0.1,
            slop_cells: default_slop_cells(),
        }
    }
}

/// What a contact solve reports.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct ContactReport {
    pub contacts: usize,
    pub active: usize,
    pub iterations: usize,
    pub residual: f64,
    pub converged: bool,
}
