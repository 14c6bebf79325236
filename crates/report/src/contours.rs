//! The paper's Fig. 6: the error of a predicted point in the Frenét and the
//! Cartesian frame around a ground-truth point on a reference path.

use std::path::Path;

use frenet::Point2;
use plotters::prelude::*;

use crate::ReportError;
use crate::chart::{TRUTH_COLOUR, draw_axes, draw_png};

/// A blue → white → red colour for `v` in [−1, 1].
fn diverging(v: f64) -> RGBColor {
    let v = v.clamp(-1.0, 1.0);
    let t = |a: f64| (255.0 * a).round() as u8;
    if v < 0.0 {
        RGBColor(t(1.0 + v), t(1.0 + v), 255)
    } else {
        RGBColor(255, t(1.0 - v), t(1.0 - v))
    }
}

/// A white → dark blue colour for `v` in [0, 1].
fn sequential(v: f64) -> RGBColor {
    let v = v.clamp(0.0, 1.0);
    let t = |a: f64| (255.0 * a).round() as u8;
    RGBColor(t(1.0 - 0.9 * v), t(1.0 - 0.7 * v), t(1.0 - 0.3 * v))
}

/// A horizontal colour bar on `area`: `colour(v)` for `v` across `range`, tick
/// labels, and `desc` (with its unit) below.
fn draw_colour_bar(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    range: std::ops::Range<f64>,
    colour: impl Fn(f64) -> RGBColor,
    desc: &str,
) -> Result<(), String> {
    let mut chart = ChartBuilder::on(area)
        .margin_left(50)
        .margin_right(30)
        .margin_top(4)
        .x_label_area_size(44)
        .build_cartesian_2d(range.clone(), 0.0..1.0)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_mesh()
        .y_labels(0)
        .x_labels(5)
        .x_desc(desc)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(|e| e.to_string())?;
    let n = 120;
    let width = (range.end - range.start) / f64::from(n);
    chart
        .draw_series((0..n).map(|i| {
            let v0 = range.start + width * f64::from(i);
            Rectangle::new(
                [(v0, 0.0), (v0 + width, 1.0)],
                colour(v0 + width / 2.0).filled(),
            )
        }))
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// The paper's Fig. 6, three panels left to right, for predicted points on a grid
/// of ±`half_m` around a ground-truth point (green) at arc length `s_m` on `path`
/// (black): the Frenét-frame error `|(Δs, Δd)|`, the Cartesian error `|Δx, Δy|`
/// (both white = 0 → dark blue = `half_m`), and their difference (blue: the Frenét
/// error is smaller, red: larger; full colour at ±`half_m` / 4). Each panel has
/// axes in metres from the ground-truth point (equal aspect) and a colour bar in
/// metres. Returns the largest |difference| on the grid, metres.
///
/// # Errors
/// The file cannot be written, or the path rejects the point.
pub fn plot_error_contours(
    path: &frenet::ReferencePath,
    s_m: f64,
    half_m: f64,
    out: &Path,
) -> Result<f64, ReportError> {
    let err = |e: frenet::FrenetError| ReportError::Draw {
        path: out.display().to_string(),
        message: e.to_string(),
    };
    let g = path.to_city(s_m, 0.0).map_err(err)?;
    let n = 80usize;
    let cell = 2.0 * half_m / n as f64;
    let mut grid = Vec::with_capacity(n * n);
    let mut max_diff: f64 = 0.0;
    for i in 0..n {
        for j in 0..n {
            let p = Point2::new(
                -half_m + (j as f64 + 0.5) * cell,
                -half_m + (i as f64 + 0.5) * cell,
            );
            let f = path
                .to_frenet(Point2::new(g.x + p.x, g.y + p.y))
                .map_err(err)?;
            let e_frenet = (f.s - s_m).hypot(f.d);
            let e_cart = p.x.hypot(p.y);
            max_diff = max_diff.max((e_frenet - e_cart).abs());
            grid.push((p, e_frenet, e_cart));
        }
    }
    let line: Vec<(f64, f64)> = path
        .vertices()
        .iter()
        .map(|p| (p.x - g.x, p.y - g.y))
        .collect();
    let diff_scale = half_m / 4.0;
    let titles = [
        "Frenét error |(Δs, Δd)|",
        "Cartesian error |(Δx, Δy)|",
        "Frenét − Cartesian error",
    ];
    let bars = [
        "Frenét error (m)",
        "Cartesian error (m)",
        "difference (m): blue, the Frenét error is smaller",
    ];
    draw_png(out, (1500, 640), |root| {
        let body = root
            .titled(
                &format!(
                    "Fig. 6: error of a predicted point around a ground-truth point (green) on {} (black)",
                    match path_radius_m(path, s_m) {
                        r if r.is_finite() && r < 1e4 => format!("a bend of radius {r:.0} m"),
                        _ => "a straight path".to_string(),
                    }
                ),
                ("sans-serif", 20),
            )
            .map_err(|e| e.to_string())?;
        let panels = body.split_evenly((1, 3));
        for (k, panel) in panels.iter().enumerate() {
            let (plot, bar) = panel.split_vertically(panel.dim_in_pixel().1 - 96);
            let mut chart = ChartBuilder::on(&plot)
                .margin(8)
                .caption(titles[k], ("sans-serif", 18))
                .x_label_area_size(40)
                .y_label_area_size(50)
                .build_cartesian_2d(-half_m..half_m, -half_m..half_m)
                .map_err(|e| e.to_string())?;
            draw_axes(&mut chart, "x (m, equal aspect)", "y (m)")?;
            chart
                .draw_series(grid.iter().map(|(p, ef, ec)| {
                    let colour = match k {
                        0 => sequential(ef / half_m),
                        1 => sequential(ec / half_m),
                        _ => diverging((ef - ec) / diff_scale),
                    };
                    Rectangle::new(
                        [
                            (p.x - cell / 2.0, p.y - cell / 2.0),
                            (p.x + cell / 2.0, p.y + cell / 2.0),
                        ],
                        colour.filled(),
                    )
                }))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(LineSeries::new(line.clone(), BLACK.stroke_width(2)))
                .map_err(|e| e.to_string())?;
            chart
                .draw_series(std::iter::once(Circle::new(
                    (0.0, 0.0),
                    5,
                    TRUTH_COLOUR.filled(),
                )))
                .map_err(|e| e.to_string())?;
            if k < 2 {
                draw_colour_bar(&bar, 0.0..half_m, |v| sequential(v / half_m), bars[k])?;
            } else {
                draw_colour_bar(
                    &bar,
                    -diff_scale..diff_scale,
                    |v| diverging(v / diff_scale),
                    bars[k],
                )?;
            }
        }
        Ok(())
    })?;
    Ok(max_diff)
}

/// The radius of curvature of `path` near arc length `s_m`, metres (from three
/// points 1 m apart; infinite on a straight).
fn path_radius_m(path: &frenet::ReferencePath, s_m: f64) -> f64 {
    let at = |s: f64| path.to_city(s.clamp(0.0, path.length_m()), 0.0).ok();
    let (Some(a), Some(b), Some(c)) = (at(s_m - 1.0), at(s_m), at(s_m + 1.0)) else {
        return f64::INFINITY;
    };
    let cross = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    if cross.abs() < 1e-12 {
        return f64::INFINITY;
    }
    a.distance(b) * b.distance(c) * c.distance(a) / (2.0 * cross.abs())
}
