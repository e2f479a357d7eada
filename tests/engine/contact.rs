//! Contact between deformable particles (issue 4): body–body contact of two free discs
//! (momentum, interpenetration, onset), frictionless and Coulomb contact on an incline,
//! a resting column of discs, thread-count independence, and the `contacts.pvd` output.
//! Every tolerance is derived in a comment next to its assert; none is an output of the
//! code itself.

use crate::common::mpmcd;
use std::path::Path;

use crate::common;
use common::block;

use mpmcd::analysis::measure::{body_contact_force, boundary_gap};
use mpmcd::body::{signed_distance, Body};
use mpmcd::contact::BodyPairing;
use mpmcd::material::{LinearElastic, Material};
use mpmcd::math::Vec2;
use mpmcd::{Scene, SolverSettings};

/// Paper material: E = 10 MPa, ν = 0.45, ρ = 1000 kg/m³.
const YOUNG: f64 = 10e6;
const POISSON: f64 = 0.45;
const DENSITY: f64 = 1000.0;
const G: f64 = 9.81;

fn elastic() -> Material {
    Material::LinearElastic(LinearElastic::new(YOUNG, POISSON, DENSITY).unwrap())
}

fn shear_modulus() -> f64 {
    YOUNG / (2.0 * (1.0 + POISSON))
}

/// Smooth ramp 0 → 1 over `t_ramp` (half cosine), then 1.
fn ramp(t: f64, t_ramp: f64) -> f64 {
    if t < t_ramp {
        0.5 - 0.5 * (std::f64::consts::PI * t / t_ramp).cos()
    } else {
        1.0
    }
}

/// Least-squares slope of y(x).
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxy: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = x.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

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
// b. Frictionless and Coulomb contact

#[test]
fn frictionless_body_contacts_carry_no_tangential_impulse() {
    // Oblique impact (centre offset 0.3 D across the motion): the contact normal is far
    // from the velocity, so any tangential coupling would show.
    let (d, cells) = (0.03, 12.0);
    let cell = d / cells;
    let settings = SolverSettings {
        dt: 2e-5,
        flip: 0.0,
        ..Default::default()
    };
    let mut s = Scene::new(cell, settings).unwrap();
    let m = s.add_material(elastic());
    s.add_disc(Vec2::new(0.0, 0.0), d / 2.0, m, Vec2::new(1.0, 0.0))
        .unwrap();
    s.add_disc(Vec2::new(0.96 * d, 0.3 * d), d / 2.0, m, Vec2::zeros())
        .unwrap();
    assert!(
        !s.plan().friction,
        "no friction coefficient: scalar contact"
    );
    let mut active = 0;
    for _ in 0..200 {
        s.step().unwrap();
        for c in s.contacts.iter().filter(|c| c.impulse[0] > 0.0) {
            active += 1;
            // Frictionless contact is a scalar projection on the normal: the tangential
            // impulse is exactly zero, not merely small.
            assert_eq!(c.impulse[1], 0.0, "tangential impulse at {:?}", c.point);
        }
    }
    assert!(active > 0, "the discs touched");
    // Disc B was hit off-centre, so it moves off at an angle, up and to the right.
    let vb = s.bodies[1].momentum() / s.bodies[1].mass();
    assert!(
        vb.x > 0.0 && vb.y > 0.0,
        "B moves along the contact normal: {vb:?}"
    );
}

/// A body on a wall with normal (0, 1) under gravity g(sin α, −cos α) ramped in over 5 ms
/// (a sudden load would make the body bounce): an incline of angle α. Returns the times,
/// the centre-of-mass displacement and velocity along the wall, from t = 0.
fn on_incline(
    body: Option<Body>,
    mu: f64,
    alpha_deg: f64,
    steps: usize,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let cell = 2.5e-3;
    let settings = SolverSettings {
        dt: 1e-4,
        flip: 0.0,
        ..Default::default()
    };
    let mut s = Scene::new(cell, settings).unwrap();
    let m = s.add_material(elastic());
    match body {
        Some(b) => {
            s.add_body(b).unwrap();
        }
        None => {
            s.add_disc(Vec2::new(0.0, 0.03), 0.03, m, Vec2::zeros())
                .unwrap();
        }
    }
    s.add_wall(Vec2::zeros(), Vec2::new(0.0, 1.0), mu).unwrap();
    let a = alpha_deg.to_radians();
    let mass = s.bodies[0].mass();
    let x0 = s.bodies[0].center_of_mass().x;
    let (mut t, mut x, mut v) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..steps {
        s.gravity = G * ramp(s.time, 5e-3) * Vec2::new(a.sin(), -a.cos());
        let rep = s.step().unwrap();
        assert!(
            rep.contact.converged,
            "NLGS converged at step {}",
            s.step_count
        );
        t.push(s.time);
        x.push(s.bodies[0].center_of_mass().x - x0);
        v.push(s.bodies[0].momentum().x / mass);
    }
    (t, x, v)
}

/// Acceleration along the wall: slope of the velocity from 10 ms (ramp over, first
/// transients gone) to the end.
fn acceleration(t: &[f64], v: &[f64]) -> f64 {
    let k = t.iter().position(|&x| x >= 0.01).unwrap();
    slope(&t[k..], &v[k..])
}

#[test]
fn disc_slides_down_a_frictionless_incline_at_g_sin_alpha() {
    let alpha: f64 = 20.0;
    let (t, _, v) = on_incline(None, 0.0, alpha, 500);
    let a = acceleration(&t, &v);
    let exact = G * alpha.to_radians().sin();
    eprintln!("frictionless incline: a = {a:.5} m/s², g sin α = {exact:.5}");
    // Tolerance 2% (the issue's): no tangential impulse exists, so only the bounce of the
    // disc on the wall could disturb the motion along it.
    assert!((a / exact - 1.0).abs() < 0.02, "a = {a}, g sin α = {exact}");
}

/// The block used for stick and slip: 60 mm × 20 mm (wide and low, so it slides rather
/// than tips: tipping needs tan α > w/h = 3), its bottom face on the wall.
fn incline_block() -> Body {
    block(2.5e-3, 0.06, 0.02, Vec2::new(-0.03, 0.0), DENSITY)
}

#[test]
fn block_sticks_on_an_incline_when_tan_alpha_is_below_mu() {
    // A block, not a disc: a disc on a rough incline rolls (a = ⅔ g sin α for tan α < 3μ);
    // "sticking" means no slip at the contact, which for a body that cannot roll means
    // its centre does not move. μ = 0.5, α = 20° (tan α = 0.36).
    let (mu, alpha) = (0.5, 20.0f64);
    let (t, x, v) = on_incline(Some(incline_block()), mu, alpha, 500);
    // The only motion allowed is the elastic shear of the block under its own tangential
    // weight: bonded at the bottom, u(y) = ρ g sin α (h y − y²/2)/G, whose mean over the
    // height is ρ g sin α h²/(3G) = 1.3e-7 m. Allow 3× (dynamic overshoot of the ramp,
    // stick enforced at nodes rather than on the face); free sliding would have gone
    // ½ g sin α t² ≈ 4 mm by the end.
    let h = 0.02;
    let shear = DENSITY * G * alpha.to_radians().sin() * h * h / (3.0 * shear_modulus());
    let creep = x.iter().fold(0.0f64, |m, d| m.max(d.abs()));
    let v_end = v.last().unwrap().abs();
    eprintln!(
        "stick: max |Δx| = {creep:.3e} m (elastic shear estimate {shear:.3e} m), |v| at {:.3} s = {v_end:.2e} m/s",
        t.last().unwrap()
    );
    assert!(creep < 3.0 * shear, "creep {creep:e} m");
    // At rest at the end: below 10% of the mean rate at which the elastic shear built up
    // over the 50 ms run (0.1 × 1.3e-7 m / 0.05 s = 2.6e-7 m/s).
    assert!(v_end < 0.1 * shear / 0.05, "still moving at {v_end} m/s");
}

#[test]
fn block_slides_down_an_incline_with_coulomb_friction() {
    // μ = 0.5, α = 35° (tan α = 0.70 > μ): a = g (sin α − μ cos α) = 1.609 m/s².
    let (mu, alpha) = (0.5, 35.0f64);
    let (t, _, v) = on_incline(Some(incline_block()), mu, alpha, 500);
    let a = acceleration(&t, &v);
    let r = alpha.to_radians();
    let exact = G * (r.sin() - mu * r.cos());
    eprintln!("block slide: a = {a:.5} m/s², g(sin α − μ cos α) = {exact:.5}");
    // 2% (the issue's): the friction force is μ N at every sliding node, so the only error
    // is the fluctuation of N while the block settles on the wall.
    assert!((a / exact - 1.0).abs() < 0.02, "a = {a}, expected {exact}");
}

#[test]
fn disc_slides_down_an_incline_with_coulomb_friction_when_tan_alpha_exceeds_3_mu() {
    // A disc rolls without slipping while tan α ≤ 3μ (solid disc, I = ½ m R²); beyond
    // that it slides and spins up, and its centre accelerates at g (sin α − μ cos α)
    // whatever the spin. μ = 0.2, α = 40° (tan α = 0.84 > 0.6).
    let (mu, alpha) = (0.2, 40.0f64);
    let (t, _, v) = on_incline(None, mu, alpha, 500);
    let a = acceleration(&t, &v);
    let r = alpha.to_radians();
    let exact = G * (r.sin() - mu * r.cos());
    eprintln!("disc slide: a = {a:.5} m/s², g(sin α − μ cos α) = {exact:.5}");
    // 2% (the issue's), as for the block.
    assert!((a / exact - 1.0).abs() < 0.02, "a = {a}, expected {exact}");
}

/// Regression test for a contact law that pushed out every overlap at once (bias
/// g*/(hθ) for g* < 0): a block put on a wall under gravity bounced off within ~100
/// steps (θ = ½ and θ = 1), at 10 g it was thrown up at 1 m/s. The uncorrectable overlap
/// at its corners was kicked out at |g|/(hθ) every step.
#[test]
fn block_rests_on_a_wall() {
    for g_factor in [1.0, 10.0] {
        let cell = 2.5e-3;
        let settings = SolverSettings {
            dt: 1e-4,
            flip: 0.0,
            ..Default::default()
        };
        let mut s = Scene::new(cell, settings).unwrap();
        s.add_material(elastic());
        s.add_body(incline_block()).unwrap();
        s.add_wall(Vec2::zeros(), Vec2::new(0.0, 1.0), 0.0).unwrap();
        let g = g_factor * G;
        s.gravity = Vec2::new(0.0, -g);
        let mass = s.bodies[0].mass();
        // Largest |v| of the block in windows of 50 steps (5 ms).
        let (mut fsum, mut n) = (0.0, 0);
        let mut vwin = [0.0f64; 6];
        for k in 0..300 {
            s.step().unwrap();
            vwin[k / 50] = vwin[k / 50].max((s.bodies[0].momentum() / mass).norm());
            if k >= 150 {
                fsum += s.walls[0].normal_force();
                n += 1;
            }
        }
        let f = fsum / n as f64 / (mass * g);
        eprintln!("block at rest, {g_factor} g: max |v| per 5 ms {vwin:?} m/s, mean F/W {f:.6}");
        // Gravity switched on suddenly makes the block ring in its fundamental vertical
        // mode (fixed–free, period T = 4h/c_p) with velocity amplitude δ·2π/T, δ =
        // ρ g h²/(2M) its static compression (M the plane-strain modulus): 3e-3 m/s at
        // 1 g. PIC damps it: from 15 ms on, its envelope must shrink from each 5 ms window
        // to the next, and in the last window (25–30 ms) be below 10% of that scale. The
        // unstable law grew to 1e-2 m/s and lifted the block off the wall.
        let h = 0.02;
        let modulus = YOUNG * (1.0 - POISSON) / ((1.0 + POISSON) * (1.0 - 2.0 * POISSON));
        let c_p = (modulus / DENSITY).sqrt();
        let v_ring =
            DENSITY * g * h * h / (2.0 * modulus) * 2.0 * std::f64::consts::PI / (4.0 * h / c_p);
        for w in 3..6 {
            assert!(
                vwin[w] < vwin[w - 1],
                "{g_factor} g: the ringing grows: {vwin:?} m/s"
            );
        }
        assert!(
            vwin[5] < 0.1 * v_ring,
            "{g_factor} g: |v| = {} m/s at 25–30 ms, ringing scale {v_ring} m/s",
            vwin[5]
        );
        // At rest the wall carries the weight; 0.5% as for the disc column.
        assert!((f - 1.0).abs() < 5e-3, "{g_factor} g: F/W = {f}");
    }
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
