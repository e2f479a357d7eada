//! Jamming fraction Φ0 of the preparation against the grain friction μ
//! (`PackingSpec::prep_friction`): the paper's assembly (300 discs, 2–4 mm, square box)
//! for μ = 0, 0.1, 0.3, 0.5, 1 and seeds 1–3. Prints a Markdown table of Φ0 per seed,
//! its mean and sample standard deviation, and the preparation cost.
//!
//! `cargo run --release -p mpmcd-studies --bin prep_friction -- [count] [seeds]`

use mpmcd::generate::PackingSpec;

fn main() -> mpmcd::error::Result<()> {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let count = *args.first().unwrap_or(&300);
    let seeds = *args.get(1).unwrap_or(&3) as u64;
    let mus = [0.0, 0.1, 0.3, 0.5, 1.0];
    let head: Vec<String> = (1..=seeds).map(|s| format!("seed {s}")).collect();
    println!(
        "| μ | {} | mean | std | relaxation steps (seed 1) |",
        head.join(" | ")
    );
    println!("|---|{}---|---|---|", "---|".repeat(seeds as usize));
    for mu in mus {
        let mut phis = Vec::new();
        let mut iters = 0;
        for seed in 1..=seeds {
            let spec = PackingSpec {
                count,
                seed,
                prep_friction: mu,
                ..Default::default()
            };
            let (p, info) = spec.generate_with_info()?;
            if seed == 1 {
                iters = info.iterations;
            }
            if info.capped > 0 {
                eprintln!(
                    "μ = {mu}, seed {seed}: {} relaxations hit the cap",
                    info.capped
                );
            }
            phis.push(p.packing_fraction());
        }
        let n = phis.len() as f64;
        let mean = phis.iter().sum::<f64>() / n;
        let std = if phis.len() > 1 {
            (phis.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        let cells: Vec<String> = phis.iter().map(|p| format!("{p:.4}")).collect();
        println!(
            "| {mu} | {} | {mean:.4} | {std:.4} | {iters} |",
            cells.join(" | ")
        );
    }
    Ok(())
}
