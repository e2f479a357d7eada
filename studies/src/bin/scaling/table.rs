//! scaling.csv rows, and what the study reads from a run's history.csv and run.json.

use std::path::Path;

/// Header of scaling.csv.
pub(crate) const HEADER: &str = "N,seed,points,packing_s,steps,retries,contact_iters_mean,\
contact_iters_max,wall_s,step_s_total,us_per_point_step,peak_rss_mb,bytes_per_point,\
sigma_090_mpa,sigma_095_mpa,cpu_s,threads,load_1min";

/// One (N, seed) of the study.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Row {
    pub(crate) n: usize,
    pub(crate) seed: u64,
    pub(crate) points: usize,
    pub(crate) packing_s: f64,
    pub(crate) steps: u64,
    pub(crate) retries: u64,
    pub(crate) iters_mean: f64,
    pub(crate) iters_max: f64,
    pub(crate) wall_s: f64,
    pub(crate) step_s_total: f64,
    pub(crate) us_per_point_step: f64,
    pub(crate) peak_rss_mb: f64,
    pub(crate) bytes_per_point: f64,
    pub(crate) sigma_090: f64,
    pub(crate) sigma_095: f64,
    pub(crate) cpu_s: f64,
    pub(crate) threads: usize,
    pub(crate) load_1min: f64,
}

impl Row {
    pub(crate) fn to_csv(&self) -> String {
        format!(
            "{},{},{},{:.3},{},{},{:.1},{},{:.2},{:.2},{:.3},{:.1},{:.0},{:.4},{:.4},{:.2},{},{:.2}",
            self.n,
            self.seed,
            self.points,
            self.packing_s,
            self.steps,
            self.retries,
            self.iters_mean,
            self.iters_max,
            self.wall_s,
            self.step_s_total,
            self.us_per_point_step,
            self.peak_rss_mb,
            self.bytes_per_point,
            self.sigma_090,
            self.sigma_095,
            self.cpu_s,
            self.threads,
            self.load_1min
        )
    }

    pub(crate) fn from_csv(line: &str) -> Option<Row> {
        let f: Vec<&str> = line.trim().split(',').collect();
        if f.len() != HEADER.split(',').count() {
            return None;
        }
        let x = |i: usize| f[i].parse::<f64>().ok();
        Some(Row {
            n: f[0].parse().ok()?,
            seed: f[1].parse().ok()?,
            points: f[2].parse().ok()?,
            packing_s: x(3)?,
            steps: f[4].parse().ok()?,
            retries: f[5].parse().ok()?,
            iters_mean: x(6)?,
            iters_max: x(7)?,
            wall_s: x(8)?,
            step_s_total: x(9)?,
            us_per_point_step: x(10)?,
            peak_rss_mb: x(11)?,
            bytes_per_point: x(12)?,
            sigma_090: x(13)?,
            sigma_095: x(14)?,
            cpu_s: x(15)?,
            threads: f[16].parse().ok()?,
            load_1min: x(17)?,
        })
    }
}

/// The rows of a scaling.csv text (the header and unreadable lines skipped).
pub(crate) fn parse_csv(text: &str) -> Vec<Row> {
    text.lines()
        .filter(|l| !l.starts_with("N,") && !l.trim().is_empty())
        .filter_map(Row::from_csv)
        .collect()
}

pub(crate) fn write_csv(path: &Path, rows: &[Row]) -> mpmcd::Result<()> {
    let mut text = format!("{HEADER}\n");
    for r in rows {
        text += &r.to_csv();
        text.push('\n');
    }
    mpmcd::io::write_atomic(path, text.as_bytes())
}

/// y interpolated linearly at the first crossing of x = `at` (x rising through it);
/// NaN when x never reaches `at` or starts above it.
pub(crate) fn interpolate_at_first_crossing(x: &[f64], y: &[f64], at: f64) -> f64 {
    // The first sample at or beyond `at` (NaN samples never are).
    let Some(i) = x.iter().zip(y).position(|(&xi, _)| xi >= at) else {
        return f64::NAN;
    };
    if i == 0 {
        return if x[0] == at { y[0] } else { f64::NAN };
    }
    let (x0, x1) = (x[i - 1], x[i]);
    if x0.is_nan() {
        return f64::NAN;
    }
    let t = (at - x0) / (x1 - x0);
    y[i - 1] + t * (y[i] - y[i - 1])
}

/// What the study reads from a history.csv.
#[derive(Debug, PartialEq)]
pub(crate) struct History {
    /// Step number of the first and the last row.
    pub(crate) first_step: u64,
    pub(crate) last_step: u64,
    pub(crate) retries: u64,
    pub(crate) iters_mean: f64,
    pub(crate) iters_max: f64,
    /// `wall_s` of the last row minus that of the first (s).
    pub(crate) step_s: f64,
    pub(crate) sigma_090: f64,
    pub(crate) sigma_095: f64,
}

pub(crate) fn parse_history(text: &str) -> Result<History, String> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or("empty history")?
        .trim()
        .split(',')
        .collect();
    let col = |n: &str| {
        header
            .iter()
            .position(|h| *h == n)
            .ok_or(format!("history.csv has no column `{n}`"))
    };
    let names = [
        "step",
        "retries",
        "contact_iters",
        "wall_s",
        "packing_fraction",
        "stress",
    ];
    let idx: Vec<usize> = names.iter().map(|n| col(n)).collect::<Result<_, _>>()?;
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    for l in lines.filter(|l| !l.trim().is_empty()) {
        let f: Vec<&str> = l.trim().split(',').collect();
        for (c, &i) in cols.iter_mut().zip(&idx) {
            c.push(
                f.get(i)
                    .and_then(|s| s.parse::<f64>().ok())
                    .unwrap_or(f64::NAN),
            );
        }
    }
    let [step, retries, iters, wall, phi, stress] = &cols[..] else {
        unreachable!("six columns")
    };
    if step.is_empty() {
        return Err("history.csv has no rows".into());
    }
    let finite = |v: &[f64]| {
        v.iter()
            .copied()
            .filter(|x| x.is_finite())
            .collect::<Vec<_>>()
    };
    let it = finite(iters);
    Ok(History {
        first_step: step[0] as u64,
        last_step: step[step.len() - 1] as u64,
        retries: finite(retries).iter().sum::<f64>() as u64,
        iters_mean: it.iter().sum::<f64>() / it.len().max(1) as f64,
        iters_max: it.iter().copied().fold(0.0, f64::max),
        step_s: wall[wall.len() - 1] - wall[0],
        sigma_090: interpolate_at_first_crossing(phi, stress, 0.90) / 1e6,
        sigma_095: interpolate_at_first_crossing(phi, stress, 0.95) / 1e6,
    })
}

/// What the study reads from a run.json.
#[derive(Debug, PartialEq)]
pub(crate) struct RunJson {
    pub(crate) wall_time_s: f64,
    pub(crate) peak_memory_bytes: Option<u64>,
    pub(crate) points: usize,
    pub(crate) threads: usize,
    pub(crate) finished: bool,
}

pub(crate) fn parse_run_json(text: &str) -> Result<RunJson, String> {
    let info: mpmcd::io::RunInfo =
        serde_json::from_str(text).map_err(|e| format!("run.json: {e}"))?;
    let points = info
        .plan
        .details
        .iter()
        .find(|(k, _)| k == "material points")
        .and_then(|(_, v)| v.parse().ok())
        .ok_or("run.json: no \"material points\" in the plan")?;
    Ok(RunJson {
        wall_time_s: info.wall_time_s,
        peak_memory_bytes: info.peak_memory_bytes,
        points,
        threads: info.threads,
        finished: info.status == mpmcd::io::RunStatus::Finished,
    })
}
