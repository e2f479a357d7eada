//! The uniaxial compaction box of the paper's §4 built from a generated packing: every disc
//! a body of one material, four frictionless walls on the packing's box, and the top wall
//! (the punch) moving down at a given speed. `scripts/compaction.rhai` builds the same
//! scene through the script API; the benches and the studies (`studies/`) that time the
//! default compaction build it here, so they all measure one scene.

use crate::generate::{mean_diameter, Packing};
use crate::material::Material;
use crate::math::Vec2;
use crate::{Result, Scene, SolverSettings};

/// Cells across the number-mean diameter in the default compaction (as
/// `scripts/compaction.rhai`; docs/accuracy.md, "Recommended defaults").
pub const DEFAULT_CELLS: f64 = 12.0;
/// Time step of the default compaction over the explicit limit cell/c_p (-).
pub const DEFAULT_DT_RATIO: f64 = 20.0;

/// A compaction scene and the indices of its walls in `scene.walls`.
pub struct CompactionBox {
    pub scene: Scene,
    pub bottom: usize,
    pub top: usize,
    pub left: usize,
    pub right: usize,
}

impl CompactionBox {
    /// `cells` grid cells across the number-mean diameter of the packing's size law
    /// (-, > 0), the top wall moving down at `punch_speed` (m/s).
    pub fn new(
        packing: &Packing,
        d_min: f64,
        d_max: f64,
        cells: f64,
        material: Material,
        settings: SolverSettings,
        punch_speed: f64,
    ) -> Result<CompactionBox> {
        crate::error::check_range("cells", cells, Some((0.0, false)), None, "")?;
        let mut scene = Scene::new(mean_diameter(d_min, d_max) / cells, settings)?;
        let m = scene.add_material(material);
        for d in &packing.discs {
            scene.add_disc(
                Vec2::new(d.center[0], d.center[1]),
                d.radius,
                m,
                Vec2::zeros(),
            )?;
        }
        let (lo, hi) = (packing.box_min, packing.box_max);
        let bottom = scene.add_wall(Vec2::new(0.0, lo[1]), Vec2::new(0.0, 1.0), 0.0)?;
        let top = scene.add_wall(Vec2::new(0.0, hi[1]), Vec2::new(0.0, -1.0), 0.0)?;
        let left = scene.add_wall(Vec2::new(lo[0], 0.0), Vec2::new(1.0, 0.0), 0.0)?;
        let right = scene.add_wall(Vec2::new(hi[0], 0.0), Vec2::new(-1.0, 0.0), 0.0)?;
        scene.walls[top].velocity = Vec2::new(0.0, -punch_speed);
        Ok(CompactionBox {
            scene,
            bottom,
            top,
            left,
            right,
        })
    }

    /// The README's default compaction (`scripts/compaction.rhai` with its defaults, but
    /// `count` discs): 2–4 mm, seed 1, E = 10 MPa, ν = 0.45, ρ = 1000 kg/m³,
    /// [`DEFAULT_CELLS`] across ⟨d⟩, dt = [`DEFAULT_DT_RATIO`] × the explicit limit cell/c_p
    /// (23.7 µs; the script's own default, 0.2 cells of wall travel per step, is 19.5×),
    /// punch at 2 m/s, FLIP transfers.
    pub fn default_elastic(count: usize) -> Result<CompactionBox> {
        let material =
            Material::LinearElastic(crate::material::LinearElastic::new(10e6, 0.45, 1000.0)?);
        CompactionBox::default_with(count, material)
    }

    /// [`default_elastic`](Self::default_elastic) with another material; the step is the
    /// same multiple of that material's explicit limit.
    pub fn default_with(count: usize, material: Material) -> Result<CompactionBox> {
        let spec = crate::generate::PackingSpec {
            count,
            ..Default::default()
        };
        let packing = spec.generate()?;
        let cell = mean_diameter(spec.d_min, spec.d_max) / DEFAULT_CELLS;
        let settings = SolverSettings {
            dt: DEFAULT_DT_RATIO * cell / material.elastic().p_wave_speed(),
            flip: 1.0,
            ..Default::default()
        };
        CompactionBox::new(
            &packing,
            spec.d_min,
            spec.d_max,
            DEFAULT_CELLS,
            material,
            settings,
            2.0,
        )
    }
}
