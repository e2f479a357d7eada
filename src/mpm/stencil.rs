//! The weights of a point on one body's active grid nodes.

use super::{BodySolver, NO_SLOT};
use crate::math::{Sym, Vec2};
use crate::shape::Stencil;

/// Interpolation weights of a boundary point on one body's nodes: the cubic B-spline
/// weights of the point's 4×4 stencil on the nodes where the body has mass, divided by
/// their sum. The boundary markers move with these weights and contact impulses act
/// through them.
///
/// The plain spline weights, light boundary nodes included, so that a contact's
/// traction reaches the outer nodes that the outermost points' stress pushes outwards
/// (docs/decisions.md, "Boundary weights").
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct NodeWeights {
    pub len: u8,
    pub slots: [u32; 16],
    pub weights: [f64; 16],
}

impl NodeWeights {
    /// Weights of the point `x` (m) on `solver`'s nodes; `None` when its stencil nodes
    /// that carry mass hold under 1% of its spline weight.
    pub fn at(solver: &BodySolver, x: &Vec2, cell: f64) -> Option<NodeWeights> {
        let st = Stencil::at(x, cell);
        let mut out = NodeWeights {
            len: 0,
            slots: [0; 16],
            weights: [0.0; 16],
        };
        let mut sum = 0.0;
        for k in 0..16 {
            if st.w(k) > 0.0 {
                if let Some(s) = solver.slot(st.node(k)) {
                    let w = st.w(k);
                    out.slots[out.len as usize] = s as u32;
                    out.weights[out.len as usize] = w;
                    out.len += 1;
                    sum += w;
                }
            }
        }
        // A point whose active nodes carry under 1% of the spline weight is not moved by
        // its body's grid in a meaningful way (renormalising would amplify noise 100×).
        if sum < 1e-2 {
            return None;
        }
        for w in &mut out.weights[..out.len as usize] {
            *w /= sum;
        }
        Some(out)
    }

    /// (slot, weight) pairs.
    pub fn iter(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        (0..self.len as usize).map(|k| (self.slots[k] as usize, self.weights[k]))
    }

    /// Interpolated value Σ w_k v[slot_k].
    pub fn interpolate(&self, v: &[Vec2]) -> Vec2 {
        self.iter()
            .fold(Vec2::zeros(), |acc, (s, w)| acc + w * v[s])
    }
}

/// The entries of a point's 4×4 stencil that fall on active nodes, as (stencil index k in
/// 0..16, active node slot), in stencil order.
#[inline]
pub(super) fn active(slots: &[u32; 16]) -> impl Iterator<Item = (usize, usize)> + '_ {
    slots
        .iter()
        .enumerate()
        .filter(|(_, s)| **s != NO_SLOT)
        .map(|(k, s)| (k, *s as usize))
}

/// σ·∇N: the stress `sig` (Pa) acting through a shape-function gradient `g` (1/m), the
/// internal force on a node per unit point volume (N/m³); times the point volume (m² per
/// metre of thickness) it is the node's force (N/m), with a minus sign.
#[inline]
pub(super) fn stress_force(sig: &Sym, g: &Vec2) -> Vec2 {
    Vec2::new(sig.xx * g.x + sig.xy * g.y, sig.xy * g.x + sig.yy * g.y)
}
