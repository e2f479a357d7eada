//! The unit tests of the error measure and of the wave speed.

use crate::error::*;

fn grid(n: usize, lo: f64, hi: f64) -> Vec<f64> {
    (0..n)
        .map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64)
        .collect()
}

#[test]
fn relative_l2_of_known_curves() {
    // y = x² against y = x² (1 + ε): the relative L2 distance is exactly ε whatever the
    // sampling, so 1e-12 is round-off only.
    let x = grid(101, 0.0, 1.0);
    let y: Vec<f64> = x.iter().map(|t| t * t).collect();
    let y2: Vec<f64> = y.iter().map(|v| v * 1.03).collect();
    let e = relative_l2(&x, &y2, &x, &y, 400).unwrap();
    assert!((e - 0.03).abs() < 1e-12, "{e}");
    // A constant offset c on y = 1 over [0, 1] gives exactly c.
    let one = vec![1.0; 101];
    let off: Vec<f64> = one.iter().map(|v| v + 0.2).collect();
    let e = relative_l2(&x, &off, &x, &one, 400).unwrap();
    assert!((e - 0.2).abs() < 1e-12, "{e}");
}

#[test]
fn interpolation_on_different_abscissae() {
    // sin on a coarse grid against sin on a fine one over [0, π/2]: linear
    // interpolation with spacing h = π/40 errs by ½|f''|s(h − s), whose rms over a cell
    // is |f''|h²/√120; with f'' = −sin that is h²/√120 ≈ 5.6e-4 relative, below 1e-3.
    // Against cos the distance is sqrt((π/2 − 1)/(π/4)) ≈ 0.853 (∫(cos − sin)² and
    // ∫sin² by hand); uniform sampling of 1000 points errs by O(1/1000) of it.
    let xf = grid(2001, 0.0, std::f64::consts::FRAC_PI_2);
    let yf: Vec<f64> = xf.iter().map(|t| t.sin()).collect();
    let xc = grid(21, 0.0, std::f64::consts::FRAC_PI_2);
    let yc: Vec<f64> = xc.iter().map(|t| t.sin()).collect();
    let e = relative_l2(&xc, &yc, &xf, &yf, 1000).unwrap();
    assert!(e < 1e-3, "{e}");
    let ycos: Vec<f64> = xc.iter().map(|t| t.cos()).collect();
    let e = relative_l2(&xc, &ycos, &xf, &yf, 1000).unwrap();
    let exact = ((std::f64::consts::FRAC_PI_2 - 1.0) / std::f64::consts::FRAC_PI_4).sqrt();
    assert!((e - exact).abs() < 0.01, "{e} against {exact}");
}

#[test]
fn only_the_shared_range_counts() {
    // The run covers [0, 0.5] of a reference over [0, 1]; outside that range the run
    // differs wildly, inside it equals the reference: the error is round-off.
    let xr = grid(101, 0.0, 1.0);
    let yr: Vec<f64> = xr.iter().map(|t| 1.0 + t).collect();
    let x = grid(51, 0.0, 0.5);
    let y: Vec<f64> = x.iter().map(|t| 1.0 + t).collect();
    assert!(relative_l2(&x, &y, &xr, &yr, 300).unwrap() < 1e-12);
    // Disjoint ranges have no error at all.
    let x2 = grid(11, 2.0, 3.0);
    assert!(relative_l2(&x2, &y[..11], &xr, &yr, 300).is_none());
}

#[test]
fn monotone_drops_steps_back_and_non_finite() {
    let (x, y) = monotone(
        &[0.1, 0.2, 0.2, 0.15, f64::NAN, 0.3],
        &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
    );
    assert_eq!(x, vec![0.1, 0.2, 0.3]);
    assert_eq!(y, vec![1.0, 2.0, 6.0]);
}

#[test]
fn p_wave_speed_of_the_scripts_material() {
    // E(1−ν)/(ρ(1+ν)(1−2ν)) = 10e6·0.55/(1000·1.45·0.1) = 37931 m²/s² by hand.
    assert!((p_wave_speed(10e6, 0.45, 1000.0) - 37931.034f64.sqrt()).abs() < 1e-3);
}

#[test]
fn a_log_axis_spans_whole_decades_of_the_errors() {
    use crate::output::decades;
    // 1.5% and 4.8% lie in one decade: the axis is [1%, 10%], so both ends are labelled.
    let (lo, hi) = decades([0.015, 0.048, 0.0, f64::NAN].into_iter()).unwrap();
    assert!(
        (lo - 0.01).abs() < 1e-15 && (hi - 0.1).abs() < 1e-15,
        "{lo} {hi}"
    );
    // 0.05% to 2.5%: [0.01%, 10%].
    let (lo, hi) = decades([5e-4, 0.025].into_iter()).unwrap();
    assert!(
        (lo - 1e-4).abs() < 1e-18 && (hi - 0.1).abs() < 1e-15,
        "{lo} {hi}"
    );
    // Only the reference (error 0): nothing to draw.
    assert!(decades([0.0].into_iter()).is_none());
}
