//! Tests of the VTK series: round trips through vtkio, the `.pvd`, resume, and the
//! Python readers.

use std::fs;
use std::path::Path;

use super::*;

fn particle_frame(n: usize, time: f64) -> ParticleFrame {
    let f = |i: usize, k: f64| (i as f64 + 1.0) * k;
    ParticleFrame {
        time,
        position: (0..n).map(|i| [f(i, 1e-3), f(i, -2e-3)]).collect(),
        body: (0..n).map(|i| (i % 3) as u32).collect(),
        velocity: (0..n).map(|i| [f(i, 0.1), f(i, -0.2)]).collect(),
        displacement: (0..n).map(|i| [f(i, 1e-6), f(i, 2e-6)]).collect(),
        stress: (0..n)
            .map(|i| {
                [
                    f(i, 1.0e5),
                    f(i, -3.3e5) + 0.1234567891,
                    f(i, 7.0e3),
                    f(i, 1.1e5),
                ]
            })
            .collect(),
        von_mises: (0..n).map(|i| f(i, 2.5e5)).collect(),
        plastic_strain: (0..n).map(|i| f(i, 1e-3)).collect(),
        volume: (0..n).map(|i| f(i, 1e-8)).collect(),
    }
}

#[test]
fn particle_vtu_round_trip_through_vtkio() {
    let tmp = tempfile::tempdir().unwrap();
    let frame = particle_frame(5, 0.25);
    let mut s = VtkSeries::new(tmp.path(), "particles")
        .unwrap()
        .with_options(VtkOptions::EXACT)
        .unwrap();
    let path = s.write(7, &frame).unwrap();
    assert_eq!(path, tmp.path().join("particles/step_000007.vtu"));

    let d = read_vtu(&path).unwrap();
    assert_eq!(d.points.len(), 5);
    assert_eq!(d.points[2], [3e-3, -6e-3, 0.0]);
    assert_eq!(d.cell_types, vec![1u8; 5]);
    assert_eq!(d.offsets, vec![1, 2, 3, 4, 5]);
    let names: Vec<&str> = d.point_data.iter().map(|a| a.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "body",
            "velocity",
            "displacement",
            "stress",
            "von_mises",
            "plastic_strain",
            "volume"
        ]
    );
    let st = d.point_array("stress").unwrap();
    assert_eq!(st.num_comp, 9);
    let [xx, yy, xy, zz] = frame.stress[3];
    assert_eq!(st.tuple(3), &[xx, xy, 0.0, xy, yy, 0.0, 0.0, 0.0, zz]);
    assert_eq!(d.point_array("velocity").unwrap().num_comp, 3);
    assert_eq!(
        d.point_array("body").unwrap().values,
        vec![0.0, 1.0, 2.0, 0.0, 1.0]
    );

    // Typed read-back is exact (Float64 throughout).
    let back = ParticleFrame::read_vtu(&path, 0.25).unwrap();
    assert_eq!(back, frame);
}

#[test]
fn compressed_frames_read_back_identically() {
    let tmp = tempfile::tempdir().unwrap();
    let frame = particle_frame(50, 1.0);
    let mut s = VtkSeries::new(tmp.path(), "particles")
        .unwrap()
        .with_options(VtkOptions {
            compression: 6,
            precision: Precision::Float64,
        })
        .unwrap();
    let path = s.write(0, &frame).unwrap();
    let text = fs::read_to_string(&path).unwrap();
    assert!(text.contains("vtkZLibDataCompressor"));
    assert_eq!(ParticleFrame::read_vtu(&path, 1.0).unwrap(), frame);
}

/// `frame` with every float rounded to the nearest `f32` (Rust's `as` conversion, an
/// independent path from vtkio's encoding).
fn rounded_to_f32(frame: &ParticleFrame) -> ParticleFrame {
    let r = |x: f64| x as f32 as f64;
    let r2 = |v: &[[f64; 2]]| v.iter().map(|p| [r(p[0]), r(p[1])]).collect();
    ParticleFrame {
        time: frame.time,
        position: r2(&frame.position),
        body: frame.body.clone(),
        velocity: r2(&frame.velocity),
        displacement: r2(&frame.displacement),
        stress: frame.stress.iter().map(|s| s.map(r)).collect(),
        von_mises: frame.von_mises.iter().map(|&x| r(x)).collect(),
        plastic_strain: frame.plastic_strain.iter().map(|&x| r(x)).collect(),
        volume: frame.volume.iter().map(|&x| r(x)).collect(),
    }
}

/// The default encoding: zlib-compressed `Float32`, read back as the frame rounded to
/// `f32`, and smaller than a quarter of the uncompressed `Float64` file (Float32 alone
/// halves the arrays, base64 is the same for both, the z and zero tensor components
/// compress away).
#[test]
fn default_frames_are_compressed_float32() {
    let tmp = tempfile::tempdir().unwrap();
    let frame = particle_frame(2000, 1.0);
    let mut s = VtkSeries::new(tmp.path(), "particles").unwrap();
    assert_eq!(s.options(), VtkOptions::default());
    let path = s.write(0, &frame).unwrap();
    let text = fs::read_to_string(&path).unwrap();
    assert!(text.contains("vtkZLibDataCompressor"), "compressed");
    assert!(text.contains("type=\"Float32\""), "Float32 arrays");
    assert!(!text.contains("type=\"Float64\""), "no Float64 array");
    let back = ParticleFrame::read_vtu(&path, 1.0).unwrap();
    assert_eq!(back, rounded_to_f32(&frame));
    assert_ne!(back, frame, "the test frame has values that f32 rounds");
    let exact = encode_vtu(&frame, VtkOptions::EXACT).unwrap();
    let small = fs::metadata(&path).unwrap().len() as usize;
    assert!(4 * small < exact.len(), "{small} vs {} bytes", exact.len());
}

/// `plastic_strain` is left out of a frame where it is zero at every point and reads
/// back as zero; a frame where one point has yielded writes it.
#[test]
fn all_zero_plastic_strain_is_left_out() {
    let tmp = tempfile::tempdir().unwrap();
    let mut frame = particle_frame(10, 0.0);
    frame.plastic_strain = vec![0.0; 10];
    let mut s = VtkSeries::new(tmp.path(), "particles").unwrap();
    let path = s.write(0, &frame).unwrap();
    assert!(read_vtu(&path)
        .unwrap()
        .point_array("plastic_strain")
        .is_none());
    let back = ParticleFrame::read_vtu(&path, 0.0).unwrap();
    assert_eq!(back.plastic_strain, vec![0.0; 10]);
    frame.plastic_strain[3] = 1e-3;
    let path = s.write(1, &frame).unwrap();
    let a = read_vtu(&path).unwrap();
    let ps = a.point_array("plastic_strain").unwrap();
    assert_eq!(ps.values[3], 1e-3f32 as f64);
    assert_eq!(ps.values.iter().filter(|&&v| v != 0.0).count(), 1);
}

#[test]
fn wall_and_contact_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let walls = WallFrame {
        time: 0.0,
        segments: vec![([0.0, 0.0], [0.06, 0.0]), ([0.0, 0.06], [0.06, 0.06])],
        force: vec![[0.0, 12.5], [0.0, -12.5]],
        id: vec![0, 1],
    };
    let mut ws = VtkSeries::new(tmp.path(), "walls").unwrap();
    let d = read_vtu(ws.write(0, &walls).unwrap()).unwrap();
    assert_eq!(d.points.len(), 4);
    assert_eq!(d.cell_types, vec![3, 3]);
    assert_eq!(d.connectivity, vec![0, 1, 2, 3]);
    assert_eq!(d.offsets, vec![2, 4]);
    assert_eq!(d.cell_array("force").unwrap().tuple(1), &[0.0, -12.5, 0.0]);
    assert_eq!(d.cell_array("id").unwrap().values, vec![0.0, 1.0]);

    let contacts = ContactFrame {
        time: 0.0,
        position: vec![[0.01, 0.0]],
        normal: vec![[0.0, 1.0]],
        normal_force: vec![3.0],
        tangential_force: vec![0.5],
        bodies: vec![[-1, 4]],
    };
    let mut cs = VtkSeries::new(tmp.path(), "contacts").unwrap();
    let d = read_vtu(cs.write(0, &contacts).unwrap()).unwrap();
    assert_eq!(d.point_array("bodies").unwrap().values, vec![-1.0, 4.0]);
    assert_eq!(d.point_array("force").unwrap().values, vec![-0.5, 3.0, 0.0]);
}

/// Outlines: one polygon per body, its vertices in order, per-body cell data.
#[test]
fn outline_frames_are_polygons_with_body_data() {
    let tmp = tempfile::tempdir().unwrap();
    let square = |x0: f64| vec![[x0, 0.0], [x0 + 1.0, 0.0], [x0 + 1.0, 1.0], [x0, 1.0]];
    let frame = OutlineFrame {
        time: 0.5,
        polygons: vec![square(0.0), vec![[3.0, 0.0], [4.0, 0.0], [3.5, 2.0]]],
        body: vec![0, 1],
        mean_stress: vec![[-1.0e5, -2.0e5, 3.0e4, -0.9e5], [0.0; 4]],
        mean_von_mises: vec![1.5e5, 0.0],
    };
    let mut s = VtkSeries::new(tmp.path(), "outlines").unwrap();
    let d = read_vtu(s.write(0, &frame).unwrap()).unwrap();
    assert_eq!(d.cell_types, vec![7, 7], "VTK_POLYGON");
    let text = fs::read_to_string(s.frame_path(0)).unwrap();
    assert!(
        text.contains("type=\"Int64\" Name=\"offsets\""),
        "meshio needs signed offsets"
    );
    assert_eq!(d.offsets, vec![4, 7]);
    assert_eq!(d.connectivity, (0..7).collect::<Vec<u64>>());
    assert_eq!(d.points[5], [4.0, 0.0, 0.0]);
    assert_eq!(d.cell_array("body").unwrap().values, vec![0.0, 1.0]);
    let st = d.cell_array("mean_stress").unwrap();
    let r = |x: f64| x as f32 as f64;
    assert_eq!(
        st.tuple(0),
        &[
            r(-1.0e5),
            r(3.0e4),
            0.0,
            r(3.0e4),
            r(-2.0e5),
            0.0,
            0.0,
            0.0,
            r(-0.9e5)
        ]
    );
    assert_eq!(
        d.cell_array("mean_von_mises").unwrap().values,
        vec![1.5e5, 0.0]
    );

    let mut bad = frame.clone();
    bad.body.pop();
    assert!(encode_vtu(&bad, VtkOptions::default()).is_err());
    bad = frame;
    bad.polygons[1].truncate(2);
    assert!(encode_vtu(&bad, VtkOptions::default()).is_err());
}

#[test]
fn empty_frame_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let mut s = VtkSeries::new(tmp.path(), "contacts").unwrap();
    let path = s.write(3, &ContactFrame::default()).unwrap();
    let d = read_vtu(&path).unwrap();
    assert!(d.points.is_empty());
    let text = fs::read_to_string(&path).unwrap();
    assert!(
        text.contains("<Piece NumberOfPoints=\"0\" NumberOfCells=\"0\">"),
        "{text}"
    );
}

#[test]
fn mismatched_lengths_are_errors() {
    let mut f = particle_frame(3, 0.0);
    f.volume.pop();
    let err = encode_vtu(&f, VtkOptions::default()).unwrap_err();
    assert!(
        err.to_string()
            .contains("`volume` has 2 entries, expected 3"),
        "{err}"
    );
}

#[test]
fn pvd_is_valid_after_every_write_and_resumes() {
    let tmp = tempfile::tempdir().unwrap();
    let mut s = VtkSeries::new(tmp.path(), "particles").unwrap();
    let pvd = s.pvd_path();
    assert!(parse_pvd(&fs::read_to_string(&pvd).unwrap())
        .unwrap()
        .is_empty());
    let times = [0.0, 1.0e-4, 2.5e-4, 1.0e-12];
    for (k, &t) in times.iter().enumerate() {
        s.write(k as u64 * 100, &particle_frame(2, t)).unwrap();
        let listed = parse_pvd(&fs::read_to_string(&pvd).unwrap()).unwrap();
        assert_eq!(listed.len(), k + 1);
        for (j, e) in listed.iter().enumerate() {
            assert_eq!(e.step, j as u64 * 100);
            assert_eq!(e.time, times[j], "time must round-trip exactly");
            assert!(tmp.path().join(&e.file).is_file());
        }
    }
    // No temporary files anywhere.
    for d in [tmp.path().to_path_buf(), tmp.path().join("particles")] {
        for e in fs::read_dir(d).unwrap() {
            let n = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!n.contains(crate::io::atomic::TEMP_MARKER), "{n}");
        }
    }

    let mut r = VtkSeries::resume(tmp.path(), "particles").unwrap();
    assert_eq!(r.entries(), s.entries());
    r.truncate_after(150).unwrap();
    assert_eq!(r.entries().len(), 2);
    assert!(!tmp.path().join("particles/step_000200.vtu").exists());
    r.write(200, &particle_frame(2, 2.0e-4)).unwrap();
    let listed = parse_pvd(&fs::read_to_string(&pvd).unwrap()).unwrap();
    assert_eq!(
        listed.iter().map(|e| e.step).collect::<Vec<_>>(),
        [0, 100, 200]
    );

    // A fresh series replaces the old listing at once.
    let _fresh = VtkSeries::new(tmp.path(), "particles").unwrap();
    assert!(parse_pvd(&fs::read_to_string(&pvd).unwrap())
        .unwrap()
        .is_empty());
}

#[test]
fn bad_names_and_times_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    assert!(VtkSeries::new(tmp.path(), "../x").is_err());
    assert!(VtkSeries::new(tmp.path(), "").is_err());
    let mut s = VtkSeries::new(tmp.path(), "p").unwrap();
    assert!(s.write(0, &particle_frame(1, f64::NAN)).is_err());
    assert!(VtkSeries::resume(tmp.path(), "missing").is_err());
}

/// Runs `tests/python/check_vtu.py` (meshio + pyvista) on a written series.
/// Skipped, with a notice, when the Python modules are missing; the interpreter is
/// `$MPMCD_PYTHON` or `python3`.
#[test]
fn python_readers_read_the_series() {
    let python = std::env::var("MPMCD_PYTHON").unwrap_or_else(|_| "python3".into());
    let probe = std::process::Command::new(&python)
        .args(["-c", "import meshio, pyvista"])
        .output();
    if !matches!(&probe, Ok(o) if o.status.success()) {
        eprintln!(
            "NOTICE: skipping python_readers_read_the_series: `{python} -c \"import meshio, pyvista\"` failed (set MPMCD_PYTHON to a venv with meshio and pyvista)"
        );
        return;
    }
    let tmp = tempfile::tempdir().unwrap();
    let mut s = VtkSeries::new(tmp.path(), "particles").unwrap();
    s.write(0, &ParticleFrame::default()).unwrap();
    let empty = tmp.path().join("particles/step_000000.vtu");
    let last = particle_frame(40, 1.5e-4);
    s.write(10, &last).unwrap();
    let expect = tmp.path().join("expect.json");
    // The default encoding is Float32: the readers must give the f32-rounded values.
    fs::write(
        &expect,
        rounded_to_f32(&last).check_expectation_json(VtkOptions::default()),
    )
    .unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/check_vtu.py");
    let run = |exp: &Path| {
        std::process::Command::new(&python)
            .arg(&script)
            .arg(tmp.path())
            .arg(exp)
            .output()
            .unwrap()
    };
    let out = run(&expect);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "check_vtu.py failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("points 40"), "{stdout}");

    // An empty frame (no points at all) is readable by both too.
    let out = std::process::Command::new(&python)
        .arg(&script)
        .arg(&empty)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("points 0"),
        "empty frame:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );

    // A wrong expectation must fail.
    let wrong = tmp.path().join("wrong.csv");
    fs::write(&wrong, "points,stress_yy_min\n40,-1.0\n").unwrap();
    let out = run(&wrong);
    assert_eq!(
        out.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}

#[test]
fn parse_pvd_tolerates_other_writers() {
    let text = "<?xml version='1.0'?>\n<VTKFile type='Collection' version='0.1'>\n<Collection>\n<DataSet part='0' file='p/step_000012.vtu' timestep='1.5e-3' />\n<DataSet timestep=\"2\" file=\"p/step_13.vtu\"></DataSet>\n</Collection></VTKFile>";
    let e = parse_pvd(text).unwrap();
    assert_eq!(e.len(), 2);
    assert_eq!((e[0].step, e[0].time), (12, 1.5e-3));
    assert_eq!((e[1].step, e[1].time), (13, 2.0));
    assert!(parse_pvd("<VTKFile type=\"UnstructuredGrid\"/>").is_err());
}

/// Force chains: one line per pair, its two end points in order, per-pair cell data.
#[test]
fn force_chain_frames_are_lines_with_pair_data() {
    let tmp = tempfile::tempdir().unwrap();
    let chains = ForceChainFrame {
        time: 0.0,
        segments: vec![[[0.0, 0.0], [0.01, 0.0]], [[0.01, 0.0], [0.01, -0.004]]],
        bodies: vec![[0, 1], [1, -3]],
        normal_force: vec![2.5, 4.0],
        force: vec![2.5, 4.5],
        contacts: vec![3, 2],
    };
    let mut s = VtkSeries::new(tmp.path(), "force_chains").unwrap();
    let d = read_vtu(s.write(0, &chains).unwrap()).unwrap();
    assert_eq!(d.cell_types, vec![3, 3]);
    assert_eq!(d.connectivity, vec![0, 1, 2, 3]);
    assert_eq!(d.offsets, vec![2, 4]);
    assert_eq!(d.points.len(), 4);
    assert_eq!(
        d.cell_array("bodies").unwrap().values,
        vec![0.0, 1.0, 1.0, -3.0]
    );
    assert_eq!(d.cell_array("normal_force").unwrap().values, vec![2.5, 4.0]);
    assert_eq!(d.cell_array("force").unwrap().values, vec![2.5, 4.5]);
    assert_eq!(d.cell_array("contacts").unwrap().values, vec![3.0, 2.0]);
    let bad = ForceChainFrame {
        contacts: vec![1],
        ..chains
    };
    assert!(s.write(1, &bad).is_err(), "mismatched lengths are an error");
}
