//! Constitutive models of the particles (SI units: Pa, kg/m³).
//!
//! Every model is incremental and plane strain: given the state at the start of a step and
//! a strain increment Δε (in-plane, ε_zz increment = 0), it returns the new state and the
//! consistent (algorithmic) tangent dσ/dΔε in Voigt form (xx, yy, γxy = 2εxy) that the
//! implicit Newton iteration needs.

mod elastic;
mod von_mises;

pub use elastic::LinearElastic;
pub use von_mises::VonMises;

/// How the volumetric part of a point's strain increment is taken (anti-locking).
///
/// With 2×2 points per cell each point is a volumetric constraint: four per cell against
/// two velocity unknowns per node (one node per cell), so a nearly incompressible body
/// locks and its pressure oscillates from point to point. `FBar` replaces each
/// point's volume change by the volume-weighted mean over the points of its grid cell
/// (Coombs, Charlton, Cortis & Augarde 2018, CMAME 333, the cell-averaged F-bar): one
/// constraint per cell. With small kinematics this is the linear B-bar form
/// Δε̄ = Δε + ½(θ̄ − θ) I (θ = tr Δε, in-plane), with finite kinematics the F-bar form
/// ΔF̄ = (J̄/J)^{1/2} ΔF (plane strain: the out-of-plane stretch is 1, hence the square
/// root). The start-of-step pressure is averaged over the cell as well, so the pressure is
/// that of the averaged total volume change. All points of a cell share their 4×4
/// B-spline stencil, so the averaged strain couples no new nodes: the matrix pattern, and
/// the linear single-solve step of an elastic body, are unchanged.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Volumetric {
    /// Each point's own volume change (the paper's formulation).
    #[default]
    Standard,
    /// Volume change averaged over the points of each grid cell (F-bar / B-bar).
    FBar,
}

impl crate::names::Named for Volumetric {
    const NAMES: &'static [(&'static str, Self)] = &[
        ("standard", Volumetric::Standard),
        ("fbar", Volumetric::FBar),
    ];
}

use crate::math::{Mat2, Mat3, Sym};

/// State carried by each material point.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MaterialState {
    /// Cauchy stress σ (Pa), with σ_zz of plane strain.
    pub stress: Sym,
    /// Plastic strain tensor εᵖ (with εᵖ_zz ≠ 0 in plane strain).
    pub plastic_strain: Sym,
    /// Equivalent (accumulated) plastic strain ε̄ᵖ = ∫ √(2/3 ε̇ᵖ:ε̇ᵖ) dt.
    pub eq_plastic_strain: f64,
}

impl MaterialState {
    /// The state carried along by the in-plane rotation `r` (finite kinematics): stress
    /// and plastic strain rotated as tensors, the scalar ε̄ᵖ unchanged.
    pub fn rotated(&self, r: &Mat2) -> MaterialState {
        MaterialState {
            stress: self.stress.rotated(r),
            plastic_strain: self.plastic_strain.rotated(r),
            eq_plastic_strain: self.eq_plastic_strain,
        }
    }
}

/// A particle material.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Material {
    /// Linear isotropic elasticity.
    LinearElastic(LinearElastic),
    /// Von Mises plasticity with bilinear isotropic hardening (paper §2).
    VonMises(VonMises),
}

impl Material {
    /// Elastic constants (E in Pa, ν) shared by all models.
    pub fn elastic(&self) -> &LinearElastic {
        match self {
            Material::LinearElastic(e) => e,
            Material::VonMises(v) => &v.elastic,
        }
    }

    /// Mass density ρ (kg/m³).
    pub fn density(&self) -> f64 {
        self.elastic().density
    }

    /// True when the model can yield; the effects plan uses it to decide whether the
    /// Newton loop runs.
    pub fn is_plastic(&self) -> bool {
        matches!(self, Material::VonMises(_))
    }

    /// P-wave speed c_p = √((λ + 2μ)/ρ) (m/s), for the explicit stability estimate.
    pub fn p_wave_speed(&self) -> f64 {
        self.elastic().p_wave_speed()
    }

    /// Elastic tangent (plane strain, Voigt).
    pub fn elastic_tangent(&self) -> Mat3 {
        self.elastic().tangent()
    }

    /// Incremental update: from `old` and the strain increment `de` (tensor components,
    /// `de.zz` ignored: plane strain) to `new`; returns the consistent tangent.
    pub fn update(&self, old: &MaterialState, de: &Sym, new: &mut MaterialState) -> Mat3 {
        match self {
            Material::LinearElastic(e) => e.update(old, de, new),
            Material::VonMises(v) => v.update(old, de, new),
        }
    }

    /// How the volumetric strain is taken (see [`Volumetric`]).
    pub fn volumetric(&self) -> Volumetric {
        self.elastic().volumetric
    }

    /// Short name for run summaries.
    pub fn name(&self) -> &'static str {
        match self {
            Material::LinearElastic(_) => "linear elastic",
            Material::VonMises(_) => "von Mises, bilinear isotropic hardening",
        }
    }
}
