//! Runs of the binary: one and two threads give identical histories, and the
//! `contacts.pvd` output holds the contact points.

use crate::common::mpmcd;
use std::path::Path;

// ---------------------------------------------------------------------------------------
// d. Thread-count independence, and the contacts output

/// history.csv with the wall-clock column removed.
fn history_without_wall_time(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let iw = header.iter().position(|c| *c == "wall_s").unwrap();
    let keep = |l: &str| -> String {
        l.split(',')
            .enumerate()
            .filter(|(i, _)| *i != iw)
            .map(|(_, v)| v)
            .collect::<Vec<_>>()
            .join(",")
    };
    std::iter::once(keep(&header.join(",")))
        .chain(lines.map(keep))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Four discs in a box with gravity, a moving lid and friction everywhere: every stage
/// (wall and body contacts, Coulomb NLGS) runs, on four bodies in parallel.
const MULTI_DISC: &str = r#"
let mat = elastic(#{ young: 1.0e6, poisson: 0.3, density: 1000.0 });
let s = scene(#{ cell: 1.0e-3, dt: 1.0e-4, flip: 0.0, gravity: [0.0, -9.81], friction: 0.3 });
s.add_disc(#{ center: [0.005, 0.005], radius: 0.005, material: mat });
s.add_disc(#{ center: [0.0152, 0.0051], radius: 0.005, material: mat, velocity: [-0.2, 0.0] });
s.add_disc(#{ center: [0.0049, 0.0152], radius: 0.005, material: mat, velocity: [0.0, -0.3] });
s.add_disc(#{ center: [0.0153, 0.0153], radius: 0.005, material: mat, velocity: [-0.1, -0.1] });
s.add_wall(#{ point: [0.0, 0.0], normal: [0.0, 1.0], friction: 0.5 });
s.add_wall(#{ point: [0.0, 0.0], normal: [1.0, 0.0] });
s.add_wall(#{ point: [0.0205, 0.0], normal: [-1.0, 0.0], friction: 0.2 });
let lid = s.add_wall(#{ point: [0.0, 0.0206], normal: [0.0, -1.0] });
lid.velocity = [0.0, -0.05];
s.every(1.0e-4, |st| st.record(#{
    lid: lid.normal_force,
    ke: st.kinetic_energy,
    contact_force: st.contact_force,
    px: st.momentum[0],
    py: st.momentum[1],
    a: st.body(0).center[0],
    b: st.body(3).center[1],
}));
s.run_until(|st| st.step >= 60);
"#;

#[test]
fn one_and_two_threads_give_identical_histories() {
    let dir = tempfile::tempdir().unwrap();
    let script = dir.path().join("multi.rhai");
    std::fs::write(&script, MULTI_DISC).unwrap();
    let mut runs = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("out{threads}"));
        let o = mpmcd(&[
            script.to_str().unwrap(),
            "--quiet",
            "--threads",
            threads,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        runs.push(history_without_wall_time(&out));
    }
    // The run did something: contact iterations were recorded.
    assert!(runs[0].lines().count() > 50);
    // Byte for byte: bodies are processed in parallel but every reduction and the NLGS
    // sweep run in a fixed order, so the thread count must not change a single bit.
    assert_eq!(
        runs[0], runs[1],
        "history.csv differs between 1 and 2 threads"
    );
}

#[test]
fn contacts_pvd_holds_the_contact_points() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("two");
    // Coarse and short: 12 cells across, snapshot every 2 steps around the impact.
    let o = mpmcd(&[
        "scripts/two_discs.rhai",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "cells=12",
        "--set",
        "dt=2e-5",
        "--set",
        "t_end=2.5e-3",
        "--set",
        "vtk_every=4e-5",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let pvd = std::fs::read_to_string(out.join("contacts.pvd")).unwrap();
    let entries = mpmcd::io::vtk::parse_pvd(&pvd).unwrap();
    let particles = std::fs::read_to_string(out.join("particles.pvd")).unwrap();
    assert_eq!(
        entries.len(),
        mpmcd::io::vtk::parse_pvd(&particles).unwrap().len(),
        "one contact frame per snapshot"
    );
    let mut with_contacts = 0;
    for e in &entries {
        let data = mpmcd::io::vtk::read_vtu(out.join(&e.file)).unwrap();
        let n = data.points.len();
        if n == 0 {
            continue;
        }
        with_contacts += 1;
        let fnorm = data.point_array("normal_force").unwrap();
        let bodies = data.point_array("bodies").unwrap();
        let normal = data.point_array("normal").unwrap();
        for i in 0..n {
            // Only contacts that carry a force are written, between the two discs (markers
            // of either disc on the other's boundary).
            assert!(fnorm.tuple(i)[0] > 0.0);
            let pair = bodies.tuple(i);
            assert!(pair == [0.0, 1.0] || pair == [1.0, 0.0], "bodies {pair:?}");
            // Head-on along x: the normal from partner a to body b points along ±x.
            let sign = if pair[0] == 0.0 { 1.0 } else { -1.0 };
            assert!(
                sign * normal.tuple(i)[0] > 0.9,
                "normal {:?}",
                normal.tuple(i)
            );
            // Contact points are boundary markers within the gap window (0.1 cell plus
            // two steps of approach) of the other disc, here around the plane x = 0 where
            // the discs meet; the contact patch is a few cells wide (|y| < 4 cells).
            let (cell, p) = (0.06 / 12.0, data.points[i]);
            assert!(
                p[0].abs() <= 2.0 * cell + 1e-9 && p[1].abs() < 4.0 * cell,
                "contact at {p:?}"
            );
        }
    }
    assert!(with_contacts >= 3, "{with_contacts} frames with contacts");

    // force_chains.pvd: one frame per snapshot; while the discs touch, exactly one line,
    // between the two disc centres (head-on along x: the centres start at ∓(R + gap/2),
    // R = 30 mm, and move by at most 2.5 mm in the run, on y = 0), carrying the sum of that
    // frame's contact normal forces. Both files hold Float32: the sums agree to ~1e-6.
    let chains = std::fs::read_to_string(out.join("force_chains.pvd")).unwrap();
    let chain_entries = mpmcd::io::vtk::parse_pvd(&chains).unwrap();
    assert_eq!(
        chain_entries.len(),
        entries.len(),
        "one chain frame per snapshot"
    );
    let mut lines = 0;
    for (e, ce) in entries.iter().zip(&chain_entries) {
        let contacts = mpmcd::io::vtk::read_vtu(out.join(&e.file)).unwrap();
        let chain = mpmcd::io::vtk::read_vtu(out.join(&ce.file)).unwrap();
        if contacts.points.is_empty() {
            assert!(chain.cell_types.is_empty(), "a chain without contacts");
            continue;
        }
        assert_eq!(chain.cell_types, vec![3], "one VTK_LINE for the one pair");
        lines += 1;
        assert_eq!(chain.cell_array("bodies").unwrap().tuple(0), &[0.0, 1.0]);
        let sum: f64 = contacts
            .point_array("normal_force")
            .unwrap()
            .values
            .iter()
            .sum();
        let fn_chain = chain.cell_array("normal_force").unwrap().tuple(0)[0];
        assert!(
            (fn_chain / sum - 1.0).abs() < 1e-5,
            "chain {fn_chain} N/m, contacts {sum}"
        );
        let count = chain.cell_array("contacts").unwrap().tuple(0)[0];
        assert_eq!(count as usize, contacts.points.len());
        let (a, b) = (chain.points[0], chain.points[1]);
        for (end, sign) in [(a, -1.0), (b, 1.0)] {
            let x = sign * end[0];
            assert!(
                x > 0.027 && x < 0.034 && end[1].abs() < 1e-3,
                "ends {a:?} {b:?}"
            );
        }
    }
    assert_eq!(lines, with_contacts);
}
