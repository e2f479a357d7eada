//! A picture of a packing, as the paper's Fig. 2 draws one: each body's boundary polygon
//! (the outline that `outlines.pvd` holds) filled with the colour of the body's mean von
//! Mises stress, with a colour bar in MPa, and the walls as thick dark lines, on equal x
//! and y scales. PNG of [`PACKING_PLOT_SIZE`], written to a temporary file and renamed
//! into place; text in the embedded font of [`super::plot`].

use std::path::Path;

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::plot::{clip, fmt_tick, plot_err, write_png, Axis};
use super::vtk::{OutlineFrame, WallFrame};
use crate::error::Result;

/// Image size in pixels (width, height).
pub const PACKING_PLOT_SIZE: (u32, u32) = (1000, 900);

/// Background colour of the image (where no body is).
pub const BACKGROUND: RGBColor = WHITE;

/// Width of the strip on the right that holds the colour bar and its labels (px).
const BAR_STRIP: i32 = 190;
/// Margin around the packing (px).
const MARGIN: i32 = 20;

/// Where the packing lands in the image: data (m) to pixel, equal scales, y up.
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    /// Data box shown: `[x_min, y_min, x_max, y_max]` (m).
    pub view: [f64; 4],
    /// Pixels per metre.
    scale: f64,
    /// Pixel of the data point (x_min, y_max).
    origin: (f64, f64),
}

impl Layout {
    /// The layout of `outlines` in an image of [`PACKING_PLOT_SIZE`] with a title band
    /// of `title_px` pixels; `None` when no body has an outline.
    pub fn new(outlines: &OutlineFrame, title_px: i32) -> Option<Layout> {
        let mut v = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for p in outlines.polygons.iter().flatten() {
            if p[0].is_finite() && p[1].is_finite() {
                v = [
                    v[0].min(p[0]),
                    v[1].min(p[1]),
                    v[2].max(p[0]),
                    v[3].max(p[1]),
                ];
            }
        }
        let span = (v[2] - v[0]).max(v[3] - v[1]);
        if !(span.is_finite() && span > 0.0) {
            return None;
        }
        // A margin of 2% of the larger side, so that walls touching the bodies show.
        let m = 0.02 * span;
        let view = [v[0] - m, v[1] - m, v[2] + m, v[3] + m];
        let (w, h) = (PACKING_PLOT_SIZE.0 as i32, PACKING_PLOT_SIZE.1 as i32);
        let (aw, ah) = (
            f64::from(w - BAR_STRIP - 2 * MARGIN),
            f64::from(h - title_px - 2 * MARGIN),
        );
        let (dw, dh) = (view[2] - view[0], view[3] - view[1]);
        let scale = (aw / dw).min(ah / dh);
        let origin = (
            f64::from(MARGIN) + 0.5 * (aw - scale * dw),
            f64::from(title_px + MARGIN) + 0.5 * (ah - scale * dh),
        );
        Some(Layout {
            view,
            scale,
            origin,
        })
    }

    /// The pixel of the data point `(x, y)` (m).
    pub fn pixel(&self, x: f64, y: f64) -> (i32, i32) {
        (
            (self.origin.0 + self.scale * (x - self.view[0])).round() as i32,
            (self.origin.1 + self.scale * (self.view[3] - y)).round() as i32,
        )
    }
}

/// Ticks of a colour scale from 0: a step of 1, 2 or 5 times a power of ten giving 4 to
/// 10 intervals up to the first tick at or above `max` (> 0).
fn ticks(max: f64) -> Vec<f64> {
    let raw = max / 5.0;
    let p = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|k| k * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p);
    let n = (max / step - 1e-9).ceil().max(1.0) as usize;
    (0..=n).map(|i| i as f64 * step).collect()
}

/// Viridis colour of `t` in [0, 1].
fn colour(t: f64) -> RGBColor {
    ViridisRGB::get_color(t.clamp(0.0, 1.0) as f32)
}

/// Draws the packing `outlines` (each body's polygon filled by its `mean_von_mises`,
/// Pa, shown in MPa) with the `walls` into the PNG `path`, atomically.
///
/// Errors (never panics): [`Error::Format`](crate::error::Error::Format) when no body has a drawable outline or
/// drawing fails, [`Error::Io`](crate::error::Error::Io) when the directory is missing or unwritable.
pub fn packing_plot(
    path: impl AsRef<Path>,
    title: &str,
    outlines: &OutlineFrame,
    walls: &WallFrame,
) -> Result<()> {
    let path = path.as_ref();
    let title_px = if title.is_empty() { 0 } else { 50 };
    let Some(layout) = Layout::new(outlines, title_px) else {
        return Err(plot_err(
            path,
            format!(
                "nothing to draw: none of the {} bodies has an outline with finite vertices",
                outlines.polygons.len()
            ),
        ));
    };
    write_png(path, PACKING_PLOT_SIZE, |root| {
        render(root, path, title, &layout, outlines, walls)
    })
}

fn render(
    root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    path: &Path,
    title: &str,
    layout: &Layout,
    outlines: &OutlineFrame,
    walls: &WallFrame,
) -> Result<()> {
    let e = |err| plot_err(path, err);
    root.fill(&BACKGROUND).map_err(e)?;
    let (w, _) = (PACKING_PLOT_SIZE.0 as i32, PACKING_PLOT_SIZE.1 as i32);
    if !title.is_empty() {
        let style = ("sans-serif", 26)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center));
        root.draw(&Text::new(title.to_string(), (w / 2, 25), style))
            .map_err(e)?;
    }
    // Colour scale: 0 to the first tick at or above the largest body stress (MPa).
    let mpa: Vec<f64> = outlines.mean_von_mises.iter().map(|s| s / 1e6).collect();
    let top = mpa
        .iter()
        .copied()
        .filter(|s| s.is_finite())
        .fold(0.0, f64::max);
    let ticks = ticks(if top > 0.0 { top } else { 1.0 });
    let max = *ticks.last().expect("at least two ticks");
    draw_bodies(root, path, layout, outlines, &mpa, max)?;
    // Walls, clipped to the data box shown.
    draw_walls(root, path, layout, walls)?;
    // Colour bar, its ticks and its label (MPa).
    draw_colour_bar(root, path, title, &ticks, max)?;
    root.present().map_err(e)
}

/// Each body's outline filled with the colour of its mean von Mises stress `mpa[k]`
/// (MPa) on the scale 0 to `max`; grey when the stress is not finite.
fn draw_bodies(
    root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    path: &Path,
    layout: &Layout,
    outlines: &OutlineFrame,
    mpa: &[f64],
    max: f64,
) -> Result<()> {
    let e = |err| plot_err(path, err);
    for (k, poly) in outlines.polygons.iter().enumerate() {
        let px: Vec<(i32, i32)> = poly
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
            .map(|p| layout.pixel(p[0], p[1]))
            .collect();
        if px.len() < 3 {
            continue;
        }
        let s = mpa.get(k).copied().unwrap_or(f64::NAN);
        let fill = if s.is_finite() {
            colour(s / max)
        } else {
            RGBColor(200, 200, 200)
        };
        root.draw(&Polygon::new(px.clone(), fill.filled()))
            .map_err(e)?;
        let mut ring = px;
        ring.push(ring[0]);
        root.draw(&PathElement::new(
            ring,
            RGBColor(40, 40, 40).stroke_width(1),
        ))
        .map_err(e)?;
    }
    Ok(())
}

/// The walls' segments, clipped to the data box shown.
fn draw_walls(
    root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    path: &Path,
    layout: &Layout,
    walls: &WallFrame,
) -> Result<()> {
    let e = |err| plot_err(path, err);
    let (xa, ya) = (
        Axis {
            log: false,
            lo: layout.view[0],
            hi: layout.view[2],
        },
        Axis {
            log: false,
            lo: layout.view[1],
            hi: layout.view[3],
        },
    );
    for (a, b) in &walls.segments {
        if let Some((p, q)) = clip((a[0], a[1]), (b[0], b[1]), &xa, &ya) {
            let ends = vec![layout.pixel(p.0, p.1), layout.pixel(q.0, q.1)];
            root.draw(&PathElement::new(
                ends,
                RGBColor(60, 60, 60).stroke_width(5),
            ))
            .map_err(e)?;
        }
    }
    Ok(())
}

/// The colour bar at the right (0 to `max` MPa), its `ticks` and its caption, below the
/// title when there is one.
fn draw_colour_bar(
    root: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    path: &Path,
    title: &str,
    ticks: &[f64],
    max: f64,
) -> Result<()> {
    let e = |err| plot_err(path, err);
    let w = PACKING_PLOT_SIZE.0 as i32;
    let (bx, by, bw, bh) = (w - BAR_STRIP + 30, 120 + title_offset(title), 32, 560);
    for k in 0..bh {
        let t = 1.0 - f64::from(k) / f64::from(bh - 1);
        root.draw(&Rectangle::new(
            [(bx, by + k), (bx + bw, by + k + 1)],
            colour(t).filled(),
        ))
        .map_err(e)?;
    }
    root.draw(&Rectangle::new([(bx, by), (bx + bw, by + bh)], BLACK))
        .map_err(e)?;
    let label = ("sans-serif", 18)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Center));
    for &t in ticks {
        let y = by + bh - ((t / max) * f64::from(bh)).round() as i32;
        root.draw(&PathElement::new(
            vec![(bx + bw, y), (bx + bw + 6, y)],
            BLACK,
        ))
        .map_err(e)?;
        root.draw(&Text::new(fmt_tick(t), (bx + bw + 10, y), label.clone()))
            .map_err(e)?;
    }
    let caption = ("sans-serif", 18)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Left, VPos::Bottom));
    root.draw(&Text::new("von Mises", (bx - 10, by - 36), caption.clone()))
        .map_err(e)?;
    root.draw(&Text::new("stress (MPa)", (bx - 10, by - 14), caption))
        .map_err(e)?;
    Ok(())
}

/// The extra offset of the colour bar below a title (px).
fn title_offset(title: &str) -> i32 {
    if title.is_empty() {
        0
    } else {
        30
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;

    /// Two unit squares side by side (m), the left one unstressed, the right one at
    /// 2 MPa, between a floor and a left wall.
    fn frames() -> (OutlineFrame, WallFrame) {
        let sq = |x0: f64| vec![[x0, 0.0], [x0 + 1.0, 0.0], [x0 + 1.0, 1.0], [x0, 1.0]];
        let outlines = OutlineFrame {
            time: 0.0,
            polygons: vec![sq(0.0), sq(1.0)],
            body: vec![0, 1],
            mean_stress: vec![[0.0; 4]; 2],
            mean_von_mises: vec![0.0, 2.0e6],
        };
        let walls = WallFrame {
            time: 0.0,
            segments: vec![([-5.0, 0.0], [5.0, 0.0]), ([0.0, -5.0], [0.0, 5.0])],
            force: vec![[0.0; 2]; 2],
            id: vec![0, 1],
        };
        (outlines, walls)
    }

    #[test]
    fn bodies_are_filled_by_stress_and_the_image_has_its_size() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("packing.png");
        let (outlines, walls) = frames();
        packing_plot(&p, "final packing", &outlines, &walls).unwrap();
        let img = image::open(&p).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), PACKING_PLOT_SIZE);
        let layout = Layout::new(&outlines, 50).unwrap();
        let at = |x: f64, y: f64| {
            let (i, j) = layout.pixel(x, y);
            img.get_pixel(i as u32, j as u32).0
        };
        let bg = [BACKGROUND.0, BACKGROUND.1, BACKGROUND.2];
        let (left, right) = (at(0.5, 0.5), at(1.5, 0.5));
        assert_ne!(left, bg, "the body centre is drawn");
        assert_ne!(right, bg);
        let c0 = colour(0.0);
        let c1 = colour(1.0);
        assert_eq!(left, [c0.0, c0.1, c0.2], "0 MPa: the bottom of the scale");
        assert_eq!(right, [c1.0, c1.1, c1.2], "2 MPa: the top of the scale");
        // Outside the bodies, inside the view box: background.
        assert_eq!(at(1.0, 1.02), bg);
        // The equal scales keep the squares square.
        let (a, b) = (layout.pixel(0.0, 0.0), layout.pixel(1.0, 1.0));
        assert_eq!(b.0 - a.0, a.1 - b.1);
    }

    #[test]
    fn scale_ticks_reach_the_largest_stress() {
        assert_eq!(ticks(2.0), vec![0.0, 0.5, 1.0, 1.5, 2.0]);
        let t = ticks(1.42);
        assert!(
            *t.last().unwrap() >= 1.42 && t.len() >= 4 && t.len() <= 11,
            "{t:?}"
        );
        let t = ticks(0.037);
        assert!(*t.last().unwrap() >= 0.037 && t.len() <= 11, "{t:?}");
    }

    #[test]
    fn nothing_to_draw_is_an_error() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("none.png");
        let err =
            packing_plot(&p, "", &OutlineFrame::default(), &WallFrame::default()).unwrap_err();
        assert!(err.to_string().contains("nothing to draw"), "{err}");
        assert!(!p.exists());
        let (o, w) = frames();
        let missing = tmp.path().join("no/dir.png");
        assert!(matches!(
            packing_plot(&missing, "", &o, &w),
            Err(Error::Io { .. })
        ));
    }
}
