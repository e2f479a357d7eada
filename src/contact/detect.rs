//! Contact detection: candidate nodes and boundary-based gaps (DESIGN step 3).
//!
//! A node x_I is a candidate when it lies in the band of ±2 cells around a body's boundary
//! (the nodes whose splines carry the boundary's motion). Its gap is the sum of the signed
//! distances from the node to the two boundaries, g = φ_A(x_I) + φ_B(x_I) (for a wall,
//! φ_wall is the signed distance to the wall plane): for a node between the two surfaces
//! this is their distance along the normal, for a node inside one body it is the same
//! distance measured from the other side. Contact therefore starts when the boundaries
//! touch, not when the spline supports (two cells wider on each side) first overlap.

use rayon::prelude::*;

use super::{Contact, ContactSettings, Partner};
use crate::body::{signed_distance, Body};
use crate::implicit::{BodySolver, StepParams};
use crate::math::Vec2;
use crate::wall::WallPlane;

/// Half-width of the band of nodes around a boundary that take part in contact (cells).
const BAND_CELLS: f64 = 2.0;

/// Signorini bias of a contact: the condition is u_n + bias ≥ 0 on the end-of-step normal
/// velocity. With g* = g + h(1−θ)u_nⁿ, the gap at the end of the step if u_n were zero,
/// and `slop` the tolerated overlap (m):
/// - g* ≥ 0: bias = g*/(hθ): an open gap may close to exactly zero within the step;
/// - −slop ≤ g* < 0: bias = 0: a closed contact may not approach further (Moreau's
///   inelastic impact law), and a small overlap is not pushed out;
/// - g* < −slop: a larger overlap is pushed back toward −slop, gradually: at most
///   [`OVERLAP_RECOVERY`] of the excess and [`OVERLAP_RECOVERY_MAX_CELLS`] cells per step.
///
/// With slop = 0 (every overlap pushed out at once) resting contacts were unstable: with
/// θ = ½ a closed contact with u_nⁿ < 0 rebounds at +|u_nⁿ|, and an overlap the contact
/// nodes cannot remove (a boundary marker whose motion is interpolated partly from
/// unconstrained nodes, e.g. at a body's corner) is kicked at |g|/(hθ) every step. A
/// block at rest on a wall under gravity bounced off within ~100 steps; see
/// tests/contact.rs, `block_rests_on_a_wall`. In dense packings overlaps of a sizeable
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
        -(OVERLAP_RECOVERY * excess).min(OVERLAP_RECOVERY_MAX_CELLS * cell)
    };
    g / (p.dt * p.theta)
}

/// Fraction of an overlap beyond the slop removed per step, and the most removed per step
/// (cells).
const OVERLAP_RECOVERY: f64 = 1.0;
const OVERLAP_RECOVERY_MAX_CELLS: f64 = 0.02;

/// Extra gap window for a node approaching at normal speed −u_n: what it can close in two
/// steps, so a fast contact is never missed between two detections.
fn window(un0: f64, p: &StepParams) -> f64 {
    2.0 * p.dt * (-un0).max(0.0)
}

fn expanded_bounds(b: &Body, margin: f64) -> (Vec2, Vec2) {
    let (lo, hi) = b.bounds();
    (lo.add_scalar(-margin), hi.add_scalar(margin))
}

/// Candidate contacts between each body and each wall.
pub fn wall_contacts(
    bodies: &[Body],
    solvers: &[BodySolver],
    walls: &[WallPlane],
    cell: f64,
    p: &StepParams,
    settings: &ContactSettings,
) -> Vec<Contact> {
    let band = BAND_CELLS * cell;
    let gmax = settings.gap_cells * cell;
    let slop = settings.slop_cells * cell;
    bodies
        .par_iter()
        .zip(solvers.par_iter())
        .map(|(body, solver)| {
            let mut out = Vec::new();
            let (lo, hi) = expanded_bounds(body, 0.0);
            for wall in walls {
                // Skip walls farther than the band plus the gap window from the whole body.
                let corners = [lo, hi, Vec2::new(lo.x, hi.y), Vec2::new(hi.x, lo.y)];
                let dmin = corners
                    .iter()
                    .map(|c| wall.distance(c))
                    .fold(f64::INFINITY, f64::min);
                if dmin > band + gmax {
                    continue;
                }
                for (slot, node) in solver.nodes.iter().enumerate() {
                    let x = Vec2::new(node[0] as f64 * cell, node[1] as f64 * cell);
                    let dw = wall.distance(&x);
                    if dw > 2.0 * band + gmax {
                        continue;
                    }
                    let Some((phi, _n)) = signed_distance(&body.surface, &x, band) else {
                        continue;
                    };
                    let gap = phi + dw;
                    let n = wall.normal;
                    let un0 = (solver.v_n[slot] - wall.velocity).dot(&n);
                    if gap > gmax + window(un0, p) {
                        continue;
                    }
                    out.push(Contact {
                        a: Partner::Wall { wall: wall.id },
                        b: body.id,
                        slot_b: slot,
                        node: *node,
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

/// Candidate contacts at the nodes shared by two bodies.
pub fn body_contacts(
    bodies: &[Body],
    solvers: &[BodySolver],
    cell: f64,
    friction: f64,
    p: &StepParams,
    settings: &ContactSettings,
) -> Vec<Contact> {
    let band = BAND_CELLS * cell;
    let gmax = settings.gap_cells * cell;
    let slop = settings.slop_cells * cell;
    let pairs = candidate_pairs(solvers);
    pairs
        .par_iter()
        .map(|&(ia, ib)| {
            let mut out = Vec::new();
            let (sa, sb) = (&solvers[ia], &solvers[ib]);
            let Some((lo, hi)) = sa.patch.overlap(&sb.patch) else {
                return out;
            };
            let (alo, ahi) = expanded_bounds(&bodies[ia], band);
            let (blo, bhi) = expanded_bounds(&bodies[ib], band);
            for j in lo[1]..=hi[1] {
                for i in lo[0]..=hi[0] {
                    let node = [i, j];
                    let (Some(slot_a), Some(slot_b)) = (sa.slot(node), sb.slot(node)) else {
                        continue;
                    };
                    let x = Vec2::new(i as f64 * cell, j as f64 * cell);
                    let inside = |lo: &Vec2, hi: &Vec2| {
                        x.x >= lo.x && x.y >= lo.y && x.x <= hi.x && x.y <= hi.y
                    };
                    if !inside(&alo, &ahi) || !inside(&blo, &bhi) {
                        continue;
                    }
                    let Some((pa, na)) = signed_distance(&bodies[ia].surface, &x, band) else {
                        continue;
                    };
                    let Some((pb, nb)) = signed_distance(&bodies[ib].surface, &x, band) else {
                        continue;
                    };
                    let gap = pa + pb;
                    if gap > gmax + 2.0 * p.dt * (sb.v_n[slot_b] - sa.v_n[slot_a]).norm() {
                        continue;
                    }
                    let nn = na - nb;
                    if nn.norm() < 1e-12 {
                        continue;
                    }
                    let n = nn / nn.norm();
                    let un0 = (sb.v_n[slot_b] - sa.v_n[slot_a]).dot(&n);
                    if gap > gmax + window(un0, p) {
                        continue;
                    }
                    out.push(Contact {
                        a: Partner::Body {
                            body: ia,
                            slot: slot_a,
                        },
                        b: ib,
                        slot_b,
                        node,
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
            out
        })
        .flatten()
        .collect()
}
