//! The unit tests of the parsers, the interpolation and the tick labels.

use crate::figure::log_tick;
use crate::table::*;

#[test]
fn sigma_is_interpolated_at_the_first_crossing() {
    let phi = [0.85, 0.88, 0.92, 0.96, 0.94, 0.97];
    let sig = [0.0, 1.0e5, 3.0e5, 7.0e5, 6.0e5, 9.0e5];
    // Halfway between 0.88 and 0.92.
    let s = interpolate_at_first_crossing(&phi, &sig, 0.90);
    assert!((s - 2.0e5).abs() < 1e-6, "{s}");
    // The first crossing of 0.95 is between 0.92 and 0.96, not the later one.
    let s = interpolate_at_first_crossing(&phi, &sig, 0.95);
    assert!((s - 6.0e5).abs() < 1e-6, "{s}");
    // An exact sample, one beyond the end, one before the start.
    assert_eq!(interpolate_at_first_crossing(&phi, &sig, 0.96), 7.0e5);
    assert!(interpolate_at_first_crossing(&phi, &sig, 0.98).is_nan());
    assert!(interpolate_at_first_crossing(&phi, &sig, 0.80).is_nan());
    assert!(interpolate_at_first_crossing(&[], &[], 0.9).is_nan());
    // A NaN sample is passed over, not interpolated through.
    let s = interpolate_at_first_crossing(&[0.8, f64::NAN, 0.89, 0.91], &[0.0, 5.0, 1.0, 3.0], 0.9);
    assert!((s - 2.0).abs() < 1e-12, "{s}");
}

const HISTORY: &str =
    "step,time,dt,retries,newton_iters,contact_iters,wall_s,coordination,packing_fraction,stress\n\
    1,2.4e-5,2.4e-5,0,1,10,0.50,0,0.85,0\n\
    2,4.8e-5,2.4e-5,1,1,30,0.75,0,0.89,1e5\n\
    3,6.0e-5,1.2e-5,0,1,20,1.00,0,0.91,3e5\n\
    4,8.4e-5,2.4e-5,0,1,60,1.50,4,0.96,8e5\n";

#[test]
fn history_columns_are_read_by_name() {
    let h = parse_history(HISTORY).unwrap();
    assert_eq!(h.first_step, 1);
    assert_eq!(h.last_step, 4);
    assert_eq!(h.retries, 1);
    assert_eq!(h.iters_mean, 30.0);
    assert_eq!(h.iters_max, 60.0);
    assert!((h.step_s - 1.0).abs() < 1e-12);
    assert!((h.sigma_090 - 0.2).abs() < 1e-12, "{}", h.sigma_090);
    assert!((h.sigma_095 - 0.7).abs() < 1e-12, "{}", h.sigma_095);
    assert!(parse_history("").is_err());
    assert!(parse_history("step,wall_s\n1,0.5\n").is_err());
    assert!(parse_history(HISTORY.lines().next().unwrap()).is_err());
}

#[test]
fn run_json_gives_points_peak_and_status() {
    let mut info = mpmcd::io::RunInfo::new("scripts/compaction.rhai", b"");
    info.plan.details = vec![("material points".into(), "141276".into())];
    info.wall_time_s = 162.0;
    info.peak_memory_bytes = Some(920_000_000);
    info.threads = 2;
    info.status = mpmcd::io::RunStatus::Finished;
    let j = parse_run_json(&info.to_json().unwrap()).unwrap();
    assert_eq!(
        j,
        RunJson {
            wall_time_s: 162.0,
            peak_memory_bytes: Some(920_000_000),
            points: 141_276,
            threads: 2,
            finished: true,
        }
    );
    info.plan.details.clear();
    assert!(parse_run_json(&info.to_json().unwrap()).is_err());
    assert!(parse_run_json("{").is_err());
}

#[test]
fn csv_rows_round_trip_and_bad_lines_are_skipped() {
    let row = Row {
        n: 300,
        seed: 2,
        points: 141_276,
        packing_s: 1.234,
        steps: 197,
        retries: 0,
        iters_mean: 353.5,
        iters_max: 1528.0,
        wall_s: 162.25,
        step_s_total: 150.5,
        us_per_point_step: 5.432,
        peak_rss_mb: 920.5,
        bytes_per_point: 6516.0,
        sigma_090: 0.3812,
        sigma_095: f64::NAN,
        cpu_s: 278.5,
        threads: 2,
        load_1min: 3.25,
    };
    let text = format!("{HEADER}\n{}\n\nN,seed\n1,2,3\n", row.to_csv());
    let back = parse_csv(&text);
    assert_eq!(back.len(), 1);
    assert!(back[0].sigma_095.is_nan());
    // NaN ≠ NaN, so compare the printed rows.
    assert_eq!(format!("{:?}", back[0]), format!("{row:?}"));
    assert!(parse_csv("").is_empty());
}

#[test]
fn log_ticks_label_one_two_three_five() {
    assert_eq!(log_tick(100.0, false), "100");
    assert_eq!(log_tick(2000.0, false), "2000");
    assert_eq!(log_tick(0.5, false), "0.5");
    assert_eq!(log_tick(300.0, false), "300");
    assert_eq!(log_tick(400.0, false), "");
    assert_eq!(log_tick(400.0, true), "400");
    assert_eq!(log_tick(6.0, true), "6");
    assert_eq!(log_tick(0.0, true), "");
}
