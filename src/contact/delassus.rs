//! Delassus operator W = HᵀM̂⁻¹H, body by body: W_b = H_bᵀM̂_b⁻¹H_b from the body's
//! Cholesky factor ([`BodySolver::compliance`]). A contact's block is the sum of the blocks
//! of its one or two bodies; contacts that share a body are coupled through that body's
//! W_b. The impulses reach the velocities by one more solve per body, v = v_free + M̂⁻¹H r.

use rayon::prelude::*;

use super::{Contact, NodeWeights, Partner};
use crate::math::Vec2;
use crate::mpm::BodySolver;

/// Where a contact enters one body's operator.
#[derive(Clone, Copy, Debug)]
pub struct Entry {
    pub body: usize,
    /// Column block of the contact in this body's H_b (block k covers columns k·d … k·d+d−1).
    pub block: usize,
    /// +1 for the contact's body `b`, −1 for partner body `a`.
    pub sign: f64,
}

impl Entry {
    /// The contact's interpolation weights on this entry's body.
    #[inline]
    pub fn weights<'c>(&self, c: &'c Contact) -> &'c NodeWeights {
        side(c, self.sign)
    }
}

/// The operator of one body.
#[derive(Default)]
pub struct BodyDelassus {
    /// Contacts of this body, in block order: (contact index, sign).
    pub blocks: Vec<(usize, f64)>,
    /// Local dimensions per contact: 1 (frictionless, normal only) or 2.
    pub dims: usize,
    /// H_bᵀM̂⁻¹H_b, ncols × ncols, column-major.
    pub w: Vec<f64>,
}

impl BodyDelassus {
    pub fn ncols(&self) -> usize {
        self.blocks.len() * self.dims
    }
}

/// Direction of local component `d` of a contact (0: normal, 1: tangent).
#[inline]
pub fn direction(c: &Contact, d: usize) -> Vec2 {
    if d == 0 {
        c.normal
    } else {
        c.tangent()
    }
}

/// The weights of contact `c` on the body that enters with `sign` (+1: `b`, −1: `a`).
#[inline]
fn side(c: &Contact, sign: f64) -> &NodeWeights {
    if sign > 0.0 {
        &c.weights_b
    } else {
        &c.weights_a
    }
}

/// Builds every body's operator and, for every contact, its entries.
pub fn build(
    contacts: &[Contact],
    solvers: &[BodySolver],
    dims: usize,
) -> (Vec<BodyDelassus>, Vec<Vec<Entry>>) {
    let mut ops: Vec<BodyDelassus> = (0..solvers.len())
        .map(|_| BodyDelassus {
            dims,
            ..Default::default()
        })
        .collect();
    let mut entries = Vec::with_capacity(contacts.len());
    for (ci, c) in contacts.iter().enumerate() {
        let mut e = Vec::with_capacity(2);
        let mut add = |body: usize, sign: f64| {
            let block = ops[body].blocks.len();
            ops[body].blocks.push((ci, sign));
            e.push(Entry { body, block, sign });
        };
        add(c.b, 1.0);
        if let Partner::Body { body } = c.a {
            add(body, -1.0);
        }
        entries.push(e);
    }
    ops.par_iter_mut()
        .zip(solvers.par_iter())
        .for_each(|(op, solver)| {
            if op.ncols() == 0 {
                return;
            }
            let d = op.dims;
            // Column of H_b: the contact direction spread over the point's nodes with its
            // interpolation weights (the transpose of u = Σ w_I v_I).
            let mut cols = Vec::with_capacity(op.ncols());
            for &(ci, sign) in &op.blocks {
                let c = &contacts[ci];
                let wts = side(c, sign);
                for dd in 0..d {
                    let dir = sign * direction(c, dd);
                    let mut col = Vec::with_capacity(32);
                    for (slot, w) in wts.iter() {
                        col.push((2 * slot, w * dir.x));
                        col.push((2 * slot + 1, w * dir.y));
                    }
                    cols.push(col);
                }
            }
            op.w = solver.compliance(&cols);
        });
    (ops, entries)
}

/// Local free velocities u_free = Hᵀ v_free − (wall velocity), for every contact.
pub fn free_velocities(
    contacts: &mut [Contact],
    v_free: &[Vec<Vec2>],
    entries: &[Vec<Entry>],
    dims: usize,
) {
    for (c, e) in contacts.iter_mut().zip(entries) {
        let mut u = [0.0; 2];
        for d in 0..dims {
            let dir = direction(c, d);
            let mut s = 0.0;
            for en in e {
                s += en.sign * dir.dot(&en.weights(c).interpolate(&v_free[en.body]));
            }
            if let Partner::Wall { .. } = c.a {
                s -= dir.dot(&c.wall_velocity);
            }
            u[d] = s;
        }
        c.u_free = u;
    }
}

/// v_b ← v_b + M̂_b⁻¹ H_b r with the contacts' impulses (one solve with the body's factor).
pub fn apply_impulses(
    op: &BodyDelassus,
    contacts: &[Contact],
    solver: &BodySolver,
    v: &mut [Vec2],
) {
    if op.blocks.is_empty() {
        return;
    }
    let hr = nodal_impulses(op, contacts, v.len());
    let mut x: Vec<f64> = hr.iter().flat_map(|h| [h.x, h.y]).collect();
    solver.solve_in_place(&mut x, 1);
    for (i, vi) in v.iter_mut().enumerate() {
        vi.x += x[2 * i];
        vi.y += x[2 * i + 1];
    }
}

/// Nodal impulses H_b r of one body (N·s/m per node), for the Newton residual.
pub fn nodal_impulses(op: &BodyDelassus, contacts: &[Contact], nnodes: usize) -> Vec<Vec2> {
    let mut out = vec![Vec2::zeros(); nnodes];
    for &(ci, sign) in &op.blocks {
        let c = &contacts[ci];
        let r = sign * (c.impulse[0] * c.normal + c.impulse[1] * c.tangent());
        for (slot, w) in side(c, sign).iter() {
            out[slot] += w * r;
        }
    }
    out
}
