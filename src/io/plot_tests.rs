//! Tests of the PNG line plots.

use super::*;

fn png_ok(path: &Path) {
    let bytes = std::fs::read(path).unwrap();
    assert!(bytes.len() > 1000, "PNG too small: {} bytes", bytes.len());
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
}

fn no_temp_files(dir: &Path) {
    for e in std::fs::read_dir(dir).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!n.contains(super::super::atomic::TEMP_MARKER), "{n}");
    }
}

#[test]
fn plots_all_styles_linear_and_log() {
    let tmp = tempfile::tempdir().unwrap();
    let curve: Vec<(f64, f64)> = (0..50)
        .map(|i| {
            let e = i as f64 * 0.004;
            (e, 10.0e6 * e / (1.0 - 0.45f64.powi(2)))
        })
        .collect();
    let series = vec![
        Series::new("elastic", curve.clone(), SeriesStyle::Line),
        Series::new(
            "H = 1 MPa",
            curve.iter().map(|&(x, y)| (x, 0.5 * y)).collect(),
            SeriesStyle::LineAndMarkers,
        ),
        Series::new(
            "model",
            curve.iter().map(|&(x, y)| (x, 0.8 * y)).collect(),
            SeriesStyle::Dashed,
        ),
        Series::new(
            "points (with NaN)",
            vec![
                (0.05, 1.0e5),
                (f64::NAN, 2.0),
                (0.1, f64::INFINITY),
                (0.15, 3.0e5),
            ],
            SeriesStyle::Markers,
        ),
        Series::new("empty", vec![], SeriesStyle::Line),
    ];
    let p = tmp.path().join("stress_strain.png");
    line_plot(
        &p,
        "σyy – εyy",
        "strain εyy",
        "stress σyy (Pa)",
        &series,
        Axes::default(),
    )
    .unwrap();
    png_ok(&p);

    // Log axes drop the zero point; fixed ranges clip.
    let p = tmp.path().join("log.png");
    let axes = Axes {
        log_x: true,
        log_y: true,
        x_range: None,
        y_range: Some((1.0e4, 1.0e6)),
    };
    line_plot(&p, "log", "x", "y", &series, axes).unwrap();
    png_ok(&p);
    let p = tmp.path().join("semilog.png");
    let axes = Axes {
        log_y: true,
        ..Axes::default()
    };
    line_plot(&p, "", "", "", &series[..1], axes).unwrap();
    png_ok(&p);
    no_temp_files(tmp.path());
}

#[test]
fn single_point_and_constant_series_plot() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("one.png");
    line_plot(
        &p,
        "one",
        "x",
        "y",
        &[Series::new("", vec![(1.0, 2.0)], SeriesStyle::Line)],
        Axes::default(),
    )
    .unwrap();
    png_ok(&p);
    let flat = Series::new("flat", vec![(0.0, 0.0), (1.0, 0.0)], SeriesStyle::Line);
    line_plot(
        &p,
        "flat",
        "x",
        "y",
        &[flat],
        Axes {
            log_x: false,
            log_y: false,
            ..Axes::default()
        },
    )
    .unwrap();
    png_ok(&p);
}

#[test]
fn nothing_to_plot_is_an_error_not_a_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let p = tmp.path().join("empty.png");
    let err = line_plot(&p, "t", "x", "y", &[], Axes::default()).unwrap_err();
    assert!(err.to_string().contains("nothing to plot"), "{err}");
    let nan = Series::new(
        "nan",
        vec![(f64::NAN, 1.0), (1.0, f64::NAN)],
        SeriesStyle::Line,
    );
    assert!(line_plot(&p, "t", "x", "y", &[nan], Axes::default()).is_err());
    let neg = Series::new("neg", vec![(1.0, -1.0), (2.0, 0.0)], SeriesStyle::Line);
    let log = Axes {
        log_y: true,
        ..Axes::default()
    };
    let err = line_plot(&p, "t", "x", "y", std::slice::from_ref(&neg), log).unwrap_err();
    assert!(err.to_string().contains("positive"), "{err}");
    let bad = Axes {
        x_range: Some((1.0, 1.0)),
        ..Axes::default()
    };
    assert!(matches!(
        line_plot(&p, "t", "x", "y", std::slice::from_ref(&neg), bad),
        Err(Error::BadParameter { .. })
    ));
    let missing = tmp.path().join("no/such/dir.png");
    assert!(matches!(
        line_plot(&missing, "t", "x", "y", &[neg], Axes::default()),
        Err(Error::Io { .. })
    ));
    assert!(!p.exists());
    no_temp_files(tmp.path());
}

#[test]
fn clipping_keeps_segments_inside() {
    let x = Axis {
        log: false,
        lo: 0.0,
        hi: 1.0,
    };
    let y = Axis {
        log: false,
        lo: 0.0,
        hi: 1.0,
    };
    let (a, b) = clip((-1.0, 0.5), (2.0, 0.5), &x, &y).unwrap();
    assert_eq!((a, b), ((0.0, 0.5), (1.0, 0.5)));
    assert!(clip((-1.0, 2.0), (-0.5, 3.0), &x, &y).is_none());
    let s = Series::new(
        "",
        vec![(0.1, 0.1), (0.5, 0.5), (0.5, 5.0), (0.9, 0.9), (0.95, 0.95)],
        SeriesStyle::Line,
    );
    let g = geometry(&s, &x, &y);
    assert_eq!(g.lines.len(), 2);
    for l in &g.lines {
        assert!(l.iter().all(|&p| inside(p, &x, &y)));
    }
    assert_eq!(fmt_tick(0.30000000000000004), "0.3");
    assert_eq!(fmt_tick(1.0e6), "1e6");
    assert_eq!(fmt_tick(2.5e-5), "2.5e-5");
    assert_eq!(axis_tick(true, 0.05), "0.05");
    assert_eq!(axis_tick(true, 0.07), "");
    assert_eq!(axis_tick(true, 2.0e5), "2e5");
    assert_eq!(axis_tick(false, 0.07), "0.07");
}
