//! One elastic disc squeezed between two rigid walls (the paper's §3) through the Rust
//! API, printing σyy against εyy, the wall time and the stage times.
//! Run: cargo run --release -p mpmcd-studies --bin squeeze_disc -- [CELLS DT FLIP]
//! (cells across the diameter, time step (s), FLIP fraction; default 30 1e-5 1).
use mpmcd::material::{LinearElastic, Material};
use mpmcd::math::Vec2;
use mpmcd::wall::ConstantVelocity;
use mpmcd::{Scene, SolverSettings};

fn main() -> mpmcd::Result<()> {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let cells = *args.first().unwrap_or(&30.0);
    let dt = *args.get(1).unwrap_or(&1e-5);
    let flip = *args.get(2).unwrap_or(&1.0);
    let d = 0.06;
    let speed = 0.5;
    let settings = SolverSettings {
        dt,
        flip,
        ..Default::default()
    };
    let mut s = Scene::new(d / cells, settings)?;
    let m = s.add_material(Material::LinearElastic(LinearElastic::new(
        10e6, 0.45, 1000.0,
    )?));
    s.add_disc(Vec2::new(0.0, d / 2.0), d / 2.0, m, Vec2::zeros())?;
    s.add_wall(Vec2::new(0.0, 0.0), Vec2::new(0.0, 1.0), 0.0)?;
    let top = s.add_wall(Vec2::new(0.0, d), Vec2::new(0.0, -1.0), 0.0)?;
    s.walls[top].motion = Some(Box::new(ConstantVelocity(Vec2::new(0.0, -speed))));
    println!(
        "points {} dt/explicit {:.2}",
        s.point_count(),
        dt / s.explicit_limit()
    );
    let t0 = std::time::Instant::now();
    let mut next = 0.0;
    while -s.walls[top].travel.min(0.0) / d < 0.17 && s.walls[top].travel / d < 0.17 {
        let r = s.step()?;
        let eps = s.walls[top].travel / d;
        if eps >= next {
            let b = &s.bodies[0];
            let syy = -b.mean_stress()[(1, 1)];
            println!(
                "eps {:.4} syy {:.4e} top {:.4e} bot {:.4e} contacts {} it {} res {:.1e} ke {:.3e}",
                eps,
                syy,
                s.walls[top].normal_force(),
                s.walls[0].normal_force(),
                r.contact.contacts,
                r.contact.iterations,
                r.contact.residual,
                s.kinetic_energy()
            );
            next += 0.01;
        }
    }
    println!(
        "wall time {:.2} s, steps {}",
        t0.elapsed().as_secs_f64(),
        s.step_count
    );
    for st in mpmcd::pipeline::Stage::ALL {
        println!("  {:20} {:8.3} s", st.name(), s.counters.seconds(st));
    }
    Ok(())
}
