//! The output directory of a run: VTK series of points and walls, `history.csv`, plots.
//! Builds the io layer's plain frames from the scene; every file is written whole
//! (write, then rename), so a run that fails keeps valid files.

use std::path::{Component, Path, PathBuf};
use std::time::Instant;

use crate::contact::Partner;
use crate::error::{Error, Result};
use crate::io::history::{History, Row};
use crate::io::vtk::{
    ContactFrame, ForceChainFrame, OutlineFrame, ParticleFrame, Precision, VtkOptions, VtkSeries,
    WallFrame,
};
use crate::scene::Scene;

/// Seconds between two rewrites of `history.csv` during a run.
const HISTORY_FLUSH_SECONDS: f64 = 2.0;

pub struct Output {
    dir: PathBuf,
    history: History,
    particles: VtkSeries,
    outlines: VtkSeries,
    walls: VtkSeries,
    contacts: Option<VtkSeries>,
    force_chains: Option<VtkSeries>,
    /// Write `contacts.pvd` (one point per contact) and `force_chains.pvd` (one line per
    /// force-carrying pair) with each VTK snapshot.
    pub write_contacts: bool,
    /// Encoding of the VTK frames (zlib, `Float32` unless the script asks otherwise).
    vtk: VtkOptions,
    /// While set, [`Output::flush`] writes nothing (`--resume` replays the script up to
    /// its checkpoint without touching `history.csv`).
    pub hold_flush: bool,
    /// VTK frames written since the last checkpoint.
    pub frames_since_checkpoint: u64,
    last_flush: Instant,
    started: Instant,
}

impl Output {
    /// Prepares `dir` (refusing a non-empty one unless `force`).
    pub fn create(dir: &Path, force: bool) -> Result<Output> {
        crate::io::atomic::prepare_output_dir(dir, force)?;
        Output::open(dir)
    }

    /// An output in a directory already prepared by [`Output::create`] or
    /// `prepare_output_dir` (a script's scenes share the run's directory).
    pub fn open(dir: &Path) -> Result<Output> {
        crate::io::atomic::ensure_dir(dir)?;
        Ok(Output {
            dir: dir.to_path_buf(),
            history: History::new(dir.join("history.csv")),
            particles: VtkSeries::new(dir, "particles")?,
            outlines: VtkSeries::new(dir, "outlines")?,
            walls: VtkSeries::new(dir, "walls")?,
            contacts: None,
            force_chains: None,
            write_contacts: false,
            vtk: VtkOptions::default(),
            hold_flush: false,
            frames_since_checkpoint: 0,
            last_flush: Instant::now(),
            started: Instant::now(),
        })
    }

    /// Reopens the output directory of an interrupted run (`--resume`) without clearing
    /// it: the VTK series are read back from their `.pvd` and the frames after `step`
    /// dropped; the history starts empty (see [`Output::set_history`]) and the rows on
    /// disk are returned, to be cut at the checkpoint. Flushing is held.
    pub fn reopen(dir: &Path, step: u64) -> Result<(Output, Option<History>)> {
        // Temporary files of writes that the interrupted run did not finish: in the
        // directory, its checkpoint folder and the frame folders of its series.
        crate::io::atomic::remove_temp_files(dir)?;
        crate::io::atomic::remove_temp_files(dir.join(crate::checkpoint::CHECKPOINT_DIR))?;
        for name in ["particles", "walls", "outlines", "contacts", "force_chains"] {
            crate::io::atomic::remove_temp_files(dir.join(name))?;
        }
        let series = |name: &str| -> Result<Option<VtkSeries>> {
            if !dir.join(format!("{name}.pvd")).is_file() {
                return Ok(None);
            }
            let mut s = VtkSeries::resume(dir, name)?;
            s.truncate_after(step)?;
            Ok(Some(s))
        };
        let particles = match series("particles")? {
            Some(s) => s,
            None => VtkSeries::new(dir, "particles")?,
        };
        let walls = match series("walls")? {
            Some(s) => s,
            None => VtkSeries::new(dir, "walls")?,
        };
        let outlines = match series("outlines")? {
            Some(s) => s,
            None => VtkSeries::new(dir, "outlines")?,
        };
        let path = dir.join("history.csv");
        let on_disk = if path.is_file() {
            Some(History::load(&path)?)
        } else {
            None
        };
        let out = Output {
            dir: dir.to_path_buf(),
            history: History::new(&path),
            particles,
            outlines,
            walls,
            contacts: series("contacts")?,
            force_chains: series("force_chains")?,
            write_contacts: false,
            vtk: VtkOptions::default(),
            hold_flush: true,
            frames_since_checkpoint: 0,
            last_flush: Instant::now(),
            started: Instant::now(),
        };
        Ok((out, on_disk))
    }

    /// The rows recorded so far.
    pub fn history(&self) -> &History {
        &self.history
    }

    /// Replaces the recorded rows (resume from a checkpoint).
    pub fn set_history(&mut self, h: History) {
        self.history = h;
    }

    /// Wall-clock seconds of the run so far, as in the `wall_s` column.
    pub fn wall_seconds(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// Continues the `wall_s` column from `s` seconds (resume).
    pub fn set_wall_seconds(&mut self, s: f64) {
        let d = std::time::Duration::from_secs_f64(s.max(0.0));
        self.started = Instant::now().checked_sub(d).unwrap_or_else(Instant::now);
    }

    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// A file name inside the output directory; refuses absolute paths and `..`.
    pub fn path_inside(&self, name: &str) -> Result<PathBuf> {
        path_inside(&self.dir, name)
    }

    /// Appends one history row: the base columns from the scene's last step, then `values`.
    pub fn record(&mut self, scene: &Scene, values: Vec<(String, f64)>) -> Result<()> {
        // The size of the step just taken (adaptive stepping may have reduced it).
        let dt = if scene.last.dt > 0.0 {
            scene.last.dt
        } else {
            scene.step_size.current_dt
        };
        let mut row = Row::new(scene.step_count, scene.time, dt);
        row.retries = scene.last.retries;
        row.newton_iters = scene.last.newton_iterations;
        row.contact_iters = scene.last.contact_iterations;
        row.wall_s = self.started.elapsed().as_secs_f64();
        row.values = values;
        self.history.push(row)
    }

    /// Values of one history column so far (NaN where a row lacks it).
    pub fn column(&self, name: &str) -> Result<Vec<f64>> {
        self.history
            .column(name)
            .map(|c| c.into_iter().map(|v| v.unwrap_or(f64::NAN)).collect())
            .ok_or_else(|| Error::BadParameter {
                name: name.into(),
                message: format!(
                    "no history column `{name}`; columns: {}",
                    self.history.columns().join(", ")
                ),
            })
    }

    /// Rewrites `history.csv` when the last rewrite is older than a few seconds.
    pub fn maybe_flush(&mut self) -> Result<()> {
        if self.last_flush.elapsed().as_secs_f64() >= HISTORY_FLUSH_SECONDS {
            self.flush()?;
        }
        Ok(())
    }

    pub fn flush(&mut self) -> Result<()> {
        if self.hold_flush {
            return Ok(());
        }
        self.last_flush = Instant::now();
        if self.history.is_empty() {
            return Ok(());
        }
        self.history.flush()
    }

    /// Floating-point type of the later VTK frames of every series.
    pub fn set_vtk_precision(&mut self, precision: Precision) -> Result<()> {
        self.vtk.precision = precision;
        self.particles.set_options(self.vtk)?;
        self.outlines.set_options(self.vtk)?;
        self.walls.set_options(self.vtk)?;
        if let Some(c) = self.contacts.as_mut() {
            c.set_options(self.vtk)?;
        }
        if let Some(c) = self.force_chains.as_mut() {
            c.set_options(self.vtk)?;
        }
        Ok(())
    }

    /// Writes one VTK frame of the points, the body outlines and the walls (and the
    /// contacts when asked).
    pub fn write_vtk(&mut self, scene: &Scene) -> Result<()> {
        let step = scene.step_count;
        self.frames_since_checkpoint += 1;
        self.particles.write(step, &particle_frame(scene))?;
        self.outlines.write(step, &outline_frame(scene))?;
        self.walls.write(step, &wall_frame(scene))?;
        if self.write_contacts {
            if self.contacts.is_none() {
                self.contacts =
                    Some(VtkSeries::new(&self.dir, "contacts")?.with_options(self.vtk)?);
            }
            let f = contact_frame(scene);
            self.contacts.as_mut().expect("created").write(step, &f)?;
            if self.force_chains.is_none() {
                self.force_chains =
                    Some(VtkSeries::new(&self.dir, "force_chains")?.with_options(self.vtk)?);
            }
            let f = force_chain_frame(scene);
            self.force_chains
                .as_mut()
                .expect("created")
                .write(step, &f)?;
        }
        Ok(())
    }
}

/// `name` inside `dir`, its parent directories created; refuses absolute paths, `..`
/// and symbolic links that lead out of `dir`.
pub fn path_inside(dir: &Path, name: &str) -> Result<PathBuf> {
    let p = Path::new(name);
    let ok = !name.is_empty() && p.components().all(|c| matches!(c, Component::Normal(_)));
    if !ok {
        return Err(Error::BadParameter {
            name: "file".into(),
            message: format!(
                "`{name}` must be a relative path inside the output directory (no `..`, not absolute)"
            ),
        });
    }
    let full = dir.join(p);
    // A symbolic link inside the output directory must not lead out of it: the
    // nearest existing ancestor must resolve to a place inside the directory.
    let mut existing = full.parent().unwrap_or(dir).to_path_buf();
    while !existing.exists() && existing.pop() {}
    let inside = match (existing.canonicalize(), dir.canonicalize()) {
        (Ok(p), Ok(d)) => p.starts_with(d),
        _ => false,
    };
    let is_link = full
        .symlink_metadata()
        .map(|m| m.file_type().is_symlink())
        .unwrap_or(false);
    if !inside || is_link {
        return Err(Error::BadParameter {
            name: "file".into(),
            message: format!("`{name}` leads out of the output directory through a symbolic link"),
        });
    }
    if let Some(parent) = full.parent() {
        crate::io::atomic::ensure_dir(parent)?;
    }
    Ok(full)
}

/// All material points of the scene.
pub fn particle_frame(scene: &Scene) -> ParticleFrame {
    let n = scene.point_count();
    let mut f = ParticleFrame {
        time: scene.time,
        ..Default::default()
    };
    f.position.reserve(n);
    for b in &scene.bodies {
        let p = &b.points;
        for i in 0..p.len() {
            f.position.push([p.position[i].x, p.position[i].y]);
            f.body.push(b.id as u32);
            f.velocity.push([p.velocity[i].x, p.velocity[i].y]);
            f.displacement
                .push([p.displacement[i].x, p.displacement[i].y]);
            let s = p.state[i].stress;
            f.stress.push([s.xx, s.yy, s.xy, s.zz]);
            f.von_mises.push(s.von_mises());
            f.plastic_strain.push(p.state[i].eq_plastic_strain);
            f.volume.push(p.volume[i]);
        }
    }
    f
}

/// Each body's boundary polyline with the volume averages over its points of the stress
/// and of the von Mises stress.
pub fn outline_frame(scene: &Scene) -> OutlineFrame {
    let mut f = OutlineFrame {
        time: scene.time,
        ..Default::default()
    };
    // A body without a closed outline (fewer than 3 markers) is not drawn.
    for b in scene.bodies.iter().filter(|b| b.surface.len() >= 3) {
        let p = &b.points;
        let (mut s, mut vm, mut v) = ([0.0; 4], 0.0, 0.0);
        for i in 0..p.len() {
            let (st, w) = (p.state[i].stress, p.volume[i]);
            for (acc, x) in s.iter_mut().zip([st.xx, st.yy, st.xy, st.zz]) {
                *acc += w * x;
            }
            vm += w * st.von_mises();
            v += w;
        }
        let inv = if v > 0.0 { 1.0 / v } else { 0.0 };
        f.polygons
            .push(b.surface.iter().map(|x| [x.x, x.y]).collect());
        f.body.push(b.id as u32);
        f.mean_stress.push(s.map(|x| x * inv));
        f.mean_von_mises.push(vm * inv);
    }
    f
}

/// The force-carrying pairs of the last step: its contacts with a positive normal
/// impulse, grouped by pair (a body pair whatever its contacts' direction), forces = the
/// impulses over that step's size. Body centres are volume-weighted means of the points.
pub fn force_chain_frame(scene: &Scene) -> ForceChainFrame {
    use std::collections::BTreeMap;
    let h = if scene.last.dt > 0.0 {
        scene.last.dt
    } else {
        scene.settings.dt
    };
    let centre = |b: usize| {
        let p = &scene.bodies[b].points;
        let (mut c, mut v) = (crate::math::Vec2::zeros(), 0.0);
        for i in 0..p.len() {
            c += p.volume[i] * p.position[i];
            v += p.volume[i];
        }
        if v > 0.0 {
            c / v
        } else {
            c
        }
    };
    // Per pair: Σ fn, the total force (on the second body of a body pair, on the body of
    // a wall pair), Σ fn·x (for the force-weighted contact point) and the contact count.
    struct Acc {
        normal: f64,
        force: crate::math::Vec2,
        weighted_point: crate::math::Vec2,
        count: u32,
    }
    let mut pairs: BTreeMap<(i64, i64), Acc> = BTreeMap::new();
    for c in scene.contacts.iter().filter(|c| c.impulse[0] > 0.0) {
        let fnormal = c.impulse[0] / h;
        // Force on body b.
        let f = (c.impulse[0] * c.normal + c.impulse[1] * c.tangent()) / h;
        let (key, f) = match c.a {
            Partner::Body { body } if body < c.b => ((body as i64, c.b as i64), f),
            Partner::Body { body } => ((c.b as i64, body as i64), -f),
            Partner::Wall { wall } => ((c.b as i64, -1 - wall as i64), f),
        };
        let e = pairs.entry(key).or_insert(Acc {
            normal: 0.0,
            force: crate::math::Vec2::zeros(),
            weighted_point: crate::math::Vec2::zeros(),
            count: 0,
        });
        e.normal += fnormal;
        e.force += f;
        e.weighted_point += fnormal * c.point;
        e.count += 1;
    }
    let mut f = ForceChainFrame {
        time: scene.time,
        ..Default::default()
    };
    for ((a, b), acc) in pairs {
        let from = centre(a as usize);
        let to = if b >= 0 {
            centre(b as usize)
        } else {
            acc.weighted_point / acc.normal
        };
        f.segments.push([[from.x, from.y], [to.x, to.y]]);
        f.bodies.push([a, b]);
        f.normal_force.push(acc.normal);
        f.force.push(acc.force.norm());
        f.contacts.push(acc.count);
    }
    f
}

/// Walls as segments spanning the bodies' extent.
pub fn wall_frame(scene: &Scene) -> WallFrame {
    let mut lo = crate::math::Vec2::new(f64::INFINITY, f64::INFINITY);
    let mut hi = -lo;
    for b in &scene.bodies {
        let (l, h) = b.bounds();
        lo = lo.inf(&l);
        hi = hi.sup(&h);
    }
    let half = if lo.x.is_finite() {
        0.6 * (hi - lo).norm()
    } else {
        1.0
    };
    let mut f = WallFrame {
        time: scene.time,
        ..Default::default()
    };
    for w in &scene.walls {
        let t = crate::math::Vec2::new(-w.normal.y, w.normal.x);
        let center = if lo.x.is_finite() {
            let c = 0.5 * (lo + hi);
            // Project the bodies' centre on the wall line.
            c - w.distance(&c) * w.normal
        } else {
            w.point
        };
        let h = if w.draw_half_length > 0.0 {
            w.draw_half_length
        } else {
            half
        };
        let a = center - h * t;
        let b = center + h * t;
        f.segments.push(([a.x, a.y], [b.x, b.y]));
        f.force.push([w.force.x, w.force.y]);
        f.id.push(w.id as u32);
    }
    f
}

/// Contacts of the last step that carry an impulse.
pub fn contact_frame(scene: &Scene) -> ContactFrame {
    let mut f = ContactFrame {
        time: scene.time,
        ..Default::default()
    };
    // Impulses of the last step over that step's size.
    let h = if scene.last.dt > 0.0 {
        scene.last.dt
    } else {
        scene.settings.dt
    };
    for c in scene.contacts.iter().filter(|c| c.impulse[0] > 0.0) {
        let x = c.point;
        f.position.push([x.x, x.y]);
        f.normal.push([c.normal.x, c.normal.y]);
        f.normal_force.push(c.impulse[0] / h);
        f.tangential_force.push(c.impulse[1] / h);
        let a = match c.a {
            Partner::Body { body, .. } => body as i64,
            Partner::Wall { wall } => -1 - wall as i64,
        };
        f.bodies.push([a, c.b as i64]);
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A run killed while writing its checkpoint or a frame leaves temporary files
    /// behind; reopening its directory for `--resume` removes them, in the directory, in
    /// `checkpoint/` and in the frame folders, and keeps every other file.
    #[test]
    fn reopen_removes_the_temporary_files_of_a_killed_run() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let ckpt = dir.join(crate::checkpoint::CHECKPOINT_DIR);
        let frames = dir.join("particles");
        std::fs::create_dir_all(&ckpt).unwrap();
        std::fs::create_dir_all(&frames).unwrap();
        let stale = [
            dir.join(".history.csv.mpmcd-tmp.7.1"),
            ckpt.join(".latest.ckpt.mpmcd-tmp.7.2"),
            frames.join(".step_000010.vtu.mpmcd-tmp.7.3"),
        ];
        for p in &stale {
            std::fs::write(p, b"partial").unwrap();
        }
        let kept = ckpt.join(crate::checkpoint::LATEST_FILE);
        std::fs::write(&kept, b"checkpoint").unwrap();
        Output::reopen(dir, 0).unwrap();
        for p in &stale {
            assert!(!p.exists(), "{} left behind", p.display());
        }
        assert_eq!(std::fs::read(&kept).unwrap(), b"checkpoint");
    }
}
