//! Figures, drawn with plotters into PNG files. No text is drawn (so no system
//! fonts are needed); each function documents its colour legend instead.

use std::path::Path;

use frenet::Point2;
use plotters::prelude::*;
use prep::{NormalizerConfig, candidate_paths, rank};
use scene::Scenario;

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The scenario has no lane map.
    #[error("scenario {0} has no lane map")]
    NoMap(String),
    /// The focal track lacks an observed position.
    #[error("scenario {0}: the focal track is missing at an observed step")]
    FocalIncomplete(String),
    /// No candidate reference path was found.
    #[error("scenario {0}: no candidate reference path near the focal agent")]
    NoCandidates(String),
    /// Drawing or encoding failed.
    #[error("cannot draw {path}: {message}")]
    Draw {
        /// The output file.
        path: String,
        /// What failed.
        message: String,
    },
}

/// Light grey: lanes of the map.
pub const LANE_COLOUR: RGBColor = RGBColor(215, 215, 215);
/// Mid grey: candidate reference paths.
pub const CANDIDATE_COLOUR: RGBColor = RGBColor(130, 130, 130);
/// Red: the selected reference path.
pub const SELECTED_COLOUR: RGBColor = RGBColor(220, 40, 40);
/// Blue: observed positions.
pub const OBSERVED_COLOUR: RGBColor = RGBColor(30, 90, 220);
/// Black: projections of observed positions onto the selected path.
pub const PROJECTION_COLOUR: RGBColor = RGBColor(0, 0, 0);
/// Green: the ground-truth future (drawn for reference; it plays no part in selection).
pub const FUTURE_COLOUR: RGBColor = RGBColor(40, 160, 60);

/// What [`plot_selection`] drew.
#[derive(Clone, Debug, PartialEq)]
pub struct SelectionFigure {
    /// Candidate paths drawn.
    pub candidates: usize,
    /// Index of the selected candidate.
    pub selected: usize,
    /// Its S1 + S2 score.
    pub score: f64,
}

/// The paper's Fig. 3: map lanes (light grey), candidate centerlines (grey), the
/// selected one (red, thick), the observed trajectory (blue dots) with lines to
/// its projections on the selected path (black), and the future (green).
///
/// # Errors
/// No map, no candidate, or the file cannot be written.
pub fn plot_selection(
    scenario: &Scenario,
    config: &NormalizerConfig,
    out: &Path,
    size_px: (u32, u32),
) -> Result<SelectionFigure, ReportError> {
    let map = scenario
        .map
        .as_ref()
        .ok_or_else(|| ReportError::NoMap(scenario.id.clone()))?;
    let focal = scenario.focal_track();
    let observed: Vec<Point2> = (0..scenario.obs_steps)
        .map(|t| focal.position(t))
        .collect::<Option<_>>()
        .ok_or_else(|| ReportError::FocalIncomplete(scenario.id.clone()))?;
    let future: Vec<Point2> = (scenario.obs_steps..scenario.steps())
        .filter_map(|t| focal.position(t))
        .collect();
    let step_s = 1.0 / scenario.step_hz.max(1e-9);
    let candidates = candidate_paths(
        map,
        &observed,
        step_s,
        scenario.pred_steps as f64 * step_s,
        &config.candidates,
    );
    let ranked = rank(&candidates.paths, &observed);
    let best = *ranked
        .first()
        .ok_or_else(|| ReportError::NoCandidates(scenario.id.clone()))?;
    let selected = &candidates.paths[best.index].path;

    // View: the trajectory plus 40 m, square in metres.
    let pts = observed.iter().chain(&future);
    let (mut lo, mut hi) = ((f64::MAX, f64::MAX), (f64::MIN, f64::MIN));
    for p in pts {
        lo = (lo.0.min(p.x), lo.1.min(p.y));
        hi = (hi.0.max(p.x), hi.1.max(p.y));
    }
    let half = ((hi.0 - lo.0).max(hi.1 - lo.1) / 2.0 + 40.0).max(40.0);
    let centre = ((lo.0 + hi.0) / 2.0, (lo.1 + hi.1) / 2.0);
    let aspect = f64::from(size_px.0) / f64::from(size_px.1.max(1));
    let x_range = (centre.0 - half * aspect.max(1.0))..(centre.0 + half * aspect.max(1.0));
    let y_range = (centre.1 - half / aspect.min(1.0))..(centre.1 + half / aspect.min(1.0));

    let draw_err = |e: &dyn std::fmt::Display| ReportError::Draw {
        path: out.display().to_string(),
        message: e.to_string(),
    };
    // Draw into a temporary PNG beside the output, then rename: never a half-written figure.
    let stem = out
        .file_stem()
        .map_or_else(String::new, |s| s.to_string_lossy().into_owned());
    let tmp = out.with_file_name(format!(".{stem}.tmp{}.png", std::process::id()));
    {
        let root = BitMapBackend::new(&tmp, size_px).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw_err(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .margin(10)
            .build_cartesian_2d(x_range, y_range)
            .map_err(|e| draw_err(&e))?;
        let line = |v: &[Point2]| v.iter().map(|p| (p.x, p.y)).collect::<Vec<_>>();
        let near = map.lanes_within(Point2::new(centre.0, centre.1), half * 1.5);
        for &(i, _) in &near {
            chart
                .draw_series(LineSeries::new(
                    line(&map.lane(i).centerline),
                    LANE_COLOUR.stroke_width(2),
                ))
                .map_err(|e| draw_err(&e))?;
        }
        for c in &candidates.paths {
            chart
                .draw_series(LineSeries::new(
                    line(c.path.vertices()),
                    CANDIDATE_COLOUR.stroke_width(3),
                ))
                .map_err(|e| draw_err(&e))?;
        }
        chart
            .draw_series(LineSeries::new(
                line(selected.vertices()),
                SELECTED_COLOUR.stroke_width(5),
            ))
            .map_err(|e| draw_err(&e))?;
        let mut sweep = selected.sweep();
        for &p in &observed {
            if let Ok(f) = sweep.to_frenet(p)
                && let Ok(foot) = selected.to_cartesian(f.s, 0.0)
            {
                chart
                    .draw_series(LineSeries::new(
                        vec![(p.x, p.y), (foot.x, foot.y)],
                        PROJECTION_COLOUR.stroke_width(1),
                    ))
                    .map_err(|e| draw_err(&e))?;
            }
        }
        chart
            .draw_series(
                future
                    .iter()
                    .map(|p| Circle::new((p.x, p.y), 3, FUTURE_COLOUR.filled())),
            )
            .map_err(|e| draw_err(&e))?;
        chart
            .draw_series(
                observed
                    .iter()
                    .map(|p| Circle::new((p.x, p.y), 4, OBSERVED_COLOUR.filled())),
            )
            .map_err(|e| draw_err(&e))?;
        root.present().map_err(|e| draw_err(&e))?;
    }
    std::fs::rename(&tmp, out).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        draw_err(&e)
    })?;
    Ok(SelectionFigure {
        candidates: candidates.paths.len(),
        selected: best.index,
        score: best.score,
    })
}
