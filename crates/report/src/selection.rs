//! The paper's Fig. 3: how the reference path is selected.

use std::path::Path;

use frenet::Point2;
use plotters::prelude::*;
use prep::{NormalizerConfig, Ranking, select_reference};
use scene::Scenario;

use crate::ReportError;
use crate::chart::{LANE_COLOUR, MAP_X_DESC, draw_axes, draw_legend, draw_png, draw_text_box};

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
    /// The score lines printed in the figure, best first:
    /// `#rank  S1 … S2 … (1/m)`, the chosen one marked.
    pub labels: Vec<String>,
}

/// `n` candidates in words: "1 candidate", "3 candidates".
pub fn candidates_phrase(n: usize) -> String {
    format!("{n} candidate{}", if n == 1 { "" } else { "s" })
}

/// How many candidates the selection figure lists by score.
pub const SELECTION_LISTED: usize = 10;

/// The paper's Fig. 3, with a title (candidates, the chosen S1 + S2), axes in
/// metres from the view centre and a legend: map lanes (light grey), candidate
/// centerlines (grey, each labelled `#rank` where it leaves the view or ends),
/// the selected one (red, thick), the observed trajectory (blue dots) with lines
/// to its projections on the selected path (black), and the future (green; drawn
/// for reference, never used to select). A box lists the best
/// [`SELECTION_LISTED`] candidates with their S1 and S2 scores.
///
/// The selection is [`prep::select_reference`] with the Frenét+ ranking
/// ([`Ranking::S1S2`]) and `config.candidates`: the candidates, ranking and
/// chosen path of the Frenét+ normalizer ([`prep::Frame::Frenet`]).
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
    // The selection the Frenét+ normalizer makes: the same candidates, ranking
    // and chosen path.
    let selection = select_reference(scenario, &observed, Ranking::S1S2, &config.candidates);
    let (candidates, ranked) = (&selection.candidates, &selection.ranked);
    let (chosen, best) = selection
        .best()
        .ok_or_else(|| ReportError::NoCandidates(scenario.id.clone()))?;
    let selected = &chosen.path;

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
    let x_range = (-half * aspect.max(1.0))..(half * aspect.max(1.0));
    let y_range = (-half / aspect.min(1.0))..(half / aspect.min(1.0));
    let rel = |p: &Point2| (p.x - centre.0, p.y - centre.1);
    let id: String = if scenario.id.chars().count() > 14 {
        scenario.id.chars().take(13).chain(['…']).collect()
    } else {
        scenario.id.clone()
    };
    let title = format!(
        "Path selection, scenario {id}: {}, chosen S1 + S2 = {:.2}",
        candidates_phrase(candidates.paths.len()),
        best.score
    );
    let mut labels: Vec<String> = ranked
        .iter()
        .take(SELECTION_LISTED)
        .enumerate()
        .map(|(r, c)| {
            format!(
                "#{}  S1 {:.3}  S2 {:.3}{}",
                r + 1,
                c.s1,
                c.s2,
                if r == 0 { "  chosen" } else { "" }
            )
        })
        .collect();
    if ranked.len() > SELECTION_LISTED {
        labels.push(format!("… {} more", ranked.len() - SELECTION_LISTED));
    }
    // Where each candidate's rank is written: the vertex inside the view that
    // lies farthest from every other candidate (where its path is alone), away
    // from the labels already placed; later along the path on ties.
    let inside = |p: &(f64, f64)| p.0.abs() < x_range.end * 0.9 && p.1.abs() < y_range.end * 0.9;
    let shown: Vec<Vec<(f64, f64)>> = ranked
        .iter()
        .map(|c| {
            candidates.paths[c.index]
                .path
                .vertices()
                .iter()
                .map(rel)
                .filter(inside)
                .collect()
        })
        .collect();
    let mut rank_at: Vec<(usize, (f64, f64))> = Vec::new();
    for (r, own) in shown.iter().enumerate().take(SELECTION_LISTED) {
        let clearance = |p: &(f64, f64)| {
            let others = shown
                .iter()
                .enumerate()
                .filter(|(o, _)| *o != r)
                .flat_map(|(_, v)| v.iter());
            let labels = rank_at.iter().map(|(_, q)| q);
            others
                .chain(labels)
                .map(|q| (q.0 - p.0).hypot(q.1 - p.1))
                .fold(f64::INFINITY, f64::min)
        };
        let best = own
            .iter()
            .enumerate()
            .map(|(i, p)| (clearance(p), i, *p))
            .max_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        if let Some((_, _, p)) = best {
            rank_at.push((r + 1, p));
        }
    }

    draw_png(out, size_px, |root| {
        let draw_err = |e: &dyn std::fmt::Display| e.to_string();
        let mut chart = ChartBuilder::on(root)
            .margin(16)
            .caption(&title, ("sans-serif", 20))
            .x_label_area_size(45)
            .y_label_area_size(55)
            .build_cartesian_2d(x_range, y_range)
            .map_err(|e| draw_err(&e))?;
        draw_axes(&mut chart, MAP_X_DESC, "y (m)")?;
        let line = |v: &[Point2]| v.iter().map(rel).collect::<Vec<_>>();
        let key = |c: RGBColor, w: u32| {
            move |(x, y): (i32, i32)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(w))
        };
        let near = map.lanes_within(Point2::new(centre.0, centre.1), half * 1.5);
        for (k, &(i, _)) in near.iter().enumerate() {
            let series = chart
                .draw_series(LineSeries::new(
                    line(&map.lane(i).centerline),
                    LANE_COLOUR.stroke_width(2),
                ))
                .map_err(|e| draw_err(&e))?;
            if k == 0 {
                series.label("map lanes").legend(key(LANE_COLOUR, 3));
            }
        }
        for (k, c) in candidates.paths.iter().enumerate() {
            let series = chart
                .draw_series(LineSeries::new(
                    line(c.path.vertices()),
                    CANDIDATE_COLOUR.stroke_width(3),
                ))
                .map_err(|e| draw_err(&e))?;
            if k == 0 {
                series
                    .label("candidate paths")
                    .legend(key(CANDIDATE_COLOUR, 3));
            }
        }
        chart
            .draw_series(LineSeries::new(
                line(selected.vertices()),
                SELECTED_COLOUR.stroke_width(5),
            ))
            .map_err(|e| draw_err(&e))?
            .label("selected reference path")
            .legend(key(SELECTED_COLOUR, 5));
        let mut sweep = selected.sweep();
        for &p in &observed {
            if let Ok(f) = sweep.to_frenet(p)
                && let Ok(foot) = selected.to_city(f.s, 0.0)
            {
                chart
                    .draw_series(LineSeries::new(
                        vec![rel(&p), rel(&foot)],
                        PROJECTION_COLOUR.stroke_width(1),
                    ))
                    .map_err(|e| draw_err(&e))?;
            }
        }
        chart
            .draw_series(
                future
                    .iter()
                    .map(|p| Circle::new(rel(p), 3, FUTURE_COLOUR.filled())),
            )
            .map_err(|e| draw_err(&e))?
            .label("future (not used for selection)")
            .legend(|(x, y)| Circle::new((x + 10, y), 3, FUTURE_COLOUR.filled()));
        chart
            .draw_series(
                observed
                    .iter()
                    .map(|p| Circle::new(rel(p), 4, OBSERVED_COLOUR.filled())),
            )
            .map_err(|e| draw_err(&e))?
            .label("observed, with projections (black)")
            .legend(|(x, y)| Circle::new((x + 10, y), 4, OBSERVED_COLOUR.filled()));
        // Ranks, worst first so the chosen one's label is on top.
        chart
            .draw_series(rank_at.iter().rev().map(|&(r, p)| {
                let colour = if r == 1 {
                    SELECTED_COLOUR
                } else {
                    RGBColor(60, 60, 60)
                };
                EmptyElement::at(p)
                    + Text::new(
                        format!("#{r}"),
                        (4, -18),
                        ("sans-serif", 15)
                            .into_font()
                            .style(FontStyle::Bold)
                            .color(&colour),
                    )
            }))
            .map_err(|e| draw_err(&e))?;
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        draw_text_box(
            root,
            "scores (1/m), best first",
            &labels,
            SeriesLabelPosition::LowerRight,
        )
    })?;
    Ok(SelectionFigure {
        candidates: candidates.paths.len(),
        selected: best.index,
        score: best.score,
        labels,
    })
}
