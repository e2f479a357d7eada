//! The contact solvers against each other: semismooth Newton, MPRGP and the `"auto"`
//! chain (`contact_solver`, see `contact::solve`) and NLGS on random SPD problems and on
//! the Delassus operators of real scenes, and long steps that NLGS cannot solve within
//! its cap. The laws are checked here with their own
//! computation of u = W r + u_free from the bodies' blocks; every bound is derived next to
//! its assert from the tolerance and the data of the problem.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use mpmcd::compaction_box::CompactionBox;
use mpmcd::contact::delassus::{BodyDelassus, Entry};
use mpmcd::contact::{
    newton, nlgs, problem, solve, Contact, ContactReport, ContactSettings, ContactSolver,
    NodeWeights, Partner,
};
use mpmcd::generate::{mean_diameter, PackingSpec};
use mpmcd::material::{LinearElastic, Material};
use mpmcd::math::Vec2;
use mpmcd::{Scene, SolverSettings};

/// One contact problem: the contacts (u_free, bias, μ and the warm start), the bodies'
/// blocks of W, where each contact enters them, and (for a scene) each body's mass on
/// its grid (kg/m) and each contact's normal and tangent.
struct Problem {
    contacts: Vec<Contact>,
    ops: Vec<BodyDelassus>,
    entries: Vec<Vec<Entry>>,
    dims: usize,
    masses: Option<Vec<f64>>,
}

impl Problem {
    /// u = u_free + Σ_b W_b R_b at every contact, for the impulses of `contacts`.
    fn velocities(&self, contacts: &[Contact]) -> Vec<[f64; 2]> {
        let d = self.dims;
        let z: Vec<Vec<f64>> = self
            .ops
            .iter()
            .map(|op| {
                let n = op.ncols();
                let mut z = vec![0.0; n];
                for (k, &(ci, _)) in op.blocks.iter().enumerate() {
                    for a in 0..d {
                        let col = &op.w[(k * d + a) * n..(k * d + a + 1) * n];
                        for (zi, w) in z.iter_mut().zip(col) {
                            *zi += w * contacts[ci].impulse[a];
                        }
                    }
                }
                z
            })
            .collect();
        contacts
            .iter()
            .zip(&self.entries)
            .map(|(c, e)| {
                let mut u = c.u_free;
                for en in e {
                    for (a, ua) in u.iter_mut().enumerate().take(d) {
                        *ua += z[en.body][en.block * d + a];
                    }
                }
                u
            })
            .collect()
    }

    /// W_kk of each contact's components.
    fn diagonal(&self) -> Vec<[f64; 2]> {
        let d = self.dims;
        self.entries
            .iter()
            .map(|e| {
                let mut w = [0.0; 2];
                for en in e {
                    let op = &self.ops[en.body];
                    let n = op.ncols();
                    for (a, wa) in w.iter_mut().enumerate().take(d) {
                        let k = en.block * d + a;
                        *wa += op.w[k * n + k];
                    }
                }
                w
            })
            .collect()
    }

    /// The velocity scale of the stopping rule: the largest |u_free| or |bias| (m/s).
    fn scale(&self) -> f64 {
        self.contacts
            .iter()
            .map(|c| c.u_free[0].abs().max(c.u_free[1].abs()).max(c.bias.abs()))
            .fold(0.0, f64::max)
    }

    /// Gershgorin bound on the largest eigenvalue of W in contact space: the largest sum
    /// over a row of the |entries| of every body block it meets.
    fn lambda_max(&self) -> f64 {
        let d = self.dims;
        let mut rows = vec![0.0; d * self.contacts.len()];
        for op in &self.ops {
            let n = op.ncols();
            for (k, &(ci, _)) in op.blocks.iter().enumerate() {
                for a in 0..d {
                    let s: f64 = (0..n).map(|j| op.w[j * n + k * d + a].abs()).sum();
                    rows[ci * d + a] += s;
                }
            }
        }
        rows.into_iter().fold(0.0, f64::max)
    }

    /// Largest natural-map residual of the laws at the impulses of `contacts`, in
    /// velocity (W_kk |F_k|), relative to the scale; asserts that the impulses are
    /// admissible (r_n ≥ 0, |r_t| ≤ μ r_n).
    fn residual(&self, contacts: &[Contact], what: &str) -> f64 {
        let u = self.velocities(contacts);
        let w = self.diagonal();
        let mut worst: f64 = 0.0;
        for (i, c) in contacts.iter().enumerate() {
            let r = c.impulse;
            assert!(r[0] >= 0.0, "{what}: contact {i} pulls: r_n = {}", r[0]);
            let lim = c.friction * r[0];
            assert!(
                r[1].abs() <= lim * (1.0 + 1e-12),
                "{what}: contact {i} outside the cone: {r:?}, μ = {}",
                c.friction
            );
            let fn_ = r[0] - (r[0] - (u[i][0] + c.bias) / w[i][0]).max(0.0);
            worst = worst.max(fn_.abs() * w[i][0]);
            if self.dims == 2 {
                let ft = r[1] - (r[1] - u[i][1] / w[i][1]).clamp(-lim, lim);
                worst = worst.max(ft.abs() * w[i][1]);
            }
        }
        worst / self.scale()
    }

    /// Each body's total contact impulse Σ ±(r_n n + r_t t) (N·s/m).
    fn body_totals(&self, contacts: &[Contact]) -> Vec<Vec2> {
        let mut f = vec![Vec2::zeros(); self.ops.len()];
        for (c, e) in contacts.iter().zip(&self.entries) {
            let r = c.impulse[0] * c.normal + c.impulse[1] * c.tangent();
            for en in e {
                f[en.body] += en.sign * r;
            }
        }
        f
    }
}

/// Asserts that `a` and `b` (the impulses of two solves of `p`) both satisfy the laws to
/// `tol` and have the same velocities and body totals within what that allows.
///
/// Bound. Let δ be the larger residual of the two in velocity (≤ tol × scale), v = u +
/// bias, Δr = r_a − r_b and Q = Δrᵀ W Δr = Δr·Δu ≥ 0. A component whose residual is at
/// most δ satisfies, with r admissible: v_n ≥ −δ; r_n v_n ≤ δ max(r_n, v_n⁺/W_nn); and
/// r_t u_t ≤ −μ r_n |u_t| + δ max(2μ r_n, |u_t|/W_tt) (stick: |u_t| ≤ δ; slide: r_t
/// within δ/W_tt of ±μ r_n, u_t opposite or below δ). The cross terms are −r_n' v_n ≤
/// δ r_n' and −r_t' u_t ≤ μ r_n' |u_t|. Summed over the contacts:
///   Q ≤ δ S + μ Σ |Δr_n| |Δu_t| ≤ δ S + μ |Δr_n|₂ λ^{1/2} Q^{1/2},
/// S the sum of the max(…) terms and of r_n of both, λ ≥ λ_max(W) (Gershgorin). So
/// Q^{1/2} ≤ x = (b + (b² + 4δS)^{1/2})/2 with b = μ λ^{1/2} |Δr_n|₂, and
/// |Δu|₂ ≤ λ^{1/2} Q^{1/2}. For a body of mass m_b on its grid, a translation t of its
/// nodes has tᵀM̂t = m_b (the stiffness and the ghost penalty do not resist it), so by
/// Cauchy–Schwarz (e·ΔF_b)² ≤ m_b Δr_bᵀ W_b Δr_b for each direction e, and
/// |ΔF_b| ≤ (2 m_b)^{1/2} x. Without friction b = 0 and the velocities agree to
/// O((δ S λ)^{1/2}), whatever the split of the impulses among redundant contacts.
fn assert_same_solution(p: &Problem, a: &[Contact], b: &[Contact], tol: f64, what: &str) {
    let (res_a, res_b) = (p.residual(a, what), p.residual(b, what));
    // The solvers compute u with other sums; allow rounding in the last digits.
    let slack = 1.0 + 1e-9;
    assert!(
        res_a <= tol * slack,
        "{what}: first solve violates the laws: {res_a:.3e}"
    );
    assert!(
        res_b <= tol * slack,
        "{what}: second solve violates the laws: {res_b:.3e}"
    );
    let scale = p.scale();
    let delta = res_a.max(res_b) * scale;
    let (ua, ub) = (p.velocities(a), p.velocities(b));
    let w = p.diagonal();
    let mut s = 0.0;
    let mut drn2 = 0.0;
    let mut mu_max: f64 = 0.0;
    for i in 0..a.len() {
        let c = &p.contacts[i];
        mu_max = mu_max.max(c.friction);
        for (r, u) in [(a[i].impulse, ua[i]), (b[i].impulse, ub[i])] {
            let vn = u[0] + c.bias;
            s += r[0].max(vn.max(0.0) / w[i][0]) + r[0];
            if p.dims == 2 {
                s += (2.0 * c.friction * r[0]).max(u[1].abs() / w[i][1]);
            }
        }
        drn2 += (a[i].impulse[0] - b[i].impulse[0]).powi(2);
    }
    let lambda = p.lambda_max();
    let bq = mu_max * lambda.sqrt() * drn2.sqrt();
    let x = 0.5 * (bq + (bq * bq + 4.0 * delta * s).sqrt());
    let du: f64 = ua
        .iter()
        .zip(&ub)
        .map(|(x, y)| (x[0] - y[0]).powi(2) + (x[1] - y[1]).powi(2))
        .sum::<f64>()
        .sqrt();
    let bound_u = lambda.sqrt() * x + 1e-12 * scale;
    assert!(
        du <= bound_u,
        "{what}: velocities differ by {du:.3e} m/s (bound {bound_u:.3e}; residuals {res_a:.2e}, {res_b:.2e})"
    );
    if let Some(m) = &p.masses {
        let (fa, fb) = (p.body_totals(a), p.body_totals(b));
        for (k, mk) in m.iter().enumerate() {
            let df = (fa[k] - fb[k]).norm();
            let bound = (2.0 * mk).sqrt() * x + 1e-12 * (fa[k].norm() + fb[k].norm());
            assert!(
                df <= bound,
                "{what}: body {k}'s total impulse differs by {df:.3e} N·s/m (bound {bound:.3e})"
            );
        }
    }
}

fn blank_weights() -> NodeWeights {
    NodeWeights {
        len: 0,
        slots: [0; 16],
        weights: [0.0; 16],
    }
}

/// One SPD body block W_b = G Gᵀ/n + 0.1 I (G uniform in [−1, 1], n = its columns) for
/// each body's contact list `blocks`.
fn spd_blocks(
    rng: &mut ChaCha8Rng,
    blocks: Vec<Vec<(usize, f64)>>,
    dims: usize,
) -> Vec<BodyDelassus> {
    blocks
        .into_iter()
        .map(|blocks| {
            let n = blocks.len() * dims;
            let g: Vec<f64> = (0..n * n).map(|_| rng.random_range(-1.0..1.0)).collect();
            let mut w = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    let s: f64 = (0..n).map(|k| g[i * n + k] * g[j * n + k]).sum();
                    w[j * n + i] = s / n as f64 + if i == j { 0.1 } else { 0.0 };
                }
            }
            BodyDelassus { blocks, dims, w }
        })
        .collect()
}

/// A random problem: 1 to 3 bodies with SPD blocks W_b = G Gᵀ/n + 0.1 I (G uniform in
/// [−1, 1]), 1 to 12 contacts on one body and a wall or two bodies, u_free in [−1, 1]
/// m/s, bias in [−0.3, 0.3] m/s, and half the time a warm start inside the cone.
fn random_problem(rng: &mut ChaCha8Rng, dims: usize, mu: f64) -> Problem {
    let nb = rng.random_range(1..=3usize);
    let nc = rng.random_range(1..=12usize);
    let mut blocks: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nb];
    let mut entries = Vec::with_capacity(nc);
    let mut contacts = Vec::with_capacity(nc);
    let warm = rng.random_bool(0.5);
    for ci in 0..nc {
        let b = rng.random_range(0..nb);
        let mut e = vec![Entry {
            body: b,
            block: blocks[b].len(),
            sign: 1.0,
        }];
        blocks[b].push((ci, 1.0));
        let partner = if nb > 1 && rng.random_bool(0.5) {
            let a = (b + rng.random_range(1..nb)) % nb;
            e.push(Entry {
                body: a,
                block: blocks[a].len(),
                sign: -1.0,
            });
            blocks[a].push((ci, -1.0));
            Partner::Body { body: a }
        } else {
            Partner::Wall { wall: 0 }
        };
        entries.push(e);
        let mut u_free = [rng.random_range(-1.0..1.0), 0.0];
        if dims == 2 {
            u_free[1] = rng.random_range(-1.0..1.0);
        }
        let impulse = if warm {
            let rn: f64 = rng.random_range(0.0..0.5);
            let rt = if dims == 2 {
                mu * rn * rng.random_range(-1.0..1.0)
            } else {
                0.0
            };
            [rn, rt]
        } else {
            [0.0, 0.0]
        };
        contacts.push(Contact {
            a: partner,
            b,
            marker: ci,
            point: Vec2::zeros(),
            weights_b: blank_weights(),
            weights_a: blank_weights(),
            normal: Vec2::new(0.0, 1.0),
            gap: 0.0,
            friction: mu,
            bias: rng.random_range(-0.3..0.3),
            wall_velocity: Vec2::zeros(),
            impulse,
            u_free,
        });
    }
    let ops = spd_blocks(rng, blocks, dims);
    Problem {
        contacts,
        ops,
        entries,
        dims,
        masses: None,
    }
}

/// Solves `p` from its warm start with `solve`.
fn solved(
    p: &Problem,
    solve: impl Fn(&mut [Contact], &[BodyDelassus], &[Vec<Entry>]) -> ContactReport,
) -> (Vec<Contact>, ContactReport) {
    let mut c = p.contacts.clone();
    let rep = solve(&mut c, &p.ops, &p.entries);
    (c, rep)
}

/// `contact::solve` with `settings.solver = solver`.
fn by(
    solver: ContactSolver,
    settings: &ContactSettings,
) -> impl Fn(&mut [Contact], &[BodyDelassus], &[Vec<Entry>]) -> ContactReport + '_ {
    move |c, o, e| {
        solve::solve(
            c,
            o,
            e,
            &ContactSettings {
                solver,
                ..*settings
            },
        )
    }
}

/// The methods that are compared with NLGS.
const METHODS: [ContactSolver; 3] = [
    ContactSolver::Newton,
    ContactSolver::Mprgp,
    ContactSolver::Auto,
];

#[test]
fn the_methods_and_nlgs_agree_on_random_spd_problems() {
    let mut rng = ChaCha8Rng::seed_from_u64(18);
    for case in 0..120 {
        let (dims, mu) = [(1, 0.0), (2, 0.0), (2, 0.3)][case % 3];
        let p = random_problem(&mut rng, dims, mu);
        for tol in [1e-4, 1e-10] {
            let settings = ContactSettings {
                tolerance: tol,
                max_iterations: 100_000,
                ..Default::default()
            };
            let what = format!("case {case} (d = {dims}, μ = {mu}, tol = {tol:e})");
            let (g, rg) = solved(&p, |c, o, e| nlgs::solve(c, o, e, &settings));
            assert!(rg.converged, "{what}: {rg:?}");
            for m in METHODS {
                let (x, rx) = solved(&p, by(m, &settings));
                assert!(rx.converged, "{what}, {m:?}: {rx:?}");
                assert_same_solution(&p, &x, &g, tol, &format!("{what}, {m:?}/nlgs"));
            }
            // Well-conditioned problems: Newton alone solves them (no fall-back).
            let (_, rn) = solved(&p, by(ContactSolver::Newton, &settings));
            assert_eq!(rn.iterations, rn.newton, "{what}: {rn:?}");
        }
    }
}

/// Newton alone (no fall-back) on `p` from its warm start with `opts`, reported as a
/// contact solve, with its own outcome.
fn newton_alone(
    p: &Problem,
    opts: &newton::Options,
    tolerance: f64,
) -> (Vec<Contact>, ContactReport, newton::NewtonOutcome) {
    let mut c = p.contacts.clone();
    let scale = problem::velocity_scale(&c);
    let prob = problem::Problem::assemble(&c, &p.ops, &p.entries, scale).expect("a valid problem");
    let mut r = prob.impulses(&c);
    let out = prob.iterate(&mut r, tolerance, opts);
    prob.store(&r, &mut c);
    let rep = ContactReport {
        converged: out.converged,
        iterations: out.iterations,
        residual: out.residual,
        ..Default::default()
    };
    (c, rep, out)
}

#[test]
fn regularisation_does_not_move_the_converged_velocities() {
    // ε only perturbs the Newton matrix, not the laws: solves with ε = 10⁻¹², the
    // default and 10⁻⁴ (10⁴ times the default) must each satisfy the exact laws and agree
    // as any two solutions do (assert_same_solution).
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let settings = ContactSettings::default();
    for case in 0..60 {
        let (dims, mu) = [(1, 0.0), (2, 0.3)][case % 2];
        let p = random_problem(&mut rng, dims, mu);
        let run = |eps: f64| {
            let o = newton::Options {
                regularisation: eps,
                ..Default::default()
            };
            let (c, rep, _) = newton_alone(&p, &o, settings.tolerance);
            (c, rep)
        };
        let (base, rb) = run(newton::REGULARISATION);
        assert!(rb.converged, "case {case}: {rb:?}");
        for eps in [1e-12, 1e-4] {
            let (other, ro) = run(eps);
            assert!(ro.converged, "case {case}, ε = {eps:e}: {ro:?}");
            let what = format!("case {case}, ε = {eps:e} against the default");
            assert_same_solution(&p, &other, &base, settings.tolerance, &what);
        }
    }
}

#[test]
fn newton_steps_by_cholesky_and_by_lu_agree() {
    // Without sliding tangents the Newton system is solved as the symmetric W_AA + εD_A
    // by Cholesky; with `cholesky: false` the same system scaled by D_A⁻¹ by LU. Both are
    // exact solves of one linear system, so the two Newton runs must reach the same
    // solution (assert_same_solution's bound from the tolerance). The counts show which
    // factor solved each step: all by Cholesky when no tangent slides (frictionless, or
    // μ = 0 where every tangent row is the identity), none with `cholesky: false`.
    //
    // The Cholesky factor is by default analysed on rows that cover the Delassus rows
    // (the others identity rows, see newton.rs); with `keep_analysis: false` on the
    // Delassus rows alone, anew at every change. Both solve the same reduced system, so
    // they must agree too, and the kept analysis must be redone less often: at most as
    // often on each problem and, summed over the problems, less (else the covering path
    // was never taken and this test would not check it).
    let tol = ContactSettings::default().tolerance;
    let chol = newton::Options::default();
    let fresh = newton::Options {
        keep_analysis: false,
        ..Default::default()
    };
    let lu = newton::Options {
        cholesky: false,
        ..Default::default()
    };
    let analyses = std::cell::Cell::new((0, 0));
    let check = |p: &Problem, frictionless: bool, what: &str| {
        let (a, ra, oa) = newton_alone(p, &chol, tol);
        let (b, rb, ob) = newton_alone(p, &lu, tol);
        let (f, rf, of) = newton_alone(p, &fresh, tol);
        assert_eq!(ob.cholesky_solves, 0, "{what}: {ob:?}");
        if frictionless {
            assert_eq!(oa.lu_solves, 0, "{what}: {oa:?}");
            assert!(oa.analyses <= of.analyses, "{what}: {oa:?} / {of:?}");
            let (k, n) = analyses.get();
            analyses.set((k + oa.analyses, n + of.analyses));
        }
        assert_eq!(ra.converged, rb.converged, "{what}: {oa:?} / {ob:?}");
        assert_eq!(ra.converged, rf.converged, "{what}: {oa:?} / {of:?}");
        if ra.converged {
            assert_same_solution(p, &a, &b, tol, what);
            assert_same_solution(p, &a, &f, tol, &format!("{what}, kept / fresh analysis"));
        }
        ra.converged as usize
    };
    let mut rng = ChaCha8Rng::seed_from_u64(24);
    let mut converged = 0;
    for case in 0..90 {
        let (dims, mu) = [(1, 0.0), (2, 0.0), (2, 0.3)][case % 3];
        let p = random_problem(&mut rng, dims, mu);
        converged += check(
            &p,
            mu == 0.0,
            &format!("random case {case} (d = {dims}, μ = {mu})"),
        );
    }
    // Five discs pressed at 0.2 m/s and 195× the explicit step: W of real bodies, nearly
    // singular where boundary markers lie a cell apart.
    let mut s = compaction(5, 8.0, 0.2, 0.0, ContactSolver::Newton);
    each_step_problem(&mut s, 8, |step, p, _, _| {
        converged += check(p, true, &format!("pressed discs, step {step}"));
    });
    assert!(converged >= 80, "only {converged} problems compared");
    let (kept, anew) = analyses.get();
    assert!(kept < anew, "analyses: {kept} kept against {anew} anew");
}

/// The compaction box of `count` discs (2–4 mm, `cells` across the mean diameter) with
/// the top wall at `speed` and the script's default step, 0.2 cells of wall travel.
fn compaction(count: usize, cells: f64, speed: f64, friction: f64, solver: ContactSolver) -> Scene {
    let spec = PackingSpec {
        count,
        ..Default::default()
    };
    let packing = spec.generate().unwrap();
    let cell = mean_diameter(spec.d_min, spec.d_max) / cells;
    let mat = Material::LinearElastic(LinearElastic::new(10e6, 0.45, 1000.0).unwrap());
    let mut settings = SolverSettings {
        dt: 0.2 * cell / speed,
        ..Default::default()
    };
    settings.contact.solver = solver;
    let mut b = CompactionBox::new(
        &packing, spec.d_min, spec.d_max, cells, mat, settings, speed,
    )
    .unwrap();
    b.scene.friction = friction;
    for w in b.scene.walls.iter_mut() {
        w.friction = friction;
    }
    b.scene
}

/// The contact problem of the scene's next step, built by the step's own stages
/// (`Scene::contact_problem`), warm-started like the step.
fn next_problem(s: &Scene) -> Problem {
    let p = s.contact_problem().expect("contact problem");
    Problem {
        masses: Some(p.solvers.iter().map(|sv| sv.mass.iter().sum()).collect()),
        contacts: p.contacts,
        ops: p.ops,
        entries: p.entries,
        dims: p.dims,
    }
}

/// For each of the scene's next `steps` steps that has contacts: its contact problem,
/// NLGS's solution of it from the step's warm start, and the step index; then the step.
fn each_step_problem(
    s: &mut Scene,
    steps: usize,
    mut check: impl FnMut(usize, &Problem, &[Contact], &ContactReport),
) {
    let settings = s.settings.contact;
    for step in 0..steps {
        let p = next_problem(s);
        if !p.contacts.is_empty() {
            let (g, rg) = solved(&p, |c, o, e| nlgs::solve(c, o, e, &settings));
            check(step, &p, &g, &rg);
        }
        s.step().unwrap();
    }
}

#[test]
fn the_methods_and_nlgs_agree_on_the_delassus_operators_of_pressed_discs() {
    // Five discs (8 cells across) pressed by the top wall at 0.2 m/s and 195× the
    // explicit step, frictionless and with μ = 0.3 between discs and on the walls: the
    // problems of eight steps, solved by both methods from the same warm start.
    for mu in [0.0, 0.3] {
        let mut s = compaction(5, 8.0, 0.2, mu, ContactSolver::Newton);
        let settings = s.settings.contact;
        let mut solved_by_both = 0;
        each_step_problem(&mut s, 8, |step, p, g, rg| {
            for m in METHODS {
                let (x, rx) = solved(p, by(m, &settings));
                let what = format!("μ = {mu}, step {step}, {m:?}");
                assert!(rx.converged, "{what}: {rx:?}");
                if rg.converged {
                    assert_same_solution(p, &x, g, settings.tolerance, &what);
                }
            }
            solved_by_both += rg.converged as usize;
        });
        assert!(
            solved_by_both >= 4,
            "μ = {mu}: only {solved_by_both} problems to compare"
        );
    }
}

#[test]
fn long_steps_that_nlgs_cannot_solve_are_solved() {
    // Six discs at 0.02 m/s and the script's step, 1950× the explicit limit: the
    // compliance of the bodies couples all contacts and NLGS needs more than its 8000
    // sweeps. Frictionless and with μ = 0.3, on every step of the run each method (with
    // its fall-backs) converges within the cap, and where NLGS did not, its answer
    // satisfies the exact laws all the same (the residual recomputed here from the
    // bodies' blocks). There the auto chain leaves NLGS early for Newton.
    for mu in [0.0, 0.3] {
        let mut s = compaction(6, 12.0, 0.02, mu, ContactSolver::Auto);
        let settings = s.settings.contact;
        let (mut nlgs_failed, mut left_early, mut newton_led) = (0, 0, 0);
        each_step_problem(&mut s, 20, |step, p, g, rg| {
            for m in METHODS {
                let (x, rx) = solved(p, by(m, &settings));
                let what = format!("μ = {mu}, step {step}, {m:?}");
                assert!(
                    rx.converged && rx.iterations <= settings.max_iterations,
                    "{what}: {rx:?}"
                );
                let res = p.residual(&x, &what);
                assert!(
                    res <= settings.tolerance * (1.0 + 1e-9),
                    "{what}: {res:.3e}"
                );
                if rg.converged {
                    assert_same_solution(p, &x, g, settings.tolerance, &what);
                }
            }
            if !rg.converged {
                assert_eq!(rg.iterations, settings.max_iterations);
                nlgs_failed += 1;
                // The auto chain's first NLGS stage sees that its rate cannot reach the
                // tolerance within its half of the cap and hands over to Newton early:
                // where Newton then converged (no MPRGP products), the sweeps before it
                // are fewer than half the cap.
                let (_, ra) = solved(p, by(ContactSolver::Auto, &settings));
                if ra.mprgp == 0 {
                    let sweeps = ra.iterations - ra.newton;
                    assert!(
                        sweeps < settings.max_iterations / 2,
                        "μ = {mu}, step {step}: auto swept {sweeps} times before Newton"
                    );
                    left_early += 1;
                }
                // After such a step auto leads with Newton (`solve::newton_first`): no
                // NLGS sweep before it, so where Newton converged (no MPRGP products and
                // no final NLGS), every iteration is Newton's.
                let (y, ry) = solved(p, |c, o, e| {
                    let auto = ContactSettings {
                        solver: ContactSolver::Auto,
                        ..settings
                    };
                    solve::solve_with(c, o, e, &auto, true)
                });
                let what = format!("μ = {mu}, step {step}, auto led by Newton");
                assert!(ry.converged, "{what}: {ry:?}");
                assert!(
                    p.residual(&y, &what) <= settings.tolerance * (1.0 + 1e-9),
                    "{what}"
                );
                if ry.mprgp == 0 && ry.newton > 0 {
                    assert_eq!(ry.iterations, ry.newton, "{what}: {ry:?}");
                    newton_led += 1;
                }
            }
        });
        assert!(newton_led > 0, "μ = {mu}: Newton never led to convergence");
        assert!(
            nlgs_failed > 0,
            "μ = {mu}: no step beyond NLGS's cap: the case tests nothing"
        );
        assert!(left_early > 0, "μ = {mu}: no step where Newton took over");
    }
}

#[test]
fn adaptive_regularisation_lets_newton_alone_solve_long_frictional_steps() {
    // The six discs at 0.02 m/s and 1950× the explicit limit, with μ = 0.3 and
    // frictionless: Newton alone (no fall-back) from each step's warm start, with the
    // adaptive ε (the default) and with ε fixed at its smallest value. The adaptive ε
    // must solve every problem, each to the exact laws (residual recomputed here); the
    // fixed ε must fail on some, or the case does not show what the adaptation is for.
    // Wherever both converge they agree as any two solutions do.
    let fixed = newton::Options {
        max_regularisation: newton::REGULARISATION,
        ..Default::default()
    };
    let adaptive = newton::Options::default();
    let mut fixed_failed = 0;
    for mu in [0.0, 0.3] {
        let mut s = compaction(6, 12.0, 0.02, mu, ContactSolver::Auto);
        let tol = s.settings.contact.tolerance;
        each_step_problem(&mut s, 20, |step, p, _, _| {
            let what = format!("μ = {mu}, step {step}");
            let (a, ra, oa) = newton_alone(p, &adaptive, tol);
            assert!(ra.converged, "{what}, adaptive ε: {oa:?}");
            let res = p.residual(&a, &what);
            assert!(res <= tol * (1.0 + 1e-9), "{what}: {res:.3e}");
            let (f, rf, _) = newton_alone(p, &fixed, tol);
            if rf.converged {
                assert_same_solution(p, &a, &f, tol, &format!("{what}, adaptive / fixed ε"));
            } else {
                fixed_failed += 1;
            }
        });
    }
    assert!(
        fixed_failed > 0,
        "the fixed ε solved every problem: the case tests nothing"
    );
}

/// A grid problem of `nx` × `ny` bodies a metre apart (body i + nx·j at (i, j) m): two
/// contacts with the right and two with the upper neighbour (their points halfway), two
/// with the floor wall on the bottom row, and one between the first and the last body of
/// every row (bodies in parts far apart). Random SPD blocks W_b = G Gᵀ/n + 0.1 I (G
/// uniform in [−1, 1]), u_free in [−1, 0.5] m/s normal and [−1, 1] tangential, bias in
/// [−0.3, 0.3] m/s, warm start inside the cone.
fn grid_problem(rng: &mut ChaCha8Rng, nx: usize, ny: usize, dims: usize, mu: f64) -> Problem {
    let nb = nx * ny;
    let mut blocks: Vec<Vec<(usize, f64)>> = vec![Vec::new(); nb];
    let (mut entries, mut contacts) = (Vec::new(), Vec::new());
    let mut pairs: Vec<(Option<usize>, usize, Vec2)> = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let b = i + nx * j;
            let at = Vec2::new(i as f64, j as f64);
            for _ in 0..2 {
                if i + 1 < nx {
                    pairs.push((Some(b + 1), b, at + Vec2::new(0.5, 0.0)));
                }
                if j + 1 < ny {
                    pairs.push((Some(b + nx), b, at + Vec2::new(0.0, 0.5)));
                }
                if j == 0 {
                    pairs.push((None, b, at - Vec2::new(0.0, 0.5)));
                }
            }
        }
        if nx > 2 {
            pairs.push((Some(nx * j + nx - 1), nx * j, Vec2::new(0.0, j as f64)));
        }
    }
    for (ci, &(a, b, point)) in pairs.iter().enumerate() {
        let mut e = vec![Entry {
            body: b,
            block: blocks[b].len(),
            sign: 1.0,
        }];
        blocks[b].push((ci, 1.0));
        let partner = match a {
            Some(a) => {
                e.push(Entry {
                    body: a,
                    block: blocks[a].len(),
                    sign: -1.0,
                });
                blocks[a].push((ci, -1.0));
                Partner::Body { body: a }
            }
            None => Partner::Wall { wall: 0 },
        };
        entries.push(e);
        let mut u_free = [rng.random_range(-1.0..0.5), 0.0];
        if dims == 2 {
            u_free[1] = rng.random_range(-1.0..1.0);
        }
        let rn: f64 = rng.random_range(0.0..0.5);
        let rt = if dims == 2 {
            mu * rn * rng.random_range(-1.0..1.0)
        } else {
            0.0
        };
        contacts.push(Contact {
            a: partner,
            b,
            marker: ci,
            point,
            weights_b: blank_weights(),
            weights_a: blank_weights(),
            normal: Vec2::new(0.0, 1.0),
            gap: 0.0,
            friction: mu,
            bias: rng.random_range(-0.3..0.3),
            wall_velocity: Vec2::zeros(),
            impulse: [rn, rt],
            u_free,
        });
    }
    let ops = spd_blocks(rng, blocks, dims);
    Problem {
        contacts,
        ops,
        entries,
        dims,
        masses: None,
    }
}

/// Runs `f` on a rayon pool of `threads` threads.
fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool")
        .install(f)
}

/// The bits of a solve: every impulse, and the report's sweeps and residual.
fn bits(c: &[Contact], rep: &ContactReport) -> (Vec<[u64; 2]>, usize, u64, bool) {
    let r = c
        .iter()
        .map(|c| [c.impulse[0].to_bits(), c.impulse[1].to_bits()])
        .collect();
    (r, rep.iterations, rep.residual.to_bits(), rep.converged)
}

#[test]
fn nlgs_in_parts_is_the_same_on_one_and_two_threads() {
    // 10 × 60 bodies: 600 carry contacts, so `solve` sweeps in parts (4 of them), and
    // every phase of the sweep holds enough contacts to run on two threads. Whatever the
    // parts, the sweep is one fixed Gauss–Seidel order: 1 and 2 threads must give the
    // same bits (impulses, sweeps, residual).
    assert!(nlgs::parts_for(600) >= 2);
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    for (dims, mu) in [(1, 0.0), (2, 0.3)] {
        let p = grid_problem(&mut rng, 10, 60, dims, mu);
        let settings = ContactSettings {
            tolerance: 1e-8,
            max_iterations: 20_000,
            ..Default::default()
        };
        for parts in [None, Some(3), Some(8)] {
            let run = |threads: usize| {
                on_threads(threads, || {
                    solved(&p, |c, o, e| match parts {
                        None => nlgs::solve(c, o, e, &settings),
                        Some(k) => nlgs::solve_in_parts(c, o, e, &settings, k),
                    })
                })
            };
            let ((c1, r1), (c2, r2)) = (run(1), run(2));
            let what = format!("d = {dims}, μ = {mu}, parts {parts:?}");
            assert!(r1.converged, "{what}: {r1:?}");
            assert!(
                bits(&c1, &r1) == bits(&c2, &r2),
                "{what}: 1 and 2 threads differ"
            );
        }
    }
}

#[test]
fn nlgs_in_parts_converges_to_the_velocities_of_the_serial_order() {
    // The parts only reorder the sweep: each order converges to the laws within the
    // tolerance, and any two such solutions have the same velocities within the bound of
    // `assert_same_solution` (derived from the tolerance and the problem).
    let mut rng = ChaCha8Rng::seed_from_u64(32);
    for (dims, mu) in [(1, 0.0), (2, 0.0), (2, 0.3)] {
        let p = grid_problem(&mut rng, 20, 15, dims, mu);
        for tol in [1e-4, 1e-10] {
            let settings = ContactSettings {
                tolerance: tol,
                max_iterations: 100_000,
                ..Default::default()
            };
            let what = format!("d = {dims}, μ = {mu}, tol = {tol:e}");
            let (serial, rs) = solved(&p, |c, o, e| nlgs::solve_in_parts(c, o, e, &settings, 1));
            assert!(rs.converged, "{what}, serial: {rs:?}");
            for k in [2, 5, 8] {
                let (x, rx) = solved(&p, |c, o, e| nlgs::solve_in_parts(c, o, e, &settings, k));
                let what = format!("{what}, {k} parts");
                assert!(rx.converged, "{what}: {rx:?}");
                assert_same_solution(&p, &x, &serial, tol, &what);
            }
        }
    }
}

/// Nonlinear Gauss–Seidel as it was before the parts: `sweeps` sweeps over the contacts
/// in their order, each solved exactly with the others frozen (`law::solve_local`), the
/// same arithmetic on z_b = W_b R_b.
fn serial_nlgs(p: &Problem, contacts: &mut [Contact], sweeps: usize, omega: f64) {
    let d = p.dims;
    let column = |b: usize, k: usize| {
        let n = p.ops[b].ncols();
        &p.ops[b].w[k * n..(k + 1) * n]
    };
    let add = |z: &mut [f64], b: usize, block: usize, r: [f64; 2]| {
        for (a, &ra) in r.iter().enumerate().take(d) {
            if ra != 0.0 {
                for (zi, wi) in z.iter_mut().zip(column(b, block * d + a)) {
                    *zi += wi * ra;
                }
            }
        }
    };
    let mut z: Vec<Vec<f64>> = p.ops.iter().map(|o| vec![0.0; o.ncols()]).collect();
    for (c, e) in contacts.iter().zip(&p.entries) {
        for en in e {
            add(&mut z[en.body], en.body, en.block, c.impulse);
        }
    }
    let mut wcc = vec![[[0.0; 2]; 2]; contacts.len()];
    for (w, e) in wcc.iter_mut().zip(&p.entries) {
        for en in e {
            let n = p.ops[en.body].ncols();
            for (a, wa) in w.iter_mut().enumerate().take(d) {
                for (b, wab) in wa.iter_mut().enumerate().take(d) {
                    *wab += p.ops[en.body].w[(en.block * d + b) * n + en.block * d + a];
                }
            }
        }
        if d == 1 {
            w[1][1] = 1.0;
        }
    }
    for _ in 0..sweeps {
        for (ci, c) in contacts.iter_mut().enumerate() {
            let mut u = c.u_free;
            for en in &p.entries[ci] {
                for (a, ua) in u.iter_mut().enumerate().take(d) {
                    *ua += z[en.body][en.block * d + a];
                }
            }
            let (w, r) = (wcc[ci], c.impulse);
            let q = [
                u[0] - w[0][0] * r[0] - w[0][1] * r[1],
                u[1] - w[1][0] * r[0] - w[1][1] * r[1],
            ];
            let rl = mpmcd::contact::law::solve_local(q, c.bias, w, c.friction, d == 2);
            let rn = [
                omega * rl[0] + (1.0 - omega) * r[0],
                omega * rl[1] + (1.0 - omega) * r[1],
            ];
            let rn = [rn[0].max(0.0), rn[1]];
            let delta = [rn[0] - r[0], rn[1] - r[1]];
            if delta[0] != 0.0 || delta[1] != 0.0 {
                for en in &p.entries[ci] {
                    add(&mut z[en.body], en.body, en.block, delta);
                }
                c.impulse = rn;
            }
        }
    }
}

#[test]
fn nlgs_keeps_the_serial_order_below_the_part_threshold() {
    // Below 2 × PART_BODIES bodies with contacts, `solve` sweeps the contacts in their
    // own order: after any number of sweeps its impulses are those of the plain serial
    // Gauss–Seidel, bit for bit, on 1 and 2 threads. (The tolerance 0 runs every sweep of
    // the cap.) With parts the order differs, and so do the bits.
    assert_eq!(nlgs::parts_for(2 * nlgs::PART_BODIES - 1), 1);
    assert_eq!(nlgs::parts_for(2 * nlgs::PART_BODIES), 2);
    assert_eq!(nlgs::parts_for(100 * nlgs::PART_BODIES), nlgs::MAX_PARTS);
    let mut rng = ChaCha8Rng::seed_from_u64(33);
    for (dims, mu, omega) in [(1, 0.0, 1.0), (2, 0.3, 1.0), (2, 0.3, 1.3)] {
        let p = grid_problem(&mut rng, 12, 10, dims, mu);
        let settings = ContactSettings {
            tolerance: 0.0,
            max_iterations: 40,
            relaxation: omega,
            ..Default::default()
        };
        let mut reference = p.contacts.clone();
        serial_nlgs(&p, &mut reference, settings.max_iterations, omega);
        let reference: Vec<[u64; 2]> = bits(&reference, &ContactReport::default()).0;
        let what = format!("d = {dims}, μ = {mu}, ω = {omega}");
        for threads in [1, 2] {
            let (c, rep) = on_threads(threads, || {
                solved(&p, |c, o, e| nlgs::solve(c, o, e, &settings))
            });
            assert_eq!(rep.iterations, settings.max_iterations, "{what}");
            assert!(bits(&c, &rep).0 == reference, "{what}, {threads} threads");
        }
        let (c, _) = solved(&p, |c, o, e| nlgs::solve_in_parts(c, o, e, &settings, 4));
        assert!(
            bits(&c, &ContactReport::default()).0 != reference,
            "{what}: 4 parts"
        );
    }
}
