//! What every figure shares: the PNG output (atomic, embedded fonts), the
//! chart type, axes, legend and text box, the bounds of a point cloud, and the
//! colours more than one figure uses.

use std::path::Path;

use plotters::prelude::*;

use crate::ReportError;

/// Light grey: lanes of the map.
pub const LANE_COLOUR: RGBColor = RGBColor(215, 215, 215);
/// Okabe–Ito bluish green: the ground truth in Fig. 5.
pub const TRUTH_COLOUR: RGBColor = RGBColor(0, 158, 115);

pub(crate) fn bounds(points: &[([f64; 2], usize)]) -> (std::ops::Range<f64>, std::ops::Range<f64>) {
    let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
    for (p, _) in points {
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    if lo[0] > hi[0] {
        return (-1.0..1.0, -1.0..1.0);
    }
    let pad = |a: f64, b: f64| ((b - a) * 0.05).max(1e-6);
    (
        (lo[0] - pad(lo[0], hi[0]))..(hi[0] + pad(lo[0], hi[0])),
        (lo[1] - pad(lo[1], hi[1]))..(hi[1] + pad(lo[1], hi[1])),
    )
}

/// The charts of this crate: f64 × f64 on a bitmap.
pub(crate) type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// The axes every figure draws: tick labels, the two axis titles, no minor grid.
pub(crate) fn draw_axes(
    chart: &mut Chart<'_, '_>,
    x_desc: &str,
    y_desc: &str,
) -> Result<(), String> {
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| e.to_string())
}

/// The legend every figure draws, of the series given a label.
pub(crate) fn draw_legend<'a, 'b: 'a>(
    chart: &mut Chart<'a, 'b>,
    position: SeriesLabelPosition,
) -> Result<(), String> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(|e| e.to_string())
}

/// A framed box of text lines with a bold heading in a corner of `root`
/// (`UpperLeft`, `UpperRight`, `LowerLeft` or `LowerRight`; others: lower right),
/// clear of the axis labels.
pub(crate) fn draw_text_box(
    root: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    heading: &str,
    lines: &[String],
    corner: SeriesLabelPosition,
) -> Result<(), String> {
    let (w, h) = root.dim_in_pixel();
    let (w, h) = (w as i32, h as i32);
    let line_h = 20;
    let longest = std::iter::once(heading)
        .chain(lines.iter().map(String::as_str))
        .map(|l| l.chars().count())
        .max()
        .unwrap_or(0) as i32;
    let box_w = 16 + longest * 9;
    let box_h = 12 + line_h * (lines.len() as i32 + 1);
    let (x0, y0) = match corner {
        SeriesLabelPosition::UpperLeft => (90, 60),
        SeriesLabelPosition::UpperRight => (w - box_w - 30, 60),
        SeriesLabelPosition::LowerLeft => (90, h - box_h - 80),
        _ => (w - box_w - 30, h - box_h - 80),
    };
    let err = |e: &dyn std::fmt::Display| e.to_string();
    root.draw(&Rectangle::new(
        [(x0, y0), (x0 + box_w, y0 + box_h)],
        WHITE.mix(0.9).filled(),
    ))
    .map_err(|e| err(&e))?;
    root.draw(&Rectangle::new(
        [(x0, y0), (x0 + box_w, y0 + box_h)],
        BLACK.mix(0.4).stroke_width(1),
    ))
    .map_err(|e| err(&e))?;
    root.draw(&Text::new(
        heading.to_string(),
        (x0 + 8, y0 + 6),
        ("sans-serif", 16).into_font().style(FontStyle::Bold),
    ))
    .map_err(|e| err(&e))?;
    for (i, l) in lines.iter().enumerate() {
        root.draw(&Text::new(
            l.clone(),
            (x0 + 8, y0 + 6 + line_h * (i as i32 + 1)),
            ("sans-serif", 15),
        ))
        .map_err(|e| err(&e))?;
    }
    Ok(())
}

/// The x-axis title of the maps drawn around an agent.
pub(crate) const MAP_X_DESC: &str = "x (m, from the view centre; equal aspect)";

pub(crate) fn draw_png(
    out: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend, plotters::coord::Shift>) -> Result<(), String>,
) -> Result<(), ReportError> {
    let png = out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"));
    if !png {
        return Err(ReportError::Draw {
            path: out.display().to_string(),
            message: "figures are PNG: the output must end in .png".into(),
        });
    }
    // Said plainly here: the image encoder would report a missing folder as a
    // nested debug dump.
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty())
        && !dir.is_dir()
    {
        return Err(ReportError::Draw {
            path: out.display().to_string(),
            message: format!("the folder {} does not exist", dir.display()),
        });
    }
    register_fonts();
    // Drawn into a temporary PNG beside the output, then renamed: never a half-written figure.
    common::write_atomic_with(out, |tmp| {
        let root = BitMapBackend::new(tmp, size).into_drawing_area();
        root.fill(&WHITE)
            .map_err(|e| std::io::Error::other(e.to_string()))?;
        draw(&root).map_err(std::io::Error::other)?;
        root.present()
            .map_err(|e| std::io::Error::other(e.to_string()))
    })
    .map_err(|e| ReportError::Draw {
        path: out.display().to_string(),
        message: format!("{} failed: {}", e.action, e.source),
    })
}

/// Registers the embedded DejaVu Sans as plotters' `sans-serif`, once: figures
/// carry text without any system font.
fn register_fonts() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            dejavu::sans::regular(),
        );
        let _ = plotters::style::register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
    });
}
