//! The common background grid: one spacing and one origin for all bodies, so a node with
//! the same integer coordinates is the same point in space for every body (a contact
//! impulse between two bodies acts on the nodes both share near the contact point).

use crate::math::Vec2;

/// Common grid of square cells of side `cell` (m), node (i, j) at (i·cell, j·cell).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Grid {
    /// Cell size h (m).
    pub cell: f64,
}

impl Grid {
    pub fn node_position(&self, n: [i64; 2]) -> Vec2 {
        Vec2::new(n[0] as f64 * self.cell, n[1] as f64 * self.cell)
    }
}

/// Rectangular block of grid nodes that a body may touch (its own background mesh).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Patch {
    /// Integer coordinates of the lower-left node.
    pub lo: [i64; 2],
    /// Number of nodes in x and y.
    pub size: [usize; 2],
}

impl Patch {
    /// Patch covering the 4×4 stencils of all points in the box [min, max] (m).
    pub fn covering(min: Vec2, max: Vec2, cell: f64) -> Patch {
        let lo = [
            (min.x / cell).floor() as i64 - 1,
            (min.y / cell).floor() as i64 - 1,
        ];
        let hi = [
            (max.x / cell).floor() as i64 + 2,
            (max.y / cell).floor() as i64 + 2,
        ];
        Patch {
            lo,
            size: [(hi[0] - lo[0] + 1) as usize, (hi[1] - lo[1] + 1) as usize],
        }
    }

    pub fn len(&self) -> usize {
        self.size[0] * self.size[1]
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Local index of a global node, if inside.
    #[inline]
    pub fn local(&self, n: [i64; 2]) -> Option<usize> {
        let a = n[0] - self.lo[0];
        let b = n[1] - self.lo[1];
        if a < 0 || b < 0 || a as usize >= self.size[0] || b as usize >= self.size[1] {
            None
        } else {
            Some(a as usize + self.size[0] * b as usize)
        }
    }

    /// Global node of a local index.
    #[inline]
    pub fn global(&self, k: usize) -> [i64; 2] {
        [
            self.lo[0] + (k % self.size[0]) as i64,
            self.lo[1] + (k / self.size[0]) as i64,
        ]
    }

    /// Intersection of two patches (global node ranges), if not empty.
    pub fn overlap(&self, o: &Patch) -> Option<([i64; 2], [i64; 2])> {
        let lo = [self.lo[0].max(o.lo[0]), self.lo[1].max(o.lo[1])];
        let hi = [
            (self.lo[0] + self.size[0] as i64).min(o.lo[0] + o.size[0] as i64) - 1,
            (self.lo[1] + self.size[1] as i64).min(o.lo[1] + o.size[1] as i64) - 1,
        ];
        if lo[0] > hi[0] || lo[1] > hi[1] {
            None
        } else {
            Some((lo, hi))
        }
    }
}
