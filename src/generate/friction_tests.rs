//! Tests of the frictional preparation.

use super::*;
use crate::generate::friction::K_T_RATIO;
use crate::generate::soft::FREE_OVERLAP;

fn spec(count: usize, seed: u64, mu: f64) -> PackingSpec {
    PackingSpec {
        count,
        seed,
        prep_friction: mu,
        ..PackingSpec::default()
    }
}

/// The last free and first jammed DEM states of a spec.
fn prepare(spec: &PackingSpec) -> (Dem, Option<Dem>, PackingInfo) {
    let st = start(spec).unwrap();
    let dem = Dem::new(st.r.clone(), st.x.clone(), st.lx, st.ly, spec.prep_friction);
    compress(dem, &st)
}

/// The contact law of two discs, against the spring and Coulomb values by hand.
#[test]
fn tangential_spring_and_coulomb_cap() {
    let mu = 0.4;
    // Two unit-diameter discs along x, overlap 0.01: f_n = k_n δ = 0.01.
    let mut s = Dem::new(vec![0.5, 0.5], vec![[1.0, 1.0], [1.99, 1.0]], 4.0, 3.0, mu);
    // Disc j moves up (+t, t = (−n_y, n_x) = (0, 1)) at speed 1e-4 for dt = 1.
    s.v[1] = [0.0, 1e-4];
    s.forces(1.0);
    let c = s.contacts();
    assert_eq!(c.len(), 1);
    assert!((c[0].fn_ - 0.01).abs() < 1e-12);
    // ξ = v_t dt = 1e-4 → f_t = k_t ξ on i along +t (dragged with j), −f_t on j.
    let ft = K_T_RATIO * 1e-4;
    assert!((c[0].ft - ft).abs() < 1e-15, "{c:?}");
    assert!((s.f[0][1] - ft).abs() < 1e-15 && (s.f[1][1] + ft).abs() < 1e-15);
    assert!((s.f[0][0] + 0.01).abs() < 1e-12 && (s.f[1][0] - 0.01).abs() < 1e-12);
    // Both torques r f_t, of the sign that spins the contact points along with each other.
    assert!((s.tq[0] - 0.5 * ft).abs() < 1e-15 && (s.tq[1] - 0.5 * ft).abs() < 1e-15);
    // Equal spin of both discs (ω r = v_t / 2 each) cancels the slip: ξ stays.
    s.v[1] = [0.0, 2e-4];
    s.w = vec![1e-4 / 0.5, 1e-4 / 0.5];
    s.forces(1.0);
    assert!((s.contacts()[0].ft - ft).abs() < 1e-15);
    // A large slip saturates at |f_t| = μ f_n (sliding).
    s.w = vec![0.0, 0.0];
    s.v[1] = [0.0, -1.0];
    s.forces(1.0);
    let c = s.contacts()[0];
    assert!((c.ft + mu * c.fn_).abs() < 1e-15, "{c:?}");
    // Separation forgets the spring.
    s.x[1] = [2.5, 1.0];
    s.forces(1.0);
    assert!(s.contacts().is_empty() && s.xi.iter().all(|&x| x == 0.0));
}

/// The returned packing is jammed and has no overlap above the frictionless protocol's
/// tolerance (1e-9 ⟨d⟩).
#[test]
fn frictional_packing_is_jammed_without_overlap() {
    for seed in [1, 2] {
        let (p, info) = spec(50, seed, 0.5).generate_with_info().unwrap();
        assert!(info.jammed, "{info:?}");
        let unit = p.diameters().iter().sum::<f64>() / p.discs.len() as f64;
        assert!(
            p.max_overlap() <= FREE_OVERLAP * unit,
            "{}",
            p.max_overlap()
        );
        assert!(info.bracket[1] - info.bracket[0] < 1e-5, "{info:?}");
    }
}

/// The first jammed state of the bisection, relaxed on until the jamming test holds (a
/// relaxation that hit the iteration cap counts as jammed without it), is in mechanical
/// equilibrium: the net force
/// and torque/r on every disc, summed here from the contact list (not from the
/// integrator's arrays), are below 1e-3 of the mean normal force (the jamming test of the
/// protocol; a disc at rest with one unbalanced contact would carry ≈ 1), every contact
/// satisfies Coulomb |f_t| ≤ μ f_n, and friction carries load (some |f_t| > 0).
#[test]
fn frictional_jammed_state_is_in_force_balance() {
    let mu = 0.5;
    let (_, jammed, info) = prepare(&spec(50, 1, mu));
    let mut s = jammed.expect("jammed");
    assert!(info.jammed);
    let mut outcome = RelaxOutcome::Capped;
    for _ in 0..5 {
        outcome = s.minimise().0;
        if outcome != RelaxOutcome::Capped {
            break;
        }
    }
    assert_eq!(outcome, RelaxOutcome::Jammed);
    s.forces(0.0);
    let n = s.r.len();
    let mut f = vec![[0.0f64; 2]; n];
    let mut tq = vec![0.0f64; n];
    let (mut sum_fn, mut count, mut max_ft) = (0.0, 0usize, 0.0f64);
    for c in s.contacts() {
        assert!(c.ft.abs() <= mu * c.fn_ * (1.0 + 1e-12), "{c:?}");
        let (xi, xj) = (s.x[c.i], s.x[c.j]);
        let d = ((xj[0] - xi[0]).powi(2) + (xj[1] - xi[1]).powi(2)).sqrt();
        let nn = [(xj[0] - xi[0]) / d, (xj[1] - xi[1]) / d];
        let t = [-nn[1], nn[0]];
        for a in 0..2 {
            let fa = -c.fn_ * nn[a] + c.ft * t[a];
            f[c.i][a] += fa;
            f[c.j][a] -= fa;
        }
        tq[c.i] += s.r[c.i] * c.ft;
        tq[c.j] += s.r[c.j] * c.ft;
        sum_fn += c.fn_;
        count += 1;
        max_ft = max_ft.max(c.ft.abs());
    }
    for i in 0..n {
        let (r, [x, y]) = (s.r[i], s.x[i]);
        f[i][0] += (r - x).max(0.0) - (x + r - s.lx).max(0.0);
        f[i][1] += (r - y).max(0.0) - (y + r - s.ly).max(0.0);
        count += [r - x, x + r - s.lx, r - y, y + r - s.ly]
            .iter()
            .filter(|&&o| o > 0.0)
            .count();
        sum_fn += [r - x, x + r - s.lx, r - y, y + r - s.ly]
            .iter()
            .map(|o| o.max(0.0))
            .sum::<f64>();
    }
    let mean = sum_fn / count as f64;
    assert!(
        mean > 0.0 && max_ft > 1e-3 * mean,
        "mean {mean}, max f_t {max_ft}"
    );
    for i in 0..n {
        let fr = (f[i][0].powi(2) + f[i][1].powi(2)).sqrt();
        assert!(fr < 1e-3 * mean, "disc {i}: |F| = {fr}, mean {mean}");
        assert!(
            tq[i].abs() / s.r[i] < 1e-3 * mean,
            "disc {i}: τ = {}",
            tq[i]
        );
    }
}

/// Friction lowers the jamming fraction by more than the seed-to-seed scatter: over four
/// seeds of 40 discs, the mean Φ_J at μ = 0.5 lies below the frictionless mean by more
/// than the larger sample standard deviation of one packing, and by more than 2.5
/// standard errors of the difference (Welch t, ≈ 5 degrees of freedom: one-sided
/// p ≈ 0.03 if friction changed nothing).
#[test]
fn friction_lowers_the_jamming_fraction() {
    let stats = |mu: f64| {
        let phi: Vec<f64> = (1..=4)
            .map(|seed| spec(40, seed, mu).generate().unwrap().packing_fraction())
            .collect();
        let mean = phi.iter().sum::<f64>() / 4.0;
        let var = phi.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / 3.0;
        (mean, var.sqrt())
    };
    let (m0, s0) = stats(0.0);
    let (m5, s5) = stats(0.5);
    let se = ((s0 * s0 + s5 * s5) / 4.0).sqrt();
    assert!(
        m0 - m5 > s0.max(s5) && m0 - m5 > 2.5 * se,
        "μ=0: {m0} ± {s0}, μ=0.5: {m5} ± {s5}"
    );
}

/// μ = 0 is the frictionless protocol itself (FIRE, no DEM), and the default; a spec
/// written without the key reads back as μ = 0.
#[test]
fn zero_friction_is_the_frictionless_protocol() {
    assert_eq!(PackingSpec::default().prep_friction, 0.0);
    let sp = spec(30, 3, 0.0);
    let st = start(&sp).unwrap();
    let relax = Relax::new(st.r.clone(), st.x.clone(), st.lx, st.ly);
    let (free, _, info) = compress(relax, &st);
    let direct = finish(&sp, &st, &free, info).unwrap();
    assert_eq!(sp.generate_with_info().unwrap(), direct);
    let ron = "(count: 30, d_min: 0.002, d_max: 0.004, seed: 3, width: None, \
               target_fraction: 0.9)";
    assert_eq!(ron::from_str::<PackingSpec>(ron).unwrap(), sp);
    // A frictional spec gives another packing from the same start.
    assert_ne!(spec(30, 3, 0.5).generate().unwrap(), direct.0);
}
