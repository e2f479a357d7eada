//! The anti-locking option (`Volumetric::FBar`, issue 7 case 1): the projected volumetric
//! strain must keep the consistency of the formulation — exact tangent (finite
//! differences), no stress under rigid motion, the same uniform stress as the standard
//! strain in a patch test — and the plan must say what the step does. The disc squeeze
//! that shows the locking itself is `tests/engine/stability/hard_cases.rs` case 1. Tolerances are justified
//! next to each assert.

use crate::common;
use common::{
    asymmetry, node_x, tangent_fd_error, tangent_params, velocity_for_increment, Lcg, TangentDisc,
};
use mpmcd::body::Body;
use mpmcd::material::{LinearElastic, Material, Volumetric, VonMises};
use mpmcd::math::{Mat2, Sym, Vec2};
use mpmcd::mpm::{BodySolver, Kinematics, StepParams};

const YOUNG: f64 = 10e6;
const DENSITY: f64 = 1000.0;

fn law(poisson: f64) -> LinearElastic {
    LinearElastic::new(YOUNG, poisson, DENSITY)
        .unwrap()
        .with_volumetric(Volumetric::FBar)
}

/// With small kinematics the B-bar strain is linear in Δu and the material tangent is
/// consistent, so the assembled matrix (which couples 6×6 nodes per point through the
/// projection) is the exact Jacobian, elastic and plastic.
#[test]
fn fbar_iteration_matrix_is_the_jacobian_of_the_residual() {
    let disc = TangentDisc::new(DENSITY);
    let cell = disc.cell;
    let sigma_y = 0.4e6;
    let mut rng = Lcg(7);
    let el = law(0.49);
    let mu = el.shear();
    let p = tangent_params(Kinematics::Small, 3.0);
    // Deviatoric strain raising q by ~0.3σy from q₀ = 0.95σy, a volumetric part and a
    // quadratic term that makes the volumetric strain vary across the disc (so the
    // projection does something), plus random nodal noise of 10 % of the strain.
    let e = 0.3 * sigma_y / (2.0 * 3f64.sqrt() * mu);
    let l = Mat2::new(e + 2e-5, 0.2 * e, 0.1 * e, -e + 2e-5);
    let b = 0.3 * e;
    let a0 = 0.95 * sigma_y / 3f64.sqrt();
    for (name, mat) in [
        ("elastic", Material::LinearElastic(el.clone())),
        (
            "von Mises H = 1 MPa",
            Material::VonMises(VonMises::new(el.clone(), sigma_y, 1e6).unwrap()),
        ),
    ] {
        // Pre-stress: a pressure 1e5 Pa ± 2e4 Pa from point to point (the start pressure
        // is projected too, a shift independent of Δu) plus the deviator q₀ = 0.95σy along
        // diag(1, −1).
        let body = disc.prestressed(&mut rng, |rng| {
            let pr = -1e5 + 2e4 * rng.next();
            Sym::new(a0 + pr, -a0 + pr, 0.0, pr)
        });
        let mut s = BodySolver::default();
        s.particle_to_grid_with(&body, cell, Vec2::zeros(), Volumetric::FBar);
        let du: Vec<Vec2> = s
            .nodes
            .iter()
            .map(|n| {
                disc.field(&l, b, node_x(*n, cell))
                    + Vec2::new(rng.next(), rng.next()) * (0.1 * e * cell)
            })
            .collect();
        let v = velocity_for_increment(&s, &du, &p);
        let (err, a) = tangent_fd_error(&body, &mat, &mut s, &v, &p);
        let n = s.ndof();
        let kmax = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let asym = asymmetry(&a, n);
        println!("{name}: FD error {err:.2e}, asymmetry {:.2e}", asym / kmax);
        // FD truncation ≲ 1e-12 and round-off ≲ 1e-10 of the entries (see
        // `tangent_fd_error`); a wrong or missing projection term is O(1) of the
        // volumetric stiffness, i.e. ≳ 1e-2 of kmax.
        assert!(err < 1e-6, "{name}: tangent error {err:e}");
        // B̄ᵀ D B̄ with a symmetric D is symmetric to round-off.
        assert!(asym < 1e-12 * kmax, "{name}: asymmetry {asym:e}");
    }
}

/// Stress of the isotropic plane-strain law for a strain `e` (tensor, zz = 0).
fn stress_of(el: &LinearElastic, e: &Mat2) -> Sym {
    el.stress_increment(&Sym::new(
        e[(0, 0)],
        e[(1, 1)],
        0.5 * (e[(0, 1)] + e[(1, 0)]),
        0.0,
    ))
}

fn sym_max(a: &Sym) -> f64 {
    [a.xx, a.yy, a.xy, a.zz]
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()))
}

fn solver_for(body: &Body, cell: f64, vol: Volumetric) -> BodySolver {
    let mut s = BodySolver::default();
    s.particle_to_grid_with(body, cell, Vec2::zeros(), vol);
    s
}

/// Rigid motion is stress-free with the option on: a translation with either kinematics
/// (∇Δu = 0 by the partition of unity), and a finite rotation (0.4 rad) with finite
/// kinematics (F = R, J = J̄ = 1, so F̄ = R); the point volumes are unchanged.
#[test]
fn rigid_motion_is_stress_free_with_fbar() {
    let cell = 2e-3;
    let center = Vec2::new(0.0213, 0.0187);
    let body0 = Body::disc(0, 0, DENSITY, center, 0.01, cell, 2, Vec2::zeros()).unwrap();
    let mat = Material::LinearElastic(law(0.499));
    let (s_, c_) = 0.4f64.sin_cos();
    let rot = Mat2::new(c_, -s_, s_, c_);
    let cases: [(&str, Kinematics, Mat2); 3] = [
        ("translation, small", Kinematics::Small, Mat2::zeros()),
        ("translation, finite", Kinematics::Finite, Mat2::zeros()),
        (
            "rotation 0.4 rad, finite",
            Kinematics::Finite,
            rot - Mat2::identity(),
        ),
    ];
    for (name, kinematics, l) in cases {
        let mut body = body0.clone();
        let p = StepParams {
            dt: 1e-4,
            theta: 1.0,
            flip: 1.0,
            kinematics,
            gravity: Vec2::zeros(),
            ghost_penalty: 3.0,
            ghost_hold: 0.0,
            explicit_step: f64::INFINITY,
        };
        let mut s = solver_for(&body, cell, Volumetric::FBar);
        let t = Vec2::new(1.3e-3, -0.7e-3);
        let du: Vec<Vec2> = s
            .nodes
            .iter()
            .map(|n| t + l * (node_x(*n, cell) - center))
            .collect();
        let v = velocity_for_increment(&s, &du, &p);
        s.residual(&body, &mat, &v, &p);
        let vol0 = body.points.volume.clone();
        s.grid_to_particle(&mut body, &v, &p, cell);
        // The scale of a stress: E times the rotation's "strain" |R − I| ≈ 0.4 (what a
        // small-strain or a broken F̄ would produce), or E·|t|/cell for a translation.
        // Round-off: ∇Δu sums 16 terms ~ |Δu|/cell, error ~1e-15 of that; 1e-9 E is far
        // below any real defect.
        let worst = body
            .points
            .state
            .iter()
            .map(|st| sym_max(&st.stress))
            .fold(0.0f64, f64::max);
        assert!(worst < 1e-9 * YOUNG, "{name}: stress {worst:e} Pa");
        let dv = body
            .points
            .volume
            .iter()
            .zip(&vol0)
            .map(|(a, b)| (a - b).abs() / b)
            .fold(0.0f64, f64::max);
        // det R = 1 to round-off (cos² + sin²), and the projection of 1 is 1.
        assert!(dv < 1e-12, "{name}: volume change {dv:e}");
    }
}

/// Patch test: a uniform strain (any linear Δu field) gives the same stress with the
/// option as without, at every point (the projection of a uniform θ or J is itself), and
/// the same volume update det(I + L). Both kinematics; L mixes volumetric, deviatoric and
/// rotational parts. This is the consistency condition of B-bar / F-bar: a method that
/// changes the uniform state would not converge.
#[test]
fn uniform_strain_gives_the_standard_stress_with_fbar() {
    let cell = 2e-3;
    let center = Vec2::new(0.0213, 0.0187);
    let body = Body::disc(0, 0, DENSITY, center, 0.01, cell, 2, Vec2::zeros()).unwrap();
    let el = law(0.49);
    let standard = Material::LinearElastic(el.clone().with_volumetric(Volumetric::Standard));
    let fbar = Material::LinearElastic(el.clone());
    let l = Mat2::new(-2e-3, 4e-4, -1e-4, 1.5e-3);
    for kinematics in [Kinematics::Small, Kinematics::Finite] {
        let p = StepParams {
            dt: 1e-4,
            theta: 0.5,
            flip: 1.0,
            kinematics,
            gravity: Vec2::zeros(),
            ghost_penalty: 3.0,
            ghost_hold: 0.0,
            explicit_step: f64::INFINITY,
        };
        let mut out = Vec::new();
        for (mat, vol) in [(&standard, Volumetric::Standard), (&fbar, Volumetric::FBar)] {
            let mut b = body.clone();
            let mut s = solver_for(&b, cell, vol);
            let du: Vec<Vec2> = s
                .nodes
                .iter()
                .map(|n| l * (node_x(*n, cell) - center))
                .collect();
            let v = velocity_for_increment(&s, &du, &p);
            s.residual(&b, mat, &v, &p);
            s.grid_to_particle(&mut b, &v, &p, cell);
            out.push(b);
        }
        let exact = stress_of(&el, &(0.5 * (l + l.transpose())));
        let scale = sym_max(&exact);
        // Small kinematics integrates the body's mean spin φ = ½(L_yx − L_xy) exactly:
        // the volume ratio is det(I + L + A), A = R(φ) − I − φJ (implicit::SpinCorrection).
        let a = if kinematics == Kinematics::Small {
            let phi = 0.5 * (l[(1, 0)] - l[(0, 1)]);
            let (sn, cs) = phi.sin_cos();
            Mat2::new(cs - 1.0, phi - sn, sn - phi, cs - 1.0)
        } else {
            Mat2::zeros()
        };
        let det = (Mat2::identity() + l + a).determinant();
        for q in 0..body.points.len() {
            let (a, b) = (&out[0].points, &out[1].points);
            let d = a.state[q].stress.sub(&b.state[q].stress);
            // Both evaluate the same uniform ∇Δu to round-off (~1e-14 relative, see
            // engine_core's patch test); the projection adds one weighted mean of equal
            // values. 1e-9 is far below the O(1) error of a wrong projection.
            assert!(
                sym_max(&d) < 1e-9 * scale,
                "{kinematics:?}: point {q}: F-bar stress differs from standard by {:e} Pa",
                sym_max(&d)
            );
            let ev = (b.volume[q] - det * body.points.volume[q]).abs() / body.points.volume[q];
            assert!(ev < 1e-12, "{kinematics:?}: point {q}: volume error {ev:e}");
        }
        if kinematics == Kinematics::Small {
            // And the stress is the exact one (small strain).
            for st in &out[1].points.state {
                assert!(sym_max(&st.stress.sub(&exact)) < 1e-9 * scale);
            }
        }
    }
}

/// Top wall speed (m/s) reached over a linear ramp of 1 ms.
struct Ramp(f64);
impl mpmcd::wall::WallMotion for Ramp {
    fn velocity(&mut self, q: &mpmcd::wall::WallQuery) -> mpmcd::Result<Vec2> {
        Ok(Vec2::new(0.0, -self.0 * (q.time / 1e-3).min(1.0)))
    }
}

/// The paper's disc (D = 60 mm, 12 cells across) between two frictionless walls, the top
/// one moving down at 0.5 m/s.
///
/// Finite kinematics runs without the ghost penalty. With it (β = 3) the von Mises disc's
/// Newton loop reaches its cap in some steps and they are retried (570 steps instead of
/// 186 with the standard strain, 704 with F-bar): the residual falls to ~2e-8 in two
/// iterations and then only by ×0.92 per iteration, just above the tolerance 1e-8. The
/// finite-kinematics matrix is the symmetric part of the Jacobian (engine_core), so what
/// is left is a slow mode of the skew part (the rotated pre-stress). A known open problem
/// of that option, not of the volumetric projection tested here.
fn squeeze(material: Material, kinematics: Kinematics) -> (mpmcd::Scene, usize) {
    let d = 0.06;
    let cell = d / 12.0;
    let gap = 0.05 * cell;
    let mut s = mpmcd::Scene::new(
        cell,
        mpmcd::SolverSettings {
            dt: 1e-4,
            flip: 0.0,
            kinematics,
            ghost_penalty: match kinematics {
                Kinematics::Small => 1.0,
                Kinematics::Finite => 0.0,
            },
            ..Default::default()
        },
    )
    .unwrap();
    let m = s.add_material(material);
    s.add_disc(Vec2::new(0.0, d / 2.0), d / 2.0, m, Vec2::zeros())
        .unwrap();
    s.add_wall(Vec2::new(0.0, -gap), Vec2::new(0.0, 1.0), 0.0)
        .unwrap();
    let top = s
        .add_wall(Vec2::new(0.0, d + gap), Vec2::new(0.0, -1.0), 0.0)
        .unwrap();
    s.walls[top].motion = Some(Box::new(Ramp(0.5)));
    (s, top)
}

/// The plan announces the option; an elastic body with it and small kinematics keeps the
/// single linear solve per step (B-bar is linear in Δu), and von Mises plasticity with it
/// converges in a few Newton iterations (the tangent is the exact Jacobian, see above;
/// quadratic convergence needs 2–4 iterations from the previous step's state, and the
/// contact active set may add some).
#[test]
fn plan_and_newton_iterations_with_fbar() {
    let (mut s, top) = squeeze(Material::LinearElastic(law(0.499)), Kinematics::Small);
    let plan = s.plan();
    assert!(plan.anti_locking && !plan.newton, "{plan:?}");
    while s.walls[top].travel < 0.05 * 0.06 {
        let r = s.step().unwrap();
        assert_eq!(r.newton_iterations, 1, "linear step solved more than once");
    }
    for kinematics in [Kinematics::Small, Kinematics::Finite] {
        let mut means = Vec::new();
        for vol in [Volumetric::Standard, Volumetric::FBar] {
            let vm = VonMises::new(law(0.45).with_volumetric(vol), 0.4e6, 1e6).unwrap();
            let (mut s, top) = squeeze(Material::VonMises(vm), kinematics);
            assert!(s.plan().newton && s.plan().anti_locking == (vol == Volumetric::FBar));
            let (mut steps, mut its, mut worst) = (0usize, 0usize, 0usize);
            while s.walls[top].travel < 0.15 * 0.06 {
                let r = s.step().unwrap();
                assert_eq!(
                    r.retries, 0,
                    "{kinematics:?} {vol:?}: step {steps} was retried"
                );
                steps += 1;
                its += r.newton_iterations;
                worst = worst.max(r.newton_iterations);
            }
            let plastic = mpmcd::analysis::measure::plastic_fraction(&s);
            let mean = its as f64 / steps as f64;
            println!(
                "von Mises {vol:?}, {kinematics:?}: {steps} steps, Newton iterations mean {mean:.2}, max {worst}; plastic fraction {plastic:.2}"
            );
            assert!(
                plastic > 0.2,
                "{kinematics:?} {vol:?}: the disc should yield: {plastic}"
            );
            means.push(mean);
        }
        // Small kinematics: both tangents are exact, so F-bar converges like the standard
        // strain (measured 1.74 and 1.74 per step); finite kinematics: the matrix keeps
        // only the symmetric part of the Jacobian (with F-bar not even all of that), so
        // both need more (6.5 and 6.6 per step), F-bar no more than standard.
        // 25 % + 0.5 iteration leaves room for the different contact history.
        assert!(
            means[1] <= 1.25 * means[0] + 0.5,
            "{kinematics:?}: Newton iterations per step {:.2} with F-bar vs {:.2}",
            means[1],
            means[0]
        );
        if kinematics == Kinematics::Small {
            assert!(
                means[1] < 4.0,
                "consistent tangent: {:.2} iterations per step",
                means[1]
            );
        }
    }
}

/// The script key: `volumetric: "fbar"` reaches the material and the plan; any other
/// value is a script error that names the key and its allowed values.
#[test]
fn script_key_sets_the_option_and_rejects_other_values() {
    let dir = tempfile::tempdir().unwrap();
    let run = |body: &str| {
        let f = dir.path().join("case.rhai");
        std::fs::write(&f, body).unwrap();
        std::process::Command::new(env!("CARGO_BIN_EXE_mpmcd"))
            .arg("--plan")
            .arg(&f)
            .arg("--out")
            .arg(dir.path().join("out"))
            .output()
            .unwrap()
    };
    let scene = r#"
let s = scene(#{ cell: 0.01, dt: 1.0e-4 });
s.add_disc(#{ center: [0.0, 0.05], radius: 0.05, material: mat });
s.add_wall(#{ point: [0.0, 0.0], normal: [0.0, 1.0] });
s.run_until(|st| true);
"#;
    let ok = run(&format!(
        "let mat = von_mises(#{{ young: 1.0e6, poisson: 0.49, yield_stress: 1.0e4, volumetric: \"fbar\" }});\nif mat.volumetric != \"fbar\" {{ throw \"not set\"; }}\n{scene}"
    ));
    let out = String::from_utf8_lossy(&ok.stdout).to_string();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(
        out.lines()
            .any(|l| l.trim_start().starts_with("anti-locking") && l.contains("yes")),
        "{out}"
    );
    let bad = run(&format!(
        "let mat = elastic(#{{ young: 1.0e6, poisson: 0.49, volumetric: \"bbar\" }});\n{scene}"
    ));
    let err = String::from_utf8_lossy(&bad.stderr).to_string();
    assert!(!bad.status.success());
    assert!(
        err.contains("volumetric") && err.contains("\"standard\"") && err.contains("\"fbar\""),
        "{err}"
    );
}

/// The start pressure is projected too: at a zero increment each point's mean stress
/// tr σ/3 becomes the volume-weighted mean of its cell (so the pressure is the projection
/// of the total volume change, not a sum of projected increments), its deviator is
/// untouched, Σ V tr σ is kept, and the elastic energy Σ V p²/(2K) can only fall
/// (Jensen's inequality).
#[test]
fn start_pressure_is_cell_averaged() {
    let cell = 2e-3;
    let center = Vec2::new(0.0213, 0.0187);
    let mut body = Body::disc(0, 0, DENSITY, center, 0.01, cell, 2, Vec2::zeros()).unwrap();
    let mut rng = Lcg(3);
    for st in body.points.state.iter_mut() {
        let p = 1e5 * rng.next();
        st.stress = Sym::new(p + 3e4 * rng.next(), p - 2e4, 1e4 * rng.next(), p);
    }
    let el = law(0.45);
    let mat = Material::LinearElastic(el.clone());
    let p = StepParams {
        dt: 1e-4,
        theta: 0.5,
        flip: 1.0,
        kinematics: Kinematics::Small,
        gravity: Vec2::zeros(),
        ghost_penalty: 3.0,
        ghost_hold: 0.0,
        explicit_step: f64::INFINITY,
    };
    let mut s = solver_for(&body, cell, Volumetric::FBar);
    let du = vec![Vec2::zeros(); s.nodes.len()];
    let v = velocity_for_increment(&s, &du, &p);
    s.residual(&body, &mat, &v, &p);
    let pts = &body.points;
    let key = |x: &Vec2| [(x.x / cell).floor() as i64, (x.y / cell).floor() as i64];
    let mut cells: std::collections::HashMap<[i64; 2], (f64, f64)> = Default::default();
    for q in 0..pts.len() {
        let e = cells.entry(key(&pts.position[q])).or_default();
        e.0 += pts.volume[q];
        e.1 += pts.volume[q] * pts.state[q].stress.trace() / 3.0;
    }
    let (mut before, mut after, mut e0, mut e1) = (0.0, 0.0, 0.0, 0.0);
    let k = el.bulk();
    for q in 0..pts.len() {
        let (vol, sum) = cells[&key(&pts.position[q])];
        let (old, new) = (pts.state[q].stress, s.trial[q].stress);
        // Round-off of a weighted mean of ~1e5 Pa values: 1e-9 Pa·(1e5) is generous.
        assert!(
            (new.trace() / 3.0 - sum / vol).abs() < 1e-4,
            "point {q}: mean stress"
        );
        assert!(
            sym_max(&new.dev().sub(&old.dev())) < 1e-6,
            "point {q}: deviator changed"
        );
        before += pts.volume[q] * old.trace();
        after += pts.volume[q] * new.trace();
        e0 += pts.volume[q] * (old.trace() / 3.0).powi(2) / (2.0 * k);
        e1 += pts.volume[q] * (new.trace() / 3.0).powi(2) / (2.0 * k);
    }
    assert!((after - before).abs() < 1e-12 * before.abs().max(1e-300) + 1e-12);
    assert!(
        e1 <= e0 * (1.0 + 1e-12),
        "volumetric energy grew: {e0:e} → {e1:e}"
    );
}
