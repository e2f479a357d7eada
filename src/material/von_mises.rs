//! Von Mises plasticity with bilinear isotropic hardening — placeholder, see issue on plasticity.

use crate::error::{check_range, Result};
use crate::material::{LinearElastic, MaterialState};
use crate::math::{Mat3, Sym};

/// Von Mises elasto-plastic material with linear isotropic hardening.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct VonMises {
    /// Elastic part (E, ν, ρ).
    pub elastic: LinearElastic,
    /// Initial yield stress σy (Pa).
    pub yield_stress: f64,
    /// Hardening modulus H (Pa): σ_yield(ε̄ᵖ) = σy + H ε̄ᵖ.
    pub hardening: f64,
}

impl VonMises {
    pub fn new(elastic: LinearElastic, yield_stress: f64, hardening: f64) -> Result<Self> {
        check_range("yield_stress", yield_stress, Some((0.0, false)), None, "Pa")?;
        check_range("hardening", hardening, Some((0.0, true)), None, "Pa")?;
        Ok(VonMises {
            elastic,
            yield_stress,
            hardening,
        })
    }

    pub(crate) fn update(&self, old: &MaterialState, de: &Sym, new: &mut MaterialState) -> Mat3 {
        self.elastic.update(old, de, new)
    }
}
