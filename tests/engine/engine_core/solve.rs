//! The step's solve: the iteration matrix against finite differences of the residual
//! (small and finite kinematics), the momentum balance with walls, and the body's block
//! of the Delassus operator.

use crate::common::{
    assembled_stiffness, asymmetry, fd_stiffness, tangent_fd_error, tangent_params, Lcg,
    TangentDisc,
};
use mpmcd::body::Body;
use mpmcd::material::Material;
use mpmcd::math::{Mat2, Sym, Vec2};
use mpmcd::mpm::{BodySolver, Kinematics, StepParams};
use mpmcd::wall::{WallMotion, WallQuery};
use mpmcd::{Scene, SolverSettings};

use super::{elastic, elastic_law, von_mises, DENSITY};

// ---------------------------------------------------------------------------------------
// 3. Tangent vs finite differences
// ---------------------------------------------------------------------------------------

/// The assembled iteration matrix is the exact Jacobian of the residual, for an elastic
/// body and for a von Mises body in the plastic regime (H = 0 and H = 1 MPa), and for the
/// elastic body with the ghost penalty, at a non-uniform increment. The time step makes θ²h²K ~ 100 M so the check is on K.
#[test]
fn iteration_matrix_is_the_jacobian_of_the_residual() {
    let disc = TangentDisc::new(DENSITY);
    let sigma_y = 0.4e6;
    let mut rng = Lcg(99);
    let law = elastic_law();
    let mu = law.shear();
    let p = tangent_params(Kinematics::Small, 3.0);
    // Deviatoric strain along diag(1, −1) raising q by ~0.3σy (from q₀ = 0.95σy along
    // the same direction), a volumetric part, and a quadratic term that makes the strain
    // vary by ±30 % across the disc (`TangentDisc::field`).
    let e = 0.3 * sigma_y / (2.0 * 3f64.sqrt() * mu);
    let l = Mat2::new(e + 2e-4, 0.2 * e, 0.1 * e, -e + 2e-4);
    let b = 0.3 * e;
    let a0 = 0.95 * sigma_y / 3f64.sqrt();
    // The material cases without the ghost penalty, whose boundary-node stiffness
    // (~20β(λ + 2μ) on the diagonal) would otherwise dominate the comparison of the
    // plastic with the elastic tangent; then the elastic case with it.
    let cases: Vec<(&str, Material, f64)> = vec![
        ("elastic", elastic(), 0.0),
        ("von Mises H = 0", von_mises(sigma_y, 0.0), 0.0),
        ("von Mises H = 1 MPa", von_mises(sigma_y, 1e6), 0.0),
        ("elastic with ghost penalty β = 3", elastic(), 3.0),
    ];
    let mut k_elastic: Option<Vec<f64>> = None;
    for (name, mat, ghost) in &cases {
        let p = StepParams {
            ghost_penalty: *ghost,
            explicit_step: f64::INFINITY,
            ..p
        };
        // Pre-stress: pressure 1e5 Pa plus the deviator q₀ = 0.95σy along diag(1, −1).
        let body = disc.prestressed(&mut rng, |_| Sym::new(a0 - 1e5, -a0 - 1e5, 0.0, -1e5));
        let (mut s, v) = disc.on_grid(&body, &l, b, &p);
        s.residual(&body, mat, &v, &p);
        if mat.is_plastic() {
            // The regime is the intended one: every point yields, with its trial yield
            // function f = Δγ(3μ + H) at least 0.05σy from the kink, far beyond the FD
            // perturbation (~1e-6 of the increment).
            let h = match mat {
                Material::VonMises(vm) => vm.hardening,
                _ => unreachable!(),
            };
            let fmin = s
                .trial
                .iter()
                .map(|t| t.eq_plastic_strain * (3.0 * mu + h))
                .fold(f64::INFINITY, f64::min);
            assert!(
                fmin > 0.05 * sigma_y,
                "{name}: some point is near the kink: f = {fmin}"
            );
        }
        let (err, a) = tangent_fd_error(&body, mat, &mut s, &v, &p);
        let n = s.ndof();
        let kmax = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let mmax = s.mass.iter().fold(0.0f64, |m, x| m.max(*x));
        assert!(
            kmax > 10.0 * mmax,
            "stiffness part should dominate: {kmax} vs {mmax}"
        );
        // Associated flow, symmetric consistent tangent: M̂ symmetric to round-off.
        let asym = asymmetry(&a, n);
        assert!(asym < 1e-12 * kmax, "{name}: asymmetry {asym:e}");
        match &k_elastic {
            None => k_elastic = Some(a.clone()),
            Some(_) if *ghost > 0.0 => {}
            Some(ke) => {
                // The plastic tangent really differs from the elastic one (the check would
                // otherwise not test the return-mapping tangent).
                let diff = a
                    .iter()
                    .zip(ke)
                    .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
                assert!(
                    diff > 0.1 * kmax,
                    "{name}: plastic tangent ≈ elastic ({diff:e})"
                );
            }
        }
        println!("{name}: ndof {n}, FD vs M̂ max error {err:.2e} of max θ²h²K (tol 1e-6)");
        // FD error budget above: ~1e-10; a wrong factor anywhere in K is O(1e-2) or more.
        assert!(err < 1e-6, "{name}: FD error {err:e}");
    }
}

/// Finite kinematics: the assembled matrix is the symmetric part of the exact Jacobian.
/// The residual rotates the pre-stress with the step's rotation and takes the Hencky
/// increment, whose derivatives the material tangent D alone misses; the iteration
/// matrix keeps their symmetric part (it must stay symmetric for Cholesky and the
/// Delassus operator); the skew rest is of order |σ|/E and of the step's rotation.
#[test]
fn finite_kinematics_matrix_is_the_symmetric_part_of_the_jacobian() {
    let disc = TangentDisc::new(DENSITY);
    let sigma_y = 0.4e6;
    let mut rng = Lcg(7);
    let mu = elastic_law().shear();
    let p = tangent_params(Kinematics::Finite, 0.0);
    // A rotation of 0.1 rad with a stretch that raises q by ~0.3σy from the pre-stress
    // q₀ = 0.95σy, plus a quadratic part (as in the small-kinematics test above).
    let e = 0.3 * sigma_y / (2.0 * 3f64.sqrt() * mu);
    let (sn, cs) = 0.1f64.sin_cos();
    let l =
        Mat2::new(cs - 1.0, -sn, sn, cs - 1.0) + Mat2::new(e + 2e-4, 0.2 * e, 0.1 * e, -e + 2e-4);
    let b = 0.3 * e;
    let a0 = 0.95 * sigma_y / 3f64.sqrt();
    for (name, mat) in [
        ("elastic", elastic()),
        ("von Mises H = 1 MPa", von_mises(sigma_y, 1e6)),
    ] {
        let body = disc.prestressed(&mut rng, |_| Sym::new(a0 - 1e5, -a0 - 1e5, 0.3 * a0, -1e5));
        let (mut s, v) = disc.on_grid(&body, &l, b, &p);
        let a = assembled_stiffness(&body, &mat, &mut s, &v, &p);
        let fd = fd_stiffness(&body, &mat, &mut s, &v, &p);
        let n = s.ndof();
        let kmax = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let (mut err, mut skew): (f64, f64) = (0.0, 0.0);
        for i in 0..n {
            for j in 0..n {
                let sym = 0.5 * (fd[j * n + i] + fd[i * n + j]);
                err = err.max((a[j * n + i] - sym).abs() / kmax);
                skew = skew.max(0.5 * (fd[j * n + i] - fd[i * n + j]).abs() / kmax);
            }
        }
        println!(
            "{name}: ndof {n}, assembled vs sym(FD Jacobian) {err:.2e}, skew part of the Jacobian {skew:.2e} of max θ²h²K"
        );
        // The FD of the residual is good to ~1e-10 (see `fd_stiffness`) and the point
        // tangents' forward differences (step 1e-7) to ~1e-7 of D (measured 5e-8 elastic,
        // 1.3e-7 von Mises); without the correction (D on the Hencky increment alone) the
        // elastic error was 3.2e-2. 1e-5 separates the two by three orders.
        assert!(err < 1e-5, "{name}: assembled matrix vs sym(FD) {err:e}");
        // What is left to Newton, the skew part: the rotated pre-stress (|σ|/E ~ 3e-2)
        // and the step's rotation in the derivative of ln V (0.1 rad here); measured
        // 0.07–0.08. An O(1) skew part would mean the residual itself is wrong.
        assert!(skew < 0.2, "{name}: skew part {skew:e}");
    }
}

// ---------------------------------------------------------------------------------------
// 4. Momentum balance with walls
// ---------------------------------------------------------------------------------------

/// Top wall velocity ramping linearly from 0 to −`speed` over `ramp` seconds.
struct Ramp {
    speed: f64,
    ramp: f64,
}

impl WallMotion for Ramp {
    fn velocity(&mut self, q: &WallQuery) -> mpmcd::Result<Vec2> {
        Ok(Vec2::new(0.0, -self.speed * (q.time / self.ramp).min(1.0)))
    }
}

/// A disc squeezed between two frictionless walls: over every step the change of the
/// body's momentum equals the sum of the wall impulses on it, −(F_top + F_bottom)·h.
///
/// This is an exact discrete invariant of the linear (elastic) step: Σ m_p v_p =
/// Σ_I m_I v_I for FLIP and PIC, the internal forces sum to zero (Σ_I ∇N_I = 0), and the
/// one solve makes M(v − vⁿ) = h f_int + H r hold to the round-off of the Cholesky
/// solve. So only the contact impulses change the momentum.
#[test]
fn wall_impulses_balance_the_momentum_change() {
    let d = 0.06;
    let cells = 12.0;
    let dt = 1e-5;
    for flip in [1.0, 0.0] {
        let settings = SolverSettings {
            dt,
            flip,
            ..Default::default()
        };
        let mut s = Scene::new(d / cells, settings).unwrap();
        let m = s.add_material(elastic());
        s.add_disc(Vec2::new(0.0, d / 2.0), d / 2.0, m, Vec2::zeros())
            .unwrap();
        let bottom = s
            .add_wall(Vec2::new(0.0, 0.0), Vec2::new(0.0, 1.0), 0.0)
            .unwrap();
        let top = s
            .add_wall(Vec2::new(0.0, d), Vec2::new(0.0, -1.0), 0.0)
            .unwrap();
        s.walls[top].motion = Some(Box::new(Ramp {
            speed: 0.5,
            ramp: 1e-3,
        }));
        let mut worst: f64 = 0.0;
        let mut max_imp: f64 = 0.0;
        let mut loaded_steps = 0;
        // 400 steps: the walls touch the disc's contact markers (one per cell of boundary)
        // after closing the ~0.02-cell sagitta between them, so the bottom wall carries
        // load from about step 130 on.
        for _ in 0..400 {
            let p0 = s.bodies[0].momentum();
            s.step().unwrap();
            let dp = s.bodies[0].momentum() - p0;
            let (ft, fb) = (s.walls[top].force, s.walls[bottom].force);
            let imp = -(ft + fb) * dt;
            // Scale: the impulses in play, |F_top|h + |F_bottom|h (and the momentum).
            let scale = (ft.norm() + fb.norm()) * dt + s.bodies[0].momentum().norm();
            if scale == 0.0 {
                continue;
            }
            if ft.norm() > 0.0 && fb.norm() > 0.0 {
                loaded_steps += 1;
            }
            max_imp = max_imp.max((ft.norm() + fb.norm()) * dt);
            // Round-off of the sparse Cholesky solve: backward error ~1e-16·|M̂|·|v| per
            // dof, summed over ~700 dofs, against impulses of the same order as m|Δv|:
            // ~1e-12 relative. 1e-8 (the brief's bound) leaves a wide margin, while a
            // reaction sign error, a missing 1/h or a lost node impulse is O(1).
            let err = (dp - imp).norm() / scale;
            worst = worst.max(err);
            assert!(
                err < 1e-8,
                "step {}: Δp {dp:?} vs impulses {imp:?}: {err:e}",
                s.step_count
            );
            // Frictionless flat walls push along y only: no x momentum change.
            assert!(dp.x.abs() < 1e-8 * scale);
        }
        assert!(
            loaded_steps > 200,
            "both walls should carry load: {loaded_steps}"
        );
        assert!(s.walls[top].normal_force() > 0.0 && s.walls[bottom].normal_force() > 0.0);
        println!(
            "flip {flip}: impulse balance worst {worst:.2e} (tol 1e-8), max impulse {max_imp:.2e} N·s/m, \
             top {:.1} N/m, bottom {:.1} N/m",
            s.walls[top].normal_force(),
            s.walls[bottom].normal_force()
        );
    }
}

// ---------------------------------------------------------------------------------------
// 6. The body's block of the Delassus operator
// ---------------------------------------------------------------------------------------

/// The body's block of the Delassus operator, `BodySolver::compliance`, is HᵀM̂⁻¹H for
/// sparse columns H like a contact's (a direction spread over 4×4 nodes with spline-like
/// weights), on the banded factor (a disc 8 cells across) and on the sparse one (27 cells
/// across, with the banded limit lowered below its half-bandwidth so that the sparse path
/// runs on a body small enough to check densely): compared with a dense LU solve of the
/// assembled M̂. Both are backward-stable solves of the same SPD matrix, κ(M̂) ≲ 10⁶ here
/// (θ²h²K against M), so they agree to ~κ·ε ≈ 1e-10 of the largest entry; the bound is
/// 1e-8. W must also be symmetric to the same bound.
#[test]
fn body_compliance_is_the_delassus_block() {
    let mut rng = Lcg(7);
    for (radius, label) in [(0.012, "banded"), (0.04, "sparse")] {
        let cell = 3e-3;
        let center = Vec2::new(0.0505, 0.0497);
        let body = Body::disc(0, 0, DENSITY, center, radius, cell, 2, Vec2::zeros()).unwrap();
        let p = tangent_params(Kinematics::Small, 0.3);
        let mut s = BodySolver::default();
        s.banded_limit = Some(160);
        s.particle_to_grid(&body, cell, Vec2::zeros());
        let v = s.v_n.clone();
        s.residual(&body, &elastic(), &v, &p);
        s.assemble_iteration_matrix(&body, &p);
        let n = s.ndof();
        let a = nalgebra::DMatrix::from_column_slice(n, n, &s.iteration_matrix_dense());
        s.factorize_assembled(0, 0).unwrap();
        assert_eq!(
            s.sparse_pattern().is_some(),
            label == "sparse",
            "{label}: path"
        );
        // 12 contact-like columns: 16 consecutive-ish nodes from a random start.
        let cols: Vec<Vec<(usize, f64)>> = (0..12)
            .map(|_| {
                let first = ((rng.next() * 0.5 + 0.5) * (n / 2 - 20) as f64) as usize;
                let dir = Vec2::new(rng.next(), rng.next()).normalize();
                (0..16)
                    .flat_map(|k| {
                        let w = (1.0 + rng.next()) / 16.0;
                        let node = first + k + (k / 4) * 3;
                        [(2 * node, w * dir.x), (2 * node + 1, w * dir.y)]
                    })
                    .filter(|e| e.0 < n)
                    .collect()
            })
            .collect();
        let w = s.compliance(&cols);
        let m = cols.len();
        let mut h = nalgebra::DMatrix::zeros(n, m);
        for (c, col) in cols.iter().enumerate() {
            for &(dof, val) in col {
                h[(dof, c)] += val;
            }
        }
        let y = a.clone().lu().solve(&h).expect("M̂ is regular");
        let w_ref = h.transpose() * y;
        let wmax = w_ref.iter().fold(0.0f64, |x, v| x.max(v.abs()));
        for c in 0..m {
            for r in 0..m {
                let e = (w[c * m + r] - w_ref[(r, c)]).abs() / wmax;
                assert!(e < 1e-8, "{label}: W[{r}][{c}] off by {e:.1e} of max");
                let asym = (w[c * m + r] - w[r * m + c]).abs() / wmax;
                assert!(asym < 1e-8, "{label}: asymmetry {asym:.1e}");
            }
        }
    }
}
