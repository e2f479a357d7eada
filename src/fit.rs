//! The paper's compaction models (Eqs. 5–17) and least-squares fits.
//!
//! Units: stresses and moduli in Pa, everything else dimensionless (Φ packing fraction,
//! p = 1 − Φ porosity, Z mean coordination number, ε = ln(h/hᵢ) cumulative vertical strain).
//!
//! # Sign convention
//! Stresses here are **compressive positive**, like the `stress` column of the engine's
//! `history.csv` (bottom-wall stress). The paper writes its equations with tension
//! positive: with ε = ln(h/hᵢ) < 0 in compaction, Eq. 5 σ − σc = Meff(ε − εc) and Eq. 6
//! σ = −Meff/(1 + Meff/(c1 K Z Φ)) (ln Φ + c2) are both negative above jamming
//! (ln Φ + c2 > 0 for Φ > e^(−c2) ≈ 0.79). This module returns the negatives of those:
//! Eq. 5 σ − σc = −Meff(ε − εc) and Eq. 6 σ = +Meff/(1 + Meff/(c1 K Z Φ)) (ln Φ + c2),
//! which grow with compaction. Eqs. 12–13 then read σp = σy + (the same growth), so the
//! plastic stress starts at the yield stress and rises with hardening, as Fig. 4 shows.
//!
//! # Singular points
//! Nothing here panics. Eqs. 8, 9, 15, 16 give 0 for p ≥ pc (the moduli vanish at and
//! below the critical porosity, paper §4). Eq. 7 gives 0 when Geff = Eeff = 0 (its limit
//! along Eeff/Geff fixed) and NaN when 3Geff − Eeff = 0 otherwise. Eq. 17 and the power
//! law give NaN for Φ < Φc and Zc at Φc. Non-finite inputs propagate as NaN.

use crate::error::{Error, Result};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use std::path::Path;

// ---------------------------------------------------------------------------------------
// Elastic relations of the solid.

/// Lamé's first parameter λ = Eν/((1+ν)(1−2ν)) (Pa); plane strain uses the 3D λ.
pub fn lame_lambda(young: f64, poisson: f64) -> f64 {
    young * poisson / ((1.0 + poisson) * (1.0 - 2.0 * poisson))
}

/// Shear modulus μ = G = E/(2(1+ν)) (Pa).
pub fn shear_modulus(young: f64, poisson: f64) -> f64 {
    young / (2.0 * (1.0 + poisson))
}

/// 2D (plane-strain) bulk modulus K = λ + μ (Pa), as the paper uses it in Eq. 6.
pub fn bulk_modulus_2d(young: f64, poisson: f64) -> f64 {
    lame_lambda(young, poisson) + shear_modulus(young, poisson)
}

/// Eq. 8 (and Eq. 15 with Ep, fEp): Eeff = E (1 − p/pc)^fE (Pa), 0 for p ≥ pc.
pub fn effective_young(young: f64, porosity: f64, p_c: f64, f_e: f64) -> f64 {
    porous_modulus(young, porosity, p_c, f_e)
}

/// Eq. 9 (and Eq. 16 with Gp, fGp): Geff = G (1 − p/pc)^fG (Pa), 0 for p ≥ pc.
pub fn effective_shear(shear: f64, porosity: f64, p_c: f64, f_g: f64) -> f64 {
    porous_modulus(shear, porosity, p_c, f_g)
}

fn porous_modulus(m: f64, p: f64, p_c: f64, f: f64) -> f64 {
    if !(m.is_finite() && p.is_finite() && p_c.is_finite() && f.is_finite()) || p_c <= 0.0 {
        return f64::NAN;
    }
    if p >= p_c {
        0.0
    } else {
        m * (1.0 - p / p_c).powf(f)
    }
}

/// Eq. 7 (and Eq. 14): Meff = Geff (4Geff − Eeff)/(3Geff − Eeff) (Pa), the P-wave
/// modulus of an isotropic solid written with E and G (3D: M = K + 4G/3 with
/// K = EG/(3(3G − E))). Returns 0 when both moduli are 0 and NaN when 3Geff = Eeff ≠ 0.
pub fn effective_p_wave(g_eff: f64, e_eff: f64) -> f64 {
    if g_eff == 0.0 && e_eff == 0.0 {
        return 0.0;
    }
    let den = 3.0 * g_eff - e_eff;
    if den == 0.0 {
        return f64::NAN;
    }
    g_eff * (4.0 * g_eff - e_eff) / den
}

/// Eq. 5, compressive positive: σ = σc − Meff (ε − εc) (Pa) with ε = ln(h/hᵢ).
pub fn linear_stress(strain: f64, strain_c: f64, stress_c: f64, m_eff: f64) -> f64 {
    stress_c - m_eff * (strain - strain_c)
}

/// Eq. 6 (Eq. 22), compressive positive:
/// σ = Meff / (1 + Meff/(c1 K Z Φ)) · (ln Φ + c2) (Pa).
/// Returns 0 when Meff = 0 or c1 K Z Φ = 0 (limits), NaN when c1 K Z Φ < 0.
pub fn compaction_stress(m_eff: f64, bulk: f64, z: f64, phi: f64, c1: f64, c2: f64) -> f64 {
    let x = c1 * bulk * z * phi;
    if x < 0.0 || !x.is_finite() || !m_eff.is_finite() || !phi.is_finite() {
        return f64::NAN;
    }
    if m_eff == 0.0 || x == 0.0 {
        return 0.0;
    }
    m_eff / (1.0 + m_eff / x) * (phi.ln() + c2)
}

/// Eq. 11: plastic volume fraction fp = α ln(Φ/Φc) (-), 0 for Φ ≤ Φc, at most 1 (a
/// volume fraction; the paper's α = 2.5 reaches 1 only at Φ = 1.49 Φc).
pub fn plastic_fraction(phi: f64, phi_c: f64, alpha: f64) -> f64 {
    if !(phi.is_finite() && phi_c.is_finite() && alpha.is_finite()) || phi_c <= 0.0 {
        return f64::NAN;
    }
    if phi <= phi_c {
        0.0
    } else {
        (alpha * (phi / phi_c).ln()).clamp(0.0, 1.0)
    }
}

/// Plastic tangent modulus Ep = EH/(E + H) (Pa) of bilinear hardening (below Eq. 16).
pub fn tangent_modulus(young: f64, hardening: f64) -> f64 {
    if young + hardening == 0.0 {
        return 0.0;
    }
    young * hardening / (young + hardening)
}

/// Eq. 17 right-hand side: (Z − Zc)/(Z1 − Zc) = √((Φ − Φc)/(Φ1 − Φc)) (-).
/// NaN for Φ < Φc or Φ1 ≤ Φc.
pub fn coordination_ratio(phi: f64, phi_c: f64, phi_1: f64) -> f64 {
    if phi < phi_c || phi_1 <= phi_c {
        return f64::NAN;
    }
    ((phi - phi_c) / (phi_1 - phi_c)).sqrt()
}

// ---------------------------------------------------------------------------------------
// The paper's constants and models.

/// The constants the paper fits (§4, Fig. 4–5).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperConstants {
    /// Eq. 8 exponent fE (-).
    pub f_e: f64,
    /// Eq. 9 exponent fG (-).
    pub f_g: f64,
    /// Critical porosity pc (-), ≈ 1 − Φc.
    pub p_c: f64,
    /// Eq. 6 constant c1 (-).
    pub c1: f64,
    /// Eq. 6 constant c2 (-), ≈ −ln Φc.
    pub c2: f64,
    /// Eq. 15 exponent fEp (-).
    pub f_ep: f64,
    /// Eq. 16 exponent fGp (-).
    pub f_gp: f64,
    /// Eq. 13 constant c1p (-).
    pub c1p: f64,
    /// Eq. 13 constant c2p (-).
    pub c2p: f64,
    /// Eq. 11 constant α (-).
    pub alpha: f64,
    /// Jamming packing fraction Φc (-).
    pub phi_c: f64,
    /// Eq. 17 exponent (-).
    pub z_exponent: f64,
}

impl Default for PaperConstants {
    fn default() -> Self {
        PaperConstants {
            f_e: 1.2,
            f_g: 0.2,
            p_c: 0.201,
            c1: 1.0,
            c2: 0.23,
            f_ep: 1.2,
            f_gp: 0.2,
            c1p: 1.0,
            c2p: 0.23,
            alpha: 2.5,
            phi_c: 0.8,
            z_exponent: 0.5,
        }
    }
}

/// Elastic compaction model, Eqs. 6–9.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ElasticModel {
    /// Particle Young's modulus E (Pa).
    pub young: f64,
    /// Particle Poisson's ratio ν (-).
    pub poisson: f64,
    /// Eq. 8 exponent fE (-).
    pub f_e: f64,
    /// Eq. 9 exponent fG (-).
    pub f_g: f64,
    /// Critical porosity pc (-).
    pub p_c: f64,
    /// Eq. 6 constant c1 (-).
    pub c1: f64,
    /// Eq. 6 constant c2 (-).
    pub c2: f64,
}

impl ElasticModel {
    /// The paper's constants for a material (E in Pa, ν).
    pub fn paper(young: f64, poisson: f64) -> Self {
        let c = PaperConstants::default();
        ElasticModel {
            young,
            poisson,
            f_e: c.f_e,
            f_g: c.f_g,
            p_c: c.p_c,
            c1: c.c1,
            c2: c.c2,
        }
    }

    /// The paper's constants with its two jamming relations applied to a given jamming
    /// point Φc: pc = 1 − Φc and c2 = −ln Φc (§4: "pc = 0.201 (≈ 1 − Φc)", "c2 = 0.23
    /// (≈ −ln(Φc))"), fE, fG, c1 as published. For a run that jams away from the paper's
    /// Φc ≈ 0.8 this separates a shifted jamming point from a different stress growth.
    pub fn paper_at_jamming(young: f64, poisson: f64, phi_c: f64) -> Self {
        ElasticModel {
            p_c: 1.0 - phi_c,
            c2: -phi_c.ln(),
            ..ElasticModel::paper(young, poisson)
        }
    }

    /// Shear modulus G (Pa).
    pub fn shear(&self) -> f64 {
        shear_modulus(self.young, self.poisson)
    }

    /// 2D bulk modulus K = λ + μ (Pa).
    pub fn bulk(&self) -> f64 {
        bulk_modulus_2d(self.young, self.poisson)
    }

    /// Eq. 8 at packing fraction Φ (Pa).
    pub fn effective_young(&self, phi: f64) -> f64 {
        effective_young(self.young, 1.0 - phi, self.p_c, self.f_e)
    }

    /// Eq. 9 at packing fraction Φ (Pa).
    pub fn effective_shear(&self, phi: f64) -> f64 {
        effective_shear(self.shear(), 1.0 - phi, self.p_c, self.f_g)
    }

    /// Eq. 7 at packing fraction Φ (Pa).
    pub fn effective_p_wave(&self, phi: f64) -> f64 {
        effective_p_wave(self.effective_shear(phi), self.effective_young(phi))
    }

    /// Eq. 6: compaction stress (Pa, compressive positive) at Φ and coordination Z.
    pub fn stress(&self, phi: f64, z: f64) -> f64 {
        compaction_stress(
            self.effective_p_wave(phi),
            self.bulk(),
            z,
            phi,
            self.c1,
            self.c2,
        )
    }
}

/// Elasto-plastic compaction model, Eqs. 10–16 (bilinear hardening, νp = ν).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlasticModel {
    /// The elastic part σe (its E, ν and pc are shared with the plastic part).
    pub elastic: ElasticModel,
    /// Yield stress σy (Pa).
    pub yield_stress: f64,
    /// Hardening modulus H (Pa).
    pub hardening: f64,
    /// Eq. 15 exponent fEp (-).
    pub f_ep: f64,
    /// Eq. 16 exponent fGp (-).
    pub f_gp: f64,
    /// Eq. 13 constant c1p (-).
    pub c1p: f64,
    /// Eq. 13 constant c2p (-).
    pub c2p: f64,
    /// Eq. 11 constant α (-).
    pub alpha: f64,
    /// Jamming packing fraction Φc of Eq. 11 (-).
    pub phi_c: f64,
}

impl PlasticModel {
    /// The paper's choice: plastic constants equal to the elastic ones (fEp = fE, fGp =
    /// fG, c1p = c1, c2p = c2) and the paper's α.
    pub fn from_elastic(
        elastic: ElasticModel,
        yield_stress: f64,
        hardening: f64,
        phi_c: f64,
    ) -> Self {
        PlasticModel {
            elastic,
            yield_stress,
            hardening,
            f_ep: elastic.f_e,
            f_gp: elastic.f_g,
            c1p: elastic.c1,
            c2p: elastic.c2,
            alpha: PaperConstants::default().alpha,
            phi_c,
        }
    }

    /// Ep = EH/(E + H) (Pa).
    pub fn tangent_young(&self) -> f64 {
        tangent_modulus(self.elastic.young, self.hardening)
    }

    /// Gp = Ep/(2(1 + ν)) (Pa).
    pub fn plastic_shear(&self) -> f64 {
        shear_modulus(self.tangent_young(), self.elastic.poisson)
    }

    /// Kp = λp + μp of (Ep, ν) (Pa): the bulk modulus in Eq. 13 (the paper writes Kp
    /// without defining it; this is its K = λ + μ with Ep in place of E).
    pub fn plastic_bulk(&self) -> f64 {
        bulk_modulus_2d(self.tangent_young(), self.elastic.poisson)
    }

    /// Eq. 15 (Pa).
    pub fn effective_young_p(&self, phi: f64) -> f64 {
        effective_young(self.tangent_young(), 1.0 - phi, self.elastic.p_c, self.f_ep)
    }

    /// Eq. 16 (Pa).
    pub fn effective_shear_p(&self, phi: f64) -> f64 {
        effective_shear(self.plastic_shear(), 1.0 - phi, self.elastic.p_c, self.f_gp)
    }

    /// Eq. 14 (Pa).
    pub fn effective_p_wave_p(&self, phi: f64) -> f64 {
        effective_p_wave(self.effective_shear_p(phi), self.effective_young_p(phi))
    }

    /// Eq. 11 (-).
    pub fn plastic_fraction(&self, phi: f64) -> f64 {
        plastic_fraction(phi, self.phi_c, self.alpha)
    }

    /// Eq. 13: σp = σy + Meff_p/(1 + Meff_p/(c1p Kp Z Φ)) (ln Φ + c2p) (Pa, compressive
    /// positive). With H = 0 it is σy.
    pub fn plastic_stress(&self, phi: f64, z: f64) -> f64 {
        self.yield_stress
            + compaction_stress(
                self.effective_p_wave_p(phi),
                self.plastic_bulk(),
                z,
                phi,
                self.c1p,
                self.c2p,
            )
    }

    /// Eq. 10: σ = (1 − fp) σe + fp σp (Pa, compressive positive).
    pub fn stress(&self, phi: f64, z: f64) -> f64 {
        let fp = self.plastic_fraction(phi);
        let se = self.elastic.stress(phi, z);
        if fp == 0.0 {
            return se;
        }
        (1.0 - fp) * se + fp * self.plastic_stress(phi, z)
    }
}

/// Eq. 17 generalised: Z = Zc + A (Φ − Φc)^b; the paper's law is b = 1/2 with
/// A = (Z1 − Zc)/√(Φ1 − Φc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CoordinationLaw {
    /// Jamming packing fraction Φc (-).
    pub phi_c: f64,
    /// Coordination at jamming Zc (-).
    pub z_c: f64,
    /// Amplitude A (-).
    pub amplitude: f64,
    /// Exponent b (-).
    pub exponent: f64,
}

impl CoordinationLaw {
    /// Eq. 17 through the reference state (Φ1, Z1), Φ1 > Φc.
    pub fn from_reference(phi_c: f64, z_c: f64, phi_1: f64, z_1: f64) -> Self {
        CoordinationLaw {
            phi_c,
            z_c,
            amplitude: (z_1 - z_c) / (phi_1 - phi_c).sqrt(),
            exponent: 0.5,
        }
    }

    /// Z(Φ) (-): NaN below Φc, Zc at Φc.
    pub fn z(&self, phi: f64) -> f64 {
        if phi < self.phi_c || phi.is_nan() {
            return f64::NAN;
        }
        self.z_c + self.amplitude * (phi - self.phi_c).powf(self.exponent)
    }
}

// ---------------------------------------------------------------------------------------
// Jamming detection.

/// The jamming point of a compaction curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Jamming {
    /// Packing fraction at jamming Φc (-).
    pub phi_c: f64,
    /// Stress at jamming σc (Pa, the recorded sample).
    pub sigma_c: f64,
    /// Index of the sample.
    pub index: usize,
}

/// Finds the jamming point of a (Φ, σ) compaction curve (σ compressive positive, in
/// recording order, Φ increasing) as the onset of the stress rise.
///
/// Criterion (a change-point fit on the onset):
/// 1. Only the loading part, up to the largest stress σmax, is used, smoothed by a running
///    median of 5 samples (removes isolated spikes, keeps kinks).
/// 2. The onset window ends at the first sample, after the last one at or below 1 % of
///    σmax, that reaches 10 % of σmax (at least 8 samples later). The stress before the
///    last 1 % crossing may be anything below it (noise, dynamic forces); spikes above
///    it that fall back are simply part of the pre-jamming regime.
/// 3. On that window, for every candidate sample k the hinge
///    σ = a (samples i ≤ k), σ = a + J + b (Φᵢ − Φₖ) + c (Φᵢ − Φₖ)² (i > k)
///    is fitted by least squares (J allows a jump, as Eq. 6 has at 1 − pc); the k with the
///    smallest residual is the jamming point: the last sample of the flat (pre-jamming)
///    regime.
///
/// Restricting the fit to the onset (≤ 10 % of σmax) makes the result independent of how
/// far the compaction went, and the quadratic absorbs the curvature of the onset. A clean
/// kink is found within one sample; noise spreads it by about noise/slope samples.
/// Cost O(w²) for an onset window of w ≤ 2000 samples; longer windows are located on
/// every m-th sample first and refined at full resolution around that point.
///
/// Returns `None` for fewer than 8 samples, unequal lengths, non-finite values, a largest
/// stress ≤ 0, or a curve whose stress is never below 1 % of σmax before its maximum.
pub fn detect_jamming(phi: &[f64], sigma: &[f64]) -> Option<Jamming> {
    if phi.len() != sigma.len() || phi.len() < 8 {
        return None;
    }
    if phi.iter().chain(sigma).any(|v| !v.is_finite()) {
        return None;
    }
    let imax = sigma
        .iter()
        .enumerate()
        .fold(0, |m, (i, &s)| if s > sigma[m] { i } else { m });
    let n = imax + 1;
    if sigma[imax] <= 0.0 || n < 8 {
        return None;
    }
    let smooth = running_median(&sigma[..n], 2);
    let top = smooth.iter().fold(f64::NEG_INFINITY, |m, &v| m.max(v));
    if top <= 0.0 {
        return None;
    }
    let k1 = (0..n).rev().find(|&i| smooth[i] <= 0.01 * top)?;
    let end = (k1 + 1..n)
        .find(|&i| smooth[i] >= 0.1 * top)
        .unwrap_or(n - 1)
        .max(k1 + 8)
        .min(n - 1);
    let w = end + 1;
    if w < 6 {
        return None;
    }
    let (p, s) = (&phi[..w], &smooth[..w]);
    const MAX_DIRECT: usize = 2000;
    let k = if w <= MAX_DIRECT {
        best_hinge(p, s, 1..w - 3, 1)?
    } else {
        let m = w.div_ceil(MAX_DIRECT);
        let idx: Vec<usize> = (0..w).step_by(m).collect();
        let pc: Vec<f64> = idx.iter().map(|&i| p[i]).collect();
        let sc: Vec<f64> = idx.iter().map(|&i| s[i]).collect();
        let kc = idx[best_hinge(&pc, &sc, 1..pc.len().saturating_sub(3), 1)?];
        let lo = kc.saturating_sub(2 * m).max(1);
        let hi = (kc + 2 * m + 1).min(w - 3);
        best_hinge(p, s, lo..hi, m)?
    };
    Some(Jamming {
        phi_c: phi[k],
        sigma_c: sigma[k],
        index: k,
    })
}

/// Residual sum of squares of the hinge fit breaking at sample k; samples farther than
/// `stride` from k are taken every `stride`-th.
fn hinge_sse(phi: &[f64], s: &[f64], k: usize, stride: usize) -> f64 {
    let pk = phi[k];
    let span = phi
        .iter()
        .fold(0.0f64, |m, &p| m.max((p - pk).abs()))
        .max(1e-300);
    let mut ata = nalgebra::Matrix4::<f64>::zeros();
    let mut atb = nalgebra::Vector4::<f64>::zeros();
    let mut sum_s2 = 0.0;
    let mut i = 0;
    while i < s.len() {
        let (j, h) = if i > k {
            (1.0, (phi[i] - pk) / span)
        } else {
            (0.0, 0.0)
        };
        let row = nalgebra::Vector4::new(1.0, j, h, h * h);
        ata += row * row.transpose();
        atb += row * s[i];
        sum_s2 += s[i] * s[i];
        i += if i + stride < k || i > k + stride {
            stride
        } else {
            1
        };
    }
    // Least-squares solution x: SSE = sᵀs − xᵀAᵀs.
    match ata.cholesky() {
        Some(ch) => (sum_s2 - ch.solve(&atb).dot(&atb)).max(0.0),
        None => f64::INFINITY,
    }
}

fn best_hinge(phi: &[f64], s: &[f64], ks: std::ops::Range<usize>, stride: usize) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for k in ks {
        let e = hinge_sse(phi, s, k, stride);
        if e.is_finite() && best.is_none_or(|(_, b)| e < b) {
            best = Some((k, e));
        }
    }
    best.map(|(k, _)| k)
}

/// Running median over the window [i − h, i + h] (shrunk at the ends).
fn running_median(v: &[f64], h: usize) -> Vec<f64> {
    let mut w = Vec::with_capacity(2 * h + 1);
    (0..v.len())
        .map(|i| {
            w.clear();
            w.extend_from_slice(&v[i.saturating_sub(h)..(i + h + 1).min(v.len())]);
            w.sort_by(f64::total_cmp);
            w[w.len() / 2]
        })
        .collect()
}

// ---------------------------------------------------------------------------------------
// Levenberg–Marquardt.

/// A named parameter with bounds (inclusive; the fit stays inside).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Param {
    pub name: String,
    /// Start value.
    pub value: f64,
    pub lower: f64,
    pub upper: f64,
}

impl Param {
    pub fn new(name: &str, value: f64, lower: f64, upper: f64) -> Self {
        Param {
            name: name.to_string(),
            value,
            lower,
            upper,
        }
    }
}

/// Options of [`levenberg_marquardt`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LmOptions {
    /// Most accepted or rejected steps.
    pub max_iterations: usize,
    /// Converged when a step changes every parameter by less than `tolerance` × (|p| +
    /// tolerance), or the cost by less than `tolerance` relatively.
    pub tolerance: f64,
    /// Initial damping λ (relative to diag(JᵀJ)).
    pub initial_damping: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        LmOptions {
            max_iterations: 500,
            tolerance: 1e-10,
            initial_damping: 1e-3,
        }
    }
}

/// Outcome of a least-squares fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LeastSquaresFit {
    /// Parameter names, in order.
    pub names: Vec<String>,
    /// Fitted values.
    pub values: Vec<f64>,
    /// Standard errors from s² (JᵀJ)⁻¹, s² = Σr²/(m − n); NaN when undetermined.
    pub std_errors: Vec<f64>,
    /// Root mean square of the residuals, in the residuals' unit.
    pub rms: f64,
    /// Steps taken.
    pub iterations: usize,
    /// Whether the fit converged to finite values.
    pub success: bool,
    /// How it ended.
    pub message: String,
}

impl LeastSquaresFit {
    /// Value of a named parameter.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.values[i])
    }

    /// Standard error of a named parameter.
    pub fn std_error(&self, name: &str) -> Option<f64> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.std_errors[i])
    }
}

/// Minimises ½ Σ rᵢ(p)² over the parameters (bounds by projection) with
/// Levenberg–Marquardt (Marquardt's diagonal scaling, central-difference Jacobian).
/// `residuals(p, r)` fills the `m` residuals. Never panics: non-finite residuals reject a
/// step, and a non-finite start gives `success = false`.
pub fn levenberg_marquardt(
    params: &[Param],
    m: usize,
    residuals: impl Fn(&[f64], &mut [f64]),
    opts: &LmOptions,
) -> LeastSquaresFit {
    let n = params.len();
    let names: Vec<String> = params.iter().map(|p| p.name.clone()).collect();
    let lo: Vec<f64> = params.iter().map(|p| p.lower).collect();
    let hi: Vec<f64> = params.iter().map(|p| p.upper).collect();
    let clamp = |p: &mut [f64]| {
        for k in 0..n {
            p[k] = p[k].clamp(lo[k], hi[k]);
        }
    };
    let mut p: Vec<f64> = params.iter().map(|p| p.value).collect();
    clamp(&mut p);
    let mut r = vec![0.0; m];
    let cost_of = |p: &[f64], r: &mut [f64]| -> f64 {
        residuals(p, r);
        let c = 0.5 * r.iter().map(|v| v * v).sum::<f64>();
        if c.is_finite() {
            c
        } else {
            f64::INFINITY
        }
    };
    let fail = |p: Vec<f64>, msg: &str, it: usize| LeastSquaresFit {
        names: names.clone(),
        values: p,
        std_errors: vec![f64::NAN; n],
        rms: f64::NAN,
        iterations: it,
        success: false,
        message: msg.to_string(),
    };
    if m == 0 || n == 0 {
        return fail(p, "no residuals or no parameters", 0);
    }
    let mut cost = cost_of(&p, &mut r);
    if !cost.is_finite() {
        return fail(p, "residuals are not finite at the start values", 0);
    }
    let jacobian = |p: &[f64], r0: &[f64]| -> DMatrix<f64> {
        let mut j = DMatrix::<f64>::zeros(m, n);
        let mut rp = vec![0.0; m];
        let mut rm = vec![0.0; m];
        let mut q = p.to_vec();
        for k in 0..n {
            let h = 1e-6 * p[k].abs().max(1e-3);
            let up = (p[k] + h).min(hi[k]);
            let dn = (p[k] - h).max(lo[k]);
            q[k] = up;
            residuals(&q, &mut rp);
            q[k] = dn;
            residuals(&q, &mut rm);
            q[k] = p[k];
            let ok = |v: &[f64]| v.iter().all(|x| x.is_finite());
            let (a, b, da) = match (ok(&rp), ok(&rm)) {
                (true, true) if up > dn => (&rp[..], &rm[..], up - dn),
                (true, _) if up > p[k] => (&rp[..], r0, up - p[k]),
                (_, true) if dn < p[k] => (r0, &rm[..], p[k] - dn),
                _ => continue,
            };
            for i in 0..m {
                j[(i, k)] = (a[i] - b[i]) / da;
            }
        }
        j
    };
    let mut lambda = opts.initial_damping;
    let mut iterations = 0;
    let mut converged = false;
    let mut message = String::from("iteration limit reached");
    let mut jac = jacobian(&p, &r);
    let mut trial = vec![0.0; n];
    let mut r_trial = vec![0.0; m];
    while iterations < opts.max_iterations {
        iterations += 1;
        let jtj = jac.transpose() * &jac;
        let g = jac.transpose() * DVector::from_column_slice(&r);
        if g.amax() <= 1e-300 {
            converged = true;
            message = "zero gradient".into();
            break;
        }
        let dmax = jtj.diagonal().amax().max(1e-300);
        let mut a = jtj.clone();
        for k in 0..n {
            a[(k, k)] += lambda * jtj[(k, k)].max(1e-12 * dmax);
        }
        // Active set: a parameter on a bound whose descent direction points out of the box
        // is held there. Without this the step kept pushing it out, the projection put it
        // back, and the other parameters crept along the bound by tiny decreases until the
        // iteration limit (the 300-disc Eq. 6 fits with fG at 0).
        let mut rhs = -&g;
        for k in 0..n {
            let at_lo = p[k] <= lo[k] && g[k] > 0.0;
            let at_hi = p[k] >= hi[k] && g[k] < 0.0;
            if at_lo || at_hi {
                for j in 0..n {
                    a[(k, j)] = 0.0;
                    a[(j, k)] = 0.0;
                }
                a[(k, k)] = 1.0;
                rhs[k] = 0.0;
            }
        }
        let step = match a.cholesky() {
            Some(ch) => ch.solve(&rhs),
            None => {
                lambda *= 10.0;
                if lambda > 1e16 {
                    message = "damped normal matrix not positive definite".into();
                    break;
                }
                continue;
            }
        };
        for k in 0..n {
            trial[k] = p[k] + step[k];
        }
        clamp(&mut trial);
        let c_trial = cost_of(&trial, &mut r_trial);
        if c_trial < cost {
            let small_step = (0..n)
                .all(|k| (trial[k] - p[k]).abs() <= opts.tolerance * (p[k].abs() + opts.tolerance));
            let small_cost = cost - c_trial <= opts.tolerance * cost;
            p.copy_from_slice(&trial);
            r.copy_from_slice(&r_trial);
            cost = c_trial;
            lambda = (lambda / 3.0).max(1e-15);
            if small_step || small_cost {
                converged = true;
                message = "converged".into();
                break;
            }
            jac = jacobian(&p, &r);
        } else {
            lambda *= 4.0;
            if lambda > 1e16 {
                // No descent direction left: a (possibly bound-constrained) minimum.
                converged = true;
                message = "converged (no further decrease)".into();
                break;
            }
        }
    }
    // Standard errors at the solution.
    let jac = jacobian(&p, &r);
    let jtj = jac.transpose() * &jac;
    let dof = m.saturating_sub(n).max(1) as f64;
    let s2 = 2.0 * cost / dof;
    let std_errors = match jtj.try_inverse() {
        Some(inv) => (0..n).map(|k| (s2 * inv[(k, k)]).max(0.0).sqrt()).collect(),
        None => vec![f64::NAN; n],
    };
    let rms = (2.0 * cost / m as f64).sqrt();
    let success = converged && rms.is_finite() && p.iter().all(|v| v.is_finite());
    LeastSquaresFit {
        names,
        values: p,
        std_errors,
        rms,
        iterations,
        success,
        message,
    }
}

// ---------------------------------------------------------------------------------------
// Fits of the paper's models.

/// How stress residuals are weighted.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Weighting {
    /// rᵢ = σ_model − σᵢ (Pa): the stiff end dominates.
    Absolute,
    /// rᵢ = (σ_model − σᵢ)/max(|σᵢ|, floor · max|σ|) (-): every decade counts, as on the
    /// paper's logarithmic plots. `floor` (e.g. 0.01) keeps tiny stresses from dominating.
    Relative { floor: f64 },
}

impl Default for Weighting {
    fn default() -> Self {
        Weighting::Relative { floor: 0.01 }
    }
}

/// Elastic-model parameters that a fit may free.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ElasticParam {
    FE,
    FG,
    PC,
    C1,
    C2,
}

impl ElasticParam {
    /// All five, in the order fE, fG, pc, c1, c2.
    pub const ALL: [ElasticParam; 5] = [
        ElasticParam::FE,
        ElasticParam::FG,
        ElasticParam::PC,
        ElasticParam::C1,
        ElasticParam::C2,
    ];

    /// Name used in reports ("f_e", "f_g", "p_c", "c1", "c2").
    pub fn name(self) -> &'static str {
        match self {
            ElasticParam::FE => "f_e",
            ElasticParam::FG => "f_g",
            ElasticParam::PC => "p_c",
            ElasticParam::C1 => "c1",
            ElasticParam::C2 => "c2",
        }
    }

    fn get(self, m: &ElasticModel) -> f64 {
        match self {
            ElasticParam::FE => m.f_e,
            ElasticParam::FG => m.f_g,
            ElasticParam::PC => m.p_c,
            ElasticParam::C1 => m.c1,
            ElasticParam::C2 => m.c2,
        }
    }

    fn set(self, m: &mut ElasticModel, v: f64) {
        match self {
            ElasticParam::FE => m.f_e = v,
            ElasticParam::FG => m.f_g = v,
            ElasticParam::PC => m.p_c = v,
            ElasticParam::C1 => m.c1 = v,
            ElasticParam::C2 => m.c2 = v,
        }
    }

    /// Bounds that keep the model defined: exponents in [0, 10], pc in (0, 1),
    /// c1 in (0, 1e6], c2 in [−5, 5].
    fn bounds(self) -> (f64, f64) {
        match self {
            ElasticParam::FE | ElasticParam::FG => (0.0, 10.0),
            ElasticParam::PC => (1e-6, 1.0 - 1e-6),
            ElasticParam::C1 => (1e-6, 1e6),
            ElasticParam::C2 => (-5.0, 5.0),
        }
    }
}

/// Plastic-model parameters that a fit may free (the elastic part stays fixed).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlasticParam {
    Alpha,
    FEp,
    FGp,
    C1p,
    C2p,
}

impl PlasticParam {
    /// Name used in reports ("alpha", "f_ep", "f_gp", "c1p", "c2p").
    pub fn name(self) -> &'static str {
        match self {
            PlasticParam::Alpha => "alpha",
            PlasticParam::FEp => "f_ep",
            PlasticParam::FGp => "f_gp",
            PlasticParam::C1p => "c1p",
            PlasticParam::C2p => "c2p",
        }
    }

    fn get(self, m: &PlasticModel) -> f64 {
        match self {
            PlasticParam::Alpha => m.alpha,
            PlasticParam::FEp => m.f_ep,
            PlasticParam::FGp => m.f_gp,
            PlasticParam::C1p => m.c1p,
            PlasticParam::C2p => m.c2p,
        }
    }

    fn set(self, m: &mut PlasticModel, v: f64) {
        match self {
            PlasticParam::Alpha => m.alpha = v,
            PlasticParam::FEp => m.f_ep = v,
            PlasticParam::FGp => m.f_gp = v,
            PlasticParam::C1p => m.c1p = v,
            PlasticParam::C2p => m.c2p = v,
        }
    }

    fn bounds(self) -> (f64, f64) {
        match self {
            PlasticParam::Alpha => (0.0, 100.0),
            PlasticParam::FEp | PlasticParam::FGp => (0.0, 10.0),
            PlasticParam::C1p => (1e-6, 1e6),
            PlasticParam::C2p => (-5.0, 5.0),
        }
    }
}

/// A fitted model with its fit statistics.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelFit<M> {
    /// The model with the fitted values in place.
    pub model: M,
    /// The least-squares details (names, values, standard errors, weighted RMS).
    pub fit: LeastSquaresFit,
    /// RMS of σ_model − σ (Pa).
    pub rms_stress: f64,
    /// RMS of (σ_model − σ)/σ over samples with σ ≠ 0 (-).
    pub rms_relative: f64,
}

fn check_data(phi: &[f64], sigma: &[f64], z: &[f64]) -> Result<()> {
    if phi.len() != sigma.len() || phi.len() != z.len() {
        return Err(Error::BadParameter {
            name: "data".into(),
            message: format!(
                "phi, sigma and z must have equal lengths (got {}, {}, {})",
                phi.len(),
                sigma.len(),
                z.len()
            ),
        });
    }
    if phi.is_empty() {
        return Err(Error::BadParameter {
            name: "data".into(),
            message: "no samples to fit".into(),
        });
    }
    if phi.iter().chain(sigma).chain(z).any(|v| !v.is_finite()) {
        return Err(Error::BadParameter {
            name: "data".into(),
            message: "non-finite sample".into(),
        });
    }
    Ok(())
}

fn scale_of(sigma: &[f64], w: Weighting) -> Vec<f64> {
    match w {
        Weighting::Absolute => vec![1.0; sigma.len()],
        Weighting::Relative { floor } => {
            let top = sigma.iter().fold(0.0f64, |m, s| m.max(s.abs()));
            let f = (floor * top).max(f64::MIN_POSITIVE);
            sigma.iter().map(|s| s.abs().max(f)).collect()
        }
    }
}

fn stress_errors(model: impl Fn(usize) -> f64, sigma: &[f64]) -> (f64, f64) {
    let n = sigma.len() as f64;
    let abs = (sigma
        .iter()
        .enumerate()
        .map(|(i, s)| (model(i) - s).powi(2))
        .sum::<f64>()
        / n)
        .sqrt();
    let rel: Vec<f64> = sigma
        .iter()
        .enumerate()
        .filter(|(_, s)| **s != 0.0)
        .map(|(i, s)| ((model(i) - s) / s).powi(2))
        .collect();
    let rel = if rel.is_empty() {
        f64::NAN
    } else {
        (rel.iter().sum::<f64>() / rel.len() as f64).sqrt()
    };
    (abs, rel)
}

/// A compaction model whose constants a fit can set (Eq. 6 elastic, Eq. 10 plastic).
trait FittedModel: Copy {
    type Param: Copy;
    fn stress_at(&self, phi: f64, z: f64) -> f64;
    fn param_name(k: Self::Param) -> &'static str;
    fn param_bounds(k: Self::Param) -> (f64, f64);
    fn param_get(&self, k: Self::Param) -> f64;
    fn param_set(&mut self, k: Self::Param, v: f64);
}

impl FittedModel for ElasticModel {
    type Param = ElasticParam;
    fn stress_at(&self, phi: f64, z: f64) -> f64 {
        self.stress(phi, z)
    }
    fn param_name(k: ElasticParam) -> &'static str {
        k.name()
    }
    fn param_bounds(k: ElasticParam) -> (f64, f64) {
        k.bounds()
    }
    fn param_get(&self, k: ElasticParam) -> f64 {
        k.get(self)
    }
    fn param_set(&mut self, k: ElasticParam, v: f64) {
        k.set(self, v)
    }
}

impl FittedModel for PlasticModel {
    type Param = PlasticParam;
    fn stress_at(&self, phi: f64, z: f64) -> f64 {
        self.stress(phi, z)
    }
    fn param_name(k: PlasticParam) -> &'static str {
        k.name()
    }
    fn param_bounds(k: PlasticParam) -> (f64, f64) {
        k.bounds()
    }
    fn param_get(&self, k: PlasticParam) -> f64 {
        k.get(self)
    }
    fn param_set(&mut self, k: PlasticParam, v: f64) {
        k.set(self, v)
    }
}

/// Least-squares fit of the `free` constants of a model to (Φᵢ, σᵢ, Zᵢ), from `initial`.
fn fit_model<M: FittedModel>(
    phi: &[f64],
    sigma: &[f64],
    z: &[f64],
    initial: &M,
    free: &[M::Param],
    weighting: Weighting,
) -> Result<ModelFit<M>> {
    check_data(phi, sigma, z)?;
    let scale = scale_of(sigma, weighting);
    let params: Vec<Param> = free
        .iter()
        .map(|&k| {
            let (lo, hi) = M::param_bounds(k);
            Param::new(M::param_name(k), initial.param_get(k), lo, hi)
        })
        .collect();
    let build = |p: &[f64]| {
        let mut m = *initial;
        for (&k, v) in free.iter().zip(p) {
            m.param_set(k, *v);
        }
        m
    };
    let fit = levenberg_marquardt(
        &params,
        phi.len(),
        |p, r| {
            let m = build(p);
            for i in 0..phi.len() {
                r[i] = (m.stress_at(phi[i], z[i]) - sigma[i]) / scale[i];
            }
        },
        &LmOptions::default(),
    );
    let model = build(&fit.values);
    let (rms_stress, rms_relative) = stress_errors(|i| model.stress_at(phi[i], z[i]), sigma);
    Ok(ModelFit {
        model,
        fit,
        rms_stress,
        rms_relative,
    })
}

/// Fits the `free` constants of the elastic model (Eq. 6) to samples (Φᵢ, σᵢ, Zᵢ)
/// beyond jamming (σ in Pa, compressive positive), starting from `initial`.
pub fn fit_elastic(
    phi: &[f64],
    sigma: &[f64],
    z: &[f64],
    initial: &ElasticModel,
    free: &[ElasticParam],
    weighting: Weighting,
) -> Result<ModelFit<ElasticModel>> {
    fit_model(phi, sigma, z, initial, free, weighting)
}

/// Fits the `free` constants of the plastic model (Eq. 10) with its elastic part fixed
/// (the paper's procedure), to samples beyond jamming.
pub fn fit_plastic(
    phi: &[f64],
    sigma: &[f64],
    z: &[f64],
    initial: &PlasticModel,
    free: &[PlasticParam],
    weighting: Weighting,
) -> Result<ModelFit<PlasticModel>> {
    fit_model(phi, sigma, z, initial, free, weighting)
}

/// Power law Z − Zc = A (Φ − Φc)^b fitted by linear regression of ln(Z − Zc) on
/// ln(Φ − Φc).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PowerLawFit {
    /// Exponent b (-); the paper's Eq. 17 has 1/2.
    pub exponent: f64,
    /// Standard error of b (-).
    pub exponent_std_error: f64,
    /// Amplitude A (-).
    pub amplitude: f64,
    /// Coefficient of determination of the log–log regression (-).
    pub r_squared: f64,
    /// RMS of the log–log residuals (-).
    pub rms_log: f64,
    /// Samples used (those with Φ > Φc and Z > Zc).
    pub samples: usize,
    pub phi_c: f64,
    pub z_c: f64,
}

impl PowerLawFit {
    /// The fitted law.
    pub fn law(&self) -> CoordinationLaw {
        CoordinationLaw {
            phi_c: self.phi_c,
            z_c: self.z_c,
            amplitude: self.amplitude,
            exponent: self.exponent,
        }
    }
}

/// Fits Z − Zc = A (Φ − Φc)^b on the samples with Φ > Φc and Z > Zc (others are
/// skipped). `None` with fewer than 3 usable samples or no spread in Φ.
pub fn fit_power_law(phi: &[f64], z: &[f64], phi_c: f64, z_c: f64) -> Option<PowerLawFit> {
    let pts: Vec<(f64, f64)> = phi
        .iter()
        .zip(z)
        .filter(|(p, z)| p.is_finite() && z.is_finite() && **p > phi_c && **z > z_c)
        .map(|(p, z)| ((p - phi_c).ln(), (z - z_c).ln()))
        .collect();
    let n = pts.len();
    if n < 3 {
        return None;
    }
    let nf = n as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / nf;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / nf;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let b = sxy / sxx;
    let a = my - b * mx;
    let ssr: f64 = pts.iter().map(|p| (p.1 - a - b * p.0).powi(2)).sum();
    let s2 = ssr / (nf - 2.0).max(1.0);
    Some(PowerLawFit {
        exponent: b,
        exponent_std_error: (s2 / sxx).sqrt(),
        amplitude: a.exp(),
        r_squared: if syy > 0.0 { 1.0 - ssr / syy } else { 1.0 },
        rms_log: (ssr / nf).sqrt(),
        samples: n,
        phi_c,
        z_c,
    })
}

/// Eq. 17 with Zc unknown: fits Zc, A and b of Z = Zc + A (Φ − Φc)^b by
/// Levenberg–Marquardt on the samples with Φ > Φc (Zc ≤ the smallest of their Z), then
/// reports b and its standard error from the log–log regression with that Zc
/// ([`fit_power_law`]). Use it when Z jumps at jamming, so that the recorded Z at the
/// jamming sample is not Zc. `None` with fewer than 4 samples beyond Φc.
pub fn fit_coordination_law(phi: &[f64], z: &[f64], phi_c: f64) -> Option<PowerLawFit> {
    let pts: Vec<(f64, f64)> = phi
        .iter()
        .zip(z)
        .filter(|(p, z)| p.is_finite() && z.is_finite() && **p > phi_c)
        .map(|(p, z)| (*p - phi_c, *z))
        .collect();
    if pts.len() < 4 {
        return None;
    }
    let z_min = pts.iter().fold(f64::INFINITY, |m, p| m.min(p.1));
    let (x_max, z_max) = pts.iter().fold((0.0f64, f64::NEG_INFINITY), |m, p| {
        (m.0.max(p.0), m.1.max(p.1))
    });
    if z_max <= z_min || x_max <= 0.0 {
        return None;
    }
    // Start from Zc just below the smallest Z and the paper's exponent.
    let zc0 = z_min - 0.01 * (z_max - z_min);
    let a0 = (z_max - zc0) / x_max.sqrt();
    let fit = levenberg_marquardt(
        &[
            Param::new("z_c", zc0, f64::NEG_INFINITY, z_min),
            Param::new("amplitude", a0, 0.0, f64::INFINITY),
            Param::new("exponent", 0.5, 0.05, 3.0),
        ],
        pts.len(),
        |q, r| {
            for (ri, (x, z)) in r.iter_mut().zip(&pts) {
                *ri = q[0] + q[1] * x.powf(q[2]) - z;
            }
        },
        &LmOptions::default(),
    );
    if !fit.success {
        return None;
    }
    fit_power_law(phi, z, phi_c, fit.values[0])
}

// ---------------------------------------------------------------------------------------
// The paper's constants against a run.

/// Half-width of the Φ window over which [`PaperDeviation`] averages the stresses for its
/// ratios (-). At the scripts' 2 m/s loading the bottom-wall stress of one sample is noisy
/// (dynamic forces, contacts opening and closing); ±0.005 holds tens of samples at the
/// default step, so the mean is steady, and it is narrow next to the ≈ 0.05 over which
/// the stress doubles above jamming.
pub const RATIO_WINDOW: f64 = 0.005;

/// How far a recorded compaction curve is from a model evaluated with the paper's
/// constants (Eq. 6 with Eqs. 7–9 for elastic particles, Eq. 10 with Eqs. 11–16 for
/// elasto-plastic ones), on the samples beyond the detected jamming point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperDeviation {
    /// Samples compared (those after the jamming point with finite σ and model).
    pub samples: usize,
    /// Relative L2 deviation ‖σ_sim − σ_model‖₂ / ‖σ_sim‖₂ (-).
    pub relative_l2: f64,
    /// Root-mean-square deviation √(mean (σ_sim − σ_model)²) (Pa).
    pub rms: f64,
    /// σ_sim/σ_model at Φ = 0.90: the means of both over the samples with
    /// |Φ − 0.90| ≤ [`RATIO_WINDOW`] (-); `None` when the curve has no sample there.
    pub ratio_at_090: Option<f64>,
    /// The same at Φ = 0.95 (-).
    pub ratio_at_095: Option<f64>,
}

impl PaperDeviation {
    /// Compares recorded stresses σ (Pa) with model stresses (Pa) at the same packing
    /// fractions Φ (all beyond jamming). `None` when no sample pair is finite.
    pub fn compare(phi: &[f64], sigma: &[f64], model: &[f64]) -> Option<PaperDeviation> {
        let pts: Vec<(f64, f64, f64)> = phi
            .iter()
            .zip(sigma)
            .zip(model)
            .map(|((&p, &s), &m)| (p, s, m))
            .filter(|(p, s, m)| p.is_finite() && s.is_finite() && m.is_finite())
            .collect();
        if pts.is_empty() {
            return None;
        }
        let n = pts.len() as f64;
        let d2: f64 = pts.iter().map(|(_, s, m)| (s - m) * (s - m)).sum();
        let s2: f64 = pts.iter().map(|(_, s, _)| s * s).sum();
        let ratio_at = |target: f64| {
            let w: Vec<&(f64, f64, f64)> = pts
                .iter()
                .filter(|(p, _, _)| (p - target).abs() <= RATIO_WINDOW)
                .collect();
            let sim: f64 = w.iter().map(|(_, s, _)| s).sum();
            let mdl: f64 = w.iter().map(|(_, _, m)| m).sum();
            (!w.is_empty() && mdl > 0.0).then(|| sim / mdl)
        };
        Some(PaperDeviation {
            samples: pts.len(),
            relative_l2: if s2 > 0.0 { (d2 / s2).sqrt() } else { f64::NAN },
            rms: (d2 / n).sqrt(),
            ratio_at_090: ratio_at(0.90),
            ratio_at_095: ratio_at(0.95),
        })
    }
}

// ---------------------------------------------------------------------------------------
// Report.

/// Everything fitted from one compaction curve, with the paper's constants beside.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitReport {
    /// Jamming point found on the curve.
    pub jamming: Option<Jamming>,
    /// Coordination at jamming Zc (-), fitted with the Eq. 17 law
    /// ([`fit_coordination_law`]); Z usually jumps at jamming, so the recorded Z there is
    /// not used.
    pub z_c: Option<f64>,
    /// Elastic constants (fE, fG, pc, c1, c2), when the curve is elastic.
    pub elastic: Option<ModelFit<ElasticModel>>,
    /// Plastic constants (α by default), when the curve is elasto-plastic.
    pub plastic: Option<ModelFit<PlasticModel>>,
    /// Eq. 17 exponent fit.
    pub coordination: Option<PowerLawFit>,
    /// The paper's values for comparison.
    pub paper: PaperConstants,
    /// The model with the paper's constants against this curve beyond jamming (Z from
    /// the fitted Eq. 17 law when there is one, else the recorded Z).
    #[serde(default)]
    pub paper_deviation: Option<PaperDeviation>,
    /// The same with pc = 1 − Φc and c2 = −ln Φc of this curve's jamming point
    /// ([`ElasticModel::paper_at_jamming`]), the paper's other constants unchanged.
    #[serde(default)]
    pub paper_deviation_own_jamming: Option<PaperDeviation>,
}

/// A recorded compaction: packing fraction Φ (-), stress σ (Pa, compressive positive)
/// and mean coordination Z (-) per sample.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CompactionCurve {
    pub phi: Vec<f64>,
    pub stress: Vec<f64>,
    pub coordination: Vec<f64>,
}

impl CompactionCurve {
    /// Samples after the jamming index (exclusive), as (Φ, σ, Z).
    fn beyond(&self, j: &Jamming) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let k = j.index + 1;
        (
            self.phi[k..].to_vec(),
            self.stress[k..].to_vec(),
            self.coordination[k..].to_vec(),
        )
    }

    fn check(&self) -> Result<()> {
        check_data(&self.phi, &self.stress, &self.coordination)
    }
}

impl FitReport {
    /// Elastic curve: jamming, the constants of Eq. 6 and the Eq. 17 exponent. As in the
    /// paper, the critical porosity follows from the jamming point, pc = 1 − Φc (the
    /// paper's 0.201 for Φc ≈ 0.8); fE, fG, c1 and c2 are fitted (started from the paper's
    /// values, c2 from −ln Φc; relative weighting). Fitting all five at once is ill-posed on
    /// a short, noisy curve: pc trades off against the exponents.
    pub fn elastic(curve: &CompactionCurve, young: f64, poisson: f64) -> Result<FitReport> {
        curve.check()?;
        let mut rep = FitReport::empty();
        let Some(j) = detect_jamming(&curve.phi, &curve.stress) else {
            return Ok(rep);
        };
        rep.fill_jamming(curve, &j);
        let (p, s, z) = curve.beyond(&j);
        // Must-show 4: Eq. 6 (Eqs. 7–9) with the paper's fE, fG, pc, c1, c2 and the
        // particle's own E and ν, unfitted.
        let paper = ElasticModel::paper(young, poisson);
        rep.paper_deviation = rep.deviation(&p, &s, &z, |phi, z| paper.stress(phi, z));
        let own = ElasticModel::paper_at_jamming(young, poisson, j.phi_c);
        rep.paper_deviation_own_jamming = rep.deviation(&p, &s, &z, |phi, z| own.stress(phi, z));
        let free = [
            ElasticParam::FE,
            ElasticParam::FG,
            ElasticParam::C1,
            ElasticParam::C2,
        ];
        if p.len() > free.len() {
            let mut init = ElasticModel::paper(young, poisson);
            init.p_c = 1.0 - j.phi_c;
            init.c2 = -j.phi_c.ln();
            rep.elastic = Some(fit_elastic(&p, &s, &z, &init, &free, Weighting::default())?);
        }
        Ok(rep)
    }

    /// Elasto-plastic curve: jamming, α of Eq. 11 with the elastic part and the plastic
    /// constants fixed to `elastic` (the paper's procedure), and the Eq. 17 exponent.
    pub fn plastic(
        curve: &CompactionCurve,
        elastic: &ElasticModel,
        yield_stress: f64,
        hardening: f64,
    ) -> Result<FitReport> {
        curve.check()?;
        let mut rep = FitReport::empty();
        let Some(j) = detect_jamming(&curve.phi, &curve.stress) else {
            return Ok(rep);
        };
        rep.fill_jamming(curve, &j);
        let (p, s, z) = curve.beyond(&j);
        // Eq. 10 with the paper's constants throughout (elastic part and α = 2.5), the
        // given E, ν, σy, H, and Eq. 11 counted from this curve's jamming point.
        let paper = PlasticModel::from_elastic(
            ElasticModel::paper(elastic.young, elastic.poisson),
            yield_stress,
            hardening,
            j.phi_c,
        );
        rep.paper_deviation = rep.deviation(&p, &s, &z, |phi, z| paper.stress(phi, z));
        let own = PlasticModel::from_elastic(
            ElasticModel::paper_at_jamming(elastic.young, elastic.poisson, j.phi_c),
            yield_stress,
            hardening,
            j.phi_c,
        );
        rep.paper_deviation_own_jamming = rep.deviation(&p, &s, &z, |phi, z| own.stress(phi, z));
        if p.len() >= 2 {
            let init = PlasticModel::from_elastic(*elastic, yield_stress, hardening, j.phi_c);
            rep.plastic = Some(fit_plastic(
                &p,
                &s,
                &z,
                &init,
                &[PlasticParam::Alpha],
                Weighting::default(),
            )?);
        }
        Ok(rep)
    }

    fn empty() -> FitReport {
        FitReport {
            jamming: None,
            z_c: None,
            elastic: None,
            plastic: None,
            coordination: None,
            paper: PaperConstants::default(),
            paper_deviation: None,
            paper_deviation_own_jamming: None,
        }
    }

    fn fill_jamming(&mut self, curve: &CompactionCurve, j: &Jamming) {
        self.jamming = Some(*j);
        self.coordination = fit_coordination_law(&curve.phi, &curve.coordination, j.phi_c);
        self.z_c = self.coordination.map(|c| c.z_c);
    }

    /// Z for the models at the samples beyond jamming: the fitted Eq. 17 law when there
    /// is one (the paper: "Z can also be defined as a function of Φ (see Eq. (17))", which
    /// also smooths the count's jumps), else the recorded Z.
    pub fn model_coordination(&self, phi: &[f64], z: &[f64]) -> Vec<f64> {
        match self.coordination {
            Some(c) => phi.iter().map(|&p| c.law().z(p)).collect(),
            None => z.to_vec(),
        }
    }

    fn deviation(
        &self,
        phi: &[f64],
        sigma: &[f64],
        z: &[f64],
        model: impl Fn(f64, f64) -> f64,
    ) -> Option<PaperDeviation> {
        let zm = self.model_coordination(phi, z);
        let m: Vec<f64> = phi.iter().zip(&zm).map(|(&p, &z)| model(p, z)).collect();
        PaperDeviation::compare(phi, sigma, &m)
    }

    /// Writes the report as RON (temporary file, then rename).
    pub fn save_ron(&self, path: impl AsRef<Path>) -> Result<()> {
        crate::io::atomic::write_ron_atomic(path, self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const E: f64 = 10e6;
    const NU: f64 = 0.45;

    /// Eq. 17 with Zc = 4 at Φc = 0.8 and Z1 = 6 at Φ1 = 0.97 (typical of Fig. 5).
    fn z_law() -> CoordinationLaw {
        CoordinationLaw::from_reference(0.8, 4.0, 0.97, 6.0)
    }

    /// n samples Φ ∈ [0.805, 0.97] with σ from `f`, times (1 + ε ξ), ξ uniform in [−1, 1]
    /// from a seeded generator (deterministic noise).
    fn synthetic(n: usize, eps: f64, f: impl Fn(f64, f64) -> f64) -> CompactionCurve {
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let law = z_law();
        let mut c = CompactionCurve::default();
        for i in 0..n {
            let phi = 0.805 + (0.97 - 0.805) * i as f64 / (n - 1) as f64;
            let z = law.z(phi);
            let s = f(phi, z) * (1.0 + eps * rng.random_range(-1.0..1.0));
            c.phi.push(phi);
            c.stress.push(s);
            c.coordination.push(z);
        }
        c
    }

    #[test]
    fn eq7_is_the_p_wave_modulus_of_an_isotropic_solid() {
        // With G = E/(2(1+ν)), Eq. 7 must equal M = E(1−ν)/((1+ν)(1−2ν)) = λ + 2μ.
        for nu in [0.0, 0.25, 0.3, 0.45, 0.49] {
            let g = shear_modulus(E, nu);
            let m = effective_p_wave(g, E);
            let m_ref = E * (1.0 - nu) / ((1.0 + nu) * (1.0 - 2.0 * nu));
            assert!((m / m_ref - 1.0).abs() < 1e-12, "ν = {nu}: {m} vs {m_ref}");
            assert!((m / (lame_lambda(E, nu) + 2.0 * g) - 1.0).abs() < 1e-12);
        }
        // ν = 1/4: M = 1.2 E.
        assert!((effective_p_wave(0.4 * E, E) / (1.2 * E) - 1.0).abs() < 1e-12);
        // Singular and limit cases.
        assert_eq!(effective_p_wave(0.0, 0.0), 0.0);
        assert!(effective_p_wave(1.0, 3.0).is_nan());
    }

    #[test]
    fn porous_moduli_and_limits() {
        // Eq. 8 at p = 0 is E; at p = pc/2 it is E 2^-fE; zero at and beyond pc.
        assert_eq!(effective_young(E, 0.0, 0.201, 1.2), E);
        let v = effective_young(E, 0.1005, 0.201, 1.2);
        assert!((v / (E * 0.5f64.powf(1.2)) - 1.0).abs() < 1e-12);
        assert_eq!(effective_young(E, 0.201, 0.201, 1.2), 0.0);
        assert_eq!(effective_shear(1.0, 0.5, 0.201, 0.2), 0.0);
        assert!(effective_young(E, 0.1, 0.0, 1.2).is_nan());
        assert!(effective_young(f64::NAN, 0.1, 0.2, 1.2).is_nan());
        // Below jamming the elastic model gives no stress and no NaN.
        let m = ElasticModel::paper(E, NU);
        assert_eq!(m.stress(0.7, 4.0), 0.0);
        assert_eq!(compaction_stress(1e6, 0.0, 4.0, 0.9, 1.0, 0.23), 0.0);
        assert!(compaction_stress(1e6, -1.0, 4.0, 0.9, 1.0, 0.23).is_nan());
        // 2D bulk modulus K = λ + μ = E/(2(1+ν)(1−2ν)).
        let k = bulk_modulus_2d(E, NU);
        assert!((k / (E / (2.0 * (1.0 + NU) * (1.0 - 2.0 * NU))) - 1.0).abs() < 1e-12);
        // Eq. 5: linear in the strain, σc at εc, growing as ε = ln(h/hᵢ) decreases.
        assert_eq!(linear_stress(-0.1, -0.1, 5e3, 2e6), 5e3);
        assert!((linear_stress(-0.2, -0.1, 5e3, 2e6) - (5e3 + 2e5)).abs() < 1e-6);
        // Eq. 11 and Eq. 17.
        assert_eq!(plastic_fraction(0.7, 0.8, 2.5), 0.0);
        assert!((plastic_fraction(0.9, 0.8, 2.5) - 2.5 * (0.9f64 / 0.8).ln()).abs() < 1e-15);
        assert!((coordination_ratio(0.8 + 0.17 / 4.0, 0.8, 0.97) - 0.5).abs() < 1e-12);
        assert!(coordination_ratio(0.79, 0.8, 0.97).is_nan());
        assert_eq!(z_law().z(0.8), 4.0);
        assert!((z_law().z(0.97) - 6.0).abs() < 1e-12);
        assert!(z_law().z(0.7).is_nan());
    }

    #[test]
    fn eq6_increases_with_packing_fraction_above_jamming() {
        // Paper constants, E = 10 MPa, ν = 0.45, Z from Eq. 17: σ > 0 and strictly
        // increasing on (Φc, 1].
        let m = ElasticModel::paper(E, NU);
        let law = z_law();
        let mut last = 0.0;
        for i in 1..=200 {
            let phi = 0.8 + 0.2 * i as f64 / 200.0;
            let s = m.stress(phi, law.z(phi));
            assert!(s.is_finite() && s > last, "Φ = {phi}: σ = {s} after {last}");
            last = s;
        }
        // Order of magnitude of the paper's Fig. 4: MPa at Φ = 0.97.
        let s97 = m.stress(0.97, law.z(0.97));
        assert!((1e6..2e7).contains(&s97), "{s97}");
        // The plastic model starts at the elastic one at Φc, stays finite and is softer
        // than the elastic at high Φ for σy = 0.4 MPa, H = 1 MPa.
        let p = PlasticModel::from_elastic(m, 0.4e6, 1e6, 0.8);
        assert_eq!(p.stress(0.8, 4.0), m.stress(0.8, 4.0));
        let sp = p.stress(0.97, law.z(0.97));
        assert!(sp.is_finite() && sp < s97, "{sp} vs {s97}");
        // H = 0: σp = σy.
        let p0 = PlasticModel::from_elastic(m, 0.4e6, 0.0, 0.8);
        assert_eq!(p0.plastic_stress(0.9, 5.0), 0.4e6);
    }

    #[test]
    fn eq6_with_the_paper_constants_matches_a_hand_computation() {
        // Paper §4: fE = 1.2, fG = 0.2, pc = 0.201, c1 = 1, c2 = 0.23; E = 10 MPa, ν = 0.45.
        // By hand at Φ = 0.90, Z = 5 (p = 1 − Φ = 0.1):
        //   1 − p/pc = 1 − 0.1/0.201 = 0.502488
        //   G = E/(2·1.45) = 3.448276 MPa, λ = Eν/((1+ν)(1−2ν)) = 31.034483 MPa,
        //   K = λ + μ = 34.482759 MPa (2D, as the paper says below Eq. 6)
        //   Eq. 8: Eeff = E·0.502488^1.2 = 4.378752 MPa
        //   Eq. 9: Geff = G·0.502488^0.2 = 3.004880 MPa
        //   Eq. 7: Meff = Geff(4Geff − Eeff)/(3Geff − Eeff) = 4.952576 MPa
        //   Eq. 6: Meff/(c1 K Z Φ) = 0.0319166, ln Φ + c2 = 0.1246395,
        //          σ = 4.952576/(1.0319166)·0.1246395 MPa = 0.5981942 MPa
        // The paper's sign (tension positive) is −0.598 MPa; the module's is compressive
        // positive (module docs). Tolerance 1e-6: the hand values carry 7 digits.
        let m = ElasticModel::paper(E, NU);
        let rel = |a: f64, b: f64| (a / b - 1.0).abs();
        assert!(rel(m.bulk(), 34.482759e6) < 1e-6, "{}", m.bulk());
        assert!(rel(m.effective_young(0.9), 4.378752e6) < 1e-6);
        assert!(rel(m.effective_shear(0.9), 3.004880e6) < 1e-6);
        assert!(rel(m.effective_p_wave(0.9), 4.952576e6) < 1e-6);
        let s = m.stress(0.9, 5.0);
        assert!(rel(s, 0.5981942e6) < 1e-6, "σ = {s} Pa");
        // And at Φ = 0.95, Z = 5.5: 1 − p/pc = 0.751244, Eeff = 7.094750 MPa,
        // Geff = 3.256553 MPa, Meff = 7.221224 MPa, σ = 1.240752 MPa.
        assert!(rel(m.stress(0.95, 5.5), 1.240752e6) < 1e-6);
        // Below 1 − pc = 0.799 both moduli vanish (Eqs. 8–9) and so does σ.
        assert_eq!(m.stress(0.795, 5.0), 0.0);
        // The jamming relations at Φc = 0.85: pc = 0.15, c2 = −ln 0.85 = 0.1625189; at
        // Φ = 0.90 (1 − p/pc = 1/3) by hand: Eeff = E (1/3)^1.2 = 2.675805 MPa, Geff =
        // G (1/3)^0.2 = 2.768074 MPa, Meff = 4.129422 MPa, Meff/(K·5·0.9) = 0.0266118,
        // ln 0.9 + c2 = 0.0571584, σ = 4.129422/1.0266118 · 0.0571584 MPa = 0.2299128 MPa.
        let j = ElasticModel::paper_at_jamming(E, NU, 0.85);
        assert!((j.p_c - 0.15).abs() < 1e-12 && rel(j.c2, 0.1625189) < 1e-6);
        assert!(rel(j.effective_p_wave(0.9), 4.129422e6) < 1e-6);
        assert!(
            rel(j.stress(0.9, 5.0), 0.2299128e6) < 1e-6,
            "{}",
            j.stress(0.9, 5.0)
        );
        assert_eq!(j.stress(0.85, 5.0), 0.0);
    }

    #[test]
    fn fit_recovers_the_paper_constants_with_pc_fixed() {
        // The report's procedure: pc fixed, fE, fG, c1, c2 free, started 30–50 % off.
        // Data: Eq. 6 with exactly the paper's constants, 60 samples, ±0.5 % noise.
        let truth = ElasticModel::paper(E, NU);
        let c = synthetic(60, 0.005, |p, z| truth.stress(p, z));
        let start = ElasticModel {
            f_e: 1.7,
            f_g: 0.3,
            c1: 0.6,
            c2: 0.16,
            ..truth
        };
        let free = [
            ElasticParam::FE,
            ElasticParam::FG,
            ElasticParam::C1,
            ElasticParam::C2,
        ];
        let fit = fit_elastic(
            &c.phi,
            &c.stress,
            &c.coordination,
            &start,
            &free,
            Weighting::default(),
        )
        .unwrap();
        assert!(fit.fit.success, "{:?}", fit.fit);
        // Within 4 standard errors (as in the five-parameter test above), and each
        // standard error below 25 % of the value (c1 is the weakly determined one).
        for k in free {
            let v = fit.fit.get(k.name()).unwrap();
            let se = fit.fit.std_error(k.name()).unwrap();
            let t = k.get(&truth);
            assert!((v - t).abs() < 4.0 * se, "{}: {v} ± {se} vs {t}", k.name());
            assert!(se < 0.25 * t.abs(), "{}: ± {se}", k.name());
        }
    }

    #[test]
    fn paper_deviation_measures_scale_and_misfit() {
        let m = ElasticModel::paper(E, NU);
        let law = z_law();
        let phi: Vec<f64> = (0..=160).map(|i| 0.81 + 0.16 * i as f64 / 160.0).collect();
        let model: Vec<f64> = phi.iter().map(|&p| m.stress(p, law.z(p))).collect();
        // Data = model: no deviation, ratios 1.
        let d = PaperDeviation::compare(&phi, &model, &model).unwrap();
        assert_eq!(d.samples, 161);
        assert!(d.relative_l2 < 1e-15 && d.rms < 1e-6, "{d:?}");
        assert!((d.ratio_at_090.unwrap() - 1.0).abs() < 1e-12);
        // Data = model / 4: relative L2 = ‖¾ model‖/‖¼ model‖ = 3, every ratio 1/4.
        let quarter: Vec<f64> = model.iter().map(|s| 0.25 * s).collect();
        let d = PaperDeviation::compare(&phi, &quarter, &model).unwrap();
        assert!((d.relative_l2 - 3.0).abs() < 1e-12, "{d:?}");
        assert!((d.ratio_at_090.unwrap() - 0.25).abs() < 1e-12);
        assert!((d.ratio_at_095.unwrap() - 0.25).abs() < 1e-12);
        // A curve that stops at 0.93 has no ratio at 0.95; non-finite pairs are skipped.
        let short: Vec<f64> = phi
            .iter()
            .map(|&p| if p <= 0.93 { p } else { f64::NAN })
            .collect();
        let d = PaperDeviation::compare(&short, &model, &model).unwrap();
        assert!(d.ratio_at_095.is_none() && d.ratio_at_090.is_some());
        assert!(d.samples < 161);
        assert!(PaperDeviation::compare(&[], &[], &[]).is_none());
    }

    #[test]
    fn elastic_fit_recovers_constants_from_synthetic_data() {
        // Truth: constants near the paper's. Data: 60 samples, ±0.5 % deterministic
        // uniform noise. The fit starts 20–50 % off.
        let truth = ElasticModel {
            f_e: 1.1,
            f_g: 0.25,
            p_c: 0.2,
            c1: 0.8,
            c2: 0.22,
            ..ElasticModel::paper(E, NU)
        };
        let c = synthetic(60, 0.005, |p, z| truth.stress(p, z));
        let start = ElasticModel {
            f_e: 1.5,
            f_g: 0.15,
            p_c: 0.22,
            c1: 1.2,
            c2: 0.2,
            ..truth
        };
        let fit = fit_elastic(
            &c.phi,
            &c.stress,
            &c.coordination,
            &start,
            &ElasticParam::ALL,
            Weighting::default(),
        )
        .unwrap();
        assert!(fit.fit.success, "{:?}", fit.fit);
        // Uniform noise of half-width 0.5 % has RMS 0.5/√3 = 0.29 %; the residual of a
        // good fit must be at that level (5 parameters absorb a little: ≤ 0.35 %).
        assert!(fit.rms_relative < 0.0035, "{}", fit.rms_relative);
        // Each constant within 4 standard errors of the truth, and the standard errors
        // small enough to make that meaningful: ≤ 5 % of the value for fE, fG, pc, c2;
        // c1 enters only through Meff/(c1 K Z Φ) ≤ 0.3, so σ is ~4× less sensitive to it
        // and it gets ≤ 25 % (measured: fE ± 2 %, fG ± 1 %, pc ± 0.3 %, c2 ± 0.05 %,
        // c1 ± 16 %).
        for k in ElasticParam::ALL {
            let v = fit.fit.get(k.name()).unwrap();
            let se = fit.fit.std_error(k.name()).unwrap();
            let t = k.get(&truth);
            let rel = if k == ElasticParam::C1 { 0.25 } else { 0.05 };
            assert!((v - t).abs() < 4.0 * se, "{}: {v} ± {se} vs {t}", k.name());
            assert!(se < rel * t.abs(), "{}: ± {se}", k.name());
        }
    }

    #[test]
    fn plastic_fit_recovers_alpha() {
        let el = ElasticModel::paper(E, NU);
        let truth = PlasticModel {
            alpha: 2.5,
            ..PlasticModel::from_elastic(el, 0.4e6, 1e6, 0.8)
        };
        let c = synthetic(40, 0.005, |p, z| truth.stress(p, z));
        let start = PlasticModel {
            alpha: 1.0,
            ..truth
        };
        let fit = fit_plastic(
            &c.phi,
            &c.stress,
            &c.coordination,
            &start,
            &[PlasticParam::Alpha],
            Weighting::default(),
        )
        .unwrap();
        assert!(fit.fit.success, "{:?}", fit.fit);
        let a = fit.fit.get("alpha").unwrap();
        let se = fit.fit.std_error("alpha").unwrap();
        // One parameter, 40 samples with 0.29 % RMS noise: α is determined to ≪ 1 %.
        assert!((a - 2.5).abs() < 4.0 * se && se < 0.025, "{a} ± {se}");
    }

    #[test]
    fn power_law_fit_recovers_exponent_half() {
        // Eq. 17 data with ±1 % deterministic noise on Z − Zc.
        let law = z_law();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let (mut phi, mut z) = (Vec::new(), Vec::new());
        for i in 1..=50 {
            let p = 0.8 + 0.17 * i as f64 / 50.0;
            phi.push(p);
            z.push(4.0 + (law.z(p) - 4.0) * (1.0 + 0.01 * rng.random_range(-1.0..1.0)));
        }
        let f = fit_power_law(&phi, &z, 0.8, 4.0).unwrap();
        // ln-noise ≈ 0.58 % RMS over ln(Φ−Φc) spanning ln 50 ≈ 3.9: σ_b ≈ 0.003.
        assert!((f.exponent - 0.5).abs() < 4.0 * f.exponent_std_error);
        assert!(f.exponent_std_error < 0.01, "{f:?}");
        let a = (6.0 - 4.0) / 0.17f64.sqrt();
        assert!((f.amplitude / a - 1.0).abs() < 0.02, "{f:?}");
        // A linear law (b = 1) is told apart.
        let zl: Vec<f64> = phi.iter().map(|p| 4.0 + 10.0 * (p - 0.8)).collect();
        let f1 = fit_power_law(&phi, &zl, 0.8, 4.0).unwrap();
        assert!((f1.exponent - 1.0).abs() < 1e-9);
        assert!(fit_power_law(&phi[..2], &z[..2], 0.8, 4.0).is_none());
        // Zc unknown: fitted with the law, then b from the regression.
        let g = fit_coordination_law(&phi, &z, 0.8).unwrap();
        assert!((g.z_c - 4.0).abs() < 0.02, "{g:?}");
        assert!(
            (g.exponent - 0.5).abs() < 4.0 * g.exponent_std_error.max(0.005),
            "{g:?}"
        );
    }

    /// Curve: pre-jamming noise ±noise·(final σ) up to index k, then `rise` after.
    fn kinked(n: usize, k: usize, noise: f64, rise: impl Fn(f64) -> f64) -> (Vec<f64>, Vec<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let phi: Vec<f64> = (0..n)
            .map(|i| 0.6 + 0.35 * i as f64 / (n - 1) as f64)
            .collect();
        let top = rise(phi[n - 1] - phi[k]);
        let sigma = phi
            .iter()
            .map(|&p| {
                let base = if p > phi[k] { rise(p - phi[k]) } else { 0.0 };
                base + noise * top * rng.random_range(-1.0..1.0)
            })
            .collect();
        (phi, sigma)
    }

    #[test]
    fn jamming_detection_finds_kinks_within_one_sample() {
        // Linear rise after sample 140 of 300 to 1.9e5 Pa, noise ±200 Pa (0.1 % of the
        // final stress; per sample the rise is 1170 Pa) everywhere.
        let (phi, sigma) = kinked(300, 140, 0.001, |x| 1e6 * x);
        let j = detect_jamming(&phi, &sigma).unwrap();
        assert!(j.index.abs_diff(140) <= 1, "{j:?}");
        assert_eq!(j.phi_c, phi[j.index]);
        assert_eq!(j.sigma_c, sigma[j.index]);
        // The same kink compressed 10× further (final stress 10× larger, so a 1 %-of-final
        // threshold would move by 10 %·…): the onset does not move.
        let (phi2, sigma2) = kinked(300, 140, 0.0001, |x| 1e6 * x + 1e8 * x * x);
        let j2 = detect_jamming(&phi2, &sigma2).unwrap();
        assert!(j2.index.abs_diff(140) <= 1, "{j2:?}");
        // Spikes before jamming (up to 30 % of the final stress, isolated) and a dip after.
        let mut spiky = sigma.clone();
        let top = sigma[299];
        spiky[50] = 0.3 * top;
        spiky[100] = 0.2 * top;
        spiky[200] = 0.0;
        let j3 = detect_jamming(&phi, &spiky).unwrap();
        assert!(j3.index.abs_diff(140) <= 1, "{j3:?}");
        // Unloading after the maximum is ignored.
        let mut unload = sigma.clone();
        unload.extend((0..50).map(|i| top * (1.0 - i as f64 / 50.0)));
        let mut phi_u = phi.clone();
        phi_u.extend((0..50).map(|i| 0.95 - 0.001 * i as f64));
        assert_eq!(detect_jamming(&phi_u, &unload).unwrap().index, j.index);
        // The paper's model: σ = 0 below Φc = 0.8, Eq. 6 above (which rises from ≈ 10 kPa
        // at 0.8 to MPa): found within one sample of 0.8.
        let m = ElasticModel::paper(E, NU);
        let law = z_law();
        let phi: Vec<f64> = (0..400).map(|i| 0.7 + 0.27 * i as f64 / 399.0).collect();
        let sigma: Vec<f64> = phi
            .iter()
            .map(|&p| if p > 0.8 { m.stress(p, law.z(p)) } else { 0.0 })
            .collect();
        let j = detect_jamming(&phi, &sigma).unwrap();
        assert!((j.phi_c - 0.8).abs() <= 0.27 / 399.0 * 1.01, "{j:?}");
        // Degenerate inputs.
        assert!(detect_jamming(&phi[..5], &sigma[..5]).is_none());
        assert!(detect_jamming(&phi, &vec![0.0; phi.len()]).is_none());
        assert!(detect_jamming(&phi, &sigma[..10]).is_none());
        let rising: Vec<f64> = phi.iter().map(|p| 1e6 * p).collect();
        assert!(detect_jamming(&phi, &rising).is_none());
    }

    #[test]
    fn report_from_synthetic_curves() {
        // Elastic: pre-jamming part with tiny stresses, then the paper's model.
        let m = ElasticModel::paper(E, NU);
        let law = z_law();
        let mut c = CompactionCurve::default();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for i in 0..300 {
            let p = 0.7 + 0.27 * i as f64 / 299.0;
            let (s, z) = if p > 0.8 {
                (m.stress(p, law.z(p)), law.z(p))
            } else {
                (200.0 * rng.random::<f64>(), 3.0 + p)
            };
            c.phi.push(p);
            c.stress
                .push(s * (1.0 + 0.002 * rng.random_range(-1.0..1.0)));
            c.coordination.push(z);
        }
        let rep = FitReport::elastic(&c, E, NU).unwrap();
        let j = rep.jamming.unwrap();
        assert!((j.phi_c - 0.8).abs() < 0.002, "{j:?}");
        let el = rep.elastic.as_ref().unwrap();
        assert!(el.fit.success && el.rms_relative < 0.01, "{el:?}");
        let cz = rep.coordination.unwrap();
        assert!((cz.exponent - 0.5).abs() < 0.05, "{cz:?}");
        assert_eq!(rep.paper.alpha, 2.5);
        // The data are the paper's model (±0.2 % noise, Z from Eq. 17 as the report's
        // fitted law): the paper-constant deviation is at the noise level; the fitted Zc
        // and exponent shift Z by well under 1 %, and σ depends on Z only through
        // Meff/(c1 K Z Φ) ≤ 0.3, hence 1 %.
        let d = rep.paper_deviation.unwrap();
        assert!(d.relative_l2 < 0.01, "{d:?}");
        assert!((d.ratio_at_090.unwrap() - 1.0).abs() < 0.01, "{d:?}");
        assert!((d.ratio_at_095.unwrap() - 1.0).abs() < 0.01, "{d:?}");
        // RON round trip of the report.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("fit.ron");
        rep.save_ron(&path).unwrap();
        let back: FitReport = ron::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(back.jamming, rep.jamming);
        assert_eq!(back.paper_deviation, rep.paper_deviation);
        // Bad data is an error, not a panic.
        let bad = CompactionCurve {
            phi: vec![0.8],
            stress: vec![],
            coordination: vec![],
        };
        assert!(matches!(
            FitReport::elastic(&bad, E, NU),
            Err(Error::BadParameter { .. })
        ));
    }

    #[test]
    fn lm_stops_on_a_bound_with_the_constrained_optimum() {
        // y = 2x − 1 fitted by a·x + b with b ≥ 0: the constrained optimum is b = 0 and
        // a = Σxy/Σx² (the least-squares slope through the origin). A projected step that
        // keeps pushing b out of the box must not stall the fit at the iteration limit.
        // Started away from both.
        let xs: Vec<f64> = (1..=30).map(|i| i as f64 / 10.0).collect();
        let ys: Vec<f64> = xs.iter().map(|x| 2.0 * x - 1.0).collect();
        let slope = xs.iter().zip(&ys).map(|(x, y)| x * y).sum::<f64>()
            / xs.iter().map(|x| x * x).sum::<f64>();
        let f = levenberg_marquardt(
            &[
                Param::new("a", 0.5, -10.0, 10.0),
                Param::new("b", 1.0, 0.0, 10.0),
            ],
            xs.len(),
            |p, r| {
                for i in 0..xs.len() {
                    r[i] = p[0] * xs[i] + p[1] - ys[i];
                }
            },
            &LmOptions::default(),
        );
        assert!(f.success, "{f:?}");
        assert!(f.iterations < 100, "{f:?}");
        assert_eq!(f.get("b").unwrap(), 0.0);
        assert!(
            (f.get("a").unwrap() - slope).abs() < 1e-8,
            "{f:?} vs {slope}"
        );
    }

    #[test]
    fn lm_fits_a_known_curve_and_reports_failure() {
        // y = a exp(b x): exact data, recovered to 1e-8.
        let xs: Vec<f64> = (0..20).map(|i| i as f64 / 10.0).collect();
        let ys: Vec<f64> = xs.iter().map(|x| 2.0 * (-1.3 * x).exp()).collect();
        let f = levenberg_marquardt(
            &[
                Param::new("a", 1.0, -10.0, 10.0),
                Param::new("b", 0.0, -10.0, 10.0),
            ],
            xs.len(),
            |p, r| {
                for i in 0..xs.len() {
                    r[i] = p[0] * (p[1] * xs[i]).exp() - ys[i];
                }
            },
            &LmOptions::default(),
        );
        assert!(f.success, "{f:?}");
        assert!((f.get("a").unwrap() - 2.0).abs() < 1e-8);
        assert!((f.get("b").unwrap() + 1.3).abs() < 1e-8);
        // Non-finite residuals at the start: failure, no panic.
        let g = levenberg_marquardt(
            &[Param::new("a", 1.0, -10.0, 10.0)],
            3,
            |_, r| r.fill(f64::NAN),
            &LmOptions::default(),
        );
        assert!(!g.success);
    }
}
