//! The command line as a user meets it: bad input gets a clear message and exit status 2,
//! and a quasi-static single-disc run produces a consistent history and VTK output.

use crate::common::mpmcd;
use std::path::{Path, PathBuf};
use std::process::Output;

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

/// Writes a script into a fresh temporary directory and returns (dir, script path).
fn script(text: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("case.rhai");
    std::fs::write(&path, text).unwrap();
    (dir, path)
}

const GOOD: &str = r#"
let E = param("E", 1.0e6);
let nu = param("nu", 0.3);
let dt = param("dt", 1.0e-4);
let mat = elastic(#{ young: E, poisson: nu, density: 1000.0 });
let s = scene(#{ cell: 0.01, dt: dt });
s.add_disc(#{ center: [0.0, 0.05], radius: 0.05, material: mat });
s.run_until(|st| st.step >= 2);
"#;

fn run_case(text: &str, extra: &[&str]) -> (Output, tempfile::TempDir) {
    let (dir, path) = script(text);
    let out = dir.path().join("out");
    let mut args = vec![
        path.to_str().unwrap(),
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    (mpmcd(&args), dir)
}

#[test]
fn good_script_runs() {
    let (o, _d) = run_case(GOOD, &[]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn syntax_error_names_file_line_column() {
    let (o, _d) = run_case("let a = 1;\nlet b = (2 + ;\n", &[]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("case.rhai:2:"), "{e}");
}

#[test]
fn unknown_map_key_lists_allowed_keys() {
    let (o, _d) = run_case(&GOOD.replace("density: 1000.0", "densty: 1000.0"), &[]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("unknown key `densty`") && e.contains("did you mean `density`"),
        "{e}"
    );
    assert!(e.contains("allowed keys: young, poisson, density"), "{e}");
    assert!(
        e.contains("case.rhai:5:"),
        "the line of elastic(…) is named: {e}"
    );
}

#[test]
fn out_of_range_material_and_step_are_errors() {
    for (set, name, range) in [
        ("nu=0.5", "poisson", "0.5)"),
        ("nu=-1.0", "poisson", "(-1"),
        ("E=0.0", "young", "(0"),
        ("E=-5.0", "young", "(0"),
        ("dt=0.0", "dt", "(0"),
        ("dt=-1e-3", "dt", "(0"),
    ] {
        let (o, _d) = run_case(GOOD, &["--set", set]);
        assert_eq!(o.status.code(), Some(2), "{set}");
        let e = stderr(&o);
        assert!(
            e.contains(&format!("`{name}`")) && e.contains(range),
            "{set}: {e}"
        );
        assert!(e.contains("case.rhai:"), "{set}: position missing: {e}");
    }
}

#[test]
fn unknown_set_name_lists_the_parameters() {
    let (o, _d) = run_case(GOOD, &["--set", "young=3"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("unknown --set name `young`") && e.contains("E, nu, dt"),
        "{e}"
    );
}

#[test]
fn non_empty_output_needs_force() {
    let (dir, path) = script(GOOD);
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "user data").unwrap();
    let args = [
        path.to_str().unwrap(),
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = mpmcd(&args);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--force"), "{}", stderr(&o));
    let mut forced = args.to_vec();
    forced.push("--force");
    let o = mpmcd(&forced);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        out.join("keep.txt").exists(),
        "--force keeps files mpmcd did not write"
    );
}

fn read_history(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| {
            l.split(',')
                .map(|x| x.parse::<f64>().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    (header, rows)
}

/// Paper's single disc (E = 10 MPa, ν = 0.45, D = 60 mm) loaded quasi-statically: slow
/// wall (0.02 m/s, ramped) on a coarse grid (24 cells across) with a large step (about
/// 8× the explicit limit).
#[test]
fn quasi_static_single_disc_balances_and_is_monotone() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("disc");
    let o = mpmcd(&[
        "scripts/single_disc.rhai",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "cells=24",
        "--set",
        "speed=0.02",
        "--set",
        "dt=1e-4",
        "--set",
        "ramp=0.01",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (h, rows) = read_history(&out);
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let (ie, is, it, ib) = (
        col("strain_yy"),
        col("stress_yy"),
        col("wall_top_fy"),
        col("wall_bottom_fy"),
    );
    let last = rows.last().unwrap();
    assert!(last[ie] >= 0.17, "runs to ε = 0.17");
    // Force balance at every recorded step once ε > 0.01: a quasi-static disc carries
    // the same force on both walls; what differs is the disc's momentum change, which
    // here comes from the small kick each contact marker gives when it touches the wall
    // (about one per cell of boundary) and scales with the wall speed (at 0.05 m/s the
    // worst step was 1.4% off, at 0.02 m/s 0.5%). Tolerance 1% as asked.
    let mut worst: f64 = 0.0;
    for r in rows.iter().filter(|r| r[ie] > 0.01) {
        worst = worst.max((r[it] - r[ib]).abs() / r[it]);
    }
    assert!(
        worst < 0.01,
        "top and bottom wall forces differ by {:.2}%",
        worst * 100.0
    );
    // Monotone curve: σyy never decreases by more than 1% of its current value after the
    // ramp (node activations cause small ripples, not reversals).
    let mut prev = 0.0f64;
    for r in rows.iter().filter(|r| r[ie] > 0.01) {
        assert!(r[is] >= prev - 0.01 * prev, "σyy drops at ε = {}", r[ie]);
        prev = prev.max(r[is]);
    }
    // Small-strain reference (Johnson, Contact Mechanics §5.6, plane strain, two flat
    // frictionless plates): δ = 2P(1−ν²)/(πE)·(2 ln(4R/a) − 1), a = √(4PR(1−ν²)/(πE)).
    // It holds to a few per cent for δ/D ≲ 0.02 once the contact is a few cells wide:
    // Johnson δ / simulated δ over ε = 0.012–0.02 was 1.045–1.065 at 16 cells, 1.00–1.04
    // at 24 and 1.00–1.01 at 32 (at 48: 1.00–1.01; without the ghost penalty 0.95–0.96
    // at 48 cells, the wall force converging from below). We allow 5% at 24 cells.
    let (e_mod, nu, r0) = (10.0e6, 0.45, 0.03);
    let c = (1.0 - nu * nu) / (std::f64::consts::PI * e_mod);
    let mut checked = 0;
    for r in rows.iter().filter(|r| r[ie] > 0.012 && r[ie] < 0.02) {
        let p = 0.5 * (r[it] + r[ib]);
        let a = (4.0 * p * r0 * c).sqrt();
        let delta = 2.0 * p * c * (2.0 * (4.0 * r0 / a).ln() - 1.0);
        let measured = r[ie] * 2.0 * r0;
        assert!(
            (delta / measured - 1.0).abs() < 0.05,
            "ε = {}: Johnson δ = {delta:.4e} m, simulated {measured:.4e} m",
            r[ie]
        );
        checked += 1;
    }
    assert!(checked > 10);
    // VTK output exists and its last frame has every point.
    let pvd = std::fs::read_to_string(out.join("particles.pvd")).unwrap();
    assert!(pvd.contains("particles/step_"), "{pvd}");
    let n_points = std::fs::read_dir(out.join("particles")).unwrap().count();
    assert!(n_points >= 2);
    // Expectation for the Python readers (point count and σyy range of the last frame).
    let mut frames: Vec<_> = std::fs::read_dir(out.join("particles"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    frames.sort();
    let f = mpmcd::io::vtk::ParticleFrame::read_vtu(frames.last().unwrap(), 0.0).unwrap();
    let points: usize = 4 * 16 * 16 * 3 / 4; // rough lower bound: 2×2 per cell over πD²/4
    assert!(f.position.len() > points / 2, "{} points", f.position.len());
    if let Ok(dest) = std::env::var("MPMCD_VTU_CHECK_DIR") {
        let dest = PathBuf::from(dest);
        let _ = std::fs::remove_dir_all(&dest);
        copy_dir(&out, &dest);
        // The CLI writes the default encoding: zlib-compressed Float32.
        let json = f.check_expectation_json(mpmcd::io::vtk::VtkOptions::default());
        std::fs::write(dest.join("expect.json"), json).unwrap();
    }
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

/// A plot that cannot be drawn (here: no point at all) is a warning on stderr; the run
/// goes on, and a later scene runs and draws its own plot.
#[test]
fn undrawable_plot_is_a_warning_and_later_scenes_run() {
    let text = format!(
        "{GOOD}\ns.plot(#{{ file: \"empty.png\", series: [#{{ label: \"none\", x: [], y: [] }}] }});\n\
         let t = scene(#{{ cell: 0.01, dt: dt, name: \"second\" }});\n\
         t.add_disc(#{{ center: [0.0, 0.05], radius: 0.05, material: mat }});\n\
         t.run_until(|st| st.step >= 2);\n\
         t.plot(#{{ file: \"ok.png\", series: [#{{ x: [1.0, 2.0], y: [1.0, 2.0] }}] }});\n"
    );
    let (o, d) = run_case(&text, &[]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(
        e.contains("warning: plot `empty.png` not drawn") && e.contains("nothing to plot"),
        "{e}"
    );
    let out = d.path().join("out");
    assert!(!out.join("empty.png").exists());
    let png = std::fs::read(out.join("second/ok.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}

/// `s.vtk_precision` takes "float32" (the default) or "float64"; anything else is a
/// script error naming the property, the allowed values and the script line.
#[test]
fn vtk_precision_is_checked_and_applied() {
    let bad = GOOD.replace("s.run_until", "s.vtk_precision = \"float16\";\ns.run_until");
    let (o, _d) = run_case(&bad, &[]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains("`vtk_precision` must be \"float32\" or \"float64\"") && e.contains("float16"),
        "{e}"
    );
    assert!(e.contains("case.rhai:8:"), "the line is named: {e}");

    for (set, float_type) in [
        ("", "Float32"),
        ("s.vtk_precision = \"float64\";\n", "Float64"),
    ] {
        let text = GOOD.replace("s.run_until", &format!("{set}s.run_until")) + "s.write_vtk();\n";
        let (o, d) = run_case(&text, &[]);
        assert!(o.status.success(), "{}", stderr(&o));
        let frame = d.path().join("out/particles/step_000002.vtu");
        let vtu = std::fs::read_to_string(&frame).unwrap();
        assert!(vtu.contains("vtkZLibDataCompressor"), "compressed");
        let other = if float_type == "Float32" {
            "Float64"
        } else {
            "Float32"
        };
        assert!(
            vtu.contains(&format!("type=\"{float_type}\""))
                && !vtu.contains(&format!("type=\"{other}\"")),
            "{set}: expected {float_type} arrays only"
        );
        // The elastic disc has not yielded: no plastic_strain array.
        assert!(!vtu.contains("Name=\"plastic_strain\""));
    }
}

/// `vtk_every=0` writes the final state only (the scripts' convention).
#[test]
fn vtk_every_zero_writes_only_the_final_state() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("two");
    let o = mpmcd(&[
        "scripts/two_discs.rhai",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "vtk_every=0",
        "--set",
        "t_end=1e-3",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let pvd = std::fs::read_to_string(out.join("particles.pvd")).unwrap();
    let entries = mpmcd::io::vtk::parse_pvd(&pvd).unwrap();
    assert_eq!(entries.len(), 1, "{entries:?}");
    let (h, rows) = read_history(&out);
    let t = h.iter().position(|x| x == "time").unwrap();
    let last_time = rows.last().unwrap()[t];
    assert_eq!(
        entries[0].time, last_time,
        "the one frame is the final state"
    );
}

/// With stderr not a terminal (here a pipe) there is no progress bar: plain status lines
/// (`progress: step N, t = …`), no terminal control sequences.
#[test]
fn batch_runs_get_plain_status_lines() {
    let (dir, path) = script(GOOD);
    let out = dir.path().join("out");
    let o = mpmcd(&[path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let e = stderr(&o);
    assert!(o.status.success(), "{e}");
    assert!(e.contains("progress: step 1, t = "), "{e}");
    assert!(!e.contains('\u{1b}'), "no escape sequences: {e:?}");
}

/// The output directory holds the script as run (`script.rhai`) and `run.json`, the
/// same record as `run.ron` in JSON.
#[test]
fn script_copy_and_run_json() {
    let (o, d) = run_case(GOOD, &["--set", "E=2e6"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = d.path().join("out");
    let copy = std::fs::read_to_string(out.join("script.rhai")).unwrap();
    assert_eq!(copy, GOOD);
    let ron = mpmcd::io::RunInfo::read(&out).unwrap();
    let json: mpmcd::io::RunInfo =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(json, ron);
    assert_eq!(json.status, mpmcd::io::RunStatus::Finished);
    assert!(json
        .parameters
        .iter()
        .any(|(k, v)| k == "E" && v.parse::<f64>() == Ok(2e6)));
}

/// `--resume DIR` runs the copy in DIR: removing the source script does not stop it.
/// The script fails on purpose after its first `run_until` (a checkpoint), so the run
/// is resumable; the resumed run reaches the same `throw`, reported in the copy.
#[test]
fn resume_runs_the_copy_of_the_script() {
    let text = format!("{GOOD}throw \"stop here\";\n");
    let (o, d) = run_case(&text, &[]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    std::fs::remove_file(d.path().join("case.rhai")).unwrap();
    let out = d.path().join("out");
    let o = mpmcd(&["--resume", out.to_str().unwrap(), "--quiet"]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("stop here"), "{e}");
    assert!(e.contains("script.rhai:"), "the copy ran: {e}");
}

/// `--params` lists every `param` call of the script: name, type, default (computed
/// ones marked) and the comment on its line, and runs nothing: no output directory.
#[test]
fn params_lists_the_parameters_without_running() {
    let o = mpmcd(&["scripts/compaction.rhai", "--params"]);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "{}", stderr(&o));
    let line = |name: &str| {
        text.lines()
            .find(|l| l.split_whitespace().next() == Some(name))
            .unwrap_or_else(|| panic!("no line for `{name}` in:\n{text}"))
            .split_whitespace()
            .collect::<Vec<_>>()
            .join(" ")
    };
    assert_eq!(line("count"), "count integer 300");
    assert_eq!(line("d_min"), "d_min float 0.002 smallest diameter (m)");
    assert_eq!(
        line("material"),
        "material string \"elastic\" \"elastic\" | \"plastic\""
    );
    assert_eq!(line("E"), "E float 1e7 Young's modulus (Pa)");
    assert_eq!(
        line("force_chains"),
        "force_chains bool false also write contacts.pvd and force_chains.pvd"
    );
    // dt's default is computed from the others (wall_step · ⟨d⟩ / cells / speed).
    let dt = line("dt");
    assert!(
        dt.starts_with("dt float 2.31") && dt.ends_with("(computed)"),
        "{dt}"
    );

    let (dir, path) = script(&format!(
        "let n = param(\"n\", 3); // count\nprint(\"not printed\");\n{GOOD}"
    ));
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_mpmcd"))
        .current_dir(dir.path())
        .arg(&path)
        .arg("--params")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!text.contains("not printed"), "{text}");
    for name in ["n", "E", "nu", "dt"] {
        assert!(
            text.lines()
                .any(|l| l.split_whitespace().next() == Some(name)),
            "{name}: {text}"
        );
    }
    let entries: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(
        entries,
        vec![std::ffi::OsString::from("case.rhai")],
        "nothing written"
    );
    // --params takes no --set, --out or --plan.
    let o = mpmcd(&["scripts/compaction.rhai", "--params", "--set", "count=3"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// `-o`, `-j` and `-q` are `--out`, `--threads` and `--quiet`; `--help` shows examples
/// and the exit codes.
#[test]
fn short_options_and_help() {
    let (dir, path) = script(GOOD);
    let out = dir.path().join("short");
    let o = mpmcd(&[
        path.to_str().unwrap(),
        "-q",
        "-j",
        "1",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(o.stdout.is_empty() && o.stderr.is_empty(), "quiet");
    assert_eq!(mpmcd::io::RunInfo::read(&out).unwrap().threads, 1);

    let o = mpmcd(&["--help"]);
    assert!(o.status.success());
    let help = String::from_utf8_lossy(&o.stdout);
    for piece in [
        "-o, --out <DIR>",
        "-j, --threads <N>",
        "-q, --quiet",
        "--params",
        "Examples:",
        "--set count=30",
        "--resume out/compaction",
        "--plan",
        "Exit status:",
        "0    done",
        "1    the run failed",
        "2    bad usage or script error",
        "130  interrupted",
    ] {
        assert!(help.contains(piece), "missing `{piece}` in:\n{help}");
    }
}

/// Without `--threads`, `RAYON_NUM_THREADS` sets the worker threads (recorded as
/// `threads` in run.json); `--threads` wins; a value that is not a positive integer is
/// a usage error that names the variable.
#[test]
fn rayon_num_threads_is_honoured() {
    let (dir, path) = script(GOOD);
    let run_with = |env: &str, extra: &[&str], name: &str| {
        let out = dir.path().join(name);
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_mpmcd"))
            .env("RAYON_NUM_THREADS", env)
            .arg(&path)
            .args(["-q", "-o"])
            .arg(&out)
            .args(extra)
            .output()
            .unwrap();
        (o, out)
    };
    let threads = |out: &Path| -> u64 {
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
        json["threads"].as_u64().unwrap()
    };
    let (o, out) = run_with("3", &[], "env3");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(threads(&out), 3);
    let (o, out) = run_with("3", &["-j", "2"], "cli2");
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(threads(&out), 2);
    for bad in ["abc", "0", "-1", "2.5"] {
        let (o, out) = run_with(bad, &[], &format!("bad{bad}"));
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{bad}: {e}");
        assert!(
            e.contains(&format!("RAYON_NUM_THREADS=\"{bad}\"")) && e.contains("positive integer"),
            "{bad}: {e}"
        );
        assert!(!out.exists());
    }
    let (o, _) = run_with("abc", &["--threads", "1"], "cli1");
    assert!(o.status.success(), "--threads wins: {}", stderr(&o));
}
