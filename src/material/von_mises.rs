//! Von Mises plasticity with bilinear (linear isotropic) hardening, plane strain.
//!
//! Return mapping (radial return) in the 3D deviatoric space, with σ_zz and εᵖ_zz kept:
//!
//! * elastic trial: σᵗʳ = σₙ + C:Δε (Δε_zz = 0), sᵗʳ = dev σᵗʳ, qᵗʳ = √(3/2 sᵗʳ:sᵗʳ);
//! * yield function f = q − (σy + H ε̄ᵖ);
//! * if fᵗʳ > 0: Δγ = fᵗʳ/(3μ + H), s = (1 − 3μΔγ/qᵗʳ) sᵗʳ, pressure unchanged,
//!   Δεᵖ = (3/2) Δγ sᵗʳ/qᵗʳ (trace-free, with a zz component), ε̄ᵖ += Δγ;
//! * consistent tangent D = K 1⊗1 + 2μβ I_dev − 2μγ̄ n⊗n with β = 1 − 3μΔγ/qᵗʳ,
//!   γ̄ = 3μ/(3μ + H) − (1 − β), n = sᵗʳ/|sᵗʳ|, restricted to the in-plane Voigt rows and
//!   columns (xx, yy, γxy).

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
    /// Checks σy > 0 and H ≥ 0 (H = 0: perfect plasticity).
    pub fn new(elastic: LinearElastic, yield_stress: f64, hardening: f64) -> Result<Self> {
        check_range("yield_stress", yield_stress, Some((0.0, false)), None, "Pa")?;
        check_range("hardening", hardening, Some((0.0, true)), None, "Pa")?;
        Ok(VonMises {
            elastic,
            yield_stress,
            hardening,
        })
    }

    /// Current yield stress σy + H ε̄ᵖ (Pa) for an equivalent plastic strain ε̄ᵖ.
    pub fn flow_stress(&self, eq_plastic_strain: f64) -> f64 {
        self.yield_stress + self.hardening * eq_plastic_strain
    }

    /// Yield function f = q − (σy + H ε̄ᵖ) (Pa) of a state; f ≤ 0 is admissible.
    pub fn yield_function(&self, state: &MaterialState) -> f64 {
        state.stress.von_mises() - self.flow_stress(state.eq_plastic_strain)
    }

    /// Plastic tangent modulus of the uniaxial-stress curve, Eₚ = E H/(E + H) (Pa).
    pub fn plastic_tangent_modulus(&self) -> f64 {
        let e = self.elastic.young;
        e * self.hardening / (e + self.hardening)
    }

    pub(crate) fn update(&self, old: &MaterialState, de: &Sym, new: &mut MaterialState) -> Mat3 {
        // Elastic trial state (de.zz ignored by stress_increment: plane strain).
        let trial = old.stress.add(&self.elastic.stress_increment(de));
        let mut s_tr = trial.dev();
        // Make the deviator trace-free to round-off of |s| rather than of the pressure, so
        // that the plastic strain increment stays trace-free under high pressure.
        s_tr.zz = -(s_tr.xx + s_tr.yy);
        let q_tr = (1.5 * s_tr.ddot(&s_tr)).sqrt();
        let f_tr = q_tr - self.flow_stress(old.eq_plastic_strain);
        if f_tr.is_nan() || f_tr <= 0.0 {
            // Elastic step (also taken for a NaN trial, which the caller detects).
            new.stress = trial;
            new.plastic_strain = old.plastic_strain;
            new.eq_plastic_strain = old.eq_plastic_strain;
            return self.elastic.tangent();
        }

        // Radial return. q_tr > σy + Hε̄ᵖ ≥ σy > 0, so the divisions are safe.
        let mu = self.elastic.shear();
        let h = self.hardening;
        let dgamma = f_tr / (3.0 * mu + h);
        let ratio = 3.0 * mu * dgamma / q_tr; // 1 − β, in (0, 1)
                                              // σ = σᵗʳ − 2μ Δεᵖ = σᵗʳ − 3μΔγ sᵗʳ/qᵗʳ: the pressure is untouched.
        new.stress = trial.sub(&s_tr.scale(ratio));
        new.plastic_strain = old.plastic_strain.add(&s_tr.scale(1.5 * dgamma / q_tr));
        new.eq_plastic_strain = old.eq_plastic_strain + dgamma;

        // Consistent tangent.
        let k = self.elastic.bulk();
        let beta = 1.0 - ratio;
        let gbar = 3.0 * mu / (3.0 * mu + h) - ratio;
        let n = s_tr.scale(1.0 / s_tr.norm());
        // In-plane components of n, in the order (xx, yy, xy). The tensor tangent is
        // D_ijkl; the Voigt column of γxy = 2ε_xy collects D_ij,xy + D_ij,yx times ε_xy,
        // i.e. D_ij,xy per unit γxy. Hence the shear column uses n_xy once (no factor 2)
        // and I_dev,xyxy = 1/2.
        let nv = [n.xx, n.yy, n.xy];
        let mut d = Mat3::zeros();
        for i in 0..3 {
            for j in 0..3 {
                let iso = match (i, j) {
                    (0, 0) | (1, 1) => k + 2.0 * mu * beta * (2.0 / 3.0),
                    (0, 1) | (1, 0) => k - 2.0 * mu * beta / 3.0,
                    (2, 2) => mu * beta,
                    _ => 0.0,
                };
                d[(i, j)] = iso - 2.0 * mu * gbar * nv[i] * nv[j];
            }
        }
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Material;

    /// Soft particle: E = 10 MPa, ν = 0.3, σy = 100 kPa (yield strain ~1e-2).
    fn model(h: f64) -> VonMises {
        VonMises::new(LinearElastic::new(10e6, 0.3, 1000.0).unwrap(), 1e5, h).unwrap()
    }

    fn step(m: &VonMises, s: &MaterialState, de: Sym) -> (MaterialState, Mat3) {
        let mut n = MaterialState::default();
        let d = m.update(s, &de, &mut n);
        (n, d)
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    #[test]
    fn rejects_bad_parameters() {
        let e = LinearElastic::new(10e6, 0.3, 1000.0).unwrap();
        assert!(VonMises::new(e.clone(), 0.0, 1e5).is_err());
        assert!(VonMises::new(e.clone(), 1e5, -1.0).is_err());
        assert!(VonMises::new(e.clone(), f64::NAN, 1.0).is_err());
        assert!(VonMises::new(e, 1e5, 0.0).is_ok());
    }

    #[test]
    fn helpers() {
        let m = model(2e6);
        let ep = m.plastic_tangent_modulus();
        assert!(rel(ep, 10e6 * 2e6 / 12e6) < 1e-14);
        assert_eq!(model(0.0).plastic_tangent_modulus(), 0.0);
        let s = MaterialState {
            eq_plastic_strain: 0.01,
            ..Default::default()
        };
        assert!(rel(m.yield_function(&s), -(1e5 + 2e4)) < 1e-14);
    }

    #[test]
    fn is_plastic_and_elastic_below_yield_matches_linear_elastic() {
        let m = model(1e6);
        let mat = Material::VonMises(m.clone());
        assert!(mat.is_plastic());
        assert!(!Material::LinearElastic(m.elastic.clone()).is_plastic());
        // Start from a non-trivial elastic, hardened state; q stays well below yield.
        let old = MaterialState {
            stress: Sym::new(-2e4, -3e4, 1e4, -1.5e4),
            plastic_strain: Sym::new(1e-3, -2e-3, 5e-4, 1e-3),
            eq_plastic_strain: 2e-3,
        };
        let de = Sym::new(-1e-3, 5e-4, 2e-4, 0.7); // zz must be ignored
        let mut a = MaterialState::default();
        let mut b = MaterialState::default();
        let da = mat.update(&old, &de, &mut a);
        let db = m.elastic.update(&old, &de, &mut b);
        assert!(m.yield_function(&a) < -0.1 * m.yield_stress);
        assert_eq!(a, b);
        assert_eq!(da, db);
    }

    /// Uniaxial strain (only ε_yy, compression, many increments) with hardening.
    ///
    /// With ε_xx = ε_zz = 0 the strain deviator is ε_yy·diag(−1, 2, −1)/3: a fixed direction.
    /// Starting from σ = 0 the stress deviator stays s = a·diag(−1, 2, −1)/3, so q = |a| and
    /// s_yy = (2/3)·a; the trial deviator rises by dq_tr = 2μ|dε| per step. Radial return on a
    /// fixed direction is exact for any step size:
    /// * elastic: q = 2μ|ε| up to the yield strain ε₀ = σy/(2μ), σ_yy = (λ + 2μ) ε;
    /// * plastic: Δγ = 2μ|dε|/(3μ + H), dq = H Δγ, so q = σy + 2μH/(3μ+H)(|ε| − ε₀) and
    ///   σ_yy = K ε − (2/3) q (compression), i.e. dσ_yy/dε_yy = K + (4/3) μH/(3μ + H);
    /// * ε̄ᵖ = 2μ(|ε| − ε₀)/(3μ + H), σ_xx = σ_zz.
    ///
    /// Only round-off separates the incremental result from the closed form: a few hundred
    /// additions of O(σ) terms give ~1e-13 relative, so 1e-9 is a safe bound that still
    /// catches any wrong modulus (a missing H or μ factor changes the slope by O(1)).
    #[test]
    fn uniaxial_strain_follows_closed_form_bilinear_curve() {
        for h in [0.0, 3e5, 2e6] {
            let m = model(h);
            let (mu, k) = (m.elastic.shear(), m.elastic.bulk());
            let e0 = m.yield_stress / (2.0 * mu);
            let c = 2.0 * mu * h / (3.0 * mu + h);
            let deps = -e0 / 37.0; // yield falls inside a step
            let mut s = MaterialState::default();
            let mut prev_syy = 0.0;
            let mut n_plastic = 0;
            for i in 1..=400 {
                let (n, d) = step(&m, &s, Sym::new(0.0, deps, 0.0, 0.0));
                let eps = deps * i as f64;
                let a = eps.abs();
                let (q, syy, ebar) = if a <= e0 {
                    (2.0 * mu * a, m.elastic.p_wave_modulus() * eps, 0.0)
                } else {
                    let q = m.yield_stress + c * (a - e0);
                    (
                        q,
                        k * eps - 2.0 / 3.0 * q,
                        2.0 * mu * (a - e0) / (3.0 * mu + h),
                    )
                };
                assert!(
                    rel(n.stress.yy, syy) < 1e-9,
                    "step {i}: {} vs {syy}",
                    n.stress.yy
                );
                assert!(rel(n.stress.von_mises(), q) < 1e-9);
                assert!((n.eq_plastic_strain - ebar).abs() < 1e-9 * e0);
                assert!((n.stress.xx - n.stress.zz).abs() < 1e-9 * q);
                if a > e0 + deps.abs() {
                    // Fully plastic step: the slope is the closed-form one, and so is the
                    // tangent's D_yy,yy.
                    n_plastic += 1;
                    let slope = (n.stress.yy - prev_syy) / deps;
                    let expect = k + 4.0 / 3.0 * mu * h / (3.0 * mu + h);
                    assert!(rel(slope, expect) < 1e-9, "slope {slope} vs {expect}");
                    assert!(rel(d[(1, 1)], expect) < 1e-12);
                }
                prev_syy = n.stress.yy;
                s = n;
            }
            assert!(n_plastic > 300);
        }
    }

    /// Simple shear (only γxy, many increments) with hardening.
    ///
    /// The strain deviator is pure shear, so σ stays pure shear (pressure 0, σ_xx = σ_yy =
    /// σ_zz = 0) with q = √3|τ|. Elastic: τ = μγ up to γ₀ = σy/(√3 μ). Plastic: the trial q
    /// rises by √3 μ dγ, Δγ = √3 μ dγ/(3μ + H), dτ = HΔγ/√3, so
    /// τ = σy/√3 + μH/(3μ + H)(γ − γ₀), and ε̄ᵖ = γᵖ/√3 with γᵖ = γ − τ/μ.
    /// Exact for any step size (fixed direction), tolerance as for uniaxial strain.
    #[test]
    fn simple_shear_follows_closed_form() {
        for h in [0.0, 5e5, 4e6] {
            let m = model(h);
            let mu = m.elastic.shear();
            let g0 = m.yield_stress / (3f64.sqrt() * mu);
            let c = mu * h / (3.0 * mu + h);
            let dg = g0 / 23.3;
            let mut s = MaterialState::default();
            let mut prev = 0.0;
            for i in 1..=300 {
                let (n, d) = step(&m, &s, Sym::new(0.0, 0.0, 0.5 * dg, 0.0));
                let g = dg * i as f64;
                let tau = if g <= g0 {
                    mu * g
                } else {
                    m.yield_stress / 3f64.sqrt() + c * (g - g0)
                };
                assert!(
                    rel(n.stress.xy, tau) < 1e-9,
                    "step {i}: {} vs {tau}",
                    n.stress.xy
                );
                let diag = n.stress.xx.abs() + n.stress.yy.abs() + n.stress.zz.abs();
                assert!(diag < 1e-9 * tau);
                let ebar = (g - tau / mu).max(0.0) / 3f64.sqrt();
                assert!((n.eq_plastic_strain - ebar).abs() < 1e-9 * g0);
                assert!((2.0 * n.plastic_strain.xy - (g - tau / mu).max(0.0)).abs() < 1e-9 * g0);
                if g > g0 + dg {
                    let slope = (n.stress.xy - prev) / dg;
                    if h > 0.0 {
                        assert!(rel(slope, c) < 1e-9, "slope {slope} vs {c}");
                        assert!(rel(d[(2, 2)], c) < 1e-12);
                    } else {
                        assert!(slope.abs() < 1e-9 * mu, "slope {slope}");
                        assert!(d[(2, 2)].abs() < 1e-9 * mu);
                    }
                }
                prev = n.stress.xy;
                s = n;
            }
        }
    }

    /// Deterministic pseudo-random numbers in [−1, 1) (LCG, no dependency).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        }
    }

    /// Mixed, non-proportional path: a compression bias plus random increments.
    ///
    /// After a return f = fᵗʳ − (3μ + H)Δγ = 0 exactly; round-off in q (~1e-16 q, q ≲ 10σy)
    /// leaves |f| ~ 1e-15 σy, so 1e-10 σy is loose yet catches a wrong Δγ. The plastic strain
    /// increment is (3/2)Δγ sᵗʳ/qᵗʳ whose trace is round-off of dev(): 1e-14 relative to
    /// |εᵖ| allows accumulation over the path.
    #[test]
    fn return_mapping_invariants_on_random_path() {
        for h in [0.0, 1e6] {
            let m = model(h);
            let e0 = m.yield_stress / m.elastic.young;
            let mut rng = Lcg(42 + h as u64);
            let mut s = MaterialState::default();
            let mut n_plastic = 0;
            for _ in 0..500 {
                let de = Sym::new(
                    e0 * (0.3 * rng.next() + 0.05),
                    e0 * (0.3 * rng.next() - 0.15),
                    e0 * 0.3 * rng.next(),
                    0.0,
                );
                let (n, _) = step(&m, &s, de);
                assert!(n.stress.is_finite() && n.plastic_strain.is_finite());
                assert!(n.eq_plastic_strain >= s.eq_plastic_strain);
                if n.eq_plastic_strain > s.eq_plastic_strain {
                    n_plastic += 1;
                    assert!(m.yield_function(&n).abs() <= 1e-10 * m.yield_stress);
                    // Plastic incompressibility: pressure unchanged by the return.
                    let p_trial = s.stress.add(&m.elastic.stress_increment(&de)).trace();
                    assert!((n.stress.trace() - p_trial).abs() <= 1e-12 * m.yield_stress);
                } else {
                    assert!(m.yield_function(&n) <= 1e-10 * m.yield_stress);
                }
                let ep = n.plastic_strain;
                assert!(ep.trace().abs() <= 1e-14 * ep.norm().max(1e-300));
                // ε̄ᵖ ≥ √(2/3)|εᵖ| (equality for proportional flow).
                assert!(n.eq_plastic_strain >= (2.0f64 / 3.0).sqrt() * ep.norm() * (1.0 - 1e-12));
                s = n;
            }
            assert!(
                n_plastic > 100,
                "path should be mostly plastic: {n_plastic}"
            );
        }
    }

    /// Unloading after yield in uniaxial strain is elastic.
    ///
    /// The test is uniaxial strain (ε_xx = ε_zz = 0), so the exact elastic slope is the
    /// P-wave modulus λ + 2μ, not E (E is the slope in uniaxial *stress*). After compression
    /// to q = σ_c the elastic range on reversal is Δq = 2σ_c, i.e. |Δε| = σ_c/μ; we unload
    /// half of it. Linear steps: only round-off, 1e-9 relative.
    #[test]
    fn unloading_after_yield_is_elastic() {
        let m = model(1e6);
        let mu = m.elastic.shear();
        let e0 = m.yield_stress / (2.0 * mu);
        let mut s = MaterialState::default();
        for _ in 0..100 {
            s = step(&m, &s, Sym::new(0.0, -0.05 * e0, 0.0, 0.0)).0;
        }
        assert!(s.eq_plastic_strain > 0.0);
        let sc = m.flow_stress(s.eq_plastic_strain);
        let n_steps = 50;
        let deps = 0.5 * sc / mu / n_steps as f64;
        let (ebar, ep) = (s.eq_plastic_strain, s.plastic_strain);
        for _ in 0..n_steps {
            let (n, d) = step(&m, &s, Sym::new(0.0, deps, 0.0, 0.0));
            let slope = (n.stress.yy - s.stress.yy) / deps;
            assert!(rel(slope, m.elastic.p_wave_modulus()) < 1e-9, "{slope}");
            assert_eq!(d, m.elastic.tangent());
            assert_eq!(n.eq_plastic_strain, ebar);
            assert_eq!(n.plastic_strain, ep);
            s = n;
        }
        // Continuing the reversal yields again, in tension of the deviator.
        for _ in 0..2 * n_steps {
            s = step(&m, &s, Sym::new(0.0, deps, 0.0, 0.0)).0;
        }
        assert!(s.eq_plastic_strain > ebar);
        assert!(s.stress.yy - s.stress.xx > 0.0);
    }

    /// Central finite differences of the update w.r.t. the Voigt increment (xx, yy, γxy).
    fn fd_tangent(m: &VonMises, old: &MaterialState, de: &Sym, h: f64) -> Mat3 {
        let mut d = Mat3::zeros();
        for j in 0..3 {
            let mut dp = *de;
            let mut dm = *de;
            match j {
                0 => {
                    dp.xx += h;
                    dm.xx -= h;
                }
                1 => {
                    dp.yy += h;
                    dm.yy -= h;
                }
                _ => {
                    // γxy = 2ε_xy
                    dp.xy += 0.5 * h;
                    dm.xy -= 0.5 * h;
                }
            }
            let sp = step(m, old, dp).0.stress.stress_voigt();
            let sm = step(m, old, dm).0.stress.stress_voigt();
            d.set_column(j, &((sp - sm) / (2.0 * h)));
        }
        d
    }

    /// Tangent vs central finite differences, elastic and plastic, H = 0 and H > 0.
    ///
    /// Strains are ~1e-2 and the step h = 1e-8: truncation error ~(h/ε)² ~ 1e-12, round-off
    /// ~1e-16·|σ|/(h·|D|) ~ 1e-10 (relative to the largest entry, the error measure used,
    /// since some entries are 0). 1e-6 leaves a wide margin while any wrong factor (e.g. the
    /// shear 1/2, or the hardening term) gives errors of 1e-2 or more.
    #[test]
    fn tangent_matches_finite_differences() {
        let fd_h = 1e-8;
        for h in [0.0, 1e6] {
            let m = model(h);
            let e0 = m.yield_stress / m.elastic.young;
            let mut rng = Lcg(7 + h as u64);
            let mut n_plastic = 0;
            let mut n_elastic = 0;
            for case in 0..24 {
                // Old states: virgin, or pre-stressed and pre-hardened (on or inside yield).
                let old = if case % 3 == 0 {
                    MaterialState::default()
                } else {
                    let mut st = MaterialState::default();
                    let de = Sym::new(
                        rng.next() * 3.0 * e0,
                        rng.next() * 3.0 * e0,
                        rng.next() * 3.0 * e0,
                        0.0,
                    );
                    st = step(&m, &st, de).0;
                    st
                };
                // Small increments stay elastic from a virgin state; large ones yield.
                let scale = if case % 2 == 0 { 0.2 * e0 } else { 4.0 * e0 };
                let de = Sym::new(
                    scale * rng.next(),
                    scale * rng.next(),
                    0.5 * scale * rng.next(),
                    0.0,
                );
                let (n, d) = step(&m, &old, de);
                let plastic = n.eq_plastic_strain > old.eq_plastic_strain;
                if plastic {
                    // Keep away from the elastic/plastic kink, where FD is meaningless.
                    let q_tr = old.stress.add(&m.elastic.stress_increment(&de)).von_mises();
                    if q_tr < 1.01 * m.flow_stress(old.eq_plastic_strain) {
                        continue;
                    }
                    n_plastic += 1;
                } else {
                    if m.yield_function(&n) > -0.01 * m.yield_stress {
                        continue;
                    }
                    n_elastic += 1;
                    assert_eq!(d, m.elastic.tangent());
                }
                let dfd = fd_tangent(&m, &old, &de, fd_h);
                let err = (dfd - d).abs().max() / d.abs().max();
                assert!(
                    err < 1e-6,
                    "case {case} plastic {plastic}: err {err}\n{d}\n{dfd}"
                );
                if plastic {
                    // The plastic tangent really differs from the elastic one.
                    let diff = (d - m.elastic.tangent()).abs().max() / d.abs().max();
                    assert!(diff > 1e-3);
                    // Symmetric (associated flow).
                    assert!((d - d.transpose()).abs().max() < 1e-12 * d.abs().max());
                }
            }
            assert!(n_plastic >= 6 && n_elastic >= 3, "{n_plastic} {n_elastic}");
        }
    }

    /// Perfect plasticity: continued loading keeps q = σy, ε̄ᵖ grows, nothing non-finite.
    /// After each return q = qᵗʳ − 3μΔγ = σy up to round-off of q (~1e-15 relative; loads
    /// up to 50× the yield strain keep the trial q within ~100σy) hence 1e-10.
    #[test]
    fn perfect_plasticity_stays_on_yield_surface() {
        let m = model(0.0);
        let e0 = m.yield_stress / m.elastic.young;
        let mut s = MaterialState::default();
        let dirs = [
            Sym::new(0.0, -1.0, 0.0, 0.0),
            Sym::new(0.0, 0.0, 0.5, 0.0),
            Sym::new(1.0, -1.0, 0.2, 0.0),
            // Equal in-plane compression: with ε_zz = 0 it still has a deviator, so it keeps
            // yielding while the pressure builds up.
            Sym::new(-0.3, -0.3, 0.0, 0.0),
        ];
        let mut plastic_steps = 0;
        for dir in dirs {
            for _ in 0..200 {
                let (n, d) = step(&m, &s, dir.scale(0.25 * e0));
                assert!(n.stress.is_finite() && n.plastic_strain.is_finite());
                assert!(d.iter().all(|x| x.is_finite()));
                assert!(n.eq_plastic_strain >= s.eq_plastic_strain);
                if n.eq_plastic_strain > s.eq_plastic_strain {
                    plastic_steps += 1;
                    assert!(rel(n.stress.von_mises(), m.yield_stress) < 1e-10);
                } else {
                    assert!(n.stress.von_mises() <= m.yield_stress * (1.0 + 1e-12));
                }
                s = n;
            }
        }
        assert!(plastic_steps > 600);
        assert!(s.eq_plastic_strain > 10.0 * e0);
        // With H = 0, D = K 1⊗1 + 2μβ (I_dev − n⊗n) is positive semi-definite, and so is its
        // in-plane Voigt restriction (εᵀDε in Voigt form equals ε:D:ε).
        let (_, d) = step(&m, &s, Sym::new(0.0, -0.25 * e0, 0.0, 0.0));
        let eig = nalgebra::SymmetricEigen::new(0.5 * (d + d.transpose())).eigenvalues;
        assert!(eig.iter().all(|&x| x > -1e-9 * d.abs().max()), "{eig}");
    }
}
