//! Cost of the anti-locking option: the paper's disc (ν = 0.49) squeezed to ε = 0.05
//! between two walls, with the standard and the cell-averaged (F-bar / B-bar)
//! volumetric strain, elastic and von Mises. Writes CSV to stdout: one row per run with
//! the wall time per step and the time per call of the material (residual) and
//! factorisation (assembly + Cholesky) stages, and Newton iterations per step.
//! Run: cargo run --release -p mpmcd-studies --bin volumetric_cost -- [cells across, default 24]
use mpmcd::material::{LinearElastic, Material, Volumetric, VonMises};
use mpmcd::math::Vec2;
use mpmcd::pipeline::Stage;
use mpmcd::wall::ConstantVelocity;
use mpmcd::{Scene, SolverSettings};

fn main() -> mpmcd::Result<()> {
    let cells: f64 = std::env::args()
        .nth(1)
        .map(|a| a.parse().expect("cells across: a number"))
        .unwrap_or(24.0);
    let d = 0.06;
    println!("material,volumetric,cells,points,steps,s_per_step,material_s_per_call,factorize_s_per_call,newton_per_step");
    for plastic in [false, true] {
        for vol in [Volumetric::Standard, Volumetric::FBar] {
            let el = LinearElastic::new(10e6, 0.49, 1000.0)?.with_volumetric(vol);
            let mat = if plastic {
                Material::VonMises(VonMises::new(el, 0.4e6, 1e6)?)
            } else {
                Material::LinearElastic(el)
            };
            let settings = SolverSettings {
                dt: 1e-4,
                flip: 0.0,
                ..Default::default()
            };
            let mut s = Scene::new(d / cells, settings)?;
            let m = s.add_material(mat);
            s.add_disc(Vec2::new(0.0, d / 2.0), d / 2.0, m, Vec2::zeros())?;
            s.add_wall(Vec2::new(0.0, 0.0), Vec2::new(0.0, 1.0), 0.0)?;
            let top = s.add_wall(Vec2::new(0.0, d), Vec2::new(0.0, -1.0), 0.0)?;
            s.walls[top].motion = Some(Box::new(ConstantVelocity(Vec2::new(0.0, -0.5))));
            let t0 = std::time::Instant::now();
            let mut newton = 0;
            while s.walls[top].travel < 0.05 * d {
                newton += s.step()?.newton_iterations;
            }
            let wall = t0.elapsed().as_secs_f64();
            let n = s.step_count as f64;
            let per = |st: Stage| s.counters.seconds(st) / s.counters.calls(st).max(1) as f64;
            println!(
                "{},{},{cells},{},{},{:.4e},{:.4e},{:.4e},{:.2}",
                if plastic { "von_mises" } else { "elastic" },
                match vol {
                    Volumetric::Standard => "standard",
                    Volumetric::FBar => "fbar",
                },
                s.point_count(),
                s.step_count,
                wall / n,
                per(Stage::Material),
                per(Stage::Factorize),
                newton as f64 / n
            );
        }
    }
    Ok(())
}
