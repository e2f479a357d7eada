//! History rows, history columns and plots from a script.

use rhai::{Array, Dynamic, Map};

use super::*;
use crate::script::maps::*;

/// `s.record(#{ name: value, … })`: one history row of the scene.
pub(super) fn record(h: &mut SceneHandle, map: Map) -> RResult<()> {
    let mut values = Vec::with_capacity(map.len());
    for (k, v) in map.iter() {
        values.push((k.to_string(), as_f64(v, k.as_str())?));
    }
    with_output(&h.sh, h.idx, move |o, s| o.record(s, values))
}

/// A parsed `plot(#{ … })` map.
pub(super) struct PlotSpec {
    file: String,
    title: String,
    x_label: String,
    y_label: String,
    series: Vec<crate::io::plot::Series>,
    axes: crate::io::plot::Axes,
}

impl PlotSpec {
    /// Draws the plot into `path`. A plot that cannot be drawn (nothing drawable, a
    /// rendering or file failure) is a warning on stderr, not an error: the run and the
    /// later scenes go on.
    fn draw(&self, path: &std::path::Path) -> crate::Result<()> {
        let drawn = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            crate::io::plot::line_plot(
                path,
                &self.title,
                &self.x_label,
                &self.y_label,
                &self.series,
                self.axes,
            )
        }));
        match drawn {
            Ok(Ok(())) => {}
            Ok(Err(e)) => eprintln!("warning: plot `{}` not drawn: {e}", self.file),
            Err(_) => eprintln!(
                "warning: plot `{}` not drawn: the renderer failed",
                self.file
            ),
        }
        Ok(())
    }
}

pub(super) fn plot_spec(map: &Map) -> RResult<PlotSpec> {
    use crate::io::plot::{Axes, Series, SeriesStyle};
    check_keys(map, "plot(#{ … })", PLOT_KEYS)?;
    let file = map
        .get("file")
        .map(|v| v.to_string())
        .ok_or_else(|| err::<()>("plot(#{ … }) needs `file`").unwrap_err())?;
    let text = |k: &str| map.get(k).map(|v| v.to_string()).unwrap_or_default();
    let Some(series) = map
        .get("series")
        .and_then(|v| v.clone().try_cast::<Array>())
    else {
        return err("plot(#{ … }) needs `series`: an array of #{ label, x, y }");
    };
    let mut out = Vec::new();
    for s in series {
        let Some(m) = s.try_cast::<Map>() else {
            return err("each plot series must be a map #{ label, x, y, style }");
        };
        check_keys(&m, "a plot series", SERIES_KEYS)?;
        let x = as_f64_array(m.get("x").unwrap_or(&Dynamic::UNIT), "x")?;
        let y = as_f64_array(m.get("y").unwrap_or(&Dynamic::UNIT), "y")?;
        if x.len() != y.len() {
            return err(format!(
                "plot series: x has {} values but y has {}",
                x.len(),
                y.len()
            ));
        }
        let style = match m.get("style").map(|v| v.to_string()).as_deref() {
            None | Some("line") => SeriesStyle::Line,
            Some("markers") => SeriesStyle::Markers,
            Some("line_markers") => SeriesStyle::LineAndMarkers,
            Some("dashed") => SeriesStyle::Dashed,
            Some(o) => {
                return err(format!(
                    "plot style `{o}`: allowed line, markers, line_markers, dashed"
                ))
            }
        };
        let label = m.get("label").map(|v| v.to_string()).unwrap_or_default();
        out.push(Series::new(label, x.into_iter().zip(y).collect(), style));
    }
    let flag = |k: &str| -> RResult<bool> {
        match map.get(k) {
            None => Ok(false),
            Some(v) => v
                .as_bool()
                .or_else(|_| err(format!("`{k}` must be true or false, got {}", type_of(v)))),
        }
    };
    let axes = Axes {
        log_x: flag("log_x")?,
        log_y: flag("log_y")?,
        ..Default::default()
    };
    Ok(PlotSpec {
        file,
        title: text("title"),
        x_label: text("x_label"),
        y_label: text("y_label"),
        series: out,
        axes,
    })
}

/// `s.plot(#{ … })`: a plot in the scene's output directory.
pub(super) fn plot(h: &mut SceneHandle, map: Map) -> RResult<()> {
    let spec = plot_spec(&map)?;
    with_output(&h.sh, h.idx, move |o, _| {
        spec.draw(&o.path_inside(&spec.file)?)
    })
}

/// `s.plot_packing(#{ file, title })`: a picture of the scene's bodies as they stand,
/// each outline filled by its mean von Mises stress, with the walls
/// ([`crate::io::packing_plot`]). Like `plot`, a picture that cannot be drawn is a
/// warning on stderr; a malformed map is a script error.
pub(super) fn plot_packing(h: &mut SceneHandle, map: Map) -> RResult<()> {
    check_keys(&map, "plot_packing(#{ … })", PACKING_PLOT_KEYS)?;
    let Some(file) = map.get("file").map(|v| v.to_string()) else {
        return err("plot_packing(#{ … }) needs `file`, e.g. \"final_packing.png\"");
    };
    let title = map.get("title").map(|v| v.to_string()).unwrap_or_default();
    with_output(&h.sh, h.idx, move |o, scene| {
        let path = o.path_inside(&file)?;
        let outlines = crate::output::outline_frame(scene);
        let walls = crate::output::wall_frame(scene);
        let drawn =
            std::panic::catch_unwind(|| crate::io::packing_plot(&path, &title, &outlines, &walls));
        match drawn {
            Ok(Ok(())) => {}
            Ok(Err(e)) => eprintln!("warning: plot `{file}` not drawn: {e}"),
            Err(_) => eprintln!("warning: plot `{file}` not drawn: the renderer failed"),
        }
        Ok(())
    })
}

/// `plot(#{ … })`: a plot in the run's output directory, e.g. of curves collected from
/// several scenes.
pub(super) fn plot_run(sh: &SharedRef, map: Map) -> RResult<()> {
    let spec = plot_spec(&map)?;
    let mut b = sh.try_borrow_mut().or_else(|_| err(BUSY))?;
    if b.opts.plan_only {
        if let Some(st) = b.current() {
            print_plan(st, None);
        }
        return crate::script::terminate(PLAN_DONE);
    }
    let prepared = b.prepare_root();
    full_disk_fails_run(&mut b, prepared)?;
    let path = engine_result(crate::output::path_inside(&b.out_dir, &spec.file))?;
    engine_result(spec.draw(&path))
}

/// `s.history(name)`: a column recorded so far; a finished scene keeps its history.
pub(super) fn history_column(h: &mut SceneHandle, name: &str) -> RResult<Array> {
    let n = name.to_string();
    let col = {
        let b = h.sh.try_borrow().or_else(|_| err(BUSY))?;
        let st = &b.scenes[h.idx];
        if !st.closed {
            None
        } else {
            match st.output.as_ref() {
                Some(o) => Some(engine_result(o.column(&n))?),
                None => return err(format!("{} recorded no history", st.label())),
            }
        }
    };
    let col = match col {
        Some(c) => c,
        None => with_output(&h.sh, h.idx, move |o, _| o.column(&n))?,
    };
    Ok(col.into_iter().map(Dynamic::from).collect())
}
