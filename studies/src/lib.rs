//! What the measurement programs share: the warm-up of a scene before it is timed, the
//! lookup of one stage's time in a timed run (`Scene::timed_steps`), and the span of the
//! values a log axis shows.

use mpmcd::pipeline::Stage;
use mpmcd::Scene;

/// Steps of compression before measuring, so that the contacts carry load.
pub const WARM_UP_STEPS: usize = 20;

/// Takes the `WARM_UP_STEPS` steps of compression that precede a measurement.
pub fn warm_up(scene: &mut Scene) -> mpmcd::Result<()> {
    for _ in 0..WARM_UP_STEPS {
        scene.step()?;
    }
    Ok(())
}

/// Seconds per step of `stage` among a run's stage times (NaN if it did not run).
pub fn stage_seconds(stages: &[(Stage, f64)], stage: &Stage) -> f64 {
    stages
        .iter()
        .find(|(s0, _)| s0 == stage)
        .map(|x| x.1)
        .unwrap_or(f64::NAN)
}

/// The whole decades that hold the positive finite `vals`, so that a log axis has a
/// labelled tick at each end (at least one decade); `None` when there is none.
pub fn decades(vals: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = positive_span(vals)?;
    let (a, b) = (lo.log10().floor(), hi.log10().ceil());
    Some((10f64.powf(a), 10f64.powf(b.max(a + 1.0))))
}

/// Smallest and largest of the positive finite `vals` (what a log axis can show); `None`
/// when there is none.
pub fn positive_span(vals: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = vals
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    (hi > 0.0).then_some((lo, hi))
}
