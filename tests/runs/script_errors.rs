//! Golden messages: each class of script error gives `file:line:column: message` with the
//! name at fault, its allowed range or keys (with units), a suggestion for near misses,
//! and the exit status of its class (2 script error or bad usage, 1 run failure).
//! Only the stable parts of each message are asserted.

use crate::common::mpmcd;
use std::path::{Path, PathBuf};
use std::process::Output;

/// A small valid scene (line 1 to 5); the case's lines follow from line 6.
const BASE: &str = r#"let mat = elastic(#{ young: 1.0e6, poisson: 0.3, density: 1000.0 });
let s = scene(#{ cell: 0.01, dt: 1.0e-4 });
let disc = s.add_disc(#{ center: [0.0, 0.05], radius: 0.05, material: mat });
let bottom = s.add_wall(#{ point: [0.0, 0.0], normal: [0.0, 1.0] });
let top = s.add_wall(#{ point: [0.0, 0.1], normal: [0.0, -1.0] });
"#;

struct Case {
    _dir: tempfile::TempDir,
    out: PathBuf,
    output: Output,
}

impl Case {
    fn code(&self) -> Option<i32> {
        self.output.status.code()
    }
    fn stderr(&self) -> String {
        String::from_utf8_lossy(&self.output.stderr).to_string()
    }
    fn stdout(&self) -> String {
        String::from_utf8_lossy(&self.output.stdout).to_string()
    }
    /// Asserts the exit status and that stderr holds every piece (and no panic).
    fn expect(&self, code: i32, pieces: &[&str]) {
        let e = self.stderr();
        assert_eq!(self.code(), Some(code), "exit status; stderr:\n{e}");
        for p in pieces {
            assert!(e.contains(p), "missing `{p}` in:\n{e}");
        }
        assert!(!e.contains("panicked"), "a panic reached the user:\n{e}");
        assert!(!e.contains("internal error"), "{e}");
    }
}

/// Runs `text` (written as `case.rhai`) with `--quiet --out <tmp>/out` and `extra`.
fn run_text(text: &str, extra: &[&str]) -> Case {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("case.rhai");
    std::fs::write(&path, text).unwrap();
    let out = dir.path().join("out");
    let mut args = vec![
        path.to_str().unwrap().to_string(),
        "--quiet".into(),
        "--out".into(),
        out.to_str().unwrap().into(),
    ];
    args.extend(extra.iter().map(|s| s.to_string()));
    let a: Vec<&str> = args.iter().map(|s| s.as_str()).collect();
    let output = mpmcd(&a);
    Case {
        _dir: dir,
        out,
        output,
    }
}

/// BASE followed by `lines` (the first of them is line 6).
fn run_case(lines: &str, extra: &[&str]) -> Case {
    run_text(&format!("{BASE}{lines}\n"), extra)
}

// ---- syntax and types

#[test]
fn syntax_error() {
    run_text("let a = 1;\nlet b = [1, 2;\n", &[]).expect(2, &["case.rhai:2:14: Syntax error"]);
}

#[test]
fn wrong_type_of_a_map_value_names_key_and_unit() {
    run_text("let m = elastic(#{ young: \"soft\", poisson: 0.3 });", &[]).expect(
        2,
        &["case.rhai:1:9: `young` must be a number (Pa), got string"],
    );
}

#[test]
fn wrong_shape_of_a_vector() {
    run_case(
        "s.add_wall(#{ point: [0.0, 0.0, 1.0], normal: [0.0, 1.0] });",
        &[],
    )
    .expect(2, &["case.rhai:6:3: `point` must have 2 components [x, y]"]);
    run_case("s.add_wall(#{ point: 0.0, normal: [0.0, 1.0] });", &[]).expect(
        2,
        &["case.rhai:6:3: `point` must be an array [x, y] (m), got f64"],
    );
}

#[test]
fn non_finite_vector_is_refused() {
    run_case(
        "s.add_disc(#{ center: [0.0, 0.3], radius: 0.05, material: mat, velocity: [0.0 / 0.0, 1.0] });",
        &[],
    )
    .expect(2, &["case.rhai:6:3: `velocity` must be finite, got [NaN, 1]"]);
}

#[test]
fn missing_key_names_it_with_unit() {
    run_text("let m = von_mises(#{ young: 1.0e6, poisson: 0.3 });", &[]).expect(
        2,
        &["case.rhai:1:9: von_mises(#{ … }) needs `yield_stress` (Pa)"],
    );
    run_case("s.add_disc(#{ center: [0.0, 0.3], radius: 0.05 });", &[])
        .expect(2, &["case.rhai:6:3: add_disc(#{ … }) needs `material`"]);
}

// ---- unknown names

#[test]
fn unknown_map_key_lists_allowed_keys() {
    run_text(
        "let s = scene(#{ cell: 0.01, dt: 1.0e-4, gravty: [0.0, -9.81] });",
        &[],
    )
    .expect(
        2,
        &[
            "case.rhai:1:9: unknown key `gravty` in scene(#{ … }) (did you mean `gravity`?)",
            "allowed keys: name, cell, dt, dt_min,",
        ],
    );
    run_case("s.add_wall(#{ point: [0.0, 0.0], normal: [0.0, 1.0], mu: 0.3 });", &[]).expect(
        2,
        &["case.rhai:6:3: unknown key `mu` in add_wall(#{ … }); allowed keys: point, normal, friction, velocity"],
    );
}

#[test]
fn unknown_function_suggests_the_api_name() {
    run_case("s.add_dsic(#{ center: [0.0, 0.3], radius: 0.05, material: mat });", &[]).expect(
        2,
        &["case.rhai:6:3: unknown function `add_dsic` (did you mean `add_disc`?) for arguments (Scene, map)"],
    );
    run_text("let m = elastc(#{ young: 1.0e6, poisson: 0.3 });", &[]).expect(
        2,
        &["case.rhai:1:9: unknown function `elastc` (did you mean `elastic`?) for arguments (map)"],
    );
}

#[test]
fn unknown_function_reports_exact_name_when_no_near_miss() {
    run_text("let x = read_file(\"/etc/passwd\");", &[]).expect(
        2,
        &["case.rhai:1:9: unknown function `read_file`", "(string)"],
    );
}

#[test]
fn api_function_with_wrong_argument_types_lists_its_signature() {
    run_case("let w = s.wall(1.5);", &[]).expect(
        2,
        &["case.rhai:6:11: `wall` cannot take the arguments (Scene, f64); it takes wall(Scene, i64)"],
    );
}

#[test]
fn unknown_property_lists_the_properties() {
    run_case("let t = s.tme;", &[]).expect(
        2,
        &[
            "case.rhai:6:11: Scene has no property `tme` (did you mean `time`?)",
            "its properties: active_contacts, body_count, cell,",
        ],
    );
    run_case("let f = top.forse;", &[]).expect(
        2,
        &["case.rhai:6:13: Wall has no property `forse` (did you mean `force`?)"],
    );
}

#[test]
fn read_only_property() {
    run_case("s.time = 1.0;", &[]).expect(
        2,
        &["case.rhai:6:3: Scene.time is read-only; the settable properties of Scene: checkpoint_every, progress, vtk_precision, write_contacts"],
    );
}

// ---- out of range (name, allowed range, unit)

#[test]
fn out_of_range_parameters_name_the_range_and_unit() {
    for (line, name, allowed) in [
        (
            "elastic(#{ young: 1.0e6, poisson: 0.5 })",
            "`poisson` = 0.5",
            "allowed (-1, 0.5)",
        ),
        (
            "elastic(#{ young: -1.0, poisson: 0.3 })",
            "`young` = -1",
            "allowed (0, inf) Pa",
        ),
        (
            "elastic(#{ young: 1.0e6, poisson: 0.3, density: 0 })",
            "`density` = 0",
            "allowed (0, inf) kg/m^3",
        ),
        (
            "von_mises(#{ young: 1.0e6, poisson: 0.3, yield_stress: 1.0e3, hardening: -1.0 })",
            "`hardening` = -1",
            "allowed [0, inf) Pa",
        ),
        (
            "scene(#{ cell: -0.01, dt: 1.0e-4 })",
            "`cell` = -0.01",
            "allowed (0, inf) m",
        ),
        (
            "scene(#{ cell: 0.01, dt: 0.0 })",
            "`dt` = 0",
            "allowed (0, inf) s",
        ),
        (
            "scene(#{ cell: 0.01, dt: 1.0e-4, theta: 0.2 })",
            "`theta` = 0.2",
            "allowed [0.5, 1]",
        ),
        (
            "scene(#{ cell: 0.01, dt: 1.0e-4, flip: 2 })",
            "`flip` = 2",
            "allowed [0, 1]",
        ),
        (
            "scene(#{ cell: 0.01, dt: 1.0e-4, points_per_cell: 9 })",
            "`points_per_cell` = 9",
            "allowed 1 to 8",
        ),
        (
            "scene(#{ cell: 0.01, dt: 1.0e-4, friction: -0.1 })",
            "`friction` = -0.1",
            "allowed [0, inf)",
        ),
        (
            "scene(#{ cell: 0.01, dt: 1.0e-4, newton_max_iterations: 2.5 })",
            "`newton_max_iterations` must be a non-negative integer",
            "2.5",
        ),
    ] {
        let c = run_text(&format!("let x = {line};\n"), &[]);
        c.expect(2, &["case.rhai:1:9: ", name, allowed]);
    }
    run_case(
        "s.add_disc(#{ center: [0.0, 0.3], radius: -0.05, material: mat });",
        &[],
    )
    .expect(
        2,
        &["case.rhai:6:3: ", "`radius` = -0.05", "allowed (0, inf) m"],
    );
    run_case(
        "s.add_wall(#{ point: [0.0, 0.0], normal: [0.0, 1.0], friction: -1 });",
        &[],
    )
    .expect(
        2,
        &["case.rhai:6:3: ", "`friction` = -1", "allowed [0, inf)"],
    );
    run_case(
        "s.add_wall(#{ point: [0.0, 0.0], normal: [0.0, 0.0] });",
        &[],
    )
    .expect(2, &["case.rhai:6:3: ", "`normal`", "non-zero"]);
    run_case("s.every(0.0, |st| st.write_vtk());", &[]).expect(
        2,
        &["case.rhai:6:3: ", "interval = 0 s", "allowed (0, inf) s"],
    );
    run_case("let w = s.wall(5);", &[]).expect(2, &["case.rhai:6:11: wall(5): allowed 0 to 1"]);
}

#[test]
fn a_disc_too_fine_for_memory_is_refused() {
    run_case(
        "s.add_disc(#{ center: [0.0, 0.3], radius: 50.0, material: mat });",
        &[],
    )
    .expect(
        2,
        &["case.rhai:6:3: ", "material points", "use a larger `cell`"],
    );
}

/// A string parameter takes its value bare, in double quotes (as Rhai writes a string) or
/// in single quotes.
#[test]
fn set_strings_bare_or_quoted() {
    let text = "let s = param(\"s\", \"a\");\nthrow \"value <\" + s + \">\";\n";
    for set in ["s=nlgs", "s=\"nlgs\"", "s='nlgs'", "s= \"nlgs\" "] {
        run_text(text, &["--set", set]).expect(2, &["value <nlgs>"]);
    }
    // Only a matching pair is a quote.
    run_text(text, &["--set", "s=\"nlgs"]).expect(2, &["value <\"nlgs>"]);
}

#[test]
fn set_values_of_the_wrong_type() {
    let text =
        "let n = param(\"n\", 3);\nlet x = param(\"x\", 1.5);\nlet b = param(\"b\", true);\n";
    run_text(text, &["--set", "n=2.5"]).expect(
        2,
        &["case.rhai:1:9: --set n=2.5: expected an integer (the default is 3)"],
    );
    run_text(text, &["--set", "x=fast"]).expect(
        2,
        &["case.rhai:2:9: --set x=fast: expected a number (the default is 1.5)"],
    );
    run_text(text, &["--set", "b=1"])
        .expect(2, &["case.rhai:3:9: --set b=1: expected true or false"]);
    run_text(text, &["--set", "nn=1"]).expect(
        2,
        &["unknown --set name `nn` (did you mean `n`?); the script's parameters are: n, x, b"],
    );
    run_text(text, &["--set", "n"]).expect(2, &["--set n: expected NAME=VALUE"]);
    // NaN is a number, refused where the value is used, with its range.
    run_text(
        "let E = param(\"E\", 1.0e6);\nlet m = elastic(#{ young: E, poisson: 0.3 });\n",
        &["--set", "E=nan"],
    )
    .expect(
        2,
        &["case.rhai:2:9: ", "`young` = NaN", "allowed (0, inf) Pa"],
    );
}

#[test]
fn bad_command_line_is_usage_error() {
    let o = mpmcd(&["--bogus", "x.rhai"]);
    assert_eq!(o.status.code(), Some(2));
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.starts_with("error: unexpected argument '--bogus'"), "{e}");
    let o = mpmcd(&["does/not/exist.rhai"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("cannot read script does/not/exist.rhai"));
}

// ---- errors inside callbacks and functions

#[test]
fn error_in_an_observer_points_into_the_closure() {
    run_case(
        "s.every(1.0e-4, |st| {\n    st.record(#{ f: \"x\" })\n});\ns.run_until(|st| st.step >= 2);",
        &[],
    )
    .expect(
        2,
        &["case.rhai:7:8: `f` must be a number, got string\n  in an `every` observer"],
    );
}

#[test]
fn error_in_a_wall_velocity_closure() {
    run_case(
        "top.velocity = |t| [0.0, -1.0 * missing(t)];\ns.run_until(|st| st.step >= 2);",
        &[],
    )
    .expect(
        2,
        &[
            "case.rhai:6:33: unknown function `missing`",
            "in the velocity closure of wall 1",
        ],
    );
    run_case(
        "top.velocity = |t| -1.0;\ns.run_until(|st| st.step >= 2);",
        &[],
    )
    .expect(
        2,
        &[
            "case.rhai:7:3: `velocity` must be an array [x, y] (m/s), got f64",
            "in the velocity closure of wall 1",
        ],
    );
}

#[test]
fn error_in_the_run_until_closure() {
    run_case("s.run_until(|st| st.steps >= 2);", &[]).expect(
        2,
        &[
            "case.rhai:6:21: Scene has no property `steps` (did you mean `step`?)",
            "in the run_until closure",
        ],
    );
    run_case("s.run_until(|st| 1);", &[]).expect(
        2,
        &["case.rhai:6:3: run_until's closure must return true or false, got i64"],
    );
}

#[test]
fn error_in_the_progress_closure() {
    run_case(
        "s.progress = |st| st.time / \"x\";\ns.run_until(|st| st.step >= 2);",
        &[],
    )
    .expect(2, &["case.rhai:6:", "in the progress closure"]);
}

#[test]
fn error_in_a_script_function_names_the_call() {
    run_case(
        "fn soft(E) {\n    elastic(#{ young: E, poisson: 0.6 })\n}\nlet m = soft(1.0e6);",
        &[],
    )
    .expect(
        2,
        &[
            "case.rhai:7:5: parameter `poisson` = 0.6 is out of range: allowed (-1, 0.5)",
            "in function `soft` called at ",
            "case.rhai:9:9",
        ],
    );
}

#[test]
fn scene_used_inside_its_own_run_is_an_error_not_a_panic() {
    // `s` is held by `s.run_until(…)` while the closure runs.
    run_case(
        "top.velocity = |t| { s.write_vtk(); [0.0, 0.0] };\ns.run_until(|st| st.step >= 2);",
        &[],
    )
    .expect(
        2,
        &[
            "case.rhai:7:3: a variable this closure uses is held by the call that runs the closure",
            "|st| st.write_vtk()",
            "in the velocity closure of wall 1",
        ],
    );
    // A closure that uses the variable its method is called on.
    run_case(
        "s.every(1.0e-4, |st| s.record(#{ t: st.time }));\ns.run_until(|st| st.step >= 2);",
        &[],
    )
    .expect(
        2,
        &["case.rhai:6:3: a closure given to `.every(…)` uses the variable that `.every(…)` is called on"],
    );
    run_case(
        "top.velocity = |t| [0.0, -0.1 - top.travel];\ns.run_until(|st| st.step >= 2);",
        &[],
    )
    .expect(
        2,
        &[
            "case.rhai:6:5: a closure given to `.velocity = …` uses the variable",
            "`let w = s.wall(1);`",
        ],
    );
    // The way out the message gives works.
    run_case(
        "let w = s.wall(1);\ntop.velocity = |t| [0.0, -0.1 - w.travel];\ns.run_until(|st| st.step >= 2);",
        &[],
    )
    .expect(0, &[]);
}

#[test]
fn run_until_inside_an_observer_is_refused() {
    run_case(
        "s.every(1.0e-4, |st| st.run_until(|q| q.step >= 5));\ns.run_until(|st| st.step >= 2);",
        &[],
    )
    .expect(
        2,
        &[
            "case.rhai:6:25: run_until cannot be called while the scene runs",
            "in an `every` observer",
        ],
    );
}

#[test]
fn second_unnamed_scene_is_refused() {
    // Several scenes are allowed (tests/runs/scenes.rs), but only one may be unnamed: it
    // writes into the output directory itself.
    run_case("let s2 = scene(#{ cell: 0.01, dt: 1.0e-4 });", &[]).expect(
        2,
        &["case.rhai:6:10: scene 2 needs a `name`: only one scene of a script may be unnamed"],
    );
}

#[test]
fn output_inside_a_callback_works() {
    // Observers may write output through their argument.
    let c = run_case(
        "s.every(1.0e-4, |st| st.write_vtk());\ns.run_until(|st| st.step >= 2);\nlet t = s.history(\"time\");",
        &[],
    );
    c.expect(0, &[]);
    assert!(c.out.join("particles.pvd").exists());
}

#[test]
fn history_of_an_unknown_column() {
    run_case(
        "s.every(1.0e-4, |st| st.record(#{ f: top.normal_force }));\ns.run_until(|st| st.step >= 1);\nlet x = s.history(\"force\");",
        &[],
    )
    .expect(2, &["case.rhai:8:11: ", "no history column `force`", "columns: step, time,"]);
}

// ---- run failures: exit 1, output stays valid

fn failing_run(catch: bool) -> Case {
    let run = "s.run_until(|st| st.step >= 50);";
    let run = if catch {
        format!("try {{ {run} }} catch (e) {{ print(\"caught\"); }}")
    } else {
        run.to_string()
    };
    run_text(
        &format!(
            r#"let mat = von_mises(#{{ young: 1.0e6, poisson: 0.3, yield_stress: 1.0e3 }});
let s = scene(#{{ cell: 0.01, dt: 1.0e-3, newton_max_iterations: 1, newton_tolerance: 1.0e-14 }});
s.add_disc(#{{ center: [0.0, 0.05], radius: 0.05, material: mat }});
s.add_wall(#{{ point: [0.0, 0.0], normal: [0.0, 1.0] }});
let top = s.add_wall(#{{ point: [0.0, 0.1], normal: [0.0, -1.0], velocity: [0.0, -5.0] }});
s.every(1.0e-3, |st| st.record(#{{ f: top.normal_force }}));
{run}
"#
        ),
        &[],
    )
}

fn output_is_valid(out: &Path) {
    let info = std::fs::read_to_string(out.join("run.ron")).unwrap();
    assert!(info.contains("Failed("), "{info}");
    assert!(out.join("particles.pvd").exists() || !out.join("particles").exists());
}

#[test]
fn run_failure_exits_1() {
    let c = failing_run(false);
    c.expect(1, &["Newton did not converge"]);
    output_is_valid(&c.out);
}

#[test]
fn run_failure_caught_by_the_script_still_exits_1() {
    let c = failing_run(true);
    c.expect(1, &["Newton did not converge"]);
    assert!(c.stdout().contains("caught"));
    output_is_valid(&c.out);
}

#[test]
fn plan_mode_prints_the_plan_at_the_first_output() {
    let c = run_case(
        "s.write_vtk();\ns.run_until(|st| st.step >= 2);",
        &["--plan"],
    );
    c.expect(0, &[]);
    assert!(c.stdout().contains("material points"), "{}", c.stdout());
    assert!(!c.out.exists(), "--plan writes nothing");
}

#[test]
fn body_contact_spacing_must_be_whole_quarter_cells() {
    for bad in ["0.3", "0.0", "3.0"] {
        run_text(
            &format!("let s = scene(#{{ cell: 0.01, dt: 1e-5, body_contact_spacing: {bad} }});"),
            &[],
        )
        .expect(
            2,
            &[
                "case.rhai:1:9: parameter `body_contact_spacing` = ",
                "allowed 0.25, 0.5, … or 2 cells (a whole number of quarter cells)",
            ],
        );
    }
    run_text(
        "let s = scene(#{ cell: 0.01, dt: 1e-5, body_contact_spacing: 0.5 });",
        &[],
    )
    .expect(0, &[]);
}

#[test]
fn contact_solver_must_be_one_of_the_methods() {
    for bad in ["\"gauss\"", "1", "\"Newton\""] {
        run_text(
            &format!("let s = scene(#{{ cell: 0.01, dt: 1e-5, contact_solver: {bad} }});"),
            &[],
        )
        .expect(
            2,
            &["case.rhai:1:9: `contact_solver` must be \"nlgs\", \"newton\", \"auto\" or \"mprgp\""],
        );
    }
    for good in ["nlgs", "newton", "auto", "mprgp"] {
        run_text(
            &format!("let s = scene(#{{ cell: 0.01, dt: 1e-5, contact_solver: \"{good}\" }});"),
            &[],
        )
        .expect(0, &[]);
    }
}
