//! Output layer: everything a run writes into its output directory (docs/design.md,
//! "Output files"). The engine fills plain data structs; nothing here knows engine
//! types.
//!
//! - [`atomic`]: whole-or-nothing writes (temp file, `fsync`, rename) and the output
//!   directory rules.
//! - [`vtk`]: `.vtu` frames and their `.pvd` collections (particles, outlines, walls,
//!   contacts).
//! - [`history`]: `history.csv`, one row per recorded step.
//! - [`run_info`]: `run.ron`, what was run and how it ended.
//! - [`plot`]: PNG line plots.
//! - [`packing_plot`]: a PNG picture of the bodies' outlines coloured by stress.

pub mod atomic;
pub mod history;
pub mod packing_plot;
pub mod plot;
pub mod run_info;
pub mod vtk;

pub use atomic::{ensure_dir, prepare_output_dir, write_atomic};
pub use history::{History, Row};
pub use packing_plot::{packing_plot, PACKING_PLOT_SIZE};
pub use plot::{line_plot, Axes, Series, SeriesStyle};
pub use run_info::{PlanInfo, RunInfo, RunStatus};
pub use vtk::{ContactFrame, Frame, OutlineFrame, ParticleFrame, PvdEntry, VtkSeries, WallFrame};

/// Formats an `f64` so that parsing it back gives the same value, compactly:
/// plain decimal for magnitudes in [1e-4, 1e15) (and zero), scientific otherwise.
/// Non-finite values print as `NaN`, `inf`, `-inf` (which Rust, Python and pandas
/// parse back).
pub fn fmt_f64(x: f64) -> String {
    let a = x.abs();
    if !x.is_finite() || a == 0.0 || (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

#[cfg(test)]
mod tests {
    use super::fmt_f64;

    #[test]
    fn fmt_f64_round_trips() {
        for x in [
            0.0,
            -0.0,
            1.0,
            0.1 + 0.2,
            1e-4,
            9.99e-5,
            1e15,
            -3.3e-300,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            123456.789,
        ] {
            let s = fmt_f64(x);
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{s}");
            assert!(s.len() < 26, "{s}");
        }
        assert_eq!(fmt_f64(0.0102), "0.0102");
        assert_eq!(fmt_f64(1e-6), "1e-6");
        assert!(fmt_f64(f64::NAN).parse::<f64>().unwrap().is_nan());
        assert_eq!(
            fmt_f64(f64::INFINITY).parse::<f64>().unwrap(),
            f64::INFINITY
        );
    }
}
