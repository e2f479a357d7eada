//! The answer does not depend on the time step: the shipped scripts, run as a user runs
//! them, give the same curves over decades of dt, a slow wall at a long step gives the
//! curve of a short one, and a resting column comes to rest.

use std::path::Path;
use std::process::Command;

/// Runs `mpmcd SCRIPT --quiet --force --out OUT --set …` and returns the history's
/// columns by name.
fn run(script: &str, out: &Path, sets: &[String]) -> Vec<(String, Vec<f64>)> {
    let root = env!("CARGO_MANIFEST_DIR");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_mpmcd"));
    cmd.arg(format!("{root}/scripts/{script}"))
        .args(["--quiet", "--force", "--threads", "1", "--out"])
        .arg(out);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let o = cmd.output().expect("mpmcd runs");
    assert!(
        o.status.success(),
        "{script} {sets:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let mut lines = text.lines();
    let names: Vec<String> = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let mut cols: Vec<(String, Vec<f64>)> = names.into_iter().map(|n| (n, vec![])).collect();
    for l in lines {
        for (c, v) in cols.iter_mut().zip(l.split(',')) {
            c.1.push(v.parse().unwrap_or(f64::NAN));
        }
    }
    cols
}

fn col<'a>(h: &'a [(String, Vec<f64>)], name: &str) -> &'a [f64] {
    &h.iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("column {name}"))
        .1
}

/// y at x = `at` by linear interpolation of the increasing samples `x`.
fn at(x: &[f64], y: &[f64], at: f64) -> f64 {
    let i = x
        .windows(2)
        .position(|w| w[1] >= at)
        .unwrap_or_else(|| panic!("{at} beyond the run ({:?})", x.last()));
    let t = if x[i + 1] > x[i] {
        (at - x[i]) / (x[i + 1] - x[i])
    } else {
        1.0
    };
    y[i] * (1.0 - t) + y[i + 1] * t
}

/// The elastic single disc (24 cells across, the shipped 0.5 m/s with its ramp) from 30×
/// the explicit limit t_e = cell/c_p = 12.8 µs down to 0.03 t_e (3.8e-4 to 3.8e-7 s,
/// three decades of dt): σyy at ε = 0.01, 0.02 and 0.05 must agree within 1% between
/// neighbouring steps (the shortest step, the dearest run, is taken to ε = 0.021 and
/// compared at 0.01 and 0.02 only).
/// Why 1%: the bound for runs within a factor 10 of each other; measured 0.85%
/// at most (ε = 0.02, 1e-4 against 1e-5 s). At 12 cells the disc rings after the
/// contacts close (a physical transient of the 0.5 m/s loading, ±3% of σyy, which short
/// steps follow and long ones damp), so the coarse disc is no test of the step. PIC
/// transfer (`flip` = 0) damps by a fraction of the velocity each step: +16% at 1e-6 s.
#[test]
fn single_disc_converges_as_dt_goes_to_zero() {
    let dir = tempfile::tempdir().unwrap();
    let dts = [3.8e-4, 1e-4, 1e-5, 1e-6, 3.8e-7];
    let strains = [0.01, 0.02, 0.05];
    let mut curves = Vec::new();
    for (k, dt) in dts.iter().enumerate() {
        let last = k + 1 == dts.len();
        let h = run(
            "single_disc.rhai",
            &dir.path().join(format!("dt{k}")),
            &[
                "cells=24".into(),
                if last {
                    "strain_max=0.021"
                } else {
                    "strain_max=0.051"
                }
                .into(),
                format!("dt={dt}"),
                "vtk_every=1.0".into(),
            ],
        );
        let (e, s) = (col(&h, "strain_yy"), col(&h, "stress_yy"));
        let reached = *e.last().unwrap();
        curves.push(strains.map(|x| {
            if x <= reached {
                Some(at(e, s, x))
            } else {
                None
            }
        }));
    }
    for (k, c) in curves.iter().enumerate() {
        eprintln!("dt = {:e} s: σyy at ε = {strains:?}: {c:?} Pa", dts[k]);
    }
    for k in 1..curves.len() {
        for j in 0..strains.len() {
            let (Some(a), Some(b)) = (curves[k - 1][j], curves[k][j]) else {
                assert!(
                    j == 2 && k + 1 == curves.len(),
                    "run {k} missed ε = {}",
                    strains[j]
                );
                continue;
            };
            let rel = (a - b).abs() / b.abs();
            assert!(
                rel <= 0.01,
                "σyy at ε = {}: {a:.1} Pa at dt = {:e} against {b:.1} Pa at dt = {:e} ({:.2}%)",
                strains[j],
                dts[k - 1],
                dts[k],
                100.0 * rel
            );
        }
    }
}

/// `disc_stack.rhai` as shipped: five discs under gravity come to rest, and the bottom
/// wall carries their weight within 0.5% at every recorded step of the last tenth of the
/// run. Why 0.5%: the bound; at rest the force must equal the weight (statics),
/// and the residual ringing measured here is 0.2%. With θ = ½ the force swung by ±30%.
#[test]
fn disc_stack_comes_to_rest() {
    let dir = tempfile::tempdir().unwrap();
    let h = run(
        "disc_stack.rhai",
        &dir.path().join("stack"),
        &["vtk_every=1.0".into()],
    );
    let (t, f, w) = (
        col(&h, "time"),
        col(&h, "wall_bottom_fy"),
        col(&h, "weight"),
    );
    let t_end = *t.last().unwrap();
    let worst = t
        .iter()
        .zip(f.iter().zip(w))
        .filter(|(ti, _)| **ti >= 0.9 * t_end)
        .map(|(_, (fi, wi))| (fi / wi - 1.0).abs())
        .fold(0.0, f64::max);
    eprintln!("disc stack: largest |F/W − 1| over the last 10% = {worst:.5}");
    assert!(worst <= 0.005, "bottom force off the weight by {worst:.4}");
}

/// The compaction script run with `base` at the default step (`wall_step` 0.2 cells) and
/// at a 10× smaller one (0.02), in `dir`: for each, σ (Pa) at `fractions` of Φ, the steps
/// taken and the steps the full dt implies.
fn long_and_short_step(
    dir: &std::path::Path,
    base: &[String],
    fractions: &[f64],
) -> Vec<(Vec<f64>, f64, f64)> {
    [0.2, 0.02]
        .iter()
        .enumerate()
        .map(|(k, ws)| {
            let mut sets = base.to_vec();
            sets.push(format!("wall_step={ws}"));
            let h = run("compaction.rhai", &dir.join(format!("c{k}")), &sets);
            let (phi, sig, dt) = (
                col(&h, "packing_fraction"),
                col(&h, "stress"),
                col(&h, "dt"),
            );
            let steps = *col(&h, "step").last().unwrap();
            let ideal = *col(&h, "time").last().unwrap() / dt[0];
            let s: Vec<f64> = fractions.iter().map(|&f| at(phi, sig, f)).collect();
            eprintln!("wall_step {ws}: {steps} steps ({ideal:.0} at the full step), σ at Φ = {fractions:?}: {s:?} Pa");
            (s, steps, ideal)
        })
        .collect()
}

/// σ of the long and the short step within 5% of each other at every fraction.
fn assert_within_5_percent(fractions: &[f64], long: &[f64], short: &[f64]) {
    for j in 0..fractions.len() {
        let rel = (long[j] - short[j]).abs() / short[j];
        assert!(
            rel <= 0.05,
            "σ(Φ = {}) differs by {:.1}% (long {long:?}, short {short:?})",
            fractions[j],
            100.0 * rel,
        );
    }
}

/// A slow wall at a long step: 30 discs (8 cells across the mean diameter) compacted to
/// Φ = 0.93 at 0.2 m/s with the script's default step (the wall moves 0.2 cells per
/// step, 156× the explicit limit) and at a 10× smaller one, on the packings of seeds 1, 2
/// and 3. At Φ = 0.88, 0.90 and 0.92 the median over the seeds of the long step's
/// relative difference in σ from the short step must be within 5% (the bound;
/// measured +0.8 / +0.1 / +2.9%), and each long step must take at most 2.5× the steps
/// its dt implies (the contact solver may reach its cap on some long steps, which are
/// then retried at half the step; measured 1.0 / 1.7 / 1.0×).
/// Why the median of three paths: near jamming one 30-disc path scatters by the bound
/// itself. On seed 1, changes of the contact tolerance alone (10⁻⁴ to 10⁻⁶) move the long
/// step's σ(0.90) by ±3%, and the per-seed differences are +0.8 / +5.9 / +2.9% (seed 1),
/// +28 / −3.8 / −5.6% (seed 2, whose long step lies high just past jamming, the offset
/// docs/accuracy.md reports on 300 discs) and +0.2 / +0.1 / +7.1% (seed 3). A long step
/// that lost or gained stress would move every seed the same way, and the median with
/// them (before the fixes of issue 16 it gave a tenth of the stress).
#[test]
fn slow_compaction_at_a_long_step_matches_a_short_one() {
    let dir = tempfile::tempdir().unwrap();
    let fractions = [0.88, 0.90, 0.92];
    let mut rel: Vec<Vec<f64>> = vec![Vec::new(); fractions.len()];
    for seed in 1..=3 {
        let base = [
            "count=30".to_string(),
            "cells=8".into(),
            "speed=0.2".into(),
            "phi_max=0.93".into(),
            "vtk_every=1.0".into(),
            format!("seed={seed}"),
        ];
        let runs = long_and_short_step(&dir.path().join(format!("s{seed}")), &base, &fractions);
        for (_, steps, ideal) in &runs {
            assert!(
                *steps <= 2.5 * ideal + 5.0,
                "seed {seed}: {steps} steps: too many retried"
            );
        }
        for (j, r) in rel.iter_mut().enumerate() {
            r.push(runs[0].0[j] / runs[1].0[j] - 1.0);
        }
    }
    for (j, r) in rel.iter_mut().enumerate() {
        r.sort_by(f64::total_cmp);
        let median = r[r.len() / 2];
        assert!(
            median.abs() <= 0.05,
            "σ(Φ = {}): the long step differs from the short one by a median of {:.1}% over the seeds ({r:?})",
            fractions[j],
            100.0 * median,
        );
    }
}

/// A very slow wall at the script's default step: 6 discs (12 cells) compacted to
/// Φ = 0.93 at 0.02 m/s, the wall moving 0.2 cells per step (1950× the explicit limit),
/// and at a 10× smaller step. Before jamming, a loose grain has almost no inertia at such
/// steps and can jump many cells in one step (13 cells measured), past the contact
/// geometry the step is linearised on; the step guard retries such steps with a smaller
/// dt (`Error::MovedTooFar`). Without it the long step unjammed the packing and σ(0.92)
/// fell to a third (0.38 against 1.08 MPa). σ at Φ = 0.88 and 0.92 must agree within 5%
/// (the bound; measured 2.8 / 2.2%). The retried steps and the regrowth of dt
/// cost steps: the long step takes 5.3× the steps its dt implies (279 against 53), but it
/// must stay at least 1.5× cheaper in steps than the short one (measured 1.9×: 279
/// against 521), or the guard has made the long step pointless.
#[test]
fn very_slow_compaction_at_the_default_step_matches_a_short_one() {
    let dir = tempfile::tempdir().unwrap();
    let base = [
        "count=6".to_string(),
        "speed=0.02".into(),
        "phi_max=0.93".into(),
        "vtk_every=1.0".into(),
    ];
    let fractions = [0.88, 0.92];
    let runs = long_and_short_step(dir.path(), &base, &fractions);
    let (long, short) = (runs[0].1, runs[1].1);
    assert!(
        1.5 * long <= short,
        "the long step took {long} steps, the short one {short}"
    );
    assert_within_5_percent(&fractions, &runs[0].0, &runs[1].0);
}

/// The very slow wall with friction: the 6 discs above with μ = 0.3 between grains and
/// on the walls, at the script's default step (1950× the explicit limit) and at a 10×
/// smaller one. The frictional contact solve must converge at the long step, so that
/// the step controller keeps it: the long step may take at most 1.5× the steps its dt
/// implies (measured 1.0×: 53 against 53; before Newton's regularisation adapted to its
/// line search, the solve failed on long steps and the run took 153, 2.9×). σ at Φ = 0.88
/// and 0.92 must agree within 5% (the bound; measured 3.2 / 0.0%).
#[test]
fn very_slow_frictional_compaction_keeps_its_long_step() {
    let dir = tempfile::tempdir().unwrap();
    let base = [
        "count=6".to_string(),
        "speed=0.02".into(),
        "friction=0.3".into(),
        "phi_max=0.93".into(),
        "vtk_every=1.0".into(),
    ];
    let fractions = [0.88, 0.92];
    let runs = long_and_short_step(dir.path(), &base, &fractions);
    let (_, steps, ideal) = runs[0];
    assert!(
        steps <= 1.5 * ideal + 5.0,
        "the long step took {steps} steps where its dt implies {ideal:.0}: its contact solves failed"
    );
    assert_within_5_percent(&fractions, &runs[0].0, &runs[1].0);
}

/// Slow walls keep the grains apart: 30 discs (8 cells across the mean diameter)
/// compacted to Φ = 0.95 by a 0.02 m/s wall at the script's default step (0.2 cells of
/// wall travel per step, 1950× the explicit limit) with its contact spacing below 1 m/s
/// (markers every half cell). The volume of material points inside another body's
/// boundary (`overlap_volume`, which Φ counts twice) must stay under 1% of the particle
/// volume at every fifth step from Φ = 0.85 on and at the end. Why 1%: with one contact
/// per cell the grains pass into each other there (measured: up to 7.7% of the volume
/// covered twice, markers 4.5 cells deep, σ(0.95) 31% low); with half-cell contacts at
/// most 0.44%. The bound lies a factor 2 above the one and 7 below the other.
#[test]
fn slow_compaction_keeps_the_grains_apart() {
    use mpmcd::analysis::measure::{overlap_volume, particle_volume};
    use mpmcd::compaction_box::CompactionBox;
    use mpmcd::generate::{mean_diameter, PackingSpec};
    use mpmcd::material::{LinearElastic, Material};
    use mpmcd::SolverSettings;

    let (cells, speed) = (8.0, 0.02);
    let spec = PackingSpec {
        count: 30,
        ..Default::default()
    };
    let packing = spec.generate().unwrap();
    let cell = mean_diameter(spec.d_min, spec.d_max) / cells;
    let mut settings = SolverSettings {
        dt: 0.2 * cell / speed,
        ..Default::default()
    };
    settings.contact.body_marker_spacing = 2; // in quarter cells: half a cell
    let mat = Material::LinearElastic(LinearElastic::new(10e6, 0.45, 1000.0).unwrap());
    let b = CompactionBox::new(
        &packing, spec.d_min, spec.d_max, cells, mat, settings, speed,
    )
    .unwrap();
    let (top, bottom, mut s) = (b.top, b.bottom, b.scene);
    let width = packing.box_max[0] - packing.box_min[0];
    let phi = |s: &mpmcd::Scene| {
        particle_volume(s) / (width * (s.walls[top].point.y - s.walls[bottom].point.y))
    };
    let mut worst: f64 = 0.0;
    let mut checked = 0;
    let mut k = 0;
    while phi(&s) < 0.95 {
        s.step().unwrap();
        k += 1;
        if phi(&s) >= 0.85 && (k % 5 == 0 || phi(&s) >= 0.95) {
            worst = worst.max(overlap_volume(&s) / particle_volume(&s));
            checked += 1;
        }
        assert!(k < 5000, "no Φ = 0.95 after {k} steps (Φ = {})", phi(&s));
    }
    eprintln!(
        "{k} steps, {checked} checked, largest overlap {:.3}% of the particle volume",
        100.0 * worst
    );
    assert!(checked >= 5, "only {checked} states checked");
    assert!(
        worst < 0.01,
        "{:.2}% of the particle volume lies inside other bodies",
        100.0 * worst
    );
}

/// Reads a CSV of docs/reference (the independent FEM of studies/fem) into columns.
fn reference(file: &str) -> Vec<(String, Vec<f64>)> {
    let path = format!("{}/docs/reference/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let mut lines = text.lines();
    let mut cols: Vec<(String, Vec<f64>)> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|n| (n.to_string(), vec![]))
        .collect();
    for l in lines {
        for (c, v) in cols.iter_mut().zip(l.split(',')) {
            c.1.push(v.parse().unwrap_or(f64::NAN));
        }
    }
    cols
}

/// The quasi-static single disc: 24 cells, 0.05 m/s, a long step (1.05 ms = 82× the
/// explicit limit), fewer than 200 steps to ε = 0.165. At ε = 0.02–0.16 the two wall
/// forces must agree within 2% (statics), and the top-wall force and the mean σyy must be
/// within 2% (elastic) and 3% (von Mises σy = 0.4 MPa, H = 1 MPa) of the independent
/// updated-Lagrangian FEM in docs/reference (mesh-converged to 0.1%, studies/fem).
/// Why these bounds: the 2% for the elastic disc and 3% for the plastic curves;
/// measured 0.55% (elastic) and 1.3% (plastic) at most.
#[test]
fn quasi_static_disc_matches_the_fem_reference() {
    let dir = tempfile::tempdir().unwrap();
    for (k, (yield_stress, file, bound)) in [
        (0.0, "disc_fem_elastic_updated.csv", 0.02),
        (0.4e6, "disc_fem_j2_H1MPa_updated.csv", 0.03),
    ]
    .iter()
    .enumerate()
    {
        let h = run(
            "single_disc.rhai",
            &dir.path().join(format!("qs{k}")),
            &[
                "speed=0.05".into(),
                "dt=1.05e-3".into(),
                "strain_max=0.165".into(),
                format!("yield_stress={yield_stress}"),
                "H=1e6".into(),
                "vtk_every=1.0".into(),
            ],
        );
        let steps = *col(&h, "step").last().unwrap();
        assert!(steps < 200.0, "{steps} steps");
        let fem = reference(file);
        let (e, top, bottom, s) = (
            col(&h, "strain_yy"),
            col(&h, "wall_top_fy"),
            col(&h, "wall_bottom_fy"),
            col(&h, "stress_yy"),
        );
        let (fe, fp, fs) = (
            col(&fem, "eps"),
            col(&fem, "force_N_per_m"),
            col(&fem, "mean_stress_yy_Pa"),
        );
        for x in [0.02, 0.05, 0.08, 0.10, 0.12, 0.14, 0.16] {
            let (t, b) = (at(e, top, x), at(e, bottom, x));
            let (p, sf) = (at(fe, fp, x), at(fe, fs, x));
            let sm = at(e, s, x);
            eprintln!(
                "{file} ε = {x}: top {t:.0}, bottom {b:.0}, FEM {p:.0} N/m; σyy {sm:.0}, FEM {sf:.0} Pa"
            );
            assert!((t / b - 1.0).abs() <= 0.02, "walls {t} / {b} at ε = {x}");
            if *yield_stress == 0.0 {
                assert!(
                    (t / p - 1.0).abs() <= *bound,
                    "force {t} vs FEM {p} at ε = {x}"
                );
            }
            assert!(
                (sm / sf - 1.0).abs() <= *bound,
                "σyy {sm} vs FEM {sf} at ε = {x}"
            );
        }
    }
}
