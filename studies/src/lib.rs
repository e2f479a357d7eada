//! What the measurement programs share: the warm-up of a scene before it is timed, and the
//! lookup of one stage's time in a timed run (`Scene::timed_steps`).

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
