//! Size and time of a checkpoint of a 300-disc scene (the size of scripts/compaction.rhai:
//! discs of 2–4 mm, 6 cells across the mean diameter, 2×2 points per cell), in the
//! checkpoint format (postcard) and, for comparison, as RON text of the same bodies,
//! walls and contacts. Prints CSV: format,bytes,encode_s,decode_s.
//! Run: cargo run --release -p mpmcd-studies --bin checkpoint_format
use std::path::Path;
use std::time::Instant;

use mpmcd::checkpoint::{decode, encode, RunState};
use mpmcd::material::{LinearElastic, Material};
use mpmcd::math::Vec2;
use mpmcd::{Scene, SolverSettings};

fn main() -> mpmcd::Result<()> {
    let d_mean = 3.0e-3;
    let settings = SolverSettings {
        dt: 5e-6,
        ..Default::default()
    };
    let mut s = Scene::new(d_mean / 6.0, settings)?;
    let m = s.add_material(Material::LinearElastic(LinearElastic::new(
        10e6, 0.45, 1000.0,
    )?));
    // 20 × 15 discs, diameters 2–4 mm, touching-distance lattice, moving at random-ish
    // velocities so that every stored number has full precision after a few steps.
    for k in 0..300 {
        let (i, j) = (k % 20, k / 20);
        let r = 1.0e-3 + 1.0e-3 * ((k * 37 % 100) as f64 / 100.0);
        let c = Vec2::new(i as f64 * 4.2e-3, j as f64 * 4.2e-3);
        let v = Vec2::new(((k * 13 % 7) as f64 - 3.0) * 0.01, -0.05);
        s.add_disc(c, r, m, v)?;
    }
    s.add_wall(Vec2::new(0.0, -2.1e-3), Vec2::new(0.0, 1.0), 0.0)?;
    for _ in 0..3 {
        s.step()?;
    }
    let run = RunState {
        script: "compaction.rhai".into(),
        script_abs: "/compaction.rhai".into(),
        script_hash: "0".into(),
        parameters: Vec::new(),
        threads: 1,
        run_until_index: 0,
        scene: 0,
        stage_end: false,
        every: vec![(5e-6, 2e-5)],
        checkpoint_every: None,
        history_rows: 4,
        wall_s: 1.0,
        write_contacts: false,
    };
    println!("# {} points", s.point_count());
    println!("format,bytes,encode_s,decode_s");
    let t0 = Instant::now();
    let bytes = encode(&run, &s)?;
    let te = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    let back = decode(&bytes, Path::new("x"))?;
    let td = t0.elapsed().as_secs_f64();
    assert_eq!(back.scene.bodies.len(), 300);
    println!("postcard,{},{te:.4},{td:.4}", bytes.len());
    let t0 = Instant::now();
    let text = ron::to_string(&(&s.bodies, &s.walls, &s.contacts))
        .map_err(|e| mpmcd::Error::Format(e.to_string()))?;
    let te = t0.elapsed().as_secs_f64();
    let t0 = Instant::now();
    type Parts = (
        Vec<mpmcd::body::Body>,
        Vec<mpmcd::wall::Wall>,
        Vec<mpmcd::contact::Contact>,
    );
    let parts: Parts = ron::from_str(&text).map_err(|e| mpmcd::Error::Format(e.to_string()))?;
    let td = t0.elapsed().as_secs_f64();
    assert_eq!(parts.0.len(), 300);
    println!("ron,{},{te:.4},{td:.4}", text.len());
    Ok(())
}
