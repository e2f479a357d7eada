//! docs/scripting.md stays true: every ```rhai block runs through the CLI (```rhai no_run
//! blocks run with `--plan`, which builds the scene but does not step; ```rhai fails blocks
//! must exit with status 2), and every registered function, property and map key of the
//! scripting API is documented.

use std::path::{Path, PathBuf};
use std::process::Command;

const DOC: &str = "docs/scripting.md";

struct Block {
    /// Line of the opening fence (1-based).
    line: usize,
    mode: String,
    code: String,
}

fn blocks(text: &str) -> Vec<Block> {
    let mut out = Vec::new();
    let mut cur: Option<Block> = None;
    for (i, l) in text.lines().enumerate() {
        let t = l.trim_start();
        match cur.as_mut() {
            None => {
                if let Some(info) = t.strip_prefix("```rhai") {
                    cur = Some(Block {
                        line: i + 1,
                        mode: info.trim().to_string(),
                        code: String::new(),
                    });
                }
            }
            Some(b) => {
                if t.starts_with("```") {
                    out.push(cur.take().unwrap());
                } else {
                    b.code.push_str(l);
                    b.code.push('\n');
                }
            }
        }
    }
    assert!(cur.is_none(), "{DOC}: unclosed ```rhai block");
    out
}

fn doc_text() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(DOC)).unwrap()
}

#[test]
fn every_rhai_block_runs() {
    let text = doc_text();
    let bs = blocks(&text);
    assert!(bs.len() >= 8, "only {} blocks found", bs.len());
    let mut failures = Vec::new();
    for b in &bs {
        let dir = tempfile::tempdir().unwrap();
        let script: PathBuf = dir
            .path()
            .join(format!("scripting_md_line_{}.rhai", b.line));
        std::fs::write(&script, &b.code).unwrap();
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_mpmcd"));
        cmd.arg(&script)
            .arg("--quiet")
            .arg("--out")
            .arg(dir.path().join("out"));
        let expected = match b.mode.as_str() {
            "" => 0,
            "no_run" => {
                cmd.arg("--plan");
                0
            }
            "fails" => 2,
            other => panic!("{DOC}:{}: unknown block mode `rhai {other}`", b.line),
        };
        let o = cmd.output().unwrap();
        let code = o.status.code();
        let err = String::from_utf8_lossy(&o.stderr);
        if code != Some(expected) || err.contains("panicked") || err.contains("internal error") {
            failures.push(format!(
                "{DOC}:{} (rhai {}): exit {:?}, expected {expected}\n{err}",
                b.line, b.mode, code
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Whether the document names `name` in code: `name…`, `.name…` or `….name`.
fn documented(doc: &str, name: &str) -> bool {
    doc.contains(&format!("`{name}`"))
        || doc.contains(&format!("`{name}("))
        || doc.contains(&format!("`.{name}"))
        || doc.contains(&format!(".{name}(#{{"))
        || doc.contains(&format!("s.{name}("))
}

#[test]
fn every_api_function_and_property_is_documented() {
    let doc = doc_text();
    let mut missing = Vec::new();
    for sig in mpmcd::script::api_signatures(false) {
        let name = &sig[..sig.find('(').unwrap_or(sig.len())];
        let name = name
            .strip_prefix("get$")
            .or_else(|| name.strip_prefix("set$"))
            .unwrap_or(name);
        if !documented(&doc, name) {
            missing.push(sig.clone());
        }
    }
    missing.sort();
    missing.dedup();
    assert!(
        missing.is_empty(),
        "not documented in {DOC}:\n{}",
        missing.join("\n")
    );
}

/// The allowed keys an unknown-key error lists for the map of `call`.
fn allowed_keys(call: &str) -> Vec<String> {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("keys.rhai");
    std::fs::write(
        &script,
        format!(
            "let mat = elastic(#{{ young: 1.0e6, poisson: 0.3 }});\n\
             let s = scene(#{{ cell: 0.01, dt: 1.0e-4 }});\n\
             {call};\n"
        ),
    )
    .unwrap();
    let opts = mpmcd::script::RunOptions {
        script,
        sets: Vec::new(),
        out: Some(dir.path().join("out")),
        force: false,
        plan_only: false,
        limits: mpmcd::script::Limits::default(),
        threads: 1,
    };
    let r = mpmcd::script::run(
        opts,
        Box::new(|_| {}),
        std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    );
    let e = r.err().unwrap_or_else(|| panic!("{call}: no error"));
    let msg = e.message();
    let list = msg
        .split("allowed keys: ")
        .nth(1)
        .unwrap_or_else(|| panic!("{call}: {msg}"));
    list.split(", ").map(|k| k.trim().to_string()).collect()
}

#[test]
fn every_map_key_is_documented() {
    let doc = doc_text();
    let mut missing = Vec::new();
    for call in [
        "elastic(#{ zzz: 1 })",
        "von_mises(#{ zzz: 1 })",
        "scene(#{ zzz: 1 })",
        "s.add_disc(#{ zzz: 1 })",
        "s.add_wall(#{ zzz: 1 })",
        "s.plot(#{ zzz: 1 })",
        "s.plot(#{ file: \"a.png\", series: [#{ zzz: 1 }] })",
        "s.plot_packing(#{ zzz: 1 })",
    ] {
        let keys = allowed_keys(call);
        assert!(!keys.is_empty(), "{call}");
        for k in keys {
            if !doc.contains(&format!("`{k}`")) {
                missing.push(format!("{k} (of {call})"));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "keys not documented in {DOC}: {}",
        missing.join(", ")
    );
}
