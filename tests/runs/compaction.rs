//! The compaction experiment (paper §4) on a small assembly: bad input is refused before
//! any stepping, the run reaches its target packing fraction through jamming, the stress
//! needed for a given Φ above jamming is ordered by the material's stiffness, and the
//! plastic runs leave the elastic one below the yield stress (issue 5, must-show 2).

use crate::common::mpmcd;
use std::path::Path;
use std::process::Output;

fn column(dir: &Path, name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == name).unwrap();
    lines
        .map(|l| {
            l.split(',')
                .nth(k)
                .unwrap()
                .parse::<f64>()
                .unwrap_or(f64::NAN)
        })
        .collect()
}

/// A small, coarse assembly: 30 discs, 4 cells across the mean diameter, at the explicit
/// step (the script's default 20× would leave a handful of samples per 0.01 of Φ, too
/// few for the bin means below).
fn run(out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "scripts/compaction.rhai",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "count=30",
        "--set",
        "cells=4.0",
        "--set",
        "phi_max=0.93",
        "--set",
        "dt_ratio=1",
    ];
    args.extend_from_slice(extra);
    mpmcd(&args)
}

#[test]
fn bad_input_is_refused_before_stepping() {
    let dir = tempfile::tempdir().unwrap();
    for (set, needle) in [
        (vec!["--set", "d_min=5e-3"], "d_min"),
        (vec!["--set", "phi_max=0.5"], "phi_max"),
        (vec!["--set", "material=\"rubber\""], "material"),
        (vec!["--set", "count=0"], "count"),
    ] {
        let out = dir.path().join(needle);
        let o = run(&out, &set);
        assert_eq!(o.status.code(), Some(2), "{set:?}");
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(
            e.contains(needle) && e.contains("compaction.rhai:"),
            "{set:?}: {e}"
        );
        assert!(
            !out.join("history.csv").exists(),
            "{set:?}: no step was taken"
        );
    }
}

/// Mean stress (Pa) of the samples with Φ in [lo, hi), `None` when there is none.
fn mean_in(phi: &[f64], sigma: &[f64], lo: f64, hi: f64) -> Option<f64> {
    let sel: Vec<f64> = phi
        .iter()
        .zip(sigma)
        .filter(|(p, _)| (lo..hi).contains(*p))
        .map(|(_, s)| *s)
        .collect();
    (!sel.is_empty()).then(|| sel.iter().sum::<f64>() / sel.len() as f64)
}

/// Where a plastic run leaves the elastic one (paper §4, Fig. 3: "the plastic results
/// diverge from the elastic ones for σ ≳ 0.35 MPa"). Both curves are averaged over Φ bins
/// of width 0.01 (a bin holds ~20 samples at 30 discs; single samples are too noisy at
/// 2 m/s to compare); bins where the elastic stress is below 0.01 σy are left out (there
/// the ratio is 0/0 noise). The departure is the first bin from which the ratio
/// σ_plastic/σ_elastic stays below 0.9 to the end ("for good": a ratio that dips and
/// recovers is noise, not departure); returned is the plastic run's mean stress there
/// (Pa), or `None` when the ratio never stays below 0.9.
fn departure_stress(
    elastic: &(Vec<f64>, Vec<f64>),
    plastic: &(Vec<f64>, Vec<f64>),
    yield_stress: f64,
    phi_end: f64,
) -> Option<f64> {
    let width = 0.01;
    let mut bins = Vec::new();
    let mut lo = 0.7;
    while lo + width <= phi_end + 1e-12 {
        let e = mean_in(&elastic.0, &elastic.1, lo, lo + width);
        let p = mean_in(&plastic.0, &plastic.1, lo, lo + width);
        if let (Some(e), Some(p)) = (e, p) {
            if e > 0.01 * yield_stress {
                bins.push((p / e, p));
            }
        }
        lo += width;
    }
    let last_above = bins.iter().rposition(|(r, _)| *r >= 0.9);
    let first_below = match last_above {
        Some(k) => k + 1,
        None => 0,
    };
    bins.get(first_below).map(|(_, p)| *p)
}

/// `final_packing.png` (Fig. 2): a PNG of the packing picture's size in which the
/// bodies, filled by their stress, cover a good part of the image (the square box fills
/// most of the area left of the colour bar at Φ ≈ 0.93).
fn final_packing_is_drawn(path: &Path) {
    let img = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8();
    assert_eq!(
        img.dimensions(),
        mpmcd::io::PACKING_PLOT_SIZE,
        "{}",
        path.display()
    );
    let bg = mpmcd::io::packing_plot::BACKGROUND;
    let coloured = img
        .pixels()
        .filter(|p| p.0 != [bg.0, bg.1, bg.2] && !(p.0[0] == p.0[1] && p.0[1] == p.0[2]))
        .count();
    let share = coloured as f64 / (img.width() * img.height()) as f64;
    assert!(
        share > 0.3,
        "{}: {share:.2} of the pixels coloured",
        path.display()
    );
}

#[test]
fn compaction_passes_jamming_and_orders_materials() {
    // The four materials of the paper's Figs. 3–5 as four scenes of one run, from the same
    // packing (the script generates it once).
    let dir = tempfile::tempdir().unwrap();
    let o = run(dir.path(), &["--set", "compare=true"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.path().join("phi_sigma_materials.png").exists());
    assert!(dir.path().join("plastic_fraction.png").exists());
    let names = ["elastic", "H3", "H1", "H0"];
    for name in names {
        final_packing_is_drawn(&dir.path().join(name).join("final_packing.png"));
    }
    let yield_stress = 0.4e6; // the script's default σy (Pa)
    let mut curves = Vec::new();
    for name in names {
        let out = dir.path().join(name);
        let phi = column(&out, "packing_fraction");
        let sigma = column(&out, "stress");
        assert!(*phi.last().unwrap() >= 0.93, "{name} reaches the target");
        assert!(
            phi.iter().chain(&sigma).all(|x| x.is_finite()),
            "{name}: finite history"
        );
        // Same packing: every scene starts from the same packing fraction.
        assert_eq!(
            phi[0],
            column(&dir.path().join("elastic"), "packing_fraction")[0]
        );
        // The fit report found the jamming point near the hard-disc value: 0.75–0.85
        // (the paper's Φc ≈ 0.8; a 30-disc, wall-bounded assembly jams lower than a large
        // one, the 300-disc default run detects 0.85 because of the dynamic loading).
        let fit = std::fs::read_to_string(out.join("fit.ron")).unwrap();
        let phi_c: f64 = fit
            .split("phi_c:")
            .nth(1)
            .and_then(|t| t.split(',').next())
            .and_then(|t| t.trim().parse().ok())
            .unwrap_or_else(|| panic!("{name}: no phi_c in {fit}"));
        assert!((0.75..0.85).contains(&phi_c), "{name}: Φc = {phi_c}");
        assert!(fit.contains("paper_deviation: Some"), "{name}: {fit}");
        // fit.json beside it: the same jamming point, and each fitted constant with its
        // standard error, its flags and the correlation matrix (elastic: fE, fG fitted,
        // pc, c1, c2 held; plastic: α fitted, and Eq. 11 on the plastic fraction).
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("fit.json")).unwrap())
                .unwrap_or_else(|e| panic!("{name}: fit.json: {e}"));
        let phi_c_json = json["jamming"]["phi_c"].as_f64().unwrap();
        assert!(
            (phi_c_json - phi_c).abs() <= 1e-12 * phi_c,
            "{name}: {phi_c_json}"
        );
        let (model, fitted) = if name == "elastic" {
            ("elastic", "f_e")
        } else {
            ("plastic", "alpha")
        };
        let consts = json[model]["fit"]["constants"]
            .as_array()
            .unwrap_or_else(|| panic!("{name}: no {model} fit in fit.json"));
        let c = consts.iter().find(|c| c["name"] == fitted).unwrap();
        assert_eq!(c["fixed"], false, "{name}: {c}");
        assert!(
            c["std_error"].as_f64().is_some_and(|e| e >= 0.0),
            "{name}: {c}"
        );
        assert!(c["flags"].is_array(), "{name}: {c}");
        let corr = json[model]["fit"]["correlation"].as_array().unwrap();
        assert_eq!(corr.len(), consts.len(), "{name}");
        if model == "plastic" {
            assert!(
                json["plastic_fraction"]["constants"].is_array(),
                "{name}: {json}"
            );
        }
        curves.push((phi, sigma));
    }
    // Paper Fig. 3b: the stress needed for a given Φ above jamming is ordered
    // elastic > H = 3 > H = 1 > H = 0 MPa. Checked at Φ = 0.90 and 0.92, each the mean
    // over [Φ − 0.005, Φ + 0.005) (the dynamic loading at 2 m/s makes single samples
    // noisy).
    for target in [0.90, 0.92] {
        let s: Vec<f64> = curves
            .iter()
            .map(|(p, s)| mean_in(p, s, target - 0.005, target + 0.005).unwrap())
            .collect();
        assert!(
            s[0] > s[1] && s[1] > s[2] && s[2] > s[3],
            "σ(Φ = {target}): elastic {:.3e}, H=3 {:.3e}, H=1 {:.3e}, H=0 {:.3e} Pa",
            s[0],
            s[1],
            s[2],
            s[3]
        );
    }
    // The plastic runs leave the elastic one at a stress of a few tenths of σy (paper:
    // 0.35 MPa for σy = 0.4 MPa, below σy because the particles do not all yield at
    // once). Range (0.05, 1.0) σy: above the jamming-onset noise (the stress there is a
    // few 0.01 σy), and below σy: the contact zones concentrate stress, so discs yield
    // locally while the applied (mean) stress is still below σy; a departure at or above
    // σy would mean the plasticity does not act through the contacts.
    for (k, name) in names.iter().enumerate().skip(1) {
        let d = departure_stress(&curves[0], &curves[k], yield_stress, 0.93);
        let d = d.unwrap_or_else(|| panic!("{name} never leaves the elastic curve"));
        assert!(
            (0.05 * yield_stress..1.0 * yield_stress).contains(&d),
            "{name}: departs at σ = {d:.3e} Pa"
        );
    }
}
