//! Profile of an assembly: discs in a box compressed by the top wall (through the Rust
//! API); prints per-step diagnostics (contacts, NLGS sweeps, V/V0 range) and the stage
//! times per step. Run: cargo run --release -p mpmcd-studies --bin profile_assembly -- 30 6
//! (arguments COUNT CELLS STEPS, default 30 6 20).
use mpmcd::compaction_box::CompactionBox;
use mpmcd::generate::{Packing, PackingSpec};
use mpmcd::material::{LinearElastic, Material};
use mpmcd::pipeline::StepReport;
use mpmcd::{Scene, SolverSettings};

/// The point volume ratios V/V0 after a step: the smallest, the body holding it and the
/// largest, with the largest von Mises stress (Pa).
struct PointExtremes {
    vmin: f64,
    vmax: f64,
    smax: f64,
    worst: usize,
}

/// Packs `count` discs and builds their compaction box at `cells` cells across the mean
/// diameter: the packing, the scene and the top wall's index.
fn setup(count: usize, cells: f64) -> mpmcd::Result<(Packing, Scene, usize)> {
    let spec = PackingSpec {
        count,
        ..Default::default()
    };
    let p = spec.generate()?;
    let settings = SolverSettings {
        dt: 2.37e-6, // the explicit limit cell/c_p of this scene, as compaction.rhai
        flip: 0.0,
        ..Default::default()
    };
    let material = Material::LinearElastic(LinearElastic::new(10e6, 0.45, 1000.0)?);
    let CompactionBox { scene: s, top, .. } =
        CompactionBox::new(&p, spec.d_min, spec.d_max, cells, material, settings, 2.0)?;
    Ok((p, s, top))
}

/// The smallest and largest V/V0 over all points, the body of the smallest, and the
/// largest von Mises stress.
fn point_extremes(s: &Scene) -> PointExtremes {
    let mut vmin = f64::INFINITY;
    let mut vmax: f64 = 0.0;
    let mut smax: f64 = 0.0;
    let mut worst = 0;
    for b in &s.bodies {
        for i in 0..b.points.len() {
            let q = b.points.volume[i] / b.points.volume0[i];
            if q < vmin {
                vmin = q;
                worst = b.id;
            }
            vmax = vmax.max(q);
            smax = smax.max(b.points.state[i].stress.von_mises());
        }
    }
    PointExtremes {
        vmin,
        vmax,
        smax,
        worst,
    }
}

/// Prints the body `worst` (centre, radius, its point of smallest V/V0) and the loaded
/// contacts within 2.5 cells of that point.
fn print_worst_body(s: &Scene, worst: usize) {
    let b = &s.bodies[worst];
    let (mut qi, mut qm) = (0, f64::INFINITY);
    for i in 0..b.points.len() {
        let q = b.points.volume[i] / b.points.volume0[i];
        if q < qm {
            qm = q;
            qi = i;
        }
    }
    let c = b.center_of_mass();
    println!(
        "body {} center ({:.3e},{:.3e}) r {:.3e} worst point ({:.3e},{:.3e}) q {:.3}",
        worst,
        c.x,
        c.y,
        (b.volume() / std::f64::consts::PI).sqrt(),
        b.points.position[qi].x,
        b.points.position[qi].y,
        qm
    );
    let h = s.grid.cell;
    for ct in s.contacts.iter().filter(|ct| {
        ct.b == worst || matches!(ct.a, mpmcd::contact::Partner::Body{body, ..} if body == worst)
    }) {
        let x = ct.point;
        if (x - b.points.position[qi]).norm() < 2.5 * h && ct.impulse[0] > 0.0 {
            println!("  node ({:+.2},{:+.2})h from pt, a {:?} b {} n ({:+.2},{:+.2}) gap {:+.3}h r {:.2e}", (x.x-b.points.position[qi].x)/h, (x.y-b.points.position[qi].y)/h, ct.a, ct.b, ct.normal.x, ct.normal.y, ct.gap/h, ct.impulse[0]);
        }
    }
}

/// Prints the volume of points outside their own boundary, the polygon area against the
/// point volume, and the packing fraction (with and without overlap) and the stress on
/// the bottom wall.
fn print_packing(s: &Scene, p: &Packing, top: usize) {
    let h = s.walls[top].point.y - p.box_min[1];
    let area = h * (p.box_max[0] - p.box_min[0]);
    let vs = mpmcd::analysis::measure::particle_volume(s);
    let ov = mpmcd::analysis::measure::overlap_volume(s);
    let mut outside = 0.0;
    let mut area_poly = 0.0;
    let mut area_pts = 0.0;
    for b in &s.bodies {
        area_poly += b.surface_area();
        area_pts += b.volume();
        for (x, v) in b.points.position.iter().zip(&b.points.volume) {
            if let Some((d, _)) = mpmcd::body::signed_distance(&b.surface, x, f64::INFINITY) {
                if d > 0.0 {
                    outside += v;
                }
            }
        }
    }
    println!(
        "SELF points outside own boundary {:.4} of volume; polygon area / point volume {:.4}",
        outside / area_pts,
        area_poly / area_pts
    );
    println!(
        "PHI step {} phi {:.4} overlap {:.4} (phi without overlap {:.4}) sigma {:.3e}",
        s.step_count,
        vs / area,
        ov / area,
        (vs - ov) / area,
        s.walls[0].normal_force() / (p.box_max[0] - p.box_min[0])
    );
}

/// Prints a step's contacts, NLGS sweeps and residual, V/V0 range and largest stress and
/// contact impulse.
fn print_step(s: &Scene, r: &StepReport, e: &PointExtremes, rmax: f64) {
    println!("step {} contacts {} active {} nlgs {} res {:.1e} V/V0 [{:.3}, {:.3}] body {} vm_max {:.3e} rmax {:.3e}", s.step_count, r.contact.contacts, r.contact.active, r.contact.iterations, r.contact.residual, e.vmin, e.vmax, e.worst, e.smax, rmax);
}

/// Prints the wall time per step and each stage's time per step over `steps` steps
/// taking `elapsed` seconds, and the solver summary.
fn print_times(s: &Scene, elapsed: f64, steps: usize) {
    println!("{:.4} s/step", elapsed / steps as f64);
    for st in mpmcd::pipeline::Stage::ALL {
        println!(
            "  {:20} {:8.4} s/step",
            st.name(),
            s.counters.seconds(st) / steps as f64
        );
    }
    println!("{}", s.solver_summary());
}

fn main() -> mpmcd::Result<()> {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse().unwrap())
        .collect();
    let count = *args.first().unwrap_or(&30.0) as usize;
    let cells = *args.get(1).unwrap_or(&6.0);
    let steps = *args.get(2).unwrap_or(&20.0) as usize;
    let (p, mut s, top) = setup(count, cells)?;
    println!("bodies {} points {}", s.bodies.len(), s.point_count());
    let t0 = std::time::Instant::now();
    for _ in 0..steps {
        let r = match s.step() {
            Ok(r) => r,
            Err(e) => {
                println!("{e}");
                break;
            }
        };
        let e = point_extremes(&s);
        let rmax = s.contacts.iter().map(|c| c.impulse[0]).fold(0.0, f64::max);
        if std::env::var("DBG").is_ok() && e.vmin < 0.3 {
            print_worst_body(&s, e.worst);
            break;
        }
        if s.step_count % 100 == 0 {
            print_packing(&s, &p, top);
        }
        if s.step_count % 10 == 0 || e.vmin < 0.5 {
            print_step(&s, &r, &e, rmax);
        }
    }
    print_times(&s, t0.elapsed().as_secs_f64(), steps);
    Ok(())
}
