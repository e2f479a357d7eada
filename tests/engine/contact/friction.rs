//! Frictionless and Coulomb contact: no tangential impulse without friction, discs and
//! blocks on an incline (sliding at g sin α, sticking, sliding with Coulomb friction), and
//! a block resting on a wall.

use crate::common::block;
use mpmcd::body::Body;
use mpmcd::math::Vec2;
use mpmcd::{Scene, SolverSettings};

use super::{elastic, DENSITY, G, POISSON, YOUNG};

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
