//! Closed-form 2x2 polar decomposition and Hencky (logarithmic) strain increments, used by
//! the rotation-safe `finite` kinematics: a rigid rotation gives exactly zero strain.

use super::{Mat2, Sym};

/// Rotation R of the polar decomposition F = R·U of an in-plane 2x2 tensor with det F > 0.
/// In 2D the rotation angle is atan2(F21 − F12, F11 + F22).
pub fn polar_rotation(f: &Mat2) -> Mat2 {
    let a = (f[(1, 0)] - f[(0, 1)]).atan2(f[(0, 0)] + f[(1, 1)]);
    let (s, c) = a.sin_cos();
    Mat2::new(c, -s, s, c)
}

/// Logarithmic strain of the left stretch, ln V = ½ ln(F Fᵀ), for det F > 0.
/// Computed from the closed-form eigen-decomposition of the symmetric 2x2 tensor B = F Fᵀ.
pub fn hencky_increment(f: &Mat2) -> Sym {
    let b = f * f.transpose();
    let (b11, b22, b12) = (b[(0, 0)], b[(1, 1)], 0.5 * (b[(0, 1)] + b[(1, 0)]));
    let mean = 0.5 * (b11 + b22);
    let half_diff = 0.5 * (b11 - b22);
    let rad = (half_diff * half_diff + b12 * b12).sqrt();
    let l1 = mean + rad;
    let l2 = mean - rad;
    let (e1, e2) = (0.5 * l1.ln(), 0.5 * l2.ln());
    if rad <= 1e-14 * mean.abs() {
        // Isotropic stretch: ln V = e·I (avoids 0/0 in the eigenvector).
        return Sym::new(e1, e1, 0.0, 0.0);
    }
    // Eigenvector of l1: angle φ with tan 2φ = 2 b12 / (b11 − b22).
    let phi = 0.5 * (2.0 * b12).atan2(b11 - b22);
    let (s, c) = phi.sin_cos();
    // ln V = e1 n1⊗n1 + e2 n2⊗n2 with n1 = (c, s), n2 = (−s, c).
    Sym::new(
        e1 * c * c + e2 * s * s,
        e1 * s * s + e2 * c * c,
        (e1 - e2) * c * s,
        0.0,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_has_zero_hencky_strain() {
        for &a in &[0.0, 0.1, 1.0, 2.5, -1.3] {
            let (s, c) = f64::sin_cos(a);
            let r = Mat2::new(c, -s, s, c);
            let e = hencky_increment(&r);
            assert!(e.norm() < 1e-14, "{e:?}");
            let rr = polar_rotation(&r);
            assert!((rr - r).norm() < 1e-14);
        }
    }

    #[test]
    fn stretch_then_rotation() {
        // F = R·diag(a, b) rotated: ln V has eigenvalues ln a, ln b along the rotated axes.
        let (a, b, t) = (1.3_f64, 0.8_f64, 0.7_f64);
        let (s, c) = t.sin_cos();
        let r = Mat2::new(c, -s, s, c);
        let u = Mat2::new(a, 0.0, 0.0, b);
        let f = r * u;
        let e = hencky_increment(&f);
        // Expected ln V = R diag(ln a, ln b) Rᵀ
        let ev = r * Mat2::new(a.ln(), 0.0, 0.0, b.ln()) * r.transpose();
        assert!((e.in_plane() - ev).norm() < 1e-13);
        assert!((polar_rotation(&f) - r).norm() < 1e-13);
    }
}
