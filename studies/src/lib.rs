//! What the measurement programs share: the warm-up of a scene before it is timed, the
//! lookup of one stage's time in a timed run (`Scene::timed_steps`), the span of the
//! values a log axis shows, a numeric command-line option, and the slow compaction box of
//! the contact-solver studies.

use mpmcd::compaction_box::CompactionBox;
use mpmcd::generate::{mean_diameter, PackingSpec};
use mpmcd::material::{LinearElastic, Material};
use mpmcd::pipeline::Stage;
use mpmcd::settings::SolverSettings;
use mpmcd::Scene;

/// The value of the numeric option `name` in `args` (the argument after it), or `default`;
/// panics with the option's name on a value that is not a number.
pub fn numeric_arg(args: &[String], name: &str, default: f64) -> f64 {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(|v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name}: not a number: {v}"))
        })
        .unwrap_or(default)
}

/// The compaction box of `spec`'s packing as `compaction.rhai` builds it at 12 cells
/// across the mean diameter ⟨d⟩: elastic discs (E = 10 MPa, ν = 0.45, ρ = 1000 kg/m³),
/// the top wall at `speed` (m/s) with the script's default step (0.2 cells of wall travel
/// per step, s), contacts every half cell below 1 m/s, and Coulomb friction `friction`
/// (-) between the grains and on the walls. `settings` gives the other solver settings;
/// its dt is replaced.
pub fn slow_compaction(
    spec: &PackingSpec,
    speed: f64,
    friction: f64,
    settings: SolverSettings,
) -> mpmcd::Result<Scene> {
    let packing = spec.generate()?;
    let cells = 12.0;
    let cell = mean_diameter(spec.d_min, spec.d_max) / cells;
    let material = Material::LinearElastic(LinearElastic::new(10e6, 0.45, 1000.0)?);
    let mut settings = SolverSettings {
        dt: 0.2 * cell / speed,
        ..settings
    };
    if speed < 1.0 {
        settings.contact.body_marker_spacing = 2;
    }
    let mut scene = CompactionBox::new(
        &packing, spec.d_min, spec.d_max, cells, material, settings, speed,
    )?
    .scene;
    scene.friction = friction;
    for w in scene.walls.iter_mut() {
        w.friction = friction;
    }
    Ok(scene)
}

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
