//! Tests of the packing generator.

use super::*;
use crate::generate::packing::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::OnceLock;

/// The paper's assembly (300 discs of 2–4 mm), generated once for all tests.
fn paper_packing() -> &'static (Packing, PackingInfo) {
    static P: OnceLock<(Packing, PackingInfo)> = OnceLock::new();
    P.get_or_init(|| PackingSpec::default().generate_with_info().unwrap())
}

/// The number mean of a large sample of the law tends to `mean_diameter` (standard
/// error of the mean of 10⁵ draws ≈ 2e-6 m for a 2–4 mm law: 5 of them is 1e-5).
#[test]
fn mean_diameter_is_the_mean_of_the_sampled_law() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let d = sample_diameters(100_000, 2e-3, 4e-3, &mut rng);
    let mean = d.iter().sum::<f64>() / d.len() as f64;
    assert!((mean - mean_diameter(2e-3, 4e-3)).abs() < 1e-5, "{mean}");
    assert_eq!(mean_diameter(3e-3, 3e-3), 3e-3);
}

/// Kolmogorov–Smirnov distance of a sample to the analytic CDF.
fn ks_distance(sample: &[f64], d_min: f64, d_max: f64) -> f64 {
    let mut s = sample.to_vec();
    s.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let n = s.len() as f64;
    s.iter()
        .enumerate()
        .map(|(i, &d)| {
            let f = diameter_cdf(d, d_min, d_max);
            (f - i as f64 / n).abs().max(((i + 1) as f64 / n - f).abs())
        })
        .fold(0.0, f64::max)
}

#[test]
fn quantile_inverts_cdf_and_hits_bounds() {
    for k in 0..=10 {
        let u = k as f64 / 10.0;
        let d = diameter_quantile(u, 2e-3, 4e-3);
        assert!((diameter_cdf(d, 2e-3, 4e-3) - u).abs() < 1e-12);
    }
    assert_eq!(diameter_quantile(0.0, 2e-3, 4e-3), 2e-3);
    assert!((diameter_quantile(1.0, 2e-3, 4e-3) - 4e-3).abs() < 1e-15);
    // The median of p ∝ d⁻² on [2, 4] is the harmonic mean 2·2·4/(2+4) = 8/3.
    assert!((diameter_quantile(0.5, 2.0, 4.0) - 8.0 / 3.0).abs() < 1e-12);
    // Monodisperse.
    assert_eq!(diameter_quantile(0.3, 3e-3, 3e-3), 3e-3);
}

#[test]
fn iid_samples_follow_inverse_square_law() {
    // n = 2000: the 1 % critical value of the KS statistic is 1.63/√n = 0.0364.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let n = 2000;
    let d = sample_diameters(n, 2e-3, 4e-3, &mut rng);
    assert!(d.iter().all(|&d| (2e-3..=4e-3).contains(&d)));
    let ks = ks_distance(&d, 2e-3, 4e-3);
    assert!(ks < 1.63 / (n as f64).sqrt(), "KS = {ks}");
    // A uniform-in-diameter sample must fail the same test (the test can fail).
    let u: Vec<f64> = (0..n).map(|_| rng.random_range(2e-3..4e-3)).collect();
    assert!(ks_distance(&u, 2e-3, 4e-3) > 1.63 / (n as f64).sqrt());
}

#[test]
fn packing_sizes_follow_law_and_equal_area_per_interval() {
    let (p, _) = paper_packing();
    let d = p.diameters();
    assert_eq!(d.len(), 300);
    assert!(d.iter().all(|&d| (2e-3..=4e-3).contains(&d)));
    // Stratified sampling: KS ≤ 1/n by construction; require the 1 % critical value.
    let ks = ks_distance(&d, 2e-3, 4e-3);
    assert!(
        ks < 1.63 / (d.len() as f64).sqrt() && ks <= 1.0 / 300.0 + 1e-12,
        "KS = {ks}"
    );
    // "Uniform by volume fraction": each of 4 equal diameter bins holds 1/4 of the
    // area. Strata sampling leaves at most one disc per bin boundary misplaced: the
    // bin share can move by ≈ (4 mm)²/Σd² ≈ 0.2 %; allow 1 %.
    let total: f64 = d.iter().map(|d| d * d).sum();
    for b in 0..4 {
        let (lo, hi) = (2e-3 + 0.5e-3 * b as f64, 2e-3 + 0.5e-3 * (b + 1) as f64);
        let a: f64 = d
            .iter()
            .filter(|&&d| d >= lo && (d < hi || b == 3))
            .map(|d| d * d)
            .sum();
        assert!((a / total - 0.25).abs() < 0.01, "bin {b}: {}", a / total);
    }
}

#[test]
fn paper_packing_is_jammed_without_overlap() {
    let (p, info) = paper_packing();
    assert!(info.jammed, "{info:?}");
    assert_eq!(info.capped, 0, "{info:?}");
    // Overlaps are relaxed below 1e-9 ⟨d⟩; the brief allows 1e-4 d_min.
    assert!(p.max_overlap() <= 1e-4 * 2e-3, "{}", p.max_overlap());
    // All discs inside the box.
    for d in &p.discs {
        for a in 0..2 {
            assert!(d.center[a] - d.radius >= p.box_min[a] - 1e-9 * 3e-3);
            assert!(d.center[a] + d.radius <= p.box_max[a] + 1e-9 * 3e-3);
        }
    }
    // Square box.
    assert!((p.width() / p.height() - 1.0).abs() < 1e-12);
    // Jamming of frictionless bidisperse/polydisperse discs: Φ_J ≈ 0.84 periodic;
    // walls and 300 discs lower it by a few per cent. The band 0.78–0.86 excludes
    // loose (RSA 0.35–0.55) and crystalline (≥ 0.87) packings.
    let phi = p.packing_fraction();
    assert!((0.78..0.86).contains(&phi), "Φ = {phi}");
    // A jammed frictionless packing is isostatic: its non-rattler discs (N' of them,
    // 2 degrees of freedom each, walls fixed) carry 2N' + 1 contacts (the +1 is the
    // box size). A loose packing is far below (Z ≈ 2–3 at Φ = 0.75). The returned
    // state is the last free one, ≤ 1e-5 below Φ_J: being unjammed it is slightly
    // hypostatic (measured: 5 of 547 backbone contacts open for seed 1). Allow 3 %.
    // Contact gaps of the force network are ≤ 1e-9 ⟨d⟩, so 1e-6 d_max separates them.
    let c = p.coordination(1e-6 * 3e-3);
    let n_live = 300 - c.rattlers;
    let ratio = c.backbone_contacts as f64 / (2 * n_live + 1) as f64;
    assert!((0.97..1.01).contains(&ratio), "{c:?}, ratio {ratio}");
    // Rattlers are typically 5–10 % of a jammed 2D packing.
    assert!(c.rattlers < 45, "{c:?}");
}

/// The packing in the generator's scaled units.
fn relax_from(p: &Packing) -> Relax {
    let unit = p.diameters().iter().sum::<f64>() / p.discs.len() as f64;
    let r = p.discs.iter().map(|d| d.radius / unit).collect();
    let x = p
        .discs
        .iter()
        .map(|d| [d.center[0] / unit, d.center[1] / unit])
        .collect();
    Relax::new(r, x, p.width() / unit, p.height() / unit)
}

#[test]
fn paper_packing_is_at_the_jamming_point() {
    // Directly: the packing relaxes to zero overlap as it is, but a compression of
    // 1e-4 in Φ (10× the bisection bracket) leaves overlaps that cannot relax.
    let (p, _) = paper_packing();
    let mut s = relax_from(p);
    assert_eq!(s.minimise().0, RelaxOutcome::Free);
    let phi = p.packing_fraction();
    let k = (phi / (phi + 1e-4)).sqrt();
    let (lx, ly) = (s.lx * k, s.ly * k);
    s.rescale(lx, ly);
    assert_eq!(s.minimise().0, RelaxOutcome::Jammed);
    // A loose packing at Φ = 0.75 compressed by the same amount relaxes.
    let loose = PackingSpec {
        target_fraction: 0.75,
        ..PackingSpec::default()
    }
    .generate()
    .unwrap();
    let mut s = relax_from(&loose);
    let k = (0.75f64 / (0.75 + 1e-4)).sqrt();
    let (lx, ly) = (s.lx * k, s.ly * k);
    s.rescale(lx, ly);
    assert_eq!(s.minimise().0, RelaxOutcome::Free);
}

#[test]
fn paper_packing_is_isotropic_and_disordered() {
    let (p, _) = paper_packing();
    let f = p.fabric(1e-6 * 3e-3);
    let n_contacts = p
        .contacts(1e-6 * 3e-3)
        .iter()
        .filter(|c| matches!(c.other, Other::Disc(_)))
        .count();
    let tr = f[0][0] + f[1][1];
    let dev = (0.25 * (f[0][0] - f[1][1]).powi(2) + f[0][1] * f[0][1]).sqrt();
    let (l1, l2) = (0.5 * tr + dev, 0.5 * tr - dev);
    // For N independent isotropic normals, λ1 − λ2 = |⟨e^{2iθ}⟩| is Rayleigh with
    // σ = 1/√(2N); its 99.9 % quantile is 3.7σ. With N ≈ 500 contacts that is 0.12,
    // i.e. λ2/λ1 ≥ 0.79. An aligned packing (e.g. uniaxially compressed crystal) has
    // λ2/λ1 well below.
    let sigma = 1.0 / (2.0 * n_contacts as f64).sqrt();
    assert!(l1 - l2 < 3.7 * sigma, "λ = {l1}, {l2}, N = {n_contacts}");
    // No long-range order: the global hexatic order |⟨e^{6iθ}⟩| over contact bonds
    // would be ≈ 1 for a triangular crystal; a random packing gives O(1/√N) ≈ 0.05.
    let (mut c6, mut s6) = (0.0, 0.0);
    for c in p.contacts(1e-6 * 3e-3) {
        if let Other::Disc(_) = c.other {
            let th = c.normal[1].atan2(c.normal[0]);
            c6 += (6.0 * th).cos();
            s6 += (6.0 * th).sin();
        }
    }
    let psi6 = (c6 * c6 + s6 * s6).sqrt() / n_contacts as f64;
    assert!(psi6 < 0.2, "ψ6 = {psi6}");
}

#[test]
fn same_seed_same_packing_other_seed_differs() {
    let spec = PackingSpec {
        count: 60,
        ..PackingSpec::default()
    };
    let a = spec.generate().unwrap();
    let b = spec.generate().unwrap();
    assert_eq!(a, b);
    let c = PackingSpec { seed: 2, ..spec }.generate().unwrap();
    assert_ne!(a.discs, c.discs);
}

#[test]
fn imposed_width_and_loose_target() {
    // Width imposed: exact width, jammed, still in the jamming band (smaller system,
    // more wall: allow down to 0.76).
    let spec = PackingSpec {
        count: 100,
        width: Some(0.03),
        ..PackingSpec::default()
    };
    let (p, info) = spec.generate_with_info().unwrap();
    assert!(info.jammed);
    assert_eq!(p.width(), 0.03);
    assert!((0.76..0.86).contains(&p.packing_fraction()), "{info:?}");
    assert!(p.max_overlap() <= 1e-4 * 2e-3);
    // A target below jamming is met exactly and is not jammed.
    let spec = PackingSpec {
        count: 100,
        target_fraction: 0.7,
        ..PackingSpec::default()
    };
    let (p, info) = spec.generate_with_info().unwrap();
    assert!(!info.jammed);
    assert!((p.packing_fraction() - 0.7).abs() < 1e-9);
    assert!(p.max_overlap() <= 1e-4 * 2e-3);
}

#[test]
fn monodisperse_and_single_disc() {
    let p = PackingSpec {
        count: 50,
        d_min: 3e-3,
        d_max: 3e-3,
        ..PackingSpec::default()
    }
    .generate()
    .unwrap();
    assert!(p.discs.iter().all(|d| d.radius == 1.5e-3));
    // A single disc jams when it touches all four walls: a box of side d.
    let p = PackingSpec {
        count: 1,
        ..PackingSpec::default()
    }
    .generate()
    .unwrap();
    let d = 2.0 * p.discs[0].radius;
    assert!((p.width() - d).abs() < 1e-4 * d, "{p:?}");
}

#[test]
fn ron_round_trip() {
    let p = PackingSpec {
        count: 20,
        ..PackingSpec::default()
    }
    .generate()
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("packing.ron");
    p.save_ron(&path).unwrap();
    let q = Packing::load_ron(&path).unwrap();
    assert_eq!(p, q);
    assert!(matches!(
        Packing::load_ron(dir.path().join("missing.ron")),
        Err(Error::Io { .. })
    ));
    std::fs::write(&path, "not ron").unwrap();
    assert!(matches!(Packing::load_ron(&path), Err(Error::Format(_))));
}

#[test]
fn bad_specs_are_errors() {
    let ok = PackingSpec::default();
    assert!(ok.validate().is_ok());
    let bad = [
        PackingSpec {
            d_min: 5e-3,
            ..ok.clone()
        },
        PackingSpec {
            count: 0,
            ..ok.clone()
        },
        PackingSpec {
            d_min: -1e-3,
            ..ok.clone()
        },
        PackingSpec {
            d_max: f64::NAN,
            ..ok.clone()
        },
        PackingSpec {
            target_fraction: 1.2,
            ..ok.clone()
        },
        PackingSpec {
            width: Some(5e-3),
            ..ok.clone()
        },
    ];
    for s in bad {
        let e = s.generate().unwrap_err();
        assert!(matches!(e, Error::OutOfRange { .. }), "{e}");
    }
    let too_wide = PackingSpec {
        count: 3,
        width: Some(1.0),
        ..ok.clone()
    };
    assert!(matches!(too_wide.validate(), Err(Error::Scene(_))));
}
