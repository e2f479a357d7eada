//! The default build needs no system library beyond a C toolchain: no crate of the
//! default dependency graph (normal and build dependencies, every target platform) is a
//! `*-sys` binding to a system library.

use std::process::Command;

/// `*-sys` crates that bind no system library, so they are allowed:
/// - `windows-sys`: Windows API declarations, linked through the import libraries that
///   the `windows-targets` crates ship; nothing to install.
/// - `js-sys`, `web-sys`: wasm-bindgen's JavaScript/Web API bindings (wasm targets only),
///   no native library at all.
/// - `linux-raw-sys`: Linux system call numbers and types for rustix, plain Rust.
const ALLOWED_SYS: &[&str] = &["windows-sys", "js-sys", "web-sys", "linux-raw-sys"];

/// The package names of the default dependency graph, from `cargo tree`.
fn default_graph() -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "tree",
            "--locked",
            "--edges",
            "normal,build",
            "--target",
            "all",
            "--prefix",
            "none",
            "--format",
            "{p}",
        ])
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut names: Vec<String> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect();
    names.sort();
    names.dedup();
    names
}

#[test]
fn no_sys_crate_needs_a_system_library() {
    let names = default_graph();
    // The graph was read: it holds the crates this package is built on.
    for must in ["mpmcd", "vtkio", "plotters", "flate2"] {
        assert!(names.iter().any(|n| n == must), "{must} missing: {names:?}");
    }
    let bad: Vec<&String> = names
        .iter()
        .filter(|n| n.ends_with("-sys") && !ALLOWED_SYS.contains(&n.as_str()))
        .collect();
    assert!(
        bad.is_empty(),
        "the default build depends on `*-sys` crates that need a system library: {bad:?} \
         (see `cargo tree -e features -i NAME` for what pulls them in)"
    );
    // Font rendering goes through the embedded font, not the system's font libraries.
    for gone in [
        "font-kit",
        "yeslogic-fontconfig-sys",
        "freetype-sys",
        "xz2",
        "lzma-sys",
    ] {
        assert!(
            !names.iter().any(|n| n == gone),
            "{gone} is back in the default graph"
        );
    }
}
