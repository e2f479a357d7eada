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

/// Weights and gradients of one point on its 4×4 nodes, kept as the tensor-product
/// factors they are made of: N_I = N(ξ_a) N(η_b) and ∇N_I = (N'(ξ_a) N(η_b),
/// N(ξ_a) N'(η_b)) / h for node I = (base.0 + a, base.1 + b), index a + 4·b. The 16
/// weights and gradients are formed on demand by [`w`](Self::w) and [`g`](Self::g), with
/// the same products every time: 144 bytes per point instead of 400.
#[derive(Clone, Copy, Debug)]
pub struct Stencil {
    /// Integer coordinates of the first node (lower-left) of the 4×4 block.
    pub base: [i64; 2],
    /// N(ξ_a) along x and N(η_b) along y (-).
    wx: [f64; 4],
    wy: [f64; 4],
    /// dN/dx (ξ_a) and dN/dy (η_b) (1/m).
    dx: [f64; 4],
    dy: [f64; 4],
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
        Stencil {
            base: [bx, by],
            wx,
            wy,
            dx,
            dy,
        }
    }

    /// N_I of stencil node k (-).
    #[inline(always)]
    pub fn w(&self, k: usize) -> f64 {
        self.wx[k % 4] * self.wy[k / 4]
    }

    /// ∇N_I of stencil node k (1/m).
    #[inline(always)]
    pub fn g(&self, k: usize) -> Vec2 {
        let (a, b) = (k % 4, k / 4);
        Vec2::new(self.dx[a] * self.wy[b], self.wx[a] * self.dy[b])
    }

    /// The 16 weights N_I (-), index a + 4·b.
    #[inline]
    pub fn weights(&self) -> [f64; 16] {
        std::array::from_fn(|k| self.w(k))
    }

    /// The 16 gradients ∇N_I (1/m), index a + 4·b.
    #[inline]
    pub fn gradients(&self) -> [Vec2; 16] {
        std::array::from_fn(|k| self.g(k))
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
            let sum: f64 = s.weights().iter().sum();
            let gsum: Vec2 = s.gradients().iter().sum();
            assert!((sum - 1.0).abs() < 1e-14);
            assert!(gsum.norm() < 1e-10 / h);
            // Σ N_I x_I = x and Σ ∇N_I ⊗ x_I = I.
            let mut xr = Vec2::zeros();
            let mut grad = nalgebra::Matrix2::<f64>::zeros();
            for k in 0..16 {
                let n = s.node(k);
                let xi = Vec2::new(n[0] as f64 * h, n[1] as f64 * h);
                xr += s.w(k) * xi;
                grad += xi * s.g(k).transpose();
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
