//! The error of a run: its curve against the reference curve of its case.

/// P-wave speed of plane strain, c_p = sqrt(E(1−ν)/(ρ(1+ν)(1−2ν))) (m/s).
pub(crate) fn p_wave_speed(e: f64, nu: f64, rho: f64) -> f64 {
    (e * (1.0 - nu) / (rho * (1.0 + nu) * (1.0 - 2.0 * nu))).sqrt()
}

/// Linear interpolation of the polyline `(x, y)` (x increasing) at `t` within its range.
pub(crate) fn interp(x: &[f64], y: &[f64], t: f64) -> f64 {
    let i = x.partition_point(|&v| v < t);
    if i == 0 {
        return y[0];
    }
    if i >= x.len() {
        return y[x.len() - 1];
    }
    let (x0, x1) = (x[i - 1], x[i]);
    if x1 <= x0 {
        return y[i];
    }
    y[i - 1] + (y[i] - y[i - 1]) * (t - x0) / (x1 - x0)
}

/// Keeps the points whose abscissa strictly exceeds every earlier one, so that the curve
/// can be interpolated (a recorded Φ can step back by round-off when nothing moves).
pub(crate) fn monotone(x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (mut xo, mut yo) = (Vec::new(), Vec::new());
    for (&a, &b) in x.iter().zip(y) {
        if a.is_finite() && b.is_finite() && xo.last().is_none_or(|&l| a > l) {
            xo.push(a);
            yo.push(b);
        }
    }
    (xo, yo)
}

/// Relative L2 distance of curve `(x, y)` to the reference `(xr, yr)`:
/// sqrt(Σ (y(t) − yr(t))²) / sqrt(Σ yr(t)²) over `n` uniform abscissae t spanning the
/// range both curves cover, each curve interpolated linearly (abscissae increasing).
/// `None` when the curves share no range or the reference is zero there.
pub(crate) fn relative_l2(x: &[f64], y: &[f64], xr: &[f64], yr: &[f64], n: usize) -> Option<f64> {
    if x.len() < 2 || xr.len() < 2 || n < 2 {
        return None;
    }
    let lo = x[0].max(xr[0]);
    let hi = x[x.len() - 1].min(xr[xr.len() - 1]);
    if hi <= lo {
        return None;
    }
    let (mut num, mut den) = (0.0, 0.0);
    for k in 0..n {
        let t = lo + (hi - lo) * k as f64 / (n - 1) as f64;
        let d = interp(x, y, t) - interp(xr, yr, t);
        let r = interp(xr, yr, t);
        num += d * d;
        den += r * r;
    }
    (den > 0.0).then(|| (num / den).sqrt())
}

/// Points of the common abscissa for the error.
pub(crate) const SAMPLES: usize = 400;
