//! Body-contact pairing study: the compaction of `scripts/compaction.rhai` (elastic,
//! frictionless by default) run through the Rust API with a chosen pairing and time step,
//! writing one CSV row per step: packing fraction, stress, NLGS sweeps, contacts, and how
//! deep each body's boundary markers sink into its partners (the larger body's into the
//! smaller one, and the other way), so that accuracy in dt can be traced to the contact.
//!
//! Run: cargo run --release -p mpmcd-studies --bin contact_pairing -- PAIRING RATIO [COUNT CELLS
//! FRICTION PHI_MAX OUT.csv], with PAIRING one_way | two_way and RATIO the time step in
//! units of the explicit limit cell/c_p. Prints a one-line summary (steps, CPU time, mean
//! sweeps per step, σ at Φ = 0.90 and 0.95, deepest overlaps in cells, overlap volume).
//! Optional environment variables for the diagnosis: SPEED (top wall, m/s, default 2),
//! THETA, FLIP, REL (contact relaxation), SPACING (contact markers between bodies, cells),
//! SWITCH_PHI (run at the explicit limit up to that
//! packing fraction, then at RATIO: the same starting state for every step size), NORETRY
//! (no adaptive retries: dt_min = dt, so every step is taken at the step asked for),
//! STRAY = wall | body (count only the points outside their own boundary within a cell of
//! a wall, or the others).
use mpmcd::compaction_box::CompactionBox;
use mpmcd::contact::BodyPairing;
use mpmcd::generate::packing::PackingSpec;
use mpmcd::material::{LinearElastic, Material};
use mpmcd::math::Vec2;
use mpmcd::names::Named;
use mpmcd::pipeline::StepReport;
use mpmcd::{Scene, SolverSettings};
use std::io::Write;

fn env_or(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .map(|v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name}={v}: not a number"))
        })
        .unwrap_or(default)
}

fn cpu_seconds() -> f64 {
    // SAFETY: getrusage only writes the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let t = |v: libc::timeval| v.tv_sec as f64 + v.tv_usec as f64 * 1e-6;
    t(u.ru_utime) + t(u.ru_stime)
}

/// Deepest signed-distance overlap (m, ≥ 0) of `p`'s markers inside `q`'s boundary.
fn depth(p: &mpmcd::body::Body, q: &mpmcd::body::Body, every: usize) -> f64 {
    let (lo, hi) = q.bounds();
    p.surface
        .iter()
        .step_by(every)
        .filter(|x| x.x >= lo.x && x.y >= lo.y && x.x <= hi.x && x.y <= hi.y)
        .filter_map(|x| mpmcd::body::signed_distance(&q.surface, x, f64::INFINITY))
        .map(|(d, _)| -d)
        .fold(0.0, f64::max)
}

/// σ at packing fraction `phi` by linear interpolation of the (increasing) Φ series.
fn at(phi: &[f64], sig: &[f64], t: f64) -> f64 {
    for k in 1..phi.len() {
        if phi[k] >= t && phi[k - 1] < t {
            let a = (t - phi[k - 1]) / (phi[k] - phi[k - 1]);
            return sig[k - 1] + a * (sig[k] - sig[k - 1]);
        }
    }
    f64::NAN
}

/// Worst per-step figures of a body contact's linearisation (in cells).
#[derive(Default)]
struct Linearisation {
    /// Deepest gap the linearisation predicts.
    lin: f64,
    /// Largest excess of the predicted over the actual end-of-step gap.
    geo: f64,
    /// Deepest sinking of a contact beyond the slop within a step.
    sink: f64,
}

/// For each body contact of the step: the gap its linearisation predicts (fixed normal,
/// the partner's boundary point carried with the partner's markers) and the actual
/// end-of-step gap; `prev` holds the boundaries at the start of the step.
fn linearisation(s: &Scene, prev: &[Vec<Vec2>], cell: f64, w: &mut Linearisation) {
    let (worst_lin, worst_geo, worst_sink) = (&mut w.lin, &mut w.geo, &mut w.sink);
    for c in &s.contacts {
        let mpmcd::contact::Partner::Body { body: a } = c.a else {
            continue;
        };
        let pa = &prev[a];
        let np = pa.len();
        // Nearest segment of the partner at the start.
        let (mut best, mut seg, mut tt) = (f64::INFINITY, 0, 0.0);
        for k in 0..np {
            let (p0, p1) = (pa[k], pa[(k + 1) % np]);
            let ab = p1 - p0;
            let t = ((c.point - p0).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
            let d = (c.point - (p0 + t * ab)).norm();
            if d < best {
                (best, seg, tt) = (d, k, t);
            }
        }
        let na = &s.bodies[a].surface;
        let moved = |q: &[Vec2]| q[seg] + tt * (q[(seg + 1) % np] - q[seg]);
        let da = moved(na) - moved(pa);
        let xb = s.bodies[c.b].surface[c.marker];
        let db = xb - c.point;
        let g_lin = c.gap + c.normal.dot(&(db - da));
        if let Some((g_end, _)) = mpmcd::body::signed_distance(na, &xb, f64::INFINITY) {
            *worst_lin = worst_lin.max(-g_lin / cell);
            let slop = s.settings.contact.slop_cells * cell;
            if g_lin < -slop {
                let sink = (c.gap.min(0.0) - g_lin) / cell;
                *worst_sink = worst_sink.max(sink);
            }
            *worst_geo = worst_geo.max((g_lin - g_end) / cell);
        }
    }
}

/// Deepest overlaps over the pairs of bodies (m): the larger body's markers in the
/// smaller one, the other way, and the smaller one's contact markers only.
fn pair_depths(s: &Scene) -> (f64, f64, f64) {
    let n = s.bodies.len();
    let (mut dl, mut ds, mut dc) = (0.0f64, 0.0f64, 0.0f64);
    for i in 0..n {
        let (alo, ahi) = s.bodies[i].bounds();
        for j in i + 1..n {
            let (blo, bhi) = s.bodies[j].bounds();
            if alo.x > bhi.x || alo.y > bhi.y || ahi.x < blo.x || ahi.y < blo.y {
                continue;
            }
            let (a, b) = (&s.bodies[i], &s.bodies[j]);
            let (small, large) = if a.surface.len() < b.surface.len() {
                (a, b)
            } else {
                (b, a)
            };
            dl = dl.max(depth(large, small, 1));
            ds = ds.max(depth(small, large, 1));
            dc = dc.max(depth(
                small,
                large,
                mpmcd::contact::detect::MARKERS_PER_CONTACT,
            ));
        }
    }
    (dl, ds, dc)
}

/// Contact markers of the step: deepest end-of-step overlap (m) of a marker that was a
/// contact with that partner, and of one that was not (a missed contact).
fn marker_depths(s: &Scene) -> (f64, f64) {
    let n = s.bodies.len();
    let listed: std::collections::HashSet<(usize, usize, usize)> = s
        .contacts
        .iter()
        .filter_map(|c| match c.a {
            mpmcd::contact::Partner::Body { body } => Some((body, c.b, c.marker)),
            _ => None,
        })
        .collect();
    let (mut d_in, mut d_out) = (0.0f64, 0.0f64);
    for a in 0..n {
        let (lo, hi) = s.bodies[a].bounds();
        for b in 0..n {
            if a == b {
                continue;
            }
            for (m, x) in s.bodies[b].surface.iter().enumerate().step_by(4) {
                if x.x < lo.x || x.y < lo.y || x.x > hi.x || x.y > hi.y {
                    continue;
                }
                if let Some((d, _)) =
                    mpmcd::body::signed_distance(&s.bodies[a].surface, x, f64::INFINITY)
                {
                    if listed.contains(&(a, b, m)) {
                        d_in = d_in.max(-d);
                    } else {
                        d_out = d_out.max(-d);
                    }
                }
            }
        }
    }
    (d_in, d_out)
}

/// Volume of material points outside their own body's boundary polyline (STRAY picks
/// those within a cell of a wall, or the others).
fn stray_volume(s: &Scene, cell: f64) -> f64 {
    s.bodies
        .iter()
        .map(|b| {
            b.points
                .position
                .iter()
                .zip(&b.points.volume)
                .filter(|(x, _)| {
                    mpmcd::body::signed_distance(&b.surface, x, f64::INFINITY)
                        .is_some_and(|(d, _)| d > 0.0)
                })
                .filter(|(x, _)| {
                    let near_wall = s.walls.iter().any(|w| w.distance(x) < cell);
                    match std::env::var("STRAY").as_deref() {
                        Ok("wall") => near_wall,
                        Ok("body") => !near_wall,
                        _ => true,
                    }
                })
                .map(|(_, v)| v)
                .sum::<f64>()
        })
        .sum()
}

/// The compaction box at the start of the study, and what the loop needs of it.
struct Setup {
    scene: Scene,
    /// Indices of the bottom and top walls.
    bottom: usize,
    top: usize,
    /// Width of the box (m).
    width: f64,
    /// The step asked for (RATIO × the explicit limit, s).
    dt: f64,
    /// SWITCH_PHI (0: none).
    switch: f64,
}

/// Packs `count` discs and builds their compaction box with the pairing, resolution and
/// friction asked for, and the environment's options.
fn setup(
    pairing: BodyPairing,
    ratio: f64,
    count: usize,
    cells: f64,
    friction: f64,
) -> mpmcd::Result<Setup> {
    let speed = env_or("SPEED", 2.0);
    let (d_min, d_max) = (2.0e-3, 4.0e-3);
    let spec = PackingSpec {
        count,
        d_min,
        d_max,
        ..Default::default()
    };
    let p = spec.generate()?;
    let mut settings = SolverSettings {
        dt: 1.0,
        flip: 0.0,
        ..Default::default()
    };
    settings.contact.pairing = pairing;
    settings.flip = env_or("FLIP", settings.flip);
    settings.contact.relaxation = env_or("REL", settings.contact.relaxation);
    // SPACING (cells): the spacing of the contact markers between bodies, 4 markers a cell.
    let spacing = env_or("SPACING", settings.contact.body_marker_spacing as f64 / 4.0);
    settings.contact.body_marker_spacing = (4.0 * spacing).round().max(1.0) as usize;
    settings.theta = std::env::var("THETA")
        .ok()
        .and_then(|v| v.parse().ok())
        .or(settings.theta);
    let material = Material::LinearElastic(LinearElastic::new(10e6, 0.45, 1000.0)?);
    let CompactionBox {
        scene: mut s,
        bottom,
        top,
        ..
    } = CompactionBox::new(&p, d_min, d_max, cells, material, settings, speed)?;
    let (lo, hi) = (p.box_min, p.box_max);
    s.friction = friction;
    for w in &mut s.walls {
        w.friction = friction;
    }
    let dt = ratio * s.explicit_limit();
    // SWITCH_PHI: run at the explicit limit up to that packing fraction, then at `dt`
    // (separates the compaction's history from the step's own error).
    let switch = env_or("SWITCH_PHI", 0.0);
    s.settings.dt = if switch > 0.0 { s.explicit_limit() } else { dt };
    if std::env::var("NORETRY").is_ok() {
        s.settings.dt_min = Some(s.settings.dt);
    }
    Ok(Setup {
        width: hi[0] - lo[0],
        scene: s,
        bottom,
        top,
        dt,
        switch,
    })
}

/// The command line: pairing, step ratio, disc count, resolution, friction, the packing
/// fraction to stop at, and the optional CSV path.
struct Args {
    pairing: BodyPairing,
    ratio: f64,
    count: usize,
    cells: f64,
    friction: f64,
    phi_max: f64,
    out: Option<String>,
}

/// Reads the positional arguments (defaults: one_way 1 30 6 0 0.97, no CSV).
fn args() -> Args {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let pairing = match args.first().map(String::as_str).unwrap_or("one_way") {
        "one_way" => BodyPairing::OneWay,
        "two_way" => BodyPairing::TwoWay,
        other => BodyPairing::parse(other).unwrap_or_else(|| panic!("pairing {other}")),
    };
    let num = |i: usize, d: f64| args.get(i).map(|a| a.parse().unwrap()).unwrap_or(d);
    Args {
        pairing,
        ratio: num(1, 1.0),
        count: num(2, 30.0) as usize,
        cells: num(3, 6.0),
        friction: num(4, 0.0),
        phi_max: num(5, 0.97),
        out: args.get(6).cloned(),
    }
}

/// What the study gathers over the steps: the CSV rows, the Φ and σ series, the worst
/// depths (cells), the NLGS sweeps, the CPU seconds spent on the diagnostics, and the
/// unconverged solves.
struct Run {
    csv: String,
    phis: Vec<f64>,
    sigs: Vec<f64>,
    worst_in: f64,
    worst_out: f64,
    sweeps: usize,
    worst_l: f64,
    worst_s: f64,
    worst_c: f64,
    cpu_diag: f64,
    worst_lin: Linearisation,
    unconverged: usize,
    /// Volume of points outside their own boundary after the last step (m²/m).
    stray_end: f64,
}

impl Run {
    /// Nothing gathered yet; the CSV holds its header.
    fn new() -> Run {
        Run {
            csv: String::from(
                "step,phi,stress,stress_top,kinetic_over_elastic_scale,sweeps,contacts,active,depth_large_in_small,depth_small_in_large,depth_small_contact_markers,overlap_volume,particle_volume,kinetic_energy,cpu_s\n",
            ),
            phis: Vec::new(),
            sigs: Vec::new(),
            worst_in: 0.0,
            worst_out: 0.0,
            sweeps: 0,
            worst_l: 0.0,
            worst_s: 0.0,
            worst_c: 0.0,
            cpu_diag: 0.0,
            worst_lin: Linearisation::default(),
            unconverged: 0,
            stray_end: 0.0,
        }
    }

    /// The diagnostics of the step just taken: updates the worst depths, adds its CSV row
    /// and returns its packing fraction and stress on the bottom wall (Pa).
    fn record_step(&mut self, st: &Setup, r: &StepReport, cpu0: f64) -> (f64, f64) {
        let (s, top, bottom, width) = (&st.scene, st.top, st.bottom, st.width);
        let cell = s.grid.cell;
        let t0 = cpu_seconds();
        let h = s.walls[top].point.y - s.walls[bottom].point.y;
        let phi = mpmcd::analysis::measure::particle_volume(s) / (width * h);
        let sigma = s.walls[bottom].normal_force() / width;
        self.sweeps += r.contact_iterations;
        let (dl, ds, dc) = pair_depths(s);
        let (d_in, d_out) = marker_depths(s);
        self.worst_in = self.worst_in.max(d_in / cell);
        self.worst_out = self.worst_out.max(d_out / cell);
        self.worst_l = self.worst_l.max(dl / cell);
        self.worst_s = self.worst_s.max(ds / cell);
        self.worst_c = self.worst_c.max(dc / cell);
        let ov = mpmcd::analysis::measure::overlap_volume(s);
        let stray = stray_volume(s, cell);
        self.stray_end = stray;
        self.cpu_diag += cpu_seconds() - t0;
        self.csv += &format!(
            "{},{phi:.6},{sigma:.6e},{:.6e},{:.4e},{},{},{},{:.5},{:.5},{:.5},{ov:.4e},{:.6e},{:.4e},{:.3}\n",
            s.step_count,
            s.walls[top].normal_force() / width,
            s.kinetic_energy() / (sigma.abs().max(1.0) * width * h),
            r.contact_iterations,
            r.contact.contacts,
            r.contact.active,
            dl / cell,
            ds / cell,
            dc / cell,
            mpmcd::analysis::measure::particle_volume(s),
            s.kinetic_energy(),
            cpu_seconds() - cpu0 - self.cpu_diag
        );
        (phi, sigma)
    }
}

/// Prints the one-line summary of the run, which took `cpu` seconds without the
/// diagnostics.
fn print_summary(a: &Args, st: &Setup, run: &Run, cpu: f64) {
    let (pairing, ratio, dt, s) = (a.pairing, a.ratio, st.dt, &st.scene);
    let Run {
        phis,
        sigs,
        worst_in,
        worst_out,
        sweeps,
        worst_l,
        worst_s,
        worst_c,
        worst_lin,
        unconverged,
        stray_end,
        ..
    } = run;
    println!(
        "{pairing:?} ratio {ratio} dt {dt:.3e} steps {} cpu {cpu:.1} s sweeps/step {:.1} \
         sigma(0.90) {:.4e} sigma(0.95) {:.4e} depth large-in-small {worst_l:.3} small-in-large {worst_s:.3} (contact markers {worst_c:.3}) cell, overlap volume {:.3e} m²/m at the end; contact markers listed {worst_in:.3} unlisted {worst_out:.3} cell; linearised gap deepest {:.3}, nonlinearity up to {:.3} cell; deepest sinking of a contact within a step {:.3} cell; NLGS unconverged {unconverged}; points outside their own boundary at the end {stray_end:.3e} m²/m",
        s.step_count,
        *sweeps as f64 / s.step_count as f64,
        at(phis, sigs, 0.90),
        at(phis, sigs, 0.95),
        mpmcd::analysis::measure::overlap_volume(s),
        worst_lin.lin,
        worst_lin.geo,
        worst_lin.sink,
    );
}

fn main() -> mpmcd::Result<()> {
    let a = args();
    let mut st = setup(a.pairing, a.ratio, a.count, a.cells, a.friction)?;
    let cell = st.scene.grid.cell;
    let mut run = Run::new();
    let cpu0 = cpu_seconds();
    loop {
        let s = &mut st.scene;
        let prev: Vec<Vec<Vec2>> = s.bodies.iter().map(|b| b.surface.clone()).collect();
        let r = s.step()?;
        if !r.contact.converged {
            run.unconverged += 1;
        }
        linearisation(s, &prev, cell, &mut run.worst_lin);
        let (phi, sigma) = run.record_step(&st, &r, cpu0);
        let s = &mut st.scene;
        if st.switch > 0.0 && phi >= st.switch {
            s.settings.dt = st.dt;
            if std::env::var("NORETRY").is_ok() {
                s.settings.dt_min = Some(st.dt);
            }
        }
        run.phis.push(phi);
        run.sigs.push(sigma);
        if phi >= a.phi_max || s.step_count > 20000 {
            break;
        }
    }
    let cpu = cpu_seconds() - cpu0 - run.cpu_diag;
    if let Some(path) = &a.out {
        std::fs::File::create(path)
            .unwrap()
            .write_all(run.csv.as_bytes())
            .unwrap();
    }
    print_summary(&a, &st, &run, cpu);
    Ok(())
}
