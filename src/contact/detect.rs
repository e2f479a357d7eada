//! Contact detection: boundary markers near a partner's boundary (docs/design.md, step 3).
//!
//! Every contact marker of a body (one boundary marker in [`MARKERS_PER_CONTACT`]) is a
//! candidate against each wall: its gap is its signed distance to the wall plane. In a
//! pair of bodies, the markers (one in `ContactSettings::body_marker_spacing`) of the
//! smaller body (and, with `BodyPairing::TwoWay`, those
//! of the larger one too) are candidates against the partner's boundary polyline: the gap
//! is the signed distance to it, with the partner's outward normal at the nearest point
//! (see [`body_contacts`]). Contact therefore starts when the boundaries touch, and the
//! marker moves in the step exactly as the contact law assumes (it is advected with the
//! same weights that give its velocity, see `NodeWeights`).

use rayon::prelude::*;

use super::{BodyPairing, Contact, ContactSettings, NodeWeights, Partner};
use crate::body::{nearest_on_polyline, Body};
use crate::math::Vec2;
use crate::mpm::{BodySolver, StepParams};
use crate::wall::WallPlane;

/// Deepest overlap still detected (cells): beyond it a marker is taken to be on the far
/// side of a thin partner rather than inside it. Overlaps stay two orders of magnitude
/// below this (the bias law pushes them out), so it only bounds the search.
const MAX_OVERLAP_CELLS: f64 = 0.5;

/// Signorini bias of a contact: the condition is u_n + bias ≥ 0 on the end-of-step normal
/// velocity. With g* = g + h(1−θ)u_nⁿ, the gap at the end of the step if u_n were zero,
/// and `slop` the tolerated overlap (m):
/// - g* ≥ 0: bias = g*/(hθ): an open gap may close to exactly zero within the step;
/// - −slop ≤ g* < 0: bias = 0: a closed contact may not approach further (Moreau's
///   inelastic impact law), and a small overlap is not pushed out;
/// - g* < −slop: a larger overlap is pushed back toward −slop, gradually: at most
///   [`OVERLAP_RECOVERY`] of the excess and [`recovery_cap`] per step (a speed).
///
/// With slop = 0 (every overlap pushed out at once) resting contacts were unstable: with
/// θ = ½ a closed contact with u_nⁿ < 0 rebounds at +|u_nⁿ|, and an overlap the contact
/// nodes cannot remove (a boundary marker whose motion is interpolated partly from
/// unconstrained nodes, e.g. at a body's corner) is kicked at |g|/(hθ) every step. A
/// block at rest on a wall under gravity bounced off within ~100 steps; see
/// tests/engine/contact/friction.rs, `block_rests_on_a_wall`. In dense packings overlaps of a sizeable
/// fraction of a cell appear; pushing them out in one step takes hundreds of m/s and
/// shattered bodies (non-SPD iteration matrices near Φ = 0.92).
fn bias(gap: f64, un_start: f64, p: &StepParams, slop: f64, cell: f64) -> f64 {
    let g_pred = gap + p.dt * (1.0 - p.theta) * un_start;
    let g = if g_pred >= 0.0 {
        g_pred
    } else if g_pred >= -slop {
        0.0
    } else {
        let excess = -(g_pred + slop);
        -(OVERLAP_RECOVERY * excess).min(recovery_cap(p, cell))
    };
    g / (p.dt * p.theta)
}

/// Fraction of an overlap beyond the slop removed per step (-).
const OVERLAP_RECOVERY: f64 = 1.0;
/// The most of an overlap removed per explicit limit t_e (cells): the push-out speed is
/// at most this many cells per t_e, 0.02 c_p (≈ 3.9 m/s for E = 10 MPa, ν = 0.45, ρ =
/// 1000 kg/m³), whatever the step.
const OVERLAP_RECOVERY_MAX_CELLS: f64 = 0.02;

/// The most of an overlap pushed out in one step of h (m): [`OVERLAP_RECOVERY_MAX_CELLS`]
/// cells per t_e, i.e. 0.02 cell · h/t_e (0.02 cell per step without a scene's t_e).
///
/// A speed, not a length per step, so that the overlap removed in a given time does not
/// depend on the number of steps (docs/decisions.md, "Overlap recovery").
fn recovery_cap(p: &StepParams, cell: f64) -> f64 {
    let per_step = OVERLAP_RECOVERY_MAX_CELLS * cell;
    if p.explicit_step.is_finite() && p.explicit_step > 0.0 {
        per_step * p.dt / p.explicit_step
    } else {
        per_step
    }
}

/// Extra gap window for a marker approaching at normal speed −u_n: what it can close in
/// two steps, so a fast contact is never missed between two detections.
fn window(un0: f64, p: &StepParams) -> f64 {
    2.0 * p.dt * (-un0).max(0.0)
}

/// Fastest nodal speed of a body at the start of the step (m/s).
fn max_speed(solver: &BodySolver) -> f64 {
    solver.v_n.iter().map(|v| v.norm()).fold(0.0, f64::max)
}

/// Candidate contacts between each body's markers and each wall.
pub fn wall_contacts(
    bodies: &[Body],
    solvers: &[BodySolver],
    walls: &[WallPlane],
    cell: f64,
    p: &StepParams,
    settings: &ContactSettings,
) -> Vec<Contact> {
    let gmax = settings.gap_cells * cell;
    let slop = settings.slop_cells * cell;
    bodies
        .par_iter()
        .zip(solvers.par_iter())
        .map(|(body, solver)| {
            let mut out = Vec::new();
            let reach = gmax + 2.0 * p.dt * max_speed(solver);
            for wall in walls {
                let reach = reach + 2.0 * p.dt * wall.velocity.norm();
                for marker in contact_markers(body.surface.len(), MARKERS_PER_CONTACT) {
                    let x = &body.surface[marker];
                    let gap = wall.distance(x);
                    if gap > reach {
                        continue;
                    }
                    let Some(wb) = NodeWeights::at(solver, x, cell) else {
                        continue;
                    };
                    let n = wall.normal;
                    let un0 = (wb.interpolate(&solver.v_n) - wall.velocity).dot(&n);
                    if gap > gmax + window(un0, p) {
                        continue;
                    }
                    out.push(Contact {
                        a: Partner::Wall { wall: wall.id },
                        b: body.id,
                        marker,
                        point: *x,
                        weights_b: wb,
                        weights_a: wb,
                        normal: n,
                        gap,
                        friction: wall.friction,
                        bias: bias(gap, un0, p, slop, cell),
                        wall_velocity: wall.velocity,
                        impulse: [0.0; 2],
                        u_free: [0.0; 2],
                    });
                }
            }
            out
        })
        .flatten()
        .collect()
}

/// Pairs of bodies whose node patches overlap (sweep along x).
pub fn candidate_pairs(solvers: &[BodySolver]) -> Vec<(usize, usize)> {
    let mut order: Vec<usize> = (0..solvers.len()).collect();
    order.sort_by_key(|&i| solvers[i].patch.lo[0]);
    let mut pairs = Vec::new();
    for (k, &i) in order.iter().enumerate() {
        let pi = &solvers[i].patch;
        let xi_hi = pi.lo[0] + pi.size[0] as i64;
        for &j in &order[k + 1..] {
            let pj = &solvers[j].patch;
            if pj.lo[0] >= xi_hi {
                break;
            }
            if pi.overlap(pj).is_some() {
                pairs.push((i.min(j), i.max(j)));
            }
        }
    }
    pairs.sort_unstable();
    pairs
}

/// Candidate contacts of the markers of body `ib` on the boundary of body `ia`.
#[allow(clippy::too_many_arguments)]
fn markers_on_boundary(
    ia: usize,
    ib: usize,
    bodies: &[Body],
    solvers: &[BodySolver],
    cell: f64,
    friction: f64,
    p: &StepParams,
    settings: &ContactSettings,
    speeds: &[f64],
    out: &mut Vec<Contact>,
) {
    let gmax = settings.gap_cells * cell;
    let slop = settings.slop_cells * cell;
    let (sa, sb) = (&solvers[ia], &solvers[ib]);
    let reach = gmax + 2.0 * p.dt * (speeds[ia] + speeds[ib]);
    let search = reach.max(MAX_OVERLAP_CELLS * cell);
    let (lo, hi) = bodies[ia].bounds();
    let (lo, hi) = (lo.add_scalar(-search), hi.add_scalar(search));
    let surface = &bodies[ib].surface;
    for marker in contact_markers(surface.len(), settings.body_marker_spacing) {
        let x = &surface[marker];
        if x.x < lo.x || x.y < lo.y || x.x > hi.x || x.y > hi.y {
            continue;
        }
        let Some(near) = nearest_on_polyline(&bodies[ia].surface, x, search) else {
            continue;
        };
        let gap = near.distance;
        if gap > reach || gap < -MAX_OVERLAP_CELLS * cell {
            continue;
        }
        let (Some(wb), Some(wa)) = (
            NodeWeights::at(sb, x, cell),
            NodeWeights::at(sa, &near.point, cell),
        ) else {
            continue;
        };
        let n = near.normal;
        let un0 = (wb.interpolate(&sb.v_n) - wa.interpolate(&sa.v_n)).dot(&n);
        if gap > gmax + window(un0, p) {
            continue;
        }
        out.push(Contact {
            a: Partner::Body { body: ia },
            b: ib,
            marker,
            point: *x,
            weights_b: wb,
            weights_a: wa,
            normal: n,
            gap,
            friction,
            bias: bias(gap, un0, p, slop, cell),
            wall_velocity: Vec2::zeros(),
            impulse: [0.0; 2],
            u_free: [0.0; 2],
        });
    }
}

/// Candidate contacts between bodies whose node patches overlap: the markers of the
/// smaller body of each pair on the larger one's boundary polyline, and with
/// `BodyPairing::TwoWay` also the larger body's markers on the smaller one's polyline.
///
/// Markers of the smaller body, because its boundary bends more: the larger body's
/// polyline between two of its contact markers would let a small body's corner in.
///
/// One way by default, and one contact per cell (`body_marker_spacing` = 4): two way
/// and denser contacts make nearly dependent constraints that slow the contact solve,
/// and over-constrain coarse bodies (the measurements are in docs/decisions.md,
/// "Body contacts").
pub fn body_contacts(
    bodies: &[Body],
    solvers: &[BodySolver],
    cell: f64,
    friction: f64,
    p: &StepParams,
    settings: &ContactSettings,
) -> Vec<Contact> {
    let pairs = candidate_pairs(solvers);
    // Once per body, not once per pair it belongs to.
    let speeds: Vec<f64> = solvers.par_iter().map(max_speed).collect();
    pairs
        .par_iter()
        .map(|&(i, j)| {
            let mut out = Vec::new();
            // The body with the shorter boundary (the smaller one; the later one on a tie)
            // carries the markers, the other one the polyline they may not cross.
            let (master, slave) = if bodies[i].surface.len() < bodies[j].surface.len() {
                (j, i)
            } else {
                (i, j)
            };
            markers_on_boundary(
                master, slave, bodies, solvers, cell, friction, p, settings, &speeds, &mut out,
            );
            match settings.pairing {
                BodyPairing::OneWay => {}
                BodyPairing::TwoWay => markers_on_boundary(
                    slave, master, bodies, solvers, cell, friction, p, settings, &speeds, &mut out,
                ),
            }
            out
        })
        .flatten()
        .collect()
}

/// One boundary marker in this many carries a contact (markers are laid a quarter cell
/// apart, so contact markers are about one cell apart).
///
/// Not every marker: the velocity along a boundary is a cubic spline with about one
/// coefficient per cell, so four contacts per cell are nearly linearly dependent and W is
/// close to singular. The markers between two contact markers follow the spline and may
/// sink into the partner by a few hundredths of a cell where the boundary bends most
/// (docs/decisions.md, "Contact markers").
pub const MARKERS_PER_CONTACT: usize = 4;

/// Indices of the contact markers of a boundary of `n` markers, one in `every`.
fn contact_markers(n: usize, every: usize) -> impl Iterator<Item = usize> {
    (0..n).step_by(every)
}
