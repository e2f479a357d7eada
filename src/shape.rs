//! Cubic B-spline shape functions on the common grid (support of two cells each side).
//!
//! A point at x influences the 4×4 nodes i = ⌊x/h⌋−1 … ⌊x/h⌋+2 in each direction. The
//! uniform cubic B-spline is a partition of unity and reproduces linear fields exactly, so
//! a rigid translation gives zero strain and zero internal force to round-off.

use crate::math::Vec2;

/// Cubic B-spline N(ξ) and dN/dξ for a node at distance ξ (in cells).
#[inline]
pub fn cubic_bspline(xi: f64) -> (f64, f64) {
    let a = xi.abs();
    let s = xi.signum();
    if a < 1.0 {
        (
            2.0 / 3.0 - a * a + 0.5 * a * a * a,
            s * (-2.0 * a + 1.5 * a * a),
        )
    } else if a < 2.0 {
        let b = 2.0 - a;
        (b * b * b / 6.0, -s * 0.5 * b * b)
    } else {
        (0.0, 0.0)
    }
}

/// Weights and gradients of one point on its 4×4 nodes.
#[derive(Clone, Copy, Debug)]
pub struct Stencil {
    /// Integer coordinates of the first node (lower-left) of the 4×4 block.
    pub base: [i64; 2],
    /// N_I for the 16 nodes, index a + 4·b for node (base.0 + a, base.1 + b).
    pub w: [f64; 16],
    /// ∇N_I (1/m).
    pub g: [Vec2; 16],
}

impl Stencil {
    /// Stencil of a point at `x` (m) on a grid of spacing `cell` (m) with origin at 0.
    pub fn at(x: &Vec2, cell: f64) -> Stencil {
        let inv = 1.0 / cell;
        let gx = x.x * inv;
        let gy = x.y * inv;
        let bx = gx.floor() as i64 - 1;
        let by = gy.floor() as i64 - 1;
        let mut wx = [0.0; 4];
        let mut dx = [0.0; 4];
        let mut wy = [0.0; 4];
        let mut dy = [0.0; 4];
        for k in 0..4 {
            let (w, d) = cubic_bspline(gx - (bx + k as i64) as f64);
            wx[k] = w;
            dx[k] = d * inv;
            let (w, d) = cubic_bspline(gy - (by + k as i64) as f64);
            wy[k] = w;
            dy[k] = d * inv;
        }
        let mut w = [0.0; 16];
        let mut g = [Vec2::zeros(); 16];
        for b in 0..4 {
            for a in 0..4 {
                let k = a + 4 * b;
                w[k] = wx[a] * wy[b];
                g[k] = Vec2::new(dx[a] * wy[b], wx[a] * dy[b]);
            }
        }
        Stencil {
            base: [bx, by],
            w,
            g,
        }
    }

    /// Global integer coordinates of stencil node k.
    #[inline]
    pub fn node(&self, k: usize) -> [i64; 2] {
        [self.base[0] + (k % 4) as i64, self.base[1] + (k / 4) as i64]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn partition_of_unity_and_linear_reproduction() {
        let h = 1.0e-3;
        for &(x, y) in &[
            (0.0, 0.0),
            (0.25e-3, 0.75e-3),
            (1.0e-3, -2.0e-3),
            (3.3e-3, 7.9e-3),
        ] {
            let p = Vec2::new(x, y);
            let s = Stencil::at(&p, h);
            let sum: f64 = s.w.iter().sum();
            let gsum: Vec2 = s.g.iter().sum();
            assert!((sum - 1.0).abs() < 1e-14);
            assert!(gsum.norm() < 1e-10 / h);
            // Σ N_I x_I = x and Σ ∇N_I ⊗ x_I = I.
            let mut xr = Vec2::zeros();
            let mut grad = nalgebra::Matrix2::<f64>::zeros();
            for k in 0..16 {
                let n = s.node(k);
                let xi = Vec2::new(n[0] as f64 * h, n[1] as f64 * h);
                xr += s.w[k] * xi;
                grad += xi * s.g[k].transpose();
            }
            assert!((xr - p).norm() < 1e-15);
            assert!((grad - nalgebra::Matrix2::identity()).norm() < 1e-12);
        }
    }

    #[test]
    fn derivative_matches_finite_difference() {
        for &xi in &[-1.7, -0.6, -0.1, 0.3, 0.99, 1.01, 1.5] {
            let e = 1e-6;
            let fd = (cubic_bspline(xi + e).0 - cubic_bspline(xi - e).0) / (2.0 * e);
            assert!((fd - cubic_bspline(xi).1).abs() < 1e-8);
        }
    }
}
