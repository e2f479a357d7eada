//! The script sandbox: limits on operations, call depth, string and array sizes (all
//! overridable on the command line), no module imports or eval, and output only inside
//! the output directory.

use std::path::PathBuf;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

struct Run {
    dir: tempfile::TempDir,
    out: PathBuf,
    output: Output,
    took: Duration,
}

impl Run {
    fn stderr(&self) -> String {
        String::from_utf8_lossy(&self.output.stderr).to_string()
    }
    fn expect(&self, code: i32, pieces: &[&str]) {
        let e = self.stderr();
        assert_eq!(self.output.status.code(), Some(code), "{e}");
        for p in pieces {
            assert!(e.contains(p), "missing `{p}` in:\n{e}");
        }
        assert!(!e.contains("panicked"), "{e}");
    }
}

fn run(text: &str, extra: &[&str]) -> Run {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("case.rhai");
    std::fs::write(&path, text).unwrap();
    let out = dir.path().join("out");
    let t0 = Instant::now();
    let output = Command::new(env!("CARGO_BIN_EXE_mpmcd"))
        .arg(&path)
        .args(["--quiet", "--out"])
        .arg(&out)
        .args(extra)
        .output()
        .unwrap();
    Run {
        dir,
        out,
        output,
        took: t0.elapsed(),
    }
}

const SCENE: &str = r#"let mat = elastic(#{ young: 1.0e6, poisson: 0.3 });
let s = scene(#{ cell: 0.01, dt: 1.0e-4 });
s.add_disc(#{ center: [0.0, 0.05], radius: 0.05, material: mat });
"#;

#[test]
fn endless_loop_is_stopped() {
    let r = run(
        "let x = 0;\nloop { x += 1; }\n",
        &["--max-operations", "100000"],
    );
    r.expect(
        2,
        &[
            "case.rhai:2:",
            "the script ran 100000 operations without letting the engine take a step, the sandbox limit",
            "--max-operations",
        ],
    );
    assert!(r.took < Duration::from_secs(20), "{:?}", r.took);
}

/// The default limit (2×10⁷ operations between two engine steps) stops a script that
/// hangs before building any scene, and an observer that hangs, within seconds: on
/// two shared cores each took about one second (a tight loop runs about 2×10⁷ Rhai
/// operations a second there). The 10 s bound is generous on purpose: it only fails
/// when the limit is back to one for the whole run, which took minutes.
#[test]
fn a_hanging_script_or_callback_is_stopped_within_seconds_by_default() {
    let r = run("let x = 0;\nloop { x += 1; }\n", &[]);
    r.expect(
        2,
        &[
            "case.rhai:2:",
            &format!(
                "the script ran {} operations without letting the engine take a step",
                mpmcd::script::DEFAULT_MAX_OPERATIONS
            ),
            "raise it with --max-operations N (0: no limit)",
        ],
    );
    assert!(r.took < Duration::from_secs(10), "{:?}", r.took);
    assert!(!r.out.exists(), "nothing was written");

    // The observer hangs at its third call: two steps were taken.
    let r = run(
        &format!(
            "{SCENE}s.every(1.0e-4, |st| {{ let x = 0; if st.step >= 2 {{ loop {{ x += 1; }} }} }});\ns.run_until(|st| st.step >= 5);\n"
        ),
        &[],
    );
    // The position is the observer's closure (line 4, column 17: its `|`).
    r.expect(
        2,
        &[
            "case.rhai:4:17: the script ran 20000000 operations without letting the engine take a step",
            "--max-operations",
            "in an `every` observer",
        ],
    );
    assert!(r.took < Duration::from_secs(10), "{:?}", r.took);
}

#[test]
fn endless_loop_inside_an_observer_is_stopped() {
    let r = run(
        &format!("{SCENE}s.every(1.0e-4, |st| {{ while true {{ }} }});\ns.run_until(|st| st.step >= 3);\n"),
        &["--max-operations", "200000"],
    );
    r.expect(
        2,
        &[
            "case.rhai:4:17: the script ran 200000 operations",
            "in an `every` observer",
        ],
    );
}

/// Observers that together run far more operations than the limit, but fewer than it
/// between two steps, are not stopped; one step's worth over the limit is.
#[test]
fn operation_limit_restarts_at_every_step() {
    // About 400 operations per observer call, 200 steps: 80 000 in all.
    let text = format!(
        "{SCENE}s.every(1.0e-4, |st| {{ let a = 0; for i in 0..100 {{ a += i; }} }});\ns.run_until(|st| st.step >= 200);\n"
    );
    run(&text, &["--max-operations", "5000"]).expect(0, &[]);
    run(&text, &["--max-operations", "100"]).expect(
        2,
        &[
            "case.rhai:4:17: the script ran 100 operations",
            "in an `every` observer",
        ],
    );
}

/// The script's code after `run_until` gets a fresh count. The observer's call and the
/// code after the run each take about 30 000 operations (3 per loop iteration): 40 000
/// holds either, not both.
#[test]
fn the_count_restarts_when_run_until_returns() {
    let text = format!(
        "{SCENE}s.every(1.0e-4, |st| {{ let a = 0; for i in 0..10000 {{ a += i; }} }});\n\
         s.run_until(|st| st.step >= 3);\n\
         let b = 0;\nfor i in 0..10000 {{ b += i; }}\n"
    );
    run(&text, &["--max-operations", "40000"]).expect(0, &[]);
    // One observer call alone is over 25 000.
    run(&text, &["--max-operations", "25000"]).expect(
        2,
        &["the script ran 25000 operations", "in an `every` observer"],
    );
}

#[test]
fn endless_recursion_is_stopped() {
    let r = run("fn f(x) { f(x + 1) }\nf(0);\n", &[]);
    r.expect(
        2,
        &[
            "case.rhai:2:1: function calls nested more than 64 levels deep",
            "--max-call-levels",
        ],
    );
    let r = run("fn f(x) { f(x + 1) }\nf(0);\n", &["--max-call-levels", "8"]);
    r.expect(2, &["more than 8 levels deep"]);
    // A deep but finite recursion runs when allowed.
    let r = run(
        "fn f(n) { if n == 0 { 0 } else { 1 + f(n - 1) } }\nlet x = f(40);\n",
        &["--max-call-levels", "100"],
    );
    r.expect(0, &[]);
}

#[test]
fn strings_and_arrays_are_bounded() {
    run("let a = \"x\";\nloop { a += a; }\n", &[]).expect(
        2,
        &[
            "case.rhai:2:",
            "over the sandbox limit",
            "--max-string-size",
        ],
    );
    run(
        "let a = \"x\";\nfor i in 0..20 { a += a; }\n",
        &["--max-string-size", "1000"],
    )
    .expect(2, &["strings: 1000 bytes"]);
    run(
        "let a = [1];\nloop { a += a; }\n",
        &["--max-array-size", "5000"],
    )
    .expect(2, &["arrays: 5000 elements", "--max-array-size"]);
}

#[test]
fn import_and_eval_are_refused() {
    run("import \"helpers\" as h;\n", &[]).expect(
        2,
        &["case.rhai:1:8: `import \"helpers\"`: scripts cannot import modules or read files"],
    );
    run("let x = eval(\"1 + 1\");\n", &[]).expect(
        2,
        &["case.rhai:1:9: Syntax error: reserved keyword 'eval' is disabled"],
    );
}

#[test]
fn no_file_functions() {
    for f in ["open_file", "read_file", "write_file", "fs_read"] {
        run(&format!("let x = {f}(\"/etc/passwd\");\n"), &[])
            .expect(2, &[&format!("unknown function `{f}`")]);
    }
}

fn plot_to(file: &str) -> Run {
    run(
        &format!(
            "{SCENE}s.plot(#{{ file: \"{file}\", series: [#{{ x: [1.0, 2.0], y: [1.0, 2.0] }}] }});\n"
        ),
        &[],
    )
}

#[test]
fn writing_outside_the_output_directory_is_refused() {
    let r = plot_to("../escape.png");
    r.expect(
        2,
        &[
            "case.rhai:4:3: parameter `file`: `../escape.png` must be a relative path inside the output directory",
        ],
    );
    assert!(!r.dir.path().join("escape.png").exists());
    let abs = r.dir.path().join("abs.png");
    let r2 = plot_to(abs.to_str().unwrap());
    r2.expect(2, &["must be a relative path inside the output directory"]);
    assert!(!abs.exists());
    plot_to("sub/../../x.png").expect(2, &["must be a relative path"]);
    plot_to("").expect(2, &["must be a relative path"]);
}

#[test]
fn writing_inside_the_output_directory_works() {
    let r = plot_to("plots/curve.png");
    r.expect(0, &[]);
    assert!(r.out.join("plots/curve.png").exists());
}

#[cfg(unix)]
#[test]
fn symbolic_links_cannot_lead_out() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let outside = dir.path().join("outside");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    std::os::unix::fs::symlink(&outside, out.join("link")).unwrap();
    let path = dir.path().join("case.rhai");
    std::fs::write(
        &path,
        format!(
            "{SCENE}s.plot(#{{ file: \"link/x.png\", series: [#{{ x: [1.0, 2.0], y: [1.0, 2.0] }}] }});\n"
        ),
    )
    .unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_mpmcd"))
        .arg(&path)
        .args(["--quiet", "--force", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("leads out of the output directory"), "{e}");
    assert!(!outside.join("x.png").exists());
}
