//! `--memory N`: the resident set stage by stage and the heap by part.

use std::path::Path;

use mpmcd::compaction_box::{CompactionBox, DEFAULT_CELLS};
use mpmcd::material::{LinearElastic, Material};
use mpmcd::memory::MemoryReport;

use crate::runs::{reset_peak, spec, status_bytes};

pub(crate) fn rss() -> f64 {
    status_bytes("VmRSS:").map_or(f64::NAN, |b| b as f64)
}

pub(crate) fn hwm() -> f64 {
    status_bytes("VmHWM:").map_or(f64::NAN, |b| b as f64)
}

/// A stage of the memory study: name, resident set after it, its own peak (B).
pub(crate) type Stage = (String, f64, f64);

/// Runs `f` as a stage: the peak is reset before it, read after it.
pub(crate) fn stage<T>(
    stages: &mut Vec<Stage>,
    name: &str,
    f: impl FnOnce() -> mpmcd::Result<T>,
) -> mpmcd::Result<T> {
    let resettable = reset_peak();
    let out = f()?;
    let peak = if resettable { hwm() } else { f64::NAN };
    stages.push((name.to_string(), rss(), peak));
    Ok(out)
}

/// Generates the packing of `count` discs and builds its compaction scene at the script's
/// defaults, each as a stage.
fn built_scene(stages: &mut Vec<Stage>, count: usize) -> mpmcd::Result<CompactionBox> {
    let packing = stage(stages, "packing generated", || spec(count, 1).generate())?;
    // The script's defaults: 12 cells across ⟨d⟩, dt = 0.2 cells of wall travel at 2 m/s.
    let (d_min, d_max, speed) = (2e-3, 4e-3, 2.0);
    let cell = mpmcd::generate::mean_diameter(d_min, d_max) / DEFAULT_CELLS;
    let settings = mpmcd::SolverSettings {
        dt: 0.2 * cell / speed,
        ..Default::default()
    };
    let material = Material::LinearElastic(LinearElastic::new(10e6, 0.45, 1000.0)?);
    stage(stages, "scene built", || {
        CompactionBox::new(
            &packing,
            d_min,
            d_max,
            DEFAULT_CELLS,
            material,
            settings,
            speed,
        )
    })
}

/// Takes the first step and then the rest of the `steps`, as two stages.
fn stepped(stages: &mut Vec<Stage>, scene: &mut mpmcd::Scene, steps: usize) -> mpmcd::Result<()> {
    stage(stages, "first step", || scene.step())?;
    stage(stages, &format!("steps 2 to {steps}"), || {
        for _ in 1..steps {
            scene.step()?;
        }
        Ok(())
    })
}

/// A run state for the checkpoint's encoding (no script, parameters or schedule).
fn run_state() -> mpmcd::checkpoint::RunState {
    mpmcd::checkpoint::RunState {
        script: "scaling".into(),
        script_abs: "scaling".into(),
        script_hash: String::new(),
        parameters: Vec::new(),
        threads: rayon::current_num_threads(),
        run_until_index: 0,
        scene: 0,
        stage_end: false,
        every: Vec::new(),
        checkpoint_every: None,
        history_rows: 0,
        wall_s: 0.0,
        write_contacts: false,
    }
}

/// Prints the resident set by stage as a Markdown table and adds its rows (B, B per
/// point) to `csv`.
fn stage_table(stages: &[Stage], points: usize, csv: &mut String) {
    println!("\nresident set by stage (peak: the stage's own high-water mark)\n");
    println!(
        "| stage | resident after (MB) | peak during (MB) | peak B/point |\n|---|---|---|---|"
    );
    for (name, r, p) in stages {
        println!(
            "| {name} | {:.1} | {:.1} | {:.0} |",
            r / 1e6,
            p / 1e6,
            p / points as f64
        );
        *csv += &format!("stage_rss,{name},{r:.0},{:.1},\n", r / points as f64);
        *csv += &format!("stage_peak,{name},{p:.0},{:.1},\n", p / points as f64);
    }
}

/// Prints the heap by part and adds its rows (B, B per point, whether held during a step)
/// to `csv`.
fn part_table(report: &MemoryReport, csv: &mut String) {
    println!(
        "\nheap by part (Scene::memory_report)\n\n{}",
        report.table()
    );
    for p in &report.parts {
        *csv += &format!(
            "part,{},{},{:.1},{}\n",
            p.name,
            p.bytes,
            report.per_point(p.bytes),
            p.during_step
        );
    }
}

/// `--memory N`: the resident set after each stage of a run of `count` discs and `steps`
/// steps (with a checkpoint and a VTK frame into `runs`), and the heap by part; prints
/// both and writes `scaling_memory.csv` into `figures`.
pub(crate) fn memory_study(
    count: usize,
    steps: usize,
    figures: &Path,
    runs: &Path,
) -> mpmcd::Result<()> {
    let mut stages: Vec<Stage> = vec![("start".into(), rss(), hwm())];
    let mut b = built_scene(&mut stages, count)?;
    let points: usize = b.scene.bodies.iter().map(|x| x.points.len()).sum();
    stepped(&mut stages, &mut b.scene, steps)?;
    let report = b.scene.memory_report();
    let run = run_state();
    let ckpt = stage(&mut stages, "checkpoint encoded", || {
        Ok(mpmcd::checkpoint::encode(&run, &b.scene)?.len())
    })?;
    let vtk_dir = runs.join(format!("memory_n{count}"));
    stage(&mut stages, "VTK frame written", || {
        let mut o = mpmcd::output::Output::create(&vtk_dir, true)?;
        o.write_vtk(&b.scene)
    })?;
    let mut csv = String::from("kind,name,bytes,bytes_per_point,during_step\n");
    println!(
        "{count} discs, {points} material points, {} active nodes, {} contacts, {} sparse \
         bodies, after {steps} steps; checkpoint {:.1} MB",
        report.nodes,
        report.contacts,
        report.sparse_bodies,
        ckpt as f64 / 1e6
    );
    stage_table(&stages, points, &mut csv);
    part_table(&report, &mut csv);
    let path = figures.join("scaling_memory.csv");
    mpmcd::io::write_atomic(&path, csv.as_bytes())?;
    println!("wrote {}", path.display());
    Ok(())
}
