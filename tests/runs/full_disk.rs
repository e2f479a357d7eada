//! An output directory on a full disk: the run fails (exit status 1) with a message that
//! names the file and says that the disk is full, every file written before stays
//! complete and readable, and once there is space again `--resume` continues the run to
//! the history of a run that never failed. The full disk is simulated inside the
//! process (`mpmcd::io::atomic::full_disk`: writes below one directory fail with ENOSPC
//! once a byte budget is spent), since mounting a small file system needs root.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use mpmcd::io::atomic::{full_disk, TEMP_MARKER};
use mpmcd::script::{Limits, RunOptions, ScriptError};

/// A disc falling on a wall, a VTK frame (and so a checkpoint) every 2 steps, a history
/// row every step, 20 steps.
const SCRIPT: &str = r#"let mat = elastic(#{ young: 1.0e6, poisson: 0.3 });
let s = scene(#{ cell: 0.01, dt: 1.0e-4 });
s.add_disc(#{ center: [0.0, 0.06], radius: 0.05, material: mat, velocity: [0.0, -0.5] });
s.add_wall(#{ point: [0.0, 0.0], normal: [0.0, 1.0] });
s.every(1.0e-4, |st| st.record(#{ stress_yy: st.mean_stress_yy }));
s.every(2.0e-4, |st| st.write_vtk());
s.run_until(|st| st.step >= 20);
s.write_vtk();
"#;

fn options(script: &Path, out: &Path, sets: Vec<(String, String)>) -> RunOptions {
    RunOptions {
        script: script.to_path_buf(),
        sets,
        out: Some(out.to_path_buf()),
        force: false,
        plan_only: false,
        limits: Limits::default(),
        threads: 1,
    }
}

fn run(opts: RunOptions) -> Result<mpmcd::script::Outcome, ScriptError> {
    mpmcd::script::run(opts, Box::new(|_| {}), Arc::new(AtomicBool::new(false)))
}

/// Every file below `dir`, recursively.
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(files(&p));
        } else {
            out.push(p);
        }
    }
    out
}

fn bytes_below(dir: &Path) -> u64 {
    files(dir)
        .iter()
        .map(|p| std::fs::metadata(p).unwrap().len())
        .sum()
}

/// What a run leaves must be readable whole: run.ron and run.json, history.csv, every
/// `.pvd` and every frame it lists, the checkpoint; no temporary file is left.
fn all_readable(out: &Path) {
    for p in files(out) {
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        assert!(
            !name.contains(TEMP_MARKER),
            "temporary file left: {}",
            p.display()
        );
    }
    let info = mpmcd::io::RunInfo::read(out).unwrap();
    let json: mpmcd::io::RunInfo =
        serde_json::from_str(&std::fs::read_to_string(out.join("run.json")).unwrap()).unwrap();
    assert_eq!(json.script_hash, info.script_hash);
    if out.join("history.csv").exists() {
        mpmcd::io::History::load(out.join("history.csv")).unwrap();
    }
    for series in ["particles", "outlines", "walls"] {
        let pvd = out.join(format!("{series}.pvd"));
        if !pvd.exists() {
            continue;
        }
        let entries = mpmcd::io::vtk::parse_pvd(&std::fs::read_to_string(&pvd).unwrap()).unwrap();
        for e in entries {
            mpmcd::io::vtk::read_vtu(out.join(&e.file))
                .unwrap_or_else(|err| panic!("{}: {err}", e.file));
        }
    }
    let ck = mpmcd::checkpoint::latest_path(out);
    if ck.exists() {
        mpmcd::checkpoint::read(&ck).unwrap();
    }
}

#[test]
fn a_full_disk_fails_the_run_cleanly_and_resume_continues_it() {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("case.rhai");
    std::fs::write(&script, SCRIPT).unwrap();

    // The run on a disk with room: what it leaves is less than what it writes (files
    // are rewritten), so half of it runs out before the end.
    let reference = dir.path().join("reference");
    run(options(&script, &reference, Vec::new())).unwrap();
    let budget = bytes_below(&reference) / 2;

    let out = dir.path().join("full");
    full_disk::simulate(&out, budget);
    let result = run(options(&script, &out, Vec::new()));
    full_disk::end(&out);
    let err = result.expect_err("the disk filled up");
    let msg = err.message().to_string();
    assert!(matches!(err, ScriptError::Run(_)), "a run failure: {err:?}");
    assert_eq!(err.exit_code(), 1);
    assert!(
        msg.starts_with(&format!("writing the output failed: {}", out.display())),
        "names the file: {msg}"
    );
    assert!(
        msg.contains("no space left on device (os error 28): the disk is full"),
        "{msg}"
    );
    all_readable(&out);

    // With space again, --resume continues from the last checkpoint, which the message
    // proposes, to the history of the run that never failed.
    assert!(
        msg.contains(&format!("mpmcd --resume {}", out.display())),
        "{msg}"
    );
    let plan = mpmcd::checkpoint::plan_resume(&out).unwrap();
    let resumed = mpmcd::script::resume(
        options(&plan.script, &out, plan.sets),
        Box::new(|_| {}),
        Arc::new(AtomicBool::new(false)),
    );
    assert!(resumed.is_ok(), "{:?}", resumed.err());
    all_readable(&out);
    let history = |d: &Path| {
        crate::common::without_wall_clock(&std::fs::read_to_string(d.join("history.csv")).unwrap())
    };
    assert_eq!(history(&out), history(&reference));
    assert_eq!(
        mpmcd::io::RunInfo::read(&out).unwrap().status,
        mpmcd::io::RunStatus::Finished
    );
}

/// A full disk before the first step (the output directory's first files) is a run
/// failure too, not a script error, and names the file.
#[test]
fn a_full_disk_at_the_start_is_a_run_failure() {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("case.rhai");
    std::fs::write(&script, SCRIPT).unwrap();
    let out = dir.path().join("full");
    full_disk::simulate(&out, 0);
    let result = run(options(&script, &out, Vec::new()));
    full_disk::end(&out);
    let err = result.expect_err("nothing fits");
    assert_eq!(err.exit_code(), 1, "{err:?}");
    assert!(
        err.message()
            .contains("script.rhai: no space left on device"),
        "{}",
        err.message()
    );
}
