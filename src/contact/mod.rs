//! Contact Dynamics between bodies and with rigid walls (docs/design.md, step 3).
//!
//! Candidate contacts are the bodies' boundary markers (one in
//! [`detect::MARKERS_PER_CONTACT`], about one per cell; between bodies optionally denser,
//! `ContactSettings::body_marker_spacing`): a marker of body `b` near the
//! boundary polyline of another body `a`, or near a wall. The gap is the signed distance
//! of the marker to the partner's boundary, so contact starts when the boundaries touch.
//! The marker's velocity is interpolated from its body's grid with the same renormalised
//! spline weights that move it (`BodySolver::grid_to_particle`), and the partner's velocity
//! at the nearest boundary point likewise, so the gap the contact law closes is exactly the
//! gap the boundaries close in the step (to first order in the step). In each body pair
//! the smaller body carries the markers and the larger one the polyline, or both carry
//! markers ([`BodyPairing`], see `detect::body_contacts`). Local velocities u = Hᵀv, the Delassus operator
//! W = HᵀM̂⁻¹H is built by back-substitution with each body's factor, and Signorini +
//! Coulomb are solved by nonlinear Gauss–Seidel (as in LMGC90/Siconos), then
//! v = v_free + M̂⁻¹H r.

pub mod delassus;
pub mod detect;
pub mod law;
pub mod mprgp;
pub mod newton;
pub mod nlgs;
pub mod problem;
pub mod solve;

use crate::math::Vec2;
pub use crate::mpm::NodeWeights;

/// The first partner of a contact: another body or a wall.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Partner {
    Body { body: usize },
    Wall { wall: usize },
}

/// One marker-based contact between partner `a` and body `b`. The impulse r = (r_n, r_t)
/// (N·s/m) acts on `b` as r_n n + r_t t at its marker and on `a` as the opposite at the
/// nearest point of its boundary; the local velocity is that of `b` relative to `a`.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Contact {
    pub a: Partner,
    pub b: usize,
    /// Index of the boundary marker of body `b`.
    pub marker: usize,
    /// Position of the marker at the start of the step (m).
    pub point: Vec2,
    /// Interpolation weights of the marker on `b`'s nodes.
    pub weights_b: NodeWeights,
    /// Interpolation weights of the nearest boundary point on `a`'s nodes (unused for a
    /// wall).
    pub weights_a: NodeWeights,
    /// Unit normal, from `a` to `b` (the partner's outward normal).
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

/// Key of a contact from one step to the next: (partner a: body index, or −1 − wall
/// index; body b; boundary marker of b).
pub type WarmKey = (i64, usize, usize);

impl Contact {
    /// Unit tangent t = n rotated by +90°.
    pub fn tangent(&self) -> Vec2 {
        Vec2::new(-self.normal.y, self.normal.x)
    }

    /// Key identifying the same contact from one step to the next (warm start): markers
    /// keep their index for the whole run.
    pub fn key(&self) -> WarmKey {
        let a = match self.a {
            Partner::Body { body } => body as i64,
            Partner::Wall { wall } => -1 - wall as i64,
        };
        (a, self.b, self.marker)
    }
}

/// Settings of the contact solver (script-visible).
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct ContactSettings {
    /// Convergence tolerance: largest violation of the contact laws in velocity, relative
    /// to the largest free velocity or bias of the contacts (-). See `nlgs`.
    pub tolerance: f64,
    /// Iteration cap of the Gauss–Seidel sweeps.
    pub max_iterations: usize,
    /// Relaxation ω ∈ (0, 2) of the local updates (-).
    pub relaxation: f64,
    /// Markers whose gap exceeds this many cells (plus what they can close in two steps
    /// at their approach speed) are not candidates (-).
    pub gap_cells: f64,
    /// Overlap of the boundaries that a contact tolerates without pushing the bodies
    /// apart (cells). Larger values damp resting contacts better; the tolerated overlap
    /// shows up as extra approach (about one slop per contact).
    #[serde(default = "default_slop_cells")]
    pub slop_cells: f64,
    /// Which boundary markers carry the contacts of a body pair (see [`BodyPairing`]).
    #[serde(default)]
    pub pairing: BodyPairing,
    /// Spacing of the body–body contact markers, in boundary markers (a quarter cell
    /// each): 4 = one contact per cell (the default), 2 = every half cell (scene key
    /// `body_contact_spacing`, in cells). See `detect::body_contacts`.
    #[serde(default = "default_body_marker_spacing")]
    pub body_marker_spacing: usize,
    /// Which method solves the contact problem (see [`ContactSolver`]).
    #[serde(default)]
    pub solver: ContactSolver,
}

/// The method of the contact solve (scene key `contact_solver`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ContactSolver {
    /// Nonlinear Gauss–Seidel alone ([`nlgs`]).
    Nlgs,
    /// Semismooth Newton ([`newton`]), then MPRGP, then NLGS (see [`solve`]).
    Newton,
    /// NLGS for half the cap (less when it stalls), then Newton, MPRGP and NLGS (see
    /// [`solve`]): the default.
    #[default]
    Auto,
    /// MPRGP on the contact QP with the Tresca fixed point for friction ([`mprgp`]),
    /// then Newton, then NLGS (see [`solve`]).
    Mprgp,
}

impl crate::names::Named for ContactSolver {
    const NAMES: &'static [(&'static str, Self)] = &[
        ("nlgs", ContactSolver::Nlgs),
        ("newton", ContactSolver::Newton),
        ("auto", ContactSolver::Auto),
        ("mprgp", ContactSolver::Mprgp),
    ];
}

fn default_body_marker_spacing() -> usize {
    detect::MARKERS_PER_CONTACT
}

/// Which markers carry the contacts between two bodies (scene key `body_contact`; see
/// `detect::body_contacts` for the measured trade-off).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum BodyPairing {
    /// The smaller body's markers on the larger body's boundary polyline only.
    #[default]
    OneWay,
    /// Both bodies' markers on the other's polyline.
    TwoWay,
}

impl crate::names::Named for BodyPairing {
    const NAMES: &'static [(&'static str, Self)] = &[
        ("one_way", BodyPairing::OneWay),
        ("two_way", BodyPairing::TwoWay),
    ];
}

fn default_slop_cells() -> f64 {
    1e-3
}

impl Default for ContactSettings {
    fn default() -> Self {
        ContactSettings {
            // Relative to the largest free velocity (docs/decisions.md, "Contact tolerance
            // and iteration cap", has the measurements behind both values).
            tolerance: 1e-4,
            // Long steps make the contact problem stiff: W mixes the rigid modes (1/m)
            // with the deformation (1/(θh)²K).
            max_iterations: 8000,
            relaxation: 1.0,
            gap_cells: 0.1,
            slop_cells: default_slop_cells(),
            pairing: BodyPairing::default(),
            body_marker_spacing: default_body_marker_spacing(),
            solver: ContactSolver::default(),
        }
    }
}

/// What a contact solve reports.
#[derive(Clone, Copy, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct ContactReport {
    pub contacts: usize,
    pub active: usize,
    /// Iterations of the solve: NLGS sweeps, Newton iterations and MPRGP products with W
    /// together (see [`solve`]).
    pub iterations: usize,
    /// Relative residual of the contact laws (see [`nlgs`]).
    pub residual: f64,
    pub converged: bool,
    /// Semismooth Newton iterations among `iterations`.
    #[serde(default)]
    pub newton: usize,
    /// MPRGP products with W among `iterations`.
    #[serde(default)]
    pub mprgp: usize,
}
