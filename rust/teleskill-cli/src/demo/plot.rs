//! PNG plots with `plotters`' bitmap backend. Axes, ticks and labels are drawn here with the
//! built-in pixel font ([`super::font`]), so no font file or system font library is needed.

use super::font;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

pub const BLUE_: RGBColor = RGBColor(31, 119, 180);
pub const ORANGE_: RGBColor = RGBColor(255, 127, 14);
pub const GREEN_: RGBColor = RGBColor(44, 160, 44);
pub const RED_: RGBColor = RGBColor(214, 39, 40);
pub const PURPLE_: RGBColor = RGBColor(148, 103, 189);
pub const GREY_: RGBColor = RGBColor(150, 150, 150);
const GRID: RGBColor = RGBColor(225, 225, 225);

/// One line of a panel.
pub struct Series {
    pub label: String,
    pub color: RGBColor,
    pub points: Vec<(f64, f64)>,
}

/// One panel (a stack of panels shares the x axis).
pub struct Panel {
    pub title: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// Dashed-looking horizontal reference lines (value, colour).
    pub hlines: Vec<(f64, RGBColor)>,
    /// Fixed y range; `None` = the data's range with 5 % margins.
    pub y_range: Option<(f64, f64)>,
}

fn err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> String + '_ {
    move |e| format!("{}: {e}", path.display())
}

/// Ticks at 1/2/5 × 10^k covering [lo, hi] with about `n` intervals.
pub fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let span = (hi - lo).abs().max(1e-12);
    let raw = span / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * step && out.len() < 50 {
        out.push(if t.abs() < 1e-12 * step { 0.0 } else { t });
        t += step;
    }
    out
}

fn tick_label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 { 0 } else { (-step.log10().floor()) as usize };
    format!("{v:.decimals$}")
}

pub fn text(root: &DrawingArea<BitMapBackend, Shift>, s: &str, x: i32, y: i32, scale: i32, color: &RGBColor) {
    font::render(s, x, y, scale, |px, py| {
        let _ = root.draw_pixel((px, py), color);
    });
}

/// A stack of line panels sharing the x axis, written to `path`.
pub fn line_panels(path: &Path, size: (u32, u32), title: &str, x_label: &str, x_range: (f64, f64), panels: &[Panel]) -> Result<(), String> {
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(err(path))?;
    text(&root, title, 12, 8, 2, &BLACK);
    let body = root.margin(30, 0, 0, 0);
    let areas = body.split_evenly((panels.len(), 1));
    for (k, (panel, area)) in panels.iter().zip(areas.iter()).enumerate() {
        let (y0, y1) = panel.y_range.unwrap_or_else(|| {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for s in &panel.series {
                for &(_, y) in &s.points {
                    if y.is_finite() {
                        lo = lo.min(y);
                        hi = hi.max(y);
                    }
                }
            }
            for &(v, _) in &panel.hlines {
                lo = lo.min(v);
                hi = hi.max(v);
            }
            if !(lo.is_finite() && hi.is_finite()) {
                (0.0, 1.0)
            } else {
                let pad = ((hi - lo) * 0.05).max(1e-9);
                (lo - pad, hi + pad)
            }
        });
        let bottom = if k + 1 == panels.len() { 40 } else { 22 };
        let mut chart = ChartBuilder::on(area)
            .margin_left(78)
            .margin_right(16)
            .margin_top(22)
            .margin_bottom(bottom)
            .build_cartesian_2d(x_range.0..x_range.1, y0..y1)
            .map_err(err(path))?;
        let xt = ticks(x_range.0, x_range.1, 10);
        let yt = ticks(y0, y1, 5);
        let xstep = if xt.len() > 1 { xt[1] - xt[0] } else { 1.0 };
        let ystep = if yt.len() > 1 { yt[1] - yt[0] } else { 1.0 };
        for &x in &xt {
            chart.draw_series(LineSeries::new([(x, y0), (x, y1)], &GRID)).map_err(err(path))?;
        }
        for &y in &yt {
            chart.draw_series(LineSeries::new([(x_range.0, y), (x_range.1, y)], &GRID)).map_err(err(path))?;
        }
        for &(v, c) in &panel.hlines {
            let n = 120;
            let dash = (0..n).step_by(2).map(|i| {
                let a = x_range.0 + (x_range.1 - x_range.0) * i as f64 / n as f64;
                let b = x_range.0 + (x_range.1 - x_range.0) * (i + 1) as f64 / n as f64;
                PathElement::new(vec![(a, v), (b, v)], c)
            });
            chart.draw_series(dash).map_err(err(path))?;
        }
        for s in &panel.series {
            chart.draw_series(LineSeries::new(s.points.iter().copied(), &s.color)).map_err(err(path))?;
        }
        let (px0, py0) = chart.backend_coord(&(x_range.0, y1));
        let (px1, py1) = chart.backend_coord(&(x_range.1, y0));
        root.draw(&Rectangle::new([(px0, py0), (px1, py1)], BLACK)).map_err(err(path))?;
        text(&root, &panel.title, px0, py0 - 16, 1, &BLACK);
        // legend, right-aligned above the frame
        let mut lx = px1;
        for s in panel.series.iter().rev().filter(|s| !s.label.is_empty()) {
            lx -= font::text_width(&s.label, 1) + 26;
            root.draw(&Rectangle::new([(lx, py0 - 12), (lx + 14, py0 - 9)], s.color.filled())).map_err(err(path))?;
            text(&root, &s.label, lx + 18, py0 - 15, 1, &BLACK);
        }
        for &y in &yt {
            let (_, py) = chart.backend_coord(&(x_range.0, y));
            let l = tick_label(y, ystep);
            text(&root, &l, px0 - 6 - font::text_width(&l, 1), py - 3, 1, &BLACK);
        }
        font::render_vertical(&panel.y_label, px0 - 70, (py0 + py1) / 2 + font::text_width(&panel.y_label, 1) / 2, 1, |x, y| {
            let _ = root.draw_pixel((x, y), &BLACK);
        });
        for &x in &xt {
            let (px, _) = chart.backend_coord(&(x, y0));
            let l = tick_label(x, xstep);
            text(&root, &l, px - font::text_width(&l, 1) / 2, py1 + 5, 1, &BLACK);
        }
        if k + 1 == panels.len() {
            text(&root, x_label, (px0 + px1) / 2 - font::text_width(x_label, 1) / 2, py1 + 20, 1, &BLACK);
        }
    }
    root.present().map_err(err(path))
}

/// One top-view panel: cells (centre in view coordinates, covered?) of `cell` size, the part
/// outline, and contact paths.
pub struct TopView {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub outline: Vec<(f64, f64)>,
    pub cells: Vec<((f64, f64), bool)>,
    pub cell: f64,
    pub paths: Vec<Vec<(f64, f64)>>,
}

/// Side-by-side top views (equal scale in x and y within each panel), written to `path`.
pub fn top_views(path: &Path, size: (u32, u32), title: &str, views: &[TopView]) -> Result<(), String> {
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(err(path))?;
    text(&root, title, 12, 8, 2, &BLACK);
    let body = root.margin(30, 0, 0, 0);
    let areas = body.split_evenly((1, views.len()));
    for (view, area) in views.iter().zip(areas.iter()) {
        let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for &(x, y) in &view.outline {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        let pad = 0.02;
        let (mut x0, mut x1, mut y0, mut y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
        // equal scale: widen the narrower span to the area's aspect ratio
        let (w, h) = area.dim_in_pixel();
        let (pw, ph) = (w as f64 - 90.0, h as f64 - 80.0);
        let scale = (pw / (x1 - x0)).min(ph / (y1 - y0));
        let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
        x0 = cx - 0.5 * pw / scale;
        x1 = cx + 0.5 * pw / scale;
        y0 = cy - 0.5 * ph / scale;
        y1 = cy + 0.5 * ph / scale;
        let mut chart = ChartBuilder::on(area)
            .margin_left(70)
            .margin_right(20)
            .margin_top(30)
            .margin_bottom(50)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err(path))?;
        let half = 0.5 * view.cell;
        chart
            .draw_series(view.cells.iter().map(|&((x, y), covered)| {
                let c = if covered { RGBColor(150, 215, 150) } else { RED_ };
                Rectangle::new([(x - half, y - half), (x + half, y + half)], c.filled())
            }))
            .map_err(err(path))?;
        for p in &view.paths {
            chart.draw_series(LineSeries::new(p.iter().copied(), &BLUE_)).map_err(err(path))?;
        }
        let mut outline = view.outline.clone();
        if let Some(&first) = view.outline.first() {
            outline.push(first);
        }
        chart.draw_series(LineSeries::new(outline, BLACK.stroke_width(2))).map_err(err(path))?;
        let (px0, py0) = chart.backend_coord(&(x0, y1));
        let (px1, py1) = chart.backend_coord(&(x1, y0));
        root.draw(&Rectangle::new([(px0, py0), (px1, py1)], BLACK)).map_err(err(path))?;
        text(&root, &view.title, px0, py0 - 14, 1, &BLACK);
        let xt = ticks(x0, x1, 5);
        let yt = ticks(y0, y1, 5);
        let xs = if xt.len() > 1 { xt[1] - xt[0] } else { 1.0 };
        let ys = if yt.len() > 1 { yt[1] - yt[0] } else { 1.0 };
        for &x in &xt {
            let (px, _) = chart.backend_coord(&(x, y0));
            let l = tick_label(x, xs);
            root.draw(&PathElement::new(vec![(px, py1), (px, py1 - 5)], BLACK)).map_err(err(path))?;
            text(&root, &l, px - font::text_width(&l, 1) / 2, py1 + 5, 1, &BLACK);
        }
        for &y in &yt {
            let (_, py) = chart.backend_coord(&(x0, y));
            let l = tick_label(y, ys);
            root.draw(&PathElement::new(vec![(px0, py), (px0 + 5, py)], BLACK)).map_err(err(path))?;
            text(&root, &l, px0 - 6 - font::text_width(&l, 1), py - 3, 1, &BLACK);
        }
        text(&root, &view.x_label, (px0 + px1) / 2 - font::text_width(&view.x_label, 1) / 2, py1 + 20, 1, &BLACK);
        font::render_vertical(&view.y_label, px0 - 60, (py0 + py1) / 2 + font::text_width(&view.y_label, 1) / 2, 1, |x, y| {
            let _ = root.draw_pixel((x, y), &BLACK);
        });
    }
    root.present().map_err(err(path))
}
