//! The cases of the study: script, material, resolutions and time steps.

/// Material of all cases (the scripts' defaults, passed explicitly so that the explicit
/// limit computed here is the one of the run): E (Pa), ν (-), ρ (kg/m³).
pub(crate) const E: f64 = 10.0e6;
pub(crate) const NU: f64 = 0.45;
pub(crate) const RHO: f64 = 1000.0;
/// Disc diameter of single_disc.rhai (m).
const DISC_D: f64 = 0.06;
/// Mean diameter of compaction.rhai's 2–4 mm d⁻² law (m).
fn compaction_d_mean() -> f64 {
    mpmcd::generate::mean_diameter(2e-3, 4e-3)
}

/// A case: a script, what it is run with, and the curve its error is measured on.
pub(crate) struct Case {
    pub(crate) name: &'static str,
    pub(crate) script: &'static str,
    /// Diameter that `cells` divides (m).
    pub(crate) diameter: f64,
    pub(crate) sets: Vec<(&'static str, String)>,
    /// The script's `cells` parameter is an integer (typed like its default).
    pub(crate) integer_cells: bool,
    /// History columns: abscissa, ordinate.
    pub(crate) x: &'static str,
    pub(crate) y: &'static str,
    pub(crate) cells: Vec<f64>,
    pub(crate) ratios: Vec<f64>,
    /// A finer resolution run at the smallest ratio only, as the reference (when it is
    /// within `--max-cells`); else the finest of `cells` is.
    pub(crate) reference_cells: Option<f64>,
}

/// `--set` pairs of a case.
type Sets = Vec<(&'static str, String)>;

/// A case of the single disc (`scripts/single_disc.rhai`); curve σyy(ε).
fn disc(name: &'static str, sets: Sets, cells: Vec<f64>, ratios: Vec<f64>) -> Case {
    Case {
        name,
        script: "scripts/single_disc.rhai",
        diameter: DISC_D,
        sets,
        integer_cells: true,
        x: "strain_yy",
        y: "stress_yy",
        cells,
        ratios,
        reference_cells: None,
    }
}

/// A 30-disc compaction (`scripts/compaction.rhai`) named `name`; curve σ(Φ).
fn compaction(
    name: &'static str,
    sets: Sets,
    cells: Vec<f64>,
    ratios: Vec<f64>,
    reference: Option<f64>,
) -> Case {
    Case {
        name,
        script: "scripts/compaction.rhai",
        diameter: compaction_d_mean(),
        sets,
        integer_cells: false,
        x: "packing_fraction",
        y: "stress",
        cells,
        ratios,
        reference_cells: reference,
    }
}

/// The `--set` pairs of the elastic disc, the plastic disc and the compaction.
fn case_sets() -> (Sets, Sets, Sets) {
    let material = vec![
        ("E", format!("{E:e}")),
        ("nu", format!("{NU:?}")),
        ("rho", format!("{RHO:?}")),
        // No VTK snapshots mid-run: they are output, not part of what is measured.
        ("vtk_every", "10.0".to_string()),
    ];
    let plastic: Sets = material
        .iter()
        .cloned()
        .chain([("yield_stress", "4e5".into()), ("H", "1e6".into())])
        .collect();
    let comp_sets: Sets = material
        .iter()
        .cloned()
        .chain([("count", "30".into()), ("vtk_every", "10.0".into())])
        .collect();
    (material, plastic, comp_sets)
}

/// Wall speed of the slow cases (m/s).
const SLOW_SPEED: f64 = 0.02;

/// `sets` under the slow wall; `strain_max` > 0 also ends the run at that strain (the
/// disc; the compaction ends at its Φ).
fn slow(sets: &Sets, strain_max: f64) -> Sets {
    let mut s = sets.clone();
    s.push(("speed", format!("{SLOW_SPEED:?}")));
    if strain_max > 0.0 {
        s.push(("strain_max", format!("{strain_max:?}")));
    }
    s
}

/// The cases of the study (`quick`: a small grid), those named in `only` if any.
pub(crate) fn cases(quick: bool, only: &[String]) -> Vec<Case> {
    let (material, plastic, comp_sets) = case_sets();
    let all = if quick {
        vec![
            disc(
                "disc_elastic",
                material,
                vec![8.0, 12.0, 16.0],
                vec![2.0, 10.0, 50.0],
            ),
            disc("disc_plastic", plastic, vec![8.0, 12.0], vec![2.0, 10.0]),
            compaction(
                "compaction30",
                comp_sets,
                vec![3.0, 4.0],
                vec![2.0, 10.0],
                None,
            ),
        ]
    } else {
        vec![
            disc(
                "disc_elastic",
                material.clone(),
                vec![8.0, 12.0, 16.0, 24.0, 32.0],
                vec![1.0, 3.0, 10.0, 30.0, 100.0],
            ),
            disc(
                "disc_plastic",
                plastic,
                vec![8.0, 12.0, 16.0, 24.0],
                vec![1.0, 3.0, 10.0, 30.0, 100.0],
            ),
            compaction(
                "compaction30",
                comp_sets.clone(),
                vec![4.0, 6.0, 8.0, 12.0],
                vec![1.0, 3.0, 10.0, 20.0, 30.0, 100.0],
                // 12 cells is the shipped default; its own error needs a finer reference.
                Some(16.0),
            ),
            // A slow wall, where an implicit step must pay: the disc from 1× to 1000× the
            // explicit limit (1000×: 25 steps to ε = 0.10), the compaction at 200× and
            // 2000× (the script's default step at 0.02 m/s is 1950×).
            disc(
                "disc_slow",
                slow(&material, 0.10),
                vec![12.0, 24.0],
                vec![1.0, 10.0, 100.0, 1000.0],
            ),
            compaction(
                "compaction30_slow",
                slow(&comp_sets, 0.0),
                vec![8.0, 12.0],
                vec![200.0, 2000.0],
                Some(16.0),
            ),
        ]
    };
    all.into_iter()
        .filter(|c| only.is_empty() || only.iter().any(|o| o == c.name))
        .collect()
}
