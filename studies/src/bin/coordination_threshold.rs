//! How the coordination law Z − Zc = A (Φ − Φc)^b depends on the contact-force threshold
//! of the Z count (docs/accuracy.md, "Coordination: force threshold").
//!
//! Runs the shipped default compaction (`scripts/compaction.rhai`, 300 elastic discs,
//! 12 cells across the mean diameter) with extra history columns: Z counted with force
//! thresholds 0, 1e-4, 1e-3 (the default), 1e-2, 3e-2 and 1e-1 of the mean contact force
//! (rattler minimum 3), and at 1e-3 with the former rattler minimum of 2. Then it detects
//! the jamming point on the recorded (Φ, σ) curve and fits Zc, A and b per column
//! (`fit_coordination_law`), and prints one table row per column.
//!
//!   cargo run --release -p mpmcd-studies --bin coordination_threshold -- [OUT_DIR] [--analyse-only] [--set NAME=VALUE …]
//!
//! OUT_DIR defaults to `out/coordination_threshold`; `--analyse-only` re-reads its
//! `history.csv` without running; `--set` passes parameters to the script (e.g.
//! `--set cells=6`, `--set seed=2`).

use mpmcd::analysis::{detect_jamming, fit_coordination_law};
use mpmcd::io::history::History;
use mpmcd::script::{self, Limits, RunOptions};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// (history column, threshold relative to the mean contact force, rattler minimum).
const COLUMNS: [(&str, f64, i64); 7] = [
    ("z_t0", 0.0, 3),
    ("z_t1em4", 1e-4, 3),
    ("z_t1em3", 1e-3, 3),
    ("z_t1em2", 1e-2, 3),
    ("z_t3em2", 3e-2, 3),
    ("z_t1em1", 1e-1, 3),
    ("z_t1em3_min2", 1e-3, 2),
];

/// The line of the shipped script that records Z; the extra columns go beside it.
const MARKER: &str = "coordination: st.coordination,";

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let (mut out, mut analyse_only, mut sets) = (None, false, Vec::new());
    while let Some(a) = args.next() {
        match a.as_str() {
            "--analyse-only" => analyse_only = true,
            "--set" => {
                let kv = args.next().ok_or("--set needs NAME=VALUE")?;
                let (k, v) = kv.split_once('=').ok_or("--set needs NAME=VALUE")?;
                sets.push((k.to_string(), v.to_string()));
            }
            _ => out = Some(PathBuf::from(a)),
        }
    }
    let out = out.unwrap_or_else(|| PathBuf::from("out/coordination_threshold"));
    if !analyse_only {
        run(&out, sets)?;
    }
    analyse(&out)
}

/// Writes the study script (the shipped one with the extra columns) and runs it into `out`.
fn run(
    out: &std::path::Path,
    sets: Vec<(String, String)>,
) -> Result<(), Box<dyn std::error::Error>> {
    let text = std::fs::read_to_string("scripts/compaction.rhai")?;
    if !text.contains(MARKER) {
        return Err(format!("scripts/compaction.rhai no longer has `{MARKER}`").into());
    }
    let extra: String = COLUMNS
        .iter()
        .map(|(name, t, k)| {
            format!(" {name}: st.coordination_with(#{{ threshold: {t:e}, min_contacts: {k} }}).z,")
        })
        .collect();
    std::fs::create_dir_all(out)?;
    let script_path = out.join("study.rhai");
    std::fs::write(
        &script_path,
        text.replace(MARKER, &format!("{MARKER}{extra}")),
    )?;
    let opts = RunOptions {
        script: script_path,
        sets,
        out: Some(out.join("run")),
        force: true,
        plan_only: false,
        limits: Limits::default(),
        threads: rayon::current_num_threads(),
    };
    script::run(opts, Box::new(|_| {}), Arc::new(AtomicBool::new(false)))
        .map_err(|e| e.message().to_string())?;
    Ok(())
}

/// Fits the coordination law per threshold column of `out/run/history.csv`.
fn analyse(out: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let h = History::load(out.join("run").join("history.csv"))?;
    let col = |name: &str| -> Result<Vec<f64>, String> {
        h.column(name)
            .map(|c| c.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect())
            .ok_or_else(|| format!("history.csv has no column `{name}`"))
    };
    let (phi, sigma) = (col("packing_fraction")?, col("stress")?);
    let j = detect_jamming(&phi, &sigma).ok_or("no jamming point on the (Φ, σ) curve")?;
    println!("jamming: Φc = {:.4} (sample {})", j.phi_c, j.index);
    println!("| threshold | rattler min | Z at Φ=0.90 | Zc | b | ± | samples |");
    println!("|---|---|---|---|---|---|---|");
    for (name, t, k) in COLUMNS {
        let z = col(name)?;
        let z90 = phi
            .iter()
            .zip(&z)
            .filter(|(p, _)| (**p - 0.90).abs() <= 0.005)
            .map(|(_, z)| *z)
            .collect::<Vec<_>>();
        let z90 = z90.iter().sum::<f64>() / z90.len().max(1) as f64;
        match fit_coordination_law(&phi, &z, j.phi_c) {
            Some(f) => println!(
                "| {t:e} | {k} | {z90:.3} | {:.3} | {:.3} | {:.3} | {} |",
                f.z_c, f.exponent, f.exponent_std_error, f.samples
            ),
            None => println!("| {t:e} | {k} | {z90:.3} | – | – | – | – |"),
        }
    }
    Ok(())
}
