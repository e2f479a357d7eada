//! The stages of one step attempt as functions of what they read and write, in the order
//! [`Scene::step`](crate::Scene::step) calls them (docs/design.md, "Method"). Each works on
//! all bodies, in parallel over bodies (rayon). They are public so that benches and
//! studies time the stages the step runs, not copies of them.

use std::collections::HashMap;

use rayon::prelude::*;

use crate::body::Body;
use crate::contact::delassus::{self, BodyDelassus, Entry};
use crate::contact::{detect, solve, Contact, ContactReport, ContactSettings, WarmKey};
use crate::error::Result;
use crate::material::Material;
use crate::math::Vec2;
use crate::mpm::{BodySolver, StepParams};
use crate::wall::Wall;

/// Nodal values of every body, one vector per body.
pub type Nodal<T> = Vec<Vec<T>>;

/// Particle → grid for every body: nodal mass, vⁿ, fⁿ and body force (paper §2.2),
/// with each body's volumetric option. `gravity` (m/s²) is zero when the plan has none.
pub fn particle_to_grid(
    solvers: &mut [BodySolver],
    bodies: &[Body],
    materials: &[Material],
    cell: f64,
    gravity: Vec2,
) {
    solvers
        .par_iter_mut()
        .zip(bodies.par_iter())
        .for_each(|(s, b)| {
            s.particle_to_grid_with(b, cell, gravity, materials[b.material].volumetric())
        });
}

/// What contact detection needs besides the bodies and their solvers.
pub struct DetectionInput<'a> {
    /// The walls, when the plan has them (empty otherwise).
    pub walls: &'a [Wall],
    /// Detect body–body contacts (the plan's `body_contact`).
    pub body_contact: bool,
    /// Contacts are 2D (the plan's `friction`): warm starts keep their tangential part.
    pub friction: bool,
    /// Coulomb coefficient between bodies (-).
    pub body_friction: f64,
    /// Grid spacing (m).
    pub cell: f64,
    /// Impulses of the last accepted step, by contact key (N·s/m).
    pub warm: &'a HashMap<WarmKey, [f64; 2]>,
}

/// Wall and body–body contacts at the boundary markers, warm-started with the impulses
/// of the last accepted step.
pub fn detect_contacts(
    bodies: &[Body],
    solvers: &[BodySolver],
    input: &DetectionInput,
    p: &StepParams,
    settings: &ContactSettings,
) -> Vec<Contact> {
    let mut contacts: Vec<Contact> = Vec::new();
    if !input.walls.is_empty() {
        let planes: Vec<_> = input.walls.iter().map(|w| w.plane()).collect();
        contacts.extend(detect::wall_contacts(
            bodies, solvers, &planes, input.cell, p, settings,
        ));
    }
    if input.body_contact {
        contacts.extend(detect::body_contacts(
            bodies,
            solvers,
            input.cell,
            input.body_friction,
            p,
            settings,
        ));
    }
    for c in contacts.iter_mut() {
        if let Some(r) = input.warm.get(&c.key()) {
            c.impulse = *r;
            if !input.friction {
                c.impulse[1] = 0.0;
            }
        }
    }
    contacts
}

/// The material at the iterate `v` for every body: trial stresses and tangents, and the
/// residual R(v) without contact (N·s/m per dof, interleaved x, y).
pub fn material(
    solvers: &mut [BodySolver],
    bodies: &[Body],
    materials: &[Material],
    v: &Nodal<Vec2>,
    p: &StepParams,
) -> Nodal<f64> {
    solvers
        .par_iter_mut()
        .zip(bodies.par_iter())
        .zip(v.par_iter())
        .map(|((s, b), vb)| s.residual(b, &materials[b.material], vb, p))
        .collect()
}

/// The relative Newton residual |R(v) − H r| / (|H r| + Σ scale): the residual of the
/// momentum balance with the contact impulses `hr` of the last solve (N·s/m per node),
/// relative to the momentum and impulses in play.
pub fn newton_residual(
    solvers: &[BodySolver],
    res: &Nodal<f64>,
    hr: &Nodal<Vec2>,
    v: &Nodal<Vec2>,
    p: &StepParams,
) -> f64 {
    let (mut r2, mut s2) = (0.0, 0.0);
    for (bi, rb) in res.iter().enumerate() {
        for (i, h) in hr[bi].iter().enumerate() {
            let rx = rb[2 * i] - h.x;
            let ry = rb[2 * i + 1] - h.y;
            r2 += rx * rx + ry * ry;
            s2 += h.norm_squared();
        }
        let sc = solvers[bi].residual_scale(&v[bi], p);
        s2 += sc * sc;
    }
    r2.sqrt() / s2.sqrt().max(1e-300)
}

/// Assembles and factorises every body's iteration matrix M̂ = M + θ²h²K_T (`step`
/// only names a failure).
pub fn factorize(
    solvers: &mut [BodySolver],
    bodies: &[Body],
    p: &StepParams,
    step: u64,
) -> Result<()> {
    solvers
        .par_iter_mut()
        .zip(bodies.par_iter())
        .map(|(s, b)| s.factorize(b, p, step))
        .collect::<Result<()>>()
}

/// Free velocity of every body, v_free = v − M̂⁻¹ R(v) (m/s): the velocity without
/// contact impulses.
pub fn free_velocity(solvers: &[BodySolver], v: &Nodal<Vec2>, res: Nodal<f64>) -> Nodal<Vec2> {
    solvers
        .par_iter()
        .zip(v.par_iter())
        .zip(res.into_par_iter())
        .map(|((s, vb), mut rb)| {
            s.solve_in_place(&mut rb, 1);
            vb.iter()
                .enumerate()
                .map(|(i, vi)| vi - Vec2::new(rb[2 * i], rb[2 * i + 1]))
                .collect()
        })
        .collect()
}

/// The Delassus operator W = HᵀM̂⁻¹H of the contacts by back-substitution with each
/// body's factor, and the contacts' free local velocities Hᵀv_free (paper §2.3).
/// `dims` is 2 with friction, 1 without.
pub fn delassus_operator(
    contacts: &mut [Contact],
    solvers: &[BodySolver],
    v_free: &Nodal<Vec2>,
    dims: usize,
) -> (Vec<BodyDelassus>, Vec<Vec<Entry>>) {
    let (ops, entries) = delassus::build(contacts, solvers, dims);
    delassus::free_velocities(contacts, v_free, &entries, dims);
    (ops, entries)
}

/// The contact impulses: Signorini (and Coulomb) laws solved on the Delassus operator by
/// the method of `settings.solver` (NLGS, semismooth Newton, MPRGP, or NLGS with the
/// other two after it; see [`solve`]), warm-started with the contacts' impulses;
/// `newton_first` as in [`solve::solve_with`].
pub fn contact_solve(
    contacts: &mut [Contact],
    ops: &[BodyDelassus],
    entries: &[Vec<Entry>],
    settings: &ContactSettings,
    newton_first: bool,
) -> ContactReport {
    solve::solve_with(contacts, ops, entries, settings, newton_first)
}

/// The velocity with the contact impulses, v = v_free + M̂⁻¹ H r (m/s).
pub fn apply_impulses(
    v_free: Nodal<Vec2>,
    ops: &[BodyDelassus],
    solvers: &[BodySolver],
    contacts: &[Contact],
) -> Nodal<Vec2> {
    v_free
        .into_par_iter()
        .zip(ops.par_iter())
        .zip(solvers.par_iter())
        .map(|((mut vb, op), s)| {
            delassus::apply_impulses(op, contacts, s, &mut vb);
            vb
        })
        .collect()
}

/// The nodal contact impulses H r of every body (N·s/m per node), for the next Newton
/// residual.
pub fn nodal_impulses(
    ops: &[BodyDelassus],
    solvers: &[BodySolver],
    contacts: &[Contact],
) -> Nodal<Vec2> {
    ops.iter()
        .zip(solvers)
        .map(|(op, s)| delassus::nodal_impulses(op, contacts, s.nodes.len()))
        .collect()
}

/// Grid → particle for every body with the final iterate `v`: velocities, positions,
/// volumes (Eq. 4), stresses and boundary markers.
pub fn grid_to_particle(
    solvers: &[BodySolver],
    bodies: &mut [Body],
    v: &Nodal<Vec2>,
    p: &StepParams,
    cell: f64,
) {
    solvers
        .par_iter()
        .zip(bodies.par_iter_mut())
        .zip(v.par_iter())
        .for_each(|((s, b), vb)| s.grid_to_particle(b, vb, p, cell));
}
