//! The paper's Fig. 5: the predicted modes of two model variants on one scenario.

use std::path::Path;

use frenet::Point2;
use plotters::prelude::*;

use crate::ReportError;
use crate::chart::{
    LANE_COLOUR, MAP_X_DESC, TRUTH_COLOUR, bounds, draw_axes, draw_legend, draw_png,
};

/// Okabe–Ito vermilion: the first variant's predicted modes (e.g. Cartesian).
pub const VARIANT_A_COLOUR: RGBColor = RGBColor(213, 94, 0);
/// Okabe–Ito reddish purple: the second variant's predicted modes (e.g. Frenét+).
pub const VARIANT_B_COLOUR: RGBColor = RGBColor(204, 121, 167);
/// Okabe–Ito blue: the observed history in Fig. 5.
pub const HISTORY_COLOUR: RGBColor = RGBColor(0, 114, 178);

/// One variant of Fig. 5: its name (in the legend) and modes, city frame.
#[derive(Clone, Copy, Debug)]
pub struct Variant<'a> {
    /// Legend name, e.g. "Cartesian, minFDE 2.31 m".
    pub name: &'a str,
    /// Modes, `[K][pred]`, city frame.
    pub modes: &'a [Vec<Point2>],
    /// One probability per mode (opacity), if the model gives them.
    pub probabilities: Option<&'a [f64]>,
}

/// The paper's Fig. 5 with its own key: lanes (grey), observed history (blue
/// dots), ground truth (a wide translucent green band under the modes), and
/// every mode of two model variants (vermilion, reddish purple; opacity by
/// probability when there are probabilities), in
/// metres relative to the view centre at equal aspect. Returns the legend
/// entries drawn, in order.
///
/// # Errors
/// The file cannot be written.
pub fn plot_predictions(
    map: Option<&scene::LaneMap>,
    history: &[Point2],
    truth: &[Point2],
    variants: [Variant<'_>; 2],
    title: &str,
    out: &Path,
) -> Result<Vec<String>, ReportError> {
    let mut all: Vec<([f64; 2], usize)> = history
        .iter()
        .chain(truth)
        .map(|p| ([p.x, p.y], 0))
        .collect();
    for v in &variants {
        all.extend(v.modes.iter().flatten().map(|p| ([p.x, p.y], 0)));
    }
    let (xr, yr) = bounds(&all);
    let half = ((xr.end - xr.start).max(yr.end - yr.start) / 2.0 + 15.0).max(20.0);
    let (cx, cy) = ((xr.start + xr.end) / 2.0, (yr.start + yr.end) / 2.0);
    let rel = |p: &Point2| (p.x - cx, p.y - cy);
    let mut legend = vec![
        "lanes".to_string(),
        "observed history".to_string(),
        "ground truth".to_string(),
    ];
    legend.extend(variants.iter().map(|v| v.name.to_string()));
    let entries = legend.clone();
    draw_png(out, (1000, 1060), |root| {
        let mut chart = ChartBuilder::on(root)
            .margin(16)
            .caption(title, ("sans-serif", 22))
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(-half..half, -half..half)
            .map_err(|e| e.to_string())?;
        draw_axes(&mut chart, MAP_X_DESC, "y (m)")?;
        if let Some(map) = map {
            let mut first = true;
            for (i, _) in map.lanes_within(Point2::new(cx, cy), half * 1.5) {
                let line: Vec<(f64, f64)> = map.lane(i).centerline.iter().map(rel).collect();
                let series = chart
                    .draw_series(LineSeries::new(line, LANE_COLOUR.stroke_width(2)))
                    .map_err(|e| e.to_string())?;
                if std::mem::take(&mut first) {
                    series.label(entries[0].as_str()).legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], LANE_COLOUR.stroke_width(3))
                    });
                }
            }
        }
        chart
            .draw_series(
                history
                    .iter()
                    .map(|p| Circle::new(rel(p), 4, HISTORY_COLOUR.filled())),
            )
            .map_err(|e| e.to_string())?
            .label(entries[1].as_str())
            .legend(|(x, y)| Circle::new((x + 10, y), 4, HISTORY_COLOUR.filled()));
        // The ground truth is a wide translucent band under the modes: drawn on
        // top, it hid every mode that follows it closely.
        let band = TRUTH_COLOUR.mix(0.45).stroke_width(10);
        let line: Vec<(f64, f64)> = truth.iter().map(rel).collect();
        chart
            .draw_series(LineSeries::new(line, band))
            .map_err(|e| e.to_string())?
            .label(entries[2].as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], band));
        for (k, (v, colour)) in variants
            .iter()
            .zip([VARIANT_A_COLOUR, VARIANT_B_COLOUR])
            .enumerate()
        {
            let top = v.probabilities.and_then(|p| {
                p.iter()
                    .copied()
                    .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.max(x))))
            });
            for (j, m) in v.modes.iter().enumerate() {
                let alpha = match (v.probabilities, top) {
                    (Some(p), Some(t)) if t > 0.0 => {
                        (0.25 + 0.75 * p.get(j).copied().unwrap_or(0.0) / t).min(1.0)
                    }
                    _ => 0.9,
                };
                let line: Vec<(f64, f64)> = m.iter().map(rel).collect();
                let style = colour.mix(alpha).stroke_width(3);
                let series = chart
                    .draw_series(LineSeries::new(line, style))
                    .map_err(|e| e.to_string())?;
                if j == 0 {
                    series.label(entries[3 + k].as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
                    });
                }
            }
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        Ok(())
    })?;
    Ok(legend)
}
