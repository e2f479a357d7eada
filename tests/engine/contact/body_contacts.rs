//! Body–body contact between discs: two free discs colliding (momentum,
//! interpenetration, onset), a resting column of discs, and one-way against two-way
//! marker pairing (`body_contact`).

use crate::common::mpmcd;
use mpmcd::analysis::measure::{body_contact_force, boundary_gap};
use mpmcd::body::{signed_distance, Body};
use mpmcd::contact::BodyPairing;
use mpmcd::math::Vec2;
use mpmcd::{Scene, SolverSettings};

use super::{elastic, G};

// ---------------------------------------------------------------------------------------
// a. Two free discs colliding

/// Smallest signed distance of the material points of `a` to the boundary of `b` (m).
fn points_depth(a: &Body, b: &Body) -> f64 {
    a.points
        .position
        .iter()
        .filter_map(|x| signed_distance(&b.surface, x, f64::INFINITY))
        .map(|(d, _)| d)
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn two_free_discs_conserve_momentum_and_do_not_interpenetrate() {
    // D = 60 mm discs, 16 cells across; A at +1 m/s, B at −0.5 m/s (total momentum
    // non-zero, so a relative error is meaningful); boundaries 0.5 cell apart.
    let (d, cells) = (0.06, 16.0);
    let cell = d / cells;
    let settings = SolverSettings {
        dt: 1e-5,
        flip: 0.0,
        ..Default::default()
    };
    let mut s = Scene::new(cell, settings).unwrap();
    let m = s.add_material(elastic());
    let r = d / 2.0;
    s.add_disc(Vec2::new(0.0, 0.0), r, m, Vec2::new(1.0, 0.0))
        .unwrap();
    s.add_disc(Vec2::new(d + 0.5 * cell, 0.0), r, m, Vec2::new(-0.5, 0.0))
        .unwrap();
    assert!(s.plan().body_contact && !s.plan().walls && !s.plan().friction);
    let p0 = s.momentum();
    let ke0 = s.kinetic_energy();
    let mut onset: Option<(u64, f64)> = None;
    let (mut worst_p, mut worst_marker, mut worst_point) = (0.0f64, f64::INFINITY, f64::INFINITY);
    let (mut nlgs, mut contact_steps, mut last_contact) = (0usize, 0usize, 0u64);
    for _ in 0..450 {
        // Geometric gap between the boundary polylines at the start of the step: the state
        // the contact detection of this step sees.
        let gap = boundary_gap(&s.bodies[0], &s.bodies[1]);
        let rep = s.step().unwrap();
        assert!(
            rep.contact.converged,
            "NLGS converged at step {}",
            s.step_count
        );
        if body_contact_force(&s) > 0.0 {
            onset.get_or_insert((s.step_count, gap));
            nlgs += rep.contact_iterations;
            contact_steps += 1;
            last_contact = s.step_count;
        }
        worst_p = worst_p.max((s.momentum() - p0).norm() / p0.norm());
        worst_marker = worst_marker.min(boundary_gap(&s.bodies[0], &s.bodies[1]));
        worst_point = worst_point
            .min(points_depth(&s.bodies[0], &s.bodies[1]))
            .min(points_depth(&s.bodies[1], &s.bodies[0]));
    }
    let (onset_step, onset_gap) = onset.expect("the discs collide");
    let (va, vb) = (
        s.bodies[0].momentum().x / s.bodies[0].mass(),
        s.bodies[1].momentum().x / s.bodies[1].mass(),
    );
    eprintln!(
        "two discs: |Δp|/|p0| ≤ {worst_p:.2e}; onset at step {onset_step}, boundary gap \
         {:.3e} cell; deepest marker overlap {:.4} cell, deepest point {:.3} cell outside; \
         contact steps {contact_steps}, NLGS iterations/step {:.2}; KE {ke0:.4} → {:.4} J/m; \
         v_A {va:.4}, v_B {vb:.4} m/s",
        onset_gap / cell,
        -worst_marker / cell,
        worst_point / cell,
        nlgs as f64 / contact_steps as f64,
        s.kinetic_energy()
    );
    // Momentum: internal forces sum to zero (Σ_I ∇N_I = 0), contact impulses act in equal
    // and opposite pairs at shared nodes and the transfers preserve Σ m v exactly; only
    // round-off of the sparse solves remains (~1e-16 per step over 450 steps).
    assert!(worst_p < 1e-10, "momentum drift {worst_p:e}");
    // The contact switches on when the boundaries touch (the gap is measured between the
    // boundaries, not from the spline supports, which overlap ~3.5 cells earlier); the
    // boundaries approach by 1.5 m/s × 10 µs = 0.004 cell per step, so onset within
    // 0.25 cell of touching tests the detection, not the step size.
    assert!(
        onset_gap.abs() < 0.25 * cell,
        "contact starts at a boundary gap of {} cell",
        onset_gap / cell
    );
    // No interpenetration beyond 0.1 cell: neither boundary marker nor material point
    // of one disc gets deeper than 0.1 cell inside the other's boundary.
    assert!(
        worst_marker > -0.1 * cell,
        "boundary overlap {} cell",
        -worst_marker / cell
    );
    assert!(
        worst_point > -0.1 * cell,
        "material point {} cell inside the other disc",
        -worst_point / cell
    );
    // The collision is over and the discs separate: it happened, and the impact law
    // (inelastic at the nodes) with PIC transfer cannot create kinetic energy.
    assert!(last_contact < s.step_count, "contact has ended");
    assert!(vb > va, "the discs separate: v_A = {va}, v_B = {vb}");
    assert!(s.kinetic_energy() <= ke0, "no kinetic energy is created");
}

// ---------------------------------------------------------------------------------------
// c. A resting column of discs

#[test]
fn disc_column_bottom_wall_carries_the_weight() {
    disc_column(BodyPairing::OneWay);
}

/// With both discs of each pair carrying markers the column must rest as well: the
/// deep-overlap variant of two-way pairing pumped it (KE 2.7e-3 → 9.4e-3 J/m).
#[test]
fn disc_column_rests_with_two_way_body_contacts() {
    disc_column(BodyPairing::TwoWay);
}

fn disc_column(pairing: BodyPairing) {
    // Five discs D = 20 mm (8 cells across) stacked on a bottom wall, between two
    // frictionless side walls that touch them (a free column of frictionless discs
    // topples). Gravity is switched on at t = 0 with the discs just touching.
    // contact_slop = 0.01 cell: with node-based contact (before contacts moved to the
    // boundary markers) the disc–disc overlaps the contact nodes could not remove were
    // ~0.005 cell here; with the default slop (0.001) they were pushed out every step and
    // the column was pumped up instead of settling (KE 0.3 → 0.5 J/m from 0.1 to 0.2 s,
    // F/W = 0.69 on average).
    let (d, cells) = (0.02, 8.0);
    let cell = d / cells;
    let mut settings = SolverSettings {
        dt: 2e-4,
        flip: 0.0,
        ..Default::default()
    };
    settings.contact.slop_cells = 0.01;
    settings.contact.pairing = pairing;
    let mut s = Scene::new(cell, settings).unwrap();
    let m = s.add_material(elastic());
    for k in 0..5 {
        s.add_disc(
            Vec2::new(0.0, d / 2.0 + k as f64 * d),
            d / 2.0,
            m,
            Vec2::zeros(),
        )
        .unwrap();
    }
    s.add_wall(Vec2::zeros(), Vec2::new(0.0, 1.0), 0.0).unwrap();
    s.add_wall(Vec2::new(-d / 2.0, 0.0), Vec2::new(1.0, 0.0), 0.0)
        .unwrap();
    s.add_wall(Vec2::new(d / 2.0, 0.0), Vec2::new(-1.0, 0.0), 0.0)
        .unwrap();
    s.gravity = Vec2::new(0.0, -G);
    let weight: f64 = s.bodies.iter().map(|b| b.mass() * G).sum();
    let (mut fsum, mut n, mut nlgs) = (0.0, 0usize, 0usize);
    let (mut ke_mid, mut ke_end) = (0.0f64, 0.0f64);
    let steps = 2000; // 0.4 s
    for k in 0..steps {
        let rep = s.step().unwrap();
        assert!(rep.contact.converged, "NLGS converged at step {k}");
        nlgs += rep.contact_iterations;
        if k >= steps / 2 {
            fsum += s.walls[0].normal_force();
            n += 1;
        }
        // Largest kinetic energy over 0.01 s windows at 0.2 s and at the end.
        if (steps / 2..steps / 2 + 50).contains(&k) {
            ke_mid = ke_mid.max(s.kinetic_energy());
        }
        if k >= steps - 50 {
            ke_end = ke_end.max(s.kinetic_energy());
        }
    }
    let f = fsum / n as f64;
    eprintln!(
        "disc column ({pairing:?}): mean bottom force / weight over 0.2–0.4 s = {:.6} (weight {weight:.4} N/m), \
         KE {ke_mid:.2e} J/m at 0.2 s, {ke_end:.2e} J/m at 0.4 s, NLGS iterations/step {:.1}",
        f / weight,
        nlgs as f64 / steps as f64
    );
    // Settling: the column rings on its contact compliance (period T ≈ 0.04 s) after
    // the sudden start; PIC damps it, so its kinetic energy must fall from 0.2 s to 0.4 s,
    // and at 0.4 s the ringing must move the discs by less than 0.01 cell: velocity
    // amplitude below 0.01·cell·2π/T, KE below ½ M that². (With node-based contact and
    // the default slop the column was pumped up, KE 0.3 → 0.5 J/m; marker-based contact
    // keeps it near 1e-5 J/m. The run was 0.2 s long until the ghost penalty: with it
    // the two-way column rings longer, KE 2.8e-5 J/m at 0.2 s against 6e-6 without.)
    let mass: f64 = s.bodies.iter().map(|b| b.mass()).sum();
    let v_rest = 0.01 * cell * 2.0 * std::f64::consts::PI / 0.04;
    let ke_rest = 0.5 * mass * v_rest * v_rest;
    assert!(
        ke_end < ke_mid && ke_end < ke_rest,
        "the column does not settle: KE {ke_mid:e} → {ke_end:e} J/m (at rest below {ke_rest:e})"
    );
    // The mean wall force over 0.2–0.4 s (5 ringing periods) is the weight plus the
    // change of the column's momentum over the window divided by its length, so it
    // tests that the column is at rest on the wall on average; 0.5% as asked.
    assert!(
        (f / weight - 1.0).abs() < 5e-3,
        "bottom wall {f} N/m, weight {weight} N/m"
    );
}

// ---------------------------------------------------------------------------------------
// e. Body-contact pairing (`body_contact`)

/// Two discs of radii 10 and 6 mm whose boundaries are 0.05 cell apart, approaching: the
/// contacts of the first step, for a pairing.
fn contacts_of_unequal_pair(pairing: BodyPairing) -> Vec<mpmcd::contact::Contact> {
    let cell = 1e-3;
    let mut settings = SolverSettings {
        dt: 1e-5,
        flip: 0.0,
        ..Default::default()
    };
    settings.contact.pairing = pairing;
    let mut s = Scene::new(cell, settings).unwrap();
    let m = s.add_material(elastic());
    let (ra, rb) = (0.010, 0.006);
    s.add_disc(Vec2::zeros(), ra, m, Vec2::new(0.5, 0.0))
        .unwrap();
    s.add_disc(
        Vec2::new(ra + rb + 0.05 * cell, 0.0),
        rb,
        m,
        Vec2::new(-0.5, 0.0),
    )
    .unwrap();
    s.step().unwrap();
    s.contacts.clone()
}

#[test]
fn one_way_pairing_puts_markers_on_the_smaller_body_only_and_two_way_on_both() {
    let one = contacts_of_unequal_pair(BodyPairing::OneWay);
    let two = contacts_of_unequal_pair(BodyPairing::TwoWay);
    // Body 1 is the smaller disc: one way, every contact is a marker of body 1 on body 0.
    assert!(!one.is_empty());
    assert!(one
        .iter()
        .all(|c| c.b == 1 && c.a == mpmcd::contact::Partner::Body { body: 0 }));
    // Two way adds markers of the larger disc on the smaller one's boundary; the smaller
    // body's set is the same candidates (same geometry in the first step).
    let small = two.iter().filter(|c| c.b == 1).count();
    let large = two.iter().filter(|c| c.b == 0).count();
    assert_eq!(small, one.len(), "two way keeps the one-way contacts");
    assert!(large > 0, "two way: no marker of the larger body");
    assert!(two
        .iter()
        .filter(|c| c.b == 0)
        .all(|c| c.a == mpmcd::contact::Partner::Body { body: 1 }));
}

#[test]
fn body_contact_key_selects_the_pairing_and_rejects_other_names() {
    let dir = tempfile::tempdir().unwrap();
    let script = |pairing: &str| {
        format!(
            r#"
let mat = elastic(#{{ young: 1.0e6, poisson: 0.3, density: 1000.0 }});
let s = scene(#{{ cell: 1.0e-3, dt: 1.0e-5, flip: 0.0, body_contact: "{pairing}" }});
s.add_disc(#{{ center: [0.0, 0.0], radius: 0.010, material: mat, velocity: [0.5, 0.0] }});
s.add_disc(#{{ center: [0.01605, 0.0], radius: 0.006, material: mat, velocity: [-0.5, 0.0] }});
s.every(1.0e-5, |st| st.record(#{{ contact_force: st.contact_force }}));
s.run_until(|st| st.time >= 5.0e-5);
"#
        )
    };
    for (name, ok) in [("one_way", true), ("two_way", true), ("sideways", false)] {
        let path = dir.path().join(format!("{name}.rhai"));
        std::fs::write(&path, script(name)).unwrap();
        let out = dir.path().join(name);
        let o = mpmcd(&[path.to_str().unwrap(), "--out", out.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&o.stderr);
        if ok {
            assert!(o.status.success(), "{name}: {err}");
        } else {
            assert_eq!(o.status.code(), Some(2), "{name}: {err}");
            assert!(
                err.contains("body_contact")
                    && err.contains("\"one_way\"")
                    && err.contains("\"two_way\""),
                "{name}: the message names the key and the allowed values: {err}"
            );
        }
    }
}
