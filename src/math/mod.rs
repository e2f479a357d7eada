//! Plane-strain tensors and small dense helpers.
//!
//! In-plane vectors and 2x2 tensors use nalgebra. Stresses and strains of plane strain are
//! stored as [`Sym`]: the in-plane components xx, yy, xy plus the out-of-plane zz, which
//! plane strain keeps (ε_zz = 0 but σ_zz ≠ 0; plastic ε_zz ≠ 0).

pub mod banded;
pub mod polar;

pub use polar::{hencky_increment, polar_rotation};

/// In-plane vector (m, m/s, N/m …).
pub type Vec2 = nalgebra::Vector2<f64>;
/// In-plane 2x2 tensor.
pub type Mat2 = nalgebra::Matrix2<f64>;
/// 3x3 matrix acting on Voigt vectors (xx, yy, γxy = 2εxy): material tangents.
pub type Mat3 = nalgebra::Matrix3<f64>;

/// Symmetric tensor of plane strain: in-plane xx, yy, xy (tensor, not engineering, shear)
/// and out-of-plane zz.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sym {
    pub xx: f64,
    pub yy: f64,
    pub xy: f64,
    pub zz: f64,
}

impl Sym {
    pub const ZERO: Sym = Sym {
        xx: 0.0,
        yy: 0.0,
        xy: 0.0,
        zz: 0.0,
    };

    pub fn new(xx: f64, yy: f64, xy: f64, zz: f64) -> Self {
        Sym { xx, yy, xy, zz }
    }

    /// Symmetric part of an in-plane gradient (zz = 0).
    pub fn sym_of(g: &Mat2) -> Self {
        Sym {
            xx: g[(0, 0)],
            yy: g[(1, 1)],
            xy: 0.5 * (g[(0, 1)] + g[(1, 0)]),
            zz: 0.0,
        }
    }

    pub fn trace(&self) -> f64 {
        self.xx + self.yy + self.zz
    }

    /// Deviatoric part (3D trace).
    pub fn dev(&self) -> Self {
        let m = self.trace() / 3.0;
        Sym {
            xx: self.xx - m,
            yy: self.yy - m,
            xy: self.xy,
            zz: self.zz - m,
        }
    }

    /// Double contraction a:b, counting the off-diagonal xy twice.
    pub fn ddot(&self, o: &Sym) -> f64 {
        self.xx * o.xx + self.yy * o.yy + self.zz * o.zz + 2.0 * self.xy * o.xy
    }

    /// Frobenius norm √(a:a).
    pub fn norm(&self) -> f64 {
        self.ddot(self).sqrt()
    }

    /// Von Mises equivalent √(3/2 s:s).
    pub fn von_mises(&self) -> f64 {
        let s = self.dev();
        (1.5 * s.ddot(&s)).sqrt()
    }

    pub fn scale(&self, a: f64) -> Self {
        Sym {
            xx: a * self.xx,
            yy: a * self.yy,
            xy: a * self.xy,
            zz: a * self.zz,
        }
    }

    pub fn add(&self, o: &Sym) -> Self {
        Sym {
            xx: self.xx + o.xx,
            yy: self.yy + o.yy,
            xy: self.xy + o.xy,
            zz: self.zz + o.zz,
        }
    }

    pub fn sub(&self, o: &Sym) -> Self {
        self.add(&o.scale(-1.0))
    }

    /// In-plane 2x2 block.
    pub fn in_plane(&self) -> Mat2 {
        Mat2::new(self.xx, self.xy, self.xy, self.yy)
    }

    /// From an in-plane symmetric 2x2 block and a zz component.
    pub fn from_in_plane(m: &Mat2, zz: f64) -> Self {
        Sym {
            xx: m[(0, 0)],
            yy: m[(1, 1)],
            xy: 0.5 * (m[(0, 1)] + m[(1, 0)]),
            zz,
        }
    }

    /// R·A·Rᵀ for an in-plane rotation R (zz unchanged).
    pub fn rotated(&self, r: &Mat2) -> Self {
        let m = r * self.in_plane() * r.transpose();
        Sym::from_in_plane(&m, self.zz)
    }

    /// Voigt vector (xx, yy, 2xy) of a strain-like tensor.
    pub fn strain_voigt(&self) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(self.xx, self.yy, 2.0 * self.xy)
    }

    /// Voigt vector (xx, yy, xy) of a stress-like tensor.
    pub fn stress_voigt(&self) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(self.xx, self.yy, self.xy)
    }

    pub fn is_finite(&self) -> bool {
        self.xx.is_finite() && self.yy.is_finite() && self.xy.is_finite() && self.zz.is_finite()
    }
}
