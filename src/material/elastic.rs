//! Linear isotropic elasticity in plane strain.

use crate::error::{check_range, Result};
use crate::material::{MaterialState, Volumetric};
use crate::math::{Mat3, Sym};

/// Linear isotropic elastic material.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LinearElastic {
    /// Young's modulus E (Pa).
    pub young: f64,
    /// Poisson's ratio ν (-).
    pub poisson: f64,
    /// Mass density ρ (kg/m³).
    pub density: f64,
    /// Volumetric strain of the points: their own, or averaged per cell (anti-locking).
    /// Part of the elastic law because the volumetric response is what locks; absent in
    /// checkpoints written before the option (standard).
    #[serde(default)]
    pub volumetric: Volumetric,
}

impl LinearElastic {
    /// Checks the ranges: E > 0, −1 < ν < 0.5, ρ > 0.
    pub fn new(young: f64, poisson: f64, density: f64) -> Result<Self> {
        check_range("young", young, Some((0.0, false)), None, "Pa")?;
        check_range(
            "poisson",
            poisson,
            Some((-1.0, false)),
            Some((0.5, false)),
            "",
        )?;
        check_range("density", density, Some((0.0, false)), None, "kg/m^3")?;
        Ok(LinearElastic {
            young,
            poisson,
            density,
            volumetric: Volumetric::Standard,
        })
    }

    /// The same law with the volumetric strain taken as `volumetric` says.
    pub fn with_volumetric(mut self, volumetric: Volumetric) -> Self {
        self.volumetric = volumetric;
        self
    }

    /// Lamé's first parameter λ (Pa).
    pub fn lambda(&self) -> f64 {
        self.young * self.poisson / ((1.0 + self.poisson) * (1.0 - 2.0 * self.poisson))
    }

    /// Shear modulus μ = G (Pa).
    pub fn shear(&self) -> f64 {
        self.young / (2.0 * (1.0 + self.poisson))
    }

    /// 3D bulk modulus K = λ + 2μ/3 (Pa).
    pub fn bulk(&self) -> f64 {
        self.lambda() + 2.0 * self.shear() / 3.0
    }

    /// P-wave (constrained) modulus M = λ + 2μ (Pa).
    pub fn p_wave_modulus(&self) -> f64 {
        self.lambda() + 2.0 * self.shear()
    }

    /// P-wave speed √(M/ρ) (m/s).
    pub fn p_wave_speed(&self) -> f64 {
        (self.p_wave_modulus() / self.density).sqrt()
    }

    /// Plane-strain tangent in Voigt form (xx, yy, γxy).
    pub fn tangent(&self) -> Mat3 {
        let (l, m) = (self.lambda(), self.shear());
        Mat3::new(l + 2.0 * m, l, 0.0, l, l + 2.0 * m, 0.0, 0.0, 0.0, m)
    }

    /// Stress increment for a plane-strain strain increment (Δε_zz = 0): σ_zz gets λ tr Δε.
    pub fn stress_increment(&self, de: &Sym) -> Sym {
        let (l, m) = (self.lambda(), self.shear());
        let tr = de.xx + de.yy;
        Sym::new(
            l * tr + 2.0 * m * de.xx,
            l * tr + 2.0 * m * de.yy,
            2.0 * m * de.xy,
            l * tr,
        )
    }

    pub(crate) fn update(&self, old: &MaterialState, de: &Sym, new: &mut MaterialState) -> Mat3 {
        new.stress = old.stress.add(&self.stress_increment(de));
        new.plastic_strain = old.plastic_strain;
        new.eq_plastic_strain = old.eq_plastic_strain;
        self.tangent()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_bad_constants() {
        assert!(LinearElastic::new(0.0, 0.3, 1000.0).is_err());
        assert!(LinearElastic::new(1e6, 0.5, 1000.0).is_err());
        assert!(LinearElastic::new(1e6, -1.0, 1000.0).is_err());
        assert!(LinearElastic::new(1e6, 0.3, -1.0).is_err());
        assert!(LinearElastic::new(f64::NAN, 0.3, 1.0).is_err());
        let msg = LinearElastic::new(1e6, 0.7, 1000.0)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("poisson") && msg.contains("0.5"), "{msg}");
    }

    #[test]
    fn uniaxial_strain_gives_p_wave_modulus() {
        let m = LinearElastic::new(10e6, 0.45, 1000.0).unwrap();
        let ds = m.stress_increment(&Sym::new(0.0, -1e-3, 0.0, 0.0));
        assert!((ds.yy / -1e-3 - m.p_wave_modulus()).abs() < 1e-6 * m.p_wave_modulus());
        assert!((ds.zz - ds.xx).abs() < 1e-9);
    }
}
